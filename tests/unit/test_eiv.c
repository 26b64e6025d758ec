/* Unit tests of the errors-in-variables refinement, the point weighting and
 * the robust loss (src/solver/refine.cpp, sample_cost.cpp, pixel_noise.cpp),
 * through lc_solver_solve on synthetic data from src/sim/synth.c. The random
 * cases use a fixed default seed, printed; LC_SEED=N replays another. */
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

#include "lasercal/log.h"
#include "lasercal/model.h"
#include "lasercal/solver.h"
#include "lasercal/synth.h"

#include "test_cell_params.h"
#include "test_util.h"

static uint64_t test_seed;

/* ------------------------------------------------------------ data --- */

typedef struct dataset {
	lc_synth_set set;
} dataset;

/* The paper's simulation (paper-sim cell, default plan: 3 planes x 3
 * orientations x (1 + 3 x 3) poses, 60 points per stripe) with noise. */
static void dataset_make(const lc_cell *truth, const lc_synth_noise *noise, uint64_t seed, dataset *d)
{
	lc_plan_shape po;
	lc_plan_shape_default(&po);
	lc_diag diag = { "" };
	if (lc_synth_plan(truth, &po, &d->set, &diag) < 0)
		fail_msg("lc_synth_plan: %s", diag.msg);
	if (lc_synth_observe(truth, &d->set, LC_SYNTH_POINTS_PER_STRIPE, noise, seed, &diag) < 0)
		fail_msg("lc_synth_observe: %s", diag.msg);
}

/* Move `fraction` of all points by `px` pixels in a random direction. */
static void add_outliers(dataset *d, double fraction, double px, uint64_t seed)
{
	lc_rng rng;
	lc_rng_seed(&rng, seed);
	for (size_t i = 0; i < d->set.n; i++) {
		lc_sample *s = &d->set.samples[i];
		for (size_t j = 0; j < s->n_points; j++)
			if (lc_rng_uniform(&rng) < fraction) {
				double a = 2 * M_PI * lc_rng_uniform(&rng);
				s->points[2 * j] += px * cos(a);
				s->points[2 * j + 1] += px * sin(a);
			}
	}
}

static void dataset_free(dataset *d)
{
	lc_synth_free(&d->set);
}

/* The estimators as given: these tests are about them, not about the
 * noise estimate or the sample tests of issue 15 (test_robust.c). */
static void options(lc_solver_options *o, double hand_mm, double hand_deg, int robust)
{
	lc_solver_options_default(o);
	o->estimate_hand_sigma = 0;
	o->reject_outliers = 0;
	o->image_width = 640;
	o->image_height = 480;
	o->hand_sigma_mm = hand_mm;
	o->hand_sigma_deg = hand_deg;
	o->robust_loss = robust;
}

/* Solve; the return code of lc_solver_solve. */
static int solve(const dataset *d, const lc_solver_options *o, lc_solution *sol)
{
	lc_solver *s = lc_solver_create(o);
	assert_non_null(s);
	for (size_t i = 0; i < d->set.n; i++)
		if (lc_solver_add_sample(s, &d->set.samples[i]) < 0)
			fail_msg("sample %zu: %s", i, lc_solver_error(s));
	int rc = lc_solver_solve(s, sol);
	if (rc < 0)
		print_message("solve: %s\n", lc_solver_error(s));
	lc_solver_free(s);
	return rc;
}

/* ------------------------------------------------------------ tests --- */

/* Noise-free data: the EIV estimator recovers the cell exactly (the pose
 * corrections stay at zero), with the point noise estimated from the data. */
static void test_noise_free_exact(void **state)
{
	(void)state;
	lc_cell tr;
	assert_int_equal(lc_synth_cell("paper-sim", &tr), 0);
	dataset d;
	dataset_make(&tr, NULL, test_seed, &d);
	lc_solver_options o;
	options(&o, 1.0, 0.05, 0);
	lc_solution sol;
	assert_int_equal(solve(&d, &o, &sol), 0);
	assert_true(sol.converged);
	assert_string_equal(sol.estimator, "eiv");
	assert_true(sol.pixel_sigma_estimated);
	double dv[N_PAR], tv[N_PAR], worst = 0;
	int wi = 0;
	cell_diff(&sol.refined, &tr, dv);
	cell_values(&tr, tv);
	for (int i = 0; i < N_PAR; i++) {
		double e = fabs(dv[i]) / fmax(1.0, fabs(tv[i]));
		if (e > worst)
			worst = e, wi = i;
	}
	print_message("noise-free, EIV: worst error %.3g (%s), rms %.3g px, pixel sigma %.3g px\n", worst,
		      par_names[wi], sol.rms_px, sol.pixel_sigma);
	assert_true(worst < 1e-6);
	assert_true(sol.rms_px < 1e-6);
	dataset_free(&d);
}

/* hand_sigma 0,0 is the paper's estimator, bit for bit, whatever pixel_sigma
 * says; and a vanishing hand sigma makes the EIV estimate tend to it. */
static void test_zero_hand_sigma_is_paper(void **state)
{
	(void)state;
	lc_cell tr;
	assert_int_equal(lc_synth_cell("paper-sim", &tr), 0);
	lc_synth_noise noise = { 1.0, 1.0, 0.05 };
	dataset d;
	dataset_make(&tr, &noise, test_seed, &d);
	lc_solver_options o;
	lc_solution paper, zero, tiny;
	options(&o, 0, 0, 0);
	assert_int_equal(solve(&d, &o, &paper), 0);
	o.pixel_sigma = 0.7;  /* not used without hand sigmas or the robust loss */
	assert_int_equal(solve(&d, &o, &zero), 0);
	assert_string_equal(zero.estimator, "paper");
	assert_true(isnan(zero.pixel_sigma));
	assert_memory_equal(&paper.refined, &zero.refined, sizeof paper.refined);
	assert_memory_equal(&paper.sigma, &zero.sigma, sizeof paper.sigma);
	assert_true(paper.cost == zero.cost);

	options(&o, 1e-5, 1e-6, 0);
	o.pixel_sigma = 1.0;
	assert_int_equal(solve(&d, &o, &tiny), 0);
	assert_string_equal(tiny.estimator, "eiv");
	double dv[N_PAR], sv[N_PAR], worst = 0;
	cell_diff(&tiny.refined, &paper.refined, dv);
	sigma_values(&paper.sigma, sv);
	for (int i = 0; i < N_PAR; i++)
		if (sv[i] > 0)
			worst = fmax(worst, fabs(dv[i]) / sv[i]);
	print_message("EIV with hand sigma 1e-5 mm, 1e-6 deg vs the paper's: worst difference %.3g sigma\n",
		      worst);
	assert_true(worst < 0.01);
	dataset_free(&d);
}

/* The estimated point noise is the image noise, not inflated by hand-pose
 * errors (the paper estimator's rms is) nor by outliers. */
static void test_pixel_sigma_estimate(void **state)
{
	(void)state;
	lc_cell tr;
	assert_int_equal(lc_synth_cell("paper-sim", &tr), 0);
	lc_synth_noise noise = { 0.5, 1.0, 0.05 };
	dataset d;
	dataset_make(&tr, &noise, test_seed, &d);
	lc_solver_options o;
	lc_solution paper, eiv, rob;
	options(&o, 0, 0, 0);
	assert_int_equal(solve(&d, &o, &paper), 0);
	options(&o, 1.0, 0.05, 0);
	assert_int_equal(solve(&d, &o, &eiv), 0);
	add_outliers(&d, 0.02, 20, test_seed + 1);
	options(&o, 1.0, 0.05, 1);
	assert_int_equal(solve(&d, &o, &rob), 0);
	print_message("image noise 0.5 px, hand 1 mm 0.05 deg: paper rms %.3f px; estimated pixel sigma %.3f px, "
		      "%.3f px with 2 %% outliers of 20 px\n",
		      paper.rms_px, eiv.pixel_sigma, rob.pixel_sigma);
	assert_true(paper.rms_px > 0.6);  /* the hand errors show in the paper's residual */
	assert_true(fabs(eiv.pixel_sigma / 0.5 - 1) < 0.05);
	assert_true(fabs(rob.pixel_sigma / 0.5 - 1) < 0.1);
	dataset_free(&d);
}

/* Hand-pose noise at the paper's level: over trials the EIV estimate is
 * clearly closer to the truth than the paper's on the parameters the hand
 * errors spoil, and its reported sigmas match its spread. */
static void test_eiv_beats_paper(void **state)
{
	(void)state;
	const int trials = 40;
	lc_cell tr;
	assert_int_equal(lc_synth_cell("paper-sim", &tr), 0);
	lc_synth_noise noise = { 1.0, 1.0, 0.05 };
	double se_p[N_PAR] = { 0 }, se_e[N_PAR] = { 0 }, sum_e[N_PAR] = { 0 }, sig_e[N_PAR] = { 0 };
	double sig_p[N_PAR] = { 0 };
	for (int t = 0; t < trials; t++) {
		dataset d;
		uint64_t seed = test_seed + 7919 * (uint64_t)t;
		dataset_make(&tr, &noise, seed, &d);
		lc_solver_options o;
		lc_solution p, e;
		options(&o, 0, 0, 0);
		if (solve(&d, &o, &p) != 0)
			fail_msg("trial %d (seed %llu): the paper's estimator failed", t, (unsigned long long)seed);
		options(&o, noise.hand_mm, noise.hand_deg, 0);
		if (solve(&d, &o, &e) != 0)
			fail_msg("trial %d (seed %llu): the EIV estimator failed", t, (unsigned long long)seed);
		double dp[N_PAR], de[N_PAR], sp[N_PAR], s[N_PAR];
		cell_diff(&p.refined, &tr, dp);
		cell_diff(&e.refined, &tr, de);
		sigma_values(&e.sigma, s);
		sigma_values(&p.sigma, sp);
		for (int i = 0; i < N_PAR; i++) {
			se_p[i] += dp[i] * dp[i];
			se_e[i] += de[i] * de[i];
			sum_e[i] += de[i];
			sig_e[i] += s[i];
			sig_p[i] += sp[i];
		}
		dataset_free(&d);
	}
	print_message("%d trials, 1 px / 1 mm / 0.05 deg, paper-sim:\n", trials);
	print_message("  %-10s %11s %11s %7s | %11s %11s %6s %11s\n", "parameter", "rms paper", "rms eiv", "ratio",
		      "eiv spread", "eiv sigma", "ratio", "paper sigma");
	double worst_sig = 0;
	int n_better = 0, worst_i = 0;
	for (int i = 0; i < N_PAR; i++) {
		double rp = sqrt(se_p[i] / trials), re = sqrt(se_e[i] / trials);
		double mean = sum_e[i] / trials;
		double spread = sqrt((se_e[i] - trials * mean * mean) / (trials - 1));
		double ratio = sig_e[i] / trials / spread;
		print_message("  %-10s %11.4g %11.4g %7.3f | %11.4g %11.4g %6.3f %11.4g\n", par_names[i], rp, re,
			      re / rp, spread, sig_e[i] / trials, ratio, sig_p[i] / trials);
		if (re < 0.8 * rp)
			n_better++;
		/* the EIV must never be clearly worse */
		if (re > 1.15 * rp)
			fail_msg("%s: EIV rms %.4g above the paper's %.4g", par_names[i], re, rp);
		if (fabs(ratio - 1) > worst_sig || isnan(ratio)) {
			worst_sig = isnan(ratio) ? INFINITY : fabs(ratio - 1);
			worst_i = i;
		}
	}
	print_message("  EIV rms below 0.8 x the paper's on %d of %d parameters; worst |sigma/spread - 1| = %.3f (%s)\n",
		      n_better, N_PAR, worst_sig, par_names[worst_i]);
	assert_true(n_better >= 10);
	assert_true(worst_sig < 0.3);
}

/* 2 % of the points moved 20 px: the paper's estimator is dragged away from
 * its clean estimate; with the robust loss the estimate stays with it. */
static void test_robust_loss(void **state)
{
	(void)state;
	lc_cell tr;
	assert_int_equal(lc_synth_cell("paper-sim", &tr), 0);
	lc_synth_noise noise = { 0.5, 0, 0 };
	dataset d;
	dataset_make(&tr, &noise, test_seed, &d);
	lc_solver_options o;
	lc_solution clean, clean_robust, dirty, robust;
	options(&o, 0, 0, 0);
	assert_int_equal(solve(&d, &o, &clean), 0);
	options(&o, 0, 0, 1);
	assert_int_equal(solve(&d, &o, &clean_robust), 0);
	add_outliers(&d, 0.02, 20, test_seed + 1);
	options(&o, 0, 0, 0);
	assert_int_equal(solve(&d, &o, &dirty), 0);
	options(&o, 0, 0, 1);
	assert_int_equal(solve(&d, &o, &robust), 0);
	assert_true(robust.robust_loss);
	/* worst |a - b| / sigma over the parameters */
	double s[N_PAR];
	sigma_values(&clean.sigma, s);
	const lc_solution *pairs[3][2] = { { &dirty, &clean }, { &robust, &clean }, { &robust, &clean_robust } };
	double w[3] = { 0, 0, 0 };
	int wi[3] = { 0, 0, 0 };
	for (int k = 0; k < 3; k++) {
		double dv[N_PAR];
		cell_diff(&pairs[k][0]->refined, &pairs[k][1]->refined, dv);
		for (int i = 0; i < N_PAR; i++)
			if (s[i] > 0 && fabs(dv[i]) / s[i] > w[k])
				w[k] = fabs(dv[i]) / s[i], wi[k] = i;
	}
	print_message("2 %% outliers of 20 px, worst move in units of the clean sigma: least squares %.3g (%s); "
		      "Cauchy %.3g (%s) from the clean least squares, %.3g (%s) from the clean Cauchy\n",
		      w[0], par_names[wi[0]], w[1], par_names[wi[1]], w[2], par_names[wi[2]]);
	assert_true(w[0] > 2.0);  /* least squares is dragged */
	/* the robust estimate stays within a sigma of the clean least squares
	 * (on Gaussian noise the Cauchy loss alone differs from it by ~0.25
	 * sigma per parameter, up to ~0.8 over 27), and within what losing 2 %
	 * of the points explains (~0.15 sigma per parameter) of the clean Cauchy */
	assert_true(w[1] < 1.0);
	assert_true(w[2] < 0.6);
	assert_true(w[1] < w[0] / 5);
	dataset_free(&d);
}

/* Bad options are refused with a message, not solved. */
static void test_bad_options(void **state)
{
	(void)state;
	lc_cell tr;
	assert_int_equal(lc_synth_cell("paper-sim", &tr), 0);
	dataset d;
	dataset_make(&tr, NULL, test_seed, &d);
	lc_solver_options o;
	lc_solution sol;
	options(&o, -1, 0.05, 0);
	assert_int_equal(solve(&d, &o, &sol), LC_EINVAL);
	options(&o, 1, NAN, 0);
	assert_int_equal(solve(&d, &o, &sol), LC_EINVAL);
	dataset_free(&d);
}

int main(void)
{
	test_seed = seed_from_env(20261213);
	printf("test_eiv: seed %llu (LC_SEED=N replays another)\n", (unsigned long long)test_seed);
	lc_log_level = LC_LOG_WARN;
	const struct CMUnitTest tests[] = {
		CASE("EIV on noise-free data: exact", test_noise_free_exact, NULL),
		CASE("hand sigma 0,0 = the paper's estimator; a tiny one tends to it", test_zero_hand_sigma_is_paper,
		     NULL),
		CASE("pixel sigma from the data: not inflated by hand errors or outliers", test_pixel_sigma_estimate,
		     NULL),
		CASE("EIV vs paper over 40 trials at the paper's noise; sigma = spread", test_eiv_beats_paper, NULL),
		CASE("robust loss: 2 % outliers of 20 px do not drag the estimate", test_robust_loss, NULL),
		CASE("negative or NaN hand sigma refused", test_bad_options, NULL),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
