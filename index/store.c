/* store.c: the SQLite side of a gsc store: schema, versions, the shapes and
 * their BLOBs (layouts in blob.c).
 *
 * Schema, version 2 (PRAGMA user_version = 2, PRAGMA application_id =
 * 0x47534331 "GSC1"; WAL journal; writes batched in transactions by the
 * caller).  Version 1, of every store made before version 2, differs only in
 * shape.pooled (float32 there, binary16 since; blob.c); it is read, and
 * written as it is (float32), until gsc-index rebuild moves it to 2:
 *
 *   table  column    type     meaning
 *   meta   key       TEXT PK  "params": gsc_desc_opts_format of the store
 *          value     TEXT     "generation": bumped by every change of the
 *                             shapes (part of the prefilter's stamp)
 *                             "pooled_dim": length of shape.pooled,
 *                             which params' "pooling" decides: absent
 *                             (stores written before 2026-12-21) the
 *                             quantiles, "pooling=spectral" since; a
 *                             store keeps its pooling until gsc-index
 *                             rebuild
 *                             "prefilter": the stamp of STORE.flann
 *                             (prefilter.c), written with it by writers;
 *                             absent until the first one
 *                             "graph", "graph_generation": the options
 *                             the neighbour graph was computed with and
 *                             the generation it is complete for;
 *                             "graph_job": an update in progress (graph.c)
 *                             "graph_collection": with a graph across the
 *                             shards of a collection, which it names
 *                             (graph.c)
 *   shape  id        INTEGER  row id (stable while the shape is stored)
 *          name      TEXT     unique name: the file's path relative to the
 *                             folder it was found in (its base name for a
 *                             file given alone)
 *          path      TEXT     where it was read from
 *          label     TEXT     class label or NULL
 *          hash      BLOB     XXH3-128 of the file's bytes, 16 bytes
 *          contour   BLOB     traced contour (blob.c, "GSC1")
 *          desc      BLOB     per-point descriptors (blob.c, "GSD1")
 *          pooled    BLOB     pooled descriptor of the params' pooling,
 *                             pooled_dim binary16 LE (version 1:
 *                             float32 LE)
 *          added     INTEGER  unix time of the last write
 *   graph  id        INTEGER  a shape's id (made by the first graph update)
 *          hash      BLOB     the shape's hash when its row was computed
 *                             (17 bytes: a row of an update in progress)
 *          nbrs      BLOB     its k nearest shapes: (id i64 LE, cost f64
 *                             LE) pairs, nearest first (graph.c)
 *
 * Meta values missing from a store take the defaults of the first version
 * (gsc_desc_opts_parse); a key this version does not know, or a newer
 * user_version, is refused with a message that says so.
 *
 * What is promised, and how (README "Reliability"):
 * - A file that is not such a store is never written, nor given sidecar
 *   files: its first 100 bytes are read (a plain read, no SQLite) and
 *   checked (SQLite magic, application id, version) before SQLite opens
 *   it; the rest of the check runs on an immutable read-only connection (a
 *   read-only one when a -wal file holds data the main file lacks).
 * - A store comes into existence whole: it is built in a temporary file
 *   beside PATH, closed (so its WAL is checkpointed away), and linked to
 *   PATH, which fails if PATH appeared meanwhile (then that store is used).
 *   An existing empty file is replaced under an flock(2), the first
 *   holder of which creates it.  Concurrent first builds therefore meet
 *   one complete store, and writers then wait on SQLite's busy timeout.
 * - A writer refuses a store whose PRAGMA integrity_check fails before it
 *   writes anything, and every change (put, remove, label, rebuild) runs
 *   in a transaction with the generation bump: all of it lands or none.
 * - Readers see one snapshot per gsc_index_read_begin (parameters and
 *   descriptors together), and a store in a folder they cannot write is
 *   read with immutable=1 when no -wal file exists. */
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>
#include <xxhash.h>

#include "index-priv.h"

#define STORE_APP_ID 0x47534331
#define STORE_VERSION 2
/* How long a writer waits for another writer's transaction (a rebuild
 * holds one for its whole run). */
#define STORE_BUSY_MS 120000

int
ix_fail(struct gsc_index *ix, int rc, const char *fmt, ...)
{
	va_list ap;
	va_start(ap, fmt);
	vsnprintf(ix->msg, sizeof ix->msg, fmt, ap);
	va_end(ap);
	return rc;
}

int
ix_sqlite(struct gsc_index *ix, int src, const char *what)
{
	int prim = src & 0xff;
	int rc = prim == SQLITE_NOTADB || prim == SQLITE_CORRUPT ? GSC_ESCHEMA
		 : prim == SQLITE_NOMEM ? GSC_ENOMEM
		 : prim == SQLITE_INTERRUPT ? GSC_EINTR
					   : GSC_EDB;
	const char *m = ix->db ? sqlite3_errmsg(ix->db) : sqlite3_errstr(src);
	if (prim == SQLITE_NOTADB || prim == SQLITE_CORRUPT)
		return ix_fail(ix, rc, "%s: not a gsc store, or a damaged one (%s)",
			       ix->path, m);
	return ix_fail(ix, rc, "%s: %s: %s", ix->path, what, m);
}

const char *
gsc_index_errmsg(const struct gsc_index *ix)
{
	return ix ? ix->msg : "no index";
}

static int
store_exec(struct gsc_index *ix, const char *sql)
{
	int src = sqlite3_exec(ix->db, sql, NULL, NULL, NULL);
	return src == SQLITE_OK ? 0 : ix_sqlite(ix, src, "cannot write");
}

/* Runs a one-row integer query ("PRAGMA user_version"). */
static int
store_int(struct gsc_index *ix, const char *sql, int64_t *v)
{
	*v = 0;
	sqlite3_stmt *st = NULL;
	int src = sqlite3_prepare_v2(ix->db, sql, -1, &st, NULL);
	if (src == SQLITE_OK) {
		src = sqlite3_step(st);
		if (src == SQLITE_ROW) {
			*v = sqlite3_column_int64(st, 0);
			src = SQLITE_OK;
		} else if (src == SQLITE_DONE) {
			*v = 0;
			src = SQLITE_OK;
		}
	}
	sqlite3_finalize(st);
	return src == SQLITE_OK ? 0 : ix_sqlite(ix, src, "cannot read");
}

/* A meta value; GSC_ENOTFOUND (no message) when the key is absent. */
int
ix_meta_get(struct gsc_index *ix, const char *key, char *buf, size_t cap)
{
	sqlite3_stmt *st = NULL;
	int rc = GSC_ENOTFOUND;
	int src = sqlite3_prepare_v2(ix->db, "SELECT value FROM meta WHERE key = ?",
				     -1, &st, NULL);
	if (src != SQLITE_OK)
		return ix_sqlite(ix, src, "cannot read meta");
	sqlite3_bind_text(st, 1, key, -1, SQLITE_STATIC);
	src = sqlite3_step(st);
	if (src == SQLITE_ROW && sqlite3_column_text(st, 0)) {
		snprintf(buf, cap, "%s", (const char *)sqlite3_column_text(st, 0));
		rc = 0;
	} else if (src != SQLITE_ROW && src != SQLITE_DONE) {
		rc = ix_sqlite(ix, src, "cannot read meta");
	}
	sqlite3_finalize(st);
	return rc;
}

static int
store_meta_get(struct gsc_index *ix, const char *key, char *buf, size_t cap)
{
	int rc = ix_meta_get(ix, key, buf, cap);
	return rc == GSC_ENOTFOUND ? ix_fail(ix, GSC_ESCHEMA, "%s: damaged store: no '%s' in meta",
					     ix->path, key)
				   : rc;
}

int
ix_meta_set(struct gsc_index *ix, const char *key, const char *value)
{
	sqlite3_stmt *st = NULL;
	int src = sqlite3_prepare_v2(ix->db,
				     "INSERT OR REPLACE INTO meta(key, value) VALUES (?, ?)",
				     -1, &st, NULL);
	if (src == SQLITE_OK) {
		sqlite3_bind_text(st, 1, key, -1, SQLITE_STATIC);
		sqlite3_bind_text(st, 2, value, -1, SQLITE_STATIC);
		src = sqlite3_step(st);
		src = src == SQLITE_DONE ? SQLITE_OK : src;
	}
	sqlite3_finalize(st);
	return src == SQLITE_OK ? 0 : ix_sqlite(ix, src, "cannot write meta");
}

/* The largest generation: far beyond any store's life, and far from
 * int64_t's end, so that a bump can never wrap. */
#define STORE_GEN_MAX ((int64_t)1 << 62)

/* A meta value that must be a decimal integer in 1..STORE_GEN_MAX. */
static int
store_meta_int(struct gsc_index *ix, const char *key, int64_t *v)
{
	char buf[64], *end;
	int rc = store_meta_get(ix, key, buf, sizeof buf);
	if (rc)
		return rc;
	errno = 0;
	long long x = strtoll(buf, &end, 10);
	if (buf[0] < '0' || buf[0] > '9' || *end || errno || x < 1 || x > STORE_GEN_MAX)
		return ix_fail(ix, GSC_ESCHEMA, "%s: damaged store: meta %s is '%s'",
			       ix->path, key, buf);
	*v = x;
	return 0;
}

int
ix_generation(struct gsc_index *ix, int64_t *gen)
{
	return store_meta_int(ix, "generation", gen);
}

static int
store_bump(struct gsc_index *ix)
{
	int64_t g;
	int rc = ix_generation(ix, &g);
	if (rc)
		return rc;
	if (g >= STORE_GEN_MAX)
		return ix_fail(ix, GSC_ESCHEMA, "%s: damaged store: generation %lld at its limit",
			       ix->path, (long long)g);
	char buf[32];
	snprintf(buf, sizeof buf, "%lld", (long long)(g + 1));
	return ix_meta_set(ix, "generation", buf);
}

/* Marks the shapes changed: the generation is bumped once per transaction,
 * at commit (every change runs inside one, store_tx_begin). */
static void
store_changed(struct gsc_index *ix)
{
	ix->dirty = 1;
}

/* A change outside the caller's transaction gets its own: begin here,
 * and store_tx_end commits it (bumping the generation) or rolls it back,
 * so that a failure half-way changes nothing.  *own says which. */
static int
store_tx_begin(struct gsc_index *ix, int *own)
{
	*own = 0;
	if (ix->flags & GSC_INDEX_READONLY)
		return ix_fail(ix, GSC_EINVAL, "%s: opened read-only", ix->path);
	if (ix->in_tx)
		return 0;
	int rc = gsc_index_begin(ix);
	*own = !rc;
	return rc;
}

void
ix_rollback(struct gsc_index *ix)
{
	char keep[sizeof ix->msg];
	memcpy(keep, ix->msg, sizeof keep);
	gsc_index_rollback(ix);
	memcpy(ix->msg, keep, sizeof keep);
}

static int
store_tx_end(struct gsc_index *ix, int own, int rc)
{
	if (!own)
		return rc;
	if (rc) {
		ix_rollback(ix);
		return rc;
	}
	return gsc_index_commit(ix);
}

/* The schema and meta of a new store, on the connection ix->db. */
static int
store_schema(struct gsc_index *ix, const struct gsc_desc_opts *params)
{
	char buf[1024], pd[32];
	int rc;
	gsc_desc_opts_format(params, buf, sizeof buf);
	snprintf(pd, sizeof pd, "%zu", gsc_desc_opts_pool_dim(params));
	if ((rc = store_exec(ix, "BEGIN IMMEDIATE")))
		return rc;
	if ((rc = store_exec(ix,
			     "CREATE TABLE meta(key TEXT PRIMARY KEY, value TEXT NOT NULL);"
			     "CREATE TABLE shape(id INTEGER PRIMARY KEY, name TEXT NOT NULL UNIQUE,"
			     " path TEXT NOT NULL, label TEXT, hash BLOB NOT NULL,"
			     " contour BLOB NOT NULL, desc BLOB NOT NULL, pooled BLOB NOT NULL,"
			     " added INTEGER NOT NULL);"
			     "PRAGMA application_id = 1196639025;")) || /* 0x47534331 */
	    (rc = ix_schema_set(ix, STORE_VERSION)) ||
	    (rc = ix_meta_set(ix, "params", buf)) ||
	    (rc = ix_meta_set(ix, "generation", "1")) ||
	    (rc = ix_meta_set(ix, "pooled_dim", pd)) ||
	    (rc = store_exec(ix, "COMMIT"))) {
		sqlite3_exec(ix->db, "ROLLBACK", NULL, NULL, NULL);
		return rc;
	}
	return 0;
}

/* Writes a complete new store into the file tmp (which must not exist),
 * closed and synced, in WAL mode with no -wal left. */
static int
store_build_tmp(struct gsc_index *ix, const char *tmp,
		const struct gsc_desc_opts *params)
{
	int rc, src = sqlite3_open_v2(tmp, &ix->db,
				      SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE |
					      SQLITE_OPEN_EXCLUSIVE | SQLITE_OPEN_NOMUTEX,
				      NULL);
	if (src != SQLITE_OK) {
		rc = ix_sqlite(ix, src, "cannot create");
	} else {
		sqlite3_extended_result_codes(ix->db, 1);
		rc = store_exec(ix, "PRAGMA journal_mode = WAL");
		if (!rc)
			rc = store_schema(ix, params);
	}
	/* The last connection's close checkpoints the WAL and removes it. */
	if (sqlite3_close(ix->db) != SQLITE_OK && !rc)
		rc = ix_fail(ix, GSC_EDB, "%s: cannot create: close failed", ix->path);
	ix->db = NULL;
	if (!rc) {
		int fd = open(tmp, O_RDONLY | O_CLOEXEC);
		if (fd < 0 || fsync(fd) != 0)
			rc = ix_fail(ix, GSC_EIO, "%s: cannot create: %s", ix->path,
				     strerror(errno));
		if (fd >= 0)
			close(fd);
	}
	return rc;
}

/* Whether PATH-wal exists and holds anything. */
static int
store_has_wal(const char *path)
{
	char wal[4200];
	struct stat sb;
	snprintf(wal, sizeof wal, "%s-wal", path);
	return stat(wal, &sb) == 0 && sb.st_size > 0;
}

/* Makes PATH a new store with params, or finds that another process just
 * made it (both return 0; the caller then opens PATH as an existing store).
 * PATH does not exist, or is an empty file. */
static int
store_create_file(struct gsc_index *ix, const struct gsc_desc_opts *params)
{
	char tmp[4200];
	struct stat sb, sf;
	int rc, fd = -1;
	snprintf(tmp, sizeof tmp, "%s.tmp-%ld-%lx", ix->path, (long)getpid(),
		 (unsigned long)time(NULL) ^ (unsigned long)(uintptr_t)ix);
	if ((rc = store_build_tmp(ix, tmp, params)))
		goto out;
	for (int tries = 0; tries < 8; tries++) {
		if (link(tmp, ix->path) == 0)
			goto out; /* ours */
		if (errno != EEXIST && fd < 0) {
			/* No hard links here (some file systems): claim the
			 * name with O_EXCL instead, and fill it as an empty
			 * file below. */
			int e = errno;
			fd = open(ix->path, O_RDONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
			if (fd < 0 && errno != EEXIST) {
				rc = ix_fail(ix, GSC_EIO, "%s: cannot create: %s", ix->path,
					     strerror(e));
				goto out;
			}
			if (fd >= 0) {
				close(fd);
				fd = -1;
			}
		}
		if (stat(ix->path, &sb) != 0)
			continue; /* gone again: try once more */
		if (sb.st_size > 0 || store_has_wal(ix->path) || !S_ISREG(sb.st_mode))
			goto out; /* another process's store */
		/* An empty file: whoever holds its lock first, and still finds
		 * it empty and in place, replaces it. */
		fd = open(ix->path, O_RDONLY | O_CLOEXEC);
		if (fd < 0)
			continue;
		if (flock(fd, LOCK_EX) != 0) {
			rc = ix_fail(ix, GSC_EIO, "%s: cannot lock: %s", ix->path,
				     strerror(errno));
			goto out;
		}
		int won = fstat(fd, &sf) == 0 && stat(ix->path, &sb) == 0 &&
			  sf.st_ino == sb.st_ino && sf.st_dev == sb.st_dev &&
			  sb.st_size == 0 && !store_has_wal(ix->path);
		if (won && rename(tmp, ix->path) != 0) {
			rc = ix_fail(ix, GSC_EIO, "%s: cannot create: %s", ix->path,
				     strerror(errno));
			won = 0;
		}
		close(fd);
		fd = -1;
		goto out;
	}
	rc = ix_fail(ix, GSC_EIO, "%s: cannot create: the file keeps changing", ix->path);
out:
	if (fd >= 0)
		close(fd);
	unlink(tmp);
	return rc;
}

/* The parameters' text and pooled_dim in one statement, so from one
 * snapshot: read apart, a rebuild by another process committing between
 * them (another descriptor length) made a sound store look damaged to a
 * query opening it (1 of 102 queries of the adversarial test's "queries
 * during rebuilds"). */
static int
store_params_pooled(struct gsc_index *ix, char *buf, size_t cap, int64_t *pd)
{
	sqlite3_stmt *st = NULL;
	int src = sqlite3_prepare_v2(ix->db,
				     "SELECT (SELECT value FROM meta WHERE key = 'params'),"
				     " (SELECT value FROM meta WHERE key = 'pooled_dim')",
				     -1, &st, NULL);
	if (src != SQLITE_OK)
		return ix_sqlite(ix, src, "cannot read meta");
	src = sqlite3_step(st);
	if (src != SQLITE_ROW) {
		sqlite3_finalize(st);
		return ix_sqlite(ix, src, "cannot read meta");
	}
	const char *params = (const char *)sqlite3_column_text(st, 0);
	const char *pdim = (const char *)sqlite3_column_text(st, 1);
	int rc = 0;
	if (!params || !pdim) {
		rc = ix_fail(ix, GSC_ESCHEMA, "%s: damaged store: no '%s' in meta", ix->path,
			     params ? "pooled_dim" : "params");
	} else {
		char *end;
		errno = 0;
		long long x = strtoll(pdim, &end, 10);
		if (pdim[0] < '0' || pdim[0] > '9' || *end || errno || x < 1 || x > STORE_GEN_MAX)
			rc = ix_fail(ix, GSC_ESCHEMA, "%s: damaged store: meta pooled_dim is '%s'",
				     ix->path, pdim);
		snprintf(buf, cap, "%s", params); /* as ix_meta_get: a longer one fails to parse */
		*pd = x;
	}
	sqlite3_finalize(st);
	return rc;
}

/* A store schema version this gsc reads (1 or 2), else GSC_ESCHEMA with a
 * message that says whether it is newer. */
static int
store_version_ok(struct gsc_index *ix, int64_t ver)
{
	if (ver > STORE_VERSION)
		return ix_fail(ix, GSC_ESCHEMA,
			       "%s: store schema version %lld is newer than this gsc understands (%d)",
			       ix->path, (long long)ver, STORE_VERSION);
	if (ver < 1)
		return ix_fail(ix, GSC_ESCHEMA, "%s: store schema version %lld unknown",
			       ix->path, (long long)ver);
	return 0;
}

/* Reads and checks what makes the connection's database a gsc store,
 * writing nothing: application id, version, parameters, pooled_dim and
 * generation.  Fills ix->params and ix->pooled_dim. */
static int
store_check(struct gsc_index *ix)
{
	int64_t app, ver, pd = 0, gen;
	int rc;
	if ((rc = store_int(ix, "PRAGMA application_id", &app)) ||
	    (rc = store_int(ix, "PRAGMA user_version", &ver)))
		return rc;
	if (app != STORE_APP_ID)
		return ix_fail(ix, GSC_ESCHEMA,
			       "%s: not a gsc store (an SQLite database of another application, id 0x%llx)",
			       ix->path, (unsigned long long)app);
	if ((rc = store_version_ok(ix, ver)))
		return rc;
	char buf[1024];
	struct gsc_err e;
	if ((rc = store_params_pooled(ix, buf, sizeof buf, &pd)))
		return rc;
	rc = gsc_desc_opts_parse(buf, &ix->params, &e);
	if (rc == GSC_ESCHEMA)
		return ix_fail(ix, GSC_ESCHEMA, "%s: the store was written by a newer gsc: %s",
			       ix->path, e.msg);
	if (rc)
		return ix_fail(ix, GSC_ESCHEMA, "%s: damaged store parameters: %s",
			       ix->path, e.msg);
	ix->pooled_dim = gsc_desc_opts_pool_dim(&ix->params);
	ix->schema = (int)ver;
	if ((rc = store_meta_int(ix, "generation", &gen)))
		return rc;
	if ((size_t)pd != ix->pooled_dim)
		return ix_fail(ix, GSC_ESCHEMA, "%s: damaged store: pooled_dim %lld, expected %zu",
			       ix->path, (long long)pd, ix->pooled_dim);
	/* Nothing but the schema above: a trigger or a view would act on
	 * every write behind gsc's back. */
	int64_t other;
	if ((rc = store_int(ix,
			    "SELECT count(*) FROM sqlite_schema WHERE NOT ((type = 'table' AND name IN"
			    " ('meta', 'shape', 'graph')) OR (type = 'index' AND name LIKE 'sqlite_autoindex_%'))",
			    &other)))
		return rc;
	if (other)
		return ix_fail(ix, GSC_ESCHEMA,
			       "%s: damaged store: %lld schema objects gsc did not make (triggers, "
			       "views, tables or indexes)",
			       ix->path, (long long)other);
	return 0;
}

/* Percent-encodes path into an SQLite URI with the query q. */
static void
store_uri(const char *path, const char *q, char *uri, size_t cap)
{
	size_t k = (size_t)snprintf(uri, cap, "file:");
	for (const unsigned char *p = (const unsigned char *)path; *p && k + 4 < cap; p++) {
		if (*p == '?' || *p == '#' || *p == '%' || *p < 0x21 || *p >= 0x7f)
			k += (size_t)snprintf(uri + k, cap - k, "%%%02X", *p);
		else
			uri[k++] = (char)*p;
	}
	snprintf(uri + k, cap - k, "?%s", q);
}

static uint32_t
store_be32(const unsigned char *p)
{
	return (uint32_t)p[0] << 24 | (uint32_t)p[1] << 16 | (uint32_t)p[2] << 8 | p[3];
}

/* The application id in the newest copy of page 1 that PATH-wal holds
 * (frames whose salts match the WAL header's, checksums not verified): a
 * store whose creation was never checkpointed has its id there only.  0,
 * or -1 when the WAL holds no page 1 (or is not a WAL). */
static int
store_wal_app_id(const char *path, uint32_t *app)
{
	char wal[4200];
	unsigned char h[32], fh[24], pg[100];
	FILE *f;
	int found = -1;
	snprintf(wal, sizeof wal, "%s-wal", path);
	if (gsc_input_open(wal, &f, NULL))
		return -1;
	if (fread(h, 1, 32, f) == 32 && store_be32(h) >> 1 == 0x377f0682 >> 1) {
		uint32_t psz = store_be32(h + 8);
		if (psz >= 512 && psz <= 65536 && !(psz & (psz - 1))) {
			while (fread(fh, 1, 24, f) == 24 && !memcmp(fh + 8, h + 16, 8)) {
				long at = ftell(f);
				if (store_be32(fh) == 1 && fread(pg, 1, 100, f) == 100) {
					*app = store_be32(pg + 68);
					found = 0;
				}
				if (fseek(f, at + (long)psz, SEEK_SET))
					break;
			}
		}
	}
	fclose(f);
	return found;
}

/* store_check on a read-only connection opened with the URI parameter
 * how ("immutable=1" or "mode=ro"). */
static int
store_precheck_open(struct gsc_index *ix, const char *how)
{
	char uri[12800];
	store_uri(ix->path, how, uri, sizeof uri);
	int src = sqlite3_open_v2(uri, &ix->db, SQLITE_OPEN_READONLY | SQLITE_OPEN_URI, NULL);
	if (src == SQLITE_OK)
		sqlite3_busy_timeout(ix->db, STORE_BUSY_MS);
	int rc = src == SQLITE_OK ? store_check(ix) : ix_sqlite(ix, src, "cannot open");
	sqlite3_close(ix->db);
	ix->db = NULL;
	return rc;
}

/* Checks an existing file before anything can write to it.  First its
 * header, read as plain bytes: a file that is not SQLite, or whose
 * application id is another's (in the main file, or in the newest page 1
 * of its -wal, where an unfinished creation leaves it) is refused here,
 * untouched by SQLite, sidecars included.  Then the meta, on an immutable
 * connection (no locks, no sidecars), or a read-only one when a -wal holds
 * data that an immutable read would miss. */
static int
store_precheck(struct gsc_index *ix)
{
	unsigned char h[100];
	FILE *f;
	struct gsc_err e;
	int rc, wal = store_has_wal(ix->path);
	if ((rc = gsc_input_open(ix->path, &f, &e)))
		return ix_fail(ix, rc, "%s", e.msg);
	size_t n = fread(h, 1, sizeof h, f);
	fclose(f);
	if (n < sizeof h || memcmp(h, "SQLite format 3", 16))
		return ix_fail(ix, GSC_ESCHEMA, "%s: not a gsc store (not an SQLite database)",
			       ix->path);
	uint32_t app = store_be32(h + 68), ver = store_be32(h + 60);
	if (wal)
		store_wal_app_id(ix->path, &app);
	if (app != STORE_APP_ID)
		return ix_fail(ix, GSC_ESCHEMA,
			       "%s: not a gsc store (an SQLite database of another application, id 0x%lx)",
			       ix->path, (unsigned long)app);
	if (app == STORE_APP_ID && ver > STORE_VERSION && !wal)
		return ix_fail(ix, GSC_ESCHEMA,
			       "%s: store schema version %lu is newer than this gsc understands (%d)",
			       ix->path, (unsigned long)ver, STORE_VERSION);
	/* Immutable is exact only while nobody writes: another process may
	 * begin (a -wal appears) and checkpoint into the main file while it
	 * is read, and the torn read looks like a damaged store (seen under
 * ASan with four processes creating one store at once).  A failed
	 * immutable check is therefore made again: on a locking read-only
	 * connection if the writer's sidecars are there (it sees the
	 * writer's pages in their order, and creates no sidecar that is not
	 * there already), else immutable again (the writer is gone and the
	 * file settled).  A store that fails every time is what the first
	 * check said; a damaged one is still given no sidecar. */
	if (!(rc = store_precheck_open(ix, wal ? "mode=ro" : "immutable=1")) || wal)
		return rc;
	char first[sizeof ix->msg];
	memcpy(first, ix->msg, sizeof first);
	for (int tries = 0; tries < 3; tries++) {
		char shm[4200];
		struct stat sb;
		snprintf(shm, sizeof shm, "%s-shm", ix->path);
		int live = store_has_wal(ix->path) || stat(shm, &sb) == 0;
		if (!store_precheck_open(ix, live ? "mode=ro" : "immutable=1"))
			return 0;
	}
	memcpy(ix->msg, first, sizeof first);
	return rc;
}

/* Removes what a killed process left beside the store: PATH.tmp-PID-*,
 * PATH.flann.tmp*PID* and PATH.flann.stamp.tmp*PID* whose process PID is
 * gone.  Best effort, silent. */
void
ix_remove_orphans(struct gsc_index *ix)
{
	ix_remove_orphans_path(ix->path);
}

void
ix_remove_orphans_path(const char *path)
{
	char dir[4200];
	const char *slash = strrchr(path, '/'), *base = slash ? slash + 1 : path;
	if (slash)
		snprintf(dir, sizeof dir, "%.*s", (int)(slash - path + 1), path);
	else
		snprintf(dir, sizeof dir, "./");
	DIR *d = opendir(dir);
	if (!d)
		return;
	size_t bl = strlen(base);
	struct dirent *de;
	while ((de = readdir(d))) {
		static const char *const mid[] = {".tmp", ".flann.tmp", ".flann.stamp.tmp"};
		/* The stamp beside the index, of gsc before the stamp moved into
		 * the store: never read, so removed. */
		if (!strncmp(de->d_name, base, bl) && !strcmp(de->d_name + bl, ".flann.stamp")) {
			char full[8400];
			snprintf(full, sizeof full, "%s%s", dir, de->d_name);
			unlink(full);
			continue;
		}
		if (strncmp(de->d_name, base, bl))
			continue;
		for (size_t k = 0; k < 3; k++) {
			size_t ml = strlen(mid[k]);
			const char *p = de->d_name + bl;
			if (strncmp(p, mid[k], ml))
				continue;
			p += ml;
			if (*p == '-')
				p++;
			char *end;
			long pid = strtol(p, &end, 10);
			if (end == p || pid <= 0 || (*end && *end != '-'))
				continue;
			if (kill((pid_t)pid, 0) == 0 || errno != ESRCH)
				continue;
			char full[8400];
			snprintf(full, sizeof full, "%s%s", dir, de->d_name);
			unlink(full);
			break;
		}
	}
	closedir(d);
}

/* Whether this process may create files in the store's folder. */
static int
store_dir_writable(const char *path)
{
	char dir[4200];
	const char *slash = strrchr(path, '/');
	if (slash)
		snprintf(dir, sizeof dir, "%.*s", (int)(slash - path + 1), path);
	else
		snprintf(dir, sizeof dir, ".");
	return access(dir, W_OK) == 0;
}

/* The main connection.  A reader that SQLite cannot serve read-only (a WAL
 * store whose -shm cannot be created, in a folder this process may not
 * write) reads it immutable instead, which is exact while no -wal exists:
 * nobody can write a store in a folder where no -wal can be created. */
static int
store_connect(struct gsc_index *ix)
{
	int ro = (ix->flags & GSC_INDEX_READONLY) != 0, rc;
	int src = sqlite3_open_v2(ix->path, &ix->db,
				  (ro ? SQLITE_OPEN_READONLY : SQLITE_OPEN_READWRITE) |
					  SQLITE_OPEN_NOMUTEX,
				  NULL);
	if (src != SQLITE_OK)
		return ix_sqlite(ix, src, "cannot open");
	sqlite3_extended_result_codes(ix->db, 1);
	sqlite3_busy_timeout(ix->db, STORE_BUSY_MS);
	/* SQLite opens a file it may not write read-only, silently. */
	if (!ro && (sqlite3_db_readonly(ix->db, "main") == 1 || !store_dir_writable(ix->path)))
		return ix_fail(ix, GSC_EIO,
			       "%s: cannot write the store (the file or its folder is read-only); "
			       "nothing written",
			       ix->path);
	rc = store_check(ix);
	int prim = sqlite3_errcode(ix->db) & 0xff;
	if (rc && ro && (prim == SQLITE_READONLY || prim == SQLITE_CANTOPEN) &&
	    !store_dir_writable(ix->path)) {
		if (store_has_wal(ix->path))
			return ix_fail(ix, GSC_EDB,
				       "%s: cannot read: the folder is read-only and %s-wal holds "
				       "changes not yet in the store; open it once where it can be written",
				       ix->path, ix->path);
		char uri[12800];
		sqlite3_close(ix->db);
		store_uri(ix->path, "immutable=1", uri, sizeof uri);
		src = sqlite3_open_v2(uri, &ix->db,
				      SQLITE_OPEN_READONLY | SQLITE_OPEN_URI | SQLITE_OPEN_NOMUTEX,
				      NULL);
		if (src != SQLITE_OK)
			return ix_sqlite(ix, src, "cannot open");
		sqlite3_extended_result_codes(ix->db, 1);
		rc = store_check(ix);
	}
	return rc;
}

/* Runs PRAGMA integrity_check: a writer must not add to a damaged store. */
static int
store_integrity(struct gsc_index *ix)
{
	sqlite3_stmt *st = NULL;
	int src = sqlite3_prepare_v2(ix->db, "PRAGMA integrity_check(1)", -1, &st, NULL), rc = 0;
	if (src == SQLITE_OK)
		src = sqlite3_step(st);
	if (src == SQLITE_ROW) {
		const char *r = (const char *)sqlite3_column_text(st, 0);
		if (!r || strcmp(r, "ok")) {
			/* One line: SQLite's report has line breaks. */
			char why[200];
			snprintf(why, sizeof why, "%s", r ? r : "?");
			for (char *c = why; *c; c++)
				if (*c == '\n' || *c == '\r')
					*c = ' ';
			rc = ix_fail(ix, GSC_ESCHEMA,
				     "%s: damaged store (integrity check: %s); nothing written",
				     ix->path, why);
		}
	} else {
		rc = ix_sqlite(ix, src, "cannot check");
	}
	sqlite3_finalize(st);
	return rc;
}

int
gsc_index_open(const char *path, unsigned flags,
	       const struct gsc_desc_opts *params, struct gsc_index **out,
	       struct gsc_err *err)
{
	struct gsc_index *ix = calloc(1, sizeof *ix);
	struct gsc_desc_opts defaults;
	struct stat sb;
	int rc = 0;
	*out = NULL;
	if (!ix || !(ix->path = strdup(path))) {
		free(ix);
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	}
	ix->flags = flags;
	/* Through a symbolic link: SQLite puts its -wal and -shm beside the
	 * file the link names, so the prefilter, the temporaries and the
	 * checks use that name too. */
	if (lstat(path, &sb) == 0 && S_ISLNK(sb.st_mode)) {
		char *real = realpath(path, NULL);
		if (!real) {
			rc = ix_fail(ix, GSC_EIO,
				     "%s: a symbolic link to a missing file (%s); create the store "
				     "where it points, or remove the link",
				     path, strerror(errno));
			goto out;
		}
		free(ix->path);
		ix->path = real;
	}
	path = ix->path;
	int exists = stat(path, &sb) == 0;
	if (exists && !S_ISREG(sb.st_mode)) {
		rc = ix_fail(ix, GSC_EIO, "%s: is %s, not a gsc store", path,
			     gsc_file_kind((unsigned)sb.st_mode));
		goto out;
	}
	int fresh = !exists || (sb.st_size == 0 && !store_has_wal(path));
	if (fresh && (!(flags & GSC_INDEX_CREATE) || (flags & GSC_INDEX_READONLY))) {
		rc = exists ? ix_fail(ix, GSC_ESCHEMA, "%s: empty file, not a gsc store", path)
			    : ix_fail(ix, GSC_EIO, "%s: no such store", path);
		goto out;
	}
	if (fresh) {
		/* Parameters first: nothing is created for bad ones. */
		if (!params) {
			gsc_desc_opts_init(&defaults);
			params = &defaults;
		}
		struct gsc_err e;
		if ((rc = gsc_desc_opts_check(params, &e))) {
			ix_fail(ix, rc, "%s", e.msg);
			goto out;
		}
		if ((rc = store_create_file(ix, params)))
			goto out;
	}
	if ((rc = store_precheck(ix)) || (rc = store_connect(ix)))
		goto out;
	if (params) {
		char diff[400];
		if (gsc_desc_opts_diff(&ix->params, params, diff, sizeof diff)) {
			rc = ix_fail(ix, GSC_EPARAM,
				     "%s: the store was built with other descriptor parameters (%s); use gsc-index rebuild to change them",
				     path, diff);
			goto out;
		}
	}
	if (!(flags & GSC_INDEX_READONLY)) {
		if ((rc = store_exec(ix, "PRAGMA journal_mode = WAL")) ||
		    (rc = store_integrity(ix)))
			goto out;
		ix_remove_orphans(ix);
	}
	store_exec(ix, "PRAGMA synchronous = NORMAL");
out:
	if (rc) {
		gsc_err_set(err, rc, "%s", ix->msg);
		gsc_index_close(ix);
		return rc;
	}
	*out = ix;
	return 0;
}

void
gsc_index_close(struct gsc_index *ix)
{
	if (!ix)
		return;
	if (ix->in_tx || ix->in_read)
		sqlite3_exec(ix->db, "ROLLBACK", NULL, NULL, NULL);
	ix_prefilter_free(ix->pf);
	ix_graph_free(ix->graph);
	ix_graph_free(ix->cgraph);
	free(ix->cgraph_key);
	sqlite3_finalize(ix->put_stmt);
	sqlite3_close(ix->db);
	free(ix->path);
	free(ix);
}

void
gsc_index_params(const struct gsc_index *ix, struct gsc_desc_opts *out)
{
	*out = ix->params;
}

/* Inside a transaction: the store's parameters as they are now.  They
 * can change under an open handle (a rebuild by another process): a writer
 * must not then put descriptors of the old ones, and a reader must compute
 * its query with the new ones. */
static int
store_reload_params(struct gsc_index *ix, int *changed)
{
	char buf[1024], cur[1024];
	struct gsc_err e;
	struct gsc_desc_opts p;
	int64_t ver;
	int rc = store_meta_get(ix, "params", buf, sizeof buf);
	*changed = 0;
	/* A rebuild moves version 1 to 2 (how pooled BLOBs are written). */
	if (rc || (rc = store_int(ix, "PRAGMA user_version", &ver)) ||
	    (rc = store_version_ok(ix, ver)))
		return rc;
	ix->schema = (int)ver;
	gsc_desc_opts_format(&ix->params, cur, sizeof cur);
	if (!strcmp(buf, cur))
		return 0;
	if ((rc = gsc_desc_opts_parse(buf, &p, &e)))
		return ix_fail(ix, GSC_ESCHEMA, "%s: damaged store parameters: %s", ix->path,
			       e.msg);
	/* The formats differ textually but may parse the same (an older
	 * text without a newer key). */
	*changed = gsc_desc_opts_diff(&ix->params, &p, NULL, 0) != 0;
	ix->params = p;
	ix->pooled_dim = gsc_desc_opts_pool_dim(&p);
	return 0;
}

int
ix_schema_set(struct gsc_index *ix, int version)
{
	char sql[64];
	if (version < 1 || version > STORE_VERSION)
		return ix_fail(ix, GSC_EINVAL, "%s: no store schema version %d", ix->path, version);
	snprintf(sql, sizeof sql, "PRAGMA user_version = %d", version);
	int rc = store_exec(ix, sql);
	if (!rc)
		ix->schema = version;
	return rc;
}

int
gsc_index_begin(struct gsc_index *ix)
{
	int changed, rc = store_exec(ix, "BEGIN IMMEDIATE");
	if (rc)
		return rc;
	struct gsc_desc_opts before = ix->params;
	if (!(rc = store_reload_params(ix, &changed)) && changed) {
		char diff[400];
		gsc_desc_opts_diff(&before, &ix->params, diff, sizeof diff);
		rc = ix_fail(ix, GSC_ESTALE,
			     "%s: the store's descriptor parameters changed while it was open "
			     "(a rebuild: %s); run the command again",
			     ix->path, diff);
	}
	if (rc) {
		sqlite3_exec(ix->db, "ROLLBACK", NULL, NULL, NULL);
		return rc;
	}
	ix->in_tx = 1;
	return 0;
}

int
gsc_index_read_begin(struct gsc_index *ix)
{
	int changed, rc;
	if (ix->in_tx || ix->in_read)
		return ix_fail(ix, GSC_EINVAL, "%s: a transaction is open already", ix->path);
	if ((rc = store_exec(ix, "BEGIN DEFERRED")))
		return rc;
	/* The first read starts the snapshot; the parameters are its own. */
	if ((rc = store_reload_params(ix, &changed))) {
		sqlite3_exec(ix->db, "ROLLBACK", NULL, NULL, NULL);
		return rc;
	}
	ix->in_read = 1;
	return 0;
}

int
gsc_index_read_end(struct gsc_index *ix)
{
	if (!ix->in_read)
		return 0;
	ix->in_read = 0;
	return store_exec(ix, "COMMIT");
}

int
gsc_index_commit(struct gsc_index *ix)
{
	int rc = 0;
	if (ix->dirty && (rc = store_bump(ix)))
		return rc;
	ix->dirty = 0;
	rc = store_exec(ix, "COMMIT");
	if (!rc)
		ix->in_tx = 0;
	return rc;
}

int
gsc_index_rollback(struct gsc_index *ix)
{
	ix->in_tx = 0;
	ix->dirty = 0;
	return store_exec(ix, "ROLLBACK");
}

int
gsc_index_hash_file(const char *path, uint8_t hash[16], struct gsc_err *err)
{
	FILE *f;
	int rc = gsc_input_open(path, &f, err);
	if (rc)
		return rc;
	XXH3_state_t *st = XXH3_createState();
	if (!st) {
		fclose(f);
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	}
	XXH3_128bits_reset(st);
	unsigned char buf[65536];
	size_t got;
	while ((got = fread(buf, 1, sizeof buf, f)) > 0)
		XXH3_128bits_update(st, buf, got);
	int bad = ferror(f);
	fclose(f);
	XXH128_canonical_t c;
	XXH128_canonicalFromHash(&c, XXH3_128bits_digest(st));
	XXH3_freeState(st);
	if (bad)
		return gsc_err_set(err, GSC_EIO, "%s: read error", path);
	memcpy(hash, c.digest, 16);
	return 0;
}

int
gsc_index_lookup(struct gsc_index *ix, const char *name, const uint8_t hash[16],
		 enum gsc_index_state *state)
{
	sqlite3_stmt *st = NULL;
	int src = sqlite3_prepare_v2(ix->db, "SELECT hash FROM shape WHERE name = ?",
				     -1, &st, NULL);
	if (src != SQLITE_OK)
		return ix_sqlite(ix, src, "cannot read");
	sqlite3_bind_text(st, 1, name, -1, SQLITE_STATIC);
	src = sqlite3_step(st);
	*state = GSC_INDEX_ABSENT;
	if (src == SQLITE_ROW) {
		const void *h = sqlite3_column_blob(st, 0);
		*state = h && sqlite3_column_bytes(st, 0) == 16 && !memcmp(h, hash, 16)
				 ? GSC_INDEX_SAME
				 : GSC_INDEX_CHANGED;
		src = SQLITE_DONE;
	}
	sqlite3_finalize(st);
	return src == SQLITE_DONE ? 0 : ix_sqlite(ix, src, "cannot read");
}

int
ix_row_encode(const struct gsc_desc_opts *params, const struct gsc_contour *c,
	      const struct gsc_desc *d, struct ix_row *r, struct gsc_err *err)
{
	memset(r, 0, sizeof *r);
	/* dim and form too: a ring descriptor can pool to the length of a
	 * two-sided one, and would then pass the pooled-length check. */
	if (d->kind != params->kind || d->form != params->form ||
	    d->dim != gsc_desc_opts_dim(params) ||
	    (params->n_points && d->n != params->n_points) ||
	    gsc_desc_pool_dim_with(d, params->pooling) != gsc_desc_opts_pool_dim(params))
		return gsc_err_set(err, GSC_EPARAM,
				   "descriptor does not match the store's parameters");
	size_t pd = gsc_desc_pool_dim_with(d, params->pooling);
	r->np = pd;
	r->pooled = malloc(pd * sizeof *r->pooled);
	int rc = 0;
	if (!r->pooled || blob_contour_pack(c, &r->contour, &r->nc) ||
	    blob_desc_pack(d, &r->desc, &r->nd))
		rc = gsc_err_set(err, GSC_ENOMEM, "out of memory");
	else {
		/* Pooled from the descriptor as stored (the compact layout
		 * rounds its first part), so that the prefilter and the rerank
		 * see one descriptor. */
		struct gsc_desc *back = NULL;
		if (!(rc = blob_desc_decode(r->desc, r->nd, &back, err)))
			rc = gsc_desc_pool_with(back, params->pooling, r->pooled, err);
		gsc_desc_free(back);
	}
	if (rc)
		ix_row_free(r);
	return rc;
}

void
ix_row_free(struct ix_row *r)
{
	free(r->contour);
	free(r->desc);
	free(r->pooled);
	memset(r, 0, sizeof *r);
}

int
ix_row_put(struct gsc_index *ix, const char *name, const char *path,
	   const char *label, const uint8_t hash[16], const struct ix_row *r)
{
	int src, rc = 0;
	if (r->np != ix->pooled_dim)
		return ix_fail(ix, GSC_EPARAM, "%s: descriptor of another kind", name);
	/* Encoded here, as this store writes them: a rebuild by another
	 * process can have moved its schema since the row was made. */
	size_t np = blob_pooled_bytes(ix->schema, r->np);
	unsigned char *pooled = malloc(np);
	if (!pooled)
		return ix_fail(ix, GSC_ENOMEM, "out of memory");
	blob_pooled_encode(r->pooled, r->np, ix->schema, pooled);
	if (!ix->put_stmt)
		src = sqlite3_prepare_v2(ix->db,
				 "INSERT INTO shape(name, path, label, hash, contour, desc, pooled, added)"
				 " VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)"
				 " ON CONFLICT(name) DO UPDATE SET path = ?2, label = coalesce(?3, label),"
				 " hash = ?4, contour = ?5, desc = ?6, pooled = ?7, added = ?8",
				 -1, &ix->put_stmt, NULL);
	else
		src = SQLITE_OK;
	sqlite3_stmt *st = ix->put_stmt;
	if (src == SQLITE_OK) {
		sqlite3_bind_text(st, 1, name, -1, SQLITE_STATIC);
		sqlite3_bind_text(st, 2, path ? path : name, -1, SQLITE_STATIC);
		if (label)
			sqlite3_bind_text(st, 3, label, -1, SQLITE_STATIC);
		sqlite3_bind_blob(st, 4, hash, 16, SQLITE_STATIC);
		sqlite3_bind_blob(st, 5, r->contour, (int)r->nc, SQLITE_STATIC);
		sqlite3_bind_blob(st, 6, r->desc, (int)r->nd, SQLITE_STATIC);
		sqlite3_bind_blob(st, 7, pooled, (int)np, SQLITE_STATIC);
		sqlite3_bind_int64(st, 8, (sqlite3_int64)time(NULL));
		src = sqlite3_step(st);
		src = src == SQLITE_DONE ? SQLITE_OK : src;
		sqlite3_reset(st);
		sqlite3_clear_bindings(st);
	}
	free(pooled);
	if (src != SQLITE_OK)
		rc = ix_sqlite(ix, src, "cannot store a shape");
	else
		store_changed(ix);
	return rc;
}

/* Writes one shape row (insert or replace by name). */
static int
store_write(struct gsc_index *ix, const char *name, const char *path,
	    const char *label, const uint8_t hash[16],
	    const struct gsc_contour *c, const struct gsc_desc *d)
{
	struct gsc_err e;
	struct ix_row r;
	int rc = ix_row_encode(&ix->params, c, d, &r, &e);
	if (rc)
		return ix_fail(ix, rc, "%s: %s", name, e.msg);
	rc = ix_row_put(ix, name, path, label, hash, &r);
	ix_row_free(&r);
	return rc;
}

int
gsc_index_put(struct gsc_index *ix, const char *name, const char *path,
	      const char *label, const uint8_t hash[16],
	      const struct gsc_contour *c, const struct gsc_desc *d)
{
	int own, rc = store_tx_begin(ix, &own);
	if (rc)
		return rc;
	rc = store_write(ix, name, path, label, hash, c, d);
	return store_tx_end(ix, own, rc);
}

/* Runs one UPDATE or DELETE by name (label bound first when given) in a
 * transaction of its own unless the caller has one. */
static int
store_change_by_name(struct gsc_index *ix, const char *sql, const char *name,
		     int with_label, const char *label, const char *what)
{
	sqlite3_stmt *st = NULL;
	int own, rc = store_tx_begin(ix, &own);
	if (rc)
		return rc;
	int src = sqlite3_prepare_v2(ix->db, sql, -1, &st, NULL);
	if (src == SQLITE_OK) {
		if (with_label && label)
			sqlite3_bind_text(st, 1, label, -1, SQLITE_STATIC);
		sqlite3_bind_text(st, with_label ? 2 : 1, name, -1, SQLITE_STATIC);
		src = sqlite3_step(st);
	}
	sqlite3_finalize(st);
	if (src != SQLITE_DONE)
		rc = ix_sqlite(ix, src, what);
	else if (sqlite3_changes(ix->db) == 0)
		rc = ix_fail(ix, GSC_ENOTFOUND, "%s: no shape named '%s'", ix->path, name);
	else
		store_changed(ix);
	return store_tx_end(ix, own, rc);
}

int
gsc_index_set_label(struct gsc_index *ix, const char *name, const char *label)
{
	return store_change_by_name(ix, "UPDATE shape SET label = ? WHERE name = ?", name,
				    1, label, "cannot write a label");
}

int
gsc_index_remove(struct gsc_index *ix, const char *name)
{
	return store_change_by_name(ix, "DELETE FROM shape WHERE name = ?", name, 0, NULL,
				    "cannot remove");
}

void
gsc_index_shape_free(struct gsc_index_shape *s)
{
	if (!s)
		return;
	free(s->name);
	free(s->path);
	free(s->label);
	gsc_contour_free(s->contour);
	gsc_desc_free(s->desc);
	free(s);
}

/* Columns: id, name, path, label, hash, contour?, desc?. */
static int
store_row(struct gsc_index *ix, sqlite3_stmt *st, unsigned what,
	  struct gsc_index_shape **out)
{
	struct gsc_err e;
	struct gsc_index_shape *s = calloc(1, sizeof *s);
	int rc = 0;
	*out = NULL;
	if (!s)
		return ix_fail(ix, GSC_ENOMEM, "out of memory");
	s->id = sqlite3_column_int64(st, 0);
	const char *name = (const char *)sqlite3_column_text(st, 1);
	const char *path = (const char *)sqlite3_column_text(st, 2);
	const char *label = (const char *)sqlite3_column_text(st, 3);
	s->name = strdup(name ? name : "");
	s->path = strdup(path ? path : "");
	s->label = label ? strdup(label) : NULL;
	if (!s->name || !s->path || (label && !s->label)) {
		rc = ix_fail(ix, GSC_ENOMEM, "out of memory");
		goto out;
	}
	if (sqlite3_column_bytes(st, 4) == 16)
		memcpy(s->hash, sqlite3_column_blob(st, 4), 16);
	if ((what & GSC_GET_CONTOUR) &&
	    (rc = blob_contour_decode(sqlite3_column_blob(st, 5),
				      (size_t)sqlite3_column_bytes(st, 5),
				      &s->contour, &e))) {
		ix_fail(ix, rc, "%s: shape '%s': %s; " IX_REMEDY_CONTOUR, ix->path,
			s->name, e.msg);
		goto out;
	}
	if ((what & GSC_GET_DESC) &&
	    (rc = blob_desc_decode(sqlite3_column_blob(st, 6),
				   (size_t)sqlite3_column_bytes(st, 6), &s->desc, &e))) {
		ix_fail(ix, rc, "%s: shape '%s': %s; " IX_REMEDY_DESC, ix->path, s->name,
			e.msg);
		goto out;
	}
out:
	if (rc)
		gsc_index_shape_free(s);
	else
		*out = s;
	return rc;
}

static const char store_cols[] = "SELECT id, name, path, label, hash, contour, desc FROM shape";

static int
store_get(struct gsc_index *ix, const char *name, int64_t id, unsigned what,
	  struct gsc_index_shape **out)
{
	char sql[256];
	sqlite3_stmt *st = NULL;
	int rc = 0;
	snprintf(sql, sizeof sql, "%s WHERE %s = ?", store_cols, name ? "name" : "id");
	int src = sqlite3_prepare_v2(ix->db, sql, -1, &st, NULL);
	*out = NULL;
	if (src != SQLITE_OK)
		return ix_sqlite(ix, src, "cannot read");
	if (name)
		sqlite3_bind_text(st, 1, name, -1, SQLITE_STATIC);
	else
		sqlite3_bind_int64(st, 1, id);
	src = sqlite3_step(st);
	if (src == SQLITE_ROW)
		rc = store_row(ix, st, what, out);
	else if (src == SQLITE_DONE)
		rc = name ? ix_fail(ix, GSC_ENOTFOUND, "%s: no shape named '%s'", ix->path, name)
			  : ix_fail(ix, GSC_ENOTFOUND, "%s: no shape with id %lld",
				    ix->path, (long long)id);
	else
		rc = ix_sqlite(ix, src, "cannot read");
	sqlite3_finalize(st);
	return rc;
}

int
gsc_index_get(struct gsc_index *ix, const char *name, unsigned what,
	      struct gsc_index_shape **out)
{
	return store_get(ix, name, 0, what, out);
}

int
gsc_index_get_id(struct gsc_index *ix, int64_t id, unsigned what,
		 struct gsc_index_shape **out)
{
	return store_get(ix, NULL, id, what, out);
}

int
gsc_index_foreach(struct gsc_index *ix, unsigned what,
		  int (*cb)(const struct gsc_index_shape *s, void *ctx), void *ctx)
{
	char sql[256];
	sqlite3_stmt *st = NULL;
	int rc = 0, src;
	snprintf(sql, sizeof sql, "%s ORDER BY name", store_cols);
	if ((src = sqlite3_prepare_v2(ix->db, sql, -1, &st, NULL)) != SQLITE_OK)
		return ix_sqlite(ix, src, "cannot read");
	while ((src = sqlite3_step(st)) == SQLITE_ROW) {
		struct gsc_index_shape *s;
		if ((rc = store_row(ix, st, what, &s)))
			break;
		rc = cb(s, ctx);
		gsc_index_shape_free(s);
		if (rc)
			break;
	}
	if (!rc && src != SQLITE_DONE)
		rc = ix_sqlite(ix, src, "cannot read");
	sqlite3_finalize(st);
	return rc;
}

static int64_t
store_file_size(const char *path, const char *suffix)
{
	char buf[4096];
	struct stat sb;
	snprintf(buf, sizeof buf, "%s%s", path, suffix);
	return stat(buf, &sb) == 0 ? (int64_t)sb.st_size : 0;
}

int
gsc_index_info(struct gsc_index *ix, struct gsc_index_info *out)
{
	int64_t v;
	int rc;
	memset(out, 0, sizeof *out);
	if ((rc = store_int(ix, "SELECT count(*) FROM shape", &v)))
		return rc;
	out->shapes = (size_t)v;
	if ((rc = store_int(ix, "SELECT count(label) FROM shape", &v)))
		return rc;
	out->labelled = (size_t)v;
	if ((rc = store_int(ix, "SELECT count(DISTINCT label) FROM shape", &v)))
		return rc;
	out->classes = (size_t)v;
	if ((rc = store_int(ix, "SELECT coalesce(sum(length(desc)), 0) FROM shape", &v)))
		return rc;
	out->desc_bytes = v;
	if ((rc = store_int(ix, "PRAGMA user_version", &v)))
		return rc;
	out->schema = (int)v;
	if ((rc = ix_generation(ix, &out->generation)))
		return rc;
	out->db_bytes = store_file_size(ix->path, "") + store_file_size(ix->path, "-wal");
	out->prefilter_bytes = store_file_size(ix->path, ".flann");
	out->points = ix->params.n_points;
	out->dim = gsc_desc_opts_dim(&ix->params);
	out->pooled_dim = ix->pooled_dim;
	gsc_desc_opts_format(&ix->params, out->params, sizeof out->params);
	return 0;
}

int
gsc_index_rebuild(struct gsc_index *ix, const struct gsc_desc_opts *params,
		  gsc_progress_fn progress, void *ctx)
{
	struct gsc_err e;
	sqlite3_stmt *st = NULL;
	int rc, src;
	int64_t total;
	if ((rc = gsc_desc_opts_check(params, &e)))
		return ix_fail(ix, rc, "%s", e.msg);
	if ((rc = store_int(ix, "SELECT count(*) FROM shape", &total)) ||
	    (rc = gsc_index_begin(ix)))
		return rc;
	struct gsc_desc_opts old = ix->params;
	size_t old_pd = ix->pooled_dim;
	int old_schema = ix->schema;
	ix->params = *params;
	ix->pooled_dim = gsc_desc_opts_pool_dim(params);
	/* Every row is written again, so in this version's layout. */
	if ((rc = ix_schema_set(ix, STORE_VERSION)))
		goto out;
	src = sqlite3_prepare_v2(ix->db,
				 "SELECT id, name, path, label, hash, contour, desc FROM shape ORDER BY id",
				 -1, &st, NULL);
	if (src != SQLITE_OK) {
		rc = ix_sqlite(ix, src, "cannot read");
		goto out;
	}
	size_t done = 0;
	while ((src = sqlite3_step(st)) == SQLITE_ROW) {
		struct gsc_index_shape *s;
		struct gsc_desc *d = NULL;
		if ((rc = store_row(ix, st, GSC_GET_CONTOUR, &s)))
			goto out;
		if ((rc = gsc_desc_compute(s->contour, params, &d, &e))) {
			ix_fail(ix, rc, "%s: shape '%s': %s", ix->path, s->name, e.msg);
			gsc_index_shape_free(s);
			goto out;
		}
		rc = store_write(ix, s->name, s->path, s->label, s->hash, s->contour, d);
		gsc_desc_free(d);
		gsc_index_shape_free(s);
		if (rc)
			goto out;
		done++;
		if (progress && progress(done, (size_t)total, ctx)) {
			rc = ix_fail(ix, GSC_EINTR, "%s: rebuild interrupted; nothing changed",
				     ix->path);
			goto out;
		}
	}
	if (src != SQLITE_DONE) {
		rc = ix_sqlite(ix, src, "cannot read");
		goto out;
	}
	char buf[1024], pd[32];
	gsc_desc_opts_format(params, buf, sizeof buf);
	snprintf(pd, sizeof pd, "%zu", ix->pooled_dim);
	if ((rc = ix_meta_set(ix, "params", buf)) ||
	    (rc = ix_meta_set(ix, "pooled_dim", pd)))
		goto out;
	/* The graph's costs were of the old descriptors. */
	if ((rc = store_exec(ix, "DELETE FROM meta WHERE key IN ('graph', 'graph_generation', 'graph_job', 'graph_collection');"
				 "DROP TABLE IF EXISTS graph;")))
		goto out;
	store_changed(ix);
	sqlite3_finalize(st);
	st = NULL;
	/* A failed commit leaves the store as it was: so must the handle. */
	if (!(rc = gsc_index_commit(ix)))
		return 0;
out:
	sqlite3_finalize(st);
	ix_rollback(ix);
	ix->params = old;
	ix->pooled_dim = old_pd;
	ix->schema = old_schema;
	return rc;
}
