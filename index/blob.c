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
 * not the last 60 floats (both the Euclidean and the inner one, 120), or
 * with local-thickness channels, which version 1 cannot say; every other
 * descriptor is written as version 1, so that its bytes do not change.  As
 * version 1 with the version = 2 and, before the points:
 *   24      4           split: the floats of a row before its shape
 *                       contexts (u32; dim - 60 or dim - 120)
 *   28      4           flags (u32): bit 0, the last 2 floats before the
 *                       shape contexts are the local-thickness channels
 *                       (desc.c); the other bits 0 (the field was
 *                       reserved = 0 before thickness: the same meaning)
 * and the points, s and the descriptors 8 bytes later (32, 32+8n,
 * 32+12n).
 *
 * Descriptor BLOB, version 3 (compact; what a store writes whenever it
 * can say the descriptor exactly but for the rounding of its first part):
 * the shape-context histograms as the counts they are made of, the part
 * before them in 16 bits, both through deflate.
 *   0       4           magic "GSD1"
 *   4       2           layout version = 3 (u16)
 *   6       1           kind (1 sc or 3 gsc+sc)
 *   7       1           form
 *   8       4           n (u32)
 *   12      4           dim (u32)
 *   16      8           perimeter (f64)
 *   24      4           split (u32): floats of a row before its shape
 *                       contexts (0 for sc)
 *   28      4           flags (u32): bit 0, the histograms are square-rooted
 *                       (gsc+sc); bit 1, the last 2 floats of the first
 *                       part are the local-thickness channels; the other
 *                       bits 0
 *   32      4           step (f32) of the first part: a power of two, the
 *                       smallest within which 32767 steps hold its largest
 *                       magnitude (1 if split = 0)
 *   36      4           packed length (u32), the deflate stream's
 *   40      8 n         points, as version 1
 *   40+8n   4 n         s
 *   40+12n  packed      zlib stream (RFC 1950) of
 *                         split x n i16, entry-major (entry 0 of every
 *                         point, then entry 1, ...): value = i16 x
 *                         step, i16 in +-32767;
 *                         then per point, per histogram of 60 bins
 *                         ((dim - split) / 60 of them): u8 count c (the
 *                         points binned, < n), then 60 x u8 bin counts k
 *                         summing to c; a bin is k / c (0 when c = 0),
 *                         square-rooted if flag 0, in float as the shape
 *                         context computes it.
 * The encoder writes version 3 only when decoding gives every histogram
 * bit for bit (the first part is rounded to half a step); else version 1
 * or 2.  A descriptor decoded from version 3 and stored again gives the
 * same bytes.
 *
 * Contour BLOB (shape.contour), version 1: the traced boundary.
 *   0       4           magic "GSC1"
 *   4       2           layout version = 1 (u16)
 *   6       2           reserved = 0
 *   8       4           n (u32)
 *   12      8 n         x, y per point
 *
 * Contour BLOB, version 2 (compact; a traced boundary whose every step is
 * a move to one of the 8 neighbouring pixels):
 *   0       4           magic "GSC1"
 *   4       2           layout version = 2 (u16)
 *   6       2           reserved = 0
 *   8       4           n (u32)
 *   12      4           x of the first point (f32)
 *   16      4           y (f32)
 *   20      4           packed length (u32)
 *   24      packed      zlib stream of n - 1 step bytes, 3 (dx + 1) + (dy + 1)
 *
 * Pooled BLOB (shape.pooled): pooled_dim values, nothing else; pooled_dim
 * follows from the store's parameters, their pooling among them
 * (gsc_desc_pool_with: "pooling=spectral", or the first pooling, the
 * quantiles, when the key is absent).  Schema 2 writes them as IEEE
 * binary16 LE (2 pooled_dim bytes; rounded to nearest even, finite values
 * past +-65504 saturate), schema 1 as float32 LE (4 pooled_dim bytes); the
 * length says which, so either is read.  The prefilter rounds a query's
 * vector as its store stores them (blob_pooled_round), so that a stored
 * shape's own descriptor is at distance 0.

 * Decoders trust nothing: every length and field is checked (kind, form,
 * n and dim agree, gsc_desc_check), and every float must be in its range
 * (points within +-GSC_COORD_MAX, s in [0, 1], the perimeter > 0, values
 * within +-GSC_DESC_MAX_VALUE), so that a flipped byte in a page gives
 * GSC_EFORMAT naming the BLOB, never a NaN or an overflow in the
 * matching. */
#include <float.h>
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <libdeflate.h>

#include "index-priv.h"

/* Inflates the zlib stream in (in_len bytes) into exactly out_len bytes:
 * 0, -1 if the stream is damaged or of another length, -2 out of memory.
 * libdeflate reads zlib streams (RFC 1950) two to three times as fast as
 * zlib's uncompress, which a query pays for every candidate it decodes
 * (about a quarter of a query's time with zlib); it reads those that
 * zlib's compress2 wrote into earlier stores as well. */
static int
blob_inflate(const unsigned char *in, size_t in_len, unsigned char *out, size_t out_len)
{
	struct libdeflate_decompressor *z = libdeflate_alloc_decompressor();
	if (!z)
		return -2;
	size_t got = 0;
	enum libdeflate_result r = libdeflate_zlib_decompress(z, in, in_len, out, out_len, &got);
	libdeflate_free_decompressor(z);
	return r == LIBDEFLATE_SUCCESS && got == out_len ? 0 : -1;
}

/* The zlib stream (RFC 1950) of in, written by libdeflate at level
 * BLOB_DEFLATE_LEVEL, into a new *out of *out_len bytes: 0, or -2 out of
 * memory.  Each thread keeps its compressor (freed with the thread).
 * Against zlib's compress2 at level 1, which wrote the earlier
 * stores, on the 15.8 kB of a default descriptor's compact rows: less
 * than half the time (105 against 250 us in a micro-benchmark) and 5%
 * fewer bytes; levels 3 and 6 pack 3% and 4% tighter but build 9% and
 * 18% slower (README "The retrieval engine at scale"; building with
 * -DBLOB_DEFLATE_LEVEL=N measures another). */
#ifndef BLOB_DEFLATE_LEVEL
#define BLOB_DEFLATE_LEVEL 1
#endif
static pthread_key_t blob_z_key;
static pthread_once_t blob_z_once = PTHREAD_ONCE_INIT;
static int blob_z_ok;

static void
blob_z_free(void *z)
{
	libdeflate_free_compressor(z);
}

static void
blob_z_init(void)
{
	blob_z_ok = pthread_key_create(&blob_z_key, blob_z_free) == 0;
}

static int
blob_deflate(const unsigned char *in, size_t in_len, size_t head, unsigned char **out,
	     size_t *out_len)
{
	/* Without a key (the process has used them all) or a place for the
	 * compressor in it, one compressor for this call. */
	int keyed = !pthread_once(&blob_z_once, blob_z_init) && blob_z_ok;
	struct libdeflate_compressor *z = keyed ? pthread_getspecific(blob_z_key) : NULL;
	int own = 0;
	if (!z) {
		if (!(z = libdeflate_alloc_compressor(BLOB_DEFLATE_LEVEL)))
			return -2;
		own = !keyed || pthread_setspecific(blob_z_key, z);
	}
	size_t cap = libdeflate_zlib_compress_bound(z, in_len);
	unsigned char *b = malloc(head + cap);
	size_t got = b ? libdeflate_zlib_compress(z, in, in_len, b + head, cap) : 0;
	if (own)
		libdeflate_free_compressor(z);
	if (!got) { /* out of memory; never short within the bound */
		free(b);
		return -2;
	}
	*out = b;
	*out_len = got;
	return 0;
}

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

/* Whether d needs the version 2 layout (its split is not dim - 60, or it
 * has thickness channels). */
static int
blob_desc_v2(const struct gsc_desc *d)
{
	return d->kind == GSC_DESC_GSCSC && (d->split + 60 != d->dim || d->thick);
}

size_t
blob_desc_size(const struct gsc_desc *d)
{
	return (blob_desc_v2(d) ? 32 : 24) + 12 * d->n + 4 * d->n * d->dim;
}

/* The first 24 bytes of every descriptor layout. */
static void
blob_desc_head(const struct gsc_desc *d, unsigned version, unsigned char *out)
{
	memcpy(out, "GSD1", 4);
	blob_u16(out + 4, version);
	out[6] = (unsigned char)d->kind;
	out[7] = (unsigned char)d->form;
	blob_u32(out + 8, (uint32_t)d->n);
	blob_u32(out + 12, (uint32_t)d->dim);
	uint64_t pb;
	memcpy(&pb, &d->perimeter, 8);
	blob_u64(out + 16, pb);
}

/* The points and s of every layout (12 n bytes from p); the byte after. */
static unsigned char *
blob_desc_points(const struct gsc_desc *d, unsigned char *p)
{
	for (size_t i = 0; i < d->n; i++, p += 8) {
		blob_f32(p, (float)d->p[i].x);
		blob_f32(p + 4, (float)d->p[i].y);
	}
	for (size_t i = 0; i < d->n; i++, p += 4)
		blob_f32(p, d->s[i]);
	return p;
}

void
blob_desc_encode(const struct gsc_desc *d, unsigned char *out)
{
	int v2 = blob_desc_v2(d);
	blob_desc_head(d, v2 ? 2 : 1, out);
	unsigned char *p = out + 24;
	if (v2) {
		blob_u32(p, (uint32_t)d->split);
		blob_u32(p + 4, d->thick ? 1 : 0);
		p += 8;
	}
	p = blob_desc_points(d, p);
	for (size_t k = 0; k < d->n * d->dim; k++, p += 4)
		blob_f32(p, d->v[k]);
}

static int blob_desc_unpack3(const unsigned char *p, size_t len, struct gsc_desc *d,
			     struct gsc_err *err);

int
blob_desc_decode(const void *b, size_t len, struct gsc_desc **out,
		 struct gsc_err *err)
{
	const unsigned char *p = b;
	*out = NULL;
	if (len < 24 || memcmp(p, "GSD1", 4))
		return gsc_err_set(err, GSC_EFORMAT, "descriptor BLOB: bad header");
	unsigned version = blob_get_u16(p + 4);
	if (version != 1 && version != 2 && version != 3)
		return gsc_err_set(err, GSC_EFORMAT,
				   "descriptor BLOB: layout version %u unknown", version);
	size_t head = version == 3 ? 40 : version == 2 ? 32 : 24;
	if (len < head)
		return gsc_err_set(err, GSC_EFORMAT, "descriptor BLOB: bad header");
	unsigned kind = p[6], form = p[7];
	uint32_t n = blob_get_u32(p + 8), dim = blob_get_u32(p + 12);
	uint32_t split = version >= 2 ? blob_get_u32(p + 24) : kind == GSC_DESC_GSCSC ? dim - 60 : dim;
	if (version == 3 && kind == GSC_DESC_SC && split == 0)
		split = dim;
	if (kind > GSC_DESC_GSCSC || form > GSC_FORM_TWOSIDED || n == 0 ||
	    dim == 0 || dim > 4096 || n > (1u << 24) ||
	    (kind == GSC_DESC_GSCSC && dim <= 60) ||
	    (version == 2 && (kind != GSC_DESC_GSCSC || split >= dim ||
			      (blob_get_u32(p + 28) & ~1u) ||
			      (split + 60 == dim && blob_get_u32(p + 28) == 0))))
		return gsc_err_set(err, GSC_EFORMAT, "descriptor BLOB: bad fields");
	if (version == 3 && (n > 256 || len < head + 12 * (size_t)n))
		return gsc_err_set(err, GSC_EFORMAT, "descriptor BLOB: bad fields");
	if (version != 3 && len != head + 12 * (size_t)n + 4 * (size_t)n * dim)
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
	/* Version 2's flags, 3's (bit 1); gsc_desc_check checks the rest. */
	if ((version == 2 && (blob_get_u32(p + 28) & 1)) ||
	    (version == 3 && (blob_get_u32(p + 28) & 2)))
		d->thick = GSC_DESC_THICK;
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
	if (version == 3) {
		int rc = blob_desc_unpack3(p, len, d, err);
		if (rc) {
			gsc_desc_free(d);
			return rc;
		}
	}
	for (size_t k = 0; version != 3 && k < (size_t)n * dim; k++, q += 4) {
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
	/* The spectrum is derived from the rows, not stored: the matcher
	 * reads it for every pair (gsc-desc.h). */
	int rc = gsc_desc_spectrum_attach(d, err);
	if (rc) {
		gsc_desc_free(d);
		return rc;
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

static int
blob_contour_unpack2(const unsigned char *p, size_t len, struct gsc_contour **out,
		     struct gsc_err *err)
{
	uint32_t n = blob_get_u32(p + 8), packed = blob_get_u32(p + 20);
	double x = blob_get_f32(p + 12), y = blob_get_f32(p + 16);
	/* Deflate expands at most 1032 to 1 (a 258-byte match in 2 bits), so
	 * a count the stream cannot hold is refused before n points are
	 * allocated: a damaged 107-byte BLOB must not ask for a gigabyte. */
	if (blob_get_u16(p + 6) != 0 || n < 3 || n > (1u << 26) || len != 24 + (size_t)packed ||
	    ((size_t)n - 1 > 64 && ((size_t)n - 1 - 64) / 1040 > packed) ||
	    !(fabs(x) <= GSC_COORD_MAX && fabs(y) <= GSC_COORD_MAX))
		return gsc_err_set(err, GSC_EFORMAT, "contour BLOB: bad fields");
	unsigned char *steps = malloc(n - 1);
	struct gsc_contour *c = gsc_contour_new(n);
	int z = steps ? blob_inflate(p + 24, packed, steps, n - 1) : -2;
	if (!steps || !c || z == -2) {
		free(steps);
		gsc_contour_free(c);
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	}
	int rc = 0;
	if (z)
		rc = gsc_err_set(err, GSC_EFORMAT, "contour BLOB: damaged steps");
	c->p[0].x = x;
	c->p[0].y = y;
	for (size_t i = 0; !rc && i + 1 < n; i++) {
		if (steps[i] > 8) {
			rc = gsc_err_set(err, GSC_EFORMAT, "contour BLOB: bad step (damaged)");
			break;
		}
		c->p[i + 1].x = c->p[i].x + (steps[i] / 3 - 1);
		c->p[i + 1].y = c->p[i].y + (steps[i] % 3 - 1);
		if (!(fabs(c->p[i + 1].x) <= GSC_COORD_MAX && fabs(c->p[i + 1].y) <= GSC_COORD_MAX))
			rc = gsc_err_set(err, GSC_EFORMAT,
					 "contour BLOB: a coordinate out of range (damaged)");
	}
	free(steps);
	if (rc) {
		gsc_contour_free(c);
		return rc;
	}
	*out = c;
	return 0;
}

int
blob_contour_decode(const void *b, size_t len, struct gsc_contour **out,
		    struct gsc_err *err)
{
	const unsigned char *p = b;
	*out = NULL;
	if (len >= 24 && !memcmp(p, "GSC1", 4) && blob_get_u16(p + 4) == 2)
		return blob_contour_unpack2(p, len, out, err);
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

/* IEEE binary16 of f, rounded to nearest even; finite values past the
 * largest half (65504) saturate to it, a NaN stays one. */
static uint16_t
blob_half_of(float f)
{
	uint32_t x;
	memcpy(&x, &f, 4);
	uint32_t sign = x >> 16 & 0x8000, ax = x & 0x7fffffff;
	if (ax > 0x7f800000)
		return (uint16_t)(sign | 0x7e00);
	if (ax >= 0x477fe000) /* 65504 and past: saturate */
		return (uint16_t)(sign | 0x7bff);
	if (ax < 0x38800000) /* under 2^-14: a subnormal half, m 2^-24 */
		return (uint16_t)(sign | (uint32_t)nearbyintf(fabsf(f) * 0x1p24f));
	uint32_t h = ((ax >> 23) - 112) << 10 | (ax >> 13 & 0x3ff), rest = ax & 0x1fff;
	/* A carry out of the mantissa steps the exponent, as it should. */
	h += rest > 0x1000 || (rest == 0x1000 && (h & 1));
	return (uint16_t)(sign | h);
}

static float
blob_half_value(uint16_t h)
{
	int e = h >> 10 & 0x1f, m = h & 0x3ff;
	float v = e == 31 ? (m ? NAN : INFINITY)
		: e ? ldexpf((float)(1024 + m), e - 25) : ldexpf((float)m, -24);
	return h & 0x8000 ? -v : v;
}

float
blob_pooled_round(float f)
{
	return blob_half_value(blob_half_of(f));
}

size_t
blob_pooled_bytes(int schema, size_t n)
{
	return (schema >= 2 ? 2 : 4) * n;
}

void
blob_pooled_encode(const float *v, size_t n, int schema, unsigned char *out)
{
	for (size_t i = 0; i < n; i++)
		if (schema >= 2)
			blob_u16(out + 2 * i, blob_half_of(v[i]));
		else
			blob_f32(out + 4 * i, v[i]);
}

int
blob_pooled_decode(const void *b, size_t len, float *v, size_t n)
{
	const unsigned char *p = b;
	if (len != 2 * n && len != 4 * n)
		return GSC_EFORMAT;
	for (size_t i = 0; i < n; i++) {
		v[i] = len == 2 * n ? blob_half_value((uint16_t)blob_get_u16(p + 2 * i))
				    : blob_get_f32(p + 4 * i);
		if (!isfinite(v[i]))
			return GSC_EFORMAT;
	}
	return 0;
}

/* ---- compact layouts */

#define SC_BINS 60

static void
blob_i16(unsigned char *p, int v)
{
	blob_u16(p, (unsigned)(v & 0xffff));
}

static int
blob_get_i16(const unsigned char *p)
{
	unsigned v = blob_get_u16(p);
	return v >= 0x8000 ? (int)v - 0x10000 : (int)v;
}

/* The first float of d's rows that belongs to a shape context, and
 * whether the histograms are square-rooted; -1 if d has no version 3. */
static long
blob_sc_start(const struct gsc_desc *d, int *sqrt_mode)
{
	size_t sc0 = d->kind == GSC_DESC_GSCSC ? d->split : d->kind == GSC_DESC_SC ? 0 : d->dim;
	*sqrt_mode = d->kind == GSC_DESC_GSCSC;
	if (sc0 >= d->dim || (d->dim - sc0) % SC_BINS || d->n > 255 + 1)
		return -1;
	return (long)sc0;
}

/* A histogram bin as the shape context makes it: k / c in float,
 * square-rooted in sqrt mode.  Tabled once a process for every c < 256 and
 * k <= c (row c at c (c + 1) / 2), the same floats computed once. */
#define BIN_ROWS 256
static float *bin_tab[2];
static pthread_once_t bin_once = PTHREAD_ONCE_INIT;

static void
bin_init(void)
{
	size_t cells = BIN_ROWS * (BIN_ROWS + 1) / 2;
	float *t0 = malloc(cells * sizeof *t0), *t1 = malloc(cells * sizeof *t1);
	if (!t0 || !t1) {
		free(t0);
		free(t1);
		return;
	}
	for (unsigned c = 0; c < BIN_ROWS; c++)
		for (unsigned k = 0; k <= c; k++) {
			float h = 0;
			if (c) {
				h = (float)k;
				h /= (float)c;
			}
			t0[c * (c + 1) / 2 + k] = h;
			t1[c * (c + 1) / 2 + k] = sqrtf(h);
		}
	bin_tab[0] = t0;
	bin_tab[1] = t1;
}

/* The table of sqrt_mode, or NULL (out of memory). */
static const float *
bin_table(int sqrt_mode)
{
	pthread_once(&bin_once, bin_init);
	return bin_tab[sqrt_mode != 0];
}

/* Bin k of c points, k <= c < BIN_ROWS. */
static inline float
blob_bin(const float *tab, unsigned k, unsigned c)
{
	return tab[c * (c + 1) / 2 + k];
}

/* The counts of histogram h (60 bins): *c and k[], such that blob_bin
 * gives h back bit for bit; -1 if there are none. */
static int
blob_counts(const float *h, int sqrt_mode, const float *tab, unsigned *c, unsigned char *k)
{
	double m = INFINITY;
	int any = 0;
	for (int b = 0; b < SC_BINS; b++) {
		double v = sqrt_mode ? (double)h[b] * h[b] : h[b];
		if (h[b] != 0) {
			any = 1;
			if (v < m)
				m = v;
		}
	}
	if (!any) {
		*c = 0;
		memset(k, 0, SC_BINS);
		return 0;
	}
	/* The emptiest bin holds t of the c points: c = t / m for some t. */
	for (int t = 1; t <= 255; t++) {
		double cd = rint(t / m);
		if (cd > 255)
			break;
		if (!(cd >= 1))
			continue;
		unsigned cc = (unsigned)cd, sum = 0;
		int ok = 1;
		for (int b = 0; b < SC_BINS && ok; b++) {
			double v = sqrt_mode ? (double)h[b] * h[b] : h[b];
			double kd = rint(v * cc);
			ok = kd >= 0 && kd <= cc;
			if (ok) {
				k[b] = (unsigned char)kd;
				sum += k[b];
				ok = blob_bin(tab, k[b], cc) == h[b];
			}
		}
		if (ok && sum == cc) {
			*c = cc;
			return 0;
		}
	}
	return -1;
}

/* The step of the 16-bit part: the smallest power of two that puts top
 * within 32767 steps.  A power of two keeps the values i16 x step exact in
 * float, so that a stored descriptor stored again is the same. */
static float
blob_step(float top)
{
	if (!(top > 0))
		return 1;
	float step = ldexpf(1, ilogbf(top) - 14);
	while (top / step > 32767)
		step *= 2;
	while (step > FLT_MIN && top / (step / 2) <= 32767)
		step /= 2;
	return step;
}

/* The version 3 bytes of d into a new buffer, or 1 if d cannot be said
 * so (GSC_ENOMEM on failure). */
static int
blob_desc_pack3(const struct gsc_desc *d, unsigned char **out, size_t *len)
{
	int sq;
	long sc0l = blob_sc_start(d, &sq);
	if (sc0l < 0)
		return 1;
	size_t sc0 = (size_t)sc0l, nh = (d->dim - sc0) / SC_BINS;
	size_t row = 2 * sc0 + nh * (1 + SC_BINS), raw_len = d->n * row;
	const float *tab = bin_table(sq);
	if (!tab)
		return GSC_ENOMEM;
	float top = 0;
	for (size_t i = 0; i < d->n; i++)
		for (size_t j = 0; j < sc0; j++)
			top = fmaxf(top, fabsf(d->v[i * d->dim + j]));
	float step = blob_step(top);
	unsigned char *raw = malloc(raw_len ? raw_len : 1);
	if (!raw)
		return GSC_ENOMEM;
	unsigned char *q = raw;
	for (size_t j = 0; j < sc0; j++)
		for (size_t i = 0; i < d->n; i++, q += 2) {
			long t = lrintf(d->v[i * d->dim + j] / step);
			t = t > 32767 ? 32767 : t < -32767 ? -32767 : t;
			blob_i16(q, (int)t);
		}
	for (size_t i = 0; i < d->n; i++) {
		const float *v = d->v + i * d->dim;
		for (size_t h = 0; h < nh; h++, q += 1 + SC_BINS) {
			unsigned c;
			if (blob_counts(v + sc0 + h * SC_BINS, sq, tab, &c, q + 1)) {
				free(raw);
				return 1;
			}
			q[0] = (unsigned char)c;
		}
	}
	size_t head = 40 + 12 * d->n, packed;
	unsigned char *b = NULL;
	int z = blob_deflate(raw, raw_len, head, &b, &packed);
	free(raw);
	if (z)
		return GSC_ENOMEM;
	blob_desc_head(d, 3, b);
	blob_u32(b + 24, (uint32_t)(d->kind == GSC_DESC_GSCSC ? d->split : 0));
	blob_u32(b + 28, (sq ? 1u : 0u) | (d->thick ? 2u : 0u));
	blob_f32(b + 32, step);
	blob_u32(b + 36, (uint32_t)packed);
	blob_desc_points(d, b + 40);
	*out = b;
	*len = head + packed;
	return 0;
}

int
blob_desc_pack(const struct gsc_desc *d, unsigned char **out, size_t *len)
{
	int rc = blob_desc_pack3(d, out, len);
	if (rc <= 0)
		return rc;
	*len = blob_desc_size(d);
	if (!(*out = malloc(*len)))
		return GSC_ENOMEM;
	blob_desc_encode(d, *out);
	return 0;
}

/* Decodes a version 3 BLOB (header fields read by the caller) into d,
 * whose n, dim, kind and split are set; d->p, s, v allocated. */
static int
blob_desc_unpack3(const unsigned char *p, size_t len, struct gsc_desc *d, struct gsc_err *err)
{
	size_t n = d->n, dim = d->dim;
	uint32_t flags = blob_get_u32(p + 28), packed = blob_get_u32(p + 36);
	float step = blob_get_f32(p + 32);
	int e2;
	size_t sc0 = d->kind == GSC_DESC_GSCSC ? d->split : 0;
	int sq = (int)(flags & 1);
	if ((d->kind != GSC_DESC_GSCSC && d->kind != GSC_DESC_SC) || sc0 >= dim ||
	    (dim - sc0) % SC_BINS || (flags & ~3u) || sq != (d->kind == GSC_DESC_GSCSC) ||
	    !(step > 0 && step <= (float)GSC_DESC_MAX_VALUE) || frexpf(step, &e2) != 0.5f ||
	    n > 256)
		return gsc_err_set(err, GSC_EFORMAT, "descriptor BLOB: bad fields");
	if (len != 40 + 12 * n + (size_t)packed)
		return gsc_err_set(err, GSC_EFORMAT, "descriptor BLOB: %zu bytes, expected %zu",
				   len, 40 + 12 * n + (size_t)packed);
	size_t nh = (dim - sc0) / SC_BINS, row = 2 * sc0 + nh * (1 + SC_BINS);
	size_t raw_len = n * row;
	unsigned char *raw = malloc(raw_len ? raw_len : 1);
	int z = raw ? blob_inflate(p + 40 + 12 * n, packed, raw, raw_len) : -2;
	if (z) {
		free(raw);
		return z == -2 ? gsc_err_set(err, GSC_ENOMEM, "out of memory")
			       : gsc_err_set(err, GSC_EFORMAT, "descriptor BLOB: damaged packed rows");
	}
	const float *tab = bin_table(sq);
	if (!tab) {
		free(raw);
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	}
	const unsigned char *q = raw;
	for (size_t j = 0; j < sc0; j++)
		for (size_t i = 0; i < n; i++, q += 2) {
			int t = blob_get_i16(q);
			if (t < -32767) {
				free(raw);
				return gsc_err_set(err, GSC_EFORMAT,
						   "descriptor BLOB: a value out of range (damaged)");
			}
			d->v[i * dim + j] = (float)t * step;
		}
	for (size_t i = 0; i < n; i++) {
		float *v = d->v + i * dim;
		for (size_t h = 0; h < nh; h++, q += 1 + SC_BINS) {
			unsigned c = q[0], sum = 0;
			for (int b = 0; b < SC_BINS; b++)
				sum += q[1 + b];
			if (sum != c || c >= n) {
				free(raw);
				return gsc_err_set(err, GSC_EFORMAT,
						   "descriptor BLOB: a histogram's counts disagree (damaged)");
			}
			for (int b = 0; b < SC_BINS; b++)
				v[sc0 + h * SC_BINS + b] = blob_bin(tab, q[1 + b], c);
		}
	}
	free(raw);
	return 0;
}

int
blob_contour_pack(const struct gsc_contour *c, unsigned char **out, size_t *len)
{
	int ok = c->n >= 3 && (double)(float)c->p[0].x == c->p[0].x &&
		 (double)(float)c->p[0].y == c->p[0].y;
	unsigned char *steps = ok ? malloc(c->n - 1) : NULL;
	if (ok && !steps)
		return GSC_ENOMEM;
	for (size_t i = 0; ok && i + 1 < c->n; i++) {
		double dx = c->p[i + 1].x - c->p[i].x, dy = c->p[i + 1].y - c->p[i].y;
		ok = (dx == -1 || dx == 0 || dx == 1) && (dy == -1 || dy == 0 || dy == 1);
		/* The decoder's running sum must land on the same doubles. */
		ok = ok && c->p[i].x + dx == c->p[i + 1].x && c->p[i].y + dy == c->p[i + 1].y;
		if (ok)
			steps[i] = (unsigned char)(3 * (int)(dx + 1) + (int)(dy + 1));
	}
	if (ok) {
		size_t packed;
		unsigned char *b = NULL;
		int z = blob_deflate(steps, c->n - 1, 24, &b, &packed);
		free(steps);
		if (z)
			return GSC_ENOMEM;
		memcpy(b, "GSC1", 4);
		blob_u16(b + 4, 2);
		blob_u16(b + 6, 0);
		blob_u32(b + 8, (uint32_t)c->n);
		blob_f32(b + 12, (float)c->p[0].x);
		blob_f32(b + 16, (float)c->p[0].y);
		blob_u32(b + 20, (uint32_t)packed);
		*out = b;
		*len = 24 + packed;
		return 0;
	}
	free(steps);
	*len = blob_contour_size(c);
	if (!(*out = malloc(*len)))
		return GSC_ENOMEM;
	blob_contour_encode(c, *out);
	return 0;
}
