/* Unit tests of the single-point laser mode (issue 20): the ray model
 * (src/cell/point.c), the spot closed form and refinement
 * (src/solver/point_*.cpp) through include/lasercal/solver.h, and the
 * result's point-laser form (src/formats/result.c), on the paper's
 * simulated cell with its point laser (paper-sim-point). Noisy cases use
 * seeds derived from one base seed; LC_SEED=N replays with another. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lasercal/fisher.h"
#include "lasercal/model.h"
#include "lasercal/result.h"
#include "lasercal/solver.h"
#include "lasercal/synth.h"

#include "test_util.h"

/* -------------------------------------------------------------- data --- */

/* A full-noise dataset the closed forms' starts alone do not solve. */
#define FULL_NOISE_SEED 796

typedef struct spots {
	lc_cell truth;
	lc_synth_set set;
} spots;

/* paper-sim-point without distortion (as the paper's simulation), the
 * default plan (3 planes x 3 orientations x 10 poses), one spot per pose.
 * only_plane >= 0 keeps that plane's samples only. */
static void spots_make(const lc_synth_noise *noise, uint64_t seed, int only_plane, spots *d)
{
	assert_int_equal(lc_synth_cell("paper-sim-point", &d->truth), 0);
	lc_camera *k = &d->truth.camera;
	k->k1 = k->k2 = k->p1 = k->p2 = 0;
	lc_plan_shape po;
	lc_plan_shape_default(&po);
	lc_diag diag = { "" };
	if (lc_synth_plan(&d->truth, &po, &d->set, &diag) < 0)
		fail_msg("lc_synth_plan: %s", diag.msg);
	if (only_plane >= 0) {
		size_t m = 0;
		for (size_t i = 0; i < d->set.n; i++) {
			if (d->set.samples[i].plane == only_plane) { /* not observed yet: no points to free */
				lc_sample ts = d->set.samples[m];
				lc_rigid tt = d->set.truth[m];
				d->set.samples[m] = d->set.samples[i];
				d->set.truth[m++] = d->set.truth[i];
				d->set.samples[i] = ts;
				d->set.truth[i] = tt;
			}
		}
		d->set.n = m;
	}
	lc_synth_noise none = { 0, 0, 0 };
	if (lc_synth_observe(&d->truth, &d->set, LC_SYNTH_POINTS_PER_STRIPE, noise ? noise : &none, seed, &diag) < 0)
		fail_msg("lc_synth_observe: %s", diag.msg);
}

static lc_solver *solver_for(const spots *d, const lc_solver_options *base)
{
	lc_solver_options opt;
	if (base)
		opt = *base;
	else
		lc_solver_options_default(&opt);
	opt.image_width = d->truth.camera.width;
	opt.image_height = d->truth.camera.height;
	opt.laser = LC_LASER_POINT;
	lc_solver *s = lc_solver_create(&opt);
	assert_non_null(s);
	for (size_t i = 0; i < d->set.n; i++)
		if (lc_solver_add_sample(s, &d->set.samples[i]) < 0)
			fail_msg("add_sample %zu: %s", i, lc_solver_error(s));
	return s;
}

static double dist3(const double a[3], const double b[3])
{
	return sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]));
}

static double norm3(const double a[3])
{
	return sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
}

/* The largest relative error over every estimated quantity of a point cell. */
static double worst_rel(const lc_cell *e, const lc_cell *t)
{
	double w = 0;
	w = fmax(w, fabs(e->camera.fu / t->camera.fu - 1));
	w = fmax(w, fabs(e->camera.fv / t->camera.fv - 1));
	w = fmax(w, fabs(e->camera.u0 / t->camera.u0 - 1));
	w = fmax(w, fabs(e->camera.v0 / t->camera.v0 - 1));
	w = fmax(w, fabs(e->camera.skew - t->camera.skew));
	for (int i = 0; i < 9; i++)
		w = fmax(w, fabs(e->camera_in_base.R[i] - t->camera_in_base.R[i]));
	w = fmax(w, dist3(e->camera_in_base.t, t->camera_in_base.t) / norm3(t->camera_in_base.t));
	w = fmax(w, dist3(e->laser_point, t->laser_point) / norm3(t->laser_point));
	w = fmax(w, dist3(e->laser_dir, t->laser_dir));
	for (int p = 0; p < t->n_planes; p++)
		w = fmax(w, dist3(e->plane_a[p], t->plane_a[p]) / norm3(t->plane_a[p]));
	return w;
}

/* ------------------------------------------------------------- model --- */

/* The spot lies on the working plane and on the ray ahead of the laser; a
 * ray parallel to the plane and a plane behind the laser have no spot. */
static void test_spot_model(void **state)
{
	(void)state;
	lc_cell c;
	assert_int_equal(lc_synth_cell("paper-sim-point", &c), 0);
	assert_int_equal(c.laser, LC_LASER_POINT);
	assert_true(fabs(norm3(c.laser_dir) - 1) < 1e-12);
	assert_true(fabs(lc_vec3_dot(c.laser_point, c.laser_dir)) < 1e-9);
	/* the paper's ray (IV-A) after normalisation: direction and line unchanged */
	const double d0[3] = { 0.98, 0.02, -0.20 }, p0[3] = { 0, -19.90, 60.14 };
	double n0 = norm3(d0), cr[3], v[3];
	for (int i = 0; i < 3; i++)
		v[i] = p0[i] - c.laser_point[i];
	lc_vec3_cross(v, c.laser_dir, cr);
	assert_true(norm3(cr) < 1e-9);
	for (int i = 0; i < 3; i++)
		assert_true(fabs(c.laser_dir[i] - d0[i] / n0) < 1e-12);

	/* a pose looking down on plane 0 from the planner's plan */
	spots d;
	spots_make(NULL, 1, -1, &d);
	const lc_sample *s = &d.set.samples[0];
	double X[3], n[3], dd;
	assert_int_equal(lc_spot_base(&d.truth, s->plane, s->hand.R, s->hand.t, X), 0);
	assert_int_equal(lc_plane_from_a(d.truth.plane_a[s->plane], n, &dd), 0);
	assert_true(fabs(lc_vec3_dot(n, X) - dd) < 1e-9);
	double p[3], D[3];
	lc_mat3_apply(s->hand.R, d.truth.laser_point, p);
	lc_mat3_apply(s->hand.R, d.truth.laser_dir, D);
	for (int i = 0; i < 3; i++)
		v[i] = X[i] - p[i] - s->hand.t[i];
	lc_vec3_cross(v, D, cr);
	assert_true(norm3(cr) < 1e-9);
	assert_true(lc_vec3_dot(v, D) > 0);
	double uv[2];
	assert_int_equal(lc_spot_image_point(&d.truth, s->plane, s->hand.R, s->hand.t, 0, uv), 0);
	assert_true(fabs(uv[0] - s->points[0]) < 1e-9 && fabs(uv[1] - s->points[1]) < 1e-9);

	/* the same pose, the beam turned parallel to the plane: no spot */
	lc_cell par = d.truth;
	double nh[3];
	lc_mat3_apply_t(s->hand.R, n, nh);  /* the plane normal in the hand frame */
	lc_vec3_cross(nh, c.laser_dir, par.laser_dir);
	lc_point_ray_normalize(par.laser_point, par.laser_dir);
	assert_int_equal(lc_spot_base(&par, s->plane, s->hand.R, s->hand.t, X), LC_EDEGENERATE);
	/* reversed: the plane is behind the laser */
	lc_cell back = d.truth;
	for (int i = 0; i < 3; i++)
		back.laser_dir[i] = -back.laser_dir[i];
	assert_int_equal(lc_spot_base(&back, s->plane, s->hand.R, s->hand.t, X), LC_EDEGENERATE);
	/* a line cell has no ray */
	lc_cell line = d.truth;
	line.laser = LC_LASER_LINE;
	assert_int_equal(lc_spot_base(&line, s->plane, s->hand.R, s->hand.t, X), LC_EINVAL);
	lc_synth_free(&d.set);
}

/* ------------------------------------------------------- closed form --- */

/* Noise-free spots: the closed form recovers every parameter to 1e-8. */
static void test_closed_form_exact(void **state)
{
	(void)state;
	spots d;
	spots_make(NULL, 1, -1, &d);
	lc_solver *s = solver_for(&d, NULL);
	lc_cell cf;
	if (lc_solver_closed_form(s, 0, &cf) < 0)
		fail_msg("closed form: %s", lc_solver_error(s));
	double w = worst_rel(&cf, &d.truth);
	printf("noise-free closed form: worst relative error %.3g\n", w);
	assert_true(w < 1e-8);
	assert_int_equal(cf.laser, LC_LASER_POINT);
	assert_int_equal(cf.n_planes, d.truth.n_planes);
	lc_solver_free(s);
	lc_synth_free(&d.set);
}

/* One working plane cannot determine the cell: refused with the reason. */
static void test_closed_form_refuses_one_plane(void **state)
{
	(void)state;
	spots d;
	spots_make(NULL, 1, 0, &d);
	lc_solver *s = solver_for(&d, NULL);
	lc_cell cf;
	assert_int_equal(lc_solver_closed_form(s, 0, &cf), LC_EDEGENERATE);
	const char *why = lc_solver_error(s);
	printf("one plane: %s\n", why);
	assert_non_null(strstr(why, "plane"));
	lc_solver_free(s);
	lc_synth_free(&d.set);
}

/* A stripe (two points) is not a spot: add_sample refuses it. */
static void test_add_sample_refuses_stripe(void **state)
{
	(void)state;
	spots d;
	spots_make(NULL, 1, -1, &d);
	lc_solver_options opt;
	lc_solver_options_default(&opt);
	opt.laser = LC_LASER_POINT;
	lc_solver *s = lc_solver_create(&opt);
	lc_sample two = d.set.samples[0];
	double pts[4] = { 10, 20, 30, 40 };
	two.points = pts;
	two.n_points = 2;
	assert_int_equal(lc_solver_add_sample(s, &two), LC_EINVAL);
	assert_non_null(strstr(lc_solver_error(s), "spot"));
	lc_solver_free(s);
	lc_synth_free(&d.set);
}

/* -------------------------------------------------------- refinement --- */

/* Noisy trials against the truth: the refinement converges from the robust
 * start, improves on the closed form, and its sigmas describe its errors
 * (normalised errors of the camera position and the laser point have an RMS
 * near 1, not 0.3 or 3). */
static void test_refine_trials(void **state)
{
	(void)state;
	uint64_t base = seed_from_env(20261217);
	enum { TRIALS = 12 };
	/* a fifth of the paper's full noise (half and full noise: below and
	 * tools/bench/bench_point, doc/solver.md) */
	const lc_synth_noise noise = { 0.1, 0.1, 0.005 };
	double cf_t = 0, rf_t = 0, rf_fu = 0, cf_fu = 0, rf_p = 0, z2 = 0, pos_ms = 0, pos_var = 0;
	int nz = 0, ok = 0, failed = 0;
	for (int trial = 0; trial < TRIALS; trial++) {
		spots d;
		spots_make(&noise, base + (uint64_t)trial, -1, &d);
		lc_solver_options opt;
		lc_solver_options_default(&opt);
		opt.estimate_distortion = 0;  /* the paper's simulation: no distortion */
		lc_solver *s = solver_for(&d, &opt);
		lc_solution sol;
		memset(&sol, 0, sizeof sol);
		int rc = lc_solver_solve(s, &sol);
		if (rc < 0) { /* refused, never a silent bad result; counted below */
			printf("trial %d (seed %llu): %s\n", trial, (unsigned long long)(base + (uint64_t)trial),
			       lc_solver_error(s));
			assert_false(sol.converged);
			failed++;
			lc_solver_free(s);
			lc_synth_free(&d.set);
			continue;
		}
		assert_true(sol.converged);
		ok++;
		assert_int_equal(sol.refined.laser, LC_LASER_POINT);
		assert_int_equal(sol.points, d.set.n);
		cf_t += dist3(sol.closed_form.camera_in_base.t, d.truth.camera_in_base.t) / TRIALS;
		rf_t += dist3(sol.refined.camera_in_base.t, d.truth.camera_in_base.t) / TRIALS;
		cf_fu += fabs(sol.closed_form.camera.fu / d.truth.camera.fu - 1) / TRIALS;
		rf_fu += fabs(sol.refined.camera.fu / d.truth.camera.fu - 1) / TRIALS;
		rf_p += dist3(sol.refined.laser_point, d.truth.laser_point) / TRIALS;
		for (int i = 0; i < 3; i++) {
			double st = sol.sigma.camera_t[i], sp = sol.sigma.laser_point[i];
			assert_true(st > 0 && isfinite(st));
			z2 += pow((sol.refined.camera_in_base.t[i] - d.truth.camera_in_base.t[i]) / st, 2);
			nz++;
			if (sp > 1e-9) {
				z2 += pow((sol.refined.laser_point[i] - d.truth.laser_point[i]) / sp, 2);
				nz++;
			}
		}
		/* the predicted positioning error per plane (result sigma.positioning_mm)
		 * against the back-projection error through the truth */
		for (int p = 0; p < d.truth.n_planes; p++) {
			const double sp = sol.sigma.positioning_mm[p];
			assert_true(sp > 0 && isfinite(sp));
			pos_var += sp * sp;
			pos_ms += lc_positioning_ms(&sol.refined, &d.truth, p);
		}
		lc_solver_free(s);
		lc_synth_free(&d.set);
	}
	assert_true(ok > 0);
	const double pos_ratio = sqrt(pos_ms / pos_var);
	printf("positioning error RMS / predicted sigma over the planes: %.2f\n", pos_ratio);
	assert_true(pos_ratio > 0.5 && pos_ratio < 2.0);
	const double scale = (double)TRIALS / ok; /* means over the converged trials */
	cf_t *= scale, rf_t *= scale, cf_fu *= scale, rf_fu *= scale, rf_p *= scale;
	double zrms = sqrt(z2 / nz);
	printf("%d of %d trials converged\n", ok, TRIALS);
	/* measured: 20 of 20 converge at this noise (bench_point, doc/solver.md) */
	assert_true(failed <= 1);
	printf("%d trials at 0.1 px / 0.1 mm / 0.005 deg: camera position error %.3g mm closed form, %.3g mm "
	       "refined; fu %.3g %% -> %.3g %%; laser point %.3g mm; normalised error RMS %.2f\n",
	       TRIALS, cf_t, rf_t, 100 * cf_fu, 100 * rf_fu, rf_p, zrms);
	assert_true(rf_t < cf_t);
	assert_true(rf_fu < cf_fu);
	assert_true(rf_t < 5.0);
	assert_true(rf_fu < 0.01);
	assert_true(zrms > 0.5 && zrms < 2.0);
}

/* Half the paper's noise (0.5 px / 0.5 mm / 0.025 deg), where the start
 * before the pooled spot-map fit converged in 1 trial of 20: the robust start
 * brings nearly every trial to the minimum (bench_point: 20 of 20), and the
 * refinement beats the closed form it started from. */
static void test_refine_half_noise(void **state)
{
	(void)state;
	uint64_t base = seed_from_env(20261217) + 1000;
	enum { TRIALS = 5 };
	const lc_synth_noise noise = { 0.5, 0.5, 0.025 };
	int ok = 0, better = 0;
	double worst_fu = 0;
	for (int trial = 0; trial < TRIALS; trial++) {
		spots d;
		spots_make(&noise, base + (uint64_t)trial, -1, &d);
		lc_solver_options opt;
		lc_solver_options_default(&opt);
		opt.estimate_distortion = 0;
		opt.compute_covariance = 0;
		lc_solver *s = solver_for(&d, &opt);
		lc_solution sol;
		memset(&sol, 0, sizeof sol);
		if (lc_solver_solve(s, &sol) == 0 && sol.converged) {
			ok++;
			double fu = fabs(sol.refined.camera.fu / d.truth.camera.fu - 1);
			worst_fu = fmax(worst_fu, fu);
			better += dist3(sol.refined.camera_in_base.t, d.truth.camera_in_base.t) <
				  dist3(sol.closed_form.camera_in_base.t, d.truth.camera_in_base.t);
		} else {
			printf("trial %d (seed %llu): %s\n", trial, (unsigned long long)(base + (uint64_t)trial),
			       lc_solver_error(s));
		}
		lc_solver_free(s);
		lc_synth_free(&d.set);
	}
	printf("half noise: %d of %d converged, worst refined fu error %.3g %%, refined camera position better "
	       "than the closed form's in %d\n", ok, TRIALS, 100 * worst_fu, better);
	assert_true(ok >= TRIALS - 1);
	assert_int_equal(better, ok);
	assert_true(worst_fu < 0.03); /* median 0.53 %, sigma about 0.6 % (bench_point) */
}

/* The paper's full noise (1 px / 1 mm / 0.05 deg): a dataset whose closed
 * forms both refine to a local minimum (a working plane's tilt mirrored about
 * the line of sight, spot RMS about 30 px; before the wider start it was
 * refused) converges near the truth from the wider start
 * (src/solver/point_solve.cpp step 4). Seed fixed: the case is the point. */
static void test_full_noise_wider_start(void **state)
{
	(void)state;
	const lc_synth_noise noise = { 1, 1, 0.05 };
	spots d;
	spots_make(&noise, FULL_NOISE_SEED, -1, &d);
	lc_solver_options opt;
	lc_solver_options_default(&opt);
	opt.estimate_distortion = 0;
	opt.compute_covariance = 0;
	lc_solver *s = solver_for(&d, &opt);
	lc_solution sol;
	memset(&sol, 0, sizeof sol);
	const int rc = lc_solver_solve(s, &sol);
	const double fu = fabs(sol.refined.camera.fu / d.truth.camera.fu - 1);
	const double t = dist3(sol.refined.camera_in_base.t, d.truth.camera_in_base.t);
	printf("full noise, seed %d: rc %d (%s), start %s of %d, fu error %.3g %%, camera position error %.3g mm\n",
	       FULL_NOISE_SEED, rc, rc ? lc_solver_error(s) : "", sol.start, sol.starts_tried, 100 * fu, t);
	assert_int_equal(rc, 0);
	assert_true(sol.converged);
	assert_true(sol.starts_tried > 2); /* the closed forms' own starts did not do */
	assert_true(fu < 0.05);            /* median 1.1 % at this noise (bench_point) */
	assert_true(t < 25.0);             /* median 6 mm */
	lc_solver_free(s);
	lc_synth_free(&d.set);
}

/* ------------------------------------------------------------ result --- */

/* A point result is written with laser: point and the ray, and reads back
 * the same; the line form stays without a `laser` key. */
static void test_result_round_trip(void **state)
{
	(void)state;
	spots d;
	spots_make(NULL, 1, -1, &d);
	lc_solver *s = solver_for(&d, NULL);
	lc_solution sol;
	memset(&sol, 0, sizeof sol);
	if (lc_solver_solve(s, &sol) < 0)
		fail_msg("%s", lc_solver_error(s));
	char *dir = make_tmpdir("point");
	char path[1100];
	snprintf(path, sizeof path, "%s/result.yaml", dir);
	lc_diag diag = { "" };
	if (lc_result_write(path, &sol, 0, &diag) < 0)
		fail_msg("%s", diag.msg);
	FILE *f = fopen(path, "r");
	assert_non_null(f);
	char text[32768];
	size_t len = fread(text, 1, sizeof text - 1, f);
	fclose(f);
	text[len] = 0;
	assert_non_null(strstr(text, "\nlaser: point\n"));
	assert_non_null(strstr(text, "laser_in_hand:\n  point: ["));
	assert_non_null(strstr(text, "  direction: ["));
	lc_solution back;
	memset(&back, 0, sizeof back);
	if (lc_result_read(path, &back, &diag) < 0)
		fail_msg("%s", diag.msg);
	assert_int_equal(back.refined.laser, LC_LASER_POINT);
	assert_true(max_abs_diff(back.refined.laser_point, sol.refined.laser_point, 3) < 1e-9);
	assert_true(max_abs_diff(back.refined.laser_dir, sol.refined.laser_dir, 3) < 1e-12);
	assert_true(max_abs_diff(back.sigma.laser_point, sol.sigma.laser_point, 3) < 1e-12);
	assert_true(max_abs_diff(back.closed_form.laser_dir, sol.closed_form.laser_dir, 3) < 1e-12);
	assert_true(worst_rel(&back.refined, &d.truth) < 1e-6);
	rm_tree(dir);
	lc_solver_free(s);
	lc_synth_free(&d.set);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_spot_model),
		cmocka_unit_test(test_closed_form_exact),
		cmocka_unit_test(test_closed_form_refuses_one_plane),
		cmocka_unit_test(test_add_sample_refuses_stripe),
		cmocka_unit_test(test_refine_trials),
		cmocka_unit_test(test_refine_half_noise),
		cmocka_unit_test(test_full_noise_wider_start),
		cmocka_unit_test(test_result_round_trip),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
