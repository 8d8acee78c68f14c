/* shapegen.c: the built-in test silhouettes of gsc-shapegen.h, with a known
 * material parameter u at every vertex so that tests and benchmarks can
 * score a correspondence against the truth, their rasterisation, and the
 * articulated objects that stand in for Ling and Jacobs' set (section 4). */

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

/* "a, b, c": the names of a NULL-terminated list, for error messages. */
static void
shapegen_list(const char *const *names, char *buf, size_t cap)
{
	size_t len = 0;
	buf[0] = '\0';
	for (size_t i = 0; names[i]; i++) {
		int k = snprintf(buf + len, cap - len, "%s%s", i ? ", " : "", names[i]);
		if (k < 0 || (size_t)k >= cap - len)
			break;
		len += (size_t)k;
	}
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
		char known[400];
		shapegen_list(gsc_shapegen_names(), known, sizeof known);
		return gsc_err_set(err, GSC_ENOTFOUND,
				   "unknown shape '%s' (known: %s)", name,
				   known);
	}
	if (!(o->scale > 0) || !isfinite(o->scale))
		return gsc_err_set(err, GSC_ERANGE,
				   "shape scale %g is not positive", o->scale);
	if (o->n < 8 || o->n > GSC_SHAPEGEN_MAX_VERTICES)
		return gsc_err_set(err, GSC_ERANGE,
				   "%zu polygon vertices out of range (8..%zu)",
				   o->n, GSC_SHAPEGEN_MAX_VERTICES);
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

/* A width x height A8 canvas for filling silhouettes: no antialiasing,
 * winding fill, opaque source, and our pixel centres (integers) on cairo's
 * (x + 0.5).  0 or GSC_ERANGE / GSC_ENOMEM; the caller destroys both. */
static int
shapegen_canvas_new(size_t width, size_t height, cairo_surface_t **surf,
		    cairo_t **cr, struct gsc_err *err)
{
	*surf = NULL;
	*cr = NULL;
	/* cairo's image surfaces are limited to 32767 px a side. */
	if (width == 0 || height == 0 || width > 32767 || height > 32767)
		return gsc_err_set(err, GSC_ERANGE,
				   "canvas %zu x %zu out of range (1..32767)",
				   width, height);
	*surf = cairo_image_surface_create(CAIRO_FORMAT_A8, (int)width, (int)height);
	if (cairo_surface_status(*surf) != CAIRO_STATUS_SUCCESS)
		return GSC_ENOMEM;
	*cr = cairo_create(*surf);
	if (cairo_status(*cr) != CAIRO_STATUS_SUCCESS)
		return GSC_ENOMEM;
	cairo_set_antialias(*cr, CAIRO_ANTIALIAS_NONE);
	cairo_set_fill_rule(*cr, CAIRO_FILL_RULE_WINDING);
	cairo_set_source_rgba(*cr, 0, 0, 0, 1);
	cairo_translate(*cr, 0.5, 0.5);
	return 0;
}

/* The filled canvas as a mask (alpha >= 128 is shape); NULL on failure. */
static struct gsc_mask *
shapegen_canvas_mask(cairo_surface_t *surf, size_t width, size_t height)
{
	cairo_surface_flush(surf);
	struct gsc_mask *m = gsc_mask_new(width, height);
	if (!m)
		return NULL;
	const unsigned char *data = cairo_image_surface_get_data(surf);
	size_t stride = (size_t)cairo_image_surface_get_stride(surf);
	for (size_t y = 0; y < height; y++)
		for (size_t x = 0; x < width; x++)
			m->px[y * width + x] = data[y * stride + x] >= 128;
	return m;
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
	if ((rc = shapegen_canvas_new(width, height, &surf, &cr, err))) {
		if (rc == GSC_ERANGE)
			return rc;
		goto out;
	}
	cairo_move_to(cr, poly->p[0].x, poly->p[0].y);
	for (size_t i = 1; i < poly->n; i++)
		cairo_line_to(cr, poly->p[i].x, poly->p[i].y);
	cairo_close_path(cr);
	cairo_fill(cr);
	if (cairo_status(cr) != CAIRO_STATUS_SUCCESS ||
	    !(m = shapegen_canvas_mask(surf, width, height)))
		rc = GSC_ENOMEM;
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
		/* A point left unmatched counts as the worst error. */
		if (to[i] >= nb) {
			err[i] = 0.5;
			continue;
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

/*
 * Articulated objects (gsc_artic_*).  An object is a tree of rigid bodies,
 * each made of a few primitives (filleted polygons, tilted ellipses, and
 * capsules: two discs and their outer tangents, for limbs that taper),
 * drawn in the body's own frame with the joint that carries it at the
 * origin.  Body b hangs from its parent at the point a_b of the parent's
 * frame and turns there by its joint angle theta_b, so its frame maps to
 * the object's by
 *
 *	M_b(l) = M_parent(a_b) + R(phi_b) l,	phi_b = phi_parent + theta_b,
 *
 * R turning counter-clockwise on screen.  Every primitive that touches a
 * joint covers a disc about it (a capsule ends on the joint), and the
 * parent covers the joint point with a margin of a few px, so the union
 * stays one piece at every angle.  Bodies come parents first.
 *
 * Poses.  Joint b sweeps [lo_b, hi_b]: in pose k of K it sits at
 * t = ((k + g_b) mod K) / (K - 1) of its range, g_b the joint's group, so
 * the joints of one group (the two halves of the scissors, the two wings
 * of the bird) move together and different groups (the limbs of the
 * figure) are out of step; a seed adds jitter of up to a quarter step.
 *
 * Truth.  Each primitive's outline is kept, in the object's frame of the
 * pose, resampled every 0.5 px; a boundary point of the silhouette is
 * put back into that frame (undoing the placement), given to the body of
 * the primitive whose outline is nearest (the union's boundary is made of
 * pieces of these outlines: the nearest one is the one the point is on,
 * except within a px or so of where two outlines cross), written in that
 * body's frame, and carried to the other pose by its M_b.  The ambiguous
 * points are few and sit at the joints: over the 5 poses of each object
 * at scale 0.8 to 1.2, the traced boundary pixels with another body's
 * outline within 1 px are 4% (scissors, pliers, compass) to 18-20%
 * (figure, dog, hand: many joints, where a limb's side runs tangent to
 * the next limb's rounded end for a few px), and a wrong choice there
 * moves the point by about its distance to the joint times the change of
 * angle, a few px.  Part and map cost about 10 us a point (every outline
 * whose box is nearer than the best so far).
 *
 * Choices.  Parts are sized so that the objects are 95 to 145 px across
 * at scale 1, the thinnest (finger tips, compass points, blade tips) at
 * least 3 px wide so that a 1 px noise cannot cut them off; the near and
 * far legs of the dog share a hip and keep their order, and the fingers
 * fan out monotonically, so that no two parts that look alike swap places
 * along the outline and no gap between limbs closes into a large hole
 * (tests/test-shapegen.c checks every pose, jittered and noisy: one
 * 8-connected piece, holes under 5% of the area).
 */

#define ARTIC_MAXBODY 24
#define ARTIC_MAXPOLY 12
/* Outline spacing for the map, px of the object frame (scale 1). */
#define ARTIC_STEP 0.5

enum artic_kind { ARTIC_POLY, ARTIC_CAPSULE, ARTIC_ELLIPSE };

/* A primitive of body `body`: a filleted polygon (poly, npoly), a capsule
 * (v = x0, y0, r0, x1, y1, r1) or an ellipse (v = cx, cy, a, b, tilt in
 * degrees counter-clockwise on screen). */
struct artic_prim {
	unsigned body;
	enum artic_kind kind;
	double v[6];
	const struct shapegen_vert *poly;
	size_t npoly;
};

/* A body hanging from `parent` (-1 for the root) at (ax, ay) of the
 * parent's frame, its joint sweeping lo..hi degrees in step with the
 * joints of its group. */
struct artic_body {
	int parent;
	double ax, ay, lo, hi;
	unsigned group;
};

struct artic_object {
	const char *name;
	double unit; /* px per unit of the tables: resizes an object whole */
	const struct artic_body *body;
	size_t nbody;
	const struct artic_prim *prim;
	size_t nprim;
};

struct gsc_artic {
	const struct artic_object *obj;
	double theta[ARTIC_MAXBODY]; /* joint angles, radians */
	double phi[ARTIC_MAXBODY];   /* body rotations */
	struct gsc_point org[ARTIC_MAXBODY]; /* body origins */
	struct gsc_contour **outline; /* per primitive, object frame */
	double (*box)[4];             /* per primitive: x0, y0, x1, y1 */
	double gx, gy;                /* centre of the bounding box */
};

#define ARTIC_N(a) (sizeof(a) / sizeof((a)[0]))
#define ARTIC_P(b, arr) {b, ARTIC_POLY, {0}, arr, ARTIC_N(arr)}
#define ARTIC_CAP(b, x0, y0, r0, x1, y1, r1)                                   \
	{b, ARTIC_CAPSULE, {x0, y0, r0, x1, y1, r1}, NULL, 0}
#define ARTIC_ELL(b, cx, cy, ra, rb, tilt)                                     \
	{b, ARTIC_ELLIPSE, {cx, cy, ra, rb, tilt, 0}, NULL, 0}

/* Scissors, blades to the right: each half is a blade, a shank crossing
 * over the pivot and a finger loop (solid: only the outer contour counts);
 * the halves open symmetrically from 5 to 60 degrees. */
static const struct shapegen_vert artic_scissors_blade_a[] = {
	{-10, -5.5, 2}, {20, -7, 10}, {63, 0, 1.5}, {-4, 3.5, 2},
};
static const struct shapegen_vert artic_scissors_blade_b[] = {
	{-10, 5.5, 2}, {20, 7, 10}, {63, 0, 1.5}, {-4, -3.5, 2},
};
static const struct artic_body artic_scissors_body[] = {
	{-1, 0, 0, 0, 0, 0},
	{0, 0, 0, 2.5, 30, 0},
	{0, 0, 0, -2.5, -30, 0},
};
static const struct artic_prim artic_scissors_prim[] = {
	ARTIC_ELL(0, 0, 0, 5, 5, 0),
	ARTIC_P(1, artic_scissors_blade_a),
	ARTIC_CAP(1, -4, 1, 5.5, -30, 9, 4.5),
	ARTIC_ELL(1, -44, 13, 14, 10, -15),
	ARTIC_P(2, artic_scissors_blade_b),
	ARTIC_CAP(2, -4, -1, 5.5, -30, -9, 4.5),
	ARTIC_ELL(2, -47, -14, 17, 11, 15),
};

/* Pliers: short thick jaws, a large pivot, long handles with grips. */
static const struct shapegen_vert artic_pliers_jaw_a[] = {
	{-9, -11, 4}, {12, -11, 8}, {36, -4, 3}, {37, 0.5, 1}, {-4, 1.5, 1},
};
static const struct shapegen_vert artic_pliers_jaw_b[] = {
	{-9, 11, 4}, {12, 11, 8}, {36, 4, 3}, {37, -0.5, 1}, {-4, -1.5, 1},
};
static const struct artic_body artic_pliers_body[] = {
	{-1, 0, 0, 0, 0, 0},
	{0, 0, 0, 2, 22, 0},
	{0, 0, 0, -2, -22, 0},
};
static const struct artic_prim artic_pliers_prim[] = {
	ARTIC_ELL(0, 0, 0, 9, 9, 0),
	ARTIC_P(1, artic_pliers_jaw_a),
	ARTIC_CAP(1, -2, 2, 7, -35, 8, 5.5),
	ARTIC_CAP(1, -35, 9, 6.5, -80, 14, 6),
	ARTIC_P(2, artic_pliers_jaw_b),
	ARTIC_CAP(2, -2, -2, 7, -35, -8, 5.5),
	ARTIC_CAP(2, -35, -9, 6.5, -80, -14, 6),
};

/* A standing figure, front view: torso, head on a neck, two-segment arms
 * and legs; the arms swing 120 degrees at the shoulder. */
static const struct shapegen_vert artic_human_torso[] = {
	{-17, -30, 6}, {-13, 8, 3}, {-14, 24, 4},
	{14, 24, 4},   {13, 8, 3},  {17, -30, 6},
};
static const struct artic_body artic_human_body[] = {
	{-1, 0, 0, 0, 0, 0},
	{0, 0, -28, -20, 20, 4},      /* head */
	{0, -13, -25, -15, -135, 0},  /* left upper arm */
	{2, 0, 26, 0, -90, 1},        /* left forearm */
	{0, 13, -25, 15, 135, 2},     /* right upper arm */
	{4, 0, 26, 0, 90, 3},         /* right forearm */
	{0, -8, 20, -5, -55, 1},      /* left thigh */
	{6, 0, 30, 10, -70, 4},       /* left shin */
	{0, 8, 20, 5, 55, 3},         /* right thigh */
	{8, 0, 30, -10, 70, 0},       /* right shin */
};
static const struct artic_prim artic_human_prim[] = {
	ARTIC_P(0, artic_human_torso),
	ARTIC_CAP(1, 0, 0, 4.5, 0, -8, 4.5),
	ARTIC_ELL(1, 0, -19, 9, 11, 0),
	ARTIC_CAP(2, 0, 0, 5, 0, 26, 4.5),
	ARTIC_CAP(3, 0, 0, 4.5, 0, 23, 3.5),
	ARTIC_ELL(3, 0, 27, 4.5, 6, 0),
	ARTIC_CAP(4, 0, 0, 5, 0, 26, 4.5),
	ARTIC_CAP(5, 0, 0, 4.5, 0, 23, 3.5),
	ARTIC_ELL(5, 0, 27, 4.5, 6, 0),
	ARTIC_CAP(6, 0, 0, 7, 0, 30, 5.5),
	ARTIC_CAP(7, 0, 0, 5.5, 0, 28, 4),
	ARTIC_CAP(7, 0, 28, 4, -9, 31, 3),
	ARTIC_CAP(8, 0, 0, 7, 0, 30, 5.5),
	ARTIC_CAP(9, 0, 0, 5.5, 0, 28, 4),
	ARTIC_CAP(9, 0, 28, 4, 9, 31, 3),
};

/* A desk lamp, side view: a heavy base with a post, two arms, a conical
 * shade. */
static const struct shapegen_vert artic_lamp_base[] = {
	{-26, 0, 3}, {26, 0, 3}, {22, -8, 4}, {-22, -8, 4},
};
static const struct shapegen_vert artic_lamp_shade[] = {
	{-5, -5, 2}, {-16, -26, 2}, {16, -26, 2}, {5, -5, 2},
};
static const struct artic_body artic_lamp_body[] = {
	{-1, 0, 0, 0, 0, 0},
	{0, 0, -15, -55, 35, 0},   /* lower arm */
	{1, 0, -46, 40, 125, 1},   /* upper arm */
	{2, 0, -42, -60, 40, 2},   /* head */
};
static const struct artic_prim artic_lamp_prim[] = {
	ARTIC_P(0, artic_lamp_base),
	ARTIC_CAP(0, 0, -6, 6, 0, -15, 4.5),
	ARTIC_CAP(1, 0, 0, 4.5, 0, -46, 4),
	ARTIC_CAP(2, 0, 0, 4, 0, -42, 3.5),
	ARTIC_CAP(3, 0, 0, 3.5, 0, -8, 3.5),
	ARTIC_P(3, artic_lamp_shade),
	ARTIC_ELL(3, 0, -27, 8, 4, 0),
};

/* A dog, side view: body, neck and head, tail, four two-segment legs
 * walking out of step.  The near leg of each pair stays ahead of the far
 * one, so that the legs keep their order along the outline and the truth
 * does not swap two legs that look the same. */
static const struct shapegen_vert artic_dog_ear[] = {
	{8, -22, 1}, {12, -33, 1.5}, {17, -22, 1},
};
static const struct artic_body artic_dog_body[] = {
	{-1, 0, 0, 0, 0, 0},
	{0, 28, -5, -25, 25, 4},    /* head */
	{0, -33, -3, -40, 50, 2},   /* tail */
	{0, 24, 6, 0, 32, 0},       /* front leg, near */
	{3, 0, 22, 0, -40, 1},
	{0, 24, 6, -4, -20, 0},     /* front leg, far */
	{5, 0, 22, -40, 0, 1},
	{0, -24, 5, 4, 20, 3},      /* hind leg, near */
	{7, 0, 22, 10, -40, 2},
	{0, -24, 5, 0, -32, 3},     /* hind leg, far */
	{9, 0, 22, -40, 10, 2},
};
static const struct artic_prim artic_dog_prim[] = {
	ARTIC_ELL(0, 0, 0, 36, 11, 0),
	ARTIC_ELL(0, 20, 1, 15, 12, 0),
	ARTIC_CAP(1, 0, 0, 7, 12, -14, 6),
	ARTIC_ELL(1, 15, -18, 10, 7, -10),
	ARTIC_CAP(1, 18, -17, 5, 30, -13, 3.5),
	ARTIC_P(1, artic_dog_ear),
	ARTIC_CAP(2, 0, 0, 3.5, -22, -10, 2),
	ARTIC_CAP(3, 0, 0, 6.5, 0, 22, 4.5),
	ARTIC_CAP(4, 0, 0, 4.5, 0, 20, 3.5),
	ARTIC_CAP(4, 0, 20, 3.5, 6, 21, 3),
	ARTIC_CAP(5, 0, 0, 6.5, 0, 22, 4.5),
	ARTIC_CAP(6, 0, 0, 4.5, 0, 20, 3.5),
	ARTIC_CAP(6, 0, 20, 3.5, 6, 21, 3),
	ARTIC_CAP(7, 0, 0, 6.5, 0, 22, 4.5),
	ARTIC_CAP(8, 0, 0, 4.5, 0, 20, 3.5),
	ARTIC_CAP(8, 0, 20, 3.5, 6, 21, 3),
	ARTIC_CAP(9, 0, 0, 6.5, 0, 22, 4.5),
	ARTIC_CAP(10, 0, 0, 4.5, 0, 20, 3.5),
	ARTIC_CAP(10, 0, 20, 3.5, 6, 21, 3),
};

/* A bird in flight seen from above: body, head and beak, a fanned tail,
 * two-segment wings flapping together. */
static const struct shapegen_vert artic_bird_beak[] = {
	{-3.5, -29, 0.5}, {0, -42, 1}, {3.5, -29, 0.5},
};
static const struct shapegen_vert artic_bird_tail[] = {
	{-4, 16, 2}, {-15, 40, 3}, {0, 36, 2}, {15, 40, 3}, {4, 16, 2},
};
static const struct shapegen_vert artic_bird_inner_l[] = {
	{3, -6, 3}, {-30, -5, 6}, {-32, 7, 3}, {3, 6, 3},
};
static const struct shapegen_vert artic_bird_outer_l[] = {
	{2, -6, 3}, {-36, -1, 4}, {-38, 6, 1.5}, {2, 6, 2},
};
static const struct shapegen_vert artic_bird_inner_r[] = {
	{-3, -6, 3}, {30, -5, 6}, {32, 7, 3}, {-3, 6, 3},
};
static const struct shapegen_vert artic_bird_outer_r[] = {
	{-2, -6, 3}, {36, -1, 4}, {38, 6, 1.5}, {-2, 6, 2},
};
static const struct artic_body artic_bird_body[] = {
	{-1, 0, 0, 0, 0, 0},
	{0, -6, -8, -40, 40, 0},   /* left wing, inner */
	{1, -28, 1, -35, 35, 1},   /* left wing, outer */
	{0, 6, -8, 40, -40, 0},    /* right wing */
	{3, 28, 1, 35, -35, 1},
};
static const struct artic_prim artic_bird_prim[] = {
	ARTIC_ELL(0, 0, 0, 9, 22, 0),
	ARTIC_ELL(0, 0, -25, 7, 7, 0),
	ARTIC_P(0, artic_bird_beak),
	ARTIC_P(0, artic_bird_tail),
	ARTIC_P(1, artic_bird_inner_l),
	ARTIC_P(2, artic_bird_outer_l),
	ARTIC_P(3, artic_bird_inner_r),
	ARTIC_P(4, artic_bird_outer_r),
};

/* An excavator, side view: tracks and cab, a bent boom, the stick and a
 * toothed bucket. */
static const struct shapegen_vert artic_exc_tracks[] = {
	{-32, 0, 7}, {-32, 13, 6}, {32, 13, 6}, {32, 0, 7},
};
static const struct shapegen_vert artic_exc_cab[] = {
	{-24, 2, 2}, {12, 2, 2}, {12, -18, 3}, {-6, -28, 3}, {-24, -28, 3},
};
static const struct shapegen_vert artic_exc_bucket[] = {
	{-4, -4, 3}, {6, -4, 2}, {16, 8, 2}, {14, 18, 1},
	{9, 16, 0.5}, {7, 19, 0.5}, {2, 15, 0.5}, {-4, 10, 4},
};
static const struct artic_body artic_exc_body[] = {
	{-1, 0, 0, 0, 0, 0},
	{0, 8, -12, -25, 25, 0},    /* boom */
	{1, 56, -8, -20, 65, 1},    /* stick */
	{2, 0, 36, -60, 40, 2},     /* bucket */
};
static const struct artic_prim artic_exc_prim[] = {
	ARTIC_P(0, artic_exc_tracks),
	ARTIC_P(0, artic_exc_cab),
	ARTIC_CAP(1, 0, 0, 6.5, 34, -30, 5.5),
	ARTIC_CAP(1, 34, -30, 5.5, 56, -8, 4.5),
	ARTIC_CAP(2, 0, 0, 4.5, 0, 36, 3.5),
	ARTIC_P(3, artic_exc_bucket),
};

/* A hand, palm on: four two-segment fingers that spread, and a thumb
 * that swings out. */
static const struct shapegen_vert artic_hand_palm[] = {
	{-25, -22, 7}, {-19, 24, 10}, {19, 24, 8}, {25, -22, 7},
};
/* The fingers fan out together (base joints in one group, tips in
 * another), each at least as far as its inner neighbour, so that they
 * never close onto each other. */
static const struct artic_body artic_hand_body[] = {
	{-1, 0, 0, 0, 0, 0},
	{0, -19, -19, 0, 30, 0},    /* little */
	{1, 0, -20, 0, 25, 1},
	{0, -6.5, -21, 0, 12, 0},   /* ring */
	{3, 0, -25, 0, 12, 1},
	{0, 6.5, -21, 0, -6, 0},    /* middle */
	{5, 0, -27, 0, -5, 1},
	{0, 19, -19, 0, -22, 0},    /* index */
	{7, 0, -25, 0, -20, 1},
	{0, 20, 8, -15, -85, 2},    /* thumb */
	{9, 0, -18, -35, 10, 3},
};
static const struct artic_prim artic_hand_prim[] = {
	ARTIC_P(0, artic_hand_palm),
	ARTIC_CAP(0, 0, 20, 15, 0, 36, 13),
	ARTIC_CAP(1, 0, 0, 4, 0, -20, 3.5),
	ARTIC_CAP(2, 0, 0, 3.5, 0, -15, 3),
	ARTIC_CAP(3, 0, 0, 4.5, 0, -25, 4),
	ARTIC_CAP(4, 0, 0, 4, 0, -20, 3.5),
	ARTIC_CAP(5, 0, 0, 4.5, 0, -27, 4),
	ARTIC_CAP(6, 0, 0, 4, 0, -21, 3.5),
	ARTIC_CAP(7, 0, 0, 4.5, 0, -25, 4),
	ARTIC_CAP(8, 0, 0, 4, 0, -19, 3.5),
	ARTIC_CAP(9, 0, 0, 6.5, 0, -18, 5.5),
	ARTIC_CAP(10, 0, 0, 5.5, 0, -15, 4.5),
};

/* A drawing compass: a knob on a hinge disc, a needle leg and a pencil
 * leg, opening from 16 to 70 degrees. */
static const struct shapegen_vert artic_compass_needle[] = {
	{-4.5, 0, 2}, {-3, 58, 1}, {-1.5, 72, 0.5},
	{1.5, 72, 0.5}, {3, 58, 1}, {4.5, 0, 2},
};
static const struct shapegen_vert artic_compass_pencil[] = {
	{-4.5, 0, 2}, {-3.5, 46, 1}, {-7, 48, 1.5}, {-7, 56, 1.5},
	{-2.5, 58, 1}, {-1.5, 70, 0.5}, {1.5, 70, 0.5}, {2.5, 58, 1},
	{4, 56, 1}, {4.5, 0, 2},
};
static const struct artic_body artic_compass_body[] = {
	{-1, 0, 0, 0, 0, 0},
	{0, 0, 0, 8, 35, 0},
	{0, 0, 0, -8, -35, 0},
};
static const struct artic_prim artic_compass_prim[] = {
	ARTIC_CAP(0, 0, -24, 3.5, 0, -4, 3.5),
	ARTIC_ELL(0, 0, 0, 8, 8, 0),
	ARTIC_P(1, artic_compass_needle),
	ARTIC_P(2, artic_compass_pencil),
};

#define ARTIC_OBJ(nm, u, pre)                                                  \
	{nm, u, pre##_body, ARTIC_N(pre##_body), pre##_prim,                   \
	 ARTIC_N(pre##_prim)}

static const struct artic_object artic_objects[] = {
	ARTIC_OBJ("scissors", 1, artic_scissors),
	ARTIC_OBJ("pliers", 1, artic_pliers),
	ARTIC_OBJ("human", 1, artic_human),
	ARTIC_OBJ("lamp", 1, artic_lamp),
	ARTIC_OBJ("dog", 1, artic_dog),
	ARTIC_OBJ("bird", 1, artic_bird),
	ARTIC_OBJ("excavator", 1, artic_exc),
	ARTIC_OBJ("hand", 1, artic_hand),
	ARTIC_OBJ("compass", 1, artic_compass),
};

#define ARTIC_NOBJ ARTIC_N(artic_objects)

const char *const *
gsc_artic_names(void)
{
	/* The table's order; gsc_artic_pose finds every one. */
	static const char *const names[ARTIC_NOBJ + 1] = {
		"scissors", "pliers", "human", "lamp", "dog",
		"bird", "excavator", "hand", "compass", NULL,
	};
	return names;
}

/* Turns v by a counter-clockwise on screen (y down). */
static struct gsc_point
artic_rot(struct gsc_point v, double a)
{
	double c = cos(a), s = sin(a);
	struct gsc_point r = {v.x * c + v.y * s, -v.x * s + v.y * c};
	return r;
}

/* Appends the capsule of discs (x0, y0, r0) and (x1, y1, r1) joined by
 * their outer tangents. */
static int
artic_capsule(struct shapegen_path *pa, const double *v, double unit)
{
	double x0 = v[0] * unit, y0 = v[1] * unit, r0 = v[2] * unit;
	double x1 = v[3] * unit, y1 = v[4] * unit, r1 = v[5] * unit;
	double d = hypot(x1 - x0, y1 - y0);
	double al = atan2(y1 - y0, x1 - x0);
	/* The tangents touch both discs where the normal makes phi with the
	 * axis; a disc inside the other (|r0 - r1| >= d) is a table error. */
	assert(d > fabs(r0 - r1));
	double ph = acos((r0 - r1) / d);
	const double cx[2] = {x1, x0}, cy[2] = {y1, y0}, r[2] = {r1, r0};
	const double a0[2] = {al - ph, al + ph};
	const double sw[2] = {2 * ph, 2 * M_PI - 2 * ph};
	for (size_t k = 0; k < 2; k++) {
		size_t steps = (size_t)ceil(sw[k] * r[k] / SHAPEGEN_STEP);
		if (steps < 2)
			steps = 2;
		for (size_t j = 0; j <= steps; j++) {
			double t = a0[k] + sw[k] * (double)j / (double)steps;
			int rc = shapegen_push(pa, cx[k] + r[k] * cos(t),
					       cy[k] + r[k] * sin(t));
			if (rc)
				return rc;
		}
	}
	return 0;
}

/* The dense outline of primitive pr in its body's frame. */
static int
artic_prim_path(const struct artic_prim *pr, double unit,
		struct shapegen_path *pa)
{
	if (pr->kind == ARTIC_CAPSULE)
		return artic_capsule(pa, pr->v, unit);
	if (pr->kind == ARTIC_ELLIPSE) {
		double a = pr->v[2] * unit, b = pr->v[3] * unit;
		double big = a > b ? a : b;
		size_t steps = (size_t)ceil(2 * M_PI * big / SHAPEGEN_STEP);
		struct gsc_point c = {pr->v[0] * unit, pr->v[1] * unit};
		for (size_t k = 0; k < steps; k++) {
			double t = 2 * M_PI * (double)k / (double)steps;
			struct gsc_point e = {a * cos(t), -b * sin(t)};
			e = artic_rot(e, pr->v[4] * SHAPEGEN_DEG);
			int rc = shapegen_push(pa, c.x + e.x, c.y + e.y);
			if (rc)
				return rc;
		}
		return 0;
	}
	struct shapegen_vert v[ARTIC_MAXPOLY];
	assert(pr->npoly >= 3 && pr->npoly <= ARTIC_MAXPOLY);
	for (size_t i = 0; i < pr->npoly; i++) {
		v[i].x = pr->poly[i].x * unit;
		v[i].y = pr->poly[i].y * unit;
		v[i].r = pr->poly[i].r * unit;
	}
	return shapegen_polygon(pa, v, pr->npoly);
}

static const struct artic_object *
artic_find(const char *name)
{
	for (size_t i = 0; i < ARTIC_NOBJ; i++)
		if (strcmp(artic_objects[i].name, name) == 0)
			return &artic_objects[i];
	return NULL;
}

void
gsc_artic_free(struct gsc_artic *a)
{
	if (!a)
		return;
	if (a->outline)
		for (size_t i = 0; i < a->obj->nprim; i++)
			gsc_contour_free(a->outline[i]);
	free(a->outline);
	free(a->box);
	free(a);
}

int
gsc_artic_pose(const char *name, size_t pose, size_t n_poses, uint64_t seed,
	       struct gsc_artic **out, struct gsc_err *err)
{
	const struct artic_object *ob;
	struct gsc_artic *a = NULL;
	struct shapegen_path pa = {0, 0, NULL};
	int rc = 0;

	assert(name && out);
	*out = NULL;
	ob = artic_find(name);
	if (!ob) {
		char known[400];
		shapegen_list(gsc_artic_names(), known, sizeof known);
		return gsc_err_set(err, GSC_ENOTFOUND,
				   "unknown articulated object '%s' "
				   "(known: %s)",
				   name, known);
	}
	if (pose >= n_poses)
		return gsc_err_set(err, GSC_ERANGE,
				   "pose %zu of %zu: poses count from 0", pose,
				   n_poses);
	assert(ob->nbody <= ARTIC_MAXBODY);

	a = calloc(1, sizeof *a);
	if (!a) {
		rc = GSC_ENOMEM;
		goto out;
	}
	a->obj = ob;
	a->outline = calloc(ob->nprim, sizeof *a->outline);
	a->box = malloc(ob->nprim * sizeof *a->box);
	if (!a->outline || !a->box) {
		rc = GSC_ENOMEM;
		goto out;
	}
	/* Joint angles on the schedule, then the body frames, parents
	 * first. */
	uint64_t st = seed;
	double step = n_poses > 1 ? 1.0 / (double)(n_poses - 1) : 0;
	for (size_t b = 0; b < ob->nbody; b++) {
		const struct artic_body *bd = &ob->body[b];
		double t = n_poses > 1
			       ? (double)((pose + bd->group) % n_poses) * step
			       : 0.5;
		if (seed) {
			t += 0.5 * (shapegen_uniform(&st) - 0.5) * step;
			t = t < 0 ? 0 : (t > 1 ? 1 : t);
		}
		a->theta[b] = (bd->lo + t * (bd->hi - bd->lo)) * SHAPEGEN_DEG;
		if (bd->parent < 0) {
			a->phi[b] = a->theta[b];
			a->org[b].x = bd->ax * ob->unit;
			a->org[b].y = bd->ay * ob->unit;
			continue;
		}
		size_t p = (size_t)bd->parent;
		assert(p < b);
		struct gsc_point at = {bd->ax * ob->unit, bd->ay * ob->unit};
		at = artic_rot(at, a->phi[p]);
		a->org[b].x = a->org[p].x + at.x;
		a->org[b].y = a->org[p].y + at.y;
		a->phi[b] = a->phi[p] + a->theta[b];
	}
	double x0 = INFINITY, y0 = INFINITY, x1 = -INFINITY, y1 = -INFINITY;
	for (size_t i = 0; i < ob->nprim; i++) {
		const struct artic_prim *pr = &ob->prim[i];
		struct gsc_contour *c;
		pa.n = 0;
		if ((rc = artic_prim_path(pr, ob->unit, &pa)))
			goto out;
		double len = 0;
		for (size_t k = 0; k < pa.n; k++) {
			const struct gsc_point *p = &pa.p[k];
			const struct gsc_point *q = &pa.p[(k + 1) % pa.n];
			len += hypot(q->x - p->x, q->y - p->y);
		}
		size_t n = (size_t)ceil(len / ARTIC_STEP);
		if ((rc = shapegen_resample(&pa, n < 16 ? 16 : n, &c)))
			goto out;
		a->outline[i] = c;
		double *bx = a->box[i];
		bx[0] = bx[1] = INFINITY;
		bx[2] = bx[3] = -INFINITY;
		for (size_t k = 0; k < c->n; k++) {
			struct gsc_point q = artic_rot(c->p[k], a->phi[pr->body]);
			c->p[k].x = a->org[pr->body].x + q.x;
			c->p[k].y = a->org[pr->body].y + q.y;
			bx[0] = fmin(bx[0], c->p[k].x);
			bx[1] = fmin(bx[1], c->p[k].y);
			bx[2] = fmax(bx[2], c->p[k].x);
			bx[3] = fmax(bx[3], c->p[k].y);
		}
		x0 = fmin(x0, bx[0]);
		y0 = fmin(y0, bx[1]);
		x1 = fmax(x1, bx[2]);
		y1 = fmax(y1, bx[3]);
	}
	a->gx = 0.5 * (x0 + x1);
	a->gy = 0.5 * (y0 + y1);
out:
	free(pa.p);
	if (rc) {
		gsc_artic_free(a);
		a = NULL;
		gsc_err_set(err, rc, "articulated '%s': out of memory", name);
	}
	*out = a;
	return rc;
}

/* GSC_ERANGE unless o is a usable placement. */
static int
artic_check(const struct gsc_shapegen_opts *o, struct gsc_err *err)
{
	if (!(o->scale > 0) || !isfinite(o->scale))
		return gsc_err_set(err, GSC_ERANGE,
				   "shape scale %g is not positive", o->scale);
	if (!(o->noise >= 0) || !isfinite(o->noise))
		return gsc_err_set(err, GSC_ERANGE,
				   "noise amplitude %g is negative", o->noise);
	if (!isfinite(o->rotation) || isinf(o->cx) || isinf(o->cy))
		return gsc_err_set(err, GSC_ERANGE,
				   "rotation and centre must be finite");
	return 0;
}

/* Where o puts the object-frame point p of a (without noise), and back. */
static struct gsc_point
artic_place(const struct gsc_artic *a, const struct gsc_shapegen_opts *o,
	    struct gsc_point p)
{
	double cx = isnan(o->cx) ? 0.5 * (double)(o->width - 1) : o->cx;
	double cy = isnan(o->cy) ? 0.5 * (double)(o->height - 1) : o->cy;
	struct gsc_point d = {(p.x - a->gx) * o->scale,
			      (p.y - a->gy) * o->scale};
	d = artic_rot(d, o->rotation);
	d.x += cx;
	d.y += cy;
	return d;
}

static struct gsc_point
artic_unplace(const struct gsc_artic *a, const struct gsc_shapegen_opts *o,
	      struct gsc_point p)
{
	double cx = isnan(o->cx) ? 0.5 * (double)(o->width - 1) : o->cx;
	double cy = isnan(o->cy) ? 0.5 * (double)(o->height - 1) : o->cy;
	struct gsc_point d = {p.x - cx, p.y - cy};
	d = artic_rot(d, -o->rotation);
	d.x = d.x / o->scale + a->gx;
	d.y = d.y / o->scale + a->gy;
	return d;
}

size_t
gsc_artic_joints(const struct gsc_artic *a, const struct gsc_shapegen_opts *o,
		 double *angle, struct gsc_point *at, size_t cap)
{
	size_t n = 0;

	assert(a && (!at || o));
	for (size_t b = 0; b < a->obj->nbody; b++) {
		if (a->obj->body[b].parent < 0)
			continue;
		if (n < cap) {
			if (angle)
				angle[n] = a->theta[b];
			if (at)
				at[n] = artic_place(a, o, a->org[b]);
		}
		n++;
	}
	return n;
}

int
gsc_artic_render(const struct gsc_artic *a, const struct gsc_shapegen_opts *o,
		 struct gsc_mask **out, struct gsc_err *err)
{
	cairo_surface_t *surf = NULL;
	cairo_t *cr = NULL;
	struct gsc_mask *m = NULL;
	struct gsc_contour *c = NULL;
	int rc;

	assert(a && o && out);
	*out = NULL;
	if ((rc = artic_check(o, err)))
		return rc;
	if ((rc = shapegen_canvas_new(o->width, o->height, &surf, &cr, err))) {
		if (rc == GSC_ERANGE)
			return rc;
		goto out;
	}
	double cx = isnan(o->cx) ? 0.5 * (double)(o->width - 1) : o->cx;
	double cy = isnan(o->cy) ? 0.5 * (double)(o->height - 1) : o->cy;
	uint64_t st = o->seed;
	for (size_t i = 0; i < a->obj->nprim; i++) {
		/* One noise stream per primitive, drawn whether or not it is
		 * used, so that a part's bumps do not depend on the rest. */
		uint64_t nseed = shapegen_rand(&st);
		c = gsc_contour_copy(a->outline[i]);
		if (!c) {
			rc = GSC_ENOMEM;
			goto out;
		}
		for (size_t k = 0; k < c->n; k++) {
			c->p[k].x = (c->p[k].x - a->gx) * o->scale;
			c->p[k].y = (c->p[k].y - a->gy) * o->scale;
		}
		if (o->noise > 0 &&
		    (rc = shapegen_noise(c, c->u, o->noise, nseed)))
			goto out;
		for (size_t k = 0; k < c->n; k++) {
			struct gsc_point q = artic_rot(c->p[k], o->rotation);
			if (k == 0)
				cairo_move_to(cr, cx + q.x, cy + q.y);
			else
				cairo_line_to(cr, cx + q.x, cy + q.y);
		}
		cairo_close_path(cr);
		/* Each part on its own: the union, whatever the outlines'
		 * windings where they overlap. */
		cairo_fill(cr);
		gsc_contour_free(c);
		c = NULL;
	}
	if (cairo_status(cr) != CAIRO_STATUS_SUCCESS ||
	    !(m = shapegen_canvas_mask(surf, o->width, o->height)))
		rc = GSC_ENOMEM;
out:
	gsc_contour_free(c);
	cairo_destroy(cr);
	cairo_surface_destroy(surf);
	if (rc) {
		gsc_mask_free(m);
		m = NULL;
		gsc_err_set(err, rc, "cannot render '%s' on a %zu x %zu canvas",
			    a->obj->name, o->width, o->height);
	}
	*out = m;
	return rc;
}

/* Squared distance from p to the closed polygon c. */
static double
artic_dist2(const struct gsc_contour *c, struct gsc_point p)
{
	double best = INFINITY;
	for (size_t i = 0; i < c->n; i++) {
		const struct gsc_point *a = &c->p[i], *b = &c->p[(i + 1) % c->n];
		double ex = b->x - a->x, ey = b->y - a->y;
		double ll = ex * ex + ey * ey, t = 0;
		if (ll > 0) {
			t = ((p.x - a->x) * ex + (p.y - a->y) * ey) / ll;
			t = t < 0 ? 0 : (t > 1 ? 1 : t);
		}
		double dx = a->x + t * ex - p.x, dy = a->y + t * ey - p.y;
		double d2 = dx * dx + dy * dy;
		if (d2 < best)
			best = d2;
	}
	return best;
}

/* The body whose primitives' outlines come nearest to the object-frame
 * point l, and (margin != NULL) how much farther the nearest outline of
 * any other body is. */
static size_t
artic_nearest(const struct gsc_artic *a, struct gsc_point l, double *margin)
{
	double d1 = INFINITY, d2 = INFINITY;
	size_t b1 = 0;
	for (size_t i = 0; i < a->obj->nprim; i++) {
		size_t b = a->obj->prim[i].body;
		/* A primitive whose box is farther than the bound cannot
		 * hold a nearer point: the best for the body, or for the
		 * margin the second best too. */
		const double *bx = a->box[i];
		double dx = fmax(0, fmax(bx[0] - l.x, l.x - bx[2]));
		double dy = fmax(0, fmax(bx[1] - l.y, l.y - bx[3]));
		double bound = margin ? d2 : d1;
		if (dx * dx + dy * dy >= bound)
			continue;
		double d = artic_dist2(a->outline[i], l);
		if (d < d1) {
			if (b != b1)
				d2 = d1;
			d1 = d;
			b1 = b;
		} else if (b != b1 && d < d2) {
			d2 = d;
		}
	}
	if (margin)
		*margin = sqrt(d2) - sqrt(d1);
	return b1;
}

size_t
gsc_artic_part(const struct gsc_artic *a, const struct gsc_shapegen_opts *o,
	       struct gsc_point p, double *margin)
{
	assert(a && o);
	size_t b = artic_nearest(a, artic_unplace(a, o, p), margin);
	if (margin)
		*margin *= o->scale;
	return b;
}

int
gsc_artic_map(const struct gsc_artic *from,
	      const struct gsc_shapegen_opts *ofrom, const struct gsc_artic *to,
	      const struct gsc_shapegen_opts *oto, struct gsc_point p,
	      struct gsc_point *q)
{
	int rc;

	assert(from && ofrom && to && oto && q);
	if (from->obj != to->obj)
		return GSC_EINVAL;
	if ((rc = artic_check(ofrom, NULL)) || (rc = artic_check(oto, NULL)))
		return rc;
	struct gsc_point l = artic_unplace(from, ofrom, p);
	size_t b = artic_nearest(from, l, NULL);
	struct gsc_point v = {l.x - from->org[b].x, l.y - from->org[b].y};
	v = artic_rot(artic_rot(v, -from->phi[b]), to->phi[b]);
	v.x += to->org[b].x;
	v.y += to->org[b].y;
	*q = artic_place(to, oto, v);
	return 0;
}

int
gsc_artic_match_errors(const struct gsc_artic *a,
		       const struct gsc_shapegen_opts *oa,
		       const struct gsc_desc *da, const struct gsc_artic *b,
		       const struct gsc_shapegen_opts *ob,
		       const struct gsc_desc *db, const uint32_t *to,
		       double *err)
{
	assert(a && oa && da && b && ob && db && to && err);
	for (size_t i = 0; i < da->n; i++) {
		struct gsc_point q;
		int rc = gsc_artic_map(a, oa, b, ob, da->p[i], &q);
		if (rc)
			return rc;
		size_t best = 0;
		double bd = INFINITY;
		for (size_t j = 0; j < db->n; j++) {
			double dx = db->p[j].x - q.x, dy = db->p[j].y - q.y;
			double d2 = dx * dx + dy * dy;
			if (d2 < bd) {
				bd = d2;
				best = j;
			}
		}
		/* A point the order-preserving matcher left unmatched
		 * counts as the worst error. */
		if (to[i] >= db->n) {
			err[i] = 0.5;
			continue;
		}
		double e = fabs((double)db->s[to[i]] - (double)db->s[best]);
		err[i] = e > 0.5 ? 1 - e : e;
	}
	return 0;
}
