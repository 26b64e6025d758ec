/* The solver shim: closed form (paper III-A) and Ceres refinement (III-B)
 * behind a C API. Opaque handle; create / add samples / solve / free; no C++
 * exception ever crosses this boundary. Implemented in src/solver/. */
#ifndef LASERCAL_SOLVER_H
#define LASERCAL_SOLVER_H

#include <stddef.h>

#include "lasercal/common.h"
#include "lasercal/model.h"
#include "lasercal/sample.h"

#ifdef __cplusplus
extern "C" {
#endif

/* One standard deviation of each refined parameter (result contract's sigma). */
typedef struct lc_cell_sigma {
	double fu, fv, skew, u0, v0, k1, k2, p1, p2;
	double camera_zyx_deg[3];
	double camera_t[3];
	double laser_a[3];
	double plane_a[LC_MAX_PLANES][3];
	double laser_point[3], laser_dir[3]; /* point laser (laser_a is then NaN) */
	/* predicted 1-sigma positioning error per working plane, mm: RMS over the
	 * image grid of lc_positioning_error of the error of a back-projected
	 * pixel (result sigma.positioning_mm) */
	double positioning_mm[LC_MAX_PLANES];
	double k3;   /* the opencv model's (camera.model opencv); its skew is 0, sigma 0 */
} lc_cell_sigma;

/* A sample left out of the estimate (result fit.rejected). */
#define LC_MAX_REJECTED 512
typedef struct lc_rejected_sample {
	int sample;         /* index in the solver's order (lc_solve_dataset: in dataset.yaml's) */
	int plane, group, direction, step;
	double rms_px;      /* RMS of its points' residuals against the fit, px */
	char reason[48];    /* e.g. "stripe off its pose's line (12.3 px)" */
	char image[80];     /* its image (lc_solve_dataset), "" if none */
} lc_rejected_sample;

typedef struct lc_solution {
	lc_cell closed_form;   /* the start that won, before refinement */
	lc_cell refined;
	lc_cell_sigma sigma;
	int converged;         /* 1 when the refinement converged */
	double rms_px;         /* RMS point-to-stripe distance, pixels */
	size_t samples, points;
	char start[32];        /* which start won: "full", "constrained", ... */
	int starts_tried;
	int iterations;
	double cost;           /* final cost (sum of squared px residuals / 2; for the
				* weighted estimators the objective in noise units) */
	double seconds;        /* wall time of lc_solver_solve */
	/* The estimator that produced `refined` and `sigma` (result fit.estimator):
	 * "paper" = eq. (26); "eiv" = errors-in-variables with hand_sigma_*. */
	char estimator[16];
	double hand_sigma_mm, hand_sigma_deg;
	double pixel_sigma;    /* point noise used to weight the points, px (given
				* or estimated); NaN when the points are not weighted */
	int pixel_sigma_estimated; /* 1: pixel_sigma from the data; 2: from the
				* detector (each sample weighted by its own point_sigma,
				* pixel_sigma their median) */
	int robust_loss;       /* 1 = Cauchy loss on the points */
	/* The hand-pose noise: 0 = none (the paper's estimator was asked for),
	 * 1 = configured (given in the options), 2 = estimated from the data. */
	int hand_sigma_source;
	double hand_sigma_est_mm, hand_sigma_est_deg; /* what the data say (also when
				* configured), 1 sigma per axis; NaN when not estimated */
	size_t points_trimmed; /* points beyond 5 sigma of their stripe's curve, left out */
	/* Samples left out: inconsistent with the others or undeterminable. The
	 * list holds the first LC_MAX_REJECTED; n_rejected counts them all. */
	size_t n_rejected;
	lc_rejected_sample rejected[LC_MAX_REJECTED];
	char failure[256];     /* when not converged: what is wrong, for the user */
} lc_solution;

typedef struct lc_solver_options {
	int image_width, image_height; /* needed for the constrained start */
	int max_iterations;            /* refinement; default 100 */
	int closed_form_only;          /* skip refinement (tests, benchmarks) */
	int full_closed_form_only;     /* only the paper's unconstrained start, no others */
	int estimate_distortion;       /* default 1: refine k1 k2 p1 p2 */
	int compute_covariance;        /* default 1 */
	int threads;                   /* default 1 */
	int verbose;                   /* Ceres progress to stderr */
	/* Errors-in-variables refinement: one standard deviation of the robot's
	 * hand-pose error (per axis). Both 0 = the paper's estimator (eq. 26). */
	double hand_sigma_mm, hand_sigma_deg;
	double pixel_sigma;            /* stripe-point noise, px; 0 = estimated from the
					* scatter of each stripe about its own curve */
	int robust_loss;               /* 1 = Cauchy loss on stripe points, scale 2.385 x pixel noise */
	/* LC_LASER_LINE (default) or LC_LASER_POINT (lasercal/model.h): what the
	 * samples saw, a stripe (>= 2 points) or a spot (1 point; the solution's
	 * laser is then the ray, src/solver/point_*.cpp). */
	int laser;
	/* Default 1: with both hand sigmas 0, estimate the robot's hand-pose noise
	 * from the data and use the errors-in-variables model with it. 0 = hand
	 * sigmas 0 mean the paper's estimator (eq. 26). */
	int estimate_hand_sigma;
	/* Default 1: test every sample against the noise model, leave the
	 * inconsistent ones out and solve again; a fit that still fails, or from
	 * which more than max_reject_fraction of the samples had to go, is not
	 * converged. 0 = every sample used, no test. */
	int reject_outliers;
	double max_reject_fraction;    /* default 0.2 */
	/* lc_camera_model of the result: LC_CAMERA_PAPER (default), or
	 * LC_CAMERA_OPENCV: the final refinement estimates OpenCV's plumb_bob
	 * (k1 k2 p1 p2 k3, skew 0) from the best paper-model start. */
	int camera_model;
} lc_solver_options;

typedef struct lc_solver lc_solver;

void lc_solver_options_default(lc_solver_options *opt);
/* NULL only when out of memory. */
lc_solver *lc_solver_create(const lc_solver_options *opt);
/* One image (lasercal/sample.h): the hand pose read back from the robot and
 * its stripe centres (at least 2), the indices, and point_sigma (0 = unknown:
 * then estimated from the data). Copies what it needs (not the file names).
 * 0 or LC_EINVAL (message in lc_solver_error). */
int lc_solver_add_sample(lc_solver *s, const lc_sample *sample);
/* 0 on a converged calibration; LC_EDEGENERATE when the data cannot determine
 * the solution (the message names the condition that failed and the poses
 * that would fix it), LC_ENOCONV when no start converged or the fit is not
 * consistent with the noise model (out still holds the best attempt, with
 * converged 0 and out->failure saying what is wrong). */
int lc_solver_solve(lc_solver *s, lc_solution *out);
/* The closed form alone (the paper's, or constrained when `constrained`). */
int lc_solver_closed_form(lc_solver *s, int constrained, lc_cell *out);
const char *lc_solver_error(const lc_solver *s);
void lc_solver_free(lc_solver *s);

#ifdef __cplusplus
}
#endif
#endif
