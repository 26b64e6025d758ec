/* Laser stripe detector: subpixel stripe centres from one grey frame.
 *
 * Method (src/detect/detect.c):
 * 1. Coarse, on 4x4 block sums of the frame (minus the laser-off frame when
 *    given): the second difference across the scan direction at steps of 8
 *    and 16 px (narrow, wide and clipped stripes), its noise from a robust
 *    (median) estimate, local maxima per block column and per block row;
 *    candidates with curvature in every direction (round blobs) are dropped.
 *    Dynamic programming chains the candidates of successive block lines
 *    into the highest-scoring stripe (gaps bridged), a trimmed polynomial
 *    through the chain gives the predicted curve; of the two scan
 *    orientations the stronger one is kept, and the one where the stripe is
 *    closer to the scan's normal (slope <= ~1) is preferred.
 * 2. Fine, only in a band around that curve: per image column (stripe
 *    closer to horizontal) or row, the peak near the prediction, initial
 *    centre and width from the half-maximum crossings (from the plateau for a
 *    clipped top), the background slope on the flanks (median-smoothed along
 *    the stripe and removed), then a Gaussian least-squares fit
 *    (Levenberg-Marquardt; background, amplitude, centre, width; clipped
 *    samples >= saturation left out). This is the maximum-likelihood centre
 *    and reaches the Cramer-Rao bound in tests/unit/test_detect_accuracy.c.
 * 3. Validation: significance of the amplitude against the noise (median fit
 *    residual), width range, a window that holds the profile, flank slope
 *    consistent with the neighbours' (something else next to the stripe),
 *    position / width / amplitude / residual consistent with the local
 *    medians, and per run of accepted fits: faint ends trimmed (the cap of a
 *    stripe that ends), runs too short or with a bump-shaped amplitude
 *    envelope (blobs) dropped. Fewer than min_length / 3 centres: none.
 *
 * Centres are in pixels, pixel (x, y) centred at (x, y), ordered along the
 * stripe (by scan index), about one per column or row. */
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
