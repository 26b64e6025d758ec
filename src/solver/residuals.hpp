// Templated pieces of the eq. (26) residual, shared by the refinement's cost
// functions (with Jets) and the plain double evaluations (sanity, tests).
#pragma once

#include <ceres/rotation.h>

#include <cmath>

namespace lc {

// Layout of the intrinsics parameter block.
enum { kFu, kFv, kSkew, kU0, kV0, kK1, kK2, kP1, kP2, kIntrinsics };

// The stripe of one sample as a homogeneous line l on the camera's unit-z
// plane (l . [x_u 1] = 0). The stripe is the intersection of the laser plane of
// the hand pose (base: nB = hand_R nE, nB . x = nB . hand_t + s) and the working
// plane (np . x = dp); both planes are moved into the camera frame
// (n' = R^T n, d' = d - n . t) and l = d2' n1' - d1' n2' is the line through the
// images of all their common points.
// The camera rotation is R_BC = R0 exp([w]x): a local perturbation of a
// reference rotation, so there is no gimbal lock and w = 0 at the start.
// The hand pose is double (as read back) or T (with an errors-in-variables
// correction, hand_pose_corrected below).
template <typename T, typename H>
void stripe_image_line(const double R0[9], const H hand_R[9], const H hand_t[3],
		       const T w[3], const T t[3], const T nE[3], const T &s, const T np[3],
		       const T &dp, T l[3])
{
	T nb[3];
	for (int i = 0; i < 3; i++)
		nb[i] = hand_R[3 * i] * nE[0] + hand_R[3 * i + 1] * nE[1] + hand_R[3 * i + 2] * nE[2];
	T d1 = nb[0] * hand_t[0] + nb[1] * hand_t[1] + nb[2] * hand_t[2] + s;

	// R^T n = exp(-[w]x) (R0^T n)
	T q1[3], q2[3];
	for (int i = 0; i < 3; i++) {
		q1[i] = R0[i] * nb[0] + R0[3 + i] * nb[1] + R0[6 + i] * nb[2];
		q2[i] = R0[i] * np[0] + R0[3 + i] * np[1] + R0[6 + i] * np[2];
	}
	const T mw[3] = { -w[0], -w[1], -w[2] };
	T n1[3], n2[3];
	ceres::AngleAxisRotatePoint(mw, q1, n1);
	ceres::AngleAxisRotatePoint(mw, q2, n2);
	T d1c = d1 - (nb[0] * t[0] + nb[1] * t[1] + nb[2] * t[2]);
	T d2c = dp - (np[0] * t[0] + np[1] * t[1] + np[2] * t[2]);
	for (int i = 0; i < 3; i++)
		l[i] = d2c * n1[i] - d1c * n2[i];
}

// The hand pose with an errors-in-variables correction d = (e1 e2 e3 in rad,
// dt in mm): R' = R Rx(e1) Ry(e2) Rz(e3) (rotation error in the flange frame),
// t' = t + dt (base frame), the error model of src/sim/synth.c.
template <typename T>
void hand_pose_corrected(const double R[9], const double t[3], const T d[6], T Rc[9], T tc[3])
{
	using std::cos;
	using std::sin;
	const T c1 = cos(d[0]), s1 = sin(d[0]), c2 = cos(d[1]), s2 = sin(d[1]);
	const T c3 = cos(d[2]), s3 = sin(d[2]);
	// Rx Ry Rz, row-major
	const T E[9] = { c2 * c3, -c2 * s3, s2,
			 c1 * s3 + s1 * s2 * c3, c1 * c3 - s1 * s2 * s3, -s1 * c2,
			 s1 * s3 - c1 * s2 * c3, s1 * c3 + c1 * s2 * s3, c1 * c2 };
	for (int i = 0; i < 3; i++) {
		for (int j = 0; j < 3; j++)
			Rc[3 * i + j] = R[3 * i] * E[j] + R[3 * i + 1] * E[3 + j] + R[3 * i + 2] * E[6 + j];
		tc[i] = t[i] + d[3 + i];
	}
}

// Undistorted unit-z point of pixel (u, v), eqs. (2) then (1), and the 2x2
// Jacobian A = d x_u / d x_d (row-major) needed for the pixel-space distance.
template <typename T>
void undistort_with_jacobian(const T k[kIntrinsics], double u, double v, T xu[2], T A[4])
{
	T y = (v - k[kV0]) / k[kFv];
	T x = (u - k[kU0]) / k[kFu] - k[kSkew] * y;
	T r2 = x * x + y * y;
	T rad = k[kK1] * r2 + k[kK2] * r2 * r2;
	T drad = k[kK1] + 2.0 * k[kK2] * r2;  // d rad / d r2
	const T &p1 = k[kP1], &p2 = k[kP2];
	xu[0] = x + rad * x + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
	xu[1] = y + rad * y + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
	T cross = 2.0 * x * y * drad + 2.0 * p1 * x + 2.0 * p2 * y;
	A[0] = 1.0 + rad + 2.0 * x * x * drad + 2.0 * p1 * y + 6.0 * p2 * x;
	A[1] = cross;
	A[2] = cross;
	A[3] = 1.0 + rad + 2.0 * y * y * drad + 6.0 * p1 * y + 2.0 * p2 * x;
}

// Signed distance in pixels from pixel (u, v) to the distorted image of line l:
// g(u, v) = l . [x_u(u, v) 1] divided by |grad_(u,v) g|, i.e. the first-order
// point-to-curve distance in the distorted image (so that residuals, cost and
// sigmas are in pixels whatever the distortion).
template <typename T>
T point_residual_px(const T k[kIntrinsics], const T l[3], double u, double v)
{
	T xu[2], A[4];
	undistort_with_jacobian(k, u, v, xu, A);
	T g = l[0] * xu[0] + l[1] * xu[1] + l[2];
	// gradient w.r.t. the distorted normalised point, then through K^-1:
	// x = (u - u0)/fu - skew y, y = (v - v0)/fv
	T gx = l[0] * A[0] + l[1] * A[2];
	T gy = l[0] * A[1] + l[1] * A[3];
	T gu = gx / k[kFu];
	T gv = (gy - k[kSkew] * gx) / k[kFv];
	using std::sqrt;
	return g / sqrt(gu * gu + gv * gv);
}

// point_residual_px and its gradient w.r.t. (k[0..8], l[0..2]) in closed form:
// the same function as the template above, ~10x cheaper than a 12-wide Jet,
// which matters with 10^5 points. Checked against the Jet in test_refine.
inline double point_residual_px_grad(const double k[kIntrinsics], const double l[3], double u,
				     double v, double grad[kIntrinsics + 3])
{
	const double fu = k[kFu], fv = k[kFv], sk = k[kSkew];
	const double k1 = k[kK1], k2 = k[kK2], p1 = k[kP1], p2 = k[kP2];
	const double y = (v - k[kV0]) / fv;
	const double x = (u - k[kU0]) / fu - sk * y;
	const double r2 = x * x + y * y, rad = k1 * r2 + k2 * r2 * r2;
	const double drad = k1 + 2 * k2 * r2, dd = 2 * k2;  // d rad/d r2, d drad/d r2
	const double xu = x + rad * x + 2 * p1 * x * y + p2 * (r2 + 2 * x * x);
	const double yu = y + rad * y + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y;
	const double A00 = 1 + rad + 2 * x * x * drad + 2 * p1 * y + 6 * p2 * x;
	const double A01 = 2 * x * y * drad + 2 * p1 * x + 2 * p2 * y;
	const double A11 = 1 + rad + 2 * y * y * drad + 6 * p1 * y + 2 * p2 * x;
	const double l0 = l[0], l1 = l[1];
	const double g = l0 * xu + l1 * yu + l[2];
	const double gx = l0 * A00 + l1 * A01, gy = l0 * A01 + l1 * A11;
	const double gu = gx / fu, gv = (gy - sk * gx) / fv;
	const double N = std::sqrt(gu * gu + gv * gv), r = g / N;

	// derivatives of A w.r.t. x, y (second derivatives of the distortion)
	const double A00x = 6 * x * drad + 4 * x * x * x * dd + 6 * p2;
	const double A00y = 2 * y * drad + 4 * x * x * y * dd + 2 * p1;  // = A01x
	const double A01y = 2 * x * drad + 4 * x * y * y * dd + 2 * p2;  // = A11x
	const double A11y = 6 * y * drad + 4 * y * y * y * dd + 6 * p1;
	const double gxx = l0 * A00x + l1 * A00y, gxy = l0 * A00y + l1 * A01y;
	const double gyx = gxy, gyy = l0 * A01y + l1 * A11y;

	// D[i] for i over (fu fv sk u0 v0 k1 k2 p1 p2 l0 l1 l2): of g, gx, gy
	double Dg[12] = {}, Dgx[12] = {}, Dgy[12] = {};
	// through x, y: x = (u - u0)/fu - sk y, y = (v - v0)/fv
	const double dx[5] = { -(x + sk * y) / fu, sk * y / fv, -y, -1 / fu, sk / fv };
	const double dy[5] = { 0, -y / fv, 0, 0, -1 / fv };
	for (int i = 0; i < 5; i++) {
		Dg[i] = gx * dx[i] + gy * dy[i];
		Dgx[i] = gxx * dx[i] + gxy * dy[i];
		Dgy[i] = gyx * dx[i] + gyy * dy[i];
	}
	const double lxy = l0 * x + l1 * y;
	Dg[kK1] = lxy * r2;
	Dg[kK2] = lxy * r2 * r2;
	Dg[kP1] = l0 * 2 * x * y + l1 * (r2 + 2 * y * y);
	Dg[kP2] = l0 * (r2 + 2 * x * x) + l1 * 2 * x * y;
	// A00, A01, A11 w.r.t. k1 k2 p1 p2
	const double a00[4] = { r2 + 2 * x * x, r2 * r2 + 4 * x * x * r2, 2 * y, 6 * x };
	const double a01[4] = { 2 * x * y, 4 * x * y * r2, 2 * x, 2 * y };
	const double a11[4] = { r2 + 2 * y * y, r2 * r2 + 4 * y * y * r2, 6 * y, 2 * x };
	for (int j = 0; j < 4; j++) {
		Dgx[kK1 + j] = l0 * a00[j] + l1 * a01[j];
		Dgy[kK1 + j] = l0 * a01[j] + l1 * a11[j];
	}
	Dg[9] = xu, Dg[10] = yu, Dg[11] = 1;
	Dgx[9] = A00, Dgx[10] = A01;
	Dgy[9] = A01, Dgy[10] = A11;

	for (int i = 0; i < 12; i++) {
		double dgu = Dgx[i] / fu, dgv = (Dgy[i] - sk * Dgx[i]) / fv;
		if (i == kFu)
			dgu -= gu / fu;
		else if (i == kFv)
			dgv -= gv / fv;
		else if (i == kSkew)
			dgv -= gx / fv;
		const double dN = (gu * dgu + gv * dgv) / N;
		grad[i] = (Dg[i] - r * dN) / N;
	}
	return r;
}

}  // namespace lc
