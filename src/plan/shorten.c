/* Shortening a plan's translations to a target (lasercal/fisher.h, issue
 * 21): travel grows with the translation spans, the predicted positioning
 * error falls with them, so a plan that predicts better than plan.target_mm
 * has spans to spare. The same shape at the shortest step that still
 * predicts the target, found by bisection on the step; every step tried is
 * checked as the optimiser checks its candidates (view at the step and at
 * step / 0.8, the envelope) and predicted at the detector's density, so the
 * step returned is one that was verified. */
#include <math.h>
#include <string.h>

#include "lasercal/fisher.h"
#include "lasercal/plan.h"

#define SHORTEN_MIN_FRACTION 0.3 /* spans under this lose most of the accuracy */
#define SHORTEN_ITERATIONS 7     /* the step to 0.7 / 2^7 ~ 0.5 % of the start */
#define STEP_MARGIN 0.8          /* as the optimiser's and lc_plan_build's */

double lc_prediction_rms_mm(const lc_prediction *p)
{
	double ss = 0;
	int n = 0;
	for (int i = 0; i < p->n_planes; i++)
		if (isfinite(p->positioning_mm[i]))
			ss += p->positioning_mm[i] * p->positioning_mm[i], n++;
	return n ? sqrt(ss / n) : NAN;
}

/* 0 with *w the worst plane's prediction and *rms the RMS over the planes
 * when the shape is feasible and determined; > 0 when not (not a
 * candidate); < 0 on LC_ENOMEM. */
static int try_step(const lc_config *cfg, const lc_noise_model *noise, const lc_plan_shape *sh, lc_plan *scratch,
		    lc_prediction *pr, double *w, double *rms)
{
	lc_plan_shape longer = *sh;
	longer.step_mm = sh->step_mm / STEP_MARGIN;
	int rc = lc_plan_from_shape(cfg, &longer, scratch, NULL);
	if (rc == 0)
		rc = lc_plan_check_safety(&cfg->safety, scratch, NULL, NULL);
	if (rc == 0)
		rc = lc_plan_from_shape(cfg, sh, scratch, NULL);
	if (rc == 0)
		rc = lc_plan_check_safety(&cfg->safety, scratch, NULL, NULL);
	if (rc == 0)
		rc = lc_predict_plan(&cfg->nominal, scratch, noise, 0, pr, NULL);
	if (rc == LC_ENOMEM)
		return rc;
	if (rc < 0)
		return 1;
	*w = lc_prediction_worst_mm(pr);
	*rms = lc_prediction_rms_mm(pr);
	return isfinite(*w) && *w > 0 && isfinite(*rms) ? 0 : 1;
}

int lc_plan_shorten(const lc_config *cfg, const lc_noise_model *noise, double target_mm, double rms_max_mm,
		    lc_plan_shape *shape, lc_prediction *pred, lc_diag *diag)
{
	lc_plan scratch = { 0 };
	lc_prediction pr, best_pr;
	double w, rms;
	lc_plan_shape sh = *shape;
	int rc = try_step(cfg, noise, &sh, &scratch, &best_pr, &w, &rms);
#define MEETS (w <= target_mm && (!(rms_max_mm > 0) || rms <= rms_max_mm))
	if (rc != 0 || !MEETS) {
		lc_plan_free(&scratch);
		if (rc < 0)
			return lc_fail(diag, rc, "plan shortening: out of memory");
		return 0;
	}
	/* invariant: hi meets the target; lo is the shortest step tried */
	double hi = sh.step_mm, lo = SHORTEN_MIN_FRACTION * sh.step_mm;
	for (int it = 0; it < SHORTEN_ITERATIONS; it++) {
		sh.step_mm = 0.5 * (lo + hi);
		rc = try_step(cfg, noise, &sh, &scratch, &pr, &w, &rms);
		if (rc < 0) {
			lc_plan_free(&scratch);
			return lc_fail(diag, rc, "plan shortening: out of memory");
		}
		if (rc == 0 && MEETS)
			hi = sh.step_mm, best_pr = pr;
		else
			lo = sh.step_mm;
	}
#undef MEETS
	lc_plan_free(&scratch);
	const int shortened = hi < shape->step_mm;
	shape->step_mm = hi;
	if (pred)
		*pred = best_pr;
	return shortened;
}
