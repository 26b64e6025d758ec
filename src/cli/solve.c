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
	      "                 [--hand-sigma MM,DEG] [--pixel-sigma PX] [--robust] [-q]\n"
	      "  DIR            dataset directory (DIR/dataset.yaml, lasercal_dataset: 1)\n"
	      "  -o RESULT      result file (default " DEFAULT_RESULT "; the previous one is kept as RESULT.prev)\n"
	      "  --redetect     detect the stripes in the images even where points are recorded\n"
	      "                 (every sample needs its image)\n"
	      "  --no-report    do not write the report files next to the result\n"
	      "  --paper-start  only the paper's closed form as the start (no robust starts)\n"
	      "  --threads N    solver threads (default 1)\n"
	      "  --hand-sigma MM,DEG  the robot's hand-pose accuracy (1 sigma per axis): errors-in-variables\n"
	      "                 refinement with a correction of every hand pose; 0,0 (default) = the paper's eq. 26\n"
	      "  --pixel-sigma PX  stripe-point noise for the weighting of --hand-sigma / --robust\n"
	      "                 (default: from the detector or the data)\n"
	      "  --robust       Cauchy loss on the stripe points (outliers), scale from the point noise\n"
	      "  -q             no summary\n",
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
		{ "quiet", no_argument, NULL, 'q' },
		{ "help", no_argument, NULL, 'h' },
		{ NULL, 0, NULL, 0 },
	};
	const char *out_path = DEFAULT_RESULT;
	int paper_start = 0, threads = 1, quiet = 0, redetect = 0, no_report = 0, robust = 0, c;
	double hand_mm = 0, hand_deg = 0, pixel_sigma = 0;
	char *end;
	optind = 1;
	while ((c = getopt_long(argc, argv, "o:qhj:", longopts, NULL)) != -1) {
		switch (c) {
		case 'o': out_path = optarg; break;
		case 'P': paper_start = 1; break;
		case 'R': redetect = 1; break;
		case 'N': no_report = 1; break;
		case 'j': threads = atoi(optarg); break;
		case 'q': quiet = 1; break;
		case 'B': robust = 1; break;
		case 'H':
			if (parse_hand_sigma(optarg, &hand_mm, &hand_deg) < 0) {
				LC_LOG(LC_LOG_ERR, "--hand-sigma '%s': expected MM,DEG, two numbers with "
				       "0 <= MM <= 100 and 0 <= DEG <= 10 (e.g. 0.05,0.01)", optarg);
				return LC_EXIT_USAGE;
			}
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
	/* The paper's estimator weighs every point alike: a point noise given
	 * to it would change nothing (the result said pixel_sigma: .nan). */
	if (pixel_sigma > 0 && !(hand_mm > 0 || hand_deg > 0) && !robust) {
		LC_LOG(LC_LOG_ERR, "--pixel-sigma %g: only the weighted estimators use it (--hand-sigma MM,DEG "
		       "or --robust); with the paper's estimator it would be ignored: add one of them, or "
		       "drop --pixel-sigma", pixel_sigma);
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
	rc = lc_dataset_load(dir, &ds, &diag);
	if (rc < 0) {
		LC_LOG(LC_LOG_ERR, "%s", diag.msg);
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
	case LC_ENOCONV:
		if (!quiet)
			lc_result_print_summary(stdout, &sol, NULL);
		/* Keep the previous result valid: a failed calibration writes nothing. */
		LC_LOG(LC_LOG_ERR, "%s: calibration did not converge (%s); %s left unchanged", dir, diag.msg,
		       out_path);
		exit_code = lc_exit_code(rc);
		goto out;
	default:
		LC_LOG(LC_LOG_ERR, "%s: solve failed: %s", dir, diag.msg);
		exit_code = lc_exit_code(rc);
		goto out;
	}
	if (!quiet)
		lc_result_print_summary(stdout, &sol, NULL);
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
			printf("report: %s, %s, %s, %s and %d overlay(s); plumb_bob fit max error %.3f px\n",
			       files.opencv, files.camera_info, files.pose, files.residuals_png, files.n_overlays,
			       files.plumb_bob_max_err_px);
	}
out:
	lc_dataset_free(&ds);
	return exit_code;
}
