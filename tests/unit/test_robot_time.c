/* The predicted robot time of a plan (src/plan/robot_time.c): a move is its
 * straight-line travel at the plan's speed or its rotation at the wrist's
 * angular speed, whichever takes longer, then the settling; the plan's time
 * is the sum over its moves from the first pose. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <string.h>

#include "lasercal/plan.h"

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

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_rotation_angle),
		cmocka_unit_test(test_move_time),
		cmocka_unit_test(test_plan_time),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
