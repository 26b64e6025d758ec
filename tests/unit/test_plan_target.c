/* plan.target_mm (src/plan/tradeoff.c, src/plan/shorten.c, issue 21): a plan
 * that predicts better than the target has its steps shortened to the
 * shortest that still predicts it (verified, every pose in the envelope,
 * less travel); a plan that does not predict it is left alone; the choice
 * among rows is the least robot time that reaches the target (its worst
 * plane, and over the planes no worse than the config's plan scaled to it),
 * and a target none reaches is refused naming the best. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <string.h>

#include "lasercal/config.h"
#include "lasercal/fisher.h"
#include "lasercal/plan.h"

static double worst_of(const lc_config *cfg, const lc_plan_shape *sh, const lc_noise_model *nm, lc_plan *plan)
{
	lc_prediction p;
	assert_int_equal(lc_plan_from_shape(cfg, sh, plan, NULL), 0);
	assert_int_equal(lc_plan_check_safety(&cfg->safety, plan, NULL, NULL), 0);
	assert_int_equal(lc_predict_plan(&cfg->nominal, plan, nm, 0, &p, NULL), 0);
	return lc_prediction_worst_mm(&p);
}

static void test_shorten(void **state)
{
	(void)state;
	lc_config cfg;
	assert_int_equal(lc_config_load_builtin(&cfg, NULL), 0);
	cfg.plan.steps = 2; /* 63 poses: a cheap test */
	lc_noise_model nm;
	lc_noise_model_from_config(&cfg, &nm);
	lc_plan plan = { 0 }, shorter = { 0 };
	assert_int_equal(lc_plan_build_default(&cfg, &plan, NULL), 0);
	lc_plan_shape sh;
	lc_plan_shape_of_config(&cfg, plan.step_mm, &sh);
	const double w0 = worst_of(&cfg, &sh, &nm, &plan);

	/* a target the plan beats by 15 %: shorter steps, the target met */
	lc_plan_shape s1 = sh;
	lc_prediction pr;
	assert_int_equal(lc_plan_shorten(&cfg, &nm, 1.15 * w0, 0, &s1, &pr, NULL), 1);
	assert_true(s1.step_mm < sh.step_mm && s1.step_mm >= 0.3 * sh.step_mm);
	const double w1 = worst_of(&cfg, &s1, &nm, &shorter);
	assert_true(w1 <= 1.15 * w0 && w1 > w0);
	assert_true(fabs(lc_prediction_worst_mm(&pr) - w1) < 1e-12);
	/* ... and close to it: a step 3 % shorter no longer predicts it */
	lc_plan_shape s2 = s1;
	s2.step_mm *= 0.97;
	lc_plan tighter = { 0 };
	assert_true(worst_of(&cfg, &s2, &nm, &tighter) > 1.15 * w0);
	lc_motion_model mm;
	lc_robot_time t0, t1;
	lc_motion_model_of_config(&cfg, &plan, &mm);
	lc_plan_robot_time(&plan, &mm, &t0);
	lc_plan_robot_time(&shorter, &mm, &t1);
	print_message("    %zu poses: step %.1f -> %.1f mm, worst plane %.4f -> %.4f mm (target %.4f), travel %.1f -> %.1f s\n",
		      plan.n, sh.step_mm, s1.step_mm, w0, w1, 1.15 * w0, t0.travel_s, t1.travel_s);
	assert_true(t1.travel_s < t0.travel_s);

	/* a target the plan does not reach: not shortened, the shape unchanged */
	lc_plan_shape s3 = sh;
	assert_int_equal(lc_plan_shorten(&cfg, &nm, 0.95 * w0, 0, &s3, NULL, NULL), 0);
	assert_memory_equal(&s3, &sh, sizeof sh);
	lc_plan_free(&plan);
	lc_plan_free(&shorter);
	lc_plan_free(&tighter);
	lc_config_free(&cfg);
}

static void test_choose(void **state)
{
	(void)state;
	lc_config cfg;
	assert_int_equal(lc_config_load_builtin(&cfg, NULL), 0);
	lc_plan_choice rows[4];
	memset(rows, 0, sizeof rows);
	/* the config's plan first: its RMS over the planes 0.9 of its worst plane */
	rows[0] = (lc_plan_choice){ .groups = 3, .steps = 3, .poses = 90, .positioning_mm = 0.040, .rms_mm = 0.036,
				    .robot_s = 60, .best_mm = 0.030, .best_rms_mm = 0.027 };
	rows[1] = (lc_plan_choice){ .groups = 4, .steps = 1, .poses = 48, .positioning_mm = 0.049, .rms_mm = 0.044,
				    .robot_s = 44, .best_mm = 0.043, .best_rms_mm = 0.038 };
	rows[2] = (lc_plan_choice){ .groups = 2, .steps = 1, .poses = 24, .positioning_mm = 0.120, .rms_mm = 0.110,
				    .robot_s = 27, .best_mm = 0.120, .best_rms_mm = 0.110 };
	/* faster, its worst plane within 0.05 but its planes on average not */
	rows[3] = (lc_plan_choice){ .groups = 5, .steps = 1, .poses = 60, .positioning_mm = 0.048, .rms_mm = 0.047,
				    .robot_s = 40, .best_mm = 0.048, .best_rms_mm = 0.047 };
	lc_plan_choice pick;
	assert_int_equal(lc_plan_choose_target(&cfg, 0.05, rows, 4, &pick, NULL), 0);
	assert_int_equal(pick.groups, 4); /* the least time that reaches it, not the fewest poses */
	assert_int_equal(lc_plan_choose_target(&cfg, 0.045, rows, 4, &pick, NULL), 0);
	assert_int_equal(pick.groups, 3);
	assert_int_equal(lc_plan_choose_target(&cfg, 0.06, rows, 4, &pick, NULL), 0);
	assert_int_equal(pick.groups, 5); /* at 0.06 its 0.047 is within 0.9 x 0.06 */
	lc_diag d = { "" };
	assert_int_equal(lc_plan_choose_target(&cfg, 0.01, rows, 4, &pick, &d), LC_EINVAL);
	assert_non_null(strstr(d.msg, "the best predicts 0.0300 mm with 90 poses"));
	lc_config_free(&cfg);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_shorten),
		cmocka_unit_test(test_choose),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
