/* The simulated cell the simulated drivers share (src/sim/world.c): the true
 * cell, the arm's positioning error, occlusions, and the arm's state. The sim
 * camera and the sim robot attach to it when they open; nothing else in the
 * daemon knows it exists.
 *
 * - The sim camera brings the true cell, the seed of the arm's error, its own
 *   hand_noise_* when it has them and the occluded poses (its options), and
 *   renders what lc_sim_world_scene says.
 * - The sim robot IS the arm: it brings the arm's configured error, and its
 *   moves and laser switches set the arm's state.
 * - When the arm is not the sim robot (a controller or the emulator behind the
 *   staubli driver), the world follows the run's position in the hub (the pose
 *   read back, the laser as switched): the in-process stand-in for a camera
 *   watching the arm.
 * - The pose index (what the arm's error and the occlusions are keyed on) is
 *   the run's plan pose when the run says it (so a resumed run meets the arm
 *   errors of an uninterrupted one), else the count of new poses. */
#ifndef LASERCAL_SIM_WORLD_H
#define LASERCAL_SIM_WORLD_H

#include <stddef.h>
#include <stdint.h>

#include "lasercal/common.h"
#include "lasercal/driver.h"
#include "lasercal/model.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct lc_sim_world lc_sim_world;

/* Under this name in the run's hub. */
#define LC_SIM_WORLD_NAME "sim-world"
#define LC_SIM_WORLD_MAX_HIDDEN 64

/* The world of env's run (found in env->hub, else made and left there); a
 * driver opened without a hub gets a world of its own. One reference per
 * call, dropped by lc_sim_world_release. LC_ENOMEM. */
int lc_sim_world_attach(const lc_driver_env *env, lc_sim_world **world, lc_diag *diag);
void lc_sim_world_release(lc_sim_world *w);
/* The world in a hub, or NULL (tests and tools). */
lc_sim_world *lc_sim_world_find(const lc_driver_hub *hub);

/* ---- what the sim camera brings ---- */
/* The true cell (also left in the hub as the run's reference cell). */
void lc_sim_world_set_truth(lc_sim_world *w, const lc_cell *truth);
/* The seed the arm's error is drawn from (per pose index). */
void lc_sim_world_set_seed(lc_sim_world *w, uint64_t seed);
/* The camera's own hand_noise_* (has_*: the key is there; it wins over the robot's). */
void lc_sim_world_set_camera_noise(lc_sim_world *w, int has_mm, double mm, int has_deg, double deg);
/* Poses (indices) whose stripe is hidden, as if occluded; at most LC_SIM_WORLD_MAX_HIDDEN. */
void lc_sim_world_set_hidden(lc_sim_world *w, const uint64_t *poses, size_t n);

/* ---- the arm: the sim robot, or tests ---- */
/* The sim robot is the arm, with this configured positioning error (per axis sigma). */
void lc_sim_world_robot_arm(lc_sim_world *w, double noise_mm, double noise_deg);
/* The arm goes to flange pose `flange` (the commanded pose; the arm is there once settled). */
void lc_sim_world_arm_move(lc_sim_world *w, const lc_rigid *flange);
void lc_sim_world_arm_laser(lc_sim_world *w, int on);

/* ---- what the sim camera renders ---- */
typedef struct lc_sim_scene {
	const lc_cell *truth; /* the true cell; NULL before the camera brought it */
	int have_arm;       /* 0 before the arm has been anywhere */
	lc_rigid true_hand; /* the flange where it really is: the pose perturbed by the arm's error */
	int laser_on;
	int plane;          /* working-plane pose in place */
	uint64_t pose;      /* the pose index */
	int hidden;         /* this pose's stripe is occluded */
} lc_sim_scene;
/* The scene now (following the run's position where the arm is outside). */
void lc_sim_world_scene(lc_sim_world *w, lc_sim_scene *scene);
/* The arm's error model in use: (mm, deg). */
void lc_sim_world_arm_noise(const lc_sim_world *w, double *mm, double *deg);
/* New poses the arm has been at. */
uint64_t lc_sim_world_poses(const lc_sim_world *w);

/* splitmix64 step: independent seeds for item k of the stream `salt` of one
 * seed (the arm's error per pose, the camera's noise per frame). */
uint64_t lc_sim_seed_mix(uint64_t seed, uint64_t k, uint64_t salt);

#ifdef __cplusplus
}
#endif
#endif
