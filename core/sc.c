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

int
sc_compute(const struct gsc_point *p, size_t n, float *v, size_t stride,
	   int hellinger, struct gsc_err *err)
{
	(void)err;
	double mean = 0;
	for (size_t i = 0; i < n; i++)
		for (size_t j = i + 1; j < n; j++)
			mean += hypot(p[j].x - p[i].x, p[j].y - p[i].y);
	mean /= 0.5 * (double)n * (double)(n - 1);
	if (!(mean > 0))
		return gsc_err_set(err, GSC_ESMALL, "degenerate contour");
	const double r_in = 0.125, r_out = 2.0;
	const double lin = log(r_in), lstep = (log(r_out) - log(r_in)) / SC_NR;
	for (size_t i = 0; i < n; i++) {
		float *h = v + i * stride;
		for (size_t b = 0; b < SC_DIM; b++)
			h[b] = 0;
		const struct gsc_point *a = &p[(i + n - 1) % n], *b = &p[(i + 1) % n];
		double tang = atan2(b->y - a->y, b->x - a->x);
		size_t cnt = 0;
		for (size_t j = 0; j < n; j++) {
			if (j == i)
				continue;
			double dx = p[j].x - p[i].x, dy = p[j].y - p[i].y;
			double r = hypot(dx, dy) / mean;
			if (r >= r_out)
				continue;
			int rb = r <= r_in ? 0 : (int)((log(r) - lin) / lstep);
			if (rb >= SC_NR)
				rb = SC_NR - 1;
			double t = atan2(dy, dx) - tang;
			t -= 2 * M_PI * floor(t / (2 * M_PI));
			int tb = (int)(t / (2 * M_PI) * SC_NT);
			if (tb >= SC_NT)
				tb = SC_NT - 1;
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
