// What the line laser's and the point laser's refinements share
// (refine.cpp, point_refine.cpp): the pose corrections' priors, the
// Levenberg-Marquardt run, and the covariance of the packed cell vector
// propagated to the reported quantities.
#ifndef LASERCAL_SOLVER_REFINE_COMMON_HPP
#define LASERCAL_SOLVER_REFINE_COMMON_HPP

#include <ceres/ceres.h>

#include <Eigen/Core>
#include <array>
#include <functional>
#include <vector>

#include "lasercal/model.h"
#include "solver/problem.hpp"

namespace lc {

// Every sigma NaN (not available).
void fill_nan(lc_cell_sigma *s);

// The Gaussian prior of every pose correction; a part whose sigma is 0 is
// held at zero (no correction).
void add_pose_priors(ceres::Problem *pr, std::vector<std::array<double, 6>> *pose, double sigma_mm,
		     double sigma_deg);

// Levenberg-Marquardt with opt's iterations, trust region, threads and
// verbosity; `plain` the linear solver without pose corrections, with them
// the corrections are eliminated first (Schur complement on cell_blocks).
// True when it converged, or ran out of iterations no longer moving.
bool run_refinement(ceres::Problem *pr, const RefineOptions &opt, ceres::LinearSolverType plain,
		    std::vector<std::array<double, 6>> *pose, const std::vector<double *> &cell_blocks,
		    ceres::Solver::Summary *sum);

// The covariance C (dim x dim, zero outside the blocks) of a packed vector
// whose parameter block blocks[i] sits at offs[i] with sizes[i] entries.
// False when Ceres finds it rank deficient.
bool packed_covariance(ceres::Problem &pr, const std::vector<const double *> &blocks, const std::vector<int> &offs,
		       const std::vector<int> &sizes, int dim, bool sparse, int threads, Eigen::MatrixXd *C);

// The standard deviations of f(x) when x has covariance C, by central
// differences; f's entries 9-11 are angles in degrees (wrapped at 180).
Eigen::VectorXd propagated_sd(const std::function<Eigen::VectorXd(const Eigen::VectorXd &)> &f,
			      const Eigen::VectorXd &x, const Eigen::MatrixXd &C);

// sd's entries 0-14 (the reported order: fu fv skew u0 v0 k1 k2 p1 p2, the
// camera's zyx angles, its position) into sig.
void set_camera_sigma(const Eigen::VectorXd &sd, lc_cell_sigma *sig);

}  // namespace lc

#endif
