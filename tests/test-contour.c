/* test-contour.c: polygon basics, arc-length resampling and the text
 * contour format. */
#include <unistd.h>

#include "gsc.h"
#include "test.h"

static struct gsc_contour *
square(void)
{
	/* 10 x 10 square, counter-clockwise on screen (y down). */
	struct gsc_contour *c = gsc_contour_new(4);
	require(c);
	c->p[0] = (struct gsc_point){0, 0};
	c->p[1] = (struct gsc_point){0, 10};
	c->p[2] = (struct gsc_point){10, 10};
	c->p[3] = (struct gsc_point){10, 0};
	return c;
}

static void
test_basics(void)
{
	struct gsc_contour *c = square();
	assert_near(gsc_contour_perimeter(c), 40, 1e-12);
	assert_near(gsc_contour_area(c), -100, 1e-12);
	gsc_contour_reverse(c);
	assert_near(gsc_contour_area(c), 100, 1e-12);
	assert_near(c->p[0].x, 10, 0);
	struct gsc_contour *d = gsc_contour_copy(c);
	require(d);
	check(memcmp(c->p, d->p, 4 * sizeof *c->p) == 0);
	gsc_contour_free(c);
	gsc_contour_free(d);
	gsc_contour_free(NULL);
}

static void
test_resample(void)
{
	struct gsc_contour *c = square(), *r = NULL;
	struct gsc_err err;
	assert_eq(gsc_contour_resample(c, 8, &r, &err), 0);
	require(r);
	assert_eq(r->n, 8);
	/* Equal spacing of 5 along the perimeter, starting at p[0]. */
	assert_near(r->p[0].x, 0, 1e-12);
	assert_near(r->p[0].y, 0, 1e-12);
	assert_near(r->p[1].y, 5, 1e-12);
	assert_near(r->p[3].x, 5, 1e-12);
	assert_near(r->p[3].y, 10, 1e-12);
	assert_near(gsc_contour_perimeter(r), 40, 1e-9);
	for (size_t i = 0; i < r->n; i++) {
		struct gsc_point a = r->p[i], b = r->p[(i + 1) % r->n];
		assert_near(fabs(a.x - b.x) + fabs(a.y - b.y), 5, 1e-9);
	}
	gsc_contour_free(r);
	/* u follows, the short way round at the wrap. */
	c->u = malloc(4 * sizeof *c->u);
	require(c->u);
	c->u[0] = 0.9;
	c->u[1] = 0.15;
	c->u[2] = 0.4;
	c->u[3] = 0.65;
	assert_eq(gsc_contour_resample(c, 8, &r, &err), 0);
	assert_near(r->u[1], 0.025, 1e-12);
	assert_near(r->u[7], 0.775, 1e-12);
	gsc_contour_free(r);
	assert_eq(gsc_contour_resample(c, 2, &r, &err), GSC_ERANGE);
	check(r == NULL);
	c->n = 2;
	assert_eq(gsc_contour_resample(c, 8, &r, &err), GSC_ESMALL);
	gsc_contour_free(c);
}

static void
test_text(void)
{
	char dir[] = "/tmp/gsc-test-XXXXXX", path[256];
	require(mkdtemp(dir));
	snprintf(path, sizeof path, "%s/c.txt", dir);
	FILE *f = fopen(path, "w");
	require(f);
	fprintf(f, "# a triangle\n0 0\n\n0 4.5\n3 0\n");
	fclose(f);
	struct gsc_contour *c = NULL;
	struct gsc_err err;
	assert_eq(gsc_contour_load_text(path, NULL, &c, &err), 0);
	require(c);
	assert_eq(c->n, 3);
	assert_near(c->p[1].y, 4.5, 0);
	gsc_contour_free(c);

	f = fopen(path, "w");
	require(f);
	fprintf(f, "0 0\n1 x\n2 2\n");
	fclose(f);
	assert_eq(gsc_contour_load_text(path, NULL, &c, &err), GSC_EFORMAT);
	check(strstr(err.msg, path) && strstr(err.msg, ":2:"));
	f = fopen(path, "w");
	require(f);
	fprintf(f, "0 0\n1 1\n");
	fclose(f);
	assert_eq(gsc_contour_load_text(path, NULL, &c, &err), GSC_ESMALL);
	unlink(path);
	assert_eq(gsc_contour_load_text(path, NULL, &c, &err), GSC_EIO);
	check(strstr(err.msg, path) != NULL);
	rmdir(dir);
}

int
main(void)
{
	test_basics();
	test_resample();
	test_text();
	return test_exit();
}
