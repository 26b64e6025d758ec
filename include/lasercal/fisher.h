/* Fisher information of a calibration and the uncertainty it predicts
 * (issue 8, parts 2 and 3): the Cramer-Rao bound of every cell parameter and
 * of the positioning error on each working plane, for given hand poses and a
 * given noise model, before anything moves. Implemented in
 * src/solver/fisher.cpp (Eigen + Ceres Jets).
 *
 * The model is the refinement's (src/solver/residuals.hpp): the pixel-space
 * point-to-stripe distance of every stripe point, parameters fu fv skew u0 v0
 * k1 k2 p1 p2 (k1..p2 only with estimate_distortion), camera rotation (3) and
 * translation (3), laser plane (unit normal: 2 tangent dof, offset) and every
 * used working plane (2 + 1). Each point has noise pixel_sigma across the
 * stripe. Each sample's hand pose has the error of src/sim/synth.c: true t =
 * t + N(0, hand_sigma_mm) per base axis, true R = R Rx(e1) Ry(e2) Rz(e3) with
 * e_i ~ N(0, hand_sigma_deg); these six numbers per sample are nuisance
 * parameters with prior information 1/sigma^2, eliminated by the Schur
 * complement. The bound is the inverse of the reduced information matrix; it
 * is what an efficient (errors-in-variables) estimator reaches, and with
 * hand sigmas 0 what the paper's estimator (eq. 26) reaches. */
#ifndef LASERCAL_FISHER_H
#define LASERCAL_FISHER_H

#include <stddef.h>
#include <stdio.h>

#include "lasercal/common.h"
#include "lasercal/config.h"
#include "lasercal/model.h"
#include "lasercal/plan.h"
#include "lasercal/sample.h"
#include "lasercal/solver.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct lc_noise_model {
	double pixel_sigma;    /* stripe-point noise across the stripe, px (> 0) */
	double hand_sigma_mm;  /* hand position error per base axis, mm (>= 0) */
	double hand_sigma_deg; /* hand orientation error per axis, deg (>= 0) */
} lc_noise_model;

/* Below this reciprocal condition number of the scaled information matrix a
 * plan counts as degenerate (lc_predict_* return LC_EDEGENERATE). */
#define LC_FISHER_MIN_RCOND 1e-9

typedef struct lc_prediction {
	lc_cell_sigma sigma;   /* Cramer-Rao std dev of each contract parameter
				* (same units as lc_solution.sigma; NaN for planes
				* not observed and for fixed distortion terms) */
	int n_planes;          /* planes observed (1 + largest plane index) */
	double positioning_mm[LC_MAX_PLANES]; /* predicted RMS positioning error per
				* plane: RMS over the image grid of
				* lc_positioning_error, to first order */
	int n_params;          /* tangent-space parameters of the cell */
	int rank;              /* numerical rank of the scaled information */
	double rcond;          /* smallest / largest singular value of the
				* information scaled to unit diagonal (1 = perfect) */
	double condition;      /* 1 / rcond */
	size_t points;         /* stripe points used */
	char weak[256];        /* the least determined parameter combination in
				* words, e.g. "fu +0.71, camera t_z -0.70" */
} lc_prediction;
/* The predicted positioning error of the worst plane, mm (planes without a
 * finite figure left out; src/plan/tradeoff.c). */
double lc_prediction_worst_mm(const lc_prediction *p);

/* Prediction for samples observed on cell `truth` (hand poses as commanded,
 * noise-free stripe points at the density the detector delivers). opt NULL =
 * lc_solver_options_default (estimate_distortion is used). 0 with out filled;
 * LC_EDEGENERATE when the information matrix is singular or its rcond is
 * below LC_FISHER_MIN_RCOND (out->weak names the combination, diag says so
 * too); LC_EINVAL for bad input. */
int lc_predict_samples(const lc_cell *truth, const lc_sample *samples, size_t n,
		       const lc_noise_model *noise, const lc_solver_options *opt,
		       lc_prediction *out, lc_diag *diag);

/* Prediction for a motion plan on the nominal cell: the stripe of every pose
 * is its noise-free image (lc_stripe_image_points), with points_per_stripe
 * points each; 0 = the detector's density (one point per pixel of visible
 * stripe length). Same return values as above. */
int lc_predict_plan(const lc_cell *nominal, const lc_plan *plan, const lc_noise_model *noise,
		    int points_per_stripe, lc_prediction *out, lc_diag *diag);

/* A predictor for many plans on one nominal cell with one noise model (the
 * plan search): what does not depend on the plan (each plane's image grid of
 * the positioning error) is computed once, the scratch memory kept.
 * lc_predict_plan is create, one run with flags 0, free. */
typedef struct lc_plan_predictor lc_plan_predictor;
int lc_plan_predictor_create(const lc_cell *nominal, const lc_noise_model *noise, lc_plan_predictor **out,
			     lc_diag *diag);
/* Flags of lc_plan_predictor_run. */
enum {
	/* with points_per_stripe > 0: each stripe's information scaled by (its
	 * point count at the detector's density) / points_per_stripe, so that a
	 * few points stand for the detector's; the prediction approximates that
	 * of points_per_stripe 0 at a fraction of the cost */
	LC_PREDICT_DETECTOR_WEIGHT = 1,
	/* only positioning_mm, rank, rcond, condition and weak; sigma is NaN */
	LC_PREDICT_POSITIONING_ONLY = 2,
	/* the stripe's arc length tabulated at 2 x its points (at least 16),
	 * not at LC_STRIPE_ARC_SAMPLES: the points spaced a little less evenly */
	LC_PREDICT_COARSE_ARC = 4,
};
int lc_plan_predictor_run(lc_plan_predictor *p, const lc_plan *plan, int points_per_stripe, unsigned flags,
			  lc_prediction *out, lc_diag *diag);
void lc_plan_predictor_free(lc_plan_predictor *p);

/* Plan optimisation: the motion shape (laser tilt, the groups' stripe
 * azimuth, the translation step and each translation direction, see
 * lc_plan_shape) that minimises the predicted positioning error (RMS
 * over the planes) for cfg's numbers of orientations, directions and steps.
 * Coordinate descent from the default shape and from random starts; every
 * candidate must keep each stripe in view (also with the step 1 / 0.8 times
 * longer, the margin lc_plan_build leaves for the nominal cell's errors) and
 * every pose inside the safety envelope, and must not be degenerate. */
typedef struct lc_plan_optimise_options {
	int max_evaluations;   /* predictions in all; default 300 */
	int restarts;          /* random starts besides the default shape; default 3 */
	unsigned long long seed; /* of the random starts; default 1 */
	int points_per_stripe; /* during the search (the final prediction uses the
				* detector's density); default 40 */
	/* 0 (default): each candidate's prediction through one lc_plan_predictor
	 * (the planes' positioning grids computed once), positioning error only,
	 * coarse arc tables. 1: lc_predict_plan in full per candidate, as the
	 * search did before: the baseline of bench_plan. */
	int full_prediction;
} lc_plan_optimise_options;

typedef struct lc_plan_optimise_report {
	lc_plan_shape shape;       /* the best shape */
	double start_mm, best_mm;  /* objective of the default shape and of the best */
	int evaluations, infeasible;
} lc_plan_optimise_report;

void lc_plan_optimise_options_default(lc_plan_optimise_options *opt);
/* plan: the optimised plan (free with lc_plan_free), pred its prediction at
 * the detector's density; rep (may be NULL) the search. opt NULL = defaults.
 * Errors as lc_plan_build (no feasible shape) and lc_predict_plan. */
int lc_plan_optimise(const lc_config *cfg, const lc_noise_model *noise, const lc_plan_optimise_options *opt,
		     lc_plan *plan, lc_prediction *pred, lc_plan_optimise_report *rep, lc_diag *diag);

/* The noise model of cfg: the robot's accuracy solver.hand_sigma_mm/deg (or,
 * when the config states none, the typical figures below), the point noise
 * solver.pixel_sigma, or plan.pixel_sigma when that is 0. Returns 1 when the
 * robot's accuracy is the config's, 0 when it is the typical figures. */
#define LC_TYPICAL_HAND_SIGMA_MM 0.02  /* a well-kept industrial arm, 1 sigma per axis */
#define LC_TYPICAL_HAND_SIGMA_DEG 0.005
int lc_noise_model_from_config(const lc_config *cfg, lc_noise_model *nm);
/* lc_plan_build with the plan's prediction (at the detector's density, with
 * cfg's noise model): the default shape, or the optimised one with
 * cfg->plan.optimise. LC_EDEGENERATE (nothing built) when the plan cannot
 * determine the cell, diag naming the combination. A point laser's plan
 * (cell.laser: point) has no prediction: *pred is zeroed (n_params 0). */
int lc_plan_build_predicted(const lc_config *cfg, lc_plan *plan, lc_prediction *pred, lc_diag *diag);

/* The plan of a tradeoff row (lasercal/plan.h): its shape on cfg's nominal
 * cell, checked against the envelope, predicted (refused when degenerate,
 * as lc_plan_build_predicted) and in the run's order. */
int lc_plan_build_choice(const lc_config *cfg, const lc_plan_choice *choice, lc_plan *plan, lc_prediction *pred,
			 lc_diag *diag);
/* The shape at the shortest step (down to 0.3 x its step) whose worst-plane
 * prediction at the detector's density is still target_mm or better (and,
 * rms_max_mm > 0, its RMS over the planes rms_max_mm or better), every
 * stripe in view (also at step / 0.8) and every pose inside the envelope:
 * bisection on the step, the result always a step verified to meet the
 * target. *shape is changed only on success; 1 when shortened, 0 when the
 * shape does not predict the target or a shorter step does not, < 0 on error
 * (LC_ENOMEM). pred (may be NULL) the prediction of the shape returned. */
int lc_plan_shorten(const lc_config *cfg, const lc_noise_model *noise, double target_mm, double rms_max_mm,
		    lc_plan_shape *shape, lc_prediction *pred, lc_diag *diag);
/* The RMS over the planes of the predicted positioning error (planes without
 * a finite figure left out), mm; NaN if none. */
double lc_prediction_rms_mm(const lc_prediction *p);

/* The mean squared distance (mm^2) between the points est and truth place at
 * the pixels of lc_positioning_error's grid on plane p: the measured
 * counterpart of lc_prediction.positioning_mm (squared). NaN if none. */
double lc_positioning_ms(const lc_cell *est, const lc_cell *truth, int p);

/* The prediction as text, one line per parameter ("# " prefixed), for
 * lasercald --plan and the benchmarks. */
void lc_prediction_print(FILE *out, const lc_prediction *p);

#ifdef __cplusplus
}
#endif
#endif
