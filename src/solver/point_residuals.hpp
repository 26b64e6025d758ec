// The point laser's spot residual (templated for Ceres' Jets and plain
// doubles): the model's spot of one pose against the observed pixel.
#pragma once

#include <ceres/rotation.h>

#include "solver/residuals.hpp"

namespace lc {

// The ray's point in the hand frame is q0 + U y (U: 3 x 2 row-major, across
// the start's beam): two numbers, so that sliding the point along the ray
// (which changes nothing) is not a free parameter.
struct SpotGeometry {
	double R0[9];  // reference camera rotation, R_BC = R0 exp([w]x)
	double q0[3];
	double U[6];
};

// The spot of hand pose (hR, ht) on plane (np, dp) in the camera's unit-z
// plane: X = p + lambda D, p = hR q + ht, D = hR dE, n . X = d; then
// x = R_BC^T (X - t_BC) divided by its depth. *depth and *ahead (the beam
// length lambda) say whether the spot is in front of the camera and the laser.
template <typename T, typename H>
void spot_unit_plane(const SpotGeometry &g, const H hR[9], const H ht[3], const T w[3], const T t[3],
		     const T dE[3], const T y[2], const T np[3], const T &dp, T x[2], T *depth, T *ahead)
{
	T q[3], p[3], D[3];
	for (int i = 0; i < 3; i++)
		q[i] = g.q0[i] + g.U[2 * i] * y[0] + g.U[2 * i + 1] * y[1];
	for (int i = 0; i < 3; i++) {
		p[i] = hR[3 * i] * q[0] + hR[3 * i + 1] * q[1] + hR[3 * i + 2] * q[2] + ht[i];
		D[i] = hR[3 * i] * dE[0] + hR[3 * i + 1] * dE[1] + hR[3 * i + 2] * dE[2];
	}
	const T lambda = (dp - (np[0] * p[0] + np[1] * p[1] + np[2] * p[2])) /
			 (np[0] * D[0] + np[1] * D[1] + np[2] * D[2]);
	T v[3];
	for (int i = 0; i < 3; i++)
		v[i] = p[i] + lambda * D[i] - t[i];
	// R_BC^T v = exp(-[w]x) R0^T v
	T r0[3];
	for (int i = 0; i < 3; i++)
		r0[i] = g.R0[i] * v[0] + g.R0[3 + i] * v[1] + g.R0[6 + i] * v[2];
	const T mw[3] = { -w[0], -w[1], -w[2] };
	T c[3];
	ceres::AngleAxisRotatePoint(mw, r0, c);
	x[0] = c[0] / c[2];
	x[1] = c[1] / c[2];
	*depth = c[2];
	*ahead = lambda;
}

// The pixel offset of the observed spot (u, v) from the model's point x on
// the unit-z plane, to first order: (d x_u / d pixel)^-1 (x_u(u, v) - x).
template <typename T>
void spot_residual_px(const T k[kIntrinsics], double u, double v, const T x[2], T r[2])
{
	T xu[2], A[4];
	undistort_with_jacobian(k, u, v, xu, A);
	const T e0 = xu[0] - x[0], e1 = xu[1] - x[1];
	// A^-1 e, then K's 2 x 2 part: pixel = [fu, skew fu; 0, fv] x_d
	const T det = A[0] * A[3] - A[1] * A[2];
	const T a0 = (A[3] * e0 - A[1] * e1) / det, a1 = (A[0] * e1 - A[2] * e0) / det;
	r[0] = k[kFu] * a0 + k[kSkew] * k[kFu] * a1;
	r[1] = k[kFv] * a1;
}

}  // namespace lc
