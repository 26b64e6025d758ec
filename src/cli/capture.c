/* lasercald --capture [-c FILE] [-o IMAGE] [--detect]: one frame through the
 * configured camera (any driver): the operator's first check of a new
 * camera, its exposure and its focus. Writes the frame as PNG (default
 * lasercal-capture.png) and prints its size, format and timing; --detect
 * also prints the stripe centres as --detect does. Moves nothing: the robot
 * is not opened (a simulated camera sees the scene it starts with). */
#include <getopt.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>

#include "lasercal/cli.h"
#include "lasercal/config.h"
#include "lasercal/driver.h"
#include "lasercal/image.h"
#include "lasercal/infile.h"
#include "lasercal/stripe.h"

static const char capture_usage[] =
	"usage: lasercald --capture [-c FILE] [-o IMAGE] [--detect]\n"
	"  one frame through the configured camera, written as PNG (default lasercal-capture.png);\n"
	"  prints the frame's size, format and timing\n"
	"  -c FILE     configuration (default: " LC_CONFIG_DEFAULT_PATH ", else the built-in simulated cell)\n"
	"  -o IMAGE    where the PNG goes\n"
	"  --detect    also print the stripe centres found in the frame, as --detect does\n";

static double now_s(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + ts.tv_nsec * 1e-9;
}

/* Detect the stripe in the frame and print it; an exit code. */
static int print_detection(const lc_image *img)
{
	lc_stripe_opts opts;
	lc_stripe_opts_default(&opts);
	lc_stripe_result res = { 0 };
	lc_diag diag = { "" };
	int rc = lc_stripe_detect_once(img, &opts, &res, &diag);
	if (rc < 0) {
		fprintf(stderr, "lasercald --capture: detector: %s\n", diag.msg);
		return lc_exit_code(rc);
	}
	lc_cli_print_stripes(stdout, &res);
	lc_stripe_result_free(&res);
	return LC_EXIT_OK;
}

int lc_cmd_capture(int argc, char **argv)
{
	static const struct option longopts[] = {
		{ "config", required_argument, NULL, 'c' },
		{ "output", required_argument, NULL, 'o' },
		{ "detect", no_argument, NULL, 'd' },
		{ "help", no_argument, NULL, 'h' },
		{ NULL, 0, NULL, 0 },
	};
	const char *cfg_path = NULL, *out = "lasercal-capture.png";
	int detect = 0, c;
	optind = 1;
	opterr = 0;
	while ((c = getopt_long(argc, argv, ":c:o:h", longopts, NULL)) != -1) {
		switch (c) {
		case 'c': cfg_path = optarg; break;
		case 'o': out = optarg; break;
		case 'd': detect = 1; break;
		case 'h': fputs(capture_usage, stdout); return LC_EXIT_OK;
		case ':':
			fprintf(stderr, "lasercald --capture: %s needs a value\n%s", argv[optind - 1], capture_usage);
			return LC_EXIT_USAGE;
		default:
			fprintf(stderr, "lasercald --capture: unknown option '%s'\n%s", argv[optind - 1], capture_usage);
			return LC_EXIT_USAGE;
		}
	}
	if (optind < argc) {
		fprintf(stderr, "lasercald --capture: unexpected argument '%s'\n%s", argv[optind], capture_usage);
		return LC_EXIT_USAGE;
	}
	lc_diag diag = { "" };
	/* a PNG that cannot be written is refused before the camera is opened */
	struct stat st;
	if (stat(out, &st) == 0 && S_ISDIR(st.st_mode)) {
		fprintf(stderr, "lasercald --capture: -o %s: is a directory; the image is a file (e.g. %s/lasercal-capture.png)\n",
			out, out);
		return LC_EXIT_USAGE;
	}
	if (lc_outfile_check(out, "-o", &diag) < 0) {
		fprintf(stderr, "lasercald --capture: %s\n", diag.msg);
		return LC_EXIT_USAGE;
	}
	lc_config cfg;
	if (lc_config_load_default(cfg_path, &cfg, &diag) < 0) {
		fprintf(stderr, "lasercald: %s\n", diag.msg);
		return LC_EXIT_USAGE;
	}
	const lc_camera_ops *ops = lc_camera_driver(cfg.camera.name);
	if (!ops) {
		fprintf(stderr, "lasercald: %s: camera driver '%s' is not compiled in (have: %s)\n", cfg.path,
			cfg.camera.name, lc_camera_driver_names());
		lc_config_free(&cfg);
		return LC_EXIT_USAGE;
	}
	lc_driver_env env;
	lc_config_driver_env(&cfg, &cfg.camera, &env);
	void *cam = NULL;
	double t_open = now_s();
	int rc = ops->open(&env, &cam, &diag);
	t_open = now_s() - t_open;
	if (rc < 0) {
		fprintf(stderr, "lasercald: camera '%s': %s\n", cfg.camera.name, diag.msg);
		lc_config_free(&cfg);
		return lc_exit_code(lc_driver_error(rc));
	}
	char what[512] = "";
	if (ops->describe)
		ops->describe(cam, what, sizeof what);
	printf("camera: %s%s%s (opened in %.3f s)\n", cfg.camera.name, what[0] ? ": " : "", what, t_open);

	lc_frame fr;
	double t_req = now_s();
	rc = ops->capture(cam, t_req, &fr, &diag);
	double t_done = now_s();
	int code = LC_EXIT_OK;
	if (rc < 0) {
		fprintf(stderr, "lasercald: camera '%s': %s\n", cfg.camera.name, diag.msg);
		code = lc_exit_code(lc_driver_error(rc));
	} else {
		const lc_image *im = &fr.image;
		printf("frame: %dx%d, %d-bit, largest value %d, sequence %llu\n", im->width, im->height, im->bits,
		       im->maxval, (unsigned long long)fr.sequence);
		printf("timing: exposure began %.1f ms after the request, the frame was here %.1f ms after it\n",
		       (fr.timestamp - t_req) * 1e3, (t_done - t_req) * 1e3);
		if (lc_image_write_png(out, im, &diag) < 0) {
			fprintf(stderr, "lasercald --capture: %s\n", diag.msg);
			code = LC_EXIT_DATA;
		} else {
			printf("image: %s\n", out);
		}
		if (code == LC_EXIT_OK && detect)
			code = print_detection(im);
	}
	ops->close(cam);
	lc_config_free(&cfg);
	if (fflush(stdout) != 0 || ferror(stdout)) {
		fprintf(stderr, "lasercald --capture: cannot write the output\n");
		return code ? code : LC_EXIT_FAILED;
	}
	return code;
}
