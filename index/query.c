/* query.c: retrieval over a store: a query reranks the prefilter's K
 * candidates (or every shape) with the full correspondence cost of core;
 * the all-pairs matrix of section 4 (Fig. 5) over all cores; and the Kimia
 * rank counts, bull's eye and top-1 of a matrix. */
#include <math.h>
#include <pthread.h>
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
	return o->refine && o->refine < o->candidates &&
	       (o->match.matching == GSC_MATCHING_DP ||
		o->match.matching == GSC_MATCHING_HUNGARIAN);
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
query_snapshot_run(struct gsc_index *ix, const struct gsc_desc *q,
		   const struct gsc_query_opts *o, struct gsc_query_hit *hits,
		   size_t *n_hits)
{
	struct gsc_err e;
	sqlite3_stmt *st = NULL;
	struct gsc_match_ws *ws = NULL;
	struct gsc_query_hit *stage = NULL;
	int64_t *cand = NULL;
	float *cdist = NULL, *pool = NULL;
	int rc, src;
	*n_hits = 0;
	if ((rc = query_check(ix, q)))
		return rc;
	if (!(ws = gsc_match_ws_new()))
		return ix_fail(ix, GSC_ENOMEM, "out of memory");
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
			rc = gsc_match(ws, q, d, &o->match, &h.cost, NULL, NULL, &e);
			gsc_desc_free(d);
			if (rc) {
				ix_fail(ix, rc, "%s", e.msg);
				goto out;
			}
			query_keep(hits, n_hits, o->top, h);
		}
		if (src != SQLITE_DONE)
			rc = ix_sqlite(ix, src, "cannot read");
		goto out;
	}
	size_t k = (o->candidates > o->top ? o->candidates : o->top) + 1, nk;
	cand = malloc(k * sizeof *cand);
	cdist = malloc(k * sizeof *cdist);
	pool = malloc(ix->pooled_dim * sizeof *pool);
	if (!cand || !cdist || !pool) {
		rc = ix_fail(ix, GSC_ENOMEM, "out of memory");
		goto out;
	}
	if ((rc = gsc_desc_pool(q, pool, &e))) {
		ix_fail(ix, rc, "%s", e.msg);
		goto out;
	}
	if ((rc = ix_prefilter_query(ix, pool, k, cand, cdist, &nk)))
		goto out;
	src = sqlite3_prepare_v2(ix->db, "SELECT desc, name FROM shape WHERE id = ?", -1, &st,
				 NULL);
	if (src != SQLITE_OK) {
		rc = ix_sqlite(ix, src, "cannot read");
		goto out;
	}
	/* Two stages when the matcher is slow: the fast anchor matching of
	 * section 3.2 ranks the K candidates, the requested matcher reranks
	 * the best o->refine of them. */
	struct gsc_match_opts fast = o->match;
	size_t keep = o->top;
	int cascade = query_cascade(o);
	if (cascade) {
		fast.matching = GSC_MATCHING_ANCHOR;
		keep = o->refine > o->top ? o->refine : o->top;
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
		if ((rc = query_load(ix, st, h.id, &d)))
			goto out;
		if (!d)
			continue; /* removed since the prefilter was read */
		rc = gsc_match(ws, q, d, cascade ? &fast : &o->match, &h.cost, NULL, NULL, &e);
		gsc_desc_free(d);
		if (rc) {
			ix_fail(ix, rc, "%s", e.msg);
			goto out;
		}
		if (cascade)
			query_keep(stage, &nstage, keep, h);
		else
			query_keep(hits, n_hits, o->top, h);
	}
	for (size_t c = 0; c < nstage; c++) {
		struct gsc_query_hit h = stage[c];
		struct gsc_desc *d;
		if ((rc = query_load(ix, st, h.id, &d)))
			goto out;
		if (!d)
			continue;
		rc = gsc_match(ws, q, d, &o->match, &h.cost, NULL, NULL, &e);
		gsc_desc_free(d);
		if (rc) {
			ix_fail(ix, rc, "%s", e.msg);
			goto out;
		}
		query_keep(hits, n_hits, o->top, h);
	}
out:
	sqlite3_finalize(st);
	gsc_match_ws_free(ws);
	free(stage);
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
		if (!id || !nm || !lb || !ds || !pl)
			return ix_fail(c->ix, GSC_ENOMEM, "out of memory");
		c->cap = nc;
	}
	size_t i = a->n;
	a->id[i] = s->id;
	a->name[i] = strdup(s->name);
	a->label[i] = s->label ? strdup(s->label) : NULL;
	/* Take the descriptor over: the walk frees the shape after us. */
	a->desc[i] = ((struct gsc_index_shape *)s)->desc;
	((struct gsc_index_shape *)s)->desc = NULL;
	a->n++;
	if (!a->name[i] || (s->label && !a->label[i]))
		return ix_fail(c->ix, GSC_ENOMEM, "out of memory");
	if (gsc_desc_pool(a->desc[i], a->pooled + i * a->pooled_dim, &e))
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

/* All-pairs work, shared by the threads: rows handed out one at a time. */
struct mx_job {
	const struct gsc_index_all *a;
	const struct gsc_match_opts *mo;
	double *D;
	const int64_t *cand; /* NULL: all columns; else kc candidates per row */
	size_t kc;
	const struct gsc_match_opts *fast; /* first stage of a cascade, or NULL */
	size_t refine;
	size_t next, done;
	pthread_mutex_t mu;
	gsc_progress_fn progress;
	void *ctx;
	int rc, cancel;
	char msg[512];
};

/* The refine-th smallest finite cost of row (self excluded), via a copy in
 * tmp; INFINITY if the row has fewer. */
static int
mx_cmp_double(const void *x, const void *y)
{
	double a = *(const double *)x, b = *(const double *)y;
	return (a > b) - (a < b);
}

static double
mx_kth(const double *row, size_t n, size_t self, size_t refine, double *tmp)
{
	size_t m = 0;
	for (size_t k = 0; k < n; k++)
		if (k != self && isfinite(row[k]))
			tmp[m++] = row[k];
	if (m <= refine)
		return INFINITY;
	qsort(tmp, m, sizeof *tmp, mx_cmp_double);
	return tmp[refine - 1];
}

static void *
mx_worker(void *arg)
{
	struct mx_job *j = arg;
	struct gsc_match_ws *ws = gsc_match_ws_new();
	struct gsc_err e;
	size_t n = j->a->n;
	double *tmp = j->fast ? malloc((n ? n : 1) * sizeof *tmp) : NULL;
	if (!ws || (j->fast && !tmp)) {
		gsc_match_ws_free(ws);
		free(tmp);
		pthread_mutex_lock(&j->mu);
		j->rc = GSC_ENOMEM;
		pthread_mutex_unlock(&j->mu);
		return NULL;
	}
	for (;;) {
		pthread_mutex_lock(&j->mu);
		size_t i = j->next++;
		int stop = j->rc || j->cancel;
		pthread_mutex_unlock(&j->mu);
		if (i >= n || stop)
			break;
		double *row = j->D + i * n;
		int rc = 0;
		if (!j->cand) {
			for (size_t k = 0; k < n && !rc; k++)
				row[k] = 0;
			for (size_t k = 0; k < n && !rc; k++)
				if (k != i)
					rc = gsc_match(ws, j->a->desc[i], j->a->desc[k],
						       j->mo, &row[k], NULL, NULL, &e);
		} else {
			for (size_t k = 0; k < n; k++)
				row[k] = INFINITY;
			row[i] = 0;
			/* As gsc_query_run: the fast matcher first, then the
			 * requested one on the best refine candidates. */
			const struct gsc_match_opts *m1 = j->fast ? j->fast : j->mo;
			for (size_t c = 0; c < j->kc && !rc; c++) {
				int64_t k = j->cand[i * j->kc + c];
				if (k >= 0 && (size_t)k != i)
					rc = gsc_match(ws, j->a->desc[i], j->a->desc[k],
						       m1, &row[k], NULL, NULL, &e);
			}
			if (j->fast && !rc) {
				double cut = mx_kth(row, n, i, j->refine, tmp);
				for (size_t k = 0; k < n && !rc; k++) {
					if (k == i || !isfinite(row[k]))
						continue;
					if (row[k] <= cut)
						rc = gsc_match(ws, j->a->desc[i], j->a->desc[k],
							       j->mo, &row[k], NULL, NULL, &e);
					else
						row[k] = INFINITY;
				}
			}
		}
		pthread_mutex_lock(&j->mu);
		if (rc && !j->rc) {
			j->rc = rc;
			snprintf(j->msg, sizeof j->msg, "%.200s: %.300s", j->a->name[i], e.msg);
		}
		j->done++;
		/* Progress from under the lock: calls are serialised. */
		if (j->progress && !j->cancel && j->progress(j->done, n, j->ctx))
			j->cancel = 1;
		pthread_mutex_unlock(&j->mu);
	}
	gsc_match_ws_free(ws);
	free(tmp);
	return NULL;
}

static int
mx_run(struct mx_job *j, size_t jobs)
{
	pthread_t th[256];
	size_t started = 0;
	if (!jobs) {
		long nc = sysconf(_SC_NPROCESSORS_ONLN);
		jobs = nc > 0 ? (size_t)nc : 1;
	}
	if (jobs > 256)
		jobs = 256;
	pthread_mutex_init(&j->mu, NULL);
	for (size_t t = 0; t < jobs; t++)
		if (pthread_create(&th[t], NULL, mx_worker, j) == 0)
			started++;
	if (!started)
		mx_worker(j);
	for (size_t t = 0; t < started; t++)
		pthread_join(th[t], NULL);
	pthread_mutex_destroy(&j->mu);
	if (!j->rc && j->cancel) {
		j->rc = GSC_EINTR;
		snprintf(j->msg, sizeof j->msg, "interrupted");
	}
	return j->rc;
}

int
gsc_matrix_compute(const struct gsc_index_all *a,
		   const struct gsc_match_opts *mo, size_t jobs, double *D,
		   gsc_progress_fn progress, void *ctx, struct gsc_err *err)
{
	struct mx_job j = {.a = a, .mo = mo, .D = D, .progress = progress, .ctx = ctx};
	int rc = mx_run(&j, jobs);
	if (rc)
		gsc_err_set(err, rc, "%s", j.msg);
	return rc;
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
	int64_t *cand = malloc(n * kc * sizeof *cand), *map = malloc(2 * n * sizeof *map);
	int64_t *ids = malloc(kc * sizeof *ids);
	float *dist = malloc(kc * sizeof *dist);
	int rc = 0;
	if (!cand || !map || !ids || !dist) {
		rc = ix_fail(ix, GSC_ENOMEM, "out of memory");
		goto out;
	}
	/* Store ids to positions in a. */
	for (size_t i = 0; i < n; i++) {
		map[2 * i] = a->id[i];
		map[2 * i + 1] = (int64_t)i;
	}
	qsort(map, n, 2 * sizeof *map, mx_cmp_id);
	for (size_t i = 0; i < n && !rc; i++) {
		size_t nk;
		if ((rc = ix_prefilter_query(ix, a->pooled + i * a->pooled_dim, kc, ids,
					     dist, &nk)))
			break;
		for (size_t c = 0; c < kc; c++) {
			int64_t key[2] = {c < nk ? ids[c] : -1, 0}, *hit = NULL;
			if (c < nk)
				hit = bsearch(key, map, n, 2 * sizeof *map, mx_cmp_id);
			cand[i * kc + c] = hit ? hit[1] : -1;
		}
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
	struct gsc_match_opts fast = o->match;
	fast.matching = GSC_MATCHING_ANCHOR;
	struct mx_job j = {.a = a, .mo = &o->match, .D = D, .cand = cand, .kc = kc,
			   .progress = progress, .ctx = ctx};
	if (query_cascade(o)) {
		j.fast = &fast;
		j.refine = o->refine > o->top ? o->refine : o->top;
	}
	if ((rc = mx_run(&j, jobs)))
		ix_fail(ix, rc, "%s", j.msg);
out:
	free(cand);
	free(map);
	free(ids);
	free(dist);
	return rc;
}

struct eval_pair {
	double d;
	size_t k;
};

static int
eval_cmp(const void *x, const void *y)
{
	const struct eval_pair *a = x, *b = y;
	if (a->d != b->d)
		return (a->d > b->d) - (a->d < b->d);
	return (a->k > b->k) - (a->k < b->k);
}

static int
eval_same(const char *a, const char *b)
{
	return a && b && !strcmp(a, b);
}

int
gsc_eval_matrix(const double *D, size_t n, char *const *label, size_t ranks,
		struct gsc_eval *out)
{
	memset(out, 0, sizeof *out);
	if (ranks > 64)
		ranks = 64;
	out->ranks = ranks;
	out->queries = n;
	if (n < 2)
		return 0;
	struct eval_pair *p = malloc(n * sizeof *p);
	if (!p)
		return GSC_ENOMEM;
	size_t bull = 0, bullmax = 0;
	for (size_t i = 0; i < n; i++) {
		size_t m = 0, cs = 1;
		for (size_t k = 0; k < n; k++) {
			if (k == i)
				continue;
			cs += eval_same(label[i], label[k]);
			p[m].d = D[i * n + k];
			p[m].k = k;
			m++;
		}
		qsort(p, m, sizeof *p, eval_cmp);
		for (size_t r = 0; r < ranks && r < m; r++)
			if (isfinite(p[r].d) && eval_same(label[p[r].k], label[i]))
				out->counts[r]++;
		size_t hits = 1;
		for (size_t r = 0; r + 1 < 2 * cs && r < m; r++)
			hits += isfinite(p[r].d) && eval_same(label[p[r].k], label[i]);
		bull += hits;
		bullmax += cs;
	}
	for (size_t r = 0; r < ranks; r++)
		out->sum += out->counts[r];
	out->top1 = (double)out->counts[0] / (double)n;
	out->bullseye = (double)bull / (double)bullmax;
	free(p);
	return 0;
}
