/* test-assign.c: the assignment solvers of assign.c against brute force
 * (every injective map, every cyclic order-preserving matching from every
 * start of both contours), the fast cyclic DP against the full DP on larger
 * matrices, and the properties of both: shifted diagonals, free and
 * forbidden occlusion, invariance to the starting points and to relabelling.
 * Usage: test-assign [SEED] (the seed is printed). */
#include <inttypes.h>
#include <stdint.h>
#include <time.h>

#include "assign-priv.h"
#include "gsc-error.h"
#include "test.h"

static uint64_t rng_state;

static uint64_t
rng(void)
{
	uint64_t z = (rng_state += 0x9e3779b97f4a7c15ull);
	z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
	z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
	return z ^ (z >> 31);
}

/* Uniform in [0, 1). */
static double
rnd(void)
{
	return (double)(rng() >> 11) / 9007199254740992.0;
}

static size_t
rndn(size_t n)
{
	return (size_t)(rng() % n);
}

/* Random costs: uniform in [0, 1), or small integers (many ties), or
 * uniform in (0, 1] (strictly positive) when kind is 2. */
static void
fill_random(float *C, size_t n, int kind)
{
	for (size_t k = 0; k < n; k++) {
		if (kind == 0)
			C[k] = (float)rnd();
		else if (kind == 1)
			C[k] = (float)rndn(4);
		else
			C[k] = (float)(1.0 - rnd());
	}
}

/* ---- Brute-force assignment ------------------------------------------- */

struct bf_lsap {
	const float *C;
	size_t na, nb;
	int used[8];
	double best;
};

/* Gives every point i.. of the smaller side a distinct unused partner. */
static void
bf_lsap_rec(struct bf_lsap *b, size_t i, double sum)
{
	size_t n = b->na <= b->nb ? b->na : b->nb,
	       m = b->na <= b->nb ? b->nb : b->na;
	if (i == n) {
		if (sum < b->best)
			b->best = sum;
		return;
	}
	for (size_t j = 0; j < m; j++) {
		if (b->used[j])
			continue;
		b->used[j] = 1;
		double c =
		    b->na <= b->nb ? b->C[i * b->nb + j] : b->C[j * b->nb + i];
		bf_lsap_rec(b, i + 1, sum + c);
		b->used[j] = 0;
	}
}

static double
bf_lsap(const float *C, size_t na, size_t nb)
{
	struct bf_lsap b = {.C = C, .na = na, .nb = nb, .best = HUGE_VAL};
	memset(b.used, 0, sizeof b.used);
	bf_lsap_rec(&b, 0, 0);
	return b.best;
}

/* to is one-to-one, matches min(na, nb) points, and costs *cost. */
static void
check_lsap_result(const float *C, size_t na, size_t nb, const uint32_t *to,
		  double cost)
{
	int seen[1024] = {0};
	size_t matched = 0;
	double sum = 0;
	int ok = 1;
	for (size_t i = 0; i < na; i++) {
		if (to[i] == ASSIGN_NONE)
			continue;
		if (to[i] >= nb || seen[to[i]]) {
			ok = 0;
			continue;
		}
		seen[to[i]] = 1;
		matched++;
		sum += C[i * nb + to[i]];
	}
	check(ok);
	assert_eq(matched, na < nb ? na : nb);
	assert_near(sum, cost, 1e-9 * (1 + fabs(cost)));
}

static void
test_hungarian_brute(struct assign_ws *ws)
{
	static const size_t shapes[][2] = {{6, 6}, {4, 6}, {6, 4}};
	float C[64];
	uint32_t to[8];
	size_t bad = 0;
	for (int trial = 0; trial < 1500; trial++) {
		size_t na, nb;
		if (trial < 900) {
			na = shapes[trial % 3][0];
			nb = shapes[trial % 3][1];
		} else {
			na = 1 + rndn(6);
			nb = 1 + rndn(6);
		}
		fill_random(C, na * nb, trial / 3 % 2);
		double cost = -1;
		require(assign_hungarian(ws, C, na, nb, to, &cost) == 0);
		check_lsap_result(C, na, nb, to, cost);
		double ref = bf_lsap(C, na, nb);
		if (fabs(cost - ref) > 1e-9) {
			if (bad++ < 5)
				fprintf(stderr,
					"hungarian %zux%zu trial %d: %.9g, "
					"brute force %.9g\n",
					na, nb, trial, cost, ref);
		}
	}
	assert_eq(bad, 0);
	/* Empty sides. */
	double cost = -1;
	to[0] = 0;
	require(assign_hungarian(ws, C, 1, 0, to, &cost) == 0);
	assert_eq(to[0], ASSIGN_NONE);
	assert_near(cost, 0, 0);
	require(assign_hungarian(ws, C, 0, 3, to, &cost) == 0);
	assert_near(cost, 0, 0);
}

/* Larger matrices: no exchange of two partners and no move to a free
 * column improves the result, and relabelling the points of both sides
 * leaves the minimum unchanged. */
static void
test_hungarian_large(struct assign_ws *ws)
{
	static const size_t shapes[][2] = {
	    {60, 60}, {40, 70}, {70, 40}, {200, 200}};
	static float C[200 * 200], P[200 * 200];
	static uint32_t to[200], to2[200];
	static size_t pa[200], pb[200];
	for (size_t sh = 0; sh < 4; sh++) {
		size_t na = shapes[sh][0], nb = shapes[sh][1];
		for (int kind = 0; kind < 2; kind++) {
			fill_random(C, na * nb, kind);
			double cost;
			require(assign_hungarian(ws, C, na, nb, to, &cost) ==
				0);
			check_lsap_result(C, na, nb, to, cost);
			size_t improving = 0;
			int used[200] = {0};
			for (size_t i = 0; i < na; i++)
				if (to[i] != ASSIGN_NONE)
					used[to[i]] = 1;
			for (size_t i = 0; i < na; i++) {
				if (to[i] == ASSIGN_NONE)
					continue;
				double ci = C[i * nb + to[i]];
				for (size_t k = 0; k < na; k++) {
					double d;
					if (to[k] == ASSIGN_NONE)
						d = C[k * nb + to[i]] - ci;
					else
						d = C[i * nb + to[k]] +
						    C[k * nb + to[i]] - ci -
						    C[k * nb + to[k]];
					improving += d < -1e-9;
				}
				for (size_t j = 0; j < nb; j++)
					if (!used[j])
						improving +=
						    C[i * nb + j] - ci < -1e-9;
			}
			assert_eq(improving, 0);
			/* Relabel: P[i][j] = C[pa[i]][pb[j]]. */
			for (size_t i = 0; i < na; i++)
				pa[i] = i;
			for (size_t j = 0; j < nb; j++)
				pb[j] = j;
			for (size_t i = na; i > 1; i--) {
				size_t r = rndn(i), t = pa[i - 1];
				pa[i - 1] = pa[r];
				pa[r] = t;
			}
			for (size_t j = nb; j > 1; j--) {
				size_t r = rndn(j), t = pb[j - 1];
				pb[j - 1] = pb[r];
				pb[r] = t;
			}
			for (size_t i = 0; i < na; i++)
				for (size_t j = 0; j < nb; j++)
					P[i * nb + j] = C[pa[i] * nb + pb[j]];
			double cost2;
			require(assign_hungarian(ws, P, na, nb, to2, &cost2) ==
				0);
			assert_near(cost2, cost, 1e-9 * cost);
		}
	}
}

/* ---- Brute-force cyclic matching -------------------------------------- */

struct bf_dp {
	const float *C;
	size_t na, nb;
	double occ;
	size_t ia[8], kb[8]; /* A's and B's points in walking order */
	double best;
};

/* Every monotone matching of A's points ia[i..] to B's kb[k..]. */
static void
bf_dp_rec(struct bf_dp *b, size_t i, size_t k, double sum, size_t m)
{
	if (i == b->na) {
		double c = sum + b->occ * (double)(b->na - m + b->nb - m);
		if (c < b->best)
			b->best = c;
		return;
	}
	bf_dp_rec(b, i + 1, k, sum, m); /* A's point unmatched */
	for (size_t q = k; q < b->nb; q++)
		bf_dp_rec(b, i + 1, q + 1,
			  sum + b->C[b->ia[i] * b->nb + b->kb[q]], m + 1);
}

/* Minimum over every start of A, every start of B, every matching. */
static double
bf_dp(const float *C, size_t na, size_t nb, double occ, int reverse)
{
	struct bf_dp b = {
	    .C = C, .na = na, .nb = nb, .occ = occ, .best = HUGE_VAL};
	if (na == 0 || nb == 0)
		return occ * (double)(na + nb);
	for (size_t t = 0; t < na; t++)
		for (size_t s = 0; s < nb; s++) {
			for (size_t i = 0; i < na; i++)
				b.ia[i] = (t + i) % na;
			for (size_t q = 0; q < nb; q++)
				b.kb[q] =
				    reverse ? (s + nb - q) % nb : (s + q) % nb;
			bf_dp_rec(&b, 0, 0, 0, 0);
		}
	return b.best;
}

/* to is a cyclic order-preserving matching (its partners, taken in A's
 * order, go once round B in the given direction) and costs *cost. */
static void
check_dp_result(const float *C, size_t na, size_t nb, double occ, int reverse,
		const uint32_t *to, double cost)
{
	size_t matched = 0, turn = 0;
	uint32_t first = ASSIGN_NONE, prev = ASSIGN_NONE;
	double sum = 0;
	int ok = 1;
	for (size_t i = 0; i < na; i++) {
		uint32_t j = to[i];
		if (j == ASSIGN_NONE)
			continue;
		if (j >= nb) {
			ok = 0;
			continue;
		}
		sum += C[i * nb + j];
		matched++;
		if (first == ASSIGN_NONE)
			first = j;
		else
			turn += reverse ? (prev + nb - j) % nb
					: (j + nb - prev) % nb;
		if (prev != ASSIGN_NONE && prev == j)
			ok = 0;
		prev = j;
	}
	/* Close the loop: the steps between consecutive partners, all
	 * positive, add up to exactly one turn round B. */
	if (matched >= 2) {
		size_t last = reverse ? (prev + nb - first) % nb
				      : (first + nb - prev) % nb;
		if (last == 0)
			ok = 0;
		turn += last;
		if (turn != nb)
			ok = 0;
	}
	check(ok);
	double c = sum + occ * (double)(na - matched + nb - matched);
	assert_near(c, cost, 1e-9 * (1 + fabs(cost)));
}

static void
test_dp_brute(struct assign_ws *ws)
{
	float C[64];
	uint32_t to[8];
	size_t bad = 0;
	for (int trial = 0; trial < 3000; trial++) {
		size_t na = rndn(7), nb = rndn(7);
		if (trial < 400) {
			na = 6;
			nb = 6;
		}
		int kind = trial % 2, reverse = trial / 2 % 2;
		fill_random(C, na * nb, kind);
		/* Occlusion from free to prohibitive, with ties in the
		 * integer case. */
		double occ = kind ? (double)rndn(4) * 0.5 : 1.5 * rnd();
		if (trial % 17 == 0)
			occ = 0;
		double ref = bf_dp(C, na, nb, (float)occ, reverse);
		for (int naive = 0; naive < 2; naive++) {
			double cost = -1;
			int rc =
			    naive ? assign_dp_cyclic_naive(ws, C, na, nb,
							   (float)occ, reverse,
							   to, &cost)
				  : assign_dp_cyclic(ws, C, na, nb, (float)occ,
						     reverse, to, &cost);
			require(rc == 0);
			check_dp_result(C, na, nb, (float)occ, reverse, to,
					cost);
			if (fabs(cost - ref) > 1e-9 * (1 + ref)) {
				if (bad++ < 5)
					fprintf(
					    stderr,
					    "dp%s %zux%zu occ %g rev %d trial "
					    "%d: %.9g, brute force %.9g\n",
					    naive ? " naive" : "", na, nb, occ,
					    reverse, trial, cost, ref);
			}
		}
	}
	assert_eq(bad, 0);
}

/* Maes' bisection against one full DP per start, on sizes where brute
 * force is out of reach; integer costs make ties everywhere, which the
 * walls must survive. */
static void
test_dp_fast_vs_naive(struct assign_ws *ws)
{
	static float C[120 * 120];
	static uint32_t to[120];
	size_t bad = 0;
	for (int trial = 0; trial < 300; trial++) {
		size_t na = 1 + rndn(trial < 150 ? 20 : 120);
		size_t nb = 1 + rndn(trial < 150 ? 20 : 120);
		int kind = trial % 2, reverse = trial / 2 % 2;
		fill_random(C, na * nb, kind);
		float occ = kind ? (float)rndn(3) : (float)(0.8 * rnd());
		double cf, cn;
		require(assign_dp_cyclic(ws, C, na, nb, occ, reverse, to,
					 &cf) == 0);
		check_dp_result(C, na, nb, occ, reverse, to, cf);
		require(assign_dp_cyclic_naive(ws, C, na, nb, occ, reverse, to,
					       &cn) == 0);
		check_dp_result(C, na, nb, occ, reverse, to, cn);
		if (fabs(cf - cn) > 1e-9 * (1 + cn)) {
			if (bad++ < 5)
				fprintf(stderr,
					"dp %zux%zu occ %g rev %d: fast %.12g, "
					"naive %.12g\n",
					na, nb, (double)occ, reverse, cf, cn);
		}
	}
	assert_eq(bad, 0);
}

/* Costs like those of two similar shapes: low along a diagonal of the
 * cyclic grid (A's point i near B's point i nb / na + shift), rising away
 * from it, with noise: the strips of Maes' bisection are then narrow, as
 * on real pairs, and every DP kernel is used. */
static void
fill_banded(float *C, size_t na, size_t nb)
{
	double shift = rnd() * (double)nb, noise = 0.3 * rnd();
	for (size_t i = 0; i < na; i++)
		for (size_t j = 0; j < nb; j++) {
			double x = fmod((double)j - (double)i * (double)nb / (double)na -
						shift + 4.0 * (double)nb,
					(double)nb);
			double dx = x < (double)nb - x ? x : (double)nb - x;
			C[i * nb + j] = (float)(dx / (double)nb + noise * rnd());
		}
}

/* A DP problem of kind 0 (uniform costs), 1 (small integers, ties
 * everywhere, an integer occlusion) or 2 (banded, as two similar shapes):
 * the costs into C, the occlusion returned. */
static float
fill_kind(float *C, size_t na, size_t nb, int kind)
{
	if (kind == 2)
		fill_banded(C, na, nb);
	else
		fill_random(C, na * nb, kind);
	return kind == 1 ? (float)rndn(3) : (float)(0.05 + 0.5 * rnd());
}

/* The DP's kernels (by rows, by diagonals in memory 16 or 8 at once, by
 * diagonals in registers, and the choice among them) compute the same recurrence in
 * the same order: the costs, the matchings and the cells visited must be
 * the same bit for bit, bounded or not, fast or naive. */
static void
test_dp_kernels(struct assign_ws *ws)
{
	static float C[130 * 130];
	enum { NK = 5 };
	static uint32_t to[NK][130];
	const enum assign_kernel ks[NK] = {ASSIGN_KERNEL_AUTO, ASSIGN_KERNEL_ROWS,
					   ASSIGN_KERNEL_DIAG, ASSIGN_KERNEL_DIAG8,
					   ASSIGN_KERNEL_VECTOR};
	size_t bad = 0, ran[NK][ASSIGN_RAN_N] = {{0}};
	for (int trial = 0; trial < 400; trial++) {
		size_t na = 1 + rndn(trial % 4 == 0 ? 12 : 130);
		size_t nb = 1 + rndn(trial % 4 == 1 ? 12 : 130);
		int kind = trial % 3, reverse = trial / 3 % 2;
		float occ = fill_kind(C, na, nb, kind);
		double bound = trial % 5 == 0 ? 0.3 * (double)(na < nb ? na : nb) : HUGE_VAL;
		int naive = trial % 7 == 0;
		double cost[NK];
		size_t cells[NK], pruned[NK];
		for (int k = 0; k < NK; k++) {
			assign_ws_dp_kernel(ws, ks[k]);
			require((naive ? assign_dp_cyclic_naive(ws, C, na, nb, occ, reverse,
								 to[k], &cost[k])
				       : assign_dp_cyclic_bounded(ws, C, na, nb, occ, reverse,
								  bound, to[k], &cost[k])) == 0);
			assign_ws_dp_stats(ws, &cells[k], &pruned[k]);
			size_t c[ASSIGN_RAN_N];
			assign_ws_dp_ran(ws, c);
			for (int u = 0; u < ASSIGN_RAN_N; u++)
				ran[k][u] += c[u];
		}
		for (int k = 1; k < NK; k++)
			if (cost[k] != cost[0] || cells[k] != cells[0] ||
			    pruned[k] != pruned[0] ||
			    memcmp(to[k], to[0], na * sizeof to[0][0])) {
				if (bad++ < 5)
					fprintf(stderr,
						"dp kernels %zux%zu kind %d rev %d naive %d: "
						"kernel %d cost %.17g cells %zu, auto %.17g %zu\n",
						na, nb, kind, reverse, naive, k, cost[k],
						cells[k], cost[0], cells[0]);
			}
	}
	assign_ws_dp_kernel(ws, ASSIGN_KERNEL_AUTO);
	assert_eq(bad, 0);
	/* The fallback: every start's walls refused, each start runs again
	 * without them (and the best one, if no one's wall, once more for
	 * its path).  Its strips are the whole band, so a start's cost may
	 * differ from the walled one by float rounding at a tie, and the
	 * matching at a tie: the cost to 1e-9 and a valid matching. */
	size_t badw = 0;
	for (int trial = 0; trial < 120; trial++) {
		size_t na = 1 + rndn(60), nb = 1 + rndn(60);
		int kind = trial % 3, reverse = trial / 3 % 2;
		float occ = fill_kind(C, na, nb, kind);
		double ca, cw;
		assign_ws_dp_kernel(ws, ASSIGN_KERNEL_AUTO);
		require(assign_dp_cyclic(ws, C, na, nb, occ, reverse, to[0], &ca) == 0);
		assign_ws_dp_kernel(ws, ASSIGN_KERNEL_NOWALLS);
		require(assign_dp_cyclic(ws, C, na, nb, occ, reverse, to[1], &cw) == 0);
		check_dp_result(C, na, nb, occ, reverse, to[1], cw);
		if (fabs(ca - cw) > 1e-9 * (1 + ca) && badw++ < 5)
			fprintf(stderr, "dp without walls %zux%zu: %.17g, with %.17g\n", na, nb, cw,
				ca);
	}
	assign_ws_dp_kernel(ws, ASSIGN_KERNEL_AUTO);
	assert_eq(badw, 0);
	/* Each mode ran the kernels it names, and every kernel ran (those of
	 * AVX-512 where the machine has it, as assign.c asks). */
	int v4 = assign_cpu_v4();
	printf("dp kernels: avx-512 %s; starts by rows / 16 / 8 lanes / registers: auto %zu %zu %zu %zu\n",
	       v4 ? "yes" : "no", ran[0][ASSIGN_RAN_ROWS], ran[0][ASSIGN_RAN_DIAG16],
	       ran[0][ASSIGN_RAN_DIAG8], ran[0][ASSIGN_RAN_WINDOW]);
	/* ROWS: rows alone. */
	require(ran[1][ASSIGN_RAN_ROWS] > 0);
	assert_eq(ran[1][ASSIGN_RAN_DIAG16] + ran[1][ASSIGN_RAN_DIAG8] + ran[1][ASSIGN_RAN_WINDOW], 0);
	/* DIAG8: the 8-lane sweep alone. */
	require(ran[3][ASSIGN_RAN_DIAG8] > 0);
	assert_eq(ran[3][ASSIGN_RAN_ROWS] + ran[3][ASSIGN_RAN_DIAG16] + ran[3][ASSIGN_RAN_WINDOW], 0);
	/* DIAG: the widest sweep in memory alone. */
	require(ran[2][v4 ? ASSIGN_RAN_DIAG16 : ASSIGN_RAN_DIAG8] > 0);
	assert_eq(ran[2][ASSIGN_RAN_ROWS] + ran[2][ASSIGN_RAN_WINDOW] +
			  ran[2][v4 ? ASSIGN_RAN_DIAG8 : ASSIGN_RAN_DIAG16],
		  0);
	/* VECTOR: sweeps only, the registered one among them with AVX-512. */
	assert_eq(ran[4][ASSIGN_RAN_ROWS], 0);
	if (v4) {
		require(ran[4][ASSIGN_RAN_WINDOW] > 0 && ran[4][ASSIGN_RAN_DIAG16] > 0);
		require(ran[0][ASSIGN_RAN_ROWS] > 0 && ran[0][ASSIGN_RAN_WINDOW] > 0 &&
			ran[0][ASSIGN_RAN_DIAG16] > 0);
	} else {
		assert_eq(ran[4][ASSIGN_RAN_WINDOW] + ran[4][ASSIGN_RAN_DIAG16], 0);
		require(ran[0][ASSIGN_RAN_ROWS] > 0);
	}
}

/* A with more points than B is solved from B's side (assign.c): the
 * cost of C and of its transpose are then the same to the bit, and the
 * matchings each other's inverse. */
static void
test_dp_transpose(struct assign_ws *ws)
{
	static float C[90 * 90], T[90 * 90];
	static uint32_t to[90], tt[90];
	for (int trial = 0; trial < 60; trial++) {
		size_t nb = 1 + rndn(40), na = nb + 1 + rndn(50);
		int reverse = trial % 2;
		if (trial % 3 == 0)
			fill_banded(C, na, nb);
		else
			fill_random(C, na * nb, trial % 3 - 1);
		for (size_t i = 0; i < na; i++)
			for (size_t j = 0; j < nb; j++)
				T[j * na + i] = C[i * nb + j];
		float occ = (float)(0.05 + 0.5 * rnd());
		double c, ct;
		require(assign_dp_cyclic(ws, C, na, nb, occ, reverse, to, &c) == 0);
		check_dp_result(C, na, nb, occ, reverse, to, c);
		require(assign_dp_cyclic(ws, T, nb, na, occ, reverse, tt, &ct) == 0);
		check(c == ct);
		size_t inv = 0;
		for (size_t j = 0; j < nb; j++)
			if (tt[j] != ASSIGN_NONE && to[tt[j]] != j)
				inv++;
		for (size_t i = 0; i < na; i++)
			if (to[i] != ASSIGN_NONE && tt[to[i]] != i)
				inv++;
		assert_eq(inv, 0);
	}
}

/* Rotating the start of either contour, and mirroring B by hand, leave the
 * minimum unchanged. */
static void
test_dp_starts(struct assign_ws *ws)
{
	static float C[90 * 90], R[90 * 90];
	uint32_t to[90];
	for (int trial = 0; trial < 40; trial++) {
		size_t na = 2 + rndn(89), nb = 2 + rndn(89);
		int reverse = trial % 2;
		float occ = (float)(0.2 + 0.6 * rnd());
		fill_random(C, na * nb, 0);
		double c0, c1, c2;
		require(assign_dp_cyclic(ws, C, na, nb, occ, reverse, to,
					 &c0) == 0);
		size_t t = rndn(na), u = rndn(nb);
		for (size_t i = 0; i < na; i++)
			for (size_t j = 0; j < nb; j++)
				R[i * nb + j] =
				    C[((i + t) % na) * nb + (j + u) % nb];
		require(assign_dp_cyclic(ws, R, na, nb, occ, reverse, to,
					 &c1) == 0);
		assert_near(c1, c0, 1e-9 * c0);
		for (size_t i = 0; i < na; i++)
			for (size_t j = 0; j < nb; j++)
				R[i * nb + j] = C[i * nb + nb - 1 - j];
		require(assign_dp_cyclic(ws, R, na, nb, occ, !reverse, to,
					 &c2) == 0);
		assert_near(c2, c0, 1e-9 * c0);
	}
}

/* Zeros on a shifted diagonal: both solvers find it at cost 0; the DP finds
 * the reversed diagonal with reverse only. */
static void
test_diagonal(struct assign_ws *ws)
{
	static const size_t ns[] = {1, 2, 3, 7, 50, 101};
	static float C[101 * 101];
	static uint32_t to[101];
	for (size_t a = 0; a < sizeof ns / sizeof ns[0]; a++) {
		size_t n = ns[a], wrong = 0;
		for (size_t s = 0; s < n; s++) {
			double cost;
			for (int rev = 0; rev < 2; rev++) {
				for (size_t i = 0; i < n; i++)
					for (size_t j = 0; j < n; j++)
						C[i * n + j] = 1;
				for (size_t i = 0; i < n; i++)
					C[i * n + (rev ? (s + n - i) % n
						       : (i + s) % n)] = 0;
				for (int solver = 0; solver < 3; solver++) {
					int rc =
					    solver == 0
						? assign_hungarian(ws, C, n, n,
								   to, &cost)
					    : solver == 1
						? assign_dp_cyclic(ws, C, n, n,
								   0.75f, rev,
								   to, &cost)
						: assign_dp_cyclic_naive(
						      ws, C, n, n, 0.75f, rev,
						      to, &cost);
					require(rc == 0);
					wrong += cost != 0;
					for (size_t i = 0; i < n; i++)
						wrong += to[i] !=
							 (rev ? (s + n - i) % n
							      : (i + s) % n);
				}
				if (n >= 3) {
					/* The other way round, the diagonal
					 * cannot be walked. */
					require(assign_dp_cyclic(
						    ws, C, n, n, 0.75f, !rev,
						    to, &cost) == 0);
					wrong += !(cost > 0);
				}
			}
		}
		if (wrong)
			fprintf(stderr, "diagonal n = %zu: %zu wrong\n", n,
				wrong);
		assert_eq(wrong, 0);
	}
}

/* Free occlusion: with positive costs every point is best left unmatched.
 * Prohibitive occlusion: only the surplus of the larger side is. */
static void
test_occlusion(struct assign_ws *ws)
{
	static float C[80 * 80];
	static uint32_t to[80];
	for (int trial = 0; trial < 60; trial++) {
		size_t na = 1 + rndn(80), nb = trial < 30 ? na : 1 + rndn(80);
		int reverse = trial % 2;
		double cost;
		fill_random(C, na * nb, 2);
		require(assign_dp_cyclic(ws, C, na, nb, 0, reverse, to,
					 &cost) == 0);
		assert_near(cost, 0, 0);
		size_t matched = 0;
		for (size_t i = 0; i < na; i++)
			matched += to[i] != ASSIGN_NONE;
		assert_eq(matched, 0);

		const float big = 1e4f;
		require(assign_dp_cyclic(ws, C, na, nb, big, reverse, to,
					 &cost) == 0);
		check_dp_result(C, na, nb, big, reverse, to, cost);
		size_t n = na < nb ? na : nb, gap = na < nb ? nb - na : na - nb;
		matched = 0;
		for (size_t i = 0; i < na; i++)
			matched += to[i] != ASSIGN_NONE;
		assert_eq(matched, n);
		check(cost >= big * (double)gap &&
		      cost < big * (double)gap + (double)n + 1e-6);
		if (na == nb) {
			/* No skip: a cyclic shift of B, in the asked
			 * direction. */
			size_t off = 0;
			for (size_t i = 0; i < na; i++) {
				size_t want = reverse
						  ? (to[0] + nb - i % nb) % nb
						  : (to[0] + i) % nb;
				off += to[i] != want;
			}
			assert_eq(off, 0);
		}
	}
	/* Empty sides cost their points. */
	double cost;
	to[0] = 0;
	require(assign_dp_cyclic(ws, C, 3, 0, 0.5f, 0, to, &cost) == 0);
	assert_near(cost, 1.5, 1e-12);
	assert_eq(to[0], ASSIGN_NONE);
	require(assign_dp_cyclic(ws, C, 0, 4, 0.5f, 1, to, &cost) == 0);
	assert_near(cost, 2.0, 1e-12);
}

/* The bounded DP: with no bound, or a bound above the optimum, exactly
 * the unbounded result; with a bound below it, a real matching that costs
 * at least the bound.  Smooth costs (a cheap diagonal under noise) are the
 * case the bound prunes: they are where it must not lose the optimum. */
static void
test_dp_bounded(struct assign_ws *ws)
{
	static float C[110 * 110];
	static uint32_t to[110];
	size_t bad = 0, pruned_any = 0;
	for (int trial = 0; trial < 200; trial++) {
		size_t na = 2 + rndn(108), nb = 2 + rndn(108);
		int reverse = trial % 2, smooth = trial / 2 % 2;
		fill_random(C, na * nb, trial / 4 % 2);
		if (smooth) {
			size_t s = rndn(nb);
			for (size_t i = 0; i < na; i++)
				for (size_t j = 0; j < nb; j++) {
					size_t p = (i * nb / na + s) % nb;
					size_t q = reverse ? nb - 1 - j : j;
					size_t dd = (q + nb - p) % nb;
					if (dd > nb / 2)
						dd = nb - dd;
					C[i * nb + j] += 4.0f * (float)dd / (float)nb;
				}
		}
		float occ = (float)(0.2 + 0.6 * rnd());
		/* Negative costs void the bound (a start may then cost more
		 * than 2 occ over its neighbour's): nothing may be skipped. */
		if (trial % 8 == 7)
			for (size_t q = 0; q < na * nb; q++)
				C[q] -= 0.5f;
		/* The reference: one full DP per start, which prunes nothing. */
		double ref, c;
		require(assign_dp_cyclic_naive(ws, C, na, nb, occ, reverse, to, &ref) == 0);
		require(assign_dp_cyclic_bounded(ws, C, na, nb, occ, reverse,
						 HUGE_VAL, to, &c) == 0);
		check_dp_result(C, na, nb, occ, reverse, to, c);
		size_t cells, pruned;
		assign_ws_dp_stats(ws, &cells, &pruned);
		pruned_any += pruned > 0;
		bad += fabs(c - ref) > 2e-5 * (1 + fabs(ref));
		require(assign_dp_cyclic_bounded(ws, C, na, nb, occ, reverse,
						 ref + 1e-3 * (1 + fabs(ref)), to, &c) == 0);
		check_dp_result(C, na, nb, occ, reverse, to, c);
		bad += fabs(c - ref) > 2e-5 * (1 + fabs(ref));
		double low = ref - 0.3 * (1 + fabs(ref));
		require(assign_dp_cyclic_bounded(ws, C, na, nb, occ, reverse, low,
						 to, &c) == 0);
		check_dp_result(C, na, nb, occ, reverse, to, c);
		bad += c < ref - 1e-5 * (1 + fabs(ref)); /* a real matching: never below the optimum */
		if (bad && bad < 3)
			fprintf(stderr, "bounded dp %zux%zu occ %g rev %d smooth %d: "
					"%.9g, unbounded %.9g\n",
				na, nb, (double)occ, reverse, smooth, c, ref);
	}
	assert_eq(bad, 0);
	/* The smooth half must let the running best prune something. */
	check(pruned_any > 0);
}

int
main(int argc, char **argv)
{
	uint64_t seed = test_seed(argc, argv, (uint64_t)time(NULL));
	rng_state = seed;

	struct assign_ws *ws = assign_ws_new();
	require(ws);
	test_hungarian_brute(ws);
	test_hungarian_large(ws);
	test_dp_brute(ws);
	test_dp_fast_vs_naive(ws);
	test_dp_kernels(ws);
	test_dp_transpose(ws);
	test_dp_starts(ws);
	test_dp_bounded(ws);
	test_diagonal(ws);
	test_occlusion(ws);
	assign_ws_free(ws);
	assign_ws_free(NULL);
	return test_exit();
}
