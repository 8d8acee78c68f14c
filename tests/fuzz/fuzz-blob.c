/* fuzz-blob: libFuzzer harness for the store's BLOB decoders (descriptor,
 * contour, pooled vector: blob.c), the bytes a damaged or hostile store
 * hands back.  A decoded descriptor is finite by contract: it is matched
 * with itself in every mode, which must not abort and must give a finite
 * cost or an error. */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

#include "fuzz.h"
#include "index-priv.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	struct gsc_err err;
	struct gsc_desc *d = NULL;
	struct gsc_contour *c = NULL;
	float v[128];
	if (blob_desc_decode(data, size, &d, &err) == 0) {
		for (size_t k = 0; k < d->n * d->dim; k++)
			if (!isfinite(d->v[k]))
				abort();
		/* Matching is quadratic: only the small ones. */
		if (d->n <= 256)
			fuzz_self_match(d);
		gsc_desc_free(d);
	}
	if (blob_contour_decode(data, size, &c, &err) == 0) {
		if (c->n < 3)
			abort();
		gsc_contour_free(c);
	}
	/* A pooled vector of either width (size / 4 floats, size / 2 halves). */
	for (size_t w = 4; w >= 2; w -= 2)
		if (size % w == 0 && size / w <= 128 && blob_pooled_decode(data, size, v, size / w) == 0)
			for (size_t k = 0; k < size / w; k++)
				if (!isfinite(v[k]))
					abort();
	return 0;
}
