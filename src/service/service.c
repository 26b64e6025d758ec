/* lasercald -n: the calibration service for systemd (Type=notify).
 *
 * The main thread serves the control socket with poll(); a calibration runs
 * in one worker thread (lc_run_calibration blocks) and talks to the main
 * thread only through `mu`, `cv` and the wake pipe. Signals are turned into
 * bytes on the same pipe, so nothing but write() runs in a handler.
 *
 * Control socket protocol (Unix stream socket, mode 0660, group lasercal):
 *   One command per line ('\n'; a trailing '\r' is ignored; blank lines are
 *   ignored), one reply line per command, in order:
 *     OK <json object>      or     ER <reason>
 *   status     OK {"state":"idle|running|paused|error","phase":...,"pose":N|null,
 *              "poses":N|null,"plane":N|null,"paused_plane":N|null,"elapsed_s":...,
 *              "eta_s":...,"last_result":PATH|null,"last_run":{...}|null,...}
 *   calibrate  start a run: OK {"state":"running"}; ER busy ... while one runs
 *   abort      stop the running or paused run (robot stopped, laser off,
 *              dataset kept); the reply comes once the run has ended:
 *              OK {"outcome":"aborted","dataset":PATH,...}; ER not running
 *   continue   the working plane is in place after a plane-change pause:
 *              OK {"plane":N}; ER not paused
 *   result     the current calibration: OK {"path":...,"created":...,"rms_px":...,
 *              camera, camera_in_base, laser_in_hand, working_planes}; ER no result
 *   verify     check the current calibration with a few poses (no solve); the
 *              reply comes once the check has ended: OK {"outcome":"pass|drift",
 *              "drift":BOOL,"verdict":...,"rms_px":...,"max_px":...,"rms_mm":...,
 *              "max_mm":...,"points":N,"poses":N,"recorded":N,"drift_px":...,
 *              "drift_mm":...,"result":PATH,"dataset":PATH,"report":PATH};
 *              ER busy / no calibration / verify aborted|failed: ...
 *   help       OK {"commands":[...]}
 *   quit       OK {"bye":true}, then the service closes the connection
 *   Lines longer than LC_SERVICE_LINE_MAX bytes get "ER line too long" at once
 *   (the rest up to '\n' is dropped); unknown commands, arguments and
 *   non-printable bytes get ER. Nothing a client sends reaches a running
 *   calibration except abort and continue.
 *
 * State dir: lock (flock: one instance), datasets/<UTC time>/ (every run's
 * dataset, kept), results/<UTC time>.yaml (+ report files), results/current.yaml
 * (a symlink to the latest converged result). */
#include "lasercal/service.h"

#include <errno.h>
#include <fcntl.h>
#include <getopt.h>
#include <grp.h>
#include <limits.h>
#include <math.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/file.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

#include "lasercal/cli.h"
#include "lasercal/clock.h"
#include "lasercal/common.h"
#include "lasercal/config.h"
#include "lasercal/fs.h"
#include "lasercal/log.h"
#include "lasercal/model.h"
#include "lasercal/result.h"
#include "lasercal/run.h"
#include "lasercal/verify.h"

#define MAX_CLIENTS 32
#define OUT_STOP_READING (64 * 1024) /* a client that does not read its replies */
#define OUT_DROP (256 * 1024)

enum { ST_IDLE, ST_RUNNING, ST_PAUSED, ST_ERROR };
static const char *const state_names[] = { "idle", "running", "paused", "error" };

/* ---- a growable string ---- */
typedef struct sbuf {
	char *p;
	size_t len, cap;
	int oom;
} sbuf;

static void sb_vprintf(sbuf *b, const char *fmt, va_list ap)
{
	if (b->oom)
		return;
	for (;;) {
		va_list aq;
		va_copy(aq, ap);
		size_t room = b->cap - b->len;
		int n = vsnprintf(b->p ? b->p + b->len : NULL, room, fmt, aq);
		va_end(aq);
		if (n < 0) {
			b->oom = 1;
			return;
		}
		if ((size_t)n < room) {
			b->len += (size_t)n;
			return;
		}
		size_t cap = b->cap ? b->cap : 256;
		while (cap < b->len + (size_t)n + 1)
			cap *= 2;
		char *p = realloc(b->p, cap);
		if (!p) {
			b->oom = 1;
			return;
		}
		b->p = p;
		b->cap = cap;
	}
}

__attribute__((format(printf, 2, 3))) static void sb_printf(sbuf *b, const char *fmt, ...)
{
	va_list ap;
	va_start(ap, fmt);
	sb_vprintf(b, fmt, ap);
	va_end(ap);
}

static void sb_json_str(sbuf *b, const char *s)
{
	if (!s) {
		sb_printf(b, "null");
		return;
	}
	sb_printf(b, "\"");
	for (const unsigned char *c = (const unsigned char *)s; *c; c++) {
		if (*c == '"' || *c == '\\')
			sb_printf(b, "\\%c", *c);
		else if (*c < 0x20)
			sb_printf(b, "\\u%04x", *c);
		else
			sb_printf(b, "%c", *c);
	}
	sb_printf(b, "\"");
}

static void sb_json_num(sbuf *b, double v)
{
	if (isfinite(v))
		sb_printf(b, "%.6g", v);
	else
		sb_printf(b, "null");
}

static void sb_free(sbuf *b)
{
	free(b->p);
	memset(b, 0, sizeof *b);
}

/* ---- the service ---- */
typedef struct client {
	int fd;
	char in[LC_SERVICE_LINE_MAX + 1];
	size_t in_len;
	int discarding;   /* inside an over-long line: drop up to '\n' */
	sbuf out;
	size_t out_sent;
	int eof;          /* the peer is done sending (or quit): close once replies are out */
	int wait_run_end; /* an abort reply deferred until the run has stopped */
	/* Bytes read but not yet handled: while an abort reply is deferred, later
	 * commands wait here so that replies stay in order. */
	char pend[4096];
	size_t pend_len;
} client;

typedef struct svc {
	const char *cfg_path;
	char sock_path[sizeof(((struct sockaddr_un *)0)->sun_path)];
	char state_dir[900], datasets_dir[1000], results_dir[1000];
	lc_config *cfg;
	int lock_fd, listen_fd, wake_rd, wake_wr, notify_fd;
	struct sockaddr_un notify_addr;
	socklen_t notify_len;
	double watchdog_s, next_watchdog;
	client *clients[MAX_CLIENTS];
	int stopping, reload_pending, sock_bound;
	char status_sent[256];

	/* shared with the worker, under mu */
	pthread_mutex_t mu;
	pthread_cond_t cv;
	int state;
	int worker_active, worker_done;
	pthread_t worker;
	int abort_req, continue_req;
	int have_prog, paused_plane;
	lc_run_progress prog;
	char phase[16];
	lc_run_outcome *out;
	int run_rc;
	lc_diag run_diag;
	char run_result[1100];
	int run_verify;            /* the worker runs a verify, not a calibration */
	lc_verify_outcome *vout;
	char verify_result[1100];  /* the calibration the verify checks */
	char verify_dir[1000];     /* state/verify: the verify runs' datasets */

	/* the main thread's record of the last run */
	char last_result[1100];
	int have_last_run;
	char last_outcome[16], last_msg[512], last_dataset[1100];
	double last_rms, last_seconds;
	size_t last_recorded;
	char last_kind[16];        /* "calibrate" or "verify" */
	int have_last_verify;
	char last_verify_outcome[16], last_verify_time[32], last_verify_report[1200];
	lc_verify_outcome last_verify; /* verdict, figures, dataset (the run part only in part) */
} svc;

static int start_worker(svc *s, client *c);
static void verify_json(svc *s, sbuf *b);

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

static void wake(svc *s)
{
	char c = 'w';
	if (write(s->wake_wr, &c, 1) < 0) {
		/* full pipe: the main thread is going to wake anyway */
	}
}

/* ---- systemd notification, by hand (sd_notify's datagram protocol) ---- */
static void notify_init(svc *s)
{
	s->notify_fd = -1;
	const char *e = getenv("NOTIFY_SOCKET");
	if (!e || !*e)
		return;
	size_t n = strlen(e);
	if ((e[0] != '/' && e[0] != '@') || n >= sizeof s->notify_addr.sun_path) {
		LC_LOG(LC_LOG_WARN, "NOTIFY_SOCKET '%s' is not a Unix socket path; not notifying systemd", e);
		return;
	}
	memset(&s->notify_addr, 0, sizeof s->notify_addr);
	s->notify_addr.sun_family = AF_UNIX;
	memcpy(s->notify_addr.sun_path, e, n);
	if (e[0] == '@') { /* abstract namespace: leading NUL, no terminator counted */
		s->notify_addr.sun_path[0] = 0;
		s->notify_len = (socklen_t)(offsetof(struct sockaddr_un, sun_path) + n);
	} else {
		s->notify_len = (socklen_t)(offsetof(struct sockaddr_un, sun_path) + n + 1);
	}
	s->notify_fd = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
	if (s->notify_fd < 0)
		LC_LOG(LC_LOG_WARN, "notify socket: %s", strerror(errno));

	const char *wd = getenv("WATCHDOG_USEC"), *wp = getenv("WATCHDOG_PID");
	if (wd && (!wp || atol(wp) == (long)getpid())) {
		double usec = strtod(wd, NULL);
		if (usec > 0) {
			s->watchdog_s = usec * 1e-6 / 2; /* systemd's advice: ping at half the timeout */
			s->next_watchdog = lc_monotonic_s();
		}
	}
}

static void notify(svc *s, const char *msg)
{
	if (s->notify_fd < 0)
		return;
	if (sendto(s->notify_fd, msg, strlen(msg), MSG_NOSIGNAL, (struct sockaddr *)&s->notify_addr,
		   s->notify_len) < 0)
		LC_LOG(LC_LOG_DEBUG, "notify '%s': %s", msg, strerror(errno));
}

/* STATUS= for systemctl status: sent only when it changes. */
static void notify_status(svc *s)
{
	char st[256];
	pthread_mutex_lock(&s->mu);
	if (s->stopping && s->worker_active)
		snprintf(st, sizeof st, "stopping: aborting the run");
	else if (s->state == ST_PAUSED)
		snprintf(st, sizeof st, "paused at the change to plane pose %d: waiting for 'lasercalctl continue'",
			 s->paused_plane);
	else if (s->state == ST_RUNNING && s->have_prog && !strcmp(s->phase, "solving"))
		snprintf(st, sizeof st, "calibrating: solving (%zu poses)", s->prog.poses);
	else if (s->state == ST_RUNNING && s->have_prog)
		snprintf(st, sizeof st, "%s: pose %zu of %zu, plane %d", s->run_verify ? "verifying" : "calibrating",
			 s->prog.pose, s->prog.poses, s->prog.plane);
	else if (s->state == ST_RUNNING)
		snprintf(st, sizeof st, "%s: starting", s->run_verify ? "verifying" : "calibrating");
	else if (s->state == ST_ERROR)
		snprintf(st, sizeof st, "error: %.200s", s->last_msg);
	else
		snprintf(st, sizeof st, "idle%s%.200s", s->last_result[0] ? "; current result " : "", s->last_result);
	pthread_mutex_unlock(&s->mu);
	if (strcmp(st, s->status_sent)) {
		snprintf(s->status_sent, sizeof s->status_sent, "%s", st);
		char msg[300];
		snprintf(msg, sizeof msg, "STATUS=%s", st);
		notify(s, msg);
	}
}

/* ---- the worker and its hooks ---- */
static int hook_should_abort(void *ctx)
{
	svc *s = ctx;
	pthread_mutex_lock(&s->mu);
	int a = s->abort_req;
	pthread_mutex_unlock(&s->mu);
	return a;
}

static void hook_progress(void *ctx, const lc_run_progress *p)
{
	svc *s = ctx;
	pthread_mutex_lock(&s->mu);
	/* The run reports pose 0 when it pauses: keep the count of poses done. */
	size_t pose = !strcmp(p->phase, "paused") && s->have_prog ? s->prog.pose : p->pose;
	s->prog = *p;
	s->prog.pose = pose;
	s->prog.phase = NULL;
	snprintf(s->phase, sizeof s->phase, "%s", p->phase);
	s->have_prog = 1;
	pthread_mutex_unlock(&s->mu);
	wake(s);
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
	wake(s);
	LC_LOG(LC_LOG_INFO, "paused: put the working plane in pose %d (of %d), then 'lasercalctl continue'", plane,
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
	wake(s);
	return ok ? 0 : -1;
}

static void *worker_main(void *arg)
{
	svc *s = arg;
	lc_run_options opt;
	lc_run_options_default(&opt);
	opt.dataset_root = s->datasets_dir;
	opt.result_path = s->run_result;
	lc_run_hooks hooks = { .ctx = s, .confirm_plane = hook_confirm_plane, .progress = hook_progress,
			       .should_abort = hook_should_abort };
	lc_diag diag = { "" };
	int rc = s->run_verify ? lc_verify_run(s->cfg, s->verify_result, s->verify_dir, &hooks, s->vout, &diag)
			       : lc_run_calibration(s->cfg, &opt, &hooks, s->out, &diag);
	pthread_mutex_lock(&s->mu);
	s->run_rc = rc;
	s->run_diag = diag;
	s->worker_done = 1;
	pthread_mutex_unlock(&s->mu);
	wake(s);
	return NULL;
}

/* ---- clients ---- */
static void reply(client *c, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void reply(client *c, const char *fmt, ...)
{
	va_list ap;
	va_start(ap, fmt);
	sb_vprintf(&c->out, fmt, ap);
	va_end(ap);
	sb_printf(&c->out, "\n");
}

static void reply_sb(client *c, const char *prefix, sbuf *b)
{
	reply(c, "%s%s", prefix, b->oom ? "{}" : (b->p ? b->p : "{}"));
}

static void client_close(svc *s, int i)
{
	client *c = s->clients[i];
	close(c->fd);
	sb_free(&c->out);
	free(c);
	s->clients[i] = NULL;
}

/* Send what is queued; 0 while the client lives, -1 once it is gone. */
static int client_flush(client *c)
{
	while (c->out_sent < c->out.len) {
		ssize_t n = send(c->fd, c->out.p + c->out_sent, c->out.len - c->out_sent, MSG_NOSIGNAL | MSG_DONTWAIT);
		if (n < 0) {
			if (errno == EINTR)
				continue;
			if (errno == EAGAIN || errno == EWOULDBLOCK)
				break;
			return -1;
		}
		c->out_sent += (size_t)n;
	}
	if (c->out_sent == c->out.len) {
		c->out.len = 0;
		c->out_sent = 0;
	}
	if (c->out.oom || c->out.len - c->out_sent > OUT_DROP)
		return -1;
	return 0;
}

static void status_json(svc *s, sbuf *b)
{
	pthread_mutex_lock(&s->mu);
	int busy = s->state == ST_RUNNING || s->state == ST_PAUSED;
	sb_printf(b, "{\"state\":\"%s\"", state_names[s->state]);
	sb_printf(b, ",\"phase\":");
	sb_json_str(b, busy && s->have_prog ? s->phase : (busy ? "starting" : NULL));
	if (busy && s->have_prog) {
		sb_printf(b, ",\"pose\":%zu,\"poses\":%zu,\"plane\":%d", s->prog.pose, s->prog.poses, s->prog.plane);
		sb_printf(b, ",\"elapsed_s\":");
		sb_json_num(b, s->prog.elapsed_s);
		sb_printf(b, ",\"eta_s\":");
		sb_json_num(b, s->prog.eta_s);
	} else {
		sb_printf(b, ",\"pose\":null,\"poses\":null,\"plane\":null,\"elapsed_s\":null,\"eta_s\":null");
	}
	if (s->state == ST_PAUSED)
		sb_printf(b, ",\"paused_plane\":%d", s->paused_plane);
	else
		sb_printf(b, ",\"paused_plane\":null");
	sb_printf(b, ",\"stopping\":%s", s->stopping ? "true" : "false");
	sb_printf(b, ",\"run\":");
	sb_json_str(b, busy ? (s->run_verify ? "verify" : "calibrate") : NULL);
	pthread_mutex_unlock(&s->mu);
	sb_printf(b, ",\"last_result\":");
	sb_json_str(b, s->last_result[0] ? s->last_result : NULL);
	sb_printf(b, ",\"last_run\":");
	if (s->have_last_run) {
		sb_printf(b, "{\"outcome\":\"%s\",\"message\":", s->last_outcome);
		sb_json_str(b, s->last_msg);
		sb_printf(b, ",\"dataset\":");
		sb_json_str(b, s->last_dataset[0] ? s->last_dataset : NULL);
		sb_printf(b, ",\"samples\":%zu,\"rms_px\":", s->last_recorded);
		sb_json_num(b, s->last_rms);
		sb_printf(b, ",\"seconds\":");
		sb_json_num(b, s->last_seconds);
		sb_printf(b, ",\"kind\":\"%s\"}", s->last_kind);
	} else {
		sb_printf(b, "null");
	}
	sb_printf(b, ",\"last_verify\":");
	if (s->have_last_verify)
		verify_json(s, b);
	else
		sb_printf(b, "null");
	sb_printf(b, ",\"config\":");
	sb_json_str(b, s->cfg->path);
	sb_printf(b, ",\"state_dir\":");
	sb_json_str(b, s->state_dir);
	sb_printf(b, ",\"version\":\"%s\"}", LC_VERSION);
}

static void last_run_json(svc *s, sbuf *b)
{
	sb_printf(b, "{\"outcome\":\"%s\",\"message\":", s->last_outcome);
	sb_json_str(b, s->last_msg);
	sb_printf(b, ",\"dataset\":");
	sb_json_str(b, s->last_dataset[0] ? s->last_dataset : NULL);
	sb_printf(b, ",\"samples\":%zu,\"kind\":\"%s\"}", s->last_recorded, s->last_kind);
}

static void json_vec(sbuf *b, const double *v, int n)
{
	sb_printf(b, "[");
	for (int i = 0; i < n; i++) {
		if (i)
			sb_printf(b, ",");
		sb_json_num(b, v[i]);
	}
	sb_printf(b, "]");
}

/* The current result, read back from its file (the file is the truth). */
static void cmd_result(svc *s, client *c)
{
	if (!s->last_result[0]) {
		reply(c, "ER no result yet (run 'lasercalctl calibrate')");
		return;
	}
	lc_solution *sol = calloc(1, sizeof *sol);
	lc_diag diag = { "" };
	if (!sol) {
		reply(c, "ER out of memory");
		return;
	}
	if (lc_result_read(s->last_result, sol, &diag) < 0) {
		reply(c, "ER %s", diag.msg);
		free(sol);
		return;
	}
	const lc_cell *k = &sol->refined;
	const lc_camera *cam = &k->camera;
	sbuf b = { 0 };
	struct stat st;
	char created[32] = "";
	if (stat(s->last_result, &st) == 0) {
		struct tm tm;
		gmtime_r(&st.st_mtime, &tm);
		strftime(created, sizeof created, "%Y-%m-%dT%H:%M:%SZ", &tm);
	}
	sb_printf(&b, "{\"path\":");
	sb_json_str(&b, s->last_result);
	sb_printf(&b, ",\"written\":");
	sb_json_str(&b, created[0] ? created : NULL);
	sb_printf(&b, ",\"converged\":%s,\"rms_px\":", sol->converged ? "true" : "false");
	sb_json_num(&b, sol->rms_px);
	sb_printf(&b, ",\"samples\":%d,\"points\":%d", (int)sol->samples, (int)sol->points);
	sb_printf(&b, ",\"camera\":{\"image_size\":[%d,%d],\"fu\":", cam->width, cam->height);
	sb_json_num(&b, cam->fu);
	sb_printf(&b, ",\"fv\":");
	sb_json_num(&b, cam->fv);
	sb_printf(&b, ",\"skew\":");
	sb_json_num(&b, cam->skew);
	sb_printf(&b, ",\"u0\":");
	sb_json_num(&b, cam->u0);
	sb_printf(&b, ",\"v0\":");
	sb_json_num(&b, cam->v0);
	sb_printf(&b, ",\"k1\":");
	sb_json_num(&b, cam->k1);
	sb_printf(&b, ",\"k2\":");
	sb_json_num(&b, cam->k2);
	sb_printf(&b, ",\"p1\":");
	sb_json_num(&b, cam->p1);
	sb_printf(&b, ",\"p2\":");
	sb_json_num(&b, cam->p2);
	double zyx[3];
	lc_rot_to_zyx_deg(k->camera_in_base.R, zyx);
	sb_printf(&b, "},\"camera_in_base\":{\"zyx_deg\":");
	json_vec(&b, zyx, 3);
	sb_printf(&b, ",\"t\":");
	json_vec(&b, k->camera_in_base.t, 3);
	sb_printf(&b, "},\"laser_in_hand\":{\"a\":");
	json_vec(&b, k->laser_a, 3);
	sb_printf(&b, "},\"working_planes\":[");
	for (int p = 0; p < k->n_planes; p++) {
		sb_printf(&b, "%s{\"a\":", p ? "," : "");
		json_vec(&b, k->plane_a[p], 3);
		sb_printf(&b, "}");
	}
	sb_printf(&b, "]}");
	reply_sb(c, "OK ", &b);
	sb_free(&b);
	free(sol);
}

/* results/<UTC time>.yaml, unused so far (several runs in one second). */
static int pick_result_path(svc *s)
{
	char stamp[32];
	lc_utc_stamp(stamp, sizeof stamp);
	for (int k = 0; k < 100; k++) {
		if (k == 0)
			snprintf(s->run_result, sizeof s->run_result, "%s/%s.yaml", s->results_dir, stamp);
		else
			snprintf(s->run_result, sizeof s->run_result, "%s/%s-%d.yaml", s->results_dir, stamp, k);
		if (access(s->run_result, F_OK) < 0 && errno == ENOENT)
			return 0;
	}
	return -1;
}

static void cmd_calibrate(svc *s, client *c)
{
	if (s->stopping) {
		reply(c, "ER shutting down");
		return;
	}
	if (s->worker_active) {
		pthread_mutex_lock(&s->mu);
		int paused = s->state == ST_PAUSED;
		pthread_mutex_unlock(&s->mu);
		reply(c, "ER busy: a calibration is %s (lasercalctl status)", paused ? "paused" : "running");
		return;
	}
	if (pick_result_path(s) < 0) {
		reply(c, "ER %s: too many results in one second", s->results_dir);
		return;
	}
	if (!s->out && !(s->out = malloc(sizeof *s->out))) {
		reply(c, "ER out of memory");
		return;
	}
	s->run_verify = 0;
	if (start_worker(s, c) < 0)
		return;
	LC_LOG(LC_LOG_INFO, "calibration started (configuration %s)", s->cfg->path);
	sbuf b = { 0 };
	sb_printf(&b, "{\"state\":\"running\",\"result\":");
	sb_json_str(&b, s->run_result);
	sb_printf(&b, "}");
	reply_sb(c, "OK ", &b);
	sb_free(&b);
}

/* Start the worker (a calibration, or a verify with s->run_verify); on
 * failure the client got its ER reply. */
static int start_worker(svc *s, client *c)
{
	pthread_mutex_lock(&s->mu);
	s->state = ST_RUNNING;
	s->abort_req = s->continue_req = 0;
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
		reply(c, "ER cannot start the run: %s", strerror(rc));
		return -1;
	}
	s->worker_active = 1;
	return 0;
}

/* The verify of the current result; the reply waits for its end (finish_run). */
static void cmd_verify(svc *s, client *c)
{
	if (s->stopping) {
		reply(c, "ER shutting down");
		return;
	}
	if (s->worker_active) {
		reply(c, "ER busy: a %s is running (lasercalctl status)", s->run_verify ? "verify" : "calibration");
		return;
	}
	if (!s->last_result[0]) {
		reply(c, "ER no calibration to verify (run 'lasercalctl calibrate')");
		return;
	}
	if (!s->vout && !(s->vout = malloc(sizeof *s->vout))) {
		reply(c, "ER out of memory");
		return;
	}
	snprintf(s->verify_result, sizeof s->verify_result, "%s", s->last_result);
	snprintf(s->verify_dir, sizeof s->verify_dir, "%.900s/verify", s->state_dir);
	s->run_verify = 1;
	if (start_worker(s, c) < 0)
		return;
	LC_LOG(LC_LOG_INFO, "verify started: %d poses against %s", s->cfg->verify.poses, s->verify_result);
	c->wait_run_end = 2; /* answered by finish_run() */
}

static void verify_json(svc *s, sbuf *b)
{
	const lc_verify_outcome *v = &s->last_verify;
	const lc_verify_stats *st = &v->stats;
	sb_printf(b, "{\"outcome\":\"%s\",\"time\":", s->last_verify_outcome);
	sb_json_str(b, s->last_verify_time);
	sb_printf(b, ",\"drift\":%s,\"verdict\":", !strcmp(s->last_verify_outcome, "drift") ? "true" : "false");
	sb_json_str(b, v->verdict);
	sb_printf(b, ",\"rms_px\":");
	sb_json_num(b, st->points ? st->rms_px : NAN);
	sb_printf(b, ",\"max_px\":");
	sb_json_num(b, st->points ? st->max_px : NAN);
	sb_printf(b, ",\"rms_mm\":");
	sb_json_num(b, st->points ? st->rms_mm : NAN);
	sb_printf(b, ",\"max_mm\":");
	sb_json_num(b, st->points ? st->max_mm : NAN);
	sb_printf(b, ",\"points\":%zu,\"poses\":%zu,\"recorded\":%zu,\"drift_px\":", st->points,
		  v->run.poses_planned, v->run.poses_recorded);
	sb_json_num(b, v->limits.drift_px);
	sb_printf(b, ",\"drift_mm\":");
	sb_json_num(b, v->limits.drift_mm);
	sb_printf(b, ",\"result\":");
	sb_json_str(b, v->result_path);
	sb_printf(b, ",\"dataset\":");
	sb_json_str(b, v->run.dataset_dir[0] ? v->run.dataset_dir : NULL);
	sb_printf(b, ",\"report\":");
	sb_json_str(b, s->last_verify_report[0] ? s->last_verify_report : NULL);
	sb_printf(b, "}");
}

/* The worker's verify has ended: keep its figures for status; the state. */
static int record_verify(svc *s, int rc)
{
	lc_verify_outcome *v = s->vout;
	s->have_last_verify = 1;
	s->last_verify = *v;
	s->last_verify.run.sol = (lc_solution){ 0 }; /* not used */
	lc_utc_stamp(s->last_verify_time, sizeof s->last_verify_time);
	snprintf(s->last_verify_report, sizeof s->last_verify_report, "%s", v->report_path);
	s->last_rms = v->stats.points ? v->stats.rms_px : NAN;
	const char *outcome = rc == 0 ? (v->drift ? "drift" : "pass") : rc == LC_EABORTED ? "aborted" : "failed";
	snprintf(s->last_verify_outcome, sizeof s->last_verify_outcome, "%s", outcome);
	snprintf(s->last_outcome, sizeof s->last_outcome, "%s", outcome);
	if (rc == 0) {
		snprintf(s->last_msg, sizeof s->last_msg, "%s", v->verdict);
		LC_LOG(rc == 0 && !v->drift ? LC_LOG_INFO : LC_LOG_WARN, "verify of %s: %s (dataset %s)", v->result_path,
		       v->verdict, v->run.dataset_dir);
		return ST_IDLE;
	}
	snprintf(s->last_msg, sizeof s->last_msg, "%s", s->run_diag.msg);
	snprintf(s->last_verify.verdict, sizeof s->last_verify.verdict, "%s: %.240s", outcome, s->run_diag.msg);
	LC_LOG(rc == LC_EABORTED ? LC_LOG_INFO : LC_LOG_ERR, "verify %s: %s", outcome, s->run_diag.msg);
	return rc == LC_EABORTED ? ST_IDLE : ST_ERROR;
}

static void verify_reply(svc *s, client *c)
{
	if (strcmp(s->last_verify_outcome, "pass") && strcmp(s->last_verify_outcome, "drift")) {
		reply(c, "ER verify %s: %s", s->last_verify_outcome, s->last_msg);
		return;
	}
	sbuf b = { 0 };
	verify_json(s, &b);
	reply_sb(c, "OK ", &b);
	sb_free(&b);
}

static void request_abort(svc *s)
{
	pthread_mutex_lock(&s->mu);
	s->abort_req = 1;
	pthread_cond_broadcast(&s->cv);
	pthread_mutex_unlock(&s->mu);
}

const char *const lc_service_commands[] = { "status", "calibrate", "abort", "continue", "result",
					    "verify", "help", "quit", NULL };

int lc_service_parse_command(char *line, const char **cmd, char **arg, char *err, size_t errlen)
{
	size_t n = strlen(line);
	*cmd = *arg = NULL;
	if (n && line[n - 1] == '\r')
		line[--n] = 0;
	for (size_t i = 0; i < n; i++)
		if ((unsigned char)line[i] < 0x20 && line[i] != '\t')
			return snprintf(err, errlen, "malformed command (control characters)"), LC_EDATA;
		else if ((unsigned char)line[i] >= 0x7f)
			return snprintf(err, errlen, "malformed command (not ASCII)"), LC_EDATA;
	char *save = NULL, *word = strtok_r(line, " \t", &save);
	if (!word)
		return 0; /* blank line */
	int k = 0;
	while (lc_service_commands[k] && strcmp(lc_service_commands[k], word))
		k++;
	if (!lc_service_commands[k])
		return snprintf(err, errlen, "unknown command '%.40s' (try 'help')", word), LC_EDATA;
	*cmd = lc_service_commands[k];
	*arg = strtok_r(NULL, " \t", &save);
	return 1;
}

static void handle_line(svc *s, client *c, char *line)
{
	const char *cmd;
	char *extra, why[96];
	int rc = lc_service_parse_command(line, &cmd, &extra, why, sizeof why);
	if (rc < 0) {
		reply(c, "ER %s", why);
		return;
	}
	if (rc == 0)
		return; /* blank line */
	if (extra) {
		reply(c, "ER '%s' takes no argument", cmd);
		return;
	}
	if (!strcmp(cmd, "status")) {
		sbuf b = { 0 };
		status_json(s, &b);
		reply_sb(c, "OK ", &b);
		sb_free(&b);
	} else if (!strcmp(cmd, "calibrate")) {
		cmd_calibrate(s, c);
	} else if (!strcmp(cmd, "abort")) {
		if (!s->worker_active) {
			reply(c, "ER not running");
			return;
		}
		LC_LOG(LC_LOG_INFO, "abort requested on the control socket");
		request_abort(s);
		c->wait_run_end = 1; /* answered by finish_run() */
	} else if (!strcmp(cmd, "continue")) {
		pthread_mutex_lock(&s->mu);
		int paused = s->state == ST_PAUSED && !s->abort_req, plane = s->paused_plane;
		if (paused) {
			s->continue_req = 1;
			pthread_cond_broadcast(&s->cv);
		}
		pthread_mutex_unlock(&s->mu);
		if (paused) {
			LC_LOG(LC_LOG_INFO, "continue: the working plane is in pose %d", plane);
			reply(c, "OK {\"plane\":%d}", plane);
		} else {
			reply(c, "ER not paused");
		}
	} else if (!strcmp(cmd, "result")) {
		cmd_result(s, c);
	} else if (!strcmp(cmd, "verify")) {
		cmd_verify(s, c);
	} else if (!strcmp(cmd, "help")) {
		reply(c, "OK {\"commands\":[\"status\",\"calibrate\",\"abort\",\"continue\",\"result\",\"verify\","
			 "\"help\",\"quit\"]}");
	} else { /* quit */
		reply(c, "OK {\"bye\":true}");
		c->eof = 1;
	}
}

/* Answer every complete line of buf; stops early after quit or a deferred
 * abort and returns how many bytes it used. */
static size_t client_feed(svc *s, client *c, const char *buf, size_t n)
{
	size_t i;
	for (i = 0; i < n && !c->eof && !c->wait_run_end; i++) {
		char ch = buf[i];
		if (ch == '\n') {
			if (!c->discarding) {
				c->in[c->in_len] = 0;
				handle_line(s, c, c->in);
			}
			c->discarding = 0;
			c->in_len = 0;
		} else if (c->discarding) {
			continue;
		} else if (c->in_len == LC_SERVICE_LINE_MAX) {
			reply(c, "ER line too long (max %d bytes)", LC_SERVICE_LINE_MAX);
			c->discarding = 1;
			c->in_len = 0;
		} else {
			c->in[c->in_len++] = ch;
		}
	}
	return i;
}

/* Handle what was kept back by a deferred abort. */
static void client_feed_pending(svc *s, client *c)
{
	size_t used = client_feed(s, c, c->pend, c->pend_len);
	memmove(c->pend, c->pend + used, c->pend_len - used);
	c->pend_len -= used;
	if (c->eof)
		c->pend_len = 0; /* after quit nothing more is read */
}

/* Read what the client sent and answer every complete line. -1: gone. */
static int client_read(svc *s, client *c)
{
	if (c->wait_run_end || c->pend_len)
		return 0;
	ssize_t n = recv(c->fd, c->pend, sizeof c->pend, MSG_DONTWAIT);
	if (n < 0)
		return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR ? 0 : -1;
	if (n == 0) {
		c->eof = 1;
		return 0;
	}
	c->pend_len = (size_t)n;
	client_feed_pending(s, c);
	return 0;
}

static void accept_client(svc *s)
{
	int fd = accept4(s->listen_fd, NULL, NULL, SOCK_CLOEXEC | SOCK_NONBLOCK);
	if (fd < 0)
		return;
	int slot = -1;
	for (int i = 0; i < MAX_CLIENTS && slot < 0; i++)
		if (!s->clients[i])
			slot = i;
	client *c = slot >= 0 ? calloc(1, sizeof *c) : NULL;
	if (!c) {
		static const char busy[] = "ER too many clients\n";
		if (send(fd, busy, sizeof busy - 1, MSG_NOSIGNAL | MSG_DONTWAIT) < 0) {
			/* it is being turned away anyway */
		}
		close(fd);
		return;
	}
	c->fd = fd;
	s->clients[slot] = c;
}

/* ---- config, state dir, socket ---- */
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

static void reload_config(svc *s)
{
	s->reload_pending = 0;
	notify(s, "RELOADING=1");
	lc_config *cfg;
	if (load_config(s, &cfg) == 0) {
		lc_config_free(s->cfg);
		free(s->cfg);
		s->cfg = cfg;
		LC_LOG(LC_LOG_INFO, "configuration reloaded from %s", cfg->path);
	} else {
		LC_LOG(LC_LOG_ERR, "reload failed: keeping the previous configuration (%s)", s->cfg->path);
	}
	notify(s, "READY=1");
}

/* One instance per state dir: flock, released by the kernel when we die. */
static int take_lock(svc *s)
{
	char path[1024];
	snprintf(path, sizeof path, "%s/lock", s->state_dir);
	s->lock_fd = open(path, O_RDWR | O_CREAT | O_CLOEXEC, 0644);
	if (s->lock_fd < 0) {
		LC_LOG(LC_LOG_ERR, "%s: %s", path, strerror(errno));
		return LC_EIO;
	}
	if (flock(s->lock_fd, LOCK_EX | LOCK_NB) < 0) {
		char pid[32] = "";
		ssize_t n = pread(s->lock_fd, pid, sizeof pid - 1, 0);
		pid[n > 0 ? n : 0] = 0;
		pid[strcspn(pid, "\n")] = 0;
		LC_LOG(LC_LOG_ERR, "another lasercald%s%s%s is already running on %s (lock %s held); refusing to start",
		       pid[0] ? " (pid " : "", pid, pid[0] ? ")" : "", s->state_dir, path);
		return LC_EINVAL;
	}
	char pid[32];
	int n = snprintf(pid, sizeof pid, "%ld\n", (long)getpid());
	if (ftruncate(s->lock_fd, 0) < 0 || pwrite(s->lock_fd, pid, (size_t)n, 0) != n)
		LC_LOG(LC_LOG_WARN, "%s: cannot write the pid: %s", path, strerror(errno));
	return 0;
}

static int setup_state_dir(svc *s)
{
	snprintf(s->datasets_dir, sizeof s->datasets_dir, "%s/datasets", s->state_dir);
	snprintf(s->results_dir, sizeof s->results_dir, "%s/results", s->state_dir);
	const char *dirs[] = { s->state_dir, s->datasets_dir, s->results_dir };
	for (int i = 0; i < 3; i++) {
		lc_diag why = { "" };
		int rc = lc_mkdir_p(dirs[i], 0750, &why);
		if (rc < 0) {
			LC_LOG(LC_LOG_ERR, "state directory %s: %s", dirs[i], why.msg);
			return rc;
		}
	}
	/* The current result survives restarts through the symlink. */
	char link[1100], target[512];
	snprintf(link, sizeof link, "%s/current.yaml", s->results_dir);
	ssize_t n = readlink(link, target, sizeof target - 1);
	if (n > 0) {
		target[n] = 0;
		if (target[0] == '/')
			snprintf(s->last_result, sizeof s->last_result, "%s", target);
		else
			snprintf(s->last_result, sizeof s->last_result, "%.580s/%.500s", s->results_dir, target);
		if (access(s->last_result, R_OK) < 0) {
			LC_LOG(LC_LOG_WARN, "%s points to %s, which cannot be read", link, s->last_result);
			s->last_result[0] = 0;
		}
	}
	return 0;
}

/* results/current.yaml -> <name>.yaml, replaced atomically. */
static void set_current(svc *s, const char *result)
{
	const char *base = strrchr(result, '/');
	base = base ? base + 1 : result;
	char link[1100], tmp[1100];
	snprintf(link, sizeof link, "%s/current.yaml", s->results_dir);
	snprintf(tmp, sizeof tmp, "%s/.current.yaml.tmp", s->results_dir);
	unlink(tmp);
	if (symlink(base, tmp) < 0 || rename(tmp, link) < 0) {
		LC_LOG(LC_LOG_ERR, "%s: cannot point it to %s: %s", link, base, strerror(errno));
		unlink(tmp);
	}
	snprintf(s->last_result, sizeof s->last_result, "%s", result);
}

static int setup_socket(svc *s)
{
	struct sockaddr_un a = { .sun_family = AF_UNIX };
	memcpy(a.sun_path, s->sock_path, strlen(s->sock_path) + 1);
	char dir[sizeof s->sock_path];
	snprintf(dir, sizeof dir, "%s", s->sock_path);
	char *slash = strrchr(dir, '/');
	if (slash && slash != dir) {
		*slash = 0;
		lc_diag why = { "" };
		int rc = lc_mkdir_p(dir, 0755, &why);
		if (rc < 0) {
			LC_LOG(LC_LOG_ERR, "socket directory %s: %s", dir, why.msg);
			return rc;
		}
	}
	s->listen_fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
	if (s->listen_fd < 0) {
		LC_LOG(LC_LOG_ERR, "socket: %s", strerror(errno));
		return LC_EIO;
	}
	/* A socket file left there is a dead instance's, unless someone answers
	 * on it: a service on another state dir, which must not lose its socket. */
	struct stat st;
	if (lstat(s->sock_path, &st) == 0) {
		if (!S_ISSOCK(st.st_mode)) {
			LC_LOG(LC_LOG_ERR, "%s exists and is not a socket; not replacing it", s->sock_path);
			return LC_EINVAL;
		}
		int probe = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
		int alive = probe >= 0 && connect(probe, (struct sockaddr *)&a, sizeof a) == 0;
		if (probe >= 0)
			close(probe);
		if (alive) {
			LC_LOG(LC_LOG_ERR, "%s: another lasercald is already running on this socket; refusing to start",
			       s->sock_path);
			return LC_EINVAL;
		}
		unlink(s->sock_path);
	}
	mode_t old = umask(0117); /* born 0660: no window with a wider mode */
	int rc = bind(s->listen_fd, (struct sockaddr *)&a, sizeof a);
	umask(old);
	if (rc < 0) {
		LC_LOG(LC_LOG_ERR, "%s: bind: %s", s->sock_path, strerror(errno));
		return LC_EIO;
	}
	s->sock_bound = 1;
	if (chmod(s->sock_path, 0660) < 0)
		LC_LOG(LC_LOG_WARN, "%s: chmod 0660: %s", s->sock_path, strerror(errno));
	struct group *g = getgrnam(LC_SERVICE_GROUP);
	if (g && chown(s->sock_path, (uid_t)-1, g->gr_gid) < 0)
		LC_LOG(LC_LOG_WARN, "%s: chgrp %s: %s (only the owner can use the socket)", s->sock_path,
		       LC_SERVICE_GROUP, strerror(errno));
	if (listen(s->listen_fd, 16) < 0) {
		LC_LOG(LC_LOG_ERR, "%s: listen: %s", s->sock_path, strerror(errno));
		return LC_EIO;
	}
	return 0;
}

/* The worker has ended: record the outcome, answer the abort requests. */
static void finish_run(svc *s)
{
	pthread_join(s->worker, NULL);
	s->worker_active = 0;
	lc_run_outcome *o = s->run_verify ? &s->vout->run : s->out;
	int rc = s->run_rc;
	s->have_last_run = 1;
	snprintf(s->last_kind, sizeof s->last_kind, "%s", s->run_verify ? "verify" : "calibrate");
	snprintf(s->last_dataset, sizeof s->last_dataset, "%s", o->dataset_dir);
	s->last_recorded = o->poses_recorded;
	s->last_seconds = o->seconds;
	s->last_rms = o->solved ? o->sol.rms_px : NAN;
	int st;
	if (s->run_verify) {
		st = record_verify(s, rc);
	} else if (rc == 0) {
		snprintf(s->last_outcome, sizeof s->last_outcome, "converged");
		snprintf(s->last_msg, sizeof s->last_msg, "result %.490s", o->result_path);
		set_current(s, o->result_path);
		st = ST_IDLE;
		LC_LOG(LC_LOG_INFO, "calibration converged: rms %.3f px, %zu poses; result %s (current), dataset %s",
		       s->last_rms, o->poses_recorded, o->result_path, o->dataset_dir);
	} else if (rc == LC_EABORTED) {
		snprintf(s->last_outcome, sizeof s->last_outcome, "aborted");
		snprintf(s->last_msg, sizeof s->last_msg, "%s", s->run_diag.msg);
		st = ST_IDLE;
		LC_LOG(LC_LOG_INFO, "calibration aborted (%s); the dataset recorded so far is kept in %s",
		       s->run_diag.msg, o->dataset_dir[0] ? o->dataset_dir : "(none)");
	} else {
		snprintf(s->last_outcome, sizeof s->last_outcome, "failed");
		snprintf(s->last_msg, sizeof s->last_msg, "%s", s->run_diag.msg);
		st = ST_ERROR;
		LC_LOG(LC_LOG_ERR, "calibration failed: %s", s->run_diag.msg);
		if (o->dataset_dir[0])
			LC_LOG(LC_LOG_ERR, "the dataset recorded so far is kept in %s (lasercald --solve %s)",
			       o->dataset_dir, o->dataset_dir);
	}
	pthread_mutex_lock(&s->mu);
	s->state = st;
	s->have_prog = 0;
	s->worker_done = 0;
	pthread_mutex_unlock(&s->mu);
	for (int i = 0; i < MAX_CLIENTS; i++) {
		client *c = s->clients[i];
		if (!c || !c->wait_run_end)
			continue;
		int verify_waiter = c->wait_run_end == 2;
		c->wait_run_end = 0;
		sbuf b = { 0 };
		if (verify_waiter) {
			verify_reply(s, c);
		} else {
			last_run_json(s, &b);
			reply_sb(c, "OK ", &b);
		}
		sb_free(&b);
		client_feed_pending(s, c);
	}
	if (s->reload_pending && !s->stopping)
		reload_config(s);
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
		notify(s, "STOPPING=1");
		if (s->worker_active) {
			LC_LOG(LC_LOG_INFO, "signal: stopping; aborting the run first");
			request_abort(s);
		} else {
			LC_LOG(LC_LOG_INFO, "signal: stopping");
		}
	}
	if (hup) {
		if (s->worker_active) {
			s->reload_pending = 1;
			LC_LOG(LC_LOG_INFO, "SIGHUP: a run is active; reloading the configuration when it ends");
		} else if (!s->stopping) {
			reload_config(s);
		}
	}
	pthread_mutex_lock(&s->mu);
	int done = s->worker_done;
	pthread_mutex_unlock(&s->mu);
	if (done && s->worker_active)
		finish_run(s);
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
				gone = client_read(s, c) < 0;
			/* Hung up while its abort reply is deferred: nobody to answer. */
			if ((pfd[k].revents & POLLHUP) && c->wait_run_end)
				gone = 1;
			if (!gone)
				gone = client_flush(c) < 0;
			/* Done: it has sent EOF or quit, all replies are out, none is pending. */
			if (gone || (c->eof && c->out.len == 0 && !c->wait_run_end) ||
			    (pfd[k].revents & (POLLERR | POLLNVAL)))
				client_close(s, who[k]);
		}
		if (pfd[1].revents & POLLIN)
			accept_client(s);
		/* Replies queued by finish_run() for clients that were not polled for output. */
		for (int i = 0; i < MAX_CLIENTS; i++)
			if (s->clients[i] && s->clients[i]->out.len && client_flush(s->clients[i]) < 0)
				client_close(s, i);
		notify_status(s);
		if (s->watchdog_s > 0 && lc_monotonic_s() >= s->next_watchdog) {
			notify(s, "WATCHDOG=1");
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
	if ((rc = setup_state_dir(s)) < 0)
		goto out;
	if ((rc = take_lock(s)) < 0) {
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
	if ((rc = setup_socket(s)) < 0) {
		code = rc == LC_EINVAL ? LC_EXIT_USAGE : LC_EXIT_FAILED;
		goto out;
	}
	notify_init(s);
	LC_LOG(LC_LOG_INFO, "service ready: control socket %s, state %s, pid %ld", s->sock_path, s->state_dir,
	       (long)getpid());
	notify(s, "READY=1");
	notify_status(s);
	main_loop(s);
	code = LC_EXIT_OK;
	LC_LOG(LC_LOG_INFO, "service stopped");
out:
	if (s->worker_active) { /* only on a poll failure: the run still must end safely */
		request_abort(s);
		pthread_join(s->worker, NULL);
	}
	sig_pipe_wr = -1;
	for (int i = 0; i < MAX_CLIENTS; i++)
		if (s->clients[i])
			client_close(s, i);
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
	pthread_cond_destroy(&s->cv);
	pthread_mutex_destroy(&s->mu);
	free(s);
	return code;
}

int lc_cmd_service(int argc, char **argv)
{
	static const struct option longopts[] = {
		{ "config", required_argument, NULL, 'c' },
		{ "socket", required_argument, NULL, 's' },
		{ "state-dir", required_argument, NULL, 'd' },
		{ "verbose", no_argument, NULL, 'v' },
		{ "help", no_argument, NULL, 'h' },
		{ NULL, 0, NULL, 0 },
	};
	lc_service_options opt = { 0 };
	int c;
	optind = 1;
	while ((c = getopt_long(argc, argv, "c:s:d:vh", longopts, NULL)) != -1) {
		switch (c) {
		case 'c': opt.config_path = optarg; break;
		case 's': opt.socket_path = optarg; break;
		case 'd': opt.state_dir = optarg; break;
		case 'v': lc_log_level = LC_LOG_DEBUG; break;
		case 'h':
			puts("usage: lasercald -n [-c FILE] [--socket PATH] [--state-dir DIR] [-v]\n"
			     "  runs in the foreground as a systemd service (Type=notify); control it with lasercalctl\n"
			     "  socket default " LC_SERVICE_SOCKET_DEFAULT ", state dir default " LC_SERVICE_STATE_DIR_DEFAULT);
			return LC_EXIT_OK;
		default: return LC_EXIT_USAGE;
		}
	}
	if (optind != argc) {
		fprintf(stderr, "lasercald -n: unexpected argument '%s'\n", argv[optind]);
		return LC_EXIT_USAGE;
	}
	return lc_service_run(&opt);
}
