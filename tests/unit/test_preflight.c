/* The checks before the robot's first move (issue 17 item 1): a result or a
 * dataset root that cannot be written, a resume directory that is no run,
 * a file system without room for the frames, each refused with the path and
 * the way out, and by lc_run_calibration before any motion. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include "lasercal/config.h"
#include "lasercal/preflight.h"
#include "lasercal/run.h"
#include "test_util.h"

static void test_paths(void **st)
{
	(void)st;
	char *dir = make_tmpdir("preflight");
	char file[600], path[700], res[700];
	snprintf(file, sizeof file, "%s/plain", dir);
	write_text(file, "x");
	snprintf(res, sizeof res, "%s/r.yaml", dir);
	lc_diag d = { "" };
	assert_int_equal(lc_preflight_paths(res, "-o", dir, NULL, &d), 0);

	/* -o in a directory that does not exist */
	snprintf(path, sizeof path, "%s/missing/dir/r.yaml", dir);
	assert_int_equal(lc_preflight_paths(path, "-o", dir, NULL, &d), LC_EINVAL);
	assert_non_null(strstr(d.msg, "missing/dir"));
	assert_non_null(strstr(d.msg, "nothing has moved"));

	/* a dataset root below a regular file cannot be made */
	snprintf(path, sizeof path, "%s/sub", file);
	assert_int_equal(lc_preflight_paths(res, "-o", path, NULL, &d), LC_EINVAL);
	assert_non_null(strstr(d.msg, path));
	assert_non_null(strstr(d.msg, "--dataset"));
	/* the root itself a file */
	assert_int_equal(lc_preflight_paths(res, "-o", file, NULL, &d), LC_EINVAL);
	assert_non_null(strstr(d.msg, file));
	assert_non_null(strstr(d.msg, "--dataset"));
	/* a missing root is made, as the run makes it */
	snprintf(path, sizeof path, "%s/new/root", dir);
	assert_int_equal(lc_preflight_paths(res, "-o", path, NULL, &d), 0);
	struct stat sb;
	assert_int_equal(stat(path, &sb), 0);

	/* --resume DIR: missing, and a directory that holds no run */
	snprintf(path, sizeof path, "%s/nope", dir);
	assert_int_equal(lc_preflight_paths(res, "-o", dir, path, &d), LC_EINVAL);
	assert_non_null(strstr(d.msg, "--resume"));
	assert_null(strstr(d.msg, "--solve"));
	assert_int_equal(lc_preflight_paths(res, "-o", dir, dir, &d), LC_EINVAL);
	assert_non_null(strstr(d.msg, "run.yaml"));
	snprintf(path, sizeof path, "%s/run.yaml", dir);
	write_text(path, "lasercal_run: 1\n");
	assert_int_equal(lc_preflight_paths(res, "-o", "/nonexistent-root", dir, &d), 0);
	rm_tree(dir);
}

static void test_space(void **st)
{
	(void)st;
	/* 90 poses of 640x480 8-bit frames: ~26 MiB; a laser-off frame doubles the frames */
	uint64_t one = lc_preflight_run_bytes(90, 640, 480, 8, 0), two = lc_preflight_run_bytes(90, 640, 480, 8, 1);
	assert_true(one > 90ull * 640 * 480 && one < 90ull * 640 * 480 * 3 / 2);
	assert_true(two > 2 * 90ull * 640 * 480 && two < one * 2);
	assert_true(lc_preflight_run_bytes(90, 640, 480, 16, 0) > 2 * 90ull * 640 * 480);
	lc_diag d = { "" };
	assert_int_equal(lc_preflight_space("/tmp", 4096, 1, &d), 0);
	assert_int_equal(lc_preflight_space("/tmp", UINT64_MAX / 4, 90, &d), LC_EIO);
	assert_non_null(strstr(d.msg, "MiB free"));
	assert_non_null(strstr(d.msg, "90 poses"));
	assert_non_null(strstr(d.msg, "--dataset"));
}

typedef struct seen {
	int moving;
} seen;

static void on_progress(void *ctx, const lc_run_progress *p)
{
	if (!strcmp(p->phase, "moving") || !strcmp(p->phase, "capturing"))
		((seen *)ctx)->moving++;
}

/* lc_run_calibration on the built-in cell refuses an unwritable output
 * before the drivers move anything, and records no dataset. */
static void test_run_refuses_before_motion(void **st)
{
	(void)st;
	char *dir = make_tmpdir("preflight-run");
	char file[600], root[700], res[700];
	snprintf(file, sizeof file, "%s/plain", dir);
	write_text(file, "x");
	lc_config cfg;
	lc_diag d = { "" };
	assert_int_equal(lc_config_load_default(NULL, &cfg, &d), 0);
	lc_run_outcome *out = calloc(1, sizeof *out);
	assert_non_null(out);
	seen s = { 0 };
	lc_run_hooks hooks = { .ctx = &s, .progress = on_progress };
	lc_run_options opt;
	lc_run_options_default(&opt);
	snprintf(root, sizeof root, "%s/ds", dir);
	snprintf(res, sizeof res, "%s/missing/r.yaml", dir);
	opt.dataset_root = root;
	opt.result_path = res;
	assert_int_equal(lc_run_calibration(&cfg, &opt, &hooks, out, &d), LC_EINVAL);
	assert_non_null(strstr(d.msg, "missing"));
	assert_int_equal(s.moving, 0);
	assert_int_equal(out->dataset_dir[0], 0);

	snprintf(res, sizeof res, "%s/r.yaml", dir);
	snprintf(root, sizeof root, "%s/sub", file);
	assert_int_equal(lc_run_calibration(&cfg, &opt, &hooks, out, &d), LC_EINVAL);
	assert_non_null(strstr(d.msg, "dataset root"));
	assert_int_equal(s.moving, 0);
	assert_int_equal(out->dataset_dir[0], 0);
	free(out);
	lc_config_free(&cfg);
	rm_tree(dir);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		CASE("output and dataset paths checked, each refusal names the path and the way out", test_paths, NULL),
		CASE("the run's frames need the room the file system has", test_space, NULL),
		CASE("lc_run_calibration refuses before anything moves", test_run_refuses_before_motion, NULL),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
