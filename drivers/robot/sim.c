/* Simulated robot: the arm of the simulated cell (src/sim/world.c). It
 * reports exactly the poses it was commanded (what a real controller
 * believes), optionally taking the time a linear move at the commanded speed
 * would take; its moves and laser switches set the arm's state in the world,
 * with its positioning error (hand_noise_*), which the world applies: the sim
 * camera renders the pose the hand really has.
 * Reach and workspace are the run loop's checks; only non-finite or
 * non-rotation poses and bad speeds are refused here. stop() may come from
 * another thread (lasercal/driver.h): the state is behind a mutex, and a
 * wait_settled sleeps on a condition variable that stop() signals. */
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "lasercal/clock.h"
#include "lasercal/config.h"
#include "lasercal/driver.h"
#include "lasercal/log.h"
#include "lasercal/sim_world.h"
#include "lasercal/synth.h"

#define OPT_PATH "robot.options"

typedef struct sim_robot_opts {
	double hand_noise_mm, hand_noise_deg;
	int motion_time;
	double settle_s;
	uint64_t seed;
} sim_robot_opts;

typedef struct sim_robot {
	sim_robot_opts o;
	lc_sim_world *world;
	lc_rigid from, to;   /* the current move: from -> to */
	double t_start, t_end; /* CLOCK_MONOTONIC; t_end includes the settling */
	double move_s;       /* the motion part of the move */
	int stopped;         /* stop() was called: moves and laser on are refused */
	unsigned stops;      /* stop() calls so far */
	lc_rng rng;
	uint64_t moves;
	pthread_mutex_t mu;
	pthread_cond_t cv;   /* CLOCK_MONOTONIC; signalled by stop() */
} sim_robot;

static const char *const robot_keys[] = { "hand_noise_mm", "hand_noise_deg", "motion_time",
					  "settle_s", "seed", NULL };

static int parse_opts(const lc_driver_env *env, sim_robot_opts *o, lc_diag *diag)
{
	memset(o, 0, sizeof *o);
	o->seed = 1;
	lc_yaml_doc *d = env->doc;
	yaml_node_t *m = env->options;
	if (!m)
		return 0;
	LC_TRY(lc_config_check_keys(d, m, OPT_PATH, robot_keys, diag));
	LC_TRY(lc_config_opt_double(d, m, OPT_PATH, "hand_noise_mm", 0, 10, &o->hand_noise_mm, diag));
	LC_TRY(lc_config_opt_double(d, m, OPT_PATH, "hand_noise_deg", 0, 5, &o->hand_noise_deg, diag));
	LC_TRY(lc_config_opt_bool(d, m, OPT_PATH, "motion_time", &o->motion_time, diag));
	LC_TRY(lc_config_opt_double(d, m, OPT_PATH, "settle_s", 0, 60, &o->settle_s, diag));
	LC_TRY(lc_config_opt_u64(d, m, OPT_PATH, "seed", &o->seed, diag));
	return 0;
}

static int sim_check_options(const lc_driver_env *env, lc_diag *diag)
{
	sim_robot_opts o;
	return parse_opts(env, &o, diag);
}

static int sim_open(const lc_driver_env *env, void **state, lc_diag *diag)
{
	*state = NULL;
	sim_robot *r = calloc(1, sizeof *r);
	if (!r)
		return lc_fail(diag, LC_ENOMEM, "sim robot: out of memory");
	int rc = parse_opts(env, &r->o, diag);
	if (rc == 0)
		rc = lc_sim_world_attach(env, &r->world, diag);
	if (rc < 0) {
		free(r);
		return rc;
	}
	pthread_mutex_init(&r->mu, NULL);
	pthread_condattr_t ca;
	pthread_condattr_init(&ca);
	pthread_condattr_setclock(&ca, CLOCK_MONOTONIC);
	pthread_cond_init(&r->cv, &ca);
	pthread_condattr_destroy(&ca);
	lc_sim_world_robot_arm(r->world, r->o.hand_noise_mm, r->o.hand_noise_deg);
	/* home: flange pointing down, above the middle of the workspace */
	static const lc_rigid home = { { 1, 0, 0, 0, -1, 0, 0, 0, -1 }, { 400, 0, 600 } };
	r->from = r->to = home;
	r->t_start = r->t_end = lc_monotonic_s();
	lc_rng_seed(&r->rng, r->o.seed);
	*state = r;
	return 0;
}

static int pose_ok(const lc_rigid *p)
{
	for (int i = 0; i < 9; i++)
		if (!isfinite(p->R[i]))
			return 0;
	for (int i = 0; i < 3; i++)
		if (!isfinite(p->t[i]))
			return 0;
	return lc_rot_orthonormality_error(p->R) < 1e-6;
}

/* Where the flange is at time t: position linear in time, the rotation
 * switching halfway (the run loop only reads poses once settled). */
static void pose_at(const sim_robot *r, double t, lc_rigid *p)
{
	double f = r->move_s > 0 ? (t - r->t_start) / r->move_s : 1;
	if (f >= 1) {
		*p = r->to;
		return;
	}
	if (f < 0)
		f = 0;
	*p = f < 0.5 ? r->from : r->to;
	for (int i = 0; i < 3; i++)
		p->t[i] = r->from.t[i] + f * (r->to.t[i] - r->from.t[i]);
}

static int sim_move(void *state, const lc_rigid *pose, double speed_mm_s, lc_diag *diag)
{
	sim_robot *r = state;
	if (!pose_ok(pose))
		return lc_fail(diag, LC_EINVAL, "sim robot: refused a move to a non-finite or non-rotation pose");
	if (!(speed_mm_s > 0) || !isfinite(speed_mm_s))
		return lc_fail(diag, LC_EINVAL, "sim robot: refused a move at speed %g mm/s", speed_mm_s);
	pthread_mutex_lock(&r->mu);
	if (r->stopped) {
		pthread_mutex_unlock(&r->mu);
		return lc_fail(diag, LC_EABORTED, "sim robot: stopped on request; no more moves");
	}
	double t = lc_monotonic_s();
	pose_at(r, t, &r->from);
	r->to = *pose;
	r->t_start = t;
	r->moves++;
	lc_sim_world_arm_move(r->world, pose);
	double dist = 0;
	for (int i = 0; i < 3; i++)
		dist += (r->to.t[i] - r->from.t[i]) * (r->to.t[i] - r->from.t[i]);
	dist = sqrt(dist);
	if (r->o.motion_time) {
		r->move_s = dist / speed_mm_s;
		/* settling: settle_s, up to 20 % longer, as a real arm varies */
		r->t_end = t + r->move_s + r->o.settle_s * (1 + 0.2 * lc_rng_uniform(&r->rng));
	} else {
		r->move_s = 0;
		r->t_end = t;
	}
	LC_LOG(LC_LOG_DEBUG, "sim robot: move %llu to [%.3f %.3f %.3f], %.1f mm, %.2f s",
	       (unsigned long long)r->moves, pose->t[0], pose->t[1], pose->t[2], dist,
	       r->t_end - t);
	pthread_mutex_unlock(&r->mu);
	return 0;
}

/* Sleep on r->cv (r->mu held) until t or a stop; 1 when a stop came. */
static int sleep_until_or_stop(sim_robot *r, double t, unsigned stops)
{
	while (r->stops == stops) {
		double now = lc_monotonic_s();
		if (now >= t)
			return 0;
		struct timespec ts;
		clock_gettime(CLOCK_MONOTONIC, &ts);
		double left = t - now;
		ts.tv_sec += (time_t)left;
		ts.tv_nsec += (long)((left - (double)(time_t)left) * 1e9) + 1;
		if (ts.tv_nsec >= 1000000000L) {
			ts.tv_sec++;
			ts.tv_nsec -= 1000000000L;
		}
		pthread_cond_timedwait(&r->cv, &r->mu, &ts);
	}
	return 1;
}

static int sim_wait_settled(void *state, double timeout_s, lc_diag *diag)
{
	sim_robot *r = state;
	pthread_mutex_lock(&r->mu);
	const unsigned stops = r->stops;
	double now = lc_monotonic_s(), left = r->t_end - now;
	int rc = 0;
	if (left > 0) {
		int cut = sleep_until_or_stop(r, now + (left > timeout_s ? timeout_s : left), stops);
		if (cut)
			rc = lc_fail(diag, LC_EABORTED, "sim robot: stopped while the arm was moving");
		else if (left > timeout_s)
			rc = lc_fail(diag, LC_ETIMEOUT, "sim robot: not settled after %g s", timeout_s);
	}
	pthread_mutex_unlock(&r->mu);
	return rc;
}

static int sim_read_pose(void *state, lc_rigid *pose, lc_diag *diag)
{
	sim_robot *r = state;
	pthread_mutex_lock(&r->mu);
	pose_at(r, lc_monotonic_s(), pose);
	pthread_mutex_unlock(&r->mu);
	return 0;
}

static int sim_laser(void *state, int on, lc_diag *diag)
{
	sim_robot *r = state;
	pthread_mutex_lock(&r->mu);
	int stopped = r->stopped;
	if (!(on && stopped))
		lc_sim_world_arm_laser(r->world, on);
	pthread_mutex_unlock(&r->mu);
	if (on && stopped)
		return lc_fail(diag, LC_EABORTED, "sim robot: stopped on request; the laser stays off");
	return 0;
}

static int sim_stop(void *state)
{
	sim_robot *r = state;
	pthread_mutex_lock(&r->mu);
	double t = lc_monotonic_s();
	if (t < r->t_end) {
		lc_rigid here;
		pose_at(r, t, &here);
		/* what the emulator's log says of a real STOP, for the tests */
		LC_LOG(LC_LOG_INFO, "sim robot: STOP during move %llu, %.3f s before it would have settled; "
		       "arm halted at [%.3f %.3f %.3f]", (unsigned long long)r->moves, r->t_end - t, here.t[0],
		       here.t[1], here.t[2]);
		r->from = r->to = here;
		r->t_start = r->t_end = t;
		r->move_s = 0;
	} else if (!r->stopped) {
		LC_LOG(LC_LOG_INFO, "sim robot: STOP at rest after move %llu", (unsigned long long)r->moves);
	}
	lc_sim_world_arm_laser(r->world, 0);
	r->stopped = 1;
	r->stops++;
	pthread_cond_broadcast(&r->cv);
	pthread_mutex_unlock(&r->mu);
	return 0;
}

static void sim_close(void *state)
{
	sim_robot *r = state;
	if (!r)
		return;
	lc_sim_world_release(r->world);
	pthread_cond_destroy(&r->cv);
	pthread_mutex_destroy(&r->mu);
	free(r);
}

const lc_robot_ops lc_robot_sim_ops = {
	.name = "sim",
	.open = sim_open,
	.move = sim_move,
	.wait_settled = sim_wait_settled,
	.read_pose = sim_read_pose,
	.laser = sim_laser,
	.stop = sim_stop,
	.close = sim_close,
	.check_options = sim_check_options,
};
