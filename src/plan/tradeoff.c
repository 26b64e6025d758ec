/* Accuracy per minute of robot time (lasercal/plan.h, issue 21): the
 * config's plan against the same plan with fewer hand orientations or fewer
 * steps, each built as the run would build it (optimised when plan.optimise,
 * in the run's order), with its predicted positioning error and robot time;
 * and plan.target_mm, the shortest of them that reaches a predicted error. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "lasercal/fisher.h"
#include "lasercal/plan.h"

double lc_prediction_worst_mm(const lc_prediction *p)
{
	double w = 0;
	for (int i = 0; i < p->n_planes; i++)
		if (isfinite(p->positioning_mm[i]))
			w = fmax(w, p->positioning_mm[i]);
	return w;
}

void lc_plan_choice_apply(const lc_plan_choice *c, lc_config *cfg)
{
	cfg->plan.target_mm = 0;
	cfg->plan.groups = c->groups;
	cfg->plan.steps = c->steps;
}

int lc_plan_tradeoff(const lc_config *cfg, lc_plan_choice *rows, size_t cap, size_t *n, lc_diag *diag)
{
	*n = 0;
	lc_config c = *cfg; /* a shallow copy: only its plan keys change */
	c.plan.target_mm = 0;
	/* up to 4 orientation counts (not under 2: one orientation cannot
	 * determine the cell) by up to 6 step counts */
	const int G = cfg->plan.groups, K = cfg->plan.steps;
	for (int g = G; g == G || (g >= 2 && g > G - 4); g--)
		for (int k = K; k >= 1 && k > K - 6; k--) {
			if (*n >= cap)
				return 0;
			c.plan.groups = g;
			c.plan.steps = k;
			lc_plan plan = { 0 };
			lc_prediction pred;
			lc_diag why = { "" };
			lc_plan_choice *r = &rows[*n];
			memset(r, 0, sizeof *r);
			r->groups = g;
			r->directions = cfg->plan.directions;
			r->steps = k;
			int rc = lc_plan_build_predicted(&c, &plan, &pred, &why);
			if (rc == LC_ENOMEM)
				return lc_fail(diag, rc, "%s", why.msg);
			if (rc < 0) {
				if (g == G && k == K) /* the config's own plan must build */
					return lc_fail(diag, rc, "%s", why.msg);
				continue; /* undetermined or out of view: not a choice */
			}
			lc_motion_model mm;
			lc_robot_time rt;
			lc_motion_model_of_config(&c, &plan, &mm);
			lc_plan_robot_time(&plan, &mm, &rt);
			r->poses = plan.n;
			r->positioning_mm = lc_prediction_worst_mm(&pred);
			r->robot_s = rt.total_s;
			lc_plan_free(&plan);
			(*n)++;
		}
	return 0;
}

int lc_plan_choose_target(const lc_config *cfg, double target_mm, const lc_plan_choice *known, size_t n_known,
			  lc_plan_choice *chosen, lc_diag *diag)
{
	lc_plan_choice own[LC_PLAN_CHOICES_MAX];
	const lc_plan_choice *rows = known;
	size_t n = n_known;
	if (!known) {
		LC_TRY(lc_plan_tradeoff(cfg, own, LC_PLAN_CHOICES_MAX, &n, diag));
		rows = own;
	}
	const lc_plan_choice *best = NULL, *closest = NULL;
	for (size_t i = 0; i < n; i++) {
		if (rows[i].positioning_mm <= target_mm && (!best || rows[i].robot_s < best->robot_s))
			best = &rows[i];
		if (!closest || rows[i].positioning_mm < closest->positioning_mm)
			closest = &rows[i];
	}
	if (!best)
		return lc_fail(diag, LC_EINVAL,
			       "plan.target_mm %g: no plan up to %d groups x %d steps reaches it (the best predicts "
			       "%.4f mm with %zu poses); raise plan.groups or plan.steps, set plan.optimise: true, or "
			       "raise plan.target_mm",
			       target_mm, cfg->plan.groups, cfg->plan.steps, closest ? closest->positioning_mm : NAN,
			       closest ? closest->poses : 0);
	*chosen = *best;
	return 0;
}

void lc_plan_tradeoff_print(FILE *out, const lc_plan_choice *rows, size_t n)
{
	fprintf(out, "# accuracy per minute: the plan and the same plan with fewer orientations or steps\n");
	fprintf(out, "#   groups x directions x steps  poses  positioning_mm (worst plane)  robot_s\n");
	for (size_t i = 0; i < n; i++) {
		/* dominated: another is no slower and no less accurate */
		int dominated = 0;
		for (size_t j = 0; j < n && !dominated; j++)
			dominated = j != i && rows[j].robot_s <= rows[i].robot_s &&
				    rows[j].positioning_mm <= rows[i].positioning_mm &&
				    (rows[j].robot_s < rows[i].robot_s || rows[j].positioning_mm < rows[i].positioning_mm);
		fprintf(out, "#   %6d x %d x %d %19zu  %14.4f %20.0f%s\n", rows[i].groups, rows[i].directions,
			rows[i].steps, rows[i].poses, rows[i].positioning_mm, rows[i].robot_s,
			dominated ? "" : "  (best for its time)");
	}
	fprintf(out, "# plan.target_mm: MM runs the shortest of these that predicts MM or better\n");
}
