/* Synthetic cells and observations with exact ground truth, for tests,
 * benchmarks and the simulated cell (paper Section IV-A noise model). The
 * poses come from the planner (lasercal/plan.h), the stripe geometry from
 * the cell model (lasercal/model.h); this adds the noise and the truth. */
#ifndef LASERCAL_SYNTH_H
#define LASERCAL_SYNTH_H

#include <stddef.h>
#include <stdint.h>

#include "lasercal/common.h"
#include "lasercal/model.h"
#include "lasercal/plan.h"
#include "lasercal/rng.h"
#include "lasercal/sample.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Known cells by name: "paper-sim" (Section IV-A: 640x480, fu = fv = 1000,
 * camera at [510 151 430], three planes), "paper-real" (a cell shaped like the
 * Table I experiment: 1280x1024, strong distortion, camera ~840 mm from the
 * base, plane poses 10-17 deg apart). Returns LC_EINVAL for an unknown name. */
int lc_synth_cell(const char *name, lc_cell *truth);
/* The names above, NULL-terminated. */
extern const char *const lc_synth_cell_names[];

typedef struct lc_synth_noise {
	double image_px;  /* sigma of each stripe point, per axis */
	double hand_mm;   /* sigma of the hand position error, per axis */
	double hand_deg;  /* sigma of the hand orientation error, per axis */
} lc_synth_noise;

/* Stripe points per image unless a caller asks otherwise. */
#define LC_SYNTH_POINTS_PER_STRIPE 60

/* Synthetic samples: what a dataset records (samples: hand poses as
 * commanded and read back, the stripes observed) and, beside them, what only
 * a simulation knows (truth[i]: the pose the hand really had for sample i).
 * The samples' points belong to this set. A sub-range {samples + k, truth +
 * k, m} is a set too, for observing part of it (but not for freeing). */
typedef struct lc_synth_set {
	lc_sample *samples;
	lc_rigid *truth;
	size_t n;
} lc_synth_set;

/* The planner's poses of `shape` on cell `truth` (lc_plan_design; shape NULL
 * = the default shape) as samples without observations, truth = commanded.
 * Errors as lc_plan_design; out is then empty. Free with lc_synth_free. */
int lc_synth_plan(const lc_cell *truth, const lc_plan_shape *shape, lc_synth_set *out, lc_diag *diag);
/* The same for given poses (a plan's, say), copied without observations. */
int lc_synth_from_poses(const lc_sample *poses, size_t n, lc_synth_set *out, lc_diag *diag);
/* Apply the hand-pose error (truth = hand perturbed: t + N(0, hand_mm) per
 * axis, R Rx(e1) Ry(e2) Rz(e3) with e_i ~ N(0, hand_deg)) and compute each
 * sample's stripe points from the true pose: lc_stripe_image_points with
 * points_per_stripe points and LC_VIEW_MARGIN_PX, plus N(0, image_px) per
 * axis. Replaces any earlier points. noise NULL = none. Deterministic in
 * seed: the same seed draws the same normalised errors at every noise level. */
int lc_synth_observe(const lc_cell *truth, lc_synth_set *set, int points_per_stripe, const lc_synth_noise *noise,
		     uint64_t seed, lc_diag *diag);
/* Frees the samples' points and both arrays; set becomes empty (NULL is fine). */
void lc_synth_free(lc_synth_set *set);
/* DIR/dataset.yaml (dataset contract) of samples observed on cell's camera;
 * diag names the file on error. */
int lc_synth_write_dataset(const char *dir, const lc_cell *cell, const lc_sample *samples, size_t n,
			   lc_diag *diag);

#ifdef __cplusplus
}
#endif
#endif
