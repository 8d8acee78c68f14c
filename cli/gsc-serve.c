/* gsc-serve: a query server over a gsc store.  It keeps the store and its
 * prefilter open and answers over HTTP on 127.0.0.1 (libmicrohttpd, a
 * thread per connection): POST /query runs the query of gsc-query on the
 * shape in the request body and answers with gsc-query's JSON, GET
 * /shape/NAME draws a stored shape, GET / is a page that does both for a
 * person.  The queries go through the library calls gsc-query makes, on a
 * pool of store handles (a gsc_index handle is not to be shared between
 * threads: it keeps its snapshot, its last message and its prefilter), one
 * query a handle at a time. */
#include <arpa/inet.h>
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <microhttpd.h>
#include <netinet/in.h>
#include <pthread.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "cli.h"
#include "gsc-query.h"
#include "serve-page.h"

#define SERVE_MAX_BODY_DEFAULT ((size_t)64 << 20)
#define SERVE_MAX_TOP ((size_t)1000)
#define SERVE_MAX_JOBS ((size_t)64)
#define SERVE_CONNECTIONS 64   /* connections at once (a thread each) */
#define SERVE_TIMEOUT 60       /* seconds a connection may stay idle */
#define SERVE_DRAIN 30         /* seconds a stop waits for requests begun */

/* The store handles, lent to one request at a time. */
struct serve_pool {
	pthread_mutex_t mu;
	pthread_cond_t cv;
	struct gsc_index **all, **idle;
	size_t n, nidle;
};

struct serve {
	const char *db;
	struct serve_pool pool;
	struct gsc_query_opts qo; /* the server's options; top per request */
	struct gsc_load_opts load;
	size_t max_body;
	char tmpdir[4096];        /* private (0700), for request bodies */
	pthread_mutex_t draw_mu;  /* pictures drawn one at a time */
	atomic_size_t busy;       /* requests begun and not yet completed */
};

/* One request's state, kept by MHD between the calls of its handler. */
struct serve_req {
	struct timespec t0;
	int fd;                   /* the body's temporary file, or -1 */
	char path[4200];          /* its name (before the suffix) */
	size_t got;               /* body bytes so far */
	size_t top;
	int pairs;
	char file[256];           /* the name given for the query, or "body" */
	int failed;               /* a write failed: answered at the end */
};

/* ---- the handle pool */

static struct gsc_index *
pool_take(struct serve_pool *p)
{
	pthread_mutex_lock(&p->mu);
	while (!p->nidle)
		pthread_cond_wait(&p->cv, &p->mu);
	struct gsc_index *ix = p->idle[--p->nidle];
	pthread_mutex_unlock(&p->mu);
	return ix;
}

static void
pool_give(struct serve_pool *p, struct gsc_index *ix)
{
	pthread_mutex_lock(&p->mu);
	p->idle[p->nidle++] = ix;
	pthread_cond_signal(&p->cv);
	pthread_mutex_unlock(&p->mu);
}

/* ---- replies */

static double
serve_ms(const struct timespec *t0)
{
	struct timespec t;
	clock_gettime(CLOCK_MONOTONIC, &t);
	return (double)(t.tv_sec - t0->tv_sec) * 1e3 + (double)(t.tv_nsec - t0->tv_nsec) / 1e6;
}

/* --quiet: no line a request (set once, before the server starts). */
static int serve_quiet;

/* Queues body (malloc'ed, taken over: freed here on failure) with status
 * and content type, and logs the request a line. */
static enum MHD_Result
serve_reply(struct MHD_Connection *conn, const char *method, const char *url,
	    const struct timespec *t0, unsigned status, const char *type, char *body, size_t len,
	    const char *allow)
{
	struct MHD_Response *resp =
		MHD_create_response_from_buffer(len, body, MHD_RESPMEM_MUST_FREE);
	if (!resp) {
		free(body);
		return MHD_NO;
	}
	MHD_add_response_header(resp, MHD_HTTP_HEADER_CONTENT_TYPE, type);
	MHD_add_response_header(resp, MHD_HTTP_HEADER_CACHE_CONTROL, "no-cache");
	if (allow)
		MHD_add_response_header(resp, MHD_HTTP_HEADER_ALLOW, allow);
	enum MHD_Result rc = MHD_queue_response(conn, status, resp);
	MHD_destroy_response(resp);
	/* A line a request, whatever bytes its path holds. */
	char u[256];
	size_t k = 0;
	for (; url[k] && k + 1 < sizeof u; k++)
		u[k] = (unsigned char)url[k] < 0x20 || url[k] == 0x7f ? '?' : url[k];
	u[k] = 0;
	if (!serve_quiet)
		fprintf(stderr, "gsc-serve: %.16s %s%s %u (%.1f ms)\n", method, u,
			url[k] ? "..." : "", status, serve_ms(t0));
	return rc;
}

/* A one-line JSON error {"error": "..."}. */
static enum MHD_Result
serve_error(struct MHD_Connection *conn, const char *method, const char *url,
	    const struct timespec *t0, unsigned status, const char *allow, const char *fmt, ...)
#ifdef __GNUC__
	__attribute__((format(printf, 7, 8)))
#endif
	;

static enum MHD_Result
serve_error(struct MHD_Connection *conn, const char *method, const char *url,
	    const struct timespec *t0, unsigned status, const char *allow, const char *fmt, ...)
{
	char msg[1024];
	va_list ap;
	va_start(ap, fmt);
	vsnprintf(msg, sizeof msg, fmt, ap);
	va_end(ap);
	char *buf = NULL;
	size_t len = 0;
	FILE *f = open_memstream(&buf, &len);
	if (!f)
		return MHD_NO;
	fputs("{\"error\": ", f);
	cli_json_string(f, msg);
	fputs("}\n", f);
	if (fclose(f)) {
		free(buf);
		return MHD_NO;
	}
	return serve_reply(conn, method, url, t0, status, "application/json", buf, len, allow);
}

/* ---- GET /shape/NAME: the stored contour drawn as a PNG */

static enum MHD_Result
serve_shape(struct serve *s, struct MHD_Connection *conn, const char *method, const char *url,
	    const struct timespec *t0, const char *name)
{
	struct gsc_index *ix = pool_take(&s->pool);
	struct gsc_index_shape *sh = NULL;
	int rc = gsc_index_get(ix, name, GSC_GET_CONTOUR, &sh);
	char msg[1024];
	if (rc)
		snprintf(msg, sizeof msg, "%s", gsc_index_errmsg(ix));
	pool_give(&s->pool, ix);
	if (rc == GSC_ENOTFOUND)
		return serve_error(conn, method, url, t0, MHD_HTTP_NOT_FOUND, NULL,
				   "no stored shape named '%s'", name);
	if (rc)
		return serve_error(conn, method, url, t0, MHD_HTTP_INTERNAL_SERVER_ERROR, NULL,
				   "%s", msg);
	/* The picture is drawn to a file (cli_draw_sheet writes files) in
	 * the private folder, read back and removed. */
	char path[4200];
	snprintf(path, sizeof path, "%s/shape-XXXXXX.png", s->tmpdir);
	int fd = mkstemps(path, 4);
	char *buf = NULL;
	size_t len = 0;
	struct gsc_err err = {0};
	if (fd < 0) {
		rc = gsc_err_set(&err, GSC_EIO, "cannot make a temporary file: %s", strerror(errno));
	} else {
		close(fd);
		struct gsc_contour *c[1] = {sh->contour};
		char *top[1] = {sh->name}, *bot[1] = {sh->label};
		pthread_mutex_lock(&s->draw_mu);
		rc = cli_draw_sheet(path, c, 1, top, bot, &err);
		pthread_mutex_unlock(&s->draw_mu);
		FILE *f = rc ? NULL : fopen(path, "rb");
		struct stat st;
		if (!rc && (!f || fstat(fileno(f), &st) || !(buf = malloc((size_t)st.st_size + 1)) ||
			    fread(buf, 1, (size_t)st.st_size, f) != (size_t)st.st_size))
			rc = gsc_err_set(&err, GSC_EIO, "cannot read the picture back");
		else if (!rc)
			len = (size_t)st.st_size;
		if (f)
			fclose(f);
		unlink(path);
	}
	gsc_index_shape_free(sh);
	if (rc) {
		free(buf);
		return serve_error(conn, method, url, t0, MHD_HTTP_INTERNAL_SERVER_ERROR, NULL,
				   "%s", err.msg);
	}
	return serve_reply(conn, method, url, t0, MHD_HTTP_OK, "image/png", buf, len, NULL);
}

/* ---- POST /query */

/* The correspondence of each hit, for pairs=1. */
struct serve_pairs {
	const struct gsc_desc *q;
	struct gsc_index_shape **hs;
	uint32_t **to;
	size_t *unmatched;
};

static void
serve_hit_pairs(FILE *f, size_t i, void *ctx)
{
	const struct serve_pairs *p = ctx;
	const struct gsc_desc *d = p->hs[i]->desc;
	fputs(", \"pairs\": ", f);
	cli_json_pairs(f, p->q, d, p->to[i]);
	fprintf(f, ", \"unmatched\": %zu, \"points\": [", p->unmatched[i]);
	for (size_t k = 0; k < d->n; k++)
		fprintf(f, "%s[%.3f, %.3f]", k ? ", " : "", d->p[k].x, d->p[k].y);
	fputc(']', f);
}

/* Runs the query of r's body as gsc-query does; *status and the JSON (or
 * the message, for an error) in *out. */
static int
serve_run(struct serve *s, struct serve_req *r, unsigned *status, char **out, size_t *outlen,
	  char *msg, size_t cap)
{
	struct gsc_contour *qc = NULL;
	struct gsc_query_result res = {0};
	uint32_t **to = NULL;
	size_t *unm = NULL;
	struct gsc_match_ws *ws = NULL;
	struct gsc_err err;
	int rc = -1;
	*status = MHD_HTTP_BAD_REQUEST;
	/* A handle first: it also bounds how many bodies are decoded at
	 * once (an image costs up to a few bytes a pixel to decode). */
	struct gsc_index *ix = pool_take(&s->pool);
	/* The body as the library reads bytes: an image by its signature,
	 * else a text contour. */
	void *body = MAP_FAILED;
	int fd = open(r->path, O_RDONLY);
	if (fd >= 0) {
		body = mmap(NULL, r->got, PROT_READ, MAP_PRIVATE, fd, 0);
		close(fd);
	}
	if (body == MAP_FAILED) {
		pool_give(&s->pool, ix);
		*status = MHD_HTTP_INTERNAL_SERVER_ERROR;
		snprintf(msg, cap, "cannot read the body back: %s", strerror(errno));
		return -1;
	}
	int lrc = gsc_contour_load_memory(body, r->got, "the request body", &s->load, &qc, &err);
	munmap(body, r->got);
	if (lrc) {
		pool_give(&s->pool, ix);
		snprintf(msg, cap, "%s", err.msg);
		goto out;
	}
	/* The query as gsc-query makes it, in one snapshot. */
	struct gsc_query_opts qo = s->qo;
	qo.top = r->top;
	if ((rc = gsc_query_shape(ix, qc, NULL, "the request body", &qo,
				  r->pairs ? GSC_GET_DESC : 0, &res))) {
		snprintf(msg, cap, "%s", gsc_index_errmsg(ix));
		if (!res.bad_query)
			*status = MHD_HTTP_INTERNAL_SERVER_ERROR;
	}
	pool_give(&s->pool, ix);
	if (rc)
		goto out;
	rc = -1;
	/* The correspondences, outside the snapshot: the hits are in memory. */
	if (r->pairs) {
		to = calloc(res.n ? res.n : 1, sizeof *to);
		unm = calloc(res.n ? res.n : 1, sizeof *unm);
		if (!to || !unm || !(ws = gsc_match_ws_new())) {
			*status = MHD_HTTP_INTERNAL_SERVER_ERROR;
			snprintf(msg, cap, "out of memory");
			goto out;
		}
		for (size_t i = 0; i < res.n; i++) {
			struct gsc_match_info info;
			double cost;
			if (!(to[i] = malloc(res.desc->n * sizeof *to[i])) ||
			    gsc_match(ws, res.desc, res.shapes[i]->desc, &qo.match, &cost, to[i],
				      &info, &err)) {
				*status = MHD_HTTP_INTERNAL_SERVER_ERROR;
				snprintf(msg, cap, "%s", to[i] ? err.msg : "out of memory");
				goto out;
			}
			unm[i] = info.unmatched;
		}
	}
	FILE *f = open_memstream(out, outlen);
	if (!f) {
		*status = MHD_HTTP_INTERNAL_SERVER_ERROR;
		snprintf(msg, cap, "out of memory");
		goto out;
	}
	struct serve_pairs sp = {res.desc, res.shapes, to, unm};
	cli_json_query(f, r->file, res.hits, res.shapes, res.n,
		       r->pairs ? serve_hit_pairs : NULL, &sp);
	if (fclose(f)) {
		free(*out);
		*out = NULL;
		*status = MHD_HTTP_INTERNAL_SERVER_ERROR;
		snprintf(msg, cap, "out of memory");
		goto out;
	}
	*status = MHD_HTTP_OK;
	rc = 0;
out:
	for (size_t i = 0; to && i < res.n; i++)
		free(to[i]);
	free(to);
	free(unm);
	gsc_match_ws_free(ws);
	gsc_query_result_free(&res);
	gsc_contour_free(qc);
	return rc;
}

/* The query string of POST /query: top=K (1..SERVE_MAX_TOP), pairs=0|1,
 * file=NAME (the name the JSON gives the query); anything else is
 * refused. */
struct serve_args {
	struct serve_req *r;
	char msg[512];
};

static enum MHD_Result
serve_arg(void *cls, enum MHD_ValueKind kind, const char *key, const char *value)
{
	(void)kind;
	struct serve_args *a = cls;
	const char *v = value ? value : "";
	if (!strcmp(key, "top")) {
		size_t k;
		if (cli_parse_size(v, &k) || k < 1 || k > SERVE_MAX_TOP) {
			snprintf(a->msg, sizeof a->msg,
				 "top '%.100s': expected an integer in 1..%zu", v, SERVE_MAX_TOP);
			return MHD_NO;
		}
		a->r->top = k;
	} else if (!strcmp(key, "pairs")) {
		if (strcmp(v, "0") && strcmp(v, "1")) {
			snprintf(a->msg, sizeof a->msg, "pairs '%.100s': expected 0 or 1", v);
			return MHD_NO;
		}
		a->r->pairs = v[0] == '1';
	} else if (!strcmp(key, "file")) {
		snprintf(a->r->file, sizeof a->r->file, "%s", v);
	} else {
		snprintf(a->msg, sizeof a->msg,
			 "unknown parameter '%.100s' (top, pairs, file)", key);
		return MHD_NO;
	}
	return MHD_YES;
}

static void
serve_req_free(struct serve_req *r)
{
	if (!r)
		return;
	if (r->fd >= 0)
		close(r->fd);
	if (r->path[0])
		unlink(r->path);
	free(r);
}

static void
serve_completed(void *cls, struct MHD_Connection *conn, void **con_cls,
		enum MHD_RequestTerminationCode toe)
{
	(void)conn, (void)toe;
	struct serve *s = cls;
	serve_req_free(*con_cls);
	*con_cls = NULL;
	atomic_fetch_sub(&s->busy, 1);
}

/* A Host header naming loopback: 127.0.0.1 or localhost, with or
 * without a port (the server listens on 127.0.0.1 only). */
static int
serve_host_ok(const char *host)
{
	static const char *const ok[] = {"127.0.0.1", "localhost"};
	for (size_t i = 0; i < sizeof ok / sizeof ok[0]; i++) {
		size_t k = strlen(ok[i]);
		if (!strncasecmp(host, ok[i], k) &&
		    (!host[k] || (host[k] == ':' && strspn(host + k + 1, "0123456789") ==
							strlen(host + k + 1))))
			return 1;
	}
	return 0;
}

static enum MHD_Result
serve_access(void *cls, struct MHD_Connection *conn, const char *url, const char *method,
	     const char *version, const char *upload, size_t *upload_size, void **con_cls)
{
	(void)version;
	struct serve *s = cls;
	struct serve_req *r = *con_cls;
	struct timespec t0;
	if (!r) {
		/* The request's headers: route it, and answer at once all
		 * but a query, whose body comes next.  Counted until its
		 * completion (serve_completed), for a shutdown that lets it
		 * finish. */
		atomic_fetch_add(&s->busy, 1);
		clock_gettime(CLOCK_MONOTONIC, &t0);
		int get = !strcmp(method, "GET") || !strcmp(method, "HEAD");
		/* Only requests meant for this address: a page elsewhere that
		 * rebinds its own name to 127.0.0.1 sends its own Host. */
		const char *host = MHD_lookup_connection_value(conn, MHD_HEADER_KIND,
							       MHD_HTTP_HEADER_HOST);
		if (host && !serve_host_ok(host))
			return serve_error(conn, method, url, &t0, MHD_HTTP_FORBIDDEN, NULL,
					   "Host '%.100s' is not this server (127.0.0.1 or "
					   "localhost)", host);
		if (!strcmp(url, "/")) {
			if (!get)
				return serve_error(conn, method, url, &t0,
						   MHD_HTTP_METHOD_NOT_ALLOWED, "GET, HEAD",
						   "%s /: only GET", method);
			char *page = malloc(serve_page_len);
			if (!page)
				return MHD_NO;
			memcpy(page, serve_page, serve_page_len);
			return serve_reply(conn, method, url, &t0, MHD_HTTP_OK,
					   "text/html; charset=utf-8", page, serve_page_len, NULL);
		}
		if (!strncmp(url, "/shape/", 7)) {
			if (!get)
				return serve_error(conn, method, url, &t0,
						   MHD_HTTP_METHOD_NOT_ALLOWED, "GET, HEAD",
						   "%s /shape/NAME: only GET", method);
			if (!url[7])
				return serve_error(conn, method, url, &t0, MHD_HTTP_NOT_FOUND,
						   NULL, "GET /shape/NAME: no name");
			return serve_shape(s, conn, method, url, &t0, url + 7);
		}
		if (strcmp(url, "/query"))
			return serve_error(conn, method, url, &t0, MHD_HTTP_NOT_FOUND, NULL,
					   "no such path: '%.200s' (/, /query, /shape/NAME)", url);
		if (strcmp(method, "POST"))
			return serve_error(conn, method, url, &t0, MHD_HTTP_METHOD_NOT_ALLOWED,
					   "POST", "%s /query: only POST, with the shape as the body",
					   method);
		if (!(r = calloc(1, sizeof *r)))
			return MHD_NO;
		r->t0 = t0;
		r->fd = -1;
		r->top = s->qo.top;
		snprintf(r->file, sizeof r->file, "body");
		struct serve_args a = {r, ""};
		MHD_get_connection_values(conn, MHD_GET_ARGUMENT_KIND, serve_arg, &a);
		if (a.msg[0]) {
			free(r);
			return serve_error(conn, method, url, &t0, MHD_HTTP_BAD_REQUEST, NULL,
					   "%s", a.msg);
		}
		/* A body announced too large is refused before it is read. */
		const char *cl = MHD_lookup_connection_value(conn, MHD_HEADER_KIND,
							     MHD_HTTP_HEADER_CONTENT_LENGTH);
		uint64_t n;
		if (cl && !cli_parse_u64(cl, &n) && n > s->max_body) {
			free(r);
			return serve_error(conn, method, url, &t0, MHD_HTTP_CONTENT_TOO_LARGE, NULL,
					   "the body has %llu bytes, over the limit of %zu "
					   "(--max-body)",
					   (unsigned long long)n, s->max_body);
		}
		snprintf(r->path, sizeof r->path, "%s/body-XXXXXX", s->tmpdir);
		if ((r->fd = mkstemp(r->path)) < 0) {
			int e = errno;
			r->path[0] = 0;
			free(r);
			return serve_error(conn, method, url, &t0, MHD_HTTP_INTERNAL_SERVER_ERROR,
					   NULL, "cannot make a temporary file: %s", strerror(e));
		}
		*con_cls = r;
		return MHD_YES;
	}
	if (*upload_size) {
		size_t n = *upload_size;
		*upload_size = 0;
		if (r->got + n > s->max_body) {
			/* Sent without a length (chunked) and too large: the
			 * answer cannot be queued while the body is coming, so
			 * the connection is closed. */
			fprintf(stderr, "gsc-serve: %s %s: body over %zu bytes, connection closed\n",
				method, url, s->max_body);
			return MHD_NO;
		}
		if (!r->failed) {
			const char *p = upload;
			size_t left = n;
			while (left) {
				ssize_t w = write(r->fd, p, left);
				if (w < 0 && errno == EINTR)
					continue;
				if (w <= 0) {
					r->failed = errno ? errno : EIO;
					break;
				}
				p += w;
				left -= (size_t)w;
			}
		}
		r->got += n;
		return MHD_YES;
	}
	/* The whole body is in. */
	close(r->fd);
	r->fd = -1;
	if (r->failed)
		return serve_error(conn, method, url, &r->t0, MHD_HTTP_INTERNAL_SERVER_ERROR, NULL,
				   "cannot keep the body: %s", strerror(r->failed));
	if (!r->got)
		return serve_error(conn, method, url, &r->t0, MHD_HTTP_BAD_REQUEST, NULL,
				   "empty body: send the shape (an image or a text contour) as "
				   "the body");
	unsigned status;
	char *json = NULL, msg[1024] = "";
	size_t len = 0;
	if (serve_run(s, r, &status, &json, &len, msg, sizeof msg))
		return serve_error(conn, method, url, &r->t0, status, NULL, "%s", msg);
	return serve_reply(conn, method, url, &r->t0, status, "application/json", json, len, NULL);
}

/* MHD's messages: kept while the daemon starts (the last one goes into the
 * line that says it could not), printed a line each afterwards. */
static char serve_start_msg[512];
static atomic_int serve_started;

static void
serve_log(void *cls, const char *fmt, va_list ap)
{
	(void)cls;
	char buf[1024];
	vsnprintf(buf, sizeof buf, fmt, ap);
	buf[strcspn(buf, "\n")] = 0;
	if (serve_started)
		fprintf(stderr, "gsc-serve: %s\n", buf);
	else
		snprintf(serve_start_msg, sizeof serve_start_msg, "%.500s", buf);
}

static void
usage(FILE *f, const struct gsc_query_opts *q)
{
	fprintf(f,
		"Usage: gsc-serve [options] [--db STORE]\n"
		"Answers queries on the store over HTTP on 127.0.0.1, keeping the store\n"
		"and its prefilter open; prints the address it listens on, a line on\n"
		"standard output, then a line per request on standard error.  SIGINT or\n"
		"SIGTERM stops it: no new connection, the requests begun are answered\n"
		"(for up to %d s), exit 0.\n\n"
		"  POST /query?top=K[&pairs=1][&file=NAME]\n"
		"      the body: a shape (an image gsc-match reads, or a text contour,\n"
		"      one \"x y\" a line); the answer: gsc-query --json's object\n"
		"      (\"query\" is NAME, default \"body\"); K 1..%zu (default %zu);\n"
		"      pairs=1 adds to each hit \"pairs\" [[xa, ya, xb, yb], ...] and\n"
		"      \"unmatched\" as gsc-match --json, and \"points\" [[x, y], ...],\n"
		"      the hit's sampled points\n"
		"  GET /shape/NAME   the stored shape NAME drawn as a PNG\n"
		"  GET /             a page: drop a silhouette, see its hits, click one\n"
		"                    for the correspondence\n"
		"  Errors: 4xx (5xx for a failing store) with {\"error\": \"...\"}, a line.\n\n"
		"Options:\n"
		"  --db STORE        the store built by gsc-index (default: $GSC_DB if\n"
		"                    set, else gsc.db in the current folder)\n"
		"  --port P          TCP port (default 8080; 0: any free port)\n"
		"  --jobs N          queries at once, a store handle each (default: one\n"
		"                    a core, 1..%zu)\n"
		"  --max-body BYTES  largest request body (default %zu = 64 MiB); a\n"
		"                    larger one gets 413\n"
		"  --candidates K, --refine R, --exact, --invert, --max-pixels N\n"
		"                    as gsc-query (defaults %zu, %zu)\n"
		"  --quiet           no line a request on standard error\n"
		"  --version         print the version and exit\n"
		"  -h, --help        this help\n\n"
		"Matching and re-ranking options as gsc-query (see gsc-query --help).\n\n"
		"Exit status: 0 stopped by a signal, 1 failure, 2 usage error.\n",
		SERVE_DRAIN, SERVE_MAX_TOP, q->top, SERVE_MAX_JOBS, SERVE_MAX_BODY_DEFAULT, q->candidates,
		q->refine);
}

int
main(int argc, char **argv)
{
	cli_malloc_policy();
	static struct serve s;
	struct cli_shape_opts so;
	size_t port = 8080, jobs = 0;
	int rc = CLI_FAIL;
	enum { OPT_DB = 1, OPT_PORT, OPT_JOBS, OPT_MAX_BODY, OPT_CAND, OPT_REFINE, OPT_EXACT,
	       OPT_INVERT };
	const struct option own[] = {
		{"db", required_argument, NULL, OPT_DB},
		{"port", required_argument, NULL, OPT_PORT},
		{"jobs", required_argument, NULL, OPT_JOBS},
		{"max-body", required_argument, NULL, OPT_MAX_BODY},
		{"candidates", required_argument, NULL, OPT_CAND},
		{"refine", required_argument, NULL, OPT_REFINE},
		{"exact", no_argument, NULL, OPT_EXACT},
		{"invert", no_argument, NULL, OPT_INVERT},
		{"help", no_argument, NULL, 'h'},
		{NULL, 0, NULL, 0},
	};
	struct option opts[64];
	cli_opts_merge_rerank(opts, sizeof opts / sizeof opts[0], own);
	cli_shape_opts_init(&so, argc, argv);
	gsc_query_opts_init(&s.qo);
	s.max_body = SERVE_MAX_BODY_DEFAULT;
	opterr = 0;
	int c;
	while ((c = getopt_long(argc, argv, "h", opts, NULL)) != -1) {
		switch (c) {
		case OPT_DB: s.db = optarg; break;
		case OPT_EXACT: s.qo.exact = 1; break;
		case OPT_INVERT: so.load.invert = 1; break;
		case OPT_PORT:
			if (cli_opt_count("gsc-serve", "port", optarg, 0, 65535, &port))
				return CLI_USAGE;
			break;
		case OPT_JOBS:
			if (cli_opt_count("gsc-serve", "jobs", optarg, 1, SERVE_MAX_JOBS, &jobs))
				return CLI_USAGE;
			break;
		case OPT_MAX_BODY:
			if (cli_opt_count("gsc-serve", "max-body", optarg, 1, (size_t)1 << 40,
					  &s.max_body))
				return CLI_USAGE;
			break;
		case OPT_CAND:
			if (cli_opt_count("gsc-serve", "candidates", optarg, 1, GSC_QUERY_MAX_CANDIDATES,
					  &s.qo.candidates))
				return CLI_USAGE;
			break;
		case OPT_REFINE:
			if (cli_opt_count("gsc-serve", "refine", optarg, 0, GSC_QUERY_MAX_CANDIDATES,
					  &s.qo.refine))
				return CLI_USAGE;
			break;
		case 'h': usage(stdout, &s.qo); return CLI_OK;
		case '?':
			fprintf(stderr, "gsc-serve: unknown or incomplete option '%s' (see --help)\n",
				argv[optind - 1]);
			return CLI_USAGE;
		default:
			if (cli_shape_opt("gsc-serve", c, optarg, &so))
				return CLI_USAGE;
		}
	}
	if (so.version)
		return cli_version("gsc-serve");
	if (so.desc_given) {
		fprintf(stderr, "gsc-serve: descriptor options come from the store; "
				"use gsc-index rebuild to change them\n");
		return CLI_USAGE;
	}
	if (optind < argc) {
		fprintf(stderr, "gsc-serve: unexpected argument '%s' (see --help)\n", argv[optind]);
		return CLI_USAGE;
	}
	int explicit;
	s.db = cli_store(s.db, &explicit);
	serve_quiet = so.quiet;
	if (cli_store_missing("gsc-serve", s.db, explicit))
		return CLI_FAIL;
	struct gsc_err err;
	if (gsc_match_opts_check(&so.match, &err)) {
		fprintf(stderr, "gsc-serve: %s\n", err.msg);
		return CLI_USAGE;
	}
	cli_query_opts(&so, &s.qo);
	s.load = so.load;
	if (!jobs) {
		long nc = sysconf(_SC_NPROCESSORS_ONLN);
		jobs = nc < 1 ? 1 : (size_t)nc > SERVE_MAX_JOBS ? SERVE_MAX_JOBS : (size_t)nc;
	}

	/* The signals are taken by sigwait in this thread: blocked before any
	 * thread starts, so that every thread inherits the mask. */
	sigset_t sigs;
	sigemptyset(&sigs);
	sigaddset(&sigs, SIGINT);
	sigaddset(&sigs, SIGTERM);
	pthread_sigmask(SIG_BLOCK, &sigs, NULL);
	signal(SIGPIPE, SIG_IGN);

	struct serve_pool *p = &s.pool;
	pthread_mutex_init(&p->mu, NULL);
	pthread_cond_init(&p->cv, NULL);
	pthread_mutex_init(&s.draw_mu, NULL);
	struct MHD_Daemon *d = NULL;
	if (!(p->all = calloc(jobs, sizeof *p->all)) || !(p->idle = calloc(jobs, sizeof *p->idle))) {
		fprintf(stderr, "gsc-serve: out of memory\n");
		goto out;
	}
	size_t shapes = 0;
	for (; p->n < jobs; p->n++) {
		struct gsc_index *ix;
		if (gsc_index_open(s.db, GSC_INDEX_READONLY, NULL, &ix, &err)) {
			fprintf(stderr, "gsc-serve: %s\n", err.msg);
			goto out;
		}
		p->all[p->n] = p->idle[p->n] = ix;
		/* The prefilter read (or built) now, not by the first query. */
		if (gsc_index_prefilter_sync(ix, NULL)) {
			fprintf(stderr, "gsc-serve: %s\n", gsc_index_errmsg(ix));
			p->n++;
			goto out;
		}
	}
	p->nidle = p->n;
	struct gsc_index_info info;
	if (gsc_index_info(p->all[0], &info)) {
		fprintf(stderr, "gsc-serve: %s\n", gsc_index_errmsg(p->all[0]));
		goto out;
	}
	shapes = info.shapes;
	/* --rerank diffusion without a graph to diffuse over would fail every
	 * query: said now, as gsc-query says it. */
	int present, usable;
	size_t rows;
	if (s.qo.rerank == GSC_RERANK_DIFFUSION &&
	    gsc_index_graph_state(p->all[0], &s.qo, &present, &usable, &rows)) {
		fprintf(stderr, "gsc-serve: %s\n", gsc_index_errmsg(p->all[0]));
		goto out;
	}
	if (s.qo.rerank == GSC_RERANK_DIFFUSION && !usable) {
		fprintf(stderr,
			"gsc-serve: %s: no neighbour graph of these options at the store's "
			"current state; gsc-index graph computes it (or --rerank none)\n",
			s.db);
		goto out;
	}
	/* A graph that no longer matches leaves the default re-ranking out:
	 * said at start, as gsc-query says it. */
	if (!serve_quiet)
		cli_graph_note("gsc-serve", p->all[0], &s.qo, s.db);
	const char *tmp = getenv("TMPDIR");
	snprintf(s.tmpdir, sizeof s.tmpdir, "%s/gsc-serve-XXXXXX", tmp && *tmp ? tmp : "/tmp");
	if (!mkdtemp(s.tmpdir)) {
		fprintf(stderr, "gsc-serve: cannot make a temporary folder in %s: %s\n",
			tmp && *tmp ? tmp : "/tmp", strerror(errno));
		s.tmpdir[0] = 0;
		goto out;
	}
	struct sockaddr_in sin = {.sin_family = AF_INET, .sin_port = htons((uint16_t)port)};
	sin.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
	d = MHD_start_daemon(MHD_USE_AUTO | MHD_USE_INTERNAL_POLLING_THREAD |
				     MHD_USE_THREAD_PER_CONNECTION | MHD_USE_ITC | MHD_USE_ERROR_LOG,
			     (uint16_t)port, NULL, NULL, serve_access, &s,
			     MHD_OPTION_EXTERNAL_LOGGER, serve_log, NULL,
			     MHD_OPTION_SOCK_ADDR, (struct sockaddr *)&sin,
			     MHD_OPTION_CONNECTION_LIMIT, (unsigned)SERVE_CONNECTIONS,
			     MHD_OPTION_CONNECTION_TIMEOUT, (unsigned)SERVE_TIMEOUT,
			     MHD_OPTION_NOTIFY_COMPLETED, serve_completed, &s, MHD_OPTION_END);
	if (!d) {
		fprintf(stderr, "gsc-serve: cannot listen on 127.0.0.1:%zu%s%s\n", port,
			serve_start_msg[0] ? ": " : "", serve_start_msg);
		goto out;
	}
	serve_started = 1;
	const union MHD_DaemonInfo *di = MHD_get_daemon_info(d, MHD_DAEMON_INFO_BIND_PORT);
	printf("gsc-serve: %zu shapes of %s on http://127.0.0.1:%u/\n", shapes, s.db,
	       di ? (unsigned)di->port : (unsigned)port);
	fflush(stdout);
	int sig;
	while (sigwait(&sigs, &sig))
		;
	fprintf(stderr, "gsc-serve: %s, stopping\n", sig == SIGINT ? "SIGINT" : "SIGTERM");
	/* No new connection; the requests begun are answered (for up to
	 * SERVE_DRAIN seconds; an idle kept-alive connection is no request),
	 * then the connections are closed. */
	MHD_socket ls = MHD_quiesce_daemon(d);
	for (int i = 0; i < SERVE_DRAIN * 100 && atomic_load(&s.busy); i++)
		nanosleep(&(struct timespec){0, 10000000}, NULL);
	MHD_stop_daemon(d);
	d = NULL;
	if (ls != MHD_INVALID_SOCKET)
		close(ls);
	rc = CLI_OK;
out:
	if (d)
		MHD_stop_daemon(d);
	for (size_t i = 0; i < p->n; i++)
		gsc_index_close(p->all[i]);
	free(p->all);
	free(p->idle);
	if (s.tmpdir[0] && rmdir(s.tmpdir))
		fprintf(stderr, "gsc-serve: cannot remove %s: %s\n", s.tmpdir, strerror(errno));
	return rc;
}
