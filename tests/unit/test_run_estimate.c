/* The running estimate's prediction in a run (issue 16, src/run/estimate.c),
 * on the built-in simulated cell, whose nominal geometry is off by up to
 * ~130 px in the image (so its band is a quarter of the diagonal wide): from
 * pose 70 on the sim camera adds the stripe's specular reflection, 60 px
 * beside it and 3.5 x as bright. With the nominal band the reflection is
 * taken for the stripe (silently: the solver has to throw those poses out);
 * with the running estimate's band every recorded centre is the true
 * stripe's. Then the estimate alone: no band before it has predicted poses it
 * had not seen, a band narrower than the nominal one once it has, the
 * nominal one again after two poses rejected in a row. LC_SEED=N replays
 * the camera's noise (default 1). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <fcntl.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "lasercal/config.h"
#include "lasercal/dataset.h"
#include "lasercal/log.h"
#include "lasercal/render.h"
#include "lasercal/run.h"
#include "lasercal/stripe.h"
#include "run/estimate.h"

#include "test_util.h"

enum { REFLECTION_FROM = 70 };

static uint64_t seed;
static char *tmpdir;

/* The built-in cell with a dimmer stripe (so the reflection does not clip
 * to the stripe's level), the reflection, and camera.running_estimate. */
static char *config_text(int running_estimate)
{
	const char *t = lc_config_builtin_yaml;
	size_t n = strlen(t) + 512;
	char *out = malloc(n), *p;
	const char *exp = strstr(t, "    exposure: 180\n"), *cam = strstr(t, "\ncamera:\n");
	assert_non_null(exp);
	assert_non_null(cam);
	assert_true(cam < exp);
	p = out + snprintf(out, n, "%.*s\ncamera:\n  running_estimate: %s\n", (int)(cam - t), t,
			   running_estimate ? "true" : "false");
	const char *after_cam = cam + strlen("\ncamera:\n");
	p += snprintf(p, n - (size_t)(p - out), "%.*s", (int)(exp - after_cam), after_cam);
	p += snprintf(p, n - (size_t)(p - out),
		      "    exposure: 60\n    reflection_px: 60\n    reflection_gain: 3.5\n"
		      "    reflection_from_pose: %d\n    seed: %llu\n", REFLECTION_FROM, (unsigned long long)seed);
	const char *rest = exp + strlen("    exposure: 180\n");
	const char *seed_line = strstr(rest, "    seed: 1\n");
	assert_non_null(seed_line);
	/* the camera's own seed line is replaced by the one above */
	snprintf(p, n - (size_t)(p - out), "%.*s%s", (int)(seed_line - rest), rest, seed_line + strlen("    seed: 1\n"));
	return out;
}

static void run(int running_estimate, const char *root, lc_run_outcome *out)
{
	char *text = config_text(running_estimate);
	lc_config cfg;
	lc_diag dg = { { 0 } };
	if (lc_config_load_buffer("test.yaml", text, strlen(text), &cfg, &dg) < 0)
		fail_msg("config: %s\n%s", dg.msg, text);
	free(text);
	assert_int_equal(cfg.detect.running_estimate, running_estimate);
	lc_run_options opt;
	lc_run_options_default(&opt);
	opt.dataset_root = root;
	opt.record_only = 1;
	opt.write_report = 0;
	int rc = lc_run_calibration(&cfg, &opt, NULL, out, &dg);
	if (rc != 0)
		fail_msg("run: %d %s", rc, dg.msg);
	lc_config_free(&cfg);
	assert_true(out->have_reference);
}

/* The 95th percentile of the distances of sample s's centres from its true
 * stripe (the reference cell's, at the pose read back: the arm's 0.02 mm
 * error is a fraction of a pixel). */
static double off_truth(const lc_cell *truth, const lc_sample *s)
{
	double *uv;
	size_t n;
	assert_int_equal(lc_stripe_predict(truth, s->plane, &s->hand, &uv, &n, NULL), 0);
	assert_true(n >= 2);
	lc_polyline pl = { .pts = uv, .n = n, .cap = n };
	double *d = malloc(s->n_points * sizeof *d);
	for (size_t k = 0; k < s->n_points; k++)
		d[k] = lc_polyline_distance(&pl, s->points[2 * k], s->points[2 * k + 1], NULL);
	for (size_t a = 1; a < s->n_points; a++) /* insertion sort: a few hundred */
		for (size_t b = a; b > 0 && d[b - 1] > d[b]; b--) {
			double x = d[b];
			d[b] = d[b - 1];
			d[b - 1] = x;
		}
	double q = d[(size_t)(0.95 * (double)(s->n_points - 1))];
	free(d);
	free(uv);
	return q;
}

/* The dataset's worst sample from the reflection's first pose on, and how
 * many are more than 30 px off (the reflection's). */
static double worst_off(const lc_run_outcome *out, lc_dataset *ds, size_t *wrong)
{
	lc_diag dg = { { 0 } };
	if (lc_dataset_load(out->dataset_dir, ds, &dg) < 0)
		fail_msg("%s", dg.msg);
	double worst = 0;
	*wrong = 0;
	for (size_t i = 0; i < ds->n_samples; i++) {
		const lc_sample *s = &ds->samples[i];
		assert_true(s->n_points >= 2);
		double e = off_truth(&out->reference, s);
		if (e > worst)
			worst = e;
		*wrong += e > 30;
	}
	return worst;
}

static void test_run_estimate_band(void **state)
{
	(void)state;
	char root[600];
	lc_run_outcome *out = calloc(1, sizeof *out);
	lc_dataset ds;
	size_t wrong;

	/* the nominal band: the reflection is taken for the stripe */
	snprintf(root, sizeof root, "%s/nominal", tmpdir);
	run(0, root, out);
	assert_int_equal(out->poses_estimate_band, 0);
	assert_int_equal(out->estimate_solves, 0);
	double worst = worst_off(out, &ds, &wrong);
	print_message("  nominal band: %zu of %zu samples on the reflection (worst %.1f px off)\n", wrong,
		      ds.n_samples, worst);
	assert_true(wrong >= 5);
	lc_dataset_free(&ds);

	/* the running estimate's band: every centre the true stripe's */
	snprintf(root, sizeof root, "%s/estimate", tmpdir);
	memset(out, 0, sizeof *out);
	run(1, root, out);
	worst = worst_off(out, &ds, &wrong);
	print_message("  estimate's band: %zu recorded, %zu skipped, %zu in its band; worst sample %.2f px off; "
		      "%d solves, %.2f s, longest %.3f s\n", out->poses_recorded, out->poses_skipped,
		      out->poses_estimate_band, worst, out->estimate_solves, out->estimate_s, out->estimate_max_s);
	assert_int_equal(out->poses_recorded, out->poses_planned);
	assert_int_equal(wrong, 0);
	assert_true(worst < 2.0);
	/* the reflection's poses were all in the estimate's band */
	assert_true(out->poses_estimate_band >= out->poses_planned - REFLECTION_FROM);
	assert_int_equal(out->poses_estimate_rejected, 0);
	assert_true(out->estimate_solves >= 1);

	/* the estimate alone, on these samples */
	lc_run_estimate e;
	lc_run_estimate_init(&e, ds.image_width, ds.image_height);
	double band = -1;
	const double nominal = 200;
	size_t i = 0;
	/* not before two groups on each of planes 0 and 1 (40 poses and some):
	 * the closed form's minimum */
	for (; i < 56 && !e.have; i++) {
		assert_int_equal(lc_run_estimate_add(&e, &ds.samples[i]), 0);
		lc_run_estimate_update(&e, ds.samples[i].plane);
		lc_run_estimate_wait(&e); /* the solve runs in a thread: its result, to look at */
	}
	print_message("  estimate alone: the first from %zu poses\n", i);
	assert_true(e.have);
	assert_true(i > 40);
	assert_true(e.plane_known[1]);
	/* solved, but it has not predicted a pose yet: no band of its own */
	assert_null(lc_run_estimate_for(&e, 1, nominal, &band));
	assert_true(band == nominal);
	for (size_t k = 0; k < 3; k++, i++) { /* three poses it had not seen */
		assert_int_equal(ds.samples[i].plane, 1);
		assert_int_equal(lc_run_estimate_add(&e, &ds.samples[i]), 0);
		lc_run_estimate_update(&e, ds.samples[i].plane);
		lc_run_estimate_wait(&e); /* the solve runs in a thread: its result, to look at */
	}
	assert_non_null(lc_run_estimate_for(&e, 1, nominal, &band));
	print_message("  estimate alone: band %.1f px on plane 1 after %zu poses\n", band, i);
	assert_true(band >= 12 && band < 100);
	assert_null(lc_run_estimate_for(&e, 2, nominal, &band)); /* plane 2: no stripe seen */
	for (; i < 72; i++) {
		assert_int_equal(lc_run_estimate_add(&e, &ds.samples[i]), 0);
		lc_run_estimate_update(&e, ds.samples[i].plane);
		lc_run_estimate_wait(&e); /* the solve runs in a thread: its result, to look at */
	}
	int plane = ds.samples[i - 1].plane;
	assert_int_equal(plane, 2);
	const lc_cell *c = lc_run_estimate_for(&e, plane, nominal, &band);
	assert_non_null(c);
	print_message("  estimate alone: band %.1f px on plane %d after %zu poses\n", band, plane, i);
	assert_true(band >= 12 && band < 30);
	/* two poses in a row whose stripe was only outside the band: the nominal one again */
	lc_run_estimate_rejected(&e);
	assert_non_null(lc_run_estimate_for(&e, plane, nominal, &band));
	lc_run_estimate_rejected(&e);
	assert_null(lc_run_estimate_for(&e, plane, nominal, &band));
	assert_true(band == nominal);
	/* a solve still in flight when the run ends: free waits for it and
	 * joins its thread (check-valgrind counts on every thread being joined) */
	for (; i < ds.n_samples && !e.job; i++) {
		assert_int_equal(lc_run_estimate_add(&e, &ds.samples[i]), 0);
		lc_run_estimate_update(&e, ds.samples[i].plane);
	}
	assert_non_null(e.job);
	lc_run_estimate_free(&e);
	assert_null(e.job);
	assert_false(e.threaded);
	lc_dataset_free(&ds);
	free(out);
}

/* camera.running_estimate is a boolean. */
static void test_config_key(void **state)
{
	(void)state;
	const char *t = lc_config_builtin_yaml;
	const char *cam = strstr(t, "\ncamera:\n");
	assert_non_null(cam);
	const char *vals[] = { "true", "false", "maybe" };
	for (int k = 0; k < 3; k++) {
		size_t n = strlen(t) + 64;
		char *text = malloc(n);
		snprintf(text, n, "%.*s\ncamera:\n  running_estimate: %s\n%s", (int)(cam - t), t, vals[k],
			 cam + strlen("\ncamera:\n"));
		lc_config cfg;
		lc_diag dg = { { 0 } };
		int rc = lc_config_load_buffer("test.yaml", text, strlen(text), &cfg, &dg);
		if (k < 2) {
			assert_int_equal(rc, 0);
			assert_int_equal(cfg.detect.running_estimate, k == 0);
			lc_config_free(&cfg);
		} else {
			assert_int_equal(rc, LC_EINVAL);
			assert_non_null(strstr(dg.msg, "camera.running_estimate"));
		}
		free(text);
	}
	lc_config cfg;
	assert_int_equal(lc_config_load_builtin(&cfg, NULL), 0);
	assert_int_equal(cfg.detect.running_estimate, 1); /* the default */
	lc_config_free(&cfg);
}

/* The estimate's quiet phase (lc_log_thread_cap) is its own thread's: a
 * service's other thread keeps its info lines meanwhile. */
struct cap_peer {
	pthread_mutex_t mu;
	pthread_cond_t cv;
	int capped, logged;
};

static void *peer_logs(void *arg)
{
	struct cap_peer *p = arg;
	pthread_mutex_lock(&p->mu);
	while (!p->capped)
		pthread_cond_wait(&p->cv, &p->mu);
	pthread_mutex_unlock(&p->mu);
	LC_LOG(LC_LOG_INFO, "peer: info while the other thread is quiet");
	pthread_mutex_lock(&p->mu);
	p->logged = 1;
	pthread_cond_signal(&p->cv);
	pthread_mutex_unlock(&p->mu);
	return NULL;
}

static void test_log_cap_is_per_thread(void **state)
{
	(void)state;
	char path[600];
	snprintf(path, sizeof path, "%s/log.txt", tmpdir);
	fflush(stderr);
	int saved = dup(2), fd = open(path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
	assert_true(saved >= 0 && fd >= 0);
	dup2(fd, 2);
	close(fd);
	int level = lc_log_level;
	lc_log_level = LC_LOG_INFO;
	struct cap_peer p = { PTHREAD_MUTEX_INITIALIZER, PTHREAD_COND_INITIALIZER, 0, 0 };
	pthread_t th;
	assert_int_equal(pthread_create(&th, NULL, peer_logs, &p), 0);
	assert_int_equal(lc_log_thread_cap(LC_LOG_WARN), -1);
	pthread_mutex_lock(&p.mu);
	p.capped = 1;
	pthread_cond_signal(&p.cv);
	while (!p.logged)
		pthread_cond_wait(&p.cv, &p.mu);
	pthread_mutex_unlock(&p.mu);
	LC_LOG(LC_LOG_INFO, "self: info while quiet");
	LC_LOG(LC_LOG_WARN, "self: warning while quiet");
	assert_int_equal(lc_log_thread_cap(-1), LC_LOG_WARN);
	LC_LOG(LC_LOG_INFO, "self: info after");
	pthread_join(th, NULL);
	lc_log_level = level;
	fflush(stderr);
	dup2(saved, 2);
	close(saved);
	FILE *f = fopen(path, "r");
	assert_non_null(f);
	char text[2000];
	size_t n = fread(text, 1, sizeof text - 1, f);
	text[n] = 0;
	fclose(f);
	assert_non_null(strstr(text, "info: peer: info while the other thread is quiet"));
	assert_null(strstr(text, "self: info while quiet"));
	assert_non_null(strstr(text, "warning: self: warning while quiet"));
	assert_non_null(strstr(text, "info: self: info after"));
}

int main(void)
{
	seed = seed_from_env(1);
	printf("LC_SEED=%llu\n", (unsigned long long)seed);
	tmpdir = make_tmpdir("run_estimate");
	lc_log_level = LC_LOG_ERR;
	const struct CMUnitTest tests[] = {
		CASE("camera.running_estimate", test_config_key, NULL),
		CASE("log: the estimate's quiet phase is its own thread's", test_log_cap_is_per_thread, NULL),
		CASE("run: the running estimate's band keeps the stripe's reflection out where the nominal band "
		     "lets it in; the estimate earns its band and loses it",
		     test_run_estimate_band, NULL),
	};
	int rc = cmocka_run_group_tests(tests, NULL, NULL);
	rm_tree(tmpdir);
	return rc;
}
