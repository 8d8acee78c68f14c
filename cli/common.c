/* common.c: shape loading (files and "gen:" specs) and the descriptor and
 * matching options shared by the gsc commands. */
#include <assert.h>
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"

int
cli_parse_double(const char *s, double *v)
{
	char *end;
	if (!s || !*s)
		return -1;
	errno = 0;
	double x = strtod(s, &end);
	if (*end || errno || !isfinite(x))
		return -1;
	*v = x;
	return 0;
}

int
cli_parse_size(const char *s, size_t *v)
{
	char *end;
	if (!s || !*s || *s == '-' || *s == '+')
		return -1;
	errno = 0;
	unsigned long long x = strtoull(s, &end, 10);
	if (*end || errno)
		return -1;
	*v = (size_t)x;
	return 0;
}

/* "gen:NAME,key=value,..." */
static int
cli_load_gen(const char *spec, struct gsc_contour **out, struct gsc_err *err)
{
	int rc = 0;
	struct gsc_shapegen_opts go;
	struct gsc_contour *poly = NULL;
	struct gsc_mask *mask = NULL;
	char buf[512];
	gsc_shapegen_opts_init(&go);
	if (strlen(spec) >= sizeof buf)
		return gsc_err_set(err, GSC_ERANGE, "%s: spec too long", spec);
	strcpy(buf, spec + 4);
	char *save = NULL, *name = strtok_r(buf, ",", &save), *kv;
	if (!name)
		return gsc_err_set(err, GSC_ERANGE, "%s: no shape name", spec);
	while ((kv = strtok_r(NULL, ",", &save))) {
		char *eq = strchr(kv, '=');
		double x;
		if (!eq)
			return gsc_err_set(err, GSC_ERANGE,
					   "%s: '%s' is not key=value", spec, kv);
		*eq++ = 0;
		if (!strcmp(kv, "size")) {
			char *xs = strchr(eq, 'x');
			if (!xs)
				return gsc_err_set(err, GSC_ERANGE,
						   "%s: size must be WxH", spec);
			*xs++ = 0;
			if (cli_parse_size(eq, &go.width) ||
			    cli_parse_size(xs, &go.height))
				return gsc_err_set(err, GSC_ERANGE,
						   "%s: size must be WxH", spec);
			go.cx = go.width / 2.0;
			go.cy = go.height / 2.0;
			continue;
		}
		if (cli_parse_double(eq, &x))
			return gsc_err_set(err, GSC_ERANGE,
					   "%s: '%s' is not a number", spec, eq);
		if (!strcmp(kv, "rot"))
			go.rotation = x * M_PI / 180;
		else if (!strcmp(kv, "scale"))
			go.scale = x;
		else if (!strcmp(kv, "noise"))
			go.noise = x;
		else if (!strcmp(kv, "seed"))
			go.seed = (uint64_t)x;
		else
			return gsc_err_set(err, GSC_ERANGE,
					   "%s: unknown key '%s' (rot, scale, noise, seed, size)",
					   spec, kv);
	}
	struct gsc_err e2;
	if ((rc = gsc_shapegen_polygon(name, &go, &poly, &e2)) ||
	    (rc = gsc_shapegen_render(poly, go.width, go.height, &mask, &e2)) ||
	    (rc = gsc_contour_trace(mask, out, &e2)))
		gsc_err_set(err, rc, "%s: %s", spec, e2.msg);
	gsc_contour_free(poly);
	gsc_mask_free(mask);
	return rc;
}

int
cli_load_contour(const char *spec, int invert, struct gsc_contour **out,
		 struct gsc_err *err)
{
	*out = NULL;
	if (!strncmp(spec, "gen:", 4))
		return cli_load_gen(spec, out, err);
	return gsc_contour_load(spec, invert, out, err);
}

enum {
	OPT_DESCRIPTOR = CLI_OPT_BASE,
	OPT_PRESET,
	OPT_POINTS,
	OPT_W,
	OPT_SIGNAL,
	OPT_UNIT,
	OPT_CLIP,
	OPT_THRESHOLD,
	OPT_CPRIME,
	OPT_TAU,
	OPT_CLIP_POS,
	OPT_NO_CLIP_POS,
	OPT_BINS,
	OPT_NBINS,
	OPT_FORM,
	OPT_MATCHING,
	OPT_ANCHORS,
	OPT_C1,
	OPT_C2,
	OPT_PENALTY,
	OPT_SYMMETRIC,
	OPT_ONE_WAY,
	OPT_MIRROR,
	OPT_NO_MIRROR,
	OPT_COST,
	OPT_SC_WEIGHT,
	OPT_OCCLUSION,
};

const struct option cli_shape_longopts[] = {
	{"descriptor", required_argument, NULL, OPT_DESCRIPTOR},
	{"preset", required_argument, NULL, OPT_PRESET},
	{"points", required_argument, NULL, OPT_POINTS},
	{"w", required_argument, NULL, OPT_W},
	{"signal", required_argument, NULL, OPT_SIGNAL},
	{"unit", required_argument, NULL, OPT_UNIT},
	{"clip", required_argument, NULL, OPT_CLIP},
	{"threshold", required_argument, NULL, OPT_THRESHOLD},
	{"cprime", required_argument, NULL, OPT_CPRIME},
	{"tau", required_argument, NULL, OPT_TAU},
	{"clip-pos", no_argument, NULL, OPT_CLIP_POS},
	{"no-clip-pos", no_argument, NULL, OPT_NO_CLIP_POS},
	{"bins", required_argument, NULL, OPT_BINS},
	{"nbins", required_argument, NULL, OPT_NBINS},
	{"form", required_argument, NULL, OPT_FORM},
	{"matching", required_argument, NULL, OPT_MATCHING},
	{"anchors", required_argument, NULL, OPT_ANCHORS},
	{"c1", required_argument, NULL, OPT_C1},
	{"c2", required_argument, NULL, OPT_C2},
	{"penalty", required_argument, NULL, OPT_PENALTY},
	{"symmetric", no_argument, NULL, OPT_SYMMETRIC},
	{"one-way", no_argument, NULL, OPT_ONE_WAY},
	{"mirror", no_argument, NULL, OPT_MIRROR},
	{"no-mirror", no_argument, NULL, OPT_NO_MIRROR},
	{"cost", required_argument, NULL, OPT_COST},
	{"sc-weight", required_argument, NULL, OPT_SC_WEIGHT},
	{"occlusion", required_argument, NULL, OPT_OCCLUSION},
	{NULL, 0, NULL, 0},
};

void
cli_opts_merge(struct option *out, size_t cap, const struct option *own)
{
	size_t n = 0;
	for (; own->name && n + 1 < cap; own++)
		out[n++] = *own;
	for (const struct option *o = cli_shape_longopts; o->name && n + 1 < cap; o++)
		out[n++] = *o;
	/* Every table is sized with room to spare; running out is a bug. */
	assert(!own->name && n + 1 < cap);
	out[n] = (struct option){NULL, 0, NULL, 0};
}

void
cli_shape_opts_init(struct cli_shape_opts *o, int argc, char **argv)
{
	int paper = 0;
	for (int i = 1; i < argc; i++) {
		if (!strcmp(argv[i], "--"))
			break;
		if ((!strcmp(argv[i], "--preset") && i + 1 < argc &&
		     !strcmp(argv[i + 1], "paper")) ||
		    !strcmp(argv[i], "--preset=paper"))
			paper = 1;
	}
	o->desc_given = 0;
	if (paper) {
		gsc_desc_opts_paper(&o->desc);
		gsc_match_opts_paper(&o->match);
	} else {
		gsc_desc_opts_init(&o->desc);
		gsc_match_opts_init(&o->match);
	}
}

static int
cli_bad(const char *prog, const char *opt, const char *arg, const char *want)
{
	fprintf(stderr, "%s: --%s '%s': expected %s\n", prog, opt, arg, want);
	return CLI_USAGE;
}

int
cli_shape_opt(const char *prog, int opt, const char *arg,
	      struct cli_shape_opts *o)
{
	struct gsc_desc_opts *d = &o->desc;
	struct gsc_match_opts *m = &o->match;
	double x;
	size_t z;
	if (opt < OPT_MATCHING)
		o->desc_given = 1;
	switch (opt) {
	case OPT_DESCRIPTOR:
		if (!strcmp(arg, "gsc"))
			d->kind = GSC_DESC_GSC;
		else if (!strcmp(arg, "sc"))
			d->kind = GSC_DESC_SC;
		else if (!strcmp(arg, "cmap"))
			d->kind = GSC_DESC_CMAP;
		else if (!strcmp(arg, "gsc+sc"))
			d->kind = GSC_DESC_GSCSC;
		else
			return cli_bad(prog, "descriptor", arg, "gsc, sc, cmap or gsc+sc");
		return 0;
	case OPT_PRESET:
		if (strcmp(arg, "paper") && strcmp(arg, "default"))
			return cli_bad(prog, "preset", arg, "default or paper");
		return 0; /* applied by cli_shape_opts_init */
	case OPT_POINTS:
		if (cli_parse_size(arg, &z))
			return cli_bad(prog, "points", arg, "a count (0 = every pixel)");
		d->n_points = z;
		return 0;
	case OPT_W:
		if (cli_parse_size(arg, &z) || z > 100)
			return cli_bad(prog, "w", arg, "an integer 3..5");
		d->w = (unsigned)z;
		return 0;
	case OPT_SIGNAL:
		if (cli_parse_size(arg, &z))
			return cli_bad(prog, "signal", arg, "a count");
		d->n_signal = z;
		return 0;
	case OPT_UNIT:
		if (cli_parse_double(arg, &d->unit))
			return cli_bad(prog, "unit", arg, "a number");
		return 0;
	case OPT_CLIP:
		if (cli_parse_double(arg, &d->clip))
			return cli_bad(prog, "clip", arg, "a number");
		return 0;
	case OPT_THRESHOLD:
		if (!strcmp(arg, "off"))
			d->thresh = GSC_THRESH_OFF;
		else if (!strcmp(arg, "hard"))
			d->thresh = GSC_THRESH_HARD;
		else if (!strcmp(arg, "hyst") || !strcmp(arg, "hysteresis"))
			d->thresh = GSC_THRESH_HYST;
		else
			return cli_bad(prog, "threshold", arg, "off, hard or hyst");
		return 0;
	case OPT_CPRIME:
		if (!strcmp(arg, "max")) {
			d->cprime = GSC_CPRIME_MAX;
		} else if (arg[0] == 'p' && !cli_parse_double(arg + 1, &x)) {
			d->cprime = GSC_CPRIME_PCTL;
			d->cprime_value = x;
		} else if (!cli_parse_double(arg, &x)) {
			d->cprime = GSC_CPRIME_CONST;
			d->cprime_value = x;
		} else {
			return cli_bad(prog, "cprime", arg,
				       "max, pNN (a percentile) or a constant");
		}
		return 0;
	case OPT_TAU:
		if (cli_parse_double(arg, &d->tau_factor))
			return cli_bad(prog, "tau", arg, "a number");
		return 0;
	case OPT_CLIP_POS:
		d->clip_pos = 1;
		return 0;
	case OPT_NO_CLIP_POS:
		d->clip_pos = 0;
		return 0;
	case OPT_BINS:
		if (!strcmp(arg, "exp"))
			d->bins = GSC_BINS_EXP;
		else if (!strcmp(arg, "repeat"))
			d->bins = GSC_BINS_REPEAT;
		else
			return cli_bad(prog, "bins", arg, "exp or repeat");
		return 0;
	case OPT_NBINS:
		if (cli_parse_size(arg, &d->n_bins))
			return cli_bad(prog, "nbins", arg, "a count");
		return 0;
	case OPT_FORM:
		if (!strcmp(arg, "ring"))
			d->form = GSC_FORM_RING;
		else if (!strcmp(arg, "two-sided"))
			d->form = GSC_FORM_TWOSIDED;
		else
			return cli_bad(prog, "form", arg, "ring or two-sided");
		return 0;
	case OPT_MATCHING:
		if (!strcmp(arg, "best"))
			m->matching = GSC_MATCHING_BEST;
		else if (!strcmp(arg, "anchor"))
			m->matching = GSC_MATCHING_ANCHOR;
		else if (!strcmp(arg, "hungarian"))
			m->matching = GSC_MATCHING_HUNGARIAN;
		else if (!strcmp(arg, "dp"))
			m->matching = GSC_MATCHING_DP;
		else
			return cli_bad(prog, "matching", arg, "best, anchor, hungarian or dp");
		return 0;
	case OPT_ANCHORS:
		if (cli_parse_size(arg, &z) || z > 2)
			return cli_bad(prog, "anchors", arg, "0, 1 or 2");
		m->anchors = (unsigned)z;
		return 0;
	case OPT_C1:
	case OPT_C2:
	case OPT_PENALTY:
		if (cli_parse_double(arg, &x) || x < 0)
			return cli_bad(prog, opt == OPT_C1 ? "c1" : opt == OPT_C2 ? "c2" : "penalty",
				       arg, "a number >= 0");
		*(opt == OPT_C1 ? &m->c1 : opt == OPT_C2 ? &m->c2 : &m->penalty) = x;
		return 0;
	case OPT_SYMMETRIC:
		m->symmetric = 1;
		return 0;
	case OPT_ONE_WAY:
		m->symmetric = 0;
		return 0;
	case OPT_MIRROR:
		m->mirror = 1;
		return 0;
	case OPT_NO_MIRROR:
		m->mirror = 0;
		return 0;
	case OPT_OCCLUSION:
		if (cli_parse_double(arg, &m->occlusion) || m->occlusion < 0)
			return cli_bad(prog, "occlusion", arg, "a number >= 0");
		return 0;
	case OPT_SC_WEIGHT:
		if (cli_parse_double(arg, &m->sc_weight) || m->sc_weight < 0)
			return cli_bad(prog, "sc-weight", arg, "a number >= 0");
		return 0;
	case OPT_COST:
		if (!strcmp(arg, "dissim"))
			m->cost = GSC_COST_DISSIM;
		else if (!strcmp(arg, "desc"))
			m->cost = GSC_COST_DESC;
		else
			return cli_bad(prog, "cost", arg, "dissim or desc");
		return 0;
	}
	return CLI_USAGE;
}

static const char *
cli_name_thresh(enum gsc_thresh t)
{
	return t == GSC_THRESH_OFF ? "off" : t == GSC_THRESH_HARD ? "hard" : "hyst";
}

void
cli_shape_help(FILE *f)
{
	struct gsc_desc_opts d;
	struct gsc_match_opts m;
	gsc_desc_opts_init(&d);
	gsc_match_opts_init(&m);
	char cp[64];
	if (d.cprime == GSC_CPRIME_MAX)
		snprintf(cp, sizeof cp, "max");
	else if (d.cprime == GSC_CPRIME_PCTL)
		snprintf(cp, sizeof cp, "p%g", d.cprime_value);
	else
		snprintf(cp, sizeof cp, "%g", d.cprime_value);
	fprintf(f,
		"Descriptor options:\n"
		"  --descriptor gsc|sc|cmap|gsc+sc  geodesic shape context, shape context,\n"
		"                            curvature map, or gsc and sc together (default gsc)\n"
		"  --preset default|paper    paper: the method exactly as printed\n"
		"                            (Eq. 2, C' = max, ring, repeated bins)\n"
		"  --points N                points per shape, 0 = every boundary pixel (%zu)\n"
		"  --w N                     curvature fit half-width, 3..5 (%u)\n"
		"  --signal N                curvature signal samples, 0 = points (%zu)\n"
		"  --unit X                  curvature of a circle fed to Eq. 1/2 (%g)\n"
		"  --clip X                  clip |curvature| at X, 0 = off (%g)\n"
		"  --threshold off|hard|hyst none, Eq. 1 or Eq. 2 (%s)\n"
		"  --cprime max|pNN|X        C': maximum, percentile, constant (%s)\n"
		"  --tau F                   tau = F x mean negative curvature (%g)\n"
		"  --clip-pos, --no-clip-pos clip positive values at 1 (%s)\n"
		"  --bins exp|repeat         bin widths 1,2,4.. or 1,1,2,2,.. (%s)\n"
		"  --nbins N                 bins per side (%zu)\n"
		"  --form ring|two-sided     pool both sides or keep them apart (%s)\n"
		"Matching options:\n"
		"  --matching M              best, anchor (section 3.2), hungarian\n"
		"                            (one-to-one) or dp (order-preserving) (%s)\n"
		"  --anchors 0|1|2           anchor pairs (all but best) (%u)\n"
		"  --c1 X, --c2 X            anchor weights, in mean A_S entries (%g, %g)\n"
		"  --penalty X               second-anchor penalty, same unit (%g)\n"
		"  --symmetric, --one-way    cost both ways or A to B only (%s)\n"
		"  --mirror, --no-mirror     also try B's mirror image (%s)\n"
		"  --cost dissim|desc        charge the matched DisSim, or only the\n"
		"                            descriptor distance A_S (%s)\n"
		"  --sc-weight X             gsc+sc: weight of the shape context (%g)\n"
		"  --occlusion X             dp: cost of an unmatched point, in mean\n"
		"                            A_S entries (%g)\n",
		d.n_points, d.w, d.n_signal, d.unit, d.clip,
		cli_name_thresh(d.thresh), cp, d.tau_factor,
		d.clip_pos ? "on" : "off",
		d.bins == GSC_BINS_EXP ? "exp" : "repeat", d.n_bins,
		d.form == GSC_FORM_RING ? "ring" : "two-sided",
		m.matching == GSC_MATCHING_BEST ? "best"
		: m.matching == GSC_MATCHING_ANCHOR ? "anchor"
		: m.matching == GSC_MATCHING_HUNGARIAN ? "hungarian" : "dp", m.anchors,
		m.c1, m.c2, m.penalty, m.symmetric ? "symmetric" : "one-way",
		m.mirror ? "on" : "off", m.cost == GSC_COST_DESC ? "desc" : "dissim", m.sc_weight, m.occlusion);
}

void
cli_json_string(FILE *f, const char *s)
{
	fputc('"', f);
	for (const unsigned char *p = (const unsigned char *)s; *p; p++) {
		if (*p == '"' || *p == '\\')
			fprintf(f, "\\%c", *p);
		else if (*p < 0x20)
			fprintf(f, "\\u%04x", *p);
		else
			fputc(*p, f);
	}
	fputc('"', f);
}
