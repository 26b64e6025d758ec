/* Resuming a calibration run (lasercald --calibrate --resume): the run's
 * manifest DIR/run.yaml says which plan the dataset in DIR was recorded
 * for; a resumed run checks that it is the same plan and skips the poses
 * already recorded. */
#ifndef LASERCAL_RESUME_H
#define LASERCAL_RESUME_H

#include <stddef.h>
#include <stdint.h>

#include "lasercal/common.h"
#include "lasercal/config.h"
#include "lasercal/plan.h"

#ifdef __cplusplus
extern "C" {
#endif

#define LC_RUN_MANIFEST "run.yaml"

/* 64-bit FNV-1a over every pose of the plan (indices and the commanded
 * flange pose, bit for bit) and the speed: equal plans, equal prints. */
uint64_t lc_plan_fingerprint(const lc_plan *plan);

/* Write DIR/run.yaml atomically (tmp, fsync, rename): format version, the
 * config file, the number of poses and the plan's fingerprint. */
int lc_run_manifest_write(const char *dir, const lc_config *cfg, const lc_plan *plan, lc_diag *diag);
/* The same with the run's kind (key 'kind'; lc_run_manifest_write writes
 * "calibrate"): only calibration runs are resumed, a manifest without the
 * key is one. */
#define LC_RUN_KIND_CALIBRATE "calibrate"
#define LC_RUN_KIND_VERIFY "verify"
int lc_run_manifest_write_kind(const char *dir, const lc_config *cfg, const lc_plan *plan, const char *kind,
			       lc_diag *diag);

/* For a resumed run: DIR/run.yaml must exist and name the same plan as
 * `plan` (else LC_EINVAL saying what differs), and every sample in `ds`
 * must be a pose of it, recorded once. done[i] (plan->n entries) is set for
 * the poses recorded; *n_done counts them. */
struct lc_dataset;
int lc_resume_check(const char *dir, const lc_plan *plan, const struct lc_dataset *ds, unsigned char *done,
		    size_t *n_done, lc_diag *diag);

/* DIR/run.yaml is a calibration run's (kind: calibrate, or no kind): else
 * LC_EINVAL saying whose dataset it is. Checked before anything is written. */
int lc_resume_kind_check(const char *dir, lc_diag *diag);

/* The newest calibration run directory under root (names are UTC stamps,
 * so the last in name order) that holds a manifest (--verify runs skipped).
 * LC_EINVAL when there is none. */
int lc_resume_latest(const char *root, char *dir, size_t len, lc_diag *diag);

#ifdef __cplusplus
}
#endif
#endif
