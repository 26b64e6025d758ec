/* The dataset writer under faults and the checks of --calibrate --resume:
 * every prefix of a recorded dataset.yaml that ends between two appends
 * loads with the samples before it; a torn last sample (any cut inside its
 * write) is cut by lc_dataset_writer_reopen and appending continues; a disk
 * that fills up mid-append leaves the file at the last whole sample; the run
 * manifest refuses another plan and samples that are not in the plan. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include <errno.h>
#include <fcntl.h>
#include <sys/resource.h>
#include <signal.h>

#include "lasercal/config.h"
#include "lasercal/dataset.h"
#include "lasercal/plan.h"
#include "lasercal/resume.h"
#include "test_util.h"

#define N_SAMPLES 6

static void sample_of(const lc_sample *p, double *pts, lc_sample *s)
{
	*s = *p; /* the plan's pose, observed */
	for (int k = 0; k < 40; k++) {
		pts[2 * k] = 10.25 + 7.125 * k + p->step;
		pts[2 * k + 1] = 200.5 + 0.3 * k + p->group;
	}
	s->points = pts;
	s->n_points = 40;
	s->has_points = 1;
}

static char *slurp(const char *path, size_t *len)
{
	FILE *f = fopen(path, "rb");
	assert_non_null(f);
	fseek(f, 0, SEEK_END);
	*len = (size_t)ftell(f);
	rewind(f);
	char *b = malloc(*len + 1);
	assert_non_null(b);
	assert_int_equal(fread(b, 1, *len, f), *len);
	fclose(f);
	return b;
}

static void put(const char *path, const char *b, size_t len)
{
	FILE *f = fopen(path, "wb");
	assert_non_null(f);
	assert_int_equal(fwrite(b, 1, len, f), len);
	assert_int_equal(fclose(f), 0);
}

typedef struct fixture {
	lc_config cfg;
	lc_plan plan;
	char *dir, *yaml;
	size_t ends[N_SAMPLES + 1]; /* file size after the header and after each append */
} fixture;

/* The built-in cell's plan; its first N_SAMPLES poses recorded into a fresh dataset. */
static void record(fixture *fx, const char *tag)
{
	lc_diag diag = { "" };
	assert_int_equal(lc_config_load_builtin(&fx->cfg, &diag), 0);
	assert_int_equal(lc_plan_build(&fx->cfg, &fx->plan, &diag), 0);
	fx->dir = make_tmpdir(tag);
	fx->yaml = malloc(strlen(fx->dir) + 32);
	sprintf(fx->yaml, "%s/dataset.yaml", fx->dir);
	lc_dataset_writer *w;
	assert_int_equal(lc_dataset_writer_open(fx->dir, 640, 480, &w, &diag), 0);
	assert_int_equal(lc_run_manifest_write(fx->dir, &fx->cfg, &fx->plan, &diag), 0);
	struct stat st;
	assert_int_equal(stat(fx->yaml, &st), 0);
	fx->ends[0] = (size_t)st.st_size;
	for (int i = 0; i < N_SAMPLES; i++) {
		double pts[80];
		lc_sample s;
		sample_of(&fx->plan.poses[i], pts, &s);
		assert_int_equal(lc_dataset_writer_append(w, &s, &diag), 0);
		assert_int_equal(stat(fx->yaml, &st), 0);
		fx->ends[i + 1] = (size_t)st.st_size;
	}
	assert_int_equal(lc_dataset_writer_close(w), 0);
}

static void release(fixture *fx)
{
	lc_plan_free(&fx->plan);
	lc_config_free(&fx->cfg);
	free(fx->yaml);
	rm_tree(fx->dir);
}

/* Every cut of the file: between appends it loads as is; inside an append,
 * reopen cuts the torn sample and appending the rest gives the full dataset. */
static void test_every_cut(void **state)
{
	(void)state;
	fixture fx;
	record(&fx, "resume-cut");
	size_t len;
	char *full = slurp(fx.yaml, &len);
	assert_int_equal(len, fx.ends[N_SAMPLES]);
	int torn_cases = 0;
	/* every 13th byte, and each append's end and the bytes either side */
	int cuts = 0;
	for (size_t cut = fx.ends[0]; cut <= len; cut++) {
		int near_end = 0;
		for (int k = 0; k <= N_SAMPLES; k++)
			near_end |= cut + 1 >= fx.ends[k] && cut <= fx.ends[k] + 1;
		if (!near_end && cut % 13)
			continue;
		cuts++;
		put(fx.yaml, full, cut);
		size_t whole = 0;
		while (whole < N_SAMPLES && fx.ends[whole + 1] <= cut)
			whole++;
		int between = fx.ends[whole] == cut;
		lc_dataset ds;
		lc_diag diag = { "" };
		if (between && whole > 0) {
			assert_int_equal(lc_dataset_load(fx.dir, &ds, &diag), 0);
			assert_int_equal(ds.n_samples, whole);
			lc_dataset_free(&ds);
		}
		lc_dataset_writer *w;
		size_t n = 99;
		int rc = lc_dataset_writer_reopen(fx.dir, &w, &n, &diag);
		if (rc != 0)
			fail_msg("cut at byte %zu: reopen: %s", cut, diag.msg);
		assert_int_equal(n, whole);
		torn_cases += !between;
		for (size_t i = whole; i < N_SAMPLES; i++) {
			double pts[80];
			lc_sample s;
			sample_of(&fx.plan.poses[i], pts, &s);
			assert_int_equal(lc_dataset_writer_append(w, &s, &diag), 0);
		}
		assert_int_equal(lc_dataset_writer_close(w), 0);
		size_t len2;
		char *again = slurp(fx.yaml, &len2);
		if (len2 != len || memcmp(again, full, len) != 0)
			fail_msg("cut at byte %zu: the resumed file (%zu bytes) differs from the uninterrupted one (%zu bytes)", cut, len2, len);
		free(again);
	}
	print_message("%d cuts of %zu bytes, %d inside a sample's write: all recovered to the same file\n",
		      cuts, len, torn_cases);
	free(full);
	release(&fx);
}

/* RLIMIT_FSIZE as a full disk: the append that does not fit fails with
 * LC_EIO and the file is cut back to the samples before it. */
static void test_disk_full(void **state)
{
	(void)state;
	fixture fx;
	record(&fx, "resume-full");
	size_t len;
	char *full = slurp(fx.yaml, &len);
	put(fx.yaml, full, fx.ends[0]);
	struct rlimit old, lim;
	getrlimit(RLIMIT_FSIZE, &old);
	signal(SIGXFSZ, SIG_IGN);
	size_t limit = (fx.ends[3] + fx.ends[4]) / 2; /* room for 3 samples and half the 4th */
	lim.rlim_cur = limit;
	lim.rlim_max = old.rlim_max;
	lc_dataset_writer *w;
	size_t n;
	lc_diag diag = { "" };
	assert_int_equal(lc_dataset_writer_reopen(fx.dir, &w, &n, &diag), 0);
	assert_int_equal(setrlimit(RLIMIT_FSIZE, &lim), 0);
	int rc = 0;
	size_t i;
	for (i = 0; i < N_SAMPLES && rc == 0; i++) {
		double pts[80];
		lc_sample s;
		sample_of(&fx.plan.poses[i], pts, &s);
		rc = lc_dataset_writer_append(w, &s, &diag);
	}
	setrlimit(RLIMIT_FSIZE, &old);
	assert_int_equal(rc, LC_EIO);
	assert_int_equal(i, 4);
	print_message("full disk at byte %zu: %s\n", limit, diag.msg);
	assert_non_null(strstr(diag.msg, "cut back to the last whole sample"));
	lc_dataset_writer_close(w);
	struct stat st;
	assert_int_equal(stat(fx.yaml, &st), 0);
	assert_int_equal((size_t)st.st_size, fx.ends[3]);
	lc_dataset ds;
	assert_int_equal(lc_dataset_load(fx.dir, &ds, &diag), 0);
	assert_int_equal(ds.n_samples, 3);
	lc_dataset_free(&ds);
	free(full);
	release(&fx);
}

/* The manifest: the same plan resumes with its recorded poses marked; another
 * plan, a sample outside the plan and a missing manifest are refused. */
static void test_manifest(void **state)
{
	(void)state;
	fixture fx;
	record(&fx, "resume-plan");
	lc_dataset ds;
	lc_diag diag = { "" };
	assert_int_equal(lc_dataset_load(fx.dir, &ds, &diag), 0);
	unsigned char *done = calloc(fx.plan.n, 1);
	size_t n_done;
	assert_int_equal(lc_resume_check(fx.dir, &fx.plan, &ds, done, &n_done, &diag), 0);
	assert_int_equal(n_done, N_SAMPLES);
	for (size_t i = 0; i < fx.plan.n; i++)
		assert_int_equal(done[i], i < N_SAMPLES);

	/* another plan: one pose moved by 1 um, or one pose fewer */
	lc_plan other = fx.plan;
	other.poses = malloc(fx.plan.n * sizeof *other.poses);
	assert_non_null(other.poses);
	memcpy(other.poses, fx.plan.poses, fx.plan.n * sizeof *other.poses);
	assert_true(lc_plan_fingerprint(&other) == lc_plan_fingerprint(&fx.plan));
	other.poses[50].hand.t[2] += 1e-3;
	assert_true(lc_plan_fingerprint(&other) != lc_plan_fingerprint(&fx.plan));
	assert_int_equal(lc_resume_check(fx.dir, &other, &ds, done, &n_done, &diag), LC_EINVAL);
	print_message("other plan: %s\n", diag.msg);
	assert_non_null(strstr(diag.msg, "recorded for another plan"));
	other.poses[50].hand.t[2] -= 1e-3;
	other.n--;
	assert_int_equal(lc_resume_check(fx.dir, &other, &ds, done, &n_done, &diag), LC_EINVAL);
	other.n++;
	lc_plan_free(&other);

	/* a sample that is no pose of the plan */
	ds.samples[2].step = 77;
	assert_int_equal(lc_resume_check(fx.dir, &fx.plan, &ds, done, &n_done, &diag), LC_EDATA);
	assert_non_null(strstr(diag.msg, "sample 2 "));
	ds.samples[2].step = ds.samples[1].step;
	ds.samples[2].group = ds.samples[1].group;
	ds.samples[2].direction = ds.samples[1].direction;
	assert_int_equal(lc_resume_check(fx.dir, &fx.plan, &ds, done, &n_done, &diag), LC_EDATA);
	assert_non_null(strstr(diag.msg, "recorded twice"));
	lc_dataset_free(&ds);

	/* no manifest */
	char mf[1200];
	snprintf(mf, sizeof mf, "%s/" LC_RUN_MANIFEST, fx.dir);
	assert_int_equal(unlink(mf), 0);
	lc_dataset empty = { 0 };
	assert_int_equal(lc_resume_check(fx.dir, &fx.plan, &empty, done, &n_done, &diag), LC_EINVAL);
	assert_non_null(strstr(diag.msg, "no readable run manifest"));
	free(done);
	release(&fx);
}

/* --resume without DIR takes the newest calibration run: a newer --verify
 * run beside it is skipped, and resuming that one by name is refused. */
static void test_latest_skips_verify(void **state)
{
	(void)state;
	fixture fx;
	record(&fx, "resume-latest");
	lc_diag diag = { "" };
	char *root = make_tmpdir("resume-root"), cal[1200], ver[1200], got[1200];
	snprintf(cal, sizeof cal, "%s/20261217T080000Z", root);
	snprintf(ver, sizeof ver, "%s/20261217T090000Z", root);
	assert_int_equal(mkdir(cal, 0755), 0);
	assert_int_equal(mkdir(ver, 0755), 0);
	assert_int_equal(lc_run_manifest_write(cal, &fx.cfg, &fx.plan, &diag), 0);
	assert_int_equal(lc_run_manifest_write_kind(ver, &fx.cfg, &fx.plan, LC_RUN_KIND_VERIFY, &diag), 0);
	assert_int_equal(lc_resume_latest(root, got, sizeof got, &diag), 0);
	assert_string_equal(got, cal);
	unsigned char *done = calloc(fx.plan.n, 1);
	size_t n_done;
	lc_dataset empty = { 0 };
	assert_int_equal(lc_resume_check(ver, &fx.plan, &empty, done, &n_done, &diag), LC_EINVAL);
	assert_non_null(strstr(diag.msg, "dataset of a --verify run"));
	assert_int_equal(lc_resume_check(cal, &fx.plan, &empty, done, &n_done, &diag), 0);
	/* only a verify run: none to resume, and it says why */
	char mf[1300];
	snprintf(mf, sizeof mf, "%s/" LC_RUN_MANIFEST, cal);
	assert_int_equal(unlink(mf), 0);
	assert_int_equal(lc_resume_latest(root, got, sizeof got, &diag), LC_EINVAL);
	assert_non_null(strstr(diag.msg, "--verify runs are not resumed"));
	free(done);
	rm_tree(root);
	release(&fx);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_every_cut),
		cmocka_unit_test(test_disk_full),
		cmocka_unit_test(test_manifest),
		cmocka_unit_test(test_latest_skips_verify),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
