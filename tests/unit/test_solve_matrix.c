/* The convergence matrix of issue 2: lc_solver_solve on the paper's
 * simulation geometry (paper-sim) and on a cell shaped like its real
 * experiment (paper-real: Table I values, plane poses 10-17 deg apart, strong
 * distortion, 1280x1024), at low noise (0.1 px, 0.02 mm, 0.005 deg) and at
 * the paper's noise (1 px, 1 mm, 0.05 deg), with short and long translations.
 * Every case must converge, with errors inside bounds set from measured
 * spreads (a few times the worst seen). Seeds are printed; LC_SEED=N replays. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lasercal/calibrate.h"
#include "lasercal/log.h"
#include "lasercal/solver.h"
#include "lasercal/synth.h"
#include "test_util.h"

typedef struct matrix_case {
	const char *desc;
	const char *cell;
	double px, mm, deg;     /* noise */
	int steps;
	double step_mm;
	double max_fu_rel;      /* bounds on |fu - true| / fu, */
	double max_t_mm;        /* |t_BC - true|, */
	double max_pos_mm;      /* mean positioning error, worst plane */
} matrix_case;

static const matrix_case cases[] = {
	{ "paper-sim, low noise, 12 mm steps", "paper-sim", 0.1, 0.02, 0.005, 3, 12, 0.01, 2, 0.3 },
	{ "paper-sim, low noise, 2 x 30 mm steps", "paper-sim", 0.1, 0.02, 0.005, 2, 30, 0.01, 1.5, 0.3 },
	{ "paper-sim, paper's noise, 12 mm steps", "paper-sim", 1, 1, 0.05, 3, 12, 0.3, 60, 15 },
	{ "paper-sim, paper's noise, 2 x 30 mm steps", "paper-sim", 1, 1, 0.05, 2, 30, 0.2, 40, 10 },
	{ "paper-real, low noise, 12 mm steps", "paper-real", 0.1, 0.02, 0.005, 3, 12, 0.02, 3, 0.5 },
	{ "paper-real, low noise, 2 x 40 mm steps", "paper-real", 0.1, 0.02, 0.005, 2, 40, 0.01, 1.5, 0.3 },
	{ "paper-real, paper's noise, 12 mm steps", "paper-real", 1, 1, 0.05, 3, 12, 0.4, 100, 20 },
	{ "paper-real, paper's noise, 2 x 40 mm steps", "paper-real", 1, 1, 0.05, 2, 40, 0.2, 40, 10 },
};

#define TRIALS 4

static uint64_t base_seed = 4242;

static void run_case(void **state)
{
	const matrix_case *c = *state;
	lc_cell truth;
	assert_int_equal(lc_synth_cell(c->cell, &truth), 0);
	lc_plan_shape po;
	lc_plan_shape_default(&po);
	po.steps = c->steps;
	po.step_mm = c->step_mm;
	lc_synth_noise noise = { c->px, c->mm, c->deg };
	double worst_fu = 0, worst_t = 0, worst_pos = 0;
	for (int trial = 0; trial < TRIALS; trial++) {
		uint64_t seed = base_seed + 17 * trial;
		lc_synth_set d;
		lc_diag diag = { "" };
		if (lc_synth_plan(&truth, &po, &d, &diag) < 0 ||
		    lc_synth_observe(&truth, &d, LC_SYNTH_POINTS_PER_STRIPE, &noise, seed, &diag) < 0)
			fail_msg("%s: synthetic data: %s", c->desc, diag.msg);
		lc_solver_options opt;
		lc_solver_options_default(&opt);
		opt.image_width = truth.camera.width;
		opt.image_height = truth.camera.height;
		opt.compute_covariance = 0;
		lc_solver *s = lc_solver_create(&opt);
		assert_non_null(s);
		for (size_t i = 0; i < d.n; i++)
			assert_int_equal(lc_solver_add_sample(s, &d.samples[i]), 0);
		lc_solution sol;
		int rc = lc_solver_solve(s, &sol);
		if (rc != 0 || !sol.converged)
			fail_msg("%s, seed %llu: solve returned %d (%s), converged %d", c->desc,
				 (unsigned long long)seed, rc, lc_solver_error(s), sol.converged);
		double fu = fabs(sol.refined.camera.fu - truth.camera.fu) / truth.camera.fu;
		double dt = 0;
		for (int k = 0; k < 3; k++)
			dt += pow(sol.refined.camera_in_base.t[k] - truth.camera_in_base.t[k], 2);
		dt = sqrt(dt);
		double pos = 0;
		for (int p = 0; p < truth.n_planes; p++) {
			double mean, max;
			assert_int_equal(lc_positioning_error(&sol.refined, &truth, p, &mean, &max), 0);
			if (mean > pos)
				pos = mean;
		}
		printf("  %-40s seed %5llu: start %-18s fu %.4f %%  t %.3f mm  positioning %.3f mm  rms %.3f px\n",
		       c->desc, (unsigned long long)seed, sol.start, 100 * fu, dt, pos, sol.rms_px);
		worst_fu = fmax(worst_fu, fu);
		worst_t = fmax(worst_t, dt);
		worst_pos = fmax(worst_pos, pos);
		lc_solver_free(s);
		lc_synth_free(&d);
	}
	if (worst_fu > c->max_fu_rel || worst_t > c->max_t_mm || worst_pos > c->max_pos_mm)
		fail_msg("%s: worst fu %.4f (max %.4f), t %.3f mm (max %.3f), positioning %.3f mm (max %.3f)",
			 c->desc, worst_fu, c->max_fu_rel, worst_t, c->max_t_mm, worst_pos, c->max_pos_mm);
}

int main(void)
{
	base_seed = seed_from_env(base_seed);
	printf("test_solve_matrix: base seed %llu (LC_SEED to replay), %d trials per case\n",
	       (unsigned long long)base_seed, TRIALS);
	lc_log_level = LC_LOG_ERR;
	struct CMUnitTest tests[sizeof cases / sizeof cases[0]];
	for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
		struct CMUnitTest t = CASE(cases[i].desc, run_case, (void *)&cases[i]);
		tests[i] = t;
	}
	return cmocka_run_group_tests(tests, NULL, NULL);
}
