/* speed: single-thread timings of the core at the default setting (n = 100):
 * image to contour for a 256 x 256 silhouette, descriptor from a contour,
 * and the full correspondence cost of a pair.  Medians over repeated
 * batches; the checksum catches a faster but wrong run.
 * Usage: speed [REPEATS] (default 2000 pairs per batch). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bench.h"
#include "gsc.h"

#define BATCHES 15

int
main(int argc, char **argv)
{
	size_t reps = argc > 1 ? strtoul(argv[1], NULL, 10) : 2000;
	const char *names[] = {"L", "L-bent", "mushroom", "mushroom-bent",
			       "star", "ellipse", "hand", "fish"};
	const size_t ns = sizeof names / sizeof names[0];
	struct gsc_contour *c[8];
	struct gsc_mask *m[8];
	struct gsc_desc *d[8];
	struct gsc_err err;
	struct gsc_desc_opts dopt;
	struct gsc_match_opts mopt;
	gsc_desc_opts_init(&dopt);
	gsc_match_opts_init(&mopt);
	for (size_t i = 0; i < ns; i++) {
		struct gsc_shapegen_opts go;
		struct gsc_contour *poly;
		gsc_shapegen_opts_init(&go);
		go.rotation = 0.3 * (double)i;
		if (gsc_shapegen_polygon(names[i], &go, &poly, &err) ||
		    gsc_shapegen_render(poly, 256, 256, &m[i], &err) ||
		    gsc_contour_trace(m[i], &c[i], &err) ||
		    gsc_desc_compute(c[i], &dopt, &d[i], &err)) {
			fprintf(stderr, "speed: %s: %s\n", names[i], err.msg);
			return 1;
		}
		gsc_contour_free(poly);
	}
	double tt[BATCHES], td[BATCHES], tm[BATCHES], checksum = 0;
	size_t ntrace = reps / 20 + 1, ndesc = reps / 4 + 1;
	struct gsc_match_ws *ws = gsc_match_ws_new();
	for (int b = 0; b < BATCHES; b++) {
		double t0 = bench_now();
		for (size_t r = 0; r < ntrace; r++) {
			struct gsc_contour *x;
			if (gsc_contour_trace(m[r % ns], &x, &err))
				return 1;
			gsc_contour_free(x);
		}
		double t1 = bench_now();
		for (size_t r = 0; r < ndesc; r++) {
			struct gsc_desc *x;
			if (gsc_desc_compute(c[r % ns], &dopt, &x, &err))
				return 1;
			gsc_desc_free(x);
		}
		double t2 = bench_now();
		double sum = 0;
		for (size_t r = 0; r < reps; r++) {
			double cost;
			if (gsc_match(ws, d[r % ns], d[(r / ns + r + 1) % ns],
				      &mopt, &cost, NULL, NULL, &err))
				return 1;
			sum += cost;
		}
		double t3 = bench_now();
		if (b == 0)
			checksum = sum;
		tt[b] = (t1 - t0) / (double)ntrace;
		td[b] = (t2 - t1) / (double)ndesc;
		tm[b] = (t3 - t2) / (double)reps;
	}
	printf("gsc speed, 1 thread, n = %zu points, dim = %zu, %d batches (median)\n",
	       d[0]->n, d[0]->dim, BATCHES);
	printf("  image to contour (256x256):  %8.1f us   (target: none)\n", 1e6 * bench_median(tt, BATCHES));
	printf("  descriptor from a contour:   %8.1f us   (target <= 50 us)\n", 1e6 * bench_median(td, BATCHES));
	printf("  correspondence cost / pair:  %8.2f us   (target <= 20 us)\n", 1e6 * bench_median(tm, BATCHES));
	printf("  checksum %.6f over %zu pairs\n", checksum, reps);
	gsc_match_ws_free(ws);
	for (size_t i = 0; i < ns; i++) {
		gsc_desc_free(d[i]);
		gsc_contour_free(c[i]);
		gsc_mask_free(m[i]);
	}
	return 0;
}
