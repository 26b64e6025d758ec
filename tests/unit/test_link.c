/* Unit tests of robot link protocol v1 (src/link/codec.c, src/link/pose.c)
 * and the staubli driver's option parsing (open and check_options): Fletcher-16 against published and
 * hand-computed values, framing and unframing, line assembly with resync,
 * strict numbers, reply parsing, and the Staubli pose convention against
 * hand-multiplied matrices. Random cases print their seed; LC_SEED=N replays. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "lasercal/link.h"

/* the driver's statics (parse_options) */
#include "../../drivers/robot/staubli.c"

#include "test_util.h"

static uint64_t test_seed;

/* xorshift64*: enough for test inputs, same on every platform */
static uint64_t rng_state;
static double urand(void)
{
	rng_state ^= rng_state >> 12;
	rng_state ^= rng_state << 25;
	rng_state ^= rng_state >> 27;
	return (double)((rng_state * 2685821657736338717ULL) >> 11) / 9007199254740992.0;
}

/* ------------------------------------------------------------ checksum --- */

static void test_fletcher16(void **st)
{
	static const struct { const char *desc, *in; unsigned ck; } cases[] = {
		{ "empty", "", 0 },
		{ "published vector abcde (0xC8F0)", "abcde", 0xC8F0 },
		{ "published vector abcdef (0x2057)", "abcdef", 0x2057 },
		{ "published vector abcdefgh (0x0627)", "abcdefgh", 0x0627 },
		/* '$'=36 '1'=49 ' '=32 'S'=83 'T'=84 'A'=65 'T'=84:
		 * sum1: 36 85 117 200 284%255=29 94 178; sum2: 36 121 238 438%255=183
		 * 212 306%255=51 229 -> 229*256+178 = 58802 */
		{ "hand-computed $1 STAT", "$1 STAT", 58802 },
		{ "a $0 reply", "$0 ER 10 CKSUM", 19250 },
		{ "sums wrap mod 255 (0xff bytes)", "\xff\xff\xff", 0 },
	};
	for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
		unsigned ck = lc_link_fletcher16(cases[i].in, strlen(cases[i].in));
		if (ck != cases[i].ck)
			fail_msg("%s: got %u, want %u", cases[i].desc, ck, cases[i].ck);
	}
}

/* ------------------------------------------------------------- framing --- */

static void test_frame(void **st)
{
	char out[LC_LINK_LINE_MAX + 1], body[200];
	assert_int_equal(lc_link_frame(out, 1, "STAT"), 14);
	assert_string_equal(out, "$1 STAT*58802\r");
	assert_int_equal(lc_link_frame(out, 0, "ER 10 CKSUM"), 21);
	assert_string_equal(out, "$0 ER 10 CKSUM*19250\r");

	/* the longest body that fits 96 bytes with a 4-digit seq: 96 - 6 - 7 = 83 */
	memset(body, 'A', 83);
	body[83] = 0;
	assert_int_equal(lc_link_frame(out, 9999, body), 96);
	assert_int_equal(out[95], '\r');
	body[83] = 'A', body[84] = 0;
	static const struct { const char *desc; int seq; const char *body; } bad[] = {
		{ "97 bytes", 9999, NULL },
		{ "seq 10000", 10000, "STAT" },
		{ "negative seq", -1, "STAT" },
		{ "empty body", 1, "" },
		{ "'*' in the body", 1, "DOUT 1*1" },
		{ "'$' in the body", 1, "DOUT $1 1" },
		{ "control byte", 1, "DOUT\t1 1" },
		{ "CR in the body", 1, "STAT\r" },
		{ "8-bit byte", 1, "STAT\xe9" },
	};
	for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++)
		if (lc_link_frame(out, bad[i].seq, bad[i].body ? bad[i].body : body) != LC_EINVAL)
			fail_msg("frame accepted: %s", bad[i].desc);
}

static void test_unframe(void **st)
{
	static const struct {
		const char *desc, *line;
		int rc, why, seq;
		const char *body;
	} cases[] = {
		{ "good request", "$1 STAT*58802", 0, 0, 1, "STAT" },
		{ "seq 0 reply", "$0 ER 10 CKSUM*19250", 0, 0, 0, "ER 10 CKSUM" },
		{ "one byte flipped in the body", "$1 STAU*58802", LC_EDATA, LC_LINK_CKSUM, 0, NULL },
		{ "checksum digit wrong", "$1 STAT*58803", LC_EDATA, LC_LINK_CKSUM, 0, NULL },
		{ "seq digit flipped", "$2 STAT*58802", LC_EDATA, LC_LINK_CKSUM, 0, NULL },
		{ "4-digit checksum", "$1 STAT*5880", LC_EDATA, LC_LINK_SYNTAX, 0, NULL },
		{ "6-digit checksum", "$1 STAT*588021", LC_EDATA, LC_LINK_SYNTAX, 0, NULL },
		{ "letter in checksum", "$1 STAT*5880x", LC_EDATA, LC_LINK_SYNTAX, 0, NULL },
		{ "no '*'", "$1 STAT 58802", LC_EDATA, LC_LINK_SYNTAX, 0, NULL },
		{ "no space after seq", "$1STAT*00000", LC_EDATA, LC_LINK_SYNTAX, 0, NULL },
		{ "no seq", "$ STAT*00000", LC_EDATA, LC_LINK_SYNTAX, 0, NULL },
		{ "too short", "$1 *00000", LC_EDATA, LC_LINK_SYNTAX, 0, NULL },
		{ "not starting with $", "#1 STAT*58802", LC_EDATA, LC_LINK_SYNTAX, 0, NULL },
	};
	for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
		int seq = -1, why = -1;
		const char *body = NULL;
		size_t bl = 0;
		int rc = lc_link_unframe(cases[i].line, strlen(cases[i].line), &seq, &body, &bl, &why);
		if (rc != cases[i].rc || (rc < 0 && why != cases[i].why))
			fail_msg("%s: rc %d why %d, want %d %d", cases[i].desc, rc, why, cases[i].rc,
				 cases[i].why);
		if (rc == 0 && (seq != cases[i].seq || bl != strlen(cases[i].body) ||
				memcmp(body, cases[i].body, bl)))
			fail_msg("%s: seq %d body '%.*s'", cases[i].desc, seq, (int)bl, body);
	}
	/* well framed but with a bad seq: checksums are right, syntax is not */
	static const char *const bad_seq[] = { "$01 STAT", "$10000 STAT" };
	for (size_t i = 0; i < 2; i++) {
		char l[64];
		int n = snprintf(l, sizeof l, "%s*%05u", bad_seq[i],
				 lc_link_fletcher16(bad_seq[i], strlen(bad_seq[i])));
		int seq, why;
		const char *b;
		size_t bl;
		assert_int_equal(lc_link_unframe(l, (size_t)n, &seq, &b, &bl, &why), LC_EDATA);
		assert_int_equal(why, LC_LINK_SYNTAX);
	}
	/* every frame round-trips */
	for (int seq = 0; seq <= LC_LINK_SEQ_MAX; seq += 37) {
		char out[LC_LINK_LINE_MAX + 1];
		int n = lc_link_frame(out, seq, "OK 1.000 -2.5000");
		int s2, why;
		const char *b;
		size_t bl;
		assert_true(n > 0);
		assert_int_equal(lc_link_unframe(out, (size_t)n - 1, &s2, &b, &bl, &why), 0);
		assert_int_equal(s2, seq);
	}
}

/* Feed text through the line assembler in chunks of `chunk` bytes; collect
 * "L:<line>" and "O" events. */
static void assemble(const char *in, size_t len, size_t chunk, char *events, size_t cap,
		     lc_link_rx *rx)
{
	lc_link_rx_init(rx);
	events[0] = 0;
	for (size_t off = 0; off < len;) {
		size_t n = len - off < chunk ? len - off : chunk;
		size_t used = 0;
		while (used < n) {
			int ev;
			used += lc_link_rx_feed(rx, in + off + used, n - used, &ev);
			if (ev == LC_RX_LINE)
				snprintf(events + strlen(events), cap - strlen(events), "L:%s|", rx->buf);
			else if (ev == LC_RX_OVERLONG)
				snprintf(events + strlen(events), cap - strlen(events), "O|");
		}
		off += n;
	}
}

static void test_rx(void **st)
{
	char x95[100], x96[100], in[512];
	memset(x95, 'X', 95), x95[0] = '$', x95[95] = 0;   /* 95 + '\r' = 96 bytes */
	memset(x96, 'X', 96), x96[0] = '$', x96[96] = 0;
	static const struct { const char *desc, *in, *want; unsigned long dropped, abandoned; } cases[] = {
		{ "one line", "$1 STAT*58802\r", "L:$1 STAT*58802|", 0, 0 },
		{ "trailing LF ignored", "$1 A*1\r\n$2 B*2\r\n", "L:$1 A*1|L:$2 B*2|", 0, 0 },
		{ "garbage before $ dropped", "xyz\x01$1 A*1\r", "L:$1 A*1|", 4, 0 },
		{ "$ inside a line restarts it", "$1 STA$2 B*2\r", "L:$2 B*2|", 0, 1 },
		{ "no CR yet: nothing", "$1 STAT*58802", "", 0, 0 },
		{ "bytes after CR before $ dropped", "$1 A*1\rjunk$2 B*2\r", "L:$1 A*1|L:$2 B*2|", 4, 0 },
	};
	char ev[1024];
	lc_link_rx rx;
	for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++)
		for (size_t chunk = 1; chunk <= 64; chunk *= 4) {
			assemble(cases[i].in, strlen(cases[i].in), chunk, ev, sizeof ev, &rx);
			if (strcmp(ev, cases[i].want) || rx.dropped != cases[i].dropped ||
			    rx.abandoned != cases[i].abandoned)
				fail_msg("%s (chunk %zu): got '%s' dropped %lu abandoned %lu", cases[i].desc,
					 chunk, ev, rx.dropped, rx.abandoned);
		}
	/* the limit counts the CR: 96 bytes pass, 97 are overlong */
	snprintf(in, sizeof in, "%s\r", x95);
	assemble(in, strlen(in), 7, ev, sizeof ev, &rx);
	assert_int_equal(strncmp(ev, "L:$XX", 5), 0);
	snprintf(in, sizeof in, "%s\r$2 B*2\r", x96);
	assemble(in, strlen(in), 7, ev, sizeof ev, &rx);
	assert_string_equal(ev, "O|L:$2 B*2|");
	assert_int_equal(rx.overlong, 1);
	/* an overlong line resyncs on the next '$' even without its CR */
	snprintf(in, sizeof in, "%s%s$3 C*3\r", x96, x96 + 1);
	assemble(in, strlen(in), 5, ev, sizeof ev, &rx);
	assert_string_equal(ev, "O|L:$3 C*3|");
}

/* Random garbage with valid frames spliced in: every frame comes out intact
 * (a '$' always starts a line, a frame holds no '$' and ends in CR), nothing
 * longer than the limit ever comes out. */
static void test_rx_random(void **st)
{
	rng_state = test_seed ^ 0x9e3779b97f4a7c15ULL;
	static const char alphabet[] = "$$\r\r\n*0123456789 OKER-.STATMOVLx\x01\xff";
	enum { N = 200000 };
	char *in = malloc(N + 200000);
	size_t len = 0;
	int frames = 0, found = 0;
	char want[64][LC_LINK_LINE_MAX + 1];
	while (len < N) {
		if (urand() < 0.02 && frames < 64) {
			char body[40];
			snprintf(body, sizeof body, "OK %d", frames);
			int n = lc_link_frame(want[frames], (int)(urand() * 9999) + 1, body);
			assert_true(n > 0);
			memcpy(in + len, want[frames], (size_t)n);
			want[frames][n - 1] = 0;  /* compare without the CR */
			len += (size_t)n;
			frames++;
		} else {
			in[len++] = alphabet[(size_t)(urand() * (sizeof alphabet - 1))];
		}
	}
	lc_link_rx rx;
	lc_link_rx_init(&rx);
	int next = 0;
	for (size_t off = 0; off < len;) {
		size_t chunk = 1 + (size_t)(urand() * 50);
		if (chunk > len - off)
			chunk = len - off;
		size_t used = 0;
		while (used < chunk) {
			int ev;
			used += lc_link_rx_feed(&rx, in + off + used, chunk - used, &ev);
			if (ev != LC_RX_LINE)
				continue;
			assert_true(rx.len + 1 <= LC_LINK_LINE_MAX);
			int seq, why;
			const char *b;
			size_t bl;
			int ok = lc_link_unframe(rx.buf, rx.len, &seq, &b, &bl, &why) == 0;
			/* garbage may, rarely, form a valid frame by chance: that is
			 * what the checksum's 1/65536 means, not a failure */
			if (next < frames && !strcmp(rx.buf, want[next])) {
				assert_true(ok);
				next++, found++;
			}
		}
		off += chunk;
	}
	if (found != frames)
		fail_msg("seed %llu: %d of %d frames recovered", (unsigned long long)test_seed, found, frames);
	free(in);
}

/* ------------------------------------------------------------- numbers --- */

static void test_numbers(void **st)
{
	static const struct { const char *desc, *s; int ok; double v; } parse[] = {
		{ "integer", "12", 1, 12 },
		{ "negative decimal", "-1.5", 1, -1.5 },
		{ "mm format", "400.000", 1, 400 },
		{ "deg format", "-179.9999", 1, -179.9999 },
		{ "zero", "0", 1, 0 },
		{ "nan", "nan", 0, 0 },
		{ "NaN", "NaN", 0, 0 },
		{ "inf", "inf", 0, 0 },
		{ "-inf", "-inf", 0, 0 },
		{ "exponent", "1e3", 0, 0 },
		{ "huge exponent", "1e999", 0, 0 },
		{ "leading plus", "+1", 0, 0 },
		{ "no integer part", ".5", 0, 0 },
		{ "no fraction digits", "5.", 0, 0 },
		{ "double minus", "--1", 0, 0 },
		{ "two dots", "1.2.3", 0, 0 },
		{ "empty", "", 0, 0 },
		{ "hex", "0x10", 0, 0 },
		{ "leading space", " 1", 0, 0 },
		{ "comma decimal", "1,5", 0, 0 },
		{ "too long", "123456789012345678901234567890123", 0, 0 },
	};
	for (size_t i = 0; i < sizeof parse / sizeof parse[0]; i++) {
		double v = -12345;
		int ok = lc_link_parse_num(parse[i].s, strlen(parse[i].s), &v);
		if (ok != parse[i].ok || (ok && v != parse[i].v))
			fail_msg("parse %s ('%s'): ok %d v %g", parse[i].desc, parse[i].s, ok, v);
	}
	static const struct { const char *desc; double v; int dec; const char *want; } put[] = {
		{ "mm rounds to 3", 1.23456, 3, "1.235" },
		{ "deg rounds to 4", -179.99995, 4, "-180.0000" },
		{ "negative zero dropped", -0.0001, 3, "0.000" },
		{ "exact -0", -0.0, 4, "0.0000" },
		{ "large mm", 99999.5, 3, "99999.500" },
		{ "integer digits kept", 670, 3, "670.000" },
	};
	for (size_t i = 0; i < sizeof put / sizeof put[0]; i++) {
		char b[64] = "X";
		char want[64];
		snprintf(want, sizeof want, "X %s", put[i].want);
		if (lc_link_put_num(b, sizeof b, put[i].v, put[i].dec) != 0 || strcmp(b, want))
			fail_msg("put %s: '%s', want '%s'", put[i].desc, b, want);
	}
	static const struct { const char *desc; double v; } refuse[] = {
		{ "NaN", NAN }, { "inf", INFINITY }, { "-inf", -INFINITY }, { "1e6", 1e6 }, { "-2e9", -2e9 },
	};
	for (size_t i = 0; i < sizeof refuse / sizeof refuse[0]; i++) {
		char b[64] = "MOVL";
		if (lc_link_put_num(b, sizeof b, refuse[i].v, 3) != LC_EINVAL || strcmp(b, "MOVL"))
			fail_msg("put accepted %s: '%s'", refuse[i].desc, b);
	}
	char small[8] = "MOVL";
	assert_int_equal(lc_link_put_num(small, sizeof small, 123.0, 3), LC_EINVAL);
	assert_string_equal(small, "MOVL");
	static const struct { const char *s; int max, ok, v; } uints[] = {
		{ "0", 9999, 1, 0 }, { "9999", 9999, 1, 9999 }, { "10000", 9999, 0, 0 },
		{ "007", 9999, 0, 0 }, { "-1", 9999, 0, 0 }, { "", 9999, 0, 0 }, { "1 ", 9999, 0, 0 },
	};
	for (size_t i = 0; i < sizeof uints / sizeof uints[0]; i++) {
		int v = -1, ok = lc_link_parse_uint(uints[i].s, strlen(uints[i].s), uints[i].max, &v);
		if (ok != uints[i].ok || (ok && v != uints[i].v))
			fail_msg("uint '%s': ok %d v %d", uints[i].s, ok, v);
	}
}

static void test_reply(void **st)
{
	static const struct { const char *desc, *body; int rc, ok, code, n; } cases[] = {
		{ "bare OK", "OK", 0, 1, 0, 0 },
		{ "OK with data", "OK 1 emu-0.1.0 TX60", 0, 1, 0, 3 },
		{ "ER with its word", "ER 23 UNREACHABLE", 0, 0, 23, 0 },
		{ "every code has a word", "ER 40 BUSY", 0, 0, 40, 0 },
		{ "ER code and word disagree", "ER 10 SYNTAX", LC_EDATA, 0, 0, 0 },
		{ "ER with an unknown code", "ER 99 OOPS", LC_EDATA, 0, 0, 0 },
		{ "ER without a word", "ER 10", LC_EDATA, 0, 0, 0 },
		{ "ER with extra field", "ER 10 CKSUM X", LC_EDATA, 0, 0, 0 },
		{ "neither", "NO 1", LC_EDATA, 0, 0, 0 },
		{ "double space", "OK  1", LC_EDATA, 0, 0, 0 },
		{ "trailing space", "OK 1 ", LC_EDATA, 0, 0, 0 },
		{ "lowercase", "ok", LC_EDATA, 0, 0, 0 },
	};
	for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
		lc_link_reply r;
		snprintf(r.line, sizeof r.line, "%s", cases[i].body);
		int rc = lc_link_parse_reply(r.line, strlen(r.line), &r);
		if (rc != cases[i].rc || (rc == 0 && (r.ok != cases[i].ok || r.code != cases[i].code ||
						      r.data.n != cases[i].n)))
			fail_msg("%s: rc %d ok %d code %d n %d", cases[i].desc, rc, r.ok, r.code, r.data.n);
	}
	for (int c = 0; c < 100; c++) {
		const char *w = lc_link_code_word(c);
		if (!w)
			continue;
		lc_link_reply r;
		snprintf(r.line, sizeof r.line, "ER %d %s", c, w);
		assert_int_equal(lc_link_parse_reply(r.line, strlen(r.line), &r), 0);
		assert_int_equal(r.code, c);
	}
	lc_link_reply r;
	lc_diag d;
	double v;
	snprintf(r.line, sizeof r.line, "OK 1.500 nan 99999.000");
	assert_int_equal(lc_link_parse_reply(r.line, strlen(r.line), &r), 0);
	assert_int_equal(lc_link_reply_num(&r, 0, -10, 10, &v, &d), 0);
	assert_true(v == 1.5);
	assert_int_equal(lc_link_reply_num(&r, 1, -10, 10, &v, &d), LC_EDATA);
	assert_non_null(strstr(d.msg, "not a number"));
	assert_int_equal(lc_link_reply_num(&r, 2, -10000, 10000, &v, &d), LC_EDATA);
	assert_non_null(strstr(d.msg, "outside"));
	assert_int_equal(lc_link_reply_num(&r, 3, -10, 10, &v, &d), LC_EDATA);
	assert_non_null(strstr(d.msg, "missing"));
}

/* ---------------------------------------------------------------- pose --- */

static void test_pose_hand_cases(void **st)
{
	const double h = sqrt(3) / 2;
	/* R written out by hand for T = Rx(rx) Ry(ry) Rz(rz) (moving axes) */
	static struct { const char *desc; double p[6]; double R[9]; double back[6]; } cases[] = {
		{ "identity", { 1, 2, 3, 0, 0, 0 }, { 1, 0, 0, 0, 1, 0, 0, 0, 1 }, { 1, 2, 3, 0, 0, 0 } },
		{ "rx 90", { 0, 0, 0, 90, 0, 0 }, { 1, 0, 0, 0, 0, -1, 0, 1, 0 }, { 0, 0, 0, 90, 0, 0 } },
		{ "ry 90 (gimbal lock)", { 0, 0, 0, 0, 90, 0 }, { 0, 0, 1, 0, 1, 0, -1, 0, 0 }, { 0, 0, 0, 0, 90, 0 } },
		{ "rz 90", { 0, 0, 0, 0, 0, 90 }, { 0, -1, 0, 1, 0, 0, 0, 0, 1 }, { 0, 0, 0, 0, 0, 90 } },
		{ "tool down rx 180", { 400, 0, 300, 180, 0, 0 }, { 1, 0, 0, 0, -1, 0, 0, 0, -1 }, { 400, 0, 300, 180, 0, 0 } },
		{ "rx 30", { 0, 0, 0, 30, 0, 0 }, { 1, 0, 0, 0, 0, 0, 0, 0, 0 }, { 0, 0, 0, 30, 0, 0 } },
		/* Rx(90) Rz(90) = [[1,0,0],[0,0,-1],[0,1,0]] [[0,-1,0],[1,0,0],[0,0,1]] */
		{ "rx 90 then rz 90 about the moved z", { 0, 0, 0, 90, 0, 90 }, { 0, -1, 0, 0, 0, -1, 1, 0, 0 }, { 0, 0, 0, 90, 0, 90 } },
		/* Rx(90) Ry(90) = [[0,0,1],[1,0,0],[0,1,0]]: gimbal lock, read back as rz */
		{ "rx 90 ry 90 comes back as ry 90 rz 90", { 0, 0, 0, 90, 90, 0 }, { 0, 0, 1, 1, 0, 0, 0, 1, 0 }, { 0, 0, 0, 0, 90, 90 } },
		{ "-180 reads back as 180", { 0, 0, 0, -180, 0, 0 }, { 1, 0, 0, 0, -1, 0, 0, 0, -1 }, { 0, 0, 0, 180, 0, 0 } },
	};
	double rx30[9] = { 1, 0, 0, 0, h, -0.5, 0, 0.5, h };
	memcpy(cases[5].R, rx30, sizeof rx30);
	for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
		lc_rigid T;
		double back[6];
		lc_staubli_to_rigid(cases[i].p, &T);
		if (max_abs_diff(T.R, cases[i].R, 9) > 1e-12 || max_abs_diff(T.t, cases[i].p, 3) != 0)
			fail_msg("%s: to_rigid R differs by %g", cases[i].desc, max_abs_diff(T.R, cases[i].R, 9));
		assert_int_equal(lc_staubli_from_rigid(&T, back), 0);
		if (max_abs_diff(back, cases[i].back, 6) > 1e-9)
			fail_msg("%s: from_rigid %g %g %g %g %g %g", cases[i].desc, back[0], back[1], back[2],
				 back[3], back[4], back[5]);
	}
	/* a tool point 100 mm along the flange z with the tool pointing down */
	lc_rigid T;
	double p[6] = { 400, 50, 300, 180, 0, 0 }, tool[3] = { 0, 0, 100 }, w[3];
	lc_staubli_to_rigid(p, &T);
	lc_mat3_apply(T.R, tool, w);
	assert_true(fabs(w[0] + T.t[0] - 400) < 1e-12 && fabs(w[1] + T.t[1] - 50) < 1e-12 &&
		    fabs(w[2] + T.t[2] - 200) < 1e-12);
}

static void test_pose_round_trip(void **st)
{
	rng_state = test_seed | 1;
	for (int k = 0; k < 20000; k++) {
		double p[6], back[6];
		for (int i = 0; i < 3; i++)
			p[i] = (urand() - 0.5) * 2000;
		for (int i = 3; i < 6; i++)
			p[i] = (urand() - 0.5) * 360;
		p[4] *= 0.5;
		if (k % 100 == 0)
			p[4] = k % 200 ? 90 : -90;  /* gimbal lock */
		lc_rigid T, T2;
		lc_staubli_to_rigid(p, &T);
		assert_int_equal(lc_staubli_from_rigid(&T, back), 0);
		lc_staubli_to_rigid(back, &T2);
		if (max_abs_diff(T.R, T2.R, 9) > 1e-9 || back[3] <= -180 || back[3] > 180 || back[4] < -90 ||
		    back[4] > 90 || back[5] <= -180 || back[5] > 180)
			fail_msg("seed %llu case %d: %g %g %g -> %g %g %g (R diff %g)",
				 (unsigned long long)test_seed, k, p[3], p[4], p[5], back[3], back[4], back[5],
				 max_abs_diff(T.R, T2.R, 9));
		/* away from the lock the angles themselves come back */
		if (fabs(p[4]) < 89 && max_abs_diff(p, back, 6) > 1e-9)
			fail_msg("seed %llu case %d: angles differ", (unsigned long long)test_seed, k);
	}
}

static void test_pose_refused(void **st)
{
	lc_rigid T;
	double p[6] = { 0 }, out[6];
	static const struct { const char *desc; int idx; double v; } cases[] = {
		{ "NaN in R", 4, NAN }, { "inf in t", 9 + 1, INFINITY }, { "NaN in t", 9 + 2, NAN },
		{ "scaled R", 0, 1.01 }, { "sheared R", 1, 0.01 },
	};
	for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
		lc_staubli_to_rigid(p, &T);
		if (cases[i].idx < 9)
			T.R[cases[i].idx] = cases[i].v;
		else
			T.t[cases[i].idx - 9] = cases[i].v;
		if (lc_staubli_from_rigid(&T, out) != LC_EINVAL)
			fail_msg("accepted %s", cases[i].desc);
	}
	/* a reflection is orthonormal but not a rotation */
	lc_staubli_to_rigid(p, &T);
	T.R[8] = -1;
	assert_int_equal(lc_staubli_from_rigid(&T, out), LC_EINVAL);
}

/* ------------------------------------------------------ driver options --- */

static void test_options(void **st)
{
	static const struct { const char *desc, *yaml; int rc; const char *msg; } cases[] = {
		{ "empty mapping: defaults", "{}", 0, NULL },
		{ "tcp in full", "transport: tcp\nhost: 10.0.0.2\nport: 5653\nkeepalive: false\n"
				 "timeouts: {reply: 1.0, retries: 3, reconnect: 5, connect: 2}\n"
				 "laser_output: 3\nmax_speed: 100\n", 0, NULL },
		{ "serial in full", "transport: serial\ndevice: /dev/ttyUSB0\nbaud: 38400\nparity: even\n"
				    "stopbits: 2\nflow: rtscts\n", 0, NULL },
		{ "unknown key with its line", "host: a\nbogus: 1\n", LC_EDATA, "test.yaml:2: staubli options: unknown key 'bogus'" },
		{ "unknown timeouts key", "timeouts:\n  reply: 1\n  linger: 2\n", LC_EDATA, ":3: staubli: key 'timeouts': unknown key 'linger'" },
		{ "bad transport", "transport: usb\n", LC_EDATA, "'usb' is not one of tcp, serial" },
		{ "bad parity", "parity: mark\n", LC_EDATA, "'mark' is not one of none, even, odd" },
		{ "stop bits 3", "stopbits: 3\n", LC_EDATA, "3 is outside [1, 2]" },
		{ "port 0", "port: 0\n", LC_EDATA, "outside [1, 65535]" },
		{ "NaN timeout", "timeouts: {reply: .nan}\n", LC_EDATA, "NaN" },
		{ "serial without device", "transport: serial\n", LC_EDATA, "needs 'device'" },
		{ "duplicate key", "port: 1\nport: 2\n", LC_EDATA, "duplicate key 'port'" },
		{ "not a mapping", "[1, 2]\n", LC_EDATA, "expected a mapping" },
		{ "device with tcp", "transport: tcp\ndevice: /dev/ttyS0\n", LC_EDATA,
		  "test.yaml:2: staubli options: 'device' is for transport: serial" },
		{ "host with serial", "transport: serial\ndevice: /dev/ttyS0\nhost: a\n", LC_EDATA,
		  "test.yaml:3: staubli options: 'host' and 'port' are for transport: tcp" },
		{ "empty host", "host: ''\n", LC_EDATA, "staubli: key 'host': empty or too long" },
	};
	for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
		lc_yaml_doc d = { 0 };
		lc_diag diag = { { 0 } };
		staubli s;
		memset(&s, 0, sizeof s);
		assert_int_equal(lc_yaml_load_buffer(&d, "test.yaml", (const unsigned char *)cases[i].yaml,
						     strlen(cases[i].yaml), &diag), 0);
		int rc = parse_options(&d, lc_yaml_root(&d), &s, &diag);
		if (rc != cases[i].rc || (cases[i].msg && !strstr(diag.msg, cases[i].msg)))
			fail_msg("%s: rc %d '%s'", cases[i].desc, rc, diag.msg);
		if (i == 1) {
			assert_int_equal(s.cfg.transport.port, 5653);
			assert_int_equal(s.cfg.transport.keepalive, 0);
			assert_int_equal(s.laser_output, 3);
			assert_true(s.cfg.reconnect_s == 5 && s.cfg.transport.connect_timeout_s == 2);
		}
		if (i == 2)
			assert_true(s.cfg.transport.kind == LC_TRANSPORT_SERIAL && s.cfg.transport.baud == 38400 &&
				    s.cfg.transport.parity == LC_PARITY_EVEN && s.cfg.transport.stopbits == 2 &&
				    s.cfg.transport.flow == LC_FLOW_RTSCTS);
		if (i == 0)
			assert_true(s.cfg.reply_timeout_s == 1.0 && s.cfg.retries == 3);
		lc_yaml_doc_free(&d);
	}
}

/* --check-config's path: the registry's staubli driver checks its options
 * with the parser open uses (a misspelt key, a port out of range) and opens
 * nothing (no emulator runs here: a connect would fail with LC_ELINK). */
static void test_check_options_registry(void **st)
{
	const lc_robot_ops *ops = lc_robot_driver("staubli");
	assert_non_null(ops);
	assert_non_null(ops->check_options);
	static const struct { const char *yaml; int rc; const char *msg; } cases[] = {
		{ "host: 127.0.0.1\nkeepalvie: true\n", LC_EINVAL, "cell.yaml:2: staubli options: unknown key 'keepalvie'" },
		{ "port: 70000\n", LC_EINVAL, "cell.yaml:1: staubli: key 'port': 70000 is outside [1, 65535]" },
		{ "transport: serial\n", LC_EINVAL, "needs 'device'" },
		{ "host: 127.0.0.1\nport: 1\ntimeouts: {connect: 0.01}\n", 0, NULL },
	};
	for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
		lc_yaml_doc d = { 0 };
		lc_diag diag = { { 0 } };
		assert_int_equal(lc_yaml_load_buffer(&d, "cell.yaml", (const unsigned char *)cases[i].yaml,
						     strlen(cases[i].yaml), &diag), 0);
		lc_driver_env env = { .doc = &d, .options = lc_yaml_root(&d), .config_path = "cell.yaml" };
		int rc = ops->check_options(&env, &diag);
		if (rc != cases[i].rc || (cases[i].msg && !strstr(diag.msg, cases[i].msg)))
			fail_msg("case %zu: rc %d '%s'", i, rc, diag.msg);
		lc_yaml_doc_free(&d);
	}
}

/* A move with NaN, inf or an out-of-range number fails before anything is
 * sent: the driver state has no link at all here. */
static void test_move_refused_before_sending(void **st)
{
	staubli s;
	memset(&s, 0, sizeof s);
	s.max_speed = 250;
	static const struct { const char *desc; double p[6]; double v; } cases[] = {
		{ "NaN x", { NAN, 0, 300, 180, 0, 0 }, 100 },
		{ "inf z", { 400, 0, INFINITY, 180, 0, 0 }, 100 },
		{ "NaN angle", { 400, 0, 300, NAN, 0, 0 }, 100 },
		{ "x beyond 10 m", { 20000, 0, 300, 180, 0, 0 }, 100 },
		{ "NaN speed", { 400, 0, 300, 180, 0, 0 }, NAN },
		{ "speed above the limit", { 400, 0, 300, 180, 0, 0 }, 251 },
		{ "zero speed", { 400, 0, 300, 180, 0, 0 }, 0 },
	};
	for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
		lc_rigid T;
		lc_diag d = { { 0 } };
		lc_staubli_to_rigid(cases[i].p, &T);
		if (st_move(&s, &T, cases[i].v, &d) != LC_EINVAL)
			fail_msg("%s: not refused", cases[i].desc);
	}
	assert_int_equal(s.in_motion, 0);
}

int main(void)
{
	test_seed = seed_from_env(clock_seed());
	printf("seed %llu (LC_SEED)\n", (unsigned long long)test_seed);
	const struct CMUnitTest tests[] = {
		CASE("Fletcher-16: published and hand-computed values", test_fletcher16, NULL),
		CASE("framing: exact bytes, the 96-byte limit, refused bodies", test_frame, NULL),
		CASE("unframing: checksum vs syntax errors, seq range", test_unframe, NULL),
		CASE("line assembly: drop before $, resync, overlong, any chunking", test_rx, NULL),
		CASE("line assembly: frames spliced into random garbage all recovered", test_rx_random, NULL),
		CASE("numbers: strict parse, fixed decimals, NaN/inf/range refused", test_numbers, NULL),
		CASE("replies: OK data, ER code+word, malformed", test_reply, NULL),
		CASE("pose: hand-multiplied Rx Ry Rz cases", test_pose_hand_cases, NULL),
		CASE("pose: random round trips incl. gimbal lock", test_pose_round_trip, NULL),
		CASE("pose: non-finite and non-rotations refused", test_pose_refused, NULL),
		CASE("staubli options: every key, errors with file:line", test_options, NULL),
		CASE("staubli check_options (registry): the open parser, nothing opened", test_check_options_registry, NULL),
		CASE("staubli move: bad numbers refused before sending", test_move_refused_before_sending, NULL),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
