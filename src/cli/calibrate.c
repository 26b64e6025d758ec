/* lasercald --calibrate [-c FILE] [-o RESULT] [--resume [DIR]]: one
 * calibration run on the configured cell (or the rest of an interrupted
 * one), and lasercald --plan: the plan, moving nothing. */
#include <getopt.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "lasercal/calibrate.h"
#include "lasercal/cli.h"
#include "lasercal/config.h"
#include "lasercal/fisher.h"
#include "lasercal/infile.h"
#include "lasercal/log.h"
#include "lasercal/plan.h"
#include "lasercal/result.h"
#include "lasercal/resume.h"
#include "lasercal/run.h"
#include "lasercal/stop.h"

/* SIGINT/SIGTERM: the run's stop watcher stops the robot at once. */
static lc_stop stop_request;

static void on_signal(int sig)
{
	(void)sig;
	lc_stop_request(&stop_request);
}

typedef struct cli_ctx {
	int tty;          /* progress redrawn in place on a terminal */
	int quiet;
	size_t last_logged;
} cli_ctx;

static void cli_progress(void *ctx, const lc_run_progress *p)
{
	cli_ctx *c = ctx;
	if (c->quiet)
		return;
	char eta[32] = "-";
	if (isfinite(p->eta_s))
		snprintf(eta, sizeof eta, "%.1f s", p->eta_s);
	if (c->tty) {
		/* planes counted from 1, as the plane-change prompt counts them */
		char plane[40] = "";
		if (p->plane >= 0)
			snprintf(plane, sizeof plane, "plane %d of %d  ", p->plane + 1, p->planes);
		fprintf(stderr, "\r\033[Kpose %zu of %zu  %s%-9s elapsed %.1f s  ETA %s", p->pose, p->poses, plane,
			p->phase, p->elapsed_s, eta);
		if (!strcmp(p->phase, "solving") || !strcmp(p->phase, "paused"))
			fputc('\n', stderr);
	}
	/* The log gets a line per tenth of the run. */
	size_t tenth = p->poses >= 10 ? p->poses / 10 : 1;
	if (!c->tty && (p->pose / tenth != c->last_logged / tenth || p->pose == p->poses) &&
	    strcmp(p->phase, "moving") == 0) {
		LC_LOG(LC_LOG_INFO, "pose %zu of %zu, elapsed %.1f s, ETA %s", p->pose, p->poses, p->elapsed_s, eta);
		c->last_logged = p->pose;
	}
}

static int cli_confirm_plane(void *ctx, int plane, int n_planes)
{
	(void)ctx;
	char line[64];
	fprintf(stderr, "\nPlane change: put the working plane in pose %d of %d, then press Enter "
		"(or type 'abort'): ", plane + 1, n_planes);
	fflush(stderr);
	if (!fgets(line, sizeof line, stdin) || lc_stop_requested(&stop_request) || !strncmp(line, "abort", 5)) {
		fprintf(stderr, "\n");
		return -1;
	}
	return 0;
}

static int load_config(const char *path, lc_config *cfg)
{
	lc_diag diag = { "" };
	int rc = lc_config_load_default(path, cfg, &diag);
	if (rc < 0) {
		LC_LOG(LC_LOG_ERR, "%s", diag.msg);
		return rc;
	}
	if (!strcmp(cfg->path, LC_CONFIG_BUILTIN_NAME))
		printf("lasercald: using the built-in simulated cell (no -c FILE and no %s)\n", LC_CONFIG_DEFAULT_PATH);
	else
		printf("lasercald: using configuration %s\n", cfg->path);
	fflush(stdout);
	return 0;
}

static void print_outcome(const lc_run_outcome *o)
{
	printf("\nrun: %zu of %zu poses recorded, %zu skipped, %.1f s; %s%s\n", o->poses_recorded + o->poses_resumed,
	       o->poses_planned, o->poses_skipped, o->seconds, o->dataset_dir[0] ? "dataset " : "no dataset written",
	       o->dataset_dir);
	if (o->poses_resumed)
		printf("resumed: %zu poses were recorded before the interruption, %zu recorded now\n",
		       o->poses_resumed, o->poses_recorded);
	if (o->critical_poses) {
		printf("robot: %.1f s moving and settling, %.1f s capturing; it waited for lasercald %.2f ms a pose "
		       "(the longest %.2f ms); %zu poses judged while it moved", o->motion_s, o->capture_s,
		       1e3 * o->critical_s / o->critical_poses, 1e3 * o->critical_max_s, o->poses_pipelined);
		if (o->poses_revisited)
			printf(", %zu visited again", o->poses_revisited);
		printf("\n");
	}
	if (!o->solved)
		return;
	/* a driver that knows the true cell (the simulated one) gave it as the
	 * reference: true values, errors and the positioning error against it */
	if (o->have_reference)
		lc_cli_print_against_truth(stdout, &o->sol, &o->reference);
	else
		lc_result_print_summary(stdout, &o->sol, NULL);
	if (o->have_report) {
		printf("report: %s, %s, %s, %s", o->report.opencv, o->report.camera_info, o->report.pose,
		       o->report.residuals_png);
		for (int i = 0; i < o->report.n_overlays; i++)
			printf(", %s", o->report.overlay[i]);
		printf(" (OpenCV/ROS files, %s: max %.3g px, RMS %.3g px over the image)\n", o->report.opencv_model,
		       o->report.opencv_max_err_px, o->report.opencv_rms_px);
	}
}

int lc_cmd_calibrate(int argc, char **argv)
{
	static const struct option longopts[] = {
		{ "config", required_argument, NULL, 'c' },
		{ "output", required_argument, NULL, 'o' },
		{ "dataset", required_argument, NULL, 'd' },
		{ "no-report", no_argument, NULL, 'N' },
		{ "resume", no_argument, NULL, 'R' },
		{ "quiet", no_argument, NULL, 'q' },
		{ "help", no_argument, NULL, 'h' },
		{ NULL, 0, NULL, 0 },
	};
	const char *cfg_path = NULL;
	lc_run_options opt;
	lc_run_options_default(&opt);
	cli_ctx ctx = { .tty = isatty(2) };
	int c, resume = 0;
	optind = 1;
	while ((c = getopt_long(argc, argv, "c:o:d:qh", longopts, NULL)) != -1) {
		switch (c) {
		case 'c': cfg_path = optarg; break;
		case 'o': opt.result_path = optarg; break;
		case 'd': opt.dataset_root = optarg; break;
		case 'N': opt.write_report = 0; break;
		case 'R': resume = 1; break;
		case 'q': ctx.quiet = 1; break;
		case 'h':
			puts("usage: lasercald --calibrate [-c FILE] [-o RESULT] [--dataset ROOT] [--no-report] [-q]\n"
			     "       [--resume [DIR]]   finish the interrupted run recorded in DIR (default: the\n"
			     "                          newest run under the dataset root), same config and plan");
			return LC_EXIT_OK;
		default: return LC_EXIT_USAGE;
		}
	}
	if (optind != argc && !(resume && optind + 1 == argc)) {
		fprintf(stderr, "lasercald --calibrate: unexpected argument '%s'\n", argv[optind]);
		return LC_EXIT_USAGE;
	}
	lc_config cfg;
	if (load_config(cfg_path, &cfg) < 0)
		return LC_EXIT_USAGE;
	/* a result path that cannot take the result is refused before the robot moves */
	lc_diag out_why = { "" };
	if (lc_outfile_check(opt.result_path ? opt.result_path : cfg.result_path,
			     opt.result_path ? "-o" : "output.result", &out_why) < 0) {
		LC_LOG(LC_LOG_ERR, "%s", out_why.msg);
		lc_config_free(&cfg);
		return LC_EXIT_USAGE;
	}
	char resume_dir[1100];
	if (resume) {
		lc_diag why = { "" };
		if (optind < argc)
			snprintf(resume_dir, sizeof resume_dir, "%s", argv[optind]);
		else if (lc_resume_latest(opt.dataset_root ? opt.dataset_root : cfg.dataset_dir, resume_dir,
					  sizeof resume_dir, &why) < 0) {
			LC_LOG(LC_LOG_ERR, "--resume: %s", why.msg);
			lc_config_free(&cfg);
			return LC_EXIT_USAGE;
		}
		opt.resume_dir = resume_dir;
		printf("lasercald: resuming the run recorded in %s\n", resume_dir);
		fflush(stdout);
	}

	lc_diag diag = { "" };
	if (lc_stop_init(&stop_request, &diag) < 0) {
		LC_LOG(LC_LOG_ERR, "%s", diag.msg);
		lc_config_free(&cfg);
		return LC_EXIT_FAILED;
	}
	/* no SA_RESTART: a signal also ends the plane-change prompt's read */
	struct sigaction sa = { .sa_handler = on_signal };
	sigemptyset(&sa.sa_mask);
	sigaction(SIGINT, &sa, NULL);
	sigaction(SIGTERM, &sa, NULL);

	lc_run_hooks hooks = { .ctx = &ctx, .confirm_plane = cli_confirm_plane, .progress = cli_progress,
			       .stop = &stop_request };
	lc_run_outcome *out = calloc(1, sizeof *out);
	if (!out) {
		lc_config_free(&cfg);
		return LC_EXIT_FAILED;
	}
	int rc = lc_run_calibration(&cfg, &opt, &hooks, out, &diag);
	if (ctx.tty && !ctx.quiet)
		fputc('\n', stderr);
	if (!ctx.quiet)
		print_outcome(out);
	if (rc == 0) {
		printf("result written to %s (the previous one, if any, kept as %s.prev)\n", out->result_path,
		       out->result_path);
	} else {
		LC_LOG(LC_LOG_ERR, "%s", diag.msg);
		int recorded_all = out->poses_planned &&
				   out->poses_recorded + out->poses_resumed + out->poses_skipped == out->poses_planned;
		if (out->dataset_dir[0] && recorded_all)
			LC_LOG(LC_LOG_ERR, "the dataset is kept in %s (lasercald --solve %s solves it again)",
			       out->dataset_dir, out->dataset_dir);
		else if (out->dataset_dir[0])
			LC_LOG(LC_LOG_ERR, "the dataset recorded so far is kept in %s: finish the run with lasercald "
			       "--calibrate --resume %s%s%s", out->dataset_dir, out->dataset_dir, cfg_path ? " -c " : "",
			       cfg_path ? cfg_path : "");
	}
	int code = lc_exit_code(rc);
	free(out);
	lc_config_free(&cfg);
	return code;
}

int lc_cmd_plan(int argc, char **argv)
{
	static const struct option longopts[] = {
		{ "optimise", no_argument, NULL, 'O' },
		{ "help", no_argument, NULL, 'h' },
		{ NULL, 0, NULL, 0 },
	};
	const char *cfg_path = NULL;
	int c, optimise = 0;
	optind = 1;
	while ((c = getopt_long(argc, argv, "c:h", longopts, NULL)) != -1) {
		switch (c) {
		case 'c': cfg_path = optarg; break;
		case 'O': optimise = 1; break;
		case 'h': puts("usage: lasercald --plan [-c FILE] [--optimise]"); return LC_EXIT_OK;
		default: return LC_EXIT_USAGE;
		}
	}
	if (optind != argc) {
		fprintf(stderr, "lasercald --plan: unexpected argument '%s'\n", argv[optind]);
		return LC_EXIT_USAGE;
	}
	lc_config cfg;
	if (load_config(cfg_path, &cfg) < 0)
		return LC_EXIT_USAGE;
	if (optimise && cfg.nominal.laser == LC_LASER_POINT) {
		LC_LOG(LC_LOG_ERR, "%s: --optimise: not with a point laser (cell.laser: point): the predicted "
		       "uncertainty it needs is the line laser's", cfg.path);
		lc_config_free(&cfg);
		return LC_EXIT_USAGE;
	}
	if (optimise)
		cfg.plan.optimise = 1;
	lc_plan plan;
	lc_prediction pred;
	lc_diag diag = { "" };
	int rc = 0;
	lc_plan_choice rows[LC_PLAN_CHOICES_MAX], pick;
	size_t n_rows = 0;
	const double target = cfg.plan.target_mm;
	if (cfg.plan.optimise || target > 0) { /* accuracy per minute, each plan built once */
		if ((rc = lc_plan_tradeoff(&cfg, rows, LC_PLAN_CHOICES_MAX, &n_rows, &diag)) == 0 && target > 0)
			rc = lc_plan_choose_target(&cfg, target, rows, n_rows, &pick, &diag);
		if (rc == LC_EDEGENERATE)
			rc = LC_EINVAL;
	}
	if (rc == 0 && target > 0) /* the chosen row's own shape, as lc_plan_build builds it */
		rc = lc_plan_build_choice(&cfg, &pick, &plan, &pred, &diag);
	else if (rc == 0)
		rc = lc_plan_build_predicted(&cfg, &plan, &pred, &diag);
	if (rc < 0) {
		LC_LOG(LC_LOG_ERR, "%s: plan refused: %s", cfg.path, diag.msg);
		lc_config_free(&cfg);
		return lc_exit_code(rc);
	}
	lc_plan_print(stdout, &plan);
	lc_noise_model nm;
	const int hand_configured = lc_noise_model_from_config(&cfg, &nm);
	printf("# noise assumed: %.3g px per stripe point, hand %.3g mm, %.3g deg per axis (%s)%s\n", nm.pixel_sigma,
	       nm.hand_sigma_mm, nm.hand_sigma_deg,
	       hand_configured ? "the config's solver.hand_sigma_mm/deg"
			       : "typical figures: the config states no robot accuracy, the solve will estimate it",
	       cfg.plan.optimise ? "; shape optimised" : "");
	if (pred.n_params)
		lc_prediction_print(stdout, &pred);
	else /* a point laser's plan (lc_plan_build_predicted) */
		printf("# predicted uncertainty: none for a point laser (the Cramer-Rao model is the line laser's); "
		       "every spot is predicted in view\n");
	lc_motion_model mm;
	lc_robot_time rt;
	lc_motion_model_of_config(&cfg, &plan, &mm);
	lc_plan_robot_time(&plan, &mm, &rt);
	printf("# predicted robot time: %.0f s (%.1f s travel, %.1f s settling) at %.0f mm/s, %.0f deg/s, %.2f s "
	       "settling a pose (plan.angular_speed_deg_s, plan.settle_s); from the first pose", rt.total_s,
	       rt.travel_s, rt.settle_s, mm.speed_mm_s, mm.angular_deg_s, mm.settle_s);
	if (cfg.plane_change == LC_PLANE_CHANGE_OPERATOR && rt.plane_changes)
		printf(", the operator's time at %d plane change(s) not counted", rt.plane_changes);
	putchar('\n');
	if (cfg.plan.order_travel) {
		lc_plan design = { 0 };
		lc_robot_time rd;
		if (lc_plan_copy(&plan, &design, NULL) == 0) {
			lc_plan_order_design(&design);
			lc_plan_robot_time(&design, &mm, &rd);
			printf("# poses in the order of least travel (plan.order: travel): %.0f s against %.0f s in the "
			       "design order, %.0f %% shorter\n",
			       rt.total_s, rd.total_s, rd.total_s > 0 ? 100 * (1 - rt.total_s / rd.total_s) : 0.0);
		}
		lc_plan_free(&design);
	}
	if (n_rows)
		lc_plan_tradeoff_print(stdout, rows, n_rows);
	if (target > 0)
		printf("# plan.target_mm %g: %d groups x %d steps, %zu poses, step %.1f mm, predicting %.4f mm in %.0f s\n",
		       target, pick.groups, pick.steps, pick.poses, pick.shape.step_mm, pick.positioning_mm, pick.robot_s);
	printf("# every pose is inside the safety envelope; nothing was moved\n");
	lc_plan_free(&plan);
	lc_config_free(&cfg);
	return LC_EXIT_OK;
}
