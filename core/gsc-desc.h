/* gsc-desc.h: per-point shape descriptors of a contour: the geodesic shape
 * context of Jain and Zhang (the subject of gsc), and two baselines drawn
 * from the same paper's comparisons, Belongie et al.'s shape context and the
 * 2D curvature map of Gatzke et al. */
#ifndef GSC_DESC_H
#define GSC_DESC_H

#include <stddef.h>

#include "gsc-contour.h"

#ifdef __cplusplus
extern "C" {
#endif

enum gsc_desc_kind {
	GSC_DESC_GSC = 0,  /* geodesic shape context (sections 3, 3.1) */
	GSC_DESC_SC = 1,   /* shape context, 5 x 12 log-polar, chi-squared */
	GSC_DESC_CMAP = 2, /* curvature map: curvature sampled at offsets */
	GSC_DESC_GSCSC = 3, /* both: geodesic shape context, then shape
			     * context, per point; matched on a weighted sum
			     * of their normalised distances (match.c) */
};

enum gsc_thresh {
	GSC_THRESH_OFF = 0,  /* raw (scale-normalised) curvature */
	GSC_THRESH_HARD = 1, /* Eq. 1 */
	GSC_THRESH_HYST = 2, /* Eq. 2, hysteresis */
};

enum gsc_cprime {
	GSC_CPRIME_MAX = 0,   /* C' = max curvature along the contour (paper) */
	GSC_CPRIME_PCTL = 1,  /* C' = the cprime_value-th percentile of C >= 0 */
	GSC_CPRIME_CONST = 2, /* C' = cprime_value */
};

enum gsc_bins {
	GSC_BINS_REPEAT = 0, /* widths 1, 1, 2, 2, 4, 4, ... (Fig. 2) */
	GSC_BINS_EXP = 1,    /* widths 1, 2, 4, 8, ... */
};

enum gsc_form {
	GSC_FORM_RING = 0,     /* both sides pooled at equal geodesic distance */
	GSC_FORM_TWOSIDED = 1, /* forward bins, then backward bins */
};

/* The distance and angle of the shape context (of sc, and of gsc+sc). */
enum gsc_sc_dist {
	GSC_SC_EUCLID = 0, /* Euclidean distance, direction to the point */
	GSC_SC_INNER = 1,  /* inner distance and angle (Ling and Jacobs) */
	GSC_SC_BOTH = 2,   /* both histograms, one after the other (default) */
};

/* The pooled vector of a shape (gsc_desc_pool), which the prefilter
 * indexes. */
enum gsc_pooling {
	GSC_POOLING_QUANTILES = 0, /* the first: quantiles of the geodesic
				    * part, mean and deviation of the first
				    * shape context */
	GSC_POOLING_SPECTRAL = 1,  /* quantiles, the means of the first shape
				    * context, and the low harmonics of each
				    * channel along the contour, each block
				    * scaled to one unit (default) */
};

struct gsc_desc_opts {
	enum gsc_desc_kind kind;
	size_t n_points;   /* resample to this many points; 0 keeps every
			    * point of the input contour (every boundary
			    * pixel of a traced image) */
	unsigned w;        /* curvature fit half-width, 3..5 (section 3) */
	size_t n_signal;   /* samples of the curvature signal along the
			    * contour, 0 = same as the descriptor points */
	double unit;       /* curvature of a circle in the units fed to Eq. 1
			    * and 2 (curvature x perimeter / 2 pi x unit) */
	double clip;       /* |C| is clipped here before thresholding; tames
			    * the fit at cusps and one-pixel spikes (0 = off) */
	enum gsc_thresh thresh;
	enum gsc_cprime cprime;
	double cprime_value;  /* percentile (0..100] or constant, see cprime */
	double tau_factor;    /* tau = tau_factor * mean of negative C (Eq. 2) */
	int clip_pos;         /* clip thresholded positive values at 1 */
	enum gsc_bins bins;
	size_t n_bins;        /* bins per side, 1..32 */
	enum gsc_form form;
	enum gsc_sc_dist sc_dist;
	size_t inner_nodes; /* the inner distances run among at most this
			     * many contour points, every (n / nodes)-th,
			     * each point standing for its nearest node
			     * (8..256; sc.c) */
	int thickness;      /* gsc+sc: two local-thickness channels per
			     * point, the inward-normal chord and the
			     * diameter of the inner tangent disc (desc.c),
			     * matched beside the other distances (match.c) */
	enum gsc_pooling pooling; /* the pooled vector of the prefilter */
};

/* The ranges gsc_desc_opts_check enforces.  The matching is quadratic in
 * the points of a shape (memory and time), hence their bound. */
#define GSC_DESC_MAX_POINTS 4096
#define GSC_DESC_MAX_SIGNAL 100000
#define GSC_DESC_MAX_UNIT 1000.0
#define GSC_DESC_MAX_CLIP 1000.0
#define GSC_DESC_MAX_CPRIME 1e6
#define GSC_DESC_MAX_TAU 100.0
/* A contour's perimeter must be at least this (a vanishingly small one
 * underflows the curvature fit); its points lie within +-GSC_COORD_MAX. */
#define GSC_DESC_MIN_PERIMETER 1e-6
/* Local-thickness channels of a gsc+sc row with thickness on. */
#define GSC_DESC_THICK 2
/* Every descriptor value is within +-this (a curvature value is a few
 * units, a histogram entry at most 1): larger ones can only be damage, and
 * their squares would overflow the distances. */
#define GSC_DESC_MAX_VALUE 1e9

/* Fills the default: the best setting measured on the shared data, one for
 * every dataset (see README, "Choices"). */
GSC_API void gsc_desc_opts_init(struct gsc_desc_opts *o);
/* The method exactly as printed: Eq. 2, C' = max, tau = mean negative / 4,
 * ring form, repeated bins. */
GSC_API void gsc_desc_opts_paper(struct gsc_desc_opts *o);
/* GSC_ERANGE with a message naming the parameter if o is out of range. */
GSC_API int gsc_desc_opts_check(const struct gsc_desc_opts *o,
				struct gsc_err *err);

/* Floats per point of the descriptors computed with o. */
GSC_API size_t gsc_desc_opts_dim(const struct gsc_desc_opts *o);
/* The length of the pooled vector (gsc_desc_pool) of such descriptors. */
GSC_API size_t gsc_desc_opts_pool_dim(const struct gsc_desc_opts *o);

/* Canonical text of o ("kind=gsc points=100 w=3 ..."), exact for every
 * value, into buf (cap bytes, always terminated).  Returns the length. */
GSC_API size_t gsc_desc_opts_format(const struct gsc_desc_opts *o, char *buf,
				    size_t cap);
/* Parses the text of gsc_desc_opts_format into o.  A key the text lacks
 * takes the value it had in the first version of the format (the key did
 * not exist yet, or the text is older): an older store keeps its meaning
 * when a parameter is added.  GSC_ESCHEMA for a key this version does not
 * know (a newer writer), GSC_EFORMAT with a message naming the key for a
 * bad or repeated value, or for parameters out of range. */
GSC_API int gsc_desc_opts_parse(const char *s, struct gsc_desc_opts *o,
				struct gsc_err *err);
/* Writes "key: a vs b; ..." for every parameter that differs into buf and
 * returns how many differ (0: the descriptors are interchangeable). */
GSC_API size_t gsc_desc_opts_diff(const struct gsc_desc_opts *a,
				  const struct gsc_desc_opts *b, char *buf,
				  size_t cap);

enum gsc_metric {
	GSC_METRIC_L2 = 0,   /* squared Euclidean (DisSim of section 3) */
	GSC_METRIC_CHI2 = 1, /* chi-squared, for histograms */
	GSC_METRIC_MIXED = 2, /* squared Euclidean on the first split floats
			       * and on the rest, apart, then combined */
};

/* Descriptors of one contour: n points, dim floats each, row-major in v. */
struct gsc_desc {
	enum gsc_desc_kind kind;
	enum gsc_metric metric;
	enum gsc_form form;   /* for the mirror match of two-sided gsc */
	size_t n, dim;
	size_t split;         /* GSC_METRIC_MIXED: floats of the L2 part */
	size_t thick;         /* GSC_METRIC_MIXED: the last thick floats of
			       * the L2 part are the local-thickness
			       * channels, one distance each (0 or
			       * GSC_DESC_THICK) */
	float *v;             /* n * dim */
	float *s;             /* arc position of each point / perimeter, [0,1) */
	struct gsc_point *p;  /* the (resampled) points, image coordinates */
	double perimeter;
	float *spec;          /* the shape contexts' spectrum
			       * (gsc_desc_spectrum_attach), nspec floats, or
			       * NULL: the matcher then computes it */
	size_t nspec;
};

/* Resamples c as o says and computes the descriptor of every point.  c is
 * borrowed.  *out is freed with gsc_desc_free.  The contour's points must
 * be finite and within +-GSC_COORD_MAX, its perimeter at least
 * GSC_DESC_MIN_PERIMETER, and with points = 0 it has at most
 * GSC_DESC_MAX_POINTS points (GSC_ERANGE, GSC_ESMALL); every value of the
 * result is within +-GSC_DESC_MAX_VALUE (GSC_ERANGE otherwise). */
GSC_API int gsc_desc_compute(const struct gsc_contour *c,
			     const struct gsc_desc_opts *o,
			     struct gsc_desc **out, struct gsc_err *err);
GSC_API void gsc_desc_free(struct gsc_desc *d);

/* Whether the fields of d agree with each other as gsc_desc_compute makes
 * them (a shape context has 60 floats a point; gsc+sc splits after the
 * geodesic part, which a two-sided form makes even; metric, n and dim
 * non-zero): for descriptors read from elsewhere (a store, a caller's
 * arrays) before anything indexes them by those fields.  GSC_EFORMAT with
 * a message, or 0. */
GSC_API int gsc_desc_check(const struct gsc_desc *d, struct gsc_err *err);

/* Pooled descriptor: a fixed-length summary of a shape for prefiltering
 * candidates before the full correspondence cost, of the kind pooling
 * says (gsc_desc_pool_with; gsc_desc_pool is the default,
 * GSC_POOLING_SPECTRAL).
 *
 * GSC_POOLING_QUANTILES, the first: for the curvature
 * descriptors, the 10, 30, 50, 70 and 90% quantiles across points of each
 * bin; a two-sided descriptor gives the quantiles of the mean of the two
 * sides and of their absolute difference (around a closed contour the
 * sides alone take the same values, shifted, so their joint behaviour is
 * what tells shapes apart: recall@5 on Kimia-99 at K = 20 rose from 0.885
 * to 0.946).  For shape context, the mean and standard deviation of each
 * histogram bin.  Invariant like the descriptors (rotation, scale,
 * translation, starting point).
 * gsc_desc_pool_dim gives the length; out has that many entries. */
GSC_API size_t gsc_desc_pool_dim(const struct gsc_desc *d);
GSC_API int gsc_desc_pool(const struct gsc_desc *d, float *out,
			  struct gsc_err *err);
/* GSC_POOLING_SPECTRAL: the quantiles of the geodesic part as above, the
 * mean of every bin of the first shape context (the Euclidean one when
 * both are kept), and for each channel of the point rows (the geodesic
 * channels as pooled above, each shape-context bin) the magnitude of its
 * low harmonics along the contour (three for the geodesic ones, one for a
 * bin): a circular shift of the points, a new starting point, changes
 * only their phases.  Each block is scaled by a constant so that its
 * squared distance between two unrelated shapes is about one (measured on
 * deformed Kimia-99), so that no block outweighs the others by its units.
 * 248 floats for the default descriptor; recall@5 of the default query at
 * K = 320 among 100,000 deformed Kimia-99 shapes 0.987 (0.920 with the
 * quantiles): README, "The retrieval engine at scale". */
GSC_API size_t gsc_desc_pool_dim_with(const struct gsc_desc *d,
				      enum gsc_pooling pooling);
GSC_API int gsc_desc_pool_with(const struct gsc_desc *d, enum gsc_pooling pooling,
			       float *out, struct gsc_err *err);

/* The shape contexts' spectrum of a gsc+sc descriptor: for every bin of
 * each shape context (the Euclidean one, then the inner one), the
 * magnitudes of its first three harmonics along the contour, |sum_i v_i
 * e^(-2 pi i h i / n)| / n for h = 1..3, as the spectral pooling takes
 * them: a global summary of how each bin varies around the shape (one end
 * of a hammer against both ends of a bone), invariant like the rows
 * (rotation, scale, translation; a new starting point changes only the
 * phases).  Each shape context's block is scaled by a constant so that
 * the Euclidean distance of two spectra is about one between unrelated
 * shapes (desc.c).  The matcher multiplies a pair's cost by 1 + w x that
 * distance (gsc_match_opts.spectrum_weight, match.c).
 * gsc_desc_spectrum_dim: its length (3 x the shape-context floats of a
 * row; 0 for the other kinds, which have none).  gsc_desc_spectrum writes
 * it into out (that many floats); GSC_ENOMEM only.
 * gsc_desc_spectrum_attach computes it into d->spec (replacing any),
 * which gsc_desc_compute and the store's reader do: the matcher then reads
 * it instead of computing it for every pair.  gsc_desc_free frees it. */
GSC_API size_t gsc_desc_spectrum_dim(const struct gsc_desc *d);
GSC_API int gsc_desc_spectrum(const struct gsc_desc *d, float *out, struct gsc_err *err);
GSC_API int gsc_desc_spectrum_attach(struct gsc_desc *d, struct gsc_err *err);

/* Signed curvature at each of the n points of c (a closed polygon, ordered
 * counter-clockwise on screen), convex positive, from a least-squares cubic
 * fit of x(t), y(t) over the 2w+1 neighbours with t = arc length, multiplied
 * by perimeter / (2 pi) so that a circle has curvature 1 at every scale.
 * k has n entries. */
GSC_API int gsc_curvature(const struct gsc_contour *c, unsigned w, float *k,
			  struct gsc_err *err);

/* Thresholds n curvatures (a closed sequence: the neighbours of 0 are n-1
 * and 1) into out, following o->thresh, o->cprime, o->tau_factor and
 * o->clip_pos.  k and out may be the same array.  GSC_ENOMEM only (the
 * percentile C' needs a copy). */
GSC_API int gsc_threshold(const float *k, size_t n,
			  const struct gsc_desc_opts *o, float *out,
			  struct gsc_err *err);

/* The descriptor row of the same point on the mirror image of the shape:
 * forward and backward halves swapped for a two-sided curvature
 * descriptor, angular bins reflected for shape context (a copy for the
 * ring form, its own mirror image). */
GSC_API void gsc_desc_mirror_row(const struct gsc_desc *d, const float *src,
				 float *dst);

#ifdef __cplusplus
}
#endif
#endif
