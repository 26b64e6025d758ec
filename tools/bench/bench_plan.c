/* Plan benchmark (issue 8, part 3): the optimised plan against the default
 * plan of the same size on the built-in simulated cell (its nominal cell as
 * the truth): predicted (Cramer-Rao) and measured positioning error per plane
 * over trials of synthetic data, and their ratio. The measurement solves with
 * lc_solver_solve, the hand-pose sigmas passed as solver options (the
 * errors-in-variables estimator when it uses them); with hand noise 0 the
 * paper's estimator is efficient. Environment: LC_SEED, LC_TRIALS (default
 * 40), LC_POINTS (stripe points per image, default 100), LC_PX (pixel noise,
 * default 0.3), LC_HAND ("MM,DEG", default 0,0). Also the robot time (issue
 * 21): the default plan in the design order against the run's order, and the
 * shortest optimised plan predicting the default's worst-plane error
 * (plan.target_mm), measured over the same trials. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "lasercal/config.h"
#include "lasercal/fisher.h"
#include "lasercal/log.h"
#include "lasercal/plan.h"
#include "lasercal/solver.h"
#include "lasercal/synth.h"

static double now_s(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + ts.tv_nsec * 1e-9;
}

typedef struct measured {
	double pos_ms[LC_MAX_PLANES]; /* mean squared positioning error, mm^2 */
	double fu_ss;
	int trials, failed;
} measured;

/* Trials of the plan's poses on `truth`: synthetic stripes with noise, solve. */
static int measure(const lc_cell *truth, const lc_plan *plan, int points, const lc_noise_model *nm, int trials,
		   uint64_t seed, measured *m)
{
	memset(m, 0, sizeof *m);
	lc_synth_set set;
	lc_diag why = { "" };
	if (lc_synth_from_poses(plan->poses, plan->n, &set, &why) < 0)
		return LC_ENOMEM;
	const lc_synth_noise noise = { nm->pixel_sigma, nm->hand_sigma_mm, nm->hand_sigma_deg };
	int rc = 0;
	for (int t = 0; t < trials && rc == 0; t++) {
		lc_diag diag = { "" };
		if ((rc = lc_synth_observe(truth, &set, points, &noise, seed + (uint64_t)t, &diag)) < 0) {
			fprintf(stderr, "bench_plan: trial %d: %s\n", t, diag.msg);
			break;
		}
		lc_solver_options opt;
		lc_solver_options_default(&opt);
		opt.image_width = truth->camera.width;
		opt.image_height = truth->camera.height;
		opt.compute_covariance = 0;
		opt.hand_sigma_mm = nm->hand_sigma_mm;
		opt.hand_sigma_deg = nm->hand_sigma_deg;
		opt.pixel_sigma = nm->pixel_sigma;
		lc_solver *s = lc_solver_create(&opt);
		if (!s) {
			rc = LC_ENOMEM;
			break;
		}
		for (size_t i = 0; i < set.n; i++)
			lc_solver_add_sample(s, &set.samples[i]);
		lc_solution sol;
		if (lc_solver_solve(s, &sol) < 0 || !sol.converged) {
			m->failed++;
		} else {
			m->trials++;
			m->fu_ss += pow(sol.refined.camera.fu - truth->camera.fu, 2);
			for (int p = 0; p < truth->n_planes; p++)
				m->pos_ms[p] += lc_positioning_ms(&sol.refined, truth, p);
		}
		lc_solver_free(s);
	}
	for (int p = 0; p < truth->n_planes && m->trials; p++)
		m->pos_ms[p] /= m->trials;
	if (m->trials)
		m->fu_ss /= m->trials;
	lc_synth_free(&set);
	return rc;
}

static void report(const char *name, const lc_cell *truth, const lc_plan *plan, const lc_prediction *pr,
		   const measured *m, double *pred_rms, double *meas_rms)
{
	double sp = 0, sm = 0;
	printf("%-9s %5zu poses, step %.1f mm: fu sigma predicted %.3g px, measured %.3g px (%d trials, %d failed)\n",
	       name, plan->n, plan->step_mm, pr->sigma.fu, sqrt(m->fu_ss), m->trials, m->failed);
	for (int p = 0; p < truth->n_planes; p++) {
		const double meas = sqrt(m->pos_ms[p]);
		printf("  plane %d positioning RMS: predicted %.4f mm, measured %.4f mm, predicted/measured %.3f\n", p,
		       pr->positioning_mm[p], meas, pr->positioning_mm[p] / meas);
		sp += pr->positioning_mm[p] * pr->positioning_mm[p];
		sm += m->pos_ms[p];
	}
	*pred_rms = sqrt(sp / truth->n_planes);
	*meas_rms = sqrt(sm / truth->n_planes);
	printf("  all planes: predicted %.4f mm, measured %.4f mm, predicted/measured %.3f\n", *pred_rms, *meas_rms,
	       *pred_rms / *meas_rms);
}

/* A plan's worst-plane predicted positioning error as --plan predicts it
 * (the stripe density the detector delivers); NaN if it cannot. */
static double worst_predicted(const lc_plan *plan, const lc_config *cfg, const lc_noise_model *nm)
{
	lc_prediction p;
	return lc_predict_plan(&cfg->nominal, plan, nm, 0, &p, NULL) < 0 ? NAN : lc_prediction_worst_mm(&p);
}

int main(void)
{
	lc_log_level = LC_LOG_WARN;
	const char *e;
	const uint64_t seed = (e = getenv("LC_SEED")) && *e ? strtoull(e, NULL, 0) : 8;
	const int trials = (e = getenv("LC_TRIALS")) && *e ? atoi(e) : 40;
	const int points = (e = getenv("LC_POINTS")) && *e ? atoi(e) : 100;
	lc_noise_model nm = { 0.3, 0, 0 };
	if ((e = getenv("LC_PX")) && *e)
		nm.pixel_sigma = atof(e);
	if ((e = getenv("LC_HAND")) && *e && sscanf(e, "%lf,%lf", &nm.hand_sigma_mm, &nm.hand_sigma_deg) != 2) {
		fprintf(stderr, "bench_plan: LC_HAND must be MM,DEG\n");
		return 2;
	}
	lc_config cfg;
	lc_diag diag = { "" };
	if (lc_config_load_builtin(&cfg, &diag) < 0) {
		fprintf(stderr, "bench_plan: %s\n", diag.msg);
		return 1;
	}
	cfg.solver.pixel_sigma = nm.pixel_sigma;
	cfg.solver.hand_sigma_mm = nm.hand_sigma_mm;
	cfg.solver.hand_sigma_deg = nm.hand_sigma_deg;
	const lc_cell *truth = &cfg.nominal;
	printf("bench_plan: built-in simulated cell (%dx%d, %d planes), plan %d x %d x %d, noise %.3g px, hand %.3g mm "
	       "%.3g deg, %d stripe points per image, %d trials, seed %llu (LC_SEED)\n",
	       truth->camera.width, truth->camera.height, truth->n_planes, cfg.plan.groups, cfg.plan.directions,
	       cfg.plan.steps, nm.pixel_sigma, nm.hand_sigma_mm, nm.hand_sigma_deg, points, trials,
	       (unsigned long long)seed);

	lc_plan def, opt;
	lc_prediction pd, po;
	if (lc_plan_build_default(&cfg, &def, &diag) < 0 ||
	    lc_predict_plan(&cfg.nominal, &def, &nm, points, &pd, &diag) < 0) {
		fprintf(stderr, "bench_plan: default plan: %s\n", diag.msg);
		return 1;
	}
	double t0 = now_s();
	lc_plan_optimise_report rep;
	lc_prediction po_det;
	if (lc_plan_optimise(&cfg, &nm, NULL, &opt, &po_det, &rep, &diag) < 0 ||
	    lc_predict_plan(&cfg.nominal, &opt, &nm, points, &po, &diag) < 0) {
		fprintf(stderr, "bench_plan: optimisation: %s\n", diag.msg);
		return 1;
	}
	const double t_opt = now_s() - t0;
	/* the baseline in the same run: the search with the full prediction per
	 * candidate, as before the predictor (issue 17 item 12) */
	lc_plan_optimise_options slow;
	lc_plan_optimise_options_default(&slow);
	slow.full_prediction = 1;
	lc_plan base;
	lc_prediction pb_det;
	lc_plan_optimise_report rep_b;
	t0 = now_s();
	if (lc_plan_optimise(&cfg, &nm, &slow, &base, &pb_det, &rep_b, &diag) < 0) {
		fprintf(stderr, "bench_plan: baseline optimisation: %s\n", diag.msg);
		return 1;
	}
	const double t_base = now_s() - t0;
	double rb = 0, rf = 0;
	for (int q = 0; q < pb_det.n_planes; q++)
		rb += pb_det.positioning_mm[q] * pb_det.positioning_mm[q],
			rf += po_det.positioning_mm[q] * po_det.positioning_mm[q];
	rb = sqrt(rb / pb_det.n_planes), rf = sqrt(rf / po_det.n_planes);
	printf("optimiser: %.2f s (baseline, full prediction per candidate: %.2f s; time ratio %.3f); predicted "
	       "positioning RMS of the plan found %.4f mm (baseline %.4f mm; ratio %.3f)\n",
	       t_opt, t_base, t_opt / t_base, rf, rb, rf / rb);
	lc_plan_free(&base);
	printf("optimisation: %d predictions (%d infeasible) in %.1f s; shape: tilt %.1f deg, azimuth %.1f deg, "
	       "step %.1f mm, directions",
	       rep.evaluations, rep.infeasible, t_opt, rep.shape.tilt_deg, rep.shape.azimuth_deg, rep.shape.step_mm);
	for (int j = 0; j < rep.shape.directions; j++)
		printf(" (%.0f, %.0f)", rep.shape.dir_deg[j][0], rep.shape.dir_deg[j][1]);
	printf(" deg\n");

	/* Robot time (issue 21): the default plan in the design order and in the
	 * run's order, and the shortest optimised plan that predicts the
	 * default's worst-plane positioning error or better */
	lc_motion_model mm;
	lc_robot_time rt_design, rt_order, rt_short;
	lc_motion_model_of_config(&cfg, &def, &mm);
	lc_plan_robot_time(&def, &mm, &rt_design);
	lc_plan ord = { 0 }, shortest = { 0 };
	lc_prediction ps;
	if (lc_plan_copy(&def, &ord, &diag) < 0 || lc_plan_order_travel(&ord, &mm, &diag) < 0) {
		fprintf(stderr, "bench_plan: order: %s\n", diag.msg);
		return 1;
	}
	lc_plan_robot_time(&ord, &mm, &rt_order);
	/* the target plan chosen for the noise it is measured with: a config
	 * stating no hand accuracy would have --plan assume a typical arm's
	 * (lc_noise_model_from_config), so an exact hand is stated as a
	 * negligible one */
	lc_config ct = cfg;
	ct.solver.hand_sigma_mm = nm.hand_sigma_mm > 0 ? nm.hand_sigma_mm : 1e-4;
	ct.solver.hand_sigma_deg = nm.hand_sigma_deg > 0 ? nm.hand_sigma_deg : 1e-5;
	lc_noise_model nm_plan; /* the noise plan.target_mm assumes */
	lc_noise_model_from_config(&ct, &nm_plan);
	const double worst_def = worst_predicted(&def, &ct, &nm_plan);
	ct.plan.optimise = 1;
	ct.plan.target_mm = worst_def;
	if (lc_plan_build_predicted(&ct, &shortest, &ps, &diag) < 0) {
		fprintf(stderr, "bench_plan: plan.target_mm %.4f: %s\n", worst_def, diag.msg);
		return 1;
	}
	lc_plan_robot_time(&shortest, &mm, &rt_short);
	const double worst_short = worst_predicted(&shortest, &cfg, &nm_plan);
	printf("robot time (%.0f mm/s, %.0f deg/s, %.2f s settling): default plan %zu poses %.1f s in the design "
	       "order, %.1f s ordered (ratio %.3f); optimised plan.target_mm %.4f: %zu poses predicting %.4f mm in "
	       "%.1f s (ratio %.3f to the default in the design order)\n",
	       mm.speed_mm_s, mm.angular_deg_s, mm.settle_s, def.n, rt_design.total_s, rt_order.total_s,
	       rt_order.total_s / rt_design.total_s, worst_def, shortest.n, worst_short, rt_short.total_s,
	       rt_short.total_s / rt_design.total_s);

	measured md, mo, ms;
	if (measure(truth, &shortest, points, &nm, trials, seed + 200000, &ms) < 0)
		return 1;
	double psh_rms, msh_rms;
	lc_prediction ps_bench; /* at the bench's noise, as the measurement */
	if (lc_predict_plan(&cfg.nominal, &shortest, &nm, points, &ps_bench, &diag) < 0) {
		fprintf(stderr, "bench_plan: target plan: %s\n", diag.msg);
		return 1;
	}
	report("target", truth, &shortest, &ps_bench, &ms, &psh_rms, &msh_rms);
	lc_plan_free(&ord);
	lc_plan_free(&shortest);
	if (measure(truth, &def, points, &nm, trials, seed, &md) < 0 ||
	    measure(truth, &opt, points, &nm, trials, seed + 100000, &mo) < 0)
		return 1;
	double pd_rms, md_rms, po_rms, mo_rms;
	report("default", truth, &def, &pd, &md, &pd_rms, &md_rms);
	report("optimised", truth, &opt, &po, &mo, &po_rms, &mo_rms);
	printf("optimised / default positioning RMS: predicted %.3f, measured %.3f\n", po_rms / pd_rms, mo_rms / md_rms);
	lc_plan_free(&def);
	lc_plan_free(&opt);
	lc_config_free(&cfg);
	return md.failed || mo.failed || ms.failed ? 1 : 0;
}
