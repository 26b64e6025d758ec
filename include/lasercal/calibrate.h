/* From a dataset to a solution: shared by --solve, --calibrate and the service. */
#ifndef LASERCAL_CALIBRATE_H
#define LASERCAL_CALIBRATE_H

#include "lasercal/common.h"
#include "lasercal/dataset.h"
#include "lasercal/solver.h"
#include "lasercal/stripe.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Detect the stripes of samples that have an image but no points (all of
 * them with redetect), hand the samples to the solver and solve. Returns 0 on
 * a converged calibration; LC_EDATA (diag names the file, sample and problem),
 * LC_EDEGENERATE (diag names the condition that failed), LC_ENOCONV (sol holds
 * the best attempt), or another error. */
/* The noise of a sample's stripe centres across the stripe, px: the RMS over
 * the points of the Cramer-Rao bound of a Gaussian profile's centre,
 * noise sqrt(2 width / sqrt(pi)) / strength (the detector reaches it within a
 * few %, see doc/accuracy.md). 0 when there are no points. */
double lc_stripe_point_sigma(const lc_stripe_result *res);

int lc_solve_dataset(lc_dataset *ds, const lc_solver_options *opt, int redetect, lc_solution *sol,
		     lc_diag *diag);

/* Mean and max distance (mm) between the points of plane `plane` that the
 * estimated and the true cell place at the same pixels: a grid of pixels over
 * the image is back-projected through each cell's camera onto its own plane.
 * The positioning error a user of the calibration sees. */
int lc_positioning_error(const lc_cell *est, const lc_cell *truth, int plane, double *mean_mm,
			 double *max_mm);

/* Pixel (u, v) back-projected through the camera of cell c onto its working
 * plane p: the base-frame point X. -1 when the ray misses the plane (parallel,
 * or the plane behind the camera). */
int lc_cell_backproject(const lc_cell *c, int p, double u, double v, double X[3]);

#ifdef __cplusplus
}
#endif
#endif
