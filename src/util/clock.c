#include "lasercal/clock.h"

#include <errno.h>
#include <time.h>

double lc_monotonic_s(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (double)ts.tv_sec + ts.tv_nsec * 1e-9;
}

void lc_sleep_s(double s)
{
	if (!(s > 0))
		return;
	struct timespec ts = { .tv_sec = (time_t)s, .tv_nsec = (long)((s - (double)(time_t)s) * 1e9) };
	if (ts.tv_nsec >= 1000000000L)
		ts.tv_nsec = 999999999L;
	while (nanosleep(&ts, &ts) != 0 && errno == EINTR)
		;
}

void lc_sleep_until(double t)
{
	/* +1 ns per round: a sleep cut short by rounding ends the loop next time */
	for (double left = t - lc_monotonic_s(); left > 0; left = t - lc_monotonic_s())
		lc_sleep_s(left + 1e-9);
}
