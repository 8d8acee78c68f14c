/* contour.c: closed-polygon basics (allocation, perimeter, area), arc-length
 * resampling and the plain-text contour format. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "gsc-io.h"
#include "image-priv.h"

struct gsc_contour *
gsc_contour_new(size_t n)
{
	struct gsc_contour *c = calloc(1, sizeof *c);
	if (!c)
		return NULL;
	c->n = n;
	c->p = calloc(n ? n : 1, sizeof *c->p);
	if (!c->p) {
		free(c);
		return NULL;
	}
	return c;
}

void
gsc_contour_free(struct gsc_contour *c)
{
	if (!c)
		return;
	free(c->p);
	free(c->u);
	free(c);
}

struct gsc_contour *
gsc_contour_copy(const struct gsc_contour *c)
{
	struct gsc_contour *d = gsc_contour_new(c->n);
	if (!d)
		return NULL;
	memcpy(d->p, c->p, c->n * sizeof *c->p);
	if (c->u) {
		d->u = malloc((c->n ? c->n : 1) * sizeof *d->u);
		if (!d->u) {
			gsc_contour_free(d);
			return NULL;
		}
		memcpy(d->u, c->u, c->n * sizeof *c->u);
	}
	return d;
}

double
gsc_contour_perimeter(const struct gsc_contour *c)
{
	double L = 0;
	for (size_t i = 0; i < c->n; i++) {
		const struct gsc_point *a = &c->p[i], *b = &c->p[(i + 1) % c->n];
		L += hypot(b->x - a->x, b->y - a->y);
	}
	return L;
}

double
gsc_contour_area(const struct gsc_contour *c)
{
	double s = 0;
	for (size_t i = 0; i < c->n; i++) {
		const struct gsc_point *a = &c->p[i], *b = &c->p[(i + 1) % c->n];
		s += a->x * b->y - b->x * a->y;
	}
	return 0.5 * s;
}

void
gsc_contour_reverse(struct gsc_contour *c)
{
	for (size_t i = 0, j = c->n ? c->n - 1 : 0; i < j; i++, j--) {
		struct gsc_point t = c->p[i];
		c->p[i] = c->p[j];
		c->p[j] = t;
		if (c->u) {
			double tu = c->u[i];
			c->u[i] = c->u[j];
			c->u[j] = tu;
		}
	}
}

/* Interpolates a cyclic parameter in [0,1): the short way round. */
static double
contour_lerp_u(double u0, double u1, double f)
{
	double d = u1 - u0;
	if (d > 0.5)
		d -= 1;
	else if (d < -0.5)
		d += 1;
	double u = u0 + f * d;
	u -= floor(u);
	return u;
}

int
gsc_contour_resample(const struct gsc_contour *c, size_t n,
		     struct gsc_contour **out, struct gsc_err *err)
{
	*out = NULL;
	if (n < 3)
		return gsc_err_set(err, GSC_ERANGE,
				   "cannot resample to %zu points (need >= 3)", n);
	if (c->n < 3)
		return gsc_err_set(err, GSC_ESMALL,
				   "contour has %zu points (need >= 3)", c->n);
	double L = gsc_contour_perimeter(c);
	if (!(L > 0) || !isfinite(L))
		return gsc_err_set(err, GSC_ESMALL, "contour has zero perimeter");
	struct gsc_contour *r = gsc_contour_new(n);
	if (!r)
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	if (c->u && !(r->u = malloc(n * sizeof *r->u))) {
		gsc_contour_free(r);
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	}
	/* Walk the edges once; target k sits at arc length k L / n. */
	double h = L / (double)n, acc = 0;
	size_t k = 0;
	for (size_t i = 0; i < c->n && k < n; i++) {
		const struct gsc_point *a = &c->p[i], *b = &c->p[(i + 1) % c->n];
		double len = hypot(b->x - a->x, b->y - a->y);
		while (k < n && (double)k * h <= acc + len) {
			double f = len > 0 ? ((double)k * h - acc) / len : 0;
			if (f > 1)
				f = 1;
			r->p[k].x = a->x + f * (b->x - a->x);
			r->p[k].y = a->y + f * (b->y - a->y);
			if (r->u)
				r->u[k] = contour_lerp_u(c->u[i],
							 c->u[(i + 1) % c->n], f);
			k++;
		}
		acc += len;
	}
	/* Rounding can leave the last target a hair past the end. */
	for (; k < n; k++) {
		r->p[k] = c->p[0];
		if (r->u)
			r->u[k] = c->u[0];
	}
	*out = r;
	return 0;
}

void
gsc_load_opts_init(struct gsc_load_opts *o)
{
	memset(o, 0, sizeof *o);
	o->max_pixels = GSC_MAX_PIXELS_DEFAULT;
	o->max_lines = GSC_TEXT_MAX_LINES_DEFAULT;
	o->binarise = GSC_BINARISE_BORDER;
}

/* A coordinate: a finite number within +-GSC_COORD_MAX (underflow reads
 * as the tiny number it is).  Returns 0 or -1; *end after it. */
static int
contour_coord(const char *s, char **end, double *v)
{
	errno = 0;
	*v = strtod(s, end);
	if (*end == s)
		return -1;
	if (errno == ERANGE && fabs(*v) < 1)
		errno = 0;
	return errno || !(fabs(*v) <= GSC_COORD_MAX) ? -2 : 0;
}

int
contour_parse_text(FILE *f, const char *path, const struct gsc_load_opts *o,
		   struct gsc_contour **out, struct gsc_err *err)
{
	struct gsc_load_opts defaults;
	int rc = 0;
	size_t n = 0, cap = 0, lineno = 0;
	struct gsc_point *p = NULL;
	char line[GSC_TEXT_LINE_MAX + 1];
	long len;
	*out = NULL;
	if (!o) {
		gsc_load_opts_init(&defaults);
		o = &defaults;
	}
	while ((len = gsc_read_line(f, line, sizeof line)) != -1) {
		lineno++;
		if (len == -2 || len == -3) {
			rc = gsc_err_set(err, GSC_EFORMAT,
					 len == -2 ? "%s:%zu: line longer than %d bytes"
						   : "%s:%zu: a NUL byte: binary data, not a text contour",
					 path, lineno, GSC_TEXT_LINE_MAX);
			goto out;
		}
		if (lineno > o->max_lines) {
			rc = gsc_err_set(err, GSC_ERANGE,
					 "%s: more than %zu lines (the limit for a text contour)",
					 path, o->max_lines);
			goto out;
		}
		char *s = line, *end;
		while (*s == ' ' || *s == '\t')
			s++;
		if (*s == '#' || *s == 0)
			continue;
		double x, y;
		int bx = contour_coord(s, &end, &x);
		int by = bx ? bx : contour_coord(end, &end, &y);
		if (bx == -1 || by == -1) {
			rc = gsc_err_set(err, GSC_EFORMAT,
					 "%s:%zu: expected \"x y\"", path, lineno);
			goto out;
		}
		if (bx || by) {
			rc = gsc_err_set(err, GSC_ERANGE,
					 "%s:%zu: coordinate out of range (finite, within +-%.0f)",
					 path, lineno, GSC_COORD_MAX);
			goto out;
		}
		if (n == cap) {
			size_t ncap = cap ? 2 * cap : 256;
			struct gsc_point *np = realloc(p, ncap * sizeof *p);
			if (!np) {
				rc = gsc_err_set(err, GSC_ENOMEM, "out of memory");
				goto out;
			}
			p = np;
			cap = ncap;
		}
		p[n].x = x;
		p[n].y = y;
		n++;
	}
	if (ferror(f)) {
		rc = gsc_err_set(err, GSC_EIO, "%s: read error", path);
		goto out;
	}
	if (n < 3) {
		rc = gsc_err_set(err, n ? GSC_ESMALL : GSC_EFORMAT,
				 "%s: %zu points (a contour needs >= 3)", path, n);
		goto out;
	}
	struct gsc_contour *c = gsc_contour_new(n);
	if (!c) {
		rc = gsc_err_set(err, GSC_ENOMEM, "out of memory");
		goto out;
	}
	memcpy(c->p, p, n * sizeof *p);
	*out = c;
out:
	free(p);
	return rc;
}

int
gsc_contour_load_text(const char *path, const struct gsc_load_opts *o,
		      struct gsc_contour **out, struct gsc_err *err)
{
	FILE *f;
	int rc;
	*out = NULL;
	if ((rc = gsc_input_open(path, &f, err)))
		return rc;
	rc = contour_parse_text(f, path, o, out, err);
	fclose(f);
	return rc;
}
