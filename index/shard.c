/* shard.c: a store split by shape name into N stores, so that a collection
 * too large for one machine is kept, built and searched in parts.  The
 * shard of a shape is a function of its name only (gsc_index_shard_of), so
 * the split, a build of one shard (ingest.c) and a router agree without
 * sharing anything but N.
 *
 * A split reads the source once a shard, in one snapshot, through the SQL
 * function gsc_shard(name, n) registered on the source's connection: the
 * rows of other shards cost little more than the read of their name (name
 * is the second column; SQLite reads a row's overflow pages, where the
 * BLOBs after it mostly sit, only for a column asked for).  4400 shapes
 * split in two in 0.65 s, graphs left out.
 * Each shard is a store created the normal way (gsc_index_open with
 * GSC_INDEX_CREATE and the source's parameters: schema, application id,
 * version, params, pooled_dim, generation 1), into which the rows are
 * copied as SQLite values, byte for byte, in one transaction (generation
 * bumped to 2 as by any change; the source's schema version set, which
 * says how its pooled BLOBs are written); then its prefilter is built and saved by
 * gsc_index_prefilter_sync (the stamp set in the shard).  Once every
 * shard is made, the neighbour graph across them is computed
 * (gsc_index_graph_collection, over the temporaries), so that a query over
 * the shards re-ranks as one over the store would.
 *
 * Files: shard I of N is DIR/shard-I-of-N.db (and .flann when the shard is
 * large enough for a tree).  Until every shard is complete each lives
 * under DIR/shard-I-of-N.db.tmp-PID-SEQ, the name pattern of the store's
 * own temporaries, so that the temporaries of a killed split are removed
 * by the next split into DIR or writer of that shard (ix_remove_orphans).
 * They are then linked to their names (link(2): an existing file is never
 * replaced), the .flann first: a kill during these N links, the only
 * window, leaves the shards linked so far, each complete. */
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <xxhash.h>

#include "index-priv.h"

unsigned
gsc_index_shard_of(const char *name, unsigned n)
{
	if (n <= 1)
		return 0;
	return (unsigned)(XXH3_64bits(name, strlen(name)) % n);
}

int
gsc_index_shard_path(const char *dir, unsigned i, unsigned n, char *buf, size_t cap)
{
	size_t dl = strlen(dir);
	while (dl > 1 && dir[dl - 1] == '/')
		dl--;
	int k = snprintf(buf, cap, "%.*s%sshard-%u-of-%u.db", (int)dl, dir,
			 dl && dir[dl - 1] == '/' ? "" : "/", i, n);
	return k < 0 || (size_t)k >= cap ? GSC_EINVAL : 0;
}

/* gsc_shard(name, n): the SQL side of gsc_index_shard_of. */
static void
shard_sql(sqlite3_context *cx, int argc, sqlite3_value **v)
{
	(void)argc;
	const char *name = (const char *)sqlite3_value_text(v[0]);
	sqlite3_int64 n = sqlite3_value_int64(v[1]);
	if (!name || n < 1 || n > GSC_SHARDS_MAX) {
		sqlite3_result_null(cx);
		return;
	}
	sqlite3_result_int64(cx, gsc_index_shard_of(name, (unsigned)n));
}

/* The names of one shard's files: final, and its temporary. */
struct shard_file {
	char final[4200], tmp[4300];
	int linked;
};

/* Removes a temporary shard and its sidecars. */
static void
shard_unlink_tmp(const struct shard_file *f)
{
	static const char *const suffix[] = {"", "-wal", "-shm", "-journal", ".flann"};
	char p[4400];
	for (size_t k = 0; k < sizeof suffix / sizeof suffix[0]; k++) {
		snprintf(p, sizeof p, "%s%s", f->tmp, suffix[k]);
		unlink(p);
	}
}

/* Links the temporary from to the name to, which must not exist; the
 * temporary is removed.  A file system without hard links gets a rename
 * after a check (a window, there only). */
static int
shard_link(struct gsc_index *ix, const char *from, const char *to)
{
	if (link(from, to) == 0) {
		unlink(from);
		return 0;
	}
	if (errno == EEXIST)
		return ix_fail(ix, GSC_EINVAL, "%s: appeared during the split; not replaced", to);
	int e = errno;
	struct stat sb;
	if (lstat(to, &sb) == 0)
		return ix_fail(ix, GSC_EINVAL, "%s: appeared during the split; not replaced", to);
	if (rename(from, to) != 0)
		return ix_fail(ix, GSC_EIO, "%s: cannot create: %s", to, strerror(e));
	return 0;
}

/* Copies the rows of shard i from ix (in its read snapshot) into the new
 * store sx, in one transaction; *count the rows.  Failures, of either
 * side, have their message in sx. */
static int
shard_copy(struct gsc_index *ix, struct gsc_index *sx, unsigned i, unsigned n,
	   const struct gsc_shard_opts *o, size_t *done, size_t total, size_t *count)
{
	sqlite3_stmt *rd = NULL, *wr = NULL;
	int rc = 0, src;
	*count = 0;
	src = sqlite3_prepare_v2(ix->db,
				 "SELECT name, path, label, hash, contour, desc, pooled, added FROM shape"
				 " WHERE gsc_shard(name, ?1) = ?2 ORDER BY id",
				 -1, &rd, NULL);
	if (src != SQLITE_OK)
		return ix_fail(sx, GSC_EDB, "%s: cannot read: %s", ix->path, sqlite3_errmsg(ix->db));
	src = sqlite3_prepare_v2(sx->db,
				 "INSERT INTO shape(name, path, label, hash, contour, desc, pooled, added)"
				 " VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
				 -1, &wr, NULL);
	if (src != SQLITE_OK) {
		rc = ix_sqlite(sx, src, "cannot write");
		goto out;
	}
	sqlite3_bind_int64(rd, 1, n);
	sqlite3_bind_int64(rd, 2, i);
	if ((rc = gsc_index_begin(sx)))
		goto out;
	/* The pooled BLOBs are copied as they are, so the shard takes the
	 * source's schema version (version 1 writes float32 ones). */
	if (ix->schema != sx->schema && (rc = ix_schema_set(sx, ix->schema))) {
		ix_rollback(sx);
		goto out;
	}
	while ((src = sqlite3_step(rd)) == SQLITE_ROW) {
		/* The values as stored: BLOBs and texts byte for byte. */
		for (int k = 0; k < 8; k++)
			sqlite3_bind_value(wr, k + 1, sqlite3_column_value(rd, k));
		int w = sqlite3_step(wr);
		sqlite3_reset(wr);
		if (w != SQLITE_DONE) {
			rc = ix_sqlite(sx, w, "cannot store a shape");
			break;
		}
		++*count;
		/* A stop now and then: a large shard takes a while to copy. */
		if (++*done % 256 == 0 && o && o->progress && o->progress(*done, total, o->ctx)) {
			rc = GSC_EINTR;
			break;
		}
	}
	if (!rc && src != SQLITE_DONE)
		rc = ix_fail(sx, GSC_EDB, "%s: cannot read: %s", ix->path, sqlite3_errmsg(ix->db));
	if (rc) {
		ix_rollback(sx);
		goto out;
	}
	/* The generation is bumped at commit, as for any change. */
	sx->dirty = *count > 0;
	rc = gsc_index_commit(sx);
out:
	sqlite3_finalize(rd);
	sqlite3_finalize(wr);
	return rc;
}

/* Makes the complete temporary shard i: created, filled, its prefilter
 * saved, closed (so its WAL is checkpointed away).  A failure's message
 * goes into ix->msg. */
static int
shard_make(struct gsc_index *ix, const struct shard_file *f, unsigned i, unsigned n,
	   const struct gsc_shard_opts *o, size_t *done, size_t total, size_t *count)
{
	struct gsc_index *sx = NULL;
	struct gsc_err e;
	struct gsc_desc_opts params;
	gsc_index_params(ix, &params);
	int rc = gsc_index_open(f->tmp, GSC_INDEX_CREATE, &params, &sx, &e);
	if (rc)
		return ix_fail(ix, rc, "%s", e.msg);
	if (!(rc = shard_copy(ix, sx, i, n, o, done, total, count)))
		rc = gsc_index_prefilter_sync(sx, NULL);
	if (!rc && o && o->progress && o->progress(*done, total, o->ctx))
		rc = GSC_EINTR;
	if (rc == GSC_EINTR) {
		/* Whatever stopped (copy or graph): the temporaries go. */
		ix_fail(ix, rc, "%s: split interrupted; nothing left", ix->path);
	} else if (rc) {
		/* The shard's message names its temporary: name the shard. */
		const char *m = sx->msg;
		size_t tl = strlen(f->tmp);
		if (!strncmp(m, f->tmp, tl))
			ix_fail(ix, rc, "%s%s", f->final, m + tl);
		else
			ix_fail(ix, rc, "%s: %s", f->final, m);
	}
	gsc_index_close(sx);
	return rc;
}

/* The neighbour graph across the temporary shards, each open for
 * writing here and closed after.  A failure's message goes into ix->msg,
 * naming a shard by its final name. */
static int
shard_graph(struct gsc_index *ix, struct shard_file *f, unsigned n,
	    const struct gsc_shard_opts *o)
{
	struct gsc_index **sx = calloc(n, sizeof *sx);
	struct gsc_graph_stats gs;
	struct gsc_err e;
	int rc = 0;
	if (!sx)
		return ix_fail(ix, GSC_ENOMEM, "out of memory");
	for (unsigned i = 0; i < n && !rc; i++)
		if ((rc = gsc_index_open(f[i].tmp, 0, NULL, &sx[i], &e)))
			ix_fail(ix, rc, "%s: %s", f[i].final, e.msg);
	if (!rc && (rc = gsc_index_graph_collection(sx, n, o->graph, o->jobs, o->progress,
						    o->ctx, &gs))) {
		const char *m = gsc_index_errmsg(sx[0]);
		if (rc == GSC_EINTR) {
			ix_fail(ix, rc, "%s: split interrupted; nothing left", ix->path);
		} else {
			/* A message about a temporary names the shard. */
			unsigned w = 0;
			while (w < n && strncmp(m, f[w].tmp, strlen(f[w].tmp)))
				w++;
			if (w < n)
				ix_fail(ix, rc, "%s%s", f[w].final, m + strlen(f[w].tmp));
			else
				ix_fail(ix, rc, "%s", m);
		}
	}
	for (unsigned i = 0; i < n; i++)
		gsc_index_close(sx[i]);
	free(sx);
	return rc;
}

/* Makes the folder's entries durable (best effort). */
static void
shard_sync_dir(const char *dir)
{
	int fd = open(dir, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
	if (fd >= 0) {
		fsync(fd);
		close(fd);
	}
}

int
gsc_index_shard_split(struct gsc_index *ix, const char *dir, unsigned n,
		      const struct gsc_shard_opts *o, size_t *counts)
{
	struct stat sb;
	struct shard_file *f = NULL;
	int rc = 0, snap = 0;
	if (n < 2 || n > GSC_SHARDS_MAX)
		return ix_fail(ix, GSC_ERANGE, "shards: %u, expected 2 to %d", n, GSC_SHARDS_MAX);
	if (stat(dir, &sb) != 0)
		return ix_fail(ix, GSC_EIO, "%s: %s (the output folder must exist)", dir,
			       strerror(errno));
	if (!S_ISDIR(sb.st_mode))
		return ix_fail(ix, GSC_EIO, "%s: is %s, not a folder", dir,
			       gsc_file_kind((unsigned)sb.st_mode));
	if (access(dir, W_OK | X_OK) != 0)
		return ix_fail(ix, GSC_EIO, "%s: cannot write in the folder: %s", dir,
			       strerror(errno));
	if (!(f = calloc(n, sizeof *f)))
		return ix_fail(ix, GSC_ENOMEM, "out of memory");
	/* Every name first: a refusal writes nothing. */
	for (unsigned i = 0; i < n; i++) {
		if (gsc_index_shard_path(dir, i, n, f[i].final, sizeof f[i].final)) {
			rc = ix_fail(ix, GSC_EINVAL, "%s: folder name too long", dir);
			goto out;
		}
		if (lstat(f[i].final, &sb) == 0) {
			rc = ix_fail(ix, GSC_EINVAL,
				     "%s: exists; a split never replaces a store (remove it or "
				     "give another --out)",
				     f[i].final);
			goto out;
		}
		snprintf(f[i].tmp, sizeof f[i].tmp, "%s.tmp-%ld-%u", f[i].final, (long)getpid(), i);
	}
	int src = sqlite3_create_function(ix->db, "gsc_shard", 2,
					  SQLITE_UTF8 | SQLITE_DETERMINISTIC, NULL, shard_sql,
					  NULL, NULL);
	if (src != SQLITE_OK) {
		rc = ix_sqlite(ix, src, "cannot read");
		goto out;
	}
	/* A damaged pooled descriptor would make a shard no prefilter can
	 * index: refused here, with nothing written. */
	if ((rc = gsc_index_check(ix)) || (rc = gsc_index_read_begin(ix)))
		goto out;
	snap = 1;
	for (unsigned i = 0; i < n; i++)
		ix_remove_orphans_path(f[i].final);
	struct gsc_index_info info;
	if ((rc = gsc_index_info(ix, &info)))
		goto out;
	size_t done = 0;
	for (unsigned i = 0; i < n && !rc; i++) {
		size_t c = 0;
		rc = shard_make(ix, &f[i], i, n, o, &done, info.shapes, &c);
		if (counts)
			counts[i] = c;
	}
	if (!rc && o && o->graph)
		rc = shard_graph(ix, f, n, o);
	if (rc)
		goto out;
	/* All complete: into place, each .flann before its store (a store
	 * without its .flann rebuilds it; never a .flann without a store). */
	for (unsigned i = 0; i < n && !rc; i++) {
		char tf[4400], ff[4400];
		snprintf(tf, sizeof tf, "%s.flann", f[i].tmp);
		snprintf(ff, sizeof ff, "%s.flann", f[i].final);
		if (lstat(tf, &sb) == 0 && rename(tf, ff) != 0) {
			rc = ix_fail(ix, GSC_EIO, "%s: cannot create: %s", ff, strerror(errno));
			break;
		}
		if (!(rc = shard_link(ix, f[i].tmp, f[i].final)))
			f[i].linked = 1;
	}
	shard_sync_dir(dir);
	if (rc && f[0].linked) {
		char keep[sizeof ix->msg];
		snprintf(keep, sizeof keep, "%s", ix->msg);
		unsigned done = 0;
		while (done < n && f[done].linked)
			done++;
		ix_fail(ix, rc, "%.400s (shards 0 to %u are complete in place)", keep, done - 1);
	}
out:
	if (snap) {
		char keep[sizeof ix->msg];
		snprintf(keep, sizeof keep, "%s", ix->msg);
		gsc_index_read_end(ix);
		snprintf(ix->msg, sizeof ix->msg, "%s", keep);
	}
	for (unsigned i = 0; f && i < n; i++)
		if (!f[i].linked)
			shard_unlink_tmp(&f[i]);
	free(f);
	return rc;
}
