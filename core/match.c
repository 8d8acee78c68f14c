/* match.c: point correspondence and shape dissimilarity, sections 3 and 3.2
 * of Jain and Zhang.
 *
 * A_S(i, j) is the distance between descriptor i of shape A and j of shape B:
 * DisSim of section 3 (squared Euclidean) for the curvature descriptors,
 * chi-squared for shape-context histograms.  Best match: every point of A
 * takes the point of B with the smallest A_S.  Anchor-guided match (section
 * 3.2): the first anchor pair is the minimum of A_S; the second is the
 * minimum of A_S - penalty * (d1(P) + d1(Q)) / 2, which keeps it away from
 * the first; then DisSim = A_S + c1 A_SD1 + c2 A_SD2 with
 * A_SDk(P, Q) = (dk(P) - dk(Q))^2 and dk the geodesic distance to anchor k.
 * The shape dissimilarity is the sum of DisSim over the matched pairs
 * (section 4), one way or the mean of both ways.
 *
 * gsc+sc (beyond the paper) sums the geodesic, shape-context and
 * local-thickness distances, each over its mean on the pair (match_fill).
 * Its cost is then multiplied by 1 + w g, g the Euclidean distance of the
 * two shapes' spectra (gsc_desc_spectrum: the low harmonics along the
 * contour of every shape-context bin, a global summary) and w the
 * spectrum weight: a sum over the points weighs a long thin handle by its
 * many points and the end that tells a hammer from a bone or a key by its
 * few, where the spectrum sees the whole shape at once.  The factor does
 * not change the correspondence, only the cost; a bound on the cost is a
 * bound of bound / (1 + w g) on the sum (README, "Choices": at the
 * default w = 0.25 Kimia-216 2299 -> 2308, Kimia-99 974 either way, the
 * articulated set 160 of 160; w = 1 reaches 2320 but costs articulated
 * and deformed sets).
 *
 * Units the paper leaves open: geodesic distances are fractions of each
 * shape's perimeter (in [0, 1/2]), which makes them scale-free; c1, c2 and
 * the penalty multiply the mean entry of A_S of the pair, so that they do
 * not depend on the descriptor's scale (the values are measured, README
 * "Choices").
 *
 * Speed: B is transposed into the workspace so that the distance loops run
 * over B's points, contiguous float32, and vectorise without horizontal
 * sums; a pair at n = 100 touches 40 kB and allocates nothing once the
 * workspace has grown. */
#include <assert.h>
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "assign-priv.h"
#include "transpose16.h"
#include "gsc-match.h"

struct gsc_match_ws {
	float *A;       /* na x nb */
	float *A2;      /* na x nb + na + nb, the second distance of a mixed
			 * metric and the norms of its rows */
	float *bt;      /* dim rows of MATCH_BS(nb): B transposed (mirrored when
			 * asked) */
	float *row;     /* scratch, one row */
	float *colmin;  /* nb */
	uint32_t *colarg; /* nb */
	uint32_t *to;   /* na, the solvers' matching when the caller wants none */
	struct assign_ws *as;
	float *da, *db; /* 2 x na, 2 x nb: distances to the anchors */
	uint8_t *occ;   /* borrowed for one gsc_match_occluded call, or NULL */
	float *spec;    /* 2 spectra of the pair when a descriptor has none */
	size_t capto, capA, capA2, capbt, caprow, capcol, capcarg, capda, capdb, capspec;
};

void
gsc_match_opts_init(struct gsc_match_opts *o)
{
	memset(o, 0, sizeof *o);
	o->matching = GSC_MATCHING_DP;
	o->anchors = 2;
	o->c1 = 4;
	o->c2 = 4;
	o->penalty = 1;
	o->symmetric = 0;
	o->mirror = 0;
	o->cost = GSC_COST_DESC;
	o->sc_weight = 1;
	/* Each local-thickness channel (gsc+sc with thickness, desc.c) at a
	 * quarter of the geodesic one's weight, the pair at half: README,
	 * "Choices" (at 0.5 each the plain Kimia-216 gains 5 more, but the
	 * re-ranked Kimia-99 falls from 990 to 986). */
	o->thick_weight = 0.25;
	o->occlusion = 0.4;
	/* The spectrum's factor at a quarter (README, "Choices": w = 0.25 /
	 * 0.5 / 1 on the plain Kimia-216 2308 / 2315 / 2320, Kimia-99 974 /
	 * 973 / 974; past 0.25 the generated articulated sets and the
	 * deformed Kimia-99 lose: 20 poses 3026 / 3019 / 3015 of 3040, 3025
	 * without; deformed Kimia-99 4065 / 4060 / 4041, 4066 without). */
	o->spectrum_weight = 0.25;
}

void
gsc_match_opts_paper(struct gsc_match_opts *o)
{
	gsc_match_opts_init(o);
	o->matching = GSC_MATCHING_ANCHOR;
	o->c1 = 1;
	o->c2 = 1;
	o->penalty = 1;
	o->symmetric = 0;
	o->mirror = 0;
	o->cost = GSC_COST_DISSIM;
	o->spectrum_weight = 0;
}

size_t
gsc_match_opts_format(const struct gsc_match_opts *o, char *buf, size_t cap)
{
	static const char *const m[] = {"best", "anchor", "hungarian", "dp"};
	int len = snprintf(buf, cap,
			   "matching=%s anchors=%u c1=%.17g c2=%.17g penalty=%.17g symmetric=%d "
			   "mirror=%d cost=%s occlusion=%.17g sc_weight=%.17g thick_weight=%.17g "
			   "spectrum_weight=%.17g",
			   o->matching <= GSC_MATCHING_DP ? m[o->matching] : "?", o->anchors,
			   o->c1, o->c2, o->penalty, o->symmetric ? 1 : 0, o->mirror ? 1 : 0,
			   o->cost == GSC_COST_DESC ? "desc" : "dissim", o->occlusion,
			   o->sc_weight, o->thick_weight, o->spectrum_weight);
	return len < 0 ? 0 : (size_t)len;
}

int
gsc_match_opts_check(const struct gsc_match_opts *o, struct gsc_err *err)
{
	if (o->matching > GSC_MATCHING_DP)
		return gsc_err_set(err, GSC_ERANGE, "unknown matching %d",
				   (int)o->matching);
	if (o->anchors > 2)
		return gsc_err_set(err, GSC_ERANGE,
				   "anchors = %u out of range (0, 1 or 2)", o->anchors);
	if (o->cost > GSC_COST_DESC)
		return gsc_err_set(err, GSC_ERANGE, "unknown cost %d", (int)o->cost);
	const struct {
		const char *name;
		double v, max;
	} r[] = {
		{"c1", o->c1, GSC_MATCH_MAX_WEIGHT},
		{"c2", o->c2, GSC_MATCH_MAX_WEIGHT},
		{"penalty", o->penalty, GSC_MATCH_MAX_WEIGHT},
		{"occlusion", o->occlusion, GSC_MATCH_MAX_OCCLUSION},
		{"sc-weight", o->sc_weight, GSC_MATCH_MAX_SC_WEIGHT},
		{"thickness-weight", o->thick_weight, GSC_MATCH_MAX_SC_WEIGHT},
		{"spectrum-weight", o->spectrum_weight, GSC_MATCH_MAX_SC_WEIGHT},
	};
	for (size_t k = 0; k < sizeof r / sizeof r[0]; k++)
		if (!(r[k].v >= 0 && r[k].v <= r[k].max))
			return gsc_err_set(err, GSC_ERANGE,
					   "%s = %g out of range [0, %g]", r[k].name,
					   r[k].v, r[k].max);
	return 0;
}

struct gsc_match_ws *
gsc_match_ws_new(void)
{
	struct gsc_match_ws *ws = calloc(1, sizeof *ws);
	if (ws && !(ws->as = assign_ws_new())) {
		free(ws);
		return NULL;
	}
	return ws;
}

void
gsc_match_ws_free(struct gsc_match_ws *ws)
{
	if (!ws)
		return;
	free(ws->A);
	free(ws->A2);
	free(ws->bt);
	free(ws->row);
	free(ws->colmin);
	free(ws->colarg);
	free(ws->to);
	assign_ws_free(ws->as);
	free(ws->da);
	free(ws->db);
	free(ws->spec);
	free(ws);
}

/* Grows *p to hold need elements of size elem; keeps the contents. */
static int
match_grow(void *pp, size_t *cap, size_t need, size_t elem)
{
	void **p = pp;
	if (need <= *cap)
		return 0;
	void *np = realloc(*p, need * elem);
	if (!np)
		return -1;
	*p = np;
	*cap = need;
	return 0;
}

/* The row stride of B transposed: whole 64-byte lines, so that the
 * kernels' 16-float loads of a row never straddle two (they did at nb =
 * 100, a row starting 400 bytes after the one before). */
#define MATCH_BS(nb) (((nb) + 15) & ~(size_t)15)

/* dim rows of MATCH_BS(nb) floats on a 64-byte boundary; NULL on overflow
 * or failure.  Free with free(). */
static float *
match_alloc_bt(size_t nb, size_t dim)
{
	size_t bs = MATCH_BS(nb);
	void *p = NULL;
	if (bs < nb || (dim && bs > SIZE_MAX / sizeof(float) / dim) ||
	    posix_memalign(&p, 64, (dim && bs ? dim * bs : 1) * sizeof(float)))
		return NULL;
	return p;
}

/* ws->bt for nb x dim (contents not kept). */
static int
match_grow_bt(struct gsc_match_ws *ws, size_t nb, size_t dim)
{
	size_t need = dim * MATCH_BS(nb);
	if (need <= ws->capbt)
		return 0;
	float *p = match_alloc_bt(nb, dim);
	if (!p)
		return -1;
	free(ws->bt);
	ws->bt = p;
	ws->capbt = need;
	return 0;
}

static int
match_reserve(struct gsc_match_ws *ws, size_t na, size_t nb, size_t dim,
	      int mixed)
{
	size_t n = na > nb ? na : nb;
	if (match_grow(&ws->A, &ws->capA, na * nb, sizeof(float)) ||
	    (mixed && match_grow(&ws->A2, &ws->capA2, na * nb + na + nb, sizeof(float))) ||
	    match_grow_bt(ws, nb, dim) ||
	    match_grow(&ws->row, &ws->caprow, n > dim ? n : dim, sizeof(float)) ||
	    match_grow(&ws->colmin, &ws->capcol, nb, sizeof(float)) ||
	    match_grow(&ws->colarg, &ws->capcarg, nb, sizeof(uint32_t)) ||
	    match_grow(&ws->to, &ws->capto, na, sizeof(uint32_t)) ||
	    match_grow(&ws->da, &ws->capda, 2 * na, sizeof(float)) ||
	    match_grow(&ws->db, &ws->capdb, 2 * nb, sizeof(float)))
		return -1;
	return 0;
}

#if defined(__GNUC__) && defined(__x86_64__) && !defined(__clang__)
#define MATCH_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define MATCH_CLONES
#endif
/* The dot-product kernel gains most from fused multiply-adds, which the
 * avx2 target alone does not enable. */
#if defined(__GNUC__) && defined(__x86_64__) && !defined(__clang__)
#define DOT_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define DOT_CLONES
#endif

#define DOT_J 16
typedef float match_v8 __attribute__((vector_size(32)));
typedef float match_v16 __attribute__((vector_size(64)));

/* The tiled kernels, an AVX-512 copy and one for AVX2 and the rest
 * (match-tiles.h), picked at run time. */
#if defined(__GNUC__) && defined(__x86_64__) && !defined(__clang__)
#define MT_ROWS 8
#define MT_COLS 16
#define MT_VEC match_v16
#define MT_ATTR __attribute__((target("arch=x86-64-v4")))
#define MT_FN(f) f##_v4
#include "match-tiles.h"
#define MATCH_HAVE_V4 1
#endif
#define MT_ROWS 8
#define MT_COLS 8
#define MT_VEC match_v8
#define MT_ATTR DOT_CLONES
#define MT_FN(f) f##_v3
#include "match-tiles.h"

static int
match_v4(void)
{
#ifdef MATCH_HAVE_V4
	return assign_cpu_v4();
#else
	return 0;
#endif
}

static void
match_l2(const float *restrict a, size_t na, size_t stride, size_t k0, size_t dim,
	 const float *restrict bt, size_t nb, size_t bs, float *restrict A)
{
#ifdef MATCH_HAVE_V4
	if (match_v4()) {
		match_l2_v4(a, na, stride, k0, dim, bt, nb, bs, A);
		return;
	}
#endif
	match_l2_v3(a, na, stride, k0, dim, bt, nb, bs, A);
}

static void
match_l2_dot(const float *restrict a, size_t na, size_t stride, size_t k0, size_t dim,
	     const float *restrict bt, size_t nb, size_t bs, float *restrict A,
	     float *restrict norm_a, float *restrict norm_b)
{
#ifdef MATCH_HAVE_V4
	if (match_v4()) {
		match_l2_dot_v4(a, na, stride, k0, dim, bt, nb, bs, A, norm_a, norm_b);
		return;
	}
#endif
	match_l2_dot_v3(a, na, stride, k0, dim, bt, nb, bs, A, norm_a, norm_b);
}

/* A[i][j] = 1/2 sum_k (g - h)^2 / (g + h) over k in [k0, dim), histograms
 * summing to 1. */
MATCH_CLONES static void
match_chi2(const float *restrict a, size_t na, size_t stride, size_t k0,
	   size_t dim, const float *restrict bt, size_t nb, size_t bs, float *restrict A)
{
	for (size_t i = 0; i < na; i++) {
		float *restrict r = A + i * nb;
		const float *ai = a + i * stride;
		for (size_t j = 0; j < nb; j++)
			r[j] = 0;
		for (size_t k = k0; k < dim; k++) {
			const float av = ai[k], *restrict bk = bt + k * bs;
			for (size_t j = 0; j < nb; j++) {
				float d = av - bk[j], s = av + bk[j];
				/* Empty bins on both sides add nothing. */
				r[j] += 0.5f * d * d / (s + 1e-9f);
			}
		}
	}
}

#ifdef MATCH_HAVE_V4
/* B's rows as columns in blocks of 16 rows by 16 dimensions, each
 * transposed in registers (transpose16.h); the dimensions and rows past
 * the last whole block one at a time.  The same floats, moved: 2.5 us a
 * pair had gone to a scattered store an entry. */
__attribute__((target("arch=x86-64-v4"))) static void
match_transpose_v4(const struct gsc_desc *b, float *bt)
{
	size_t nb = b->n, dim = b->dim, bs = MATCH_BS(nb);
	size_t jw = nb / 16 * 16, kw = dim / 16 * 16;
	for (size_t j0 = 0; j0 < jw; j0 += 16) {
		for (size_t k0 = 0; k0 < kw; k0 += 16) {
			tr_v16 x[16];
			for (size_t r = 0; r < 16; r++)
				memcpy(&x[r], b->v + (j0 + r) * dim + k0, sizeof x[r]);
			TR_TRANSPOSE16(x);
			for (size_t t = 0; t < 16; t++)
				memcpy(bt + (k0 + t) * bs + j0, &x[t], sizeof x[t]);
		}
		for (size_t j = j0; j < j0 + 16; j++)
			for (size_t k = kw; k < dim; k++)
				bt[k * bs + j] = b->v[j * dim + k];
	}
	for (size_t j = jw; j < nb; j++)
		for (size_t k = 0; k < dim; k++)
			bt[k * bs + j] = b->v[j * dim + k];
}
#endif

static void
match_transpose(const struct gsc_desc *b, int mirror, float *bt, float *tmp)
{
#ifdef MATCH_HAVE_V4
	if (!mirror && match_v4()) {
		match_transpose_v4(b, bt);
		return;
	}
#endif
	size_t nb = b->n, dim = b->dim, bs = MATCH_BS(nb);
	for (size_t j = 0; j < nb; j++) {
		const float *src = b->v + j * dim;
		if (mirror) {
			gsc_desc_mirror_row(b, src, tmp);
			src = tmp;
		}
		for (size_t k = 0; k < dim; k++)
			bt[k * bs + j] = src[k];
	}
}

static int
match_check(const struct gsc_desc *a, const struct gsc_desc *b,
	    struct gsc_err *err)
{
	/* The same layout too: split, thickness and form say where each part
	 * of a row is (two descriptors of one width may differ in them). */
	if (a->kind != b->kind || a->dim != b->dim || a->metric != b->metric ||
	    a->split != b->split || a->thick != b->thick || a->form != b->form)
		return gsc_err_set(err, GSC_EINVAL,
				   "descriptors differ (kind %d/%d, dimension %zu/%zu, split "
				   "%zu/%zu, thickness %zu/%zu, form %d/%d)",
				   (int)a->kind, (int)b->kind, a->dim, b->dim, a->split, b->split,
				   a->thick, b->thick, (int)a->form, (int)b->form);
	if (a->n == 0 || b->n == 0)
		return gsc_err_set(err, GSC_EINVAL, "empty descriptor");
	/* The mirror and the mixed metric index rows by these fields. */
	int rc = gsc_desc_check(a, err);
	return rc ? rc : gsc_desc_check(b, err);
}

MATCH_CLONES static double
match_sum(const float *restrict A, size_t n)
{
	float s = 0;
	double tot = 0;
	for (size_t i = 0; i < n; i += 4096) {
		size_t e = i + 4096 < n ? i + 4096 : n;
		s = 0;
#pragma omp simd reduction(+ : s)
		for (size_t k = i; k < e; k++)
			s += A[k];
		tot += s;
	}
	return tot;
}

/* Adds the two thickness channels' distances to A, each over its mean on
 * the pair, which is O(n): mean (x - y)^2 = mean x^2 - 2 mean x mean y +
 * mean y^2; then one pass over A. */
MATCH_CLONES static void
match_thick(const struct gsc_desc *a, const struct gsc_desc *b, const float *bt,
	    float *restrict A, float wt)
{
	size_t na = a->n, nb = b->n, bs = MATCH_BS(nb), g = a->split - a->thick;
	assert(a->thick == 2);
	float f[2];
	for (size_t c = 0; c < 2; c++) {
		double sa = 0, sa2 = 0, sb = 0, sb2 = 0;
		for (size_t i = 0; i < na; i++) {
			double x = a->v[i * a->dim + g + c];
			sa += x;
			sa2 += x * x;
		}
		for (size_t j = 0; j < nb; j++) {
			double y = bt[(g + c) * bs + j];
			sb += y;
			sb2 += y * y;
		}
		sa /= (double)na, sa2 /= (double)na, sb /= (double)nb, sb2 /= (double)nb;
		double m = sa2 - 2 * sa * sb + sb2;
		f[c] = m > 1e-12 ? (float)(wt / m) : wt;
	}
	const float *restrict x = bt + g * bs, *restrict u = bt + (g + 1) * bs;
	for (size_t i = 0; i < na; i++) {
		float *restrict r = A + i * nb;
		float xa = a->v[i * a->dim + g], ua = a->v[i * a->dim + g + 1];
#pragma omp simd
		for (size_t j = 0; j < nb; j++) {
			float d = xa - x[j], e = ua - u[j];
			r[j] += f[0] * d * d + f[1] * e * e;
		}
	}
}

/* A_S of the pair.  The mixed metric (gsc+sc) weighs the two distances by
 * the inverse of their means over the pair, so that neither dominates by
 * its units: A = A_gsc / mean(A_gsc) + w A_sc / mean(A_sc), A_sc the
 * (squared) Hellinger distance of the shape contexts (stored square-rooted,
 * sc.c); with thickness channels (desc.c), each adds wt A_k / mean(A_k),
 * A_k the squared difference of channel k.  A2 is scratch of na x nb + na
 * + nb floats. */
static void
match_fill(const struct gsc_desc *a, const struct gsc_desc *b, const float *bt,
	   float *A, float *A2, float w, float wt)
{
	size_t na = a->n, nb = b->n, nn = na * nb, bs = MATCH_BS(nb);
	if (a->metric == GSC_METRIC_CHI2) {
		match_chi2(a->v, na, a->dim, 0, a->dim, bt, nb, bs, A);
	} else if (a->metric == GSC_METRIC_L2) {
		match_l2(a->v, na, a->dim, 0, a->dim, bt, nb, bs, A);
	} else {
		size_t g = a->split - a->thick;
		match_l2(a->v, na, a->dim, 0, g, bt, nb, bs, A);
		match_l2_dot(a->v, na, a->dim, a->split, a->dim, bt, nb, bs, A2, A2 + nn,
			     A2 + nn + na);
		double m1 = match_sum(A, nn) / (double)nn, m2 = match_sum(A2, nn) / (double)nn;
		float f1 = m1 > 0 ? (float)(1 / m1) : 1, f2 = m2 > 0 ? (float)(w / m2) : w;
		for (size_t k = 0; k < nn; k++)
			A[k] = f1 * A[k] + f2 * A2[k];
		if (a->thick)
			match_thick(a, b, bt, A, wt);
	}
}

int
gsc_match_dissim(const struct gsc_desc *a, const struct gsc_desc *b,
		 float *out, struct gsc_err *err)
{
	int rc = match_check(a, b, err);
	if (rc)
		return rc;
	struct gsc_match_opts o;
	gsc_match_opts_init(&o);
	float *bt = match_alloc_bt(b->n, b->dim);
	float *A2 = a->metric == GSC_METRIC_MIXED ? malloc((a->n * b->n + a->n + b->n) * sizeof *A2) : NULL;
	if (!bt || (a->metric == GSC_METRIC_MIXED && !A2)) {
		free(bt);
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	}
	match_transpose(b, 0, bt, NULL);
	match_fill(a, b, bt, out, A2, (float)o.sc_weight, (float)o.thick_weight);
	free(bt);
	free(A2);
	return 0;
}

/* Geodesic distance, as a fraction of the perimeter, of every point from the
 * point at arc position s0. */
static void
match_geodesic(const float *s, size_t n, float s0, float *d)
{
	for (size_t i = 0; i < n; i++) {
		float x = fabsf(s[i] - s0);
		d[i] = x > 0.5f ? 1.0f - x : x;
	}
}

/* Mean and position of the minimum of the n entries of A: two vectorised
 * reductions a row, then a scan for the first entry equal to the minimum
 * in the first row that holds it. */
MATCH_CLONES static void
match_stats(const float *restrict A, size_t n, size_t nb, float *mean,
	    size_t *at)
{
	double tot = 0;
	float best = FLT_MAX;
	size_t row = 0;
	/* Row-wise float sums keep the reduction vectorised; their double
	 * total keeps the mean exact enough for any n. */
	for (size_t i = 0; i < n; i += nb) {
		float rs = 0, rm = FLT_MAX;
		size_t e = i + nb < n ? i + nb : n;
#pragma omp simd reduction(+ : rs) reduction(min : rm)
		for (size_t k = i; k < e; k++) {
			rs += A[k];
			rm = A[k] < rm ? A[k] : rm;
		}
		tot += rs;
		if (rm < best) {
			best = rm;
			row = i;
		}
	}
	size_t k = row;
	while (k < n && A[k] != best)
		k++;
	*mean = (float)(tot / (double)n);
	*at = k < n ? k : 0;
}

/* Anchor terms c1 (da1 - db1)^2 + c2 (da2 - db2)^2 of pair (i, j). */
static inline float
match_terms(const float *da, const float *db, size_t na, size_t nb, size_t i,
	    size_t j, float c1, float c2, unsigned nanch)
{
	float t = 0;
	if (nanch >= 1) {
		float e1 = da[i] - db[j];
		t += c1 * e1 * e1;
	}
	if (nanch >= 2) {
		float e2 = da[na + i] - db[nb + j];
		t += c2 * e2 * e2;
	}
	return t;
}

/* The least of the n >= 1 entries of r and the first place it is at: by
 * lanes, each keeping its least entry and where (the first, on ties), over
 * 8-float blocks (the last one overlapping the one before), then the
 * lanes' least value at its smallest place. */
typedef int match_i8 __attribute__((vector_size(32)));
#define MATCH_SEL(m, a, b) (((a) & (m)) | ((b) & ~(m)))

/* The value of entry j of a DisSim row: r[j] plus the anchor terms of
 * section 3.2 against the distances x1, x2 of A's point to its anchors
 * (match_terms; the same expression as match_add_terms), over 8 lanes. */
#define MATCH_DISSIM(v, r, j, db, nb, x1, x2, c1, c2, nanch)                 \
	do {                                                                   \
		memcpy(&(v), (r) + (j), sizeof(v));                            \
		if ((nanch) >= 1) {                                            \
			match_v8 e1_, e2_;                                     \
			memcpy(&e1_, (db) + (j), sizeof e1_);                  \
			e1_ = (x1) - e1_;                                      \
			if ((nanch) >= 2) {                                    \
				memcpy(&e2_, (db) + (nb) + (j), sizeof e2_);   \
				e2_ = (x2) - e2_;                              \
				(v) += (c1) * e1_ * e1_ + (c2) * e2_ * e2_;    \
			} else {                                               \
				(v) += (c1) * e1_ * e1_;                       \
			}                                                      \
		}                                                              \
	} while (0)

/* The least DisSim of row i of A (r, n >= 1 entries, with the anchor
 * terms of A's point i: match_terms, nanch = 0 for r alone) and the first
 * place it is at, without storing the row. */
MATCH_CLONES static size_t
match_argmin(const float *restrict r, size_t n, const float *restrict da, size_t na,
	     size_t i, const float *restrict db, float c1, float c2, unsigned nanch,
	     float *out)
{
	if (n < 8) {
		size_t jm = 0;
		float m = FLT_MAX;
		for (size_t j = 0; j < n; j++) {
			float v = r[j] + match_terms(da, db, na, n, i, j, c1, c2, nanch);
			if (v < m) {
				m = v;
				jm = j;
			}
		}
		*out = m;
		return jm;
	}
	const float x1 = nanch >= 1 ? da[i] : 0, x2 = nanch >= 2 ? da[na + i] : 0;
	match_v8 mv, v;
	match_i8 jv = {0, 1, 2, 3, 4, 5, 6, 7}, iv = jv;
	MATCH_DISSIM(mv, r, 0, db, n, x1, x2, c1, c2, nanch);
	for (size_t j = 8; j < n; j += 8) {
		size_t j0 = j + 8 <= n ? j : n - 8;
		MATCH_DISSIM(v, r, j0, db, n, x1, x2, c1, c2, nanch);
		match_i8 at = jv + (int)j0, lt = v < mv;
		mv = (match_v8)MATCH_SEL(lt, (match_i8)v, (match_i8)mv);
		iv = MATCH_SEL(lt, at, iv);
	}
	/* Without branches (the lane that wins is unpredictable): the least
	 * value into every lane by a tree of shuffles, then likewise the least
	 * place among the lanes that hold it. */
	match_v8 t = mv, u;
	u = __builtin_shufflevector(t, t, 4, 5, 6, 7, 0, 1, 2, 3);
	t = (match_v8)MATCH_SEL(u < t, (match_i8)u, (match_i8)t);
	u = __builtin_shufflevector(t, t, 2, 3, 0, 1, 6, 7, 4, 5);
	t = (match_v8)MATCH_SEL(u < t, (match_i8)u, (match_i8)t);
	u = __builtin_shufflevector(t, t, 1, 0, 3, 2, 5, 4, 7, 6);
	t = (match_v8)MATCH_SEL(u < t, (match_i8)u, (match_i8)t);
	match_i8 big = {INT32_MAX, INT32_MAX, INT32_MAX, INT32_MAX,
			INT32_MAX, INT32_MAX, INT32_MAX, INT32_MAX};
	match_i8 c = MATCH_SEL(mv == t, iv, big), w;
	w = __builtin_shufflevector(c, c, 4, 5, 6, 7, 0, 1, 2, 3);
	c = MATCH_SEL(w < c, w, c);
	w = __builtin_shufflevector(c, c, 2, 3, 0, 1, 6, 7, 4, 5);
	c = MATCH_SEL(w < c, w, c);
	w = __builtin_shufflevector(c, c, 1, 0, 3, 2, 5, 4, 7, 6);
	c = MATCH_SEL(w < c, w, c);
	float m = t[0];
	size_t jm = (size_t)c[0];
	/* NaN entries (damaged descriptors; the caller fails on them) can
	 * leave no lane at the minimum: still a place inside the row. */
	if (jm >= n)
		jm = 0;
	*out = m;
	return jm;
}

/* Second-anchor search: argmin of A - pen (da + db) / 2. */
MATCH_CLONES static void
match_anchor2(const float *restrict A, size_t na, size_t nb,
	      const float *restrict da, const float *restrict db, float pen,
	      float *restrict row, size_t *ai, size_t *bj)
{
	float best = FLT_MAX;
	size_t bi = 0, bjj = 0;
	for (size_t i = 0; i < na; i++) {
		const float *r = A + i * nb;
		float base = 0.5f * pen * da[i], m = FLT_MAX;
#pragma omp simd reduction(min : m)
		for (size_t j = 0; j < nb; j++) {
			row[j] = r[j] - base - 0.5f * pen * db[j];
			m = row[j] < m ? row[j] : m;
		}
		if (m < best) {
			best = m;
			bi = i;
			for (size_t j = 0; j < nb; j++)
				if (row[j] == m) {
					bjj = j;
					break;
				}
		}
	}
	*ai = bi;
	*bj = bjj;
}


/* DisSim = A + c1 (da1 - db1)^2 + c2 (da2 - db2)^2, in place; every point
 * of A takes its row minimum.  Returns the sum of the matched DisSim, or of
 * the matched A_S alone if desc_only; fills colsum (if not NULL) with the
 * same sum over B's points matched by column, and to (if not NULL) with
 * the row argmins. */
MATCH_CLONES static double
match_final(float *restrict A, size_t na, size_t nb, const float *restrict da,
	    const float *restrict db, float c1, float c2, unsigned nanch,
	    int desc_only, float *restrict colmin, uint32_t *restrict colarg,
	    double *colsum, uint32_t *restrict to)
{
	double sum = 0;
	if (colmin)
		for (size_t j = 0; j < nb; j++)
			colmin[j] = FLT_MAX;
	if (!colmin) {
		/* Rows are not needed after: each row's minimum straight from
		 * A and the terms, nothing stored. */
		for (size_t i = 0; i < na; i++) {
			float m;
			size_t jm = match_argmin(A + i * nb, nb, da, na, i, db, c1, c2, nanch, &m);
			if (to)
				to[i] = (uint32_t)jm;
			if (desc_only)
				m -= match_terms(da, db, na, nb, i, jm, c1, c2, nanch);
			sum += m;
		}
		return sum;
	}
	for (size_t i = 0; i < na; i++) {
		float *restrict r = A + i * nb;
		if (nanch >= 1) {
			const float x1 = da[i], x2 = da[na + i];
			const float *db1 = db, *db2 = db + nb;
			if (nanch >= 2)
				for (size_t j = 0; j < nb; j++) {
					float e1 = x1 - db1[j], e2 = x2 - db2[j];
					r[j] += c1 * e1 * e1 + c2 * e2 * e2;
				}
			else
				for (size_t j = 0; j < nb; j++) {
					float e1 = x1 - db1[j];
					r[j] += c1 * e1 * e1;
				}
		}
		float m;
		size_t jm = 0;
		if (to || desc_only) {
			jm = match_argmin(r, nb, NULL, na, i, NULL, 0, 0, 0, &m);
		} else {
			m = FLT_MAX;
#pragma omp simd reduction(min : m)
			for (size_t j = 0; j < nb; j++)
				m = r[j] < m ? r[j] : m;
		}
		if (colmin) {
			if (colarg) {
				for (size_t j = 0; j < nb; j++)
					if (r[j] < colmin[j]) {
						colmin[j] = r[j];
						colarg[j] = (uint32_t)i;
					}
			} else {
				for (size_t j = 0; j < nb; j++)
					colmin[j] = r[j] < colmin[j] ? r[j] : colmin[j];
			}
		}
		if (to)
			to[i] = (uint32_t)jm;
		if (desc_only)
			m -= match_terms(da, db, na, nb, i, jm, c1, c2, nanch);
		sum += m;
	}
	if (colsum && colmin) {
		double cs = 0;
		for (size_t j = 0; j < nb; j++) {
			float v = colmin[j];
			if (desc_only)
				v -= match_terms(da, db, na, nb, colarg[j], j, c1,
						 c2, nanch);
			cs += v;
		}
		*colsum = cs;
	}
	return sum;
}

/* Adds the anchor terms to A in place (the DisSim of section 3.2), for the
 * one-to-one and order-preserving solvers. */
MATCH_CLONES static void
match_add_terms(float *restrict A, size_t na, size_t nb, const float *restrict da,
		const float *restrict db, float c1, float c2, unsigned nanch)
{
	for (size_t i = 0; i < na && nanch; i++) {
		float *restrict r = A + i * nb;
		const float x1 = da[i], x2 = nanch >= 2 ? da[na + i] : 0;
		const float *db1 = db, *db2 = db + nb;
		for (size_t j = 0; j < nb; j++) {
			float e1 = x1 - db1[j], e2 = nanch >= 2 ? x2 - db2[j] : 0;
			r[j] += c1 * e1 * e1 + c2 * e2 * e2;
		}
	}
}

/* Gives every point the order-preserving matcher left unmatched a partner:
 * along B, between the partners of its matched neighbours on A, in
 * proportion to its place in the gap (B runs backwards if mirrored).  The
 * cost is not changed: this is for the correspondence only.  Returns how
 * many points were filled. */
static size_t
match_fill_gaps(uint32_t *to, size_t na, size_t nb, int mirrored)
{
	size_t first = na, filled = 0;
	for (size_t i = 0; i < na; i++)
		if (to[i] != GSC_MATCH_NONE) {
			first = i;
			break;
		}
	if (first == na)
		return 0;
	size_t i = first;
	do {
		/* Next matched point after i, cyclically. */
		size_t k = (i + 1) % na, gap = 0;
		while (to[k] == GSC_MATCH_NONE) {
			k = (k + 1) % na;
			gap++;
		}
		if (gap) {
			long span = mirrored ? (long)to[i] - (long)to[k]
					     : (long)to[k] - (long)to[i];
			span = ((span % (long)nb) + (long)nb) % (long)nb;
			for (size_t g = 1; g <= gap; g++) {
				long step = span * (long)g / (long)(gap + 1);
				long j = mirrored ? (long)to[i] - step : (long)to[i] + step;
				j = ((j % (long)nb) + (long)nb) % (long)nb;
				to[(i + g) % na] = (uint32_t)j;
				filled++;
			}
		}
		i = k;
	} while (i != first);
	return filled;
}

/* One orientation of B (mirrored: B's rows are its mirror image, so its
 * order runs backwards): fills A, runs the matcher, returns the cost. */
static int
match_pass(struct gsc_match_ws *ws, const struct gsc_desc *a,
	   const struct gsc_desc *b, const struct gsc_match_opts *o,
	   int mirrored, double bound, uint32_t *to,
	   struct gsc_match_info *info, double *out)
{
	size_t na = a->n, nb = b->n;
	float *A = ws->A;
	match_fill(a, b, ws->bt, A, ws->A2, (float)o->sc_weight, (float)o->thick_weight);
	/* The proximity heuristic belongs to the best-match family; the
	 * one-to-one and order-preserving solvers work on A_S itself. */
	unsigned nanch = o->matching == GSC_MATCHING_ANCHOR ? o->anchors : 0;
	int solver = o->matching == GSC_MATCHING_HUNGARIAN || o->matching == GSC_MATCHING_DP;
	float c1 = 0, c2 = 0, mean = 0;
	size_t ai[2] = {0, 0}, bj[2] = {0, 0};
	if (nanch || solver) {
		size_t at;
		match_stats(A, na * nb, nb, &mean, &at);
		/* Entries are >= 0: a finite mean means every entry is
		 * finite, which the solvers and the weights below need. */
		if (!isfinite(mean))
			return GSC_ERANGE;
		ai[0] = at / nb;
		bj[0] = at % nb;
	}
	if (nanch) {
		match_geodesic(a->s, na, a->s[ai[0]], ws->da);
		match_geodesic(b->s, nb, b->s[bj[0]], ws->db);
		c1 = (float)o->c1 * mean;
		if (nanch >= 2) {
			match_anchor2(A, na, nb, ws->da, ws->db,
				      (float)o->penalty * mean, ws->row, &ai[1],
				      &bj[1]);
			match_geodesic(a->s, na, a->s[ai[1]], ws->da + na);
			match_geodesic(b->s, nb, b->s[bj[1]], ws->db + nb);
			c2 = (float)o->c2 * mean;
		}
	}
	int desc_only = o->cost == GSC_COST_DESC && nanch;
	double cost;
	if (solver) {
		/* One-to-one (Hungarian) or order-preserving (cyclic DP) on
		 * the DisSim matrix; the cost charged is the matched A_S (or
		 * DisSim) plus the occlusion cost of every skipped point. */
		uint32_t *t = to ? to : ws->to;
		double sc;
		int rc;
		match_add_terms(A, na, nb, ws->da, ws->db, c1, c2, nanch);
		/* In float, as always: the costs stay bit for bit. */
		float occ = (float)o->occlusion * mean;
		if (!isfinite(occ))
			return GSC_ERANGE;
		if (o->matching == GSC_MATCHING_HUNGARIAN)
			rc = assign_hungarian(ws->as, A, na, nb, t, &sc);
		else
			rc = assign_dp_cyclic_bounded(ws->as, A, na, nb, occ,
						      mirrored, bound, t, &sc);
		if (rc)
			return rc;
		cost = sc;
		if (desc_only)
			for (size_t i = 0; i < na; i++)
				if (t[i] != GSC_MATCH_NONE)
					cost -= match_terms(ws->da, ws->db, na, nb, i, t[i],
							    c1, c2, nanch);
		if (to) {
			/* Before the gaps are filled: which points the solver
			 * left without a partner (gsc_match_occluded). */
			for (size_t i = 0; ws->occ && i < na; i++)
				ws->occ[i] = to[i] == GSC_MATCH_NONE;
			size_t f = match_fill_gaps(to, na, nb, mirrored);
			if (info)
				info->unmatched = f;
		}
	} else {
		double cs = 0;
		cost = match_final(A, na, nb, ws->da, ws->db, c1, c2, nanch,
				   desc_only, o->symmetric ? ws->colmin : NULL,
				   o->symmetric && desc_only ? ws->colarg : NULL,
				   &cs, to);
		/* Both directions, on the scale of A's point count. */
		if (o->symmetric)
			cost = 0.5 * (cost + cs * (double)na / (double)nb);
	}
	if (!isfinite(cost))
		return GSC_ERANGE;
	if (info) {
		if (!solver || !to)
			info->unmatched = 0;
		info->cost = cost;
		info->n_anchors = nanch;
		for (int k = 0; k < 2; k++) {
			info->anchor_a[k] = ai[k];
			info->anchor_b[k] = bj[k];
		}
	}
	*out = cost;
	return 0;
}

/* The spectrum of d: d->spec if it has the length d's rows give it, else
 * computed into sp (gsc_desc_spectrum). */
static const float *
match_spectrum_of(const struct gsc_desc *d, float *sp, size_t m, struct gsc_err *err,
		  int *rc)
{
	if (d->spec && d->nspec == m)
		return d->spec;
	*rc = gsc_desc_spectrum(d, sp, err);
	return sp;
}

/* The factor 1 + w g of the pair's cost, g the Euclidean distance of the
 * two spectra (1 when w = 0 or the descriptors have no shape context). */
static int
match_spectrum_factor(struct gsc_match_ws *ws, const struct gsc_desc *a,
		      const struct gsc_desc *b, double w, double *out, struct gsc_err *err)
{
	size_t m = gsc_desc_spectrum_dim(a);
	*out = 1;
	if (!(w > 0) || !m)
		return 0;
	int rc = 0;
	if (!(a->spec && a->nspec == m && b->spec && b->nspec == m) &&
	    match_grow(&ws->spec, &ws->capspec, 2 * m, sizeof(float)))
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	const float *sa = match_spectrum_of(a, ws->spec, m, err, &rc);
	if (rc)
		return rc;
	/* ws->spec is NULL when both are attached: no offset from it then. */
	const float *sb = match_spectrum_of(b, ws->spec ? ws->spec + m : NULL, m, err, &rc);
	if (rc)
		return rc;
	double g = 0;
	for (size_t k = 0; k < m; k++) {
		double e = (double)sa[k] - (double)sb[k];
		g += e * e;
	}
	*out = 1 + w * sqrt(g);
	return isfinite(*out) ? 0
			      : gsc_err_set(err, GSC_ERANGE, "shape-context spectra are not finite "
							     "(damaged or out-of-range descriptor values)");
}

static int
match_fail(struct gsc_err *err, int rc)
{
	return rc == GSC_ERANGE
		       ? gsc_err_set(err, rc, "descriptor distances are not finite "
					      "(damaged or out-of-range descriptor values)")
		       : gsc_err_set(err, rc, "out of memory");
}

int
gsc_match_bounded(struct gsc_match_ws *ws, const struct gsc_desc *a,
		  const struct gsc_desc *b, const struct gsc_match_opts *o,
		  double bound, double *cost, uint32_t *to,
		  struct gsc_match_info *info, struct gsc_err *err)
{
	int rc = match_check(a, b, err);
	if (rc || (rc = gsc_match_opts_check(o, err)))
		return rc;
	if (match_reserve(ws, a->n, b->n, b->dim, a->metric == GSC_METRIC_MIXED))
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	struct gsc_match_info i0, i1;
	double c, cm, f;
	if ((rc = match_spectrum_factor(ws, a, b, o->spectrum_weight, &f, err)))
		return rc;
	/* The passes compute the sum, which must beat bound / f. */
	bound /= f;
	match_transpose(b, 0, ws->bt, ws->row);
	if ((rc = match_pass(ws, a, b, o, 0, bound, to, &i0, &c)))
		return match_fail(err, rc);
	i0.mirrored = 0;
	/* A ring curvature descriptor is its own mirror image. */
	int mirror = o->mirror && (b->form == GSC_FORM_TWOSIDED ||
				   b->kind == GSC_DESC_SC || b->kind == GSC_DESC_GSCSC);
	if (mirror) {
		/* The mirrored pass overwrites to only if it wins: run it
		 * into scratch first when correspondences are wanted. */
		/* Only a mirror image cheaper than the first pass counts:
		 * the DP may skip every start that cannot be. */
		match_transpose(b, 1, ws->bt, ws->row);
		double bm = c < bound ? c : bound;
		if ((rc = match_pass(ws, a, b, o, 1, bm, NULL, &i1, &cm)))
			return match_fail(err, rc);
		if (cm < c) {
			c = cm;
			i1.mirrored = 1;
			i0 = i1;
			if (to) {
				if ((rc = match_pass(ws, a, b, o, 1, bm, to, &i0, &cm)))
					return match_fail(err, rc);
				i0.mirrored = 1;
			}
		}
	}
	c *= f;
	i0.cost *= f;
	if (info)
		*info = i0;
	*cost = c;
	return 0;
}

int
gsc_match(struct gsc_match_ws *ws, const struct gsc_desc *a,
	  const struct gsc_desc *b, const struct gsc_match_opts *o,
	  double *cost, uint32_t *to, struct gsc_match_info *info,
	  struct gsc_err *err)
{
	return gsc_match_bounded(ws, a, b, o, HUGE_VAL, cost, to, info, err);
}

int
gsc_match_occluded(struct gsc_match_ws *ws, const struct gsc_desc *a,
		   const struct gsc_desc *b, const struct gsc_match_opts *o,
		   double *cost, uint32_t *to, uint8_t *occluded,
		   struct gsc_match_info *info, struct gsc_err *err)
{
	assert(a && to && occluded);
	/* The pass that writes to (the last one run) writes the flags. */
	memset(occluded, 0, a->n);
	ws->occ = occluded;
	int rc = gsc_match(ws, a, b, o, cost, to, info, err);
	ws->occ = NULL;
	return rc;
}
