/* gsc-index: builds and maintains a gsc shape store (SQLite plus a FLANN
 * prefilter), exports its dissimilarity matrix and scores its retrieval. */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <signal.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "cli.h"
#include "gsc-dist.h"
#include "gsc-query.h"

static volatile sig_atomic_t interrupted;
/* --quiet: no progress, no summaries, no warnings; errors only. */
static int quiet;

static void
on_signal(int sig)
{
	(void)sig;
	interrupted = 1;
}

static double
now(void)
{
	struct timespec t;
	clock_gettime(CLOCK_MONOTONIC, &t);
	return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* Progress on a terminal: count, rate, time left; silent otherwise. */
struct progress {
	const char *what;
	double t0, last;
	int tty;
};

static void
progress_init(struct progress *p, const char *what)
{
	p->what = what;
	p->t0 = p->last = now();
	p->tty = isatty(2) && !quiet;
}

static int
progress_cb(size_t done, size_t total, void *ctx)
{
	struct progress *p = ctx;
	double t = now();
	if (p->tty && (t - p->last > 0.2 || done == total)) {
		double rate = done / fmax(t - p->t0, 1e-9);
		double left = rate > 0 ? (double)(total - done) / rate : 0;
		fprintf(stderr, "\r%s: %zu/%zu, %.1f/s, %d:%02d left  ", p->what, done,
			total, rate, (int)(left / 60), (int)fmod(left, 60));
		p->last = t;
	}
	return interrupted;
}

static void
progress_end(struct progress *p)
{
	if (p->tty)
		fprintf(stderr, "\r\033[K");
}

/* ---- commands */

struct common {
	const char *db, *labels, *out, *png, *npy;
	const char **dbs;         /* graph: --db repeated, the shards (ndb) */
	size_t ndb;
	size_t jobs, ranks, top;
	size_t shards;            /* shard: --shards N */
	unsigned shard, of;       /* build, add: --shard I/N (of 0: none) */
	int json, create, exact, no_graph, full;
	struct cli_shape_opts so;
	struct gsc_query_opts qo;
};

/* Brings the store's neighbour graph up to date (every row if full), with
 * progress and a line of figures; 0, CLI_FAIL or 130. */
static int
update_graph(struct common *c, struct gsc_index *ix, int full)
{
	struct progress pr;
	struct gsc_graph_stats st;
	progress_init(&pr, "gsc-index: neighbour graph");
	int rc;
	/* Another writer committing meanwhile makes the update stale: try
	 * again (the rows of the shapes it added are then computed too). */
	for (int tries = 0; tries < 4; tries++) {
		rc = gsc_index_graph_update(ix, &c->qo, c->jobs, full, progress_cb, &pr, &st);
		if (rc != GSC_ESTALE)
			break;
	}
	progress_end(&pr);
	if (rc == GSC_ESTALE) {
		if (!quiet)
			fprintf(stderr, "gsc-index: %s (the shapes are stored; queries are not re-ranked "
				"until then)\n", gsc_index_errmsg(ix));
		return 0;
	}
	if (rc) {
		fprintf(stderr, "gsc-index: %s\n", gsc_index_errmsg(ix));
		return rc == GSC_EINTR && interrupted ? 130 : CLI_FAIL;
	}
	double dt = now() - pr.t0;
	if (!quiet)
		fprintf(stderr,
		"gsc-index: %s: neighbour graph of %zu shapes: %zu rows computed, %zu lists "
		"offered a new shape, %zu rows dropped, %zu taken from an interrupted update "
		"(%.2f s, %.1f ms a computed row)\n",
		c->db, st.rows, st.computed, st.offered, st.removed, st.resumed, dt,
		st.computed ? 1e3 * dt / (double)st.computed : 0);
	return 0;
}

static int
open_store(const struct common *c, unsigned flags, struct gsc_index **ix)
{
	struct gsc_err e;
	const struct gsc_desc_opts *p = c->so.desc_given ? &c->so.desc : NULL;
	if (gsc_index_open(c->db, flags, p, ix, &e)) {
		fprintf(stderr, "gsc-index: %s\n", e.msg);
		return CLI_FAIL;
	}
	return 0;
}

/* Reports a skipped input, clearing the progress line first. */
static void
build_warn(const char *msg, void *ctx)
{
	const struct progress *p = ctx;
	/* Printed under --quiet too: a skipped file is an error of its own
	 * (the exit status 3 refers to these lines). */
	if (p->tty)
		fprintf(stderr, "\r\033[K");
	fprintf(stderr, "gsc-index: %s\n", msg);
}

static int
cmd_build(struct common *c, int argc, char **argv, int create)
{
	struct gsc_index *ix = NULL;
	struct gsc_ingest *in = NULL;
	struct gsc_ingest_stats st;
	struct gsc_err e;
	struct progress pr;
	int rc = CLI_FAIL;
	if (argc == 0) {
		fprintf(stderr, "gsc-index: %s: no folders or files given (see --help)\n",
			create ? "build" : "add");
		return CLI_USAGE;
	}
	progress_init(&pr, "gsc-index: indexing");
	struct gsc_ingest_opts io = {
		.labels = c->labels, .load = c->so.load, .jobs = c->jobs,
		.warn = build_warn, .progress = progress_cb, .ctx = &pr,
		.shard = c->shard, .shards = c->of,
	};
	/* The plan before the store: a refusal writes nothing, not even a
	 * new empty store. */
	int prc = gsc_ingest_plan(argv, (size_t)argc, &io, &in, &e);
	if (prc) {
		fprintf(stderr, "gsc-index: %s%s\n", e.msg,
			prc == GSC_EINVAL ? "; nothing written" : "");
		goto out;
	}
	if (open_store(c, create ? GSC_INDEX_CREATE : 0, &ix))
		goto out;
	signal(SIGINT, on_signal);
	signal(SIGTERM, on_signal);
	pr.t0 = pr.last = now();
	int irc = gsc_index_ingest(ix, in, &st);
	progress_end(&pr);
	if (irc) {
		fprintf(stderr, "gsc-index: %s\n", gsc_index_errmsg(ix));
		rc = irc == GSC_EINTR ? 130 : CLI_FAIL;
		goto out;
	}
	char other[64] = "";
	if (c->of)
		snprintf(other, sizeof other, ", %zu in other shards", st.other);
	if (!quiet)
		fprintf(stderr,
		"gsc-index: %s: %zu new, %zu changed, %zu unchanged, %zu skipped%s (%.1f shapes/s; "
		"%.2f s: hashing %.2f, shapes %.2f, prefilter %.2f)\n",
		c->db, st.added, st.changed, st.same, st.failed + st.skipped, other,
		(double)(st.added + st.changed) / (st.seconds > 1e-9 ? st.seconds : 1e-9),
		st.seconds, st.hash_seconds,
		st.seconds - st.hash_seconds - st.prefilter_seconds, st.prefilter_seconds);
	if (!c->no_graph && (rc = update_graph(c, ix, 0)))
		goto out;
	/* Exit 3: the store is complete but for the files reported above. */
	rc = st.failed || st.skipped ? 3 : CLI_OK;
out:
	gsc_ingest_free(in);
	gsc_index_close(ix);
	return rc;
}

static int
cmd_remove(struct common *c, int argc, char **argv)
{
	struct gsc_index *ix;
	int rc = CLI_OK;
	if (argc == 0) {
		fprintf(stderr, "gsc-index: remove: no names given\n");
		return CLI_USAGE;
	}
	if (open_store(c, 0, &ix))
		return CLI_FAIL;
	for (int i = 0; i < argc; i++)
		if (gsc_index_remove(ix, argv[i])) {
			fprintf(stderr, "gsc-index: %s\n", gsc_index_errmsg(ix));
			rc = CLI_FAIL;
		}
	/* The prefilter saved and the graph updated for the store as it is
	 * now, as build does. */
	if (gsc_index_prefilter_sync(ix, NULL)) {
		fprintf(stderr, "gsc-index: %s\n", gsc_index_errmsg(ix));
		rc = CLI_FAIL;
	}
	int g;
	if (!c->no_graph && (g = update_graph(c, ix, 0)))
		rc = g;
	gsc_index_close(ix);
	return rc;
}

static int
list_one(const struct gsc_index_shape *s, void *ctx)
{
	const struct common *c = ctx;
	if (c->json) {
		static int first = 1;
		printf("%s{\"name\": ", first ? "" : ", ");
		cli_json_string(stdout, s->name);
		printf(", \"label\": ");
		if (s->label)
			cli_json_string(stdout, s->label);
		else
			printf("null");
		printf(", \"path\": ");
		cli_json_string(stdout, s->path);
		printf("}");
		first = 0;
	} else {
		cli_tsv_field(stdout, s->name);
		putchar('\t');
		cli_tsv_field(stdout, s->label ? s->label : "-");
		putchar('\t');
		cli_tsv_field(stdout, s->path);
		putchar('\n');
	}
	return 0;
}

static int
cmd_list(struct common *c)
{
	struct gsc_index *ix;
	if (open_store(c, GSC_INDEX_READONLY, &ix))
		return CLI_FAIL;
	if (c->json)
		printf("[");
	int rc = gsc_index_foreach(ix, 0, list_one, c);
	if (c->json)
		printf("]\n");
	if (rc)
		fprintf(stderr, "gsc-index: %s\n", gsc_index_errmsg(ix));
	gsc_index_close(ix);
	return rc ? CLI_FAIL : CLI_OK;
}

static int
cmd_info(struct common *c)
{
	struct gsc_index *ix;
	struct gsc_index_info in;
	if (open_store(c, GSC_INDEX_READONLY, &ix))
		return CLI_FAIL;
	int rc = gsc_index_info(ix, &in);
	if (rc) {
		fprintf(stderr, "gsc-index: %s\n", gsc_index_errmsg(ix));
	} else {
		printf("store       %s\n", c->db);
		printf("schema      %d (generation %lld)\n", in.schema, (long long)in.generation);
		printf("shapes      %zu (%zu labelled, %zu classes)\n", in.shapes,
		       in.labelled, in.classes);
		printf("descriptor  %zu points x %zu floats, pooled %zu floats\n",
		       in.points, in.dim, in.pooled_dim);
		printf("parameters  %s\n", in.params);
		printf("on disk     database %.1f MB (descriptors %.1f MB), prefilter %.1f MB\n",
		       in.db_bytes / 1e6, in.desc_bytes / 1e6, in.prefilter_bytes / 1e6);
	}
	gsc_index_close(ix);
	return rc ? CLI_FAIL : CLI_OK;
}

static int
cmd_rebuild(struct common *c)
{
	struct gsc_index *ix;
	struct gsc_err e;
	/* Opened without parameters: the point is to change them. */
	if (gsc_index_open(c->db, 0, NULL, &ix, &e)) {
		fprintf(stderr, "gsc-index: %s\n", e.msg);
		return CLI_FAIL;
	}
	struct progress pr;
	progress_init(&pr, "gsc-index: rebuilding");
	signal(SIGINT, on_signal);
	int rc = gsc_index_rebuild(ix, &c->so.desc, progress_cb, &pr);
	progress_end(&pr);
	if (!rc)
		rc = gsc_index_prefilter_sync(ix, NULL);
	if (rc) {
		fprintf(stderr, "gsc-index: %s\n", gsc_index_errmsg(ix));
		gsc_index_close(ix);
		return CLI_FAIL;
	}
	/* The rebuild dropped the graph (its costs were of the old
	 * descriptors). */
	rc = c->no_graph ? 0 : update_graph(c, ix, 1);
	gsc_index_close(ix);
	return rc;
}

/* graph --db S0 ... --db SP-1 under mpirun -n P: one shard a rank
 * (gsc_dist_graph_shards), every rank writing its own. */
static int
graph_shards_mpi(struct common *c, struct gsc_dist *dist)
{
	struct gsc_err e;
	struct progress pr;
	size_t rows = 0;
	int rank = gsc_dist_rank(dist), ranks = gsc_dist_size(dist);
	if (c->ndb != (size_t)ranks) {
		if (rank == 0)
			fprintf(stderr, "gsc-index: graph across shards under mpirun -n %d: give %d "
					"--db, one a rank (%zu given)\n", ranks, ranks, c->ndb);
		return CLI_USAGE;
	}
	if (rank == 0) {
		progress_init(&pr, "gsc-index: neighbour graph across the shards (rank 0's rows)");
		signal(SIGINT, on_signal);
	}
	int rc = gsc_dist_graph_shards(dist, c->dbs, c->ndb, &c->qo, rank ? NULL : progress_cb,
				       rank ? NULL : &pr, &rows, &e);
	if (rank)
		return rc ? CLI_FAIL : CLI_OK;
	progress_end(&pr);
	if (rc) {
		fprintf(stderr, "gsc-index: %s\n", e.msg);
		return rc == GSC_EINTR && interrupted ? 130 : CLI_FAIL;
	}
	double dt = now() - pr.t0;
	if (!quiet)
		fprintf(stderr, "gsc-index: neighbour graph across %zu shards, one a rank: %zu "
			"shapes, %zu rows computed (%.2f s, %.1f ms a row)\n", c->ndb, rows, rows, dt,
			rows ? 1e3 * dt / (double)rows : 0);
	return CLI_OK;
}

/* graph --db S0 --db S1 ...: the graph across the shards of a
 * collection, in each shard for its own shapes. */
static int
cmd_graph_shards(struct common *c)
{
	struct gsc_index **ix = calloc(c->ndb, sizeof *ix);
	struct gsc_graph_stats st;
	struct gsc_err e;
	struct progress pr;
	int rc = CLI_FAIL;
	if (!ix) {
		fprintf(stderr, "gsc-index: out of memory\n");
		return CLI_FAIL;
	}
	for (size_t k = 0; k < c->ndb; k++)
		if (cli_store_missing("gsc-index", c->dbs[k], 1))
			goto out;
	if ((rc = cli_distinct_stores("gsc-index", c->dbs, c->ndb)))
		goto out;
	rc = CLI_FAIL;
	for (size_t k = 0; k < c->ndb; k++) {
		if (gsc_index_open(c->dbs[k], 0, NULL, &ix[k], &e)) {
			fprintf(stderr, "gsc-index: %s\n", e.msg);
			goto out;
		}
	}
	progress_init(&pr, "gsc-index: neighbour graph across the shards");
	signal(SIGINT, on_signal);
	int grc = gsc_index_graph_collection(ix, c->ndb, &c->qo, c->jobs, progress_cb, &pr, &st);
	progress_end(&pr);
	if (grc) {
		fprintf(stderr, "gsc-index: %s\n", gsc_index_errmsg(ix[0]));
		rc = grc == GSC_EINTR && interrupted ? 130 : CLI_FAIL;
		goto out;
	}
	double dt = now() - pr.t0;
	if (!quiet)
		fprintf(stderr, "gsc-index: neighbour graph across %zu shards: %zu shapes, %zu rows "
			"computed (%.2f s, %.1f ms a row)\n", c->ndb, st.rows, st.computed, dt,
			st.computed ? 1e3 * dt / (double)st.computed : 0);
	rc = CLI_OK;
out:
	for (size_t k = 0; k < c->ndb; k++)
		gsc_index_close(ix[k]);
	free(ix);
	return rc;
}

static int
cmd_graph(struct common *c)
{
	struct gsc_index *ix;
	if (c->ndb > 1)
		return cmd_graph_shards(c);
	if (open_store(c, 0, &ix))
		return CLI_FAIL;
	signal(SIGINT, on_signal);
	int rc = update_graph(c, ix, c->full);
	gsc_index_close(ix);
	return rc;
}

static int
cmd_shard(struct common *c)
{
	struct gsc_index *ix;
	if (!c->out || !c->shards) {
		fprintf(stderr, "gsc-index: shard: give --shards N and --out DIR (see --help)\n");
		return CLI_USAGE;
	}
	unsigned n = (unsigned)c->shards;
	size_t *counts = calloc(n, sizeof *counts);
	if (!counts) {
		fprintf(stderr, "gsc-index: out of memory\n");
		return CLI_FAIL;
	}
	/* Read only: the store split is never written. */
	if (open_store(c, GSC_INDEX_READONLY, &ix)) {
		free(counts);
		return CLI_FAIL;
	}
	struct progress pr;
	progress_init(&pr, "gsc-index: splitting");
	struct gsc_shard_opts so = {
		.graph = c->no_graph ? NULL : &c->qo, .jobs = c->jobs,
		.progress = progress_cb, .ctx = &pr,
	};
	signal(SIGINT, on_signal);
	signal(SIGTERM, on_signal);
	int rc = gsc_index_shard_split(ix, c->out, n, &so, counts);
	progress_end(&pr);
	if (rc) {
		fprintf(stderr, "gsc-index: %s\n", gsc_index_errmsg(ix));
		rc = rc == GSC_EINTR && interrupted ? 130 : CLI_FAIL;
	} else if (!quiet) {
		size_t total = 0;
		for (unsigned i = 0; i < n; i++) {
			char path[4200];
			gsc_index_shard_path(c->out, i, n, path, sizeof path);
			fprintf(stderr, "gsc-index: %s: %zu shapes\n", path, counts[i]);
			total += counts[i];
		}
		fprintf(stderr, "gsc-index: %s: %zu shapes in %u shards%s (%.2f s)\n", c->db,
			total, n, c->no_graph ? ", no neighbour graphs" : ", with the neighbour graph across them",
			now() - pr.t0);
	}
	free(counts);
	gsc_index_close(ix);
	return rc;
}

/* --shard I/N: 0, or CLI_USAGE after a one-line message. */
static int
parse_shard(const char *arg, unsigned *i, unsigned *n)
{
	const char *slash = strchr(arg, '/');
	char head[32];
	size_t a, b;
	if (!slash || (size_t)(slash - arg) >= sizeof head)
		goto bad;
	snprintf(head, sizeof head, "%.*s", (int)(slash - arg), arg);
	if (cli_parse_size(head, &a) || cli_parse_size(slash + 1, &b))
		goto bad;
	if (b < 2 || b > GSC_SHARDS_MAX || a >= b)
		goto bad;
	*i = (unsigned)a;
	*n = (unsigned)b;
	return 0;
bad:
	fprintf(stderr, "gsc-index: --shard '%s': expected I/N, N from 2 to %d, I from 0 to N-1\n",
		arg, GSC_SHARDS_MAX);
	return CLI_USAGE;
}

/* Rows in label order (then name order), for the picture. */
static const struct gsc_index_all *sort_all;

static int
perm_cmp(const void *x, const void *y)
{
	size_t a = *(const size_t *)x, b = *(const size_t *)y;
	const char *la = sort_all->label[a], *lb = sort_all->label[b];
	int r = strcmp(la ? la : "", lb ? lb : "");
	return r ? r : strcmp(sort_all->name[a], sort_all->name[b]);
}

/* The matrix as CSV (RFC 4180: names quoted where they need it, CRLF
 * line breaks), rows and columns in the store's order, written atomically. */
static int
write_csv(const char *path, const struct gsc_index_all *a, const double *D)
{
	struct cli_out *o;
	struct gsc_err e;
	FILE *f;
	if (cli_out_open(path, &o, &f, &e)) {
		fprintf(stderr, "gsc-index: %s\n", e.msg);
		return -1;
	}
	fputs("name", f);
	for (size_t j = 0; j < a->n; j++) {
		fputc(',', f);
		cli_csv_field(f, a->name[j]);
	}
	fputs("\r\n", f);
	for (size_t i = 0; i < a->n; i++) {
		cli_csv_field(f, a->name[i]);
		for (size_t j = 0; j < a->n; j++)
			fprintf(f, ",%.9g", D[i * a->n + j]);
		fputs("\r\n", f);
	}
	if (cli_out_commit(o, &e)) {
		fprintf(stderr, "gsc-index: %s\n", e.msg);
		return -1;
	}
	return 0;
}

/* The exact all-pairs matrix of the loaded store, with progress. */
static int
exact_matrix(const struct common *c, const struct gsc_index_all *a, double *D,
	     struct progress *pr, struct gsc_err *e)
{
	struct gsc_matrix_opts mo;
	gsc_matrix_opts_init(&mo);
	mo.match = c->so.match;
	mo.jobs = c->jobs;
	mo.progress = progress_cb;
	mo.ctx = pr;
	mo.names = a->name;
	mo.runner = c->qo.runner;
	return gsc_matrix(a->desc, a->n, &mo, D, e);
}

static int
cmd_matrix(struct common *c)
{
	struct gsc_index *ix;
	struct gsc_index_all *a = NULL;
	struct gsc_err e;
	double *D = NULL;
	size_t *perm = NULL;
	int rc = CLI_FAIL;
	char names[4096];
	if (!c->out && !c->png && !c->npy) {
		fprintf(stderr, "gsc-index: matrix: give --out FILE.csv, --npy FILE.npy and/or "
				"--png FILE.png\n");
		return CLI_USAGE;
	}
	if (c->npy && cli_npy_names_path(c->npy, names, sizeof names)) {
		fprintf(stderr, "gsc-index: matrix: --npy needs a file name (its names file "
				"goes beside it)\n");
		return CLI_USAGE;
	}
	const char *outs[] = {c->out, c->png, c->npy, c->npy ? names : NULL};
	if ((rc = cli_check_outputs("gsc-index", outs, 4, NULL, 0, c->db)))
		return rc;
	rc = CLI_FAIL;
	if (open_store(c, GSC_INDEX_READONLY, &ix))
		return CLI_FAIL;
	if (gsc_index_all_load(ix, &a)) {
		fprintf(stderr, "gsc-index: %s\n", gsc_index_errmsg(ix));
		goto out;
	}
	if (!(D = malloc((a->n ? a->n * a->n : 1) * sizeof *D)) ||
	    !(perm = malloc((a->n ? a->n : 1) * sizeof *perm))) {
		fprintf(stderr, "gsc-index: out of memory for a %zu x %zu matrix\n", a->n, a->n);
		goto out;
	}
	struct progress pr;
	progress_init(&pr, "gsc-index: matrix rows");
	signal(SIGINT, on_signal);
	int r = exact_matrix(c, a, D, &pr, &e);
	progress_end(&pr);
	if (r) {
		fprintf(stderr, "gsc-index: %s\n", e.msg);
		goto out;
	}
	/* Re-ranked by diffusion unless --rerank none: the matrix then holds
	 * the re-ranked dissimilarity. */
	if (c->so.rerank != CLI_RERANK_NONE) {
		double *R = malloc((a->n ? a->n * a->n : 1) * sizeof *R);
		if (!R || gsc_diffuse(D, a->n, &c->so.diffusion, R, &e)) {
			fprintf(stderr, "gsc-index: re-ranking: %s\n", R ? e.msg : "out of memory");
			free(R);
			goto out;
		}
		free(D);
		D = R;
	}
	/* The exports in the store's order, that of list (by name). */
	if (c->out && write_csv(c->out, a, D))
		goto out;
	if (c->npy && (cli_write_npy(c->npy, D, a->n, &e) ||
		       cli_write_names(names, a->name, a->n, &e))) {
		fprintf(stderr, "gsc-index: %s\n", e.msg);
		goto out;
	}
	if (c->png) {
		for (size_t i = 0; i < a->n; i++)
			perm[i] = i;
		sort_all = a;
		qsort(perm, a->n, sizeof *perm, perm_cmp);
		const char *base = strrchr(c->db, '/');
		char title[512];
		snprintf(title, sizeof title, "%s, %s descriptor, %s", base ? base + 1 : c->db,
			 a->n ? cli_desc_name(a->desc[0]->kind) : "no",
			 c->so.rerank != CLI_RERANK_NONE ? "re-ranked by diffusion" : "plain cost");
		if (cli_draw_matrix_titled(c->png, D, a->n, perm, a->label, title,
					   c->so.rerank != CLI_RERANK_NONE ? "re-ranked dissimilarity"
									   : "cost", &e)) {
			fprintf(stderr, "gsc-index: %s\n", e.msg);
			goto out;
		}
	}
	rc = CLI_OK;
out:
	free(D);
	free(perm);
	gsc_index_all_free(a);
	gsc_index_close(ix);
	return rc;
}

static void
print_eval(const char *what, const struct gsc_eval *ev, double secs)
{
	printf("%-12s", what);
	for (size_t r = 0; r < ev->ranks; r++)
		printf(" %4zu", ev->counts[r]);
	printf("  %6zu  %7.4f  %6.4f  %6.4f  %8.2f\n", ev->sum, ev->bullseye, ev->top1, ev->map,
	       secs);
}

static int
cmd_eval(struct common *c)
{
	struct gsc_index *ix;
	struct gsc_index_all *a = NULL;
	struct gsc_labels *lab = NULL;
	struct gsc_err e;
	double *D = NULL;
	int rc = CLI_FAIL;
	if (c->labels && gsc_labels_load(c->labels, &lab, &e)) {
		fprintf(stderr, "gsc-index: %s\n", e.msg);
		return CLI_FAIL;
	}
	if (open_store(c, GSC_INDEX_READONLY, &ix)) {
		gsc_labels_free(lab);
		return CLI_FAIL;
	}
	/* The exact and the prefiltered pass see one snapshot. */
	if (gsc_index_read_begin(ix) || gsc_index_all_load(ix, &a)) {
		fprintf(stderr, "gsc-index: %s\n", gsc_index_errmsg(ix));
		goto out;
	}
	size_t labelled = 0;
	for (size_t i = 0; i < a->n; i++) {
		if (c->labels) {
			const char *l = gsc_labels_find(lab, a->name[i]);
			free(a->label[i]);
			a->label[i] = l ? strdup(l) : NULL;
		}
		labelled += a->label[i] != NULL;
	}
	if (labelled < 2) {
		fprintf(stderr, "gsc-index: eval: %s has no class labels (give --labels FILE)\n",
			c->db);
		goto out;
	}
	size_t ranks = c->ranks;
	if (!ranks) {
		/* Default: one less than the largest class (10 for Kimia-99,
		 * 11 for Kimia-216). */
		for (size_t i = 0; i < a->n; i++) {
			size_t cs = 0;
			for (size_t k = 0; k < a->n; k++)
				cs += a->label[i] && a->label[k] && !strcmp(a->label[i], a->label[k]);
			if (cs > ranks + 1)
				ranks = cs - 1;
		}
	}
	if (!(D = malloc((a->n ? a->n * a->n : 1) * sizeof *D))) {
		fprintf(stderr, "gsc-index: out of memory\n");
		goto out;
	}
	struct gsc_eval ex, pf;
	struct progress pr;
	signal(SIGINT, on_signal);
	progress_init(&pr, "gsc-index: exact");
	double t0 = now();
	int r = exact_matrix(c, a, D, &pr, &e);
	progress_end(&pr);
	if (r) {
		fprintf(stderr, "gsc-index: %s\n", e.msg);
		goto out;
	}
	gsc_eval_matrix(D, a->n, a->label, ranks, &ex);
	double t1 = now();
	/* Each pipeline also re-ranked by diffusion over its matrix. */
	int rr = c->so.rerank != CLI_RERANK_NONE;
	struct gsc_eval exr, pfr, pfq;
	double *R = rr ? malloc(a->n * a->n * sizeof *R) : NULL;
	if (rr && (!R || gsc_diffuse(D, a->n, &c->so.diffusion, R, &e) ||
		   gsc_eval_matrix(R, a->n, a->label, ranks, &exr))) {
		fprintf(stderr, "gsc-index: re-ranking: %s\n", R ? e.msg : "out of memory");
		free(R);
		goto out;
	}
	double t1r = now();
	progress_init(&pr, "gsc-index: prefiltered");
	r = gsc_matrix_prefiltered(ix, a, &c->qo, c->jobs, D, progress_cb, &pr);
	progress_end(&pr);
	if (r) {
		fprintf(stderr, "gsc-index: %s\n", gsc_index_errmsg(ix));
		goto out;
	}
	gsc_eval_matrix(D, a->n, a->label, ranks, &pf);
	double t2 = now();
	if (rr && (gsc_diffuse(D, a->n, &c->so.diffusion, R, &e) ||
		   gsc_eval_matrix(R, a->n, a->label, ranks, &pfr))) {
		fprintf(stderr, "gsc-index: re-ranking: %s\n", e.msg);
		free(R);
		goto out;
	}
	double t2r = now();
	/* As gsc-query re-ranks: each shape a new query, diffused over the
	 * graph of the others' nearest. */
	if (rr && (gsc_diffuse_rows(D, a->n, &c->so.diffusion, R, &e) ||
		   gsc_eval_matrix(R, a->n, a->label, ranks, &pfq))) {
		fprintf(stderr, "gsc-index: re-ranking: %s\n", e.msg);
		free(R);
		goto out;
	}
	double t2q = now();
	free(R);
	printf("%zu queries, %zu labelled; rank r: queries whose r-th nearest other shape is of their class\n",
	       a->n, labelled);
	printf("%-12s", "pipeline");
	for (size_t k = 1; k <= ranks; k++)
		printf(" %4zu", k);
	printf("  %6s  %7s  %6s  %6s  %8s\n", "sum", "bullseye", "top1", "mAP", "seconds");
	print_eval("exact", &ex, t1 - t0);
	if (rr)
		print_eval("  +diffusion", &exr, t1r - t1);
	char what[64];
	snprintf(what, sizeof what, "K=%zu", c->qo.candidates);
	print_eval(what, &pf, t2 - t1r);
	if (rr) {
		print_eval("  +diffusion", &pfr, t2r - t2);
		print_eval("  +query", &pfq, t2q - t2r);
	}
	printf("prefilter loss: %zd of %zu (%.2f%%)\n", (ssize_t)ex.sum - (ssize_t)pf.sum,
	       ex.sum, ex.sum ? 100.0 * ((double)ex.sum - (double)pf.sum) / (double)ex.sum : 0);
	rc = CLI_OK;
out:
	free(D);
	gsc_labels_free(lab);
	gsc_index_all_free(a);
	gsc_index_close(ix);
	return rc;
}

static int run(struct common *c, const char *cmd, int rest, char **args);

static void
usage(FILE *f, size_t candidates)
{
	fprintf(f,
		"Usage: gsc-index COMMAND [--db STORE] [options] [ARGS]\n"
		"Keeps every shape's contour and descriptors in an SQLite store, with a\n"
		"FLANN prefilter beside it (STORE.flann) for gsc-query.\n\n"
		"Commands:\n"
		"  build PATH...   index folders (walked recursively for .png .gif .pgm\n"
		"                  .pbm .ppm .pnm .jpg .jpeg .tif .tiff .bmp .webp, in\n"
		"                  any case) and files; creates the store if needed.\n"
		"                  Run again to add only new or changed files.\n"
		"  add PATH...     the same, into an existing store\n"
		"  remove NAME...  remove shapes by name\n"
		"  list            names, labels and paths (--json)\n"
		"  info            counts, parameters, sizes on disk\n"
		"  rebuild         recompute every descriptor from the stored contours\n"
		"                  with the descriptor options given (default: defaults),\n"
		"                  in this gsc's layout (a store of schema 1 moves to 2)\n"
		"  graph           bring the neighbour graph up to date (--full: every\n"
		"                  row); build, add, remove and rebuild do it themselves.\n"
		"                  With --db repeated (the shards of one collection, as\n"
		"                  gsc-query takes them): the graph across the shards,\n"
		"                  every row, each shard keeping its own shapes' rows;\n"
		"                  a query over the same shards in the same order\n"
		"                  re-ranks with it until any of them changes\n"
		"  matrix          all-pairs dissimilarity: --out m.csv and/or --png m.png\n"
		"  eval            retrieval scores (Kimia rank counts, bull's eye, top-1)\n"
		"                  of the exact rerank and the prefiltered pipeline\n"
		"  shard           split the store by shape name into --shards N stores\n"
		"                  DIR/shard-I-of-N.db, I = 0..N-1 (--out DIR: the folder\n"
		"                  must exist, no such file may); the rows copied as\n"
		"                  stored, each shard with its prefilter, and the\n"
		"                  neighbour graph across the shards (as graph with\n"
		"                  every shard's --db: the graph across them)\n"
		"  Under mpirun -n P, graph, matrix and eval spread their rows over the P\n"
		"  processes (rank 0 writes; the same result as one process).\n\n"
		"Options:\n"
		"  --db STORE        the store (default: $GSC_DB if set, else %s in the\n"
		"                    current folder); graph takes it repeated\n"
		"  --labels TSV      file<TAB>class lines (header first) for build, add, eval\n"
		"  --jobs N          threads (default: all cores)\n"
		"  --out FILE        matrix CSV (- for standard output); shard: the folder\n"
		"  --shards N        shard: the number of shards, 2 to %d\n"
		"  --shard I/N       build, add: only the files whose shape name falls in\n"
		"                    shard I of N (as shard splits), so that N machines\n"
		"                    each build their own part\n"
		"  --npy FILE        matrix as a NumPy .npy (float64, n x n), and the\n"
		"                    names, one a line, in FILE without .npy + .names.txt\n"
		"                    (CSV and .npy rows and columns: the order of list)\n"
		"  --png FILE        matrix picture, ordered by label\n"
		"  --ranks R         eval ranks (default: largest class size - 1)\n"
		"  --candidates K    eval: prefilter candidates (default %zu)\n"
		"  --refine R        eval: dp/hungarian rerank the best R of the K\n"
		"                    ranked by the anchor matching (as gsc-query)\n"
		"  --json            list as JSON\n"
		"  --no-graph        build, add, remove, rebuild: leave the neighbour\n"
		"                    graph as it is (queries are then not re-ranked);\n"
		"                    shard: no graph across the shards\n"
		"  --full            graph: compute every row again\n"
		"  --quiet           no progress, summaries or warnings; errors only\n"
		"  --version         print the version and exit\n"
		"  -h, --help        this help\n\n",
		CLI_STORE_DEFAULT, GSC_SHARDS_MAX, candidates);
	cli_shape_help(f);
	cli_rerank_help(f);
	fprintf(f, "\nDescriptor options apply to build (a new store) and rebuild; an\n"
		   "existing store refuses options that differ from its own.\n"
		   "Matching options apply to matrix and eval; re-ranking too: matrix\n"
		   "writes the re-ranked dissimilarity unless --rerank none, eval prints\n"
		   "each pipeline plain and re-ranked.\n\n"
		   "Exit status: 0 success, 1 failure, 2 usage error, 3 built but some\n"
		   "files were skipped (reported above), 130 interrupted (resumable).\n");
}

int
main(int argc, char **argv)
{
	cli_malloc_policy();
	struct common c = {0};
	const char *dbs[GSC_SHARDS_MAX];
	enum { OPT_DB = 1, OPT_LABELS, OPT_JOBS, OPT_OUT, OPT_PNG, OPT_RANKS,
	       OPT_CAND, OPT_JSON, OPT_REFINE, OPT_NO_GRAPH, OPT_FULL, OPT_NPY,
	       OPT_SHARDS, OPT_SHARD };
	const struct option own[] = {
		{"db", required_argument, NULL, OPT_DB},
		{"labels", required_argument, NULL, OPT_LABELS},
		{"jobs", required_argument, NULL, OPT_JOBS},
		{"out", required_argument, NULL, OPT_OUT},
		{"png", required_argument, NULL, OPT_PNG},
		{"npy", required_argument, NULL, OPT_NPY},
		{"ranks", required_argument, NULL, OPT_RANKS},
		{"candidates", required_argument, NULL, OPT_CAND},
		{"json", no_argument, NULL, OPT_JSON},
		{"refine", required_argument, NULL, OPT_REFINE},
		{"no-graph", no_argument, NULL, OPT_NO_GRAPH},
		{"full", no_argument, NULL, OPT_FULL},
		{"shards", required_argument, NULL, OPT_SHARDS},
		{"shard", required_argument, NULL, OPT_SHARD},
		{"help", no_argument, NULL, 'h'},
		{NULL, 0, NULL, 0},
	};
	struct option opts[64];
	cli_opts_merge_rerank(opts, sizeof opts / sizeof opts[0], own);
	cli_shape_opts_init(&c.so, argc, argv);
	gsc_query_opts_init(&c.qo);
	opterr = 0;
	int ch;
	while ((ch = getopt_long(argc, argv, "h", opts, NULL)) != -1) {
		switch (ch) {
		case OPT_DB:
			if (c.ndb < GSC_SHARDS_MAX)
				dbs[c.ndb] = optarg;
			c.ndb++;
			c.db = dbs[0];
			break;
		case OPT_LABELS: c.labels = optarg; break;
		case OPT_OUT: c.out = optarg; break;
		case OPT_PNG: c.png = optarg; break;
		case OPT_NPY: c.npy = optarg; break;
		case OPT_JSON: c.json = 1; break;
		case OPT_NO_GRAPH: c.no_graph = 1; break;
		case OPT_FULL: c.full = 1; break;
		case OPT_JOBS:
			if (cli_opt_count("gsc-index", "jobs", optarg, 1, 256, &c.jobs))
				return CLI_USAGE;
			break;
		case OPT_SHARDS:
			if (cli_opt_count("gsc-index", "shards", optarg, 2, GSC_SHARDS_MAX, &c.shards))
				return CLI_USAGE;
			break;
		case OPT_SHARD:
			if (parse_shard(optarg, &c.shard, &c.of))
				return CLI_USAGE;
			break;
		case OPT_RANKS:
			if (cli_opt_count("gsc-index", "ranks", optarg, 1, 64, &c.ranks))
				return CLI_USAGE;
			break;
		case OPT_CAND:
			if (cli_opt_count("gsc-index", "candidates", optarg, 1, GSC_QUERY_MAX_CANDIDATES,
					  &c.qo.candidates))
				return CLI_USAGE;
			break;
		case OPT_REFINE:
			if (cli_opt_count("gsc-index", "refine", optarg, 0, GSC_QUERY_MAX_CANDIDATES,
					  &c.qo.refine))
				return CLI_USAGE;
			break;
		case 'h': usage(stdout, c.qo.candidates); return CLI_OK;
		case '?':
			fprintf(stderr, "gsc-index: unknown or incomplete option '%s' (see --help)\n",
				argv[optind - 1]);
			return CLI_USAGE;
		default:
			if (cli_shape_opt("gsc-index", ch, optarg, &c.so))
				return CLI_USAGE;
		}
	}
	if (c.so.version)
		return cli_version("gsc-index");
	if (optind >= argc) {
		fprintf(stderr, "gsc-index: no command (see --help)\n");
		return CLI_USAGE;
	}
	const char *cmd = argv[optind++];
	quiet = c.so.quiet;
	if (c.shards && strcmp(cmd, "shard")) {
		fprintf(stderr, "gsc-index: --shards is an option of shard, not of %s\n", cmd);
		return CLI_USAGE;
	}
	if (c.of && strcmp(cmd, "build") && strcmp(cmd, "add")) {
		fprintf(stderr, "gsc-index: --shard is an option of build and add, not of %s\n", cmd);
		return CLI_USAGE;
	}
	if (c.ndb > 1 && strcmp(cmd, "graph")) {
		fprintf(stderr, "gsc-index: --db given %zu times: only graph takes the shards of a "
				"collection\n", c.ndb);
		return CLI_USAGE;
	}
	if (c.ndb > GSC_SHARDS_MAX) {
		fprintf(stderr, "gsc-index: graph: at most %d shards (%zu given)\n", GSC_SHARDS_MAX,
			c.ndb);
		return CLI_USAGE;
	}
	c.dbs = dbs;
	int explicit;
	c.db = cli_store(c.db, &explicit);
	/* Every command but build needs the store to exist (the shards of
	 * graph: each where it is opened, which under mpirun is its rank's
	 * machine). */
	if (strcmp(cmd, "build") && c.ndb < 2 && cli_store_missing("gsc-index", c.db, explicit))
		return CLI_FAIL;
	struct gsc_err e;
	if (gsc_desc_opts_check(&c.so.desc, &e) || gsc_match_opts_check(&c.so.match, &e)) {
		fprintf(stderr, "gsc-index: %s\n", e.msg);
		return CLI_USAGE;
	}
	/* The matching and re-ranking options of every command's queries
	 * (graph rows, the prefiltered matrix), set once. */
	cli_query_opts(&c.so, &c.qo);
	/* Under mpirun (MPI_Init only then): rank 0 runs the command, the
	 * other ranks compute the rows of its batch jobs. */
	struct gsc_dist *dist;
	if (gsc_dist_init(&dist, &e)) {
		fprintf(stderr, "gsc-index: %s\n", e.msg);
		return CLI_FAIL;
	}
	int rc;
	if (dist && c.ndb > 1) {
		rc = graph_shards_mpi(&c, dist);
	} else if (dist && strcmp(cmd, "graph") && strcmp(cmd, "matrix") && strcmp(cmd, "eval")) {
		if (gsc_dist_rank(dist) == 0)
			fprintf(stderr, "gsc-index: %s runs as one process; under mpirun only graph, "
					"matrix and eval do\n", cmd);
		rc = CLI_USAGE;
	} else if (gsc_dist_rank(dist) > 0) {
		rc = gsc_dist_serve(dist, c.db, c.jobs, &e) ? CLI_FAIL : CLI_OK;
		if (rc)
			fprintf(stderr, "gsc-index: rank %d: %s\n", gsc_dist_rank(dist), e.msg);
	} else {
		c.qo.runner = gsc_dist_runner(dist);
		rc = run(&c, cmd, argc - optind, argv + optind);
	}
	gsc_dist_end(dist);
	return rc;
}

/* The command cmd with its arguments. */
static int
run(struct common *c, const char *cmd, int rest, char **args)
{
	if (!strcmp(cmd, "build"))
		return cmd_build(c, rest, args, 1);
	if (!strcmp(cmd, "add"))
		return cmd_build(c, rest, args, 0);
	if (!strcmp(cmd, "remove"))
		return cmd_remove(c, rest, args);
	if (rest) {
		fprintf(stderr, "gsc-index: %s: unexpected argument '%s'\n", cmd, args[0]);
		return CLI_USAGE;
	}
	if (!strcmp(cmd, "list"))
		return cmd_list(c);
	if (!strcmp(cmd, "info"))
		return cmd_info(c);
	if (!strcmp(cmd, "rebuild"))
		return cmd_rebuild(c);
	if (!strcmp(cmd, "graph"))
		return cmd_graph(c);
	if (!strcmp(cmd, "matrix"))
		return cmd_matrix(c);
	if (!strcmp(cmd, "eval"))
		return cmd_eval(c);
	if (!strcmp(cmd, "shard"))
		return cmd_shard(c);
	fprintf(stderr, "gsc-index: unknown command '%s' (see --help)\n", cmd);
	return CLI_USAGE;
}
