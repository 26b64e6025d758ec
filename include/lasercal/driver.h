/* Camera and robot drivers: one file and one const ops table per driver,
 * a NULL-terminated registry looked up by name, state behind a handle, and a
 * hub where the drivers of one run meet. The simulated drivers are built into
 * the real binary and chosen by config like any other. */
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

/* The meeting point of the drivers of one run (drivers/registry/hub.c).
 * Whoever opens the drivers of a run (the run loop, a tool) makes one, hands
 * it to every open in lc_driver_env.hub, keeps it up to date with where the
 * run is, and frees it after closing the drivers. Drivers opened without one
 * are on their own.
 * - Drivers that model one system between them leave a shared object under a
 *   name for the others (the simulated robot and camera share one simulated
 *   cell, src/sim/world.c) and find it there: no globals, two runs at once
 *   have two hubs.
 * - The run's position (lc_run_position): which pose of its plan it moves to,
 *   the plane in place, the pose read back, the laser, for drivers that follow
 *   the run (the simulated cell follows an arm that is not the sim robot).
 * - A reference cell: a driver that knows the true cell (the simulated one)
 *   leaves it for the caller to compare the result with. */
typedef struct lc_driver_hub lc_driver_hub;

/* What the run does, as it says it (lc_driver_hub_tell). */
typedef struct lc_run_position {
	long pose;        /* index in the run's plan of the pose it moves to or is at; -1: not a plan pose */
	int plane;        /* working-plane pose in place for it */
	int settled;      /* the arm settled there: flange is the pose read back */
	lc_rigid flange;  /* flange in base */
	int laser_on;     /* the laser output as last switched */
} lc_run_position;

/* NULL when out of memory. */
lc_driver_hub *lc_driver_hub_new(void);
/* After the drivers are closed: releases what they left. NULL is fine. */
void lc_driver_hub_free(lc_driver_hub *hub);
/* Leave obj under name (release(obj), if not NULL, runs at lc_driver_hub_free).
 * LC_EINVAL when the name is taken, LC_ENOMEM. */
int lc_driver_hub_leave(lc_driver_hub *hub, const char *name, void *obj, void (*release)(void *obj));
/* What was left under name, or NULL (also for a NULL hub). */
void *lc_driver_hub_find(const lc_driver_hub *hub, const char *name);
/* The run's position: set by the run, read by drivers (NULL: not said yet, or
 * no hub). A NULL hub is fine for tell. */
void lc_driver_hub_tell(lc_driver_hub *hub, const lc_run_position *pos);
const lc_run_position *lc_driver_hub_position(const lc_driver_hub *hub);
/* The reference cell (copied), or NULL when no driver knows one. */
void lc_driver_hub_set_reference(lc_driver_hub *hub, const lc_cell *cell);
const lc_cell *lc_driver_hub_reference(const lc_driver_hub *hub);

/* What a driver gets at open time: its own options (a YAML mapping, NULL when
 * the config has none; the driver rejects unknown keys and names file:line),
 * the nominal cell of the config, and the run's hub (NULL: on its own). */
typedef struct lc_driver_env {
	lc_yaml_doc *doc;
	yaml_node_t *options;
	const lc_cell *nominal;
	const char *config_path;
	lc_driver_hub *hub;
} lc_driver_env;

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
	/* 1: the frames are a recorded sequence, one per capture in order (the
	 * files camera): a capture before the run would take the first pose's
	 * frame, so the run's pre-flight check does not capture. */
	int replays_recording;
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
	/* Block until the arm has settled; LC_ETIMEOUT after timeout_s;
	 * LC_EABORTED when stop() is called meanwhile (it returns within one
	 * request to the controller). */
	int (*wait_settled)(void *state, double timeout_s, lc_diag *diag);
	/* The flange pose as the controller reports it now. */
	int (*read_pose)(void *state, lc_rigid *pose, lc_diag *diag);
	int (*laser)(void *state, int on, lc_diag *diag);
	/* Stop motion and switch the laser off, best effort. Callable from
	 * another thread while the run's thread is inside any other op (not from
	 * a signal handler): it waits at most for the request in flight, then
	 * sends the stop, so the controller has it within one round trip. From
	 * then on move and laser on are refused with LC_EABORTED (a move racing
	 * the stop never goes out after it); read_pose, laser off and
	 * wait_settled work as before (the arm is at rest). */
	int (*stop)(void *state);
	void (*close)(void *state);
	/* Optional: as lc_camera_ops.check_options; never connects or moves. */
	int (*check_options)(const lc_driver_env *env, lc_diag *diag);
} lc_robot_ops;

/* A driver's error as the run reports it: a device that fails is a hardware
 * failure, LC_ELINK (exit 3), whatever its driver met on the way (an I/O error,
 * a malformed reply or frame); a refusal (LC_EINVAL), a timeout, LC_ENOMEM and
 * LC_EABORTED keep their code. The one place a driver's code changes. */
int lc_driver_error(int rc);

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
