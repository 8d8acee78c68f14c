/* diffusion.c: re-ranking a cost matrix by the collection's own context.
 *
 * Two shapes are similar when the shapes around them agree, not only when
 * their pair cost is small: a diffusion over the graph of nearest
 * neighbours spreads similarity along the manifold the collection samples.
 * The processes, as published:
 *  - the affinity is the self-tuning Gaussian kernel of Zelnik-Manor and
 *    Perona (NIPS 2004), W_ij = exp(-d_ij^2 / (s_i s_j)), s_i the mean
 *    distance of i to its k_scale nearest shapes, d the symmetrised cost;
 *  - the graph keeps each row's k largest affinities and is normalised to
 *    a random walk P_K (the locally constrained diffusion process of Yang,
 *    Koknar-Tezel and Latecki, CVPR 2009);
 *  - tensor product graph diffusion (Yang and Latecki, CVPR 2011):
 *    Q <- P_K Q P_K^T + I from Q = I; as Donoser and Bischof ("Diffusion
 *    processes for retrieval revisited", CVPR 2013) found, a few
 *    iterations of a kNN-sparsified process carry nearly all the gain, and
 *    the result ranks by Q + Q^T.
 * A query that is not in the collection (gsc_diffuse_query) is a new node
 * whose edges are its own reranked hits: its row of Q is the seeded walk
 * x <- x P_K^T ... over the stored graph, the query-side half of the same
 * process (Iscen et al., CVPR 2017, diffuse a query vector over a fixed
 * kNN graph; here by the same few sparse products, not conjugate
 * gradient, since the graph is sparse and the iterations few).
 *
 * The choices the papers leave open (k, k_scale, iterations, the +I) are
 * measured in README "Re-ranking", with one setting for every dataset.
 * The work is O(n^2 k) a iteration: P_K is stored as k (column, weight)
 * pairs a row. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "gsc-retrieval.h"

void
gsc_diffusion_opts_init(struct gsc_diffusion_opts *o)
{
	memset(o, 0, sizeof *o);
	o->k = 10;
	o->k_scale = 5;
	o->iterations = 4;
	o->identity = 1;
	o->alpha = 0.8;
	o->query_steps = 20;
}

int
gsc_diffusion_opts_check(const struct gsc_diffusion_opts *o, struct gsc_err *err)
{
	if (o->k < 1 || o->k > GSC_DIFFUSION_MAX_K)
		return gsc_err_set(err, GSC_ERANGE, "k = %zu out of range (1..%d)", o->k,
				   GSC_DIFFUSION_MAX_K);
	if (o->k_scale < 1 || o->k_scale > GSC_DIFFUSION_MAX_K)
		return gsc_err_set(err, GSC_ERANGE, "k_scale = %zu out of range (1..%d)",
				   o->k_scale, GSC_DIFFUSION_MAX_K);
	if (o->iterations < 1 || o->iterations > 100)
		return gsc_err_set(err, GSC_ERANGE, "iterations = %zu out of range (1..100)",
				   o->iterations);
	if (!(o->alpha >= 0 && o->alpha < 1))
		return gsc_err_set(err, GSC_ERANGE, "alpha = %g out of range [0, 1)", o->alpha);
	if (o->query_steps > 1000)
		return gsc_err_set(err, GSC_ERANGE, "query steps = %zu out of range (0..1000)",
				   o->query_steps);
	return 0;
}

/* One row's nearest entries: the indices of the m smallest values of v
 * (n of them, skip excluded, non-finite never), ascending, into idx; the
 * count found. */
static size_t
dif_nearest(const double *v, size_t n, size_t skip, size_t m, size_t *idx)
{
	size_t got = 0;
	for (size_t j = 0; j < n; j++) {
		if (j == skip || !isfinite(v[j]))
			continue;
		size_t at;
		if (got < m) {
			at = got++;
		} else if (v[j] < v[idx[m - 1]]) {
			at = m - 1;
		} else {
			continue;
		}
		while (at > 0 && v[idx[at - 1]] > v[j]) {
			idx[at] = idx[at - 1];
			at--;
		}
		idx[at] = j;
	}
	return got;
}

/* The sparse walk P_K: k (column, weight) a row, rows summing to 1. */
struct dif_graph {
	size_t n, k;
	size_t *col;   /* n x k, SIZE_MAX past a short row */
	double *w;     /* n x k */
};

/* Builds P_K from the symmetrised costs S (n x n, diagonal ignored). */
static int
dif_graph_build(const double *S, size_t n, const struct gsc_diffusion_opts *o,
		struct dif_graph *g)
{
	size_t k = o->k < n ? o->k : n, ks = o->k_scale < n ? o->k_scale : n;
	size_t m = k > ks ? k : ks;
	double *scale = malloc(n * sizeof *scale);
	size_t *idx = malloc((m ? m : 1) * sizeof *idx);
	g->n = n;
	g->k = k;
	g->col = malloc(n * k * sizeof *g->col);
	g->w = malloc(n * k * sizeof *g->w);
	if (!scale || !idx || !g->col || !g->w) {
		free(scale);
		free(idx);
		return GSC_ENOMEM;
	}
	/* Kernel scales: the mean distance to the k_scale nearest others. */
	for (size_t i = 0; i < n; i++) {
		size_t got = dif_nearest(S + i * n, n, i, ks, idx);
		double s = 0;
		for (size_t r = 0; r < got; r++)
			s += S[i * n + idx[r]];
		scale[i] = got && s > 0 ? s / (double)got : 1;
	}
	/* Each row keeps itself and its k - 1 nearest others (the largest
	 * affinities), weighted by the kernel and normalised. */
	for (size_t i = 0; i < n; i++) {
		size_t *c = g->col + i * k;
		double *w = g->w + i * k, tot = 0;
		size_t got = k > 1 ? dif_nearest(S + i * n, n, i, k - 1, idx) : 0;
		c[0] = i;
		w[0] = 1;
		for (size_t r = 0; r < got; r++) {
			double d = S[i * n + idx[r]];
			c[r + 1] = idx[r];
			w[r + 1] = exp(-d * d / (scale[i] * scale[idx[r]]));
		}
		for (size_t r = got + 1; r < k; r++) {
			c[r] = SIZE_MAX;
			w[r] = 0;
		}
		for (size_t r = 0; r < k; r++)
			tot += w[r];
		for (size_t r = 0; r < k; r++)
			w[r] /= tot;
	}
	free(scale);
	free(idx);
	return 0;
}

static void
dif_graph_free(struct dif_graph *g)
{
	free(g->col);
	free(g->w);
}

/* out = P X for a dense n x n X (out's rows: weighted sums of X's rows). */
static void
dif_left(const struct dif_graph *g, const double *X, double *out)
{
	size_t n = g->n;
	for (size_t i = 0; i < n; i++) {
		double *o = out + i * n;
		memset(o, 0, n * sizeof *o);
		for (size_t r = 0; r < g->k; r++) {
			size_t c = g->col[i * g->k + r];
			if (c == SIZE_MAX)
				continue;
			double w = g->w[i * g->k + r];
			const double *x = X + c * n;
			for (size_t j = 0; j < n; j++)
				o[j] += w * x[j];
		}
	}
}

/* out = X P^T: out[i][j] = sum_r P[j][r] X[i][col(j, r)]. */
static void
dif_right(const struct dif_graph *g, const double *X, double *out)
{
	size_t n = g->n, k = g->k;
	for (size_t i = 0; i < n; i++) {
		const double *x = X + i * n;
		double *o = out + i * n;
		for (size_t j = 0; j < n; j++) {
			double s = 0;
			for (size_t r = 0; r < k; r++) {
				size_t c = g->col[j * k + r];
				if (c != SIZE_MAX)
					s += g->w[j * k + r] * x[c];
			}
			o[j] = s;
		}
	}
}

int
gsc_diffuse(const double *D, size_t n, const struct gsc_diffusion_opts *o, double *R,
	    struct gsc_err *err)
{
	struct dif_graph g = {0};
	int rc = gsc_diffusion_opts_check(o, err);
	if (rc)
		return rc;
	if (n < 2) {
		for (size_t i = 0; i < n * n; i++)
			R[i] = 0;
		return 0;
	}
	double *S = malloc(n * n * sizeof *S), *Q = malloc(n * n * sizeof *Q);
	double *T = malloc(n * n * sizeof *T);
	if (!S || !Q || !T) {
		rc = gsc_err_set(err, GSC_ENOMEM, "out of memory for a %zu x %zu diffusion", n, n);
		goto out;
	}
	/* Symmetrised costs: the mean of both directions; a pair the
	 * prefilter left out in one direction takes the other. */
	for (size_t i = 0; i < n; i++)
		for (size_t j = 0; j < n; j++) {
			double a = D[i * n + j], b = D[j * n + i];
			S[i * n + j] = isfinite(a) && isfinite(b) ? 0.5 * (a + b)
				       : isfinite(a)		 ? a
								 : b;
		}
	if ((rc = dif_graph_build(S, n, o, &g))) {
		rc = gsc_err_set(err, rc, "out of memory for a %zu x %zu diffusion", n, n);
		goto out;
	}
	/* Q from I (with +I, TPG) or from P_K; each step Q <- P Q P^T (+ I). */
	for (size_t i = 0; i < n * n; i++)
		Q[i] = 0;
	for (size_t i = 0; i < n; i++) {
		if (o->identity) {
			Q[i * n + i] = 1;
			continue;
		}
		for (size_t r = 0; r < g.k; r++)
			if (g.col[i * g.k + r] != SIZE_MAX)
				Q[i * n + g.col[i * g.k + r]] = g.w[i * g.k + r];
	}
	for (size_t t = 0; t < o->iterations; t++) {
		dif_left(&g, Q, T);
		dif_right(&g, T, Q);
		if (o->identity)
			for (size_t i = 0; i < n; i++)
				Q[i * n + i] += 1;
	}
	/* Rank by Q + Q^T; as a dissimilarity, max - that, 0 on the
	 * diagonal. */
	double hi = 0;
	for (size_t i = 0; i < n; i++)
		for (size_t j = 0; j < n; j++)
			if (i != j && Q[i * n + j] + Q[j * n + i] > hi)
				hi = Q[i * n + j] + Q[j * n + i];
	for (size_t i = 0; i < n; i++)
		for (size_t j = 0; j <= i; j++) {
			double v = i == j ? 0 : hi - (Q[i * n + j] + Q[j * n + i]);
			R[i * n + j] = R[j * n + i] = v;
		}
out:
	dif_graph_free(&g);
	free(S);
	free(Q);
	free(T);
	return rc;
}

/* ---- query-time diffusion */

/* Kernel width of a row of ascending costs: the mean of its first m
 * finite ones (1 if none). */
static double
dif_width(const double *c, size_t k, size_t m)
{
	double s = 0;
	size_t got = 0;
	for (size_t r = 0; r < k && got < m; r++)
		if (isfinite(c[r])) {
			s += c[r];
			got++;
		}
	return got && s > 0 ? s / (double)got : 1;
}

int
gsc_diffuse_query(const struct gsc_graph *g, const int64_t *hit, const double *hcost,
		  size_t nh, int64_t exclude, const struct gsc_diffusion_opts *o, double *score,
		  struct gsc_err *err)
{
	int rc = gsc_diffusion_opts_check(o, err);
	if (rc)
		return rc;
	size_t n = g->n, k = g->k, ke = o->k > 1 ? o->k - 1 : 1;
	if (ke > k)
		ke = k;
	double *width = malloc((n ? n : 1) * sizeof *width), *deg = calloc(n ? n : 1, sizeof *deg);
	double *w = malloc((n * ke > 0 ? n * ke : 1) * sizeof *w), *y = calloc(n ? n : 1, sizeof *y);
	double *f = malloc((n ? n : 1) * sizeof *f), *t = malloc((n ? n : 1) * sizeof *t);
	if (!width || !deg || !w || !y || !f || !t) {
		rc = gsc_err_set(err, GSC_ENOMEM, "out of memory for a query diffusion over %zu shapes", n);
		goto out;
	}
	for (size_t j = 0; j < n; j++)
		width[j] = dif_width(g->cost + j * k, k, o->k_scale);
	/* Edge weights, symmetrised: each directed edge gives half of its
	 * weight to both ends' degrees. */
	for (size_t j = 0; j < n; j++)
		for (size_t r = 0; r < ke; r++) {
			int64_t m = g->nbr[j * k + r];
			double c = g->cost[j * k + r];
			double *e = &w[j * ke + r];
			*e = 0;
			if (m < 0 || (size_t)m >= n || (size_t)m == j || !isfinite(c) ||
			    (int64_t)j == exclude || m == exclude)
				continue;
			*e = 0.5 * exp(-c * c / (width[j] * width[m]));
			deg[j] += *e;
			deg[m] += *e;
		}
	for (size_t j = 0; j < n; j++)
		deg[j] = deg[j] > 0 ? 1 / sqrt(deg[j]) : 0;
	/* The query's affinities to its nearest hits. */
	size_t got = 0;
	double hc[GSC_DIFFUSION_MAX_K];
	for (size_t r = 0; r < nh && got < ke; r++)
		if (hit[r] >= 0 && (size_t)hit[r] < n && hit[r] != exclude && isfinite(hcost[r]))
			hc[got++] = hcost[r];
	double sq = dif_width(hc, got, o->k_scale), ysum = 0;
	got = 0;
	for (size_t r = 0; r < nh && got < ke; r++) {
		int64_t j = hit[r];
		if (j < 0 || (size_t)j >= n || j == exclude || !isfinite(hcost[r]))
			continue;
		y[j] += exp(-hcost[r] * hcost[r] / (sq * width[j]));
		ysum += y[j];
		got++;
	}
	for (size_t j = 0; j < n; j++) {
		y[j] = ysum > 0 ? y[j] / ysum : 0;
		f[j] = y[j];
	}
	/* f <- alpha S f + (1 - alpha) y, S = D^-1/2 W D^-1/2. */
	for (size_t step = 0; step < o->query_steps; step++) {
		for (size_t j = 0; j < n; j++)
			t[j] = 0;
		for (size_t j = 0; j < n; j++)
			for (size_t r = 0; r < ke; r++) {
				double e = w[j * ke + r];
				if (e == 0)
					continue;
				size_t m = (size_t)g->nbr[j * k + r];
				double v = e * deg[j] * deg[m];
				t[j] += v * f[m];
				t[m] += v * f[j];
			}
		for (size_t j = 0; j < n; j++)
			f[j] = o->alpha * t[j] + (1 - o->alpha) * y[j];
	}
	memcpy(score, f, n * sizeof *f);
	if (exclude >= 0 && (size_t)exclude < n)
		score[exclude] = 0;
out:
	free(width);
	free(deg);
	free(w);
	free(y);
	free(f);
	free(t);
	return rc;
}

int
gsc_diffuse_rows(const double *D, size_t n, const struct gsc_diffusion_opts *o, double *R,
		 struct gsc_err *err)
{
	size_t k = o->k > 1 ? o->k - 1 : 1;
	int64_t *nbr = malloc((n * k > 0 ? n * k : 1) * sizeof *nbr);
	double *cost = malloc((n * k > 0 ? n * k : 1) * sizeof *cost);
	double *score = malloc((n ? n : 1) * sizeof *score);
	size_t *idx = malloc(k * sizeof *idx);
	int rc = 0;
	if (!nbr || !cost || !score || !idx) {
		rc = gsc_err_set(err, GSC_ENOMEM, "out of memory for a %zu x %zu diffusion", n, n);
		goto out;
	}
	/* The graph: each row's k nearest others, as the store keeps it. */
	for (size_t i = 0; i < n; i++) {
		size_t got = dif_nearest(D + i * n, n, i, k, idx);
		for (size_t r = 0; r < k; r++) {
			nbr[i * k + r] = r < got ? (int64_t)idx[r] : -1;
			cost[i * k + r] = r < got ? D[i * n + idx[r]] : INFINITY;
		}
	}
	struct gsc_graph g = {.n = n, .k = k, .nbr = nbr, .cost = cost};
	/* Each shape a query the graph does not hold: its own row's nearest
	 * hits seed the walk over the others. */
	for (size_t i = 0; i < n && !rc; i++) {
		rc = gsc_diffuse_query(&g, nbr + i * k, cost + i * k, k, (int64_t)i, o, score, err);
		double hi = 0;
		for (size_t j = 0; j < n; j++)
			hi = score[j] > hi ? score[j] : hi;
		for (size_t j = 0; j < n; j++)
			R[i * n + j] = j == i ? 0 : hi - score[j];
	}
out:
	free(nbr);
	free(cost);
	free(score);
	free(idx);
	return rc;
}
