/* Time for run loops and drivers: CLOCK_MONOTONIC seconds (the clock frame
 * timestamps and settle times are on) and sleeps that finish what they start. */
#ifndef LASERCAL_CLOCK_H
#define LASERCAL_CLOCK_H

#ifdef __cplusplus
extern "C" {
#endif

/* CLOCK_MONOTONIC, seconds. */
double lc_monotonic_s(void);
/* Sleep s seconds (nothing when s <= 0 or NaN), resumed after signals. */
void lc_sleep_s(double s);
/* Sleep until lc_monotonic_s() >= t. */
void lc_sleep_until(double t);

#ifdef __cplusplus
}
#endif
#endif
