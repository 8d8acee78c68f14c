/* rerank: the re-ranking ablation.  Reads a cost matrix (the CSV of
 * gsc-index matrix or eval-core --csv) and class labels (a labels.tsv, or
 * the name up to its last '-' with --label-prefix), scores it plain and
 * re-ranked by the shipped diffusion (gsc_diffuse, gsc_eval_matrix) over a
 * grid of k, k_scale and iterations, and prints one row a setting.
 * --per-class N keeps the first N shapes of every class (a database of
 * smaller classes from the same matrix).
 * Usage: rerank [--labels TSV | --label-prefix] [--per-class N]
 *               [--k LIST] [--scale LIST] [--iter LIST] [--no-identity] CSV */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bench.h"
#include "gsc.h"

#define MAXN 20000

static char *names[MAXN], *labels[MAXN];

/* One CSV field at *s (RFC 4180 quotes understood) into a new string. */
static char *
field(char **s)
{
	char *p = *s, *out = malloc(strlen(p) + 1), *o = out;
	if (*p == '"') {
		for (p++; *p; p++) {
			if (*p == '"' && p[1] == '"')
				*o++ = *p++;
			else if (*p == '"')
				break;
			else
				*o++ = *p;
		}
		if (*p == '"')
			p++;
	} else {
		while (*p && *p != ',' && *p != '\r' && *p != '\n')
			*o++ = *p++;
	}
	*o = 0;
	if (*p == ',')
		p++;
	*s = p;
	return out;
}

/* Parses LIST ("5,10,20") into v; the count. */
static size_t
list(const char *s, size_t *v, size_t cap)
{
	size_t n = 0;
	char *end;
	while (*s && n < cap) {
		v[n++] = strtoull(s, &end, 10);
		s = *end == ',' ? end + 1 : end;
		if (end == s && !*end)
			break;
	}
	return n;
}

static void
row(const char *what, const double *D, size_t n, size_t ranks)
{
	struct gsc_eval ev;
	gsc_eval_matrix(D, n, labels, ranks, &ev);
	printf("%-28s %6zu  %7.4f  %6.4f  %6.4f\n", what, ev.sum, ev.bullseye, ev.top1, ev.map);
}

int
main(int argc, char **argv)
{
	const char *lab = NULL;
	int prefix = 0, identity = 1, query = 0;
	double alphas[16] = {0.9};
	size_t na = 1, steps = 20;
	size_t per_class[2] = {0, 0}, ks[32] = {10}, ss[32] = {10}, its[32] = {4}, nk = 1, ns = 1,
	       ni = 1;
	enum { O_LAB = 1, O_PREFIX, O_PER, O_K, O_S, O_I, O_NOID, O_QUERY, O_ALPHA, O_STEPS };
	const struct option opts[] = {
		{"labels", required_argument, NULL, O_LAB},
		{"label-prefix", no_argument, NULL, O_PREFIX},
		{"per-class", required_argument, NULL, O_PER},
		{"k", required_argument, NULL, O_K},
		{"scale", required_argument, NULL, O_S},
		{"iter", required_argument, NULL, O_I},
		{"no-identity", no_argument, NULL, O_NOID},
		{"query", no_argument, NULL, O_QUERY},
		{"alpha", required_argument, NULL, O_ALPHA},
		{"steps", required_argument, NULL, O_STEPS},
		{NULL, 0, NULL, 0},
	};
	int c;
	while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
		switch (c) {
		case O_LAB: lab = optarg; break;
		case O_PREFIX: prefix = 1; break;
		case O_PER:
			if (list(optarg, per_class, 2) == 1)
				per_class[1] = per_class[0];
			break;
		case O_K: nk = list(optarg, ks, 32); break;
		case O_S: ns = list(optarg, ss, 32); break;
		case O_I: ni = list(optarg, its, 32); break;
		case O_NOID: identity = 0; break;
		case O_QUERY: query = 1; break;
		case O_ALPHA: {
			char *p = optarg, *end;
			na = 0;
			while (*p && na < 16) {
				alphas[na++] = strtod(p, &end);
				p = *end == ',' ? end + 1 : end;
				if (end == p && !*end)
					break;
			}
			break;
		}
		case O_STEPS: steps = strtoull(optarg, NULL, 10); break;
		default: return 2;
		}
	}
	if (optind + 1 != argc || (!lab && !prefix)) {
		fprintf(stderr, "usage: rerank [--labels TSV | --label-prefix] [--per-class N] "
				"[--k LIST] [--scale LIST] [--iter LIST] [--no-identity] CSV\n");
		return 2;
	}
	FILE *f = fopen(argv[optind], "r");
	if (!f) {
		fprintf(stderr, "rerank: %s: cannot open\n", argv[optind]);
		return 77;
	}
	size_t cap = 1 << 20, n = 0;
	char *line = malloc(cap);
	double *D = NULL;
	size_t r = 0;
	while (fgets(line, (int)cap, f)) {
		char *s = line;
		free(field(&s));
		if (!D) {
			while (*s && *s != '\r' && *s != '\n' && n < MAXN)
				names[n++] = field(&s);
			D = malloc(n * n * sizeof *D);
			continue;
		}
		for (size_t j = 0; j < n; j++) {
			char *v = field(&s);
			D[r * n + j] = strtod(v, NULL);
			free(v);
		}
		r++;
	}
	fclose(f);
	if (!D || r != n) {
		fprintf(stderr, "rerank: %s: %zu rows for %zu names\n", argv[optind], r, n);
		return 1;
	}
	for (size_t i = 0; i < n; i++) {
		labels[i] = NULL;
		if (prefix) {
			labels[i] = strdup(names[i]);
			char *dash = strrchr(labels[i], '-');
			if (dash)
				*dash = 0;
		}
	}
	if (lab) {
		FILE *l = fopen(lab, "r");
		char ln[1024];
		while (l && fgets(ln, sizeof ln, l)) {
			char *tab = strchr(ln, '\t');
			if (!tab)
				continue;
			*tab = 0;
			tab[strcspn(tab + 1, "\r\n") + 1] = 0;
			for (size_t i = 0; i < n; i++)
				if (!strcmp(names[i], ln))
					labels[i] = strdup(tab + 1);
		}
		if (l)
			fclose(l);
	}
	/* Keep the first N of each class: the classes alternate between the
	 * two sizes given (in the order they first appear), so that one
	 * database holds classes of both. */
	if (per_class[0]) {
		size_t *keep = malloc(n * sizeof *keep), m = 0;
		for (size_t i = 0; i < n; i++) {
			size_t before = 0, first = i, rank = 0;
			for (size_t k = 0; k < i; k++)
				if (labels[i] && labels[k] && !strcmp(labels[i], labels[k])) {
					before++;
					first = first < k ? first : k;
				}
			/* The class's rank among classes, by first appearance. */
			for (size_t k = 0; k < first; k++) {
				int seen = 0;
				for (size_t q = 0; q < k && !seen; q++)
					seen = labels[q] && labels[k] && !strcmp(labels[q], labels[k]);
				rank += !seen;
			}
			if (before < per_class[rank % 2])
				keep[m++] = i;
		}
		double *E = malloc(m * m * sizeof *E);
		for (size_t a = 0; a < m; a++)
			for (size_t b = 0; b < m; b++)
				E[a * m + b] = D[keep[a] * n + keep[b]];
		for (size_t a = 0; a < m; a++) {
			names[a] = names[keep[a]];
			labels[a] = labels[keep[a]];
		}
		free(D);
		D = E;
		n = m;
		free(keep);
	}
	size_t maxcls = 0;
	for (size_t i = 0; i < n; i++) {
		size_t cs = 0;
		for (size_t k = 0; k < n; k++)
			cs += labels[i] && labels[k] && !strcmp(labels[i], labels[k]);
		maxcls = cs > maxcls ? cs : maxcls;
	}
	size_t ranks = maxcls > 1 ? maxcls - 1 : 1;
	printf("%zu shapes, largest class %zu, ranks 1..%zu\n", n, maxcls, ranks);
	printf("%-28s %6s  %7s  %6s  %6s  %s\n", "setting", "sum", "bullseye", "top1", "mAP",
	       "ms");
	row("plain", D, n, ranks);
	double *R = malloc(n * n * sizeof *R);
	struct gsc_diffusion_opts o;
	struct gsc_err err;
	gsc_diffusion_opts_init(&o);
	o.identity = identity;
	o.query_steps = steps;
	for (size_t a = 0; a < nk; a++)
		for (size_t b = 0; b < ns; b++)
			for (size_t t = 0; t < (query ? na : ni); t++) {
				char what[64];
				o.k = ks[a];
				o.k_scale = ss[b] ? ss[b] : ks[a];
				if (query)
					o.alpha = alphas[t];
				else
					o.iterations = its[t];
				double t0 = bench_now();
				if (query ? gsc_diffuse_rows(D, n, &o, R, &err)
					  : gsc_diffuse(D, n, &o, R, &err)) {
					fprintf(stderr, "rerank: %s\n", err.msg);
					return 1;
				}
				double t1 = bench_now();
				if (query)
					snprintf(what, sizeof what, "k %zu, scale %zu, a %.2f", o.k,
						 o.k_scale, o.alpha);
				else
					snprintf(what, sizeof what, "k %zu, scale %zu, iter %zu", o.k,
						 o.k_scale, o.iterations);
				struct gsc_eval ev;
				gsc_eval_matrix(R, n, labels, ranks, &ev);
				printf("%-28s %6zu  %7.4f  %6.4f  %6.4f  %.1f\n", what, ev.sum,
				       ev.bullseye, ev.top1, ev.map, 1e3 * (t1 - t0));
			}
	return 0;
}
