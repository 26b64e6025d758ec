/* xoshiro256** seeded by splitmix64, Gaussians by Box-Muller (lasercal/rng.h). */
#include "lasercal/rng.h"

#include <math.h>

static uint64_t splitmix64(uint64_t *x)
{
	uint64_t z = (*x += 0x9e3779b97f4a7c15ULL);
	z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
	z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
	return z ^ (z >> 31);
}

static uint64_t rotl(uint64_t x, int k)
{
	return (x << k) | (x >> (64 - k));
}

void lc_rng_seed(lc_rng *r, uint64_t seed)
{
	uint64_t x = seed;
	for (int i = 0; i < 4; i++)
		r->s[i] = splitmix64(&x);
	r->has_spare = 0;
	r->spare = 0;
}

static uint64_t rng_next(lc_rng *r)
{
	uint64_t *s = r->s;
	uint64_t result = rotl(s[1] * 5, 7) * 9;
	uint64_t t = s[1] << 17;
	s[2] ^= s[0];
	s[3] ^= s[1];
	s[1] ^= s[2];
	s[0] ^= s[3];
	s[2] ^= t;
	s[3] = rotl(s[3], 45);
	return result;
}

double lc_rng_uniform(lc_rng *r)
{
	/* top 53 bits: every double in [0, 1) on a 2^-53 grid */
	return (double)(rng_next(r) >> 11) * 0x1.0p-53;
}

double lc_rng_gauss(lc_rng *r)
{
	if (r->has_spare) {
		r->has_spare = 0;
		return r->spare;
	}
	/* 1 - U is in (0, 1], so the log is finite */
	double u1 = 1.0 - lc_rng_uniform(r), u2 = lc_rng_uniform(r);
	double rad = sqrt(-2.0 * log(u1));
	r->spare = rad * sin(2 * M_PI * u2);
	r->has_spare = 1;
	return rad * cos(2 * M_PI * u2);
}
