/* retrieval.c: the all-pairs cost matrix of a collection over a pool of
 * threads, and the retrieval scores of a matrix (section 4: the rank
 * counts of the Brown/Kimia experiments, Fig. 5 and Table 1 of the paper;
 * beside them the bull's eye, top-1 and mean average precision).
 *
 * Rows are handed out one at a time (rows differ in cost), each thread
 * with its own matching workspace, so a row allocates nothing.  The
 * prefiltered form computes a row's candidate columns only, with the
 * cascade of a query (gsc_query_run): the fast anchor matching of section
 * 3.2 ranks the candidates, the requested matcher reranks the best few. */
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "gsc-retrieval.h"

int
gsc_match_cascades(const struct gsc_match_opts *m, size_t refine, size_t candidates)
{
	return refine && refine < candidates &&
	       (m->matching == GSC_MATCHING_DP || m->matching == GSC_MATCHING_HUNGARIAN);
}

void
gsc_matrix_opts_init(struct gsc_matrix_opts *o)
{
	memset(o, 0, sizeof *o);
	gsc_match_opts_init(&o->match);
}

/* The work shared by the threads: the listed rows (rows NULL: 0..nrows-1)
 * of a dense matrix, row r at D + r * n, or (knn) their k nearest
 * columns. */
struct mx_job {
	struct gsc_desc *const *d;
	size_t n;
	const struct gsc_matrix_opts *o;
	struct gsc_match_opts fast; /* first stage of a cascade */
	int cascade;
	int sym;          /* a dense D of a symmetric cost: the upper triangle */
	int knn;          /* the k nearest of each row, into nbr and cost */
	double *D;
	const size_t *rows;
	size_t nrows, k;
	int64_t *nbr;
	double *cost;
	size_t next, done;
	pthread_mutex_t mu;
	int rc, cancel;
	char msg[512];
};

static int
mx_cmp_double(const void *x, const void *y)
{
	double a = *(const double *)x, b = *(const double *)y;
	return (a > b) - (a < b);
}

/* The refine-th smallest finite cost of row (self excluded), via a copy in
 * tmp; INFINITY if the row has fewer. */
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

/* The keep smallest costs seen so far, ascending in top (*m of them): the
 * bound a row of a neighbour search matches against, HUGE_VAL until keep
 * are in. */
static double
mx_bound(const double *top, size_t m, size_t keep)
{
	return keep && m == keep ? top[keep - 1] : HUGE_VAL;
}

static void
mx_offer(double *top, size_t *m, size_t keep, double c)
{
	if (!keep || (*m == keep && c >= top[keep - 1]))
		return;
	size_t at = *m < keep ? (*m)++ : keep - 1;
	while (at > 0 && top[at - 1] > c) {
		top[at] = top[at - 1];
		at--;
	}
	top[at] = c;
}

/* The match of row i against column k; with keep (a neighbour search,
 * which needs only the row's keep nearest) bounded by the keep-th best so
 * far: a cost at or above it may then be any value at or above it, which
 * mx_nearest never picks over the ones below. */
static int
mx_match(struct mx_job *j, struct gsc_match_ws *ws, const struct gsc_match_opts *m,
	 size_t i, size_t k, double *top, size_t *ntop, size_t keep, double *out,
	 struct gsc_err *e)
{
	int rc = gsc_match_bounded(ws, j->d[i], j->d[k], m, mx_bound(top, *ntop, keep), out,
				   NULL, NULL, e);
	if (!rc)
		mx_offer(top, ntop, keep, *out);
	return rc;
}

/* Row i of the matrix into row, its candidates cand (kc of them) if not
 * NULL; 0 or the failing match's code (message in e).  top has room for
 * j->k costs. */
static int
mx_row(struct mx_job *j, struct gsc_match_ws *ws, size_t i, const int64_t *cand,
       double *row, double *tmp, double *top, struct gsc_err *e)
{
	const struct gsc_matrix_opts *o = j->o;
	size_t n = j->n, keep = j->knn ? j->k : 0, ntop = 0;
	int rc = 0;
	if (!cand) {
		row[i] = 0;
		for (size_t k = j->sym ? i + 1 : 0; k < n && !rc; k++)
			if (k != i)
				rc = mx_match(j, ws, &o->match, i, k, top, &ntop, keep, &row[k], e);
		return rc;
	}
	for (size_t k = 0; k < n; k++)
		row[k] = INFINITY;
	row[i] = 0;
	const struct gsc_match_opts *m1 = j->cascade ? &j->fast : &o->match;
	for (size_t c = 0; c < o->kc && !rc; c++) {
		int64_t k = cand[c];
		/* A column listed twice is matched once (twice would also
		 * offer its cost twice to the bound). */
		if (k >= 0 && (size_t)k < n && (size_t)k != i && !isfinite(row[k]))
			rc = mx_match(j, ws, m1, i, (size_t)k, top, &ntop,
				      j->cascade ? 0 : keep, &row[k], e);
	}
	if (!j->cascade || rc)
		return rc;
	double cut = mx_kth(row, n, i, o->refine, tmp);
	for (size_t k = 0; k < n && !rc; k++) {
		if (k == i || !isfinite(row[k]))
			continue;
		if (row[k] <= cut)
			rc = mx_match(j, ws, &o->match, i, k, top, &ntop, keep, &row[k], e);
		else
			row[k] = INFINITY;
	}
	return rc;
}

/* The k smallest finite entries of row (self excluded), ascending (ties
 * by index), into nbr and cost; -1 and INFINITY past the last. */
static void
mx_nearest(const double *row, size_t n, size_t self, size_t k, int64_t *nbr, double *cost)
{
	size_t got = 0;
	for (size_t j = 0; j < n; j++) {
		if (j == self || !isfinite(row[j]))
			continue;
		size_t at;
		if (got < k)
			at = got++;
		else if (row[j] < cost[k - 1])
			at = k - 1;
		else
			continue;
		while (at > 0 && cost[at - 1] > row[j]) {
			cost[at] = cost[at - 1];
			nbr[at] = nbr[at - 1];
			at--;
		}
		cost[at] = row[j];
		nbr[at] = (int64_t)j;
	}
	for (; got < k; got++) {
		nbr[got] = -1;
		cost[got] = INFINITY;
	}
}

static void *
mx_worker(void *arg)
{
	struct mx_job *j = arg;
	struct gsc_match_ws *ws = gsc_match_ws_new();
	struct gsc_err e;
	double *tmp = j->cascade ? malloc((j->n ? j->n : 1) * sizeof *tmp) : NULL;
	double *own = j->knn ? malloc((j->n ? j->n : 1) * sizeof *own) : NULL;
	double *top = j->knn ? malloc(j->k * sizeof *top) : NULL;
	if (!ws || (j->cascade && !tmp) || (j->knn && (!own || !top))) {
		gsc_match_ws_free(ws);
		free(tmp);
		free(own);
		free(top);
		pthread_mutex_lock(&j->mu);
		if (!j->rc) {
			j->rc = GSC_ENOMEM;
			snprintf(j->msg, sizeof j->msg, "out of memory");
		}
		pthread_mutex_unlock(&j->mu);
		return NULL;
	}
	size_t total = j->nrows;
	for (;;) {
		pthread_mutex_lock(&j->mu);
		size_t r = j->next++;
		int stop = j->rc || j->cancel;
		pthread_mutex_unlock(&j->mu);
		if (r >= total || stop)
			break;
		size_t i = j->rows ? j->rows[r] : r;
		const int64_t *cand = j->o->cand ? j->o->cand + r * j->o->kc : NULL;
		double *row = j->knn ? own : j->D + r * j->n;
		int rc = i < j->n ? mx_row(j, ws, i, cand, row, tmp, top, &e) : GSC_EINVAL;
		if (!rc && j->knn)
			mx_nearest(row, j->n, i, j->k, j->nbr + r * j->k, j->cost + r * j->k);
		pthread_mutex_lock(&j->mu);
		if (rc && !j->rc) {
			j->rc = rc;
			if (j->o->names)
				snprintf(j->msg, sizeof j->msg, "%.200s: %.300s", j->o->names[i], e.msg);
			else
				snprintf(j->msg, sizeof j->msg, "row %zu: %.400s", i, e.msg);
		}
		j->done++;
		/* Progress from under the lock: calls are serialised. */
		if (j->o->progress && !j->cancel && j->o->progress(j->done, total, j->o->ctx))
			j->cancel = 1;
		pthread_mutex_unlock(&j->mu);
	}
	gsc_match_ws_free(ws);
	free(tmp);
	free(own);
	free(top);
	return NULL;
}

static int
mx_run(struct mx_job *j0, struct gsc_err *err)
{
	struct mx_job j = *j0;
	const struct gsc_matrix_opts *o = j.o;
	size_t n = j.nrows;
	pthread_t th[256];
	size_t started = 0, jobs = o->jobs;
	j.fast = o->match;
	j.fast.matching = GSC_MATCHING_ANCHOR;
	j.cascade = o->cand && gsc_match_cascades(&o->match, o->refine, o->kc);
	if (!jobs) {
		long nc = sysconf(_SC_NPROCESSORS_ONLN);
		jobs = nc > 0 ? (size_t)nc : 1;
	}
	if (jobs > 256)
		jobs = 256;
	if (jobs > n)
		jobs = n ? n : 1;
	pthread_mutex_init(&j.mu, NULL);
	for (size_t t = 0; t < jobs; t++)
		if (pthread_create(&th[t], NULL, mx_worker, &j) == 0)
			started++;
	if (!started)
		mx_worker(&j);
	for (size_t t = 0; t < started; t++)
		pthread_join(th[t], NULL);
	pthread_mutex_destroy(&j.mu);
	if (!j.rc && j.cancel) {
		j.rc = GSC_EINTR;
		snprintf(j.msg, sizeof j.msg, "interrupted");
	}
	if (j.rc)
		gsc_err_set(err, j.rc, "%s", j.msg);
	return j.rc;
}

/* Whether the cost of a onto b is that of b onto a, up to float
 * rounding: the one-to-one matchers' are (a matching read backwards is a
 * matching, at the same cost; the DP's cyclic order-preserving ones too),
 * the best match's (every point of A to its nearest in B) is not. */
static int
mx_symmetric(const struct gsc_match_opts *m)
{
	return m->matching == GSC_MATCHING_DP || m->matching == GSC_MATCHING_HUNGARIAN;
}

int
gsc_matrix_rows(struct gsc_desc *const *d, size_t n, const size_t *rows, size_t nrows,
		const struct gsc_matrix_opts *o, double *out, struct gsc_err *err)
{
	int rc = gsc_match_opts_check(&o->match, err);
	if (rc || !nrows)
		return rc;
	if (o->runner)
		return o->runner->rows(o->runner->self, d, n, rows, nrows, o, out, err);
	struct mx_job j = {.d = d, .n = n, .o = o, .D = out, .rows = rows, .nrows = nrows,
			   .sym = !o->cand && mx_symmetric(&o->match)};
	return mx_run(&j, err);
}

int
gsc_matrix(struct gsc_desc *const *d, size_t n, const struct gsc_matrix_opts *o,
	   double *D, struct gsc_err *err)
{
	/* A symmetric cost is matched once a pair, the upper triangle, and
	 * mirrored: half the matches (the 1,400-shape matrix of README,
	 * "Speed": 151 -> 75 s), the lower triangle differing from matching it
	 * by float rounding.  Whoever computes the rows (o->runner), the
	 * mirror is made here, once. */
	int rc = gsc_matrix_rows(d, n, NULL, n, o, D, err);
	for (size_t i = 0; !rc && !o->cand && mx_symmetric(&o->match) && i < n; i++)
		for (size_t k = i + 1; k < n; k++)
			D[k * n + i] = D[i * n + k];
	return rc;
}

int
gsc_knn(struct gsc_desc *const *d, size_t n, const size_t *rows, size_t nrows,
	const struct gsc_matrix_opts *o, size_t k, int64_t *nbr, double *cost,
	struct gsc_err *err)
{
	if (!k)
		return gsc_err_set(err, GSC_ERANGE, "k = 0 neighbours");
	int rc = gsc_match_opts_check(&o->match, err);
	if (rc || !nrows)
		return rc;
	if (o->runner)
		return o->runner->knn(o->runner->self, d, n, rows, nrows, o, k, nbr, cost, err);
	struct mx_job j = {.d = d, .n = n, .o = o, .rows = rows, .nrows = nrows, .k = k,
			   .knn = 1, .nbr = nbr, .cost = cost};
	return mx_run(&j, err);
}

/* ---- scores */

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
	return gsc_eval_rows(D, n, label, ranks, NULL, n, out);
}

int
gsc_eval_rows(const double *D, size_t n, char *const *label, size_t ranks,
	      const size_t *rows, size_t nrows, struct gsc_eval *out)
{
	memset(out, 0, sizeof *out);
	if (ranks > 64)
		ranks = 64;
	out->ranks = ranks;
	out->queries = nrows;
	if (n < 2 || !nrows)
		return 0;
	struct eval_pair *p = malloc(n * sizeof *p);
	if (!p)
		return GSC_ENOMEM;
	size_t bull = 0, bullmax = 0, apq = 0;
	double apsum = 0;
	for (size_t q = 0; q < nrows; q++) {
		size_t i = rows ? rows[q] : q;
		if (i >= n)
			continue;
		size_t m = 0, cs = 1;
		for (size_t k = 0; k < n; k++) {
			if (k == i)
				continue;
			cs += eval_same(label[i], label[k]);
			/* A NaN would break the sort's order: it never ranks. */
			p[m].d = isnan(D[i * n + k]) ? INFINITY : D[i * n + k];
			p[m].k = k;
			m++;
		}
		qsort(p, m, sizeof *p, eval_cmp);
		size_t found = 0;
		double ap = 0;
		for (size_t r = 0; r < m; r++) {
			int hit = isfinite(p[r].d) && eval_same(label[p[r].k], label[i]);
			if (r < ranks)
				out->counts[r] += hit;
			if (hit) {
				found++;
				ap += (double)found / (double)(r + 1);
			}
		}
		if (cs > 1) {
			apsum += ap / (double)(cs - 1);
			apq++;
		}
		size_t hits = 1;
		for (size_t r = 0; r + 1 < 2 * cs && r < m; r++)
			hits += isfinite(p[r].d) && eval_same(label[p[r].k], label[i]);
		bull += hits;
		bullmax += cs;
	}
	for (size_t r = 0; r < ranks; r++)
		out->sum += out->counts[r];
	out->top1 = (double)out->counts[0] / (double)nrows;
	out->bullseye = (double)bull / (double)bullmax;
	out->map = apq ? apsum / (double)apq : 0;
	free(p);
	return 0;
}
