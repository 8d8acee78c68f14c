/* gsc-match: the correspondence between two shapes and its cost, as text,
 * JSON or a picture (Fig. 6 of the paper). */
#include <getopt.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"

static void
usage(FILE *f)
{
	fprintf(f,
		"Usage: gsc-match [options] A B\n"
		"Matches every sampled point of shape A to a point of shape B and prints\n"
		"the shape dissimilarity (the sum of the matched DisSim, section 4).\n"
		"A and B: a PNG, GIF, JPEG, TIFF, WebP, BMP, PGM or PBM silhouette, a\n"
		"contour as text (.txt or .xy, one \"x y\" per line), a generated shape\n"
		"gen:NAME[,rot=DEG][,scale=S][,noise=PX][,seed=N][,size=WxH] (see\n"
		"gsc-gen --list), or - for standard input (an image or a text contour).\n\n"
		"Output options:\n"
		"  --json            print {\"a\", \"b\", \"descriptor\", \"cost\", \"pairs\",\n"
		"                    \"unmatched\"}: pairs [xa, ya, xb, yb] in image pixel\n"
		"                    coordinates, one per point of A; unmatched: points\n"
		"                    the order-preserving matcher (dp) found occluded,\n"
		"                    paired by interpolation between their neighbours\n"
		"  --png FILE        draw the correspondence as a PNG\n"
		"  --svg FILE        draw the correspondence as an SVG\n"
		"                    (FILE - : standard output, instead of the cost)\n"
		"  --invert          swap shape and background in images\n");
	cli_general_help(f);
	fputc('\n', f);
	cli_shape_help(f);
	fprintf(f, "\nExit status: 0 success, 1 bad input or failure, 2 usage error.\n");
}

int
main(int argc, char **argv)
{
	cli_malloc_policy();
	struct cli_shape_opts so;
	const char *png = NULL, *svg = NULL;
	int json = 0, rc = CLI_FAIL;
	enum { OPT_JSON = 1, OPT_PNG, OPT_SVG, OPT_INVERT };
	const struct option own[] = {
		{"json", no_argument, NULL, OPT_JSON},
		{"png", required_argument, NULL, OPT_PNG},
		{"svg", required_argument, NULL, OPT_SVG},
		{"invert", no_argument, NULL, OPT_INVERT},
		{"help", no_argument, NULL, 'h'},
		{NULL, 0, NULL, 0},
	};
	struct option opts[64];
	cli_opts_merge(opts, sizeof opts / sizeof opts[0], own);

	cli_shape_opts_init(&so, argc, argv);
	int c;
	opterr = 0;
	while ((c = getopt_long(argc, argv, "h", opts, NULL)) != -1) {
		switch (c) {
		case OPT_JSON: json = 1; break;
		case OPT_PNG: png = optarg; break;
		case OPT_SVG: svg = optarg; break;
		case OPT_INVERT: so.load.invert = 1; break;
		case 'h': usage(stdout); return CLI_OK;
		case '?':
			fprintf(stderr, "gsc-match: unknown or incomplete option '%s' (see --help)\n",
				argv[optind - 1]);
			return CLI_USAGE;
		default:
			if (cli_shape_opt("gsc-match", c, optarg, &so))
				return CLI_USAGE;
		}
	}
	if (so.version)
		return cli_version("gsc-match");
	if (argc - optind != 2) {
		fprintf(stderr, "gsc-match: expected two shapes, got %d (see --help)\n",
			argc - optind);
		return CLI_USAGE;
	}
	struct gsc_err err;
	if (gsc_desc_opts_check(&so.desc, &err) || gsc_match_opts_check(&so.match, &err)) {
		fprintf(stderr, "gsc-match: %s\n", err.msg);
		return CLI_USAGE;
	}
	const char *pa = argv[optind], *pb = argv[optind + 1];
	if (!strcmp(pa, "-") && !strcmp(pb, "-")) {
		fprintf(stderr, "gsc-match: standard input can be only one of the shapes\n");
		return CLI_USAGE;
	}
	/* "-": the cost or the JSON go to standard output, unless a picture
	 * does. */
	int text = !(png && !strcmp(png, "-")) && !(svg && !strcmp(svg, "-"));
	const char *outs[] = {text ? "-" : NULL, png, svg}, *ins[] = {pa, pb};
	if ((rc = cli_check_outputs("gsc-match", outs, 3, ins, 2, NULL)))
		return rc;
	rc = CLI_FAIL;
	struct gsc_contour *ca = NULL, *cb = NULL;
	struct gsc_desc *da = NULL, *db = NULL;
	struct gsc_match_ws *ws = NULL;
	uint32_t *to = NULL;
	uint8_t *occ = NULL;
	double cost;
	if (cli_load_contour(pa, &so.load, &ca, &err) ||
	    cli_load_contour(pb, &so.load, &cb, &err)) {
		fprintf(stderr, "gsc-match: %s\n", err.msg);
		goto out;
	}
	if (gsc_desc_compute(ca, &so.desc, &da, &err)) {
		fprintf(stderr, "gsc-match: %s: %s\n", pa, err.msg);
		goto out;
	}
	if (gsc_desc_compute(cb, &so.desc, &db, &err)) {
		fprintf(stderr, "gsc-match: %s: %s\n", pb, err.msg);
		goto out;
	}
	ws = gsc_match_ws_new();
	to = malloc(da->n * sizeof *to);
	occ = malloc(da->n);
	if (!ws || !to || !occ) {
		fprintf(stderr, "gsc-match: out of memory\n");
		goto out;
	}
	struct gsc_match_info info;
	if (gsc_match_occluded(ws, da, db, &so.match, &cost, to, occ, &info, &err)) {
		fprintf(stderr, "gsc-match: %s\n", err.msg);
		goto out;
	}
	if (!text) {
		/* The picture is the output. */
	} else if (json) {
		printf("{\"a\": ");
		cli_json_string(stdout, pa);
		printf(", \"b\": ");
		cli_json_string(stdout, pb);
		printf(", \"descriptor\": \"%s\", \"cost\": %.9g, \"pairs\": ",
		       cli_desc_name(so.desc.kind), cost);
		cli_json_pairs(stdout, da, db, to);
		printf(", \"unmatched\": %zu}\n", info.unmatched);
	} else {
		printf("%.9g\n", cost);
	}
	char method[96];
	snprintf(method, sizeof method, "%s descriptor, %s matching", cli_desc_name(so.desc.kind),
		 cli_matching_name(so.match.matching));
	struct cli_match_picture pic;
	cli_match_picture_init(&pic);
	pic.name_a = pa;
	pic.name_b = pb;
	pic.method = method;
	pic.cost = cost;
	pic.occluded = occ;
	pic.mirrored = info.mirrored;
	if (png && cli_draw_match_picture(png, 0, ca, cb, da, db, to, &pic, &err)) {
		fprintf(stderr, "gsc-match: %s\n", err.msg);
		goto out;
	}
	if (svg && cli_draw_match_picture(svg, 1, ca, cb, da, db, to, &pic, &err)) {
		fprintf(stderr, "gsc-match: %s\n", err.msg);
		goto out;
	}
	if (fflush(stdout) || ferror(stdout)) {
		fprintf(stderr, "gsc-match: cannot write the output\n");
		goto out;
	}
	rc = CLI_OK;
out:
	free(to);
	free(occ);
	gsc_match_ws_free(ws);
	gsc_desc_free(da);
	gsc_desc_free(db);
	gsc_contour_free(ca);
	gsc_contour_free(cb);
	return rc;
}
