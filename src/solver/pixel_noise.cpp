// The stripe-point noise from the data (problem.hpp, estimate_pixel_sigma):
// each stripe's points about a smooth curve fitted to that stripe alone. A
// hand-pose error moves the whole stripe, not its points about it, so unlike
// the refinement's residual this is not inflated by the robot's inaccuracy.
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "solver/problem.hpp"

namespace lc {

namespace {

// Polynomial degree of the curve across the stripe as a function of the
// position along it: the image of a straight line under lens distortion is
// smooth, and a quartic follows it far below a tenth of a pixel. A stripe
// of fewer points gets a lower degree (three points per coefficient; a short
// stripe is straighter), down to its straight line from three points.
constexpr int kDegree = 4;
constexpr size_t kMinPoints = 3;
constexpr size_t kMaxPoints = 150;

int degree_for(size_t n)
{
	return std::max(0, std::min(kDegree, (int)(n / 3) - 1));
}

// Absolute residuals of the points of one stripe about its own fit (scaled
// for the degrees of freedom the fit takes), appended to out.
void stripe_scatter(const std::vector<Eigen::Vector2d> &uv, std::vector<double> *out)
{
	const size_t n = uv.size();
	Eigen::Vector2d c = Eigen::Vector2d::Zero();
	for (const Eigen::Vector2d &p : uv)
		c += p;
	c /= (double)n;
	Eigen::Matrix2d S = Eigen::Matrix2d::Zero();
	for (const Eigen::Vector2d &p : uv)
		S += (p - c) * (p - c).transpose();
	Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(S);
	const Eigen::Vector2d along = es.eigenvectors().col(1), across = es.eigenvectors().col(0);
	Eigen::VectorXd a(n), b(n);
	for (size_t i = 0; i < n; i++) {
		a[i] = along.dot(uv[i] - c);
		b[i] = across.dot(uv[i] - c);
	}
	const double half = std::max(a.cwiseAbs().maxCoeff(), 1e-9);
	const int deg = degree_for(n);
	Eigen::MatrixXd V(n, deg + 1);
	for (size_t i = 0; i < n; i++) {
		double x = a[i] / half, xp = 1;
		for (int j = 0; j <= deg; j++, xp *= x)
			V(i, j) = xp;
	}
	// least squares, then again without the points beyond 4 robust sigmas
	// (outliers would bend the curve towards them)
	Eigen::VectorXd r = b - V * V.colPivHouseholderQr().solve(b);
	std::vector<double> ar(n);
	for (size_t i = 0; i < n; i++)
		ar[i] = std::fabs(r[i]);
	std::nth_element(ar.begin(), ar.begin() + n / 2, ar.end());
	const double cut = 4 * 1.4826 * ar[n / 2];
	std::vector<int> keep;
	for (size_t i = 0; i < n; i++)
		if (std::fabs(r[i]) <= cut)
			keep.push_back((int)i);
	if (keep.size() >= 3 * (size_t)(deg + 1) && keep.size() < n) {
		Eigen::MatrixXd Vk(keep.size(), deg + 1);
		Eigen::VectorXd bk(keep.size());
		for (size_t i = 0; i < keep.size(); i++)
			Vk.row(i) = V.row(keep[i]), bk[i] = b[keep[i]];
		r = b - V * Vk.colPivHouseholderQr().solve(bk);
	}
	// a fit of q coefficients to n points shrinks the residuals by sqrt((n - q) / n)
	const double inflate = std::sqrt((double)n / (double)(n - (deg + 1)));
	for (size_t i = 0; i < n; i++)
		out->push_back(std::fabs(r[i]) * inflate);
}

}  // namespace

double estimate_pixel_sigma(const Problem &pb)
{
	// at most kMaxPoints points per stripe, evenly spread: hundreds of
	// thousands of points say no more about one number than tens of thousands
	std::vector<double> res;
	std::vector<Eigen::Vector2d> few;
	for (const Sample &s : pb.samples) {
		const size_t n = s.uv.size();
		if (n < kMinPoints)
			continue;
		if (n <= kMaxPoints) {
			stripe_scatter(s.uv, &res);
			continue;
		}
		few.clear();
		for (size_t i = 0; i < kMaxPoints; i++)
			few.push_back(s.uv[i * (n - 1) / (kMaxPoints - 1)]);
		stripe_scatter(few, &res);
	}
	if (res.empty())
		return std::numeric_limits<double>::quiet_NaN();
	// median absolute residual of a normal distribution = 0.6745 sigma
	std::nth_element(res.begin(), res.begin() + res.size() / 2, res.end());
	return 1.4826 * res[res.size() / 2];
}

}  // namespace lc
