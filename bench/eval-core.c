/* eval-core: the retrieval experiment on one labelled image folder, straight
 * through the core library (no index): descriptors for every shape, the
 * all-pairs correspondence cost, and the Kimia rank counts.  Used to choose
 * the defaults by measurement; gsc-index eval is the product's version. */
#include <getopt.h>
#include <stdlib.h>
#include <string.h>

#include "bench.h"
#include "cli.h"

struct item {
	char file[512], cls[512];
	struct gsc_desc *d;
};

int
main(int argc, char **argv)
{
	struct cli_shape_opts so;
	size_t ranks = 0, jobs = 2, expect_min = 0, expect_rerank = 0;
	const char *csv = NULL;
	int quiet = 0;
	enum { OPT_RANKS = 1, OPT_JOBS, OPT_CSV, OPT_QUIET, OPT_EXPECT, OPT_EXPECT_RR };
	const struct option own[] = {
		{"ranks", required_argument, NULL, OPT_RANKS},
		{"jobs", required_argument, NULL, OPT_JOBS},
		{"csv", required_argument, NULL, OPT_CSV},
		{"quiet", no_argument, NULL, OPT_QUIET},
		{"expect-min", required_argument, NULL, OPT_EXPECT},
		{"expect-min-rerank", required_argument, NULL, OPT_EXPECT_RR},
		{NULL, 0, NULL, 0},
	};
	struct option opts[64];
	cli_opts_merge_rerank(opts, sizeof opts / sizeof opts[0], own);
	cli_shape_opts_init(&so, argc, argv);
	int c;
	while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
		if (c == OPT_RANKS) {
			if (cli_parse_size(optarg, &ranks))
				return CLI_USAGE;
		} else if (c == OPT_JOBS) {
			if (cli_parse_size(optarg, &jobs) || !jobs)
				return CLI_USAGE;
		} else if (c == OPT_CSV) {
			csv = optarg;
		} else if (c == OPT_QUIET) {
			quiet = 1;
		} else if (c == OPT_EXPECT) {
			if (cli_parse_size(optarg, &expect_min))
				return CLI_USAGE;
		} else if (c == OPT_EXPECT_RR) {
			if (cli_parse_size(optarg, &expect_rerank))
				return CLI_USAGE;
		} else if (c == '?' || cli_shape_opt("eval-core", c, optarg, &so)) {
			return CLI_USAGE;
		}
	}
	if (argc - optind != 1) {
		fprintf(stderr, "usage: eval-core [--ranks R] [--jobs N] [shape options] DIR\n");
		return CLI_USAGE;
	}
	const char *dir = argv[optind];
	char path[4096], line[512];
	snprintf(path, sizeof path, "%s/labels.tsv", dir);
	FILE *f = fopen(path, "r");
	if (!f) {
		fprintf(stderr, "eval-core: %s: cannot open\n", path);
		return 77;
	}
	struct item *it = NULL;
	size_t n = 0, cap = 0;
	int header = 1;
	while (fgets(line, sizeof line, f)) {
		if (header) {
			header = 0;
			continue;
		}
		char *tab = strchr(line, '\t');
		if (!tab)
			continue;
		*tab = 0;
		tab[strcspn(tab + 1, "\r\n") + 1] = 0;
		if (n == cap) {
			cap = cap ? 2 * cap : 128;
			it = realloc(it, cap * sizeof *it);
			if (!it)
				return CLI_FAIL;
		}
		snprintf(it[n].file, sizeof it[n].file, "%s", line);
		snprintf(it[n].cls, sizeof it[n].cls, "%s", tab + 1);
		it[n].d = NULL;
		n++;
	}
	fclose(f);
	struct gsc_err err;
	double t0 = bench_now();
	for (size_t i = 0; i < n; i++) {
		struct gsc_contour *ct = NULL;
		snprintf(path, sizeof path, "%s/%s", dir, it[i].file);
		if (gsc_contour_load(path, NULL, &ct, &err) ||
		    gsc_desc_compute(ct, &so.desc, &it[i].d, &err)) {
			fprintf(stderr, "eval-core: %s\n", err.msg);
			return CLI_FAIL;
		}
		gsc_contour_free(ct);
	}
	double t1 = bench_now();
	double *D = calloc(n * n, sizeof *D);
	struct gsc_desc **ds = malloc(n * sizeof *ds);
	char **labels = malloc(n * sizeof *labels);
	if (!D || !ds || !labels)
		return CLI_FAIL;
	for (size_t i = 0; i < n; i++) {
		ds[i] = it[i].d;
		labels[i] = it[i].cls;
	}
	struct gsc_matrix_opts mo;
	gsc_matrix_opts_init(&mo);
	mo.match = so.match;
	mo.jobs = jobs;
	if (gsc_matrix(ds, n, &mo, D, &err)) {
		fprintf(stderr, "eval-core: %s\n", err.msg);
		return CLI_FAIL;
	}
	double t2 = bench_now();
	/* The default rank count: one less than the largest class. */
	size_t maxcls = 0;
	for (size_t i = 0; i < n; i++) {
		size_t cs = 0;
		for (size_t k = 0; k < n; k++)
			cs += !strcmp(it[i].cls, it[k].cls);
		if (cs > maxcls)
			maxcls = cs;
	}
	if (!ranks)
		ranks = maxcls - 1;
	struct gsc_eval ev;
	if (gsc_eval_matrix(D, n, labels, ranks, &ev))
		return CLI_FAIL;
	size_t sum = ev.sum;
	if (!quiet) {
		printf("ranks:");
		for (size_t r = 0; r < ev.ranks; r++)
			printf(" %zu", ev.counts[r]);
	}
	printf("%s sum %zu  top1 %.4f  bullseye %.4f  map %.4f  desc %.1f us/shape  match %.2f us/pair\n",
	       quiet ? "" : "\n", sum, ev.top1, ev.bullseye, ev.map,
	       1e6 * (t1 - t0) / (double)n,
	       1e6 * (t2 - t1) * (double)jobs / ((double)n * (double)(n - 1)));
	/* Re-ranked by diffusion (unless --rerank none), on its own line. */
	size_t rsum = 0;
	if (so.rerank != CLI_RERANK_NONE) {
		double *R = malloc(n * n * sizeof *R), t3 = bench_now();
		struct gsc_eval er;
		if (!R || gsc_diffuse(D, n, &so.diffusion, R, &err) ||
		    gsc_eval_matrix(R, n, labels, ranks, &er)) {
			fprintf(stderr, "eval-core: re-ranking: %s\n", R ? err.msg : "out of memory");
			return CLI_FAIL;
		}
		if (!quiet) {
			printf("reranked:");
			for (size_t r = 0; r < er.ranks; r++)
				printf(" %zu", er.counts[r]);
		}
		printf("%s sum %zu  top1 %.4f  bullseye %.4f  map %.4f  diffusion k %zu scale %zu iter %zu, %.1f ms\n",
		       quiet ? "" : "\n", er.sum, er.top1, er.bullseye, er.map, so.diffusion.k,
		       so.diffusion.k_scale, so.diffusion.iterations, 1e3 * (bench_now() - t3));
		rsum = er.sum;
		free(R);
	}
	if (csv) {
		char **fn = malloc(n * sizeof *fn);
		for (size_t i = 0; fn && i < n; i++)
			fn[i] = it[i].file;
		if (!fn || bench_write_csv(csv, fn, D, n))
			fprintf(stderr, "eval-core: %s: cannot write\n", csv);
		free(fn);
	}
	for (size_t i = 0; i < n; i++)
		gsc_desc_free(it[i].d);
	free(it);
	free(D);
	free(ds);
	free(labels);
	if (sum < expect_min) {
		fprintf(stderr, "eval-core: rank-count sum %zu is below the expected %zu\n",
			sum, expect_min);
		return 1;
	}
	if (rsum < expect_rerank) {
		fprintf(stderr, "eval-core: re-ranked rank-count sum %zu is below the expected %zu\n",
			rsum, expect_rerank);
		return 1;
	}
	return 0;
}
