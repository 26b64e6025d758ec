/* lasercald -n: the calibration service for systemd (Type=notify).
 *
 * The main thread serves the control socket with poll(); a calibration runs
 * in one worker thread (worker.c). Signals are turned into bytes on the wake
 * pipe, so nothing but write() runs in a handler. The control protocol and
 * the state directory are described in doc/service.md; the parts are listed
 * in service_internal.h. */
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "lasercal/clock.h"
#include "lasercal/log.h"
#include "service/service_internal.h"

const char *const svc_state_names[] = { "idle", "running", "paused", "error" };

/* For the signal handler only: the flags are the truth, the byte wakes poll(). */
static int sig_pipe_wr = -1;
static volatile sig_atomic_t got_term, got_hup;

static void on_signal(int sig)
{
	int saved = errno;
	char c = 's';
	if (sig == SIGHUP)
		got_hup = 1;
	else
		got_term = 1;
	if (sig_pipe_wr >= 0 && write(sig_pipe_wr, &c, 1) < 0) {
		/* pipe full: a byte is already pending, that is enough */
	}
	errno = saved;
}

void svc_wake(svc *s)
{
	char c = 'w';
	if (write(s->wake_wr, &c, 1) < 0) {
		/* full pipe: the main thread is going to wake anyway */
	}
}

static int load_config(svc *s, lc_config **out)
{
	lc_config *cfg = calloc(1, sizeof *cfg);
	lc_diag diag = { "" };
	if (!cfg)
		return LC_ENOMEM;
	int rc = lc_config_load_default(s->cfg_path, cfg, &diag);
	if (rc == 0) {
		if ((rc = lc_config_check_drivers(cfg, NULL, &diag)) < 0)
			lc_config_free(cfg);
	}
	if (rc < 0) {
		LC_LOG(LC_LOG_ERR, "%s", diag.msg);
		free(cfg);
		return rc;
	}
	*out = cfg;
	return 0;
}

void svc_reload_config(svc *s)
{
	s->reload_pending = 0;
	svc_notify(s, "RELOADING=1");
	lc_config *cfg;
	if (load_config(s, &cfg) == 0) {
		lc_config_free(s->cfg);
		free(s->cfg);
		s->cfg = cfg;
		LC_LOG(LC_LOG_INFO, "configuration reloaded from %s", cfg->path);
	} else {
		LC_LOG(LC_LOG_ERR, "reload failed: keeping the previous configuration (%s)", s->cfg->path);
	}
	svc_notify(s, "READY=1");
}

static void handle_wake(svc *s)
{
	char buf[64];
	while (read(s->wake_rd, buf, sizeof buf) > 0) {
	}
	int term = got_term, hup = got_hup;
	got_term = got_hup = 0;
	if (term && !s->stopping) {
		s->stopping = 1;
		svc_notify(s, "STOPPING=1");
		if (s->worker_active) {
			LC_LOG(LC_LOG_INFO, "signal: stopping; aborting the run first");
			svc_request_abort(s);
		} else {
			LC_LOG(LC_LOG_INFO, "signal: stopping");
		}
	}
	if (hup) {
		if (s->worker_active) {
			s->reload_pending = 1;
			LC_LOG(LC_LOG_INFO, "SIGHUP: a run is active; reloading the configuration when it ends");
		} else if (!s->stopping) {
			svc_reload_config(s);
		}
	}
	pthread_mutex_lock(&s->mu);
	int done = s->worker_done;
	pthread_mutex_unlock(&s->mu);
	if (done && s->worker_active)
		svc_finish_run(s);
}

static void main_loop(svc *s)
{
	struct pollfd pfd[2 + MAX_CLIENTS];
	int who[2 + MAX_CLIENTS];
	while (!(s->stopping && !s->worker_active)) {
		int n = 0;
		pfd[n++] = (struct pollfd){ .fd = s->wake_rd, .events = POLLIN };
		pfd[n++] = (struct pollfd){ .fd = s->listen_fd, .events = POLLIN };
		for (int i = 0; i < MAX_CLIENTS; i++) {
			client *c = s->clients[i];
			if (!c)
				continue;
			short ev = 0;
			if (!c->eof && !c->wait_run_end && !c->pend_len && c->out.len - c->out_sent < OUT_STOP_READING)
				ev |= POLLIN;
			if (c->out.len > c->out_sent)
				ev |= POLLOUT;
			who[n] = i;
			pfd[n++] = (struct pollfd){ .fd = c->fd, .events = ev };
		}
		int timeout = 1000;
		if (s->watchdog_s > 0) {
			double left = s->next_watchdog - lc_monotonic_s();
			int ms = left > 0 ? (int)(left * 1000) + 1 : 0;
			if (ms < timeout)
				timeout = ms;
		}
		if (poll(pfd, (nfds_t)n, timeout) < 0 && errno != EINTR) {
			LC_LOG(LC_LOG_ERR, "poll: %s", strerror(errno));
			break;
		}
		if (pfd[0].revents & POLLIN)
			handle_wake(s);
		for (int k = 2; k < n; k++) {
			client *c = s->clients[who[k]];
			if (!c)
				continue;
			int gone = 0;
			if (pfd[k].revents & (POLLIN | POLLHUP | POLLERR))
				gone = svc_client_read(s, c) < 0;
			/* Hung up while its abort reply is deferred: nobody to answer. */
			if ((pfd[k].revents & POLLHUP) && c->wait_run_end)
				gone = 1;
			if (!gone)
				gone = svc_client_flush(c) < 0;
			/* Done: it has sent EOF or quit, all replies are out, none is pending. */
			if (gone || (c->eof && c->out.len == 0 && !c->wait_run_end) ||
			    (pfd[k].revents & (POLLERR | POLLNVAL)))
				svc_client_close(s, who[k]);
		}
		if (pfd[1].revents & POLLIN)
			svc_accept_client(s);
		svc_close_idle_clients(s, lc_monotonic_s());
		/* Replies queued by svc_finish_run() for clients that were not polled for output. */
		for (int i = 0; i < MAX_CLIENTS; i++)
			if (s->clients[i] && s->clients[i]->out.len && svc_client_flush(s->clients[i]) < 0)
				svc_client_close(s, i);
		svc_notify_status(s);
		if (s->watchdog_s > 0 && lc_monotonic_s() >= s->next_watchdog) {
			svc_notify(s, "WATCHDOG=1");
			s->next_watchdog = lc_monotonic_s() + s->watchdog_s;
		}
	}
}

int lc_service_run(const lc_service_options *opt)
{
	svc *s = calloc(1, sizeof *s);
	if (!s)
		return LC_EXIT_FAILED;
	s->lock_fd = s->listen_fd = s->wake_rd = s->wake_wr = s->notify_fd = -1;
	s->paused_plane = -1;
	s->cfg_path = opt->config_path;
	pthread_mutex_init(&s->mu, NULL);
	pthread_cond_init(&s->cv, NULL);
	int code = LC_EXIT_FAILED, rc;
	lc_diag stop_why = { "" };
	if (lc_stop_init(&s->stop, &stop_why) < 0) {
		LC_LOG(LC_LOG_ERR, "%s", stop_why.msg);
		s->stop.pipe[0] = s->stop.pipe[1] = -1;
	}
	const char *sock = opt->socket_path ? opt->socket_path : LC_SERVICE_SOCKET_DEFAULT;
	const char *dir = opt->state_dir ? opt->state_dir : LC_SERVICE_STATE_DIR_DEFAULT;
	if (strlen(sock) >= sizeof s->sock_path || strlen(dir) >= sizeof s->state_dir) {
		LC_LOG(LC_LOG_ERR, "%s: path too long", strlen(sock) >= sizeof s->sock_path ? sock : dir);
		code = LC_EXIT_USAGE;
		goto out;
	}
	snprintf(s->sock_path, sizeof s->sock_path, "%s", sock);
	snprintf(s->state_dir, sizeof s->state_dir, "%s", dir);

	if (load_config(s, &s->cfg) < 0) {
		code = LC_EXIT_USAGE;
		goto out;
	}
	if (!strcmp(s->cfg->path, LC_CONFIG_BUILTIN_NAME))
		printf("lasercald: using the built-in simulated cell (no -c FILE and no %s)\n", LC_CONFIG_DEFAULT_PATH);
	else
		printf("lasercald: using configuration %s\n", s->cfg->path);
	fflush(stdout);
	if ((rc = svc_setup_state_dir(s)) < 0)
		goto out;
	if ((rc = svc_take_lock(s)) < 0) {
		code = rc == LC_EINVAL ? LC_EXIT_USAGE : LC_EXIT_FAILED;
		goto out;
	}
	int p[2];
	if (pipe2(p, O_CLOEXEC | O_NONBLOCK) < 0) {
		LC_LOG(LC_LOG_ERR, "pipe: %s", strerror(errno));
		goto out;
	}
	s->wake_rd = p[0];
	s->wake_wr = p[1];
	sig_pipe_wr = s->wake_wr;
	struct sigaction sa = { .sa_handler = on_signal };
	sigemptyset(&sa.sa_mask);
	sigaction(SIGTERM, &sa, NULL);
	sigaction(SIGINT, &sa, NULL);
	sigaction(SIGHUP, &sa, NULL);
	signal(SIGPIPE, SIG_IGN);
	if ((rc = svc_setup_socket(s)) < 0) {
		code = rc == LC_EINVAL ? LC_EXIT_USAGE : LC_EXIT_FAILED;
		goto out;
	}
	svc_notify_init(s);
	LC_LOG(LC_LOG_INFO, "service ready: control socket %s, state %s, pid %ld", s->sock_path, s->state_dir,
	       (long)getpid());
	svc_notify(s, "READY=1");
	svc_notify_status(s);
	main_loop(s);
	code = LC_EXIT_OK;
	LC_LOG(LC_LOG_INFO, "service stopped");
out:
	if (s->worker_active) { /* only on a poll failure: the run still must end safely */
		svc_request_abort(s);
		pthread_join(s->worker, NULL);
	}
	sig_pipe_wr = -1;
	for (int i = 0; i < MAX_CLIENTS; i++)
		if (s->clients[i])
			svc_client_close(s, i);
	if (s->listen_fd >= 0)
		close(s->listen_fd);
	if (s->sock_bound)
		unlink(s->sock_path);
	if (s->notify_fd >= 0)
		close(s->notify_fd);
	if (s->wake_rd >= 0)
		close(s->wake_rd);
	if (s->wake_wr >= 0)
		close(s->wake_wr);
	if (s->lock_fd >= 0)
		close(s->lock_fd);
	if (s->cfg) {
		lc_config_free(s->cfg);
		free(s->cfg);
	}
	free(s->out);
	free(s->vout);
	lc_stop_fini(&s->stop);
	pthread_cond_destroy(&s->cv);
	pthread_mutex_destroy(&s->mu);
	free(s);
	return code;
}
