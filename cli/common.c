/* common.c: shape loading (files and "gen:" specs) and the descriptor and
 * matching options shared by the gsc commands. */
#include <assert.h>
#include <errno.h>
#ifdef __GLIBC__
#include <malloc.h>
#endif
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "cli.h"
#include "gsc-query.h"
#include "gsc-shapegen.h"

int
cli_parse_double(const char *s, double *v)
{
	char *end;
	if (!s || !*s)
		return -1;
	errno = 0;
	double x = strtod(s, &end);
	/* ERANGE on underflow still gives the (tiny) value: a number. */
	if (*end || !isfinite(x) || (errno && fabs(x) >= 1))
		return -1;
	*v = x;
	return 0;
}

int
cli_parse_u64(const char *s, uint64_t *v)
{
	char *end;
	if (!s || *s < '0' || *s > '9')
		return -1;
	errno = 0;
	unsigned long long x = strtoull(s, &end, 10);
	if (*end || errno || x > UINT64_MAX)
		return -1;
	*v = (uint64_t)x;
	return 0;
}

int
cli_parse_size(const char *s, size_t *v)
{
	uint64_t x;
	if (cli_parse_u64(s, &x) || x > SIZE_MAX)
		return -1;
	*v = (size_t)x;
	return 0;
}

int
cli_opt_count(const char *prog, const char *opt, const char *arg, size_t lo,
	      size_t hi, size_t *v)
{
	size_t x;
	if (cli_parse_size(arg, &x) || x < lo || x > hi) {
		fprintf(stderr, "%s: --%s '%s': expected an integer in %zu..%zu\n", prog,
			opt, arg, lo, hi);
		return CLI_USAGE;
	}
	*v = x;
	return 0;
}

int
cli_opt_number(const char *prog, const char *opt, const char *arg, double lo,
	       double hi, double *v)
{
	double x;
	if (cli_parse_double(arg, &x) || !(x >= lo && x <= hi)) {
		fprintf(stderr, "%s: --%s '%s': expected a number in [%g, %g]\n", prog,
			opt, arg, lo, hi);
		return CLI_USAGE;
	}
	*v = x;
	return 0;
}

/* The ranges of a gen: spec's keys. */
#define GEN_ROT_MAX 36000.0
#define GEN_SCALE_MIN 0.01
#define GEN_SCALE_MAX 100.0
#define GEN_NOISE_MAX 100.0
#define GEN_SIDE_MAX 32767

/* "gen:NAME,key=value,..." */
static int
cli_load_gen(const char *spec, const struct gsc_load_opts *lo,
	     struct gsc_contour **out, struct gsc_err *err)
{
	int rc = 0;
	struct gsc_shapegen_opts go;
	struct gsc_contour *poly = NULL;
	struct gsc_mask *mask = NULL;
	char buf[512];
	gsc_shapegen_opts_init(&go);
	if (strlen(spec) >= sizeof buf)
		return gsc_err_set(err, GSC_ERANGE, "%.40s...: spec too long", spec);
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
			if (xs)
				*xs++ = 0;
			if (!xs || cli_parse_size(eq, &go.width) ||
			    cli_parse_size(xs, &go.height) || !go.width || !go.height ||
			    go.width > GEN_SIDE_MAX || go.height > GEN_SIDE_MAX)
				return gsc_err_set(err, GSC_ERANGE,
						   "%s: size must be WxH, each 1..%d", spec,
						   GEN_SIDE_MAX);
			go.cx = go.width / 2.0;
			go.cy = go.height / 2.0;
			continue;
		}
		if (!strcmp(kv, "seed")) {
			if (cli_parse_u64(eq, &go.seed))
				return gsc_err_set(err, GSC_ERANGE,
						   "%s: seed '%s' is not an integer in 0..%llu",
						   spec, eq, (unsigned long long)UINT64_MAX);
			continue;
		}
		double lo_v = 0, hi_v = 0;
		if (!strcmp(kv, "rot"))
			lo_v = -GEN_ROT_MAX, hi_v = GEN_ROT_MAX;
		else if (!strcmp(kv, "scale"))
			lo_v = GEN_SCALE_MIN, hi_v = GEN_SCALE_MAX;
		else if (!strcmp(kv, "noise"))
			lo_v = 0, hi_v = GEN_NOISE_MAX;
		else
			return gsc_err_set(err, GSC_ERANGE,
					   "%s: unknown key '%s' (rot, scale, noise, seed, size)",
					   spec, kv);
		if (cli_parse_double(eq, &x)) {
			char *end;
			(void)strtod(eq, &end);
			return gsc_err_set(err, GSC_ERANGE,
					   *eq && !*end ? "%s: %s = %s out of range" /* overflow */
							: "%s: %s '%s' is not a number",
					   spec, kv, eq);
		}
		if (!(x >= lo_v && x <= hi_v))
			return gsc_err_set(err, GSC_ERANGE,
					   "%s: %s = %s out of range [%g, %g]", spec, kv, eq,
					   lo_v, hi_v);
		if (!strcmp(kv, "rot"))
			go.rotation = x * M_PI / 180;
		else if (!strcmp(kv, "scale"))
			go.scale = x;
		else
			go.noise = x;
	}
	size_t max_pixels = lo ? lo->max_pixels : GSC_MAX_PIXELS_DEFAULT;
	if (go.width * go.height > max_pixels)
		return gsc_err_set(err, GSC_ERANGE,
				   "%s: canvas %zux%zu = %zu pixels is over the limit of %zu "
				   "(--max-pixels raises it)",
				   spec, go.width, go.height, go.width * go.height, max_pixels);
	struct gsc_err e2;
	if ((rc = gsc_shapegen_polygon(name, &go, &poly, &e2)) ||
	    (rc = gsc_shapegen_render(poly, go.width, go.height, &mask, &e2)) ||
	    (rc = gsc_contour_trace(mask, out, &e2)))
		gsc_err_set(err, rc, "%s: %s", spec, e2.msg);
	gsc_contour_free(poly);
	gsc_mask_free(mask);
	return rc;
}

/* "-": standard input, read whole (it may be a pipe) up to CLI_STDIN_MAX
 * bytes, then decoded from memory like a file. */
static int
cli_load_stdin(const struct gsc_load_opts *lo, struct gsc_contour **out,
	       struct gsc_err *err)
{
	size_t n = 0, cap = 1 << 16;
	unsigned char *buf = malloc(cap);
	int rc;
	if (!buf)
		return gsc_err_set(err, GSC_ENOMEM, "standard input: out of memory");
	for (;;) {
		if (n == cap) {
			unsigned char *nb;
			if (cap >= CLI_STDIN_MAX) {
				free(buf);
				return gsc_err_set(err, GSC_ERANGE,
						   "standard input: more than %zu bytes",
						   (size_t)CLI_STDIN_MAX);
			}
			cap = cap * 2 > CLI_STDIN_MAX ? CLI_STDIN_MAX : cap * 2;
			if (!(nb = realloc(buf, cap))) {
				free(buf);
				return gsc_err_set(err, GSC_ENOMEM,
						   "standard input: out of memory");
			}
			buf = nb;
		}
		size_t got = fread(buf + n, 1, cap - n, stdin);
		n += got;
		if (got == 0)
			break;
	}
	if (ferror(stdin)) {
		free(buf);
		return gsc_err_set(err, GSC_EIO, "standard input: read error");
	}
	rc = gsc_contour_load_memory(buf, n, "standard input", lo, out, err);
	free(buf);
	return rc;
}

int
cli_load_contour(const char *spec, const struct gsc_load_opts *lo,
		 struct gsc_contour **out, struct gsc_err *err)
{
	*out = NULL;
	if (!strncmp(spec, "gen:", 4))
		return cli_load_gen(spec, lo, out, err);
	if (!strcmp(spec, "-"))
		return cli_load_stdin(lo, out, err);
	return gsc_contour_load(spec, lo, out, err);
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
	OPT_SC_DIST,
	OPT_SC_NODES,
	OPT_THICKNESS,
	OPT_POOLING,
	OPT_MATCHING, /* the matching options from here on */
	OPT_THICK_WEIGHT,
	OPT_SPECTRUM_WEIGHT,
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
	OPT_MAX_PIXELS,
	OPT_BINARISE,
	OPT_RERANK,
	OPT_RERANK_K,
	OPT_RERANK_SCALE,
	OPT_RERANK_ITER,
	OPT_VERSION,
	OPT_QUIET,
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
	{"sc-distance", required_argument, NULL, OPT_SC_DIST},
	{"sc-nodes", required_argument, NULL, OPT_SC_NODES},
	{"thickness", required_argument, NULL, OPT_THICKNESS},
	{"thickness-weight", required_argument, NULL, OPT_THICK_WEIGHT},
	{"spectrum-weight", required_argument, NULL, OPT_SPECTRUM_WEIGHT},
	{"pooling", required_argument, NULL, OPT_POOLING},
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
	{"max-pixels", required_argument, NULL, OPT_MAX_PIXELS},
	{"binarise", required_argument, NULL, OPT_BINARISE},
	{"version", no_argument, NULL, OPT_VERSION},
	{"quiet", no_argument, NULL, OPT_QUIET},
	{NULL, 0, NULL, 0},
};

const struct option cli_rerank_longopts[] = {
	{"rerank", required_argument, NULL, OPT_RERANK},
	{"rerank-k", required_argument, NULL, OPT_RERANK_K},
	{"rerank-scale", required_argument, NULL, OPT_RERANK_SCALE},
	{"rerank-iter", required_argument, NULL, OPT_RERANK_ITER},
	{NULL, 0, NULL, 0},
};

/* Appends the table t to out (n entries so far); the new count. */
static size_t
cli_opts_append(struct option *out, size_t n, size_t cap, const struct option *t)
{
	for (; t->name && n + 1 < cap; t++)
		out[n++] = *t;
	/* Every table is sized with room to spare; running out is a bug. */
	assert(!t->name && n + 1 < cap);
	return n;
}

void
cli_opts_merge(struct option *out, size_t cap, const struct option *own)
{
	size_t n = cli_opts_append(out, 0, cap, own);
	n = cli_opts_append(out, n, cap, cli_shape_longopts);
	out[n] = (struct option){NULL, 0, NULL, 0};
}

void
cli_opts_merge_rerank(struct option *out, size_t cap, const struct option *own)
{
	size_t n = cli_opts_append(out, 0, cap, own);
	n = cli_opts_append(out, n, cap, cli_shape_longopts);
	n = cli_opts_append(out, n, cap, cli_rerank_longopts);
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
	o->quiet = 0;
	o->version = 0;
	o->sc_dist_given = 0;
	o->rerank = CLI_RERANK_DEFAULT;
	gsc_diffusion_opts_init(&o->diffusion);
	gsc_load_opts_init(&o->load);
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
	/* The values are checked here, at parse time, against the ranges of
	 * gsc_desc_opts_check and gsc_match_opts_check, with the range in
	 * the message. */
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
		/* The shape context baseline is Belongie's unless asked. */
		if (!o->sc_dist_given)
			d->sc_dist = d->kind == GSC_DESC_SC ? GSC_SC_EUCLID : GSC_SC_BOTH;
		return 0;
	case OPT_PRESET:
		if (strcmp(arg, "paper") && strcmp(arg, "default"))
			return cli_bad(prog, "preset", arg, "default or paper");
		return 0; /* applied by cli_shape_opts_init */
	case OPT_POINTS:
	case OPT_SIGNAL: {
		size_t hi = opt == OPT_POINTS ? GSC_DESC_MAX_POINTS : GSC_DESC_MAX_SIGNAL;
		const char *name = opt == OPT_POINTS ? "points" : "signal";
		if (cli_parse_size(arg, &z) || (z && z < 16) || z > hi) {
			char want[80];
			snprintf(want, sizeof want, "0 or an integer in 16..%zu", hi);
			return cli_bad(prog, name, arg, want);
		}
		*(opt == OPT_POINTS ? &d->n_points : &d->n_signal) = z;
		return 0;
	}
	case OPT_W:
		if (cli_opt_count(prog, "w", arg, 3, 5, &z))
			return CLI_USAGE;
		d->w = (unsigned)z;
		return 0;
	case OPT_UNIT:
		if (cli_parse_double(arg, &d->unit) ||
		    !(d->unit > 0 && d->unit <= GSC_DESC_MAX_UNIT)) {
			char want[80];
			snprintf(want, sizeof want, "a number in (0, %g]", GSC_DESC_MAX_UNIT);
			return cli_bad(prog, "unit", arg, want);
		}
		return 0;
	case OPT_CLIP:
		return cli_opt_number(prog, "clip", arg, 0, GSC_DESC_MAX_CLIP, &d->clip);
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
		} else if (arg[0] == 'p' && !cli_parse_double(arg + 1, &x) && x > 0 &&
			   x <= 100) {
			d->cprime = GSC_CPRIME_PCTL;
			d->cprime_value = x;
		} else if (!cli_parse_double(arg, &x) && x > 0 && x <= GSC_DESC_MAX_CPRIME) {
			d->cprime = GSC_CPRIME_CONST;
			d->cprime_value = x;
		} else {
			char want[120];
			snprintf(want, sizeof want,
				 "max, pNN (a percentile in (0, 100]) or a constant in (0, %g]",
				 GSC_DESC_MAX_CPRIME);
			return cli_bad(prog, "cprime", arg, want);
		}
		return 0;
	case OPT_TAU:
		return cli_opt_number(prog, "tau", arg, 0, GSC_DESC_MAX_TAU, &d->tau_factor);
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
		return cli_opt_count(prog, "nbins", arg, 1, 32, &d->n_bins);
	case OPT_FORM:
		if (!strcmp(arg, "ring"))
			d->form = GSC_FORM_RING;
		else if (!strcmp(arg, "two-sided"))
			d->form = GSC_FORM_TWOSIDED;
		else
			return cli_bad(prog, "form", arg, "ring or two-sided");
		return 0;
	case OPT_SC_DIST:
		if (!strcmp(arg, "euclid"))
			d->sc_dist = GSC_SC_EUCLID;
		else if (!strcmp(arg, "inner"))
			d->sc_dist = GSC_SC_INNER;
		else if (!strcmp(arg, "both"))
			d->sc_dist = GSC_SC_BOTH;
		else
			return cli_bad(prog, "sc-distance", arg, "euclid, inner or both");
		o->sc_dist_given = 1;
		return 0;
	case OPT_SC_NODES:
		return cli_opt_count(prog, "sc-nodes", arg, 8, 256, &d->inner_nodes);
	case OPT_THICKNESS:
		if (!strcmp(arg, "on"))
			d->thickness = 1;
		else if (!strcmp(arg, "off"))
			d->thickness = 0;
		else
			return cli_bad(prog, "thickness", arg, "on or off");
		return 0;
	case OPT_THICK_WEIGHT:
		return cli_opt_number(prog, "thickness-weight", arg, 0, GSC_MATCH_MAX_SC_WEIGHT,
				      &m->thick_weight);
	case OPT_SPECTRUM_WEIGHT:
		return cli_opt_number(prog, "spectrum-weight", arg, 0, GSC_MATCH_MAX_SC_WEIGHT,
				      &m->spectrum_weight);
	case OPT_POOLING:
		if (!strcmp(arg, "spectral"))
			d->pooling = GSC_POOLING_SPECTRAL;
		else if (!strcmp(arg, "quantiles"))
			d->pooling = GSC_POOLING_QUANTILES;
		else
			return cli_bad(prog, "pooling", arg, "spectral or quantiles");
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
		if (cli_opt_count(prog, "anchors", arg, 0, 2, &z))
			return CLI_USAGE;
		m->anchors = (unsigned)z;
		return 0;
	case OPT_C1:
		return cli_opt_number(prog, "c1", arg, 0, GSC_MATCH_MAX_WEIGHT, &m->c1);
	case OPT_C2:
		return cli_opt_number(prog, "c2", arg, 0, GSC_MATCH_MAX_WEIGHT, &m->c2);
	case OPT_PENALTY:
		return cli_opt_number(prog, "penalty", arg, 0, GSC_MATCH_MAX_WEIGHT,
				      &m->penalty);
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
		return cli_opt_number(prog, "occlusion", arg, 0, GSC_MATCH_MAX_OCCLUSION,
				      &m->occlusion);
	case OPT_SC_WEIGHT:
		return cli_opt_number(prog, "sc-weight", arg, 0, GSC_MATCH_MAX_SC_WEIGHT,
				      &m->sc_weight);
	case OPT_MAX_PIXELS:
		return cli_opt_count(prog, "max-pixels", arg, 1, GSC_MAX_SIDE * GSC_MAX_SIDE,
				     &o->load.max_pixels);
	case OPT_BINARISE:
		if (!strcmp(arg, "border"))
			o->load.binarise = GSC_BINARISE_BORDER;
		else if (!strcmp(arg, "otsu"))
			o->load.binarise = GSC_BINARISE_OTSU;
		else
			return cli_bad(prog, "binarise", arg, "border or otsu");
		return 0;
	case OPT_RERANK:
		if (!strcmp(arg, "none"))
			o->rerank = CLI_RERANK_NONE;
		else if (!strcmp(arg, "diffusion"))
			o->rerank = CLI_RERANK_DIFFUSION;
		else
			return cli_bad(prog, "rerank", arg, "none or diffusion");
		return 0;
	case OPT_RERANK_K:
		return cli_opt_count(prog, "rerank-k", arg, 2, GSC_DIFFUSION_MAX_K,
				     &o->diffusion.k);
	case OPT_RERANK_SCALE:
		return cli_opt_count(prog, "rerank-scale", arg, 1, GSC_DIFFUSION_MAX_K,
				     &o->diffusion.k_scale);
	case OPT_RERANK_ITER:
		return cli_opt_count(prog, "rerank-iter", arg, 1, 100, &o->diffusion.iterations);
	case OPT_VERSION:
		o->version = 1;
		return 0;
	case OPT_QUIET:
		o->quiet = 1;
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

void
cli_query_opts(const struct cli_shape_opts *so, struct gsc_query_opts *qo)
{
	qo->match = so->match;
	qo->diffusion = so->diffusion;
	qo->rerank = so->rerank == CLI_RERANK_NONE	  ? GSC_RERANK_NONE
		     : so->rerank == CLI_RERANK_DIFFUSION ? GSC_RERANK_DIFFUSION
							  : GSC_RERANK_AUTO;
}

void
cli_rerank_help(FILE *f)
{
	struct gsc_diffusion_opts d;
	gsc_diffusion_opts_init(&d);
	fprintf(f,
		"Re-ranking options (the collection's own context, diffusion over the\n"
		"graph of each shape's nearest neighbours):\n"
		"  --rerank none|diffusion   re-rank the costs (default: diffusion)\n"
		"  --rerank-k N              neighbours a shape keeps, itself included (%zu)\n"
		"  --rerank-scale N          neighbours whose mean cost is its kernel width (%zu)\n"
		"  --rerank-iter N           diffusion steps (%zu)\n",
		d.k, d.k_scale, d.iterations);
}

void
cli_malloc_policy(void)
{
#ifdef __GLIBC__
	/* Every shape allocates and frees a few hundred kB (the mask, the
	 * tracer's padded copy, the descriptor).  By default glibc gives such
	 * memory back to the system at each free (madvise on a thread's
	 * arena, or munmap past its adaptive threshold) and the next shape
	 * faults it in again: 5% to 20% of a build's time in the kernel.
	 * Kept up to 8 MB an arena, and allocations up to 4 MB from the heap
	 * (which also stops the adaptive threshold), the pages are reused;
	 * at most 8 MB an arena stays with the process after a burst.  A
	 * user's own setting (MALLOC_*_ or GLIBC_TUNABLES) is left as it is. */
	const char *t = getenv("GLIBC_TUNABLES");
	if (getenv("MALLOC_TRIM_THRESHOLD_") || getenv("MALLOC_MMAP_THRESHOLD_") ||
	    (t && strstr(t, "malloc")))
		return;
	mallopt(M_TRIM_THRESHOLD, 8 << 20);
	mallopt(M_MMAP_THRESHOLD, 4 << 20);
#endif
}

int
cli_version(const char *prog)
{
	printf("%s (gsc) %s\n", prog, gsc_version());
	if (fflush(stdout)) {
		fprintf(stderr, "%s: cannot write the output\n", prog);
		return CLI_FAIL;
	}
	return CLI_OK;
}

void
cli_general_help(FILE *f)
{
	fprintf(f, "  --quiet           no progress and no warnings, only errors\n"
		   "  --version         print the version and exit\n"
		   "  -h, --help        this help\n");
}

const char *
cli_desc_name(enum gsc_desc_kind k)
{
	return k == GSC_DESC_SC ? "sc" : k == GSC_DESC_CMAP ? "cmap" : k == GSC_DESC_GSCSC ? "gsc+sc" : "gsc";
}

const char *
cli_matching_name(enum gsc_matching m)
{
	return m == GSC_MATCHING_BEST ? "best" : m == GSC_MATCHING_ANCHOR ? "anchor"
	       : m == GSC_MATCHING_HUNGARIAN ? "hungarian" : "dp";
}

const char *
cli_store(const char *given, int *explicit)
{
	const char *env = getenv("GSC_DB");
	*explicit = given != NULL;
	if (given)
		return given;
	return env && *env ? env : CLI_STORE_DEFAULT;
}

int
cli_distinct_stores(const char *prog, const char *const *db, size_t n)
{
	for (size_t k = 1; k < n; k++)
		for (size_t j = 0; j < k; j++) {
			struct stat a, b;
			if (!stat(db[j], &a) && !stat(db[k], &b) && a.st_dev == b.st_dev &&
			    a.st_ino == b.st_ino) {
				fprintf(stderr, "%s: %s and %s are the same store\n", prog, db[j],
					db[k]);
				return CLI_USAGE;
			}
		}
	return 0;
}

int
cli_store_missing(const char *prog, const char *db, int explicit)
{
	struct stat st;
	if (stat(db, &st) == 0 || errno != ENOENT)
		return 0;
	const char *env = getenv("GSC_DB");
	if (explicit)
		fprintf(stderr, "%s: %s: no such store; build one with 'gsc-index build --db %s FOLDER'\n",
			prog, db, db);
	else if (env && *env)
		fprintf(stderr, "%s: %s (from $GSC_DB): no such store; build one with "
			"'gsc-index build FOLDER', or give --db STORE\n", prog, db);
	else
		fprintf(stderr, "%s: no store: $GSC_DB is not set and there is no %s in the "
			"current folder; build one with 'gsc-index build FOLDER', or give --db STORE\n",
			prog, db);
	return CLI_FAIL;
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
		"                            curvature map, or gsc and sc together (%s)\n"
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
		"  --sc-distance euclid|inner|both  shape context over Euclidean\n"
		"                            or inner distances and angles, or both\n"
		"                            side by side (%s; euclid with --descriptor sc)\n"
		"  --sc-nodes N              inner distances among at most N of the\n"
		"                            points, 8..256 (%zu)\n"
		"  --thickness on|off        gsc+sc: two local-thickness channels per\n"
		"                            point, the inward chord and the inner\n"
		"                            tangent disc (%s)\n"
		"  --pooling spectral|quantiles  the pooled vector the prefilter\n"
		"                            indexes (%s; quantiles: before 2026-12)\n"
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
		"  --thickness-weight X      gsc+sc: weight of each thickness channel (%g)\n"
		"  --spectrum-weight X       gsc+sc: the cost times 1 + X x the distance\n"
		"                            of the shapes' shape-context spectra, 0 =\n"
		"                            off (%g)\n"
		"  --occlusion X             dp: cost of an unmatched point, in mean\n"
		"                            A_S entries (%g)\n"
		"Input options:\n"
		"  --max-pixels N            refuse larger images and gen: canvases\n"
		"                            (%zu; about 2 bytes a pixel to load)\n"
		"  --binarise border|otsu    bright = gray >= 128, or above Otsu's\n"
		"                            threshold (gray scans); the border's\n"
		"                            majority is the background (border)\n",
		cli_desc_name(d.kind), d.n_points, d.w, d.n_signal, d.unit, d.clip,
		cli_name_thresh(d.thresh), cp, d.tau_factor,
		d.clip_pos ? "on" : "off",
		d.bins == GSC_BINS_EXP ? "exp" : "repeat", d.n_bins,
		d.form == GSC_FORM_RING ? "ring" : "two-sided",
		d.sc_dist == GSC_SC_INNER ? "inner" : d.sc_dist == GSC_SC_BOTH ? "both" : "euclid",
		d.inner_nodes, d.thickness ? "on" : "off",
		d.pooling == GSC_POOLING_SPECTRAL ? "spectral" : "quantiles",
		cli_matching_name(m.matching), m.anchors,
		m.c1, m.c2, m.penalty, m.symmetric ? "symmetric" : "one-way",
		m.mirror ? "on" : "off", m.cost == GSC_COST_DESC ? "desc" : "dissim", m.sc_weight,
		m.thick_weight, m.spectrum_weight, m.occlusion,
		(size_t)GSC_MAX_PIXELS_DEFAULT);
}
