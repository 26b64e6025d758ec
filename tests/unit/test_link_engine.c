/* Unit tests of the daemon-side request engine (src/link/link.c) against a
 * scripted server thread on loopback TCP: sequence numbers and their wrap
 * at 9999, matching and stale replies, retries with the same seq (count and
 * bytes), $0 replies, the extra WAIT timeout, HELO checks, reconnect for
 * replayable requests only. Timeouts are shortened through the config; no
 * test asserts on elapsed time. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

/* the engine's statics (next_seq) */
#include "../../src/link/link.c"

#include "test_util.h"

/* ---- scripted server ---- */

typedef struct server server;
/* Called for each well-framed request line (the n-th from 0 over all
 * connections); writes replies to fd; returns 0 to go on, 1 to drop the
 * connection. */
typedef int (*script_fn)(server *s, int fd, int n, int seq, const char *body);

struct server {
	int listen_fd, port;
	pthread_t thread;
	script_fn script;
	int n, connections, stop;
	int seqs[64];
	char bodies[64][LC_LINK_LINE_MAX + 1];
	int helo_proto;    /* what HELO answers */
};

static void put_line(int fd, int seq, const char *body)
{
	char f[LC_LINK_LINE_MAX + 1];
	int n = lc_link_frame(f, seq, body);
	assert_true(n > 0);
	assert_int_equal(write(fd, f, (size_t)n), n);
}

static void *server_main(void *arg)
{
	server *s = arg;
	while (!s->stop) {
		int fd = accept(s->listen_fd, NULL, NULL);
		if (fd < 0)
			break;
		s->connections++;
		lc_link_rx rx;
		lc_link_rx_init(&rx);
		char buf[256];
		ssize_t got;
		int drop = 0;
		while (!drop && (got = read(fd, buf, sizeof buf)) > 0) {
			for (size_t off = 0; off < (size_t)got && !drop;) {
				int ev, seq, why;
				const char *body;
				size_t bl;
				off += lc_link_rx_feed(&rx, buf + off, (size_t)got - off, &ev);
				if (ev != LC_RX_LINE ||
				    lc_link_unframe(rx.buf, rx.len, &seq, &body, &bl, &why) < 0)
					continue;
				char b[LC_LINK_LINE_MAX + 1];
				snprintf(b, sizeof b, "%.*s", (int)bl, body);
				if (!strncmp(b, "HELO", 4)) {
					char r[64];
					snprintf(r, sizeof r, "OK %d test-1 ARM", s->helo_proto);
					put_line(fd, seq, r);
					continue;
				}
				if (s->n < 64) {
					s->seqs[s->n] = seq;
					snprintf(s->bodies[s->n], sizeof s->bodies[0], "%s", b);
				}
				drop = s->script(s, fd, s->n++, seq, b);
			}
		}
		close(fd);
	}
	return NULL;
}

static void server_start(server *s, script_fn fn)
{
	memset(s, 0, sizeof *s);
	s->script = fn;
	s->helo_proto = 1;
	s->listen_fd = socket(AF_INET, SOCK_STREAM, 0);
	struct sockaddr_in a = { .sin_family = AF_INET, .sin_addr.s_addr = htonl(INADDR_LOOPBACK) };
	assert_int_equal(bind(s->listen_fd, (struct sockaddr *)&a, sizeof a), 0);
	assert_int_equal(listen(s->listen_fd, 4), 0);
	socklen_t al = sizeof a;
	getsockname(s->listen_fd, (struct sockaddr *)&a, &al);
	s->port = ntohs(a.sin_port);
	assert_int_equal(pthread_create(&s->thread, NULL, server_main, s), 0);
}

static void server_stop(server *s)
{
	s->stop = 1;
	shutdown(s->listen_fd, SHUT_RDWR);
	close(s->listen_fd);
	pthread_join(s->thread, NULL);
}

static lc_link *open_link(server *s, double reply_timeout)
{
	lc_link_config c;
	lc_link_config_default(&c);
	c.transport.port = s->port;
	c.reply_timeout_s = reply_timeout;
	c.reconnect_s = 2;
	c.backoff_min_s = 0.01;
	lc_link *l = NULL;
	lc_diag d = { { 0 } };
	int rc = lc_link_open(&c, &l, &d);
	if (rc < 0)
		fail_msg("open: %s", d.msg);
	return l;
}

/* ---- scripts ---- */

static int answer_ok(server *s, int fd, int n, int seq, const char *body)
{
	put_line(fd, seq, "OK");
	return 0;
}
static int stale_first(server *s, int fd, int n, int seq, const char *body)
{
	put_line(fd, seq == 1 ? 9999 : seq - 1, "OK 0");
	put_line(fd, seq, "OK 1");
	return 0;
}
static int never(server *s, int fd, int n, int seq, const char *body)
{
	return 0;
}
static int cksum_then_ok(server *s, int fd, int n, int seq, const char *body)
{
	if (n == 0)
		put_line(fd, 0, "ER 10 CKSUM");
	else
		put_line(fd, seq, "OK");
	return 0;
}
static int bad_reply_cksum_once(server *s, int fd, int n, int seq, const char *body)
{
	if (n == 0) {
		char f[LC_LINK_LINE_MAX + 1];
		int k = lc_link_frame(f, seq, "OK 5");
		f[k - 3] ^= 1;   /* a checksum digit */
		assert_int_equal(write(fd, f, (size_t)k), k);
	} else {
		put_line(fd, seq, "OK 5");
	}
	return 0;
}
static int late(server *s, int fd, int n, int seq, const char *body)
{
	struct timespec ts = { 0, 150 * 1000 * 1000 };
	nanosleep(&ts, NULL);
	put_line(fd, seq, "OK 150");
	return 0;
}
static int drop_first(server *s, int fd, int n, int seq, const char *body)
{
	if (n == 0)
		return 1;
	put_line(fd, seq, "OK");
	return 0;
}
static int malformed(server *s, int fd, int n, int seq, const char *body)
{
	put_line(fd, seq, "MAYBE");
	return 0;
}

/* ---- tests ---- */

static void test_seq_wrap(void **st)
{
	server s;
	server_start(&s, answer_ok);
	lc_link *l = open_link(&s, 1.0);
	assert_int_equal(lc_link_next_seq(l), 2);  /* HELO took 1 */
	l->next_seq = 9998;
	lc_link_reply r;
	lc_diag d;
	for (int i = 0; i < 3; i++)
		assert_int_equal(lc_link_request(l, "STAT", 0, 0, &r, &d), 0);
	assert_int_equal(s.seqs[0], 9998);
	assert_int_equal(s.seqs[1], 9999);
	assert_int_equal(s.seqs[2], 1);
	assert_int_equal(lc_link_next_seq(l), 2);
	lc_link_close(l);
	server_stop(&s);
}

static void test_stale_reply_skipped(void **st)
{
	server s;
	server_start(&s, stale_first);
	lc_link *l = open_link(&s, 1.0);
	lc_link_reply r;
	lc_diag d;
	for (int i = 0; i < 3; i++) {
		assert_int_equal(lc_link_request(l, "POSE", 0, 0, &r, &d), 0);
		assert_true(r.ok && r.data.n == 1 && r.data.s[0][0] == '1');
	}
	assert_int_equal(l->stats.retries, 0);
	assert_true(l->stats.stale_replies >= 3);
	lc_link_close(l);
	server_stop(&s);
}

static void test_no_reply_retries_same_seq(void **st)
{
	server s;
	server_start(&s, never);
	lc_link *l = open_link(&s, 0.05);
	lc_link_reply r;
	lc_diag d = { { 0 } };
	assert_int_equal(lc_link_request(l, "MOVL 1.000 2.000 3.000 0.0000 0.0000 0.0000 10.000", 0, 0, &r, &d),
			 LC_ELINK);
	/* 1 + 3 retries, every copy with the same seq and the same bytes */
	assert_int_equal(s.n, 4);
	for (int i = 1; i < 4; i++) {
		assert_int_equal(s.seqs[i], s.seqs[0]);
		assert_string_equal(s.bodies[i], s.bodies[0]);
	}
	assert_non_null(strstr(d.msg, "after 4 tries; link down"));
	assert_false(lc_link_is_up(l));
	assert_int_equal(l->stats.timeouts, 4);
	/* not replayable: no reconnect behind the caller's back */
	assert_int_equal(lc_link_request(l, "MOVL 1.000 2.000 3.000 0.0000 0.0000 0.0000 10.000", 0, 0, &r, &d),
			 LC_ELINK);
	assert_int_equal(s.connections, 1);
	lc_link_close(l);
	server_stop(&s);
}

static void test_cksum_error_retried_at_once(void **st)
{
	server s;
	server_start(&s, cksum_then_ok);
	lc_link *l = open_link(&s, 5.0);
	lc_link_reply r;
	lc_diag d;
	assert_int_equal(lc_link_request(l, "DOUT 0 1", 0, 0, &r, &d), 0);
	assert_int_equal(s.n, 2);
	assert_int_equal(s.seqs[1], s.seqs[0]);
	assert_int_equal(l->stats.retries, 1);
	assert_int_equal(l->stats.timeouts, 0);  /* did not wait 5 s */
	lc_link_close(l);
	server_stop(&s);
}

static void test_damaged_reply_retried(void **st)
{
	server s;
	server_start(&s, bad_reply_cksum_once);
	lc_link *l = open_link(&s, 5.0);
	lc_link_reply r;
	lc_diag d;
	assert_int_equal(lc_link_request(l, "POSE", 0, 0, &r, &d), 0);
	assert_int_equal(l->stats.cksum_errors, 1);
	assert_int_equal(l->stats.retries, 1);
	assert_int_equal(s.seqs[1], s.seqs[0]);
	lc_link_close(l);
	server_stop(&s);
}

static void test_wait_extra_timeout(void **st)
{
	server s;
	server_start(&s, late);
	lc_link *l = open_link(&s, 0.05);
	lc_link_reply r;
	lc_diag d;
	/* 150 ms late: beyond the 50 ms reply timeout, within it + 1 s extra */
	assert_int_equal(lc_link_request(l, "WAIT 1.000", 1.0, 0, &r, &d), 0);
	assert_int_equal(l->stats.retries, 0);
	lc_link_close(l);
	server_stop(&s);
}

static void test_reconnect_replayable(void **st)
{
	server s;
	server_start(&s, drop_first);
	lc_link *l = open_link(&s, 1.0);
	lc_link_reply r;
	lc_diag d = { { 0 } };
	assert_int_equal(lc_link_request(l, "POSE", 0, LC_LINK_REPLAY, &r, &d), 0);
	assert_int_equal(s.connections, 2);
	assert_int_equal(l->stats.reconnects, 1);
	/* a new seq after the reconnect (HELO in between) */
	assert_true(s.seqs[1] != s.seqs[0]);
	lc_link_close(l);
	server_stop(&s);
}

static void test_reconnect_not_for_motion(void **st)
{
	server s;
	server_start(&s, drop_first);
	lc_link *l = open_link(&s, 1.0);
	lc_link_reply r;
	lc_diag d = { { 0 } };
	assert_int_equal(lc_link_request(l, "MOVL 1.000 2.000 3.000 0.0000 0.0000 0.0000 10.000", 0, 0, &r, &d),
			 LC_ELINK);
	assert_int_equal(s.connections, 1);
	assert_int_equal(s.n, 1);  /* sent once, never again */
	assert_int_equal(lc_link_reconnect(l, &d), 0);
	assert_int_equal(lc_link_request(l, "STOP", 0, 0, &r, &d), 0);
	assert_string_equal(s.bodies[1], "STOP");
	lc_link_close(l);
	server_stop(&s);
}

static void test_malformed_reply(void **st)
{
	server s;
	server_start(&s, malformed);
	lc_link *l = open_link(&s, 1.0);
	lc_link_reply r;
	lc_diag d = { { 0 } };
	assert_int_equal(lc_link_request(l, "STAT", 0, 0, &r, &d), LC_EDATA);
	assert_non_null(strstr(d.msg, "malformed reply"));
	lc_link_close(l);
	server_stop(&s);
}

static void test_helo_version(void **st)
{
	static const struct { const char *desc; int proto; int rc; const char *msg; } cases[] = {
		{ "protocol 1 accepted", 1, 0, NULL },
		{ "protocol 2 refused", 2, LC_ELINK, "controller speaks protocol 2, lasercald 1" },
	};
	for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
		server s;
		server_start(&s, answer_ok);
		s.helo_proto = cases[i].proto;
		lc_link_config c;
		lc_link_config_default(&c);
		c.transport.port = s.port;
		lc_link *l = NULL;
		lc_diag d = { { 0 } };
		int rc = lc_link_open(&c, &l, &d);
		if (rc != cases[i].rc || (cases[i].msg && !strstr(d.msg, cases[i].msg)))
			fail_msg("%s: rc %d '%s'", cases[i].desc, rc, d.msg);
		if (rc == 0)
			assert_string_equal(lc_link_server(l), "test-1 ARM");
		lc_link_close(l);
		server_stop(&s);
	}
}

static void test_connect_refused(void **st)
{
	/* a port nobody listens on: bind one, close it */
	int fd = socket(AF_INET, SOCK_STREAM, 0);
	struct sockaddr_in a = { .sin_family = AF_INET, .sin_addr.s_addr = htonl(INADDR_LOOPBACK) };
	assert_int_equal(bind(fd, (struct sockaddr *)&a, sizeof a), 0);
	socklen_t al = sizeof a;
	getsockname(fd, (struct sockaddr *)&a, &al);
	close(fd);
	lc_link_config c;
	lc_link_config_default(&c);
	c.transport.port = ntohs(a.sin_port);
	lc_link *l = NULL;
	lc_diag d = { { 0 } };
	assert_int_equal(lc_link_open(&c, &l, &d), LC_ELINK);
	assert_non_null(strstr(d.msg, "tcp 127.0.0.1:"));
	assert_non_null(strstr(d.msg, "refused"));
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		CASE("seq numbers run 9998, 9999, 1", test_seq_wrap, NULL),
		CASE("a stale reply is skipped, the matching one taken", test_stale_reply_skipped, NULL),
		CASE("no reply: 3 retries with the same seq and bytes, then link down", test_no_reply_retries_same_seq, NULL),
		CASE("$0 ER 10 CKSUM: retried at once with the same seq", test_cksum_error_retried_at_once, NULL),
		CASE("a reply with a bad checksum: retried at once", test_damaged_reply_retried, NULL),
		CASE("WAIT: reply timeout + its argument", test_wait_extra_timeout, NULL),
		CASE("connection lost: a replayable request reconnects and goes through", test_reconnect_replayable, NULL),
		CASE("connection lost at a MOVL: not resent; reconnect then STOP", test_reconnect_not_for_motion, NULL),
		CASE("a well-framed malformed reply is a data error", test_malformed_reply, NULL),
		CASE("HELO: protocol version checked", test_helo_version, NULL),
		CASE("connect refused names the peer", test_connect_refused, NULL),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
