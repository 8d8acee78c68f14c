/* bench.h: what the benchmarks share: a monotonic clock, medians, and a
 * seeded PRNG (splitmix64) so that every run does the same work. */
#ifndef GSC_BENCH_H
#define GSC_BENCH_H

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static inline double
bench_now(void)
{
	struct timespec t;
	clock_gettime(CLOCK_MONOTONIC, &t);
	return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static int
bench_cmp_double(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;
	return (x > y) - (x < y);
}

/* Median of v (sorted in place). */
static inline double
bench_median(double *v, size_t n)
{
	qsort(v, n, sizeof *v, bench_cmp_double);
	return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

static inline uint64_t
bench_rand(uint64_t *s)
{
	uint64_t z = (*s += 0x9e3779b97f4a7c15ull);
	z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
	z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
	return z ^ (z >> 31);
}

/* Uniform in [0, 1). */
static inline double
bench_unif(uint64_t *s)
{
	return (double)(bench_rand(s) >> 11) / 9007199254740992.0;
}

/* A cost matrix as the CSV of gsc-index matrix (the names are plain file
 * names here: no quoting needed); 0 or -1. */
static inline int
bench_write_csv(const char *path, char *const *names, const double *D, size_t n)
{
	FILE *o = fopen(path, "w");
	if (!o)
		return -1;
	fprintf(o, "name");
	for (size_t k = 0; k < n; k++)
		fprintf(o, ",%s", names[k]);
	fprintf(o, "\r\n");
	for (size_t i = 0; i < n; i++) {
		fprintf(o, "%s", names[i]);
		for (size_t k = 0; k < n; k++)
			fprintf(o, ",%.9g", D[i * n + k]);
		fprintf(o, "\r\n");
	}
	return fclose(o) ? -1 : 0;
}

#endif
