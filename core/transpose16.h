/* transpose16.h: a 16 x 16 block of floats transposed in registers, for
 * the kernels that need a column layout of a row-major matrix (assign.c's
 * costs by diagonal, match.c's transposed B).  Four rounds of 16
 * two-source shuffles: round k swaps the off-diagonal k x k blocks of each
 * 2k x 2k block, so that after the rounds k = 8, 4, 2, 1 x[t][r] holds
 * what x[r][t] held.  For functions compiled for AVX-512 (a 16-float
 * vector is one register there; elsewhere GCC lowers it through memory).
 * GCC and clang vector extensions. */
#ifndef GSC_TRANSPOSE16_H
#define GSC_TRANSPOSE16_H

typedef float tr_v16 __attribute__((vector_size(64)));

#define TR_L8 0, 1, 2, 3, 4, 5, 6, 7, 16, 17, 18, 19, 20, 21, 22, 23
#define TR_H8 8, 9, 10, 11, 12, 13, 14, 15, 24, 25, 26, 27, 28, 29, 30, 31
#define TR_L4 0, 1, 2, 3, 16, 17, 18, 19, 8, 9, 10, 11, 24, 25, 26, 27
#define TR_H4 4, 5, 6, 7, 20, 21, 22, 23, 12, 13, 14, 15, 28, 29, 30, 31
#define TR_L2 0, 1, 16, 17, 4, 5, 20, 21, 8, 9, 24, 25, 12, 13, 28, 29
#define TR_H2 2, 3, 18, 19, 6, 7, 22, 23, 10, 11, 26, 27, 14, 15, 30, 31
#define TR_L1 0, 16, 2, 18, 4, 20, 6, 22, 8, 24, 10, 26, 12, 28, 14, 30
#define TR_H1 1, 17, 3, 19, 5, 21, 7, 23, 9, 25, 11, 27, 13, 29, 15, 31

#define TR_ROUND(x, k, lo, hi)                                                  \
	for (int tr_r = 0; tr_r < 16; tr_r++)                                   \
		if (!(tr_r & (k))) {                                            \
			tr_v16 tr_a = (x)[tr_r], tr_b = (x)[tr_r + (k)];        \
			(x)[tr_r] = __builtin_shufflevector(tr_a, tr_b, lo);    \
			(x)[tr_r + (k)] = __builtin_shufflevector(tr_a, tr_b, hi); \
		}

/* x[16]: rows in, columns out.  A macro, so that it is compiled with the
 * target of the function it is in. */
#define TR_TRANSPOSE16(x)                                                       \
	do {                                                                    \
		TR_ROUND(x, 8, TR_L8, TR_H8)                                    \
		TR_ROUND(x, 4, TR_L4, TR_H4)                                    \
		TR_ROUND(x, 2, TR_L2, TR_H2)                                    \
		TR_ROUND(x, 1, TR_L1, TR_H1)                                    \
	} while (0)

#endif
