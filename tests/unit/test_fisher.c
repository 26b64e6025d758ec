/* The Cramer-Rao prediction (include/lasercal/fisher.h): degenerate plans are
 * refused naming the combination they cannot determine, the paper's plan is
 * accepted, and the predicted standard deviations agree with the spread of
 * the solver's estimates over many synthetic trials (within 30 %). Seeds are
 * printed; LC_SEED=N replays, LC_FISHER_TRIALS=N changes the trial count. */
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
#include "lasercal/fisher.h"
#include "lasercal/log.h"
#include "lasercal/solver.h"
#include "lasercal/synth.h"
#include "test_util.h"

/* Noise-free samples of the paper's motion shape on a named cell. */
static void make_samples(const char *cell, const lc_plan_shape *po, lc_cell *truth, lc_synth_set *d)
{
	lc_diag diag = { "" };
	assert_int_equal(lc_synth_cell(cell, truth), 0);
	if (lc_synth_plan(truth, po, d, &diag) < 0 ||
	    lc_synth_observe(truth, d, LC_SYNTH_POINTS_PER_STRIPE, NULL, 0, &diag) < 0)
		fail_msg("%s: synthetic data: %s", cell, diag.msg);
}

static int predict(const lc_cell *truth, const lc_sample *smp, size_t n, const lc_noise_model *nm,
		   lc_prediction *pr, lc_diag *diag)
{
	return lc_predict_samples(truth, smp, n, nm, NULL, pr, diag);
}

static const lc_noise_model paper_noise = { 1.0, 1.0, 0.05 };

static void test_default_plan_accepted(void **state)
{
	(void)state;
	lc_plan_shape po;
	lc_plan_shape_default(&po);
	lc_cell truth;
	lc_synth_set d;
	make_samples("paper-sim", &po, &truth, &d);
	const lc_sample *smp = d.samples;
	const size_t n = d.n;
	lc_prediction pr;
	lc_diag diag = { "" };
	int rc = predict(&truth, smp, n, &paper_noise, &pr, &diag);
	print_message("default plan: rc %d rcond %.3g rank %d/%d weakest %s\n", rc, pr.rcond, pr.rank,
		      pr.n_params, pr.weak);
	assert_int_equal(rc, 0);
	assert_int_equal(pr.rank, pr.n_params);
	assert_int_equal(pr.n_planes, 3);
	lc_prediction_print(stderr, &pr);
	assert_true(pr.sigma.fu > 0 && isfinite(pr.sigma.fu));
	for (int p = 0; p < 3; p++)
		assert_true(pr.positioning_mm[p] > 0 && isfinite(pr.positioning_mm[p]));

	/* hand noise can only lose information */
	lc_noise_model px_only = { 1.0, 0, 0 };
	lc_prediction p0;
	assert_int_equal(predict(&truth, smp, n, &px_only, &p0, &diag), 0);
	print_message("fu bound: %.3g px with pixel noise only, %.3g px with the paper's noise\n", p0.sigma.fu,
		      pr.sigma.fu);
	assert_true(p0.sigma.fu < pr.sigma.fu);
	assert_true(p0.positioning_mm[0] < pr.positioning_mm[0]);
	/* the bound scales with the pixel noise when the hand is exact */
	lc_noise_model px2 = { 2.0, 0, 0 };
	lc_prediction p2;
	assert_int_equal(predict(&truth, smp, n, &px2, &p2, &diag), 0);
	assert_float_equal(p2.sigma.fu / p0.sigma.fu, 2.0, 1e-6);
	lc_synth_free(&d);
}

/* A degenerate plan is refused with LC_EDEGENERATE and a weakest combination
 * that mentions each of `expect` (NULL-terminated). */
static void expect_refused(const char *what, const lc_cell *truth, const lc_sample *smp, size_t n,
			   const char *const *expect)
{
	lc_prediction pr;
	lc_diag diag = { "" };
	int rc = predict(truth, smp, n, &paper_noise, &pr, &diag);
	print_message("%s: rc %d rcond %.3g rank %d/%d: %s\n", what, rc, pr.rcond, pr.rank, pr.n_params,
		      rc < 0 ? diag.msg : pr.weak);
	assert_int_equal(rc, LC_EDEGENERATE);
	assert_non_null(strstr(diag.msg, pr.weak));
	for (const char *const *e = expect; *e; e++)
		if (!strstr(pr.weak, *e))
			fail_msg("%s: the weakest combination '%s' does not name '%s'", what, pr.weak, *e);
}

enum { PLAIN, PARALLEL, SINGLE_PLANE };

/* The paper's plan on paper-sim with `groups` orientations and `directions`
 * translation directions, changed as `variant` says, must be refused naming
 * every string of `want`. */
static void refused_case(const char *what, int groups, int directions, int variant, const char *const *want)
{
	lc_plan_shape po;
	lc_plan_shape_default(&po);
	po.groups = groups;
	po.directions = directions;
	lc_cell truth;
	lc_synth_set d;
	make_samples("paper-sim", &po, &truth, &d);
	lc_sample *smp = d.samples;
	const size_t n = d.n;
	size_t kept = 0;
	if (variant == PARALLEL) {
		/* every pose of a plane keeps the hand orientation of the plane's
		 * first group (all stripes of a plane parallel); poses whose stripe
		 * then leaves the view are dropped */
		for (size_t i = 0; i < n; i++) {
			size_t first = i;
			while (first > 0 && smp[first - 1].plane == smp[i].plane)
				first--;
			lc_sample x = smp[i];
			lc_rigid x_truth;
			memcpy(x.hand.R, smp[first].hand.R, sizeof x.hand.R);
			x.points = NULL;
			lc_synth_set one = { &x, &x_truth, 1 };
			lc_diag diag = { "" };
			const int in_view = lc_synth_observe(&truth, &one, LC_SYNTH_POINTS_PER_STRIPE, NULL, 0, &diag) == 0;
			free(smp[i].points);
			smp[i].points = NULL;
			if (in_view)
				smp[kept++] = x;
			else
				free(x.points);
		}
		print_message("parallel stripes: %zu of %zu poses in view\n", kept, n);
		assert_true(kept > n / 3);
	} else if (variant == SINGLE_PLANE) {
		while (kept < n && smp[kept].plane == 0)
			kept++;
		for (size_t i = kept; i < n; i++)
			free(smp[i].points);
	} else {
		kept = n;
	}
	expect_refused(what, &truth, smp, kept, want);
	d.n = kept;
	lc_synth_free(&d);
}

static void test_one_orientation_refused(void **state)
{
	(void)state;
	static const char *const want[] = { "plane", "camera t_", NULL };
	refused_case("one orientation per plane", 1, 3, PLAIN, want);
}

static void test_parallel_stripes_refused(void **state)
{
	(void)state;
	static const char *const want[] = { "camera t_", NULL };
	refused_case("parallel stripes", 3, 3, PARALLEL, want);
}

static void test_one_direction_refused(void **state)
{
	(void)state;
	static const char *const want[] = { "laser normal", "laser offset", NULL };
	refused_case("translations along one direction", 3, 1, PLAIN, want);
}

static void test_single_plane_refused(void **state)
{
	(void)state;
	static const char *const want[] = { "plane 0 offset", "camera t_", NULL };
	refused_case("a single plane", 3, 3, SINGLE_PLANE, want);
}

/* Contract parameters as a flat list, for the spread over trials. */
enum { N_VALS = 9 + 3 + 3 + 3 + 3 * 3 };
static void cell_values(const lc_cell *c, double *v)
{
	const lc_camera *k = &c->camera;
	const double kk[9] = { k->fu, k->fv, k->skew, k->u0, k->v0, k->k1, k->k2, k->p1, k->p2 };
	memcpy(v, kk, sizeof kk);
	lc_rot_to_zyx_deg(c->camera_in_base.R, v + 9);
	memcpy(v + 12, c->camera_in_base.t, 3 * sizeof *v);
	memcpy(v + 15, c->laser_a, 3 * sizeof *v);
	for (int p = 0; p < 3; p++)
		memcpy(v + 18 + 3 * p, c->plane_a[p], 3 * sizeof *v);
}

static void sigma_values(const lc_cell_sigma *s, double *v)
{
	const double kk[9] = { s->fu, s->fv, s->skew, s->u0, s->v0, s->k1, s->k2, s->p1, s->p2 };
	memcpy(v, kk, sizeof kk);
	memcpy(v + 9, s->camera_zyx_deg, 3 * sizeof *v);
	memcpy(v + 12, s->camera_t, 3 * sizeof *v);
	memcpy(v + 15, s->laser_a, 3 * sizeof *v);
	for (int p = 0; p < 3; p++)
		memcpy(v + 18 + 3 * p, s->plane_a[p], 3 * sizeof *v);
}

static const char *const value_names[N_VALS] = {
	"fu", "fv", "skew", "u0", "v0", "k1", "k2", "p1", "p2", "camera theta", "camera phi", "camera varphi",
	"camera t_x", "camera t_y", "camera t_z", "laser a_x", "laser a_y", "laser a_z", "plane 0 a_x",
	"plane 0 a_y", "plane 0 a_z", "plane 1 a_x", "plane 1 a_y", "plane 1 a_z", "plane 2 a_x",
	"plane 2 a_y", "plane 2 a_z",
};

/* Predicted standard deviations against the spread of lc_solver_solve over
 * trials of noise nm, the solver told the hand sigmas (0, 0: the paper's
 * estimator, efficient with pixel noise only; else errors-in-variables). */
static void prediction_matches_spread(const lc_noise_model nm)
{
	const uint64_t seed = seed_from_env(20261213);
	const char *tr = getenv("LC_FISHER_TRIALS");
	const int trials = tr && *tr ? atoi(tr) : 100;
	print_message("seed %llu, %d trials (LC_SEED, LC_FISHER_TRIALS to change)\n", (unsigned long long)seed,
		      trials);
	lc_plan_shape po;
	lc_plan_shape_default(&po);
	lc_cell truth;
	lc_synth_set d;
	make_samples("paper-sim", &po, &truth, &d);
	const lc_sample *smp = d.samples;
	const size_t n = d.n;
	print_message("noise %.3g px, hand %.3g mm, %.3g deg\n", nm.pixel_sigma, nm.hand_sigma_mm, nm.hand_sigma_deg);
	lc_prediction pr;
	lc_diag diag = { "" };
	assert_int_equal(predict(&truth, smp, n, &nm, &pr, &diag), 0);
	double want[N_VALS], tv[N_VALS], sum[N_VALS] = { 0 }, sum2[N_VALS] = { 0 }, pos[3] = { 0 };
	sigma_values(&pr.sigma, want);
	cell_values(&truth, tv);
	const lc_synth_noise noise = { nm.pixel_sigma, nm.hand_sigma_mm, nm.hand_sigma_deg };
	int converged = 0;
	for (int t = 0; t < trials; t++) {
		if (lc_synth_observe(&truth, &d, LC_SYNTH_POINTS_PER_STRIPE, &noise, seed + (uint64_t)t, &diag) < 0)
			fail_msg("trial %d: %s", t, diag.msg);
		lc_solver_options opt;
		lc_solver_options_default(&opt);
		opt.image_width = truth.camera.width;
		opt.image_height = truth.camera.height;
		opt.compute_covariance = 0;
		opt.hand_sigma_mm = nm.hand_sigma_mm;
		opt.hand_sigma_deg = nm.hand_sigma_deg;
		opt.pixel_sigma = nm.pixel_sigma;
		lc_solver *s = lc_solver_create(&opt);
		assert_non_null(s);
		for (size_t i = 0; i < n; i++)
			assert_int_equal(lc_solver_add_sample(s, &smp[i]), 0);
		lc_solution sol;
		int rc = lc_solver_solve(s, &sol);
		if (rc < 0 || !sol.converged)
			fail_msg("trial %d (seed %llu) did not converge: %s", t, (unsigned long long)(seed + t),
				 lc_solver_error(s));
		lc_solver_free(s);
		converged++;
		double v[N_VALS];
		cell_values(&sol.refined, v);
		for (int i = 0; i < N_VALS; i++) {
			double e = v[i] - tv[i];
			if (i >= 9 && i < 12)
				e = remainder(e, 360.0);
			sum[i] += e;
			sum2[i] += e * e;
		}
		for (int p = 0; p < 3; p++)
			pos[p] += lc_positioning_ms(&sol.refined, &truth, p);
	}
	int bad = 0;
	print_message("%-14s %12s %12s %12s %7s\n", "parameter", "predicted", "measured", "bias", "ratio");
	for (int i = 0; i < N_VALS; i++) {
		const double mean = sum[i] / trials;
		const double sd = sqrt(fmax(0, sum2[i] / trials - mean * mean) * trials / (trials - 1));
		const double ratio = want[i] / sd;
		const int ok = ratio > 1 / 1.3 && ratio < 1.3;
		print_message("%-14s %12.4g %12.4g %12.4g %7.3f%s\n", value_names[i], want[i], sd, mean, ratio,
			      ok ? "" : "  <- outside 30 %");
		bad += !ok;
	}
	for (int p = 0; p < 3; p++) {
		const double meas = sqrt(pos[p] / trials), ratio = pr.positioning_mm[p] / meas;
		const int ok = ratio > 1 / 1.3 && ratio < 1.3;
		print_message("plane %d position %9.4g %12.4g %12s %7.3f%s (RMS mm)\n", p, pr.positioning_mm[p], meas,
			      "", ratio, ok ? "" : "  <- outside 30 %");
		bad += !ok;
	}
	print_message("%d of %d trials converged\n", converged, trials);
	assert_int_equal(bad, 0);
	lc_synth_free(&d);
}

static void test_prediction_matches_spread_pixel_noise(void **state)
{
	(void)state;
	prediction_matches_spread((lc_noise_model){ 1.0, 0, 0 });
}

/* The paper's noise: the hand-pose errors dominate; the errors-in-variables
 * estimator should reach the bound. */
static void test_prediction_matches_spread_paper_noise(void **state)
{
	(void)state;
	prediction_matches_spread((lc_noise_model){ 1.0, 1.0, 0.05 });
}

int main(void)
{
	lc_log_level = LC_LOG_ERR;
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_default_plan_accepted),
		cmocka_unit_test(test_one_orientation_refused),
		cmocka_unit_test(test_parallel_stripes_refused),
		cmocka_unit_test(test_one_direction_refused),
		cmocka_unit_test(test_single_plane_refused),
		cmocka_unit_test(test_prediction_matches_spread_pixel_noise),
		cmocka_unit_test(test_prediction_matches_spread_paper_noise),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
