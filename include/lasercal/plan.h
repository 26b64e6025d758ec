/* The motion plan of a calibration run (paper Section IV-B): per plane pose,
 * M hand orientations; per orientation a start pose and N translation
 * directions of K steps, designed from the config's nominal cell so that the
 * stripes stay in view, and checked against the safety envelope before the
 * robot moves. */
#ifndef LASERCAL_PLAN_H
#define LASERCAL_PLAN_H

#include <stddef.h>
#include <stdio.h>

#include "lasercal/common.h"
#include "lasercal/config.h"
#include "lasercal/model.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct lc_plan_pose {
	int plane, group, direction, step; /* as in the dataset contract */
	lc_rigid flange;                   /* commanded flange pose in the base */
} lc_plan_pose;

typedef struct lc_plan {
	lc_plan_pose *poses;
	size_t n;
	int n_planes;
	double step_mm;      /* the translation step used (chosen when step_mm: auto) */
	double speed_mm_s;
} lc_plan;

/* Design the plan from cfg->nominal and cfg->plan. With step_mm: auto the
 * longest step that keeps every nominal stripe in view and every pose inside
 * the envelope, less a margin for the nominal cell's errors. Checks the whole
 * plan against the envelope (lc_plan_check_safety). */
int lc_plan_build(const lc_config *cfg, lc_plan *plan, lc_diag *diag);
/* lc_plan_build (src/plan/predict.c) is this, or with cfg->plan.optimise the
 * optimised shape (lasercal/fisher.h), followed by the Cramer-Rao check: a
 * plan whose information matrix is singular or badly conditioned is refused
 * (LC_EINVAL, a configuration refused, naming the combination it cannot determine). This is the
 * default shape alone, with the step and envelope rules above. */
int lc_plan_build_default(const lc_config *cfg, lc_plan *plan, lc_diag *diag);
struct lc_synth_plan_options; /* lasercal/synth.h */
/* The plan of a given motion shape (lc_synth_plan's options, e.g. from the
 * plan optimiser) on the nominal cell; the envelope is not checked here. */
int lc_plan_from_shape(const lc_config *cfg, const struct lc_synth_plan_options *shape, lc_plan *plan,
		       lc_diag *diag);
/* The default shape of cfg's plan (groups, directions, steps) at step_mm. */
void lc_plan_shape_default(const lc_config *cfg, double step_mm, struct lc_synth_plan_options *shape);
/* Every pose inside the box and the reach, the speed within the limit, and
 * (when `from` is not NULL) the first move starting inside too. Box and reach
 * sphere are convex, so checking the ends of each straight move checks the
 * move. LC_EINVAL naming the pose index and the limit violated. */
int lc_plan_check_safety(const lc_safety_config *safety, const lc_plan *plan, const lc_rigid *from,
			 lc_diag *diag);
/* Whether one flange position is inside the envelope; diag says why not. */
int lc_safety_check_position(const lc_safety_config *safety, const double t[3], lc_diag *diag);
/* The plan as a table: one line per pose (index, plane, group, direction,
 * step, x y z rx ry rz in the Staubli convention). */
void lc_plan_print(FILE *out, const lc_plan *plan);
/* A copy of src that dst owns; n of the poses idx[] of src in that order
 * (idx NULL: all of them). LC_EINVAL for an index out of range. */
int lc_plan_copy_poses(const lc_plan *src, const size_t *idx, size_t n, lc_plan *dst, lc_diag *diag);
#define lc_plan_copy(src, dst, diag) lc_plan_copy_poses((src), NULL, (src)->n, (dst), (diag))
void lc_plan_free(lc_plan *plan);

#ifdef __cplusplus
}
#endif
#endif
