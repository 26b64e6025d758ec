/* The service's parts (lasercald -n), shared between the files of src/service/:
 *   service.c    start-up, signals, the poll() main loop, configuration reload
 *   socket.c     the listening socket and accepting clients
 *   client.c     one connection: reading, line framing, queued replies
 *   protocol.c   the command list and the parser of one command line
 *   commands.c   what each command does and answers
 *   worker.c     the run's thread and its hooks (progress, pause, abort)
 *   outcome.c    the main thread's record of a run that has ended
 *   state_dir.c  the state directory: lock, datasets/, results/, current.yaml
 *   retention.c  which old datasets are removed after a run
 *   notify.c     systemd notification (READY, STATUS, WATCHDOG, ...)
 *   json.c       a growable string and the JSON pieces of the replies
 * The protocol itself is described in doc/service.md.
 *
 * Threads: everything runs on the main thread except worker.c's worker_main
 * and hooks, which touch only the fields marked "under mu". */
#ifndef LASERCAL_SERVICE_INTERNAL_H
#define LASERCAL_SERVICE_INTERNAL_H

#include <pthread.h>
#include <stdarg.h>
#include <stddef.h>
#include <sys/socket.h>
#include <sys/types.h>
#include <sys/un.h>

#include "lasercal/common.h"
#include "lasercal/config.h"
#include "lasercal/run.h"
#include "lasercal/service.h"
#include "lasercal/stop.h"
#include "lasercal/verify.h"

#define MAX_CLIENTS 32
#define OUT_STOP_READING (64 * 1024) /* a client that does not read its replies */
#define OUT_DROP (256 * 1024)

enum { ST_IDLE, ST_RUNNING, ST_PAUSED, ST_ERROR };
extern const char *const svc_state_names[];

/* ---- json.c: a growable string ---- */
typedef struct sbuf {
	char *p;
	size_t len, cap;
	int oom;
} sbuf;

void sb_vprintf(sbuf *b, const char *fmt, va_list ap);
void sb_printf(sbuf *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
void sb_json_str(sbuf *b, const char *s);  /* a JSON string, or null for NULL */
void sb_json_num(sbuf *b, double v);       /* a number, or null when not finite */
void sb_json_vec(sbuf *b, const double *v, int n);
void sb_free(sbuf *b);

/* ---- one connection ---- */
typedef struct client {
	int fd;
	char in[LC_SERVICE_LINE_MAX + 1];
	size_t in_len;
	int discarding;   /* inside an over-long line: drop up to '\n' */
	sbuf out;
	size_t out_sent;
	int eof;          /* the peer is done sending (or quit): close once replies are out */
	int wait_run_end; /* an abort (1) or verify (2) reply deferred until the run has stopped */
	/* Bytes read but not yet handled: while an abort reply is deferred, later
	 * commands wait here so that replies stay in order. */
	char pend[4096];
	size_t pend_len;
	double last_active; /* lc_monotonic_s() of the last byte received or sent */
} client;

/* ---- the service ---- */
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
	lc_stop stop;              /* the run's stop request (abort), async-safe, not under mu */
	int have_prog, paused_plane;
	lc_run_progress prog;
	double prog_t;             /* lc_monotonic_s() when prog was reported */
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

/* ---- service.c ---- */
void svc_wake(svc *s);            /* wake the main loop's poll() (any thread) */
void svc_reload_config(svc *s);   /* SIGHUP, or deferred until the run has ended */

/* ---- socket.c ---- */
int svc_setup_socket(svc *s);     /* 0, LC_EINVAL (another instance, not a socket), LC_EIO */
void svc_accept_client(svc *s);   /* into a free slot, else the longest idle client's */
void svc_close_idle_clients(svc *s, double now); /* silent for service.idle_timeout_s */

/* ---- client.c ---- */
void svc_reply(client *c, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
void svc_reply_sb(client *c, const char *prefix, sbuf *b); /* prefix + b's text ("{}" if empty) */
int svc_client_read(svc *s, client *c);        /* read and answer complete lines; -1: gone */
void svc_client_feed_pending(svc *s, client *c); /* answer what a deferred reply held back */
int svc_client_flush(client *c);               /* send what is queued; -1: gone */
void svc_client_close(svc *s, int slot);

/* ---- commands.c ---- */
void svc_handle_line(svc *s, client *c, char *line, size_t len);
void svc_last_run_json(svc *s, sbuf *b);
void svc_verify_json(svc *s, sbuf *b);
void svc_verify_reply(svc *s, client *c);

/* ---- worker.c ---- */
int svc_start_worker(svc *s, client *c); /* s->run_verify chooses; on failure c has its ER */
void svc_request_abort(svc *s);

/* ---- outcome.c ---- */
void svc_finish_run(svc *s);      /* the worker has ended: record it, answer the waiters */

/* ---- retention.c ---- */
/* After each run: remove the datasets service.keep_runs / keep_mb do not keep
 * (never those behind current.yaml / current.yaml.prev, nor the newest of
 * each kind); each removal logged with the space freed. */
void svc_apply_retention(svc *s);

/* ---- state_dir.c ---- */
int svc_setup_state_dir(svc *s);  /* datasets/, results/, the current result */
int svc_take_lock(svc *s);        /* 0, LC_EINVAL (another instance), LC_EIO */
void svc_set_current(svc *s, const char *result); /* and current.yaml.prev */
void svc_link_dataset(svc *s, const char *result, const char *dataset_dir); /* <stem>.dataset */
/* A file the service reads as a result: a regular file within the result
 * loader's size limit, checked without blocking (lc_infile_open: a FIFO is
 * refused, not waited on), before the main loop or a verify reads it. */
int svc_check_result_file(const char *path, lc_diag *diag);
int svc_pick_result_path(svc *s); /* s->run_result: results/<UTC time>[-k].yaml, unused */

/* ---- notify.c ---- */
void svc_notify_init(svc *s);
void svc_notify(svc *s, const char *msg);
void svc_notify_status(svc *s);   /* STATUS=..., sent when it changes */

#endif
