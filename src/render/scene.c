/* Scenes that look like real cells (see include/lasercal/render.h): a laser
 * stripe with what real photographs put next to it, rendered in grey, RGB or
 * as a Bayer mosaic, with its laser-off frame and the exact truth. */
#include <math.h>
#include <string.h>

#include "lasercal/render.h"
#include "lasercal/stripe.h"

static const char *const scene_names[LC_SCENE_COUNT] = {
	"clean", "edge", "margin", "line", "reflection", "white-board", "clipped", "bend", "off-target",
	"glints",
};

const char *lc_scene_name(int kind)
{
	return kind >= 0 && kind < LC_SCENE_COUNT ? scene_names[kind] : "?";
}

/* Channel responses to a laser of this colour (dye filters leak: a green
 * laser reaches R and B at a fraction; white light reaches all equally). */
static void laser_response(int color, double rgb[3])
{
	static const double resp[4][3] = {
		{ 1, 1, 1 }, { 1, 0.12, 0.08 }, { 0.25, 1, 0.35 }, { 0.08, 0.3, 1 },
	};
	int c = color >= 0 && color < 4 ? color : 0;
	memcpy(rgb, resp[c], sizeof resp[c]);
}

/* The straight line through (cx, cy) at angle a (rad) as a polyline across
 * the frame, with a smooth bump of height `bump` px (to the left of the
 * direction) over [s0, s1] of its length when bump != 0. */
static int bent_line(lc_polyline *pl, int W, int H, double cx, double cy, double a, double bump,
		     double s0, double s1)
{
	double L = 1.2 * hypot(W, H), ex = cos(a), ey = sin(a), nx = sin(a), ny = -cos(a);
	pl->n = 0;
	for (double s = -L; s <= L + 1e-9; s += bump != 0 ? 1.0 : 2 * L) {
		double off = 0;
		if (bump != 0 && s > s0 && s < s1) {
			double t = (s - s0) / (s1 - s0); /* a cylinder-like arc, flat ends */
			off = bump * sin(M_PI * t);
		}
		LC_TRY(lc_polyline_push(pl, cx + s * ex + off * nx, cy + s * ey + off * ny));
	}
	return 0;
}

/* The straight segment of the line through (cx, cy) at angle a between
 * parameters s0 and s1. */
static int segment(lc_polyline *pl, double cx, double cy, double a, double s0, double s1)
{
	pl->n = 0;
	LC_TRY(lc_polyline_push(pl, cx + s0 * cos(a), cy + s0 * sin(a)));
	return lc_polyline_push(pl, cx + s1 * cos(a), cy + s1 * sin(a));
}

/* A line of white light (a highlight, a lamp, a printed stroke): the
 * stripe profile along pl added to the ambient layer, which the laser-off
 * frame keeps. */
static int add_light_line(lc_canvas *cv, const lc_polyline *pl, double sigma, double amplitude, lc_diag *diag)
{
	lc_canvas tmp;
	LC_TRY(lc_canvas_init(&tmp, cv->width, cv->height, diag));
	lc_canvas_stripe(&tmp, pl, sigma, amplitude);
	for (size_t i = 0; i < (size_t)cv->width * cv->height; i++)
		cv->bg[i] += tmp.laser[i];
	lc_canvas_free(&tmp);
	return 0;
}

int lc_render_scene(const lc_scene_spec *sp, uint64_t seed, lc_image *img, lc_image *off,
		    lc_polyline *truth, lc_polyline *distractor, lc_diag *diag)
{
	int W = sp->width, H = sp->height;
	if (sp->kind < 0 || sp->kind >= LC_SCENE_COUNT)
		return lc_fail(diag, LC_EINVAL, "scene: kind %d", sp->kind);
	if (img->width != W || img->height != H || (off && !lc_image_same_format(off, img)))
		return lc_fail(diag, LC_EINVAL, "scene: the images do not match the %dx%d scene", W, H);
	lc_render_rng r;
	lc_render_rng_seed(&r, seed);
	double a = sp->angle * M_PI / 180 + 0.05 * (lc_render_rng_uniform(&r) - 0.5);
	double cx = W / 2.0 + 0.1 * W * (lc_render_rng_uniform(&r) - 0.5);
	double cy = H / 2.0 + 0.1 * H * (lc_render_rng_uniform(&r) - 0.5);
	double nx = sin(a), ny = -cos(a); /* left normal of the stripe */
	double A = sp->amplitude, bgl = sp->ambient, D = fmin(W, H);
	lc_canvas cv;
	LC_TRY(lc_canvas_init(&cv, W, H, diag));
	/* ambient: the surface with a gentle gradient of the room's light */
	lc_canvas_background(&cv, bgl, 0.04 * bgl / W * (lc_render_rng_uniform(&r) - 0.5),
			     0.04 * bgl / H * (lc_render_rng_uniform(&r) - 0.5));
	lc_polyline lamp = { 0 };
	int rc = 0;
	double bump = sp->kind == LC_SCENE_BEND ? 0.06 * D * (lc_render_rng_uniform(&r) < 0.5 ? 1 : -1) : 0;
	if ((rc = bent_line(truth, W, H, cx, cy, a, bump, -0.2 * D, 0.25 * D)) < 0)
		goto done;
	if (distractor)
		distractor->n = 0;
	lc_canvas_stripe(&cv, truth, sp->sigma, A);
	double side = lc_render_rng_uniform(&r) < 0.5 ? 1 : -1; /* which side the distractor is on */
	double gap = (0.18 + 0.08 * lc_render_rng_uniform(&r)) * D;
	double px = cx + side * gap * nx, py = cy + side * gap * ny; /* a point beside the stripe */
	switch (sp->kind) {
	case LC_SCENE_EDGE:
		/* a door jamb: a bright wall beyond a darker frame (on the far side
		 * of the edge from the stripe), nearly parallel, with a highlight
		 * along its corner */
		lc_canvas_edge(&cv, px, py, sp->angle + 4 * side + (side < 0 ? 180 : 0), 1.2 * A, 1.0);
		if ((rc = bent_line(&lamp, W, H, px, py, a + 4 * side * M_PI / 180, 0, 0, 0)) < 0)
			goto done;
		if ((rc = add_light_line(&cv, &lamp, 1.2, 0.6 * A, diag)) < 0)
			goto done;
		if (distractor)
			rc = lc_polyline_push(distractor, lamp.pts[0], lamp.pts[1]) < 0 ||
					     lc_polyline_push(distractor, lamp.pts[2], lamp.pts[3]) < 0
				     ? LC_ENOMEM : 0;
		break;
	case LC_SCENE_MARGIN: {
		/* a white board on a dark surround; its margin runs beside the
		 * stripe, the stripe runs off the board at both ends (dimmer) */
		double h = gap, x0 = 0.15 * W, x1 = 0.85 * W;
		for (int y = 0; y < H; y++)
			for (int x = 0; x < W; x++) {
				double d = (x - cx) * nx + (y - cy) * ny;
				int inside = fabs(d) < h && x >= x0 && x <= x1;
				if (!inside) {
					cv.bg[(size_t)y * W + x] *= 0.25f;
					cv.laser[(size_t)y * W + x] *= 0.35f;
				} else {
					cv.bg[(size_t)y * W + x] += (float)(1.2 * A);
				}
			}
		if (distractor)
			rc = segment(distractor, cx + h * nx, cy + h * ny, a, -D, D);
		break;
	}
	case LC_SCENE_LINE: {
		/* a lamp or a printed line: a bright ridge of white light */
		if ((rc = bent_line(&lamp, W, H, px, py, a + (side > 0 ? 0.5 : -0.6), 0, 0, 0)) < 0)
			goto done;
		if ((rc = add_light_line(&cv, &lamp, 1.2 * sp->sigma, 1.3 * A, diag)) < 0)
			goto done;
		if (distractor)
			rc = lc_polyline_push(distractor, lamp.pts[0], lamp.pts[1]) < 0 ||
					     lc_polyline_push(distractor, lamp.pts[2], lamp.pts[3]) < 0
				     ? LC_ENOMEM : 0;
		break;
	}
	case LC_SCENE_REFLECTION: {
		/* the stripe mirrored in a glossy surface: weaker, wider, parallel */
		double g2 = 0.5 * gap;
		if ((rc = segment(&lamp, cx + side * g2 * nx, cy + side * g2 * ny, a + 0.03 * side, -D, D)) < 0)
			goto done;
		lc_canvas_stripe(&cv, &lamp, 1.6 * sp->sigma, 0.3 * A);
		if (distractor)
			rc = segment(distractor, cx + side * g2 * nx, cy + side * g2 * ny, a + 0.03 * side, -D, D);
		break;
	}
	case LC_SCENE_WHITE_BOARD:
		/* a bright white board in room light: the laser adds little to the
		 * grey level, its channel clips in the core */
		{
			/* exposed (as auto exposure would) so that the board's brightest
			 * channel, not green, sits at 0.86 of the range */
			double gmax = 1;
			for (int k = 0; k < 3; k++)
				gmax = fmax(gmax, sp->ambient_rgb[k]);
			for (size_t i = 0; i < (size_t)W * H; i++)
				cv.bg[i] += (float)(img->maxval * 0.86 / gmax - bgl);
		}
		break;
	case LC_SCENE_CLIPPED:
		/* the surface brightens along the stripe: part of it clips */
		for (int y = 0; y < H; y++)
			for (int x = 0; x < W; x++) {
				double s = ((x - cx) * cos(a) + (y - cy) * sin(a)) / D;
				cv.laser[(size_t)y * W + x] *= (float)(1 + 2.5 * (s + 0.5 > 0 ? s + 0.5 : 0));
			}
		break;
	case LC_SCENE_BEND: {
		/* the object: a brighter surface under the bump, edges across the stripe */
		double s0 = -0.2 * D, s1 = 0.25 * D;
		for (int y = 0; y < H; y++)
			for (int x = 0; x < W; x++) {
				double s = (x - cx) * cos(a) + (y - cy) * sin(a);
				double d = (x - cx) * nx + (y - cy) * ny;
				if (s > s0 && s < s1 && fabs(d - 0.5 * bump) < 0.3 * D)
					cv.bg[(size_t)y * W + x] += (float)(0.5 * bgl + 10);
			}
		break;
	}
	case LC_SCENE_OFF_TARGET: {
		/* the board covers a third of the stripe; beyond it a dark door
		 * frame with a bright edge beside the stripe */
		double s_end = -0.15 * D;
		for (int y = 0; y < H; y++)
			for (int x = 0; x < W; x++) {
				double s = (x - cx) * cos(a) + (y - cy) * sin(a);
				if (s > s_end) {
					cv.bg[(size_t)y * W + x] *= 0.4f;
					cv.laser[(size_t)y * W + x] *= 0.3f;
				}
			}
		lc_canvas_edge(&cv, px, py, sp->angle + 3 * side + (side < 0 ? 180 : 0), 1.8 * A, 1.5);
		if (distractor)
			rc = segment(distractor, px, py, a + 3 * side * M_PI / 180, -D, D);
		break;
	}
	case LC_SCENE_GLINTS: {
		/* specular glints (screw heads, a steel edge) and short printed
		 * strokes (text on the board): small, brighter than the laser,
		 * everywhere in the frame, some on the stripe */
		for (int k = 0; k < 14; k++) {
			double x = W * lc_render_rng_uniform(&r), y = H * lc_render_rng_uniform(&r);
			lc_canvas_blob(&cv, x, y, 1.2 + 1.8 * lc_render_rng_uniform(&r),
				       (1.5 + 1.5 * lc_render_rng_uniform(&r)) * A);
		}
		for (int k = 0; k < 6 && rc == 0; k++) {
			double x = W * lc_render_rng_uniform(&r), y = H * lc_render_rng_uniform(&r);
			double len = (0.04 + 0.05 * lc_render_rng_uniform(&r)) * D;
			if ((rc = segment(&lamp, x, y, M_PI * lc_render_rng_uniform(&r), -len / 2, len / 2)) == 0)
				rc = add_light_line(&cv, &lamp, 1.0, 1.5 * A, diag);
		}
		break;
	}
	default:
		break;
	}
	if (rc < 0)
		goto done;
	/* the camera: colour responses, noise, clipping */
	lc_render_opts o = { .noise = sp->noise, .seed = seed * 31 + 7 };
	laser_response(sp->color, o.laser_rgb);
	memcpy(o.ambient_rgb, sp->ambient_rgb, sizeof o.ambient_rgb);
	o.bayer = sp->bayer;
	lc_image rgb = { 0 };
	int grey_of_colour = lc_image_nchannels(img) == 1 && !sp->bayer && sp->color != LC_LASER_WHITE;
	for (int pass = 0; pass < (off ? 2 : 1) && rc == 0; pass++) {
		lc_image *dst = pass == 0 ? img : off;
		if (pass == 1) {
			memset(cv.laser, 0, (size_t)W * H * sizeof(float));
			o.seed = seed * 31 + 8;
		}
		if (grey_of_colour) {
			/* what a user feeds a grey detector: the luma of the colour photo */
			if ((rc = lc_image_alloc_channels(&rgb, W, H, 3, img->bits, img->maxval, diag)) < 0 ||
			    (rc = lc_render_finish(&cv, &o, &rgb, diag)) < 0)
				break;
			lc_image grey = { 0 };
			if ((rc = lc_image_to_grey(&rgb, &grey, diag)) == 0)
				rc = lc_image_copy(dst, &grey, diag);
			lc_image_free(&grey);
			lc_image_free(&rgb);
		} else {
			rc = lc_render_finish(&cv, &o, dst, diag);
		}
	}
done:
	lc_polyline_free(&lamp);
	lc_canvas_free(&cv);
	return rc;
}
