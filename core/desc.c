/* desc.c: the geodesic shape context of Jain and Zhang, sections 3 and 3.1,
 * and the 2D curvature-map baseline that samples the same signal.
 *
 * Algorithm.  The contour is oriented counter-clockwise on screen and
 * resampled to n points equally spaced in arc length (or kept as given).  A
 * curvature signal is computed on a second, denser resampling of m points
 * (curvature.c: cubic fit over 2w+1 neighbours, section 3), clipped to
 * |C| <= clip, then thresholded (Eq. 1 or Eq. 2, section 3.1).  For each
 * descriptor point P at arc position s, the geodesic neighbourhood up to the
 * farthest point along the contour (half the perimeter) is cut into bins of
 * non-decreasing length (Fig. 2), and each descriptor entry is the mean of
 * the thresholded curvature over its bin.  The mean is taken by arc overlap:
 * each signal sample stands for the arc of length L/m around it, and the
 * mean over [s0, s1] is (G(s1) - G(s0)) / (s1 - s0) with G the running
 * integral, so it costs O(1) per bin and stays defined for bins narrower
 * than one sample.  The "ring" form pools both sides of P at equal geodesic
 * distance (the paper's descriptor, independent of the contour's order); the
 * "two-sided" form stores the forward bins, then the backward ones.
 *
 * Invariances: translation and rotation (only arc lengths and curvature are
 * used), uniform scale (curvature is normalised by the perimeter, bins are
 * fractions of it), starting point and sampling density (up to resampling
 * error), and bending (geodesic bins; thresholding keeps the concavities).
 *
 * Choices the paper leaves open, and the values chosen by measurement on
 * Kimia-99 (see README, "Choices"): the number of points n, the signal
 * density m, w, the curvature unit fed to e^C, the clip, the threshold and
 * its C', the bin layout and count, and the form.
 *
 * Local thickness (gsc+sc with thickness on, beyond the paper).  A sum of
 * per-point costs weighs a long thin handle by its many points and its
 * distinguishing end by its few (Kimia-216's hammers, keys and bones), and
 * neither context above says how thick the shape is at a point.  Two
 * floats a point say it: the length of the chord along the inward normal
 * (from the point to where the normal ray first leaves the silhouette) and
 * the diameter of the largest disc inside the contour tangent at the point
 * (the medial ball touching it: min over the other points q of
 * |q - p|^2 / (q - p).n), both on the resampled polygon, each the log of
 * its ratio to sqrt(area), so that they are scale-free and a ratio of
 * thicknesses counts alike on thin and thick parts.  The chord sees across
 * the part, the disc is bounded by the nearest bend as well; as two
 * channels, each normalised by its mean over a pair (match.c), they rank
 * better than either (README, "Choices").  The idea is the local width of
 * the medial axis (Blum 1967; the shape diameter function of Shapira et
 * al., 2008, is the same chord on meshes).  O(n^2) a shape, at build. */
#include <errno.h>
#include <float.h>
#include <stdint.h>
#include <stdio.h>
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#include "desc-priv.h"

static void desc_opts_v1(struct gsc_desc_opts *o);

void
gsc_desc_opts_init(struct gsc_desc_opts *o)
{
	/* Today's defaults are those of the first version; a change to a
	 * default goes here, after this call, never into desc_opts_v1. */
	desc_opts_v1(o);
	/* gsc+sc with the inner-distance shape context beside the Euclidean
	 * one (README, "Choices": Kimia-216 2263 -> 2274, the articulated set
	 * 154 -> 159 of 160). */
	o->sc_dist = GSC_SC_BOTH;
	/* Inner distances among 64 of the 100 points instead of all of them:
	 * a quarter of the work (visibility and Floyd-Warshall are cubic),
	 * Kimia-99 971 -> 972, Kimia-216 2273 -> 2270, articulated 159 -> 159
	 * of 160 at 0.966 within 5% either way; 50 nodes lose the human's
	 * limbs (0.98 -> 0.88 within 5%).  README, "Choices". */
	o->inner_nodes = 64;
	/* The local-thickness channels beside them (README, "Choices": at
	 * the default weight, match.c, Kimia-99 972 -> 974, Kimia-216 2270 ->
	 * 2299, articulated 159 -> 160 of 160 at 0.966 within 5%). */
	o->thickness = 1;
	/* The spectral pooled vector: recall@5 of the default query against
	 * the exact rerank at K = 320 among 100,000 deformed Kimia-99 shapes
	 * from 0.920 to 0.987 (README, "The retrieval engine at scale"). */
	o->pooling = GSC_POOLING_SPECTRAL;
}

void
gsc_desc_opts_paper(struct gsc_desc_opts *o)
{
	gsc_desc_opts_init(o);
	o->kind = GSC_DESC_GSC;
	o->thresh = GSC_THRESH_HYST;
	o->cprime = GSC_CPRIME_MAX;
	o->cprime_value = 0;
	o->tau_factor = 0.25;
	o->clip_pos = 0;
	o->clip = 0;
	o->n_signal = 0;
	o->bins = GSC_BINS_REPEAT;
	o->n_bins = 8;
	o->form = GSC_FORM_RING;
}

int
gsc_desc_opts_check(const struct gsc_desc_opts *o, struct gsc_err *err)
{
	if (o->kind > GSC_DESC_GSCSC)
		return gsc_err_set(err, GSC_ERANGE, "unknown descriptor kind %d",
				   (int)o->kind);
	if (o->n_points != 0 &&
	    (o->n_points < 16 || o->n_points > GSC_DESC_MAX_POINTS))
		return gsc_err_set(err, GSC_ERANGE,
				   "points = %zu out of range (16..%d, or 0 for every boundary pixel)",
				   o->n_points, GSC_DESC_MAX_POINTS);
	if (o->w < 3 || o->w > 5)
		return gsc_err_set(err, GSC_ERANGE,
				   "w = %u out of range (3..5, section 3)", o->w);
	if (o->n_signal != 0 &&
	    (o->n_signal < 16 || o->n_signal > GSC_DESC_MAX_SIGNAL))
		return gsc_err_set(err, GSC_ERANGE,
				   "signal samples = %zu out of range (16..%d, or 0)",
				   o->n_signal, GSC_DESC_MAX_SIGNAL);
	if (!(o->unit > 0 && o->unit <= GSC_DESC_MAX_UNIT))
		return gsc_err_set(err, GSC_ERANGE,
				   "curvature unit = %g out of range (0, %g]", o->unit,
				   GSC_DESC_MAX_UNIT);
	if (!(o->clip >= 0 && o->clip <= GSC_DESC_MAX_CLIP))
		return gsc_err_set(err, GSC_ERANGE,
				   "clip = %g out of range [0, %g]", o->clip,
				   GSC_DESC_MAX_CLIP);
	if (o->thresh > GSC_THRESH_HYST)
		return gsc_err_set(err, GSC_ERANGE, "unknown threshold %d",
				   (int)o->thresh);
	if (o->cprime == GSC_CPRIME_PCTL &&
	    !(o->cprime_value > 0 && o->cprime_value <= 100))
		return gsc_err_set(err, GSC_ERANGE,
				   "C' percentile %g out of range (0, 100]",
				   o->cprime_value);
	if (o->cprime == GSC_CPRIME_CONST &&
	    !(o->cprime_value > 0 && o->cprime_value <= GSC_DESC_MAX_CPRIME))
		return gsc_err_set(err, GSC_ERANGE,
				   "C' constant = %g out of range (0, %g]",
				   o->cprime_value, GSC_DESC_MAX_CPRIME);
	if (o->cprime > GSC_CPRIME_CONST)
		return gsc_err_set(err, GSC_ERANGE, "unknown C' rule %d",
				   (int)o->cprime);
	if (!(o->tau_factor >= 0 && o->tau_factor <= GSC_DESC_MAX_TAU))
		return gsc_err_set(err, GSC_ERANGE,
				   "tau factor = %g out of range [0, %g]",
				   o->tau_factor, GSC_DESC_MAX_TAU);
	if (o->bins > GSC_BINS_EXP || o->form > GSC_FORM_TWOSIDED)
		return gsc_err_set(err, GSC_ERANGE, "unknown bin layout or form");
	if (o->sc_dist > GSC_SC_BOTH)
		return gsc_err_set(err, GSC_ERANGE, "unknown shape-context distance %d",
				   (int)o->sc_dist);
	if (o->inner_nodes < 8 || o->inner_nodes > 256)
		return gsc_err_set(err, GSC_ERANGE,
				   "inner-distance nodes = %zu out of range (8..256)",
				   o->inner_nodes);
	if (o->thickness != 0 && o->thickness != 1)
		return gsc_err_set(err, GSC_ERANGE, "thickness = %d (0 or 1)",
				   o->thickness);
	if (o->n_bins < 1 || o->n_bins > 32)
		return gsc_err_set(err, GSC_ERANGE,
				   "bins = %zu out of range (1..32)", o->n_bins);
	if (o->pooling > GSC_POOLING_SPECTRAL)
		return gsc_err_set(err, GSC_ERANGE, "unknown pooling %d", (int)o->pooling);
	return 0;
}

/* The local-thickness floats at the end of a row's L2 part. */
static size_t
desc_opts_thick(const struct gsc_desc_opts *o)
{
	return o->kind == GSC_DESC_GSCSC && o->thickness ? GSC_DESC_THICK : 0;
}

/* Where the shape contexts start in a point's row (dim if none do after a
 * geodesic part). */
static size_t
desc_opts_split(const struct gsc_desc_opts *o)
{
	size_t dim = gsc_desc_opts_dim(o);
	return o->kind == GSC_DESC_GSCSC ? dim - (o->sc_dist == GSC_SC_BOTH ? 2 : 1) * SC_DIM
					 : dim;
}

size_t
gsc_desc_opts_pool_dim(const struct gsc_desc_opts *o)
{
	struct gsc_desc d = {.kind = o->kind, .form = o->form};
	d.dim = gsc_desc_opts_dim(o);
	d.split = desc_opts_split(o);
	d.thick = desc_opts_thick(o);
	return gsc_desc_pool_dim_with(&d, o->pooling);
}

size_t
gsc_desc_opts_dim(const struct gsc_desc_opts *o)
{
	size_t g = o->form == GSC_FORM_TWOSIDED ? 2 * o->n_bins : o->n_bins;
	size_t sc = o->sc_dist == GSC_SC_BOTH ? 2 * SC_DIM : SC_DIM;
	return o->kind == GSC_DESC_SC ? sc : o->kind == GSC_DESC_GSCSC ? g + desc_opts_thick(o) + sc : g;
}

size_t
desc_signal_len(const struct gsc_desc_opts *o, size_t n)
{
	return o->n_signal ? o->n_signal : n;
}

void
desc_bin_edges(const struct gsc_desc_opts *o, double *edge)
{
	size_t nb = o->n_bins;
	double tot = 0;
	edge[0] = 0;
	for (size_t b = 0; b < nb; b++) {
		/* EXP: 1, 2, 4, ...; REPEAT: 1, 1, 2, 2, 4, 4, ... */
		double wdt = o->bins == GSC_BINS_EXP ? ldexp(1, (int)b)
						     : ldexp(1, (int)(b / 2));
		tot += wdt;
		edge[b + 1] = tot;
	}
	for (size_t b = 1; b <= nb; b++)
		edge[b] *= 0.5 / tot;
	edge[nb] = 0.5;
}

int
desc_curv_signal(const struct gsc_contour *c, const struct gsc_desc_opts *o,
		 size_t m, float *k, struct gsc_err *err)
{
	struct gsc_contour *r = NULL;
	int rc = gsc_contour_resample(c, m, &r, err);
	if (rc)
		return rc;
	rc = gsc_curvature(r, o->w, k, err);
	gsc_contour_free(r);
	if (rc)
		return rc;
	float clip = (float)o->clip, unit = (float)o->unit;
	for (size_t i = 0; i < m; i++) {
		float v = k[i] * unit;
		if (clip > 0)
			v = v > clip ? clip : v < -clip ? -clip : v;
		k[i] = v;
	}
	return 0;
}

static int
desc_cmp_float(const void *a, const void *b)
{
	float x = *(const float *)a, y = *(const float *)b;
	return (x > y) - (x < y);
}

int
gsc_threshold(const float *k, size_t n, const struct gsc_desc_opts *o,
	      float *out, struct gsc_err *err)
{
	if (o->thresh == GSC_THRESH_OFF) {
		if (out != k)
			memmove(out, k, n * sizeof *k);
		return 0;
	}
	/* C': the paper's maximum, a percentile of the positive values, or a
	 * constant.  A contour with no convex point keeps C' = 1. */
	double cp = 1, negsum = 0;
	size_t npos = 0, nneg = 0;
	float kmax = -FLT_MAX;
	for (size_t i = 0; i < n; i++) {
		if (k[i] > kmax)
			kmax = k[i];
		if (k[i] >= 0)
			npos++;
		else {
			negsum += k[i];
			nneg++;
		}
	}
	if (o->cprime == GSC_CPRIME_MAX && kmax > 0)
		cp = kmax;
	else if (o->cprime == GSC_CPRIME_CONST)
		cp = o->cprime_value;
	else if (o->cprime == GSC_CPRIME_PCTL && npos) {
		float *pos = malloc(npos * sizeof *pos);
		if (!pos)
			return gsc_err_set(err, GSC_ENOMEM, "out of memory");
		size_t j = 0;
		for (size_t i = 0; i < n; i++)
			if (k[i] >= 0)
				pos[j++] = k[i];
		qsort(pos, npos, sizeof *pos, desc_cmp_float);
		size_t at = (size_t)ceil(o->cprime_value / 100.0 * (double)npos);
		at = at ? at - 1 : 0;
		if (pos[at] > 0)
			cp = pos[at];
		free(pos);
	}
	double tau = nneg ? o->tau_factor * negsum / (double)nneg : 0;
	float prev = k[n - 1], first = k[0];
	for (size_t i = 0; i < n; i++) {
		/* The neighbours are read before out[i - 1] was overwritten
		 * (k and out may alias): keep the raw previous value. */
		float c = k[i], next = i + 1 < n ? k[i + 1] : first, v;
		if (c >= 0)
			v = (float)(c / cp);
		else if (o->thresh == GSC_THRESH_HARD)
			v = (float)-(1 - exp(c));
		else if (c < tau || (prev < 0 && next < 0))
			v = (float)-(2 - exp(c));
		else
			v = c;
		if (o->clip_pos && v > 1)
			v = 1;
		prev = c;
		out[i] = v;
	}
	return 0;
}

/* Mirror of shape-context histograms: reflecting the shape and reversing
 * its traversal (to keep it counter-clockwise) turns the angle phi from the
 * tangent into -phi - pi, which maps angular bin t to (5 - t) mod 12; radii
 * are unchanged. */
static void
desc_mirror_sc(const float *src, float *dst)
{
	for (size_t r = 0; r < SC_NR; r++)
		for (size_t t = 0; t < SC_NT; t++)
			dst[r * SC_NT + (SC_NT + 5 - t) % SC_NT] = src[r * SC_NT + t];
}

void
gsc_desc_mirror_row(const struct gsc_desc *d, const float *src, float *dst)
{
	size_t g = d->kind == GSC_DESC_GSCSC ? d->split - d->thick
		   : d->kind == GSC_DESC_SC ? 0 : d->dim;
	if (d->form == GSC_FORM_TWOSIDED && g) {
		/* Reversed traversal: forward and backward bins swap. */
		size_t h = g / 2;
		memcpy(dst, src + h, h * sizeof *src);
		memcpy(dst + h, src, h * sizeof *src);
	} else {
		memcpy(dst, src, g * sizeof *src);
	}
	/* Thickness is the mirror image's own. */
	memcpy(dst + g, src + g, d->thick * sizeof *src);
	g += d->thick;
	/* Every shape context after it (one, or the Euclidean and the inner). */
	if (d->kind == GSC_DESC_SC || d->kind == GSC_DESC_GSCSC)
		for (size_t k = g; k + SC_DIM <= d->dim; k += SC_DIM)
			desc_mirror_sc(src + k, dst + k);
}

/* Running integral of a signal of m samples over one period, in sample
 * units: sample j covers [j - 1/2, j + 1/2). G(x) = integral up to x. */
static inline double
desc_integral(const double *P, const float *c, size_t m, double x)
{
	double y = x + 0.5, per = floor(y / (double)m);
	y -= per * (double)m;
	size_t j = (size_t)y;
	if (j >= m) /* y a hair below m rounded up */
		j = m - 1;
	return per * P[m] + P[j] + (y - (double)j) * c[j];
}

/* Linear interpolation of the cyclic signal at position x (sample units). */
static inline double
desc_sample(const float *c, size_t m, double x)
{
	x -= floor(x / (double)m) * (double)m;
	size_t j = (size_t)x;
	if (j >= m)
		j = m - 1;
	double f = x - (double)j;
	return (1 - f) * c[j] + f * c[(j + 1) % m];
}

void
gsc_desc_free(struct gsc_desc *d)
{
	if (!d)
		return;
	free(d->v);
	free(d->s);
	free(d->p);
	free(d->spec);
	free(d);
}

/* Whether every value is within +-GSC_DESC_MAX_VALUE (NaN is not).
 * Branch-free, so that it vectorises. */
static int
desc_all_bounded(const float *v, size_t n)
{
	int bad = 0;
	for (size_t k = 0; k < n; k++)
		bad |= !(fabsf(v[k]) <= (float)GSC_DESC_MAX_VALUE);
	return !bad;
}

int
gsc_desc_check(const struct gsc_desc *d, struct gsc_err *err)
{
	enum gsc_metric want = d->kind == GSC_DESC_SC ? GSC_METRIC_CHI2
			       : d->kind == GSC_DESC_GSCSC ? GSC_METRIC_MIXED : GSC_METRIC_L2;
	size_t g = d->kind == GSC_DESC_GSCSC ? d->split : d->dim;
	int ok = d->kind <= GSC_DESC_GSCSC && d->form <= GSC_FORM_TWOSIDED &&
		 d->metric == want && d->n > 0 && d->dim > 0 && d->v && d->s && d->p;
	/* One shape context, or the Euclidean and the inner one. */
	size_t sc = d->kind == GSC_DESC_SC ? d->dim : d->split < d->dim ? d->dim - d->split : 0;
	if (ok && d->kind == GSC_DESC_SC)
		ok = (sc == SC_DIM || sc == 2 * SC_DIM) && d->split == d->dim;
	else if (ok)
		ok = (d->kind != GSC_DESC_GSCSC ||
		      (d->split > 0 && (sc == SC_DIM || sc == 2 * SC_DIM))) &&
		     (d->kind == GSC_DESC_GSCSC || d->split == d->dim) &&
		     (d->form != GSC_FORM_TWOSIDED || (g - d->thick) % 2 == 0);
	/* Thickness channels: gsc+sc only, after a geodesic part. */
	if (ok)
		ok = d->thick == 0 ||
		     (d->kind == GSC_DESC_GSCSC && d->thick == GSC_DESC_THICK &&
		      d->split > d->thick);
	return ok ? 0
		  : gsc_err_set(err, GSC_EFORMAT,
				"descriptor fields disagree (kind %d, form %d, %zu points of %zu floats, split %zu, thickness %zu)",
				(int)d->kind, (int)d->form, d->n, d->dim, d->split, d->thick);
}

/* The local-thickness channels of the n points p (a closed polygon) into
 * v[i * stride], v[i * stride + 1]: log(chord / sqrt(area)) and
 * log(disc diameter / sqrt(area)), see the opening comment.  A normal ray
 * that leaves through no edge (a degenerate polygon), or a disc no point
 * bounds, takes 16 sqrt(area); a zero area gives 0.  The tangent is the
 * chord of the two neighbours, or at the tip of a spur (they coincide) the
 * edge to the next point.  A ray that meets another edge at once (a part
 * of zero width, out and back along one line) has a chord of 0: thin.
 * Thresholds are relative to the shape's size. */
static void
desc_thickness(const struct gsc_point *p, size_t n, float *v, size_t stride,
	       double *el)
{
	double A = 0;
	for (size_t i = 0; i < n; i++) {
		const struct gsc_point *a = &p[i], *b = &p[(i + 1) % n];
		A += a->x * b->y - b->x * a->y;
	}
	/* The inside is left of the traversal for a positive signed area. */
	double sg = A > 0 ? 1 : -1, ra = sqrt(0.5 * fabs(A)), cap = 16 * ra;
	/* Each edge's length, once: the loop below asks it of every edge for
	 * every point (it had been a tenth of a build's time). */
	for (size_t k = 0; k < n; k++)
		el[k] = hypot(p[(k + 1) % n].x - p[k].x, p[(k + 1) % n].y - p[k].y);
	for (size_t i = 0; i < n; i++) {
		float *r = v + i * stride;
		const struct gsc_point *pa = &p[(i + n - 1) % n], *pb = &p[(i + 1) % n];
		double tx = pb->x - pa->x, ty = pb->y - pa->y, tl = hypot(tx, ty);
		if (!(tl > 1e-12 * ra)) {
			/* A spur's tip: the way on instead. */
			tx = pb->x - p[i].x;
			ty = pb->y - p[i].y;
			tl = hypot(tx, ty);
		}
		if (!(tl > 1e-12 * ra && ra > 0)) {
			r[0] = r[1] = 0;
			continue;
		}
		double nx = -ty / tl * sg, ny = tx / tl * sg;
		double chord = cap, disc = cap;
		for (size_t k = 0; k < n; k++) {
			if (k == i)
				continue;
			double qx = p[k].x - p[i].x, qy = p[k].y - p[i].y;
			/* The disc centred at p + rho n, radius rho, that has
			 * q on its circle: rho = |q - p|^2 / (2 (q - p).n). */
			double dt = qx * nx + qy * ny;
			if (dt > 1e-12 * ra) {
				double dd = (qx * qx + qy * qy) / dt;
				disc = dd < disc ? dd : disc;
			}
			/* The normal ray through edge k (not the two at p). */
			if ((k + 1) % n == i)
				continue;
			const struct gsc_point *q1 = &p[(k + 1) % n];
			double ex = q1->x - p[k].x, ey = q1->y - p[k].y;
			double den = nx * ey - ny * ex;
			if (fabs(den) <= 1e-12 * el[k])
				continue; /* parallel to the ray */
			double t = (qx * ey - qy * ex) / den, u = (qx * ny - qy * nx) / den;
			if (t >= 0 && u >= 0 && u <= 1 && t < chord)
				chord = t;
		}
		r[0] = (float)log(chord / ra + 1e-3);
		r[1] = (float)log(disc / ra + 1e-3);
	}
}

int
gsc_desc_compute(const struct gsc_contour *c, const struct gsc_desc_opts *o,
		 struct gsc_desc **out, struct gsc_err *err)
{
	int rc;
	struct gsc_contour *cc = NULL, *pts = NULL;
	float *sig = NULL, *th = NULL;
	double *P = NULL;
	struct gsc_desc *d = NULL;
	*out = NULL;
	if ((rc = gsc_desc_opts_check(o, err)))
		return rc;
	if (c->n < 3)
		return gsc_err_set(err, GSC_ESMALL,
				   "contour has %zu points (need >= 3)", c->n);
	if (!o->n_points && c->n > GSC_DESC_MAX_POINTS)
		return gsc_err_set(err, GSC_ERANGE,
				   "contour has %zu points, over the %d that points = 0 "
				   "(every boundary pixel) allows; resample it (points = N)",
				   c->n, GSC_DESC_MAX_POINTS);
	/* The numerics below hold for coordinates of this range and for
	 * shapes not vanishingly small (a perimeter of 1e-300 underflows the
	 * curvature fit): a contour outside is refused, not computed. */
	for (size_t i = 0; i < c->n; i++)
		if (!(fabs(c->p[i].x) <= GSC_COORD_MAX &&
		      fabs(c->p[i].y) <= GSC_COORD_MAX))
			return gsc_err_set(err, GSC_ERANGE,
					   "contour point %zu (%g, %g) out of range "
					   "(finite, within +-%.0f)", i, c->p[i].x,
					   c->p[i].y, GSC_COORD_MAX);
	double L = gsc_contour_perimeter(c);
	if (!(L >= GSC_DESC_MIN_PERIMETER))
		return gsc_err_set(err, GSC_ESMALL,
				   "contour too small: perimeter %g (at least %g)", L,
				   GSC_DESC_MIN_PERIMETER);
	if (!(cc = gsc_contour_copy(c))) {
		rc = gsc_err_set(err, GSC_ENOMEM, "out of memory");
		goto out;
	}
	if (gsc_contour_area(cc) > 0)
		gsc_contour_reverse(cc);
	if (o->n_points) {
		if ((rc = gsc_contour_resample(cc, o->n_points, &pts, err)))
			goto out;
	} else if (!(pts = gsc_contour_copy(cc))) {
		rc = gsc_err_set(err, GSC_ENOMEM, "out of memory");
		goto out;
	}
	size_t n = pts->n, nb = o->n_bins;
	size_t m = desc_signal_len(o, n);
	if (m < 2 * (size_t)o->w + 1 || n < 2 * (size_t)o->w + 1) {
		rc = gsc_err_set(err, GSC_ESMALL,
				 "shape too small to sample: %zu points", n);
		goto out;
	}
	d = calloc(1, sizeof *d);
	if (!d) {
		rc = gsc_err_set(err, GSC_ENOMEM, "out of memory");
		goto out;
	}
	d->kind = o->kind;
	d->metric = o->kind == GSC_DESC_SC ? GSC_METRIC_CHI2
		    : o->kind == GSC_DESC_GSCSC ? GSC_METRIC_MIXED : GSC_METRIC_L2;
	d->form = o->form;
	d->n = n;
	d->dim = gsc_desc_opts_dim(o);
	d->split = desc_opts_split(o);
	d->thick = desc_opts_thick(o);
	d->perimeter = L;
	d->v = malloc(n * d->dim * sizeof *d->v);
	d->s = malloc(n * sizeof *d->s);
	d->p = malloc(n * sizeof *d->p);
	if (!d->v || !d->s || !d->p) {
		rc = gsc_err_set(err, GSC_ENOMEM, "out of memory");
		goto out;
	}
	memcpy(d->p, pts->p, n * sizeof *d->p);
	/* Arc position of each descriptor point, as a fraction of the
	 * perimeter, measured from p[0] like the signal's samples: exactly
	 * i / n after resampling, the running chord length otherwise. */
	double acc = 0;
	for (size_t i = 0; i < n; i++) {
		const struct gsc_point *a = &pts->p[i], *b = &pts->p[(i + 1) % n];
		d->s[i] = o->n_points ? (float)((double)i / (double)n)
				      : (float)(acc / L);
		acc += hypot(b->x - a->x, b->y - a->y);
	}
	if (o->kind == GSC_DESC_SC || o->kind == GSC_DESC_GSCSC) {
		/* The shape contexts: after the geodesic part in gsc+sc (square-
		 * rooted there), the Euclidean one first when both. */
		size_t off = o->kind == GSC_DESC_GSCSC ? d->split : 0;
		int hell = o->kind == GSC_DESC_GSCSC;
		if (o->sc_dist != GSC_SC_INNER &&
		    (rc = sc_compute(d->p, n, d->v + off, d->dim, hell, 0, 0, err)))
			goto out;
		if (o->sc_dist != GSC_SC_EUCLID &&
		    (rc = sc_compute(d->p, n,
				     d->v + off + (o->sc_dist == GSC_SC_BOTH ? SC_DIM : 0),
				     d->dim, hell, 1, o->inner_nodes, err)))
			goto out;
		if (o->kind == GSC_DESC_SC)
			goto out;
	}
	sig = malloc(m * sizeof *sig);
	P = malloc(((m > n ? m : n) + 1) * sizeof *P);
	if (!sig || !P) {
		rc = gsc_err_set(err, GSC_ENOMEM, "out of memory");
		goto out;
	}
	if (d->thick)
		desc_thickness(d->p, n, d->v + d->split - d->thick, d->dim, P);
	if ((rc = desc_curv_signal(cc, o, m, sig, err)))
		goto out;
	double edge[33];
	desc_bin_edges(o, edge);
	if (o->kind == GSC_DESC_CMAP) {
		/* Curvature map (Gatzke et al., 2D): raw curvature sampled at
		 * the outer edge of every bin, on each side. */
		for (size_t i = 0; i < n; i++) {
			float *row = d->v + i * d->dim;
			double x0 = d->s[i] * (double)m;
			for (size_t b = 0; b < nb; b++) {
				double off = edge[b + 1] * (double)m;
				double f = desc_sample(sig, m, x0 + off);
				double g = desc_sample(sig, m, x0 - off);
				if (o->form == GSC_FORM_TWOSIDED) {
					row[b] = (float)f;
					row[nb + b] = (float)g;
				} else {
					row[b] = (float)(0.5 * (f + g));
				}
			}
		}
		goto out;
	}
	if (!(th = malloc(m * sizeof *th))) {
		rc = gsc_err_set(err, GSC_ENOMEM, "out of memory");
		goto out;
	}
	if ((rc = gsc_threshold(sig, m, o, th, err)))
		goto out;
	P[0] = 0;
	for (size_t j = 0; j < m; j++)
		P[j + 1] = P[j] + th[j];
	for (size_t i = 0; i < n; i++) {
		float *row = d->v + i * d->dim;
		double x0 = d->s[i] * (double)m;
		double gf = desc_integral(P, th, m, x0), gb = gf;
		for (size_t b = 0; b < nb; b++) {
			double len = (edge[b + 1] - edge[b]) * (double)m;
			double off = edge[b + 1] * (double)m;
			double gf1 = desc_integral(P, th, m, x0 + off);
			double gb1 = desc_integral(P, th, m, x0 - off);
			double f = (gf1 - gf) / len, g = (gb - gb1) / len;
			if (o->form == GSC_FORM_TWOSIDED) {
				row[b] = (float)f;
				row[nb + b] = (float)g;
			} else {
				row[b] = (float)(0.5 * (f + g));
			}
			gf = gf1;
			gb = gb1;
		}
	}
out:
	/* Whatever the contour, no non-finite value leaves: everything
	 * downstream (matching, the store) may rely on finite descriptors. */
	if (!rc && d && !desc_all_bounded(d->v, d->n * d->dim))
		rc = gsc_err_set(err, GSC_ERANGE,
				 "contour is numerically degenerate (descriptor values out of range)");
	if (!rc && d)
		rc = gsc_desc_spectrum_attach(d, err);
	if (rc) {
		gsc_desc_free(d);
		d = NULL;
	}
	*out = d;
	gsc_contour_free(cc);
	gsc_contour_free(pts);
	free(sig);
	free(th);
	free(P);
	return rc;
}

#define DESC_NQ 5
static const double desc_quantiles[DESC_NQ] = {0.1, 0.3, 0.5, 0.7, 0.9};

/* Sorts n floats in place: quicksort with insertion sort below 16, no
 * comparison callback (qsort's was a tenth of a whole index build). */
static void
desc_sort(float *v, size_t n)
{
	while (n > 16) {
		float p = v[n / 2];
		size_t i = 0, j = n - 1;
		for (;;) {
			while (v[i] < p)
				i++;
			while (v[j] > p)
				j--;
			if (i >= j)
				break;
			float t = v[i];
			v[i++] = v[j];
			v[j--] = t;
		}
		/* Recurse on the smaller part, loop on the larger. */
		size_t left = j + 1;
		if (left < n - left) {
			desc_sort(v, left);
			v += left;
			n -= left;
		} else {
			desc_sort(v + left, n - left);
			n = left;
		}
	}
	for (size_t i = 1; i < n; i++) {
		float x = v[i];
		size_t j = i;
		while (j > 0 && v[j - 1] > x) {
			v[j] = v[j - 1];
			j--;
		}
		v[j] = x;
	}
}

/* The geodesic part's width of d: its channels, not the thickness
 * floats that end the part before the shape contexts. */
static size_t
desc_pool_geo(const struct gsc_desc *d)
{
	return d->kind == GSC_DESC_SC ? 0 : d->kind == GSC_DESC_GSCSC ? d->split - d->thick : d->dim;
}

/* The shape contexts the spectral pooling covers: the first only (the
 * Euclidean one when both are kept).  Pooling the inner one too (a mean
 * and a harmonic of each of its bins, 368 floats instead of 248) gave the
 * same recall@5 at 100,000 shapes (0.987 against 0.993 at K = 320, 1.000
 * both at K = 640) for half again the prefilter's memory. */
static size_t
desc_pool_nsc(const struct gsc_desc *d)
{
	return d->dim > desc_pool_geo(d) ? 1 : 0;
}

/* GSC_POOLING_SPECTRAL: the harmonics kept of each geodesic channel and of
 * each shape-context bin, and the mean squared distance per entry of each
 * block between two unrelated shapes (2,000 random pairs among 10,000
 * deformed Kimia-99 shapes, the default descriptor; the same to 4% among
 * 100,000), whose inverse square root scales the block's entries, so that
 * each block adds about one to the squared distance of unrelated shapes.
 * Equal weights were measured against others (the quantiles 1.5, the
 * harmonics 0.5): within one hit in 150 at 100,000 shapes. */
#define DESC_NH_GEO 3
#define DESC_NH_SC 1
#define DESC_MSD_QUANT 0.0229
#define DESC_MSD_SCMEAN 0.00128
#define DESC_MSD_GEOH 0.00191
#define DESC_MSD_SCH 0.000195

/* The first pooling covers the geodesic part and the first shape context
 * only (the Euclidean one when both are kept; not the thickness): the
 * prefilter's recall was measured so. */
size_t
gsc_desc_pool_dim_with(const struct gsc_desc *d, enum gsc_pooling pooling)
{
	size_t g = desc_pool_geo(d), nsc = desc_pool_nsc(d);
	if (pooling == GSC_POOLING_SPECTRAL)
		return (DESC_NQ + DESC_NH_GEO) * g + (1 + DESC_NH_SC) * SC_DIM * nsc;
	if (d->kind == GSC_DESC_SC)
		return 2 * SC_DIM;
	return DESC_NQ * g + (d->kind == GSC_DESC_GSCSC ? 2 * SC_DIM : 0);
}

size_t
gsc_desc_pool_dim(const struct gsc_desc *d)
{
	return gsc_desc_pool_dim_with(d, GSC_POOLING_SPECTRAL);
}

/* Mean and standard deviation of each histogram bin across points. */
static void
desc_pool_sc(const struct gsc_desc *d, size_t off, float *out)
{
	size_t n = d->n;
	for (size_t k = 0; k < SC_DIM; k++) {
		double s = 0, s2 = 0;
		for (size_t i = 0; i < n; i++) {
			double v = d->v[i * d->dim + off + k];
			s += v;
			s2 += v * v;
		}
		double m = s / (double)n, var = s2 / (double)n - m * m;
		out[2 * k] = (float)m;
		out[2 * k + 1] = (float)sqrt(var > 0 ? var : 0);
	}
}

/* Geodesic channel k of every point into col: the bin itself, or for a
 * two-sided descriptor (half bins a side) the mean of the two sides (k <
 * half) and their absolute difference. */
static void
desc_pool_channel(const struct gsc_desc *d, size_t k, size_t half, float *col)
{
	for (size_t i = 0; i < d->n; i++) {
		const float *r = d->v + i * d->dim;
		if (d->form != GSC_FORM_TWOSIDED)
			col[i] = r[k];
		else if (k < half)
			col[i] = 0.5f * (r[k] + r[half + k]);
		else
			col[i] = fabsf(r[k - half] - r[k]);
	}
}

/* The DESC_NQ quantiles of col (n values, sorted here) into out. */
static void
desc_pool_quantiles(float *col, size_t n, float scale, float *out)
{
	desc_sort(col, n);
	for (size_t q = 0; q < DESC_NQ; q++) {
		/* Linear interpolation between order statistics. */
		double x = desc_quantiles[q] * (double)(n - 1);
		size_t j = (size_t)x;
		double f = x - (double)j;
		double v = j + 1 < n ? (1 - f) * col[j] + f * col[j + 1] : col[j];
		out[q] = (float)(scale * v);
	}
}

/* |sum_i v[i][k] e^(-2 pi i h i / n)| / n x scale for h = 1..nh (at most
 * DESC_NH_GEO) and each of m columns k of the n rows v (stride floats
 * apart) into out[k nh + h - 1]; cs holds cos and sin of 2 pi h i / n
 * rounded to float, h-major (2 x DESC_NH_GEO x n).  Row by row over a block of columns, so
 * that the accumulation runs along contiguous floats and vectorises (an
 * AVX2 clone beside the portable one, no FMA in either, so both round
 * alike); each column's sum in float in the order of the points, whatever
 * m.  The 360 floats of a default spectrum: 10 us with the table's cos and
 * sin computed each time and the sums in memory, 31 us column by column
 * in double (the pooled vectors move by at most 5e-7); see
 * desc_harmonic_table for today's. */
#if defined(__GNUC__) && defined(__x86_64__) && !defined(__clang__)
#define DESC_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define DESC_CLONES
#endif
typedef float desc_v8 __attribute__((vector_size(32)));

DESC_CLONES static void
desc_harmonics(const float *v, size_t n, size_t stride, size_t m, const float *cs,
	       size_t nh, float scale, float *out)
{
	/* Eight columns at a time, their 2 nh sums in registers (one pass
	 * over a block of SC_DIM columns had kept them in memory), the rest
	 * one at a time; the same sums in the same order either way. */
	size_t k0 = 0;
	for (; k0 + 8 <= m; k0 += 8) {
		desc_v8 re[DESC_NH_GEO], im[DESC_NH_GEO];
		for (size_t h = 0; h < DESC_NH_GEO; h++)
			re[h] = im[h] = (desc_v8){0};
		for (size_t i = 0; i < n; i++) {
			desc_v8 r;
			memcpy(&r, v + i * stride + k0, sizeof r);
			for (size_t h = 0; h < DESC_NH_GEO; h++) {
				/* nh is 1 or DESC_NH_GEO: the extra sums of
				 * the first are computed and dropped. */
				re[h] += r * cs[2 * h * n + i];
				im[h] += r * cs[(2 * h + 1) * n + i];
			}
		}
		for (size_t k = 0; k < 8; k++)
			for (size_t h = 0; h < nh; h++)
				out[(k0 + k) * nh + h] = (float)(scale * sqrt((double)re[h][k] * re[h][k] +
									       (double)im[h][k] * im[h][k]) /
								 (double)n);
	}
	for (; k0 < m; k0++) {
		float re[DESC_NH_GEO] = {0}, im[DESC_NH_GEO] = {0};
		for (size_t i = 0; i < n; i++) {
			float x = v[i * stride + k0];
			for (size_t h = 0; h < nh; h++) {
				re[h] += x * cs[2 * h * n + i];
				im[h] += x * cs[(2 * h + 1) * n + i];
			}
		}
		for (size_t h = 0; h < nh; h++)
			out[k0 * nh + h] = (float)(scale * sqrt((double)re[h] * re[h] +
								 (double)im[h] * im[h]) /
						   (double)n);
	}
}

/* cos and sin of 2 pi h i / n for h = 1..DESC_NH_GEO, i < n: the table
 * desc_harmonics reads (2 x DESC_NH_GEO x n floats), NULL if out of
 * memory.  Kept for the last n of each thread (freed when the thread
 * ends) and reused: its 600 cos and sin calls at n = 100 had been most of
 * a spectrum's 10 us, paid for each of a query's candidates as the store
 * decodes it. */
struct desc_table {
	size_t n;
	float cs[]; /* as desc_harmonics takes them */
};
static pthread_key_t desc_table_key;
static pthread_once_t desc_table_once = PTHREAD_ONCE_INIT;
static int desc_table_ok;

static void
desc_table_init(void)
{
	desc_table_ok = pthread_key_create(&desc_table_key, free) == 0;
}

static const float *
desc_harmonic_table(size_t n)
{
	if (pthread_once(&desc_table_once, desc_table_init) || !desc_table_ok)
		return NULL;
	struct desc_table *t = pthread_getspecific(desc_table_key);
	if (t && t->n == n)
		return t->cs;
	struct desc_table *u =
		malloc(sizeof *u + 2 * DESC_NH_GEO * (n ? n : 1) * sizeof u->cs[0]);
	if (!u)
		return NULL;
	if (pthread_setspecific(desc_table_key, u)) {
		free(u);
		return NULL;
	}
	free(t);
	for (size_t h = 0; h < DESC_NH_GEO; h++)
		for (size_t i = 0; i < n; i++) {
			double a = 2 * M_PI * (double)(h + 1) * (double)i / (double)n;
			u->cs[2 * h * n + i] = (float)cos(a);
			u->cs[(2 * h + 1) * n + i] = (float)sin(a);
		}
	u->n = n;
	return u->cs;
}

static int
desc_pool_spectral(const struct gsc_desc *d, float *out, struct gsc_err *err)
{
	size_t n = d->n, g = desc_pool_geo(d), nsc = desc_pool_nsc(d);
	size_t half = d->form == GSC_FORM_TWOSIDED ? g / 2 : g;
	float *col = malloc(n * sizeof *col);
	const float *cs = desc_harmonic_table(n);
	if (!col || !cs) {
		free(col);
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	}
	float sq = (float)(1 / sqrt(DESC_MSD_QUANT * (double)(DESC_NQ * (g ? g : 1))));
	float sgh = (float)(1 / sqrt(DESC_MSD_GEOH * (double)(DESC_NH_GEO * (g ? g : 1))));
	float ssm = (float)(1 / sqrt(DESC_MSD_SCMEAN * SC_DIM));
	float ssh = (float)(1 / sqrt(DESC_MSD_SCH * DESC_NH_SC * SC_DIM));
	float *quant = out, *geoh = out + DESC_NQ * g;
	float *scm = geoh + DESC_NH_GEO * g, *sch = scm + SC_DIM * nsc;
	for (size_t k = 0; k < g; k++) {
		desc_pool_channel(d, k, half, col);
		desc_harmonics(col, n, 1, 1, cs, DESC_NH_GEO, sgh, geoh + k * DESC_NH_GEO);
		desc_pool_quantiles(col, n, sq, quant + k * DESC_NQ);
	}
	/* The shape contexts start after the geodesic part (and the
	 * thickness floats that end it). */
	size_t sc0 = d->kind == GSC_DESC_GSCSC ? d->split : g;
	for (size_t k = 0; k < SC_DIM * nsc; k++) {
		double s = 0;
		for (size_t i = 0; i < n; i++)
			s += d->v[i * d->dim + sc0 + k];
		scm[k] = (float)(ssm * s / (double)n);
	}
	desc_harmonics(d->v + sc0, n, d->dim, SC_DIM * nsc, cs, DESC_NH_SC, ssh, sch);
	free(col);
	return 0;
}

/* The shape contexts' spectrum (gsc_desc_spectrum, matched by match.c):
 * the magnitudes of the first DESC_NH_GEO harmonics along the contour of
 * every bin of each shape context of a gsc+sc row, as the spectral
 * pooling takes them (desc_harmonics), each block of a shape context
 * scaled by 1 / sqrt(c x blocks), c the mean squared distance of that
 * block's floats between two shapes of Kimia-99 (all 4,851 pairs, the
 * default descriptor: 0.0385 for the Euclidean shape context, 0.0334 for
 * the inner one; a descriptor with one shape context takes the first), so
 * that the distance of two spectra is about one between unrelated shapes
 * and a block does not outweigh the other by its units. */
#define DESC_SPEC_MSD_EUCLID 0.0385
#define DESC_SPEC_MSD_INNER 0.0334

size_t
gsc_desc_spectrum_dim(const struct gsc_desc *d)
{
	if (d->kind != GSC_DESC_GSCSC || d->dim <= d->split)
		return 0;
	return DESC_NH_GEO * (d->dim - d->split);
}

int
gsc_desc_spectrum(const struct gsc_desc *d, float *out, struct gsc_err *err)
{
	size_t n = d->n, m = gsc_desc_spectrum_dim(d) / DESC_NH_GEO;
	if (!m)
		return 0;
	const float *cs = desc_harmonic_table(n);
	if (!cs)
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	size_t blocks = (m + SC_DIM - 1) / SC_DIM;
	for (size_t b = 0; b < blocks; b++) {
		size_t k0 = b * SC_DIM, w = m - k0 < SC_DIM ? m - k0 : SC_DIM;
		double c = b == 0 ? DESC_SPEC_MSD_EUCLID : DESC_SPEC_MSD_INNER;
		desc_harmonics(d->v + d->split + k0, n, d->dim, w, cs, DESC_NH_GEO,
			       (float)(1 / sqrt(c * (double)blocks)), out + k0 * DESC_NH_GEO);
	}
	return 0;
}

int
gsc_desc_spectrum_attach(struct gsc_desc *d, struct gsc_err *err)
{
	size_t m = gsc_desc_spectrum_dim(d);
	free(d->spec);
	d->spec = NULL;
	d->nspec = 0;
	if (!m)
		return 0;
	float *v = malloc(m * sizeof *v);
	if (!v)
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	int rc = gsc_desc_spectrum(d, v, err);
	if (rc) {
		free(v);
		return rc;
	}
	d->spec = v;
	d->nspec = m;
	return 0;
}

int
gsc_desc_pool_with(const struct gsc_desc *d, enum gsc_pooling pooling, float *out,
		   struct gsc_err *err)
{
	if (pooling == GSC_POOLING_SPECTRAL)
		return desc_pool_spectral(d, out, err);
	size_t n = d->n;
	if (d->kind == GSC_DESC_SC) {
		desc_pool_sc(d, 0, out);
		return 0;
	}
	size_t g = desc_pool_geo(d);
	size_t half = d->form == GSC_FORM_TWOSIDED ? g / 2 : g;
	float *col = malloc(n * sizeof *col);
	if (!col)
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	for (size_t k = 0; k < g; k++) {
		desc_pool_channel(d, k, half, col);
		desc_pool_quantiles(col, n, 1, out + k * DESC_NQ);
	}
	free(col);
	if (d->kind == GSC_DESC_GSCSC)
		desc_pool_sc(d, d->split, out + DESC_NQ * g);
	return 0;
}

int
gsc_desc_pool(const struct gsc_desc *d, float *out, struct gsc_err *err)
{
	return gsc_desc_pool_with(d, GSC_POOLING_SPECTRAL, out, err);
}

static const char *const desc_kind_names[] = {"gsc", "sc", "cmap", "gsc+sc"};
static const char *const desc_thresh_names[] = {"off", "hard", "hyst"};
static const char *const desc_cprime_names[] = {"max", "pctl", "const"};
static const char *const desc_bins_names[] = {"repeat", "exp"};
static const char *const desc_form_names[] = {"ring", "two-sided"};
static const char *const desc_scdist_names[] = {"euclid", "inner", "both"};
static const char *const desc_pooling_names[] = {"quantiles", "spectral"};

/* The text of gsc_desc_opts_format; with full, every key that means
 * something for o's kind is written, also at its first version's value
 * (what gsc_desc_opts_diff compares, so that a key written on one side
 * only is not missed). */
static size_t
desc_opts_text(const struct gsc_desc_opts *o, int full, char *buf, size_t cap)
{
	int len = snprintf(buf, cap,
			   "kind=%s points=%zu w=%u signal=%zu unit=%.17g clip=%.17g "
			   "threshold=%s cprime=%s:%.17g tau=%.17g clip_pos=%d "
			   "bins=%s nbins=%zu form=%s",
			   desc_kind_names[o->kind], o->n_points, o->w, o->n_signal,
			   o->unit, o->clip, desc_thresh_names[o->thresh],
			   desc_cprime_names[o->cprime], o->cprime_value,
			   o->tau_factor, o->clip_pos ? 1 : 0,
			   desc_bins_names[o->bins], o->n_bins,
			   desc_form_names[o->form]);
	/* Keys added after the first version are written only when they
	 * differ from their first value: a store of the first version's
	 * parameters keeps its text (and older gsc can read it). */
	if (len >= 0 && (size_t)len < cap && (full || o->sc_dist != GSC_SC_EUCLID) &&
	    (o->kind == GSC_DESC_SC || o->kind == GSC_DESC_GSCSC))
		len += snprintf(buf + len, cap - (size_t)len, " scdist=%s",
				desc_scdist_names[o->sc_dist]);
	if (len >= 0 && (size_t)len < cap && (full || o->inner_nodes != 256) &&
	    o->sc_dist != GSC_SC_EUCLID && (o->kind == GSC_DESC_SC || o->kind == GSC_DESC_GSCSC))
		len += snprintf(buf + len, cap - (size_t)len, " scnodes=%zu", o->inner_nodes);
	if (len >= 0 && (size_t)len < cap && (full || o->thickness) && o->kind == GSC_DESC_GSCSC)
		len += snprintf(buf + len, cap - (size_t)len, " thickness=%d", o->thickness ? 1 : 0);
	if (len >= 0 && (size_t)len < cap && (full || o->pooling != GSC_POOLING_QUANTILES))
		len += snprintf(buf + len, cap - (size_t)len, " pooling=%s",
				desc_pooling_names[o->pooling]);
	return len < 0 ? 0 : (size_t)len;
}

size_t
gsc_desc_opts_format(const struct gsc_desc_opts *o, char *buf, size_t cap)
{
	return desc_opts_text(o, 0, buf, cap);
}

static int
desc_enum(const char *v, const char *const *names, int n)
{
	for (int i = 0; i < n; i++)
		if (!strcmp(v, names[i]))
			return i;
	return -1;
}

/* A decimal integer, the whole string, within [0, max]. */
static int
desc_uint(const char *v, unsigned long long max, unsigned long long *out)
{
	char *end;
	if (*v < '0' || *v > '9')
		return -1;
	errno = 0;
	unsigned long long x = strtoull(v, &end, 10);
	if (*end || errno || x > max)
		return -1;
	*out = x;
	return 0;
}

/* A finite number, the whole string. */
static int
desc_double(const char *v, double *out)
{
	char *end;
	if (!*v)
		return -1;
	errno = 0;
	double x = strtod(v, &end);
	if (*end || !isfinite(x) || (errno && fabs(x) >= 1))
		return -1;
	*out = x;
	return 0;
}

/* The parameters of a store written by the first gsc: what every key that
 * a stored text lacks takes (a key added later reads as the value the code
 * had before it existed, so an older store keeps its meaning).  Frozen:
 * gsc_desc_opts_init may change, this may not. */
static void
desc_opts_v1(struct gsc_desc_opts *o)
{
	memset(o, 0, sizeof *o);
	o->kind = GSC_DESC_GSCSC;
	o->n_points = 100;
	o->w = 3;
	o->n_signal = 100;
	o->unit = 0.3;
	o->clip = 20;
	o->thresh = GSC_THRESH_HARD;
	o->cprime = GSC_CPRIME_CONST;
	o->cprime_value = 1;
	o->tau_factor = 0.25;
	o->clip_pos = 1;
	o->bins = GSC_BINS_EXP;
	o->n_bins = 8;
	o->form = GSC_FORM_TWOSIDED;
	o->inner_nodes = 256;
}

int
gsc_desc_opts_parse(const char *s, struct gsc_desc_opts *o,
		    struct gsc_err *err)
{
	char buf[1024];
	unsigned seen = 0;
	if (strlen(s) >= sizeof buf)
		return gsc_err_set(err, GSC_EFORMAT, "parameters too long");
	strcpy(buf, s);
	desc_opts_v1(o);
	char *save = NULL;
	for (char *kv = strtok_r(buf, " ", &save); kv; kv = strtok_r(NULL, " ", &save)) {
		static const char *const keys[] = {
			"kind", "points", "w", "signal", "unit", "clip", "threshold",
			"cprime", "tau", "clip_pos", "bins", "nbins", "form", "scdist",
			"scnodes", "thickness", "pooling",
		};
		char *v = strchr(kv, '=');
		if (!v)
			return gsc_err_set(err, GSC_EFORMAT, "parameter '%s' has no value", kv);
		*v++ = 0;
		int key = desc_enum(kv, keys, (int)(sizeof keys / sizeof keys[0]));
		if (key < 0)
			return gsc_err_set(err, GSC_ESCHEMA,
					   "unknown descriptor parameter '%s' (written by a newer gsc?)",
					   kv);
		if (seen & (1u << key))
			return gsc_err_set(err, GSC_EFORMAT, "parameter '%s' given twice", kv);
		seen |= 1u << key;
		unsigned long long u = 0;
		int e = 0, bad = 0;
		switch (key) {
		case 0:
			bad = (e = desc_enum(v, desc_kind_names, 4)) < 0;
			o->kind = (enum gsc_desc_kind)e;
			break;
		case 1:
			bad = desc_uint(v, GSC_DESC_MAX_POINTS, &u);
			o->n_points = (size_t)u;
			break;
		case 2:
			bad = desc_uint(v, 100, &u);
			o->w = (unsigned)u;
			break;
		case 3:
			bad = desc_uint(v, GSC_DESC_MAX_SIGNAL, &u);
			o->n_signal = (size_t)u;
			break;
		case 4: bad = desc_double(v, &o->unit); break;
		case 5: bad = desc_double(v, &o->clip); break;
		case 6:
			bad = (e = desc_enum(v, desc_thresh_names, 3)) < 0;
			o->thresh = (enum gsc_thresh)e;
			break;
		case 7: {
			char *colon = strchr(v, ':');
			if (!colon)
				return gsc_err_set(err, GSC_EFORMAT, "bad cprime '%s'", v);
			*colon = 0;
			bad = (e = desc_enum(v, desc_cprime_names, 3)) < 0 ||
			      desc_double(colon + 1, &o->cprime_value);
			o->cprime = (enum gsc_cprime)e;
			*colon = ':';
			break;
		}
		case 8: bad = desc_double(v, &o->tau_factor); break;
		case 9:
			bad = desc_uint(v, 1, &u);
			o->clip_pos = (int)u;
			break;
		case 10:
			bad = (e = desc_enum(v, desc_bins_names, 2)) < 0;
			o->bins = (enum gsc_bins)e;
			break;
		case 11:
			bad = desc_uint(v, 32, &u);
			o->n_bins = (size_t)u;
			break;
		case 12:
			bad = (e = desc_enum(v, desc_form_names, 2)) < 0;
			o->form = (enum gsc_form)e;
			break;
		case 13:
			bad = (e = desc_enum(v, desc_scdist_names, 3)) < 0;
			o->sc_dist = (enum gsc_sc_dist)e;
			break;
		case 14:
			bad = desc_uint(v, 256, &u);
			o->inner_nodes = (size_t)u;
			break;
		case 15:
			bad = desc_uint(v, 1, &u);
			o->thickness = (int)u;
			break;
		case 16:
			bad = (e = desc_enum(v, desc_pooling_names, 2)) < 0;
			o->pooling = (enum gsc_pooling)e;
			break;
		}
		if (bad)
			return gsc_err_set(err, GSC_EFORMAT, "bad value for '%s': '%s'", kv, v);
	}
	struct gsc_err e2;
	if (gsc_desc_opts_check(o, &e2))
		return gsc_err_set(err, GSC_EFORMAT, "%s", e2.msg);
	return 0;
}

size_t
gsc_desc_opts_diff(const struct gsc_desc_opts *a, const struct gsc_desc_opts *b,
		   char *buf, size_t cap)
{
	char fa[1024], fb[1024];
	size_t nd = 0, len = 0;
	desc_opts_text(a, 1, fa, sizeof fa);
	desc_opts_text(b, 1, fb, sizeof fb);
	if (cap)
		buf[0] = 0;
	/* Key by key: a key written on one side only (scnodes beside an
	 * scdist of the other value, say) follows from a difference that is
	 * reported itself. */
	char *sa = NULL;
	for (char *ka = strtok_r(fa, " ", &sa); ka; ka = strtok_r(NULL, " ", &sa)) {
		char *va = strchr(ka, '='), *vb = NULL;
		size_t kl = (size_t)(va - ka);
		for (char *kb = fb; kb && *kb; kb = strchr(kb, ' '), kb = kb ? kb + 1 : NULL)
			if (!strncmp(kb, ka, kl + 1)) {
				vb = kb + kl + 1;
				break;
			}
		if (!vb)
			continue;
		size_t vl = strcspn(vb, " ");
		if (strlen(va + 1) == vl && !strncmp(va + 1, vb, vl))
			continue;
		*va++ = 0;
		if (len < cap) {
			int w = snprintf(buf + len, cap - len, "%s%s: %s vs %.*s", nd ? "; " : "",
					 ka, va, (int)vl, vb);
			len += w > 0 ? (size_t)w : 0;
		}
		nd++;
	}
	return nd;
}
