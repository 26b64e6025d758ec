/* Synthetic cells and observations with exact ground truth, for tests,
 * benchmarks and the simulated cell (paper Section IV-A noise model). */
#ifndef LASERCAL_SYNTH_H
#define LASERCAL_SYNTH_H

#include <stddef.h>
#include <stdint.h>

#include "lasercal/common.h"
#include "lasercal/model.h"
#include "lasercal/solver.h"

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

/* The paper's motion shape: per plane, `groups` hand orientations; per
 * orientation a start pose and `directions` translation directions of
 * `steps` steps of `step_mm` each. */
typedef struct lc_synth_plan_options {
	int groups;             /* M, default 3 */
	int directions;         /* N, default 3 */
	int steps;              /* K, default 3 */
	double step_mm;         /* default 20 */
	int points_per_stripe;  /* L, default 60 */
	/* The shape of the motion; 0 everywhere = the paper-like default shape
	 * described at lc_synth_plan in src/sim/synth.c (plan optimisation varies it). */
	double tilt_deg;        /* laser plane tilt away from the working-plane normal; 0 = 18 */
	double azimuth_deg;     /* added to every group's stripe angle in the working plane */
	int custom_directions;  /* 1: translation direction j is dir_deg[j] = {azimuth,
				 * elevation} in degrees: cos(el) (cos(az) u + sin(az) e) +
				 * sin(el) s n, with u the start stripe's direction, e the
				 * laser normal's in-plane part, s n the working-plane normal
				 * towards the camera (the default is {45, 0}, {-45, 0}, {-90, 45}) */
	double dir_deg[3][2];
} lc_synth_plan_options;

typedef struct lc_synth_noise {
	double image_px;  /* sigma of each stripe point, per axis */
	double hand_mm;   /* sigma of the hand position error, per axis */
	double hand_deg;  /* sigma of the hand orientation error, per axis */
} lc_synth_noise;

typedef struct lc_synth_sample {
	int plane, group, direction, step;
	double hand_R[9], hand_t[3];  /* as commanded and read back (what the dataset records) */
	double true_R[9], true_t[3];  /* the pose the hand really had (hand-pose error applied) */
	double *uv;                   /* 2 * n_points, distorted pixels, image noise applied */
	size_t n_points;
} lc_synth_sample;

void lc_synth_plan_options_default(lc_synth_plan_options *opt);
/* Hand poses (groups * (1 + directions * steps) per plane) that put every
 * stripe inside the image; uv is not filled yet. Order: plane, group (numbered
 * p * groups + m), then the start pose (direction -1, step 0) and direction
 * 0..N-1 with steps 1..K (position = start + k * step_mm * direction).
 * opt NULL = defaults; LC_EINVAL for bad options (directions must be 1..3);
 * LC_EDEGENERATE when the cell cannot be planned (a plane out of view, or a
 * stripe whose visible part spans under 40 % of the image diagonal: use
 * shorter or fewer steps). Free with lc_synth_free. */
int lc_synth_plan(const lc_cell *truth, const lc_synth_plan_options *opt,
		  lc_synth_sample **out, size_t *n_out, lc_diag *diag);
/* Apply the hand-pose error (true_* = hand_* perturbed: t + N(0, hand_mm)
 * per axis, R Rx(e1) Ry(e2) Rz(e3) with e_i ~ N(0, hand_deg)) and compute
 * each sample's stripe points from the true pose: points_per_stripe points
 * evenly spaced (image arc length) along the visible stripe, ends
 * LC_SYNTH_MARGIN_PX inside the border, plus N(0, image_px) per axis.
 * Replaces any earlier uv. noise NULL = none. Deterministic in seed: the
 * same seed draws the same normalised errors at every noise level. */
int lc_synth_observe(const lc_cell *truth, lc_synth_sample *samples, size_t n,
		     int points_per_stripe, const lc_synth_noise *noise, uint64_t seed,
		     lc_diag *diag);
void lc_synth_free(lc_synth_sample *samples, size_t n);
/* The solver's view of a sample (points not copied: valid while s lives). */
void lc_synth_sample_input(const lc_synth_sample *s, lc_sample_in *in);
/* DIR/dataset.yaml (dataset contract) of samples observed on cell's camera;
 * diag names the file on error. */
int lc_synth_write_dataset(const char *dir, const lc_cell *cell, const lc_synth_sample *s, size_t n,
			   lc_diag *diag);

/* Stripe points stay this far inside the image border, px. */
#define LC_SYNTH_MARGIN_PX 3.0
/* The part of the stripe of hand pose (R, t) on plane `plane` that projects
 * inside the image, margin_px from the border: x = point + s dir for s in
 * s_range (point, dir as lc_stripe_line_base); chord_px (may be NULL) is the
 * image distance between its ends. The longest visible piece when the curve
 * leaves and re-enters the view. LC_EDEGENERATE when no part is visible. */
int lc_synth_visible_segment(const lc_cell *cell, int plane, const double hand_R[9],
			     const double hand_t[3], double margin_px, double point[3],
			     double dir[3], double s_range[2], double *chord_px);

/* Deterministic Gaussian random numbers (xoshiro256** + Box-Muller), so that
 * every test and benchmark can print and replay its seed. */
typedef struct lc_rng {
	uint64_t s[4];
	int has_spare;
	double spare;
} lc_rng;
void lc_rng_seed(lc_rng *r, uint64_t seed);
double lc_rng_uniform(lc_rng *r);  /* [0, 1) */
double lc_rng_gauss(lc_rng *r);    /* N(0, 1) */

#ifdef __cplusplus
}
#endif
#endif
