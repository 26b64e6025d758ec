/* lasercal-render: render laser spots into an image with exact ground truth
 * (the library's renderer, src/render/), for the e2e tests of
 * `lasercald --detect --spot` and for trying the detector by hand.
 *
 *   lasercal-render -o IMAGE --spot U,V,SIGMA,AMPLITUDE[,SIGMA_Y,ANGLE] [--spot ...]
 *                   [--size WxH] [--bits 8|16] [--ambient DN] [--gradient GX,GY]
 *                   [--noise DN] [--saturation DN] [--laser-color red|green|blue|white]
 *                   [--off IMAGE] [--seed N]
 *
 * IMAGE ends in .png (grey or RGB PNG) or anything else (binary PGM / PPM).
 * Prints one line per spot: "spot U V SIGMA_X SIGMA_Y ANGLE AMPLITUDE" (the truth). */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lasercal/common.h"
#include "lasercal/image.h"
#include "lasercal/render.h"
#include "lasercal/stripe.h"

#define MAX_SPOTS 8

static const char usage[] =
	"usage: lasercal-render -o IMAGE --spot U,V,SIGMA,AMPLITUDE[,SIGMA_Y,ANGLE] [--spot ...]\n"
	"                       [--size WxH] [--bits 8|16] [--ambient DN] [--gradient GX,GY]\n"
	"                       [--noise DN] [--saturation DN] [--laser-color red|green|blue|white]\n"
	"                       [--off IMAGE] [--seed N]\n"
	"  --spot: a Gaussian spot centred at (U, V) (px, pixel centres at integers), sigma SIGMA\n"
	"     (px; SIGMA along ANGLE deg and SIGMA_Y across for an elliptical one), peak AMPLITUDE\n"
	"     (DN in the laser's channel); up to 8\n"
	"  --size WxH (default 320x240), --bits 8|16 (default 8), --ambient DN (default 20),\n"
	"  --gradient GX,GY: ambient slope (DN/px), --noise DN: Gaussian noise sigma (default 0),\n"
	"  --saturation DN: clip level (default the maxval)\n"
	"  --laser-color C: red, green or blue renders an RGB frame (the laser through each\n"
	"     channel's response, with crosstalk); white (default) a grey one\n"
	"  --off IMAGE: also the laser-off frame (same ambient, its own noise)\n"
	"  --seed N: noise seed (default 1)\n"
	"  IMAGE: .png writes PNG, anything else binary PGM/PPM\n"
	"  prints the truth: one line 'spot U V SIGMA_X SIGMA_Y ANGLE AMPLITUDE' per spot\n";

static int fail_usage(const char *fmt, const char *arg)
{
	fprintf(stderr, "lasercal-render: ");
	fprintf(stderr, fmt, arg);
	fprintf(stderr, "\n%s", usage);
	return LC_EXIT_USAGE;
}

static int parse_num(const char *s, double *v)
{
	return lc_parse_number_list(s, v, 1) == 1 ? 0 : -1;
}

static int write_image(const char *path, const lc_image *img, lc_diag *diag)
{
	size_t n = strlen(path);
	if (n >= 4 && !strcmp(path + n - 4, ".png"))
		return lc_image_write_png(path, img, diag);
	return lc_image_write_pnm(path, img, diag);
}

int main(int argc, char **argv)
{
	const char *out = NULL, *off = NULL;
	double spots[MAX_SPOTS][6], ambient = 20, grad[2] = { 0, 0 }, noise = 0, saturation = 0, seed = 1;
	int nspot = 0, W = 320, H = 240, bits = 8, color = LC_LASER_WHITE;
	for (int i = 1; i < argc; i++) {
		const char *a = argv[i];
		if (!strcmp(a, "-h") || !strcmp(a, "--help")) {
			fputs(usage, stdout);
			return 0;
		}
		if (i + 1 >= argc)
			return fail_usage("%s: unknown, or needs a value", a);
		const char *v = argv[++i];
		double x[6];
		if (!strcmp(a, "-o")) {
			out = v;
		} else if (!strcmp(a, "--off")) {
			off = v;
		} else if (!strcmp(a, "--spot")) {
			int k = lc_parse_number_list(v, x, 6);
			if (nspot == MAX_SPOTS)
				return fail_usage("more than 8 spots (%s)", v);
			if ((k != 4 && k != 6) || !(x[2] > 0) || (k == 6 && !(x[4] > 0)))
				return fail_usage("--spot needs U,V,SIGMA,AMPLITUDE[,SIGMA_Y,ANGLE] (sigmas > 0), not '%s'", v);
			double *s = spots[nspot++];
			s[0] = x[0], s[1] = x[1], s[2] = x[2], s[3] = k == 6 ? x[4] : x[2];
			s[4] = k == 6 ? x[5] : 0, s[5] = x[3];
		} else if (!strcmp(a, "--size")) {
			if (sscanf(v, "%dx%d", &W, &H) != 2 || W < 8 || H < 8 || W > 8192 || H > 8192)
				return fail_usage("--size needs WxH (8 .. 8192), not '%s'", v);
		} else if (!strcmp(a, "--bits")) {
			if (strcmp(v, "8") && strcmp(v, "16"))
				return fail_usage("--bits is 8 or 16, not '%s'", v);
			bits = atoi(v);
		} else if (!strcmp(a, "--ambient")) {
			if (parse_num(v, &ambient) < 0)
				return fail_usage("--ambient needs a number, not '%s'", v);
		} else if (!strcmp(a, "--gradient")) {
			if (lc_parse_number_list(v, grad, 2) != 2)
				return fail_usage("--gradient needs GX,GY, not '%s'", v);
		} else if (!strcmp(a, "--noise")) {
			if (parse_num(v, &noise) < 0 || noise < 0)
				return fail_usage("--noise needs a number >= 0, not '%s'", v);
		} else if (!strcmp(a, "--saturation")) {
			if (parse_num(v, &saturation) < 0 || !(saturation > 0))
				return fail_usage("--saturation needs a number > 0, not '%s'", v);
		} else if (!strcmp(a, "--seed")) {
			if (parse_num(v, &seed) < 0 || seed < 0)
				return fail_usage("--seed needs a number >= 0, not '%s'", v);
		} else if (!strcmp(a, "--laser-color")) {
			if ((color = lc_laser_color_from_name(v)) < 0)
				return fail_usage("--laser-color is red, green, blue or white, not '%s'", v);
		} else {
			return fail_usage("unknown option '%s'", a);
		}
	}
	if (!out || !nspot)
		return fail_usage("%s", !out ? "no output (-o IMAGE)" : "no spot (--spot ...)");
	/* channel responses to the laser, with crosstalk (as the scene renderer's lasers) */
	static const double resp[4][3] = { { 1, 1, 1 }, { 1, 0.12, 0.08 }, { 0.25, 1, 0.35 }, { 0.08, 0.3, 1 } };
	int channels = color == LC_LASER_WHITE ? 1 : 3;
	lc_diag diag = { { 0 } };
	lc_canvas cv;
	lc_image img = { 0 };
	int rc = lc_canvas_init(&cv, W, H, &diag);
	if (rc == 0)
		rc = lc_image_alloc_channels(&img, W, H, channels, bits, 0, &diag);
	lc_render_opts ro = { .noise = noise, .saturation = saturation, .seed = (uint64_t)seed };
	memcpy(ro.laser_rgb, resp[color], sizeof ro.laser_rgb);
	if (rc == 0) {
		lc_canvas_background(&cv, ambient, grad[0], grad[1]);
		if (off) {
			ro.seed = (uint64_t)seed + 1;
			if ((rc = lc_render_finish(&cv, &ro, &img, &diag)) == 0)
				rc = write_image(off, &img, &diag);
			ro.seed = (uint64_t)seed;
		}
	}
	if (rc == 0) {
		for (int k = 0; k < nspot; k++)
			lc_canvas_spot(&cv, spots[k][0], spots[k][1], spots[k][2], spots[k][3], spots[k][4], spots[k][5]);
		if ((rc = lc_render_finish(&cv, &ro, &img, &diag)) == 0)
			rc = write_image(out, &img, &diag);
	}
	if (rc == 0)
		for (int k = 0; k < nspot; k++)
			printf("spot %.6f %.6f %.6f %.6f %.3f %.3f\n", spots[k][0], spots[k][1], spots[k][2], spots[k][3],
			       spots[k][4], spots[k][5]);
	lc_canvas_free(&cv);
	lc_image_free(&img);
	if (rc < 0) {
		fprintf(stderr, "lasercal-render: %s\n", diag.msg);
		return lc_exit_code(rc);
	}
	return 0;
}
