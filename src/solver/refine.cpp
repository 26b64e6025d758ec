// Refinement of eq. (26) with Ceres: Levenberg-Marquardt over the intrinsics,
// the camera pose, the laser plane and the working planes, with pixel-space
// point-to-stripe residuals, then the covariance of the result.
#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/QR>
#include <Eigen/SVD>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>

#include "lasercal/log.h"
#include "solver/opencv_model.hpp"
#include "solver/problem.hpp"
#include "solver/refine_common.hpp"
#include "solver/residuals.hpp"
#include "solver/sample_cost.hpp"
#include "solver/solve_internal.h"

namespace lc {
namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();
// Cauchy loss scale in units of the point noise: 95 % efficiency on Gaussian noise.
const double kCauchyScale = 2.3849;

// The parameter blocks. Planes are a unit normal (on a sphere manifold) plus
// an offset, which stays regular for planes through the origin.
struct Params {
	double k[kIntrinsics];
	int model = LC_CAMERA_PAPER;  // the camera model; opencv: k3 in the skew slot
	double R0[9];  // reference camera rotation; R_BC = R0 exp([w]x)
	double w[3] = { 0, 0, 0 };
	double t[3];
	double nE[3], s;
	std::vector<std::array<double, 4>> planes;  // n (3), d

	bool from_cell(const lc_cell &c, int n_planes, std::string *err)
	{
		model = c.camera.model;
		pack_intrinsics(c.camera, k);
		// nearest rotation: a start from a linear closed form need not be exactly orthonormal
		Eigen::Matrix3d R = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(c.camera_in_base.R);
		Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
		Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
		D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
		Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> R0map(R0);
		R0map = svd.matrixU() * D * svd.matrixV().transpose();
		std::memcpy(t, c.camera_in_base.t, sizeof t);
		if (lc_plane_from_a(c.laser_a, nE, &s) < 0) {
			*err = "start: laser plane a = 0";
			return false;
		}
		if (n_planes > LC_MAX_PLANES || n_planes > c.n_planes) {
			*err = "start: fewer working planes than the data uses";
			return false;
		}
		planes.assign(n_planes, {});
		for (int p = 0; p < n_planes; p++) {
			if (lc_plane_from_a(c.plane_a[p], planes[p].data(), &planes[p][3]) < 0) {
				*err = "start: working plane " + std::to_string(p) + " has a = 0";
				return false;
			}
		}
		return true;
	}

	void rotation(double R[9]) const
	{
		double E[9];
		ceres::AngleAxisToRotationMatrix(w, ceres::RowMajorAdapter3x3(E));
		lc_mat3_mul(R0, E, R);
	}

	void to_cell(lc_cell *c) const
	{
		unpack_intrinsics(model, k, &c->camera);
		rotation(c->camera_in_base.R);
		std::memcpy(c->camera_in_base.t, t, sizeof t);
		for (int i = 0; i < 3; i++)
			c->laser_a[i] = s * nE[i];
		c->n_planes = (int)planes.size();
		for (size_t p = 0; p < planes.size(); p++)
			for (int i = 0; i < 3; i++)
				c->plane_a[p][i] = planes[p][3] * planes[p][i];
	}
};

std::vector<SampleData> select_points(const Problem &pb, size_t max_per_sample)
{
	std::vector<SampleData> out;
	out.reserve(pb.samples.size());
	for (const Sample &s : pb.samples) {
		SampleData d;
		for (int i = 0; i < 3; i++) {
			d.t[i] = s.t[i];
			for (int j = 0; j < 3; j++)
				d.R[3 * i + j] = s.R(i, j);
		}
		d.plane = s.plane;
		d.point_sigma = s.point_sigma;
		const size_t n = s.uv.size();
		if (max_per_sample == 0 || n <= max_per_sample) {
			d.uv = PointSpan{ s.uv.data(), n };  // pb outlives the refinement
		} else {
			// evenly spread over the stripe, both ends included
			for (size_t i = 0; i < max_per_sample; i++)
				d.thinned.push_back(s.uv[max_per_sample > 1 ? i * (n - 1) / (max_per_sample - 1) : n / 2]);
			d.uv = PointSpan{ d.thinned.data(), d.thinned.size() };  // a move keeps the buffer
		}
		if (!d.uv.empty())
			out.push_back(std::move(d));
	}
	return out;
}

// Finite, positive focal lengths, and every used point in front of the camera
// (depth along its ray to the laser plane > 0).
bool sane(const Params &P, const std::vector<SampleData> &data)
{
	for (double v : P.k)
		if (!std::isfinite(v))
			return false;
	for (double v : { P.w[0], P.w[1], P.w[2], P.t[0], P.t[1], P.t[2], P.s })
		if (!std::isfinite(v))
			return false;
	for (const auto &pl : P.planes)
		for (double v : pl)
			if (!std::isfinite(v))
				return false;
	if (!(P.k[kFu] > 0 && P.k[kFv] > 0))
		return false;
	// Depth along each point's ray to its working plane (the camera looks at
	// the plate; the laser plane can pass close to the camera centre, where
	// its depth is ill-conditioned).
	double R[9];
	P.rotation(R);
	for (const SampleData &d : data) {
		const std::array<double, 4> &pl = P.planes[d.plane];
		double nc[3];
		lc_mat3_apply_t(R, pl.data(), nc);
		const double dc = pl[3] - (pl[0] * P.t[0] + pl[1] * P.t[1] + pl[2] * P.t[2]);
		for (const Eigen::Vector2d &uv : d.uv) {
			double xu[2];
			camera_undistort(P.model == LC_CAMERA_OPENCV, P.k, uv.x(), uv.y(), xu);
			double z = dc / (nc[0] * xu[0] + nc[1] * xu[1] + nc[2]);
			if (!(z > 0)) {
				LC_LOG(LC_LOG_DEBUG, "refine: pixel (%.1f, %.1f) of plane %d at depth %g", uv.x(), uv.y(),
				       d.plane, z);
				return false;
			}
		}
	}
	return true;
}

void add_parameter_blocks(ceres::Problem *pr, Params *P, const std::vector<char> &used,
			  bool estimate_distortion)
{
	pr->AddParameterBlock(P->k, kIntrinsics);
	if (!estimate_distortion && P->model == LC_CAMERA_OPENCV)
		pr->SetManifold(P->k, new ceres::SubsetManifold(kIntrinsics, { kK1, kK2, kP1, kP2, kK3 }));
	else if (!estimate_distortion)
		pr->SetManifold(P->k, new ceres::SubsetManifold(kIntrinsics, { kK1, kK2, kP1, kP2 }));
	pr->AddParameterBlock(P->w, 3);
	pr->AddParameterBlock(P->t, 3);
	pr->AddParameterBlock(P->nE, 3, new ceres::SphereManifold<3>());
	pr->AddParameterBlock(&P->s, 1);
	for (size_t p = 0; p < P->planes.size(); p++)
		if (used[p]) {
			pr->AddParameterBlock(P->planes[p].data(), 3, new ceres::SphereManifold<3>());
			pr->AddParameterBlock(&P->planes[p][3], 1);
		}
}

// Contract quantities (fu..p2, zyx deg, t, laser a, plane a) as a function of
// the packed ambient parameters, for propagating the covariance numerically.
Eigen::VectorXd contract_values(const Eigen::VectorXd &x, const double R0[9], int n_planes)
{
	Eigen::VectorXd y(18 + 3 * n_planes);
	for (int i = 0; i < kIntrinsics; i++)
		y[i] = x[i];
	double E[9], R[9], w[3] = { x[9], x[10], x[11] };
	ceres::AngleAxisToRotationMatrix(w, ceres::RowMajorAdapter3x3(E));
	lc_mat3_mul(R0, E, R);
	double zyx[3];
	lc_rot_to_zyx_deg(R, zyx);
	for (int i = 0; i < 3; i++) {
		y[9 + i] = zyx[i];
		y[12 + i] = x[12 + i];
		y[15 + i] = x[18] * x[15 + i];  // a = s nE
	}
	for (int p = 0; p < n_planes; p++)
		for (int i = 0; i < 3; i++)
			y[18 + 3 * p + i] = x[19 + 4 * p + 3] * x[19 + 4 * p + i];  // a = d n
	return y;
}

// Covariance of the packed parameters via ceres::Covariance, scaled by the
// residual variance, propagated to the contract's sigmas. false when the
// Jacobian is rank deficient (sigmas stay NaN).
bool covariance(ceres::Problem &problem, Params &P, const std::vector<char> &used, double var_factor,
		bool sparse, int threads, int width, int height, lc_cell_sigma *sig,
		std::array<double, LC_MAX_PLANES> *positioning)
{
	// The problem's Jacobian is the compressed one of SampleCost: the same
	// J^T J as the m point rows, so the same covariance, at a fraction of the
	// cost of a dense SVD of m rows.
	std::vector<const double *> blocks = { P.k, P.w, P.t, P.nE, &P.s };
	const int np = (int)P.planes.size();
	for (int p = 0; p < np; p++)
		if (used[p]) {
			blocks.push_back(P.planes[p].data());
			blocks.push_back(&P.planes[p][3]);
		}
	// Packed ambient layout: k 0-8, w 9-11, t 12-14, nE 15-17, s 18, then
	// per plane n (3) d (1) from 19 (unused planes: zero covariance).
	const int dim = 19 + 4 * np;
	std::vector<int> offs = { 0, 9, 12, 15, 18 }, sizes = { 9, 3, 3, 3, 1 };
	for (int p = 0; p < np; p++)
		if (used[p]) {
			offs.push_back(19 + 4 * p), sizes.push_back(3);
			offs.push_back(22 + 4 * p), sizes.push_back(1);
		}
	// With pose corrections the problem has 6 more parameters per sample;
	// the cell blocks' covariance is still the corresponding part of the
	// inverse of the whole J^T J, i.e. the inverse of the Schur complement
	// (the marginal over the corrections). Sparse QR keeps it fast.
	Eigen::MatrixXd C;
	if (!packed_covariance(problem, blocks, offs, sizes, dim, sparse, threads, &C))
		return false;
	C *= var_factor;
	Eigen::VectorXd x(dim);
	for (int i = 0; i < kIntrinsics; i++)
		x[i] = P.k[i];
	for (int i = 0; i < 3; i++)
		x[9 + i] = P.w[i], x[12 + i] = P.t[i], x[15 + i] = P.nE[i];
	x[18] = P.s;
	for (int p = 0; p < np; p++)
		for (int i = 0; i < 4; i++)
			x[19 + 4 * p + i] = P.planes[p][i];

	auto contract = [&](const Eigen::VectorXd &v) { return contract_values(v, P.R0, np); };
	const Eigen::VectorXd sd = propagated_sd(contract, x, C);
	set_camera_sigma(sd, sig);
	if (P.model == LC_CAMERA_OPENCV)  // its skew slot is k3; skew is held at 0
		sig->k3 = sig->skew, sig->skew = 0;
	for (int i = 0; i < 3; i++)
		sig->laser_a[i] = sd[15 + i];
	for (int p = 0; p < np; p++)
		for (int i = 0; i < 3; i++)
			sig->plane_a[p][i] = used[p] ? sd[18 + 3 * p + i] : kNaN;
	// what it means where the user looks: the positioning error per plane
	positioning_sigmas(x, C, 19, used, P.R0, width, height, positioning);
	return true;
}

}  // namespace

int refine(const Problem &pb, const lc_cell &start, const RefineOptions &opt, RefineResult *out,
	   std::string *err)
{
	*out = RefineResult{};
	out->cell = start;
	fill_nan(&out->sigma);
	out->positioning_mm.fill(kNaN);
	Params P;
	if (!P.from_cell(start, pb.n_planes, err))
		return LC_EINVAL;
	std::vector<SampleData> data = select_points(pb, opt.max_points_per_sample);
	for (SampleData &d : data)
		d.opencv = P.model == LC_CAMERA_OPENCV;
	if (data.empty()) {
		*err = "refine: no stripe points";
		return LC_EINVAL;
	}

	std::vector<char> used(P.planes.size(), 0);
	size_t m = 0;
	for (const SampleData &d : data) {
		if (d.plane < 0 || d.plane >= (int)P.planes.size()) {
			*err = "refine: sample with plane index " + std::to_string(d.plane) + " out of range";
			return LC_EINVAL;
		}
		used[d.plane] = 1;
		m += d.uv.size();
	}
	// The errors-in-variables estimator: a pose correction per sample, and
	// the points (and the robust loss) in units of their noise.
	const bool eiv = opt.hand_sigma_mm > 0 || opt.hand_sigma_deg > 0;
	const bool weighted = eiv || opt.robust;
	if (weighted && !(opt.pixel_sigma > 0 && std::isfinite(opt.pixel_sigma))) {
		*err = "refine: weighted refinement without a pixel sigma";
		return LC_EINVAL;
	}
	if (weighted)
		for (SampleData &d : data) {
			d.sigma_px = opt.use_point_sigma && d.point_sigma > 0 ? d.point_sigma : opt.pixel_sigma;
			d.cauchy_c = opt.robust ? kCauchyScale : 0;
		}
	std::vector<std::array<double, 6>> pose(eiv ? data.size() : 0, std::array<double, 6>{});

	ceres::Problem problem;
	add_parameter_blocks(&problem, &P, used, opt.estimate_distortion);
	std::vector<std::pair<SampleCostBase *, std::vector<double *>>> costs;
	for (size_t i = 0; i < data.size(); i++) {
		const SampleData &d = data[i];
		std::array<double, 4> &pl = P.planes[d.plane];
		std::vector<double *> blocks = { P.k, P.w, P.t, P.nE, &P.s, pl.data(), &pl[3] };
		if (eiv)
			blocks.push_back(pose[i].data());
		costs.emplace_back(new_sample_cost(P.R0, &d, eiv), blocks);
	}
	// The sample-level robust loss: scale from the start's residuals.
	std::vector<double> loss_scale(costs.size(), 0);
	if (opt.sample_cauchy > 0) {
		std::vector<double> msr;
		for (size_t i = 0; i < costs.size(); i++) {
			const double ss = costs[i].first->sum_sq_px(costs[i].second.data());
			loss_scale[i] = ss / (double)data[i].uv.size();
			if (std::isfinite(loss_scale[i]))
				msr.push_back(loss_scale[i]);
		}
		double med = 0;
		if (!msr.empty()) {
			std::nth_element(msr.begin(), msr.begin() + msr.size() / 2, msr.end());
			med = msr[msr.size() / 2];
		}
		// the block's squared norm is the sample's sum of (r / sigma_px)^2
		for (size_t i = 0; i < costs.size(); i++) {
			const double s2 = data[i].sigma_px * data[i].sigma_px;
			loss_scale[i] = opt.sample_cauchy * std::sqrt((double)data[i].uv.size() * std::max(med / s2, 1e-20));
		}
	}
	for (size_t i = 0; i < costs.size(); i++)
		problem.AddResidualBlock(costs[i].first, loss_scale[i] > 0 ? new ceres::CauchyLoss(loss_scale[i]) : nullptr,
					 costs[i].second);
	if (eiv)
		add_pose_priors(&problem, &pose, opt.hand_sigma_mm, opt.hand_sigma_deg);
	int n_used = 0;
	for (char u : used)
		n_used += u;
	const int tangent_dim = (opt.estimate_distortion ? 9 : P.model == LC_CAMERA_OPENCV ? 4 : 5) + 3 + 3 + 2 + 1 + 3 * n_used;
	out->points = m;
	// rms in pixels over the points alone (the cost itself is weighted)
	auto rms_px = [&](double cost) {
		if (!weighted)
			return std::sqrt(2 * cost / (double)m);
		double ss = 0;
		for (const auto &c : costs)
			ss += c.first->sum_sq_px(c.second.data());
		return std::sqrt(ss / (double)m);
	};

	if (opt.max_iterations <= 0) {  // evaluate the start only
		double cost = 0;
		problem.Evaluate(ceres::Problem::EvaluateOptions(), &cost, nullptr, nullptr, nullptr);
		out->cost = cost;
		out->rms_px = rms_px(cost);
		out->sane = std::isfinite(cost) && sane(P, data);
		return 0;
	}

	std::vector<double *> cell_blocks = { P.k, P.w, P.t, P.nE, &P.s };
	for (size_t p = 0; p < P.planes.size(); p++)
		if (used[p]) {
			cell_blocks.push_back(P.planes[p].data());
			cell_blocks.push_back(&P.planes[p][3]);
		}
	ceres::Solver::Summary sum;
	const bool ok = run_refinement(&problem, opt, ceres::DENSE_NORMAL_CHOLESKY, &pose, cell_blocks, &sum);
	if (opt.verbose)
		LC_LOG(LC_LOG_INFO, "refine: %s", sum.FullReport().c_str());

	P.to_cell(&out->cell);
	out->cost = sum.final_cost;
	out->rms_px = rms_px(sum.final_cost);
	out->pose_corrections = pose;
	out->iterations = sum.num_successful_steps + sum.num_unsuccessful_steps;
	out->sane = sane(P, data);
	out->converged = ok && out->sane;
	if (!out->sane)
		*err = "refine: result not sane (non-finite, fu <= 0 or points behind the camera)";
	else if (!ok)
		*err = "refine: " + sum.message;

	// The paper's estimator scales by the residual variance; the weighted
	// one has its noise model given (pixel sigma, hand sigmas).
	const double dof = (double)m - tangent_dim;
	const double var_factor = weighted ? 1 : dof > 0 ? 2 * sum.final_cost / dof : kNaN;
	const auto tc0 = std::chrono::steady_clock::now();
	LC_LOG(LC_LOG_DEBUG, "refine: %d iterations, %d Jacobians, %.4f s (%.4f s linear solver, %.4f s Jacobians)",
	       out->iterations, sum.num_jacobian_evaluations, sum.total_time_in_seconds, sum.linear_solver_time_in_seconds,
	       sum.jacobian_evaluation_time_in_seconds);
	if (opt.compute_covariance && out->converged &&
	    !covariance(problem, P, used, var_factor, eiv, opt.threads, pb.width, pb.height, &out->sigma,
			&out->positioning_mm)) {
		fill_nan(&out->sigma);
		out->positioning_mm.fill(kNaN);
		LC_LOG(LC_LOG_WARN, "refine: covariance rank deficient; sigmas not available");
	}
	if (opt.compute_covariance)
		LC_LOG(LC_LOG_DEBUG, "refine: covariance %.4f s",
		       std::chrono::duration<double>(std::chrono::steady_clock::now() - tc0).count());
	return 0;
}

}  // namespace lc

// --- test entry points (solve_internal.h) ---

extern "C" int lc_refine_test_run(const lc_sample *samples, size_t n, int width, int height,
				  const lc_cell *start, const lc_refine_test_options *o, lc_solution *out,
				  char *err, size_t err_len)
{
	try {
		auto t0 = std::chrono::steady_clock::now();
		lc::Problem pb;
		pb.width = width, pb.height = height;
		for (size_t i = 0; i < n; i++) {
			pb.samples.push_back(lc::Sample::from_c(samples[i]));
			pb.n_planes = std::max(pb.n_planes, samples[i].plane + 1);
		}
		lc::RefineOptions ro;
		ro.max_iterations = o->max_iterations;
		ro.estimate_distortion = o->estimate_distortion;
		ro.compute_covariance = o->compute_covariance;
		ro.max_points_per_sample = o->max_points_per_sample;
		ro.hand_sigma_mm = o->hand_sigma_mm;
		ro.hand_sigma_deg = o->hand_sigma_deg;
		ro.pixel_sigma = o->pixel_sigma;
		ro.robust = o->robust_loss != 0;
		lc::RefineResult rr;
		std::string e;
		int rc = lc::refine(pb, *start, ro, &rr, &e);
		std::memset(out, 0, sizeof *out);
		out->closed_form = *start;
		out->refined = rr.cell;
		out->sigma = rr.sigma;
		out->converged = rr.converged;
		out->rms_px = rr.rms_px;
		out->samples = n;
		out->points = rr.points;
		out->iterations = rr.iterations;
		out->cost = rr.cost;
		out->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
		if (err && err_len)
			snprintf(err, err_len, "%s", e.c_str());
		return rc;
	} catch (const std::exception &ex) {
		if (err && err_len)
			snprintf(err, err_len, "exception: %s", ex.what());
		return LC_EINTERNAL;
	}
}

extern "C" double lc_refine_test_residual_px(const lc_cell *cell, const double hand_R[9],
					     const double hand_t[3], int plane, double u, double v)
{
	lc::Params P;
	std::string e;
	if (!P.from_cell(*cell, plane + 1, &e))
		return lc::kNaN;
	double l[3];
	lc::stripe_image_line(P.R0, hand_R, hand_t, P.w, P.t, P.nE, P.s, P.planes[plane].data(),
			      P.planes[plane][3], l);
	return lc::point_residual_px(P.k, l, u, v);
}

extern "C" double lc_refine_test_gradient_error(const double k[9], const double l[3], double u, double v)
{
	using J = ceres::Jet<double, lc::kIntrinsics + 3>;
	J K[lc::kIntrinsics], L[3];
	for (int i = 0; i < lc::kIntrinsics; i++)
		K[i] = J(k[i], i);
	for (int c = 0; c < 3; c++)
		L[c] = J(l[c], lc::kIntrinsics + c);
	const J r = lc::point_residual_px(K, L, u, v);
	double g[lc::kIntrinsics + 3];
	const double ra = lc::point_residual_px_grad(k, l, u, v, g);
	double worst = std::fabs(ra - r.a) / (1 + std::fabs(r.a));
	for (int i = 0; i < lc::kIntrinsics + 3; i++)
		worst = std::max(worst, std::fabs(g[i] - r.v[i]) / (1e-12 + std::fabs(r.v[i])));
	return worst;
}
