/* Laser stripe detector: subpixel stripe centres from one grey frame.
 *
 * Method: a coarse search on a 4x4 block-sum image (ridge response across
 * the stripe, per block column and per block row, chained by dynamic
 * programming into the dominant stripe, a robust smooth curve through the
 * chain, the better of the two scan orientations); then, only in a band
 * around that curve, a Gaussian least-squares fit (background, amplitude,
 * centre, width; saturated samples left out) of the cross-profile of every
 * image column (stripe closer to horizontal) or row (closer to vertical),
 * followed by validation (significance, width, continuity). Centres are in
 * pixels, pixel (x, y) centred at (x, y), ordered along the stripe. */
#ifndef LASERCAL_STRIPE_H
#define LASERCAL_STRIPE_H

#include <stddef.h>

#include "lasercal/common.h"
#include "lasercal/image.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct lc_stripe_point {
	double u, v;     /* centre, px */
	double width;    /* fitted Gaussian sigma perpendicular to the stripe, px */
	double strength; /* fitted peak amplitude above the background, DN */
} lc_stripe_point;

typedef struct lc_stripe_opts {
	const lc_image *background; /* optional laser-off frame, subtracted (same size and depth) */
	double saturation;   /* samples >= this are clipped and left out of fits; 0 = image maxval */
	double min_width;    /* accepted perpendicular sigma range, px (default 0.6 .. 12) */
	double max_width;
	double min_snr;      /* coarse detection threshold, in noise sigmas (default 5) */
	double min_significance; /* per-point amplitude significance (default 6) */
	int min_length;      /* minimum stripe extent, px (default 40) */
} lc_stripe_opts;

typedef struct lc_stripe_result {
	lc_stripe_point *pts;
	size_t n, cap;
	int vertical;        /* 1: rows were scanned (stripe closer to vertical) */
	double noise;        /* estimated noise sigma, DN */
	size_t rejected;     /* fits rejected by validation */
} lc_stripe_result;

void lc_stripe_opts_default(lc_stripe_opts *o);

/* Working memory reused across frames of any size. */
typedef struct lc_stripe_detector lc_stripe_detector;
lc_stripe_detector *lc_stripe_detector_create(void);
void lc_stripe_detector_free(lc_stripe_detector *d);

/* Detect the stripe. res->n == 0 (and return 0) when the frame has none.
 * LC_EINVAL for a bad image or a background of another size or depth. */
int lc_stripe_detect(lc_stripe_detector *d, const lc_image *img, const lc_stripe_opts *opts,
		     lc_stripe_result *res, lc_diag *diag);
/* One-shot form (allocates its own working memory). */
int lc_stripe_detect_once(const lc_image *img, const lc_stripe_opts *opts, lc_stripe_result *res,
			  lc_diag *diag);
void lc_stripe_result_free(lc_stripe_result *res);

/* For datasets (--solve on samples with an image but no points): read
 * `path` (and the laser-off frame `background_path`, may be NULL), detect,
 * and return the centres as 2 * n doubles u0 v0 u1 v1 ... (malloc'ed; NULL
 * and n = 0 when no stripe is found, which is not an error). LC_EIO /
 * LC_EDATA with diag naming the file for unreadable, corrupt or mismatched
 * images. */
int lc_stripe_detect_file(const char *path, const char *background_path, const lc_stripe_opts *opts,
			  double **uv, size_t *n, lc_diag *diag);

#ifdef __cplusplus
}
#endif
#endif
