/* gsc-dist.h: the batch jobs of gsc-index (graph, matrix, eval) over the
 * ranks of an MPI job, `mpirun -n P gsc-index graph|matrix|eval`: rank 0
 * runs the command and hands out chunks of rows on request, every rank
 * (rank 0 too) computes them, rank 0 alone writes.  Each rank reads the
 * descriptors from its own open of the store (the same file, or an
 * identical copy at the same path: a fingerprint of the descriptors is
 * checked); only row indices go out and rows of costs, or k ids and costs,
 * come back.  Built with MPI when meson finds it (option mpi); without it
 * these calls keep a plain run working and refuse a job of several
 * processes. */
#ifndef GSC_DIST_H
#define GSC_DIST_H

#include <stddef.h>

#include "gsc.h"
#include "gsc-query.h"

#ifdef __cplusplus
extern "C" {
#endif

struct gsc_dist;

/* Whether this build has MPI. */
int gsc_dist_built(void);

/* Starts MPI if this process was started by an MPI launcher (its
 * environment has OMPI_COMM_WORLD_SIZE, PMIX_RANK or PMI_RANK), so a plain
 * run never initialises MPI: *out is then NULL.  On rank 0 a SIGTERM (what
 * mpirun sends when another rank fails) stops the job in progress with a
 * message.  End with gsc_dist_end. */
int gsc_dist_init(struct gsc_dist **out, struct gsc_err *err);
/* 0 and 1 for d NULL. */
int gsc_dist_rank(const struct gsc_dist *d);
int gsc_dist_size(const struct gsc_dist *d);

/* Rank 0: the runner (gsc-retrieval.h) that spreads a batch job's rows
 * over the ranks, for gsc_matrix_opts.runner and gsc_query_opts.runner;
 * NULL for d NULL.  Its threads a rank: gsc_matrix_opts.jobs, or with 0
 * the cores this rank may run on (shared by the ranks of a node when
 * they are not bound).  Owned by d. */
const struct gsc_runner *gsc_dist_runner(struct gsc_dist *d);

/* The other ranks: computes the rows rank 0 hands out, on jobs threads
 * (0 as above), over the descriptors of the store at db (read at once,
 * read-only, and closed; read again if a job's fingerprint differs),
 * until rank 0 ends the job (gsc_dist_end).  A failure of a rank's rows
 * or of its store goes to rank 0, which reports it. */
int gsc_dist_serve(struct gsc_dist *d, const char *db, size_t jobs, struct gsc_err *err);

/* gsc-query under mpirun -n P with P stores (--db), the shards of one
 * collection: rank r holds the r-th (only it opens that file, so each
 * may live on its own machine).  Rank 0 runs the queries
 * (gsc_query_collection) over its own store and a link to every other
 * rank; what crosses the network is a query's descriptor once a shard,
 * then at each stage the candidates' ids out and their names, distances
 * or costs back, and the hits' shapes.
 * The link to rank's shard (any rank but this one; NULL otherwise, or
 * out of memory), owned by d. */
const struct gsc_shard_link *gsc_dist_shard_link(struct gsc_dist *d, int rank);
/* The other ranks: answers rank 0's requests against the store at db
 * (opened read-only; if it cannot be, every answer says why) until rank 0
 * ends the job (gsc_dist_end). */
int gsc_dist_serve_shard(struct gsc_dist *d, const char *db, struct gsc_err *err);

/* gsc-index graph across the shards under mpirun -n P with P stores
 * (--db), one a rank: every rank calls it.  Rank r computes the rows of
 * the r-th store's shapes, each a query over all the shards (to the other
 * ranks through their links), and answers the other ranks' requests for
 * its own shard while it waits; once every rank's rows are done, each
 * writes its own store (gsc_index_graph_part_write).  A failure anywhere
 * (a store that does not open, a row) fails every rank before anything is
 * written, with the message of the first rank that failed; *rows: the
 * rows of all ranks.  progress gets this rank's rows. */
int gsc_dist_graph_shards(struct gsc_dist *d, const char *const *db, size_t n,
			  const struct gsc_query_opts *o, gsc_progress_fn progress, void *ctx,
			  size_t *rows, struct gsc_err *err);

/* Ends the job and frees d: rank 0 releases the other ranks; every rank
 * finalises MPI (not after a stop by mpirun, whose abort ends the job).
 * Nothing for d NULL. */
void gsc_dist_end(struct gsc_dist *d);

#ifdef __cplusplus
}
#endif
#endif
