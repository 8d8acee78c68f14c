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
 * unmatched).  The DP keeps two rows of float and one byte of direction per
 * strip cell for the traceback; a row of at least ASSIGN_WIDE cells is
 * computed eight at a time (assign_dp_row), a narrower one cell by cell.
 *
 * Measured: see README, "Speed", and bench/assign-speed. */
#include <assert.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "assign-priv.h"
#include "gsc-error.h"

/* One growable array of the workspace. */
struct assign_buf {
	void *p;
	size_t cap; /* bytes */
};

struct assign_ws {
	/* Assignment: n rows (the smaller side) x m columns. */
	struct assign_buf ct;      /* float, m x n: C transposed if na > nb */
	struct assign_buf u, v;    /* double, n and m: dual potentials */
	struct assign_buf spc;     /* double, m: shortest path lengths */
	struct assign_buf path;    /* uint32, m: row preceding each column */
	struct assign_buf row4col; /* uint32, m */
	struct assign_buf col4row; /* uint32, n (when na > nb) */
	struct assign_buf rem;     /* uint32, m: columns not yet scanned */
	struct assign_buf sr, sc;  /* bytes, n and m: scanned rows, columns */
	/* Order-preserving DP over the doubled B, w = 2nb + 1 columns. */
	struct assign_buf cd;      /* float, na x w: costs along doubled B */
	struct assign_buf dir;     /* bytes, (na + 1) x w: traceback */
	struct assign_buf rows;    /* float, 2 x (w + 1 + slack): DP rows */
	struct assign_buf lo, hi;  /* uint32, (nb + 1) x (na + 1): paths */
	struct assign_buf pc;      /* double, nb + 1: cost of each start */
	size_t dp_cells, dp_pruned; /* of the last DP (assign_ws_dp_stats) */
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
		&ws->rows, &ws->lo, &ws->hi,  &ws->pc,
	};
	for (size_t i = 0; i < sizeof b / sizeof b[0]; i++)
		free(b[i]->p);
	free(ws);
}

/* Makes b hold at least n1 x n2 elements of size elem (contents not kept);
 * -1 on overflow or allocation failure, b unchanged. */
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
	/* Free first: nothing is kept, and it halves the peak. */
	free(b->p);
	b->p = malloc(need);
	if (!b->p) {
		b->cap = 0;
		return -1;
	}
	b->cap = need;
	return 0;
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
		if (assign_grow(&ws->ct, na, nb, sizeof(float)) ||
		    assign_grow(&ws->col4row, nb, 1, sizeof(uint32_t)))
			return GSC_ENOMEM;
		float *ct = ws->ct.p;
		uint32_t *c4r = ws->col4row.p;
		for (size_t i = 0; i < na; i++)
			for (size_t j = 0; j < nb; j++)
				ct[j * na + i] = C[i * nb + j];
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

/* The DP rows in 8-float vectors: AVX2 where the machine has it. */
#if defined(__GNUC__) && defined(__x86_64__) && !defined(__clang__)
#define DP_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define DP_CLONES
#endif

/* Traceback codes: bit 1 = horizontal, else bit 0 = vertical. */
enum { ASSIGN_DIAG = 0, ASSIGN_UP = 1, ASSIGN_LEFT = 2 };

/* The state of one call of the cyclic DP. */
struct assign_dp {
	size_t na, nb, w; /* w = 2nb + 1 columns */
	float offs[8];    /* occ, 2 occ, ..., 8 occ (assign_dp_row) */
	const float *cd;  /* cd[i * w + k]: cost of the diagonal into (i+1, k) */
	unsigned char *dir;
	float *pv, *cv;   /* rows, indexed k + 1 so that k = -1 exists */
	uint32_t *lo, *hi; /* path of start s at s * (na + 1) */
	double *pc;
	double best;      /* least cost of a start so far, or the bound */
	int prune;        /* C >= 0 and occ >= 0: the bound holds */
	size_t cells;     /* DP cells visited */
	size_t pruned;    /* starts skipped by their lower bound */
};

/* Cells that assign_dp_row may touch past the end of a row. */
#define ASSIGN_SLACK 8

static int
assign_dp_reserve(struct assign_ws *ws, size_t na, size_t nb)
{
	size_t w = 2 * nb + 1;
	/* A row's slack past the last row too, through assign_grow's
	 * overflow checks (na >= 1 here). */
	if (assign_grow(&ws->cd, na, w + ASSIGN_SLACK, sizeof(float)) ||
	    assign_grow(&ws->dir, na + 1, w + ASSIGN_SLACK, 1) ||
	    assign_grow(&ws->rows, 2, w + 1 + ASSIGN_SLACK, sizeof(float)) ||
	    assign_grow(&ws->lo, nb + 1, na + 1, sizeof(uint32_t)) ||
	    assign_grow(&ws->hi, nb + 1, na + 1, sizeof(uint32_t)) ||
	    assign_grow(&ws->pc, nb + 1, 1, sizeof(double)))
		return -1;
	return 0;
}

/* Row i of the DP over columns [L, R] from row i-1 (pv; both indexed
 * k + 1), c the diagonal costs into row i, dr its traceback codes.
 *
 * In float, eight cells at a time.  A cell is the minimum of three moves:
 * diagonal pv[k] + c[k] and vertical pv[k + 1] + occ, which do not depend
 * on the row (t[k], plain lanes), and horizontal cv[k - 1] + occ, which
 * chains the row: cv[k] = min_{j <= k} t[j] + (k - j) occ, a prefix
 * minimum.  Within a block of eight it is three shift-and-min steps (by 1,
 * 2 and 4 lanes, with occ, 2 occ, 4 occ added); across blocks only the
 * scalar carry, min(x[7], left + 8 occ), is serial: one add and one min
 * (8 cycles of latency) per eight cells where the scalar loop took one add,
 * one compare and one select per cell.  The sums differ from the serial
 * ones by float rounding only; ties go as in the scalar form (diagonal
 * before vertical before horizontal, strict comparisons).  Reads and
 * writes up to 7 cells past R: the rows, the costs and the codes have that
 * much slack, and what lands there is never read as a result (the caller
 * marks the cells outside a row's range unreachable before the next row). */
typedef float dp_v8 __attribute__((vector_size(32)));
typedef int dp_i8 __attribute__((vector_size(32)));
typedef unsigned char dp_b32 __attribute__((vector_size(32)));
typedef unsigned char dp_b8 __attribute__((vector_size(8)));

/* m ? a : b lane by lane (C has no vector conditional), and y < x ? y : x,
 * the minimum with x on ties (vminps); macros, as a vector argument of a
 * function outside the AVX2 clone has another ABI. */
#define DP_SEL(m, a, b) ((dp_v8)(((dp_i8)(a) & (m)) | ((dp_i8)(b) & ~(m))))
#define DP_MIN(y, x) DP_SEL((y) < (x), y, x)

DP_CLONES static void
assign_dp_row(const float *restrict pv, float *restrict cv,
	      const float *restrict c, unsigned char *restrict dr, size_t L,
	      size_t R, const float *restrict offs)
{
	const float occ = offs[0];
	const dp_v8 inf = {HUGE_VALF, HUGE_VALF, HUGE_VALF, HUGE_VALF,
			   HUGE_VALF, HUGE_VALF, HUGE_VALF, HUGE_VALF};
	dp_v8 ov;
	memcpy(&ov, offs, sizeof ov);
	float left = HUGE_VALF;
	for (size_t k = L; k <= R; k += 8) {
		dp_v8 p0, p1, cc;
		memcpy(&p0, pv + k, sizeof p0);
		memcpy(&p1, pv + k + 1, sizeof p1);
		memcpy(&cc, c + k, sizeof cc);
		dp_v8 dg = p0 + cc, up = p1 + occ;
		dp_i8 hu = up < dg;
		dp_v8 t = DP_SEL(hu, up, dg), x = t, y;
		y = __builtin_shufflevector(x, inf, 8, 0, 1, 2, 3, 4, 5, 6) + offs[0];
		x = DP_MIN(y, x);
		y = __builtin_shufflevector(x, inf, 8, 9, 0, 1, 2, 3, 4, 5) + offs[1];
		x = DP_MIN(y, x);
		y = __builtin_shufflevector(x, inf, 8, 9, 10, 11, 0, 1, 2, 3) + offs[3];
		x = DP_MIN(y, x);
		y = left + ov;
		float nl = x[7] < y[7] ? x[7] : y[7];
		x = DP_MIN(y, x);
		left = nl;
		memcpy(cv + k + 1, &x, sizeof x);
		dp_i8 hl = x < t;
		dp_i8 code = (hu & 1) | (hl & 2);
		/* The low byte of each lane, packed into the first eight. */
		dp_b8 b = __builtin_shufflevector((dp_b32)code, (dp_b32)code, 0, 4, 8, 12,
						  16, 20, 24, 28);
		memcpy(dr + k, &b, sizeof b);
	}
}

/* The same row one cell at a time, for narrow strips: there the block's
 * chain of shuffles (about 40 cycles) would hold up the next row, which
 * the scalar loop lets the processor start while this one is still going
 * (the next row's cell k needs only this row's k - 1 and k). */
#define ASSIGN_WIDE 16
static void
assign_dp_row1(const float *restrict pv, float *restrict cv,
	       const float *restrict c, unsigned char *restrict dr, size_t L,
	       size_t R, float occ)
{
	float left = HUGE_VALF;
	for (size_t k = L; k <= R; k++) {
		float dg = pv[k] + c[k];
		float up = pv[k + 1] + occ;
		int hu = up < dg;
		float t = hu ? up : dg;
		float lf = left + occ;
		int hl = lf < t;
		left = hl ? lf : t;
		cv[k + 1] = left;
		dr[k] = (unsigned char)(hu | hl << 1);
	}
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
/* Row i's strip [*L, *R] of start s (ending at e): from the smaller wall
 * to the larger, within [s, e]. */
static void
assign_dp_strip(const uint32_t *wl, const uint32_t *wh, size_t i, size_t s, size_t e,
		size_t *L, size_t *R)
{
	size_t a = wl[i] < wh[i] ? wl[i] : wh[i], b = wl[i] < wh[i] ? wh[i] : wl[i];
	*L = a > s ? a : s;
	*R = b < e ? b : e;
}

static int
assign_dp_band(struct assign_dp *d, size_t s, const uint32_t *wl,
	       const uint32_t *wh)
{
	const size_t na = d->na, w = d->w, e = s + d->nb;
	const float occ = d->offs[0];
	float *pv = d->pv, *cv = d->cv;
	unsigned char *dr = d->dir;
	size_t L = s, R = e;
	if (wl) {
		assign_dp_strip(wl, wh, 0, s, e, &L, &R);
		if (L != s)
			return -1;
	}

	/* Row 0: only B's points before k skipped. */
	float x = 0;
	pv[L] = HUGE_VALF;
	for (size_t k = L; k <= R; k++) {
		pv[k + 1] = x;
		dr[k] = ASSIGN_LEFT;
		x += occ;
	}
	dr[L] = ASSIGN_UP; /* stops the traceback */
	for (size_t i = 1; i <= na; i++) {
		const size_t pl = L, pr = R;
		if (wl) {
			assign_dp_strip(wl, wh, i, s, e, &L, &R);
			/* A row that starts past the one before ends plus
			 * one diagonal step cannot be entered. */
			if (L < pl || R < pr || L > R || L > pr + 1)
				return -1;
		}
		d->cells += R - L + 1;
		/* Outside row i-1's range the previous row is unreachable. */
		pv[pl] = HUGE_VALF;
		for (size_t k = pr + 1; k <= R; k++)
			pv[k + 1] = HUGE_VALF;
		if (R - L < ASSIGN_WIDE)
			assign_dp_row1(pv, cv, d->cd + (i - 1) * w, d->dir + i * w,
				       L, R, occ);
		else
			assign_dp_row(pv, cv, d->cd + (i - 1) * w, d->dir + i * w,
				      L, R, d->offs);
		float *t = pv;
		pv = cv;
		cv = t;
	}
	if (R != e || !(pv[e + 1] < HUGE_VALF))
		return -1;
	d->pc[s] = pv[e + 1];

	uint32_t *lo = d->lo + s * (na + 1), *hi = d->hi + s * (na + 1);
	size_t k = e;
	for (size_t i = na;; i--) {
		const unsigned char *r = d->dir + i * w;
		hi[i] = (uint32_t)k;
		while (r[k] & ASSIGN_LEFT)
			k--;
		lo[i] = (uint32_t)k;
		if (i == 0)
			break;
		if (r[k] == ASSIGN_DIAG)
			k--;
	}
	assert(k == s);
	return 0;
}

/* The start s, within walls if they hold it, else over the whole band;
 * -1 only if even that overflows float (costs near FLT_MAX). */
static int
assign_dp_start(struct assign_dp *d, size_t s, const uint32_t *wl,
		const uint32_t *wh)
{
	if (wl && assign_dp_band(d, s, wl, wh) == 0)
		return 0;
	return assign_dp_band(d, s, NULL, NULL);
}

/* Every start strictly between s1 and s2, whose paths are known. */
static int
assign_dp_split(struct assign_dp *d, size_t s1, size_t s2)
{
	if (s2 - s1 < 2)
		return 0;
	size_t s = s1 + (s2 - s1) / 2, stride = d->na + 1;
	/* Moving the start by one costs at most 2 occ: B's point at the old
	 * start leaves, unmatched, and comes back unmatched at the far end,
	 * and its partner in A, if it had one, is left unmatched too.  So a
	 * start between s1 and s2 costs at least the bottom of the V that
	 * pc[s1] and pc[s2] span, (pc[s1] + pc[s2]) / 2 - occ (s2 - s1): free
	 * to test, and on real pairs it skips two thirds of the starts
	 * (README, "Speed").  Summing each row's cheapest entry over
	 * the strip gave a bound no tighter at the price of a sweep. */
	double v = 0.5 * (d->pc[s1] + d->pc[s2]) - (double)d->offs[0] * (double)(s2 - s1);
	if (d->prune && v >= d->best) {
		d->pruned += s2 - s1 - 1;
		return 0;
	}
	const uint32_t *wl = d->lo + s1 * stride, *wh = d->hi + s2 * stride;
	if (assign_dp_start(d, s, wl, wh))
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
	if (assign_dp_reserve(ws, na, nb))
		return GSC_ENOMEM;
	const size_t w = 2 * nb + 1, stride = na + 1;
	float *cd = ws->cd.p, cmin = 0;
	for (size_t i = 0; i < na; i++) {
		const float *ci = C + i * nb;
		float *r = cd + i * w;
		r[0] = 0; /* never used: the row before is unreachable there */
		for (size_t j = 0; j < nb; j++) {
			float v = ci[reverse ? nb - 1 - j : j];
			r[1 + j] = v;
			r[1 + nb + j] = v;
			cmin = v < cmin ? v : cmin;
		}
	}
	float *rows = ws->rows.p;
	ws->dp_cells = ws->dp_pruned = 0;
	struct assign_dp d = {
		.na = na, .nb = nb, .w = w, .cd = cd,
		.dir = ws->dir.p, .pv = rows, .cv = rows + w + 1 + ASSIGN_SLACK,
		.lo = ws->lo.p, .hi = ws->hi.p, .pc = ws->pc.p,
	};
	/* A negative cost or occlusion voids the bound: no start is skipped. */
	d.prune = cmin >= 0 && occlusion >= 0;
	/* Multiples by repeated addition, as the row sums them. */
	d.offs[0] = occlusion;
	for (int l = 1; l < 8; l++)
		d.offs[l] = d.offs[l - 1] + occlusion;
	if (naive) {
		for (size_t s = 0; s < nb; s++)
			if (assign_dp_start(&d, s, NULL, NULL))
				return GSC_ERANGE;
	} else {
		if (assign_dp_start(&d, 0, NULL, NULL))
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
