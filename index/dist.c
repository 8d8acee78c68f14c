/* dist.c: the batch jobs of gsc-index over the ranks of an MPI job (see
 * gsc-dist.h): rank 0's runner hands out chunks of rows, a master/worker
 * loop of MPI_Send and MPI_Recv, while a thread of its own computes chunks
 * too; the other ranks compute the chunks they are given.  Rows differ in
 * cost (a row of the upper triangle has n - i - 1 matches, a candidate
 * list may be short), so the work is shared on demand: a chunk is a
 * quarter of a rank's share of the rows left, at least its thread count,
 * at most 16 rows (the first rows of a triangle are the dearest), and a
 * rank asks for the next with the result of the last.  A row
 * is computed by gsc_matrix_rows or gsc_knn wherever it runs, so the
 * result is the one of a single process to the byte.
 *
 * Messages (MPI_COMM_WORLD duplicated; the ranks run one build, so the
 * structs go as bytes):
 *   0 -> w  JOB    struct dist_job, then ROWS (nrows size_t, if has_rows)
 *                  and CAND (nrows x kc int64, if has_cand)
 *   w -> 0  REQ    struct dist_msg: the chunk [lo, hi) whose result follows
 *                  as DATA (rows: (hi - lo) x n doubles; knn: (hi - lo) x k
 *                  int64 ids, then as many doubles), or none (lo = hi);
 *                  rc and a message if the chunk or the rank's store failed
 *   0 -> w  CHUNK  struct dist_chunk: the next chunk, or lo = hi: the job is
 *                  done (every rank is told so before the next JOB)
 *   0 -> w  QUIT   the command is over
 * and for gsc-query, whose rank r holds the r-th shard of the collection:
 *   0 -> w  SHARD      a request of a sharded query (wire.c's bytes)
 *   w -> 0  SHARD_ANS  its answer
 * and for gsc-index graph across the shards, one a rank, where every rank
 * queries the others for its own rows:
 *   v -> w  SHARD, SHARD_ANS as above, between any two ranks
 *   v -> w  GDONE      v has no more requests (its rows are done, or
 *                      failed)
 * Waits poll with a short sleep rather than block: Open MPI's blocking
 * calls spin, and a rank idle between jobs would take a core from rank 0's
 * threads on a small machine (dist_nap).
 *
 * A rank that dies makes mpirun abort the job: it sends rank 0 a SIGTERM,
 * which stops the job in progress with a message (then a SIGKILL).  What
 * rank 0 had committed stays (the graph's batches); what it had not is
 * lost whole. */
#define _GNU_SOURCE
#include <limits.h>
#include <mpi.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#include <xxhash.h>

#include "gsc-dist.h"
#include "gsc-query.h"

enum {
	DIST_JOB = 1, DIST_ROWS, DIST_CAND, DIST_QUIT, DIST_REQ, DIST_CHUNK, DIST_DATA,
	DIST_SHARD, DIST_SHARD_ANS, DIST_GDONE
};
enum { DIST_KIND_ROWS = 1, DIST_KIND_KNN = 2 };
#define DIST_MAX_CHUNK 16

struct dist_job {
	int64_t kind, n, nrows, k, kc, refine, has_rows, has_cand;
	uint64_t fp; /* the descriptors' fingerprint (dist_fingerprint) */
	struct gsc_match_opts match;
};

struct dist_msg {
	int64_t lo, hi, rc, jobs;
	char msg[512];
};

struct dist_chunk {
	int64_t lo, hi;
};

struct gsc_dist {
	MPI_Comm comm;
	int rank, size, local; /* local: ranks on this node */
	int stopped;           /* by mpirun: no more messages */
	struct gsc_runner runner;
	/* A serving rank's descriptors, read from the store. */
	struct gsc_index *ix;
	struct gsc_index_all *all;
	uint64_t fp;
	/* gsc-query: rank 0's links to the other ranks' shards; the graph
	 * across shards: every rank's, and the server of its own shard that
	 * answers the others while it waits. */
	struct dist_link *links;
	struct gsc_shard_link *shard_links;
	struct gsc_shard_server **serving; /* by asking rank; NULL: none */
	int serve_rc;
	/* Answers on their way (MPI_Isend), with their buffers. */
	MPI_Request *out_rq;
	void **out_buf;
	size_t nout, capout;
};

struct dist_link {
	struct gsc_dist *d;
	int rank;
};

static volatile sig_atomic_t dist_term, dist_in_job;

/* Rank 0's SIGTERM: said once; inside a job the loop stops it (the rows
 * in flight are dropped, nothing is written), outside one it ends the
 * process as it would have. */
static void
dist_on_term(int sig)
{
	static const char m[] =
		"gsc-index: mpirun is stopping the job (another rank failed, see below, or the job "
		"was killed): only what was committed stays\n";
	if (!dist_term) {
		ssize_t w = write(2, m, sizeof m - 1);
		(void)w;
	}
	dist_term = 1;
	if (!dist_in_job) {
		signal(sig, SIG_DFL);
		raise(sig);
	}
}

/* A nap between polls, in microseconds: rank 0 polls every millisecond
 * (its main thread shares the rank's core with the compute thread, and
 * MPI's progress engine is not free; a chunk takes many milliseconds),
 * a rank that waits for its next chunk every 100 us. */
static void
dist_nap(long us)
{
	struct timespec ts = {0, us * 1000};
	nanosleep(&ts, NULL);
}

/* Threads for a rank: asked, or the cores it may run on (divided among
 * the node's ranks when they are not bound to their own). */
static size_t
dist_threads(const struct gsc_dist *d, size_t jobs)
{
	if (jobs)
		return jobs;
	long online = sysconf(_SC_NPROCESSORS_ONLN);
	cpu_set_t set;
	size_t t = online > 0 ? (size_t)online : 1;
	if (sched_getaffinity(0, sizeof set, &set) == 0 && CPU_COUNT(&set) > 0)
		t = (size_t)CPU_COUNT(&set);
	if (online > 0 && t == (size_t)online && d->local > 1)
		t /= (size_t)d->local;
	return t ? t : 1;
}

/* What every rank must agree on: the descriptors, in order. */
static uint64_t
dist_fingerprint(struct gsc_desc *const *desc, size_t n)
{
	XXH3_state_t *s = XXH3_createState();
	if (!s)
		return 0;
	XXH3_64bits_reset(s);
	XXH3_64bits_update(s, &n, sizeof n);
	for (size_t i = 0; i < n; i++) {
		const struct gsc_desc *d = desc[i];
		int64_t h[7] = {d->kind, d->metric, d->form, (int64_t)d->n, (int64_t)d->dim,
				(int64_t)d->split, (int64_t)d->thick};
		XXH3_64bits_update(s, h, sizeof h);
		XXH3_64bits_update(s, &d->perimeter, sizeof d->perimeter);
		if (d->v)
			XXH3_64bits_update(s, d->v, d->n * d->dim * sizeof *d->v);
		if (d->s)
			XXH3_64bits_update(s, d->s, d->n * sizeof *d->s);
		if (d->p)
			XXH3_64bits_update(s, d->p, d->n * sizeof *d->p);
	}
	uint64_t v = XXH3_64bits_digest(s);
	XXH3_freeState(s);
	return v;
}

/* The rows [lo, lo + c) of a job, whoever computes them: the listed rows
 * (or lo.. for rows NULL) with their candidates, into out (rows; row lo
 * first) or nbr and cost (knn). */
static int
dist_compute(int kind, struct gsc_desc *const *desc, size_t n, const size_t *rows, size_t lo,
	     size_t c, const struct gsc_matrix_opts *base, size_t k, double *out, int64_t *nbr,
	     double *cost, struct gsc_err *e)
{
	struct gsc_matrix_opts o = *base;
	size_t ids[DIST_MAX_CHUNK + 256];
	o.runner = NULL;
	if (o.cand)
		o.cand += lo * o.kc;
	if (!rows) {
		for (size_t r = 0; r < c; r++)
			ids[r] = lo + r;
		rows = ids;
	} else {
		rows += lo;
	}
	return kind == DIST_KIND_ROWS ? gsc_matrix_rows(desc, n, rows, c, &o, out, e)
				      : gsc_knn(desc, n, rows, c, &o, k, nbr, cost, e);
}

/* ---- rank 0 */

struct dist_run {
	struct gsc_dist *d;
	int kind;
	struct gsc_desc *const *desc;
	size_t n, k;
	const size_t *rows;
	size_t nrows;
	const struct gsc_matrix_opts *o;
	double *out, *cost;
	int64_t *nbr;
	size_t jobs; /* rank 0's threads */
	pthread_mutex_t mu;
	size_t next, done; /* rows handed out, rows finished */
	int cancel, local_done, rc;
	char msg[512];
};

/* The next chunk for a rank of t threads ([*lo, *lo + c), c = 0: none),
 * under r->mu. */
static size_t
dist_take(struct dist_run *r, size_t t, size_t *lo)
{
	size_t left = r->nrows - r->next, width = r->kind == DIST_KIND_ROWS ? r->n : r->k;
	if (r->cancel || r->rc || !left)
		return 0;
	size_t c = left / (4 * (size_t)r->d->size), cap = t > DIST_MAX_CHUNK ? t : DIST_MAX_CHUNK;
	if (cap > DIST_MAX_CHUNK + 256)
		cap = DIST_MAX_CHUNK + 256;
	if (c < t)
		c = t;
	if (c > cap)
		c = cap;
	/* One message of the result holds at most INT_MAX values. */
	if (width && c > (size_t)INT32_MAX / width)
		c = (size_t)INT32_MAX / width;
	if (c > left)
		c = left;
	if (!c)
		c = 1;
	*lo = r->next;
	r->next += c;
	return c;
}

static void
dist_fail(struct dist_run *r, int rc, const char *fmt, const char *a, const char *b)
{
	pthread_mutex_lock(&r->mu);
	if (!r->rc) {
		r->rc = rc;
		snprintf(r->msg, sizeof r->msg, fmt, a, b);
	}
	pthread_mutex_unlock(&r->mu);
}

/* Rank 0's own rows, one at a time in its count (so progress moves, and
 * a stop is seen within a row). */
static int
dist_local_progress(size_t done, size_t total, void *ctx)
{
	struct dist_run *r = ctx;
	(void)done;
	(void)total;
	pthread_mutex_lock(&r->mu);
	r->done++;
	int stop = r->cancel || r->rc;
	pthread_mutex_unlock(&r->mu);
	return stop;
}

static void *
dist_local(void *arg)
{
	struct dist_run *r = arg;
	struct gsc_matrix_opts o = *r->o;
	struct gsc_err e;
	o.jobs = r->jobs;
	o.progress = dist_local_progress;
	o.ctx = r;
	for (;;) {
		size_t lo = 0, c;
		pthread_mutex_lock(&r->mu);
		c = dist_take(r, r->jobs, &lo);
		pthread_mutex_unlock(&r->mu);
		if (!c)
			break;
		int rc = dist_compute(r->kind, r->desc, r->n, r->rows, lo, c, &o, r->k,
				      r->out ? r->out + lo * r->n : NULL,
				      r->nbr ? r->nbr + lo * r->k : NULL,
				      r->cost ? r->cost + lo * r->k : NULL, &e);
		if (rc == GSC_EINTR)
			break; /* stopped: the reason is set already */
		if (rc) {
			dist_fail(r, rc, "%s%s", e.msg, "");
			break;
		}
	}
	pthread_mutex_lock(&r->mu);
	r->local_done = 1;
	pthread_mutex_unlock(&r->mu);
	return NULL;
}

/* Sends the job to every other rank. */
static void
dist_send_job(struct dist_run *r)
{
	struct gsc_dist *d = r->d;
	struct dist_job h;
	memset(&h, 0, sizeof h);
	h.kind = r->kind;
	h.n = (int64_t)r->n;
	h.nrows = (int64_t)r->nrows;
	h.k = (int64_t)r->k;
	h.kc = (int64_t)r->o->kc;
	h.refine = (int64_t)r->o->refine;
	h.has_rows = r->rows != NULL;
	h.has_cand = r->o->cand != NULL;
	h.fp = dist_fingerprint(r->desc, r->n);
	h.match = r->o->match;
	for (int w = 1; w < d->size; w++) {
		MPI_Send(&h, sizeof h, MPI_BYTE, w, DIST_JOB, d->comm);
		if (r->rows)
			MPI_Send(r->rows, (int)(r->nrows * sizeof *r->rows), MPI_BYTE, w, DIST_ROWS,
				 d->comm);
		if (r->o->cand)
			MPI_Send(r->o->cand, (int)(r->nrows * r->o->kc), MPI_INT64_T, w, DIST_CAND,
				 d->comm);
	}
}

/* One request of rank w: the result it carries, and its next chunk. */
static void
dist_serve_request(struct dist_run *r, int w, struct dist_chunk *given, int *idle)
{
	struct gsc_dist *d = r->d;
	struct dist_msg m;
	MPI_Recv(&m, sizeof m, MPI_BYTE, w, DIST_REQ, d->comm, MPI_STATUS_IGNORE);
	m.msg[sizeof m.msg - 1] = 0;
	if (m.lo < m.hi && !m.rc) {
		/* Only the chunk it was given: anything else would write
		 * outside the rows. */
		if (m.lo != given[w].lo || m.hi != given[w].hi) {
			char who[32];
			snprintf(who, sizeof who, "%d", w);
			dist_fail(r, GSC_EINVAL, "rank %s sent rows it was not given%s", who, "");
		} else {
			size_t lo = (size_t)m.lo, c = (size_t)(m.hi - m.lo);
			if (r->kind == DIST_KIND_ROWS) {
				MPI_Recv(r->out + lo * r->n, (int)(c * r->n), MPI_DOUBLE, w, DIST_DATA,
					 d->comm, MPI_STATUS_IGNORE);
			} else {
				MPI_Recv(r->nbr + lo * r->k, (int)(c * r->k), MPI_INT64_T, w, DIST_DATA,
					 d->comm, MPI_STATUS_IGNORE);
				MPI_Recv(r->cost + lo * r->k, (int)(c * r->k), MPI_DOUBLE, w,
					 DIST_DATA, d->comm, MPI_STATUS_IGNORE);
			}
			pthread_mutex_lock(&r->mu);
			r->done += c;
			pthread_mutex_unlock(&r->mu);
		}
	}
	if (m.rc) {
		char who[32];
		snprintf(who, sizeof who, "%d", w);
		dist_fail(r, (int)m.rc, "rank %s: %.400s", who, m.msg);
	}
	struct dist_chunk ch = {0, 0};
	size_t lo = 0, c;
	pthread_mutex_lock(&r->mu);
	c = dist_take(r, m.jobs > 0 ? (size_t)m.jobs : 1, &lo);
	pthread_mutex_unlock(&r->mu);
	if (c) {
		ch.lo = (int64_t)lo;
		ch.hi = (int64_t)(lo + c);
	} else {
		*idle = 1;
	}
	given[w] = ch;
	MPI_Send(&ch, sizeof ch, MPI_BYTE, w, DIST_CHUNK, d->comm);
}

static int
dist_run(struct dist_run *r, struct gsc_err *err)
{
	struct gsc_dist *d = r->d;
	const struct gsc_matrix_opts *o = r->o;
	int *idle = calloc((size_t)d->size, sizeof *idle);
	struct dist_chunk *given = calloc((size_t)d->size, sizeof *given);
	pthread_t th;
	if (!idle || !given) {
		free(idle);
		free(given);
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	}
	if (r->nrows > (size_t)INT32_MAX / (o->cand ? o->kc : 1) / sizeof(size_t)) {
		free(idle);
		free(given);
		return gsc_err_set(err, GSC_ERANGE, "%zu rows are too many for one MPI job",
				   r->nrows);
	}
	r->jobs = dist_threads(d, o->jobs);
	pthread_mutex_init(&r->mu, NULL);
	dist_in_job = 1;
	/* Rank 0's thread first: sending the job waits for each rank to take
	 * it (a rank may still be reading the store). */
	int started = pthread_create(&th, NULL, dist_local, r) == 0;
	if (!started && d->size == 1)
		dist_local(r);
	else if (!started)
		r->local_done = 1; /* the other ranks do it all */
	dist_send_job(r);
	size_t busy = (size_t)d->size - 1, reported = 0;
	for (;;) {
		if (dist_term) {
			pthread_mutex_lock(&r->mu);
			r->cancel = 1;
			pthread_mutex_unlock(&r->mu);
			d->stopped = 1;
			break;
		}
		int flag = 0;
		MPI_Status st;
		if (d->size > 1)
			MPI_Iprobe(MPI_ANY_SOURCE, DIST_REQ, d->comm, &flag, &st);
		if (flag) {
			int w = st.MPI_SOURCE, was = idle[w];
			dist_serve_request(r, w, given, &idle[w]);
			busy -= !was && idle[w];
			continue;
		}
		pthread_mutex_lock(&r->mu);
		size_t done = r->done;
		int local_done = r->local_done;
		pthread_mutex_unlock(&r->mu);
		if (done != reported && o->progress) {
			reported = done;
			if (o->progress(done, r->nrows, o->ctx)) {
				pthread_mutex_lock(&r->mu);
				r->cancel = 1;
				pthread_mutex_unlock(&r->mu);
			}
		}
		if (local_done && !busy)
			break;
		dist_nap(1000);
	}
	if (started)
		pthread_join(th, NULL);
	dist_in_job = 0;
	pthread_mutex_destroy(&r->mu);
	free(idle);
	free(given);
	if (d->stopped)
		return gsc_err_set(err, GSC_EINTR, "stopped by mpirun");
	if (r->rc)
		return gsc_err_set(err, r->rc, "%s", r->msg);
	if (r->cancel)
		return gsc_err_set(err, GSC_EINTR, "interrupted");
	return 0;
}

static int
dist_rows(void *self, struct gsc_desc *const *desc, size_t n, const size_t *rows, size_t nrows,
	  const struct gsc_matrix_opts *o, double *out, struct gsc_err *err)
{
	struct dist_run r = {.d = self, .kind = DIST_KIND_ROWS, .desc = desc, .n = n,
			     .rows = rows, .nrows = nrows, .o = o, .out = out};
	return dist_run(&r, err);
}

static int
dist_knn(void *self, struct gsc_desc *const *desc, size_t n, const size_t *rows, size_t nrows,
	 const struct gsc_matrix_opts *o, size_t k, int64_t *nbr, double *cost,
	 struct gsc_err *err)
{
	struct dist_run r = {.d = self, .kind = DIST_KIND_KNN, .desc = desc, .n = n, .k = k,
			     .rows = rows, .nrows = nrows, .o = o, .nbr = nbr, .cost = cost};
	return dist_run(&r, err);
}

/* ---- the other ranks */

/* The store's descriptors as rank 0 has them (fingerprint fp, n shapes):
 * loaded, or loaded again if the store changed since. */
/* (Re)loads the store's descriptors and their fingerprint. */
static int
dist_open(struct gsc_dist *d, const char *db, struct gsc_err *err)
{
	gsc_index_all_free(d->all);
	d->all = NULL;
	gsc_index_close(d->ix);
	d->ix = NULL;
	int rc = gsc_index_open(db, GSC_INDEX_READONLY, NULL, &d->ix, err);
	if (rc)
		return rc;
	if ((rc = gsc_index_read_begin(d->ix)) == 0) {
		rc = gsc_index_all_load(d->ix, &d->all);
		gsc_index_read_end(d->ix);
	}
	if (rc)
		rc = gsc_err_set(err, rc, "%s", gsc_index_errmsg(d->ix));
	else
		d->fp = dist_fingerprint(d->all->desc, d->all->n);
	/* Closed at once: rank 0, the writer, is then the last to close
	 * the store and checkpoints its WAL away (a reader cannot). */
	gsc_index_close(d->ix);
	d->ix = NULL;
	return rc;
}

static int
dist_load(struct gsc_dist *d, const char *db, uint64_t fp, size_t n, struct gsc_err *err)
{
	if (d->all && d->fp == fp && d->all->n == n)
		return 0;
	int rc = dist_open(d, db, err);
	if (rc)
		return rc;
	if (d->all->n != n || d->fp != fp)
		return gsc_err_set(err, GSC_ESTALE,
				   "%s: its copy of the store (%zu shapes) is not rank 0's (%zu): the "
				   "store changed during the job, or the ranks do not see the same file",
				   db, d->all->n, n);
	return 0;
}

/* Waits for a message of tag (or any) from rank 0, napping us between
 * polls. */
static void
dist_wait(struct gsc_dist *d, int tag, long us, MPI_Status *st)
{
	for (;;) {
		int flag = 0;
		MPI_Iprobe(0, tag, d->comm, &flag, st);
		if (flag)
			return;
		dist_nap(us);
	}
}

/* Test hook: GSC_TEST_MPI_DIE_AFTER=ROWS makes rank 1 _exit(9) once it has
 * computed ROWS rows, before sending the chunk that reached them, as a
 * rank killed in the middle of a job (tests/test-mpi.sh). */
static size_t
dist_die_after(const struct gsc_dist *d)
{
	const char *s = getenv("GSC_TEST_MPI_DIE_AFTER");
	return s && d->rank == 1 ? (size_t)strtoull(s, NULL, 10) : 0;
}

/* One job on a serving rank: chunks until rank 0 says it is done. */
static int
dist_work(struct gsc_dist *d, const char *db, size_t jobs, size_t *computed, size_t die)
{
	struct dist_job h;
	struct dist_msg m;
	struct gsc_err e;
	size_t *rows = NULL;
	int64_t *cand = NULL;
	MPI_Recv(&h, sizeof h, MPI_BYTE, 0, DIST_JOB, d->comm, MPI_STATUS_IGNORE);
	size_t nrows = (size_t)h.nrows, n = (size_t)h.n, k = (size_t)h.k, kc = (size_t)h.kc;
	memset(&m, 0, sizeof m);
	m.jobs = (int64_t)dist_threads(d, jobs);
	if (h.has_rows) {
		rows = malloc((nrows ? nrows : 1) * sizeof *rows);
		MPI_Recv(rows ? (void *)rows : (void *)&m, rows ? (int)(nrows * sizeof *rows) : 0,
			 MPI_BYTE, 0, DIST_ROWS, d->comm, MPI_STATUS_IGNORE);
	}
	if (h.has_cand) {
		cand = malloc((nrows * kc > 0 ? nrows * kc : 1) * sizeof *cand);
		MPI_Recv(cand ? (void *)cand : (void *)&m, cand ? (int)(nrows * kc) : 0, MPI_INT64_T,
			 0, DIST_CAND, d->comm, MPI_STATUS_IGNORE);
	}
	int rc = (h.has_rows && !rows) || (h.has_cand && !cand)
			 ? gsc_err_set(&e, GSC_ENOMEM, "out of memory")
			 : dist_load(d, db, h.fp, n, &e);
	struct gsc_matrix_opts o;
	gsc_matrix_opts_init(&o);
	o.match = h.match;
	o.cand = cand;
	o.kc = kc;
	o.refine = (size_t)h.refine;
	o.jobs = (size_t)m.jobs;
	o.names = d->all ? d->all->name : NULL;
	double *out = NULL, *cost = NULL;
	int64_t *nbr = NULL;
	if (rc) {
		m.rc = rc;
		snprintf(m.msg, sizeof m.msg, "%s", e.msg);
	}
	for (;;) {
		MPI_Send(&m, sizeof m, MPI_BYTE, 0, DIST_REQ, d->comm);
		if (m.lo < m.hi && !m.rc) {
			size_t c = (size_t)(m.hi - m.lo);
			if (h.kind == DIST_KIND_ROWS) {
				MPI_Send(out, (int)(c * n), MPI_DOUBLE, 0, DIST_DATA, d->comm);
			} else {
				MPI_Send(nbr, (int)(c * k), MPI_INT64_T, 0, DIST_DATA, d->comm);
				MPI_Send(cost, (int)(c * k), MPI_DOUBLE, 0, DIST_DATA, d->comm);
			}
		}
		free(out);
		free(nbr);
		free(cost);
		out = cost = NULL;
		nbr = NULL;
		struct dist_chunk ch;
		MPI_Status st;
		dist_wait(d, DIST_CHUNK, 100, &st);
		MPI_Recv(&ch, sizeof ch, MPI_BYTE, 0, DIST_CHUNK, d->comm, MPI_STATUS_IGNORE);
		if (ch.lo >= ch.hi)
			break;
		size_t lo = (size_t)ch.lo, c = (size_t)(ch.hi - ch.lo);
		memset(&m, 0, sizeof m);
		m.jobs = (int64_t)o.jobs;
		/* A failed rank (its store) keeps failing every chunk. */
		if (rc || lo + c > nrows) {
			m.rc = rc ? rc : GSC_EINVAL;
			snprintf(m.msg, sizeof m.msg, "%s", rc ? e.msg : "a chunk past the rows");
			continue;
		}
		/* Zeros where gsc_matrix_rows writes nothing (the lower
		 * triangle): the bytes sent are defined. */
		if (h.kind == DIST_KIND_ROWS)
			out = calloc(c * n > 0 ? c * n : 1, sizeof *out);
		else {
			nbr = malloc(c * k * sizeof *nbr);
			cost = malloc(c * k * sizeof *cost);
		}
		int crc = (h.kind == DIST_KIND_ROWS ? !out : !nbr || !cost)
				  ? gsc_err_set(&e, GSC_ENOMEM, "out of memory")
				  : dist_compute((int)h.kind, d->all->desc, n, rows, lo, c, &o, k, out,
						 nbr, cost, &e);
		*computed += c;
		if (die && *computed >= die)
			_exit(9);
		m.lo = ch.lo;
		m.hi = ch.hi;
		if (crc) {
			m.rc = crc;
			snprintf(m.msg, sizeof m.msg, "%s", e.msg);
		}
	}
	free(rows);
	free(cand);
	return 0;
}

int
gsc_dist_serve(struct gsc_dist *d, const char *db, size_t jobs, struct gsc_err *err)
{
	size_t computed = 0, die = dist_die_after(d);
	struct gsc_err e;
	/* The store now, while rank 0 loads it too; a failure is reported
	 * with the first job (dist_load tries again). */
	dist_open(d, db, &e);
	for (;;) {
		MPI_Status st;
		dist_wait(d, MPI_ANY_TAG, 1000, &st);
		if (st.MPI_TAG == DIST_QUIT) {
			MPI_Recv(NULL, 0, MPI_BYTE, 0, DIST_QUIT, d->comm, MPI_STATUS_IGNORE);
			return 0;
		}
		if (st.MPI_TAG != DIST_JOB)
			return gsc_err_set(err, GSC_EINVAL, "unexpected message %d from rank 0",
					   st.MPI_TAG);
		dist_work(d, db, jobs, &computed, die);
	}
}

/* ---- gsc-query: a shard a rank */

static int dist_serve_pending(struct gsc_dist *d);

/* A message that cannot be taken in (no memory for it) leaves the ranks
 * out of step for good: the job ends, with why.  Nothing is lost: the
 * queries write nothing, and the graph across shards writes only after
 * every rank has agreed. */
static void
dist_abort(struct gsc_dist *d, const char *why)
{
	fprintf(stderr, "gsc: rank %d: %s; ending the job\n", d->rank, why);
	MPI_Abort(d->comm, 1);
	_exit(1);
}

/* Frees the answers that have gone. */
static void
dist_reap(struct gsc_dist *d)
{
	size_t keep = 0;
	for (size_t i = 0; i < d->nout; i++) {
		int flag = 0;
		MPI_Test(&d->out_rq[i], &flag, MPI_STATUS_IGNORE);
		if (flag) {
			free(d->out_buf[i]);
			continue;
		}
		d->out_rq[keep] = d->out_rq[i];
		d->out_buf[keep++] = d->out_buf[i];
	}
	d->nout = keep;
}

/* Waits until every answer on its way has gone (its asker took it). */
static void
dist_flush(struct gsc_dist *d)
{
	while (d->nout) {
		dist_reap(d);
		if (d->nout)
			dist_nap(20);
	}
}

/* Sends len bytes to rank and waits until they are gone, answering the
 * other ranks' requests meanwhile when this rank serves its shard: two
 * ranks that send each other a large request at once would otherwise both
 * wait in MPI_Send for the other to receive. */
static int
dist_send(struct gsc_dist *d, const void *msg, size_t len, int rank, int tag)
{
	MPI_Request rq;
	int flag = 0;
	if (len > INT_MAX ||
	    MPI_Isend(msg, (int)len, MPI_BYTE, rank, tag, d->comm, &rq) != MPI_SUCCESS)
		return GSC_EIO;
	for (;;) {
		if (MPI_Test(&rq, &flag, MPI_STATUS_IGNORE) != MPI_SUCCESS)
			return GSC_EIO;
		if (flag)
			return 0;
		if (!d->serving || !dist_serve_pending(d))
			dist_nap(20);
	}
}

static int
dist_link_send(void *ctx, const void *msg, size_t len, struct gsc_err *err)
{
	struct dist_link *l = ctx;
	if (dist_send(l->d, msg, len, l->rank, DIST_SHARD))
		return gsc_err_set(err, GSC_EIO, "rank %d: cannot send a request of %zu bytes",
				   l->rank, len);
	return 0;
}

/* Answers one request of another rank for this rank's shard, if one is
 * waiting (1), else 0. */
static int
dist_serve_pending(struct gsc_dist *d)
{
	MPI_Status st;
	int flag = 0, count = 0;
	MPI_Iprobe(MPI_ANY_SOURCE, DIST_SHARD, d->comm, &flag, &st);
	if (!flag)
		return 0;
	MPI_Get_count(&st, MPI_BYTE, &count);
	void *msg = malloc(count > 0 ? (size_t)count : 1), *ans = NULL;
	size_t alen = 0;
	if (!msg)
		dist_abort(d, "out of memory for a request");
	{
		MPI_Recv(msg, count, MPI_BYTE, st.MPI_SOURCE, DIST_SHARD, d->comm, MPI_STATUS_IGNORE);
		/* Each asking rank has its own query on this shard (none: this
		 * rank failed before it could serve, and the asker fails on
		 * the empty answer). */
		struct gsc_shard_server *sv = d->serving ? d->serving[st.MPI_SOURCE] : NULL;
		if (sv && gsc_shard_server_answer(sv, msg, (size_t)count, &ans, &alen))
			d->serve_rc = GSC_ENOMEM;
		free(msg);
	}
	/* An answer is owed whatever happened: an empty one is a broken
	 * link to the asker, which then fails.  It goes without waiting:
	 * two ranks each answering the other while the other answers too
	 * would wait for ever (each takes answers only where it waits for
	 * one); dist_reap frees it once gone. */
	dist_reap(d);
	if (d->nout == d->capout) {
		size_t nc = d->capout ? 2 * d->capout : 16;
		MPI_Request *r = realloc(d->out_rq, nc * sizeof *r);
		if (r)
			d->out_rq = r;
		void **b = realloc(d->out_buf, nc * sizeof *b);
		if (b)
			d->out_buf = b;
		if (r && b)
			d->capout = nc;
	}
	if (d->nout == d->capout || alen > INT_MAX ||
	    MPI_Isend(ans, (int)alen, MPI_BYTE, st.MPI_SOURCE, DIST_SHARD_ANS, d->comm,
		      &d->out_rq[d->nout]) != MPI_SUCCESS) {
		/* Cannot queue it: sent the blocking way, as a last resort. */
		d->serve_rc = GSC_ENOMEM;
		MPI_Send(ans, 0, MPI_BYTE, st.MPI_SOURCE, DIST_SHARD_ANS, d->comm);
		free(ans);
		return 1;
	}
	d->out_buf[d->nout++] = ans;
	return 1;
}

static int
dist_link_recv(void *ctx, void **msg, size_t *len, struct gsc_err *err)
{
	struct dist_link *l = ctx;
	MPI_Status st;
	int flag = 0, count = 0;
	*msg = NULL;
	*len = 0;
	/* Short naps: a query waits for several answers in turn.  A rank
	 * that serves its shard to the others meanwhile answers them while
	 * it waits, so that no two ranks wait for each other. */
	for (;;) {
		MPI_Iprobe(l->rank, DIST_SHARD_ANS, l->d->comm, &flag, &st);
		if (flag)
			break;
		if (!l->d->serving || !dist_serve_pending(l->d))
			dist_nap(20);
	}
	MPI_Get_count(&st, MPI_BYTE, &count);
	if (count < 0 || !(*msg = malloc(count ? (size_t)count : 1)))
		dist_abort(l->d, "out of memory for an answer");
	if (MPI_Recv(*msg, count, MPI_BYTE, l->rank, DIST_SHARD_ANS, l->d->comm,
		     MPI_STATUS_IGNORE) != MPI_SUCCESS) {
		free(*msg);
		*msg = NULL;
		return gsc_err_set(err, GSC_EIO, "rank %d: MPI_Recv failed", l->rank);
	}
	*len = (size_t)count;
	return 0;
}

const struct gsc_shard_link *
gsc_dist_shard_link(struct gsc_dist *d, int rank)
{
	if (!d || rank < 0 || rank >= d->size || rank == d->rank)
		return NULL;
	if (!d->links) {
		d->links = calloc((size_t)d->size, sizeof *d->links);
		d->shard_links = calloc((size_t)d->size, sizeof *d->shard_links);
		if (!d->links || !d->shard_links) {
			free(d->links);
			free(d->shard_links);
			d->links = NULL;
			d->shard_links = NULL;
			return NULL;
		}
		for (int r = 0; r < d->size; r++) {
			d->links[r] = (struct dist_link){d, r};
			d->shard_links[r] = (struct gsc_shard_link){dist_link_send, dist_link_recv,
								    &d->links[r]};
		}
	}
	return &d->shard_links[rank];
}

/* Whether every rank succeeded: else the failure of the first rank that
 * failed, its rc and message, on every rank. */
static int
dist_agree(struct gsc_dist *d, int rc, const char *msg, struct gsc_err *err)
{
	int me = rc ? d->rank : INT_MAX, first = INT_MAX;
	MPI_Allreduce(&me, &first, 1, MPI_INT, MPI_MIN, d->comm);
	if (first == INT_MAX)
		return 0;
	char m[640] = "";
	int code = rc;
	if (d->rank == first)
		snprintf(m, sizeof m, "%s", msg && *msg ? msg : "failed");
	MPI_Bcast(&code, 1, MPI_INT, first, d->comm);
	MPI_Bcast(m, sizeof m, MPI_CHAR, first, d->comm);
	gsc_err_set(err, code, "%s", m);
	return code;
}

int
gsc_dist_graph_shards(struct gsc_dist *d, const char *const *db, size_t n,
		      const struct gsc_query_opts *o, gsc_progress_fn progress, void *ctx,
		      size_t *rows, struct gsc_err *err)
{
	size_t my = (size_t)d->rank, k = o->diffusion.k > 1 ? o->diffusion.k - 1 : 1; /* as the graph keeps */
	struct gsc_index *wix = NULL, *sx = NULL;
	struct gsc_index_all *a = NULL;
	struct gsc_shard *s = calloc(n, sizeof *s);
	char stamp[64] = "", *stamps = calloc(n, 64), msg[640] = "";
	const char **sp = calloc(n, sizeof *sp);
	int64_t *ref = NULL, gen = 0;
	double *cost = NULL;
	struct gsc_err e;
	int rc = 0;
	*rows = 0;
	if (n != (size_t)d->size) {
		rc = gsc_err_set(err, GSC_EINVAL, "%zu shards for %d ranks", n, d->size);
		goto out;
	}
	/* The same options on every rank: they fail alike. */
	if ((rc = gsc_diffusion_opts_check(&o->diffusion, err)) ||
	    (rc = gsc_match_opts_check(&o->match, err)))
		goto out;
	/* The shard, for writing (and the rank's own reads) and for
	 * serving the others. */
	if (!s || !stamps || !sp)
		rc = gsc_err_set(&e, GSC_ENOMEM, "out of memory");
	else if (!(rc = gsc_index_open(db[my], 0, NULL, &wix, &e)) &&
		 !(rc = gsc_index_open(db[my], GSC_INDEX_READONLY, NULL, &sx, &e)) &&
		 (rc = gsc_index_graph_part_begin(wix, stamp, sizeof stamp, &gen, &a)))
		gsc_err_set(&e, rc, "%s", gsc_index_errmsg(wix));
	if (rc)
		snprintf(msg, sizeof msg, "rank %zu: %s", my, e.msg);
	if ((rc = dist_agree(d, rc, msg, err)))
		goto out;
	MPI_Allgather(stamp, 64, MPI_CHAR, stamps, 64, MPI_CHAR, d->comm);
	for (size_t r = 0; r < n; r++) {
		sp[r] = stamps + 64 * r;
		s[r] = (struct gsc_shard){.ix = r == my ? wix : NULL,
					  .link = r == my ? NULL : gsc_dist_shard_link(d, (int)r),
					  .what = db[r]};
		if (r != my && !s[r].link)
			rc = gsc_err_set(&e, GSC_ENOMEM, "out of memory");
	}
	size_t cells = a->n * k > 0 ? a->n * k : 1;
	if (!rc && (!(ref = malloc(cells * sizeof *ref)) || !(cost = malloc(cells * sizeof *cost)) ||
		    !(d->serving = calloc(n, sizeof *d->serving))))
		rc = gsc_err_set(&e, GSC_ENOMEM, "out of memory");
	/* The serving handle reads one snapshot for the whole job (no rank
	 * writes before all are done), shared by one server a rank, each
	 * with its own query. */
	if (!rc && (rc = gsc_index_read_begin(sx)))
		gsc_err_set(&e, rc, "%s", gsc_index_errmsg(sx));
	for (size_t r = 0; !rc && r < n; r++)
		if (r != my && !(d->serving[r] = gsc_shard_server_new(sx, NULL)))
			rc = gsc_err_set(&e, GSC_ENOMEM, "out of memory");
	/* This rank's rows, each a query over every shard; the others'
	 * requests are answered while this one waits. */
	size_t die = dist_die_after(d);
	for (size_t i = 0; !rc && i < a->n; i++) {
		if (die && i >= die)
			_exit(9);
		rc = gsc_index_graph_part_row(s, n, my, a, i, o, ref + i * k, cost + i * k, &e);
		while (dist_serve_pending(d))
			;
		if (!rc && progress && progress(i + 1, a->n, ctx))
			rc = gsc_err_set(&e, GSC_EINTR, "interrupted: the graphs are as they were");
	}
	if (rc)
		snprintf(msg, sizeof msg, "rank %zu: %s", my, e.msg);
	/* Serve until every other rank is done with its rows. */
	for (size_t r = 0; r < n; r++)
		if (r != my && dist_send(d, NULL, 0, (int)r, DIST_GDONE))
			dist_abort(d, "cannot tell the others it is done");
	for (size_t done = 0; done + 1 < n;) {
		MPI_Status st;
		int flag = 0;
		dist_reap(d);
		MPI_Iprobe(MPI_ANY_SOURCE, DIST_GDONE, d->comm, &flag, &st);
		if (flag) {
			MPI_Recv(NULL, 0, MPI_BYTE, st.MPI_SOURCE, DIST_GDONE, d->comm,
				 MPI_STATUS_IGNORE);
			done++;
		} else if (!dist_serve_pending(d)) {
			dist_nap(50);
		}
	}
	/* Every rank has had its answers (it said done after its last), so
	 * the sends complete. */
	dist_flush(d);
	if (!rc && d->serve_rc) {
		rc = d->serve_rc;
		snprintf(msg, sizeof msg, "rank %zu: out of memory serving its shard", my);
	}
	/* Every rank writes its shard only when all rows of all are done. */
	if ((rc = dist_agree(d, rc, msg, err)))
		goto out;
	/* Written by every rank in a transaction left open, committed only
	 * when all have written theirs. */
	if ((rc = gsc_index_graph_part_write(wix, n, my, a, o, ref, cost, gen, sp)))
		snprintf(msg, sizeof msg, "rank %zu: %s", my, gsc_index_errmsg(wix));
	if ((rc = dist_agree(d, rc, msg, err))) {
		gsc_index_rollback(wix); /* nothing open: a no-op that says so */
		goto out;
	}
	if ((rc = gsc_index_commit(wix)))
		snprintf(msg, sizeof msg, "rank %zu: %s", my, gsc_index_errmsg(wix));
	if ((rc = dist_agree(d, rc, msg, err)))
		goto out;
	unsigned long long mine = a->n, total = 0;
	MPI_Allreduce(&mine, &total, 1, MPI_UNSIGNED_LONG_LONG, MPI_SUM, d->comm);
	*rows = (size_t)total;
out:
	for (size_t r = 0; d->serving && r < n; r++)
		gsc_shard_server_free(d->serving[r]);
	free(d->serving);
	d->serving = NULL;
	gsc_index_all_free(a);
	gsc_index_close(sx);
	gsc_index_close(wix);
	free(s);
	free(stamps);
	free(sp);
	free(ref);
	free(cost);
	return rc;
}

int
gsc_dist_serve_shard(struct gsc_dist *d, const char *db, struct gsc_err *err)
{
	struct gsc_index *ix = NULL;
	struct gsc_err e;
	char why[1024] = "";
	/* A store that does not open answers every request with why. */
	if (gsc_index_open(db, GSC_INDEX_READONLY, NULL, &ix, &e))
		snprintf(why, sizeof why, "rank %d: %s", d->rank, e.msg);
	/* Only rank 0 asks. */
	if (!(d->serving = calloc((size_t)d->size, sizeof *d->serving)) ||
	    !(d->serving[0] = gsc_shard_server_new(ix, ix ? NULL : why))) {
		free(d->serving);
		d->serving = NULL;
		gsc_index_close(ix);
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	}
	int rc = 0;
	for (;;) {
		MPI_Status st;
		int flag = 0;
		dist_reap(d);
		MPI_Iprobe(0, DIST_QUIT, d->comm, &flag, &st);
		if (flag) {
			MPI_Recv(NULL, 0, MPI_BYTE, 0, DIST_QUIT, d->comm, MPI_STATUS_IGNORE);
			break;
		}
		if (!dist_serve_pending(d))
			dist_nap(50);
	}
	/* The last answers are gone before MPI ends (rank 0 had them all:
	 * it said quit). */
	dist_flush(d);
	if (d->serve_rc)
		rc = gsc_err_set(err, d->serve_rc, "out of memory serving %s", db);
	gsc_shard_server_free(d->serving[0]);
	free(d->serving);
	d->serving = NULL;
	gsc_index_close(ix);
	return rc;
}

/* ---- the job */

int
gsc_dist_built(void)
{
	return 1;
}

int
gsc_dist_init(struct gsc_dist **out, struct gsc_err *err)
{
	*out = NULL;
	if (!getenv("OMPI_COMM_WORLD_SIZE") && !getenv("PMIX_RANK") && !getenv("PMI_RANK"))
		return 0;
	struct gsc_dist *d = calloc(1, sizeof *d);
	if (!d)
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	int provided, flag = 0;
	MPI_Initialized(&flag);
	/* Only the main thread calls MPI; the compute threads do not. */
	if (!flag && MPI_Init_thread(NULL, NULL, MPI_THREAD_FUNNELED, &provided) != MPI_SUCCESS) {
		free(d);
		return gsc_err_set(err, GSC_EIO, "MPI_Init failed");
	}
	MPI_Comm_dup(MPI_COMM_WORLD, &d->comm);
	MPI_Comm_rank(d->comm, &d->rank);
	MPI_Comm_size(d->comm, &d->size);
	MPI_Comm node;
	d->local = 1;
	if (MPI_Comm_split_type(d->comm, MPI_COMM_TYPE_SHARED, 0, MPI_INFO_NULL, &node) ==
	    MPI_SUCCESS) {
		MPI_Comm_size(node, &d->local);
		MPI_Comm_free(&node);
	}
	d->runner.rows = dist_rows;
	d->runner.knn = dist_knn;
	d->runner.self = d;
	if (d->rank == 0) {
		struct sigaction sa;
		memset(&sa, 0, sizeof sa);
		sa.sa_handler = dist_on_term;
		sigemptyset(&sa.sa_mask);
		sigaction(SIGTERM, &sa, NULL);
	}
	*out = d;
	return 0;
}

int
gsc_dist_rank(const struct gsc_dist *d)
{
	return d ? d->rank : 0;
}

int
gsc_dist_size(const struct gsc_dist *d)
{
	return d ? d->size : 1;
}

const struct gsc_runner *
gsc_dist_runner(struct gsc_dist *d)
{
	return d && d->rank == 0 ? &d->runner : NULL;
}

void
gsc_dist_end(struct gsc_dist *d)
{
	if (!d)
		return;
	if (!d->stopped && !dist_term) {
		if (d->rank == 0)
			for (int w = 1; w < d->size; w++)
				MPI_Send(NULL, 0, MPI_BYTE, w, DIST_QUIT, d->comm);
		MPI_Comm_free(&d->comm);
		MPI_Finalize();
	}
	gsc_index_all_free(d->all);
	gsc_index_close(d->ix);
	free(d->links);
	free(d->shard_links);
	free(d->out_rq);
	free(d->out_buf);
	free(d);
}
