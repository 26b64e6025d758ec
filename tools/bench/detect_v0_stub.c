/* The baseline of bench_detect when git cannot give the detector issue 16
 * started from (mk/detect.mk): no baseline, said so in the output. Compiled
 * with the same symbol renaming as the real baseline. */
#include "lasercal/stripe.h"

struct lc_stripe_detector {
	int unused;
};

lc_stripe_detector *lc_stripe_detector_create(void)
{
	return NULL;
}

void lc_stripe_detector_free(lc_stripe_detector *d)
{
	(void)d;
}

int lc_stripe_detect(lc_stripe_detector *d, const lc_image *img, const lc_stripe_opts *opts,
		     lc_stripe_result *res, lc_diag *diag)
{
	(void)d;
	(void)img;
	(void)opts;
	(void)res;
	return lc_fail(diag, LC_EINTERNAL, "no baseline detector (git history unavailable)");
}

int lc_detect_v0_available(void)
{
	return 0;
}
