/* draw.c: the correspondence picture of gsc-match (two silhouettes side by
 * side, a line per matched pair, as in Fig. 6 of the paper), with cairo. */
#include <cairo-svg.h>
#include <cairo.h>
#include <math.h>
#include <string.h>

#include "cli.h"

struct draw_frame {
	double x0, y0, s, ox, oy; /* screen = (p - (x0, y0)) * s + (ox, oy) */
};

static void
draw_fit(const struct gsc_contour *c, double box, double ox, double oy,
	 struct draw_frame *f)
{
	double xmin = INFINITY, xmax = -INFINITY, ymin = INFINITY, ymax = -INFINITY;
	for (size_t i = 0; i < c->n; i++) {
		xmin = fmin(xmin, c->p[i].x);
		xmax = fmax(xmax, c->p[i].x);
		ymin = fmin(ymin, c->p[i].y);
		ymax = fmax(ymax, c->p[i].y);
	}
	double span = fmax(xmax - xmin, ymax - ymin);
	f->s = span > 0 ? box / span : 1;
	f->x0 = 0.5 * (xmin + xmax);
	f->y0 = 0.5 * (ymin + ymax);
	f->ox = ox + box / 2;
	f->oy = oy + box / 2;
}

static void
draw_xy(const struct draw_frame *f, struct gsc_point p, double *x, double *y)
{
	*x = (p.x - f->x0) * f->s + f->ox;
	*y = (p.y - f->y0) * f->s + f->oy;
}

static void
draw_shape(cairo_t *cr, const struct gsc_contour *c, const struct draw_frame *f)
{
	double x, y;
	cairo_new_path(cr);
	for (size_t i = 0; i < c->n; i++) {
		draw_xy(f, c->p[i], &x, &y);
		if (i == 0)
			cairo_move_to(cr, x, y);
		else
			cairo_line_to(cr, x, y);
	}
	cairo_close_path(cr);
	cairo_set_source_rgb(cr, 0.86, 0.88, 0.92);
	cairo_fill_preserve(cr);
	cairo_set_source_rgb(cr, 0.25, 0.25, 0.3);
	cairo_set_line_width(cr, 1.5);
	cairo_stroke(cr);
}

/* A hue wheel, so that neighbouring matches share a colour and crossings
 * (order violations) stand out. */
static void
draw_hue(double h, double *r, double *g, double *b)
{
	double x = 6 * (h - floor(h));
	int k = (int)x;
	double f = x - k, q = 1 - f;
	double v[6][3] = {{1, f, 0}, {q, 1, 0}, {0, 1, f},
			  {0, q, 1}, {f, 0, 1}, {1, 0, q}};
	*r = 0.85 * v[k % 6][0];
	*g = 0.75 * v[k % 6][1];
	*b = 0.85 * v[k % 6][2];
}

int
cli_draw_match(const char *path, int svg, const struct gsc_contour *ca,
	       const struct gsc_contour *cb, const struct gsc_desc *da,
	       const struct gsc_desc *db, const uint32_t *to, const char *title,
	       struct gsc_err *err)
{
	const double box = 360, gap = 120, margin = 30, top = 40;
	double W = 2 * box + gap + 2 * margin, H = box + top + margin;
	cairo_surface_t *sf = svg ? cairo_svg_surface_create(path, W, H)
				  : cairo_image_surface_create(CAIRO_FORMAT_RGB24,
							       (int)W, (int)H);
	if (cairo_surface_status(sf) != CAIRO_STATUS_SUCCESS) {
		int rc = gsc_err_set(err, GSC_EIO, "%s: cannot create: %s", path,
				     cairo_status_to_string(cairo_surface_status(sf)));
		cairo_surface_destroy(sf);
		return rc;
	}
	cairo_t *cr = cairo_create(sf);
	cairo_set_source_rgb(cr, 1, 1, 1);
	cairo_paint(cr);
	struct draw_frame fa, fb;
	draw_fit(ca, box, margin, top, &fa);
	draw_fit(cb, box, margin + box + gap, top, &fb);
	draw_shape(cr, ca, &fa);
	draw_shape(cr, cb, &fb);
	cairo_set_line_width(cr, 0.8);
	for (size_t i = 0; i < da->n; i++) {
		double x1, y1, x2, y2, r, g, b;
		draw_xy(&fa, da->p[i], &x1, &y1);
		draw_xy(&fb, db->p[to[i]], &x2, &y2);
		draw_hue((double)i / (double)da->n, &r, &g, &b);
		cairo_set_source_rgba(cr, r, g, b, 0.8);
		cairo_move_to(cr, x1, y1);
		cairo_line_to(cr, x2, y2);
		cairo_stroke(cr);
		cairo_arc(cr, x1, y1, 2, 0, 2 * M_PI);
		cairo_fill(cr);
		cairo_arc(cr, x2, y2, 2, 0, 2 * M_PI);
		cairo_fill(cr);
	}
	if (title) {
		cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
		cairo_select_font_face(cr, "sans-serif", CAIRO_FONT_SLANT_NORMAL,
				       CAIRO_FONT_WEIGHT_NORMAL);
		cairo_set_font_size(cr, 14);
		cairo_move_to(cr, margin, 24);
		cairo_show_text(cr, title);
	}
	cairo_destroy(cr);
	cairo_surface_flush(sf);
	cairo_status_t st = CAIRO_STATUS_SUCCESS;
	if (!svg)
		st = cairo_surface_write_to_png(sf, path);
	cairo_surface_finish(sf);
	if (st == CAIRO_STATUS_SUCCESS)
		st = cairo_surface_status(sf);
	cairo_surface_destroy(sf);
	if (st != CAIRO_STATUS_SUCCESS)
		return gsc_err_set(err, GSC_EIO, "%s: cannot write: %s", path,
				   cairo_status_to_string(st));
	return 0;
}
