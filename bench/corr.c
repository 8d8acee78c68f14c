/* corr: correspondence accuracy on generated shape pairs with known truth:
 * the share of points matched within 2%, 5% and 10% of the perimeter of
 * their true match (Fig. 6 of the paper in numbers).
 * Usage: corr [shape options] [--seed N] [--trials N] A B [A B ...] */
#include <getopt.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "bench.h"
#include "cli.h"
#include "gsc-shapegen.h"

/* Renders, traces and describes a generated shape; u of every descriptor
 * point from the generator (nearest polygon point). */
static struct gsc_desc *
make(const char *name, double rot, double scale, double noise, uint64_t seed,
     const struct gsc_desc_opts *o, double **u)
{
	struct gsc_shapegen_opts go;
	struct gsc_contour *poly = NULL, *c = NULL, *lab = NULL;
	struct gsc_mask *m = NULL;
	struct gsc_desc *d = NULL;
	struct gsc_err err;
	gsc_shapegen_opts_init(&go);
	go.rotation = rot;
	go.scale = scale;
	go.noise = noise;
	go.seed = seed;
	go.width = go.height = 320;
	go.cx = go.cy = 160;
	if (gsc_shapegen_polygon(name, &go, &poly, &err) ||
	    gsc_shapegen_render(poly, go.width, go.height, &m, &err) ||
	    gsc_contour_trace(m, &c, &err) || gsc_desc_compute(c, o, &d, &err)) {
		fprintf(stderr, "corr: %s: %s\n", name, err.msg);
		exit(1);
	}
	lab = gsc_contour_new(d->n);
	memcpy(lab->p, d->p, d->n * sizeof *lab->p);
	gsc_shapegen_label(poly, lab);
	*u = lab->u;
	lab->u = NULL;
	gsc_contour_free(lab);
	gsc_contour_free(poly);
	gsc_contour_free(c);
	gsc_mask_free(m);
	return d;
}

int
main(int argc, char **argv)
{
	struct cli_shape_opts so;
	uint64_t seed = 1;
	size_t trials = 10;
	double noise = 0;
	enum { OPT_SEED = 1, OPT_TRIALS, OPT_NOISE };
	const struct option own[] = {
		{"seed", required_argument, NULL, OPT_SEED},
		{"trials", required_argument, NULL, OPT_TRIALS},
		{"noise", required_argument, NULL, OPT_NOISE},
		{NULL, 0, NULL, 0},
	};
	struct option opts[64];
	cli_opts_merge(opts, sizeof opts / sizeof opts[0], own);
	cli_shape_opts_init(&so, argc, argv);
	int c;
	while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
		size_t z;
		if (c == OPT_SEED && !cli_parse_size(optarg, &z))
			seed = z;
		else if (c == OPT_TRIALS && !cli_parse_size(optarg, &z))
			trials = z;
		else if (c == OPT_NOISE && !cli_parse_double(optarg, &noise))
			;
		else if (c == '?' || c < CLI_OPT_BASE ||
			 cli_shape_opt("corr", c, optarg, &so))
			return CLI_USAGE;
	}
	if (argc - optind < 2 || (argc - optind) % 2) {
		fprintf(stderr, "usage: corr [options] A B [A B ...]\n");
		return CLI_USAGE;
	}
	printf("seed %llu, %zu trials per pair\n", (unsigned long long)seed, trials);
	struct gsc_match_ws *ws = gsc_match_ws_new();
	double tot[3] = {0}, cnt = 0;
	const double tol[3] = {0.02, 0.05, 0.10};
	uint64_t s = seed;
	for (int p = optind; p < argc; p += 2) {
		double acc[3] = {0};
		for (size_t t = 0; t < trials; t++) {
			double *ua, *ub;
			struct gsc_desc *da = make(argv[p], 2 * M_PI * bench_unif(&s),
						   0.8 + 0.6 * bench_unif(&s), noise, bench_rand(&s),
						   &so.desc, &ua);
			struct gsc_desc *db = make(argv[p + 1], 2 * M_PI * bench_unif(&s),
						   0.8 + 0.6 * bench_unif(&s), noise, bench_rand(&s),
						   &so.desc, &ub);
			uint32_t *to = malloc(da->n * sizeof *to);
			double cost;
			struct gsc_err err;
			if (gsc_match(ws, da, db, &so.match, &cost, to, NULL, &err)) {
				fprintf(stderr, "corr: %s\n", err.msg);
				return 1;
			}
			double *e = malloc(da->n * sizeof *e);
			if (!e)
				return 1;
			gsc_shapegen_match_errors(ua, da->n, ub, db->s, db->n, to, e);
			for (size_t i = 0; i < da->n; i++)
				for (int k = 0; k < 3; k++)
					acc[k] += (e[i] <= tol[k]) / (double)da->n;
			free(e);
			free(to);
			free(ua);
			free(ub);
			gsc_desc_free(da);
			gsc_desc_free(db);
		}
		printf("%-14s %-14s  2%%: %.3f  5%%: %.3f  10%%: %.3f\n", argv[p],
		       argv[p + 1], acc[0] / trials, acc[1] / trials, acc[2] / trials);
		for (int k = 0; k < 3; k++)
			tot[k] += acc[k] / trials;
		cnt++;
	}
	printf("%-29s  2%%: %.3f  5%%: %.3f  10%%: %.3f\n", "mean", tot[0] / cnt,
	       tot[1] / cnt, tot[2] / cnt);
	gsc_match_ws_free(ws);
	return 0;
}
