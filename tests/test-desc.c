/* test-desc.c: the descriptor's invariances (section 2, goal 1): translation,
 * rotation (rendered as images, multiples of 90 degrees and arbitrary
 * angles), uniform scale 0.5x..2x, starting point and sampling density; and
 * its layout (bins, forms, mirror). */
#include "fixture.h"

static struct gsc_desc_opts dopt;
static struct gsc_match_opts mopt;

static const char *const others[] = {"star", "L", "hand", "fish", "cross",
				     "mushroom", "heart"};

/* Cost of a transformed rendering over the cost of the nearest different
 * shape: below 1 means retrieval still finds the original; invariance
 * asks for much less. */
static double
relcost(const struct gsc_desc *ref, const struct gsc_desc *t,
	struct gsc_desc *const *other, size_t no)
{
	double near = INFINITY;
	for (size_t k = 0; k < no; k++)
		near = fmin(near, fixture_cost(ref, other[k], &mopt, NULL));
	return fixture_cost(ref, t, &mopt, NULL) / near;
}

static void
test_invariances(const char *name, double tol)
{
	struct gsc_contour *c0 = fixture_shape(name, 0, 1.5, 256, 256, 0, NULL);
	struct gsc_desc *d0 = fixture_desc(c0, &dopt), *dother[8];
	size_t no = 0;
	for (size_t k = 0; k < sizeof others / sizeof others[0]; k++) {
		if (!strcmp(others[k], name))
			continue;
		struct gsc_contour *co = fixture_shape(others[k], 0, 1.5, 256, 256, 0, NULL);
		dother[no++] = fixture_desc(co, &dopt);
		gsc_contour_free(co);
	}
	/* Self-match: 0. */
	assert_near(fixture_cost(d0, d0, &mopt, NULL), 0, 1e-9);
	struct {
		double rot, scale, cx, cy;
	} t[] = {
		{0, 1.5, 200, 300},   /* translation */
		{90, 1.5, 256, 256},  /* rotations, rendered */
		{180, 1.5, 256, 256},
		{270, 1.5, 256, 256},
		{33, 1.5, 256, 256},
		{-71, 1.5, 256, 256},
		{0, 0.75, 256, 256},  /* scale 0.5x and 2x of the reference */
		{0, 3.0, 256, 256},
		{123, 0.9, 240, 260},
	};
	for (size_t k = 0; k < sizeof t / sizeof t[0]; k++) {
		struct gsc_contour *c = fixture_shape(name, t[k].rot, t[k].scale,
						      t[k].cx, t[k].cy, 0, NULL);
		struct gsc_desc *d = fixture_desc(c, &dopt);
		double r = relcost(d0, d, dother, no);
		printf("kind %d %s rot %g scale %g at (%g,%g): cost / nearest other %.4f\n",
		       (int)dopt.kind, name, t[k].rot, t[k].scale, t[k].cx, t[k].cy, r);
		check(r < tol);
		gsc_desc_free(d);
		gsc_contour_free(c);
	}
	/* Starting point: the same contour rotated in index. */
	struct gsc_contour *cs = gsc_contour_copy(c0);
	require(cs);
	for (size_t i = 0; i < c0->n; i++)
		cs->p[i] = c0->p[(i + c0->n / 3) % c0->n];
	struct gsc_desc *ds = fixture_desc(cs, &dopt);
	double rs = relcost(d0, ds, dother, no);
	printf("kind %d %s starting point moved by n/3: %.4f\n", (int)dopt.kind, name, rs);
	check(rs < tol);
	/* Sampling density: 100 vs 200 points.  The curvature descriptors
	 * are sampled from the same signal, so at equal arc positions (every
	 * second point of the dense one) they agree; shape context counts
	 * points, so it is compared by cost. */
	struct gsc_desc_opts o2 = dopt;
	o2.n_points = 200;
	struct gsc_desc *dd = fixture_desc(c0, &o2);
	if (dopt.kind == GSC_DESC_GSC || dopt.kind == GSC_DESC_CMAP) {
		double md = 0;
		for (size_t i = 0; i < d0->n; i++)
			for (size_t k = 0; k < d0->dim; k++)
				md = fmax(md, fabs(d0->v[i * d0->dim + k] -
						   dd->v[2 * i * dd->dim + k]));
		printf("kind %d %s density 100 vs 200: max descriptor difference %.2e\n",
		       (int)dopt.kind, name, md);
		check(md < 1e-4);
	} else {
		struct gsc_desc *sub = fixture_desc(c0, &dopt);
		/* Every second point of the dense descriptor, as a 100-point one. */
		for (size_t i = 0; i < sub->n; i++)
			memcpy(sub->v + i * sub->dim, dd->v + 2 * i * dd->dim,
			       sub->dim * sizeof *sub->v);
		double r = relcost(d0, sub, dother, no);
		printf("kind %d %s density 100 vs 200: %.4f\n", (int)dopt.kind, name, r);
		check(r < tol);
		gsc_desc_free(sub);
	}
	gsc_desc_free(dd);
	gsc_desc_free(ds);
	gsc_contour_free(cs);
	gsc_desc_free(d0);
	for (size_t k = 0; k < no; k++)
		gsc_desc_free(dother[k]);
	gsc_contour_free(c0);
}

/* Two copies of shape name that a pooled summary should place next to
 * the shape itself (drawn at 0 degrees, scale 1.5, 256 x 256): the same
 * contour started a third of the way round, and the shape rotated 33
 * degrees, scaled 1.2 and drawn on 240 x 260; moved_how says which. */
static const char *const moved_how[2] = {"started n/3 on", "rotated 33 and scaled"};

static void
moved_copies(const char *name, struct gsc_contour *copy[2])
{
	struct gsc_contour *c0 = fixture_shape(name, 0, 1.5, 256, 256, 0, NULL);
	copy[0] = gsc_contour_copy(c0);
	require(copy[0]);
	for (size_t j = 0; j < c0->n; j++)
		copy[0]->p[j] = c0->p[(j + c0->n / 3) % c0->n];
	gsc_contour_free(c0);
	copy[1] = fixture_shape(name, 33, 1.2, 240, 260, 0, NULL);
}

static double
pool_dist(const float *a, const float *b, size_t n)
{
	double s = 0;
	for (size_t k = 0; k < n; k++)
		s += ((double)a[k] - b[k]) * ((double)a[k] - b[k]);
	return s;
}

/* The pooled vectors: their lengths, the first pooling's layout inside
 * the spectral one, and their invariances.  Each shape is rendered rotated
 * and rescaled, and its contour started a third of the way round; each of
 * these copies must pool nearest to its own original among the others, at
 * most half as far as the nearest other shape's.  The harmonics' phases
 * move with the starting point: a spectral vector that kept them (the real
 * parts, say) fails this. */
static void
test_pool(void)
{
	struct gsc_desc_opts o;
	struct gsc_err err;
	enum { NSH = sizeof others / sizeof others[0], MAXP = 512 };
	static const enum gsc_desc_kind kinds[] = {GSC_DESC_GSC, GSC_DESC_SC, GSC_DESC_CMAP,
						   GSC_DESC_GSCSC};
	for (size_t k = 0; k < 4; k++)
		for (int p = 0; p < 2; p++) {
			gsc_desc_opts_init(&o);
			o.kind = kinds[k];
			o.pooling = p ? GSC_POOLING_SPECTRAL : GSC_POOLING_QUANTILES;
			struct gsc_contour *c = fixture_shape("L", 0, 1.5, 256, 256, 0, NULL);
			struct gsc_desc *d = fixture_desc(c, &o);
			assert_eq(gsc_desc_opts_pool_dim(&o), gsc_desc_pool_dim_with(d, o.pooling));
			gsc_desc_free(d);
			gsc_contour_free(c);
		}
	gsc_desc_opts_init(&o);
	struct gsc_desc *orig[NSH];
	float pq[NSH][MAXP], ps[NSH][MAXP];
	size_t nq, ns;
	for (size_t i = 0; i < NSH; i++) {
		struct gsc_contour *c = fixture_shape(others[i], 0, 1.5, 256, 256, 0, NULL);
		orig[i] = fixture_desc(c, &o);
		gsc_contour_free(c);
		nq = gsc_desc_pool_dim_with(orig[i], GSC_POOLING_QUANTILES);
		ns = gsc_desc_pool_dim_with(orig[i], GSC_POOLING_SPECTRAL);
		require(nq <= MAXP && ns <= MAXP);
		assert_eq(gsc_desc_pool_with(orig[i], GSC_POOLING_QUANTILES, pq[i], &err), 0);
		assert_eq(gsc_desc_pool_with(orig[i], GSC_POOLING_SPECTRAL, ps[i], &err), 0);
	}
	/* gsc+sc with both shape contexts: 16 geodesic channels (5 quantiles
	 * and 3 harmonics each), the 60 bins of the first shape context (a
	 * mean and a harmonic each); the first pooling's quantiles lead both,
	 * up to the block's scale. */
	assert_eq(nq, 16 * 5 + 120);
	assert_eq(ns, 16 * (5 + 3) + 60 * 2);
	assert_eq(gsc_desc_pool_dim(orig[0]), ns);
	double scale = ps[0][0] / pq[0][0];
	check(scale > 0);
	for (size_t j = 0; j < 16 * 5; j++)
		assert_near(ps[0][j], scale * pq[0][j], 1e-5 * (1 + fabs(ps[0][j])));
	float def[MAXP];
	assert_eq(gsc_desc_pool(orig[0], def, &err), 0);
	check(!memcmp(def, ps[0], ns * sizeof *def));
	for (size_t i = 0; i < NSH; i++) {
		struct gsc_contour *copies[2];
		moved_copies(others[i], copies);
		for (int t = 0; t < 2; t++) {
			struct gsc_desc *d = fixture_desc(copies[t], &o);
			for (int p = 0; p < 2; p++) {
				float v[MAXP];
				enum gsc_pooling pl = p ? GSC_POOLING_SPECTRAL : GSC_POOLING_QUANTILES;
				size_t n = p ? ns : nq;
				assert_eq(gsc_desc_pool_with(d, pl, v, &err), 0);
				double self = pool_dist(v, p ? ps[i] : pq[i], n), near = INFINITY;
				for (size_t j = 0; j < NSH; j++)
					if (j != i)
						near = fmin(near, pool_dist(v, p ? ps[j] : pq[j], n));
				printf("pooling %s: %s %s: own %.4g, nearest other %.4g\n",
				       p ? "spectral" : "quantiles", others[i],
				       moved_how[t], self, near);
				check(self < 0.5 * near);
			}
			gsc_desc_free(d);
		}
		gsc_contour_free(copies[0]);
		gsc_contour_free(copies[1]);
	}
	for (size_t i = 0; i < NSH; i++)
		gsc_desc_free(orig[i]);
	o.pooling = (enum gsc_pooling)2;
	assert_eq(gsc_desc_opts_check(&o, &err), GSC_ERANGE);
}

/* The shape contexts' spectrum: its length by layout, the attached copy
 * the same as a computed one, unchanged (to rounding) by a circular shift
 * of the rows, and close for a copy started elsewhere or rotated and
 * scaled, against the nearest other shape. */
static void
test_spectrum(void)
{
	struct gsc_desc_opts o;
	struct gsc_err err;
	enum { NSH = sizeof others / sizeof others[0], MAXS = 512 };
	static const enum gsc_desc_kind kinds[] = {GSC_DESC_GSC, GSC_DESC_SC, GSC_DESC_CMAP};
	struct gsc_contour *c = fixture_shape("L", 0, 1.5, 256, 256, 0, NULL);
	for (size_t k = 0; k < 3; k++) {
		gsc_desc_opts_init(&o);
		o.kind = kinds[k];
		struct gsc_desc *d = fixture_desc(c, &o);
		assert_eq(gsc_desc_spectrum_dim(d), 0);
		check(d->spec == NULL && d->nspec == 0);
		gsc_desc_free(d);
	}
	gsc_desc_opts_init(&o);
	o.sc_dist = GSC_SC_EUCLID;
	struct gsc_desc *d1 = fixture_desc(c, &o);
	assert_eq(gsc_desc_spectrum_dim(d1), 3 * 60);
	gsc_desc_free(d1);
	gsc_contour_free(c);
	gsc_desc_opts_init(&o);
	struct gsc_desc *orig[NSH];
	float sp[NSH][MAXS];
	size_t m = 0;
	for (size_t i = 0; i < NSH; i++) {
		struct gsc_contour *ci = fixture_shape(others[i], 0, 1.5, 256, 256, 0, NULL);
		orig[i] = fixture_desc(ci, &o);
		gsc_contour_free(ci);
		m = gsc_desc_spectrum_dim(orig[i]);
		assert_eq(m, 3 * 120);
		assert_eq(gsc_desc_spectrum(orig[i], sp[i], &err), 0);
		require(orig[i]->spec && orig[i]->nspec == m);
		check(!memcmp(orig[i]->spec, sp[i], m * sizeof *sp[i]));
	}
	/* Rows shifted by a third: only the harmonics' phases change. */
	struct gsc_desc *d = orig[0];
	size_t n = d->n, dim = d->dim;
	float *v0 = malloc(n * dim * sizeof *v0), sh[MAXS];
	require(v0);
	memcpy(v0, d->v, n * dim * sizeof *v0);
	for (size_t i = 0; i < n; i++)
		memcpy(d->v + i * dim, v0 + ((i + n / 3) % n) * dim, dim * sizeof *v0);
	assert_eq(gsc_desc_spectrum(d, sh, &err), 0);
	double worst = 0;
	for (size_t k = 0; k < m; k++)
		worst = fmax(worst, fabs(sh[k] - sp[0][k]) / (1e-3 + fabs(sp[0][k])));
	printf("spectrum: rows shifted by n/3: largest relative change %.2g\n", worst);
	check(worst < 1e-3);
	memcpy(d->v, v0, n * dim * sizeof *v0);
	free(v0);
	for (size_t i = 0; i < NSH; i++) {
		struct gsc_contour *copies[2];
		moved_copies(others[i], copies);
		for (int t = 0; t < 2; t++) {
			struct gsc_desc *dc = fixture_desc(copies[t], &o);
			double self = pool_dist(dc->spec, sp[i], m), near = INFINITY;
			for (size_t j = 0; j < NSH; j++)
				if (j != i)
					near = fmin(near, pool_dist(dc->spec, sp[j], m));
			printf("spectrum: %s %s: own %.4g, nearest other %.4g\n", others[i],
			       moved_how[t], self, near);
			/* A star's and a cross's bins repeat 5 and 4 times round
			 * the contour: their first three harmonics are near zero
			 * (the spectrum tells them from neither each other nor
			 * another such shape, only from the rest), so they are held
			 * to the scale of unrelated shapes (about one) instead. */
			if (!strcmp(others[i], "star") || !strcmp(others[i], "cross"))
				check(self < 0.1);
			else
				check(self < 0.5 * near);
			gsc_desc_free(dc);
		}
		gsc_contour_free(copies[0]);
		gsc_contour_free(copies[1]);
	}
	for (size_t i = 0; i < NSH; i++)
		gsc_desc_free(orig[i]);
}

/* Exact transforms of the point list leave the descriptor unchanged. */
static void
test_exact_transforms(void)
{
	/* The curvature descriptor is exact under similarity transforms; the
	 * shape context's hard bins let a point on a bin edge fall either
	 * side, so it is held to the cost test above. */
	dopt.kind = GSC_DESC_GSC;
	struct gsc_contour *c = fixture_shape("mushroom", 0, 1, 256, 256, 0, NULL);
	struct gsc_desc *d0 = fixture_desc(c, &dopt);
	struct gsc_contour *t = gsc_contour_copy(c);
	require(t);
	double a = 0.7, s = 1.7;
	for (size_t i = 0; i < c->n; i++) {
		double x = c->p[i].x, y = c->p[i].y;
		t->p[i].x = s * (x * cos(a) + y * sin(a)) + 1000;
		t->p[i].y = s * (-x * sin(a) + y * cos(a)) - 50;
	}
	struct gsc_desc *d1 = fixture_desc(t, &dopt);
	double md = 0;
	for (size_t k = 0; k < d0->n * d0->dim; k++)
		md = fmax(md, fabs(d0->v[k] - d1->v[k]));
	printf("exact similarity transform: max descriptor difference %.2e\n", md);
	check(md < 1e-3);
	/* Orientation: the reversed (clockwise) input gives the same
	 * descriptors, since compute orients the contour itself. */
	gsc_contour_reverse(t);
	struct gsc_desc *d2 = fixture_desc(t, &dopt);
	check(fixture_cost(d0, d2, &mopt, NULL) < 0.05 * d0->n);
	gsc_desc_free(d0);
	gsc_desc_free(d1);
	gsc_desc_free(d2);
	gsc_contour_free(c);
	gsc_contour_free(t);
}

static void
test_layout(void)
{
	struct gsc_desc_opts o;
	gsc_desc_opts_init(&o);
	o.kind = GSC_DESC_GSC;
	double e[33];
	o.bins = GSC_BINS_EXP;
	o.n_bins = 4;
	/* widths 1, 2, 4, 8 of 15, reaching half the perimeter */
	struct gsc_contour *c = fixture_shape("star", 0, 1, 256, 256, 0, NULL);
	o.form = GSC_FORM_TWOSIDED;
	struct gsc_desc *d = fixture_desc(c, &o);
	assert_eq(d->dim, 8);
	assert_eq(d->n, 100);
	/* The mirror row swaps forward and backward halves. */
	float m[8];
	gsc_desc_mirror_row(d, d->v, m);
	assert_near(m[0], d->v[4], 0);
	assert_near(m[4], d->v[0], 0);
	/* The ring form is the mean of the two sides. */
	o.form = GSC_FORM_RING;
	struct gsc_desc *r = fixture_desc(c, &o);
	assert_eq(r->dim, 4);
	for (size_t i = 0; i < 100; i++)
		for (size_t b = 0; b < 4; b++)
			assert_near(r->v[i * 4 + b],
				    0.5 * (d->v[i * 8 + b] + d->v[i * 8 + 4 + b]), 1e-5);
	/* The outermost bins of the two sides cover the same half-perimeter
	 * pair; on the whole contour the mean of a bin over all points is the
	 * mean of the signal, whatever the bin. */
	double m0 = 0, m3 = 0;
	for (size_t i = 0; i < 100; i++) {
		m0 += d->v[i * 8 + 0];
		m3 += d->v[i * 8 + 3];
	}
	assert_near(m0 / 100, m3 / 100, 0.02);
	gsc_desc_free(d);
	gsc_desc_free(r);
	(void)e;
	gsc_contour_free(c);
}

static void
test_options(void)
{
	struct gsc_desc_opts o;
	struct gsc_err err;
	gsc_desc_opts_init(&o);
	assert_eq(gsc_desc_opts_check(&o, &err), 0);
	o.w = 2;
	assert_eq(gsc_desc_opts_check(&o, &err), GSC_ERANGE);
	check(strstr(err.msg, "w = 2") != NULL);
	gsc_desc_opts_init(&o);
	o.n_points = 5;
	assert_eq(gsc_desc_opts_check(&o, &err), GSC_ERANGE);
	gsc_desc_opts_init(&o);
	o.n_bins = 0;
	assert_eq(gsc_desc_opts_check(&o, &err), GSC_ERANGE);
	gsc_desc_opts_paper(&o);
	assert_eq(gsc_desc_opts_check(&o, &err), 0);
	assert_eq(o.thresh, GSC_THRESH_HYST);
	assert_eq(o.cprime, GSC_CPRIME_MAX);
	assert_eq(o.form, GSC_FORM_RING);
	assert_eq(o.bins, GSC_BINS_REPEAT);
	/* Every boundary pixel: n = the traced contour's length. */
	gsc_desc_opts_init(&o);
	o.n_points = 0;
	struct gsc_contour *c = fixture_shape("ellipse", 0, 1, 256, 256, 0, NULL);
	struct gsc_desc *d = fixture_desc(c, &o);
	assert_eq(d->n, c->n);
	gsc_desc_free(d);
	/* A contour too small to sample. */
	struct gsc_contour *tiny = gsc_contour_new(3);
	tiny->p[0] = (struct gsc_point){0, 0};
	tiny->p[1] = (struct gsc_point){0, 0};
	tiny->p[2] = (struct gsc_point){0, 0};
	gsc_desc_opts_init(&o);
	assert_eq(gsc_desc_compute(tiny, &o, &d, &err), GSC_ESMALL);
	check(d == NULL);
	gsc_contour_free(tiny);
	gsc_contour_free(c);
}

/* The stored-parameter text (issue 7, item 15): a key it lacks takes its
 * first-version value, an unknown key is a newer writer's (GSC_ESCHEMA),
 * values are parsed strictly (integers as integers, in range). */
/* A closed polygon of n points on a circle (radius r) or along a w x h
 * rectangle's boundary. */
static struct gsc_contour *
thick_shape(int rect, double r, double w, double h, size_t n)
{
	struct gsc_contour *c = gsc_contour_new(n);
	require(c);
	double per = 2 * (w + h);
	for (size_t i = 0; i < n; i++) {
		double t = (double)i / (double)n;
		if (!rect) {
			c->p[i].x = 256 + r * cos(2 * M_PI * t);
			c->p[i].y = 256 + r * sin(2 * M_PI * t);
			continue;
		}
		double u = t * per, x, y;
		if (u < w)
			x = u, y = 0;
		else if (u < w + h)
			x = w, y = u - w;
		else if (u < 2 * w + h)
			x = w - (u - w - h), y = h;
		else
			x = 0, y = h - (u - 2 * w - h);
		c->p[i].x = 100 + x;
		c->p[i].y = 100 + y;
	}
	return c;
}

/* The local-thickness channels (desc.c): on a circle both are its
 * diameter; along a 300 x 30 bar the chord and the disc see the width at
 * the middle of a long side, and at the middle of a short side the chord
 * sees the length while the disc still sees the width; the values are
 * scale-free, a mirrored row keeps them, and off drops them. */
static void
test_thickness(void)
{
	struct gsc_desc_opts o;
	struct gsc_err err;
	gsc_desc_opts_init(&o);
	assert_eq(o.thickness, 1);
	double circle = log(2 / sqrt(M_PI) + 1e-3);
	for (int k = 0; k < 2; k++) {
		struct gsc_contour *c = thick_shape(0, k ? 200 : 20, 0, 0, 400);
		struct gsc_desc *d = fixture_desc(c, &o);
		assert_eq(d->thick, 2);
		double worst = 0;
		for (size_t i = 0; i < d->n; i++)
			for (size_t j = 16; j < 18; j++)
				worst = fmax(worst, fabs(d->v[i * d->dim + j] - circle));
		printf("circle of radius %d: thickness channels within %.4f of log(2 / sqrt(pi))\n",
		       k ? 200 : 20, worst);
		check(worst < 0.01);
		gsc_desc_free(d);
		gsc_contour_free(c);
	}
	struct gsc_contour *bar = thick_shape(1, 0, 300, 30, 660);
	struct gsc_desc *d = fixture_desc(bar, &o);
	double ra = sqrt(300.0 * 30), side = -1, end = -1;
	for (size_t i = 0; i < d->n; i++) {
		const float *r = d->v + i * d->dim;
		double x = d->p[i].x - 100, y = d->p[i].y - 100;
		if (fabs(x - 150) < 2 && (fabs(y) < 1e-9 || fabs(y - 30) < 1e-9)) {
			assert_near(r[16], log(30 / ra + 1e-3), 0.05);
			assert_near(r[17], log(30 / ra + 1e-3), 0.05);
			side = r[16];
		}
		if (fabs(y - 15) < 2 && (fabs(x) < 1e-9 || fabs(x - 300) < 1e-9)) {
			assert_near(r[16], log(300 / ra + 1e-3), 0.05);
			assert_near(r[17], log(30 / ra + 1e-3), 0.1);
			end = r[16];
		}
	}
	printf("300 x 30 bar: chord %.3f at a long side's middle, %.3f at an end's\n", side, end);
	check(side < 0 && end > 0);
	/* The mirror image's row: the same thickness. */
	float m[138];
	assert_eq(d->dim, 138);
	gsc_desc_mirror_row(d, d->v, m);
	assert_near(m[16], d->v[16], 0);
	assert_near(m[17], d->v[17], 0);
	assert_near(m[0], d->v[8], 0);
	/* Fields that disagree: one channel, or thickness on a shape context. */
	d->thick = 1;
	assert_eq(gsc_desc_check(d, &err), GSC_EFORMAT);
	d->thick = 2;
	d->kind = GSC_DESC_SC;
	assert_eq(gsc_desc_check(d, &err), GSC_EFORMAT);
	d->kind = GSC_DESC_GSCSC;
	assert_eq(gsc_desc_check(d, &err), 0);
	gsc_desc_free(d);
	o.thickness = 0;
	d = fixture_desc(bar, &o);
	assert_eq(d->thick, 0);
	assert_eq(d->dim, 136);
	gsc_desc_free(d);
	o.thickness = 2;
	assert_eq(gsc_desc_opts_check(&o, &err), GSC_ERANGE);
	gsc_contour_free(bar);
	/* A part of zero width (a 40 x 40 square with a spur out and back
	 * along one line, y = 120 from x = 140 to 170) is thin: its chord
	 * is the floor, not the far side of the square or the cap. */
	static const double sq[][2] = {{100, 100}, {140, 100}, {140, 120}, {170, 120},
				       {140, 120}, {140, 140}, {100, 140}};
	struct gsc_contour *sp = gsc_contour_new(7);
	require(sp);
	for (size_t i = 0; i < 7; i++) {
		sp->p[i].x = sq[i][0];
		sp->p[i].y = sq[i][1];
	}
	o.thickness = 1;
	d = fixture_desc(sp, &o);
	size_t on = 0;
	double worst = -1e9;
	for (size_t i = 0; i < d->n; i++)
		if (fabs(d->p[i].y - 120) < 1e-9 && d->p[i].x > 145 && d->p[i].x < 165) {
			worst = fmax(worst, d->v[i * d->dim + 16]);
			on++;
		}
	printf("zero-width spur: %zu points, chord at most %.3f\n", on, worst);
	check(on >= 4);
	check(worst < -3);
	gsc_desc_free(d);
	gsc_contour_free(sp);
}

static void
test_params_text(void)
{
	struct gsc_desc_opts o, d;
	struct gsc_err err;
	char buf[1024];
	gsc_desc_opts_init(&d);
	d.n_bins = 6;
	d.w = 4;
	gsc_desc_opts_format(&d, buf, sizeof buf);
	assert_eq(gsc_desc_opts_parse(buf, &o, &err), 0);
	assert_eq(gsc_desc_opts_diff(&o, &d, NULL, 0), 0);
	/* The shape-context distance: written when it is not the first
	 * version's (euclid) and the kind has a shape context. */
	check(strstr(buf, " scdist=both") != NULL);
	assert_eq(o.sc_dist, GSC_SC_BOTH);
	/* The inner-distance nodes likewise (the first version used 256). */
	check(strstr(buf, " scnodes=64") != NULL);
	assert_eq(o.inner_nodes, 64);
	d.sc_dist = GSC_SC_INNER;
	gsc_desc_opts_format(&d, buf, sizeof buf);
	check(strstr(buf, " scdist=inner") != NULL);
	assert_eq(gsc_desc_opts_parse(buf, &o, &err), 0);
	assert_eq(o.sc_dist, GSC_SC_INNER);
	d.sc_dist = GSC_SC_EUCLID;
	gsc_desc_opts_format(&d, buf, sizeof buf);
	check(strstr(buf, "scdist") == NULL);
	d.sc_dist = GSC_SC_BOTH;
	d.kind = GSC_DESC_GSC;
	gsc_desc_opts_format(&d, buf, sizeof buf);
	check(strstr(buf, "scdist") == NULL);
	/* Thickness: written when on (the first version had none) and the
	 * kind is gsc+sc; a text without it reads as off, and the diff
	 * names it. */
	gsc_desc_opts_init(&d);
	gsc_desc_opts_format(&d, buf, sizeof buf);
	check(strstr(buf, " thickness=1") != NULL);
	assert_eq(gsc_desc_opts_parse(buf, &o, &err), 0);
	assert_eq(o.thickness, 1);
	o.thickness = 0;
	char dbuf[256];
	assert_eq(gsc_desc_opts_diff(&o, &d, dbuf, sizeof dbuf), 1);
	check(strstr(dbuf, "thickness") != NULL);
	assert_eq(gsc_desc_opts_parse("thickness=2", &o, &err), GSC_EFORMAT);
	d.kind = GSC_DESC_SC;
	gsc_desc_opts_format(&d, buf, sizeof buf);
	check(strstr(buf, "thickness") == NULL);
	gsc_desc_opts_init(&d);
	gsc_desc_opts_format(&d, buf, sizeof buf);
	/* The pooling likewise (the first version's was the quantiles). */
	check(strstr(buf, " pooling=spectral") != NULL);
	d.pooling = GSC_POOLING_QUANTILES;
	gsc_desc_opts_format(&d, buf, sizeof buf);
	check(strstr(buf, "pooling") == NULL);
	assert_eq(gsc_desc_opts_parse(buf, &o, &err), 0);
	assert_eq(o.pooling, GSC_POOLING_QUANTILES);
	d.pooling = GSC_POOLING_SPECTRAL;
	/* The difference of two options names a key that only one side's
	 * text holds (a first-version value is not written): it was once
	 * missed, which let a writer of one pooling into a store of the
	 * other. */
	struct gsc_desc_opts a, b;
	char diff[256];
	gsc_desc_opts_init(&b);
	a = b;
	a.pooling = GSC_POOLING_QUANTILES;
	assert_eq(gsc_desc_opts_diff(&a, &b, diff, sizeof diff), 1);
	check(!strcmp(diff, "pooling: quantiles vs spectral"));
	a = b;
	a.sc_dist = GSC_SC_EUCLID;
	check(gsc_desc_opts_diff(&a, &b, diff, sizeof diff) >= 1);
	check(strstr(diff, "scdist: euclid vs both") != NULL);
	a = b;
	a.inner_nodes = 256;
	assert_eq(gsc_desc_opts_diff(&b, &a, diff, sizeof diff), 1);
	check(!strcmp(diff, "scnodes: 64 vs 256"));
	/* What the text does not hold is no difference: the inner nodes of a
	 * Euclidean-only shape context. */
	a.sc_dist = b.sc_dist = GSC_SC_EUCLID;
	assert_eq(gsc_desc_opts_diff(&a, &b, diff, sizeof diff), 0);
	/* Missing keys: the first version's values. */
	assert_eq(gsc_desc_opts_parse("nbins=6", &o, &err), 0);
	assert_eq(o.pooling, GSC_POOLING_QUANTILES);
	assert_eq(o.thickness, 0);
	assert_eq(o.sc_dist, GSC_SC_EUCLID);
	assert_eq(o.inner_nodes, 256);
	assert_eq(o.n_bins, 6);
	assert_eq(o.kind, GSC_DESC_GSCSC);
	assert_eq(o.n_points, 100);
	assert_eq(o.form, GSC_FORM_TWOSIDED);
	assert_near(o.unit, 0.3, 0);
	assert_eq(gsc_desc_opts_parse("", &o, &err), 0);
	assert_eq(o.n_bins, 8);
	/* Unknown keys and bad values. */
	assert_eq(gsc_desc_opts_parse("kind=gsc quant=8", &o, &err), GSC_ESCHEMA);
	check(strstr(err.msg, "quant") && strstr(err.msg, "newer"));
	static const char *const bad[] = {
		"points=-1", "points=+100", "points=1e2", "points=99999999999999999999",
		"points=5000", "w=9", "nbins=0", "nbins=33", "clip_pos=2", "unit=nan",
		"unit=inf", "unit=0", "clip=1e309", "cprime=const:x", "cprime=pctl:101",
		"kind=gsc kind=sc", "form=round", "tau=-1", "points", "signal=0x10",
		"scdist=manhattan", "scdist=", "scdist=both scdist=inner",
		"scnodes=7", "scnodes=257", "scnodes=x", "scnodes=50 scnodes=50",
		"pooling=mean", "pooling=", "pooling=spectral pooling=quantiles",
	};
	for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
		int rc = gsc_desc_opts_parse(bad[k], &o, &err);
		if (rc != GSC_EFORMAT)
			fprintf(stderr, "  parse '%s' gave %d\n", bad[k], rc);
		assert_eq(rc, GSC_EFORMAT);
	}
}

/* What a descriptor refuses (issue 7, items 8 and 10): points out of
 * range, a contour too small or too far out, more boundary pixels than
 * points = 0 allows; what it computes is finite. */
static void
test_limits(void)
{
	struct gsc_desc_opts o;
	struct gsc_desc *d = NULL;
	struct gsc_err err;
	gsc_desc_opts_init(&o);
	o.n_points = GSC_DESC_MAX_POINTS + 1;
	assert_eq(gsc_desc_opts_check(&o, &err), GSC_ERANGE);
	check(strstr(err.msg, "4096") != NULL);
	o.n_points = 100;
	o.unit = 1e308;
	assert_eq(gsc_desc_opts_check(&o, &err), GSC_ERANGE);
	gsc_desc_opts_init(&o);

	/* A circle of 64 points with one spike point at distance d. */
	struct gsc_contour *c = gsc_contour_new(64);
	require(c);
	const double spike[] = {1e22, 1e200, 2e6, 999999, 1e5};
	const int want[] = {GSC_ERANGE, GSC_ERANGE, GSC_ERANGE, 0, 0};
	for (size_t k = 0; k < sizeof spike / sizeof spike[0]; k++) {
		for (size_t i = 0; i < 64; i++)
			c->p[i] = (struct gsc_point){50 + 20 * cos(2 * M_PI * (double)i / 64),
						     50 + 20 * sin(2 * M_PI * (double)i / 64)};
		c->p[0].y = spike[k];
		int rc = gsc_desc_compute(c, &o, &d, &err);
		assert_eq(rc, want[k]);
		if (!rc) {
			for (size_t i = 0; i < d->n * d->dim; i++)
				if (!isfinite(d->v[i])) {
					check(0);
					break;
				}
			/* and the match of it with itself is finite, 0 */
			struct gsc_match_opts mo;
			gsc_match_opts_init(&mo);
			for (int m = GSC_MATCHING_BEST; m <= GSC_MATCHING_DP; m++) {
				mo.matching = (enum gsc_matching)m;
				double cost = fixture_cost(d, d, &mo, NULL);
				check(isfinite(cost) && fabs(cost) < 1e-6);
			}
		}
		gsc_desc_free(d);
		d = NULL;
	}
	/* NaN and a vanishingly small shape. */
	c->p[5].x = NAN;
	assert_eq(gsc_desc_compute(c, &o, &d, &err), GSC_ERANGE);
	for (size_t i = 0; i < 64; i++)
		c->p[i] = (struct gsc_point){1e-300 * cos(2 * M_PI * (double)i / 64),
					     1e-300 * sin(2 * M_PI * (double)i / 64)};
	assert_eq(gsc_desc_compute(c, &o, &d, &err), GSC_ESMALL);
	check(strstr(err.msg, "too small") != NULL);
	gsc_contour_free(c);

	/* points = 0 on a contour of more points than allowed. */
	c = gsc_contour_new(GSC_DESC_MAX_POINTS + 1);
	require(c);
	for (size_t i = 0; i < c->n; i++)
		c->p[i] = (struct gsc_point){500 * cos(2 * M_PI * (double)i / (double)c->n),
					     500 * sin(2 * M_PI * (double)i / (double)c->n)};
	o.n_points = 0;
	assert_eq(gsc_desc_compute(c, &o, &d, &err), GSC_ERANGE);
	check(strstr(err.msg, "points = N") != NULL);
	o.n_points = 100;
	assert_eq(gsc_desc_compute(c, &o, &d, &err), 0);
	gsc_desc_free(d);
	gsc_contour_free(c);
}

/* The inner-distance shape context (sc.c).  On a convex polygon every
 * point sees every other, so the inner distances and angles are the
 * Euclidean ones and the two histograms agree; on a bent shape they do
 * not.  With both, the row holds the Euclidean one, then the inner one,
 * and the mirror turns each. */
static void
test_inner(void)
{
	struct gsc_desc_opts o;
	struct gsc_contour *poly;
	struct gsc_contour *c = fixture_shape("ellipse", 20, 1.5, 256, 256, 0, &poly);
	gsc_desc_opts_init(&o);
	assert_eq(o.sc_dist, GSC_SC_BOTH);
	o.kind = GSC_DESC_SC;
	o.sc_dist = GSC_SC_EUCLID;
	struct gsc_desc *e = fixture_desc(poly, &o);
	o.sc_dist = GSC_SC_INNER;
	struct gsc_desc *in = fixture_desc(poly, &o);
	o.sc_dist = GSC_SC_BOTH;
	struct gsc_desc *b = fixture_desc(poly, &o);
	assert_eq(e->dim, 60);
	assert_eq(in->dim, 60);
	assert_eq(b->dim, 120);
	assert_eq(b->split, 120);
	double diff = 0;
	for (size_t i = 0; i < e->n; i++)
		for (size_t k = 0; k < 60; k++) {
			diff = fmax(diff, fabs(e->v[i * 60 + k] - in->v[i * 60 + k]));
			assert_near(b->v[i * 120 + k], e->v[i * 60 + k], 0);
			assert_near(b->v[i * 120 + 60 + k], in->v[i * 60 + k], 0);
		}
	printf("convex polygon: inner vs Euclidean shape context, max difference %.2e\n", diff);
	assert_near(diff, 0, 1e-6);
	/* The mirror of a row of both mirrors each histogram. */
	float m[120], m1[60];
	gsc_desc_mirror_row(b, b->v, m);
	gsc_desc_mirror_row(e, e->v, m1);
	for (size_t k = 0; k < 60; k++)
		assert_near(m[k], m1[k], 0);
	gsc_desc_mirror_row(in, in->v, m1);
	for (size_t k = 0; k < 60; k++)
		assert_near(m[60 + k], m1[k], 0);
	gsc_desc_free(e);
	gsc_desc_free(in);
	gsc_desc_free(b);

	/* gsc+sc with both: the geodesic part, the two thickness channels,
	 * then 120 floats. */
	gsc_desc_opts_init(&o);
	struct gsc_desc *d = fixture_desc(c, &o);
	assert_eq(d->dim, 16 + 2 + 120);
	assert_eq(d->split, 18);
	assert_eq(d->thick, 2);
	struct gsc_err err;
	assert_eq(gsc_desc_check(d, &err), 0);
	d->split = 19;
	assert_eq(gsc_desc_check(d, &err), GSC_EFORMAT);
	d->split = 18;
	gsc_desc_free(d);
	o.sc_dist = GSC_SC_EUCLID;
	d = fixture_desc(c, &o);
	assert_eq(d->dim, 16 + 2 + 60);
	assert_eq(gsc_desc_opts_pool_dim(&o), gsc_desc_pool_dim(d));
	gsc_desc_free(d);
	o.sc_dist = GSC_SC_BOTH;
	assert_eq(gsc_desc_opts_dim(&o), 138);
	o.thickness = 0;
	assert_eq(gsc_desc_opts_dim(&o), 136);
	o.thickness = 1;
	o.sc_dist = (enum gsc_sc_dist)3;
	assert_eq(gsc_desc_opts_check(&o, &err), GSC_ERANGE);

	/* A bent part: the inner histograms differ from the Euclidean ones. */
	struct gsc_contour *l = fixture_shape("L-bent", 0, 1.5, 256, 256, 0, NULL);
	gsc_desc_opts_init(&o);
	o.kind = GSC_DESC_SC;
	o.sc_dist = GSC_SC_BOTH;
	d = fixture_desc(l, &o);
	diff = 0;
	for (size_t i = 0; i < d->n; i++)
		for (size_t k = 0; k < 60; k++)
			diff += fabs(d->v[i * 120 + k] - d->v[i * 120 + 60 + k]);
	printf("bent L: mean inner vs Euclidean histogram L1 difference %.3f\n", diff / (double)d->n);
	check(diff / (double)d->n > 0.1);
	gsc_desc_free(d);

	/* Every boundary pixel (n over the 256 nodes of the inner graph):
	 * on the traced ellipse the histograms stay close to the Euclidean
	 * ones, and the cost is that of the graph, not n^3. */
	o.n_points = 0;
	o.sc_dist = GSC_SC_BOTH;
	struct gsc_contour *big = fixture_shape("ellipse", 0, 4, 256, 256, 0, NULL);
	d = fixture_desc(big, &o);
	require(d->n > 256);
	diff = 0;
	for (size_t i = 0; i < d->n; i++)
		for (size_t k = 0; k < 60; k++)
			diff += fabs(d->v[i * 120 + k] - d->v[i * 120 + 60 + k]);
	printf("traced ellipse, %zu points: mean inner vs Euclidean L1 difference %.3f\n", d->n,
	       diff / (double)d->n);
	check(diff / (double)d->n < 0.1);
	gsc_desc_free(d);
	gsc_contour_free(big);
	gsc_contour_free(l);
	gsc_contour_free(c);
	gsc_contour_free(poly);
}

int
main(void)
{
	gsc_desc_opts_init(&dopt);
	gsc_match_opts_init(&mopt);
	/* The default (gsc+sc, order-preserving matching) first: its shape
	 * contexts carry the pixel noise of the tangent, and the inner one
	 * also that of the visibility at a rendered corner (the L at -71
	 * degrees: 0.36 with both shape contexts, 0.26 with the Euclidean
	 * one alone), so a copy is held to 0.4 of the nearest other shape. */
	test_invariances("L", 0.4);
	test_invariances("hand", 0.4);
	dopt.sc_dist = GSC_SC_EUCLID;
	test_invariances("L", 0.3);
	dopt.sc_dist = GSC_SC_INNER;
	test_invariances("hand", 0.4);
	gsc_desc_opts_init(&dopt);
	/* gsc alone: a transformed copy costs a small fraction of the nearest
	 * different shape. */
	dopt.kind = GSC_DESC_GSC;
	test_invariances("L", 0.25);
	test_invariances("mushroom", 0.25);
	test_invariances("hand", 0.25);
	/* The baselines keep rotation and scale invariance too, if less
	 * tightly (pixel noise in the tangent and in the raw curvature). */
	dopt.kind = GSC_DESC_SC;
	test_invariances("mushroom", 0.5);
	dopt.kind = GSC_DESC_CMAP;
	test_invariances("mushroom", 0.5);
	gsc_desc_opts_init(&dopt);
	test_exact_transforms();
	test_layout();
	test_inner();
	test_options();
	test_thickness();
	test_params_text();
	test_pool();
	test_spectrum();
	test_limits();
	return test_exit();
}
