// The opencv camera model in the refinement (solver.camera_model: opencv):
// OpenCV's plumb_bob, x_u -> x_d, with skew fixed at 0. It shares the
// intrinsics block of the paper's model (residuals.hpp): the skew slot, which
// the opencv model does not have, holds k3. The point residual is the same
// pixel-space distance to the stripe's image; x_u of a pixel is found by
// Newton iterations in double and one last Newton step in T, which carries
// the derivatives (the implicit function theorem's).
#pragma once

#include <ceres/jet.h>

#include <cmath>

#include "lasercal/model.h"
#include "solver/residuals.hpp"

namespace lc {

enum { kK3 = kSkew };  // the opencv model's k3 in the intrinsics block

// The intrinsics block of cam in the layout above, and back.
void pack_intrinsics(const lc_camera &cam, double k[kIntrinsics]);
void unpack_intrinsics(int model, const double k[kIntrinsics], lc_camera *cam);

// A paper-model camera as the opencv model that best reproduces its pixels:
// K kept (skew dropped: the distorted point takes it), k1 k2 p1 p2 k3 by
// linear least squares over a grid of the image. The refinement's start
// when solver.camera_model is opencv.
void opencv_start_from_paper(lc_camera *cam);

inline double value_of(double x) { return x; }
template <int N>
double value_of(const ceres::Jet<double, N> &x)
{
	return x.a;
}

// x_d of x_u and d x_d / d x_u (row-major).
template <typename T, typename X>
void opencv_forward(const T k[kIntrinsics], const X &x, const X &y, X xd[2], X J[4])
{
	const X r2 = x * x + y * y;
	const X f = 1.0 + r2 * (k[kK1] + r2 * (k[kK2] + r2 * k[kK3]));
	const X fp = k[kK1] + r2 * (2.0 * k[kK2] + 3.0 * k[kK3] * r2);
	const T &p1 = k[kP1], &p2 = k[kP2];
	xd[0] = x * f + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
	xd[1] = y * f + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
	const X cross = 2.0 * x * y * fp + 2.0 * p1 * x + 2.0 * p2 * y;
	J[0] = f + 2.0 * x * x * fp + 2.0 * p1 * y + 6.0 * p2 * x;
	J[1] = cross;
	J[2] = cross;
	J[3] = f + 2.0 * y * y * fp + 6.0 * p1 * y + 2.0 * p2 * x;
}

// x_u of pixel (u, v) in double (Newton from x_d); false when the Jacobian
// is singular on the way.
bool opencv_undistort_double(const double k[kIntrinsics], double u, double v, double xu[2]);

// The undistorted point of pixel (u, v) and A = d x_u / d x_d (row-major).
template <typename T>
void opencv_undistort_with_jacobian(const T k[kIntrinsics], double u, double v, T xu[2], T A[4])
{
	double kd[kIntrinsics], x0[2];
	for (int i = 0; i < kIntrinsics; i++)
		kd[i] = value_of(k[i]);
	opencv_undistort_double(kd, u, v, x0);
	const T xd[2] = { (u - k[kU0]) / k[kFu], (v - k[kV0]) / k[kFv] };
	// one Newton step in T from the converged x0: the value stays, the
	// derivatives become -J^-1 d(F - x_d)/d(parameters)
	T f[2], J[4];
	const T X0(x0[0]), Y0(x0[1]);
	opencv_forward(k, X0, Y0, f, J);
	T det = J[0] * J[3] - J[1] * J[2];
	T ex = f[0] - xd[0], ey = f[1] - xd[1];
	xu[0] = X0 - (J[3] * ex - J[1] * ey) / det;
	xu[1] = Y0 - (-J[2] * ex + J[0] * ey) / det;
	opencv_forward(k, xu[0], xu[1], f, J);
	det = J[0] * J[3] - J[1] * J[2];
	A[0] = J[3] / det;
	A[1] = -J[1] / det;
	A[2] = -J[2] / det;
	A[3] = J[0] / det;
}

// point_residual_px (residuals.hpp) for the opencv model: no skew in K^-1.
template <typename T>
T opencv_point_residual_px(const T k[kIntrinsics], const T l[3], double u, double v)
{
	T xu[2], A[4];
	opencv_undistort_with_jacobian(k, u, v, xu, A);
	const T g = l[0] * xu[0] + l[1] * xu[1] + l[2];
	const T gx = l[0] * A[0] + l[1] * A[2];  // d g / d x_d
	const T gy = l[0] * A[1] + l[1] * A[3];
	const T gu = gx / k[kFu], gv = gy / k[kFv];
	using std::sqrt;
	return g / sqrt(gu * gu + gv * gv);
}

// It and its gradient over (k, l) (Jets; src/solver/opencv_model.cpp).
double opencv_point_residual_px_grad(const double k[kIntrinsics], const double l[3], double u,
				     double v, double grad[kIntrinsics + 3]);

// The residual of either model, for the refinement's cost.
inline double camera_point_residual_px(bool opencv, const double k[kIntrinsics], const double l[3],
				       double u, double v)
{
	return opencv ? opencv_point_residual_px(k, l, u, v) : point_residual_px(k, l, u, v);
}
inline double camera_point_residual_px_grad(bool opencv, const double k[kIntrinsics], const double l[3],
					    double u, double v, double grad[kIntrinsics + 3])
{
	return opencv ? opencv_point_residual_px_grad(k, l, u, v, grad)
		      : point_residual_px_grad(k, l, u, v, grad);
}
// x_u of a pixel for either model (the sanity check's depth).
inline void camera_undistort(bool opencv, const double k[kIntrinsics], double u, double v, double xu[2])
{
	double A[4];
	if (opencv)
		opencv_undistort_double(k, u, v, xu);
	else
		undistort_with_jacobian(k, u, v, xu, A);
}

}  // namespace lc
