/* lc_stripe_detect_file: image file(s) in, stripe centres out (for datasets). */
#include <stdlib.h>

#include "lasercal/image.h"
#include "lasercal/stripe.h"

int lc_stripe_detect_file(const char *path, const char *background_path, const lc_stripe_opts *opts,
			  double **uv, size_t *n, lc_diag *diag)
{
	*uv = NULL;
	*n = 0;
	lc_image img, bg;
	LC_TRY(lc_image_read(path, &img, diag));
	lc_stripe_opts o;
	if (opts)
		o = *opts;
	else
		lc_stripe_opts_default(&o);
	o.background = NULL;
	if (background_path) {
		int rc = lc_image_read(background_path, &bg, diag);
		if (rc) {
			lc_image_free(&img);
			return rc;
		}
		if (bg.width != img.width || bg.height != img.height || bg.bits != img.bits ||
		    lc_image_nchannels(&bg) != lc_image_nchannels(&img)) {
			rc = lc_fail(diag, LC_EDATA, "%s: background is %dx%d %d-bit x%d, the image %s is %dx%d %d-bit x%d",
				     background_path, bg.width, bg.height, bg.bits, lc_image_nchannels(&bg), path,
				     img.width, img.height, img.bits, lc_image_nchannels(&img));
			lc_image_free(&img);
			lc_image_free(&bg);
			return rc;
		}
		o.background = &bg;
	}
	lc_stripe_result res = { 0 };
	int rc = lc_stripe_detect_once(&img, &o, &res, diag);
	if (rc == 0 && res.n > 0) {
		*uv = malloc(2 * res.n * sizeof **uv);
		if (!*uv) {
			rc = lc_fail(diag, LC_ENOMEM, "%s: out of memory", path);
		} else {
			for (size_t i = 0; i < res.n; i++) {
				(*uv)[2 * i] = res.pts[i].u;
				(*uv)[2 * i + 1] = res.pts[i].v;
			}
			*n = res.n;
		}
	}
	lc_stripe_result_free(&res);
	lc_image_free(&img);
	if (background_path)
		lc_image_free(&bg);
	return rc;
}
