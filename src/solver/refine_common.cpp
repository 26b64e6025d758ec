// src/solver/refine_common.hpp.
#include "solver/refine_common.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "solver/sample_cost.hpp"

namespace lc {

void fill_nan(lc_cell_sigma *s)
{
	double *d = reinterpret_cast<double *>(s);
	for (size_t i = 0; i < sizeof *s / sizeof(double); i++)
		d[i] = std::numeric_limits<double>::quiet_NaN();
}

void add_pose_priors(ceres::Problem *pr, std::vector<std::array<double, 6>> *pose, double sigma_mm,
		     double sigma_deg)
{
	std::vector<int> fixed;
	for (int i = 0; i < 3; i++) {
		if (!(sigma_deg > 0))
			fixed.push_back(i);
		if (!(sigma_mm > 0))
			fixed.push_back(3 + i);
	}
	for (auto &d : *pose) {
		pr->AddResidualBlock(new_pose_prior(sigma_mm, sigma_deg), nullptr, d.data());
		if (!fixed.empty())
			pr->SetManifold(d.data(), new ceres::SubsetManifold(kPoseBlock, fixed));
	}
}

bool run_refinement(ceres::Problem *pr, const RefineOptions &opt, ceres::LinearSolverType plain,
		    std::vector<std::array<double, 6>> *pose, const std::vector<double *> &cell_blocks,
		    ceres::Solver::Summary *sum)
{
	ceres::Solver::Options so;
	so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
	so.linear_solver_type = plain;
	if (!pose->empty()) {
		auto *ord = new ceres::ParameterBlockOrdering;
		for (auto &d : *pose)
			ord->AddElementToGroup(d.data(), 0);
		for (double *b : cell_blocks)
			ord->AddElementToGroup(b, 1);
		so.linear_solver_ordering.reset(ord);
		so.linear_solver_type = ceres::DENSE_SCHUR;
	}
	so.max_num_iterations = opt.max_iterations;
	so.initial_trust_region_radius = opt.initial_trust_region_radius;
	so.function_tolerance = opt.function_tolerance;
	so.parameter_tolerance = 1e-12;
	so.gradient_tolerance = 1e-14;
	so.num_threads = std::max(1, opt.threads);
	so.minimizer_progress_to_stdout = opt.verbose;
	so.logging_type = opt.verbose ? ceres::PER_MINIMIZER_ITERATION : ceres::SILENT;
	ceres::Solve(so, pr, sum);
	bool stalled = false;  // out of iterations but no longer moving
	if (sum->termination_type == ceres::NO_CONVERGENCE && !sum->iterations.empty()) {
		const ceres::IterationSummary &last = sum->iterations.back();
		stalled = last.step_is_successful && std::fabs(last.cost_change) <= 1e-9 * last.cost;
	}
	return sum->termination_type == ceres::CONVERGENCE || stalled;
}

bool packed_covariance(ceres::Problem &pr, const std::vector<const double *> &blocks, const std::vector<int> &offs,
		       const std::vector<int> &sizes, int dim, bool sparse, int threads, Eigen::MatrixXd *C)
{
	ceres::Covariance::Options co;
	co.algorithm_type = sparse ? ceres::SPARSE_QR : ceres::DENSE_SVD;
	co.num_threads = threads;
	ceres::Covariance cov(co);
	if (!cov.Compute(blocks, &pr))
		return false;
	*C = Eigen::MatrixXd::Zero(dim, dim);
	for (size_t a = 0; a < blocks.size(); a++)
		for (size_t b = a; b < blocks.size(); b++) {
			Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> B(sizes[a], sizes[b]);
			if (!cov.GetCovarianceBlock(blocks[a], blocks[b], B.data()))
				return false;
			C->block(offs[a], offs[b], sizes[a], sizes[b]) = B;
			C->block(offs[b], offs[a], sizes[b], sizes[a]) = B.transpose();
		}
	return true;
}

Eigen::VectorXd propagated_sd(const std::function<Eigen::VectorXd(const Eigen::VectorXd &)> &f,
			      const Eigen::VectorXd &x, const Eigen::MatrixXd &C)
{
	const int dim = int(x.size());
	const Eigen::VectorXd y0 = f(x);
	Eigen::MatrixXd J(y0.size(), dim);
	for (int j = 0; j < dim; j++) {
		const double h = 1e-6 * std::max(1.0, std::fabs(x[j]));
		Eigen::VectorXd xp = x, xm = x;
		xp[j] += h, xm[j] -= h;
		Eigen::VectorXd d = f(xp) - f(xm);
		for (int i = 9; i < 12; i++)
			d[i] = std::remainder(d[i], 360.0);
		J.col(j) = d / (2 * h);
	}
	const Eigen::VectorXd var = (J * C * J.transpose()).diagonal();
	return var.unaryExpr([](double v) { return std::sqrt(std::max(0.0, v)); });
}

void set_camera_sigma(const Eigen::VectorXd &sd, lc_cell_sigma *sig)
{
	double *intr[kIntrinsics] = { &sig->fu, &sig->fv, &sig->skew, &sig->u0, &sig->v0,
				      &sig->k1, &sig->k2, &sig->p1, &sig->p2 };
	for (int i = 0; i < kIntrinsics; i++)
		*intr[i] = sd[i];
	for (int i = 0; i < 3; i++) {
		sig->camera_zyx_deg[i] = sd[9 + i];
		sig->camera_t[i] = sd[12 + i];
	}
}

}  // namespace lc
