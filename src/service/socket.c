/* The control socket: a Unix stream socket, mode 0660, group lasercal;
 * bound once (a live instance on the same path is never replaced), clients
 * accepted into a fixed table of MAX_CLIENTS: a new one takes the slot of
 * the longest idle when it is full, and a silent one is closed after
 * service.idle_timeout_s. */
#include <errno.h>
#include <grp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "lasercal/clock.h"
#include "lasercal/fs.h"
#include "lasercal/log.h"
#include "service/service_internal.h"

int svc_setup_socket(svc *s)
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
	/* Under the unit the socket is born in group lasercal already (the
	 * service's own group), and its system call filter refuses chown: only
	 * change the group when it differs. */
	struct group *g = getgrnam(LC_SERVICE_GROUP);
	if (g && (stat(s->sock_path, &st) < 0 || st.st_gid != g->gr_gid) && chown(s->sock_path, (uid_t)-1, g->gr_gid) < 0)
		LC_LOG(LC_LOG_WARN, "%s: chgrp %s: %s (only the owner can use the socket)", s->sock_path,
		       LC_SERVICE_GROUP, strerror(errno));
	if (listen(s->listen_fd, 16) < 0) {
		LC_LOG(LC_LOG_ERR, "%s: listen: %s", s->sock_path, strerror(errno));
		return LC_EIO;
	}
	return 0;
}

/* A last line to a client that is being closed; it may not be listening. */
static void say_goodbye(int fd, const char *line)
{
	if (send(fd, line, strlen(line), MSG_NOSIGNAL | MSG_DONTWAIT) < 0) {
		/* it is being closed anyway */
	}
}

/* The table is full: free the slot of the client silent for longest, unless
 * every client waits for a deferred reply (those always get it). -1: none. */
static int evict_idlest(svc *s, double now)
{
	int victim = -1;
	for (int i = 0; i < MAX_CLIENTS; i++) {
		client *c = s->clients[i];
		if (c && !c->wait_run_end && (victim < 0 || c->last_active < s->clients[victim]->last_active))
			victim = i;
	}
	if (victim < 0)
		return -1;
	double idle = now - s->clients[victim]->last_active;
	LC_LOG(LC_LOG_INFO, "control socket: %d clients connected; closing the one silent for %.1f s to let a new "
	       "one in", MAX_CLIENTS, idle);
	say_goodbye(s->clients[victim]->fd, "ER closed: too many clients, this one was the longest idle\n");
	svc_client_close(s, victim);
	return victim;
}

/* A new connection always gets in (status and abort must stay reachable
 * whatever other clients do): into a free slot, else into the slot of the
 * longest idle client. */
void svc_accept_client(svc *s)
{
	int fd = accept4(s->listen_fd, NULL, NULL, SOCK_CLOEXEC | SOCK_NONBLOCK);
	if (fd < 0)
		return;
	double now = lc_monotonic_s();
	int slot = -1;
	for (int i = 0; i < MAX_CLIENTS && slot < 0; i++)
		if (!s->clients[i])
			slot = i;
	if (slot < 0)
		slot = evict_idlest(s, now);
	client *c = slot >= 0 ? calloc(1, sizeof *c) : NULL;
	if (!c) {
		LC_LOG(LC_LOG_WARN, "control socket: %d clients wait for the run to end; turning a new one away",
		       MAX_CLIENTS);
		say_goodbye(fd, "ER too many clients\n");
		close(fd);
		return;
	}
	c->fd = fd;
	c->last_active = now;
	s->clients[slot] = c;
}

void svc_close_idle_clients(svc *s, double now)
{
	double limit = s->cfg->service.idle_timeout_s;
	for (int i = 0; i < MAX_CLIENTS; i++) {
		client *c = s->clients[i];
		if (!c || c->wait_run_end || now - c->last_active < limit)
			continue;
		LC_LOG(LC_LOG_INFO, "control socket: a client silent for %.0f s (service.idle_timeout_s) closed", limit);
		char line[64];
		snprintf(line, sizeof line, "ER idle timeout (%.0f s)\n", limit);
		say_goodbye(c->fd, line);
		svc_client_close(s, i);
	}
}
