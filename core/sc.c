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
 * and runs in the same vectorised loop as the curvature part. */
#include <math.h>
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

int
sc_compute(const struct gsc_point *p, size_t n, float *v, size_t stride,
	   int hellinger, struct gsc_err *err)
{
	(void)err;
	double mean = 0;
	for (size_t i = 0; i < n; i++)
		for (size_t j = i + 1; j < n; j++) {
			double dx = p[j].x - p[i].x, dy = p[j].y - p[i].y;
			mean += sqrt(dx * dx + dy * dy);
		}
	mean /= 0.5 * (double)n * (double)(n - 1);
	if (!(mean > 0))
		return gsc_err_set(err, GSC_ESMALL, "degenerate contour");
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
			double dx = p[j].x - p[i].x, dy = p[j].y - p[i].y;
			double r2 = dx * dx + dy * dy;
			if (r2 >= edge2[SC_NR])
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
	return 0;
}
