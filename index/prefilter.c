/* prefilter.c: the FLANN index over the pooled descriptors that picks the
 * candidates a query reranks, and the stamp that decides whether the index
 * file beside the store can be trusted.
 *
 * PATH.flann beside the store PATH is FLANN's own saved kd-forest
 * (flann_save_index_float).  Its stamp is kept in the store, meta key
 * "prefilter" (it used to be a file PATH.flann.stamp, which anyone who
 * could damage the index could also rewrite: FLANN's loader is not safe on
 * a crafted file, and aborts on some, so the file is loaded only when its
 * hash matches what the store itself recorded).  The stamp is text, one
 * "key value" per line:
 *                       gsc-prefilter 3
 *                       rows N           shapes indexed
 *                       generation G     meta.generation of the store
 *                       params P         the store's descriptor parameters
 *                       content C        XXH3-128, hex, of every (id as 8
 *                                        bytes LE, pooled BLOB) in id order:
 *                                        what the forest indexes
 *                       flann V          FLANN version that wrote it
 *                       bytes B          size of PATH.flann
 *                       xxh3 H           XXH3-128 of PATH.flann, hex
 * The index is used only if every line matches the store and the file, and
 * if it then finds a few stored vectors at distance 0; otherwise (missing,
 * stale, damaged, another store's) it is rebuilt from the pooled
 * descriptors in memory.  Only a writer (gsc_index_prefilter_sync on a
 * handle opened for writing) saves it: the file is written to a temporary
 * and renamed into place, and the stamp is set in the same transaction
 * (temporaries of killed processes are removed; a kill between the rename
 * and the commit leaves a stamp that matches no file, so a rebuild).  A
 * search that fails falls back to the exact scan.  FLANN's log, which goes
 * to standard output, is silenced.  A store too small to gain from a tree (fewer than
 * PF_SCAN_MAX shapes) is scanned instead.  FLANN's data are the pooled
 * vectors in memory, so memory grows with the store by pooled_dim floats
 * and one id per shape, plus the forest.  The pooled vector is the one of
 * the store's parameters (their pooling, gsc_desc_pool_with): the query
 * pools its descriptor the same way (query.c). */
#include <errno.h>
#include <flann/flann.h>
#include <limits.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <xxhash.h>

#include "index-priv.h"

#define PF_SCAN_MAX 2000
#define PF_TREES 4
#define PF_CHECKS 512

struct ix_prefilter {
	int64_t gen;
	char content[33];  /* hex XXH3-128 of the ids and pooled vectors */
	size_t n, dim;
	int64_t *ids;
	float *data;
	int half;          /* the store writes binary16 (schema 2) */
	flann_index_t fi;
	struct FLANNParameters fp;
};

void
ix_prefilter_free(struct ix_prefilter *pf)
{
	if (!pf)
		return;
	if (pf->fi)
		flann_free_index_float(pf->fi, &pf->fp);
	free(pf->ids);
	free(pf->data);
	free(pf);
}

static void
pf_hex(const XXH128_hash_t *h, char hex[33])
{
	XXH128_canonical_t c;
	XXH128_canonicalFromHash(&c, *h);
	for (int i = 0; i < 16; i++)
		snprintf(hex + 2 * i, 3, "%02x", c.digest[i]);
}

/* Size and hex XXH3-128 of the open file f (read from the start). */
static int
pf_hash_stream(FILE *f, char hex[33], long long *bytes)
{
	XXH3_state_t *st = XXH3_createState();
	unsigned char buf[65536];
	size_t got;
	long long n = 0;
	if (!st)
		return -1;
	XXH3_128bits_reset(st);
	rewind(f);
	while ((got = fread(buf, 1, sizeof buf, f)) > 0) {
		XXH3_128bits_update(st, buf, got);
		n += (long long)got;
	}
	XXH128_hash_t h = XXH3_128bits_digest(st);
	XXH3_freeState(st);
	if (ferror(f))
		return -1;
	pf_hex(&h, hex);
	*bytes = n;
	return 0;
}

static void
pf_stamp_text(const struct gsc_index *ix, const struct ix_prefilter *pf,
	      long long bytes, const char *hex, char *buf, size_t cap)
{
	char params[1024];
	gsc_desc_opts_format(&ix->params, params, sizeof params);
	snprintf(buf, cap,
		 "gsc-prefilter 3\nrows %zu\ngeneration %lld\nparams %s\ncontent %s\n"
		 "flann %s\nbytes %lld\nxxh3 %s\n",
		 pf->n, (long long)pf->gen, params, pf->content, FLANN_VERSION_, bytes, hex);
}

/* FLANN logs to standard output by default, which would corrupt the
 * commands' JSON: silenced once per process. */
static pthread_once_t pf_quiet_once = PTHREAD_ONCE_INIT;

static void
pf_quiet(void)
{
	flann_log_verbosity(FLANN_LOG_NONE);
}

/* Whether the forest finds a few stored vectors (spread over the rows) at
 * distance 0: an index of other data, or a damaged one, does not. */
static int
pf_sane(struct ix_prefilter *pf)
{
	size_t probes = pf->n < 8 ? pf->n : 8;
	for (size_t k = 0; k < probes; k++) {
		size_t r = k * (pf->n - 1) / (probes > 1 ? probes - 1 : 1);
		int idx = -1;
		float d = -1;
		struct FLANNParameters fp = pf->fp;
		if (flann_find_nearest_neighbors_index_float(pf->fi, pf->data + r * pf->dim, 1,
							     &idx, &d, 1, &fp) != 0 ||
		    idx < 0 || (size_t)idx >= pf->n || !(d == 0))
			return 0;
	}
	return 1;
}

/* Loads PATH.flann if the store's stamp matches the store and the file; 0
 * on success.  The file is hashed through the descriptor it was opened
 * with, and must still be the same file after FLANN has loaded it by name
 * (a concurrent writer may rename a new one into place). */
static int
pf_load(struct gsc_index *ix, struct ix_prefilter *pf)
{
	char fpath[4200], hex[33], want[2048], got[2048];
	long long bytes;
	struct stat s0, s1;
	snprintf(fpath, sizeof fpath, "%s.flann", ix->path);
	if (ix_meta_get(ix, "prefilter", got, sizeof got))
		return -1;
	FILE *f;
	if (gsc_input_open(fpath, &f, NULL))
		return -1;
	int bad = fstat(fileno(f), &s0) != 0 || pf_hash_stream(f, hex, &bytes);
	fclose(f);
	if (bad)
		return -1;
	pf_stamp_text(ix, pf, bytes, hex, want, sizeof want);
	if (strcmp(want, got))
		return -1;
	pthread_once(&pf_quiet_once, pf_quiet);
	pf->fi = flann_load_index_float(fpath, pf->data, (int)pf->n, (int)pf->dim);
	if (pf->fi && (stat(fpath, &s1) != 0 || s1.st_ino != s0.st_ino ||
		       s1.st_dev != s0.st_dev || !pf_sane(pf))) {
		flann_free_index_float(pf->fi, &pf->fp);
		pf->fi = NULL;
	}
	return pf->fi ? 0 : -1;
}

/* Builds the forest; with save (a writer, inside its transaction), saves
 * it beside the store and its stamp in the store (best effort: a store in
 * a folder we cannot write still gets an index in memory). */
static int
pf_build(struct gsc_index *ix, struct ix_prefilter *pf, int save)
{
	float speedup;
	pthread_once(&pf_quiet_once, pf_quiet);
	pf->fi = flann_build_index_float(pf->data, (int)pf->n, (int)pf->dim,
					 &speedup, &pf->fp);
	if (!pf->fi)
		return ix_fail(ix, GSC_EDB, "%s: cannot build the prefilter index", ix->path);
	if (!save)
		return 0;
	char fpath[4200], ftmp[4300], hex[33], text[2048];
	long long bytes;
	snprintf(fpath, sizeof fpath, "%s.flann", ix->path);
	snprintf(ftmp, sizeof ftmp, "%s.tmp-%ld", fpath, (long)getpid());
	ix_remove_orphans(ix);
	if (flann_save_index_float(pf->fi, ftmp) != 0)
		goto fail;
	FILE *hf;
	if (gsc_input_open(ftmp, &hf, NULL))
		goto fail;
	int hbad = pf_hash_stream(hf, hex, &bytes);
	fclose(hf);
	if (hbad)
		goto fail;
	pf_stamp_text(ix, pf, bytes, hex, text, sizeof text);
	/* The file, then its stamp: the transaction commits after both, and
	 * until then no reader trusts the new file (its hash is not the
	 * stamp's). */
	if (rename(ftmp, fpath))
		goto fail;
	return ix_meta_set(ix, "prefilter", text);
fail:
	unlink(ftmp);
	return 0;
}

/* Reads every (id, pooled) of the store, checking each vector, into a new
 * *out (no forest yet). */
static int
pf_read(struct gsc_index *ix, struct ix_prefilter **out)
{
	int rc = 0;
	struct ix_prefilter *pf = calloc(1, sizeof *pf);
	*out = NULL;
	if (!pf)
		return ix_fail(ix, GSC_ENOMEM, "out of memory");
	pf->dim = ix->pooled_dim;
	pf->half = ix->schema >= 2;
	pf->fp = DEFAULT_FLANN_PARAMETERS;
	pf->fp.algorithm = FLANN_INDEX_KDTREE;
	pf->fp.trees = PF_TREES;
	pf->fp.checks = PF_CHECKS;
	pf->fp.log_level = FLANN_LOG_NONE;
	pf->fp.random_seed = 1;
	pf->fp.cores = 1;
	sqlite3_stmt *st = NULL;
	size_t cap = 0;
	XXH3_state_t *hs = XXH3_createState();
	if (!hs) {
		rc = ix_fail(ix, GSC_ENOMEM, "out of memory");
		goto out;
	}
	XXH3_128bits_reset(hs);
	int src = sqlite3_prepare_v2(ix->db, "SELECT id, pooled, name FROM shape ORDER BY id",
				     -1, &st, NULL);
	if (src != SQLITE_OK) {
		rc = ix_sqlite(ix, src, "cannot read");
		goto out;
	}
	while ((src = sqlite3_step(st)) == SQLITE_ROW) {
		if (pf->n == cap) {
			size_t nc = cap ? 2 * cap : 1024;
			int64_t *ni = realloc(pf->ids, nc * sizeof *ni);
			if (ni)
				pf->ids = ni;
			float *nd = realloc(pf->data, nc * pf->dim * sizeof *nd);
			if (nd)
				pf->data = nd;
			if (!ni || !nd) {
				rc = ix_fail(ix, GSC_ENOMEM, "out of memory");
				goto out;
			}
			cap = nc;
		}
		int64_t id = sqlite3_column_int64(st, 0);
		const void *blob = sqlite3_column_blob(st, 1);
		size_t bytes = (size_t)sqlite3_column_bytes(st, 1);
		pf->ids[pf->n] = id;
		if (blob_pooled_decode(blob, bytes, pf->data + pf->n * pf->dim, pf->dim)) {
			rc = ix_fail(ix, GSC_EFORMAT,
				     "%s: shape '%s': damaged pooled descriptor; " IX_REMEDY_DESC,
				     ix->path, (const char *)sqlite3_column_text(st, 2));
			goto out;
		}
		unsigned char le[8];
		for (int b = 0; b < 8; b++)
			le[b] = (unsigned char)((uint64_t)id >> (8 * b));
		XXH3_128bits_update(hs, le, 8);
		XXH3_128bits_update(hs, blob, bytes);
		pf->n++;
	}
	if (src != SQLITE_DONE) {
		rc = ix_sqlite(ix, src, "cannot read");
		goto out;
	}
	XXH128_hash_t ch = XXH3_128bits_digest(hs);
	pf_hex(&ch, pf->content);
out:
	sqlite3_finalize(st);
	XXH3_freeState(hs);
	if (rc)
		ix_prefilter_free(pf);
	else
		*out = pf;
	return rc;
}

/* Brings ix->pf to the store's current generation; save: a writer in its
 * transaction, which saves a forest it builds. */
static int
pf_refresh(struct gsc_index *ix, int *rebuilt, int save)
{
	int64_t gen;
	int rc;
	*rebuilt = 0;
	if ((rc = ix_generation(ix, &gen)))
		return rc;
	/* Inside a transaction with uncommitted changes the generation on
	 * disk is not yet the one of the data seen here: build in memory,
	 * save nothing, and refresh again next time. */
	int uncommitted = ix->in_tx && ix->dirty;
	if (ix->pf && ix->pf->gen == gen && !uncommitted)
		return 0;
	ix_prefilter_free(ix->pf);
	ix->pf = NULL;
	struct ix_prefilter *pf;
	if ((rc = pf_read(ix, &pf)))
		return rc;
	pf->gen = uncommitted ? -1 : gen;
	if (pf->n >= PF_SCAN_MAX && (uncommitted || pf_load(ix, pf))) {
		*rebuilt = 1;
		if ((rc = pf_build(ix, pf, save && !uncommitted))) {
			ix_prefilter_free(pf);
			return rc;
		}
	}
	ix->pf = pf;
	return 0;
}

int
gsc_index_check(struct gsc_index *ix)
{
	struct ix_prefilter *pf;
	int rc = pf_read(ix, &pf);
	ix_prefilter_free(pf);
	return rc;
}

int
gsc_index_prefilter_sync(struct gsc_index *ix, int *rebuilt)
{
	int r = 0, rc;
	if ((ix->flags & GSC_INDEX_READONLY) || ix->in_tx || ix->in_read) {
		rc = pf_refresh(ix, &r, ix->in_tx && !(ix->flags & GSC_INDEX_READONLY));
	} else {
		/* A writer saves the forest with its stamp, in one
		 * transaction that changes no shape (no generation bump). */
		if (!(rc = gsc_index_begin(ix))) {
			rc = pf_refresh(ix, &r, 1);
			if (rc)
				gsc_index_rollback(ix);
			else
				rc = gsc_index_commit(ix);
		}
	}
	if (rebuilt)
		*rebuilt = r;
	return rc;
}

/* Exact scan: keeps the k nearest by insertion. */
static void
pf_scan(const struct ix_prefilter *pf, const float *q, size_t k, int64_t *ids,
	float *dist, size_t *nk)
{
	for (size_t i = 0; i < pf->n; i++) {
		const float *x = pf->data + i * pf->dim;
		float d = 0;
		for (size_t j = 0; j < pf->dim; j++) {
			float e = x[j] - q[j];
			d += e * e;
		}
		size_t m;
		if (*nk < k) {
			m = (*nk)++;
		} else {
			if (d >= dist[k - 1])
				continue;
			m = k - 1;
		}
		while (m > 0 && dist[m - 1] > d) {
			dist[m] = dist[m - 1];
			ids[m] = ids[m - 1];
			m--;
		}
		dist[m] = d;
		ids[m] = pf->ids[i];
	}
}

/* A query's vector q as the store keeps its own (binary16 since schema
 * 2), into out: a stored shape's own descriptor is then at distance 0,
 * and the distances are those of the vectors as stored. */
static void
pf_as_stored(const struct ix_prefilter *pf, const float *q, float *out)
{
	for (size_t j = 0; j < pf->dim; j++)
		out[j] = pf->half ? blob_pooled_round(q[j]) : q[j];
}

/* The search parameters for k neighbours: the forest must look at many
 * more leaves than it returns, or the last of the k are guesses.  16 k:
 * at 100,000 shapes (the spectral pooling, 30 queries) recall@5 of the
 * default pipeline at K = 320 / 640 was 0.980 / 0.987 with 8 k and 0.987
 * / 0.993 with 16 k, what an exact search of the forest gives (32 k and 64
 * k: the same); 16 k leaves at K = 320 are 5,120 distances of 248
 * floats, 1.3 million multiply-adds, little beside the matching of the K
 * candidates. */
#ifndef PF_CHECKS_PER_K /* -DPF_CHECKS_PER_K=8: the previous search */
#define PF_CHECKS_PER_K 16
#endif

static struct FLANNParameters
pf_search_params(const struct ix_prefilter *pf, size_t k)
{
	struct FLANNParameters fp = pf->fp;
	/* More checks than rows buys nothing (and past INT_MAX would wrap). */
	size_t c = k > pf->n / PF_CHECKS_PER_K ? pf->n : PF_CHECKS_PER_K * k;
	fp.checks = (int)(c > PF_CHECKS ? (c < INT_MAX ? c : INT_MAX) : PF_CHECKS);
	return fp;
}

int
ix_prefilter_query(struct gsc_index *ix, const float *q, size_t k, int64_t *ids,
		   float *dist, size_t *nk)
{
	int rebuilt, rc = pf_refresh(ix, &rebuilt, 0);
	struct ix_prefilter *pf = ix->pf;
	*nk = 0;
	if (rc)
		return rc;
	if (k > pf->n)
		k = pf->n;
	if (!k)
		return 0;
	float *qs = malloc(pf->dim * sizeof *qs);
	int *idx = pf->fi ? malloc(k * sizeof *idx) : NULL;
	if (!qs || (pf->fi && !idx)) {
		free(qs);
		free(idx);
		return ix_fail(ix, GSC_ENOMEM, "out of memory");
	}
	pf_as_stored(pf, q, qs);
	struct FLANNParameters fp = pf_search_params(pf, k);
	if (pf->fi &&
	    flann_find_nearest_neighbors_index_float(pf->fi, qs, 1, idx, dist, (int)k, &fp) != 0) {
		/* A failing index is a missing one: this handle scans from
		 * now on. */
		flann_free_index_float(pf->fi, &pf->fp);
		pf->fi = NULL;
	}
	if (!pf->fi)
		pf_scan(pf, qs, k, ids, dist, nk);
	else
		for (size_t i = 0; i < k; i++) {
			if (idx[i] < 0 || (size_t)idx[i] >= pf->n)
				break;
			ids[i] = pf->ids[idx[i]];
			(*nk)++;
		}
	free(qs);
	free(idx);
	return 0;
}

int
ix_prefilter_query_many(struct gsc_index *ix, const float *q, size_t stride,
			const size_t *rows, size_t nq, size_t k, size_t jobs, int64_t *ids)
{
	int rebuilt, rc = pf_refresh(ix, &rebuilt, 0);
	struct ix_prefilter *pf = ix->pf;
	if (rc)
		return rc;
	for (size_t i = 0; i < nq * k; i++)
		ids[i] = -1;
	size_t kk = k < pf->n ? k : pf->n;
	if (!kk || !nq)
		return 0;
	/* In chunks, so that FLANN's index and distance arrays stay small
	 * beside the caller's (4,096 queries of K = 320: 10 MB). */
	const size_t chunk = 4096;
	size_t m = nq < chunk ? nq : chunk;
	float *qs = malloc(m * pf->dim * sizeof *qs), *dist = malloc(m * kk * sizeof *dist);
	int *idx = malloc(m * kk * sizeof *idx);
	if (!qs || !dist || !idx) {
		free(qs);
		free(dist);
		free(idx);
		return ix_fail(ix, GSC_ENOMEM, "out of memory");
	}
	struct FLANNParameters fp = pf_search_params(pf, kk);
	/* FLANN searches the queries of a call on this many OpenMP threads
	 * (0 would be every core). */
	fp.cores = jobs && jobs <= 256 ? (int)jobs : 0;
	for (size_t r0 = 0; r0 < nq; r0 += m) {
		size_t c = nq - r0 < m ? nq - r0 : m;
		for (size_t r = 0; r < c; r++)
			pf_as_stored(pf, q + (rows ? rows[r0 + r] : r0 + r) * stride, qs + r * pf->dim);
		if (pf->fi && flann_find_nearest_neighbors_index_float(pf->fi, qs, (int)c, idx, dist,
								       (int)kk, &fp) == 0) {
			for (size_t r = 0; r < c; r++)
				for (size_t j = 0; j < kk; j++) {
					int x = idx[r * kk + j];
					ids[(r0 + r) * k + j] =
					    x >= 0 && (size_t)x < pf->n ? pf->ids[x] : -1;
				}
			continue;
		}
		/* No index (a small store), or a failing one, which is then a
		 * missing one as in ix_prefilter_query: the exact scan, one
		 * query at a time. */
		if (pf->fi) {
			flann_free_index_float(pf->fi, &pf->fp);
			pf->fi = NULL;
		}
		for (size_t r = 0; r < c; r++) {
			size_t nk = 0;
			pf_scan(pf, qs + r * pf->dim, kk, ids + (r0 + r) * k, dist, &nk);
			for (size_t j = nk; j < k; j++)
				ids[(r0 + r) * k + j] = -1;
		}
	}
	free(qs);
	free(dist);
	free(idx);
	return 0;
}
