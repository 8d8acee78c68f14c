/* query-bench: latency and recall of gsc-query's prefiltered pipeline
 * against the exact rerank, on an existing store.  For Q stored shapes as
 * queries (themselves excluded), the exact top 5 is computed once, then for
 * every K of the curve the prefiltered top 5, its recall@5 and its latency.
 * Prints medians, the recall-versus-K curve, the latency of the default
 * query plain and re-ranked over the stored graph (when there is one),
 * the peak memory, and a checksum of the exact costs.  The exact answers
 * do not depend on the prefilter: with GSC_EXACT_CACHE=FILE they are read
 * from FILE when it holds them (as a run with that variable wrote them),
 * so that two prefilters of one collection are compared without the
 * exact scan twice (15 s a query at 100,000 shapes).
 * JOBS threads (default 1) compute the exact answers, each on its own
 * handle: at 1,000,000 shapes one exact query takes minutes.
 * QB_REFINE=R sets the cascade's refine (0: the DP on every candidate).
 * Usage: query-bench STORE [QUERIES] [K,K,...] [JOBS] */
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>

#include "bench.h"
#include "gsc-query.h"

#define TOP 5

/* The exact answers of queries t, t + jobs, ... on a handle of its own,
 * with the options o (exact). */
struct qb_exact {
	const char *store;
	const struct gsc_query_opts *o;
	struct gsc_desc **qd;
	const int64_t *qid;
	size_t nq, jobs, t;
	struct gsc_query_hit (*ex)[TOP];
	size_t *nex;
	double *lat;
	int rc;
	char msg[512];
};

static void *
qb_exact_work(void *arg)
{
	struct qb_exact *w = arg;
	struct gsc_index *ix;
	struct gsc_err err;
	if ((w->rc = gsc_index_open(w->store, GSC_INDEX_READONLY, NULL, &ix, &err))) {
		snprintf(w->msg, sizeof w->msg, "%s", err.msg);
		return NULL;
	}
	struct gsc_query_opts o = *w->o;
	for (size_t q = w->t; q < w->nq; q += w->jobs) {
		o.exclude = w->qid[q];
		double a = bench_now();
		if ((w->rc = gsc_query_run(ix, w->qd[q], &o, w->ex[q], &w->nex[q]))) {
			snprintf(w->msg, sizeof w->msg, "%s", gsc_index_errmsg(ix));
			break;
		}
		w->lat[q] = bench_now() - a;
	}
	gsc_index_close(ix);
	return NULL;
}

int
main(int argc, char **argv)
{
	if (argc < 2) {
		fprintf(stderr, "usage: query-bench STORE [QUERIES] [K,K,...] [JOBS]\n");
		return 2;
	}
	size_t nq = argc > 2 ? strtoul(argv[2], NULL, 10) : 50;
	const char *klist = argc > 3 ? argv[3] : "5,10,20,40,80,160";
	size_t jobs = argc > 4 ? strtoul(argv[4], NULL, 10) : 1;
	if (jobs < 1 || jobs > 256)
		jobs = 1;
	size_t ks[32], nk = 0;
	for (const char *p = klist; *p && nk < 32;) {
		ks[nk++] = strtoul(p, NULL, 10);
		p = strchr(p, ',');
		if (!p)
			break;
		p++;
	}
	struct gsc_index *ix;
	struct gsc_err err;
	struct gsc_index_info info;
	if (gsc_index_open(argv[1], GSC_INDEX_READONLY, NULL, &ix, &err)) {
		fprintf(stderr, "query-bench: %s\n", err.msg);
		return 1;
	}
	gsc_index_info(ix, &info);
	/* The queries: evenly spaced ids (ids are 1..n for a store built in
	 * one go). */
	int64_t *qid = malloc(nq * sizeof *qid);
	char (*qhash)[33] = calloc(nq, sizeof *qhash); /* the files' hashes, hex */
	struct gsc_desc **qd = calloc(nq, sizeof *qd);
	size_t got = 0;
	for (size_t i = 0; i < nq; i++) {
		struct gsc_index_shape *s;
		int64_t id = 1 + (int64_t)((i * info.shapes) / nq);
		if (gsc_index_get_id(ix, id, GSC_GET_DESC, &s))
			continue;
		qid[got] = id;
		for (int b = 0; b < 16; b++)
			snprintf(qhash[got] + 2 * b, 3, "%02x", s->hash[b]);
		qd[got++] = s->desc;
		s->desc = NULL;
		gsc_index_shape_free(s);
	}
	nq = got;
	int rebuilt;
	double t0 = bench_now();
	if (gsc_index_prefilter_sync(ix, &rebuilt)) {
		fprintf(stderr, "query-bench: %s\n", gsc_index_errmsg(ix));
		return 1;
	}
	double tsync = bench_now() - t0;
	struct gsc_query_opts o, o0;
	gsc_query_opts_init(&o);
	gsc_query_opts_init(&o0);
	o.top = TOP;
	o.rerank = GSC_RERANK_NONE;
	struct gsc_query_hit (*ex)[TOP] = calloc(nq, sizeof *ex), hits[TOP];
	size_t *nex = calloc(nq, sizeof *nex);
	double *lat = calloc(nq, sizeof *lat), checksum = 0;
	o.exact = 1;
	const char *cache = getenv("GSC_EXACT_CACHE");
	FILE *cf = cache ? fopen(cache, "r") : NULL;
	double exact_ms = 0;
	int cached = cf != NULL;
	if (cached) {
		/* "exact-ms X nq N", then a line a query: its id, the hash of
		 * its file (the same shape in the other store), the count,
		 * then (id, cost) pairs. */
		size_t cn;
		int ok = fscanf(cf, "exact-ms %lf nq %zu", &exact_ms, &cn) == 2 && cn == nq;
		for (size_t q = 0; ok && q < nq; q++) {
			long id;
			char h[33];
			ok = fscanf(cf, "%ld %32s %zu", &id, h, &nex[q]) == 3 && id == qid[q] &&
			     !strcmp(h, qhash[q]) && nex[q] <= TOP;
			for (size_t r = 0; ok && r < nex[q]; r++) {
				long hid;
				ok = fscanf(cf, "%ld %lf", &hid, &ex[q][r].cost) == 2;
				ex[q][r].id = hid;
				checksum += ex[q][r].cost;
			}
		}
		fclose(cf);
		if (!ok) {
			fprintf(stderr, "query-bench: %s: not the exact answers of these queries\n",
				cache);
			return 1;
		}
	} else {
		struct qb_exact w[256];
		pthread_t th[256];
		size_t started = 0;
		for (size_t t = 0; t < jobs; t++) {
			w[t] = (struct qb_exact){argv[1], &o, qd, qid, nq, jobs, t, ex, nex, lat, 0, ""};
			if (t && pthread_create(&th[t], NULL, qb_exact_work, &w[t]) != 0) {
				fprintf(stderr, "query-bench: cannot start a thread\n");
				return 1;
			}
			started++;
		}
		qb_exact_work(&w[0]);
		for (size_t t = 1; t < started; t++)
			pthread_join(th[t], NULL);
		for (size_t t = 0; t < jobs; t++)
			if (w[t].rc) {
				fprintf(stderr, "query-bench: %s\n", w[t].msg);
				return 1;
			}
		for (size_t q = 0; q < nq; q++)
			for (size_t r = 0; r < nex[q]; r++)
				checksum += ex[q][r].cost;
		exact_ms = 1e3 * bench_median(lat, nq);
		if (cache && (cf = fopen(cache, "w"))) {
			fprintf(cf, "exact-ms %.17g nq %zu\n", exact_ms, nq);
			for (size_t q = 0; q < nq; q++) {
				fprintf(cf, "%ld %s %zu", (long)qid[q], qhash[q], nex[q]);
				for (size_t r = 0; r < nex[q]; r++)
					fprintf(cf, " %ld %.17g", (long)ex[q][r].id, ex[q][r].cost);
				fprintf(cf, "\n");
			}
			fclose(cf);
		}
	}
	struct gsc_desc_opts params;
	gsc_index_params(ix, &params);
	printf("store %s: %zu shapes, %zu queries, prefilter %s over the %s pooled vector "
	       "(%s, %.1f ms)\n",
	       argv[1], info.shapes, nq,
	       info.shapes >= 2000 ? "FLANN kd-forest" : "linear scan",
	       params.pooling == GSC_POOLING_SPECTRAL ? "spectral" : "quantiles",
	       rebuilt ? "built" : "loaded", 1e3 * tsync);
	printf("exact rerank:  median %.2f ms per query%s\n", exact_ms,
	       cached ? " (cached)" : jobs > 1 ? " (queries on parallel threads)" : "");
	o.exact = 0;
	/* QB_REFINE=R: the cascade's rerank of the best R by anchor matching
	 * (0: the DP on all K), to tell the prefilter's loss from the
	 * cascade's. */
	const char *refine = getenv("QB_REFINE");
	if (refine && *refine) {
		o.refine = strtoul(refine, NULL, 10);
		printf("refine %zu (QB_REFINE)\n", o.refine);
	}
	printf("%8s %10s %12s\n", "K", "recall@5", "median ms");
	for (size_t k = 0; k < nk; k++) {
		o.candidates = ks[k];
		double rec = 0;
		for (size_t q = 0; q < nq; q++) {
			size_t nh;
			o.exclude = qid[q];
			double a = bench_now();
			if (gsc_query_run(ix, qd[q], &o, hits, &nh)) {
				fprintf(stderr, "query-bench: %s\n", gsc_index_errmsg(ix));
				return 1;
			}
			lat[q] = bench_now() - a;
			size_t inter = 0;
			for (size_t r = 0; r < nh; r++)
				for (size_t s = 0; s < nex[q]; s++)
					inter += hits[r].id == ex[q][s].id;
			rec += nex[q] ? (double)inter / (double)nex[q] : 1;
		}
		printf("%8zu %10.4f %12.3f%s\n", ks[k], rec / (double)nq,
		       1e3 * bench_median(lat, nq),
		       ks[k] == o0.candidates ? "   <- default" : "");
	}
	/* The default query, plain and re-ranked, on the same queries. */
	int present, usable;
	size_t grows;
	gsc_index_graph_state(ix, &o0, &present, &usable, &grows);
	if (usable) {
		double med[2];
		for (int pass = 0; pass < 2; pass++) {
			struct gsc_query_opts od = o0;
			od.top = TOP;
			od.rerank = pass ? GSC_RERANK_DIFFUSION : GSC_RERANK_NONE;
			for (size_t q = 0; q < nq; q++) {
				size_t nh;
				od.exclude = qid[q];
				double a = bench_now();
				if (gsc_query_run(ix, qd[q], &od, hits, &nh)) {
					fprintf(stderr, "query-bench: %s\n", gsc_index_errmsg(ix));
					return 1;
				}
				lat[q] = bench_now() - a;
			}
			med[pass] = 1e3 * bench_median(lat, nq);
		}
		printf("default query (K = %zu): plain %.3f ms, re-ranked over the graph %.3f ms "
		       "(+%.3f ms), median\n", o0.candidates, med[0], med[1], med[1] - med[0]);
	} else {
		printf("no fresh neighbour graph: re-ranked latency not measured\n");
	}
	struct rusage ru;
	getrusage(RUSAGE_SELF, &ru);
	printf("peak memory %.1f MB; checksum %.6f\n", ru.ru_maxrss / 1024.0, checksum);
	for (size_t q = 0; q < nq; q++)
		gsc_desc_free(qd[q]);
	free(qd);
	free(qid);
	free(qhash);
	free(ex);
	free(nex);
	free(lat);
	gsc_index_close(ix);
	return 0;
}
