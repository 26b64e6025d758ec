/* Unit tests of the refinement (src/solver/refine.cpp) and the robust solve
 * (src/solver/solve.cpp), on synthetic data from src/sim/synth.c. Random cases
 * print their seed; LC_SEED=N replays them. */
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
#include "solver/solve_internal.h"

#include "test_cell_params.h"
#include "test_util.h"

static uint64_t test_seed;

/* ------------------------------------------------------------ data --- */

typedef struct dataset {
	lc_synth_set set;
	lc_sample *in; /* set.samples: the solver's input as they are */
	size_t n;
} dataset;

static void dataset_use(dataset *d)
{
	d->in = d->set.samples;
	d->n = d->set.n;
}

static void dataset_make(const lc_cell *truth, int steps, double step_mm, int points,
			 const lc_synth_noise *noise, uint64_t seed, dataset *d)
{
	lc_plan_shape po;
	lc_plan_shape_default(&po);
	po.steps = steps;
	po.step_mm = step_mm;
	lc_diag diag = { "" };
	int rc = lc_synth_plan(truth, &po, &d->set, &diag);
	if (rc < 0)
		fail_msg("lc_synth_plan: %s", diag.msg);
	lc_synth_noise none = { 0, 0, 0 };
	rc = lc_synth_observe(truth, &d->set, points, noise ? noise : &none, seed, &diag);
	if (rc < 0)
		fail_msg("lc_synth_observe: %s", diag.msg);
	dataset_use(d);
}

static void dataset_free(dataset *d)
{
	lc_synth_free(&d->set);
}

static void cell_named(const char *name, lc_cell *c)
{
	assert_int_equal(lc_synth_cell(name, c), 0);
}

/* ---------------------------------------------------- comparisons --- */

/* Largest error of any parameter, each relative to its natural scale:
 * intrinsics in px relative to fu, distortion absolute, rotation entries,
 * translations and plane vectors relative to the vector's length. */
typedef struct cell_err {
	double intr, dist, rot, t, laser, plane;
} cell_err;

static double vdiff(const double *a, const double *b, int n)
{
	double s = 0;
	for (int i = 0; i < n; i++)
		s += (a[i] - b[i]) * (a[i] - b[i]);
	return sqrt(s);
}

static double vlen(const double *a, int n)
{
	double s = 0;
	for (int i = 0; i < n; i++)
		s += a[i] * a[i];
	return sqrt(s);
}

static cell_err compare(const lc_cell *est, const lc_cell *tr)
{
	const lc_camera *a = &est->camera, *b = &tr->camera;
	cell_err e = { 0, 0, 0, 0, 0, 0 };
	double ia[5] = { a->fu, a->fv, a->skew * a->fu, a->u0, a->v0 };
	double ib[5] = { b->fu, b->fv, b->skew * b->fu, b->u0, b->v0 };
	e.intr = vdiff(ia, ib, 5) / b->fu;
	double da[4] = { a->k1, a->k2, a->p1, a->p2 }, db[4] = { b->k1, b->k2, b->p1, b->p2 };
	e.dist = vdiff(da, db, 4);
	e.rot = vdiff(est->camera_in_base.R, tr->camera_in_base.R, 9);
	e.t = vdiff(est->camera_in_base.t, tr->camera_in_base.t, 3) / vlen(tr->camera_in_base.t, 3);
	e.laser = vdiff(est->laser_a, tr->laser_a, 3) / vlen(tr->laser_a, 3);
	for (int p = 0; p < tr->n_planes; p++) {
		double r = vdiff(est->plane_a[p], tr->plane_a[p], 3) / vlen(tr->plane_a[p], 3);
		if (r > e.plane || isnan(r))
			e.plane = isnan(r) ? INFINITY : r;
	}
	return e;
}

static double err_max(cell_err e)
{
	double v[6] = { e.intr, e.dist, e.rot, e.t, e.laser, e.plane }, m = 0;
	for (int i = 0; i < 6; i++)
		if (v[i] > m || isnan(v[i]))
			m = isnan(v[i]) ? INFINITY : v[i];
	return m;
}

static void print_err(const char *what, cell_err e)
{
	printf("  %-28s intr %.2e  dist %.2e  rot %.2e  t %.2e  laser %.2e  planes %.2e\n", what, e.intr,
	       e.dist, e.rot, e.t, e.laser, e.plane);
}

/* The truth moved by a typical closed-form error. */
static void perturb(const lc_cell *tr, lc_cell *c)
{
	*c = *tr;
	c->camera.fu *= 1.03;
	c->camera.fv *= 0.98;
	c->camera.u0 += 6;
	c->camera.v0 -= 4;
	c->camera.skew += 0.002;
	c->camera.k1 *= 0.8;
	c->camera.k2 *= 0.5;
	c->camera.p1 += 0.002;
	c->camera.p2 -= 0.002;
	double axis[3] = { 0.3, -1, 0.5 }, dR[9];
	lc_rot_axis_angle_deg(axis, 1.0, dR);
	lc_mat3_mul(dR, tr->camera_in_base.R, c->camera_in_base.R);
	c->camera_in_base.t[0] += 10;
	c->camera_in_base.t[1] -= 6;
	c->camera_in_base.t[2] += 8;
	c->laser_a[0] += 1;
	c->laser_a[2] -= 2;
	for (int p = 0; p < c->n_planes; p++) {
		c->plane_a[p][0] += 3;
		c->plane_a[p][1] -= 2;
		c->plane_a[p][2] += 5;
	}
}

/* ------------------------------------- noise-free recovery from near --- */

typedef struct recover_case {
	const char *cell;
	int set_dist; /* 1: replace the cell's distortion by k1..p2 below */
	double k1, k2, p1, p2;
	int steps;
	double step_mm;
} recover_case;

static void test_recover_noise_free(void **state)
{
	const recover_case *rc = *state;
	lc_cell tr, start;
	cell_named(rc->cell, &tr);
	if (rc->set_dist) {
		tr.camera.k1 = rc->k1, tr.camera.k2 = rc->k2, tr.camera.p1 = rc->p1, tr.camera.p2 = rc->p2;
	}
	dataset d;
	dataset_make(&tr, rc->steps, rc->step_mm, 60, NULL, test_seed, &d);
	perturb(&tr, &start);
	lc_refine_test_options o = { .max_iterations = 100, .estimate_distortion = 1,
				     .compute_covariance = 0, .max_points_per_sample = 0 };
	lc_solution sol;
	char err[256] = "";
	int r = lc_refine_test_run(d.in, d.n, tr.camera.width, tr.camera.height, &start, &o, &sol, err,
				   sizeof err);
	assert_int_equal(r, 0);
	print_err("start", compare(&start, &tr));
	print_err("refined", compare(&sol.refined, &tr));
	printf("  %zu samples, %zu points, %d iterations, rms %.3g px, %.3f s, converged %d %s\n",
	       sol.samples, sol.points, sol.iterations, sol.rms_px, sol.seconds, sol.converged, err);
	assert_true(sol.converged);
	assert_true(err_max(compare(&sol.refined, &tr)) < 1e-8);
	dataset_free(&d);
}

/* ------------------------------ pixel residual vs exact image distance --- */

/* Pixel of the stripe line point at parameter s; -1 if it does not project. */
static int line_px(const lc_cell *c, const double p0[3], const double dir[3], double s, double uv[2])
{
	double x[3] = { p0[0] + s * dir[0], p0[1] + s * dir[1], p0[2] + s * dir[2] };
	return lc_project_base_point(c, x, uv);
}

static double dist_at(const lc_cell *c, const double p0[3], const double dir[3], double s,
		      const double q[2])
{
	double uv[2];
	if (line_px(c, p0, dir, s, uv) < 0)
		return INFINITY;
	return hypot(uv[0] - q[0], uv[1] - q[1]);
}

/* The residual of a pixel moved off the projected stripe by delta px along the
 * curve's normal must match the exact distance to the distorted curve (found
 * by golden-section search along the 3D line) to first order. */
static void test_residual_is_pixel_distance(void **state)
{
	(void)state;
	static const char *cells[] = { "paper-sim", "paper-real" };
	for (int ci = 0; ci < 2; ci++) {
		lc_cell tr;
		cell_named(cells[ci], &tr);
		if (ci == 0)
			tr.camera.k1 = -0.2, tr.camera.k2 = 0.1, tr.camera.p1 = 0.002, tr.camera.p2 = -0.003;
		dataset d;
		dataset_make(&tr, 3, 20, 7, NULL, test_seed, &d);
		double worst[3] = { 0, 0, 0 };
		static const double deltas[3] = { 0.1, 1, 4 };
		for (size_t i = 0; i < d.n; i += 5) {
			const lc_sample *s = &d.in[i];
			const lc_rigid *truth = &d.set.truth[i];
			double p0[3], dir[3];
			assert_int_equal(lc_stripe_line_base(&tr, s->plane, truth->R, truth->t, p0, dir), 0);
			for (size_t j = 0; j < s->n_points; j++) {
				/* the line parameter of this point: search where it projects onto it */
				const double *uv = &s->points[2 * j];
				double lo = -2000, hi = 2000;
				for (int it = 0; it < 200; it++) {
					double a = lo + (hi - lo) * 0.381966, b = hi - (hi - lo) * 0.381966;
					if (dist_at(&tr, p0, dir, a, uv) < dist_at(&tr, p0, dir, b, uv))
						hi = b;
					else
						lo = a;
				}
				double s0 = 0.5 * (lo + hi), u1[2], u2[2];
				assert_true(dist_at(&tr, p0, dir, s0, uv) < 1e-6);
				assert_int_equal(line_px(&tr, p0, dir, s0 - 1e-3, u1), 0);
				assert_int_equal(line_px(&tr, p0, dir, s0 + 1e-3, u2), 0);
				double tu = u2[0] - u1[0], tv = u2[1] - u1[1], tn = hypot(tu, tv);
				double nu = -tv / tn, nv = tu / tn;
				for (int k = 0; k < 3; k++) {
					double q[2] = { uv[0] + deltas[k] * nu, uv[1] + deltas[k] * nv };
					lo = s0 - 50, hi = s0 + 50;
					for (int it = 0; it < 200; it++) {
						double a = lo + (hi - lo) * 0.381966, b = hi - (hi - lo) * 0.381966;
						if (dist_at(&tr, p0, dir, a, q) < dist_at(&tr, p0, dir, b, q))
							hi = b;
						else
							lo = a;
					}
					double exact = dist_at(&tr, p0, dir, 0.5 * (lo + hi), q);
					double r = fabs(lc_refine_test_residual_px(&tr, truth->R, truth->t, s->plane,
										  q[0], q[1]));
					double rel = fabs(r - exact) / exact;
					if (rel > worst[k] || isnan(rel))
						worst[k] = isnan(rel) ? INFINITY : rel;
				}
			}
		}
		printf("  %s: |residual - exact distance| / distance at 0.1, 1, 4 px: %.2e %.2e %.2e\n",
		       cells[ci], worst[0], worst[1], worst[2]);
		/* first order: the relative error shrinks in proportion to the offset */
		assert_true(worst[0] < 2e-4);
		assert_true(worst[1] < 2e-3);
		assert_true(worst[2] < 1e-2);
		dataset_free(&d);
	}
}

/* ------------------------------------------- sigmas vs trial spread --- */

/* Image noise only: the reported sigmas (mean over trials) must match the
 * standard deviation of the estimates over independent trials within 30 %.
 * 150 trials: the spread itself is then known to ~6 %, so a 30 % miss on any
 * of the 27 parameters is a real disagreement (5 standard errors), not chance. */
static void test_sigma_matches_spread(void **state)
{
	(void)state;
	const int trials = 150;
	lc_cell tr;
	cell_named("paper-sim", &tr);
	lc_synth_noise noise = { 0.5, 0, 0 };
	double sum[N_PAR] = { 0 }, sum2[N_PAR] = { 0 }, sig[N_PAR] = { 0 }, truth[N_PAR];
	cell_values(&tr, truth);
	for (int t = 0; t < trials; t++) {
		dataset d;
		dataset_make(&tr, 3, 20, 30, &noise, test_seed + (uint64_t)t, &d);
		lc_refine_test_options o = { .max_iterations = 100, .estimate_distortion = 1, .compute_covariance = 1 };
		lc_solution sol;
		char err[256] = "";
		assert_int_equal(lc_refine_test_run(d.in, d.n, 640, 480, &tr, &o, &sol, err, sizeof err), 0);
		if (!sol.converged)
			fail_msg("trial %d (seed %llu) did not converge: %s", t,
				 (unsigned long long)(test_seed + (uint64_t)t), err);
		double v[N_PAR], s[N_PAR];
		cell_values(&sol.refined, v);
		sigma_values(&sol.sigma, s);
		for (int i = 0; i < N_PAR; i++) {
			double e = v[i] - truth[i];
			if (i >= 9 && i < 12)
				e = remainder(e, 360.0);
			sum[i] += e;
			sum2[i] += e * e;
			sig[i] += s[i];
		}
		dataset_free(&d);
	}
	double worst = 0;
	int worst_i = 0;
	printf("  %-10s %12s %12s %7s\n", "parameter", "spread", "sigma", "ratio");
	for (int i = 0; i < N_PAR; i++) {
		double mean = sum[i] / trials;
		double spread = sqrt((sum2[i] - trials * mean * mean) / (trials - 1));
		double ratio = (sig[i] / trials) / spread;
		printf("  %-10s %12.4g %12.4g %7.3f\n", par_names[i], spread, sig[i] / trials, ratio);
		if (fabs(ratio - 1) > worst || isnan(ratio)) {
			worst = isnan(ratio) ? INFINITY : fabs(ratio - 1);
			worst_i = i;
		}
	}
	printf("  %d trials, 0.5 px image noise: worst |sigma/spread - 1| = %.3f (%s)\n", trials, worst,
	       par_names[worst_i]);
	assert_true(worst < 0.3);
}

/* ------------------------------------- closed-form gradient vs Jet --- */

static void test_gradient_matches_autodiff(void **state)
{
	(void)state;
	lc_rng rng;
	lc_rng_seed(&rng, test_seed);
	double worst = 0;
	for (int i = 0; i < 2000; i++) {
		double k[9] = { 800 + 600 * lc_rng_uniform(&rng), 800 + 600 * lc_rng_uniform(&rng),
				0.05 * lc_rng_gauss(&rng), 300 + 50 * lc_rng_gauss(&rng), 240 + 50 * lc_rng_gauss(&rng),
				0.5 * lc_rng_gauss(&rng), 0.3 * lc_rng_gauss(&rng), 0.03 * lc_rng_gauss(&rng),
				0.03 * lc_rng_gauss(&rng) };
		double l[3] = { lc_rng_gauss(&rng), lc_rng_gauss(&rng), lc_rng_gauss(&rng) };
		double u = 640 * lc_rng_uniform(&rng), v = 480 * lc_rng_uniform(&rng);
		double e = lc_refine_test_gradient_error(k, l, u, v);
		if (e > worst || isnan(e))
			worst = isnan(e) ? INFINITY : e;
	}
	printf("  largest relative difference over 2000 random cases: %.2e\n", worst);
	assert_true(worst < 1e-7);
}

/* ----------------------------------------------------------- timing --- */

/* Refinement time from the perturbed truth, covariance included (reported, not
 * asserted beyond a generous bound: timing on a shared machine is noisy). */
static void test_refine_timing(void **state)
{
	(void)state;
	static const struct { int groups, points; } cases[] = { { 3, 60 }, { 7, 600 } };
	lc_cell tr, start;
	cell_named("paper-sim", &tr);
	tr.camera.k1 = -0.2, tr.camera.k2 = 0.1;
	lc_synth_noise noise = { 0.2, 0, 0 };
	for (int i = 0; i < 2; i++) {
		lc_plan_shape po;
		lc_plan_shape_default(&po);
		po.groups = cases[i].groups;
		lc_diag diag = { "" };
		dataset d;
		assert_int_equal(lc_synth_plan(&tr, &po, &d.set, &diag), 0);
		assert_int_equal(lc_synth_observe(&tr, &d.set, cases[i].points, &noise, test_seed, &diag), 0);
		dataset_use(&d);
		perturb(&tr, &start);
		lc_refine_test_options o = { .max_iterations = 100, .estimate_distortion = 1, .compute_covariance = 1 };
		lc_solution sol;
		char err[256] = "";
		assert_int_equal(lc_refine_test_run(d.in, d.n, 640, 480, &start, &o, &sol, err, sizeof err), 0);
		printf("  %zu samples x %d points: %.3f s (%d iterations, rms %.3f px, sigma fu %.3g)\n", sol.samples,
		       cases[i].points, sol.seconds, sol.iterations, sol.rms_px, sol.sigma.fu);
		assert_true(sol.converged);
		dataset_free(&d);
	}
}

/* ------------------------------------------ lc_solver_solve end to end --- */

typedef struct solve_case {
	const char *cell;
	int groups, steps;
	double step_mm;
	lc_synth_noise noise;
	int exact; /* noise-free: fu within 1e-6 relative, every parameter tight */
	const char *start; /* when set: the winning start must begin with this */
} solve_case;

static void test_solve_end_to_end(void **state)
{
	const solve_case *sc = *state;
	lc_cell tr;
	cell_named(sc->cell, &tr);
	lc_plan_shape po;
	lc_plan_shape_default(&po);
	po.groups = sc->groups;
	po.steps = sc->steps;
	po.step_mm = sc->step_mm;
	lc_diag diag = { "" };
	dataset d;
	if (lc_synth_plan(&tr, &po, &d.set, &diag) < 0)
		fail_msg("lc_synth_plan: %s", diag.msg);
	if (lc_synth_observe(&tr, &d.set, LC_SYNTH_POINTS_PER_STRIPE, &sc->noise, test_seed, &diag) < 0)
		fail_msg("lc_synth_observe: %s", diag.msg);
	dataset_use(&d);
	lc_solver_options opt;
	lc_solver_options_default(&opt);
	opt.image_width = tr.camera.width;
	opt.image_height = tr.camera.height;
	lc_solver *s = lc_solver_create(&opt);
	assert_non_null(s);
	for (size_t i = 0; i < d.n; i++)
		assert_int_equal(lc_solver_add_sample(s, &d.in[i]), 0);
	lc_solution sol;
	int rc = lc_solver_solve(s, &sol);
	cell_err ecf = compare(&sol.closed_form, &tr), erf = compare(&sol.refined, &tr);
	print_err("winning closed form", ecf);
	print_err("refined", erf);
	printf("  rc %d (%s), start %s of %d, %zu samples, %zu points, %d iterations, rms %.3g px, %.3f s\n", rc,
	       rc ? lc_solver_error(s) : "ok", sol.start, sol.starts_tried, sol.samples, sol.points,
	       sol.iterations, sol.rms_px, sol.seconds);
	printf("  fu %.6f (true %.6f, sigma %.3g), t error %.3f mm, rot error %.2e\n", sol.refined.camera.fu,
	       tr.camera.fu, sol.sigma.fu, erf.t * vlen(tr.camera_in_base.t, 3), erf.rot);
	assert_int_equal(rc, 0);
	assert_true(sol.converged);
	/* clean data: every sample kept, but for the line test's false alarms
	 * (at most 5 % of clean datasets lose one good sample by design; the
	 * issue's bound is 2 % of the good samples) */
	assert_true(sol.samples <= d.n && d.n - sol.samples <= d.n / 50);
	if (sc->start)
		assert_true(strncmp(sol.start, sc->start, strlen(sc->start)) == 0);
	if (sc->exact) {
		assert_true(fabs(sol.refined.camera.fu - tr.camera.fu) < 1e-6 * tr.camera.fu);
		assert_true(err_max(erf) < 1e-6);
	} else {
		/* Low noise: close. Not "within k sigma": the sigmas treat every
		 * point as independent, while a hand-pose error moves a whole
		 * stripe, so with hand noise the true error exceeds them. */
		assert_true(fabs(sol.refined.camera.fu - tr.camera.fu) < 0.01 * tr.camera.fu);
		assert_true(erf.t * vlen(tr.camera_in_base.t, 3) < 5);
		assert_true(erf.rot < 0.02);
	}
	lc_solver_free(s);
	dataset_free(&d);
}

/* One hand orientation per plane: no crossing stripes, no closed form. The
 * solve must refuse with LC_EDEGENERATE and name the condition. */
static void test_solve_degenerate(void **state)
{
	(void)state;
	lc_cell tr;
	cell_named("paper-sim", &tr);
	lc_plan_shape po;
	lc_plan_shape_default(&po);
	po.groups = 1;
	lc_diag diag = { "" };
	dataset d;
	assert_int_equal(lc_synth_plan(&tr, &po, &d.set, &diag), 0);
	lc_synth_noise none = { 0, 0, 0 };
	assert_int_equal(lc_synth_observe(&tr, &d.set, LC_SYNTH_POINTS_PER_STRIPE, &none, test_seed, &diag), 0);
	dataset_use(&d);
	lc_solver_options opt;
	lc_solver_options_default(&opt);
	opt.image_width = tr.camera.width;
	opt.image_height = tr.camera.height;
	lc_solver *s = lc_solver_create(&opt);
	assert_non_null(s);
	for (size_t i = 0; i < d.n; i++)
		assert_int_equal(lc_solver_add_sample(s, &d.in[i]), 0);
	lc_solution sol;
	int rc = lc_solver_solve(s, &sol);
	printf("  rc %d: %s\n", rc, lc_solver_error(s));
	assert_int_equal(rc, LC_EDEGENERATE);
	assert_non_null(strstr(lc_solver_error(s), "group"));
	assert_int_equal(sol.converged, 0);
	lc_solver_free(s);
	dataset_free(&d);
}

/* Pure translations of one hand orientation on one plane leave most of the
 * cell undetermined: the refinement still returns (at the truth, converged),
 * and the sigmas are NaN rather than garbage. */
static void test_rank_deficient_covariance(void **state)
{
	(void)state;
	lc_cell tr;
	cell_named("paper-sim", &tr);
	dataset d;
	dataset_make(&tr, 3, 20, 60, NULL, test_seed, &d);
	size_t n = 0;
	lc_sample *sub = calloc(d.n, sizeof *sub);
	assert_non_null(sub);
	for (size_t i = 0; i < d.n; i++)
		if (d.in[i].plane == 0 && d.in[i].group == 0)
			sub[n++] = d.in[i];
	lc_refine_test_options o = { .max_iterations = 100, .estimate_distortion = 1, .compute_covariance = 1 };
	lc_solution sol;
	char err[256] = "";
	int rc = lc_refine_test_run(sub, n, 640, 480, &tr, &o, &sol, err, sizeof err);
	free(sub);
	printf("  %zu samples: rc %d, converged %d, sigma fu %g %s\n", n, rc, sol.converged, sol.sigma.fu, err);
	assert_int_equal(rc, 0);
	assert_true(isnan(sol.sigma.fu) && isnan(sol.sigma.camera_t[0]) && isnan(sol.sigma.plane_a[0][2]));
	dataset_free(&d);
}

/* The option paths: closed_form_only (no refinement, the start as is),
 * full_closed_form_only (only the paper's start), estimate_distortion = 0
 * (distortion kept, its sigmas zero). */
static void test_solve_options(void **state)
{
	(void)state;
	lc_cell tr;
	cell_named("paper-sim", &tr);
	dataset d;
	lc_synth_noise noise = { 0.1, 0.02, 0.005 };
	dataset_make(&tr, 3, 20, 60, &noise, test_seed, &d);
	for (int variant = 0; variant < 3; variant++) {
		lc_solver_options opt;
		lc_solver_options_default(&opt);
		opt.image_width = tr.camera.width;
		opt.image_height = tr.camera.height;
		opt.closed_form_only = variant == 0;
		opt.full_closed_form_only = variant == 1;
		opt.estimate_distortion = variant != 2;
		lc_solver *s = lc_solver_create(&opt);
		assert_non_null(s);
		for (size_t i = 0; i < d.n; i++)
			assert_int_equal(lc_solver_add_sample(s, &d.in[i]), 0);
		lc_solution sol;
		int rc = lc_solver_solve(s, &sol);
		printf("  variant %d: rc %d, start %s of %d, converged %d, rms %.3f px, sigma k1 %g, %.3f s\n", variant,
		       rc, sol.start, sol.starts_tried, sol.converged, sol.rms_px, sol.sigma.k1, sol.seconds);
		assert_int_equal(rc, 0);
		if (variant == 0) {
			assert_int_equal(sol.converged, 0);
			assert_memory_equal(&sol.refined, &sol.closed_form, sizeof sol.refined);
			assert_true(sol.rms_px > 0);
		} else if (variant == 1) {
			assert_true(sol.converged);
			assert_string_equal(sol.start, "full");
			assert_int_equal(sol.starts_tried, 1);
		} else {
			assert_true(sol.converged);
			assert_true(sol.refined.camera.k1 == sol.closed_form.camera.k1);
			assert_true(sol.sigma.k1 == 0 && sol.sigma.fu > 0);
		}
		lc_solver_free(s);
	}
	dataset_free(&d);
}

static const solve_case solve_sim_exact = { "paper-sim", 3, 3, 20, { 0, 0, 0 }, 1, NULL };
static const solve_case solve_sim_noise = { "paper-sim", 3, 3, 20, { 0.1, 0.02, 0.005 }, 0, NULL };
static const solve_case solve_real40_exact = { "paper-real", 3, 2, 40, { 0, 0, 0 }, 1, NULL };
static const solve_case solve_real12_exact = { "paper-real", 3, 3, 12, { 0, 0, 0 }, 1, NULL };
static const solve_case solve_real40_noise = { "paper-real", 3, 2, 40, { 0.1, 0.02, 0.005 }, 0, NULL };
static const solve_case solve_real12_noise = { "paper-real", 3, 3, 12, { 0.1, 0.02, 0.005 }, 0, NULL };
/* two orientations per plane: the paper's closed form refuses, the constrained one carries */
static const solve_case solve_sim_2groups = { "paper-sim", 2, 3, 20, { 0.1, 0.02, 0.005 }, 0, "constrained" };

/* ------------------------------------------------------------- main --- */

static const recover_case rec_sim = { "paper-sim", 1, -0.2, 0.1, 0.002, -0.003, 3, 20 };
static const recover_case rec_real40 = { "paper-real", 0, 0, 0, 0, 0, 2, 40 };
static const recover_case rec_real12 = { "paper-real", 0, 0, 0, 0, 0, 3, 12 };

int main(void)
{
	test_seed = seed_from_env(clock_seed());
	printf("test_refine: seed %llu (LC_SEED=%llu replays)\n", (unsigned long long)test_seed,
	       (unsigned long long)test_seed);
	lc_log_level = LC_LOG_WARN;
	const struct CMUnitTest tests[] = {
		CASE("refine from the perturbed truth, paper-sim, k1=-0.2 k2=0.1: exact", test_recover_noise_free,
		     (void *)&rec_sim),
		CASE("refine from the perturbed truth, paper-real, 40 mm steps: exact", test_recover_noise_free,
		     (void *)&rec_real40),
		CASE("refine from the perturbed truth, paper-real, 12 mm steps: exact", test_recover_noise_free,
		     (void *)&rec_real12),
		CASE("reported sigmas = spread over 150 trials (paper-sim, image noise)", test_sigma_matches_spread,
		     NULL),
		CASE("closed-form residual gradient = autodiff gradient", test_gradient_matches_autodiff, NULL),
		CASE("refinement time, 90 x 60 and 210 x 600 points", test_refine_timing, NULL),
		CASE("pixel residual = exact distance to the distorted stripe, first order",
		     test_residual_is_pixel_distance, NULL),
		CASE("solve: one orientation per plane -> LC_EDEGENERATE naming it", test_solve_degenerate, NULL),
		CASE("rank-deficient covariance -> NaN sigmas, no failure", test_rank_deficient_covariance, NULL),
		CASE("solve options: closed form only, paper start only, distortion fixed", test_solve_options, NULL),
		CASE("solve: paper-sim, no noise", test_solve_end_to_end, (void *)&solve_sim_exact),
		CASE("solve: paper-sim, 0.1 px / 0.02 mm / 0.005 deg", test_solve_end_to_end, (void *)&solve_sim_noise),
		CASE("solve: paper-real, 40 mm steps, no noise", test_solve_end_to_end, (void *)&solve_real40_exact),
		CASE("solve: paper-real, 12 mm steps, no noise", test_solve_end_to_end, (void *)&solve_real12_exact),
		CASE("solve: paper-real, 40 mm steps, 0.1 px / 0.02 mm / 0.005 deg", test_solve_end_to_end,
		     (void *)&solve_real40_noise),
		CASE("solve: paper-real, 12 mm steps, 0.1 px / 0.02 mm / 0.005 deg", test_solve_end_to_end,
		     (void *)&solve_real12_noise),
		CASE("solve: paper-sim, 2 orientations per plane: the constrained start carries", test_solve_end_to_end,
		     (void *)&solve_sim_2groups),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
