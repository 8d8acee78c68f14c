/* wire.c: the bytes of a sharded query's requests and answers
 * (gsc_query_collection, query.c) for a shard that another process holds,
 * and that process's side, gsc_shard_server_answer.  The transport is the
 * caller's (gsc-dist.h sends them as MPI messages).
 *
 * A message is a magic "GSQ1", the request's op (one byte), then its
 * fields; integers and floats in the sender's byte order and struct
 * gsc_match_opts as its bytes (both sides run the same build, as the MPI
 * batch jobs assume), strings as a 64-bit length (all ones: none) and
 * their bytes, descriptors and contours as the store's float BLOB layouts
 * (blob.c; exact, no deflate: a query's descriptor goes once a shard).
 *   request:  op, k, exclude, what, match, nids, ids, name, q
 *   answer:   op, rc, then the message (rc != 0) or the op's result:
 *             BEGIN the parameters' text (gsc_desc_opts_format); FIND and
 *             GET the shapes (id, name, path, label, hash, contour, desc);
 *             CANDS and EXACT the candidates (id, pf, cost, name); COSTS
 *             the costs.
 * Every length is checked against what is left before it is read, and
 * counts against what their items need at least: a damaged message is
 * GSC_EFORMAT, never a read past its end or a huge allocation. */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "index-priv.h"

static const unsigned char wire_magic[4] = {'G', 'S', 'Q', '1'};
#define WIRE_NONE UINT64_MAX

struct wbuf {
	unsigned char *p;
	size_t n, cap;
	int oom;
};

/* Room for n more bytes at the end of w (NULL once out of memory). */
static unsigned char *
w_reserve(struct wbuf *w, size_t n)
{
	size_t at = w->n;
	if (w->oom)
		return NULL;
	if (w->n + n > w->cap) {
		size_t nc = w->cap ? w->cap : 256;
		while (nc < w->n + n)
			nc *= 2;
		unsigned char *np = realloc(w->p, nc);
		if (!np) {
			w->oom = 1;
			return NULL;
		}
		w->p = np;
		w->cap = nc;
	}
	w->n += n;
	return w->p + at;
}

static void
w_put(struct wbuf *w, const void *b, size_t n)
{
	unsigned char *p = w_reserve(w, n);
	if (p && n)
		memcpy(p, b, n);
}

static void
w_u64(struct wbuf *w, uint64_t v)
{
	w_put(w, &v, sizeof v);
}

static void
w_str(struct wbuf *w, const char *s)
{
	w_u64(w, s ? strlen(s) : WIRE_NONE);
	if (s)
		w_put(w, s, strlen(s));
}

/* A descriptor or a contour as its float BLOB, encoded in place after its
 * length (0: none). */
static void
w_desc(struct wbuf *w, const struct gsc_desc *d)
{
	size_t len = d ? blob_desc_size(d) : 0;
	w_u64(w, len);
	unsigned char *p = w_reserve(w, len);
	if (p && len)
		blob_desc_encode(d, p);
}

static void
w_contour(struct wbuf *w, const struct gsc_contour *c)
{
	size_t len = c ? blob_contour_size(c) : 0;
	w_u64(w, len);
	unsigned char *p = w_reserve(w, len);
	if (p && len)
		blob_contour_encode(c, p);
}

static void
w_head(struct wbuf *w, int op)
{
	unsigned char o = (unsigned char)op;
	w_put(w, wire_magic, sizeof wire_magic);
	w_put(w, &o, 1);
}

static int
w_done(struct wbuf *w, unsigned char **out, size_t *len)
{
	if (w->oom) {
		free(w->p);
		return GSC_ENOMEM;
	}
	*out = w->p;
	*len = w->n;
	return 0;
}

struct rbuf {
	const unsigned char *p;
	size_t n, at;
	int bad;
};

static const void *
r_get(struct rbuf *r, size_t n)
{
	if (r->bad || n > r->n - r->at) {
		r->bad = 1;
		return NULL;
	}
	const void *p = r->p + r->at;
	r->at += n;
	return p;
}

static uint64_t
r_u64(struct rbuf *r)
{
	uint64_t v = 0;
	const void *p = r_get(r, sizeof v);
	if (p)
		memcpy(&v, p, sizeof v);
	return v;
}

/* A count of items of at least each bytes: no more than what is left. */
static size_t
r_count(struct rbuf *r, size_t each)
{
	uint64_t v = r_u64(r);
	if (r->bad || v > (r->n - r->at) / each) {
		r->bad = 1;
		return 0;
	}
	return (size_t)v;
}

/* A string, copied (*s NULL for none); 0, or GSC_ENOMEM. */
static int
r_str(struct rbuf *r, char **s)
{
	uint64_t len = r_u64(r);
	*s = NULL;
	if (r->bad || len == WIRE_NONE)
		return 0;
	const char *p = r_get(r, len > SIZE_MAX - 1 ? SIZE_MAX : (size_t)len);
	if (!p)
		return 0;
	if (memchr(p, 0, (size_t)len)) {
		r->bad = 1;
		return 0;
	}
	if (!(*s = malloc((size_t)len + 1)))
		return GSC_ENOMEM;
	memcpy(*s, p, (size_t)len);
	(*s)[len] = 0;
	return 0;
}

static int
r_head(struct rbuf *r, int *op)
{
	const unsigned char *m = r_get(r, sizeof wire_magic), *o = r_get(r, 1);
	if (!m || !o || memcmp(m, wire_magic, sizeof wire_magic))
		return r->bad = 1;
	*op = *o;
	return 0;
}

static int
r_fail(struct rbuf *r, struct gsc_err *err, const char *what)
{
	return gsc_err_set(err, GSC_EFORMAT, "a damaged %s: byte %zu of %zu", what, r->at, r->n);
}

int
ix_shard_req_encode(const struct ix_shard_req *q, unsigned char **out, size_t *len)
{
	struct wbuf w = {0};
	uint32_t what = q->what;
	w_head(&w, q->op);
	w_u64(&w, q->k);
	w_u64(&w, (uint64_t)q->exclude);
	w_put(&w, &what, sizeof what);
	w_put(&w, &q->match, sizeof q->match);
	w_u64(&w, q->nids);
	w_put(&w, q->ids, q->nids * sizeof *q->ids);
	w_str(&w, q->name);
	w_desc(&w, q->op == IX_SH_QUERY ? q->q : NULL);
	return w_done(&w, out, len);
}

int
ix_shard_req_decode(const void *b, size_t len, struct ix_shard_req *q, struct gsc_err *err)
{
	struct rbuf r = {b, len, 0, 0};
	struct gsc_err e;
	int op;
	memset(q, 0, sizeof *q);
	if (r_head(&r, &op))
		return r_fail(&r, err, "request");
	q->op = op;
	uint64_t k = r_u64(&r);
	/* A request's count: candidates or hits, at most the library's
	 * bound (a shard's answers are no longer than its shapes besides). */
	if (k > GSC_QUERY_MAX_CANDIDATES + 1)
		r.bad = 1;
	q->k = (size_t)k;
	q->exclude = (int64_t)r_u64(&r);
	const void *p = r_get(&r, sizeof(uint32_t));
	uint32_t what = 0;
	if (p)
		memcpy(&what, p, sizeof what);
	q->what = what;
	if ((p = r_get(&r, sizeof q->match)))
		memcpy(&q->match, p, sizeof q->match);
	q->nids = r_count(&r, sizeof(int64_t));
	const void *ids = r_get(&r, q->nids * sizeof(int64_t));
	char *name = NULL;
	if (r_str(&r, &name))
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	size_t dl = r_count(&r, 1);
	const void *db = r_get(&r, dl);
	if (r.bad || r.at != r.n) {
		free(name);
		return r_fail(&r, err, "request");
	}
	/* The ids and the name in one block the request owns. */
	size_t nl = name ? strlen(name) + 1 : 0;
	if (!(q->own = malloc(q->nids * sizeof(int64_t) + nl + 1))) {
		free(name);
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	}
	memcpy(q->own, ids, q->nids * sizeof(int64_t));
	q->ids = q->own;
	if (name) {
		char *nm = (char *)q->own + q->nids * sizeof(int64_t);
		memcpy(nm, name, nl);
		q->name = nm;
		free(name);
	}
	if (dl) {
		struct gsc_desc *d;
		int rc = blob_desc_decode(db, dl, &d, &e);
		if (rc) {
			ix_shard_req_clear(q);
			return gsc_err_set(err, rc, "a request's descriptor: %s", e.msg);
		}
		q->q = d;
	} else if (q->op == IX_SH_QUERY) {
		ix_shard_req_clear(q);
		return gsc_err_set(err, GSC_EFORMAT, "a damaged request: a query without its "
						     "descriptor");
	}
	return 0;
}

static void
w_shape(struct wbuf *w, const struct gsc_index_shape *s)
{
	w_u64(w, (uint64_t)s->id);
	w_str(w, s->name);
	w_str(w, s->path);
	w_str(w, s->label);
	w_put(w, s->hash, sizeof s->hash);
	w_contour(w, s->contour);
	w_desc(w, s->desc);
}

static int
r_shape(struct rbuf *r, struct gsc_index_shape **out, struct gsc_err *err)
{
	struct gsc_index_shape *s = calloc(1, sizeof *s);
	struct gsc_err e;
	int rc = 0;
	*out = NULL;
	if (!s)
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	s->id = (int64_t)r_u64(r);
	if (r_str(r, &s->name) || r_str(r, &s->path) || r_str(r, &s->label)) {
		gsc_index_shape_free(s);
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	}
	const void *h = r_get(r, sizeof s->hash);
	if (h)
		memcpy(s->hash, h, sizeof s->hash);
	size_t cl = r_count(r, 1);
	const void *cb = r_get(r, cl);
	size_t dl = r_count(r, 1);
	const void *db = r_get(r, dl);
	if (r->bad || !s->name || !s->path) {
		gsc_index_shape_free(s);
		return r_fail(r, err, "answer");
	}
	if (cl && (rc = blob_contour_decode(cb, cl, &s->contour, &e)))
		gsc_err_set(err, rc, "an answer's contour: %s", e.msg);
	else if (dl && (rc = blob_desc_decode(db, dl, &s->desc, &e)))
		gsc_err_set(err, rc, "an answer's descriptor: %s", e.msg);
	if (rc) {
		gsc_index_shape_free(s);
		return rc;
	}
	*out = s;
	return 0;
}

int
ix_shard_ans_encode(const struct ix_shard_ans *a, int op, unsigned char **out, size_t *len)
{
	struct wbuf w = {0};
	char params[1024];
	w_head(&w, op);
	w_u64(&w, (uint64_t)(int64_t)a->rc);
	if (a->rc) {
		w_str(&w, a->msg);
		return w_done(&w, out, len);
	}
	switch (op) {
	case IX_SH_BEGIN:
		gsc_desc_opts_format(&a->params, params, sizeof params);
		w_str(&w, params);
		break;
	case IX_SH_FIND:
	case IX_SH_GET:
		w_u64(&w, a->nshapes);
		for (size_t i = 0; i < a->nshapes; i++)
			w_shape(&w, a->shapes[i]);
		break;
	case IX_SH_CANDS:
	case IX_SH_EXACT:
		w_u64(&w, a->ncand);
		for (size_t i = 0; i < a->ncand; i++) {
			w_u64(&w, (uint64_t)a->cand[i].id);
			w_put(&w, &a->cand[i].pf, sizeof a->cand[i].pf);
			w_put(&w, &a->cand[i].cost, sizeof a->cand[i].cost);
			w_str(&w, a->cand[i].name);
		}
		break;
	case IX_SH_COSTS:
		w_u64(&w, a->ncost);
		w_put(&w, a->cost, a->ncost * sizeof *a->cost);
		break;
	case IX_SH_GRAPH: {
		size_t sent = a->gid ? a->grows : 0;
		for (int t = 0; t < 3; t++)
			w_str(&w, a->gtext[t]);
		w_u64(&w, (uint64_t)a->gen);
		w_u64(&w, a->count);
		w_u64(&w, a->grows);
		w_u64(&w, a->gk);
		w_u64(&w, sent);
		w_put(&w, a->gid, sent * sizeof *a->gid);
		w_put(&w, a->gref, sent * a->gk * sizeof *a->gref);
		w_put(&w, a->gcost, sent * a->gk * sizeof *a->gcost);
		break;
	}
	default:
		break;
	}
	return w_done(&w, out, len);
}

int
ix_shard_ans_decode(const void *b, size_t len, int op, struct ix_shard_ans *a,
		    struct gsc_err *err)
{
	struct rbuf r = {b, len, 0, 0};
	int aop, rc = 0;
	char *s = NULL;
	ix_shard_ans_clear(a);
	if (r_head(&r, &aop) || aop != op)
		return r_fail(&r, err, "answer");
	a->rc = (int)(int64_t)r_u64(&r);
	if (r.bad)
		return r_fail(&r, err, "answer");
	if (a->rc) {
		if (r_str(&r, &s))
			return gsc_err_set(err, GSC_ENOMEM, "out of memory");
		snprintf(a->msg, sizeof a->msg, "%s", s ? s : "failed");
		free(s);
		return r.bad || r.at != r.n ? r_fail(&r, err, "answer") : 0;
	}
	switch (op) {
	case IX_SH_BEGIN:
		if (r_str(&r, &s))
			return gsc_err_set(err, GSC_ENOMEM, "out of memory");
		if (!r.bad && (!s || gsc_desc_opts_parse(s, &a->params, err))) {
			free(s);
			return s ? GSC_EFORMAT : r_fail(&r, err, "answer");
		}
		free(s);
		break;
	case IX_SH_FIND:
	case IX_SH_GET: {
		/* A shape takes at least 6 lengths, an id and its hash. */
		size_t n = r_count(&r, 7 * sizeof(uint64_t) + 16);
		if (!(a->shapes = calloc(n ? n : 1, sizeof *a->shapes)))
			return gsc_err_set(err, GSC_ENOMEM, "out of memory");
		for (; a->nshapes < n && !r.bad; a->nshapes++)
			if ((rc = r_shape(&r, &a->shapes[a->nshapes], err)))
				break;
		break;
	}
	case IX_SH_CANDS:
	case IX_SH_EXACT: {
		size_t n = r_count(&r, 2 * sizeof(uint64_t) + sizeof(float) + sizeof(double));
		if (!(a->cand = calloc(n ? n : 1, sizeof *a->cand)))
			return gsc_err_set(err, GSC_ENOMEM, "out of memory");
		for (; a->ncand < n && !r.bad; a->ncand++) {
			struct ix_cand *c = &a->cand[a->ncand];
			const void *p;
			c->id = (int64_t)r_u64(&r);
			if ((p = r_get(&r, sizeof c->pf)))
				memcpy(&c->pf, p, sizeof c->pf);
			if ((p = r_get(&r, sizeof c->cost)))
				memcpy(&c->cost, p, sizeof c->cost);
			if (r_str(&r, &c->name)) {
				rc = gsc_err_set(err, GSC_ENOMEM, "out of memory");
				break;
			}
			if (!r.bad && !c->name)
				r.bad = 1;
		}
		break;
	}
	case IX_SH_COSTS: {
		size_t n = r_count(&r, sizeof(double));
		const void *p = r_get(&r, n * sizeof(double));
		if (!(a->cost = malloc((n ? n : 1) * sizeof *a->cost)))
			return gsc_err_set(err, GSC_ENOMEM, "out of memory");
		if (p)
			memcpy(a->cost, p, n * sizeof *a->cost);
		a->ncost = n;
		break;
	}
	case IX_SH_GRAPH: {
		for (int t = 0; t < 3; t++) {
			if (r_str(&r, &a->gtext[t]))
				return gsc_err_set(err, GSC_ENOMEM, "out of memory");
			if (!r.bad && !a->gtext[t])
				r.bad = 1;
		}
		a->gen = (int64_t)r_u64(&r);
		a->count = (size_t)r_u64(&r);
		a->grows = (size_t)r_u64(&r);
		uint64_t gk = r_u64(&r);
		/* A row takes an id and gk refs and costs. */
		if (gk > GRAPH_MAX_K) {
			r.bad = 1;
			break;
		}
		a->gk = (size_t)gk;
		size_t sent = r_count(&r, 8 + 16 * a->gk);
		if (r.bad)
			break;
		size_t cells = sent * a->gk;
		const void *pi = r_get(&r, sent * 8), *pr = r_get(&r, cells * 8),
			   *pc = r_get(&r, cells * 8);
		/* The rows sent are the rows (none: the state alone). */
		a->grows = sent;
		if (r.bad || !sent)
			break;
		if (!(a->gid = malloc(sent * sizeof *a->gid)) ||
		    !(a->gref = malloc((cells ? cells : 1) * sizeof *a->gref)) ||
		    !(a->gcost = malloc((cells ? cells : 1) * sizeof *a->gcost))) {
			rc = gsc_err_set(err, GSC_ENOMEM, "out of memory");
			break;
		}
		memcpy(a->gid, pi, sent * 8);
		memcpy(a->gref, pr, cells * 8);
		memcpy(a->gcost, pc, cells * 8);
		/* Ids of a store, ascending; entries refs or -1. */
		for (size_t i = 0; i < sent && !r.bad; i++)
			if (a->gid[i] < 1 || a->gid[i] >= (int64_t)1 << GRAPH_SHARD_SHIFT ||
			    (i && a->gid[i] <= a->gid[i - 1]))
				r.bad = 1;
		for (size_t i = 0; i < cells && !r.bad; i++)
			if (a->gref[i] < -1)
				r.bad = 1;
		break;
	}
	default:
		break;
	}
	if (!rc && (r.bad || r.at != r.n))
		rc = r_fail(&r, err, "answer");
	if (rc)
		ix_shard_ans_clear(a);
	return rc;
}

/* ---- the serving side */

struct gsc_shard_server {
	struct ix_shard_srv srv;
	struct ix_shard_ans ans;
	char failure[1024]; /* no store: every answer says why */
};

struct gsc_shard_server *
gsc_shard_server_new(struct gsc_index *ix, const char *failure)
{
	struct gsc_shard_server *s = calloc(1, sizeof *s);
	if (!s)
		return NULL;
	ix_shard_srv_init(&s->srv, ix);
	if (!ix)
		snprintf(s->failure, sizeof s->failure, "%s", failure ? failure : "no store");
	return s;
}

int
gsc_shard_server_answer(struct gsc_shard_server *s, const void *msg, size_t len, void **ans,
			size_t *alen)
{
	struct ix_shard_req q;
	struct gsc_err e;
	unsigned char *b = NULL;
	int op = 0, rc = ix_shard_req_decode(msg, len, &q, &e);
	*ans = NULL;
	*alen = 0;
	if (!rc && !s->srv.ix) {
		op = q.op;
		ix_shard_ans_clear(&s->ans);
		s->ans.rc = GSC_EIO;
		snprintf(s->ans.msg, sizeof s->ans.msg, "%s", s->failure);
		gsc_desc_free((struct gsc_desc *)q.q);
		ix_shard_req_clear(&q);
	} else if (rc) {
		/* Answered as a failure of the op it claims to be, if any. */
		if (len > sizeof wire_magic)
			op = ((const unsigned char *)msg)[sizeof wire_magic];
		ix_shard_ans_clear(&s->ans);
		s->ans.rc = rc;
		snprintf(s->ans.msg, sizeof s->ans.msg, "%s: %s", s->srv.ix ? s->srv.ix->path : "shard", e.msg);
	} else {
		op = q.op;
		ix_shard_do(&s->srv, &q, &s->ans);
		if (q.op == IX_SH_QUERY && !s->ans.rc) {
			s->srv.own_q = 1; /* the decoded descriptor is the srv's now */
			q.q = NULL;
		}
		gsc_desc_free((struct gsc_desc *)q.q);
		ix_shard_req_clear(&q);
	}
	rc = ix_shard_ans_encode(&s->ans, op, &b, alen);
	ix_shard_ans_clear(&s->ans);
	*ans = b;
	return rc;
}

void
gsc_shard_server_free(struct gsc_shard_server *s)
{
	if (!s)
		return;
	ix_shard_srv_done(&s->srv);
	ix_shard_ans_clear(&s->ans);
	free(s);
}
