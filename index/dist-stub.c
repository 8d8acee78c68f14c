/* dist-stub.c: gsc-dist.h in a build without MPI: a plain run works as
 * ever, and a job that mpirun started as several processes is refused
 * (each would otherwise run the whole command and write the same
 * store). */
#include <stdlib.h>

#include "gsc-dist.h"

int
gsc_dist_built(void)
{
	return 0;
}

int
gsc_dist_init(struct gsc_dist **out, struct gsc_err *err)
{
	const char *size = getenv("OMPI_COMM_WORLD_SIZE");
	if (!size)
		size = getenv("PMI_SIZE");
	*out = NULL;
	if (size && atoi(size) > 1)
		return gsc_err_set(err, GSC_EINVAL,
				   "started by mpirun as %s processes, but gsc was built "
				   "without MPI (meson setup -Dmpi=enabled, with Open MPI installed)",
				   size);
	return 0;
}

int
gsc_dist_rank(const struct gsc_dist *d)
{
	(void)d;
	return 0;
}

int
gsc_dist_size(const struct gsc_dist *d)
{
	(void)d;
	return 1;
}

const struct gsc_runner *
gsc_dist_runner(struct gsc_dist *d)
{
	(void)d;
	return NULL;
}

int
gsc_dist_serve(struct gsc_dist *d, const char *db, size_t jobs, struct gsc_err *err)
{
	(void)d;
	(void)db;
	(void)jobs;
	return gsc_err_set(err, GSC_EINVAL, "built without MPI");
}

void
gsc_dist_end(struct gsc_dist *d)
{
	(void)d;
}

const struct gsc_shard_link *
gsc_dist_shard_link(struct gsc_dist *d, int rank)
{
	(void)d;
	(void)rank;
	return NULL;
}

int
gsc_dist_serve_shard(struct gsc_dist *d, const char *db, struct gsc_err *err)
{
	(void)d;
	(void)db;
	return gsc_err_set(err, GSC_EINVAL, "built without MPI");
}

int
gsc_dist_graph_shards(struct gsc_dist *d, const char *const *db, size_t n,
		      const struct gsc_query_opts *o, gsc_progress_fn progress, void *ctx,
		      size_t *rows, struct gsc_err *err)
{
	(void)d;
	(void)db;
	(void)n;
	(void)o;
	(void)progress;
	(void)ctx;
	*rows = 0;
	return gsc_err_set(err, GSC_EINVAL, "built without MPI");
}
