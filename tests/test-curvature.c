/* test-curvature.c: the curvature estimate (section 3) against exact values,
 * and the thresholds of Eq. 1 and Eq. 2 (section 3.1) on hand-made
 * sequences. */
#include "gsc.h"
#include "test.h"
#include "gsc-shapegen.h"

/* x = a cos t, y = -b sin t: counter-clockwise on screen (y down). */
static struct gsc_contour *
ellipse(double a, double b, size_t n)
{
	struct gsc_contour *c = gsc_contour_new(n);
	require(c);
	for (size_t i = 0; i < n; i++) {
		double t = 2 * M_PI * (double)i / (double)n;
		c->p[i].x = 300 + a * cos(t);
		c->p[i].y = 200 - b * sin(t);
	}
	return c;
}

static void
test_circle_exact(void)
{
	for (double r = 5; r <= 500; r *= 10) {
		struct gsc_contour *c = ellipse(r, r, 200);
		float k[200];
		struct gsc_err err;
		assert_eq(gsc_curvature(c, 4, k, &err), 0);
		/* Normalised: a circle is 1 at every radius. */
		for (size_t i = 0; i < 200; i++)
			assert_near(k[i], 1.0, 2e-3);
		gsc_contour_free(c);
	}
}

static void
test_ellipse_exact(void)
{
	const double a = 120, b = 60;
	const size_t n = 1000;
	struct gsc_contour *c = ellipse(a, b, n);
	float k[1000];
	struct gsc_err err;
	assert_eq(gsc_curvature(c, 5, k, &err), 0);
	double unit = gsc_contour_perimeter(c) / (2 * M_PI), worst = 0;
	for (size_t i = 0; i < n; i++) {
		double t = 2 * M_PI * (double)i / (double)n;
		double s = sin(t), co = cos(t);
		double exact = a * b / pow(a * a * s * s + b * b * co * co, 1.5) * unit;
		double rel = fabs(k[i] - exact) / exact;
		if (rel > worst)
			worst = rel;
	}
	printf("ellipse 2:1: worst relative curvature error %.2e\n", worst);
	check(worst < 5e-3);
	/* Reversed (clockwise) input flips the sign: the caller orients. */
	gsc_contour_reverse(c);
	assert_eq(gsc_curvature(c, 5, k, &err), 0);
	check(k[0] < 0);
	gsc_contour_free(c);
}

static void
test_rendered_circle(void)
{
	struct gsc_shapegen_opts o;
	struct gsc_contour *poly = NULL, *c = NULL, *r = NULL;
	struct gsc_mask *m = NULL;
	struct gsc_err err;
	gsc_shapegen_opts_init(&o);
	o.scale = 2; /* radius about 100 px */
	o.width = o.height = 300;
	o.cx = o.cy = 150;
	require(gsc_shapegen_polygon("circle", &o, &poly, &err) == 0);
	require(gsc_shapegen_render(poly, 300, 300, &m, &err) == 0);
	require(gsc_contour_trace(m, &c, &err) == 0);
	/* Pixel staircase noise grows quickly with sample density (README,
	 * "Choices"): at 128 samples of a 660 px perimeter it is small. */
	require(gsc_contour_resample(c, 128, &r, &err) == 0);
	float k[128];
	assert_eq(gsc_curvature(r, 5, k, &err), 0);
	double mean = 0, within = 0;
	for (size_t i = 0; i < 128; i++) {
		mean += k[i] / 128;
		within += fabs(k[i] - 1) < 0.2;
	}
	printf("rendered circle: mean curvature %.4f, %.0f of 128 within 20%%\n",
	       mean, within);
	assert_near(mean, 1.0, 0.03);
	check(within >= 0.9 * 128);
	gsc_contour_free(poly);
	gsc_contour_free(c);
	gsc_contour_free(r);
	gsc_mask_free(m);
}

static void
test_errors(void)
{
	struct gsc_contour *c = ellipse(10, 10, 8);
	float k[8];
	struct gsc_err err;
	assert_eq(gsc_curvature(c, 4, k, &err), GSC_ESMALL);
	assert_eq(gsc_curvature(c, 0, k, &err), GSC_ERANGE);
	gsc_contour_free(c);
}

static void
test_eq1(void)
{
	struct gsc_desc_opts o;
	gsc_desc_opts_init(&o);
	o.thresh = GSC_THRESH_HARD;
	o.cprime = GSC_CPRIME_CONST;
	o.cprime_value = 4;
	o.clip_pos = 0;
	float k[5] = {2, 0, -1, 8, -0.5f}, out[5];
	assert_eq(gsc_threshold(k, 5, &o, out, NULL), 0);
	assert_near(out[0], 0.5, 1e-6);
	assert_near(out[1], 0, 1e-6);
	assert_near(out[2], -(1 - exp(-1)), 1e-6);
	assert_near(out[3], 2, 1e-6);
	assert_near(out[4], -(1 - exp(-0.5)), 1e-6);
	o.clip_pos = 1;
	assert_eq(gsc_threshold(k, 5, &o, out, NULL), 0);
	assert_near(out[3], 1, 1e-6);
	/* C' = max: the largest value maps to 1, the paper's choice. */
	o.cprime = GSC_CPRIME_MAX;
	o.clip_pos = 0;
	assert_eq(gsc_threshold(k, 5, &o, out, NULL), 0);
	assert_near(out[3], 1, 1e-6);
	assert_near(out[0], 0.25, 1e-6);
	/* Percentile: the 50th of {0, 2, 8} is 2. */
	o.cprime = GSC_CPRIME_PCTL;
	o.cprime_value = 50;
	assert_eq(gsc_threshold(k, 5, &o, out, NULL), 0);
	assert_near(out[0], 1, 1e-6);
	/* In place. */
	o.cprime = GSC_CPRIME_CONST;
	o.cprime_value = 4;
	assert_eq(gsc_threshold(k, 5, &o, k, NULL), 0);
	assert_near(k[0], 0.5, 1e-6);
	assert_near(k[2], -(1 - exp(-1)), 1e-6);
}

static void
test_eq2(void)
{
	struct gsc_desc_opts o;
	gsc_desc_opts_init(&o);
	o.thresh = GSC_THRESH_HYST;
	o.cprime = GSC_CPRIME_MAX;
	o.clip_pos = 0;
	o.tau_factor = 0.25;
	/* Negatives sum to -4.95 over 6: tau = -0.825 / 4 = -0.20625. */
	float k[10] = {1, -4, -0.1f, -0.5f, 2, -0.2f, 4, -0.05f, -0.1f, 0.5f};
	float out[10];
	assert_eq(gsc_threshold(k, 10, &o, out, NULL), 0);
	assert_near(out[0], 0.25, 1e-6);               /* C / C', C' = max = 4 */
	assert_near(out[1], -(2 - exp(-4)), 1e-6);     /* C < tau */
	assert_near(out[2], -(2 - exp(-0.1)), 1e-6);   /* tau < C < 0, both
							* neighbours negative */
	assert_near(out[3], -(2 - exp(-0.5)), 1e-6);   /* C < tau */
	assert_near(out[4], 0.5, 1e-6);
	assert_near(out[5], -0.2, 1e-6);   /* above tau, neighbours positive */
	assert_near(out[7], -0.05, 1e-6);  /* one neighbour positive: kept */
	assert_near(out[8], -0.1, 1e-6);
	assert_near(out[9], 0.125, 1e-6);
	/* The neighbour rule wraps around the closed contour. */
	float k2[4] = {-0.1f, -1, 3, -1}, o2[4];
	assert_eq(gsc_threshold(k2, 4, &o, o2, NULL), 0);
	assert_near(o2[0], -(2 - exp(-0.1)), 1e-6);
	/* tau factor 0: tau = 0, every negative value is a feature. */
	o.tau_factor = 0;
	float k3[5] = {1, -0.1f, 1, -0.1f, 2}, o3[5];
	assert_eq(gsc_threshold(k3, 5, &o, o3, NULL), 0);
	assert_near(o3[1], -(2 - exp(-0.1)), 1e-6);
	assert_near(o3[3], -(2 - exp(-0.1)), 1e-6);
	/* Off leaves the values alone. */
	o.thresh = GSC_THRESH_OFF;
	assert_eq(gsc_threshold(k, 10, &o, out, NULL), 0);
	check(memcmp(k, out, sizeof k) == 0);
}

int
main(void)
{
	test_circle_exact();
	test_ellipse_exact();
	test_rendered_circle();
	test_errors();
	test_eq1();
	test_eq2();
	return test_exit();
}
