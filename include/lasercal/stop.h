/* A request to stop a run now, from a signal handler, another thread or the
 * control socket. Requesting is async-signal-safe (an atomic flag and a byte
 * written to a pipe); the run's stop watcher (src/run/stop_watch.c) waits on
 * the pipe with poll() and has the robot stopped at once, whatever the run's
 * own thread is doing. */
#ifndef LASERCAL_STOP_H
#define LASERCAL_STOP_H

#include <stdatomic.h>

#include "lasercal/common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct lc_stop {
	atomic_int requested;  /* set after t_request */
	atomic_int claimed;    /* the first request takes it */
	int pipe[2];           /* [0] readable once requested; -1 before init */
	double t_request;      /* CLOCK_MONOTONIC of the first request; valid once requested */
} lc_stop;

/* LC_EIO when no pipe can be made. */
int lc_stop_init(lc_stop *s, lc_diag *diag);
void lc_stop_fini(lc_stop *s);
/* Async-signal-safe; a second request changes nothing. */
void lc_stop_request(lc_stop *s);
int lc_stop_requested(lc_stop *s);
/* For poll(): POLLIN once requested. */
int lc_stop_fd(const lc_stop *s);
/* Forget a request (between two runs that share one lc_stop). */
void lc_stop_reset(lc_stop *s);

#ifdef __cplusplus
}
#endif
#endif
