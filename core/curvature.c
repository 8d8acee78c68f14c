/* curvature.c: signed curvature along a closed contour, section 3 of Jain and
 * Zhang, from a least-squares cubic fit of the neighbourhood of each point.
 *
 * For point P_i the 2w+1 points P_{i-w} .. P_{i+w} are fitted by a cubic
 * X(t) = a0 + a1 t + a2 t^2 + a3 t^3 (x and y alike) with t the signed arc
 * length from P_i along the polygon, so X'(0) = a1, X''(0) = 2 a2 and the
 * curvature is C = (x' y'' - y' x'') / |X'|^3 (section 3; the paper writes
 * the magnitude, we keep the sign since section 3.1 thresholds convex and
 * concave parts differently).  The contour runs counter-clockwise on screen
 * (y down), where a convex turn has x' y'' - y' x'' < 0; the sign is flipped
 * so that convex is positive and concave negative.
 *
 * Scale: curvature has units of 1/length, so it is multiplied by the
 * perimeter over 2 pi: a circle has curvature 1 at every size, and a uniform
 * scaling of the shape leaves every value unchanged.  The paper gives no
 * unit although Eq. 1 and 2 (e^C) depend on it; the descriptor multiplies by
 * a further unit factor, chosen by measurement (desc.c).
 *
 * The fit is solved on t scaled by the mean spacing, which keeps the 4 x 4
 * normal equations well conditioned for any point density. */
#include <math.h>
#include <stdlib.h>

#include "gsc-desc.h"

/* Solves the symmetric 4 x 4 system M a = r by Gaussian elimination with
 * partial pivoting; returns 0 if singular. */
static int
curvature_solve4(double M[4][4], double r[2][4], double a[2][4])
{
	for (int c = 0; c < 4; c++) {
		int piv = c;
		for (int i = c + 1; i < 4; i++)
			if (fabs(M[i][c]) > fabs(M[piv][c]))
				piv = i;
		if (fabs(M[piv][c]) < 1e-12)
			return 0;
		if (piv != c) {
			for (int j = 0; j < 4; j++) {
				double t = M[c][j];
				M[c][j] = M[piv][j];
				M[piv][j] = t;
			}
			for (int d = 0; d < 2; d++) {
				double t = r[d][c];
				r[d][c] = r[d][piv];
				r[d][piv] = t;
			}
		}
		for (int i = c + 1; i < 4; i++) {
			double f = M[i][c] / M[c][c];
			for (int j = c; j < 4; j++)
				M[i][j] -= f * M[c][j];
			for (int d = 0; d < 2; d++)
				r[d][i] -= f * r[d][c];
		}
	}
	for (int d = 0; d < 2; d++)
		for (int i = 3; i >= 0; i--) {
			double s = r[d][i];
			for (int j = i + 1; j < 4; j++)
				s -= M[i][j] * a[d][j];
			a[d][i] = s / M[i][i];
		}
	return 1;
}

int
gsc_curvature(const struct gsc_contour *c, unsigned w, float *k,
	      struct gsc_err *err)
{
	size_t n = c->n;
	if (w < 1 || w > 16)
		return gsc_err_set(err, GSC_ERANGE,
				   "curvature half-width w = %u (need 1..16)", w);
	if (n < 2 * (size_t)w + 1)
		return gsc_err_set(err, GSC_ESMALL,
				   "contour of %zu points is too short for w = %u",
				   n, w);
	double L = gsc_contour_perimeter(c);
	if (!(L > 0))
		return gsc_err_set(err, GSC_ESMALL, "contour has zero perimeter");
	double h = L / (double)n, unit = L / (2 * M_PI);
	int wi = (int)w;
	double t[33];
	for (size_t i = 0; i < n; i++) {
		/* Signed arc length of each neighbour, in units of h. */
		t[wi] = 0;
		for (int j = 1; j <= wi; j++) {
			const struct gsc_point *a = &c->p[(i + n + j - 1) % n];
			const struct gsc_point *b = &c->p[(i + n + j) % n];
			t[wi + j] = t[wi + j - 1] + hypot(b->x - a->x, b->y - a->y) / h;
			a = &c->p[(i + n - j + 1) % n];
			b = &c->p[(i + n - j) % n];
			t[wi - j] = t[wi - j + 1] - hypot(b->x - a->x, b->y - a->y) / h;
		}
		double M[4][4] = {{0}}, r[2][4] = {{0}}, a[2][4];
		const struct gsc_point *p0 = &c->p[i];
		for (int j = -wi; j <= wi; j++) {
			const struct gsc_point *q = &c->p[(i + n + (size_t)(j + wi) - (size_t)wi) % n];
			double tj = t[wi + j], pw[7];
			pw[0] = 1;
			for (int e = 1; e < 7; e++)
				pw[e] = pw[e - 1] * tj;
			for (int u = 0; u < 4; u++) {
				for (int v = 0; v < 4; v++)
					M[u][v] += pw[u + v];
				r[0][u] += pw[u] * (q->x - p0->x);
				r[1][u] += pw[u] * (q->y - p0->y);
			}
		}
		double kk = 0;
		if (curvature_solve4(M, r, a)) {
			/* Back to arc-length units: d/dt = (1/h) d/dtau. */
			double x1 = a[0][1] / h, y1 = a[1][1] / h;
			double x2 = 2 * a[0][2] / (h * h), y2 = 2 * a[1][2] / (h * h);
			double sp = hypot(x1, y1);
			if (sp > 1e-12)
				kk = -(x1 * y2 - y1 * x2) / (sp * sp * sp);
		}
		k[i] = (float)(kk * unit);
	}
	return 0;
}
