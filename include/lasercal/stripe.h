/* Laser stripe detector: subpixel stripe centres from one frame.
 *
 * Input (src/detect/signal.c): a grey frame as it is; a colour frame is
 * first made into one "laser signal" plane: for a coloured laser the
 * contrast of the laser's channel against the other two (2 G - R - B for
 * green), which white light of any brightness does not have, for a white
 * laser the sum of the channels; a laser-off frame is subtracted channel by
 * channel first. Samples where the laser's channel clips are marked
 * saturated, so that a white core in a green stripe is fitted on its flanks
 * instead of dipping the profile.
 * 1. Coarse, on 4x4 block sums of the frame (minus the laser-off frame when
 *    given): the second difference across the scan direction at steps of 8
 *    and 16 px (narrow, wide and clipped stripes), its noise from a robust
 *    (median) estimate, local maxima per block column and per block row;
 *    candidates with curvature in every direction (round blobs) are dropped,
 *    and so are one-sided responses (a step edge is not a ridge: the rise
 *    on one side must be matched by a fall on the other at some step), and
 *    candidates outside the region of interest or the predicted band.
 *    Dynamic programming chains the candidates of successive block lines
 *    into the highest-scoring stripe (gaps bridged), a trimmed polynomial
 *    through the chain gives the predicted curve; of the two scan
 *    orientations the stronger one is kept, and the one where the stripe is
 *    closer to the scan's normal (slope <= ~1) is preferred. The chain
 *    search is repeated without the chosen chain's candidates: a rival
 *    chain of comparable score (another stripe, a reflection, a bright
 *    line) makes the answer ambiguous.
 * 2. Fine, only in a band around that curve: per image column (stripe
 *    closer to horizontal) or row, the peak near the prediction, initial
 *    centre and width from the half-maximum crossings (from the plateau for a
 *    clipped top: the whole clipped run is loaded first, and in a coloured
 *    laser's signal plane a run is the laser's only when what rises towards
 *    it is laser-coloured, not white light over the clip), the background slope on the flanks (median-smoothed along
 *    the stripe and removed), then a Gaussian least-squares fit
 *    (Levenberg-Marquardt; background, amplitude, centre, width; clipped
 *    samples >= saturation left out). This is the maximum-likelihood centre
 *    and reaches the Cramer-Rao bound in tests/unit/test_detect_accuracy.c.
 * 3. Validation: significance of the amplitude against the noise (median fit
 *    residual), width range, a window that holds the profile, flank slope
 *    consistent with the neighbours' (something else next to the stripe),
 *    flank levels alike on both sides (an edge has a step between them),
 *    position / width / amplitude / residual consistent with the local
 *    medians, inside the predicted band and the region of interest, and per
 *    run of accepted fits: faint ends trimmed (the cap of a stripe that
 *    ends), runs too short or with a bump-shaped amplitude envelope (blobs)
 *    dropped. Fewer than min_length / 3 centres: none. When most fits of the
 *    chosen chain look like an edge, the answer is ambiguous too.
 *
 * Centres are in pixels, pixel (x, y) centred at (x, y), ordered along the
 * stripe (by scan index), about one per column or row. */
#ifndef LASERCAL_STRIPE_H
#define LASERCAL_STRIPE_H

#include <stddef.h>

#include "lasercal/common.h"
#include "lasercal/image.h"
#include "lasercal/model.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct lc_stripe_point {
	double u, v;     /* centre, px */
	double width;    /* fitted Gaussian sigma perpendicular to the stripe, px */
	double strength; /* fitted peak amplitude above the background, DN */
} lc_stripe_point;

/* The laser's colour (lc_stripe_opts.laser_color). */
typedef enum lc_laser_color {
	LC_LASER_WHITE = 0, /* grey: the sum of the channels of a colour frame */
	LC_LASER_RED = 1,
	LC_LASER_GREEN = 2,
	LC_LASER_BLUE = 3,
} lc_laser_color;
/* "white", "red", "green", "blue" -> the colour; -1 for anything else. */
int lc_laser_color_from_name(const char *name);
const char *lc_laser_color_name(int color);

typedef struct lc_stripe_opts {
	const lc_image *background; /* optional laser-off frame, subtracted (same size, depth and channels) */
	double saturation;   /* samples >= this are clipped and left out of fits; 0 = image maxval */
	double min_width;    /* accepted perpendicular sigma range, px (default 0.6 .. 12) */
	double max_width;
	double min_snr;      /* coarse detection threshold, in noise sigmas (default 5) */
	double min_significance; /* per-point amplitude significance (default 6) */
	int min_length;      /* minimum stripe extent, px (default 40) */
	int laser_color;     /* lc_laser_color; used with colour frames (grey ones are grey) */
	/* Where to look (optional). A predicted centre curve: polyline of
	 * predict_n points (2 * predict_n doubles u0 v0 u1 v1 ...), and the band's
	 * half-width (px, > 0): candidates and centres farther from the curve, or
	 * beyond its ends (where the stripe leaves the working plane), are not
	 * the stripe. predict_n >= 2 to use it. */
	const double *predict;
	size_t predict_n;
	double predict_halfwidth;
	double roi[4];       /* region of interest x, y, w, h (px); w or h <= 0: the whole frame */
	double ambiguity;    /* a rival chain with at least this fraction of the chosen one's
			      * score makes the answer ambiguous; 0 (the default): 0.5 when
			      * white light is told apart (a laser-off frame, a coloured laser
			      * in an RGB frame) or a prediction is given, else 0.05 (in a grey
			      * frame a lamp line may outshine the laser many times: a red
			      * laser's luma is a third of its red); > 1: never */
} lc_stripe_opts;

typedef struct lc_stripe_result {
	lc_stripe_point *pts;
	size_t n, cap;
	int vertical;        /* 1: rows were scanned (stripe closer to vertical) */
	double noise;        /* estimated noise sigma, DN (of the laser signal plane for colour) */
	size_t rejected;     /* fits rejected by validation */
	int ambiguous;       /* more than one candidate has comparable evidence (why says what);
			      * pts are those of the one chosen (possibly none) */
	char why[200];       /* the reason of an ambiguous answer, "" otherwise */
	double rival;        /* score of the strongest rival chain / the chosen one's (0: none) */
	size_t edge_like;    /* fits rejected because their flanks have a step between them */
	size_t off_band;     /* fits rejected for lying farther from the prediction than its
			      * half-width (not for lying beyond its ends) */
} lc_stripe_result;

void lc_stripe_opts_default(lc_stripe_opts *o);

/* Working memory reused across frames of any size. */
typedef struct lc_stripe_detector lc_stripe_detector;
lc_stripe_detector *lc_stripe_detector_create(void);
void lc_stripe_detector_free(lc_stripe_detector *d);

/* Detect the stripe. res->n == 0 (and return 0) when the frame has none.
 * LC_EINVAL for a bad image, a background of another size, depth or
 * channels, or bad options (prediction, region of interest, colour). */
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

/* The stripe cell predicts for hand pose `hand` (flange in base) on working
 * plane `plane`: the image of the laser plane's line on that plane through
 * the cell's camera, the part inside the image grown by a quarter of its
 * diagonal (its ends are no ends of the stripe), as a polyline of *n points
 * about 8 px apart (*uv malloc'ed; NULL and n = 0 when no stripe reaches the
 * image). For lc_stripe_opts.predict in a run (the nominal cell). */
int lc_stripe_predict(const lc_cell *cell, int plane, const lc_rigid *hand, double **uv, size_t *n,
		      lc_diag *diag);
/* The same, cut where the line leaves the plane's extent (NULL or unset: no
 * cut): the polyline ends there (about 8 px apart, up to 512 points), and a
 * band built on it cuts the stripe at those ends. *n = 0 when the line
 * misses the extent. */
int lc_stripe_predict_within(const lc_cell *cell, int plane, const lc_rigid *hand, const lc_plane_extent *ext,
			     double **uv, size_t *n, lc_diag *diag);

/* Distance from (u, v) to the polyline uv[0..2n) and whether the nearest
 * point lies beyond its ends (the perpendicular foot falls outside the first
 * or last segment): the band test of lc_stripe_opts.predict. n >= 1. */
double lc_stripe_band_distance(const double *uv, size_t n, double u, double v, int *beyond);

#ifdef __cplusplus
}
#endif
#endif
