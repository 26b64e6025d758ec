/* lasercald --detect IMAGE [--background IMAGE] [--laser-color C] [--saturation DN]
 * [--predict U1,V1,U2,V2[,HW] | --predict FILE [--band HW]] [--roi X,Y,W,H] [--spot]: print the
 * stripe centres of one image, one line per centre "u v width strength" (pixels, DN), '#' comment
 * lines; a doubtful answer has a line "# ambiguous: ...". With --spot the one laser spot, in the
 * same form (width: its Gaussian sigma). */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "lasercal/cli.h"
#include "lasercal/common.h"
#include "lasercal/image.h"
#include "lasercal/infile.h"
#include "lasercal/spot.h"
#include "lasercal/stripe.h"

#define PREDICT_MAX_POINTS 100000
#define PREDICT_MAX_BYTES ((size_t)4 << 20)
#define DEFAULT_BAND_PX 25.0

static const char detect_usage[] =
	"usage: lasercald --detect IMAGE [--background IMAGE] [--laser-color red|green|blue|white]\n"
	"                 [--saturation DN] [--predict U1,V1,U2,V2[,HW] | --predict FILE [--band HW]]\n"
	"                 [--roi X,Y,W,H] [--spot]\n"
	"  IMAGE: binary PGM/PPM (8/16-bit), PNG (8/16-bit grey or RGB) or JPEG\n"
	"  --background IMAGE: laser-off frame of the same view, subtracted before detection\n"
	"  --laser-color C: the laser's colour in an RGB image (default white: the channels' sum);\n"
	"     a coloured laser is told from white light by its colour; grey images stay grey\n"
	"  --saturation DN: samples at or above DN are clipped (default: the image's maxval)\n"
	"  --predict: where the stripe should be: the line through (U1,V1) and (U2,V2), or a file of\n"
	"     'u v' lines (a polyline); centres farther than HW px from it (default 25), or beyond\n"
	"     its ends, are not the stripe\n"
	"  --roi X,Y,W,H: look only inside this rectangle (pixels)\n"
	"  --spot: a point laser's spot instead of a stripe (2-D Gaussian fit; not with --predict)\n"
	"  prints one line per stripe centre: u v width strength; '# ambiguous: ...' when another\n"
	"  candidate has comparable evidence (the centres are those of the one chosen, if any)\n"
	"  --spot prints one line u v width strength for the spot: centre (px, pixel centres at\n"
	"  integers), Gaussian sigma (px), peak amplitude above the background (DN)\n";

static int usage_error(const char *fmt, const char *arg)
{
	fprintf(stderr, "lasercald --detect: ");
	fprintf(stderr, fmt, arg);
	fprintf(stderr, "\n%s", detect_usage);
	return LC_EXIT_USAGE;
}

/* A file of "u v" lines ('#' comments, blank lines) into *uv (malloc'ed); read
 * through lc_infile_read: a regular file of at most PREDICT_MAX_BYTES. */
static int read_polyline(const char *path, double **uv, size_t *n, char *msg, size_t msglen)
{
	*uv = NULL;
	*n = 0;
	unsigned char *buf;
	size_t len;
	lc_diag diag = { { 0 } };
	if (lc_infile_read(path, "prediction", PREDICT_MAX_BYTES, &buf, &len, &diag) < 0) {
		snprintf(msg, msglen, "%s", diag.msg);
		return -1;
	}
	size_t cap = 0;
	int lineno = 0, rc = 0;
	for (char *line = (char *)buf, *next; rc == 0 && line < (char *)buf + len; line = next) {
		lineno++;
		char *nl = memchr(line, '\n', (size_t)((char *)buf + len - line));
		next = nl ? nl + 1 : (char *)buf + len;
		if (nl)
			*nl = '\0';
		if (strlen(line) != (size_t)(next - line) - (nl != NULL)) {
			snprintf(msg, msglen, "%s:%d: a NUL byte in the line", path, lineno);
			rc = -1;
			break;
		}
		char *p = line;
		while (*p == ' ' || *p == '\t')
			p++;
		if (*p == '#' || *p == '\r' || !*p)
			continue;
		double u, v;
		char extra;
		if (sscanf(p, "%lf %lf %c", &u, &v, &extra) != 2 || !isfinite(u) || !isfinite(v)) {
			snprintf(msg, msglen, "%s:%d: expected 'u v' (two numbers, pixels)", path, lineno);
			rc = -1;
			break;
		}
		if (*n == PREDICT_MAX_POINTS) {
			snprintf(msg, msglen, "%s:%d: more than %d points", path, lineno, PREDICT_MAX_POINTS);
			rc = -1;
			break;
		}
		if (*n == cap) {
			cap = cap ? 2 * cap : 64;
			double *q = realloc(*uv, 2 * cap * sizeof *q);
			if (!q) {
				snprintf(msg, msglen, "%s: out of memory", path);
				rc = -1;
				break;
			}
			*uv = q;
		}
		(*uv)[2 * *n] = u;
		(*uv)[2 * *n + 1] = v;
		(*n)++;
	}
	free(buf);
	if (rc == 0 && *n < 2) {
		snprintf(msg, msglen, "%s: a prediction needs at least 2 points, the file has %zu", path, *n);
		rc = -1;
	}
	if (rc < 0) {
		free(*uv);
		*uv = NULL;
		*n = 0;
	}
	return rc;
}

static const char *kind(const lc_image *img)
{
	return lc_image_nchannels(img) == 3 ? "RGB" : "grey";
}

/* the options that take the next argument as their value */
static int takes_value(const char *a)
{
	static const char *const with_value[] = { "--saturation", "--background", "-b", "--laser-color",
						  "--predict", "--band", "--roi", NULL };
	for (const char *const *o = with_value; *o; o++)
		if (!strcmp(a, *o))
			return 1;
	return 0;
}

/* Also --capture --detect's: the same lines for a captured frame. */
void lc_cli_print_stripes(FILE *out, const lc_stripe_result *res)
{
	if (res->ambiguous)
		fprintf(out, "# ambiguous: %s\n", res->why);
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

/* The spot as --detect --spot prints it ('#' lines, then "u v width strength"). */
static void print_spot(FILE *out, const lc_spot_result *res)
{
	if (res->ambiguous)
		fprintf(out, "# ambiguous: %s\n", res->why);
	if (!res->found) {
		if (res->why[0])
			fprintf(out, "# no spot found: the brightest candidate is no spot: %s\n", res->why);
		else
			fprintf(out, "# no spot found\n");
		return;
	}
	fprintf(out, "# 1 spot, noise %.2f DN, fitted on %d pixels (%d clipped left out), residual RMS %.2f DN\n",
		res->noise, res->pixels, res->clipped, res->rms);
	fprintf(out, "# ellipse sigma %.3f x %.3f px, major axis at %.1f deg; background %.1f DN; centre sd %.4f %.4f px\n",
		res->sigma_major, res->sigma_minor, res->angle_deg, res->background, res->sigma_u, res->sigma_v);
	fprintf(out, "# u v width strength\n");
	fprintf(out, "%.4f %.4f %.3f %.1f\n", res->u, res->v, res->width, res->strength);
}

int lc_cmd_detect(int argc, char **argv)
{
	const char *path = NULL, *bgpath = NULL, *predict_arg = NULL;
	double saturation = 0, band = 0, roi[4] = { 0, 0, 0, 0 };
	int color = LC_LASER_WHITE, have_roi = 0, spot = 0;
	for (int i = 1; i < argc; i++) {
		const char *a = argv[i];
		if (takes_value(a) && i + 1 >= argc)
			return usage_error("%s needs a value", a);
		if (!strcmp(argv[i], "--saturation")) {
			char *end = NULL;
			saturation = strtod(argv[i + 1], &end);
			if (end == argv[i + 1] || *end || !(saturation > 0) || !isfinite(saturation))
				return usage_error("--saturation needs a positive number, not '%s'", argv[i + 1]);
			i++;
		} else if (!strcmp(argv[i], "--background") || !strcmp(argv[i], "-b")) {
			bgpath = argv[++i];
		} else if (!strcmp(argv[i], "--laser-color")) {
			color = lc_laser_color_from_name(argv[++i]);
			if (color < 0)
				return usage_error("--laser-color: '%s' is not red, green, blue or white", argv[i]);
		} else if (!strcmp(argv[i], "--predict")) {
			predict_arg = argv[++i];
		} else if (!strcmp(argv[i], "--band")) {
			char *end = NULL;
			band = strtod(argv[i + 1], &end);
			if (end == argv[i + 1] || *end || !(band > 0) || !isfinite(band))
				return usage_error("--band needs a half-width in pixels > 0, not '%s'", argv[i + 1]);
			i++;
		} else if (!strcmp(argv[i], "--roi")) {
			if (lc_parse_number_list(argv[++i], roi, 4) != 4 || !(roi[2] > 0) || !(roi[3] > 0))
				return usage_error("--roi needs X,Y,W,H (pixels, W and H > 0), not '%s'", argv[i]);
			have_roi = 1;
		} else if (!strcmp(argv[i], "--spot")) {
			spot = 1;
		} else if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
			fputs(detect_usage, stdout);
			return LC_EXIT_OK;
		} else if (a[0] == '-' && a[1] != '\0') {
			return usage_error("unknown option '%s'", a);
		} else if (!path) {
			path = a;
		} else {
			return usage_error("unexpected argument '%s'", a);
		}
	}
	if (!path) {
		fprintf(stderr, "lasercald --detect: no image given\n%s", detect_usage);
		return LC_EXIT_USAGE;
	}
	if (spot && (predict_arg || band > 0))
		return usage_error("%s is for a stripe; --spot looks at the whole frame (or --roi)",
				   predict_arg ? "--predict" : "--band");
	/* the prediction: U1,V1,U2,V2[,HW] or a file */
	double line[5], *pred = NULL;
	size_t npred = 0;
	if (predict_arg) {
		int k = lc_parse_number_list(predict_arg, line, 5);
		if (k == 4 || k == 5) {
			if (k == 5 && !(line[4] > 0))
				return usage_error("--predict: the half-width must be > 0 in '%s'", predict_arg);
			if (k == 5 && band > 0)
				return usage_error("--predict '%s' gives the half-width; --band is not needed", predict_arg);
			if (k == 5)
				band = line[4];
			pred = line;
			npred = 2;
		} else if (k > 0 || (strchr(predict_arg, ',') && access(predict_arg, F_OK) != 0)) {
			return usage_error("--predict needs U1,V1,U2,V2[,HW] or a file of 'u v' lines, not '%s'",
					   predict_arg);
		} else {
			char msg[600];
			if (read_polyline(predict_arg, &pred, &npred, msg, sizeof msg) < 0) {
				fprintf(stderr, "lasercald: --predict %s\n", msg);
				return LC_EXIT_DATA;
			}
		}
	} else if (band > 0) {
		return usage_error("%s: --band needs --predict", "--band");
	}
	lc_diag diag = { { 0 } };
	lc_image img = { 0 }, bg = { 0 };
	int rc = lc_image_read(path, &img, &diag);
	int exit_code = LC_EXIT_OK;
	lc_stripe_result res = { 0 };
	lc_spot_result sres;
	if (rc) {
		fprintf(stderr, "lasercald: %s\n", diag.msg);
		exit_code = LC_EXIT_DATA;
		goto done;
	}
	lc_stripe_opts opts;
	lc_stripe_opts_default(&opts);
	opts.saturation = saturation;
	opts.laser_color = color;
	if (npred) {
		opts.predict = pred;
		opts.predict_n = npred;
		opts.predict_halfwidth = band > 0 ? band : DEFAULT_BAND_PX;
	}
	if (have_roi)
		memcpy(opts.roi, roi, sizeof roi);
	if (bgpath) {
		rc = lc_image_read(bgpath, &bg, &diag);
		if (rc) {
			fprintf(stderr, "lasercald: %s\n", diag.msg);
			exit_code = LC_EXIT_DATA;
			goto done;
		}
		if (bg.width != img.width || bg.height != img.height || bg.bits != img.bits ||
		    lc_image_nchannels(&bg) != lc_image_nchannels(&img)) {
			fprintf(stderr,
				"lasercald: %s: background is %dx%d %d-bit %s, the image %s is %dx%d %d-bit %s\n",
				bgpath, bg.width, bg.height, bg.bits, kind(&bg), path, img.width, img.height, img.bits,
				kind(&img));
			exit_code = LC_EXIT_DATA;
			goto done;
		}
		opts.background = &bg;
	}
	if (spot) {
		lc_spot_opts so;
		lc_spot_opts_default(&so);
		so.background = opts.background;
		so.saturation = saturation;
		so.laser_color = color;
		if (have_roi)
			memcpy(so.roi, roi, sizeof roi);
		rc = lc_spot_detect(&img, &so, &sres, &diag);
	} else {
		rc = lc_stripe_detect_once(&img, &opts, &res, &diag);
	}
	if (rc) {
		fprintf(stderr, "lasercald: %s: %s\n", path, diag.msg);
		exit_code = rc == LC_EINVAL ? LC_EXIT_USAGE : lc_exit_code(rc);
		goto done;
	}
	printf("# lasercald --detect %s: %dx%d %d-bit %s%s%s\n", path, img.width, img.height, img.bits, kind(&img),
	       bgpath ? ", background " : "", bgpath ? bgpath : "");
	if (lc_image_nchannels(&img) == 3)
		printf("# laser colour %s%s\n", lc_laser_color_name(color),
		       color == LC_LASER_WHITE ? " (the sum of the channels)" : " (its contrast against white light)");
	else if (color != LC_LASER_WHITE)
		printf("# grey image: --laser-color %s cannot be used, detected as grey\n", lc_laser_color_name(color));
	if (npred)
		printf("# searched within %.1f px of a %zu-point prediction\n", opts.predict_halfwidth, npred);
	if (spot)
		print_spot(stdout, &sres);
	else
		lc_cli_print_stripes(stdout, &res);
	if (fflush(stdout) != 0 || ferror(stdout)) {
		fprintf(stderr, "lasercald --detect: cannot write the output\n");
		exit_code = LC_EXIT_FAILED;
	}
done:
	lc_stripe_result_free(&res);
	lc_image_free(&img);
	lc_image_free(&bg);
	if (pred != line)
		free(pred);
	return exit_code;
}
