/* assign-priv.h: one-to-one correspondence on a dense cost matrix (A_S or
 * DisSim), the alternatives to the best match of section 4 that the paper
 * sets aside (section 1.1, Scott et al.; section 2, item 5): the minimum-cost
 * bipartite assignment and the order-preserving matching of two closed
 * contours.  Private to the core; match.c wires them into gsc_match. */
#ifndef GSC_ASSIGN_PRIV_H
#define GSC_ASSIGN_PRIV_H

#include <stddef.h>
#include <stdint.h>

/* to[i] of a point of A that has no partner. */
#define ASSIGN_NONE UINT32_MAX

/* Scratch memory of both solvers, grown on demand and reused, so that a
 * loop over many pairs allocates nothing once it has seen its largest pair.
 * One per thread.  assign_ws_free(NULL) does nothing. */
struct assign_ws;
struct assign_ws *assign_ws_new(void);
void assign_ws_free(struct assign_ws *ws);

/* In all three solvers C is na x nb, row-major, C[i * nb + j] the cost of
 * pairing point i of A with point j of B; entries must be finite, and for
 * the cyclic DP not negative, with occlusion not negative (its pruning
 * rests on a start costing at most 2 occlusion more than its
 * neighbour's; assign.c).  C is
 * borrowed for the call.  to has na entries; *cost receives the cost of the
 * returned matching, summed in double.  na and nb may be 0 and must be
 * below UINT32_MAX.  Returns 0 or GSC_ENOMEM (ws is left usable); the DP
 * also GSC_ERANGE if its float sums overflow (costs near FLT_MAX). */

/* Minimum-cost one-to-one assignment (shortest augmenting paths with dual
 * potentials, O(min^2 max)).  The smaller side is matched completely:
 * when na > nb, na - nb rows get ASSIGN_NONE.  *cost = sum of C[i][to[i]]. */
int assign_hungarian(struct assign_ws *ws, const float *C, size_t na, size_t nb,
		     uint32_t *to, double *cost);

/* Order-preserving matching of two closed contours, both ordered the same
 * way round (counter-clockwise): A's points in order go to B's points in
 * cyclic order from the best starting point of B, monotonically and at
 * most once each; every point of either side left without a partner costs
 * occlusion.  reverse walks B the other way round (B mirrored).
 * to[i] = partner of i or ASSIGN_NONE; *cost = sum of the matched C +
 * occlusion x (unmatched points of A + unmatched points of B).
 * Exact, O(na nb log nb) (Maes' divide and conquer on the start of B). */
int assign_dp_cyclic(struct assign_ws *ws, const float *C, size_t na, size_t nb,
		     float occlusion, int reverse, uint32_t *to, double *cost);

/* The same, for a caller that only wants the matching if it costs less
 * than bound (a query's k-th best, the other orientation's cost): ranges
 * of starts of B whose lower bound (from the costs of the starts at their
 * ends: assign.c) reaches the least cost found so far, or bound, are
 * skipped.  If the optimum is below bound it is returned as by
 * assign_dp_cyclic, up to float rounding and ties (which starts are
 * skipped depends on the bound); otherwise *cost is the cost of some
 * matching, at least bound up to float rounding, and to is that matching.
 * bound = HUGE_VAL prunes against the running best alone. */
int assign_dp_cyclic_bounded(struct assign_ws *ws, const float *C, size_t na,
			     size_t nb, float occlusion, int reverse,
			     double bound, uint32_t *to, double *cost);

/* The DP cells the last assign_dp_cyclic call of ws visited, and the
 * starts of B its bound skipped (benchmarks). */
void assign_ws_dp_stats(const struct assign_ws *ws, size_t *cells,
			size_t *pruned);

/* Whether this machine runs the kernels compiled for x86-64-v4 (AVX-512
 * F, BW, DQ, VL, CD), and this build has them: the DP's and match.c's. */
int assign_cpu_v4(void);

/* Which kernels the cyclic DP's starts run on (tests and benchmarks; the
 * default is AUTO): ROWS, every start by rows, a cell at a time, and the
 * costs laid out by the portable code (the machine without AVX-512); DIAG,
 * by anti-diagonals in memory, 16 cells at once with AVX-512, else 8;
 * DIAG8, the same 8 at once (the kernel of machines without AVX-512);
 * VECTOR, by anti-diagonals, in registers where a start's strip fits them
 * (AVX-512); AUTO, as VECTOR, but by rows where the strip is narrow.  All
 * of these give the same costs bit for bit (assign.c); NOWALLS, below,
 * sweeps whole bands instead of strips, the same up to float rounding at
 * ties. */
enum assign_kernel {
	ASSIGN_KERNEL_AUTO,
	ASSIGN_KERNEL_ROWS,
	ASSIGN_KERNEL_DIAG,
	ASSIGN_KERNEL_DIAG8,
	ASSIGN_KERNEL_VECTOR,
	/* AUTO, but every start's walls refused as if they had crossed, so
	 * that each start runs again without them (the fallback's test). */
	ASSIGN_KERNEL_NOWALLS,
};
void assign_ws_dp_kernel(struct assign_ws *ws, enum assign_kernel k);

/* How many starts each kernel has run since the last assign_ws_dp_kernel
 * call of ws (tests: that each kernel asked for is the one that ran). */
enum assign_kernel_used {
	ASSIGN_RAN_ROWS,
	ASSIGN_RAN_DIAG16, /* AVX-512 */
	ASSIGN_RAN_DIAG8,
	ASSIGN_RAN_WINDOW, /* AVX-512 */
	ASSIGN_RAN_N,
};
void assign_ws_dp_ran(const struct assign_ws *ws, size_t starts[ASSIGN_RAN_N]);

/* The same problem by one full DP per starting point of B, O(na nb^2): the
 * reference for tests and benchmarks.  Same result as assign_dp_cyclic up
 * to ties between equally cheap matchings. */
int assign_dp_cyclic_naive(struct assign_ws *ws, const float *C, size_t na,
			   size_t nb, float occlusion, int reverse,
			   uint32_t *to, double *cost);

#endif
