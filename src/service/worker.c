/* The run's thread: lc_run_calibration or lc_verify_run blocks there, and
 * talks to the main thread only through s->mu, s->cv and the wake pipe. */
#include <signal.h>
#include <stdio.h>
#include <string.h>

#include "lasercal/clock.h"
#include "lasercal/log.h"
#include "service/service_internal.h"

static void hook_progress(void *ctx, const lc_run_progress *p)
{
	svc *s = ctx;
	pthread_mutex_lock(&s->mu);
	/* The run reports pose 0 when it pauses: keep the count of poses done. */
	size_t pose = !strcmp(p->phase, "paused") && s->have_prog ? s->prog.pose : p->pose;
	s->prog = *p;
	s->prog_t = lc_monotonic_s();
	s->prog.pose = pose;
	s->prog.phase = NULL;
	snprintf(s->phase, sizeof s->phase, "%s", p->phase);
	s->have_prog = 1;
	pthread_mutex_unlock(&s->mu);
	svc_wake(s);
}

/* The plane must be moved by hand: block until `continue` or `abort`. */
static int hook_confirm_plane(void *ctx, int plane, int n_planes)
{
	svc *s = ctx;
	pthread_mutex_lock(&s->mu);
	s->state = ST_PAUSED;
	s->paused_plane = plane;
	s->continue_req = 0;
	pthread_mutex_unlock(&s->mu);
	svc_wake(s);
	/* counted from 1 like the run's own prompt; paused_plane (JSON) is the dataset's index */
	LC_LOG(LC_LOG_INFO, "paused: put the working plane in pose %d of %d, then 'lasercalctl continue'", plane + 1,
	       n_planes);
	pthread_mutex_lock(&s->mu);
	while (!s->abort_req && !s->continue_req)
		pthread_cond_wait(&s->cv, &s->mu);
	int ok = !s->abort_req;
	s->continue_req = 0;
	s->paused_plane = -1;
	if (ok)
		s->state = ST_RUNNING;
	pthread_mutex_unlock(&s->mu);
	svc_wake(s);
	return ok ? 0 : -1;
}

static void *worker_main(void *arg)
{
	svc *s = arg;
	lc_run_options opt;
	lc_run_options_default(&opt);
	opt.dataset_root = s->datasets_dir;
	opt.result_path = s->run_result;
	/* abort: the run's stop watcher stops the robot at once (svc_request_abort) */
	lc_run_hooks hooks = { .ctx = s, .confirm_plane = hook_confirm_plane, .progress = hook_progress,
			       .stop = &s->stop };
	lc_diag diag = { "" };
	int rc = s->run_verify ? lc_verify_run(s->cfg, s->verify_result, s->verify_dir, &hooks, s->vout, &diag)
			       : lc_run_calibration(s->cfg, &opt, &hooks, s->out, &diag);
	pthread_mutex_lock(&s->mu);
	s->run_rc = rc;
	s->run_diag = diag;
	s->worker_done = 1;
	pthread_mutex_unlock(&s->mu);
	svc_wake(s);
	return NULL;
}

/* Start the worker (a calibration, or a verify with s->run_verify); on
 * failure the client got its ER reply. */
int svc_start_worker(svc *s, client *c)
{
	pthread_mutex_lock(&s->mu);
	s->state = ST_RUNNING;
	s->abort_req = s->continue_req = 0;
	lc_stop_reset(&s->stop);
	s->have_prog = 0;
	s->paused_plane = -1;
	s->worker_done = 0;
	pthread_mutex_unlock(&s->mu);
	/* The worker must not take the signals: they are the main loop's. */
	sigset_t all, old;
	sigfillset(&all);
	pthread_sigmask(SIG_BLOCK, &all, &old);
	int rc = pthread_create(&s->worker, NULL, worker_main, s);
	pthread_sigmask(SIG_SETMASK, &old, NULL);
	if (rc != 0) {
		pthread_mutex_lock(&s->mu);
		s->state = ST_IDLE;
		pthread_mutex_unlock(&s->mu);
		svc_reply(c, "ER cannot start the run: %s", strerror(rc));
		return -1;
	}
	s->worker_active = 1;
	return 0;
}

void svc_request_abort(svc *s)
{
	pthread_mutex_lock(&s->mu);
	s->abort_req = 1;
	pthread_cond_broadcast(&s->cv);
	pthread_mutex_unlock(&s->mu);
	lc_stop_request(&s->stop);
}
