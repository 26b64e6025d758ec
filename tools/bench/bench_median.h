/* The median the point-laser benches report (bench_point, bench_compare). */
#ifndef LASERCAL_BENCH_MEDIAN_H
#define LASERCAL_BENCH_MEDIAN_H

#include <math.h>
#include <stdlib.h>

static inline int bench_cmp_double(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;
	return (x > y) - (x < y);
}

/* Median of the first n of v (sorted in place); NaN when n = 0. */
static inline double median(double *v, int n)
{
	if (n == 0)
		return NAN;
	qsort(v, (size_t)n, sizeof *v, bench_cmp_double);
	return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

#endif
