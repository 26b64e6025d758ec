/* The simulated cell shared by the sim camera and the sim robot (see
 * include/lasercal/sim_world.h): found through the run's hub, so that two
 * runs at once have two worlds. */
#include "lasercal/sim_world.h"

#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>

#include "lasercal/synth.h"

struct lc_sim_world {
	int refs;
	lc_driver_hub *hub;   /* the run's, NULL when on its own (or once the hub is gone) */
	/* the sim camera's part */
	int have_truth;
	lc_cell truth;
	uint64_t seed;
	int cam_has_mm, cam_has_deg;
	double cam_mm, cam_deg;
	uint64_t hidden[LC_SIM_WORLD_MAX_HIDDEN];
	size_t n_hidden;
	/* the sim robot's part */
	int robot_is_arm;
	double robot_mm, robot_deg;
	/* the arm */
	int have_arm;
	lc_rigid flange;      /* where the arm was sent (or read back, following the run) */
	atomic_int laser_on;  /* also switched off by the sim robot's stop() from the run's stop watcher */
	int plane;
	uint64_t pose;        /* the current pose's index */
	uint64_t poses;       /* new poses so far */
	int have_true;        /* true_hand is the current pose's */
	lc_rigid true_hand;
};

uint64_t lc_sim_seed_mix(uint64_t seed, uint64_t k, uint64_t salt)
{
	uint64_t z = seed + (k + 1) * 0x9e3779b97f4a7c15ULL + salt;
	z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
	z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
	return z ^ (z >> 31);
}

static void free_world(lc_sim_world *w)
{
	free(w);
}

void lc_sim_world_release(lc_sim_world *w)
{
	if (w && --w->refs == 0)
		free_world(w);
}

/* The hub's reference, dropped when the hub is freed. */
static void hub_release(void *obj)
{
	lc_sim_world *w = obj;
	w->hub = NULL;
	lc_sim_world_release(w);
}

lc_sim_world *lc_sim_world_find(const lc_driver_hub *hub)
{
	return lc_driver_hub_find(hub, LC_SIM_WORLD_NAME);
}

int lc_sim_world_attach(const lc_driver_env *env, lc_sim_world **world, lc_diag *diag)
{
	lc_sim_world *w = lc_sim_world_find(env->hub);
	if (w) {
		w->refs++;
		*world = w;
		return 0;
	}
	if (!(w = calloc(1, sizeof *w)))
		return lc_fail(diag, LC_ENOMEM, "simulated cell: out of memory");
	w->refs = 1;
	w->seed = 1;
	if (env->hub) {
		int rc = lc_driver_hub_leave(env->hub, LC_SIM_WORLD_NAME, w, hub_release);
		if (rc < 0) {
			free_world(w);
			return lc_fail(diag, rc, "simulated cell: cannot join the run's drivers");
		}
		w->hub = env->hub;
		w->refs++;
	}
	*world = w;
	return 0;
}

void lc_sim_world_set_truth(lc_sim_world *w, const lc_cell *truth)
{
	w->truth = *truth;
	w->have_truth = 1;
	lc_driver_hub_set_reference(w->hub, truth);
}

void lc_sim_world_set_seed(lc_sim_world *w, uint64_t seed)
{
	w->seed = seed;
	w->have_true = 0;
}

void lc_sim_world_set_camera_noise(lc_sim_world *w, int has_mm, double mm, int has_deg, double deg)
{
	w->cam_has_mm = has_mm;
	w->cam_mm = mm;
	w->cam_has_deg = has_deg;
	w->cam_deg = deg;
	w->have_true = 0;
}

void lc_sim_world_set_hidden(lc_sim_world *w, const uint64_t *poses, size_t n)
{
	w->n_hidden = n < LC_SIM_WORLD_MAX_HIDDEN ? n : LC_SIM_WORLD_MAX_HIDDEN;
	memcpy(w->hidden, poses, w->n_hidden * sizeof *poses);
}

void lc_sim_world_robot_arm(lc_sim_world *w, double noise_mm, double noise_deg)
{
	w->robot_is_arm = 1;
	w->robot_mm = noise_mm;
	w->robot_deg = noise_deg;
	w->have_true = 0;
}

void lc_sim_world_arm_noise(const lc_sim_world *w, double *mm, double *deg)
{
	*mm = w->cam_has_mm ? w->cam_mm : w->robot_is_arm ? w->robot_mm : 0;
	*deg = w->cam_has_deg ? w->cam_deg : w->robot_is_arm ? w->robot_deg : 0;
}

uint64_t lc_sim_world_poses(const lc_sim_world *w)
{
	return w->poses;
}

/* The arm at flange; index: the run's plan pose, -1 when not said. A new
 * pose (another flange, or another plan pose) gets its own arm error. */
static void arm_at(lc_sim_world *w, const lc_rigid *flange, long index)
{
	int moved = !w->have_arm || memcmp(flange, &w->flange, sizeof *flange) != 0;
	if (!moved && !(index >= 0 && (uint64_t)index != w->pose))
		return;
	w->flange = *flange;
	w->have_arm = 1;
	w->pose = index >= 0 ? (uint64_t)index : w->poses;
	w->poses++;
	w->have_true = 0;
}

void lc_sim_world_arm_move(lc_sim_world *w, const lc_rigid *flange)
{
	const lc_run_position *p = lc_driver_hub_position(w->hub);
	arm_at(w, flange, p ? p->pose : -1);
}

void lc_sim_world_arm_laser(lc_sim_world *w, int on)
{
	w->laser_on = on != 0;
}

/* Where the arm is not the sim robot, it is where the run read it back. */
static void follow_run(lc_sim_world *w)
{
	const lc_run_position *p = lc_driver_hub_position(w->hub);
	if (!p)
		return;
	w->plane = p->plane;
	if (w->robot_is_arm)
		return;
	if (p->settled)
		arm_at(w, &p->flange, p->pose);
	w->laser_on = p->laser_on;
}

/* The same error model as lc_synth_observe: t + N(0, mm) per axis,
 * R Rx(e1) Ry(e2) Rz(e3) with e_i ~ N(0, deg), drawn from (seed, pose). */
static void perturb(const lc_sim_world *w, lc_rigid *out)
{
	double mm, deg;
	lc_sim_world_arm_noise(w, &mm, &deg);
	lc_rng rng;
	lc_rng_seed(&rng, lc_sim_seed_mix(w->seed, w->pose, 0x68616e64u));
	double e[6];
	for (int i = 0; i < 6; i++)
		e[i] = lc_rng_gauss(&rng);
	static const double ax[3][3] = { { 1, 0, 0 }, { 0, 1, 0 }, { 0, 0, 1 } };
	double dR[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };
	for (int i = 0; i < 3; i++) {
		double Ri[9];
		lc_rot_axis_angle_deg(ax[i], e[3 + i] * deg, Ri);
		lc_mat3_mul(dR, Ri, dR);
	}
	lc_mat3_mul(w->flange.R, dR, out->R);
	for (int i = 0; i < 3; i++)
		out->t[i] = w->flange.t[i] + e[i] * mm;
}

void lc_sim_world_scene(lc_sim_world *w, lc_sim_scene *s)
{
	follow_run(w);
	memset(s, 0, sizeof *s);
	s->truth = w->have_truth ? &w->truth : NULL;
	s->have_arm = w->have_arm;
	s->laser_on = w->laser_on;
	s->plane = w->plane;
	if (!w->have_arm)
		return;
	if (!w->have_true) {
		perturb(w, &w->true_hand);
		w->have_true = 1;
	}
	s->true_hand = w->true_hand;
	s->pose = w->pose;
	for (size_t i = 0; i < w->n_hidden; i++)
		if (w->hidden[i] == w->pose)
			s->hidden = 1;
}
