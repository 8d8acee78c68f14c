/* output.c: how the gsc commands write files: every output is checked
 * before any work (it must not be the store, one of its sidecar files, an
 * input or any SQLite database, nor anything but a regular file), then
 * written to an unnamed temporary beside it and renamed over it when
 * complete, so that a failed or killed command leaves the old file or the
 * new one, never a part.  Also the escapes of the text formats: JSON
 * strings are valid UTF-8 whatever the bytes of a name, CSV follows
 * RFC 4180, tab-separated text escapes its separators; and the JSON
 * objects that more than one command writes (a query's results, a
 * correspondence). */
#define _GNU_SOURCE /* O_TMPFILE */
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "cli.h"
#include "gsc-query.h"

/* ---- what an output must not be */

/* The absolute form of path: its folder resolved (symbolic links, "..")
 * and its last name kept, so that a file that does not exist yet still has
 * one.  0 or -1 (the folder does not exist). */
static int
out_abs(const char *path, char *buf, size_t cap)
{
	char dir[PATH_MAX], real[PATH_MAX];
	const char *slash = strrchr(path, '/'), *base = slash ? slash + 1 : path;
	if (slash) {
		size_t n = (size_t)(slash - path);
		if (n >= sizeof dir)
			return -1;
		memcpy(dir, path, n);
		dir[n] = 0;
		if (!n)
			strcpy(dir, "/");
	} else {
		strcpy(dir, ".");
	}
	if (!realpath(dir, real))
		return -1;
	int w = snprintf(buf, cap, "%s/%s", strcmp(real, "/") ? real : "", base);
	return w < 0 || (size_t)w >= cap ? -1 : 0;
}

/* Whether the file at path starts like an SQLite database or its WAL. */
static int
out_is_sqlite(const char *path)
{
	unsigned char h[16];
	FILE *f;
	if (gsc_input_open(path, &f, NULL))
		return 0;
	size_t n = fread(h, 1, sizeof h, f);
	fclose(f);
	if (n == 16 && !memcmp(h, "SQLite format 3", 16))
		return 1;
	/* WAL magic, big-endian 0x377f0682 or 0x377f0683. */
	return n >= 4 && h[0] == 0x37 && h[1] == 0x7f && h[2] == 0x06 &&
	       (h[3] == 0x82 || h[3] == 0x83);
}

static const char *const out_sidecars[] = {"", "-wal", "-shm", "-journal",
					   ".flann", ".flann.stamp", NULL};

int
cli_check_outputs(const char *prog, const char *const *outs, size_t nout,
		  const char *const *ins, size_t nin, const char *store)
{
	char a[PATH_MAX + 64], b[PATH_MAX + 64];
	int stdout_taken = 0;
	for (size_t i = 0; i < nout; i++) {
		const char *o = outs[i];
		struct stat so, si;
		if (!o)
			continue;
		if (!strcmp(o, "-")) {
			if (stdout_taken++) {
				fprintf(stderr, "%s: two outputs to standard output (the results, "
						"or another output, go there)\n", prog);
				return CLI_USAGE;
			}
			continue;
		}
		if (!*o) {
			fprintf(stderr, "%s: an empty output path\n", prog);
			return CLI_USAGE;
		}
		int exists = stat(o, &so) == 0;
		if (exists && !S_ISREG(so.st_mode)) {
			fprintf(stderr, "%s: %s: is %s; an output must be a regular file "
					"(or - for standard output)\n",
				prog, o, gsc_file_kind((unsigned)so.st_mode));
			return CLI_FAIL;
		}
		if (out_abs(o, a, sizeof a)) {
			fprintf(stderr, "%s: %s: cannot create: %s\n", prog, o,
				strerror(errno ? errno : ENOENT));
			return CLI_FAIL;
		}
		for (size_t k = 0; k < i; k++) {
			struct stat sk;
			if (!outs[k] || !strcmp(outs[k], "-") || out_abs(outs[k], b, sizeof b))
				continue;
			if (!strcmp(a, b) || (exists && stat(outs[k], &sk) == 0 &&
					      sk.st_dev == so.st_dev && sk.st_ino == so.st_ino)) {
				fprintf(stderr, "%s: %s: named as two outputs\n", prog, o);
				return CLI_USAGE;
			}
		}
		for (size_t k = 0; k < nin; k++) {
			if (!ins[k] || stat(ins[k], &si) != 0)
				continue;
			if (exists && si.st_dev == so.st_dev && si.st_ino == so.st_ino) {
				fprintf(stderr, "%s: %s: is an input (%s); not overwritten\n",
					prog, o, ins[k]);
				return CLI_FAIL;
			}
		}
		/* The store and its sidecars, by file and by name: a -wal or a
		 * prefilter that does not exist yet is still the store's, and
		 * through a symbolic link they sit beside the file it names. */
		char store_real[PATH_MAX];
		const char *names[2] = {store, store && realpath(store, store_real) ? store_real : NULL};
		for (size_t k = 0; store && out_sidecars[k / 2]; k++) {
			char side[PATH_MAX + 32];
			if (!names[k % 2])
				continue;
			snprintf(side, sizeof side, "%s%s", names[k % 2], out_sidecars[k / 2]);
			int same = exists && stat(side, &si) == 0 &&
				   si.st_dev == so.st_dev && si.st_ino == so.st_ino;
			if (!same && !out_abs(side, b, sizeof b))
				same = !strcmp(a, b);
			if (same) {
				if (*out_sidecars[k / 2])
					fprintf(stderr, "%s: %s: is the %s file of the store %s; "
							"not overwritten\n",
						prog, o, out_sidecars[k / 2], store);
				else
					fprintf(stderr, "%s: %s: is the store; not overwritten\n",
						prog, o);
				return CLI_FAIL;
			}
		}
		if (exists && out_is_sqlite(o)) {
			fprintf(stderr, "%s: %s: is an SQLite database (a gsc store?); "
					"not overwritten\n", prog, o);
			return CLI_FAIL;
		}
		/* The folder takes a new file: found out now, not after the
		 * work. */
		struct cli_out *probe;
		struct gsc_err e;
		FILE *f;
		if (cli_out_open(o, &probe, &f, &e)) {
			fprintf(stderr, "%s: %s\n", prog, e.msg);
			return CLI_FAIL;
		}
		cli_out_abort(probe);
	}
	return 0;
}

/* ---- atomic writes */

struct cli_out {
	char *path;    /* the final name */
	char *dir;     /* its folder */
	char *tmp;     /* a named temporary, or NULL with O_TMPFILE */
	FILE *f;
	int to_stdout;
	mode_t mode;   /* of the file replaced, kept; 0: a new file */
};

/* A fresh name for a temporary in dir (short: a target's own name may be
 * as long as names go).  buf has cap bytes. */
static void
out_tmp_name(const char *dir, int tries, char *buf, size_t cap)
{
	struct timespec t;
	clock_gettime(CLOCK_REALTIME, &t);
	snprintf(buf, cap, "%s/.gsc-tmp-%ld-%lx", dir, (long)getpid(),
		 (unsigned long)(t.tv_nsec ^ (long)tries * 7919));
}

/* A temporary beside path, with the permissions a new file would get. */
static int
out_tmp_open(struct cli_out *o, const char *dir)
{
	int fd;
#ifdef O_TMPFILE
	/* Unnamed until it is complete: nothing is left behind by a kill. */
	fd = open(dir, O_TMPFILE | O_WRONLY | O_CLOEXEC, 0666);
	if (fd >= 0)
		return fd;
#endif
	size_t cap = strlen(dir) + 64;
	if (!(o->tmp = malloc(cap)))
		return -1;
	for (int tries = 0; tries < 100; tries++) {
		out_tmp_name(dir, tries, o->tmp, cap);
		fd = open(o->tmp, O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
		if (fd >= 0 || errno != EEXIST)
			break;
	}
	if (fd < 0) {
		free(o->tmp);
		o->tmp = NULL;
	}
	return fd;
}

int
cli_out_open(const char *path, struct cli_out **out, FILE **f,
	     struct gsc_err *err)
{
	struct cli_out *o = calloc(1, sizeof *o);
	char real[PATH_MAX], dir[PATH_MAX];
	struct stat sb;
	*out = NULL;
	*f = NULL;
	if (!o)
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	if (!strcmp(path, "-")) {
		o->to_stdout = 1;
		o->f = stdout;
		*out = o;
		*f = stdout;
		return 0;
	}
	/* Through a symbolic link to the file it names, as a shell's > does. */
	const char *target = path;
	if (lstat(path, &sb) == 0 && S_ISLNK(sb.st_mode) && realpath(path, real))
		target = real;
	if (stat(target, &sb) == 0) {
		if (!S_ISREG(sb.st_mode)) {
			free(o);
			return gsc_err_set(err, GSC_EIO, "%s: is %s, not a regular file",
					   path, gsc_file_kind((unsigned)sb.st_mode));
		}
		o->mode = sb.st_mode & 07777;
	}
	if (!(o->path = strdup(target))) {
		free(o);
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	}
	const char *slash = strrchr(o->path, '/');
	if (!slash)
		strcpy(dir, ".");
	else if (slash == o->path)
		strcpy(dir, "/");
	else
		snprintf(dir, sizeof dir, "%.*s", (int)(slash - o->path), o->path);
	int fd = (o->dir = strdup(dir)) ? out_tmp_open(o, dir) : -1;
	if (fd < 0) {
		int e = errno;
		free(o->dir);
		free(o->path);
		free(o);
		return gsc_err_set(err, GSC_EIO, "%s: cannot create: %s", path, strerror(e));
	}
	if (o->mode)
		(void)fchmod(fd, o->mode);
	if (!(o->f = fdopen(fd, "wb"))) {
		close(fd);
		cli_out_abort(o);
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	}
	*out = o;
	*f = o->f;
	return 0;
}

static void
out_free(struct cli_out *o)
{
	free(o->dir);
	free(o->path);
	free(o->tmp);
	free(o);
}

void
cli_out_abort(struct cli_out *o)
{
	if (!o)
		return;
	if (!o->to_stdout) {
		if (o->f)
			fclose(o->f);
		if (o->tmp)
			unlink(o->tmp);
	}
	out_free(o);
}

int
cli_out_commit(struct cli_out *o, struct gsc_err *err)
{
	int rc = 0;
	if (o->to_stdout) {
		if (fflush(stdout) || ferror(stdout))
			rc = gsc_err_set(err, GSC_EIO, "standard output: write error");
		out_free(o);
		return rc;
	}
	int bad = fflush(o->f) != 0 || ferror(o->f);
	int e = errno;
	/* Durable before it is visible: a crash after the rename must not
	 * leave a named file whose data never reached the disk. */
	if (!bad && fsync(fileno(o->f)) != 0 && errno != EINVAL)
		bad = 1, e = errno;
	if (!bad && !o->tmp) {
		/* Give the unnamed temporary a name beside the target, then
		 * move it over the target. */
		char proc[64];
		size_t cap = strlen(o->dir) + 64;
		snprintf(proc, sizeof proc, "/proc/self/fd/%d", fileno(o->f));
		if (!(o->tmp = malloc(cap))) {
			bad = 1, e = ENOMEM;
		} else {
			for (int tries = 0; tries < 100; tries++) {
				out_tmp_name(o->dir, tries, o->tmp, cap);
				if (linkat(AT_FDCWD, proc, AT_FDCWD, o->tmp, AT_SYMLINK_FOLLOW) == 0)
					break;
				if (errno != EEXIST || tries == 99) {
					bad = 1, e = errno;
					free(o->tmp);
					o->tmp = NULL;
					break;
				}
			}
		}
	}
	if (!bad && rename(o->tmp, o->path) != 0)
		bad = 1, e = errno;
	if (fclose(o->f) != 0 && !bad)
		bad = 1, e = errno;
	o->f = NULL;
	if (bad) {
		if (o->tmp)
			unlink(o->tmp);
		rc = gsc_err_set(err, GSC_EIO, "%s: cannot write: %s", o->path,
				 strerror(e ? e : EIO));
	}
	out_free(o);
	return rc;
}

/* ---- text escapes */

size_t
cli_utf8_len(const unsigned char *s)
{
	unsigned c = s[0];
	if (c < 0x80)
		return 1;
	if (c >= 0xc2 && c <= 0xdf)
		return (s[1] & 0xc0) == 0x80 ? 2 : 0;
	if (c >= 0xe0 && c <= 0xef) {
		unsigned lo = c == 0xe0 ? 0xa0 : 0x80, hi = c == 0xed ? 0x9f : 0xbf;
		return s[1] >= lo && s[1] <= hi && (s[2] & 0xc0) == 0x80 ? 3 : 0;
	}
	if (c >= 0xf0 && c <= 0xf4) {
		unsigned lo = c == 0xf0 ? 0x90 : 0x80, hi = c == 0xf4 ? 0x8f : 0xbf;
		return s[1] >= lo && s[1] <= hi && (s[2] & 0xc0) == 0x80 &&
			       (s[3] & 0xc0) == 0x80
			       ? 4
			       : 0;
	}
	return 0;
}

void
cli_json_string(FILE *f, const char *str)
{
	const unsigned char *s = (const unsigned char *)str;
	fputc('"', f);
	while (*s) {
		size_t n = cli_utf8_len(s);
		if (n == 0) {
			/* A byte that is not UTF-8: the lone surrogate U+DC00 +
			 * byte, as Python's surrogateescape (PEP 383), so that
			 * os.fsencode() gives the original bytes back. */
			fprintf(f, "\\udc%02x", *s);
			s++;
		} else if (n > 1) {
			fwrite(s, 1, n, f);
			s += n;
		} else {
			/* Pairs: the byte, the letter of its short escape. */
			static const char esc[] = "\bb\tt\nn\ff\rr";
			const char *e = *s ? strchr(esc, *s) : NULL;
			if (*s == '"' || *s == '\\')
				fprintf(f, "\\%c", *s);
			else if (e && (e - esc) % 2 == 0)
				fprintf(f, "\\%c", e[1]);
			else if (*s < 0x20 || *s == 0x7f)
				fprintf(f, "\\u%04x", *s);
			else
				fputc(*s, f);
			s++;
		}
	}
	fputc('"', f);
}

void
cli_csv_field(FILE *f, const char *s)
{
	if (!s[strcspn(s, ",\"\r\n")]) {
		fputs(s, f);
		return;
	}
	fputc('"', f);
	for (; *s; s++) {
		if (*s == '"')
			fputc('"', f);
		fputc(*s, f);
	}
	fputc('"', f);
}

void
cli_tsv_field(FILE *f, const char *s)
{
	for (; *s; s++) {
		switch (*s) {
		case '\t': fputs("\\t", f); break;
		case '\n': fputs("\\n", f); break;
		case '\r': fputs("\\r", f); break;
		case '\\': fputs("\\\\", f); break;
		default: fputc(*s, f);
		}
	}
}

int
cli_npy_names_path(const char *npy, char *buf, size_t cap)
{
	size_t n = strlen(npy);
	if (!strcmp(npy, "-") || !n)
		return -1;
	if (n >= 4 && !strcmp(npy + n - 4, ".npy"))
		n -= 4;
	if (n + sizeof ".names.txt" > cap)
		return -1;
	memcpy(buf, npy, n);
	memcpy(buf + n, ".names.txt", sizeof ".names.txt");
	return 0;
}

int
cli_write_npy(const char *path, const double *D, size_t n, struct gsc_err *err)
{
	struct cli_out *o;
	FILE *f;
	int rc;
	/* Format 1.0: magic, version, a little-endian u16 header length,
	 * then a Python dict literal padded with spaces to a multiple of 64
	 * bytes and ended by a newline; then the data, C order. */
	char hdr[256];
	int len = snprintf(hdr, sizeof hdr,
			   "{'descr': '<f8', 'fortran_order': False, 'shape': (%zu, %zu), }",
			   n, n);
	size_t total = 10 + (size_t)len + 1;
	size_t pad = (64 - total % 64) % 64;
	memset(hdr + len, ' ', pad);
	hdr[len + pad] = '\n';
	size_t hlen = (size_t)len + pad + 1;
	if ((rc = cli_out_open(path, &o, &f, err)))
		return rc;
	unsigned char pre[10] = {0x93, 'N', 'U', 'M', 'P', 'Y', 1, 0,
				 (unsigned char)(hlen & 0xff), (unsigned char)(hlen >> 8)};
	fwrite(pre, 1, sizeof pre, f);
	fwrite(hdr, 1, hlen, f);
	for (size_t i = 0; i < n * n; i++) {
		/* Little-endian whatever the host. */
		uint64_t u;
		unsigned char b[8];
		memcpy(&u, &D[i], sizeof u);
		for (int k = 0; k < 8; k++)
			b[k] = (unsigned char)(u >> (8 * k));
		fwrite(b, 1, sizeof b, f);
	}
	return cli_out_commit(o, err);
}

int
cli_write_names(const char *path, char *const *names, size_t n, struct gsc_err *err)
{
	struct cli_out *o;
	FILE *f;
	int rc;
	if ((rc = cli_out_open(path, &o, &f, err)))
		return rc;
	for (size_t i = 0; i < n; i++) {
		cli_tsv_field(f, names[i]);
		fputc('\n', f);
	}
	return cli_out_commit(o, err);
}

void
cli_json_pairs(FILE *f, const struct gsc_desc *da, const struct gsc_desc *db,
	       const uint32_t *to)
{
	fputc('[', f);
	/* Points the order-preserving matcher left unmatched have no pair. */
	for (size_t i = 0, k = 0; i < da->n; i++)
		if (to[i] != GSC_MATCH_NONE)
			fprintf(f, "%s[%.3f, %.3f, %.3f, %.3f]", k++ ? ", " : "", da->p[i].x,
				da->p[i].y, db->p[to[i]].x, db->p[to[i]].y);
	fputc(']', f);
}

void
cli_json_query(FILE *f, const char *query, const struct gsc_query_hit *hits,
	       struct gsc_index_shape *const *hs, size_t n,
	       void (*hit_extra)(FILE *f, size_t i, void *ctx), void *ctx)
{
	int reranked = n && !isnan(hits[0].score);
	fprintf(f, "{\"query\": ");
	cli_json_string(f, query);
	fprintf(f, ", \"rerank\": \"%s\", \"results\": [", reranked ? "diffusion" : "none");
	for (size_t i = 0; i < n; i++) {
		fprintf(f, "%s{\"rank\": %zu, \"name\": ", i ? ", " : "", i + 1);
		cli_json_string(f, hs[i]->name);
		fprintf(f, ", \"label\": ");
		if (hs[i]->label)
			cli_json_string(f, hs[i]->label);
		else
			fprintf(f, "null");
		fprintf(f, ", \"cost\": %.9g", hits[i].cost);
		if (reranked)
			fprintf(f, ", \"score\": %.9g", hits[i].score);
		if (hit_extra)
			hit_extra(f, i, ctx);
		fprintf(f, "}");
	}
	fprintf(f, "]}\n");
}
