/* lasercald --solve DIR [-o RESULT]: calibrate from a recorded dataset. */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lasercal/calibrate.h"
#include "lasercal/cli.h"
#include "lasercal/dataset.h"
#include "lasercal/infile.h"
#include "lasercal/log.h"
#include "lasercal/report.h"
#include "lasercal/result.h"
#include "lasercal/solver.h"

#define DEFAULT_RESULT "lasercal-result.yaml"

static void solve_usage(FILE *f)
{
	fputs("usage: lasercald --solve DIR [-o RESULT] [--redetect] [--paper-start] [--no-report] [--threads N]\n"
	      "                 [--hand-sigma MM,DEG] [--pixel-sigma PX] [--robust] [--keep-all]\n"
	      "                 [--camera-model paper|opencv] [--truth FILE] [-q] [-v]\n"
	      "  DIR            dataset directory (DIR/dataset.yaml, lasercal_dataset: 1)\n"
	      "  -o RESULT      result file (default " DEFAULT_RESULT "; the previous one is kept as RESULT.prev;\n"
	      "                 a calibration that fails its tests goes to RESULT's name with .unconverged\n"
	      "                 before .yaml, RESULT stays)\n"
	      "  --redetect     detect the stripes in the images even where points are recorded\n"
	      "                 (every sample needs its image)\n"
	      "  --no-report    do not write the report files next to the result\n"
	      "  --paper-start  only the paper's closed form as the start (no robust starts)\n"
	      "  --threads N    solver threads (default 1)\n"
	      "  --hand-sigma MM,DEG  the robot's hand-pose accuracy (1 sigma per axis) for the errors-in-variables\n"
	      "                 refinement (a correction of every hand pose); default: estimated from the data;\n"
	      "                 0,0 = the hand poses are exact (the paper's eq. 26)\n"
	      "  --pixel-sigma PX  stripe-point noise for the tests and the weighting\n"
	      "                 (default: from the detector or the data)\n"
	      "  --robust       Cauchy loss on the stripe points (outliers), scale from the point noise\n"
	      "  --keep-all     use every sample: no test against the noise model, nothing left out\n"
	      "  --camera-model paper|opencv  the lens model estimated (default paper, eq. 1); opencv =\n"
	      "                 OpenCV's plumb_bob (k1 k2 p1 p2 k3, skew 0): the OpenCV and ROS files are exact\n"
	      "  --truth FILE   the true cell (a synthetic dataset's truth.yaml, result format): print\n"
	      "                 the true values, the errors and the positioning error per plane\n"
	      "  -q             no summary\n"
	      "  -v             the solver's progress (each start, round, test, refinement) on stderr\n",
	      f);
}

/* "MM,DEG": two finite numbers, 0 <= MM <= 100, 0 <= DEG <= 10. */
static int parse_hand_sigma(const char *arg, double *mm, double *deg)
{
	char *end;
	*mm = strtod(arg, &end);
	if (end == arg || *end != ',')
		return -1;
	const char *p = end + 1;
	*deg = strtod(p, &end);
	if (end == p || *end)
		return -1;
	return *mm >= 0 && *mm <= 100 && *deg >= 0 && *deg <= 10 ? 0 : -1;
}

/* With --truth: the true values, the errors and the positioning error, as
 * --calibrate prints them on the simulated cell. */
static void print_summary(const lc_solution *sol, const lc_solution *truth)
{
	if (truth)
		lc_cli_print_against_truth(stdout, sol, &truth->refined);
	else
		lc_result_print_summary(stdout, sol, NULL);
}

int lc_cmd_solve(int argc, char **argv)
{
	static const struct option longopts[] = {
		{ "output", required_argument, NULL, 'o' },
		{ "paper-start", no_argument, NULL, 'P' },
		{ "threads", required_argument, NULL, 'j' },
		{ "redetect", no_argument, NULL, 'R' },
		{ "no-report", no_argument, NULL, 'N' },
		{ "hand-sigma", required_argument, NULL, 'H' },
		{ "pixel-sigma", required_argument, NULL, 'X' },
		{ "robust", no_argument, NULL, 'B' },
		{ "keep-all", no_argument, NULL, 'K' },
		{ "camera-model", required_argument, NULL, 'M' },
		{ "truth", required_argument, NULL, 'T' },
		{ "quiet", no_argument, NULL, 'q' },
		{ "verbose", no_argument, NULL, 'v' },
		{ "help", no_argument, NULL, 'h' },
		{ NULL, 0, NULL, 0 },
	};
	const char *out_path = DEFAULT_RESULT, *truth_path = NULL;
	int paper_start = 0, threads = 1, quiet = 0, redetect = 0, no_report = 0, robust = 0, keep_all = 0,
	    hand_given = 0, c;
	int camera_model = LC_CAMERA_PAPER;
	double hand_mm = 0, hand_deg = 0, pixel_sigma = 0;
	char *end;
	optind = 1;
	while ((c = getopt_long(argc, argv, "o:qhj:v", longopts, NULL)) != -1) {
		switch (c) {
		case 'o': out_path = optarg; break;
		case 'P': paper_start = 1; break;
		case 'R': redetect = 1; break;
		case 'N': no_report = 1; break;
		case 'j': threads = atoi(optarg); break;
		case 'q': quiet = 1; break;
		case 'v': lc_log_level = LC_LOG_DEBUG; break;
		case 'B': robust = 1; break;
		case 'K': keep_all = 1; break;
		case 'M':
			camera_model = lc_camera_model_from_name(optarg);
			if (camera_model < 0) {
				LC_LOG(LC_LOG_ERR, "--camera-model '%s': expected paper or opencv", optarg);
				return LC_EXIT_USAGE;
			}
			break;
		case 'T': truth_path = optarg; break;
		case 'H':
			if (parse_hand_sigma(optarg, &hand_mm, &hand_deg) < 0) {
				LC_LOG(LC_LOG_ERR, "--hand-sigma '%s': expected MM,DEG, two numbers with "
				       "0 <= MM <= 100 and 0 <= DEG <= 10 (e.g. 0.05,0.01)", optarg);
				return LC_EXIT_USAGE;
			}
			hand_given = 1;
			break;
		case 'X':
			pixel_sigma = strtod(optarg, &end);
			if (end == optarg || *end || !(pixel_sigma > 0 && pixel_sigma <= 100)) {
				LC_LOG(LC_LOG_ERR, "--pixel-sigma '%s': expected a number of pixels, 0 < PX <= 100",
				       optarg);
				return LC_EXIT_USAGE;
			}
			break;
		case 'h': solve_usage(stdout); return LC_EXIT_OK;
		default: solve_usage(stderr); return LC_EXIT_USAGE;
		}
	}
	if (optind != argc - 1 || threads < 1) {
		solve_usage(stderr);
		return LC_EXIT_USAGE;
	}
	/* The point noise is used by the tests of the samples, the hand-noise
	 * estimate and the weighted estimators; only the paper's estimator on
	 * every sample untested (--keep-all --hand-sigma 0,0) would ignore it. */
	if (pixel_sigma > 0 && keep_all && hand_given && !(hand_mm > 0 || hand_deg > 0) && !robust) {
		LC_LOG(LC_LOG_ERR, "--pixel-sigma %g: with --keep-all and --hand-sigma 0,0 nothing uses it (the "
		       "tests, the hand-noise estimate and the weighted estimators do: drop --keep-all, give "
		       "--hand-sigma MM,DEG or --robust), or drop --pixel-sigma", pixel_sigma);
		return LC_EXIT_USAGE;
	}
	const char *dir = argv[optind];

	lc_dataset ds;
	lc_diag diag = { "" };
	/* a result path that cannot take the result is refused before the solve */
	int rc = lc_outfile_check(out_path, "-o", &diag);
	if (rc < 0) {
		LC_LOG(LC_LOG_ERR, "%s", diag.msg);
		return LC_EXIT_USAGE;
	}
	/* the truth is read before the solve: a wrong path costs no solve */
	lc_solution *truth = NULL;
	if (truth_path) {
		if (!(truth = calloc(1, sizeof *truth)))
			return LC_EXIT_FAILED;
		if ((rc = lc_result_read(truth_path, truth, &diag)) < 0) {
			LC_LOG(LC_LOG_ERR, "--truth %s: %s (give the truth.yaml that lasercal-synth wrote with the "
			       "dataset)", truth_path, diag.msg);
			free(truth);
			return LC_EXIT_USAGE;
		}
	}
	rc = lc_dataset_load(dir, &ds, &diag);
	if (rc < 0) {
		LC_LOG(LC_LOG_ERR, "%s", diag.msg);
		free(truth);
		return LC_EXIT_DATA;
	}

	if (redetect) {
		/* every sample needs its image: otherwise its recorded points would
		 * be used unnoticed */
		size_t without = 0, first = 0;
		for (size_t i = 0; i < ds.n_samples; i++)
			if (!ds.samples[i].image && !without++)
				first = i;
		if (without) {
			LC_LOG(LC_LOG_ERR, "%s/dataset.yaml: --redetect: sample %zu has no image to detect in "
			       "(%zu of %zu samples have none); drop --redetect to solve from the recorded "
			       "points", dir, first, without, ds.n_samples);
			lc_dataset_free(&ds);
			free(truth);
			return LC_EXIT_USAGE;
		}
	}
	lc_solver_options opt;
	lc_solver_options_default(&opt);
	opt.full_closed_form_only = paper_start;
	opt.threads = threads;
	opt.hand_sigma_mm = hand_mm;
	opt.hand_sigma_deg = hand_deg;
	opt.pixel_sigma = pixel_sigma;
	opt.robust_loss = robust;
	opt.estimate_hand_sigma = !hand_given; /* --hand-sigma 0,0: exact hand poses */
	opt.reject_outliers = !keep_all;
	opt.camera_model = camera_model;
	lc_solution sol;
	int exit_code = LC_EXIT_OK;
	rc = lc_solve_dataset(&ds, &opt, redetect, &sol, &diag);
	/* exit codes as everywhere (lc_exit_code): 4 for the data (also when they
	 * cannot determine the cell) and the result file's I/O, 1 for no convergence */
	switch (rc) {
	case 0:
		break;
	case LC_EDATA:
		LC_LOG(LC_LOG_ERR, "%s", diag.msg);
		exit_code = lc_exit_code(rc);
		goto out;
	case LC_EDEGENERATE:
		LC_LOG(LC_LOG_ERR, "%s: the data cannot determine the calibration: %s", dir, diag.msg);
		exit_code = lc_exit_code(rc);
		goto out;
	case LC_ENOCONV: {
		if (!quiet)
			print_summary(&sol, truth);
		/* Keep the previous result valid: the failed one goes beside it,
		 * with its report (the overlays show the samples left out). */
		char side[4096];
		lc_diag why = { "" };
		int wrc = lc_result_unconverged_path(out_path, side, sizeof side);
		if (wrc == 0 && sol.refined.n_planes > 0)
			wrc = lc_result_write(side, &sol, 0, &why);
		else
			wrc = -1;
		if (wrc == 0 && !no_report && lc_report_write(side, &sol, &ds, NULL, &why) < 0)
			LC_LOG(LC_LOG_WARN, "report: %s", why.msg);
		LC_LOG(LC_LOG_ERR, "%s: calibration failed: %s; %s left unchanged%s%s", dir, diag.msg, out_path,
		       wrc == 0 ? ", the unconverged result written to " : "", wrc == 0 ? side : "");
		exit_code = lc_exit_code(rc);
		goto out;
	}
	default:
		LC_LOG(LC_LOG_ERR, "%s: solve failed: %s", dir, diag.msg);
		exit_code = lc_exit_code(rc);
		goto out;
	}
	if (truth && truth->refined.n_planes != sol.refined.n_planes) {
		LC_LOG(LC_LOG_ERR, "--truth %s: %d working planes, the dataset %s has %d: not its truth", truth_path,
		       truth->refined.n_planes, dir, sol.refined.n_planes);
		exit_code = LC_EXIT_USAGE;
		goto out;
	}
	if (!quiet)
		print_summary(&sol, truth);
	rc = lc_result_write(out_path, &sol, 1, &diag);
	if (rc < 0) {
		LC_LOG(LC_LOG_ERR, "%s", diag.msg);
		exit_code = lc_exit_code(rc); /* 4: the result file, as with --calibrate */
		goto out;
	}
	if (!quiet)
		printf("result written to %s\n", out_path);
	if (!no_report) {
		lc_report_files files;
		if (lc_report_write(out_path, &sol, &ds, &files, &diag) < 0)
			LC_LOG(LC_LOG_WARN, "report: %s", diag.msg);
		else if (!quiet)
			printf("report: %s, %s, %s, %s and %d overlay(s); OpenCV/ROS files (%s): max %.3g px, "
			       "RMS %.3g px over the image\n",
			       files.opencv, files.camera_info, files.pose, files.residuals_png, files.n_overlays,
			       files.opencv_model, files.opencv_max_err_px, files.opencv_rms_px);
	}
out:
	lc_dataset_free(&ds);
	free(truth);
	return exit_code;
}
