/* Motion plan: the step length (step_mm: auto), the safety envelope, the
 * plan as a table. The poses themselves are designed in src/plan/design.c. */
#include "lasercal/plan.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "lasercal/link.h"

/* Margin on the longest feasible step: the nominal cell is only roughly right. */
#define AUTO_STEP_MARGIN 0.8
#define AUTO_STEP_MAX_MM 150.0
#define AUTO_STEP_MIN_MM 1.0

int lc_safety_check_position(const lc_safety_config *s, const double t[3], lc_diag *diag)
{
	static const char axis[] = "xyz";
	for (int i = 0; i < 3; i++) {
		if (!isfinite(t[i]))
			return lc_fail(diag, LC_EINVAL, "position is not a finite number");
		if (t[i] < s->box_min[i] || t[i] > s->box_max[i]) {
			int high = t[i] > s->box_max[i];
			/* the way out: the limit to move if the arm may go there */
			return lc_fail(diag, LC_EINVAL,
				       "%c = %.1f mm is outside the safety box [%.1f, %.1f] (if the arm may "
				       "go there, %s safety.box.%s[%d] %s %.0f, with room for the plan's steps)",
				       axis[i], t[i], s->box_min[i], s->box_max[i], high ? "raise" : "lower",
				       high ? "max" : "min", i, high ? "above" : "below",
				       high ? ceil(t[i]) : floor(t[i]));
		}
	}
	double d2 = 0;
	for (int i = 0; i < 3; i++)
		d2 += (t[i] - s->reach_centre[i]) * (t[i] - s->reach_centre[i]);
	if (sqrt(d2) > s->reach_mm)
		return lc_fail(diag, LC_EINVAL,
			       "%.1f mm from the shoulder is beyond the reach of %.1f mm (check "
			       "safety.reach against the arm's data sheet)",
			       sqrt(d2), s->reach_mm);
	return 0;
}

int lc_plan_check_safety(const lc_safety_config *s, const lc_plan *plan, const lc_rigid *from,
			 lc_diag *diag)
{
	lc_diag why = { "" };
	if (!(plan->speed_mm_s > 0) || plan->speed_mm_s > s->max_speed_mm_s)
		return lc_fail(diag, LC_EINVAL,
			       "speed %.1f mm/s exceeds the safety limit of %.1f mm/s (lower plan.speed_mm_s)",
			       plan->speed_mm_s, s->max_speed_mm_s);
	if (from && lc_safety_check_position(s, from->t, &why) < 0)
		return lc_fail(diag, LC_EINVAL, "the robot's current pose: %s; else jog the arm inside "
			       "the envelope first", why.msg);
	for (size_t i = 0; i < plan->n; i++) {
		const lc_sample *p = &plan->poses[i];
		if (lc_safety_check_position(s, p->hand.t, &why) < 0)
			return lc_fail(diag, LC_EINVAL,
				       "pose %zu (plane %d, group %d, direction %d, step %d): %s; else "
				       "put the working plane poses nearer the arm (cell.working_planes) "
				       "or shorten plan.step_mm", i,
				       p->plane, p->group, p->direction, p->step, why.msg);
	}
	return 0;
}

void lc_plan_shape_of_config(const lc_config *cfg, double step_mm, lc_plan_shape *shape)
{
	lc_plan_shape_default(shape);
	shape->groups = cfg->plan.groups;
	shape->directions = cfg->plan.directions;
	shape->steps = cfg->plan.steps;
	shape->step_mm = step_mm;
}

static int plan_at_step(const lc_config *cfg, double step_mm, lc_plan *plan, lc_diag *diag)
{
	lc_plan_shape shape;
	lc_plan_shape_of_config(cfg, step_mm, &shape);
	return lc_plan_from_shape(cfg, &shape, plan, diag);
}

int lc_plan_from_shape(const lc_config *cfg, const lc_plan_shape *shape, lc_plan *plan, lc_diag *diag)
{
	LC_TRY(lc_plan_design(&cfg->nominal, shape, plan, diag));
	plan->speed_mm_s = cfg->plan.speed_mm_s;
	return 0;
}

/* Feasible = every stripe in view of the nominal camera and every pose inside
 * the envelope. */
static int feasible(const lc_config *cfg, double step_mm, lc_plan *plan, lc_diag *diag)
{
	int rc = plan_at_step(cfg, step_mm, plan, diag);
	if (rc < 0)
		return rc;
	return lc_plan_check_safety(&cfg->safety, plan, NULL, diag);
}

int lc_plan_build_default(const lc_config *cfg, lc_plan *plan, lc_diag *diag)
{
	memset(plan, 0, sizeof *plan);
	if (cfg->plan.step_mm > 0) {
		int rc = feasible(cfg, cfg->plan.step_mm, plan, diag);
		if (rc < 0)
			lc_plan_free(plan);
		return rc;
	}
	/* Accuracy grows steeply with the translation length: take the longest
	 * feasible step (bisection; feasibility shrinks as steps grow). */
	lc_diag why = { "" };
	double lo = AUTO_STEP_MIN_MM, hi = AUTO_STEP_MAX_MM;
	if (feasible(cfg, lo, plan, &why) < 0) {
		lc_plan_free(plan);
		return lc_fail(diag, LC_EINVAL, "no feasible plan even with %.0f mm steps: %s", lo, why.msg);
	}
	if (feasible(cfg, hi, plan, &why) == 0) {
		lo = hi;
	} else {
		for (int it = 0; it < 14; it++) {
			double mid = 0.5 * (lo + hi);
			if (feasible(cfg, mid, plan, &why) == 0)
				lo = mid;
			else
				hi = mid;
		}
	}
	double step = floor(AUTO_STEP_MARGIN * lo * 10) / 10;
	if (step < AUTO_STEP_MIN_MM)
		step = AUTO_STEP_MIN_MM;
	int rc = feasible(cfg, step, plan, diag);
	if (rc < 0)
		lc_plan_free(plan);
	return rc;
}

void lc_plan_print(FILE *out, const lc_plan *plan)
{
	fprintf(out, "# %zu poses, %d plane poses, step %.1f mm, speed %.0f mm/s\n", plan->n, plan->n_planes,
		plan->step_mm, plan->speed_mm_s);
	fprintf(out, "# %5s %5s %5s %4s %4s %9s %9s %9s %9s %9s %9s\n", "pose", "plane", "group", "dir", "step",
		"x", "y", "z", "rx", "ry", "rz");
	for (size_t i = 0; i < plan->n; i++) {
		const lc_sample *p = &plan->poses[i];
		double x[6];
		lc_staubli_from_rigid(&p->hand, x);
		fprintf(out, "  %5zu %5d %5d %4d %4d %9.3f %9.3f %9.3f %9.4f %9.4f %9.4f\n", i, p->plane, p->group,
			p->direction, p->step, x[0], x[1], x[2], x[3], x[4], x[5]);
	}
}

void lc_plan_free(lc_plan *plan)
{
	free(plan->poses);
	plan->poses = NULL;
	plan->n = 0;
}

int lc_plan_copy_poses(const lc_plan *src, const size_t *idx, size_t n, lc_plan *dst, lc_diag *diag)
{
	lc_plan p = *src;
	p.n = n;
	p.poses = malloc((n ? n : 1) * sizeof *p.poses);
	if (!p.poses)
		return lc_fail(diag, LC_ENOMEM, "out of memory for a plan of %zu poses", n);
	for (size_t i = 0; i < n; i++) {
		size_t k = idx ? idx[i] : i;
		if (k >= src->n) {
			free(p.poses);
			return lc_fail(diag, LC_EINVAL, "pose %zu is not in the plan of %zu poses", k, src->n);
		}
		p.poses[i] = src->poses[k];
	}
	*dst = p;
	return 0;
}
