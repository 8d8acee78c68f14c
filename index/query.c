/* query.c: retrieval over a store: a query reranks the prefilter's K
 * candidates (or every shape) with the full correspondence cost of core;
 * the all-pairs matrix of section 4 (Fig. 5) over all cores; and the Kimia
 * rank counts, bull's eye and top-1 of a matrix. */
#include <assert.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "index-priv.h"

void
gsc_query_opts_init(struct gsc_query_opts *o)
{
	memset(o, 0, sizeof *o);
	o->top = 5;
	o->candidates = 320;
	o->refine = 40;
	gsc_match_opts_init(&o->match);
	o->rerank = GSC_RERANK_AUTO;
	gsc_diffusion_opts_init(&o->diffusion);
}

/* Keeps the cap smallest costs seen, ascending, in c[0..*n). */
static void
query_keep_cost(double *c, size_t *n, size_t cap, double v)
{
	size_t m;
	if (*n < cap) {
		m = (*n)++;
	} else {
		if (!cap || !(v < c[cap - 1]))
			return;
		m = cap - 1;
	}
	while (m > 0 && c[m - 1] > v) {
		c[m] = c[m - 1];
		m--;
	}
	c[m] = v;
}

/* What a match must beat to enter the best cap (*n kept): the worst kept
 * cost once they are full, so that gsc_match_bounded may abandon the
 * matches that cannot. */
static double
query_bound(const double *c, size_t n, size_t cap)
{
	/* Just above the worst kept: a cost equal to it is computed exactly,
	 * for the order of equal costs by name. */
	return cap && n == cap ? nextafter(c[cap - 1], HUGE_VAL) : HUGE_VAL;
}

/* The order of candidates and hits whatever the split of the collection:
 * by pooled distance or by cost, then by name. */
static int
cand_cmp_pf(const struct ix_cand *a, const struct ix_cand *b)
{
	if (a->pf != b->pf)
		return a->pf < b->pf ? -1 : 1;
	return strcmp(a->name, b->name);
}

static int
cand_cmp_cost(const struct ix_cand *a, const struct ix_cand *b)
{
	if (a->cost != b->cost)
		return a->cost < b->cost ? -1 : 1;
	return strcmp(a->name, b->name);
}

static int
cand_qsort_pf(const void *x, const void *y)
{
	return cand_cmp_pf(x, y);
}

static int
cand_qsort_cost(const void *x, const void *y)
{
	return cand_cmp_cost(x, y);
}

static void
cands_free(struct ix_cand *c, size_t n)
{
	for (size_t i = 0; c && i < n; i++)
		free(c[i].name);
	free(c);
}

/* Keeps c[0..*n) in cand_cmp_cost order, at most cap of them; h (its name
 * taken over) goes in or is freed, as is the one it pushes out. */
static void
cand_keep(struct ix_cand *c, size_t *n, size_t cap, struct ix_cand h)
{
	size_t m;
	if (*n < cap) {
		m = (*n)++;
	} else {
		if (!cap || cand_cmp_cost(&h, &c[cap - 1]) >= 0) {
			free(h.name);
			return;
		}
		free(c[cap - 1].name);
		m = cap - 1;
	}
	while (m > 0 && cand_cmp_cost(&c[m - 1], &h) > 0) {
		c[m] = c[m - 1];
		m--;
	}
	c[m] = h;
}

static int
query_check(struct gsc_index *ix, const struct gsc_desc *q)
{
	struct gsc_desc_opts *p = &ix->params;
	size_t dim = gsc_desc_opts_dim(p);
	if (q->kind != p->kind || q->dim != dim || q->form != p->form ||
	    (p->n_points && q->n != p->n_points))
		return ix_fail(ix, GSC_EPARAM,
			       "%s: the query descriptor was computed with other parameters than the store's",
			       ix->path);
	return 0;
}

/* Whether the query reranks in two stages (see gsc_query_opts.refine). */
static int
query_cascade(const struct gsc_query_opts *o)
{
	return gsc_match_cascades(&o->match, o->refine, o->candidates);
}

/* Reads and decodes the descriptor of shape id (*d = NULL if it is gone). */
static int
query_load(struct gsc_index *ix, sqlite3_stmt *st, int64_t id,
	   struct gsc_desc **d)
{
	struct gsc_err e;
	*d = NULL;
	sqlite3_reset(st);
	sqlite3_bind_int64(st, 1, id);
	int src = sqlite3_step(st);
	if (src == SQLITE_DONE)
		return 0;
	if (src != SQLITE_ROW)
		return ix_sqlite(ix, src, "cannot read");
	int rc = blob_desc_decode(sqlite3_column_blob(st, 0),
				  (size_t)sqlite3_column_bytes(st, 0), d, &e);
	if (rc)
		return ix_fail(ix, rc, "%s: shape '%s': %s; " IX_REMEDY_DESC, ix->path,
			       sqlite3_column_text(st, 1) ? (const char *)sqlite3_column_text(st, 1)
							  : "?",
			       e.msg);
	return 0;
}

void
gsc_query_result_free(struct gsc_query_result *r)
{
	for (size_t i = 0; r->shapes && i < r->n; i++)
		gsc_index_shape_free(r->shapes[i]);
	free(r->shapes);
	free(r->hits);
	free(r->store);
	if (r->self)
		gsc_index_shape_free(r->self);
	else
		gsc_desc_free(r->desc);
	memset(r, 0, sizeof *r);
}

/* Re-ranks by query-time diffusion over the graph g, seeded by the
 * query's best hits best[0..nbest) (ascending cost; their ids are g's:
 * refs for a collection's graph), exclude (a g id, or 0) left out: the
 * o->top shapes of the highest diffused affinity into hits, each with
 * its full cost if it is a seed's, else NAN (to be matched). */
static int
query_diffuse(const struct gsc_query_opts *o, const struct ix_graph *g,
	      const struct gsc_query_hit *best, size_t nbest, int64_t exclude,
	      struct gsc_query_hit *hits, size_t *n_hits, struct gsc_err *err)
{
	int64_t *seed = malloc((nbest ? nbest : 1) * sizeof *seed);
	double *sc = malloc((nbest ? nbest : 1) * sizeof *sc);
	double *score = malloc((g->n ? g->n : 1) * sizeof *score);
	int rc = 0;
	*n_hits = 0;
	if (!seed || !sc || !score) {
		rc = gsc_err_set(err, GSC_ENOMEM, "out of memory");
		goto out;
	}
	for (size_t r = 0; r < nbest; r++) {
		seed[r] = ix_graph_pos(g, best[r].id);
		sc[r] = best[r].cost;
	}
	struct gsc_graph gr = {.n = g->n, .k = g->k, .nbr = g->nbr, .cost = g->cost};
	int64_t ex = exclude ? ix_graph_pos(g, exclude) : -1;
	if ((rc = gsc_diffuse_query(&gr, seed, sc, nbest, ex, &o->diffusion, score, err)))
		goto out;
	/* The top o->top by score (ties by id), nothing the walk missed. */
	for (size_t j = 0; j < g->n; j++) {
		if (!(score[j] > 0) || (int64_t)j == ex)
			continue;
		struct gsc_query_hit h = {.id = g->id[j], .score = score[j]};
		size_t m;
		if (*n_hits < o->top) {
			m = (*n_hits)++;
		} else if (h.score > hits[o->top - 1].score) {
			m = o->top - 1;
		} else {
			continue;
		}
		while (m > 0 && hits[m - 1].score < h.score) {
			hits[m] = hits[m - 1];
			m--;
		}
		hits[m] = h;
	}
	/* The seeds' full costs beside. */
	for (size_t r = 0; r < *n_hits; r++) {
		hits[r].cost = NAN;
		for (size_t b = 0; b < nbest; b++)
			if (best[b].id == hits[r].id) {
				hits[r].cost = best[b].cost;
				hits[r].prefilter = best[b].prefilter;
			}
	}
out:
	free(seed);
	free(sc);
	free(score);
	return rc;
}

/* ---- one shard's part of a query (the operations of index-priv.h) */

void
ix_shard_srv_init(struct ix_shard_srv *s, struct gsc_index *ix)
{
	memset(s, 0, sizeof *s);
	s->ix = ix;
}

static void
shard_end(struct ix_shard_srv *s)
{
	sqlite3_finalize(s->byid);
	sqlite3_finalize(s->byname);
	s->byid = s->byname = NULL;
	if (s->began)
		gsc_index_read_end(s->ix);
	s->began = 0;
	if (s->own_q)
		gsc_desc_free(s->q);
	s->q = NULL;
	s->own_q = 0;
}

void
ix_shard_srv_done(struct ix_shard_srv *s)
{
	shard_end(s);
	gsc_match_ws_free(s->ws);
	s->ws = NULL;
}

void
ix_shard_ans_clear(struct ix_shard_ans *a)
{
	cands_free(a->cand, a->ncand);
	free(a->cost);
	for (size_t i = 0; a->shapes && i < a->nshapes; i++)
		gsc_index_shape_free(a->shapes[i]);
	free(a->shapes);
	for (int t = 0; t < 3; t++)
		free(a->gtext[t]);
	free(a->gid);
	free(a->gref);
	free(a->gcost);
	memset(a, 0, sizeof *a);
}

void
ix_shard_req_clear(struct ix_shard_req *q)
{
	free(q->own);
	memset(q, 0, sizeof *q);
}

/* The snapshot of a query: the caller's if one is open, else its own;
 * the store's parameters as the snapshot has them. */
static int
shard_begin(struct ix_shard_srv *s, struct ix_shard_ans *a)
{
	struct gsc_index *ix = s->ix;
	int rc;
	shard_end(s);
	if (!ix->in_tx && !ix->in_read) {
		if ((rc = gsc_index_read_begin(ix)))
			return rc;
		s->began = 1;
	}
	gsc_index_params(ix, &a->params);
	if (!s->ws && !(s->ws = gsc_match_ws_new()))
		return ix_fail(ix, GSC_ENOMEM, "out of memory");
	int src = sqlite3_prepare_v2(ix->db, "SELECT desc, name FROM shape WHERE id = ?", -1,
				     &s->byid, NULL);
	if (src == SQLITE_OK)
		src = sqlite3_prepare_v2(ix->db, "SELECT name FROM shape WHERE id = ?", -1,
					 &s->byname, NULL);
	return src == SQLITE_OK ? 0 : ix_sqlite(ix, src, "cannot read");
}

/* The k nearest by the pooled descriptor, exclude left out, with their
 * names (a shape removed since the prefilter was read is left out). */
static int
shard_cands(struct ix_shard_srv *s, size_t k, int64_t exclude, struct ix_shard_ans *a)
{
	struct gsc_index *ix = s->ix;
	struct gsc_err e;
	int64_t *id = malloc((k + 1) * sizeof *id);
	float *dist = malloc((k + 1) * sizeof *dist), *pool = malloc(ix->pooled_dim * sizeof *pool);
	size_t nk = 0;
	int rc = 0;
	if (!id || !dist || !pool || !(a->cand = calloc(k + 1, sizeof *a->cand))) {
		rc = ix_fail(ix, GSC_ENOMEM, "out of memory");
		goto out;
	}
	if ((rc = gsc_desc_pool_with(s->q, ix->params.pooling, pool, &e))) {
		ix_fail(ix, rc, "%s", e.msg);
		goto out;
	}
	if ((rc = ix_prefilter_query(ix, pool, k + 1, id, dist, &nk)))
		goto out;
	for (size_t c = 0; c < nk && a->ncand < k; c++) {
		if (id[c] == exclude)
			continue;
		sqlite3_reset(s->byname);
		sqlite3_bind_int64(s->byname, 1, id[c]);
		int src = sqlite3_step(s->byname);
		if (src == SQLITE_DONE)
			continue;
		if (src != SQLITE_ROW) {
			rc = ix_sqlite(ix, src, "cannot read");
			goto out;
		}
		const char *nm = (const char *)sqlite3_column_text(s->byname, 0);
		struct ix_cand *h = &a->cand[a->ncand];
		*h = (struct ix_cand){.id = id[c], .pf = dist[c]};
		if (!(h->name = strdup(nm ? nm : ""))) {
			rc = ix_fail(ix, GSC_ENOMEM, "out of memory");
			goto out;
		}
		a->ncand++;
	}
out:
	free(id);
	free(dist);
	free(pool);
	return rc;
}

/* The costs of the listed shapes, each bounded by the k-th best so far
 * among them (k = 0: not bounded); NAN for a shape gone meanwhile. */
static int
shard_costs(struct ix_shard_srv *s, const struct gsc_match_opts *m, size_t k,
	    const int64_t *ids, size_t n, struct ix_shard_ans *a)
{
	struct gsc_err e;
	double *kept = malloc((k ? k : 1) * sizeof *kept);
	size_t nk = 0;
	int rc = 0;
	if (!kept || !(a->cost = malloc((n ? n : 1) * sizeof *a->cost))) {
		free(kept);
		return ix_fail(s->ix, GSC_ENOMEM, "out of memory");
	}
	a->ncost = n;
	for (size_t i = 0; i < n; i++) {
		struct gsc_desc *d;
		a->cost[i] = NAN;
		if ((rc = query_load(s->ix, s->byid, ids[i], &d)))
			break;
		if (!d)
			continue;
		rc = gsc_match_bounded(s->ws, s->q, d, m, k ? query_bound(kept, nk, k) : HUGE_VAL,
				       &a->cost[i], NULL, NULL, &e);
		if (rc)
			ix_fail(s->ix, rc, "%s: shape id %lld: %s", s->ix->path, (long long)ids[i],
				e.msg);
		gsc_desc_free(d);
		if (rc)
			break;
		query_keep_cost(kept, &nk, k, a->cost[i]);
	}
	free(kept);
	return rc;
}

/* The k best of every stored shape but exclude, in cand_cmp_cost order. */
static int
shard_exact(struct ix_shard_srv *s, const struct gsc_match_opts *m, size_t k, int64_t exclude,
	    struct ix_shard_ans *a)
{
	struct gsc_index *ix = s->ix;
	struct gsc_err e;
	sqlite3_stmt *st = NULL;
	double *kept = malloc((k ? k : 1) * sizeof *kept);
	size_t nk = 0;
	int rc = 0;
	if (!kept || !(a->cand = calloc(k ? k : 1, sizeof *a->cand))) {
		free(kept);
		return ix_fail(ix, GSC_ENOMEM, "out of memory");
	}
	int src = sqlite3_prepare_v2(ix->db, "SELECT id, desc, name FROM shape", -1, &st, NULL);
	if (src != SQLITE_OK) {
		free(kept);
		return ix_sqlite(ix, src, "cannot read");
	}
	while ((src = sqlite3_step(st)) == SQLITE_ROW) {
		struct ix_cand h = {.id = sqlite3_column_int64(st, 0)};
		const char *nm = (const char *)sqlite3_column_text(st, 2);
		struct gsc_desc *d;
		if (h.id == exclude)
			continue;
		if ((rc = blob_desc_decode(sqlite3_column_blob(st, 1),
					   (size_t)sqlite3_column_bytes(st, 1), &d, &e))) {
			ix_fail(ix, rc, "%s: shape '%s': %s; " IX_REMEDY_DESC, ix->path,
				nm ? nm : "?", e.msg);
			break;
		}
		rc = gsc_match_bounded(s->ws, s->q, d, m, query_bound(kept, nk, k), &h.cost, NULL,
				       NULL, &e);
		gsc_desc_free(d);
		if (rc) {
			ix_fail(ix, rc, "%s", e.msg);
			break;
		}
		query_keep_cost(kept, &nk, k, h.cost);
		if (!(h.name = strdup(nm ? nm : ""))) {
			rc = ix_fail(ix, GSC_ENOMEM, "out of memory");
			break;
		}
		cand_keep(a->cand, &a->ncand, k, h);
	}
	if (!rc && src != SQLITE_DONE)
		rc = ix_sqlite(ix, src, "cannot read");
	sqlite3_finalize(st);
	free(kept);
	return rc;
}

/* The shard's graph as a collection's part: its texts, generation and
 * shapes, and with rows its rows of k entries. */
static int
shard_graph(struct ix_shard_srv *s, size_t k, int rows, struct ix_shard_ans *a)
{
	static const char *const key[3] = {"graph", "graph_generation", "graph_collection"};
	struct gsc_index *ix = s->ix;
	sqlite3_stmt *st = NULL;
	char buf[16384];
	int rc = 0, src;
	for (int t = 0; t < 3; t++) {
		rc = ix_meta_get(ix, key[t], buf, sizeof buf);
		if (rc == GSC_ENOTFOUND)
			buf[0] = 0;
		else if (rc)
			return rc;
		if (!(a->gtext[t] = strdup(buf)))
			return ix_fail(ix, GSC_ENOMEM, "out of memory");
	}
	if ((rc = ix_generation(ix, &a->gen)))
		return rc;
	if (!rows)
		return 0;
	if (k < 1 || k > GRAPH_MAX_K)
		return ix_fail(ix, GSC_EINVAL, "%s: a graph of %zu neighbours", ix->path, k);
	size_t n = 0;
	src = sqlite3_prepare_v2(ix->db, "SELECT count(*) FROM graph", -1, &st, NULL);
	if (src == SQLITE_OK && (src = sqlite3_step(st)) == SQLITE_ROW)
		n = (size_t)sqlite3_column_int64(st, 0);
	sqlite3_finalize(st);
	if (src != SQLITE_ROW)
		return ix_sqlite(ix, src, "cannot read the graph");
	a->gk = k;
	return ix_graph_rows(ix, k, n, &a->grows, &a->gid, &a->gref, &a->gcost);
}

void
ix_shard_do(struct ix_shard_srv *s, const struct ix_shard_req *q, struct ix_shard_ans *a)
{
	struct gsc_index *ix = s->ix;
	int rc = 0;
	ix_shard_ans_clear(a);
	if (q->op != IX_SH_BEGIN && q->op != IX_SH_END && q->op != IX_SH_GRAPH && !s->byid)
		rc = ix_fail(ix, GSC_EINVAL, "%s: a query's request before it began", ix->path);
	else if ((q->op == IX_SH_CANDS || q->op == IX_SH_COSTS || q->op == IX_SH_EXACT) && !s->q)
		rc = ix_fail(ix, GSC_EINVAL, "%s: a request before the query's descriptor",
			     ix->path);
	else
		switch (q->op) {
		case IX_SH_BEGIN:
			rc = shard_begin(s, a);
			break;
		case IX_SH_FIND:
			if (!(a->shapes = calloc(1, sizeof *a->shapes))) {
				rc = ix_fail(ix, GSC_ENOMEM, "out of memory");
				break;
			}
			if (!(rc = gsc_index_get(ix, q->name, q->what | GSC_GET_DESC, &a->shapes[0])))
				a->nshapes = 1;
			break;
		case IX_SH_QUERY:
			if (s->own_q)
				gsc_desc_free(s->q);
			s->q = NULL;
			s->own_q = 0;
			if (!(rc = query_check(ix, q->q)))
				s->q = (struct gsc_desc *)q->q;
			break;
		case IX_SH_CANDS:
			rc = shard_cands(s, q->k, q->exclude, a);
			break;
		case IX_SH_COSTS:
			rc = shard_costs(s, &q->match, q->k, q->ids, q->nids, a);
			break;
		case IX_SH_EXACT:
			rc = shard_exact(s, &q->match, q->k, q->exclude, a);
			break;
		case IX_SH_GET:
			if (!(a->shapes = calloc(q->nids ? q->nids : 1, sizeof *a->shapes))) {
				rc = ix_fail(ix, GSC_ENOMEM, "out of memory");
				break;
			}
			for (; a->nshapes < q->nids && !rc; a->nshapes++)
				rc = gsc_index_get_id(ix, q->ids[a->nshapes], q->what,
						      &a->shapes[a->nshapes]);
			break;
		case IX_SH_END:
			shard_end(s);
			break;
		case IX_SH_GRAPH:
			rc = shard_graph(s, q->k, q->what != 0, a);
			break;
		default:
			rc = ix_fail(ix, GSC_EINVAL, "%s: unknown request %d", ix->path, q->op);
		}
	a->rc = rc;
	if (rc)
		snprintf(a->msg, sizeof a->msg, "%s", gsc_index_errmsg(ix));
}

/* ---- a query across the shards */

struct qc {
	const struct gsc_shard *s;
	size_t n;
	struct ix_shard_srv *srv;  /* n: the local shards' */
	struct ix_shard_ans *ans;  /* n */
	struct ix_shard_req *req;  /* n */
	int *begun;                /* n: END owed */
	struct gsc_err *err;
	struct ix_graph *graph;    /* a collection's graph no handle keeps */
};

/* Sends req[k] to every shard k with go[k] (NULL: all), linked shards
 * first, so that they work while the local ones do; the answers in
 * ans[k].  The first failure (in shard order) is returned, its message in
 * c->err. */
static int
qc_round(struct qc *c, const int *go)
{
	int rc = 0, *sent = calloc(c->n, sizeof *sent);
	char what[1536] = "";
	if (!sent)
		return gsc_err_set(c->err, GSC_ENOMEM, "out of memory");
	for (size_t k = 0; k < c->n; k++) {
		const struct gsc_shard_link *l = c->s[k].link;
		struct gsc_err e;
		unsigned char *b = NULL;
		size_t len = 0;
		if (c->s[k].ix || (go && !go[k]))
			continue;
		assert(l); /* a shard is a store here or a link */
		ix_shard_ans_clear(&c->ans[k]);
		int lrc = ix_shard_req_encode(&c->req[k], &b, &len);
		if (lrc)
			gsc_err_set(&e, lrc, "out of memory");
		else if (!(lrc = l->send(l->ctx, b, len, &e)))
			sent[k] = 1;
		free(b);
		if (lrc) {
			c->ans[k].rc = lrc;
			snprintf(c->ans[k].msg, sizeof c->ans[k].msg, "%s: %s", c->s[k].what, e.msg);
		}
	}
	for (size_t k = 0; k < c->n; k++)
		if (c->s[k].ix && (!go || go[k]))
			ix_shard_do(&c->srv[k], &c->req[k], &c->ans[k]);
	for (size_t k = 0; k < c->n; k++) {
		const struct gsc_shard_link *l = c->s[k].link;
		struct gsc_err e;
		void *b = NULL;
		size_t len = 0;
		if (!sent[k])
			continue;
		int lrc = l->recv(l->ctx, &b, &len, &e);
		if (!lrc)
			lrc = ix_shard_ans_decode(b, len, c->req[k].op, &c->ans[k], &e);
		free(b);
		if (lrc) {
			ix_shard_ans_clear(&c->ans[k]);
			c->ans[k].rc = lrc;
			snprintf(c->ans[k].msg, sizeof c->ans[k].msg, "%s: %s", c->s[k].what, e.msg);
		}
	}
	for (size_t k = 0; k < c->n && !rc; k++)
		if ((!go || go[k]) && c->ans[k].rc) {
			rc = c->ans[k].rc;
			/* Named by its shard, if the shard's own message does not. */
			if (strstr(c->ans[k].msg, c->s[k].what))
				snprintf(what, sizeof what, "%s", c->ans[k].msg);
			else
				snprintf(what, sizeof what, "%s: %s", c->s[k].what, c->ans[k].msg);
		}
	free(sent);
	if (rc)
		gsc_err_set(c->err, rc, "%s", what);
	return rc;
}

/* The same request (op, and what the caller set in c->req[0]) to all. */
static int
qc_all(struct qc *c, int op)
{
	for (size_t k = 0; k < c->n; k++) {
		c->req[k] = c->req[0];
		c->req[k].op = op;
	}
	return qc_round(c, NULL);
}

/* Everything a shard says about the query's hits and candidates comes in
 * global order; per[k] lists the indices of all[] that shard k holds. */
static int
qc_costs(struct qc *c, struct ix_cand *all, const size_t *order, size_t n,
	 const struct gsc_match_opts *m, size_t bound_k)
{
	size_t *cnt = calloc(c->n, sizeof *cnt), **per = calloc(c->n, sizeof *per);
	int64_t **ids = calloc(c->n, sizeof *ids);
	int rc = 0;
	if (!cnt || !per || !ids) {
		rc = gsc_err_set(c->err, GSC_ENOMEM, "out of memory");
		goto out;
	}
	for (size_t k = 0; k < c->n && !rc; k++)
		if (!(per[k] = malloc((n ? n : 1) * sizeof **per)) ||
		    !(ids[k] = malloc((n ? n : 1) * sizeof **ids)))
			rc = gsc_err_set(c->err, GSC_ENOMEM, "out of memory");
	if (rc)
		goto out;
	for (size_t i = 0; i < n; i++) {
		size_t k = all[order[i]].shard;
		per[k][cnt[k]] = order[i];
		ids[k][cnt[k]++] = all[order[i]].id;
	}
	for (size_t k = 0; k < c->n; k++)
		c->req[k] = (struct ix_shard_req){.op = IX_SH_COSTS, .match = *m, .k = bound_k,
						  .ids = ids[k], .nids = cnt[k]};
	if ((rc = qc_round(c, NULL)))
		goto out;
	for (size_t k = 0; k < c->n; k++) {
		if (c->ans[k].ncost != cnt[k]) {
			rc = gsc_err_set(c->err, GSC_EFORMAT, "%s: %zu costs for %zu shapes",
					 c->s[k].what, c->ans[k].ncost, cnt[k]);
			goto out;
		}
		for (size_t i = 0; i < cnt[k]; i++)
			all[per[k][i]].cost = c->ans[k].cost[i];
	}
out:
	for (size_t k = 0; per && k < c->n; k++) {
		free(per[k]);
		if (ids)
			free(ids[k]);
	}
	free(cnt);
	free(per);
	free(ids);
	return rc;
}

/* Keeps in best[0..*nb) the indices of the cap best of all[order[..n)]
 * by (cost, name); a shape gone meanwhile (NAN) is left out. */
static void
qc_keep(const struct ix_cand *all, const size_t *order, size_t n, size_t cap, size_t *best,
	size_t *nb)
{
	*nb = 0;
	for (size_t i = 0; i < n; i++) {
		const struct ix_cand *h = &all[order[i]];
		size_t m;
		if (isnan(h->cost))
			continue;
		if (*nb < cap) {
			m = (*nb)++;
		} else {
			if (!cap || cand_cmp_cost(h, &all[best[cap - 1]]) >= 0)
				continue;
			m = cap - 1;
		}
		while (m > 0 && cand_cmp_cost(&all[best[m - 1]], h) > 0) {
			best[m] = best[m - 1];
			m--;
		}
		best[m] = order[i];
	}
}

/* The hits of the query c->req's descriptor q (set on every shard), into
 * best (*nb of them, nbest at most, ascending): every shard's exact best,
 * or the pipeline of prefilter and rerank. */
static int
qc_rank(struct qc *c, const struct gsc_query_opts *o, size_t nbest, size_t ex_shard,
	int64_t ex_id, struct ix_cand **best, size_t *nb)
{
	struct ix_cand *all = NULL;
	size_t nall = 0, *order = NULL, *kept = NULL, nkept = 0;
	int rc;
	*best = NULL;
	*nb = 0;
	for (size_t k = 0; k < c->n; k++)
		c->req[k] = (struct ix_shard_req){.op = o->exact ? IX_SH_EXACT : IX_SH_CANDS,
						  .match = o->match,
						  .k = o->exact || o->candidates < nbest ? nbest
											   : o->candidates,
						  .exclude = k == ex_shard ? ex_id : 0};
	if ((rc = qc_round(c, NULL)))
		return rc;
	for (size_t k = 0; k < c->n; k++)
		nall += c->ans[k].ncand;
	if (!(all = calloc(nall ? nall : 1, sizeof *all)) ||
	    !(order = malloc((nall ? nall : 1) * sizeof *order)) ||
	    !(kept = malloc((nall ? nall : 1) * sizeof *kept))) {
		rc = gsc_err_set(c->err, GSC_ENOMEM, "out of memory");
		goto out;
	}
	nall = 0;
	for (size_t k = 0; k < c->n; k++) {
		for (size_t i = 0; i < c->ans[k].ncand; i++) {
			all[nall] = c->ans[k].cand[i];
			all[nall++].shard = k;
			c->ans[k].cand[i].name = NULL; /* moved */
		}
	}
	if (o->exact) {
		qsort(all, nall, sizeof *all, cand_qsort_cost);
		nkept = nall < nbest ? nall : nbest;
		for (size_t i = 0; i < nkept; i++)
			kept[i] = i;
		goto done;
	}
	/* The K nearest of the collection are among the K nearest of each
	 * shard. */
	qsort(all, nall, sizeof *all, cand_qsort_pf);
	size_t K = c->req[0].k;
	for (size_t i = K; i < nall; i++)
		free(all[i].name);
	if (nall > K)
		nall = K;
	for (size_t i = 0; i < nall; i++)
		order[i] = i;
	/* Two stages when the matcher is slow: the fast anchor matching of
	 * section 3.2 ranks the K candidates, the requested matcher reranks
	 * the best o->refine of them. */
	if (query_cascade(o)) {
		struct gsc_match_opts fast = o->match;
		size_t keep = o->refine > nbest ? o->refine : nbest;
		fast.matching = GSC_MATCHING_ANCHOR;
		if ((rc = qc_costs(c, all, order, nall, &fast, 0)))
			goto out;
		qc_keep(all, order, nall, keep, kept, &nkept);
		memcpy(order, kept, nkept * sizeof *order);
		if ((rc = qc_costs(c, all, order, nkept, &o->match, nbest)))
			goto out;
		qc_keep(all, order, nkept, nbest, kept, &nkept);
	} else {
		if ((rc = qc_costs(c, all, order, nall, &o->match, nbest)))
			goto out;
		qc_keep(all, order, nall, nbest, kept, &nkept);
	}
done:
	if (!(*best = calloc(nkept ? nkept : 1, sizeof **best))) {
		rc = gsc_err_set(c->err, GSC_ENOMEM, "out of memory");
		goto out;
	}
	for (size_t i = 0; i < nkept; i++) {
		(*best)[i] = all[kept[i]];
		all[kept[i]].name = NULL;
	}
	*nb = nkept;
out:
	cands_free(all, nall);
	free(order);
	free(kept);
	return rc;
}

static int64_t
qc_ref(size_t shard, int64_t id)
{
	return (int64_t)((uint64_t)shard << GRAPH_SHARD_SHIFT) | id;
}

/* The graph across the shards (graph.c), if every shard has its part of
 * the same computation, at the generation and size each has now; *out is
 * NULL otherwise.  Its ids are refs (qc_ref), in shard then id order, so
 * ascending.  Kept by the first shard's handle while its text holds. */
static int
qc_graph(struct qc *c, const struct gsc_query_opts *o, struct ix_graph **out)
{
	size_t k = ix_graph_k(o), total = 0;
	struct gsc_index *home = c->s[0].ix;
	char want[1200];
	int rc;
	*out = NULL;
	for (size_t s = 0; s < c->n; s++)
		c->req[s] = (struct ix_shard_req){.op = IX_SH_GRAPH, .k = k};
	if ((rc = qc_round(c, NULL)))
		return rc;
	const char *coll = c->ans[0].gtext[2], *p = coll;
	size_t nn = 0;
	int off = 0;
	if (sscanf(p, "gsc-collection 1 n=%zu%n", &nn, &off) != 1 || nn != c->n)
		return 0;
	p += off;
	for (size_t s = 0; s < c->n; s++) {
		const struct ix_shard_ans *a = &c->ans[s];
		long long g;
		size_t cnt;
		/* The generation says whether the shard changed (any write bumps
		 * it); the count is part of the computation's name. */
		ix_graph_params_of(o, c->n, s, want, sizeof want);
		if (strcmp(a->gtext[0], want) || strcmp(a->gtext[2], coll) ||
		    strtoll(a->gtext[1], NULL, 10) != a->gen ||
		    sscanf(p, " %lld:%zu:%*x%n", &g, &cnt, &off) != 2 || g != a->gen)
			return 0;
		p += off;
	}
	if (home && home->cgraph && home->cgraph->k == k && home->cgraph_key &&
	    !strcmp(home->cgraph_key, coll)) {
		*out = home->cgraph;
		return 0;
	}
	for (size_t s = 0; s < c->n; s++)
		c->req[s] = (struct ix_shard_req){.op = IX_SH_GRAPH, .k = k, .what = 1};
	if ((rc = qc_round(c, NULL)))
		return rc;
	for (size_t s = 0; s < c->n; s++) {
		if (c->ans[s].gk != k)
			return gsc_err_set(c->err, GSC_EFORMAT, "%s: a graph of %zu, not %zu",
					   c->s[s].what, c->ans[s].gk, k);
		total += c->ans[s].grows;
	}
	struct ix_graph *g = calloc(1, sizeof *g);
	size_t cells = total * k > 0 ? total * k : 1;
	char *key = strdup(coll);
	if (!g || !key || !(g->id = malloc((total ? total : 1) * sizeof *g->id)) ||
	    !(g->nbr = malloc(cells * sizeof *g->nbr)) ||
	    !(g->cost = malloc(cells * sizeof *g->cost))) {
		ix_graph_free(g);
		free(key);
		return gsc_err_set(c->err, GSC_ENOMEM, "out of memory for the graph");
	}
	g->k = k;
	for (size_t s = 0; s < c->n; s++) {
		const struct ix_shard_ans *a = &c->ans[s];
		for (size_t r = 0; r < a->grows; r++, g->n++) {
			g->id[g->n] = qc_ref(s, a->gid[r]);
			memcpy(g->cost + g->n * k, a->gcost + r * k, k * sizeof *g->cost);
			memcpy(g->nbr + g->n * k, a->gref + r * k, k * sizeof *g->nbr);
		}
	}
	/* Refs to positions (a ref to no row of the collection: none). */
	for (size_t r = 0; r < g->n * k; r++) {
		int64_t id = g->nbr[r];
		g->nbr[r] = id >= 0 ? ix_graph_pos(g, id) : -1;
	}
	if (home) {
		ix_graph_free(home->cgraph);
		free(home->cgraph_key);
		home->cgraph = g;
		home->cgraph_key = key;
	} else {
		c->graph = g;
		free(key);
	}
	*out = g;
	return 0;
}

/* The full costs of the hits the diffusion found beyond the seeds (NAN),
 * matched on their shards; a shape gone meanwhile costs INFINITY. */
static int
qc_fill_costs(struct qc *c, const struct gsc_match_opts *m, struct gsc_query_hit *hits,
	      const size_t *shard, size_t n)
{
	struct ix_cand *miss = calloc(n ? n : 1, sizeof *miss);
	size_t *order = malloc((n ? n : 1) * sizeof *order), *at = malloc((n ? n : 1) * sizeof *at);
	size_t nm = 0;
	int rc = 0;
	if (!miss || !order || !at) {
		rc = gsc_err_set(c->err, GSC_ENOMEM, "out of memory");
		goto out;
	}
	for (size_t i = 0; i < n; i++)
		if (isnan(hits[i].cost)) {
			miss[nm] = (struct ix_cand){.id = hits[i].id, .shard = shard ? shard[i] : 0};
			order[nm] = nm;
			at[nm++] = i;
		}
	if (nm && !(rc = qc_costs(c, miss, order, nm, m, 0)))
		for (size_t j = 0; j < nm; j++)
			hits[at[j]].cost = isnan(miss[j].cost) ? INFINITY : miss[j].cost;
out:
	free(miss);
	free(order);
	free(at);
	return rc;
}

/* The shapes of the hits from their shards, in hit order. */
static int
qc_shapes(struct qc *c, const struct gsc_query_hit *hits, const size_t *shard, size_t n,
	  unsigned get, struct gsc_index_shape **out)
{
	size_t *cnt = calloc(c->n, sizeof *cnt);
	int64_t *ids = malloc((n ? n : 1) * c->n * sizeof *ids);
	int *go = calloc(c->n, sizeof *go), rc = 0;
	if (!cnt || !ids || !go) {
		rc = gsc_err_set(c->err, GSC_ENOMEM, "out of memory");
		goto out;
	}
	for (size_t i = 0; i < n; i++) {
		size_t k = shard[i];
		ids[k * n + cnt[k]++] = hits[i].id;
		go[k] = 1;
	}
	for (size_t k = 0; k < c->n; k++)
		c->req[k] = (struct ix_shard_req){.op = IX_SH_GET, .what = get, .ids = ids + k * n,
						  .nids = cnt[k]};
	if ((rc = qc_round(c, go)))
		goto out;
	memset(cnt, 0, c->n * sizeof *cnt);
	for (size_t i = 0; i < n; i++) {
		struct ix_shard_ans *a = &c->ans[shard[i]];
		if (cnt[shard[i]] >= a->nshapes) {
			rc = gsc_err_set(c->err, GSC_EFORMAT, "%s: fewer shapes than asked for",
					 c->s[shard[i]].what);
			for (size_t j = 0; j < i; j++) {
				gsc_index_shape_free(out[j]);
				out[j] = NULL;
			}
			goto out;
		}
		out[i] = a->shapes[cnt[shard[i]]];
		a->shapes[cnt[shard[i]]++] = NULL; /* moved */
	}
out:
	free(cnt);
	free(ids);
	free(go);
	return rc;
}

int
ix_query_collection(const struct gsc_shard *s, size_t n, const struct gsc_contour *qcon,
		    const struct gsc_desc *qd, const char *name, const char *qname,
		    const struct gsc_query_opts *o, size_t ex_shard, int64_t exclude, int get,
		    struct gsc_query_result *r, struct gsc_err *err)
{
	struct qc c = {.s = s, .n = n, .err = err};
	struct gsc_query_opts qo = *o;
	struct ix_cand *best = NULL;
	struct ix_graph *g = NULL;
	size_t nb = 0;
	int64_t ex_id = exclude;
	int rc = 0;
	memset(r, 0, sizeof *r);
	if (!n)
		return gsc_err_set(err, GSC_EINVAL, "a query needs a store");
	if (!qcon && !qd && !name)
		return gsc_err_set(err, GSC_EINVAL, "a query needs a contour or a stored name");
	if (!qname)
		qname = name ? name : "the query";
	if (!(c.srv = calloc(n, sizeof *c.srv)) || !(c.ans = calloc(n, sizeof *c.ans)) ||
	    !(c.req = calloc(n, sizeof *c.req)) || !(c.begun = calloc(n, sizeof *c.begun))) {
		rc = gsc_err_set(err, GSC_ENOMEM, "out of memory");
		goto out;
	}
	for (size_t k = 0; k < n; k++)
		if (s[k].ix)
			ix_shard_srv_init(&c.srv[k], s[k].ix);
	/* Every shard's snapshot, and one collection: the same descriptors
	 * everywhere. */
	rc = qc_all(&c, IX_SH_BEGIN);
	for (size_t k = 0; k < n; k++)
		c.begun[k] = c.ans[k].rc == 0;
	if (rc)
		goto out;
	for (size_t k = 1; k < n; k++) {
		char diff[512];
		if (gsc_desc_opts_diff(&c.ans[0].params, &c.ans[k].params, diff, sizeof diff)) {
			rc = gsc_err_set(err, GSC_EINVAL,
					 "%s: not a shard of %s: descriptor parameters differ (%s)",
					 s[k].what, s[0].what, diff);
			goto out;
		}
	}
	if (qcon) {
		struct gsc_err e;
		if ((rc = gsc_desc_compute(qcon, &c.ans[0].params, &r->desc, &e))) {
			r->bad_query = 1;
			gsc_err_set(err, rc, "%s: %s", qname, e.msg);
			goto out;
		}
		qd = r->desc;
	} else if (!qd) {
		/* The shard that holds the name. */
		for (size_t k = 0; k < n && !r->self; k++) {
			int *go = calloc(n, sizeof *go);
			if (!go) {
				rc = gsc_err_set(err, GSC_ENOMEM, "out of memory");
				goto out;
			}
			go[k] = 1;
			c.req[k] = (struct ix_shard_req){.op = IX_SH_FIND, .name = name,
							 .what = GSC_GET_CONTOUR};
			rc = qc_round(&c, go);
			free(go);
			if (rc == GSC_ENOTFOUND && (n > 1 || k + 1 < n))
				continue;
			if (rc) {
				r->bad_query = rc == GSC_ENOTFOUND;
				goto out;
			}
			if (c.ans[k].nshapes != 1 || !c.ans[k].shapes[0]->desc) {
				rc = gsc_err_set(err, GSC_EFORMAT,
						 "%s: a damaged answer: the stored shape '%s' without "
						 "its descriptor",
						 s[k].what, name);
				goto out;
			}
			r->self = c.ans[k].shapes[0];
			c.ans[k].shapes[0] = NULL;
			ex_shard = k;
			ex_id = r->self->id;
		}
		if (!r->self) {
			r->bad_query = 1;
			rc = gsc_err_set(err, GSC_ENOTFOUND,
					 "no shape named '%s' in any of the %zu stores", name, n);
			goto out;
		}
		qd = r->self->desc;
	}
	c.req[0] = (struct ix_shard_req){.q = qd};
	if ((rc = qc_all(&c, IX_SH_QUERY)))
		goto out;
	/* The graph first: a re-ranked query keeps more hits, to seed it.
	 * One store's own graph, or the graph across the shards. */
	if (qo.rerank != GSC_RERANK_NONE) {
		if (n == 1 && s[0].ix) {
			if ((rc = ix_graph_get(s[0].ix, &qo, &g))) {
				gsc_err_set(err, rc, "%s", gsc_index_errmsg(s[0].ix));
				goto out;
			}
		} else if ((rc = qc_graph(&c, &qo, &g))) {
			goto out;
		}
	}
	if (!g && qo.rerank == GSC_RERANK_DIFFUSION) {
		if (n == 1)
			rc = gsc_err_set(err, GSC_ESTALE,
					 "%s: no neighbour graph of these options at the store's "
					 "current state; gsc-index graph computes it (or --rerank "
					 "none)",
					 s[0].what);
		else
			rc = gsc_err_set(err, GSC_ESTALE,
					 "no neighbour graph of these options across these %zu "
					 "shards, in this order, at their current state; gsc-index "
					 "graph with the same --db computes it (or --rerank none)",
					 n);
		goto out;
	}
	size_t nbest = qo.top;
	if (g && g->k > nbest)
		nbest = g->k;
	if ((rc = qc_rank(&c, &qo, nbest, ex_shard, ex_id, &best, &nb)))
		goto out;
	size_t cap = qo.top ? qo.top : 1;
	if (!(r->hits = calloc(cap, sizeof *r->hits)) ||
	    !(r->shapes = calloc(cap, sizeof *r->shapes)) ||
	    (n > 1 && !(r->store = calloc(cap, sizeof *r->store)))) {
		rc = gsc_err_set(err, GSC_ENOMEM, "out of memory");
		goto out;
	}
	size_t nh = 0;
	if (g) {
		struct gsc_query_hit *bh = calloc(nb ? nb : 1, sizeof *bh);
		struct gsc_query_opts dq = qo;
		if (!bh) {
			rc = gsc_err_set(err, GSC_ENOMEM, "out of memory");
			goto out;
		}
		for (size_t i = 0; i < nb; i++)
			bh[i] = (struct gsc_query_hit){n > 1 ? qc_ref(best[i].shard, best[i].id)
							     : best[i].id,
						       best[i].cost, best[i].pf, NAN};
		int64_t ex = !ex_id ? 0 : n > 1 ? qc_ref(ex_shard, ex_id) : ex_id;
		rc = query_diffuse(&dq, g, bh, nb, ex, r->hits, &nh, err);
		free(bh);
		if (rc)
			goto out;
		for (size_t i = 0; n > 1 && i < nh; i++) {
			r->store[i] = (size_t)((uint64_t)r->hits[i].id >> GRAPH_SHARD_SHIFT);
			r->hits[i].id &= ((int64_t)1 << GRAPH_SHARD_SHIFT) - 1;
		}
		if ((rc = qc_fill_costs(&c, &qo.match, r->hits, r->store, nh)))
			goto out;
	} else {
		for (; nh < nb && nh < qo.top; nh++) {
			r->hits[nh] = (struct gsc_query_hit){best[nh].id, best[nh].cost, best[nh].pf,
							     NAN};
			if (r->store)
				r->store[nh] = best[nh].shard;
		}
	}
	if (get >= 0) {
		size_t *shard = r->store;
		size_t zero[1] = {0};
		if (!shard && nh && !(shard = calloc(nh, sizeof *shard))) {
			rc = gsc_err_set(err, GSC_ENOMEM, "out of memory");
			goto out;
		}
		rc = qc_shapes(&c, r->hits, nh ? shard : zero, nh, (unsigned)get, r->shapes);
		if (shard != r->store)
			free(shard);
		if (rc)
			goto out;
	}
	r->n = nh;
out:
	if (c.begun) {
		/* END to every shard that began, whatever failed. */
		struct gsc_err e;
		c.err = &e;
		int *go = calloc(n, sizeof *go);
		if (go) {
			for (size_t k = 0; k < n; k++) {
				go[k] = c.begun[k];
				c.req[k] = (struct ix_shard_req){.op = IX_SH_END};
			}
			int erc = qc_round(&c, go);
			if (erc && !rc) {
				rc = erc;
				gsc_err_set(err, erc, "%s", e.msg);
			}
			free(go);
		}
	}
	for (size_t k = 0; c.srv && k < n; k++)
		if (s[k].ix)
			ix_shard_srv_done(&c.srv[k]);
	for (size_t k = 0; c.ans && k < n; k++)
		ix_shard_ans_clear(&c.ans[k]);
	free(c.srv);
	free(c.ans);
	free(c.req);
	free(c.begun);
	ix_graph_free(c.graph);
	cands_free(best, nb);
	return rc;
}

int
gsc_query_collection(const struct gsc_shard *s, size_t n, const struct gsc_contour *qc,
		     const char *name, const char *qname, const struct gsc_query_opts *o,
		     unsigned get, struct gsc_query_result *r, struct gsc_err *err)
{
	return ix_query_collection(s, n, qc, NULL, qc ? NULL : name, qname, o, 0, 0, (int)get, r, err);
}

int
gsc_query_shards(struct gsc_index *const *ix, size_t n, const struct gsc_contour *qc,
		 const char *name, const char *qname, const struct gsc_query_opts *o,
		 unsigned get, struct gsc_query_result *r)
{
	struct gsc_shard *s = calloc(n ? n : 1, sizeof *s);
	struct gsc_err e;
	memset(r, 0, sizeof *r);
	if (!s)
		return ix_fail(ix[0], GSC_ENOMEM, "out of memory");
	for (size_t k = 0; k < n; k++)
		s[k] = (struct gsc_shard){.ix = ix[k], .what = ix[k]->path};
	int rc = ix_query_collection(s, n, qc, NULL, qc ? NULL : name, qname, o, 0, 0, (int)get, r, &e);
	free(s);
	return rc ? ix_fail(ix[0], rc, "%s", e.msg) : 0;
}

int
gsc_query_shape(struct gsc_index *ix, const struct gsc_contour *qc, const char *name,
		const char *qname, const struct gsc_query_opts *o, unsigned get,
		struct gsc_query_result *r)
{
	return gsc_query_shards(&ix, 1, qc, name, qname, o, get, r);
}

int
gsc_query_shape_desc(struct gsc_index *ix, const struct gsc_desc *qd, const char *qname,
		     const struct gsc_query_opts *o, unsigned get, struct gsc_query_result *r)
{
	struct gsc_shard s = {.ix = ix, .what = ix->path};
	struct gsc_err e;
	int rc = ix_query_collection(&s, 1, NULL, qd, NULL, qname, o, 0, 0, (int)get, r, &e);
	return rc ? ix_fail(ix, rc, "%s", e.msg) : 0;
}

int
gsc_query_run(struct gsc_index *ix, const struct gsc_desc *q, const struct gsc_query_opts *o,
	      struct gsc_query_hit *hits, size_t *n_hits)
{
	struct gsc_shard s = {.ix = ix, .what = ix->path};
	struct gsc_query_result r;
	struct gsc_err e;
	*n_hits = 0;
	int rc = ix_query_collection(&s, 1, NULL, q, NULL, NULL, o, 0, o->exclude, -1, &r, &e);
	if (rc) {
		gsc_query_result_free(&r);
		return ix_fail(ix, rc, "%s", e.msg);
	}
	memcpy(hits, r.hits, r.n * sizeof *hits);
	*n_hits = r.n;
	gsc_query_result_free(&r);
	return 0;
}
void
gsc_index_all_free(struct gsc_index_all *a)
{
	if (!a)
		return;
	for (size_t i = 0; i < a->n; i++) {
		free(a->name[i]);
		free(a->label[i]);
		gsc_desc_free(a->desc[i]);
	}
	free(a->id);
	free(a->name);
	free(a->label);
	free(a->desc);
	free(a->pooled);
	free(a->hash);
	free(a);
}

struct all_ctx {
	struct gsc_index_all *a;
	size_t cap;
	struct gsc_index *ix;
};

static int
all_add(const struct gsc_index_shape *s, void *vctx)
{
	struct all_ctx *c = vctx;
	struct gsc_index_all *a = c->a;
	struct gsc_err e;
	if (a->n == c->cap) {
		size_t nc = c->cap ? 2 * c->cap : 256;
		int64_t *id = realloc(a->id, nc * sizeof *id);
		if (id)
			a->id = id;
		char **nm = realloc(a->name, nc * sizeof *nm);
		if (nm)
			a->name = nm;
		char **lb = realloc(a->label, nc * sizeof *lb);
		if (lb)
			a->label = lb;
		struct gsc_desc **ds = realloc(a->desc, nc * sizeof *ds);
		if (ds)
			a->desc = ds;
		float *pl = realloc(a->pooled, nc * a->pooled_dim * sizeof *pl);
		if (pl)
			a->pooled = pl;
		uint8_t *hs = realloc(a->hash, nc * 16);
		if (hs)
			a->hash = hs;
		if (!id || !nm || !lb || !ds || !pl || !hs)
			return ix_fail(c->ix, GSC_ENOMEM, "out of memory");
		c->cap = nc;
	}
	size_t i = a->n;
	a->id[i] = s->id;
	memcpy(a->hash + 16 * i, s->hash, 16);
	a->name[i] = strdup(s->name);
	a->label[i] = s->label ? strdup(s->label) : NULL;
	/* Take the descriptor over: the walk frees the shape after us. */
	a->desc[i] = ((struct gsc_index_shape *)s)->desc;
	((struct gsc_index_shape *)s)->desc = NULL;
	a->n++;
	if (!a->name[i] || (s->label && !a->label[i]))
		return ix_fail(c->ix, GSC_ENOMEM, "out of memory");
	if (gsc_desc_pool_with(a->desc[i], c->ix->params.pooling, a->pooled + i * a->pooled_dim,
			       &e))
		return ix_fail(c->ix, GSC_ENOMEM, "%s", e.msg);
	return 0;
}

int
gsc_index_all_load(struct gsc_index *ix, struct gsc_index_all **out)
{
	struct all_ctx c = {.ix = ix};
	*out = NULL;
	if (!(c.a = calloc(1, sizeof *c.a)))
		return ix_fail(ix, GSC_ENOMEM, "out of memory");
	c.a->pooled_dim = ix->pooled_dim;
	int rc = gsc_index_foreach(ix, GSC_GET_DESC, all_add, &c);
	if (rc) {
		gsc_index_all_free(c.a);
		return rc;
	}
	*out = c.a;
	return 0;
}

static int
mx_cmp_id(const void *x, const void *y)
{
	const int64_t *a = x, *b = y;
	return (a[0] > b[0]) - (a[0] < b[0]);
}

int
gsc_matrix_prefiltered(struct gsc_index *ix, const struct gsc_index_all *a,
		       const struct gsc_query_opts *o, size_t jobs, double *D,
		       gsc_progress_fn progress, void *ctx)
{
	size_t n = a->n, kc = (o->candidates > o->top ? o->candidates : o->top) + 1;
	/* No more columns than shapes: --candidates 1000000 over a small store
	 * asked for n x 10^6 entries (790 MB at 99 shapes). */
	if (kc > n)
		kc = n ? n : 1;
	int64_t *cand = malloc(n * kc * sizeof *cand), *map = malloc(2 * n * sizeof *map);
	int rc = 0;
	if (!cand || !map) {
		rc = ix_fail(ix, GSC_ENOMEM, "out of memory");
		goto out;
	}
	/* Store ids to positions in a. */
	for (size_t i = 0; i < n; i++) {
		map[2 * i] = a->id[i];
		map[2 * i + 1] = (int64_t)i;
	}
	qsort(map, n, 2 * sizeof *map, mx_cmp_id);
	/* Every row's candidates in one search on every job. */
	rc = ix_prefilter_query_many(ix, a->pooled, a->pooled_dim, NULL, n, kc, jobs, cand);
	for (size_t i = 0; i < n * kc && !rc; i++) {
		int64_t key[2] = {cand[i], 0}, *hit = NULL;
		if (cand[i] >= 0)
			hit = bsearch(key, map, n, 2 * sizeof *map, mx_cmp_id);
		cand[i] = hit ? hit[1] : -1;
	}
	if (rc)
		goto out;
	/* Self may or may not be among the candidates: keep kc - 1 others,
	 * as a query that excludes itself would. */
	for (size_t i = 0; i < n; i++) {
		size_t kept = 0;
		for (size_t c = 0; c < kc; c++) {
			int64_t k = cand[i * kc + c];
			if (k == (int64_t)i || kept == kc - 1)
				cand[i * kc + c] = -1;
			else if (k >= 0)
				kept++;
		}
	}
	struct gsc_matrix_opts mo;
	struct gsc_err e;
	gsc_matrix_opts_init(&mo);
	mo.match = o->match;
	mo.jobs = jobs;
	mo.cand = cand;
	mo.kc = kc;
	/* The cascade exactly when a query of these options has one. */
	mo.refine = query_cascade(o) ? (o->refine > o->top ? o->refine : o->top) : 0;
	mo.progress = progress;
	mo.ctx = ctx;
	mo.names = a->name;
	mo.runner = o->runner;
	if ((rc = gsc_matrix(a->desc, n, &mo, D, &e)))
		ix_fail(ix, rc, "%s", e.msg);
out:
	free(cand);
	free(map);
	return rc;
}
