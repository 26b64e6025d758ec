/* Verify (src/run/verify.c): the choice of poses, the residuals of recorded
 * stripes against a calibration, and the verdict. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>

#include "lasercal/dataset.h"
#include "lasercal/synth.h"
#include "lasercal/verify.h"
#include "test_util.h"

/* A plan of 3 planes x 10 poses, pose i on plane i / 10. */
static void fake_plan(lc_plan *p)
{
	memset(p, 0, sizeof *p);
	p->n = 30;
	p->n_planes = 3;
	p->speed_mm_s = 50;
	p->poses = calloc(p->n, sizeof *p->poses);
	assert_non_null(p->poses);
	for (size_t i = 0; i < p->n; i++) {
		p->poses[i].plane = (int)(i / 10);
		p->poses[i].group = (int)(i / 5);
		p->poses[i].hand.t[0] = (double)i; /* identifies the pose */
	}
}

static void test_plan_choice(void **state)
{
	(void)state;
	lc_plan full, v;
	lc_diag diag = { "" };
	fake_plan(&full);
	lc_verify_config lim = { .poses = 4, .plane = -1, .drift_px = 1 };

	/* stations: spread over the whole plan, first and last included */
	assert_int_equal(lc_verify_plan(&full, &lim, LC_PLANE_CHANGE_STATIONS, &v, &diag), 0);
	assert_int_equal(v.n, 4);
	const double want[4] = { 0, 10, 19, 29 };
	for (int k = 0; k < 4; k++)
		assert_true(v.poses[k].hand.t[0] == want[k]);
	assert_true(v.speed_mm_s == 50);
	lc_plan_free(&v);

	/* operator: only the last plane, where the calibration left the cell */
	assert_int_equal(lc_verify_plan(&full, &lim, LC_PLANE_CHANGE_OPERATOR, &v, &diag), 0);
	assert_int_equal(v.n, 4);
	for (size_t k = 0; k < v.n; k++)
		assert_int_equal(v.poses[k].plane, 2);
	assert_true(v.poses[0].hand.t[0] == 20 && v.poses[3].hand.t[0] == 29);
	lc_plan_free(&v);

	/* a chosen plane; more poses asked than it has: all of them, once */
	lim.plane = 1;
	lim.poses = 50;
	assert_int_equal(lc_verify_plan(&full, &lim, LC_PLANE_CHANGE_OPERATOR, &v, &diag), 0);
	assert_int_equal(v.n, 10);
	for (size_t k = 0; k < v.n; k++)
		assert_true(v.poses[k].hand.t[0] == 10 + (double)k);
	lc_plan_free(&v);

	/* one pose */
	lim.poses = 1;
	assert_int_equal(lc_verify_plan(&full, &lim, LC_PLANE_CHANGE_OPERATOR, &v, &diag), 0);
	assert_int_equal(v.n, 1);
	lc_plan_free(&v);

	/* a plane without poses */
	lim.plane = 7;
	assert_int_equal(lc_verify_plan(&full, &lim, LC_PLANE_CHANGE_OPERATOR, &v, &diag), LC_EINVAL);
	assert_non_null(strstr(diag.msg, "verify.plane"));
	lc_plan_free(&full);
}

typedef struct synth_ds {
	char *dir;
	lc_cell truth;
	lc_dataset ds;
} synth_ds;

/* A paper-sim dataset observed with image noise sigma_px, loaded back. */
static void make_dataset(synth_ds *s, double sigma_px, uint64_t seed)
{
	assert_int_equal(lc_synth_cell("paper-sim", &s->truth), 0);
	lc_plan_shape po;
	lc_plan_shape_default(&po);
	po.groups = 2;
	po.steps = 2;
	lc_synth_set d;
	lc_diag diag = { "" };
	assert_int_equal(lc_synth_plan(&s->truth, &po, &d, &diag), 0);
	lc_synth_noise noise = { .image_px = sigma_px };
	assert_int_equal(lc_synth_observe(&s->truth, &d, LC_SYNTH_POINTS_PER_STRIPE, &noise, seed, &diag), 0);
	s->dir = make_tmpdir("verify");
	assert_int_equal(lc_synth_write_dataset(s->dir, &s->truth, d.samples, d.n, &diag), 0);
	lc_synth_free(&d);
	assert_int_equal(lc_dataset_load(s->dir, &s->ds, &diag), 0);
}

static void free_dataset(synth_ds *s)
{
	lc_dataset_free(&s->ds);
	rm_tree(s->dir);
}

/* Against the true cell the residual is the image noise; every centre counts. */
static void test_stats_truth(void **state)
{
	(void)state;
	uint64_t seed = seed_from_env(11);
	print_message("seed %llu (LC_SEED to replay)\n", (unsigned long long)seed);
	const double sigmas[] = { 0.0, 0.1, 0.3 };
	for (size_t i = 0; i < sizeof sigmas / sizeof sigmas[0]; i++) {
		synth_ds s;
		make_dataset(&s, sigmas[i], seed);
		lc_verify_stats st;
		lc_diag diag = { "" };
		assert_int_equal(lc_verify_stats_compute(&s.truth, &s.ds, &st, &diag), 0);
		size_t total = 0;
		for (size_t k = 0; k < s.ds.n_samples; k++)
			total += s.ds.samples[k].n_points;
		print_message("noise %.2f px: %zu centres, RMS %.4f px (max %.4f), %.4f mm (max %.4f)\n", sigmas[i],
			      st.points, st.rms_px, st.max_px, st.rms_mm, st.max_mm);
		assert_int_equal(st.points, total);
		assert_int_equal(st.missing, 0);
		assert_int_equal(st.samples, s.ds.n_samples);
		/* the distance across the stripe of isotropic noise has the noise's sigma */
		assert_true(st.rms_px <= 0.01 + 1.15 * sigmas[i]);
		assert_true(st.rms_px >= 0.85 * sigmas[i]);
		assert_true(st.max_px >= st.rms_px);
		/* paper-sim: the planes are ~450-650 mm from a 1000 px camera: ~0.5 mm per px */
		if (sigmas[i] > 0) {
			double ratio = st.rms_mm / st.rms_px;
			assert_true(ratio > 0.3 && ratio < 1.0);
		}
		double plane_pts = 0;
		for (int p = 0; p < st.n_planes; p++)
			plane_pts += (double)st.plane_points[p];
		assert_true(plane_pts == (double)st.points);
		free_dataset(&s);
	}
}

/* A camera that moved after the calibration: the residual grows with the move. */
static void test_stats_moved_camera(void **state)
{
	(void)state;
	uint64_t seed = seed_from_env(12);
	print_message("seed %llu (LC_SEED to replay)\n", (unsigned long long)seed);
	synth_ds s;
	make_dataset(&s, 0.1, seed);
	double last_px = 0, last_mm = 0;
	const double moves_mm[] = { 0.5, 1, 2, 4 };
	for (size_t i = 0; i < sizeof moves_mm / sizeof moves_mm[0]; i++) {
		/* the stored calibration is the old camera pose: the camera moved by -d */
		lc_cell cal = s.truth;
		cal.camera_in_base.t[0] += moves_mm[i];
		cal.camera_in_base.t[2] -= moves_mm[i];
		lc_verify_stats st;
		lc_diag diag = { "" };
		assert_int_equal(lc_verify_stats_compute(&cal, &s.ds, &st, &diag), 0);
		print_message("camera moved %.1f mm (x and z): RMS %.3f px, %.3f mm\n", moves_mm[i], st.rms_px,
			      st.rms_mm);
		assert_true(st.rms_px > last_px && st.rms_mm > last_mm);
		/* in the plane the error is at most the move (sqrt 2 d), and a good part of it */
		assert_true(st.rms_mm < 1.5 * moves_mm[i] && st.rms_mm > 0.15 * moves_mm[i]);
		last_px = st.rms_px;
		last_mm = st.rms_mm;
	}
	/* a tilt of 0.2 deg about the camera's x axis moves the image by 3.5 px
	 * along v at f = 1000: the residual is the part across each stripe */
	lc_cell cal = s.truth;
	const double x_axis[3] = { 1, 0, 0 };
	double tilt[9];
	lc_rot_axis_angle_deg(x_axis, 0.2, tilt);
	lc_mat3_mul(s.truth.camera_in_base.R, tilt, cal.camera_in_base.R);
	lc_verify_stats st;
	lc_diag diag = { "" };
	assert_int_equal(lc_verify_stats_compute(&cal, &s.ds, &st, &diag), 0);
	print_message("camera tilted 0.2 deg: RMS %.3f px, %.3f mm\n", st.rms_px, st.rms_mm);
	assert_true(st.rms_px > 1.0 && st.rms_px < 3.6);

	/* a calibration with fewer planes than the data */
	cal = s.truth;
	cal.n_planes = 1;
	assert_int_equal(lc_verify_stats_compute(&cal, &s.ds, &st, &diag), LC_EDATA);
	assert_non_null(strstr(diag.msg, "plane 1"));
	free_dataset(&s);
}

typedef struct judge_case {
	const char *desc;
	lc_verify_stats st;
	lc_verify_config lim;
	size_t planned, recorded;
	int drift;
	const char *says;
} judge_case;

static const judge_case judge_cases[] = {
	{ "judge: within the px limit passes", { .points = 100, .rms_px = 0.4, .rms_mm = 0.2 },
	  { .drift_px = 1, .drift_mm = 0 }, 6, 6, 0, "pass: RMS residual 0.400 px" },
	{ "judge: over the px limit", { .points = 100, .rms_px = 1.4, .rms_mm = 0.2 },
	  { .drift_px = 1, .drift_mm = 0.5 }, 6, 6, 1, "verify.drift_px" },
	{ "judge: over the mm limit", { .points = 100, .rms_px = 0.4, .rms_mm = 0.7 },
	  { .drift_px = 1, .drift_mm = 0.5 }, 6, 6, 1, "verify.drift_mm" },
	{ "judge: mm limit 0 is off", { .points = 100, .rms_px = 0.4, .rms_mm = 70 },
	  { .drift_px = 1, .drift_mm = 0 }, 6, 6, 0, "pass" },
	{ "judge: NaN residual is drift", { .points = 100, .rms_px = NAN, .rms_mm = NAN },
	  { .drift_px = 1, .drift_mm = 0 }, 6, 6, 1, "drift" },
	{ "judge: most poses without a stripe", { .points = 100, .rms_px = 0.1, .rms_mm = 0.1 },
	  { .drift_px = 1, .drift_mm = 0 }, 6, 2, 1, "only 2 of 6 poses" },
	{ "judge: half the poses is enough", { .points = 100, .rms_px = 0.1, .rms_mm = 0.1 },
	  { .drift_px = 1, .drift_mm = 0 }, 6, 3, 0, "pass" },
	{ "judge: centres where no stripe is expected", { .points = 10, .missing = 90, .rms_px = 0.1 },
	  { .drift_px = 1, .drift_mm = 0 }, 6, 6, 1, "90 of 100 stripe centres" },
};

static void test_judge(void **state)
{
	const judge_case *c = *state;
	char verdict[256];
	assert_int_equal(lc_verify_judge(&c->st, &c->lim, c->planned, c->recorded, verdict, sizeof verdict), c->drift);
	assert_non_null(strstr(verdict, c->says));
}

/* verify.yaml reads as YAML with the figures a timer job would parse. */
static void test_write(void **state)
{
	(void)state;
	lc_verify_outcome *o = calloc(1, sizeof *o);
	assert_non_null(o);
	char *dir = make_tmpdir("verify-write");
	snprintf(o->result_path, sizeof o->result_path, "/x/current.yaml");
	snprintf(o->run.dataset_dir, sizeof o->run.dataset_dir, "%s", dir);
	o->run.poses_planned = 6;
	o->run.poses_recorded = 5;
	o->limits.drift_px = 1;
	o->stats = (lc_verify_stats){ .points = 300, .rms_px = 0.25, .max_px = 0.9, .rms_mm = 0.125, .max_mm = NAN,
				      .n_planes = 2, .plane_points = { 0, 300 }, .plane_rms_px = { 0, 0.25 } };
	o->drift = 0;
	snprintf(o->verdict, sizeof o->verdict, "pass: fine");
	char path[1200];
	snprintf(path, sizeof path, "%s/verify.yaml", dir);
	lc_diag diag = { "" };
	assert_int_equal(lc_verify_write(path, o, &diag), 0);
	FILE *f = fopen(path, "r");
	assert_non_null(f);
	char buf[4096];
	size_t n = fread(buf, 1, sizeof buf - 1, f);
	fclose(f);
	buf[n] = 0;
	assert_non_null(strstr(buf, "lasercal_verify: 1\n"));
	assert_non_null(strstr(buf, "outcome: pass\n"));
	assert_non_null(strstr(buf, "rms_px: 0.25\n"));
	assert_non_null(strstr(buf, "max_mm: .nan\n"));
	assert_non_null(strstr(buf, "poses: {planned: 6, recorded: 5, skipped: 0}"));
	assert_non_null(strstr(buf, "- {plane: 1, points: 300, rms_px: 0.25}"));
	assert_null(strstr(buf, "plane: 0"));
	snprintf(path, sizeof path, "%s/verify.yaml.tmp", dir);
	assert_int_equal(access(path, F_OK), -1);
	/* an unwritable place: an error naming it */
	assert_int_equal(lc_verify_write("/nonexistent-dir/verify.yaml", o, &diag), LC_EIO);
	assert_non_null(strstr(diag.msg, "/nonexistent-dir/verify.yaml"));
	rm_tree(dir);
	free(o);
}

int main(void)
{
	enum { N_JUDGE = sizeof judge_cases / sizeof judge_cases[0] };
	struct CMUnitTest tests[N_JUDGE + 4];
	size_t n = 0;
	tests[n++] = (struct CMUnitTest)cmocka_unit_test(test_plan_choice);
	tests[n++] = (struct CMUnitTest)cmocka_unit_test(test_stats_truth);
	tests[n++] = (struct CMUnitTest)cmocka_unit_test(test_stats_moved_camera);
	tests[n++] = (struct CMUnitTest)cmocka_unit_test(test_write);
	for (size_t i = 0; i < N_JUDGE; i++)
		tests[n++] = (struct CMUnitTest)CASE(judge_cases[i].desc, test_judge, (void *)&judge_cases[i]);
	return _cmocka_run_group_tests("verify", tests, n, NULL, NULL);
}
