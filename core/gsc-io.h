/* gsc-io.h: opening an input file the way every gsc reader does: regular
 * files only, and never blocking on a FIFO, a device or a terminal. */
#ifndef GSC_IO_H
#define GSC_IO_H

#include <stdio.h>

#include "gsc-error.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Opens path for reading in binary mode.  The file is opened without
 * blocking (O_NONBLOCK, so that a FIFO with no writer or a device cannot
 * hang the caller), then checked: anything but a regular file (after
 * symbolic links) is refused with GSC_EIO and a message naming path and
 * what it is ("is a FIFO", "is a directory", ...).  *out is closed with
 * fclose.  GSC_EIO also when the file cannot be opened. */
GSC_API int gsc_input_open(const char *path, FILE **out, struct gsc_err *err);

/* What the file at path is, for messages: "a directory", "a FIFO", "a
 * character device", ... ("a regular file" for one). */
GSC_API const char *gsc_file_kind(unsigned mode);

/* One line of a text file into buf (cap bytes), without its line break
 * (LF or CRLF): its length; -1 at the end of the file, -2 for a line of cap
 * bytes or more, -3 for a NUL byte (binary data, not text). */
GSC_API long gsc_read_line(FILE *f, char *buf, size_t cap);

#ifdef __cplusplus
}
#endif
#endif
