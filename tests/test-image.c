/* test-image.c: image loading and boundary tracing.  Every format decodes to
 * the same mask, the border decides the background, the largest component is
 * traced counter-clockwise, and damaged files fail cleanly and quietly.
 * Fixtures are written into a fresh temporary directory; an optional first
 * argument seeds the randomised tracing test. */
#include <dirent.h>
#include <fcntl.h>
#include <inttypes.h>
#include <stdint.h>
#include <stdio.h> /* before jpeglib.h, which uses FILE */
#include <sys/stat.h>
#include <unistd.h>

#include <gif_lib.h>
#include <jpeglib.h>
#include <png.h>
#include <tiffio.h>
#include <webp/encode.h>

#include "gsc-contour.h"
#include "test.h"

#define PATH_LEN 4200

/* The test shape: a 20x10 rectangle with a triangular bump on top, on a
 * 40x30 canvas. */
#define SW 40
#define SH 30

static char tmpdir[2048];

static void
tpath(char *buf, const char *name)
{
	snprintf(buf, PATH_LEN, "%s/%s", tmpdir, name);
}

static int
shape_at(size_t x, size_t y)
{
	if (x >= 10 && x < 30 && y >= 12 && y < 22)
		return 1;
	if (y >= 7 && y < 12) {
		size_t k = 11 - y;
		return x >= 15 + k && x < 25 - k;
	}
	return 0;
}

/* ---- fixture writers ---------------------------------------------------- */

enum png_kind {
	PNG_GRAY8,
	PNG_GRAY16,
	PNG_GRAY1,
	PNG_GRAY8_ADAM7,
	PNG_PALETTE4_TRNS,
	PNG_RGBA,
	PNG_RGBA_ADAM7, /* alpha, interlaced: decoded whole, not row by row */
};

static void
write_png(const char *path, size_t w, size_t h, const unsigned char *gray,
	  enum png_kind kind)
{
	FILE *f = fopen(path, "wb");
	require(f);
	png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL,
						  NULL, NULL);
	png_infop info = png ? png_create_info_struct(png) : NULL;
	require(png && info);
	int rgba = kind == PNG_RGBA || kind == PNG_RGBA_ADAM7;
	size_t bpp = kind == PNG_GRAY16 ? 2 : rgba ? 4 : 1;
	unsigned char *buf = malloc(w * h * bpp);
	png_bytep *rows = malloc(h * sizeof *rows);
	require(buf && rows);
	if (setjmp(png_jmpbuf(png))) {
		fprintf(stderr, "writing %s failed\n", path);
		exit(1);
	}
	png_init_io(png, f);
	switch (kind) {
	case PNG_GRAY8:
	case PNG_GRAY8_ADAM7:
		png_set_IHDR(png, info, (png_uint_32)w, (png_uint_32)h, 8,
			     PNG_COLOR_TYPE_GRAY,
			     kind == PNG_GRAY8_ADAM7 ? PNG_INTERLACE_ADAM7
						     : PNG_INTERLACE_NONE,
			     PNG_COMPRESSION_TYPE_DEFAULT,
			     PNG_FILTER_TYPE_DEFAULT);
		break;
	case PNG_GRAY16:
		png_set_IHDR(png, info, (png_uint_32)w, (png_uint_32)h, 16,
			     PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE,
			     PNG_COMPRESSION_TYPE_DEFAULT,
			     PNG_FILTER_TYPE_DEFAULT);
		break;
	case PNG_GRAY1:
		png_set_IHDR(png, info, (png_uint_32)w, (png_uint_32)h, 1,
			     PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE,
			     PNG_COMPRESSION_TYPE_DEFAULT,
			     PNG_FILTER_TYPE_DEFAULT);
		break;
	case PNG_PALETTE4_TRNS: {
		/* Index 0 is white but fully transparent, so it must read as
		 * dark; index 1 is an opaque light yellow, index 2 dark red. */
		png_color pal[3] = {{255, 255, 255}, {250, 240, 120}, {90, 0, 0}};
		png_byte alpha[1] = {0};
		png_set_IHDR(png, info, (png_uint_32)w, (png_uint_32)h, 4,
			     PNG_COLOR_TYPE_PALETTE, PNG_INTERLACE_NONE,
			     PNG_COMPRESSION_TYPE_DEFAULT,
			     PNG_FILTER_TYPE_DEFAULT);
		png_set_PLTE(png, info, pal, 3);
		png_set_tRNS(png, info, alpha, 1, NULL);
		break;
	}
	case PNG_RGBA:
	case PNG_RGBA_ADAM7:
		png_set_IHDR(png, info, (png_uint_32)w, (png_uint_32)h, 8,
			     PNG_COLOR_TYPE_RGB_ALPHA,
			     kind == PNG_RGBA_ADAM7 ? PNG_INTERLACE_ADAM7
						    : PNG_INTERLACE_NONE,
			     PNG_COMPRESSION_TYPE_DEFAULT,
			     PNG_FILTER_TYPE_DEFAULT);
		break;
	}
	png_write_info(png, info);
	if (kind == PNG_GRAY1 || kind == PNG_PALETTE4_TRNS)
		png_set_packing(png);
	if (kind == PNG_GRAY8_ADAM7 || kind == PNG_RGBA_ADAM7)
		png_set_interlace_handling(png);
	for (size_t i = 0; i < w * h; i++) {
		unsigned char g = gray[i];
		int bright = g >= 128;
		switch (kind) {
		case PNG_GRAY8:
		case PNG_GRAY8_ADAM7:
			buf[i] = g;
			break;
		case PNG_GRAY16:
			buf[2 * i] = g;
			buf[2 * i + 1] = (unsigned char)(g ^ 0x5a);
			break;
		case PNG_GRAY1:
			buf[i] = (unsigned char)bright;
			break;
		case PNG_PALETTE4_TRNS:
			/* Dark pixels alternate between transparent white and
			 * dark red. */
			buf[i] = bright ? 1 : (i % 2 ? 2 : 0);
			break;
		case PNG_RGBA:
		case PNG_RGBA_ADAM7:
			/* Dark pixels are transparent white, bright ones
			 * opaque light blue. */
			buf[4 * i] = bright ? 200 : 255;
			buf[4 * i + 1] = bright ? 220 : 255;
			buf[4 * i + 2] = 255;
			buf[4 * i + 3] = bright ? 255 : 0;
			break;
		}
	}
	for (size_t y = 0; y < h; y++)
		rows[y] = buf + y * w * bpp;
	png_write_image(png, rows);
	png_write_end(png, NULL);
	png_destroy_write_struct(&png, &info);
	require(fclose(f) == 0);
	free(buf);
	free(rows);
}

enum gif_kind { GIF_FULL, GIF_OFFSET, GIF_INTERLACED, GIF_TRANSPARENT };

static void
write_gif(const char *path, size_t w, size_t h, const unsigned char *gray,
	  enum gif_kind kind)
{
	/* 0 black, 1 white, 2 blue (dark), 3 pink (bright). */
	GifColorType colors[4] = {
		{0, 0, 0}, {255, 255, 255}, {40, 40, 200}, {255, 200, 200}};
	int e = 0;
	GifFileType *g = EGifOpenFileName(path, false, &e);
	require(g);
	ColorMapObject *cm = GifMakeMapObject(4, colors);
	require(cm);
	int bg_index = gray[0] >= 128 ? 1 : 0;
	int left = 0, top = 0, iw = (int)w, ih = (int)h;
	if (kind == GIF_OFFSET) {
		/* A frame that covers the shape but not the screen; the rest
		 * shows the screen background colour. */
		left = 5;
		top = 4;
		iw = (int)w - 8;
		ih = (int)h - 6;
	}
	if (kind == GIF_TRANSPARENT)
		EGifSetGifVersion(g, true);
	require(EGifPutScreenDesc(g, (int)w, (int)h, 2, bg_index, cm) ==
		GIF_OK);
	if (kind == GIF_TRANSPARENT) {
		GraphicsControlBlock gcb = {DISPOSAL_UNSPECIFIED, false, 0, 1};
		GifByteType ext[4];
		size_t n = EGifGCBToExtension(&gcb, ext);
		require(EGifPutExtension(g, GRAPHICS_EXT_FUNC_CODE, (int)n,
					 ext) == GIF_OK);
	}
	require(EGifPutImageDesc(g, left, top, iw, ih, kind == GIF_INTERLACED,
				 NULL) == GIF_OK);
	static const int start[4] = {0, 4, 2, 1}, step[4] = {8, 8, 4, 2};
	GifPixelType *line = malloc((size_t)iw);
	require(line);
	for (int pass = 0; pass < (kind == GIF_INTERLACED ? 4 : 1); pass++) {
		int r0 = kind == GIF_INTERLACED ? start[pass] : 0;
		int dr = kind == GIF_INTERLACED ? step[pass] : 1;
		for (int r = r0; r < ih; r += dr) {
			for (int c = 0; c < iw; c++) {
				size_t x = (size_t)(left + c),
				       y = (size_t)(top + r);
				int bright = gray[y * w + x] >= 128;
				int alt = (int)((x + y) % 2);
				if (kind == GIF_TRANSPARENT)
					/* Dark pixels are transparent white. */
					line[c] = bright ? 3 : 1;
				else
					line[c] = (GifPixelType)(bright
						? (alt ? 3 : 1)
						: (alt ? 2 : 0));
			}
			require(EGifPutLine(g, line, iw) == GIF_OK);
		}
	}
	free(line);
	require(EGifCloseFile(g, &e) == GIF_OK);
	GifFreeMapObject(cm);
}

enum pnm_kind { PNM_P1, PNM_P2, PNM_P3, PNM_P4, PNM_P5, PNM_P5_16, PNM_P6 };

static void
write_pnm(const char *path, size_t w, size_t h, const unsigned char *gray,
	  enum pnm_kind kind)
{
	FILE *f = fopen(path, "wb");
	require(f);
	static const char magic[] = "1234556";
	fprintf(f, "P%c\n# gsc test fixture\n%zu %zu\n", magic[kind], w, h);
	if (kind == PNM_P2 || kind == PNM_P3 || kind == PNM_P5 ||
	    kind == PNM_P6)
		fprintf(f, "255\n");
	if (kind == PNM_P5_16)
		fprintf(f, "65535\n");
	for (size_t y = 0; y < h; y++) {
		unsigned bits = 0, nbits = 0;
		for (size_t x = 0; x < w; x++) {
			unsigned char g = gray[y * w + x];
			int bright = g >= 128;
			switch (kind) {
			case PNM_P1:
				fprintf(f, "%d%s", !bright,
					x + 1 < w ? (x % 2 ? " " : "") : "\n");
				break;
			case PNM_P2:
				fprintf(f, "%u%c", g, x + 1 < w ? ' ' : '\n');
				break;
			case PNM_P3:
				/* Bright yellow on navy, or the reverse. */
				fprintf(f, "%d %d %d%c", bright ? 255 : 0,
					bright ? 255 : 0, bright ? 0 : 128,
					x + 1 < w ? ' ' : '\n');
				break;
			case PNM_P4:
				bits = bits << 1 | (unsigned)!bright;
				if (++nbits == 8 || x + 1 == w) {
					bits <<= 8 - nbits;
					fputc((int)bits, f);
					bits = nbits = 0;
				}
				break;
			case PNM_P5:
				fputc(g, f);
				break;
			case PNM_P5_16:
				fputc(g, f);
				fputc(g ^ 0x33, f);
				break;
			case PNM_P6:
				fputc(bright ? 255 : 0, f);
				fputc(bright ? 255 : 0, f);
				fputc(bright ? 0 : 128, f);
				break;
			}
		}
	}
	require(fclose(f) == 0);
}

static void
write_bytes(const char *path, const void *data, size_t n)
{
	FILE *f = fopen(path, "wb");
	require(f);
	require(fwrite(data, 1, n, f) == n);
	require(fclose(f) == 0);
}

/* Copies the first num/den of src to dst. */
static void
truncate_copy(const char *src, const char *dst, size_t num, size_t den)
{
	FILE *f = fopen(src, "rb");
	require(f);
	unsigned char buf[1 << 16];
	size_t n = fread(buf, 1, sizeof buf, f);
	require(n > 0 && n < sizeof buf);
	fclose(f);
	write_bytes(dst, buf, n * num / den);
}

/* Copies src to dst without its last drop bytes. */
static void
truncate_by(const char *src, const char *dst, size_t drop)
{
	FILE *f = fopen(src, "rb");
	require(f);
	unsigned char buf[1 << 16];
	size_t n = fread(buf, 1, sizeof buf, f);
	require(n > drop && n < sizeof buf);
	fclose(f);
	write_bytes(dst, buf, n - drop);
}

/* JPEG through libjpeg.  Gray, colour (YCbCr), progressive, and CMYK with
 * Adobe's inverted inks (also as YCCK). */
enum jpeg_kind { JPEG_GRAY, JPEG_COLOR, JPEG_PROGRESSIVE, JPEG_CMYK, JPEG_YCCK };

static void
write_jpeg(const char *path, size_t w, size_t h, const unsigned char *gray,
	   enum jpeg_kind kind, int quality)
{
	struct jpeg_compress_struct ci;
	struct jpeg_error_mgr jerr;
	FILE *f = fopen(path, "wb");
	require(f);
	ci.err = jpeg_std_error(&jerr);
	jpeg_create_compress(&ci);
	jpeg_stdio_dest(&ci, f);
	ci.image_width = (JDIMENSION)w;
	ci.image_height = (JDIMENSION)h;
	int cmyk = kind == JPEG_CMYK || kind == JPEG_YCCK;
	ci.input_components = kind == JPEG_GRAY ? 1 : cmyk ? 4 : 3;
	ci.in_color_space = kind == JPEG_GRAY ? JCS_GRAYSCALE
			    : cmyk ? JCS_CMYK : JCS_RGB;
	jpeg_set_defaults(&ci);
	if (kind == JPEG_YCCK)
		jpeg_set_colorspace(&ci, JCS_YCCK);
	jpeg_set_quality(&ci, quality, TRUE);
	if (kind == JPEG_PROGRESSIVE)
		jpeg_simple_progression(&ci);
	jpeg_start_compress(&ci, TRUE);
	unsigned char *row = malloc(4 * w);
	require(row);
	for (size_t y = 0; y < h; y++) {
		for (size_t x = 0; x < w; x++) {
			unsigned char g = gray[y * w + x];
			unsigned char *p = row + x * ci.input_components;
			if (kind == JPEG_GRAY) {
				p[0] = g;
			} else if (cmyk) {
				/* Black ink only, stored inverted (255 = none):
				 * the stored K is the gray level. */
				p[0] = p[1] = p[2] = 255;
				p[3] = g;
			} else {
				/* A tint: luma .943 g + 7. */
				p[0] = p[1] = g;
				p[2] = (unsigned char)(g / 2 + 64);
			}
		}
		JSAMPROW r = row;
		jpeg_write_scanlines(&ci, &r, 1);
	}
	jpeg_finish_compress(&ci);
	jpeg_destroy_compress(&ci);
	free(row);
	require(fclose(f) == 0);
}

/* TIFF through libtiff. */
enum tiff_kind {
	TIFF_GRAY8,
	TIFF_GRAY16,     /* 16 bits, deflate */
	TIFF_GRAY1,      /* bilevel, min-is-white, PackBits */
	TIFF_PALETTE,    /* 8-bit palette, LZW */
	TIFF_RGBA,       /* RGB + unassociated alpha: dark is transparent */
	TIFF_CMYK,       /* separated, black ink */
	TIFF_TILED_BE,   /* 16x16 tiles, big-endian */
	TIFF_BOTLEFT,    /* rows stored bottom up */
	TIFF_MULTIPAGE,  /* the shape, then a page of something else */
};

static void
tiff_page(TIFF *t, size_t w, size_t h, const unsigned char *gray,
	  enum tiff_kind kind)
{
	uint16_t spp = kind == TIFF_RGBA || kind == TIFF_CMYK ? 4 : 1;
	uint16_t bps = kind == TIFF_GRAY16 ? 16 : kind == TIFF_GRAY1 ? 1 : 8;
	TIFFSetField(t, TIFFTAG_IMAGEWIDTH, (uint32_t)w);
	TIFFSetField(t, TIFFTAG_IMAGELENGTH, (uint32_t)h);
	TIFFSetField(t, TIFFTAG_SAMPLESPERPIXEL, spp);
	TIFFSetField(t, TIFFTAG_BITSPERSAMPLE, bps);
	TIFFSetField(t, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
	TIFFSetField(t, TIFFTAG_COMPRESSION,
		     kind == TIFF_GRAY16 || kind == TIFF_TILED_BE ? COMPRESSION_ADOBE_DEFLATE
		     : kind == TIFF_GRAY1 ? COMPRESSION_PACKBITS
		     : kind == TIFF_PALETTE ? COMPRESSION_LZW : COMPRESSION_NONE);
	TIFFSetField(t, TIFFTAG_PHOTOMETRIC,
		     kind == TIFF_GRAY1 ? PHOTOMETRIC_MINISWHITE
		     : kind == TIFF_PALETTE ? PHOTOMETRIC_PALETTE
		     : kind == TIFF_RGBA ? PHOTOMETRIC_RGB
		     : kind == TIFF_CMYK ? PHOTOMETRIC_SEPARATED
					 : PHOTOMETRIC_MINISBLACK);
	if (kind == TIFF_RGBA) {
		uint16_t extra = EXTRASAMPLE_UNASSALPHA;
		TIFFSetField(t, TIFFTAG_EXTRASAMPLES, 1, &extra);
	}
	if (kind == TIFF_CMYK)
		TIFFSetField(t, TIFFTAG_INKSET, INKSET_CMYK);
	if (kind == TIFF_BOTLEFT)
		TIFFSetField(t, TIFFTAG_ORIENTATION, ORIENTATION_BOTLEFT);
	static uint16_t map[3][256];
	if (kind == TIFF_PALETTE) {
		/* Index i is the gray level i, in a scrambled order: index
		 * 255 - i holds level i. */
		for (int i = 0; i < 256; i++)
			map[0][255 - i] = map[1][255 - i] = map[2][255 - i] =
				(uint16_t)(i * 257);
		TIFFSetField(t, TIFFTAG_COLORMAP, map[0], map[1], map[2]);
	}
	size_t rowbytes = kind == TIFF_GRAY1 ? (w + 7) / 8 : w * spp * bps / 8;
	unsigned char *row = calloc(h, rowbytes);
	require(row);
	for (size_t y = 0; y < h; y++) {
		size_t sy = kind == TIFF_BOTLEFT ? h - 1 - y : y;
		unsigned char *r = row + y * rowbytes;
		for (size_t x = 0; x < w; x++) {
			unsigned char g = gray[sy * w + x];
			int bright = g >= 128;
			switch (kind) {
			case TIFF_GRAY16: {
				uint16_t v = (uint16_t)(g * 257 ^ 0x55);
				memcpy(r + 2 * x, &v, 2);
				break;
			}
			case TIFF_GRAY1:
				if (!bright)
					r[x / 8] |= (unsigned char)(0x80 >> (x % 8));
				break;
			case TIFF_PALETTE:
				r[x] = (unsigned char)(255 - g);
				break;
			case TIFF_RGBA:
				/* Dark pixels transparent white, bright ones
				 * opaque light blue. */
				r[4 * x] = bright ? 200 : 255;
				r[4 * x + 1] = bright ? 220 : 255;
				r[4 * x + 2] = 255;
				r[4 * x + 3] = bright ? 255 : 0;
				break;
			case TIFF_CMYK:
				r[4 * x] = r[4 * x + 1] = r[4 * x + 2] = 0;
				r[4 * x + 3] = (unsigned char)(255 - g);
				break;
			default:
				r[x] = g;
				break;
			}
		}
	}
	if (kind == TIFF_TILED_BE) {
		TIFFSetField(t, TIFFTAG_TILEWIDTH, 16);
		TIFFSetField(t, TIFFTAG_TILELENGTH, 16);
		unsigned char tile[256];
		for (uint32_t ty = 0; ty < h; ty += 16)
			for (uint32_t tx = 0; tx < w; tx += 16) {
				memset(tile, 0, sizeof tile);
				for (uint32_t y = 0; y < 16 && ty + y < h; y++)
					for (uint32_t x = 0; x < 16 && tx + x < w; x++)
						tile[y * 16 + x] = row[(ty + y) * w + tx + x];
				require(TIFFWriteTile(t, tile, tx, ty, 0, 0) > 0);
			}
	} else {
		TIFFSetField(t, TIFFTAG_ROWSPERSTRIP, (uint32_t)8);
		for (size_t y = 0; y < h; y++)
			require(TIFFWriteScanline(t, row + y * rowbytes, (uint32_t)y, 0) == 1);
	}
	free(row);
}

static void
write_tiff(const char *path, size_t w, size_t h, const unsigned char *gray,
	   enum tiff_kind kind)
{
	TIFF *t = TIFFOpen(path, kind == TIFF_TILED_BE ? "wb" : "wl");
	require(t);
	if (kind == TIFF_MULTIPAGE) {
		tiff_page(t, w, h, gray, TIFF_GRAY8);
		require(TIFFWriteDirectory(t));
		/* Page 2: a bright square on dark over a larger canvas; read,
		 * it would give another size and shape. */
		unsigned char *g2 = calloc(2 * w * h, 1);
		require(g2);
		for (size_t y = 2; y < 12; y++)
			for (size_t x = 2; x < 12; x++)
				g2[y * 2 * w + x] = 255;
		tiff_page(t, 2 * w, h, g2, TIFF_GRAY8);
		free(g2);
	} else {
		tiff_page(t, w, h, gray, kind);
	}
	TIFFClose(t);
}

/* A TIFF written byte by byte with its directory before the pixels (libtiff
 * writes it after them), so that a cut falls in the pixel data: 8-bit gray,
 * uncompressed, one strip. */
static void put16(unsigned char *p, unsigned v);
static void put32(unsigned char *p, uint32_t v);

static void
write_tiff_ifd_first(const char *path, size_t w, size_t h,
		     const unsigned char *gray)
{
	static const uint16_t tags[9][2] = {
		{256, 4}, {257, 4}, {258, 3}, {259, 3}, {262, 3},
		{273, 4}, {277, 3}, {278, 4}, {279, 4}};
	size_t off = 8 + 2 + 9 * 12 + 4;
	uint32_t vals[9] = {(uint32_t)w, (uint32_t)h, 8, 1, 1, (uint32_t)off, 1,
			    (uint32_t)h, (uint32_t)(w * h)};
	unsigned char *b = calloc(off + w * h, 1);
	require(b);
	memcpy(b, "II*\0\x08\0\0\0", 8);
	put16(b + 8, 9);
	for (size_t i = 0; i < 9; i++) {
		unsigned char *e = b + 10 + 12 * i;
		put16(e, tags[i][0]);
		put16(e + 2, tags[i][1]);
		put32(e + 4, 1);
		if (tags[i][1] == 3)
			put16(e + 8, (unsigned)vals[i]);
		else
			put32(e + 8, vals[i]);
	}
	memcpy(b + off, gray, w * h);
	write_bytes(path, b, off + w * h);
	free(b);
}

/* WebP through libwebp's simple encoding API. */
enum webp_kind { WEBP_LOSSLESS, WEBP_LOSSLESS_ALPHA, WEBP_LOSSY };

static void
write_webp(const char *path, size_t w, size_t h, const unsigned char *gray,
	   enum webp_kind kind, float quality)
{
	unsigned char *rgba = malloc(4 * w * h), *out = NULL;
	require(rgba);
	for (size_t i = 0; i < w * h; i++) {
		unsigned char g = gray[i];
		int bright = g >= 128;
		if (kind == WEBP_LOSSLESS_ALPHA) {
			rgba[4 * i] = bright ? 200 : 255;
			rgba[4 * i + 1] = bright ? 220 : 255;
			rgba[4 * i + 2] = 255;
			rgba[4 * i + 3] = bright ? 255 : 0;
		} else {
			rgba[4 * i] = rgba[4 * i + 1] = rgba[4 * i + 2] = g;
			rgba[4 * i + 3] = 255;
		}
	}
	int stride = (int)(4 * w);
	size_t n = kind == WEBP_LOSSY
			   ? WebPEncodeRGBA(rgba, (int)w, (int)h, stride, quality, &out)
			   : WebPEncodeLosslessRGBA(rgba, (int)w, (int)h, stride, &out);
	require(n > 0);
	write_bytes(path, out, n);
	WebPFree(out);
	free(rgba);
}

/* BMP, byte by byte (little endian): the header and the rows. */
enum bmp_kind {
	BMP_24,          /* bottom up, BITMAPINFOHEADER */
	BMP_8_TOPDOWN,   /* 8-bit palette, negative height: top down */
	BMP_1,           /* 1 bit, rows padded to 4 bytes */
	BMP_32_ALPHA,    /* 32 bits, dark pixels transparent white */
	BMP_CORE,        /* 24 bits, the old 12-byte BITMAPCOREHEADER */
};

static void
put16(unsigned char *p, unsigned v)
{
	p[0] = (unsigned char)v;
	p[1] = (unsigned char)(v >> 8);
}

static void
put32(unsigned char *p, uint32_t v)
{
	put16(p, v & 0xffff);
	put16(p + 2, v >> 16);
}

/* The 54 bytes of a 24-bit w x h BMP (BITMAPINFOHEADER) that has no
 * pixels after them. */
static void
bmp_header_only(unsigned char b[54], uint32_t w, uint32_t h)
{
	memset(b, 0, 54);
	b[0] = 'B';
	b[1] = 'M';
	put32(b + 10, 54);
	put32(b + 14, 40);
	put32(b + 18, w);
	put32(b + 22, h);
	put16(b + 26, 1);
	put16(b + 28, 24);
}

static void
write_bmp(const char *path, size_t w, size_t h, const unsigned char *gray,
	  enum bmp_kind kind)
{
	unsigned bpp = kind == BMP_8_TOPDOWN ? 8 : kind == BMP_1 ? 1
		       : kind == BMP_32_ALPHA ? 32 : 24;
	size_t hsz = kind == BMP_CORE ? 12 : 40;
	size_t ncolors = bpp == 8 ? 256 : bpp == 1 ? 2 : 0;
	size_t stride = (w * bpp + 31) / 32 * 4;
	size_t off = 14 + hsz + 4 * ncolors, size = off + stride * h;
	unsigned char *b = calloc(size, 1);
	require(b);
	b[0] = 'B';
	b[1] = 'M';
	put32(b + 2, (uint32_t)size);
	put32(b + 10, (uint32_t)off);
	put32(b + 14, (uint32_t)hsz);
	if (kind == BMP_CORE) {
		put16(b + 18, (unsigned)w);
		put16(b + 20, (unsigned)h);
		put16(b + 22, 1);
		put16(b + 24, bpp);
	} else {
		put32(b + 18, (uint32_t)w);
		/* Negative height: rows top down. */
		put32(b + 22, kind == BMP_8_TOPDOWN ? (uint32_t)-(int32_t)h : (uint32_t)h);
		put16(b + 26, 1);
		put16(b + 28, bpp);
		put32(b + 34, (uint32_t)(stride * h));
		put32(b + 46, (uint32_t)ncolors);
	}
	unsigned char *pal = b + 14 + hsz;
	for (size_t i = 0; i < ncolors; i++) {
		/* 8 bits: index i is level 255 - i; 1 bit: 0 white, 1 black.
		 * Entries are blue, green, red, 0. */
		unsigned char v = (unsigned char)(bpp == 8 ? 255 - i : i ? 0 : 255);
		pal[4 * i] = pal[4 * i + 1] = pal[4 * i + 2] = v;
	}
	for (size_t y = 0; y < h; y++) {
		size_t sy = kind == BMP_8_TOPDOWN ? y : h - 1 - y;
		unsigned char *r = b + off + y * stride;
		for (size_t x = 0; x < w; x++) {
			unsigned char g = gray[sy * w + x];
			int bright = g >= 128;
			switch (bpp) {
			case 1:
				if (!bright)
					r[x / 8] |= (unsigned char)(0x80 >> (x % 8));
				break;
			case 8:
				r[x] = (unsigned char)(255 - g);
				break;
			case 24:
				r[3 * x] = r[3 * x + 1] = r[3 * x + 2] = g;
				break;
			case 32:
				r[4 * x] = 255;
				r[4 * x + 1] = bright ? 220 : 255;
				r[4 * x + 2] = bright ? 200 : 255;
				r[4 * x + 3] = bright ? 255 : 0;
				break;
			}
		}
	}
	write_bytes(path, b, size);
	free(b);
}

/* A fixture gray image: the test shape bright on dark, or the reverse. */
static unsigned char *
shape_gray(int dark_on_bright)
{
	unsigned char *g = malloc(SW * SH);
	require(g);
	for (size_t y = 0; y < SH; y++)
		for (size_t x = 0; x < SW; x++) {
			int s = shape_at(x, y);
			/* Not just 0/255: levels near the threshold. */
			unsigned char hi = (unsigned char)(200 + (x * 7 + y) % 56);
			unsigned char lo = (unsigned char)((x + 3 * y) % 120);
			g[y * SW + x] = (s != dark_on_bright) ? hi : lo;
		}
	return g;
}

/* ---- stderr capture: the libraries must stay quiet ---------------------- */

static int saved_stderr = -1;
static char noise_path[PATH_LEN];

static void
quiet_begin(void)
{
	fflush(stderr);
	saved_stderr = dup(2);
	int fd = open(noise_path, O_WRONLY | O_CREAT | O_TRUNC, 0600);
	require(saved_stderr >= 0 && fd >= 0);
	dup2(fd, 2);
	close(fd);
}

static long
quiet_end(void)
{
	struct stat st;
	fflush(stderr);
	dup2(saved_stderr, 2);
	close(saved_stderr);
	require(stat(noise_path, &st) == 0);
	return (long)st.st_size;
}

/* ---- helpers ------------------------------------------------------------ */

static int
mask_matches(const struct gsc_mask *m, int inverted)
{
	if (!m || m->w != SW || m->h != SH)
		return 0;
	for (size_t y = 0; y < SH; y++)
		for (size_t x = 0; x < SW; x++)
			if (m->px[y * SW + x] != (shape_at(x, y) != inverted))
				return 0;
	return 1;
}

static struct gsc_mask *
mask_rect(size_t w, size_t h, size_t x0, size_t y0, size_t rw, size_t rh)
{
	struct gsc_mask *m = gsc_mask_new(w, h);
	require(m);
	for (size_t y = y0; y < y0 + rh; y++)
		for (size_t x = x0; x < x0 + rw; x++)
			m->px[y * w + x] = 1;
	return m;
}

static void
fill_rect(struct gsc_mask *m, size_t x0, size_t y0, size_t rw, size_t rh,
	  unsigned char v)
{
	for (size_t y = y0; y < y0 + rh; y++)
		for (size_t x = x0; x < x0 + rw; x++)
			m->px[y * m->w + x] = v;
}

static double
area(const struct gsc_contour *c)
{
	double a = 0;
	for (size_t i = 0; i < c->n; i++) {
		const struct gsc_point *p = &c->p[i], *q = &c->p[(i + 1) % c->n];
		a += p->x * q->y - q->x * p->y;
	}
	return a / 2;
}

/* Consecutive points (closing pair included) are distinct 8-neighbours. */
static int
chain_ok(const struct gsc_contour *c)
{
	for (size_t i = 0; i < c->n; i++) {
		const struct gsc_point *p = &c->p[i], *q = &c->p[(i + 1) % c->n];
		double dx = fabs(p->x - q->x), dy = fabs(p->y - q->y);
		if (dx > 1 || dy > 1 || (dx == 0 && dy == 0))
			return 0;
	}
	return 1;
}

/* ---- tests -------------------------------------------------------------- */

static void
test_formats(void)
{
	static const struct {
		const char *name;
		int type; /* 0 PNG, 1 GIF, 2 netpbm, 3 TIFF, 4 WebP, 5 BMP,
			   * 6 TIFF written by hand */
		int kind;
		int alpha; /* transparent dark pixels: bright on dark only */
	} fmts[] = {
		{"gray8.png", 0, PNG_GRAY8, 0},
		{"gray16.png", 0, PNG_GRAY16, 0},
		{"gray1.png", 0, PNG_GRAY1, 0},
		{"adam7.png", 0, PNG_GRAY8_ADAM7, 0},
		{"palette.png", 0, PNG_PALETTE4_TRNS, 0},
		{"rgba.png", 0, PNG_RGBA, 1},
		{"rgba-adam7.png", 0, PNG_RGBA_ADAM7, 1},
		{"full.gif", 1, GIF_FULL, 0},
		{"offset.gif", 1, GIF_OFFSET, 0},
		{"interlaced.gif", 1, GIF_INTERLACED, 0},
		{"transparent.gif", 1, GIF_TRANSPARENT, 1},
		{"p1.pbm", 2, PNM_P1, 0},
		{"p2.pgm", 2, PNM_P2, 0},
		{"p3.ppm", 2, PNM_P3, 0},
		{"p4.pbm", 2, PNM_P4, 0},
		{"p5.pgm", 2, PNM_P5, 0},
		{"p5-16.pgm", 2, PNM_P5_16, 0},
		{"p6.ppm", 2, PNM_P6, 0},
		{"gray8.tif", 3, TIFF_GRAY8, 0},
		{"gray16.tif", 3, TIFF_GRAY16, 0},
		{"gray1.tif", 3, TIFF_GRAY1, 0},
		{"palette.tif", 3, TIFF_PALETTE, 0},
		{"rgba.tif", 3, TIFF_RGBA, 1},
		{"cmyk.tif", 3, TIFF_CMYK, 0},
		{"tiled-be.tif", 3, TIFF_TILED_BE, 0},
		{"botleft.tif", 3, TIFF_BOTLEFT, 0},
		{"pages.tif", 3, TIFF_MULTIPAGE, 0},
		{"ifd-first.tif", 6, 0, 0},
		{"lossless.webp", 4, WEBP_LOSSLESS, 0},
		{"alpha.webp", 4, WEBP_LOSSLESS_ALPHA, 1},
		{"rgb24.bmp", 5, BMP_24, 0},
		{"pal8-topdown.bmp", 5, BMP_8_TOPDOWN, 0},
		{"mono.bmp", 5, BMP_1, 0},
		{"alpha32.bmp", 5, BMP_32_ALPHA, 1},
		{"core.bmp", 5, BMP_CORE, 0},
	};
	for (int dob = 0; dob < 2; dob++) {
		unsigned char *gray = shape_gray(dob);
		for (size_t i = 0; i < sizeof fmts / sizeof fmts[0]; i++) {
			char name[64], path[PATH_LEN];
			/* Transparency turns the bright background of a
			 * dark-on-bright image dark; those variants only make
			 * sense bright on dark. */
			if (dob && fmts[i].alpha)
				continue;
			snprintf(name, sizeof name, "%s-%s",
				 dob ? "dob" : "bod", fmts[i].name);
			tpath(path, name);
			switch (fmts[i].type) {
			case 0: write_png(path, SW, SH, gray, fmts[i].kind); break;
			case 1: write_gif(path, SW, SH, gray, fmts[i].kind); break;
			case 2: write_pnm(path, SW, SH, gray, fmts[i].kind); break;
			case 3: write_tiff(path, SW, SH, gray, fmts[i].kind); break;
			case 4: write_webp(path, SW, SH, gray, fmts[i].kind, 0); break;
			case 5: write_bmp(path, SW, SH, gray, fmts[i].kind); break;
			default: write_tiff_ifd_first(path, SW, SH, gray); break;
			}
			for (int inv = 0; inv < 2; inv++) {
				struct gsc_mask *m = NULL;
				struct gsc_err err = {""};
				quiet_begin();
				struct gsc_load_opts lo;
				gsc_load_opts_init(&lo);
				lo.invert = inv;
				int rc = gsc_mask_load(path, &lo, &m, &err);
				long noise = quiet_end();
				assert_eq(rc, 0);
				assert_eq(noise, 0);
				if (rc)
					fprintf(stderr, "  %s\n", err.msg);
				int ok = mask_matches(m, inv);
				check(ok);
				if (!ok)
					fprintf(stderr, "  %s invert=%d: wrong "
						"mask\n", name, inv);
				gsc_mask_free(m);
			}
		}
		free(gray);
	}

	/* The traced contour of the fixture: the rectangle plus bump. */
	char path[PATH_LEN];
	struct gsc_contour *c = NULL;
	struct gsc_err err = {""};
	tpath(path, "bod-gray8.png");
	assert_eq(gsc_contour_load(path, NULL, &c, &err), 0);
	require(c);
	check(chain_ok(c));
	check(area(c) < 0);
	assert_near(c->p[0].x, 19, 0); /* top of the bump */
	assert_near(c->p[0].y, 7, 0);
	gsc_contour_free(c);
}

/* Pixels where m differs from the test shape (all of them if m is not
 * SW x SH). */
static size_t
mask_diff(const struct gsc_mask *m, int inverted)
{
	size_t d = 0;
	if (!m || m->w != SW || m->h != SH)
		return SW * SH;
	for (size_t y = 0; y < SH; y++)
		for (size_t x = 0; x < SW; x++)
			d += m->px[y * SW + x] != (shape_at(x, y) != inverted);
	return d;
}

/* The lossy encodings (JPEG, lossy WebP) of a clean two-level picture: the
 * mask may differ from the PNG's only by a few pixels along the edges.
 * Measured at quality 90 and 50 with libjpeg-turbo 2.1.5 and libwebp
 * 1.2.4: 0 pixels for every variant here (the ringing of a 0/255 step stays
 * far from 128); 2 are allowed, for other versions of the libraries. */
static void
test_lossy(void)
{
	static const struct {
		const char *name;
		int webp;
		int kind;
	} fmts[] = {
		{"gray.jpg", 0, JPEG_GRAY},
		{"color.jpg", 0, JPEG_COLOR},
		{"progressive.jpg", 0, JPEG_PROGRESSIVE},
		{"cmyk.jpg", 0, JPEG_CMYK},
		{"ycck.jpg", 0, JPEG_YCCK},
		{"lossy.webp", 1, WEBP_LOSSY},
	};
	static const int quality[] = {90, 50};
	unsigned char *gray = malloc(SW * SH);
	require(gray);
	printf("lossy formats, pixels off the PNG's mask:\n");
	for (int dob = 0; dob < 2; dob++) {
		for (size_t i = 0; i < SW * SH; i++)
			gray[i] = shape_at(i % SW, i / SW) != dob ? 255 : 0;
		char path[PATH_LEN], name[64];
		struct gsc_mask *ref = NULL;
		struct gsc_err err = {""};
		snprintf(name, sizeof name, "clean-%d.png", dob);
		tpath(path, name);
		write_png(path, SW, SH, gray, PNG_GRAY8);
		assert_eq(gsc_mask_load(path, NULL, &ref, &err), 0);
		require(ref);
		for (size_t i = 0; i < sizeof fmts / sizeof fmts[0]; i++)
			for (size_t q = 0; q < 2; q++) {
				struct gsc_mask *m = NULL;
				snprintf(name, sizeof name, "q%d-%s-%s", quality[q],
					 dob ? "dob" : "bod", fmts[i].name);
				tpath(path, name);
				if (fmts[i].webp)
					write_webp(path, SW, SH, gray, fmts[i].kind,
						   (float)quality[q]);
				else
					write_jpeg(path, SW, SH, gray, fmts[i].kind,
						   quality[q]);
				quiet_begin();
				int rc = gsc_mask_load(path, NULL, &m, &err);
				long noise = quiet_end();
				assert_eq(rc, 0);
				assert_eq(noise, 0);
				if (rc)
					fprintf(stderr, "  %s\n", err.msg);
				size_t d = SW * SH;
				if (m && m->w == ref->w && m->h == ref->h) {
					d = 0;
					for (size_t k = 0; k < SW * SH; k++)
						d += m->px[k] != ref->px[k];
				}
				check(mask_diff(ref, 0) == 0);
				check(d <= 2);
				printf("  %-26s %zu\n", name, d);
				gsc_mask_free(m);
			}
		gsc_mask_free(ref);
	}
	free(gray);
}

/* Otsu's threshold on synthetic gray scans, where the fixed 128 puts shape
 * and background on the same side: a dark scan (shape 50 on 110) and a
 * faint one (shape 150 on 215), each with uniform noise of +-15. */
static void
test_otsu(void)
{
	static const struct {
		const char *name;
		int shape, bg;
	} scans[] = {
		{"scan-dark.pgm", 50, 110},
		{"scan-faint.pgm", 150, 215},
		{"scan-90-160.pgm", 90, 160}, /* 128 works here too */
	};
	unsigned char *gray = malloc(SW * SH);
	uint64_t r = 12345;
	require(gray);
	for (size_t k = 0; k < sizeof scans / sizeof scans[0]; k++) {
		char path[PATH_LEN];
		for (size_t i = 0; i < SW * SH; i++) {
			r = r * 6364136223846793005u + 1442695040888963407u;
			int noise = (int)((r >> 33) % 31) - 15;
			int v = (shape_at(i % SW, i / SW) ? scans[k].shape
							 : scans[k].bg) + noise;
			gray[i] = (unsigned char)v;
		}
		tpath(path, scans[k].name);
		write_pnm(path, SW, SH, gray, PNM_P5);
		struct gsc_load_opts lo;
		struct gsc_mask *m = NULL;
		struct gsc_err err = {""};
		gsc_load_opts_init(&lo);
		assert_eq(lo.binarise, GSC_BINARISE_BORDER);
		int rc = gsc_mask_load(path, &lo, &m, &err);
		if (k < 2) {
			/* Everything on one side of 128: no shape. */
			assert_eq(rc, GSC_EEMPTY);
		} else {
			assert_eq(rc, 0);
			check(mask_matches(m, 0));
		}
		gsc_mask_free(m);
		m = NULL;
		lo.binarise = GSC_BINARISE_OTSU;
		for (int inv = 0; inv < 2; inv++) {
			lo.invert = inv;
			assert_eq(gsc_mask_load(path, &lo, &m, &err), 0);
			check(mask_matches(m, inv));
			gsc_mask_free(m);
			m = NULL;
		}
	}
	/* On the fixtures of test_formats (levels 0..119 and 200..255) Otsu
	 * and 128 agree; and a uniform image is still empty. */
	static const char *const same[] = {"bod-gray8.png", "dob-gray8.png",
					   "dob-p5.pgm", "bod-gray8.tif"};
	for (size_t k = 0; k < sizeof same / sizeof same[0]; k++) {
		char path[PATH_LEN];
		struct gsc_load_opts lo;
		struct gsc_mask *m = NULL;
		struct gsc_err err = {""};
		tpath(path, same[k]);
		gsc_load_opts_init(&lo);
		lo.binarise = GSC_BINARISE_OTSU;
		assert_eq(gsc_mask_load(path, &lo, &m, &err), 0);
		check(mask_matches(m, 0));
		gsc_mask_free(m);
	}
	{
		char path[PATH_LEN];
		struct gsc_load_opts lo;
		struct gsc_mask *m = NULL;
		struct gsc_err err = {""};
		memset(gray, 77, SW * SH);
		tpath(path, "uniform.pgm");
		write_pnm(path, SW, SH, gray, PNM_P5);
		gsc_load_opts_init(&lo);
		lo.binarise = GSC_BINARISE_OTSU;
		assert_eq(gsc_mask_load(path, &lo, &m, &err), GSC_EEMPTY);
		check(m == NULL);
	}
	free(gray);
}

/* TIFF decodes in bands of at least 64 rows: a picture of 200 rows in
 * strips of 1, 7 and 8 rows and in 16 x 16 tiles, upright and bottom up,
 * gives the PNG's mask of the same picture to the pixel. */
static void
write_tiff_banded(const char *path, size_t w, size_t h,
		  const unsigned char *gray, uint32_t rps, int tiled, int botleft)
{
	TIFF *t = TIFFOpen(path, "w");
	require(t);
	TIFFSetField(t, TIFFTAG_IMAGEWIDTH, (uint32_t)w);
	TIFFSetField(t, TIFFTAG_IMAGELENGTH, (uint32_t)h);
	TIFFSetField(t, TIFFTAG_SAMPLESPERPIXEL, 1);
	TIFFSetField(t, TIFFTAG_BITSPERSAMPLE, 8);
	TIFFSetField(t, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_MINISBLACK);
	TIFFSetField(t, TIFFTAG_COMPRESSION, COMPRESSION_LZW);
	if (botleft)
		TIFFSetField(t, TIFFTAG_ORIENTATION, ORIENTATION_BOTLEFT);
	unsigned char *rows = malloc(w * h);
	require(rows);
	for (size_t y = 0; y < h; y++)
		memcpy(rows + y * w, gray + (botleft ? h - 1 - y : y) * w, w);
	if (tiled) {
		TIFFSetField(t, TIFFTAG_TILEWIDTH, 16);
		TIFFSetField(t, TIFFTAG_TILELENGTH, 16);
		unsigned char tile[256];
		for (uint32_t ty = 0; ty < h; ty += 16)
			for (uint32_t tx = 0; tx < w; tx += 16) {
				memset(tile, 0, sizeof tile);
				for (uint32_t y = 0; y < 16 && ty + y < h; y++)
					for (uint32_t x = 0; x < 16 && tx + x < w; x++)
						tile[y * 16 + x] = rows[(ty + y) * w + tx + x];
				require(TIFFWriteTile(t, tile, tx, ty, 0, 0) > 0);
			}
	} else {
		TIFFSetField(t, TIFFTAG_ROWSPERSTRIP, rps);
		for (size_t y = 0; y < h; y++)
			require(TIFFWriteScanline(t, rows + y * w, (uint32_t)y, 0) == 1);
	}
	free(rows);
	TIFFClose(t);
}

static void
test_tiff_bands(void)
{
	enum { BW = 37, BH = 200 };
	static const struct {
		uint32_t rps;
		int tiled, botleft;
	} v[] = {{1, 0, 0}, {7, 0, 0}, {8, 0, 1}, {200, 0, 1}, {0, 1, 0}, {0, 1, 1}};
	unsigned char *gray = malloc(BW * BH);
	require(gray);
	/* Dark border; inside, a pattern that differs from row to row, so
	 * that a band in the wrong place or the wrong way up shows. */
	for (size_t y = 0; y < BH; y++)
		for (size_t x = 0; x < BW; x++)
			gray[y * BW + x] = x > 0 && y > 0 && x + 1 < BW && y + 1 < BH &&
						   ((x * 7 + y * y * 3) % 11 < 5 || y < 20)
					   ? 230 : 20;
	char path[PATH_LEN];
	struct gsc_mask *ref = NULL;
	struct gsc_err err = {""};
	tpath(path, "bands.png");
	write_png(path, BW, BH, gray, PNG_GRAY8);
	require(gsc_mask_load(path, NULL, &ref, &err) == 0);
	for (size_t k = 0; k < sizeof v / sizeof v[0]; k++) {
		char name[64];
		struct gsc_mask *m = NULL;
		snprintf(name, sizeof name, "bands-%zu.tif", k);
		tpath(path, name);
		write_tiff_banded(path, BW, BH, gray, v[k].rps, v[k].tiled, v[k].botleft);
		assert_eq(gsc_mask_load(path, NULL, &m, &err), 0);
		check(m && m->w == BW && m->h == BH &&
		      memcmp(m->px, ref->px, BW * BH) == 0);
		if (!m || memcmp(m->px, ref->px, BW * BH))
			fprintf(stderr, "  %s: wrong mask\n", name);
		gsc_mask_free(m);
	}
	gsc_mask_free(ref);
	free(gray);
}

static void
test_rectangles(void)
{
	static const size_t sizes[][2] = {
		{2, 2}, {3, 2}, {2, 3}, {5, 3}, {20, 10}, {7, 7}, {1, 5}, {5, 1},
		{1, 3}};
	for (size_t s = 0; s < sizeof sizes / sizeof sizes[0]; s++) {
		size_t rw = sizes[s][0], rh = sizes[s][1], x0 = 4, y0 = 3;
		struct gsc_mask *m = mask_rect(30, 20, x0, y0, rw, rh);
		struct gsc_contour *c = NULL;
		struct gsc_err err = {""};
		int rc = gsc_contour_trace(m, &c, &err);
		assert_eq(rc, 0);
		require(c);
		assert_eq(c->n, 2 * (rw - 1) + 2 * (rh - 1));
		check(chain_ok(c));
		assert_near(area(c), -(double)((rw - 1) * (rh - 1)), 0);
		assert_near(c->p[0].x, x0, 0);
		assert_near(c->p[0].y, y0, 0);
		int on_boundary = 1, distinct = 1;
		for (size_t i = 0; i < c->n; i++) {
			double x = c->p[i].x, y = c->p[i].y;
			if (x < x0 || x > x0 + rw - 1 || y < y0 ||
			    y > y0 + rh - 1 ||
			    (x != x0 && x != x0 + rw - 1 && y != y0 &&
			     y != y0 + rh - 1))
				on_boundary = 0;
			for (size_t j = 0; j < i; j++)
				if (c->p[j].x == x && c->p[j].y == y)
					distinct = 0;
		}
		check(on_boundary);
		/* Only one-pixel-wide rectangles are walked out and back. */
		check(distinct == (rw > 1 && rh > 1));
		/* Counter-clockwise on screen: from the top-left corner the
		 * chain goes down the left side first. */
		if (rw > 1 && rh > 1) {
			assert_near(c->p[1].x, x0, 0);
			assert_near(c->p[1].y, y0 + 1, 0);
		}
		gsc_contour_free(c);
		gsc_mask_free(m);
	}
}

static void
test_hole(void)
{
	struct gsc_mask *m = mask_rect(30, 20, 3, 2, 20, 12);
	struct gsc_contour *filled = NULL, *holed = NULL;
	assert_eq(gsc_contour_trace(m, &filled, NULL), 0);
	fill_rect(m, 8, 5, 6, 4, 0);
	/* A hole reaching within one pixel of the outside. */
	fill_rect(m, 16, 3, 3, 9, 0);
	assert_eq(gsc_contour_trace(m, &holed, NULL), 0);
	require(filled && holed);
	assert_eq(holed->n, filled->n);
	check(holed->n == filled->n &&
	      memcmp(holed->p, filled->p, holed->n * sizeof *holed->p) == 0);
	gsc_contour_free(filled);
	gsc_contour_free(holed);
	gsc_mask_free(m);
}

static int
contour_within(const struct gsc_contour *c, double x0, double y0, double x1,
	       double y1)
{
	for (size_t i = 0; i < c->n; i++)
		if (c->p[i].x < x0 || c->p[i].x > x1 || c->p[i].y < y0 ||
		    c->p[i].y > y1)
			return 0;
	return 1;
}

static void
test_components(void)
{
	struct gsc_contour *c = NULL;
	struct gsc_mask *m;

	/* Two blobs: the larger (8x6) is kept, wherever it is. */
	m = mask_rect(25, 12, 2, 2, 5, 5);
	fill_rect(m, 12, 3, 8, 6, 1);
	assert_eq(gsc_contour_trace(m, &c, NULL), 0);
	require(c);
	assert_eq(c->n, 2 * 7 + 2 * 5);
	check(contour_within(c, 12, 3, 19, 8));
	gsc_contour_free(c);
	gsc_mask_free(m);

	/* Two 4x4 squares touching only at a corner are one component of 32
	 * pixels, larger than a separate 5x5 square; the trace passes through
	 * the diagonal joint twice. */
	m = mask_rect(20, 12, 1, 1, 4, 4);
	fill_rect(m, 5, 5, 4, 4, 1);
	fill_rect(m, 12, 1, 5, 5, 1);
	assert_eq(gsc_contour_trace(m, &c, NULL), 0);
	require(c);
	assert_eq(c->n, 12 + 12 + 2);
	check(contour_within(c, 1, 1, 8, 8));
	int first = 0, second = 0;
	for (size_t i = 0; i < c->n; i++) {
		first += c->p[i].x <= 4 && c->p[i].y <= 4;
		second += c->p[i].x >= 5 && c->p[i].y >= 5;
	}
	assert_eq(first, 13);
	assert_eq(second, 13);
	check(area(c) < 0);
	gsc_contour_free(c);
	gsc_mask_free(m);

	/* A tie goes to the first component in raster order: the one whose
	 * top row comes first, even though the other lies further left. */
	m = mask_rect(20, 12, 10, 1, 4, 4);
	fill_rect(m, 1, 5, 4, 4, 1);
	assert_eq(gsc_contour_trace(m, &c, NULL), 0);
	require(c);
	check(contour_within(c, 10, 1, 13, 4));
	gsc_contour_free(c);
	gsc_mask_free(m);
}

static void
test_border(void)
{
	struct gsc_contour *c = NULL;
	struct gsc_mask *m;

	/* Touching the top-left corner. */
	m = mask_rect(20, 10, 0, 0, 10, 5);
	assert_eq(gsc_contour_trace(m, &c, NULL), 0);
	require(c);
	assert_eq(c->n, 2 * 9 + 2 * 4);
	check(chain_ok(c));
	assert_near(area(c), -36, 0);
	double minx = 1e9, miny = 1e9;
	for (size_t i = 0; i < c->n; i++) {
		minx = fmin(minx, c->p[i].x);
		miny = fmin(miny, c->p[i].y);
	}
	assert_near(minx, 0, 0);
	assert_near(miny, 0, 0);
	check(contour_within(c, 0, 0, 9, 4));
	gsc_contour_free(c);
	gsc_mask_free(m);

	/* A bar across the full height, touching top and bottom. */
	m = mask_rect(20, 10, 3, 0, 5, 10);
	assert_eq(gsc_contour_trace(m, &c, NULL), 0);
	require(c);
	assert_eq(c->n, 2 * 4 + 2 * 9);
	assert_near(area(c), -36, 0);
	check(contour_within(c, 3, 0, 7, 9));
	gsc_contour_free(c);
	gsc_mask_free(m);

	/* The bottom-right corner, through a file: the border is still mostly
	 * background. */
	unsigned char gray[30 * 20];
	for (size_t y = 0; y < 20; y++)
		for (size_t x = 0; x < 30; x++)
			gray[y * 30 + x] = x >= 20 && y >= 12 ? 255 : 0;
	char path[PATH_LEN];
	tpath(path, "corner.png");
	write_png(path, 30, 20, gray, PNG_GRAY8);
	struct gsc_err err = {""};
	assert_eq(gsc_contour_load(path, NULL, &c, &err), 0);
	require(c);
	assert_eq(c->n, 2 * 9 + 2 * 7);
	check(contour_within(c, 20, 12, 29, 19));
	check(area(c) < 0);
	gsc_contour_free(c);
}

static void
test_degenerate(void)
{
	struct gsc_contour *c = NULL;
	struct gsc_err err = {""};
	struct gsc_mask *m;

	m = mask_rect(10, 10, 4, 4, 1, 1);
	assert_eq(gsc_contour_trace(m, &c, &err), GSC_ESMALL);
	check(c == NULL);
	check(strstr(err.msg, "too small") != NULL);
	check(strstr(err.msg, "(1 pixels)") != NULL);
	gsc_mask_free(m);

	m = mask_rect(10, 10, 4, 4, 1, 2);
	assert_eq(gsc_contour_trace(m, &c, &err), GSC_ESMALL);
	gsc_mask_free(m);

	/* Three pixels in an L: a closed chain of three. */
	m = mask_rect(10, 10, 4, 4, 1, 2);
	m->px[5 * 10 + 5] = 1;
	assert_eq(gsc_contour_trace(m, &c, &err), 0);
	require(c);
	assert_eq(c->n, 3);
	check(area(c) < 0);
	gsc_contour_free(c);
	c = NULL;
	gsc_mask_free(m);

	/* Thin parts are walked out and back.  A diagonal line starts at a
	 * pixel whose only neighbour is south-east: */
	m = gsc_mask_new(10, 10);
	require(m);
	for (size_t i = 2; i < 6; i++)
		m->px[i * 10 + i] = 1;
	assert_eq(gsc_contour_trace(m, &c, &err), 0);
	require(c);
	assert_eq(c->n, 6);
	check(chain_ok(c));
	assert_near(area(c), 0, 0);
	gsc_contour_free(c);
	c = NULL;
	gsc_mask_free(m);
	/* ... and a caret, whose apex (the start) is passed through twice. */
	m = gsc_mask_new(10, 10);
	require(m);
	m->px[2 * 10 + 5] = m->px[3 * 10 + 4] = m->px[4 * 10 + 3] = 1;
	m->px[3 * 10 + 6] = m->px[4 * 10 + 7] = 1;
	assert_eq(gsc_contour_trace(m, &c, &err), 0);
	require(c);
	assert_eq(c->n, 8);
	check(chain_ok(c));
	size_t apex = 0;
	for (size_t i = 0; i < c->n; i++)
		apex += c->p[i].x == 5 && c->p[i].y == 2;
	assert_eq(apex, 2);
	gsc_contour_free(c);
	c = NULL;
	gsc_mask_free(m);

	m = gsc_mask_new(10, 10);
	require(m);
	assert_eq(gsc_contour_trace(m, &c, &err), GSC_EEMPTY);
	check(strstr(err.msg, "empty") != NULL);
	fill_rect(m, 0, 0, 10, 10, 1);
	assert_eq(gsc_contour_trace(m, &c, &err), GSC_EEMPTY);
	check(strstr(err.msg, "all foreground") != NULL);
	check(c == NULL);
	gsc_mask_free(m);

	m = gsc_mask_new(0, 0);
	require(m);
	assert_eq(gsc_contour_trace(m, &c, NULL), GSC_EEMPTY);
	gsc_mask_free(m);
	gsc_mask_free(NULL);
}

/* Loads path expecting failure rc with a message that starts with the path
 * and contains want; nothing may reach stderr. */
static void
expect_fail(const char *path, int invert, int contour, int want_rc,
	    const char *want)
{
	struct gsc_mask *m = NULL;
	struct gsc_contour *c = NULL;
	struct gsc_err err = {""};
	quiet_begin();
	struct gsc_load_opts lo;
	gsc_load_opts_init(&lo);
	lo.invert = invert;
	int rc = contour ? gsc_contour_load(path, &lo, &c, &err)
			 : gsc_mask_load(path, &lo, &m, &err);
	long noise = quiet_end();
	assert_eq(rc, want_rc);
	assert_eq(noise, 0);
	check(m == NULL && c == NULL);
	check(strncmp(err.msg, path, strlen(path)) == 0);
	check(strstr(err.msg, want) != NULL);
	printf("  %-30s %s\n", gsc_strerror(rc),
	       strncmp(err.msg, tmpdir, strlen(tmpdir)) == 0
		       ? err.msg + strlen(tmpdir) + 1
		       : err.msg);
	if (rc != want_rc || !strstr(err.msg, want))
		fprintf(stderr, "  expected \"%s\": %s\n", want, err.msg);
	gsc_mask_free(m);
	gsc_contour_free(c);
}

static void
test_errors(void)
{
	char path[PATH_LEN], src[PATH_LEN];
	unsigned char *gray = shape_gray(0);

	printf("error messages:\n");
	tpath(path, "missing.png");
	expect_fail(path, 0, 0, GSC_EIO, "cannot open");
	expect_fail(path, 0, 1, GSC_EIO, "No such file");

	tpath(path, "dir.png");
	require(mkdir(path, 0700) == 0);
	expect_fail(path, 0, 0, GSC_EIO, "is a directory, not a regular file");

	tpath(path, "empty.png");
	write_bytes(path, "", 0);
	expect_fail(path, 0, 0, GSC_EFORMAT, "not a PNG, GIF, JPEG, TIFF, BMP, WebP, PBM, PGM or PPM image");

	tpath(path, "text.pgm");
	write_bytes(path, "hello, world\n", 13);
	expect_fail(path, 0, 1, GSC_EFORMAT, "not a PNG, GIF, JPEG, TIFF, BMP, WebP, PBM, PGM or PPM image");

	tpath(src, "bod-gray8.png");
	tpath(path, "half.png");
	truncate_copy(src, path, 1, 2);
	expect_fail(path, 0, 0, GSC_EFORMAT, "damaged PNG: ");
	/* The signature and nothing else. */
	tpath(path, "sig.png");
	write_bytes(path, "\x89PNG\r\n\x1a\n\0\0", 10);
	expect_fail(path, 0, 0, GSC_EFORMAT, "damaged PNG: ");

	/* A flipped byte in the middle of the pixel data: a CRC error. */
	{
		FILE *f = fopen(src, "rb");
		require(f);
		unsigned char buf[1 << 16];
		size_t n = fread(buf, 1, sizeof buf, f);
		fclose(f);
		buf[n / 2] ^= 0x40;
		tpath(path, "crc.png");
		write_bytes(path, buf, n);
		expect_fail(path, 0, 0, GSC_EFORMAT, "damaged PNG: ");
	}

	tpath(src, "bod-full.gif");
	tpath(path, "half.gif");
	truncate_copy(src, path, 1, 2);
	expect_fail(path, 0, 0, GSC_EFORMAT, "damaged GIF: ");
	tpath(path, "stamp.gif");
	write_bytes(path, "GIF89a", 6);
	expect_fail(path, 0, 1, GSC_EFORMAT, "damaged GIF: ");

	tpath(src, "bod-p5.pgm");
	tpath(path, "half.pgm");
	truncate_copy(src, path, 1, 2);
	expect_fail(path, 0, 0, GSC_EFORMAT, "damaged PGM: ");
	tpath(path, "header.pgm");
	write_bytes(path, "P5\n", 3);
	expect_fail(path, 0, 0, GSC_EFORMAT, "damaged PGM: ");
	tpath(src, "bod-p4.pbm");
	tpath(path, "half.pbm");
	truncate_copy(src, path, 1, 2);
	expect_fail(path, 0, 0, GSC_EFORMAT, "damaged PBM: ");
	tpath(path, "junk.pbm");
	write_bytes(path, "P1\n3 2\n0 1 0\n1 x 1\n", 19);
	expect_fail(path, 0, 0, GSC_EFORMAT, "damaged PBM: ");
	/* Every new format cut short: at an eighth, half, seven eighths and
	 * one byte before its end. */
	static const struct {
		const char *src, *want;
	} cut[] = {
		{"q90-bod-gray.jpg", "damaged JPEG: "},
		{"q90-bod-progressive.jpg", "damaged JPEG: "},
		{"q90-bod-cmyk.jpg", "damaged JPEG: "},
		{"bod-gray8.tif", "damaged TIFF: "},
		{"bod-tiled-be.tif", "damaged TIFF: "},
		{"bod-ifd-first.tif", "damaged TIFF: "},
		{"bod-lossless.webp", "damaged WebP: "},
		{"q90-bod-lossy.webp", "damaged WebP: "},
		{"bod-rgb24.bmp", "damaged BMP: "},
		{"bod-pal8-topdown.bmp", "damaged BMP: "},
		{"bod-alpha32.bmp", "damaged BMP: "},
	};
	for (size_t i = 0; i < sizeof cut / sizeof cut[0]; i++) {
		static const size_t num[] = {1, 4, 7};
		const char *ext = strrchr(cut[i].src, '.');
		char name[64];
		tpath(src, cut[i].src);
		for (size_t k = 0; k < 4; k++) {
			snprintf(name, sizeof name, "cut%zu-%zu%s", i, k, ext);
			tpath(path, name);
			if (k < 3)
				truncate_copy(src, path, num[k], 8);
			else
				truncate_by(src, path, 1);
			expect_fail(path, 0, 0, GSC_EFORMAT, cut[i].want);
		}
	}
	/* A multi-page TIFF cut in its second page: the first is whole, and
	 * read. */
	{
		struct gsc_mask *m = NULL;
		struct gsc_err e2 = {""};
		tpath(src, "bod-pages.tif");
		tpath(path, "pages-cut.tif");
		truncate_by(src, path, 100);
		assert_eq(gsc_mask_load(path, NULL, &m, &e2), 0);
		check(mask_matches(m, 0));
		gsc_mask_free(m);
	}
	tpath(path, "soi.jpg");
	write_bytes(path, "\xff\xd8\xff", 3);
	expect_fail(path, 0, 0, GSC_EFORMAT, "damaged JPEG: ");
	tpath(path, "header.tif");
	write_bytes(path, "II*\0\x08\0\0\0", 8);
	expect_fail(path, 0, 0, GSC_EFORMAT, "TIFF: ");
	tpath(path, "riff.webp");
	write_bytes(path, "RIFF\x04\0\0\0WEBP", 12);
	expect_fail(path, 0, 0, GSC_EFORMAT, "damaged WebP: ");
	tpath(path, "bm.bmp");
	write_bytes(path, "BM", 2);
	expect_fail(path, 0, 0, GSC_EFORMAT, "damaged BMP: truncated header");
	/* An OS/2 2.x header (64 bytes) stb_image does not know; refused
	 * before stb_image sees it (it would try its other formats). */
	{
		unsigned char b[80] = {'B', 'M'};
		put32(b + 14, 64);
		tpath(path, "os2.bmp");
		write_bytes(path, b, sizeof b);
		expect_fail(path, 0, 0, GSC_EFORMAT, "unsupported BMP: header of 64 bytes");
	}
	/* An OS/2 1.x palette BMP: stb_image reads part of its palette from
	 * nowhere, so it is refused by name. */
	{
		unsigned char b[14 + 12 + 3 * 256 + 16 * 16] = {'B', 'M'};
		put32(b + 2, sizeof b);
		put32(b + 10, 14 + 12 + 3 * 256);
		put32(b + 14, 12);
		put16(b + 18, 16);
		put16(b + 20, 16);
		put16(b + 22, 1);
		put16(b + 24, 8);
		tpath(path, "os2pal.bmp");
		write_bytes(path, b, sizeof b);
		expect_fail(path, 0, 0, GSC_EFORMAT, "unsupported BMP: OS/2 1.x palette image");
	}
	/* A 54-byte header of 8000 x 8000 at 24 bits: within the pixel limit,
	 * and refused for its size before stb_image allocates 256 MB. */
	{
		unsigned char b[54];
		bmp_header_only(b, 8000, 8000);
		tpath(path, "bomb.bmp");
		write_bytes(path, b, sizeof b);
		expect_fail(path, 0, 0, GSC_EFORMAT, "damaged BMP: truncated file (54 bytes");
	}
	/* An animated WebP: refused (not its first frame). */
	{
		unsigned char b[30] = "RIFF\x16\0\0\0WEBPVP8X\x0a\0\0\0\x02";
		put16(b + 24, SW - 1);
		put16(b + 27, SH - 1);
		tpath(path, "anim.webp");
		write_bytes(path, b, sizeof b);
		expect_fail(path, 0, 0, GSC_EFORMAT, "animated WebP is not supported");
	}

	tpath(path, "huge.pgm");
	write_bytes(path, "P5\n40000 10\n255\n", 16);
	expect_fail(path, 0, 0, GSC_ERANGE, "at most 32768 pixels a side");
	tpath(path, "huge2.pgm");
	write_bytes(path, "P5\n20000 20000\n255\n", 19);
	expect_fail(path, 0, 0, GSC_ERANGE, "over the limit of 67108864");

	/* Uniform images: no shape, or (inverted) no background. */
	memset(gray, 0, SW * SH);
	tpath(path, "black.png");
	write_png(path, SW, SH, gray, PNG_GRAY8);
	expect_fail(path, 0, 0, GSC_EEMPTY, "empty mask (no shape pixels)");
	expect_fail(path, 1, 1, GSC_EEMPTY, "all foreground");
	memset(gray, 255, SW * SH);
	tpath(path, "white.pgm");
	write_pnm(path, SW, SH, gray, PNM_P5);
	expect_fail(path, 0, 1, GSC_EEMPTY, "empty mask");
	tpath(path, "white.gif");
	write_gif(path, SW, SH, gray, GIF_FULL);
	expect_fail(path, 0, 0, GSC_EEMPTY, "empty mask");

	/* A single bright pixel: too small to trace. */
	memset(gray, 0, SW * SH);
	gray[5 * SW + 7] = 255;
	tpath(path, "dot.png");
	write_png(path, SW, SH, gray, PNG_GRAY8);
	expect_fail(path, 0, 1, GSC_ESMALL, ": shape too small to trace");
	free(gray);
}

/* Sizes an adversary declares (issue 7, item 10): refused from the header,
 * before any pixel buffer exists, under the caller's pixel limit. */
static void
test_limits(void)
{
	char path[PATH_LEN];
	struct gsc_mask *m = NULL;
	struct gsc_err err;
	struct gsc_load_opts lo;
	unsigned char *gray = shape_gray(0);
	/* A 39-byte GIF whose logical screen is 16384 x 13056. */
	static const unsigned char gif[] = {
		'G', 'I', 'F', '8', '9', 'a', 0x00, 0x40, 0x00, 0x33, 0x00, 0x00, 0x00,
		0x2c, 0x00, 0x00, 0x00, 0x00, 0x01, 0x00, 0x01, 0x00, 0x80, 0x00, 0x00,
		0xff, 0xff, 0xff, 0x02, 0x02, 0x44, 0x01, 0x00, 0x3b,
	};
	tpath(path, "screen.gif");
	write_bytes(path, gif, sizeof gif);
	expect_fail(path, 0, 0, GSC_ERANGE, "16384x13056 = 213909504 pixels");
	/* A PNG over a lowered limit, and just within it. */
	tpath(path, "limit.png");
	write_png(path, SW, SH, gray, PNG_RGBA);
	gsc_load_opts_init(&lo);
	lo.max_pixels = SW * SH - 1;
	assert_eq(gsc_mask_load(path, &lo, &m, &err), GSC_ERANGE);
	check(strstr(err.msg, "--max-pixels") != NULL && m == NULL);
	lo.max_pixels = SW * SH;
	assert_eq(gsc_mask_load(path, &lo, &m, &err), 0);
	gsc_mask_free(m);
	/* Each new decoder checks the limit, from the header. */
	{
		static const char *const small[] = {
			"q90-bod-gray.jpg", "q90-bod-cmyk.jpg", "bod-gray8.tif",
			"bod-pages.tif", "bod-lossless.webp", "bod-rgb24.bmp",
			"bod-pal8-topdown.bmp",
		};
		for (size_t i = 0; i < sizeof small / sizeof small[0]; i++) {
			tpath(path, small[i]);
			lo.max_pixels = SW * SH - 1;
			m = NULL;
			assert_eq(gsc_mask_load(path, &lo, &m, &err), GSC_ERANGE);
			check(strstr(err.msg, "40x30 = 1200 pixels, over the limit of 1199") != NULL);
			check(m == NULL);
			lo.max_pixels = SW * SH;
			assert_eq(gsc_mask_load(path, &lo, &m, &err), 0);
			gsc_mask_free(m);
		}
	}
	/* Tiny files that declare huge images: refused from the header. */
	{
		/* A JPEG whose frame header says 30000 x 30000. */
		unsigned char b[1 << 16];
		tpath(path, "q90-bod-gray.jpg");
		FILE *f = fopen(path, "rb");
		require(f);
		size_t n = fread(b, 1, sizeof b, f), k;
		fclose(f);
		for (k = 2; k + 9 < n && !(b[k] == 0xff && b[k + 1] == 0xc0); k++)
			;
		require(k + 9 < n);
		b[k + 5] = b[k + 7] = 30000 >> 8;
		b[k + 6] = b[k + 8] = 30000 & 0xff;
		tpath(path, "huge.jpg");
		write_bytes(path, b, n);
		expect_fail(path, 0, 0, GSC_ERANGE, "JPEG image too large (30000x30000 = 900000000 pixels");
	}
	{
		/* A TIFF directory of 30000 x 30000 8-bit gray in one strip of
		 * 900 MB, in a 122-byte file. */
		static const uint16_t tags[9][2] = {
			{256, 4}, {257, 4}, {258, 3}, {259, 3}, {262, 3},
			{273, 4}, {277, 3}, {278, 4}, {279, 4}};
		static const uint32_t vals[9] = {30000, 30000, 8, 1, 1, 8, 1,
						 30000, 900000000};
		unsigned char b[8 + 2 + 9 * 12 + 4] = {'I', 'I', 42, 0, 8};
		put16(b + 8, 9);
		for (size_t i = 0; i < 9; i++) {
			unsigned char *e = b + 10 + 12 * i;
			put16(e, tags[i][0]);
			put16(e + 2, tags[i][1]);
			put32(e + 4, 1);
			if (tags[i][1] == 3)
				put16(e + 8, (unsigned)vals[i]);
			else
				put32(e + 8, vals[i]);
		}
		tpath(path, "huge.tif");
		write_bytes(path, b, sizeof b);
		expect_fail(path, 0, 0, GSC_ERANGE, "TIFF image too large (30000x30000 = 900000000 pixels");
	}
	{
		/* A WebP extended header of a 16384 x 16384 canvas. */
		unsigned char b[30] = "RIFF\x16\0\0\0WEBPVP8X\x0a\0\0\0\0";
		put16(b + 24, 16383);
		put16(b + 27, 16383);
		tpath(path, "huge.webp");
		write_bytes(path, b, sizeof b);
		expect_fail(path, 0, 0, GSC_ERANGE, "WebP image too large (16384x16384 = 268435456 pixels");
	}
	{
		/* A BMP header of 30000 x 30000 at 24 bits, and no pixels. */
		unsigned char b[54];
		bmp_header_only(b, 30000, 30000);
		tpath(path, "huge.bmp");
		write_bytes(path, b, sizeof b);
		expect_fail(path, 0, 0, GSC_ERANGE, "BMP image too large (30000x30000 = 900000000 pixels");
	}
	/* Beyond GSC_MAX_SIDE whatever the limit. */
	lo.max_pixels = SIZE_MAX;
	tpath(path, "wide.pgm");
	write_bytes(path, "P5\n40000 1\n255\n", 15);
	assert_eq(gsc_mask_load(path, &lo, &m, &err), GSC_ERANGE);
	/* Not regular files. */
	tpath(path, "fifo.png");
	require(mkfifo(path, 0600) == 0);
	expect_fail(path, 0, 0, GSC_EIO, "is a FIFO, not a regular file");
	unlink(path);
	free(gray);
}

static void
test_text(void)
{
	char path[PATH_LEN];
	struct gsc_contour *c = NULL;
	tpath(path, "tri.txt");
	write_bytes(path, "# a triangle\n0 0\n0 10\n10 0\n", 27);
	assert_eq(gsc_contour_load(path, NULL, &c, NULL), 0);
	require(c);
	assert_eq(c->n, 3);
	gsc_contour_free(c);
}

/* ---- randomised tracing ------------------------------------------------- */

static uint64_t rng_state;

static uint64_t
rng(void)
{
	/* xorshift64* */
	rng_state ^= rng_state >> 12;
	rng_state ^= rng_state << 25;
	rng_state ^= rng_state >> 27;
	return rng_state * 2685821657736338717ULL;
}

/* Labels the 8-connected component of fg pixels containing seed with lab. */
static size_t
flood8(const unsigned char *px, int *label, size_t w, size_t h, size_t seed,
       int lab, size_t *stack)
{
	size_t n = 0, top = 0;
	label[seed] = lab;
	stack[top++] = seed;
	while (top) {
		size_t p = stack[--top];
		n++;
		long x = (long)(p % w), y = (long)(p / w);
		for (long dy = -1; dy <= 1; dy++)
			for (long dx = -1; dx <= 1; dx++) {
				long qx = x + dx, qy = y + dy;
				if (qx < 0 || qy < 0 || qx >= (long)w ||
				    qy >= (long)h)
					continue;
				size_t q = (size_t)qy * w + (size_t)qx;
				if (px[q] && !label[q]) {
					label[q] = lab;
					stack[top++] = q;
				}
			}
	}
	return n;
}

/* Property test on random masks: the contour is a closed 8-chain of pixels
 * of the largest component, visits every pixel of it that is 4-adjacent to
 * its outside (background 4-connected to beyond the image), and runs
 * counter-clockwise. */
static void
test_random(uint64_t seed)
{
	enum { W = 24, H = 20, ROUNDS = 400 };
	unsigned char px[W * H];
	int label[W * H];
	size_t stack[W * H * 9];
	unsigned char outside[(W + 2) * (H + 2)];
	size_t failures = 0;

	printf("random tracing, seed %" PRIu64 "\n", seed);
	rng_state = seed ? seed : 1;
	for (int round = 0; round < ROUNDS; round++) {
		unsigned density = 25 + (unsigned)(rng() % 50);
		for (size_t i = 0; i < W * H; i++)
			px[i] = rng() % 100 < density;
		/* Reference labelling. */
		memset(label, 0, sizeof label);
		size_t best = 0;
		int best_lab = 0, nlab = 0;
		for (size_t i = 0; i < W * H; i++)
			if (px[i] && !label[i]) {
				size_t n = flood8(px, label, W, H, i, ++nlab,
						  stack);
				if (n > best) {
					best = n;
					best_lab = nlab;
				}
			}
		struct gsc_mask m = {W, H, px};
		struct gsc_contour *c = NULL;
		int rc = gsc_contour_trace(&m, &c, NULL);
		if (best == 0) {
			assert_eq(rc, GSC_EEMPTY);
			continue;
		}
		if (best == W * H) {
			assert_eq(rc, GSC_EEMPTY);
			continue;
		}
		if (best <= 2) {
			assert_eq(rc, GSC_ESMALL);
			continue;
		}
		assert_eq(rc, 0);
		if (rc)
			continue;
		int ok = chain_ok(c) && area(c) <= 0;
		/* Outside of the best component alone, 4-connected, in a
		 * padded frame. */
		memset(outside, 0, sizeof outside);
		size_t top = 0;
		outside[0] = 1;
		stack[top++] = 0;
		while (top) {
			size_t p = stack[--top];
			long x = (long)(p % (W + 2)), y = (long)(p / (W + 2));
			static const long d4[4][2] = {
				{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
			for (int k = 0; k < 4; k++) {
				long qx = x + d4[k][0], qy = y + d4[k][1];
				if (qx < 0 || qy < 0 || qx >= W + 2 ||
				    qy >= H + 2)
					continue;
				size_t q = (size_t)qy * (W + 2) + (size_t)qx;
				int in_best = qx >= 1 && qy >= 1 && qx <= W &&
					qy <= H &&
					label[(qy - 1) * W + qx - 1] == best_lab;
				if (!outside[q] && !in_best) {
					outside[q] = 1;
					stack[top++] = q;
				}
			}
		}
		unsigned char onchain[W * H];
		memset(onchain, 0, sizeof onchain);
		for (size_t i = 0; i < c->n; i++) {
			size_t x = (size_t)c->p[i].x, y = (size_t)c->p[i].y;
			if (c->p[i].x < 0 || x >= W || c->p[i].y < 0 ||
			    y >= H || label[y * W + x] != best_lab)
				ok = 0;
			else
				onchain[y * W + x] = 1;
		}
		for (size_t y = 0; y < H; y++)
			for (size_t x = 0; x < W; x++) {
				if (label[y * W + x] != best_lab)
					continue;
				size_t q = (y + 1) * (W + 2) + x + 1;
				int edge = outside[q - 1] || outside[q + 1] ||
					outside[q - (W + 2)] ||
					outside[q + (W + 2)];
				if (edge && !onchain[y * W + x])
					ok = 0;
			}
		if (!ok && failures++ < 3) {
			fprintf(stderr, "random round %d: bad contour\n", round);
			for (size_t y = 0; y < H; y++) {
				for (size_t x = 0; x < W; x++)
					fputc(label[y * W + x] == best_lab
						      ? (onchain[y * W + x] ? 'O'
									    : '#')
						      : px[y * W + x] ? '+' : '.',
					      stderr);
				fputc('\n', stderr);
			}
		}
		check(ok);
		gsc_contour_free(c);
	}
}

static void
test_kimia(void)
{
	const char *data = test_data_dir();
	if (!data) {
		printf("kimia99: no data, skipped\n");
		return;
	}
	char path[4096 + 300], line[256];
	snprintf(path, sizeof path, "%s/kimia99/labels.tsv", data);
	FILE *f = fopen(path, "r");
	require(f);
	size_t count = 0, nmin = SIZE_MAX, nmax = 0;
	size_t otsu_images = 0, otsu_pixels = 0;
	int header = 1;
	while (fgets(line, sizeof line, f)) {
		if (header) {
			header = 0;
			continue;
		}
		line[strcspn(line, "\t\r\n")] = '\0';
		if (!line[0])
			continue;
		snprintf(path, sizeof path, "%s/kimia99/%s", data, line);
		struct gsc_contour *c = NULL;
		struct gsc_err err = {""};
		int rc = gsc_contour_load(path, NULL, &c, &err);
		assert_eq(rc, 0);
		if (rc) {
			fprintf(stderr, "  %s\n", err.msg);
			continue;
		}
		/* Otsu against the border rule on the Kimia set. */
		{
			struct gsc_mask *mb = NULL, *mo = NULL;
			struct gsc_load_opts lo;
			gsc_load_opts_init(&lo);
			require(gsc_mask_load(path, &lo, &mb, &err) == 0);
			lo.binarise = GSC_BINARISE_OTSU;
			assert_eq(gsc_mask_load(path, &lo, &mo, &err), 0);
			size_t d = 0;
			for (size_t k = 0; mo && k < mb->w * mb->h; k++)
				d += mb->px[k] != mo->px[k];
			otsu_images += d > 0;
			otsu_pixels += d;
			gsc_mask_free(mb);
			gsc_mask_free(mo);
		}
		check(c->n >= 100);
		check(area(c) < 0);
		check(chain_ok(c));
		if (c->n < 100 || area(c) >= 0)
			fprintf(stderr, "  %s: %zu points, area %g\n", line,
				c->n, area(c));
		nmin = c->n < nmin ? c->n : nmin;
		nmax = c->n > nmax ? c->n : nmax;
		count++;
		gsc_contour_free(c);
	}
	fclose(f);
	check(count > 0);
	printf("kimia99: %zu shapes, %zu..%zu contour points\n", count, nmin,
	       nmax);
	printf("kimia99: Otsu's masks differ from the border rule's in %zu "
	       "images, %zu pixels\n", otsu_images, otsu_pixels);
}

static void
remove_tmpdir(void)
{
	DIR *d = opendir(tmpdir);
	require(d);
	struct dirent *e;
	char path[PATH_LEN];
	while ((e = readdir(d))) {
		if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, ".."))
			continue;
		tpath(path, e->d_name);
		if (unlink(path) != 0)
			check(rmdir(path) == 0);
	}
	closedir(d);
	check(rmdir(tmpdir) == 0);
}

int
main(int argc, char **argv)
{
	uint64_t seed = test_seed(argc, argv, 20240611);
	const char *base = getenv("TMPDIR");
	snprintf(tmpdir, sizeof tmpdir, "%s/gsc-test-image-XXXXXX",
		 base && *base ? base : "/tmp");
	require(mkdtemp(tmpdir));
	tpath(noise_path, "stderr.txt");

	test_formats();
	test_lossy();
	test_otsu();
	test_tiff_bands();
	test_rectangles();
	test_hole();
	test_components();
	test_border();
	test_degenerate();
	test_errors();
	test_limits();
	test_text();
	test_random(seed);
	test_kimia();

	remove_tmpdir();
	return test_exit();
}
