/* test-shapegen.c: the shape generator's promises: every shape is a closed
 * counter-clockwise polygon with a monotone material parameter u, placement
 * is exact, bent twins bend without stretching, noise is deterministic, and
 * rendering and labelling agree with the polygon.  Usage: test-shapegen
 * [SEED] (the random placements are printed with their seed). */
#include <stdint.h>
#include <time.h>

#include "gsc.h"
#include "test.h"
#include "gsc-shapegen.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

static uint64_t rng_state;

static double
rnd(void)
{
	uint64_t z = (rng_state += 0x9e3779b97f4a7c15u);
	z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9u;
	z = (z ^ (z >> 27)) * 0x94d049bb133111ebu;
	z ^= z >> 31;
	return (double)(z >> 11) * (1.0 / 9007199254740992.0);
}

static struct gsc_contour *
gen(const char *name, const struct gsc_shapegen_opts *o)
{
	struct gsc_contour *c = NULL;
	struct gsc_err err = {""};
	int rc = gsc_shapegen_polygon(name, o, &c, &err);
	if (rc)
		fprintf(stderr, "%s: %s\n", name, err.msg);
	require(rc == 0 && c);
	return c;
}

/* Polyline length from vertex i to vertex j (cyclically, i to j forward). */
static double
chain_length(const struct gsc_contour *c, size_t i, size_t j)
{
	double s = 0;
	for (size_t k = i; k != j; k = (k + 1) % c->n) {
		size_t l = (k + 1) % c->n;
		s += hypot(c->p[l].x - c->p[k].x, c->p[l].y - c->p[k].y);
	}
	return s;
}

/* A foreground pixel with a background 4-neighbour (not on the frame). */
static int
is_edge(const struct gsc_mask *m, size_t x, size_t y)
{
	const unsigned char *q = &m->px[y * m->w + x];
	return q[0] && !(q[-1] && q[1] && *(q - m->w) && q[m->w]);
}

/* The point of the polygon at parameter u, by interpolation. */
static struct gsc_point
point_at(const struct gsc_contour *c, double u)
{
	for (size_t i = 0; i < c->n; i++) {
		size_t j = (i + 1) % c->n;
		double u0 = c->u[i], u1 = c->u[j], uu = u;
		if (u1 < u0) {
			u1 += 1;
			if (uu < u0)
				uu += 1;
		}
		if (uu >= u0 && uu <= u1) {
			double t = u1 > u0 ? (uu - u0) / (u1 - u0) : 0;
			struct gsc_point p = {
				c->p[i].x + t * (c->p[j].x - c->p[i].x),
				c->p[i].y + t * (c->p[j].y - c->p[i].y)};
			return p;
		}
	}
	return c->p[0];
}

static void
test_every_shape(void)
{
	struct gsc_shapegen_opts o;
	gsc_shapegen_opts_init(&o);
	const char *const *names = gsc_shapegen_names();
	size_t count = 0;
	for (const char *const *nm = names; *nm; nm++, count++) {
		struct gsc_contour *c = gen(*nm, &o);
		assert_eq(c->n, o.n);
		require(c->u);
		check(gsc_contour_area(c) < 0);
		/* u strictly increasing, allowing one wrap from ~1 to ~0. */
		size_t drops = 0, outside = 0;
		for (size_t i = 0; i < c->n; i++) {
			double a = c->u[i], b = c->u[(i + 1) % c->n];
			outside += !(a >= 0 && a < 1);
			if (b <= a)
				drops++;
		}
		assert_eq(outside, 0);
		assert_eq(drops, 1);
		/* Near-uniform spacing (the twins' bends stretch one side of
		 * an arm and shrink the other by at most about 2x). */
		double per = gsc_contour_perimeter(c), mx = 0;
		for (size_t i = 0; i < c->n; i++) {
			size_t j = (i + 1) % c->n;
			mx = fmax(mx, hypot(c->p[j].x - c->p[i].x,
					    c->p[j].y - c->p[i].y));
		}
		check(mx < 3.5 * per / (double)c->n);
		/* About 100 px across, on the canvas centre. */
		double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY,
		       y1 = -INFINITY;
		for (size_t i = 0; i < c->n; i++) {
			x0 = fmin(x0, c->p[i].x);
			x1 = fmax(x1, c->p[i].x);
			y0 = fmin(y0, c->p[i].y);
			y1 = fmax(y1, c->p[i].y);
		}
		double big = fmax(x1 - x0, y1 - y0);
		check(big > 80 && big < 130);
		check(x0 > 0 && y0 > 0 && x1 < 255 && y1 < 255);
		gsc_contour_free(c);
	}
	check(count >= 13);

	/* A small n still works; fewer than 8 does not. */
	o.n = 8;
	struct gsc_contour *c = gen("star", &o);
	assert_eq(c->n, 8);
	gsc_contour_free(c);
}

/* Rotation by a about (cx, cy), counter-clockwise on screen (y down). */
static void
rotate_about(struct gsc_point *p, double a, double cx, double cy)
{
	double x = p->x - cx, y = p->y - cy;
	p->x = cx + x * cos(a) + y * sin(a);
	p->y = cy - x * sin(a) + y * cos(a);
}

static void
test_placement(void)
{
	struct gsc_shapegen_opts o;
	const char *const *names = gsc_shapegen_names();

	for (const char *const *nm = names; *nm; nm++) {
		gsc_shapegen_opts_init(&o);
		double a = 2 * M_PI * rnd();
		o.cx = 60 + 100 * rnd();
		o.cy = 60 + 100 * rnd();
		o.noise = rnd() < 0.5 ? 0 : 2 * rnd();
		o.seed = (uint64_t)(1000 * rnd());
		struct gsc_contour *c0 = gen(*nm, &o);
		o.rotation = M_PI / 2;
		struct gsc_contour *c90 = gen(*nm, &o);
		o.rotation = a;
		struct gsc_contour *ca = gen(*nm, &o);
		double e90 = 0, ea = 0, eu = 0;
		for (size_t i = 0; i < c0->n; i++) {
			struct gsc_point p = c0->p[i], q = c0->p[i];
			rotate_about(&p, M_PI / 2, o.cx, o.cy);
			rotate_about(&q, a, o.cx, o.cy);
			e90 = fmax(e90, hypot(p.x - c90->p[i].x,
					      p.y - c90->p[i].y));
			ea = fmax(ea,
				  hypot(q.x - ca->p[i].x, q.y - ca->p[i].y));
			eu = fmax(eu, fabs(c0->u[i] - ca->u[i]));
		}
		assert_near(e90, 0, 1e-9);
		assert_near(ea, 0, 1e-9);
		assert_near(eu, 0, 0);
		check(gsc_contour_area(ca) < 0);

		/* Scale 2 doubles the perimeter and quadruples the area. */
		gsc_shapegen_opts_init(&o);
		struct gsc_contour *s1 = gen(*nm, &o);
		o.scale = 2;
		struct gsc_contour *s2 = gen(*nm, &o);
		double p1 = gsc_contour_perimeter(s1);
		assert_near(gsc_contour_perimeter(s2) / p1, 2, 1e-9);
		assert_near(gsc_contour_area(s2) / gsc_contour_area(s1), 4,
			    1e-9);
		gsc_contour_free(s2);
		gsc_contour_free(s1);
		gsc_contour_free(ca);
		gsc_contour_free(c90);
		gsc_contour_free(c0);
	}

	/* The y-down convention made visible: a quarter turn counter-
	 * clockwise on screen takes the ellipse's right end to the top. */
	gsc_shapegen_opts_init(&o);
	o.rotation = M_PI / 2;
	struct gsc_contour *e = gen("ellipse", &o);
	double ymin = INFINITY, xspan = 0;
	for (size_t i = 0; i < e->n; i++) {
		ymin = fmin(ymin, e->p[i].y);
		xspan = fmax(xspan, fabs(e->p[i].x - 127.5));
	}
	assert_near(ymin, 127.5 - 50, 1e-3);
	assert_near(xspan, 25, 1e-3);
	/* u = 0 is the right end of the unrotated ellipse: now on top. */
	assert_near(e->p[0].x, 127.5, 1e-3);
	assert_near(e->p[0].y, 127.5 - 50, 1e-3);
	gsc_contour_free(e);
}

static void
test_render_label(void)
{
	struct gsc_shapegen_opts o;
	const char *const *names = gsc_shapegen_names();
	struct gsc_err err;

	for (const char *const *nm = names; *nm; nm++) {
		gsc_shapegen_opts_init(&o);
		o.rotation = 2 * M_PI * rnd();
		struct gsc_contour *c = gen(*nm, &o);
		struct gsc_mask *m = NULL;
		require(gsc_shapegen_render(c, 256, 256, &m, &err) == 0);
		assert_eq(m->w, 256);
		assert_eq(m->h, 256);
		size_t fg = 0, bad = 0;
		for (size_t i = 0; i < m->w * m->h; i++) {
			bad += m->px[i] > 1;
			fg += m->px[i];
		}
		assert_eq(bad, 0);
		double area = -gsc_contour_area(c);
		if (fabs((double)fg - area) > 0.03 * area)
			fprintf(stderr, "%s: %zu pixels, area %.1f\n", *nm, fg,
				area);
		check(fabs((double)fg - area) <= 0.03 * area);

		/* Boundary pixels (foreground with a background 4-neighbour)
		 * get a u whose polygon point is within a pixel or so. */
		size_t nb = 0;
		for (size_t y = 1; y + 1 < m->h; y++)
			for (size_t x = 1; x + 1 < m->w; x++)
				nb += is_edge(m, x, y);
		struct gsc_contour *b = gsc_contour_new(nb);
		require(b);
		nb = 0;
		for (size_t y = 1; y + 1 < m->h; y++)
			for (size_t x = 1; x + 1 < m->w; x++)
				if (is_edge(m, x, y)) {
					b->p[nb].x = (double)x;
					b->p[nb].y = (double)y;
					nb++;
				}
		require(gsc_shapegen_label(c, b) == 0);
		require(b->u);
		double worst = 0;
		size_t outside = 0;
		for (size_t i = 0; i < b->n; i++) {
			outside += !(b->u[i] >= 0 && b->u[i] < 1);
			struct gsc_point p = point_at(c, b->u[i]);
			worst = fmax(worst, hypot(p.x - b->p[i].x,
						  p.y - b->p[i].y));
		}
		assert_eq(outside, 0);
		check(worst < 1.5);

		/* The polygon's own vertices get their own u back. */
		struct gsc_contour *self = gsc_contour_new(c->n);
		require(self);
		memcpy(self->p, c->p, c->n * sizeof c->p[0]);
		require(gsc_shapegen_label(c, self) == 0);
		double du = 0;
		for (size_t i = 0; i < c->n; i++)
			du = fmax(du, gsc_shapegen_udist(self->u[i], c->u[i]));
		assert_near(du, 0, 1e-9);

		gsc_contour_free(self);
		gsc_contour_free(b);
		gsc_mask_free(m);
		gsc_contour_free(c);
	}

	/* Pixel centres at the integers: a square with corners on pixel
	 * boundaries (half-integers) covers exactly the pixels inside. */
	struct gsc_contour *sq = gsc_contour_new(4);
	require(sq);
	static const double sx[4] = {9.5, 9.5, 20.5, 20.5};
	static const double sy[4] = {4.5, 30.5, 30.5, 4.5};
	for (size_t i = 0; i < 4; i++) {
		sq->p[i].x = sx[i];
		sq->p[i].y = sy[i];
	}
	struct gsc_mask *m = NULL;
	require(gsc_shapegen_render(sq, 40, 40, &m, &err) == 0);
	size_t fg = 0, inside = 0;
	for (size_t y = 0; y < 40; y++)
		for (size_t x = 0; x < 40; x++) {
			fg += m->px[y * 40 + x];
			inside += m->px[y * 40 + x] && x >= 10 && x <= 20 &&
				  y >= 5 && y <= 30;
		}
	assert_eq(fg, 11 * 26);
	assert_eq(inside, 11 * 26);
	gsc_mask_free(m);
	/* Degenerate calls. */
	sq->n = 2;
	assert_eq(gsc_shapegen_render(sq, 40, 40, &m, &err), GSC_EINVAL);
	sq->n = 4;
	assert_eq(gsc_shapegen_render(sq, 0, 40, &m, &err), GSC_ERANGE);
	check(m == NULL);
	gsc_contour_free(sq);
}

/* Vertices of twin that differ from base: the bent part. */
static void
check_bending(const char *base, const char *twin, size_t expect_runs,
	      double tol)
{
	struct gsc_shapegen_opts o;
	gsc_shapegen_opts_init(&o);
	struct gsc_contour *a = gen(base, &o), *b = gen(twin, &o);
	size_t n = a->n, runs = 0, same_u = 0;
	double moved = 0;

	require(b->n == n);
	for (size_t i = 0; i < n; i++) {
		same_u += a->u[i] == b->u[i];
		moved = fmax(moved, hypot(a->p[i].x - b->p[i].x,
					  a->p[i].y - b->p[i].y));
	}
	assert_eq(same_u, n);
	check(moved > 10);
	/* Each maximal run of moved vertices (plus the edges joining it to
	 * the fixed part) keeps its length; so does every fixed run. */
	for (size_t i = 0; i < n; i++) {
		size_t prev = (i + n - 1) % n;
		int mi = a->p[i].x != b->p[i].x || a->p[i].y != b->p[i].y;
		int mp = a->p[prev].x != b->p[prev].x ||
			 a->p[prev].y != b->p[prev].y;
		if (mi == mp)
			continue;
		/* A run of equal state starts at i: find its end. */
		size_t j = i;
		for (;;) {
			size_t nx = (j + 1) % n;
			int mn = a->p[nx].x != b->p[nx].x ||
				 a->p[nx].y != b->p[nx].y;
			if (mn != mi)
				break;
			j = nx;
		}
		size_t end = (j + 1) % n;
		double la = chain_length(a, prev, end);
		double lb = chain_length(b, prev, end);
		if (getenv("VERBOSE") || fabs(lb - la) > tol * la)
			fprintf(stderr, "%s: %s run %zu..%zu: %.2f vs %.2f\n",
				twin, mi ? "moved" : "fixed", i, j, la, lb);
		check(fabs(lb - la) <= tol * la);
		runs += mi;
	}
	assert_eq(runs, expect_runs);
	gsc_contour_free(b);
	gsc_contour_free(a);
}

static void
test_twins(void)
{
	/* Fig. 1: one arm bent, each arm keeps its length within 3%. */
	check_bending("L", "L-bent", 1, 0.03);
	/* Two fingers: the same, finger by finger. */
	check_bending("hand", "hand-bent", 2, 0.03);
	/* Fig. 3: the cap is thick and its axis only roughly central, so
	 * its top and its gills do not quite balance: within 5%. */
	check_bending("mushroom", "mushroom-bent", 2, 0.05);
}

static void
test_noise(void)
{
	struct gsc_shapegen_opts o;
	gsc_shapegen_opts_init(&o);
	o.noise = 2;
	o.seed = 1 + (uint64_t)(1e6 * rnd());
	struct gsc_contour *a = gen("hand", &o), *b = gen("hand", &o);
	o.seed++;
	struct gsc_contour *c = gen("hand", &o);
	o.noise = 0;
	struct gsc_contour *clean = gen("hand", &o);
	double same = 0, diff = 0, dev = 0;
	for (size_t i = 0; i < a->n; i++) {
		same = fmax(same, hypot(a->p[i].x - b->p[i].x,
					a->p[i].y - b->p[i].y));
		diff = fmax(diff, hypot(a->p[i].x - c->p[i].x,
					a->p[i].y - c->p[i].y));
		dev = fmax(dev, hypot(a->p[i].x - clean->p[i].x,
				      a->p[i].y - clean->p[i].y));
	}
	assert_near(same, 0, 0);
	check(diff > 0.5);
	/* The amplitude bounds the displacement, and it is used (the
	 * largest of a few random waves reaches past a quarter of it). */
	check(dev <= 2 + 1e-9);
	check(dev > 0.5);
	check(gsc_contour_area(a) < 0);
	gsc_contour_free(clean);
	gsc_contour_free(c);
	gsc_contour_free(b);
	gsc_contour_free(a);
}

static void
test_udist(void)
{
	assert_near(gsc_shapegen_udist(0.95, 0.05), 0.1, 1e-12);
	assert_near(gsc_shapegen_udist(0.05, 0.95), 0.1, 1e-12);
	assert_near(gsc_shapegen_udist(0.2, 0.7), 0.5, 1e-12);
	assert_near(gsc_shapegen_udist(0.3, 0.3), 0, 0);
	assert_near(gsc_shapegen_udist(0.1, 0.35), 0.25, 1e-12);
	assert_near(gsc_shapegen_udist(0.0, 0.999), 0.001, 1e-12);
}

static void
test_errors(void)
{
	struct gsc_shapegen_opts o;
	struct gsc_contour *c = NULL;
	struct gsc_err err = {""};

	gsc_shapegen_opts_init(&o);
	assert_near(o.scale, 1, 0);
	assert_eq(o.width, 256);
	assert_eq(o.height, 256);
	assert_eq(o.n, 2000);
	assert_eq(o.seed, 1);
	assert_eq(gsc_shapegen_polygon("blob", &o, &c, &err), GSC_ENOTFOUND);
	check(c == NULL);
	check(strstr(err.msg, "unknown shape 'blob'") != NULL);
	check(strstr(err.msg, "mushroom-bent") != NULL);
	o.scale = 0;
	assert_eq(gsc_shapegen_polygon("L", &o, &c, NULL), GSC_ERANGE);
	o.scale = -1;
	assert_eq(gsc_shapegen_polygon("L", &o, &c, NULL), GSC_ERANGE);
	gsc_shapegen_opts_init(&o);
	o.n = 7;
	assert_eq(gsc_shapegen_polygon("L", &o, &c, NULL), GSC_ERANGE);
	gsc_shapegen_opts_init(&o);
	o.width = 0;
	assert_eq(gsc_shapegen_polygon("L", &o, &c, NULL), GSC_ERANGE);
	gsc_shapegen_opts_init(&o);
	o.height = 0;
	assert_eq(gsc_shapegen_polygon("L", &o, &c, NULL), GSC_ERANGE);
	gsc_shapegen_opts_init(&o);
	o.noise = -1;
	assert_eq(gsc_shapegen_polygon("L", &o, &c, NULL), GSC_ERANGE);
	check(c == NULL);

	/* Labelling needs a polygon that carries u. */
	c = gsc_contour_new(4);
	require(c);
	for (size_t i = 0; i < 4; i++)
		c->p[i].x = c->p[i].y = (double)i;
	assert_eq(gsc_shapegen_label(c, c), GSC_EINVAL);
	gsc_contour_free(c);
}

/* --- gsc_shapegen_deform --- */

static struct gsc_contour *
deform(const struct gsc_contour *c, const struct gsc_deform_opts *o)
{
	struct gsc_contour *d = NULL;
	struct gsc_err err = {""};
	int rc = gsc_shapegen_deform(c, o, &d, &err);
	if (rc)
		fprintf(stderr, "deform (seed %llu): %s\n",
			(unsigned long long)o->seed, err.msg);
	require(rc == 0 && d);
	return d;
}

static double
max_dist(const struct gsc_contour *a, const struct gsc_contour *b)
{
	double m = 0;
	require(a->n == b->n);
	for (size_t i = 0; i < a->n; i++)
		m = fmax(m,
			 hypot(a->p[i].x - b->p[i].x, a->p[i].y - b->p[i].y));
	return m;
}

static int
orient(struct gsc_point a, struct gsc_point b, struct gsc_point c)
{
	double v = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
	return (v > 0) - (v < 0);
}

static int
on_segment(struct gsc_point a, struct gsc_point b, struct gsc_point p)
{
	return fmin(a.x, b.x) <= p.x && p.x <= fmax(a.x, b.x) &&
	       fmin(a.y, b.y) <= p.y && p.y <= fmax(a.y, b.y);
}

/* The polygon is simple: no two non-adjacent edges meet (touching counts),
 * no edge folds back onto the next.  The plain O(n^2) check, independent
 * of the grid in shapegen.c. */
static int
is_simple(const struct gsc_contour *c)
{
	size_t n = c->n;
	for (size_t i = 0; i < n; i++) {
		struct gsc_point a = c->p[i], b = c->p[(i + 1) % n];
		struct gsc_point e = c->p[(i + 2) % n];
		if (orient(a, b, e) == 0 &&
		    (a.x - b.x) * (e.x - b.x) + (a.y - b.y) * (e.y - b.y) > 0)
			return 0;
		for (size_t j = i + 2; j < n; j++) {
			if (i == 0 && j == n - 1)
				continue;
			struct gsc_point p = c->p[j], q = c->p[(j + 1) % n];
			/* Boxes first: rounded signs can make two distant
			 * edges of one line seem to cross. */
			if (fmax(a.x, b.x) < fmin(p.x, q.x) ||
			    fmax(p.x, q.x) < fmin(a.x, b.x) ||
			    fmax(a.y, b.y) < fmin(p.y, q.y) ||
			    fmax(p.y, q.y) < fmin(a.y, b.y))
				continue;
			int o1 = orient(a, b, p), o2 = orient(a, b, q);
			int o3 = orient(p, q, a), o4 = orient(p, q, b);
			if ((o1 != o2 && o3 != o4) ||
			    (!o1 && on_segment(a, b, p)) ||
			    (!o2 && on_segment(a, b, q)) ||
			    (!o3 && on_segment(p, q, a)) ||
			    (!o4 && on_segment(p, q, b)))
				return 0;
		}
	}
	return 1;
}

static void
centroid(const struct gsc_contour *c, double *gx, double *gy)
{
	double a = 0, sx = 0, sy = 0;
	for (size_t i = 0; i < c->n; i++) {
		struct gsc_point p = c->p[i], q = c->p[(i + 1) % c->n];
		double cr = p.x * q.y - q.x * p.y;
		a += cr;
		sx += (p.x + q.x) * cr;
		sy += (p.y + q.y) * cr;
	}
	*gx = sx / (3 * a);
	*gy = sy / (3 * a);
}

static void
test_deform_identity(void)
{
	struct gsc_shapegen_opts so;
	struct gsc_deform_opts o;

	gsc_deform_opts_init(&o);
	assert_near(o.rotation, 0, 0);
	assert_near(o.scale, 1, 0);
	assert_near(o.noise, 0, 0);
	assert_near(o.bend, 0, 0);
	assert_near(o.stretch, 0, 0);
	assert_eq(o.seed, 1);
	check(isnan(o.cx) && isnan(o.cy));

	gsc_shapegen_opts_init(&so);
	for (const char *const *nm = gsc_shapegen_names(); *nm; nm++) {
		struct gsc_contour *c = gen(*nm, &so);
		struct gsc_contour *d = deform(c, &o);
		assert_near(max_dist(c, d), 0, 1e-9);
		require(d->u);
		double du = 0;
		for (size_t i = 0; i < c->n; i++)
			du = fmax(du, fabs(d->u[i] - c->u[i]));
		assert_near(du, 0, 0);
		check(gsc_contour_area(d) < 0);

		/* A clockwise copy (the same first point) comes back
		 * counter-clockwise: the original, u and all. */
		struct gsc_contour *cw = gsc_contour_copy(c);
		require(cw);
		gsc_contour_reverse(cw);
		for (size_t i = cw->n - 1; i > 0; i--) {
			struct gsc_point tp = cw->p[i];
			double tu = cw->u[i];
			cw->p[i] = cw->p[i - 1];
			cw->u[i] = cw->u[i - 1];
			cw->p[i - 1] = tp;
			cw->u[i - 1] = tu;
		}
		require(cw->p[0].x == c->p[0].x && cw->p[0].y == c->p[0].y);
		check(gsc_contour_area(cw) > 0);
		struct gsc_contour *ccw = deform(cw, &o);
		assert_near(max_dist(c, ccw), 0, 1e-9);
		du = 0;
		for (size_t i = 0; i < c->n; i++)
			du = fmax(du, fabs(ccw->u[i] - c->u[i]));
		assert_near(du, 0, 0);
		gsc_contour_free(ccw);
		gsc_contour_free(cw);
		gsc_contour_free(d);
		gsc_contour_free(c);
	}

	/* No u in, no u out. */
	struct gsc_contour *c = gen("star", &so);
	free(c->u);
	c->u = NULL;
	struct gsc_contour *d = deform(c, &o);
	check(d->u == NULL);
	gsc_contour_free(d);
	gsc_contour_free(c);
}

static void
test_deform_placement(void)
{
	struct gsc_shapegen_opts so;
	struct gsc_deform_opts o;

	gsc_shapegen_opts_init(&so);
	for (const char *const *nm = gsc_shapegen_names(); *nm; nm++) {
		struct gsc_contour *c = gen(*nm, &so);
		gsc_deform_opts_init(&o);
		o.bend = 30 * M_PI / 180;
		o.stretch = 0.1;
		o.noise = 1;
		o.seed = 1 + (uint64_t)(1e9 * rnd());
		o.cx = 40 + 200 * rnd();
		o.cy = 40 + 200 * rnd();
		double a = 2 * M_PI * rnd(), s = 0.3 + 3 * rnd();

		/* Rotation acts last, about (cx, cy), exactly. */
		struct gsc_contour *d0 = deform(c, &o);
		o.rotation = a;
		struct gsc_contour *da = deform(c, &o);
		for (size_t i = 0; i < d0->n; i++)
			rotate_about(&d0->p[i], a, o.cx, o.cy);
		assert_near(max_dist(d0, da), 0, 1e-9);
		check(gsc_contour_area(da) < 0);

		/* Scale too, noise aside (it is in px after scaling). */
		o.rotation = 0;
		o.noise = 0;
		struct gsc_contour *s1 = deform(c, &o);
		o.scale = s;
		struct gsc_contour *ss = deform(c, &o);
		for (size_t i = 0; i < s1->n; i++) {
			s1->p[i].x = o.cx + s * (s1->p[i].x - o.cx);
			s1->p[i].y = o.cy + s * (s1->p[i].y - o.cy);
		}
		assert_near(max_dist(s1, ss), 0, 1e-9 * s);
		/* The bent shape's centroid lands on (cx, cy). */
		double gx, gy;
		centroid(ss, &gx, &gy);
		assert_near(gx, o.cx, 1e-9);
		assert_near(gy, o.cy, 1e-9);
		gsc_contour_free(ss);
		gsc_contour_free(s1);
		gsc_contour_free(da);
		gsc_contour_free(d0);

		/* NAN keeps the input's centroid. */
		gsc_deform_opts_init(&o);
		o.rotation = a;
		o.scale = s;
		struct gsc_contour *dn = deform(c, &o);
		double cx, cy;
		centroid(c, &cx, &cy);
		centroid(dn, &gx, &gy);
		assert_near(gx, cx, 1e-9);
		assert_near(gy, cy, 1e-9);
		assert_near(gsc_contour_area(dn) / gsc_contour_area(c), s * s,
			    1e-9);
		gsc_contour_free(dn);
		gsc_contour_free(c);
	}
}

static void
test_deform_seed(void)
{
	struct gsc_shapegen_opts so;
	struct gsc_deform_opts o;

	gsc_shapegen_opts_init(&so);
	struct gsc_contour *c = gen("hand", &so);
	gsc_deform_opts_init(&o);
	o.bend = 30 * M_PI / 180;
	o.stretch = 0.1;
	o.noise = 1;
	o.seed = 1 + (uint64_t)(1e9 * rnd());
	struct gsc_contour *a = deform(c, &o), *b = deform(c, &o);
	o.seed++;
	struct gsc_contour *d = deform(c, &o);
	assert_near(max_dist(a, b), 0, 0);
	check(max_dist(a, d) > 1);
	/* Each ingredient alone depends on the seed too. */
	const double *knob[] = {&o.bend, &o.stretch, &o.noise};
	for (size_t k = 0; k < 3; k++) {
		gsc_deform_opts_init(&o);
		o.bend = k == 0 ? 30 * M_PI / 180 : 0;
		o.stretch = k == 1 ? 0.1 : 0;
		o.noise = k == 2 ? 1 : 0;
		check(*knob[k] > 0);
		o.seed = 7;
		struct gsc_contour *x = deform(c, &o);
		o.seed = 8;
		struct gsc_contour *y = deform(c, &o);
		check(max_dist(x, y) > 0.2);
		check(max_dist(x, c) > 0.2);
		gsc_contour_free(y);
		gsc_contour_free(x);
	}
	/* The noise amplitude bounds the displacement. */
	gsc_deform_opts_init(&o);
	o.noise = 2;
	o.seed = 1 + (uint64_t)(1e9 * rnd());
	struct gsc_contour *nz = deform(c, &o);
	double dev = max_dist(nz, c);
	check(dev <= 2 + 1e-9 && dev > 0.5);
	gsc_contour_free(nz);
	gsc_contour_free(d);
	gsc_contour_free(b);
	gsc_contour_free(a);
	gsc_contour_free(c);
}

static void
test_deform_stretch(void)
{
	struct gsc_shapegen_opts so;
	struct gsc_deform_opts o;

	gsc_shapegen_opts_init(&so);
	struct gsc_contour *c = gen("circle", &so);
	static const double amount[] = {0.1, 0.3, -0.2};
	for (size_t k = 0; k < 3; k++) {
		gsc_deform_opts_init(&o);
		o.stretch = amount[k];
		o.seed = 1 + (uint64_t)(1e9 * rnd());
		struct gsc_contour *d = deform(c, &o);
		double rmin = INFINITY, rmax = 0;
		for (size_t i = 0; i < d->n; i++) {
			double r = hypot(d->p[i].x - 127.5, d->p[i].y - 127.5);
			rmin = fmin(rmin, r);
			rmax = fmax(rmax, r);
		}
		/* The circle of radius 50 becomes an ellipse with axes
		 * 50 (1 + stretch) and 50, and its area grows likewise. */
		double lo = 50 * fmin(1, 1 + amount[k]);
		double hi = 50 * fmax(1, 1 + amount[k]);
		assert_near(rmin, lo, 1e-3);
		assert_near(rmax, hi, 1e-3);
		assert_near(gsc_contour_area(d) / gsc_contour_area(c),
			    1 + amount[k], 1e-9);
		gsc_contour_free(d);
	}
	gsc_contour_free(c);
}

/* Bending real silhouettes: the traced Kimia shapes (those whose traced
 * chain is a simple polygon, i.e. without one-pixel spurs) stay simple and
 * keep their perimeter within 15% at bend 30 degrees. */
static void
test_deform_kimia(void)
{
	const char *data = test_data_dir();
	if (!data) {
		printf("deform on Kimia: skipped (no shared data)\n");
		return;
	}
	char path[8192], line[512];
	snprintf(path, sizeof path, "%s/kimia99/labels.tsv", data);
	FILE *f = fopen(path, "r");
	require(f);
	require(fgets(line, sizeof line, f)); /* header */
	size_t shapes = 0, bends = 0, bent = 0;
	double worst = 0;
	while (shapes < 20 && fgets(line, sizeof line, f)) {
		char *tab = strchr(line, '\t');
		if (!tab)
			continue;
		*tab = '\0';
		struct gsc_contour *c = NULL;
		struct gsc_err err;
		snprintf(path, sizeof path, "%s/kimia99/%s", data, line);
		require(gsc_contour_load(path, NULL, &c, &err) == 0);
		if (!is_simple(c)) {
			gsc_contour_free(c);
			continue;
		}
		shapes++;
		double per = gsc_contour_perimeter(c);
		for (size_t k = 0; k < 5; k++) {
			struct gsc_deform_opts o;
			gsc_deform_opts_init(&o);
			o.bend = 30 * M_PI / 180;
			o.seed = 1 + (uint64_t)(1e9 * rnd());
			struct gsc_contour *d = deform(c, &o);
			int simple = is_simple(d);
			double ratio = gsc_contour_perimeter(d) / per;
			if (!simple || fabs(ratio - 1) > 0.15)
				fprintf(stderr,
					"%s seed %llu: simple %d, "
					"perimeter x %.3f\n",
					line, (unsigned long long)o.seed,
					simple, ratio);
			check(simple);
			check(fabs(ratio - 1) <= 0.15);
			check(gsc_contour_area(d) < 0);
			worst = fmax(worst, fabs(ratio - 1));
			bends++;
			bent += max_dist(c, d) > 2;
			gsc_contour_free(d);
		}
		gsc_contour_free(c);
	}
	fclose(f);
	assert_eq(shapes, 20);
	/* Nearly every draw bends visibly (a small angle may not). */
	check(bent * 10 >= bends * 8);
	printf("deform on Kimia: %zu shapes, %zu bends (%zu by > 2 px), "
	       "perimeter within %.1f%%\n",
	       shapes, bends, bent, 100 * worst);
}

/* An I: two bars 100 px wide joined by a stem 8 x 40, its outline every
 * 0.5 px.  Bent at the stem by up to 90 degrees, one bar could swing into
 * the other; the redraw keeps it simple. */
static void
test_deform_collision(void)
{
	static const double v[][2] = {
		{-50, -30}, {-50, -20}, {-4, -20}, {-4, 20},
		{-50, 20},  {-50, 30},  {50, 30},  {50, 20},
		{4, 20},    {4, -20},   {50, -20}, {50, -30},
	};
	const size_t nv = sizeof v / sizeof v[0];
	size_t n = 0, bent = 0, trials = 100;

	for (size_t k = 0; k < nv; k++) {
		const double *a = v[k], *b = v[(k + 1) % nv];
		n += (size_t)ceil(hypot(b[0] - a[0], b[1] - a[1]) / 0.5);
	}
	struct gsc_contour *c = gsc_contour_new(n);
	require(c);
	n = 0;
	for (size_t k = 0; k < nv; k++) {
		const double *a = v[k], *b = v[(k + 1) % nv];
		size_t m = (size_t)ceil(hypot(b[0] - a[0], b[1] - a[1]) / 0.5);
		for (size_t j = 0; j < m; j++, n++) {
			c->p[n].x =
			    a[0] + (b[0] - a[0]) * (double)j / (double)m;
			c->p[n].y =
			    a[1] + (b[1] - a[1]) * (double)j / (double)m;
		}
	}
	require(n == c->n && is_simple(c));
	for (size_t k = 0; k < trials; k++) {
		struct gsc_deform_opts o;
		gsc_deform_opts_init(&o);
		o.bend = M_PI / 2;
		o.seed = 1 + (uint64_t)(1e9 * rnd());
		struct gsc_contour *d = deform(c, &o);
		int simple = is_simple(d);
		if (!simple)
			fprintf(stderr, "I seed %llu: not simple\n",
				(unsigned long long)o.seed);
		check(simple);
		bent += max_dist(c, d) > 2;
		gsc_contour_free(d);
	}
	check(bent * 10 >= trials * 8);
	gsc_contour_free(c);
}

static void
test_deform_errors(void)
{
	struct gsc_shapegen_opts so;
	struct gsc_deform_opts o;
	struct gsc_contour *d = NULL;
	struct gsc_err err = {""};

	gsc_shapegen_opts_init(&so);
	struct gsc_contour *c = gen("L", &so);
	static const struct {
		double scale, noise, bend, stretch, rotation, cx;
	} bad[] = {
		{0, 0, 0, 0, 0, 0},        {-1, 0, 0, 0, 0, 0},
		{NAN, 0, 0, 0, 0, 0},      {1, -1, 0, 0, 0, 0},
		{1, INFINITY, 0, 0, 0, 0}, {1, 0, -0.1, 0, 0, 0},
		{1, 0, 2, 0, 0, 0},        {1, 0, 0, -1, 0, 0},
		{1, 0, 0, NAN, 0, 0},      {1, 0, 0, 0, INFINITY, 0},
		{1, 0, 0, 0, 0, INFINITY},
	};
	for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
		gsc_deform_opts_init(&o);
		o.scale = bad[k].scale;
		o.noise = bad[k].noise;
		o.bend = bad[k].bend;
		o.stretch = bad[k].stretch;
		o.rotation = bad[k].rotation;
		o.cx = bad[k].cx;
		d = NULL;
		assert_eq(gsc_shapegen_deform(c, &o, &d, &err), GSC_ERANGE);
		check(d == NULL);
	}
	gsc_deform_opts_init(&o);
	size_t n = c->n;
	c->n = 2;
	assert_eq(gsc_shapegen_deform(c, &o, &d, &err), GSC_ESMALL);
	c->n = n;
	c->p[5].x = NAN;
	assert_eq(gsc_shapegen_deform(c, &o, &d, &err), GSC_EINVAL);
	check(strstr(err.msg, "point 5") != NULL);
	/* Collinear points enclose nothing. */
	for (size_t i = 0; i < c->n; i++)
		c->p[i].x = c->p[i].y = (double)i;
	assert_eq(gsc_shapegen_deform(c, &o, &d, &err), GSC_ESMALL);
	check(d == NULL);
	gsc_contour_free(c);
}

/* Articulated objects. */

static struct gsc_artic *
artic(const char *name, size_t pose, size_t n_poses, uint64_t seed)
{
	struct gsc_artic *a = NULL;
	struct gsc_err err = {""};
	int rc = gsc_artic_pose(name, pose, n_poses, seed, &a, &err);
	if (rc)
		fprintf(stderr, "%s: %s\n", name, err.msg);
	require(rc == 0 && a);
	return a;
}

static struct gsc_mask *
artic_mask(const struct gsc_artic *a, const struct gsc_shapegen_opts *o)
{
	struct gsc_mask *m = NULL;
	struct gsc_err err = {""};
	int rc = gsc_artic_render(a, o, &m, &err);
	if (rc)
		fprintf(stderr, "render: %s\n", err.msg);
	require(rc == 0 && m);
	return m;
}

static struct gsc_contour *
artic_trace(const struct gsc_artic *a, const struct gsc_shapegen_opts *o)
{
	struct gsc_mask *m = artic_mask(a, o);
	struct gsc_contour *c = NULL;
	require(gsc_contour_trace(m, &c, NULL) == 0);
	gsc_mask_free(m);
	return c;
}

/* A random placement on a 320 x 320 canvas that holds every object. */
static void
artic_place_random(struct gsc_shapegen_opts *o)
{
	gsc_shapegen_opts_init(o);
	o->width = o->height = 320;
	o->rotation = 2 * M_PI * rnd();
	o->scale = 0.8 + 0.5 * rnd();
	o->cx = 150 + 20 * rnd();
	o->cy = 150 + 20 * rnd();
}

/* 8-connected components of the foreground, and whether any touches the
 * canvas edge. */
static size_t
components(const struct gsc_mask *m, int *edge)
{
	size_t w = m->w, h = m->h, n = 0;
	unsigned char *seen = calloc(w * h, 1);
	size_t *stack = malloc(w * h * sizeof *stack);
	require(seen && stack);
	*edge = 0;
	for (size_t s = 0; s < w * h; s++) {
		if (!m->px[s] || seen[s])
			continue;
		n++;
		size_t top = 0;
		stack[top++] = s;
		seen[s] = 1;
		while (top) {
			size_t q = stack[--top], x = q % w, y = q / w;
			if (x == 0 || y == 0 || x == w - 1 || y == h - 1)
				*edge = 1;
			for (int dy = -1; dy <= 1; dy++)
				for (int dx = -1; dx <= 1; dx++) {
					if ((!x && dx < 0) || (!y && dy < 0) ||
					    (x == w - 1 && dx > 0) ||
					    (y == h - 1 && dy > 0))
						continue;
					size_t r = (y + dy) * w + (x + dx);
					if (m->px[r] && !seen[r]) {
						seen[r] = 1;
						stack[top++] = r;
					}
				}
		}
	}
	free(seen);
	free(stack);
	return n;
}

static void
test_artic_names(void)
{
	const char *const *nm = gsc_artic_names();
	size_t n = 0;
	for (; nm[n]; n++)
		for (size_t k = 0; k < n; k++)
			check(strcmp(nm[k], nm[n]) != 0);
	check(n >= 8);
	struct gsc_artic *a = NULL;
	struct gsc_err err = {""};
	assert_eq(gsc_artic_pose("teapot", 0, 5, 0, &a, &err), GSC_ENOTFOUND);
	check(a == NULL && strstr(err.msg, "scissors"));
	assert_eq(gsc_artic_pose("scissors", 5, 5, 0, &a, &err), GSC_ERANGE);
	assert_eq(gsc_artic_pose("scissors", 0, 0, 0, &a, &err), GSC_ERANGE);
	check(a == NULL);
	gsc_artic_free(NULL);

	struct gsc_artic *s = artic("scissors", 0, 5, 0), *p = artic("pliers", 0, 5, 0);
	struct gsc_shapegen_opts o;
	struct gsc_point q, x = {128, 128};
	struct gsc_mask *m = NULL;
	gsc_shapegen_opts_init(&o);
	assert_eq(gsc_artic_map(s, &o, p, &o, x, &q), GSC_EINVAL);
	o.scale = 0;
	assert_eq(gsc_artic_map(s, &o, s, &o, x, &q), GSC_ERANGE);
	assert_eq(gsc_artic_render(s, &o, &m, &err), GSC_ERANGE);
	check(m == NULL);
	gsc_shapegen_opts_init(&o);
	o.width = 0;
	assert_eq(gsc_artic_render(s, &o, &m, &err), GSC_ERANGE);
	gsc_artic_free(s);
	gsc_artic_free(p);
}

/* Every pose of every object, on the schedule and jittered, at a random
 * placement and with 1 px of noise: one 8-connected piece inside the
 * canvas, whose traced outline encloses about the mask's pixels: the
 * pixel-centre polygon loses half a pixel along its perimeter, and gains
 * any hole (two limbs touching) the outer contour closes, which must stay
 * small. */
static void
test_artic_connected(void)
{
	const char *const *nm = gsc_artic_names();
	for (size_t i = 0; nm[i]; i++)
		for (size_t k = 0; k < 7; k++)
			for (int v = 0; v < 3; v++) {
				uint64_t seed = v ? 1 + (uint64_t)(rnd() * 1e9) : 0;
				struct gsc_artic *a = artic(nm[i], k, 7, seed);
				struct gsc_shapegen_opts o;
				artic_place_random(&o);
				if (v == 2) {
					o.noise = 1;
					o.seed = seed;
				}
				struct gsc_mask *m = artic_mask(a, &o);
				int edge;
				size_t nc = components(m, &edge), px = 0;
				if (nc != 1 || edge)
					fprintf(stderr, "%s pose %zu seed %llu: %zu "
						"components%s\n", nm[i], k,
						(unsigned long long)seed, nc,
						edge ? ", on the edge" : "");
				assert_eq(nc, 1);
				check(!edge);
				for (size_t q = 0; q < m->w * m->h; q++)
					px += m->px[q];
				struct gsc_contour *c = NULL;
				require(gsc_contour_trace(m, &c, NULL) == 0);
				double area = -gsc_contour_area(c);
				double hole = area - ((double)px -
						      0.5 * gsc_contour_perimeter(c));
				if (fabs(hole) > 0.05 * (double)px)
					fprintf(stderr, "%s pose %zu seed %llu: "
						"area %.0f of %zu px\n", nm[i], k,
						(unsigned long long)seed, area, px);
				check(fabs(hole) <= 0.05 * (double)px);
				gsc_contour_free(c);
				gsc_mask_free(m);
				gsc_artic_free(a);
			}
}

/* Every joint takes a different angle in every pose, and the
 * silhouettes differ. */
static void
test_artic_poses_differ(void)
{
	const char *const *nm = gsc_artic_names();
	const size_t K = 5;
	for (size_t i = 0; nm[i]; i++) {
		struct gsc_artic *a[5];
		struct gsc_mask *m[5];
		double ang[5][32];
		struct gsc_shapegen_opts o;
		gsc_shapegen_opts_init(&o);
		o.width = o.height = 320;
		size_t nj = 0;
		for (size_t k = 0; k < K; k++) {
			a[k] = artic(nm[i], k, K, 0);
			nj = gsc_artic_joints(a[k], NULL, ang[k], NULL, 32);
			require(nj <= 32);
			m[k] = artic_mask(a[k], &o);
		}
		check(nj >= 2);
		for (size_t k = 0; k < K; k++)
			for (size_t l = k + 1; l < K; l++) {
				for (size_t j = 0; j < nj; j++)
					check(fabs(ang[k][j] - ang[l][j]) > 1e-3);
				size_t diff = 0, area = 0;
				for (size_t q = 0; q < m[k]->w * m[k]->h; q++) {
					diff += m[k]->px[q] != m[l]->px[q];
					area += m[k]->px[q];
				}
				if (diff < area / 10)
					fprintf(stderr, "%s: poses %zu and %zu differ by "
						"%zu of %zu px\n", nm[i], k, l, diff, area);
				check(diff >= area / 10);
			}
		/* A seed jitters the angles, and repeats. */
		struct gsc_artic *b = artic(nm[i], 2, K, 7), *c = artic(nm[i], 2, K, 7);
		double bj[32], cj[32];
		gsc_artic_joints(b, NULL, bj, NULL, 32);
		gsc_artic_joints(c, NULL, cj, NULL, 32);
		size_t moved = 0;
		for (size_t j = 0; j < nj; j++) {
			assert_near(bj[j], cj[j], 0);
			moved += bj[j] != ang[2][j];
		}
		check(moved > 0);
		gsc_artic_free(b);
		gsc_artic_free(c);
		for (size_t k = 0; k < K; k++) {
			gsc_artic_free(a[k]);
			gsc_mask_free(m[k]);
		}
	}
}

/* The map of a pose onto itself, same placement, is the identity; onto
 * itself at another placement it is that change of placement exactly, and
 * lands on the other rendering's boundary: within 2 px of it (a boundary
 * pixel moves by up to a px between two pixel grids) but for a few points
 * at the tip of a narrow gap (the handles of closed pliers, 2 degrees
 * apart), which moves along the gap by many px when its width changes by a
 * fraction of one. */
static void
test_artic_map_placement(void)
{
	const char *const *nm = gsc_artic_names();
	for (size_t i = 0; nm[i]; i++) {
		struct gsc_artic *a = artic(nm[i], (size_t)(rnd() * 5), 5, 3);
		struct gsc_shapegen_opts o1, o2;
		artic_place_random(&o1);
		artic_place_random(&o2);
		struct gsc_contour *c1 = artic_trace(a, &o1), *c2 = artic_trace(a, &o2);
		double k = o2.scale / o1.scale, ca = cos(o2.rotation - o1.rotation);
		double sa = sin(o2.rotation - o1.rotation), worst = 0;
		size_t far = 0;
		for (size_t j = 0; j < c1->n; j++) {
			struct gsc_point p = c1->p[j], q, r;
			require(gsc_artic_map(a, &o1, a, &o1, p, &q) == 0);
			assert_near(q.x, p.x, 1e-9);
			assert_near(q.y, p.y, 1e-9);
			require(gsc_artic_map(a, &o1, a, &o2, p, &q) == 0);
			double dx = p.x - o1.cx, dy = p.y - o1.cy;
			r.x = o2.cx + k * (dx * ca + dy * sa);
			r.y = o2.cy + k * (-dx * sa + dy * ca);
			worst = fmax(worst, hypot(q.x - r.x, q.y - r.y));
			double best = INFINITY;
			for (size_t l = 0; l < c2->n; l++)
				best = fmin(best, hypot(c2->p[l].x - q.x,
							c2->p[l].y - q.y));
			far += best > 2;
		}
		assert_near(worst, 0, 1e-9);
		if (far > c1->n / 25)
			fprintf(stderr, "%s: %zu of %zu mapped points off the "
				"rendered boundary\n", nm[i], far, c1->n);
		check(far <= c1->n / 25);
		gsc_contour_free(c1);
		gsc_contour_free(c2);
		gsc_artic_free(a);
	}
}

/* A -> B -> A returns to the start for boundary points away from the
 * joints and visible in both poses (on the traced boundary of B too, not
 * hidden under another part), where the part a point lies on is
 * unambiguous (no other part's outline within 2 px, in either pose: not
 * where one part crosses another); the part is the same in both. */
static void
test_artic_roundtrip(void)
{
	const char *const *nm = gsc_artic_names();
	for (size_t i = 0; nm[i]; i++)
		for (size_t t = 0; t < 3; t++) {
			size_t ka = (size_t)(rnd() * 5), kb = (ka + 1 + t) % 5;
			struct gsc_artic *a = artic(nm[i], ka, 5, 11 + t);
			struct gsc_artic *b = artic(nm[i], kb, 5, 11 + t);
			struct gsc_shapegen_opts oa, ob;
			artic_place_random(&oa);
			artic_place_random(&ob);
			struct gsc_point ja[32], jb[32];
			size_t nj = gsc_artic_joints(a, &oa, NULL, ja, 32);
			gsc_artic_joints(b, &ob, NULL, jb, 32);
			struct gsc_contour *c = artic_trace(a, &oa);
			struct gsc_contour *cb = artic_trace(b, &ob);
			size_t used = 0, bad = 0;
			/* Away from a joint: beyond the widest part's radius
			 * and a margin. */
			double ra = 12 * oa.scale, rb = 12 * ob.scale;
			for (size_t j = 0; j < c->n; j++) {
				struct gsc_point p = c->p[j], q, r;
				require(gsc_artic_map(a, &oa, b, &ob, p, &q) == 0);
				int near = 0;
				for (size_t l = 0; l < nj; l++)
					near |= hypot(p.x - ja[l].x, p.y - ja[l].y) < ra ||
						hypot(q.x - jb[l].x, q.y - jb[l].y) < rb;
				double vis = INFINITY;
				for (size_t l = 0; l < cb->n && !near; l++)
					vis = fmin(vis, hypot(cb->p[l].x - q.x,
							      cb->p[l].y - q.y));
				double ma, mb;
				size_t pa = gsc_artic_part(a, &oa, p, &ma);
				size_t pb = gsc_artic_part(b, &ob, q, &mb);
				if (near || vis > 1.5 || ma < 2 || mb < 2)
					continue;
				used++;
				assert_eq(pa, pb);
				require(gsc_artic_map(b, &ob, a, &oa, q, &r) == 0);
				if (hypot(r.x - p.x, r.y - p.y) > 1e-6) {
					bad++;
					fprintf(stderr, "%s %zu -> %zu: (%.2f, %.2f) "
						"comes back at (%.2f, %.2f)\n", nm[i],
						ka, kb, p.x, p.y, r.x, r.y);
				}
			}
			if (used <= c->n / 5)
				fprintf(stderr, "%s %zu -> %zu: %zu of %zu points "
					"away from joints\n", nm[i], ka, kb, used,
					c->n);
			assert_eq(bad, 0);
			check(used > c->n / 5);
			gsc_contour_free(c);
			gsc_contour_free(cb);
			gsc_artic_free(a);
			gsc_artic_free(b);
		}
}

/* The bench's error measure: zero for the true correspondence, the shift
 * for a shifted one. */
static void
test_artic_match_errors(void)
{
	struct gsc_desc_opts dopt;
	gsc_desc_opts_init(&dopt);
	dopt.n_points = 100;
	struct gsc_artic *a = artic("human", 1, 5, 0), *b = artic("human", 3, 5, 0);
	struct gsc_shapegen_opts oa, ob;
	artic_place_random(&oa);
	artic_place_random(&ob);
	struct gsc_contour *ca = artic_trace(a, &oa), *cb = artic_trace(b, &ob);
	struct gsc_desc *da = NULL, *db = NULL;
	require(gsc_desc_compute(ca, &dopt, &da, NULL) == 0);
	require(gsc_desc_compute(cb, &dopt, &db, NULL) == 0);
	uint32_t *to = malloc(da->n * sizeof *to);
	double *e = malloc(da->n * sizeof *e);
	require(to && e);
	for (size_t i = 0; i < da->n; i++) {
		struct gsc_point q;
		require(gsc_artic_map(a, &oa, b, &ob, da->p[i], &q) == 0);
		double best = INFINITY;
		for (size_t j = 0; j < db->n; j++) {
			double d = hypot(db->p[j].x - q.x, db->p[j].y - q.y);
			if (d < best) {
				best = d;
				to[i] = (uint32_t)j;
			}
		}
	}
	require(gsc_artic_match_errors(a, &oa, da, b, &ob, db, to, e) == 0);
	for (size_t i = 0; i < da->n; i++)
		assert_near(e[i], 0, 0);
	for (size_t i = 0; i < da->n; i++)
		to[i] = (uint32_t)((to[i] + 7) % db->n);
	require(gsc_artic_match_errors(a, &oa, da, b, &ob, db, to, e) == 0);
	for (size_t i = 0; i < da->n; i++)
		assert_near(e[i], 0.07, 1e-6);
	free(to);
	free(e);
	gsc_desc_free(da);
	gsc_desc_free(db);
	gsc_contour_free(ca);
	gsc_contour_free(cb);
	gsc_artic_free(a);
	gsc_artic_free(b);
}

/* Noise is deterministic by seed, the same material bumps in every pose,
 * and moves the outline by about its amplitude. */
static void
test_artic_noise(void)
{
	struct gsc_artic *a = artic("dog", 2, 5, 0);
	struct gsc_shapegen_opts o;
	gsc_shapegen_opts_init(&o);
	o.width = o.height = 320;
	struct gsc_mask *clean = artic_mask(a, &o);
	o.noise = 2;
	o.seed = 5;
	struct gsc_mask *n1 = artic_mask(a, &o), *n2 = artic_mask(a, &o);
	o.seed = 6;
	struct gsc_mask *n3 = artic_mask(a, &o);
	size_t d12 = 0, d13 = 0, d0 = 0;
	for (size_t q = 0; q < clean->w * clean->h; q++) {
		d12 += n1->px[q] != n2->px[q];
		d13 += n1->px[q] != n3->px[q];
		d0 += n1->px[q] != clean->px[q];
	}
	assert_eq(d12, 0);
	check(d13 > 0);
	check(d0 > 0);
	gsc_mask_free(clean);
	gsc_mask_free(n1);
	gsc_mask_free(n2);
	gsc_mask_free(n3);
	gsc_artic_free(a);
}

int
main(int argc, char **argv)
{
	uint64_t seed = test_seed(argc, argv, (uint64_t)time(NULL));
	rng_state = seed;

	test_every_shape();
	test_placement();
	test_render_label();
	test_twins();
	test_noise();
	test_udist();
	test_errors();
	test_deform_identity();
	test_deform_placement();
	test_deform_seed();
	test_deform_stretch();
	test_deform_kimia();
	test_deform_collision();
	test_deform_errors();
	test_artic_names();
	test_artic_connected();
	test_artic_poses_differ();
	test_artic_map_placement();
	test_artic_roundtrip();
	test_artic_match_errors();
	test_artic_noise();
	return test_exit();
}
