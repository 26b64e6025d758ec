/* Laser spot detector (a point laser's spot): one subpixel centre per frame.
 *
 * Input as the stripe detector's (include/lasercal/stripe.h): a grey frame
 * as it is (minus its laser-off frame when given), a colour frame as its
 * laser signal plane (2 L - O1 - O2 for a coloured laser, the channels' sum
 * for white). Samples at or above the saturation level (in the laser's
 * channel, any channel for white) are clipped: left out of the fit.
 * 1. Coarse: box filters on an integral image, the mean of a (2r+1)^2 box
 *    minus the mean of the ring out to 3r (r = 1, 2, 4, 8 px), in units of
 *    its noise (the pixel noise from the median absolute difference of
 *    neighbours); the strongest response over positions and scales is the
 *    candidate, its scale the first guess of the width.
 * 2. Fine: Levenberg-Marquardt least squares of the elliptical Gaussian
 *        f(x, y) = b + A exp(-(p dx^2 + 2 r dx dy + q dy^2) / 2),  dx = x - u, dy = y - v
 *    (7 parameters: background b, amplitude A, centre (u, v), the inverse
 *    covariance [[p, r], [r, q]]) on the unclipped pixels of a window of
 *    3.5 sigma (of the major axis, at least 3 px) around it, re-centred and
 *    refitted until the window holds still. With Gaussian pixel noise this
 *    is the maximum-likelihood centre; tests/unit/test_spot.c compares it
 *    with the Cramer-Rao bound of this model.
 * 3. Validation: amplitude significant against the noise (fit covariance),
 *    width in range, axis ratio at most 4 (a stripe is no spot), centre
 *    inside the image and the window. Then the strongest response farther
 *    than 4 sigma + 3 px from the spot is fitted the same way: a valid spot
 *    with at least `ambiguity` of the chosen one's amplitude makes the answer
 *    ambiguous (the brighter of the two is reported).
 *
 * Pixel (x, y) has its centre at (x, y), as for the stripe detector, the
 * camera model and a dataset's spot: [u, v]. */
#ifndef LASERCAL_SPOT_H
#define LASERCAL_SPOT_H

#include "lasercal/common.h"
#include "lasercal/image.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct lc_spot_opts {
	const lc_image *background; /* optional laser-off frame, subtracted (same size, depth and channels) */
	double saturation;   /* samples >= this are clipped and left out of the fit; 0 = image maxval */
	int laser_color;     /* lc_laser_color (lasercal/stripe.h); used with colour frames */
	double min_snr;      /* coarse detection threshold, noise sigmas of the box response (default 8) */
	double min_significance; /* fitted amplitude / its standard deviation (default 8) */
	double min_width, max_width; /* accepted sigma (each axis), px (default 0.5 .. 25) */
	double ambiguity;    /* a second spot with this fraction of the amplitude or more makes
			      * the answer ambiguous (default 0.5; > 1: never) */
	double roi[4];       /* look only here: x, y, w, h (px); w or h <= 0: the whole frame */
} lc_spot_opts;

void lc_spot_opts_default(lc_spot_opts *o);

typedef struct lc_spot_result {
	int found;           /* 1: u .. sigma_v hold the spot */
	double u, v;         /* centre, px (pixel centres at integers) */
	double width;        /* Gaussian sigma, px: (sigma_major sigma_minor)^(1/2), the sigma of a round spot */
	double strength;     /* peak amplitude above the fitted background, DN (of the laser
			      * signal plane for a colour frame) */
	double background;   /* the fitted background level, DN (for a colour frame on the signal
			      * plane's scale, which is offset to keep negative contrast) */
	double sigma_major, sigma_minor, angle_deg; /* the ellipse: axes' sigmas (px), major axis
						      * direction (deg, x right, y down) */
	double sigma_u, sigma_v; /* the centre's standard deviations from the fit (px) */
	double noise;        /* pixel noise sigma of the frame (signal plane), DN */
	double rms;          /* fit residual RMS, DN */
	int pixels, clipped; /* pixels fitted, clipped pixels left out of the window */
	int ambiguous;       /* a second spot of comparable amplitude (why says where) */
	char why[200];       /* ambiguous: the rival; not found: why not ("" when nothing stood out) */
	double rival;        /* the rival spot's amplitude / the chosen one's (0: none) */
} lc_spot_result;

/* Detect the spot. res->found == 0 (and return 0) when the frame has none.
 * LC_EINVAL for a bad image, a background of another size, depth or
 * channels, or bad options; LC_ENOMEM. */
int lc_spot_detect(const lc_image *img, const lc_spot_opts *opts, lc_spot_result *res, lc_diag *diag);

/* The model the fit uses, for tests (its Cramer-Rao bound) and renderers:
 * parameters LC_SPOT_B .. LC_SPOT_R as above; the value at pixel (x, y) and,
 * when grad is not NULL, its derivatives by the 7 parameters. */
enum { LC_SPOT_B, LC_SPOT_A, LC_SPOT_U, LC_SPOT_V, LC_SPOT_P, LC_SPOT_Q, LC_SPOT_R, LC_SPOT_NPARAM };
double lc_spot_model(const double par[LC_SPOT_NPARAM], double x, double y, double grad[LC_SPOT_NPARAM]);
/* The parameters of a spot at (u, v) with axes' sigmas sx (along angle_deg)
 * and sy, amplitude A over background b. */
void lc_spot_params(double u, double v, double sx, double sy, double angle_deg, double A, double b,
		    double par[LC_SPOT_NPARAM]);

#ifdef __cplusplus
}
#endif
#endif
