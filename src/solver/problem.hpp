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
	// Output (may be null): the groups the start had to do without, and why.
	std::vector<std::string> *left_out = nullptr;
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
	// Stop when an iteration lowers the cost by less than this fraction of
	// it. The test rounds need the fit only to well under its own noise, not
	// to the last digit (solve.cpp).
	double function_tolerance = 1e-12;
	// Errors-in-variables refinement (refine.cpp, sample_cost.cpp): one
	// correction of each sample's hand pose (3 rotations in the flange frame,
	// 3 translations in the base) with a Gaussian prior of these sigmas, and
	// the points weighted by 1 / pixel_sigma. Both 0 = eq. (26), no pose blocks.
	double hand_sigma_mm = 0, hand_sigma_deg = 0;
	double pixel_sigma = 0;  // px; must be > 0 when the points are weighted
	bool robust = false;     // Cauchy loss on each point, scale from pixel_sigma
	bool use_point_sigma = false;  // weight each sample by its own point_sigma (detector)
	// > 0: a Cauchy loss on each sample's sum of squared point residuals, of
	// scale sample_cauchy^2 x (its points) x (the median over the samples of
	// the mean squared residual at the start): a wrong stripe cannot drag
	// the fit (src/solver/refine.cpp). For the starts, before any rejection.
	double sample_cauchy = 0;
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
	// predicted 1-sigma positioning error per plane (RMS over the image grid of
	// lc_positioning_error), from the covariance; NaN without one
	std::array<double, LC_MAX_PLANES> positioning_mm{};
};

int refine(const Problem &pb, const lc_cell &start, const RefineOptions &opt, RefineResult *out,
	   std::string *err);

// The 1-sigma positioning error on each working plane (RMS over the image
// grid of lc_positioning_error) from a refinement's packed parameters x and
// their covariance C (ambient coordinates): x holds fu..p2 (0-8), the camera
// rotation increment w (9-11, rotation R0 exp([w]x)) and t (12-14), and plane
// p's unit normal n and offset d at planes_at + 4 p; the laser's parameters
// between do not enter (src/solver/positioning.cpp). NaN for a plane not
// used, without an image size, or when no grid pixel meets it.
void positioning_sigmas(const Eigen::VectorXd &x, const Eigen::MatrixXd &C, int planes_at,
			const std::vector<char> &used, const double R0[9], int width, int height,
			std::array<double, LC_MAX_PLANES> *out);

// ---- Consistency of each sample with the noise model (src/solver/sample_check.cpp) ----
//
// Against a cell and the commanded hand poses, each sample's point residuals
// split into the part a change of its stripe line explains (beta: 2 numbers,
// the line moved and turned, which a hand-pose error does) and the rest (the
// points about that line's curve, which only image noise moves).
struct SampleCheck {
	size_t points = 0;        // points used (not trimmed)
	size_t trimmed = 0;       // points beyond 5 sigma of the curve, left out
	std::vector<char> out;    // per point: 1 = trimmed
	double rms_px = 0;        // RMS of all its point residuals, px
	double line_rms_px = 0;   // RMS of the line part over its points, px
	double shape_rms_px = 0;  // RMS of the rest (about the curve), px
	double sigma_px = 0;      // the point noise assumed for it
	Eigen::Vector2d beta = Eigen::Vector2d::Zero();   // line misfit (basis of l-perp)
	Eigen::Matrix2d C = Eigen::Matrix2d::Zero();      // its covariance from the point noise
	Eigen::Matrix2d Tmm = Eigen::Matrix2d::Zero();    // per mm^2 of hand position error
	Eigen::Matrix2d Tdeg = Eigen::Matrix2d::Zero();   // per deg^2 of hand orientation error
	double line_q = 0;        // beta' Sigma^-1 beta under the noise model (chi^2, 2 dof)
	double line_q_test = 0;   // the least of it over the splits of the hand noise (line_chi2)
	double shape_ratio = 0;   // shape chi^2 per degree of freedom
	bool valid = false;       // the sample's stripe line could be evaluated
};
// sigma_px[i]: the point noise of sample i. shape_scale: factor on it for the
// 5-sigma trimming (>= 1, the population's excess shape scatter). 0 or the
// number of samples whose stripe misses the model (not valid).
int check_samples(const Problem &pb, const lc_cell &cell, const std::vector<double> &sigma_px,
		  double shape_scale, std::vector<SampleCheck> *out);

// The hand-pose noise (1 sigma per axis) that explains the line misfits of
// the samples with use[i]: restricted maximum likelihood of the two variance
// components (mm, deg) with the point noise known (variance-component
// estimation), corrected for the n_params the cell's fit takes. Robust start
// (the median of the chi^2), so that a minority of wrong samples does not
// carry it. Fills line_q of every sample. false when nothing to estimate.
struct HandNoise {
	double mm = 0, deg = 0;
};
bool estimate_hand_noise(std::vector<SampleCheck> *checks, const std::vector<char> &use, int n_params,
			 HandNoise *out);
// line_q and line_q_test of every sample for a given hand noise.
void line_chi2(std::vector<SampleCheck> *checks, const HandNoise &h);

// ---- Screening before the start (src/solver/screen.cpp) ----
// Within each hand-orientation group the stripe lines of pure translations
// form a pencil linear in the translation: l ~ A + (u . dt) B. Stripes that
// the group's other stripes contradict (a robust fit over subsets) are
// flagged, so that the closed form starts from consistent stripes. c1, c2:
// the plumb-line correction. Returns the flags (1 = the stripe left out of
// the start, 2 = its group agrees on no consensus: the group left out).
std::vector<char> screen_stripes(const Problem &pb, double c1, double c2);

// A working plane the start did without (plane_a = 0) fitted to the stripes
// of its samples: each point's ray from the camera meets the laser plane of
// its hand pose on the working plane. false when fewer than two usable
// stripes (src/solver/screen.cpp).
bool complete_plane(const Problem &pb, lc_cell *cell, int plane);

}  // namespace lc

// The opaque handle behind include/lasercal/solver.h.
struct lc_solver {
	lc_solver_options opt;
	lc::Problem pb;
	std::string err;  // last error message, for lc_solver_error()
};
