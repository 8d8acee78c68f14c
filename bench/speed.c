/* speed: single-thread timings of the core at n = 100 points: image to
 * contour for a 256 x 256 silhouette, descriptor from a contour, and the
 * full correspondence cost of a pair, for the descriptor and matcher
 * settings that matter (gsc with the anchors of section 3.2, the issue's
 * 20 us target; the default gsc+sc with the order-preserving DP).  Medians
 * over repeated batches; the checksums catch a faster but wrong run.
 * Then the kernels of the default pair apart, each against its hardware
 * bound: the A_S fill (gsc_match_dissim) in operations per cycle and the
 * order-preserving DP in cycles per cell, the cycle measured here by a
 * chain of dependent integer additions (cycle_ns).
 * Usage: speed [PAIRS] (default 2000 pairs per batch). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "assign-priv.h"
#include "bench.h"
#include "gsc.h"
#include "gsc-shapegen.h"

#define BATCHES 15
#define NS 8

static const char *const names[NS] = {"L", "L-bent", "mushroom", "mushroom-bent",
				      "star", "ellipse", "hand", "fish"};

struct setting {
	const char *what;
	enum gsc_desc_kind kind;
	enum gsc_matching matching;
};

/* Nanoseconds a cycle: a chain of n dependent integer additions, one
 * cycle each on every x86-64 core (float additions are not: 4 cycles on
 * Skylake, 3 on Zen, 2 on Golden Cove); the empty asm keeps the compiler
 * from folding the chain. */
static double
cycle_ns(void)
{
	double best = 1e9;
	for (int b = 0; b < BATCHES; b++) {
		uint64_t x = (uint64_t)b;
		size_t n = 20000000;
		double t0 = bench_now();
		for (size_t i = 0; i < n; i++) {
			x += i;
#if defined(__GNUC__) && defined(__x86_64__)
			__asm__ volatile("" : "+r"(x));
#endif
		}
		double t = bench_now() - t0;
		if (x == 42)
			printf(" ");
		if (t / (double)n < best)
			best = t / (double)n;
	}
	return best * 1e9;
}

/* The default pair's two kernels on the pairs of the table above: median
 * time of the fill and of the DP, the work each does, and its rate
 * against the bound. */
static int
kernels(struct gsc_contour *const *c, size_t reps)
{
	struct gsc_desc_opts dopt;
	struct gsc_match_opts mopt;
	struct gsc_err err;
	struct gsc_desc *d[NS];
	gsc_desc_opts_init(&dopt);
	gsc_match_opts_init(&mopt);
	for (size_t i = 0; i < NS; i++)
		if (gsc_desc_compute(c[i], &dopt, &d[i], &err)) {
			fprintf(stderr, "speed: %s\n", err.msg);
			return 1;
		}
	size_t n = d[0]->n, dim = d[0]->dim, split = d[0]->split;
	float *A = malloc(n * n * sizeof *A);
	uint32_t *to = malloc(n * sizeof *to);
	struct assign_ws *as = assign_ws_new();
	if (!A || !to || !as)
		return 1;
	size_t np = reps / 10 + 1;
	double tf[BATCHES], tdp[BATCHES], cells = 0;
	for (int b = 0; b < BATCHES; b++) {
		double fill = 0, dp = 0;
		for (size_t r = 0; r < np; r++) {
			const struct gsc_desc *x = d[r % NS], *y = d[(r / NS + r + 1) % NS];
			double t0 = bench_now(), cost, mean = 0;
			if (gsc_match_dissim(x, y, A, &err))
				return 1;
			double t1 = bench_now();
			for (size_t k = 0; k < n * n; k++)
				mean += A[k];
			mean /= (double)(n * n);
			double t2 = bench_now();
			if (assign_dp_cyclic(as, A, n, n, (float)(mopt.occlusion * mean), 0, to,
					     &cost))
				return 1;
			double t3 = bench_now();
			fill += t1 - t0;
			dp += t3 - t2;
			if (b == 0) {
				size_t ce, pr;
				assign_ws_dp_stats(as, &ce, &pr);
				cells += (double)ce;
			}
		}
		tf[b] = fill / (double)np;
		tdp[b] = dp / (double)np;
	}
	cells /= (double)np;
	double ns = cycle_ns(), f = bench_median(tf, BATCHES), p = bench_median(tdp, BATCHES);
	/* The fill: per entry and dimension a subtraction and a multiply-add
	 * on the gsc part, a multiply-add on the shape contexts (dot
	 * products), 16 floats an operation with AVX-512, two a cycle. */
	double ops = (double)(n * n) * (2.0 * (double)split + (double)(dim - split));
	double fc = f * 1e9 / ns, pc = p * 1e9 / ns;
	printf("kernels of the default pair (n = %zu, %zu + %zu floats a point), cycle %.3f ns\n",
	       n, split, dim - split, ns);
	printf("  A_S fill:  %7.1f us, %.2f M float ops, %5.1f a cycle (bound 32: %.0f%%)\n",
	       1e6 * f, ops / 1e6, ops / fc, 100 * ops / fc / 32);
	printf("  cyclic DP: %7.1f us, %.0f cells (%.2f n^2), %.2f cycles a cell\n", 1e6 * p,
	       cells, cells / (double)(n * n), pc / cells);
	free(A);
	free(to);
	assign_ws_free(as);
	for (size_t i = 0; i < NS; i++)
		gsc_desc_free(d[i]);
	return 0;
}

int
main(int argc, char **argv)
{
	size_t reps = 2000;
	if (argc > 1) {
		char *end;
		unsigned long v = strtoul(argv[1], &end, 10);
		if (!strcmp(argv[1], "-h") || !strcmp(argv[1], "--help")) {
			printf("Usage: speed [PAIRS]\nSingle-thread timings of the core at n = 100 "
			       "points and the default pair's kernels against their bounds;\n"
			       "PAIRS pairs a batch for the anchor matchers (default 2000), a tenth "
			       "for the others.\n");
			return 0;
		}
		if (end == argv[1] || *end || v == 0 || argc > 2) {
			fprintf(stderr, "speed: expected a positive number of pairs, not '%s' "
					"(see --help)\n", argv[1]);
			return 2;
		}
		reps = v;
	}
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
	printf("  targets (issue 9): default pair <= 40 us, gsc anchors pair <= 15 us\n");
	if (kernels(c, reps))
		return 1;
	gsc_match_ws_free(ws);
	for (size_t i = 0; i < NS; i++) {
		gsc_contour_free(c[i]);
		gsc_mask_free(m[i]);
	}
	return 0;
}
