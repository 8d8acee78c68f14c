/* gsc-query.h: retrieval over a gsc store: prefiltered and exact queries,
 * the all-pairs dissimilarity matrix (section 4, Fig. 5) and the Kimia
 * retrieval scores. */
#ifndef GSC_QUERY_H
#define GSC_QUERY_H

#include "gsc-index.h"

#ifdef __cplusplus
extern "C" {
#endif

struct gsc_query_opts {
	size_t top;        /* results wanted (default 5) */
	size_t candidates; /* K: prefilter candidates reranked (default in
			    * gsc_query_opts_init, chosen by measurement) */
	size_t refine;     /* with a slow matcher (dp, hungarian): rank the K
			    * candidates with the anchor matching first and
			    * rerank only the best refine (0: no cascade) */
	int exact;         /* rerank every stored shape (no prefilter) */
	int64_t exclude;   /* id left out of the results (0: none) */
	struct gsc_match_opts match;
};
GSC_API void gsc_query_opts_init(struct gsc_query_opts *o);

struct gsc_query_hit {
	int64_t id;
	double cost;    /* full correspondence cost, query to hit */
	float prefilter; /* pooled-descriptor distance (0 with exact) */
};

/* The o->top best shapes for the query descriptor q (computed with the
 * store's parameters; checked), best first, into hits (room for o->top);
 * *n_hits may be less if the store is small.  Names and labels: with
 * gsc_index_get_id.  The prefilter is built or refreshed as needed. */
GSC_API int gsc_query_run(struct gsc_index *ix, const struct gsc_desc *q,
			  const struct gsc_query_opts *o,
			  struct gsc_query_hit *hits, size_t *n_hits);

/* Brings the FLANN prefilter beside the store up to date (rebuilding a
 * missing, stale or damaged one); *rebuilt says whether it had to. */
GSC_API int gsc_index_prefilter_sync(struct gsc_index *ix, int *rebuilt);

/* Every stored shape in memory, for all-pairs work.  Free with
 * gsc_index_all_free. */
struct gsc_index_all {
	size_t n;
	int64_t *id;
	char **name, **label;   /* label[i] may be NULL */
	struct gsc_desc **desc;
	float *pooled;          /* n x pooled_dim */
	size_t pooled_dim;
};
GSC_API int gsc_index_all_load(struct gsc_index *ix,
			       struct gsc_index_all **out);
GSC_API void gsc_index_all_free(struct gsc_index_all *a);

/* The prefiltered pipeline for every stored shape as the query: row i of
 * D holds the reranked costs of the K candidates of i and INFINITY for
 * the shapes the prefilter dropped. */
GSC_API int gsc_matrix_prefiltered(struct gsc_index *ix,
				   const struct gsc_index_all *a,
				   const struct gsc_query_opts *o, size_t jobs,
				   double *D, gsc_progress_fn progress,
				   void *ctx);

/* The exact all-pairs matrix of a loaded store is gsc_matrix(a->desc,
 * a->n, ...), and its scores gsc_eval_matrix (gsc-retrieval.h). */

#ifdef __cplusplus
}
#endif
#endif
