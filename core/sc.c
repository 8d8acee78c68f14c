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
 * the inner-distance", PAMI 2007) a point's neighbours are binned by the
 * length of the shortest path between them inside the silhouette, and by
 * the inner angle: the direction of that path's first step, from the
 * tangent.  Parts that bend about a joint keep their inner distances, so
 * the histogram is closer to articulation-invariant.  The path runs over
 * the contour's own points: two see each other when the segment between
 * them stays inside the polygon (its midpoint inside, no edge crossed);
 * shortest paths by Floyd-Warshall, O(n^3), a few ms at n = 100, paid once
 * a shape (descriptors are stored). */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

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

/* Whether q lies inside the closed polygon p (even-odd rule). */
static int
sc_inside(const struct gsc_point *p, size_t n, double qx, double qy)
{
	int in = 0;
	for (size_t a = 0, b = n - 1; a < n; b = a++) {
		if ((p[a].y > qy) != (p[b].y > qy) &&
		    qx < (p[b].x - p[a].x) * (qy - p[a].y) / (p[b].y - p[a].y) + p[a].x)
			in = !in;
	}
	return in;
}

/* Whether segments ab and cd cross at a point inside both (not at an
 * end). */
static int
sc_cross(const struct gsc_point *a, const struct gsc_point *b, const struct gsc_point *c,
	 const struct gsc_point *d)
{
	double d1 = (b->x - a->x) * (c->y - a->y) - (b->y - a->y) * (c->x - a->x);
	double d2 = (b->x - a->x) * (d->y - a->y) - (b->y - a->y) * (d->x - a->x);
	double d3 = (d->x - c->x) * (a->y - c->y) - (d->y - c->y) * (a->x - c->x);
	double d4 = (d->x - c->x) * (b->y - c->y) - (d->y - c->y) * (b->x - c->x);
	return ((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) &&
	       ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0));
}

/* Inner distances among the n points of the closed polygon p: dist[i*n+j]
 * the shortest path inside, via[i*n+j] the point after i on it. */
static void
sc_inner(const struct gsc_point *p, size_t n, double *dist, uint32_t *via)
{
	for (size_t i = 0; i < n; i++) {
		dist[i * n + i] = 0;
		via[i * n + i] = (uint32_t)i;
		for (size_t j = i + 1; j < n; j++) {
			int vis = j == i + 1 || (i == 0 && j == n - 1);
			if (!vis) {
				vis = sc_inside(p, n, 0.5 * (p[i].x + p[j].x), 0.5 * (p[i].y + p[j].y));
				for (size_t k = 0; vis && k < n; k++) {
					size_t k1 = (k + 1) % n;
					if (k == i || k == j || k1 == i || k1 == j)
						continue;
					vis = !sc_cross(&p[i], &p[j], &p[k], &p[k1]);
				}
			}
			double dx = p[j].x - p[i].x, dy = p[j].y - p[i].y;
			double d = vis ? sqrt(dx * dx + dy * dy) : INFINITY;
			dist[i * n + j] = dist[j * n + i] = d;
			via[i * n + j] = (uint32_t)j;
			via[j * n + i] = (uint32_t)i;
		}
	}
	for (size_t k = 0; k < n; k++)
		for (size_t i = 0; i < n; i++) {
			double dik = dist[i * n + k];
			if (!isfinite(dik))
				continue;
			double *di = dist + i * n;
			const double *dk = dist + k * n;
			uint32_t *vi = via + i * n, vk = vi[k];
			for (size_t j = 0; j < n; j++)
				if (dik + dk[j] < di[j]) {
					di[j] = dik + dk[j];
					vi[j] = vk;
				}
		}
}

/* The inner distances are computed among at most SC_INNER_NODES points:
 * with more (--points 0 keeps every boundary pixel), among every
 * (n / SC_INNER_NODES)-th point, each point standing for its nearest node
 * along the contour, so that the cost stays O(nodes^3 + n^2) (about 30 ms
 * at 256 nodes) instead of O(n^3). */
#define SC_INNER_NODES 256

int
sc_compute(const struct gsc_point *p, size_t n, float *v, size_t stride,
	   int hellinger, int inner, struct gsc_err *err)
{
	double *dist = NULL;
	uint32_t *via = NULL, *node = NULL;
	struct gsc_point *q = NULL;
	size_t m = n < SC_INNER_NODES ? n : SC_INNER_NODES;
	if (inner) {
		dist = malloc(m * m * sizeof *dist);
		via = malloc(m * m * sizeof *via);
		node = malloc(n * sizeof *node);
		q = malloc(m * sizeof *q);
		if (!dist || !via || !node || !q) {
			free(dist);
			free(via);
			free(node);
			free(q);
			return gsc_err_set(err, GSC_ENOMEM, "out of memory");
		}
		for (size_t k = 0; k < m; k++)
			q[k] = p[k * n / m];
		for (size_t i = 0; i < n; i++)
			node[i] = (uint32_t)(((i * m + n / 2) / n) % m);
		sc_inner(q, m, dist, via);
	}
	/* The distance of i and j, and the point their path heads for. */
#define SC_PAIR(i, j, r, to)                                                   \
	do {                                                                   \
		double dx_ = p[j].x - p[i].x, dy_ = p[j].y - p[i].y;           \
		(r) = sqrt(dx_ * dx_ + dy_ * dy_);                             \
		(to) = &p[j];                                                  \
		if (inner && node[i] != node[j]) {                             \
			size_t a_ = node[i], b_ = node[j], s_ = via[a_ * m + b_]; \
			(r) = dist[a_ * m + b_];                               \
			if (s_ != b_)                                          \
				(to) = &q[s_];                                 \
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
