/* Result file v1: the writer is atomic and keeps .prev, the file is plain
 * YAML with the contract's keys, the reader round-trips it exactly and names
 * file, line and key on error; the summary prints the table. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <errno.h>
#include <ftw.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "lasercal/model.h"
#include "lasercal/result.h"
#include "lasercal/yaml_util.h"
#include "test_util.h"

/* ------------------------------------------------------------ helpers */

static char *slurp(const char *path)
{
	FILE *f = fopen(path, "rb");
	if (!f)
		return NULL;
	char *buf = malloc(1 << 20);
	size_t n = fread(buf, 1, (1 << 20) - 1, f);
	buf[n] = 0;
	fclose(f);
	return buf;
}

/* A solution with awkward numbers everywhere and NaN sigmas. */
static void make_solution(lc_solution *s, int n_planes)
{
	memset(s, 0, sizeof *s);
	lc_cell *c = &s->refined;
	c->camera = (lc_camera){ .width = 1280, .height = 1024, .fu = 1000.0 / 3, .fv = 2001.5,
				 .skew = -1e-7, .u0 = 640.0000000000001, .v0 = 511.9, .k1 = -0.21,
				 .k2 = 0.0345, .p1 = 1e-300, .p2 = -0.0 };
	double zyx[3] = { -90.5, -10.25, -170.125 };
	lc_rot_from_zyx_deg(zyx, c->camera_in_base.R);
	c->camera_in_base.t[0] = 510.1;
	c->camera_in_base.t[1] = 151.0 / 7;
	c->camera_in_base.t[2] = 430;
	c->laser_a[0] = 8.73;
	c->laser_a[1] = 17.48;
	c->laser_a[2] = 43.65;
	c->n_planes = n_planes;
	for (int p = 0; p < n_planes; p++)
		for (int i = 0; i < 3; i++)
			c->plane_a[p][i] = 48.68 * (p + 1) - 31.47 * i + 1.0 / 3;
	s->closed_form = *c;
	s->closed_form.camera.fu += 3.5;
	s->closed_form.laser_a[2] -= 0.01;
	double *sg = (double *)&s->sigma;
	for (size_t i = 0; i < sizeof s->sigma / sizeof(double); i++)
		sg[i] = 0.001 * (double)(i + 1) / 3;
	s->sigma.k2 = NAN;
	s->sigma.plane_a[0][1] = NAN;
	s->converged = 1;
	s->rms_px = 0.21234567890123;
	s->samples = 90;
	s->points = 5400;
	snprintf(s->start, sizeof s->start, "constrained");
	s->starts_tried = 3;
	s->iterations = 17;
	s->cost = 123.456;
	s->seconds = 0.42;
}

static int same_double(double a, double b)
{
	return (isnan(a) && isnan(b)) || memcmp(&a, &b, sizeof a) == 0;
}

static void assert_same_cell(const lc_cell *a, const lc_cell *b, const char *what)
{
	const lc_camera *x = &a->camera, *y = &b->camera;
	if (x->width != y->width || x->height != y->height)
		fail_msg("%s: image size", what);
	const double xa[9] = { x->fu, x->fv, x->skew, x->u0, x->v0, x->k1, x->k2, x->p1, x->p2 };
	const double ya[9] = { y->fu, y->fv, y->skew, y->u0, y->v0, y->k1, y->k2, y->p1, y->p2 };
	for (int i = 0; i < 9; i++)
		if (!same_double(xa[i], ya[i]))
			fail_msg("%s: camera number %d: %.17g vs %.17g", what, i, xa[i], ya[i]);
	assert_memory_equal(&a->camera_in_base, &b->camera_in_base, sizeof a->camera_in_base);
	assert_memory_equal(a->laser_a, b->laser_a, sizeof a->laser_a);
	assert_int_equal(a->n_planes, b->n_planes);
	assert_memory_equal(a->plane_a, b->plane_a, (size_t)a->n_planes * sizeof a->plane_a[0]);
}

static void assert_same_solution(const lc_solution *a, const lc_solution *b, int n_planes)
{
	assert_same_cell(&a->refined, &b->refined, "refined");
	assert_same_cell(&a->closed_form, &b->closed_form, "closed_form");
	const double *x = (const double *)&a->sigma, *y = (const double *)&b->sigma;
	size_t n_sigma = offsetof(lc_cell_sigma, plane_a) / sizeof(double) + 3 * (size_t)n_planes;
	for (size_t i = 0; i < n_sigma; i++)
		if (!same_double(x[i], y[i]))
			fail_msg("sigma %zu: %.17g vs %.17g", i, x[i], y[i]);
	assert_int_equal(a->converged, b->converged);
	assert_true(same_double(a->rms_px, b->rms_px));
	assert_int_equal(a->samples, b->samples);
	assert_int_equal(a->points, b->points);
	assert_string_equal(a->start, b->start);
	assert_int_equal(a->starts_tried, b->starts_tried);
	assert_int_equal(a->iterations, b->iterations);
	assert_true(same_double(a->cost, b->cost));
	assert_true(same_double(a->seconds, b->seconds));
}

/* ------------------------------------------------------------ tests */

static void test_round_trip(void **state)
{
	(void)state;
	static const int plane_counts[] = { 0, 3, LC_MAX_PLANES };
	for (size_t k = 0; k < 3; k++) {
		int np = plane_counts[k];
		char *dir = make_tmpdir("result"), path[1024];
		snprintf(path, sizeof path, "%s/result.yaml", dir);
		lc_solution a, b;
		make_solution(&a, np);
		lc_diag diag = { "" };
		if (lc_result_write(path, &a, 1, &diag))
			fail_msg("%s", diag.msg);
		if (lc_result_read(path, &b, &diag))
			fail_msg("%s", diag.msg);
		assert_same_solution(&a, &b, np);
		rm_tree(dir);
	}
}

/* Plain libyaml (no lasercal reader) sees the contract's keys and shapes. */
static void test_contract_shape(void **state)
{
	(void)state;
	char *dir = make_tmpdir("result"), path[1024];
	snprintf(path, sizeof path, "%s/r.yaml", dir);
	lc_solution s;
	make_solution(&s, 2);
	lc_diag diag = { "" };
	assert_int_equal(lc_result_write(path, &s, 0, &diag), 0);

	lc_yaml_doc d;
	if (lc_yaml_load_file(&d, path, &diag))
		fail_msg("%s", diag.msg);
	yaml_node_t *root = lc_yaml_root(&d);
	const char *top[] = { "lasercal_result", "software", "created", "camera", "camera_in_base",
			      "laser_in_hand", "working_planes", "sigma", "fit", "closed_form" };
	for (size_t i = 0; i < sizeof top / sizeof top[0]; i++)
		if (!lc_yaml_map_get(&d, root, top[i]))
			fail_msg("no top-level key %s", top[i]);
	int v;
	assert_int_equal(lc_yaml_get_int(&d, lc_yaml_map_get(&d, root, "lasercal_result"), NULL, &v, &diag), 0);
	assert_int_equal(v, 1);
	const char *sw, *created;
	assert_int_equal(lc_yaml_get_string(&d, lc_yaml_map_get(&d, root, "software"), NULL, &sw, &diag), 0);
	assert_string_equal(sw, "lasercald " LC_VERSION);
	assert_int_equal(lc_yaml_get_string(&d, lc_yaml_map_get(&d, root, "created"), NULL, &created, &diag), 0);
	/* 2026-12-13T12:00:00Z */
	assert_int_equal(strlen(created), 20);
	assert_true(created[4] == '-' && created[10] == 'T' && created[19] == 'Z');

	yaml_node_t *cam = lc_yaml_map_get(&d, root, "camera");
	const char *ck[] = { "fu", "fv", "skew", "u0", "v0", "k1", "k2", "p1", "p2" };
	double x[9];
	for (size_t i = 0; i < 9; i++)
		assert_int_equal(lc_yaml_get_double(&d, lc_yaml_map_get(&d, cam, ck[i]), ck[i], 0, x, &diag), 0);
	assert_int_equal(lc_yaml_seq_len(lc_yaml_map_get(&d, cam, "image_size")), 2);
	yaml_node_t *cib = lc_yaml_map_get(&d, root, "camera_in_base");
	assert_int_equal(lc_yaml_get_doubles(&d, lc_yaml_map_get(&d, cib, "R"), "R", 0, x, 9, &diag), 0);
	assert_int_equal(lc_yaml_get_doubles(&d, lc_yaml_map_get(&d, cib, "t"), "t", 0, x, 3, &diag), 0);
	assert_int_equal(lc_yaml_get_doubles(&d, lc_yaml_map_get(&d, cib, "zyx_deg"), "zyx", 0, x, 3, &diag), 0);
	assert_true(fabs(x[0] + 90.5) < 1e-9 && fabs(x[1] + 10.25) < 1e-9 && fabs(x[2] + 170.125) < 1e-9);
	yaml_node_t *wp = lc_yaml_map_get(&d, root, "working_planes");
	assert_int_equal(lc_yaml_seq_len(wp), 2);
	assert_int_equal(lc_yaml_get_doubles(&d, lc_yaml_map_get(&d, lc_yaml_seq_at(&d, wp, 1), "a"), "a", 0, x, 3, &diag), 0);

	yaml_node_t *sg = lc_yaml_map_get(&d, root, "sigma");
	yaml_node_t *sk2 = lc_yaml_map_get(&d, lc_yaml_map_get(&d, sg, "camera"), "k2");
	assert_non_null(sk2);
	assert_string_equal((const char *)sk2->data.scalar.value, ".nan");
	assert_null(lc_yaml_map_get(&d, lc_yaml_map_get(&d, sg, "camera"), "image_size"));
	yaml_node_t *scib = lc_yaml_map_get(&d, sg, "camera_in_base");
	assert_int_equal(lc_yaml_seq_len(lc_yaml_map_get(&d, scib, "zyx_deg")), 3);
	assert_int_equal(lc_yaml_seq_len(lc_yaml_map_get(&d, scib, "t")), 3);
	assert_int_equal(lc_yaml_seq_len(lc_yaml_map_get(&d, sg, "working_planes")), 2);

	yaml_node_t *fit = lc_yaml_map_get(&d, root, "fit");
	int conv;
	assert_int_equal(lc_yaml_get_bool(&d, lc_yaml_map_get(&d, fit, "converged"), NULL, &conv, &diag), 0);
	assert_int_equal(conv, 1);
	assert_int_equal(lc_yaml_get_int(&d, lc_yaml_map_get(&d, fit, "samples"), NULL, &v, &diag), 0);
	assert_int_equal(v, 90);
	assert_int_equal(lc_yaml_get_int(&d, lc_yaml_map_get(&d, fit, "points"), NULL, &v, &diag), 0);
	assert_int_equal(v, 5400);

	yaml_node_t *cf = lc_yaml_map_get(&d, root, "closed_form");
	const char *cfk[] = { "camera", "camera_in_base", "laser_in_hand", "working_planes" };
	for (size_t i = 0; i < 4; i++)
		assert_non_null(lc_yaml_map_get(&d, cf, cfk[i]));
	lc_yaml_doc_free(&d);
	rm_tree(dir);
}

static void test_keep_prev(void **state)
{
	(void)state;
	char *dir = make_tmpdir("result"), path[1024], prev[1100], tmp[1100];
	snprintf(path, sizeof path, "%s/res.yaml", dir);
	snprintf(prev, sizeof prev, "%s.prev", path);
	snprintf(tmp, sizeof tmp, "%s.tmp", path);
	lc_solution s, r;
	lc_diag diag = { "" };
	make_solution(&s, 1);

	s.iterations = 1;
	assert_int_equal(lc_result_write(path, &s, 1, &diag), 0);
	assert_int_equal(access(prev, F_OK), -1); /* nothing to keep the first time */
	s.iterations = 2;
	assert_int_equal(lc_result_write(path, &s, 1, &diag), 0);
	s.iterations = 3;
	assert_int_equal(lc_result_write(path, &s, 1, &diag), 0);
	assert_int_equal(lc_result_read(path, &r, &diag), 0);
	assert_int_equal(r.iterations, 3);
	assert_int_equal(lc_result_read(prev, &r, &diag), 0);
	assert_int_equal(r.iterations, 2);
	assert_int_equal(access(tmp, F_OK), -1);

	/* without keep_prev, .prev is left alone */
	s.iterations = 4;
	assert_int_equal(lc_result_write(path, &s, 0, &diag), 0);
	assert_int_equal(lc_result_read(prev, &r, &diag), 0);
	assert_int_equal(r.iterations, 2);
	assert_int_equal(lc_result_read(path, &r, &diag), 0);
	assert_int_equal(r.iterations, 4);
	rm_tree(dir);
}

static void test_failed_write_keeps_old(void **state)
{
	(void)state;
	char *dir = make_tmpdir("result"), path[1024], prev[1100], tmp[1100];
	snprintf(path, sizeof path, "%s/res.yaml", dir);
	snprintf(prev, sizeof prev, "%s.prev", path);
	snprintf(tmp, sizeof tmp, "%s.tmp", path);
	lc_solution s;
	lc_diag diag = { "" };
	make_solution(&s, 1);
	s.iterations = 1;
	assert_int_equal(lc_result_write(path, &s, 1, &diag), 0);
	s.iterations = 2;
	assert_int_equal(lc_result_write(path, &s, 1, &diag), 0);
	char *old = slurp(path), *old_prev = slurp(prev);
	assert_non_null(old);
	assert_non_null(old_prev);

	/* 1. nonexistent directory */
	char bad[1200];
	snprintf(bad, sizeof bad, "%s/no/such/dir/res.yaml", dir);
	int rc = lc_result_write(bad, &s, 1, &diag);
	print_message("nonexistent dir: %s\n", diag.msg);
	assert_int_equal(rc, LC_EIO);
	assert_non_null(strstr(diag.msg, bad));
	assert_non_null(strstr(diag.msg, strerror(ENOENT)));

	/* 2. PATH.tmp cannot be created (a directory is in the way; works as root too) */
	assert_int_equal(mkdir(tmp, 0755), 0);
	s.iterations = 99;
	rc = lc_result_write(path, &s, 1, &diag);
	print_message("tmp blocked: %s\n", diag.msg);
	assert_int_equal(rc, LC_EIO);
	assert_non_null(strstr(diag.msg, path));
	assert_non_null(strstr(diag.msg, strerror(EISDIR)));
	char *now = slurp(path), *now_prev = slurp(prev);
	assert_string_equal(now, old);
	assert_string_equal(now_prev, old_prev);
	free(now);
	free(now_prev);
	assert_int_equal(rmdir(tmp), 0);

	/* 3. read-only directory (root ignores permissions: then this part is skipped) */
	if (geteuid() != 0) {
		assert_int_equal(chmod(dir, 0555), 0);
		rc = lc_result_write(path, &s, 1, &diag);
		print_message("read-only dir: %s\n", diag.msg);
		assert_int_equal(rc, LC_EIO);
		assert_non_null(strstr(diag.msg, strerror(EACCES)));
		assert_int_equal(chmod(dir, 0755), 0);
		now = slurp(path);
		now_prev = slurp(prev);
		assert_string_equal(now, old);
		assert_string_equal(now_prev, old_prev);
		free(now);
		free(now_prev);
	} else {
		print_message("running as root: read-only directory case skipped\n");
	}
	assert_int_equal(access(tmp, F_OK), -1);

	/* 4. PATH.prev cannot be replaced (a directory is in the way) */
	assert_int_equal(unlink(prev), 0);
	assert_int_equal(mkdir(prev, 0755), 0);
	rc = lc_result_write(path, &s, 1, &diag);
	print_message(".prev blocked: %s\n", diag.msg);
	assert_int_equal(rc, LC_EIO);
	assert_non_null(strstr(diag.msg, prev));
	now = slurp(path);
	assert_string_equal(now, old);
	free(now);
	assert_int_equal(access(tmp, F_OK), -1);
	assert_int_equal(rmdir(prev), 0);

	/* 5. the writer refuses nonsense before touching anything */
	s.refined.n_planes = LC_MAX_PLANES + 1;
	assert_int_equal(lc_result_write(path, &s, 1, &diag), LC_EINVAL);
	now = slurp(path);
	assert_string_equal(now, old);
	free(now);

	free(old);
	free(old_prev);
	rm_tree(dir);
}

/* Reader errors: each names the file, the line (marked #<) and the key. */
typedef struct bad_case {
	const char *desc;
	const char *edit_from; /* replace this text of a valid file ... */
	const char *edit_to;   /* ... with this (it carries the #< marker) */
	const char *want[3];
} bad_case;

static const bad_case bad_cases[] = {
	{ "not YAML", "camera:\n", "camera: a: b #<\n", { "not valid YAML" } },
	{ "lasercal_result is 2", "lasercal_result: 1\n", "lasercal_result: 2 #<\n", { "lasercal_result", "version 2" } },
	{ "lasercal_result missing", "lasercal_result: 1\n", "x_result: 1 #<\n", { "missing key 'lasercal_result'" } },
	{ "camera.fu is a string", "  fu: ", "  fu: \"abc\" #<\n  x_fu: ", { "key 'camera.fu'", "expected a number" } },
	{ "camera.fu is NaN", "  fu: ", "  fu: .nan #<\n  x_fu: ", { "key 'camera.fu'", "NaN" } },
	{ "camera.image_size has 3", "  image_size: [1280, 1024]\n", "  image_size: [1, 2, 3] #<\n", { "key 'camera.image_size'", "[width, height]" } },
	{ "camera_in_base.R has 8", "  R: [", "  R: [1, 2, 3, 4, 5, 6, 7, 8] #<\n  x_R: [", { "key 'camera_in_base.R'", "9 numbers, got 8" } },
	{ "camera_in_base.R not a rotation", "  R: [", "  R: [2, 0, 0, 0, 1, 0, 0, 0, 1] #<\n  x_R: [", { "key 'camera_in_base.R'", "not a rotation" } },
	{ "laser_in_hand missing", "laser_in_hand:\n  a:", "x_laser_in_hand:\n  a:", { "missing key 'laser_in_hand'" } },
	{ "working_planes not a list", "working_planes:\n  - a:", "working_planes: 3 #<\nx_wp:\n  - a:", { "key 'working_planes'", "expected a list" } },
	{ "a working plane lacks a", "working_planes:\n  - a:", "working_planes:\n  - b: 1 #<\n    a2:", { "missing key 'working_planes[0].a'" } },
	{ "sigma.camera.fu is a string", "    fu: ", "    fu: x #<\n    x_fu: ", { "key 'sigma.camera.fu'", "expected a number" } },
	{ "fit.converged not a bool", "  converged: true\n", "  converged: 1 #<\n", { "key 'fit.converged'", "true or false" } },
	{ "fit.samples negative", "  samples: 90\n", "  samples: -90 #<\n", { "key 'fit.samples'", "negative" } },
	{ "closed_form.camera.fu is a list", "    fu: 336", "    fu: [] #<\n    x_fu: 336", { "key 'closed_form.camera.fu'", "expected a number" } },
	{ "duplicate top-level key", "fit:\n", "fit: {}\nfit: #<\n", { "duplicate key 'fit'" } },
};

static void test_bad_case(void **state)
{
	const bad_case *c = *state;
	char *dir = make_tmpdir("result"), path[1024];
	snprintf(path, sizeof path, "%s/r.yaml", dir);
	lc_solution s;
	make_solution(&s, 1);
	lc_diag diag = { "" };
	assert_int_equal(lc_result_write(path, &s, 0, &diag), 0);
	char *text = slurp(path);
	char *at = strstr(text, c->edit_from);
	if (!at)
		fail_msg("[%s] fixture lacks \"%s\"", c->desc, c->edit_from);
	/* the last occurrence for sigma/closed_form cases would be ambiguous:
	 * edit_from strings are chosen to match the intended place first */
	size_t pre = (size_t)(at - text);
	const char *rest = at + strlen(c->edit_from);
	const size_t n_to = strlen(c->edit_to), n_rest = strlen(rest);
	/* memcpy, not sprintf: GCC's -fsanitize=undefined -O2 flags a sprintf
	 * into a malloc'd buffer as a possible null destination */
	char *edited = calloc(1, pre + n_to + n_rest + 1);
	assert_non_null(edited);
	memcpy(edited, text, pre);
	memcpy(edited + pre, c->edit_to, n_to);
	memcpy(edited + pre + n_to, rest, n_rest);
	write_text(path, edited);

	lc_solution r;
	int rc = lc_result_read(path, &r, &diag);
	print_message("[%s] -> %s\n", c->desc, diag.msg);
	assert_int_equal(rc, LC_EDATA);
	assert_int_equal(lc_exit_code(rc), 4);
	for (int i = 0; i < 3 && c->want[i]; i++)
		if (!strstr(diag.msg, c->want[i]))
			fail_msg("[%s] message lacks \"%s\": %s", c->desc, c->want[i], diag.msg);
	assert_non_null(strstr(diag.msg, path));
	int line = marker_line(edited);
	if (line) {
		char where[1100];
		snprintf(where, sizeof where, "%s:%d:", path, line);
		if (!strstr(diag.msg, where))
			fail_msg("[%s] message lacks \"%s\": %s", c->desc, where, diag.msg);
	}
	free(edited);
	free(text);
	rm_tree(dir);
}

static void test_read_missing_and_minimal(void **state)
{
	(void)state;
	char *dir = make_tmpdir("result"), path[1024];
	lc_solution r;
	lc_diag diag = { "" };
	snprintf(path, sizeof path, "%s/none.yaml", dir);
	assert_int_equal(lc_result_read(path, &r, &diag), LC_EDATA);
	assert_non_null(strstr(diag.msg, path));
	assert_non_null(strstr(diag.msg, strerror(ENOENT)));

	/* a hand-written truth file: only the cell, no sigma / fit / closed_form */
	snprintf(path, sizeof path, "%s/truth.yaml", dir);
	write_text(path, "lasercal_result: 1\n"
			 "camera: {image_size: [640, 480], fu: 1000, fv: 1000, skew: 0, u0: 320, v0: 240,\n"
			 "         k1: 0, k2: 0, p1: 0, p2: 0}\n"
			 "camera_in_base: {R: [1, 0, 0, 0, 1, 0, 0, 0, 1], t: [510, 151, 430]}\n"
			 "laser_in_hand: {a: [8.73, 17.48, 43.65]}\n"
			 "working_planes: [{a: [48.68, 31.47, -153.81]}]\n"
			 "future_key: ignored\n");
	if (lc_result_read(path, &r, &diag))
		fail_msg("%s", diag.msg);
	assert_int_equal(r.refined.camera.width, 640);
	assert_true(r.refined.camera.fu == 1000 && r.refined.camera_in_base.t[2] == 430);
	assert_int_equal(r.refined.n_planes, 1);
	assert_true(r.refined.plane_a[0][2] == -153.81);
	assert_true(isnan(r.sigma.fu) && isnan(r.rms_px));
	assert_int_equal(r.closed_form.n_planes, 0);
	rm_tree(dir);
}

static void test_summary(void **state)
{
	(void)state;
	lc_solution s;
	make_solution(&s, 2);
	char *buf = NULL;
	size_t len = 0;
	FILE *f = open_memstream(&buf, &len);
	lc_result_print_summary(f, &s, NULL);
	fclose(f);
	fputs(buf, stdout);
	const char *want[] = { "converged", "rms 0.2123 px", "90 samples", "5400 points", "constrained",
			       "closed form", "refined", "sigma", "fu [px]", "k2", "camera tx [mm]",
			       "camera theta", "laser ax [mm]", "plane 1 az [mm]" };
	for (size_t i = 0; i < sizeof want / sizeof want[0]; i++)
		if (!strstr(buf, want[i]))
			fail_msg("summary lacks \"%s\"", want[i]);
	assert_null(strstr(buf, "true"));
	free(buf);

	/* with the truth: 2 mm and 1 deg off */
	lc_cell truth = s.refined;
	truth.camera_in_base.t[0] += 2;
	double ax[3] = { 0, 0, 1 }, Rz[9];
	lc_rot_axis_angle_deg(ax, 1.0, Rz);
	lc_mat3_mul(s.refined.camera_in_base.R, Rz, truth.camera_in_base.R);
	f = open_memstream(&buf, &len);
	lc_result_print_summary(f, &s, &truth);
	fclose(f);
	fputs(buf, stdout);
	assert_non_null(strstr(buf, "true"));
	assert_non_null(strstr(buf, "error"));
	assert_non_null(strstr(buf, "camera position error 2 mm"));
	assert_non_null(strstr(buf, "rotation error 1 deg"));
	free(buf);
}

/* Random damage to a valid result: 0 or LC_EDATA naming the file, never a crash. */
static void test_mutations(void **state)
{
	(void)state;
	uint64_t x = lasercal_test_seed();
	char *dir = make_tmpdir("result"), path[1024];
	snprintf(path, sizeof path, "%s/r.yaml", dir);
	lc_solution s, r;
	make_solution(&s, 2);
	lc_diag diag = { "" };
	assert_int_equal(lc_result_write(path, &s, 0, &diag), 0);
	char *base = slurp(path);
	size_t n0 = strlen(base);
	char *text = malloc(2 * n0 + 64);
	static const char alphabet[] = "[]{}:,-#\"'!&*|>? \n0123456789.eE+-az~";
	int ok = 0;
	for (int it = 0; it < 2000; it++) {
		size_t n = n0;
		memcpy(text, base, n);
		for (int e = 0; e < 1 + it % 3; e++) {
			x ^= x << 13, x ^= x >> 7, x ^= x << 17; /* xorshift64 */
			size_t at = (size_t)(x % n);
			if (x % 3 == 0 && n > 20) {
				memmove(text + at, text + at + 1, n - at - 1);
				n--;
			} else {
				text[at] = alphabet[(x >> 20) % (sizeof alphabet - 1)];
			}
		}
		text[n] = 0;
		write_text(path, text);
		int rc = lc_result_read(path, &r, &diag);
		if (rc == 0)
			ok++;
		else if (rc != LC_EDATA || !strstr(diag.msg, path))
			fail_msg("iteration %d: rc %d: %s", it, rc, diag.msg);
	}
	print_message("mutations: %d read, %d refused\n", ok, 2000 - ok);
	free(text);
	free(base);
	rm_tree(dir);
}

int main(void)
{
	enum { N_BAD = sizeof bad_cases / sizeof bad_cases[0] };
	struct CMUnitTest tests[N_BAD + 8];
	size_t n = 0;
	tests[n++] = (struct CMUnitTest)cmocka_unit_test(test_round_trip);
	tests[n++] = (struct CMUnitTest)cmocka_unit_test(test_contract_shape);
	tests[n++] = (struct CMUnitTest)cmocka_unit_test(test_keep_prev);
	tests[n++] = (struct CMUnitTest)cmocka_unit_test(test_failed_write_keeps_old);
	tests[n++] = (struct CMUnitTest)cmocka_unit_test(test_read_missing_and_minimal);
	tests[n++] = (struct CMUnitTest)cmocka_unit_test(test_summary);
	tests[n++] = (struct CMUnitTest)cmocka_unit_test(test_mutations);
	for (size_t i = 0; i < N_BAD; i++)
		tests[n++] = (struct CMUnitTest){ bad_cases[i].desc, test_bad_case, NULL, NULL,
						  (void *)&bad_cases[i] };
	return _cmocka_run_group_tests("result", tests, n, NULL, NULL);
}
