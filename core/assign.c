/* assign.c: one-to-one correspondence between the points of two shapes from
 * their cost matrix, for when the best match of section 4 (every point of A
 * to its nearest in B, many-to-one) is not wanted: the minimum-cost
 * bipartite assignment of Belongie's shape context (section 2, item 5) and
 * the order-preserving matching of closed contours (Scott and
 * Longuet-Higgins, section 1.1; the occlusion DP of Ling and Jacobs'
 * inner-distance shape context).
 *
 * Assignment.  Shortest augmenting paths with dual potentials (Jonker and
 * Volgenant 1987, in the formulation of Crouse 2016, "On implementing 2D
 * rectangular assignment algorithms", which SciPy's linear_sum_assignment
 * follows).  The rows are the smaller side (C is transposed into the
 * workspace when na > nb).  Each row in turn is added by a Dijkstra search
 * over the columns on the reduced costs C[i][j] - u[i] - v[j] >= 0, which
 * stops at the first free column it reaches (ties go to a free column, so a
 * search ends as early as it can); the potentials are then updated once, and
 * the path is flipped.  Every row is matched to a distinct column and no
 * reassignment lowers the sum: min(na, nb)^2 max(na, nb) in the worst case.
 * The potentials and path lengths are double: they accumulate sums and
 * differences of up to n costs and are compared for equality at ties, which
 * float's 24 bits would blur.
 *
 * Order-preserving matching.  Double B (positions k = 0 .. 2nb - 1, position
 * k is point k mod nb, or nb - 1 - k mod nb when reverse) and take the grid
 * of nodes (i, k), 0 <= i <= na, 0 <= k <= 2nb, with edges
 *   (i-1, k-1) -> (i, k)   pair A[i-1] with position k-1, cost C,
 *   (i-1, k)   -> (i, k)   A[i-1] left unmatched, cost occlusion,
 *   (i, k-1)   -> (i, k)   position k-1 left unmatched, cost occlusion.
 * A path from (0, s) to (na, s + nb) walks A once round from point 0 and B
 * once round from point s; it is exactly a monotone matching of A's points
 * in order to B's in cyclic order from s, with every point of either side
 * used once, matched or paid for, and its length is the cost defined in
 * assign-priv.h.  Fixing A's start loses nothing: a cyclic order-preserving
 * matching is a set of pairs whose B partners come in B's cyclic order when
 * A is walked round once, from whatever point of A.  Walking it from A's
 * point 0 instead of point t rotates the list of pairs; their partners are
 * still in cyclic order, now starting from the partner of the first matched
 * point at or after 0, and so the same matching is a path for the start s
 * at that partner.  Unmatched points cost occlusion wherever the walk
 * starts.  Hence min over the nb starts of B = min over every cyclic
 * matching, and the result is invariant to rotating either contour's start
 * (tests/test-assign.c checks both).
 *
 * One DP per start is O(na nb) each, O(na nb^2) in all
 * (assign_dp_cyclic_naive).  Maes (1990, "On a cyclic string-to-string
 * correction problem", Inf. Process. Lett. 35) makes it O(na nb log nb): the
 * grid with one diagonal is planar, so two monotone paths that cross share a
 * node; if P(s1) is optimal and an optimal P(s) (s1 < s) strays to its left,
 * it leaves and rejoins P(s1) at two nodes, and the piece of P(s1) between
 * them is a shortest path between them, so P(s) can take it at no extra
 * cost; likewise on the right of P(s2), s < s2.  So for s1 < s < s2 an
 * optimal path lies in the strip that row i restricts to columns
 * [first column of P(s1) in row i, last column of P(s2) in row i].  Bisecting
 * on s with P(0) and P(nb) = P(0) + nb (B doubled is periodic) as the outer
 * walls, each level of the bisection sweeps the strip once plus the shared
 * walls, O(na nb + na + nb), and there are ceil(log2 nb) levels.  Any
 * optimal paths will do as walls; ties need no rule.  The argument is exact
 * in exact arithmetic; the DP runs in float, where a restricted minimum may
 * differ from the full one by rounding, and where rounding or a tie may let
 * two walls cross: a row's strip then runs from the smaller wall to the
 * larger, and a start whose strip leaves a row unreachable is run without
 * walls (assign_dp_band).  The cost returned is always the matching's own,
 * summed in double from C.
 *
 * Skipping starts.  Moving the start of B by one changes the cost by at
 * most 2 occ, so once the starts s1 < s2 are known every start between
 * them costs at least (pc[s1] + pc[s2]) / 2 - occ (s2 - s1); where that
 * reaches the least cost found so far (or the caller's bound: a query's
 * k-th best, assign_dp_cyclic_bounded) the whole range is skipped, walls
 * and all.  On Kimia-99 pairs this leaves 4.7 na nb cells of the 7.8 the
 * bisection visits, and 2.5 na nb against the cost of the other
 * orientation.
 *
 * A path is kept as the range of columns [lo[i], hi[i]] it visits in each
 * row, which is all the walls need and decodes the matching: row i is
 * entered at lo[i] from (i-1, hi[i-1]), diagonally (A[i-1] paired with
 * position hi[i-1]) if lo[i] = hi[i-1] + 1, else vertically (A[i-1] left
 * unmatched).  The DP keeps one byte of direction per strip cell for the
 * traceback, and traces a start back only if its path is a wall (a start
 * with a start left on either side) or the best.
 *
 * Kernels.  A start's strip is swept by one of three kernels, which do the
 * same float operations in the same order and so give the same costs bit
 * for bit (tests/test-assign.c checks it):
 *   - by rows, a cell at a time: the portable kernel, and the fastest where
 *     the strip holds under ASSIGN_NARROW cells a row (most starts deep in
 *     the bisection, whose walls nearly meet), as the sweeps below pay for
 *     every diagonal however few cells it holds;
 *   - by anti-diagonals with AVX-512 (assign-diag.h): the cells of a
 *     diagonal depend only on the two diagonals before, so 16 are computed
 *     at once; 1 cycle a cell on wide strips where the rows took 6;
 *     (8 at once with AVX2, or with GCC's vector extensions elsewhere);
 *   - the same with the two diagonals before kept in registers, where each
 *     diagonal of the strip lies within two chunks of 16 rows
 *     (assign_dp_win_v4, AVX-512).
 * The costs are laid out by diagonal for the sweeps: for each d mod nb the
 * costs of the cells of diagonal d, one per row (a rotated row of C a
 * column), so that a chunk of a diagonal is one load.  The traceback by
 * diagonal takes (na + nb + 1) x (na + 17) bytes, so when A has more
 * points than B the matching is found from B's side (C transposed: the
 * same pairs, in the same sense, at the same cost) and turned round.
 *
 * Measured: see README, "Speed", and bench/assign-speed. */
#include <assert.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "assign-priv.h"
#include "gsc-error.h"
#include "transpose16.h"

/* One growable array of the workspace. */
struct assign_buf {
	void *p;
	size_t cap; /* bytes */
};

struct assign_ws {
	/* Assignment: n rows (the smaller side) x m columns. */
	struct assign_buf ct;      /* float, m x n: C transposed if na > nb (both solvers) */
	struct assign_buf u, v;    /* double, n and m: dual potentials */
	struct assign_buf spc;     /* double, m: shortest path lengths */
	struct assign_buf path;    /* uint32, m: row preceding each column */
	struct assign_buf row4col; /* uint32, m */
	struct assign_buf col4row; /* uint32, n: the pairs from B's side (when na > nb) */
	struct assign_buf rem;     /* uint32, m: columns not yet scanned */
	struct assign_buf sr, sc;  /* bytes, n and m: scanned rows, columns */
	/* Order-preserving DP by anti-diagonals; cw = na + 1 rounded up
	 * to ASSIGN_LANES, plus ASSIGN_LANES (assign_lanes). */
	struct assign_buf cd;      /* float, nb x cw: costs by diagonal */
	struct assign_buf dir;     /* bytes, (na + nb + 1) x cw: traceback */
	struct assign_buf rows;    /* float, 3 x (cw + 2 ASSIGN_LANES): diagonals,
				    * or 2 x (nb + 2): rows (the larger) */
	struct assign_buf strip;   /* uint32, 2 x (na + 2): a start's strip */
	struct assign_buf bydiag;  /* uint32, 2 x (na + nb + 2): its rows by diagonal */
	struct assign_buf dbl;     /* float, 16 x (2 nb + 16): rows repeated (assign_dp_costs_v4) */
	struct assign_buf walls;   /* uint32, 2 x (nb + 1): the walls of each start */
	struct assign_buf traced;  /* bytes, nb + 1: whether its path was kept */
	struct assign_buf lo, hi;  /* uint32, (nb + 1) x (na + 1): paths */
	struct assign_buf pc;      /* double, nb + 1: cost of each start */
	size_t dp_cells, dp_pruned; /* of the last DP (assign_ws_dp_stats) */
	size_t dp_kstarts[ASSIGN_RAN_N]; /* since assign_ws_dp_kernel (assign_ws_dp_ran) */
	int kernel;                 /* enum assign_kernel (assign_ws_dp_kernel) */
};

struct assign_ws *
assign_ws_new(void)
{
	return calloc(1, sizeof(struct assign_ws));
}

void
assign_ws_free(struct assign_ws *ws)
{
	if (!ws)
		return;
	struct assign_buf *b[] = {
		&ws->ct,  &ws->u,  &ws->v,    &ws->spc, &ws->path, &ws->row4col,
		&ws->col4row, &ws->rem, &ws->sr, &ws->sc, &ws->cd, &ws->dir,
		&ws->rows, &ws->strip, &ws->bydiag, &ws->dbl, &ws->walls, &ws->traced, &ws->lo, &ws->hi,  &ws->pc,
	};
	for (size_t i = 0; i < sizeof b / sizeof b[0]; i++)
		free(b[i]->p);
	free(ws);
}

/* Makes b hold at least n1 x n2 elements of size elem (contents not kept);
 * -1 on overflow or allocation failure, b then empty (its old contents
 * are freed first: nothing is kept). */
static int
assign_grow(struct assign_buf *b, size_t n1, size_t n2, size_t elem)
{
	if (n2 && n1 > SIZE_MAX / n2)
		return -1;
	size_t n = n1 * n2;
	if (elem && n > SIZE_MAX / elem)
		return -1;
	size_t need = n * elem;
	if (need <= b->cap)
		return 0;
	/* Free first: nothing is kept, and it halves the peak.  Aligned to
	 * a cache line, for the DP's whole-vector loads. */
	free(b->p);
	need = (need + 63) / 64 * 64;
	b->p = aligned_alloc(64, need);
	if (!b->p) {
		b->cap = 0;
		return -1;
	}
	b->cap = need;
	return 0;
}

/* C (na x nb) transposed into the workspace (nb x na), with room for a
 * matching read from B's side (ws->col4row, nb entries): how both solvers
 * take a problem with more rows than columns.  NULL if out of memory. */
static float *
assign_transposed(struct assign_ws *ws, const float *C, size_t na, size_t nb)
{
	if (assign_grow(&ws->ct, na, nb, sizeof(float)) ||
	    assign_grow(&ws->col4row, nb, 1, sizeof(uint32_t)))
		return NULL;
	float *ct = ws->ct.p;
	for (size_t i = 0; i < na; i++)
		for (size_t j = 0; j < nb; j++)
			ct[j * na + i] = C[i * nb + j];
	return ct;
}

/* ---- Minimum-cost assignment ------------------------------------------ */

/* Assigns each of the n rows of c (n x m, n <= m, row-major) a distinct
 * column, into col4row, at minimum total cost.  ws is reserved. */
static void
assign_lsap(struct assign_ws *ws, const float *c, size_t n, size_t m,
	    uint32_t *col4row)
{
	double *u = ws->u.p, *v = ws->v.p, *spc = ws->spc.p;
	uint32_t *path = ws->path.p, *row4col = ws->row4col.p, *rem = ws->rem.p;
	unsigned char *sr = ws->sr.p, *sc = ws->sc.p;

	for (size_t j = 0; j < m; j++) {
		v[j] = 0;
		row4col[j] = ASSIGN_NONE;
	}
	for (size_t i = 0; i < n; i++) {
		u[i] = 0;
		col4row[i] = ASSIGN_NONE;
	}
	for (size_t cur = 0; cur < n; cur++) {
		/* Dijkstra from row cur over the reduced costs; minval is the
		 * length of the last column settled. */
		double minval = 0;
		size_t i = cur, nrem = m, sink = ASSIGN_NONE;
		for (size_t j = 0; j < m; j++) {
			rem[j] = (uint32_t)(m - 1 - j);
			spc[j] = HUGE_VAL;
			sc[j] = 0;
		}
		memset(sr, 0, n);
		while (sink == ASSIGN_NONE) {
			const float *ci = c + i * m;
			const double ui = u[i];
			size_t idx = ASSIGN_NONE;
			double low = HUGE_VAL;
			sr[i] = 1;
			for (size_t t = 0; t < nrem; t++) {
				size_t j = rem[t];
				double r = minval + (double)ci[j] - ui - v[j];
				/* Selects, not branches: which column
				 * improves is unpredictable. */
				int better = r < spc[j];
				double sp = better ? r : spc[j];
				path[j] = better ? (uint32_t)i : path[j];
				spc[j] = sp;
				/* A free column at the same length ends the
				 * search now rather than after more scans. */
				if (sp < low ||
				    (sp == low && row4col[j] == ASSIGN_NONE)) {
					low = sp;
					idx = t;
				}
			}
			/* n <= m and finite costs: a free column is always
			 * among the unscanned ones. */
			assert(idx != ASSIGN_NONE);
			minval = low;
			size_t j = rem[idx];
			if (row4col[j] == ASSIGN_NONE)
				sink = j;
			else
				i = row4col[j];
			sc[j] = 1;
			rem[idx] = rem[--nrem];
		}
		/* Potentials of the scanned rows and columns, with the
		 * matching before the flip (Crouse, Algorithm 1, step 4). */
		u[cur] += minval;
		for (size_t r = 0; r < n; r++)
			if (sr[r] && r != cur)
				u[r] += minval - spc[col4row[r]];
		for (size_t j = 0; j < m; j++)
			if (sc[j])
				v[j] -= minval - spc[j];
		/* Flip the alternating path ending at the free column. */
		for (size_t j = sink;;) {
			size_t r = path[j];
			row4col[j] = (uint32_t)r;
			size_t t = col4row[r];
			col4row[r] = (uint32_t)j;
			j = t;
			if (r == cur)
				break;
		}
	}
}

int
assign_hungarian(struct assign_ws *ws, const float *C, size_t na, size_t nb,
		 uint32_t *to, double *cost)
{
	assert(na < UINT32_MAX && nb < UINT32_MAX);
	size_t n = na < nb ? na : nb, m = na < nb ? nb : na;
	*cost = 0;
	for (size_t i = 0; i < na; i++)
		to[i] = ASSIGN_NONE;
	if (n == 0)
		return 0;
	if (assign_grow(&ws->u, n, 1, sizeof(double)) ||
	    assign_grow(&ws->v, m, 1, sizeof(double)) ||
	    assign_grow(&ws->spc, m, 1, sizeof(double)) ||
	    assign_grow(&ws->path, m, 1, sizeof(uint32_t)) ||
	    assign_grow(&ws->row4col, m, 1, sizeof(uint32_t)) ||
	    assign_grow(&ws->rem, m, 1, sizeof(uint32_t)) ||
	    assign_grow(&ws->sr, n, 1, 1) || assign_grow(&ws->sc, m, 1, 1))
		return GSC_ENOMEM;
	if (na <= nb) {
		assign_lsap(ws, C, na, nb, to);
	} else {
		/* Rows must be the smaller side: solve the transpose. */
		float *ct = assign_transposed(ws, C, na, nb);
		if (!ct)
			return GSC_ENOMEM;
		uint32_t *c4r = ws->col4row.p;
		assign_lsap(ws, ct, nb, na, c4r);
		for (size_t j = 0; j < nb; j++)
			to[c4r[j]] = (uint32_t)j;
	}
	double sum = 0;
	for (size_t i = 0; i < na; i++)
		if (to[i] != ASSIGN_NONE)
			sum += (double)C[i * nb + to[i]];
	*cost = sum;
	return 0;
}

/* ---- Order-preserving cyclic matching ---------------------------------- */

/* Traceback codes: bit 1 = horizontal, else bit 0 = vertical. */
enum { ASSIGN_DIAG = 0, ASSIGN_UP = 1, ASSIGN_LEFT = 2 };

/* Rows of a diagonal are padded to a multiple of this many lanes. */
#define ASSIGN_LANES 16
/* Starts whose strip holds fewer cells a row than this run by rows. */
#define ASSIGN_NARROW 4

/* One start's sweep (assign-diag.h). */
struct assign_diag {
	size_t na, nb, s;   /* the start s of B; the end is s + nb */
	size_t cw;          /* lanes a diagonal (assign_lanes) */
	const uint32_t *L, *R; /* row i's strip [L[i], R[i]] */
	const uint32_t *A, *B; /* diagonal d's rows in the strip: [A[d - s], B[d - s]] */
	float occ;
	const float *gs;    /* gs[(d mod nb) cw + i]: cost of the diagonal into (i, d - i) */
	float *xd;          /* 3 (cw + 2 ASSIGN_LANES) floats, 64-byte aligned */
	unsigned char *dir; /* dir[(d - s) cw + i]: traceback code of (i, d - i) */
};

/* The strip row by row, a cell at a time: the portable kernel, and the
 * fastest on narrow strips, where a diagonal sweep pays for every one of
 * the na + nb diagonals however few cells it holds.  The same operations
 * in the same order as the vector kernels, so the same costs bit for bit.
 * Its codes are by row: dir[i (nb + 1) + k - s]. */
static float
assign_dp_rows(const struct assign_diag *g)
{
	const size_t na = g->na, nb = g->nb, s = g->s, cw = g->cw, rw = nb + 1;
	const float occ = g->occ;
	float *pv = g->xd, *cv = g->xd + nb + 2;
	/* pv and cv are indexed k - s + 1, so that column s - 1 exists. */
	size_t L = s, R = g->R[0];
	float x = 0;
	pv[0] = HUGE_VALF;
	for (size_t k = L; k <= R; k++) {
		pv[k - s + 1] = x;
		g->dir[k - s] = ASSIGN_LEFT;
		x += occ;
	}
	g->dir[0] = ASSIGN_UP; /* stops the traceback */
	for (size_t i = 1; i <= na; i++) {
		const size_t pl = L, pr = R;
		L = g->L[i];
		R = g->R[i];
		/* Outside row i-1's range the previous row is unreachable. */
		pv[pl - s] = HUGE_VALF;
		for (size_t k = pr + 1; k <= R; k++)
			pv[k - s + 1] = HUGE_VALF;
		float left = HUGE_VALF;
		unsigned char *dr = g->dir + i * rw - s;
		size_t m = (i + L) % nb;
		for (size_t k = L; k <= R; k++) {
			float dg = pv[k - s] + g->gs[m * cw + i];
			float up = pv[k - s + 1] + occ;
			int hu = up < dg;
			float t = hu ? up : dg;
			float lf = left + occ;
			int hl = lf < t;
			left = hl ? lf : t;
			cv[k - s + 1] = left;
			dr[k] = (unsigned char)(hu | hl << 1);
			m = m + 1 == nb ? 0 : m + 1;
		}
		float *t = pv;
		pv = cv;
		cv = t;
	}
	return pv[nb + 1];
}

#if defined(__GNUC__) && defined(__x86_64__) && !defined(__clang__)
#include <immintrin.h>
typedef float dg_v16 __attribute__((vector_size(64)));
typedef int dg_i16 __attribute__((vector_size(64)));
typedef unsigned char dg_b16 __attribute__((vector_size(16)));
#define DG_VL 16
#define DG_V dg_v16
#define DG_I dg_i16
#define DG_B dg_b16
#define DG_SHIFT(p, c)                                                          \
	__builtin_shufflevector(p, c, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, \
				26, 27, 28, 29, 30)
#define DG_ATTR __attribute__((target("arch=x86-64-v4")))
#define DG_FN(f) f##_v4
#include "assign-diag.h"

/* The strip of most starts is narrow (14 cells a row on Kimia pairs, 7 a
 * diagonal): there every diagonal lies in two chunks of 16 rows, which
 * stay in registers from one diagonal to the next.  The window of chunks
 * W, W + 1 moves up a chunk when the diagonal's first row passes it; the
 * last lane of chunk W - 1 is kept for the moves from the row above.  The
 * chain from a diagonal to the next is then a shift, an add and two mins
 * (vminps is y < x ? y : x, the scalar loop's select, so the costs are
 * still the same bit for bit); the traceback codes are computed beside it.
 * Only for starts whose every diagonal fits (assign_dp_band checks). */
__attribute__((target("arch=x86-64-v4"))) static float
assign_dp_win_v4(const struct assign_diag *g)
{
	const size_t na = g->na, nb = g->nb, s = g->s, e = s + nb, cw = g->cw;
	const __m512 vinf = _mm512_set1_ps(HUGE_VALF), vocc = _mm512_set1_ps(g->occ);
	const __m512 lane = _mm512_setr_ps(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12,
					   13, 14, 15);
	const __m512 sixteen = _mm512_set1_ps(16);
	/* permutex2var(p, sh, c): lane 0 = p's lane 15, lane l = c's l - 1. */
	const __m512i sh = _mm512_setr_epi32(15, 16, 17, 18, 19, 20, 21, 22, 23,
					     24, 25, 26, 27, 28, 29, 30);
	const __m128i one = _mm_set1_epi8(ASSIGN_UP), two = _mm_set1_epi8(ASSIGN_LEFT);
	/* Chunks W - 1, W, W + 1 of diagonals d - 1 (q1) and d - 2 (q2). */
	__m512 q1m = vinf, q1a = _mm512_mask_mov_ps(vinf, 1, _mm512_setzero_ps()),
	       q1b = vinf, q2m = vinf, q2a = vinf, q2b = vinf;
	g->dir[0] = ASSIGN_UP; /* (0, s) = 0 on diagonal s; stops the traceback */
	size_t W = 0, a = 0, b = 0, m = (s + 1) % nb;
	__m512 base = _mm512_setzero_ps();
	for (size_t d = s + 1; d <= e + na; d++) {
		a = g->A[d - s];
		b = g->B[d - s];
		if (a >= 16 * (W + 1)) {
			q1m = q1a;
			q1a = q1b;
			q1b = vinf;
			q2m = q2a;
			q2a = q2b;
			q2b = vinf;
			W++;
			base = _mm512_add_ps(base, sixteen);
		}
		const __m512 fa = _mm512_set1_ps((float)a), fb = _mm512_set1_ps((float)b);
		const __m512 i0 = _mm512_add_ps(lane, base), i1 = _mm512_add_ps(i0, sixteen);
		const __mmask16 k0 = _mm512_cmp_ps_mask(i0, fa, _CMP_GE_OQ) &
				     _mm512_cmp_ps_mask(i0, fb, _CMP_LE_OQ);
		const __mmask16 k1 = _mm512_cmp_ps_mask(i1, fa, _CMP_GE_OQ) &
				     _mm512_cmp_ps_mask(i1, fb, _CMP_LE_OQ);
		const float *gc = g->gs + m * cw + 16 * W;
		__m512 c0 = _mm512_mask_loadu_ps(vinf, k0, gc);
		__m512 c1 = _mm512_mask_loadu_ps(vinf, k1, gc + 16);
		__m512 o0 = _mm512_mask_mov_ps(vinf, k0, vocc);
		__m512 o1 = _mm512_mask_mov_ps(vinf, k1, vocc);
		__m512 dg0 = _mm512_add_ps(_mm512_permutex2var_ps(q2m, sh, q2a), c0);
		__m512 dg1 = _mm512_add_ps(_mm512_permutex2var_ps(q2a, sh, q2b), c1);
		__m512 up0 = _mm512_add_ps(_mm512_permutex2var_ps(q1m, sh, q1a), o0);
		__m512 up1 = _mm512_add_ps(_mm512_permutex2var_ps(q1a, sh, q1b), o1);
		__m512 lf0 = _mm512_add_ps(q1a, o0), lf1 = _mm512_add_ps(q1b, o1);
		__m512 t0 = _mm512_min_ps(up0, dg0), t1 = _mm512_min_ps(up1, dg1);
		__m512 v0 = _mm512_min_ps(lf0, t0), v1 = _mm512_min_ps(lf1, t1);
		__mmask16 hu0 = _mm512_cmp_ps_mask(up0, dg0, _CMP_LT_OQ);
		__mmask16 hu1 = _mm512_cmp_ps_mask(up1, dg1, _CMP_LT_OQ);
		__mmask16 hl0 = _mm512_cmp_ps_mask(lf0, t0, _CMP_LT_OQ);
		__mmask16 hl1 = _mm512_cmp_ps_mask(lf1, t1, _CMP_LT_OQ);
		__m128i cb0 = _mm_maskz_mov_epi8(hu0, one), cb1 = _mm_maskz_mov_epi8(hu1, one);
		cb0 = _mm_mask_add_epi8(cb0, hl0, cb0, two);
		cb1 = _mm_mask_add_epi8(cb1, hl1, cb1, two);
		unsigned char *dr = g->dir + (d - s) * cw + 16 * W;
		_mm_storeu_si128((__m128i *)dr, cb0);
		_mm_storeu_si128((__m128i *)(dr + 16), cb1);
		q2m = q1m;
		q1m = vinf; /* rows below 16 W are outside diagonal d */
		q2a = q1a;
		q2b = q1b;
		q1a = v0;
		q1b = v1;
		m = m + 1 == nb ? 0 : m + 1;
	}
	float out[32];
	_mm512_storeu_ps(out, q1a);
	_mm512_storeu_ps(out + 16, q1b);
	return out[na - 16 * W];
}
#define ASSIGN_HAVE_V4 1
#endif

int
assign_cpu_v4(void)
{
#ifdef ASSIGN_HAVE_V4
	/* Asked every time, not cached: a static written by the first of
	 * several matching threads would be a data race, and the builtins
	 * only read the features libgcc found at start-up. */
	return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
	       __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl") &&
	       __builtin_cpu_supports("avx512cd");
#else
	return 0;
#endif
}

/* The 8-lane sweep, for machines without AVX-512 (and any compiler with
 * GCC's vector extensions). */
#if defined(__GNUC__) && defined(__x86_64__) && !defined(__clang__)
#define DG_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define DG_CLONES
#endif
typedef float dg_v8 __attribute__((vector_size(32)));
typedef int dg_i8 __attribute__((vector_size(32)));
typedef unsigned char dg_b8 __attribute__((vector_size(8)));
#define DG_VL 8
#define DG_V dg_v8
#define DG_I dg_i8
#define DG_B dg_b8
#define DG_SHIFT(p, c) __builtin_shufflevector(p, c, 7, 8, 9, 10, 11, 12, 13, 14)
#define DG_ATTR DG_CLONES
#define DG_FN(f) f##_v3
#include "assign-diag.h"

/* A start's sweep by diagonals: in registers if its strip fits them
 * (win), on the widest vectors the machine has (v4 says whether that is
 * AVX-512). */
static float
assign_dp_diag(const struct assign_diag *g, int v4, int win)
{
#ifdef ASSIGN_HAVE_V4
	if (v4)
		return win ? assign_dp_win_v4(g) : assign_dp_diag_v4(g);
#endif
	(void)v4;
	(void)win;
	return assign_dp_diag_v3(g);
}

/* The costs by diagonal (struct assign_diag): gs[m cw + i] =
 * C[i-1][(m - i - 1) mod nb] (B's column mirrored when reverse) for rows
 * 1..na, 0 in lane 0 and past na.  The portable form, an element at a
 * time. */
static void
assign_dp_costs(const float *C, size_t na, size_t nb, int reverse, size_t cw, float *gs)
{
	for (size_t m = 0; m < nb; m++) {
		gs[m * cw] = 0;
		for (size_t i = na + 1; i < cw; i++)
			gs[m * cw + i] = 0;
	}
	for (size_t i = 1; i <= na; i++) {
		const float *ci = C + (i - 1) * nb;
		size_t j = (nb - (i + 1) % nb) % nb; /* (m - i - 1) mod nb at m = 0 */
		for (size_t m = 0; m < nb; m++) {
			gs[m * cw + i] = ci[reverse ? nb - 1 - j : j];
			j = j + 1 == nb ? 0 : j + 1;
		}
	}
}

#ifdef ASSIGN_HAVE_V4
/* The same in blocks of 16 rows by 16 diagonals: each row of a block
 * gives its 16 costs as one load (from C, or when B is mirrored from the
 * row reversed and repeated in dbl, 16 x (2 nb + 16) floats), and the
 * block is transposed in registers (four rounds of 16 two-source
 * shuffles).  It had been a scattered store an
 * entry, half the DP's time in a query, where the bound leaves few starts
 * to run. */
__attribute__((target("arch=x86-64-v4"))) static void
assign_dp_costs_v4(const float *C, size_t na, size_t nb, int reverse, size_t cw, float *gs,
		   float *dbl)
{
	const size_t dw = 2 * nb + 16;
	for (size_t i0 = 0; i0 < cw; i0 += 16) {
		/* base[r]: (m - i - 1) mod nb at m = 0 for row i = i0 + r, one
		 * less a row. */
		size_t base[16];
		base[0] = (nb - (i0 + 1) % nb) % nb;
		for (size_t r = 1; r < 16; r++)
			base[r] = base[r - 1] ? base[r - 1] - 1 : nb - 1;
		/* Mirrored, each row B's way round and repeated (dbl): its 16
		 * costs of a block are then one load. */
		for (size_t r = 0; reverse && r < 16; r++) {
			size_t i = i0 + r;
			if (i == 0 || i > na)
				continue;
			const float *src = C + (i - 1) * nb;
			float *d = dbl + r * dw;
			for (size_t j = 0; j < nb; j++)
				d[j] = src[nb - 1 - j];
			size_t k = nb;
			for (; nb >= 16 && k + 16 <= dw; k += 16)
				memcpy(d + k, d + k - nb, 16 * sizeof *d);
			for (; k < dw; k++)
				d[k] = d[k - nb];
		}
		for (size_t m0 = 0; m0 < nb; m0 += 16) {
			tr_v16 x[16];
			for (size_t r = 0; r < 16; r++) {
				size_t i = i0 + r;
				if (i == 0 || i > na) {
					x[r] = (tr_v16){0};
					continue;
				}
				if (reverse) {
					memcpy(&x[r], dbl + r * dw + base[r] + m0, sizeof x[r]);
					continue;
				}
				/* Straight from the row of C, but for the one
				 * block a row that wraps round its end. */
				const float *src = C + (i - 1) * nb;
				size_t j0 = base[r] + m0;
				j0 = j0 >= nb ? j0 - nb : j0;
				if (j0 + 16 <= nb) {
					memcpy(&x[r], src + j0, sizeof x[r]);
				} else {
					float t[16];
					for (size_t q = 0, j = j0; q < 16; q++) {
						t[q] = src[j];
						j = j + 1 == nb ? 0 : j + 1;
					}
					memcpy(&x[r], t, sizeof x[r]);
				}
			}
			TR_TRANSPOSE16(x);
			for (size_t t = 0; t < 16 && m0 + t < nb; t++)
				memcpy(gs + (m0 + t) * cw + i0, &x[t], sizeof x[t]);
		}
	}
}
#endif

/* The state of one call of the cyclic DP. */
struct assign_dp {
	size_t na, nb, cw;
	float occ;
	const float *gs;  /* costs by diagonal (struct assign_diag) */
	float *xd;
	unsigned char *dir;
	uint32_t *L, *R;  /* the strip of the start being run */
	uint32_t *A, *B;  /* its rows by diagonal (struct assign_diag) */
	int kernel;       /* enum assign_kernel */
	int v4;           /* the AVX-512 kernels run here */
	int trace;        /* the start being run needs its path */
	unsigned char *traced; /* traced[s]: the path of s is in lo/hi */
	uint32_t *w1, *w2; /* the walls start s was run within (UINT32_MAX: none) */
	uint32_t *lo, *hi; /* path of start s at s * (na + 1) */
	double *pc;
	double best;      /* least cost of a start so far, or the bound */
	int prune;        /* C >= 0 and occ >= 0: the bound holds */
	size_t cells;     /* DP cells visited */
	size_t *kstarts;  /* starts run by each kernel (enum assign_kernel_used) */
	size_t pruned;    /* starts skipped by their lower bound */
};

/* Lanes a diagonal: na + 1 rows rounded up, and a chunk more for the
 * window kernel's second chunk. */
static size_t
assign_lanes(size_t na)
{
	return (na + 1 + ASSIGN_LANES - 1) / ASSIGN_LANES * ASSIGN_LANES + ASSIGN_LANES;
}

static int
assign_dp_reserve(struct assign_ws *ws, size_t na, size_t nb)
{
	size_t cw = assign_lanes(na);
	/* Through assign_grow's overflow checks (na, nb >= 1 here). */
	if (assign_grow(&ws->cd, nb, cw, sizeof(float)) ||
	    assign_grow(&ws->dir, na + nb + 1, cw, 1) ||
	    assign_grow(&ws->rows, 3 * (cw + 2 * ASSIGN_LANES) > 2 * (nb + 2)
					   ? 3 * (cw + 2 * ASSIGN_LANES) : 2 * (nb + 2),
			1, sizeof(float)) ||
	    assign_grow(&ws->strip, 2, na + 2, sizeof(uint32_t)) ||
	    assign_grow(&ws->bydiag, 2, na + nb + 2, sizeof(uint32_t)) ||
	    assign_grow(&ws->dbl, 16, 2 * nb + 16, sizeof(float)) ||
	    assign_grow(&ws->walls, 2, nb + 1, sizeof(uint32_t)) ||
	    assign_grow(&ws->traced, nb + 1, 1, 1) ||
	    assign_grow(&ws->lo, nb + 1, na + 1, sizeof(uint32_t)) ||
	    assign_grow(&ws->hi, nb + 1, na + 1, sizeof(uint32_t)) ||
	    assign_grow(&ws->pc, nb + 1, 1, sizeof(double)))
		return -1;
	return 0;
}

/* Shortest path from (0, s) to (na, s + nb), row i restricted to the
 * columns between the walls wl[i] and wh[i] and within [s, s + nb] (no
 * walls if wl and wh are NULL); writes the path into slot s of lo/hi and
 * its length into pc[s].  The strip of a row runs from the smaller wall to
 * the larger one: in exact arithmetic the left wall never passes the right
 * one, and where float rounding or a tie lets two optimal walls cross the
 * strip still holds both and stays monotone (the smaller and the larger of
 * two monotone paths are monotone).  -1 if the strip leaves a row
 * unreachable from the one before, or the end unreached: the caller
 * repeats the start without walls. */
static int
assign_dp_band(struct assign_dp *d, size_t s, const uint32_t *wl,
	       const uint32_t *wh)
{
	if (wl && d->kernel == ASSIGN_KERNEL_NOWALLS)
		return -1;
	const size_t na = d->na, e = s + d->nb, cw = d->cw;
	uint32_t *Ls = d->L, *Rs = d->R;
	const uint32_t s32 = (uint32_t)s, e32 = (uint32_t)e;
	/* Every row's strip first, then the checks and the count over all
	 * rows at once: loops without exits, which vectorise (a row at a
	 * time, with a return per row, had been a tenth of the DP). */
	if (wl) {
		for (size_t i = 0; i <= na; i++) {
			uint32_t a = wl[i] < wh[i] ? wl[i] : wh[i], b = wl[i] < wh[i] ? wh[i] : wl[i];
			Ls[i] = a > s32 ? a : s32;
			Rs[i] = b < e32 ? b : e32;
		}
	} else {
		for (size_t i = 0; i <= na; i++) {
			Ls[i] = s32;
			Rs[i] = e32;
		}
	}
	/* A row that starts past the one before ends plus one diagonal step
	 * cannot be entered. */
	unsigned bad = Ls[0] != s32 || Rs[na] != e32;
	size_t cells = 0;
	for (size_t i = 1; i <= na; i++) {
		bad |= (Ls[i] < Ls[i - 1]) | (Rs[i] < Rs[i - 1]) | (Ls[i] > Rs[i]) |
		       (Ls[i] > Rs[i - 1] + 1);
		cells += Rs[i] - Ls[i] + 1;
	}
	if (bad)
		return -1;
	d->cells += cells;
	struct assign_diag g = {
		.na = na, .nb = d->nb, .s = s, .cw = cw, .L = Ls, .R = Rs, .A = d->A,
		.B = d->B, .occ = d->occ, .gs = d->gs, .xd = d->xd, .dir = d->dir,
	};
	/* Under ASSIGN_NARROW cells a row the diagonal sweep costs more than
	 * the rows (README, "Speed"). */
	int rows = d->kernel == ASSIGN_KERNEL_ROWS ||
		   ((d->kernel == ASSIGN_KERNEL_AUTO || d->kernel == ASSIGN_KERNEL_NOWALLS) &&
		    cells < ASSIGN_NARROW * (na + 1));
	float end;
	if (rows) {
		end = assign_dp_rows(&g);
		d->kstarts[ASSIGN_RAN_ROWS]++;
	} else {
		/* Diagonal t = d - s's rows in the strip, [A[t], B[t]]: the
		 * rows whose strip reaches d (R[i] + i >= d) from A[t] on, as
		 * R[i] + i grows with i, and those whose strip starts by d
		 * (L[i] + i <= d) up to B[t].  Counted as prefix sums of
		 * marks, which no load chains as a search would. */
		const size_t nd = d->nb + na + 2;
		uint32_t *A = d->A, *B = d->B;
		memset(A, 0, nd * sizeof *A);
		memset(B, 0, nd * sizeof *B);
		for (size_t i = 0; i <= na; i++) {
			A[Rs[i] + i - s + 1]++;
			if (i)
				B[Ls[i] + i - s]++;
		}
		int fits = 1;
		for (size_t t = 1; t < nd; t++) {
			A[t] += A[t - 1];
			B[t] += B[t - 1];
			fits &= B[t] < A[t] / 16 * 16 + 32;
		}
		int wide = d->v4 && d->kernel != ASSIGN_KERNEL_DIAG8;
		int win = wide && fits && d->kernel != ASSIGN_KERNEL_DIAG;
		end = assign_dp_diag(&g, wide, win);
		d->kstarts[win ? ASSIGN_RAN_WINDOW : wide ? ASSIGN_RAN_DIAG16 : ASSIGN_RAN_DIAG8]++;
	}
	if (!(end < HUGE_VALF))
		return -1;
	d->pc[s] = end;
	d->traced[s] = (unsigned char)d->trace;
	if (!d->trace)
		return 0;

	/* Back from the end: row i's range of columns [lo[i], hi[i]], each
	 * row entered from row i - 1 diagonally or from above.  The codes
	 * are by row (assign_dp_rows) or by diagonal (the vector kernels). */
	uint32_t *lo = d->lo + s * (na + 1), *hi = d->hi + s * (na + 1);
	const size_t rw = d->nb + 1;
	const unsigned char *dir = d->dir;
#define ASSIGN_CODE(i, k) (rows ? dir[(i) * rw + (k) - s] : dir[((i) + (k) - s) * cw + (i)])
	size_t k = e;
	for (size_t i = na;; i--) {
		hi[i] = (uint32_t)k;
		while (ASSIGN_CODE(i, k) & ASSIGN_LEFT)
			k--;
		lo[i] = (uint32_t)k;
		if (i == 0)
			break;
		if (ASSIGN_CODE(i, k) == ASSIGN_DIAG)
			k--;
	}
#undef ASSIGN_CODE
	assert(k == s);
	return 0;
}

/* The start s, within walls if they hold it, else over the whole band;
 * -1 only if even that overflows float (costs near FLT_MAX). */
static int
assign_dp_start(struct assign_dp *d, size_t s, size_t s1, size_t s2)
{
	const size_t stride = d->na + 1;
	d->w1[s] = (uint32_t)s1;
	d->w2[s] = (uint32_t)s2;
	if (s1 != UINT32_MAX &&
	    assign_dp_band(d, s, d->lo + s1 * stride, d->hi + s2 * stride) == 0)
		return 0;
	return assign_dp_band(d, s, NULL, NULL);
}

/* Every start strictly between s1 and s2, whose paths are known. */
static int
assign_dp_split(struct assign_dp *d, size_t s1, size_t s2)
{
	if (s2 - s1 < 2)
		return 0;
	size_t s = s1 + (s2 - s1) / 2;
	/* Moving the start by one costs at most 2 occ: B's point at the old
	 * start leaves, unmatched, and comes back unmatched at the far end,
	 * and its partner in A, if it had one, is left unmatched too.  So a
	 * start between s1 and s2 costs at least the bottom of the V that
	 * pc[s1] and pc[s2] span, (pc[s1] + pc[s2]) / 2 - occ (s2 - s1): free
	 * to test, and on real pairs it skips two thirds of the starts
	 * (README, "Speed").  Summing each row's cheapest entry over
	 * the strip gave a bound no tighter at the price of a sweep. */
	double v = 0.5 * (d->pc[s1] + d->pc[s2]) - (double)d->occ * (double)(s2 - s1);
	if (d->prune && v >= d->best) {
		d->pruned += s2 - s1 - 1;
		return 0;
	}
	/* A start with no start left on either side is no one's wall: its
	 * path is traced only if it is the best (assign_dp_run). */
	d->trace = s - s1 > 1 || s2 - s > 1;
	if (assign_dp_start(d, s, s1, s2))
		return -1;
	if (d->pc[s] < d->best)
		d->best = d->pc[s];
	/* The side with the cheaper end first: it is where a better best,
	 * which prunes the other side, is likelier. */
	if (d->pc[s1] <= d->pc[s2])
		return assign_dp_split(d, s1, s) || assign_dp_split(d, s, s2) ? -1 : 0;
	return assign_dp_split(d, s, s2) || assign_dp_split(d, s1, s) ? -1 : 0;
}

static int
assign_dp_run(struct assign_ws *ws, const float *C, size_t na, size_t nb,
	      float occlusion, int reverse, int naive, double bound,
	      uint32_t *to, double *cost)
{
	assert(na < UINT32_MAX && nb < UINT32_MAX / 2);
	assert(isfinite(occlusion));
	const double occ = occlusion;
	for (size_t i = 0; i < na; i++)
		to[i] = ASSIGN_NONE;
	if (na == 0 || nb == 0) {
		*cost = occ * (double)(na + nb);
		return 0;
	}
	if (na > nb && na < UINT32_MAX / 2) {
		/* The diagonals' traceback takes (na + nb + 1) x (na + 17)
		 * bytes: with the larger side as A it would grow as its square
		 * (17 MB at 4096 x 64 points).  A cyclic order-preserving
		 * matching read from B's side is one of A to B, the same pairs
		 * in the same sense, at the same cost: solve it with B as A
		 * and turn the pairs round. */
		float *ct = assign_transposed(ws, C, na, nb);
		if (!ct)
			return GSC_ENOMEM;
		uint32_t *tb = ws->col4row.p;
		int rc = assign_dp_run(ws, ct, nb, na, occlusion, reverse, naive, bound, tb,
				       cost);
		if (rc)
			return rc;
		for (size_t j = 0; j < nb; j++)
			if (tb[j] != ASSIGN_NONE)
				to[tb[j]] = (uint32_t)j;
		return 0;
	}
	if (assign_dp_reserve(ws, na, nb))
		return GSC_ENOMEM;
	const size_t cw = assign_lanes(na), stride = na + 1;
	/* The costs by diagonal: the cell (i, k) of the doubled B pairs
	 * A[i-1] with position k - 1 (point (k - 1) mod nb, or the mirror
	 * of it), and lies on diagonal d = i + k, so row i of diagonal d
	 * costs C[i-1][(d - i - 1) mod nb]: as a function of d mod nb, a
	 * rotated row of C a column.  Lane 0 (row 0) and the lanes past na
	 * are never entered diagonally; they hold 0. */
	/* Whether any cost is negative, by an or that vectorises (a running
	 * minimum is one dependent compare an entry). */
	float *gs = ws->cd.p;
	int neg = 0;
	for (size_t k = 0; k < na * nb; k++)
		neg |= C[k] < 0;
	int v4 = ws->kernel != ASSIGN_KERNEL_ROWS && assign_cpu_v4();
#ifdef ASSIGN_HAVE_V4
	if (v4)
		assign_dp_costs_v4(C, na, nb, reverse, cw, gs, ws->dbl.p);
	else
#endif
		assign_dp_costs(C, na, nb, reverse, cw, gs);
	ws->dp_cells = ws->dp_pruned = 0;
	uint32_t *strip = ws->strip.p;
	struct assign_dp d = {
		.na = na, .nb = nb, .cw = cw, .occ = occlusion, .gs = gs,
		.xd = ws->rows.p, .dir = ws->dir.p, .L = strip, .R = strip + na + 2,
		.A = ws->bydiag.p, .B = (uint32_t *)ws->bydiag.p + na + nb + 2,
		.w1 = ws->walls.p, .w2 = (uint32_t *)ws->walls.p + nb + 1, .traced = ws->traced.p,
		.kstarts = ws->dp_kstarts,
		.lo = ws->lo.p, .hi = ws->hi.p, .pc = ws->pc.p,
	};
	/* A negative cost or occlusion voids the bound: no start is skipped. */
	d.prune = !neg && occlusion >= 0;
	d.kernel = ws->kernel;
	d.v4 = v4;
	if (naive) {
		d.trace = 0;
		for (size_t s = 0; s < nb; s++)
			if (assign_dp_start(&d, s, UINT32_MAX, UINT32_MAX))
				return GSC_ERANGE;
	} else {
		d.trace = 1;
		if (assign_dp_start(&d, 0, UINT32_MAX, UINT32_MAX))
			return GSC_ERANGE;
		for (size_t s = 1; s < nb; s++)
			d.pc[s] = HUGE_VAL;
		d.best = d.pc[0] < bound ? d.pc[0] : bound;
		for (size_t i = 0; i <= na; i++) {
			d.lo[nb * stride + i] = d.lo[i] + (uint32_t)nb;
			d.hi[nb * stride + i] = d.hi[i] + (uint32_t)nb;
		}
		d.pc[nb] = d.pc[0];
		if (assign_dp_split(&d, 0, nb))
			return GSC_ERANGE;
	}
	ws->dp_cells = d.cells;
	ws->dp_pruned = d.pruned;
	size_t best = 0;
	for (size_t s = 1; s < nb; s++)
		if (d.pc[s] < d.pc[best])
			best = s;
	if (!d.traced[best]) {
		/* Again, within the same walls, by the same kernel: the same
		 * cost, and now its path. */
		size_t cells = d.cells;
		d.trace = 1;
		if (assign_dp_start(&d, best, d.w1[best], d.w2[best]))
			return GSC_ERANGE;
		d.cells = cells;
	}

	/* Decode the path, and price it from C itself so that *cost is
	 * exactly the cost of to. */
	const uint32_t *lo = d.lo + best * stride, *hi = d.hi + best * stride;
	double sum = 0;
	size_t matched = 0;
	for (size_t i = 1; i <= na; i++) {
		if (lo[i] != hi[i - 1] + 1)
			continue;
		size_t j = hi[i - 1] % nb;
		if (reverse)
			j = nb - 1 - j;
		to[i - 1] = (uint32_t)j;
		sum += (double)C[(i - 1) * nb + j];
		matched++;
	}
	*cost = sum + occ * (double)(na - matched + nb - matched);
	return 0;
}

int
assign_dp_cyclic(struct assign_ws *ws, const float *C, size_t na, size_t nb,
		 float occlusion, int reverse, uint32_t *to, double *cost)
{
	return assign_dp_run(ws, C, na, nb, occlusion, reverse, 0, HUGE_VAL, to,
			     cost);
}

int
assign_dp_cyclic_bounded(struct assign_ws *ws, const float *C, size_t na,
			 size_t nb, float occlusion, int reverse, double bound,
			 uint32_t *to, double *cost)
{
	return assign_dp_run(ws, C, na, nb, occlusion, reverse, 0, bound, to,
			     cost);
}

void
assign_ws_dp_kernel(struct assign_ws *ws, enum assign_kernel k)
{
	ws->kernel = k;
	memset(ws->dp_kstarts, 0, sizeof ws->dp_kstarts);
}

void
assign_ws_dp_ran(const struct assign_ws *ws, size_t starts[ASSIGN_RAN_N])
{
	memcpy(starts, ws->dp_kstarts, sizeof ws->dp_kstarts);
}

void
assign_ws_dp_stats(const struct assign_ws *ws, size_t *cells, size_t *pruned)
{
	*cells = ws->dp_cells;
	*pruned = ws->dp_pruned;
}

int
assign_dp_cyclic_naive(struct assign_ws *ws, const float *C, size_t na,
		       size_t nb, float occlusion, int reverse, uint32_t *to,
		       double *cost)
{
	return assign_dp_run(ws, C, na, nb, occlusion, reverse, 1, HUGE_VAL, to,
			     cost);
}
