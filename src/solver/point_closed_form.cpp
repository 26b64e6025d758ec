// Closed form of the single-point laser mode (src/solver/point.hpp): no
// initial guess needed.
//
//  0. samples grouped by hand orientation (one rotation R_m, one plane each);
//     translations dt = t - mean(t) of the group; spots in Hartley-normalised
//     pixels (after the optional radial correction);
//  1. per group, x ~ M [dt; 1] by DLT (6 or more poses whose translations
//     span space); the null vector of M's 3 x 3 block is the beam D_m;
//  2. the laser direction in the hand frame, d_E ~ R_m^T D_m, averaged;
//     then pooled (step 2b): with D_m = R_m d_E, each group's spots are a
//     homography of the translation across the beam (8 numbers a group, not
//     11), d_E the one that fits all groups best, and M_m rebuilt from its
//     homography with rank 2 (the DLT alone overfits 10 noisy spots);
//  3. G = R_BC K^-1 and one scale per group from b^T (G M - mu I) = 0 for the
//     two b orthogonal to D_m = R_m d_E (6 rows per group, 4 independent):
//     a null space, then K and R_BC by RQ; or, constrained, K = [f 0 cx; 0 f
//     cy; 0 0 1] and a nonlinear fit of (R_BC, f) with the scales eliminated;
//  4. with G known, G M = mu [P | X0 - t_BC]: mu = trace(G M_3x3) / 2 (P has
//     eigenvalues 1, 1, 0) and c = X0 - t_BC per group; X0 is the spot of the
//     pose (R_m, mean t), X0 = R_m p_E + t + lambda D_m: linear least squares
//     for t_BC, p_E (2 numbers across the beam) and each lambda;
//  5. working planes fitted to the groups' spot positions in the base frame.
//
// What the data must hold: every group 6 poses with translations along
// three independent directions; K and R_BC need two working-plane poses
// with different normals (one plane leaves G undetermined along its
// normal); the camera position and the ray need two hand orientations
// whose rotations differ; and at least three groups in all (the counts of
// step 3 and 4). Each condition is checked and named when it fails.
#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "lasercal/common.h"
#include "solver/geometry.hpp"
#include "solver/point.hpp"

namespace lc {
namespace {

using Eigen::Matrix3d;
using Eigen::MatrixXd;
using Eigen::Vector2d;
using Eigen::Vector3d;
using Eigen::VectorXd;
using Mat34 = Eigen::Matrix<double, 3, 4>;

constexpr int kMinPoses = 6;                  // the DLT's 11 unknowns
constexpr double kMaxGroupRotationDeg = 1.0;  // rotation spread allowed within a group
constexpr double kMinSpanCond = 1e-2;         // translations: sigma_min / sigma_max
constexpr double kMinOrientationDeg = 2.0;    // two orientations "differ"
constexpr double kRankTol = 1e-9;             // relative singular value of a null space's gap

struct PGroup {
	int id = 0, plane = 0;
	Matrix3d R;
	Vector3d tref = Vector3d::Zero();  // mean hand position
	std::vector<size_t> sample;        // indices into Problem::samples
	std::vector<Vector3d> dt;          // translation from tref, mm
	std::vector<Vector2d> x;           // spot, normalised pixels
	Mat34 M;                           // x ~ M [dt; 1], |M_3x3|_F = 1
	Vector3d D;                        // beam direction in the base (unit), R d_E after step 2
	Vector3d D_affine;                 // the beam from the group's affine fit
	bool dlt_rank2 = true;             // the DLT's 3 x 3 block has rank 2 (its null vector is a beam)
};

struct PData {
	std::vector<PGroup> groups;
	Matrix3d T = Matrix3d::Identity();  // pixel -> normalised
	int n_planes = 0;
};

// Two unit vectors spanning the plane orthogonal to unit vector d.
Eigen::Matrix<double, 3, 2> orthogonal_basis(const Vector3d &d)
{
	Eigen::Matrix<double, 3, 2> B;
	B.col(0) = d.unitOrthogonal();
	B.col(1) = d.cross(B.col(0));
	return B;
}

// ---------------------------------------------------------------- step 0 ---

int build_groups(const Problem &pb, const PointClosedFormOptions &opt, PData *D, std::string *err)
{
	if (pb.samples.empty()) {
		*err = "no spots";
		return LC_EDEGENERATE;
	}
	const double cx = 0.5 * pb.width, cy = 0.5 * pb.height;
	std::vector<Vector2d> px(pb.samples.size());
	Vector2d c = Vector2d::Zero();
	for (size_t i = 0; i < pb.samples.size(); i++) {
		const Vector2d &uv = pb.samples[i].uv.at(0);
		Vector2d d(uv.x() - cx, uv.y() - cy);
		const double r2 = d.squaredNorm();
		px[i] = Vector2d(cx, cy) + d * (1 + opt.c1 * r2 + opt.c2 * r2 * r2);
		c += px[i];
	}
	c /= double(px.size());
	double dist = 0;
	for (const auto &p : px)
		dist += (p - c).norm();
	const double s = std::sqrt(2.0) / std::max(dist / double(px.size()), 1e-12);
	D->T << s, 0, -s * c.x(), 0, s, -s * c.y(), 0, 0, 1;

	std::map<int, size_t> index;
	std::vector<Matrix3d> rsum;
	for (size_t i = 0; i < pb.samples.size(); i++) {
		const Sample &sm = pb.samples[i];
		auto it = index.find(sm.group);
		if (it == index.end()) {
			it = index.emplace(sm.group, D->groups.size()).first;
			PGroup g;
			g.id = sm.group;
			g.plane = sm.plane;
			D->groups.push_back(g);
			rsum.push_back(Matrix3d::Zero());
		}
		PGroup &g = D->groups[it->second];
		if (g.plane != sm.plane) {
			*err = strf("group %d appears on planes %d and %d (groups must be unique across planes)", g.id,
				    g.plane, sm.plane);
			return LC_EINVAL;
		}
		g.sample.push_back(i);
		g.tref += sm.t;
		rsum[it->second] += sm.R;
		g.x.push_back((D->T * px[i].homogeneous()).head<2>());
	}
	for (size_t k = 0; k < D->groups.size(); k++) {
		PGroup &g = D->groups[k];
		g.R = nearest_rotation(rsum[k]);
		g.tref /= double(g.sample.size());
		Matrix3d S = Matrix3d::Zero();
		for (size_t i : g.sample) {
			const Sample &sm = pb.samples[i];
			if (rotation_angle_deg(sm.R, g.R) > kMaxGroupRotationDeg) {
				*err = strf("plane %d group %d: the hand rotation varies by %.2f deg within the group",
					    g.plane, g.id, rotation_angle_deg(sm.R, g.R));
				return LC_EDEGENERATE;
			}
			g.dt.push_back(sm.t - g.tref);
			S += g.dt.back() * g.dt.back().transpose();
		}
		if (g.sample.size() < size_t(kMinPoses)) {
			*err = strf("plane %d group %d: %zu spot%s; a hand orientation needs %d or more (a start pose and three translation directions, two steps or more each)",
				    g.plane, g.id, g.sample.size(), g.sample.size() == 1 ? "" : "s", kMinPoses);
			return LC_EDEGENERATE;
		}
		Eigen::SelfAdjointEigenSolver<Matrix3d> es(S);
		const double cond = std::sqrt(std::max(0.0, es.eigenvalues()(0)) / std::max(es.eigenvalues()(2), 1e-300));
		if (!(cond > kMinSpanCond)) {
			*err = strf("plane %d group %d: the translations do not span three independent directions (condition %.2g): a translation along the beam or within a plane does not determine the group's spot map",
				    g.plane, g.id, cond);
			return LC_EDEGENERATE;
		}
	}

	// The counts of steps 3 and 4.
	std::vector<int> per_plane(size_t(std::max(pb.n_planes, 1)), 0);
	for (const auto &g : D->groups)
		per_plane[size_t(g.plane)]++;
	int used = 0;
	for (int n : per_plane)
		used += n > 0;
	if (used < 2) {
		*err = "one working-plane pose only: the intrinsics and the camera rotation need at least two plane poses with different normals";
		return LC_EDEGENERATE;
	}
	if (D->groups.size() < 3) {
		*err = strf("%zu hand orientations in all: the point laser needs at least three (over at least two plane poses)",
			    D->groups.size());
		return LC_EDEGENERATE;
	}
	bool differ = false;
	for (size_t k = 1; k < D->groups.size() && !differ; k++)
		differ = rotation_angle_deg(D->groups[0].R, D->groups[k].R) > kMinOrientationDeg;
	if (!differ) {
		*err = strf("every group has the same hand rotation: the camera position and the laser's ray need two orientations at least %.0f deg apart",
			    kMinOrientationDeg);
		return LC_EDEGENERATE;
	}
	D->n_planes = pb.n_planes;
	return 0;
}

// ---------------------------------------------------------------- step 1 ---

int group_dlt(PGroup *g, bool pooled, std::string *err)
{
	const size_t K = g->x.size();
	// per-group normalisation of the spots and of the translations
	Vector2d c = Vector2d::Zero();
	for (const auto &x : g->x)
		c += x;
	c /= double(K);
	double dist = 0, tn = 0;
	for (size_t i = 0; i < K; i++) {
		dist += (g->x[i] - c).norm();
		tn += g->dt[i].squaredNorm();
	}
	const double sx = std::sqrt(2.0) / std::max(dist / double(K), 1e-15);
	const double st = 1 / std::sqrt(std::max(tn / double(K), 1e-300));
	MatrixXd Q = MatrixXd::Zero(Eigen::Index(2 * K), 12);
	for (size_t i = 0; i < K; i++) {
		Eigen::Vector4d w;
		w << st * g->dt[i], 1;
		const Vector2d x = sx * (g->x[i] - c);
		const Eigen::Index r = Eigen::Index(2 * i);
		Q.block(r, 0, 1, 4) = w.transpose();
		Q.block(r, 8, 1, 4) = -x.x() * w.transpose();
		Q.block(r + 1, 4, 1, 4) = w.transpose();
		Q.block(r + 1, 8, 1, 4) = -x.y() * w.transpose();
	}
	Eigen::JacobiSVD<MatrixXd> svd(Q, Eigen::ComputeFullV);
	const VectorXd &sv = svd.singularValues();
	if (!(sv(10) > kRankTol * sv(0))) {
		*err = strf("plane %d group %d: its %zu spots do not determine the group's spot map (the poses need translations along three independent directions, two steps or more each)",
			    g->plane, g->id, K);
		return LC_EDEGENERATE;
	}
	const VectorXd m = svd.matrixV().col(11);
	Mat34 Mn;
	Mn << m(0), m(1), m(2), m(3), m(4), m(5), m(6), m(7), m(8), m(9), m(10), m(11);
	// undo the normalisations: x = Tn^-1 Mn diag(st, st, st, 1) [dt; 1]
	Matrix3d Tinv;
	Tinv << 1 / sx, 0, c.x(), 0, 1 / sx, c.y(), 0, 0, 1;
	Mat34 M = Tinv * Mn;
	M.leftCols<3>() *= st;
	M /= M.leftCols<3>().norm();
	g->M = M;
	Eigen::JacobiSVD<Matrix3d> s3(M.leftCols<3>(), Eigen::ComputeFullV);
	g->D = s3.matrixV().col(2);
	g->dlt_rank2 = s3.singularValues()(1) > 1e-6 * s3.singularValues()(0);
	if (!g->dlt_rank2 && !pooled) {
		*err = strf("plane %d group %d: the spots move along one line only (the beam grazes the plane?)",
			    g->plane, g->id);
		return LC_EDEGENERATE;
	}
	// The affine fit x = A dt + b: its 2 x 3 block's null vector is the beam
	// too (a noisy DLT's projective row can collapse its 3 x 3 block; the
	// affine fit cannot, and starts the pooled fit in its place).
	MatrixXd L(Eigen::Index(K), 4);
	MatrixXd X(Eigen::Index(K), 2);
	for (size_t i = 0; i < K; i++) {
		L.row(Eigen::Index(i)) << g->dt[i].transpose(), 1;
		X.row(Eigen::Index(i)) = g->x[i].transpose();
	}
	const MatrixXd A = L.colPivHouseholderQr().solve(X);  // 4 x 2
	const Vector3d a0 = A.col(0).head<3>(), a1 = A.col(1).head<3>(), n = a0.cross(a1);
	if (!(n.norm() > 1e-6 * a0.norm() * a1.norm())) {
		*err = strf("plane %d group %d: the spots move along one line only (the beam grazes the plane?)",
			    g->plane, g->id);
		return LC_EDEGENERATE;
	}
	g->D_affine = n.normalized();
	return 0;
}

// ---------------------------------------------------------------- step 2 ---

Vector3d laser_direction(PData *D, bool affine)
{
	Vector3d sum = Vector3d::Zero();
	for (const auto &g : D->groups) {
		Vector3d d = g.R.transpose() * (affine ? g.D_affine : g.D);
		if (sum.squaredNorm() > 0 && d.dot(sum) < 0)
			d = -d;
		sum += d;
	}
	Vector3d dE = sum.normalized();
	for (auto &g : D->groups)
		g.D = g.R * dE;
	return dE;
}

// --------------------------------------------------------------- step 2b ---
// The pooled fit: with the beam D_m = R_m d_E known, P dt only depends on
// y = B_m^T dt (B_m orthogonal to D_m), so each group's spots are a
// homography of y, x ~ H_m [y; 1] (8 numbers, not the DLT's 11), and
// M_m = [H_m(:, 0:2) B_m^T | H_m(:, 2)] has rank 2 by construction. d_E (2
// numbers, shared by every group) is the one that makes the groups'
// homographies fit their spots best (transfer error in normalised pixels).

// Normalised DLT of x ~ H [y; 1]; appends the transfer residuals. False when
// the group's points do not determine H.
bool group_homography(const PGroup &g, const Eigen::Matrix<double, 3, 2> &B, Matrix3d *H, std::vector<double> *res)
{
	const size_t K = g.x.size();
	std::vector<Vector2d> y(K);
	Vector2d cy = Vector2d::Zero(), cx = Vector2d::Zero();
	for (size_t i = 0; i < K; i++) {
		y[i] = B.transpose() * g.dt[i];
		cy += y[i];
		cx += g.x[i];
	}
	cy /= double(K), cx /= double(K);
	double dy = 0, dx = 0;
	for (size_t i = 0; i < K; i++)
		dy += (y[i] - cy).norm(), dx += (g.x[i] - cx).norm();
	const double sy = std::sqrt(2.0) / std::max(dy / double(K), 1e-300);
	const double sx = std::sqrt(2.0) / std::max(dx / double(K), 1e-300);
	MatrixXd Q = MatrixXd::Zero(Eigen::Index(2 * K), 9);
	for (size_t i = 0; i < K; i++) {
		const Vector3d w = (sy * (y[i] - cy)).homogeneous();
		const Vector2d x = sx * (g.x[i] - cx);
		const Eigen::Index r = Eigen::Index(2 * i);
		Q.block(r, 0, 1, 3) = w.transpose();
		Q.block(r, 6, 1, 3) = -x.x() * w.transpose();
		Q.block(r + 1, 3, 1, 3) = w.transpose();
		Q.block(r + 1, 6, 1, 3) = -x.y() * w.transpose();
	}
	Eigen::JacobiSVD<MatrixXd> svd(Q, Eigen::ComputeFullV);
	if (!(svd.singularValues()(7) > kRankTol * svd.singularValues()(0)))
		return false;
	const VectorXd h = svd.matrixV().col(8);
	Matrix3d Hn;
	Hn << h(0), h(1), h(2), h(3), h(4), h(5), h(6), h(7), h(8);
	Matrix3d Tx, Ty;
	Tx << 1 / sx, 0, cx.x(), 0, 1 / sx, cx.y(), 0, 0, 1;
	Ty << sy, 0, -sy * cy.x(), 0, sy, -sy * cy.y(), 0, 0, 1;
	*H = Tx * Hn * Ty;
	if (res)
		for (size_t i = 0; i < K; i++) {
			const Vector3d p = *H * y[i].homogeneous();
			const Vector2d e = p.head<2>() / p(2) - g.x[i];
			res->push_back(e.x());
			res->push_back(e.y());
		}
	return true;
}

// Residuals of every group for the laser direction d_E; empty when a group
// is not determined.
std::vector<double> pooled_residuals(const PData &D, const Vector3d &dE)
{
	std::vector<double> r;
	for (const auto &g : D.groups) {
		Matrix3d H;
		if (!group_homography(g, orthogonal_basis(g.R * dE), &H, &r))
			return {};
	}
	return r;
}

// Levenberg-Marquardt over d_E (2 tangent numbers, numerical Jacobian) from
// the averaged DLT estimate; then each group's rank-2 M and beam from it.
// The fit alone (D untouched): the direction and its cost (infinite when a
// group is not determined).
double pooled_direction(const PData *D, Vector3d *dE_io)
{
	Vector3d dE = *dE_io;
	std::vector<double> r = pooled_residuals(*D, dE);
	if (r.empty())
		return HUGE_VAL;
	auto ss = [](const std::vector<double> &v) {
		double s = 0;
		for (double e : v)
			s += e * e;
		return s;
	};
	double cost = ss(r), lm = 1e-3;
	for (int it = 0; it < 50 && cost > 1e-30; it++) {
		const Eigen::Matrix<double, 3, 2> U = orthogonal_basis(dE);
		const Eigen::Map<const VectorXd> rv(r.data(), Eigen::Index(r.size()));
		MatrixXd J(rv.size(), 2);
		bool ok = true;
		for (int k = 0; k < 2 && ok; k++) {
			const double h = 1e-7;
			const std::vector<double> rk = pooled_residuals(*D, (dE + h * U.col(k)).normalized());
			ok = rk.size() == r.size();
			if (ok)
				J.col(k) = (Eigen::Map<const VectorXd>(rk.data(), rv.size()) - rv) / h;
		}
		if (!ok)
			break;
		const Eigen::Matrix2d Hm = J.transpose() * J;
		Eigen::Matrix2d Hd = Hm;
		Hd.diagonal() += lm * (Hm.diagonal().array() + 1e-18).matrix();
		const Vector2d step = Hd.ldlt().solve(-J.transpose() * rv);
		const Vector3d dt = (dE + U * step).normalized();
		const std::vector<double> rt = pooled_residuals(*D, dt);
		if (rt.size() == r.size() && ss(rt) < cost) {
			const bool small = cost - ss(rt) < 1e-14 * cost;
			dE = dt, r = rt, cost = ss(rt);
			lm = std::max(lm / 3, 1e-12);
			if (small || step.norm() < 1e-14)
				break;
		} else if ((lm *= 4) > 1e12) {
			break;
		}
	}
	*dE_io = dE;
	return cost;
}

// Each group's rank-2 M and beam for d_E.
void pooled_maps(PData *D, const Vector3d &dE)
{
	for (auto &g : D->groups) {
		g.D = g.R * dE;
		const Eigen::Matrix<double, 3, 2> B = orthogonal_basis(g.D);
		Matrix3d H;
		if (!group_homography(g, B, &H, nullptr))
			continue;  // keeps its DLT
		Mat34 M;
		M.leftCols<3>() = H.leftCols<2>() * B.transpose();
		M.col(3) = H.col(2);
		g.M = M / M.leftCols<3>().norm();
	}
}

// ---------------------------------------------------------------- step 3 ---

struct PCamera {
	Matrix3d Kn;   // intrinsics in normalised image coordinates
	Matrix3d RCB;  // base -> camera
};

// Full variant: one null space for (G, mu_1..mu_g).
int camera_full(const PData &D, PCamera *cam, std::string *err)
{
	const Eigen::Index g = Eigen::Index(D.groups.size());
	MatrixXd A = MatrixXd::Zero(6 * g, 9 + g);
	for (Eigen::Index m = 0; m < g; m++) {
		const PGroup &gr = D.groups[size_t(m)];
		const Eigen::Matrix<double, 3, 2> B = orthogonal_basis(gr.D);
		const Matrix3d M = gr.M.leftCols<3>();
		for (int a = 0; a < 2; a++)
			for (int j = 0; j < 3; j++) {
				const Eigen::Index r = 6 * m + 3 * a + j;
				for (int i = 0; i < 3; i++)
					for (int k = 0; k < 3; k++)
						A(r, 3 * i + k) = B(i, a) * M(k, j);
				A(r, 9 + m) = -B(j, a);
			}
	}
	Eigen::JacobiSVD<MatrixXd> svd(A, Eigen::ComputeFullV);
	const VectorXd &sv = svd.singularValues();
	const Eigen::Index n = A.cols();
	if (!(sv(n - 2) > kRankTol * sv(0))) {
		*err = "the spots do not determine K and R_BC (plane poses with too similar normals?)";
		return LC_EDEGENERATE;
	}
	const VectorXd x = svd.matrixV().col(n - 1);
	Matrix3d G;
	G << x(0), x(1), x(2), x(3), x(4), x(5), x(6), x(7), x(8);
	if (!(std::abs(G.determinant()) > 1e-12 * std::pow(G.norm(), 3))) {
		*err = "the estimate of R_BC K^-1 is singular";
		return LC_EDEGENERATE;
	}
	Matrix3d Ainv = G.inverse();
	Ainv /= Ainv.row(2).norm();
	if (Ainv.determinant() < 0)
		Ainv = -Ainv;
	rq3(Ainv, &cam->Kn, &cam->RCB);
	return 0;
}

// Constrained variant: residuals b^T (G M - mu* I) with mu* the best scale of
// each group, G = R_BC Kn^-1, Kn = [f 0 c0; 0 f c1; 0 0 1].
struct ConstrainedPointFit {
	std::vector<Matrix3d> M;
	std::vector<Eigen::Matrix<double, 3, 2>> B;
	Vector2d c;

	VectorXd residuals(const Matrix3d &RBC, double logf) const
	{
		const double f = std::exp(logf);
		Matrix3d Kinv;
		Kinv << 1 / f, 0, -c.x() / f, 0, 1 / f, -c.y() / f, 0, 0, 1;
		const Matrix3d G = RBC * Kinv;
		VectorXd r(Eigen::Index(6 * M.size()));
		for (size_t m = 0; m < M.size(); m++) {
			const Eigen::Matrix<double, 2, 3> Y = B[m].transpose() * G * M[m];
			const Eigen::Matrix<double, 2, 3> Bt = B[m].transpose();
			const double mu = (Y.array() * Bt.array()).sum() / 2;
			const Eigen::Matrix<double, 2, 3> E = Y - mu * Bt;
			for (int a = 0; a < 2; a++)
				for (int j = 0; j < 3; j++)
					r(Eigen::Index(6 * m + 3 * a + j)) = E(a, j);
		}
		return r;
	}

	static Matrix3d rotate(const Matrix3d &R, const Vector3d &w)
	{
		const double a = w.norm();
		return a > 0 ? Matrix3d(R * Eigen::AngleAxisd(a, w / a).toRotationMatrix()) : R;
	}

	// Levenberg-Marquardt from (R, logf) with a numerical Jacobian; returns the cost.
	double run(Matrix3d *R, double *logf) const
	{
		VectorXd r = residuals(*R, *logf);
		double cost = r.squaredNorm(), mu = 1e-3;
		for (int it = 0; it < 100 && cost > 1e-30; it++) {
			MatrixXd J(r.size(), 4);
			for (int k = 0; k < 4; k++) {
				const double h = 1e-7;
				Vector3d w = Vector3d::Zero();
				double lf = *logf;
				if (k < 3)
					w(k) = h;
				else
					lf += h;
				J.col(k) = (residuals(rotate(*R, w), lf) - r) / h;
			}
			const Eigen::Matrix4d H = J.transpose() * J;
			const Eigen::Vector4d b = -J.transpose() * r;
			Eigen::Matrix4d Hd = H;
			Hd.diagonal() += mu * (H.diagonal().array() + 1e-12).matrix();
			const Eigen::Vector4d d = Hd.ldlt().solve(b);
			const Matrix3d Rt = rotate(*R, d.head<3>());
			const double lft = std::clamp(*logf + d(3), std::log(1e-3), std::log(1e3));
			const VectorXd rt = residuals(Rt, lft);
			if (rt.squaredNorm() < cost) {
				*R = Rt;
				*logf = lft;
				r = rt;
				const bool small = cost - rt.squaredNorm() < 1e-14 * cost;
				cost = rt.squaredNorm();
				mu = std::max(mu / 3, 1e-12);
				if (small || d.norm() < 1e-14)
					break;
			} else if ((mu *= 4) > 1e12) {
				break;
			}
		}
		return cost;
	}
};

// The 24 rotations of the cube, each also turned 45 deg about (1, 1, 1):
// starts no farther than ~35 deg from any rotation.
std::vector<Matrix3d> cube_starts()
{
	std::vector<Matrix3d> out;
	const Matrix3d turn = Eigen::AngleAxisd(M_PI / 4, Vector3d(1, 1, 1).normalized()).toRotationMatrix();
	int perm[3] = { 0, 1, 2 };
	do {
		for (int signs = 0; signs < 8; signs++) {
			Matrix3d R = Matrix3d::Zero();
			for (int i = 0; i < 3; i++)
				R(i, perm[i]) = (signs >> i) & 1 ? -1 : 1;
			if (R.determinant() < 0)
				continue;
			out.push_back(R);
			out.push_back(R * turn);
		}
	} while (std::next_permutation(perm, perm + 3));
	return out;
}

int camera_constrained(const Problem &pb, const PData &D, std::vector<PCamera> *cams, std::string *err)
{
	if (pb.width <= 0 || pb.height <= 0) {
		*err = "the constrained closed form needs the image size";
		return LC_EINVAL;
	}
	ConstrainedPointFit fit;
	const Vector3d c = D.T * Vector3d(0.5 * pb.width, 0.5 * pb.height, 1);
	fit.c = c.head<2>();
	for (const auto &g : D.groups) {
		fit.M.push_back(g.M.leftCols<3>());
		fit.B.push_back(orthogonal_basis(g.D));
	}
	struct Minimum {
		double cost;
		Matrix3d R;
		double logf;
	};
	std::vector<Minimum> minima;
	for (const Matrix3d &R0 : cube_starts())
		for (double f0 : { 0.7, 1.5, 3.0, 6.0 }) {
			Minimum m{ 0, R0, std::log(f0) };
			m.cost = fit.run(&m.R, &m.logf);
			bool known = false;
			for (auto &o : minima)
				if (rotation_angle_deg(o.R, m.R) < 0.5 && std::abs(o.logf - m.logf) < 0.01) {
					known = true;
					if (m.cost < o.cost)
						o = m;
				}
			if (!known)
				minima.push_back(m);
		}
	std::sort(minima.begin(), minima.end(), [](const Minimum &a, const Minimum &b) { return a.cost < b.cost; });
	for (size_t k = 0; k < minima.size() && k < 8; k++) {
		const double f = std::exp(minima[k].logf);
		PCamera cam;
		cam.Kn << f, 0, c(0), 0, f, c(1), 0, 0, 1;
		cam.RCB = minima[k].R.transpose();
		cams->push_back(cam);
	}
	return 0;
}

// ---------------------------------------------------------------- step 4 ---

struct PPlacement {
	Vector3d tBC, pE;
	std::vector<double> mu;     // per group
	std::vector<Vector3d> cB;   // per group: X0 - t_BC, base frame
	std::vector<double> lambda; // per group: the beam length to X0
};

// Scales and spot offsets per group; false when most spots would be behind
// this camera (a mirror solution).
bool offsets(const PData &D, const PCamera &cam, PPlacement *pl)
{
	const Matrix3d G = cam.RCB.transpose() * cam.Kn.inverse();
	size_t front = 0;
	for (const auto &g : D.groups) {
		const Eigen::Matrix<double, 3, 4> N = G * g.M;
		const double mu = N.leftCols<3>().trace() / 2;
		pl->mu.push_back(mu);
		pl->cB.push_back(N.col(3) / mu);
		front += (cam.RCB * pl->cB.back())(2) > 0;
	}
	return 2 * front > D.groups.size();
}

// t_BC - R_m U y - lambda_m D_m = tref_m - c_m (p_E = U y, U across the beam).
int place(const PData &D, const Vector3d &dE, PPlacement *pl, std::string *err)
{
	const Eigen::Index g = Eigen::Index(D.groups.size());
	const Eigen::Matrix<double, 3, 2> U = orthogonal_basis(dE);
	MatrixXd A = MatrixXd::Zero(3 * g, 5 + g);
	VectorXd b(3 * g);
	for (Eigen::Index m = 0; m < g; m++) {
		const PGroup &gr = D.groups[size_t(m)];
		A.block(3 * m, 0, 3, 3) = Matrix3d::Identity();
		A.block(3 * m, 3, 3, 2) = -gr.R * U;
		A.block(3 * m, 5 + m, 3, 1) = -gr.D;
		b.segment(3 * m, 3) = gr.tref - pl->cB[size_t(m)];
	}
	VectorXd scale = A.colwise().norm().cwiseMax(1e-300).cwiseInverse();
	Eigen::JacobiSVD<MatrixXd> svd(A * scale.asDiagonal(), Eigen::ComputeThinU | Eigen::ComputeThinV);
	const VectorXd &sv = svd.singularValues();
	if (!(sv(sv.size() - 1) > 1e-10 * sv(0))) {
		*err = "the camera position and the laser's ray are not determined (the hand orientations must differ in more than a turn about the beam)";
		return LC_EDEGENERATE;
	}
	const VectorXd x = scale.asDiagonal() * svd.solve(b);
	pl->tBC = x.head<3>();
	pl->pE = U * x.segment<2>(3);
	pl->lambda.assign(x.data() + 5, x.data() + 5 + g);
	return 0;
}

// ---------------------------------------------------------------- step 5 ---

void fill_cell(const Problem &pb, const PointClosedFormOptions &opt, const PData &D, const PCamera &cam,
	       const Vector3d &dE, const PPlacement &pl, lc_cell *out)
{
	*out = lc_cell{};
	set_camera(D.T.inverse() * cam.Kn, pb.width, pb.height, opt.c1, opt.c2, cam.RCB, pl.tBC, out);
	const Matrix3d G = cam.RCB.transpose() * cam.Kn.inverse();
	out->laser = LC_LASER_POINT;
	for (int i = 0; i < 3; i++) {
		out->laser_point[i] = pl.pE(i);
		out->laser_dir[i] = dE(i);
	}
	lc_point_ray_normalize(out->laser_point, out->laser_dir);
	out->n_planes = D.n_planes;
	for (int p = 0; p < D.n_planes; p++) {
		std::vector<Vector3d> pts;
		for (size_t m = 0; m < D.groups.size(); m++) {
			const PGroup &g = D.groups[m];
			if (g.plane != p)
				continue;
			for (const Vector3d &dt : g.dt)
				pts.push_back(pl.tBC + G * (g.M * dt.homogeneous()) / pl.mu[m]);
		}
		if (pts.size() < 3)
			continue;  // a plane without spots stays 0 (refusal is the caller's)
		const Vector3d a = fit_plane(pts);
		for (int i = 0; i < 3; i++)
			out->plane_a[p][i] = a(i);
	}
}

}  // namespace

int point_grid_residual(const Problem &pb, double c1, double c2, double *ss_px, size_t *redundancy,
			std::string *err)
{
	PointClosedFormOptions opt;
	opt.c1 = c1, opt.c2 = c2;
	PData D;
	LC_TRY(build_groups(pb, opt, &D, err));
	*ss_px = 0;
	*redundancy = 0;
	const double s = D.T(0, 0);
	for (auto &g : D.groups) {
		LC_TRY(group_dlt(&g, true, err));
		for (size_t i = 0; i < g.x.size(); i++) {
			const Vector3d h = g.M * g.dt[i].homogeneous();
			*ss_px += ((h.head<2>() / h(2) - g.x[i]) / s).squaredNorm();
		}
		*redundancy += 2 * g.x.size() - 11;
	}
	return 0;
}

int point_closed_form(const Problem &pb, const PointClosedFormOptions &opt, lc_cell *out, std::string *err)
{
	std::string local;
	if (!err)
		err = &local;
	if (pb.n_planes < 1 || pb.n_planes > LC_MAX_PLANES) {
		*err = strf("%d planes (1..%d)", pb.n_planes, LC_MAX_PLANES);
		return LC_EINVAL;
	}
	if ((opt.c1 != 0 || opt.c2 != 0) && (pb.width <= 0 || pb.height <= 0)) {
		*err = "a distortion correction about the image centre needs the image size";
		return LC_EINVAL;
	}
	for (const Sample &s : pb.samples)
		if (s.uv.size() != 1) {
			*err = strf("a point-laser sample has %zu image points (one spot each)", s.uv.size());
			return LC_EINVAL;
		}
	PData D;
	LC_TRY(build_groups(pb, opt, &D, err));
	bool dlt_rank2 = true;
	for (auto &g : D.groups) {
		LC_TRY(group_dlt(&g, opt.pooled, err));
		dlt_rank2 = dlt_rank2 && g.dlt_rank2;
	}
	Vector3d dE;
	if (opt.pooled) {
		// from the DLTs' beams and from the affine fits' beams; the better fit kept
		Vector3d d_aff = laser_direction(&D, true);
		const double c_aff = pooled_direction(&D, &d_aff);
		dE = d_aff;
		if (dlt_rank2) {
			Vector3d d_dlt = laser_direction(&D, false);
			if (pooled_direction(&D, &d_dlt) < c_aff)
				dE = d_dlt;
		}
		pooled_maps(&D, dE);
	} else {
		dE = laser_direction(&D, false);
	}
	std::vector<PCamera> cams(1);
	if (opt.constrained) {
		cams.clear();
		LC_TRY(camera_constrained(pb, D, &cams, err));
	} else {
		LC_TRY(camera_full(D, &cams[0], err));
	}
	for (const PCamera &cam : cams) {
		PPlacement pl;
		if (!offsets(D, cam, &pl))
			continue;
		LC_TRY(place(D, dE, &pl, err));
		size_t ahead = 0;
		for (double l : pl.lambda)
			ahead += l > 0;
		if (2 * ahead < pl.lambda.size()) {
			// the sign of d_E was arbitrary: the spots lie ahead of the laser
			dE = -dE;
			for (auto &g : D.groups)
				g.D = -g.D;
			for (double &l : pl.lambda)
				l = -l;
		}
		fill_cell(pb, opt, D, cam, dE, pl, out);
		return 0;
	}
	*err = "the closed form puts the spots behind the camera (inconsistent data)";
	return LC_EDEGENERATE;
}

}  // namespace lc
