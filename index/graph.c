/* graph.c: the neighbour graph of a store (issue 8): each stored shape's
 * k nearest stored shapes by the full correspondence cost, found as a
 * query would find them (the prefilter's candidates, the cascade), kept in
 * the store so that a query can diffuse over it (gsc_diffuse_query) without
 * anything being rebuilt.
 *
 * Table graph (store.c):
 *   id     INTEGER PK  a shape's id
 *   hash   BLOB        the shape's content hash when its row was computed
 *                      (a changed file keeps its id; this tells)
 *   nbrs   BLOB        m <= k pairs (id i64 LE, cost f64 LE), nearest first
 * Meta "graph": "gsc-graph 1 k=K candidates=C refine=R match=<options>",
 * meta "graph_generation": the store's generation the graph is complete
 * for.  A query uses the graph only when both match (a write bumps the
 * generation, an update brings the graph to it); gsc_index_rebuild drops
 * it (the costs change with the descriptors).
 *
 * An update is resumable.  Its computed rows are committed in batches
 * (graph_batch rows, each batch one transaction) as rows of the job in
 * progress: their hash is 17 bytes, the content hash and a byte saying
 * whether the shape was new or changed when the job began (2) or its row
 * was recomputed for a changed neighbour (1) -- the two cases the update's
 * last step tells apart.  Meta "graph_job": "GEN FULL PARAMS", the
 * generation, --full (0 or 1) and the parameters text of the job.  A
 * query never sees a job's rows as complete: graph_generation is not
 * written before the job's last transaction (and is deleted by its first
 * when the parameters change).  A later update of the same generation and
 * parameters (and not --full over a job that was not) takes the job's
 * rows as computed and does the rest, so that its result is the one the
 * job would have given; any other update drops them.  Readers of the
 * first layout skip 17-byte rows (computed again).
 *
 * An update reads every shape into memory (gsc_index_all_load): its cost
 * is one query a computed row, over all cores (or over the ranks of an
 * MPI job: gsc_query_opts.runner). */
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <xxhash.h>

#include "index-priv.h"

#define GRAPH_ENTRY 16 /* bytes of one (id, cost) pair */

/* The parameters text of a graph computed with o. */
static void
graph_params(const struct gsc_query_opts *o, char *buf, size_t cap)
{
	char m[512];
	gsc_match_opts_format(&o->match, m, sizeof m);
	snprintf(buf, cap, "gsc-graph 1 k=%zu candidates=%zu refine=%zu match=%s",
		 ix_graph_k(o), o->candidates, o->refine, m);
}

static void
graph_put_u64(unsigned char *p, uint64_t v)
{
	for (int i = 0; i < 8; i++)
		p[i] = (unsigned char)(v >> (8 * i));
}

static uint64_t
graph_get_u64(const unsigned char *p)
{
	uint64_t v = 0;
	for (int i = 7; i >= 0; i--)
		v = v << 8 | p[i];
	return v;
}

/* Encodes a row of up to k entries (nbr, cost; nbr < 0 ends it) into blob
 * as the graph table keeps it (id LE, cost LE); an entry's id is id[nbr]
 * (positions of a store's shapes), or nbr itself for id NULL (refs of a
 * collection).  Returns the entries written. */
static size_t
graph_encode(const int64_t *nbr, const double *cost, size_t k, const int64_t *id,
	     unsigned char *blob)
{
	size_t e = 0;
	for (; e < k && nbr[e] >= 0; e++) {
		uint64_t c;
		memcpy(&c, &cost[e], 8);
		graph_put_u64(blob + GRAPH_ENTRY * e, (uint64_t)(id ? id[nbr[e]] : nbr[e]));
		graph_put_u64(blob + GRAPH_ENTRY * e + 8, c);
	}
	return e;
}

int
ix_graph_decode(const unsigned char *b, size_t len, size_t k, int64_t *id, double *cost)
{
	size_t m = len / GRAPH_ENTRY;
	if (len % GRAPH_ENTRY || m > k)
		return -1;
	for (size_t r = 0; r < k; r++) {
		id[r] = -1;
		cost[r] = INFINITY;
	}
	for (size_t r = 0; r < m; r++) {
		uint64_t c = graph_get_u64(b + GRAPH_ENTRY * r + 8);
		id[r] = (int64_t)graph_get_u64(b + GRAPH_ENTRY * r);
		memcpy(&cost[r], &c, 8);
		if (!(cost[r] >= 0 && cost[r] < INFINITY) || (r && cost[r] < cost[r - 1]))
			return -1;
	}
	return 0;
}

int
gsc_index_graph_state(struct gsc_index *ix, const struct gsc_query_opts *o, int *present,
		      int *usable, size_t *rows)
{
	char have[1024], want[1024], gg[64];
	int64_t gen, n = 0;
	*present = *usable = 0;
	*rows = 0;
	int rc = ix_meta_get(ix, "graph", have, sizeof have);
	if (rc == GSC_ENOTFOUND)
		return 0;
	if (rc || (rc = ix_generation(ix, &gen)))
		return rc;
	*present = 1;
	sqlite3_stmt *st = NULL;
	if (sqlite3_prepare_v2(ix->db, "SELECT count(*) FROM graph", -1, &st, NULL) == SQLITE_OK &&
	    sqlite3_step(st) == SQLITE_ROW)
		n = sqlite3_column_int64(st, 0);
	sqlite3_finalize(st);
	*rows = (size_t)n;
	graph_params(o, want, sizeof want);
	rc = ix_meta_get(ix, "graph_generation", gg, sizeof gg);
	if (rc && rc != GSC_ENOTFOUND)
		return rc;
	*usable = !rc && !strcmp(have, want) && strtoll(gg, NULL, 10) == gen;
	return 0;
}

/* Position of id in the sorted (id, position) pairs map[0..n). */
static int64_t
graph_pos(const int64_t *map, size_t n, int64_t id)
{
	size_t lo = 0, hi = n;
	while (lo < hi) {
		size_t mid = (lo + hi) / 2;
		if (map[2 * mid] < id)
			lo = mid + 1;
		else
			hi = mid;
	}
	return lo < n && map[2 * lo] == id ? map[2 * lo + 1] : -1;
}

static int
graph_cmp_id(const void *x, const void *y)
{
	const int64_t *a = x, *b = y;
	return (a[0] > b[0]) - (a[0] < b[0]);
}

/* (id, position) pairs of a, sorted by id; free with free. */
static int64_t *
graph_map(const struct gsc_index_all *a)
{
	int64_t *map = malloc((a->n ? 2 * a->n : 2) * sizeof *map);
	if (!map)
		return NULL;
	for (size_t i = 0; i < a->n; i++) {
		map[2 * i] = a->id[i];
		map[2 * i + 1] = (int64_t)i;
	}
	qsort(map, a->n, 2 * sizeof *map, graph_cmp_id);
	return map;
}

/* The graph's rows as positions of a: nbr/cost n x k; have[i] = 1 if shape
 * i has a row of its current content: a complete one if old, a row of the
 * job in progress if job is not NULL (then job[i] = its flag, 1 or 2).
 * Rows of removed shapes are counted in *removed. */
static int
graph_read(struct gsc_index *ix, const struct gsc_index_all *a, const int64_t *map, size_t k,
	   int64_t *nbr, double *cost, unsigned char *have, int old, unsigned char *job,
	   size_t *removed)
{
	sqlite3_stmt *st = NULL;
	int src = sqlite3_prepare_v2(ix->db, "SELECT id, hash, nbrs FROM graph", -1, &st, NULL);
	int64_t *ids = malloc(k * sizeof *ids);
	int rc = 0;
	*removed = 0;
	if (!ids) {
		sqlite3_finalize(st);
		return ix_fail(ix, GSC_ENOMEM, "out of memory");
	}
	if (src != SQLITE_OK) {
		free(ids);
		return ix_sqlite(ix, src, "cannot read the graph");
	}
	while ((src = sqlite3_step(st)) == SQLITE_ROW) {
		int64_t i = graph_pos(map, a->n, sqlite3_column_int64(st, 0));
		if (i < 0) {
			(*removed)++;
			continue;
		}
		const unsigned char *h = sqlite3_column_blob(st, 1);
		int hb = sqlite3_column_bytes(st, 1);
		int pend = hb == 17 && job && (h[16] == 1 || h[16] == 2);
		if (!(pend || (hb == 16 && old)) || memcmp(h, a->hash + 16 * i, 16))
			continue; /* changed since, or not wanted: computed again */
		double *c = cost + (size_t)i * k;
		if (ix_graph_decode(sqlite3_column_blob(st, 2), (size_t)sqlite3_column_bytes(st, 2), k,
				 ids, c))
			continue; /* damaged: computed again */
		for (size_t r = 0; r < k; r++)
			nbr[(size_t)i * k + r] = ids[r] < 0 ? -1 : graph_pos(map, a->n, ids[r]);
		have[i] = 1;
		if (pend)
			job[i] = h[16];
	}
	if (src != SQLITE_DONE)
		rc = ix_sqlite(ix, src, "cannot read the graph");
	sqlite3_finalize(st);
	free(ids);
	return rc;
}

/* Inserts (j, c) into row i's ascending list of k, if it belongs there. */
static int
graph_offer(int64_t *nbr, double *cost, size_t k, int64_t j, double c)
{
	for (size_t r = 0; r < k; r++)
		if (nbr[r] == j)
			return 0;
	if (!(c < cost[k - 1]))
		return 0;
	size_t at = k - 1;
	while (at > 0 && cost[at - 1] > c) {
		cost[at] = cost[at - 1];
		nbr[at] = nbr[at - 1];
		at--;
	}
	cost[at] = c;
	nbr[at] = j;
	return 1;
}

/* Inserts (or replaces) the rows of the positions pos[0..m): a complete
 * row (flag 0: a 16-byte hash) or a row of the job in progress (flag 1 or
 * 2, flag[i]: the 17th byte).  Inside the caller's transaction. */
static int
graph_put(struct gsc_index *ix, const struct gsc_index_all *a, size_t k, const int64_t *nbr,
	  const double *cost, const size_t *pos, size_t m, const unsigned char *flag)
{
	sqlite3_stmt *st = NULL;
	unsigned char *blob = malloc(k * GRAPH_ENTRY), h[17];
	if (!blob)
		return ix_fail(ix, GSC_ENOMEM, "out of memory");
	int src = sqlite3_prepare_v2(ix->db,
				     "INSERT OR REPLACE INTO graph(id, hash, nbrs) VALUES (?, ?, ?)",
				     -1, &st, NULL);
	for (size_t p = 0; p < m && src == SQLITE_OK; p++) {
		size_t i = pos[p], e = graph_encode(nbr + i * k, cost + i * k, k, a->id, blob);
		memcpy(h, a->hash + 16 * i, 16);
		h[16] = flag ? flag[i] : 0;
		sqlite3_reset(st);
		sqlite3_bind_int64(st, 1, a->id[i]);
		sqlite3_bind_blob(st, 2, h, flag ? 17 : 16, SQLITE_TRANSIENT);
		sqlite3_bind_blob(st, 3, blob, (int)(e * GRAPH_ENTRY), SQLITE_STATIC);
		src = sqlite3_step(st);
		src = src == SQLITE_DONE ? SQLITE_OK : src;
	}
	sqlite3_finalize(st);
	free(blob);
	return src == SQLITE_OK ? 0 : ix_sqlite(ix, src, "cannot write the graph");
}

/* Opens the write transaction of a batch or of the end: GSC_ESTALE if
 * the store changed since gen. */
static int
graph_begin(struct gsc_index *ix, int64_t gen)
{
	int64_t now;
	int rc = gsc_index_begin(ix);
	if (rc)
		return rc;
	if (!(rc = ix_generation(ix, &now)) && now != gen)
		rc = ix_fail(ix, GSC_ESTALE, "%s: the store changed while its graph was computed; "
					     "run gsc-index graph again", ix->path);
	int src = rc ? SQLITE_OK
		     : sqlite3_exec(ix->db,
				    "CREATE TABLE IF NOT EXISTS graph(id INTEGER PRIMARY KEY,"
				    " hash BLOB NOT NULL, nbrs BLOB NOT NULL);",
				    NULL, NULL, NULL);
	if (src != SQLITE_OK)
		rc = ix_sqlite(ix, src, "cannot write the graph");
	if (rc)
		ix_rollback(ix);
	return rc;
}

/* Commits one batch of the job: the rows pos[0..m) with their flags; the
 * first batch of a new job also drops the rows of any earlier job, writes
 * the job's marker and, when the parameters change, takes the old graph
 * out of use. */
static int
graph_batch(struct gsc_index *ix, const struct gsc_index_all *a, size_t k, const int64_t *nbr,
	    const double *cost, const size_t *pos, size_t m, const unsigned char *flag,
	    int64_t gen, const char *marker, int first, int same)
{
	int rc = graph_begin(ix, gen);
	if (rc)
		return rc;
	if (first) {
		int src = sqlite3_exec(ix->db, same ? "DELETE FROM graph WHERE length(hash) != 16;"
					       : "DELETE FROM graph WHERE length(hash) != 16;"
						 "DELETE FROM meta WHERE key = 'graph_generation';",
				       NULL, NULL, NULL);
		if (src != SQLITE_OK)
			rc = ix_sqlite(ix, src, "cannot write the graph");
		if (!rc)
			rc = ix_meta_set(ix, "graph_job", marker);
	}
	if (!rc)
		rc = graph_put(ix, a, k, nbr, cost, pos, m, flag);
	if (rc) {
		ix_rollback(ix);
		return rc;
	}
	return gsc_index_commit(ix);
}

/* The last transaction: the dirty rows complete, the rows of shapes no
 * longer stored and of any job dropped, the parameters and generation
 * written, the job's marker removed. */
static int
graph_finish(struct gsc_index *ix, const struct gsc_index_all *a, size_t k, const int64_t *nbr,
	     const double *cost, const unsigned char *dirty, int64_t gen, const char *params)
{
	size_t *pos = malloc((a->n ? a->n : 1) * sizeof *pos), m = 0;
	if (!pos)
		return ix_fail(ix, GSC_ENOMEM, "out of memory");
	for (size_t i = 0; i < a->n; i++)
		if (dirty[i])
			pos[m++] = i;
	int rc = graph_begin(ix, gen);
	if (rc) {
		free(pos);
		return rc;
	}
	int src = sqlite3_exec(ix->db,
			       "DELETE FROM graph WHERE id NOT IN (SELECT id FROM shape)"
			       " OR length(hash) != 16;"
			       "DELETE FROM meta WHERE key = 'graph_job';",
			       NULL, NULL, NULL);
	if (src != SQLITE_OK)
		rc = ix_sqlite(ix, src, "cannot write the graph");
	if (!rc)
		rc = graph_put(ix, a, k, nbr, cost, pos, m, NULL);
	char g[32];
	snprintf(g, sizeof g, "%lld", (long long)gen);
	if (!rc && !(rc = ix_meta_set(ix, "graph", params)))
		rc = ix_meta_set(ix, "graph_generation", g);
	free(pos);
	if (rc) {
		ix_rollback(ix);
		return rc;
	}
	return gsc_index_commit(ix);
}

/* Rows committed a batch: enough for a resume to save most of the work,
 * few enough transactions (and, over MPI, few enough rounds) to cost
 * nothing measurable. */
static size_t
graph_batch_rows(size_t nrows)
{
	size_t b = nrows / 10;
	return b < 16 ? 16 : b > 256 ? 256 : b;
}

/* Progress over every batch of an update. */
struct graph_progress {
	gsc_progress_fn fn;
	void *ctx;
	size_t off, total;
};

static int
graph_progress_cb(size_t done, size_t total, void *ctx)
{
	struct graph_progress *p = ctx;
	(void)total;
	return p->fn ? p->fn(p->off + done, p->total, p->ctx) : 0;
}

int
gsc_index_graph_update(struct gsc_index *ix, const struct gsc_query_opts *o, size_t jobs,
		       int full, gsc_progress_fn progress, void *ctx, struct gsc_graph_stats *st)
{
	struct gsc_graph_stats dummy;
	struct gsc_index_all *a = NULL;
	struct gsc_match_ws *ws = NULL;
	char params[1024], have[1024], marker[1100], jm[1100];
	int64_t *map = NULL, *nbr = NULL, *cand = NULL, *rn = NULL, gen;
	double *cost = NULL, *rcst = NULL;
	unsigned char *fresh = NULL, *dirty = NULL, *job = NULL;
	size_t *rows = NULL, nrows = 0, k = ix_graph_k(o);
	size_t kc = (o->candidates > k ? o->candidates : k) + 1, done = 0;
	int rc, resume = 0, same = 0;
	struct gsc_err e;
	if (!st)
		st = &dummy;
	memset(st, 0, sizeof *st);
	if ((rc = gsc_diffusion_opts_check(&o->diffusion, &e)) ||
	    (rc = gsc_match_opts_check(&o->match, &e)))
		return ix_fail(ix, rc, "%s", e.msg);
	graph_params(o, params, sizeof params);
	/* One snapshot for the shapes, the old graph and the generation. */
	if ((rc = gsc_index_read_begin(ix)))
		return rc;
	if ((rc = ix_generation(ix, &gen)) || (rc = gsc_index_all_load(ix, &a)))
		goto read_done;
	size_t n = a->n;
	map = graph_map(a);
	nbr = malloc((n * k > 0 ? n * k : 1) * sizeof *nbr);
	cost = malloc((n * k > 0 ? n * k : 1) * sizeof *cost);
	fresh = calloc(n ? n : 1, 1);
	dirty = calloc(n ? n : 1, 1);
	job = calloc(n ? n : 1, 1);
	rows = malloc((n ? n : 1) * sizeof *rows);
	if (!map || !nbr || !cost || !fresh || !dirty || !job || !rows) {
		rc = ix_fail(ix, GSC_ENOMEM, "out of memory for the graph of %zu shapes", n);
		goto read_done;
	}
	for (size_t i = 0; i < n * k; i++) {
		nbr[i] = -1;
		cost[i] = INFINITY;
	}
	same = ix_meta_get(ix, "graph", have, sizeof have) == 0 && !strcmp(have, params);
	/* A job in progress of this generation and these options is taken
	 * up (with its own --full: its rows are those of a full run). */
	long long jgen;
	int jfull, off = 0;
	if (ix_meta_get(ix, "graph_job", jm, sizeof jm) == 0 &&
	    sscanf(jm, "%lld %d %n", &jgen, &jfull, &off) == 2 && off > 0 &&
	    jgen == (long long)gen && !strcmp(jm + off, params) && (jfull == 1 || jfull == 0) &&
	    (jfull || !full)) {
		resume = 1;
		full = jfull;
	}
	snprintf(marker, sizeof marker, "%lld %d %s", (long long)gen, full ? 1 : 0, params);
	if ((same && !full) || resume)
		rc = graph_read(ix, a, map, k, nbr, cost, fresh, same && !full,
				resume ? job : NULL, &st->removed);
read_done:
	gsc_index_read_end(ix);
	if (rc)
		goto out;
	/* The rows to compute: shapes without a fresh row, and shapes whose
	 * list names one that is gone or changed (for a job's rows: one that
	 * was new or changed when it began).  A job's rows are not computed
	 * again, but are its rows all the same (job[i] 1 or 2). */
	for (size_t i = 0; i < n; i++) {
		if (job[i]) {
			dirty[i] = 1;
			st->resumed++;
			continue;
		}
		int redo = !fresh[i];
		for (size_t r = 0; r < k && !redo; r++) {
			int64_t j = nbr[i * k + r];
			redo = j >= 0 ? !fresh[j] || job[j] == 2 : r < k && isfinite(cost[i * k + r]);
		}
		/* A list shorter than k in a store that has grown past it. */
		if (!redo && n > k && nbr[i * k + k - 1] < 0)
			redo = 1;
		if (redo) {
			rows[nrows++] = i;
			dirty[i] = 1;
			job[i] = fresh[i] ? 1 : 2;
		}
	}
	/* Candidates as a query's: the prefilter's K, itself left out. */
	cand = malloc((nrows * kc > 0 ? nrows * kc : 1) * sizeof *cand);
	if (!cand) {
		rc = ix_fail(ix, GSC_ENOMEM, "out of memory");
		goto out;
	}
	if (!o->exact && nrows) {
		/* Every row's candidates in one search on every job. */
		if ((rc = ix_prefilter_query_many(ix, a->pooled, a->pooled_dim, rows, nrows, kc,
						  jobs, cand)))
			goto out;
		for (size_t r = 0; r < nrows; r++)
			for (size_t c = 0; c < kc; c++) {
				int64_t id = cand[r * kc + c];
				int64_t p = id >= 0 ? graph_pos(map, n, id) : -1;
				cand[r * kc + c] = p == (int64_t)rows[r] ? -1 : p;
			}
	}
	struct graph_progress gp = {progress, ctx, 0, nrows};
	struct gsc_matrix_opts mo;
	gsc_matrix_opts_init(&mo);
	mo.match = o->match;
	mo.jobs = jobs;
	mo.kc = kc;
	mo.refine = !o->exact && gsc_match_cascades(&o->match, o->refine, o->candidates)
			    ? (o->refine > o->top ? o->refine : o->top)
			    : 0;
	mo.progress = graph_progress_cb;
	mo.ctx = &gp;
	mo.names = a->name;
	mo.runner = o->runner;
	size_t batch = graph_batch_rows(nrows);
	rn = malloc(batch * k * sizeof *rn);
	rcst = malloc(batch * k * sizeof *rcst);
	if (!rn || !rcst) {
		rc = ix_fail(ix, GSC_ENOMEM, "out of memory");
		goto out;
	}
	/* The rows in batches, each committed as rows of the job. */
	for (size_t lo = 0; lo < nrows; lo += batch) {
		size_t m = nrows - lo < batch ? nrows - lo : batch;
		mo.cand = o->exact ? NULL : cand + lo * kc;
		gp.off = lo;
		rc = gsc_knn(a->desc, n, rows + lo, m, &mo, k, rn, rcst, &e);
		if (rc) {
			ix_fail(ix, rc, "%s", e.msg);
			goto stopped;
		}
		for (size_t r = 0; r < m; r++) {
			memcpy(nbr + rows[lo + r] * k, rn + r * k, k * sizeof *nbr);
			memcpy(cost + rows[lo + r] * k, rcst + r * k, k * sizeof *cost);
		}
		if ((rc = graph_batch(ix, a, k, nbr, cost, rows + lo, m, job, gen, marker,
				      lo == 0 && !resume, same)))
			goto stopped;
		done = lo + m;
	}
	st->computed = nrows;
	/* A new shape may belong in the lists of the rows kept: offered to
	 * those of its own nearest, with their cost onto it (in index order,
	 * a job's resumed rows among them). */
	if (!(ws = gsc_match_ws_new())) {
		rc = ix_fail(ix, GSC_ENOMEM, "out of memory");
		goto out;
	}
	for (size_t x = 0; x < n; x++) {
		if (job[x] != 2)
			continue; /* kept, or recomputed: not new */
		for (size_t m = 0; m < k; m++) {
			int64_t y = nbr[x * k + m];
			double c;
			/* Rows computed by this update (or its job) saw every
			 * shape; a kept row takes each new shape offered, also
			 * after a first one changed it. */
			if (y < 0 || job[y])
				continue;
			if ((rc = gsc_match(ws, a->desc[y], a->desc[x], &o->match, &c, NULL, NULL,
					    &e))) {
				ix_fail(ix, rc, "%s: %s", a->name[y], e.msg);
				goto out;
			}
			st->offered++;
			if (graph_offer(nbr + (size_t)y * k, cost + (size_t)y * k, k, (int64_t)x, c))
				dirty[y] = 1;
		}
	}
	if ((rc = graph_finish(ix, a, k, nbr, cost, dirty, gen, params)))
		goto out;
	st->rows = n;
	goto out;
stopped:
	/* What was committed stays, as rows of the job: say so. */
	if (done + st->resumed) {
		char m[512];
		snprintf(m, sizeof m, "%s", gsc_index_errmsg(ix));
		ix_fail(ix, rc, "%.300s; the graph is not complete: %zu of its %zu rows to compute "
				"are committed, and gsc-index graph takes up from them",
			m, done + st->resumed, nrows + st->resumed);
	}
	st->computed = done;
out:
	gsc_match_ws_free(ws);
	gsc_index_all_free(a);
	free(map);
	free(nbr);
	free(cost);
	free(fresh);
	free(dirty);
	free(job);
	free(rows);
	free(cand);
	free(rn);
	free(rcst);
	return rc;
}

/* ---- the graph for queries */

void
ix_graph_free(struct ix_graph *g)
{
	if (!g)
		return;
	free(g->id);
	free(g->nbr);
	free(g->cost);
	free(g);
}

int
ix_graph_get(struct gsc_index *ix, const struct gsc_query_opts *o, struct ix_graph **out)
{
	int present, usable, rc;
	size_t rows;
	int64_t gen;
	*out = NULL;
	if ((rc = gsc_index_graph_state(ix, o, &present, &usable, &rows)) ||
	    (rc = ix_generation(ix, &gen)))
		return rc;
	if (!usable)
		return 0;
	size_t k = ix_graph_k(o);
	if (ix->graph && ix->graph->gen == gen && ix->graph->k == k) {
		*out = ix->graph;
		return 0;
	}
	ix_graph_free(ix->graph);
	ix->graph = NULL;
	struct ix_graph *g = calloc(1, sizeof *g);
	int64_t *raw = NULL;
	if (!g)
		return ix_fail(ix, GSC_ENOMEM, "out of memory for the graph");
	g->gen = gen;
	g->k = k;
	if (!(rc = ix_graph_rows(ix, k, rows, &g->n, &g->id, &raw, &g->cost)) &&
	    !(g->nbr = malloc((g->n * k > 0 ? g->n * k : 1) * sizeof *g->nbr)))
		rc = ix_fail(ix, GSC_ENOMEM, "out of memory for the graph");
	if (rc) {
		free(raw);
		ix_graph_free(g);
		return rc;
	}
	/* Ids to positions (rows are in id order). */
	for (size_t r = 0; r < g->n * k; r++)
		g->nbr[r] = raw[r] >= 0 ? ix_graph_pos(g, raw[r]) : -1;
	free(raw);
	ix->graph = g;
	*out = g;
	return 0;
}

int
ix_graph_rows(struct gsc_index *ix, size_t k, size_t rows, size_t *n, int64_t **id,
	      int64_t **nbr, double **cost)
{
	sqlite3_stmt *st = NULL;
	size_t cells = rows * k > 0 ? rows * k : 1;
	int rc = 0;
	*n = 0;
	*nbr = NULL;
	*cost = NULL;
	if (!(*id = malloc((rows ? rows : 1) * sizeof **id)) ||
	    !(*nbr = malloc(cells * sizeof **nbr)) || !(*cost = malloc(cells * sizeof **cost))) {
		rc = ix_fail(ix, GSC_ENOMEM, "out of memory for the graph");
		goto out;
	}
	int src = sqlite3_prepare_v2(ix->db, "SELECT id, nbrs FROM graph ORDER BY id", -1, &st, NULL);
	if (src != SQLITE_OK) {
		rc = ix_sqlite(ix, src, "cannot read the graph");
		goto out;
	}
	/* No row to read (an emptied store) is the end of the table. */
	src = SQLITE_DONE;
	while (*n < rows && (src = sqlite3_step(st)) == SQLITE_ROW) {
		if (ix_graph_decode(sqlite3_column_blob(st, 1), (size_t)sqlite3_column_bytes(st, 1), k,
				    *nbr + *n * k, *cost + *n * k)) {
			rc = ix_fail(ix, GSC_EFORMAT, "%s: damaged graph row of shape id %lld; "
						      "gsc-index graph --full recomputes it",
				     ix->path, (long long)sqlite3_column_int64(st, 0));
			goto out;
		}
		(*id)[(*n)++] = sqlite3_column_int64(st, 0);
	}
	if (src != SQLITE_DONE && src != SQLITE_ROW)
		rc = ix_sqlite(ix, src, "cannot read the graph");
out:
	sqlite3_finalize(st);
	if (rc) {
		free(*id);
		free(*nbr);
		free(*cost);
		*id = *nbr = NULL;
		*cost = NULL;
		*n = 0;
	}
	return rc;
}

int64_t
ix_graph_pos(const struct ix_graph *g, int64_t id)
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

/* ---- the graph of a collection split in shards
 *
 * Each shard keeps the rows of its own shapes in its graph table, as a
 * store's own graph does, but an entry's id is a reference into the
 * collection: shard << GRAPH_SHARD_SHIFT | id.  Meta "graph" is the
 * parameters text followed by " shards=N of=I" (so a query of the shard
 * alone never takes it for the shard's own graph), "graph_generation" the
 * shard's generation, and "graph_collection", the same text in every
 * shard: "gsc-collection 1 n=N" then, for every shard, "G:C:F", its
 * generation, its shape count and XXH3-64 of its (id, hash) pairs when
 * the graph was computed.  A query over the shards uses the graph only if
 * all of them say so for the same text and each still has its G and C (a
 * change to any shard bumps its generation): a shard from another split,
 * or changed since, or given in another place, leaves the collection
 * without a graph. */

void
ix_graph_params_of(const struct gsc_query_opts *o, size_t n, size_t of, char *buf, size_t cap)
{
	size_t len;
	graph_params(o, buf, cap);
	len = strlen(buf);
	snprintf(buf + len, cap - len, " shards=%zu of=%zu", n, of);
}

struct cg_job {
	const char *const *path;
	size_t n, k, total;
	const struct gsc_query_opts *o;
	struct gsc_index_all *const *a;
	const size_t *base;
	int64_t *ref;
	double *cost;
	pthread_mutex_t mu;
	size_t next, done;
	int rc;
	char msg[1024];
	gsc_progress_fn progress;
	void *ctx;
};

/* Shard ix's failure rc, with its message, on the first shard's handle
 * (where the caller reads it). */
static int
cg_fail_at(struct gsc_index *first, struct gsc_index *ix, int rc)
{
	if (ix != first) {
		char m[1024];
		snprintf(m, sizeof m, "%s", gsc_index_errmsg(ix));
		ix_fail(first, rc, "%s", m);
	}
	return rc;
}

static void
cg_fail(struct cg_job *j, int rc, const char *msg)
{
	pthread_mutex_lock(&j->mu);
	if (!j->rc) {
		j->rc = rc;
		snprintf(j->msg, sizeof j->msg, "%s", msg);
	}
	pthread_mutex_unlock(&j->mu);
}

/* A worker: its own handles on every shard, then rows until none is left. */
static void *
cg_work(void *arg)
{
	struct cg_job *j = arg;
	struct gsc_index **h = calloc(j->n, sizeof *h);
	struct gsc_shard *s = calloc(j->n, sizeof *s);
	struct gsc_err e;
	if (!h || !s) {
		cg_fail(j, GSC_ENOMEM, "out of memory");
		goto out;
	}
	for (size_t k = 0; k < j->n; k++) {
		int rc = gsc_index_open(j->path[k], GSC_INDEX_READONLY, NULL, &h[k], &e);
		if (rc) {
			cg_fail(j, rc, e.msg);
			goto out;
		}
		s[k] = (struct gsc_shard){.ix = h[k], .what = j->path[k]};
	}
	for (;;) {
		pthread_mutex_lock(&j->mu);
		size_t r = j->next < j->total && !j->rc ? j->next++ : j->total;
		pthread_mutex_unlock(&j->mu);
		if (r >= j->total)
			break;
		size_t k = 0;
		while (k + 1 < j->n && j->base[k + 1] <= r)
			k++;
		int rc = gsc_index_graph_part_row(s, j->n, k, j->a[k], r - j->base[k], j->o,
						  j->ref + r * j->k, j->cost + r * j->k, &e);
		if (rc) {
			cg_fail(j, rc, e.msg);
			break;
		}
		pthread_mutex_lock(&j->mu);
		j->done++;
		if (j->progress && !j->rc && j->progress(j->done, j->total, j->ctx)) {
			j->rc = GSC_EINTR;
			snprintf(j->msg, sizeof j->msg, "interrupted: the graph is as it was");
		}
		pthread_mutex_unlock(&j->mu);
	}
out:
	for (size_t k = 0; h && k < j->n; k++)
		gsc_index_close(h[k]);
	free(h);
	free(s);
	return NULL;
}

/* The shard's rows, parameters and collection text, in one transaction
 * left open (the caller commits it, once every shard is written);
 * GSC_ESTALE if the shard changed since gen. */
static int
cg_write(struct gsc_index *ix, const struct gsc_index_all *a, size_t k, const int64_t *ref,
	 const double *cost, int64_t gen, const char *params, const char *coll)
{
	unsigned char *blob = malloc(k * GRAPH_ENTRY);
	sqlite3_stmt *st = NULL;
	char g[32];
	int rc = blob ? graph_begin(ix, gen) : ix_fail(ix, GSC_ENOMEM, "out of memory");
	if (rc) {
		free(blob);
		return rc;
	}
	int src = sqlite3_exec(ix->db, "DELETE FROM graph;", NULL, NULL, NULL);
	if (src == SQLITE_OK)
		src = sqlite3_prepare_v2(ix->db,
					 "INSERT INTO graph(id, hash, nbrs) VALUES (?, ?, ?)", -1,
					 &st, NULL);
	for (size_t i = 0; i < a->n && src == SQLITE_OK; i++) {
		size_t e = graph_encode(ref + i * k, cost + i * k, k, NULL, blob);
		sqlite3_reset(st);
		sqlite3_bind_int64(st, 1, a->id[i]);
		sqlite3_bind_blob(st, 2, a->hash + 16 * i, 16, SQLITE_STATIC);
		sqlite3_bind_blob(st, 3, blob, (int)(e * GRAPH_ENTRY), SQLITE_STATIC);
		src = sqlite3_step(st);
		src = src == SQLITE_DONE ? SQLITE_OK : src;
	}
	sqlite3_finalize(st);
	free(blob);
	if (src != SQLITE_OK)
		rc = ix_sqlite(ix, src, "cannot write the graph");
	snprintf(g, sizeof g, "%lld", (long long)gen);
	if (!rc && !(rc = ix_meta_set(ix, "graph", params)) &&
	    !(rc = ix_meta_set(ix, "graph_generation", g)) &&
	    !(rc = ix_meta_set(ix, "graph_collection", coll))) {
		src = sqlite3_exec(ix->db, "DELETE FROM meta WHERE key = 'graph_job';", NULL, NULL,
				   NULL);
		if (src != SQLITE_OK)
			rc = ix_sqlite(ix, src, "cannot write the graph");
	}
	if (rc)
		ix_rollback(ix);
	return rc;
}

/* XXH3-64 of a shard's (id, hash) pairs, in the order of a. */
static uint64_t
cg_content(const struct gsc_index_all *a)
{
	XXH3_state_t *s = XXH3_createState();
	if (!s)
		return 0;
	XXH3_64bits_reset(s);
	for (size_t i = 0; i < a->n; i++) {
		XXH3_64bits_update(s, &a->id[i], sizeof a->id[i]);
		XXH3_64bits_update(s, a->hash + 16 * i, 16);
	}
	uint64_t v = XXH3_64bits_digest(s);
	XXH3_freeState(s);
	return v;
}

int
gsc_index_graph_part_begin(struct gsc_index *ix, char *stamp, size_t cap, int64_t *gen,
			   struct gsc_index_all **a)
{
	int rc;
	*a = NULL;
	if ((rc = gsc_index_read_begin(ix)))
		return rc;
	if (!(rc = ix_generation(ix, gen)))
		rc = gsc_index_all_load(ix, a);
	gsc_index_read_end(ix);
	/* Every id (the shapes come in name order) below the refs' shard
	 * bits. */
	for (size_t i = 0; !rc && i < (*a)->n; i++)
		if ((*a)->id[i] >= (int64_t)1 << GRAPH_SHARD_SHIFT)
			rc = ix_fail(ix, GSC_ERANGE, "%s: shape id %lld past 2^%d", ix->path,
				     (long long)(*a)->id[i], GRAPH_SHARD_SHIFT);
	if (rc) {
		gsc_index_all_free(*a);
		*a = NULL;
		return rc;
	}
	snprintf(stamp, cap, "%lld:%zu:%016llx", (long long)*gen, (*a)->n,
		 (unsigned long long)cg_content(*a));
	return 0;
}

int
gsc_index_graph_part_row(const struct gsc_shard *s, size_t n, size_t my,
			 const struct gsc_index_all *a, size_t i, const struct gsc_query_opts *o,
			 int64_t *ref, double *cost, struct gsc_err *err)
{
	struct gsc_query_opts qo = *o;
	struct gsc_query_result res;
	size_t k = ix_graph_k(o);
	qo.rerank = GSC_RERANK_NONE;
	qo.top = k;
	qo.exclude = 0;
	int rc = ix_query_collection(s, n, NULL, a->desc[i], NULL, a->name[i], &qo, my, a->id[i],
				     -1, &res, err);
	for (size_t m = 0; m < k; m++) {
		ref[m] = -1;
		cost[m] = INFINITY;
		if (!rc && m < res.n) {
			size_t sh = res.store ? res.store[m] : 0;
			ref[m] = (int64_t)((uint64_t)sh << GRAPH_SHARD_SHIFT) | res.hits[m].id;
			cost[m] = res.hits[m].cost;
		}
	}
	gsc_query_result_free(&res);
	return rc;
}

int
gsc_index_graph_part_write(struct gsc_index *ix, size_t n, size_t my,
			   const struct gsc_index_all *a, const struct gsc_query_opts *o,
			   const int64_t *ref, const double *cost, int64_t gen,
			   const char *const *stamps)
{
	char params[1200];
	size_t len = 64, k = ix_graph_k(o);
	for (size_t s = 0; s < n; s++)
		len += strlen(stamps[s]) + 1;
	char *coll = malloc(len);
	if (!coll)
		return ix_fail(ix, GSC_ENOMEM, "out of memory");
	size_t at = (size_t)snprintf(coll, len, "gsc-collection 1 n=%zu", n);
	for (size_t s = 0; s < n; s++)
		at += (size_t)snprintf(coll + at, len - at, " %s", stamps[s]);
	ix_graph_params_of(o, n, my, params, sizeof params);
	int rc = cg_write(ix, a, k, ref, cost, gen, params, coll);
	free(coll);
	return rc;
}

int
gsc_index_graph_collection(struct gsc_index *const *ix, size_t n, const struct gsc_query_opts *o,
			   size_t jobs, gsc_progress_fn progress, void *ctx,
			   struct gsc_graph_stats *st)
{
	struct gsc_graph_stats dummy;
	struct gsc_index_all **a = calloc(n ? n : 1, sizeof *a);
	const char **path = calloc(n ? n : 1, sizeof *path);
	size_t *base = calloc(n + 1, sizeof *base), k = ix_graph_k(o);
	int64_t *gen = calloc(n ? n : 1, sizeof *gen);
	char *stamp = malloc(64 * (n ? n : 1));
	const char **stamps = calloc(n ? n : 1, sizeof *stamps);
	struct cg_job j = {.path = path, .n = n, .k = k, .base = base, .o = o,
			   .progress = progress, .ctx = ctx};
	pthread_t *th = NULL;
	size_t nth = 0;
	struct gsc_err e;
	int rc = 0;
	if (!st)
		st = &dummy;
	memset(st, 0, sizeof *st);
	if (!a || !path || !base || !gen || !stamp || !stamps) {
		rc = ix_fail(ix[0], GSC_ENOMEM, "out of memory");
		goto out;
	}
	if ((rc = gsc_diffusion_opts_check(&o->diffusion, &e)) ||
	    (rc = gsc_match_opts_check(&o->match, &e))) {
		ix_fail(ix[0], rc, "%s", e.msg);
		goto out;
	}
	/* Every shard's shapes and generation, each from one snapshot. */
	for (size_t s = 0; s < n; s++) {
		path[s] = ix[s]->path;
		stamps[s] = stamp + 64 * s;
		if ((rc = gsc_index_graph_part_begin(ix[s], stamp + 64 * s, 64, &gen[s], &a[s]))) {
			cg_fail_at(ix[0], ix[s], rc);
			goto out;
		}
		base[s + 1] = base[s] + a[s]->n;
	}
	j.total = base[n];
	j.a = a;
	size_t cells = j.total * k > 0 ? j.total * k : 1;
	if (!(j.ref = malloc(cells * sizeof *j.ref)) || !(j.cost = malloc(cells * sizeof *j.cost))) {
		rc = ix_fail(ix[0], GSC_ENOMEM, "out of memory for the graph of %zu shapes", j.total);
		goto out;
	}
	if (!jobs) {
		long c = sysconf(_SC_NPROCESSORS_ONLN);
		jobs = c > 0 ? (size_t)c : 1;
	}
	if (jobs > j.total)
		jobs = j.total ? j.total : 1;
	pthread_mutex_init(&j.mu, NULL);
	if (!(th = calloc(jobs, sizeof *th))) {
		rc = ix_fail(ix[0], GSC_ENOMEM, "out of memory");
		goto joined;
	}
	for (; nth < jobs; nth++)
		if (pthread_create(&th[nth], NULL, cg_work, &j)) {
			if (!nth) {
				rc = ix_fail(ix[0], GSC_ENOMEM, "cannot start a thread");
				goto joined;
			}
			break;
		}
	for (size_t t = 0; t < nth; t++)
		pthread_join(th[t], NULL);
	if (j.rc) {
		rc = ix_fail(ix[0], j.rc, "%s", j.msg);
		goto joined;
	}
	/* Each shard's rows, after all are computed, each in a transaction
	 * of its own that is committed only once every shard is written: a
	 * job that fails or is interrupted, or a shard changed meanwhile,
	 * leaves every graph as it was (but for a commit that fails after
	 * others succeeded). */
	size_t written = 0;
	for (; written < n && !rc; written++)
		rc = gsc_index_graph_part_write(ix[written], n, written, a[written], o,
						j.ref + base[written] * k, j.cost + base[written] * k,
						gen[written], stamps);
	if (rc)
		cg_fail_at(ix[0], ix[written - 1], rc);
	for (size_t s = 0; s < written; s++) {
		if (rc) {
			if (ix[s]->in_tx)
				gsc_index_rollback(ix[s]);
		} else if ((rc = gsc_index_commit(ix[s]))) {
			cg_fail_at(ix[0], ix[s], rc);
		}
	}
	st->rows = st->computed = j.total;
joined:
	pthread_mutex_destroy(&j.mu);
out:
	for (size_t s = 0; a && s < n; s++)
		gsc_index_all_free(a[s]);
	free(a);
	free(path);
	free(base);
	free(gen);
	free(stamp);
	free(stamps);
	free(th);
	free(j.ref);
	free(j.cost);
	return rc;
}
