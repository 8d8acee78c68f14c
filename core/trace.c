/* trace.c: from a binary mask to the closed outer boundary of its largest
 * shape, as the chain of boundary pixel centres that the descriptors sample.
 *
 * Components.  The mask is copied into a frame one pixel wider on every side
 * and left empty, so that every foreground pixel has eight in-bounds
 * neighbours and a shape touching the image border is traced like any other.
 * 8-connected components are found by breadth-first flood fill with an
 * explicit queue (no recursion, so no stack limit on large shapes); the
 * largest is kept, a tie going to the one met first in raster order.  The
 * queue is a ring of 32-bit indices that grows with the fill's frontier
 * (a few times the image's side for real shapes), not with its area, so
 * that tracing costs about one byte a pixel beyond the mask.
 *
 * Tracing.  Moore-neighbour tracing starts at the component's first pixel in
 * raster order, whose west neighbour is known to be background.  At each
 * pixel the eight neighbours are scanned clockwise (on screen) starting just
 * after the backtrack pixel, the background pixel we came from; the first
 * foreground one found is the next boundary pixel, and the pixel scanned just
 * before it becomes the new backtrack.  A one-pixel-wide part is walked out
 * and back, its pixels repeated.  Stopping: the trace is a deterministic
 * function of (pixel, backtrack), and the move out of the start pixel to the
 * second pixel always yields the same state, so when that move recurs the
 * chain has closed (Jacob's criterion in its robust form: it also closes
 * shapes whose start pixel is re-entered from a different side, where
 * stopping on "start pixel with the initial backtrack" would loop forever).
 * The chain runs clockwise on screen; it is reversed, keeping its start
 * point, to give the counter-clockwise orientation gsc-contour.h promises
 * (negative shoelace area in y-down coordinates).  Holes are never visited.
 *
 * Loading.  gsc_contour_load picks text or image by the file's suffix;
 * gsc_contour_load_memory (standard input, a request body) has no name to
 * go by, so it tells them apart by the image signatures gsc reads
 * (image_format); bytes with none are read as a text contour, and a
 * failure says it was neither. */
#include <assert.h>
#include <stdio.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "gsc-contour.h"
#include "image-priv.h"

/* Values in the padded copy. */
#define TRACE_BG 0
#define TRACE_FG 1
#define TRACE_SEEN 2 /* foreground, already assigned to a component */

/* The eight neighbours, clockwise on screen (y down) starting east. */
static const int trace_dx[8] = {1, 1, 0, -1, -1, -1, 0, 1};
static const int trace_dy[8] = {0, 1, 1, 1, 0, -1, -1, -1};
#define TRACE_WEST 4

/* Index of the direction (dx, dy), each in -1..1, not both 0. */
static int
trace_dir(int dx, int dy)
{
	int d;

	for (d = 0; d < 8; d++)
		if (trace_dx[d] == dx && trace_dy[d] == dy)
			return d;
	assert(!"not a unit step");
	return 0;
}

static size_t
trace_step(size_t p, const ptrdiff_t off[8], int d)
{
	return (size_t)((ptrdiff_t)p + off[d]);
}

/* The breadth-first queue: a ring of padded indices, grown on demand; its
 * capacity is a power of two, so that wrapping is a mask. */
struct trace_ring {
	uint32_t *q;
	size_t cap, head, len;
};

static int
trace_ring_push(struct trace_ring *r, size_t p)
{
	if (r->len == r->cap) {
		size_t ncap = r->cap ? 2 * r->cap : 4096;
		uint32_t *nq;

		if (ncap > SIZE_MAX / sizeof *nq)
			return GSC_ENOMEM;
		nq = malloc(ncap * sizeof *nq);
		if (!nq)
			return GSC_ENOMEM;
		/* Unwrap into the new ring. */
		for (size_t i = 0; i < r->len; i++)
			nq[i] = r->q[(r->head + i) & (r->cap - 1)];
		free(r->q);
		r->q = nq;
		r->cap = ncap;
		r->head = 0;
	}
	r->q[(r->head + r->len) & (r->cap - 1)] = (uint32_t)p;
	r->len++;
	return 0;
}

/* Marks the component containing seed as seen; its pixel count goes to
 * *size.  0 or GSC_ENOMEM. */
static int
trace_flood(unsigned char *pad, size_t seed, const ptrdiff_t off[8],
	    struct trace_ring *r, size_t *size)
{
	size_t count = 1;
	int d;

	r->head = r->len = 0;
	pad[seed] = TRACE_SEEN;
	if (trace_ring_push(r, seed))
		return GSC_ENOMEM;
	while (r->len) {
		size_t p = r->q[r->head];

		r->head = (r->head + 1) & (r->cap - 1);
		r->len--;
		for (d = 0; d < 8; d++) {
			size_t q = trace_step(p, off, d);

			if (pad[q] == TRACE_FG) {
				pad[q] = TRACE_SEEN;
				count++;
				if (trace_ring_push(r, q))
					return GSC_ENOMEM;
			}
		}
	}
	*size = count;
	return 0;
}

static int
trace_push(size_t **chain, size_t *n, size_t *cap, size_t p)
{
	if (*n == *cap) {
		size_t ncap = *cap ? 2 * *cap : 256;
		size_t *grown;

		if (ncap > SIZE_MAX / sizeof **chain)
			return GSC_ENOMEM;
		grown = realloc(*chain, ncap * sizeof **chain);
		if (!grown)
			return GSC_ENOMEM;
		*chain = grown;
		*cap = ncap;
	}
	(*chain)[(*n)++] = p;
	return 0;
}

/* Moore-neighbour tracing of the outer boundary through seed, the first
 * pixel in raster order of a component of npx pixels.  *chain (grown here,
 * freed by the caller) receives the padded indices of the closed chain,
 * without repeating the start at the end. */
static int
trace_boundary(const unsigned char *pad, size_t seed, size_t npx,
	       const ptrdiff_t off[8], size_t **chain, size_t *n,
	       struct gsc_err *err)
{
	size_t p = seed, first = 0, cap = 0;
	/* Each (pixel, backtrack) state occurs at most once per lap. */
	size_t limit = 8 * npx + 8;
	int b = TRACE_WEST, have_first = 0, rc;

	*n = 0;
	rc = trace_push(chain, n, &cap, seed);
	if (rc)
		goto out;
	for (;;) {
		int k, d = -1, prev;
		size_t q;

		for (k = 1; k <= 8; k++) {
			int e = (b + k) & 7;

			if (pad[trace_step(p, off, e)] != TRACE_BG) {
				d = e;
				break;
			}
		}
		if (d < 0)
			break; /* an isolated pixel */
		q = trace_step(p, off, d);
		if (p == seed) {
			if (have_first && q == first) {
				/* The chain is closed; the last pixel pushed
				 * is the start pixel again. */
				assert(*n > 1 && (*chain)[*n - 1] == seed);
				(*n)--;
				break;
			}
			if (!have_first) {
				first = q;
				have_first = 1;
			}
		}
		/* The pixel scanned just before q is background and a
		 * neighbour of q: the backtrack seen from q. */
		prev = (d + 7) & 7;
		b = trace_dir(trace_dx[prev] - trace_dx[d],
			      trace_dy[prev] - trace_dy[d]);
		p = q;
		if (*n > limit) {
			/* Cannot happen (each state once per lap); a bound
			 * instead of an assert, so no mask can hang or abort
			 * the trace. */
			rc = gsc_err_set(err, GSC_EINVAL,
					 "boundary trace did not close");
			goto out;
		}
		rc = trace_push(chain, n, &cap, p);
		if (rc)
			goto out;
	}
out:
	if (rc == GSC_ENOMEM)
		gsc_err_set(err, rc, "out of memory tracing a boundary");
	return rc;
}

/* Twice the signed shoelace area of the chain. */
static double
trace_area2(const struct gsc_contour *c)
{
	double a = 0;
	size_t i;

	for (i = 0; i < c->n; i++) {
		const struct gsc_point *p = &c->p[i];
		const struct gsc_point *q = &c->p[(i + 1) % c->n];

		a += p->x * q->y - q->x * p->y;
	}
	return a;
}

int
gsc_contour_trace(const struct gsc_mask *m, struct gsc_contour **out,
		  struct gsc_err *err)
{
	struct gsc_contour *c = NULL;
	unsigned char *pad = NULL;
	struct trace_ring ring = {NULL, 0, 0, 0};
	size_t *chain = NULL;
	size_t pw, ph, x, y, i, n = 0, nfg = 0, best = 0, seed = 0;
	ptrdiff_t off[8];
	int d, rc = 0;

	assert(m && out);
	*out = NULL;
	if (m->w == 0 || m->h == 0) {
		rc = gsc_err_set(err, GSC_EEMPTY,
				 "mask is empty (no shape pixels)");
		goto out;
	}
	/* Padded indices must fit the queue's 32 bits. */
	if (m->w > UINT32_MAX / 4 || m->h > UINT32_MAX / 4 ||
	    (m->h + 2) > UINT32_MAX / (m->w + 2)) {
		rc = gsc_err_set(err, GSC_ENOMEM, "mask too large to trace");
		goto out;
	}
	pw = m->w + 2;
	ph = m->h + 2;
	pad = calloc(pw * ph, 1);
	if (!pad) {
		rc = gsc_err_set(err, GSC_ENOMEM, "out of memory tracing a "
				 "%zux%zu mask", m->w, m->h);
		goto out;
	}
	for (y = 0; y < m->h; y++)
		for (x = 0; x < m->w; x++)
			if (m->px[y * m->w + x]) {
				pad[(y + 1) * pw + x + 1] = TRACE_FG;
				nfg++;
			}
	if (nfg == 0) {
		rc = gsc_err_set(err, GSC_EEMPTY,
				 "mask is empty (no shape pixels)");
		goto out;
	}
	if (nfg == m->w * m->h) {
		rc = gsc_err_set(err, GSC_EEMPTY,
				 "mask is all foreground (no background)");
		goto out;
	}

	for (d = 0; d < 8; d++)
		off[d] = (ptrdiff_t)trace_dy[d] * (ptrdiff_t)pw + trace_dx[d];
	/* Raster order, so each component is first met at its top-left
	 * pixel and ties keep the earlier one. */
	for (i = pw; i < pw * (ph - 1); i++) {
		if (pad[i] == TRACE_FG) {
			size_t size;

			if (trace_flood(pad, i, off, &ring, &size)) {
				rc = gsc_err_set(err, GSC_ENOMEM,
						 "out of memory tracing a "
						 "%zux%zu mask", m->w, m->h);
				goto out;
			}
			if (size > best) {
				best = size;
				seed = i;
			}
		}
	}
	free(ring.q);
	ring.q = NULL;

	rc = trace_boundary(pad, seed, best, off, &chain, &n, err);
	if (rc)
		goto out;
	/* Only a component of one or two pixels has fewer than three boundary
	 * points; anything larger walks out and back at least. */
	if (n < 3) {
		rc = gsc_err_set(err, GSC_ESMALL,
				 "shape too small to trace (%zu pixels)", best);
		goto out;
	}

	c = gsc_contour_new(n);
	if (!c) {
		rc = gsc_err_set(err, GSC_ENOMEM,
				 "out of memory for a %zu-point contour", n);
		goto out;
	}
	for (i = 0; i < n; i++) {
		c->p[i].x = (double)(chain[i] % pw) - 1;
		c->p[i].y = (double)(chain[i] / pw) - 1;
	}
	/* Clockwise on screen is positive area with y down: reverse all but
	 * the start point. */
	if (trace_area2(c) > 0) {
		for (i = 1; i < n - i; i++) {
			struct gsc_point t = c->p[i];

			c->p[i] = c->p[n - i];
			c->p[n - i] = t;
		}
	}
	*out = c;
	c = NULL;
out:
	gsc_contour_free(c);
	free(chain);
	free(ring.q);
	free(pad);
	return rc;
}

static int
trace_has_suffix(const char *s, const char *suffix)
{
	size_t n = strlen(s), k = strlen(suffix);

	return n >= k && strcmp(s + n - k, suffix) == 0;
}

/* gsc_contour_trace of a loaded mask, its message naming the source. */
static int
trace_named(const struct gsc_mask *m, const char *name, struct gsc_contour **out,
	    struct gsc_err *err)
{
	struct gsc_err terr;
	terr.msg[0] = '\0';
	int rc = gsc_contour_trace(m, out, &terr);
	if (rc)
		gsc_err_set(err, rc, "%s: %s", name, terr.msg);
	return rc;
}

int
gsc_contour_load(const char *path, const struct gsc_load_opts *o,
		 struct gsc_contour **out, struct gsc_err *err)
{
	struct gsc_mask *m = NULL;
	int rc;

	assert(path && out);
	*out = NULL;
	if (trace_has_suffix(path, ".txt") || trace_has_suffix(path, ".xy"))
		return gsc_contour_load_text(path, o, out, err);

	rc = gsc_mask_load(path, o, &m, err);
	if (!rc)
		rc = trace_named(m, path, out, err);
	gsc_mask_free(m);
	return rc;
}

int
gsc_contour_load_memory(const void *buf, size_t len, const char *name,
			const struct gsc_load_opts *o, struct gsc_contour **out,
			struct gsc_err *err)
{
	struct gsc_mask *m = NULL;
	FILE *f;
	int rc;

	assert(name && out && (buf || !len));
	*out = NULL;
	if (len == 0)
		return gsc_err_set(err, GSC_EEMPTY, "%s: no data", name);
	/* fmemopen gives a seekable stream, which the decoders need. */
	if (!(f = fmemopen((void *)buf, len, "rb")))
		return gsc_err_set(err, GSC_ENOMEM, "%s: cannot open a stream on memory", name);
	if (!image_format(buf, len)) {
		struct gsc_err terr;
		rc = contour_parse_text(f, name, o, out, &terr);
		fclose(f);
		if (rc) {
			/* "NAME:LINE: why" or "NAME: why", said of both readings. */
			size_t k = strlen(name);
			const char *why = strncmp(terr.msg, name, k) ? terr.msg : terr.msg + k;
			why += *why == ':';
			why += *why == ' ';
			gsc_err_set(err, rc, "%s: neither an image (%s) nor a text contour (%s%s)",
				    name, IMAGE_FORMATS, *why >= '0' && *why <= '9' ? "line " : "",
				    why);
		}
		return rc;
	}
	rc = image_load_stream(f, name, o, &m, err);
	fclose(f);
	if (!rc)
		rc = trace_named(m, name, out, err);
	gsc_mask_free(m);
	return rc;
}
