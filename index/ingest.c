/* ingest.c: image folders into the store.  A plan (gsc_ingest_plan) walks
 * the inputs, names every image file by its path under the folder given,
 * sorts the names, refuses two files of one name, and reads the labels; it
 * touches no store.  A plan of one shard (gsc_ingest_opts.shards) drops the
 * files whose name is of another shard (gsc_index_shard_of, shard.c)
 * before anything is read.  gsc_index_ingest then hashes the files over the
 * threads (a rerun over an unchanged folder costs a parallel read), and
 * for those that are new or changed runs the pipeline: the workers trace
 * the contour, compute the descriptor, pool it and encode the row's BLOBs
 * (ix_row_encode), at most INGEST_AHEAD files ahead of the writer; the one
 * writer looks each name up again inside its transaction (another build
 * may have stored it meanwhile) and inserts, in transactions of
 * INGEST_BATCH rows, so a kill loses at most the batch in flight. */
#include <dirent.h>
#include <errno.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "gsc-io.h"
#include "index-priv.h"

#define INGEST_AHEAD 256
#define INGEST_BATCH 64

struct ingest_file {
	char *path, *name;
	dev_t dev;
	ino_t ino;
	const char *label;
	uint8_t hash[16];
	/* Filled by the workers. */
	struct ix_row row;
	int rc;
	char msg[600];
};

struct gsc_ingest {
	struct gsc_ingest_opts o;
	struct ingest_file *f;
	size_t n, cap;
	size_t skipped; /* inputs the walk reported and skipped */
	size_t other;   /* image files of other shards, dropped */
	struct gsc_labels *lab;
};

static double
ingest_now(void)
{
	struct timespec t;
	clock_gettime(CLOCK_MONOTONIC, &t);
	return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* Reports a skipped input through the caller's callback. */
static void
ingest_warn(const struct gsc_ingest *in, const char *fmt, ...)
#ifdef __GNUC__
	__attribute__((format(printf, 2, 3)))
#endif
	;
static void
ingest_warn(const struct gsc_ingest *in, const char *fmt, ...)
{
	char msg[1024];
	va_list ap;
	va_start(ap, fmt);
	vsnprintf(msg, sizeof msg, fmt, ap);
	va_end(ap);
	if (in->o.warn)
		in->o.warn(msg, in->o.ctx);
}

/* ---- the walk */

static int
files_add(struct gsc_ingest *in, const char *path, const char *name, const struct stat *sb)
{
	if (in->n == in->cap) {
		size_t nc = in->cap ? 2 * in->cap : 256;
		struct ingest_file *nf = realloc(in->f, nc * sizeof *nf);
		if (!nf)
			return GSC_ENOMEM;
		in->f = nf;
		in->cap = nc;
	}
	struct ingest_file *f = &in->f[in->n];
	memset(f, 0, sizeof *f);
	f->path = strdup(path);
	f->name = strdup(name);
	f->dev = sb->st_dev;
	f->ino = sb->st_ino;
	if (!f->path || !f->name) {
		free(f->path);
		free(f->name);
		return GSC_ENOMEM;
	}
	in->n++;
	return 0;
}

static int
image_ext(const char *name)
{
	static const char *const ext[] = {".png", ".gif", ".jpg", ".jpeg", ".tif",
					  ".tiff", ".bmp", ".webp", ".pgm", ".pbm",
					  ".ppm", ".pnm", NULL};
	size_t len = strlen(name);
	for (size_t i = 0; ext[i]; i++) {
		size_t el = strlen(ext[i]);
		if (len > el && !strcasecmp(name + len - el, ext[i]))
			return 1;
	}
	return 0;
}

/* The folders on the way down from the folder given, to recognise a
 * symbolic link back up (a loop) by device and inode. */
struct walk_up {
	dev_t dev;
	ino_t ino;
	const struct walk_up *up;
};

static void
walk_skip(struct gsc_ingest *in, const char *path, const char *why)
{
	ingest_warn(in, "%s: %s (skipped)", path, why);
	in->skipped++;
}

/* Walks dir recursively (symbolic links followed); names are relative to
 * the folder given.  Image files are taken; special files (FIFOs, devices,
 * sockets), dangling links and links that loop back up are reported and
 * skipped; other files are ignored. */
static int
files_walk(struct gsc_ingest *in, const char *dir, const char *rel, const struct walk_up *up)
{
	DIR *d = opendir(dir);
	if (!d) {
		char why[256];
		snprintf(why, sizeof why, "cannot open: %s", strerror(errno));
		walk_skip(in, dir, why);
		return 0;
	}
	struct dirent *e;
	int rc = 0;
	while (!rc && (e = readdir(d))) {
		if (e->d_name[0] == '.')
			continue;
		char path[4096], name[4096];
		struct stat sb;
		int lp = snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
		int ln = snprintf(name, sizeof name, "%s%s%s", rel, *rel ? "/" : "", e->d_name);
		if (lp < 0 || ln < 0 || (size_t)lp >= sizeof path || (size_t)ln >= sizeof name) {
			walk_skip(in, dir, "a path under it is too long");
			continue;
		}
		if (stat(path, &sb)) {
			walk_skip(in, path, errno == ELOOP    ? "a symbolic link loop"
					    : errno == ENOENT ? "a dangling symbolic link"
							      : strerror(errno));
			continue;
		}
		if (S_ISDIR(sb.st_mode)) {
			int loop = 0;
			for (const struct walk_up *u = up; u && !loop; u = u->up)
				loop = u->dev == sb.st_dev && u->ino == sb.st_ino;
			if (loop) {
				walk_skip(in, path, "a symbolic link back to a folder above it");
				continue;
			}
			struct walk_up here = {sb.st_dev, sb.st_ino, up};
			rc = files_walk(in, path, name, &here);
		} else if (S_ISREG(sb.st_mode)) {
			if (image_ext(e->d_name))
				rc = files_add(in, path, name, &sb);
		} else {
			char why[64];
			snprintf(why, sizeof why, "is %s", gsc_file_kind((unsigned)sb.st_mode));
			walk_skip(in, path, why);
		}
	}
	closedir(d);
	return rc;
}

static int
files_cmp(const void *a, const void *b)
{
	return strcmp(((const struct ingest_file *)a)->name,
		      ((const struct ingest_file *)b)->name);
}

void
gsc_ingest_free(struct gsc_ingest *in)
{
	if (!in)
		return;
	for (size_t i = 0; i < in->n; i++) {
		free(in->f[i].path);
		free(in->f[i].name);
		ix_row_free(&in->f[i].row);
	}
	free(in->f);
	gsc_labels_free(in->lab);
	free(in);
}

int
gsc_ingest_plan(char *const *paths, size_t n, const struct gsc_ingest_opts *o,
		struct gsc_ingest **out, struct gsc_err *err)
{
	*out = NULL;
	struct gsc_ingest *in = calloc(1, sizeof *in);
	if (!in)
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	if (o)
		in->o = *o;
	int rc = 0;
	if (in->o.shards && (in->o.shards > GSC_SHARDS_MAX || in->o.shard >= in->o.shards)) {
		rc = gsc_err_set(err, GSC_ERANGE, "shard %u of %u: expected a shard from 0 to N-1 "
				 "of N from 1 to %d", in->o.shard, in->o.shards, GSC_SHARDS_MAX);
		goto fail;
	}
	if (in->o.labels && (rc = gsc_labels_load(in->o.labels, &in->lab, err)))
		goto fail;
	for (size_t i = 0; i < n; i++) {
		struct stat sb;
		if (stat(paths[i], &sb)) {
			walk_skip(in, paths[i], strerror(errno));
			continue;
		}
		if (S_ISDIR(sb.st_mode)) {
			struct walk_up top = {sb.st_dev, sb.st_ino, NULL};
			rc = files_walk(in, paths[i], "", &top);
		} else if (!S_ISREG(sb.st_mode)) {
			char why[64];
			snprintf(why, sizeof why, "is %s", gsc_file_kind((unsigned)sb.st_mode));
			walk_skip(in, paths[i], why);
		} else {
			const char *base = strrchr(paths[i], '/');
			rc = files_add(in, paths[i], base ? base + 1 : paths[i], &sb);
		}
		if (rc) {
			gsc_err_set(err, rc, "out of memory");
			goto fail;
		}
	}
	/* One shard only: the others' files are dropped before anything is
	 * read, so that each machine of a sharded build reads its own. */
	if (in->o.shards) {
		size_t kept = 0;
		for (size_t i = 0; i < in->n; i++) {
			if (gsc_index_shard_of(in->f[i].name, in->o.shards) == in->o.shard) {
				in->f[kept++] = in->f[i];
			} else {
				free(in->f[i].path);
				free(in->f[i].name);
				in->other++;
			}
		}
		in->n = kept;
	}
	if (in->n)
		qsort(in->f, in->n, sizeof *in->f, files_cmp);
	/* Two inputs of one name would be one row: the same file given twice
	 * is kept once, two different files are refused. */
	size_t kept = 0;
	for (size_t i = 0; i < in->n; i++) {
		struct ingest_file *f = &in->f[i];
		if (kept && !strcmp(in->f[kept - 1].name, f->name)) {
			struct ingest_file *g = &in->f[kept - 1];
			if (g->dev == f->dev && g->ino == f->ino) {
				free(f->path);
				free(f->name);
				continue;
			}
			rc = gsc_err_set(err, GSC_EINVAL,
					 "two inputs are both named '%s': %s and %s (a shape is "
					 "named by its path relative to the folder given, or by its "
					 "base name for a file given alone)",
					 f->name, g->path, f->path);
			for (size_t k = i; k < in->n; k++) {
				free(in->f[k].path);
				free(in->f[k].name);
			}
			in->n = kept;
			goto fail;
		}
		in->f[kept++] = *f;
	}
	in->n = kept;
	for (size_t i = 0; i < in->n; i++)
		in->f[i].label = gsc_labels_find(in->lab, in->f[i].name);
	*out = in;
	return 0;
fail:
	gsc_ingest_free(in);
	return rc;
}

size_t
gsc_ingest_count(const struct gsc_ingest *in)
{
	return in->n;
}

size_t
gsc_ingest_skipped(const struct gsc_ingest *in)
{
	return in->skipped;
}

size_t
gsc_ingest_other(const struct gsc_ingest *in)
{
	return in->other;
}

/* ---- threads */

static size_t
ingest_jobs(size_t jobs)
{
	if (!jobs) {
		long n = sysconf(_SC_NPROCESSORS_ONLN);
		jobs = n > 0 ? (size_t)n : 1;
	}
	return jobs < 256 ? jobs : 256;
}

/* Hashes the files over the threads. */
struct hash_job {
	struct gsc_ingest *in;
	size_t next;
	pthread_mutex_t mu;
};

static void *
hash_run(void *arg)
{
	struct hash_job *h = arg;
	for (;;) {
		pthread_mutex_lock(&h->mu);
		size_t i = h->next++;
		pthread_mutex_unlock(&h->mu);
		if (i >= h->in->n)
			break;
		struct ingest_file *f = &h->in->f[i];
		struct gsc_err e;
		f->rc = gsc_index_hash_file(f->path, f->hash, &e);
		if (f->rc)
			snprintf(f->msg, sizeof f->msg, "%s", e.msg);
	}
	return NULL;
}

static void
hash_all(struct gsc_ingest *in, size_t jobs)
{
	struct hash_job h = {.in = in};
	pthread_t th[256];
	size_t started = 0;
	pthread_mutex_init(&h.mu, NULL);
	for (size_t t = 0; t < jobs; t++)
		if (pthread_create(&th[t], NULL, hash_run, &h) == 0)
			started++;
	if (!started)
		hash_run(&h);
	for (size_t t = 0; t < started; t++)
		pthread_join(th[t], NULL);
	pthread_mutex_destroy(&h.mu);
}

/* The workers take the files in order, at most INGEST_AHEAD ahead of the
 * one being written, so that computing and writing overlap while memory
 * stays bounded. */
struct work {
	struct ingest_file **f;
	unsigned char *ready;
	size_t n, next, written;
	int stop;
	const struct gsc_desc_opts *params;
	const struct gsc_load_opts *load;
	pthread_mutex_t mu;
	pthread_cond_t more, done;
};

static void
work_one(const struct work *w, struct ingest_file *f)
{
	struct gsc_err e;
	struct gsc_contour *c = NULL;
	struct gsc_desc *d = NULL;
	/* The loader's messages name the file; the others get its path. */
	if ((f->rc = gsc_contour_load(f->path, w->load, &c, &e)))
		snprintf(f->msg, sizeof f->msg, "%s", e.msg);
	else if ((f->rc = gsc_desc_compute(c, w->params, &d, &e)) ||
		 (f->rc = ix_row_encode(w->params, c, d, &f->row, &e)))
		snprintf(f->msg, sizeof f->msg, "%.200s: %.300s", f->path, e.msg);
	gsc_contour_free(c);
	gsc_desc_free(d);
}

static void *
work_run(void *arg)
{
	struct work *w = arg;
	for (;;) {
		pthread_mutex_lock(&w->mu);
		while (!w->stop && w->next < w->n && w->next >= w->written + INGEST_AHEAD)
			pthread_cond_wait(&w->more, &w->mu);
		size_t i = w->next;
		int quit = w->stop || i >= w->n;
		if (!quit)
			w->next++;
		pthread_mutex_unlock(&w->mu);
		if (quit)
			break;
		work_one(w, w->f[i]);
		pthread_mutex_lock(&w->mu);
		w->ready[i] = 1;
		pthread_cond_broadcast(&w->done);
		pthread_mutex_unlock(&w->mu);
	}
	return NULL;
}

static void
work_wait(struct work *w, size_t i)
{
	pthread_mutex_lock(&w->mu);
	while (!w->ready[i])
		pthread_cond_wait(&w->done, &w->mu);
	pthread_mutex_unlock(&w->mu);
}

static void
work_written(struct work *w, size_t i)
{
	pthread_mutex_lock(&w->mu);
	w->written = i + 1;
	pthread_cond_broadcast(&w->more);
	pthread_mutex_unlock(&w->mu);
}

/* Sets the labels of the unchanged files (todo[k] == NULL marks none) in
 * one transaction. */
static int
ingest_labels(struct gsc_index *ix, struct gsc_ingest *in, const unsigned char *same)
{
	int tx = 0, rc = 0;
	for (size_t i = 0; i < in->n && !rc; i++) {
		if (!same[i] || !in->f[i].label)
			continue;
		if (!tx && (rc = gsc_index_begin(ix)) == 0)
			tx = 1;
		if (!rc)
			rc = gsc_index_set_label(ix, in->f[i].name, in->f[i].label);
	}
	if (tx && !rc)
		rc = gsc_index_commit(ix);
	if (tx && rc)
		ix_rollback(ix);
	return rc;
}

int
gsc_index_ingest(struct gsc_index *ix, struct gsc_ingest *in, struct gsc_ingest_stats *st)
{
	struct gsc_ingest_stats s = {0};
	double t0 = ingest_now();
	int rc = 0;
	s.skipped = in->skipped;
	s.other = in->other;
	if ((rc = gsc_index_check(ix))) {
		char keep[sizeof ix->msg];
		snprintf(keep, sizeof keep, "%s", ix->msg);
		ix_fail(ix, rc, "%.480s; nothing written", keep);
		if (st)
			*st = s;
		return rc;
	}
	struct gsc_desc_opts params;
	gsc_index_params(ix, &params);
	size_t jobs = ingest_jobs(in->o.jobs), ntodo = 0;
	struct ingest_file **todo = malloc((in->n ? in->n : 1) * sizeof *todo);
	unsigned char *same = calloc(in->n ? in->n : 1, 1);
	struct work w = {.params = &params, .load = &in->o.load};
	pthread_t th[256];
	size_t started = 0;
	if (!todo || !same) {
		rc = ix_fail(ix, GSC_ENOMEM, "out of memory");
		goto out;
	}
	/* Hash every file; the unchanged ones are done already, but for
	 * their labels. */
	hash_all(in, jobs);
	s.hash_seconds = ingest_now() - t0;
	for (size_t i = 0; i < in->n; i++) {
		struct ingest_file *f = &in->f[i];
		enum gsc_index_state state;
		if (f->rc) {
			ingest_warn(in, "%s (skipped)", f->msg);
			s.failed++;
			continue;
		}
		if ((rc = gsc_index_lookup(ix, f->name, f->hash, &state)))
			goto out;
		if (state == GSC_INDEX_SAME) {
			same[i] = 1;
			s.same++;
		} else {
			todo[ntodo++] = f;
		}
	}
	if ((rc = ingest_labels(ix, in, same)))
		goto out;
	w.f = todo;
	w.n = ntodo;
	if (!(w.ready = calloc(ntodo ? ntodo : 1, 1))) {
		rc = ix_fail(ix, GSC_ENOMEM, "out of memory");
		goto out;
	}
	pthread_mutex_init(&w.mu, NULL);
	pthread_cond_init(&w.more, NULL);
	pthread_cond_init(&w.done, NULL);
	for (size_t t = 0; t < jobs && ntodo; t++)
		if (pthread_create(&th[t], NULL, work_run, &w) == 0)
			started++;
	if (!started && ntodo) {
		rc = ix_fail(ix, GSC_ENOMEM, "cannot start a thread");
		goto out_threads;
	}
	int in_tx = 0;
	for (size_t at = 0; at < ntodo; at++) {
		struct ingest_file *f = todo[at];
		work_wait(&w, at);
		if (!in_tx) {
			if ((rc = gsc_index_begin(ix)))
				break;
			in_tx = 1;
		}
		/* Looked up again inside the write transaction: another build
		 * may have stored the file meanwhile, and the counts are of the
		 * rows this one writes. */
		enum gsc_index_state now = GSC_INDEX_ABSENT;
		if (f->rc) {
			ingest_warn(in, "%s (skipped)", f->msg);
			s.failed++;
		} else if ((rc = gsc_index_lookup(ix, f->name, f->hash, &now))) {
			break;
		} else if (now == GSC_INDEX_SAME) {
			if (f->label && (rc = gsc_index_set_label(ix, f->name, f->label)))
				break;
			s.same++;
		} else if ((rc = ix_row_put(ix, f->name, f->path, f->label, f->hash, &f->row))) {
			break;
		} else if (now == GSC_INDEX_CHANGED) {
			s.changed++;
		} else {
			s.added++;
		}
		ix_row_free(&f->row);
		work_written(&w, at);
		if ((at + 1) % INGEST_BATCH == 0 || at + 1 == ntodo) {
			if ((rc = gsc_index_commit(ix)))
				break;
			in_tx = 0;
			if (in->o.progress && in->o.progress(at + 1, ntodo, in->o.ctx)) {
				rc = ix_fail(ix, GSC_EINTR,
					     "%s: interrupted: %zu shapes stored; run the same "
					     "command again to resume",
					     ix->path, s.added + s.changed);
				break;
			}
		}
	}
	if (rc && in_tx)
		ix_rollback(ix);
out_threads:
	pthread_mutex_lock(&w.mu);
	w.stop = 1;
	pthread_cond_broadcast(&w.more);
	pthread_mutex_unlock(&w.mu);
	for (size_t t = 0; t < started; t++)
		pthread_join(th[t], NULL);
	pthread_mutex_destroy(&w.mu);
	pthread_cond_destroy(&w.more);
	pthread_cond_destroy(&w.done);
	/* Rows computed but not written (a stop) are dropped. */
	for (size_t i = 0; i < ntodo; i++)
		ix_row_free(&todo[i]->row);
	if (!rc) {
		int rebuilt;
		double tp = ingest_now();
		rc = gsc_index_prefilter_sync(ix, &rebuilt);
		s.prefilter_seconds = ingest_now() - tp;
	}
out:
	free(w.ready);
	free(todo);
	free(same);
	s.seconds = ingest_now() - t0;
	if (st)
		*st = s;
	return rc;
}
