/* gsc-retrieval.h: retrieval over a collection of descriptors: the
 * all-pairs cost matrix (section 4, Fig. 5) over a thread pool, the
 * retrieval scores of a matrix with class labels, and the re-ranking of a
 * matrix by the collection's own context (diffusion).  The one place these
 * are computed: the store (index/), the commands and the benchmarks call
 * them. */
#ifndef GSC_RETRIEVAL_H
#define GSC_RETRIEVAL_H

#include <stddef.h>
#include <stdint.h>

#include "gsc-match.h"

#ifdef __cplusplus
extern "C" {
#endif

/* A progress report: done of total; a non-zero return cancels the work. */
typedef int (*gsc_progress_fn)(size_t done, size_t total, void *ctx);

/* Class labels: a text file of file<TAB>class lines after one header
 * line (the Kimia sets' labels.tsv); a regular file, lines of at most
 * 4095 bytes, at most 10,000,000 of them.  GSC_EFORMAT names the line. */
struct gsc_labels;
GSC_API int gsc_labels_load(const char *path, struct gsc_labels **out,
			    struct gsc_err *err);
GSC_API size_t gsc_labels_count(const struct gsc_labels *ls);
/* The class of a shape name: its own line, else its base name's (after
 * the last '/'); of two lines for one file the first.  NULL if none (and
 * for ls NULL). */
GSC_API const char *gsc_labels_find(const struct gsc_labels *ls, const char *name);
GSC_API void gsc_labels_free(struct gsc_labels *ls);

/* Whether a query with this matcher reranks in two stages: the anchor
 * matching of section 3.2 ranks its candidates, m reranks the best refine
 * of them (for the slow matchers, dp and hungarian, when refine is below
 * the number of candidates). */
GSC_API int gsc_match_cascades(const struct gsc_match_opts *m, size_t refine,
			       size_t candidates);

struct gsc_matrix_opts;

/* Who computes a batch of rows: NULL (the default) this process's
 * threads; a runner spreads them over other processes (the MPI layer of
 * index/gsc-dist.h).  Its two functions have the contracts of
 * gsc_matrix_rows and gsc_knn (they are called with o->runner the runner
 * itself and compute through those with a copy whose runner is NULL), so
 * a row is computed by the same code wherever it runs and the result is
 * the same to the byte. */
struct gsc_runner {
	int (*rows)(void *self, struct gsc_desc *const *d, size_t n, const size_t *rows,
		    size_t nrows, const struct gsc_matrix_opts *o, double *out,
		    struct gsc_err *err);
	int (*knn)(void *self, struct gsc_desc *const *d, size_t n, const size_t *rows,
		   size_t nrows, const struct gsc_matrix_opts *o, size_t k, int64_t *nbr,
		   double *cost, struct gsc_err *err);
	void *self;
};

struct gsc_matrix_opts {
	struct gsc_match_opts match; /* the cost of a pair */
	size_t jobs;                 /* threads; 0 = all cores */
	/* The prefiltered pipeline: if cand is not NULL, row i is computed
	 * for its candidate columns cand[i * kc + c] only (-1 entries and i
	 * itself skipped) and every other entry is INFINITY; with a cascade
	 * (gsc_match_cascades(&match, refine, kc)) the anchor matching ranks
	 * them first and match reranks the best refine, the rest INFINITY. */
	const int64_t *cand;
	size_t kc, refine;
	gsc_progress_fn progress;    /* called once a row, serialised */
	void *ctx;
	char *const *names;          /* the rows' names for messages, or NULL */
	const struct gsc_runner *runner; /* NULL: this process's threads */
};
GSC_API void gsc_matrix_opts_init(struct gsc_matrix_opts *o);

/* D[i * n + j] = cost of matching d[i] onto d[j] (0 on the diagonal).
 * With a symmetric matcher (dp, hungarian) and no candidates, each pair is
 * matched once, i < j, and D is symmetric: D[j][i] is then the cost of
 * d[i] onto d[j], which differs from that of d[j] onto d[i] by float
 * rounding only.  GSC_EINTR if progress cancelled; a failing match gives
 * its code and a message naming the row (o->names, or its index).  D has
 * n * n entries. */
GSC_API int gsc_matrix(struct gsc_desc *const *d, size_t n,
		       const struct gsc_matrix_opts *o, double *D,
		       struct gsc_err *err);

/* Rows rows[0..nrows) (NULL: 0..nrows-1) of the matrix gsc_matrix
 * computes, row r into out[r * n ..] (nrows * n entries; with o->cand,
 * row r's candidates are o->cand[r * kc ..]).  With a symmetric matcher
 * and no candidates only the upper triangle is computed: the entries
 * before the diagonal are left as they are (gsc_matrix mirrors them).
 * How a batch job splits the matrix between processes. */
GSC_API int gsc_matrix_rows(struct gsc_desc *const *d, size_t n, const size_t *rows,
			    size_t nrows, const struct gsc_matrix_opts *o, double *out,
			    struct gsc_err *err);

/* The k nearest shapes of each of rows[0..nrows) by cost (itself
 * excluded), as gsc_matrix would rank row rows[r] (with o->cand, row r's
 * candidates are o->cand[r * kc ..]): nbr[r * k + m] their indices and
 * cost[r * k + m] their costs, ascending, -1 and INFINITY past the last.
 * Memory: one row of n doubles a thread. */
GSC_API int gsc_knn(struct gsc_desc *const *d, size_t n, const size_t *rows,
		    size_t nrows, const struct gsc_matrix_opts *o, size_t k,
		    int64_t *nbr, double *cost, struct gsc_err *err);

/* Retrieval scores of a matrix (smaller = more similar; a non-finite
 * entry never counts as a hit) with class labels (NULL labels count as a
 * class of their own): counts[r] = queries whose (r+1)-th nearest other
 * shape has their class (r < ranks, at most 64), their sum, the bull's eye
 * (same-class shapes among the 2 x class-size nearest, self included, over
 * the possible), top-1 accuracy and the mean average precision over the
 * queries that have another shape of their class.  Ties rank by index. */
struct gsc_eval {
	size_t ranks, counts[64], sum, queries;
	double bullseye, top1, map;
};
GSC_API int gsc_eval_matrix(const double *D, size_t n, char *const *label,
			    size_t ranks, struct gsc_eval *out);
/* The same over the queries rows[0..nrows) only (each against all n). */
GSC_API int gsc_eval_rows(const double *D, size_t n, char *const *label,
			  size_t ranks, const size_t *rows, size_t nrows,
			  struct gsc_eval *out);

/* Re-ranking by diffusion (diffusion.c): a self-tuning Gaussian kernel,
 * the k-nearest-neighbour random walk P_K, then Q <- P_K Q P_K^T (+ I). */
#define GSC_DIFFUSION_MAX_K 1000
struct gsc_diffusion_opts {
	size_t k;          /* neighbours a shape keeps in the graph, itself
			    * included */
	size_t k_scale;    /* neighbours whose mean cost is its kernel width */
	size_t iterations; /* diffusion steps */
	int identity;      /* tensor product graph diffusion (Q from I, + I
			    * each step); 0: Q from P_K, no + I */
	double alpha;      /* query-time diffusion: the walk's continuation */
	size_t query_steps; /* query-time diffusion steps */
};
GSC_API void gsc_diffusion_opts_init(struct gsc_diffusion_opts *o);
GSC_API int gsc_diffusion_opts_check(const struct gsc_diffusion_opts *o,
				     struct gsc_err *err);

/* The re-ranked dissimilarity R (n x n, symmetric, 0 on the diagonal,
 * smaller = more similar) of the cost matrix D (non-finite entries: no
 * edge).  R may not be D.  O(n^2 k) a step, 3 n^2 doubles of scratch. */
GSC_API int gsc_diffuse(const double *D, size_t n,
			const struct gsc_diffusion_opts *o, double *R,
			struct gsc_err *err);

/* A neighbour graph: for each of n shapes its k nearest others by cost
 * (nbr[i * k + m] an index in 0..n-1 or -1 past the last, cost ascending),
 * as gsc_knn gives it.  Borrowed by the calls below. */
struct gsc_graph {
	size_t n, k;
	const int64_t *nbr;
	const double *cost;
};

/* Query-time diffusion (Iscen et al., CVPR 2017; Zhou et al., NIPS 2003):
 * a query that is not in the graph, with its own nearest hits hit[0..nh)
 * (indices into the graph) at costs hcost, is diffused over the graph,
 * symmetrised and normalised (S = D^-1/2 W D^-1/2 of the kernel of
 * gsc_diffuse, the same k and width), by f <- alpha S f + (1 - alpha) y
 * from the query's kernel affinities y, o->query_steps times.  score[j]
 * (n entries) is the diffused affinity of shape j, larger = more similar,
 * 0 where the walk never reaches.  exclude (or -1): a node taken out of
 * the graph, for scoring a stored shape as if it were a new query. */
GSC_API int gsc_diffuse_query(const struct gsc_graph *g, const int64_t *hit,
			      const double *hcost, size_t nh, int64_t exclude,
			      const struct gsc_diffusion_opts *o, double *score,
			      struct gsc_err *err);

/* Every shape of a cost matrix as a query-time diffusion would rank it,
 * were it a new query (gsc_diffuse_query over the graph of the others'
 * k - 1 nearest, seeded by its own row): R[i * n + j] = a dissimilarity
 * (smaller = more similar; 0 on the diagonal; not symmetric).  How a
 * query's re-ranking is scored. */
GSC_API int gsc_diffuse_rows(const double *D, size_t n,
			     const struct gsc_diffusion_opts *o, double *R,
			     struct gsc_err *err);

#ifdef __cplusplus
}
#endif
#endif
