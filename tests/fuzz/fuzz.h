/* fuzz.h: what the harnesses check of a descriptor they obtained: matched
 * with itself in every mode (mirrored or not), it gives a finite cost or an
 * error, never an abort. */
#ifndef GSC_FUZZ_H
#define GSC_FUZZ_H

#include <math.h>
#include <stdlib.h>

#include "gsc.h"

static inline void
fuzz_self_match(const struct gsc_desc *d)
{
	struct gsc_match_ws *ws = gsc_match_ws_new();
	struct gsc_match_opts mo;
	struct gsc_err err;
	double cost;
	gsc_match_opts_init(&mo);
	for (int m = GSC_MATCHING_BEST; ws && m <= GSC_MATCHING_DP; m++) {
		mo.matching = (enum gsc_matching)m;
		mo.mirror = m & 1;
		if (gsc_match(ws, d, d, &mo, &cost, NULL, NULL, &err) == 0 && !isfinite(cost))
			abort();
	}
	gsc_match_ws_free(ws);
}

#endif
