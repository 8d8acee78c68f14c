/* gsc-shapegen.h: parametric test silhouettes with known correspondence,
 * for tests, benchmarks and the demo.  Not a drawing program: every shape is
 * a closed curve whose parameter u in [0,1) is the same material point in
 * every rendering and deformation of it, so the true match of any point is
 * known. */
#ifndef GSC_SHAPEGEN_H
#define GSC_SHAPEGEN_H

#include <stdint.h>

#include "gsc-contour.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Placement and deformation of a generated shape. */
struct gsc_shapegen_opts {
	double rotation;  /* radians, counter-clockwise on screen; default 0 */
	double scale;     /* default 1: the shape's base size is about 100 px */
	double cx, cy;    /* centre in pixels; default NAN: the centre of the
			   * canvas, ((width - 1) / 2, (height - 1) / 2) */
	size_t width, height; /* canvas for rendering; default 256 x 256 */
	double noise;     /* boundary noise amplitude in px (0 = none) */
	uint64_t seed;    /* PRNG seed for noise; default 1 */
	size_t n;         /* polygon vertices; default 2000 */
};

/* Fills the defaults above. */
GSC_API void gsc_shapegen_opts_init(struct gsc_shapegen_opts *o);

/* Names of the built-in shapes, NULL-terminated: "ellipse", "circle",
 * "star", "L", "L-bent" (Fig. 1 of the paper: the lower arm bent),
 * "mushroom", "mushroom-bent" (Fig. 3: the cap bent down), "triangle",
 * "cross", "heart", "fish", "hand", "hand-bent" (index and little finger
 * bent).  A "-bent" twin has the same n and u as its base shape and the
 * same placement; its bent part keeps its length. */
GSC_API const char *const *gsc_shapegen_names(void);

/* The closed polygon of shape `name` placed by o, counter-clockwise on
 * screen, with u set at every vertex.  *out is freed with gsc_contour_free.
 * GSC_ENOTFOUND for an unknown name, GSC_ERANGE for bad options. */
GSC_API int gsc_shapegen_polygon(const char *name,
				 const struct gsc_shapegen_opts *o,
				 struct gsc_contour **out, struct gsc_err *err);

/* Rasterises a polygon into a new width x height mask (cairo, no
 * antialiasing, non-zero fill).  *out is freed with gsc_mask_free. */
GSC_API int gsc_shapegen_render(const struct gsc_contour *poly, size_t width,
				size_t height, struct gsc_mask **out,
				struct gsc_err *err);

/* Gives each point of c (for instance a contour traced from a rendering of
 * poly) the u of the nearest point of poly, allocating c->u if needed. */
GSC_API int gsc_shapegen_label(const struct gsc_contour *poly,
			       struct gsc_contour *c);

/* Errors of a correspondence against the truth.  For every point i of A
 * (generator parameter ua[i]) matched to point to[i] of B (parameters ub,
 * arc positions sb as fractions of B's perimeter), err[i] receives the
 * geodesic distance, as a fraction of B's perimeter, from to[i] to the true
 * match (the point of B whose parameter is nearest ua[i]). */
GSC_API void gsc_shapegen_match_errors(const double *ua, size_t na,
				       const double *ub, const float *sb,
				       size_t nb, const uint32_t *to,
				       double *err);

/* Cyclic distance between two parameters, in [0, 0.5]. */
GSC_API double gsc_shapegen_udist(double u1, double u2);

#ifdef __cplusplus
}
#endif
#endif
