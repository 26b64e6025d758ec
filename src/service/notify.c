/* systemd notification, by hand (sd_notify's datagram protocol): READY=1,
 * RELOADING=1, STOPPING=1, WATCHDOG=1 at half of WATCHDOG_USEC, and STATUS=
 * for systemctl status. Nothing is sent without NOTIFY_SOCKET. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "lasercal/clock.h"
#include "lasercal/log.h"
#include "service/service_internal.h"

void svc_notify_init(svc *s)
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

void svc_notify(svc *s, const char *msg)
{
	if (s->notify_fd < 0)
		return;
	if (sendto(s->notify_fd, msg, strlen(msg), MSG_NOSIGNAL, (struct sockaddr *)&s->notify_addr,
		   s->notify_len) < 0)
		LC_LOG(LC_LOG_DEBUG, "notify '%s': %s", msg, strerror(errno));
}

/* STATUS= for systemctl status: sent only when it changes. */
void svc_notify_status(svc *s)
{
	char st[256];
	pthread_mutex_lock(&s->mu);
	if (s->stopping && s->worker_active)
		snprintf(st, sizeof st, "stopping: aborting the run");
	else if (s->state == ST_PAUSED)
		snprintf(st, sizeof st, "paused after pose %zu of %zu: put the working plane in pose %d of %d, then "
			 "'lasercalctl continue'", s->prog.pose, s->prog.poses, s->paused_plane + 1, s->prog.planes);
	else if (s->state == ST_RUNNING && s->have_prog && !strcmp(s->phase, "solving"))
		snprintf(st, sizeof st, "calibrating: solving (%zu poses)", s->prog.poses);
	else if (s->state == ST_RUNNING && s->have_prog)
		snprintf(st, sizeof st, "%s: pose %zu of %zu, plane %d of %d", s->run_verify ? "verifying" : "calibrating",
			 s->prog.pose, s->prog.poses, s->prog.plane + 1, s->prog.planes);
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
		svc_notify(s, msg);
	}
}
