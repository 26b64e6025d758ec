/* Simulated camera: renders frames of the TRUE scene of the simulated cell
 * (src/sim/world.c) with the stripe renderer (src/render): the stripe where
 * the laser plane at the true hand pose meets the working plane in place,
 * seen through the true camera with its distortion, over a flat background,
 * with sensor noise. It brings the true cell to the world (its options) and
 * renders the world's state: the hand where the arm really is (the pose
 * perturbed by the arm's positioning error, once per pose: a retried capture
 * at the same pose sees the same hand), the laser, the plane in place.
 * A point laser's cell (cell: paper-sim-point) gets its spot instead of a
 * stripe: a round Gaussian of spot_sigma px where the ray meets the plane.
 * Options: config/sim.yaml. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "lasercal/clock.h"
#include "lasercal/config.h"
#include "lasercal/driver.h"
#include "lasercal/log.h"
#include "lasercal/render.h"
#include "lasercal/sim_world.h"
#include "lasercal/synth.h"

#define OPT_PATH "camera.options"
#define MAX_NO_STRIPE LC_SIM_WORLD_MAX_HIDDEN

typedef struct sim_camera_opts {
	lc_cell truth;
	double exposure, stripe_sigma, spot_sigma, background, noise, speckle, blur;
	int bits;
	int has_hand_noise_mm, has_hand_noise_deg; /* the arm's error: own keys, else the sim robot's */
	double hand_noise_mm, hand_noise_deg;
	uint64_t seed;
	uint64_t fail_after_frames; /* 0: never; else capture fails like a vanished device */
	double frame_time_s;        /* a capture takes at least this long (exposure, readout) */
	uint64_t no_stripe[MAX_NO_STRIPE];
	size_t n_no_stripe;
	/* a specular reflection of the stripe (a distractor): a parallel copy
	 * reflection_px to its left in the image, reflection_gain x as bright,
	 * from pose reflection_from_pose of the plan on; 0 px = none */
	double reflection_px, reflection_gain;
	uint64_t reflection_from_pose;
} sim_camera_opts;

typedef struct sim_camera {
	sim_camera_opts o;
	lc_sim_world *world;
	lc_canvas cv;
	lc_image img;
	lc_polyline pl, refl;
	uint64_t frames;
} sim_camera;

static const char *const camera_keys[] = {
	"cell",  "camera",	"laser_in_hand", "working_planes", "exposure",
	"stripe_sigma", "spot_sigma", "background", "noise", "speckle", "blur", "bits",
	"hand_noise_mm", "hand_noise_deg", "seed", "no_stripe_poses", "fail_after_frames",
	"frame_time_s", "reflection_px", "reflection_gain", "reflection_from_pose", NULL,
};

static int parse_opts(const lc_driver_env *env, sim_camera_opts *o, lc_diag *diag)
{
	memset(o, 0, sizeof *o);
	o->exposure = 180;
	o->stripe_sigma = 1.5;
	o->spot_sigma = 2.0;
	o->background = 12;
	o->noise = 1.5;
	o->bits = 8;
	o->seed = 1;
	lc_yaml_doc *d = env->doc;
	yaml_node_t *m = env->options;
	LC_TRY(lc_config_check_keys(d, m, OPT_PATH, camera_keys, diag));

	const char *cell = NULL;
	LC_TRY(lc_config_opt_string(d, m, OPT_PATH, "cell", &cell, diag));
	if (cell) {
		if (lc_synth_cell(cell, &o->truth) < 0) {
			char names[128] = "";
			for (const char *const *n = lc_synth_cell_names; *n; n++) {
				size_t l = strlen(names);
				snprintf(names + l, sizeof names - l, "%s%s", l ? ", " : "", *n);
			}
			return lc_fail(diag, LC_EINVAL, "%s:%d: key '" OPT_PATH ".cell': unknown cell '%.40s' (known: %s)",
				       d->file, lc_yaml_line(lc_yaml_map_get(d, m, "cell")), cell, names);
		}
	} else if (env->nominal) {
		o->truth = *env->nominal;
	} else {
		return lc_fail(diag, LC_EINVAL,
			       "sim camera: no key '" OPT_PATH ".cell' and no nominal cell to take as the truth");
	}
	/* the run detects what the nominal cell's laser draws: a stripe or a spot */
	if (cell && env->nominal && o->truth.laser != env->nominal->laser)
		return lc_fail(diag, LC_EINVAL, "%s:%d: key '" OPT_PATH ".cell': '%.40s' has a %s laser, but cell.laser is %s",
			       d->file, lc_yaml_line(lc_yaml_map_get(d, m, "cell")), cell,
			       o->truth.laser == LC_LASER_POINT ? "point" : "line",
			       env->nominal->laser == LC_LASER_POINT ? "point" : "line");
	LC_TRY(lc_config_cell_overrides(d, m, OPT_PATH, &o->truth, diag));

	LC_TRY(lc_config_opt_double(d, m, OPT_PATH, "exposure", 0, 1e6, &o->exposure, diag));
	LC_TRY(lc_config_opt_double(d, m, OPT_PATH, "stripe_sigma", 0.3, 20, &o->stripe_sigma, diag));
	LC_TRY(lc_config_opt_double(d, m, OPT_PATH, "spot_sigma", 0.5, 20, &o->spot_sigma, diag));
	LC_TRY(lc_config_opt_double(d, m, OPT_PATH, "background", 0, 1e6, &o->background, diag));
	LC_TRY(lc_config_opt_double(d, m, OPT_PATH, "noise", 0, 1e5, &o->noise, diag));
	LC_TRY(lc_config_opt_double(d, m, OPT_PATH, "speckle", 0, 1, &o->speckle, diag));
	LC_TRY(lc_config_opt_double(d, m, OPT_PATH, "blur", 0, 10, &o->blur, diag));
	int present = lc_config_opt_int(d, m, OPT_PATH, "bits", 8, 16, &o->bits, diag);
	LC_TRY(present);
	if (o->bits != 8 && o->bits != 16)
		return lc_fail(diag, LC_EINVAL, "%s:%d: key '" OPT_PATH ".bits': %d, must be 8 or 16",
			       d->file, lc_yaml_line(lc_yaml_map_get(d, m, "bits")), o->bits);
	double maxval = o->bits == 8 ? 255 : 65535;
	if (o->background + o->exposure > 4 * maxval)
		return lc_fail(diag, LC_EINVAL,
			       "%s:%d: key '" OPT_PATH ".exposure': %g DN over a %g DN background saturates a %d-bit image far beyond its %g DN",
			       d->file, lc_yaml_line(lc_yaml_map_get(d, m, "exposure")), o->exposure,
			       o->background, o->bits, maxval);

	/* The arm's error: own keys (an arm that is not the sim robot), else the
	 * sim robot brings its own to the world. */
	int has_mm = lc_config_opt_double(d, m, OPT_PATH, "hand_noise_mm", 0, 10, &o->hand_noise_mm, diag);
	LC_TRY(has_mm);
	int has_deg = lc_config_opt_double(d, m, OPT_PATH, "hand_noise_deg", 0, 5, &o->hand_noise_deg, diag);
	LC_TRY(has_deg);
	o->has_hand_noise_mm = has_mm;
	o->has_hand_noise_deg = has_deg;
	LC_TRY(lc_config_opt_u64(d, m, OPT_PATH, "seed", &o->seed, diag));
	LC_TRY(lc_config_opt_u64(d, m, OPT_PATH, "fail_after_frames", &o->fail_after_frames, diag));
	LC_TRY(lc_config_opt_double(d, m, OPT_PATH, "frame_time_s", 0, 10, &o->frame_time_s, diag));
	o->reflection_gain = 2.5;
	LC_TRY(lc_config_opt_double(d, m, OPT_PATH, "reflection_px", -1e4, 1e4, &o->reflection_px, diag));
	LC_TRY(lc_config_opt_double(d, m, OPT_PATH, "reflection_gain", 0, 10, &o->reflection_gain, diag));
	LC_TRY(lc_config_opt_u64(d, m, OPT_PATH, "reflection_from_pose", &o->reflection_from_pose, diag));

	yaml_node_t *ns = lc_yaml_map_get(d, m, "no_stripe_poses");
	if (ns) {
		if (ns->type != YAML_SEQUENCE_NODE || lc_yaml_seq_len(ns) > MAX_NO_STRIPE)
			return lc_fail(diag, LC_EINVAL,
				       "%s:%d: key '" OPT_PATH ".no_stripe_poses': expected a list of up to %d pose indices",
				       d->file, lc_yaml_line(ns), MAX_NO_STRIPE);
		for (size_t i = 0; i < lc_yaml_seq_len(ns); i++) {
			char ctx[64];
			int v;
			snprintf(ctx, sizeof ctx, "key '" OPT_PATH ".no_stripe_poses'[%zu]", i);
			LC_TRY(lc_yaml_get_int(d, lc_yaml_seq_at(d, ns, i), ctx, &v, diag));
			if (v < 0)
				return lc_fail(diag, LC_EINVAL, "%s:%d: %s: %d is negative", d->file,
					       lc_yaml_line(ns), ctx, v);
			o->no_stripe[o->n_no_stripe++] = (uint64_t)v;
		}
	}
	return 0;
}

static int sim_check_options(const lc_driver_env *env, lc_diag *diag)
{
	sim_camera_opts o;
	return parse_opts(env, &o, diag);
}

static void sim_close(void *state)
{
	sim_camera *c = state;
	if (!c)
		return;
	lc_canvas_free(&c->cv);
	lc_image_free(&c->img);
	lc_polyline_free(&c->pl);
	lc_polyline_free(&c->refl);
	lc_sim_world_release(c->world);
	free(c);
}

static int sim_open(const lc_driver_env *env, void **state, lc_diag *diag)
{
	*state = NULL;
	sim_camera *c = calloc(1, sizeof *c);
	if (!c)
		return lc_fail(diag, LC_ENOMEM, "sim camera: out of memory");
	int rc = parse_opts(env, &c->o, diag);
	if (rc == 0)
		rc = lc_sim_world_attach(env, &c->world, diag);
	if (rc == 0)
		rc = lc_canvas_init(&c->cv, c->o.truth.camera.width, c->o.truth.camera.height, diag);
	if (rc == 0)
		rc = lc_image_alloc(&c->img, c->o.truth.camera.width, c->o.truth.camera.height,
				    c->o.bits, 0, diag);
	if (rc < 0) {
		sim_close(c);
		return rc;
	}
	lc_sim_world_set_truth(c->world, &c->o.truth);
	lc_sim_world_set_seed(c->world, c->o.seed);
	lc_sim_world_set_camera_noise(c->world, c->o.has_hand_noise_mm, c->o.hand_noise_mm,
				      c->o.has_hand_noise_deg, c->o.hand_noise_deg);
	lc_sim_world_set_hidden(c->world, c->o.no_stripe, c->o.n_no_stripe);
	*state = c;
	return 0;
}

static void sim_frame_size(void *state, int *width, int *height)
{
	const sim_camera *c = state;
	*width = c->o.truth.camera.width;
	*height = c->o.truth.camera.height;
}

/* Which noise this frame gets: the pose's index and the laser's state (frames
 * before the arm has been anywhere: their own stream). So a run resumed, a
 * pre-flight frame or a feeder that renders each pose laser on and off, as
 * often as it likes, sees the frames an uninterrupted in-process run sees at
 * the same poses; a capture again at the same pose sees the same frame. */
static uint64_t noise_stream(const sim_camera *c, const lc_sim_scene *sc)
{
	if (!sc->have_arm)
		return UINT64_C(1) << 63 | c->frames;
	return sc->pose << 1 | (uint64_t)(sc->laser_on != 0);
}

/* The stripe's reflection: its polyline moved reflection_px along the
 * left normal of its chord (x right, y down), a little wider. */
static int add_reflection(sim_camera *c)
{
	const lc_polyline *pl = &c->pl;
	if (pl->n < 2)
		return 0;
	double dx = pl->pts[2 * (pl->n - 1)] - pl->pts[0], dy = pl->pts[2 * (pl->n - 1) + 1] - pl->pts[1];
	double len = hypot(dx, dy);
	if (!(len > 0))
		return 0;
	double nx = dy / len * c->o.reflection_px, ny = -dx / len * c->o.reflection_px;
	c->refl.n = 0;
	for (size_t k = 0; k < pl->n; k++)
		LC_TRY(lc_polyline_push(&c->refl, pl->pts[2 * k] + nx, pl->pts[2 * k + 1] + ny));
	lc_canvas_stripe(&c->cv, &c->refl, 1.3 * c->o.stripe_sigma, c->o.reflection_gain * c->o.exposure);
	return 0;
}

static int sim_capture(void *state, double not_before, lc_frame *frame, lc_diag *diag)
{
	sim_camera *c = state;
	/* Fault injection: the camera is gone after N frames (the error a V4L2
	 * device that vanished mid-run gives). */
	if (c->o.fail_after_frames && c->frames >= c->o.fail_after_frames)
		return lc_fail(diag, LC_ELINK, "sim camera: device lost (ENODEV after %llu frames: fail_after_frames)",
			       (unsigned long long)c->frames);
	/* A fresh exposure: never one that started before not_before. */
	lc_sleep_until(not_before);
	double ts = lc_monotonic_s();
	lc_canvas_clear(&c->cv);
	lc_canvas_background(&c->cv, c->o.background, 0, 0);
	lc_sim_scene sc;
	lc_sim_world_scene(c->world, &sc);
	const lc_cell *truth = sc.truth;
	if (truth && sc.have_arm && sc.laser_on && !sc.hidden) {
		if (sc.plane < 0 || sc.plane >= truth->n_planes)
			return lc_fail(diag, LC_EINVAL, "sim camera: plane %d not in the true cell (%d planes)",
				       sc.plane, truth->n_planes);
		double p0[3], dir[3], uv[2];
		if (truth->laser == LC_LASER_POINT) { /* the spot where the ray meets the plane */
			if (lc_spot_image_point(truth, sc.plane, sc.true_hand.R, sc.true_hand.t, -8 * c->o.spot_sigma,
						uv) == 0)
				lc_canvas_spot(&c->cv, uv[0], uv[1], c->o.spot_sigma, c->o.spot_sigma, 0, c->o.exposure);
			else
				LC_LOG(LC_LOG_DEBUG, "sim camera: pose %llu: the spot is not in view",
				       (unsigned long long)sc.pose);
			goto render;
		}
		int rc = lc_stripe_line_base(truth, sc.plane, sc.true_hand.R, sc.true_hand.t, p0, dir);
		if (rc == 0)
			rc = lc_render_base_line(&c->pl, truth, p0, dir, 1.0, 8 * c->o.stripe_sigma);
		if (rc == LC_ENOMEM)
			return lc_fail(diag, rc, "sim camera: out of memory");
		if (rc == 0)
			lc_canvas_stripe(&c->cv, &c->pl, c->o.stripe_sigma, c->o.exposure);
		if (rc == 0 && c->o.reflection_px != 0 && sc.pose >= c->o.reflection_from_pose &&
		    (rc = add_reflection(c)) == LC_ENOMEM)
			return lc_fail(diag, rc, "sim camera: out of memory");
		else
			LC_LOG(LC_LOG_DEBUG, "sim camera: pose %llu: the stripe is not in view",
			       (unsigned long long)sc.pose);
	}
render:;
	lc_render_opts ro = {
		.noise = c->o.noise,
		.blur = c->o.blur,
		.speckle = c->o.speckle,
		.seed = lc_sim_seed_mix(c->o.seed, noise_stream(c, &sc), 0x6672616du),
	};
	LC_TRY(lc_render_finish(&c->cv, &ro, &c->img, diag));
	frame->image = c->img;
	frame->image.owned = 0; /* the driver's buffer: the caller must not free it */
	frame->timestamp = ts;
	frame->sequence = c->frames++;
	lc_sleep_until(ts + c->o.frame_time_s); /* a real camera's exposure and readout */
	return 0;
}

const lc_camera_ops lc_camera_sim_ops = {
	.name = "sim",
	.open = sim_open,
	.frame_size = sim_frame_size,
	.capture = sim_capture,
	.close = sim_close,
	.check_options = sim_check_options,
};
