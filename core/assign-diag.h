/* assign-diag.h: the order-preserving DP of one start of B (assign.c),
 * swept by anti-diagonals, DG_VL cells of a diagonal at a time.  Included
 * by assign.c once for each vector width; it defines DG_FN(assign_dp_diag)
 * from the macros
 *   DG_VL     lanes (8 or 16), dividing ASSIGN_LANES
 *   DG_V      float vector of DG_VL lanes; DG_I the int vector, DG_B the
 *             byte vector of as many lanes
 *   DG_SHIFT(p, c)  the vector whose lane 0 is p's last lane and lane l
 *             is c's lane l - 1
 *   DG_ATTR   the target attributes; DG_FN(f) the function's name.
 *
 * Why anti-diagonals.  In a row the horizontal move chains every cell to
 * the one before it (an add and a min, about 6 cycles a cell, and a row's
 * end the branch predictor cannot guess); the cells of one anti-diagonal
 * d = i + k depend only on diagonals d - 1 (up, left) and d - 2
 * (diagonal), so a diagonal's cells are computed side by side, and the
 * chain is one vector add and two mins a diagonal.  Lanes are indexed by
 * the row i itself, chunk j holding rows DG_VL j .. DG_VL j + DG_VL - 1 of
 * the diagonal: then a move from the row above is the same shift of one
 * lane on every diagonal, and each diagonal is stored and read back as
 * whole aligned vectors (which the processor forwards from store to load
 * at once; a vector read one lane off the one written waits for it).
 *
 * Each cell computes exactly what the row recurrence did, with its ties:
 *   dg = D[i-1][k-1] + c, up = D[i-1][k] + occ, t = up < dg ? up : dg,
 *   lf = D[i][k-1] + occ, D[i][k] = lf < t ? lf : t,
 * so the costs are those of the scalar row loop bit for bit.  A cell
 * outside the strip of its row is +inf: its lanes get cost and occlusion
 * +inf, so that every sum into it is +inf; the chunk just before a
 * diagonal's is written +inf too, so that the next two diagonals read
 * +inf there and not a diagonal of three steps before (the window of
 * chunks a diagonal reads lies within the one the diagonal two before
 * wrote, that guard included: a diagonal's first and last rows move by at
 * most one a step, and its last chunk reaches past its last row by
 * enough).  The chunk after is written +inf as well, which costs a store
 * and keeps the argument free of that margin. */

DG_ATTR static float
DG_FN(assign_dp_diag)(const struct assign_diag *g)
{
	const size_t na = g->na, nb = g->nb, s = g->s, e = s + nb, cw = g->cw;
	const float occ = g->occ;
	const float inf = HUGE_VALF;
	DG_V vinf, vocc, lane;
	for (int l = 0; l < DG_VL; l++) {
		vinf[l] = inf;
		vocc[l] = occ;
		lane[l] = (float)l;
	}
	/* Three diagonals, d - 2, d - 1 and d, each with one chunk of
	 * guard before row 0 (x[-1]) and one after the last. */
	const size_t nch = cw / DG_VL;
	DG_V *x[3];
	for (int t = 0; t < 3; t++) {
		x[t] = (DG_V *)g->xd + t * (nch + 2) + 1;
		for (size_t j = 0; j < nch + 1; j++)
			x[t][(ptrdiff_t)j - 1] = vinf;
		x[t][nch] = vinf;
	}
	/* Diagonal s holds the start alone: (0, s) = 0. */
	x[1][0][0] = 0;
	g->dir[0] = ASSIGN_UP; /* stops the traceback */
	DG_V *p2 = x[0], *p1 = x[1], *cur = x[2];
	size_t a = 0, b = 0, m = (s + 1) % nb;
	for (size_t d = s + 1; d <= e + na; d++) {
		/* Rows of diagonal d inside the strip: [a, b], a > b if none. */
		a = g->A[d - s];
		b = g->B[d - s];
		size_t jl = a / DG_VL, jh = b / DG_VL;
		if (jh < jl)
			jh = jl;
		const float *gc = g->gs + m * cw;
		unsigned char *dr = g->dir + (d - s) * cw;
		const float fa = (float)a, fb = (float)b;
		for (size_t j = jl; j <= jh; j++) {
			DG_V c, oc = vocc;
			memcpy(&c, gc + j * DG_VL, sizeof c);
			if (j == jl || j == jh) {
				/* Only the first and last chunks hold rows
				 * outside the strip. */
				DG_V iv = lane + (float)(j * DG_VL);
				DG_I in = (iv >= fa) & (iv <= fb);
				c = (DG_V)(((DG_I)c & in) | ((DG_I)vinf & ~in));
				oc = (DG_V)(((DG_I)vocc & in) | ((DG_I)vinf & ~in));
			}
			DG_V dg = DG_SHIFT(p2[(ptrdiff_t)j - 1], p2[j]) + c;
			DG_V up = DG_SHIFT(p1[(ptrdiff_t)j - 1], p1[j]) + oc;
			DG_V lf = p1[j] + oc;
			DG_I hu = up < dg;
			DG_V t = (DG_V)(((DG_I)up & hu) | ((DG_I)dg & ~hu));
			DG_I hl = lf < t;
			cur[j] = (DG_V)(((DG_I)lf & hl) | ((DG_I)t & ~hl));
			DG_I code = (hu & 1) | (hl & 2);
			DG_B cb = __builtin_convertvector(code, DG_B);
			memcpy(dr + j * DG_VL, &cb, sizeof cb);
		}
		cur[(ptrdiff_t)jl - 1] = vinf;
		cur[jh + 1] = vinf;
		DG_V *t = p2;
		p2 = p1;
		p1 = cur;
		cur = t;
		m = m + 1 == nb ? 0 : m + 1;
	}
	/* The end (na, e) is on the last diagonal, row na. */
	return p1[na / DG_VL][na % DG_VL];
}

#undef DG_VL
#undef DG_V
#undef DG_I
#undef DG_B
#undef DG_SHIFT
#undef DG_ATTR
#undef DG_FN
