/* Daemon configuration (YAML, libyaml). Validated on load: every error names
 * the file, the line and the key; unknown keys are errors. */
#ifndef LASERCAL_CONFIG_H
#define LASERCAL_CONFIG_H

#include <stdint.h>

#include "lasercal/common.h"
#include "lasercal/driver.h"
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
	/* the predicted robot time (lasercal/plan.h): the wrist's speed of
	 * orientation change and the settling expected after each move */
	double angular_speed_deg_s;
	double settle_s;
	int laser_off_frame;   /* also capture a laser-off frame per pose */
	int capture_retries;   /* a frame without a stripe is retried this often, then skipped */
	int optimise;          /* choose the motion shape that minimises the predicted error */
	double target_mm;      /* > 0: the shortest plan up to groups x steps predicting this
				* positioning error or better (lc_plan_choose_target); 0 off */
	int order_travel;      /* plan.order: travel (1, default) visits each plane's poses in the
				* order of least robot time, design (0) as designed */
	int pipeline;          /* plan.pipeline (1, default): the next move starts once a pose's
				* frames are taken; its detection and writes run while the arm
				* moves, and a pose found without a stripe is visited again
				* before the plane changes. 0: each pose judged before the next move */
	/* The stripe-point noise (px) the predicted uncertainty (lasercal/fisher.h)
	 * assumes when solver.pixel_sigma is 0 (estimated from the data); the
	 * robot's accuracy is solver.hand_sigma_mm/deg. */
	double pixel_sigma;
} lc_plan_config;

typedef struct lc_safety_config {
	double box_min[3], box_max[3];  /* flange positions allowed, base frame, mm */
	double reach_centre[3];         /* shoulder position, mm */
	double reach_mm;                /* max distance flange - shoulder */
	double max_speed_mm_s;
} lc_safety_config;

/* verify: a short check of the current calibration (src/run/verify.c). */
typedef struct lc_verify_config {
	int poses;             /* poses taken evenly from the calibration plan */
	int plane;             /* -1: every plane with plane_change: stations, else the last one */
	double drift_px;       /* RMS stripe residual (px) above which drift is flagged */
	double drift_mm;       /* RMS equivalent positioning error (mm) above which drift is flagged; 0: off */
} lc_verify_config;

/* solver: the estimator --calibrate and the service use (include/lasercal/solver.h). */
typedef struct lc_solver_config {
	/* the robot's hand-pose accuracy, 1 sigma per axis: > 0 selects the
	 * errors-in-variables refinement; both 0 = the paper's estimator (eq. 26) */
	double hand_sigma_mm, hand_sigma_deg;
	double pixel_sigma;    /* stripe-point noise, px; 0 = estimated from the data */
	int robust_loss;       /* Cauchy loss on the stripe points */
	int camera_model;      /* lc_camera_model: paper (default) or opencv */
} lc_solver_config;

/* camera: what the stripe detector is told in a run (lasercal/stripe.h). */
typedef struct lc_detect_config {
	int laser_color;        /* camera.laser_color: lc_laser_color, default white (grey) */
	double search_band_px;  /* camera.search_band_px: half-width of the band around the stripe
				 * the nominal cell predicts for each pose; 0 = the whole frame;
				 * -1 = auto (the default): a quarter of the image diagonal */
	int running_estimate;   /* camera.running_estimate (default 1): once the poses recorded
				 * determine the cell, predict from its estimate in a narrower
				 * band (src/run/estimate.h) */
} lc_detect_config;
/* The band's half-width for an image of w x h px (auto resolved). */
double lc_config_search_band(const lc_detect_config *dc, int w, int h);

/* service: lasercald -n only (src/service/; doc/service.md). */
typedef struct lc_service_config {
	double idle_timeout_s; /* a control-socket client silent this long is closed */
	int keep_runs;         /* datasets of the newest N runs kept (calibrate and verify each); 0: all */
	double keep_mb;        /* the datasets together at most this many MB (oldest removed first); 0: off */
} lc_service_config;

typedef struct lc_config {
	char *path;                /* file name, or LC_CONFIG_BUILTIN_NAME */
	lc_yaml_doc doc;           /* kept: driver option nodes point into it */
	lc_cell nominal;           /* nominal cell geometry, for planning */
	/* cell.working_planes[i].extent: where each plane's surface ends (unset:
	 * unbounded); the predicted stripe is cut there */
	lc_plane_extent plane_extent[LC_MAX_PLANES];
	lc_plane_change plane_change;
	lc_driver_config camera, robot;
	lc_detect_config detect;       /* camera.laser_color, camera.search_band_px */
	lc_plan_config plan;
	lc_safety_config safety;
	lc_verify_config verify;
	lc_solver_config solver;
	lc_service_config service;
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

/* ---- extensions (config format: the comment block of config/sim.yaml) ---- */

/* Load and validate YAML text (len bytes); `name` is the file named in messages. */
int lc_config_load_buffer(const char *name, const char *text, size_t len, lc_config *cfg,
			  lc_diag *diag);
/* config/sim.yaml as compiled in (src/formats/config_builtin.c), NUL-terminated. */
extern const char lc_config_builtin_yaml[];

/* The environment a driver of cfg is opened with (dc = &cfg->camera or &cfg->robot);
 * hub NULL: the caller sets it for a run. */
void lc_config_driver_env(lc_config *cfg, const lc_driver_config *dc, lc_driver_env *env);
/* Both drivers are compiled in and accept their options (their check_options
 * ops; nothing is opened). LC_EINVAL naming FILE:LINE and the key. A driver
 * without check_options is reported in *unchecked (may be NULL) as "camera"
 * or "robot" bits 1 and 2. */
int lc_config_check_drivers(lc_config *cfg, int *unchecked, lc_diag *diag);

/* Helpers for drivers parsing their own options. `path` is the dotted place of
 * the mapping ("camera.options"); messages read "FILE:LINE: key 'PATH.KEY': ...".
 * All return LC_EINVAL (or LC_ENOMEM) on error. */
/* map is NULL (no options) or a mapping whose keys are all in `allowed`
 * (NULL-terminated) and distinct. */
int lc_config_check_keys(lc_yaml_doc *d, yaml_node_t *map, const char *path,
			 const char *const *allowed, lc_diag *diag);
/* Optional values: 0 with *out unchanged when key is absent, 1 when read. */
int lc_config_opt_double(lc_yaml_doc *d, yaml_node_t *map, const char *path, const char *key,
			 double lo, double hi, double *out, lc_diag *diag);
int lc_config_opt_int(lc_yaml_doc *d, yaml_node_t *map, const char *path, const char *key, int lo,
		      int hi, int *out, lc_diag *diag);
/* true/false or 0/1. */
int lc_config_opt_bool(lc_yaml_doc *d, yaml_node_t *map, const char *path, const char *key,
		       int *out, lc_diag *diag);
int lc_config_opt_string(lc_yaml_doc *d, yaml_node_t *map, const char *path, const char *key,
			 const char **out, lc_diag *diag);
/* A 64-bit seed (decimal, 0..2^64-1). */
int lc_config_opt_u64(lc_yaml_doc *d, yaml_node_t *map, const char *path, const char *key,
		      uint64_t *out, lc_diag *diag);
/* Overrides of a cell, in the format of the config's `cell:` section with every
 * key optional (camera: {...}, laser_in_hand: {a}, working_planes: [...]);
 * the keys camera, laser_in_hand and working_planes of `map` are read (the
 * caller checks map's other keys); what they do not name is left alone. */
int lc_config_cell_overrides(lc_yaml_doc *d, yaml_node_t *map, const char *path, lc_cell *cell,
			     lc_diag *diag);
/* The options mapping of section "camera" or "robot" of a config document and
 * the driver named there (NULL when absent): lets one simulated driver read
 * a shared setting of its partner (the sim camera the sim robot's hand noise). */
yaml_node_t *lc_config_section_options(lc_yaml_doc *d, const char *section, const char **driver);

/* lasercald --check-config [-c FILE] (src/cli/check_config.c): exit code. */
int lc_cmd_check_config(int argc, char **argv);

#ifdef __cplusplus
}
#endif
#endif
