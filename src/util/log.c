#include "lasercal/log.h"

#include <stdarg.h>
#include <stdio.h>

int lc_log_level = LC_LOG_INFO;
const char *lc_log_ident = "lasercald";

static const char *const level_names[] = { "error", "warning", "info", "debug" };

void lc_log_write(int level, const char *fmt, ...)
{
	va_list ap;
	if (level < LC_LOG_ERR)
		level = LC_LOG_ERR;
	if (level > LC_LOG_DEBUG)
		level = LC_LOG_DEBUG;
	fprintf(stderr, "%s: %s: ", lc_log_ident, level_names[level]);
	va_start(ap, fmt);
	vfprintf(stderr, fmt, ap);
	va_end(ap);
	fputc('\n', stderr);
}
