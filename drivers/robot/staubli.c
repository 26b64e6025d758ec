/* The `staubli` robot driver: a Staubli CS8/CS9-class controller running the
 * VAL3 server of drivers/robot/val3, over TCP or a serial line, speaking
 * robot link protocol v1. Every number is checked before it is sent; a link
 * lost while the arm may be moving is never papered over by a resend: the
 * driver reconnects only to send STOP and switch the laser off, then fails. */
#include "lasercal/clock.h"
#include "lasercal/link.h"
#include "lasercal/log.h"
#include "lasercal/options.h"

#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct staubli {
	lc_link *link;
	lc_link_config cfg;
	int laser_output;
	double max_speed;
	atomic_int in_motion;          /* a MOVL may be executing */
	/* stop() from another thread (lasercal/driver.h): the link is used by
	 * one request at a time under `lock`; while a stop waits for it every
	 * other request is refused, and once stopped, MOVL and laser on are. */
	pthread_mutex_t lock;
	atomic_int stopping;           /* stop() calls waiting to send STOP */
	atomic_int stopped;
	atomic_uint stops;             /* stop() calls so far: a wait that sees it change was cut */
	char where[300];
} staubli;

#define MAX_MM 10000.0
/* WAIT is sent in slices this long (s): a stop waits at most for one. The
 * controller answers a slice at once when the arm settles within it. */
#define WAIT_SLICE_S 0.02

/* ---- options ---- */

static int parse_timeouts(lc_yaml_doc *d, yaml_node_t *map, lc_link_config *c, lc_diag *diag)
{
	LC_TRY(lc_yaml_check_map(d, map, "staubli: key 'timeouts'", diag));
	for (yaml_node_pair_t *p = map->data.mapping.pairs.start; p < map->data.mapping.pairs.top; p++) {
		yaml_node_t *k = yaml_document_get_node(&d->doc, p->key);
		yaml_node_t *v = yaml_document_get_node(&d->doc, p->value);
		const char *key = k && k->type == YAML_SCALAR_NODE ? (const char *)k->data.scalar.value : "";
		char ctx[96];
		snprintf(ctx, sizeof ctx, "staubli: key 'timeouts.%.40s'", key);
		if (!strcmp(key, "reply"))
			LC_TRY(lc_opt_double(d, v, ctx, 0.01, 60, &c->reply_timeout_s, diag));
		else if (!strcmp(key, "retries"))
			LC_TRY(lc_opt_int(d, v, ctx, 0, 10, &c->retries, diag));
		else if (!strcmp(key, "reconnect"))
			LC_TRY(lc_opt_double(d, v, ctx, 0, 600, &c->reconnect_s, diag));
		else if (!strcmp(key, "connect"))
			LC_TRY(lc_opt_double(d, v, ctx, 0.01, 60, &c->transport.connect_timeout_s, diag));
		else
			return lc_yaml_fail(d, k, "staubli: key 'timeouts'", diag,
					    "unknown key '%.40s' (reply, retries, reconnect, connect)", key);
	}
	return 0;
}

/* The one parser of the driver's options node (NULL: all defaults), for
 * open and check_options alike: the transport's keys go to the transport
 * (lc_transport_options_parse), the rest are the driver's own. */
static int parse_options(lc_yaml_doc *d, yaml_node_t *map, staubli *s, lc_diag *diag)
{
	lc_link_config *c = &s->cfg;
	lc_link_config_default(c);
	s->laser_output = 0;
	s->max_speed = 250.0;
	if (!map)
		return 0;
	LC_TRY(lc_transport_options_parse(d, map, "staubli", &c->transport, diag));
	for (yaml_node_pair_t *p = map->data.mapping.pairs.start; p < map->data.mapping.pairs.top; p++) {
		yaml_node_t *k = yaml_document_get_node(&d->doc, p->key);
		yaml_node_t *v = yaml_document_get_node(&d->doc, p->value);
		const char *key = k && k->type == YAML_SCALAR_NODE ? (const char *)k->data.scalar.value : "";
		char ctx[96];
		snprintf(ctx, sizeof ctx, "staubli: key '%.40s'", key);
		if (lc_transport_is_key(key)) {
			continue;
		} else if (!strcmp(key, "timeouts")) {
			LC_TRY(parse_timeouts(d, v, c, diag));
		} else if (!strcmp(key, "laser_output")) {
			LC_TRY(lc_opt_int(d, v, ctx, 0, 63, &s->laser_output, diag));
		} else if (!strcmp(key, "max_speed")) {
			LC_TRY(lc_opt_double(d, v, ctx, 0.1, 2000, &s->max_speed, diag));
		} else {
			return lc_yaml_fail(d, k, "staubli options", diag,
					    "unknown key '%.40s' (transport, host, port, keepalive, device, "
					    "baud, parity, stopbits, flow, timeouts, laser_output, max_speed)",
					    key);
		}
	}
	return 0;
}

/* --check-config: the same parser, into a scratch state; nothing connects. */
static int st_check_options(const lc_driver_env *env, lc_diag *diag)
{
	staubli scratch;
	memset(&scratch, 0, sizeof scratch);
	int rc = parse_options(env ? env->doc : NULL, env ? env->options : NULL, &scratch, diag);
	return rc == LC_EDATA ? LC_EINVAL : rc;
}

/* ---- requests ---- */

enum req_kind {
	REQ_PLAIN,   /* refused while a stop waits for the link */
	REQ_MOTION,  /* MOVL, laser on: also refused once stopped */
};

/* One request on the link, under the lock. */
static int request(staubli *s, const char *body, double extra_s, int flags, int kind, lc_link_reply *r,
		   lc_diag *diag)
{
	pthread_mutex_lock(&s->lock);
	int rc;
	if (atomic_load(&s->stopping) || (kind == REQ_MOTION && atomic_load(&s->stopped)))
		rc = lc_fail(diag, LC_EABORTED, "staubli %s: stopped on request", s->where);
	else
		rc = lc_link_request(s->link, body, extra_s, flags, r, diag);
	pthread_mutex_unlock(&s->lock);
	return rc;
}

/* Best effort: STOP, laser off; on a dead link only when reconnecting works.
 * Both under one hold of the lock: nothing gets between them. t (may be
 * NULL): CLOCK_MONOTONIC when the lock was had (STOP goes out) and when
 * STOP's reply came (its round trip), for the log. */
static int stop_and_laser_off(staubli *s, int reconnect, double t[2], lc_diag *diag)
{
	lc_link_reply r;
	char body[32];
	int rc = 0, rc2;
	pthread_mutex_lock(&s->lock);
	if (t)
		t[0] = lc_monotonic_s();
	if (!lc_link_is_up(s->link)) {
		if (!reconnect)
			rc = LC_ELINK; /* the link is down: nothing to send on */
		else
			rc = lc_link_reconnect(s->link, diag);
	}
	if (rc == 0) {
		rc = lc_link_request(s->link, "STOP", 0, 0, &r, diag);
		if (t)
			t[1] = lc_monotonic_s();
		snprintf(body, sizeof body, "DOUT %d 0", s->laser_output);
		rc2 = lc_link_request(s->link, body, 0, 0, &r, diag);
		atomic_store(&s->in_motion, 0);
		if (rc == 0)
			rc = rc2;
	}
	pthread_mutex_unlock(&s->lock);
	return rc;
}

/* A request that may touch motion: never resent after a reconnect. */
static int motion_request(staubli *s, const char *body, double extra_s, int kind, lc_link_reply *r,
			  lc_diag *diag)
{
	int rc = request(s, body, extra_s, atomic_load(&s->in_motion) ? 0 : LC_LINK_REPLAY, kind, r, diag);
	if (rc != LC_ELINK || !atomic_load(&s->in_motion))
		return rc;
	char why[sizeof diag->msg];
	snprintf(why, sizeof why, "%s", diag ? diag->msg : "link down");
	lc_diag d2 = { { 0 } };
	if (stop_and_laser_off(s, 1, NULL, &d2) == 0)
		return lc_fail(diag, LC_ELINK, "%s; lost during motion: reconnected, arm stopped, laser off",
			       why);
	return lc_fail(diag, LC_ELINK, "%s; lost during motion, could not stop the arm: %s", why,
		       d2.msg);
}

static int er_fail(staubli *s, const lc_link_reply *r, const char *what, lc_diag *diag)
{
	int rc = LC_ELINK;
	switch (r->code) {
	case LC_LINK_UNREACHABLE:
	case LC_LINK_WORKSPACE:
	case LC_LINK_BADARG: rc = LC_EINVAL; break;
	case LC_LINK_TIMEOUT: rc = LC_ETIMEOUT; break;
	default: break;
	}
	/* what to change: the plan passed safety.reach and safety.box, so for a
	 * pose the arm refuses they are wider than the arm's real workspace */
	const char *hint = r->code == LC_LINK_ESTOP ? " (emergency stop)" :
			   r->code == LC_LINK_NOPOWER ? " (arm power off)" :
			   r->code == LC_LINK_NOTREMOTE ? " (pendant not in remote mode)" :
			   r->code == LC_LINK_UNREACHABLE ?
				   " (the arm cannot reach this pose: set safety.reach to the arm's "
				   "real reach, so that --check-config finds such poses, or put the "
				   "working planes nearer the arm)" :
			   r->code == LC_LINK_WORKSPACE ?
				   " (outside the controller's workspace limits: make safety.box fit "
				   "inside them, or widen them on the controller)" : "";
	return lc_fail(diag, rc, "staubli %s: %s refused: %d %s%s", s->where, what, r->code,
		       lc_link_code_word(r->code), hint);
}

static int check_stat(staubli *s, lc_diag *diag)
{
	lc_link_reply r;
	LC_TRY(request(s, "STAT", 0, LC_LINK_REPLAY, REQ_PLAIN, &r, diag));
	if (!r.ok)
		return er_fail(s, &r, "STAT", diag);
	int v[6];
	if (r.data.n != 6)
		return lc_fail(diag, LC_EDATA, "staubli %s: malformed STAT reply '%s'", s->where, r.line);
	for (int i = 0; i < 6; i++)
		if (!lc_link_parse_uint(r.data.s[i], r.data.len[i], 99, &v[i]))
			return lc_fail(diag, LC_EDATA, "staubli %s: malformed STAT reply '%s'", s->where,
				       r.line);
	if (v[1])
		return lc_fail(diag, LC_ELINK, "staubli %s: emergency stop engaged", s->where);
	if (!v[0])
		return lc_fail(diag, LC_ELINK, "staubli %s: arm power is off (enable it on the pendant)",
			       s->where);
	if (v[2] != 4)
		return lc_fail(diag, LC_ELINK, "staubli %s: controller not in remote mode (mode %d)",
			       s->where, v[2]);
	return 0;
}

/* ---- ops ---- */

static void st_close(void *state)
{
	staubli *s = state;
	if (!s)
		return;
	if (s->link) {
		const lc_link_stats *k = lc_link_get_stats(s->link);
		LC_LOG(LC_LOG_INFO,
		       "staubli %s: link: %lu requests, %lu retries, %lu timeouts, %lu bad checksums, "
		       "%lu unparseable, %lu stale replies, %lu overlong lines, %lu bytes dropped, "
		       "%lu reconnects",
		       s->where, k->requests, k->retries, k->timeouts, k->cksum_errors, k->syntax_errors,
		       k->stale_replies, k->overlong_lines, k->dropped_bytes, k->reconnects);
	}
	lc_link_close(s->link);
	pthread_mutex_destroy(&s->lock);
	free(s);
}

static int st_open(const lc_driver_env *env, void **state, lc_diag *diag)
{
	staubli *s = calloc(1, sizeof *s);
	if (!s)
		return lc_fail(diag, LC_ENOMEM, "staubli: out of memory");
	int rc = parse_options(env ? env->doc : NULL, env ? env->options : NULL, s, diag);
	if (rc < 0) {
		free(s);
		return rc == LC_EDATA ? LC_EINVAL : rc;
	}
	pthread_mutex_init(&s->lock, NULL);
	lc_transport_describe(&s->cfg.transport, s->where, sizeof s->where);
	rc = lc_link_open(&s->cfg, &s->link, diag);
	if (rc < 0) {
		pthread_mutex_destroy(&s->lock);
		free(s);
		return rc;
	}
	char body[32];
	lc_link_reply r;
	snprintf(body, sizeof body, "DOUT %d 0", s->laser_output);
	if ((rc = check_stat(s, diag)) < 0 || (rc = request(s, body, 0, LC_LINK_REPLAY, REQ_PLAIN, &r, diag)) < 0 ||
	    (!r.ok && (rc = er_fail(s, &r, "DOUT", diag)) < 0)) {
		st_close(s);
		return rc;
	}
	LC_LOG(LC_LOG_INFO, "staubli %s: %s, laser on output %d", s->where, lc_link_server(s->link),
	       s->laser_output);
	*state = s;
	return 0;
}

static int st_move(void *state, const lc_rigid *pose, double speed, lc_diag *diag)
{
	staubli *s = state;
	double p[6];
	if (lc_staubli_from_rigid(pose, p) < 0)
		return lc_fail(diag, LC_EINVAL, "staubli: move target is not a finite rigid transform");
	for (int i = 0; i < 3; i++)
		if (fabs(p[i]) > MAX_MM)
			return lc_fail(diag, LC_EINVAL, "staubli: move target %c = %g mm out of range",
				       "xyz"[i], p[i]);
	if (!isfinite(speed) || speed <= 0 || speed > s->max_speed)
		return lc_fail(diag, LC_EINVAL, "staubli: speed %g mm/s outside (0, %g]", speed,
			       s->max_speed);
	char body[LC_LINK_LINE_MAX + 1] = "MOVL";
	for (int i = 0; i < 6; i++)
		LC_TRY(lc_link_put_num(body, sizeof body, p[i],
				       i < 3 ? LC_LINK_MM_DECIMALS : LC_LINK_DEG_DECIMALS));
	LC_TRY(lc_link_put_num(body, sizeof body, speed, LC_LINK_MM_DECIMALS));
	lc_link_reply r;
	if (atomic_load(&s->stopped))
		return lc_fail(diag, LC_EABORTED, "staubli %s: stopped on request; no more moves", s->where);
	/* from here the arm may move, even if no reply ever comes */
	int was = atomic_exchange(&s->in_motion, 1);
	int rc = motion_request(s, body, 0, REQ_MOTION, &r, diag);
	if (rc == LC_EABORTED)
		atomic_store(&s->in_motion, was);
	if (rc < 0)
		return rc;
	if (!r.ok) {
		atomic_store(&s->in_motion, was);
		char what[128];
		snprintf(what, sizeof what, "MOVL to %.1f,%.1f,%.1f,%.2f,%.2f,%.2f", p[0], p[1], p[2],
			 p[3], p[4], p[5]);
		return er_fail(s, &r, what, diag);
	}
	return 0;
}

static int st_wait(void *state, double timeout_s, lc_diag *diag)
{
	staubli *s = state;
	if (!isfinite(timeout_s) || timeout_s <= 0 || timeout_s > 3600)
		return lc_fail(diag, LC_EINVAL, "staubli: settle timeout %g s outside (0, 3600]", timeout_s);
	/* In slices: the controller cannot take a STOP while it works on a WAIT,
	 * so a stop() waits for the slice in flight, and this loop ends. */
	const unsigned stops = atomic_load(&s->stops);
	const double t_end = lc_monotonic_s() + timeout_s;
	for (;;) {
		if (atomic_load(&s->stops) != stops)
			return lc_fail(diag, LC_EABORTED, "staubli %s: stopped while the arm was moving", s->where);
		/* the last slice goes out at the deadline: a slice whose reply
		 * came late (a retry answered from the controller's cache) does
		 * not make an arm that has settled meanwhile time out */
		double left = t_end - lc_monotonic_s();
		double slice = fmax(fmin(left, WAIT_SLICE_S), 0.001);
		char body[32] = "WAIT";
		LC_TRY(lc_link_put_num(body, sizeof body, slice, 3));
		lc_link_reply r;
		LC_TRY(motion_request(s, body, slice, REQ_PLAIN, &r, diag));
		if (r.ok) {
			atomic_store(&s->in_motion, 0);
			return 0;
		}
		if (r.code != LC_LINK_TIMEOUT || left <= slice)
			return er_fail(s, &r, "WAIT", diag);
	}
}

static int st_read_pose(void *state, lc_rigid *pose, lc_diag *diag)
{
	staubli *s = state;
	lc_link_reply r;
	LC_TRY(motion_request(s, "POSE", 0, REQ_PLAIN, &r, diag));
	if (!r.ok)
		return er_fail(s, &r, "POSE", diag);
	double p[6];
	if (r.data.n != 6)
		return lc_fail(diag, LC_EDATA, "staubli %s: POSE reply '%s' has %d fields, not 6",
			       s->where, r.line, r.data.n);
	for (int i = 0; i < 6; i++)
		LC_TRY(lc_link_reply_num(&r, i, i < 3 ? -MAX_MM : -360, i < 3 ? MAX_MM : 360, &p[i], diag));
	lc_staubli_to_rigid(p, pose);
	return 0;
}

static int st_laser(void *state, int on, lc_diag *diag)
{
	staubli *s = state;
	char body[32];
	snprintf(body, sizeof body, "DOUT %d %d", s->laser_output, on ? 1 : 0);
	lc_link_reply r;
	LC_TRY(motion_request(s, body, 0, on ? REQ_MOTION : REQ_PLAIN, &r, diag));
	return r.ok ? 0 : er_fail(s, &r, "DOUT", diag);
}

static int st_stop(void *state)
{
	staubli *s = state;
	if (!s || !s->link)
		return LC_ELINK;
	/* every other request is refused from here until STOP is out */
	atomic_store(&s->stopped, 1);
	atomic_fetch_add(&s->stops, 1);
	atomic_fetch_add(&s->stopping, 1);
	lc_diag d = { { 0 } };
	double t0 = lc_monotonic_s(), t[2] = { t0, t0 };
	int rc = stop_and_laser_off(s, 0, t, &d);
	atomic_fetch_sub(&s->stopping, 1);
	if (rc < 0)
		LC_LOG(LC_LOG_WARN, "staubli %s: stop: %s", s->where, d.msg[0] ? d.msg : "link down");
	else /* the latency a stop adds: the request in flight, then STOP's round trip */
		LC_LOG(LC_LOG_INFO, "staubli %s: STOP sent %.1f ms after the stop (after the request in flight), "
		       "confirmed in %.1f ms (the link's round trip)", s->where, 1e3 * (t[0] - t0), 1e3 * (t[1] - t[0]));
	return rc;
}

const lc_robot_ops lc_robot_staubli = {
	.name = "staubli",
	.open = st_open,
	.move = st_move,
	.wait_settled = st_wait,
	.read_pose = st_read_pose,
	.laser = st_laser,
	.stop = st_stop,
	.close = st_close,
	.check_options = st_check_options,
};
