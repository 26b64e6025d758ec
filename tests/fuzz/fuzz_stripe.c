/* libFuzzer target: the stripe detector (src/detect/detect.c) on arbitrary
 * small images. The input is an image file (as fuzz_image reads it); images
 * larger than 160 x 160 are skipped to keep the executions fast; a colour
 * image is detected with the laser colour its size picks. Found centres must
 * lie in the image and be finite. */
#include "fuzz.h"

#include <math.h>

#include "lasercal/image.h"
#include "lasercal/stripe.h"

static int fuzz_stripe(const uint8_t *data, size_t size, lc_diag *diag)
{
	lc_image img;
	int rc = lc_image_read_mem(data, size, "fuzz.img", &img, diag);
	if (rc < 0)
		return 0; /* the reader's findings are fuzz_image's */
	if (img.width > 160 || img.height > 160) {
		lc_image_free(&img);
		return 0;
	}
	static lc_stripe_detector *det;
	if (!det && !(det = lc_stripe_detector_create()))
		abort();
	lc_stripe_opts o;
	lc_stripe_opts_default(&o);
	o.min_length = 10;
	o.laser_color = (int)(size % 4);
	lc_stripe_result res = { 0 };
	rc = lc_stripe_detect(det, &img, &o, &res, diag);
	if (rc == 0)
		for (size_t i = 0; i < res.n; i++) {
			const lc_stripe_point *p = &res.pts[i];
			FUZZ_ASSERT(isfinite(p->u) && isfinite(p->v) && isfinite(p->width) &&
				    isfinite(p->strength));
			FUZZ_ASSERT(p->u >= -0.5 && p->u <= img.width - 0.5 && p->v >= -0.5 &&
				    p->v <= img.height - 0.5);
		}
	lc_stripe_result_free(&res);
	lc_image_free(&img);
	return rc;
}
FUZZ_TARGET(stripe, LC_EINVAL)
