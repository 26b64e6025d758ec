/* Accessors of the simulated drivers (drivers/camera/sim.c, drivers/robot/sim.c)
 * for the run loop and tests: the simulated camera keeps the true cell so a run
 * can print true values and errors. `state` is what the driver's open() gave;
 * each accessor returns LC_EINVAL when it is not a state of that driver. */
#ifndef LASERCAL_SIM_H
#define LASERCAL_SIM_H

#include <stdint.h>

#include "lasercal/common.h"
#include "lasercal/model.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The true cell the sim camera renders (truth of the simulated cell). */
int lc_sim_camera_truth(void *state, lc_cell *truth);
/* The true hand pose of the current scene (the scene's pose perturbed by the
 * hand noise); LC_EINVAL also before the first scene update. */
int lc_sim_camera_true_hand(void *state, lc_rigid *hand);
/* Hand poses seen so far (scene updates with a new pose) and frames captured. */
int lc_sim_camera_counts(void *state, uint64_t *poses, uint64_t *frames);
/* The next new hand pose is pose number `pose` (its positioning error and
 * no_stripe_poses are keyed on it): a resumed run that skips the poses
 * recorded before sees the same arm errors as an uninterrupted one. */
int lc_sim_camera_seek(void *state, uint64_t pose);

/* The sim robot's configured positioning error (applied by the sim camera). */
int lc_sim_robot_hand_noise(void *state, double *mm, double *deg);
/* The laser output as last set (0/1). */
int lc_sim_robot_laser(void *state);

#ifdef __cplusplus
}
#endif
#endif
