/* One control-socket connection: reading, cutting the input into lines,
 * queueing the replies and sending them without blocking. */
#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "lasercal/clock.h"
#include "service/service_internal.h"

void svc_reply(client *c, const char *fmt, ...)
{
	va_list ap;
	va_start(ap, fmt);
	sb_vprintf(&c->out, fmt, ap);
	va_end(ap);
	sb_printf(&c->out, "\n");
}

void svc_reply_sb(client *c, const char *prefix, sbuf *b)
{
	svc_reply(c, "%s%s", prefix, b->oom ? "{}" : (b->p ? b->p : "{}"));
}

void svc_client_close(svc *s, int i)
{
	client *c = s->clients[i];
	close(c->fd);
	sb_free(&c->out);
	free(c);
	s->clients[i] = NULL;
}

/* Send what is queued; 0 while the client lives, -1 once it is gone. */
int svc_client_flush(client *c)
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
		if (n > 0)
			c->last_active = lc_monotonic_s();
	}
	if (c->out_sent == c->out.len) {
		c->out.len = 0;
		c->out_sent = 0;
	}
	if (c->out.oom || c->out.len - c->out_sent > OUT_DROP)
		return -1;
	return 0;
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
				svc_handle_line(s, c, c->in, c->in_len);
			}
			c->discarding = 0;
			c->in_len = 0;
		} else if (c->discarding) {
			continue;
		} else if (c->in_len == LC_SERVICE_LINE_MAX) {
			svc_reply(c, "ER line too long (max %d bytes)", LC_SERVICE_LINE_MAX);
			c->discarding = 1;
			c->in_len = 0;
		} else {
			c->in[c->in_len++] = ch;
		}
	}
	return i;
}

/* Handle what was kept back by a deferred abort. */
void svc_client_feed_pending(svc *s, client *c)
{
	size_t used = client_feed(s, c, c->pend, c->pend_len);
	memmove(c->pend, c->pend + used, c->pend_len - used);
	c->pend_len -= used;
	if (c->eof)
		c->pend_len = 0; /* after quit nothing more is read */
}

/* Read what the client sent and answer every complete line. -1: gone. */
int svc_client_read(svc *s, client *c)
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
	c->last_active = lc_monotonic_s();
	svc_client_feed_pending(s, c);
	return 0;
}
