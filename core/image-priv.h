/* image-priv.h: the image and text-contour readers on an open stream, for
 * the loaders of image.c and contour.c and for the fuzz harnesses, which
 * feed them memory through fmemopen. */
#ifndef GSC_IMAGE_PRIV_H
#define GSC_IMAGE_PRIV_H

#include <stdio.h>

#include "gsc-contour.h"

/* gsc_mask_load on an open, seekable stream; path names it in messages. */
int image_load_stream(FILE *f, const char *path,
		      const struct gsc_load_opts *o, struct gsc_mask **out,
		      struct gsc_err *err);

/* gsc_contour_load_text on an open stream. */
int contour_parse_text(FILE *f, const char *path,
		       const struct gsc_load_opts *o, struct gsc_contour **out,
		       struct gsc_err *err);

#endif
