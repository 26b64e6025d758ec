/* lasercald --detect IMAGE [--background IMAGE] [--saturation DN]: print the stripe centres of one image,
 * one line per centre "u v width strength" (pixels, DN), '#' comment lines. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lasercal/cli.h"
#include "lasercal/common.h"
#include "lasercal/image.h"
#include "lasercal/stripe.h"

static const char detect_usage[] =
	"usage: lasercald --detect IMAGE [--background IMAGE] [--saturation DN]\n"
	"  IMAGE: binary PGM (8/16-bit) or greyscale PNG (8/16-bit)\n"
	"  --background IMAGE: laser-off frame of the same view, subtracted before detection\n"
	"  --saturation DN: samples at or above DN are clipped (default: the image's maxval)\n"
	"  prints one line per stripe centre: u v width strength\n";

/* Also --capture --detect's: the same lines for a captured frame. */
void lc_cli_print_stripes(FILE *out, const lc_stripe_result *res)
{
	if (res->n == 0) {
		fprintf(out, "# no stripe found\n");
		return;
	}
	fprintf(out, "# %zu centres, scanned %s, noise %.2f DN\n", res->n, res->vertical ? "rows" : "columns",
		res->noise);
	fprintf(out, "# u v width strength\n");
	for (size_t i = 0; i < res->n; i++)
		fprintf(out, "%.4f %.4f %.3f %.1f\n", res->pts[i].u, res->pts[i].v, res->pts[i].width,
			res->pts[i].strength);
}

int lc_cmd_detect(int argc, char **argv)
{
	const char *path = NULL, *bgpath = NULL;
	double saturation = 0;
	for (int i = 1; i < argc; i++) {
		if (!strcmp(argv[i], "--saturation")) {
			char *end = NULL;
			if (i + 1 < argc)
				saturation = strtod(argv[i + 1], &end);
			if (i + 1 >= argc || end == argv[i + 1] || *end || !(saturation > 0)) {
				fprintf(stderr, "lasercald --detect: --saturation needs a positive number\n%s",
					detect_usage);
				return LC_EXIT_USAGE;
			}
			i++;
			continue;
		}
		if (!strcmp(argv[i], "--background") || !strcmp(argv[i], "-b")) {
			if (i + 1 >= argc) {
				fprintf(stderr, "lasercald --detect: %s needs a file\n%s", argv[i], detect_usage);
				return LC_EXIT_USAGE;
			}
			bgpath = argv[++i];
		} else if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
			fputs(detect_usage, stdout);
			return LC_EXIT_OK;
		} else if (argv[i][0] == '-' && argv[i][1] != '\0') {
			fprintf(stderr, "lasercald --detect: unknown option '%s'\n%s", argv[i], detect_usage);
			return LC_EXIT_USAGE;
		} else if (!path) {
			path = argv[i];
		} else {
			fprintf(stderr, "lasercald --detect: unexpected argument '%s'\n%s", argv[i],
				detect_usage);
			return LC_EXIT_USAGE;
		}
	}
	if (!path) {
		fprintf(stderr, "lasercald --detect: no image given\n%s", detect_usage);
		return LC_EXIT_USAGE;
	}
	lc_diag diag = { { 0 } };
	lc_image img, bg;
	int rc = lc_image_read(path, &img, &diag);
	if (rc) {
		fprintf(stderr, "lasercald: %s\n", diag.msg);
		return LC_EXIT_DATA;
	}
	lc_stripe_opts opts;
	lc_stripe_opts_default(&opts);
	opts.saturation = saturation;
	if (bgpath) {
		rc = lc_image_read(bgpath, &bg, &diag);
		if (rc) {
			lc_image_free(&img);
			fprintf(stderr, "lasercald: %s\n", diag.msg);
			return LC_EXIT_DATA;
		}
		if (bg.width != img.width || bg.height != img.height || bg.bits != img.bits) {
			fprintf(stderr,
				"lasercald: %s: background is %dx%d %d-bit, the image %s is %dx%d %d-bit\n",
				bgpath, bg.width, bg.height, bg.bits, path, img.width, img.height, img.bits);
			lc_image_free(&img);
			lc_image_free(&bg);
			return LC_EXIT_DATA;
		}
		opts.background = &bg;
	}
	lc_stripe_result res = { 0 };
	rc = lc_stripe_detect_once(&img, &opts, &res, &diag);
	if (rc) {
		fprintf(stderr, "lasercald: %s: %s\n", path, diag.msg);
		lc_image_free(&img);
		if (bgpath)
			lc_image_free(&bg);
		return lc_exit_code(rc);
	}
	printf("# lasercald --detect %s: %dx%d %d-bit%s%s\n", path, img.width, img.height, img.bits,
	       bgpath ? ", background " : "", bgpath ? bgpath : "");
	lc_cli_print_stripes(stdout, &res);
	int out_err = fflush(stdout) != 0 || ferror(stdout);
	lc_stripe_result_free(&res);
	lc_image_free(&img);
	if (bgpath)
		lc_image_free(&bg);
	if (out_err) {
		fprintf(stderr, "lasercald --detect: cannot write the output\n");
		return LC_EXIT_FAILED;
	}
	return LC_EXIT_OK;
}
