// Before the start (problem.hpp): stripes their group contradicts are kept
// out of the closed form, and a plane the closed form did without is fitted
// from the laser planes once the start exists.
//
// Screening: for a fixed hand rotation the laser plane only shifts along its
// normal nB, by nB . dt for a translation dt, and the stripe's image line is
// linear in that shift (residuals.hpp: l = d2 n1 - d1 n2, d1 linear in it). So
// the lines of one group satisfy l_i ~ A + M dt_i with M = B nB^T, a model
// with no camera, laser or plane in it: 11 unknowns up to scale, 2 equations
// per stripe. A least-median-of-squares fit over subsets of six stripes
// finds the group's consensus; a stripe far from it (a reflection, an edge,
// a stripe of another pose) is flagged. Groups of 3-6 stripes are checked
// for the weaker property alone, that their lines share a vanishing point.
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <vector>

#include "lasercal/log.h"
#include "solver/geometry.hpp"
#include "solver/problem.hpp"

namespace lc {
namespace {

using Eigen::Matrix3d;
using Eigen::MatrixXd;
using Eigen::Vector2d;
using Eigen::Vector3d;

constexpr double kFlagSigmas = 6;   // a stripe this many robust sigmas off is flagged
constexpr double kFloorPx = 2.0;    // ... and at least this many pixels
constexpr size_t kMaxSubsets = 120; // subsets tried per group (all of seven of ten lines)

struct Line {
	size_t sample;
	Vector3d l;           // normalised coordinates of the group
	Vector2d end[2];      // the stripe's extreme points, normalised
	Vector3d dt;          // hand translation from the group's mean, mm
	Matrix3d S;           // [l]x^T [l]x
};

// Distance in pixels (scale px_per_unit) of the stripe's two ends from line p.
double end_distance(const Line &s, const Vector3d &p, double px_per_unit)
{
	const double n = std::hypot(p(0), p(1));
	if (!(n > 0))
		return INFINITY;
	double d = 0;
	for (const Vector2d &e : s.end)
		d = std::max(d, std::fabs(p(0) * e(0) + p(1) * e(1) + p(2)) / n);
	return d * px_per_unit;
}

// Lines l ~ A + (u . dt) B through the given stripes: the linear solution
// with M = B u^T free (DLT), then the rank-one model by alternating least
// squares, (A, B) for u and u for (A, B). The rank-one model is what has
// redundancy: a stripe must lie in the group's pencil at the place its
// translation puts it. Returned as (A, B u^T). Everything from each stripe's
// S = [l]x^T [l]x, so a subset costs a few small eigenproblems.
Eigen::Matrix<double, 12, 1> pencil_fit(const std::vector<Line> &L, const std::vector<size_t> &use, double ts)
{
	// DLT: rows [l]x [I, I (x) dt^T]; its normal matrix from S
	MatrixXd N = MatrixXd::Zero(12, 12);  // dynamic sizes: one eigensolver instantiation
	for (size_t i : use) {
		const Matrix3d &S = L[i].S;
		const Vector3d dt = L[i].dt * ts;
		Eigen::Matrix<double, 3, 12> Phi = Eigen::Matrix<double, 3, 12>::Zero();
		Phi.leftCols<3>().setIdentity();
		for (int r = 0; r < 3; r++)
			Phi.block<1, 3>(r, 3 + 3 * r) = dt.transpose();
		N += Phi.transpose() * S * Phi;
	}
	Eigen::SelfAdjointEigenSolver<MatrixXd> es(N);
	const Eigen::Matrix<double, 12, 1> x = es.eigenvectors().col(0);
	Matrix3d M;
	for (int i = 0; i < 3; i++)
		M.row(i) = x.segment<3>(3 + 3 * i).transpose();
	Eigen::JacobiSVD<MatrixXd> ms(MatrixXd(M), Eigen::ComputeFullU | Eigen::ComputeFullV);
	Vector3d u = ms.matrixV().col(0), A = x.head<3>(), B = ms.singularValues()(0) * ms.matrixU().col(0);
	// (a fixed-size 3x3 SVD and 12x12 / 6x6 eigensolvers would each be
	// another template instantiation: this file compiles in a fraction of
	// the memory with the dynamic ones, at no measurable cost)
	for (int it = 0; it < 4; it++) {
		// (A, B) given u: |[l]x (A + delta B)|^2
		MatrixXd P = MatrixXd::Zero(6, 6);
		for (size_t i : use) {
			const double d = u.dot(L[i].dt * ts);
			const Matrix3d &S = L[i].S;
			P.topLeftCorner(3, 3) += S;
			P.topRightCorner(3, 3) += d * S;
			P.bottomRightCorner(3, 3) += d * d * S;
		}
		P.bottomLeftCorner(3, 3) = P.topRightCorner(3, 3).transpose();
		Eigen::SelfAdjointEigenSolver<MatrixXd> ps(P);
		A = ps.eigenvectors().col(0).head(3);
		B = ps.eigenvectors().col(0).tail(3);
		// u given (A, B): |[l]x A + [l]x B dt^T u|^2, least squares
		Matrix3d Nu = Matrix3d::Zero();
		Vector3d rhs = Vector3d::Zero();
		for (size_t i : use) {
			const Vector3d dt = L[i].dt * ts;
			const Matrix3d &S = L[i].S;
			Nu += B.dot(S * B) * dt * dt.transpose();
			rhs -= B.dot(S * A) * dt;
		}
		const Vector3d un = Nu.ldlt().solve(rhs);
		if (!un.allFinite())
			break;
		u = un;
	}
	Eigen::Matrix<double, 12, 1> out;
	out.head<3>() = A;
	const Matrix3d Mr = B * u.transpose();
	for (int i = 0; i < 3; i++)
		out.segment<3>(3 + 3 * i) = Mr.row(i).transpose();
	return out;
}

Vector3d pencil_line(const Eigen::Matrix<double, 12, 1> &x, const Vector3d &dt, double ts)
{
	Vector3d p = x.head<3>();
	const Vector3d d = dt * ts;
	for (int i = 0; i < 3; i++)
		p(i) += x.segment<3>(3 + 3 * i).dot(d);
	return p;
}

double median_of(std::vector<double> v)
{
	const size_t h = v.size() / 2;
	std::nth_element(v.begin(), v.begin() + h, v.end());
	return v[h];
}

// k-subsets of 0..n-1: all when there are few, else a deterministic sample.
std::vector<std::vector<size_t>> subsets(size_t n, size_t k)
{
	std::vector<std::vector<size_t>> out;
	double total = 1;
	for (size_t i = 0; i < k; i++)
		total = total * double(n - i) / double(i + 1);
	if (total <= kMaxSubsets) {
		std::vector<size_t> c(k);
		std::iota(c.begin(), c.end(), 0);
		while (true) {
			out.push_back(c);
			int i = int(k) - 1;
			while (i >= 0 && c[size_t(i)] == n - k + size_t(i))
				i--;
			if (i < 0)
				break;
			c[size_t(i)]++;
			for (size_t j = size_t(i) + 1; j < k; j++)
				c[j] = c[j - 1] + 1;
		}
		return out;
	}
	uint64_t x = 0x9e3779b97f4a7c15ULL;
	for (size_t t = 0; t < kMaxSubsets; t++) {
		std::vector<size_t> c;
		while (c.size() < k) {
			x ^= x << 13, x ^= x >> 7, x ^= x << 17;
			const size_t v = size_t(x % n);
			if (std::find(c.begin(), c.end(), v) == c.end())
				c.push_back(v);
		}
		out.push_back(c);
	}
	return out;
}

// Flags (per entry of L) of one group's stripes, given each stripe's
// residual under a model fitted to a subset (LMedS), then refitted to the
// consensus.
template <typename Fit, typename Resid>
std::vector<char> lmeds(const std::vector<Line> &L, size_t k, Fit fit, Resid resid, bool *no_consensus = nullptr)
{
	std::vector<char> flag(L.size(), 0);
	const size_t n = L.size();
	double best = INFINITY;
	std::vector<double> best_r;
	for (const std::vector<size_t> &sub : subsets(n, k)) {
		const auto model = fit(sub);
		std::vector<double> r(n);
		for (size_t i = 0; i < n; i++)
			r[i] = resid(model, L[i]);
		const double med = median_of(r);
		if (med < best)
			best = med, best_r = r;
		// A model that puts every stripe within the floor makes all of them
		// the consensus refitted and tested below, which is what the full
		// search ends with on a clean group: stop (on clean data usually at
		// the first subset; all 120 cost ~0.07 s on a 210-pose dataset). A
		// group with a stripe off by more than the floor still gets the
		// whole search.
		if (*std::max_element(r.begin(), r.end()) <= kFloorPx) {
			best = med, best_r = r;
			break;
		}
	}
	if (best_r.empty())
		return flag;
	// robust scale of the consensus, then the consensus refitted
	const double sig = 1.4826 * (1 + 5.0 / double(std::max<size_t>(1, n - k))) * best;
	std::vector<size_t> in;
	for (size_t i = 0; i < n; i++)
		if (best_r[i] <= std::max(2.5 * sig, kFloorPx))
			in.push_back(i);
	if (in.size() < k) {
		LC_LOG(LC_LOG_DEBUG, "screen: group of sample %zu: no consensus of %zu stripes (%zu within %.3g px)",
		       L[0].sample, k, in.size(), std::max(2.5 * sig, kFloorPx));
		if (no_consensus)
			*no_consensus = true;
		return flag;
	}
	const auto model = fit(in);
	std::vector<double> r(n), rin;
	for (size_t i = 0; i < n; i++)
		r[i] = resid(model, L[i]);
	for (size_t i : in)
		rin.push_back(r[i]);
	const double s2 = 1.4826 * median_of(rin);
	for (size_t i = 0; i < n; i++) {
		LC_LOG(LC_LOG_DEBUG, "screen: sample %zu: %.3g px from its group's consensus (lmeds %.3g, scale %.3g px)",
		       L[i].sample, r[i], best_r[i], s2);
		if (r[i] > std::max(kFlagSigmas * s2, kFloorPx))
			flag[i] = 1;
	}
	return flag;
}

}  // namespace

std::vector<char> screen_stripes(const Problem &pb, double c1, double c2)
{
	std::vector<char> flag(pb.samples.size(), 0);
	const double cx = 0.5 * pb.width, cy = 0.5 * pb.height;
	std::map<int, std::vector<size_t>> groups;
	for (size_t i = 0; i < pb.samples.size(); i++)
		groups[pb.samples[i].group].push_back(i);
	for (const auto &kv : groups) {
		const std::vector<size_t> &idx = kv.second;
		if (idx.size() < 3)
			continue;
		// corrected points, one similarity normalisation for the group
		std::vector<std::vector<Vector2d>> pts(idx.size());
		Vector2d mean = Vector2d::Zero();
		size_t np = 0;
		for (size_t j = 0; j < idx.size(); j++)
			for (const Vector2d &uv : pb.samples[idx[j]].uv) {
				Vector2d d(uv.x() - cx, uv.y() - cy);
				const double r2 = d.squaredNorm();
				pts[j].push_back(Vector2d(cx, cy) + d * (1 + c1 * r2 + c2 * r2 * r2));
				mean += pts[j].back();
				np++;
			}
		mean /= double(std::max<size_t>(np, 1));
		double spread = 0;
		for (const auto &v : pts)
			for (const Vector2d &p : v)
				spread += (p - mean).norm();
		const double scale = std::sqrt(2.0) * double(np) / std::max(spread, 1e-12);  // units per px
		Vector3d tmean = Vector3d::Zero();
		for (size_t i : idx)
			tmean += pb.samples[i].t;
		tmean /= double(idx.size());
		std::vector<Line> L;
		double tnorm = 0;
		for (size_t j = 0; j < idx.size(); j++) {
			const std::vector<Vector2d> &v = pts[j];
			if (v.size() < 2)
				continue;
			Vector2d c = Vector2d::Zero();
			for (const Vector2d &p : v)
				c += (p - mean) * scale;
			c /= double(v.size());
			Eigen::Matrix2d S = Eigen::Matrix2d::Zero();
			for (const Vector2d &p : v) {
				const Vector2d q = (p - mean) * scale - c;
				S += q * q.transpose();
			}
			Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(S);
			if (!(es.eigenvalues()(1) > 0))
				continue;
			const Vector2d nrm = es.eigenvectors().col(0), along = es.eigenvectors().col(1);
			Line s;
			s.sample = idx[j];
			s.l << nrm, -nrm.dot(c);
			double lo = INFINITY, hi = -INFINITY;
			for (const Vector2d &p : v) {
				const double a = along.dot((p - mean) * scale - c);
				lo = std::min(lo, a), hi = std::max(hi, a);
			}
			s.end[0] = c + lo * along;
			s.end[1] = c + hi * along;
			s.dt = pb.samples[idx[j]].t - tmean;
			Matrix3d X;
			X << 0, -s.l(2), s.l(1), s.l(2), 0, -s.l(0), -s.l(1), s.l(0), 0;
			s.S = X.transpose() * X;
			tnorm = std::max(tnorm, s.dt.norm());
			L.push_back(s);
		}
		if (L.size() < 3)
			continue;
		const double px = 1 / scale, ts = tnorm > 0 ? 1 / tnorm : 1;
		// (a) the common vanishing point, from pairs of lines: robust to
		// half the group wrong; a line off the pencil is flagged
		const std::vector<char> off_pencil = lmeds(
			L, 2,
			[&](const std::vector<size_t> &use) {
				if (use.size() == 2)
					return Vector3d(L[use[0]].l.cross(L[use[1]].l));
				MatrixXd A(use.size(), 3);
				for (size_t r = 0; r < use.size(); r++)
					A.row(r) = L[use[r]].l.transpose();
				Eigen::JacobiSVD<MatrixXd> svd(A, Eigen::ComputeFullV);
				return Vector3d(svd.matrixV().col(2));
			},
			[&](const Vector3d &vp, const Line &s) {
				const Vector2d mid = 0.5 * (s.end[0] + s.end[1]);
				const Vector3d through = vp.cross(Vector3d(mid(0), mid(1), 1));
				return end_distance(s, through, px);
			});
		std::vector<Line> in;
		for (size_t i = 0; i < L.size(); i++) {
			if (off_pencil[i])
				flag[L[i].sample] = 1;
			else
				in.push_back(L[i]);
		}
		// (b) each stripe where its translation puts it in the pencil (few
		// wrong ones are left after (a): the stripes of other poses of the
		// group and reflections not turned; all 120 subsets of seven of a
		// group of ten, not six: six nearly interpolate the 11 unknowns of the
		// linear fit and extrapolate tens of pixels off on clean data)
		// A group whose stripes agree on no consensus (no subset fits half
		// of them: wrong stripes the pencil test cannot see, such as the
		// stripe of another pose or a swapped hand pose) cannot be trusted
		// by the start: all of it is flagged 2, left out of the closed forms
		// when its plane has other groups.
		if (in.size() >= 7) {
			bool none = false;
			const std::vector<char> off = lmeds(
				in, in.size() >= 9 ? 7 : 6, [&](const std::vector<size_t> &use) { return pencil_fit(in, use, ts); },
				[&](const Eigen::Matrix<double, 12, 1> &x, const Line &s) {
					return end_distance(s, pencil_line(x, s.dt, ts), px);
				},
				&none);
			for (size_t i = 0; i < in.size(); i++)
				if (off[i] || none)
					flag[in[i].sample] = none ? 2 : 1;
		}
	}
	return flag;
}

bool complete_plane(const Problem &pb, lc_cell *cell, int plane)
{
	double nE[3], s;
	if (lc_plane_from_a(cell->laser_a, nE, &s) < 0)
		return false;
	const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> Rbc(cell->camera_in_base.R);
	const Vector3d C(cell->camera_in_base.t[0], cell->camera_in_base.t[1], cell->camera_in_base.t[2]);
	const Vector3d ne(nE[0], nE[1], nE[2]);
	std::vector<Vector3d> X;
	size_t stripes = 0;
	for (const Sample &smp : pb.samples) {
		if (smp.plane != plane || smp.uv.size() < 2)
			continue;
		const Vector3d nB = smp.R * ne;
		const double off = nB.dot(smp.t) + s;
		const size_t m = smp.uv.size(), step = std::max<size_t>(1, m / 20);
		size_t got = 0;
		for (size_t k = 0; k < m; k += step) {
			double xu[2];
			lc_camera_undistort(&cell->camera, smp.uv[k].x(), smp.uv[k].y(), xu);
			const Vector3d d = Rbc * Vector3d(xu[0], xu[1], 1);
			const double den = nB.dot(d);
			if (!(std::fabs(den) > 1e-12))
				continue;
			const double z = (off - nB.dot(C)) / den;
			if (!(z > 0) || !std::isfinite(z))
				continue;
			X.push_back(C + z * d);
			got++;
		}
		stripes += got >= 2;
	}
	if (stripes < 2 || X.size() < 3)
		return false;
	Vector3d eig;
	const Vector3d a = fit_plane(X, &eig);
	if (!(eig(1) > 1e-9 * eig(2)))
		return false;  // the points lie on one line
	if (!(a.norm() > 1e-9))
		return false;
	for (int i = 0; i < 3; i++)
		cell->plane_a[plane][i] = a(i);
	if (cell->n_planes <= plane)
		cell->n_planes = plane + 1;
	LC_LOG(LC_LOG_INFO, "solve: plane %d fitted from %zu stripes through the laser planes", plane, stripes);
	return true;
}

}  // namespace lc
