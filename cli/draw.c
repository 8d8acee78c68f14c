/* draw.c: the correspondence picture of gsc-match (two silhouettes side by
 * side, a line per matched pair, as in Fig. 6 of the paper), with cairo. */
#include <cairo-svg.h>
#include <cairo.h>
#include <math.h>
#include <stdlib.h>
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

/* The rotation about its centroid that best aligns B's matched points with
 * A's (least squares, 2D Procrustes), so that the picture shows the two
 * shapes in the same pose whatever their rotation in the images. */
static double
draw_align(const struct gsc_desc *da, const struct gsc_desc *db,
	   const uint32_t *to, struct gsc_point *cb)
{
	double ax = 0, ay = 0, bx = 0, by = 0, re = 0, im = 0;
	size_t n = da->n;
	size_t m = 0;
	for (size_t i = 0; i < n; i++)
		m += to[i] != GSC_MATCH_NONE;
	for (size_t i = 0; i < n; i++) {
		if (to[i] == GSC_MATCH_NONE)
			continue;
		ax += da->p[i].x / (double)m;
		ay += da->p[i].y / (double)m;
		bx += db->p[to[i]].x / (double)m;
		by += db->p[to[i]].y / (double)m;
	}
	for (size_t i = 0; i < n; i++) {
		if (to[i] == GSC_MATCH_NONE)
			continue;
		double px = da->p[i].x - ax, py = da->p[i].y - ay;
		double qx = db->p[to[i]].x - bx, qy = db->p[to[i]].y - by;
		/* sum of conj(q) p */
		re += qx * px + qy * py;
		im += qx * py - qy * px;
	}
	cb->x = bx;
	cb->y = by;
	return atan2(im, re);
}

static struct gsc_point
draw_rot(struct gsc_point p, struct gsc_point c, double a)
{
	double x = p.x - c.x, y = p.y - c.y;
	return (struct gsc_point){c.x + x * cos(a) - y * sin(a),
				  c.y + x * sin(a) + y * cos(a)};
}

/* cairo's stream writer onto a cli_out file. */
static cairo_status_t
draw_write(void *closure, const unsigned char *data, unsigned int len)
{
	return fwrite(data, 1, len, closure) == len ? CAIRO_STATUS_SUCCESS
						    : CAIRO_STATUS_WRITE_ERROR;
}

/* Writes an image surface to path as a PNG, atomically (cli_out). */
static int
draw_png(cairo_surface_t *sf, const char *path, struct gsc_err *err)
{
	struct cli_out *o;
	FILE *f;
	int rc = cli_out_open(path, &o, &f, err);
	if (rc)
		return rc;
	cairo_status_t st = cairo_surface_write_to_png_stream(sf, draw_write, f);
	if (st != CAIRO_STATUS_SUCCESS) {
		cli_out_abort(o);
		return gsc_err_set(err, GSC_EIO, "%s: cannot write: %s", path,
				   cairo_status_to_string(st));
	}
	return cli_out_commit(o, err);
}

int
cli_draw_match(const char *path, int svg, const struct gsc_contour *ca,
	       const struct gsc_contour *cb, const struct gsc_desc *da,
	       const struct gsc_desc *db, const uint32_t *to, const char *title,
	       struct gsc_err *err)
{
	const double box = 360, gap = 120, margin = 30, top = 40;
	double W = 2 * box + gap + 2 * margin, H = box + top + margin;
	struct cli_out *out = NULL;
	FILE *f = NULL;
	if (svg) {
		int rc = cli_out_open(path, &out, &f, err);
		if (rc)
			return rc;
	}
	cairo_surface_t *sf = svg ? cairo_svg_surface_create_for_stream(draw_write, f, W, H)
				  : cairo_image_surface_create(CAIRO_FORMAT_RGB24,
							       (int)W, (int)H);
	if (cairo_surface_status(sf) != CAIRO_STATUS_SUCCESS) {
		int rc = gsc_err_set(err, GSC_EIO, "%s: cannot create: %s", path,
				     cairo_status_to_string(cairo_surface_status(sf)));
		cairo_surface_destroy(sf);
		cli_out_abort(out);
		return rc;
	}
	cairo_t *cr = cairo_create(sf);
	cairo_set_source_rgb(cr, 1, 1, 1);
	cairo_paint(cr);
	struct draw_frame fa, fb;
	struct gsc_point cen;
	double rot = draw_align(da, db, to, &cen);
	struct gsc_contour *rb = gsc_contour_copy(cb);
	if (!rb) {
		cairo_destroy(cr);
		cairo_surface_destroy(sf);
		cli_out_abort(out);
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	}
	for (size_t i = 0; i < rb->n; i++)
		rb->p[i] = draw_rot(cb->p[i], cen, rot);
	draw_fit(ca, box, margin, top, &fa);
	draw_fit(rb, box, margin + box + gap, top, &fb);
	draw_shape(cr, ca, &fa);
	draw_shape(cr, rb, &fb);
	gsc_contour_free(rb);
	cairo_set_line_width(cr, 0.8);
	for (size_t i = 0; i < da->n; i++) {
		double x1, y1, x2, y2, r, g, b;
		if (to[i] == GSC_MATCH_NONE)
			continue;
		draw_xy(&fa, da->p[i], &x1, &y1);
		draw_xy(&fb, draw_rot(db->p[to[i]], cen, rot), &x2, &y2);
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
	if (!svg) {
		int rc = draw_png(sf, path, err);
		cairo_surface_destroy(sf);
		return rc;
	}
	cairo_surface_finish(sf);
	cairo_status_t st = cairo_surface_status(sf);
	cairo_surface_destroy(sf);
	if (st != CAIRO_STATUS_SUCCESS) {
		cli_out_abort(out);
		return gsc_err_set(err, GSC_EIO, "%s: cannot write: %s", path,
				   cairo_status_to_string(st));
	}
	return cli_out_commit(out, err);
}

/* Fits contour c into a box x0, y0, side s (with a margin) and fills it. */
static void
draw_in_box(cairo_t *cr, const struct gsc_contour *c, double x0, double y0,
	    double s)
{
	struct draw_frame f;
	draw_fit(c, 0.84 * s, x0 + 0.08 * s, y0 + 0.08 * s, &f);
	double x, y;
	cairo_new_path(cr);
	for (size_t i = 0; i < c->n; i++) {
		draw_xy(&f, c->p[i], &x, &y);
		if (i == 0)
			cairo_move_to(cr, x, y);
		else
			cairo_line_to(cr, x, y);
	}
	cairo_close_path(cr);
	cairo_set_source_rgb(cr, 0.15, 0.15, 0.2);
	cairo_fill(cr);
}

/* Centred text, shortened with an ellipsis to fit width w. */
static void
draw_caption(cairo_t *cr, const char *s, double cx, double y, double w)
{
	char buf[256];
	cairo_text_extents_t te;
	snprintf(buf, sizeof buf, "%s", s);
	cairo_text_extents(cr, buf, &te);
	size_t len = strlen(buf);
	while (te.width > w && len > 4) {
		len--;
		memcpy(buf + len - 3, "...", 4);
		cairo_text_extents(cr, buf, &te);
	}
	cairo_move_to(cr, cx - te.width / 2 - te.x_bearing, y);
	cairo_show_text(cr, buf);
}

static int
draw_finish(cairo_surface_t *sf, cairo_t *cr, const char *path,
	    struct gsc_err *err)
{
	cairo_destroy(cr);
	int rc = draw_png(sf, path, err);
	cairo_surface_destroy(sf);
	return rc;
}

int
cli_draw_sheet(const char *path, struct gsc_contour *const *c, size_t n,
	       char *const *top, char *const *bottom, struct gsc_err *err)
{
	const double cell = 150, cap = 36;
	double W = cell * (double)n + 20 * (n > 1), H = cell + 2 * cap;
	cairo_surface_t *sf = cairo_image_surface_create(CAIRO_FORMAT_RGB24, (int)W,
							 (int)H);
	cairo_t *cr = cairo_create(sf);
	cairo_set_source_rgb(cr, 1, 1, 1);
	cairo_paint(cr);
	cairo_select_font_face(cr, "sans-serif", CAIRO_FONT_SLANT_NORMAL,
			       CAIRO_FONT_WEIGHT_NORMAL);
	cairo_set_font_size(cr, 12);
	for (size_t i = 0; i < n; i++) {
		/* The query stands apart from its hits. */
		double x0 = cell * (double)i + (i ? 20 : 0);
		if (i == 0) {
			cairo_set_source_rgb(cr, 0.93, 0.95, 1.0);
			cairo_rectangle(cr, 0, 0, cell, H);
			cairo_fill(cr);
		}
		if (c[i])
			draw_in_box(cr, c[i], x0, cap, cell);
		cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
		if (top && top[i])
			draw_caption(cr, top[i], x0 + cell / 2, 22, cell - 8);
		if (bottom && bottom[i])
			draw_caption(cr, bottom[i], x0 + cell / 2, cap + cell + 20, cell - 8);
	}
	return draw_finish(sf, cr, path, err);
}

static int
draw_cmp_double(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;
	return (x > y) - (x < y);
}

int
cli_draw_matrix(const char *path, const double *D, size_t n, const size_t *perm,
		char *const *label, struct gsc_err *err)
{
	const double margin = 110, side = n > 600 ? (double)n : 600;
	const double px = side / (double)n;
	double W = side + margin + 20, H = side + margin + 20;
	/* Grey levels from the 2nd to the 98th percentile of the finite
	 * off-diagonal costs, so that one outlier does not wash out the
	 * picture. */
	size_t m = 0;
	double *v = malloc((n ? n * n : 1) * sizeof *v);
	if (!v)
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	for (size_t i = 0; i < n; i++)
		for (size_t j = 0; j < n; j++)
			if (i != j && isfinite(D[i * n + j]))
				v[m++] = D[i * n + j];
	double lo = 0, hi = 1;
	if (m) {
		qsort(v, m, sizeof *v, draw_cmp_double);
		lo = v[(size_t)(0.02 * (double)(m - 1))];
		hi = v[(size_t)(0.98 * (double)(m - 1))];
		if (!(hi > lo))
			hi = lo + 1;
	}
	free(v);
	cairo_surface_t *sf = cairo_image_surface_create(CAIRO_FORMAT_RGB24, (int)W,
							 (int)H);
	cairo_t *cr = cairo_create(sf);
	cairo_set_source_rgb(cr, 1, 1, 1);
	cairo_paint(cr);
	for (size_t a = 0; a < n; a++)
		for (size_t b = 0; b < n; b++) {
			double d = D[perm[a] * n + perm[b]], g;
			g = perm[a] == perm[b] ? 0 : !isfinite(d) ? 1 : (d - lo) / (hi - lo);
			g = g < 0 ? 0 : g > 1 ? 1 : g;
			cairo_set_source_rgb(cr, g, g, g);
			cairo_rectangle(cr, margin + (double)b * px, margin + (double)a * px,
					px + 0.5, px + 0.5);
			cairo_fill(cr);
		}
	/* Class boundaries and names. */
	cairo_select_font_face(cr, "sans-serif", CAIRO_FONT_SLANT_NORMAL,
			       CAIRO_FONT_WEIGHT_NORMAL);
	cairo_set_font_size(cr, 11);
	size_t start = 0;
	for (size_t a = 1; a <= n; a++) {
		const char *la = label[perm[a - 1]];
		const char *lb = a < n ? label[perm[a]] : NULL;
		int same = a < n && ((!la && !lb) || (la && lb && !strcmp(la, lb)));
		if (same)
			continue;
		double pos = margin + (double)a * px;
		if (a < n) {
			cairo_set_source_rgb(cr, 0.85, 0.1, 0.1);
			cairo_set_line_width(cr, 1);
			cairo_move_to(cr, margin, pos);
			cairo_line_to(cr, margin + side, pos);
			cairo_move_to(cr, pos, margin);
			cairo_line_to(cr, pos, margin + side);
			cairo_stroke(cr);
		}
		double mid = margin + 0.5 * (double)(start + a) * px;
		cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
		const char *name = la ? la : "(none)";
		cairo_text_extents_t te;
		cairo_text_extents(cr, name, &te);
		cairo_move_to(cr, margin - te.width - 6, mid + te.height / 2);
		cairo_show_text(cr, name);
		cairo_save(cr);
		cairo_move_to(cr, mid + te.height / 2, margin - 6);
		cairo_rotate(cr, -M_PI / 2);
		cairo_show_text(cr, name);
		cairo_restore(cr);
		start = a;
	}
	return draw_finish(sf, cr, path, err);
}

int
cli_write_mask_png(const char *path, const struct gsc_mask *m,
		   struct gsc_err *err)
{
	cairo_surface_t *sf = cairo_image_surface_create(CAIRO_FORMAT_A8, (int)m->w,
							 (int)m->h);
	if (cairo_surface_status(sf) != CAIRO_STATUS_SUCCESS) {
		cairo_surface_destroy(sf);
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	}
	cairo_surface_flush(sf);
	unsigned char *data = cairo_image_surface_get_data(sf);
	size_t stride = (size_t)cairo_image_surface_get_stride(sf);
	for (size_t y = 0; y < m->h; y++)
		for (size_t x = 0; x < m->w; x++)
			data[y * stride + x] = m->px[y * m->w + x] ? 255 : 0;
	cairo_surface_mark_dirty(sf);
	int rc = draw_png(sf, path, err);
	cairo_surface_destroy(sf);
	return rc;
}
