/* test-contour.c: polygon basics, arc-length resampling and the text
 * contour format. */
#include <sys/stat.h>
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

/* Writes len bytes to path. */
static void
put_file(const char *path, const void *b, size_t len)
{
	FILE *f = fopen(path, "wb");
	require(f && fwrite(b, 1, len, f) == len && fclose(f) == 0);
}

/* Text contours an adversary writes (issue 7, items 8 to 10): no read may
 * hang, run away or take in a point it cannot compute with. */
static void
test_text_hostile(void)
{
	char dir[] = "/tmp/gsc-test-XXXXXX", path[256];
	require(mkdtemp(dir));
	snprintf(path, sizeof path, "%s/h.txt", dir);
	struct gsc_contour *c = NULL;
	struct gsc_err err;
	static const struct {
		const char *text;
		int rc;
		const char *msg;
	} cases[] = {
		{"0 0\n50 1e22\n10 0\n", GSC_ERANGE, ":2: coordinate out of range"},
		{"0 0\n50 1e308\n10 0\n", GSC_ERANGE, ":2:"},
		{"0 0\n50 1e400\n10 0\n", GSC_ERANGE, ":2:"},
		{"0 0\nnan 1\n10 0\n", GSC_ERANGE, ":2:"},
		{"0 0\n1 -inf\n10 0\n", GSC_ERANGE, ":2:"},
		{"0 0\n1e-320 1\n10 0\n", 0, NULL}, /* underflow: a tiny number */
		{"0 0\n1000000 1\n10 0\n", 0, NULL},
		{"0 0\n1000001 1\n10 0\n", GSC_ERANGE, ":2:"},
		{"0 0\r\n0 5\r\n5 0\r\n", 0, NULL},
		{"0 0\n0 5 0.25 extra\n5 0\n", 0, NULL}, /* gsc-gen's x y u */
	};
	for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
		put_file(path, cases[k].text, strlen(cases[k].text));
		int rc = gsc_contour_load_text(path, NULL, &c, &err);
		assert_eq(rc, cases[k].rc);
		if (rc && cases[k].msg && !strstr(err.msg, cases[k].msg)) {
			fprintf(stderr, "  '%s': %s\n", cases[k].text, err.msg);
			check(0);
		}
		gsc_contour_free(c);
		c = NULL;
	}
	/* A NUL byte, a line over the limit, too many lines. */
	put_file(path, "0 0\n1 1\0\n2 0\n", 13);
	assert_eq(gsc_contour_load_text(path, NULL, &c, &err), GSC_EFORMAT);
	check(strstr(err.msg, "NUL") != NULL);
	char line[GSC_TEXT_LINE_MAX + 40];
	memset(line, ' ', sizeof line);
	memcpy(line + sizeof line - 8, "1 1\n0 2\n", 8);
	put_file(path, line, sizeof line);
	assert_eq(gsc_contour_load_text(path, NULL, &c, &err), GSC_EFORMAT);
	check(strstr(err.msg, ":1: line longer than") != NULL);
	struct gsc_load_opts lo;
	gsc_load_opts_init(&lo);
	lo.max_lines = 4;
	put_file(path, "# a\n0 0\n0 1\n1 0\n", 16);
	assert_eq(gsc_contour_load_text(path, &lo, &c, &err), 0);
	gsc_contour_free(c);
	put_file(path, "# a\n\n0 0\n0 1\n1 0\n", 17);
	assert_eq(gsc_contour_load_text(path, &lo, &c, &err), GSC_ERANGE);
	check(strstr(err.msg, "more than 4 lines") != NULL);
	/* Not regular files: refused at once, never read (a FIFO without a
	 * writer blocked open(2) forever; /dev/zero never ends). */
	snprintf(path, sizeof path, "%s/fifo.txt", dir);
	require(mkfifo(path, 0600) == 0);
	assert_eq(gsc_contour_load_text(path, NULL, &c, &err), GSC_EIO);
	check(strstr(err.msg, "is a FIFO") != NULL);
	assert_eq(gsc_contour_load("/dev/zero", NULL, &c, &err), GSC_EIO);
	check(strstr(err.msg, "character device") != NULL);
	assert_eq(gsc_contour_load(dir, NULL, &c, &err), GSC_EIO);
	check(strstr(err.msg, "is a directory") != NULL);
	unlink(path);
	snprintf(path, sizeof path, "%s/h.txt", dir);
	unlink(path);
	rmdir(dir);
}

/* gsc_contour_load_memory: the same contour as from the file, for a text
 * contour and for an image (a PBM written here), and named errors. */
static void
test_memory(void)
{
	char dir[] = "/tmp/gsc-test-XXXXXX", path[256];
	require(mkdtemp(dir));
	struct gsc_contour *a = NULL, *b = NULL;
	struct gsc_err err;
	static const char text[] = "# a square\n0 0\n0 10\n10 10\n10 0\n";
	snprintf(path, sizeof path, "%s/s.txt", dir);
	put_file(path, text, sizeof text - 1);
	assert_eq(gsc_contour_load(path, NULL, &a, &err), 0);
	assert_eq(gsc_contour_load_memory(text, sizeof text - 1, "mem", NULL, &b, &err), 0);
	require(a && b);
	assert_eq(b->n, a->n);
	for (size_t i = 0; i < a->n && i < b->n; i++)
		check(a->p[i].x == b->p[i].x && a->p[i].y == b->p[i].y);
	gsc_contour_free(a);
	gsc_contour_free(b);
	unlink(path);
	/* A plain PBM: a 4 x 3 block in an 8 x 7 image. */
	char pbm[512];
	int len = snprintf(pbm, sizeof pbm, "P1\n8 7\n");
	for (int y = 0; y < 7; y++)
		for (int x = 0; x < 8; x++)
			len += snprintf(pbm + len, sizeof pbm - (size_t)len, "%c%s",
					x >= 2 && x < 6 && y >= 2 && y < 5 ? '1' : '0',
					x == 7 ? "\n" : " ");
	snprintf(path, sizeof path, "%s/s.pbm", dir);
	put_file(path, pbm, (size_t)len);
	a = b = NULL;
	assert_eq(gsc_contour_load(path, NULL, &a, &err), 0);
	assert_eq(gsc_contour_load_memory(pbm, (size_t)len, "mem", NULL, &b, &err), 0);
	require(a && b);
	assert_eq(b->n, a->n);
	for (size_t i = 0; i < a->n && i < b->n; i++)
		check(a->p[i].x == b->p[i].x && a->p[i].y == b->p[i].y);
	gsc_contour_free(a);
	gsc_contour_free(b);
	unlink(path);
	rmdir(dir);
	/* Errors name the source. */
	assert_eq(gsc_contour_load_memory("", 0, "upload", NULL, &b, &err), GSC_EEMPTY);
	check(strstr(err.msg, "upload") != NULL);
	assert_eq(gsc_contour_load_memory("GIF89a", 6, "upload", NULL, &b, &err), GSC_EFORMAT);
	check(strstr(err.msg, "upload") != NULL && b == NULL);
	assert_eq(gsc_contour_load_memory("0 0\n1 x\n", 8, "upload", NULL, &b, &err),
		  GSC_EFORMAT);
	check(strstr(err.msg, "upload: neither an image") && strstr(err.msg, "(line 2: "));
}

int
main(void)
{
	test_basics();
	test_resample();
	test_text();
	test_text_hostile();
	test_memory();
	return test_exit();
}
