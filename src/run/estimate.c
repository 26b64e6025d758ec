/* The running estimate of the cell in a run (src/run/estimate.h). */
#include "run/estimate.h"

#include <math.h>
#include <signal.h>
#include <stdlib.h>
#include <string.h>

#include "lasercal/clock.h"
#include "lasercal/log.h"
#include "lasercal/render.h"
#include "lasercal/solver.h"
#include "lasercal/stripe.h"

enum {
	EVERY_NEW_PLANE = 5, /* poses between solves while the plane is not in the estimate */
	EVERY_KNOWN = 10,    /* and once it is (a group of the paper's plan) */
	MIN_CHECKS = 3,      /* unseen poses predicted before the band narrows */
	REFINE_ITERATIONS = 10,
};
#define MIN_BAND_PX 12.0    /* never narrower: the detector's own window and a stripe's width */
#define BAND_PER_ERROR 3.0  /* band = 3 x the worst recent prediction error + MIN_BAND_PX / 3 */
#define MAX_FIT_RMS_PX 1.0  /* an estimate that fits its own stripes worse is not used */
#define GOOD_PX 1.5         /* predictions this close need no new solve */

/* One solve: the solver holds its own copies of the samples, so the thread
 * touches nothing else. */
struct lc_estimate_job {
	lc_solver *s;
	lc_solution *sol;
	size_t n;     /* samples solved */
	int quiet;    /* cap this thread's log at warnings (the final solve's account is the one to read) */
	int rc;
	double dt;
};

static void *solve_job(void *arg)
{
	struct lc_estimate_job *j = arg;
	int cap = lc_log_thread_cap(j->quiet ? LC_LOG_WARN : -1);
	double t0 = lc_monotonic_s();
	j->rc = lc_solver_solve(j->s, j->sol);
	j->dt = lc_monotonic_s() - t0;
	lc_log_thread_cap(cap);
	return NULL;
}

static int finite_cell(const lc_cell *c)
{
	const lc_camera *k = &c->camera;
	double v[] = { k->fu, k->fv, k->u0, k->v0, k->k1, k->k2, k->p1, k->p2, c->laser_a[0], c->laser_a[1],
		       c->laser_a[2] };
	for (size_t i = 0; i < sizeof v / sizeof v[0]; i++)
		if (!isfinite(v[i]))
			return 0;
	return k->fu > 0 && k->fv > 0;
}

/* Wait for the job (if it ran in a thread) and take its result. */
static void adopt(lc_run_estimate *e)
{
	struct lc_estimate_job *j = e->job;
	if (!j)
		return;
	if (e->threaded) {
		double t0 = lc_monotonic_s();
		pthread_join(e->thread, NULL);
		double w = lc_monotonic_s() - t0;
		e->wait_s += w;
		if (w > e->wait_max_s)
			e->wait_max_s = w;
		e->threaded = 0;
	}
	e->job = NULL;
	e->attempts++;
	e->solve_s += j->dt;
	if (j->dt > e->solve_max_s)
		e->solve_max_s = j->dt;
	const lc_solution *sol = j->sol;
	int sane = (j->rc == 0 || j->rc == LC_ENOCONV) && sol->rms_px < MAX_FIT_RMS_PX && finite_cell(&sol->refined);
	if (sane) {
		e->have = 1;
		e->cell = sol->refined;
		e->solves++;
		memset(e->plane_known, 0, sizeof e->plane_known);
		for (size_t i = 0; i < j->n; i++) {
			int p = e->samples[i].plane;
			if (p >= 0 && p < LC_MAX_PLANES && p < e->cell.n_planes)
				e->plane_known[p] = 1;
		}
		LC_LOG(LC_LOG_DEBUG, "running estimate from %zu poses in %.3f s: %.3f px RMS", j->n, j->dt, sol->rms_px);
	} else {
		LC_LOG(LC_LOG_DEBUG, "running estimate from %zu poses not used (%s, %.3f px RMS, %.3f s)", j->n,
		       j->rc < 0 ? lc_solver_error(j->s) : "", sol->rms_px, j->dt);
	}
	lc_solver_free(j->s);
	free(j->sol);
	free(j);
}

void lc_run_estimate_wait(lc_run_estimate *e)
{
	adopt(e);
}

void lc_run_estimate_init(lc_run_estimate *e, int width, int height)
{
	memset(e, 0, sizeof *e);
	e->width = width;
	e->height = height;
	e->check_plane = -1;
}

void lc_run_estimate_free(lc_run_estimate *e)
{
	adopt(e);
	for (size_t i = 0; i < e->n; i++)
		free(e->samples[i].points);
	free(e->samples);
	e->samples = NULL;
	e->n = e->cap = 0;
}

static int cmp_double(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;
	return (x > y) - (x < y);
}

/* The 95th percentile of the distances of s's centres from the stripe cell
 * predicts (a few stray centres do not count); NaN when there is none. */
static double prediction_error(const lc_cell *cell, const lc_sample *s)
{
	double *uv = NULL;
	size_t n = 0;
	lc_diag ignore;
	if (lc_stripe_predict(cell, s->plane, &s->hand, &uv, &n, &ignore) < 0 || n < 2) {
		free(uv);
		return NAN;
	}
	double *d = malloc(s->n_points * sizeof *d);
	double err = NAN;
	if (d) {
		lc_polyline pl = { .pts = uv, .n = n, .cap = n };
		for (size_t k = 0; k < s->n_points; k++)
			d[k] = lc_polyline_distance(&pl, s->points[2 * k], s->points[2 * k + 1], NULL);
		qsort(d, s->n_points, sizeof *d, cmp_double);
		err = d[(size_t)(0.95 * (double)(s->n_points - 1))];
	}
	free(d);
	free(uv);
	return err;
}

static double worst_check(const lc_run_estimate *e)
{
	double worst = 0;
	for (size_t i = 0; i < e->n_checks; i++)
		if (e->check_px[i] > worst)
			worst = e->check_px[i];
	return worst;
}

/* The checks belong to one plane: another plane's stripes say nothing of
 * how well this one is known. */
static void check(lc_run_estimate *e, const lc_sample *s)
{
	if (s->plane != e->check_plane) {
		e->check_plane = s->plane;
		e->n_checks = 0;
	}
	if (!e->have || s->plane < 0 || s->plane >= LC_MAX_PLANES || !e->plane_known[s->plane])
		return;
	double err = prediction_error(&e->cell, s);
	if (!isfinite(err))
		err = 1e6; /* predicted out of the image but seen: a bad estimate */
	memmove(e->check_px + 1, e->check_px, (LC_ESTIMATE_CHECKS - 1) * sizeof e->check_px[0]);
	e->check_px[0] = err;
	if (e->n_checks < LC_ESTIMATE_CHECKS)
		e->n_checks++;
}

int lc_run_estimate_add(lc_run_estimate *e, const lc_sample *s)
{
	adopt(e);
	if (s->n_points < 2)
		return 0;
	check(e, s);
	if (e->n == e->cap) {
		size_t cap = e->cap ? 2 * e->cap : 64;
		lc_sample *m = realloc(e->samples, cap * sizeof *m);
		if (!m)
			return LC_ENOMEM;
		e->samples = m;
		e->cap = cap;
	}
	lc_sample c = *s;
	c.image = c.background = NULL;
	if (!(c.points = malloc(2 * s->n_points * sizeof *c.points)))
		return LC_ENOMEM;
	memcpy(c.points, s->points, 2 * s->n_points * sizeof *c.points);
	e->samples[e->n++] = c;
	return 0;
}

/* The closed form needs crossing stripes (two hand orientations) on two
 * working-plane poses (src/solver/closed_form.cpp): no solve before. */
static int can_start(const lc_run_estimate *e)
{
	int first_group[LC_MAX_PLANES], crossing[LC_MAX_PLANES] = { 0 }, planes = 0;
	for (int p = 0; p < LC_MAX_PLANES; p++)
		first_group[p] = -1;
	for (size_t i = 0; i < e->n; i++) {
		int p = e->samples[i].plane, g = e->samples[i].group;
		if (p < 0 || p >= LC_MAX_PLANES)
			continue;
		if (first_group[p] < 0)
			first_group[p] = g;
		else if (g != first_group[p] && !crossing[p]++)
			planes++;
	}
	return planes >= 2;
}

void lc_run_estimate_update(lc_run_estimate *e, int plane)
{
	adopt(e); /* the one before, if nothing has needed it since */
	int known = e->have && plane >= 0 && plane < LC_MAX_PLANES && e->plane_known[plane];
	if (e->n - e->n_at_attempt < (size_t)(known ? EVERY_KNOWN : EVERY_NEW_PLANE))
		return;
	if (!e->have && !can_start(e))
		return;
	if (known && plane == e->check_plane && e->n_checks >= MIN_CHECKS && worst_check(e) <= GOOD_PX)
		return; /* it predicts this plane's stripes well: no need to pay for another solve */
	e->n_at_attempt = e->n;
	lc_solver_options o;
	lc_solver_options_default(&o);
	o.image_width = e->width;
	o.image_height = e->height;
	/* cheap: a prediction of the next stripe, not the result */
	o.max_iterations = REFINE_ITERATIONS;
	o.compute_covariance = 0;
	o.reject_outliers = 0;
	o.estimate_hand_sigma = 0;
	struct lc_estimate_job *j = calloc(1, sizeof *j);
	if (j) {
		j->s = lc_solver_create(&o);
		j->sol = calloc(1, sizeof *j->sol);
	}
	if (!j || !j->s || !j->sol) {
		if (j) {
			lc_solver_free(j->s);
			free(j->sol);
		}
		free(j);
		return; /* out of memory: the nominal prediction stays */
	}
	int rc = 0;
	for (size_t i = 0; i < e->n && rc == 0; i++)
		rc = lc_solver_add_sample(j->s, &e->samples[i]);
	j->n = e->n;
	/* the solver's account of its starts is for the final solve; a debug
	 * log shows this one's too. That thread only: the service's main thread
	 * keeps its info lines meanwhile. */
	j->quiet = lc_log_level < LC_LOG_DEBUG;
	e->job = j;
	if (rc != 0) {
		j->rc = rc;
		return; /* adopted (and refused) by the next call */
	}
	/* the signals stay with the run's thread, as the stop watcher's do */
	sigset_t all, old;
	sigfillset(&all);
	pthread_sigmask(SIG_BLOCK, &all, &old);
	e->threaded = pthread_create(&e->thread, NULL, solve_job, j) == 0;
	pthread_sigmask(SIG_SETMASK, &old, NULL);
	if (!e->threaded)
		solve_job(j); /* no thread to be had: in line, as before */
}

const lc_cell *lc_run_estimate_for(lc_run_estimate *e, int plane, double nominal_band, double *band)
{
	adopt(e);
	*band = nominal_band;
	if (!e->have || plane < 0 || plane >= LC_MAX_PLANES || !e->plane_known[plane] || plane != e->check_plane ||
	    e->n_checks < MIN_CHECKS)
		return NULL;
	double b = BAND_PER_ERROR * worst_check(e) + MIN_BAND_PX / 3;
	if (b < MIN_BAND_PX)
		b = MIN_BAND_PX;
	if (nominal_band > 0 && b >= nominal_band)
		return NULL; /* no narrower than the nominal one: nothing gained */
	*band = b;
	return &e->cell;
}

void lc_run_estimate_rejected(lc_run_estimate *e)
{
	adopt(e);
	if (++e->rejected_in_row >= 2) {
		e->n_checks = 0;
		e->rejected_in_row = 0;
	}
}
