/* make-dataset: a large labelled image folder from a small one, for store
 * and search benchmarks at scale: each output is a random deformation
 * (gsc_shapegen_deform) of a source silhouette, rendered as a PNG, with
 * the source's class in labels.tsv.
 * Every shape has its own random stream, so --jobs J threads make the
 * same files as one.
 * Usage: make-dataset --out DIR --count N [--seed S] [--size PX] [--jobs J] SRC_DIR */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "bench.h"
#include "cli.h"
#include "gsc-shapegen.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* The deformation of every output, drawn per shape: rotation uniform,
 * scale uniform in this range times the scale that fits the source's
 * diameter into DS_FILL of the canvas, noise uniform in 0..DS_NOISE px,
 * bend angle uniform in +-DS_BEND, stretch uniform in 0..DS_STRETCH. */
#define DS_FILL 0.75
#define DS_SCALE_LO 0.7
#define DS_SCALE_HI 1.3
#define DS_NOISE 1.0
#define DS_BEND (30 * M_PI / 180)
#define DS_STRETCH 0.1
/* Clear pixels kept round a shape that has to shrink to fit. */
#define DS_MARGIN 2.0

struct ds_source {
	char *file, *cls, *stem;
	struct gsc_contour *c;
	double diameter;
};

static void
ds_usage(FILE *f)
{
	fputs(
	    "usage: make-dataset --out DIR --count N [--seed S] [--size PX] "
	    "SRC_DIR\n"
	    "Writes N random deformations of the shapes listed in\n"
	    "SRC_DIR/labels.tsv (a header line, then FILE<TAB>CLASS) as\n"
	    "PX x PX grayscale PNGs (shape 255 on 0) named STEM-K.png\n"
	    "(K = 0..N-1, cycling through the sources), with DIR/labels.tsv.\n"
	    "\n"
	    "  --out DIR     output folder (created if missing)\n"
	    "  --count N     number of shapes\n"
	    "  --seed S      PRNG seed (default 1)\n"
	    "  --size PX     canvas side (default 160)\n"
	    "  --jobs J      threads (default 1; the files do not depend on it)\n",
	    f);
}

/* The file name without folder and extension. */
static char *
ds_stem(const char *file)
{
	const char *b = strrchr(file, '/');
	b = b ? b + 1 : file;
	const char *dot = strrchr(b, '.');
	size_t len = dot && dot != b ? (size_t)(dot - b) : strlen(b);
	char *s = malloc(len + 1);
	if (s) {
		memcpy(s, b, len);
		s[len] = '\0';
	}
	return s;
}

/* Largest distance between two vertices: the shape's extent in its worst
 * orientation.  O(n^2), once per source. */
static double
ds_diameter(const struct gsc_contour *c)
{
	double best = 0;
	for (size_t i = 0; i < c->n; i++)
		for (size_t j = i + 1; j < c->n; j++) {
			double dx = c->p[i].x - c->p[j].x;
			double dy = c->p[i].y - c->p[j].y;
			best = fmax(best, dx * dx + dy * dy);
		}
	return sqrt(best);
}

static void
ds_free_sources(struct ds_source *s, size_t n)
{
	for (size_t i = 0; i < n; i++) {
		free(s[i].file);
		free(s[i].cls);
		free(s[i].stem);
		gsc_contour_free(s[i].c);
	}
	free(s);
}

/* Reads dir/labels.tsv and loads every shape it lists. */
static int
ds_load_sources(const char *dir, struct ds_source **out, size_t *nout)
{
	struct ds_source *s = NULL;
	size_t n = 0, cap = 0, lineno = 0;
	char path[4096], line[1024];
	struct gsc_err err;
	int rc = 0;

	snprintf(path, sizeof path, "%s/labels.tsv", dir);
	FILE *f = fopen(path, "r");
	if (!f) {
		fprintf(stderr, "make-dataset: %s: cannot open: %s\n", path,
			strerror(errno));
		return -1;
	}
	while (fgets(line, sizeof line, f)) {
		lineno++;
		line[strcspn(line, "\r\n")] = '\0';
		if (lineno == 1 || line[0] == '\0')
			continue;
		char *tab = strchr(line, '\t');
		if (!tab || tab == line || tab[1] == '\0') {
			fprintf(stderr,
				"make-dataset: %s:%zu: expected "
				"FILE<TAB>CLASS\n",
				path, lineno);
			rc = -1;
			goto out;
		}
		*tab = '\0';
		if (n == cap) {
			size_t nc = cap ? 2 * cap : 128;
			struct ds_source *t = realloc(s, nc * sizeof *t);
			if (!t) {
				rc = -1;
				goto out;
			}
			s = t;
			cap = nc;
		}
		struct ds_source *it = &s[n++];
		memset(it, 0, sizeof *it);
		it->file = strdup(line);
		it->cls = strdup(tab + 1);
		it->stem = ds_stem(line);
		if (!it->file || !it->cls || !it->stem) {
			fprintf(stderr, "make-dataset: out of memory\n");
			rc = -1;
			goto out;
		}
		int len = snprintf(path, sizeof path, "%s/%s", dir, line);
		if (len < 0 || (size_t)len >= sizeof path) {
			fprintf(stderr, "make-dataset: %s/%s: path too long\n",
				dir, line);
			rc = -1;
			goto out;
		}
		if (gsc_contour_load(path, NULL, &it->c, &err)) {
			fprintf(stderr, "make-dataset: %s\n", err.msg);
			rc = -1;
			goto out;
		}
		it->diameter = ds_diameter(it->c);
		if (!(it->diameter > 0)) {
			fprintf(stderr, "make-dataset: %s: shape too small\n",
				path);
			rc = -1;
			goto out;
		}
	}
	if (ferror(f)) {
		fprintf(stderr, "make-dataset: %s/labels.tsv: read error\n",
			dir);
		rc = -1;
	} else if (!rc && n == 0) {
		fprintf(stderr, "make-dataset: %s/labels.tsv lists no shapes\n",
			dir);
		rc = -1;
	}
out:
	fclose(f);
	if (rc) {
		ds_free_sources(s, n);
		s = NULL;
		n = 0;
	}
	*out = s;
	*nout = n;
	return rc;
}

/* Deforms src as o asks, shrinking the scale if the result would not fit
 * the canvas with DS_MARGIN to spare, and centres its bounding box on the
 * canvas. */
static int
ds_place(const struct gsc_contour *src, struct gsc_deform_opts *o, size_t size,
	 struct gsc_contour **out, struct gsc_err *err)
{
	struct gsc_contour *d = NULL;
	double avail = (double)size - 1 - 2 * DS_MARGIN;
	double x0 = 0, x1 = 0, y0 = 0, y1 = 0;
	int rc;

	o->cx = o->cy = 0;
	/* Noise does not scale, so one shrink may leave a pixel too many:
	 * try again, aiming a little lower. */
	for (size_t round = 0;; round++) {
		if ((rc = gsc_shapegen_deform(src, o, &d, err)))
			return rc;
		x0 = y0 = INFINITY;
		x1 = y1 = -INFINITY;
		for (size_t i = 0; i < d->n; i++) {
			x0 = fmin(x0, d->p[i].x);
			x1 = fmax(x1, d->p[i].x);
			y0 = fmin(y0, d->p[i].y);
			y1 = fmax(y1, d->p[i].y);
		}
		double big = fmax(x1 - x0, y1 - y0);
		if (big <= avail || round == 4)
			break;
		o->scale *= (avail - (double)round) / big;
		gsc_contour_free(d);
		d = NULL;
	}
	double dx = 0.5 * (double)(size - 1) - 0.5 * (x0 + x1);
	double dy = 0.5 * (double)(size - 1) - 0.5 * (y0 + y1);
	for (size_t i = 0; i < d->n; i++) {
		d->p[i].x += dx;
		d->p[i].y += dy;
	}
	*out = d;
	return 0;
}

struct ds_job {
	const struct ds_source *src;
	size_t nsrc, count, size, seed, jobs, t;
	const char *outdir;
	uint64_t *hash;  /* a shape's FNV-1a of its mask */
	atomic_size_t *done;
	atomic_int *failed;
	double t0;
};

/* FNV-1a of the n bytes p, from h. */
static uint64_t
ds_fnv(uint64_t h, const unsigned char *p, size_t n)
{
	for (size_t i = 0; i < n; i++) {
		h ^= p[i];
		h *= 0x100000001b3u;
	}
	return h;
}
#define DS_FNV_BASIS 0xcbf29ce484222325u

/* Shapes t, t + jobs, ...: deformed, rendered and written. */
static void *
ds_work(void *arg)
{
	struct ds_job *j = arg;
	char path[4096];
	for (size_t k = j->t; k < j->count && !atomic_load(j->failed); k += j->jobs) {
		const struct ds_source *s = &j->src[k % j->nsrc];
		struct gsc_deform_opts o;
		struct gsc_contour *d = NULL;
		struct gsc_mask *m = NULL;
		struct gsc_err err;
		size_t size = j->size;
		/* Shape k's own stream, so that any one can be remade. */
		uint64_t st = (uint64_t)j->seed * 0x100000001b3u + k;

		gsc_deform_opts_init(&o);
		o.rotation = 2 * M_PI * bench_unif(&st);
		o.scale = DS_FILL * (double)size / s->diameter *
			  (DS_SCALE_LO +
			   (DS_SCALE_HI - DS_SCALE_LO) * bench_unif(&st));
		o.noise = DS_NOISE * bench_unif(&st);
		o.bend = DS_BEND;
		o.stretch = DS_STRETCH * bench_unif(&st);
		o.seed = bench_rand(&st);
		if (ds_place(s->c, &o, size, &d, &err) ||
		    gsc_shapegen_render(d, size, size, &m, &err)) {
			fprintf(stderr, "make-dataset: %s: %s\n", s->file,
				err.msg);
			gsc_contour_free(d);
			atomic_store(j->failed, 1);
			break;
		}
		gsc_contour_free(d);
		j->hash[k] = ds_fnv(DS_FNV_BASIS, m->px, size * size);
		snprintf(path, sizeof path, "%s/%s-%zu.png", j->outdir, s->stem,
			 k);
		struct gsc_err werr;
		int wrc = cli_write_mask_png(path, m, &werr);
		if (wrc)
			fprintf(stderr, "make-dataset: %s\n", werr.msg);
		gsc_mask_free(m);
		if (wrc) {
			atomic_store(j->failed, 1);
			break;
		}
		size_t n = atomic_fetch_add(j->done, 1) + 1;
		if (n % 10000 == 0)
			fprintf(stderr, "make-dataset: %zu/%zu (%.1f s)\n",
				n, j->count, bench_now() - j->t0);
	}
	return NULL;
}

int
main(int argc, char **argv)
{
	enum { OPT_OUT = 1, OPT_COUNT, OPT_SEED, OPT_SIZE, OPT_JOBS, OPT_HELP };
	static const struct option opts[] = {
		{"out", required_argument, NULL, OPT_OUT},
		{"count", required_argument, NULL, OPT_COUNT},
		{"seed", required_argument, NULL, OPT_SEED},
		{"size", required_argument, NULL, OPT_SIZE},
		{"jobs", required_argument, NULL, OPT_JOBS},
		{"help", no_argument, NULL, OPT_HELP},
		{NULL, 0, NULL, 0},
	};
	const char *outdir = NULL;
	size_t count = 0, size = 160, seed = 1, jobs = 1;
	int have_count = 0, c;

	while ((c = getopt_long(argc, argv, "h", opts, NULL)) != -1) {
		int bad = 0;
		if (c == OPT_OUT) {
			outdir = optarg;
		} else if (c == OPT_COUNT) {
			bad = cli_parse_size(optarg, &count);
			have_count = 1;
		} else if (c == OPT_SEED) {
			bad = cli_parse_size(optarg, &seed);
		} else if (c == OPT_SIZE) {
			bad = cli_parse_size(optarg, &size) || size < 16 ||
			      size > 32767;
		} else if (c == OPT_JOBS) {
			bad = cli_parse_size(optarg, &jobs) || jobs < 1 || jobs > 256;
		} else if (c == OPT_HELP || c == 'h') {
			ds_usage(stdout);
			return CLI_OK;
		} else {
			ds_usage(stderr);
			return CLI_USAGE;
		}
		if (bad) {
			fprintf(stderr,
				"make-dataset: invalid value '%s' for "
				"--%s\n",
				optarg, opts[c - 1].name);
			return CLI_USAGE;
		}
	}
	if (!outdir || !have_count || argc - optind != 1) {
		ds_usage(stderr);
		return CLI_USAGE;
	}
	const char *srcdir = argv[optind];

	struct ds_source *src = NULL;
	size_t nsrc = 0;
	FILE *lab = NULL;
	char path[4096];
	int rc = CLI_OK;

	fprintf(stderr, "make-dataset: seed %zu\n", seed);
	if (ds_load_sources(srcdir, &src, &nsrc))
		return CLI_FAIL;
	if (mkdir(outdir, 0777) != 0 && errno != EEXIST) {
		fprintf(stderr, "make-dataset: %s: cannot create: %s\n", outdir,
			strerror(errno));
		rc = CLI_FAIL;
		goto out;
	}
	snprintf(path, sizeof path, "%s/labels.tsv", outdir);
	lab = fopen(path, "w");
	if (!lab) {
		fprintf(stderr,
			"make-dataset: %s: cannot open for writing: %s\n", path,
			strerror(errno));
		rc = CLI_FAIL;
		goto out;
	}
	fputs("file\tclass\n", lab);

	/* The checksum (FNV-1a over each mask's, in shape order) catches a
	 * faster but different run. */
	uint64_t sum = DS_FNV_BASIS, *hash = calloc(count ? count : 1, sizeof *hash);
	struct ds_job *jb = calloc(jobs, sizeof *jb);
	pthread_t *th = calloc(jobs, sizeof *th);
	atomic_size_t done = 0;
	atomic_int failed = 0;
	double t0 = bench_now();
	if (!hash || !jb || !th) {
		fprintf(stderr, "make-dataset: out of memory\n");
		free(hash);
		free(jb);
		free(th);
		rc = CLI_FAIL;
		goto out;
	}
	size_t started = 0;
	for (size_t t = 0; t < jobs; t++) {
		jb[t] = (struct ds_job){src, nsrc, count, size, seed, jobs, t, outdir, hash,
					&done, &failed, t0};
		if (t && pthread_create(&th[t], NULL, ds_work, &jb[t]) != 0)
			break;
		started++;
	}
	if (started < jobs) /* the others stop at once */
		atomic_store(&failed, 1);
	ds_work(&jb[0]);
	for (size_t t = 1; t < started; t++)
		pthread_join(th[t], NULL);
	for (size_t k = 0; !atomic_load(&failed) && k < count; k++) {
		const struct ds_source *s = &src[k % nsrc];
		unsigned char le[8];
		for (int b = 0; b < 8; b++)
			le[b] = (unsigned char)(hash[k] >> (8 * b));
		sum = ds_fnv(sum, le, 8);
		fprintf(lab, "%s-%zu.png\t%s\n", s->stem, k, s->cls);
	}
	free(hash);
	free(jb);
	free(th);
	if (atomic_load(&failed)) {
		rc = CLI_FAIL;
		goto out;
	}
	fprintf(stderr,
		"make-dataset: %zu shapes from %zu sources in %.1f s, "
		"checksum %016llx\n",
		count, nsrc, bench_now() - t0, (unsigned long long)sum);
out:
	if (lab && fclose(lab) != 0 && rc == CLI_OK) {
		fprintf(stderr, "make-dataset: %s/labels.tsv: write failed\n",
			outdir);
		rc = CLI_FAIL;
	}
	ds_free_sources(src, nsrc);
	return rc;
}
