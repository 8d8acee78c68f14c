/* gsc-query.h: retrieval over a gsc store: prefiltered and exact queries,
 * the all-pairs dissimilarity matrix (section 4, Fig. 5) and the Kimia
 * retrieval scores. */
#ifndef GSC_QUERY_H
#define GSC_QUERY_H

#include "gsc-index.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The ranges of a query's counts (top, and candidates and refine), for
 * every caller that takes them from a user: the library sizes its
 * buffers by them and leaves the bound to the caller. */
#define GSC_QUERY_MAX_TOP ((size_t)100000)
#define GSC_QUERY_MAX_CANDIDATES ((size_t)1000000)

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
	/* Re-ranking by query-time diffusion over the stored neighbour graph
	 * (gsc_diffuse_query): GSC_RERANK_AUTO (the default) when the graph
	 * is fresh and was computed with these options, _DIFFUSION always
	 * (GSC_ESTALE without such a graph), _NONE never. */
	int rerank;
	struct gsc_diffusion_opts diffusion;
	/* The batch jobs (gsc_index_graph_update, gsc_matrix_prefiltered):
	 * who computes their rows (gsc-retrieval.h); NULL: this process's
	 * threads.  A single query ignores it. */
	const struct gsc_runner *runner;
};
enum { GSC_RERANK_NONE = 0, GSC_RERANK_DIFFUSION = 1, GSC_RERANK_AUTO = 2 };
GSC_API void gsc_query_opts_init(struct gsc_query_opts *o);

struct gsc_query_hit {
	int64_t id;
	double cost;    /* full correspondence cost, query to hit */
	float prefilter; /* pooled-descriptor distance (0 with exact) */
	double score;   /* the re-ranked score (larger = more similar), NAN
			 * when the results were not re-ranked */
};

/* The o->top best shapes for the query descriptor q (computed with the
 * store's parameters; checked), best first, into hits (room for o->top);
 * *n_hits may be less if the store is small.  Names and labels: with
 * gsc_index_get_id.  The prefilter is built or refreshed as needed. */
GSC_API int gsc_query_run(struct gsc_index *ix, const struct gsc_desc *q,
			  const struct gsc_query_opts *o,
			  struct gsc_query_hit *hits, size_t *n_hits);

/* A whole query, as gsc-query, gsc-serve and the Python module make it:
 * the query is the contour qc (its descriptor computed with the store's
 * parameters) or, if qc is NULL, the stored shape named name (left out of
 * its own results); the o->top best hits with their shapes (the parts get
 * asks for, GSC_GET_*).  All in one read snapshot: the caller's if one is
 * open (gsc_index_read_begin, for a batch), else one of its own.  On
 * failure the message is gsc_index_errmsg's, naming qname (the query as
 * the caller calls it) where the query itself is at fault, and
 * r->bad_query says so (a shape too small for the descriptor, a name not
 * stored) as against a failing store.  r is freed by
 * gsc_query_result_free, also after a failure. */
struct gsc_query_result {
	struct gsc_query_hit *hits;      /* n of them, best first */
	struct gsc_index_shape **shapes; /* the hits' shapes */
	size_t n;
	struct gsc_desc *desc;           /* the query's descriptor */
	struct gsc_index_shape *self;    /* the stored query (by name), or NULL */
	int bad_query;
	size_t *store;                   /* gsc_query_shards: the store of each
					  * hit (its index in ix); else NULL */
};
GSC_API int gsc_query_shape(struct gsc_index *ix, const struct gsc_contour *qc,
			    const char *name, const char *qname,
			    const struct gsc_query_opts *o, unsigned get,
			    struct gsc_query_result *r);
/* The same for a descriptor computed already (with these parameters: a
 * stored shape's of another store, for shards); r->desc stays NULL. */
GSC_API int gsc_query_shape_desc(struct gsc_index *ix, const struct gsc_desc *qd,
				 const char *qname, const struct gsc_query_opts *o,
				 unsigned get, struct gsc_query_result *r);
GSC_API void gsc_query_result_free(struct gsc_query_result *r);

/* gsc_query_shape over the n stores ix[0..n) of one collection split in
 * shards (the same descriptor parameters, checked): gsc_query_collection
 * with every shard local.  A failure's message is gsc_index_errmsg(ix[0]).
 * n = 1 is gsc_query_shape. */
GSC_API int gsc_query_shards(struct gsc_index *const *ix, size_t n,
			     const struct gsc_contour *qc, const char *name,
			     const char *qname, const struct gsc_query_opts *o,
			     unsigned get, struct gsc_query_result *r);

/* A shard that another process holds (gsc-dist.h carries the bytes under
 * MPI): a query sends it a request with send and reads the answer with
 * recv (*msg malloc'ed, freed by the caller); the bytes are those of
 * gsc_shard_server_answer on the other side, which must run the same
 * build (structs go as bytes).  A non-zero return of either is a broken
 * link (err says why): the query fails. */
struct gsc_shard_link {
	int (*send)(void *ctx, const void *msg, size_t len, struct gsc_err *err);
	int (*recv)(void *ctx, void **msg, size_t *len, struct gsc_err *err);
	void *ctx;
};
/* One shard of a collection: a store open here (ix), or a link. */
struct gsc_shard {
	struct gsc_index *ix;
	const struct gsc_shard_link *link;
	const char *what; /* how messages call it (its path) */
};

/* gsc_query_shape over the n shards s[0..n) of one collection, as if it
 * were one store: a stored name is looked up in the shards in turn and
 * its descriptor queries all of them (it is left out of the results); the
 * pipeline runs across the shards, stage by stage, each shard doing its
 * part on its own shapes (every linked shard is sent its request before
 * the local ones run, so they work at the same time):
 *   - the K = o->candidates nearest by the pooled descriptor: each shard's
 *     nearest K, merged;
 *   - the cascade (fast matching of the K, then o->match on the best
 *     o->refine) or o->match on the K, each match bounded by its shard's
 *     k-th best so far, merged by cost;
 *   - with o->exact, every shape of every shard.
 * Equal distances and costs are ordered by name, so the answer is the
 * unsharded store's (names, costs, order) whenever the prefilter's search
 * is exact: always with o->exact, and when every store is small enough to
 * be scanned (fewer than 2,000 shapes), up to exact ties of pooled
 * distance at the K-th candidate (a scan orders those by id); over a
 * kd-forest (FLANN is approximate) each shard's forest finds its own
 * nearest.  Re-ranking with n > 1 uses the graph across the shards
 * (gsc_index_graph_collection) when every shard holds its part of it at
 * its current generation, in this order: AUTO then re-ranks, and without
 * it gives the plain order; DIFFUSION without it fails (GSC_ESTALE).
 * r->store names each hit's shard (an index into s; NULL for n = 1).
 * Messages go to err, naming the shard at fault. */
GSC_API int gsc_query_collection(const struct gsc_shard *s, size_t n,
				 const struct gsc_contour *qc, const char *name,
				 const char *qname, const struct gsc_query_opts *o,
				 unsigned get, struct gsc_query_result *r,
				 struct gsc_err *err);

/* The other side of a link: answers the requests of sharded queries
 * against the store ix (borrowed, open for reading), one at a time; with
 * ix NULL (it could not be opened) every answer is a failure that says
 * failure.
 * *ans (malloc'ed) is to be sent back; a failure of the request itself
 * goes in the answer, so the return is non-zero only when no answer could
 * be made (out of memory). */
struct gsc_shard_server;
GSC_API struct gsc_shard_server *gsc_shard_server_new(struct gsc_index *ix,
						      const char *failure);
GSC_API int gsc_shard_server_answer(struct gsc_shard_server *s, const void *msg,
				    size_t len, void **ans, size_t *alen);
GSC_API void gsc_shard_server_free(struct gsc_shard_server *s);

/* The neighbour graph (graph.c): for every stored shape its k nearest
 * stored shapes by the full cost, through the pipeline of a query with o
 * (prefilter, cascade), k = o->diffusion.k - 1; kept in the store (table
 * graph, store.c) with the options it was computed with.  An update
 * computes the rows of new and changed shapes and of every shape whose
 * list held a removed or changed one, and offers each new shape to the
 * lists of its own nearest (the insertion is exact for them, the rest of
 * the graph is as it was: full recomputes every row).  Options that differ
 * from the stored graph's, or a rebuild, make it compute every row.  The
 * computed rows are committed in batches as they are done (not yet
 * complete: queries do not use them): an update that fails or is
 * interrupted (GSC_EINTR) keeps them, and the next update of the same
 * store and options takes up from them, with the same result. */
struct gsc_graph_stats {
	size_t rows;      /* rows in the graph afterwards */
	size_t computed;  /* rows computed (a query each) */
	size_t offered;   /* lists a new shape was offered to */
	size_t removed;   /* rows of removed shapes dropped */
	size_t resumed;   /* rows an interrupted update had committed, taken
			   * as they were (not computed again) */
};
GSC_API int gsc_index_graph_update(struct gsc_index *ix,
				   const struct gsc_query_opts *o, size_t jobs,
				   int full, gsc_progress_fn progress, void *ctx,
				   struct gsc_graph_stats *st);
/* The neighbour graph of a collection split in the n shards ix[0..n)
 * (each open for writing; shards of one collection: the descriptor
 * parameters are checked): every stored shape's k nearest over the whole
 * collection, as gsc_query_collection finds them, on jobs threads (0:
 * every core; each opens every shard for reading).  Each shard keeps the
 * rows of its own shapes, whose entries name the shard of each neighbour,
 * with a text naming the collection (graph.c), so that a query over the
 * same shards in the same order re-ranks with it; a query of one shard
 * alone does not, and a change to any shard (an add, a remove, an update
 * of its own graph) takes it out of use until it is computed again.
 * Every row is computed (no incremental update) and the shards are
 * written only once all rows are: a failure or an interruption
 * (progress returning non-zero, GSC_EINTR) leaves every shard's graph as
 * it was; a shard changed meanwhile fails with GSC_ESTALE.  Messages go
 * to ix[0]. */
GSC_API int gsc_index_graph_collection(struct gsc_index *const *ix, size_t n,
				       const struct gsc_query_opts *o, size_t jobs,
				       gsc_progress_fn progress, void *ctx,
				       struct gsc_graph_stats *st);

/* The pieces of gsc_index_graph_collection, for a job whose shards are
 * held by several processes (gsc-dist.h), each running them on its own:
 * part_begin reads a shard's shapes (*a, for gsc_index_all_free), its
 * generation and its stamp (generation, shape count and a hash of its ids
 * and content hashes; 64 bytes are enough); part_row computes row i of
 * shard my's shapes a over the shards s[0..n) (k = o->diffusion.k - 1
 * refs and costs); part_write writes shard my's rows (a->n x k) with the
 * text made of every shard's stamp in a transaction it leaves open, for
 * the caller to commit (gsc_index_commit) once every shard is written, or
 * roll back; GSC_ESTALE (nothing open) if the shard is no longer at
 * generation gen. */
struct gsc_index_all;
GSC_API int gsc_index_graph_part_begin(struct gsc_index *ix, char *stamp, size_t cap,
				       int64_t *gen, struct gsc_index_all **a);
GSC_API int gsc_index_graph_part_row(const struct gsc_shard *s, size_t n, size_t my,
				     const struct gsc_index_all *a, size_t i,
				     const struct gsc_query_opts *o, int64_t *ref, double *cost,
				     struct gsc_err *err);
GSC_API int gsc_index_graph_part_write(struct gsc_index *ix, size_t n, size_t my,
				       const struct gsc_index_all *a,
				       const struct gsc_query_opts *o, const int64_t *ref,
				       const double *cost, int64_t gen, const char *const *stamps);

/* Whether the store has a graph, fresh (made at the store's current
 * generation) and of options o (then *usable = 1); *rows its rows. */
GSC_API int gsc_index_graph_state(struct gsc_index *ix,
				  const struct gsc_query_opts *o, int *present,
				  int *usable, size_t *rows);

/* Brings the FLANN prefilter beside the store up to date (rebuilding a
 * missing, stale or damaged one); *rebuilt says whether it had to. */
GSC_API int gsc_index_prefilter_sync(struct gsc_index *ix, int *rebuilt);

/* Splits the store ix into n stores (2 to GSC_SHARDS_MAX), the shards
 * gsc_index_shard_path(dir, i, n), each holding the shapes whose
 * gsc_index_shard_of(name, n) is i: the rows copied as stored (contour,
 * descriptor and pooled BLOBs, path, label, hash, time; new ids), under
 * the same descriptor parameters, all from one snapshot of ix, which is
 * only read.  Each shard gets its prefilter (gsc_index_prefilter_sync)
 * and, if o->graph is not NULL, the shards get the neighbour graph across
 * them with those options (gsc_index_graph_collection), so that a query
 * over the shards re-ranks (a shard queried alone is then not).  Every shard
 * is written under a temporary name beside its file (SHARD.tmp-PID-*,
 * removed on failure and, if a kill left them, by the next split into
 * dir or writer of the shard) and linked into place once all are
 * complete, so an interrupted split leaves no file of a shard's name
 * (but for a kill during those N links: the shards linked, complete).  A
 * shard file that exists already, a folder that does not, or n out of
 * range is refused before anything is written (GSC_EINVAL, GSC_EIO,
 * GSC_ERANGE).  counts (n entries, may be NULL) gets the shapes of each
 * shard.  o->progress, if set, is called with the rows copied so far out
 * of the store's, every 256 rows and after each shard, and is given to
 * the graph updates (their rows of their shard); a non-zero return stops
 * the split (GSC_EINTR, nothing left). */
struct gsc_shard_opts {
	const struct gsc_query_opts *graph; /* options of each shard's graph; NULL: none */
	size_t jobs;                        /* threads of the graph; 0: every core */
	gsc_progress_fn progress;
	void *ctx;
};
GSC_API int gsc_index_shard_split(struct gsc_index *ix, const char *dir, unsigned n,
				  const struct gsc_shard_opts *o, size_t *counts);

/* Every stored shape in memory, for all-pairs work.  Free with
 * gsc_index_all_free. */
struct gsc_index_all {
	size_t n;
	int64_t *id;
	char **name, **label;   /* label[i] may be NULL */
	struct gsc_desc **desc;
	float *pooled;          /* n x pooled_dim */
	size_t pooled_dim;
	uint8_t *hash;          /* n x 16: each shape's content hash */
};
/* Every stored shape, in name order (that of gsc_index_foreach and of
 * gsc-index list). */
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
