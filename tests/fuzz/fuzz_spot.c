/* libFuzzer target: the spot detector (src/detect/spot.c) on arbitrary small
 * images. The input is an image file (as fuzz_image reads it); images larger
 * than 160 x 160 are skipped to keep the executions fast; a colour image is
 * detected with the laser colour its size picks, and a grey one with the
 * input's first half-size rectangle as the region of interest when the size
 * is odd. A spot found must be finite, inside the image, with positive width
 * and strength; no spot means neither. */
#include "fuzz.h"

#include <math.h>

#include "lasercal/image.h"
#include "lasercal/spot.h"

static int fuzz_spot(const uint8_t *data, size_t size, lc_diag *diag)
{
	lc_image img;
	int rc = lc_image_read_mem(data, size, "fuzz.img", &img, diag);
	if (rc < 0)
		return 0; /* the reader's findings are fuzz_image's */
	if (img.width > 160 || img.height > 160) {
		lc_image_free(&img);
		return 0;
	}
	lc_spot_opts o;
	lc_spot_opts_default(&o);
	o.laser_color = (int)(size % 4);
	if (size % 2) {
		o.roi[0] = img.width / 4.0;
		o.roi[1] = img.height / 4.0;
		o.roi[2] = img.width / 2.0 + 1;
		o.roi[3] = img.height / 2.0 + 1;
	}
	lc_spot_result res;
	rc = lc_spot_detect(&img, &o, &res, diag);
	if (rc == 0 && res.found) {
		FUZZ_ASSERT(isfinite(res.u) && isfinite(res.v) && isfinite(res.width) && isfinite(res.strength));
		FUZZ_ASSERT(res.u >= -0.5 && res.u <= img.width - 0.5 && res.v >= -0.5 && res.v <= img.height - 0.5);
		FUZZ_ASSERT(res.width > 0 && res.strength > 0 && res.pixels > 0);
	}
	if (rc == 0 && !res.found)
		FUZZ_ASSERT(!res.ambiguous);
	lc_image_free(&img);
	return rc;
}
FUZZ_TARGET(spot, LC_EINVAL)
