/* assign-speed: single-thread timings of the one-to-one solvers of
 * core/assign.c at n = na = nb = 50, 100, 200: the assignment (Hungarian),
 * the cyclic order-preserving DP (Maes' bisection, and the full DP per start
 * for comparison), on random costs and on the A_S matrix of a real pair
 * (the L and its bent twin of Fig. 1, default gsc descriptors).  Medians
 * over batches; the checksum (sum of the costs of the distinct matrices,
 * the same for the fast and the full DP) catches a faster but wrong run.
 * Occlusion is half the mean entry of the matrix. Usage: assign-speed [REPS]
 * (calls per batch at n = 100, default 200; scaled by (100 / n)^2 at the other
 * sizes). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "assign-priv.h"
#include "bench.h"
#include "gsc.h"
#include "gsc-shapegen.h"

#define BATCHES 15
#define POOL 4

enum { S_HUNG, S_DP, S_DPREV, S_NAIVE, NSOLVERS };
static const char *solver_name[NSOLVERS] = {
    "hungarian", "dp-cyclic", "dp-cyclic reverse", "dp-cyclic naive"};

/* The A_S matrix (na = nb = n) of L against L-bent; 0 or -1. */
static int
real_pair(size_t n, float *C)
{
	const char *names[2] = {"L", "L-bent"};
	struct gsc_desc *d[2] = {NULL, NULL};
	struct gsc_err err;
	struct gsc_desc_opts o;
	int rc = -1;
	gsc_desc_opts_init(&o);
	o.n_points = n;
	for (int k = 0; k < 2; k++) {
		struct gsc_shapegen_opts go;
		struct gsc_contour *poly = NULL, *c = NULL;
		struct gsc_mask *m = NULL;
		gsc_shapegen_opts_init(&go);
		go.rotation = 0.4 * k;
		int r = gsc_shapegen_polygon(names[k], &go, &poly, &err) ||
			gsc_shapegen_render(poly, 256, 256, &m, &err) ||
			gsc_contour_trace(m, &c, &err) ||
			gsc_desc_compute(c, &o, &d[k], &err);
		gsc_contour_free(poly);
		gsc_contour_free(c);
		gsc_mask_free(m);
		if (r) {
			fprintf(stderr, "assign-speed: %s: %s\n", names[k],
				err.msg);
			goto out;
		}
	}
	if (gsc_match_dissim(d[0], d[1], C, &err)) {
		fprintf(stderr, "assign-speed: %s\n", err.msg);
		goto out;
	}
	rc = 0;
out:
	gsc_desc_free(d[0]);
	gsc_desc_free(d[1]);
	return rc;
}

static float
mean_of(const float *C, size_t n)
{
	double s = 0;
	for (size_t k = 0; k < n; k++)
		s += C[k];
	return (float)(s / (double)n);
}

static int
run(struct assign_ws *ws, int solver, const float *C, size_t n, float occ,
    uint32_t *to, double *cost)
{
	switch (solver) {
	case S_HUNG:
		return assign_hungarian(ws, C, n, n, to, cost);
	case S_DP:
		return assign_dp_cyclic(ws, C, n, n, occ, 0, to, cost);
	case S_DPREV:
		return assign_dp_cyclic(ws, C, n, n, occ, 1, to, cost);
	default:
		return assign_dp_cyclic_naive(ws, C, n, n, occ, 0, to, cost);
	}
}

int
main(int argc, char **argv)
{
	size_t reps100 = argc > 1 ? strtoul(argv[1], NULL, 10) : 200;
	static const size_t sizes[] = {50, 100, 200};
	struct assign_ws *ws = assign_ws_new();
	float *pool = malloc(POOL * 200 * 200 * sizeof *pool);
	uint32_t *to = malloc(200 * sizeof *to);
	float occ[POOL];
	uint64_t rs = 20240611;
	if (!ws || !pool || !to || !reps100)
		return 1;
	printf("assign-speed, 1 thread, n = na = nb, %d batches (median us per "
	       "call)\n",
	       BATCHES);
	printf("  %4s  %-18s %-7s %10s  %s\n", "n", "solver", "costs", "us",
	       "checksum");
	for (size_t a = 0; a < sizeof sizes / sizeof sizes[0]; a++) {
		size_t n = sizes[a], nn = n * n;
		size_t reps = (size_t)((double)reps100 * 1e4 / (double)nn);
		if (reps < 1)
			reps = 1;
		for (int input = 0; input < 2; input++) {
			/* Random: POOL uniform matrices.  Real: the same
			 * pair, one matrix. */
			size_t npool = input ? 1 : POOL;
			for (size_t p = 0; p < npool; p++) {
				float *C = pool + p * nn;
				if (input) {
					if (real_pair(n, C))
						return 1;
				} else {
					for (size_t k = 0; k < nn; k++)
						C[k] = (float)bench_unif(&rs);
				}
				occ[p] = 0.5f * mean_of(C, nn);
			}
			for (int solver = 0; solver < NSOLVERS; solver++) {
				/* The full DP is O(n^3): fewer calls. */
				size_t r =
				    solver == S_NAIVE ? reps / 8 + 1 : reps;
				double t[BATCHES], checksum = 0;
				for (int b = 0; b < BATCHES; b++) {
					double sum = 0, t0 = bench_now();
					for (size_t k = 0; k < r; k++) {
						size_t p = k % npool;
						double cost;
						if (run(ws, solver,
							pool + p * nn, n,
							occ[p], to, &cost))
							return 1;
						if (k < npool)
							sum += cost;
					}
					t[b] = (bench_now() - t0) / (double)r;
					if (b == 0)
						checksum = sum;
				}
				printf("  %4zu  %-18s %-7s %10.1f  %.9g\n", n,
				       solver_name[solver],
				       input ? "real" : "random",
				       1e6 * bench_median(t, BATCHES),
				       checksum);
			}
		}
	}
	assign_ws_free(ws);
	free(pool);
	free(to);
	return 0;
}
