/* Daemon side of robot link protocol v1: one request in flight, replies
 * matched by sequence number, a timeout per reply, retries with the same
 * sequence number (the controller answers repeats from its cache without
 * acting again), then the link is declared down; reconnect with back-off. */
#include "lasercal/link.h"

#include "lasercal/clock.h"
#include "lasercal/log.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

struct lc_link {
	lc_link_config cfg;
	const lc_transport_ops *ops;
	void *tr;               /* transport state, NULL while down */
	char peer[300];
	int next_seq;
	lc_link_rx rx;
	char in[256];
	size_t in_pos, in_len;
	char server[LC_LINK_LINE_MAX + 1];
	lc_link_stats stats;
	int in_reconnect;
};

void lc_link_config_default(lc_link_config *cfg)
{
	memset(cfg, 0, sizeof *cfg);
	lc_transport_config_default(&cfg->transport);
	cfg->reply_timeout_s = 1.0;
	cfg->retries = 3;
	cfg->reconnect_s = 10.0;
	cfg->backoff_min_s = 0.1;
	cfg->backoff_max_s = 2.0;
}

static int take_seq(lc_link *l)
{
	int s = l->next_seq;
	l->next_seq = s >= LC_LINK_SEQ_MAX ? 1 : s + 1;
	return s;
}

static void drop_transport(lc_link *l)
{
	if (l->tr) {
		l->ops->close(l->tr);
		l->tr = NULL;
	}
	l->in_pos = l->in_len = 0;
	lc_link_rx_init(&l->rx);
}

/* Next complete line within the deadline: LC_RX_LINE or LC_RX_OVERLONG as
 * *event, LC_ETIMEOUT, or LC_ELINK. */
static int next_event(lc_link *l, double deadline, int *event, lc_diag *diag)
{
	for (;;) {
		while (l->in_pos < l->in_len) {
			unsigned long before = l->rx.dropped;
			size_t used = lc_link_rx_feed(&l->rx, l->in + l->in_pos, l->in_len - l->in_pos, event);
			l->in_pos += used;
			l->stats.dropped_bytes += l->rx.dropped - before;
			if (*event != LC_RX_NONE)
				return 0;
		}
		double left = deadline - lc_monotonic_s();
		if (left <= 0)
			return LC_ETIMEOUT;
		int n = l->ops->read(l->tr, l->in, sizeof l->in, (int)ceil(left * 1000.0), diag);
		if (n == LC_ETIMEOUT)
			continue;
		if (n < 0)
			return n;
		l->stats.bytes_in += (unsigned long)n;
		l->in_pos = 0;
		l->in_len = (size_t)n;
	}
}

/* One request, retried on the same link; LC_ELINK leaves the link down. */
static int exchange(lc_link *l, const char *body, double extra_s, lc_link_reply *reply,
		    lc_diag *diag)
{
	char frame[LC_LINK_LINE_MAX + 1];
	int seq = take_seq(l);
	int flen = lc_link_frame(frame, seq, body);
	if (flen < 0)
		return lc_fail(diag, LC_EINVAL, "request '%s' cannot be framed (too long or bad bytes)",
			       body);
	l->stats.requests++;
	double timeout = l->cfg.reply_timeout_s + extra_s;
	const char *last_problem = "no reply";
	for (int attempt = 0; attempt <= l->cfg.retries; attempt++) {
		if (attempt) {
			l->stats.retries++;
			LC_LOG(LC_LOG_WARN, "link %s: %s to $%d %.*s; retry %d of %d", l->peer,
			       last_problem, seq, (int)strcspn(body, " "), body, attempt, l->cfg.retries);
		}
		LC_LOG(LC_LOG_DEBUG, "link %s: -> %.*s", l->peer, flen - 1, frame);
		int rc = l->ops->write(l->tr, frame, (size_t)flen, (int)(timeout * 1000.0), diag);
		if (rc == LC_ETIMEOUT) {
			last_problem = "send timed out";
			continue;
		}
		if (rc < 0) {
			drop_transport(l);
			return LC_ELINK;
		}
		l->stats.bytes_out += (unsigned long)flen;
		double deadline = lc_monotonic_s() + timeout;
		for (;;) {
			int ev;
			rc = next_event(l, deadline, &ev, diag);
			if (rc == LC_ETIMEOUT) {
				l->stats.timeouts++;
				last_problem = "no reply";
				break;
			}
			if (rc < 0) {
				drop_transport(l);
				return LC_ELINK;
			}
			if (ev == LC_RX_OVERLONG) {
				l->stats.overlong_lines++;
				LC_LOG(LC_LOG_DEBUG, "link %s: overlong line discarded", l->peer);
				continue;
			}
			int rseq, why;
			const char *rbody;
			size_t rlen;
			if (lc_link_unframe(l->rx.buf, l->rx.len, &rseq, &rbody, &rlen, &why) < 0) {
				/* maybe our reply, damaged on the way: ask again now */
				if (why == LC_LINK_CKSUM)
					l->stats.cksum_errors++, last_problem = "reply with a bad checksum";
				else
					l->stats.syntax_errors++, last_problem = "unparseable reply";
				LC_LOG(LC_LOG_DEBUG, "link %s: bad line '%s'", l->peer, l->rx.buf);
				break;
			}
			if (rseq == 0) {
				/* the controller could not read a request: ours, damaged */
				last_problem = strstr(rbody, "ER 10") == rbody ? "controller saw a bad checksum"
									       : "controller could not parse it";
				break;
			}
			if (rseq != seq) {
				l->stats.stale_replies++;
				LC_LOG(LC_LOG_DEBUG, "link %s: stale reply '%s' ignored (waiting for $%d)",
				       l->peer, l->rx.buf, seq);
				continue;
			}
			memcpy(reply->line, l->rx.buf, l->rx.len + 1);
			rbody = reply->line + (rbody - l->rx.buf);
			reply->seq = rseq;
			if (lc_link_parse_reply(rbody, rlen, reply) < 0)
				return lc_fail(diag, LC_EDATA, "link %s: malformed reply '%s' to '%s'", l->peer,
					       reply->line, body);
			LC_LOG(LC_LOG_DEBUG, "link %s: <- %s", l->peer, reply->line);
			return 0;
		}
	}
	drop_transport(l);
	return lc_fail(diag, LC_ELINK, "link %s: %s to $%d %.*s after %d tries; link down", l->peer,
		       last_problem, seq, (int)strcspn(body, " "), body, l->cfg.retries + 1);
}

static int helo(lc_link *l, lc_diag *diag)
{
	char body[16];
	lc_link_reply r;
	snprintf(body, sizeof body, "HELO %d", LC_LINK_PROTO);
	LC_TRY(exchange(l, body, 0, &r, diag));
	if (!r.ok)
		return lc_fail(diag, LC_ELINK, "link %s: HELO refused ('%s'): not a protocol v%d server",
			       l->peer, r.line, LC_LINK_PROTO);
	int proto;
	if (r.data.n < 3 || !lc_link_parse_uint(r.data.s[0], r.data.len[0], 9999, &proto))
		return lc_fail(diag, LC_EDATA, "link %s: malformed HELO reply '%s'", l->peer, r.line);
	if (proto != LC_LINK_PROTO)
		return lc_fail(diag, LC_ELINK, "link %s: controller speaks protocol %d, lasercald %d",
			       l->peer, proto, LC_LINK_PROTO);
	const char *star = strchr(r.line, '*');
	const char *from = r.data.s[1];
	snprintf(l->server, sizeof l->server, "%.*s", (int)(star - from), from);
	return 0;
}

static int connect_once(lc_link *l, lc_diag *diag)
{
	drop_transport(l);
	LC_TRY(l->ops->open(&l->cfg.transport, &l->tr, diag));
	l->ops->discard_input(l->tr);
	int rc = helo(l, diag);
	if (rc < 0)
		drop_transport(l);
	return rc;
}

int lc_link_open(const lc_link_config *cfg, lc_link **out, lc_diag *diag)
{
	lc_link *l = calloc(1, sizeof *l);
	if (!l)
		return lc_fail(diag, LC_ENOMEM, "link: out of memory");
	l->cfg = *cfg;
	l->ops = lc_transport_for(&cfg->transport);
	lc_transport_describe(&cfg->transport, l->peer, sizeof l->peer);
	l->next_seq = 1;
	lc_link_rx_init(&l->rx);
	int rc = connect_once(l, diag);
	if (rc < 0) {
		free(l);
		return rc;
	}
	LC_LOG(LC_LOG_INFO, "link %s: connected to %s", l->peer, l->server);
	*out = l;
	return 0;
}

void lc_link_close(lc_link *l)
{
	if (!l)
		return;
	drop_transport(l);
	free(l);
}

int lc_link_is_up(const lc_link *l)
{
	return l->tr != NULL;
}

int lc_link_reconnect(lc_link *l, lc_diag *diag)
{
	double t0 = lc_monotonic_s(), wait = l->cfg.backoff_min_s;
	int rc = LC_ELINK;
	if (l->cfg.reconnect_s <= 0)
		return lc_fail(diag, LC_ELINK, "link %s: down (reconnect disabled)", l->peer);
	l->in_reconnect = 1;
	for (int attempt = 1;; attempt++) {
		lc_diag d = { { 0 } };
		rc = connect_once(l, &d);
		if (rc == 0) {
			l->stats.reconnects++;
			LC_LOG(LC_LOG_WARN, "link %s: reconnected (attempt %d, %.1f s)", l->peer, attempt,
			       lc_monotonic_s() - t0);
			break;
		}
		LC_LOG(LC_LOG_INFO, "link %s: reconnect attempt %d: %s", l->peer, attempt, d.msg);
		if (lc_monotonic_s() - t0 + wait > l->cfg.reconnect_s) {
			rc = lc_fail(diag, LC_ELINK, "link %s: down; no reconnect within %.1f s (%s)",
				     l->peer, l->cfg.reconnect_s, d.msg);
			break;
		}
		lc_sleep_s(wait);
		wait = fmin(wait * 2, l->cfg.backoff_max_s);
	}
	l->in_reconnect = 0;
	return rc;
}

int lc_link_request(lc_link *l, const char *body, double extra_s, int flags, lc_link_reply *reply,
		    lc_diag *diag)
{
	if (!l->tr) {
		if (!(flags & LC_LINK_REPLAY) || l->in_reconnect)
			return lc_fail(diag, LC_ELINK, "link %s: down", l->peer);
		LC_TRY(lc_link_reconnect(l, diag));
	}
	int rc = exchange(l, body, extra_s, reply, diag);
	if (rc != LC_ELINK || !(flags & LC_LINK_REPLAY) || l->in_reconnect)
		return rc;
	LC_LOG(LC_LOG_WARN, "%s", diag ? diag->msg : "link down");
	LC_TRY(lc_link_reconnect(l, diag));
	return exchange(l, body, extra_s, reply, diag);
}

int lc_link_send_nowait(lc_link *l, const char *body)
{
	char frame[LC_LINK_LINE_MAX + 1];
	if (!l->tr)
		return LC_ELINK;
	int n = lc_link_frame(frame, take_seq(l), body);
	if (n < 0)
		return n;
	return l->ops->write(l->tr, frame, (size_t)n, 200, NULL);
}

const lc_link_stats *lc_link_get_stats(const lc_link *l)
{
	return &l->stats;
}

const char *lc_link_server(const lc_link *l)
{
	return l->server;
}

int lc_link_next_seq(const lc_link *l)
{
	return l->next_seq;
}
