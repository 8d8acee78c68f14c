/* test-index.c: the store and the search of index/: golden BLOB bytes,
 * reading back what was written, refusing foreign, newer and damaged files
 * without touching them, rebuilds, the FLANN prefilter and its stamp,
 * readers beside a writer, a writer killed mid-transaction, and the
 * all-pairs matrix with its retrieval scores.  Randomised parts (noise,
 * batch sizes) print their seed and take it as argv[1]. */
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <sqlite3.h>
#include <stdint.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#include <xxhash.h>
#include <zlib.h>

#include "fixture.h"
#include "gsc-query.h"
#include "index-priv.h"
#include "gsc-shapegen.h"

/* ---- helpers ------------------------------------------------------------ */

static uint64_t rng_state;

static uint64_t
rng_next(void)
{
	/* splitmix64 */
	uint64_t z = (rng_state += 0x9e3779b97f4a7c15ull);
	z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
	z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
	return z ^ (z >> 31);
}

/* Uniform in [-1, 1). */
static double
rng_sym(void)
{
	return (double)(rng_next() >> 11) / 9007199254740992.0 * 2 - 1;
}

static char tmp_dir[2048];

/* tmp_dir/name into buf (4096 bytes). */
static char *
tpath(char *buf, const char *name)
{
	snprintf(buf, 4096, "%.2047s/%.1000s", tmp_dir, name);
	return buf;
}

static int
file_exists(const char *path)
{
	struct stat sb;
	return stat(path, &sb) == 0;
}

static int
sidecar_exists(const char *path, const char *suffix)
{
	char buf[4200];
	snprintf(buf, sizeof buf, "%s%s", path, suffix);
	return file_exists(buf);
}

/* The whole file, malloc'ed (NULL if it cannot be read); *len its size. */
static unsigned char *
file_read(const char *path, size_t *len)
{
	FILE *f = fopen(path, "rb");
	*len = 0;
	if (!f)
		return NULL;
	size_t cap = 4096;
	unsigned char *b = malloc(cap);
	require(b);
	size_t got;
	while ((got = fread(b + *len, 1, cap - *len, f)) > 0) {
		*len += got;
		if (*len == cap) {
			cap *= 2;
			b = realloc(b, cap);
			require(b);
		}
	}
	fclose(f);
	return b;
}

static void
file_write(const char *path, const void *b, size_t len)
{
	FILE *f = fopen(path, "wb");
	require(f);
	require(fwrite(b, 1, len, f) == len);
	require(fclose(f) == 0);
}

static void
tmp_remove(void)
{
	DIR *d = opendir(tmp_dir);
	struct dirent *e;
	char buf[4096];
	if (!d)
		return;
	while ((e = readdir(d)))
		if (strcmp(e->d_name, ".") && strcmp(e->d_name, ".."))
			unlink(tpath(buf, e->d_name));
	closedir(d);
	rmdir(tmp_dir);
}

static void
hex_of(const unsigned char *b, size_t n, char *out)
{
	for (size_t i = 0; i < n; i++)
		snprintf(out + 2 * i, 3, "%02x", b[i]);
}

static void
sql_run(const char *path, const char *sql)
{
	sqlite3 *db = NULL;
	char *m = NULL;
	require(sqlite3_open(path, &db) == SQLITE_OK);
	int src = sqlite3_exec(db, sql, NULL, NULL, &m);
	if (src != SQLITE_OK)
		fprintf(stderr, "sqlite3 %s: %s: %s\n", path, sql, m);
	sqlite3_free(m);
	require(src == SQLITE_OK);
	require(sqlite3_close(db) == SQLITE_OK);
}

static struct gsc_index *
open_ok(const char *path, unsigned flags, const struct gsc_desc_opts *p)
{
	struct gsc_index *ix = NULL;
	struct gsc_err e;
	int rc = gsc_index_open(path, flags, p, &ix, &e);
	if (rc) {
		fprintf(stderr, "open %s: %s (%s)\n", path, gsc_strerror(rc), e.msg);
		exit(1);
	}
	return ix;
}

static struct gsc_desc *
desc_copy(const struct gsc_desc *d)
{
	struct gsc_desc *c = malloc(sizeof *c);
	require(c);
	*c = *d;
	/* The copy's rows may change: the matcher computes its spectrum. */
	c->spec = NULL;
	c->nspec = 0;
	c->v = malloc(d->n * d->dim * sizeof *c->v);
	c->s = malloc(d->n * sizeof *c->s);
	c->p = malloc(d->n * sizeof *c->p);
	require(c->v && c->s && c->p);
	memcpy(c->v, d->v, d->n * d->dim * sizeof *c->v);
	memcpy(c->s, d->s, d->n * sizeof *c->s);
	memcpy(c->p, d->p, d->n * sizeof *c->p);
	return c;
}

/* A decoded descriptor against the one encoded: floats bit for bit, the
 * points as the binary32 they were stored as. */
static int
desc_same(const struct gsc_desc *got, const struct gsc_desc *want)
{
	if (got->kind != want->kind || got->form != want->form ||
	    got->metric != want->metric || got->n != want->n ||
	    got->dim != want->dim || got->perimeter != want->perimeter)
		return 0;
	if (memcmp(got->v, want->v, want->n * want->dim * sizeof *want->v) ||
	    memcmp(got->s, want->s, want->n * sizeof *want->s))
		return 0;
	for (size_t i = 0; i < want->n; i++)
		if (got->p[i].x != (double)(float)want->p[i].x ||
		    got->p[i].y != (double)(float)want->p[i].y)
			return 0;
	return 1;
}

/* d as a store gives it back (the compact layout rounds the part before
 * the shape contexts to 16 bits); d is freed. */
static struct gsc_desc *
desc_stored(struct gsc_desc *d)
{
	unsigned char *b = NULL;
	size_t len = 0;
	struct gsc_desc *back = NULL;
	struct gsc_err e;
	require(blob_desc_pack(d, &b, &len) == 0);
	require(blob_desc_decode(b, len, &back, &e) == 0);
	free(b);
	gsc_desc_free(d);
	return back;
}

/* The bytes a store writes for d. */
static size_t
desc_stored_bytes(const struct gsc_desc *d)
{
	unsigned char *b = NULL;
	size_t len = 0;
	require(blob_desc_pack(d, &b, &len) == 0);
	free(b);
	return len;
}

/* The generated collection: every shape of the generator in three
 * placements, rendered, traced and described with the defaults. */
struct shp {
	char name[64], label[32];
	uint8_t hash[16];
	struct gsc_contour *c;
	struct gsc_desc *d;
};
#define MAX_SHAPES 64
static struct shp shapes[MAX_SHAPES];
static size_t n_shapes;
static struct gsc_desc_opts defaults;

static void
set_hash(uint8_t h[16], size_t i, unsigned salt)
{
	for (size_t k = 0; k < 16; k++)
		h[k] = (uint8_t)(i * 31 + k * 7 + salt);
}

static void
shapes_make(void)
{
	static const double rot[3] = {0, 40, 110}, scale[3] = {1.0, 0.8, 1.2};
	const char *const *names = gsc_shapegen_names();
	for (size_t k = 0; names[k]; k++)
		for (size_t v = 0; v < 3; v++) {
			require(n_shapes < MAX_SHAPES);
			struct shp *s = &shapes[n_shapes];
			snprintf(s->name, sizeof s->name, "%s-%zu", names[k], v);
			snprintf(s->label, sizeof s->label, "%s", names[k]);
			set_hash(s->hash, n_shapes, 0);
			s->c = fixture_shape(names[k], rot[v], scale[v], 255.5, 255.5, 0, NULL);
			s->d = desc_stored(fixture_desc(s->c, &defaults));
			n_shapes++;
		}
}

static int
put_shape(struct gsc_index *ix, const struct shp *s, const char *label)
{
	char path[128];
	snprintf(path, sizeof path, "gen/%.63s.png", s->name);
	return gsc_index_put(ix, s->name, path, label, s->hash, s->c, s->d);
}

static int64_t
id_of(struct gsc_index *ix, const char *name)
{
	struct gsc_index_shape *s = NULL;
	if (gsc_index_get(ix, name, 0, &s))
		return -1;
	int64_t id = s->id;
	gsc_index_shape_free(s);
	return id;
}

static size_t
shape_count(struct gsc_index *ix)
{
	struct gsc_index_info in;
	require(gsc_index_info(ix, &in) == 0);
	return in.shapes;
}

/* ---- ingest: folders into the store (gsc_ingest_plan, gsc_index_ingest) - */

/* A P5 image of the polygon of shape name, rotated by rot degrees. */
static void
pgm_write(const char *path, const char *name, double rot)
{
	struct gsc_shapegen_opts so;
	struct gsc_contour *pg = NULL;
	struct gsc_mask *m = NULL;
	struct gsc_err e;
	gsc_shapegen_opts_init(&so);
	so.rotation = rot;
	require(gsc_shapegen_polygon(name, &so, &pg, &e) == 0);
	require(gsc_shapegen_render(pg, 256, 256, &m, &e) == 0);
	FILE *f = fopen(path, "wb");
	require(f);
	fprintf(f, "P5\n%zu %zu\n255\n", m->w, m->h);
	for (size_t i = 0; i < m->w * m->h; i++)
		fputc(m->px[i] ? 0 : 255, f);
	require(fclose(f) == 0);
	gsc_mask_free(m);
	gsc_contour_free(pg);
}

struct ingest_seen {
	size_t warnings, calls;
	char last[1024];
	size_t stop_at; /* progress returns 1 once done >= stop_at (0: never) */
};

static void
ingest_warned(const char *msg, void *ctx)
{
	struct ingest_seen *s = ctx;
	s->warnings++;
	snprintf(s->last, sizeof s->last, "%s", msg);
}

static int
ingest_progress(size_t done, size_t total, void *ctx)
{
	struct ingest_seen *s = ctx;
	s->calls++;
	require(done <= total);
	return s->stop_at && done >= s->stop_at;
}

static void
test_ingest(void)
{
	char dir[4096], sub[4096], buf[4096], db[4096], lab[4096];
	snprintf(dir, sizeof dir, "%.1800s/ingest", tmp_dir);
	snprintf(sub, sizeof sub, "%.1800s/sub", dir);
	require(mkdir(dir, 0700) == 0 && mkdir(sub, 0700) == 0);
	const char *const *names = gsc_shapegen_names();
	size_t nfiles = 0;
	/* 70 images: more than one batch of 64, so that a stop lands between
	 * batches; some under sub/, named sub/NAME. */
	for (size_t k = 0; names[k] && nfiles < 70; k++)
		for (int v = 0; v < 5 && nfiles < 70; v++, nfiles++) {
			snprintf(buf, sizeof buf, "%.1800s/%.60s-%d.pgm", v < 3 ? dir : sub, names[k], v);
			pgm_write(buf, names[k], 0.4 * v);
		}
	snprintf(buf, sizeof buf, "%.1800s/notes.txt", dir);
	file_write(buf, "not an image\n", 13);
	snprintf(buf, sizeof buf, "%.1800s/broken.png", dir);
	file_write(buf, "\x89PNG\r\n\x1a\n", 8);
	snprintf(buf, sizeof buf, "%.1800s/loop", sub);
	require(symlink(dir, buf) == 0);
	snprintf(lab, sizeof lab, "%.1800s/labels.tsv", tmp_dir);
	/* Labels: a base name, a path under the folder, and a file named
	 * twice (the first line wins). */
	char lt[512];
	snprintf(lt, sizeof lt, "file\tclass\n%s-0.pgm\tfirst\n%s-0.pgm\tsecond\nsub/%.60s-3.pgm\tdeep\n",
		 names[0], names[0], names[0]);
	file_write(lab, lt, strlen(lt));

	struct ingest_seen seen = {0};
	struct gsc_ingest_opts io = {.labels = lab, .jobs = 2, .warn = ingest_warned,
				     .progress = ingest_progress, .ctx = &seen};
	gsc_load_opts_init(&io.load);
	struct gsc_ingest *in = NULL;
	struct gsc_err e;
	char *paths[1] = {dir};
	require(gsc_ingest_plan(paths, 1, &io, &in, &e) == 0);
	/* 70 images and broken.png; notes.txt ignored; the loop skipped. */
	assert_eq(gsc_ingest_count(in), nfiles + 1);
	assert_eq(gsc_ingest_skipped(in), 1);
	assert_eq(seen.warnings, 1);
	check(strstr(seen.last, "loop: a symbolic link back to a folder above it (skipped)") != NULL);

	/* A stop after the first batch keeps it; the rerun resumes. */
	tpath(db, "ingest.db");
	struct gsc_index *ix = open_ok(db, GSC_INDEX_CREATE, NULL);
	struct gsc_ingest_stats st;
	seen.stop_at = 1;
	assert_eq(gsc_index_ingest(ix, in, &st), GSC_EINTR);
	/* broken.png sorts among the first batch: 63 stored, 1 failed. */
	size_t first = st.added;
	assert_eq(st.added + st.failed, 64);
	assert_eq(st.failed, 1);
	char want[64];
	snprintf(want, sizeof want, "interrupted: %zu shapes stored", first);
	check(strstr(gsc_index_errmsg(ix), want) != NULL);
	assert_eq(shape_count(ix), first);
	seen.stop_at = 0;
	seen.warnings = 0;
	require(gsc_index_ingest(ix, in, &st) == 0);
	assert_eq(st.same, first);
	assert_eq(st.added, nfiles - first);
	assert_eq(st.failed, 1); /* broken.png again */
	assert_eq(seen.warnings, 1);
	check(strstr(seen.last, "broken.png") != NULL);
	assert_eq(shape_count(ix), nfiles);
	/* Names, paths and labels. */
	struct gsc_index_shape *sh = NULL;
	snprintf(buf, sizeof buf, "%.60s-0.pgm", names[0]);
	require(gsc_index_get(ix, buf, GSC_GET_DESC, &sh) == 0);
	check(sh->label && !strcmp(sh->label, "first"));
	check(sh->desc && sh->desc->n > 0);
	gsc_index_shape_free(sh);
	snprintf(buf, sizeof buf, "sub/%.60s-3.pgm", names[0]);
	require(gsc_index_get(ix, buf, 0, &sh) == 0);
	check(sh->label && !strcmp(sh->label, "deep"));
	gsc_index_shape_free(sh);
	/* The rows equal what gsc_index_put stores for the same file: the
	 * workers' encoding is the store's. */
	snprintf(buf, sizeof buf, "%.1800s/%.60s-1.pgm", dir, names[1]);
	struct gsc_contour *c = NULL;
	struct gsc_desc *d = NULL, *back = NULL;
	struct gsc_desc_opts p;
	gsc_index_params(ix, &p);
	require(gsc_contour_load(buf, NULL, &c, &e) == 0);
	require(gsc_desc_compute(c, &p, &d, &e) == 0);
	d = desc_stored(d);
	snprintf(buf, sizeof buf, "%.60s-1.pgm", names[1]);
	require(gsc_index_get(ix, buf, GSC_GET_DESC, &sh) == 0);
	back = sh->desc;
	check(back->n == d->n && back->dim == d->dim &&
	       !memcmp(back->v, d->v, d->n * d->dim * sizeof *d->v));
	gsc_index_shape_free(sh);
	gsc_contour_free(c);
	gsc_desc_free(d);
	gsc_ingest_free(in);

	/* An unchanged folder: nothing computed; a changed file: rewritten. */
	snprintf(buf, sizeof buf, "%.1800s/%.60s-2.pgm", dir, names[2]);
	pgm_write(buf, names[2], 1.3);
	require(gsc_ingest_plan(paths, 1, &io, &in, &e) == 0);
	require(gsc_index_ingest(ix, in, &st) == 0);
	assert_eq(st.changed, 1);
	assert_eq(st.added, 0);
	assert_eq(st.same, nfiles - 1);
	gsc_ingest_free(in);
	gsc_index_close(ix);

	/* Two different files of one name are refused before any store is
	 * touched; the same file given twice is one. */
	char top[4096], other[4096];
	snprintf(top, sizeof top, "%.1800s/%.60s-0.pgm", dir, names[1]);
	snprintf(other, sizeof other, "%.1800s/%.60s-0.pgm", tmp_dir, names[1]);
	pgm_write(other, names[1], 5);
	char *dup[2] = {top, other};
	assert_eq(gsc_ingest_plan(dup, 2, &io, &in, &e), GSC_EINVAL);
	check(strstr(e.msg, "two inputs are both named") && strstr(e.msg, other));
	check(in == NULL);
	dup[1] = top;
	require(gsc_ingest_plan(dup, 2, &io, &in, &e) == 0);
	assert_eq(gsc_ingest_count(in), 1);
	gsc_ingest_free(in);
	unlink(other);
	/* A bad labels file names its line. */
	file_write(lab, "file\tclass\nno tab here\n", 23);
	assert_eq(gsc_ingest_plan(paths, 1, &io, &in, &e), GSC_EFORMAT);
	check(strstr(e.msg, "labels.tsv:2: expected file<TAB>class") != NULL);
	char cmd[4200];
	snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
	require(system(cmd) == 0);
	unlink(lab);
}

/* ---- 1. BLOB layouts ---------------------------------------------------- */

/* Decodes from an exactly sized heap copy, so that valgrind sees any read
 * past the end. */
static int
dec_desc(const unsigned char *b, size_t len, struct gsc_desc **out)
{
	struct gsc_err e = {{0}};
	unsigned char *c = malloc(len ? len : 1);
	require(c);
	memcpy(c, b, len);
	int rc = blob_desc_decode(c, len, out, &e);
	free(c);
	if (rc)
		check(e.msg[0] != 0);
	return rc;
}

static int
dec_contour(const unsigned char *b, size_t len, struct gsc_contour **out)
{
	struct gsc_err e = {{0}};
	unsigned char *c = malloc(len ? len : 1);
	require(c);
	memcpy(c, b, len);
	int rc = blob_contour_decode(c, len, out, &e);
	free(c);
	if (rc)
		check(e.msg[0] != 0);
	return rc;
}

static void
put_u32(unsigned char *p, uint32_t v)
{
	for (int i = 0; i < 4; i++)
		p[i] = (unsigned char)(v >> (8 * i));
}

/* Descriptor BLOB version 2 (blob.c): gsc+sc rows with both shape
 * contexts (120 floats) say their split; every other layout stays
 * version 1, byte for byte. */
/* The folder walk takes every image extension in any case, and nothing
 * else; the content is not looked at until ingest. */
static void
test_ingest_ext(void)
{
	static const char *const take[] = {
		"a.png", "b.GIF", "c.jpg", "d.JPEG", "e.Jpg", "f.tif", "g.TIFF",
		"h.bmp", "i.WebP", "j.pgm", "k.PBM", "l.ppm", "m.pnm",
	};
	static const char *const skip[] = {
		"n.txt", "o.jpgx", "p.webp.txt", "q.tiffany", ".jpg", "rbmp",
	};
	char dir[4096], buf[4200];
	snprintf(dir, sizeof dir, "%.1800s/exts", tmp_dir);
	require(mkdir(dir, 0700) == 0);
	for (size_t i = 0; i < sizeof take / sizeof take[0]; i++) {
		snprintf(buf, sizeof buf, "%s/%s", dir, take[i]);
		file_write(buf, "x", 1);
	}
	for (size_t i = 0; i < sizeof skip / sizeof skip[0]; i++) {
		snprintf(buf, sizeof buf, "%s/%s", dir, skip[i]);
		file_write(buf, "x", 1);
	}
	struct ingest_seen seen = {0};
	struct gsc_ingest_opts io = {.jobs = 1, .warn = ingest_warned, .ctx = &seen};
	gsc_load_opts_init(&io.load);
	struct gsc_ingest *in = NULL;
	struct gsc_err e;
	char *paths[1] = {dir};
	require(gsc_ingest_plan(paths, 1, &io, &in, &e) == 0);
	assert_eq(gsc_ingest_count(in), sizeof take / sizeof take[0]);
	assert_eq(gsc_ingest_skipped(in), 0);
	assert_eq(seen.warnings, 0);
	gsc_ingest_free(in);
	for (size_t i = 0; i < sizeof take / sizeof take[0]; i++) {
		snprintf(buf, sizeof buf, "%s/%s", dir, take[i]);
		unlink(buf);
	}
	for (size_t i = 0; i < sizeof skip / sizeof skip[0]; i++) {
		snprintf(buf, sizeof buf, "%s/%s", dir, skip[i]);
		unlink(buf);
	}
	check(rmdir(dir) == 0);
}

static void
test_blob_v2(void)
{
	enum { N = 2, DIM = 122 };
	struct gsc_point pts[N] = {{1, 2}, {3.5, -1}};
	float s[N] = {0, 0.5f}, v[N * DIM];
	for (size_t k = 0; k < N * DIM; k++)
		v[k] = (float)(k % 7) / 8;
	struct gsc_desc d = {.kind = GSC_DESC_GSCSC, .metric = GSC_METRIC_MIXED,
			     .form = GSC_FORM_TWOSIDED, .n = N, .dim = DIM, .split = 2,
			     .v = v, .s = s, .p = pts, .perimeter = 10.5};
	size_t len = blob_desc_size(&d);
	assert_eq(len, 32 + 12 * N + 4 * N * DIM);
	unsigned char *b = malloc(len + 1), *c = malloc(len + 1);
	require(b && c);
	blob_desc_encode(&d, b);
	char hex[2 * 32 + 1];
	hex_of(b, 32, hex);
	/* magic, version 2, kind 3, form 1, n 2, dim 122, 10.5, split 2,
	 * reserved 0. */
	static const char want[] = "47534431" "0200" "03" "01" "02000000" "7a000000"
				   "0000000000002540" "02000000" "00000000";
	check(!strcmp(hex, want));
	if (strcmp(hex, want))
		fprintf(stderr, "  v2 header %s\n  expected  %s\n", hex, want);
	struct gsc_desc *got = NULL;
	assert_eq(dec_desc(b, len, &got), 0);
	require(got);
	check(desc_same(got, &d));
	assert_eq(got->split, 2);
	gsc_desc_free(got);
	/* Damaged version 2 fields. */
	struct {
		const char *what;
		size_t off;
		uint32_t u32;
		int byte;
	} dmg[] = {
		{"split = dim", 24, DIM, -1},
		{"split past dim", 24, DIM + 5, -1},
		{"split of version 1 (dim - 60)", 24, DIM - 60, -1},
		{"reserved not 0", 28, 1, -1},
		{"kind gsc", 6, 0, 0},
		{"version 1 with the v2 length", 4, 0, 1},
	};
	for (size_t i = 0; i < sizeof dmg / sizeof dmg[0]; i++) {
		memcpy(c, b, len);
		if (dmg[i].byte >= 0)
			c[dmg[i].off] = (unsigned char)dmg[i].byte;
		else
			put_u32(c + dmg[i].off, dmg[i].u32);
		got = NULL;
		int rc = dec_desc(c, len, &got);
		if (rc != GSC_EFORMAT)
			fprintf(stderr, "  v2 damage '%s' not refused\n", dmg[i].what);
		assert_eq(rc, GSC_EFORMAT);
		check(got == NULL);
	}
	/* Truncated anywhere. */
	for (size_t l = 0; l < len; l += 37) {
		got = NULL;
		assert_eq(dec_desc(b, l, &got), GSC_EFORMAT);
	}
	/* One shape context: version 1. */
	d.dim = 62;
	d.split = 2;
	unsigned char b1[24 + 12 * N + 4 * N * 62];
	assert_eq(blob_desc_size(&d), sizeof b1);
	blob_desc_encode(&d, b1);
	assert_eq(b1[4], 1);
	free(b);
	free(c);
}

/* ---- compact layouts: descriptor version 3, contour version 2 ----------- */

static void
put_f32(unsigned char *p, float f)
{
	uint32_t v;
	memcpy(&v, &f, 4);
	put_u32(p, v);
}

static void
test_blob_compact(void)
{
	/* The default descriptor of a traced shape: version 3; its histograms
	 * bit for bit, the first part within half a step; stored again, the
	 * same bytes. */
	struct gsc_contour *c = fixture_shape("heart", 20, 1.0, 255.5, 255.5, 0.5, NULL);
	struct gsc_desc *d = fixture_desc(c, &defaults);
	unsigned char *b = NULL, *b2 = NULL;
	size_t len = 0, len2 = 0;
	require(blob_desc_pack(d, &b, &len) == 0);
	assert_eq(b[4] | b[5] << 8, 3);
	check(len < blob_desc_size(d) / 4);
	struct gsc_desc *back = NULL;
	require(dec_desc(b, len, &back) == 0);
	float step;
	memcpy(&step, b + 32, 4);
	int ex;
	check(frexpf(step, &ex) == 0.5f);
	size_t sc0 = d->split, worst_sc = 0;
	float worst = 0;
	for (size_t i = 0; i < d->n; i++)
		for (size_t j = 0; j < d->dim; j++) {
			float a = d->v[i * d->dim + j], g = back->v[i * d->dim + j];
			if (j < sc0)
				worst = fmaxf(worst, fabsf(a - g));
			else
				worst_sc += a != g;
		}
	assert_eq(worst_sc, 0);
	check(worst <= step / 2);
	check(desc_same(back, back)); /* fields consistent */
	assert_eq(back->n, d->n);
	assert_eq(back->thick, d->thick);
	assert_eq(d->thick, 2); /* the default has the thickness channels */
	check(!memcmp(back->s, d->s, d->n * sizeof *d->s));
	require(blob_desc_pack(back, &b2, &len2) == 0);
	check(len2 == len && !memcmp(b, b2, len));
	free(b2);

	/* Damage inside the packed rows, a truncation and a step that is no
	 * power of two are refused. */
	struct gsc_desc *got = NULL;
	unsigned char *bad = malloc(len);
	require(bad);
	memcpy(bad, b, len);
	/* A byte in the middle of the deflate stream (the last ones may be
	 * padding bits that nothing reads) and one of its checksum. */
	uint32_t packed = (uint32_t)b[36] | (uint32_t)b[37] << 8 | (uint32_t)b[38] << 16 |
			  (uint32_t)b[39] << 24;
	bad[len - packed / 2] ^= 0x5a;
	assert_eq(dec_desc(bad, len, &got), GSC_EFORMAT);
	check(got == NULL);
	memcpy(bad, b, len);
	bad[len - 2] ^= 0x01;
	assert_eq(dec_desc(bad, len, &got), GSC_EFORMAT);
	check(got == NULL);
	assert_eq(dec_desc(b, len - 1, &got), GSC_EFORMAT);
	memcpy(bad, b, len);
	put_f32(bad + 32, 0.3f);
	assert_eq(dec_desc(bad, len, &got), GSC_EFORMAT);
	memcpy(bad, b, len);
	put_u32(bad + 28, 5); /* an unknown flag */
	assert_eq(dec_desc(bad, len, &got), GSC_EFORMAT);
	free(bad);
	free(b);
	gsc_desc_free(back);

	/* A histogram that is not a count over points: the float layout. */
	d->v[d->split + 7] = 0.123f;
	require(blob_desc_pack(d, &b, &len) == 0);
	assert_eq(b[4] | b[5] << 8, 2);
	assert_eq(len, blob_desc_size(d));
	/* Its flags say the thickness channels; an unknown flag is refused. */
	assert_eq(b[28], 1);
	require(dec_desc(b, len, &back) == 0);
	assert_eq(back->thick, 2);
	check(!memcmp(back->v, d->v, d->n * d->dim * sizeof *d->v));
	gsc_desc_free(back);
	b[28] = 2;
	assert_eq(dec_desc(b, len, &back), GSC_EFORMAT);
	free(b);
	gsc_desc_free(d);

	/* gsc alone has no histograms: version 1, as before. */
	struct gsc_desc_opts og = defaults;
	og.kind = GSC_DESC_GSC;
	d = fixture_desc(c, &og);
	require(blob_desc_pack(d, &b, &len) == 0);
	assert_eq(b[4] | b[5] << 8, 1);
	assert_eq(len, blob_desc_size(d));
	free(b);
	gsc_desc_free(d);

	/* sc alone (chi-squared, plain histograms): version 3, exact. */
	struct gsc_desc_opts os = defaults;
	os.kind = GSC_DESC_SC;
	d = fixture_desc(c, &os);
	require(blob_desc_pack(d, &b, &len) == 0);
	assert_eq(b[4] | b[5] << 8, 3);
	require(dec_desc(b, len, &back) == 0);
	check(!memcmp(back->v, d->v, d->n * d->dim * sizeof *d->v));
	free(b);
	gsc_desc_free(back);
	gsc_desc_free(d);

	/* The layout by hand: sc, n = 16, dim = 60, every point's histogram
	 * 3 points in bin 0 and 1 in bin 59. */
	{
		enum { N = 16 };
		unsigned char raw[N * 61];
		memset(raw, 0, sizeof raw);
		for (int i = 0; i < N; i++) {
			raw[61 * i] = 4;
			raw[61 * i + 1] = 3;
			raw[61 * i + 60] = 1;
		}
		uLongf pk = compressBound(sizeof raw);
		unsigned char hb[40 + 12 * N + 1024];
		require(pk <= 1024);
		require(compress2(hb + 40 + 12 * N, &pk, raw, sizeof raw, 6) == Z_OK);
		memcpy(hb, "GSD1", 4);
		hb[4] = 3;
		hb[5] = 0;
		hb[6] = GSC_DESC_SC;
		hb[7] = 0;
		put_u32(hb + 8, N);
		put_u32(hb + 12, 60);
		double per = 64;
		memcpy(hb + 16, &per, 8);
		put_u32(hb + 24, 0);
		put_u32(hb + 28, 0);
		put_f32(hb + 32, 1);
		put_u32(hb + 36, (uint32_t)pk);
		for (int i = 0; i < N; i++) {
			double a = 2 * M_PI * i / N;
			put_f32(hb + 40 + 8 * i, (float)(10 * cos(a)));
			put_f32(hb + 44 + 8 * i, (float)(10 * sin(a)));
			put_f32(hb + 40 + 8 * N + 4 * i, (float)i / N);
		}
		size_t hl = 40 + 12 * N + pk;
		struct gsc_desc *h = NULL;
		assert_eq(dec_desc(hb, hl, &h), 0);
		if (h) {
			assert_eq(h->kind, GSC_DESC_SC);
			assert_eq(h->n, N);
			check(h->v[0] == 0.75f && h->v[59] == 0.25f && h->v[1] == 0);
			check(h->v[60 * 7] == 0.75f);
			gsc_desc_free(h);
		}
		/* Counts that disagree with their sum are damage. */
		raw[61 * 5] = 5;
		pk = compressBound(sizeof raw);
		require(compress2(hb + 40 + 12 * N, &pk, raw, sizeof raw, 6) == Z_OK);
		put_u32(hb + 36, (uint32_t)pk);
		assert_eq(dec_desc(hb, 40 + 12 * N + pk, &h), GSC_EFORMAT);
	}

	/* Contour version 2: a traced boundary (unit steps) exactly; one with
	 * a longer step stays version 1. */
	unsigned char *cb = NULL;
	size_t cl = 0;
	require(blob_contour_pack(c, &cb, &cl) == 0);
	assert_eq(cb[4] | cb[5] << 8, 2);
	check(cl < blob_contour_size(c) / 4);
	struct gsc_contour *gc = NULL;
	require(dec_contour(cb, cl, &gc) == 0);
	assert_eq(gc->n, c->n);
	size_t diff = 0;
	for (size_t i = 0; i < c->n; i++)
		diff += gc->p[i].x != c->p[i].x || gc->p[i].y != c->p[i].y;
	assert_eq(diff, 0);
	gsc_contour_free(gc);
	/* A step byte out of range (9) is damage. */
	{
		unsigned char st[3] = {4, 9, 1};
		uLongf pk = compressBound(3);
		unsigned char hb[24 + 64];
		require(compress2(hb + 24, &pk, st, 3, 6) == Z_OK);
		memcpy(hb, "GSC1", 4);
		hb[4] = 2;
		hb[5] = hb[6] = hb[7] = 0;
		put_u32(hb + 8, 4);
		put_f32(hb + 12, 5);
		put_f32(hb + 16, 5);
		put_u32(hb + 20, (uint32_t)pk);
		assert_eq(dec_contour(hb, 24 + pk, &gc), GSC_EFORMAT);
		st[1] = 8;
		pk = compressBound(3);
		require(compress2(hb + 24, &pk, st, 3, 6) == Z_OK);
		put_u32(hb + 20, (uint32_t)pk);
		assert_eq(dec_contour(hb, 24 + pk, &gc), 0);
		if (gc) {
			/* Step 3 (dx + 1) + (dy + 1): 4 stays, 8 is (+1, +1),
			 * 1 is (-1, 0). */
			check(gc->p[1].x == 5 && gc->p[1].y == 5);
			check(gc->p[2].x == 6 && gc->p[2].y == 6);
			check(gc->p[3].x == 5 && gc->p[3].y == 6);
			gsc_contour_free(gc);
		}
	}
	/* A count the stream cannot hold is refused before the points are
	 * allocated (a damaged 107-byte BLOB had asked for a gigabyte); the
	 * longest run deflate can pack still decodes. */
	{
		size_t ns = 200000;
		unsigned char *st = malloc(ns), hb[24 + 1024];
		require(st);
		memset(st, 7, ns); /* (+1, 0) steps: 3 (dx + 1) + (dy + 1) */
		uLongf pk = sizeof hb - 24;
		require(compress2(hb + 24, &pk, st, ns, 9) == Z_OK);
		free(st);
		memcpy(hb, "GSC1", 4);
		hb[4] = 2;
		hb[5] = hb[6] = hb[7] = 0;
		put_u32(hb + 8, (uint32_t)ns + 1);
		put_f32(hb + 12, 0);
		put_f32(hb + 16, 0);
		put_u32(hb + 20, (uint32_t)pk);
		struct gsc_err e;
		struct gsc_contour *lc = NULL;
		assert_eq(blob_contour_decode(hb, 24 + pk, &lc, &e), 0);
		if (lc) {
			assert_eq(lc->n, ns + 1);
			check(lc->p[ns].x == (double)ns && lc->p[ns].y == 0);
			gsc_contour_free(lc);
		}
		put_u32(hb + 8, 1u << 26);
		lc = NULL;
		assert_eq(blob_contour_decode(hb, 24 + pk, &lc, &e), GSC_EFORMAT);
		check(strstr(e.msg, "bad fields") != NULL);
		check(lc == NULL);
	}
	free(cb);
	c->p[3].x += 2;
	require(blob_contour_pack(c, &cb, &cl) == 0);
	assert_eq(cb[4] | cb[5] << 8, 1);
	free(cb);
	gsc_contour_free(c);
}

static void
test_blobs(void)
{
	/* Descriptor: n = 2, dim = 2, two-sided gsc, perimeter 10.5. */
	struct gsc_point pts[2] = {{1, 2}, {3.5, -1}};
	float s[2] = {0, 0.5f};
	float v[4] = {1, -2, 0.25f, 0.1f};
	struct gsc_desc d = {.kind = GSC_DESC_GSC, .metric = GSC_METRIC_L2,
			     .form = GSC_FORM_TWOSIDED, .n = 2, .dim = 2,
			     .v = v, .s = s, .p = pts, .perimeter = 10.5};
	/* By hand from the table in blob.c: magic, version 1 (u16), kind 0,
	 * form 1, n 2 (u32), dim 2 (u32), 10.5 = 0x4025000000000000 (f64),
	 * points 1, 2, 3.5 = 0x40600000, -1 = 0xbf800000, s 0, 0.5 =
	 * 0x3f000000, v 1, -2 = 0xc0000000, 0.25 = 0x3e800000, 0.1f =
	 * 0x3dcccccd; all little-endian. */
	static const char want_desc[] =
		"47534431" "0100" "00" "01" "02000000" "02000000"
		"0000000000002540"
		"0000803f" "00000040" "00006040" "000080bf"
		"00000000" "0000003f"
		"0000803f" "000000c0" "0000803e" "cdcccc3d";
	size_t len = blob_desc_size(&d);
	assert_eq(len, 64);
	unsigned char b[64], bad[64];
	char hex[2 * 64 + 1];
	memset(b, 0xee, sizeof b);
	blob_desc_encode(&d, b);
	hex_of(b, len, hex);
	check(!strcmp(hex, want_desc));
	if (strcmp(hex, want_desc))
		fprintf(stderr, "  descriptor BLOB %s\n  expected        %s\n", hex, want_desc);

	struct gsc_desc *got = NULL;
	assert_eq(dec_desc(b, len, &got), 0);
	require(got);
	check(desc_same(got, &d));
	assert_eq(got->p[1].x, 3.5);
	assert_eq(got->p[1].y, -1);
	check(got->v[3] == 0.1f && got->perimeter == 10.5);
	gsc_desc_free(got);

	/* Damage, one field at a time; *out stays NULL. */
	struct {
		const char *what;
		size_t off;
		int byte; /* -1: the u32 below at off */
		uint32_t u32;
		size_t len;
	} dmg[] = {
		{"magic", 0, 'X', 0, 64},
		{"version 2", 4, 2, 0, 64},
		{"version 0", 4, 0, 0, 64},
		{"kind 3", 6, 3, 0, 64},
		{"form 2", 7, 2, 0, 64},
		{"truncated by one", 0, -2, 0, 63},
		{"one byte extra", 0, -2, 0, 65},
		{"header only", 0, -2, 0, 24},
		{"shorter than the header", 0, -2, 0, 23},
		{"empty", 0, -2, 0, 0},
		{"n = 0", 8, -1, 0, 64},
		{"n = 3", 8, -1, 3, 64},
		{"huge n", 8, -1, 0xffffffffu, 64},
		{"n = 2^24 + 1", 8, -1, (1u << 24) + 1, 64},
		{"n = 2^24 (in range, length wrong)", 8, -1, 1u << 24, 64},
		{"dim = 0", 12, -1, 0, 64},
		{"huge dim", 12, -1, 0xffffffffu, 64},
	};
	for (size_t i = 0; i < sizeof dmg / sizeof dmg[0]; i++) {
		unsigned char big[65];
		memcpy(big, b, 64);
		big[64] = 0;
		if (dmg[i].byte >= 0)
			big[dmg[i].off] = (unsigned char)dmg[i].byte;
		else if (dmg[i].byte == -1)
			put_u32(big + dmg[i].off, dmg[i].u32);
		got = (struct gsc_desc *)&d; /* must be reset to NULL */
		int rc = dec_desc(big, dmg[i].len, &got);
		if (rc != GSC_EFORMAT)
			fprintf(stderr, "  descriptor BLOB damage '%s' not refused\n",
				dmg[i].what);
		assert_eq(rc, GSC_EFORMAT);
		check(got == NULL);
		if (!rc)
			gsc_desc_free(got);
	}
	/* The largest n with dim 4096 whose size would be 2^38 bytes: the
	 * length check must not overflow into a match with 64. */
	memcpy(bad, b, 64);
	put_u32(bad + 8, 1u << 24);
	put_u32(bad + 12, 4096);
	assert_eq(dec_desc(bad, 64, &got), GSC_EFORMAT);

	/* Contour: (0, 0), (10, 0.1), (-7.5, 2). */
	struct gsc_contour *c = gsc_contour_new(3);
	require(c);
	c->p[0] = (struct gsc_point){0, 0};
	c->p[1] = (struct gsc_point){10, 0.1};
	c->p[2] = (struct gsc_point){-7.5, 2};
	static const char want_contour[] =
		"47534331" "0100" "0000" "03000000"
		"00000000" "00000000"
		"00002041" "cdcccc3d"
		"0000f0c0" "00000040";
	unsigned char cb[36];
	assert_eq(blob_contour_size(c), 36);
	blob_contour_encode(c, cb);
	hex_of(cb, 36, hex);
	check(!strcmp(hex, want_contour));
	if (strcmp(hex, want_contour))
		fprintf(stderr, "  contour BLOB %s\n  expected     %s\n", hex, want_contour);
	struct gsc_contour *gc = NULL;
	assert_eq(dec_contour(cb, 36, &gc), 0);
	require(gc);
	assert_eq(gc->n, 3);
	check(gc->u == NULL);
	for (size_t i = 0; i < 3; i++) {
		check(gc->p[i].x == (double)(float)c->p[i].x);
		check(gc->p[i].y == (double)(float)c->p[i].y);
		assert_near(gc->p[i].y, c->p[i].y, 1e-6);
	}
	gsc_contour_free(gc);
	struct {
		const char *what;
		size_t off;
		int byte;
		uint32_t u32;
		size_t len;
	} cdmg[] = {
		{"magic", 3, '2', 0, 36},
		{"version 2", 4, 2, 0, 36},
		{"truncated by one", 0, -2, 0, 35},
		{"one byte extra", 0, -2, 0, 37},
		{"header only", 0, -2, 0, 12},
		{"shorter than the header", 0, -2, 0, 11},
		{"n = 0", 8, -1, 0, 36},
		{"n = 2", 8, -1, 2, 36},
		{"huge n", 8, -1, 0xffffffffu, 36},
		{"n = 2^29 + 3 (12 + 8n wraps to 36 in 32 bits)", 8, -1,
		 (1u << 29) + 3, 36},
	};
	for (size_t i = 0; i < sizeof cdmg / sizeof cdmg[0]; i++) {
		unsigned char big[37];
		memcpy(big, cb, 36);
		big[36] = 0;
		if (cdmg[i].byte >= 0)
			big[cdmg[i].off] = (unsigned char)cdmg[i].byte;
		else if (cdmg[i].byte == -1)
			put_u32(big + cdmg[i].off, cdmg[i].u32);
		gc = c;
		int rc = dec_contour(big, cdmg[i].len, &gc);
		if (rc != GSC_EFORMAT)
			fprintf(stderr, "  contour BLOB damage '%s' not refused\n",
				cdmg[i].what);
		assert_eq(rc, GSC_EFORMAT);
		check(gc == NULL);
		if (!rc)
			gsc_contour_free(gc);
	}
	/* n = 2 with a length that fits two points: still too few. */
	memcpy(bad, cb, 28);
	put_u32(bad + 8, 2);
	assert_eq(dec_contour(bad, 28, &gc), GSC_EFORMAT);
	gsc_contour_free(c);

	/* Pooled vectors: bare little-endian binary32 in schema 1, binary16
	 * in schema 2, finite only; either is read, by its length. */
	float fv[2] = {1, -0.5f}, fo[2];
	unsigned char fb[8];
	assert_eq(blob_pooled_bytes(1, 2), 8);
	assert_eq(blob_pooled_bytes(2, 2), 4);
	blob_pooled_encode(fv, 2, 1, fb);
	hex_of(fb, 8, hex);
	check(!strcmp(hex, "0000803f000000bf"));
	assert_eq(blob_pooled_decode(fb, 8, fo, 2), 0);
	check(fo[0] == 1 && fo[1] == -0.5f);
	assert_eq(blob_pooled_decode(fb, 7, fo, 2), GSC_EFORMAT);
	assert_eq(blob_pooled_decode(fb, 8, fo, 3), GSC_EFORMAT);
	put_u32(fb + 4, 0x7fc00000u); /* NaN */
	assert_eq(blob_pooled_decode(fb, 8, fo, 2), GSC_EFORMAT);
	put_u32(fb + 4, 0x7f800000u); /* +inf */
	assert_eq(blob_pooled_decode(fb, 8, fo, 2), GSC_EFORMAT);
	blob_pooled_encode(fv, 2, 2, fb);
	hex_of(fb, 4, hex);
	check(!strcmp(hex, "003c00b8"));
	assert_eq(blob_pooled_decode(fb, 4, fo, 2), 0);
	check(fo[0] == 1 && fo[1] == -0.5f);
	fb[3] = 0x7c; /* +inf */
	assert_eq(blob_pooled_decode(fb, 4, fo, 2), GSC_EFORMAT);
	fb[3] = 0xfe; /* NaN */
	assert_eq(blob_pooled_decode(fb, 4, fo, 2), GSC_EFORMAT);

	/* Every finite half is kept by a round trip, and every float
	 * rounds to the nearest half (ties to even; past 65504 saturated). */
	size_t finite = 0;
	for (unsigned h = 0; h < 65536; h++) {
		unsigned char b2[2] = {(unsigned char)h, (unsigned char)(h >> 8)}, back[2];
		float v;
		if (blob_pooled_decode(b2, 2, &v, 1))
			continue;
		finite++;
		blob_pooled_encode(&v, 1, 2, back);
		if (back[0] != b2[0] || back[1] != b2[1])
			fprintf(stderr, "  half 0x%04x not kept\n", h);
		check(back[0] == b2[0] && back[1] == b2[1]);
		check(blob_pooled_round(v) == v);
	}
	assert_eq(finite, 65536 - 2 * 1024);
	uint64_t st = rng_state; /* the run's seed */
	size_t bad_round = 0;
	for (int i = 0; i < 200000; i++) {
		st = st * 6364136223846793005ull + 1442695040888963407ull;
		uint32_t bits = (uint32_t)(st >> 32);
		float x;
		/* Exponents around the half's range, both signs. */
		bits = (bits & 0x807fffffu) | (uint32_t)(100 + (st >> 20) % 50) << 23;
		memcpy(&x, &bits, 4);
		float r = blob_pooled_round(x), want;
		if (fabsf(x) >= 65504.0f) {
			want = copysignf(65504.0f, x);
		} else {
			/* The two halves around x, by the bits of the floats:
			 * r must be the nearer, the even one at a tie. */
			want = r;
			float lo = r, hi = r;
			unsigned char rb[2];
			blob_pooled_encode(&r, 1, 2, rb);
			unsigned hr = rb[0] | rb[1] << 8;
			unsigned char nb[2] = {(unsigned char)(hr + 1), (unsigned char)((hr + 1) >> 8)};
			unsigned char pb[2] = {(unsigned char)(hr - 1), (unsigned char)((hr - 1) >> 8)};
			float up = r, down = r;
			if ((hr & 0x7fff) != 0x7bff)
				blob_pooled_decode(nb, 2, &up, 1);
			if ((hr & 0x7fff) != 0)
				blob_pooled_decode(pb, 2, &down, 1);
			lo = fminf(up, down);
			hi = fmaxf(up, down);
			double e = fabs((double)x - r);
			if (e > fabs((double)x - lo) || e > fabs((double)x - hi) ||
			    (e == fabs((double)x - lo) && lo != r && (hr & 1)) ||
			    (e == fabs((double)x - hi) && hi != r && (hr & 1)))
				want = NAN;
#ifdef __FLT16_MAX__
			__extension__ _Float16 hx = (_Float16)x;
			if (r != (float)hx)
				want = NAN;
#endif
		}
		if (!(r == want))
			bad_round++;
	}
	if (bad_round)
		fprintf(stderr, "  %zu floats not rounded to their nearest half\n", bad_round);
	assert_eq(bad_round, 0);
}

/* ---- 2. the store ------------------------------------------------------- */

struct walk {
	char last[64];
	size_t n, stop_at;
	int ordered;
};

static int
walk_cb(const struct gsc_index_shape *s, void *ctx)
{
	struct walk *w = ctx;
	if (w->n && strcmp(w->last, s->name) >= 0)
		w->ordered = 0;
	snprintf(w->last, sizeof w->last, "%s", s->name);
	if (!s->desc || s->contour)
		w->ordered = 0; /* asked for the descriptor only */
	w->n++;
	return w->n == w->stop_at ? 7 : 0;
}

static void
test_hash_file(void)
{
	char p[4096];
	uint8_t h[16], h2[16];
	char hex[33];
	struct gsc_err e;
	file_write(tpath(p, "empty.bin"), "", 0);
	assert_eq(gsc_index_hash_file(p, h, &e), 0);
	hex_of(h, 16, hex);
	/* XXH3-128 of no bytes, canonical (big-endian) form. */
	check(!strcmp(hex, "99aa06d3014798d86001c324468d497f"));
	file_write(tpath(p, "abc.bin"), "abc", 3);
	assert_eq(gsc_index_hash_file(p, h, &e), 0);
	XXH128_canonical_t can;
	XXH128_canonicalFromHash(&can, XXH3_128bits("abc", 3));
	check(!memcmp(h, can.digest, 16));
	file_write(tpath(p, "abd.bin"), "abd", 3);
	assert_eq(gsc_index_hash_file(p, h2, &e), 0);
	check(memcmp(h, h2, 16) != 0);
	assert_eq(gsc_index_hash_file(tpath(p, "no-such-file"), h, &e), GSC_EIO);
	check(strstr(e.msg, "no-such-file") != NULL);
}

static void
test_store(void)
{
	char path[4096];
	struct gsc_index_info in;
	tpath(path, "store.gsc");
	struct gsc_index *ix = open_ok(path, GSC_INDEX_CREATE, NULL);
	struct gsc_desc_opts p;
	gsc_index_params(ix, &p);
	check(gsc_desc_opts_diff(&p, &defaults, NULL, 0) == 0);
	require(gsc_index_info(ix, &in) == 0);
	assert_eq(in.shapes, 0);
	assert_eq(in.generation, 1);
	assert_eq(in.schema, 2);

	/* Eight traced shapes (two without a label) and one polygon with
	 * fractional coordinates, for the float rounding of the contour. */
	for (size_t i = 0; i < 8; i++)
		assert_eq(put_shape(ix, &shapes[i], i >= 6 ? NULL : shapes[i].label), 0);
	struct shp poly = {.name = "poly-heart", .label = "heart"};
	struct gsc_shapegen_opts so;
	struct gsc_err e;
	gsc_shapegen_opts_init(&so);
	so.n = 500;
	so.rotation = 0.3;
	require(gsc_shapegen_polygon("heart", &so, &poly.c, &e) == 0);
	poly.d = desc_stored(fixture_desc(poly.c, &defaults));
	set_hash(poly.hash, 99, 5);
	assert_eq(put_shape(ix, &poly, poly.label), 0);
	require(gsc_index_info(ix, &in) == 0);
	assert_eq(in.generation, 10);

	/* A descriptor that does not fit the store: other point count, other
	 * kind, and the ring form of the same bin count (same pooled length
	 * as the store's two-sided one). */
	struct gsc_desc_opts o64 = defaults, osc = defaults, oring = defaults;
	o64.n_points = 64;
	osc.kind = GSC_DESC_SC;
	oring.form = GSC_FORM_RING;
	/* The ring form with a bin count whose pooled descriptor has the
	 * store's length, so that only the form and dim tell them apart. */
	for (size_t b = 1; b <= 32; b++) {
		struct gsc_desc t = {.kind = GSC_DESC_GSC, .form = GSC_FORM_RING, .dim = b};
		if (gsc_desc_pool_dim(&t) == gsc_desc_pool_dim(shapes[0].d)) {
			oring.n_bins = b;
			break;
		}
	}
	struct gsc_desc *d64 = fixture_desc(shapes[0].c, &o64);
	struct gsc_desc *dsc = fixture_desc(shapes[0].c, &osc);
	struct gsc_desc *dring = fixture_desc(shapes[0].c, &oring);
	assert_eq(gsc_index_put(ix, "misfit", NULL, NULL, shapes[0].hash, shapes[0].c, d64),
		  GSC_EPARAM);
	assert_eq(gsc_index_put(ix, "misfit", NULL, NULL, shapes[0].hash, shapes[0].c, dsc),
		  GSC_EPARAM);
	assert_eq(gsc_index_put(ix, "misfit", NULL, NULL, shapes[0].hash, shapes[0].c, dring),
		  GSC_EPARAM);
	check(strstr(gsc_index_errmsg(ix), "misfit") != NULL);
	assert_eq(id_of(ix, "misfit"), -1);

	/* Transactions: a rolled-back put and a put left open at close leave
	 * nothing. */
	assert_eq(gsc_index_begin(ix), 0);
	assert_eq(gsc_index_put(ix, "rolled-back", NULL, NULL, shapes[8].hash,
				shapes[8].c, shapes[8].d), 0);
	assert_eq(gsc_index_rollback(ix), 0);
	assert_eq(id_of(ix, "rolled-back"), -1);
	assert_eq(gsc_index_begin(ix), 0);
	assert_eq(gsc_index_put(ix, "left-open", NULL, NULL, shapes[8].hash,
				shapes[8].c, shapes[8].d), 0);
	gsc_index_close(ix);

	ix = open_ok(path, 0, &defaults);
	assert_eq(id_of(ix, "left-open"), -1);
	require(gsc_index_info(ix, &in) == 0);
	assert_eq(in.shapes, 9);
	assert_eq(in.labelled, 7);
	assert_eq(in.classes, 3); /* ellipse, circle, heart */
	assert_eq(in.schema, 2);
	assert_eq(in.generation, 10);
	assert_eq(in.points, 100);
	assert_eq(in.dim, shapes[0].d->dim);
	assert_eq(in.pooled_dim, gsc_desc_pool_dim(shapes[0].d));
	int64_t dbytes = 0;
	for (size_t i = 0; i < 8; i++)
		dbytes += (int64_t)desc_stored_bytes(shapes[i].d);
	dbytes += (int64_t)desc_stored_bytes(poly.d);
	assert_eq(in.desc_bytes, dbytes);
	check(in.db_bytes > dbytes);
	assert_eq(in.prefilter_bytes, 0);
	char fmt[512];
	gsc_desc_opts_format(&defaults, fmt, sizeof fmt);
	check(!strcmp(in.params, fmt));

	/* Everything reads back: descriptors bit for bit, contours to float
	 * precision, names, paths, labels, hashes. */
	for (size_t i = 0; i < 9; i++) {
		const struct shp *s = i < 8 ? &shapes[i] : &poly;
		struct gsc_index_shape *g = NULL;
		int rc = gsc_index_get(ix, s->name, GSC_GET_CONTOUR | GSC_GET_DESC, &g);
		assert_eq(rc, 0);
		if (rc)
			continue;
		check(!strcmp(g->name, s->name));
		char want_path[128];
		snprintf(want_path, sizeof want_path, "gen/%s.png", s->name);
		check(!strcmp(g->path, want_path));
		if (i == 6 || i == 7)
			check(g->label == NULL);
		else
			check(g->label && !strcmp(g->label, s->label));
		check(!memcmp(g->hash, s->hash, 16));
		require(g->desc && g->contour);
		check(desc_same(g->desc, s->d));
		assert_eq(g->contour->n, s->c->n);
		double worst = 0;
		for (size_t k = 0; k < s->c->n && k < g->contour->n; k++) {
			double ex = fabs(g->contour->p[k].x - s->c->p[k].x) /
				    fmax(1, fabs(s->c->p[k].x));
			double ey = fabs(g->contour->p[k].y - s->c->p[k].y) /
				    fmax(1, fabs(s->c->p[k].y));
			worst = fmax(worst, fmax(ex, ey));
		}
		check(worst <= 1.2e-7); /* half an ulp of binary32 */
		/* By id, without the BLOBs. */
		struct gsc_index_shape *g2 = NULL;
		assert_eq(gsc_index_get_id(ix, g->id, 0, &g2), 0);
		if (g2) {
			check(!strcmp(g2->name, s->name));
			check(g2->contour == NULL && g2->desc == NULL);
		}
		gsc_index_shape_free(g2);
		gsc_index_shape_free(g);
	}
	struct gsc_index_shape *g = NULL;
	assert_eq(gsc_index_get(ix, "no-such", GSC_GET_DESC, &g), GSC_ENOTFOUND);
	check(g == NULL);
	assert_eq(gsc_index_get_id(ix, 123456, 0, &g), GSC_ENOTFOUND);

	/* The walk: name order, the parts asked for, a stop returned. */
	struct walk w = {.ordered = 1};
	assert_eq(gsc_index_foreach(ix, GSC_GET_DESC, walk_cb, &w), 0);
	assert_eq(w.n, 9);
	check(w.ordered);
	struct walk w2 = {.ordered = 1, .stop_at = 3};
	assert_eq(gsc_index_foreach(ix, GSC_GET_DESC, walk_cb, &w2), 7);
	assert_eq(w2.n, 3);

	/* Lookup states. */
	enum gsc_index_state st = GSC_INDEX_SAME;
	uint8_t other[16];
	set_hash(other, 0, 77);
	assert_eq(gsc_index_lookup(ix, "no-such", shapes[0].hash, &st), 0);
	assert_eq(st, GSC_INDEX_ABSENT);
	assert_eq(gsc_index_lookup(ix, shapes[0].name, shapes[0].hash, &st), 0);
	assert_eq(st, GSC_INDEX_SAME);
	assert_eq(gsc_index_lookup(ix, shapes[0].name, other, &st), 0);
	assert_eq(st, GSC_INDEX_CHANGED);

	/* Replacing keeps the id and, with a NULL label, the label; the
	 * generation moves. */
	int64_t id0 = id_of(ix, shapes[0].name);
	struct shp repl = shapes[0];
	memcpy(repl.hash, other, 16);
	repl.d = shapes[1].d;
	assert_eq(put_shape(ix, &repl, NULL), 0);
	assert_eq(id_of(ix, shapes[0].name), id0);
	assert_eq(gsc_index_lookup(ix, shapes[0].name, other, &st), 0);
	assert_eq(st, GSC_INDEX_SAME);
	assert_eq(gsc_index_get(ix, shapes[0].name, GSC_GET_DESC, &g), 0);
	if (g) {
		check(g->label && !strcmp(g->label, shapes[0].label));
		check(desc_same(g->desc, shapes[1].d));
	}
	gsc_index_shape_free(g);
	require(gsc_index_info(ix, &in) == 0);
	assert_eq(in.shapes, 9);
	assert_eq(in.generation, 11);

	/* Labels. */
	assert_eq(gsc_index_set_label(ix, shapes[6].name, "star"), 0);
	assert_eq(gsc_index_set_label(ix, shapes[0].name, NULL), 0);
	assert_eq(gsc_index_set_label(ix, "no-such", "x"), GSC_ENOTFOUND);
	check(strstr(gsc_index_errmsg(ix), "no-such") != NULL);
	assert_eq(gsc_index_get(ix, shapes[6].name, 0, &g), 0);
	check(g && g->label && !strcmp(g->label, "star"));
	gsc_index_shape_free(g);
	assert_eq(gsc_index_get(ix, shapes[0].name, 0, &g), 0);
	check(g && g->label == NULL);
	gsc_index_shape_free(g);
	require(gsc_index_info(ix, &in) == 0);
	assert_eq(in.labelled, 7);
	assert_eq(in.classes, 4); /* ellipse, circle, heart, star */
	int64_t gen = in.generation;

	/* Removal. */
	assert_eq(gsc_index_remove(ix, shapes[3].name), 0);
	assert_eq(gsc_index_remove(ix, shapes[3].name), GSC_ENOTFOUND);
	assert_eq(gsc_index_remove(ix, "no-such"), GSC_ENOTFOUND);
	check(strstr(gsc_index_errmsg(ix), "no-such") != NULL);
	assert_eq(gsc_index_lookup(ix, shapes[3].name, shapes[3].hash, &st), 0);
	assert_eq(st, GSC_INDEX_ABSENT);
	require(gsc_index_info(ix, &in) == 0);
	assert_eq(in.shapes, 8);
	assert_eq(in.generation, gen + 1);
	gsc_index_close(ix);

	/* Read-only: reads work, writes are refused. */
	ix = open_ok(path, GSC_INDEX_READONLY, NULL);
	assert_eq(shape_count(ix), 8);
	check(put_shape(ix, &shapes[3], NULL) != 0);
	check(gsc_index_remove(ix, shapes[4].name) != 0);
	assert_eq(shape_count(ix), 8);
	gsc_index_close(ix);
	gsc_index_close(NULL);

	gsc_desc_free(d64);
	gsc_desc_free(dsc);
	gsc_desc_free(dring);
	gsc_desc_free(poly.d);
	gsc_contour_free(poly.c);
}

/* ---- 3. files that are not (this version of) a store ---------------------- */

/* Opening path must fail with want, a message naming the file (and
 * `names` if not NULL), and leave the file and its sidecars as they were. */
enum {
	R_ANY_MSG = 1, /* the message is about the parameters, not the file */
	R_READER = 2,  /* a read-only reader of a real store: SQLite's WAL
			* reader creates PATH-wal and PATH-shm and, being
			* read-only, cannot remove them; they are the store's
			* own and harmless, so only the bytes are compared */
};

static void
refused_at(const char *what, const char *path, unsigned flags,
	   const struct gsc_desc_opts *p, int want, const char *names,
	   unsigned how)
{
	static const char *const side[] = {"-wal", "-shm", "-journal"};
	int had[3];
	size_t len0, len1;
	unsigned char *b0 = file_read(path, &len0);
	for (int i = 0; i < 3; i++)
		had[i] = sidecar_exists(path, side[i]);
	struct gsc_index *ix = (struct gsc_index *)&had; /* must become NULL */
	struct gsc_err e = {{0}};
	int rc = gsc_index_open(path, flags, p, &ix, &e);
	if (rc != want)
		fprintf(stderr, "  %s: open gave %s (%s), expected %s\n", what,
			gsc_strerror(rc), e.msg, gsc_strerror(want));
	assert_eq(rc, want);
	check(ix == NULL);
	if (!rc)
		gsc_index_close(ix);
	if (!(how & R_ANY_MSG) && !strstr(e.msg, path)) {
		fprintf(stderr, "  %s: message '%s' does not name the file\n", what, e.msg);
		check(0);
	}
	if (names && !strstr(e.msg, names)) {
		fprintf(stderr, "  %s: message '%s' lacks '%s'\n", what, e.msg, names);
		check(0);
	}
	unsigned char *b1 = file_read(path, &len1);
	check((b0 == NULL) == (b1 == NULL));
	assert_eq(len1, len0);
	check(len0 == len1 && (!len0 || !memcmp(b0, b1, len0)));
	/* A sidecar may go (a writer's close removes an empty WAL; the bytes
	 * above say whether anything was checkpointed), never come. */
	for (int i = 0; i < 3; i++) {
		int now = sidecar_exists(path, side[i]);
		if (now && !had[i] && !(how & R_READER)) {
			fprintf(stderr, "  %s: sidecar %s appeared\n", what, side[i]);
			check(0);
		}
	}
	free(b0);
	free(b1);
}

static void
refused(const char *what, const char *path, unsigned flags,
	const struct gsc_desc_opts *p, int want, const char *names)
{
	refused_at(what, path, flags, p, want, names, 0);
}

static void
test_schema(void)
{
	char p[4096];
	const unsigned ro = GSC_INDEX_READONLY, cr = GSC_INDEX_CREATE;

	const char text[] = "shape,label\nbat-1.gif,bat\nbat-2.gif,bat\n";
	file_write(tpath(p, "text.csv"), text, strlen(text));
	refused("text file", p, 0, NULL, GSC_ESCHEMA, NULL);
	refused("text file, create", p, cr, NULL, GSC_ESCHEMA, NULL);
	refused("text file, read-only", p, ro, NULL, GSC_ESCHEMA, NULL);

	unsigned char rnd[4096];
	for (size_t i = 0; i < sizeof rnd; i++)
		rnd[i] = (unsigned char)rng_next();
	file_write(tpath(p, "random.bin"), rnd, sizeof rnd);
	refused("random bytes", p, 0, NULL, GSC_ESCHEMA, NULL);
	refused("random bytes, create", p, cr, &defaults, GSC_ESCHEMA, NULL);

	tpath(p, "foreign.db");
	sql_run(p, "CREATE TABLE photo(id INTEGER PRIMARY KEY, file TEXT);"
		   "INSERT INTO photo(file) VALUES ('a.jpg'), ('b.jpg');");
	refused("foreign database", p, 0, NULL, GSC_ESCHEMA, "another application");
	refused("foreign database, read-only", p, ro, NULL, GSC_ESCHEMA, NULL);
	refused("foreign database, create", p, cr, NULL, GSC_ESCHEMA, NULL);
	/* Another application's database in WAL mode, and one that is
	 * empty (a page, no tables). */
	tpath(p, "foreign-wal.db");
	sql_run(p, "PRAGMA journal_mode = WAL; PRAGMA application_id = 42;"
		   "CREATE TABLE shape(name TEXT); INSERT INTO shape VALUES ('x');");
	check(!sidecar_exists(p, "-wal") && !sidecar_exists(p, "-shm"));
	refused("foreign WAL database", p, 0, NULL, GSC_ESCHEMA, "0x2a");
	refused("foreign WAL database, read-only", p, ro, NULL, GSC_ESCHEMA, NULL);
	tpath(p, "blank.db");
	sql_run(p, "PRAGMA page_size = 4096; VACUUM;");
	refused("blank database", p, 0, NULL, GSC_ESCHEMA, NULL);

	/* A store of a newer gsc: user_version 99 set behind our back. */
	struct gsc_index *ix = open_ok(tpath(p, "newer.gsc"), cr, NULL);
	assert_eq(put_shape(ix, &shapes[0], NULL), 0);
	gsc_index_close(ix);
	sql_run(p, "PRAGMA user_version = 99;");
	check(!sidecar_exists(p, "-wal") && !sidecar_exists(p, "-shm"));
	refused("newer store", p, 0, NULL, GSC_ESCHEMA, "99");
	refused("newer store, read-only", p, ro, NULL, GSC_ESCHEMA, "99");
	refused("newer store, create", p, cr, &defaults, GSC_ESCHEMA, "99");

	/* Version 0 (what an unfinished creation would leave), and a store
	 * whose meta lost its parameters. */
	ix = open_ok(tpath(p, "v0.gsc"), cr, NULL);
	gsc_index_close(ix);
	sql_run(p, "PRAGMA user_version = 0;");
	refused("version 0", p, 0, NULL, GSC_ESCHEMA, NULL);
	ix = open_ok(tpath(p, "noparams.gsc"), cr, NULL);
	gsc_index_close(ix);
	sql_run(p, "DELETE FROM meta WHERE key = 'params';");
	refused("no params", p, 0, NULL, GSC_ESCHEMA, "params");

	/* Other descriptor parameters. */
	struct gsc_desc_opts o64 = defaults;
	o64.n_points = 64;
	tpath(p, "store.gsc");
	refused("other points", p, 0, &o64, GSC_EPARAM, "points");
	refused_at("other points, read-only", p, ro, &o64, GSC_EPARAM, "points",
		   R_READER);
	struct gsc_desc_opts ow = defaults;
	ow.w = 5;
	ow.form = GSC_FORM_RING;
	refused("other w and form", p, 0, &ow, GSC_EPARAM, "form");
	refused("other w and form", p, 0, &ow, GSC_EPARAM, "w:");

	/* A zero-byte file is not a store unless we may create one there. */
	file_write(tpath(p, "zero.gsc"), "", 0);
	refused("zero bytes", p, 0, NULL, GSC_ESCHEMA, NULL);
	refused("zero bytes, read-only", p, ro, NULL, GSC_ESCHEMA, NULL);
	ix = open_ok(p, cr, NULL);
	assert_eq(shape_count(ix), 0);
	gsc_index_close(ix);
	ix = open_ok(p, 0, &defaults);
	gsc_index_close(ix);

	/* Missing files are not created without CREATE; bad parameters do not
	 * leave a file behind either. */
	tpath(p, "missing.gsc");
	refused("missing", p, 0, NULL, GSC_EIO, NULL);
	refused("missing, read-only", p, ro, NULL, GSC_EIO, NULL);
	check(!file_exists(p));
	struct gsc_desc_opts obad = defaults;
	obad.w = 9;
	/* (a message about the parameter, not the file) */
	refused_at("missing, bad parameters", p, cr, &obad, GSC_ERANGE, "w", R_ANY_MSG);
	check(!file_exists(p));
	refused("a directory", tmp_dir, 0, NULL, GSC_EIO, NULL);
}

/* ---- 4. rebuild ----------------------------------------------------------- */

static int
count_progress(size_t done, size_t total, void *ctx)
{
	(void)total;
	*(size_t *)ctx = done;
	return 0;
}

static int
cancel_at_2(size_t done, size_t total, void *ctx)
{
	(void)total;
	*(size_t *)ctx = done;
	return done >= 2;
}

static void
test_rebuild(void)
{
	char p[4096];
	tpath(p, "rebuild.gsc");
	struct gsc_index *ix = open_ok(p, GSC_INDEX_CREATE, NULL);
	for (size_t i = 0; i < 6; i++)
		assert_eq(put_shape(ix, &shapes[3 * i], shapes[3 * i].label), 0);
	struct gsc_index_info in;
	require(gsc_index_info(ix, &in) == 0);
	int64_t gen = in.generation;

	struct gsc_desc_opts o6 = defaults, o4 = defaults;
	o6.n_bins = 6;
	o4.n_bins = 4;
	size_t calls = 0;
	assert_eq(gsc_index_rebuild(ix, &o6, count_progress, &calls), 0);
	assert_eq(calls, 6);
	require(gsc_index_info(ix, &in) == 0);
	assert_eq(in.dim, gsc_desc_opts_dim(&o6));
	struct gsc_desc *d6 = fixture_desc(shapes[0].c, &o6);
	assert_eq(in.pooled_dim, gsc_desc_pool_dim(d6));
	check(in.pooled_dim != gsc_desc_pool_dim(shapes[0].d));
	gsc_desc_free(d6);
	check(strstr(in.params, "nbins=6") != NULL);
	assert_eq(in.shapes, 6);
	check(in.generation > gen);
	struct gsc_desc_opts got;
	gsc_index_params(ix, &got);
	assert_eq(got.n_bins, 6);
	gsc_index_close(ix);

	/* Reopened with the old parameters: refused, naming nbins. */
	struct gsc_err e;
	ix = NULL;
	assert_eq(gsc_index_open(p, 0, &defaults, &ix, &e), GSC_EPARAM);
	check(strstr(e.msg, "nbins") != NULL);
	check(strstr(e.msg, p) != NULL);
	check(ix == NULL);

	ix = open_ok(p, 0, &o6);
	for (size_t i = 0; i < 6; i++) {
		const struct shp *s = &shapes[3 * i];
		struct gsc_index_shape *g = NULL;
		assert_eq(gsc_index_get(ix, s->name, GSC_GET_DESC | GSC_GET_CONTOUR, &g), 0);
		if (!g)
			continue;
		assert_eq(g->desc->dim, gsc_desc_opts_dim(&o6));
		assert_eq(g->desc->n, 100);
		check(g->label && !strcmp(g->label, s->label));
		check(!memcmp(g->hash, s->hash, 16));
		/* The traced contours have integer coordinates, so the stored
		 * copy is exact and the rebuilt descriptor is reproducible. */
		struct gsc_desc *want = desc_stored(fixture_desc(s->c, &o6));
		check(desc_same(g->desc, want));
		gsc_desc_free(want);
		gsc_index_shape_free(g);
	}
	/* Old descriptors no longer fit. */
	struct gsc_query_opts qo;
	struct gsc_query_hit hits[5];
	size_t nh = 9;
	gsc_query_opts_init(&qo);
	assert_eq(gsc_query_run(ix, shapes[0].d, &qo, hits, &nh), GSC_EPARAM);
	assert_eq(nh, 0);
	assert_eq(put_shape(ix, &shapes[1], NULL), GSC_EPARAM);
	struct gsc_desc *q6 = fixture_desc(shapes[1].c, &o6);
	assert_eq(gsc_query_run(ix, q6, &qo, hits, &nh), 0);
	assert_eq(nh, 5);
	assert_eq(hits[0].id, id_of(ix, shapes[0].name)); /* ellipse-1 ~ ellipse-0 */
	gsc_desc_free(q6);

	/* A cancelled rebuild changes nothing, on disk or in the handle. */
	require(gsc_index_info(ix, &in) == 0);
	gen = in.generation;
	calls = 0;
	assert_eq(gsc_index_rebuild(ix, &o4, cancel_at_2, &calls), GSC_EINTR);
	assert_eq(calls, 2);
	gsc_index_params(ix, &got);
	assert_eq(got.n_bins, 6);
	require(gsc_index_info(ix, &in) == 0);
	assert_eq(in.dim, gsc_desc_opts_dim(&got));
	assert_eq(in.generation, gen);
	check(strstr(in.params, "nbins=6") != NULL);
	struct gsc_index_shape *g = NULL;
	assert_eq(gsc_index_get(ix, shapes[0].name, GSC_GET_DESC, &g), 0);
	check(g && g->desc->dim == gsc_desc_opts_dim(&got));
	gsc_index_shape_free(g);
	/* Bad parameters are refused before anything starts. */
	struct gsc_desc_opts obad = o6;
	obad.n_bins = 0;
	check(gsc_index_rebuild(ix, &obad, NULL, NULL) != 0);
	gsc_index_close(ix);
	ix = open_ok(p, 0, &o6);
	gsc_index_close(ix);
}

/* The lengths of every pooled BLOB of the store at path: how many are
 * not bytes long. */
static size_t
pooled_not_of(const char *path, size_t bytes)
{
	sqlite3 *db = NULL;
	sqlite3_stmt *st = NULL;
	size_t other = 0;
	require(sqlite3_open_v2(path, &db, SQLITE_OPEN_READONLY, NULL) == SQLITE_OK);
	require(sqlite3_prepare_v2(db, "SELECT length(pooled) FROM shape", -1, &st, NULL) ==
		SQLITE_OK);
	while (sqlite3_step(st) == SQLITE_ROW)
		other += (size_t)sqlite3_column_int64(st, 0) != bytes;
	sqlite3_finalize(st);
	sqlite3_close(db);
	return other;
}

/* Shapes from, from + step, ... below to: each one's own descriptor
 * finds it as the prefilter's only candidate, at pooled distance exactly
 * 0 (the query's vector is pooled as the store pools, and rounded as it
 * keeps its own). */
static void
self_at_zero(struct gsc_index *ix, size_t from, size_t to, size_t step)
{
	struct gsc_query_opts qo;
	struct gsc_query_hit h[1];
	size_t nh;
	gsc_query_opts_init(&qo);
	qo.candidates = 1;
	qo.top = 1;
	qo.rerank = GSC_RERANK_NONE;
	for (size_t i = from; i < to; i += step) {
		assert_eq(gsc_query_run(ix, shapes[i].d, &qo, h, &nh), 0);
		assert_eq(nh, 1);
		assert_eq(h[0].id, id_of(ix, shapes[i].name));
		check(h[0].prefilter == 0);
	}
}

/* A store of schema version 1 (every store before version 2: pooled
 * vectors as float32) is read and queried with its vectors as they are,
 * added to in its own layout, split into shards of its version, and moved
 * to version 2 (binary16, half the bytes) by gsc-index rebuild. */
static void
test_schema_v1(void)
{
	char p[4096], dir[4096];
	tpath(p, "schema1.gsc");
	struct gsc_index *ix = open_ok(p, GSC_INDEX_CREATE, NULL);
	assert_eq(gsc_index_begin(ix), 0);
	for (size_t i = 0; i < 12; i++)
		assert_eq(put_shape(ix, &shapes[i], shapes[i].label), 0);
	assert_eq(gsc_index_commit(ix), 0);
	struct gsc_index_info in;
	require(gsc_index_info(ix, &in) == 0);
	size_t pd = in.pooled_dim;
	assert_eq(in.schema, 2);
	gsc_index_close(ix);
	assert_eq(pooled_not_of(p, 2 * pd), 0);
	ix = open_ok(p, GSC_INDEX_READONLY, NULL);
	self_at_zero(ix, 0, 12, 1);
	gsc_index_close(ix);

	/* Made version 1 as an earlier gsc wrote it: every pooled vector in
	 * float32, pooled from the stored descriptor without rounding. */
	sqlite3 *db = NULL;
	sqlite3_stmt *st = NULL;
	require(sqlite3_open(p, &db) == SQLITE_OK);
	require(sqlite3_exec(db, "BEGIN; PRAGMA user_version = 1;", NULL, NULL, NULL) == SQLITE_OK);
	require(sqlite3_prepare_v2(db, "UPDATE shape SET pooled = ?1 WHERE name = ?2", -1, &st,
				   NULL) == SQLITE_OK);
	ix = open_ok(p, GSC_INDEX_READONLY, NULL);
	for (size_t i = 0; i < 12; i++) {
		struct gsc_index_shape *g = NULL;
		float v[512];
		unsigned char b[4 * 512];
		struct gsc_err e;
		require(gsc_index_get(ix, shapes[i].name, GSC_GET_DESC, &g) == 0);
		require(pd <= 512 && gsc_desc_pool(g->desc, v, &e) == 0);
		blob_pooled_encode(v, pd, 1, b);
		sqlite3_bind_blob(st, 1, b, (int)(4 * pd), SQLITE_TRANSIENT);
		sqlite3_bind_text(st, 2, shapes[i].name, -1, SQLITE_TRANSIENT);
		require(sqlite3_step(st) == SQLITE_DONE);
		sqlite3_reset(st);
		gsc_index_shape_free(g);
	}
	gsc_index_close(ix);
	sqlite3_finalize(st);
	require(sqlite3_exec(db, "COMMIT", NULL, NULL, NULL) == SQLITE_OK);
	sqlite3_close(db);

	/* Read as it is: the float32 vectors, the query's not rounded. */
	ix = open_ok(p, GSC_INDEX_READONLY, NULL);
	require(gsc_index_info(ix, &in) == 0);
	assert_eq(in.schema, 1);
	self_at_zero(ix, 0, 12, 1);
	gsc_index_close(ix);

	/* Added to in its own layout, still version 1. */
	ix = open_ok(p, 0, NULL);
	for (size_t i = 12; i < 16; i++)
		assert_eq(put_shape(ix, &shapes[i], shapes[i].label), 0);
	require(gsc_index_info(ix, &in) == 0);
	assert_eq(in.schema, 1);
	self_at_zero(ix, 0, 16, 1);

	/* Split: each shard keeps version 1 and the BLOBs byte for byte. */
	tpath(dir, "schema1-shards");
	require(mkdir(dir, 0777) == 0);
	size_t counts[2];
	assert_eq(gsc_index_shard_split(ix, dir, 2, NULL, counts), 0);
	assert_eq(counts[0] + counts[1], 16);
	for (unsigned k = 0; k < 2; k++) {
		char sp[4200];
		require(gsc_index_shard_path(dir, k, 2, sp, sizeof sp) == 0);
		assert_eq(pooled_not_of(sp, 4 * pd), 0);
		struct gsc_index *sx = open_ok(sp, GSC_INDEX_READONLY, NULL);
		struct gsc_index_info si;
		require(gsc_index_info(sx, &si) == 0);
		assert_eq(si.schema, 1);
		assert_eq(si.shapes, counts[k]);
		gsc_index_close(sx);
	}

	/* gsc-index rebuild moves it to version 2: binary16 vectors. */
	assert_eq(gsc_index_rebuild(ix, &defaults, NULL, NULL), 0);
	require(gsc_index_info(ix, &in) == 0);
	assert_eq(in.schema, 2);
	self_at_zero(ix, 0, 16, 1);
	gsc_index_close(ix);
	assert_eq(pooled_not_of(p, 2 * pd), 0);
	ix = open_ok(p, GSC_INDEX_READONLY, NULL);
	self_at_zero(ix, 0, 16, 1);
	gsc_index_close(ix);

	DIR *d = opendir(dir);
	struct dirent *de;
	require(d);
	while ((de = readdir(d))) {
		char f[8300];
		snprintf(f, sizeof f, "%s/%s", dir, de->d_name);
		if (strcmp(de->d_name, ".") && strcmp(de->d_name, ".."))
			check(unlink(f) == 0);
	}
	closedir(d);
	check(rmdir(dir) == 0);
}

/* A store of the first pooling (the quantiles; its parameters lack the
 * key, as every store written before the spectral one): read and queried
 * with its own pooled vectors, refused to a writer of the new defaults
 * with a message naming gsc-index rebuild, which moves it to the new
 * pooling. */
static void
test_pooling_layout(void)
{
	char p[4096];
	tpath(p, "pooling.gsc");
	struct gsc_desc_opts oq = defaults;
	oq.pooling = GSC_POOLING_QUANTILES;
	struct gsc_index *ix = open_ok(p, GSC_INDEX_CREATE, &oq);
	for (size_t i = 0; i < 12; i++)
		assert_eq(put_shape(ix, &shapes[2 * i], shapes[2 * i].label), 0);
	struct gsc_index_info in;
	require(gsc_index_info(ix, &in) == 0);
	check(strstr(in.params, "pooling") == NULL);
	assert_eq(in.pooled_dim, gsc_desc_pool_dim_with(shapes[0].d, GSC_POOLING_QUANTILES));
	assert_eq(in.pooled_dim, 16 * 5 + 120);
	gsc_index_close(ix);

	/* Read with no parameters given: the store's pooling, so that a
	 * stored shape's own descriptor finds it as the only candidate. */
	for (int pass = 0; pass < 2; pass++) {
		ix = open_ok(p, pass ? 0 : GSC_INDEX_READONLY, NULL);
		struct gsc_desc_opts got;
		gsc_index_params(ix, &got);
		assert_eq(got.pooling, pass ? GSC_POOLING_SPECTRAL : GSC_POOLING_QUANTILES);
		self_at_zero(ix, 0, 24, 2);
		/* The batch jobs pool with the store's pooling too. */
		struct gsc_index_all *a = NULL;
		assert_eq(gsc_index_all_load(ix, &a), 0);
		require(a && a->n == 12);
		float v[512];
		struct gsc_err e;
		require(a->pooled_dim <= 512);
		assert_eq(gsc_desc_pool_with(a->desc[0], got.pooling, v, &e), 0);
		check(!memcmp(v, a->pooled, a->pooled_dim * sizeof *v));
		gsc_index_all_free(a);
		if (pass) {
			gsc_index_close(ix);
			break;
		}
		gsc_index_close(ix);
		/* A writer of today's defaults is refused, with the remedy. */
		struct gsc_err err;
		ix = NULL;
		assert_eq(gsc_index_open(p, 0, &defaults, &ix, &err), GSC_EPARAM);
		check(strstr(err.msg, "pooling: quantiles vs spectral") != NULL);
		check(strstr(err.msg, "gsc-index rebuild") != NULL);
		check(ix == NULL);
		ix = open_ok(p, 0, NULL);
		assert_eq(gsc_index_rebuild(ix, &defaults, NULL, NULL), 0);
		require(gsc_index_info(ix, &in) == 0);
		check(strstr(in.params, " pooling=spectral") != NULL);
		assert_eq(in.pooled_dim, gsc_desc_pool_dim(shapes[0].d));
		assert_eq(in.pooled_dim, 16 * 8 + 120);
		gsc_index_close(ix);
	}
}

/* ---- 5. prefilter and query ---------------------------------------------- */

struct qres {
	size_t n;
	struct gsc_query_hit h[5];
};

static int
qres_same(const struct qres *a, const struct qres *b, int with_prefilter)
{
	if (a->n != b->n)
		return 0;
	for (size_t i = 0; i < a->n; i++)
		if (a->h[i].id != b->h[i].id || a->h[i].cost != b->h[i].cost ||
		    (with_prefilter && a->h[i].prefilter != b->h[i].prefilter))
			return 0;
	return 1;
}

static int
qres_sorted(const struct qres *r)
{
	for (size_t i = 1; i < r->n; i++)
		if (r->h[i].cost < r->h[i - 1].cost)
			return 0;
	return 1;
}

static void
query(struct gsc_index *ix, const struct gsc_desc *q, int exact, size_t cand,
      int64_t exclude, struct qres *r)
{
	struct gsc_query_opts o;
	gsc_query_opts_init(&o);
	o.top = 5;
	o.candidates = cand;
	o.exact = exact;
	o.exclude = exclude;
	int rc = gsc_query_run(ix, q, &o, r->h, &r->n);
	if (rc)
		fprintf(stderr, "query: %s\n", gsc_index_errmsg(ix));
	assert_eq(rc, 0);
	check(qres_sorted(r));
}

static float
pooled_dist(const struct gsc_desc *a, const struct gsc_desc *b)
{
	float pa[512], pb[512];
	struct gsc_err e;
	size_t n = gsc_desc_pool_dim(a);
	require(n <= 512);
	require(gsc_desc_pool(a, pa, &e) == 0 && gsc_desc_pool(b, pb, &e) == 0);
	/* As the store keeps them (schema 2: binary16), the query too. */
	double s = 0;
	for (size_t i = 0; i < n; i++) {
		double d = (double)blob_pooled_round(pa[i]) - blob_pooled_round(pb[i]);
		s += d * d;
	}
	return (float)s;
}

static void
test_query_small(void)
{
	char p[4096];
	tpath(p, "query.gsc");
	struct gsc_index *ix = open_ok(p, GSC_INDEX_CREATE, NULL);
	assert_eq(gsc_index_begin(ix), 0);
	for (size_t i = 0; i < n_shapes; i++)
		assert_eq(put_shape(ix, &shapes[i], shapes[i].label), 0);
	assert_eq(gsc_index_commit(ix), 0);
	assert_eq(shape_count(ix), n_shapes);

	size_t same_class = 0;
	for (size_t i = 0; i < n_shapes; i++) {
		struct qres ex, pf, ex2, pf2;
		int64_t self = id_of(ix, shapes[i].name);
		query(ix, shapes[i].d, 1, 0, 0, &ex);
		query(ix, shapes[i].d, 0, 64, 0, &pf);
		assert_eq(ex.n, 5);
		check(qres_same(&ex, &pf, 0));
		/* The shape itself comes first, at no cost. */
		assert_eq(ex.h[0].id, self);
		assert_near(ex.h[0].cost, 0, 1e-9);
		assert_eq(ex.h[0].prefilter, 0);
		/* The prefilter distance is the squared L2 of the pooled
		 * descriptors. */
		struct gsc_index_shape *g = NULL;
		require(gsc_index_get_id(ix, pf.h[1].id, GSC_GET_DESC, &g) == 0);
		float want = pooled_dist(shapes[i].d, g->desc);
		assert_near(pf.h[1].prefilter, want, 1e-4 * want + 1e-6);
		gsc_index_shape_free(g);
		/* Excluding the shape itself. */
		query(ix, shapes[i].d, 1, 0, self, &ex2);
		query(ix, shapes[i].d, 0, 64, self, &pf2);
		check(qres_same(&ex2, &pf2, 0));
		assert_eq(ex2.n, 5);
		for (size_t k = 0; k < ex2.n; k++)
			check(ex2.h[k].id != self);
		assert_eq(ex2.h[0].id, ex.h[1].id);
		g = NULL;
		if (gsc_index_get_id(ix, ex2.h[0].id, 0, &g) == 0 && g->label &&
		    !strcmp(g->label, shapes[i].label))
			same_class++;
		gsc_index_shape_free(g);
	}
	printf("small store: nearest other shape of the same class for %zu of %zu\n",
	       same_class, n_shapes);
	/* A store this small is scanned: no FLANN file. */
	int rebuilt = 7;
	assert_eq(gsc_index_prefilter_sync(ix, &rebuilt), 0);
	assert_eq(rebuilt, 0);
	check(!sidecar_exists(p, ".flann") && !sidecar_exists(p, ".flann.stamp"));
	/* Fewer candidates than wanted results: still top results, sorted. */
	struct qres few;
	query(ix, shapes[4].d, 0, 2, 0, &few);
	assert_eq(few.n, 5);
	gsc_index_close(ix);
}

#define N_SYNTH 2000
#define N_Q 4

static void flann_adversarial(const char *p, struct gsc_desc *const *q,
			      const struct qres *base);

static void
big_queries(struct gsc_index *ix, struct gsc_desc *const *q, struct qres *r)
{
	for (size_t i = 0; i < N_Q; i++)
		query(ix, q[i], 0, 40, 0, &r[i]);
}

static int
big_same(const struct qres *a, const struct qres *b)
{
	int ok = 1;
	for (size_t i = 0; i < N_Q; i++)
		ok &= qres_same(&a[i], &b[i], 1);
	return ok;
}

static void
flann_sync(const char *path, int want_rebuilt, const char *what)
{
	struct gsc_index *ix = open_ok(path, 0, NULL);
	int rebuilt = 7;
	assert_eq(gsc_index_prefilter_sync(ix, &rebuilt), 0);
	if (rebuilt != want_rebuilt)
		fprintf(stderr, "  prefilter after %s: rebuilt = %d, expected %d\n", what,
			rebuilt, want_rebuilt);
	assert_eq(rebuilt, want_rebuilt);
	gsc_index_close(ix);
}

/* A meta value of the store at path, read with SQLite itself ("" if the
 * key is absent). */
static void
meta_read(const char *path, const char *key, char *buf, size_t cap)
{
	sqlite3 *db = NULL;
	sqlite3_stmt *st = NULL;
	buf[0] = 0;
	require(sqlite3_open_v2(path, &db, SQLITE_OPEN_READONLY, NULL) == SQLITE_OK);
	require(sqlite3_prepare_v2(db, "SELECT value FROM meta WHERE key = ?", -1, &st, NULL) ==
		SQLITE_OK);
	sqlite3_bind_text(st, 1, key, -1, SQLITE_STATIC);
	if (sqlite3_step(st) == SQLITE_ROW)
		snprintf(buf, cap, "%s", (const char *)sqlite3_column_text(st, 0));
	sqlite3_finalize(st);
	sqlite3_close(db);
}

/* The stamp of the store, rewritten to vouch for the .flann file as it is
 * now (what a careless tool would do), as the file PATH.flann.stamp that
 * gsc kept beside the index before the stamp moved into the store. */
static void
stamp_file_forge(const char *path)
{
	char fp[4200], sp[4200], hex[33], line[4200], out[8192] = "", stamp[4096];
	snprintf(fp, sizeof fp, "%s.flann", path);
	snprintf(sp, sizeof sp, "%s.flann.stamp", path);
	size_t flen;
	unsigned char *fb = file_read(fp, &flen);
	require(fb);
	meta_read(path, "prefilter", stamp, sizeof stamp);
	require(stamp[0]);
	XXH128_canonical_t c;
	XXH128_canonicalFromHash(&c, XXH3_128bits(fb, flen));
	hex_of(c.digest, 16, hex);
	for (char *save = NULL, *l = strtok_r(stamp, "\n", &save); l; l = strtok_r(NULL, "\n", &save)) {
		if (!strncmp(l, "bytes ", 6))
			snprintf(line, sizeof line, "bytes %zu\n", flen);
		else if (!strncmp(l, "xxh3 ", 5))
			snprintf(line, sizeof line, "xxh3 %s\n", hex);
		else
			snprintf(line, sizeof line, "%s\n", l);
		strncat(out, line, sizeof out - strlen(out) - 1);
	}
	file_write(sp, out, strlen(out));
	free(fb);
}

/* Standard output into a file for a while, to see that nothing reaches it. */
static int
stdout_begin(const char *path)
{
	fflush(stdout);
	int saved = dup(1), fd = open(path, O_WRONLY | O_CREAT | O_TRUNC, 0600);
	require(saved >= 0 && fd >= 0);
	require(dup2(fd, 1) == 1);
	close(fd);
	return saved;
}

static size_t
stdout_end(int saved, const char *path)
{
	struct stat sb;
	fflush(stdout);
	require(dup2(saved, 1) == 1);
	close(saved);
	require(stat(path, &sb) == 0);
	unlink(path);
	return (size_t)sb.st_size;
}

/* What the adversarial run did to the prefilter (issue 7, item 12): a
 * damaged index whose stamp was recomputed, another store's index with its
 * stamp, and the temporaries of killed builds. */
static void
flann_adversarial(const char *p, struct gsc_desc *const *q, const struct qres *base)
{
	char fp[4200], sp[4200], out[4096];
	struct qres now[N_Q];
	int rebuilt;
	snprintf(fp, sizeof fp, "%s.flann", p);
	snprintf(sp, sizeof sp, "%s.flann.stamp", p);
	tpath(out, "stdout.txt");

	/* Damaged, with a stamp file beside it recomputed to match: that file
	 * is not what gsc trusts (the store's own record is), so the index
	 * is rebuilt, by a reader in memory only, the answers are the same
	 * and nothing reaches standard output (FLANN prints there). */
	for (int round = 0; round < 4; round++) {
		size_t flen;
		unsigned char *fb = file_read(fp, &flen);
		require(fb && flen > 256);
		size_t at = round == 0 ? 0 : round == 1 ? flen / 2 : round == 2 ? 40 : flen - 64;
		for (size_t k = at; k < at + 16; k++)
			fb[k] ^= (unsigned char)(0x5a + round);
		file_write(fp, fb, round == 3 ? flen - 32 : flen);
		free(fb);
		stamp_file_forge(p);
		struct stat s0, s1;
		require(stat(fp, &s0) == 0);
		int saved = stdout_begin(out);
		struct gsc_index *ix = open_ok(p, GSC_INDEX_READONLY, NULL);
		int rc = gsc_index_prefilter_sync(ix, &rebuilt);
		big_queries(ix, q, now);
		gsc_index_close(ix);
		size_t printed = stdout_end(saved, out);
		assert_eq(rc, 0);
		assert_eq(rebuilt, 1);
		assert_eq(printed, 0);
		check(big_same(base, now));
		/* A reader rebuilt it in memory and wrote nothing. */
		require(stat(fp, &s1) == 0);
		check(s1.st_ino == s0.st_ino && s1.st_size == s0.st_size &&
		      s1.st_mtime == s0.st_mtime);
	}
	/* A writer saves a good one and removes the stale stamp file. */
	flann_sync(p, 1, "a damaged file, for a writer");
	check(!file_exists(sp));
	flann_sync(p, 0, "the rebuild of a damaged file");

	/* Another store's index: a copy of this store with one pooled
	 * vector changed behind gsc's back (same rows, generation and
	 * parameters), given this store's index and stamp.  The content hash
	 * tells them apart. */
	char twin[4096], tf[4200], ts[4200], sql[512];
	tpath(twin, "twin.gsc");
	snprintf(tf, sizeof tf, "%s.flann", twin);
	snprintf(ts, sizeof ts, "%s.flann.stamp", twin);
	size_t len;
	unsigned char *b = file_read(p, &len);
	require(b);
	file_write(twin, b, len);
	free(b);
	struct gsc_index *ix = open_ok(p, GSC_INDEX_READONLY, NULL);
	int64_t moved = id_of(ix, shapes[0].name), donor = id_of(ix, shapes[31].name);
	gsc_index_close(ix);
	snprintf(sql, sizeof sql,
		 "UPDATE shape SET pooled = (SELECT pooled FROM shape WHERE id = %lld) WHERE id = %lld;",
		 (long long)donor, (long long)moved);
	sql_run(twin, sql);
	b = file_read(fp, &len);
	file_write(tf, b, len);
	free(b);
	char stamp[4096];
	meta_read(p, "prefilter", stamp, sizeof stamp);
	require(stamp[0]);
	/* (the twin, a file copy, has this store's stamp in its meta too) */
	char tstamp[4096];
	meta_read(twin, "prefilter", tstamp, sizeof tstamp);
	check(!strcmp(stamp, tstamp));
	(void)ts;
	ix = open_ok(twin, GSC_INDEX_READONLY, NULL);
	assert_eq(gsc_index_prefilter_sync(ix, &rebuilt), 0);
	assert_eq(rebuilt, 1);
	/* The moved row's pooled vector is the donor's now: the prefilter
	 * finds it at distance 0 from the donor's descriptor. */
	int64_t ids[4];
	float dist[4];
	size_t nk;
	float pool[512];
	struct gsc_err e;
	require(gsc_desc_pool(shapes[31].d, pool, &e) == 0);
	assert_eq(ix_prefilter_query(ix, pool, 4, ids, dist, &nk), 0);
	int seen = 0;
	for (size_t k = 0; k < nk; k++)
		seen |= ids[k] == moved && dist[k] == 0;
	check(seen);
	gsc_index_close(ix);

	/* Temporaries of killed processes (dead pids) go at the next open for
	 * writing; a live process's stays. */
	pid_t dead = fork();
	require(dead >= 0);
	if (dead == 0)
		_exit(0);
	require(waitpid(dead, NULL, 0) == dead);
	char orphan[4][4300], live[4300];
	snprintf(orphan[0], sizeof orphan[0], "%s.flann.tmp%ld", p, (long)dead);
	snprintf(orphan[1], sizeof orphan[1], "%s.flann.tmp-%ld", p, (long)dead);
	snprintf(orphan[2], sizeof orphan[2], "%s.flann.stamp.tmp-%ld", p, (long)dead);
	snprintf(orphan[3], sizeof orphan[3], "%s.tmp-%ld-1a2b", p, (long)dead);
	snprintf(live, sizeof live, "%s.flann.tmp-%ld", p, (long)getpid());
	for (int k = 0; k < 4; k++)
		file_write(orphan[k], "x", 1);
	file_write(live, "x", 1);
	ix = open_ok(p, GSC_INDEX_READONLY, NULL);
	gsc_index_close(ix);
	check(file_exists(orphan[1])); /* readers leave them */
	ix = open_ok(p, 0, NULL);
	gsc_index_close(ix);
	for (int k = 0; k < 4; k++)
		check(!file_exists(orphan[k]));
	check(file_exists(live));
	unlink(live);
}

static void
test_query_flann(void)
{
	char p[4096], fp[4200], sp[4200];
	tpath(p, "big.gsc");
	snprintf(fp, sizeof fp, "%s.flann", p);
	snprintf(sp, sizeof sp, "%s.flann.stamp", p);
	struct gsc_index *ix = open_ok(p, GSC_INDEX_CREATE, NULL);
	/* The generated shapes, then N_SYNTH near copies of them (descriptor
	 * values moved by up to 0.002) under their own names. */
	assert_eq(gsc_index_begin(ix), 0);
	for (size_t i = 0; i < n_shapes; i++)
		assert_eq(put_shape(ix, &shapes[i], shapes[i].label), 0);
	for (size_t j = 0; j < N_SYNTH; j++) {
		const struct shp *b = &shapes[j % n_shapes];
		struct gsc_desc *d = desc_copy(b->d);
		for (size_t k = 0; k < d->n * d->dim; k++)
			d->v[k] += (float)(0.002 * rng_sym());
		char name[64];
		uint8_t h[16];
		snprintf(name, sizeof name, "synth/%04zu", j);
		set_hash(h, j, 3);
		int rc = gsc_index_put(ix, name, NULL, b->label, h, b->c, d);
		if (rc)
			fprintf(stderr, "put %s: %s\n", name, gsc_index_errmsg(ix));
		require(rc == 0);
		gsc_desc_free(d);
	}
	assert_eq(gsc_index_commit(ix), 0);
	size_t total = n_shapes + N_SYNTH;
	assert_eq(shape_count(ix), total);
	check(!file_exists(fp));

	/* Queries: three stored shapes and a copy moved further. */
	struct gsc_desc *q[N_Q] = {shapes[0].d, shapes[10].d, shapes[25].d, NULL};
	q[3] = desc_copy(shapes[31].d);
	for (size_t k = 0; k < q[3]->n * q[3]->dim; k++)
		q[3]->v[k] += (float)(0.01 * rng_sym());
	int64_t qid[3] = {id_of(ix, shapes[0].name), id_of(ix, shapes[10].name),
			  id_of(ix, shapes[25].name)};

	int rebuilt = 7;
	assert_eq(gsc_index_prefilter_sync(ix, &rebuilt), 0);
	assert_eq(rebuilt, 1);
	check(file_exists(fp) && !file_exists(sp));
	struct stat sb;
	struct gsc_index_info in;
	require(stat(fp, &sb) == 0);
	require(gsc_index_info(ix, &in) == 0);
	check(sb.st_size > 0);
	assert_eq(in.prefilter_bytes, sb.st_size);
	char *stamp = malloc(4096);
	require(stamp);
	meta_read(p, "prefilter", stamp, 4096);
	char want_head[64];
	snprintf(want_head, sizeof want_head, "gsc-prefilter 3\nrows %zu\n", total);
	check(!strncmp(stamp, want_head, strlen(want_head)));
	char want_gen[64];
	snprintf(want_gen, sizeof want_gen, "\ngeneration %lld\n", (long long)in.generation);
	check(strstr(stamp, want_gen) != NULL);
	char want_bytes[64];
	snprintf(want_bytes, sizeof want_bytes, "\nbytes %lld\n", (long long)sb.st_size);
	check(strstr(stamp, want_bytes) != NULL);
	free(stamp);
	/* A second sync on the same handle has nothing to do. */
	assert_eq(gsc_index_prefilter_sync(ix, &rebuilt), 0);
	assert_eq(rebuilt, 0);

	struct qres base[N_Q], now[N_Q];
	big_queries(ix, q, base);
	for (size_t i = 0; i < 3; i++) {
		/* The stored copy itself is at pooled distance 0. */
		assert_eq(base[i].n, 5);
		assert_eq(base[i].h[0].id, qid[i]);
		assert_near(base[i].h[0].cost, 0, 1e-9);
	}
	assert_eq(base[3].n, 5);
	gsc_index_close(ix);

	/* Reopened: loaded, not rebuilt, same answers. */
	ix = open_ok(p, 0, NULL);
	assert_eq(gsc_index_prefilter_sync(ix, &rebuilt), 0);
	assert_eq(rebuilt, 0);
	big_queries(ix, q, now);
	check(big_same(base, now));
	gsc_index_close(ix);

	/* Damaged in the middle, same size: not trusted, rebuilt. */
	size_t flen;
	unsigned char *fb = file_read(fp, &flen);
	require(fb && flen > 64);
	for (size_t k = flen / 2; k < flen / 2 + 16; k++)
		fb[k] ^= 0x5a;
	file_write(fp, fb, flen);
	free(fb);
	require(stat(fp, &sb) == 0 && (size_t)sb.st_size == flen);
	ix = open_ok(p, 0, NULL);
	assert_eq(gsc_index_prefilter_sync(ix, &rebuilt), 0);
	assert_eq(rebuilt, 1);
	big_queries(ix, q, now);
	check(big_same(base, now));
	gsc_index_close(ix);
	flann_sync(p, 0, "the rebuild of a damaged file");

	/* Damaged at the start (FLANN's own header) and truncated. */
	fb = file_read(fp, &flen);
	require(fb);
	for (size_t k = 0; k < 32; k++)
		fb[k] = (unsigned char)rng_next();
	file_write(fp, fb, flen / 3);
	free(fb);
	ix = open_ok(p, 0, NULL);
	big_queries(ix, q, now); /* the query rebuilds it, in memory */
	check(big_same(base, now));
	gsc_index_close(ix);
	/* A query writes nothing: the next sync (a writer's) rebuilds and
	 * saves. */
	flann_sync(p, 1, "a query over a truncated file");
	flann_sync(p, 0, "the sync after a truncated file");

	/* Deleted: rebuilt; a deleted stamp too.  A reader rebuilds in
	 * memory only; a writer saves. */
	require(unlink(fp) == 0);
	ix = open_ok(p, GSC_INDEX_READONLY, NULL);
	assert_eq(gsc_index_prefilter_sync(ix, &rebuilt), 0);
	assert_eq(rebuilt, 1);
	check(!file_exists(fp));
	big_queries(ix, q, now);
	check(big_same(base, now));
	gsc_index_close(ix);
	ix = open_ok(p, 0, NULL);
	assert_eq(gsc_index_prefilter_sync(ix, &rebuilt), 0);
	assert_eq(rebuilt, 1);
	check(file_exists(fp));
	big_queries(ix, q, now);
	check(big_same(base, now));
	gsc_index_close(ix);
	sql_run(p, "DELETE FROM meta WHERE key = 'prefilter';");
	flann_sync(p, 1, "a deleted stamp");
	flann_sync(p, 0, "the rebuild of a deleted stamp");

	/* A put makes the stamp stale: the writer rebuilds; another handle
	 * that had the old index picks up the new file instead of building
	 * its own. */
	struct gsc_index *other = open_ok(p, GSC_INDEX_READONLY, NULL);
	assert_eq(gsc_index_prefilter_sync(other, &rebuilt), 0);
	assert_eq(rebuilt, 0);
	ix = open_ok(p, 0, NULL);
	assert_eq(gsc_index_prefilter_sync(ix, &rebuilt), 0);
	assert_eq(rebuilt, 0);
	struct shp extra = shapes[5];
	snprintf(extra.name, sizeof extra.name, "extra");
	extra.d = q[3];
	assert_eq(put_shape(ix, &extra, "extra"), 0);
	assert_eq(gsc_index_prefilter_sync(ix, &rebuilt), 0);
	assert_eq(rebuilt, 1);
	int64_t xid = id_of(ix, "extra");
	struct qres r;
	query(ix, q[3], 0, 40, 0, &r);
	assert_eq(r.h[0].id, xid);
	assert_near(r.h[0].cost, 0, 1e-9);
	assert_eq(gsc_index_prefilter_sync(other, &rebuilt), 0);
	assert_eq(rebuilt, 0);
	query(other, q[3], 0, 40, 0, &r);
	assert_eq(r.h[0].id, xid);
	/* Removed again: the same rows as before, the same answers. */
	assert_eq(gsc_index_remove(ix, "extra"), 0);
	big_queries(other, q, now);
	check(big_same(base, now));
	big_queries(ix, q, now);
	check(big_same(base, now));
	/* Excluding the shape itself. */
	query(ix, q[0], 0, 40, qid[0], &r);
	assert_eq(r.n, 5);
	for (size_t k = 0; k < r.n; k++)
		check(r.h[k].id != qid[0]);
	gsc_index_close(other);
	gsc_index_close(ix);

	flann_adversarial(p, q, base);
	gsc_desc_free(q[3]);
}

/* ---- 6. a reader beside a writer ------------------------------------------ */

static void
test_concurrency(void)
{
	char p[4096];
	tpath(p, "query.gsc");
	struct gsc_index *w = open_ok(p, 0, NULL);
	size_t n0 = shape_count(w);
	assert_eq(n0, n_shapes);
	assert_eq(gsc_index_begin(w), 0);
	for (size_t i = 0; i < 3; i++) {
		struct shp s = shapes[i];
		snprintf(s.name, sizeof s.name, "pending-%zu", i);
		assert_eq(put_shape(w, &s, s.label), 0);
	}
	assert_eq(shape_count(w), n0 + 3); /* the writer sees its own */

	struct gsc_index *r = open_ok(p, GSC_INDEX_READONLY, &defaults);
	struct gsc_index_info in;
	assert_eq(gsc_index_info(r, &in), 0);
	assert_eq(in.shapes, n0);
	struct qres ex, pf;
	query(r, shapes[0].d, 1, 0, 0, &ex);
	query(r, shapes[0].d, 0, 64, 0, &pf);
	assert_eq(ex.n, 5);
	check(qres_same(&ex, &pf, 0));
	assert_eq(ex.h[0].id, id_of(r, shapes[0].name));
	int64_t pid = id_of(w, "pending-0");
	check(pid > 0);
	for (size_t k = 0; k < ex.n; k++)
		check(ex.h[k].id != pid);
	assert_eq(id_of(r, "pending-0"), -1);

	/* A writer that is still writing after the reader looked. */
	struct shp s = shapes[3];
	snprintf(s.name, sizeof s.name, "pending-3");
	assert_eq(put_shape(w, &s, s.label), 0);
	assert_eq(gsc_index_info(r, &in), 0);
	assert_eq(in.shapes, n0);

	assert_eq(gsc_index_commit(w), 0);
	assert_eq(gsc_index_info(r, &in), 0);
	assert_eq(in.shapes, n0 + 4);
	check(id_of(r, "pending-0") == pid);
	/* The reader's prefilter follows the generation: the new copy of
	 * shape 0 now ties with it at cost 0. */
	query(r, shapes[0].d, 0, 64, 0, &pf);
	query(r, shapes[0].d, 1, 0, 0, &ex);
	check(qres_same(&ex, &pf, 0));
	int seen = 0;
	for (size_t k = 0; k < pf.n; k++)
		seen |= pf.h[k].id == pid;
	check(seen);
	gsc_index_close(r);

	/* Leave the store as test_matrix expects it. */
	for (size_t i = 0; i < 4; i++) {
		char name[32];
		snprintf(name, sizeof name, "pending-%zu", i);
		assert_eq(gsc_index_remove(w, name), 0);
	}
	assert_eq(shape_count(w), n0);
	gsc_index_close(w);
}

/* ---- 7. a writer killed mid-transaction ----------------------------------- */

static void
test_crash(void)
{
	char p[4096];
	tpath(p, "crash.gsc");
	struct gsc_index *ix = open_ok(p, GSC_INDEX_CREATE, NULL);
	for (size_t i = 0; i < 4; i++)
		assert_eq(put_shape(ix, &shapes[i], shapes[i].label), 0);
	struct gsc_index_info in;
	require(gsc_index_info(ix, &in) == 0);
	int64_t gen0 = in.generation;
	gsc_index_close(ix);

	size_t batches = 1 + rng_next() % 4, partial = 1 + rng_next() % 4;
	printf("crash: %zu committed batches of 5, killed after %zu more puts\n",
	       batches, partial);
	fflush(stdout);
	fflush(stderr);
	pid_t pid = fork();
	require(pid >= 0);
	if (pid == 0) {
		struct gsc_index *c = NULL;
		if (gsc_index_open(p, 0, NULL, &c, NULL) || gsc_index_begin(c))
			_exit(3);
		for (size_t j = 0;; j++) {
			if (j == 5 * batches + partial)
				raise(SIGKILL);
			struct shp s = shapes[4 + j % (n_shapes - 4)];
			snprintf(s.name, sizeof s.name, "crash-%02zu", j);
			if (put_shape(c, &s, s.label))
				_exit(4);
			if ((j + 1) % 5 == 0 && (gsc_index_commit(c) || gsc_index_begin(c)))
				_exit(5);
		}
	}
	int status = 0;
	require(waitpid(pid, &status, 0) == pid);
	check(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL);
	if (WIFEXITED(status))
		fprintf(stderr, "  crash child exited with %d\n", WEXITSTATUS(status));

	ix = open_ok(p, 0, &defaults);
	require(gsc_index_info(ix, &in) == 0);
	assert_eq(in.shapes, 4 + 5 * batches);
	/* At least one bump per committed batch (once per transaction, or
	 * once per put), none for the lost one. */
	check(in.generation >= gen0 + (int64_t)batches &&
	      in.generation <= gen0 + (int64_t)(5 * batches));
	for (size_t j = 0; j < 5 * batches + partial; j++) {
		char name[32];
		snprintf(name, sizeof name, "crash-%02zu", j);
		if (j < 5 * batches)
			check(id_of(ix, name) > 0);
		else
			assert_eq(id_of(ix, name), -1);
	}
	/* Everything committed reads back whole. */
	struct walk w = {.ordered = 1};
	assert_eq(gsc_index_foreach(ix, GSC_GET_DESC, walk_cb, &w), 0);
	assert_eq(w.n, 4 + 5 * batches);
	struct shp s = shapes[8];
	snprintf(s.name, sizeof s.name, "after-crash");
	assert_eq(put_shape(ix, &s, s.label), 0);
	gsc_index_close(ix);
	ix = open_ok(p, 0, NULL);
	assert_eq(shape_count(ix), 5 + 5 * batches);
	check(id_of(ix, "after-crash") > 0);
	gsc_index_close(ix);
}

/* ---- 8. the all-pairs matrix of a store ----------------------------------------------- */

static void
test_matrix(void)
{
	char p[4096];
	tpath(p, "query.gsc");
	struct gsc_index *ix = open_ok(p, 0, NULL);
	struct gsc_index_all *a = NULL;
	assert_eq(gsc_index_all_load(ix, &a), 0);
	require(a);
	size_t n = a->n;
	assert_eq(n, n_shapes);
	size_t pd = gsc_desc_pool_dim(shapes[0].d);
	assert_eq(a->pooled_dim, pd);
	require(pd <= 512);
	for (size_t i = 1; i < n; i++)
		check(strcmp(a->name[i - 1], a->name[i]) < 0);
	/* Every loaded shape is the one stored under its name. */
	struct gsc_err e;
	for (size_t i = 0; i < n; i++) {
		const struct shp *s = NULL;
		for (size_t k = 0; k < n_shapes; k++)
			if (!strcmp(shapes[k].name, a->name[i]))
				s = &shapes[k];
		require(s);
		check(a->label[i] && !strcmp(a->label[i], s->label));
		assert_eq(a->id[i], id_of(ix, s->name));
		check(desc_same(a->desc[i], s->d));
		float pool[512];
		require(gsc_desc_pool(s->d, pool, &e) == 0);
		check(!memcmp(pool, a->pooled + i * pd, pd * sizeof *pool));
	}

	struct gsc_match_opts mo;
	gsc_match_opts_init(&mo);
	double *D1 = malloc(n * n * sizeof *D1), *D2 = malloc(n * n * sizeof *D2);
	require(D1 && D2);
	/* The exact matrix of the loaded store (the all-pairs loop itself is
	 * tested in test-retrieval). */
	struct gsc_matrix_opts xo;
	gsc_matrix_opts_init(&xo);
	xo.jobs = 2;
	xo.names = a->name;
	assert_eq(gsc_matrix(a->desc, n, &xo, D1, &e), 0);
	/* The dp cost is symmetric: D1 matched each pair once (i < j) and
	 * mirrored; Dd is every pair matched, the two within float rounding
	 * (of the DP's float sums over up to 2n cells: 2.5e-6 at most here
	 * with clang, 2.9e-7 with GCC).
	 * The prefiltered matrices below match every candidate pair: Dd. */
	double *Dd = malloc(n * n * sizeof *Dd);
	require(Dd);
	size_t bad = 0, near = 0;
	for (size_t i = 0; i < n; i++)
		for (size_t j = 0; j < n; j++) {
			Dd[i * n + j] = j == i ? 0 : fixture_cost(a->desc[i], a->desc[j], &mo, NULL);
			if (j > i)
				bad += D1[i * n + j] != Dd[i * n + j] || D1[j * n + i] != D1[i * n + j];
			else if (j < i)
				near += fabs(D1[i * n + j] - Dd[i * n + j]) > 2e-5 * (1 + Dd[i * n + j]);
		}
	assert_eq(bad, 0);
	assert_eq(near, 0);

	/* The prefiltered matrix: with every shape a candidate it is the full
	 * one; with 3 candidates each row has 3 finite others, equal to the
	 * full matrix there. */
	struct gsc_query_opts qo;
	gsc_query_opts_init(&qo);
	qo.candidates = n;
	for (size_t i = 0; i < n * n; i++)
		D2[i] = -1;
	assert_eq(gsc_matrix_prefiltered(ix, a, &qo, 2, D2, NULL, NULL), 0);
	check(!memcmp(Dd, D2, n * n * sizeof *Dd));
	/* Far more candidates than shapes: the same matrix (the candidate
	 * table is as wide as the store, not as the number asked for). */
	qo.candidates = 1000000;
	for (size_t i = 0; i < n * n; i++)
		D2[i] = -1;
	assert_eq(gsc_matrix_prefiltered(ix, a, &qo, 2, D2, NULL, NULL), 0);
	check(!memcmp(Dd, D2, n * n * sizeof *Dd));
	qo.candidates = 3;
	qo.top = 3;
	assert_eq(gsc_matrix_prefiltered(ix, a, &qo, 2, D2, NULL, NULL), 0);
	size_t rows_ok = 0;
	for (size_t i = 0; i < n; i++) {
		size_t finite = 0, same = 0;
		for (size_t j = 0; j < n; j++) {
			if (j == i || !isfinite(D2[i * n + j]))
				continue;
			finite++;
			same += D2[i * n + j] == Dd[i * n + j];
		}
		rows_ok += D2[i * n + i] == 0 && finite == 3 && same == 3;
	}
	assert_eq(rows_ok, n);

	struct gsc_eval ev;
	assert_eq(gsc_eval_matrix(D1, n, a->label, 2, &ev), 0);
	printf("small store matrix: top-1 %.3f, bull's eye %.3f\n", ev.top1, ev.bullseye);
	check(ev.top1 > 0.5);

	free(D1);
	free(Dd);
	free(D2);
	gsc_index_all_free(a);
	gsc_index_all_free(NULL);
	gsc_index_close(ix);
}

/* ---- 10. the neighbour graph and re-ranked queries -------------------- */

/* The ids and costs of row id of the stored graph, read with SQLite. */
static size_t
graph_row(const char *path, int64_t id, int64_t *nbr, double *cost, size_t cap)
{
	sqlite3 *db = NULL;
	sqlite3_stmt *st = NULL;
	size_t m = 0;
	require(sqlite3_open_v2(path, &db, SQLITE_OPEN_READONLY, NULL) == SQLITE_OK);
	require(sqlite3_prepare_v2(db, "SELECT nbrs FROM graph WHERE id = ?", -1, &st, NULL) ==
		SQLITE_OK);
	sqlite3_bind_int64(st, 1, id);
	if (sqlite3_step(st) == SQLITE_ROW) {
		const unsigned char *b = sqlite3_column_blob(st, 0);
		m = (size_t)sqlite3_column_bytes(st, 0) / 16;
		for (size_t r = 0; r < m && r < cap; r++) {
			uint64_t v = 0, c = 0;
			for (int k = 7; k >= 0; k--) {
				v = v << 8 | b[16 * r + (size_t)k];
				c = c << 8 | b[16 * r + 8 + (size_t)k];
			}
			nbr[r] = (int64_t)v;
			memcpy(&cost[r], &c, 8);
		}
	}
	sqlite3_finalize(st);
	sqlite3_close(db);
	return m;
}

static void
test_graph(void)
{
	char p[4096];
	tpath(p, "graph.gsc");
	const size_t n0 = 24;
	struct gsc_index *ix = open_ok(p, GSC_INDEX_CREATE, NULL);
	assert_eq(gsc_index_begin(ix), 0);
	for (size_t i = 0; i < n0; i++)
		assert_eq(put_shape(ix, &shapes[i], shapes[i].label), 0);
	assert_eq(gsc_index_commit(ix), 0);
	struct gsc_query_opts qo;
	gsc_query_opts_init(&qo);
	int present, usable;
	size_t rows;
	assert_eq(gsc_index_graph_state(ix, &qo, &present, &usable, &rows), 0);
	check(!present && !usable);

	/* Every row: what a query of the shape (itself left out) ranks
	 * first, with the same costs. */
	struct gsc_graph_stats st;
	assert_eq(gsc_index_graph_update(ix, &qo, 2, 0, NULL, NULL, &st), 0);
	assert_eq(st.rows, n0);
	assert_eq(st.computed, n0);
	assert_eq(gsc_index_graph_state(ix, &qo, &present, &usable, &rows), 0);
	check(present && usable && rows == n0);
	size_t k = qo.diffusion.k - 1, agree = 0;
	for (size_t i = 0; i < n0; i++) {
		struct gsc_query_opts q1 = qo;
		struct gsc_query_hit h[16];
		int64_t nbr[16];
		double cost[16];
		size_t nh;
		q1.top = k;
		q1.rerank = GSC_RERANK_NONE;
		q1.exclude = id_of(ix, shapes[i].name);
		assert_eq(gsc_query_run(ix, shapes[i].d, &q1, h, &nh), 0);
		size_t m = graph_row(p, q1.exclude, nbr, cost, 16);
		int same = m == k && nh == k;
		for (size_t r = 0; same && r < k; r++)
			same = nbr[r] == h[r].id && cost[r] == h[r].cost;
		agree += same;
	}
	assert_eq(agree, n0);

	/* Re-ranked queries: a score beside the full cost, best first. */
	struct gsc_query_hit h[5];
	size_t nh;
	qo.top = 5;
	assert_eq(gsc_query_run(ix, shapes[3].d, &qo, h, &nh), 0);
	assert_eq(nh, 5);
	check(!isnan(h[0].score) && h[0].id == id_of(ix, shapes[3].name));
	for (size_t r = 1; r < nh; r++)
		check(h[r].score <= h[r - 1].score && isfinite(h[r].cost));

	/* A write makes the graph stale: queries are plain (or refused when
	 * re-ranking is insisted on) until the update. */
	struct shp copy = shapes[3];
	snprintf(copy.name, sizeof copy.name, "copy-of-3");
	set_hash(copy.hash, 999, 1);
	assert_eq(put_shape(ix, &copy, copy.label), 0);
	assert_eq(gsc_index_graph_state(ix, &qo, &present, &usable, &rows), 0);
	check(present && !usable);
	assert_eq(gsc_query_run(ix, shapes[3].d, &qo, h, &nh), 0);
	check(isnan(h[0].score));
	qo.rerank = GSC_RERANK_DIFFUSION;
	assert_eq(gsc_query_run(ix, shapes[3].d, &qo, h, &nh), GSC_ESTALE);
	check(strstr(gsc_index_errmsg(ix), "gsc-index graph") != NULL);
	qo.rerank = GSC_RERANK_AUTO;
	/* The update computes the new row and offers the copy to its
	 * nearest: shape 3's list has it first (cost 0). */
	assert_eq(gsc_index_graph_update(ix, &qo, 2, 0, NULL, NULL, &st), 0);
	assert_eq(st.rows, n0 + 1);
	check(st.computed >= 1 && st.computed < n0 && st.offered >= 1);
	int64_t nbr[16], cid = id_of(ix, copy.name), id3 = id_of(ix, shapes[3].name);
	double cost[16];
	size_t m = graph_row(p, id3, nbr, cost, 16);
	check(m == k && (nbr[0] == cid || cost[0] == 0));
	int listed = 0;
	for (size_t r = 0; r < m; r++)
		listed |= nbr[r] == cid;
	check(listed);
	assert_eq(gsc_index_graph_state(ix, &qo, &present, &usable, &rows), 0);
	check(usable);

	/* A removal: every list that held it is computed again. */
	int64_t gone = id_of(ix, shapes[4].name);
	assert_eq(gsc_index_remove(ix, shapes[4].name), 0);
	assert_eq(gsc_index_graph_update(ix, &qo, 2, 0, NULL, NULL, &st), 0);
	assert_eq(st.rows, n0);
	check(st.removed == 1 && st.computed >= 1);
	size_t holders = 0;
	struct gsc_index_all *a = NULL;
	assert_eq(gsc_index_all_load(ix, &a), 0);
	for (size_t i = 0; i < a->n; i++) {
		m = graph_row(p, a->id[i], nbr, cost, 16);
		check(m == k);
		for (size_t r = 0; r < m; r++)
			holders += nbr[r] == gone;
	}
	assert_eq(holders, 0);
	gsc_index_all_free(a);
	/* Full: every row; other options: every row too. */
	assert_eq(gsc_index_graph_update(ix, &qo, 2, 1, NULL, NULL, &st), 0);
	assert_eq(st.computed, n0);
	assert_eq(gsc_index_graph_update(ix, &qo, 2, 0, NULL, NULL, &st), 0);
	assert_eq(st.computed, 0);
	struct gsc_query_opts q2 = qo;
	q2.diffusion.k = 6;
	assert_eq(gsc_index_graph_state(ix, &q2, &present, &usable, &rows), 0);
	check(present && !usable);
	/* A rebuild drops it (its costs were of the old descriptors). */
	assert_eq(gsc_index_rebuild(ix, &defaults, NULL, NULL), 0);
	assert_eq(gsc_index_graph_state(ix, &qo, &present, &usable, &rows), 0);
	check(!present);
	gsc_index_close(ix);
}

/* ---- 9. what the adversarial run found (issue 7) -------------------------- */

/* Compares a file's bytes with a copy taken before. */
static int
bytes_same(const char *path, const unsigned char *b0, size_t len0)
{
	size_t len;
	unsigned char *b = file_read(path, &len);
	int same = (b0 == NULL) == (b == NULL) && len == len0 && (!len || !memcmp(b, b0, len));
	free(b);
	return same;
}

/* Item 3: several processes creating one store at once all succeed, and
 * the store holds every one's shape; also from an empty file. */
static void
test_concurrent_create(void)
{
	enum { WRITERS = 4, TRIES = 6 };
	char p[4096];
	size_t ok = 0;
	for (int t = 0; t < 2 * TRIES; t++) {
		snprintf(p, sizeof p, "%s/race-%d.gsc", tmp_dir, t);
		if (t >= TRIES)
			file_write(p, "", 0); /* an empty file, as mktemp leaves */
		fflush(stdout);
		fflush(stderr);
		pid_t kid[WRITERS];
		for (int w = 0; w < WRITERS; w++) {
			kid[w] = fork();
			require(kid[w] >= 0);
			if (kid[w] == 0) {
				struct gsc_index *ix = NULL;
				struct gsc_err e;
				if (gsc_index_open(p, GSC_INDEX_CREATE, NULL, &ix, &e)) {
					fprintf(stderr, "  writer %d: %s\n", w, e.msg);
					_exit(1);
				}
				struct shp s = shapes[w];
				snprintf(s.name, sizeof s.name, "writer-%d", w);
				int rc = put_shape(ix, &s, s.label);
				if (rc)
					fprintf(stderr, "  writer %d: %s\n", w, gsc_index_errmsg(ix));
				gsc_index_close(ix);
				_exit(rc ? 2 : 0);
			}
		}
		int all = 1;
		for (int w = 0; w < WRITERS; w++) {
			int st = 0;
			require(waitpid(kid[w], &st, 0) == kid[w]);
			all &= WIFEXITED(st) && WEXITSTATUS(st) == 0;
		}
		struct gsc_index *ix = open_ok(p, GSC_INDEX_READONLY, NULL);
		all &= shape_count(ix) == WRITERS;
		gsc_index_close(ix);
		/* No temporary is left beside it. */
		DIR *d = opendir(tmp_dir);
		struct dirent *de;
		char base[64];
		snprintf(base, sizeof base, "race-%d.gsc.tmp", t);
		while (d && (de = readdir(d)))
			all &= strncmp(de->d_name, base, strlen(base)) != 0;
		closedir(d);
		ok += all;
	}
	printf("concurrent creation: %zu of %d tries with %d writers complete\n", ok,
	       2 * TRIES, WRITERS);
	assert_eq(ok, 2 * TRIES);
}

/* Runs sql on path in a child that exits without closing the database, so
 * that a WAL database keeps a -wal holding what its main file lacks (what
 * a killed writer leaves). */
static void
sql_run_killed(const char *path, const char *sql)
{
	fflush(stdout);
	fflush(stderr);
	pid_t pid = fork();
	require(pid >= 0);
	if (pid == 0) {
		sqlite3 *db;
		if (sqlite3_open(path, &db) || sqlite3_exec(db, sql, NULL, NULL, NULL))
			_exit(1);
		_exit(0); /* no close: no checkpoint */
	}
	int st = 0;
	require(waitpid(pid, &st, 0) == pid && WIFEXITED(st) && WEXITSTATUS(st) == 0);
}

/* A store whose creation is still only in its -wal (what a gsc that set
 * WAL mode before creating the schema left when killed). */
static void
wal_only_store(const char *p)
{
	char sql[2048], params[1024];
	gsc_desc_opts_format(&defaults, params, sizeof params);
	snprintf(sql, sizeof sql,
		 "PRAGMA journal_mode = WAL; PRAGMA wal_autocheckpoint = 0; BEGIN;"
		 "CREATE TABLE meta(key TEXT PRIMARY KEY, value TEXT NOT NULL);"
		 "CREATE TABLE shape(id INTEGER PRIMARY KEY, name TEXT NOT NULL UNIQUE,"
		 " path TEXT NOT NULL, label TEXT, hash BLOB NOT NULL,"
		 " contour BLOB NOT NULL, desc BLOB NOT NULL, pooled BLOB NOT NULL,"
		 " added INTEGER NOT NULL);"
		 "PRAGMA application_id = 1196639025; PRAGMA user_version = 1;"
		 "INSERT INTO meta VALUES ('params', '%s'), ('generation', '1'),"
		 " ('pooled_dim', '%zu'); COMMIT;",
		 params, gsc_desc_pool_dim(shapes[0].d));
	sql_run_killed(p, sql);
}

/* Items 4 and 15: refusals that leave every byte as it was, and stores of
 * other versions. */
static void
test_refusals(void)
{
	char p[4096], w[4200], m[4200];
	const unsigned ro = GSC_INDEX_READONLY, cr = GSC_INDEX_CREATE;

	/* A foreign WAL database whose -wal holds data the main file lacks:
	 * refused with none of the three files changed. */
	tpath(p, "foreign-live.db");
	sql_run_killed(p, "PRAGMA journal_mode = WAL; PRAGMA wal_autocheckpoint = 0;"
			  "CREATE TABLE photo(file TEXT); INSERT INTO photo VALUES ('a.jpg');"
			  "PRAGMA application_id = 7;");
	snprintf(w, sizeof w, "%s-wal", p);
	snprintf(m, sizeof m, "%s-shm", p);
	size_t l0, l1, l2;
	unsigned char *b0 = file_read(p, &l0), *b1 = file_read(w, &l1), *b2 = file_read(m, &l2);
	require(b1 && l1 > 0);
	refused("foreign database with a live WAL", p, 0, NULL, GSC_ESCHEMA, "0x7");
	refused("foreign database with a live WAL, read-only", p, ro, NULL, GSC_ESCHEMA, NULL);
	refused("foreign database with a live WAL, create", p, cr, NULL, GSC_ESCHEMA, NULL);
	check(bytes_same(p, b0, l0) && bytes_same(w, b1, l1) && bytes_same(m, b2, l2));
	free(b0);
	free(b1);
	free(b2);

	/* A store whose creation sits in its -wal only is a store. */
	tpath(p, "wal-only.gsc");
	wal_only_store(p);
	b0 = file_read(p, &l0);
	require(b0 && l0 >= 100 && b0[68] == 0); /* no application id in the main file */
	free(b0);
	struct gsc_index *ix = open_ok(p, ro, NULL);
	assert_eq(shape_count(ix), 0);
	gsc_index_close(ix);
	ix = open_ok(p, 0, &defaults);
	assert_eq(put_shape(ix, &shapes[0], NULL), 0);
	gsc_index_close(ix);

	/* Damaged meta: refused by readers and writers before anything is
	 * done (remove used to delete the row, then fail on the bump). */
	static const struct {
		const char *what, *sql, *names;
	} meta[] = {
		{"no generation", "DELETE FROM meta WHERE key = 'generation';", "generation"},
		{"generation not a number", "UPDATE meta SET value = '12abc' WHERE key = 'generation';",
		 "generation"},
		{"generation 0", "UPDATE meta SET value = '0' WHERE key = 'generation';", "generation"},
		{"no pooled_dim", "DELETE FROM meta WHERE key = 'pooled_dim';", "pooled_dim"},
		{"pooled_dim wrong", "UPDATE meta SET value = '7' WHERE key = 'pooled_dim';", "pooled_dim"},
		{"points -1", "UPDATE meta SET value = replace(value, 'points=100', 'points=-1') WHERE key = 'params';",
		 "points"},
	};
	for (size_t k = 0; k < sizeof meta / sizeof meta[0]; k++) {
		snprintf(p, sizeof p, "%s/meta-%zu.gsc", tmp_dir, k);
		ix = open_ok(p, cr, NULL);
		assert_eq(put_shape(ix, &shapes[1], NULL), 0);
		gsc_index_close(ix);
		sql_run(p, meta[k].sql);
		refused(meta[k].what, p, 0, NULL, GSC_ESCHEMA, meta[k].names);
		refused(meta[k].what, p, ro, NULL, GSC_ESCHEMA, meta[k].names);
	}

	/* Item 15: a key the text lacks takes its first-version value; a key
	 * this gsc does not know, or a newer version, is refused as newer. */
	tpath(p, "old-params.gsc");
	ix = open_ok(p, cr, NULL);
	assert_eq(put_shape(ix, &shapes[2], NULL), 0);
	gsc_index_close(ix);
	sql_run(p, "UPDATE meta SET value = replace(value, ' form=two-sided', '') WHERE key = 'params';");
	ix = open_ok(p, 0, &defaults);
	struct gsc_desc_opts got;
	gsc_index_params(ix, &got);
	assert_eq(got.form, GSC_FORM_TWOSIDED);
	assert_eq(got.n_bins, 8);
	gsc_index_close(ix);
	tpath(p, "new-params.gsc");
	ix = open_ok(p, cr, NULL);
	gsc_index_close(ix);
	sql_run(p, "UPDATE meta SET value = value || ' quant=8' WHERE key = 'params';");
	refused("unknown parameter", p, 0, NULL, GSC_ESCHEMA, "newer gsc");
	refused("unknown parameter, read-only", p, ro, NULL, GSC_ESCHEMA, "quant");

	/* A store whose integrity check fails: a writer refuses it whole, a
	 * reader may still read it.  The shape-name index is pointed at the
	 * table's own pages. */
	tpath(p, "broken.gsc");
	ix = open_ok(p, cr, NULL);
	for (size_t i = 0; i < 4; i++)
		assert_eq(put_shape(ix, &shapes[i], NULL), 0);
	gsc_index_close(ix);
	sql_run(p, "PRAGMA writable_schema = ON;"
		   "UPDATE sqlite_schema SET rootpage = (SELECT rootpage FROM sqlite_schema"
		   " WHERE name = 'meta') WHERE name = 'sqlite_autoindex_shape_1';");
	refused("integrity check fails", p, 0, NULL, GSC_ESCHEMA, "integrity");
	ix = open_ok(p, ro, NULL);
	gsc_index_close(ix);
}

/* Flips the float at byte offset `at` of column col of shape name to the
 * bit pattern hex (8 hex digits, little-endian bytes). */
static void
blob_poke(const char *path, const char *col, const char *name, size_t at, const char *hex)
{
	char sql[512];
	snprintf(sql, sizeof sql,
		 "UPDATE shape SET %s = substr(%s, 1, %zu) || x'%s' || substr(%s, %zu)"
		 " WHERE name = '%s';",
		 col, col, at, hex, col, at + 5, name);
	sql_run(path, sql);
}

/* Item 6: one non-finite float anywhere in a stored descriptor, contour
 * or pooled vector is reported with the shape's name and the remedy,
 * never reaches the matching; rebuild repairs descriptors. */
static void
test_damaged_rows(void)
{
	char p[4096];
	struct gsc_query_opts qo;
	struct gsc_query_hit h[5];
	size_t nh;
	gsc_query_opts_init(&qo);
	qo.exact = 1;
	const size_t n = shapes[3].d->n, dim = shapes[3].d->dim;
	/* desc BLOB: perimeter (f64 at 16), a point, an arc position, a
	 * value; NaN, +inf and -inf. */
	const struct {
		size_t at;
		const char *hex;
	} hit[] = {
		{16, "000000000000F87F"}, {24 + 8 * 7, "0000807F"}, {24 + 8 * n + 4 * 9, "0000C07F"},
		{24 + 12 * n + 4 * (3 * dim + 5), "0000807F"},
		{24 + 12 * n + 4 * (n * dim - 1), "000080FF"},
	};
	for (size_t k = 0; k < sizeof hit / sizeof hit[0]; k++) {
		snprintf(p, sizeof p, "%s/damaged-%zu.gsc", tmp_dir, k);
		struct gsc_index *ix = open_ok(p, GSC_INDEX_CREATE, NULL);
		for (size_t i = 0; i < 6; i++)
			assert_eq(put_shape(ix, &shapes[i], NULL), 0);
		gsc_index_close(ix);
		if (k == 0) {
			/* (the perimeter is 8 bytes) */
			char sql[512];
			snprintf(sql, sizeof sql,
				 "UPDATE shape SET desc = substr(desc, 1, 16) || x'%s' ||"
				 " substr(desc, 25) WHERE name = '%s';",
				 hit[k].hex, shapes[3].name);
			sql_run(p, sql);
		} else {
			blob_poke(p, "desc", shapes[3].name, hit[k].at, hit[k].hex);
		}
		ix = open_ok(p, GSC_INDEX_READONLY, NULL);
		assert_eq(gsc_query_run(ix, shapes[0].d, &qo, h, &nh), GSC_EFORMAT);
		check(strstr(gsc_index_errmsg(ix), shapes[3].name) != NULL);
		check(strstr(gsc_index_errmsg(ix), "rebuild") != NULL);
		struct gsc_index_all *a = NULL;
		assert_eq(gsc_index_all_load(ix, &a), GSC_EFORMAT);
		check(a == NULL);
		struct gsc_index_shape *sh = NULL;
		assert_eq(gsc_index_get(ix, shapes[3].name, GSC_GET_DESC, &sh), GSC_EFORMAT);
		gsc_index_close(ix);
		/* rebuild recomputes the descriptors from the contours. */
		ix = open_ok(p, 0, NULL);
		assert_eq(gsc_index_rebuild(ix, &defaults, NULL, NULL), 0);
		assert_eq(gsc_query_run(ix, shapes[3].d, &qo, h, &nh), 0);
		assert_eq(nh, 5);
		assert_near(h[0].cost, 0, 1e-9);
		gsc_index_close(ix);
	}

	/* A damaged pooled vector: the check a writer runs first names it. */
	tpath(p, "damaged-pooled.gsc");
	struct gsc_index *ix = open_ok(p, GSC_INDEX_CREATE, NULL);
	for (size_t i = 0; i < 6; i++)
		assert_eq(put_shape(ix, &shapes[i], NULL), 0);
	assert_eq(gsc_index_check(ix), 0);
	gsc_index_close(ix);
	blob_poke(p, "pooled", shapes[2].name, 8, "0000C07F");
	ix = open_ok(p, 0, NULL);
	assert_eq(gsc_index_check(ix), GSC_EFORMAT);
	check(strstr(gsc_index_errmsg(ix), shapes[2].name) != NULL);
	qo.exact = 0;
	assert_eq(gsc_query_run(ix, shapes[0].d, &qo, h, &nh), GSC_EFORMAT);
	assert_eq(gsc_index_rebuild(ix, &defaults, NULL, NULL), 0);
	assert_eq(gsc_index_check(ix), 0);
	assert_eq(gsc_query_run(ix, shapes[2].d, &qo, h, &nh), 0);
	gsc_index_close(ix);

	/* A damaged contour: rebuild refuses, naming the shape and what to
	 * do, and changes nothing. */
	blob_poke(p, "contour", shapes[4].name, 12 + 8 * 3, "0000C07F");
	size_t len;
	unsigned char *b = file_read(p, &len);
	ix = open_ok(p, 0, NULL);
	assert_eq(gsc_index_rebuild(ix, &defaults, NULL, NULL), GSC_EFORMAT);
	check(strstr(gsc_index_errmsg(ix), shapes[4].name) != NULL);
	check(strstr(gsc_index_errmsg(ix), "remove") != NULL);
	assert_eq(gsc_index_remove(ix, shapes[4].name), 0);
	assert_eq(gsc_index_rebuild(ix, &defaults, NULL, NULL), 0);
	gsc_index_close(ix);
	check(!bytes_same(p, b, len));
	free(b);
}

/* Item 5: queries during rebuilds by another process, each in one read
 * snapshot: the parameters they compute the query with are those of the
 * descriptors they are matched against, always.  A writer whose handle
 * predates a rebuild is told so instead of storing stale descriptors. */
static void
test_snapshot(void)
{
	char p[4096];
	tpath(p, "rebuilt.gsc");
	struct gsc_index *ix = open_ok(p, GSC_INDEX_CREATE, NULL);
	for (size_t i = 0; i < 12; i++)
		assert_eq(put_shape(ix, &shapes[i], NULL), 0);
	gsc_index_close(ix);
	struct gsc_desc_opts o6 = defaults;
	o6.n_bins = 6;
	fflush(stdout);
	fflush(stderr);
	pid_t pid = fork();
	require(pid >= 0);
	if (pid == 0) {
		struct gsc_index *w = NULL;
		if (gsc_index_open(p, 0, NULL, &w, NULL))
			_exit(1);
		for (int k = 0; k < 30; k++)
			if (gsc_index_rebuild(w, k % 2 ? &defaults : &o6, NULL, NULL))
				_exit(2);
		gsc_index_close(w);
		_exit(0);
	}
	struct gsc_query_opts qo;
	gsc_query_opts_init(&qo);
	qo.top = 3;
	size_t queries = 0, failures = 0, seen6 = 0;
	int st = 0;
	ix = open_ok(p, GSC_INDEX_READONLY, NULL);
	while (waitpid(pid, &st, WNOHANG) == 0) {
		struct gsc_desc_opts now;
		struct gsc_desc *q = NULL;
		struct gsc_query_hit h[3];
		size_t nh;
		int rc = gsc_index_read_begin(ix);
		gsc_index_params(ix, &now);
		seen6 += now.n_bins == 6;
		if (!rc)
			rc = gsc_desc_compute(shapes[5].c, &now, &q, NULL);
		if (!rc)
			rc = gsc_query_run(ix, q, &qo, h, &nh);
		if (rc)
			fprintf(stderr, "  snapshot query: %s\n", gsc_index_errmsg(ix));
		gsc_index_read_end(ix);
		gsc_desc_free(q);
		failures += rc != 0;
		queries++;
	}
	gsc_index_close(ix);
	check(WIFEXITED(st) && WEXITSTATUS(st) == 0);
	printf("queries during rebuilds: %zu, %zu failed, %zu saw the other parameters\n",
	       queries, failures, seen6);
	assert_eq(failures, 0);

	/* A writer opened before a rebuild by another handle. */
	struct gsc_index *a = open_ok(p, 0, NULL), *b = open_ok(p, 0, NULL);
	struct gsc_desc_opts pa;
	gsc_index_params(a, &pa);
	assert_eq(gsc_index_rebuild(b, pa.n_bins == 6 ? &defaults : &o6, NULL, NULL), 0);
	gsc_index_close(b);
	assert_eq(gsc_index_begin(a), GSC_ESTALE);
	check(strstr(gsc_index_errmsg(a), "rebuild") != NULL);
	/* The handle has the new parameters now: a descriptor of the old
	 * ones is refused. */
	struct shp s = shapes[20];
	assert_eq(put_shape(a, &s, NULL), GSC_EPARAM);
	gsc_index_close(a);
}

/* Item 13: a store in a folder its reader cannot write (a read-only
 * mount, another user's store) is read, immutable; a writer is told. */
static void
test_readonly(void)
{
	char dir[4096], p[4200];
	tpath(dir, "ro");
	require(mkdir(dir, 0755) == 0);
	snprintf(p, sizeof p, "%s/s.gsc", dir);
	struct gsc_index *ix = open_ok(p, GSC_INDEX_CREATE, NULL);
	for (size_t i = 0; i < 6; i++)
		assert_eq(put_shape(ix, &shapes[i], NULL), 0);
	gsc_index_close(ix);
	check(!sidecar_exists(p, "-wal") && !sidecar_exists(p, "-shm"));
	require(chmod(p, 0444) == 0 && chmod(dir, 0555) == 0 && chmod(tmp_dir, 0755) == 0);
	fflush(stdout);
	fflush(stderr);
	pid_t pid = fork();
	require(pid >= 0);
	if (pid == 0) {
		/* As root, permissions do not bind: become nobody. */
		if (geteuid() == 0 && (setgid(65534) || setuid(65534)))
			_exit(9);
		struct gsc_index *r = NULL;
		struct gsc_err e;
		if (gsc_index_open(p, GSC_INDEX_READONLY, NULL, &r, &e)) {
			fprintf(stderr, "  read-only open: %s\n", e.msg);
			_exit(1);
		}
		struct gsc_index_info in;
		struct gsc_query_opts qo;
		struct gsc_query_hit h[5];
		size_t nh;
		gsc_query_opts_init(&qo);
		if (gsc_index_info(r, &in) || in.shapes != 6 ||
		    gsc_query_run(r, shapes[1].d, &qo, h, &nh) || nh != 5) {
			fprintf(stderr, "  read-only reads: %s\n", gsc_index_errmsg(r));
			_exit(2);
		}
		gsc_index_close(r);
		int rc = gsc_index_open(p, 0, NULL, &r, &e);
		if (rc != GSC_EIO || !strstr(e.msg, "read-only")) {
			fprintf(stderr, "  read-only write open gave %d: %s\n", rc, e.msg);
			_exit(3);
		}
		_exit(0);
	}
	int st = 0;
	require(waitpid(pid, &st, 0) == pid);
	check(WIFEXITED(st) && WEXITSTATUS(st) == 0);
	if (WIFEXITED(st) && WEXITSTATUS(st))
		fprintf(stderr, "  read-only child exited %d\n", WEXITSTATUS(st));
	check(!sidecar_exists(p, "-wal") && !sidecar_exists(p, "-shm"));
	require(chmod(dir, 0755) == 0 && chmod(tmp_dir, 0700) == 0);
	unlink(p);
	rmdir(dir);
}

/* ---- sharding ---------------------------------------------------------------- */

/* The shard rule is part of the on-disk contract (a store built with
 * build --shard must stay the shard of its names): golden values.  That of
 * the empty name is the published XXH3-64 of empty input,
 * 0x2D06800538D394C2, mod n; the others were recorded when the rule was
 * made (2026-12-21). */
static void
test_shard_rule(void)
{
	check(gsc_index_shard_of("", 3) == (unsigned)(0x2D06800538D394C2ull % 3));
	check(gsc_index_shard_of("", 1024) == (unsigned)(0x2D06800538D394C2ull % 1024));
	check(gsc_index_shard_of("", 7) == (unsigned)(0x2D06800538D394C2ull % 7));
	check(gsc_index_shard_of("hand-1.png", 3) == 2);
	check(gsc_index_shard_of("star-12.png", 3) == 0);
	check(gsc_index_shard_of("sub/dir/L-3.png", 3) == 2);
	check(gsc_index_shard_of("hand-1.png", 1024) == 606);
	check(gsc_index_shard_of("star-12.png", 1024) == 361);
	check(gsc_index_shard_of("sub/dir/L-3.png", 1024) == 427);
	check(gsc_index_shard_of("hand-1.png", 1) == 0);
	/* Spread: 3000 names over 3 shards, each within 10% of a third. */
	size_t count[3] = {0};
	for (int i = 0; i < 3000; i++) {
		char name[32];
		snprintf(name, sizeof name, "shape-%d.png", i);
		unsigned k = gsc_index_shard_of(name, 3);
		require(k < 3);
		count[k]++;
	}
	for (int k = 0; k < 3; k++)
		check(count[k] > 900 && count[k] < 1100);
	char buf[64];
	check(gsc_index_shard_path("out", 2, 5, buf, sizeof buf) == 0 &&
	      !strcmp(buf, "out/shard-2-of-5.db"));
	check(gsc_index_shard_path("out//", 0, 2, buf, sizeof buf) == 0 &&
	      !strcmp(buf, "out/shard-0-of-2.db"));
	check(gsc_index_shard_path("/", 0, 2, buf, sizeof buf) == 0 &&
	      !strcmp(buf, "/shard-0-of-2.db"));
	check(gsc_index_shard_path("a-folder-name-far-too-long-for-the-buffer", 0, 2, buf,
				   16) == GSC_EINVAL);
}

/* ---- main ------------------------------------------------------------------ */

/* ---- a shard another process holds: the wire (wire.c) ------------------ */

/* A link that answers in this process, through gsc_shard_server_answer
 * on a handle of its own: every byte goes through the wire's codecs. */
struct loop_link {
	struct gsc_shard_server *srv;
	void *ans;
	size_t alen;
	size_t sent;
};

static int
loop_send(void *ctx, const void *msg, size_t len, struct gsc_err *err)
{
	struct loop_link *l = ctx;
	(void)err;
	free(l->ans);
	l->sent += len;
	return gsc_shard_server_answer(l->srv, msg, len, &l->ans, &l->alen);
}

static int
loop_recv(void *ctx, void **msg, size_t *len, struct gsc_err *err)
{
	struct loop_link *l = ctx;
	(void)err;
	*msg = l->ans;
	*len = l->alen;
	l->ans = NULL;
	return 0;
}

/* The answer to the request bytes b (len of them) for op, decoded: its
 * rc (a failure of the request is an answer too, never a crash). */
static int
wire_answer_rc(struct gsc_shard_server *srv, const void *b, size_t len, int op)
{
	void *ans = NULL;
	size_t alen = 0;
	struct ix_shard_ans a = {0};
	struct gsc_err e;
	assert_eq(gsc_shard_server_answer(srv, b, len, &ans, &alen), 0);
	int rc = ix_shard_ans_decode(ans, alen, op, &a, &e);
	if (!rc)
		rc = a.rc;
	ix_shard_ans_clear(&a);
	free(ans);
	return rc;
}

static void
test_shard_wire(uint64_t seed)
{
	char p[4096];
	tpath(p, "wire.gsc");
	struct gsc_index *ix = open_ok(p, GSC_INDEX_CREATE, NULL), *other = NULL;
	struct gsc_err e;
	assert_eq(gsc_index_begin(ix), 0);
	for (size_t i = 0; i < n_shapes; i++)
		assert_eq(put_shape(ix, &shapes[i], shapes[i].label), 0);
	assert_eq(gsc_index_commit(ix), 0);
	require(gsc_index_open(p, GSC_INDEX_READONLY, NULL, &other, &e) == 0);
	struct loop_link l = {.srv = gsc_shard_server_new(other, NULL)};
	require(l.srv != NULL);
	struct gsc_shard_link link = {loop_send, loop_recv, &l};
	struct gsc_shard linked = {.link = &link, .what = "linked"};

	/* The store through the wire answers as the store itself: by shape
	 * and by name, through the prefilter and exactly, names and costs to
	 * the bit. */
	for (int exact = 0; exact < 2; exact++)
		for (size_t i = 0; i < n_shapes; i += 5) {
			struct gsc_query_opts o;
			struct gsc_query_result a, b;
			gsc_query_opts_init(&o);
			o.top = 5;
			o.candidates = 12;
			o.refine = 6;
			o.exact = exact;
			o.rerank = GSC_RERANK_NONE;
			const char *name = i % 2 ? shapes[i].name : NULL;
			assert_eq(gsc_query_shape(ix, name ? NULL : shapes[i].c, name, NULL, &o,
						  GSC_GET_CONTOUR, &a), 0);
			int rc = gsc_query_collection(&linked, 1, name ? NULL : shapes[i].c, name, NULL,
						      &o, GSC_GET_CONTOUR, &b, &e);
			if (rc)
				fprintf(stderr, "linked query: %s\n", e.msg);
			assert_eq(rc, 0);
			assert_eq(a.n, b.n);
			for (size_t h = 0; h < a.n && h < b.n; h++) {
				check(!strcmp(a.shapes[h]->name, b.shapes[h]->name));
				check(a.hits[h].cost == b.hits[h].cost);
				check(a.hits[h].prefilter == b.hits[h].prefilter);
				check(b.shapes[h]->contour && b.shapes[h]->contour->n ==
								  a.shapes[h]->contour->n);
			}
			gsc_query_result_free(&a);
			gsc_query_result_free(&b);
		}
	check(l.sent > 0);

	/* Damaged requests get an answer that says so. */
	struct gsc_shard_server *srv = gsc_shard_server_new(other, NULL);
	require(srv != NULL);
	struct ix_shard_req q = {.op = IX_SH_BEGIN};
	unsigned char *b = NULL;
	size_t len = 0;
	/* A request before the query began, and one with no descriptor. */
	q.op = IX_SH_CANDS;
	q.k = 5;
	require(ix_shard_req_encode(&q, &b, &len) == 0);
	assert_eq(wire_answer_rc(srv, b, len, IX_SH_CANDS), GSC_EINVAL);
	free(b);
	q.op = IX_SH_QUERY;
	require(ix_shard_req_encode(&q, &b, &len) == 0);
	assert_eq(wire_answer_rc(srv, b, len, IX_SH_QUERY), GSC_EFORMAT);
	free(b);
	/* A count past every bound. */
	q.op = IX_SH_COSTS;
	q.k = (size_t)1 << 61;
	require(ix_shard_req_encode(&q, &b, &len) == 0);
	assert_eq(wire_answer_rc(srv, b, len, IX_SH_COSTS), GSC_EFORMAT);
	free(b);
	/* A query's request cut short anywhere, or with a byte changed. */
	q = (struct ix_shard_req){.op = IX_SH_QUERY, .q = shapes[0].d};
	require(ix_shard_req_encode(&q, &b, &len) == 0);
	for (size_t cut = 0; cut < len; cut += 1 + cut / 4)
		check(wire_answer_rc(srv, b, cut, IX_SH_QUERY) != 0);
	rng_state = seed;
	for (int t = 0; t < 200; t++) {
		unsigned char *d = malloc(len);
		require(d != NULL);
		memcpy(d, b, len);
		d[rng_next() % len] ^= (unsigned char)(1 + rng_next() % 255);
		(void)wire_answer_rc(srv, d, len, IX_SH_QUERY); /* answered, whatever it says */
		free(d);
	}
	free(b);
	/* Damaged answers are refused on the asking side. */
	q = (struct ix_shard_req){.op = IX_SH_BEGIN};
	require(ix_shard_req_encode(&q, &b, &len) == 0);
	void *ans = NULL;
	size_t alen = 0;
	assert_eq(gsc_shard_server_answer(srv, b, len, &ans, &alen), 0);
	free(b);
	struct ix_shard_ans a = {0};
	assert_eq(ix_shard_ans_decode(ans, alen, IX_SH_BEGIN, &a, &e), 0);
	assert_eq(a.rc, 0);
	ix_shard_ans_clear(&a);
	for (size_t cut = 0; cut < alen; cut++)
		check(ix_shard_ans_decode(ans, cut, IX_SH_BEGIN, &a, &e) != 0);
	check(ix_shard_ans_decode(ans, alen, IX_SH_CANDS, &a, &e) != 0); /* another op's */
	free(ans);
	gsc_shard_server_free(srv);
	gsc_shard_server_free(l.srv);
	free(l.ans);
	gsc_index_close(other);
	gsc_index_close(ix);
}

int
main(int argc, char **argv)
{
	uint64_t seed = test_seed(argc, argv,
				  (uint64_t)time(NULL) ^ ((uint64_t)getpid() << 16));
	rng_state = seed;

	const char *tmp = getenv("TMPDIR");
	snprintf(tmp_dir, sizeof tmp_dir, "%s/gsc-test-index-XXXXXX",
		 tmp && *tmp ? tmp : "/tmp");
	require(mkdtemp(tmp_dir));
	/* Also on a failed require(); the crash child leaves by a signal. */
	atexit(tmp_remove);

	gsc_desc_opts_init(&defaults);
	test_shard_rule();
	test_blobs();
	test_blob_v2();
	test_blob_compact();
	shapes_make();
	require(n_shapes >= 30);
	test_hash_file();
	test_store();
	test_schema();
	test_rebuild();
	test_pooling_layout();
	test_schema_v1();
	test_query_small();
	test_shard_wire(seed);
	test_query_flann();
	test_concurrency();
	test_crash();
	test_matrix();
	test_graph();
	test_concurrent_create();
	test_refusals();
	test_damaged_rows();
	test_snapshot();
	test_readonly();
	test_ingest();
	test_ingest_ext();

	for (size_t i = 0; i < n_shapes; i++) {
		gsc_contour_free(shapes[i].c);
		gsc_desc_free(shapes[i].d);
	}
	tmp_remove();
	check(!file_exists(tmp_dir));
	return test_exit();
}
