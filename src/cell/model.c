#include "lasercal/model.h"

#include <math.h>
#include <string.h>

#define DEG (M_PI / 180.0)

void lc_mat3_mul(const double A[9], const double B[9], double C[9])
{
	double T[9];
	for (int i = 0; i < 3; i++)
		for (int j = 0; j < 3; j++)
			T[3 * i + j] = A[3 * i] * B[j] + A[3 * i + 1] * B[3 + j] + A[3 * i + 2] * B[6 + j];
	memcpy(C, T, sizeof T);
}

void lc_mat3_apply(const double A[9], const double x[3], double y[3])
{
	double r[3];
	for (int i = 0; i < 3; i++)
		r[i] = A[3 * i] * x[0] + A[3 * i + 1] * x[1] + A[3 * i + 2] * x[2];
	memcpy(y, r, sizeof r);
}

void lc_mat3_apply_t(const double A[9], const double x[3], double y[3])
{
	double r[3];
	for (int i = 0; i < 3; i++)
		r[i] = A[i] * x[0] + A[3 + i] * x[1] + A[6 + i] * x[2];
	memcpy(y, r, sizeof r);
}

void lc_rot_from_zyx_deg(const double zyx[3], double R[9])
{
	double cz = cos(zyx[0] * DEG), sz = sin(zyx[0] * DEG);
	double cy = cos(zyx[1] * DEG), sy = sin(zyx[1] * DEG);
	double cx = cos(zyx[2] * DEG), sx = sin(zyx[2] * DEG);
	double Rz[9] = { cz, -sz, 0, sz, cz, 0, 0, 0, 1 };
	double Ry[9] = { cy, 0, sy, 0, 1, 0, -sy, 0, cy };
	double Rx[9] = { 1, 0, 0, 0, cx, -sx, 0, sx, cx };
	double T[9];
	lc_mat3_mul(Rz, Ry, T);
	lc_mat3_mul(T, Rx, R);
}

void lc_rot_to_zyx_deg(const double R[9], double zyx[3])
{
	/* R[6] = -sin(phi); at the gimbal pole keep varphi = 0. */
	double sy = -R[6];
	if (sy > 1)
		sy = 1;
	if (sy < -1)
		sy = -1;
	double phi = asin(sy);
	double theta, varphi;
	if (fabs(sy) < 1 - 1e-12) {
		theta = atan2(R[3], R[0]);
		varphi = atan2(R[7], R[8]);
	} else {
		theta = atan2(-R[1], R[4]);
		varphi = 0;
	}
	zyx[0] = theta / DEG;
	zyx[1] = phi / DEG;
	zyx[2] = varphi / DEG;
}

void lc_rot_axis_angle_deg(const double axis[3], double angle_deg, double R[9])
{
	double n = sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
	if (!(n > 0)) {
		/* no axis, no rotation (was NaN from 0/0) */
		static const double I[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };
		memcpy(R, I, sizeof I);
		return;
	}
	double x = axis[0] / n, y = axis[1] / n, z = axis[2] / n;
	double c = cos(angle_deg * DEG), s = sin(angle_deg * DEG), C = 1 - c;
	double T[9] = { c + x * x * C,     x * y * C - z * s, x * z * C + y * s,
			y * x * C + z * s, c + y * y * C,     y * z * C - x * s,
			z * x * C - y * s, z * y * C + x * s, c + z * z * C };
	memcpy(R, T, sizeof T);
}

double lc_rot_orthonormality_error(const double R[9])
{
	double worst = 0;
	for (int i = 0; i < 3; i++)
		for (int j = 0; j < 3; j++) {
			double d = R[3 * i] * R[3 * j] + R[3 * i + 1] * R[3 * j + 1] +
				   R[3 * i + 2] * R[3 * j + 2] - (i == j);
			if (fabs(d) > worst || isnan(d))
				worst = isnan(d) ? INFINITY : fabs(d);
		}
	return worst;
}

double lc_vec3_dot(const double a[3], const double b[3])
{
	return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

void lc_vec3_cross(const double a[3], const double b[3], double c[3])
{
	double r[3] = { a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0] };
	memcpy(c, r, sizeof r);
}

double lc_vec3_norm(const double a[3])
{
	return sqrt(lc_vec3_dot(a, a));
}

int lc_vec3_normalize(double a[3])
{
	double n = lc_vec3_norm(a);
	if (!(n > 1e-12))
		return -1;
	for (int i = 0; i < 3; i++)
		a[i] /= n;
	return 0;
}

int lc_plane_from_a(const double a[3], double n[3], double *d)
{
	double len = sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
	if (!(len > 0))
		return -1;
	for (int i = 0; i < 3; i++)
		n[i] = a[i] / len;
	*d = len;
	return 0;
}

void lc_camera_undistort(const lc_camera *c, double u, double v, double xu[2])
{
	if (c->model == LC_CAMERA_OPENCV) {
		lc_camera_opencv_undistort(c, u, v, xu);
		return;
	}
	/* K^-1: y = (v - v0)/fv, x = (u - u0 - skew*fu*y)/fu */
	double y = (v - c->v0) / c->fv;
	double x = (u - c->u0 - c->skew * c->fu * y) / c->fu;
	double r2 = x * x + y * y;
	double radial = c->k1 * r2 + c->k2 * r2 * r2;
	xu[0] = x + radial * x + 2 * c->p1 * x * y + c->p2 * (r2 + 2 * x * x);
	xu[1] = y + radial * y + c->p1 * (r2 + 2 * y * y) + 2 * c->p2 * x * y;
}

int lc_camera_distort(const lc_camera *c, const double xu[2], double uv[2])
{
	if (c->model == LC_CAMERA_OPENCV)
		return lc_camera_opencv_distort(c, xu, uv);
	/* Solve f(x) = xu for the distorted normalised point x by Newton's method. */
	double x = xu[0], y = xu[1];
	int ok = 0;
	for (int it = 0; it < 50; it++) {
		double r2 = x * x + y * y;
		double radial = c->k1 * r2 + c->k2 * r2 * r2;
		double dradial = c->k1 + 2 * c->k2 * r2; /* d radial / d r2 */
		double fx = x + radial * x + 2 * c->p1 * x * y + c->p2 * (r2 + 2 * x * x) - xu[0];
		double fy = y + radial * y + c->p1 * (r2 + 2 * y * y) + 2 * c->p2 * x * y - xu[1];
		double j00 = 1 + radial + 2 * x * x * dradial + 2 * c->p1 * y + 6 * c->p2 * x;
		double j01 = 2 * x * y * dradial + 2 * c->p1 * x + 2 * c->p2 * y;
		double j10 = 2 * x * y * dradial + 2 * c->p1 * x + 2 * c->p2 * y;
		double j11 = 1 + radial + 2 * y * y * dradial + 6 * c->p1 * y + 2 * c->p2 * x;
		double det = j00 * j11 - j01 * j10;
		if (!(fabs(det) > 1e-12))
			return -1;
		double dx = (j11 * fx - j01 * fy) / det;
		double dy = (-j10 * fx + j00 * fy) / det;
		x -= dx;
		y -= dy;
		if (fabs(dx) + fabs(dy) < 1e-15 * (1 + fabs(x) + fabs(y))) {
			ok = 1;
			break;
		}
	}
	if (!ok || !isfinite(x) || !isfinite(y))
		return -1;
	/* Reject a root on the far side of a radial fold: the model must stay
	 * monotonic between the centre and the point. */
	double r2 = x * x + y * y;
	if (1 + 3 * c->k1 * r2 + 5 * c->k2 * r2 * r2 <= 0)
		return -1;
	uv[0] = c->fu * x + c->skew * c->fu * y + c->u0;
	uv[1] = c->fv * y + c->v0;
	return 0;
}

int lc_project_base_point(const lc_cell *cell, const double pB[3], double uv[2])
{
	const lc_rigid *T = &cell->camera_in_base;
	double d[3] = { pB[0] - T->t[0], pB[1] - T->t[1], pB[2] - T->t[2] }, pC[3];
	lc_mat3_apply_t(T->R, d, pC);
	if (!(pC[2] > 1e-9))
		return -1;
	double xu[2] = { pC[0] / pC[2], pC[1] / pC[2] };
	return lc_camera_distort(&cell->camera, xu, uv);
}

void lc_laser_plane_base(const lc_cell *cell, const double hand_R[9], const double hand_t[3],
			 double n[3], double *d)
{
	double nE[3], s;
	lc_plane_from_a(cell->laser_a, nE, &s);
	lc_mat3_apply(hand_R, nE, n);
	*d = n[0] * hand_t[0] + n[1] * hand_t[1] + n[2] * hand_t[2] + s;
}

int lc_stripe_line_base(const lc_cell *cell, int plane, const double hand_R[9],
			const double hand_t[3], double point[3], double dir[3])
{
	double n1[3], d1, n2[3], d2;
	lc_laser_plane_base(cell, hand_R, hand_t, n1, &d1);
	if (lc_plane_from_a(cell->plane_a[plane], n2, &d2) < 0)
		return -1;
	double u[3] = { n1[1] * n2[2] - n1[2] * n2[1], n1[2] * n2[0] - n1[0] * n2[2],
			n1[0] * n2[1] - n1[1] * n2[0] };
	double len2 = u[0] * u[0] + u[1] * u[1] + u[2] * u[2];
	if (!(len2 > 1e-18))
		return -1;
	/* point = (d1 (n2 x u) + d2 (u x n1)) / |u|^2 lies on both planes and u.point = 0 */
	double a[3] = { n2[1] * u[2] - n2[2] * u[1], n2[2] * u[0] - n2[0] * u[2], n2[0] * u[1] - n2[1] * u[0] };
	double b[3] = { u[1] * n1[2] - u[2] * n1[1], u[2] * n1[0] - u[0] * n1[2], u[0] * n1[1] - u[1] * n1[0] };
	double len = sqrt(len2);
	for (int i = 0; i < 3; i++) {
		point[i] = (d1 * a[i] + d2 * b[i]) / len2;
		dir[i] = u[i] / len;
	}
	return 0;
}
