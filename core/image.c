/* image.c: loads PNG, GIF and netpbm images through their own libraries and
 * binarises them into a gsc_mask, taking the background from the image
 * border.  Every decoder only produces 8-bit gray; the binarisation is shared.
 *
 * Decoding.  Each decoder turns the file into gray levels 0 (black) ..255
 * (white); anything transparent (PNG alpha < 128, the GIF transparent colour
 * index) becomes 0.  Colour is reduced with the Rec. 601 luma weights
 * (libpng's default for PNG, the same weights by hand for GIF and PPM).  A GIF
 * is rendered as its first frame on the logical screen, the area outside the
 * frame painted with the screen background colour.  Only the first image of a
 * GIF is decoded (record by record, so that its size is checked before giflib
 * allocates anything).
 *
 * Binarisation.  A pixel is bright when its gray level is >= 128.  The
 * background is whichever of bright/dark is the majority among the border
 * pixels (each counted once; a tie makes dark the background), the shape is
 * everything else, and invert swaps the two.  This accepts both white-on-black
 * silhouettes and black-on-white drawings (the Kimia sets) without a flag.
 *
 * Library quirks handled here: libpng and libnetpbm report errors by longjmp
 * (libnetpbm calls exit() unless given a jmp_buf) and print to stderr unless
 * given handlers; both are silenced and their message is carried into the
 * gsc_err.  libnetpbm keeps its handlers in globals, so its use is serialised
 * by a mutex.
 *
 * Bounds.  The size in the header is checked against the caller's pixel
 * limit before any pixel buffer exists (a 39-byte GIF can declare a
 * 16384 x 13056 screen).  Memory is one gray byte a pixel, binarised in
 * place into the mask; PNG rows with alpha go through a one-row buffer
 * unless the file is interlaced (then libpng needs the whole image, two
 * bytes a pixel). */
#include <assert.h>
#include <errno.h>
#include <pthread.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <gif_lib.h>
#include <netpbm/pnm.h>
#include <png.h>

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

/* ---- binarisation ------------------------------------------------------ */

/* Binarises g in place and hands its pixels over to the mask *out (g->px is
 * NULL afterwards). */
static int
image_binarise(struct image_gray *g, int invert, const char *path,
	       struct gsc_mask **out, struct gsc_err *err)
{
	struct gsc_mask *m;
	size_t x, y, i, n, bright = 0, border = 0, fg = 0;
	unsigned char bg_bright;

	/* Border pixels, each once, also for 1-pixel-wide or -high images. */
	for (x = 0; x < g->w; x++) {
		bright += g->px[x] >= IMAGE_BRIGHT;
		border++;
		if (g->h > 1) {
			bright += g->px[(g->h - 1) * g->w + x] >= IMAGE_BRIGHT;
			border++;
		}
	}
	for (y = 1; y + 1 < g->h; y++) {
		bright += g->px[y * g->w] >= IMAGE_BRIGHT;
		border++;
		if (g->w > 1) {
			bright += g->px[y * g->w + g->w - 1] >= IMAGE_BRIGHT;
			border++;
		}
	}
	/* A tie makes dark the background. */
	bg_bright = bright > border - bright;

	n = g->w * g->h;
	for (i = 0; i < n; i++) {
		unsigned char is_bright = g->px[i] >= IMAGE_BRIGHT;

		g->px[i] = (unsigned char)((is_bright != bg_bright) ^ !!invert);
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
	unsigned char magic[8];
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
				 "%s: not a PNG, GIF, PGM or PBM image", path);
	/* A decoder sees a failing read as a short file; say what it was. */
	if (rc == GSC_EFORMAT && ferror(f))
		rc = gsc_err_set(err, GSC_EIO, "%s: read error", path);
	if (rc)
		goto out;

	rc = image_binarise(&g, o->invert, path, out, err);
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
