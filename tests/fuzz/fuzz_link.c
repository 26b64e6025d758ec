/* libFuzzer target: the robot link codec (src/link/codec.c) as both ends use
 * it on received bytes. The input is a byte stream: line assembly with resync
 * (lc_link_rx_feed), then for each line the framing check (lc_link_unframe);
 * a well-framed line is taken both as a reply, the daemon's way
 * (lc_link_parse_reply, every data field through lc_link_reply_num), and as a
 * request, the emulator's way (lc_link_split, fields as lc_link_parse_num /
 * lc_link_parse_uint). A line that unframes must frame back to itself. */
#include "fuzz.h"

#include <math.h>

#include "lasercal/link.h"

static void check_tokens(const lc_link_tokens *t, const char *body, size_t len)
{
	FUZZ_ASSERT(t->n >= 1 && t->n <= LC_LINK_MAX_TOKENS);
	for (int i = 0; i < t->n; i++) {
		FUZZ_ASSERT(t->len[i] > 0 && t->s[i] >= body && t->s[i] + t->len[i] <= body + len);
		FUZZ_ASSERT(!memchr(t->s[i], ' ', t->len[i]));
		double v;
		int u;
		if (lc_link_parse_num(t->s[i], t->len[i], &v))
			FUZZ_ASSERT(isfinite(v));
		if (lc_link_parse_uint(t->s[i], t->len[i], LC_LINK_SEQ_MAX, &u))
			FUZZ_ASSERT(u >= 0 && u <= LC_LINK_SEQ_MAX);
	}
}

/* 0: line rejected; 1: accepted as a request or a reply. */
static int one_line(const char *line, size_t len)
{
	int seq, why;
	const char *body;
	size_t blen;
	if (lc_link_unframe(line, len, &seq, &body, &blen, &why) < 0) {
		FUZZ_ASSERT(why == LC_LINK_CKSUM || why == LC_LINK_SYNTAX);
		return 0;
	}
	FUZZ_ASSERT(seq >= 0 && seq <= LC_LINK_SEQ_MAX && blen > 0);
	FUZZ_ASSERT(body > line && body + blen < line + len);

	/* the line is canonical: framing its body again gives it back */
	char body_z[LC_LINK_LINE_MAX + 1], again[LC_LINK_LINE_MAX + 1];
	memcpy(body_z, body, blen);
	body_z[blen] = 0;
	int n = lc_link_frame(again, seq, body_z);
	FUZZ_ASSERT(n == (int)len + 1 && !memcmp(again, line, len) && again[len] == '\r');

	lc_link_tokens t;
	if (lc_link_split(body, blen, &t) == 0)
		check_tokens(&t, body, blen);

	lc_link_reply r;
	memcpy(r.line, line, len + 1);
	if (lc_link_parse_reply(r.line + (body - line), blen, &r) == 0) {
		FUZZ_ASSERT(r.ok ? r.code == 0 : lc_link_code_word(r.code) != NULL);
		for (int i = 0; i <= r.data.n; i++) {
			lc_diag d = { { 0 } };
			double v;
			int rc = lc_link_reply_num(&r, i, -1e6, 1e6, &v, &d);
			if (rc == 0)
				FUZZ_ASSERT(i < r.data.n && isfinite(v) && v >= -1e6 && v <= 1e6);
			else
				FUZZ_ASSERT(rc == LC_EDATA && d.msg[0]);
			if (i == r.data.n)
				FUZZ_ASSERT(rc == LC_EDATA); /* one past the last field */
		}
	}
	return 1;
}

static int fuzz_link(const uint8_t *data, size_t size, lc_diag *diag)
{
	lc_link_rx rx;
	lc_link_rx_init(&rx);
	const char *p = (const char *)data;
	size_t left = size;
	int accepted = 0;
	while (left > 0) {
		int ev;
		size_t used = lc_link_rx_feed(&rx, p, left, &ev);
		FUZZ_ASSERT(used > 0 && used <= left && rx.len <= LC_LINK_LINE_MAX);
		p += used;
		left -= used;
		if (ev == LC_RX_LINE) {
			FUZZ_ASSERT(rx.buf[0] == '$' && rx.buf[rx.len] == 0 && strlen(rx.buf) <= rx.len);
			accepted += one_line(rx.buf, rx.len);
		} else {
			FUZZ_ASSERT(ev == LC_RX_NONE ? left == 0 : ev == LC_RX_OVERLONG);
		}
	}
	(void)diag; /* the codec reports by return codes only */
	return accepted;
}
FUZZ_TARGET(link, LC_EDATA)
