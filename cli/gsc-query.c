/* gsc-query: the shapes of a store most similar to a query shape: the
 * prefilter's candidates reranked by the full correspondence cost. */
#include <getopt.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "gsc-query.h"

static void
usage(FILE *f, const struct gsc_query_opts *q)
{
	fprintf(f,
		"Usage: gsc-query [options] --db STORE SHAPE\n"
		"       gsc-query [options] --db STORE --name NAME\n"
		"Prints the stored shapes most similar to SHAPE (an image, a text contour\n"
		"or gen:NAME,...) or to the stored shape NAME: rank, name, label, cost.\n\n"
		"Options:\n"
		"  --db STORE        the store built by gsc-index (required)\n"
		"  --top N           results (default %zu)\n"
		"  --candidates K    prefilter candidates reranked (default %zu)\n"
		"  --refine R        with dp or hungarian: the anchor matching ranks the\n"
		"                    K candidates, the matcher reranks the best R\n"
		"                    (default %zu; 0 = the matcher on all K)\n"
		"  --exact           rerank every stored shape (no prefilter)\n"
		"  --name NAME       query by a stored shape (itself left out)\n"
		"  --json            print {\"query\", \"rerank\", \"results\": [{\"rank\",\n"
		"                    \"name\", \"label\", \"cost\", \"score\" (re-ranked)}, ...]}\n"
		"  --sheet FILE      draw the query and its hits as a PNG (Fig. 4)\n"
		"  --invert          swap shape and background in the query image\n"
		"  -h, --help        this help\n\n"
		"Matching options (descriptor options come from the store):\n"
		"  --matching best|anchor|hungarian|dp, --anchors N, --c1 X, --c2 X,\n"
		"  --penalty X, --occlusion X, --sc-weight X, --symmetric/--one-way,\n"
		"  --mirror/--no-mirror, --cost dissim|desc\n"
		"  (defaults as in gsc-match --help)\n\n"
		"Re-ranking: with a neighbour graph in the store (gsc-index build\n"
		"computes it) the hits are re-ranked by diffusion over it by default;\n"
		"--rerank none gives the plain order, --rerank diffusion insists.\n"
		"  --rerank-k N, --rerank-scale N (as gsc-index; the graph must match)\n\n"
		"Exit status: 0 success, 1 failure, 2 usage error.\n",
		q->top, q->candidates, q->refine);
}

int
main(int argc, char **argv)
{
	struct cli_shape_opts so;
	struct gsc_query_opts qo;
	const char *db = NULL, *name = NULL, *sheet = NULL;
	int json = 0, rc = CLI_FAIL;
	enum { OPT_DB = 1, OPT_TOP, OPT_CAND, OPT_EXACT, OPT_NAME, OPT_JSON,
	       OPT_SHEET, OPT_INVERT, OPT_REFINE };
	const struct option own[] = {
		{"db", required_argument, NULL, OPT_DB},
		{"top", required_argument, NULL, OPT_TOP},
		{"candidates", required_argument, NULL, OPT_CAND},
		{"exact", no_argument, NULL, OPT_EXACT},
		{"refine", required_argument, NULL, OPT_REFINE},
		{"name", required_argument, NULL, OPT_NAME},
		{"json", no_argument, NULL, OPT_JSON},
		{"sheet", required_argument, NULL, OPT_SHEET},
		{"invert", no_argument, NULL, OPT_INVERT},
		{"help", no_argument, NULL, 'h'},
		{NULL, 0, NULL, 0},
	};
	struct option opts[64];
	cli_opts_merge_rerank(opts, sizeof opts / sizeof opts[0], own);
	cli_shape_opts_init(&so, argc, argv);
	gsc_query_opts_init(&qo);
	opterr = 0;
	int c;
	while ((c = getopt_long(argc, argv, "h", opts, NULL)) != -1) {
		switch (c) {
		case OPT_DB: db = optarg; break;
		case OPT_NAME: name = optarg; break;
		case OPT_SHEET: sheet = optarg; break;
		case OPT_JSON: json = 1; break;
		case OPT_EXACT: qo.exact = 1; break;
		case OPT_INVERT: so.load.invert = 1; break;
		case OPT_TOP:
			if (cli_opt_count("gsc-query", "top", optarg, 1, CLI_MAX_TOP, &qo.top))
				return CLI_USAGE;
			break;
		case OPT_CAND:
			if (cli_opt_count("gsc-query", "candidates", optarg, 1,
					  CLI_MAX_CANDIDATES, &qo.candidates))
				return CLI_USAGE;
			break;
		case OPT_REFINE:
			if (cli_opt_count("gsc-query", "refine", optarg, 0, CLI_MAX_CANDIDATES,
					  &qo.refine))
				return CLI_USAGE;
			break;
		case 'h': usage(stdout, &qo); return CLI_OK;
		case '?':
			fprintf(stderr, "gsc-query: unknown or incomplete option '%s' (see --help)\n",
				argv[optind - 1]);
			return CLI_USAGE;
		default:
			if (cli_shape_opt("gsc-query", c, optarg, &so))
				return CLI_USAGE;
		}
	}
	if (so.desc_given) {
		fprintf(stderr, "gsc-query: descriptor options come from the store; "
				"use gsc-index rebuild to change them\n");
		return CLI_USAGE;
	}
	if (!db) {
		fprintf(stderr, "gsc-query: --db STORE is required (see --help)\n");
		return CLI_USAGE;
	}
	if ((name != NULL) == (argc - optind == 1) || argc - optind > 1) {
		fprintf(stderr, "gsc-query: give one query shape, or --name NAME (see --help)\n");
		return CLI_USAGE;
	}
	struct gsc_err err;
	if (gsc_match_opts_check(&so.match, &err)) {
		fprintf(stderr, "gsc-query: %s\n", err.msg);
		return CLI_USAGE;
	}
	qo.match = so.match;
	qo.diffusion = so.diffusion;
	qo.rerank = so.rerank == CLI_RERANK_NONE ? GSC_RERANK_NONE
		    : so.rerank == CLI_RERANK_DIFFUSION ? GSC_RERANK_DIFFUSION
							: GSC_RERANK_AUTO;
	const char *qname = name ? name : argv[optind];
	/* "-": the results go to standard output already. */
	const char *outs[] = {"-", sheet}, *ins[] = {name ? NULL : qname};
	if ((rc = cli_check_outputs("gsc-query", outs, 2, ins, 1, db)))
		return rc;
	rc = CLI_FAIL;
	struct gsc_index *ix = NULL;
	struct gsc_index_shape *self = NULL;
	struct gsc_contour *qc = NULL;
	struct gsc_desc *qd = NULL;
	struct gsc_query_hit *hits = NULL;
	struct gsc_index_shape **hs = NULL;
	size_t nh = 0;
	if (gsc_index_open(db, GSC_INDEX_READONLY, NULL, &ix, &err)) {
		fprintf(stderr, "gsc-query: %s\n", err.msg);
		return CLI_FAIL;
	}
	/* One snapshot for the parameters, the query's descriptor, the
	 * search and the hits' names: a rebuild committing meanwhile is not
	 * seen half-way. */
	if (gsc_index_read_begin(ix)) {
		fprintf(stderr, "gsc-query: %s\n", gsc_index_errmsg(ix));
		goto out;
	}
	struct gsc_desc_opts params;
	gsc_index_params(ix, &params);
	if (name) {
		if (gsc_index_get(ix, name, GSC_GET_CONTOUR | GSC_GET_DESC, &self)) {
			fprintf(stderr, "gsc-query: %s\n", gsc_index_errmsg(ix));
			goto out;
		}
		qo.exclude = self->id;
		qd = self->desc;
		qc = self->contour;
	} else {
		if (cli_load_contour(qname, &so.load, &qc, &err)) {
			fprintf(stderr, "gsc-query: %s\n", err.msg);
			goto out;
		}
		if (gsc_desc_compute(qc, &params, &qd, &err)) {
			fprintf(stderr, "gsc-query: %s: %s\n", qname, err.msg);
			goto out;
		}
	}
	hits = calloc(qo.top, sizeof *hits);
	hs = calloc(qo.top, sizeof *hs);
	if (!hits || !hs) {
		fprintf(stderr, "gsc-query: out of memory\n");
		goto out;
	}
	if (gsc_query_run(ix, qd, &qo, hits, &nh)) {
		fprintf(stderr, "gsc-query: %s\n", gsc_index_errmsg(ix));
		goto out;
	}
	for (size_t i = 0; i < nh; i++)
		if (gsc_index_get_id(ix, hits[i].id, sheet ? GSC_GET_CONTOUR : 0, &hs[i])) {
			fprintf(stderr, "gsc-query: %s\n", gsc_index_errmsg(ix));
			goto out;
		}
	int reranked = nh && !isnan(hits[0].score);
	if (json) {
		cli_json_query(stdout, qname, hits, hs, nh, NULL, NULL);
	} else {
		for (size_t i = 0; i < nh; i++) {
			printf("%zu\t", i + 1);
			cli_tsv_field(stdout, hs[i]->name);
			putchar('\t');
			cli_tsv_field(stdout, hs[i]->label ? hs[i]->label : "-");
			printf("\t%.6g", hits[i].cost);
			if (reranked)
				printf("\t%.6g", hits[i].score);
			putchar('\n');
		}
	}
	gsc_index_read_end(ix);
	if (sheet) {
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
			bad = cli_draw_sheet(sheet, cs, nh + 1, top, bot, &err);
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
		if (bad)
			goto out;
	}
	if (fflush(stdout)) {
		fprintf(stderr, "gsc-query: cannot write the output\n");
		goto out;
	}
	rc = CLI_OK;
out:
	for (size_t i = 0; hs && i < nh; i++)
		gsc_index_shape_free(hs[i]);
	free(hs);
	free(hits);
	if (self) {
		gsc_index_shape_free(self);
	} else {
		gsc_desc_free(qd);
		gsc_contour_free(qc);
	}
	gsc_index_close(ix);
	return rc;
}
