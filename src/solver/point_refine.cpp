// Refinement of the point-laser mode with Ceres (src/solver/point.hpp):
// Levenberg-Marquardt over the intrinsics, the camera pose, the laser ray
// and the working planes on each spot's pixel residual; optionally the
// errors-in-variables hand-pose corrections (the line mode's model,
// residuals.hpp / sample_cost.cpp); then the covariance of the result.
#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/SVD>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>

#include "lasercal/log.h"
#include "solver/point.hpp"
#include "solver/point_residuals.hpp"
#include "solver/refine_common.hpp"
#include "solver/sample_cost.hpp"

namespace lc {
namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();
// Cauchy loss scale in units of the spot noise (as the line mode's points).
const double kCauchyScale = 2.3849;

struct PointParams {
	SpotGeometry geo;
	double k[kIntrinsics];
	double w[3] = { 0, 0, 0 };
	double t[3];
	double dE[3];
	double y[2] = { 0, 0 };
	std::vector<std::array<double, 4>> planes;  // n (3), d

	bool from_cell(const lc_cell &c, int n_planes, std::string *err)
	{
		if (c.laser != LC_LASER_POINT) {
			*err = "start: not a point-laser cell";
			return false;
		}
		const lc_camera &cam = c.camera;
		const double kk[kIntrinsics] = { cam.fu, cam.fv, cam.skew, cam.u0, cam.v0, cam.k1, cam.k2, cam.p1, cam.p2 };
		std::memcpy(k, kk, sizeof k);
		Eigen::Matrix3d R = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(c.camera_in_base.R);
		Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
		Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
		D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
		Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(geo.R0) = svd.matrixU() * D * svd.matrixV().transpose();
		std::memcpy(t, c.camera_in_base.t, sizeof t);
		double q[3], d[3];
		std::memcpy(q, c.laser_point, sizeof q);
		std::memcpy(d, c.laser_dir, sizeof d);
		if (lc_point_ray_normalize(q, d) < 0) {
			*err = "start: laser direction is zero";
			return false;
		}
		std::memcpy(dE, d, sizeof dE);
		std::memcpy(geo.q0, q, sizeof q);
		const Eigen::Vector3d dv(d[0], d[1], d[2]), u0 = dv.unitOrthogonal(), u1 = dv.cross(u0);
		for (int i = 0; i < 3; i++)
			geo.U[2 * i] = u0(i), geo.U[2 * i + 1] = u1(i);
		if (n_planes > LC_MAX_PLANES || n_planes > c.n_planes) {
			*err = "start: fewer working planes than the data uses";
			return false;
		}
		planes.assign(size_t(n_planes), {});
		for (int p = 0; p < n_planes; p++)
			if (lc_plane_from_a(c.plane_a[p], planes[size_t(p)].data(), &planes[size_t(p)][3]) < 0) {
				*err = "start: working plane " + std::to_string(p) + " has a = 0";
				return false;
			}
		return true;
	}

	void rotation(double R[9]) const
	{
		double E[9];
		ceres::AngleAxisToRotationMatrix(w, ceres::RowMajorAdapter3x3(E));
		lc_mat3_mul(geo.R0, E, R);
	}

	void ray(double q[3], double d[3]) const
	{
		for (int i = 0; i < 3; i++) {
			q[i] = geo.q0[i] + geo.U[2 * i] * y[0] + geo.U[2 * i + 1] * y[1];
			d[i] = dE[i];
		}
		lc_point_ray_normalize(q, d);
	}

	void to_cell(lc_cell *c) const
	{
		lc_camera &cam = c->camera;
		cam.fu = k[kFu], cam.fv = k[kFv], cam.skew = k[kSkew], cam.u0 = k[kU0], cam.v0 = k[kV0];
		cam.k1 = k[kK1], cam.k2 = k[kK2], cam.p1 = k[kP1], cam.p2 = k[kP2];
		rotation(c->camera_in_base.R);
		std::memcpy(c->camera_in_base.t, t, sizeof t);
		c->laser = LC_LASER_POINT;
		ray(c->laser_point, c->laser_dir);
		c->laser_a[0] = c->laser_a[1] = c->laser_a[2] = 0;
		c->n_planes = int(planes.size());
		for (size_t p = 0; p < planes.size(); p++)
			for (int i = 0; i < 3; i++)
				c->plane_a[p][i] = planes[p][3] * planes[p][i];
	}
};

struct SpotData {
	double R[9], t[3];
	int plane;
	double u, v;
	double weight = 1;  // 1 / sigma_px for the weighted estimators
};

// Cost of one spot: 2 pixel residuals over k, w, t, dE, y, n_p, d_p[, pose].
template <bool kWithPose>
struct SpotCost {
	const SpotGeometry *g;
	const SpotData *d;

	template <typename T>
	bool eval(const T *k, const T *w, const T *t, const T *dE, const T *y, const T *np, const T *dp, const T *pose,
		  T *res) const
	{
		T x[2], depth, ahead;
		if constexpr (kWithPose) {
			T Rc[9], tc[3];
			hand_pose_corrected(d->R, d->t, pose, Rc, tc);
			spot_unit_plane(*g, Rc, tc, w, t, dE, y, np, dp[0], x, &depth, &ahead);
		} else {
			spot_unit_plane(*g, d->R, d->t, w, t, dE, y, np, dp[0], x, &depth, &ahead);
		}
		spot_residual_px(k, d->u, d->v, x, res);
		res[0] *= d->weight;
		res[1] *= d->weight;
		return true;
	}
	template <typename T>
	bool operator()(const T *k, const T *w, const T *t, const T *dE, const T *y, const T *np, const T *dp,
			T *res) const
	{
		return eval<T>(k, w, t, dE, y, np, dp, nullptr, res);
	}
	template <typename T>
	bool operator()(const T *k, const T *w, const T *t, const T *dE, const T *y, const T *np, const T *dp,
			const T *pose, T *res) const
	{
		return eval<T>(k, w, t, dE, y, np, dp, pose, res);
	}
};

ceres::CostFunction *new_spot_cost(const SpotGeometry *g, const SpotData *d, bool with_pose)
{
	if (with_pose)
		return new ceres::AutoDiffCostFunction<SpotCost<true>, 2, kIntrinsics, 3, 3, 3, 2, 3, 1, kPoseBlock>(
			new SpotCost<true>{ g, d });
	return new ceres::AutoDiffCostFunction<SpotCost<false>, 2, kIntrinsics, 3, 3, 3, 2, 3, 1>(
		new SpotCost<false>{ g, d });
}

// Pixel residual (unweighted) and the beam / camera depths of one spot.
void spot_eval(const PointParams &P, const SpotData &d, const double *pose, double r[2], double *depth,
	       double *ahead)
{
	const std::array<double, 4> &pl = P.planes[size_t(d.plane)];
	double x[2];
	if (pose) {
		double Rc[9], tc[3];
		hand_pose_corrected(d.R, d.t, pose, Rc, tc);
		spot_unit_plane(P.geo, Rc, tc, P.w, P.t, P.dE, P.y, pl.data(), pl[3], x, depth, ahead);
	} else {
		spot_unit_plane(P.geo, d.R, d.t, P.w, P.t, P.dE, P.y, pl.data(), pl[3], x, depth, ahead);
	}
	spot_residual_px(P.k, d.u, d.v, x, r);
}

bool sane(const PointParams &P, const std::vector<SpotData> &data)
{
	for (double v : P.k)
		if (!std::isfinite(v))
			return false;
	for (double v : { P.w[0], P.w[1], P.w[2], P.t[0], P.t[1], P.t[2], P.dE[0], P.dE[1], P.dE[2], P.y[0], P.y[1] })
		if (!std::isfinite(v))
			return false;
	if (!(P.k[kFu] > 0 && P.k[kFv] > 0))
		return false;
	for (const SpotData &d : data) {
		double r[2], depth, ahead;
		spot_eval(P, d, nullptr, r, &depth, &ahead);
		if (!(depth > 0 && ahead > 0 && std::isfinite(r[0]) && std::isfinite(r[1])))
			return false;
	}
	return true;
}

// Contract values (fu..p2, zyx deg, t, ray point, ray direction, plane a) of
// the packed ambient parameters: k 0-8, w 9-11, t 12-14, dE 15-17, y 18-19,
// then n (3) d (1) per plane from 20.
Eigen::VectorXd contract_values(const Eigen::VectorXd &x, const PointParams &P0, int np)
{
	PointParams P = P0;
	for (int i = 0; i < kIntrinsics; i++)
		P.k[i] = x[i];
	for (int i = 0; i < 3; i++)
		P.w[i] = x[9 + i], P.t[i] = x[12 + i], P.dE[i] = x[15 + i];
	P.y[0] = x[18], P.y[1] = x[19];
	Eigen::VectorXd out(21 + 3 * np);
	for (int i = 0; i < kIntrinsics; i++)
		out[i] = x[i];
	double R[9], zyx[3], q[3], d[3];
	P.rotation(R);
	lc_rot_to_zyx_deg(R, zyx);
	P.ray(q, d);
	for (int i = 0; i < 3; i++) {
		out[9 + i] = zyx[i];
		out[12 + i] = x[12 + i];
		out[15 + i] = q[i];
		out[18 + i] = d[i];
	}
	for (int p = 0; p < np; p++)
		for (int i = 0; i < 3; i++)
			out[21 + 3 * p + i] = x[20 + 4 * p + 3] * x[20 + 4 * p + i];
	return out;
}

bool covariance(ceres::Problem &problem, PointParams &P, const std::vector<char> &used, double var_factor,
		bool sparse, int threads, int width, int height, lc_cell_sigma *sig,
		std::array<double, LC_MAX_PLANES> *positioning)
{
	std::vector<const double *> blocks = { P.k, P.w, P.t, P.dE, P.y };
	std::vector<int> offs = { 0, 9, 12, 15, 18 }, sizes = { 9, 3, 3, 3, 2 };
	const int np = int(P.planes.size());
	for (int p = 0; p < np; p++)
		if (used[size_t(p)]) {
			blocks.push_back(P.planes[size_t(p)].data());
			blocks.push_back(&P.planes[size_t(p)][3]);
			offs.push_back(20 + 4 * p), sizes.push_back(3);
			offs.push_back(23 + 4 * p), sizes.push_back(1);
		}
	const int dim = 20 + 4 * np;
	Eigen::MatrixXd C;
	if (!packed_covariance(problem, blocks, offs, sizes, dim, sparse, threads, &C))
		return false;
	C *= var_factor;
	Eigen::VectorXd x(dim);
	for (int i = 0; i < kIntrinsics; i++)
		x[i] = P.k[i];
	for (int i = 0; i < 3; i++)
		x[9 + i] = P.w[i], x[12 + i] = P.t[i], x[15 + i] = P.dE[i];
	x[18] = P.y[0], x[19] = P.y[1];
	for (int p = 0; p < np; p++)
		for (int i = 0; i < 4; i++)
			x[20 + 4 * p + i] = P.planes[size_t(p)][size_t(i)];
	auto contract = [&](const Eigen::VectorXd &v) { return contract_values(v, P, np); };
	const Eigen::VectorXd sd = propagated_sd(contract, x, C);
	set_camera_sigma(sd, sig);
	for (int i = 0; i < 3; i++) {
		sig->laser_point[i] = sd[15 + i];
		sig->laser_dir[i] = sd[18 + i];
	}
	for (int p = 0; p < np; p++)
		for (int i = 0; i < 3; i++)
			sig->plane_a[p][i] = used[size_t(p)] ? sd[21 + 3 * p + i] : kNaN;
	// a pixel back-projected onto a plane does not involve the ray
	positioning_sigmas(x, C, 20, used, P.geo.R0, width, height, positioning);
	return true;
}

}  // namespace

int point_refine(const Problem &pb, const lc_cell &start, const RefineOptions &opt, RefineResult *out,
		 std::string *err, bool hold_centre, bool planes_only)
{
	*out = RefineResult{};
	out->cell = start;
	fill_nan(&out->sigma);
	out->positioning_mm.fill(kNaN);
	PointParams P;
	if (!P.from_cell(start, pb.n_planes, err))
		return LC_EINVAL;
	const bool eiv = opt.hand_sigma_mm > 0 || opt.hand_sigma_deg > 0;
	const bool weighted = eiv || opt.robust;
	if (weighted && !(opt.pixel_sigma > 0 && std::isfinite(opt.pixel_sigma))) {
		*err = "refine: weighted refinement without a spot sigma";
		return LC_EINVAL;
	}
	std::vector<SpotData> data;
	std::vector<char> used(P.planes.size(), 0);
	for (const Sample &s : pb.samples) {
		if (s.uv.size() != 1 || s.plane < 0 || s.plane >= int(P.planes.size())) {
			*err = "refine: a sample without exactly one spot, or of a plane out of range";
			return LC_EINVAL;
		}
		SpotData d;
		for (int i = 0; i < 3; i++) {
			d.t[i] = s.t[i];
			for (int j = 0; j < 3; j++)
				d.R[3 * i + j] = s.R(i, j);
		}
		d.plane = s.plane;
		d.u = s.uv[0].x(), d.v = s.uv[0].y();
		if (weighted)
			d.weight = 1 / (opt.use_point_sigma && s.point_sigma > 0 ? s.point_sigma : opt.pixel_sigma);
		used[size_t(s.plane)] = 1;
		data.push_back(d);
	}
	if (data.empty()) {
		*err = "refine: no spots";
		return LC_EINVAL;
	}
	std::vector<std::array<double, 6>> pose(eiv ? data.size() : 0, std::array<double, 6>{});

	ceres::Problem problem;
	problem.AddParameterBlock(P.k, kIntrinsics);
	std::vector<int> held;
	if (hold_centre)
		held = { kSkew, kU0, kV0 };
	if (!opt.estimate_distortion)
		held.insert(held.end(), { kK1, kK2, kP1, kP2 });
	if (!held.empty())
		problem.SetManifold(P.k, new ceres::SubsetManifold(kIntrinsics, held));
	problem.AddParameterBlock(P.w, 3);
	problem.AddParameterBlock(P.t, 3);
	problem.AddParameterBlock(P.dE, 3, new ceres::SphereManifold<3>());
	problem.AddParameterBlock(P.y, 2);
	for (size_t p = 0; p < P.planes.size(); p++)
		if (used[p]) {
			problem.AddParameterBlock(P.planes[p].data(), 3, new ceres::SphereManifold<3>());
			problem.AddParameterBlock(&P.planes[p][3], 1);
		}
	if (planes_only)
		for (double *b : { P.k, P.w, P.t, P.dE, P.y })
			problem.SetParameterBlockConstant(b);
	for (size_t i = 0; i < data.size(); i++) {
		std::array<double, 4> &pl = P.planes[size_t(data[i].plane)];
		std::vector<double *> blocks = { P.k, P.w, P.t, P.dE, P.y, pl.data(), &pl[3] };
		if (eiv)
			blocks.push_back(pose[i].data());
		ceres::LossFunction *loss = opt.robust ? new ceres::CauchyLoss(kCauchyScale) : nullptr;
		problem.AddResidualBlock(new_spot_cost(&P.geo, &data[i], eiv), loss, blocks);
	}
	if (eiv)
		add_pose_priors(&problem, &pose, opt.hand_sigma_mm, opt.hand_sigma_deg);
	int n_used = 0;
	for (char u : used)
		n_used += u;
	const int tangent_dim = kIntrinsics - int(held.size()) + 3 + 3 + 2 + 2 + 3 * n_used;
	out->points = data.size();
	auto rms_px = [&]() {
		double ss = 0;
		for (size_t i = 0; i < data.size(); i++) {
			double r[2], depth, ahead;
			spot_eval(P, data[i], eiv ? pose[i].data() : nullptr, r, &depth, &ahead);
			ss += r[0] * r[0] + r[1] * r[1];
		}
		return std::sqrt(ss / (2.0 * double(data.size())));
	};

	if (opt.max_iterations <= 0) {
		double cost = 0;
		problem.Evaluate(ceres::Problem::EvaluateOptions(), &cost, nullptr, nullptr, nullptr);
		out->cost = cost;
		out->rms_px = rms_px();
		out->sane = std::isfinite(cost) && sane(P, data);
		return 0;
	}

	std::vector<double *> cell_blocks = { P.k, P.w, P.t, P.dE, P.y };
	for (size_t p = 0; p < P.planes.size(); p++)
		if (used[p]) {
			cell_blocks.push_back(P.planes[p].data());
			cell_blocks.push_back(&P.planes[p][3]);
		}
	ceres::Solver::Summary sum;
	const bool ok = run_refinement(&problem, opt, ceres::DENSE_QR, &pose, cell_blocks, &sum);

	// The spots do not tell the beam's sign (X = p + lambda D is the same
	// point for -D, -lambda): a start whose beam points away from its spots
	// refines to the right minimum with every lambda < 0. Turned round here,
	// not refused as behind the laser.
	{
		size_t behind = 0;
		for (const SpotData &d : data) {
			double r[2], depth, ahead;
			spot_eval(P, d, nullptr, r, &depth, &ahead);
			behind += ahead < 0;
		}
		if (2 * behind > data.size())
			for (double &v : P.dE)
				v = -v;
	}
	P.to_cell(&out->cell);
	out->cost = sum.final_cost;
	out->rms_px = rms_px();
	out->pose_corrections = pose;
	out->iterations = sum.num_successful_steps + sum.num_unsuccessful_steps;
	out->sane = sane(P, data);
	out->converged = ok && out->sane;
	if (!out->sane)
		*err = "refine: result not sane (non-finite, fu <= 0, or spots behind the camera or the laser)";
	else if (!ok)
		*err = "refine: " + sum.message;
	const double dof = 2.0 * double(data.size()) - tangent_dim;
	const double var_factor = weighted ? 1 : dof > 0 ? 2 * sum.final_cost / dof : kNaN;
	if (opt.compute_covariance && out->converged &&
	    !covariance(problem, P, used, var_factor, eiv, opt.threads, pb.width, pb.height, &out->sigma,
			&out->positioning_mm)) {
		fill_nan(&out->sigma);
		out->positioning_mm.fill(kNaN);
		LC_LOG(LC_LOG_WARN, "refine: covariance rank deficient; sigmas not available");
	}
	return 0;
}

}  // namespace lc
