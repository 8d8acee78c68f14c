/* query.c: retrieval over a store: a query reranks the prefilter's K
 * candidates (or every shape) with the full correspondence cost of core;
 * the all-pairs matrix of section 4 (Fig. 5) over all cores; and the Kimia
 * rank counts, bull's eye and top-1 of a matrix. */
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

/* Keeps hits[0..*n) sorted by cost, at most cap of them. */
static void
query_keep(struct gsc_query_hit *hits, size_t *n, size_t cap,
	   struct gsc_query_hit h)
{
	size_t m;
	if (*n < cap) {
		m = (*n)++;
	} else {
		if (!cap || h.cost >= hits[cap - 1].cost)
			return;
		m = cap - 1;
	}
	while (m > 0 && hits[m - 1].cost > h.cost) {
		hits[m] = hits[m - 1];
		m--;
	}
	hits[m] = h;
}

/* What a match must beat to enter hits (cap of them, *n kept): the worst
 * kept cost once hits is full, so that gsc_match_bounded may abandon the
 * matches that cannot. */
static double
query_bound(const struct gsc_query_hit *hits, size_t n, size_t cap)
{
	return cap && n == cap ? hits[cap - 1].cost : HUGE_VAL;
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

static int query_snapshot_run(struct gsc_index *ix, const struct gsc_desc *q,
			      const struct gsc_query_opts *o,
			      struct gsc_query_hit *hits, size_t *n_hits);

int
gsc_query_run(struct gsc_index *ix, const struct gsc_desc *q,
	      const struct gsc_query_opts *o, struct gsc_query_hit *hits,
	      size_t *n_hits)
{
	*n_hits = 0;
	if (ix->in_tx || ix->in_read)
		return query_snapshot_run(ix, q, o, hits, n_hits);
	/* One snapshot for the parameters, the prefilter and the
	 * descriptors; q was computed with the parameters the caller saw,
	 * which query_check compares with the snapshot's. */
	int rc = gsc_index_read_begin(ix);
	if (rc)
		return rc;
	rc = query_snapshot_run(ix, q, o, hits, n_hits);
	int rc2 = gsc_index_read_end(ix);
	return rc ? rc : rc2;
}

static int
query_shape_snapshot(struct gsc_index *ix, const struct gsc_contour *qc,
		     const struct gsc_desc *qd, const char *name, const char *qname,
		     const struct gsc_query_opts *o, unsigned get, struct gsc_query_result *r)
{
	struct gsc_query_opts qo = *o;
	struct gsc_err e;
	int rc;
	if (qd) {
		/* The caller's descriptor (checked against the store's
		 * parameters by the query). */
	} else if (!qc) {
		if ((rc = gsc_index_get(ix, name, GSC_GET_CONTOUR | GSC_GET_DESC, &r->self))) {
			r->bad_query = rc == GSC_ENOTFOUND;
			return rc;
		}
		qo.exclude = r->self->id;
	} else {
		struct gsc_desc_opts params;
		gsc_index_params(ix, &params);
		if ((rc = gsc_desc_compute(qc, &params, &r->desc, &e))) {
			r->bad_query = 1;
			return ix_fail(ix, rc, "%s: %s", qname, e.msg);
		}
	}
	if (!(r->hits = calloc(qo.top ? qo.top : 1, sizeof *r->hits)) ||
	    !(r->shapes = calloc(qo.top ? qo.top : 1, sizeof *r->shapes)))
		return ix_fail(ix, GSC_ENOMEM, "out of memory");
	size_t nh = 0;
	if ((rc = gsc_query_run(ix, qd ? qd : r->self ? r->self->desc : r->desc, &qo, r->hits,
				&nh)))
		return rc;
	for (; r->n < nh; r->n++)
		if ((rc = gsc_index_get_id(ix, r->hits[r->n].id, get, &r->shapes[r->n])))
			return rc;
	return 0;
}

static int
query_shape_any(struct gsc_index *ix, const struct gsc_contour *qc, const struct gsc_desc *qd,
		const char *name, const char *qname, const struct gsc_query_opts *o,
		unsigned get, struct gsc_query_result *r)
{
	memset(r, 0, sizeof *r);
	if (!qc && !qd && !name)
		return ix_fail(ix, GSC_EINVAL, "a query needs a contour or a stored name");
	if (!qname)
		qname = name ? name : "the query";
	if (ix->in_tx || ix->in_read)
		return query_shape_snapshot(ix, qc, qd, name, qname, o, get, r);
	int rc = gsc_index_read_begin(ix);
	if (rc)
		return rc;
	rc = query_shape_snapshot(ix, qc, qd, name, qname, o, get, r);
	/* A successful end leaves the failure's message as it is. */
	int rc2 = gsc_index_read_end(ix);
	return rc ? rc : rc2;
}

int
gsc_query_shape(struct gsc_index *ix, const struct gsc_contour *qc, const char *name,
		const char *qname, const struct gsc_query_opts *o, unsigned get,
		struct gsc_query_result *r)
{
	return query_shape_any(ix, qc, NULL, qc ? NULL : name, qname, o, get, r);
}

int
gsc_query_shape_desc(struct gsc_index *ix, const struct gsc_desc *qd, const char *qname,
		     const struct gsc_query_opts *o, unsigned get, struct gsc_query_result *r)
{
	return query_shape_any(ix, NULL, qd, NULL, qname, o, get, r);
}

/* One merged hit: its store and its place in that store's result. */
struct shard_hit {
	double cost;
	const char *name;
	size_t store, at;
};

static int
shard_hit_cmp(const void *x, const void *y)
{
	const struct shard_hit *a = x, *b = y;
	if (a->cost != b->cost)
		return a->cost < b->cost ? -1 : 1;
	return strcmp(a->name, b->name);
}

int
gsc_query_shards(struct gsc_index *const *ix, size_t n, const struct gsc_contour *qc,
		 const char *name, const char *qname, const struct gsc_query_opts *o,
		 unsigned get, struct gsc_query_result *r)
{
	if (n == 1)
		return gsc_query_shape(ix[0], qc, name, qname, o, get, r);
	memset(r, 0, sizeof *r);
	if (o->rerank == GSC_RERANK_DIFFUSION)
		return ix_fail(ix[0], GSC_EINVAL, "re-ranking needs the graph of one store; "
						  "with %zu stores give --rerank none", n);
	struct gsc_query_opts qo = *o;
	qo.rerank = GSC_RERANK_NONE;
	/* One collection: the same descriptors everywhere. */
	struct gsc_desc_opts p0, pk;
	char diff[512];
	gsc_index_params(ix[0], &p0);
	for (size_t k = 1; k < n; k++) {
		gsc_index_params(ix[k], &pk);
		if (gsc_desc_opts_diff(&p0, &pk, diff, sizeof diff))
			return ix_fail(ix[0], GSC_EINVAL,
				       "%s: not a shard of %s: descriptor parameters differ (%s)",
				       ix[k]->path, ix[0]->path, diff);
	}
	struct gsc_query_result *part = calloc(n, sizeof *part);
	struct shard_hit *all = NULL;
	int rc = 0;
	size_t holder = n, bad = 0, total = 0;
	if (!part)
		return ix_fail(ix[0], GSC_ENOMEM, "out of memory");
	if (!qc) {
		/* The store that holds the name, then its descriptor for the
		 * others. */
		for (size_t k = 0; k < n && holder == n; k++) {
			rc = gsc_query_shape(ix[k], NULL, name, qname, &qo, get, &part[k]);
			if (!rc) {
				holder = k;
			} else if (rc != GSC_ENOTFOUND) {
				bad = k;
				goto failed;
			} else {
				gsc_query_result_free(&part[k]);
			}
		}
		if (holder == n) {
			r->bad_query = 1;
			rc = ix_fail(ix[0], GSC_ENOTFOUND, "no shape named '%s' in any of the %zu "
							  "stores", name, n);
			goto out;
		}
	}
	for (size_t k = 0; k < n; k++) {
		if (k == holder)
			continue;
		rc = qc ? gsc_query_shape(ix[k], qc, NULL, qname, &qo, get, &part[k])
			: gsc_query_shape_desc(ix[k], part[holder].self->desc, qname, &qo, get,
					       &part[k]);
		if (rc) {
			r->bad_query = part[k].bad_query;
			bad = k;
			goto failed;
		}
	}
	for (size_t k = 0; k < n; k++)
		total += part[k].n;
	if (!(all = malloc((total ? total : 1) * sizeof *all)) ||
	    !(r->hits = calloc(qo.top ? qo.top : 1, sizeof *r->hits)) ||
	    !(r->shapes = calloc(qo.top ? qo.top : 1, sizeof *r->shapes)) ||
	    !(r->store = calloc(qo.top ? qo.top : 1, sizeof *r->store))) {
		rc = ix_fail(ix[0], GSC_ENOMEM, "out of memory");
		goto out;
	}
	size_t m = 0;
	for (size_t k = 0; k < n; k++)
		for (size_t i = 0; i < part[k].n; i++)
			all[m++] = (struct shard_hit){part[k].hits[i].cost,
						      part[k].shapes[i]->name, k, i};
	qsort(all, m, sizeof *all, shard_hit_cmp);
	for (; r->n < m && r->n < qo.top; r->n++) {
		const struct shard_hit *h = &all[r->n];
		r->hits[r->n] = part[h->store].hits[h->at];
		r->shapes[r->n] = part[h->store].shapes[h->at];
		part[h->store].shapes[h->at] = NULL; /* moved */
		r->store[r->n] = h->store;
	}
	/* The query's own descriptor and stored shape move to r. */
	if (qc) {
		r->desc = part[0].desc;
		part[0].desc = NULL;
	} else {
		r->self = part[holder].self;
		part[holder].self = NULL;
	}
	goto out;
failed:
	/* The failing store's message, where the caller reads it. */
	if (bad != 0) {
		char msg[1024];
		snprintf(msg, sizeof msg, "%s", gsc_index_errmsg(ix[bad]));
		ix_fail(ix[0], rc, "%s", msg);
	}
out:
	for (size_t k = 0; k < n; k++) {
		/* Moved shapes are NULL: gsc_index_shape_free takes NULL. */
		gsc_query_result_free(&part[k]);
	}
	free(part);
	free(all);
	return rc;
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

/* Position of id among the graph's rows, or -1. */
static int64_t
query_graph_pos(const struct ix_graph *g, int64_t id)
{
	size_t lo = 0, hi = g->n;
	while (lo < hi) {
		size_t mid = (lo + hi) / 2;
		if (g->id[mid] < id)
			lo = mid + 1;
		else
			hi = mid;
	}
	return lo < g->n && g->id[lo] == id ? (int64_t)lo : -1;
}

/* Re-ranks by query-time diffusion over the stored graph g, seeded by the
 * query's best hits best[0..nbest) (ascending cost): the o->top shapes of
 * the highest diffused affinity into hits, each with its full cost (from
 * best, or matched now through st). */
static int
query_diffuse(struct gsc_index *ix, const struct gsc_desc *q, const struct gsc_query_opts *o,
	      const struct ix_graph *g, const struct gsc_query_hit *best, size_t nbest,
	      sqlite3_stmt *st, struct gsc_match_ws *ws, struct gsc_query_hit *hits,
	      size_t *n_hits)
{
	struct gsc_err e;
	int64_t *seed = malloc((nbest ? nbest : 1) * sizeof *seed);
	double *sc = malloc((nbest ? nbest : 1) * sizeof *sc);
	double *score = malloc((g->n ? g->n : 1) * sizeof *score);
	int rc = 0;
	*n_hits = 0;
	if (!seed || !sc || !score) {
		rc = ix_fail(ix, GSC_ENOMEM, "out of memory");
		goto out;
	}
	for (size_t r = 0; r < nbest; r++) {
		seed[r] = query_graph_pos(g, best[r].id);
		sc[r] = best[r].cost;
	}
	struct gsc_graph gr = {.n = g->n, .k = g->k, .nbr = g->nbr, .cost = g->cost};
	int64_t ex = o->exclude ? query_graph_pos(g, o->exclude) : -1;
	if ((rc = gsc_diffuse_query(&gr, seed, sc, nbest, ex, &o->diffusion, score, &e))) {
		ix_fail(ix, rc, "%s", e.msg);
		goto out;
	}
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
	/* Their full costs beside: known for the seeds, matched for the shapes
	 * the walk found beyond them. */
	for (size_t r = 0; r < *n_hits; r++) {
		hits[r].cost = NAN;
		for (size_t b = 0; b < nbest; b++)
			if (best[b].id == hits[r].id) {
				hits[r].cost = best[b].cost;
				hits[r].prefilter = best[b].prefilter;
			}
		if (!isnan(hits[r].cost))
			continue;
		struct gsc_desc *d;
		if ((rc = query_load(ix, st, hits[r].id, &d)))
			goto out;
		if (!d) {
			hits[r].cost = INFINITY; /* removed meanwhile */
			continue;
		}
		rc = gsc_match(ws, q, d, &o->match, &hits[r].cost, NULL, NULL, &e);
		gsc_desc_free(d);
		if (rc) {
			ix_fail(ix, rc, "%s", e.msg);
			goto out;
		}
	}
out:
	free(seed);
	free(sc);
	free(score);
	return rc;
}

static int
query_snapshot_run(struct gsc_index *ix, const struct gsc_desc *q,
		   const struct gsc_query_opts *o, struct gsc_query_hit *hits,
		   size_t *n_hits)
{
	struct gsc_err e;
	sqlite3_stmt *st = NULL, *byid = NULL;
	struct gsc_match_ws *ws = NULL;
	struct gsc_query_hit *stage = NULL, *best = NULL;
	int64_t *cand = NULL;
	float *cdist = NULL, *pool = NULL;
	struct ix_graph *g = NULL;
	int rc, src;
	*n_hits = 0;
	if ((rc = query_check(ix, q)))
		return rc;
	/* The graph first: a re-ranked query keeps more hits, to seed it. */
	if (o->rerank != GSC_RERANK_NONE && (rc = ix_graph_get(ix, o, &g)))
		return rc;
	if (!g && o->rerank == GSC_RERANK_DIFFUSION)
		return ix_fail(ix, GSC_ESTALE,
			       "%s: no neighbour graph of these options at the store's current "
			       "state; gsc-index graph computes it (or --rerank none)",
			       ix->path);
	size_t nbest = o->top;
	if (g && g->k > nbest)
		nbest = g->k;
	if (!(ws = gsc_match_ws_new()) || !(best = calloc(nbest, sizeof *best)))
		return (gsc_match_ws_free(ws), ix_fail(ix, GSC_ENOMEM, "out of memory"));
	size_t nb = 0;
	src = sqlite3_prepare_v2(ix->db, "SELECT desc, name FROM shape WHERE id = ?", -1, &byid,
				 NULL);
	if (src != SQLITE_OK) {
		rc = ix_sqlite(ix, src, "cannot read");
		goto out;
	}
	if (o->exact) {
		src = sqlite3_prepare_v2(ix->db, "SELECT id, desc, name FROM shape", -1, &st, NULL);
		if (src != SQLITE_OK) {
			rc = ix_sqlite(ix, src, "cannot read");
			goto out;
		}
		while ((src = sqlite3_step(st)) == SQLITE_ROW) {
			struct gsc_query_hit h = {.id = sqlite3_column_int64(st, 0)};
			struct gsc_desc *d;
			if (h.id == o->exclude)
				continue;
			if ((rc = blob_desc_decode(sqlite3_column_blob(st, 1),
						   (size_t)sqlite3_column_bytes(st, 1), &d, &e))) {
				ix_fail(ix, rc, "%s: shape '%s': %s; " IX_REMEDY_DESC, ix->path,
					(const char *)sqlite3_column_text(st, 2), e.msg);
				goto out;
			}
			rc = gsc_match_bounded(ws, q, d, &o->match, query_bound(best, nb, nbest),
					       &h.cost, NULL, NULL, &e);
			gsc_desc_free(d);
			if (rc) {
				ix_fail(ix, rc, "%s", e.msg);
				goto out;
			}
			query_keep(best, &nb, nbest, h);
		}
		if (src != SQLITE_DONE) {
			rc = ix_sqlite(ix, src, "cannot read");
			goto out;
		}
		goto ranked;
	}
	size_t k = (o->candidates > nbest ? o->candidates : nbest) + 1, nk;
	cand = malloc(k * sizeof *cand);
	cdist = malloc(k * sizeof *cdist);
	pool = malloc(ix->pooled_dim * sizeof *pool);
	if (!cand || !cdist || !pool) {
		rc = ix_fail(ix, GSC_ENOMEM, "out of memory");
		goto out;
	}
	if ((rc = gsc_desc_pool_with(q, ix->params.pooling, pool, &e))) {
		ix_fail(ix, rc, "%s", e.msg);
		goto out;
	}
	if ((rc = ix_prefilter_query(ix, pool, k, cand, cdist, &nk)))
		goto out;
	/* Two stages when the matcher is slow: the fast anchor matching of
	 * section 3.2 ranks the K candidates, the requested matcher reranks
	 * the best o->refine of them. */
	struct gsc_match_opts fast = o->match;
	size_t keep = nbest;
	int cascade = query_cascade(o);
	if (cascade) {
		fast.matching = GSC_MATCHING_ANCHOR;
		keep = o->refine > nbest ? o->refine : nbest;
		if (!(stage = calloc(keep, sizeof *stage))) {
			rc = ix_fail(ix, GSC_ENOMEM, "out of memory");
			goto out;
		}
	}
	size_t used = 0, nstage = 0;
	for (size_t c = 0; c < nk && used < k - 1; c++) {
		struct gsc_query_hit h = {.id = cand[c], .prefilter = cdist[c]};
		struct gsc_desc *d;
		if (h.id == o->exclude)
			continue;
		used++;
		if ((rc = query_load(ix, byid, h.id, &d)))
			goto out;
		if (!d)
			continue; /* removed since the prefilter was read */
		rc = gsc_match_bounded(ws, q, d, cascade ? &fast : &o->match,
				       cascade ? HUGE_VAL : query_bound(best, nb, nbest), &h.cost,
				       NULL, NULL, &e);
		gsc_desc_free(d);
		if (rc) {
			ix_fail(ix, rc, "%s", e.msg);
			goto out;
		}
		if (cascade)
			query_keep(stage, &nstage, keep, h);
		else
			query_keep(best, &nb, nbest, h);
	}
	for (size_t c = 0; c < nstage; c++) {
		struct gsc_query_hit h = stage[c];
		struct gsc_desc *d;
		if ((rc = query_load(ix, byid, h.id, &d)))
			goto out;
		if (!d)
			continue;
		rc = gsc_match_bounded(ws, q, d, &o->match, query_bound(best, nb, nbest), &h.cost,
				       NULL, NULL, &e);
		gsc_desc_free(d);
		if (rc) {
			ix_fail(ix, rc, "%s", e.msg);
			goto out;
		}
		query_keep(best, &nb, nbest, h);
	}
ranked:
	if (g) {
		rc = query_diffuse(ix, q, o, g, best, nb, byid, ws, hits, n_hits);
	} else {
		for (size_t r = 0; r < nb && r < o->top; r++) {
			hits[r] = best[r];
			hits[r].score = NAN;
		}
		*n_hits = nb < o->top ? nb : o->top;
	}
out:
	sqlite3_finalize(st);
	sqlite3_finalize(byid);
	gsc_match_ws_free(ws);
	free(stage);
	free(best);
	free(cand);
	free(cdist);
	free(pool);
	return rc;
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
