/* match-tiles.h: the register-tiled kernels of the A_S fill (match.c),
 * included once per instruction set with MT_ROWS rows and MT_COLS columns
 * a tile, MT_VEC the vector of MT_COLS floats, MT_ATTR the function
 * attributes and MT_FN(name) the name of that copy.  A tile sums every
 * dimension in MT_ROWS accumulators, one register each: 8 x 16 with
 * AVX-512, 8 x 8 with AVX2 (a 16-float vector there is two registers, and
 * GCC 12 handles such vectors through memory: 8 times slower).  Each entry
 * sums the same products in the same order whatever the tile, so the
 * copies agree bit for bit where both fuse their multiply-adds, and both
 * tile (B of at least 16 points: from 8 to 15 the AVX-512 copy takes the
 * untiled difference form, the AVX2 one the dot form). */

#if MT_ROWS != 8
#error "match_l2_dot hands shapes under 8 points to match_l2's untiled path"
#endif

/* A[i][j] = sum_k (a[i][k] - bt[k][j])^2 over k in [k0, dim); rows of a are
 * stride floats apart, rows of bt bs.  A tile reads one vector of bt and
 * MT_ROWS broadcasts of a per k and stores its result once.  Per entry
 * and dimension it is a subtraction and a multiply-add.  The last tiles
 * of a row or column overlap the ones before; entries both compute come
 * out the same. */
MT_ATTR static void
MT_FN(match_l2)(const float *restrict a, size_t na, size_t stride, size_t k0,
	 size_t dim, const float *restrict bt, size_t nb, size_t bs, float *restrict A)
{
	if (na < MT_ROWS || nb < MT_COLS) {
		for (size_t i = 0; i < na; i++)
			for (size_t j = 0; j < nb; j++) {
				float s = 0;
				for (size_t k = k0; k < dim; k++) {
					float d = a[i * stride + k] - bt[k * bs + j];
					s += d * d;
				}
				A[i * nb + j] = s;
			}
		return;
	}
	for (size_t j1 = 0; j1 < nb; j1 += MT_COLS) {
		size_t j0 = j1 + MT_COLS <= nb ? j1 : nb - MT_COLS;
		for (size_t i0 = 0; i0 < na; i0 += MT_ROWS) {
			size_t i = i0 + MT_ROWS <= na ? i0 : na - MT_ROWS;
			const float *ai = a + i * stride;
			MT_VEC acc[MT_ROWS];
			for (size_t r = 0; r < MT_ROWS; r++)
				acc[r] = (MT_VEC){0};
			for (size_t k = k0; k < dim; k++) {
				MT_VEC b0;
				memcpy(&b0, bt + k * bs + j0, sizeof b0);
				for (size_t r = 0; r < MT_ROWS; r++) {
					MT_VEC d = ai[r * stride + k] - b0;
					acc[r] += d * d;
				}
			}
			for (size_t r = 0; r < MT_ROWS; r++)
				memcpy(A + (i + r) * nb + j0, &acc[r], sizeof acc[r]);
		}
	}
}

/* A[i][j] = sum_k (a[i][k] - bt[k][j])^2 over k in [k0, dim) as
 * |a_i|^2 + |b_j|^2 - 2 a_i . b_j, clamped at 0: one multiply-add an entry
 * where match_l2 takes a subtraction too, which halves the time of the
 * shape-context part (the bulk of the gsc+sc dimensions).  For histograms
 * (square-rooted, entries in [0, 1], norms 1) the rounding error is about
 * 1e-7 against distances of order 0.1; a row against itself gives exactly
 * 0, as the norms and the dot products are summed by the same expression
 * in the same order. */
MT_ATTR static void
MT_FN(match_l2_dot)(const float *restrict a, size_t na, size_t stride, size_t k0,
	     size_t dim, const float *restrict bt, size_t nb, size_t bs, float *restrict A,
	     float *restrict norm_a, float *restrict norm_b)
{
	/* Too small for a tile (and for the norms' 8 lanes): the plain sums
	 * of match_l2, which takes its own untiled path here. */
	if (na < 8 || nb < MT_COLS) {
		MT_FN(match_l2)(a, na, stride, k0, dim, bt, nb, bs, A);
		return;
	}
	/* The norms in 8-float lanes by the very expression of the tiles
	 * below (acc += x * y, fused or not alike), so that a row against
	 * itself cancels exactly; each lane sums its row's squares in the
	 * order of k.  With 16-float vectors, whole blocks of 16 rows by 16
	 * dimensions come in by 16 loads and a transpose in registers, not
	 * 256 gathered floats; the same sums in the same order. */
	size_t ia = 0;
#if MT_COLS == 16
	for (; ia + 16 <= na; ia += 16) {
		MT_VEC acc = (MT_VEC){0};
		size_t k = k0;
		for (; k + 16 <= dim; k += 16) {
			tr_v16 x[16];
			for (size_t r = 0; r < 16; r++)
				memcpy(&x[r], a + (ia + r) * stride + k, sizeof x[r]);
			TR_TRANSPOSE16(x);
			for (size_t t = 0; t < 16; t++)
				acc += x[t] * x[t];
		}
		for (; k < dim; k++) {
			MT_VEC x;
			for (size_t l = 0; l < 16; l++)
				x[l] = a[(ia + l) * stride + k];
			acc += x * x;
		}
		memcpy(norm_a + ia, &acc, sizeof acc);
	}
#endif
	for (size_t i1 = ia; i1 < na; i1 += 8) {
		size_t i0 = i1 + 8 <= na ? i1 : na - 8;
		match_v8 acc;
		memset(&acc, 0, sizeof acc);
		for (size_t k = k0; k < dim; k++) {
			match_v8 x;
			for (size_t l = 0; l < 8; l++)
				x[l] = a[(i0 + l) * stride + k];
			acc += x * x;
		}
		memcpy(norm_a + i0, &acc, sizeof acc);
	}
	for (size_t j1 = 0; j1 < nb; j1 += 8) {
		size_t j0 = j1 + 8 <= nb ? j1 : nb - 8;
		match_v8 acc;
		memset(&acc, 0, sizeof acc);
		for (size_t k = k0; k < dim; k++) {
			match_v8 y;
			memcpy(&y, bt + k * bs + j0, sizeof y);
			acc += y * y;
		}
		memcpy(norm_b + j0, &acc, sizeof acc);
	}
	/* The last tiles of a row or column overlap the one before; the
	 * entries both compute come out the same. */
	for (size_t j1 = 0; j1 < nb; j1 += MT_COLS) {
		size_t j0 = j1 + MT_COLS <= nb ? j1 : nb - MT_COLS;
		for (size_t i0 = 0; i0 < na; i0 += MT_ROWS) {
			size_t i = i0 + MT_ROWS <= na ? i0 : na - MT_ROWS;
			const float *ai = a + i * stride;
			MT_VEC acc[MT_ROWS];
			for (size_t r = 0; r < MT_ROWS; r++)
				acc[r] = (MT_VEC){0};
			for (size_t k = k0; k < dim; k++) {
				MT_VEC b0;
				memcpy(&b0, bt + k * bs + j0, sizeof b0);
				for (size_t r = 0; r < MT_ROWS; r++)
					acc[r] += ai[r * stride + k] * b0;
			}
			for (size_t r = 0; r < MT_ROWS; r++) {
				float dot[MT_COLS], *out = A + (i + r) * nb + j0;
				memcpy(dot, &acc[r], sizeof dot);
				for (size_t j = 0; j < MT_COLS; j++) {
					float d = norm_a[i + r] + norm_b[j0 + j] - 2 * dot[j];
					out[j] = d > 0 ? d : 0;
				}
			}
		}
	}
}

#undef MT_ROWS
#undef MT_COLS
#undef MT_VEC
#undef MT_ATTR
#undef MT_FN
