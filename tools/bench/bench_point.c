/* Single-point laser benchmark (issue 20): how the spot closed form and the
 * refinement from the robust start fare against the noise, on the paper's
 * simulated cell with its point laser (paper-sim-point, no distortion, the
 * default plan: 3 planes x 3 orientations x 10 poses), at 0.1, 0.25, 0.5 and
 * 1 x the paper's full noise (1 px, 1 mm, 0.05 deg). Per level: the trials
 * that converged, the median absolute fu error (%) and camera position
 * error (mm) of the paper-style full closed form, of the start the solve
 * kept and of the refinement, and the RMS of the refined errors over their
 * sigmas (camera position and laser point; about 1 when the sigmas are
 * honest). Environment: LC_SEED (base seed), LC_TRIALS (default 20),
 * LC_STEPS (translation steps per direction, default 3: 10 poses per
 * orientation), LC_STEP_MM (their length, default 20), LC_LEVEL (one noise
 * level only, e.g. 1), LC_VERBOSE (each trial's outcome and the closed
 * forms' errors), LC_DEBUG (the solver's debug log), LC_EIV=1 (the
 * errors-in-variables estimator with the true hand and pixel sigmas). "wrong": trials
 * returned as converged with fu off by over 10 % or the camera by over
 * 50 mm (about 10 sigma at full noise). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "bench_median.h"
#include "lasercal/log.h"
#include "lasercal/plan.h"
#include "lasercal/solver.h"
#include "lasercal/synth.h"

static uint64_t env_u64(const char *name, uint64_t def)
{
	const char *v = getenv(name);
	return v && *v ? strtoull(v, NULL, 0) : def;
}

static double dist3(const double a[3], const double b[3])
{
	double s = 0;
	for (int i = 0; i < 3; i++)
		s += (a[i] - b[i]) * (a[i] - b[i]);
	return sqrt(s);
}

static double now_s(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int main(void)
{
	lc_log_level = getenv("LC_DEBUG") ? LC_LOG_DEBUG : LC_LOG_ERR;
	const uint64_t base = env_u64("LC_SEED", 20261217);
	const int trials = (int)env_u64("LC_TRIALS", 20);
	const int steps = (int)env_u64("LC_STEPS", 3);
	const double step_mm = getenv("LC_STEP_MM") ? atof(getenv("LC_STEP_MM")) : 20;
	const double levels[] = { 0.1, 0.25, 0.5, 1.0 };
	if (trials < 1 || steps < 2) {
		fprintf(stderr, "bench_point: LC_TRIALS >= 1 and LC_STEPS >= 2\n");
		return 2;
	}
	double *cf_fu = calloc((size_t)trials, sizeof(double)), *cf_t = calloc((size_t)trials, sizeof(double));
	double *st_fu = calloc((size_t)trials, sizeof(double)), *st_t = calloc((size_t)trials, sizeof(double));
	double *rf_fu = calloc((size_t)trials, sizeof(double)), *rf_t = calloc((size_t)trials, sizeof(double));
	double *secs = calloc((size_t)trials, sizeof(double));
	if (!cf_fu || !cf_t || !st_fu || !st_t || !rf_fu || !rf_t || !secs)
		return 1;
	printf("bench_point: paper-sim-point, no distortion, %d steps of %g mm per direction, %d trials per level, seed %llu\n",
	       steps, step_mm, trials, (unsigned long long)base);
	printf("| noise px / mm / deg | converged (wrong) | closed form fu, t | kept start fu, t | refined fu, t | err/sigma RMS | solve s |\n");
	printf("|---|---|---|---|---|---|---|\n");
	const double only_level = getenv("LC_LEVEL") ? atof(getenv("LC_LEVEL")) : 0;
	for (size_t l = 0; l < sizeof levels / sizeof levels[0]; l++) {
		if (only_level > 0 && fabs(levels[l] - only_level) > 1e-9)
			continue;
		const lc_synth_noise noise = { levels[l], levels[l], 0.05 * levels[l] };
		int ok = 0, ncf = 0, nz = 0, wrong = 0;
		double z2 = 0;
		for (int trial = 0; trial < trials; trial++) {
			lc_cell truth;
			lc_synth_set set;
			lc_diag diag = { "" };
			if (lc_synth_cell("paper-sim-point", &truth) < 0)
				return 1;
			truth.camera.k1 = truth.camera.k2 = truth.camera.p1 = truth.camera.p2 = 0;
			lc_plan_shape po;
			lc_plan_shape_default(&po);
			po.steps = steps;
			po.step_mm = step_mm;
			if (lc_synth_plan(&truth, &po, &set, &diag) < 0 ||
			    lc_synth_observe(&truth, &set, LC_SYNTH_POINTS_PER_STRIPE, &noise, base + (uint64_t)trial,
					     &diag) < 0) {
				fprintf(stderr, "bench_point: %s\n", diag.msg);
				return 1;
			}
			lc_solver_options opt;
			lc_solver_options_default(&opt);
			opt.image_width = truth.camera.width;
			opt.image_height = truth.camera.height;
			opt.laser = LC_LASER_POINT;
			opt.estimate_distortion = 0; /* the paper's simulation */
			if (getenv("LC_EIV") && atoi(getenv("LC_EIV"))) {
				opt.hand_sigma_mm = noise.hand_mm;
				opt.hand_sigma_deg = noise.hand_deg;
				opt.pixel_sigma = noise.image_px;
			}
			lc_solver *s = lc_solver_create(&opt);
			if (!s)
				return 1;
			for (size_t i = 0; i < set.n; i++)
				if (lc_solver_add_sample(s, &set.samples[i]) < 0) {
					fprintf(stderr, "bench_point: %s\n", lc_solver_error(s));
					return 1;
				}
			lc_cell cf;
			if (lc_solver_closed_form(s, 0, &cf) == 0) {
				cf_fu[ncf] = 100 * fabs(cf.camera.fu / truth.camera.fu - 1);
				cf_t[ncf++] = dist3(cf.camera_in_base.t, truth.camera_in_base.t);
			}
			lc_solution sol;
			memset(&sol, 0, sizeof sol);
			const double t0 = now_s();
			const int rc = lc_solver_solve(s, &sol);
			secs[trial] = now_s() - t0;
			if (rc == 0 && sol.converged) {
				st_fu[ok] = 100 * fabs(sol.closed_form.camera.fu / truth.camera.fu - 1);
				st_t[ok] = dist3(sol.closed_form.camera_in_base.t, truth.camera_in_base.t);
				rf_fu[ok] = 100 * fabs(sol.refined.camera.fu / truth.camera.fu - 1);
				rf_t[ok] = dist3(sol.refined.camera_in_base.t, truth.camera_in_base.t);
				wrong += rf_fu[ok] > 10 || rf_t[ok] > 50;
				ok++;
				for (int i = 0; i < 3; i++) {
					const double sc = sol.sigma.camera_t[i], sp = sol.sigma.laser_point[i];
					if (sc > 0 && isfinite(sc)) {
						z2 += pow((sol.refined.camera_in_base.t[i] - truth.camera_in_base.t[i]) / sc, 2);
						nz++;
					}
					if (sp > 1e-9 && isfinite(sp)) {
						z2 += pow((sol.refined.laser_point[i] - truth.laser_point[i]) / sp, 2);
						nz++;
					}
				}
			}
			if (getenv("LC_VERBOSE"))
				printf("  trial %d seed %llu: rc %d %s; start %s, tried %d, fu err %.3g %%, t err %.3g mm, %.3f s\n",
				       trial, (unsigned long long)(base + (uint64_t)trial), rc,
				       rc == 0 ? "" : lc_solver_error(s), sol.start, sol.starts_tried,
				       100 * (sol.refined.camera.fu / truth.camera.fu - 1),
				       dist3(sol.refined.camera_in_base.t, truth.camera_in_base.t), secs[trial]);
			if (getenv("LC_VERBOSE")) {
				lc_cell ccf = cf;
				lc_solver_closed_form(s, 1, &ccf);
				const lc_cell *c[3] = { &cf, &ccf, &sol.refined };
				for (int k = 0; k < 3; k++) {
					double dot = 0, rdot = 0;
					for (int i = 0; i < 3; i++)
						dot += c[k]->laser_dir[i] * truth.laser_dir[i];
					for (int i = 0; i < 9; i++)
						rdot += c[k]->camera_in_base.R[i] * truth.camera_in_base.R[i];
					printf("    %s: fu %.3g %% u0 %.1f v0 %.1f, R %.2f deg, t %.3g mm, dir %.2f deg, point %.3g mm\n",
					       k == 2 ? "refined" : k ? "cons cf" : "full cf", 100 * (c[k]->camera.fu / truth.camera.fu - 1), c[k]->camera.u0,
					       c[k]->camera.v0, acos(fmin(1, (rdot - 1) / 2)) * 180 / M_PI,
					       dist3(c[k]->camera_in_base.t, truth.camera_in_base.t), acos(fmin(1, dot)) * 180 / M_PI,
					       dist3(c[k]->laser_point, truth.laser_point));
				}
			}
			lc_solver_free(s);
			lc_synth_free(&set);
		}
		printf("| %.2g / %.2g / %.3g | %d / %d (%d) | %.3g %%, %.3g mm | %.3g %%, %.3g mm | %.3g %%, %.3g mm | %.2f | %.3f |\n",
		       noise.image_px, noise.hand_mm, noise.hand_deg, ok, trials, wrong, median(cf_fu, ncf), median(cf_t, ncf),
		       median(st_fu, ok), median(st_t, ok), median(rf_fu, ok), median(rf_t, ok),
		       nz ? sqrt(z2 / nz) : NAN, median(secs, trials));
		fflush(stdout);
	}
	free(cf_fu), free(cf_t), free(st_fu), free(st_t), free(rf_fu), free(rf_t), free(secs);
	return 0;
}
