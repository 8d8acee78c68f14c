/* desc-priv.h: helpers shared by the descriptor modules (desc.c, sc.c,
 * cmap.c), not part of the public API. */
#ifndef GSC_DESC_PRIV_H
#define GSC_DESC_PRIV_H

#include "gsc-desc.h"

/* Number of samples of the dense curvature signal used for a contour whose
 * descriptor has n points (see the narrative in desc.c). */
size_t desc_signal_len(const struct gsc_desc_opts *o, size_t n);

/* Curvature signal of c at m points equally spaced in arc length from
 * c->p[0] (scale-normalised, convex positive, clipped), written to k.
 * c must be counter-clockwise on screen. */
int desc_curv_signal(const struct gsc_contour *c, const struct gsc_desc_opts *o,
		     size_t m, float *k, struct gsc_err *err);

/* Bin edges, as fractions of the perimeter measured from the point outwards:
 * edge[0] = 0 < edge[1] < ... < edge[nb] = 0.5. */
void desc_bin_edges(const struct gsc_desc_opts *o, double *edge);

/* Shape context of the n points p (a closed polygon): 60 floats per point
 * into v, rows stride floats apart; square-rooted if hellinger; with inner
 * distances and angles if inner, among at most nodes of the points (see
 * sc.c). */
int sc_compute(const struct gsc_point *p, size_t n, float *v, size_t stride,
	       int hellinger, int inner, size_t nodes, struct gsc_err *err);
#define SC_NR 5
#define SC_NT 12
#define SC_DIM (SC_NR * SC_NT)

#endif
