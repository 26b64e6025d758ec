/* TCP transport: non-blocking connect bounded by the configured timeout,
 * TCP_NODELAY (one short line per round trip), keepalive so a dead peer is
 * noticed even while the link idles between poses. */
#include "lasercal/transport.h"

#include <errno.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

typedef struct tcp_state {
	int fd;
	char peer[300];
} tcp_state;

static int connect_one(const struct addrinfo *ai, int timeout_ms, int *err)
{
	int fd = socket(ai->ai_family, ai->ai_socktype | SOCK_CLOEXEC | SOCK_NONBLOCK, ai->ai_protocol);
	if (fd < 0) {
		*err = errno;
		return -1;
	}
	if (connect(fd, ai->ai_addr, ai->ai_addrlen) < 0) {
		if (errno != EINPROGRESS) {
			*err = errno;
			close(fd);
			return -1;
		}
		struct pollfd p = { .fd = fd, .events = POLLOUT };
		int r;
		do
			r = poll(&p, 1, timeout_ms);
		while (r < 0 && errno == EINTR);
		if (r == 0) {
			*err = ETIMEDOUT;
			close(fd);
			return -1;
		}
		int soerr = 0;
		socklen_t sl = sizeof soerr;
		if (r < 0 || getsockopt(fd, SOL_SOCKET, SO_ERROR, &soerr, &sl) < 0 || soerr) {
			*err = soerr ? soerr : errno;
			close(fd);
			return -1;
		}
	}
	return fd;
}

static int tcp_open(const lc_transport_config *cfg, void **state, lc_diag *diag)
{
	char port[16];
	struct addrinfo hints = { .ai_family = AF_UNSPEC, .ai_socktype = SOCK_STREAM }, *res = NULL;
	snprintf(port, sizeof port, "%d", cfg->port);
	int gai = getaddrinfo(cfg->host, port, &hints, &res);
	if (gai)
		return lc_fail(diag, LC_ELINK, "tcp %s:%d: %s", cfg->host, cfg->port, gai_strerror(gai));
	int timeout_ms = (int)(cfg->connect_timeout_s * 1000.0 + 0.5);
	int fd = -1, err = 0;
	for (struct addrinfo *ai = res; ai && fd < 0; ai = ai->ai_next)
		fd = connect_one(ai, timeout_ms, &err);
	freeaddrinfo(res);
	if (fd < 0)
		return lc_fail(diag, err == ETIMEDOUT ? LC_ETIMEOUT : LC_ELINK, "tcp %s:%d: connect: %s",
			       cfg->host, cfg->port, strerror(err));
	int one = 1;
	setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
	if (cfg->keepalive) {
		/* A pulled cable shows within ~10 s instead of the kernel's 2 h. */
		int idle = 5, intvl = 2, cnt = 3;
		setsockopt(fd, SOL_SOCKET, SO_KEEPALIVE, &one, sizeof one);
		setsockopt(fd, IPPROTO_TCP, TCP_KEEPIDLE, &idle, sizeof idle);
		setsockopt(fd, IPPROTO_TCP, TCP_KEEPINTVL, &intvl, sizeof intvl);
		setsockopt(fd, IPPROTO_TCP, TCP_KEEPCNT, &cnt, sizeof cnt);
	}
	tcp_state *s = calloc(1, sizeof *s);
	if (!s) {
		close(fd);
		return lc_fail(diag, LC_ENOMEM, "tcp: out of memory");
	}
	s->fd = fd;
	snprintf(s->peer, sizeof s->peer, "tcp %s:%d", cfg->host, cfg->port);
	*state = s;
	return 0;
}

static int tcp_read(void *state, void *buf, size_t len, int timeout_ms, lc_diag *diag)
{
	tcp_state *s = state;
	struct pollfd p = { .fd = s->fd, .events = POLLIN };
	int r;
	do
		r = poll(&p, 1, timeout_ms < 0 ? 0 : timeout_ms);
	while (r < 0 && errno == EINTR);
	if (r < 0)
		return lc_fail(diag, LC_ELINK, "%s: poll: %s", s->peer, strerror(errno));
	if (r == 0)
		return LC_ETIMEOUT;
	ssize_t n;
	do
		n = recv(s->fd, buf, len, 0);
	while (n < 0 && errno == EINTR);
	if (n == 0)
		return lc_fail(diag, LC_ELINK, "%s: connection closed by the controller", s->peer);
	if (n < 0) {
		if (errno == EAGAIN || errno == EWOULDBLOCK)
			return LC_ETIMEOUT;
		return lc_fail(diag, LC_ELINK, "%s: recv: %s", s->peer, strerror(errno));
	}
	return (int)n;
}

static int tcp_write(void *state, const void *buf, size_t len, int timeout_ms, lc_diag *diag)
{
	tcp_state *s = state;
	const char *p = buf;
	while (len) {
		ssize_t n = send(s->fd, p, len, MSG_NOSIGNAL);
		if (n < 0 && errno == EINTR)
			continue;
		if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
			struct pollfd pf = { .fd = s->fd, .events = POLLOUT };
			int r = poll(&pf, 1, timeout_ms);
			if (r == 0)
				return lc_fail(diag, LC_ETIMEOUT, "%s: send timed out", s->peer);
			if (r < 0 && errno != EINTR)
				return lc_fail(diag, LC_ELINK, "%s: poll: %s", s->peer, strerror(errno));
			continue;
		}
		if (n < 0)
			return lc_fail(diag, LC_ELINK, "%s: send: %s", s->peer, strerror(errno));
		p += n;
		len -= (size_t)n;
	}
	return 0;
}

static void tcp_discard_input(void *state)
{
	tcp_state *s = state;
	char junk[512];
	while (recv(s->fd, junk, sizeof junk, MSG_DONTWAIT) > 0)
		;
}

static void tcp_close(void *state)
{
	tcp_state *s = state;
	if (!s)
		return;
	close(s->fd);
	free(s);
}

const lc_transport_ops lc_transport_tcp = {
	.name = "tcp",
	.open = tcp_open,
	.read = tcp_read,
	.write = tcp_write,
	.discard_input = tcp_discard_input,
	.close = tcp_close,
};
