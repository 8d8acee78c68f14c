/* fuzz-image: libFuzzer harness for the image loaders (PNG, GIF, JPEG,
 * TIFF, WebP, BMP, PBM, PGM, PPM), both binarisations and the tracer
 * behind them: any bytes, decoded from memory through
 * fmemopen, under a small pixel limit so that each input runs fast.
 * Whatever the bytes, the loader returns a mask or an error with a
 * message; a mask traces to a contour or an error. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "gsc.h"
#include "image-priv.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	struct gsc_load_opts lo;
	struct gsc_mask *m = NULL;
	struct gsc_contour *c = NULL;
	struct gsc_err err;
	if (!size)
		return 0;
	FILE *f = fmemopen((void *)data, size, "rb");
	if (!f)
		return 0;
	gsc_load_opts_init(&lo);
	lo.max_pixels = 1 << 18;
	lo.invert = data[size - 1] & 1;
	lo.binarise = data[size - 1] & 2 ? GSC_BINARISE_OTSU : GSC_BINARISE_BORDER;
	err.msg[0] = 0;
	int rc = image_load_stream(f, "fuzz", &lo, &m, &err);
	fclose(f);
	if (rc) {
		if (m || !err.msg[0])
			abort(); /* a failure owns nothing and says why */
		return 0;
	}
	if (!m || m->w * m->h > lo.max_pixels)
		abort();
	if (gsc_contour_trace(m, &c, &err) == 0) {
		if (c->n < 3)
			abort();
		gsc_contour_free(c);
	}
	gsc_mask_free(m);
	return 0;
}
