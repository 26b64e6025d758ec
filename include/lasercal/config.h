/* Daemon configuration (YAML, libyaml). Validated on load: every error names
 * the file, the line and the key; unknown keys are errors. */
#ifndef LASERCAL_CONFIG_H
#define LASERCAL_CONFIG_H

#include "lasercal/common.h"
#include "lasercal/model.h"
#include "lasercal/yaml_util.h"

#ifdef __cplusplus
extern "C" {
#endif

#define LC_CONFIG_DEFAULT_PATH "/etc/lasercal/lasercald.yaml"
#define LC_CONFIG_BUILTIN_NAME "<built-in simulated cell>"

typedef enum lc_plane_change {
	LC_PLANE_CHANGE_OPERATOR = 0, /* the run pauses and prompts; continues on confirmation */
	LC_PLANE_CHANGE_STATIONS = 1, /* fixed plane stations the robot reaches by itself */
} lc_plane_change;

typedef struct lc_driver_config {
	char name[32];         /* driver name, looked up in the registry */
	yaml_node_t *options;  /* the driver's own options node (in lc_config.doc), or NULL */
} lc_driver_config;

typedef struct lc_plan_config {
	int groups;            /* M hand orientations per plane */
	int directions;        /* N translation directions per orientation */
	int steps;             /* K steps per direction */
	double step_mm;        /* 0 = as long as the field of view and the envelope allow */
	double speed_mm_s;     /* linear speed of every move */
	double settle_timeout_s;
	int laser_off_frame;   /* also capture a laser-off frame per pose */
	int capture_retries;   /* a frame without a stripe is retried this often, then skipped */
} lc_plan_config;

typedef struct lc_safety_config {
	double box_min[3], box_max[3];  /* flange positions allowed, base frame, mm */
	double reach_centre[3];         /* shoulder position, mm */
	double reach_mm;                /* max distance flange - shoulder */
	double max_speed_mm_s;
} lc_safety_config;

typedef struct lc_config {
	char *path;                /* file name, or LC_CONFIG_BUILTIN_NAME */
	lc_yaml_doc doc;           /* kept: driver option nodes point into it */
	lc_cell nominal;           /* nominal cell geometry, for planning */
	lc_plane_change plane_change;
	lc_driver_config camera, robot;
	lc_plan_config plan;
	lc_safety_config safety;
	char dataset_dir[1024];
	char result_path[1024];
} lc_config;

/* Load and validate a file (LC_EINVAL with "FILE:LINE: key 'x': ..." in diag). */
int lc_config_load(const char *path, lc_config *cfg, lc_diag *diag);
/* The built-in simulated cell (config/sim.yaml, compiled in). */
int lc_config_load_builtin(lc_config *cfg, lc_diag *diag);
/* -c FILE, else LC_CONFIG_DEFAULT_PATH if it exists, else the built-in cell. */
int lc_config_load_default(const char *path_or_null, lc_config *cfg, lc_diag *diag);
void lc_config_free(lc_config *cfg);

#ifdef __cplusplus
}
#endif
#endif
