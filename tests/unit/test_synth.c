/* Unit tests of the synthetic generator (src/sim/synth.c): the rng, the known
 * cells, the motion plan and the stripe observations. Random cases print
 * their seed; LC_SEED=N replays one. */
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

#include <unistd.h>

#include "lasercal/dataset.h"
#include "lasercal/model.h"
#include "lasercal/synth.h"

#include "test_util.h"
#define DEG (M_PI / 180.0)

static uint64_t test_seed;

static double dot3(const double a[3], const double b[3])
{
	return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static void cross3(const double a[3], const double b[3], double c[3])
{
	c[0] = a[1] * b[2] - a[2] * b[1];
	c[1] = a[2] * b[0] - a[0] * b[2];
	c[2] = a[0] * b[1] - a[1] * b[0];
}

static double norm3(const double a[3])
{
	return sqrt(dot3(a, a));
}

/* Distance (px, in the undistorted image) of pixel uv from the projected
 * stripe of hand pose (R, t): the undistorted ray must lie in the plane
 * through the camera centre and the 3D stripe line. Independent of the
 * generator's own visible-segment code. */
static double px_off_stripe(const lc_cell *c, int plane, const double R[9], const double t[3],
			    const double uv[2])
{
	double P0[3], D[3], A[3], B[3], m[3], xu[2];
	if (lc_stripe_line_base(c, plane, R, t, P0, D) < 0)
		return INFINITY;
	const lc_rigid *T = &c->camera_in_base;
	double d[3] = { P0[0] - T->t[0], P0[1] - T->t[1], P0[2] - T->t[2] };
	lc_mat3_apply_t(T->R, d, A);
	lc_mat3_apply_t(T->R, D, B);
	cross3(A, B, m);
	lc_camera_undistort(&c->camera, uv[0], uv[1], xu);
	return fabs(m[0] * xu[0] + m[1] * xu[1] + m[2]) / hypot(m[0], m[1]) * c->camera.fu;
}

/* Where the optical axis meets plane p, mm in front of the camera (< 0: behind). */
static double axis_depth(const lc_cell *c, int p)
{
	double n[3], d;
	lc_plane_from_a(c->plane_a[p], n, &d);
	const double *R = c->camera_in_base.R, *t = c->camera_in_base.t;
	double ax[3] = { R[2], R[5], R[8] };
	return (d - dot3(n, t)) / dot3(n, ax);
}

/* ---------------------------------------------------------------- rng --- */

static void test_rng_reference(void **state)
{
	/* first outputs >> 11, from an independent (Python) xoshiro256** +
	 * splitmix64; lc_rng_uniform is exactly that times 2^-53 */
	static const struct {
		uint64_t seed;
		double v[3];
	} cases[] = {
		{ 0, { 5415695640260286.0, 6735350249106120.0, 927921571702396.0 } },
		{ 42, { 755370490430936.0, 3413550631330343.0, 6125286505004179.0 } },
	};
	for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
		lc_rng r;
		lc_rng_seed(&r, cases[i].seed);
		for (int j = 0; j < 3; j++) {
			double u = lc_rng_uniform(&r) * 0x1.0p53;
			if (u != cases[i].v[j])
				fail_msg("seed %llu output %d: %.0f, expected %.0f",
					 (unsigned long long)cases[i].seed, j, u, cases[i].v[j]);
		}
	}
}

static void test_rng_statistics(void **state)
{
	lc_rng a, b;
	lc_rng_seed(&a, test_seed);
	lc_rng_seed(&b, test_seed);
	const int n = 400000;
	double sum = 0, sum2 = 0, sum4 = 0, umin = 1, umax = 0;
	for (int i = 0; i < n; i++) {
		double g = lc_rng_gauss(&a);
		if (g != lc_rng_gauss(&b))
			fail_msg("seed %llu: two generators with one seed diverged at %d",
				 (unsigned long long)test_seed, i);
		sum += g;
		sum2 += g * g;
		sum4 += g * g * g * g;
		double u = lc_rng_uniform(&a);
		(void)lc_rng_uniform(&b);
		if (u < umin)
			umin = u;
		if (u > umax)
			umax = u;
		assert_true(u >= 0 && u < 1);
	}
	double mean = sum / n, var = sum2 / n - mean * mean, kurt = sum4 / n;
	print_message("    seed %llu: mean %.4f var %.4f E[g^4] %.3f, uniform in [%.2g, 1 - %.2g]\n",
		      (unsigned long long)test_seed, mean, var, kurt, umin, 1 - umax);
	/* 400000 samples: sd of the mean 0.0016, of the variance 0.0022 */
	assert_true(fabs(mean) < 0.01);
	assert_true(fabs(var - 1) < 0.015);
	assert_true(fabs(kurt - 3) < 0.1);
	/* another seed gives another stream */
	lc_rng c;
	lc_rng_seed(&c, test_seed + 1);
	lc_rng_seed(&a, test_seed);
	int same = 0;
	for (int i = 0; i < 100; i++)
		same += lc_rng_uniform(&a) == lc_rng_uniform(&c);
	assert_true(same < 3);
}

/* -------------------------------------------------------------- cells --- */

static void test_cell_names(void **state)
{
	lc_cell c;
	int n = 0;
	for (; lc_synth_cell_names[n]; n++)
		assert_int_equal(lc_synth_cell(lc_synth_cell_names[n], &c), 0);
	assert_int_equal(n, 2);
	assert_int_equal(lc_synth_cell("paper-simulation", &c), LC_EINVAL);
	assert_int_equal(lc_synth_cell("", &c), LC_EINVAL);
	assert_int_equal(lc_synth_cell(NULL, &c), LC_EINVAL);
}

static void test_cell_paper_sim(void **state)
{
	lc_cell c;
	assert_int_equal(lc_synth_cell("paper-sim", &c), 0);
	assert_int_equal(c.camera.width, 640);
	assert_int_equal(c.camera.height, 480);
	assert_true(c.camera.fu == 1000 && c.camera.fv == 1000 && c.camera.skew == 0);
	assert_true(c.camera.u0 == 320 && c.camera.v0 == 240);
	assert_true(c.camera.k1 == 0 && c.camera.k2 == 0 && c.camera.p1 == 0 && c.camera.p2 == 0);
	double zyx[3];
	lc_rot_to_zyx_deg(c.camera_in_base.R, zyx);
	assert_true(fabs(zyx[0] + 90) < 1e-9 && fabs(zyx[1] + 10) < 1e-9 && fabs(zyx[2] + 170) < 1e-9);
	assert_true(c.camera_in_base.t[0] == 510 && c.camera_in_base.t[1] == 151 &&
		    c.camera_in_base.t[2] == 430);
	assert_true(c.laser_a[0] == 8.73 && c.laser_a[1] == 17.48 && c.laser_a[2] == 43.65);
	assert_int_equal(c.n_planes, 3);
	assert_true(c.plane_a[1][0] == 152.41 && c.plane_a[2][2] == 29.80);
	/* the brief: the axis meets the planes ~420, 250 and 360 mm out */
	const double expect[3] = { 420, 250, 360 };
	for (int p = 0; p < 3; p++) {
		double z = axis_depth(&c, p);
		print_message("    paper-sim plane %d: %.1f mm in front of the camera\n", p, z);
		assert_true(fabs(z - expect[p]) < 15);
	}
}

static void test_cell_paper_real(void **state)
{
	lc_cell c;
	assert_int_equal(lc_synth_cell("paper-real", &c), 0);
	assert_int_equal(c.camera.width, 1280);
	assert_int_equal(c.camera.height, 1024);
	assert_true(c.camera.u0 == 548 && c.camera.v0 == 470);
	assert_true(c.camera.k1 == 0.5104 && c.camera.p2 == -0.0431 && c.camera.skew == -0.0287);
	double zyx[3];
	lc_rot_to_zyx_deg(c.camera_in_base.R, zyx);
	assert_true(fabs(zyx[0] - 152.73) < 1e-9 && fabs(zyx[1] + 21.41) < 1e-9 &&
		    fabs(zyx[2] + 152.88) < 1e-9);
	/* every plane in front of the camera, seen at a usable incidence */
	for (int p = 0; p < c.n_planes; p++) {
		double n[3], d;
		lc_plane_from_a(c.plane_a[p], n, &d);
		const double *R = c.camera_in_base.R;
		double ax[3] = { R[2], R[5], R[8] };
		double inc = acos(fabs(dot3(n, ax))) / DEG;
		double z = axis_depth(&c, p);
		print_message("    paper-real plane %d: %.1f mm in front, incidence %.1f deg\n", p, z, inc);
		assert_true(z > 100 && z < 1000);
		assert_true(inc < 60);
	}
	/* plane poses 10-17 deg apart, as in the paper's experiment */
	for (int i = 0; i < c.n_planes; i++)
		for (int j = i + 1; j < c.n_planes; j++) {
			double ni[3], nj[3], d;
			lc_plane_from_a(c.plane_a[i], ni, &d);
			lc_plane_from_a(c.plane_a[j], nj, &d);
			double ang = acos(dot3(ni, nj)) / DEG;
			print_message("    paper-real planes %d-%d: %.2f deg apart\n", i, j, ang);
			assert_true(ang > 9.5 && ang < 18);
		}
	/* the distortion is invertible across the whole image: a pixel grid
	 * comes back through undistort -> distort */
	for (int i = 0; i <= 32; i++)
		for (int j = 0; j <= 32; j++) {
			double u = 1279.0 * i / 32, v = 1023.0 * j / 32, xu[2], uv[2];
			lc_camera_undistort(&c.camera, u, v, xu);
			assert_int_equal(lc_camera_distort(&c.camera, xu, uv), 0);
			assert_true(hypot(uv[0] - u, uv[1] - v) < 1e-9);
		}
}

/* --------------------------------------------------------------- plan --- */

typedef struct plan_case {
	const char *cell;
	lc_synth_plan_options opt;
	int rc; /* expected */
} plan_case;

#define OPT(m, n, k, mm) { .groups = m, .directions = n, .steps = k, .step_mm = mm, .points_per_stripe = 60 }

static const plan_case plan_sim_default = { "paper-sim", OPT(3, 3, 3, 20), 0 };
static const plan_case plan_real_default = { "paper-real", OPT(3, 3, 3, 20), 0 };
static const plan_case plan_sim_m4 = { "paper-sim", OPT(4, 2, 2, 15), 0 };
static const plan_case plan_sim_m2_k5 = { "paper-sim", OPT(2, 3, 5, 10), 0 };
static const plan_case plan_sim_m7_k2 = { "paper-sim", OPT(7, 3, 2, 12), 0 };
static const plan_case plan_real_m3_k4 = { "paper-real", OPT(3, 3, 4, 12), 0 };
static const plan_case plan_sim_long = { "paper-sim", OPT(3, 3, 10, 40), LC_EDEGENERATE };
static const plan_case plan_no_groups = { "paper-sim", OPT(0, 3, 3, 20), LC_EINVAL };
static const plan_case plan_four_dirs = { "paper-sim", OPT(3, 4, 3, 20), LC_EINVAL };
static const plan_case plan_no_steps = { "paper-sim", OPT(3, 3, 0, 20), LC_EINVAL };
static const plan_case plan_neg_step = { "paper-sim", OPT(3, 3, 3, -5), LC_EINVAL };

/* The laser plane normal of a hand rotation, in the base frame. */
static void laser_normal(const lc_cell *c, const double R[9], double n[3])
{
	double nE[3], s;
	lc_plane_from_a(c->laser_a, nE, &s);
	lc_mat3_apply(R, nE, n);
}

static void test_plan(void **state)
{
	const plan_case *pc = *state;
	lc_cell c;
	assert_int_equal(lc_synth_cell(pc->cell, &c), 0);
	lc_synth_sample *s = NULL;
	size_t n = 0;
	lc_diag diag = { "" };
	int rc = lc_synth_plan(&c, &pc->opt, &s, &n, &diag);
	if (rc != pc->rc)
		fail_msg("rc %d (%s), expected %d", rc, diag.msg, pc->rc);
	if (rc < 0) {
		print_message("    refused as expected: %s\n", diag.msg);
		assert_true(diag.msg[0] != 0);
		assert_null(s);
		assert_int_equal(n, 0);
		return;
	}
	const lc_synth_plan_options *o = &pc->opt;
	int per_group = 1 + o->directions * o->steps;
	assert_int_equal(n, (size_t)c.n_planes * o->groups * per_group);
	double diagonal = hypot(c.camera.width, c.camera.height);
	double chord_min = INFINITY, chord_max = 0, cross_min = 180, tilt_min = 90, tilt_max = 0;
	double height_min = INFINITY, height_max = 0, centre_off = 0, lin_min = INFINITY, det_min = INFINITY;

	for (size_t g0 = 0; g0 < n; g0 += per_group) {
		const lc_synth_sample *st = &s[g0];
		int p = st->plane, m = (int)(g0 / per_group) % o->groups;
		/* order and numbering: start pose first, group = p * M + m */
		assert_int_equal(st->direction, -1);
		assert_int_equal(st->step, 0);
		assert_int_equal(st->group, p * o->groups + m);
		assert_int_equal(p, (int)(g0 / per_group) / o->groups);
		assert_true(lc_rot_orthonormality_error(st->hand_R) < 1e-12);
		double nP[3], dP, nL[3];
		lc_plane_from_a(c.plane_a[p], nP, &dP);
		laser_normal(&c, st->hand_R, nL);
		/* laser plane near-perpendicular to the working plane, tilted 10-25 deg */
		double tilt = asin(fabs(dot3(nL, nP))) / DEG;
		tilt_min = fmin(tilt_min, tilt);
		tilt_max = fmax(tilt_max, tilt);
		/* flange on the camera side, 100-200 mm from the plane */
		double side_cam = dot3(nP, c.camera_in_base.t) - dP, h = dot3(nP, st->hand_t) - dP;
		assert_true(side_cam * h > 0);
		height_min = fmin(height_min, fabs(h));
		height_max = fmax(height_max, fabs(h));
		/* the start stripe runs through the view centre */
		double pp[2] = { c.camera.u0, c.camera.v0 };
		centre_off = fmax(centre_off, px_off_stripe(&c, p, st->hand_R, st->hand_t, pp));

		double dirs[3][3];
		for (int i = 1; i < per_group; i++) {
			const lc_synth_sample *x = &s[g0 + i];
			int j = (i - 1) / o->steps, k = (i - 1) % o->steps + 1;
			assert_int_equal(x->plane, p);
			assert_int_equal(x->group, st->group);
			assert_int_equal(x->direction, j);
			assert_int_equal(x->step, k);
			/* one group, one rotation: bit for bit */
			assert_memory_equal(x->hand_R, st->hand_R, sizeof x->hand_R);
			/* position = start + k * step_mm * direction, |direction| = 1 */
			double d[3];
			for (int a = 0; a < 3; a++)
				d[a] = (x->hand_t[a] - st->hand_t[a]) / (k * o->step_mm);
			assert_true(fabs(norm3(d) - 1) < 1e-9);
			if (k == 1)
				memcpy(dirs[j], d, sizeof d);
			else
				for (int a = 0; a < 3; a++)
					assert_true(fabs(d[a] - dirs[j][a]) < 1e-9);
			/* no direction parallel to the laser plane: every step moves the stripe */
			lin_min = fmin(lin_min, fabs(dot3(d, nL)));
		}
		if (o->directions == 3) {
			double cr[3];
			cross3(dirs[1], dirs[2], cr);
			det_min = fmin(det_min, fabs(dot3(dirs[0], cr)));
		}
		/* the groups' stripes on this plane cross at 180/M */
		for (size_t g1 = g0 + per_group; g1 < n && s[g1].plane == p; g1 += per_group) {
			double n1[3], u0[3], u1[3];
			laser_normal(&c, s[g1].hand_R, n1);
			cross3(nL, nP, u0);
			cross3(n1, nP, u1);
			double ang = acos(fabs(dot3(u0, u1)) / (norm3(u0) * norm3(u1))) / DEG;
			cross_min = fmin(cross_min, ang);
		}
	}
	/* every stripe crosses a good part of the image */
	for (size_t i = 0; i < n; i++) {
		double P0[3], D[3], sr[2], chord;
		assert_int_equal(lc_synth_visible_segment(&c, s[i].plane, s[i].hand_R, s[i].hand_t,
							  LC_SYNTH_MARGIN_PX, P0, D, sr, &chord), 0);
		chord_min = fmin(chord_min, chord);
		chord_max = fmax(chord_max, chord);
		assert_null(s[i].uv);
		assert_int_equal(s[i].n_points, 0);
	}
	print_message("    %zu poses; visible stripe %.0f-%.0f px (%.0f-%.0f %% of the diagonal); "
		      "stripes cross at >= %.1f deg; laser tilt %.1f-%.1f deg; flange %.0f-%.0f mm "
		      "from the plane; start stripe %.2g px from the centre; |n_L . k| >= %.2f; "
		      "det(k) %.2f\n",
		      n, chord_min, chord_max, 100 * chord_min / diagonal, 100 * chord_max / diagonal,
		      cross_min, tilt_min, tilt_max, height_min, height_max, centre_off, lin_min,
		      o->directions == 3 ? det_min : NAN);
	assert_true(chord_min >= 0.4 * diagonal);
	if (o->groups > 1)
		assert_true(cross_min > 180.0 / o->groups - 0.5);
	assert_true(tilt_min >= 10 && tilt_max <= 25);
	assert_true(height_min >= 100 && height_max <= 200);
	assert_true(centre_off < 1e-6);
	assert_true(lin_min > 0.3);
	if (o->directions == 3)
		assert_true(det_min > 0.3);
	lc_synth_free(s, n);
}

static void test_plan_plane_out_of_view(void **state)
{
	lc_cell c;
	assert_int_equal(lc_synth_cell("paper-sim", &c), 0);
	/* plane 1 moved behind the camera, perpendicular to its axis */
	const double *R = c.camera_in_base.R, *t = c.camera_in_base.t;
	double ax[3] = { R[2], R[5], R[8] }, Q[3];
	for (int i = 0; i < 3; i++)
		Q[i] = t[i] - 300 * ax[i];
	double k = dot3(ax, Q);
	for (int i = 0; i < 3; i++)
		c.plane_a[1][i] = k * ax[i];
	lc_synth_sample *s = NULL;
	size_t n = 7;
	lc_diag diag = { "" };
	assert_int_equal(lc_synth_plan(&c, NULL, &s, &n, &diag), LC_EDEGENERATE);
	print_message("    %s\n", diag.msg);
	assert_non_null(strstr(diag.msg, "plane 1"));
	assert_null(s);
	assert_int_equal(n, 0);
	/* and a stripe well outside the view has no visible segment */
	double P0[3], D[3], sr[2], chord, Rh[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };
	double th[3] = { 5000, 5000, 0 };
	assert_int_equal(lc_synth_visible_segment(&c, 0, Rh, th, 3, P0, D, sr, &chord), LC_EDEGENERATE);
}

/* ------------------------------------------------------------ observe --- */

static void plan_default(const char *cell, lc_cell *c, lc_synth_sample **s, size_t *n)
{
	lc_diag diag = { "" };
	assert_int_equal(lc_synth_cell(cell, c), 0);
	int rc = lc_synth_plan(c, NULL, s, n, &diag);
	if (rc)
		fail_msg("plan %s: %s", cell, diag.msg);
}

/* Zero noise: true pose = commanded, every point exactly on the projected
 * stripe, inside the margin, the ends on the margin, spacing even. */
static void test_observe_exact(void **state)
{
	const char *cell = *state;
	lc_cell c;
	lc_synth_sample *s;
	size_t n;
	plan_default(cell, &c, &s, &n);
	lc_synth_noise zero = { 0, 0, 0 };
	lc_diag diag = { "" };
	const int L = 60;
	assert_int_equal(lc_synth_observe(&c, s, n, L, &zero, test_seed, &diag), 0);
	double W = c.camera.width - 1, H = c.camera.height - 1, m = LC_SYNTH_MARGIN_PX;
	double worst = 0, spread = 0, len_min = INFINITY, len_max = 0;
	for (size_t i = 0; i < n; i++) {
		const lc_synth_sample *x = &s[i];
		assert_memory_equal(x->true_R, x->hand_R, sizeof x->hand_R);
		assert_memory_equal(x->true_t, x->hand_t, sizeof x->hand_t);
		assert_int_equal(x->n_points, L);
		double dmin = INFINITY, dmax = 0, len = 0;
		for (int j = 0; j < L; j++) {
			const double *uv = &x->uv[2 * j];
			double e = px_off_stripe(&c, x->plane, x->true_R, x->true_t, uv);
			worst = fmax(worst, e);
			if (!(uv[0] >= m - 1e-9 && uv[0] <= W - m + 1e-9 && uv[1] >= m - 1e-9 &&
			      uv[1] <= H - m + 1e-9))
				fail_msg("sample %zu point %d (%.3f, %.3f) outside the margin", i, j,
					 uv[0], uv[1]);
			if (j > 0) {
				double dd = hypot(uv[0] - uv[-2], uv[1] - uv[-1]);
				dmin = fmin(dmin, dd);
				dmax = fmax(dmax, dd);
				len += dd;
			}
		}
		spread = fmax(spread, dmax / dmin);
		len_min = fmin(len_min, len);
		len_max = fmax(len_max, len);
		/* the visible segment is used to its ends */
		for (int end = 0; end < 2; end++) {
			const double *uv = &x->uv[end ? 2 * (L - 1) : 0];
			double b = fmin(fmin(uv[0] - m, W - m - uv[0]), fmin(uv[1] - m, H - m - uv[1]));
			if (fabs(b) > 1e-6)
				fail_msg("sample %zu: stripe end %d is %.3g px inside the margin", i, end, b);
		}
	}
	print_message("    %s: %zu stripes of %d points, %.0f-%.0f px long; worst distance from the "
		      "projected stripe %.3g px; spacing max/min %.4f\n",
		      cell, n, L, len_min, len_max, worst, spread);
	assert_true(worst < 1e-9);
	assert_true(spread < 1.02);
	lc_synth_free(s, n);
}

/* Same seed, same data (bit for bit); another seed, other data. */
static void test_observe_deterministic(void **state)
{
	lc_cell c;
	lc_synth_sample *a, *b;
	size_t na, nb;
	plan_default("paper-real", &c, &a, &na);
	plan_default("paper-real", &c, &b, &nb);
	lc_synth_noise noise = { 1, 1, 0.05 };
	lc_diag diag = { "" };
	assert_int_equal(lc_synth_observe(&c, a, na, 40, &noise, test_seed, &diag), 0);
	assert_int_equal(lc_synth_observe(&c, b, nb, 40, &noise, test_seed, &diag), 0);
	for (size_t i = 0; i < na; i++) {
		assert_memory_equal(a[i].true_R, b[i].true_R, sizeof a[i].true_R);
		assert_memory_equal(a[i].true_t, b[i].true_t, sizeof a[i].true_t);
		assert_int_equal(a[i].n_points, b[i].n_points);
		assert_memory_equal(a[i].uv, b[i].uv, sizeof *a[i].uv * 2 * a[i].n_points);
	}
	/* observing again replaces the points (no leak, same count) */
	assert_int_equal(lc_synth_observe(&c, b, nb, 40, &noise, test_seed + 1, &diag), 0);
	int same = 0;
	for (size_t i = 0; i < na; i++)
		same += memcmp(a[i].uv, b[i].uv, sizeof *a[i].uv * 2 * a[i].n_points) == 0;
	assert_int_equal(same, 0);
	lc_synth_free(a, na);
	lc_synth_free(b, nb);
}

/* The noise has the requested size: image noise per axis, hand position per
 * axis, hand rotation from three N(0, sigma) angles (angle^2 ~ 3 sigma^2). */
static void test_observe_noise_levels(void **state)
{
	lc_cell c;
	lc_synth_sample *a, *b;
	size_t na, nb;
	plan_default("paper-sim", &c, &a, &na);
	plan_default("paper-sim", &c, &b, &nb);
	lc_diag diag = { "" };
	lc_synth_noise clean = { 0, 0, 0 }, img = { 0.7, 0, 0 }, hand = { 0, 1.0, 0.05 };
	assert_int_equal(lc_synth_observe(&c, a, na, 60, &clean, test_seed, &diag), 0);
	assert_int_equal(lc_synth_observe(&c, b, nb, 60, &img, test_seed, &diag), 0);
	/* with the same seed and no pose error the difference is the image noise */
	double s2 = 0, s1 = 0;
	size_t k = 0;
	for (size_t i = 0; i < na; i++)
		for (size_t j = 0; j < 2 * a[i].n_points; j++) {
			double d = b[i].uv[j] - a[i].uv[j];
			s1 += d;
			s2 += d * d;
			k++;
		}
	double sd = sqrt(s2 / k - (s1 / k) * (s1 / k));
	print_message("    image noise: sd %.4f px over %zu values (asked 0.7)\n", sd, k);
	assert_true(fabs(sd - 0.7) < 0.03);

	assert_int_equal(lc_synth_observe(&c, b, nb, 60, &hand, test_seed, &diag), 0);
	double t2 = 0, a2 = 0, off = 0;
	for (size_t i = 0; i < nb; i++) {
		for (int j = 0; j < 3; j++)
			t2 += pow(b[i].true_t[j] - b[i].hand_t[j], 2);
		double dR[9], Rt[9];
		for (int r = 0; r < 3; r++)
			for (int q = 0; q < 3; q++)
				Rt[3 * r + q] = b[i].hand_R[3 * q + r];
		lc_mat3_mul(Rt, b[i].true_R, dR);
		double ang = acos(fmin(1, (dR[0] + dR[4] + dR[8] - 1) / 2)) / DEG;
		a2 += ang * ang;
		assert_true(lc_rot_orthonormality_error(b[i].true_R) < 1e-12);
		/* recorded poses stay commanded: identical to the clean plan's */
		assert_memory_equal(b[i].hand_R, a[i].hand_R, sizeof b[i].hand_R);
		assert_memory_equal(b[i].hand_t, a[i].hand_t, sizeof b[i].hand_t);
		for (size_t j = 0; j < b[i].n_points; j++)
			off = fmax(off, px_off_stripe(&c, b[i].plane, b[i].true_R, b[i].true_t,
						      &b[i].uv[2 * j]));
	}
	double sd_t = sqrt(t2 / (3 * nb)), sd_a = sqrt(a2 / (3 * nb));
	print_message("    hand noise over %zu poses: position sd %.3f mm (asked 1), rotation "
		      "sd %.4f deg per axis (asked 0.05); points on the true stripe to %.2g px\n",
		      nb, sd_t, sd_a, off);
	/* 270 and 90*3 values: a 25 % band is > 4 sd wide */
	assert_true(fabs(sd_t - 1) < 0.25);
	assert_true(fabs(sd_a - 0.05) < 0.0125);
	assert_true(off < 1e-9);
	lc_synth_free(a, na);
	lc_synth_free(b, nb);
}

static void test_observe_bad_args(void **state)
{
	lc_cell c;
	lc_synth_sample *s;
	size_t n;
	plan_default("paper-sim", &c, &s, &n);
	lc_diag diag = { "" };
	lc_synth_noise neg = { -1, 0, 0 };
	assert_int_equal(lc_synth_observe(&c, s, n, 0, NULL, 1, &diag), LC_EINVAL);
	assert_int_equal(lc_synth_observe(&c, s, n, 10, &neg, 1, &diag), LC_EINVAL);
	s[3].plane = 7;
	assert_int_equal(lc_synth_observe(&c, s, n, 10, NULL, 1, &diag), LC_EINVAL);
	print_message("    %s\n", diag.msg);
	assert_non_null(strstr(diag.msg, "sample 3"));
	s[3].plane = 0;
	/* NULL noise means none; one point per stripe is its middle */
	assert_int_equal(lc_synth_observe(&c, s, n, 1, NULL, 1, &diag), 0);
	assert_int_equal(s[0].n_points, 1);
	lc_synth_free(s, n);
	lc_synth_free(NULL, 0);
}

/* What lasercal-synth writes reads back bit for bit through the dataset
 * contract (and passes the reader's checks: orthonormal hand_R, one rotation
 * per group). */
static void test_dataset_round_trip(void **state)
{
	lc_cell c;
	lc_synth_sample *s;
	size_t n;
	plan_default("paper-real", &c, &s, &n);
	lc_synth_noise noise = { 1, 1, 0.05 };
	lc_diag diag = { "" };
	assert_int_equal(lc_synth_observe(&c, s, n, 25, &noise, test_seed, &diag), 0);
	const char *tmp = getenv("TMPDIR");
	char dir[512];
	snprintf(dir, sizeof dir, "%s/test_synth.XXXXXX", tmp && *tmp ? tmp : "/tmp");
	assert_non_null(mkdtemp(dir));
	if (lc_synth_write_dataset(dir, &c, s, n, &diag) < 0)
		fail_msg("write: %s", diag.msg);
	lc_dataset ds;
	if (lc_dataset_load(dir, &ds, &diag) < 0)
		fail_msg("load %s: %s", dir, diag.msg);
	assert_int_equal(ds.n_samples, n);
	assert_int_equal(ds.image_width, 1280);
	assert_int_equal(ds.image_height, 1024);
	for (size_t i = 0; i < n; i++) {
		const lc_dataset_sample *d = &ds.samples[i];
		assert_int_equal(d->plane, s[i].plane);
		assert_int_equal(d->group, s[i].group);
		assert_int_equal(d->direction, s[i].direction);
		assert_int_equal(d->step, s[i].step);
		assert_memory_equal(d->hand_R, s[i].hand_R, sizeof d->hand_R);
		assert_memory_equal(d->hand_t, s[i].hand_t, sizeof d->hand_t);
		assert_int_equal(d->n_points, s[i].n_points);
		assert_memory_equal(d->points, s[i].uv, sizeof *d->points * 2 * d->n_points);
	}
	lc_dataset_free(&ds);
	char path[600];
	snprintf(path, sizeof path, "%s/dataset.yaml", dir);
	unlink(path);
	snprintf(path, sizeof path, "%s/frames", dir);
	rmdir(path);
	rmdir(dir);
	lc_synth_free(s, n);
}

int main(void)
{
	test_seed = seed_from_env(clock_seed());
	printf("test_synth: seed %llu (set LC_SEED to replay)\n", (unsigned long long)test_seed);
	const struct CMUnitTest tests[] = {
		CASE("rng: reference outputs", test_rng_reference, NULL),
		CASE("rng: determinism and Gaussian moments", test_rng_statistics, NULL),
		CASE("cells: names", test_cell_names, NULL),
		CASE("cells: paper-sim as in Section IV-A", test_cell_paper_sim, NULL),
		CASE("cells: paper-real planes in view, 10-17 deg apart, distortion invertible",
		     test_cell_paper_real, NULL),
		CASE("plan: paper-sim, default 3x3x3 x 20 mm", test_plan, (void *)&plan_sim_default),
		CASE("plan: paper-real, default 3x3x3 x 20 mm", test_plan, (void *)&plan_real_default),
		CASE("plan: paper-sim, 4 groups, 2 directions, 2 x 15 mm", test_plan, (void *)&plan_sim_m4),
		CASE("plan: paper-sim, 2 groups, 5 x 10 mm", test_plan, (void *)&plan_sim_m2_k5),
		CASE("plan: paper-sim, 7 groups (49 poses per plane)", test_plan, (void *)&plan_sim_m7_k2),
		CASE("plan: paper-real, 4 x 12 mm", test_plan, (void *)&plan_real_m3_k4),
		CASE("plan: refuses 10 x 40 mm (stripes leave the view)", test_plan, (void *)&plan_sim_long),
		CASE("plan: refuses 0 groups", test_plan, (void *)&plan_no_groups),
		CASE("plan: refuses 4 directions", test_plan, (void *)&plan_four_dirs),
		CASE("plan: refuses 0 steps", test_plan, (void *)&plan_no_steps),
		CASE("plan: refuses a negative step", test_plan, (void *)&plan_neg_step),
		CASE("plan: a plane behind the camera", test_plan_plane_out_of_view, NULL),
		CASE("observe: paper-sim, zero noise is exact", test_observe_exact, (void *)"paper-sim"),
		CASE("observe: paper-real, zero noise is exact", test_observe_exact, (void *)"paper-real"),
		CASE("observe: deterministic in the seed", test_observe_deterministic, NULL),
		CASE("observe: noise levels as asked", test_observe_noise_levels, NULL),
		CASE("observe: bad arguments", test_observe_bad_args, NULL),
		CASE("dataset: written and loaded back bit for bit", test_dataset_round_trip, NULL),
	};
	return cmocka_run_group_tests_name("synth", tests, NULL, NULL);
}
