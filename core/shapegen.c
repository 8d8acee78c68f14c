/* shapegen.c: the built-in test silhouettes of gsc-shapegen.h, with a known
 * material parameter u at every vertex so that tests and benchmarks can
 * score a correspondence against the truth, and their rasterisation. */

/*
 * Construction.  Each shape is drawn once in a canonical frame (pixels, y
 * down, about 100 px across, centred on its bounding box) as a dense closed
 * path: straight edges with circular fillets at the corners, or a sampled
 * parametric curve.  The path is oriented counter-clockwise on screen and
 * resampled to n vertices equally spaced in arc length, vertex k getting
 * u = k / n, so u is the arc-length fraction of the undeformed shape and
 * u = 0 sits at the shape's first corner.
 *
 * Deformed twins.  "L-bent", "mushroom-bent" and "hand-bent" are their base
 * shape's canonical polygon (same n, same u) passed through one or more
 * bendings, so the same u is the same material point in both: the
 * correspondence the paper's Fig. 1 and Fig. 3 draw by hand.  A bending
 * acts on the points of an arm beyond a joint line: with t the distance
 * along the arm's axis past the joint and d the signed offset from it, the
 * point moves to C(t) + d N(t), where the axis C turns by
 * phi(t) = theta * smoothstep(t / w) over a joint of width w and runs
 * straight beyond.  C keeps its arc length, so the arm is bent, not
 * stretched; the offset sides lengthen and shorten by |d| theta in equal
 * measure, and |d| phi' < 1 everywhere keeps the inner side from folding.
 *
 * Placement and noise.  Scale, then noise along the vertex normals, then a
 * rotation counter-clockwise on screen (x' = x cos a + y sin a,
 * y' = -x sin a + y cos a in y-down coordinates) about the shape's centre,
 * then the translation to (cx, cy).  Noise is a function of u (a few random
 * sinusoids with whole numbers of periods per perimeter, so it closes up,
 * plus a little independent jitter per vertex) drawn from a splitmix64
 * stream seeded by o->seed: deterministic, the same for a shape and its
 * twin, and applied before the rotation so that rotating a noisy shape is
 * exactly the rotated noisy shape.
 *
 * Deforming any contour (gsc_shapegen_deform).  The same bending, about a
 * joint drawn from the seed: a random axis direction e through the
 * centroid, the joint line across it at a uniform position within the
 * middle 60% of the shape's extent along e, the part beyond it turned by
 * theta uniform in [-bend, bend] over a band of width w centred on the
 * line, with the axis placed half-way along the shape's chord in the band.
 * w is 15% of the shape's size (its larger extent along e and across e),
 * widened where needed so that |d| phi' = 1.5 |d theta| / w stays below
 * 0.6 for every vertex in the band: a compact blob curves gently over
 * most of its length, a limb bends at a joint.  That keeps the map locally
 * one-to-one, but two parts swung into each other (the bar of a T bent
 * onto its base) can still cross; so the bent polygon's self-crossings are
 * counted (a uniform grid of segments, O(n) for a dense contour) and a
 * bend that adds any is redrawn with a smaller angle, up to
 * SHAPEGEN_BEND_TRIES times, then dropped (a non-simple input, such as a
 * traced one-pixel spur, only must not gain crossings).  The wide band
 * makes that rare: on the traced Kimia-99 and -216 silhouettes, 20 seeds
 * each, the first draw was kept in all 6300 bends at bend = 30 degrees and
 * at 40; on an I (two bars 100 px wide joined by a stem 8 x 40) at 90
 * degrees 12 bends in 500 needed a second draw and none was dropped.  A
 * bend of 250-450 vertices costs about 0.3 ms.  Then the stretch
 * p += stretch (p . v) v along a random unit v, and placement and noise as
 * above; the noise parameter is the arc-length fraction of the input (u
 * may be anything, or absent).
 */
#include <assert.h>
#include <cairo.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "gsc-shapegen.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* Longest step of the dense path along a curve, in px: the chord error of
 * a fillet of radius 2 is then 0.004 px, far below the pixel grid. */
#define SHAPEGEN_STEP 0.25
/* Share of the noise amplitude that is per-vertex jitter; the rest is the
 * smooth part. */
#define SHAPEGEN_JITTER 0.15
#define SHAPEGEN_NWAVES 4

/* A growing array of points: the dense canonical outline. */
struct shapegen_path {
	size_t n, cap;
	struct gsc_point *p;
};

/* A polygon corner with the radius of its fillet (0 = sharp). */
struct shapegen_vert {
	double x, y, r;
};

/* One bending of an arm (see the narrative above): joint point o on the
 * arm's axis, axis direction e pointing along the arm, f the unit
 * perpendicular that the axis turns towards, joint width w, total angle
 * theta; only points with |d| <= dmax are moved. */
struct shapegen_bend {
	double ox, oy, ex, ey, fx, fy;
	double w, theta, dmax;
};

#define SHAPEGEN_MAXBENDS 2

struct shapegen_shape {
	const char *name;
	int (*build)(struct shapegen_path *pa);
	size_t nbends;
	struct shapegen_bend bend[SHAPEGEN_MAXBENDS];
};

static int
shapegen_push(struct shapegen_path *pa, double x, double y)
{
	if (pa->n == pa->cap) {
		size_t cap = pa->cap ? 2 * pa->cap : 1024;
		struct gsc_point *p = realloc(pa->p, cap * sizeof *p);
		if (!p)
			return GSC_ENOMEM;
		pa->p = p;
		pa->cap = cap;
	}
	pa->p[pa->n].x = x;
	pa->p[pa->n].y = y;
	pa->n++;
	return 0;
}

/* Appends corner b, entered from a and left towards c, as a circular arc
 * of radius b->r tangent to both edges (or as the bare point when b->r is
 * 0 or the edges are collinear).  A fillet never takes more than half of
 * either edge, so neighbouring fillets cannot overlap; the radius shrinks
 * to fit when it would. */
static int
shapegen_corner(struct shapegen_path *pa, const struct shapegen_vert *a,
		const struct shapegen_vert *b, const struct shapegen_vert *c)
{
	double l1 = hypot(b->x - a->x, b->y - a->y);
	double l2 = hypot(c->x - b->x, c->y - b->y);
	int rc;

	if (b->r <= 0 || l1 <= 0 || l2 <= 0)
		return shapegen_push(pa, b->x, b->y);
	double d1x = (b->x - a->x) / l1, d1y = (b->y - a->y) / l1;
	double d2x = (c->x - b->x) / l2, d2y = (c->y - b->y) / l2;
	double turn = atan2(d1x * d2y - d1y * d2x, d1x * d2x + d1y * d2y);
	if (fabs(turn) < 1e-9)
		return shapegen_push(pa, b->x, b->y);
	double r = b->r;
	double t = r * tan(fabs(turn) / 2);
	double tmax = 0.5 * (l1 < l2 ? l1 : l2);
	if (t > tmax) {
		t = tmax;
		r = t / tan(fabs(turn) / 2);
	}
	/* Tangent point on the incoming edge, and the centre on the inside
	 * of the turn; the arc sweeps the turning angle. */
	double p1x = b->x - d1x * t, p1y = b->y - d1y * t;
	double s = turn > 0 ? 1.0 : -1.0;
	double ccx = p1x - s * r * d1y, ccy = p1y + s * r * d1x;
	double a0 = atan2(p1y - ccy, p1x - ccx);
	size_t steps = (size_t)ceil(fabs(turn) * r / SHAPEGEN_STEP);
	if (steps < 2)
		steps = 2;
	for (size_t k = 0; k <= steps; k++) {
		double ang = a0 + turn * (double)k / (double)steps;
		if ((rc = shapegen_push(pa, ccx + r * cos(ang),
					ccy + r * sin(ang))))
			return rc;
	}
	return 0;
}

/* Appends the corners v[0..n-1] of an open run that the path enters from
 * `prev` and leaves towards `next`. */
static int
shapegen_run(struct shapegen_path *pa, const struct shapegen_vert *prev,
	     const struct shapegen_vert *v, size_t n,
	     const struct shapegen_vert *next)
{
	for (size_t i = 0; i < n; i++) {
		int rc = shapegen_corner(pa, i ? &v[i - 1] : prev, &v[i],
					 i + 1 < n ? &v[i + 1] : next);
		if (rc)
			return rc;
	}
	return 0;
}

/* Appends the closed polygon v[0..n-1] with filleted corners. */
static int
shapegen_polygon(struct shapegen_path *pa, const struct shapegen_vert *v,
		 size_t n)
{
	return shapegen_run(pa, &v[n - 1], v, n, &v[0]);
}

/* The path's last point, as a sharp corner (for shapegen_run). */
static struct shapegen_vert
shapegen_last(const struct shapegen_path *pa)
{
	struct shapegen_vert v = {pa->p[pa->n - 1].x, pa->p[pa->n - 1].y, 0};
	return v;
}

static struct shapegen_vert
shapegen_first(const struct shapegen_path *pa)
{
	struct shapegen_vert v = {pa->p[0].x, pa->p[0].y, 0};
	return v;
}

/* Appends the arc of the ellipse centred at (x0, y0) with semi-axes a, b
 * from parameter t0 to t1 (radians, screen angle measured upwards), ends
 * included. */
static int
shapegen_ellarc(struct shapegen_path *pa, double x0, double y0, double a,
		double b, double t0, double t1)
{
	double big = a > b ? a : b;
	size_t steps = (size_t)ceil(fabs(t1 - t0) * big / SHAPEGEN_STEP);
	if (steps < 2)
		steps = 2;
	for (size_t k = 0; k <= steps; k++) {
		double t = t0 + (t1 - t0) * (double)k / (double)steps;
		int rc = shapegen_push(pa, x0 + a * cos(t), y0 - b * sin(t));
		if (rc)
			return rc;
	}
	return 0;
}

static int
shapegen_build_circle(struct shapegen_path *pa)
{
	/* The closing point would repeat the first: drop it. */
	int rc = shapegen_ellarc(pa, 0, 0, 50, 50, 0, 2 * M_PI);
	if (!rc)
		pa->n--;
	return rc;
}

static int
shapegen_build_ellipse(struct shapegen_path *pa)
{
	int rc = shapegen_ellarc(pa, 0, 0, 50, 25, 0, 2 * M_PI);
	if (!rc)
		pa->n--;
	return rc;
}

static int
shapegen_build_star(struct shapegen_path *pa)
{
	struct shapegen_vert v[10];
	for (size_t i = 0; i < 10; i++) {
		double a = -M_PI / 2 + (double)i * M_PI / 5;
		double r = i % 2 ? 21.0 : 52.0;
		v[i].x = r * cos(a);
		v[i].y = r * sin(a);
		v[i].r = 2.5;
	}
	return shapegen_polygon(pa, v, 10);
}

static int
shapegen_build_triangle(struct shapegen_path *pa)
{
	static const struct shapegen_vert v[] = {
		{0, -57.7, 5}, {-50, 28.9, 5}, {50, 28.9, 5},
	};
	return shapegen_polygon(pa, v, sizeof v / sizeof v[0]);
}

static int
shapegen_build_cross(struct shapegen_path *pa)
{
	static const struct shapegen_vert v[] = {
		{-16, -50, 3}, {-16, -16, 3}, {-50, -16, 3}, {-50, 16, 3},
		{-16, 16, 3},  {-16, 50, 3},  {16, 50, 3},   {16, 16, 3},
		{50, 16, 3},   {50, -16, 3},  {16, -16, 3},  {16, -50, 3},
	};
	return shapegen_polygon(pa, v, sizeof v / sizeof v[0]);
}

/* Fig. 1: a tall upright arm and a shorter foot, 24 px thick.  The foot is
 * what "L-bent" bends. */
static int
shapegen_build_l(struct shapegen_path *pa)
{
	static const struct shapegen_vert v[] = {
		{-40, -50, 3}, {-40, 50, 3}, {40, 50, 3},
		{40, 26, 3},   {-16, 26, 3}, {-16, -50, 3},
	};
	return shapegen_polygon(pa, v, sizeof v / sizeof v[0]);
}

/* Fig. 3: a domed cap over a slightly tapering stem.  The dome is the
 * curve y = -8 - 26 (1 - (x/50)^2)^0.7, whose rims meet the gills at an
 * angle rather than falling vertically, so that a drooping cap still looks
 * like a cap. */
static int
shapegen_build_mushroom(struct shapegen_path *pa)
{
	static const struct shapegen_vert v[] = {
		{-14, -2, 4}, {-12, 46, 5}, {12, 46, 5}, {14, -2, 4},
	};
	const size_t steps = 2000;
	int rc;
	/* Cap top from the right rim over the dome to the left rim (sharp
	 * rims), then the gills and the stem. */
	for (size_t k = 0; k <= steps; k++) {
		double x = 50 - 100 * (double)k / (double)steps;
		double q = fmax(0, 1 - (x / 50) * (x / 50));
		if ((rc = shapegen_push(pa, x, -8 - 26 * pow(q, 0.7))))
			return rc;
	}
	struct shapegen_vert prev = shapegen_last(pa);
	struct shapegen_vert next = shapegen_first(pa);
	return shapegen_run(pa, &prev, v, sizeof v / sizeof v[0], &next);
}

static int
shapegen_build_heart(struct shapegen_path *pa)
{
	/* The classic parametric heart, 3.1 px per unit, y flipped. */
	const size_t steps = 8192;
	for (size_t k = 0; k < steps; k++) {
		double t = 2 * M_PI * (double)k / (double)steps;
		double s = sin(t);
		double x = 16 * s * s * s;
		double y = 13 * cos(t) - 5 * cos(2 * t) - 2 * cos(3 * t) -
			   cos(4 * t);
		int rc = shapegen_push(pa, 3.1 * x, -3.1 * y - 9);
		if (rc)
			return rc;
	}
	return 0;
}

/* A fish swimming left: elliptic body, a dorsal fin swept back, a forked
 * tail. */
static int
shapegen_build_fish(struct shapegen_path *pa)
{
	const double x0 = -7, a = 40, b = 21;
	const double tj = acos(35.0 / 40.0); /* body meets tail at x = 28 */
	const double fin0 = 65 * M_PI / 180, fin1 = 115 * M_PI / 180;
	static const struct shapegen_vert tail[] = {
		{50, 26, 3}, {40, 0, 2}, {50, -26, 3},
	};
	static const struct shapegen_vert fin = {6, -34, 3};
	struct shapegen_vert prev, next;
	int rc;

	if ((rc = shapegen_ellarc(pa, x0, 0, a, b, tj, fin0)))
		return rc;
	prev = shapegen_last(pa);
	next.x = x0 + a * cos(fin1);
	next.y = -b * sin(fin1);
	next.r = 0;
	if ((rc = shapegen_run(pa, &prev, &fin, 1, &next)))
		return rc;
	if ((rc = shapegen_ellarc(pa, x0, 0, a, b, fin1, 2 * M_PI - tj)))
		return rc;
	prev = shapegen_last(pa);
	next = shapegen_first(pa);
	return shapegen_run(pa, &prev, tail, sizeof tail / sizeof tail[0],
			    &next);
}

/* An open right hand, palm towards the viewer: four fingers up, the thumb
 * out to the left.  "hand-bent" bends the index and the little finger. */
static int
shapegen_build_hand(struct shapegen_path *pa)
{
	static const struct shapegen_vert v[] = {
		{-20, 62, 2},     {20, 62, 2},      {27, 44, 6},
		{30, 20, 6},      {30, -32, 6},     {18, -32, 6},
		{18, 0, 2},       {14, 0, 2},       {14, -43, 6},
		{2, -43, 6},      {2, 0, 2},        {-2, 0, 2},
		{-2, -46, 6},     {-14, -46, 6},    {-14, 0, 2},
		{-18, 0, 2},      {-18, -40, 6},    {-30, -40, 6},
		{-30, 16, 4},     {-52.9, -0.1, 6}, {-60.4, 10.5, 6},
		{-34, 36, 6},     {-27, 50, 5},
	};
	return shapegen_polygon(pa, v, sizeof v / sizeof v[0]);
}

#define SHAPEGEN_DEG (M_PI / 180)

/* The table.  Twins share their base's builder; the bendings are in the
 * builder's frame.  Joints: L at the inner corner (x = -16, axis along the
 * middle of the foot), the foot bent down by 50 degrees over 26 px; the
 * mushroom at x = +-16, just past the stem, each side of the cap drooping
 * 45 degrees over 34 px about an axis half-way through the cap's thickness
 * there; the hand at the knuckles (y = 0) of the index and little fingers,
 * bent outwards by 45 degrees over 14 px.  On the inner side of each bend
 * |d| phi' stays below 0.6, far from folding. */
static const struct shapegen_shape shapegen_shapes[] = {
	{.name = "circle", .build = shapegen_build_circle},
	{.name = "ellipse", .build = shapegen_build_ellipse},
	{.name = "star", .build = shapegen_build_star},
	{.name = "triangle", .build = shapegen_build_triangle},
	{.name = "cross", .build = shapegen_build_cross},
	{.name = "L", .build = shapegen_build_l},
	{.name = "L-bent", .build = shapegen_build_l, .nbends = 1,
	 .bend = {{-16, 38, 1, 0, 0, 1, 26, 50 * SHAPEGEN_DEG, INFINITY}}},
	{.name = "mushroom", .build = shapegen_build_mushroom},
	{.name = "mushroom-bent", .build = shapegen_build_mushroom,
	 .nbends = 2,
	 .bend = {{16, -16, 1, 0, 0, 1, 34, 45 * SHAPEGEN_DEG, INFINITY},
	  {-16, -16, -1, 0, 0, 1, 34, 45 * SHAPEGEN_DEG, INFINITY}}},
	{.name = "heart", .build = shapegen_build_heart},
	{.name = "fish", .build = shapegen_build_fish},
	{.name = "hand", .build = shapegen_build_hand},
	{.name = "hand-bent", .build = shapegen_build_hand, .nbends = 2,
	 .bend = {{24, 0, 0, -1, 1, 0, 14, 45 * SHAPEGEN_DEG, 8},
	  {-24, 0, 0, -1, -1, 0, 14, 45 * SHAPEGEN_DEG, 8}}},
};

#define SHAPEGEN_NSHAPES (sizeof shapegen_shapes / sizeof shapegen_shapes[0])

const char *const *
gsc_shapegen_names(void)
{
	static const char *names[SHAPEGEN_NSHAPES + 1] = {
		"circle", "ellipse", "star", "triangle", "cross",
		"L", "L-bent", "mushroom", "mushroom-bent",
		"heart", "fish", "hand", "hand-bent", NULL,
	};
	return names;
}

void
gsc_shapegen_opts_init(struct gsc_shapegen_opts *o)
{
	assert(o);
	memset(o, 0, sizeof *o);
	o->rotation = 0;
	o->scale = 1;
	o->cx = NAN;
	o->cy = NAN;
	o->width = 256;
	o->height = 256;
	o->noise = 0;
	o->seed = 1;
	o->n = 2000;
}

/* splitmix64 (Steele, Lea and Flood): tiny, and every seed is good. */
static uint64_t
shapegen_rand(uint64_t *s)
{
	uint64_t z = (*s += 0x9e3779b97f4a7c15u);
	z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9u;
	z = (z ^ (z >> 27)) * 0x94d049bb133111ebu;
	return z ^ (z >> 31);
}

/* Uniform in [0, 1). */
static double
shapegen_uniform(uint64_t *s)
{
	return (double)(shapegen_rand(s) >> 11) * (1.0 / 9007199254740992.0);
}

static double
shapegen_smoothstep(double x)
{
	if (x <= 0)
		return 0;
	if (x >= 1)
		return 1;
	return x * x * (3 - 2 * x);
}

/* The bent axis at distance t past the joint: C = integral of
 * (cos phi, sin phi), by Simpson's rule over the joint (phi is a cubic
 * there, so 64 intervals are exact to ~1e-10 px) and exactly beyond. */
static void
shapegen_bend_axis(const struct shapegen_bend *b, double t, double *cx,
		   double *cy, double *phi)
{
	const size_t m = 64;
	double tj = t < b->w ? t : b->w;
	double h = tj / (double)m, sx = 0, sy = 0;
	for (size_t k = 0; k <= m; k++) {
		double f = b->theta * shapegen_smoothstep((double)k * h / b->w);
		double wgt = (k == 0 || k == m) ? 1 : (k % 2 ? 4 : 2);
		sx += wgt * cos(f);
		sy += wgt * sin(f);
	}
	sx *= h / 3;
	sy *= h / 3;
	*phi = b->theta * shapegen_smoothstep(t / b->w);
	if (t > b->w) {
		sx += (t - b->w) * cos(b->theta);
		sy += (t - b->w) * sin(b->theta);
	}
	*cx = sx;
	*cy = sy;
}

static void
shapegen_bend_apply(const struct shapegen_bend *b, struct gsc_contour *c)
{
	for (size_t i = 0; i < c->n; i++) {
		double dx = c->p[i].x - b->ox, dy = c->p[i].y - b->oy;
		double t = dx * b->ex + dy * b->ey;
		double d = dx * b->fx + dy * b->fy;
		double ax, ay, phi;
		if (t <= 0 || fabs(d) > b->dmax)
			continue;
		shapegen_bend_axis(b, t, &ax, &ay, &phi);
		double pe = ax - d * sin(phi), pf = ay + d * cos(phi);
		c->p[i].x = b->ox + pe * b->ex + pf * b->fx;
		c->p[i].y = b->oy + pe * b->ey + pf * b->fy;
	}
}

/* Orients the dense path counter-clockwise on screen (negative shoelace
 * area with y down), keeping its first point, and resamples it to n
 * vertices equally spaced in arc length with u = k / n. */
static int
shapegen_resample(struct shapegen_path *pa, size_t n, struct gsc_contour **out)
{
	struct gsc_contour *c = NULL;
	double *s = NULL, area = 0;
	size_t m = pa->n;
	int rc = 0;

	assert(m >= 3);
	for (size_t i = 0; i < m; i++) {
		const struct gsc_point *a = &pa->p[i], *b = &pa->p[(i + 1) % m];
		area += a->x * b->y - b->x * a->y;
	}
	if (area > 0) {
		for (size_t i = 1, j = m - 1; i < j; i++, j--) {
			struct gsc_point t = pa->p[i];
			pa->p[i] = pa->p[j];
			pa->p[j] = t;
		}
	}
	s = malloc((m + 1) * sizeof *s);
	c = gsc_contour_new(n);
	if (!s || !c) {
		rc = GSC_ENOMEM;
		goto out;
	}
	c->u = malloc(n * sizeof *c->u);
	if (!c->u) {
		rc = GSC_ENOMEM;
		goto out;
	}
	s[0] = 0;
	for (size_t i = 0; i < m; i++) {
		const struct gsc_point *a = &pa->p[i], *b = &pa->p[(i + 1) % m];
		s[i + 1] = s[i] + hypot(b->x - a->x, b->y - a->y);
	}
	size_t j = 0;
	for (size_t k = 0; k < n; k++) {
		double target = s[m] * (double)k / (double)n;
		while (j + 1 < m && s[j + 1] <= target)
			j++;
		const struct gsc_point *a = &pa->p[j], *b = &pa->p[(j + 1) % m];
		double seg = s[j + 1] - s[j];
		double f = seg > 0 ? (target - s[j]) / seg : 0;
		c->p[k].x = a->x + f * (b->x - a->x);
		c->p[k].y = a->y + f * (b->y - a->y);
		c->u[k] = (double)k / (double)n;
	}
out:
	free(s);
	if (rc) {
		gsc_contour_free(c);
		c = NULL;
	}
	*out = c;
	return rc;
}

/* Displaces each vertex along its normal by the noise field of amplitude
 * amp and seed, a function of the parameter t[i] in [0, 1) of each vertex
 * (u for the built-in shapes, the arc-length fraction for deformed ones). */
static int
shapegen_noise(struct gsc_contour *c, const double *t, double amp,
	       uint64_t seed)
{
	double freq[SHAPEGEN_NWAVES], phase[SHAPEGEN_NWAVES];
	double weight[SHAPEGEN_NWAVES], wsum = 0;
	struct gsc_point *nrm = NULL;
	uint64_t st = seed;
	size_t n = c->n;

	for (size_t j = 0; j < SHAPEGEN_NWAVES; j++) {
		/* 2 to 9 periods around the outline: bumps tens of px long. */
		freq[j] = 2 + (double)(shapegen_rand(&st) % 8);
		phase[j] = 2 * M_PI * shapegen_uniform(&st);
		weight[j] = 0.5 + shapegen_uniform(&st);
		wsum += weight[j];
	}
	nrm = malloc(n * sizeof *nrm);
	if (!nrm)
		return GSC_ENOMEM;
	/* Normals from the central difference of the clean outline, all
	 * computed before any vertex moves. */
	for (size_t i = 0; i < n; i++) {
		const struct gsc_point *a = &c->p[(i + n - 1) % n];
		const struct gsc_point *b = &c->p[(i + 1) % n];
		double tx = b->x - a->x, ty = b->y - a->y;
		double l = hypot(tx, ty);
		nrm[i].x = l > 0 ? ty / l : 0;
		nrm[i].y = l > 0 ? -tx / l : 0;
	}
	for (size_t i = 0; i < n; i++) {
		double smooth = 0;
		for (size_t j = 0; j < SHAPEGEN_NWAVES; j++)
			smooth += weight[j] *
				  sin(2 * M_PI * freq[j] * t[i] + phase[j]);
		double jit = 2 * shapegen_uniform(&st) - 1;
		double off = amp * ((1 - SHAPEGEN_JITTER) * smooth / wsum +
				    SHAPEGEN_JITTER * jit);
		c->p[i].x += off * nrm[i].x;
		c->p[i].y += off * nrm[i].y;
	}
	free(nrm);
	return 0;
}

static const struct shapegen_shape *
shapegen_find(const char *name)
{
	for (size_t i = 0; i < SHAPEGEN_NSHAPES; i++)
		if (strcmp(shapegen_shapes[i].name, name) == 0)
			return &shapegen_shapes[i];
	return NULL;
}

int
gsc_shapegen_polygon(const char *name, const struct gsc_shapegen_opts *o,
		     struct gsc_contour **out, struct gsc_err *err)
{
	const struct shapegen_shape *sh;
	struct shapegen_path pa = {0, 0, NULL};
	struct gsc_contour *c = NULL;
	int rc = 0;

	assert(name && o && out);
	*out = NULL;
	sh = shapegen_find(name);
	if (!sh) {
		char known[400] = "";
		size_t len = 0;
		for (size_t i = 0; i < SHAPEGEN_NSHAPES; i++) {
			int k = snprintf(known + len, sizeof known - len,
					 "%s%s", i ? ", " : "",
					 shapegen_shapes[i].name);
			if (k < 0 || (size_t)k >= sizeof known - len)
				break;
			len += (size_t)k;
		}
		return gsc_err_set(err, GSC_ENOTFOUND,
				   "unknown shape '%s' (known: %s)", name,
				   known);
	}
	if (!(o->scale > 0) || !isfinite(o->scale))
		return gsc_err_set(err, GSC_ERANGE,
				   "shape scale %g is not positive", o->scale);
	if (o->n < 8)
		return gsc_err_set(err, GSC_ERANGE,
				   "%zu polygon vertices: at least 8 needed",
				   o->n);
	if (o->width == 0 || o->height == 0)
		return gsc_err_set(err, GSC_ERANGE, "empty canvas %zu x %zu",
				   o->width, o->height);
	if (!(o->noise >= 0) || !isfinite(o->noise))
		return gsc_err_set(err, GSC_ERANGE,
				   "noise amplitude %g is negative", o->noise);
	if (!isfinite(o->rotation) || isinf(o->cx) || isinf(o->cy))
		return gsc_err_set(err, GSC_ERANGE,
				   "rotation and centre must be finite");

	if ((rc = sh->build(&pa)))
		goto out;
	if ((rc = shapegen_resample(&pa, o->n, &c)))
		goto out;
	/* The centre is that of the base shape's bounding box, taken before
	 * any bending, so that a twin sits exactly where its base does. */
	double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
	for (size_t i = 0; i < c->n; i++) {
		x0 = fmin(x0, c->p[i].x);
		x1 = fmax(x1, c->p[i].x);
		y0 = fmin(y0, c->p[i].y);
		y1 = fmax(y1, c->p[i].y);
	}
	for (size_t b = 0; b < sh->nbends; b++)
		shapegen_bend_apply(&sh->bend[b], c);
	for (size_t i = 0; i < c->n; i++) {
		c->p[i].x = (c->p[i].x - 0.5 * (x0 + x1)) * o->scale;
		c->p[i].y = (c->p[i].y - 0.5 * (y0 + y1)) * o->scale;
	}
	if (o->noise > 0 &&
	    (rc = shapegen_noise(c, c->u, o->noise, o->seed)))
		goto out;
	double ca = cos(o->rotation), sa = sin(o->rotation);
	double cx = isnan(o->cx) ? 0.5 * (double)(o->width - 1) : o->cx;
	double cy = isnan(o->cy) ? 0.5 * (double)(o->height - 1) : o->cy;
	for (size_t i = 0; i < c->n; i++) {
		double x = c->p[i].x, y = c->p[i].y;
		c->p[i].x = cx + x * ca + y * sa;
		c->p[i].y = cy - x * sa + y * ca;
	}
out:
	free(pa.p);
	if (rc) {
		gsc_contour_free(c);
		c = NULL;
		if (rc == GSC_ENOMEM)
			gsc_err_set(err, rc, "shape '%s': out of memory", name);
	}
	*out = c;
	return rc;
}

int
gsc_shapegen_render(const struct gsc_contour *poly, size_t width,
		    size_t height, struct gsc_mask **out, struct gsc_err *err)
{
	cairo_surface_t *surf = NULL;
	cairo_t *cr = NULL;
	struct gsc_mask *m = NULL;
	int rc = 0;

	assert(poly && out);
	*out = NULL;
	if (poly->n < 3)
		return gsc_err_set(err, GSC_EINVAL,
				   "cannot render a polygon of %zu points",
				   poly->n);
	/* cairo's image surfaces are limited to 32767 px a side. */
	if (width == 0 || height == 0 || width > 32767 || height > 32767)
		return gsc_err_set(err, GSC_ERANGE,
				   "canvas %zu x %zu out of range (1..32767)",
				   width, height);
	surf = cairo_image_surface_create(CAIRO_FORMAT_A8, (int)width,
					  (int)height);
	if (cairo_surface_status(surf) != CAIRO_STATUS_SUCCESS) {
		rc = GSC_ENOMEM;
		goto out;
	}
	cr = cairo_create(surf);
	if (cairo_status(cr) != CAIRO_STATUS_SUCCESS) {
		rc = GSC_ENOMEM;
		goto out;
	}
	cairo_set_antialias(cr, CAIRO_ANTIALIAS_NONE);
	cairo_set_fill_rule(cr, CAIRO_FILL_RULE_WINDING);
	/* Our pixel (x, y) has its centre at the integers; cairo's covers
	 * [x, x+1), centre at x + 0.5. */
	cairo_translate(cr, 0.5, 0.5);
	cairo_move_to(cr, poly->p[0].x, poly->p[0].y);
	for (size_t i = 1; i < poly->n; i++)
		cairo_line_to(cr, poly->p[i].x, poly->p[i].y);
	cairo_close_path(cr);
	cairo_set_source_rgba(cr, 0, 0, 0, 1);
	cairo_fill(cr);
	if (cairo_status(cr) != CAIRO_STATUS_SUCCESS) {
		rc = GSC_ENOMEM;
		goto out;
	}
	cairo_surface_flush(surf);

	m = gsc_mask_new(width, height);
	if (!m) {
		rc = GSC_ENOMEM;
		goto out;
	}
	const unsigned char *data = cairo_image_surface_get_data(surf);
	size_t stride = (size_t)cairo_image_surface_get_stride(surf);
	for (size_t y = 0; y < height; y++)
		for (size_t x = 0; x < width; x++)
			m->px[y * width + x] = data[y * stride + x] >= 128;
out:
	cairo_destroy(cr);
	cairo_surface_destroy(surf);
	if (rc) {
		gsc_mask_free(m);
		m = NULL;
		gsc_err_set(err, rc, "cannot rasterise a %zu x %zu canvas",
			    width, height);
	}
	*out = m;
	return rc;
}

int
gsc_shapegen_label(const struct gsc_contour *poly, struct gsc_contour *c)
{
	size_t n;

	assert(poly && c);
	n = poly->n;
	if (n < 2 || !poly->u)
		return GSC_EINVAL;
	if (!c->u && c->n) {
		c->u = malloc(c->n * sizeof *c->u);
		if (!c->u)
			return GSC_ENOMEM;
	}
	for (size_t k = 0; k < c->n; k++) {
		double qx = c->p[k].x, qy = c->p[k].y;
		double best = INFINITY, bu = 0;
		for (size_t i = 0; i < n; i++) {
			const struct gsc_point *a = &poly->p[i];
			const struct gsc_point *b = &poly->p[(i + 1) % n];
			double ex = b->x - a->x, ey = b->y - a->y;
			double ll = ex * ex + ey * ey;
			double t = 0;
			if (ll > 0) {
				t = ((qx - a->x) * ex + (qy - a->y) * ey) / ll;
				t = t < 0 ? 0 : (t > 1 ? 1 : t);
			}
			double px = a->x + t * ex - qx, py = a->y + t * ey - qy;
			double d2 = px * px + py * py;
			if (d2 < best) {
				double u0 = poly->u[i];
				double u1 = poly->u[(i + 1) % n];
				/* The segment that closes the polygon runs
				 * from u near 1 on to u near 0. */
				if (u1 < u0)
					u1 += 1;
				best = d2;
				bu = u0 + t * (u1 - u0);
			}
		}
		bu -= floor(bu);
		c->u[k] = bu < 1 ? bu : 0;
	}
	return 0;
}

double
gsc_shapegen_udist(double u1, double u2)
{
	double d = fabs(u1 - u2);
	d -= floor(d);
	return d > 0.5 ? 1 - d : d;
}

void
gsc_shapegen_match_errors(const double *ua, size_t na, const double *ub,
			  const float *sb, size_t nb, const uint32_t *to,
			  double *err)
{
	for (size_t i = 0; i < na; i++) {
		size_t best = 0;
		double bd = 1;
		for (size_t j = 0; j < nb; j++) {
			double du = gsc_shapegen_udist(ua[i], ub[j]);
			if (du < bd) {
				bd = du;
				best = j;
			}
		}
		double e = fabs((double)sb[to[i]] - (double)sb[best]);
		err[i] = e > 0.5 ? 1 - e : e;
	}
}

void
gsc_deform_opts_init(struct gsc_deform_opts *o)
{
	assert(o);
	memset(o, 0, sizeof *o);
	o->rotation = 0;
	o->scale = 1;
	o->noise = 0;
	o->bend = 0;
	o->stretch = 0;
	o->seed = 1;
	o->cx = NAN;
	o->cy = NAN;
}

/* Bend redraws before giving up (see the narrative); each try scales the
 * drawn angle by (tries - k) / tries. */
#define SHAPEGEN_BEND_TRIES 6
/* Band width as a share of the shape's size, and the bound on |d| phi'. */
#define SHAPEGEN_BAND 0.15
#define SHAPEGEN_FOLD 0.6

/* Sign of the turn a -> b -> c. */
static int
shapegen_orient(const struct gsc_point *a, const struct gsc_point *b,
		const struct gsc_point *c)
{
	double v =
	    (b->x - a->x) * (c->y - a->y) - (b->y - a->y) * (c->x - a->x);
	return (v > 0) - (v < 0);
}

/* p, known to be collinear with a-b, lies on the closed segment a-b. */
static int
shapegen_within(const struct gsc_point *a, const struct gsc_point *b,
		const struct gsc_point *p)
{
	return fmin(a->x, b->x) <= p->x && p->x <= fmax(a->x, b->x) &&
	       fmin(a->y, b->y) <= p->y && p->y <= fmax(a->y, b->y);
}

/* Closed segments a-b and c-d meet (touching counts). */
static int
shapegen_meet(const struct gsc_point *a, const struct gsc_point *b,
	      const struct gsc_point *c, const struct gsc_point *d)
{
	/* Disjoint boxes first: the signs below are rounded, and for two
	 * far-apart edges on one line (common on a pixel chain) they could
	 * claim a crossing. */
	if (fmax(a->x, b->x) < fmin(c->x, d->x) ||
	    fmax(c->x, d->x) < fmin(a->x, b->x) ||
	    fmax(a->y, b->y) < fmin(c->y, d->y) ||
	    fmax(c->y, d->y) < fmin(a->y, b->y))
		return 0;
	int o1 = shapegen_orient(a, b, c), o2 = shapegen_orient(a, b, d);
	int o3 = shapegen_orient(c, d, a), o4 = shapegen_orient(c, d, b);
	if (o1 != o2 && o3 != o4)
		return 1;
	return (!o1 && shapegen_within(a, b, c)) ||
	       (!o2 && shapegen_within(a, b, d)) ||
	       (!o3 && shapegen_within(c, d, a)) ||
	       (!o4 && shapegen_within(c, d, b));
}

/* The cells of the grid (origin x0, y0, cell h, nx x ny) that the bounding
 * box of edge i covers. */
struct shapegen_grid {
	double x0, y0, h;
	size_t nx, ny;
};

static void
shapegen_cells(const struct shapegen_grid *g, const struct gsc_contour *c,
	       size_t i, size_t r[4])
{
	const struct gsc_point *a = &c->p[i], *b = &c->p[(i + 1) % c->n];
	double v[4] = {(fmin(a->x, b->x) - g->x0) / g->h,
		       (fmin(a->y, b->y) - g->y0) / g->h,
		       (fmax(a->x, b->x) - g->x0) / g->h,
		       (fmax(a->y, b->y) - g->y0) / g->h};
	for (size_t k = 0; k < 4; k++) {
		size_t lim = (k % 2 ? g->ny : g->nx) - 1;
		r[k] =
		    v[k] <= 0 ? 0 : (v[k] >= (double)lim ? lim : (size_t)v[k]);
	}
}

/* Counts the pairs of edges of the closed polygon c that meet other than
 * at the vertex two neighbours share (and neighbours that fold back onto
 * each other): 0 for a simple polygon.  Edges are binned into a uniform
 * grid of about n cells by their bounding boxes; a pair is tested in the
 * first cell the two boxes share, so it is counted once. */
static int
shapegen_crossings(const struct gsc_contour *c, size_t *count)
{
	size_t n = c->n, *start = NULL, *item = NULL, total = 0, hits = 0;
	struct shapegen_grid g;
	int rc = 0;

	/* Neighbours i, i+1 share p[i+1]; they overlap when collinear and
	 * turning straight back. */
	for (size_t i = 0; i < n; i++) {
		const struct gsc_point *a = &c->p[i], *b = &c->p[(i + 1) % n];
		const struct gsc_point *d = &c->p[(i + 2) % n];
		if (n > 2 && shapegen_orient(a, b, d) == 0 &&
		    (a->x - b->x) * (d->x - b->x) +
			    (a->y - b->y) * (d->y - b->y) >
			0)
			hits++;
	}
	double x1 = -INFINITY, y1 = -INFINITY;
	g.x0 = g.y0 = INFINITY;
	for (size_t i = 0; i < n; i++) {
		g.x0 = fmin(g.x0, c->p[i].x);
		g.y0 = fmin(g.y0, c->p[i].y);
		x1 = fmax(x1, c->p[i].x);
		y1 = fmax(y1, c->p[i].y);
	}
	double wd = x1 - g.x0, ht = y1 - g.y0;
	g.h = fmax(sqrt(wd * ht / (double)n), fmax(wd, ht) / (double)n);
	if (!(g.h > 0) || !isfinite(g.h))
		g.h = 1;
	g.nx = (size_t)(wd / g.h) + 1;
	g.ny = (size_t)(ht / g.h) + 1;
	size_t ncell = g.nx * g.ny;
	start = calloc(ncell + 1, sizeof *start);
	if (!start) {
		rc = GSC_ENOMEM;
		goto out;
	}
	/* Counting sort of (cell, edge): count, running sums, then fill
	 * backwards so that cell k ends up as item[start[k] .. start[k+1])
	 * with its edges in increasing order. */
	for (size_t i = 0; i < n; i++) {
		size_t r[4];
		shapegen_cells(&g, c, i, r);
		for (size_t y = r[1]; y <= r[3]; y++)
			for (size_t x = r[0]; x <= r[2]; x++)
				start[y * g.nx + x]++;
	}
	for (size_t k = 1; k < ncell; k++)
		start[k] += start[k - 1];
	total = start[ncell - 1];
	start[ncell] = total;
	item = malloc((total ? total : 1) * sizeof *item);
	if (!item) {
		rc = GSC_ENOMEM;
		goto out;
	}
	for (size_t i = n; i-- > 0;) {
		size_t r[4];
		shapegen_cells(&g, c, i, r);
		for (size_t y = r[1]; y <= r[3]; y++)
			for (size_t x = r[0]; x <= r[2]; x++)
				item[--start[y * g.nx + x]] = i;
	}
	for (size_t k = 0; k < ncell; k++) {
		size_t kx = k % g.nx, ky = k / g.nx;
		for (size_t a = start[k]; a < start[k + 1]; a++) {
			size_t i = item[a], ri[4];
			shapegen_cells(&g, c, i, ri);
			for (size_t b = a + 1; b < start[k + 1]; b++) {
				size_t j = item[b], rj[4];
				/* j > i: skip neighbours, done above. */
				if (j == i + 1 || (i == 0 && j == n - 1))
					continue;
				shapegen_cells(&g, c, j, rj);
				if ((ri[0] > rj[0] ? ri[0] : rj[0]) != kx ||
				    (ri[1] > rj[1] ? ri[1] : rj[1]) != ky)
					continue;
				hits +=
				    shapegen_meet(&c->p[i], &c->p[(i + 1) % n],
						  &c->p[j], &c->p[(j + 1) % n]);
			}
		}
	}
out:
	free(item);
	free(start);
	*count = hits;
	return rc;
}

/* Area centroid of the closed polygon c, about p[0] for precision; *area
 * gets the signed area. */
static void
shapegen_centroid(const struct gsc_contour *c, double *gx, double *gy,
		  double *area)
{
	double ox = c->p[0].x, oy = c->p[0].y, a2 = 0, sx = 0, sy = 0;
	for (size_t i = 0; i < c->n; i++) {
		const struct gsc_point *p = &c->p[i],
				       *q = &c->p[(i + 1) % c->n];
		double x0 = p->x - ox, y0 = p->y - oy;
		double x1 = q->x - ox, y1 = q->y - oy;
		double cr = x0 * y1 - x1 * y0;
		a2 += cr;
		sx += (x0 + x1) * cr;
		sy += (y0 + y1) * cr;
	}
	*area = 0.5 * a2;
	*gx = a2 != 0 ? ox + sx / (3 * a2) : ox;
	*gy = a2 != 0 ? oy + sy / (3 * a2) : oy;
}

/* One bending of c (centred on its centroid) drawn from *st with angle
 * at most theta_max: the joint of the narrative, as a shapegen_bend. */
static struct shapegen_bend
shapegen_draw_bend(const struct gsc_contour *c, double theta_max, uint64_t *st)
{
	struct shapegen_bend b;
	size_t n = c->n;
	double alpha = 2 * M_PI * shapegen_uniform(st);
	double pos = 0.2 + 0.6 * shapegen_uniform(st);
	double theta = theta_max * (2 * shapegen_uniform(st) - 1);
	/* e along the axis (across the joint line), f along the line. */
	double ex = cos(alpha), ey = sin(alpha), fx = -ey, fy = ex;
	double s0 = INFINITY, s1 = -INFINITY, r0 = INFINITY, r1 = -INFINITY;

	for (size_t i = 0; i < n; i++) {
		double s = c->p[i].x * ex + c->p[i].y * ey;
		double r = c->p[i].x * fx + c->p[i].y * fy;
		s0 = fmin(s0, s);
		s1 = fmax(s1, s);
		r0 = fmin(r0, r);
		r1 = fmax(r1, r);
	}
	double joint = s0 + pos * (s1 - s0);
	double w = SHAPEGEN_BAND * fmax(s1 - s0, r1 - r0);
	double mid = 0.5 * (r0 + r1), half = 0.5 * (r1 - r0);
	int settled = 0;
	/* Widen the band until it holds |d| phi' below SHAPEGEN_FOLD for
	 * the vertices inside it; w only grows, and half is bounded by the
	 * whole chord, so a few rounds settle. */
	for (size_t round = 0; round < 8 && !settled; round++) {
		double lo = INFINITY, hi = -INFINITY;
		for (size_t i = 0; i < n; i++) {
			double s = c->p[i].x * ex + c->p[i].y * ey;
			if (fabs(s - joint) > 0.5 * w)
				continue;
			double r = c->p[i].x * fx + c->p[i].y * fy;
			lo = fmin(lo, r);
			hi = fmax(hi, r);
		}
		if (lo > hi) /* no vertex in the band: a coarse polygon */
			break;
		double need =
		    1.5 * fabs(theta) * 0.5 * (hi - lo) / SHAPEGEN_FOLD;
		mid = 0.5 * (lo + hi);
		if (need <= w)
			settled = 1;
		else
			w = need;
	}
	if (!settled) {
		/* The bound for the whole chord holds whatever the band. */
		mid = 0.5 * (r0 + r1);
		w = fmax(w, 1.5 * fabs(theta) * half / SHAPEGEN_FOLD);
	}
	if (!(w > 0))
		w = 1;
	b.ox = (joint - 0.5 * w) * ex + mid * fx;
	b.oy = (joint - 0.5 * w) * ey + mid * fy;
	b.ex = ex;
	b.ey = ey;
	b.fx = fx;
	b.fy = fy;
	b.w = w;
	b.theta = theta;
	b.dmax = INFINITY;
	return b;
}

/* Bends c (centred on its centroid) once, redrawing a bend that adds
 * self-crossings (see the narrative). */
static int
shapegen_deform_bend(struct gsc_contour *c, double theta_max, uint64_t seed)
{
	struct gsc_point *orig = NULL;
	uint64_t st = seed;
	size_t before, after;
	int rc;

	if ((rc = shapegen_crossings(c, &before)))
		return rc;
	orig = malloc(c->n * sizeof *orig);
	if (!orig)
		return GSC_ENOMEM;
	memcpy(orig, c->p, c->n * sizeof *orig);
	for (size_t k = 0; k < SHAPEGEN_BEND_TRIES; k++) {
		double f =
		    (double)(SHAPEGEN_BEND_TRIES - k) / SHAPEGEN_BEND_TRIES;
		struct shapegen_bend b =
		    shapegen_draw_bend(c, f * theta_max, &st);
		shapegen_bend_apply(&b, c);
		if ((rc = shapegen_crossings(c, &after)))
			goto out;
		if (after <= before)
			goto out;
		memcpy(c->p, orig, c->n * sizeof *orig);
	}
out:
	free(orig);
	return rc;
}

int
gsc_shapegen_deform(const struct gsc_contour *c,
		    const struct gsc_deform_opts *o, struct gsc_contour **out,
		    struct gsc_err *err)
{
	struct gsc_contour *d = NULL;
	double *t = NULL;
	int rc = 0;

	assert(c && o && out);
	*out = NULL;
	if (!(o->scale > 0) || !isfinite(o->scale))
		return gsc_err_set(err, GSC_ERANGE,
				   "deform scale %g is not positive", o->scale);
	if (!(o->noise >= 0) || !isfinite(o->noise))
		return gsc_err_set(err, GSC_ERANGE,
				   "noise amplitude %g is negative", o->noise);
	if (!(o->bend >= 0 && o->bend <= M_PI / 2))
		return gsc_err_set(err, GSC_ERANGE,
				   "bend angle %g is outside 0..pi/2", o->bend);
	if (!(o->stretch > -1) || !isfinite(o->stretch))
		return gsc_err_set(err, GSC_ERANGE,
				   "stretch %g is not above -1", o->stretch);
	if (!isfinite(o->rotation) || isinf(o->cx) || isinf(o->cy))
		return gsc_err_set(err, GSC_ERANGE,
				   "rotation and centre must be finite");
	if (c->n < 3)
		return gsc_err_set(err, GSC_ESMALL,
				   "cannot deform a contour of %zu points",
				   c->n);
	for (size_t i = 0; i < c->n; i++)
		if (!isfinite(c->p[i].x) || !isfinite(c->p[i].y))
			return gsc_err_set(err, GSC_EINVAL,
					   "contour point %zu is not finite",
					   i);
	double gx, gy, area;
	shapegen_centroid(c, &gx, &gy, &area);
	if (area == 0 || !isfinite(area))
		return gsc_err_set(err, GSC_ESMALL,
				   "contour of %zu points encloses no area",
				   c->n);

	d = gsc_contour_copy(c);
	t = malloc((c->n + 1) * sizeof *t);
	if (!d || !t) {
		rc = GSC_ENOMEM;
		goto out;
	}
	size_t n = d->n;
	/* Counter-clockwise on screen, keeping the first point. */
	if (area > 0) {
		for (size_t i = 1, j = n - 1; i < j; i++, j--) {
			struct gsc_point tp = d->p[i];
			d->p[i] = d->p[j];
			d->p[j] = tp;
			if (d->u) {
				double tu = d->u[i];
				d->u[i] = d->u[j];
				d->u[j] = tu;
			}
		}
	}
	/* The noise parameter: arc-length fraction of the input. */
	t[0] = 0;
	for (size_t i = 0; i < n; i++) {
		const struct gsc_point *a = &d->p[i], *b = &d->p[(i + 1) % n];
		t[i + 1] = t[i] + hypot(b->x - a->x, b->y - a->y);
	}
	for (size_t i = 0; i < n; i++)
		t[i] /= t[n];
	for (size_t i = 0; i < n; i++) {
		d->p[i].x -= gx;
		d->p[i].y -= gy;
	}

	/* Independent streams, so that a redrawn bend changes nothing
	 * else. */
	uint64_t st = o->seed;
	uint64_t bend_seed = shapegen_rand(&st);
	uint64_t noise_seed = shapegen_rand(&st);
	double beta = 2 * M_PI * shapegen_uniform(&st);
	if (o->bend > 0) {
		if ((rc = shapegen_deform_bend(d, o->bend, bend_seed)))
			goto out;
		/* Back onto the centroid, which the bend moved. */
		double bx, by, ba;
		shapegen_centroid(d, &bx, &by, &ba);
		for (size_t i = 0; i < n; i++) {
			d->p[i].x -= bx;
			d->p[i].y -= by;
		}
	}
	if (o->stretch != 0) {
		double vx = cos(beta), vy = sin(beta);
		for (size_t i = 0; i < n; i++) {
			double k =
			    o->stretch * (d->p[i].x * vx + d->p[i].y * vy);
			d->p[i].x += k * vx;
			d->p[i].y += k * vy;
		}
	}
	if (o->scale != 1)
		for (size_t i = 0; i < n; i++) {
			d->p[i].x *= o->scale;
			d->p[i].y *= o->scale;
		}
	if (o->noise > 0 && (rc = shapegen_noise(d, t, o->noise, noise_seed)))
		goto out;
	double ca = cos(o->rotation), sa = sin(o->rotation);
	double cx = isnan(o->cx) ? gx : o->cx;
	double cy = isnan(o->cy) ? gy : o->cy;
	for (size_t i = 0; i < n; i++) {
		double x = d->p[i].x, y = d->p[i].y;
		d->p[i].x = cx + x * ca + y * sa;
		d->p[i].y = cy - x * sa + y * ca;
	}
out:
	free(t);
	if (rc) {
		gsc_contour_free(d);
		d = NULL;
		if (rc == GSC_ENOMEM)
			gsc_err_set(err, rc,
				    "deforming a contour of %zu "
				    "points: out of memory",
				    c->n);
	}
	*out = d;
	return rc;
}
