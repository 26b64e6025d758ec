/* The control socket: a Unix stream socket, mode 0660, group lasercal;
 * bound once (a live instance on the same path is never replaced), clients
 * accepted into a fixed table. */
#include <errno.h>
#include <grp.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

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

void svc_accept_client(svc *s)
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
