/* The running estimate of the cell in a calibration run (src/run/estimate.c):
 * the poses recorded so far solved now and then (closed form and a short
 * refinement), so that the next pose's stripe is predicted from the cell as
 * measured instead of the nominal one, and looked for in a narrower band.
 * The band is earned: it is set from how far the estimate's predictions of
 * poses it had not seen were from the stripes then found, on the same
 * working plane; until a few such poses have been checked (and after the
 * estimate was distrusted) the nominal prediction and band are used.
 *
 * The solve runs in a thread of its own: lc_run_estimate_update starts it
 * (the run calls it just before a move) and the next call that needs the
 * estimate (for, add, rejected, wait, free) waits for it and adopts it. So
 * the run uses the same estimate at the same pose as a solve in line would,
 * and the solve overlaps the move, the settling and the capture. */
#ifndef LASERCAL_RUN_ESTIMATE_H
#define LASERCAL_RUN_ESTIMATE_H

#include <pthread.h>
#include <stddef.h>

#include "lasercal/model.h"
#include "lasercal/sample.h"

#define LC_ESTIMATE_CHECKS 5 /* out-of-sample checks that set the band */

typedef struct lc_run_estimate {
	int width, height;
	lc_sample *samples;   /* copies, each with its own points */
	size_t n, cap;
	size_t n_at_attempt;  /* samples at the last solve attempt */
	int have;             /* cell is a sane estimate */
	lc_cell cell;
	int plane_known[LC_MAX_PLANES]; /* the estimate had stripes on this plane */
	int check_plane;      /* the plane of the checks below; -1: none */
	double check_px[LC_ESTIMATE_CHECKS]; /* prediction error of the last unseen poses, px */
	size_t n_checks;
	int rejected_in_row;  /* poses whose stripe was only outside the estimate's band */
	int solves;           /* successful solves, attempts, and their time */
	int attempts;
	double solve_s, solve_max_s;
	double wait_s, wait_max_s; /* of that, the time callers waited for a solve */
	struct lc_estimate_job *job; /* the solve in flight, NULL if none */
	pthread_t thread;
	int threaded;         /* job runs in thread (else it already ran in line) */
} lc_run_estimate;

void lc_run_estimate_init(lc_run_estimate *e, int width, int height);
void lc_run_estimate_free(lc_run_estimate *e);
/* A recorded pose: first checked against the estimate's prediction (when it
 * had not seen the pose), then kept for the next solve. 0 or LC_ENOMEM. */
int lc_run_estimate_add(lc_run_estimate *e, const lc_sample *s);
/* Solve again when enough poses were recorded since the last attempt (5
 * while the estimate lacks `plane`, else 10). A solve that fails or looks
 * wrong keeps the previous estimate. */
void lc_run_estimate_update(lc_run_estimate *e, int plane);
/* The cell to predict a pose on `plane` with and the band's half-width, at
 * most nominal_band: NULL when the nominal cell and band are to be used. */
const lc_cell *lc_run_estimate_for(lc_run_estimate *e, int plane, double nominal_band, double *band);
/* Wait for the solve in flight, if any, and adopt it. */
void lc_run_estimate_wait(lc_run_estimate *e);
/* The stripe of a pose was found only outside the estimate's band: after two
 * such poses in a row the estimate's checks are forgotten (the nominal band
 * again until it has predicted well again). */
void lc_run_estimate_rejected(lc_run_estimate *e);

#endif
