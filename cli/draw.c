/* draw.c: the pictures of the gsc commands, drawn so that they explain
 * themselves: the correspondence of gsc-match (two silhouettes side by side
 * with a line per matched pair, as in Fig. 6 of the paper, a title with the
 * names and the cost, and a legend), the sheets of a query's hits (Fig. 4)
 * and the dissimilarity matrix (Fig. 5) with its colour scale.
 *
 * The correspondence is laid out once into a list of shapes, lines, marks
 * and texts, then rendered by cairo into a PNG or written as an SVG by the
 * small writer below: cairo's SVG surface would turn every text into glyph
 * paths, and a reader of the SVG wants <text> and one <line> a pair.  Text
 * is measured with cairo's toy font API ("sans-serif"); a text too wide for
 * its place is set smaller, then wrapped, never cut.  Colours are told
 * apart by colour-blind readers: A blue, B orange, the lines along the
 * Okabe-Ito palette, the matrix in viridis. */
#include <cairo.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

struct draw_rgb {
	double r, g, b;
};

static const struct draw_rgb draw_ink = {0.12, 0.12, 0.14}, draw_grey = {0.38, 0.38, 0.42},
			     draw_a = {0.0, 0.447, 0.698},       /* #0072B2 */
	draw_a_fill = {0.84, 0.90, 0.96}, draw_b = {0.902, 0.624, 0.0}, /* #E69F00 */
	draw_b_fill = {0.99, 0.91, 0.78};

static const char draw_font[] = "sans-serif";

/* ---- text */

/* s as text that cairo shows and XML takes: valid UTF-8 without control
 * characters; a byte that is not UTF-8 and a control character become
 * U+FFFD.  malloc'd (free), or NULL when out of memory. */
static char *
draw_clean(const char *str)
{
	const unsigned char *s = (const unsigned char *)(str ? str : "");
	size_t len = strlen((const char *)s);
	char *out = malloc(3 * len + 1), *o = out;
	if (!out)
		return NULL;
	while (*s) {
		size_t n = cli_utf8_len(s);
		if (n == 0 || (n == 1 && (*s < 0x20 || *s == 0x7f))) {
			memcpy(o, "\xef\xbf\xbd", 3);
			o += 3;
			s++;
		} else {
			memcpy(o, s, n);
			o += n;
			s += n;
		}
	}
	*o = 0;
	return out;
}

static void
draw_font_set(cairo_t *cr, double size, int bold)
{
	cairo_select_font_face(cr, draw_font, CAIRO_FONT_SLANT_NORMAL,
			       bold ? CAIRO_FONT_WEIGHT_BOLD : CAIRO_FONT_WEIGHT_NORMAL);
	cairo_set_font_size(cr, size);
}

/* Width of the first len bytes of s in the current font: the advance or
 * the ink, whichever reaches further. */
static double
draw_width(cairo_t *cr, const char *s, size_t len)
{
	char buf[1024];
	cairo_text_extents_t te;
	if (len >= sizeof buf)
		len = sizeof buf - 1;
	memcpy(buf, s, len);
	buf[len] = 0;
	cairo_text_extents(cr, buf, &te);
	return fmax(te.x_advance, te.x_bearing + te.width);
}

/* A text set to fit a width: its font size and its lines. */
struct draw_lines {
	char **line;
	size_t n;
	double size;
};

static void
draw_lines_free(struct draw_lines *l)
{
	for (size_t i = 0; i < l->n; i++)
		free(l->line[i]);
	free(l->line);
	l->line = NULL;
	l->n = 0;
}

static int
draw_lines_push(struct draw_lines *l, const char *s, size_t len)
{
	char **p = realloc(l->line, (l->n + 1) * sizeof *p);
	if (!p)
		return -1;
	l->line = p;
	if (!(p[l->n] = malloc(len + 1)))
		return -1;
	memcpy(p[l->n], s, len);
	p[l->n++][len] = 0;
	return 0;
}

/* The largest font size from size down to minsize (in steps of 0.5) at
 * which s (clean UTF-8) fits width maxw on one line, or minsize. */
static double
draw_fit_size(cairo_t *cr, const char *s, double maxw, double size, double minsize,
	      int bold)
{
	size_t len = strlen(s);
	for (double z = size; z >= minsize - 1e-9; z -= 0.5) {
		draw_font_set(cr, z, bold);
		if (len < 1024 && draw_width(cr, s, len) <= maxw)
			return z;
	}
	return minsize;
}

/* Sets text s (clean UTF-8) into width maxw: at the largest size from size
 * down to minsize at which it fits on one line, else wrapped at minsize,
 * preferably after a space, '/', '_', '-', '.' or ','.  Nothing is cut.
 * 0, or -1 when out of memory (free out with draw_lines_free either way). */
static int
draw_wrap(cairo_t *cr, const char *s, double maxw, double size, double minsize,
	  int bold, struct draw_lines *out)
{
	size_t len = strlen(s);
	out->line = NULL;
	out->n = 0;
	double z = draw_fit_size(cr, s, maxw, size, minsize, bold);
	draw_font_set(cr, z, bold);
	if (len < 1024 && draw_width(cr, s, len) <= maxw) {
		out->size = z;
		return draw_lines_push(out, s, len);
	}
	out->size = minsize;
	draw_font_set(cr, minsize, bold);
	size_t p = 0;
	while (p < len) {
		/* The longest run of whole characters from p that fits (at
		 * least one), then back to the last break inside it. */
		size_t e = p, fit = p;
		while (e < len) {
			size_t k = cli_utf8_len((const unsigned char *)s + e);
			e += k ? k : 1;
			if (e - p >= 1023 || draw_width(cr, s + p, e - p) > maxw)
				break;
			fit = e;
		}
		if (fit == p)
			fit = e;
		/* A space first, then the other breaks; never after a
		 * minus sign. */
		size_t brk = fit;
		for (int pass = 0; fit < len && brk == fit && pass < 2; pass++)
			for (size_t q = fit; q > p + (fit - p) / 3; q--) {
				char c = s[q - 1];
				int minus = c == '-' && (q < 2 || s[q - 2] == ' ') &&
					    s[q] >= '0' && s[q] <= '9';
				if (pass ? strchr("/_-.,", c) && !minus : c == ' ') {
					brk = q;
					break;
				}
			}
		if (draw_lines_push(out, s + p, brk - p))
			return -1;
		p = brk;
		while (p < len && s[p] == ' ')
			p++;
	}
	return 0;
}

/* ---- the display list */

enum draw_kind { DRAW_POLY, DRAW_RECT, DRAW_LINE, DRAW_DOT, DRAW_CROSS, DRAW_TEXT };
enum draw_anchor { DRAW_START, DRAW_MIDDLE, DRAW_END };

struct draw_item {
	enum draw_kind kind;
	double x1, y1, x2, y2; /* LINE: ends; RECT: corner, size; DOT, CROSS,
				* TEXT: the point (TEXT: on the baseline) */
	double r;              /* DOT, CROSS: radius */
	struct draw_rgb fill, stroke;
	double alpha, width;   /* stroke */
	double fill_alpha;
	int filled, stroked, dash, hollow;
	int pair;              /* LINE: one pair of the correspondence, an
				* SVG <line> (others, legend samples, are
				* <path>s); ia, ib its points */
	size_t ia, ib;
	const char *cls;       /* SVG class, or NULL */
	struct gsc_point *pt;  /* POLY, owned */
	size_t npt;
	char *text;            /* TEXT, owned, clean UTF-8 */
	double size;
	int bold;
	enum draw_anchor anchor;
};

struct draw_list {
	struct draw_item *it;
	size_t n, cap;
	double w, h;
	int failed; /* out of memory */
};

static void
draw_list_free(struct draw_list *L)
{
	for (size_t i = 0; i < L->n; i++) {
		free(L->it[i].pt);
		free(L->it[i].text);
	}
	free(L->it);
}

/* A new item, zeroed (with opaque defaults), or NULL after marking L. */
static struct draw_item *
draw_add(struct draw_list *L, enum draw_kind kind)
{
	if (L->failed)
		return NULL;
	if (L->n == L->cap) {
		size_t cap = L->cap ? 2 * L->cap : 256;
		struct draw_item *p = realloc(L->it, cap * sizeof *p);
		if (!p) {
			L->failed = 1;
			return NULL;
		}
		L->it = p;
		L->cap = cap;
	}
	struct draw_item *d = &L->it[L->n++];
	memset(d, 0, sizeof *d);
	d->kind = kind;
	d->alpha = 1;
	d->fill_alpha = 1;
	d->width = 1;
	return d;
}

static void
draw_add_text(struct draw_list *L, double x, double y, const char *s, double size,
	      int bold, struct draw_rgb c, enum draw_anchor a, const char *cls)
{
	struct draw_item *d = draw_add(L, DRAW_TEXT);
	if (!d)
		return;
	d->x1 = x;
	d->y1 = y;
	d->size = size;
	d->bold = bold;
	d->fill = c;
	d->anchor = a;
	d->cls = cls;
	if (!(d->text = strdup(s)))
		L->failed = 1;
}

/* Adds the lines of text s, wrapped into width w from the top y (the first
 * baseline below it); returns the y below the last line. */
static double
draw_add_para(struct draw_list *L, cairo_t *m, double x, double y, double w,
	      const char *s, double size, double minsize, int bold,
	      struct draw_rgb c, enum draw_anchor a, const char *cls)
{
	struct draw_lines l = {0};
	char *t = draw_clean(s);
	if (!t || draw_wrap(m, t, w, size, minsize, bold, &l)) {
		L->failed = 1;
		free(t);
		draw_lines_free(&l);
		return y;
	}
	for (size_t i = 0; i < l.n; i++) {
		draw_add_text(L, x, y + l.size * (0.95 + 1.25 * (double)i), l.line[i], l.size,
			      bold, c, a, cls);
	}
	y += l.size * (0.3 + 1.25 * (double)l.n);
	free(t);
	draw_lines_free(&l);
	return y;
}

static void
draw_cairo_rgb(cairo_t *cr, struct draw_rgb c, double a)
{
	cairo_set_source_rgba(cr, c.r, c.g, c.b, a);
}

/* Renders L with cairo (the PNG). */
static void
draw_list_cairo(const struct draw_list *L, cairo_t *cr)
{
	cairo_set_source_rgb(cr, 1, 1, 1);
	cairo_paint(cr);
	cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
	for (size_t i = 0; i < L->n; i++) {
		const struct draw_item *d = &L->it[i];
		const double dash[] = {4, 3};
		cairo_new_path(cr);
		cairo_set_dash(cr, dash, d->dash ? 2 : 0, 0);
		cairo_set_line_width(cr, d->width);
		switch (d->kind) {
		case DRAW_POLY:
			for (size_t k = 0; k < d->npt; k++)
				(k ? cairo_line_to : cairo_move_to)(cr, d->pt[k].x, d->pt[k].y);
			cairo_close_path(cr);
			break;
		case DRAW_RECT: cairo_rectangle(cr, d->x1, d->y1, d->x2, d->y2); break;
		case DRAW_LINE:
			cairo_move_to(cr, d->x1, d->y1);
			cairo_line_to(cr, d->x2, d->y2);
			break;
		case DRAW_DOT: cairo_arc(cr, d->x1, d->y1, d->r, 0, 2 * M_PI); break;
		case DRAW_CROSS:
			cairo_move_to(cr, d->x1 - d->r, d->y1 - d->r);
			cairo_line_to(cr, d->x1 + d->r, d->y1 + d->r);
			cairo_move_to(cr, d->x1 - d->r, d->y1 + d->r);
			cairo_line_to(cr, d->x1 + d->r, d->y1 - d->r);
			break;
		case DRAW_TEXT: {
			draw_font_set(cr, d->size, d->bold);
			double w = draw_width(cr, d->text, strlen(d->text));
			double x = d->anchor == DRAW_MIDDLE ? d->x1 - w / 2
				   : d->anchor == DRAW_END  ? d->x1 - w
							    : d->x1;
			draw_cairo_rgb(cr, d->fill, 1);
			cairo_move_to(cr, x, d->y1);
			cairo_show_text(cr, d->text);
			continue;
		}
		}
		if (d->filled) {
			draw_cairo_rgb(cr, d->fill, d->fill_alpha);
			if (d->stroked)
				cairo_fill_preserve(cr);
			else
				cairo_fill(cr);
		}
		if (d->stroked) {
			draw_cairo_rgb(cr, d->stroke, d->alpha);
			cairo_stroke(cr);
		}
	}
}

static void
draw_svg_colour(FILE *f, const char *attr, struct draw_rgb c)
{
	fprintf(f, " %s=\"#%02x%02x%02x\"", attr, (int)lround(255 * c.r),
		(int)lround(255 * c.g), (int)lround(255 * c.b));
}

/* s (clean UTF-8) as XML character data or attribute value. */
static void
draw_svg_escape(FILE *f, const char *s)
{
	for (; *s; s++) {
		switch (*s) {
		case '&': fputs("&amp;", f); break;
		case '<': fputs("&lt;", f); break;
		case '>': fputs("&gt;", f); break;
		case '"': fputs("&quot;", f); break;
		case '\'': fputs("&apos;", f); break;
		default: fputc(*s, f);
		}
	}
}

static void
draw_svg_paint(FILE *f, const struct draw_item *d)
{
	if (d->filled) {
		draw_svg_colour(f, "fill", d->fill);
		if (d->fill_alpha < 1)
			fprintf(f, " fill-opacity=\"%.3g\"", d->fill_alpha);
	} else
		fputs(" fill=\"none\"", f);
	if (d->stroked) {
		draw_svg_colour(f, "stroke", d->stroke);
		fprintf(f, " stroke-width=\"%.3g\"", d->width);
		if (d->alpha < 1)
			fprintf(f, " stroke-opacity=\"%.3g\"", d->alpha);
		if (d->dash)
			fputs(" stroke-dasharray=\"4 3\"", f);
	}
	if (d->cls)
		fprintf(f, " class=\"%s\"", d->cls);
}

/* Writes L as a standalone SVG 1.1 document: the same items, texts as
 * <text>, each pair of the correspondence as one <line>. */
static void
draw_list_svg(const struct draw_list *L, FILE *f, const char *title)
{
	fprintf(f, "<?xml version=\"1.0\" encoding=\"UTF-8\" standalone=\"yes\"?>\n"
		   "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" "
		   "width=\"%.0f\" height=\"%.0f\" viewBox=\"0 0 %.0f %.0f\" "
		   "font-family=\"%s\" stroke-linejoin=\"round\">\n",
		L->w, L->h, L->w, L->h, draw_font);
	if (title) {
		fputs("<title>", f);
		draw_svg_escape(f, title);
		fputs("</title>\n", f);
	}
	fputs("<rect width=\"100%\" height=\"100%\" fill=\"#ffffff\"/>\n", f);
	for (size_t i = 0; i < L->n; i++) {
		const struct draw_item *d = &L->it[i];
		switch (d->kind) {
		case DRAW_POLY:
			fputs("<path d=\"", f);
			for (size_t k = 0; k < d->npt; k++)
				fprintf(f, "%s%.2f %.2f", k ? " L" : "M", d->pt[k].x, d->pt[k].y);
			fputs(" Z\"", f);
			break;
		case DRAW_RECT:
			fprintf(f, "<rect x=\"%.2f\" y=\"%.2f\" width=\"%.2f\" height=\"%.2f\"",
				d->x1, d->y1, d->x2, d->y2);
			break;
		case DRAW_LINE:
			if (d->pair)
				fprintf(f, "<line x1=\"%.2f\" y1=\"%.2f\" x2=\"%.2f\" y2=\"%.2f\" "
					   "data-a=\"%zu\" data-b=\"%zu\"",
					d->x1, d->y1, d->x2, d->y2, d->ia, d->ib);
			else
				fprintf(f, "<path d=\"M%.2f %.2f L%.2f %.2f\"", d->x1, d->y1, d->x2,
					d->y2);
			break;
		case DRAW_DOT:
			fprintf(f, "<circle cx=\"%.2f\" cy=\"%.2f\" r=\"%.2f\"", d->x1, d->y1, d->r);
			break;
		case DRAW_CROSS:
			fprintf(f, "<path d=\"M%.2f %.2f L%.2f %.2f M%.2f %.2f L%.2f %.2f\"",
				d->x1 - d->r, d->y1 - d->r, d->x1 + d->r, d->y1 + d->r,
				d->x1 - d->r, d->y1 + d->r, d->x1 + d->r, d->y1 - d->r);
			break;
		case DRAW_TEXT:
			fprintf(f, "<text x=\"%.2f\" y=\"%.2f\" font-size=\"%.3g\"%s", d->x1, d->y1,
				d->size, d->bold ? " font-weight=\"bold\"" : "");
			if (d->anchor != DRAW_START)
				fprintf(f, " text-anchor=\"%s\"",
					d->anchor == DRAW_MIDDLE ? "middle" : "end");
			draw_svg_colour(f, "fill", d->fill);
			if (d->cls)
				fprintf(f, " class=\"%s\"", d->cls);
			fputc('>', f);
			draw_svg_escape(f, d->text);
			fputs("</text>\n", f);
			continue;
		}
		draw_svg_paint(f, d);
		fputs("/>\n", f);
	}
	fputs("</svg>\n", f);
}

/* ---- output */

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

/* A white RGB image surface of w x h and its context, or GSC_ENOMEM /
 * GSC_ERANGE (cairo's 32767-pixel sides) naming path. */
static int
draw_canvas(const char *path, double w, double h, cairo_surface_t **sf, cairo_t **cr,
	    struct gsc_err *err)
{
	*sf = NULL;
	*cr = NULL;
	if (!(w >= 1 && h >= 1 && w <= 32767 && h <= 32767))
		return gsc_err_set(err, GSC_ERANGE,
				   "%s: a picture of %.0f x %.0f pixels is too large to draw",
				   path, w, h);
	*sf = cairo_image_surface_create(CAIRO_FORMAT_RGB24, (int)ceil(w), (int)ceil(h));
	*cr = cairo_create(*sf);
	if (cairo_status(*cr) != CAIRO_STATUS_SUCCESS) {
		cairo_destroy(*cr);
		cairo_surface_destroy(*sf);
		*sf = NULL;
		*cr = NULL;
		return gsc_err_set(err, GSC_ENOMEM, "%s: out of memory for the picture", path);
	}
	cairo_set_source_rgb(*cr, 1, 1, 1);
	cairo_paint(*cr);
	return 0;
}

/* Writes the canvas (a cairo error while drawing, such as running out of
 * memory, is reported rather than written) and frees it. */
static int
draw_finish(cairo_surface_t *sf, cairo_t *cr, const char *path, struct gsc_err *err)
{
	cairo_status_t st = cairo_status(cr);
	cairo_destroy(cr);
	int rc = st == CAIRO_STATUS_SUCCESS
			 ? draw_png(sf, path, err)
			 : gsc_err_set(err, GSC_ENOMEM, "%s: cannot draw: %s", path,
				       cairo_status_to_string(st));
	cairo_surface_destroy(sf);
	return rc;
}

/* A context on a 1-pixel surface, to measure text with. */
static cairo_t *
draw_measurer(void)
{
	cairo_surface_t *sf = cairo_image_surface_create(CAIRO_FORMAT_A8, 1, 1);
	cairo_t *cr = cairo_create(sf);
	cairo_surface_destroy(sf);
	return cr;
}

/* ---- geometry */

struct draw_frame {
	double x0, y0, s, ox, oy; /* screen = (p - (x0, y0)) * s + (ox, oy) */
};

/* The frame that fits contour c, centred, into the box at (ox, oy) of
 * side box. */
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
	f->x0 = c->n ? 0.5 * (xmin + xmax) : 0;
	f->y0 = c->n ? 0.5 * (ymin + ymax) : 0;
	f->ox = ox + box / 2;
	f->oy = oy + box / 2;
}

static void
draw_xy(const struct draw_frame *f, struct gsc_point p, double *x, double *y)
{
	*x = (p.x - f->x0) * f->s + f->ox;
	*y = (p.y - f->y0) * f->s + f->oy;
}

/* The rotation about its centroid that best aligns B's matched points with
 * A's (least squares, 2D Procrustes), so that the picture shows the two
 * shapes in the same pose whatever their rotation in the images.  Points
 * without a partner or occluded (occ, may be NULL) do not count. */
static double
draw_align(const struct gsc_point *pa, size_t n, const struct gsc_point *pb,
	   const uint32_t *to, const uint8_t *occ, struct gsc_point *cb)
{
	double ax = 0, ay = 0, bx = 0, by = 0, re = 0, im = 0;
	size_t m = 0;
#define DRAW_USED(i) (to[i] != GSC_MATCH_NONE && !(occ && occ[i]))
	for (size_t i = 0; i < n; i++)
		m += DRAW_USED(i);
	for (size_t i = 0; i < n; i++) {
		if (!DRAW_USED(i))
			continue;
		ax += pa[i].x / (double)m;
		ay += pa[i].y / (double)m;
		bx += pb[to[i]].x / (double)m;
		by += pb[to[i]].y / (double)m;
	}
	for (size_t i = 0; i < n; i++) {
		if (!DRAW_USED(i))
			continue;
		double px = pa[i].x - ax, py = pa[i].y - ay;
		double qx = pb[to[i]].x - bx, qy = pb[to[i]].y - by;
		/* sum of conj(q) p */
		re += qx * px + qy * py;
		im += qx * py - qy * px;
	}
#undef DRAW_USED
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

/* The colour of the t-th point along A (t in [0, 1), cyclic): the
 * Okabe-Ito colours (without the yellow, too pale on white) in turn, so
 * that neighbouring pairs share a colour and crossings stand out. */
static struct draw_rgb
draw_along(double t)
{
	static const struct draw_rgb pal[] = {
		{0.000, 0.447, 0.698}, {0.337, 0.706, 0.914}, {0.000, 0.620, 0.451},
		{0.902, 0.624, 0.000}, {0.835, 0.369, 0.000}, {0.800, 0.475, 0.655},
	};
	const size_t np = sizeof pal / sizeof pal[0];
	double x = (t - floor(t)) * (double)np;
	size_t k = (size_t)x % np, k1 = (k + 1) % np;
	double f = x - floor(x);
	return (struct draw_rgb){pal[k].r + f * (pal[k1].r - pal[k].r),
				 pal[k].g + f * (pal[k1].g - pal[k].g),
				 pal[k].b + f * (pal[k1].b - pal[k].b)};
}

/* ---- the correspondence */

void
cli_match_picture_init(struct cli_match_picture *p)
{
	memset(p, 0, sizeof *p);
	p->cost = NAN;
}

static void
draw_add_shape(struct draw_list *L, const struct gsc_contour *c, const struct draw_frame *f,
	       const struct gsc_point *cen, double rot, struct draw_rgb fill,
	       struct draw_rgb stroke, const char *cls)
{
	struct draw_item *d = draw_add(L, DRAW_POLY);
	if (!d)
		return;
	if (!(d->pt = malloc((c->n ? c->n : 1) * sizeof *d->pt))) {
		L->failed = 1;
		return;
	}
	d->npt = c->n;
	for (size_t i = 0; i < c->n; i++) {
		struct gsc_point p = cen ? draw_rot(c->p[i], *cen, rot) : c->p[i];
		draw_xy(f, p, &d->pt[i].x, &d->pt[i].y);
	}
	d->filled = d->stroked = 1;
	d->fill = fill;
	/* Over the lines, and dimming them: a line is seen where it leaves
	 * its point, in the gap and where it arrives. */
	d->fill_alpha = 0.82;
	d->stroke = stroke;
	d->width = 1.6;
	d->cls = cls;
}

static void
draw_add_line(struct draw_list *L, double x1, double y1, double x2, double y2,
	      struct draw_rgb c, double alpha, double width, int dash, const char *cls)
{
	struct draw_item *d = draw_add(L, DRAW_LINE);
	if (!d)
		return;
	d->x1 = x1;
	d->y1 = y1;
	d->x2 = x2;
	d->y2 = y2;
	d->stroked = 1;
	d->stroke = c;
	d->alpha = alpha;
	d->width = width;
	d->dash = dash;
	d->cls = cls;
}

static void
draw_add_dot(struct draw_list *L, double x, double y, double r, struct draw_rgb c,
	     int hollow, const char *cls)
{
	struct draw_item *d = draw_add(L, DRAW_DOT);
	if (!d)
		return;
	d->x1 = x;
	d->y1 = y;
	d->r = r;
	if (hollow) {
		d->filled = 1;
		d->fill = (struct draw_rgb){1, 1, 1};
		d->stroked = 1;
		d->stroke = c;
		d->width = 1.3;
	} else {
		d->filled = 1;
		d->fill = c;
	}
	d->cls = cls;
}

static void
draw_add_cross(struct draw_list *L, double x, double y, double r, struct draw_rgb c,
	       const char *cls)
{
	struct draw_item *d = draw_add(L, DRAW_CROSS);
	if (!d)
		return;
	d->x1 = x;
	d->y1 = y;
	d->r = r;
	d->stroked = 1;
	d->stroke = c;
	d->width = 1.8;
	d->cls = cls;
}

static void
draw_add_rect(struct draw_list *L, double x, double y, double w, double h,
	      struct draw_rgb fill, const struct draw_rgb *stroke, const char *cls)
{
	struct draw_item *d = draw_add(L, DRAW_RECT);
	if (!d)
		return;
	d->x1 = x;
	d->y1 = y;
	d->x2 = w;
	d->y2 = h;
	d->filled = 1;
	d->fill = fill;
	if (stroke) {
		d->stroked = 1;
		d->stroke = *stroke;
		d->width = 1.4;
	}
	d->cls = cls;
}

/* One legend entry: its sample is drawn by the caller in the 30 x 14 box
 * at (x, y); returns the x after its text. */
static double
draw_legend_text(struct draw_list *L, cairo_t *m, double x, double y, const char *s)
{
	const double size = 12;
	draw_font_set(m, size, 0);
	draw_add_text(L, x + 36, y + 11, s, size, 0, draw_ink, DRAW_START, "legend");
	return x + 36 + draw_width(m, s, strlen(s)) + 22;
}

/* Lays out the correspondence picture into L: the title and its second
 * line, the two panels, the pairs, the captions naming A and B under their
 * panels, and the legend. */
static void
draw_match_layout(struct draw_list *L, cairo_t *m, const struct gsc_contour *ca,
		  const struct gsc_contour *cb, const struct gsc_desc *da,
		  const struct gsc_desc *db, const uint32_t *to,
		  const struct cli_match_picture *p, char **title_out)
{
	const double box = 360, gap = 150, margin = 24, pad = 18;
	const double W = 2 * margin + 2 * box + gap, tw = W - 2 * margin;
	const char *na = p->name_a ? p->name_a : "A", *nb = p->name_b ? p->name_b : "B";
	const uint8_t *occ = p->occluded;
	size_t nocc = 0, nnone = 0;
	for (size_t i = 0; i < da->n; i++) {
		nnone += to[i] == GSC_MATCH_NONE;
		nocc += to[i] != GSC_MATCH_NONE && occ && occ[i];
	}
	L->w = W;

	/* Title: the names (or the caller's), then the cost and the method. */
	char *title;
	if (p->title) {
		title = strdup(p->title);
	} else {
		size_t len = strlen(na) + strlen(nb) + 8;
		if ((title = malloc(len)))
			snprintf(title, len, "%s vs %s", na, nb);
	}
	if (!title) {
		L->failed = 1;
		return;
	}
	*title_out = title;
	double y = margin;
	y = draw_add_para(L, m, margin, y, tw, title, 17, 11, 1, draw_ink, DRAW_START, "title");
	char sub[512];
	size_t k = 0;
	sub[0] = 0;
	if (isfinite(p->cost))
		k += (size_t)snprintf(sub + k, sizeof sub - k, "cost %.3g", p->cost);
	if (p->method && k < sizeof sub)
		k += (size_t)snprintf(sub + k, sizeof sub - k, "%s%s", k ? "\xe2\x80\x83\xc2\xb7\xe2\x80\x83" : "",
				      p->method);
	if (k < sizeof sub)
		k += (size_t)snprintf(sub + k, sizeof sub - k, "%s%zu points of A", k ? "\xe2\x80\x83\xc2\xb7\xe2\x80\x83" : "",
				      da->n);
	if (nocc && k < sizeof sub)
		k += (size_t)snprintf(sub + k, sizeof sub - k, ", %zu occluded", nocc);
	if (nnone && k < sizeof sub)
		snprintf(sub + k, sizeof sub - k, ", %zu without a partner", nnone);
	y = draw_add_para(L, m, margin, y + 2, tw, sub, 13, 10, 0, draw_grey, DRAW_START, "subtitle");
	y += 10;

	/* The panels, each shape fitted into its own; B turned to A's pose. */
	const double xa = margin, xb = margin + box + gap, py = y;
	const struct draw_rgb panel = {0.965, 0.965, 0.972};
	draw_add_rect(L, xa, py, box, box, panel, NULL, "panel");
	draw_add_rect(L, xb, py, box, box, panel, NULL, "panel");
	/* B as matched: its mirror image (x flipped) if that matched, then
	 * turned; pb its sampled points so, rb its contour. */
	struct gsc_point cen, *pb = malloc((db->n ? db->n : 1) * sizeof *pb);
	struct gsc_contour *rb = gsc_contour_copy(cb);
	if (!pb || !rb) {
		free(pb);
		gsc_contour_free(rb);
		L->failed = 1;
		return;
	}
	for (size_t j = 0; j < db->n; j++)
		pb[j] = (struct gsc_point){p->mirrored ? -db->p[j].x : db->p[j].x, db->p[j].y};
	for (size_t j = 0; j < rb->n; j++)
		rb->p[j].x = p->mirrored ? -cb->p[j].x : cb->p[j].x;
	double rot = draw_align(da->p, da->n, pb, to, occ, &cen);
	for (size_t j = 0; j < db->n; j++)
		pb[j] = draw_rot(pb[j], cen, rot);
	for (size_t j = 0; j < rb->n; j++)
		rb->p[j] = draw_rot(rb->p[j], cen, rot);
	struct draw_frame fa, fb;
	draw_fit(ca, box - 2 * pad, xa + pad, py + pad, &fa);
	draw_fit(rb, box - 2 * pad, xb + pad, py + pad, &fb);

	/* The pairs: matched ones in the colour of their place along A, the
	 * occluded ones dashed to their interpolated partner, under the
	 * matched ones so that those stay readable; the shapes over them. */
	for (int pass = 0; pass < 2; pass++)
		for (size_t i = 0; i < da->n; i++) {
			if (to[i] == GSC_MATCH_NONE || (occ && occ[i]) != !pass)
				continue;
			double x1, y1, x2, y2;
			draw_xy(&fa, da->p[i], &x1, &y1);
			draw_xy(&fb, pb[to[i]], &x2, &y2);
			if (pass == 0)
				draw_add_line(L, x1, y1, x2, y2, draw_grey, 0.7, 0.9, 1,
					      "pair occluded");
			else
				draw_add_line(L, x1, y1, x2, y2, draw_along((double)i / (double)da->n),
					      0.75, 1.0, 0, "pair matched");
			if (!L->failed) {
				L->it[L->n - 1].pair = 1;
				L->it[L->n - 1].ia = i;
				L->it[L->n - 1].ib = to[i];
			}
		}
	draw_add_shape(L, ca, &fa, NULL, 0, draw_a_fill, draw_a, "shape-a");
	draw_add_shape(L, rb, &fb, NULL, 0, draw_b_fill, draw_b, "shape-b");
	gsc_contour_free(rb);
	for (size_t i = 0; i < da->n; i++) {
		double x1, y1, x2, y2;
		draw_xy(&fa, da->p[i], &x1, &y1);
		if (to[i] == GSC_MATCH_NONE) {
			draw_add_dot(L, x1, y1, 3.2, draw_ink, 1, "unpaired");
			continue;
		}
		draw_xy(&fb, pb[to[i]], &x2, &y2);
		if (occ && occ[i]) {
			draw_add_dot(L, x2, y2, 2.6, draw_grey, 1, "occluded-partner");
		} else {
			struct draw_rgb c = draw_along((double)i / (double)da->n);
			draw_add_dot(L, x1, y1, 2, c, 0, "point");
			draw_add_dot(L, x2, y2, 2, c, 0, "point");
		}
	}
	for (size_t i = 0; occ && i < da->n; i++) {
		double x1, y1;
		if (to[i] == GSC_MATCH_NONE || !occ[i])
			continue;
		draw_xy(&fa, da->p[i], &x1, &y1);
		draw_add_cross(L, x1, y1, 3.6, draw_ink, "occluded");
	}
	free(pb);

	/* Captions: which colour is which shape. */
	y = py + box + 10;
	double ya = y, yb = y;
	for (int s = 0; s < 2; s++) {
		double x = s ? xb : xa;
		struct draw_rgb fill = s ? draw_b_fill : draw_a_fill, edge = s ? draw_b : draw_a;
		char cap[1200];
		if (s ? p->name_b : p->name_a)
			snprintf(cap, sizeof cap, "%s: %s%s", s ? "B" : "A", s ? nb : na,
				 s && p->mirrored ? " (mirrored, as matched)" : "");
		else
			snprintf(cap, sizeof cap, "shape %s%s", s ? "B" : "A",
				 s && p->mirrored ? " (mirrored, as matched)" : "");
		draw_add_rect(L, x, y + 2, 14, 14, fill, &edge, s ? "key-b" : "key-a");
		double e = draw_add_para(L, m, x + 22, y, box - 22, cap, 13, 9, 0, draw_ink,
					 DRAW_START, s ? "name-b" : "name-a");
		*(s ? &yb : &ya) = e;
	}
	y = fmax(ya, yb) + 10;

	/* The legend, on as many rows as it needs. */
	struct {
		const char *text;
		int what;
	} leg[3];
	size_t nl = 0;
	leg[nl].text = "matched pair (colour: place along A)";
	leg[nl++].what = 0;
	if (nocc) {
		leg[nl].text = "occluded point of A, dashed to its interpolated partner";
		leg[nl++].what = 1;
	}
	if (nnone) {
		leg[nl].text = "point of A without a partner";
		leg[nl++].what = 2;
	}
	double x = margin;
	for (size_t i = 0; i < nl; i++) {
		draw_font_set(m, 12, 0);
		double w = 36 + draw_width(m, leg[i].text, strlen(leg[i].text));
		if (x > margin && x + w > W - margin) {
			x = margin;
			y += 20;
		}
		if (leg[i].what == 0) {
			for (int q = 0; q < 3; q++) {
				struct draw_rgb c = draw_along(0.1 + 0.3 * q);
				draw_add_line(L, x + 2, y + 3 + 4 * q, x + 28, y + 3 + 4 * q, c, 0.9, 1.2,
					      0, "legend");
			}
		} else if (leg[i].what == 1) {
			draw_add_line(L, x + 4, y + 7, x + 28, y + 7, draw_grey, 0.8, 1.0, 1, "legend");
			draw_add_cross(L, x + 4, y + 7, 3.6, draw_ink, "legend");
			draw_add_dot(L, x + 28, y + 7, 2.6, draw_grey, 1, "legend");
		} else {
			draw_add_dot(L, x + 14, y + 7, 3.2, draw_ink, 1, "legend");
		}
		x = draw_legend_text(L, m, x, y, leg[i].text);
	}
	L->h = ceil(y + 16 + margin);
}

int
cli_draw_match_picture(const char *path, int svg, const struct gsc_contour *ca,
		       const struct gsc_contour *cb, const struct gsc_desc *da,
		       const struct gsc_desc *db, const uint32_t *to,
		       const struct cli_match_picture *p, struct gsc_err *err)
{
	struct draw_list L = {0};
	char *title = NULL;
	cairo_t *m = draw_measurer();
	int rc = 0;
	draw_match_layout(&L, m, ca, cb, da, db, to, p, &title);
	cairo_status_t st = cairo_status(m);
	cairo_destroy(m);
	if (L.failed || st != CAIRO_STATUS_SUCCESS) {
		rc = L.failed ? gsc_err_set(err, GSC_ENOMEM, "%s: out of memory for the picture", path)
			      : gsc_err_set(err, GSC_ENOMEM, "%s: cannot draw: %s", path,
					    cairo_status_to_string(st));
		goto out;
	}
	if (svg) {
		struct cli_out *o;
		FILE *f;
		if ((rc = cli_out_open(path, &o, &f, err)))
			goto out;
		char *t = draw_clean(title);
		draw_list_svg(&L, f, t);
		free(t);
		rc = cli_out_commit(o, err);
	} else {
		cairo_surface_t *sf;
		cairo_t *cr;
		if ((rc = draw_canvas(path, L.w, L.h, &sf, &cr, err)))
			goto out;
		draw_list_cairo(&L, cr);
		rc = draw_finish(sf, cr, path, err);
	}
out:
	free(title);
	draw_list_free(&L);
	return rc;
}

int
cli_draw_match(const char *path, int svg, const struct gsc_contour *ca,
	       const struct gsc_contour *cb, const struct gsc_desc *da,
	       const struct gsc_desc *db, const uint32_t *to, const char *title,
	       struct gsc_err *err)
{
	struct cli_match_picture p;
	cli_match_picture_init(&p);
	p.title = title;
	return cli_draw_match_picture(path, svg, ca, cb, da, db, to, &p, err);
}

/* ---- sheets */

/* Fits contour c into a box x0, y0, side s (with a margin) and fills it. */
static void
draw_in_box(cairo_t *cr, const struct gsc_contour *c, double x0, double y0, double s)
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

/* Shows lines l centred on cx from the top y. */
static void
draw_show_lines(cairo_t *cr, const struct draw_lines *l, double cx, double y)
{
	draw_font_set(cr, l->size, 0);
	for (size_t i = 0; i < l->n; i++) {
		double w = draw_width(cr, l->line[i], strlen(l->line[i]));
		cairo_move_to(cr, cx - w / 2, y + l->size * (0.95 + 1.25 * (double)i));
		cairo_show_text(cr, l->line[i]);
	}
}

static double
draw_lines_height(const struct draw_lines *l)
{
	return l->n ? l->size * (0.3 + 1.25 * (double)l->n) : 0;
}

/* The size sheet caption s asks of its band: the largest from 12 to 10
 * px at which it fits width w, or 12 if it must be wrapped anyway. */
static double
draw_band_size(cairo_t *cr, const char *s, double w)
{
	double z = draw_fit_size(cr, s, w, 12, 10, 0);
	draw_font_set(cr, z, 0);
	return strlen(s) < 1024 && draw_width(cr, s, strlen(s)) <= w ? z : 12;
}

int
cli_draw_sheet(const char *path, struct gsc_contour *const *c, size_t n,
	       char *const *top, char *const *bottom, struct gsc_err *err)
{
	const double cell = 150, sep = 20, pad = 8, tw = cell - 10;
	size_t cells = n ? n : 1;
	struct draw_lines *lt = calloc(cells, sizeof *lt), *lb = calloc(cells, sizeof *lb);
	cairo_t *m = draw_measurer();
	int rc = 0, oom = !lt || !lb;
	/* One size a band: the largest at which every caption of the band
	 * that fits its cell at 10 px or more fits; the others are wrapped
	 * at that size.  The bands are as tall as their tallest caption. */
	double ht = 0, hb = 0, zt = 12, zb = 12;
	char **ct = calloc(cells, sizeof *ct), **cbt = calloc(cells, sizeof *cbt);
	oom |= !ct || !cbt;
	for (size_t i = 0; i < n && !oom; i++) {
		oom = (top && top[i] && !(ct[i] = draw_clean(top[i]))) ||
		      (bottom && bottom[i] && !(cbt[i] = draw_clean(bottom[i])));
		if (ct[i])
			zt = fmin(zt, draw_band_size(m, ct[i], tw));
		if (cbt[i])
			zb = fmin(zb, draw_band_size(m, cbt[i], tw));
	}
	for (size_t i = 0; i < n && !oom; i++) {
		oom = (ct[i] && draw_wrap(m, ct[i], tw, zt, zt, 0, &lt[i])) ||
		      (cbt[i] && draw_wrap(m, cbt[i], tw, zb, zb, 0, &lb[i]));
		ht = fmax(ht, draw_lines_height(&lt[i]));
		hb = fmax(hb, draw_lines_height(&lb[i]));
	}
	for (size_t i = 0; i < n && ct && cbt; i++) {
		free(ct[i]);
		free(cbt[i]);
	}
	free(ct);
	free(cbt);
	cairo_destroy(m);
	double top_h = ht ? ht + 2 * pad : 2 * pad, bot_h = hb ? hb + 2 * pad : 2 * pad;
	double W = cell * (double)cells + sep * (n > 1), H = top_h + cell + bot_h;
	cairo_surface_t *sf = NULL;
	cairo_t *cr = NULL;
	if (oom)
		rc = gsc_err_set(err, GSC_ENOMEM, "%s: out of memory for the picture", path);
	else if (!(rc = draw_canvas(path, W, H, &sf, &cr, err))) {
		for (size_t i = 0; i < n; i++) {
			/* The query stands apart from its hits. */
			double x0 = cell * (double)i + (i ? sep : 0);
			if (i == 0 && n > 1) {
				cairo_set_source_rgb(cr, 0.93, 0.95, 1.0);
				cairo_rectangle(cr, 0, 0, cell, H);
				cairo_fill(cr);
			}
			if (c[i])
				draw_in_box(cr, c[i], x0, top_h, cell);
			draw_cairo_rgb(cr, draw_ink, 1);
			draw_show_lines(cr, &lt[i], x0 + cell / 2, pad);
			draw_show_lines(cr, &lb[i], x0 + cell / 2, top_h + cell + pad);
		}
		rc = draw_finish(sf, cr, path, err);
	}
	for (size_t i = 0; i < n && lt && lb; i++) {
		draw_lines_free(&lt[i]);
		draw_lines_free(&lb[i]);
	}
	free(lt);
	free(lb);
	return rc;
}

/* ---- the matrix */

static int
draw_cmp_double(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;
	return (x > y) - (x < y);
}

/* viridis at t in [0, 1] (dark = low), from nine of its stops. */
static struct draw_rgb
draw_viridis(double t)
{
	static const struct draw_rgb v[] = {
		{0.267, 0.005, 0.329}, {0.283, 0.141, 0.458}, {0.254, 0.265, 0.530},
		{0.207, 0.372, 0.553}, {0.164, 0.471, 0.558}, {0.128, 0.567, 0.551},
		{0.135, 0.659, 0.518}, {0.267, 0.749, 0.441}, {0.478, 0.821, 0.318},
		{0.741, 0.873, 0.150}, {0.993, 0.906, 0.144},
	};
	const size_t nv = sizeof v / sizeof v[0];
	t = t < 0 ? 0 : t > 1 ? 1 : t;
	double x = t * (double)(nv - 1);
	size_t k = (size_t)x;
	if (k >= nv - 1)
		return v[nv - 1];
	double f = x - (double)k;
	return (struct draw_rgb){v[k].r + f * (v[k + 1].r - v[k].r),
				 v[k].g + f * (v[k + 1].g - v[k].g),
				 v[k].b + f * (v[k + 1].b - v[k].b)};
}

/* A step of 1, 2 or 5 times a power of ten giving about 5 ticks over
 * [lo, hi]. */
static double
draw_tick_step(double lo, double hi)
{
	double raw = (hi - lo) / 5, p = pow(10, floor(log10(raw)));
	double f = raw / p;
	return (f < 1.5 ? 1 : f < 3.5 ? 2 : f < 7.5 ? 5 : 10) * p;
}

int
cli_draw_matrix_titled(const char *path, const double *D, size_t n, const size_t *perm,
		       char *const *label, const char *title, const char *what,
		       struct gsc_err *err)
{
	/* Colours from the 2nd to the 98th percentile of the finite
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

	/* Layout: the class names measured for the margins, the title above,
	 * the colour bar at the right. */
	int labelled = 0;
	for (size_t i = 0; label && i < n; i++)
		labelled |= label[i] != NULL;
	const double side = n > 600 ? (double)n : 600, px = n ? side / (double)n : side;
	const double margin = 20, fs = 11;
	cairo_t *me = draw_measurer();
	double lw = 0;
	draw_font_set(me, fs, 0);
	for (size_t i = 0; labelled && i < n; i++) {
		char *t = draw_clean(label[i] ? label[i] : "(none)");
		if (t)
			lw = fmax(lw, draw_width(me, t, strlen(t)));
		free(t);
	}
	char stamp[600], note[200];
	snprintf(stamp, sizeof stamp, "%s%s%zu shapes", title ? title : "", title ? ": " : "", n);
	snprintf(note, sizeof note,
		 "%s\xe2\x80\x83\xc2\xb7\xe2\x80\x83" "dark = similar\xe2\x80\x83\xc2\xb7\xe2\x80\x83" "colours clipped to the 2nd..98th "
		 "percentile",
		 labelled ? "ordered by class" : "in stored order");
	char *ttl = draw_clean(stamp);
	const char *cap = what ? what : "dissimilarity";
	double left = margin + (labelled ? lw + 8 : 0);
	double bar_x0 = left + side + 24, bar_w = 18;
	double tick_w = 0;
	double step = draw_tick_step(lo, hi), t0 = ceil(lo / step - 1e-9) * step;
	char tick[64];
	for (double t = t0; t <= hi + 1e-9 * step; t += step) {
		snprintf(tick, sizeof tick, "%g", fabs(t) < 1e-12 * step ? 0.0 : t);
		tick_w = fmax(tick_w, draw_width(me, tick, strlen(tick)));
	}
	snprintf(tick, sizeof tick, "\xe2\x89\xa5%.3g", hi);
	tick_w = fmax(tick_w, draw_width(me, tick, strlen(tick)));
	snprintf(tick, sizeof tick, "\xe2\x89\xa4%.3g", lo);
	tick_w = fmax(tick_w, draw_width(me, tick, strlen(tick)));
	draw_font_set(me, fs, 0);
	double cap_w = draw_width(me, cap, strlen(cap));
	double W = bar_x0 + fmax(bar_w + 6 + tick_w, cap_w) + margin;
	struct draw_lines tl = {0}, nl = {0};
	int oom = !ttl || draw_wrap(me, ttl, W - 2 * margin, 15, 10, 1, &tl) ||
		  draw_wrap(me, note, W - 2 * margin, 12, 9, 0, &nl);
	cairo_status_t st = cairo_status(me);
	cairo_destroy(me);
	free(ttl);
	if (oom || st != CAIRO_STATUS_SUCCESS) {
		draw_lines_free(&tl);
		draw_lines_free(&nl);
		return oom ? gsc_err_set(err, GSC_ENOMEM, "%s: out of memory for the picture", path)
			   : gsc_err_set(err, GSC_ENOMEM, "%s: cannot draw: %s", path,
					 cairo_status_to_string(st));
	}
	double top = margin + draw_lines_height(&tl) + draw_lines_height(&nl) + 14 +
		     (labelled ? lw + 8 : 0);
	double H = top + side + margin;
	cairo_surface_t *sf, *img;
	cairo_t *cr;
	int rc = draw_canvas(path, W, H, &sf, &cr, err);
	if (rc) {
		draw_lines_free(&tl);
		draw_lines_free(&nl);
		return rc;
	}
	draw_cairo_rgb(cr, draw_ink, 1);
	draw_font_set(cr, tl.size, 1);
	for (size_t i = 0; i < tl.n; i++) {
		cairo_move_to(cr, margin, margin + tl.size * (0.95 + 1.25 * (double)i));
		cairo_show_text(cr, tl.line[i]);
	}
	draw_cairo_rgb(cr, draw_grey, 1);
	draw_font_set(cr, nl.size, 0);
	for (size_t i = 0; i < nl.n; i++) {
		cairo_move_to(cr, margin, margin + draw_lines_height(&tl) + 2 +
					  nl.size * (0.95 + 1.25 * (double)i));
		cairo_show_text(cr, nl.line[i]);
	}
	draw_lines_free(&tl);
	draw_lines_free(&nl);

	/* The cells, one pixel each in an image scaled up without smoothing. */
	img = cairo_image_surface_create(CAIRO_FORMAT_RGB24, n ? (int)n : 1, n ? (int)n : 1);
	if (cairo_surface_status(img) != CAIRO_STATUS_SUCCESS) {
		cairo_surface_destroy(img);
		cairo_destroy(cr);
		cairo_surface_destroy(sf);
		return gsc_err_set(err, GSC_ENOMEM, "%s: out of memory for the picture", path);
	}
	cairo_surface_flush(img);
	unsigned char *data = cairo_image_surface_get_data(img);
	size_t stride = (size_t)cairo_image_surface_get_stride(img);
	for (size_t a = 0; a < n; a++)
		for (size_t b = 0; b < n; b++) {
			double d = D[perm[a] * n + perm[b]];
			double g = perm[a] == perm[b] ? 0 : !isfinite(d) ? 1 : (d - lo) / (hi - lo);
			struct draw_rgb c = draw_viridis(g);
			uint32_t pxl = (uint32_t)lround(255 * c.r) << 16 |
				       (uint32_t)lround(255 * c.g) << 8 | (uint32_t)lround(255 * c.b);
			memcpy(data + a * stride + 4 * b, &pxl, 4);
		}
	cairo_surface_mark_dirty(img);
	cairo_save(cr);
	cairo_translate(cr, left, top);
	cairo_scale(cr, px, px);
	cairo_set_source_surface(cr, img, 0, 0);
	cairo_pattern_set_filter(cairo_get_source(cr), px >= 1 ? CAIRO_FILTER_NEAREST
							       : CAIRO_FILTER_GOOD);
	cairo_rectangle(cr, 0, 0, (double)n, (double)n);
	cairo_fill(cr);
	cairo_restore(cr);
	cairo_surface_destroy(img);

	/* Class boundaries and names. */
	draw_font_set(cr, fs, 0);
	size_t start = 0;
	for (size_t a = 1; labelled && a <= n; a++) {
		const char *la = label[perm[a - 1]];
		const char *lb = a < n ? label[perm[a]] : NULL;
		int same = a < n && ((!la && !lb) || (la && lb && !strcmp(la, lb)));
		if (same)
			continue;
		double pos = (double)a * px;
		if (a < n) {
			cairo_set_source_rgba(cr, 1, 1, 1, 0.9);
			cairo_set_line_width(cr, 1.2);
			cairo_move_to(cr, left, top + pos);
			cairo_line_to(cr, left + side, top + pos);
			cairo_move_to(cr, left + pos, top);
			cairo_line_to(cr, left + pos, top + side);
			cairo_stroke(cr);
		}
		double mid = 0.5 * (double)(start + a) * px;
		char *name = draw_clean(la ? la : "(none)");
		if (name) {
			cairo_text_extents_t te;
			cairo_text_extents(cr, name, &te);
			double w = draw_width(cr, name, strlen(name)), hgt = 0.7 * fs;
			draw_cairo_rgb(cr, draw_ink, 1);
			cairo_move_to(cr, left - w - 6, top + mid + hgt / 2);
			cairo_show_text(cr, name);
			cairo_save(cr);
			cairo_move_to(cr, left + mid + hgt / 2, top - 6);
			cairo_rotate(cr, -M_PI / 2);
			cairo_show_text(cr, name);
			cairo_restore(cr);
		}
		free(name);
		start = a;
	}

	/* The colour bar: low (similar) at the bottom, with its ticks. */
	cairo_pattern_t *grad = cairo_pattern_create_linear(0, top + side, 0, top);
	for (int k = 0; k <= 32; k++) {
		struct draw_rgb c = draw_viridis(k / 32.0);
		cairo_pattern_add_color_stop_rgb(grad, k / 32.0, c.r, c.g, c.b);
	}
	cairo_set_source(cr, grad);
	cairo_rectangle(cr, bar_x0, top, bar_w, side);
	cairo_fill(cr);
	cairo_pattern_destroy(grad);
	cairo_set_source_rgb(cr, 0.3, 0.3, 0.3);
	cairo_set_line_width(cr, 1);
	cairo_rectangle(cr, bar_x0 + 0.5, top + 0.5, bar_w - 1, side - 1);
	cairo_stroke(cr);
	draw_cairo_rgb(cr, draw_ink, 1);
	for (double t = t0; t <= hi + 1e-9 * step; t += step) {
		double y = top + side * (1 - (t - lo) / (hi - lo));
		snprintf(tick, sizeof tick, "%g", fabs(t) < 1e-12 * step ? 0.0 : t);
		cairo_move_to(cr, bar_x0 + bar_w, y);
		cairo_line_to(cr, bar_x0 + bar_w + 4, y);
		cairo_stroke(cr);
		cairo_move_to(cr, bar_x0 + bar_w + 6, y + 0.35 * fs);
		cairo_show_text(cr, tick);
	}
	/* The ends, where the colours are clipped, unless a tick is there. */
	for (int e = 0; e < 2; e++) {
		double t = e ? hi : lo, y = top + (e ? 0 : side);
		double last = t0 + floor((hi - t0) / step + 1e-9) * step;
		if ((e ? hi - last : t0 - lo) / (hi - lo) * side < 14)
			continue;
		snprintf(tick, sizeof tick, "%s%.3g", e ? "\xe2\x89\xa5" : "\xe2\x89\xa4", t);
		draw_cairo_rgb(cr, draw_grey, 1);
		cairo_move_to(cr, bar_x0 + bar_w + 6, y + (e ? 0.8 : -0.1) * fs);
		cairo_show_text(cr, tick);
	}
	draw_cairo_rgb(cr, draw_ink, 1);
	cairo_move_to(cr, bar_x0, top - 8);
	cairo_show_text(cr, cap);
	return draw_finish(sf, cr, path, err);
}

int
cli_draw_matrix(const char *path, const double *D, size_t n, const size_t *perm,
		char *const *label, struct gsc_err *err)
{
	return cli_draw_matrix_titled(path, D, n, perm, label, NULL, NULL, err);
}

int
cli_write_mask_png(const char *path, const struct gsc_mask *m, struct gsc_err *err)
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
