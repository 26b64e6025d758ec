/* Accuracy per minute of robot time (lasercal/plan.h, issue 21): the
 * config's plan against plans of no more poses with fewer or more hand
 * orientations or fewer steps, each built as the run would build it
 * (optimised when plan.optimise, in the run's order), with its predicted
 * positioning error and robot time; and plan.target_mm, the plan of least
 * robot time among them that reaches a predicted error, each row's
 * translations first shortened to the target (src/plan/shorten.c). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "lasercal/fisher.h"
#include "lasercal/plan.h"

/* Rows with more hand orientations than the config's: rotations are cheap
 * beside translations, and one step per direction with more orientations can
 * predict as well as more steps with fewer. */
#define TRADEOFF_MORE_GROUPS 2

double lc_prediction_worst_mm(const lc_prediction *p)
{
	double w = 0;
	for (int i = 0; i < p->n_planes; i++)
		if (isfinite(p->positioning_mm[i]))
			w = fmax(w, p->positioning_mm[i]);
	return w;
}

int lc_plan_build_choice(const lc_config *cfg, const lc_plan_choice *choice, lc_plan *plan, lc_prediction *pred,
			 lc_diag *diag)
{
	memset(plan, 0, sizeof *plan);
	lc_noise_model nm;
	lc_noise_model_from_config(cfg, &nm);
	LC_TRY(lc_plan_from_shape(cfg, &choice->shape, plan, diag));
	lc_diag why = { "" };
	int rc = lc_plan_check_safety(&cfg->safety, plan, NULL, diag);
	if (rc == 0 && (rc = lc_predict_plan(&cfg->nominal, plan, &nm, 0, pred, &why)) < 0) {
		lc_fail(diag, rc, "%s", why.msg);
		if (rc == LC_EDEGENERATE && diag)
			lc_plan_degenerate_hint(cfg, diag);
	}
	if (rc == 0 && cfg->plan.order_travel) {
		lc_motion_model mm;
		lc_motion_model_of_config(cfg, plan, &mm);
		rc = lc_plan_order_travel(plan, &mm, diag);
	}
	if (rc < 0)
		lc_plan_free(plan);
	return rc == LC_EDEGENERATE ? LC_EINVAL : rc;
}

/* The RMS over the planes a row may predict at target_mm: the config's plan
 * (the first row, before shortening) scaled to the target, so that at that
 * plan's own error a row is no worse than it on average either. */
static double rms_bound(const lc_plan_choice *first, double target)
{
	return first->best_mm > 0 && isfinite(first->best_rms_mm) ? target * first->best_rms_mm / first->best_mm : INFINITY;
}

static int reaches(const lc_plan_choice *r, const lc_plan_choice *first, double target)
{
	return r->positioning_mm <= target && r->rms_mm <= rms_bound(first, target) * (1 + 1e-12);
}

/* Row (g, d, k) of cfg as the run builds it: optimised or the default shape,
 * then, with a target it beats, shortened to it. first: the config's plan's
 * row (r itself for the first). */
static int build_row(const lc_config *c, const lc_noise_model *nm, double target, const lc_plan_choice *first,
		     lc_plan_choice *r, lc_diag *diag)
{
	lc_plan plan = { 0 };
	lc_prediction pred;
	int rc;
	if (c->plan.optimise) {
		lc_plan_optimise_report rep;
		rc = lc_plan_optimise(c, nm, NULL, &plan, &pred, &rep, diag);
		r->shape = rep.shape;
	} else if ((rc = lc_plan_build_default(c, &plan, diag)) == 0) {
		lc_plan_shape_of_config(c, plan.step_mm, &r->shape);
		rc = lc_predict_plan(&c->nominal, &plan, nm, 0, &pred, diag);
	}
	if (rc < 0) {
		lc_plan_free(&plan);
		return rc;
	}
	r->best_mm = r->positioning_mm = lc_prediction_worst_mm(&pred);
	r->best_rms_mm = r->rms_mm = lc_prediction_rms_mm(&pred);
	/* a fixed plan.step_mm without plan.optimise is the config's to keep */
	if (target > 0 && r->best_mm < target && (c->plan.optimise || !(c->plan.step_mm > 0))) {
		lc_plan_shape sh = r->shape;
		rc = lc_plan_shorten(c, nm, target, rms_bound(first, target), &sh, &pred, diag);
		if (rc < 0) {
			lc_plan_free(&plan);
			return rc;
		}
		if (rc == 1) {
			r->shape = sh;
			r->shortened = 1;
			r->positioning_mm = lc_prediction_worst_mm(&pred);
			r->rms_mm = lc_prediction_rms_mm(&pred);
			rc = lc_plan_from_shape(c, &sh, &plan, diag);
			if (rc < 0) {
				lc_plan_free(&plan);
				return rc;
			}
		}
	}
	lc_motion_model mm;
	lc_robot_time rt;
	lc_motion_model_of_config(c, &plan, &mm);
	rc = c->plan.order_travel ? lc_plan_order_travel(&plan, &mm, diag) : 0;
	lc_plan_robot_time(&plan, &mm, &rt);
	r->poses = plan.n;
	r->robot_s = rt.total_s;
	lc_plan_free(&plan);
	return rc;
}

int lc_plan_tradeoff(const lc_config *cfg, lc_plan_choice *rows, size_t cap, size_t *n, lc_diag *diag)
{
	*n = 0;
	lc_config c = *cfg; /* a shallow copy: only its plan keys change */
	c.plan.target_mm = 0;
	lc_noise_model nm;
	lc_noise_model_from_config(cfg, &nm);
	const double target = cfg->plan.target_mm;
	/* the config's plan first, then fewer groups (not under 2: one
	 * orientation cannot determine the cell) and more, by up to 6 step
	 * counts; never more poses than the config's plan */
	const int G = cfg->plan.groups, K = cfg->plan.steps, D = cfg->plan.directions;
	const long max_poses = (long)G * (1 + (long)D * K);
	int order[16], n_groups = 0;
	for (int g = G; g >= 2 && g > G - 4; g--)
		order[n_groups++] = g;
	if (G < 2)
		order[n_groups++] = G;
	for (int g = G + 1; g <= G + TRADEOFF_MORE_GROUPS && g <= 64; g++)
		order[n_groups++] = g;
	for (int gi = 0; gi < n_groups; gi++)
		for (int k = K; k >= 1 && k > K - 6; k--) {
			const int g = order[gi];
			if ((long)g * (1 + (long)D * k) > max_poses)
				continue;
			if (*n >= cap)
				return 0;
			c.plan.groups = g;
			c.plan.steps = k;
			lc_plan_choice *r = &rows[*n];
			memset(r, 0, sizeof *r);
			r->groups = g;
			r->directions = D;
			r->steps = k;
			lc_diag why = { "" };
			int rc = build_row(&c, &nm, target, *n ? &rows[0] : r, r, &why);
			if (rc == LC_ENOMEM)
				return lc_fail(diag, rc, "%s", why.msg);
			if (rc < 0) {
				if (g == G && k == K) /* the config's own plan must build */
					return lc_fail(diag, rc, "%s", why.msg);
				continue; /* undetermined or out of view: not a choice */
			}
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
		lc_config c = *cfg;
		c.plan.target_mm = target_mm;
		LC_TRY(lc_plan_tradeoff(&c, own, LC_PLAN_CHOICES_MAX, &n, diag));
		rows = own;
	}
	const lc_plan_choice *best = NULL, *closest = NULL;
	for (size_t i = 0; i < n; i++) {
		if (reaches(&rows[i], &rows[0], target_mm) && (!best || rows[i].robot_s < best->robot_s))
			best = &rows[i];
		if (!closest || rows[i].best_mm < closest->best_mm)
			closest = &rows[i];
	}
	if (!best)
		return lc_fail(diag, LC_EINVAL,
			       "plan.target_mm %g: no plan of up to %d groups x %d steps and no more poses reaches it "
			       "(the best predicts %.4f mm with %zu poses, worst plane; reaching it is also an RMS over "
			       "the planes of %.4f mm or better); raise plan.groups or plan.steps, set "
			       "plan.optimise: true, or raise plan.target_mm",
			       target_mm, cfg->plan.groups + TRADEOFF_MORE_GROUPS, cfg->plan.steps,
			       closest ? closest->best_mm : NAN, closest ? closest->poses : 0,
			       n ? rms_bound(&rows[0], target_mm) : NAN);
	*chosen = *best;
	return 0;
}

void lc_plan_tradeoff_print(FILE *out, const lc_plan_choice *rows, size_t n)
{
	fprintf(out, "# accuracy per minute: the plan and plans of no more poses with other numbers of orientations "
		     "or steps\n");
	fprintf(out, "#   groups x directions x steps  poses  positioning_mm (worst plane)  robot_s  step_mm  rms_mm (over "
		     "the planes)\n");
	for (size_t i = 0; i < n; i++) {
		/* dominated: another is no slower and no less accurate */
		int dominated = 0;
		for (size_t j = 0; j < n && !dominated; j++)
			dominated = j != i && rows[j].robot_s <= rows[i].robot_s &&
				    rows[j].positioning_mm <= rows[i].positioning_mm &&
				    (rows[j].robot_s < rows[i].robot_s || rows[j].positioning_mm < rows[i].positioning_mm);
		fprintf(out, "#   %6d x %d x %d %19zu  %14.4f %20.0f %8.1f %8.4f", rows[i].groups, rows[i].directions,
			rows[i].steps, rows[i].poses, rows[i].positioning_mm, rows[i].robot_s, rows[i].shape.step_mm,
			rows[i].rms_mm);
		if (rows[i].shortened)
			fprintf(out, "  (steps shortened to the target from %.4f mm)", rows[i].best_mm);
		fprintf(out, "%s\n", dominated ? "" : "  (best for its time)");
	}
	fprintf(out, "# plan.target_mm: MM runs the shortest of these that predicts MM or better on its worst plane and, "
		     "over the planes, no worse than the first row scaled to MM; its steps as short as still do\n");
}
