/* The way out of a plan the Cramer-Rao bound cannot determine: which keys of
 * the configuration to change. What each shape can determine was measured on
 * the built-in cell: one working-plane pose leaves the camera's position and
 * the plane offset undetermined, one hand orientation per plane the laser
 * plane in the hand, fewer than three translation directions the laser
 * plane's tilt against its offset. */
#include "lasercal/plan.h"

#include <stdio.h>
#include <string.h>

void lc_plan_degenerate_hint(const lc_config *cfg, lc_diag *diag)
{
	char hint[256] = "";
	size_t n = 0;
#define ADD(...) (n += (size_t)snprintf(hint + n, n < sizeof hint ? sizeof hint - n : 0, __VA_ARGS__))
	if (cfg->nominal.n_planes < 2)
		ADD("%sgive at least 2 working-plane poses (cell.working_planes)", n ? "; " : "");
	if (cfg->plan.groups < 2)
		ADD("%suse plan.groups >= 2 (hand orientations per plane)", n ? "; " : "");
	if (cfg->plan.directions < 3)
		ADD("%suse plan.directions: 3 (translation directions per orientation)", n ? "; " : "");
	if (!n)
		ADD("use more plan.groups or plan.steps, a longer plan.step_mm (or step_mm: auto)%s",
		    cfg->plan.optimise ? "" : ", or plan.optimise: true");
#undef ADD
	/* the way out is kept even when the refusal fills the buffer */
	size_t used = strlen(diag->msg), need = strlen(hint) + 3;
	if (used + need > sizeof diag->msg)
		used = sizeof diag->msg > need ? sizeof diag->msg - need : 0;
	snprintf(diag->msg + used, sizeof diag->msg - used, "; %s", hint);
}
