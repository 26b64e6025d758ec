#include "lasercal/common.h"

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

const char *lc_strerror(int err)
{
	switch (err) {
	case LC_OK: return "success";
	case LC_ENOMEM: return "out of memory";
	case LC_EIO: return "input/output error";
	case LC_EDATA: return "malformed data";
	case LC_EINVAL: return "invalid argument";
	case LC_EDEGENERATE: return "data cannot determine the solution";
	case LC_ENOCONV: return "solver did not converge";
	case LC_ELINK: return "link or device failure";
	case LC_ETIMEOUT: return "timed out";
	case LC_EINTERNAL: return "internal error";
	case LC_EABORTED: return "aborted";
	default: return "unknown error";
	}
}

int lc_exit_code(int err)
{
	switch (err) {
	case LC_OK: return LC_EXIT_OK;
	case LC_EINVAL: return LC_EXIT_USAGE;
	case LC_ELINK:
	case LC_ETIMEOUT: return LC_EXIT_HW;
	case LC_EDATA:
	case LC_EIO:
	case LC_EDEGENERATE: /* the data cannot determine the cell: the dataset's fault */
		return LC_EXIT_DATA;
	case LC_EABORTED: /* a run stopped on request did not calibrate */
	default: return LC_EXIT_FAILED;
	}
}

int lc_fail(lc_diag *diag, int err, const char *fmt, ...)
{
	if (diag) {
		va_list ap;
		va_start(ap, fmt);
		vsnprintf(diag->msg, sizeof diag->msg, fmt, ap);
		va_end(ap);
	}
	return err;
}

void lc_utc_stamp(char *buf, size_t len)
{
	time_t t = time(NULL);
	struct tm tm;
	gmtime_r(&t, &tm);
	strftime(buf, len, "%Y%m%dT%H%M%SZ", &tm);
}

int lc_parse_number_list(const char *s, double *out, int max)
{
	int n = 0;
	for (const char *p = s; *p;) {
		char *end = NULL;
		errno = 0;
		double v = strtod(p, &end);
		if (n == max || end == p || errno || !isfinite(v))
			return -1;
		out[n++] = v;
		p = end;
		if (*p == ',')
			p++;
		else if (*p)
			return -1;
	}
	return n;
}
