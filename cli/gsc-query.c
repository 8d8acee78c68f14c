/* gsc-query: the shapes of a store most similar to each query shape: the
 * prefilter's candidates reranked by the full correspondence cost.  The
 * store and its prefilter are opened once for every query given. */
#include <getopt.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <errno.h>

#include "cli.h"
#include "gsc-dist.h"
#include "gsc-query.h"

/* One query: a shape to load (file, gen: spec, "-") or a stored name. */
struct query {
	const char *spec;
	int stored;
};

static void
usage(FILE *f, const struct gsc_query_opts *q)
{
	fprintf(f,
		"Usage: gsc-query [options] SHAPE...\n"
		"   or: gsc-query [options] --name NAME... | --list FILE\n"
		"Prints the stored shapes most similar to each SHAPE (an image, a text\n"
		"contour, gen:NAME,... or - for standard input) or to the stored shape\n"
		"NAME: rank, name, label, cost (and the re-ranked score), tab-separated.\n"
		"With several queries each line starts with the query.\n\n"
		"Options:\n"
		"  --db STORE        the store built by gsc-index (default: $GSC_DB if\n"
		"                    set, else %s in the current folder); repeated:\n"
		"                    the shards of one collection, queried as one store:\n"
		"                    each stage of the pipeline runs on every shard and\n"
		"                    is merged (a last column / \"store\" names each\n"
		"                    hit's; re-ranked with the graph across them, if\n"
		"                    gsc-index graph made it); under mpirun, one a rank\n"
		"  --list FILE       also the queries listed in FILE, one a line (- for\n"
		"                    standard input; lines starting with # skipped)\n"
		"  --top N           results (default %zu)\n"
		"  --candidates K    prefilter candidates reranked (default %zu)\n"
		"  --refine R        with dp or hungarian: the anchor matching ranks the\n"
		"                    K candidates, the matcher reranks the best R\n"
		"                    (default %zu; 0 = the matcher on all K)\n"
		"  --exact           rerank every stored shape (no prefilter)\n"
		"  --name NAME       query by a stored shape (itself left out); may be\n"
		"                    repeated\n"
		"  --json            print {\"query\", \"rerank\", \"results\": [{\"rank\",\n"
		"                    \"name\", \"label\", \"cost\", \"score\" (re-ranked)}, ...]}\n"
		"                    a line per query (JSON Lines); a query that fails\n"
		"                    gives {\"query\", \"error\"}\n"
		"  --sheet FILE      draw the query and its hits as a PNG (Fig. 4), one\n"
		"                    query only (- for standard output)\n"
		"  --invert          swap shape and background in the query image\n"
		"  --quiet           no warnings, only errors\n"
		"  --version         print the version and exit\n"
		"  -h, --help        this help\n\n"
		"Matching options (descriptor options come from the store):\n"
		"  --matching best|anchor|hungarian|dp, --anchors N, --c1 X, --c2 X,\n"
		"  --penalty X, --occlusion X, --sc-weight X, --symmetric/--one-way,\n"
		"  --mirror/--no-mirror, --cost dissim|desc\n"
		"  (defaults as in gsc-match --help)\n"
		"Input options: --max-pixels N (as gsc-match)\n\n"
		"Re-ranking: with a neighbour graph in the store (gsc-index build\n"
		"computes it) the hits are re-ranked by diffusion over it by default;\n"
		"--rerank none gives the plain order, --rerank diffusion insists.\n"
		"  --rerank-k N, --rerank-scale N (as gsc-index; the graph must match)\n\n"
		"Under mpirun -n P, the stores (--db, P of them) are the ranks': only\n"
		"rank r opens the r-th, which may be on its own machine; the output is\n"
		"the one process's over the same files.\n\n"
		"Exit status: 0 success, 1 failure (of any query: the others are\n"
		"still answered), 2 usage error.\n",
		CLI_STORE_DEFAULT, q->top, q->candidates, q->refine);
}

/* What one query prints (and draws); the store is open in a read
 * snapshot. */
struct run {
	struct gsc_index **ix;    /* nix stores: the shards of one collection,
				   * open here (NULL: another rank's) */
	struct gsc_shard *shard;  /* nix: the stores as the queries see them */
	const char **db;
	size_t nix;
	struct gsc_query_opts qo;
	struct cli_shape_opts *so;
	const char *sheet;
	int json, many;
};

/* The first column of a line when several queries are answered. */
static void
query_prefix(const struct run *r, const char *q)
{
	if (!r->many)
		return;
	cli_tsv_field(stdout, q);
	putchar('\t');
}

/* A failed query: its message on standard error, and in JSON a line of
 * its own so that the output keeps one line a query. */
static int
query_failed(const struct run *r, const char *q, const char *msg)
{
	fprintf(stderr, "gsc-query: %s\n", msg);
	if (r->json) {
		printf("{\"query\": ");
		cli_json_string(stdout, q);
		printf(", \"error\": ");
		cli_json_string(stdout, msg);
		printf("}\n");
	}
	return CLI_FAIL;
}

static int
draw_sheet(const char *path, const char *qname, struct gsc_contour *qc,
	   struct gsc_index_shape **hs, const struct gsc_query_hit *hits, size_t nh)
{
	struct gsc_err err;
	struct gsc_contour **cs = calloc(nh + 1, sizeof *cs);
	char **top = calloc(nh + 1, sizeof *top), **bot = calloc(nh + 1, sizeof *bot);
	int bad = !cs || !top || !bot;
	if (!bad) {
		cs[0] = qc;
		const char *base = strrchr(qname, '/');
		top[0] = strdup(base ? base + 1 : qname);
		bot[0] = strdup("query");
		for (size_t i = 0; i < nh; i++) {
			char buf[128];
			cs[i + 1] = hs[i]->contour;
			top[i + 1] = strdup(hs[i]->name);
			snprintf(buf, sizeof buf, "%zu. %s  %.4g", i + 1,
				 hs[i]->label ? hs[i]->label : "", hits[i].cost);
			bot[i + 1] = strdup(buf);
		}
		bad = cli_draw_sheet(path, cs, nh + 1, top, bot, &err);
		if (bad)
			fprintf(stderr, "gsc-query: %s\n", err.msg);
	} else {
		fprintf(stderr, "gsc-query: out of memory\n");
	}
	for (size_t i = 0; top && bot && i <= nh; i++) {
		free(top[i]);
		free(bot[i]);
	}
	free(cs);
	free(top);
	free(bot);
	return bad ? CLI_FAIL : CLI_OK;
}

/* With several stores, each hit's "store" in JSON. */
struct store_of {
	const struct run *r;
	const struct gsc_query_result *res;
};

static void
hit_store(FILE *f, size_t i, void *ctx)
{
	const struct store_of *s = ctx;
	fputs(", \"store\": ", f);
	cli_json_string(f, s->r->db[s->res->store[i]]);
}

/* Answers one query: CLI_OK or CLI_FAIL (reported). */
static int
query_one(struct run *r, const struct query *q)
{
	struct gsc_err err;
	struct gsc_contour *qc = NULL;
	struct gsc_query_result res;
	int rc = CLI_FAIL;
	const char *qname = q->stored || strcmp(q->spec, "-") ? q->spec : "standard input";
	if (!q->stored && cli_load_contour(q->spec, &r->so->load, &qc, &err))
		return query_failed(r, qname, err.msg);
	if (gsc_query_collection(r->shard, r->nix, qc, q->stored ? q->spec : NULL, qname, &r->qo,
				 r->sheet ? GSC_GET_CONTOUR : 0, &res, &err)) {
		rc = query_failed(r, qname, err.msg);
		goto out;
	}
	const struct gsc_query_hit *hits = res.hits;
	struct gsc_index_shape **hs = res.shapes;
	size_t nh = res.n;
	int reranked = nh && !isnan(hits[0].score);
	struct store_of so = {r, &res};
	if (r->json) {
		cli_json_query(stdout, qname, hits, hs, nh, r->nix > 1 ? hit_store : NULL, &so);
	} else if (!(r->sheet && !strcmp(r->sheet, "-"))) {
		for (size_t i = 0; i < nh; i++) {
			query_prefix(r, qname);
			printf("%zu\t", i + 1);
			cli_tsv_field(stdout, hs[i]->name);
			putchar('\t');
			cli_tsv_field(stdout, hs[i]->label ? hs[i]->label : "-");
			printf("\t%.6g", hits[i].cost);
			if (reranked)
				printf("\t%.6g", hits[i].score);
			if (r->nix > 1) {
				putchar('\t');
				cli_tsv_field(stdout, r->db[res.store[i]]);
			}
			putchar('\n');
		}
	}
	if (r->sheet &&
	    draw_sheet(r->sheet, qname, qc ? qc : res.self->contour, hs, hits, nh))
		goto out;
	rc = CLI_OK;
out:
	gsc_query_result_free(&res);
	gsc_contour_free(qc);
	return rc;
}

/* The queries of --list FILE appended to *qs (*n of them, room for *cap):
 * lines of at most 4095 bytes, blank lines and lines starting with '#'
 * skipped.  Each entry owns its spec (freed by the caller: owned). */
static int
read_list(const char *path, struct query **qs, size_t *n, size_t *cap, char ***owned,
	  size_t *n_owned)
{
	FILE *f = stdin;
	char line[4096];
	long len;
	size_t lineno = 0;
	int rc = CLI_OK;
	/* Read once, in order: a pipe or a FIFO (--list <(find ...)) is
	 * fine here, unlike for an image; a folder is not. */
	struct stat st;
	if (strcmp(path, "-") && (!(f = fopen(path, "r")) || fstat(fileno(f), &st) ||
				  S_ISDIR(st.st_mode))) {
		int e = f && S_ISDIR(st.st_mode) ? EISDIR : errno;
		if (f)
			fclose(f);
		fprintf(stderr, "gsc-query: %s: cannot read: %s\n", path, strerror(e));
		return CLI_FAIL;
	}
	const char *shown = strcmp(path, "-") ? path : "standard input";
	while ((len = gsc_read_line(f, line, sizeof line)) != -1) {
		lineno++;
		if (len < 0) {
			fprintf(stderr, "gsc-query: %s: line %zu: %s\n", shown, lineno,
				len == -2 ? "longer than 4095 bytes" : "holds a NUL byte (not text)");
			rc = CLI_FAIL;
			break;
		}
		if (!len || line[0] == '#')
			continue;
		if (*n == *cap) {
			size_t nc = 2 * *cap + 64;
			struct query *nq = realloc(*qs, nc * sizeof *nq);
			if (!nq) {
				fprintf(stderr, "gsc-query: out of memory\n");
				rc = CLI_FAIL;
				break;
			}
			*qs = nq;
			*cap = nc;
		}
		/* Room doubles at each power of two (16 at first). */
		size_t k = *n_owned;
		if (!(k & (k - 1))) {
			char **no = realloc(*owned, (k < 8 ? 16 : 2 * k) * sizeof *no);
			if (!no) {
				fprintf(stderr, "gsc-query: out of memory\n");
				rc = CLI_FAIL;
				break;
			}
			*owned = no;
		}
		char *spec = strdup(line);
		if (!spec) {
			fprintf(stderr, "gsc-query: out of memory\n");
			rc = CLI_FAIL;
			break;
		}
		(*owned)[(*n_owned)++] = spec;
		(*qs)[(*n)++] = (struct query){spec, 0};
	}
	if (rc == CLI_OK && ferror(f)) {
		fprintf(stderr, "gsc-query: %s: read error\n", shown);
		rc = CLI_FAIL;
	}
	if (f != stdin)
		fclose(f);
	return rc;
}

int
main(int argc, char **argv)
{
	cli_malloc_policy();
	struct cli_shape_opts so;
	struct run r = {0};
	struct gsc_dist *dist = NULL;
	const char *list = NULL, **dbs = NULL;
	size_t ndb = 0;
	struct query *qs = NULL;
	char **owned = NULL;
	size_t nq = 0, cap = 0, n_owned = 0;
	int rc = CLI_FAIL;
	enum { OPT_DB = 2, OPT_TOP, OPT_CAND, OPT_EXACT, OPT_NAME, OPT_JSON,
	       OPT_SHEET, OPT_INVERT, OPT_REFINE, OPT_LIST };
	const struct option own[] = {
		{"db", required_argument, NULL, OPT_DB},
		{"top", required_argument, NULL, OPT_TOP},
		{"candidates", required_argument, NULL, OPT_CAND},
		{"exact", no_argument, NULL, OPT_EXACT},
		{"refine", required_argument, NULL, OPT_REFINE},
		{"name", required_argument, NULL, OPT_NAME},
		{"list", required_argument, NULL, OPT_LIST},
		{"json", no_argument, NULL, OPT_JSON},
		{"sheet", required_argument, NULL, OPT_SHEET},
		{"invert", no_argument, NULL, OPT_INVERT},
		{"help", no_argument, NULL, 'h'},
		{NULL, 0, NULL, 0},
	};
	struct option opts[64];
	cli_opts_merge_rerank(opts, sizeof opts / sizeof opts[0], own);
	cli_shape_opts_init(&so, argc, argv);
	gsc_query_opts_init(&r.qo);
	r.so = &so;
	/* The queries in the order given, --name entries among the shapes. */
	if (!(qs = malloc((size_t)argc * sizeof *qs)) ||
	    !(dbs = malloc(((size_t)argc + 1) * sizeof *dbs)) ||
	    !(r.ix = calloc((size_t)argc + 1, sizeof *r.ix))) {
		free(qs);
		free(dbs);
		fprintf(stderr, "gsc-query: out of memory\n");
		return CLI_FAIL;
	}
	cap = (size_t)argc;
	opterr = 0;
	int c;
	size_t stdin_uses = 0;
	/* "-" first: the shapes come as option 1, in their place. */
	while ((c = getopt_long(argc, argv, "-h", opts, NULL)) != -1) {
		switch (c) {
		case 1:
			qs[nq++] = (struct query){optarg, 0};
			stdin_uses += !strcmp(optarg, "-");
			break;
		case OPT_DB:
			dbs[ndb++] = optarg;
			break;
		case OPT_NAME: qs[nq++] = (struct query){optarg, 1}; break;
		case OPT_LIST:
			if (list) {
				fprintf(stderr, "gsc-query: --list given twice\n");
				goto usage;
			}
			list = optarg;
			break;
		case OPT_SHEET: r.sheet = optarg; break;
		case OPT_JSON: r.json = 1; break;
		case OPT_EXACT: r.qo.exact = 1; break;
		case OPT_INVERT: so.load.invert = 1; break;
		case OPT_TOP:
			if (cli_opt_count("gsc-query", "top", optarg, 1, GSC_QUERY_MAX_TOP, &r.qo.top))
				goto usage;
			break;
		case OPT_CAND:
			if (cli_opt_count("gsc-query", "candidates", optarg, 1,
					  GSC_QUERY_MAX_CANDIDATES, &r.qo.candidates))
				goto usage;
			break;
		case OPT_REFINE:
			if (cli_opt_count("gsc-query", "refine", optarg, 0, GSC_QUERY_MAX_CANDIDATES,
					  &r.qo.refine))
				goto usage;
			break;
		case 'h':
			usage(stdout, &r.qo);
			free(qs);
			return CLI_OK;
		case '?':
			fprintf(stderr, "gsc-query: unknown or incomplete option '%s' (see --help)\n",
				argv[optind - 1]);
			goto usage;
		default:
			if (cli_shape_opt("gsc-query", c, optarg, &so))
				goto usage;
		}
	}
	if (so.version) {
		rc = cli_version("gsc-query");
		goto out;
	}
	/* Under mpirun -n P (MPI_Init only then) with P stores: rank r holds
	 * the r-th, rank 0 runs the queries over all of them. */
	struct gsc_err derr;
	if (gsc_dist_init(&dist, &derr)) {
		fprintf(stderr, "gsc-query: %s\n", derr.msg);
		rc = CLI_FAIL;
		goto out;
	}
	int ranks = gsc_dist_size(dist), rank = gsc_dist_rank(dist);
	if (ranks > 1 && ndb != (size_t)ranks) {
		if (rank == 0)
			fprintf(stderr, "gsc-query: under mpirun -n %d each rank holds one store: "
					"give %d --db (%zu given)\n", ranks, ranks, ndb);
		goto usage;
	}
	if (rank > 0) {
		if ((rc = gsc_dist_serve_shard(dist, dbs[rank], &derr) ? CLI_FAIL : CLI_OK))
			fprintf(stderr, "gsc-query: rank %d: %s\n", rank, derr.msg);
		goto out;
	}
	if (so.desc_given) {
		fprintf(stderr, "gsc-query: descriptor options come from the store; "
				"use gsc-index rebuild to change them\n");
		goto usage;
	}
	/* After "--": shapes whose names start with '-'. */
	for (int i = optind; i < argc; i++) {
		qs[nq++] = (struct query){argv[i], 0};
		stdin_uses += !strcmp(argv[i], "-");
	}
	stdin_uses += list && !strcmp(list, "-");
	if (stdin_uses > 1) {
		fprintf(stderr, "gsc-query: standard input can be read once (one - among the "
				"shapes and --list)\n");
		goto usage;
	}
	if (list && read_list(list, &qs, &nq, &cap, &owned, &n_owned))
		goto out;
	if (!nq) {
		fprintf(stderr, "gsc-query: no query: give a shape, --name NAME or --list FILE "
				"(see --help)\n");
		goto usage;
	}
	if (r.sheet && nq > 1) {
		fprintf(stderr, "gsc-query: --sheet draws one query; %zu given\n", nq);
		goto usage;
	}
	r.many = nq > 1;
	struct gsc_err err;
	if (gsc_match_opts_check(&so.match, &err)) {
		fprintf(stderr, "gsc-query: %s\n", err.msg);
		goto usage;
	}
	cli_query_opts(&so, &r.qo);
	/* "-": the results go to standard output, unless the sheet does. */
	int sheet_out = r.sheet && !strcmp(r.sheet, "-");
	const char *outs[] = {sheet_out ? NULL : "-", r.sheet};
	const char *ins[1] = {nq == 1 && !qs[0].stored ? qs[0].spec : NULL};
	int explicit = ndb > 0;
	if (!ndb)
		dbs[ndb++] = cli_store(NULL, &explicit);
	r.db = dbs;
	/* Under MPI only the first store is here; the others are their
	 * ranks' (which say so if they cannot open them). */
	size_t here = ranks > 1 ? 1 : ndb;
	for (size_t k = 0; k < here; k++)
		if ((rc = cli_check_outputs("gsc-query", outs, 2, ins, 1, dbs[k])) ||
		    (rc = cli_store_missing("gsc-query", dbs[k], explicit)))
			goto out;
	if ((rc = cli_distinct_stores("gsc-query", dbs, here)))
		goto out;
	rc = CLI_FAIL;
	if (!(r.shard = calloc(ndb, sizeof *r.shard))) {
		fprintf(stderr, "gsc-query: out of memory\n");
		goto out;
	}
	for (; r.nix < ndb; r.nix++) {
		r.shard[r.nix].what = dbs[r.nix];
		if (r.nix >= here) {
			if (!(r.shard[r.nix].link = gsc_dist_shard_link(dist, (int)r.nix))) {
				fprintf(stderr, "gsc-query: out of memory\n");
				goto out;
			}
		} else if (gsc_index_open(dbs[r.nix], GSC_INDEX_READONLY, NULL, &r.ix[r.nix],
					  &err)) {
			fprintf(stderr, "gsc-query: %s\n", err.msg);
			goto out;
		}
		r.shard[r.nix].ix = r.ix[r.nix];
	}
	/* One snapshot (of each store here) for the parameters, the queries'
	 * descriptors, the searches and the hits' names: a rebuild
	 * committing meanwhile is not seen half-way (another rank's store:
	 * a snapshot a query). */
	for (size_t k = 0; k < here; k++)
		if (gsc_index_read_begin(r.ix[k])) {
			fprintf(stderr, "gsc-query: %s\n", gsc_index_errmsg(r.ix[k]));
			goto out;
		}
	/* A graph that no longer matches (other matching options, or shapes
	 * changed since) is left out of the default re-ranking: said once,
	 * as the plain order would otherwise come without a word. */
	if (ndb == 1 && here == 1 && !so.quiet)
		cli_graph_note("gsc-query", r.ix[0], &r.qo, dbs[0]);
	rc = CLI_OK;
	for (size_t i = 0; i < nq; i++)
		if (query_one(&r, &qs[i]))
			rc = CLI_FAIL;
	for (size_t k = 0; k < here; k++)
		gsc_index_read_end(r.ix[k]);
	if (fflush(stdout) || ferror(stdout)) {
		fprintf(stderr, "gsc-query: cannot write the output\n");
		rc = CLI_FAIL;
	}
out:
	for (size_t k = 0; r.ix && k < r.nix; k++)
		gsc_index_close(r.ix[k]);
	free(r.ix);
	free(r.shard);
	gsc_dist_end(dist);
	free(dbs);
	for (size_t i = 0; i < n_owned; i++)
		free(owned[i]);
	free(owned);
	free(qs);
	return rc;
usage:
	rc = CLI_USAGE;
	goto out;
}
