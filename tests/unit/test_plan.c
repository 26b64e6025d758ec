/* Unit tests of the motion design (src/plan/design.c): the paper-shaped
 * poses on the known cells, every stripe in view, and the shapes refused. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lasercal/model.h"
#include "lasercal/plan.h"
#include "lasercal/synth.h"

#include "test_geometry.h"
#include "test_util.h"
#define DEG (M_PI / 180.0)

/* --------------------------------------------------------------- plan --- */

typedef struct plan_case {
	const char *cell;
	lc_plan_shape opt;
	int rc; /* expected */
} plan_case;

#define OPT(m, n, k, mm) { .groups = m, .directions = n, .steps = k, .step_mm = mm }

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
	lc_plan plan = { 0 };
	lc_diag diag = { "" };
	int rc = lc_plan_design(&c, &pc->opt, &plan, &diag);
	if (rc != pc->rc)
		fail_msg("rc %d (%s), expected %d", rc, diag.msg, pc->rc);
	if (rc < 0) {
		print_message("    refused as expected: %s\n", diag.msg);
		assert_true(diag.msg[0] != 0);
		assert_null(plan.poses);
		assert_int_equal(plan.n, 0);
		return;
	}
	const lc_sample *s = plan.poses;
	const size_t n = plan.n;
	assert_int_equal(plan.n_planes, c.n_planes);
	assert_true(plan.step_mm == pc->opt.step_mm);
	const lc_plan_shape *o = &pc->opt;
	int per_group = 1 + o->directions * o->steps;
	assert_int_equal(n, (size_t)c.n_planes * o->groups * per_group);
	double diagonal = hypot(c.camera.width, c.camera.height);
	double chord_min = INFINITY, chord_max = 0, cross_min = 180, tilt_min = 90, tilt_max = 0;
	double height_min = INFINITY, height_max = 0, centre_off = 0, lin_min = INFINITY, det_min = INFINITY;

	for (size_t g0 = 0; g0 < n; g0 += per_group) {
		const lc_sample *st = &s[g0];
		int p = st->plane, m = (int)(g0 / per_group) % o->groups;
		/* order and numbering: start pose first, group = p * M + m */
		assert_int_equal(st->direction, -1);
		assert_int_equal(st->step, 0);
		assert_int_equal(st->group, p * o->groups + m);
		assert_int_equal(p, (int)(g0 / per_group) / o->groups);
		assert_true(lc_rot_orthonormality_error(st->hand.R) < 1e-12);
		double nP[3], dP, nL[3];
		lc_plane_from_a(c.plane_a[p], nP, &dP);
		laser_normal(&c, st->hand.R, nL);
		/* laser plane near-perpendicular to the working plane, tilted 10-25 deg */
		double tilt = asin(fabs(lc_vec3_dot(nL, nP))) / DEG;
		tilt_min = fmin(tilt_min, tilt);
		tilt_max = fmax(tilt_max, tilt);
		/* flange on the camera side, 100-200 mm from the plane */
		double side_cam = lc_vec3_dot(nP, c.camera_in_base.t) - dP, h = lc_vec3_dot(nP, st->hand.t) - dP;
		assert_true(side_cam * h > 0);
		height_min = fmin(height_min, fabs(h));
		height_max = fmax(height_max, fabs(h));
		/* the start stripe runs through the view centre */
		double pp[2] = { c.camera.u0, c.camera.v0 };
		centre_off = fmax(centre_off, px_off_stripe(&c, p, st->hand.R, st->hand.t, pp));

		double dirs[3][3];
		for (int i = 1; i < per_group; i++) {
			const lc_sample *x = &s[g0 + i];
			int j = (i - 1) / o->steps, k = (i - 1) % o->steps + 1;
			assert_int_equal(x->plane, p);
			assert_int_equal(x->group, st->group);
			assert_int_equal(x->direction, j);
			assert_int_equal(x->step, k);
			/* one group, one rotation: bit for bit */
			assert_memory_equal(x->hand.R, st->hand.R, sizeof x->hand.R);
			/* position = start + k * step_mm * direction, |direction| = 1 */
			double d[3];
			for (int a = 0; a < 3; a++)
				d[a] = (x->hand.t[a] - st->hand.t[a]) / (k * o->step_mm);
			assert_true(fabs(lc_vec3_norm(d) - 1) < 1e-9);
			if (k == 1)
				memcpy(dirs[j], d, sizeof d);
			else
				for (int a = 0; a < 3; a++)
					assert_true(fabs(d[a] - dirs[j][a]) < 1e-9);
			/* no direction parallel to the laser plane: every step moves the stripe */
			lin_min = fmin(lin_min, fabs(lc_vec3_dot(d, nL)));
		}
		if (o->directions == 3) {
			double cr[3];
			lc_vec3_cross(dirs[1], dirs[2], cr);
			det_min = fmin(det_min, fabs(lc_vec3_dot(dirs[0], cr)));
		}
		/* the groups' stripes on this plane cross at 180/M */
		for (size_t g1 = g0 + per_group; g1 < n && s[g1].plane == p; g1 += per_group) {
			double n1[3], u0[3], u1[3];
			laser_normal(&c, s[g1].hand.R, n1);
			lc_vec3_cross(nL, nP, u0);
			lc_vec3_cross(n1, nP, u1);
			double ang = acos(fabs(lc_vec3_dot(u0, u1)) / (lc_vec3_norm(u0) * lc_vec3_norm(u1))) / DEG;
			cross_min = fmin(cross_min, ang);
		}
	}
	/* every stripe crosses a good part of the image */
	for (size_t i = 0; i < n; i++) {
		double P0[3], D[3], sr[2], chord;
		assert_int_equal(lc_stripe_visible_segment(&c, s[i].plane, s[i].hand.R, s[i].hand.t,
							   LC_VIEW_MARGIN_PX, P0, D, sr, &chord), 0);
		chord_min = fmin(chord_min, chord);
		chord_max = fmax(chord_max, chord);
		/* a plan pose is a sample without an observation */
		assert_null(s[i].points);
		assert_int_equal(s[i].n_points, 0);
		assert_int_equal(s[i].has_points, 0);
		assert_null(s[i].image);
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
	lc_plan_free(&plan);
}

static void test_plan_plane_out_of_view(void **state)
{
	lc_cell c;
	assert_int_equal(lc_synth_cell("paper-sim", &c), 0);
	lc_plan plan = { 0 };
	lc_diag diag = { "" };
	assert_int_equal(lc_plan_design(&c, NULL, &plan, &diag), 0);
	const lc_sample *before = plan.poses;
	const size_t n = plan.n;
	plane_behind_camera(&c, 1);
	assert_int_equal(lc_plan_design(&c, NULL, &plan, &diag), LC_EDEGENERATE);
	print_message("    %s\n", diag.msg);
	assert_non_null(strstr(diag.msg, "plane 1"));
	/* refused: the plan it was to replace is left as it was */
	assert_ptr_equal(plan.poses, before);
	assert_int_equal(plan.n, n);
	lc_plan_free(&plan);
	/* and a stripe well outside the view has no visible segment */
	double P0[3], D[3], sr[2], chord, Rh[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };
	double th[3] = { 5000, 5000, 0 };
	assert_int_equal(lc_stripe_visible_segment(&c, 0, Rh, th, 3, P0, D, sr, &chord), LC_EDEGENERATE);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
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
	};
	return cmocka_run_group_tests_name("plan", tests, NULL, NULL);
}
