/* The predicted robot time of a plan (src/plan/robot_time.c): a move is its
 * straight-line travel at the plan's speed or its rotation at the wrist's
 * angular speed, whichever takes longer, then the settling; the plan's time
 * is the sum over its moves from the first pose. And the order of least
 * travel (src/plan/order.c): the same poses, planes whole and in order,
 * never slower than the design order, and shorter on the built-in cells. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <string.h>

#include "lasercal/plan.h"
#include "lasercal/synth.h"

/* R = Rz(deg), t = (x, y, z) */
static lc_rigid pose_z(double deg, double x, double y, double z)
{
	double a = deg * M_PI / 180, c = cos(a), s = sin(a);
	lc_rigid T = { { c, -s, 0, s, c, 0, 0, 0, 1 }, { x, y, z } };
	return T;
}

static void test_rotation_angle(void **state)
{
	(void)state;
	lc_rigid a = pose_z(10, 0, 0, 0), b = pose_z(55, 0, 0, 0), c = pose_z(-170, 0, 0, 0);
	assert_true(fabs(lc_rotation_angle_deg(a.R, a.R)) < 1e-6);
	assert_true(fabs(lc_rotation_angle_deg(a.R, b.R) - 45) < 1e-9);
	assert_true(fabs(lc_rotation_angle_deg(b.R, a.R) - 45) < 1e-9);
	assert_true(fabs(lc_rotation_angle_deg(a.R, c.R) - 180) < 1e-6); /* the short way round */
	/* about another axis: Rx(30) against the identity */
	double r = 30 * M_PI / 180;
	double Rx[9] = { 1, 0, 0, 0, cos(r), -sin(r), 0, sin(r), cos(r) }, I[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };
	assert_true(fabs(lc_rotation_angle_deg(I, Rx) - 30) < 1e-9);
}

static void test_move_time(void **state)
{
	(void)state;
	lc_motion_model m = { .speed_mm_s = 50, .angular_deg_s = 90, .settle_s = 0.25 };
	lc_rigid a = pose_z(0, 0, 0, 0), b = pose_z(0, 60, 80, 0), c = pose_z(45, 60, 80, 0), d = pose_z(90, 70, 80, 0);
	assert_true(fabs(lc_move_time_s(&a, &b, &m) - 2.0) < 1e-9);  /* 100 mm at 50 mm/s */
	assert_true(fabs(lc_move_time_s(&b, &c, &m) - 0.5) < 1e-9);  /* 45 deg at 90 deg/s, no travel */
	assert_true(fabs(lc_move_time_s(&c, &d, &m) - 0.5) < 1e-9);  /* 10 mm (0.2 s) and 45 deg (0.5 s) */
	m.speed_mm_s = 100;
	assert_true(fabs(lc_move_time_s(&a, &b, &m) - 1.0) < 1e-9);  /* twice the speed, half the time */
}

static void test_plan_time(void **state)
{
	(void)state;
	lc_sample poses[4];
	memset(poses, 0, sizeof poses);
	poses[0].hand = pose_z(0, 0, 0, 0);
	poses[1].hand = pose_z(0, 100, 0, 0);   /* 1 s */
	poses[2].hand = pose_z(90, 100, 0, 0);  /* 1 s of rotation */
	poses[3].hand = pose_z(90, 100, 50, 0); /* 0.5 s, to the next plane */
	poses[3].plane = 1;
	lc_plan plan = { .poses = poses, .n = 4, .n_planes = 2, .speed_mm_s = 100 };
	lc_motion_model m = { .speed_mm_s = 100, .angular_deg_s = 90, .settle_s = 0.25 };
	lc_robot_time rt;
	lc_plan_robot_time(&plan, &m, &rt);
	assert_true(fabs(rt.travel_s - 2.5) < 1e-9);
	assert_true(fabs(rt.settle_s - 1.0) < 1e-9); /* after each of the 4 moves */
	assert_true(fabs(rt.total_s - 3.5) < 1e-9);
	assert_int_equal(rt.plane_changes, 1);
	/* a reversed plan costs the same; an empty one nothing */
	lc_sample rev[4] = { poses[3], poses[2], poses[1], poses[0] };
	lc_plan back = plan;
	back.poses = rev;
	lc_robot_time rb;
	lc_plan_robot_time(&back, &m, &rb);
	assert_true(fabs(rb.total_s - rt.total_s) < 1e-9);
	plan.n = 0;
	lc_plan_robot_time(&plan, &m, &rt);
	assert_true(rt.total_s == 0 && rt.plane_changes == 0);
}

/* A zigzag on plane 0 (x = 0, 40, 10, 30, 20) and two poses of plane 1 in
 * between in the list: the order found is the straight run along x, plane 1
 * after plane 0, and the design order comes back. */
static void test_order_line(void **state)
{
	(void)state;
	const double xs[5] = { 0, 40, 10, 30, 20 };
	lc_sample poses[7];
	memset(poses, 0, sizeof poses);
	for (int i = 0; i < 5; i++) {
		poses[i < 3 ? i : i + 2].hand = pose_z(0, xs[i], 0, 0);
		poses[i < 3 ? i : i + 2].step = i;
	}
	for (int i = 3; i < 5; i++) {
		poses[i].hand = pose_z(0, 500 + 100 * (i - 3), 0, 0);
		poses[i].plane = 1;
		poses[i].step = i - 3;
	}
	lc_plan plan = { .poses = poses, .n = 7, .n_planes = 2, .speed_mm_s = 100 };
	lc_motion_model m = { .speed_mm_s = 100, .angular_deg_s = 90, .settle_s = 0.25 };
	assert_int_equal(lc_plan_order_travel(&plan, &m, NULL), 0);
	for (int i = 0; i < 5; i++)
		assert_int_equal(poses[i].plane, 0);
	assert_int_equal(poses[5].plane, 1);
	assert_int_equal(poses[6].plane, 1);
	double x0 = poses[0].hand.t[0], dir = poses[1].hand.t[0] > x0 ? 1 : -1;
	for (int i = 0; i < 5; i++)
		assert_true(fabs(poses[i].hand.t[0] - (x0 + dir * 10 * i)) < 1e-9); /* 0..40 one way or the other */
	lc_plan_order_design(&plan);
	for (int i = 0; i < 7; i++) {
		assert_int_equal(poses[i].plane, i >= 5);
		assert_int_equal(poses[i].step, i >= 5 ? i - 5 : i);
	}
	lc_diag d = { "" };
	m.speed_mm_s = 0;
	assert_int_equal(lc_plan_order_travel(&plan, &m, &d), LC_EINVAL);
	assert_non_null(strstr(d.msg, "speed"));
}

static int same_pose(const lc_sample *a, const lc_sample *b)
{
	return a->plane == b->plane && a->group == b->group && a->direction == b->direction && a->step == b->step &&
	       !memcmp(&a->hand, &b->hand, sizeof a->hand);
}

/* The built-in cells' default plans: the ordered plan holds exactly the
 * design's poses, each plane's together and planes in order, is shorter, and
 * comes out the same twice. */
static void test_order_cells(void **state)
{
	(void)state;
	const char *cells[] = { "paper-sim", "paper-real" };
	for (int k = 0; k < 2; k++) {
		lc_cell c;
		assert_int_equal(lc_synth_cell(cells[k], &c), 0);
		lc_plan_shape shape;
		lc_plan_shape_default(&shape);
		lc_plan design = { 0 }, ordered = { 0 }, again = { 0 };
		assert_int_equal(lc_plan_design(&c, &shape, &design, NULL), 0);
		design.speed_mm_s = 100;
		assert_int_equal(lc_plan_copy(&design, &ordered, NULL), 0);
		lc_motion_model m = { .speed_mm_s = 100, .angular_deg_s = 90, .settle_s = 0.3 };
		assert_int_equal(lc_plan_order_travel(&ordered, &m, NULL), 0);
		assert_int_equal(ordered.n, design.n);
		for (size_t i = 0; i < design.n; i++) {
			int found = 0;
			for (size_t j = 0; j < ordered.n; j++)
				found += same_pose(&design.poses[i], &ordered.poses[j]);
			assert_int_equal(found, 1);
			if (i > 0)
				assert_true(ordered.poses[i].plane >= ordered.poses[i - 1].plane);
		}
		lc_robot_time td, to;
		lc_plan_robot_time(&design, &m, &td);
		lc_plan_robot_time(&ordered, &m, &to);
		print_message("    %s: %zu poses, travel %.1f s in the design order, %.1f s ordered (total %.1f -> %.1f s)\n",
			      cells[k], design.n, td.travel_s, to.travel_s, td.total_s, to.total_s);
		assert_true(to.travel_s < 0.9 * td.travel_s);
		assert_int_equal(to.plane_changes, td.plane_changes);
		assert_int_equal(lc_plan_copy(&design, &again, NULL), 0);
		assert_int_equal(lc_plan_order_travel(&again, &m, NULL), 0);
		for (size_t i = 0; i < again.n; i++)
			assert_true(same_pose(&again.poses[i], &ordered.poses[i]));
		lc_plan_order_design(&again);
		for (size_t i = 0; i < again.n; i++)
			assert_true(same_pose(&again.poses[i], &design.poses[i]));
		lc_plan_free(&design);
		lc_plan_free(&ordered);
		lc_plan_free(&again);
	}
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_rotation_angle),
		cmocka_unit_test(test_move_time),
		cmocka_unit_test(test_plan_time),
		cmocka_unit_test(test_order_line),
		cmocka_unit_test(test_order_cells),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
