/* Unit tests of the cell model (src/cell/model.c): rotations, the inverse Brown
 * distortion, projection, laser and stripe geometry. Random cases print their
 * seed; LC_SEED=N replays one. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "lasercal/model.h"
#include "lasercal/synth.h"
#include "test_util.h"

static uint64_t test_seed;

static double det3(const double R[9])
{
	return R[0] * (R[4] * R[8] - R[5] * R[7]) - R[1] * (R[3] * R[8] - R[5] * R[6]) +
	       R[2] * (R[3] * R[7] - R[4] * R[6]);
}

/* ---------------------------------------------------------- rotations --- */

typedef struct zyx_case {
	double zyx[3];
} zyx_case;

static const double ex[3] = { 1, 0, 0 }, ey[3] = { 0, 1, 0 }, ez[3] = { 0, 0, 1 };

/* R from Euler angles two independent ways: the composed axis-angle
 * rotations must equal lc_rot_from_zyx_deg, and angles must come back. */
static void check_zyx(const char *what, const double zyx[3])
{
	double R[9], Rz[9], Ry[9], Rx[9], T[9], back[3];
	lc_rot_from_zyx_deg(zyx, R);
	lc_rot_axis_angle_deg(ez, zyx[0], Rz);
	lc_rot_axis_angle_deg(ey, zyx[1], Ry);
	lc_rot_axis_angle_deg(ex, zyx[2], Rx);
	lc_mat3_mul(Rz, Ry, T);
	lc_mat3_mul(T, Rx, T);
	if (max_abs_diff(R, T, 9) > 1e-14)
		fail_msg("%s: (%g %g %g): Rz Ry Rx differs by %g", what, zyx[0], zyx[1], zyx[2],
			 max_abs_diff(R, T, 9));
	if (lc_rot_orthonormality_error(R) > 1e-14 || fabs(det3(R) - 1) > 1e-14)
		fail_msg("%s: not a rotation", what);
	lc_rot_to_zyx_deg(R, back);
	if (fabs(fabs(zyx[1]) - 90) > 1e-6) {
		if (max_abs_diff(back, zyx, 3) > 1e-9)
			fail_msg("%s: (%g %g %g) came back as (%.12g %.12g %.12g)", what, zyx[0],
				 zyx[1], zyx[2], back[0], back[1], back[2]);
	} else {
		/* at the pole only the matrix is defined; it must be reproduced */
		double R2[9];
		lc_rot_from_zyx_deg(back, R2);
		if (max_abs_diff(R, R2, 9) > 1e-9)
			fail_msg("%s: gimbal pole not reproduced (%g)", what, max_abs_diff(R, R2, 9));
	}
}

static void test_zyx_case(void **state)
{
	const zyx_case *c = *state;
	check_zyx("table", c->zyx);
}

static const zyx_case zyx_identity = { { 0, 0, 0 } };
static const zyx_case zyx_paper_sim = { { -90, -10, -170 } };
static const zyx_case zyx_paper_real = { { 152.73, -21.41, -152.88 } };
static const zyx_case zyx_near_pole = { { 30, 89.9, -40 } };
static const zyx_case zyx_pole_up = { { 30, 90, 0 } };
static const zyx_case zyx_pole_down = { { -120, -90, 0 } };
static const zyx_case zyx_wrap = { { 179.9, 0.5, -179.9 } };

static void test_zyx_random(void **state)
{
	lc_rng r;
	lc_rng_seed(&r, test_seed);
	for (int i = 0; i < 2000; i++) {
		double zyx[3] = { -180 + 360 * lc_rng_uniform(&r), -89 + 178 * lc_rng_uniform(&r),
				  -180 + 360 * lc_rng_uniform(&r) };
		check_zyx("random", zyx);
	}
}

/* Hand-computed matrices: one rotation per axis, and the composition order. */
static void test_rot_hand_computed(void **state)
{
	static const struct {
		const char *desc;
		double zyx[3];
		double R[9];
	} cases[] = {
		{ "Rz(90)", { 90, 0, 0 }, { 0, -1, 0, 1, 0, 0, 0, 0, 1 } },
		{ "Ry(90)", { 0, 90, 0 }, { 0, 0, 1, 0, 1, 0, -1, 0, 0 } },
		{ "Rx(90)", { 0, 0, 90 }, { 1, 0, 0, 0, 0, -1, 0, 1, 0 } },
		/* composition order: Rz(90) Rx(90) maps x->y, y->z, z->x */
		{ "Rz(90) Rx(90)", { 90, 0, 90 }, { 0, 0, 1, 1, 0, 0, 0, 1, 0 } },
		{ "Rx(180): camera looking down", { 0, 0, 180 }, { 1, 0, 0, 0, -1, 0, 0, 0, -1 } },
	};
	for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
		double R[9];
		lc_rot_from_zyx_deg(cases[i].zyx, R);
		if (max_abs_diff(R, cases[i].R, 9) > 1e-15)
			fail_msg("%s: wrong matrix (off by %g)", cases[i].desc,
				 max_abs_diff(R, cases[i].R, 9));
	}
	/* apply / apply_t / mul agree with the matrix definition */
	double R[9], x[3] = { 1, 2, 3 }, y[3], z[3], RtR[9], Rt[9];
	lc_rot_from_zyx_deg((double[3]){ 10, 20, 30 }, R);
	lc_mat3_apply(R, x, y);
	lc_mat3_apply_t(R, y, z);
	assert_true(max_abs_diff(x, z, 3) < 1e-14);
	for (int i = 0; i < 3; i++)
		for (int j = 0; j < 3; j++)
			Rt[3 * i + j] = R[3 * j + i];
	lc_mat3_mul(Rt, R, RtR);
	const double I[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };
	assert_true(max_abs_diff(RtR, I, 9) < 1e-14);
	/* a non-rotation is reported as one */
	double S[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1.01 };
	assert_true(fabs(lc_rot_orthonormality_error(S) - 0.0201) < 1e-12);
	double N[9] = { NAN, 0, 0, 0, 1, 0, 0, 0, 1 };
	assert_true(isinf(lc_rot_orthonormality_error(N)));
}

static void test_axis_angle(void **state)
{
	/* axis need not be unit; rotating the axis leaves it fixed; a zero
	 * axis gives the identity instead of NaN */
	double R[9], a[3] = { 2, -1, 0.5 }, b[3];
	lc_rot_axis_angle_deg(a, 37, R);
	lc_mat3_apply(R, a, b);
	assert_true(max_abs_diff(a, b, 3) < 1e-14);
	double cosang = (R[0] + R[4] + R[8] - 1) / 2;
	assert_true(fabs(acos(cosang) * 180 / M_PI - 37) < 1e-10);
	double zero[3] = { 0, 0, 0 };
	const double I[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };
	lc_rot_axis_angle_deg(zero, 12, R);
	if (max_abs_diff(R, I, 9) != 0)
		fail_msg("zero axis: expected the identity");
}

/* ------------------------------------------------------------ camera --- */

typedef struct dist_case {
	lc_camera cam;
	double tol_px;
} dist_case;

#define CAM(w, h, fu_, fv_, sk, u0_, v0_, k1_, k2_, p1_, p2_)                                  \
	{ .width = w, .height = h, .fu = fu_, .fv = fv_, .skew = sk, .u0 = u0_, .v0 = v0_,      \
	  .k1 = k1_, .k2 = k2_, .p1 = p1_, .p2 = p2_ }

static const dist_case dist_none = { CAM(640, 480, 1000, 1000, 0, 320, 240, 0, 0, 0, 0), 1e-9 };
static const dist_case dist_mild = { CAM(640, 480, 800, 810, 0.001, 330, 250, -0.2, 0.1, 0.001, -0.002), 1e-9 };
/* the brief's strong case at the paper's 640x480 and at 1280x1024 */
static const dist_case dist_strong_640 = { CAM(640, 480, 1277.02, 1284.02, -0.0287, 228.27, 198.04, 0.5, 0.29, -0.035, -0.043), 1e-9 };
static const dist_case dist_strong_1280 = { CAM(1280, 1024, 1277.02, 1284.02, -0.0287, 548, 470, 0.5, 0.29, -0.035, -0.043), 1e-9 };
/* strong distortion with a short lens: r^2 up to ~1.5 at the corners */
static const dist_case dist_strong_wide = { CAM(1280, 1024, 700, 700, 0, 640, 512, 0.5, 0.29, -0.035, -0.043), 1e-9 };

/* Pixel -> undistorted -> pixel at the corners, edge midpoints and a grid. */
static void test_distort_round_trip(void **state)
{
	const dist_case *c = *state;
	const lc_camera *k = &c->cam;
	double worst = 0;
	int n = 0;
	for (int i = 0; i <= 16; i++)
		for (int j = 0; j <= 16; j++) {
			double u = (k->width - 1) * i / 16.0, v = (k->height - 1) * j / 16.0;
			double xu[2], uv[2];
			lc_camera_undistort(k, u, v, xu);
			if (lc_camera_distort(k, xu, uv) < 0)
				fail_msg("pixel (%g, %g): distort failed to invert", u, v);
			double e = hypot(uv[0] - u, uv[1] - v);
			if (e > worst)
				worst = e;
			n++;
		}
	/* and random pixels, where Newton's stopping rule could stall */
	lc_rng r;
	lc_rng_seed(&r, test_seed ^ 0xd15);
	for (int i = 0; i < 20000; i++) {
		double u = (k->width - 1) * lc_rng_uniform(&r), v = (k->height - 1) * lc_rng_uniform(&r);
		double xu[2], uv[2];
		lc_camera_undistort(k, u, v, xu);
		if (lc_camera_distort(k, xu, uv) < 0)
			fail_msg("seed %llu: pixel (%.17g, %.17g): distort failed to invert",
				 (unsigned long long)test_seed, u, v);
		double e = hypot(uv[0] - u, uv[1] - v);
		if (e > worst)
			worst = e;
		n++;
	}
	print_message("    %d pixels, worst round trip %.3g px\n", n, worst);
	if (worst > c->tol_px)
		fail_msg("round trip error %.3g px > %.3g", worst, c->tol_px);
	/* the corners explicitly, and the other direction (undistorted first) */
	const double corners[4][2] = { { 0, 0 }, { k->width - 1, 0 }, { 0, k->height - 1 },
				       { k->width - 1, k->height - 1 } };
	for (int i = 0; i < 4; i++) {
		double xu[2], uv[2], xu2[2];
		lc_camera_undistort(k, corners[i][0], corners[i][1], xu);
		assert_int_equal(lc_camera_distort(k, xu, uv), 0);
		assert_true(hypot(uv[0] - corners[i][0], uv[1] - corners[i][1]) < c->tol_px);
		lc_camera_undistort(k, uv[0], uv[1], xu2);
		assert_true(hypot(xu2[0] - xu[0], xu2[1] - xu[1]) < 1e-14);
	}
}

/* Eq. (1) by hand: x_d = (0.1, -0.2), r^2 = 0.05. */
static void test_undistort_hand_computed(void **state)
{
	lc_camera k = CAM(640, 480, 1000, 1000, 0, 320, 240, 0.5, 0.29, -0.035, -0.043);
	double xd = 0.1, yd = -0.2, r2 = 0.05, rad = 0.5 * r2 + 0.29 * r2 * r2; /* 0.025725 */
	double xu_expect = xd + rad * xd + 2 * -0.035 * xd * yd + -0.043 * (r2 + 2 * xd * xd);
	double yu_expect = yd + rad * yd + -0.035 * (r2 + 2 * yd * yd) + 2 * -0.043 * xd * yd;
	/* numbers: 0.1 + 0.0025725 + 0.0014 - 0.00301 = 0.1009625;
	 * -0.2 - 0.005145 - 0.00455 + 0.00172 = -0.207975 */
	assert_true(fabs(xu_expect - 0.1009625) < 1e-15);
	assert_true(fabs(yu_expect + 0.207975) < 1e-15);
	double xu[2];
	lc_camera_undistort(&k, 320 + 100, 240 - 200, xu);
	assert_true(fabs(xu[0] - 0.1009625) < 1e-15);
	assert_true(fabs(xu[1] + 0.207975) < 1e-15);
	/* skew: K[0][1] = skew * fu, so u = fu x + skew fu y + u0 */
	k.k1 = k.k2 = k.p1 = k.p2 = 0;
	k.skew = 0.01;
	lc_camera_undistort(&k, 320 + 100 - 2, 240 - 200, xu);
	assert_true(fabs(xu[0] - 0.1) < 1e-15 && fabs(xu[1] + 0.2) < 1e-15);
}

/* The distortion model has to stay invertible (det of d x_u / d x_d > 0)
 * over every image the project ships a cell for. */
static void test_distortion_monotonic_paper_real(void **state)
{
	lc_cell cell;
	assert_int_equal(lc_synth_cell("paper-real", &cell), 0);
	const lc_camera *k = &cell.camera;
	double min_det = INFINITY;
	for (int i = 0; i <= 64; i++)
		for (int j = 0; j <= 64; j++) {
			double u = (k->width - 1) * i / 64.0, v = (k->height - 1) * j / 64.0, a[2], b[2], c[2];
			double h = 1e-3;
			lc_camera_undistort(k, u, v, a);
			lc_camera_undistort(k, u + h, v, b);
			lc_camera_undistort(k, u, v + h, c);
			double det = ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])) /
				     (h * h) * k->fu * k->fv;
			if (det < min_det)
				min_det = det;
		}
	print_message("    paper-real: min Jacobian det of the undistortion over the image %.3f\n",
		      min_det);
	assert_true(min_det > 0.5);
}

/* ---------------------------------------------------------- projection --- */

typedef struct proj_case {
	const char *desc;
	double zyx[3], t[3];
	lc_camera cam;
	double pB[3];
	int rc;
	double uv[2];
} proj_case;

static void test_projection_hand_computed(void **state)
{
	/* xd for the distorted case: xu = 0.1 * (1 + 0.5 * 0.01) = 0.1005 on the x axis */
	static const proj_case cases[] = {
		{ "identity pose, on axis", { 0, 0, 0 }, { 0, 0, 0 },
		  CAM(640, 480, 1000, 1000, 0, 320, 240, 0, 0, 0, 0), { 0, 0, 500 }, 0, { 320, 240 } },
		{ "identity pose, off axis, fu != fv", { 0, 0, 0 }, { 0, 0, 0 },
		  CAM(640, 480, 1000, 900, 0, 320, 240, 0, 0, 0, 0), { 100, 50, 1000 }, 0, { 420, 285 } },
		{ "skew", { 0, 0, 0 }, { 0, 0, 0 },
		  CAM(640, 480, 1000, 1000, 0.02, 320, 240, 0, 0, 0, 0), { 100, 50, 1000 }, 0, { 421, 290 } },
		{ "camera 1 m up looking down", { 0, 0, 180 }, { 0, 0, 1000 },
		  CAM(640, 480, 1000, 1000, 0, 320, 240, 0, 0, 0, 0), { 100, 50, 0 }, 0, { 420, 190 } },
		{ "camera translated and turned 90 deg about z", { 90, 0, 0 }, { 10, 20, 30 },
		  CAM(640, 480, 1000, 1000, 0, 320, 240, 0, 0, 0, 0), { 10 - 50, 20 + 100, 1030 }, 0,
		  { 420, 290 } },
		{ "radial distortion on the x axis", { 0, 0, 0 }, { 0, 0, 0 },
		  CAM(640, 480, 1000, 1000, 0, 320, 240, 0.5, 0, 0, 0), { 100.5, 0, 1000 }, 0, { 420, 240 } },
		{ "behind the camera", { 0, 0, 0 }, { 0, 0, 0 },
		  CAM(640, 480, 1000, 1000, 0, 320, 240, 0, 0, 0, 0), { 0, 0, -100 }, -1, { 0, 0 } },
		{ "in the camera's plane", { 0, 0, 0 }, { 0, 0, 0 },
		  CAM(640, 480, 1000, 1000, 0, 320, 240, 0, 0, 0, 0), { 100, 0, 0 }, -1, { 0, 0 } },
		/* x_u = x_d (1 + k1 r^2) with k1 < 0 folds at r^2 = -1/(3 k1) */
		{ "beyond the radial fold", { 0, 0, 0 }, { 0, 0, 0 },
		  CAM(640, 480, 1000, 1000, 0, 320, 240, -0.5, 0, 0, 0), { 600, 0, 1000 }, -1, { 0, 0 } },
	};
	for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
		const proj_case *c = &cases[i];
		lc_cell cell;
		memset(&cell, 0, sizeof cell);
		cell.camera = c->cam;
		lc_rot_from_zyx_deg(c->zyx, cell.camera_in_base.R);
		memcpy(cell.camera_in_base.t, c->t, sizeof c->t);
		double uv[2] = { -1, -1 };
		int rc = lc_project_base_point(&cell, c->pB, uv);
		if (rc != c->rc)
			fail_msg("%s: rc %d, expected %d", c->desc, rc, c->rc);
		if (rc == 0 && hypot(uv[0] - c->uv[0], uv[1] - c->uv[1]) > 1e-9)
			fail_msg("%s: (%.12g, %.12g), expected (%g, %g)", c->desc, uv[0], uv[1],
				 c->uv[0], c->uv[1]);
	}
}

/* ------------------------------------------------------- planes, stripes --- */

static void test_plane_from_a(void **state)
{
	double n[3], d;
	assert_int_equal(lc_plane_from_a((double[3]){ 0, 0, -3 }, n, &d), 0);
	assert_true(fabs(d - 3) < 1e-15 && n[2] == -1 && n[0] == 0);
	assert_int_equal(lc_plane_from_a((double[3]){ 0, 0, 0 }, n, &d), -1);
}

static void test_laser_plane_hand_computed(void **state)
{
	lc_cell cell;
	memset(&cell, 0, sizeof cell);
	cell.laser_a[2] = 40; /* z_E = 40 in the hand */
	const double I[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };
	double n[3], d, R[9];
	lc_laser_plane_base(&cell, I, (double[3]){ 0, 0, 0 }, n, &d);
	assert_true(n[2] == 1 && fabs(d - 40) < 1e-15);
	lc_laser_plane_base(&cell, I, (double[3]){ 5, 6, 10 }, n, &d);
	assert_true(fabs(d - 50) < 1e-15);
	/* hand turned upside down (Rx 180) at z = 100: the plane is z_B = 60 */
	lc_rot_from_zyx_deg((double[3]){ 0, 0, 180 }, R);
	lc_laser_plane_base(&cell, R, (double[3]){ 0, 0, 100 }, n, &d);
	assert_true(fabs(n[2] + 1) < 1e-15 && fabs(d + 60) < 1e-12);
}

/* The stripe line must lie on the laser plane and on the working plane, have
 * a unit direction and its point must be the one closest to the origin. */
static void test_stripe_on_both_planes(void **state)
{
	lc_rng r;
	lc_rng_seed(&r, test_seed ^ 0x5157);
	lc_cell cell;
	assert_int_equal(lc_synth_cell("paper-sim", &cell), 0);
	int checked = 0;
	for (int it = 0; it < 500; it++) {
		double zyx[3] = { 360 * lc_rng_uniform(&r), -80 + 160 * lc_rng_uniform(&r),
				  360 * lc_rng_uniform(&r) };
		double R[9], t[3], point[3], dir[3];
		lc_rot_from_zyx_deg(zyx, R);
		for (int i = 0; i < 3; i++)
			t[i] = -500 + 1000 * lc_rng_uniform(&r);
		int p = it % cell.n_planes;
		if (lc_stripe_line_base(&cell, p, R, t, point, dir) < 0)
			continue;
		double nL[3], dL, nP[3], dP;
		lc_laser_plane_base(&cell, R, t, nL, &dL);
		lc_plane_from_a(cell.plane_a[p], nP, &dP);
		assert_true(fabs(sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]) - 1) < 1e-14);
		assert_true(fabs(point[0] * dir[0] + point[1] * dir[1] + point[2] * dir[2]) < 1e-9);
		for (int k = -2; k <= 2; k++) {
			double x[3];
			for (int i = 0; i < 3; i++)
				x[i] = point[i] + 300.0 * k * dir[i];
			double eL = nL[0] * x[0] + nL[1] * x[1] + nL[2] * x[2] - dL;
			const double *a = cell.plane_a[p];
			/* eq. (5): a . (x - a) = 0, scaled to mm */
			double eP = (a[0] * (x[0] - a[0]) + a[1] * (x[1] - a[1]) + a[2] * (x[2] - a[2])) / dP;
			double tol = 1e-12 * (1000 + fabs(point[0]) + fabs(point[1]) + fabs(point[2]));
			if (fabs(eL) > tol || fabs(eP) > tol)
				fail_msg("seed %llu it %d: off the planes by %g / %g mm",
					 (unsigned long long)test_seed, it, eL, eP);
		}
		checked++;
	}
	assert_true(checked > 400);
	/* a laser plane parallel to the working plane has no stripe */
	double nP[3], dP, R[9];
	lc_plane_from_a(cell.plane_a[0], nP, &dP);
	/* rotate the laser normal (hand frame) onto the plane normal */
	double nE[3], sE, ax[3], pt[3], dr[3];
	lc_plane_from_a(cell.laser_a, nE, &sE);
	ax[0] = nE[1] * nP[2] - nE[2] * nP[1];
	ax[1] = nE[2] * nP[0] - nE[0] * nP[2];
	ax[2] = nE[0] * nP[1] - nE[1] * nP[0];
	double ang = acos(nE[0] * nP[0] + nE[1] * nP[1] + nE[2] * nP[2]) * 180 / M_PI;
	lc_rot_axis_angle_deg(ax, ang, R);
	assert_int_equal(lc_stripe_line_base(&cell, 0, R, (double[3]){ 0, 0, 0 }, pt, dr), -1);
}

int main(void)
{
	test_seed = seed_from_env(clock_seed());
	printf("test_model: seed %llu (set LC_SEED to replay)\n", (unsigned long long)test_seed);
	const struct CMUnitTest tests[] = {
		CASE("zyx round trip: identity", test_zyx_case, (void *)&zyx_identity),
		CASE("zyx round trip: paper-sim camera", test_zyx_case, (void *)&zyx_paper_sim),
		CASE("zyx round trip: paper-real camera", test_zyx_case, (void *)&zyx_paper_real),
		CASE("zyx round trip: 0.1 deg from the pole", test_zyx_case, (void *)&zyx_near_pole),
		CASE("zyx round trip: pole +90", test_zyx_case, (void *)&zyx_pole_up),
		CASE("zyx round trip: pole -90", test_zyx_case, (void *)&zyx_pole_down),
		CASE("zyx round trip: near +-180 wrap", test_zyx_case, (void *)&zyx_wrap),
		CASE("zyx round trip: 2000 random angles", test_zyx_random, NULL),
		CASE("rotations: hand-computed matrices and helpers", test_rot_hand_computed, NULL),
		CASE("rotations: axis-angle", test_axis_angle, NULL),
		CASE("distortion round trip: none", test_distort_round_trip, (void *)&dist_none),
		CASE("distortion round trip: mild barrel", test_distort_round_trip, (void *)&dist_mild),
		CASE("distortion round trip: strong, 640x480, paper K", test_distort_round_trip,
		     (void *)&dist_strong_640),
		CASE("distortion round trip: strong, 1280x1024", test_distort_round_trip,
		     (void *)&dist_strong_1280),
		CASE("distortion round trip: strong, short lens", test_distort_round_trip,
		     (void *)&dist_strong_wide),
		CASE("undistortion: eq. (1) by hand, skew", test_undistort_hand_computed, NULL),
		CASE("distortion: paper-real invertible over the image", test_distortion_monotonic_paper_real, NULL),
		CASE("projection: hand-computed cases", test_projection_hand_computed, NULL),
		CASE("planes: a -> n, d", test_plane_from_a, NULL),
		CASE("laser plane in base: hand-computed", test_laser_plane_hand_computed, NULL),
		CASE("stripe line lies on both planes", test_stripe_on_both_planes, NULL),
	};
	return cmocka_run_group_tests_name("model", tests, NULL, NULL);
}
