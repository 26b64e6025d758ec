/* The calibration run loop (issue 4): plan, drivers, per-pose capture and
 * detection, the dataset on disk at once, solve, result, report. */
#include "lasercal/run.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "lasercal/calibrate.h"
#include "lasercal/clock.h"
#include "lasercal/dataset.h"
#include "lasercal/driver.h"
#include "lasercal/fs.h"
#include "lasercal/image.h"
#include "lasercal/log.h"
#include "lasercal/plan.h"
#include "lasercal/preflight.h"
#include "lasercal/result.h"
#include "lasercal/resume.h"
#include "lasercal/spot.h"
#include "lasercal/stripe.h"
#include "run/estimate.h"
#include "run/stop_watch.h"

void lc_run_options_default(lc_run_options *opt)
{
	memset(opt, 0, sizeof *opt);
	opt->write_report = 1;
}

/* Everything a run holds, torn down in reverse by run_close. */
typedef struct run {
	lc_config *cfg;
	const lc_run_hooks *hooks;
	lc_run_outcome *out;
	const lc_camera_ops *cam_ops;
	const lc_robot_ops *rob_ops;
	void *cam, *rob;
	lc_driver_hub *hub;  /* where the drivers meet; told the run's position */
	lc_run_position pos;
	lc_dataset_writer *writer;
	lc_stripe_detector *det;
	lc_plan plan;
	unsigned char *done; /* --resume: poses already in the dataset */
	double t0;
	double band_px;      /* half-width of the band around the predicted stripe (camera.search_band_px) */
	double *pred;        /* the predicted stripe of the current pose, pred_n points */
	size_t pred_n;
	lc_run_estimate est; /* the cell as measured so far (camera.running_estimate) */
	double used_band;    /* the band of the last detection, and whether the estimate set it */
	int used_estimate;
	double t_move;       /* when the last move was commanded */
	double idle_from;    /* since when the arm waits for the daemon (NAN: it does not) */
	double critical;     /* the last pose's time on the critical path so far */
	lc_motion_model motion; /* the robot time model (lasercal/plan.h) */
	lc_stop_watch watch; /* stops the robot at once on a stop request */
} run;

/* A stop was requested: from now on no laser on, no capture, no append. */
static int aborted(run *r)
{
	if (lc_stop_watch_requested(&r->watch))
		return 1;
	if (r->hooks && r->hooks->should_abort && r->hooks->should_abort(r->hooks->ctx)) {
		lc_stop_request(r->watch.stop); /* the watcher stops the robot */
		return 1;
	}
	return 0;
}

/* The error of a run stopped on request, whatever the step it cut. */
static int stopped(run *r, size_t i, lc_diag *diag)
{
	return lc_fail(diag, LC_EABORTED, "stopped on request at pose %zu of %zu", i + 1, r->plan.n);
}

static void report_progress(const run *r, size_t done, int plane, const char *phase)
{
	if (!r->hooks || !r->hooks->progress)
		return;
	lc_run_progress p = { .pose = done, .poses = r->plan.n, .plane = plane, .planes = r->plan.n_planes,
			      .phase = phase };
	p.elapsed_s = lc_monotonic_s() - r->t0;
	p.eta_s = done ? p.elapsed_s / done * (r->plan.n - done) : NAN;
	r->hooks->progress(r->hooks->ctx, &p);
}

/* The run's position, for the drivers that follow it (lasercal/driver.h). */
static void tell(run *r)
{
	lc_driver_hub_tell(r->hub, &r->pos);
}

static int laser(run *r, int on, lc_diag *why)
{
	int rc = r->rob_ops->laser(r->rob, on, why);
	if (rc == 0) {
		r->pos.laser_on = on;
		tell(r);
	}
	return rc;
}

/* Stop the arm and switch the laser off; best effort, the link may be gone. */
static void make_safe(run *r)
{
	if (r->rob) {
		/* on a stop request the watcher has done it or is doing it: wait for
		 * it (one STOP, not two); without a watcher, or one that did not get
		 * to it, here */
		lc_stop_watch_fini(&r->watch);
		if (!atomic_load(&r->watch.fired))
			r->rob_ops->stop(r->rob);
		r->pos.laser_on = 0;
		tell(r);
	}
}

static int open_drivers(run *r, lc_diag *diag)
{
	lc_config *cfg = r->cfg;
	r->cam_ops = lc_camera_driver(cfg->camera.name);
	if (!r->cam_ops)
		return lc_fail(diag, LC_EINVAL, "%s: camera driver '%s' is not compiled in (have: %s)", cfg->path,
			       cfg->camera.name, lc_camera_driver_names());
	r->rob_ops = lc_robot_driver(cfg->robot.name);
	if (!r->rob_ops)
		return lc_fail(diag, LC_EINVAL, "%s: robot driver '%s' is not compiled in (have: %s)", cfg->path,
			       cfg->robot.name, lc_robot_driver_names());
	if (!(r->hub = lc_driver_hub_new()))
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	lc_driver_env env;
	lc_diag why = { "" };
	lc_config_driver_env(cfg, &cfg->robot, &env);
	env.hub = r->hub;
	int rc = r->rob_ops->open(&env, &r->rob, &why);
	if (rc < 0) {
		r->rob = NULL;
		return lc_fail(diag, lc_driver_error(rc), "robot '%s': %s", cfg->robot.name, why.msg);
	}
	lc_config_driver_env(cfg, &cfg->camera, &env);
	env.hub = r->hub;
	rc = r->cam_ops->open(&env, &r->cam, &why);
	if (rc < 0) {
		r->cam = NULL;
		return lc_fail(diag, lc_driver_error(rc), "camera '%s': %s", cfg->camera.name, why.msg);
	}
	int w, h;
	r->cam_ops->frame_size(r->cam, &w, &h);
	if (w != cfg->nominal.camera.width || h != cfg->nominal.camera.height)
		return lc_fail(diag, LC_EINVAL, "camera '%s' delivers %dx%d frames but the cell says %dx%d",
			       cfg->camera.name, w, h, cfg->nominal.camera.width, cfg->nominal.camera.height);
	return 0;
}

static void run_close(run *r)
{
	lc_stop_watch_fini(&r->watch); /* after a stop() in progress */
	if (r->writer)
		lc_dataset_writer_close(r->writer);
	lc_stripe_detector_free(r->det);
	if (r->cam)
		r->cam_ops->close(r->cam);
	if (r->rob) {
		lc_diag ignore;
		laser(r, 0, &ignore);
		r->rob_ops->close(r->rob);
	}
	lc_driver_hub_free(r->hub);
	lc_plan_free(&r->plan);
	free(r->done);
	free(r->pred);
	lc_run_estimate_free(&r->est);
}

/* ROOT/<UTC time>, unique (lc_mkdir_unique). */
static int make_dataset_dir(const char *root, char *dir, size_t len, lc_diag *diag)
{
	char stamp[32];
	lc_utc_stamp(stamp, sizeof stamp);
	return lc_mkdir_unique(root, stamp, dir, len, diag);
}

/* A pose whose frames are taken: the pose as read back, when it settled, the
 * frames (bg when plan.laser_off_frame) and what the detector made of them. */
typedef struct pose_shot {
	size_t i;
	lc_rigid actual;
	double t_arrived;    /* when the arm settled there */
	double t_settled;    /* the frames are exposed after this (a retry's start) */
	double capture_s;    /* in the camera's capture calls at this visit */
	lc_image img, bg;
	int have_bg;
	int tries;           /* captures at this visit after the first */
	lc_stripe_result res; /* a line laser's stripe */
	lc_spot_result spot;  /* a point laser's spot (cell.laser: point) */
} pose_shot;

static void pose_shot_free(pose_shot *s)
{
	lc_stripe_result_free(&s->res);
	lc_image_free(&s->bg);
	lc_image_free(&s->img);
}

static int point_laser(const run *r)
{
	return r->cfg->nominal.laser == LC_LASER_POINT;
}

/* The running estimate predicts stripes with the line solver: a point
 * laser's run predicts from the nominal cell throughout. */
static int use_estimate(const run *r)
{
	return r->cfg->detect.running_estimate && !point_laser(r);
}

/* What the laser draws, in messages. */
static const char *mark(const run *r)
{
	return point_laser(r) ? "spot" : "stripe";
}

/* Centres found in shot s (a spot is one), whether the answer is doubtful and why. */
static size_t found(const run *r, const pose_shot *s)
{
	return point_laser(r) ? (size_t)(s->spot.found != 0) : s->res.n;
}

static int doubtful(const run *r, const pose_shot *s)
{
	return point_laser(r) ? s->spot.ambiguous : s->res.ambiguous;
}

static const char *doubt(const run *r, const pose_shot *s)
{
	return point_laser(r) ? s->spot.why : s->res.why;
}

/* A clear stripe (two centres at least) or a clear spot. */
static int seen(const run *r, const pose_shot *s)
{
	return found(r, s) >= (point_laser(r) ? 1u : 2u) && !doubtful(r, s);
}

/* The spot in shot s, looked for within camera.search_band_px of where the
 * nominal cell puts it for the pose read back (the whole frame with band 0). */
static int detect_spot(run *r, pose_shot *s, lc_diag *diag)
{
	const lc_sample *p = &r->plan.poses[s->i];
	lc_spot_opts opts;
	lc_spot_opts_default(&opts);
	opts.background = s->have_bg ? &s->bg : NULL;
	opts.laser_color = r->cfg->detect.laser_color;
	r->used_band = r->band_px;
	r->used_estimate = 0;
	double uv[2];
	if (r->band_px > 0 &&
	    lc_spot_image_point(&r->cfg->nominal, p->plane, s->actual.R, s->actual.t, -r->band_px, uv) == 0) {
		opts.roi[0] = uv[0] - r->band_px;
		opts.roi[1] = uv[1] - r->band_px;
		opts.roi[2] = opts.roi[3] = 2 * r->band_px + 1;
	}
	lc_diag why = { "" };
	int rc = lc_spot_detect(&s->img, &opts, &s->spot, &why);
	if (rc < 0)
		return lc_fail(diag, rc, "spot detector: %s", why.msg);
	return 0;
}

/* Detect the stripe in shot s within the band around the stripe predicted for
 * its pose as read back: from the running estimate when `estimate` and it has
 * earned its band, else from the nominal cell. */
static int detect(run *r, pose_shot *s, int estimate, lc_diag *diag)
{
	if (point_laser(r))
		return detect_spot(r, s, diag);
	const lc_sample *p = &r->plan.poses[s->i];
	lc_diag why = { "" };
	int rc;
	lc_stripe_opts opts;
	lc_stripe_opts_default(&opts);
	opts.background = s->have_bg ? &s->bg : NULL;
	opts.laser_color = r->cfg->detect.laser_color;
	free(r->pred);
	r->pred = NULL;
	r->pred_n = 0;
	r->used_band = r->band_px;
	r->used_estimate = 0;
	if (r->band_px > 0) {
		const lc_cell *cell = &r->cfg->nominal;
		const lc_cell *est = estimate && use_estimate(r)
					     ? lc_run_estimate_for(&r->est, p->plane, r->band_px, &r->used_band)
					     : NULL;
		if (est) {
			cell = est;
			r->used_estimate = 1;
		} else {
			r->used_band = r->band_px;
		}
		const lc_plane_extent *ext = p->plane >= 0 && p->plane < LC_MAX_PLANES ? &r->cfg->plane_extent[p->plane]
										     : NULL;
		if ((rc = lc_stripe_predict_within(cell, p->plane, &s->actual, ext, &r->pred, &r->pred_n, &why)) < 0)
			return lc_fail(diag, rc, "detector: %s", why.msg);
		if (r->pred_n < 2 && r->used_estimate) { /* the estimate misses the image: the nominal cell */
			r->used_estimate = 0;
			r->used_band = r->band_px;
			free(r->pred);
			r->pred = NULL;
			if ((rc = lc_stripe_predict_within(&r->cfg->nominal, p->plane, &s->actual, ext, &r->pred,
							   &r->pred_n, &why)) < 0)
				return lc_fail(diag, rc, "detector: %s", why.msg);
		}
		if (r->pred_n >= 2) {
			opts.predict = r->pred;
			opts.predict_n = r->pred_n;
			opts.predict_halfwidth = r->used_band;
		}
	}
	if ((rc = lc_stripe_detect(r->det, &s->img, &opts, &s->res, &why)) < 0)
		return lc_fail(diag, rc, "detector: %s", why.msg);
	return 0;
}

/* Capture the frames of shot s's pose, exposed after it settled: laser on,
 * and with plan.laser_off_frame a laser-off frame after it. */
static int capture(run *r, pose_shot *s, lc_diag *diag)
{
	lc_frame frame;
	lc_diag why = { "" };
	if (aborted(r))
		return LC_EABORTED;
	int rc = laser(r, 1, &why);
	if (rc < 0)
		return lc_fail(diag, lc_driver_error(rc), "robot: laser on: %s", why.msg);
	double t0 = lc_monotonic_s();
	/* a frame exposed after the arm settled but before the laser came on has
	 * no stripe: the exposure must start after both (found in the VM test) */
	rc = r->cam_ops->capture(r->cam, t0 > s->t_settled ? t0 : s->t_settled, &frame, &why);
	double dt = lc_monotonic_s() - t0;
	r->out->capture_s += dt;
	s->capture_s += dt;
	if (rc < 0)
		return lc_fail(diag, lc_driver_error(rc), "camera: %s", why.msg);
	if (aborted(r))
		return LC_EABORTED; /* a frame taken as the stop came is not recorded */
	if (frame.timestamp < s->t_settled)
		return lc_fail(diag, LC_ELINK, "camera: frame %llu was exposed %.3f s before the arm settled",
			       (unsigned long long)frame.sequence, s->t_settled - frame.timestamp);
	/* the driver owns frame memory until its next capture: a copy */
	if ((rc = lc_image_copy(&s->img, &frame.image, diag)) < 0)
		return rc;
	s->have_bg = 0;
	if (r->cfg->plan.laser_off_frame) {
		if ((rc = laser(r, 0, &why)) < 0)
			return lc_fail(diag, lc_driver_error(rc), "robot: laser off: %s", why.msg);
		t0 = lc_monotonic_s();
		rc = r->cam_ops->capture(r->cam, t0, &frame, &why);
		dt = lc_monotonic_s() - t0;
		r->out->capture_s += dt;
		s->capture_s += dt;
		if (rc < 0)
			return lc_fail(diag, lc_driver_error(rc), "camera: laser-off frame: %s", why.msg);
		if ((rc = lc_image_copy(&s->bg, &frame.image, diag)) < 0)
			return rc;
		s->have_bg = 1;
	}
	return 0;
}

/* At the pose: capture (taken: the first frames are in s already) and detect
 * until a clear stripe is seen or plan.capture_retries more captures have
 * shown none. */
static int capture_until_seen(run *r, pose_shot *s, int taken, lc_diag *diag)
{
	int rc;
	for (s->tries = 0;; s->tries++) {
		if ((!taken || s->tries > 0) && (rc = capture(r, s, diag)) < 0)
			return rc;
		if ((rc = detect(r, s, 1, diag)) < 0)
			return rc;
		if (seen(r, s) || s->tries >= r->cfg->plan.capture_retries)
			return 0;
		if (doubtful(r, s))
			LC_LOG(LC_LOG_WARN, "pose %zu: ambiguous %s (%s); capturing again (%d of %d)", s->i, mark(r),
			       doubt(r, s), s->tries + 1, r->cfg->plan.capture_retries);
		else
			LC_LOG(LC_LOG_WARN, "pose %zu: no %s in the frame; capturing again (%d of %d)", s->i, mark(r),
			       s->tries + 1, r->cfg->plan.capture_retries);
		s->t_settled = lc_monotonic_s();
	}
}

/* Remove the frames of a pose whose sample could not be appended: no sample
 * names them, and the pose is recorded again by --resume. */
static void drop_frames(run *r, const char *rel, const char *rel_bg)
{
	char path[1300];
	for (int k = 0; k < 2; k++) {
		const char *name = k ? rel_bg : rel;
		if (!name)
			continue;
		snprintf(path, sizeof path, "%s/%s", r->out->dataset_dir, name);
		if (unlink(path) != 0 && errno != ENOENT)
			LC_LOG(LC_LOG_WARN, "%s: cannot remove the frame of the sample not recorded: %s", path,
			       strerror(errno));
	}
}

/* The frame of a skipped pose (ambiguous, rejected) is kept next to the
 * dataset for a look: its name. */
static void keep_frame(run *r, size_t i, const char *why, const lc_image *img, char *rel, size_t len)
{
	char path[1300];
	lc_diag ignore;
	if (aborted(r)) { /* no frame written after a stop request */
		snprintf(rel, len, "(not saved: stopped on request)");
		return;
	}
	snprintf(rel, len, "frames/%06zu%s%s", i, why, lc_image_pnm_suffix(img));
	snprintf(path, sizeof path, "%s/%s", r->out->dataset_dir, rel);
	if (lc_image_write_pnm(path, img, &ignore) < 0)
		snprintf(rel, len, "(not saved: %.60s)", ignore.msg);
}

/* Record pose i: frames to DIR/frames, the sample appended (fsync) at once. */
static int record_sample(run *r, size_t i, const lc_sample *p, const pose_shot *shot, lc_diag *diag)
{
	const lc_rigid *actual = &shot->actual;
	const lc_image *img = &shot->img, *bg = &shot->bg;
	const size_t n = found(r, shot);
	char rel[64], rel_bg[64], path[1300];
	if (aborted(r))
		return LC_EABORTED; /* no frame written after a stop request either */
	/* colour frames as PPM, grey ones as PGM */
	snprintf(rel, sizeof rel, "frames/%06zu%s", i, lc_image_pnm_suffix(img));
	snprintf(path, sizeof path, "%s/%s", r->out->dataset_dir, rel);
	int rc = lc_image_write_pnm(path, img, diag);
	if (rc < 0)
		return rc;
	if (r->cfg->plan.laser_off_frame) {
		snprintf(rel_bg, sizeof rel_bg, "frames/%06zu_off%s", i, lc_image_pnm_suffix(bg));
		snprintf(path, sizeof path, "%s/%s", r->out->dataset_dir, rel_bg);
		if ((rc = lc_image_write_pnm(path, bg, diag)) < 0) {
			drop_frames(r, rel, NULL);
			return rc;
		}
	}
	const char *bg_name = r->cfg->plan.laser_off_frame ? rel_bg : NULL;
	double *pts = malloc(2 * n * sizeof *pts);
	if (!pts) {
		drop_frames(r, rel, bg_name);
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	}
	double sigma;
	if (point_laser(r)) { /* the spot's centre and its noise from the fit */
		pts[0] = shot->spot.u;
		pts[1] = shot->spot.v;
		sigma = sqrt(0.5 * (shot->spot.sigma_u * shot->spot.sigma_u + shot->spot.sigma_v * shot->spot.sigma_v));
	} else {
		for (size_t k = 0; k < n; k++) {
			pts[2 * k] = shot->res.pts[k].u;
			pts[2 * k + 1] = shot->res.pts[k].v;
		}
		sigma = lc_stripe_point_sigma(&shot->res);
	}
	/* the planned sample, as the robot really placed it, with what the camera saw */
	lc_sample s = *p;
	s.hand = *actual;
	s.points = pts;
	s.n_points = n;
	s.has_points = 1;
	s.point_sigma = isfinite(sigma) && sigma > 0 ? sigma : 0;
	s.image = rel;
	s.background = r->cfg->plan.laser_off_frame ? rel_bg : NULL;
	rc = aborted(r) ? LC_EABORTED : lc_dataset_writer_append(r->writer, &s, diag);
	if (rc == 0 && use_estimate(r) && lc_run_estimate_add(&r->est, &s) < 0)
		rc = lc_fail(diag, LC_ENOMEM, "out of memory");
	free(pts);
	if (rc < 0)
		drop_frames(r, rel, bg_name);
	return rc;
}

/* d more seconds of the last pose's on the critical path. */
static void book_critical(run *r, double d)
{
	if (!(d > 0))
		return;
	r->out->critical_s += d;
	r->critical += d;
	if (r->critical > r->out->critical_max_s)
		r->out->critical_max_s = r->critical;
}

/* The arm's wait for the daemon ends (the next move is commanded, or the
 * operator takes over at a plane change): booked from when the arm was free
 * (settled and its frames taken). */
static void arm_waited(run *r)
{
	double t = lc_monotonic_s();
	if (isfinite(r->idle_from)) {
		r->out->critical_poses++;
		r->critical = 0;
		book_critical(r, t - r->idle_from);
	}
	r->idle_from = NAN;
}

/* done: the poses done so far (the progress shown while paused). */
static int plane_change(run *r, int plane, size_t done, lc_diag *diag)
{
	if (r->cfg->plane_change == LC_PLANE_CHANGE_STATIONS)
		return 0;
	lc_diag ignore;
	laser(r, 0, &ignore);
	arm_waited(r); /* from here on the operator's time, not the daemon's */
	report_progress(r, done, plane, "paused");
	/* counted from 1 like the operator's prompt (the dataset's plane index is plane) */
	LC_LOG(LC_LOG_INFO, "plane change: waiting for the operator to put the working plane in pose %d of %d",
	       plane + 1, r->plan.n_planes);
	if (!r->hooks || !r->hooks->confirm_plane ||
	    r->hooks->confirm_plane(r->hooks->ctx, plane, r->plan.n_planes) < 0)
		return lc_fail(diag, LC_EABORTED, "aborted at the change to plane pose %d of %d", plane + 1,
			       r->plan.n_planes);
	return 0;
}

/* Pose i of the plan: command the move there (the arm is on its way when this returns). */
static int start_move(run *r, size_t i, lc_diag *diag)
{
	const lc_sample *p = &r->plan.poses[i];
	lc_diag why = { "" };
	r->pos.pose = (long)i;
	r->pos.plane = p->plane;
	r->pos.settled = 0;
	tell(r);
	arm_waited(r);
	r->t_move = lc_monotonic_s();
	int rc = r->rob_ops->move(r->rob, &p->hand, r->plan.speed_mm_s, &why);
	if (rc < 0)
		return lc_fail(diag, lc_driver_error(rc),
			       "robot: move to pose %zu (plane %d, group %d, direction %d, step %d): %s", i,
			       p->plane, p->group, p->direction, p->step, why.msg);
	return 0;
}

/* Judging the pose before (from, while the arm moved to `to`) that took
 * longer than the move: the arm waited for the daemon. The moment the arm
 * settled is not seen while the daemon judges, so the move's predicted time
 * (plan.settle_s, the speeds; lasercal/plan.h) stands for it. */
static void judged_while_moving(run *r, const lc_sample *from, const lc_sample *to)
{
	double due = r->t_move + lc_move_time_s(&from->hand, &to->hand, &r->motion) + r->motion.settle_s;
	book_critical(r, lc_monotonic_s() - due);
}

/* Wait until the arm has settled at the pose start_move commanded, and read
 * the pose back. */
static int settle(run *r, pose_shot *s, lc_diag *diag)
{
	lc_diag why = { "" };
	/* counted from the move's command, whatever the daemon did meanwhile */
	double timeout = fmax(r->cfg->plan.settle_timeout_s - (lc_monotonic_s() - r->t_move), 0.05);
	int rc = r->rob_ops->wait_settled(r->rob, timeout, &why);
	if (rc < 0)
		return lc_fail(diag, lc_driver_error(rc), "robot: waiting to settle: %s", why.msg);
	s->t_settled = s->t_arrived = lc_monotonic_s();
	s->capture_s = 0;
	r->out->motion_s += s->t_arrived - r->t_move;
	rc = r->rob_ops->read_pose(r->rob, &s->actual, &why);
	if (rc < 0)
		return lc_fail(diag, lc_driver_error(rc), "robot: reading the pose back: %s", why.msg);
	r->pos.settled = 1;
	r->pos.flange = s->actual;
	tell(r);
	return 0;
}

/* Before the first move (lasercal/preflight.h): the camera gives a frame of
 * its announced size; *bits its depth, for the space check. */
static int preflight_camera(run *r, int *bits, lc_diag *diag)
{
	if (r->cam_ops->replays_recording) {
		*bits = 16; /* its frames are the poses' own: none taken; the space check assumes 16-bit */
		return 0;
	}
	lc_frame frame;
	lc_diag why = { "" };
	int rc = r->cam_ops->capture(r->cam, lc_monotonic_s(), &frame, &why);
	if (rc < 0)
		return lc_fail(diag, lc_driver_error(rc), "camera '%s': no frame before the first move (nothing has "
			       "moved): %s", r->cfg->camera.name, why.msg);
	int w, h;
	r->cam_ops->frame_size(r->cam, &w, &h);
	if (frame.image.width != w || frame.image.height != h)
		return lc_fail(diag, LC_ELINK, "camera '%s': its first frame is %dx%d, not the %dx%d it announced",
			       r->cfg->camera.name, frame.image.width, frame.image.height, w, h);
	*bits = frame.image.bits;
	return 0;
}

/* dir's file system has room for the frames of the poses still to record. */
static int preflight_space(run *r, const char *dir, int bits, lc_diag *diag)
{
	size_t todo = r->plan.n;
	if (r->done)
		for (size_t i = 0; i < r->plan.n; i++)
			todo -= r->done[i] != 0;
	int w, h;
	r->cam_ops->frame_size(r->cam, &w, &h);
	return lc_preflight_space(dir, lc_preflight_run_bytes(todo, w, h, bits, r->cfg->plan.laser_off_frame), todo,
				  diag);
}

enum { JUDGED = 0, VISIT_AGAIN = 1 };

/* What the detector finds in shot s decides: the sample recorded, or the pose
 * skipped (its frame kept for a look). at_pose: the arm is still there and
 * capture_until_seen has detected and retried already; else (plan.pipeline,
 * the arm has left) the frames are detected here, and a pose without a clear
 * stripe is to be visited again (VISIT_AGAIN). */
static int judge(run *r, pose_shot *s, int at_pose, size_t *done, int plane, lc_diag *diag)
{
	const lc_sample *p = &r->plan.poses[s->i];
	const lc_stripe_result *res = &s->res;
	size_t i = s->i;
	int rc;
	if (aborted(r))
		return LC_EABORTED; /* nothing judged, written or counted after a stop request */
	if (!at_pose) {
		s->tries = 0;
		if ((rc = detect(r, s, 1, diag)) < 0)
			return rc;
		if (!seen(r, s)) {
			/* at the pose it would have captured again: here, a second visit
			 * does (before the nominal band is tried, as at the pose) */
			LC_LOG(LC_LOG_WARN, "pose %zu (plane %d, group %d, direction %d, step %d): %s %s in its frame, "
			       "found after the arm had left: it is visited again before the plane changes", i,
			       p->plane, p->group, p->direction, p->step, doubtful(r, s) ? "an ambiguous" : "no",
			       mark(r));
			return VISIT_AGAIN;
		}
	}
	if (r->used_estimate && !seen(r, s)) {
		double est_band = r->used_band;
		/* nothing clear in the estimate's band: is there a stripe outside it? */
		if ((rc = detect(r, s, 0, diag)) < 0)
			return rc;
		if (seen(r, s)) {
			char rel[96];
			keep_frame(r, i, "_rejected", &s->img, rel, sizeof rel);
			LC_LOG(LC_LOG_WARN, "pose %zu (plane %d, group %d, direction %d, step %d): no stripe within "
			       "%.0f px of where the running estimate of the cell puts it, but one in the "
			       "nominal cell's band: pose skipped, frame %s/%s", i, p->plane, p->group,
			       p->direction, p->step, est_band, r->out->dataset_dir, rel);
			lc_run_estimate_rejected(&r->est);
			r->out->poses_skipped++;
			r->out->poses_estimate_rejected++;
			goto judged;
		}
	}
	if (doubtful(r, s)) {
		char rel[96];
		keep_frame(r, i, "_ambiguous", &s->img, rel, sizeof rel);
		LC_LOG(LC_LOG_WARN, "pose %zu (plane %d, group %d, direction %d, step %d): the %s is still "
		       "ambiguous after %d captures (%s); pose skipped, frame %s/%s", i, p->plane, p->group,
		       p->direction, p->step, mark(r), s->tries + 1, doubt(r, s), r->out->dataset_dir, rel);
		r->out->poses_skipped++;
	} else if (!seen(r, s) && r->out->poses_recorded == 0 && r->out->poses_skipped == 0) {
		/* the first pose of the run shows whether the laser is seen at all */
		return lc_fail(diag, LC_ELINK, "pose %zu (plane %d), the first of this run: no laser %s in %d "
			       "captures: check that the laser is powered and aimed at the working plane, "
			       "the plane is in place and the camera's exposure shows the %s; the run "
			       "stopped after this one move", i, p->plane, mark(r), s->tries + 1, mark(r));
	} else if (!seen(r, s)) {
		LC_LOG(LC_LOG_WARN, "pose %zu (plane %d, group %d, direction %d, step %d): no %s after %d "
		       "captures; pose skipped", i, p->plane, p->group, p->direction, p->step, mark(r), s->tries + 1);
		r->out->poses_skipped++;
	} else {
		if (res->off_band > res->n / 10 && r->used_estimate)
			LC_LOG(LC_LOG_WARN, "pose %zu: the stripe leaves the band the running estimate of the "
			       "cell predicts (%zu centres farther than %.0f px dropped), frame %s/frames/%06zu%s",
			       i, res->off_band, r->used_band, r->out->dataset_dir, i, lc_image_pnm_suffix(&s->img));
		else if (res->off_band > res->n / 10)
			LC_LOG(LC_LOG_WARN, "pose %zu: the stripe leaves the band the nominal cell predicts "
			       "(%zu centres farther than %.0f px dropped): the cell: section is off by more; "
			       "widen camera.search_band_px", i, res->off_band, r->band_px);
		if ((rc = record_sample(r, i, p, s, diag)) < 0)
			return rc;
		if (r->used_estimate)
			r->out->poses_estimate_band++;
		r->out->poses_recorded++;
	}
judged:
	(*done)++;
	report_progress(r, *done, plane, "moving");
	return JUDGED;
}

/* Visit pose i and judge it there, as without plan.pipeline: move, settle,
 * capture until a stripe is seen (or the retries are spent), record or skip. */
static int visit_at_pose(run *r, size_t i, pose_shot *s, size_t *done, int plane, lc_diag *diag)
{
	int rc;
	report_progress(r, *done, plane, "moving");
	if ((rc = start_move(r, i, diag)) < 0)
		return rc;
	if (use_estimate(r))
		lc_run_estimate_update(&r->est, r->plan.poses[i].plane);
	s->i = i;
	if ((rc = settle(r, s, diag)) < 0)
		return rc;
	report_progress(r, *done, plane, "capturing");
	if ((rc = capture_until_seen(r, s, 0, diag)) < 0)
		return rc;
	r->idle_from = s->t_arrived + s->capture_s;
	return judge(r, s, 1, done, plane, diag);
}

/* Before the plane changes (and at the end): the plane's last pose judged,
 * and its poses found without a stripe after the arm had left them visited
 * again while the plane is still in place. Every pose is inside the
 * envelope's box, so is the straight move between any two of them. */
static int finish_plane(run *r, pose_shot *s, int *waiting, size_t *again, size_t *n_again, size_t *done, int plane,
			lc_diag *diag)
{
	int rc;
	if (*waiting) { /* the arm is still at this pose: judged there, with the retries */
		*waiting = 0;
		if ((rc = capture_until_seen(r, s, 1, diag)) < 0 || (rc = judge(r, s, 1, done, plane, diag)) < 0)
			return rc;
	}
	for (size_t k = 0; k < *n_again; k++) {
		if (aborted(r))
			return LC_EABORTED;
		if ((rc = visit_at_pose(r, again[k], s, done, plane, diag)) < 0)
			return rc;
		r->out->poses_revisited++;
	}
	*n_again = 0;
	return 0;
}

/* The poses in plan order. With plan.pipeline, once a pose's frames are
 * taken the next move is commanded at once, and the pose is judged (detected,
 * its frames and sample written and fsynced) while the arm moves; the first
 * pose of a run is judged at the pose, since it shows whether the laser is
 * seen at all. */
static int run_poses(run *r, lc_diag *diag)
{
	pose_shot shot = { 0 };
	int waiting = 0; /* shot's pose is still to be judged */
	size_t *again = malloc((r->plan.n ? r->plan.n : 1) * sizeof *again), n_again = 0;
	if (!again)
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	int plane = r->plan.n ? r->plan.poses[0].plane : 0, rc = 0;
	size_t done = 0, i_at = 0;
	r->idle_from = NAN;
	lc_motion_model_of_config(r->cfg, &r->plan, &r->motion);
	for (size_t i = 0; i < r->plan.n && rc == 0; i++) {
		const lc_sample *p = &r->plan.poses[i];
		i_at = i;
		if (r->done && r->done[i]) { /* recorded before the run was interrupted */
			r->out->poses_resumed++;
			done++;
			continue;
		}
		if (aborted(r)) {
			rc = LC_EABORTED;
			break;
		}
		if (p->plane != plane) {
			if ((rc = finish_plane(r, &shot, &waiting, again, &n_again, &done, plane, diag)) != 0 ||
			    (rc = plane_change(r, p->plane, done, diag)) != 0)
				break;
			plane = p->plane;
		}
		if (!waiting && !(r->cfg->plan.pipeline && r->out->poses_recorded > 0)) {
			if ((rc = visit_at_pose(r, i, &shot, &done, plane, diag)) < 0)
				break;
			continue;
		}
		/* pipelined: the move to pose i, then the pose before judged while the arm moves */
		report_progress(r, done, plane, "moving");
		rc = start_move(r, i, diag);
		if (waiting) {
			waiting = 0;
			/* the pose before is recorded (if it can be) whatever stopped the move */
			int judged = judge(r, &shot, 0, &done, plane, diag);
			if (rc == 0) {
				r->out->poses_pipelined++;
				judged_while_moving(r, &r->plan.poses[shot.i], p);
				if (judged == VISIT_AGAIN)
					again[n_again++] = shot.i;
				else if (judged < 0)
					rc = judged;
				if (judged < 0 && judged != LC_EABORTED) {
					/* a disk error, say: the arm comes to rest before the run ends */
					lc_diag ignore;
					r->rob_ops->wait_settled(r->rob, r->cfg->plan.settle_timeout_s, &ignore);
				}
			}
		}
		if (rc < 0)
			break;
		if (use_estimate(r))
			lc_run_estimate_update(&r->est, p->plane);
		shot.i = i;
		if ((rc = settle(r, &shot, diag)) < 0)
			break;
		report_progress(r, done, plane, "capturing");
		if ((rc = capture(r, &shot, diag)) < 0)
			break;
		r->idle_from = shot.t_arrived + shot.capture_s;
		waiting = 1;
	}
	if (rc == 0)
		rc = finish_plane(r, &shot, &waiting, again, &n_again, &done, plane, diag);
	free(again);
	lc_run_estimate_wait(&r->est); /* a solve still in flight counts too */
	r->out->estimate_solves = r->est.attempts;
	r->out->estimate_s = r->est.solve_s;
	r->out->estimate_max_s = r->est.solve_max_s;
	r->out->estimate_wait_s = r->est.wait_s;
	if (r->est.attempts)
		LC_LOG(LC_LOG_INFO, "running estimate: %d solves (%d used), %.2f s in all, %.3f s the longest, "
		       "while the arm moved (the run waited %.2f s for them); %zu poses recorded in its band, %zu "
		       "skipped outside it", r->est.attempts, r->est.solves, r->est.solve_s, r->est.solve_max_s,
		       r->est.wait_s, r->out->poses_estimate_band, r->out->poses_estimate_rejected);
	if (rc < 0 && aborted(r))
		rc = stopped(r, i_at, diag);
	pose_shot_free(&shot);
	return rc;
}

static int solve_and_write(run *r, const lc_run_options *opt, lc_diag *diag)
{
	lc_dataset ds;
	int rc = lc_dataset_load(r->out->dataset_dir, &ds, diag);
	if (rc < 0)
		return rc;
	report_progress(r, r->plan.n, -1, "solving");
	lc_solver_options so;
	lc_solver_options_default(&so);
	so.hand_sigma_mm = r->cfg->solver.hand_sigma_mm;  /* the estimator (config solver:) */
	so.hand_sigma_deg = r->cfg->solver.hand_sigma_deg;
	so.pixel_sigma = r->cfg->solver.pixel_sigma;
	so.robust_loss = r->cfg->solver.robust_loss;
	so.camera_model = r->cfg->solver.camera_model;
	double t0 = lc_monotonic_s();
	rc = lc_solve_dataset(&ds, &so, 0, &r->out->sol, diag);
	r->out->solve_s = lc_monotonic_s() - t0;
	t0 = lc_monotonic_s();
	r->out->solved = (rc == 0 || rc == LC_ENOCONV);
	if (rc == 0) {
		rc = lc_result_write(r->out->result_path, &r->out->sol, 1, diag);
		if (rc == 0 && opt->write_report) {
			lc_diag why = { "" };
			if (lc_report_write(r->out->result_path, &r->out->sol, &ds, &r->out->report, &why) == 0)
				r->out->have_report = 1;
			else
				LC_LOG(LC_LOG_WARN, "report: %s", why.msg);
		}
	} else if (rc == LC_ENOCONV && r->out->sol.refined.n_planes > 0) {
		/* a calibration that fails its tests goes beside the result, which
		 * stays the last good one (doc/formats.md) */
		char side[1100];
		lc_diag why = { "" };
		if (lc_result_unconverged_path(r->out->result_path, side, sizeof side) == 0 &&
		    lc_result_write(side, &r->out->sol, 0, &why) == 0) {
			LC_LOG(LC_LOG_WARN, "the unconverged result written to %s; %s left unchanged", side,
			       r->out->result_path);
			if (opt->write_report && lc_report_write(side, &r->out->sol, &ds, NULL, &why) < 0)
				LC_LOG(LC_LOG_WARN, "report: %s", why.msg);
		} else if (why.msg[0]) {
			LC_LOG(LC_LOG_WARN, "%s", why.msg);
		}
	}
	r->out->report_s = lc_monotonic_s() - t0;
	lc_dataset_free(&ds);
	return rc;
}

/* --resume DIR: append to DIR's dataset (a torn last sample cut), after
 * checking that it was recorded for this plan; r->done marks its poses. */
static int resume_open(run *r, const char *dir, lc_diag *diag)
{
	snprintf(r->out->dataset_dir, sizeof r->out->dataset_dir, "%s", dir);
	size_t n = 0, n_done = 0;
	lc_dataset ds;
	int rc = lc_dataset_writer_reopen(dir, &r->writer, &n, diag);
	if (rc < 0)
		return rc;
	if (!(r->done = calloc(r->plan.n ? r->plan.n : 1, 1)))
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	if (n > 0) {
		if ((rc = lc_dataset_load(dir, &ds, diag)) < 0)
			return rc;
		rc = lc_resume_check(dir, &r->plan, &ds, r->done, &n_done, diag);
		for (size_t i = 0; i < ds.n_samples && rc == 0 && use_estimate(r); i++)
			if (ds.samples[i].has_points && lc_run_estimate_add(&r->est, &ds.samples[i]) < 0)
				rc = lc_fail(diag, LC_ENOMEM, "out of memory");
		lc_dataset_free(&ds);
	} else {
		rc = lc_resume_check(dir, &r->plan, &(lc_dataset){ 0 }, r->done, &n_done, diag);
	}
	if (rc == 0)
		LC_LOG(LC_LOG_INFO, "resuming %s: %zu of %zu poses recorded already; recording the other %zu", dir,
		       n_done, r->plan.n, r->plan.n - n_done);
	return rc;
}

int lc_run_calibration(lc_config *cfg, const lc_run_options *opt_in, const lc_run_hooks *hooks,
		       lc_run_outcome *out, lc_diag *diag)
{
	lc_run_options opt;
	if (opt_in)
		opt = *opt_in;
	else
		lc_run_options_default(&opt);
	memset(out, 0, sizeof *out);
	run r = { .cfg = cfg, .hooks = hooks, .out = out, .t0 = lc_monotonic_s(), .pos = { .pose = -1 } };
	snprintf(out->result_path, sizeof out->result_path, "%s", opt.result_path ? opt.result_path : cfg->result_path);
	int rc = lc_stop_watch_init(&r.watch, hooks, diag);
	if (rc < 0)
		goto done;

	/* Everything is checked before the robot moves. */
	rc = opt.plan ? lc_plan_copy(opt.plan, &r.plan, diag) : lc_plan_build(cfg, &r.plan, diag);
	if (rc < 0)
		goto done;
	out->poses_planned = r.plan.n;
	const char *root = opt.dataset_root ? opt.dataset_root : cfg->dataset_dir;
	if ((rc = lc_preflight_paths(opt.record_only ? NULL : out->result_path,
				     opt.result_path ? "-o" : "output.result", root,
				     opt.resume_dir, diag)) < 0)
		goto done;
	if ((rc = open_drivers(&r, diag)) < 0 || (rc = lc_stop_watch_start(&r.watch, r.rob_ops, r.rob, diag)) < 0)
		goto done;
	const lc_cell *reference = lc_driver_hub_reference(r.hub);
	if (reference) {
		out->have_reference = 1;
		out->reference = *reference;
	}
	lc_rigid here;
	lc_diag why = { "" };
	if ((rc = r.rob_ops->read_pose(r.rob, &here, &why)) < 0) {
		rc = lc_fail(diag, lc_driver_error(rc), "robot: reading the current pose: %s", why.msg);
		goto done;
	}
	if ((rc = lc_plan_check_safety(&cfg->safety, &r.plan, &here, diag)) < 0)
		goto done;
	r.band_px = lc_config_search_band(&cfg->detect, cfg->nominal.camera.width, cfg->nominal.camera.height);
	lc_run_estimate_init(&r.est, cfg->nominal.camera.width, cfg->nominal.camera.height);
	if (!(r.det = lc_stripe_detector_create())) {
		rc = lc_fail(diag, LC_ENOMEM, "out of memory");
		goto done;
	}
	int bits = 8;
	if ((rc = preflight_camera(&r, &bits, diag)) < 0)
		goto done;
	if (opt.resume_dir) {
		if ((rc = resume_open(&r, opt.resume_dir, diag)) < 0 ||
		    (rc = preflight_space(&r, opt.resume_dir, bits, diag)) < 0)
			goto done;
	} else {
		if ((rc = preflight_space(&r, root, bits, diag)) < 0)
			goto done;
		if ((rc = make_dataset_dir(opt.dataset_root ? opt.dataset_root : cfg->dataset_dir, out->dataset_dir,
					   sizeof out->dataset_dir, diag)) < 0)
			goto done;
		if ((rc = lc_dataset_writer_open_laser(out->dataset_dir, cfg->nominal.camera.width,
						       cfg->nominal.camera.height, cfg->nominal.laser, &r.writer, diag)) < 0 ||
		    (rc = lc_run_manifest_write_kind(out->dataset_dir, cfg, &r.plan,
						     opt.record_only ? LC_RUN_KIND_VERIFY : LC_RUN_KIND_CALIBRATE, diag)) < 0)
			goto done;
	}
	LC_LOG(LC_LOG_INFO, "recording %zu poses into %s", r.plan.n, out->dataset_dir);

	rc = run_poses(&r, diag);
	if (hooks && hooks->recorded)
		hooks->recorded(hooks->ctx, out);
	if (rc != 0) {
		make_safe(&r);
		goto done;
	}
	lc_diag ignore;
	laser(&r, 0, &ignore);
	lc_dataset_writer_close(r.writer);
	r.writer = NULL;
	/* what only the recording needed, freed before the solve's peak
	 * (doc/reliability.md, Memory): the estimate's copies of the samples,
	 * the detector, the camera and its frame buffers */
	lc_run_estimate_free(&r.est);
	lc_stripe_detector_free(r.det);
	r.det = NULL;
	r.cam_ops->close(r.cam);
	r.cam = NULL;
	if (!opt.record_only)
		rc = solve_and_write(&r, &opt, diag);
done:
	run_close(&r);
	out->seconds = lc_monotonic_s() - r.t0;
	return rc;
}
