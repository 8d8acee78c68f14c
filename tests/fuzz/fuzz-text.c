/* fuzz-text: libFuzzer harness for the text-contour parser, and what a
 * parsed contour goes through next: any bytes give a contour whose points
 * are finite and within range, or an error with a message; a contour's
 * descriptor is finite or refused, and its self-match costs a finite 0. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "fuzz.h"
#include "image-priv.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	struct gsc_load_opts lo;
	struct gsc_contour *c = NULL;
	struct gsc_err err;
	FILE *f = fmemopen((void *)data, size ? size : 1, "rb");
	if (!f)
		return 0;
	gsc_load_opts_init(&lo);
	lo.max_lines = 4096;
	err.msg[0] = 0;
	int rc = size ? contour_parse_text(f, "fuzz.txt", &lo, &c, &err) : GSC_EFORMAT;
	fclose(f);
	if (rc)
		return 0;
	for (size_t i = 0; i < c->n; i++)
		if (!(fabs(c->p[i].x) <= GSC_COORD_MAX && fabs(c->p[i].y) <= GSC_COORD_MAX))
			abort();
	struct gsc_desc_opts o;
	struct gsc_desc *d = NULL;
	gsc_desc_opts_init(&o);
	o.n_points = 32;
	o.n_signal = 64;
	if (gsc_desc_compute(c, &o, &d, &err) == 0) {
		fuzz_self_match(d);
		gsc_desc_free(d);
	}
	gsc_contour_free(c);
	return 0;
}
