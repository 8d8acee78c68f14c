/* test-match.c: correspondence (sections 3 and 3.2): self-match, the anchor
 * heuristic, symmetry and mirror options, and the bending experiment of
 * Fig. 1: on the L shape and its bent twin gsc recovers more true matches
 * than shape context. */
#include "fixture.h"
#include "gsc-shapegen.h"

/* Labels each descriptor point with the generator's u (nearest polygon
 * point), into u. */
static void
label_desc(const struct gsc_contour *poly, const struct gsc_desc *d, double *u)
{
	struct gsc_contour *c = gsc_contour_new(d->n);
	require(c);
	memcpy(c->p, d->p, d->n * sizeof *c->p);
	require(gsc_shapegen_label(poly, c) == 0);
	memcpy(u, c->u, d->n * sizeof *u);
	gsc_contour_free(c);
}

/* Share of A's points matched within tol (fraction of B's perimeter) of
 * their true match. */
static double
accuracy(const struct gsc_desc *a, const double *ua, const struct gsc_desc *b,
	 const double *ub, const uint32_t *to, double tol)
{
	double e[1000];
	size_t ok = 0;
	gsc_shapegen_match_errors(ua, a->n, ub, b->s, b->n, to, e);
	for (size_t i = 0; i < a->n; i++)
		ok += e[i] <= tol;
	return (double)ok / (double)a->n;
}

static double
bend_accuracy(enum gsc_desc_kind kind, enum gsc_sc_dist sd, const char *sa,
	      const char *sb, double rot)
{
	struct gsc_contour *pa, *pb;
	struct gsc_contour *ca = fixture_shape(sa, 0, 1.5, 256, 256, 0, &pa);
	struct gsc_contour *cb = fixture_shape(sb, rot, 1.3, 256, 256, 0, &pb);
	struct gsc_desc_opts o;
	struct gsc_match_opts mo;
	gsc_desc_opts_init(&o);
	gsc_match_opts_init(&mo);
	o.kind = kind;
	o.sc_dist = sd;
	struct gsc_desc *da = fixture_desc(ca, &o), *db = fixture_desc(cb, &o);
	double ua[1000], ub[1000];
	uint32_t to[1000];
	label_desc(pa, da, ua);
	label_desc(pb, db, ub);
	fixture_cost(da, db, &mo, to);
	double acc = accuracy(da, ua, db, ub, to, 0.05);
	gsc_desc_free(da);
	gsc_desc_free(db);
	gsc_contour_free(ca);
	gsc_contour_free(cb);
	gsc_contour_free(pa);
	gsc_contour_free(pb);
	return acc;
}

static void
test_self(void)
{
	struct gsc_contour *c = fixture_shape("mushroom-bent", 20, 1, 256, 256, 0, NULL);
	struct gsc_desc_opts o;
	struct gsc_match_opts mo;
	gsc_desc_opts_init(&o);
	for (int kind = 0; kind < 3; kind++) {
		o.kind = (enum gsc_desc_kind)kind;
		struct gsc_desc *d = fixture_desc(c, &o);
		uint32_t to[100];
		for (int mode = 0; mode < 2; mode++) {
			gsc_match_opts_init(&mo);
			mo.matching = (enum gsc_matching)mode;
			assert_near(fixture_cost(d, d, &mo, to), 0, 1e-6);
			size_t same = 0;
			for (size_t i = 0; i < d->n; i++)
				same += to[i] == i;
			printf("self-match kind %d mode %d: %zu of %zu identity\n",
			       kind, mode, same, d->n);
			assert_eq(same, d->n);
		}
		gsc_desc_free(d);
	}
	gsc_contour_free(c);
}

static void
test_options(void)
{
	struct gsc_contour *ca = fixture_shape("L", 0, 1, 256, 256, 0, NULL);
	struct gsc_contour *cb = fixture_shape("L-bent", 45, 1.2, 256, 256, 0, NULL);
	struct gsc_desc_opts o;
	struct gsc_match_opts mo;
	struct gsc_match_info info;
	struct gsc_err err;
	gsc_desc_opts_init(&o);
	gsc_match_opts_init(&mo);
	/* The proximity heuristic of section 3.2 and its options. */
	mo.matching = GSC_MATCHING_ANCHOR;
	struct gsc_desc *da = fixture_desc(ca, &o), *db = fixture_desc(cb, &o);
	struct gsc_match_ws *ws = gsc_match_ws_new();
	double ab, ba, c;
	/* Symmetric cost is symmetric. */
	mo.symmetric = 1;
	require(gsc_match(ws, da, db, &mo, &ab, NULL, NULL, &err) == 0);
	require(gsc_match(ws, db, da, &mo, &ba, NULL, NULL, &err) == 0);
	assert_near(ab, ba, 1e-6 * ab);
	/* Anchors: two distinct anchor pairs, the first the minimum of A_S. */
	require(gsc_match(ws, da, db, &mo, &c, NULL, &info, &err) == 0);
	assert_eq(info.n_anchors, 2);
	check(info.anchor_a[0] != info.anchor_a[1]);
	float *A = malloc(da->n * db->n * sizeof *A);
	require(A);
	require(gsc_match_dissim(da, db, A, &err) == 0);
	size_t amin = 0;
	for (size_t k = 0; k < da->n * db->n; k++)
		if (A[k] < A[amin])
			amin = k;
	assert_eq(info.anchor_a[0], amin / db->n);
	assert_eq(info.anchor_b[0], amin % db->n);
	/* Best match: the cost is the sum of the row minima of A_S (without
	 * the spectrum's factor, tested below). */
	mo.matching = GSC_MATCHING_BEST;
	mo.symmetric = 0;
	mo.spectrum_weight = 0;
	require(gsc_match(ws, da, db, &mo, &c, NULL, NULL, &err) == 0);
	double rows = 0;
	for (size_t i = 0; i < da->n; i++) {
		float m = A[i * db->n];
		for (size_t j = 1; j < db->n; j++)
			m = fminf(m, A[i * db->n + j]);
		rows += m;
	}
	assert_near(c, rows, 1e-4 * rows);
	/* Anchors add non-negative terms: never cheaper than best match. */
	double cb0 = c;
	mo.matching = GSC_MATCHING_ANCHOR;
	require(gsc_match(ws, da, db, &mo, &c, NULL, NULL, &err) == 0);
	check(c >= cb0);
	/* Mirror: a mirrored shape matches better with the mirror option. */
	struct gsc_contour *cm = gsc_contour_copy(ca);
	for (size_t i = 0; i < cm->n; i++)
		cm->p[i].x = 600 - cm->p[i].x;
	struct gsc_desc *dm = fixture_desc(cm, &o);
	double plain, mirrored;
	mo.mirror = 0;
	require(gsc_match(ws, da, dm, &mo, &plain, NULL, NULL, &err) == 0);
	mo.mirror = 1;
	require(gsc_match(ws, da, dm, &mo, &mirrored, NULL, &info, &err) == 0);
	printf("mirror image: cost %.4g plain, %.4g with --mirror\n", plain, mirrored);
	check(info.mirrored);
	/* Not 0: the mirrored contour starts elsewhere, so it is resampled
	 * at other points. */
	check(mirrored < 0.4 * plain);
	/* Thickness channels at weight 0 leave the cost of descriptors
	 * without them, bit for bit; at their weight they add to it. */
	gsc_match_opts_init(&mo);
	double with, w0, without;
	require(gsc_match(ws, da, db, &mo, &with, NULL, NULL, &err) == 0);
	mo.thick_weight = 0;
	require(gsc_match(ws, da, db, &mo, &w0, NULL, NULL, &err) == 0);
	o.thickness = 0;
	struct gsc_desc *ta = fixture_desc(ca, &o), *tb = fixture_desc(cb, &o);
	require(gsc_match(ws, ta, tb, &mo, &without, NULL, NULL, &err) == 0);
	printf("L vs bent L: cost %.4g with thickness, %.4g without\n", with, without);
	check(w0 == without);
	check(with > without);
	mo.thick_weight = -1;
	assert_eq(gsc_match(ws, da, db, &mo, &c, NULL, NULL, &err), GSC_ERANGE);
	check(strstr(err.msg, "thickness-weight") != NULL);
	gsc_desc_free(ta);
	gsc_desc_free(tb);
	o.thickness = 1;
	/* The spectrum's factor: the cost at weight w is the cost at 0 times
	 * 1 + w g, g the distance of the two spectra; a descriptor without
	 * its spectrum attached costs the same, bit for bit; a shape against
	 * itself has g = 0. */
	gsc_match_opts_init(&mo);
	check(mo.spectrum_weight > 0);
	double s0, s1, s2, self0, self1;
	mo.spectrum_weight = 0;
	require(gsc_match(ws, da, db, &mo, &s0, NULL, NULL, &err) == 0);
	require(gsc_match(ws, da, da, &mo, &self0, NULL, NULL, &err) == 0);
	mo.spectrum_weight = 2;
	require(gsc_match(ws, da, db, &mo, &s1, NULL, &info, &err) == 0);
	require(gsc_match(ws, da, da, &mo, &self1, NULL, NULL, &err) == 0);
	size_t m = gsc_desc_spectrum_dim(da);
	assert_eq(m, 360);
	double g = 0;
	for (size_t k = 0; k < m; k++)
		g += ((double)da->spec[k] - db->spec[k]) * ((double)da->spec[k] - db->spec[k]);
	g = sqrt(g);
	printf("L vs bent L: spectrum distance %.4g, cost %.4g -> %.4g at weight 2\n", g, s0, s1);
	check(g > 0);
	assert_near(s1, s0 * (1 + 2 * g), 1e-9 * s1);
	assert_near(info.cost, s1, 1e-9 * s1);
	check(self1 == self0);
	float *keep = db->spec;
	db->spec = NULL;
	require(gsc_match(ws, da, db, &mo, &s2, NULL, NULL, &err) == 0);
	check(s2 == s1);
	db->spec = keep;
	/* A bound that the plain cost beats only without the factor. */
	double bounded;
	require(gsc_match_bounded(ws, da, db, &mo, s1 * 1.01, &bounded, NULL, NULL, &err) == 0);
	check(bounded == s1);
	mo.spectrum_weight = -1;
	assert_eq(gsc_match(ws, da, db, &mo, &c, NULL, NULL, &err), GSC_ERANGE);
	check(strstr(err.msg, "spectrum-weight") != NULL);
	gsc_match_opts_init(&mo);
	/* Mismatched descriptors are refused. */
	o.kind = GSC_DESC_SC;
	struct gsc_desc *ds = fixture_desc(ca, &o);
	assert_eq(gsc_match(ws, da, ds, &mo, &c, NULL, NULL, &err), GSC_EINVAL);
	free(A);
	gsc_desc_free(ds);
	gsc_desc_free(dm);
	gsc_contour_free(cm);
	gsc_match_ws_free(ws);
	gsc_desc_free(da);
	gsc_desc_free(db);
	gsc_contour_free(ca);
	gsc_contour_free(cb);
}

/* Fig. 1: the bent L.  The mean over several placements of the twin, so
 * that one lucky rasterisation decides nothing. */
static void
test_bending(void)
{
	const char *pairs[][2] = {{"L", "L-bent"}, {"mushroom", "mushroom-bent"},
				  {"hand", "hand-bent"}};
	const double rots[] = {0, 30, 90, 150, 225, 300};
	const size_t nr = sizeof rots / sizeof rots[0];
	double si = 0, se = 0;
	for (size_t p = 0; p < 3; p++) {
		double g = 0, s = 0, m = 0, i = 0, d = 0;
		for (size_t r = 0; r < nr; r++) {
			const char *a = pairs[p][0], *b = pairs[p][1];
			double x = rots[r];
			g += bend_accuracy(GSC_DESC_GSC, GSC_SC_EUCLID, a, b, x) / nr;
			s += bend_accuracy(GSC_DESC_SC, GSC_SC_EUCLID, a, b, x) / nr;
			i += bend_accuracy(GSC_DESC_SC, GSC_SC_INNER, a, b, x) / nr;
			m += bend_accuracy(GSC_DESC_CMAP, GSC_SC_EUCLID, a, b, x) / nr;
			d += bend_accuracy(GSC_DESC_GSCSC, GSC_SC_BOTH, a, b, x) / nr;
		}
		printf("%s vs %s: within 5%% of the perimeter: gsc %.3f, sc %.3f, "
		       "inner sc %.3f, cmap %.3f, default %.3f\n",
		       pairs[p][0], pairs[p][1], g, s, i, m, d);
		if (p == 0)
			check(g > s);
		si += i;
		se += s;
	}
	/* Inner distances barely change when a part turns about its joint. */
	check(si > se);
}

/* Issue 7, items 6 to 8: out-of-range options are refused with their
 * range; descriptors with non-finite values, or values whose squares
 * overflow, give GSC_ERANGE in every matching mode (the DP used to abort
 * on assert(isfinite(occlusion))), never a non-finite cost. */
static void
test_hostile(void)
{
	struct gsc_contour *ca = fixture_shape("hand", 0, 1, 256, 256, 0, NULL);
	struct gsc_desc_opts o;
	struct gsc_match_opts mo;
	struct gsc_err err;
	double c;
	gsc_desc_opts_init(&o);
	struct gsc_desc *da = fixture_desc(ca, &o), *db = fixture_desc(ca, &o);
	struct gsc_match_ws *ws = gsc_match_ws_new();
	require(ws);

	const struct {
		double *field;
		double bad;
		const char *name;
	} opt[] = {
		{&mo.occlusion, 1e308, "occlusion"}, {&mo.occlusion, -1, "occlusion"},
		{&mo.sc_weight, 1e38, "sc-weight"},  {&mo.sc_weight, NAN, "sc-weight"},
		{&mo.c1, 1e7, "c1"},                 {&mo.c2, INFINITY, "c2"},
		{&mo.penalty, -0.5, "penalty"},
	};
	/* Two descriptors of one width but another layout: two-sided with 8
	 * bins and the thickness channels against 9 bins without (16 + 2 +
	 * 120 and 18 + 0 + 120 floats) are refused, not matched row by row. */
	{
		struct gsc_desc_opts o8 = o, o9 = o;
		o8.form = o9.form = GSC_FORM_TWOSIDED;
		o8.n_bins = 8;
		o9.n_bins = 9;
		o9.thickness = 0;
		struct gsc_desc *d8 = fixture_desc(ca, &o8), *d9 = fixture_desc(ca, &o9);
		assert_eq(d8->dim, d9->dim);
		gsc_match_opts_init(&mo);
		assert_eq(gsc_match(ws, d8, d9, &mo, &c, NULL, NULL, &err), GSC_EINVAL);
		check(strstr(err.msg, "thickness 2/0") != NULL);
		gsc_desc_free(d8);
		gsc_desc_free(d9);
	}
	for (size_t k = 0; k < sizeof opt / sizeof opt[0]; k++) {
		gsc_match_opts_init(&mo);
		mo.symmetric = k % 2;
		*opt[k].field = opt[k].bad;
		assert_eq(gsc_match_opts_check(&mo, &err), GSC_ERANGE);
		check(strstr(err.msg, opt[k].name) && strstr(err.msg, "range"));
		assert_eq(gsc_match(ws, da, db, &mo, &c, NULL, NULL, &err), GSC_ERANGE);
	}
	gsc_match_opts_init(&mo);
	mo.occlusion = GSC_MATCH_MAX_OCCLUSION;
	mo.sc_weight = GSC_MATCH_MAX_SC_WEIGHT;
	assert_eq(gsc_match(ws, da, db, &mo, &c, NULL, NULL, &err), 0);
	check(isfinite(c));

	/* One bad value in b, in each matching mode, mirrored and not. */
	static const float bad[] = {NAN, INFINITY, -INFINITY, 1e30f, -3e38f};
	uint32_t to[4096];
	for (size_t v = 0; v < sizeof bad / sizeof bad[0]; v++)
		for (int m = GSC_MATCHING_BEST; m <= GSC_MATCHING_DP; m++) {
			gsc_match_opts_init(&mo);
			mo.matching = (enum gsc_matching)m;
			mo.mirror = (int)v % 2;
			mo.symmetric = m == GSC_MATCHING_BEST;
			size_t at = (v * 37 + (size_t)m * 11) % db->n * db->dim + (size_t)m;
			float keep = db->v[at];
			db->v[at] = bad[v];
			c = 12345;
			int rc = gsc_match(ws, da, db, &mo, &c, to, NULL, &err);
			db->v[at] = keep;
			/* Finite huge values may still give a finite cost for
			 * best match (a row minimum ignores them): then it must
			 * be finite. */
			check(rc == GSC_ERANGE || (rc == 0 && isfinite(c)));
			if (rc)
				check(strstr(err.msg, "not finite") != NULL);
		}
	/* Fields that disagree (a shape context of 8 floats a point, found
	 * by fuzz-blob: the mirror read 60) are refused, not indexed. */
	struct gsc_desc bad_sc = *db;
	bad_sc.kind = GSC_DESC_SC;
	bad_sc.metric = GSC_METRIC_CHI2;
	bad_sc.dim = bad_sc.split = 8;
	gsc_match_opts_init(&mo);
	mo.mirror = 1;
	assert_eq(gsc_match(ws, &bad_sc, &bad_sc, &mo, &c, NULL, NULL, &err), GSC_EFORMAT);
	check(strstr(err.msg, "disagree") != NULL);
	struct gsc_desc odd = *db;
	odd.split = odd.dim - 60 - 1; /* an odd two-sided part */
	assert_eq(gsc_desc_check(&odd, &err), GSC_EFORMAT);
	assert_eq(gsc_desc_check(db, &err), 0);
	gsc_match_ws_free(ws);
	gsc_desc_free(da);
	gsc_desc_free(db);
	gsc_contour_free(ca);
}

/* gsc_match_bounded with the default matcher: no bound, or one above the
 * cost, gives gsc_match's cost and correspondence bit for bit; a bound
 * below it gives a cost at or above the bound (the matching found so far).
 * Mirrored pairs too, where the mirror pass is the one that wins. */
static void
test_bounded(void)
{
	static const char *const shapes[] = {"L", "L-bent", "mushroom", "hand", "fish", "star"};
	enum { NS = sizeof shapes / sizeof shapes[0] };
	struct gsc_desc_opts o;
	struct gsc_match_opts mo;
	gsc_desc_opts_init(&o);
	gsc_match_opts_init(&mo);
	struct gsc_desc *d[NS];
	for (size_t i = 0; i < NS; i++) {
		struct gsc_contour *c = fixture_shape(shapes[i], 20 * (double)i, 1 + 0.1 * (double)i,
						      256, 256, 0, NULL);
		if (i % 2) {
			/* The mirror image, still counter-clockwise. */
			for (size_t k = 0; k < c->n; k++)
				c->p[k].x = 512 - c->p[k].x;
			for (size_t k = 0; k < c->n / 2; k++) {
				struct gsc_point t = c->p[k];
				c->p[k] = c->p[c->n - 1 - k];
				c->p[c->n - 1 - k] = t;
			}
		}
		d[i] = fixture_desc(c, &o);
		gsc_contour_free(c);
	}
	struct gsc_match_ws *ws = gsc_match_ws_new();
	struct gsc_err e;
	require(ws);
	size_t mirrored = 0, occluded = 0;
	mo.mirror = 1;
	for (size_t i = 0; i < NS; i++)
		for (size_t j = 0; j < NS; j++) {
			double c0, c1, c2, c3;
			static uint32_t t0[GSC_DESC_MAX_POINTS], t1[GSC_DESC_MAX_POINTS];
			struct gsc_match_info i0, i1;
			require(gsc_match(ws, d[i], d[j], &mo, &c0, t0, &i0, &e) == 0);
			mirrored += i0.mirrored;
			require(gsc_match_bounded(ws, d[i], d[j], &mo, HUGE_VAL, &c1, t1, &i1, &e) == 0);
			check(c1 == c0 && i1.mirrored == i0.mirrored);
			check(!memcmp(t0, t1, d[i]->n * sizeof *t0));
			require(gsc_match_bounded(ws, d[i], d[j], &mo, c0 * 1.01 + 1e-9, &c2, t1, NULL,
						  &e) == 0);
			check(c2 == c0);
			check(!memcmp(t0, t1, d[i]->n * sizeof *t0));
			/* The occluded flags: as many as the DP reported, on the
			 * same correspondence and cost. */
			static uint8_t occ[GSC_DESC_MAX_POINTS];
			double c4;
			require(gsc_match_occluded(ws, d[i], d[j], &mo, &c4, t1, occ, &i1, &e) == 0);
			check(c4 == c0 && !memcmp(t0, t1, d[i]->n * sizeof *t0));
			size_t nocc = 0;
			for (size_t k = 0; k < d[i]->n; k++)
				nocc += occ[k];
			check(nocc == i1.unmatched && i1.unmatched == i0.unmatched);
			occluded += nocc;
			double low = 0.5 * c0;
			require(gsc_match_bounded(ws, d[i], d[j], &mo, low, &c3, NULL, NULL, &e) == 0);
			check(c3 >= low * (1 - 1e-6));
		}
	printf("bounded: %d pairs, %zu mirrored, %zu occluded points\n", NS * NS, mirrored,
	       occluded);
	check(mirrored > 0 && occluded > 0);
	/* The matchers that pair every point flag none. */
	struct gsc_match_opts ma = mo;
	ma.matching = GSC_MATCHING_ANCHOR;
	static uint32_t ta[GSC_DESC_MAX_POINTS];
	static uint8_t oa[GSC_DESC_MAX_POINTS];
	double ca;
	memset(oa, 1, sizeof oa);
	require(gsc_match_occluded(ws, d[0], d[2], &ma, &ca, ta, oa, NULL, &e) == 0);
	size_t na = 0;
	for (size_t k = 0; k < d[0]->n; k++)
		na += oa[k];
	check(na == 0);
	for (size_t i = 0; i < NS; i++)
		gsc_desc_free(d[i]);
	gsc_match_ws_free(ws);
}

/* A_S of gsc+sc against its definition summed in double from the rows
 * (match.c: each part over its mean on the pair), on point counts that
 * are not multiples of the kernels' 16 (and both orders of them): the
 * tiles, the transposition of B and the thickness pass must give the
 * definition up to float rounding. */
static void
test_dissim_definition(void)
{
	const size_t counts[][2] = {{100, 100}, {100, 37}, {37, 100}, {19, 23}};
	struct gsc_contour *ca = fixture_shape("L", 0, 1, 256, 256, 0, NULL);
	struct gsc_contour *cb = fixture_shape("hand", 30, 1.1, 256, 256, 0, NULL);
	struct gsc_match_opts mo;
	struct gsc_err err;
	gsc_match_opts_init(&mo);
	for (size_t t = 0; t < sizeof counts / sizeof counts[0]; t++) {
		struct gsc_desc_opts oa, ob;
		gsc_desc_opts_init(&oa);
		gsc_desc_opts_init(&ob);
		oa.n_points = counts[t][0];
		ob.n_points = counts[t][1];
		struct gsc_desc *a = fixture_desc(ca, &oa), *b = fixture_desc(cb, &ob);
		size_t na = a->n, nb = b->n, dim = a->dim, g = a->split - a->thick;
		float *A = malloc(na * nb * sizeof *A);
		double *P = malloc(4 * na * nb * sizeof *P);
		require(A && P);
		require(gsc_match_dissim(a, b, A, &err) == 0);
		/* The parts: gsc, shape contexts, the two thickness channels. */
		double mean[4] = {0};
		for (size_t i = 0; i < na; i++)
			for (size_t j = 0; j < nb; j++) {
				const float *x = a->v + i * dim, *y = b->v + j * dim;
				double q[4] = {0};
				for (size_t k = 0; k < dim; k++) {
					double d = (double)x[k] - (double)y[k];
					int part = k < g ? 0 : k >= a->split ? 1 : 2 + (int)(k - g);
					q[part] += d * d;
				}
				for (int u = 0; u < 4; u++) {
					P[(i * nb + j) * 4 + u] = q[u];
					mean[u] += q[u] / (double)(na * nb);
				}
			}
		double worst = 0;
		for (size_t k = 0; k < na * nb; k++) {
			const double *q = P + k * 4;
			double ref = q[0] / mean[0] + mo.sc_weight * q[1] / mean[1] +
				     mo.thick_weight * (q[2] / mean[2] + q[3] / mean[3]);
			double e = fabs((double)A[k] - ref) / (1 + ref);
			worst = e > worst ? e : worst;
		}
		if (!(worst < 1e-4))
			fprintf(stderr, "A_S %zu x %zu: worst relative error %g\n", na, nb, worst);
		check(worst < 1e-4);
		free(A);
		free(P);
		gsc_desc_free(a);
		gsc_desc_free(b);
	}
	gsc_contour_free(ca);
	gsc_contour_free(cb);
}

int
main(void)
{
	test_hostile();
	test_bounded();
	test_dissim_definition();
	test_self();
	test_options();
	test_bending();
	return test_exit();
}
