/* gsc-gen: renders one of the built-in test silhouettes of gsc-shapegen.h
 * to a grayscale PNG (shape 255 on 0), and optionally writes its polygon
 * with the true parameter u of every vertex, for tests and demos. */
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "cli.h"
#include "gsc-shapegen.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define GEN_EXIT_OK 0
#define GEN_EXIT_RUNTIME 1
#define GEN_EXIT_USAGE 2

static void
gen_error(const char *fmt, ...)
{
	va_list ap;
	fputs("gsc-gen: ", stderr);
	va_start(ap, fmt);
	vfprintf(stderr, fmt, ap);
	va_end(ap);
	fputc('\n', stderr);
}

static void
gen_usage(FILE *f)
{
	fputs("usage: gsc-gen NAME [options] -o out.png\n"
	      "       gsc-gen --dataset DIR [--count K]\n"
	      "Renders a built-in test shape (see --list) as an 8-bit\n"
	      "grayscale PNG, shape 255 on background 0.\n"
	      "\n"
	      "  -o, --output FILE   PNG to write\n"
	      "  --contour FILE      also write the polygon, one 'x y u' a "
	      "line\n"
	      "  --rotate DEG        rotation, counter-clockwise on screen "
	      "(default 0)\n"
	      "  --scale S           size factor; 1 is about 100 px across "
	      "(default 1)\n"
	      "  --size WxH          canvas in pixels (default 256x256)\n"
	      "  --center X,Y        shape centre in pixels (default: canvas "
	      "centre)\n"
	      "  --noise PX          boundary noise amplitude in px "
	      "(default 0)\n"
	      "  --seed N            noise seed (default 1)\n"
	      "  --points N          polygon vertices, 8..1000000 "
	      "(default 2000)\n"
	      "  --max-pixels N      refuse a larger canvas (default 67108864)\n"
	      "  --list              print the shape names and exit\n"
	      "  --dataset DIR       write a labelled set: every shape K times\n"
	      "                      (its bent twin for odd k where there is one),\n"
	      "                      rotated, scaled and noisy, plus DIR/labels.tsv\n"
	      "  --count K           shapes per class for --dataset (default 6)\n"
	      "  --quiet             accepted for uniformity: gsc-gen prints\n"
	      "                      nothing but errors\n"
	      "  --version           print the version and exit\n"
	      "  -h, --help          print this help and exit\n"
	      "\n"
	      "Exit status: 0 ok, 1 runtime error, 2 usage error.\n",
	      f);
}

/* "A<sep>B" into two parts, each parsed by the full-string parsers. */
static int
gen_split(const char *s, char sep, char *a, char *b, size_t cap)
{
	const char *m = strchr(s, sep);
	if (!m || (size_t)(m - s) >= cap || strlen(m + 1) >= cap)
		return -1;
	memcpy(a, s, (size_t)(m - s));
	a[m - s] = '\0';
	strcpy(b, m + 1);
	return 0;
}

static int
gen_write_contour(const char *path, const char *name,
		  const struct gsc_contour *c)
{
	struct cli_out *o;
	struct gsc_err err;
	FILE *f;

	if (cli_out_open(path, &o, &f, &err)) {
		gen_error("%s", err.msg);
		return -1;
	}
	fprintf(f, "# gsc-gen %s: %zu points, x y u (counter-clockwise on "
		   "screen, y down)\n", name, c->n);
	for (size_t i = 0; i < c->n; i++)
		fprintf(f, "%.6f %.6f %.9f\n", c->p[i].x, c->p[i].y, c->u[i]);
	if (cli_out_commit(o, &err)) {
		gen_error("%s", err.msg);
		return -1;
	}
	return 0;
}

static int
gen_write_png(const char *path, const struct gsc_mask *m)
{
	struct gsc_err err;
	if (cli_write_mask_png(path, m, &err)) {
		gen_error("%s", err.msg);
		return -1;
	}
	return 0;
}

/* The built-in demo set: every base shape (the twins join their base's
 * class), count placements each. */
static int
gen_dataset(const char *dir, size_t count, const struct gsc_shapegen_opts *base)
{
	char path[4096];
	struct gsc_err err = {""};
	if (mkdir(dir, 0777) && errno != EEXIST) {
		gen_error("%s: cannot create: %s", dir, strerror(errno));
		return -1;
	}
	snprintf(path, sizeof path, "%s/labels.tsv", dir);
	const char *outs[] = {path};
	if (cli_check_outputs("gsc-gen", outs, 1, NULL, 0, NULL))
		return -1;
	struct cli_out *lout;
	FILE *lab;
	if (cli_out_open(path, &lout, &lab, &err)) {
		gen_error("%s", err.msg);
		return -1;
	}
	fprintf(lab, "file\tclass\n");
	int rc = 0;
	for (const char *const *n = gsc_shapegen_names(); *n && !rc; n++) {
		size_t len = strlen(*n);
		if (len > 5 && !strcmp(*n + len - 5, "-bent"))
			continue;
		char twin[64];
		snprintf(twin, sizeof twin, "%s-bent", *n);
		int has_twin = 0;
		for (const char *const *m = gsc_shapegen_names(); *m; m++)
			has_twin |= !strcmp(*m, twin);
		for (size_t k = 0; k < count && !rc; k++) {
			struct gsc_shapegen_opts o = *base;
			struct gsc_contour *poly = NULL;
			struct gsc_mask *mask = NULL;
			const char *which = has_twin && k % 2 ? twin : *n;
			o.rotation = (double)(37 * k + 11) * M_PI / 180;
			o.scale = 0.8 + 0.4 * (double)((k * 7) % 5) / 4;
			o.noise = 0.4 * (double)(k % 3);
			o.seed = k + 1;
			snprintf(path, sizeof path, "%s/%s-%zu.png", dir, *n, k + 1);
			const char *one[] = {path};
			if (cli_check_outputs("gsc-gen", one, 1, NULL, 0, NULL))
				rc = -1;
			else if (gsc_shapegen_polygon(which, &o, &poly, &err) ||
			    gsc_shapegen_render(poly, o.width, o.height, &mask, &err)) {
				gen_error("%s: %s", which, err.msg);
				rc = -1;
			} else if (gen_write_png(path, mask)) {
				rc = -1;
			} else {
				fprintf(lab, "%s-%zu.png\t%s\n", *n, k + 1, *n);
			}
			gsc_contour_free(poly);
			gsc_mask_free(mask);
		}
	}
	if (rc)
		cli_out_abort(lout);
	else if (cli_out_commit(lout, &err)) {
		gen_error("%s", err.msg);
		rc = -1;
	}
	return rc;
}

int
main(int argc, char **argv)
{
	struct gsc_shapegen_opts o;
	struct gsc_contour *poly = NULL;
	struct gsc_mask *mask = NULL;
	struct gsc_err err = {""};
	const char *name = NULL, *out = NULL, *contour = NULL;
	const char *dataset = NULL;
	size_t count = 6, max_pixels = GSC_MAX_PIXELS_DEFAULT;
	int rc = GEN_EXIT_OK, have_center = 0;
	double cx = 0, cy = 0;

	gsc_shapegen_opts_init(&o);
	for (int i = 1; i < argc; i++) {
		const char *arg = argv[i], *val = NULL;
		char opt[32];

		if (strcmp(arg, "-h") == 0 || strcmp(arg, "--help") == 0) {
			gen_usage(stdout);
			return GEN_EXIT_OK;
		}
		if (strcmp(arg, "--version") == 0)
			return cli_version("gsc-gen");
		if (strcmp(arg, "--quiet") == 0)
			continue;
		if (strcmp(arg, "--list") == 0) {
			for (const char *const *n = gsc_shapegen_names(); *n;
			     n++)
				puts(*n);
			return GEN_EXIT_OK;
		}
		if (arg[0] != '-' || arg[1] == '\0') {
			if (name) {
				gen_error("more than one shape name ('%s', "
					  "'%s')", name, arg);
				return GEN_EXIT_USAGE;
			}
			name = arg;
			continue;
		}
		/* --opt=value or --opt value. */
		const char *eq = strchr(arg, '=');
		if (eq && arg[1] == '-') {
			size_t len = (size_t)(eq - arg);
			if (len >= sizeof opt) {
				gen_error("unknown option '%s'", arg);
				return GEN_EXIT_USAGE;
			}
			memcpy(opt, arg, len);
			opt[len] = '\0';
			val = eq + 1;
		} else {
			if (strlen(arg) >= sizeof opt) {
				gen_error("unknown option '%s'", arg);
				return GEN_EXIT_USAGE;
			}
			strcpy(opt, arg);
		}
		static const char *const known[] = {
			"-o", "--output", "--contour", "--rotate", "--scale",
			"--size", "--center", "--noise", "--seed", "--points",
			"--dataset", "--count", "--max-pixels",
		};
		int found = 0;
		for (size_t k = 0; k < sizeof known / sizeof known[0]; k++)
			found |= strcmp(opt, known[k]) == 0;
		if (!found) {
			gen_error("unknown option '%s' (see --help)", arg);
			return GEN_EXIT_USAGE;
		}
		if (!val) {
			if (i + 1 >= argc) {
				gen_error("option %s needs a value", opt);
				return GEN_EXIT_USAGE;
			}
			val = argv[++i];
		}

		int bad = 0;
		const char *range = "";
		if (strcmp(opt, "-o") == 0 || strcmp(opt, "--output") == 0) {
			out = val;
		} else if (strcmp(opt, "--contour") == 0) {
			contour = val;
		} else if (strcmp(opt, "--dataset") == 0) {
			dataset = val;
		} else if (strcmp(opt, "--count") == 0) {
			bad = cli_parse_size(val, &count) || count < 1 || count > 10000;
			range = "an integer in 1..10000";
		} else if (strcmp(opt, "--rotate") == 0) {
			double deg;
			bad = cli_parse_double(val, &deg) || !(fabs(deg) <= 36000);
			o.rotation = deg * M_PI / 180;
			range = "degrees in [-36000, 36000]";
		} else if (strcmp(opt, "--scale") == 0) {
			bad = cli_parse_double(val, &o.scale) ||
			      !(o.scale >= 0.01 && o.scale <= 100);
			range = "a number in [0.01, 100]";
		} else if (strcmp(opt, "--noise") == 0) {
			bad = cli_parse_double(val, &o.noise) ||
			      !(o.noise >= 0 && o.noise <= 100);
			range = "pixels in [0, 100]";
		} else if (strcmp(opt, "--seed") == 0) {
			bad = cli_parse_u64(val, &o.seed);
			range = "an integer in 0..18446744073709551615";
		} else if (strcmp(opt, "--points") == 0) {
			bad = cli_parse_size(val, &o.n) || o.n < 8 ||
			      o.n > GSC_SHAPEGEN_MAX_VERTICES;
			range = "an integer in 8..1000000";
		} else if (strcmp(opt, "--max-pixels") == 0) {
			bad = cli_parse_size(val, &max_pixels) || !max_pixels ||
			      max_pixels > GSC_MAX_SIDE * GSC_MAX_SIDE;
			range = "an integer in 1..1073741824";
		} else if (strcmp(opt, "--size") == 0) {
			char a[64], b[64];
			bad = gen_split(val, 'x', a, b, sizeof a) ||
			      cli_parse_size(a, &o.width) ||
			      cli_parse_size(b, &o.height) || o.width == 0 ||
			      o.height == 0 || o.width > 32767 ||
			      o.height > 32767;
			range = "WxH, each 1..32767";
		} else if (strcmp(opt, "--center") == 0) {
			char a[64], b[64];
			bad = gen_split(val, ',', a, b, sizeof a) ||
			      cli_parse_double(a, &cx) ||
			      cli_parse_double(b, &cy) || !(fabs(cx) <= 1e6) ||
			      !(fabs(cy) <= 1e6);
			have_center = 1;
			range = "X,Y within +-1e6";
		}
		if (bad) {
			gen_error("invalid value '%s' for %s: expected %s", val, opt,
				  range);
			return GEN_EXIT_USAGE;
		}
	}
	if (o.width * o.height > max_pixels) {
		gen_error("canvas %zux%zu = %zu pixels is over the limit of %zu "
			  "(--max-pixels raises it)", o.width, o.height,
			  o.width * o.height, max_pixels);
		return GEN_EXIT_USAGE;
	}
	if (dataset) {
		if (name || out || contour) {
			gen_error("--dataset takes no shape name, -o or --contour");
			return GEN_EXIT_USAGE;
		}
		return gen_dataset(dataset, count, &o) ? GEN_EXIT_RUNTIME : GEN_EXIT_OK;
	}
	if (!name) {
		gen_error("no shape name given (see --list)");
		return GEN_EXIT_USAGE;
	}
	if (!out && !contour) {
		gen_error("nothing to write: give -o FILE and/or "
			  "--contour FILE");
		return GEN_EXIT_USAGE;
	}
	if (have_center) {
		o.cx = cx;
		o.cy = cy;
	}
	const char *outs[] = {out, contour};
	if ((rc = cli_check_outputs("gsc-gen", outs, 2, NULL, 0, NULL)))
		return rc;

	int grc = gsc_shapegen_polygon(name, &o, &poly, &err);
	if (grc) {
		gen_error("%s", err.msg[0] ? err.msg : gsc_strerror(grc));
		rc = (grc == GSC_ENOTFOUND || grc == GSC_ERANGE)
			     ? GEN_EXIT_USAGE
			     : GEN_EXIT_RUNTIME;
		goto out;
	}
	if (out) {
		grc = gsc_shapegen_render(poly, o.width, o.height, &mask, &err);
		if (grc) {
			gen_error("%s", err.msg[0] ? err.msg
						   : gsc_strerror(grc));
			rc = GEN_EXIT_RUNTIME;
			goto out;
		}
		if (gen_write_png(out, mask)) {
			rc = GEN_EXIT_RUNTIME;
			goto out;
		}
	}
	if (contour && gen_write_contour(contour, name, poly))
		rc = GEN_EXIT_RUNTIME;
out:
	gsc_mask_free(mask);
	gsc_contour_free(poly);
	return rc;
}
