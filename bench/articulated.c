/* articulated: the articulated-shape experiment of section 4 of the paper
 * (Ling and Jacobs' 8 objects x 5 articulations) on the generator's
 * articulated objects, whose true correspondence is known: the retrieval
 * counts of the paper (for each query, is the r-th most similar other
 * shape of the same object, r = 1..4: four counts out of 40; r = 1..K-1
 * for K poses) and the share of points matched within 2%, 5% and 10% of
 * the perimeter of their true match over every ordered pair of poses of
 * one object.  Every instance gets a random rotation and a scale of 0.8 to
 * 1.3, drawn from the seed.
 * Usage: articulated [shape options] [--objects N] [--poses K] [--seed N]
 *        [--noise PX] [--jobs N] [--png-dir DIR] [--per-object] [--csv FILE]
 *        [--shapes-dir DIR]
 * --shapes-dir writes every pose as an image (DIR/OBJECT-POSE.pgm) with
 * DIR/labels.tsv, so that the same set runs through a store (gsc-index
 * build, eval --ranks 4). */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "bench.h"
#include "cli.h"
#include "gsc-shapegen.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define MAXRANKS 16

struct item {
	size_t obj, pose;
	struct gsc_artic *a;
	struct gsc_shapegen_opts go;
	struct gsc_contour *c;
	struct gsc_desc *d;
};

static const double tol[3] = {0.02, 0.05, 0.10};

/* Share of a's points matched within each tolerance of their true match,
 * over a onto b, added to acc[3]. */
static int
correspondence(struct gsc_match_ws *ws, const struct item *a, const struct item *b,
	       const struct gsc_match_opts *mo, uint32_t *to, double *e, double *acc)
{
	struct gsc_err err;
	double c;
	if (gsc_match(ws, a->d, b->d, mo, &c, to, NULL, &err) ||
	    gsc_artic_match_errors(a->a, &a->go, a->d, b->a, &b->go, b->d, to, e)) {
		fprintf(stderr, "articulated: correspondence failed\n");
		return -1;
	}
	for (size_t p = 0; p < a->d->n; p++)
		for (int t = 0; t < 3; t++)
			acc[t] += (e[p] <= tol[t]) / (double)a->d->n;
	return 0;
}

/* Silhouettes, one sheet of poses per object, and the correspondence of
 * the first pose onto the last. */
static int
write_pictures(const char *dir, const struct item *it, size_t nobj,
	       size_t npose, const struct gsc_match_opts *mo)
{
	const char *const *names = gsc_artic_names();
	struct gsc_match_ws *ws = gsc_match_ws_new();
	struct gsc_contour **row = malloc(npose * sizeof *row);
	char **cap = malloc(npose * sizeof *cap), *text = malloc(npose * 160);
	char path[4096], title[256];
	struct gsc_err err;
	int rc = 0;
	if (!ws || !row || !cap || !text) {
		rc = -1;
		goto out;
	}
	if (mkdir(dir, 0777) && errno != EEXIST) {
		fprintf(stderr, "articulated: %s: cannot create\n", dir);
		rc = -1;
		goto out;
	}
	for (size_t o = 0; o < nobj && !rc; o++) {
		for (size_t k = 0; k < npose; k++) {
			const struct item *x = &it[o * npose + k];
			struct gsc_mask *m = NULL;
			double ang[32];
			size_t nj = gsc_artic_joints(x->a, NULL, ang, NULL, 32);
			size_t len = 0;
			cap[k] = text + 160 * k;
			cap[k][0] = 0;
			for (size_t q = 0; q < nj && q < 32 && len + 8 < 160; q++)
				len += (size_t)snprintf(cap[k] + len, 160 - len, "%s%.0f",
							q ? " " : "", ang[q] * 180 / M_PI);
			row[k] = x->c;
			snprintf(path, sizeof path, "%s/%s-%zu.png", dir, names[o], k);
			if (gsc_artic_render(x->a, &x->go, &m, &err) ||
			    cli_write_mask_png(path, m, &err)) {
				fprintf(stderr, "articulated: %s\n", err.msg);
				rc = -1;
			}
			gsc_mask_free(m);
		}
		snprintf(path, sizeof path, "%s/%s.png", dir, names[o]);
		if (!rc && cli_draw_sheet(path, row, npose, NULL, cap, &err)) {
			fprintf(stderr, "articulated: %s\n", err.msg);
			rc = -1;
		}
		const struct item *a = &it[o * npose], *b = &it[o * npose + npose - 1];
		uint32_t *to = malloc(a->d->n * sizeof *to);
		uint8_t *occ = malloc(a->d->n);
		double cost;
		struct gsc_match_info info;
		char method[96];
		snprintf(path, sizeof path, "%s/match-%s.png", dir, names[o]);
		snprintf(title, sizeof title, "%s: pose 0 onto pose %zu", names[o],
			 npose - 1);
		snprintf(method, sizeof method, "%s descriptor, %s matching",
			 cli_desc_name(a->d->kind), cli_matching_name(mo->matching));
		/* As gsc-match draws it: cost, method and occluded points. */
		struct cli_match_picture pic;
		cli_match_picture_init(&pic);
		char nb[32];
		snprintf(nb, sizeof nb, "pose %zu", npose - 1);
		pic.title = title;
		pic.name_a = "pose 0";
		pic.name_b = nb;
		pic.method = method;
		pic.occluded = occ;
		int bad = !rc && (!to || !occ);
		if (!rc && !bad)
			bad = gsc_match_occluded(ws, a->d, b->d, mo, &cost, to, occ, &info, &err);
		if (!rc && !bad) {
			pic.cost = cost;
			pic.mirrored = info.mirrored;
			bad = cli_draw_match_picture(path, 0, a->c, b->c, a->d, b->d, to, &pic, &err);
		}
		if (bad) {
			fprintf(stderr, "articulated: %s\n", to && occ ? err.msg : "out of memory");
			rc = -1;
		}
		free(occ);
		free(to);
	}
out:
	free(row);
	free(cap);
	free(text);
	gsc_match_ws_free(ws);
	return rc;
}

/* Writes mask m as DIR/NAME-POSE.pgm (shape black on white) and its line
 * of DIR/labels.tsv (created, with its header, when first is set). */
static int
write_shape(const char *dir, const char *name, size_t pose, const struct gsc_mask *m, int first)
{
	char path[4096];
	if (first)
		mkdir(dir, 0777);
	snprintf(path, sizeof path, "%s/%s-%zu.pgm", dir, name, pose);
	FILE *f = fopen(path, "wb");
	if (!f) {
		fprintf(stderr, "articulated: %s: cannot write\n", path);
		return -1;
	}
	fprintf(f, "P5\n%zu %zu\n255\n", m->w, m->h);
	for (size_t k = 0; k < m->w * m->h; k++)
		fputc(m->px[k] ? 0 : 255, f);
	int bad = fclose(f) != 0;
	snprintf(path, sizeof path, "%s/labels.tsv", dir);
	FILE *l = fopen(path, first ? "w" : "a");
	if (!l || bad) {
		fprintf(stderr, "articulated: %s: cannot write\n", path);
		if (l)
			fclose(l);
		return -1;
	}
	if (first)
		fprintf(l, "file\tclass\n");
	fprintf(l, "%s-%zu.pgm\t%s\n", name, pose, name);
	return fclose(l) ? -1 : 0;
}

int
main(int argc, char **argv)
{
	struct cli_shape_opts so;
	size_t nobj = 8, npose = 5, jobs = 4, z;
	uint64_t seed = 1;
	double noise = 0;
	const char *png_dir = NULL, *csv = NULL, *shapes_dir = NULL;
	int per_object = 0;
	enum { OPT_OBJECTS = 1, OPT_POSES, OPT_SEED, OPT_NOISE, OPT_JOBS, OPT_PNG,
	       OPT_PER, OPT_CSV, OPT_SHAPES };
	const struct option own[] = {
		{"objects", required_argument, NULL, OPT_OBJECTS},
		{"poses", required_argument, NULL, OPT_POSES},
		{"seed", required_argument, NULL, OPT_SEED},
		{"noise", required_argument, NULL, OPT_NOISE},
		{"jobs", required_argument, NULL, OPT_JOBS},
		{"png-dir", required_argument, NULL, OPT_PNG},
		{"per-object", no_argument, NULL, OPT_PER},
		{"csv", required_argument, NULL, OPT_CSV},
		{"shapes-dir", required_argument, NULL, OPT_SHAPES},
		{NULL, 0, NULL, 0},
	};
	struct option opts[64];
	cli_opts_merge_rerank(opts, sizeof opts / sizeof opts[0], own);
	cli_shape_opts_init(&so, argc, argv);
	size_t known = 0;
	for (const char *const *nm = gsc_artic_names(); *nm; nm++)
		known++;
	int c;
	while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
		if (c == OPT_OBJECTS) {
			if (cli_parse_size(optarg, &nobj) || nobj < 2 || nobj > known) {
				fprintf(stderr, "articulated: --objects: 2..%zu\n", known);
				return CLI_USAGE;
			}
		} else if (c == OPT_POSES) {
			if (cli_parse_size(optarg, &npose) || npose < 2)
				return CLI_USAGE;
		} else if (c == OPT_SEED) {
			if (cli_parse_size(optarg, &z))
				return CLI_USAGE;
			seed = z;
		} else if (c == OPT_NOISE) {
			if (cli_parse_double(optarg, &noise) || !(noise >= 0))
				return CLI_USAGE;
		} else if (c == OPT_JOBS) {
			if (cli_parse_size(optarg, &jobs) || !jobs)
				return CLI_USAGE;
		} else if (c == OPT_PNG) {
			png_dir = optarg;
		} else if (c == OPT_PER) {
			per_object = 1;
		} else if (c == OPT_CSV) {
			csv = optarg;
		} else if (c == OPT_SHAPES) {
			shapes_dir = optarg;
		} else if (c == '?' || c < CLI_OPT_BASE ||
			   cli_shape_opt("articulated", c, optarg, &so)) {
			return CLI_USAGE;
		}
	}
	if (optind != argc) {
		fprintf(stderr, "usage: articulated [shape options] [--objects N] "
				"[--poses K] [--seed N] [--noise PX] [--jobs N] "
				"[--png-dir DIR] [--per-object] [--csv FILE] [--shapes-dir DIR]\n");
		return CLI_USAGE;
	}

	/* Every instance: a pose (jittered by its own seed, never 0) placed at
	 * a random rotation and scale on a canvas that holds the largest. */
	const char *const *names = gsc_artic_names();
	size_t n = nobj * npose;
	struct item *it = calloc(n, sizeof *it);
	if (!it)
		return CLI_FAIL;
	uint64_t s = seed;
	struct gsc_err err;
	for (size_t i = 0; i < n; i++) {
		struct item *x = &it[i];
		struct gsc_mask *m = NULL;
		x->obj = i / npose;
		x->pose = i % npose;
		uint64_t ps = bench_rand(&s) | 1;
		gsc_shapegen_opts_init(&x->go);
		x->go.rotation = 2 * M_PI * bench_unif(&s);
		x->go.scale = 0.8 + 0.5 * bench_unif(&s);
		x->go.noise = noise;
		x->go.seed = bench_rand(&s);
		x->go.width = x->go.height = 320;
		if (gsc_artic_pose(names[x->obj], x->pose, npose, ps, &x->a, &err) ||
		    gsc_artic_render(x->a, &x->go, &m, &err) ||
		    gsc_contour_trace(m, &x->c, &err) ||
		    gsc_desc_compute(x->c, &so.desc, &x->d, &err)) {
			fprintf(stderr, "articulated: %s pose %zu: %s\n", names[x->obj],
				x->pose, err.msg);
			return CLI_FAIL;
		}
		if (shapes_dir && write_shape(shapes_dir, names[x->obj], x->pose, m, i == 0))
			return CLI_FAIL;
		gsc_mask_free(m);
	}

	double *D = calloc(n * n, sizeof *D);
	struct gsc_desc **ds = malloc(n * sizeof *ds);
	char **labels = malloc(n * sizeof *labels);
	size_t *rows = malloc(npose * sizeof *rows), maxn = 0;
	if (!D || !ds || !labels || !rows)
		return CLI_FAIL;
	for (size_t i = 0; i < n; i++) {
		ds[i] = it[i].d;
		labels[i] = (char *)names[it[i].obj];
		maxn = it[i].d->n > maxn ? it[i].d->n : maxn;
	}
	struct gsc_matrix_opts mo;
	gsc_matrix_opts_init(&mo);
	mo.match = so.match;
	mo.jobs = jobs;
	if (gsc_matrix(ds, n, &mo, D, &err)) {
		fprintf(stderr, "articulated: %s\n", err.msg);
		return CLI_FAIL;
	}

	/* The paper's ranks: as many as the other poses of an object, 4 for
	 * Ling and Jacobs' 5 (at most MAXRANKS); the correspondence over every
	 * ordered pair of poses of one object. */
	size_t ranks = npose - 1 < MAXRANKS ? npose - 1 : MAXRANKS;
	struct gsc_eval ev, oe;
	struct gsc_match_ws *ws = gsc_match_ws_new();
	uint32_t *to = malloc(maxn * sizeof *to);
	double *e = malloc(maxn * sizeof *e), within[3] = {0}, pairs = 0;
	if (!ws || !to || !e || gsc_eval_matrix(D, n, labels, ranks, &ev))
		return CLI_FAIL;
	for (size_t o = 0; o < nobj; o++) {
		double ow[3] = {0}, op = 0;
		for (size_t i = o * npose; i < (o + 1) * npose; i++) {
			rows[i - o * npose] = i;
			for (size_t k = o * npose; k < (o + 1) * npose; k++) {
				if (k == i)
					continue;
				if (correspondence(ws, &it[i], &it[k], &so.match, to, e, ow))
					return CLI_FAIL;
				op++;
			}
		}
		for (int t = 0; t < 3; t++)
			within[t] += ow[t];
		pairs += op;
		if (per_object) {
			if (gsc_eval_rows(D, n, labels, ranks, rows, npose, &oe))
				return CLI_FAIL;
			printf("  %-10s top-1..%zu", names[o], ranks);
			for (size_t r = 0; r < ranks; r++)
				printf(" %zu", oe.counts[r]);
			printf("; within 2%% %.3f, 5%% %.3f, 10%% %.3f\n",
			       ow[0] / op, ow[1] / op, ow[2] / op);
		}
	}
	printf("articulated: top-1..%zu", ranks);
	for (size_t r = 0; r < ranks; r++)
		printf(" %zu", ev.counts[r]);
	printf(" (sum %zu of %zu); within 2%% %.3f, 5%% %.3f, 10%% %.3f; "
	       "%zu objects x %zu poses, seed %llu\n",
	       ev.sum, ranks * n, within[0] / pairs, within[1] / pairs,
	       within[2] / pairs, nobj, npose, (unsigned long long)seed);
	gsc_match_ws_free(ws);
	free(to);
	free(e);
	/* Re-ranked by diffusion over the 40 (unless --rerank none): the
	 * retrieval counts only, the correspondence is the matching's. */
	if (so.rerank != CLI_RERANK_NONE) {
		double *R = malloc(n * n * sizeof *R);
		struct gsc_eval er;
		if (!R || gsc_diffuse(D, n, &so.diffusion, R, &err) ||
		    gsc_eval_matrix(R, n, labels, ranks, &er))
			return CLI_FAIL;
		printf("reranked: top-1..%zu", ranks);
		for (size_t r = 0; r < ranks; r++)
			printf(" %zu", er.counts[r]);
		printf(" (sum %zu of %zu); diffusion k %zu scale %zu iter %zu\n", er.sum, ranks * n,
		       so.diffusion.k, so.diffusion.k_scale, so.diffusion.iterations);
		free(R);
	}
	if (csv) {
		/* Names OBJECT-POSE: the class is the name up to its last '-'. */
		char **nm = malloc(n * sizeof *nm), *buf = malloc(n * 64);
		for (size_t i = 0; nm && buf && i < n; i++) {
			nm[i] = buf + 64 * i;
			snprintf(nm[i], 64, "%s-%zu", names[it[i].obj], it[i].pose);
		}
		if (!nm || !buf || bench_write_csv(csv, nm, D, n))
			fprintf(stderr, "articulated: %s: cannot write\n", csv);
		free(nm);
		free(buf);
	}

	int rc = CLI_OK;
	if (png_dir && write_pictures(png_dir, it, nobj, npose, &so.match))
		rc = CLI_FAIL;
	for (size_t i = 0; i < n; i++) {
		gsc_artic_free(it[i].a);
		gsc_contour_free(it[i].c);
		gsc_desc_free(it[i].d);
	}
	free(it);
	free(D);
	free(ds);
	free(labels);
	free(rows);
	return rc;
}
