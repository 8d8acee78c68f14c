/* speed: single-thread timings of the core at n = 100 points: image to
 * contour for a 256 x 256 silhouette, descriptor from a contour, and the
 * full correspondence cost of a pair, for the descriptor and matcher
 * settings that matter (gsc with the anchors of section 3.2, the issue's
 * 20 us target; the default gsc+sc with the order-preserving DP).  Medians
 * over repeated batches; the checksums catch a faster but wrong run.
 * Usage: speed [PAIRS] (default 2000 pairs per batch). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bench.h"
#include "gsc.h"

#define BATCHES 15
#define NS 8

static const char *const names[NS] = {"L", "L-bent", "mushroom", "mushroom-bent",
				      "star", "ellipse", "hand", "fish"};

struct setting {
	const char *what;
	enum gsc_desc_kind kind;
	enum gsc_matching matching;
};

int
main(int argc, char **argv)
{
	size_t reps = argc > 1 ? strtoul(argv[1], NULL, 10) : 2000;
	const struct setting set[] = {
		{"gsc, anchors (section 3.2)", GSC_DESC_GSC, GSC_MATCHING_ANCHOR},
		{"gsc, dp", GSC_DESC_GSC, GSC_MATCHING_DP},
		{"gsc+sc, anchors", GSC_DESC_GSCSC, GSC_MATCHING_ANCHOR},
		{"gsc+sc, hungarian", GSC_DESC_GSCSC, GSC_MATCHING_HUNGARIAN},
		{"gsc+sc, dp (default)", GSC_DESC_GSCSC, GSC_MATCHING_DP},
	};
	struct gsc_contour *c[NS];
	struct gsc_mask *m[NS];
	struct gsc_err err;
	for (size_t i = 0; i < NS; i++) {
		struct gsc_shapegen_opts go;
		struct gsc_contour *poly;
		gsc_shapegen_opts_init(&go);
		go.rotation = 0.3 * (double)i;
		if (gsc_shapegen_polygon(names[i], &go, &poly, &err) ||
		    gsc_shapegen_render(poly, 256, 256, &m[i], &err) ||
		    gsc_contour_trace(m[i], &c[i], &err)) {
			fprintf(stderr, "speed: %s: %s\n", names[i], err.msg);
			return 1;
		}
		gsc_contour_free(poly);
	}
	printf("gsc speed, 1 thread, n = 100 points, %d batches (median)\n", BATCHES);
	double tt[BATCHES];
	size_t ntrace = reps / 20 + 1;
	for (int b = 0; b < BATCHES; b++) {
		double t0 = bench_now();
		for (size_t r = 0; r < ntrace; r++) {
			struct gsc_contour *x;
			if (gsc_contour_trace(m[r % NS], &x, &err))
				return 1;
			gsc_contour_free(x);
		}
		tt[b] = (bench_now() - t0) / (double)ntrace;
	}
	printf("  image to contour (256x256): %8.1f us\n", 1e6 * bench_median(tt, BATCHES));
	printf("  %-28s %10s %12s %12s\n", "setting", "descriptor", "pair", "checksum");
	struct gsc_match_ws *ws = gsc_match_ws_new();
	for (size_t s = 0; s < sizeof set / sizeof set[0]; s++) {
		struct gsc_desc_opts dopt;
		struct gsc_match_opts mopt;
		struct gsc_desc *d[NS];
		gsc_desc_opts_init(&dopt);
		gsc_match_opts_init(&mopt);
		dopt.kind = set[s].kind;
		mopt.matching = set[s].matching;
		for (size_t i = 0; i < NS; i++)
			if (gsc_desc_compute(c[i], &dopt, &d[i], &err)) {
				fprintf(stderr, "speed: %s\n", err.msg);
				return 1;
			}
		/* The slow matchers get fewer pairs per batch. */
		size_t np = set[s].matching == GSC_MATCHING_ANCHOR ? reps : reps / 10 + 1;
		size_t ndesc = reps / 4 + 1;
		double td[BATCHES], tm[BATCHES], checksum = 0;
		for (int b = 0; b < BATCHES; b++) {
			double t1 = bench_now();
			for (size_t r = 0; r < ndesc; r++) {
				struct gsc_desc *x;
				if (gsc_desc_compute(c[r % NS], &dopt, &x, &err))
					return 1;
				gsc_desc_free(x);
			}
			double t2 = bench_now(), sum = 0;
			for (size_t r = 0; r < np; r++) {
				double cost;
				if (gsc_match(ws, d[r % NS], d[(r / NS + r + 1) % NS], &mopt,
					      &cost, NULL, NULL, &err))
					return 1;
				sum += cost;
			}
			double t3 = bench_now();
			if (b == 0)
				checksum = sum;
			td[b] = (t2 - t1) / (double)ndesc;
			tm[b] = (t3 - t2) / (double)np;
		}
		printf("  %-28s %7.1f us %9.1f us %12.4f\n", set[s].what,
		       1e6 * bench_median(td, BATCHES), 1e6 * bench_median(tm, BATCHES),
		       checksum);
		for (size_t i = 0; i < NS; i++)
			gsc_desc_free(d[i]);
	}
	printf("  targets (issue 2, gsc with anchors): descriptor <= 50 us, pair <= 20 us\n");
	gsc_match_ws_free(ws);
	for (size_t i = 0; i < NS; i++) {
		gsc_contour_free(c[i]);
		gsc_mask_free(m[i]);
	}
	return 0;
}
