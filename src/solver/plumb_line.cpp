// Plumb-line estimate of radial distortion (Brown's idea, for the closed form):
// every stripe is the image of a straight line, so the correction
// x_u = x_d (1 + c1 r^2 + c2 r^4) about the image centre must straighten them.
// Minimises the first-order distance, in distorted pixels, of each corrected
// point from its stripe's total-least-squares line; the lines are refitted at
// every evaluation (variable projection), so only (c1, c2) are searched.
#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <vector>

#include "lasercal/common.h"
#include "solver/problem.hpp"

namespace lc {
namespace {

using Eigen::Vector2d;
using Eigen::VectorXd;

struct PlumbLine {
	// Stripe points about the image centre, divided by the half-diagonal so
	// that the coefficients a1, a2 are of order one.
	std::vector<std::vector<Vector2d>> stripes;
	std::vector<Vector2d> side;  // per stripe: fixes the sign of its line normal
	size_t n_points = 0;

	// Residuals for x_u = x_d (1 + a1 rho^2 + a2 rho^4).
	void residuals(double a1, double a2, VectorXd *r) const
	{
		r->resize(Eigen::Index(n_points));
		Eigen::Index k = 0;
		std::vector<Vector2d> q;
		for (size_t j = 0; j < stripes.size(); j++) {
			const auto &pts = stripes[j];
			q.resize(pts.size());
			Vector2d c = Vector2d::Zero();
			for (size_t i = 0; i < pts.size(); i++) {
				double rho2 = pts[i].squaredNorm();
				q[i] = pts[i] * (1 + a1 * rho2 + a2 * rho2 * rho2);
				c += q[i];
			}
			c /= double(q.size());
			Eigen::Matrix2d S = Eigen::Matrix2d::Zero();
			for (const auto &x : q)
				S += (x - c) * (x - c).transpose();
			Vector2d n = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(S).eigenvectors().col(0);
			if (n.dot(side[j]) < 0)
				n = -n;  // a sign flip between evaluations would ruin the derivatives
			for (size_t i = 0; i < pts.size(); i++) {
				// Divide by |J^T n|, J = dq/dp = g I + 2 g' p p^T: the distance
				// back in the distorted image, where the noise is.
				const Vector2d &p = pts[i];
				double rho2 = p.squaredNorm();
				double g = 1 + a1 * rho2 + a2 * rho2 * rho2, dg = a1 + 2 * a2 * rho2;
				Vector2d Jn = g * n + 2 * dg * p * p.dot(n);
				(*r)(k++) = n.dot(q[i] - c) / std::max(Jn.norm(), 1e-6);
			}
		}
	}

	// Leave out the stripes whose RMS residual under a1 is over four times
	// the median stripe's and over 1e-4 of the half-diagonal (~0.05 px),
	// keeping at least half.
	void drop_crooked(double a1)
	{
		VectorXd r;
		residuals(a1, 0, &r);
		std::vector<double> rms(stripes.size());
		Eigen::Index k = 0;
		for (size_t j = 0; j < stripes.size(); j++) {
			double ss = 0;
			for (size_t i = 0; i < stripes[j].size(); i++, k++)
				ss += r(k) * r(k);
			rms[j] = std::sqrt(ss / double(stripes[j].size()));
		}
		std::vector<double> sorted = rms;
		std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
		const double cut = std::max(4 * sorted[sorted.size() / 2], 1e-4);
		size_t keep = 0;
		for (double v : rms)
			keep += v <= cut;
		if (2 * keep < stripes.size() || keep == stripes.size())
			return;
		std::vector<std::vector<Vector2d>> s2;
		std::vector<Vector2d> side2;
		n_points = 0;
		for (size_t j = 0; j < stripes.size(); j++)
			if (rms[j] <= cut) {
				n_points += stripes[j].size();
				s2.push_back(std::move(stripes[j]));
				side2.push_back(side[j]);
			}
		stripes.swap(s2);
		side.swap(side2);
	}

	double cost(double a1, double a2) const
	{
		VectorXd r;
		residuals(a1, a2, &r);
		return r.squaredNorm();
	}

	// Gauss-Newton / Levenberg-Marquardt over a1 (and a2 when fit_a2), with
	// forward-difference derivatives. Returns J^T J at the solution in *JtJ.
	void fit(double *a1, double *a2, bool fit_a2, Eigen::Matrix2d *JtJ, double *ssr) const
	{
		const int np = fit_a2 ? 2 : 1;
		const double h = 1e-7;
		VectorXd r, rh;
		residuals(*a1, *a2, &r);
		double c = r.squaredNorm(), mu = 1e-3;
		Eigen::MatrixXd J(r.size(), np);
		for (int it = 0; it < 50; it++) {
			residuals(*a1 + h, *a2, &rh);
			J.col(0) = (rh - r) / h;
			if (fit_a2) {
				residuals(*a1, *a2 + h, &rh);
				J.col(1) = (rh - r) / h;
			}
			Eigen::MatrixXd A = J.transpose() * J;
			VectorXd b = -J.transpose() * r;
			bool improved = false;
			while (mu < 1e10) {
				Eigen::MatrixXd Ad = A;
				Ad.diagonal() *= 1 + mu;
				VectorXd d = Ad.ldlt().solve(b);
				double t1 = *a1 + d(0), t2 = fit_a2 ? *a2 + d(1) : *a2;
				VectorXd rt;
				residuals(t1, t2, &rt);
				double ct = rt.squaredNorm();
				if (ct <= c) {
					bool small = d.norm() < 1e-12 * (1 + std::abs(*a1) + std::abs(*a2));
					*a1 = t1;
					*a2 = t2;
					r = rt;
					improved = ct < c;
					c = ct;
					mu = std::max(mu / 3, 1e-9);
					if (small)
						improved = false;
					break;
				}
				mu *= 4;
			}
			if (!improved)
				break;
		}
		*JtJ = Eigen::Matrix2d::Identity();
		JtJ->topLeftCorner(np, np) = J.transpose() * J;
		*ssr = c;
	}
};

}  // namespace

int estimate_distortion_from_curvature(const Problem &pb, double *c1, double *c2, std::string *err)
{
	*c1 = *c2 = 0;
	if (pb.width <= 0 || pb.height <= 0) {
		if (err)
			*err = "plumb line: the image size is unknown";
		return LC_EINVAL;
	}
	const double cx = 0.5 * pb.width, cy = 0.5 * pb.height;
	const double half_diag = 0.5 * std::hypot(pb.width, pb.height);
	PlumbLine pl;
	for (const auto &s : pb.samples) {
		if (s.uv.size() < 3)
			continue;  // two points are always straight
		std::vector<Vector2d> pts;
		for (const auto &uv : s.uv)
			pts.push_back(Vector2d(uv.x() - cx, uv.y() - cy) / half_diag);
		pl.n_points += pts.size();
		Vector2d along = pts.back() - pts.front();
		pl.side.push_back(Vector2d(-along.y(), along.x()));
		pl.stripes.push_back(std::move(pts));
	}
	if (pl.stripes.empty()) {
		if (err)
			*err = "plumb line: no stripe has three or more points";
		return LC_EDEGENERATE;
	}

	// Coarse scan of a1 (the cost need not be convex far from the optimum);
	// 1 + 3 a1 > 0 keeps the correction monotonic over the image.
	double a1 = 0, a2 = 0, best = pl.cost(0, 0);
	for (double t = -0.3; t <= 1.5 + 1e-9; t += 0.05) {
		double c = pl.cost(t, 0);
		if (c < best) {
			best = c;
			a1 = t;
		}
	}
	// A wrong stripe (a curved edge detected instead of the laser) would bend
	// the estimate: fit a1 once, leave out the stripes far less straight than
	// the others under it, then fit again.
	{
		double ssr, z = 0;
		Eigen::Matrix2d J;
		pl.fit(&a1, &z, false, &J, &ssr);
		pl.drop_crooked(a1);
	}
	Eigen::Matrix2d JtJ;
	double ssr1, ssr2;
	pl.fit(&a1, &a2, false, &JtJ, &ssr1);

	// Add a2 only when the data determine it: significant at three sigma.
	double b1 = a1, b2 = 0;
	pl.fit(&b1, &b2, true, &JtJ, &ssr2);
	double dof = double(pl.n_points) - 2.0 * double(pl.stripes.size()) - 2;
	double var = dof > 0 ? ssr2 / dof : INFINITY;
	Eigen::Matrix2d cov = JtJ.inverse() * var;
	bool keep_a2 = std::isfinite(cov(1, 1)) && std::abs(b2) > 3 * std::sqrt(cov(1, 1)) &&
		       1 + 3 * b1 + 5 * b2 > 0 && ssr2 < ssr1;
	if (keep_a2) {
		a1 = b1;
		a2 = b2;
	}
	*c1 = a1 / (half_diag * half_diag);
	*c2 = a2 / std::pow(half_diag, 4);
	return 0;
}

}  // namespace lc
