/* Robot link protocol, version 1 (doc/protocol.md): the codec both ends use
 * (Fletcher-16 framing, line assembly with resync on '$', strict numbers),
 * the Staubli pose convention, and the daemon-side request/reply engine
 * (sequence numbers, per-request timeouts, retries with the same sequence
 * number, reconnect with back-off, HELO check).
 *
 * Details the protocol text leaves open, fixed here for both ends:
 * - "at most 96 bytes" counts the line from '$' through the '\r'.
 * - Fields are separated by exactly one space; seq and integers have no
 *   leading zeros; numbers are -?digits[.digits] (no exponent, NaN or inf).
 * - STAT: OK <power 0|1> <estop 0|1> <mode> <settled 0|1> <queue-empty 0|1>
 *   <last-error>, mode as VAL3 workingMode(): 0 invalid, 1 manual, 2 test,
 *   3 local, 4 remote; last-error is 0 or the code of the last ER reply.
 * - A '$' inside a line abandons the partial line without a reply. */
#ifndef LASERCAL_LINK_H
#define LASERCAL_LINK_H

#include <stddef.h>

#include "lasercal/common.h"
#include "lasercal/driver.h"
#include "lasercal/model.h"
#include "lasercal/transport.h"

#ifdef __cplusplus
extern "C" {
#endif

#define LC_LINK_PROTO 1
#define LC_LINK_LINE_MAX 96      /* bytes, '$' through '\r' */
#define LC_LINK_SEQ_MAX 9999
#define LC_LINK_MAX_TOKENS 16

/* Protocol error codes (ER <code> <WORD>). */
enum lc_link_code {
	LC_LINK_CKSUM = 10,
	LC_LINK_SYNTAX = 11,
	LC_LINK_BADARG = 12,
	LC_LINK_UNKNOWN = 13,
	LC_LINK_NOPOWER = 20,
	LC_LINK_ESTOP = 21,
	LC_LINK_NOTREMOTE = 22,
	LC_LINK_UNREACHABLE = 23,
	LC_LINK_WORKSPACE = 24,
	LC_LINK_TIMEOUT = 30,
	LC_LINK_MOTIONERR = 31,
	LC_LINK_BUSY = 40,
};
/* "CKSUM" for 10 ...; NULL for a code the protocol does not define. */
const char *lc_link_code_word(int code);

/* ---- codec ---- */

/* Fletcher-16 as the protocol defines it: sum2 * 256 + sum1 (0..65278). */
unsigned lc_link_fletcher16(const void *buf, size_t n);
/* Write "$<seq> <body>*<ck>\r" (NUL-terminated) into out; returns its
 * length, or LC_EINVAL when seq is outside 0..9999, the body is empty or
 * holds a byte outside printable ASCII or one of '$' '*', or the line would
 * exceed LC_LINK_LINE_MAX. */
int lc_link_frame(char out[LC_LINK_LINE_MAX + 1], int seq, const char *body);

/* Check one received line (from '$' up to but excluding '\r'). On success
 * returns 0 with *seq and the body (between "$<seq> " and '*'). Otherwise
 * LC_EDATA with *why = LC_LINK_CKSUM (well framed, wrong checksum) or
 * LC_LINK_SYNTAX (anything else). */
int lc_link_unframe(const char *line, size_t len, int *seq, const char **body, size_t *body_len,
		    int *why);

/* Line assembly: bytes before '$' are dropped; '$' starts a line (also in the
 * middle of one, abandoning it); '\r' ends it; a line growing past the limit
 * is reported once as overlong and skipped up to the next '\r' or '$'. */
enum lc_link_rx_event { LC_RX_NONE = 0, LC_RX_LINE = 1, LC_RX_OVERLONG = 2 };
typedef struct lc_link_rx {
	char buf[LC_LINK_LINE_MAX + 1];
	size_t len;
	int state;                  /* 0 hunting for '$', 1 in a line, 2 skipping overlong */
	unsigned long dropped;      /* bytes dropped outside lines (not counting "\n") */
	unsigned long abandoned;    /* partial lines cut off by a '$' */
	unsigned long overlong;
} lc_link_rx;
void lc_link_rx_init(lc_link_rx *rx);
/* Consume bytes from p up to the first event; returns how many were used.
 * After LC_RX_LINE, rx->buf[0..rx->len) is the line (NUL-terminated). */
size_t lc_link_rx_feed(lc_link_rx *rx, const char *p, size_t n, int *event);

/* Space-separated fields of a body (exactly one space between fields). */
typedef struct lc_link_tokens {
	int n;
	const char *s[LC_LINK_MAX_TOKENS];
	size_t len[LC_LINK_MAX_TOKENS];
} lc_link_tokens;
/* LC_EDATA on empty fields or more than LC_LINK_MAX_TOKENS. */
int lc_link_split(const char *body, size_t len, lc_link_tokens *t);
/* Whether token i equals word. */
int lc_link_tok_is(const lc_link_tokens *t, int i, const char *word);

/* -?digits[.digits]: finite by construction; 1 on success, 0 otherwise. */
int lc_link_parse_num(const char *s, size_t len, double *out);
/* digits without leading zeros, 0..max; 1 on success. */
int lc_link_parse_uint(const char *s, size_t len, int max, int *out);
/* Append " <v>" with `decimals` decimals to buf (NUL-terminated, cap bytes);
 * LC_EINVAL for NaN, inf, |v| >= 1e6 or no room. -0 is written as 0. */
int lc_link_put_num(char *buf, size_t cap, double v, int decimals);
#define LC_LINK_MM_DECIMALS 3
#define LC_LINK_DEG_DECIMALS 4

/* A parsed reply body: "OK[ data...]" or "ER <code> <WORD>". */
typedef struct lc_link_reply {
	int seq;
	int ok;           /* 1 OK, 0 ER */
	int code;         /* ER code, 0 for OK */
	char line[LC_LINK_LINE_MAX + 1];  /* the whole line, for messages */
	lc_link_tokens data;              /* fields after OK (into line) */
} lc_link_reply;
/* Parse the body of a reply into r (r->line must already hold the line and
 * body point into it). LC_EDATA when it is neither form. */
int lc_link_parse_reply(const char *body, size_t len, lc_link_reply *r);
/* Data field i as a number within [lo, hi]; LC_EDATA naming the field. */
int lc_link_reply_num(const lc_link_reply *r, int i, double lo, double hi, double *out,
		      lc_diag *diag);

/* ---- Staubli pose convention ---- */

/* x y z rx ry rz (mm, deg) -> T = Trans(x,y,z) Rx(rx) Ry(ry) Rz(rz). */
void lc_staubli_to_rigid(const double xyzrpy[6], lc_rigid *T);
/* The inverse, angles in (-180, 180], ry in [-90, 90]; at ry = +-90 rx is 0.
 * LC_EINVAL when T is not finite or R is not a rotation (1e-6). */
int lc_staubli_from_rigid(const lc_rigid *T, double xyzrpy[6]);

/* ---- daemon side: the request/reply engine ---- */

typedef struct lc_link_config {
	lc_transport_config transport;
	double reply_timeout_s;   /* per reply; protocol: 1 s */
	int retries;              /* retries with the same seq; protocol: 3 */
	double reconnect_s;       /* time allowed for reconnecting; 0 = never */
	double backoff_min_s, backoff_max_s;
} lc_link_config;
void lc_link_config_default(lc_link_config *cfg);

typedef struct lc_link_stats {
	unsigned long requests, retries, timeouts, cksum_errors, syntax_errors, stale_replies,
		overlong_lines, dropped_bytes, reconnects, bytes_out, bytes_in;
} lc_link_stats;

typedef struct lc_link lc_link;

/* Connect and check HELO (protocol 1). LC_ELINK/LC_ETIMEOUT naming the peer. */
int lc_link_open(const lc_link_config *cfg, lc_link **out, lc_diag *diag);
void lc_link_close(lc_link *l);

/* The request may be sent again (with a new seq) after a reconnect: it has
 * no effect that doubling would change (POSE, STAT, DOUT, STOP, HELO). */
#define LC_LINK_REPLAY 1
/* Send body ("MOVL 1.000 ..."), wait for the matching reply (reply timeout +
 * extra_s), retrying with the same seq. 0 with *reply (OK or ER); LC_ELINK when
 * the link is down (after reconnecting for a LC_LINK_REPLAY request, the
 * request is sent once more); LC_EDATA for a well-framed but malformed reply. */
int lc_link_request(lc_link *l, const char *body, double extra_s, int flags, lc_link_reply *reply,
		    lc_diag *diag);
/* Whether the link is up (the last exchange did not declare it down). */
int lc_link_is_up(const lc_link *l);
/* Reopen the transport with back-off and redo HELO, within cfg.reconnect_s. */
int lc_link_reconnect(lc_link *l, lc_diag *diag);
/* Frame and write body without waiting for a reply (signal path). */
int lc_link_send_nowait(lc_link *l, const char *body);
const lc_link_stats *lc_link_get_stats(const lc_link *l);
/* "<server-version> <arm>" from HELO. */
const char *lc_link_server(const lc_link *l);
/* Sequence number the next request will use (tests). */
int lc_link_next_seq(const lc_link *l);

/* The `staubli` robot driver (drivers/robot/staubli.c), for the registry. */
extern const lc_robot_ops lc_robot_staubli;

#ifdef __cplusplus
}
#endif
#endif
