// The opencv camera model's non-template pieces (src/solver/opencv_model.hpp):
// the parameter layout, the start from a paper-model camera, the Jet gradient.
#include "solver/opencv_model.hpp"

#include <ceres/jet.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

namespace lc {

void pack_intrinsics(const lc_camera &cam, double k[kIntrinsics])
{
	const bool cv = cam.model == LC_CAMERA_OPENCV;
	const double kk[kIntrinsics] = { cam.fu, cam.fv, cv ? cam.k3 : cam.skew, cam.u0, cam.v0,
					 cam.k1, cam.k2, cam.p1, cam.p2 };
	std::copy(kk, kk + kIntrinsics, k);
}

void unpack_intrinsics(int model, const double k[kIntrinsics], lc_camera *cam)
{
	cam->model = model;
	cam->fu = k[kFu], cam->fv = k[kFv], cam->u0 = k[kU0], cam->v0 = k[kV0];
	cam->k1 = k[kK1], cam->k2 = k[kK2], cam->p1 = k[kP1], cam->p2 = k[kP2];
	cam->skew = model == LC_CAMERA_OPENCV ? 0 : k[kSkew];
	cam->k3 = model == LC_CAMERA_OPENCV ? k[kK3] : 0;
}

bool opencv_undistort_double(const double k[kIntrinsics], double u, double v, double xu[2])
{
	const double xd[2] = { (u - k[kU0]) / k[kFu], (v - k[kV0]) / k[kFv] };
	double x = xd[0], y = xd[1];
	for (int it = 0; it < 50; it++) {
		double f[2], J[4];
		opencv_forward(k, x, y, f, J);
		const double det = J[0] * J[3] - J[1] * J[2];
		if (!(std::fabs(det) > 1e-12)) {
			xu[0] = x, xu[1] = y;
			return false;
		}
		const double ex = f[0] - xd[0], ey = f[1] - xd[1];
		const double dx = (J[3] * ex - J[1] * ey) / det, dy = (-J[2] * ex + J[0] * ey) / det;
		x -= dx, y -= dy;
		if (std::fabs(dx) + std::fabs(dy) < 1e-15 * (1 + std::fabs(x) + std::fabs(y)))
			break;
	}
	xu[0] = x, xu[1] = y;
	return true;
}

void opencv_start_from_paper(lc_camera *cam)
{
	if (cam->model == LC_CAMERA_OPENCV)
		return;
	// Each grid pixel's x_u (paper model) must map to the pixel's x_d without
	// skew: x_d - x_u is linear in (k1 k2 k3 p1 p2), weighted by fu, fv (px).
	const int n = 24;
	Eigen::MatrixXd A(2 * (n + 1) * (n + 1), 5);
	Eigen::VectorXd b(A.rows());
	int r = 0;
	for (int i = 0; i <= n; i++)
		for (int j = 0; j <= n; j++) {
			const double u = (cam->width - 1) * (double)i / n, v = (cam->height - 1) * (double)j / n;
			double xu[2];
			lc_camera_undistort(cam, u, v, xu);
			const double x = xu[0], y = xu[1], r2 = x * x + y * y;
			const double xd = (u - cam->u0) / cam->fu, yd = (v - cam->v0) / cam->fv;
			const double ax[5] = { x * r2, x * r2 * r2, x * r2 * r2 * r2, 2 * x * y, r2 + 2 * x * x };
			const double ay[5] = { y * r2, y * r2 * r2, y * r2 * r2 * r2, r2 + 2 * y * y, 2 * x * y };
			for (int c = 0; c < 5; c++)
				A(r, c) = cam->fu * ax[c], A(r + 1, c) = cam->fv * ay[c];
			b[r] = cam->fu * (xd - x), b[r + 1] = cam->fv * (yd - y);
			r += 2;
		}
	const Eigen::VectorXd c = A.colPivHouseholderQr().solve(b);
	cam->model = LC_CAMERA_OPENCV;
	cam->skew = 0;
	if (!c.allFinite()) {
		cam->k1 = cam->k2 = cam->k3 = cam->p1 = cam->p2 = 0;
		return;
	}
	cam->k1 = c[0], cam->k2 = c[1], cam->k3 = c[2], cam->p1 = c[3], cam->p2 = c[4];
}

double opencv_point_residual_px_grad(const double k[kIntrinsics], const double l[3], double u,
				     double v, double grad[kIntrinsics + 3])
{
	using J = ceres::Jet<double, kIntrinsics + 3>;
	J K[kIntrinsics], L[3];
	for (int i = 0; i < kIntrinsics; i++)
		K[i] = J(k[i], i);
	for (int c = 0; c < 3; c++)
		L[c] = J(l[c], kIntrinsics + c);
	const J r = opencv_point_residual_px(K, L, u, v);
	for (int i = 0; i < kIntrinsics + 3; i++)
		grad[i] = r.v[i];
	return r.a;
}

}  // namespace lc
