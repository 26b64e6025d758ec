#include "lasercal/yaml_util.h"

#include <errno.h>
#include <float.h>
#include <fcntl.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

/* ---- writing ---- */

const char *lc_yaml_fmt_double(char buf[LC_YAML_NUM_MAX], double v)
{
	if (isnan(v))
		return strcpy(buf, ".nan");
	if (isinf(v))
		return strcpy(buf, v > 0 ? ".inf" : "-.inf");
	char tmp[LC_YAML_NUM_MAX];
	for (int prec = 15; prec <= 17; prec++) {
		snprintf(tmp, sizeof tmp, "%.*g", prec, v);
		if (strtod(tmp, NULL) == v)
			break;
	}
	/* YAML 1.1 resolvers (PyYAML) only take "1.0e-05" as a float, not "1e-05". */
	char *e = strchr(tmp, 'e');
	size_t mant = e ? (size_t)(e - tmp) : strlen(tmp);
	if (memchr(tmp, '.', mant))
		return strcpy(buf, tmp);
	snprintf(buf, LC_YAML_NUM_MAX, "%.*s.0%s", (int)mant, tmp, e ? e : "");
	return buf;
}

void lc_yaml_put_doubles(FILE *f, const double *v, size_t n)
{
	char b[LC_YAML_NUM_MAX];
	fputc('[', f);
	for (size_t i = 0; i < n; i++) {
		if (i)
			fputs(", ", f);
		fputs(lc_yaml_fmt_double(b, v[i]), f);
	}
	fputc(']', f);
}

void lc_yaml_put_string(FILE *f, const char *s)
{
	fputc('"', f);
	for (const unsigned char *p = (const unsigned char *)s; *p; p++) {
		if (*p == '"' || *p == '\\')
			fprintf(f, "\\%c", *p);
		else if (*p < 0x20 || *p == 0x7f)
			fprintf(f, "\\x%02x", *p);
		else
			fputc(*p, f);
	}
	fputc('"', f);
}

/* ---- reading ---- */

int lc_yaml_fail(lc_yaml_doc *d, const yaml_node_t *n, const char *ctx, lc_diag *diag,
		 const char *fmt, ...)
{
	int err = d && d->bad_input ? d->bad_input : LC_EDATA;
	if (!diag)
		return err;
	char what[384];
	va_list ap;
	va_start(ap, fmt);
	vsnprintf(what, sizeof what, fmt, ap);
	va_end(ap);
	const char *file = d && d->file ? d->file : "(yaml)";
	if (n && ctx)
		return lc_fail(diag, err, "%s:%d: %s: %s", file, lc_yaml_line(n), ctx, what);
	if (n)
		return lc_fail(diag, err, "%s:%d: %s", file, lc_yaml_line(n), what);
	if (ctx)
		return lc_fail(diag, err, "%s: %s: %s", file, ctx, what);
	return lc_fail(diag, err, "%s: %s", file, what);
}

void lc_yaml_doc_free(lc_yaml_doc *d)
{
	if (!d)
		return;
	if (d->loaded)
		yaml_document_delete(&d->doc);
	free(d->file);
	memset(d, 0, sizeof *d);
}

yaml_node_t *lc_yaml_root(lc_yaml_doc *d)
{
	return d->loaded ? yaml_document_get_root_node(&d->doc) : NULL;
}

int lc_yaml_line(const yaml_node_t *n)
{
	return n ? (int)n->start_mark.line + 1 : 0;
}

static int scalar_is(const yaml_node_t *n, const char *s)
{
	size_t l = strlen(s);
	return n && n->type == YAML_SCALAR_NODE && n->data.scalar.length == l &&
	       memcmp(n->data.scalar.value, s, l) == 0;
}

yaml_node_t *lc_yaml_map_key(lc_yaml_doc *d, yaml_node_t *map, const char *key)
{
	if (!map || map->type != YAML_MAPPING_NODE)
		return NULL;
	for (yaml_node_pair_t *p = map->data.mapping.pairs.start; p < map->data.mapping.pairs.top; p++) {
		yaml_node_t *k = yaml_document_get_node(&d->doc, p->key);
		if (scalar_is(k, key))
			return k;
	}
	return NULL;
}

yaml_node_t *lc_yaml_map_get(lc_yaml_doc *d, yaml_node_t *map, const char *key)
{
	if (!map || map->type != YAML_MAPPING_NODE)
		return NULL;
	for (yaml_node_pair_t *p = map->data.mapping.pairs.start; p < map->data.mapping.pairs.top; p++) {
		yaml_node_t *k = yaml_document_get_node(&d->doc, p->key);
		if (scalar_is(k, key))
			return yaml_document_get_node(&d->doc, p->value);
	}
	return NULL;
}

int lc_yaml_is_null(const yaml_node_t *n)
{
	if (!n || n->type != YAML_SCALAR_NODE || n->data.scalar.style != YAML_PLAIN_SCALAR_STYLE)
		return 0;
	return scalar_is(n, "") || scalar_is(n, "~") || scalar_is(n, "null") ||
	       scalar_is(n, "Null") || scalar_is(n, "NULL");
}

static int parse_bool(const yaml_node_t *n, int *out)
{
	if (!n || n->type != YAML_SCALAR_NODE || n->data.scalar.style != YAML_PLAIN_SCALAR_STYLE)
		return 0;
	if (scalar_is(n, "true") || scalar_is(n, "True") || scalar_is(n, "TRUE"))
		return *out = 1, 1;
	if (scalar_is(n, "false") || scalar_is(n, "False") || scalar_is(n, "FALSE"))
		return *out = 0, 1;
	return 0;
}

const char *lc_yaml_kind(const yaml_node_t *n)
{
	if (!n)
		return "nothing";
	switch (n->type) {
	case YAML_MAPPING_NODE: return "a mapping";
	case YAML_SEQUENCE_NODE: return "a list";
	case YAML_SCALAR_NODE: break;
	default: return "nothing";
	}
	if (n->data.scalar.style != YAML_PLAIN_SCALAR_STYLE)
		return "a string";
	double v;
	int b;
	if (lc_yaml_is_null(n))
		return "null";
	if (parse_bool(n, &b))
		return "a boolean";
	if (lc_yaml_parse_number((const char *)n->data.scalar.value, n->data.scalar.length, &v))
		return "a number";
	return "a string";
}

typedef struct key_ref {
	const yaml_node_t *k;
	size_t order;
} key_ref;

static int key_eq(const yaml_node_t *a, const yaml_node_t *b)
{
	return a->data.scalar.length == b->data.scalar.length &&
	       memcmp(a->data.scalar.value, b->data.scalar.value, a->data.scalar.length) == 0;
}

static int cmp_key_ref(const void *pa, const void *pb)
{
	const key_ref *a = pa, *b = pb;
	size_t la = a->k->data.scalar.length, lb = b->k->data.scalar.length;
	if (la != lb)
		return la < lb ? -1 : 1;
	int c = memcmp(a->k->data.scalar.value, b->k->data.scalar.value, la);
	if (c)
		return c;
	return (a->order > b->order) - (a->order < b->order);
}

static int dup_fail(lc_yaml_doc *d, const yaml_node_t *later, const yaml_node_t *first,
		    const char *ctx, lc_diag *diag)
{
	return lc_yaml_fail(d, later, ctx, diag, "duplicate key '%.64s' (first at line %d)",
			    (const char *)later->data.scalar.value, lc_yaml_line(first));
}

int lc_yaml_check_map(lc_yaml_doc *d, yaml_node_t *n, const char *ctx, lc_diag *diag)
{
	if (!n || n->type != YAML_MAPPING_NODE)
		return lc_yaml_fail(d, n, ctx, diag, "expected a mapping, got %s", lc_yaml_kind(n));
	yaml_node_pair_t *a0 = n->data.mapping.pairs.start, *top = n->data.mapping.pairs.top;
	size_t np = (size_t)(top - a0);
	if (np <= 16) {
		/* the usual small mapping: pairwise */
		for (yaml_node_pair_t *a = a0; a < top; a++) {
			yaml_node_t *ka = yaml_document_get_node(&d->doc, a->key);
			if (!ka || ka->type != YAML_SCALAR_NODE)
				continue;
			for (yaml_node_pair_t *b = a0; b < a; b++) {
				yaml_node_t *kb = yaml_document_get_node(&d->doc, b->key);
				if (kb && kb->type == YAML_SCALAR_NODE && key_eq(ka, kb))
					return dup_fail(d, ka, kb, ctx, diag);
			}
		}
		return 0;
	}
	/* a big one (only a hostile file): sort, so it stays O(n log n) */
	key_ref *refs = malloc(np * sizeof *refs);
	if (!refs)
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	size_t m = 0;
	for (size_t i = 0; i < np; i++) {
		yaml_node_t *k = yaml_document_get_node(&d->doc, a0[i].key);
		if (k && k->type == YAML_SCALAR_NODE)
			refs[m++] = (key_ref){ k, i };
	}
	qsort(refs, m, sizeof *refs, cmp_key_ref);
	int rc = 0;
	for (size_t i = 1; i < m && rc == 0; i++)
		if (key_eq(refs[i - 1].k, refs[i].k))
			rc = dup_fail(d, refs[i].k, refs[i - 1].k, ctx, diag);
	free(refs);
	return rc;
}

size_t lc_yaml_seq_len(const yaml_node_t *n)
{
	if (!n || n->type != YAML_SEQUENCE_NODE)
		return 0;
	return (size_t)(n->data.sequence.items.top - n->data.sequence.items.start);
}

yaml_node_t *lc_yaml_seq_at(lc_yaml_doc *d, const yaml_node_t *n, size_t i)
{
	if (i >= lc_yaml_seq_len(n))
		return NULL;
	return yaml_document_get_node(&d->doc, n->data.sequence.items.start[i]);
}

static int is_digit(char c)
{
	return c >= '0' && c <= '9';
}

/* 10^0..10^22 are exact doubles: with a significand below 2^53 one IEEE
 * multiply or divide is then correctly rounded (Clinger's fast path); the
 * rest goes to strtod, which is slow on 17-digit input. */
static const double pow10_exact[23] = { 1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
					1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
					1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22 };

const char *lc_yaml_scan_number(const char *s, const char *end, double *out)
{
	const char *p = s;
	int neg = 0;
	if (p < end && (*p == '+' || *p == '-'))
		neg = *p++ == '-';
	if (end - p >= 4 && p[0] == '.' &&
	    (!memcmp(p, ".inf", 4) || !memcmp(p, ".Inf", 4) || !memcmp(p, ".INF", 4))) {
		*out = neg ? -INFINITY : INFINITY;
		return p + 4;
	}
	if (p == s && end - p >= 4 && p[0] == '.' &&
	    (!memcmp(p, ".nan", 4) || !memcmp(p, ".NaN", 4) || !memcmp(p, ".NAN", 4))) {
		*out = NAN;
		return p + 4;
	}
	uint64_t m = 0;
	int nd = 0, digits = 0, scale = 0, exact = 1;
	while (p < end && is_digit(*p)) {
		int dg = *p++ - '0';
		digits++;
		if (m == 0 && dg == 0)
			continue;
		if (nd < 19)
			m = m * 10 + (uint64_t)dg, nd++;
		else
			exact = 0;
	}
	if (p < end && *p == '.') {
		p++;
		while (p < end && is_digit(*p)) {
			int dg = *p++ - '0';
			digits++;
			if (m == 0 && dg == 0) {
				scale--;
				continue;
			}
			if (nd < 19)
				m = m * 10 + (uint64_t)dg, nd++, scale--;
			else
				exact = 0;
		}
	}
	if (!digits)
		return NULL;
	if (p < end && (*p == 'e' || *p == 'E')) {
		p++;
		int eneg = 0, ed = 0, ev = 0;
		if (p < end && (*p == '+' || *p == '-'))
			eneg = *p++ == '-';
		while (p < end && is_digit(*p)) {
			if (ev < 100000)
				ev = ev * 10 + (*p - '0');
			p++, ed++;
		}
		if (!ed)
			return NULL;
		scale += eneg ? -ev : ev;
	}
	if (exact && m == 0) {
		*out = neg ? -0.0 : 0.0;
		return p;
	}
	if (exact && m <= (UINT64_C(1) << 53) && scale >= -22 && scale <= 22) {
		double v = (double)m;
		v = scale < 0 ? v / pow10_exact[-scale] : v * pow10_exact[scale];
		*out = neg ? -v : v;
		return p;
	}
#if LDBL_MANT_DIG == 64 && (defined(__x86_64__) || defined(__i386__))
	/* 17-digit input (what the writers print) on x86: m < 2^64 and 10^|scale|
	 * <= 10^27 are exact in the 64-bit x87 significand, so r is the quotient
	 * correctly rounded to 64 bits. Rounding r to double again is then right
	 * unless r sits exactly halfway between two doubles (its 11 extra bits
	 * are 10000000000): no halfway point can lie strictly between the exact
	 * value and r. That rare case goes to strtod. */
	/* valgrind runs x87 code at double precision: then r is not exact */
	static volatile long double one = 1;
	if (exact && scale >= -27 && scale <= 27 && one + LDBL_EPSILON != one) {
		static const long double p10l[28] = {
			1e0L,  1e1L,  1e2L,  1e3L,  1e4L,  1e5L,  1e6L,  1e7L,  1e8L,  1e9L,
			1e10L, 1e11L, 1e12L, 1e13L, 1e14L, 1e15L, 1e16L, 1e17L, 1e18L, 1e19L,
			1e20L, 1e21L, 1e22L, 1e23L, 1e24L, 1e25L, 1e26L, 1e27L,
		};
		long double r = (long double)m;
		r = scale < 0 ? r / p10l[-scale] : r * p10l[scale];
		uint64_t sig;
		memcpy(&sig, &r, sizeof sig); /* x87 layout: the significand comes first */
		if ((sig & 0x7ff) != 0x400) {
			*out = neg ? -(double)r : (double)r;
			return p;
		}
	}
#endif
	/* The grammar above is a subset of strtod's, so it stops at p too. */
	char *e;
	double v = strtod(s, &e);
	if (e != p)
		return NULL;
	*out = v;
	return p;
}

int lc_yaml_parse_number(const char *s, size_t len, double *out)
{
	double v;
	const char *e = lc_yaml_scan_number(s, s + len, &v);
	if (e != s + len)
		return 0;
	*out = v;
	return 1;
}

int lc_yaml_parse_int(const char *s, size_t len, int *out)
{
	size_t i = 0;
	if (i < len && (s[i] == '+' || s[i] == '-'))
		i++;
	if (i == len)
		return 0;
	for (; i < len; i++)
		if (!is_digit(s[i]))
			return 0;
	errno = 0;
	char *end;
	long v = strtol(s, &end, 10);
	if (end != s + len || errno == ERANGE || v < INT_MIN || v > INT_MAX)
		return 0;
	*out = (int)v;
	return 1;
}

static void snippet(const yaml_node_t *n, char *buf, size_t size)
{
	snprintf(buf, size, "%.40s%s", (const char *)n->data.scalar.value,
		 n->data.scalar.length > 40 ? "..." : "");
}

int lc_yaml_get_double(lc_yaml_doc *d, yaml_node_t *n, const char *ctx, int flags, double *out,
		       lc_diag *diag)
{
	char sn[48];
	if (!n || n->type != YAML_SCALAR_NODE || lc_yaml_is_null(n))
		return lc_yaml_fail(d, n, ctx, diag, "expected a number, got %s", lc_yaml_kind(n));
	snippet(n, sn, sizeof sn);
	if (n->data.scalar.style != YAML_PLAIN_SCALAR_STYLE)
		return lc_yaml_fail(d, n, ctx, diag, "expected a number, got the string \"%s\"", sn);
	if (!lc_yaml_parse_number((const char *)n->data.scalar.value, n->data.scalar.length, out))
		return lc_yaml_fail(d, n, ctx, diag, "expected a number, got '%s'", sn);
	if (!(flags & LC_YAML_ALLOW_NAN) && !isfinite(*out))
		return lc_yaml_fail(d, n, ctx, diag, "expected a finite number, got '%s' (NaN/inf)", sn);
	return 0;
}

int lc_yaml_get_int(lc_yaml_doc *d, yaml_node_t *n, const char *ctx, int *out, lc_diag *diag)
{
	char sn[48];
	double v;
	if (!n || n->type != YAML_SCALAR_NODE || lc_yaml_is_null(n))
		return lc_yaml_fail(d, n, ctx, diag, "expected an integer, got %s", lc_yaml_kind(n));
	snippet(n, sn, sizeof sn);
	if (n->data.scalar.style != YAML_PLAIN_SCALAR_STYLE)
		return lc_yaml_fail(d, n, ctx, diag, "expected an integer, got the string \"%s\"", sn);
	const char *s = (const char *)n->data.scalar.value;
	size_t len = n->data.scalar.length;
	if (lc_yaml_parse_int(s, len, out))
		return 0;
	if (lc_yaml_parse_number(s, len, &v))
		return lc_yaml_fail(d, n, ctx, diag, "expected an integer, got '%s'", sn);
	return lc_yaml_fail(d, n, ctx, diag, "expected an integer, got '%s'", sn);
}

int lc_yaml_get_bool(lc_yaml_doc *d, yaml_node_t *n, const char *ctx, int *out, lc_diag *diag)
{
	if (parse_bool(n, out))
		return 0;
	return lc_yaml_fail(d, n, ctx, diag, "expected true or false, got %s", lc_yaml_kind(n));
}

int lc_yaml_get_doubles(lc_yaml_doc *d, yaml_node_t *n, const char *ctx, int flags, double *out,
			size_t count, lc_diag *diag)
{
	if (!n || n->type != YAML_SEQUENCE_NODE)
		return lc_yaml_fail(d, n, ctx, diag, "expected a list of %zu numbers, got %s", count,
				    lc_yaml_kind(n));
	size_t len = lc_yaml_seq_len(n);
	if (len != count)
		return lc_yaml_fail(d, n, ctx, diag, "expected a list of %zu numbers, got %zu", count,
				    len);
	for (size_t i = 0; i < count; i++) {
		char sub[256];
		snprintf(sub, sizeof sub, "%s[%zu]", ctx ? ctx : "list", i);
		LC_TRY(lc_yaml_get_double(d, lc_yaml_seq_at(d, n, i), sub, flags, &out[i], diag));
	}
	return 0;
}

int lc_yaml_get_string(lc_yaml_doc *d, yaml_node_t *n, const char *ctx, const char **out,
		       lc_diag *diag)
{
	if (!n || n->type != YAML_SCALAR_NODE || lc_yaml_is_null(n))
		return lc_yaml_fail(d, n, ctx, diag, "expected a string, got %s", lc_yaml_kind(n));
	if (strlen((const char *)n->data.scalar.value) != n->data.scalar.length)
		return lc_yaml_fail(d, n, ctx, diag, "string contains a NUL character");
	*out = (const char *)n->data.scalar.value;
	return 0;
}
