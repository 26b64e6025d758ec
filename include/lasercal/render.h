/* Laser stripe renderer with exact ground truth.
 *
 * A stripe is a centre curve in pixel coordinates (a polyline, pixel (x, y)
 * has its centre at (x, y)); its intensity at a pixel centre p is
 *     amplitude * exp(-d(p)^2 / (2 sigma^2)),  d(p) = distance from p to the polyline,
 * so the polyline is the exact centre of the rendered profile. Geometry
 * helpers make polylines from an image-space line or from a 3D line through
 * the camera model (with distortion: lc_camera_distort).
 *
 * Pipeline: lc_canvas (float optical image: background, stripes, blobs) ->
 * lc_render_finish (blur, speckle on the laser light, additive noise,
 * saturation, quantisation) into a caller-provided lc_image (8 or 16 bit). */
#ifndef LASERCAL_RENDER_H
#define LASERCAL_RENDER_H

#include <stddef.h>
#include <stdint.h>

#include "lasercal/common.h"
#include "lasercal/image.h"
#include "lasercal/model.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct lc_polyline {
	double *pts; /* 2 * n: x0 y0 x1 y1 ... */
	size_t n, cap;
} lc_polyline;

void lc_polyline_free(lc_polyline *pl);
int lc_polyline_push(lc_polyline *pl, double x, double y);
/* Length of the part of the polyline inside the box [x0, x1] x [y0, y1]. */
double lc_polyline_length_in(const lc_polyline *pl, double x0, double y0, double x1, double y1);
/* Distance from (x, y) to the polyline; *signed_d (may be NULL) is positive
 * on the left of the nearest segment's direction (x right, y down). */
double lc_polyline_distance(const lc_polyline *pl, double x, double y, double *signed_d);

/* The straight line through (cx, cy) at angle_deg (0 = along +x, 90 = along
 * +y), long enough to cross a width x height image: two far end points. */
int lc_render_line(lc_polyline *pl, int width, int height, double cx, double cy, double angle_deg);
/* The image of the 3D line p0 + s dir (camera frame, mm) through camera cam,
 * with distortion, sampled every ~step_px pixels (0: 1 px), the part that
 * falls inside the image grown by margin_px. LC_EDEGENERATE when it does not
 * reach the image. */
int lc_render_camera_line(lc_polyline *pl, const lc_camera *cam, const double p0[3],
			  const double dir[3], double step_px, double margin_px);
/* The same for a base-frame line seen by cell's camera. */
int lc_render_base_line(lc_polyline *pl, const lc_cell *cell, const double p0[3],
			const double dir[3], double step_px, double margin_px);

/* Float optical image in DN. */
typedef struct lc_canvas {
	int width, height;
	float *bg;    /* ambient light, unaffected by speckle */
	float *laser; /* laser light (stripes, reflections); speckle multiplies it */
} lc_canvas;

int lc_canvas_init(lc_canvas *cv, int width, int height, lc_diag *diag);
void lc_canvas_free(lc_canvas *cv);
/* Zero both layers. */
void lc_canvas_clear(lc_canvas *cv);
/* bg = level + gx (x - w/2) + gy (y - h/2). */
void lc_canvas_background(lc_canvas *cv, double level, double gx, double gy);
/* Add a Gaussian stripe along pl (to the laser layer). */
void lc_canvas_stripe(lc_canvas *cv, const lc_polyline *pl, double sigma, double amplitude);
/* Add a round Gaussian blob (a specular highlight; to the ambient layer). */
void lc_canvas_blob(lc_canvas *cv, double x, double y, double sigma, double amplitude);
/* Set both layers to `level` inside a rectangle (an occluder). */
void lc_canvas_occlude(lc_canvas *cv, double x0, double y0, double x1, double y1, double level);

typedef struct lc_render_opts {
	double noise;       /* additive Gaussian noise sigma, DN */
	double blur;        /* Gaussian blur sigma of the optical image, px (0 = none) */
	double speckle;     /* multiplicative speckle contrast on the laser light (std) */
	double speckle_grain; /* speckle grain: Gaussian correlation sigma, px (0 = per pixel) */
	double saturation;  /* clip level, DN (0 = the image's maxval) */
	uint64_t seed;
	int antithetic;     /* negate every noise and speckle draw (paired renders cancel the
			     * noise to first order, for bias measurements) */
} lc_render_opts;

/* Render the canvas into out (allocated by the caller with lc_image_alloc,
 * same size). The canvas is left unchanged. */
int lc_render_finish(const lc_canvas *cv, const lc_render_opts *opt, lc_image *out, lc_diag *diag);

/* Deterministic random numbers for renders (splitmix64 + Box-Muller). */
typedef struct lc_render_rng {
	uint64_t s;
	int has_spare;
	double spare;
} lc_render_rng;
void lc_render_rng_seed(lc_render_rng *r, uint64_t seed);
double lc_render_rng_uniform(lc_render_rng *r);
double lc_render_rng_gauss(lc_render_rng *r);

#ifdef __cplusplus
}
#endif
#endif
