/* index-priv.h: what the files of index/ share: the handle, error
 * translation, the BLOB codecs and the prefilter. */
#ifndef GSC_INDEX_PRIV_H
#define GSC_INDEX_PRIV_H

#include <sqlite3.h>

#include "gsc-query.h"

struct ix_prefilter;

/* The neighbour graph as a query uses it (graph.c): rows in id order, the
 * neighbours as positions among them. */
/* A collection graph's entry: shard << GRAPH_SHARD_SHIFT | id (graph.c). */
#define GRAPH_SHARD_SHIFT 48
#define GRAPH_MAX_K GSC_DIFFUSION_MAX_K

/* The neighbours a graph row keeps for options o: k of the diffusion less
 * the shape itself. */
static inline size_t
ix_graph_k(const struct gsc_query_opts *o)
{
	return o->diffusion.k > 1 ? o->diffusion.k - 1 : 1;
}

struct ix_graph {
	int64_t gen;
	size_t n, k;
	int64_t *id;    /* n, ascending */
	int64_t *nbr;   /* n x k positions, -1 past the last */
	double *cost;   /* n x k */
};

struct gsc_index {
	sqlite3 *db;
	char *path;
	unsigned flags;
	int in_tx;
	int in_read;            /* a read snapshot is open */
	int dirty;              /* shapes changed in the open transaction */
	sqlite3_stmt *put_stmt; /* the upsert of gsc_index_put, kept */
	struct gsc_desc_opts params;
	size_t pooled_dim;
	int schema;             /* PRAGMA user_version: how pooled BLOBs are
				 * written (blob.c) */
	char msg[512];
	/* The prefilter, loaded on the first query: ids and pooled vectors of
	 * every shape at generation pf_gen. */
	struct ix_prefilter *pf;
	struct ix_graph *graph; /* loaded by the first re-ranked query */
	struct ix_graph *cgraph; /* the graph of the collection this store is
				  * the first shard of, as a query over the
				  * shards loaded it last, and its text */
	char *cgraph_key;
};

/* What a message about a damaged row tells the user to do. */
#define IX_REMEDY_DESC "gsc-index rebuild recomputes the descriptors"
#define IX_REMEDY_CONTOUR "remove the shape (gsc-index remove) and add its file again"

/* In the open write transaction: the store's schema version (PRAGMA
 * user_version; 1 and 2 differ in how pooled BLOBs are written). */
int ix_schema_set(struct gsc_index *ix, int version);

/* Sets ix->msg and returns rc. */
int ix_fail(struct gsc_index *ix, int rc, const char *fmt, ...)
#ifdef __GNUC__
	__attribute__((format(printf, 3, 4)))
#endif
	;
/* Translates an SQLite failure (src = the sqlite3 result code) into a GSC
 * code with a message "PATH: what: sqlite's message". */
int ix_sqlite(struct gsc_index *ix, int src, const char *what);

/* Rolls back the open transaction, keeping ix->msg: the message of the
 * failure that made the caller roll back. */
void ix_rollback(struct gsc_index *ix);

/* Removes the temporaries (store, prefilter, stamp) that killed processes
 * left beside the store; best effort. */
void ix_remove_orphans(struct gsc_index *ix);
/* The same for the store at path, which need not exist yet (shard.c). */
void ix_remove_orphans_path(const char *path);

/* Reads and writes one meta value (index of the schema in store.c);
 * ix_meta_get gives GSC_ENOTFOUND, with no message, for an absent key. */
int ix_meta_get(struct gsc_index *ix, const char *key, char *buf, size_t cap);
int ix_meta_set(struct gsc_index *ix, const char *key, const char *value);

/* Reads meta.generation. */
int ix_generation(struct gsc_index *ix, int64_t *gen);

/* BLOB codecs (blob.c).  Sizes in bytes; encoders write exactly that many;
 * decoders check every length and field and return GSC_EFORMAT on damage. */
size_t blob_desc_size(const struct gsc_desc *d);
void blob_desc_encode(const struct gsc_desc *d, unsigned char *out);
int blob_desc_decode(const void *b, size_t len, struct gsc_desc **out,
		     struct gsc_err *err);
size_t blob_contour_size(const struct gsc_contour *c);
void blob_contour_encode(const struct gsc_contour *c, unsigned char *out);
int blob_contour_decode(const void *b, size_t len, struct gsc_contour **out,
			struct gsc_err *err);
/* The layouts a store writes: the compact ones (descriptor version 3,
 * contour version 2) where they say the shape exactly, else the float
 * ones above.  *out malloc'ed, *len its bytes; GSC_ENOMEM. */
int blob_desc_pack(const struct gsc_desc *d, unsigned char **out, size_t *len);
int blob_contour_pack(const struct gsc_contour *c, unsigned char **out, size_t *len);
/* The pooled BLOB of n values as a store of schema version schema writes
 * it (blob.c), its length, and its decoding (either width, by length). */
size_t blob_pooled_bytes(int schema, size_t n);
void blob_pooled_encode(const float *v, size_t n, int schema, unsigned char *out);
int blob_pooled_decode(const void *b, size_t len, float *v, size_t n);
/* f as a schema-2 pooled BLOB keeps it. */
float blob_pooled_round(float f);

/* One shape row, encoded: what a worker thread prepares (ix_row_encode
 * touches no handle, so runs on any thread) and the writer inserts
 * (ix_row_put, in the caller's transaction or one of its own). */
struct ix_row {
	unsigned char *contour, *desc;
	float *pooled; /* np values, encoded by ix_row_put for its store */
	size_t nc, nd, np;
};
int ix_row_encode(const struct gsc_desc_opts *params, const struct gsc_contour *c,
		  const struct gsc_desc *d, struct ix_row *r, struct gsc_err *err);
void ix_row_free(struct ix_row *r);
int ix_row_put(struct gsc_index *ix, const char *name, const char *path,
	       const char *label, const uint8_t hash[16], const struct ix_row *r);

/* The graph for a query with o: *g is NULL when the store has none that
 * is fresh and of these options (graph.c); owned by ix. */
int ix_graph_get(struct gsc_index *ix, const struct gsc_query_opts *o, struct ix_graph **g);
/* The graph table's rows in id order, as stored (entries are ids, or refs
 * of a collection's graph): *n of them (at most rows, the table's count),
 * id (n), nbr and cost (n x k, padded with -1 and INFINITY), malloc'ed. */
int ix_graph_rows(struct gsc_index *ix, size_t k, size_t rows, size_t *n, int64_t **id,
		  int64_t **nbr, double **cost);
/* Position of id among g's rows (ascending ids), or -1. */
int64_t ix_graph_pos(const struct ix_graph *g, int64_t id);
/* Decodes a graph row of up to k pairs into ids and costs (padded with -1,
 * INFINITY); -1 if the BLOB is damaged. */
int ix_graph_decode(const unsigned char *b, size_t len, size_t k, int64_t *id, double *cost);
/* The parameters text of shard of of n's part of a collection graph. */
void ix_graph_params_of(const struct gsc_query_opts *o, size_t n, size_t of, char *buf,
			size_t cap);
void ix_graph_free(struct ix_graph *g);

/* The prefilter (prefilter.c). */
void ix_prefilter_free(struct ix_prefilter *pf);
/* k nearest stored shapes to the pooled vector q: ids and squared
 * distances, nearest first; *nk = min(k, shapes). */
int ix_prefilter_query(struct gsc_index *ix, const float *q, size_t k,
		       int64_t *ids, float *dist, size_t *nk);
/* The same for nq pooled vectors, q[r] at q + rows[r] * stride (rows NULL:
 * r itself), searched on jobs threads (0: every core): the k ids of query
 * r at ids + r * k, nearest first, -1 past the last.  For the batch jobs
 * (the neighbour graph, the prefiltered matrix), whose candidate search
 * would otherwise run on one thread before their rows run on all. */
int ix_prefilter_query_many(struct gsc_index *ix, const float *q, size_t stride,
			    const size_t *rows, size_t nq, size_t k, size_t jobs, int64_t *ids);


/* One shard's part of a query over the shards of a collection (query.c,
 * the operations; wire.c, their bytes for a shard another process holds).
 * A request, and its answer: */
enum {
	IX_SH_BEGIN = 1, /* a read snapshot for the query -> params */
	IX_SH_FIND,      /* name, what -> shapes[0] (with its descriptor), or
			  * GSC_ENOTFOUND */
	IX_SH_QUERY,     /* q: the query's descriptor from now on */
	IX_SH_CANDS,     /* k, exclude -> cand: the k nearest by the pooled
			  * descriptor (less exclude), with names */
	IX_SH_COSTS,     /* match, k, ids -> cost (NAN: gone), each id bounded
			  * by the k-th best cost so far among them (k = 0:
			  * not) */
	IX_SH_EXACT,     /* match, k, exclude -> cand: the k best by cost of
			  * every stored shape */
	IX_SH_GET,       /* ids, what -> shapes */
	IX_SH_END,       /* the query is over */
	IX_SH_GRAPH,     /* k, what -> the graph's texts, the shard's generation
			  * and shapes, and with what its rows of k */
};
struct ix_cand {
	int64_t id;
	size_t shard;
	float pf;
	double cost;
	char *name;
};
struct ix_shard_req {
	int op;
	size_t k;
	int64_t exclude;
	unsigned what;
	struct gsc_match_opts match;
	const int64_t *ids;
	size_t nids;
	const struct gsc_desc *q;
	const char *name;
	void *own; /* decoded: what the pointers above point into */
};
struct ix_shard_ans {
	int rc;
	char msg[1024];
	struct gsc_desc_opts params;
	struct ix_cand *cand;
	size_t ncand;
	double *cost;
	size_t ncost;
	struct gsc_index_shape **shapes;
	size_t nshapes;
	/* GRAPH: meta graph, graph_generation, graph_collection ("" when
	 * absent), meta generation and the shapes; rows: gid (grows, by id),
	 * gref and gcost (grows x gk). */
	char *gtext[3];
	int64_t gen;
	size_t count, grows, gk;
	int64_t *gid, *gref;
	double *gcost;
};
/* A shard as its holder serves it: the store and the current query. */
struct ix_shard_srv {
	struct gsc_index *ix;
	struct gsc_desc *q; /* owned by the srv when own_q */
	int own_q, began;
	sqlite3_stmt *byid, *byname;
	struct gsc_match_ws *ws;
};
void ix_shard_srv_init(struct ix_shard_srv *s, struct gsc_index *ix);
void ix_shard_srv_done(struct ix_shard_srv *s);
/* Carries out q on s into a (cleared first; a->rc and a->msg say how it
 * went); q->q of QUERY is borrowed (s->own_q set after by a caller that
 * hands it over). */
void ix_shard_do(struct ix_shard_srv *s, const struct ix_shard_req *q, struct ix_shard_ans *a);
void ix_shard_ans_clear(struct ix_shard_ans *a);
void ix_shard_req_clear(struct ix_shard_req *q);
/* gsc_query_collection, with the descriptor qd (or qcon, or the stored
 * name's), and the shape exclude of shard ex_shard left out besides (0:
 * none); get < 0: the hits only, no shapes. */
int ix_query_collection(const struct gsc_shard *s, size_t n, const struct gsc_contour *qcon,
			const struct gsc_desc *qd, const char *name, const char *qname,
			const struct gsc_query_opts *o, size_t ex_shard, int64_t exclude, int get,
			struct gsc_query_result *r, struct gsc_err *err);
/* The bytes of requests and answers (wire.c); decoders check every
 * length and return GSC_EFORMAT (with a message in err) on damage. */
int ix_shard_req_encode(const struct ix_shard_req *q, unsigned char **out, size_t *len);
int ix_shard_req_decode(const void *b, size_t len, struct ix_shard_req *q, struct gsc_err *err);
int ix_shard_ans_encode(const struct ix_shard_ans *a, int op, unsigned char **out, size_t *len);
int ix_shard_ans_decode(const void *b, size_t len, int op, struct ix_shard_ans *a,
			struct gsc_err *err);

#endif
