/* blob.c: the byte layouts of the BLOBs in a gsc store, written and read
 * byte by byte so that a store moves between machines unchanged.
 *
 * All integers and floats are little-endian; floats are IEEE-754 binary32
 * unless marked f64.
 *
 * Descriptor BLOB (shape.desc), version 1:
 *   offset  size        field
 *   0       4           magic "GSD1"
 *   4       2           layout version = 1 (u16)
 *   6       1           descriptor kind (0 gsc, 1 sc, 2 cmap, 3 gsc+sc:
 *                       the last 60 floats of a row are the shape context)
 *   7       1           form (0 ring, 1 two-sided)
 *   8       4           n, points (u32)
 *   12      4           dim, floats per point (u32)
 *   16      8           perimeter in pixels (f64)
 *   24      8 n         points: x, y per point (pixel coordinates)
 *   24+8n   4 n         s: arc position / perimeter per point
 *   24+12n  4 n dim     descriptors, point-major
 *
 * Descriptor BLOB, version 2: for gsc+sc rows whose shape-context part is
 * not the last 60 floats (both the Euclidean and the inner one, 120), which
 * version 1 cannot say; every other descriptor is written as version 1, so
 * that its bytes do not change.  As version 1 with the version = 2 and,
 * before the points:
 *   24      4           split: the floats of a row before its shape
 *                       contexts (u32; dim - 60 or dim - 120)
 *   28      4           reserved = 0
 * and the points, s and the descriptors 8 bytes later (32, 32+8n,
 * 32+12n).
 *
 * Contour BLOB (shape.contour), version 1: the traced boundary.
 *   0       4           magic "GSC1"
 *   4       2           layout version = 1 (u16)
 *   6       2           reserved = 0
 *   8       4           n (u32)
 *   12      8 n         x, y per point
 *
 * Pooled BLOB (shape.pooled): pooled_dim floats, nothing else; pooled_dim
 * follows from the store's parameters.
 *
 * Decoders trust nothing: every length and field is checked (kind, form,
 * n and dim agree, gsc_desc_check), and every float must be in its range
 * (points within +-GSC_COORD_MAX, s in [0, 1], the perimeter > 0, values
 * within +-GSC_DESC_MAX_VALUE), so that a flipped byte in a page gives
 * GSC_EFORMAT naming the BLOB, never a NaN or an overflow in the
 * matching. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "index-priv.h"

static void
blob_u16(unsigned char *p, unsigned v)
{
	p[0] = (unsigned char)(v & 0xff);
	p[1] = (unsigned char)((v >> 8) & 0xff);
}

static void
blob_u32(unsigned char *p, uint32_t v)
{
	for (int i = 0; i < 4; i++)
		p[i] = (unsigned char)((v >> (8 * i)) & 0xff);
}

static void
blob_u64(unsigned char *p, uint64_t v)
{
	for (int i = 0; i < 8; i++)
		p[i] = (unsigned char)((v >> (8 * i)) & 0xff);
}

static void
blob_f32(unsigned char *p, float f)
{
	uint32_t v;
	memcpy(&v, &f, 4);
	blob_u32(p, v);
}

static uint32_t
blob_get_u32(const unsigned char *p)
{
	return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 |
	       (uint32_t)p[3] << 24;
}

static unsigned
blob_get_u16(const unsigned char *p)
{
	return (unsigned)p[0] | (unsigned)p[1] << 8;
}

static float
blob_get_f32(const unsigned char *p)
{
	uint32_t v = blob_get_u32(p);
	float f;
	memcpy(&f, &v, 4);
	return f;
}

static double
blob_get_f64(const unsigned char *p)
{
	uint64_t v = (uint64_t)blob_get_u32(p) | (uint64_t)blob_get_u32(p + 4) << 32;
	double d;
	memcpy(&d, &v, 8);
	return d;
}

/* Whether d needs the version 2 layout (its split is not dim - 60). */
static int
blob_desc_v2(const struct gsc_desc *d)
{
	return d->kind == GSC_DESC_GSCSC && d->split + 60 != d->dim;
}

size_t
blob_desc_size(const struct gsc_desc *d)
{
	return (blob_desc_v2(d) ? 32 : 24) + 12 * d->n + 4 * d->n * d->dim;
}

void
blob_desc_encode(const struct gsc_desc *d, unsigned char *out)
{
	int v2 = blob_desc_v2(d);
	memcpy(out, "GSD1", 4);
	blob_u16(out + 4, v2 ? 2 : 1);
	out[6] = (unsigned char)d->kind;
	out[7] = (unsigned char)d->form;
	blob_u32(out + 8, (uint32_t)d->n);
	blob_u32(out + 12, (uint32_t)d->dim);
	uint64_t pb;
	memcpy(&pb, &d->perimeter, 8);
	blob_u64(out + 16, pb);
	unsigned char *p = out + 24;
	if (v2) {
		blob_u32(p, (uint32_t)d->split);
		blob_u32(p + 4, 0);
		p += 8;
	}
	for (size_t i = 0; i < d->n; i++, p += 8) {
		blob_f32(p, (float)d->p[i].x);
		blob_f32(p + 4, (float)d->p[i].y);
	}
	for (size_t i = 0; i < d->n; i++, p += 4)
		blob_f32(p, d->s[i]);
	for (size_t k = 0; k < d->n * d->dim; k++, p += 4)
		blob_f32(p, d->v[k]);
}

int
blob_desc_decode(const void *b, size_t len, struct gsc_desc **out,
		 struct gsc_err *err)
{
	const unsigned char *p = b;
	*out = NULL;
	if (len < 24 || memcmp(p, "GSD1", 4))
		return gsc_err_set(err, GSC_EFORMAT, "descriptor BLOB: bad header");
	unsigned version = blob_get_u16(p + 4);
	if (version != 1 && version != 2)
		return gsc_err_set(err, GSC_EFORMAT,
				   "descriptor BLOB: layout version %u unknown", version);
	size_t head = version == 2 ? 32 : 24;
	if (len < head)
		return gsc_err_set(err, GSC_EFORMAT, "descriptor BLOB: bad header");
	unsigned kind = p[6], form = p[7];
	uint32_t n = blob_get_u32(p + 8), dim = blob_get_u32(p + 12);
	uint32_t split = version == 2 ? blob_get_u32(p + 24) : kind == GSC_DESC_GSCSC ? dim - 60 : dim;
	if (kind > GSC_DESC_GSCSC || form > GSC_FORM_TWOSIDED || n == 0 ||
	    dim == 0 || dim > 4096 || n > (1u << 24) ||
	    (kind == GSC_DESC_GSCSC && dim <= 60) ||
	    (version == 2 && (kind != GSC_DESC_GSCSC || split >= dim || split + 60 == dim ||
			      blob_get_u32(p + 28) != 0)))
		return gsc_err_set(err, GSC_EFORMAT, "descriptor BLOB: bad fields");
	if (len != head + 12 * (size_t)n + 4 * (size_t)n * dim)
		return gsc_err_set(err, GSC_EFORMAT,
				   "descriptor BLOB: %zu bytes, expected %zu", len,
				   head + 12 * (size_t)n + 4 * (size_t)n * dim);
	struct gsc_desc *d = calloc(1, sizeof *d);
	if (!d)
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	d->kind = (enum gsc_desc_kind)kind;
	d->form = (enum gsc_form)form;
	d->metric = kind == GSC_DESC_SC ? GSC_METRIC_CHI2
		    : kind == GSC_DESC_GSCSC ? GSC_METRIC_MIXED : GSC_METRIC_L2;
	d->split = split;
	d->n = n;
	d->dim = dim;
	d->perimeter = blob_get_f64(p + 16);
	if (!(d->perimeter > 0 && d->perimeter < 1e300)) {
		free(d);
		return gsc_err_set(err, GSC_EFORMAT, "descriptor BLOB: bad perimeter");
	}
	d->p = malloc(n * sizeof *d->p);
	d->s = malloc(n * sizeof *d->s);
	d->v = malloc((size_t)n * dim * sizeof *d->v);
	if (!d->p || !d->s || !d->v) {
		gsc_desc_free(d);
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	}
	const unsigned char *q = p + head;
	int bad = 0;
	for (size_t i = 0; i < n; i++, q += 8) {
		d->p[i].x = blob_get_f32(q);
		d->p[i].y = blob_get_f32(q + 4);
		bad |= !(fabs(d->p[i].x) <= GSC_COORD_MAX && fabs(d->p[i].y) <= GSC_COORD_MAX);
	}
	for (size_t i = 0; i < n; i++, q += 4) {
		d->s[i] = blob_get_f32(q);
		bad |= !(d->s[i] >= 0 && d->s[i] <= 1);
	}
	for (size_t k = 0; k < (size_t)n * dim; k++, q += 4) {
		d->v[k] = blob_get_f32(q);
		bad |= !(fabsf(d->v[k]) <= (float)GSC_DESC_MAX_VALUE);
	}
	if (bad) {
		gsc_desc_free(d);
		return gsc_err_set(err, GSC_EFORMAT,
				   "descriptor BLOB: a value out of range (damaged)");
	}
	struct gsc_err e2;
	if (gsc_desc_check(d, &e2)) {
		gsc_desc_free(d);
		return gsc_err_set(err, GSC_EFORMAT, "descriptor BLOB: %s", e2.msg);
	}
	*out = d;
	return 0;
}

size_t
blob_contour_size(const struct gsc_contour *c)
{
	return 12 + 8 * c->n;
}

void
blob_contour_encode(const struct gsc_contour *c, unsigned char *out)
{
	memcpy(out, "GSC1", 4);
	blob_u16(out + 4, 1);
	blob_u16(out + 6, 0);
	blob_u32(out + 8, (uint32_t)c->n);
	unsigned char *p = out + 12;
	for (size_t i = 0; i < c->n; i++, p += 8) {
		blob_f32(p, (float)c->p[i].x);
		blob_f32(p + 4, (float)c->p[i].y);
	}
}

int
blob_contour_decode(const void *b, size_t len, struct gsc_contour **out,
		    struct gsc_err *err)
{
	const unsigned char *p = b;
	*out = NULL;
	if (len < 12 || memcmp(p, "GSC1", 4) || blob_get_u16(p + 4) != 1)
		return gsc_err_set(err, GSC_EFORMAT, "contour BLOB: bad header");
	uint32_t n = blob_get_u32(p + 8);
	if (n < 3 || len != 12 + 8 * (size_t)n)
		return gsc_err_set(err, GSC_EFORMAT, "contour BLOB: bad length");
	struct gsc_contour *c = gsc_contour_new(n);
	if (!c)
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	const unsigned char *q = p + 12;
	for (size_t i = 0; i < n; i++, q += 8) {
		c->p[i].x = blob_get_f32(q);
		c->p[i].y = blob_get_f32(q + 4);
		if (!(fabs(c->p[i].x) <= GSC_COORD_MAX && fabs(c->p[i].y) <= GSC_COORD_MAX)) {
			gsc_contour_free(c);
			return gsc_err_set(err, GSC_EFORMAT,
					   "contour BLOB: a coordinate out of range (damaged)");
		}
	}
	*out = c;
	return 0;
}

void
blob_floats_encode(const float *v, size_t n, unsigned char *out)
{
	for (size_t i = 0; i < n; i++)
		blob_f32(out + 4 * i, v[i]);
}

int
blob_floats_decode(const void *b, size_t len, float *v, size_t n)
{
	if (len != 4 * n)
		return GSC_EFORMAT;
	for (size_t i = 0; i < n; i++) {
		v[i] = blob_get_f32((const unsigned char *)b + 4 * i);
		if (!isfinite(v[i]))
			return GSC_EFORMAT;
	}
	return 0;
}
