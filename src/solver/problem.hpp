// Internal types of the solver shim (C++ only; never exposed through include/).
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include "lasercal/model.h"
#include "lasercal/sample.h"
#include "lasercal/solver.h"

namespace lc {

// One sample as the solver holds it: the C sample it was added as
// (lasercal/sample.h), whose fields it inherits (plane, group, direction,
// step, point_sigma, ...), with the hand pose and the points in Eigen form.
// Made once, at the C boundary, by from_c (shim.cpp). The C sample's pointers
// are not kept: points is NULL (uv holds them), and so are the file names.
struct Sample : lc_sample {
	Eigen::Matrix3d R;  // flange rotation in the base (= hand.R)
	Eigen::Vector3d t;  // flange position in the base, mm (= hand.t)
	std::vector<Eigen::Vector2d> uv;  // stripe centres, distorted pixels

	Sample() : lc_sample{}, R(Eigen::Matrix3d::Identity()), t(Eigen::Vector3d::Zero()) { direction = -1; }
	static Sample from_c(const lc_sample &in);
};

struct Problem {
	std::vector<Sample> samples;
	int width = 0, height = 0;
	int n_planes = 0;  // 1 + the largest plane index
};

// Closed form of Section III-A (src/solver/closed_form.cpp).
struct ClosedFormOptions {
	// Constrained variant: principal point at the image centre, zero skew,
	// fu = fv; used when the full closed form is ill-conditioned.
	bool constrained = false;
	// Radial distortion to remove from the points before the closed form,
	// in pixel units about the image centre: x_u = x_d (1 + c1 r^2 + c2 r^4),
	// r in pixels (so k1 = c1 fu^2, k2 = c2 fu^4 once fu is known).
	double c1 = 0, c2 = 0;
};

// 0 on success; LC_EDEGENERATE with *err naming the failed condition.
int closed_form(const Problem &pb, const ClosedFormOptions &opt, lc_cell *out, std::string *err);

// Plumb-line estimate of (c1, c2) above from the curvature of the stripes
// (images of straight lines). 0 on success.
int estimate_distortion_from_curvature(const Problem &pb, double *c1, double *c2, std::string *err);

// Refinement of eq. (26) with Ceres (src/solver/refine.cpp).
struct RefineOptions {
	int max_iterations = 100;
	bool estimate_distortion = true;
	bool compute_covariance = true;
	int threads = 1;
	bool verbose = false;
	size_t max_points_per_sample = 0;  // 0 = all; a subsample speeds up start selection
	// Levenberg-Marquardt's first trust region: small for a rough start, large
	// (nearly Gauss-Newton) when the start is already close.
	double initial_trust_region_radius = 1e4;
	// Errors-in-variables refinement (refine.cpp, sample_cost.cpp): one
	// correction of each sample's hand pose (3 rotations in the flange frame,
	// 3 translations in the base) with a Gaussian prior of these sigmas, and
	// the points weighted by 1 / pixel_sigma. Both 0 = eq. (26), no pose blocks.
	double hand_sigma_mm = 0, hand_sigma_deg = 0;
	double pixel_sigma = 0;  // px; must be > 0 when the points are weighted
	bool robust = false;     // Cauchy loss on each point, scale from pixel_sigma
	bool use_point_sigma = false;  // weight each sample by its own point_sigma (detector)
};

// One standard deviation of the stripe points across the stripe (px),
// from the scatter of each stripe's points about its own smooth curve (a
// polynomial fit), which hand-pose errors do not change; robust to outliers
// (median absolute deviation). src/solver/pixel_noise.cpp. NaN when no
// stripe has enough points.
double estimate_pixel_sigma(const Problem &pb);

struct RefineResult {
	lc_cell cell{};
	lc_cell_sigma sigma{};
	bool converged = false;
	bool sane = false;   // finite, fu, fv > 0, every point in front of the camera
	double cost = 0;     // 0.5 * sum of squared residuals (px^2)
	double rms_px = 0;
	int iterations = 0;
	size_t points = 0;
	std::vector<std::array<double, 6>> pose_corrections;  // per sample, EIV only (rad, mm)
};

int refine(const Problem &pb, const lc_cell &start, const RefineOptions &opt, RefineResult *out,
	   std::string *err);

}  // namespace lc

// The opaque handle behind include/lasercal/solver.h.
struct lc_solver {
	lc_solver_options opt;
	lc::Problem pb;
	std::string err;  // last error message, for lc_solver_error()
};
