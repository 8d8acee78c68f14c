/* sc.c: the shape context of Belongie, Malik and Puzicha, the baseline the
 * paper compares against (section 1.1, Fig. 1 and 6).
 *
 * For each point, the other points are counted in a log-polar histogram of
 * 5 radial by 12 angular bins.  Radii are normalised by the mean distance
 * between all pairs of points (scale invariance) and span [1/8, 2] in log
 * steps, as in Belongie et al.; angles are measured from the local tangent
 * (rotation invariance, the variant the paper discusses in section 1.1).
 * Each histogram is normalised to sum 1 and compared with the chi-squared
 * cost (match.c).  Points outside the outer radius are not counted.
 *
 * Inside the combined gsc+sc descriptor the histograms are stored square-
 * rooted, so that the squared Euclidean distance between them is the
 * (squared) Hellinger distance: it ranks shapes as chi-squared does
 * (shape context alone on Kimia-99: 947 vs 946, Kimia-216: 2234 vs 2235)
 * and runs in the same vectorised loop as the curvature part.
 *
 * With the inner distance (Ling and Jacobs, "Shape classification using
 * the inner-distance", PAMI 2007, section 3) a point's neighbours are
 * binned by the length of the shortest path between them inside the
 * silhouette, and by the inner angle: the direction of that path's first
 * step, from the tangent.  Parts that bend about a joint keep their inner
 * distances, so the histogram is closer to articulation-invariant.  The
 * path runs over the contour's own points: two see each other when the
 * segment between them leaves both into the interior and crosses no edge;
 * shortest paths by Floyd-Warshall.  The radii are normalised by the mean
 * inner distance, as Ling and Jacobs do.  About 1 ms a shape at n = 100
 * (visibility O(n^3) in the worst case, the relaxation n^3 / 4 vector
 * steps), paid once a shape: descriptors are stored.  With both (the
 * default of gsc+sc) the Euclidean histogram comes first, then the inner
 * one; measured in README, "Choices". */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "desc-priv.h"

/* Angular bin of (x, y), 12 sectors of 30 degrees counter-clockwise from
 * the x axis (in the contour's own coordinates), without atan2: the
 * quadrant from the signs, then two slope comparisons inside it. */
static inline int
sc_sector(double x, double y)
{
	const double t30 = 0.57735026918962576, t60 = 1.7320508075688772;
	int q;
	double u, v; /* the vector turned into the first quadrant */
	if (y >= 0) {
		if (x > 0) {
			q = 0;
			u = x;
			v = y;
		} else {
			q = 1;
			u = y;
			v = -x;
		}
	} else {
		if (x <= 0) {
			q = 2;
			u = -x;
			v = -y;
		} else {
			q = 3;
			u = -y;
			v = x;
		}
	}
	int k = v < t30 * u ? 0 : v < t60 * u ? 1 : 2;
	return 3 * q + k;
}

/* Lane-parallel kernels: an AVX2 clone beside the portable one, chosen at
 * load time.  No FMA in either (AVX2 alone does not enable it), so both
 * round alike and a descriptor does not depend on the machine. */
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define SC_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define SC_CLONES
#endif

/* Whether the segment ab crosses, at a point inside both, one of the n
 * edges from (cx[k], cy[k]) to (dx[k], dy[k]) other than the four of
 * index ex[0..3] (those that end at a or b).  Branch-free over blocks of
 * 16 edges, so that the compiler runs each block over vector lanes, and
 * an early exit between blocks: most segments between points that do not
 * see each other cross an edge near one of their ends. */
SC_CLONES static int
sc_crosses(const double *cx, const double *cy, const double *dx, const double *dy,
	   size_t n, double ax, double ay, double bx, double by, const size_t ex[4])
{
	for (size_t k0 = 0; k0 < n; k0 += 16) {
		size_t k1 = k0 + 16 < n ? k0 + 16 : n;
		long hit = 0;
		for (size_t k = k0; k < k1; k++) {
			double d1 = (bx - ax) * (cy[k] - ay) - (by - ay) * (cx[k] - ax);
			double d2 = (bx - ax) * (dy[k] - ay) - (by - ay) * (dx[k] - ax);
			double d3 = (dx[k] - cx[k]) * (ay - cy[k]) - (dy[k] - cy[k]) * (ax - cx[k]);
			double d4 = (dx[k] - cx[k]) * (by - cy[k]) - (dy[k] - cy[k]) * (bx - cx[k]);
			long c = ((d1 > 0) & (d2 < 0)) | ((d1 < 0) & (d2 > 0));
			c &= ((d3 > 0) & (d4 < 0)) | ((d3 < 0) & (d4 > 0));
			hit |= c & (k != ex[0]) & (k != ex[1]) & (k != ex[2]) & (k != ex[3]);
		}
		if (hit)
			return 1;
	}
	return 0;
}

static inline double
sc_det(double ux, double uy, double vx, double vy)
{
	return ux * vy - uy * vx;
}

/* Whether the direction d = (dx, dy) leaves vertex i of the closed polygon
 * p into its interior: inside the cone from the edge to the next vertex,
 * turning towards the interior (side o: +1 if the polygon turns
 * counter-clockwise in these coordinates, -1 otherwise), to the edge to the
 * previous one.  At a convex vertex both turns must hold, at a reflex one
 * either. */
static int
sc_into(const struct gsc_point *p, size_t n, size_t i, double dx, double dy, double o)
{
	const struct gsc_point *c = &p[i], *nx = &p[i + 1 < n ? i + 1 : 0], *pv = &p[i ? i - 1 : n - 1];
	double ex = nx->x - c->x, ey = nx->y - c->y, fx = pv->x - c->x, fy = pv->y - c->y;
	double a = o * sc_det(ex, ey, dx, dy), b = o * sc_det(dx, dy, fx, fy);
	return o * sc_det(ex, ey, fx, fy) > 0 ? a >= 0 && b >= 0 : a >= 0 || b >= 0;
}

/* Eight lanes: one AVX2 register, two SSE2 or NEON ones. */
#define SC_LANES 8
typedef float sc_f8 __attribute__((vector_size(4 * SC_LANES)));
typedef int32_t sc_i8 __attribute__((vector_size(4 * SC_LANES)));

/* Floyd-Warshall over the n x n table (rows ns apart, a multiple of
 * SC_LANES, the columns past n infinite): dist[i][j] the shortest path,
 * via[i][j] its first step.  In float, which the histogram's bins need no
 * more than; n^3 / SC_LANES vector steps. */
SC_CLONES static void
sc_floyd(size_t n, size_t ns, float *dist, int32_t *via)
{
	for (size_t k = 0; k < n; k++)
		for (size_t i = 0; i < n; i++) {
			float dik = dist[i * ns + k];
			if (i == k || !isfinite(dik))
				continue;
			float *di = dist + i * ns;
			const float *dk = dist + k * ns;
			int32_t *vi = via + i * ns, vk = vi[k];
			for (size_t j = 0; j < ns; j += SC_LANES) {
				sc_f8 a, b;
				sc_i8 v, ai, ni;
				memcpy(&a, di + j, sizeof a);
				memcpy(&b, dk + j, sizeof b);
				memcpy(&v, vi + j, sizeof v);
				b += dik;
				sc_i8 m = b < a;
				memcpy(&ai, &a, sizeof ai);
				memcpy(&ni, &b, sizeof ni);
				ai = (ni & m) | (ai & ~m);
				v = (vk & m) | (v & ~m);
				memcpy(di + j, &ai, sizeof ai);
				memcpy(vi + j, &v, sizeof v);
			}
		}
}

/* Inner distances among the n points of the closed polygon p: dist[i*ns+j]
 * the shortest path inside, via[i*ns+j] the point after i on it (rows ns,
 * a multiple of SC_LANES, apart).  Two points see each other when the
 * segment between them leaves each into the interior and crosses no edge.
 * soa: scratch of 4 n doubles, the edges' ends by coordinate. */
static void
sc_inner(const struct gsc_point *p, size_t n, size_t ns, float *dist, int32_t *via,
	 double *soa)
{
	double area = 0;
	for (size_t a = 0, b = n - 1; a < n; b = a++)
		area += p[b].x * p[a].y - p[a].x * p[b].y;
	double o = area >= 0 ? 1 : -1;
	double *cx = soa, *cy = soa + n, *ex_dx = soa + 2 * n, *ex_dy = soa + 3 * n;
	for (size_t k = 0; k < n; k++) {
		size_t k1 = k + 1 == n ? 0 : k + 1;
		cx[k] = p[k].x;
		cy[k] = p[k].y;
		ex_dx[k] = p[k1].x;
		ex_dy[k] = p[k1].y;
	}
	for (size_t i = 0; i < n; i++) {
		dist[i * ns + i] = 0;
		via[i * ns + i] = (int32_t)i;
		for (size_t j = n; j < ns; j++) {
			dist[i * ns + j] = INFINITY;
			via[i * ns + j] = 0;
		}
		for (size_t j = i + 1; j < n; j++) {
			double dx = p[j].x - p[i].x, dy = p[j].y - p[i].y;
			int vis = j == i + 1 || (i == 0 && j == n - 1);
			if (!vis) {
				size_t ex[4] = {i, j, i ? i - 1 : n - 1, j - 1};
				vis = sc_into(p, n, i, dx, dy, o) && sc_into(p, n, j, -dx, -dy, o) &&
				      !sc_crosses(cx, cy, ex_dx, ex_dy, n, p[i].x, p[i].y, p[j].x,
						  p[j].y, ex);
			}
			float d = vis ? (float)sqrt(dx * dx + dy * dy) : INFINITY;
			dist[i * ns + j] = dist[j * ns + i] = d;
			via[i * ns + j] = (int32_t)j;
			via[j * ns + i] = (int32_t)i;
		}
	}
	sc_floyd(n, ns, dist, via);
}

/* The inner distances are computed among at most nodes points (the
 * descriptor option inner_nodes, 50 by default, 256 in the first version):
 * with more points, among every (n / nodes)-th, each point standing for its
 * nearest node along the contour, so that the cost is O(nodes^3 + n^2)
 * instead of O(n^3): at 100 points, 50 nodes cost an eighth of 100.  Two
 * points whose nodes see each other are taken to see each other too (their
 * Euclidean distance and direction, so that a convex shape's inner shape
 * context is its Euclidean one); otherwise the path between their nodes. */
int
sc_compute(const struct gsc_point *p, size_t n, float *v, size_t stride,
	   int hellinger, int inner, size_t nodes, struct gsc_err *err)
{
	float *dist = NULL;
	int32_t *via = NULL;
	uint32_t *node = NULL;
	struct gsc_point *q = NULL;
	double *soa = NULL;
	size_t m = n < nodes ? n : nodes;
	size_t ms = (m + SC_LANES - 1) / SC_LANES * SC_LANES;
	if (inner) {
		dist = malloc(m * ms * sizeof *dist);
		via = malloc(m * ms * sizeof *via);
		node = malloc(n * sizeof *node);
		q = malloc(m * sizeof *q);
		soa = malloc(4 * m * sizeof *soa);
		if (!dist || !via || !node || !q || !soa) {
			free(dist);
			free(via);
			free(node);
			free(q);
			free(soa);
			return gsc_err_set(err, GSC_ENOMEM, "out of memory");
		}
		for (size_t k = 0; k < m; k++)
			q[k] = p[k * n / m];
		for (size_t i = 0; i < n; i++)
			node[i] = (uint32_t)(((i * m + n / 2) / n) % m);
		sc_inner(q, m, ms, dist, via, soa);
		free(soa);
	}
	/* The distance of i and j, and the point their path heads for. */
#define SC_PAIR(i, j, r, to)                                                   \
	do {                                                                   \
		(to) = &p[j];                                                  \
		size_t a_ = inner ? node[i] : 0, b_ = inner ? node[j] : 0;     \
		size_t s_ = inner ? (size_t)via[a_ * ms + b_] : 0;             \
		if (inner && a_ != b_ && (m == n || s_ != b_)) {               \
			(r) = dist[a_ * ms + b_];                              \
			if (s_ != b_)                                          \
				(to) = &q[s_];                                 \
		} else {                                                       \
			double dx_ = p[j].x - p[i].x, dy_ = p[j].y - p[i].y;   \
			(r) = sqrt(dx_ * dx_ + dy_ * dy_);                     \
		}                                                              \
	} while (0)
	double mean = 0;
	for (size_t i = 0; i < n; i++)
		for (size_t j = i + 1; j < n; j++) {
			double r;
			const struct gsc_point *to;
			SC_PAIR(i, j, r, to);
			(void)to;
			mean += isfinite(r) ? r : 0;
		}
	mean /= 0.5 * (double)n * (double)(n - 1);
	if (!(mean > 0)) {
		free(dist);
		free(via);
		free(node);
		free(q);
		return gsc_err_set(err, GSC_ESMALL, "degenerate contour");
	}
	/* Radial bin edges 1/8 .. 2 of the mean distance in log steps, as
	 * squared distances so that no root or log is taken per pair; the
	 * innermost bin also takes every closer point. */
	const double r_in = 0.125, r_out = 2.0;
	double edge2[SC_NR + 1];
	for (int b = 0; b <= SC_NR; b++) {
		double r = r_in * pow(r_out / r_in, (double)b / SC_NR) * mean;
		edge2[b] = r * r;
	}
	for (size_t i = 0; i < n; i++) {
		float *h = v + i * stride;
		for (size_t b = 0; b < SC_DIM; b++)
			h[b] = 0;
		const struct gsc_point *a = &p[(i + n - 1) % n], *b = &p[(i + 1) % n];
		double tx = b->x - a->x, ty = b->y - a->y, tl = sqrt(tx * tx + ty * ty);
		double c = tl > 0 ? tx / tl : 1, s = tl > 0 ? ty / tl : 0;
		size_t cnt = 0;
		for (size_t j = 0; j < n; j++) {
			if (j == i)
				continue;
			double r;
			const struct gsc_point *to;
			SC_PAIR(i, j, r, to);
			double r2 = r * r, dx = to->x - p[i].x, dy = to->y - p[i].y;
			if (!(r2 < edge2[SC_NR]))
				continue;
			int rb = 0;
			while (rb < SC_NR - 1 && r2 >= edge2[rb + 1])
				rb++;
			/* Angle from the tangent: rotate by its inverse. */
			int tb = sc_sector(c * dx + s * dy, c * dy - s * dx);
			h[rb * SC_NT + tb] += 1;
			cnt++;
		}
		if (cnt)
			for (size_t k = 0; k < SC_DIM; k++)
				h[k] /= (float)cnt;
		if (hellinger)
			for (size_t k = 0; k < SC_DIM; k++)
				h[k] = sqrtf(h[k]);
	}
#undef SC_PAIR
	free(dist);
	free(via);
	free(node);
	free(q);
	return 0;
}
