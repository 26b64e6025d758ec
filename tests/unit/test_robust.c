/* The solve a real cell needs (issue 15), through lc_solver_solve with the
 * default options on synthetic datasets from src/sim/synth.c spoilt by
 * src/sim/spoil.c: wrong stripes found and left out, missing poses (start
 * poses too), a hopeless dataset refused, the hand-pose noise estimated, the
 * positioning sigma, point outliers trimmed. A handful of seeds on small
 * datasets: the many-seed studies are tools/bench/bench_robust.c. Fixed
 * seeds, printed; LC_SEED=N replays another. */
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
#include "lasercal/spoil.h"
#include "lasercal/synth.h"

#include "test_util.h"

static uint64_t test_seed;
static const lc_synth_noise kRealistic = { 0.3, 0.02, 0.005 };  /* px, mm, deg */

typedef struct data {
	lc_cell truth;
	lc_synth_set set;
	int *kind;
} data;

/* paper-sim, the default plan (90 poses), 40 points per stripe; spoilt when sp. */
static void make(const lc_synth_noise *noise, const lc_spoil_options *sp, uint64_t seed, data *d)
{
	assert_int_equal(lc_synth_cell("paper-sim", &d->truth), 0);
	lc_diag diag = { "" };
	if (lc_synth_plan(&d->truth, NULL, &d->set, &diag) < 0 ||
	    lc_synth_observe(&d->truth, &d->set, 40, noise, seed, &diag) < 0)
		fail_msg("synth: %s", diag.msg);
	d->kind = calloc(d->set.n, sizeof *d->kind);
	assert_non_null(d->kind);
	if (sp && lc_spoil_samples(&d->truth, &d->set, sp, seed, d->kind, NULL, &diag) < 0)
		fail_msg("spoil: %s", diag.msg);
}

static void release(data *d)
{
	lc_synth_free(&d->set);
	free(d->kind);
}

static int solve(const data *d, const lc_solver_options *o_in, lc_solution *sol, char *err, size_t err_len)
{
	lc_solver_options o;
	if (o_in)
		o = *o_in;
	else
		lc_solver_options_default(&o);
	o.image_width = d->truth.camera.width;
	o.image_height = d->truth.camera.height;
	lc_solver *s = lc_solver_create(&o);
	assert_non_null(s);
	for (size_t i = 0; i < d->set.n; i++) {
		if (lc_solver_add_sample(s, &d->set.samples[i]) < 0)
			fail_msg("sample %zu: %s", i, lc_solver_error(s));
	}
	int rc = lc_solver_solve(s, sol);
	snprintf(err, err_len, "%s", lc_solver_error(s));
	lc_solver_free(s);
	return rc;
}

static double pos_error(const lc_cell *est, const lc_cell *truth)
{
	double sum = 0;
	for (int p = 0; p < truth->n_planes; p++) {
		double m = NAN;
		assert_int_equal(lc_positioning_error(est, truth, p, &m, NULL), 0);
		sum += m / truth->n_planes;
	}
	return sum;
}

/* The targets of the issue for one spoilt dataset against its clean twin:
 * converged, every wrong sample rejected, at most 2 % of the good ones, the
 * positioning error within 1.25 x the clean one's + 0.01 mm. */
static void check_targets(const lc_spoil_options *sp, uint64_t seed, const char *what)
{
	data clean, bad;
	make(&kRealistic, NULL, seed, &clean);
	make(&kRealistic, sp, seed, &bad);
	lc_solution *s0 = calloc(1, sizeof *s0), *s = calloc(1, sizeof *s);
	char e0[512], e[512];
	assert_int_equal(solve(&clean, NULL, s0, e0, sizeof e0), 0);
	int rc = solve(&bad, NULL, s, e, sizeof e);
	size_t wrong = 0, found = 0, good = 0, lost = 0;
	char *rej = calloc(bad.set.n, 1);
	for (size_t i = 0; i < s->n_rejected; i++)
		rej[s->rejected[i].sample] = 1;
	for (size_t i = 0; i < bad.set.n; i++) {
		if (bad.kind[i]) {
			wrong++;
			found += rej[i];
		} else {
			good++;
			lost += rej[i];
		}
	}
	const double p0 = pos_error(&s0->refined, &clean.truth), p = rc == 0 ? pos_error(&s->refined, &bad.truth) : NAN;
	print_message("%s, seed %llu: rc %d (%s), %zu samples used, wrong %zu/%zu rejected, good lost %zu/%zu, "
		      "positioning %.4f mm (clean %.4f), hand noise estimated %.3g mm %.3g deg\n",
		      what, (unsigned long long)seed, rc, rc ? e : "ok", s->samples, found, wrong, lost, good, p, p0,
		      s->hand_sigma_est_mm, s->hand_sigma_est_deg);
	assert_int_equal(rc, 0);
	assert_true(s->converged);
	assert_int_equal(found, wrong);
	assert_true((double)lost <= 0.02 * (double)good);
	assert_int_equal(s->samples, bad.set.n - s->n_rejected);
	assert_true(p <= 1.25 * p0 + 0.01);
	free(rej);
	free(s0);
	free(s);
	release(&clean);
	release(&bad);
}

/* 2, 5 and 10 % wrong stripes of all four kinds (lines and curves
 * elsewhere, reflections, stripes of other poses). */
static void test_wrong_stripes(void **state)
{
	(void)state;
	const lc_spoil_options sp2 = { 0.02, 0, 0, 0, kRealistic.image_px };
	const lc_spoil_options sp5 = { 0.05, 0, 0, 0, kRealistic.image_px };
	const lc_spoil_options sp10 = { 0.10, 0, 0, 0, kRealistic.image_px };
	check_targets(&sp2, test_seed + 51, "2 % wrong");
	check_targets(&sp5, test_seed + 53, "5 % wrong");
	for (int k = 0; k < 3; k += 2)
		check_targets(&sp10, test_seed + 101 * (uint64_t)k, "10 % wrong");
}

/* 10 % wrong on the default seed + 101: an other-pose stripe in a group
 * with two more wrong ones left its group without a consensus the screening
 * could see; before the group was left out of the start for it, no start
 * refined to a sane solution. */
static void test_wrong_other_pose_group(void **state)
{
	(void)state;
	const lc_spoil_options sp10 = { 0.10, 0, 0, 0, kRealistic.image_px };
	check_targets(&sp10, test_seed + 101, "10 % wrong (a group with no consensus)");
}

/* 10 % of the poses missing, three start poses among them. */
static void test_missing_poses(void **state)
{
	(void)state;
	const lc_spoil_options sp = { 0, 0, 0.10, 3, kRealistic.image_px };
	check_targets(&sp, test_seed + 7, "10 % missing (3 start poses)");
}

static void test_wrong_and_missing(void **state)
{
	(void)state;
	const lc_spoil_options sp = { 0.10, 0, 0.10, 3, kRealistic.image_px };
	check_targets(&sp, test_seed + 13, "10 % wrong + 10 % missing");
}

/* 40 % wrong: no converged result, LC_ENOCONV (exit 1), a message that says
 * the samples are inconsistent and where to look. */
static void test_hopeless(void **state)
{
	(void)state;
	const lc_spoil_options sp = { 0.40, 0, 0, 0, kRealistic.image_px };
	for (int k = 0; k < 2; k++) {
		data d;
		make(&kRealistic, &sp, test_seed + 29 + (uint64_t)k, &d);
		lc_solution *s = calloc(1, sizeof *s);
		char e[512];
		int rc = solve(&d, NULL, s, e, sizeof e);
		print_message("40 %% wrong: rc %d, converged %d: %s\n", rc, s->converged, s->failure);
		assert_int_equal(rc, LC_ENOCONV);
		assert_false(s->converged);
		assert_true(strstr(s->failure, "overlay images") != NULL);
		assert_string_equal(s->failure, e);
		free(s);
		release(&d);
	}
}

/* No group has its start pose: the closed form takes the recorded poses as
 * they are and is exact on noise-free data; the solve converges. */
static void test_no_start_poses(void **state)
{
	(void)state;
	data d;
	make(&(lc_synth_noise){ 0, 0, 0 }, NULL, test_seed, &d);
	size_t k = 0;
	for (size_t i = 0; i < d.set.n; i++) {
		if (d.set.samples[i].direction < 0) {
			free(d.set.samples[i].points);
			continue;
		}
		d.set.truth[k] = d.set.truth[i];
		d.set.samples[k++] = d.set.samples[i];
	}
	d.set.n = k;
	lc_solver_options o;
	lc_solver_options_default(&o);
	o.image_width = d.truth.camera.width, o.image_height = d.truth.camera.height;
	lc_solver *s = lc_solver_create(&o);
	for (size_t i = 0; i < d.set.n; i++) {
		assert_int_equal(lc_solver_add_sample(s, &d.set.samples[i]), 0);
	}
	lc_cell cf;
	assert_int_equal(lc_solver_closed_form(s, 0, &cf), 0);
	const double fu_err = fabs(cf.camera.fu / d.truth.camera.fu - 1);
	double dt = 0;
	for (int i = 0; i < 3; i++)
		dt += pow(cf.camera_in_base.t[i] - d.truth.camera_in_base.t[i], 2);
	print_message("no start poses (%zu samples): closed form fu rel error %.2e, t_BC error %.2e mm\n", d.set.n, fu_err,
		      sqrt(dt));
	assert_true(fu_err < 1e-6 && sqrt(dt) < 1e-4);
	lc_solver_free(s);
	lc_solution *sol = calloc(1, sizeof *sol);
	char e[512];
	assert_int_equal(solve(&d, NULL, sol, e, sizeof e), 0);
	assert_true(sol->converged);
	assert_true(pos_error(&sol->refined, &d.truth) < 1e-4);
	free(sol);
	release(&d);
}

/* The hand-pose noise is estimated (not told) and used; the positioning
 * sigma agrees with the Cramer-Rao bound of the true noise at the truth;
 * a configured noise wins. */
static void test_noise_estimated(void **state)
{
	(void)state;
	const lc_synth_noise nz = { 0.2, 0.1, 0.01 };
	data d;
	make(&nz, NULL, test_seed + 3, &d);
	lc_solution *s = calloc(1, sizeof *s);
	char e[512];
	assert_int_equal(solve(&d, NULL, s, e, sizeof e), 0);
	const lc_sample *in = d.set.samples;
	lc_noise_model nm = { nz.image_px, nz.hand_mm, nz.hand_deg };
	lc_solver_options o;
	lc_solver_options_default(&o);
	o.image_width = 640, o.image_height = 480;
	lc_prediction pr;
	lc_diag diag = { "" };
	assert_int_equal(lc_predict_samples(&d.truth, in, d.set.n, &nm, &o, &pr, &diag), 0);
	print_message("noise 0.2 px 0.1 mm 0.01 deg: estimated %.3g mm %.3g deg, used %.3g mm %.3g deg (%s), pixel %.3g px;"
		      " positioning sigma %.4f %.4f %.4f mm, bound %.4f %.4f %.4f mm\n",
		      s->hand_sigma_est_mm, s->hand_sigma_est_deg, s->hand_sigma_mm, s->hand_sigma_deg, s->estimator,
		      s->pixel_sigma, s->sigma.positioning_mm[0], s->sigma.positioning_mm[1], s->sigma.positioning_mm[2],
		      pr.positioning_mm[0], pr.positioning_mm[1], pr.positioning_mm[2]);
	assert_string_equal(s->estimator, "eiv");
	assert_int_equal(s->hand_sigma_source, 2);
	/* the line variance they imply matters, not the split (weakly determined) */
	const double k = 3;  /* mm per deg: a hand rotation shifts the laser plane over a lever of ~170 mm */
	const double total = hypot(s->hand_sigma_est_mm, k * s->hand_sigma_est_deg), want = hypot(0.1, k * 0.01);
	assert_true(total > want / 1.6 && total < want * 1.6);
	for (int p = 0; p < 3; p++) {
		const double r = s->sigma.positioning_mm[p] / pr.positioning_mm[p];
		assert_true(r > 0.7 && r < 1.4);
	}
	/* configured wins */
	lc_solver_options_default(&o);
	o.hand_sigma_mm = 0.05, o.hand_sigma_deg = 0.02;
	assert_int_equal(solve(&d, &o, s, e, sizeof e), 0);
	assert_int_equal(s->hand_sigma_source, 1);
	assert_true(s->hand_sigma_mm == 0.05 && s->hand_sigma_deg == 0.02);
	free(s);
	release(&d);
}

/* Honest sigmas without being told the noise: over a few datasets at two
 * noise levels, the RMS of error / sigma of the positioning, the camera
 * translation, the laser and the planes (loose bounds: few trials; the
 * tables over many are bench_robust's). LASERCAL_SAN_QUICK=1: fewer. */
static void test_sigma_honest(void **state)
{
	(void)state;
	static const lc_synth_noise levels[] = { { 0.1, 0.02, 0.005 }, { 0.5, 0.3, 0.02 } };
	const char *quick = getenv("LASERCAL_SAN_QUICK");
	const int trials = quick && *quick == '1' ? 2 : 4;
	enum { POS, CAM_T, LASER, PLANES, NG };
	static const char *const names[NG] = { "positioning", "camera t", "laser a", "planes a" };
	double z2[NG] = { 0 };
	int cnt[NG] = { 0 };
	lc_solution *s = calloc(1, sizeof *s);
	for (size_t l = 0; l < sizeof levels / sizeof levels[0]; l++)
		for (int t = 0; t < trials; t++) {
			data d;
			make(&levels[l], NULL, test_seed + 100 + 17 * (uint64_t)t + 1000 * l, &d);
			char e[512];
			assert_int_equal(solve(&d, NULL, s, e, sizeof e), 0);
			const lc_cell *tr = &d.truth, *x = &s->refined;
			for (int i = 0; i < 3; i++) {
				z2[CAM_T] += pow((x->camera_in_base.t[i] - tr->camera_in_base.t[i]) / s->sigma.camera_t[i], 2);
				z2[LASER] += pow((x->laser_a[i] - tr->laser_a[i]) / s->sigma.laser_a[i], 2);
				cnt[CAM_T]++, cnt[LASER]++;
				for (int p = 0; p < tr->n_planes; p++, cnt[PLANES]++)
					z2[PLANES] += pow((x->plane_a[p][i] - tr->plane_a[p][i]) / s->sigma.plane_a[p][i], 2);
			}
			for (int p = 0; p < tr->n_planes; p++, cnt[POS]++)
				z2[POS] += lc_positioning_ms(x, tr, p) / pow(s->sigma.positioning_mm[p], 2);
			release(&d);
		}
	for (int g = 0; g < NG; g++) {
		const double r = sqrt(z2[g] / cnt[g]);
		print_message("%d datasets: RMS error/sigma %-12s %.3f\n", 2 * trials, names[g], r);
		assert_true(r > 0.5 && r < 1.8);
	}
	free(s);
}

/* Exact hand poses: the estimate is negligible, the paper's estimator is
 * used and nothing is rejected. */
static void test_exact_hand(void **state)
{
	(void)state;
	data d;
	make(&(lc_synth_noise){ 0.3, 0, 0 }, NULL, test_seed + 5, &d);
	lc_solution *s = calloc(1, sizeof *s);
	char e[512];
	assert_int_equal(solve(&d, NULL, s, e, sizeof e), 0);
	print_message("exact hand poses: estimator %s, hand %g mm %g deg (estimated %.3g mm %.3g deg), %zu rejected\n",
		      s->estimator, s->hand_sigma_mm, s->hand_sigma_deg, s->hand_sigma_est_mm, s->hand_sigma_est_deg,
		      s->n_rejected);
	assert_int_equal(s->n_rejected, 0);
	assert_true(s->hand_sigma_est_mm < 0.01 && s->hand_sigma_est_deg < 0.002);
	free(s);
	release(&d);
}

/* 2 % of the points moved 20 px: they are trimmed as off their stripe's
 * curve, no sample is lost, and the estimate stays with the clean one. */
static void test_point_outliers(void **state)
{
	(void)state;
	data d;
	make(&kRealistic, NULL, test_seed + 9, &d);
	lc_solution *clean = calloc(1, sizeof *clean), *s = calloc(1, sizeof *s);
	char e[512];
	assert_int_equal(solve(&d, NULL, clean, e, sizeof e), 0);
	lc_rng rng;
	lc_rng_seed(&rng, test_seed + 10);
	size_t moved = 0;
	for (size_t i = 0; i < d.set.n; i++)
		for (size_t j = 0; j < d.set.samples[i].n_points; j++)
			if (lc_rng_uniform(&rng) < 0.02) {
				double a = 2 * M_PI * lc_rng_uniform(&rng);
				d.set.samples[i].points[2 * j] += 20 * cos(a);
				d.set.samples[i].points[2 * j + 1] += 20 * sin(a);
				moved++;
			}
	assert_int_equal(solve(&d, NULL, s, e, sizeof e), 0);
	const double p0 = pos_error(&clean->refined, &d.truth), p = pos_error(&s->refined, &d.truth);
	print_message("%zu points moved 20 px: %zu trimmed, %zu samples rejected, positioning %.4f mm (clean %.4f)\n",
		      moved, s->points_trimmed, s->n_rejected, p, p0);
	assert_true(s->points_trimmed >= moved * 9 / 10 && s->points_trimmed <= moved + d.set.n / 10);
	assert_int_equal(s->n_rejected, 0);
	assert_true(p <= 1.25 * p0 + 0.01);
	free(clean);
	free(s);
	release(&d);
}

/* --keep-all (reject_outliers 0): every sample is used, nothing tested. */
static void test_keep_all(void **state)
{
	(void)state;
	const lc_spoil_options sp = { 0.05, 1u << LC_SPOIL_LINE, 0, 0, kRealistic.image_px };
	data d;
	make(&kRealistic, &sp, test_seed + 17, &d);
	lc_solver_options o;
	lc_solver_options_default(&o);
	o.reject_outliers = 0;
	lc_solution *s = calloc(1, sizeof *s);
	char e[512];
	int rc = solve(&d, &o, s, e, sizeof e);
	print_message("5 %% wrong lines, every sample kept: rc %d, rms %.3g px, %zu samples\n", rc, s->rms_px, s->samples);
	assert_int_equal(s->n_rejected, 0);
	assert_int_equal(s->samples, d.set.n);
	free(s);
	release(&d);
}

int main(void)
{
	test_seed = seed_from_env(20261215);
	printf("test_robust: seed %llu (LC_SEED=N replays another)\n", (unsigned long long)test_seed);
	lc_log_level = LC_LOG_WARN;
	const struct CMUnitTest tests[] = {
		CASE("2 / 5 / 10 % wrong stripes: all rejected, positioning within 1.25x + 0.01 mm of clean", test_wrong_stripes, NULL),
		CASE("10 % wrong, a group with no consensus (seed + 101)", test_wrong_other_pose_group, NULL),
		CASE("10 % missing poses incl. 3 start poses: converges within the target", test_missing_poses, NULL),
		CASE("10 % wrong + 10 % missing: within the targets", test_wrong_and_missing, NULL),
		CASE("40 % wrong: not converged, LC_ENOCONV, says what is wrong", test_hopeless, NULL),
		CASE("no start poses at all: closed form exact, solve converges", test_no_start_poses, NULL),
		CASE("hand noise estimated and used; positioning sigma = bound; configured wins", test_noise_estimated, NULL),
		CASE("sigmas honest at noise levels not told (few datasets)", test_sigma_honest, NULL),
		CASE("exact hand poses: estimate negligible, nothing rejected", test_exact_hand, NULL),
		CASE("2 % point outliers of 20 px: trimmed, no sample lost", test_point_outliers, NULL),
		CASE("reject_outliers 0: every sample used", test_keep_all, NULL),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
