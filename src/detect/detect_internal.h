/* Internals of the stripe detector shared by its files (src/detect/). */
#ifndef LASERCAL_DETECT_INTERNAL_H
#define LASERCAL_DETECT_INTERNAL_H

#include "lasercal/image.h"
#include "lasercal/stripe.h"

/* The laser signal plane of an RGB frame img (minus its laser-off frame bg,
 * may be NULL) for laser colour `color`, into the 16-bit grey image out
 * (reallocated only when its size changes). Samples where the laser's
 * channel reaches `saturation` (0: img's maxval) are set to *flag, which is
 * out's maxval and above every other sample. */
int lc_detect_signal_plane(const lc_image *img, const lc_image *bg, int color, double saturation,
			   lc_image *out, double *flag, lc_diag *diag);

/* mask[Y * NX + X] = 1 for the blocks (blk x blk px, centre at
 * blk X + (blk - 1) / 2) within `reach` px of the polyline uv[0..2n) whose
 * perpendicular foot is on it or at most `overshoot` px beyond its ends;
 * other entries are left alone (the caller clears the mask). */
void lc_detect_band_mask(const double *uv, size_t n, double reach, double overshoot, int blk, int NX,
			 int NY, unsigned char *mask);

/* The unit tangent (*tx, *ty) of the polyline uv[0..2n) (n >= 2) at its
 * segment nearest to (u, v). */
void lc_detect_band_tangent(const double *uv, size_t n, double u, double v, double *tx, double *ty);

/* Solve the small n x n symmetric system A x = b in place by Cholesky (A is
 * overwritten by its factor, b by x); -1 if A is not positive definite. The
 * normal equations of the stripe and spot fits. */
int lc_detect_chol_solve(double *A, double *b, int n);

/* The k-th smallest of a[0..n) (Hoare's selection; a is reordered): the
 * detectors' medians and percentiles. */
float lc_detect_select_k(float *a, int n, int k);

#endif
