/* The automatic calibration run: move, settle, read the pose back, capture a
 * fresh frame, detect, record; then solve, write the result and the report.
 * Shared by `lasercald --calibrate` and the service. */
#ifndef LASERCAL_RUN_H
#define LASERCAL_RUN_H

#include <stddef.h>

#include "lasercal/common.h"
#include "lasercal/config.h"
#include "lasercal/report.h"
#include "lasercal/solver.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct lc_run_progress {
	size_t pose;       /* poses done (recorded or skipped) */
	size_t poses;      /* poses in the plan */
	int plane;         /* the plan's plane index (from 0); -1 while solving */
	int planes;        /* planes in the plan */
	double elapsed_s;
	double eta_s;      /* NaN until a pose is done */
	const char *phase; /* "moving", "capturing", "solving", "paused" */
} lc_run_progress;

struct lc_run_outcome;

typedef struct lc_run_hooks {
	void *ctx;
	/* plane_change: operator: the plane must be moved to pose `plane`. Return
	 * 0 once it is in place, < 0 to abort the run. NULL = abort. */
	int (*confirm_plane)(void *ctx, int plane, int n_planes);
	void (*progress)(void *ctx, const lc_run_progress *p);
	/* The stop request (lasercal/stop.h; NULL: none): lc_stop_request from a
	 * signal handler or another thread has the robot stopped at once by the
	 * run's stop watcher (STOP within one link round trip, the laser off),
	 * and nothing is captured or recorded after it. */
	struct lc_stop *stop;
	/* Optional, polled (every 50 ms and between steps): nonzero stops the
	 * run the same way, up to 50 ms later. */
	int (*should_abort)(void *ctx);
	/* Optional: recording has ended (every pose recorded or skipped, or the
	 * run stopped), before the solve; the outcome so far. Where a bench
	 * reads its resource figures (peak memory while recording). */
	void (*recorded)(void *ctx, const struct lc_run_outcome *out);
} lc_run_hooks;

typedef struct lc_run_options {
	const char *dataset_root; /* NULL: cfg->dataset_dir; the run records into ROOT/<UTC time> */
	const char *result_path;  /* NULL: cfg->result_path */
	int write_report;         /* default 1 (lc_run_options_default) */
	/* Finish the interrupted run recorded in this directory (DIR/run.yaml
	 * must name the same plan): its poses are skipped, new ones appended. */
	const char *resume_dir;
	/* NULL: the plan is lc_plan_build(cfg). Else these poses are run (copied;
	 * checked against the envelope like a built plan). */
	const struct lc_plan *plan;
	int record_only;          /* stop once recorded: no solve, no result (verify) */
} lc_run_options;

typedef struct lc_run_outcome {
	char dataset_dir[1100];   /* where this run recorded (kept whatever happens) */
	char result_path[1024];
	size_t poses_planned, poses_recorded, poses_skipped;
	size_t poses_resumed;     /* with resume_dir: poses found recorded (not in poses_recorded) */
	int solved;               /* sol is valid */
	lc_solution sol;
	/* A reference cell a driver knows to be the true one (the simulated
	 * cell's; lc_driver_hub_reference): the caller may compare sol with it. */
	int have_reference;
	lc_cell reference;
	int have_report;
	lc_report_files report;
	double seconds;           /* the whole run */
	double motion_s;          /* from each move's command until the arm settled */
	double capture_s;         /* in the camera's capture calls (exposure, rendering) */
	double solve_s;           /* solving from the recorded dataset */
	double report_s;          /* writing the result and the report */
	/* camera.running_estimate (src/run/estimate.h): poses recorded in the
	 * band the running estimate set, poses skipped because their stripe was
	 * only outside it, and the solves for it (attempts, time in all, longest;
	 * they run while the arm moves, and estimate_wait_s is how long the run
	 * waited for them) */
	size_t poses_estimate_band, poses_estimate_rejected;
	int estimate_solves;
	double estimate_s, estimate_max_s, estimate_wait_s;
	/* The daemon's time on the robot's critical path: from each pose's
	 * settling to the next move's command, less the camera's capture time
	 * (the arm waits for it whatever the daemon does). With plan.pipeline the
	 * detection and the writes are off it. critical_max_s: the longest one
	 * pose's. poses_revisited: poses found without a stripe after the arm had
	 * left them, visited again before the plane changed. poses_pipelined:
	 * poses judged while the arm moved to the next one; when that took longer
	 * than the move's predicted time the rest is critical too. */
	double critical_s, critical_max_s;
	size_t critical_poses, poses_revisited, poses_pipelined;
} lc_run_outcome;

void lc_run_options_default(lc_run_options *opt);
/* 0 on a converged calibration with the result written (with record_only:
 * 0 once every pose is recorded or skipped). Errors (diag says what happened;
 * the dataset recorded so far is always kept), as the layer below reported
 * them: LC_EINVAL (plan or envelope refused before any motion, unknown
 * driver), LC_ELINK / LC_ETIMEOUT (robot or camera, lc_driver_error), LC_EIO
 * (disk), LC_ENOMEM, LC_EDEGENERATE / LC_ENOCONV (solve), LC_EABORTED (the
 * hook or the operator aborted). */
#define LC_RUN_ABORTED LC_EABORTED /* the old name */
int lc_run_calibration(lc_config *cfg, const lc_run_options *opt, const lc_run_hooks *hooks,
		       lc_run_outcome *out, lc_diag *diag);

#ifdef __cplusplus
}
#endif
#endif
