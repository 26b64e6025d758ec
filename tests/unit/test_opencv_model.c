/* The opencv camera model (issue 18 part 1): OpenCV's plumb_bob as a model
 * lasercal estimates (src/cell/camera_opencv.c, src/solver/opencv_model.*),
 * its result extension camera.model, and the OpenCV file checked with OpenCV
 * itself (cv::FileStorage, cv::projectPoints, cv::undistortPoints through
 * src/report/opencv_read.cpp): exact for the opencv model, and for the
 * paper's model a stated fidelity that is the one OpenCV gets. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "lasercal/model.h"
#include "lasercal/report.h"
#include "lasercal/result.h"
#include "lasercal/solver.h"
#include "lasercal/synth.h"
#include "report/report_internal.h"
#include "test_util.h"

static double now_s(void)
{
	struct timespec t;
	clock_gettime(CLOCK_MONOTONIC, &t);
	return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* paper-real's geometry and K with a strong OpenCV lens (barrel, corners at
 * r_u ~ 0.8): the camera of the exactness checks. */
static void opencv_cell(lc_cell *c)
{
	assert_int_equal(lc_synth_cell("paper-real", c), 0);
	lc_camera *k = &c->camera;
	k->model = LC_CAMERA_OPENCV;
	k->skew = 0;
	k->k1 = -0.28;
	k->k2 = 0.09;
	k->p1 = 0.0012;
	k->p2 = -0.0007;
	k->k3 = -0.012;
}

static char *slurp(const char *path)
{
	FILE *f = fopen(path, "rb");
	assert_non_null(f);
	static char buf[1 << 16];
	size_t n = fread(buf, 1, sizeof buf - 1, f);
	fclose(f);
	buf[n] = 0;
	return buf;
}

/* Over every stride-th pixel (borders included): the distance between
 * cv::projectPoints of lasercal's undistorted point and the pixel (*fwd), and
 * between cv::undistortPoints (iterations; 0 = OpenCV's default) and
 * lasercal's undistorted point, in pixels (*inv). RMS of fwd in *rms. */
static void cv_errors(const lc_camera *cam, const lc_report_opencv_file *o, int stride, int iterations,
		      double *fwd, double *rms, double *inv)
{
	size_t cap = (size_t)(cam->width / stride + 2) * (size_t)(cam->height / stride + 2), n = 0;
	double *xyz = malloc(3 * cap * sizeof *xyz), *pix = malloc(2 * cap * sizeof *pix);
	double *uv = malloc(2 * cap * sizeof *uv), *xu = malloc(2 * cap * sizeof *xu);
	double *ref = malloc(2 * cap * sizeof *ref);
	for (int v = 0;; v = v + stride < cam->height - 1 ? v + stride : cam->height - 1) {
		for (int u = 0;; u = u + stride < cam->width - 1 ? u + stride : cam->width - 1) {
			double x[2];
			lc_camera_undistort(cam, u, v, x);
			xyz[3 * n] = x[0], xyz[3 * n + 1] = x[1], xyz[3 * n + 2] = 1;
			ref[2 * n] = x[0], ref[2 * n + 1] = x[1];
			pix[2 * n] = u, pix[2 * n + 1] = v;
			n++;
			if (u == cam->width - 1)
				break;
		}
		if (v == cam->height - 1)
			break;
	}
	lc_diag d;
	assert_int_equal(lc_report_cv_project(xyz, n, NULL, NULL, o->K, o->D, o->n_D, uv, &d), 0);
	assert_int_equal(lc_report_cv_undistort(pix, n, o->K, o->D, o->n_D, iterations, xu, &d), 0);
	double s2 = 0;
	*fwd = *inv = 0;
	for (size_t i = 0; i < n; i++) {
		double e = hypot(uv[2 * i] - pix[2 * i], uv[2 * i + 1] - pix[2 * i + 1]);
		*fwd = fmax(*fwd, e);
		s2 += e * e;
		*inv = fmax(*inv, hypot(cam->fu * (xu[2 * i] - ref[2 * i]), cam->fv * (xu[2 * i + 1] - ref[2 * i + 1])));
	}
	*rms = sqrt(s2 / (double)n);
	free(xyz), free(pix), free(uv), free(xu), free(ref);
}

/* ------------------------------------------------------------ the model */

static void test_model_round_trip(void **state)
{
	(void)state;
	lc_cell c;
	opencv_cell(&c);
	const lc_camera *k = &c.camera;
	assert_string_equal(lc_camera_model_name(LC_CAMERA_OPENCV), "opencv");
	assert_int_equal(lc_camera_model_from_name("paper"), LC_CAMERA_PAPER);
	assert_int_equal(lc_camera_model_from_name("brown"), -1);
	double worst = 0;
	for (int v = 0; v < k->height; v += 8)
		for (int u = 0; u < k->width; u += 8) {
			double xu[2], uv[2];
			lc_camera_undistort(k, u, v, xu);
			assert_int_equal(lc_camera_distort(k, xu, uv), 0);
			worst = fmax(worst, hypot(uv[0] - u, uv[1] - v));
		}
	printf("opencv model: distort(undistort(pixel)) within %.2g px over the image\n", worst);
	assert_true(worst < 1e-9);
	/* distort is OpenCV's own projection */
	double xyz[3 * 9], uv[2 * 9], K[9] = { k->fu, 0, k->u0, 0, k->fv, k->v0, 0, 0, 1 };
	double D[5] = { k->k1, k->k2, k->p1, k->p2, k->k3 };
	for (int i = 0; i < 9; i++)
		xyz[3 * i] = -0.6 + 0.15 * i, xyz[3 * i + 1] = 0.45 - 0.1 * i, xyz[3 * i + 2] = 1;
	lc_diag d;
	assert_int_equal(lc_report_cv_project(xyz, 9, NULL, NULL, K, D, 5, uv, &d), 0);
	for (int i = 0; i < 9; i++) {
		double ref[2];
		assert_int_equal(lc_camera_distort(k, xyz + 3 * i, ref), 0);
		assert_true(hypot(ref[0] - uv[2 * i], ref[1] - uv[2 * i + 1]) < 1e-9);
	}
	/* beyond the radial fold there is no pixel */
	double far[2] = { 3, 0 }, p[2];
	assert_int_equal(lc_camera_distort(k, far, p), -1);
}

/* ------------------------------------------------------------ estimation */

static void make_data(const lc_cell *truth, double image_px, int points, lc_synth_set *set)
{
	lc_diag d;
	if (lc_synth_plan(truth, NULL, set, &d) < 0)
		fail_msg("plan: %s", d.msg);
	lc_synth_noise noise = { .image_px = image_px };
	if (lc_synth_observe(truth, set, points, &noise, 1818, &d) < 0)
		fail_msg("observe: %s", d.msg);
}

static int solve(const lc_synth_set *set, const lc_camera *cam, int model, lc_solution *sol)
{
	lc_solver_options o;
	lc_solver_options_default(&o);
	o.image_width = cam->width;
	o.image_height = cam->height;
	o.camera_model = model;
	lc_solver *s = lc_solver_create(&o);
	assert_non_null(s);
	for (size_t i = 0; i < set->n; i++)
		assert_int_equal(lc_solver_add_sample(s, &set->samples[i]), 0);
	int rc = lc_solver_solve(s, sol);
	if (rc < 0)
		printf("solve: %s\n", lc_solver_error(s));
	lc_solver_free(s);
	return rc;
}

/* Data from an opencv-model camera: the opencv model recovers it (noise
 * free: to the solver's precision); the paper's model cannot express it. */
static void test_estimate_opencv_camera(void **state)
{
	(void)state;
	lc_cell truth;
	assert_int_equal(lc_synth_cell("paper-sim", &truth), 0);
	lc_camera *k = &truth.camera;
	k->model = LC_CAMERA_OPENCV;
	k->k1 = -0.35, k->k2 = 0.4, k->p1 = 0.002, k->p2 = -0.0015, k->k3 = -0.8;
	lc_synth_set set = { 0 };
	make_data(&truth, 0, 30, &set);
	lc_solution sol;
	double t0 = now_s();
	assert_int_equal(solve(&set, k, LC_CAMERA_OPENCV, &sol), 0);
	const lc_camera *e = &sol.refined.camera;
	printf("opencv model on opencv data (%zu samples): rms %.2g px, fu %.6f (true %.2f), k1 %.6f k3 %.6f, "
	       "%.2f s\n", set.n, sol.rms_px, e->fu, k->fu, e->k1, e->k3, now_s() - t0);
	assert_true(sol.converged);
	assert_int_equal(e->model, LC_CAMERA_OPENCV);
	assert_true(e->skew == 0 && sol.sigma.skew == 0);
	assert_true(sol.rms_px < 1e-6);
	assert_true(fabs(e->fu - k->fu) < 1e-3 && fabs(e->fv - k->fv) < 1e-3);
	assert_true(fabs(e->u0 - k->u0) < 1e-3 && fabs(e->v0 - k->v0) < 1e-3);
	assert_true(fabs(e->k1 - k->k1) < 1e-5 && fabs(e->k2 - k->k2) < 1e-4 && fabs(e->k3 - k->k3) < 1e-3);
	assert_true(fabs(e->p1 - k->p1) < 1e-6 && fabs(e->p2 - k->p2) < 1e-6);
	/* every pixel where the truth puts it */
	double worst = 0;
	for (int v = 0; v < k->height; v += 16)
		for (int u = 0; u < k->width; u += 16) {
			double a[2], b[2];
			lc_camera_undistort(k, u, v, a);
			lc_camera_undistort(e, u, v, b);
			worst = fmax(worst, k->fu * hypot(a[0] - b[0], a[1] - b[1]));
		}
	assert_true(worst < 1e-3);

	lc_solution paper;
	t0 = now_s();
	assert_int_equal(solve(&set, k, LC_CAMERA_PAPER, &paper), 0);
	printf("paper model on the same data: rms %.3g px, %.2f s\n", paper.rms_px, now_s() - t0);
	assert_int_equal(paper.refined.camera.model, LC_CAMERA_PAPER);
	assert_true(paper.rms_px > 100 * sol.rms_px);
	lc_synth_free(&set);
}

/* ------------------------------------------------------------ the files */

static void write_report(const lc_cell *cell, char *dir_out, lc_report_files *files)
{
	char *dir = make_tmpdir("opencv-model");
	snprintf(dir_out, 1024, "%s", dir);
	char res[1100];
	snprintf(res, sizeof res, "%s/cal.yaml", dir);
	lc_solution sol;
	memset(&sol, 0, sizeof sol);
	sol.refined = *cell;
	sol.closed_form = *cell;
	sol.converged = 1;
	lc_diag d;
	if (lc_report_write(res, &sol, NULL, files, &d) < 0)
		fail_msg("%s", d.msg);
	free(dir);
}

/* The opencv model's files are its camera: 1e-6 px everywhere. */
static void test_export_exact(void **state)
{
	(void)state;
	lc_cell c;
	opencv_cell(&c);
	char dir[1024];
	lc_report_files files;
	write_report(&c, dir, &files);
	lc_report_opencv_file o;
	lc_diag d;
	if (lc_report_opencv_read(files.opencv, &o, &d) < 0)
		fail_msg("%s", d.msg);
	assert_string_equal(o.distortion_model, "plumb_bob");
	assert_string_equal(o.camera_model, "opencv");
	const double D[5] = { c.camera.k1, c.camera.k2, c.camera.p1, c.camera.p2, c.camera.k3 };
	assert_int_equal(o.n_D, 5);
	assert_memory_equal(o.D, D, sizeof D);
	double fwd, rms, inv, inv_default, unused;
	double t0 = now_s();
	cv_errors(&c.camera, &o, 2, 50, &fwd, &rms, &inv);
	cv_errors(&c.camera, &o, 8, 0, &unused, &unused, &inv_default);
	printf("opencv model, every 2nd pixel of 1280x1024 through OpenCV (the report: every pixel): projectPoints max %.2g px RMS %.2g px, "
	       "undistortPoints (50 iterations) max %.2g px, with OpenCV's default 5 iterations %.2g px; "
	       "stated max %.2g px (%.2f s)\n", fwd, rms, inv, inv_default, o.max_px, now_s() - t0);
	assert_true(fwd < 1e-6 && inv < 1e-6);
	assert_true(o.max_px < 1e-6 && fwd <= o.max_px + 1e-12);
	assert_true(files.opencv_max_err_px == o.max_px);
	const char *text = slurp(files.opencv);
	assert_null(strstr(text, "WARNING"));
	assert_non_null(strstr(text, "exact"));
	text = slurp(files.camera_info);
	assert_non_null(strstr(text, "distortion_model: plumb_bob"));
	assert_null(strstr(text, "WARNING"));
	rm_tree(strdup(dir));
}

/* The paper's model on the paper-real lens: the stated fidelity is what
 * OpenCV gets from the file (skew included), and the warning says so. */
static void test_paper_real_fidelity(void **state)
{
	(void)state;
	lc_cell c;
	assert_int_equal(lc_synth_cell("paper-real", &c), 0);
	char dir[1024];
	lc_report_files files;
	double t0 = now_s();
	write_report(&c, dir, &files);
	double t_write = now_s() - t0;
	lc_report_opencv_file o;
	lc_diag d;
	if (lc_report_opencv_read(files.opencv, &o, &d) < 0)
		fail_msg("%s", d.msg);
	assert_string_equal(o.camera_model, "paper");
	assert_true(o.K[1] == 0);  /* what OpenCV computes with */
	double fwd, rms, inv;
	cv_errors(&c.camera, &o, 2, 50, &fwd, &rms, &inv);
	lc_plumb_bob pb, rational;
	assert_int_equal(lc_report_fit_opencv(&c.camera, 5, 4, &pb, &d), 0);
	assert_int_equal(lc_report_fit_opencv(&c.camera, 8, 4, &rational, &d), 0);
	printf("paper-real, paper model: plumb_bob max %.3f px RMS %.3f px (quarter radius %.3f px); "
	       "rational_polynomial max %.3f px RMS %.3f px (quarter radius %.3f px); exported %s; "
	       "cv::projectPoints on every 2nd pixel: max %.3f px RMS %.3f px; skew alone %.2f px; "
	       "report %.2f s\n",
	       pb.max_px, pb.rms_px, pb.max_px_by_radius[0], rational.max_px, rational.rms_px,
	       rational.max_px_by_radius[0], o.distortion_model, fwd, rms, pb.skew_px, t_write);
	/* the stated figures are OpenCV's own, over every pixel */
	assert_true(fwd <= o.max_px + 1e-9 && fwd >= 0.98 * o.max_px);
	assert_true(fabs(rms - o.rms_px) <= 0.02 * o.rms_px);
	assert_true(o.max_px == fmin(pb.max_px, rational.max_px));
	assert_true(o.max_px > LC_REPORT_FIDELITY_PX);
	char want[160];
	snprintf(want, sizeof want, "max %.3g px", o.max_px);
	const char *text = slurp(files.opencv);
	assert_non_null(strstr(text, want));
	assert_non_null(strstr(text, "WARNING"));
	assert_non_null(strstr(text, "solver.camera_model: opencv"));
	text = slurp(files.camera_info);
	assert_non_null(strstr(text, "WARNING"));
	assert_non_null(strstr(text, o.distortion_model));
	rm_tree(strdup(dir));
}

/* ------------------------------------------------------------ result */

static void test_result_extension(void **state)
{
	(void)state;
	lc_cell c;
	opencv_cell(&c);
	char *dir = make_tmpdir("opencv-result");
	char path[1100];
	snprintf(path, sizeof path, "%s/r.yaml", dir);
	lc_solution sol, back;
	memset(&sol, 0, sizeof sol);
	sol.refined = c;
	assert_int_equal(lc_synth_cell("paper-real", &sol.closed_form), 0);
	double *sg = (double *)&sol.sigma;
	for (size_t i = 0; i < sizeof sol.sigma / sizeof(double); i++)
		sg[i] = 0.5;
	sol.sigma.skew = 0;
	sol.converged = 1;
	lc_diag d;
	assert_int_equal(lc_result_write(path, &sol, 0, &d), 0);
	if (lc_result_read(path, &back, &d) < 0)
		fail_msg("%s", d.msg);
	assert_int_equal(back.refined.camera.model, LC_CAMERA_OPENCV);
	assert_true(back.refined.camera.k3 == c.camera.k3);
	assert_true(back.sigma.k3 == 0.5);
	assert_int_equal(back.closed_form.camera.model, LC_CAMERA_PAPER);
	/* a result from before the extension (no model key) is the paper's */
	sol.refined.camera.model = LC_CAMERA_PAPER;
	sol.refined.camera.k3 = 0;
	assert_int_equal(lc_result_write(path, &sol, 0, &d), 0);
	char cmd[1300];
	snprintf(cmd, sizeof cmd, "sed -i '/^ *model: /d' '%s'", path);
	assert_int_equal(system(cmd), 0);
	assert_null(strstr(slurp(path), "model:"));
	if (lc_result_read(path, &back, &d) < 0)
		fail_msg("%s", d.msg);
	assert_int_equal(back.refined.camera.model, LC_CAMERA_PAPER);
	assert_true(isnan(back.sigma.k3));
	/* an unknown model is refused, naming the key */
	snprintf(cmd, sizeof cmd, "sed -i 's/^  p2: \\(.*\\)/  p2: \\1\\n  model: brown/' '%s'", path);
	assert_int_equal(system(cmd), 0);
	assert_true(lc_result_read(path, &back, &d) < 0);
	assert_non_null(strstr(d.msg, "camera.model"));
	rm_tree(dir);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_model_round_trip),
		cmocka_unit_test(test_estimate_opencv_camera),
		cmocka_unit_test(test_export_exact),
		cmocka_unit_test(test_paper_real_fidelity),
		cmocka_unit_test(test_result_extension),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
