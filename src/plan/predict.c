/* The plan with its predicted uncertainty (include/lasercal/fisher.h):
 * lc_plan_build = the default or the optimised shape, refused when the
 * information matrix is degenerate; and the plan optimisation, coordinate
 * descent over a low-dimensional description of the motion shape, the
 * objective being the predicted positioning error, every candidate checked
 * for view and envelope. */
#include <math.h>
#include <string.h>

#include "lasercal/fisher.h"
#include "lasercal/log.h"
#include "lasercal/plan.h"
#include "lasercal/rng.h"

/* Same margin as lc_plan_build's automatic step: the nominal cell is rough. */
#define STEP_MARGIN 0.8

enum { X_TILT, X_AZIMUTH, X_STEP, X_DIR0 }; /* then azimuth, elevation per direction */
#define MAX_X (X_DIR0 + 6)

typedef struct search {
	const lc_config *cfg;
	const lc_noise_model *noise;
	const lc_plan_optimise_options *opt;
	int nx;
	double lo[MAX_X], hi[MAX_X], step0[MAX_X];
	int evaluations, infeasible;
	lc_plan plan;  /* scratch */
	/* the nominal cell's per-plane work done once for every candidate */
	lc_plan_predictor *pred;
} search;

void lc_plan_optimise_options_default(lc_plan_optimise_options *opt)
{
	opt->max_evaluations = 300;
	opt->restarts = 3;
	opt->seed = 1;
	opt->points_per_stripe = 40;
	opt->full_prediction = 0;
}

static void shape_of(const search *s, const double *x, lc_plan_shape *po)
{
	lc_plan_shape_of_config(s->cfg, x[X_STEP], po);
	po->tilt_deg = x[X_TILT];
	po->azimuth_deg = x[X_AZIMUTH];
	po->custom_directions = 1;
	for (int j = 0; j < 3; j++) {
		po->dir_deg[j][0] = j < po->directions ? x[X_DIR0 + 2 * j] : 0;
		po->dir_deg[j][1] = j < po->directions ? x[X_DIR0 + 2 * j + 1] : 0;
	}
}

/* Every stripe in view and every pose inside the envelope, at the step and at
 * step / STEP_MARGIN. */
static int feasible(search *s, const lc_plan_shape *po, lc_diag *diag)
{
	lc_plan_shape longer = *po;
	longer.step_mm = po->step_mm / STEP_MARGIN;
	LC_TRY(lc_plan_from_shape(s->cfg, &longer, &s->plan, diag));
	LC_TRY(lc_plan_check_safety(&s->cfg->safety, &s->plan, NULL, diag));
	LC_TRY(lc_plan_from_shape(s->cfg, po, &s->plan, diag));
	return lc_plan_check_safety(&s->cfg->safety, &s->plan, NULL, diag);
}

static double objective_of(const lc_prediction *p)
{
	double ss = 0;
	for (int q = 0; q < p->n_planes; q++)
		ss += p->positioning_mm[q] * p->positioning_mm[q];
	return p->n_planes ? sqrt(ss / p->n_planes) : INFINITY;
}

/* The predicted RMS positioning error of shape x; INFINITY when infeasible or
 * degenerate. */
static double evaluate(search *s, const double *x)
{
	for (int i = 0; i < s->nx; i++)
		if (!(x[i] >= s->lo[i] && x[i] <= s->hi[i]))
			return INFINITY;
	s->evaluations++;
	lc_plan_shape po;
	shape_of(s, x, &po);
	lc_diag why = { "" };
	lc_prediction pr;
	/* the objective needs only the positioning error: the contract sigmas'
	 * propagation is skipped, the stripes' arc length tabulated coarsely */
	int rc = feasible(s, &po, &why);
	if (rc == 0)
		rc = s->opt->full_prediction
			     ? lc_predict_plan(&s->cfg->nominal, &s->plan, s->noise, s->opt->points_per_stripe, &pr, &why)
			     : lc_plan_predictor_run(s->pred, &s->plan, s->opt->points_per_stripe,
						     LC_PREDICT_POSITIONING_ONLY | LC_PREDICT_COARSE_ARC, &pr, &why);
	if (rc < 0) {
		s->infeasible++;
		return INFINITY;
	}
	return objective_of(&pr);
}

/* Coordinate descent from x (objective *f) with the given budget. */
static void descend(search *s, double *x, double *f, int budget)
{
	double d[MAX_X];
	for (int i = 0; i < s->nx; i++)
		d[i] = s->step0[i];
	const int stop = s->evaluations + budget;
	for (;;) {
		int improved = 0;
		for (int i = 0; i < s->nx && s->evaluations < stop; i++) {
			for (int sg = -1; sg <= 1; sg += 2) {
				double y[MAX_X];
				memcpy(y, x, sizeof y);
				y[i] += sg * d[i];
				double fy = evaluate(s, y);
				if (fy < *f) {
					/* keep going while it helps */
					for (;;) {
						memcpy(x, y, sizeof y);
						*f = fy;
						improved = 1;
						y[i] += sg * d[i];
						if (s->evaluations >= stop || !((fy = evaluate(s, y)) < *f))
							break;
					}
					break;
				}
			}
		}
		if (s->evaluations >= stop)
			return;
		if (!improved) {
			int all_small = 1;
			for (int i = 0; i < s->nx; i++) {
				d[i] *= 0.5;
				all_small &= d[i] < s->step0[i] / 16;
			}
			if (all_small)
				return;
		}
	}
}

int lc_plan_optimise(const lc_config *cfg, const lc_noise_model *noise, const lc_plan_optimise_options *opt_in,
		     lc_plan *plan, lc_prediction *pred, lc_plan_optimise_report *rep, lc_diag *diag)
{
	lc_plan_optimise_options opt;
	if (opt_in)
		opt = *opt_in;
	else
		lc_plan_optimise_options_default(&opt);
	memset(plan, 0, sizeof *plan);
	search s = { .cfg = cfg, .noise = noise, .opt = &opt };
	memset(&s.plan, 0, sizeof s.plan);
	LC_TRY(lc_plan_predictor_create(&cfg->nominal, noise, &s.pred, diag));

	/* the start: the default shape at the step lc_plan_build chooses */
	lc_plan start;
	int rc = lc_plan_build_default(cfg, &start, diag);
	if (rc < 0) {
		lc_plan_predictor_free(s.pred);
		return rc;
	}
	const double step = start.step_mm;
	lc_plan_free(&start);

	const int nd = cfg->plan.directions;
	s.nx = X_DIR0 + 2 * nd;
	static const double dflt_dir[3][2] = { { 45, 0 }, { -45, 0 }, { -90, 45 } };
	double x0[MAX_X] = { 18, 0, step };
	s.lo[X_TILT] = 3, s.hi[X_TILT] = 60, s.step0[X_TILT] = 6;
	s.lo[X_AZIMUTH] = -90, s.hi[X_AZIMUTH] = 90, s.step0[X_AZIMUTH] = 15;
	s.lo[X_STEP] = 1, s.hi[X_STEP] = 150, s.step0[X_STEP] = 0.25 * step;
	for (int j = 0; j < nd; j++) {
		x0[X_DIR0 + 2 * j] = dflt_dir[j][0];
		x0[X_DIR0 + 2 * j + 1] = dflt_dir[j][1];
		s.lo[X_DIR0 + 2 * j] = -180, s.hi[X_DIR0 + 2 * j] = 180, s.step0[X_DIR0 + 2 * j] = 20;
		s.lo[X_DIR0 + 2 * j + 1] = -70, s.hi[X_DIR0 + 2 * j + 1] = 70, s.step0[X_DIR0 + 2 * j + 1] = 15;
	}
	double f0 = evaluate(&s, x0);
	double best[MAX_X], fbest = f0;
	memcpy(best, x0, sizeof best);
	const int per_run = opt.max_evaluations / (1 + (opt.restarts > 0 ? opt.restarts : 0));
	double x[MAX_X], f = f0;
	memcpy(x, x0, sizeof x);
	descend(&s, x, &f, per_run);
	LC_LOG(LC_LOG_DEBUG, "plan optimisation: default start: %.4g -> %.4g mm (%d predictions)", f0, f, s.evaluations);
	if (f < fbest)
		fbest = f, memcpy(best, x, sizeof best);
	lc_rng rng;
	lc_rng_seed(&rng, opt.seed);
	for (int r = 0; r < opt.restarts && s.evaluations < opt.max_evaluations; r++) {
		/* a random feasible start (a few draws), then descent */
		f = INFINITY;
		for (int tries = 0; tries < 10 && !isfinite(f); tries++) {
			for (int i = 0; i < s.nx; i++)
				x[i] = s.lo[i] + (s.hi[i] - s.lo[i]) * lc_rng_uniform(&rng);
			x[X_STEP] = step * (0.3 + 0.9 * lc_rng_uniform(&rng));
			f = evaluate(&s, x);
		}
		if (!isfinite(f))
			continue;
		int left = opt.max_evaluations - s.evaluations;
		double fstart = f;
		descend(&s, x, &f, per_run < left ? per_run : left);
		LC_LOG(LC_LOG_DEBUG, "plan optimisation: random start %d: %.4g -> %.4g mm (%d predictions)", r, fstart, f,
		       s.evaluations);
		if (f < fbest)
			fbest = f, memcpy(best, x, sizeof best);
	}
	lc_plan_free(&s.plan);
	lc_plan_predictor_free(s.pred);
	if (!isfinite(fbest)) {
		lc_fail(diag, LC_EDEGENERATE, "plan optimisation: no feasible, determined plan found");
		if (diag)
			lc_plan_degenerate_hint(cfg, diag);
		return LC_EDEGENERATE;
	}

	lc_plan_shape po;
	shape_of(&s, best, &po);
	LC_TRY(lc_plan_from_shape(cfg, &po, plan, diag));
	rc = lc_plan_check_safety(&cfg->safety, plan, NULL, diag);
	if (rc == 0)
		rc = lc_predict_plan(&cfg->nominal, plan, noise, 0, pred, diag);
	if (rc < 0) {
		lc_plan_free(plan);
		return rc;
	}
	if (rep) {
		rep->shape = po;
		rep->start_mm = f0;
		rep->best_mm = fbest;
		rep->evaluations = s.evaluations;
		rep->infeasible = s.infeasible;
	}
	LC_LOG(LC_LOG_INFO, "plan optimisation: %d predictions (%d infeasible), positioning %.4g -> %.4g mm", s.evaluations,
	       s.infeasible, f0, fbest);
	return 0;
}

int lc_noise_model_from_config(const lc_config *cfg, lc_noise_model *nm)
{
	nm->pixel_sigma = cfg->solver.pixel_sigma > 0 ? cfg->solver.pixel_sigma : cfg->plan.pixel_sigma;
	const int configured = cfg->solver.hand_sigma_mm > 0 || cfg->solver.hand_sigma_deg > 0;
	/* not configured: the solve estimates it, the prediction assumes a typical arm */
	nm->hand_sigma_mm = configured ? cfg->solver.hand_sigma_mm : LC_TYPICAL_HAND_SIGMA_MM;
	nm->hand_sigma_deg = configured ? cfg->solver.hand_sigma_deg : LC_TYPICAL_HAND_SIGMA_DEG;
	return configured;
}

int lc_plan_build_predicted(const lc_config *cfg, lc_plan *plan, lc_prediction *pred, lc_diag *diag)
{
	lc_noise_model nm;
	lc_noise_model_from_config(cfg, &nm);
	int rc;
	if (cfg->plan.target_mm > 0) { /* the shortest plan that reaches it */
		lc_plan_choice pick;
		LC_TRY(lc_plan_choose_target(cfg, cfg->plan.target_mm, NULL, 0, &pick, diag));
		return lc_plan_build_choice(cfg, &pick, plan, pred, diag);
	}
	if (cfg->plan.optimise) {
		rc = lc_plan_optimise(cfg, &nm, NULL, plan, pred, NULL, diag);
	} else if ((rc = lc_plan_build_default(cfg, plan, diag)) == 0 && cfg->nominal.laser == LC_LASER_POINT) {
		/* no Cramer-Rao model of the spot (lasercal/fisher.h is the stripe's):
		 * the plan is checked for view and envelope only */
		memset(pred, 0, sizeof *pred);
	} else if (rc == 0) {
		lc_diag why = { "" };
		if ((rc = lc_predict_plan(&cfg->nominal, plan, &nm, 0, pred, &why)) < 0) {
			lc_plan_free(plan);
			lc_fail(diag, rc, "%s", why.msg);
			if (rc == LC_EDEGENERATE && diag)
				lc_plan_degenerate_hint(cfg, diag); /* the way out (src/plan/way_out.c) */
		}
	}
	if (rc == 0 && cfg->plan.order_travel) {
		lc_motion_model mm;
		lc_motion_model_of_config(cfg, plan, &mm);
		if ((rc = lc_plan_order_travel(plan, &mm, diag)) != 0)
			lc_plan_free(plan);
	}
	/* A plan that cannot determine the cell (or whose stripes leave the
	 * view at a fixed step_mm) is the configuration's plan refused before
	 * anything moves: a configuration error. */
	if (rc == LC_EDEGENERATE)
		return LC_EINVAL;
	return rc;
}

int lc_plan_build(const lc_config *cfg, lc_plan *plan, lc_diag *diag)
{
	lc_prediction pr;
	return lc_plan_build_predicted(cfg, plan, &pr, diag);
}
