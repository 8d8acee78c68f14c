/* gsc-shapegen.h: parametric test silhouettes with known correspondence,
 * for tests, benchmarks and the demo.  Not a drawing program: every shape is
 * a closed curve whose parameter u in [0,1) is the same material point in
 * every rendering and deformation of it, so the true match of any point is
 * known. */
#ifndef GSC_SHAPEGEN_H
#define GSC_SHAPEGEN_H

#include <stdint.h>

#include "gsc-contour.h"
#include "gsc-desc.h"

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
	size_t n;         /* polygon vertices, 8..GSC_SHAPEGEN_MAX_VERTICES;
			   * default 2000 */
};

#define GSC_SHAPEGEN_MAX_VERTICES ((size_t)1000000)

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
 * match (the point of B whose parameter is nearest ua[i]); 0.5, the worst,
 * for a point left unmatched (to[i] >= nb). */
GSC_API void gsc_shapegen_match_errors(const double *ua, size_t na,
				       const double *ub, const float *sb,
				       size_t nb, const uint32_t *to,
				       double *err);

/* Cyclic distance between two parameters, in [0, 0.5]. */
GSC_API double gsc_shapegen_udist(double u1, double u2);

/* A random deformation of an arbitrary contour (gsc_shapegen_deform),
 * applied in this order: bend, stretch, scale, noise, rotation,
 * translation. */
struct gsc_deform_opts {
	double rotation; /* radians, counter-clockwise on screen; default 0 */
	double scale;    /* size factor, > 0; default 1 */
	double noise;    /* boundary noise amplitude in px after scaling,
			  * >= 0; default 0 */
	double bend;     /* largest bend angle in radians, 0..pi/2: the angle
			  * is drawn uniformly from [-bend, bend]; default 0 */
	double stretch;  /* the shape becomes 1 + stretch times longer along
			  * a random direction, > -1; default 0 */
	uint64_t seed;   /* PRNG seed of the joint, the angle, the stretch
			  * direction and the noise; default 1 */
	double cx, cy;   /* where the shape's centroid goes, in px; default
			  * NAN: where the input's centroid is */
};

/* Fills the defaults above: the identity. */
GSC_API void gsc_deform_opts_init(struct gsc_deform_opts *o);

/* A copy of the closed polygon c (a traced silhouette, say: vertices a few
 * px apart or closer) deformed as o asks, for building large collections
 * of realistic shapes from a few.  The bend turns the part of the shape
 * beyond a random joint line (across the middle 60% of the shape) by the
 * drawn angle, smoothly over a band at least 15% of the shape's size wide,
 * so the shape bends rather than tears; a bend that would make a simple
 * polygon cross itself (two parts swung into each other) is redrawn with a
 * smaller angle, and dropped after a few tries.  The output has c's points
 * in c's order (reversed, keeping the first, if c runs clockwise), carries
 * c's u when c has one, and runs counter-clockwise on screen.  The same c,
 * o and seed give the same output; rotation and scale act exactly (the
 * output for a rotation a is that for 0 rotated by a about (cx, cy)).
 * *out is freed with gsc_contour_free.  GSC_ESMALL for fewer than 3
 * points or no enclosed area, GSC_EINVAL for a non-finite point,
 * GSC_ERANGE for bad options. */
GSC_API int gsc_shapegen_deform(const struct gsc_contour *c,
				const struct gsc_deform_opts *o,
				struct gsc_contour **out, struct gsc_err *err);


/* Articulated objects: rigid parts (filleted polygons, ellipses, discs,
 * capsules) joined at revolute joints in a tree, the equivalent of the
 * articulated set of Ling and Jacobs (section 4 of the paper) but with the
 * true correspondence known.  An instance is one pose of one object: the
 * angle of every joint.  Its silhouette is the union of its parts, one
 * connected piece in every pose (the parts overlap at every joint, like a
 * pivot under a disc), rendered into a mask and traced like any image;
 * the material point under a boundary point is found from the part it
 * lies on. */
struct gsc_artic;

/* Names of the built-in objects, NULL-terminated, most distinct first:
 * "scissors", "pliers", "human", "lamp", "dog", "bird", "excavator",
 * "hand", "compass". */
GSC_API const char *const *gsc_artic_names(void);

/* Pose `pose` of n_poses of object `name`.  Every joint sweeps its range
 * (the scissors open from 5 to 60 degrees, the pliers from 4 to 44, the
 * figure's arms swing through 120 and its knees bend through 80, the
 * wings flap through 80, the fingers fan out by up to 55) over the poses,
 * each group of joints (a limb, say) shifted cyclically by its own number
 * of steps so that every pose differs from every other in every group.
 * Seed 0 puts the angles exactly on that schedule; any other seed moves
 * each joint by up to a quarter of the step between poses, the same seed
 * giving the same angles.  *out is freed with gsc_artic_free.
 * GSC_ENOTFOUND for an unknown name (the message lists the known ones),
 * GSC_ERANGE for pose >= n_poses. */
GSC_API int gsc_artic_pose(const char *name, size_t pose, size_t n_poses,
			   uint64_t seed, struct gsc_artic **out,
			   struct gsc_err *err);
GSC_API void gsc_artic_free(struct gsc_artic *a);

/* The joints of a: the number of them, and (when the arrays are not NULL)
 * the first cap of their angles (radians, counter-clockwise on screen,
 * relative to the parent part) and of their positions in the image as o
 * places a (o may be NULL when `at` is). */
GSC_API size_t gsc_artic_joints(const struct gsc_artic *a,
				const struct gsc_shapegen_opts *o,
				double *angle, struct gsc_point *at,
				size_t cap);

/* Renders a placed by o into a new o->width x o->height mask: the centre
 * of a's bounding box goes to (o->cx, o->cy), sizes are multiplied by
 * o->scale (scale 1: the objects are 95 to 145 px across) and a is turned
 * by o->rotation about that centre, as gsc_shapegen_polygon places its
 * shapes.  With o->noise > 0 every part's outline is displaced along its
 * normal by the noise of gsc_shapegen_polygon, a function of the position
 * along the part drawn from o->seed: the same material bumps in every
 * pose.  o->n is not used.  Every part is filled (cairo, no antialiasing)
 * into one surface; only the outer boundary of the union is meaningful.
 * *out is freed with gsc_mask_free.  GSC_ERANGE for bad options. */
GSC_API int gsc_artic_render(const struct gsc_artic *a,
			     const struct gsc_shapegen_opts *o,
			     struct gsc_mask **out, struct gsc_err *err);

/* The ground truth: maps p, a point on the boundary of `from` as placed by
 * ofrom (a traced boundary pixel, say), to *q, where the same material
 * point lies on `to` (a pose of the same object) as placed by oto.  The
 * material point is taken on the part whose outline (without noise) is
 * nearest to p; near a joint, where two outlines meet, either may be
 * chosen.  *q may fall inside to's silhouette where that part is hidden
 * under another in to's pose.  Mapping an instance onto itself with the
 * same placement is the identity.  GSC_EINVAL when from and to are
 * different objects, GSC_ERANGE for a bad placement. */
GSC_API int gsc_artic_map(const struct gsc_artic *from,
			  const struct gsc_shapegen_opts *ofrom,
			  const struct gsc_artic *to,
			  const struct gsc_shapegen_opts *oto,
			  struct gsc_point p, struct gsc_point *q);

/* The part gsc_artic_map takes p (a boundary point of a as placed by o) to
 * lie on: the index of its body in the order of the tree, 0 the root, the
 * k-th joint of gsc_artic_joints carrying body k + 1.  With margin not
 * NULL, *margin receives how much farther (px) the nearest outline of any
 * other part is: small within a px or so of where two parts' outlines
 * meet (at a joint, or where one part crosses another), where the material
 * point is ambiguous. */
GSC_API size_t gsc_artic_part(const struct gsc_artic *a,
			      const struct gsc_shapegen_opts *o,
			      struct gsc_point p, double *margin);

/* Errors of a correspondence against the truth, like
 * gsc_shapegen_match_errors: da and db describe instances a and b as
 * placed by oa and ob (descriptors of their traced renderings).  For every
 * point i of da matched to point to[i] of db, the true match is the point
 * of db nearest to gsc_artic_map of da->p[i], and err[i] (da->n entries)
 * receives the cyclic distance between the arc positions (db->s) of to[i]
 * and the true match, as a fraction of b's perimeter, in [0, 0.5]; a point
 * left unmatched (to[i] >= db->n) gets the worst error, 0.5.
 * Errors as gsc_artic_map. */
GSC_API int gsc_artic_match_errors(const struct gsc_artic *a,
				   const struct gsc_shapegen_opts *oa,
				   const struct gsc_desc *da,
				   const struct gsc_artic *b,
				   const struct gsc_shapegen_opts *ob,
				   const struct gsc_desc *db,
				   const uint32_t *to, double *err);

#ifdef __cplusplus
}
#endif
#endif
