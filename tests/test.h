/* test.h: the few assertions gsc's test programs share.  A failed check
 * prints where and why and counts; main returns test_exit().  Exit status 77
 * means "skipped" to meson. */
#ifndef GSC_TEST_H
#define GSC_TEST_H

#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int test_failures;
static int test_checks;

#define TEST_SKIP 77

#define check(cond)                                                            \
	do {                                                                   \
		test_checks++;                                                 \
		if (!(cond)) {                                                 \
			test_failures++;                                       \
			fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, \
				__LINE__, #cond);                              \
		}                                                              \
	} while (0)

#define assert_eq(a, b)                                                        \
	do {                                                                   \
		long long a_ = (long long)(a), b_ = (long long)(b);            \
		test_checks++;                                                 \
		if (a_ != b_) {                                                \
			test_failures++;                                       \
			fprintf(stderr, "%s:%d: %s == %lld, expected %s == %lld\n", \
				__FILE__, __LINE__, #a, a_, #b, b_);           \
		}                                                              \
	} while (0)

#define assert_near(a, b, tol)                                                 \
	do {                                                                   \
		double a_ = (double)(a), b_ = (double)(b);                     \
		test_checks++;                                                 \
		if (!(fabs(a_ - b_) <= (tol))) {                               \
			test_failures++;                                       \
			fprintf(stderr,                                        \
				"%s:%d: %s = %.9g, expected %s = %.9g (tol %g)\n", \
				__FILE__, __LINE__, #a, a_, #b, b_,            \
				(double)(tol));                                \
		}                                                              \
	} while (0)

/* Aborts the test program when a precondition (not the property under test)
 * fails, e.g. an allocation or a fixture. */
#define require(cond)                                                          \
	do {                                                                   \
		if (!(cond)) {                                                 \
			fprintf(stderr, "%s:%d: requirement failed: %s\n",     \
				__FILE__, __LINE__, #cond);                    \
			exit(1);                                               \
		}                                                              \
	} while (0)

static inline int
test_exit(void)
{
	printf("%d checks, %d failed\n", test_checks, test_failures);
	return test_failures ? 1 : 0;
}

/* The seed of a randomised test: argv[1] if given (a decimal number, or
 * the program exits with status 2), else fallback; printed so that a
 * failing run can be repeated. */
static inline uint64_t
test_seed(int argc, char **argv, uint64_t fallback)
{
	uint64_t seed = fallback;
	if (argc > 1) {
		char *end;
		seed = strtoull(argv[1], &end, 10);
		if (!*argv[1] || *end) {
			fprintf(stderr, "usage: %s [SEED]\n", argv[0]);
			exit(2);
		}
	}
	printf("seed %" PRIu64 "\n", seed);
	return seed;
}

/* The shared data folder (../shared/data beside the checkout), or NULL when
 * it is absent.  GSC_DATA overrides. */
static inline const char *
test_data_dir(void)
{
	const char *env = getenv("GSC_DATA");
	static char buf[4096];
	if (env && *env)
		return env;
	snprintf(buf, sizeof buf, "%s/../shared/data", GSC_SOURCE_ROOT);
	FILE *f = NULL;
	char probe[4200];
	snprintf(probe, sizeof probe, "%s/kimia99/labels.tsv", buf);
	f = fopen(probe, "r");
	if (!f)
		return NULL;
	fclose(f);
	return buf;
}

#endif
