/* fixture.h: generated shapes for the core tests, rendered and traced like
 * images, with the generator's ground truth kept. */
#ifndef GSC_FIXTURE_H
#define GSC_FIXTURE_H

#include "gsc.h"
#include "test.h"
#include "gsc-shapegen.h"

/* Renders `name` placed by rot (degrees), scale and centre, traces it and
 * labels the traced points with the generator's u.  The polygon goes to
 * *poly if not NULL. */
static struct gsc_contour *
fixture_shape(const char *name, double rot, double scale, double cx, double cy,
	      double noise, struct gsc_contour **poly)
{
	struct gsc_shapegen_opts o;
	struct gsc_contour *pg = NULL, *c = NULL;
	struct gsc_mask *m = NULL;
	struct gsc_err err;
	gsc_shapegen_opts_init(&o);
	o.rotation = rot * M_PI / 180;
	o.scale = scale;
	o.width = o.height = 512;
	o.cx = cx;
	o.cy = cy;
	o.noise = noise;
	if (gsc_shapegen_polygon(name, &o, &pg, &err) ||
	    gsc_shapegen_render(pg, o.width, o.height, &m, &err) ||
	    gsc_contour_trace(m, &c, &err)) {
		fprintf(stderr, "fixture %s: %s\n", name, err.msg);
		exit(1);
	}
	require(gsc_shapegen_label(pg, c) == 0);
	gsc_mask_free(m);
	if (poly)
		*poly = pg;
	else
		gsc_contour_free(pg);
	return c;
}

static struct gsc_desc *
fixture_desc(const struct gsc_contour *c, const struct gsc_desc_opts *o)
{
	struct gsc_desc *d = NULL;
	struct gsc_err err;
	if (gsc_desc_compute(c, o, &d, &err)) {
		fprintf(stderr, "descriptor: %s\n", err.msg);
		exit(1);
	}
	return d;
}

static double
fixture_cost(const struct gsc_desc *a, const struct gsc_desc *b,
	     const struct gsc_match_opts *mo, uint32_t *to)
{
	struct gsc_match_ws *ws = gsc_match_ws_new();
	struct gsc_err err;
	double c = -1;
	require(ws);
	if (gsc_match(ws, a, b, mo, &c, to, NULL, &err)) {
		fprintf(stderr, "match: %s\n", err.msg);
		exit(1);
	}
	gsc_match_ws_free(ws);
	return c;
}

#endif
