/* Robot link protocol v1 codec, shared by the daemon and the emulator. */
#include "lasercal/link.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

const char *lc_link_code_word(int code)
{
	switch (code) {
	case LC_LINK_CKSUM: return "CKSUM";
	case LC_LINK_SYNTAX: return "SYNTAX";
	case LC_LINK_BADARG: return "BADARG";
	case LC_LINK_UNKNOWN: return "UNKNOWN";
	case LC_LINK_NOPOWER: return "NOPOWER";
	case LC_LINK_ESTOP: return "ESTOP";
	case LC_LINK_NOTREMOTE: return "NOTREMOTE";
	case LC_LINK_UNREACHABLE: return "UNREACHABLE";
	case LC_LINK_WORKSPACE: return "WORKSPACE";
	case LC_LINK_TIMEOUT: return "TIMEOUT";
	case LC_LINK_MOTIONERR: return "MOTIONERR";
	case LC_LINK_BUSY: return "BUSY";
	default: return NULL;
	}
}

unsigned lc_link_fletcher16(const void *buf, size_t n)
{
	const unsigned char *p = buf;
	unsigned s1 = 0, s2 = 0;
	for (size_t i = 0; i < n; i++) {
		s1 = (s1 + p[i]) % 255;
		s2 = (s2 + s1) % 255;
	}
	return s2 * 256 + s1;
}

int lc_link_frame(char out[LC_LINK_LINE_MAX + 1], int seq, const char *body)
{
	if (seq < 0 || seq > LC_LINK_SEQ_MAX || !body || !*body)
		return LC_EINVAL;
	for (const char *c = body; *c; c++)
		if (*c < 0x20 || *c > 0x7e || *c == '$' || *c == '*')
			return LC_EINVAL;
	size_t bl = strlen(body);
	/* "$" + up to 4 digits + " " + body + "*" + 5 digits + "\r" */
	if (bl + 13 > LC_LINK_LINE_MAX + 4)
		return LC_EINVAL;
	char tmp[LC_LINK_LINE_MAX + 8];
	int n = snprintf(tmp, sizeof tmp, "$%d ", seq);
	if ((size_t)n + bl + 7 > LC_LINK_LINE_MAX)
		return LC_EINVAL;
	memcpy(tmp + n, body, bl);
	n += (int)bl;
	unsigned ck = lc_link_fletcher16(tmp, (size_t)n);
	memcpy(out, tmp, (size_t)n);
	snprintf(out + n, 8, "*%05u\r", ck);
	return n + 7;
}

static int is_digit(char c)
{
	return c >= '0' && c <= '9';
}

int lc_link_parse_uint(const char *s, size_t len, int max, int *out)
{
	if (len == 0 || len > 9 || (len > 1 && s[0] == '0'))
		return 0;
	long v = 0;
	for (size_t i = 0; i < len; i++) {
		if (!is_digit(s[i]))
			return 0;
		v = v * 10 + (s[i] - '0');
	}
	if (v > max)
		return 0;
	*out = (int)v;
	return 1;
}

int lc_link_unframe(const char *line, size_t len, int *seq, const char **body, size_t *body_len,
		    int *why)
{
	*why = LC_LINK_SYNTAX;
	/* shortest: "$0 X*00000" */
	if (len < 10 || len + 1 > LC_LINK_LINE_MAX || line[0] != '$' || line[len - 6] != '*')
		return LC_EDATA;
	unsigned ck = 0;
	for (size_t i = len - 5; i < len; i++) {
		if (!is_digit(line[i]))
			return LC_EDATA;
		ck = ck * 10 + (unsigned)(line[i] - '0');
	}
	size_t end = len - 6;      /* index of '*' */
	size_t sp = 1;
	while (sp < end && is_digit(line[sp]))
		sp++;
	if (sp == 1 || sp == end || line[sp] != ' ' || sp + 1 >= end)
		return LC_EDATA;
	for (size_t i = 1; i < end; i++)
		if (line[i] < 0x20 || line[i] > 0x7e || line[i] == '$' || line[i] == '*')
			return LC_EDATA;
	if (ck != lc_link_fletcher16(line, end)) {
		*why = LC_LINK_CKSUM;
		return LC_EDATA;
	}
	if (!lc_link_parse_uint(line + 1, sp - 1, LC_LINK_SEQ_MAX, seq))
		return LC_EDATA;
	*body = line + sp + 1;
	*body_len = end - sp - 1;
	*why = 0;
	return 0;
}

void lc_link_rx_init(lc_link_rx *rx)
{
	memset(rx, 0, sizeof *rx);
}

size_t lc_link_rx_feed(lc_link_rx *rx, const char *p, size_t n, int *event)
{
	*event = LC_RX_NONE;
	for (size_t i = 0; i < n; i++) {
		char c = p[i];
		if (c == '$') {
			if (rx->state == 1)
				rx->abandoned++;
			rx->state = 1;
			rx->buf[0] = '$';
			rx->len = 1;
			continue;
		}
		switch (rx->state) {
		case 0:
			if (c != '\n')
				rx->dropped++;
			break;
		case 1:
			if (c == '\r') {
				rx->buf[rx->len] = 0;
				rx->state = 0;
				*event = LC_RX_LINE;
				return i + 1;
			}
			if (rx->len + 1 >= LC_LINK_LINE_MAX) {
				/* this byte would leave no room for the '\r' */
				rx->state = 2;
				rx->overlong++;
				*event = LC_RX_OVERLONG;
				return i + 1;
			}
			rx->buf[rx->len++] = c;
			break;
		default:
			if (c == '\r')
				rx->state = 0;
			break;
		}
	}
	return n;
}

int lc_link_split(const char *body, size_t len, lc_link_tokens *t)
{
	t->n = 0;
	size_t i = 0;
	while (i <= len) {
		size_t j = i;
		while (j < len && body[j] != ' ')
			j++;
		if (j == i || t->n == LC_LINK_MAX_TOKENS)
			return LC_EDATA;
		t->s[t->n] = body + i;
		t->len[t->n] = j - i;
		t->n++;
		i = j + 1;
	}
	return 0;
}

int lc_link_tok_is(const lc_link_tokens *t, int i, const char *word)
{
	size_t l = strlen(word);
	return i < t->n && t->len[i] == l && memcmp(t->s[i], word, l) == 0;
}

int lc_link_parse_num(const char *s, size_t len, double *out)
{
	char tmp[32];
	size_t i = 0;
	if (len == 0 || len >= sizeof tmp)
		return 0;
	if (s[0] == '-')
		i++;
	size_t d0 = i;
	while (i < len && is_digit(s[i]))
		i++;
	if (i == d0)
		return 0;
	if (i < len && s[i] == '.') {
		size_t f0 = ++i;
		while (i < len && is_digit(s[i]))
			i++;
		if (i == f0)
			return 0;
	}
	if (i != len)
		return 0;
	memcpy(tmp, s, len);
	tmp[len] = 0;
	double v;
	if (sscanf(tmp, "%lf", &v) != 1 || !isfinite(v))
		return 0;
	*out = v;
	return 1;
}

int lc_link_put_num(char *buf, size_t cap, double v, int decimals)
{
	if (!isfinite(v) || fabs(v) >= 1e6 || decimals < 0 || decimals > 6)
		return LC_EINVAL;
	size_t l = strlen(buf);
	char num[32];
	snprintf(num, sizeof num, "%.*f", decimals, v);
	/* "-0.000" says nothing "0.000" does not */
	const char *p = num;
	if (num[0] == '-' && strspn(num + 1, "0.") == strlen(num + 1))
		p = num + 1;
	int n = snprintf(buf + l, cap > l ? cap - l : 0, " %s", p);
	if (n < 0 || l + (size_t)n >= cap) {
		buf[l] = 0;
		return LC_EINVAL;
	}
	return 0;
}

int lc_link_parse_reply(const char *body, size_t len, lc_link_reply *r)
{
	lc_link_tokens t;
	if (lc_link_split(body, len, &t) < 0)
		return LC_EDATA;
	if (lc_link_tok_is(&t, 0, "OK")) {
		r->ok = 1;
		r->code = 0;
		r->data.n = t.n - 1;
		for (int i = 1; i < t.n; i++) {
			r->data.s[i - 1] = t.s[i];
			r->data.len[i - 1] = t.len[i];
		}
		return 0;
	}
	if (lc_link_tok_is(&t, 0, "ER") && t.n == 3) {
		int code;
		const char *w;
		if (!lc_link_parse_uint(t.s[1], t.len[1], 99, &code) || !(w = lc_link_code_word(code)) ||
		    !lc_link_tok_is(&t, 2, w))
			return LC_EDATA;
		r->ok = 0;
		r->code = code;
		r->data.n = 0;
		return 0;
	}
	return LC_EDATA;
}

int lc_link_reply_num(const lc_link_reply *r, int i, double lo, double hi, double *out,
		      lc_diag *diag)
{
	if (i >= r->data.n)
		return lc_fail(diag, LC_EDATA, "reply '%.*s': field %d missing",
			       (int)strcspn(r->line, "\r"), r->line, i + 1);
	if (!lc_link_parse_num(r->data.s[i], r->data.len[i], out))
		return lc_fail(diag, LC_EDATA, "reply '%.*s': field %d '%.*s' is not a number",
			       (int)strcspn(r->line, "\r"), r->line, i + 1, (int)r->data.len[i],
			       r->data.s[i]);
	if (*out < lo || *out > hi)
		return lc_fail(diag, LC_EDATA, "reply '%.*s': field %d = %g outside [%g, %g]",
			       (int)strcspn(r->line, "\r"), r->line, i + 1, *out, lo, hi);
	return 0;
}
