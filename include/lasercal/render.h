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
 * saturation, quantisation) into a caller-provided lc_image (8 or 16 bit,
 * grey or RGB). Colour: each channel sees the ambient layer times its
 * ambient response and the laser layer times its laser response (a green
 * laser with crosstalk: laser_rgb = {0.25, 1, 0.35}), with noise and
 * clipping per channel, so that an over-exposed green stripe turns white
 * in its core as a real one does; a Bayer camera's grey mosaic samples one
 * channel per pixel. Scene helpers add the distractors of real cells:
 * straight edges and board margins, a rectangular board, reflections (a
 * weaker copy of a stripe). Spots (a point laser) are rendered alike:
 * lc_canvas_spot. */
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
/* Add a laser spot (a point laser's) to the laser layer: the elliptical
 * Gaussian amplitude * exp(-d^T S^-1 d / 2) at the pixel centres, d the offset
 * from (x, y) (subpixel: its exact centre), S with sigmas sx along angle_deg
 * and sy across (sx = sy: round); src/render/spot.c. */
void lc_canvas_spot(lc_canvas *cv, double x, double y, double sx, double sy, double angle_deg, double amplitude);
/* Add a round Gaussian blob (a specular highlight; to the ambient layer). */
void lc_canvas_blob(lc_canvas *cv, double x, double y, double sigma, double amplitude);
/* Set both layers to `level` inside a rectangle (an occluder). */
void lc_canvas_occlude(lc_canvas *cv, double x0, double y0, double x1, double y1, double level);
/* A straight step edge in the ambient layer along the line through (cx, cy)
 * at angle_deg: `step` DN added on its left side (x right, y down, facing
 * along the angle), the transition a Gaussian-blurred step of width blur px. */
void lc_canvas_edge(lc_canvas *cv, double cx, double cy, double angle_deg, double step, double blur);
/* Multiply both layers by `gain` outside the rectangle [x0, x1] x [y0, y1]
 * (a board on a darker surround: the stripe is dimmer where it runs off). */
void lc_canvas_surround(lc_canvas *cv, double x0, double y0, double x1, double y1, double gain);

typedef struct lc_render_opts {
	double noise;       /* additive Gaussian noise sigma, DN */
	double blur;        /* Gaussian blur sigma of the optical image, px (0 = none) */
	double speckle;     /* multiplicative speckle contrast on the laser light (std) */
	double speckle_grain; /* speckle grain: Gaussian correlation sigma, px (0 = per pixel) */
	double saturation;  /* clip level, DN (0 = the image's maxval) */
	uint64_t seed;
	int antithetic;     /* negate every noise and speckle draw (paired renders cancel the
			     * noise to first order, for bias measurements) */
	/* colour (RGB output, or a Bayer mosaic): the responses of the R, G, B
	 * channels to the laser and to the ambient light; all zero = 1, 1, 1 */
	double laser_rgb[3];
	double ambient_rgb[3];
	int bayer;          /* grey output: 0 plain grey, 1 + lc_bayer: the mosaic of that pattern */
} lc_render_opts;

/* Render the canvas into out (allocated by the caller with lc_image_alloc,
 * same size). The canvas is left unchanged. */
int lc_render_finish(const lc_canvas *cv, const lc_render_opts *opt, lc_image *out, lc_diag *diag);

/* Scenes that look like real cells (src/render/scene.c), for the
 * detector's tests and benchmarks: a stripe (of a laser of some colour) on a
 * surface with what photographs of real cells put next to it. */
typedef enum lc_scene_kind {
	LC_SCENE_CLEAN = 0,   /* the stripe on a plain surface */
	LC_SCENE_EDGE,        /* a bright door-jamb edge beside the stripe, a highlight along its corner */
	LC_SCENE_MARGIN,      /* a white board on a dark surround: its margin beside the stripe, the
			       * stripe running off the board at both ends (dimmer there) */
	LC_SCENE_LINE,        /* a brighter ridge of white light (lamp, printed line) at another angle */
	LC_SCENE_REFLECTION,  /* the stripe's specular reflection: a weaker, wider parallel copy */
	LC_SCENE_WHITE_BOARD, /* a bright white board in room light: the laser's channel clips */
	LC_SCENE_CLIPPED,     /* the surface brightens along the stripe: part of it clips */
	LC_SCENE_BEND,        /* an object under part of the stripe bends it (and is brighter) */
	LC_SCENE_OFF_TARGET,  /* the board holds a third of the stripe; beyond it a dark door
			       * frame with a bright edge beside the stripe */
	LC_SCENE_GLINTS,      /* specular glints and short printed strokes of white light,
			       * brighter than the laser, all over the frame */
	LC_SCENE_COUNT
} lc_scene_kind;
const char *lc_scene_name(int kind);

typedef struct lc_scene_spec {
	int kind;              /* lc_scene_kind */
	int width, height;
	int color;             /* lc_laser_color of the laser */
	int bayer;             /* 0, or 1 + lc_bayer: render the mosaic (into a grey image) */
	double angle;          /* stripe direction, degrees */
	double sigma, amplitude; /* stripe profile sigma (px) and peak (DN in the laser's channel) */
	double noise, ambient; /* sensor noise sigma and the surface's ambient level, DN */
	double ambient_rgb[3]; /* the room light's colour as the camera records it (a white
				* balance that is off: warm or cool light), the channels'
				* responses to the ambient layer; all zero = 1, 1, 1 */
} lc_scene_spec;

/* Render scene sp into img (allocated by the caller: the scene's size, any
 * depth; RGB for a colour frame, grey for a mosaic (sp->bayer) or for the
 * luma of the colour scene, what a user converting to grey feeds the
 * detector) and its laser-off frame into off (same format; may be NULL).
 * truth receives the stripe's centre curve, distractor (may be NULL) that of
 * the most stripe-like distractor (none: n = 0). */
int lc_render_scene(const lc_scene_spec *sp, uint64_t seed, lc_image *img, lc_image *off,
		    lc_polyline *truth, lc_polyline *distractor, lc_diag *diag);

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
