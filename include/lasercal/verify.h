/* Verify: a short check of a stored calibration on the cell (no solve). A few
 * poses of the calibration plan are run and recorded like a calibration (the
 * run loop, lc_run_calibration with a plan of those poses and record_only),
 * and the detected stripe centres are compared with the stripes the stored
 * calibration predicts for the hand poses read back: the point-to-stripe
 * residual in pixels (the report's metric, lc_report_residuals_compute) and
 * its equivalent in the working plane, mm (each centre back-projected through
 * the calibrated camera onto the calibrated plane, distance to the predicted
 * 3D stripe line). Drift is flagged when the RMS residual exceeds
 * verify.drift_px, the RMS equivalent exceeds verify.drift_mm (when set), or
 * fewer than half of the poses show a stripe where the calibration expects
 * one. Shared by `lasercald --verify` and the service's `verify` command. */
#ifndef LASERCAL_VERIFY_H
#define LASERCAL_VERIFY_H

#include <stdio.h>

#include "lasercal/common.h"
#include "lasercal/config.h"
#include "lasercal/dataset.h"
#include "lasercal/plan.h"
#include "lasercal/run.h"

#ifdef __cplusplus
extern "C" {
#endif

#define LC_VERIFY_FILE "verify.yaml" /* written into the verify run's dataset directory */

typedef struct lc_verify_stats {
	size_t samples;        /* samples with a stripe */
	size_t points;         /* centres compared */
	size_t missing;        /* centres of samples whose predicted stripe misses the image */
	double rms_px, max_px; /* |point-to-stripe residual|, px */
	double rms_mm, max_mm; /* the same in the working plane, mm */
	int n_planes;
	double plane_rms_px[LC_MAX_PLANES];
	size_t plane_points[LC_MAX_PLANES];
} lc_verify_stats;

typedef struct lc_verify_outcome {
	char result_path[1024];    /* the calibration checked */
	lc_verify_config limits;   /* thresholds and pose count used */
	lc_verify_stats stats;
	int drift;                 /* drift flagged */
	char verdict[256];         /* "pass: ..." or "drift: ..." */
	char report_path[1200];    /* DATASET/verify.yaml ("" when not written) */
	lc_run_outcome run;        /* the recording (dataset_dir, poses, timings) */
} lc_verify_outcome;

/* The verify poses: limits->poses poses spread evenly over the poses of the
 * calibration plan `full` that lie on the planes checked (limits->plane, or
 * every plane for plane_change: stations, else the plan's last plane: where
 * an operator-changed cell is left after a calibration). LC_EINVAL when the
 * plane has no pose. */
int lc_verify_plan(const lc_plan *full, const lc_verify_config *limits, lc_plane_change pc, lc_plan *out,
		   lc_diag *diag);

/* Residuals of the centres of ds against calibration cal. LC_EDATA when a
 * sample's plane is not in cal or ds has no centres at all. */
int lc_verify_stats_compute(const lc_cell *cal, const lc_dataset *ds, lc_verify_stats *st, lc_diag *diag);

/* The verdict of stats st for a check of `planned` poses of which `recorded`
 * showed a stripe: returns 1 for drift, 0 for pass, and says why in verdict. */
int lc_verify_judge(const lc_verify_stats *st, const lc_verify_config *limits, size_t planned, size_t recorded,
		    char *verdict, size_t len);

/* The whole check: read the calibration (result_path; NULL: cfg->result_path),
 * record the verify poses into DATASET_ROOT/<UTC time> (NULL root:
 * cfg->dataset_dir), compute the residuals, judge, and write
 * DATASET/verify.yaml. Returns 0 with out->drift set either way; errors as
 * lc_run_calibration (LC_EABORTED on abort), LC_EDATA for an unreadable
 * result or one that does not fit the cell (image size, planes). */
int lc_verify_run(lc_config *cfg, const char *result_path, const char *dataset_root, const lc_run_hooks *hooks,
		  lc_verify_outcome *out, lc_diag *diag);

/* verify.yaml: the verdict, thresholds, statistics, result and dataset. */
int lc_verify_write(const char *path, const lc_verify_outcome *o, lc_diag *diag);
/* The human summary. */
void lc_verify_print(FILE *f, const lc_verify_outcome *o);

#ifdef __cplusplus
}
#endif
#endif
