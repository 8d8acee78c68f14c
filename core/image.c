/* image.c: loads PNG, GIF, JPEG, TIFF, BMP, WebP and netpbm images through
 * maintained decoding libraries and binarises them into a gsc_mask, taking
 * the background from the image border.  Every decoder only produces 8-bit
 * gray; the binarisation is shared.
 *
 * Formats and libraries.  The format is recognised by its magic bytes,
 * never by the file's name: PNG (libpng), GIF (giflib), JPEG
 * (libjpeg-turbo), TIFF and BigTIFF (libtiff >= 4.5), WebP (libwebp), BMP
 * (stb_image, from libstb), PBM/PGM/PPM (libnetpbm).  BMP has no
 * standalone library in Debian: libstb (stb_image 2.27 built as a shared
 * library, so it gets the distribution's security updates) is the
 * maintained decoder at hand, preferred to a hand-written one.  libstb's
 * loader tries each format it carries in turn, so a file is handed to it
 * only after the checks of stb_image's own BMP test ("BM" and a DIB header
 * of 12, 40, 56, 108 or 124 bytes): it then decodes as a BMP or not at all,
 * never as one of stb_image's other formats.
 *
 * Decoding.  Each decoder turns the file into gray levels 0 (black) ..255
 * (white); anything transparent (alpha < 128 in PNG, TIFF, WebP and 32-bit
 * BMP; the GIF transparent colour index) becomes 0.  Colour is reduced with
 * the Rec. 601 luma weights (libpng's default for PNG, libjpeg's Y for
 * YCbCr JPEG, the same weights by hand for the others).  16-bit samples
 * are reduced to 8 by the libraries, palettes expanded.  A CMYK or YCCK
 * JPEG (which libjpeg gives only as CMYK) is turned into RGB as
 * (1 - C)(1 - K) etc., its inks inverted when it carries Adobe's APP14
 * marker, as Adobe writes them.  A JPEG's pixels are taken as stored: an
 * EXIF orientation is not applied (libjpeg does not read it; a rotation
 * does not change the descriptor, and coordinates stay the file's).  A
 * TIFF goes through libtiff's RGBA interface (every photometric it knows:
 * gray, palette, RGB, CMYK, YCbCr, L*a*b*; strips or tiles; any
 * orientation), a band of rows at a time; only its first page is read.
 * An animated WebP is refused with a message asking for a still image:
 * libwebp's decoder does not read animations (libwebpdemux's
 * WebPAnimDecoder would, compositing frames on a whole RGBA canvas).  A
 * GIF is rendered as its first frame on the logical screen, the area
 * outside the frame painted with the screen background colour.  Only the
 * first image of a GIF is decoded (record by record, so that its size is
 * checked before giflib allocates anything).
 *
 * Binarisation.  A pixel is bright when its gray level is >= 128, or
 * (GSC_BINARISE_OTSU) above Otsu's threshold, the level that best splits
 * the image's histogram in two, for gray scans where 128 cuts through
 * both shape and background.  The background is whichever of bright/dark
 * is the majority among the border pixels (each counted once; a tie makes
 * dark the background), the shape is everything else, and invert swaps
 * the two.  This accepts both white-on-black silhouettes and black-on-white
 * drawings (the Kimia sets) without a flag.  On Kimia-99 and Kimia-216
 * (two-level images) both thresholds give the same masks to the pixel;
 * the default stays 128.
 *
 * Library quirks handled here: libpng, libjpeg and libnetpbm report errors
 * by longjmp (libnetpbm calls exit() unless given a jmp_buf) and print to
 * stderr unless given handlers; all are silenced and their message is
 * carried into the gsc_err.  libjpeg goes on past a truncated or corrupt
 * stream with invented pixels, warning only: those warnings are errors
 * here, and a progressive JPEG of more than 500 scans is refused (the
 * limit of libjpeg-turbo's own tools).  libtiff gets per-file error and
 * warning handlers (libtiff 4.5's TIFFOpenOptions), never its global
 * ones.  stb_image reads zeros past the end of a file: a read that finds
 * nothing is taken as truncation.  libnetpbm keeps its handlers in
 * globals, so its use is serialised by a mutex.
 *
 * Bounds.  The size in the header is checked against the caller's pixel
 * limit before any pixel buffer exists (a 39-byte GIF can declare a
 * 16384 x 13056 screen; a 54-byte BMP 30000 x 30000).  Memory is one gray
 * byte a pixel, binarised in place into the mask; PNG rows with alpha go
 * through a one-row buffer unless the file is interlaced (then libpng
 * needs the whole image, two bytes a pixel), baseline JPEG rows go
 * straight into the gray image.  The others need more while decoding: a
 * progressive JPEG libjpeg's coefficients (about 2 bytes a pixel a
 * component, capped at 8 bytes a pixel through max_memory_to_use), TIFF an
 * RGBA band of at least 64 rows (whole strips or rows of tiles) beside the
 * gray image, WebP an RGBA image (4 bytes a pixel, made gray in place) and
 * the file, BMP stb_image's RGBA plus the gray image (5).  libtiff's single
 * allocations are capped at 16 bytes a pixel of the limit, so that a
 * header claiming thousands of samples a pixel fails rather than
 * allocating. */
#include <assert.h>
#include <errno.h>
#include <limits.h>
#include <pthread.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>

#include <gif_lib.h>
#include <jpeglib.h>
/* After jpeglib.h: its jconfig.h says whether arithmetic coding is in. */
#include <jerror.h>
#include <netpbm/pnm.h>
#include <png.h>
#include <stb_image.h>
#include <tiffio.h>
#include <webp/decode.h>

#include "gsc-io.h"
#include "image-priv.h"

#define IMAGE_BRIGHT 128

/* The decoders' common output: w x h gray levels, row-major, 0 = black. */
struct image_gray {
	size_t w, h;
	unsigned char *px;
};

struct gsc_mask *
gsc_mask_new(size_t w, size_t h)
{
	struct gsc_mask *m;
	size_t n;

	if (h != 0 && w > SIZE_MAX / h)
		return NULL;
	n = w * h;
	m = malloc(sizeof *m);
	if (!m)
		return NULL;
	/* calloc(0) may return NULL; a 0 x 0 mask still gets a valid pointer. */
	m->px = calloc(n ? n : 1, 1);
	if (!m->px) {
		free(m);
		return NULL;
	}
	m->w = w;
	m->h = h;
	return m;
}

void
gsc_mask_free(struct gsc_mask *m)
{
	if (!m)
		return;
	free(m->px);
	free(m);
}

/* Refuses a size before anything of that size is allocated. */
static int
image_check_size(const char *path, const char *fmt, size_t w, size_t h,
		 size_t max_pixels, struct gsc_err *err)
{
	if (w == 0 || h == 0)
		return gsc_err_set(err, GSC_EFORMAT,
				   "%s: damaged %s: image has no pixels (%zux%zu)",
				   path, fmt, w, h);
	if (w > GSC_MAX_SIDE || h > GSC_MAX_SIDE)
		return gsc_err_set(err, GSC_ERANGE,
				   "%s: %s image too large (%zux%zu; at most %zu "
				   "pixels a side)", path, fmt, w, h, GSC_MAX_SIDE);
	if (w * h > max_pixels)
		return gsc_err_set(err, GSC_ERANGE,
				   "%s: %s image too large (%zux%zu = %zu pixels, "
				   "over the limit of %zu; --max-pixels raises it)",
				   path, fmt, w, h, w * h, max_pixels);
	return 0;
}

static int
image_alloc_gray(struct image_gray *g, size_t w, size_t h, const char *path,
		 struct gsc_err *err)
{
	g->px = malloc(w * h);
	if (!g->px)
		return gsc_err_set(err, GSC_ENOMEM,
				   "%s: out of memory for a %zux%zu image", path,
				   w, h);
	g->w = w;
	g->h = h;
	return 0;
}

/* Rec. 601 luma, rounded, of an RGB triple with components in 0..maxval. */
static unsigned char
image_luma(unsigned long r, unsigned long g, unsigned long b,
	   unsigned long maxval)
{
	uint64_t y = (uint64_t)299 * r + (uint64_t)587 * g + (uint64_t)114 * b;
	uint64_t d = (uint64_t)1000 * maxval;

	return (unsigned char)((y * 255 + d / 2) / d);
}

/* n RGBA pixels (8 bits a component) to gray, transparent (alpha < 128)
 * as 0.  dst may be rgba itself: pixel i is read before byte i is
 * written. */
static void
image_rgba_gray(const unsigned char *rgba, size_t n, unsigned char *dst)
{
	for (size_t i = 0; i < n; i++) {
		const unsigned char *p = rgba + 4 * i;

		dst[i] = p[3] < 128 ? 0 : image_luma(p[0], p[1], p[2], 255);
	}
}

/* ---- PNG (libpng) ------------------------------------------------------ */

/* Everything the libpng decoder touches lives here, outside the frame of the
 * function that calls setjmp, so nothing needs to be volatile. */
struct image_png {
	FILE *f;
	png_structp png;
	png_infop info;
	png_bytep raw;    /* gray+alpha rows, when there is an alpha channel */
	png_bytep *rows;
	int read_errno;   /* nonzero when the failure was a read error */
	char msg[200];
};

static void
image_png_error(png_structp png, png_const_charp msg)
{
	struct image_png *st = png_get_error_ptr(png);

	snprintf(st->msg, sizeof st->msg, "%s", msg);
	png_longjmp(png, 1);
}

static void
image_png_warning(png_structp png, png_const_charp msg)
{
	/* Benign problems (a bad gamma chunk, an over-long text chunk) do not
	 * affect a silhouette; libpng must not print them either. */
	(void)png;
	(void)msg;
}

static void
image_png_read(png_structp png, png_bytep data, size_t len)
{
	struct image_png *st = png_get_io_ptr(png);

	if (fread(data, 1, len, st->f) != len) {
		if (ferror(st->f)) {
			st->read_errno = errno ? errno : EIO;
			png_error(png, "read error");
		}
		png_error(png, "unexpected end of file");
	}
}

/* Returns 0, a GSC_E* code (message in err), or 1 after a libpng error (the
 * message in st->msg). */
static int
image_png_decode(struct image_png *st, const char *path, size_t max_pixels,
		 struct image_gray *out, struct gsc_err *err)
{
	png_uint_32 w, h;
	int depth, ctype, interlace, rc;
	size_t y, rowbytes, channels;

	if (setjmp(png_jmpbuf(st->png)))
		return 1;
	png_set_read_fn(st->png, st, image_png_read);
	png_read_info(st->png, st->info);
	png_get_IHDR(st->png, st->info, &w, &h, &depth, &ctype, &interlace,
		     NULL, NULL);
	rc = image_check_size(path, "PNG", w, h, max_pixels, err);
	if (rc)
		return rc;

	/* Reduce every colour type to 8-bit gray, plus alpha if any. */
	if (ctype == PNG_COLOR_TYPE_PALETTE)
		png_set_palette_to_rgb(st->png);
	if (ctype == PNG_COLOR_TYPE_GRAY && depth < 8)
		png_set_expand_gray_1_2_4_to_8(st->png);
	if (png_get_valid(st->png, st->info, PNG_INFO_tRNS))
		png_set_tRNS_to_alpha(st->png);
	if (depth == 16)
		png_set_strip_16(st->png);
	if (ctype & PNG_COLOR_MASK_COLOR)
		png_set_rgb_to_gray_fixed(st->png, 1, -1, -1);
	png_set_interlace_handling(st->png);
	png_read_update_info(st->png, st->info);

	channels = png_get_channels(st->png, st->info);
	rowbytes = png_get_rowbytes(st->png, st->info);
	/* What the transforms above promise; checked, not assumed, since no
	 * file may reach an assert. */
	if (png_get_bit_depth(st->png, st->info) != 8 ||
	    (channels != 1 && channels != 2) || rowbytes != channels * w)
		return gsc_err_set(err, GSC_EFORMAT,
				   "%s: damaged PNG: unexpected pixel layout "
				   "(depth %d, %zu channels)", path,
				   (int)png_get_bit_depth(st->png, st->info),
				   channels);

	rc = image_alloc_gray(out, w, h, path, err);
	if (rc)
		return rc;
	if (channels == 2 && interlace == PNG_INTERLACE_NONE) {
		/* Gray + alpha, row by row through one row of raw pixels. */
		if (!(st->raw = malloc(rowbytes)))
			return gsc_err_set(err, GSC_ENOMEM, "%s: out of memory",
					   path);
		for (y = 0; y < h; y++) {
			unsigned char *dst = out->px + y * (size_t)w;

			png_read_row(st->png, st->raw, NULL);
			for (size_t x = 0; x < w; x++)
				dst[x] = st->raw[2 * x + 1] < 128 ? 0
								  : st->raw[2 * x];
		}
	} else {
		st->rows = malloc(h * sizeof *st->rows);
		if (channels == 2)
			st->raw = malloc(h * rowbytes);
		if (!st->rows || (channels == 2 && !st->raw))
			return gsc_err_set(err, GSC_ENOMEM,
					   "%s: out of memory for a %lux%lu image",
					   path, (unsigned long)w,
					   (unsigned long)h);
		for (y = 0; y < h; y++)
			st->rows[y] = channels == 1 ? out->px + y * w
						    : st->raw + y * rowbytes;
		png_read_image(st->png, st->rows);
		if (channels == 2) {
			size_t i, n = (size_t)w * h;

			for (i = 0; i < n; i++)
				out->px[i] = st->raw[2 * i + 1] < 128
						     ? 0
						     : st->raw[2 * i];
		}
	}
	/* Reading up to IEND catches a file truncated after the pixels. */
	png_read_end(st->png, NULL);
	return 0;
}

static int
image_load_png(FILE *f, const char *path, size_t max_pixels,
	       struct image_gray *out, struct gsc_err *err)
{
	struct image_png st;
	int rc;

	memset(&st, 0, sizeof st);
	st.f = f;
	st.png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &st,
					image_png_error, image_png_warning);
	if (st.png)
		st.info = png_create_info_struct(st.png);
	if (!st.png || !st.info) {
		rc = gsc_err_set(err, GSC_ENOMEM, "%s: out of memory", path);
		goto out;
	}
	rc = image_png_decode(&st, path, max_pixels, out, err);
	if (rc == 1 && st.read_errno)
		rc = gsc_err_set(err, GSC_EIO, "%s: cannot read: %s", path,
				 strerror(st.read_errno));
	else if (rc == 1)
		rc = gsc_err_set(err, GSC_EFORMAT, "%s: damaged PNG: %s", path,
				 st.msg);
out:
	if (st.png)
		png_destroy_read_struct(&st.png, st.info ? &st.info : NULL,
					NULL);
	free(st.rows);
	free(st.raw);
	return rc;
}

/* ---- GIF (giflib) ------------------------------------------------------ */

static int
image_gif_read(GifFileType *gif, GifByteType *buf, int len)
{
	return (int)fread(buf, 1, (size_t)len, gif->UserData);
}

static int
image_gif_damaged(const char *path, int code, struct gsc_err *err)
{
	const char *why = GifErrorString(code);

	return gsc_err_set(err, GSC_EFORMAT, "%s: damaged GIF: %s", path,
			   why ? why : "unknown giflib error");
}

static int
image_load_gif(FILE *f, const char *path, size_t max_pixels,
	       struct image_gray *out, struct gsc_err *err)
{
	/* GIF interlacing stores rows in four passes. */
	static const int pass_start[4] = {0, 4, 2, 1};
	static const int pass_step[4] = {8, 8, 4, 2};
	GifFileType *gif;
	GifRecordType type;
	const ColorMapObject *cmap;
	GifPixelType *line = NULL;
	unsigned char lut[256], fill = 0;
	int transparent = NO_TRANSPARENT_COLOR;
	int gerr = 0, rc = 0, i, left, top, iw, ih;
	size_t w, h, x, y;

	gif = DGifOpen(f, image_gif_read, &gerr);
	if (!gif) {
		rc = image_gif_damaged(path, gerr, err);
		goto out;
	}

	/* Skip to the first image, remembering the transparent colour of the
	 * graphics control block that precedes it. */
	for (;;) {
		if (DGifGetRecordType(gif, &type) == GIF_ERROR) {
			rc = image_gif_damaged(path, gif->Error, err);
			goto out;
		}
		if (type == IMAGE_DESC_RECORD_TYPE)
			break;
		if (type == TERMINATE_RECORD_TYPE) {
			rc = gsc_err_set(err, GSC_EFORMAT,
					 "%s: damaged GIF: no image in the file",
					 path);
			goto out;
		}
		if (type == EXTENSION_RECORD_TYPE) {
			GifByteType *ext = NULL;
			int code;

			if (DGifGetExtension(gif, &code, &ext) == GIF_ERROR) {
				rc = image_gif_damaged(path, gif->Error, err);
				goto out;
			}
			if (code == GRAPHICS_EXT_FUNC_CODE && ext &&
			    ext[0] >= 4) {
				GraphicsControlBlock gcb;

				if (DGifExtensionToGCB(ext[0], ext + 1, &gcb) ==
				    GIF_OK)
					transparent = gcb.TransparentColor;
			}
			while (ext) {
				if (DGifGetExtensionNext(gif, &ext) ==
				    GIF_ERROR) {
					rc = image_gif_damaged(path, gif->Error,
							       err);
					goto out;
				}
			}
		}
	}
	if (DGifGetImageDesc(gif) == GIF_ERROR) {
		rc = image_gif_damaged(path, gif->Error, err);
		goto out;
	}

	/* The frame may sit anywhere on (or even beyond) the logical screen;
	 * the canvas is the union of the two. */
	left = gif->Image.Left;
	top = gif->Image.Top;
	iw = gif->Image.Width;
	ih = gif->Image.Height;
	if (left < 0 || top < 0 || iw < 0 || ih < 0) {
		rc = gsc_err_set(err, GSC_EFORMAT,
				 "%s: damaged GIF: negative frame geometry", path);
		goto out;
	}
	w = (size_t)(gif->SWidth > left + iw ? gif->SWidth : left + iw);
	h = (size_t)(gif->SHeight > top + ih ? gif->SHeight : top + ih);
	rc = image_check_size(path, "GIF", w, h, max_pixels, err);
	if (rc)
		goto out;

	cmap = gif->Image.ColorMap ? gif->Image.ColorMap : gif->SColorMap;
	if (!cmap) {
		rc = gsc_err_set(err, GSC_EFORMAT,
				 "%s: damaged GIF: no colour map", path);
		goto out;
	}
	/* Indices beyond the map (a damaged file) read as black, as the
	 * transparent colour does. */
	for (i = 0; i < 256; i++) {
		lut[i] = 0;
		if (i < cmap->ColorCount && i != transparent)
			lut[i] = image_luma(cmap->Colors[i].Red,
					    cmap->Colors[i].Green,
					    cmap->Colors[i].Blue, 255);
	}
	if (gif->SColorMap && gif->SBackGroundColor >= 0 &&
	    gif->SBackGroundColor < gif->SColorMap->ColorCount &&
	    gif->SBackGroundColor != transparent) {
		const GifColorType *c =
			&gif->SColorMap->Colors[gif->SBackGroundColor];

		fill = image_luma(c->Red, c->Green, c->Blue, 255);
	}

	rc = image_alloc_gray(out, w, h, path, err);
	if (rc)
		goto out;
	memset(out->px, fill, w * h);
	line = malloc(iw ? (size_t)iw : 1);
	if (!line) {
		rc = gsc_err_set(err, GSC_ENOMEM, "%s: out of memory", path);
		goto out;
	}
	for (i = 0; i < (gif->Image.Interlace ? 4 : 1) && iw > 0; i++) {
		int start = gif->Image.Interlace ? pass_start[i] : 0;
		int step = gif->Image.Interlace ? pass_step[i] : 1;
		int row;

		for (row = start; row < ih; row += step) {
			unsigned char *dst;

			if (DGifGetLine(gif, line, iw) == GIF_ERROR) {
				rc = image_gif_damaged(path, gif->Error, err);
				goto out;
			}
			y = (size_t)(top + row);
			dst = out->px + y * w + (size_t)left;
			for (x = 0; x < (size_t)iw; x++)
				dst[x] = lut[line[x]];
		}
	}
out:
	if (gif)
		DGifCloseFile(gif, &gerr);
	free(line);
	return rc;
}

/* ---- PBM, PGM, PPM (libnetpbm) ----------------------------------------- */

/* libnetpbm's error hooks are process-wide and carry no user pointer, so the
 * message goes through this buffer, guarded (with the hooks) by the lock. */
static pthread_mutex_t image_pnm_lock = PTHREAD_MUTEX_INITIALIZER;
static char image_pnm_msg[200];

static void
image_pnm_errormsg(const char *msg)
{
	size_t n;

	/* The first message is the specific one. */
	if (image_pnm_msg[0])
		return;
	snprintf(image_pnm_msg, sizeof image_pnm_msg, "%s", msg);
	n = strlen(image_pnm_msg);
	while (n > 0 && image_pnm_msg[n - 1] == '\n')
		image_pnm_msg[--n] = '\0';
}

static void
image_pnm_message(const char *msg)
{
	(void)msg;
}

/* As for PNG, the state survives a longjmp because it is not local to the
 * function that calls setjmp. */
struct image_pnm {
	FILE *f;
	jmp_buf jb;
	xel *row;
	int cols, rows, format;
	xelval maxval;
};

/* Returns 0, a GSC_E* code (message in err), or 1 after a libnetpbm error
 * (the message in image_pnm_msg). */
static int
image_pnm_decode(struct image_pnm *st, const char *path, const char *fmt,
		 size_t max_pixels, struct image_gray *out, struct gsc_err *err)
{
	size_t x, y, w, h;
	int rc;

	if (setjmp(st->jb))
		return 1;
	pnm_readpnminit(st->f, &st->cols, &st->rows, &st->maxval, &st->format);
	if (st->cols < 0 || st->rows < 0)
		return gsc_err_set(err, GSC_EFORMAT, "%s: damaged %s: negative "
				   "size", path, fmt);
	w = (size_t)st->cols;
	h = (size_t)st->rows;
	rc = image_check_size(path, fmt, w, h, max_pixels, err);
	if (rc)
		return rc;
	if (st->maxval == 0)
		return gsc_err_set(err, GSC_EFORMAT,
				   "%s: damaged %s: maxval is 0", path, fmt);
	rc = image_alloc_gray(out, w, h, path, err);
	if (rc)
		return rc;
	st->row = pnm_allocrow((unsigned int)st->cols);

	for (y = 0; y < h; y++) {
		unsigned char *dst = out->px + y * w;

		pnm_readpnmrow(st->f, st->row, st->cols, st->maxval,
			       st->format);
		for (x = 0; x < w; x++) {
			const xel *p = &st->row[x];

			switch (PNM_FORMAT_TYPE(st->format)) {
			case PBM_TYPE:
				/* libnetpbm already maps PBM's 1 = black to
				 * 0, white to its PBM maxval. */
				dst[x] = PNM_GET1(*p) ? 255 : 0;
				break;
			case PGM_TYPE:
				dst[x] = (unsigned char)(((unsigned long)
					PNM_GET1(*p) * 255 + st->maxval / 2) /
					st->maxval);
				break;
			default:
				dst[x] = image_luma(PPM_GETR(*p), PPM_GETG(*p),
						    PPM_GETB(*p), st->maxval);
				break;
			}
		}
	}
	return 0;
}

static int
image_load_pnm(FILE *f, const char *path, const char *fmt, size_t max_pixels,
	       struct image_gray *out, struct gsc_err *err)
{
	struct image_pnm st;
	jmp_buf *saved = NULL;
	int rc;

	memset(&st, 0, sizeof st);
	st.f = f;

	pthread_mutex_lock(&image_pnm_lock);
	/* Initialise libnetpbm unless the program already has. */
	if (!pm_progname)
		pm_init("gsc", 0);
	image_pnm_msg[0] = '\0';
	pm_setusererrormsgfn(image_pnm_errormsg);
	pm_setusermessagefn(image_pnm_message);
	/* With a jmp_buf, libnetpbm longjmps on errors instead of exit(). */
	pm_setjmpbufsave(&st.jb, &saved);

	rc = image_pnm_decode(&st, path, fmt, max_pixels, out, err);

	pm_setjmpbuf(saved);
	pm_setusererrormsgfn(NULL);
	pm_setusermessagefn(NULL);
	if (rc == 1)
		rc = gsc_err_set(err, GSC_EFORMAT, "%s: damaged %s: %s", path,
				 fmt,
				 image_pnm_msg[0] ? image_pnm_msg
						  : "libnetpbm error");
	pthread_mutex_unlock(&image_pnm_lock);

	if (st.row)
		pnm_freerow(st.row);
	return rc;
}

/* ---- JPEG (libjpeg-turbo) ---------------------------------------------- */

/* A progressive JPEG may hold any number of scans, each a pass over the
 * whole image; libjpeg-turbo's own tools stop at this many (djpeg
 * -maxscans, TurboJPEG's TJPARAM_SCANLIMIT). */
#define IMAGE_JPEG_MAX_SCANS 500

/* As for PNG: the state the error handler longjmps out of. */
struct image_jpeg {
	struct jpeg_decompress_struct cinfo;
	struct jpeg_error_mgr jerr;
	struct jpeg_progress_mgr progress;
	int created;
	jmp_buf jb;
	JSAMPLE *row;    /* one CMYK row */
	char msg[JMSG_LENGTH_MAX];
};

static void
image_jpeg_error(j_common_ptr cinfo)
{
	struct image_jpeg *st = (struct image_jpeg *)cinfo->client_data;

	(*cinfo->err->format_message)(cinfo, st->msg);
	longjmp(st->jb, 1);
}

static void
image_jpeg_message(j_common_ptr cinfo, int level)
{
	struct image_jpeg *st = (struct image_jpeg *)cinfo->client_data;
	int code = cinfo->err->msg_code;

	/* Level -1 is a warning.  libjpeg carries on past a truncated or
	 * corrupt stream, inventing the missing pixels (gray, or zero
	 * coefficients); those warnings are errors here, since a silhouette
	 * with a made-up half is a wrong answer.  The others (stray bytes
	 * between markers, an unknown JFIF revision, an odd but complete
	 * progression) stay quiet, as do the trace messages (levels >= 0). */
	if (level < 0 &&
	    (code == JWRN_JPEG_EOF || code == JWRN_HIT_MARKER ||
	     code == JWRN_HUFF_BAD_CODE ||
#if defined(D_ARITH_CODING_SUPPORTED) || JPEG_LIB_VERSION >= 70
	     code == JWRN_ARITH_BAD_CODE ||
#endif
	     code == JWRN_MUST_RESYNC || code == JWRN_NOT_SEQUENTIAL)) {
		(*cinfo->err->format_message)(cinfo, st->msg);
		longjmp(st->jb, 1);
	}
}

static void
image_jpeg_progress(j_common_ptr cinfo)
{
	j_decompress_ptr d = (j_decompress_ptr)cinfo;

	if (d->input_scan_number > IMAGE_JPEG_MAX_SCANS) {
		struct image_jpeg *st = (struct image_jpeg *)cinfo->client_data;

		snprintf(st->msg, sizeof st->msg,
			 "more than %d progressive scans", IMAGE_JPEG_MAX_SCANS);
		longjmp(st->jb, 1);
	}
}

/* Returns 0, a GSC_E* code (message in err), or 1 after a libjpeg error (the
 * message in st->msg). */
static int
image_jpeg_decode(struct image_jpeg *st, FILE *f, const char *path,
		  size_t max_pixels, struct image_gray *out,
		  struct gsc_err *err)
{
	struct jpeg_decompress_struct *ci = &st->cinfo;
	size_t w, h, x, y;
	int rc, cmyk;

	if (setjmp(st->jb))
		return 1;
	jpeg_create_decompress(ci);
	st->created = 1;
	ci->client_data = st;
	ci->progress = &st->progress;
	jpeg_stdio_src(ci, f);
	jpeg_read_header(ci, TRUE);
	w = ci->image_width;
	h = ci->image_height;
	rc = image_check_size(path, "JPEG", w, h, max_pixels, err);
	if (rc)
		return rc;
	/* libjpeg's working memory (the whole coefficient buffer of a
	 * progressive file, 2 bytes a sample) within a bound of the pixels;
	 * past it libjpeg fails rather than allocating. */
	ci->mem->max_memory_to_use =
		8 * w * h < (size_t)LONG_MAX - (1L << 24)
			? (long)(8 * w * h + (1L << 24))
			: LONG_MAX;

	/* libjpeg reduces gray, YCbCr and RGB files to gray itself (Y is the
	 * Rec. 601 luma); CMYK and YCCK it only gives as CMYK. */
	cmyk = ci->jpeg_color_space == JCS_CMYK ||
	       ci->jpeg_color_space == JCS_YCCK;
	ci->out_color_space = cmyk ? JCS_CMYK : JCS_GRAYSCALE;
	jpeg_start_decompress(ci);
	if ((size_t)ci->output_width != w || (size_t)ci->output_height != h ||
	    ci->output_components != (cmyk ? 4 : 1))
		return gsc_err_set(err, GSC_EFORMAT,
				   "%s: damaged JPEG: unexpected pixel layout "
				   "(%d components)", path,
				   ci->output_components);
	rc = image_alloc_gray(out, w, h, path, err);
	if (rc)
		return rc;
	if (cmyk && !(st->row = malloc(4 * w)))
		return gsc_err_set(err, GSC_ENOMEM, "%s: out of memory", path);
	for (y = 0; y < h; y++) {
		JSAMPROW dst = cmyk ? st->row : out->px + y * w;

		if (jpeg_read_scanlines(ci, &dst, 1) != 1)
			return gsc_err_set(err, GSC_EFORMAT,
					   "%s: damaged JPEG: row %zu missing",
					   path, y);
		if (!cmyk)
			continue;
		for (x = 0; x < w; x++) {
			const JSAMPLE *p = st->row + 4 * x;
			unsigned long c = p[0], m = p[1], yy = p[2], k = p[3];

			/* Adobe's files (the APP14 marker) store the inks
			 * inverted, 255 = no ink; others store them plain. */
			if (!ci->saw_Adobe_marker) {
				c = 255 - c;
				m = 255 - m;
				yy = 255 - yy;
				k = 255 - k;
			}
			out->px[y * w + x] = image_luma(c * k, m * k, yy * k,
							255 * 255);
		}
	}
	jpeg_finish_decompress(ci);
	return 0;
}

static int
image_load_jpeg(FILE *f, const char *path, size_t max_pixels,
		struct image_gray *out, struct gsc_err *err)
{
	struct image_jpeg *st;
	int rc;

	/* On the heap: the decompressor and the jmp_buf are large. */
	if (!(st = calloc(1, sizeof *st)))
		return gsc_err_set(err, GSC_ENOMEM, "%s: out of memory", path);
	st->cinfo.err = jpeg_std_error(&st->jerr);
	st->jerr.error_exit = image_jpeg_error;
	st->jerr.emit_message = image_jpeg_message;
	st->progress.progress_monitor = image_jpeg_progress;
	/* client_data before create, for errors raised during creation. */
	st->cinfo.client_data = st;
	rc = image_jpeg_decode(st, f, path, max_pixels, out, err);
	if (rc == 1)
		rc = gsc_err_set(err, GSC_EFORMAT, "%s: damaged JPEG: %s", path,
				 st->msg);
	if (st->created)
		jpeg_destroy_decompress(&st->cinfo);
	free(st->row);
	free(st);
	return rc;
}

/* ---- TIFF (libtiff) ---------------------------------------------------- */

/* libtiff reads through these procedures on the caller's stream (which
 * may be a memory stream without a file descriptor); errors and warnings
 * go to per-file handlers (libtiff >= 4.5), never to stderr. */
struct image_tiff {
	FILE *f;
	const char *path;
	int errors;
	char msg[200];
};

static tmsize_t
image_tiff_read(thandle_t h, void *buf, tmsize_t n)
{
	struct image_tiff *st = h;

	return n < 0 ? -1 : (tmsize_t)fread(buf, 1, (size_t)n, st->f);
}

static tmsize_t
image_tiff_write(thandle_t h, void *buf, tmsize_t n)
{
	(void)h;
	(void)buf;
	(void)n;
	return -1;
}

static toff_t
image_tiff_seek(thandle_t h, toff_t off, int whence)
{
	struct image_tiff *st = h;

	if (off > (toff_t)INT64_MAX ||
	    fseeko(st->f, (off_t)off, whence) != 0)
		return (toff_t)-1;
	return (toff_t)ftello(st->f);
}

static int
image_tiff_close(thandle_t h)
{
	(void)h;
	return 0;
}

static toff_t
image_tiff_size(thandle_t h)
{
	struct image_tiff *st = h;
	off_t here = ftello(st->f), end;

	if (here < 0 || fseeko(st->f, 0, SEEK_END) != 0)
		return 0;
	end = ftello(st->f);
	if (fseeko(st->f, here, SEEK_SET) != 0 || end < 0)
		return 0;
	return (toff_t)end;
}

static int
image_tiff_map(thandle_t h, void **base, toff_t *size)
{
	(void)h;
	(void)base;
	(void)size;
	return 0;
}

static void
image_tiff_unmap(thandle_t h, void *base, toff_t size)
{
	(void)h;
	(void)base;
	(void)size;
}

static int
image_tiff_error(TIFF *tif, void *user, const char *module, const char *fmt,
		 va_list ap)
{
	struct image_tiff *st = user;

	(void)tif;
	(void)module;
	/* The first message is the specific one.  libtiff starts some with
	 * the file's name, which the gsc_err message gives already. */
	if (!st->errors++) {
		size_t k = strlen(st->path);

		vsnprintf(st->msg, sizeof st->msg, fmt, ap);
		if (!strncmp(st->msg, st->path, k) && st->msg[k] == ':' &&
		    st->msg[k + 1] == ' ')
			memmove(st->msg, st->msg + k + 2,
				strlen(st->msg + k + 2) + 1);
	}
	return 1; /* handled: libtiff's global handlers stay silent */
}

static int
image_tiff_warning(TIFF *tif, void *user, const char *module, const char *fmt,
		   va_list ap)
{
	/* Unknown tags and the like do not affect a silhouette. */
	(void)tif;
	(void)user;
	(void)module;
	(void)fmt;
	(void)ap;
	return 1;
}

static int
image_load_tiff(FILE *f, const char *path, size_t max_pixels,
		struct image_gray *out, struct gsc_err *err)
{
	struct image_tiff st;
	TIFFOpenOptions *opts;
	TIFF *tif = NULL;
	TIFFRGBAImage img;
	int have_img = 0, rc = 0;
	uint32_t tw = 0, th = 0, band = 0, r0, rows;
	uint32_t *raster = NULL;
	char emsg[1024] = "";
	size_t w, h, i, n;
	int flip;

	memset(&st, 0, sizeof st);
	st.f = f;
	st.path = path;
	if (!(opts = TIFFOpenOptionsAlloc()))
		return gsc_err_set(err, GSC_ENOMEM, "%s: out of memory", path);
	TIFFOpenOptionsSetErrorHandlerExtR(opts, image_tiff_error, &st);
	TIFFOpenOptionsSetWarningHandlerExtR(opts, image_tiff_warning, &st);
	/* No single allocation of libtiff's (a strip, a tile, a table) beyond
	 * what the largest image within the limit could need: 16 bytes a
	 * pixel (four 32-bit samples), so that a header claiming thousands of
	 * samples a pixel fails instead of allocating. */
	TIFFOpenOptionsSetMaxSingleMemAlloc(
		opts, (tmsize_t)(16 * max_pixels + (1 << 20)));
	/* "m": read through image_tiff_read, never a memory map. */
	tif = TIFFClientOpenExt(path, "rm", &st, image_tiff_read,
				image_tiff_write, image_tiff_seek,
				image_tiff_close, image_tiff_size,
				image_tiff_map, image_tiff_unmap, opts);
	TIFFOpenOptionsFree(opts);
	if (!tif)
		goto damaged;

	/* The first directory (page) only; the others are not read. */
	if (!TIFFGetField(tif, TIFFTAG_IMAGEWIDTH, &tw) ||
	    !TIFFGetField(tif, TIFFTAG_IMAGELENGTH, &th)) {
		rc = gsc_err_set(err, GSC_EFORMAT,
				 "%s: damaged TIFF: no image size", path);
		goto out;
	}
	w = tw;
	h = th;
	rc = image_check_size(path, "TIFF", w, h, max_pixels, err);
	if (rc)
		goto out;
	/* libtiff's RGBA interface turns every photometric it knows (gray,
	 * palette, RGB, CMYK, YCbCr, CIE L*a*b*, 1 to 16 bits a sample, with
	 * or without alpha) into 8-bit RGBA. */
	if (!TIFFRGBAImageOK(tif, emsg) ||
	    !TIFFRGBAImageBegin(&img, tif, 1, emsg)) {
		rc = gsc_err_set(err, GSC_EFORMAT, "%s: unsupported TIFF: %s",
				 path, st.errors ? st.msg : emsg);
		goto out;
	}
	have_img = 1;
	img.req_orientation = ORIENTATION_TOPLEFT;
	if ((size_t)img.width != w || (size_t)img.height != h) {
		rc = gsc_err_set(err, GSC_EFORMAT,
				 "%s: damaged TIFF: inconsistent size", path);
		goto out;
	}
	/* Decoded a band of rows at a time (whole strips or rows of tiles,
	 * at least 64 rows), so that the RGBA buffer is a band, not the
	 * image.  libtiff flips a bottom-up file (orientations 3, 4, 7 and
	 * 8; the others are upright) within the band it is asked for, so a
	 * band of file rows r0.. lands at picture row h - r0 - rows. */
	if (TIFFIsTiled(tif)) {
		if (!TIFFGetField(tif, TIFFTAG_TILELENGTH, &band))
			band = th;
	} else if (!TIFFGetFieldDefaulted(tif, TIFFTAG_ROWSPERSTRIP, &band)) {
		band = th;
	}
	if (band == 0 || band > th)
		band = th;
	if (band < 64)
		band *= (64 + band - 1) / band;
	if (band > th)
		band = th;
	flip = img.orientation == ORIENTATION_BOTRIGHT ||
	       img.orientation == ORIENTATION_BOTLEFT ||
	       img.orientation == ORIENTATION_RIGHTBOT ||
	       img.orientation == ORIENTATION_LEFTBOT;
	rc = image_alloc_gray(out, w, h, path, err);
	if (rc)
		goto out;
	if (w > SIZE_MAX / 4 / band || !(raster = malloc(w * band * 4))) {
		rc = gsc_err_set(err, GSC_ENOMEM,
				 "%s: out of memory for a %zux%zu image", path,
				 w, h);
		goto out;
	}
	for (r0 = 0; r0 < th; r0 += rows) {
		unsigned char *dst;

		rows = th - r0 < band ? th - r0 : band;
		img.row_offset = (int)r0;
		/* stop_on_error = 1: a strip that cannot be read fails the
		 * image. */
		if (!TIFFRGBAImageGet(&img, raster, tw, rows) || st.errors)
			goto damaged;
		dst = out->px + (size_t)(flip ? th - r0 - rows : r0) * w;
		n = (size_t)rows * w;
		for (i = 0; i < n; i++) {
			uint32_t p = raster[i];

			dst[i] = TIFFGetA(p) < 128
					 ? 0
					 : image_luma(TIFFGetR(p), TIFFGetG(p),
						      TIFFGetB(p), 255);
		}
	}
	goto out;

damaged:
	rc = gsc_err_set(err, GSC_EFORMAT, "%s: damaged TIFF: %s", path,
			 st.errors ? st.msg : "cannot decode the image");
out:
	if (have_img)
		TIFFRGBAImageEnd(&img);
	if (tif)
		TIFFClose(tif);
	free(raster);
	return rc;
}

/* ---- WebP (libwebp) ---------------------------------------------------- */

/* The header is parsed from this much of the start of the file (a VP8X,
 * VP8 or VP8L header is within its first 30 bytes). */
#define IMAGE_WEBP_HEAD 4096

static const char *
image_webp_status(VP8StatusCode s)
{
	switch (s) {
	case VP8_STATUS_OUT_OF_MEMORY: return "out of memory";
	case VP8_STATUS_INVALID_PARAM: return "invalid parameter";
	case VP8_STATUS_BITSTREAM_ERROR: return "bitstream error";
	case VP8_STATUS_UNSUPPORTED_FEATURE: return "unsupported feature";
	case VP8_STATUS_SUSPENDED: return "suspended";
	case VP8_STATUS_USER_ABORT: return "aborted";
	case VP8_STATUS_NOT_ENOUGH_DATA: return "truncated file";
	default: return "decoding failed";
	}
}

static int
image_load_webp(FILE *f, const char *path, size_t max_pixels,
		struct image_gray *out, struct gsc_err *err)
{
	WebPDecoderConfig config;
	VP8StatusCode s;
	unsigned char *data = NULL, *rgba = NULL;
	size_t n, len, cap, w, h;
	uint32_t riff;
	int rc = 0;

	if (!WebPInitDecoderConfig(&config))
		return gsc_err_set(err, GSC_EFORMAT,
				   "%s: WebP: libwebp version mismatch", path);
	/* The header first, so that the size is checked before the file (or
	 * any pixel) is held in memory. */
	if (!(data = malloc(IMAGE_WEBP_HEAD)))
		return gsc_err_set(err, GSC_ENOMEM, "%s: out of memory", path);
	len = fread(data, 1, IMAGE_WEBP_HEAD, f);
	s = WebPGetFeatures(data, len, &config.input);
	if (s != VP8_STATUS_OK) {
		rc = gsc_err_set(err, GSC_EFORMAT, "%s: damaged WebP: %s", path,
				 image_webp_status(s));
		goto out;
	}
	w = (size_t)config.input.width;
	h = (size_t)config.input.height;
	rc = image_check_size(path, "WebP", w, h, max_pixels, err);
	if (rc)
		goto out;
	if (config.input.has_animation) {
		rc = gsc_err_set(err, GSC_EFORMAT,
				 "%s: animated WebP is not supported (save "
				 "one frame as a still image)", path);
		goto out;
	}

	/* The whole RIFF chunk: its size is in the header (bytes 4..7, little
	 * endian), and no more than the pixels could take compressed (8
	 * bytes a pixel, plus 16 MiB of metadata); trailing bytes are not
	 * read. */
	riff = (uint32_t)data[4] | (uint32_t)data[5] << 8 |
	       (uint32_t)data[6] << 16 | (uint32_t)data[7] << 24;
	cap = (size_t)riff + 8;
	if (cap > 8 * w * h + ((size_t)1 << 24)) {
		rc = gsc_err_set(err, GSC_EFORMAT,
				 "%s: damaged WebP: a %zu-byte file for %zux%zu "
				 "pixels", path, cap, w, h);
		goto out;
	}
	if (cap > len) {
		unsigned char *d = realloc(data, cap);

		if (!d) {
			rc = gsc_err_set(err, GSC_ENOMEM, "%s: out of memory",
					 path);
			goto out;
		}
		data = d;
		len += fread(data + len, 1, cap - len, f);
	}
	if (len > cap)
		len = cap;

	n = w * h;
	if (n > SIZE_MAX / 4 || !(rgba = malloc(4 * n))) {
		rc = gsc_err_set(err, GSC_ENOMEM,
				 "%s: out of memory for a %zux%zu image", path,
				 w, h);
		goto out;
	}
	config.output.colorspace = MODE_RGBA;
	config.output.is_external_memory = 1;
	config.output.u.RGBA.rgba = rgba;
	config.output.u.RGBA.stride = (int)(4 * w);
	config.output.u.RGBA.size = 4 * n;
	s = WebPDecode(data, len, &config);
	WebPFreeDecBuffer(&config.output);
	if (s != VP8_STATUS_OK) {
		rc = gsc_err_set(err, GSC_EFORMAT, "%s: damaged WebP: %s", path,
				 image_webp_status(s));
		goto out;
	}
	image_rgba_gray(rgba, n, rgba);
	out->px = rgba;
	out->w = w;
	out->h = h;
	rgba = NULL;
	{
		unsigned char *px = realloc(out->px, n);

		if (px)
			out->px = px;
	}
out:
	free(data);
	free(rgba);
	return rc;
}

/* ---- BMP (stb_image, libstb) ------------------------------------------- */

/* The DIB header sizes stb_image's BMP decoder knows (BITMAPCOREHEADER,
 * BITMAPINFOHEADER, the two V3 variants, V4, V5).  A file is handed to
 * stb_image only if it starts "BM" and has one of them, which is exactly
 * stb_image's own BMP test: so it decodes as BMP, never as one of the
 * other formats libstb carries (libstb's loader tries them all in turn). */
static int
image_bmp_header_known(unsigned long sz)
{
	return sz == 12 || sz == 40 || sz == 56 || sz == 108 || sz == 124;
}

struct image_bmp {
	FILE *f;
	int past_end;  /* stb_image asked for bytes after the end */
};

static int
image_bmp_read(void *user, char *data, int size)
{
	struct image_bmp *st = user;
	size_t n = fread(data, 1, (size_t)size, st->f);

	/* stb_image reads ahead in blocks, so a short read is normal at the
	 * end; a read that gets nothing means it needed bytes the file does
	 * not have (it would carry on with zeros). */
	if (n == 0 && size > 0)
		st->past_end = 1;
	return (int)n;
}

static void
image_bmp_skip(void *user, int n)
{
	struct image_bmp *st = user;

	if (fseek(st->f, n, SEEK_CUR) != 0)
		st->past_end = 1;
}

static int
image_bmp_eof(void *user)
{
	struct image_bmp *st = user;

	return feof(st->f) || ferror(st->f);
}

static int
image_load_bmp(FILE *f, const char *path, size_t max_pixels,
	       struct image_gray *out, struct gsc_err *err)
{
	const stbi_io_callbacks cb = {image_bmp_read, image_bmp_skip,
				      image_bmp_eof};
	struct image_bmp st = {f, 0};
	unsigned char head[18], *rgba = NULL;
	unsigned long hsz;
	int iw, ih, comp, rc = 0;
	size_t w, h;

	if (fread(head, 1, sizeof head, f) != sizeof head)
		return gsc_err_set(err, GSC_EFORMAT,
				   "%s: damaged BMP: truncated header", path);
	hsz = (unsigned long)head[14] | (unsigned long)head[15] << 8 |
	      (unsigned long)head[16] << 16 | (unsigned long)head[17] << 24;
	if (!image_bmp_header_known(hsz))
		return gsc_err_set(err, GSC_EFORMAT,
				   "%s: unsupported BMP: header of %lu bytes",
				   path, hsz);
	rewind(f);
	/* stb_image's BMP info gives a top-down file's height as stored,
	 * negative (its loader takes the absolute value). */
	if (!stbi_info_from_callbacks(&cb, &st, &iw, &ih, &comp) || iw <= 0 ||
	    ih == 0 || ih == INT_MIN || st.past_end) {
		const char *why = stbi_failure_reason();

		return gsc_err_set(err, GSC_EFORMAT, "%s: damaged BMP: %s",
				   path, st.past_end ? "truncated header"
				   : why ? why : "bad header");
	}
	w = (size_t)iw;
	h = (size_t)(ih < 0 ? -ih : ih);
	rc = image_check_size(path, "BMP", w, h, max_pixels, err);
	if (rc)
		return rc;
	rewind(f);
	/* Four channels asked for: stb_image's alpha (32-bit files whose
	 * alpha is not all zero), and the luma computed here as for the
	 * other formats. */
	rgba = stbi_load_from_callbacks(&cb, &st, &iw, &ih, &comp, 4);
	if (!rgba || st.past_end || (size_t)iw != w || (size_t)ih != h) {
		const char *why = stbi_failure_reason();

		rc = gsc_err_set(err, GSC_EFORMAT, "%s: damaged BMP: %s", path,
				 rgba || st.past_end ? "truncated file"
				 : why ? why : "cannot decode the image");
		goto out;
	}
	rc = image_alloc_gray(out, w, h, path, err);
	if (rc)
		goto out;
	image_rgba_gray(rgba, w * h, out->px);
out:
	stbi_image_free(rgba);
	return rc;
}

/* ---- binarisation ------------------------------------------------------ */

/* Otsu's threshold (Otsu 1979, "A threshold selection method from
 * gray-level histograms"): the level t that maximises the between-class
 * variance w0 w1 (mu0 - mu1)^2 of the split "<= t" / "> t" of the
 * histogram.  Returns the first bright level, t + 1.  Where a range of t
 * gives the same split (no pixel between two levels a < b, as in a
 * two-level image) the middle of the range is taken, so that a clean 0/255
 * image splits at 128 as the border rule does. */
static unsigned
image_otsu(const struct image_gray *g)
{
	size_t hist[256] = {0}, i, n = g->w * g->h;
	double sum = 0, sum0 = 0, w0 = 0, best = -1;
	unsigned t, lo = 0, hi = 0;

	for (i = 0; i < n; i++)
		hist[g->px[i]]++;
	for (t = 0; t < 256; t++)
		sum += (double)t * (double)hist[t];
	for (t = 0; t < 255; t++) {
		double w1, d, v;

		w0 += (double)hist[t];
		sum0 += (double)t * (double)hist[t];
		w1 = (double)n - w0;
		if (w0 == 0 || w1 == 0)
			continue;
		d = sum0 / w0 - (sum - sum0) / w1;
		v = w0 * w1 * d * d;
		/* The same split gives the same sums, so the same v to the
		 * bit: equality is exact, not a tolerance. */
		if (v > best) {
			best = v;
			lo = hi = t;
		} else if (v == best && hi + 1 == t) {
			hi = t;
		}
	}
	/* A single gray level: no split; every pixel then falls on one side
	 * and the mask is empty (or full), as with the border rule. */
	if (best < 0)
		return IMAGE_BRIGHT;
	return (lo + hi) / 2 + 1;
}

/* Binarises g in place and hands its pixels over to the mask *out (g->px is
 * NULL afterwards). */
static int
image_binarise(struct image_gray *g, const struct gsc_load_opts *o,
	       const char *path, struct gsc_mask **out, struct gsc_err *err)
{
	struct gsc_mask *m;
	size_t x, y, i, n, bright = 0, border = 0, fg = 0;
	unsigned char bg_bright;
	unsigned level = o->binarise == GSC_BINARISE_OTSU ? image_otsu(g)
							  : IMAGE_BRIGHT;

	/* Border pixels, each once, also for 1-pixel-wide or -high images. */
	for (x = 0; x < g->w; x++) {
		bright += g->px[x] >= level;
		border++;
		if (g->h > 1) {
			bright += g->px[(g->h - 1) * g->w + x] >= level;
			border++;
		}
	}
	for (y = 1; y + 1 < g->h; y++) {
		bright += g->px[y * g->w] >= level;
		border++;
		if (g->w > 1) {
			bright += g->px[y * g->w + g->w - 1] >= level;
			border++;
		}
	}
	/* A tie makes dark the background. */
	bg_bright = bright > border - bright;

	n = g->w * g->h;
	for (i = 0; i < n; i++) {
		unsigned char is_bright = g->px[i] >= level;

		g->px[i] = (unsigned char)((is_bright != bg_bright) ^ !!o->invert);
		fg += g->px[i];
	}
	if (fg == 0)
		return gsc_err_set(err, GSC_EEMPTY,
				   "%s: empty mask (no shape pixels)", path);
	if (!(m = malloc(sizeof *m)))
		return gsc_err_set(err, GSC_ENOMEM, "%s: out of memory", path);
	m->w = g->w;
	m->h = g->h;
	m->px = g->px;
	g->px = NULL;
	*out = m;
	return 0;
}

int
image_load_stream(FILE *f, const char *path, const struct gsc_load_opts *o,
		  struct gsc_mask **out, struct gsc_err *err)
{
	struct gsc_load_opts defaults;
	struct image_gray g = {0, 0, NULL};
	unsigned char magic[12];
	size_t n, max_pixels;
	int rc;

	*out = NULL;
	if (!o) {
		gsc_load_opts_init(&defaults);
		o = &defaults;
	}
	max_pixels = o->max_pixels;
	if (max_pixels > GSC_MAX_SIDE * GSC_MAX_SIDE)
		max_pixels = GSC_MAX_SIDE * GSC_MAX_SIDE;
	n = fread(magic, 1, sizeof magic, f);
	if (ferror(f)) {
		rc = gsc_err_set(err, GSC_EIO, "%s: cannot read: %s", path,
				 strerror(errno));
		goto out;
	}
	if (fseek(f, 0, SEEK_SET) != 0) {
		rc = gsc_err_set(err, GSC_EIO, "%s: cannot seek: %s", path,
				 strerror(errno));
		goto out;
	}

	if (n >= 8 && png_sig_cmp(magic, 0, 8) == 0)
		rc = image_load_png(f, path, max_pixels, &g, err);
	else if (n >= 6 && (memcmp(magic, "GIF87a", 6) == 0 ||
			    memcmp(magic, "GIF89a", 6) == 0))
		rc = image_load_gif(f, path, max_pixels, &g, err);
	else if (n >= 3 && magic[0] == 0xff && magic[1] == 0xd8 &&
		 magic[2] == 0xff)
		rc = image_load_jpeg(f, path, max_pixels, &g, err);
	else if (n >= 4 && (memcmp(magic, "II*\0", 4) == 0 ||
			    memcmp(magic, "MM\0*", 4) == 0 ||
			    memcmp(magic, "II+\0", 4) == 0 ||
			    memcmp(magic, "MM\0+", 4) == 0))
		rc = image_load_tiff(f, path, max_pixels, &g, err);
	else if (n >= 12 && memcmp(magic, "RIFF", 4) == 0 &&
		 memcmp(magic + 8, "WEBP", 4) == 0)
		rc = image_load_webp(f, path, max_pixels, &g, err);
	else if (n >= 2 && magic[0] == 'B' && magic[1] == 'M')
		rc = image_load_bmp(f, path, max_pixels, &g, err);
	else if (n >= 2 && magic[0] == 'P' && magic[1] >= '1' &&
		 magic[1] <= '6')
		rc = image_load_pnm(f, path,
				    magic[1] == '1' || magic[1] == '4' ? "PBM"
				    : magic[1] == '2' || magic[1] == '5'
					    ? "PGM"
					    : "PPM",
				    max_pixels, &g, err);
	else
		rc = gsc_err_set(err, GSC_EFORMAT,
				 "%s: not a PNG, GIF, JPEG, TIFF, BMP, WebP, "
				 "PBM, PGM or PPM image", path);
	/* A decoder sees a failing read as a short file; say what it was. */
	if (rc == GSC_EFORMAT && ferror(f))
		rc = gsc_err_set(err, GSC_EIO, "%s: read error", path);
	if (rc)
		goto out;

	rc = image_binarise(&g, o, path, out, err);
out:
	free(g.px);
	return rc;
}

int
gsc_mask_load(const char *path, const struct gsc_load_opts *o,
	      struct gsc_mask **out, struct gsc_err *err)
{
	FILE *f;
	int rc;

	assert(path && out);
	*out = NULL;
	if ((rc = gsc_input_open(path, &f, err)))
		return rc;
	rc = image_load_stream(f, path, o, out, err);
	fclose(f);
	return rc;
}
