/* Errors-in-variables benchmark (issue 8): the paper's simulation (paper-sim
 * cell and plan, Section IV-A) at the paper's noise (1 px, 1 mm, 0.05 deg),
 * many trials. RMS error of fu, camera translation, camera rotation, laser
 * plane, working planes and positioning for the paper's estimator (eq. 26)
 * and the EIV estimator, against the Cramer-Rao bound of the same plan and
 * noise (lasercal/fisher.h), the ratio EIV-RMS / CRB, converged trials and
 * solve times. Environment: LC_SEED (base seed), LC_TRIALS (default 100). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lasercal/calibrate.h"
#include "lasercal/fisher.h"
#include "lasercal/log.h"
#include "lasercal/solver.h"
#include "lasercal/synth.h"

static uint64_t env_u64(const char *name, uint64_t def)
{
	const char *v = getenv(name);
	return v && *v ? strtoull(v, NULL, 0) : def;
}

/* The figures compared: scalar errors of one estimate (or, for the bound,
 * the standard deviation each predicts: the root of the summed variances). */
enum { Q_FU, Q_T, Q_R, Q_LASER, Q_PLANES, Q_POS, N_Q };
static const char *const q_names[N_Q] = {
	"fu [px]", "camera t [mm]", "camera zyx [deg]", "laser a [mm]", "planes a [mm]", "positioning [mm]",
};

static double sq3(const double a[3], const double b[3])
{
	double s = 0;
	for (int i = 0; i < 3; i++)
		s += (a[i] - b[i]) * (a[i] - b[i]);
	return s;
}

/* Squared errors of est vs truth; planes: mean over the planes of |da|^2;
 * positioning: mean over the planes of the squared mean grid error. */
static void sq_errors(const lc_cell *est, const lc_cell *truth, double e[N_Q])
{
	double za[3], zb[3], d[3];
	e[Q_FU] = pow(est->camera.fu - truth->camera.fu, 2);
	e[Q_T] = sq3(est->camera_in_base.t, truth->camera_in_base.t);
	lc_rot_to_zyx_deg(est->camera_in_base.R, za);
	lc_rot_to_zyx_deg(truth->camera_in_base.R, zb);
	for (int i = 0; i < 3; i++)
		d[i] = remainder(za[i] - zb[i], 360.0);
	e[Q_R] = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
	e[Q_LASER] = sq3(est->laser_a, truth->laser_a);
	e[Q_PLANES] = e[Q_POS] = 0;
	for (int p = 0; p < truth->n_planes; p++) {
		double mean = NAN;
		e[Q_PLANES] += sq3(est->plane_a[p], truth->plane_a[p]) / truth->n_planes;
		lc_positioning_error(est, truth, p, &mean, NULL);
		e[Q_POS] += mean * mean / truth->n_planes;
	}
}

static double sumsq3(const double s[3])
{
	return s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
}

/* The variances the sigmas predict for the same figures (no positioning). */
static void sigma_sq(const lc_cell_sigma *s, int n_planes, double v[N_Q])
{
	v[Q_FU] = s->fu * s->fu;
	v[Q_T] = sumsq3(s->camera_t);
	v[Q_R] = sumsq3(s->camera_zyx_deg);
	v[Q_LASER] = sumsq3(s->laser_a);
	v[Q_PLANES] = 0;
	for (int p = 0; p < n_planes; p++)
		v[Q_PLANES] += sumsq3(s->plane_a[p]) / n_planes;
	v[Q_POS] = NAN;
}

typedef struct estimator_stats {
	double se[N_Q];      /* summed squared errors */
	double sig2[N_Q];    /* summed reported variances */
	double seconds;
	int converged;
} estimator_stats;

static int run_estimator(const lc_sample *smp, size_t n, const lc_cell *truth, double hand_mm,
			 double hand_deg, estimator_stats *st)
{
	lc_solver_options opt;
	lc_solver_options_default(&opt);
	opt.image_width = truth->camera.width;
	opt.image_height = truth->camera.height;
	opt.hand_sigma_mm = hand_mm;
	opt.hand_sigma_deg = hand_deg;
	lc_solver *s = lc_solver_create(&opt);
	if (!s)
		return -1;
	for (size_t i = 0; i < n; i++) {
		if (lc_solver_add_sample(s, &smp[i]) < 0) {
			fprintf(stderr, "bench_eiv: sample %zu: %s\n", i, lc_solver_error(s));
			lc_solver_free(s);
			return -1;
		}
	}
	lc_solution sol;
	int rc = lc_solver_solve(s, &sol);
	lc_solver_free(s);
	st->seconds += sol.seconds;
	if (rc != 0 || !sol.converged)
		return -1;
	double e[N_Q], v[N_Q];
	sq_errors(&sol.refined, truth, e);
	sigma_sq(&sol.sigma, truth->n_planes, v);
	for (int q = 0; q < N_Q; q++) {
		st->se[q] += e[q];
		st->sig2[q] += v[q];
	}
	st->converged++;
	return 0;
}

int main(void)
{
	uint64_t seed0 = env_u64("LC_SEED", 20261213);
	int trials = (int)env_u64("LC_TRIALS", 100);
	lc_log_level = LC_LOG_ERR;
	const lc_synth_noise noise = { 1.0, 1.0, 0.05 };
	lc_cell truth;
	lc_synth_cell("paper-sim", &truth);
	lc_plan_shape po;
	lc_plan_shape_default(&po);
	int points = LC_SYNTH_POINTS_PER_STRIPE;
	lc_synth_set set;
	lc_diag diag = { "" };
	if (lc_synth_plan(&truth, &po, &set, &diag) < 0) {
		fprintf(stderr, "bench_eiv: plan: %s\n", diag.msg);
		return 1;
	}
	printf("bench_eiv: seed %llu (LC_SEED), %d trials (LC_TRIALS)\n", (unsigned long long)seed0, trials);
	printf("paper-sim cell, %d planes x %d orientations x (1 + %d x %d) poses = %zu samples, %d points/stripe, "
	       "noise %.2g px, %.2g mm, %.3g deg\n",
	       truth.n_planes, po.groups, po.directions, po.steps, set.n, points, noise.image_px,
	       noise.hand_mm, noise.hand_deg);

	/* the bound: commanded poses, noise-free stripes */
	if (lc_synth_observe(&truth, &set, points, NULL, seed0, &diag) < 0) {
		fprintf(stderr, "bench_eiv: observe: %s\n", diag.msg);
		return 1;
	}
	lc_noise_model nm = { noise.image_px, noise.hand_mm, noise.hand_deg };
	lc_prediction pred;
	double crb2[N_Q];
	int have_crb = lc_predict_samples(&truth, set.samples, set.n, &nm, NULL, &pred, &diag) == 0;
	if (have_crb) {
		sigma_sq(&pred.sigma, truth.n_planes, crb2);
		crb2[Q_POS] = 0;
		for (int p = 0; p < truth.n_planes; p++)
			crb2[Q_POS] += pred.positioning_mm[p] * pred.positioning_mm[p] / truth.n_planes;
	} else {
		printf("no Cramer-Rao bound (%s): the EIV's own mean sigma stands in for it below\n", diag.msg);
	}

	estimator_stats paper = { 0 }, eiv = { 0 };
	for (int t = 0; t < trials; t++) {
		uint64_t seed = seed0 + (uint64_t)t;
		if (lc_synth_observe(&truth, &set, points, &noise, seed, &diag) < 0) {
			fprintf(stderr, "bench_eiv: trial %d: %s\n", t, diag.msg);
			continue;
		}
		if (run_estimator(set.samples, set.n, &truth, 0, 0, &paper) < 0)
			printf("  trial %d (seed %llu): paper estimator did not converge\n", t,
			       (unsigned long long)seed);
		if (run_estimator(set.samples, set.n, &truth, noise.hand_mm, noise.hand_deg, &eiv) < 0)
			printf("  trial %d (seed %llu): EIV estimator did not converge\n", t,
			       (unsigned long long)seed);
	}
	lc_synth_free(&set);
	if (!have_crb)
		for (int q = 0; q < N_Q; q++)
			crb2[q] = eiv.converged ? eiv.sig2[q] / eiv.converged : NAN;

	printf("\nRMS error over converged trials (vectors: RMS of |error|; planes: over the %d planes; positioning:\n"
	       "mean grid error of lc_positioning_error, RMS over trials and planes, vs the bound's RMS over the grid)\n",
	       truth.n_planes);
	printf("%-18s %12s %12s %12s %12s %9s %9s\n", "", "paper", "EIV", have_crb ? "CRB" : "EIV sigma",
	       "EIV sigma", "EIV/CRB", "paper/CRB");
	double worst = 0;
	for (int q = 0; q < N_Q; q++) {
		double rp = sqrt(paper.se[q] / paper.converged), re = sqrt(eiv.se[q] / eiv.converged);
		double c = sqrt(crb2[q]), s = sqrt(eiv.sig2[q] / eiv.converged);
		printf("%-18s %12.4g %12.4g %12.4g %12.4g %9.3f %9.3f\n", q_names[q], rp, re, c, s, re / c, rp / c);
		if (re / c > worst || isnan(re / c))
			worst = isnan(re / c) && q != Q_POS ? INFINITY : fmax(worst, re / c);
	}
	printf("worst EIV-RMS / %s = %.3f (target <= 1.3)\n", have_crb ? "CRB" : "own sigma", worst);
	printf("converged: paper %d/%d, EIV %d/%d\n", paper.converged, trials, eiv.converged, trials);
	printf("mean solve time: paper %.3f s, EIV %.3f s (ratio %.2f)\n", paper.seconds / trials, eiv.seconds / trials,
	       eiv.seconds / fmax(paper.seconds, 1e-9));

	/* solve time versus data size (lc_solver_solve: starts, refinement, covariance) */
	printf("\nsolve time versus data size (one solve each, same noise, seed %llu)\n", (unsigned long long)seed0);
	printf("%8s %8s %10s %10s %7s\n", "samples", "points", "paper [s]", "EIV [s]", "ratio");
	static const struct { int groups, points; } sizes[] = { { 3, 60 }, { 7, 600 } };
	for (size_t k = 0; k < sizeof sizes / sizeof sizes[0]; k++) {
		po.groups = sizes[k].groups;
		points = sizes[k].points;
		if (lc_synth_plan(&truth, &po, &set, &diag) < 0 ||
		    lc_synth_observe(&truth, &set, points, &noise, seed0, &diag) < 0) {
			fprintf(stderr, "bench_eiv: %s\n", diag.msg);
			return 1;
		}
		estimator_stats a = { 0 }, b = { 0 };
		run_estimator(set.samples, set.n, &truth, 0, 0, &a);
		run_estimator(set.samples, set.n, &truth, noise.hand_mm, noise.hand_deg, &b);
		printf("%8zu %8d %10.3f %10.3f %7.2f%s\n", set.n, points, a.seconds, b.seconds,
		       b.seconds / a.seconds, a.converged && b.converged ? "" : "  (not converged)");
		lc_synth_free(&set);
	}
	return 0;
}
