/* gsc-contour.h: binary masks, closed contours, tracing and arc-length
 * resampling; the input side of core. */
#ifndef GSC_CONTOUR_H
#define GSC_CONTOUR_H

#include <stddef.h>

#include "gsc-error.h"

#ifdef __cplusplus
extern "C" {
#endif

struct gsc_point {
	double x, y;
};

/* A closed polygon (the last point joins the first).  Coordinates are image
 * pixel coordinates: x right, y down, pixel centres at integers.  Traced and
 * resampled contours run counter-clockwise as seen on screen (negative signed
 * area in these y-down coordinates).  u is optional (NULL unless the contour
 * comes from the shape generator): the generator's curve parameter in [0,1)
 * at each point, which gives the true correspondence between two generated
 * shapes. */
struct gsc_contour {
	size_t n;
	struct gsc_point *p;
	double *u;
};

/* A binary image, row-major, one byte per pixel, 1 = shape, 0 = background. */
struct gsc_mask {
	size_t w, h;
	unsigned char *px;
};

/* Allocates a contour of n points (u left NULL); free with gsc_contour_free. */
GSC_API struct gsc_contour *gsc_contour_new(size_t n);
GSC_API void gsc_contour_free(struct gsc_contour *c);
/* Deep copy; free with gsc_contour_free.  NULL on allocation failure. */
GSC_API struct gsc_contour *gsc_contour_copy(const struct gsc_contour *c);

/* Perimeter of the closed polygon. */
GSC_API double gsc_contour_perimeter(const struct gsc_contour *c);
/* Signed area in the contour's own coordinates (shoelace). */
GSC_API double gsc_contour_area(const struct gsc_contour *c);
/* Reverses the order of the points in place (u follows). */
GSC_API void gsc_contour_reverse(struct gsc_contour *c);

/* n points equally spaced by arc length along c, starting at c->p[0];
 * u (if present) is interpolated.  *out is freed with gsc_contour_free.
 * GSC_ESMALL if c has fewer than 3 points or zero perimeter. */
GSC_API int gsc_contour_resample(const struct gsc_contour *c, size_t n,
				 struct gsc_contour **out, struct gsc_err *err);

/* Limits of the input side (gsc_load_opts_init's defaults, README
 * "Reliability"): they bound the memory and time a hostile file can cost. */
#define GSC_MAX_PIXELS_DEFAULT ((size_t)1 << 26) /* 8192 x 8192 */
#define GSC_MAX_SIDE ((size_t)32768)  /* pixels per side, any limit */
#define GSC_TEXT_MAX_LINES_DEFAULT ((size_t)2000000) /* a gsc-gen contour of
						    * its most vertices fits */
#define GSC_TEXT_LINE_MAX 511         /* bytes per text-contour line */
#define GSC_COORD_MAX 1e6             /* |x|, |y| of a text contour */

/* How an image's gray levels split into bright and dark (gsc_mask_load):
 * either way the background is the majority of the border pixels. */
enum gsc_binarise {
	GSC_BINARISE_BORDER = 0, /* bright = gray >= 128 (the default) */
	GSC_BINARISE_OTSU,       /* bright = above Otsu's threshold, the gray
				  * level that best separates the image's
				  * histogram into two classes (for gray
				  * scans, where 128 may cut through both) */
};

/* How inputs are read.  Fill with gsc_load_opts_init, then change fields;
 * every loader takes NULL for the defaults. */
struct gsc_load_opts {
	int invert;         /* swap shape and background (images) */
	enum gsc_binarise binarise; /* default GSC_BINARISE_BORDER */
	size_t max_pixels;  /* an image of more pixels (width x height, or a
			     * GIF's logical screen) is refused before its
			     * pixels are decoded; default GSC_MAX_PIXELS_DEFAULT,
			     * at most GSC_MAX_SIDE x GSC_MAX_SIDE.  Decoding
			     * and tracing take about 2 bytes a pixel (up to
			     * 5 for WebP, BMP and progressive JPEG). */
	size_t max_lines;   /* a text contour of more lines (comments and
			     * blank lines included) is refused; default
			     * GSC_TEXT_MAX_LINES_DEFAULT */
};
GSC_API void gsc_load_opts_init(struct gsc_load_opts *o);

/* Reads a contour from a text file: one "x y" pair per line (further
 * fields ignored, so gsc-gen's "x y u" reads back); blank lines and lines
 * starting with '#' are skipped.  At least 3 points, coordinates within
 * +-GSC_COORD_MAX, lines of at most GSC_TEXT_LINE_MAX bytes, no NUL bytes,
 * at most o->max_lines lines.  Errors name the file and the line. */
GSC_API int gsc_contour_load_text(const char *path,
				  const struct gsc_load_opts *o,
				  struct gsc_contour **out, struct gsc_err *err);

/* Allocates a w x h mask of zeros; free with gsc_mask_free. */
GSC_API struct gsc_mask *gsc_mask_new(size_t w, size_t h);
GSC_API void gsc_mask_free(struct gsc_mask *m);

/* Loads a PNG, GIF, JPEG, TIFF (its first page), BMP, WebP (a still
 * image), PBM, PGM or PPM (the format is taken from the file's magic bytes,
 * never its name) and binarises it: gray >= 128 is "bright" (or above
 * Otsu's threshold, o->binarise); transparent pixels are dark; the
 * background is whichever of bright/dark is the majority on the image
 * border, and the shape is the rest.  o->invert swaps the two; o NULL: the
 * defaults.
 * Regular files only (gsc_input_open).  *out is freed with gsc_mask_free.
 * Errors name the file: GSC_EIO, GSC_EFORMAT, GSC_EEMPTY, GSC_ERANGE (more
 * pixels than o->max_pixels). */
GSC_API int gsc_mask_load(const char *path, const struct gsc_load_opts *o,
			  struct gsc_mask **out, struct gsc_err *err);

/* Outer boundary of the largest 8-connected foreground component, as the
 * closed chain of boundary pixel centres, counter-clockwise on screen.  Holes
 * are ignored.  Shapes touching the image border trace correctly.
 * GSC_EEMPTY for an empty or all-foreground mask. */
GSC_API int gsc_contour_trace(const struct gsc_mask *m, struct gsc_contour **out,
			      struct gsc_err *err);

/* Convenience: a contour from a path.  A file whose name ends in ".txt" or
 * ".xy" is read as text; any other is loaded as an image and traced.  o
 * NULL: the defaults. */
GSC_API int gsc_contour_load(const char *path, const struct gsc_load_opts *o,
			     struct gsc_contour **out, struct gsc_err *err);

/* A contour from bytes in memory (standard input, a request body): an
 * image if they start with an image signature, else a text contour (bytes
 * starting with a digit, a sign, '.', '#' or white space).  name stands for
 * the source in messages ("standard input").  GSC_EEMPTY for no bytes. */
GSC_API int gsc_contour_load_memory(const void *buf, size_t len, const char *name,
				    const struct gsc_load_opts *o,
				    struct gsc_contour **out, struct gsc_err *err);

#ifdef __cplusplus
}
#endif
#endif
