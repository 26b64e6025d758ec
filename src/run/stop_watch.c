/* The run's stop watcher (src/run/stop_watch.h). */
#include "run/stop_watch.h"

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <string.h>
#include <unistd.h>

#include "lasercal/clock.h"
#include "lasercal/log.h"

/* How often a hooks->should_abort without a stop request is polled, ms. */
#define POLL_MS 50

int lc_stop_watch_init(lc_stop_watch *w, const lc_run_hooks *hooks, lc_diag *diag)
{
	memset(w, 0, sizeof *w);
	w->quit[0] = w->quit[1] = w->own.pipe[0] = w->own.pipe[1] = -1;
	if (hooks && hooks->stop) {
		w->stop = hooks->stop;
	} else {
		LC_TRY(lc_stop_init(&w->own, diag));
		w->stop = &w->own;
	}
	if (hooks) {
		w->should_abort = hooks->should_abort;
		w->ctx = hooks->ctx;
	}
	if (pipe2(w->quit, O_CLOEXEC) != 0) {
		w->quit[0] = w->quit[1] = -1;
		return lc_fail(diag, LC_EIO, "stop watcher: cannot make a pipe: %s", strerror(errno));
	}
	return 0;
}

static int polled_abort(lc_stop_watch *w)
{
	return w->should_abort && w->should_abort(w->ctx);
}

static void *watch_main(void *arg)
{
	lc_stop_watch *w = arg;
	for (;;) {
		struct pollfd p[2] = { { .fd = lc_stop_fd(w->stop), .events = POLLIN },
				       { .fd = w->quit[0], .events = POLLIN } };
		/* without a pipe (lc_stop_init failed) the flag is polled too */
		int n = poll(p, 2, w->should_abort || p[0].fd < 0 ? POLL_MS : -1);
		if (n < 0 && errno != EINTR)
			break;
		/* the request first: a run that saw it may end (and write quit)
		 * before this thread wakes; the robot is stopped all the same */
		if (lc_stop_requested(w->stop) || polled_abort(w)) {
			lc_stop_request(w->stop); /* a polled abort becomes the request */
			w->t_request = w->stop->t_request;
			w->stop_rc = w->ops->stop(w->rob);
			w->t_stopped = lc_monotonic_s();
			atomic_store(&w->fired, 1);
			LC_LOG(LC_LOG_INFO, "stop requested: the robot was told to stop and switch the laser off "
			       "%.1f ms later%s", 1e3 * (w->t_stopped - w->t_request),
			       w->stop_rc < 0 ? " (the link did not confirm it)" : "");
			return NULL;
		}
		if (p[1].revents)
			return NULL;
	}
	return NULL;
}

int lc_stop_watch_start(lc_stop_watch *w, const lc_robot_ops *ops, void *rob, lc_diag *diag)
{
	w->ops = ops;
	w->rob = rob;
	/* the signals stay with the run's thread (a prompt's read ends on them) */
	sigset_t all, old;
	sigfillset(&all);
	pthread_sigmask(SIG_BLOCK, &all, &old);
	int rc = pthread_create(&w->thread, NULL, watch_main, w);
	pthread_sigmask(SIG_SETMASK, &old, NULL);
	if (rc != 0)
		return lc_fail(diag, LC_ENOMEM, "stop watcher: cannot start a thread: %s", strerror(rc));
	w->started = 1;
	return 0;
}

int lc_stop_watch_requested(lc_stop_watch *w)
{
	return (w->stop && lc_stop_requested(w->stop)) || atomic_load(&w->fired);
}

void lc_stop_watch_fini(lc_stop_watch *w)
{
	if (w->started) {
		if (write(w->quit[1], "q", 1) < 0)
			LC_LOG(LC_LOG_WARN, "stop watcher: cannot end it: %s", strerror(errno));
		pthread_join(w->thread, NULL);
		w->started = 0;
	}
	for (int i = 0; i < 2; i++)
		if (w->quit[i] >= 0)
			close(w->quit[i]);
	w->quit[0] = w->quit[1] = -1;
	if (w->stop == &w->own)
		lc_stop_fini(&w->own);
	w->stop = NULL;
}
