// The predicted positioning error of a refined cell (problem.hpp,
// positioning_sigmas): what its covariance means for the user, the 1-sigma
// error of the point a pixel is back-projected to on a working plane, RMS
// over the 21 x 21 grid of lc_positioning_error.
#include <Eigen/Geometry>
#include <cmath>

#include "solver/problem.hpp"
#include "solver/residuals.hpp"

namespace lc {
namespace {

// Base-frame point of pixel (u, v) on the plane, from the refinement's packed
// parameters y = (k 9, w 3, t 3, n 3, d): the model's undistortion is direct
// (eqs. 1-2), the ray meets the plane n . X = d.
bool backproject(const Eigen::Matrix<double, 19, 1> &y, const double R0[9], double u, double v, Eigen::Vector3d *X)
{
	double xu[2], A[4];
	undistort_with_jacobian(y.data(), u, v, xu, A);
	const Eigen::Vector3d w = y.segment<3>(9);
	Eigen::Matrix3d E = Eigen::Matrix3d::Identity();
	if (w.norm() > 0)
		E = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
	const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> R(R0);
	const Eigen::Vector3d ray = R * E * Eigen::Vector3d(xu[0], xu[1], 1);
	const Eigen::Vector3d o = y.segment<3>(12), n = y.segment<3>(15);
	const double den = n.dot(ray);
	if (!(std::fabs(den) > 1e-12))
		return false;
	const double z = (y[18] - n.dot(o)) / den;
	if (!(z > 0))
		return false;
	*X = o + z * ray;
	return true;
}

double positioning_sigma(const Eigen::Matrix<double, 19, 1> &y, const double R0[9], int width, int height,
			 const Eigen::Matrix<double, 19, 19> &C)
{
	enum { GRID = 21 };  // as lc_positioning_error
	double sum = 0;
	int cnt = 0;
	for (int i = 0; i < GRID; i++)
		for (int j = 0; j < GRID; j++) {
			const double u = (width - 1) * (0.05 + 0.9 * i / (GRID - 1));
			const double v = (height - 1) * (0.05 + 0.9 * j / (GRID - 1));
			Eigen::Vector3d X0;
			if (!backproject(y, R0, u, v, &X0))
				continue;
			Eigen::Matrix<double, 3, 19> G;
			bool ok = true;
			for (int q = 0; q < 19 && ok; q++) {
				const double h = 1e-6 * std::max(1.0, std::fabs(y[q]));
				Eigen::Matrix<double, 19, 1> yp = y, ym = y;
				yp[q] += h, ym[q] -= h;
				Eigen::Vector3d Xp, Xm;
				ok = backproject(yp, R0, u, v, &Xp) && backproject(ym, R0, u, v, &Xm);
				G.col(q) = (Xp - Xm) / (2 * h);
			}
			if (!ok)
				continue;
			sum += (G * C * G.transpose()).trace();
			cnt++;
		}
	return cnt ? std::sqrt(sum / cnt) : NAN;
}

}  // namespace

void positioning_sigmas(const Eigen::VectorXd &x, const Eigen::MatrixXd &C, int planes_at,
			const std::vector<char> &used, const double R0[9], int width, int height,
			std::array<double, LC_MAX_PLANES> *out)
{
	out->fill(NAN);
	const int np = int(used.size());
	for (int p = 0; p < np && p < LC_MAX_PLANES; p++) {
		if (!used[size_t(p)] || width <= 0 || height <= 0)
			continue;
		// y = (k, w, t, n_p, d_p): the camera blocks and this plane's
		Eigen::Matrix<double, 19, 1> y;
		Eigen::Matrix<double, 19, 19> Cp;
		int map[19];
		for (int i = 0; i < 15; i++)
			map[i] = i;
		for (int i = 0; i < 4; i++)
			map[15 + i] = planes_at + 4 * p + i;
		for (int a = 0; a < 19; a++) {
			y[a] = x[map[a]];
			for (int b = 0; b < 19; b++)
				Cp(a, b) = C(map[a], map[b]);
		}
		(*out)[size_t(p)] = positioning_sigma(y, R0, width, height, Cp);
	}
}

}  // namespace lc
