/* The run's stop watcher (src/run/stop_watch.c): a thread that waits for the
 * stop request (lasercal/stop.h; the hooks' polled should_abort too) and
 * has the robot stopped at once, whatever the run's own thread is doing (a
 * capture, a plane-change prompt, a full pipeline). The robot driver's
 * stop() takes the link after the request in flight (lasercal/driver.h). */
#ifndef LASERCAL_RUN_STOP_WATCH_H
#define LASERCAL_RUN_STOP_WATCH_H

#include <pthread.h>
#include <stdatomic.h>

#include "lasercal/driver.h"
#include "lasercal/run.h"
#include "lasercal/stop.h"

typedef struct lc_stop_watch {
	lc_stop *stop;        /* the hooks', or own */
	lc_stop own;
	int (*should_abort)(void *ctx); /* polled every POLL_S; NULL: none */
	void *ctx;
	const lc_robot_ops *ops;
	void *rob;
	int quit[2];          /* written when the run ends */
	pthread_t thread;
	int started;
	atomic_int fired;     /* the robot's stop() has returned */
	double t_request, t_stopped; /* CLOCK_MONOTONIC; valid once fired */
	int stop_rc;
} lc_stop_watch;

/* Before anything: the stop request of hooks (or one of its own). */
int lc_stop_watch_init(lc_stop_watch *w, const lc_run_hooks *hooks, lc_diag *diag);
/* Watch for the robot (once its driver is open). */
int lc_stop_watch_start(lc_stop_watch *w, const lc_robot_ops *ops, void *rob, lc_diag *diag);
/* A stop was requested (the run must not switch the laser on, capture or
 * append from now on). */
int lc_stop_watch_requested(lc_stop_watch *w);
/* Ends the thread (waiting for a stop() in progress; a request that came
 * before it is carried out first), then frees; a second call does nothing. */
void lc_stop_watch_fini(lc_stop_watch *w);

#endif
