/* test-retrieval.c: the retrieval module of core: the all-pairs matrix
 * (every pair equals its own gsc_match, any number of threads, progress
 * and cancelling, the prefiltered form with its cascade) and the scores of
 * a matrix (rank counts, bull's eye, top-1, mean average precision) on
 * matrices worked out by hand. */
#include "fixture.h"


static void
test_eval(void)
{
	/* Six shapes: a a a b b and one unlabelled.  Row i: distances from
	 * query i; the diagonal is 0 and must not count as a hit. */
	const double I = INFINITY;
	static char la[] = "a", lb[] = "b";
	char *label[6] = {la, la, la, lb, lb, NULL};
	double D[36] = {
		0, 1, 5, 2, 3, 4, /* 1(a) 3 4 5 2(a): hit at ranks 1 and 5 */
		3, 0, I, 1, 2, I, /* 3 4 0(a) 2(a, inf) 5(inf): hit at rank 3 only */
		I, I, 0, I, I, I, /* all infinite: nothing */
		2, 2, 7, 0, 2, 0.5, /* 5 0 1 4(b) 2: ties by index, hit at rank 4 */
		1, 2, 3, 0.1, 0, 4, /* 3(b) first */
		1, 2, 3, 4, 5, 0, /* unlabelled: a class of its own */
	};
	struct gsc_eval ev;
	assert_eq(gsc_eval_matrix(D, 6, label, 4, &ev), 0);
	assert_eq(ev.ranks, 4);
	assert_eq(ev.queries, 6);
	assert_eq(ev.counts[0], 2); /* rows 0 and 4 */
	assert_eq(ev.counts[1], 0);
	assert_eq(ev.counts[2], 1); /* row 1 */
	assert_eq(ev.counts[3], 1); /* row 3 */
	assert_eq(ev.sum, 4);
	assert_near(ev.top1, 2.0 / 6, 1e-12);
	/* Bull's eye: window 2 x class size, self included.
	 * row 0: class 3, window 6: self + ranks 1 and 5 = 3 of 3
	 * row 1: 3, window 6: self + rank 3 (rank 4 is inf) = 2 of 3
	 * row 2: 3, self only = 1 of 3
	 * row 3: class 2, window 4: self + none in ranks 1..3 = 1 of 2
	 * row 4: 2, window 4: self + rank 1 = 2 of 2
	 * row 5: 1, window 2: self = 1 of 1 */
	assert_near(ev.bullseye, 10.0 / 14, 1e-12);
	/* Mean average precision over the five queries with a classmate:
	 * row 0 hits at ranks 1 and 5: (1/1 + 2/5) / 2; row 1 at rank 3 only
	 * (rank 4 is infinite): (1/3) / 2; row 2 none; row 3 at rank 4: 1/4;
	 * row 4 at rank 1: 1. */
	assert_near(ev.map, (0.7 + 1.0 / 6 + 0 + 0.25 + 1) / 5, 1e-12);

	assert_eq(gsc_eval_matrix(D, 6, label, 6, &ev), 0);
	assert_eq(ev.counts[4], 1); /* row 0, rank 5 */
	assert_eq(ev.counts[5], 0); /* only 5 others */
	assert_eq(ev.sum, 5);
	assert_eq(gsc_eval_matrix(D, 6, label, 1000, &ev), 0);
	assert_eq(ev.ranks, 64);
	assert_eq(ev.sum, 5);

	/* Every entry infinite: no hit anywhere, bull's eye only the selves. */
	double Z[36];
	for (size_t i = 0; i < 36; i++)
		Z[i] = i % 7 ? I : 0;
	assert_eq(gsc_eval_matrix(Z, 6, label, 5, &ev), 0);
	assert_eq(ev.sum, 0);
	assert_eq(ev.top1, 0);
	assert_near(ev.bullseye, 6.0 / 14, 1e-12);

	assert_eq(gsc_eval_matrix(D, 1, label, 4, &ev), 0);
	assert_eq(ev.queries, 1);
	assert_eq(ev.sum, 0);
}


struct prog {
	size_t calls, last, total, cancel_at;
};

static int
prog_cb(size_t done, size_t total, void *ctx)
{
	struct prog *p = ctx;
	p->calls++;
	if (done > p->last)
		p->last = done;
	p->total = total;
	return p->cancel_at && done >= p->cancel_at;
}

/* Default descriptors of the generated shapes names[0..n), the i-th
 * rotated by i x step degrees. */
static void
shape_descs(const char *const *names, size_t n, double step, struct gsc_desc **d)
{
	struct gsc_desc_opts o;
	gsc_desc_opts_init(&o);
	for (size_t i = 0; i < n; i++) {
		struct gsc_contour *c = fixture_shape(names[i], step * (double)i, 1, 256, 256, 0, NULL);
		d[i] = fixture_desc(c, &o);
		gsc_contour_free(c);
	}
}

static void
test_matrix(void)
{
	static const char *const names[] = {"L", "L-bent", "star", "hand", "hand-bent",
					    "fish", "cross", "heart", "mushroom"};
	enum { N = sizeof names / sizeof names[0] };
	struct gsc_desc *d[N];
	struct gsc_err e;
	shape_descs(names, N, 30.0, d);
	struct gsc_matrix_opts mo;
	gsc_matrix_opts_init(&mo);
	double D1[N * N], D2[N * N], D3[N * N];
	struct prog pr = {0};
	mo.jobs = 1;
	mo.progress = prog_cb;
	mo.ctx = &pr;
	assert_eq(gsc_matrix(d, N, &mo, D1, &e), 0);
	assert_eq(pr.calls, N);
	assert_eq(pr.last, N);
	assert_eq(pr.total, N);
	mo.jobs = 3;
	mo.progress = NULL;
	assert_eq(gsc_matrix(d, N, &mo, D2, &e), 0);
	check(!memcmp(D1, D2, sizeof D1));
	/* The dp cost is symmetric: each pair matched once (i < j), the
	 * lower triangle mirrored, within float rounding of matching it (the
	 * DP's float sums: test-index). */
	size_t bad = 0, near = 0;
	double Dd[N * N];
	for (size_t i = 0; i < N; i++) {
		bad += D1[i * N + i] != 0;
		Dd[i * N + i] = 0;
		for (size_t j = 0; j < N; j++)
			if (j != i) {
				double c = fixture_cost(d[i], d[j], &mo.match, NULL);
				Dd[i * N + j] = c;
				bad += !(c > 0) || D1[i * N + j] != D1[j * N + i];
				if (j > i)
					bad += D1[i * N + j] != c;
				else
					near += fabs(D1[i * N + j] - c) > 2e-5 * (1 + c);
			}
	}
	assert_eq(bad, 0);
	assert_eq(near, 0);
	/* Cancelled: GSC_EINTR, a message. */
	struct prog pc = {.cancel_at = 3};
	mo.jobs = 1;
	mo.progress = prog_cb;
	mo.ctx = &pc;
	assert_eq(gsc_matrix(d, N, &mo, D2, &e), GSC_EINTR);
	check(pc.calls >= 3 && pc.calls < N);
	mo.progress = NULL;
	/* A bad option: refused, with the range. */
	mo.match.occlusion = -1;
	assert_eq(gsc_matrix(d, N, &mo, D2, &e), GSC_ERANGE);
	gsc_match_opts_init(&mo.match);

	/* Candidates: every column is the full matrix; two per row are
	 * those two entries and INFINITY elsewhere. */
	int64_t all[N * N], two[N * 2];
	for (size_t i = 0; i < N; i++) {
		for (size_t j = 0; j < N; j++)
			all[i * N + j] = (int64_t)j;
		two[2 * i] = (int64_t)((i + 1) % N);
		two[2 * i + 1] = -1;
		if (i % 2)
			two[2 * i + 1] = (int64_t)((i + 2) % N);
	}
	mo.cand = all;
	mo.kc = N;
	assert_eq(gsc_matrix(d, N, &mo, D2, &e), 0);
	check(!memcmp(Dd, D2, sizeof Dd));
	mo.cand = two;
	mo.kc = 2;
	assert_eq(gsc_matrix(d, N, &mo, D3, &e), 0);
	for (size_t i = 0; i < N; i++)
		for (size_t j = 0; j < N; j++) {
			int want = j == i || (int64_t)j == two[2 * i] || (int64_t)j == two[2 * i + 1];
			if (j == i)
				assert_eq(D3[i * N + j], 0);
			else if (want)
				check(D3[i * N + j] == Dd[i * N + j]);
			else
				check(isinf(D3[i * N + j]));
		}
	/* A cascade keeps the refine best of the anchor ranking, with the
	 * dp cost; the rest INFINITY. */
	mo.cand = all;
	mo.kc = N;
	mo.refine = 3;
	check(gsc_match_cascades(&mo.match, 3, N));
	assert_eq(gsc_matrix(d, N, &mo, D3, &e), 0);
	for (size_t i = 0; i < N; i++) {
		size_t finite = 0, same = 0;
		for (size_t j = 0; j < N; j++) {
			if (j == i || !isfinite(D3[i * N + j]))
				continue;
			finite++;
			same += D3[i * N + j] == Dd[i * N + j];
		}
		assert_eq(finite, 3);
		assert_eq(same, 3);
	}
	mo.match.matching = GSC_MATCHING_ANCHOR;
	check(!gsc_match_cascades(&mo.match, 3, N));

	/* kNN rows: the k smallest of the full rows, ascending; past the
	 * others, -1 and INFINITY. */
	gsc_match_opts_init(&mo.match);
	mo.cand = NULL;
	mo.kc = mo.refine = 0;
	size_t rows[3] = {4, 0, 8};
	int64_t nbr[3 * (N + 1)];
	double cost[3 * (N + 1)];
	assert_eq(gsc_knn(d, N, rows, 3, &mo, 3, nbr, cost, &e), 0);
	for (size_t r = 0; r < 3; r++) {
		size_t i = rows[r];
		for (size_t m = 0; m < 3; m++) {
			int64_t j = nbr[r * 3 + m];
			require(j >= 0 && (size_t)j < N && (size_t)j != i);
			check(cost[r * 3 + m] == Dd[i * N + (size_t)j]);
			if (m)
				check(cost[r * 3 + m] >= cost[r * 3 + m - 1]);
			size_t smaller = 0;
			for (size_t q = 0; q < N; q++)
				smaller += q != i && Dd[i * N + q] < cost[r * 3 + m];
			check(smaller <= m);
		}
	}
	assert_eq(gsc_knn(d, N, rows, 3, &mo, N + 1, nbr, cost, &e), 0);
	check(nbr[N - 2] >= 0 && nbr[N - 1] == -1 && nbr[N] == -1 && isinf(cost[N - 1]));
	for (size_t i = 0; i < N; i++)
		gsc_desc_free(d[i]);
}

/* A runner as the MPI layer is one: the rows in chunks of two, last chunk
 * first, each through gsc_matrix_rows / gsc_knn with no runner. */
static int runner_calls;

static int
fake_rows(void *self, struct gsc_desc *const *d, size_t n, const size_t *rows, size_t nrows,
	  const struct gsc_matrix_opts *o, double *out, struct gsc_err *err)
{
	struct gsc_matrix_opts lo = *o;
	(void)self;
	lo.runner = NULL;
	runner_calls++;
	for (size_t at = (nrows - 1) / 2 * 2;; at -= 2) {
		size_t c = nrows - at < 2 ? nrows - at : 2, ids[2] = {at, at + 1};
		lo.cand = o->cand ? o->cand + at * o->kc : NULL;
		int rc = gsc_matrix_rows(d, n, rows ? rows + at : ids, c, &lo, out + at * n, err);
		if (rc || !at)
			return rc;
	}
}

static int
fake_knn(void *self, struct gsc_desc *const *d, size_t n, const size_t *rows, size_t nrows,
	 const struct gsc_matrix_opts *o, size_t k, int64_t *nbr, double *cost,
	 struct gsc_err *err)
{
	struct gsc_matrix_opts lo = *o;
	(void)self;
	lo.runner = NULL;
	runner_calls++;
	for (size_t at = 0; at < nrows; at += 2) {
		size_t c = nrows - at < 2 ? nrows - at : 2;
		int rc = gsc_knn(d, n, rows + at, c, &lo, k, nbr + at * k, cost + at * k, err);
		if (rc)
			return rc;
	}
	return 0;
}

/* gsc_matrix_rows and a runner: rows computed anywhere, in any order and
 * any chunks, give gsc_matrix's bytes (the triangle mirrored once, by
 * gsc_matrix). */
static void
test_runner(void)
{
	static const char *const names[] = {"L", "star", "hand", "fish", "cross", "heart",
					    "mushroom"};
	enum { N = sizeof names / sizeof names[0] };
	struct gsc_desc *d[N];
	struct gsc_err e;
	shape_descs(names, N, 20.0, d);
	struct gsc_runner run = {fake_rows, fake_knn, NULL};
	struct gsc_matrix_opts mo;
	gsc_matrix_opts_init(&mo);
	mo.jobs = 2;
	double D1[N * N], D2[N * N], R[2 * N];
	for (int m = 0; m < 2; m++) {
		/* dp (symmetric: the upper triangle), then best (every entry). */
		mo.match.matching = m ? GSC_MATCHING_BEST : GSC_MATCHING_DP;
		mo.runner = NULL;
		assert_eq(gsc_matrix(d, N, &mo, D1, &e), 0);
		mo.runner = &run;
		runner_calls = 0;
		memset(D2, 0xff, sizeof D2);
		assert_eq(gsc_matrix(d, N, &mo, D2, &e), 0);
		assert_eq(runner_calls, 1);
		check(!memcmp(D1, D2, sizeof D1));
		/* Listed rows: row r of the list is row rows[r]; with dp only
		 * the columns past the diagonal are written. */
		size_t rows[2] = {5, 1};
		mo.runner = NULL;
		for (size_t j = 0; j < 2 * N; j++)
			R[j] = -1;
		assert_eq(gsc_matrix_rows(d, N, rows, 2, &mo, R, &e), 0);
		for (size_t r = 0; r < 2; r++)
			for (size_t j = 0; j < N; j++) {
				double v = R[r * N + j];
				if (!m && j < rows[r])
					check(v == -1);
				else
					check(v == D1[rows[r] * N + j]);
			}
	}
	/* The neighbours through a runner: the same. */
	gsc_match_opts_init(&mo.match);
	size_t rows[5] = {6, 0, 3, 2, 5};
	int64_t n1[5 * 3], n2[5 * 3];
	double c1[5 * 3], c2[5 * 3];
	mo.runner = NULL;
	assert_eq(gsc_knn(d, N, rows, 5, &mo, 3, n1, c1, &e), 0);
	mo.runner = &run;
	runner_calls = 0;
	assert_eq(gsc_knn(d, N, rows, 5, &mo, 3, n2, c2, &e), 0);
	assert_eq(runner_calls, 1);
	check(!memcmp(n1, n2, sizeof n1) && !memcmp(c1, c2, sizeof c1));
	/* A bad option is refused before the runner is called. */
	mo.match.occlusion = -1;
	runner_calls = 0;
	assert_eq(gsc_matrix(d, N, &mo, D2, &e), GSC_ERANGE);
	assert_eq(runner_calls, 0);
	for (size_t i = 0; i < N; i++)
		gsc_desc_free(d[i]);
}

/* Diffusion (diffusion.c) on a collection worked out by hand: three
 * classes of six shapes on a line each (costs grow with the distance
 * along it), and one pair across two classes made the cheapest of all, the
 * kind of error a plain cost makes.  Re-ranked, every shape's nearest
 * other is of its class again; the result is symmetric, 0 on the
 * diagonal; the query-time form ranks the same. */
static void
test_diffusion(void)
{
	enum { C = 3, P = 6, N = C * P };
	static char la[] = "a", lb[] = "b", lc[] = "c";
	char *label[N];
	double D[N * N], R[N * N];
	for (size_t i = 0; i < N; i++) {
		label[i] = i / P == 0 ? la : i / P == 1 ? lb : lc;
		for (size_t j = 0; j < N; j++) {
			double d = fabs((double)(i % P) - (double)(j % P));
			D[i * N + j] = i == j ? 0 : i / P == j / P ? 1 + 0.2 * d : 8 + d;
		}
	}
	/* The confusion: shape 2 (class a) and shape 9 (class b). */
	D[2 * N + 9] = D[9 * N + 2] = 1.0;
	struct gsc_eval plain, rr;
	struct gsc_diffusion_opts o;
	struct gsc_err e;
	assert_eq(gsc_eval_matrix(D, N, label, 1, &plain), 0);
	check(plain.counts[0] == N - 2);
	gsc_diffusion_opts_init(&o);
	o.k = 6;
	o.k_scale = 3;
	assert_eq(gsc_diffuse(D, N, &o, R, &e), 0);
	assert_eq(gsc_eval_matrix(R, N, label, 1, &rr), 0);
	printf("diffusion: top-1 %zu of %d plain, %zu re-ranked\n", plain.counts[0], N,
	       rr.counts[0]);
	assert_eq(rr.counts[0], N);
	size_t bad = 0;
	for (size_t i = 0; i < N; i++)
		for (size_t j = 0; j < N; j++)
			bad += !isfinite(R[i * N + j]) || R[i * N + j] != R[j * N + i] ||
			       (i == j && R[i * N + j] != 0) || R[i * N + j] < 0;
	assert_eq(bad, 0);
	/* Each shape as a new query over the others. */
	assert_eq(gsc_diffuse_rows(D, N, &o, R, &e), 0);
	assert_eq(gsc_eval_matrix(R, N, label, 1, &rr), 0);
	assert_eq(rr.counts[0], N);
	/* The query form directly: a graph of the others' nearest, a query
	 * seeded next to shape 0; an excluded node scores 0, a class the
	 * walk never reaches scores 0. */
	int64_t nbr[N * 3];
	double cost[N * 3];
	for (size_t i = 0; i < N; i++)
		for (size_t m = 0; m < 3; m++) {
			size_t j = i / P * P + (i % P + m + 1) % P;
			nbr[i * 3 + m] = (int64_t)j;
			cost[i * 3 + m] = D[i * N + j];
		}
	struct gsc_graph g = {.n = N, .k = 3, .nbr = nbr, .cost = cost};
	int64_t hit[2] = {0, 1};
	double hc[2] = {0.5, 1.0}, score[N];
	assert_eq(gsc_diffuse_query(&g, hit, hc, 2, 1, &o, score, &e), 0);
	check(score[0] > 0 && score[1] == 0);
	for (size_t j = P; j < N; j++)
		check(score[j] == 0);
	/* Options out of range. */
	o.k = 0;
	assert_eq(gsc_diffuse(D, N, &o, R, &e), GSC_ERANGE);
	gsc_diffusion_opts_init(&o);
	o.alpha = 1;
	assert_eq(gsc_diffusion_opts_check(&o, &e), GSC_ERANGE);
}

int
main(void)
{
	test_eval();
	test_matrix();
	test_runner();
	test_diffusion();
	return test_exit();
}
