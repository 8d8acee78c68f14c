/* pool-explore: the exploration behind the spectral pooled vector (README,
 * "The retrieval engine at scale"), kept so that its figures can be
 * reproduced; not a benchmark of the shipped code.  For the default
 * descriptor only (16 geodesic floats, then two shape contexts of 60, a
 * point).  Every stored descriptor is decoded once and summarised in
 * blocks (0: the geodesic quantiles; 1, 2: mean and deviation of the
 * Euclidean shape context's bins; 3, 4: the same of the inner one; 5: the
 * geodesic channels' harmonics 1..3; 6, 7: harmonic 1 of each Euclidean,
 * inner bin); for each combination of block weights below (each block
 * scaled by its mean squared distance between random pairs of this
 * store; a negative weight: unscaled), the share of the exact top 5 among
 * the K nearest by a linear scan, for the queries of query-bench.  With
 * SKETCH=1, a sketch stage after the first combination's scan: 20 points'
 * full descriptors a shape, matched to the query's points by best match
 * (mode 0) or along the contour within a point (mode 2).
 * Usage: pool-explore STORE QUERIES EXACT_CACHE (written by query-bench
 * with GSC_EXACT_CACHE) [COMBINATION for the sketch, 1] */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bench.h"
#include "gsc-query.h"

#define TOP 5
#define NS 20
#define NB 8 /* blocks */
/* blocks: 0 g quantiles 80, 1 euclid sc 120, 2 inner sc 120, 3 g dft 48, 4 sc dft 0 */
static const size_t bdim[NB] = {80, 60, 60, 60, 60, 48, 60, 60};
static size_t boff[NB], tdim;

struct shp {
	int64_t id;
	float *f;      /* tdim */
	float *sk;     /* NS x 136 */
};

static struct shp *S;
static size_t nS, capS;

static void
pool_sc(const struct gsc_desc *d, size_t off, float *out)
{
	for (size_t k = 0; k < 60; k++) {
		double s = 0, s2 = 0;
		for (size_t i = 0; i < d->n; i++) {
			double v = d->v[i * d->dim + off + k];
			s += v;
			s2 += v * v;
		}
		double m = s / d->n, var = s2 / d->n - m * m;
		out[2 * k] = (float)m;
		out[2 * k + 1] = (float)sqrt(var > 0 ? var : 0);
	}
}

static void
feat(const struct gsc_desc *d, float *f, float *sk)
{
	struct gsc_err e;
	float p[200];
	gsc_desc_pool_with(d, GSC_POOLING_QUANTILES, p, &e);
	memcpy(f + boff[0], p, 80 * 4);
	float t[120];
	for (int k = 0; k < 60; k++) {
		f[boff[1] + k] = p[80 + 2 * k];
		f[boff[2] + k] = p[80 + 2 * k + 1];
	}
	pool_sc(d, 76, t);
	for (int k = 0; k < 60; k++) {
		f[boff[3] + k] = t[2 * k];
		f[boff[4] + k] = t[2 * k + 1];
	}
	size_t n = d->n;
	/* dft of 16 channels (mean, absdiff of sides), harmonics 1..3 */
	for (size_t k = 0; k < 16; k++) {
		for (int h = 1; h <= 3; h++) {
			double re = 0, im = 0;
			for (size_t i = 0; i < n; i++) {
				const float *r = d->v + i * d->dim;
				double v = k < 8 ? 0.5 * (r[k] + r[8 + k]) : fabs(r[k - 8] - r[k]);
				double a = 2 * M_PI * h * (double)i / n;
				re += v * cos(a);
				im += v * sin(a);
			}
			f[boff[5] + k * 3 + h - 1] = (float)(sqrt(re * re + im * im) / n);
		}
	}
	/* dft of 60 euclid / inner sc bins, harmonic 1 */
	for (size_t k = 0; k < 120; k++) {
		double re = 0, im = 0;
		for (size_t i = 0; i < n; i++) {
			double v = d->v[i * d->dim + 16 + k];
			double a = 2 * M_PI * (double)i / n;
			re += v * cos(a);
			im += v * sin(a);
		}
		f[boff[6] + k] = (float)(sqrt(re * re + im * im) / n);
	}
	for (size_t j = 0; j < NS; j++)
		memcpy(sk + j * 136, d->v + (j * n / NS) * d->dim, 136 * 4);
}

static int
cb(const struct gsc_index_shape *s, void *ctx)
{
	(void)ctx;
	if (nS == capS) {
		capS = capS ? 2 * capS : 1024;
		S = realloc(S, capS * sizeof *S);
	}
	S[nS].id = s->id;
	S[nS].f = malloc(tdim * 4);
	S[nS].sk = malloc(NS * 136 * 4);
	feat(s->desc, S[nS].f, S[nS].sk);
	nS++;
	return 0;
}

static double bw[NB]; /* block weights (incl. normalisation) */

static float
fdist(const float *a, const float *b)
{
	double t = 0;
	for (int bl = 0; bl < NB; bl++) {
		if (bw[bl] == 0)
			continue;
		float s = 0;
		for (size_t k = boff[bl]; k < boff[bl] + bdim[bl]; k++) {
			float e = a[k] - b[k];
			s += e * e;
		}
		t += bw[bl] * s;
	}
	return (float)t;
}

struct rk {
	float d;
	size_t i;
};
static int
rkcmp(const void *x, const void *y)
{
	const struct rk *a = x, *b = y;
	return (a->d > b->d) - (a->d < b->d);
}

/* Every shape but the one of id qid, nearest first by the weighted pooled
 * distance, into R; their count. */
static size_t
rank_pooled(int64_t qid, struct rk *R)
{
	size_t iq = 0, m = 0;
	for (size_t i = 0; i < nS; i++)
		if (S[i].id == qid)
			iq = i;
	for (size_t i = 0; i < nS; i++) {
		if (i == iq)
			continue;
		R[m].d = fdist(S[iq].f, S[i].f);
		R[m++].i = i;
	}
	qsort(R, m, sizeof *R, rkcmp);
	return m;
}

static double gm = 1, sm = 1;
/* sketch distance, query full desc q (n x 136), candidate sketch */
static float
skdist(const struct gsc_desc *q, const float *sk, int mode)
{
	size_t n = q->n;
	static float D[NS][4096];
	for (size_t j = 0; j < NS; j++)
		for (size_t i = 0; i < n; i++) {
			const float *a = q->v + i * 136, *b = sk + j * 136;
			float g = 0, s = 0;
			for (size_t k = 0; k < 16; k++) {
				float e = a[k] - b[k];
				g += e * e;
			}
			for (size_t k = 16; k < 136; k++) {
				float e = a[k] - b[k];
				s += e * e;
			}
			D[j][i] = (float)(g / gm + s / sm);
		}
	if (mode == 0) {
		float t = 0;
		for (size_t j = 0; j < NS; j++) {
			float m = 1e30f;
			for (size_t i = 0; i < n; i++)
				if (D[j][i] < m)
					m = D[j][i];
			t += m;
		}
		return t;
	}
	float best = 1e30f;
	for (size_t t = 0; t < n; t++) {
		float c = 0;
		for (size_t j = 0; j < NS; j++) {
			/* allow +-1 slack */
			size_t i = (t + j * n / NS) % n;
			float m = D[j][i];
			if (mode == 2) {
				float l = D[j][(i + n - 1) % n], r = D[j][(i + 1) % n];
				if (l < m) m = l;
				if (r < m) m = r;
			}
			c += m;
		}
		if (c < best)
			best = c;
	}
	return best;
}

int
main(int argc, char **argv)
{
	size_t off = 0;
	for (int b = 0; b < NB; b++) {
		boff[b] = off;
		off += bdim[b];
	}
	tdim = off;
	size_t nq = strtoul(argv[2], NULL, 10);
	struct gsc_index *ix;
	struct gsc_err err;
	struct gsc_index_info info;
	if (gsc_index_open(argv[1], GSC_INDEX_READONLY, NULL, &ix, &err)) {
		fprintf(stderr, "%s\n", err.msg);
		return 1;
	}
	gsc_index_info(ix, &info);
	int64_t *qid = malloc(nq * sizeof *qid);
	struct gsc_desc **qd = calloc(nq, sizeof *qd);
	for (size_t i = 0; i < nq; i++) {
		struct gsc_index_shape *s;
		qid[i] = 1 + (int64_t)((i * info.shapes) / nq);
		if (gsc_index_get_id(ix, qid[i], GSC_GET_DESC, &s)) {
			fprintf(stderr, "get %ld: %s\n", (long)qid[i], gsc_index_errmsg(ix));
			return 1;
		}
		qd[i] = s->desc;
		s->desc = NULL;
		gsc_index_shape_free(s);
	}
	int64_t (*ex)[TOP] = calloc(nq, sizeof *ex);
	FILE *cf = fopen(argv[3], "r");
	double xms;
	size_t cn;
	if (!cf || fscanf(cf, "exact-ms %lf nq %zu", &xms, &cn) != 2 || cn != nq) {
		fprintf(stderr, "bad cache header\n");
		return 1;
	}
	for (size_t q = 0; q < nq; q++) {
		long id;
		size_t c;
		char h[33];
		if (fscanf(cf, "%ld %32s %zu", &id, h, &c) != 3 || id != qid[q] || c != TOP) {
			fprintf(stderr, "bad cache line %zu\n", q);
			return 1;
		}
		for (int r = 0; r < TOP; r++) {
			double cost;
			if (fscanf(cf, "%ld %lf", &ex[q][r], &cost) != 2)
				return 1;
		}
	}
	fclose(cf);
	double t0 = bench_now();
	gsc_index_foreach(ix, GSC_GET_DESC, cb, NULL);
	fprintf(stderr, "loaded %zu in %.1f s\n", nS, bench_now() - t0);
	/* block normalisation from random pairs */
	double bm[NB] = {0};
	srand(1);
	for (int t = 0; t < 2000; t++) {
		size_t a = (size_t)rand() % nS, b = (size_t)rand() % nS;
		for (int bl = 0; bl < NB; bl++) {
			double s = 0;
			for (size_t k = boff[bl]; k < boff[bl] + bdim[bl]; k++) {
				double e = S[a].f[k] - S[b].f[k];
				s += e * e;
			}
			bm[bl] += s / 2000;
		}
	}
	for (int bl = 0; bl < NB; bl++)
		fprintf(stderr, "block %d mean sq %.4g\n", bl, bm[bl]);
	/* per-point means for sketch normalisation */
	{
		double g = 0, s = 0;
		size_t c = 0;
		for (int t = 0; t < 2000; t++) {
			size_t a = (size_t)rand() % nS, b = (size_t)rand() % nS;
			size_t ja = (size_t)rand() % NS, jb = (size_t)rand() % NS;
			const float *x = S[a].sk + ja * 136, *y = S[b].sk + jb * 136;
			for (size_t k = 0; k < 16; k++)
				g += (x[k] - y[k]) * (x[k] - y[k]);
			for (size_t k = 16; k < 136; k++)
				s += (x[k] - y[k]) * (x[k] - y[k]);
			c++;
		}
		gm = g / c;
		sm = s / c;
	}
	struct rk *R = malloc(nS * sizeof *R);
	static const size_t Ks[] = {20, 40, 80, 160, 320, 640, 1280, 2560, 5000, 10000};
	const int nK = 10;
	/* combos: weights relative (raw weight = w / bm) */
	static const double combos[][NB] = {
	    {-1, -1, -1, 0, 0, 0, 0, 0},
	    {1, 1, 0, 0, 0, 1, 1, 0},
	    {1, 1, 0, 1, 0, 1, 0, 0},
	    {1, 1, 0, 0, 0, 1, 0, 0},
	    {1, 1, 0, 1, 0, 1, 1, 1},
	    {1, 1, 0, 0, 0, 0, 1, 0},
	    {1, 1, 0, 1, 0, 1, 0.5, 0.5},
	    {1, 1, 0, 0, 0, 1, 0.5, 0},
	    {1, 1, 0, 1, 0, 1, 1, 0},
	    {1, 1, 0, 1, 0, 0, 0, 0},
	};
	int ncombo = sizeof combos / sizeof combos[0];
	int sel = argc > 4 ? atoi(argv[4]) : 1;
	for (int c = 0; c < ncombo; c++) {
		for (int bl = 0; bl < NB; bl++)
			bw[bl] = combos[c][bl] < 0 ? 1 : combos[c][bl] / bm[bl];
		double hit[10] = {0};
		for (size_t q = 0; q < nq; q++) {
			size_t m = rank_pooled(qid[q], R);
			for (int r = 0; r < TOP; r++) {
				size_t rank = m;
				for (size_t k = 0; k < m; k++)
					if (S[R[k].i].id == ex[q][r]) {
						rank = k;
						break;
					}
				for (int kk = 0; kk < nK; kk++)
					hit[kk] += rank < Ks[kk];
			}
		}
		printf("combo %d (", c);
		for (int bl = 0; bl < NB; bl++)
			printf("%s%g", bl ? " " : "", combos[c][bl]);
		printf("):");
		for (int kk = 0; kk < nK; kk++)
			printf(" K%zu=%.3f", Ks[kk], hit[kk] / (TOP * nq));
		printf("\n");
		fflush(stdout);
	}
	/* sketch stage on combo sel */
	for (int bl = 0; bl < NB; bl++)
		bw[bl] = combos[sel][bl] < 0 ? 1 : combos[sel][bl] / bm[bl];
	static const size_t N1s[] = {1000, 3000};
	static const size_t K2s[] = {40, 80, 160};
	for (int mode = 0; mode < (getenv("SKETCH") ? 3 : 0); mode += 2)
		for (int a = 0; a < 2; a++) {
			size_t N1 = N1s[a] < nS - 1 ? N1s[a] : nS - 1;
			double hit[3] = {0};
			double ts = bench_now();
			for (size_t q = 0; q < nq; q++) {
				rank_pooled(qid[q], R);
				for (size_t k = 0; k < N1; k++)
					R[k].d = skdist(qd[q], S[R[k].i].sk, mode);
				qsort(R, N1, sizeof *R, rkcmp);
				for (int r = 0; r < TOP; r++) {
					size_t rank = N1;
					for (size_t k = 0; k < N1; k++)
						if (S[R[k].i].id == ex[q][r]) {
							rank = k;
							break;
						}
					for (int kk = 0; kk < 3; kk++)
						hit[kk] += rank < K2s[kk];
				}
			}
			printf("sketch mode %d N1=%zu:", mode, N1);
			for (int kk = 0; kk < 3; kk++)
				printf(" K%zu=%.3f", K2s[kk], hit[kk] / (TOP * nq));
			printf("  (%.1f us a candidate)\n", 1e6 * (bench_now() - ts) / (nq * N1));
			fflush(stdout);
		}
	return 0;
}
