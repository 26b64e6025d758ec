// Closed-form calibration of Section III-A: no initial guess needed.
//
// Outline (paper notation; see the step comments below):
//  0. one line per stripe image; per group (fixed hand rotation R_m) each
//     sample's translation dt from the group's mean hand position (any
//     recorded poses, no start pose needed: the paper's N directions become
//     the three base axes, the start the mean position);
//  1. crossing points of the stripes of two groups on one plane follow
//     x ~ H w (eq. 8), H = K [I J T] with w = [dt_a; dt_b; 1]: DLT (eq. 9);
//  2. the columns of I (J) are parallel, and their lengths are proportional to
//     the base axes' components of nB: laser normals nB_m (eqs. 13-15), then
//     nE (eq. 17);
//  3. the stripes of group m on plane p are parallel in 3D, so their vanishing
//     point v satisfies nB_m^T G v = 0 with G = R_BC K^-1 (eqs. 18-20): G by a
//     null space, K and R_BC by RQ; or, constrained, K = [f 0 cx; 0 f cy; 0 0 1]
//     and a small nonlinear fit of (R_BC, f). v is the common point of all the
//     group's stripe lines rather than the i/j columns of the homographies
//     (the same point in exact data): at 0.1 px / 0.02 mm / 0.005 deg with
//     12 mm steps it gives ~5x smaller principal-point and t_BC errors;
//  4. crossing points lie on both laser planes: linear least squares for t_BC,
//     the laser offset s and one scale per homography (eqs. 21-25);
//  5. working planes fitted to the crossing points in the base frame.
//
// A group the start cannot use (too few poses, translations not spanning
// three directions, rotation not constant, stripes parallel to every other
// group's) is left out, and so is a plane left with fewer than two groups:
// its plane vector is then 0 in the result (complete_planes in solve.cpp fits
// it from the laser planes); the data are refused only when what is left
// cannot determine the cell, naming what is missing.
//
// Everything works in normalised image coordinates (x_n = T x_pixel, Hartley),
// so K is found as K_n = T K and converted back at the end.
#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "lasercal/common.h"
#include "lasercal/log.h"
#include "solver/geometry.hpp"
#include "solver/problem.hpp"

namespace lc {
namespace {

using Eigen::Matrix3d;
using Eigen::MatrixXd;
using Eigen::Vector2d;
using Eigen::Vector3d;
using Eigen::VectorXd;

// Tolerances. Geometry in mm, angles as sines, image quantities normalised.
constexpr double kMaxGroupRotationDeg = 1.0; // rotation spread allowed within a group
constexpr double kMinDirectionCond = 1e-2;   // sigma_min / sigma_max of the translations
constexpr int kDirs = 3;                      // translation coordinates per group (base axes)
constexpr size_t kMinGroupPoses = 4;          // a reference and three independent moves
constexpr double kMinCrossingSine = 0.02;    // stripes crossing at < ~1.1 deg are skipped
constexpr double kParallelRatio = 25.0;      // union pencil residual vs. the groups' own
constexpr double kMaxCrossingRadius = 50.0;  // crossings farther out (normalised) are skipped

// One stripe image.
struct Stripe {
	size_t sample = 0;  // index into Problem::samples
	Vector3d dt;        // hand translation from the group's mean position, mm
	Vector3d line;      // l . x_n = 0, normalised image coordinates, |(l0, l1)| = 1
	Vector3d t;         // hand position, mm
};

// A hand-orientation group (paper's m) on one plane.
struct Group {
	int id = 0, plane = 0;
	Matrix3d R;                 // hand rotation
	std::vector<Stripe> stripes;
	Vector3d vp;                // vanishing point of the stripes (unit 3-vector)
	double pencil_ss = 0;       // sum of squared line residuals of the vanishing point
	std::vector<Eigen::RowVector3d> normal_eqs; // step 2 rows: row . nB = 0
	Vector3d nB;                // laser normal in the base
	std::string why;            // non-empty: left out of the start, and why
};

struct Crossing {
	int a = 0, b = 0;  // stripe indices in the pair's first and second group
	VectorXd w;        // eq. (8): [s_a e_dir(a); s_b e_dir(b); 1]
};

// Two groups on one plane whose stripes cross.
struct Pair {
	int g1 = 0, g2 = 0;
	std::vector<Crossing> x;
	MatrixXd H;  // 3 x (N1 + N2 + 1), normalised image coordinates
};

struct Data {
	std::vector<Group> groups;
	std::vector<Pair> pairs;
	Matrix3d T = Matrix3d::Identity();  // pixel -> normalised image coordinates
	int n_planes = 0;
	std::vector<std::string> left_out;  // groups (or planes) the start does without, and why
};

struct Camera {
	Matrix3d Kn;   // intrinsics in normalised image coordinates (K_n = T K)
	Matrix3d RCB;  // base -> camera rotation
};

// ---------------------------------------------------------------- step 0 ---

// Hartley normalisation of all (corrected) stripe points.
Matrix3d normalising_transform(const std::vector<std::vector<Vector2d>> &pts)
{
	Vector2d c = Vector2d::Zero();
	size_t n = 0;
	for (const auto &v : pts)
		for (const auto &p : v) {
			c += p;
			n++;
		}
	c /= double(n);
	double dist = 0;
	for (const auto &v : pts)
		for (const auto &p : v)
			dist += (p - c).norm();
	double s = std::sqrt(2.0) / std::max(dist / double(n), 1e-12);
	Matrix3d T;
	T << s, 0, -s * c.x(), 0, s, -s * c.y(), 0, 0, 1;
	return T;
}

// Total least squares line through pixel points, expressed in normalised
// coordinates (x_n = T x); false when the points do not span a line.
bool fit_line(const std::vector<Vector2d> &p, const Matrix3d &T, Vector3d *line)
{
	Vector2d c = Vector2d::Zero();
	std::vector<Vector2d> q(p.size());
	for (size_t i = 0; i < p.size(); i++) {
		q[i] = (T * p[i].homogeneous()).head<2>();
		c += q[i];
	}
	c /= double(q.size());
	Eigen::Matrix2d S = Eigen::Matrix2d::Zero();
	for (const auto &x : q)
		S += (x - c) * (x - c).transpose();
	Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(S);
	if (!(es.eigenvalues()(1) > 1e-24))
		return false;
	Vector2d n = es.eigenvectors().col(0);
	*line << n, -n.dot(c);
	return true;
}

// The nearest rotation to the mean of a group's rotations.
Matrix3d mean_rotation(const std::vector<Matrix3d> &Rs)
{
	Matrix3d S = Matrix3d::Zero();
	for (const auto &R : Rs)
		S += R;
	return nearest_rotation(S);
}

// Each stripe's translation from the group's mean hand position (step 0);
// "" when the group can serve the start, else why not. Any pose may be
// missing: a pure translation's effect on the stripe is linear in it, so any
// reference works, and three independent moves are all step 2 needs.
std::string group_translations(Group *g)
{
	const size_t n = g->stripes.size();
	Vector3d mean = Vector3d::Zero();
	for (const auto &st : g->stripes)
		mean += st.t;
	mean /= double(n);
	Matrix3d S = Matrix3d::Zero();
	for (auto &st : g->stripes) {
		st.dt = st.t - mean;
		S += st.dt * st.dt.transpose();
	}
	Eigen::SelfAdjointEigenSolver<Matrix3d> es(S);
	const Vector3d ev = es.eigenvalues().cwiseMax(0).cwiseSqrt();
	const double cond = ev(2) > 0 ? ev(0) / ev(2) : 0;
	int dims = 0;
	for (int i = 0; i < 3; i++)
		dims += ev(i) > kMinDirectionCond * ev(2) && ev(i) > 0.01;
	if (n < kMinGroupPoses || !(cond > kMinDirectionCond))
		return strf("plane %d group %d: %zu pose%s, translations along %d independent direction%s (condition %.2g): "
			    "fewer than three independent translation directions; record poses moved along a third direction",
			    g->plane, g->id, n, n == 1 ? "" : "s", dims, dims == 1 ? "" : "s", cond);
	return "";
}

// Groups from the samples: rotation, lines and translations (step 0).
int build_groups(const Problem &pb, const ClosedFormOptions &opt, Data *D, std::string *err)
{
	if (pb.samples.empty()) {
		*err = "no samples";
		return LC_EDEGENERATE;
	}
	// Radial correction about the image centre, in pixels (ClosedFormOptions).
	const double cx = 0.5 * pb.width, cy = 0.5 * pb.height;
	std::vector<std::vector<Vector2d>> pts(pb.samples.size());
	for (size_t i = 0; i < pb.samples.size(); i++)
		for (const auto &uv : pb.samples[i].uv) {
			Vector2d d(uv.x() - cx, uv.y() - cy);
			double r2 = d.squaredNorm();
			pts[i].push_back(Vector2d(cx, cy) + d * (1 + opt.c1 * r2 + opt.c2 * r2 * r2));
		}
	D->T = normalising_transform(pts);

	std::map<int, size_t> gindex;
	std::vector<std::vector<Matrix3d>> rots;
	for (size_t i = 0; i < pb.samples.size(); i++) {
		const Sample &sm = pb.samples[i];
		auto it = gindex.find(sm.group);
		if (it == gindex.end()) {
			it = gindex.emplace(sm.group, D->groups.size()).first;
			Group g;
			g.id = sm.group;
			g.plane = sm.plane;
			D->groups.push_back(g);
			rots.emplace_back();
		}
		Group &g = D->groups[it->second];
		if (g.plane != sm.plane) {
			*err = strf("group %d appears on planes %d and %d (groups must be unique across planes)",
				    g.id, g.plane, sm.plane);
			return LC_EINVAL;
		}
		Stripe st;
		st.sample = i;
		st.t = sm.t;
		if (!fit_line(pts[i], D->T, &st.line))
			continue;  // all its points in one place: nothing to cross
		g.stripes.push_back(st);
		rots[it->second].push_back(sm.R);
	}
	for (size_t k = 0; k < D->groups.size(); k++) {
		Group &g = D->groups[k];
		if (g.stripes.empty()) {
			g.why = strf("plane %d group %d: no stripe defines a line", g.plane, g.id);
			continue;
		}
		g.R = mean_rotation(rots[k]);
		for (const auto &R : rots[k])
			if (g.why.empty() && rotation_angle_deg(R, g.R) > kMaxGroupRotationDeg)
				g.why = strf("plane %d group %d: the hand rotation varies by %.2f deg within the group",
					     g.plane, g.id, rotation_angle_deg(R, g.R));
		if (g.why.empty())
			g.why = group_translations(&g);
	}

	// Planes: at least two, each with at least two groups.
	std::vector<int> per_plane(size_t(pb.n_planes), 0);
	for (const auto &g : D->groups)
		per_plane[size_t(g.plane)]++;
	int used = 0;
	for (int c : per_plane)
		used += c > 0;
	if (used < 2) {
		*err = strf("one plane pose only: the intrinsics need at least two working-plane poses (got %d); "
			    "record stripes on another pose of the working plane",
			    used);
		return LC_EDEGENERATE;
	}
	D->n_planes = pb.n_planes;
	return 0;
}

// ---------------------------------------------------------------- step 1 ---

// The common point of a group's stripe lines (they are parallel in 3D):
// smallest right singular vector of the stacked lines; *ss the residual.
Vector3d pencil_point(const std::vector<const Stripe *> &st, double *ss)
{
	MatrixXd L(st.size(), 3);
	for (size_t i = 0; i < st.size(); i++)
		L.row(Eigen::Index(i)) = st[i]->line.transpose();
	Eigen::JacobiSVD<MatrixXd> svd(L, Eigen::ComputeFullV);
	// fewer than three lines (a group cut short): they meet exactly, and
	// the singular values stop short of the third
	const auto &sv = svd.singularValues();
	*ss = sv.size() > 2 ? sv(2) * sv(2) : 0.0;
	return svd.matrixV().col(2);
}

void vanishing_points(Data *D)
{
	for (auto &g : D->groups) {
		std::vector<const Stripe *> st;
		for (const auto &s : g.stripes)
			st.push_back(&s);
		g.vp = pencil_point(st, &g.pencil_ss);
	}
}

// Stripes of two groups are parallel in 3D when the union of their lines is
// still one pencil: its residual is no larger than the groups' own.
bool stripes_parallel(const Group &a, const Group &b)
{
	std::vector<const Stripe *> st;
	for (const auto &s : a.stripes)
		st.push_back(&s);
	for (const auto &s : b.stripes)
		st.push_back(&s);
	double ss;
	pencil_point(st, &ss);
	return ss <= kParallelRatio * (a.pencil_ss + b.pencil_ss) + 1e-20 * double(st.size());
}

void crossings(const Data &D, Pair *P)
{
	const Group &g1 = D.groups[size_t(P->g1)], &g2 = D.groups[size_t(P->g2)];
	const int N1 = kDirs, N2 = kDirs;
	for (size_t a = 0; a < g1.stripes.size(); a++)
		for (size_t b = 0; b < g2.stripes.size(); b++) {
			const Stripe &sa = g1.stripes[a], &sb = g2.stripes[b];
			double sine = std::abs(sa.line(0) * sb.line(1) - sa.line(1) * sb.line(0));
			Vector3d x = sa.line.cross(sb.line);
			if (sine < kMinCrossingSine || x.head<2>().norm() > kMaxCrossingRadius * std::abs(x(2)))
				continue;
			Crossing c;
			c.a = int(a);
			c.b = int(b);
			c.w = VectorXd::Zero(N1 + N2 + 1);
			c.w.head(N1) = sa.dt;
			c.w.segment(N1, N2) = sb.dt;
			c.w(N1 + N2) = 1;
			P->x.push_back(c);
		}
}

// DLT of eq. (9) with Hartley normalisation of the crossings and scaling of w.
int homography(const Data &D, Pair *P, std::string *err)
{
	const Group &g1 = D.groups[size_t(P->g1)], &g2 = D.groups[size_t(P->g2)];
	const Eigen::Index n = Eigen::Index(2 * kDirs + 1);
	const size_t K = P->x.size();
	std::vector<Vector2d> x(K);
	Vector2d c = Vector2d::Zero();
	double wscale = 0;
	size_t wn = 0;
	for (size_t k = 0; k < K; k++) {
		Vector3d h = g1.stripes[size_t(P->x[k].a)].line.cross(g2.stripes[size_t(P->x[k].b)].line);
		x[k] = h.head<2>() / h(2);
		c += x[k];
		for (Eigen::Index i = 0; i + 1 < n; i++)
			if (P->x[k].w(i) != 0) {
				wscale += P->x[k].w(i) * P->x[k].w(i);
				wn++;
			}
	}
	if (2 * K < size_t(3 * n - 1) || wn == 0) {
		*err = strf("plane %d groups %d and %d: only %zu usable stripe crossings", g1.plane,
			    g1.id, g2.id, K);
		return LC_EDEGENERATE;
	}
	c /= double(K);
	double dist = 0;
	for (const auto &p : x)
		dist += (p - c).norm();
	double sx = std::sqrt(2.0) / std::max(dist / double(K), 1e-15);
	double sw = 1 / std::sqrt(wscale / double(wn));

	MatrixXd Q = MatrixXd::Zero(Eigen::Index(2 * K), 3 * n);
	for (size_t k = 0; k < K; k++) {
		VectorXd w = P->x[k].w * sw;
		w(n - 1) = 1;
		Vector2d u = (x[k] - c) * sx;
		Eigen::Index r = Eigen::Index(2 * k);
		Q.block(r, 0, 1, n) = w.transpose();
		Q.block(r, 2 * n, 1, n) = -u.x() * w.transpose();
		Q.block(r + 1, n, 1, n) = w.transpose();
		Q.block(r + 1, 2 * n, 1, n) = -u.y() * w.transpose();
	}
	Eigen::JacobiSVD<MatrixXd> svd(Q, Eigen::ComputeFullV);
	const VectorXd &sv = svd.singularValues();
	if (!(sv(3 * n - 2) > 1e-9 * sv(0))) {
		*err = strf("plane %d groups %d and %d: the stripe crossings do not determine the homography",
			    g1.plane, g1.id, g2.id);
		return LC_EDEGENERATE;
	}
	VectorXd h = svd.matrixV().col(3 * n - 1);
	MatrixXd Hn(3, n);
	for (int r = 0; r < 3; r++)
		Hn.row(r) = h.segment(r * n, n).transpose();
	// Undo the normalisations: x = Tp^-1 Hn Dw w.
	Matrix3d Tp_inv;
	Tp_inv << 1 / sx, 0, c.x(), 0, 1 / sx, c.y(), 0, 0, 1;
	VectorXd dw = VectorXd::Constant(n, sw);
	dw(n - 1) = 1;
	P->H = Tp_inv * Hn * dw.asDiagonal();
	P->H /= P->H.norm();
	return 0;
}

// All crossing pairs of usable groups on each plane (step 1); then only the
// groups that cross another are kept (D->groups renumbered), the others
// noted in D->left_out. A pair whose homography fails is skipped.
int build_pairs(Data *D, std::string *err)
{
	vanishing_points(D);
	std::vector<int> pairs_of_group(D->groups.size(), 0);
	std::vector<std::string> plane_why(size_t(D->n_planes));
	for (int p = 0; p < D->n_planes; p++) {
		int n_usable = 0, n_parallel = 0, n_groups = 0;
		for (const Group &g : D->groups)
			if (g.plane == p) {
				n_groups++;
				n_usable += g.why.empty();
			}
		for (size_t a = 0; a < D->groups.size(); a++)
			for (size_t b = a + 1; b < D->groups.size(); b++) {
				const Group &g1 = D->groups[a], &g2 = D->groups[b];
				if (g1.plane != p || g2.plane != p || !g1.why.empty() || !g2.why.empty())
					continue;
				if (stripes_parallel(g1, g2)) {
					n_parallel++;
					continue;
				}
				Pair P;
				P.g1 = int(a);
				P.g2 = int(b);
				crossings(*D, &P);
				std::string e;
				if (homography(*D, &P, &e) < 0) {
					LC_LOG(LC_LOG_DEBUG, "closed form: %s", e.c_str());
					continue;
				}
				D->pairs.push_back(P);
				pairs_of_group[a]++;
				pairs_of_group[b]++;
			}
		if (n_groups == 0)
			continue;
		if (n_usable < 2)
			plane_why[size_t(p)] = strf("plane %d has %d hand-orientation group%s the closed form can use (of %d): "
						    "at least two are needed for crossing stripes; record another hand orientation on plane %d",
						    p, n_usable, n_usable == 1 ? "" : "s", n_groups, p);
		else if (n_parallel > 0 && n_parallel == n_usable * (n_usable - 1) / 2)
			plane_why[size_t(p)] = strf("plane %d: all stripes parallel (the groups' stripes never cross; give the groups different hand rotations)",
						    p);
	}
	for (size_t k = 0; k < D->groups.size(); k++) {
		Group &g = D->groups[k];
		if (g.why.empty() && pairs_of_group[k] == 0)
			g.why = plane_why[size_t(g.plane)].empty()
					? strf("plane %d group %d: its stripes are parallel to those of every other group on the plane",
					       g.plane, g.id)
					: plane_why[size_t(g.plane)];
	}
	// keep the crossing groups, renumbered
	std::vector<int> renum(D->groups.size(), -1);
	std::vector<Group> kept;
	std::vector<char> plane_kept(size_t(D->n_planes), 0);
	for (size_t k = 0; k < D->groups.size(); k++) {
		if (!D->groups[k].why.empty()) {
			D->left_out.push_back(D->groups[k].why);
			continue;
		}
		renum[k] = int(kept.size());
		plane_kept[size_t(D->groups[k].plane)] = 1;
		kept.push_back(std::move(D->groups[k]));
	}
	D->groups.swap(kept);
	for (Pair &P : D->pairs)
		P.g1 = renum[size_t(P.g1)], P.g2 = renum[size_t(P.g2)];
	int planes = 0;
	for (char c : plane_kept)
		planes += c;
	if (planes < 2) {
		// what stands in the way, plane by plane (or group by group)
		std::string why;
		for (int p = 0; p < D->n_planes; p++)
			if (!plane_kept[size_t(p)] && !plane_why[size_t(p)].empty())
				why += (why.empty() ? "" : "; ") + plane_why[size_t(p)];
		for (const std::string &w : D->left_out)
			if (why.find(w) == std::string::npos && why.size() < 2000)
				why += (why.empty() ? "" : "; ") + w;
		*err = strf("%d working-plane pose%s with crossing stripes (the intrinsics need two): ", planes,
			    planes == 1 ? "" : "s") +
		       why;
		return LC_EDEGENERATE;
	}
	return 0;
}

// ---------------------------------------------------------------- step 2 ---

// Columns [first, first + 3) of H are parallel (images of one direction) with
// lengths rho_n ~ e_n . nB (e_n the base axes): add (rho_a e_b - rho_b e_a) . nB = 0.
void add_normal_equations(const MatrixXd &H, int first, Group *g)
{
	const int N = kDirs;
	const Matrix3d E = Matrix3d::Identity();
	MatrixXd C = H.middleCols(first, N);
	Eigen::JacobiSVD<MatrixXd> svd(C, Eigen::ComputeThinU);
	VectorXd rho = C.transpose() * svd.matrixU().col(0);
	rho /= rho.norm();
	for (int a = 0; a < N; a++)
		for (int b = a + 1; b < N; b++)
			g->normal_eqs.push_back(
				(rho(a) * E.col(b) - rho(b) * E.col(a)).transpose());
}

// Laser normals per group, then the one in the hand frame (eq. 17); returns nE.
int laser_normals(Data *D, Vector3d *nE, std::string *err)
{
	for (const auto &P : D->pairs) {
		Group &g1 = D->groups[size_t(P.g1)], &g2 = D->groups[size_t(P.g2)];
		add_normal_equations(P.H, 0, &g1);  // I columns: lengths follow m1's nB
		add_normal_equations(P.H, kDirs, &g2);
	}
	Vector3d sum = Vector3d::Zero();
	for (auto &g : D->groups) {
		MatrixXd A(g.normal_eqs.size(), 3);
		for (size_t r = 0; r < g.normal_eqs.size(); r++)
			A.row(Eigen::Index(r)) = g.normal_eqs[r];
		Eigen::JacobiSVD<MatrixXd> svd(A, Eigen::ComputeFullV);
		if (A.rows() < 2 || !(svd.singularValues()(1) > 1e-9 * svd.singularValues()(0))) {
			*err = strf("plane %d group %d: the laser normal is not determined (are the translation directions independent?)",
				    g.plane, g.id);
			return LC_EDEGENERATE;
		}
		Vector3d nEm = g.R.transpose() * svd.matrixV().col(2);
		// nB is known up to sign: align all hand-frame normals with the first.
		if (sum.squaredNorm() > 0 && nEm.dot(sum) < 0)
			nEm = -nEm;
		sum += nEm;
	}
	*nE = sum.normalized();
	for (auto &g : D->groups)
		g.nB = g.R * *nE;
	return 0;
}

// ---------------------------------------------------------------- step 3 ---

// Full variant: G = R_BC K^-1 from nB_m^T G v_m = 0, one row per (plane, group).
int camera_full(const Data &D, Camera *cam, std::string *err)
{
	const Eigen::Index n = Eigen::Index(D.groups.size());
	if (n < 8) {
		*err = strf("only %ld (plane, group) vanishing directions: the full closed form needs 8 (e.g. 3 planes x 3 groups); try the constrained variant, or record more hand orientations",
			    long(n));
		return LC_EDEGENERATE;
	}
	MatrixXd Q(n, 9);
	for (Eigen::Index k = 0; k < n; k++) {
		const Group &g = D.groups[size_t(k)];
		for (int i = 0; i < 3; i++)
			Q.block(k, 3 * i, 1, 3) = g.nB(i) * g.vp.transpose();
	}
	Eigen::JacobiSVD<MatrixXd> svd(Q, Eigen::ComputeFullV);
	if (!(svd.singularValues()(7) > 1e-9 * svd.singularValues()(0))) {
		*err = "the vanishing directions do not determine K and R_BC (plane poses too similar?)";
		return LC_EDEGENERATE;
	}
	VectorXd g = svd.matrixV().col(8);
	Matrix3d G;
	G << g(0), g(1), g(2), g(3), g(4), g(5), g(6), g(7), g(8);
	if (!(std::abs(G.determinant()) > 1e-12 * std::pow(G.norm(), 3))) {
		*err = "the estimate of R_BC K^-1 is singular";
		return LC_EDEGENERATE;
	}
	Matrix3d A = G.inverse();  // = K R_CB up to scale
	A /= A.row(2).norm();
	if (A.determinant() < 0)
		A = -A;
	rq3(A, &cam->Kn, &cam->RCB);
	return 0;
}

// Constrained variant: K_n = [f 0 c0; 0 f c1; 0 0 1] (c = the image centre,
// normalised) and unknown (R_BC, f). Residual per (plane, group):
// r = nB^T R_BC u, u = unit(K_n^-1 v) ~ (v0 - c0 v2, v1 - c1 v2, f v2).
struct ConstrainedFit {
	std::vector<Vector3d> nB, v;  // v already shifted by the principal point
	Matrix3d R;                   // R_BC
	double logf = 0;

	double residuals(const Matrix3d &Rt, double lf, VectorXd *r, MatrixXd *J) const
	{
		const size_t n = nB.size();
		r->resize(Eigen::Index(n));
		if (J)
			J->resize(Eigen::Index(n), 4);
		const double f = std::exp(lf);
		for (size_t k = 0; k < n; k++) {
			Vector3d vt(v[k](0), v[k](1), f * v[k](2));
			double len = vt.norm();
			Vector3d u = vt / len, m = Rt.transpose() * nB[k];
			(*r)(Eigen::Index(k)) = m.dot(u);
			if (J) {
				// d/dw of nB^T R exp([w]x) u at w = 0 is u x (R^T nB).
				J->block(Eigen::Index(k), 0, 1, 3) = u.cross(m).transpose();
				Vector3d dvt(0, 0, f * v[k](2));
				Vector3d du = (dvt - u * u.dot(dvt)) / len;
				(*J)(Eigen::Index(k), 3) = m.dot(du);
			}
		}
		return r->squaredNorm();
	}

	// Levenberg-Marquardt from (R0, lf0); returns the final cost.
	double run(const Matrix3d &R0, double lf0)
	{
		R = R0;
		logf = lf0;
		VectorXd r, rt;
		MatrixXd J;
		double cost = residuals(R, logf, &r, &J), mu = 1e-3;
		for (int it = 0; it < 100 && cost > 1e-30; it++) {
			Eigen::Matrix4d A = J.transpose() * J;
			Eigen::Vector4d b = -J.transpose() * r;
			Eigen::Matrix4d Ad = A;
			Ad.diagonal() += mu * (A.diagonal().array() + 1e-12).matrix();
			Eigen::Vector4d d = Ad.ldlt().solve(b);
			Vector3d w = d.head<3>();
			Matrix3d Rt = R;
			if (w.norm() > 0)
				Rt = R * Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
			double lft = std::clamp(logf + d(3), std::log(1e-3), std::log(1e3));
			double ct = residuals(Rt, lft, &rt, nullptr);
			if (ct < cost) {
				R = Rt;
				logf = lft;
				bool small = d.norm() < 1e-14;
				cost = residuals(R, logf, &r, &J);
				mu = std::max(mu / 3, 1e-12);
				if (small)
					break;
			} else {
				mu *= 4;
				if (mu > 1e12)
					break;
			}
		}
		return cost;
	}
};

// Starting rotations: optical axes spread over the sphere (Fibonacci) times
// rolls about them.
std::vector<Matrix3d> start_rotations(int n_axes, int n_rolls)
{
	std::vector<Matrix3d> out;
	const double golden = M_PI * (3 - std::sqrt(5.0));
	for (int i = 0; i < n_axes; i++) {
		double z = 1 - (2 * i + 1.0) / n_axes, rad = std::sqrt(1 - z * z);
		Vector3d a(std::cos(golden * i) * rad, std::sin(golden * i) * rad, z);
		Vector3d x = a.unitOrthogonal(), y = a.cross(x);
		for (int k = 0; k < n_rolls; k++) {
			double phi = 2 * M_PI * k / n_rolls;
			Matrix3d R;  // columns: camera x, y, z axes in the base
			R.col(0) = std::cos(phi) * x + std::sin(phi) * y;
			R.col(1) = a.cross(R.col(0));
			R.col(2) = a;
			out.push_back(R);
		}
	}
	return out;
}

// Constrained variant: the distinct local minima of (R_BC, f), best first.
// With a camera the constraints do not fit exactly, a mirror-like wrong
// minimum can win on cost; step 4 tells (it puts the stripes behind the camera).
int camera_constrained(const Problem &pb, const Data &D, std::vector<Camera> *cams,
		       std::string *err)
{
	if (pb.width <= 0 || pb.height <= 0) {
		*err = "the constrained closed form needs the image size";
		return LC_EINVAL;
	}
	if (D.groups.size() < 4) {
		*err = strf("only %zu (plane, group) vanishing directions: the constrained closed form needs 4; "
			    "record more hand orientations (at least two per plane on two planes)",
			    D.groups.size());
		return LC_EDEGENERATE;
	}
	Vector3d c = D.T * Vector3d(0.5 * pb.width, 0.5 * pb.height, 1);
	ConstrainedFit fit;
	for (const auto &g : D.groups) {
		fit.nB.push_back(g.nB);
		fit.v.push_back(Vector3d(g.vp(0) - c(0) * g.vp(2), g.vp(1) - c(1) * g.vp(2), g.vp(2)));
	}
	// Multi-start: the cost has local minima; focal lengths (normalised units,
	// ~1.4 at a 90 deg field of view) from very wide to very long.
	struct Minimum {
		double cost;
		Matrix3d R;
		double logf;
	};
	std::vector<Minimum> minima;
	for (const Matrix3d &R0 : start_rotations(32, 8))
		for (double f0 : { 0.7, 1.5, 3.0, 6.0, 12.0 }) {
			Minimum m{ fit.run(R0, std::log(f0)), fit.R, fit.logf };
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
	std::sort(minima.begin(), minima.end(),
		  [](const Minimum &x, const Minimum &y) { return x.cost < y.cost; });
	for (size_t k = 0; k < minima.size() && k < 8; k++) {
		double f = std::exp(minima[k].logf);
		Camera cam;
		cam.Kn << f, 0, c(0), 0, f, c(1), 0, 0, 1;
		cam.RCB = minima[k].R.transpose();
		cams->push_back(cam);
	}
	return 0;
}

// ---------------------------------------------------------------- step 4 ---

struct Placement {
	Vector3d tBC;
	double s = 0;                // laser plane offset: a_E = s nE
	std::vector<double> lambda;  // per pair: p_C = lambda K^-1 H w
};

// Every crossing lies on the laser planes of both its samples (eqs. 22-24):
// lambda (R_CB nB) . q + nB . t_BC - s = nB . t_hand, q = K_n^-1 H w.
int place(const Data &D, const Camera &cam, Placement *pl, std::string *err)
{
	const Eigen::Index np = Eigen::Index(D.pairs.size());
	size_t rows = 0;
	for (const auto &P : D.pairs)
		rows += 2 * P.x.size();
	MatrixXd A = MatrixXd::Zero(Eigen::Index(rows), 4 + np);
	VectorXd b = VectorXd::Zero(Eigen::Index(rows));
	const Matrix3d Kinv = cam.Kn.inverse();
	Eigen::Index r = 0;
	for (Eigen::Index k = 0; k < np; k++) {
		const Pair &P = D.pairs[size_t(k)];
		const Group *g[2] = { &D.groups[size_t(P.g1)], &D.groups[size_t(P.g2)] };
		for (const auto &x : P.x) {
			Vector3d q = Kinv * (P.H * x.w);
			const Stripe *st[2] = { &g[0]->stripes[size_t(x.a)], &g[1]->stripes[size_t(x.b)] };
			for (int side = 0; side < 2; side++, r++) {
				const Vector3d &nB = g[side]->nB;
				A.block(r, 0, 1, 3) = nB.transpose();
				A(r, 3) = -1;
				A(r, 4 + k) = (cam.RCB * nB).dot(q);
				b(r) = nB.dot(st[side]->t);
			}
		}
	}
	// Column scaling: the lambdas and the mm unknowns differ by orders of magnitude.
	VectorXd scale = A.colwise().norm().cwiseMax(1e-300).cwiseInverse();
	MatrixXd As = A * scale.asDiagonal();
	Eigen::JacobiSVD<MatrixXd> svd(As, Eigen::ComputeThinU | Eigen::ComputeThinV);
	const VectorXd &sv = svd.singularValues();
	if (!(sv(sv.size() - 1) > 1e-10 * sv(0))) {
		*err = "the camera position, laser offset and scales are not determined";
		return LC_EDEGENERATE;
	}
	VectorXd x = scale.asDiagonal() * svd.solve(b);
	pl->tBC = x.head<3>();
	pl->s = x(3);
	pl->lambda.assign(x.data() + 4, x.data() + 4 + np);
	return 0;
}

// ---------------------------------------------------------------- step 5 ---

// Crossing points of plane p in the base frame.
std::vector<Vector3d> plane_points(const Data &D, const Camera &cam, const Placement &pl, int p)
{
	std::vector<Vector3d> out;
	const Matrix3d Kinv = cam.Kn.inverse(), RBC = cam.RCB.transpose();
	for (size_t k = 0; k < D.pairs.size(); k++) {
		const Pair &P = D.pairs[k];
		if (D.groups[size_t(P.g1)].plane != p)
			continue;
		for (const auto &x : P.x)
			out.push_back(RBC * (pl.lambda[k] * (Kinv * (P.H * x.w))) + pl.tBC);
	}
	return out;
}

// a = (n . c) n of the least-squares plane through the points.
// Crossing points must be in front of the camera.
bool in_front(const Data &D, const Camera &cam, const Placement &pl)
{
	const Matrix3d Kinv = cam.Kn.inverse();
	size_t front = 0, total = 0;
	for (size_t k = 0; k < D.pairs.size(); k++)
		for (const auto &x : D.pairs[k].x) {
			front += pl.lambda[k] * (Kinv * (D.pairs[k].H * x.w))(2) > 0;
			total++;
		}
	return 2 * front > total;
}

void fill_cell(const Problem &pb, const ClosedFormOptions &opt, const Data &D, const Camera &cam,
	       const Vector3d &nE, const Placement &pl, lc_cell *out)
{
	*out = lc_cell{};
	set_camera(D.T.inverse() * cam.Kn, pb.width, pb.height, opt.c1, opt.c2, cam.RCB, pl.tBC, out);
	for (int i = 0; i < 3; i++)
		out->laser_a[i] = pl.s * nE(i);
	out->n_planes = D.n_planes;
	for (int p = 0; p < D.n_planes; p++) {
		// a plane the start did without stays 0 (no crossings on it)
		const std::vector<Vector3d> x = plane_points(D, cam, pl, p);
		const Vector3d a = x.size() >= 3 ? fit_plane(x) : Vector3d::Zero();
		for (int i = 0; i < 3; i++)
			out->plane_a[p][i] = a(i);
	}
}

}  // namespace

int closed_form(const Problem &pb, const ClosedFormOptions &opt, lc_cell *out, std::string *err)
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
	Data D;
	LC_TRY(build_groups(pb, opt, &D, err));
	LC_TRY(build_pairs(&D, err));
	if (opt.left_out)
		*opt.left_out = D.left_out;
	Vector3d nE;
	LC_TRY(laser_normals(&D, &nE, err));
	std::vector<Camera> cams(1);
	if (opt.constrained) {
		cams.clear();
		LC_TRY(camera_constrained(pb, D, &cams, err));
	} else {
		LC_TRY(camera_full(D, &cams[0], err));
	}
	// Steps 4-5 for the first camera (of the constrained variant's minima)
	// that puts the stripes in front of it.
	for (const Camera &cam : cams) {
		Placement pl;
		LC_TRY(place(D, cam, &pl, err));
		if (!in_front(D, cam, pl))
			continue;
		if (pl.s < 0) {
			// The sign of nE was arbitrary: the laser offset must be positive.
			nE = -nE;
			pl.s = -pl.s;
		}
		fill_cell(pb, opt, D, cam, nE, pl, out);
		return 0;
	}
	*err = "the closed form puts the stripes behind the camera (inconsistent data)";
	return LC_EDEGENERATE;
}

}  // namespace lc
