/* lasercald --solve DIR [-o RESULT]: calibrate from a recorded dataset. */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lasercal/cli.h"
#include "lasercal/dataset.h"
#include "lasercal/image.h"
#include "lasercal/log.h"
#include "lasercal/result.h"
#include "lasercal/solver.h"
#include "lasercal/stripe.h"

#define DEFAULT_RESULT "lasercal-result.yaml"

static void solve_usage(FILE *f)
{
	fputs("usage: lasercald --solve DIR [-o RESULT] [--redetect] [--paper-start] [--threads N] [-q]\n"
	      "  DIR            dataset directory (DIR/dataset.yaml, lasercal_dataset: 1)\n"
	      "  -o RESULT      result file (default " DEFAULT_RESULT "; the previous one is kept as RESULT.prev)\n"
	      "  --redetect     detect the stripes in the images even where points are recorded\n"
	      "  --paper-start  only the paper's closed form as the start (no robust starts)\n"
	      "  --threads N    solver threads (default 1)\n"
	      "  -q             no summary\n",
	      f);
}

/* Detect the stripe of sample i from its image (and laser-off frame) into the
 * sample's points. */
static int detect_sample(const lc_dataset *ds, size_t i, lc_stripe_detector *det)
{
	lc_dataset_sample *s = &ds->samples[i];
	char path[4096];
	lc_image img = { 0 }, bg = { 0 };
	lc_stripe_result res = { 0 };
	lc_diag diag = { "" };
	int rc;

	snprintf(path, sizeof path, "%s/%s", ds->dir, s->image);
	rc = lc_image_read(path, &img, &diag);
	if (rc == 0 && s->background) {
		snprintf(path, sizeof path, "%s/%s", ds->dir, s->background);
		rc = lc_image_read(path, &bg, &diag);
	}
	if (rc == 0) {
		lc_stripe_opts opts;
		lc_stripe_opts_default(&opts);
		opts.background = s->background ? &bg : NULL;
		rc = lc_stripe_detect(det, &img, &opts, &res, &diag);
	}
	if (rc < 0) {
		LC_LOG(LC_LOG_ERR, "%s/dataset.yaml: sample %zu: %s", ds->dir, i, diag.msg);
		rc = LC_EDATA;
	} else {
		double *pts = res.n ? malloc(2 * res.n * sizeof *pts) : NULL;
		if (res.n && !pts) {
			rc = LC_ENOMEM;
		} else {
			for (size_t k = 0; k < res.n; k++) {
				pts[2 * k] = res.pts[k].u;
				pts[2 * k + 1] = res.pts[k].v;
			}
			free(s->points);
			s->points = pts;
			s->n_points = res.n;
			s->has_points = 1;
			if (res.n == 0)
				LC_LOG(LC_LOG_WARN, "%s/dataset.yaml: sample %zu: no stripe found in %s; sample skipped",
				       ds->dir, i, s->image);
		}
	}
	lc_stripe_result_free(&res);
	lc_image_free(&bg);
	lc_image_free(&img);
	return rc;
}

/* Hand the dataset's samples to the solver, detecting the stripes of samples
 * that have an image but no points (all of them with --redetect). */
static int add_samples(lc_solver *solver, const lc_dataset *ds, int redetect)
{
	lc_stripe_detector *det = NULL;
	int rc = 0;
	for (size_t i = 0; i < ds->n_samples && rc == 0; i++) {
		const lc_dataset_sample *s = &ds->samples[i];
		if (s->image && (redetect || !s->has_points)) {
			if (!det && !(det = lc_stripe_detector_create())) {
				rc = LC_ENOMEM;
				break;
			}
			if ((rc = detect_sample(ds, i, det)) < 0)
				break;
		}
		if (!s->has_points) {
			LC_LOG(LC_LOG_ERR, "%s/dataset.yaml: sample %zu: neither 'points' nor 'image'", ds->dir, i);
			rc = LC_EDATA;
			break;
		}
		if (s->n_points < 2)
			continue; /* nothing to fit (no stripe detected) */
		lc_sample_in in = {
			.plane = s->plane, .group = s->group, .direction = s->direction, .step = s->step,
			.hand_R = s->hand_R, .hand_t = s->hand_t, .uv = s->points, .n_points = s->n_points,
		};
		if (lc_solver_add_sample(solver, &in) < 0) {
			LC_LOG(LC_LOG_ERR, "%s/dataset.yaml: sample %zu: %s", ds->dir, i, lc_solver_error(solver));
			rc = LC_EDATA;
		}
	}
	lc_stripe_detector_free(det);
	return rc;
}

int lc_cmd_solve(int argc, char **argv)
{
	static const struct option longopts[] = {
		{ "output", required_argument, NULL, 'o' },
		{ "paper-start", no_argument, NULL, 'P' },
		{ "threads", required_argument, NULL, 'j' },
		{ "redetect", no_argument, NULL, 'R' },
		{ "quiet", no_argument, NULL, 'q' },
		{ "help", no_argument, NULL, 'h' },
		{ NULL, 0, NULL, 0 },
	};
	const char *out_path = DEFAULT_RESULT;
	int paper_start = 0, threads = 1, quiet = 0, redetect = 0, c;
	optind = 1;
	while ((c = getopt_long(argc, argv, "o:qhj:", longopts, NULL)) != -1) {
		switch (c) {
		case 'o': out_path = optarg; break;
		case 'P': paper_start = 1; break;
		case 'R': redetect = 1; break;
		case 'j': threads = atoi(optarg); break;
		case 'q': quiet = 1; break;
		case 'h': solve_usage(stdout); return LC_EXIT_OK;
		default: solve_usage(stderr); return LC_EXIT_USAGE;
		}
	}
	if (optind != argc - 1 || threads < 1) {
		solve_usage(stderr);
		return LC_EXIT_USAGE;
	}
	const char *dir = argv[optind];

	lc_dataset ds;
	lc_diag diag = { "" };
	int rc = lc_dataset_load(dir, &ds, &diag);
	if (rc < 0) {
		LC_LOG(LC_LOG_ERR, "%s", diag.msg);
		return LC_EXIT_DATA;
	}

	lc_solver_options opt;
	lc_solver_options_default(&opt);
	opt.image_width = ds.image_width;
	opt.image_height = ds.image_height;
	opt.full_closed_form_only = paper_start;
	opt.threads = threads;
	lc_solver *solver = lc_solver_create(&opt);
	if (!solver) {
		lc_dataset_free(&ds);
		LC_LOG(LC_LOG_ERR, "out of memory");
		return LC_EXIT_FAILED;
	}
	int exit_code = LC_EXIT_OK;
	rc = add_samples(solver, &ds, redetect);
	if (rc < 0) {
		exit_code = LC_EXIT_DATA;
		goto out;
	}

	lc_solution sol;
	memset(&sol, 0, sizeof sol);
	rc = lc_solver_solve(solver, &sol);
	if (rc == LC_EDEGENERATE) {
		LC_LOG(LC_LOG_ERR, "%s: the data cannot determine the calibration: %s", dir, lc_solver_error(solver));
		exit_code = LC_EXIT_DATA;
		goto out;
	}
	if (rc < 0 && rc != LC_ENOCONV) {
		LC_LOG(LC_LOG_ERR, "%s: solve failed: %s", dir, lc_solver_error(solver));
		exit_code = LC_EXIT_FAILED;
		goto out;
	}
	if (!quiet)
		lc_result_print_summary(stdout, &sol, NULL);
	if (rc == LC_ENOCONV || !sol.converged) {
		/* Keep the previous result valid: a failed calibration writes nothing. */
		LC_LOG(LC_LOG_ERR, "%s: calibration did not converge (%s); %s left unchanged", dir,
		       lc_solver_error(solver), out_path);
		exit_code = LC_EXIT_FAILED;
		goto out;
	}
	rc = lc_result_write(out_path, &sol, 1, &diag);
	if (rc < 0) {
		LC_LOG(LC_LOG_ERR, "%s", diag.msg);
		exit_code = LC_EXIT_FAILED;
		goto out;
	}
	if (!quiet)
		printf("result written to %s\n", out_path);
out:
	lc_solver_free(solver);
	lc_dataset_free(&ds);
	return exit_code;
}
