/* gsc-match.h: point correspondence between two shapes and the shape
 * dissimilarity it gives: descriptor distances (A_S), best match, and the
 * two-anchor proximity heuristic of section 3.2. */
#ifndef GSC_MATCH_H
#define GSC_MATCH_H

#include <stddef.h>
#include <stdint.h>

#include "gsc-desc.h"

#ifdef __cplusplus
extern "C" {
#endif

enum gsc_matching {
	GSC_MATCHING_BEST = 0,   /* each point of A to its nearest in B on A_S */
	GSC_MATCHING_ANCHOR = 1, /* section 3.2: A_S + c1 A_SD1 + c2 A_SD2,
				  * each point to its nearest on that */
	GSC_MATCHING_HUNGARIAN = 2, /* one-to-one assignment on the same */
	GSC_MATCHING_DP = 3,     /* cyclic order-preserving matching (Scott and
				  * Longuet-Higgins, as in IDSC), every
				  * starting point, with an occlusion cost */
};

/* A point left unmatched by the order-preserving matcher. */
#define GSC_MATCH_NONE UINT32_MAX

enum gsc_cost {
	GSC_COST_DISSIM = 0, /* sum of the matched DisSim, anchor terms
			      * included (section 4 as printed) */
	GSC_COST_DESC = 1,   /* sum of the matched A_S only: the anchors
			      * guide the matching but are not charged */
};

struct gsc_match_opts {
	enum gsc_matching matching;
	unsigned anchors;  /* 0, 1 or 2 anchor pairs (ANCHOR only) */
	double c1, c2;     /* weights of A_SD1, A_SD2, in mean A_S entries */
	double penalty;    /* second-anchor penalty, in mean A_S entries */
	int symmetric;     /* cost = mean of both directions */
	int mirror;        /* also match B's mirror image; keep the cheaper */
	enum gsc_cost cost;
	double occlusion;  /* DP: cost of leaving a point unmatched, in mean
			    * A_S entries */
	double sc_weight;  /* gsc+sc descriptors: weight of the shape-context
			    * distance against the geodesic one, each
			    * normalised by its mean over the pair */
	double thick_weight; /* gsc+sc with thickness: weight of each
			      * local-thickness channel's distance, on the
			      * same footing */
	double spectrum_weight; /* gsc+sc: the cost is multiplied by 1 + this
				 * x the distance of the two shapes' spectra
				 * (gsc_desc_spectrum), a global term beside
				 * the sum over the points; 0 = off */
};

/* The ranges gsc_match_opts_check enforces: weights are relative to the
 * pair's mean A_S entry, and no setting past these means anything. */
#define GSC_MATCH_MAX_WEIGHT 1e6     /* c1, c2, penalty */
#define GSC_MATCH_MAX_OCCLUSION 1000.0
#define GSC_MATCH_MAX_SC_WEIGHT 1000.0

/* Fills the default (the best measured setting; see README "Choices"). */
GSC_API void gsc_match_opts_init(struct gsc_match_opts *o);
/* Canonical text of o ("matching=dp anchors=2 ..."), exact for every
 * value, into buf (cap bytes, always terminated).  Returns the length. */
GSC_API size_t gsc_match_opts_format(const struct gsc_match_opts *o, char *buf,
				     size_t cap);
/* GSC_ERANGE with a message naming the option and its range if o is out
 * of range; gsc_match checks it too. */
GSC_API int gsc_match_opts_check(const struct gsc_match_opts *o,
				 struct gsc_err *err);
/* The paper's matching: two anchors, c1 = c2 = 1, penalty 1, one way. */
GSC_API void gsc_match_opts_paper(struct gsc_match_opts *o);

/* Scratch memory for matching, grown on demand and reused across calls, so
 * that a loop over many pairs allocates nothing.  One per thread. */
struct gsc_match_ws;
GSC_API struct gsc_match_ws *gsc_match_ws_new(void);
GSC_API void gsc_match_ws_free(struct gsc_match_ws *ws);

/* Result of one match of A onto B. */
struct gsc_match_info {
	double cost;        /* shape dissimilarity (sum over matched pairs,
			     * times the spectrum's factor) */
	int mirrored;       /* the mirror image of B matched better */
	size_t anchor_a[2], anchor_b[2]; /* anchors used (ANCHOR) */
	size_t unmatched;   /* points of A the DP left unmatched (occluded);
			     * with a correspondence asked for, they are
			     * given the partner interpolated between their
			     * matched neighbours' */
	unsigned n_anchors;
};

/* Matches a onto b.  to (if not NULL, a->n entries) receives, for every point
 * i of a, the index of its match in b (a point the DP left unmatched gets
 * the place between its neighbours' partners, see gsc_match_info; a point
 * the Hungarian had no partner for, when a has more points than b,
 * GSC_MATCH_NONE); info (if not NULL) the details.
 * *cost is the shape dissimilarity: the sum over a's points of DisSim with
 * their matches (mean of both directions if o->symmetric), times 1 + w g
 * for gsc+sc with o->spectrum_weight w > 0, g the distance of the two
 * shapes' spectra (gsc_desc_spectrum; of B as given, also when its mirror
 * image matched).  Descriptors must
 * be of the same kind and dimension (GSC_EINVAL otherwise).  Descriptors
 * whose distances are not finite (values not finite, or so large that
 * their squares overflow) give GSC_ERANGE, never a non-finite cost. */
GSC_API int gsc_match(struct gsc_match_ws *ws, const struct gsc_desc *a,
		      const struct gsc_desc *b, const struct gsc_match_opts *o,
		      double *cost, uint32_t *to, struct gsc_match_info *info,
		      struct gsc_err *err);

/* gsc_match, and which points of a the matcher left without a partner:
 * occluded[i] = 1 for a point the order-preserving DP found occluded (its
 * to[i] is then the partner interpolated between its neighbours', as
 * gsc_match gives), 0 for a matched point and with the matchers that pair
 * every point.  to and occluded: a->n entries each, not NULL. */
GSC_API int gsc_match_occluded(struct gsc_match_ws *ws, const struct gsc_desc *a,
			       const struct gsc_desc *b,
			       const struct gsc_match_opts *o, double *cost,
			       uint32_t *to, uint8_t *occluded,
			       struct gsc_match_info *info, struct gsc_err *err);

/* gsc_match for a caller that keeps only costs below bound (a query's or a
 * neighbour search's k-th best so far): when the cost is below bound it is
 * gsc_match's up to float rounding and ties (the DP's skipped starts
 * depend on the bound), to and info those of the matching returned;
 * otherwise *cost is some
 * value at least bound (up to float rounding) and to and info describe a
 * matching that costs it.  The order-preserving DP skips the starts a
 * lower bound proves useless (as the UCR suite abandons a DTW), and the
 * mirror pass is bounded by the first pass's cost, so even bound =
 * HUGE_VAL (gsc_match) gains.  The other matchers ignore bound. */
GSC_API int gsc_match_bounded(struct gsc_match_ws *ws, const struct gsc_desc *a,
			      const struct gsc_desc *b,
			      const struct gsc_match_opts *o, double bound,
			      double *cost, uint32_t *to,
			      struct gsc_match_info *info, struct gsc_err *err);

/* The matrix A_S: out[i * b->n + j] = distance of descriptor i of a and j of
 * b (squared Euclidean or chi-squared, after the descriptors' metric). */
GSC_API int gsc_match_dissim(const struct gsc_desc *a, const struct gsc_desc *b,
			     float *out, struct gsc_err *err);

#ifdef __cplusplus
}
#endif
#endif
