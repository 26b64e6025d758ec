/* The robot time a plan costs (lasercal/plan.h, issue 21): a calibration's
 * wall time on a real arm is motion and settling. Each move goes along a
 * straight line at the plan's speed, or takes longer when its orientation
 * change needs more time at the wrist's angular speed; then the arm settles. */
#include <math.h>

#include "lasercal/plan.h"

void lc_motion_model_of_config(const lc_config *cfg, const lc_plan *plan, lc_motion_model *m)
{
	m->speed_mm_s = plan->speed_mm_s > 0 ? plan->speed_mm_s : cfg->plan.speed_mm_s;
	m->angular_deg_s = cfg->plan.angular_speed_deg_s;
	m->settle_s = cfg->plan.settle_s;
}

double lc_rotation_angle_deg(const double Ra[9], const double Rb[9])
{
	/* trace(Ra^T Rb) = 1 + 2 cos(angle) */
	double tr = 0;
	for (int i = 0; i < 9; i++)
		tr += Ra[i] * Rb[i];
	double c = 0.5 * (tr - 1);
	c = c > 1 ? 1 : c < -1 ? -1 : c;
	return acos(c) * 180 / M_PI;
}

double lc_move_time_s(const lc_rigid *a, const lc_rigid *b, const lc_motion_model *m)
{
	double d = 0;
	for (int i = 0; i < 3; i++)
		d += (b->t[i] - a->t[i]) * (b->t[i] - a->t[i]);
	return fmax(sqrt(d) / m->speed_mm_s, lc_rotation_angle_deg(a->R, b->R) / m->angular_deg_s);
}

void lc_plan_robot_time(const lc_plan *plan, const lc_motion_model *m, lc_robot_time *out)
{
	out->travel_s = 0;
	out->settle_s = plan->n ? m->settle_s * (double)plan->n : 0;
	out->plane_changes = 0;
	for (size_t i = 1; i < plan->n; i++) {
		const lc_sample *a = &plan->poses[i - 1], *b = &plan->poses[i];
		out->travel_s += lc_move_time_s(&a->hand, &b->hand, m);
		out->plane_changes += a->plane != b->plane;
	}
	out->total_s = out->travel_s + out->settle_s;
}
