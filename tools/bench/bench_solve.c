/* Solver benchmark: the paper's Fig. 5 study (relative errors versus noise,
 * closed form and refined, 100 trials per level) and solve times versus data
 * size. Environment: LC_SEED (base seed), LC_TRIALS (trials per level). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "lasercal/log.h"
#include "lasercal/solver.h"
#include "lasercal/synth.h"

static double now_s(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static uint64_t env_u64(const char *name, uint64_t def)
{
	const char *v = getenv(name);
	return v && *v ? strtoull(v, NULL, 0) : def;
}

/* The paper's relative errors (Section IV-A), in percent. */
typedef struct rel_errors {
	double fu, T, R, plane;
} rel_errors;

static double norm3(const double a[3])
{
	return sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
}

static rel_errors relative_errors(const lc_cell *est, const lc_cell *truth)
{
	rel_errors e;
	e.fu = 100 * fabs(est->camera.fu - truth->camera.fu) / truth->camera.fu;
	double dT[3], dR = 0;
	for (int i = 0; i < 3; i++)
		dT[i] = est->camera_in_base.t[i] - truth->camera_in_base.t[i];
	e.T = 100 * norm3(dT) / norm3(truth->camera_in_base.t);
	for (int i = 0; i < 9; i++)
		dR += pow(est->camera_in_base.R[i] - truth->camera_in_base.R[i], 2);
	e.R = 100 * sqrt(dR) / sqrt(3.0);
	e.plane = 0;
	for (int p = 0; p < truth->n_planes; p++) {
		double d[3];
		for (int i = 0; i < 3; i++)
			d[i] = est->plane_a[p][i] - truth->plane_a[p][i];
		e.plane += 100 * norm3(d) / norm3(truth->plane_a[p]) / truth->n_planes;
	}
	return e;
}

static void acc(rel_errors *sum, rel_errors e)
{
	sum->fu += e.fu;
	sum->T += e.T;
	sum->R += e.R;
	sum->plane += e.plane;
}

/* Build a solver over a synthetic data set; NULL on failure. */
static lc_solver *make_solver(const lc_cell *truth, const lc_plan_shape *po, int points,
			      const lc_synth_noise *noise, uint64_t seed, int paper_start)
{
	lc_synth_set set;
	lc_diag diag = { "" };
	if (lc_synth_plan(truth, po, &set, &diag) < 0 || lc_synth_observe(truth, &set, points, noise, seed, &diag) < 0) {
		fprintf(stderr, "bench_solve: synthetic data: %s\n", diag.msg);
		lc_synth_free(&set);
		return NULL;
	}
	lc_solver_options opt;
	lc_solver_options_default(&opt);
	opt.image_width = truth->camera.width;
	opt.image_height = truth->camera.height;
	opt.full_closed_form_only = paper_start;
	opt.compute_covariance = 0;
	lc_solver *s = lc_solver_create(&opt);
	for (size_t i = 0; s && i < set.n; i++) {
		if (lc_solver_add_sample(s, &set.samples[i]) < 0) {
			fprintf(stderr, "bench_solve: sample %zu: %s\n", i, lc_solver_error(s));
			lc_solver_free(s);
			s = NULL;
		}
	}
	lc_synth_free(&set);
	return s;
}

static void fig5_study(uint64_t seed0, int trials)
{
	lc_cell truth;
	lc_synth_cell("paper-sim", &truth);
	lc_plan_shape po;
	lc_plan_shape_default(&po);
	const int points = LC_SYNTH_POINTS_PER_STRIPE;
	printf("\nFig. 5 study: paper-sim cell, %d planes x %d orientations x (1 + %d x %d) poses, %d points/stripe, "
	       "step %.0f mm, %d trials per level, base seed %llu\n",
	       truth.n_planes, po.groups, po.directions, po.steps, points, po.step_mm, trials,
	       (unsigned long long)seed0);
	printf("noise = level x (1 px, 1 mm, 0.05 deg); mean relative errors in %%\n");
	printf("%-5s | %-31s | %-31s | %-31s | %s\n", "", "paper closed form", "lasercal start (winning)",
	       "refined (eq. 26)", "");
	printf("%-5s | %7s %7s %7s %7s | %7s %7s %7s %7s | %7s %7s %7s %7s | %s\n", "level", "fu", "T", "R", "plane",
	       "fu", "T", "R", "plane", "fu", "T", "R", "plane", "failed");
	for (int lv = 0; lv <= 5; lv++) {
		double level = lv / 5.0;
		lc_synth_noise noise = { level * 1.0, level * 1.0, level * 0.05 };
		rel_errors cf = { 0 }, st = { 0 }, rf = { 0 };
		int cf_fail = 0, fail = 0, n_ok = 0;
		for (int t = 0; t < trials; t++) {
			uint64_t seed = seed0 + 1000 * lv + t;
			lc_solver *s = make_solver(&truth, &po, points, &noise, seed, 0);
			if (!s) {
				fail++;
				continue;
			}
			lc_cell c;
			if (lc_solver_closed_form(s, 0, &c) == 0)
				acc(&cf, relative_errors(&c, &truth));
			else
				cf_fail++;
			lc_solution sol;
			memset(&sol, 0, sizeof sol);
			int rc = lc_solver_solve(s, &sol);
			if (rc == 0 && sol.converged) {
				acc(&st, relative_errors(&sol.closed_form, &truth));
				acc(&rf, relative_errors(&sol.refined, &truth));
				n_ok++;
			} else {
				fail++;
			}
			lc_solver_free(s);
		}
		int ncf = trials - cf_fail;
		double kc = ncf ? 1.0 / ncf : NAN, k = n_ok ? 1.0 / n_ok : NAN;
		printf("%5.1f | %7.3f %7.3f %7.3f %7.3f | %7.3f %7.3f %7.3f %7.3f | %7.3f %7.3f %7.3f %7.3f | %d/%d",
		       level, cf.fu * kc, cf.T * kc, cf.R * kc, cf.plane * kc, st.fu * k, st.T * k, st.R * k,
		       st.plane * k, rf.fu * k, rf.T * k, rf.R * k, rf.plane * k, fail, trials);
		if (cf_fail)
			printf("  (paper closed form refused %d)", cf_fail);
		printf("\n");
		fflush(stdout);
	}
}

static void timing(uint64_t seed)
{
	lc_cell truth;
	lc_synth_cell("paper-sim", &truth);
	lc_synth_noise noise = { 0.2, 0.02, 0.005 };
	struct { int groups, points; } cases[] = {
		{ 3, 60 }, { 7, 60 }, { 7, 150 }, { 7, 300 }, { 7, 600 },
	};
	printf("\nSolve time (one thread, covariance off, best of 3), noise 0.2 px / 0.02 mm / 0.005 deg:\n");
	printf("%8s %8s %9s %10s %10s %s\n", "samples", "pts/smp", "points", "seconds", "us/point", "start");
	for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
		lc_plan_shape po;
		lc_plan_shape_default(&po);
		po.groups = cases[i].groups;
		double best = INFINITY;
		lc_solution sol;
		for (int rep = 0; rep < 3; rep++) {
			lc_solver *s = make_solver(&truth, &po, cases[i].points, &noise, seed, 0);
			if (!s)
				return;
			memset(&sol, 0, sizeof sol);
			double t0 = now_s();
			int rc = lc_solver_solve(s, &sol);
			double dt = now_s() - t0;
			lc_solver_free(s);
			if (rc < 0) {
				printf("solve failed (%d)\n", rc);
				break;
			}
			if (dt < best)
				best = dt;
		}
		printf("%8zu %8d %9zu %10.3f %10.2f %s\n", sol.samples, cases[i].points, sol.points, best,
		       1e6 * best / (double)sol.points, sol.start);
		fflush(stdout);
	}
}

int main(void)
{
	lc_log_level = LC_LOG_ERR;
	uint64_t seed = env_u64("LC_SEED", 20261213);
	int trials = (int)env_u64("LC_TRIALS", 100);
	printf("bench_solve: seed %llu (override with LC_SEED), %d trials (LC_TRIALS)\n", (unsigned long long)seed,
	       trials);
	timing(seed);
	fig5_study(seed, trials);
	return 0;
}
