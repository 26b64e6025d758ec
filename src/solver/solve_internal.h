/* Test-only entry points into the refinement (src/solver/refine.cpp), callable
 * from C: refine from a given start without the closed form, and evaluate the
 * eq. (26) residual of one pixel. Not part of the public API. */
#ifndef LASERCAL_SOLVE_INTERNAL_H
#define LASERCAL_SOLVE_INTERNAL_H

#include <stddef.h>

#include "lasercal/model.h"
#include "lasercal/solver.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct lc_refine_test_options {
	int max_iterations;           /* 0 = evaluate the start only */
	int estimate_distortion;      /* 0 = keep k1 k2 p1 p2 of the start */
	int compute_covariance;
	size_t max_points_per_sample; /* 0 = all */
	/* errors-in-variables and weighting (RefineOptions); 0 = eq. (26) */
	double hand_sigma_mm, hand_sigma_deg;
	double pixel_sigma;           /* needed (> 0) with hand sigmas or robust_loss */
	int robust_loss;
} lc_refine_test_options;

/* Refine `start` on the given samples (plane indices < LC_MAX_PLANES). Fills
 * refined, sigma, converged, rms_px, points, samples, iterations, cost and
 * seconds of `out`. 0, or a negative code with a message in err. */
int lc_refine_test_run(const lc_sample *samples, size_t n, int width, int height,
		       const lc_cell *start, const lc_refine_test_options *opt, lc_solution *out,
		       char *err, size_t err_len);

/* The refinement's residual (signed pixel distance from (u, v) to the stripe
 * of hand pose (hand_R, hand_t) on plane `plane`) for cell `cell`. */
double lc_refine_test_residual_px(const lc_cell *cell, const double hand_R[9],
				  const double hand_t[3], int plane, double u, double v);

/* Largest relative difference between the closed-form gradient of the point
 * residual w.r.t. (fu fv skew u0 v0 k1 k2 p1 p2, l) and the autodiff one. */
double lc_refine_test_gradient_error(const double k[9], const double l[3], double u, double v);

#ifdef __cplusplus
}
#endif
#endif
