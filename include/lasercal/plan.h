/* The motion plan of a calibration run (paper Section IV-B): per plane pose,
 * M hand orientations; per orientation a start pose and N translation
 * directions of K steps, designed from the config's nominal cell so that the
 * stripes stay in view (src/plan/design.c), and checked against the safety
 * envelope before the robot moves (src/plan/plan.c). */
#ifndef LASERCAL_PLAN_H
#define LASERCAL_PLAN_H

#include <stddef.h>
#include <stdio.h>

#include "lasercal/common.h"
#include "lasercal/config.h"
#include "lasercal/model.h"
#include "lasercal/sample.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The paper's motion shape (Section III-A, Fig. 3): per plane pose, `groups`
 * hand orientations; per orientation a start pose and `directions`
 * translation directions of `steps` steps of `step_mm` each. The rest
 * describes the shape of the motion (plan optimisation varies it); 0
 * everywhere is the paper-like default laid out at lc_plan_design in
 * src/plan/design.c. */
typedef struct lc_plan_shape {
	int groups;             /* M, default 3 */
	int directions;         /* N, default 3 */
	int steps;              /* K, default 3 */
	double step_mm;         /* default 20 */
	double tilt_deg;        /* laser plane tilt away from the working-plane normal; 0 = 18 */
	double azimuth_deg;     /* added to every group's stripe angle in the working plane */
	int custom_directions;  /* 1: translation direction j is dir_deg[j] = {azimuth,
				 * elevation} in degrees: cos(el) (cos(az) u + sin(az) e) +
				 * sin(el) s n, with u the start stripe's direction, e the
				 * laser normal's in-plane part, s n the working-plane normal
				 * towards the camera (the default is {45, 0}, {-45, 0}, {-90, 45}) */
	double dir_deg[3][2];
} lc_plan_shape;

/* A plan's poses are samples without observations (lasercal/sample.h):
 * indices as in the dataset contract, hand = the commanded flange pose. */
typedef struct lc_plan {
	lc_sample *poses;
	size_t n;
	int n_planes;
	double step_mm;      /* the translation step used (chosen when step_mm: auto) */
	double speed_mm_s;
} lc_plan;

/* The defaults above: 3 x 3 x 3 x 20 mm, the default shape. */
void lc_plan_shape_default(lc_plan_shape *shape);
/* The default shape with cfg's plan (groups, directions, steps) at step_mm. */
void lc_plan_shape_of_config(const lc_config *cfg, double step_mm, lc_plan_shape *shape);
/* The poses of `shape` on cell `nominal` (groups * (1 + directions * steps)
 * per plane) that put every stripe in view. Order: plane, group (numbered
 * p * groups + m), then the start pose (direction -1, step 0) and direction
 * 0..N-1 with steps 1..K (position = start + k * step_mm * direction).
 * shape NULL = lc_plan_shape_default. On success plan's poses are replaced
 * (the old ones freed), n_planes and step_mm set, speed_mm_s kept; on error
 * plan is unchanged: LC_EINVAL for a bad shape (directions must be 1..3),
 * LC_EDEGENERATE when the cell cannot be planned (a plane out of view, or a
 * stripe whose visible part spans under 40 % of the image diagonal: use
 * shorter or fewer steps). The envelope is not checked here. */
int lc_plan_design(const lc_cell *nominal, const lc_plan_shape *shape, lc_plan *plan, lc_diag *diag);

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
/* lc_plan_design on cfg's nominal cell at cfg's speed; plan must be empty
 * (zero) or a plan to replace. The envelope is not checked here. */
int lc_plan_from_shape(const lc_config *cfg, const lc_plan_shape *shape, lc_plan *plan, lc_diag *diag);
/* Every pose inside the box and the reach, the speed within the limit, and
 * (when `from` is not NULL) the first move starting inside too. Box and reach
 * sphere are convex, so checking the ends of each straight move checks the
 * move. LC_EINVAL naming the pose index and the limit violated. */
int lc_plan_check_safety(const lc_safety_config *safety, const lc_plan *plan, const lc_rigid *from,
			 lc_diag *diag);
/* Whether one flange position is inside the envelope; diag says why not. */
int lc_safety_check_position(const lc_safety_config *safety, const double t[3], lc_diag *diag);
/* Append to a refusal in diag the way out of a plan the Cramer-Rao bound
 * cannot determine (LC_EDEGENERATE): the plan keys of cfg to change, e.g.
 * "; use plan.groups >= 2" (src/plan/way_out.c). */
void lc_plan_degenerate_hint(const lc_config *cfg, lc_diag *diag);
/* The plan as a table: one line per pose (index, plane, group, direction,
 * step, x y z rx ry rz in the Staubli convention). */
void lc_plan_print(FILE *out, const lc_plan *plan);
/* A copy of src that dst owns; n of the poses idx[] of src in that order
 * (idx NULL: all of them). LC_EINVAL for an index out of range. */
int lc_plan_copy_poses(const lc_plan *src, const size_t *idx, size_t n, lc_plan *dst, lc_diag *diag);
#define lc_plan_copy(src, dst, diag) lc_plan_copy_poses((src), NULL, (src)->n, (dst), (diag))
void lc_plan_free(lc_plan *plan);

/* The robot time a plan costs (src/plan/robot_time.c): each move along a
 * straight line at speed_mm_s, or longer when its orientation change (the
 * rotation angle between the two hand poses) needs more at angular_deg_s,
 * then settle_s. From the first pose on (the approach to it is not known
 * before the run); an operator's plane changes are not counted. */
typedef struct lc_motion_model {
	double speed_mm_s;
	double angular_deg_s;
	double settle_s;
} lc_motion_model;
typedef struct lc_robot_time {
	double travel_s, settle_s, total_s;
	int plane_changes; /* moves across a plane change (their operator time not counted) */
} lc_robot_time;
/* cfg->plan's angular speed and settling, plan's speed. */
void lc_motion_model_of_config(const lc_config *cfg, const lc_plan *plan, lc_motion_model *m);
/* The rotation angle of Ra^T Rb (deg, 0..180). */
double lc_rotation_angle_deg(const double Ra[9], const double Rb[9]);
double lc_move_time_s(const lc_rigid *a, const lc_rigid *b, const lc_motion_model *m);
void lc_plan_robot_time(const lc_plan *plan, const lc_motion_model *m, lc_robot_time *out);
/* Reorder plan's poses to shorten its robot time (src/plan/order.c): planes
 * whole and in their order, each plane's poses along the cheapest open path
 * found in lc_move_time_s (nearest neighbour from every start, then 2-opt;
 * planes of over 2000 poses keep their order). The same poses, so the same
 * prediction and the same envelope checks; deterministic. LC_EINVAL for a
 * motion model without speed, LC_ENOMEM. */
int lc_plan_order_travel(lc_plan *plan, const lc_motion_model *m, lc_diag *diag);
/* Accuracy per minute (src/plan/tradeoff.c): the config's plan (the first
 * row) and the plans of no more poses with fewer groups (down to 2, at most
 * 3 fewer), up to 2 more groups, or fewer steps (at most 5 fewer), each built
 * as lc_plan_build builds it (optimised with plan.optimise, the step as long
 * as view and envelope allow unless plan.step_mm is set), with the predicted
 * positioning error of its worst plane and its robot time in the run's order.
 * With plan.target_mm, a row reaches the target when its worst plane
 * predicts target_mm or better and its RMS over the planes no worse than the
 * config's plan's profile scaled to the target (target_mm x the config
 * plan's RMS / worst plane): at the config plan's own error, no worse than it
 * on either measure. A row with slack on both has its translations shortened
 * (the same shape at the shortest step that still reaches the target,
 * lc_plan_shorten): shorter spans, less travel. Plans
 * the bound cannot determine are left out. At most cap rows; the config's own
 * plan failing to build is the error. */
#define LC_PLAN_CHOICES_MAX 32
typedef struct lc_plan_choice {
	int groups, directions, steps;
	size_t poses;
	double positioning_mm; /* predicted RMS positioning error, worst plane */
	double robot_s;        /* predicted robot time */
	double rms_mm;         /* predicted positioning error, RMS over the planes */
	double best_mm;        /* the row's worst plane before its steps were shortened */
	double best_rms_mm;    /* and its RMS over the planes */
	int shortened;         /* 1: steps shortened to plan.target_mm */
	lc_plan_shape shape;   /* what lc_plan_build_choice builds */
} lc_plan_choice;
int lc_plan_tradeoff(const lc_config *cfg, lc_plan_choice *rows, size_t cap, size_t *n, lc_diag *diag);
/* The row of least robot time that reaches target_mm (as above; the first
 * row is the config's plan), among known[0..n_known-1] (lc_plan_tradeoff's
 * rows for cfg) or, known NULL, lc_plan_tradeoff's; LC_EINVAL naming the
 * best reachable error and the keys to change if none. */
int lc_plan_choose_target(const lc_config *cfg, double target_mm, const lc_plan_choice *known, size_t n_known,
			  lc_plan_choice *chosen, lc_diag *diag);
void lc_plan_tradeoff_print(FILE *out, const lc_plan_choice *rows, size_t n);
/* Back to the design order (plane, group, direction, step; lc_plan_design). */
void lc_plan_order_design(lc_plan *plan);

#ifdef __cplusplus
}
#endif
#endif
