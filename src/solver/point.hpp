// The single-point laser mode of the solver (C++ only): the closed form, the
// refinement and the robust start for a laser ray fixed in the hand frame,
// one image point (the spot) per pose. Same unknowns as the line laser's
// but the laser: intrinsics and distortion, camera pose, working planes, and
// the ray (a point on it and its unit direction in the hand frame).
//
// The structure the closed form uses (src/solver/point_closed_form.cpp):
// at a fixed hand rotation R, a hand translation dt moves the spot on plane
// (n, d) from X0 to X0 + P dt, P = I - D n^T / (n . D), D = R d_E: an oblique
// projection onto the plane along the beam. The image of the spot is then a
// projective map of the translation, x ~ M [dt; 1], with
//     M = mu K R_CB [P | X0 - t_BC]   (3 x 4, the 3 x 3 block of rank 2),
// so per hand orientation a DLT gives M, its null vector the beam direction
// D, and G = R_BC K^-1 satisfies b^T (G M_3x3 - mu I) = 0 for every b with
// b . D = 0 (P is the identity there): linear in (G, mu).
#pragma once

#include <string>

#include "solver/problem.hpp"

namespace lc {

struct PointClosedFormOptions {
	// Constrained variant: principal point at the image centre, zero skew,
	// fu = fv; (R_BC, f) from a small nonlinear fit.
	bool constrained = false;
	// Each orientation's spot map from the pooled rank-2 fit (a homography of
	// the translation across the beam, the beam shared by every orientation)
	// instead of its own DLT.
	bool pooled = true;
	// Radial correction of the spots before the closed form, pixel units
	// about the image centre (as ClosedFormOptions::c1, c2).
	double c1 = 0, c2 = 0;
};

// 0 on success; LC_EDEGENERATE with *err naming what the data lack.
int point_closed_form(const Problem &pb, const PointClosedFormOptions &opt, lc_cell *out, std::string *err);

// The spots' misfit to each orientation's projective spot map (the DLT of
// step 1) after the radial correction (c1, c2): sum of squared pixel
// residuals and its degrees of freedom. 0, or the closed form's refusal.
int point_grid_residual(const Problem &pb, double c1, double c2, double *ss_px, size_t *redundancy,
			std::string *err);

// Radial distortion (c1, c2 as above) that makes each orientation's spots the
// projective image of its translations (the DLT residual least): the spot
// mode's counterpart of the plumb line. 0 on success.
int point_estimate_distortion(const Problem &pb, double *c1, double *c2, std::string *err);

// Refinement: Levenberg-Marquardt over all parameters on the pixel distance
// between each observed spot and the model's (src/solver/point_refine.cpp),
// with the errors-in-variables hand-pose blocks and the weighting of
// RefineOptions (max_points_per_sample is not used). out->rms_px is the RMS
// spot residual per image axis.
// hold_centre: skew, u0 and v0 held at the start's values (the first stage
// of the start's refinement, as the constrained closed form's); planes_only:
// only the working planes refined, the camera and the ray held (the wider
// starts' first stage, src/solver/point_solve.cpp). A result whose beam points
// away from most of its spots is turned round (the spots do not tell its sign).
int point_refine(const Problem &pb, const lc_cell &start, const RefineOptions &opt, RefineResult *out,
		 std::string *err, bool hold_centre = false, bool planes_only = false);

// lc_solver_solve for a point laser (src/solver/point_solve.cpp).
int point_solve(lc_solver *s, lc_solution *out);

}  // namespace lc
