/* staubli-emu: a TX60L-like arm (920 mm reach by default, which fits the
 * plans of the example configurations) behind a CS8-like controller speaking robot
 * link protocol v1 on TCP or a serial line/pty, with fault injection. Time
 * runs on CLOCK_MONOTONIC; moves take distance / speed plus a settle time.
 * Everything it does goes to the log, one line per event, so tests can
 * assert on it ("move 2 accepted", "STOP received", "answered from cache").
 *
 * --monitor-pty LINK: a second, read-only port for the test world (the VM
 * test's camera feeder renders what a camera would see of the arm): each
 * line "S" is answered with "S <t> <x> <y> <z> <rx> <ry> <rz> <dout0>
 * <moving>" (emulator seconds, the arm's pose now at full precision, laser
 * output, 1 while moving or settling). It never changes the arm.
 * --dout-delay S: the reply to a DOUT that changes an output comes S late,
 * as from a controller program that waits for the laser's ready signal.
 * --monitor-gate: the monitor's client is the camera of the test world and
 * reports "R <t>" once its frames show the state of the "S" reply of time
 * t; the arm counts as settled, and a changed output as confirmed (at most
 * 0.9 s late), only when the world shows the state after it: a world that
 * renders slowly (QEMU TCG) then never shows lasercald a stale scene. */
#include "lasercal/link.h"
#include "lasercal/plan.h"

#include <ctype.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <arpa/inet.h>
#include <poll.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#define QUEUE_MAX 8
#define MAX_FAULTS 32
#define MAX_DELAYED 16

enum fault_kind {
	F_DROP, F_DELAY, F_CORRUPT, F_CORRUPT_REQ, F_GARBAGE, F_WRONG_SEQ, F_BAD_NUMBER,
	F_DISCONNECT, F_ESTOP, F_UNREACHABLE, F_MOTIONERR, F_BUSY, F_NKINDS
};
static const char *const fault_opt[F_NKINDS] = {
	"drop", "delay", "corrupt", "corrupt-request", "garbage", "wrong-seq", "bad-number",
	"disconnect", "estop", "unreachable", "motion-error", "busy",
};

typedef struct fault {
	int kind;
	char cmd[8];   /* "" = any request */
	int n;         /* the nth (1-based) new request of cmd */
	double arg;
	char text[32];
	int fired;
} fault;

typedef struct move {
	double to[6], v;
	int id;
} move;

typedef struct delayed {
	double due;
	char bytes[256];
	size_t len;
} delayed;

typedef struct emu {
	/* arm and cell */
	double reach, shoulder[3], settle_s, speed_limit, box[6];
	int have_box, power, estop, mode, proto_reply;
	double pose[6];            /* pose at the start of the current segment / at rest */
	move queue[QUEUE_MAX];
	int qlen, next_move_id, moves_accepted, last_error;
	double seg_t0, seg_t1, settle_end; /* current segment timing; seg_t1 < 0: none */
	double estop_at;           /* < 0: none */
	int motion_error_pending;
	int dout[64];
	/* protocol */
	int cache_seq;
	char cache[LC_LINK_LINE_MAX + 1];
	size_t cache_len;
	int wait_seq;               /* pending WAIT, 0: none */
	double wait_deadline, wait_t0;
	int count_any, count_cmd[16];
	fault faults[MAX_FAULTS];
	int nfaults;
	delayed later[MAX_DELAYED];
	int nlater;
	/* io */
	int listen_fd, fd, is_tcp, pty_slave;
	int mon_fd, mon_slave;      /* --monitor-pty: the read-only port */
	double dout_delay;          /* --dout-delay: a change of an output is confirmed this late */
	int dout_changed;
	int gate;                   /* --monitor-gate */
	double world_t;             /* the state the world shows was sampled then (absolute) */
	char gated[LC_LINK_LINE_MAX + 1]; /* a DOUT reply held until the world shows the output */
	size_t gated_len;
	double gated_t;
	char mon_buf[64];
	size_t mon_len;
	double silent_until;
	lc_link_rx rx;
	FILE *log;
	double t_start;
} emu;

static volatile sig_atomic_t quit;
static void on_signal(int sig) { (void)sig; quit = 1; }

static double now_s(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (double)ts.tv_sec + ts.tv_nsec * 1e-9;
}

static void logf_(emu *e, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void logf_(emu *e, const char *fmt, ...)
{
	va_list ap;
	fprintf(e->log, "[%8.3f] ", now_s() - e->t_start);
	va_start(ap, fmt);
	vfprintf(e->log, fmt, ap);
	va_end(ap);
	fputc('\n', e->log);
	fflush(e->log);
}

static const char *const commands[] = { "HELO", "STAT", "MOVL", "WAIT", "POSE", "JNTS", "DOUT",
					"STOP", NULL };
static int cmd_index(const char *s, size_t n)
{
	for (int i = 0; commands[i]; i++)
		if (strlen(commands[i]) == n && !memcmp(commands[i], s, n))
			return i;
	return -1;
}

/* ---- arm ---- */

static double time_scale = 1.0;   /* --time-scale: motion runs this many times faster */

static double seg_duration(const double *from, const move *m)
{
	double d = 0;
	for (int i = 0; i < 3; i++)
		d += (m->to[i] - from[i]) * (m->to[i] - from[i]);
	/* the orientation turns about one axis at 90 deg/s (the rotation angle
	 * between the two, as a controller's tool rotation speed limits it, not
	 * the largest Euler angle change); a move is never instant */
	lc_rigid a, b;
	lc_staubli_to_rigid(from, &a);
	lc_staubli_to_rigid(m->to, &b);
	return fmax(fmax(sqrt(d) / m->v, lc_rotation_angle_deg(a.R, b.R) / 90.0), 0.01) / time_scale;
}

static void interp(const emu *e, double t, double out[6])
{
	if (e->seg_t1 < 0 || e->qlen == 0) {
		memcpy(out, e->pose, sizeof e->pose);
		return;
	}
	double f = (t - e->seg_t0) / (e->seg_t1 - e->seg_t0);
	f = f < 0 ? 0 : f > 1 ? 1 : f;
	for (int i = 0; i < 6; i++) {
		double d = i < 3 ? e->queue[0].to[i] - e->pose[i] : remainder(e->queue[0].to[i] - e->pose[i], 360.0);
		out[i] = e->pose[i] + f * d;
		if (i >= 3)
			out[i] = remainder(out[i], 360.0);
	}
}

static void halt(emu *e, double t)
{
	interp(e, t, e->pose);
	e->qlen = 0;
	e->seg_t1 = -1;
	e->settle_end = t + e->settle_s;
}

static void start_segment(emu *e, double t)
{
	e->seg_t0 = t;
	e->seg_t1 = t + seg_duration(e->pose, &e->queue[0]);
	logf_(e, "move %d started (%.3f s)", e->queue[0].id, e->seg_t1 - e->seg_t0);
}

static void advance(emu *e, double t)
{
	while (e->qlen) {
		if (e->estop_at >= 0 && t >= e->estop_at) {
			halt(e, e->estop_at);
			e->estop = 1;
			e->power = 0;
			e->estop_at = -1;
			logf_(e, "E-STOP engaged during the move; arm halted at %.3f %.3f %.3f", e->pose[0],
			      e->pose[1], e->pose[2]);
			return;
		}
		if (t < e->seg_t1)
			return;
		memcpy(e->pose, e->queue[0].to, sizeof e->pose);
		logf_(e, "move %d reached", e->queue[0].id);
		double end = e->seg_t1;
		memmove(e->queue, e->queue + 1, sizeof e->queue[0] * (size_t)--e->qlen);
		e->settle_end = end + e->settle_s;
		e->seg_t1 = -1;
		if (e->qlen)
			start_segment(e, end);
	}
}

static int settled(const emu *e, double t)
{
	return e->qlen == 0 && t >= e->settle_end && (!e->gate || e->world_t >= e->settle_end - e->settle_s);
}

/* ---- faults ---- */

static fault *fault_for(emu *e, int kind, int cmd)
{
	for (int i = 0; i < e->nfaults; i++) {
		fault *f = &e->faults[i];
		if (f->kind != kind || f->fired)
			continue;
		int count = f->cmd[0] ? (cmd >= 0 && !strcmp(f->cmd, commands[cmd]) ? e->count_cmd[cmd] : -1)
				      : e->count_any;
		if (count == f->n) {
			f->fired = 1;
			return f;
		}
	}
	return NULL;
}

/* ---- output ---- */

static void close_client(emu *e, const char *why)
{
	if (e->fd >= 0 && e->is_tcp) {
		close(e->fd);
		e->fd = -1;
		logf_(e, "client disconnected (%s)", why);
	}
	e->wait_seq = 0;
	e->nlater = 0;
	lc_link_rx_init(&e->rx);
}

static void send_raw(emu *e, const char *b, size_t n)
{
	if (e->fd < 0 || now_s() < e->silent_until)
		return;
	while (n) {
		ssize_t w = write(e->fd, b, n);
		if (w < 0 && errno == EINTR)
			continue;
		if (w < 0) {
			if (errno == EAGAIN) {
				struct pollfd p = { .fd = e->fd, .events = POLLOUT };
				poll(&p, 1, 100);
				continue;
			}
			close_client(e, strerror(errno));
			return;
		}
		b += w;
		n -= (size_t)w;
	}
}

static void later(emu *e, double due, const char *b, size_t n)
{
	if (e->nlater == MAX_DELAYED || n > sizeof e->later[0].bytes)
		return;
	delayed *d = &e->later[e->nlater++];
	d->due = due;
	memcpy(d->bytes, b, n);
	d->len = n;
}

/* Frame, cache (for seq > 0) and send a reply, applying reply faults. */
static void reply(emu *e, int seq, int cmd, const char *body)
{
	char line[LC_LINK_LINE_MAX + 1];
	int dout_change = e->dout_changed;
	e->dout_changed = 0;
	int n = lc_link_frame(line, seq, body);
	if (n < 0) {
		logf_(e, "internal: reply '%s' cannot be framed", body);
		return;
	}
	if (seq > 0) {
		e->cache_seq = seq;
		memcpy(e->cache, line, (size_t)n + 1);
		e->cache_len = (size_t)n;
	}
	if (!strncmp(body, "ER ", 3))
		e->last_error = atoi(body + 3);
	fault *f;
	if (seq > 0 && (f = fault_for(e, F_DROP, cmd))) {
		logf_(e, "fault: dropped reply '%.*s'", n - 1, line);
		return;
	}
	if (seq > 0 && (f = fault_for(e, F_GARBAGE, cmd))) {
		char g[512];
		int gl = snprintf(g, sizeof g, "noise\x01\x7f \r\n$");
		memset(g + gl, 'X', 120);
		gl += 120;
		g[gl++] = '\r';
		char stale[LC_LINK_LINE_MAX + 1];
		int sl = lc_link_frame(stale, seq > 1 ? seq - 1 : LC_LINK_SEQ_MAX, "OK 7");
		memcpy(g + gl, stale, (size_t)sl);
		gl += sl;
		gl += snprintf(g + gl, sizeof g - (size_t)gl, "$%d OK*00000\r", seq);
		logf_(e, "fault: garbage, an overlong line, a stale reply and a bad checksum before the reply");
		send_raw(e, g, (size_t)gl);
	}
	if (seq > 0 && (f = fault_for(e, F_WRONG_SEQ, cmd))) {
		char w[LC_LINK_LINE_MAX + 1];
		int wl = lc_link_frame(w, seq % LC_LINK_SEQ_MAX + 1, body);
		logf_(e, "fault: reply sent with the wrong seq: '%.*s'", wl - 1, w);
		send_raw(e, w, (size_t)wl);
		return;
	}
	if (seq > 0 && (f = fault_for(e, F_CORRUPT, cmd))) {
		char c[LC_LINK_LINE_MAX + 1];
		memcpy(c, line, (size_t)n + 1);
		size_t at = strcspn(c, " ") + 1;  /* first byte of the body */
		c[at] ^= 0x04;
		logf_(e, "fault: corrupted byte %zu of '%.*s'", at, n - 1, line);
		send_raw(e, c, (size_t)n);
		return;
	}
	if (seq > 0 && dout_change && e->gate && !strcmp(body, "OK")) {
		memcpy(e->gated, line, (size_t)n);
		e->gated_len = (size_t)n;
		e->gated_t = now_s();
		logf_(e, "output change: confirmed once the world shows it");
		return;
	}
	if (seq > 0 && dout_change && e->dout_delay > 0 && !strcmp(body, "OK")) {
		/* a VAL3 program that waits for the laser head's ready signal */
		logf_(e, "output change confirmed after %.3f s", e->dout_delay);
		later(e, now_s() + e->dout_delay, line, (size_t)n);
		return;
	}
	if (seq > 0 && (f = fault_for(e, F_DELAY, cmd))) {
		logf_(e, "fault: reply '%.*s' delayed %.3f s", n - 1, line, f->arg);
		later(e, now_s() + f->arg, line, (size_t)n);
		return;
	}
	logf_(e, "tx %.*s", n - 1, line);
	send_raw(e, line, (size_t)n);
}

static void reply_er(emu *e, int seq, int cmd, int code)
{
	char b[32];
	snprintf(b, sizeof b, "ER %d %s", code, lc_link_code_word(code));
	reply(e, seq, cmd, b);
}

/* ---- commands ---- */

static int arg_nums(const lc_link_tokens *t, double *v, int n)
{
	if (t->n != n + 1)
		return 0;
	for (int i = 0; i < n; i++)
		if (!lc_link_parse_num(t->s[i + 1], t->len[i + 1], &v[i]))
			return 0;
	return 1;
}

static void put_nums(char *b, size_t cap, const double *v, int n, int mm_first)
{
	for (int i = 0; i < n; i++)
		lc_link_put_num(b, cap, v[i], i < mm_first ? LC_LINK_MM_DECIMALS : LC_LINK_DEG_DECIMALS);
}

static void finish_wait(emu *e, double t)
{
	int code = 0;
	if (e->estop)
		code = LC_LINK_ESTOP;
	else if (e->motion_error_pending && settled(e, t))
		code = LC_LINK_MOTIONERR, e->motion_error_pending = 0;
	else if (settled(e, t)) {
		char b[32];
		snprintf(b, sizeof b, "OK %ld", lround((t - e->wait_t0) * 1000.0));
		int s = e->wait_seq;
		e->wait_seq = 0;
		reply(e, s, 3, b);
		return;
	} else if (t >= e->wait_deadline)
		code = LC_LINK_TIMEOUT;
	else
		return;
	int s = e->wait_seq;
	e->wait_seq = 0;
	reply_er(e, s, 3, code);
}

static int motion_refused(emu *e)
{
	if (e->estop)
		return LC_LINK_ESTOP;
	if (!e->power)
		return LC_LINK_NOPOWER;
	if (e->mode != 4)
		return LC_LINK_NOTREMOTE;
	return 0;
}

static void do_request(emu *e, int seq, const lc_link_tokens *t, double tnow)
{
	int cmd = cmd_index(t->s[0], t->len[0]);
	char b[LC_LINK_LINE_MAX + 1];
	double v[8];
	int code;
	advance(e, tnow);
	switch (cmd) {
	case 0: { /* HELO */
		int p;
		if (t->n != 2 || !lc_link_parse_uint(t->s[1], t->len[1], 9999, &p) || p != 1)
			return reply_er(e, seq, cmd, LC_LINK_BADARG);
		snprintf(b, sizeof b, "OK %d emu-%s TX60", e->proto_reply, LC_VERSION);
		return reply(e, seq, cmd, b);
	}
	case 1: /* STAT */
		if (t->n != 1)
			return reply_er(e, seq, cmd, LC_LINK_BADARG);
		snprintf(b, sizeof b, "OK %d %d %d %d %d %d", e->power, e->estop, e->mode,
			 settled(e, tnow), e->qlen == 0, e->last_error);
		return reply(e, seq, cmd, b);
	case 2: { /* MOVL */
		if ((code = motion_refused(e)))
			return reply_er(e, seq, cmd, code);
		if (!arg_nums(t, v, 7) || v[6] <= 0 || v[6] > e->speed_limit)
			return reply_er(e, seq, cmd, LC_LINK_BADARG);
		for (int i = 3; i < 6; i++)
			if (fabs(v[i]) > 360)
				return reply_er(e, seq, cmd, LC_LINK_BADARG);
		if (e->have_box)
			for (int i = 0; i < 3; i++)
				if (v[i] < e->box[i] || v[i] > e->box[3 + i]) {
					logf_(e, "move refused: outside the workspace box");
					return reply_er(e, seq, cmd, LC_LINK_WORKSPACE);
				}
		double d = 0;
		for (int i = 0; i < 3; i++)
			d += (v[i] - e->shoulder[i]) * (v[i] - e->shoulder[i]);
		if (sqrt(d) > e->reach || fault_for(e, F_UNREACHABLE, cmd)) {
			logf_(e, "move refused: unreachable (%.1f mm from the shoulder, reach %.0f)", sqrt(d),
			      e->reach);
			return reply_er(e, seq, cmd, LC_LINK_UNREACHABLE);
		}
		if (e->qlen == QUEUE_MAX || fault_for(e, F_BUSY, cmd))
			return reply_er(e, seq, cmd, LC_LINK_BUSY);
		move *m = &e->queue[e->qlen++];
		memcpy(m->to, v, sizeof m->to);
		m->v = v[6];
		m->id = ++e->next_move_id;
		e->moves_accepted++;
		logf_(e, "move %d accepted: %.3f %.3f %.3f %.4f %.4f %.4f at %.3f mm/s", m->id, v[0], v[1],
		      v[2], v[3], v[4], v[5], v[6]);
		if (e->qlen == 1)
			start_segment(e, tnow);
		if (fault_for(e, F_ESTOP, cmd)) {
			/* halfway through this move (it is the only queued one in tests) */
			e->estop_at = tnow + 0.5 * seg_duration(e->pose, m);
			logf_(e, "fault: E-stop will engage halfway through move %d", m->id);
		}
		if (fault_for(e, F_MOTIONERR, cmd))
			e->motion_error_pending = 1;
		snprintf(b, sizeof b, "OK %d", m->id);
		return reply(e, seq, cmd, b);
	}
	case 3: /* WAIT */
		if (!arg_nums(t, v, 1) || v[0] <= 0 || v[0] > 3600)
			return reply_er(e, seq, cmd, LC_LINK_BADARG);
		e->wait_seq = seq;
		e->wait_t0 = tnow;
		e->wait_deadline = tnow + v[0];
		return finish_wait(e, tnow);
	case 4: { /* POSE */
		if (t->n != 1)
			return reply_er(e, seq, cmd, LC_LINK_BADARG);
		double p[6];
		interp(e, tnow, p);
		fault *f = fault_for(e, F_BAD_NUMBER, cmd);
		snprintf(b, sizeof b, "OK");
		if (f) {
			/* first field replaced, checksum valid: the daemon must refuse it */
			snprintf(b + 2, sizeof b - 2, " %s", f->text);
			put_nums(b, sizeof b, p + 1, 5, 2);
			logf_(e, "fault: POSE reply with x = '%s'", f->text);
		} else {
			put_nums(b, sizeof b, p, 6, 3);
		}
		return reply(e, seq, cmd, b);
	}
	case 5: { /* JNTS: an approximate TX60 inverse, for display only */
		if (t->n != 1)
			return reply_er(e, seq, cmd, LC_LINK_BADARG);
		double p[6], j[6];
		interp(e, tnow, p);
		double r = hypot(p[0], p[1]), z = p[2] - e->shoulder[2], a2 = 290, a3 = 310;
		double c3 = (r * r + z * z - a2 * a2 - a3 * a3) / (2 * a2 * a3);
		c3 = c3 > 1 ? 1 : c3 < -1 ? -1 : c3;
		j[0] = atan2(p[1], p[0]) * 180 / M_PI;
		j[2] = acos(c3) * 180 / M_PI;
		j[1] = 90 - (atan2(z, r) + atan2(a3 * sin(acos(c3)), a2 + a3 * c3)) * 180 / M_PI;
		j[3] = p[3], j[4] = p[4], j[5] = p[5];
		snprintf(b, sizeof b, "OK");
		put_nums(b, sizeof b, j, 6, 0);
		return reply(e, seq, cmd, b);
	}
	case 6: { /* DOUT */
		int n, val;
		if (t->n != 3 || !lc_link_parse_uint(t->s[1], t->len[1], 63, &n) ||
		    !lc_link_parse_uint(t->s[2], t->len[2], 1, &val))
			return reply_er(e, seq, cmd, LC_LINK_BADARG);
		e->dout_changed = e->dout[n] != val;
		e->dout[n] = val;
		logf_(e, "DOUT %d = %d (laser %s)", n, val, val ? "on" : "off");
		return reply(e, seq, cmd, "OK");
	}
	case 7: /* STOP */
		if (t->n != 1)
			return reply_er(e, seq, cmd, LC_LINK_BADARG);
		halt(e, tnow);
		e->estop_at = -1;
		logf_(e, "STOP received; arm halted at %.3f %.3f %.3f", e->pose[0], e->pose[1], e->pose[2]);
		return reply(e, seq, cmd, "OK");
	default:
		return reply_er(e, seq, cmd, LC_LINK_UNKNOWN);
	}
}

static void on_line(emu *e, const char *line, size_t len, double tnow)
{
	int seq, why;
	const char *body;
	size_t blen;
	logf_(e, "rx %s", line);
	if (lc_link_unframe(line, len, &seq, &body, &blen, &why) < 0) {
		logf_(e, why == LC_LINK_CKSUM ? "checksum error; not acted on" : "syntax error; discarded");
		return reply_er(e, 0, -1, why == LC_LINK_CKSUM ? LC_LINK_CKSUM : LC_LINK_SYNTAX);
	}
	lc_link_tokens t;
	if (seq == 0 || lc_link_split(body, blen, &t) < 0) {
		logf_(e, "syntax error; discarded");
		return reply_er(e, 0, -1, LC_LINK_SYNTAX);
	}
	if (seq == e->wait_seq) {
		logf_(e, "repeat of the pending WAIT $%d ignored", seq);
		return;
	}
	if (seq == e->cache_seq && e->cache_len) {
		logf_(e, "retry $%d %.*s answered from cache (not acted on)", seq, (int)t.len[0], t.s[0]);
		logf_(e, "tx %.*s", (int)e->cache_len - 1, e->cache);
		send_raw(e, e->cache, e->cache_len);
		return;
	}
	int cmd = cmd_index(t.s[0], t.len[0]);
	e->count_any++;
	if (cmd >= 0)
		e->count_cmd[cmd]++;
	fault *f;
	if ((f = fault_for(e, F_CORRUPT_REQ, cmd))) {
		logf_(e, "fault: request treated as corrupted in transit; checksum error; not acted on");
		/* a later copy of this request is new to us */
		e->count_any--;
		if (cmd >= 0)
			e->count_cmd[cmd]--;
		return reply_er(e, 0, cmd, LC_LINK_CKSUM);
	}
	if ((f = fault_for(e, F_DISCONNECT, cmd))) {
		if (e->is_tcp) {
			logf_(e, "fault: disconnecting on request $%d", seq);
			close_client(e, "fault");
		} else {
			double s = f->arg > 0 ? f->arg : 5.0;
			logf_(e, "fault: line silent for %.1f s from request $%d", s, seq);
			e->silent_until = tnow + s;
			e->wait_seq = 0;
			e->nlater = 0;
		}
		return;
	}
	do_request(e, seq, &t, tnow);
}

/* ---- io setup ---- */

/* --tcp HOST:PORT: HOST an IPv4 address or a name that resolves to one, PORT
 * 0..65535 (0: any free port, printed on stdout). Returns 0, 2 for a bad
 * argument (said on stderr) or 3 when it cannot listen. */
static int open_tcp(emu *e, const char *spec)
{
	char host[128];
	const char *colon = strrchr(spec, ':');
	if (!colon || colon == spec || colon - spec >= (long)sizeof host) {
		fprintf(stderr, "staubli-emu: --tcp '%s': expected HOST:PORT (e.g. 127.0.0.1:5653; "
			"port 0 = any free port)\n", spec);
		return 2;
	}
	snprintf(host, sizeof host, "%.*s", (int)(colon - spec), spec);
	char *end;
	long port = strtol(colon + 1, &end, 10);
	if (!colon[1] || *end || port < 0 || port > 65535) {
		fprintf(stderr, "staubli-emu: --tcp '%s': port '%s' is not a number 0..65535\n", spec,
			colon + 1);
		return 2;
	}
	struct sockaddr_in a = { .sin_family = AF_INET, .sin_port = htons((uint16_t)port) };
	if (inet_pton(AF_INET, host, &a.sin_addr) != 1) {
		struct addrinfo hints = { .ai_family = AF_INET, .ai_socktype = SOCK_STREAM }, *res = NULL;
		int gai = getaddrinfo(host, NULL, &hints, &res);
		if (gai || !res) {
			fprintf(stderr, "staubli-emu: --tcp '%s': host '%s': %s (give an IPv4 address or a "
				"name that resolves to one, e.g. 127.0.0.1)\n", spec, host,
				gai ? gai_strerror(gai) : "no address");
			return 2;
		}
		a.sin_addr = ((struct sockaddr_in *)res->ai_addr)->sin_addr;
		freeaddrinfo(res);
	}
	int fd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0), one = 1;
	if (fd < 0 || setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one) < 0 ||
	    bind(fd, (struct sockaddr *)&a, sizeof a) < 0 || listen(fd, 4) < 0) {
		fprintf(stderr, "staubli-emu: --tcp '%s': cannot listen: %s\n", spec, strerror(errno));
		if (fd >= 0)
			close(fd);
		return 3;
	}
	socklen_t al = sizeof a;
	getsockname(fd, (struct sockaddr *)&a, &al);
	printf("listening %s:%d\n", host, ntohs(a.sin_port));
	fflush(stdout);
	e->listen_fd = fd;
	e->is_tcp = 1;
	return 0;
}

static void make_raw(int fd, int baud)
{
	struct termios tio;
	if (tcgetattr(fd, &tio) < 0)
		return;
	cfmakeraw(&tio);
	tio.c_cflag |= CLOCAL | CREAD;
	speed_t sp = baud == 9600 ? B9600 : baud == 19200 ? B19200 : baud == 38400 ? B38400 :
		     baud == 57600 ? B57600 : baud == 230400 ? B230400 : B115200;
	cfsetispeed(&tio, sp);
	cfsetospeed(&tio, sp);
	tcsetattr(fd, TCSANOW, &tio);
}

/* A pty master; `label` "pty" or "monitor pty" starts the line naming it. */
static int make_pty(const char *link_path, int *slave, const char *label)
{
	int m = posix_openpt(O_RDWR | O_NOCTTY | O_CLOEXEC);
	if (m < 0 || grantpt(m) < 0 || unlockpt(m) < 0) {
		perror("staubli-emu: pty");
		return -1;
	}
	const char *name = ptsname(m);
	/* keep a slave open: the master reads EIO whenever no one holds it, and
	 * its termios start cooked (echo would bounce replies back as requests) */
	*slave = open(name, O_RDWR | O_NOCTTY | O_CLOEXEC);
	make_raw(*slave, 115200);
	if (link_path) {
		unlink(link_path);
		if (symlink(name, link_path) < 0)
			perror("staubli-emu: symlink");
	}
	printf("%s %s\n", label, name);
	fflush(stdout);
	return m;
}

static int open_pty(emu *e, const char *link_path)
{
	e->fd = make_pty(link_path, &e->pty_slave, "pty");
	return e->fd < 0 ? -1 : 0;
}

/* The read-only monitor port: answer each "S" line with the arm's state. */
static void on_monitor(emu *e, double t)
{
	char buf[64];
	ssize_t n = read(e->mon_fd, buf, sizeof buf);
	for (ssize_t i = 0; i < n; i++) {
		if (buf[i] != '\n' && buf[i] != '\r') {
			if (e->mon_len < sizeof e->mon_buf - 1)
				e->mon_buf[e->mon_len++] = buf[i];
			continue;
		}
		int ask = e->mon_len == 1 && e->mon_buf[0] == 'S';
		double seen;
		if (e->mon_len > 2 && e->mon_buf[0] == 'R' && e->mon_buf[1] == ' ') {
			e->mon_buf[e->mon_len] = 0;
			if (sscanf(e->mon_buf + 2, "%lf", &seen) == 1 && seen + e->t_start > e->world_t)
				e->world_t = seen + e->t_start;
		}
		e->mon_len = 0;
		if (!ask)
			continue;
		double p[6];
		interp(e, t, p);
		char out[160];
		int len = snprintf(out, sizeof out, "S %.4f %.6f %.6f %.6f %.6f %.6f %.6f %d %d\n",
				   t - e->t_start, p[0], p[1], p[2], p[3], p[4], p[5], e->dout[0],
				   !settled(e, t));
		if (write(e->mon_fd, out, (size_t)len) != len)
			logf_(e, "monitor: reply not written whole");
	}
}

static int open_serial(emu *e, const char *path, int baud)
{
	int fd = open(path, O_RDWR | O_NOCTTY | O_CLOEXEC);
	if (fd < 0) {
		perror(path);
		return -1;
	}
	make_raw(fd, baud);
	printf("serial %s\n", path);
	fflush(stdout);
	e->fd = fd;
	return 0;
}

static int parse_fault(emu *e, int kind, const char *spec)
{
	if (e->nfaults == MAX_FAULTS)
		return -1;
	fault *f = &e->faults[e->nfaults];
	memset(f, 0, sizeof *f);
	f->kind = kind;
	char buf[96];
	snprintf(buf, sizeof buf, "%s", spec);
	char *p = buf, *tok = strsep(&p, ":");
	if (tok && isalpha((unsigned char)tok[0])) {
		snprintf(f->cmd, sizeof f->cmd, "%s", tok);
		if (cmd_index(f->cmd, strlen(f->cmd)) < 0)
			return -1;
		tok = strsep(&p, ":");
	} else if (kind == F_ESTOP || kind == F_UNREACHABLE || kind == F_MOTIONERR || kind == F_BUSY) {
		snprintf(f->cmd, sizeof f->cmd, "MOVL");   /* "after N moves" */
	} else if (kind == F_BAD_NUMBER) {
		snprintf(f->cmd, sizeof f->cmd, "POSE");
	}
	if (!tok || (f->n = atoi(tok)) <= 0)
		return -1;
	if (p && *p) {
		if (kind == F_BAD_NUMBER)
			snprintf(f->text, sizeof f->text, "%s", p);
		else
			f->arg = atof(p);
	} else if (kind == F_BAD_NUMBER) {
		snprintf(f->text, sizeof f->text, "nan");
	}
	e->nfaults++;
	return 0;
}

static void usage(FILE *f)
{
	fputs("usage: staubli-emu (--tcp HOST:PORT | --serial PATH | --pty [--pty-link PATH])\n"
	      "  [--monitor-pty PATH] [--monitor-gate] [--dout-delay S] [--log FILE] [--reach MM] [--settle S] [--speed-limit MM_S] [--time-scale K]\n"
	      "  [--box XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX] [--home X,Y,Z,RX,RY,RZ] [--baud N]\n"
	      "  [--nopower] [--local] [--estop-now] [--proto N]\n"
	      "arm: shoulder 375 mm above the base; --reach 920 (default: a TX60L-like arm, the\n"
	      "  reach of config/sim.yaml; config/lasercald.yaml's plan stays within 590 mm);\n"
	      "  --settle 0.05 s; --speed-limit 1000 mm/s; --home 400,0,400,180,0,0\n"
	      "faults, SPEC = [CMD:]N[:ARG], N counting new requests (of CMD) from 1:\n"
	      "  --drop SPEC  --delay SPEC:SECS  --corrupt SPEC  --corrupt-request SPEC\n"
	      "  --garbage SPEC  --wrong-seq SPEC  --bad-number [POSE:]N:TEXT\n"
	      "  --disconnect SPEC[:SILENT_SECS]  --estop N  --unreachable N  --motion-error N\n"
	      "  --busy N   (the last four count MOVL requests)\n"
	      "exit: 0 on SIGTERM/SIGINT, 2 usage, 3 cannot listen or open the port\n", f);
}

/* A number within [lo, hi], the whole argument; 0, or -1 said on stderr. */
static int num_arg(const char *opt, const char *v, double lo, double hi, double *out)
{
	char *end;
	double x = v ? strtod(v, &end) : NAN;
	if (!v || end == v || *end || !isfinite(x) || x < lo || x > hi) {
		fprintf(stderr, "staubli-emu: %s needs a number in [%g, %g], got '%s'\n", opt, lo, hi,
			v ? v : "nothing");
		return -1;
	}
	*out = x;
	return 0;
}

int main(int argc, char **argv)
{
	static emu E;
	emu *e = &E;
	/* Defaults that fit the example configurations (their safety.reach is
	 * centred on a shoulder 375 mm above the base): a TX60L-like reach. */
	e->reach = 920;
	e->shoulder[2] = 375;
	e->settle_s = 0.05;
	e->speed_limit = 1000;
	e->power = 1;
	e->mode = 4;
	e->proto_reply = 1;
	e->seg_t1 = -1;
	e->estop_at = -1;
	e->fd = e->listen_fd = e->pty_slave = e->mon_fd = e->mon_slave = -1;
	e->log = stderr;
	e->t_start = now_s();
	e->world_t = -1e9;
	double home[6] = { 400, 0, 400, 180, 0, 0 };
	const char *tcp = NULL, *serial = NULL, *pty_link = NULL, *monitor_link = NULL;
	int pty = 0, baud = 115200;
	double num;
	lc_link_rx_init(&e->rx);
	for (int i = 1; i < argc; i++) {
		const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
		int k;
		for (k = 0; k < F_NKINDS; k++)
			if (a[0] == '-' && a[1] == '-' && !strcmp(a + 2, fault_opt[k]))
				break;
		/* options that take a number */
		static const struct { const char *opt; double lo, hi; } nums[] = {
			{ "--dout-delay", 0, 60 }, { "--baud", 50, 4000000 }, { "--reach", 1, 10000 },
			{ "--settle", 0, 60 }, { "--time-scale", 0.001, 10000 }, { "--speed-limit", 0.1, 100000 },
			{ "--proto", 0, 99 },
		};
		int ni = -1;
		for (size_t q = 0; q < sizeof nums / sizeof nums[0]; q++)
			if (!strcmp(a, nums[q].opt))
				ni = (int)q;
		if (k < F_NKINDS) {
			if (!v || parse_fault(e, k, v) < 0) {
				fprintf(stderr, "staubli-emu: bad fault spec for %s: '%s' (SPEC = [CMD:]N[:ARG])\n",
					a, v ? v : "nothing");
				return 2;
			}
			i++;
		} else if (ni >= 0) {
			if (num_arg(a, v, nums[ni].lo, nums[ni].hi, &num) < 0)
				return 2;
			i++;
			if (!strcmp(a, "--dout-delay")) e->dout_delay = num;
			else if (!strcmp(a, "--baud")) baud = (int)num;
			else if (!strcmp(a, "--reach")) e->reach = num;
			else if (!strcmp(a, "--settle")) e->settle_s = num;
			else if (!strcmp(a, "--time-scale")) time_scale = num;
			else if (!strcmp(a, "--speed-limit")) e->speed_limit = num;
			else e->proto_reply = (int)num;
		} else if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
			usage(stdout);
			return 0;
		} else if (!strcmp(a, "--tcp") && v) tcp = v, i++;
		else if (!strcmp(a, "--serial") && v) serial = v, i++;
		else if (!strcmp(a, "--pty")) pty = 1;
		else if (!strcmp(a, "--pty-link") && v) pty_link = v, i++;
		else if (!strcmp(a, "--monitor-pty") && v) monitor_link = v, i++;
		else if (!strcmp(a, "--monitor-gate")) e->gate = 1;
		else if (!strcmp(a, "--log") && v) {
			if (!(e->log = fopen(v, "a"))) {
				fprintf(stderr, "staubli-emu: --log %s: %s\n", v, strerror(errno));
				return 2;
			}
			i++;
		} else if (!strcmp(a, "--box") && v) {
			char tail;
			if (sscanf(v, "%lf,%lf,%lf,%lf,%lf,%lf%c", &e->box[0], &e->box[1], &e->box[2], &e->box[3],
				   &e->box[4], &e->box[5], &tail) != 6) {
				fprintf(stderr, "staubli-emu: --box needs XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX (mm), got '%s'\n", v);
				return 2;
			}
			e->have_box = 1, i++;
		} else if (!strcmp(a, "--home") && v) {
			char tail;
			if (sscanf(v, "%lf,%lf,%lf,%lf,%lf,%lf%c", &home[0], &home[1], &home[2], &home[3],
				   &home[4], &home[5], &tail) != 6) {
				fprintf(stderr, "staubli-emu: --home needs X,Y,Z,RX,RY,RZ (mm, deg), got '%s'\n", v);
				return 2;
			}
			i++;
		} else if (!strcmp(a, "--nopower")) e->power = 0;
		else if (!strcmp(a, "--local")) e->mode = 3;
		else if (!strcmp(a, "--estop-now")) e->estop = 1, e->power = 0;
		else {
			static const char *const valued[] = { "--tcp", "--serial", "--pty-link", "--monitor-pty",
							      "--log", "--box", "--home", NULL };
			int needs = 0;
			for (const char *const *q = valued; *q; q++)
				needs |= !strcmp(a, *q);
			if (needs)
				fprintf(stderr, "staubli-emu: %s needs a value (--help)\n", a);
			else
				fprintf(stderr, "staubli-emu: unknown option '%s' (--help)\n", a);
			return 2;
		}
	}
	memcpy(e->pose, home, sizeof home);
	if (!!tcp + !!serial + pty != 1) {
		fprintf(stderr, "staubli-emu: give one of --tcp HOST:PORT, --serial PATH, --pty\n");
		usage(stderr);
		return 2;
	}
	signal(SIGPIPE, SIG_IGN);
	struct sigaction sa = { .sa_handler = on_signal };
	sigaction(SIGTERM, &sa, NULL);
	sigaction(SIGINT, &sa, NULL);
	if (e->gate && !monitor_link) {
		fprintf(stderr, "staubli-emu: --monitor-gate needs --monitor-pty PATH\n");
		return 2;
	}
	int orc;
	if (tcp && (orc = open_tcp(e, tcp)) != 0)
		return orc;
	if ((pty && open_pty(e, pty_link) < 0) || (serial && open_serial(e, serial, baud) < 0))
		return 3;
	if (monitor_link && (e->mon_fd = make_pty(monitor_link, &e->mon_slave, "monitor pty")) < 0)
		return 3;
	logf_(e, "staubli-emu %s ready: reach %.0f mm, settle %.3f s, speed limit %.0f mm/s%s", LC_VERSION,
	      e->reach, e->settle_s, e->speed_limit, e->have_box ? ", workspace box" : "");
	/* the log's times are seconds since t_start: tests compare them with their
	 * own clock (bash's $EPOCHREALTIME) through these */
	struct timespec rt;
	clock_gettime(CLOCK_REALTIME, &rt);
	double mono = now_s();
	logf_(e, "clock: at %.6f CLOCK_MONOTONIC %.6f s, CLOCK_REALTIME %.6f s", mono - e->t_start, mono,
	      (double)rt.tv_sec + rt.tv_nsec * 1e-9);

	while (!quit) {
		double t = now_s();
		advance(e, t);
		if (e->gated_len && (e->world_t >= e->gated_t || t >= e->gated_t + 0.9)) {
			logf_(e, "output change confirmed after %.3f s%s", t - e->gated_t,
			      e->world_t >= e->gated_t ? "" : " (the world did not show it in time)");
			logf_(e, "tx %.*s", (int)e->gated_len - 1, e->gated);
			send_raw(e, e->gated, e->gated_len);
			e->gated_len = 0;
		}
		if (e->wait_seq)
			finish_wait(e, t);
		for (int i = 0; i < e->nlater;) {
			if (e->later[i].due <= t) {
				logf_(e, "tx (delayed) %.*s", (int)e->later[i].len - 1, e->later[i].bytes);
				send_raw(e, e->later[i].bytes, e->later[i].len);
				e->later[i] = e->later[--e->nlater];
			} else {
				i++;
			}
		}
		/* sleep until the next thing that can happen by itself */
		double next = t + 1.0;
		if (e->qlen && e->seg_t1 > 0)
			next = fmin(next, e->seg_t1);
		if (e->estop_at >= 0)
			next = fmin(next, e->estop_at);
		if (e->wait_seq)
			next = fmin(next, fmin(e->wait_deadline, fmax(e->settle_end, e->gate ? t + 0.01 : t)));
		if (e->gated_len)
			next = fmin(next, e->gated_t + 0.9);
		for (int i = 0; i < e->nlater; i++)
			next = fmin(next, e->later[i].due);
		int timeout = (int)ceil(fmax(0, next - t) * 1000.0);
		struct pollfd pf[2] = { { .fd = e->fd >= 0 ? e->fd : e->listen_fd, .events = POLLIN },
					{ .fd = e->mon_fd, .events = POLLIN } };
		int r = poll(pf, e->mon_fd >= 0 ? 2 : 1, timeout);
		if (r <= 0)
			continue;
		if (e->mon_fd >= 0 && (pf[1].revents & POLLIN))
			on_monitor(e, now_s());
		if (!(pf[0].revents & (POLLIN | POLLHUP | POLLERR)))
			continue;
		if (e->fd < 0) {
			int c = accept4(e->listen_fd, NULL, NULL, SOCK_CLOEXEC);
			if (c >= 0) {
				int one = 1;
				setsockopt(c, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
				e->fd = c;
				lc_link_rx_init(&e->rx);
				logf_(e, "client connected");
			}
			continue;
		}
		char buf[512];
		ssize_t n = read(e->fd, buf, sizeof buf);
		if (n <= 0) {
			if (n < 0 && (errno == EINTR || errno == EAGAIN))
				continue;
			if (e->is_tcp) {
				close_client(e, n == 0 ? "closed by the client" : strerror(errno));
			} else {
				/* pty with no client: wait for one instead of spinning */
				struct timespec ts = { 0, 20 * 1000 * 1000 };
				nanosleep(&ts, NULL);
			}
			continue;
		}
		t = now_s();
		if (t < e->silent_until)
			continue;
		size_t off = 0;
		while (off < (size_t)n && e->fd >= 0) {
			int ev;
			off += lc_link_rx_feed(&e->rx, buf + off, (size_t)n - off, &ev);
			if (ev == LC_RX_OVERLONG) {
				logf_(e, "overlong line discarded");
				reply_er(e, 0, -1, LC_LINK_SYNTAX);
			} else if (ev == LC_RX_LINE) {
				on_line(e, e->rx.buf, e->rx.len, t);
			}
		}
	}
	logf_(e, "exiting; %d moves accepted", e->moves_accepted);
	return 0;
}
