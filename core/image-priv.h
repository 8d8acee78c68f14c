/* image-priv.h: the image and text-contour readers on an open stream, for
 * the loaders of image.c and contour.c and for the fuzz harnesses, which
 * feed them memory through fmemopen. */
#ifndef GSC_IMAGE_PRIV_H
#define GSC_IMAGE_PRIV_H

#include <stdio.h>

#include "gsc-contour.h"

/* The formats gsc reads, for messages. */
#define IMAGE_FORMATS "PNG, GIF, JPEG, TIFF, BMP, WebP, PBM, PGM or PPM"

/* The image format whose signature starts magic (n bytes; 12 are enough):
 * "PNG", "GIF", "JPEG", "TIFF", "WebP", "BMP", "PBM", "PGM", "PPM", or NULL
 * for none. */
const char *image_format(const unsigned char *magic, size_t n);

/* gsc_mask_load on an open, seekable stream; path names it in messages. */
int image_load_stream(FILE *f, const char *path,
		      const struct gsc_load_opts *o, struct gsc_mask **out,
		      struct gsc_err *err);

/* gsc_contour_load_text on an open stream. */
int contour_parse_text(FILE *f, const char *path,
		       const struct gsc_load_opts *o, struct gsc_contour **out,
		       struct gsc_err *err);

#endif
