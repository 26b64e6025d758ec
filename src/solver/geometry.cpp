// src/solver/geometry.hpp.
#include "solver/geometry.hpp"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>

namespace lc {

using Eigen::Matrix3d;
using Eigen::Vector3d;

std::string strf(const char *fmt, ...)
{
	char buf[512];
	va_list ap;
	va_start(ap, fmt);
	vsnprintf(buf, sizeof buf, fmt, ap);
	va_end(ap);
	return buf;
}

double rotation_angle_deg(const Matrix3d &A, const Matrix3d &B)
{
	double c = std::clamp(((A.transpose() * B).trace() - 1) / 2, -1.0, 1.0);
	return std::acos(c) * 180 / M_PI;
}

Matrix3d nearest_rotation(const Matrix3d &S)
{
	Eigen::JacobiSVD<Matrix3d> svd(S, Eigen::ComputeFullU | Eigen::ComputeFullV);
	Matrix3d D = Matrix3d::Identity();
	D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() > 0 ? 1 : -1;
	return svd.matrixU() * D * svd.matrixV().transpose();
}

// Gram-Schmidt from the last row.
void rq3(const Matrix3d &A, Matrix3d *K, Matrix3d *R)
{
	Vector3d r3 = A.row(2).transpose().normalized();
	double k22 = A.row(2).norm();
	double k12 = A.row(1).dot(r3.transpose());
	Vector3d v2 = A.row(1).transpose() - k12 * r3;
	double k11 = v2.norm();
	Vector3d r2 = v2 / k11;
	double k01 = A.row(0).dot(r2.transpose()), k02 = A.row(0).dot(r3.transpose());
	Vector3d v1 = A.row(0).transpose() - k01 * r2 - k02 * r3;
	double k00 = v1.norm();
	*K << k00, k01, k02, 0, k11, k12, 0, 0, k22;
	R->row(0) = (v1 / k00).transpose();
	R->row(1) = r2.transpose();
	R->row(2) = r3.transpose();
	*K /= k22;
}

Vector3d fit_plane(const std::vector<Vector3d> &pts, Vector3d *eig)
{
	Vector3d c = Vector3d::Zero();
	for (const auto &p : pts)
		c += p;
	c /= double(pts.size());
	Matrix3d S = Matrix3d::Zero();
	for (const auto &p : pts)
		S += (p - c) * (p - c).transpose();
	Eigen::SelfAdjointEigenSolver<Matrix3d> es(S);
	if (eig)
		*eig = es.eigenvalues();
	const Vector3d n = es.eigenvectors().col(0);
	return n.dot(c) * n;
}

void set_camera(const Matrix3d &K_any, int width, int height, double c1, double c2, const Matrix3d &RCB,
		const Vector3d &tBC, lc_cell *out)
{
	const Matrix3d K = K_any / K_any(2, 2);
	lc_camera &c = out->camera;
	c.width = width;
	c.height = height;
	c.fu = K(0, 0);
	c.fv = K(1, 1);
	c.skew = K(0, 1) / K(0, 0);
	c.u0 = K(0, 2);
	c.v0 = K(1, 2);
	c.k1 = c1 * c.fu * c.fu;
	c.k2 = c2 * std::pow(c.fu, 4);
	const Matrix3d RBC = RCB.transpose();
	for (int i = 0; i < 3; i++) {
		for (int j = 0; j < 3; j++)
			out->camera_in_base.R[3 * i + j] = RBC(i, j);
		out->camera_in_base.t[i] = tBC(i);
	}
}

}  // namespace lc
