#include "lasercal/log.h"

#include <stdarg.h>
#include <stdio.h>

int lc_log_level = LC_LOG_INFO;
const char *lc_log_ident = "lasercald";

static const char *const level_names[] = { "error", "warning", "info", "debug" };
static _Thread_local int thread_cap = -1;

int lc_log_thread_cap(int level)
{
	int prev = thread_cap;
	thread_cap = level;
	return prev;
}

void lc_log_write(int level, const char *fmt, ...)
{
	va_list ap;
	if (thread_cap >= 0 && level > thread_cap)
		return;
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
