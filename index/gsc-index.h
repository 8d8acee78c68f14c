/* gsc-index.h: the shape store of gsc.  Every shape's contour, descriptors
 * and pooled descriptor live in one SQLite database; a FLANN index over the
 * pooled descriptors, saved beside it, prefilters queries; the full
 * correspondence cost of core reranks the candidates.  The only module that
 * knows SQLite or FLANN. */
#ifndef GSC_INDEX_H
#define GSC_INDEX_H

#include <stddef.h>
#include <stdint.h>

#include "gsc.h"

#ifdef __cplusplus
extern "C" {
#endif

struct gsc_index;

enum gsc_index_flags {
	GSC_INDEX_CREATE = 1,   /* create the database if it does not exist */
	GSC_INDEX_READONLY = 2, /* never write (queries, exports) */
};

/* Opens (or with GSC_INDEX_CREATE creates) the store at path.  params: the
 * descriptor parameters of a new store (NULL: the defaults); for an existing
 * store, if not NULL, they must equal the stored ones (GSC_EPARAM, with the
 * differences in the message).  A file that is not a gsc store, a damaged
 * one or one of a newer schema gives GSC_ESCHEMA or GSC_EDB and is left
 * untouched (no sidecar files either).  A new store appears whole, also
 * when several processes create it at once.  Without GSC_INDEX_READONLY
 * the store must pass SQLite's integrity check (GSC_ESCHEMA otherwise:
 * nothing is written to a damaged store).  A read-only store, or one in a
 * folder this process cannot write, opens with GSC_INDEX_READONLY.  On
 * failure *out is NULL and err says why.  Close with gsc_index_close. */
GSC_API int gsc_index_open(const char *path, unsigned flags,
			   const struct gsc_desc_opts *params,
			   struct gsc_index **out, struct gsc_err *err);
GSC_API void gsc_index_close(struct gsc_index *ix);

/* The detailed message of the last failing call on ix, owned by ix and
 * valid until its next call. */
GSC_API const char *gsc_index_errmsg(const struct gsc_index *ix);

/* The store's descriptor parameters. */
GSC_API void gsc_index_params(const struct gsc_index *ix,
			      struct gsc_desc_opts *out);

/* Transactions: writes between begin and commit land together or not at
 * all.  A call outside a transaction runs in one of its own.  begin waits
 * for another writer (up to two minutes) and fails with GSC_ESTALE if the
 * store's parameters changed since it was opened (another process rebuilt
 * it). */
GSC_API int gsc_index_begin(struct gsc_index *ix);
GSC_API int gsc_index_commit(struct gsc_index *ix);
GSC_API int gsc_index_rollback(struct gsc_index *ix);

/* A read snapshot: every read until gsc_index_read_end sees the store as it
 * was at gsc_index_read_begin, and gsc_index_params gives the parameters of
 * that moment, so that a query computes its descriptor with the parameters
 * of the descriptors it is matched against, whatever a concurrent rebuild
 * commits.  Not inside a transaction. */
GSC_API int gsc_index_read_begin(struct gsc_index *ix);
GSC_API int gsc_index_read_end(struct gsc_index *ix);

enum gsc_index_state {
	GSC_INDEX_ABSENT = 0,  /* no shape of that name */
	GSC_INDEX_SAME = 1,    /* stored with the same content hash */
	GSC_INDEX_CHANGED = 2, /* stored with another content hash */
};

/* Content hash of a file (XXH3-128 of its bytes). */
GSC_API int gsc_index_hash_file(const char *path, uint8_t hash[16],
				struct gsc_err *err);

/* Reads every stored pooled descriptor and checks it as the prefilter
 * will: GSC_EFORMAT naming the first damaged shape and the remedy.  A
 * command that adds to a store calls it before writing, so that a store it
 * could not index afterwards is refused with nothing written.  Costs one
 * read of the store. */
GSC_API int gsc_index_check(struct gsc_index *ix);

/* Whether name is stored, and with which content. */
GSC_API int gsc_index_lookup(struct gsc_index *ix, const char *name,
			     const uint8_t hash[16], enum gsc_index_state *state);

/* Stores (or replaces) a shape: its traced contour c (kept, for rebuilds and
 * pictures) and descriptor d, computed with the store's parameters (d is
 * checked against them); the pooled descriptor is computed here.  label
 * may be NULL. */
GSC_API int gsc_index_put(struct gsc_index *ix, const char *name,
			  const char *path, const char *label,
			  const uint8_t hash[16], const struct gsc_contour *c,
			  const struct gsc_desc *d);

/* Ingest: image files and folders into the store, as gsc-index build and
 * add do.  A plan walks the inputs (folders recursively, symbolic links
 * followed; image files by extension, any case: .png .gif .jpg .jpeg
 * .tif .tiff .bmp .webp .pgm .pbm .ppm .pnm),
 * names each file by its path under the folder given (a file given alone
 * by its base name), sorts the names and reads the labels; it touches no
 * store, so a refusal writes nothing. */
struct gsc_ingest;

struct gsc_ingest_opts {
	const char *labels;         /* file<TAB>class a line, a header first; or NULL */
	struct gsc_load_opts load;  /* how an image becomes a mask */
	size_t jobs;                /* worker threads; 0: one a core */
	/* Each input skipped (unreadable, a special file, a loop, an image
	 * that cannot be traced), a line without a newline; may be NULL.
	 * Called from the calling thread. */
	void (*warn)(const char *msg, void *ctx);
	/* After every committed batch; a non-zero return stops there
	 * (GSC_EINTR, what is committed stays).  May be NULL. */
	gsc_progress_fn progress;
	void *ctx;
	/* Only the files of one shard (gsc_index_shard_of(name, shards) ==
	 * shard), so that N machines each build their own part of a sharded
	 * store; shards 0: every file.  The others are dropped from the plan
	 * silently and counted (gsc_ingest_other). */
	unsigned shard, shards;
};

struct gsc_ingest_stats {
	size_t added, changed, same; /* rows written new, rewritten, left */
	size_t failed;               /* image files that could not be used */
	size_t skipped;              /* inputs the walk skipped */
	size_t other;                /* image files left to other shards */
	double seconds;              /* wall time of gsc_index_ingest, of which */
	double hash_seconds;         /* reading and hashing every file */
	double prefilter_seconds;    /* bringing the prefilter up to date */
};

/* Makes the plan.  Inputs that cannot be walked are reported through
 * o->warn and counted (gsc_ingest_skipped); two different files of one
 * name give GSC_EINVAL with both paths; a bad labels file GSC_EFORMAT or
 * GSC_EIO.  Free with gsc_ingest_free. */
GSC_API int gsc_ingest_plan(char *const *paths, size_t n,
			    const struct gsc_ingest_opts *o,
			    struct gsc_ingest **out, struct gsc_err *err);
GSC_API size_t gsc_ingest_count(const struct gsc_ingest *in);
GSC_API size_t gsc_ingest_skipped(const struct gsc_ingest *in);
/* Image files the plan left to other shards (gsc_ingest_opts.shards). */
GSC_API size_t gsc_ingest_other(const struct gsc_ingest *in);
GSC_API void gsc_ingest_free(struct gsc_ingest *in);

/* Runs the plan on ix: checks the store (gsc_index_check, nothing written
 * on failure), hashes every file, sets the labels of the unchanged ones,
 * and for the new and changed ones traces, describes (the store's
 * parameters), pools and encodes on o->jobs threads while one writer
 * inserts them in transactions of 64, then brings the prefilter up to
 * date.  A failure leaves every committed batch stored; rerunning the plan
 * resumes.  The neighbour graph is the caller's (gsc_index_graph_update).
 * st (may be NULL) is filled on success and failure alike. */
GSC_API int gsc_index_ingest(struct gsc_index *ix, struct gsc_ingest *in,
			     struct gsc_ingest_stats *st);

/* Sharding (shard.c): a store split by shape name into N stores.  The
 * shard of a name is XXH3-64 (seed 0) of its bytes, without the final NUL,
 * taken as an unsigned 64-bit integer, mod n: a function of the name only,
 * the same on every machine, so that gsc_index_shard_split, a build of one
 * shard (gsc_ingest_opts.shard) and a router agree.  n >= 1. */
#define GSC_SHARDS_MAX 1024
GSC_API unsigned gsc_index_shard_of(const char *name, unsigned n);

/* The file of shard i of n in the folder dir: DIR/shard-I-of-N.db (I from
 * 0).  0, or GSC_EINVAL when it does not fit in cap. */
GSC_API int gsc_index_shard_path(const char *dir, unsigned i, unsigned n, char *buf,
				 size_t cap);

/* Sets the label of a stored shape (NULL clears it). GSC_ENOTFOUND. */
GSC_API int gsc_index_set_label(struct gsc_index *ix, const char *name,
				const char *label);
/* Removes a shape. GSC_ENOTFOUND if there is none of that name. */
GSC_API int gsc_index_remove(struct gsc_index *ix, const char *name);

/* Recomputes every descriptor from the stored contours with params, which
 * become the store's parameters; all in one transaction. */
GSC_API int gsc_index_rebuild(struct gsc_index *ix,
			      const struct gsc_desc_opts *params,
			      gsc_progress_fn progress, void *ctx);

/* One stored shape, as read back.  Free with gsc_index_shape_free. */
struct gsc_index_shape {
	int64_t id;
	char *name, *path, *label; /* label may be NULL */
	uint8_t hash[16];
	struct gsc_contour *contour; /* NULL unless GSC_GET_CONTOUR */
	struct gsc_desc *desc;       /* NULL unless GSC_GET_DESC */
};
GSC_API void gsc_index_shape_free(struct gsc_index_shape *s);

enum gsc_index_get {
	GSC_GET_CONTOUR = 1,
	GSC_GET_DESC = 2,
};

/* Reads one shape by name (GSC_ENOTFOUND) or by id. */
GSC_API int gsc_index_get(struct gsc_index *ix, const char *name,
			  unsigned what, struct gsc_index_shape **out);
GSC_API int gsc_index_get_id(struct gsc_index *ix, int64_t id, unsigned what,
			     struct gsc_index_shape **out);

/* Calls cb for every stored shape in name order, with the parts asked for;
 * the shape is valid during the call only.  A non-zero return from cb stops
 * the walk and is returned. */
GSC_API int gsc_index_foreach(struct gsc_index *ix, unsigned what,
			      int (*cb)(const struct gsc_index_shape *s,
					void *ctx),
			      void *ctx);

struct gsc_index_info {
	size_t shapes, labelled, classes;
	int schema;              /* PRAGMA user_version */
	int64_t generation;      /* bumped by every change */
	int64_t db_bytes;        /* database file, WAL included */
	int64_t prefilter_bytes; /* FLANN index file (0: none, or a scan) */
	int64_t desc_bytes;      /* stored descriptor BLOBs */
	size_t points, dim, pooled_dim;
	char params[512];        /* gsc_desc_opts_format of the store */
};
GSC_API int gsc_index_info(struct gsc_index *ix, struct gsc_index_info *out);

#ifdef __cplusplus
}
#endif
#endif
