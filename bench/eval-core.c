/* eval-core: the retrieval experiment on one labelled image folder, straight
 * through the core library (no index): descriptors for every shape, the
 * all-pairs correspondence cost, and the Kimia rank counts.  Used to choose
 * the defaults by measurement; gsc-index eval is the product's version. */
#include <getopt.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#include "bench.h"
#include "cli.h"

struct item {
	char file[512], cls[512];
	struct gsc_desc *d;
};

struct job {
	struct item *it;
	size_t n, next;
	const struct gsc_match_opts *mo;
	double *D;
	pthread_mutex_t mu;
	int rc;
};

static void *
worker(void *arg)
{
	struct job *j = arg;
	struct gsc_match_ws *ws = gsc_match_ws_new();
	struct gsc_err err;
	if (!ws)
		return NULL;
	for (;;) {
		pthread_mutex_lock(&j->mu);
		size_t i = j->next++;
		pthread_mutex_unlock(&j->mu);
		if (i >= j->n)
			break;
		for (size_t k = 0; k < j->n; k++) {
			double c = 0;
			if (k != i && gsc_match(ws, j->it[i].d, j->it[k].d, j->mo,
						&c, NULL, NULL, &err))
				j->rc = -1;
			j->D[i * j->n + k] = c;
		}
	}
	gsc_match_ws_free(ws);
	return NULL;
}

static int
cmp_idx(const void *a, const void *b, void *ctx)
{
	const double *row = ctx;
	size_t x = *(const size_t *)a, y = *(const size_t *)b;
	return (row[x] > row[y]) - (row[x] < row[y]);
}

/* qsort_r is a GNU extension; a small insertion sort keeps this portable. */
static void
sort_idx(size_t *idx, size_t n, const double *row)
{
	for (size_t i = 1; i < n; i++) {
		size_t v = idx[i], j = i;
		while (j > 0 && cmp_idx(&idx[j - 1], &v, (void *)row) > 0) {
			idx[j] = idx[j - 1];
			j--;
		}
		idx[j] = v;
	}
}

int
main(int argc, char **argv)
{
	struct cli_shape_opts so;
	size_t ranks = 0, jobs = 2, expect_min = 0;
	const char *csv = NULL;
	int quiet = 0;
	enum { OPT_RANKS = 1, OPT_JOBS, OPT_CSV, OPT_QUIET, OPT_EXPECT };
	const struct option own[] = {
		{"ranks", required_argument, NULL, OPT_RANKS},
		{"jobs", required_argument, NULL, OPT_JOBS},
		{"csv", required_argument, NULL, OPT_CSV},
		{"quiet", no_argument, NULL, OPT_QUIET},
		{"expect-min", required_argument, NULL, OPT_EXPECT},
		{NULL, 0, NULL, 0},
	};
	struct option opts[64];
	cli_opts_merge(opts, sizeof opts / sizeof opts[0], own);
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
	struct job j = {.it = it, .n = n, .mo = &so.match, .D = D};
	pthread_mutex_init(&j.mu, NULL);
	pthread_t th[64];
	if (jobs > 64)
		jobs = 64;
	for (size_t k = 0; k < jobs; k++)
		pthread_create(&th[k], NULL, worker, &j);
	for (size_t k = 0; k < jobs; k++)
		pthread_join(th[k], NULL);
	double t2 = bench_now();
	if (j.rc) {
		fprintf(stderr, "eval-core: a match failed\n");
		return CLI_FAIL;
	}
	/* Class sizes, for the default rank count and the bull's eye. */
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
	size_t *cnt = calloc(ranks, sizeof *cnt), *idx = malloc(n * sizeof *idx);
	size_t bull = 0, bullmax = 0, sum = 0;
	for (size_t i = 0; i < n; i++) {
		size_t m = 0, cs = 0;
		for (size_t k = 0; k < n; k++) {
			cs += !strcmp(it[i].cls, it[k].cls);
			if (k != i)
				idx[m++] = k;
		}
		sort_idx(idx, m, D + i * n);
		for (size_t r = 0; r < ranks && r < m; r++)
			cnt[r] += !strcmp(it[idx[r]].cls, it[i].cls);
		/* Bull's eye: self included, among the 2 x class-size nearest. */
		size_t hits = 1;
		for (size_t r = 0; r + 1 < 2 * cs && r < m; r++)
			hits += !strcmp(it[idx[r]].cls, it[i].cls);
		bull += hits;
		bullmax += cs;
	}
	if (!quiet)
		printf("ranks:");
	for (size_t r = 0; r < ranks; r++) {
		if (!quiet)
			printf(" %zu", cnt[r]);
		sum += cnt[r];
	}
	printf("%s sum %zu  top1 %.4f  bullseye %.4f  desc %.1f us/shape  match %.2f us/pair\n",
	       quiet ? "" : "\n", sum, (double)cnt[0] / (double)n,
	       (double)bull / (double)bullmax, 1e6 * (t1 - t0) / (double)n,
	       1e6 * (t2 - t1) * (double)jobs / ((double)n * (double)(n - 1)));
	if (csv) {
		FILE *o = fopen(csv, "w");
		if (o) {
			fprintf(o, "name");
			for (size_t k = 0; k < n; k++)
				fprintf(o, ",%s", it[k].file);
			fprintf(o, "\n");
			for (size_t i = 0; i < n; i++) {
				fprintf(o, "%s", it[i].file);
				for (size_t k = 0; k < n; k++)
					fprintf(o, ",%.9g", D[i * n + k]);
				fprintf(o, "\n");
			}
			fclose(o);
		}
	}
	for (size_t i = 0; i < n; i++)
		gsc_desc_free(it[i].d);
	free(it);
	free(D);
	free(cnt);
	free(idx);
	if (sum < expect_min) {
		fprintf(stderr, "eval-core: rank-count sum %zu is below the expected %zu\n",
			sum, expect_min);
		return 1;
	}
	return 0;
}
