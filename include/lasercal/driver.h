/* Camera and robot drivers: one file and one const ops table per driver,
 * a NULL-terminated registry looked up by name, state behind a handle. The
 * simulated drivers are built into the real binary and chosen by config. */
#ifndef LASERCAL_DRIVER_H
#define LASERCAL_DRIVER_H

#include <stdint.h>

#include "lasercal/common.h"
#include "lasercal/image.h"
#include "lasercal/model.h"
#include "lasercal/yaml_util.h"

#ifdef __cplusplus
extern "C" {
#endif

/* What a driver gets at open time: its own options (a YAML mapping, NULL when
 * the config has none; the driver rejects unknown keys and names file:line)
 * and the nominal cell of the config. */
typedef struct lc_driver_env {
	lc_yaml_doc *doc;
	yaml_node_t *options;
	const lc_cell *nominal;
	const char *config_path;
} lc_driver_env;

/* What the run loop tells a camera about the scene after each move: the hand
 * pose read back from the robot and the laser state. Real cameras ignore it;
 * the simulated camera renders the true scene from it. */
typedef struct lc_scene_state {
	lc_rigid hand;     /* flange in base, as read back */
	int laser_on;
	int plane;         /* working-plane pose index currently in place */
} lc_scene_state;

typedef struct lc_frame {
	lc_image image;        /* owned by the driver; valid until the next capture */
	double timestamp;      /* CLOCK_MONOTONIC seconds at exposure start */
	uint64_t sequence;
} lc_frame;

typedef struct lc_camera_ops {
	const char *name;
	int (*open)(const lc_driver_env *env, void **state, lc_diag *diag);
	/* Size of the frames this camera delivers (after open). */
	void (*frame_size)(void *state, int *width, int *height);
	/* Optional: scene update from the run loop (simulated cameras). */
	void (*scene)(void *state, const lc_scene_state *scene);
	/* A fresh frame: exposure started at or after not_before (CLOCK_MONOTONIC
	 * seconds); frames queued earlier are dropped. */
	int (*capture)(void *state, double not_before, lc_frame *frame, lc_diag *diag);
	void (*close)(void *state);
	/* Optional: parse and check the options without opening anything
	 * (--check-config); LC_EINVAL with "FILE:LINE: key '...'" in diag. */
	int (*check_options)(const lc_driver_env *env, lc_diag *diag);
	/* Optional (after open): one line on what the camera delivers, in its
	 * own terms (pixel format, trigger, which device), for --capture. */
	void (*describe)(void *state, char *buf, size_t len);
} lc_camera_ops;

typedef struct lc_robot_status {
	int powered, estop, settled;
} lc_robot_status;

typedef struct lc_robot_ops {
	const char *name;
	int (*open)(const lc_driver_env *env, void **state, lc_diag *diag);
	/* Queue a linear move of the flange to `pose` at speed_mm_s; returns once
	 * accepted (LC_EINVAL: the controller refused it as unreachable). */
	int (*move)(void *state, const lc_rigid *pose, double speed_mm_s, lc_diag *diag);
	/* Block until the arm has settled; LC_ETIMEOUT after timeout_s. */
	int (*wait_settled)(void *state, double timeout_s, lc_diag *diag);
	/* The flange pose as the controller reports it now. */
	int (*read_pose)(void *state, lc_rigid *pose, lc_diag *diag);
	int (*laser)(void *state, int on, lc_diag *diag);
	/* Best effort, also from a signal path: stop motion, laser off. */
	int (*stop)(void *state);
	void (*close)(void *state);
	/* Optional: as lc_camera_ops.check_options; never connects or moves. */
	int (*check_options)(const lc_driver_env *env, lc_diag *diag);
} lc_robot_ops;

/* NULL when no driver of that name is compiled in. */
const lc_camera_ops *lc_camera_driver(const char *name);
const lc_robot_ops *lc_robot_driver(const char *name);
/* For messages: "sim, files, v4l2". */
const char *lc_camera_driver_names(void);
const char *lc_robot_driver_names(void);

#ifdef __cplusplus
}
#endif
#endif
