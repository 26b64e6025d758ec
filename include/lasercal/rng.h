/* Deterministic Gaussian random numbers (xoshiro256** + Box-Muller), so that
 * every test, benchmark and randomised search can print and replay its seed.
 * Implemented in src/util/rng.c. */
#ifndef LASERCAL_RNG_H
#define LASERCAL_RNG_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct lc_rng {
	uint64_t s[4];
	int has_spare;
	double spare;
} lc_rng;
void lc_rng_seed(lc_rng *r, uint64_t seed);
double lc_rng_uniform(lc_rng *r);  /* [0, 1) */
double lc_rng_gauss(lc_rng *r);    /* N(0, 1) */

#ifdef __cplusplus
}
#endif
#endif
