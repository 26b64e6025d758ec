/* Motion-JPEG / JPEG frames of the v4l2 camera driver (see v4l2_mjpeg.h). */
#include "v4l2_mjpeg.h"

#include <stdio.h>

#include "lasercal/common.h"
#include "lasercal/image.h"

int lc_v4l2_mjpeg_decode(const uint8_t *data, size_t len, uint8_t *out, size_t stride, int width, int height,
			 char *why, size_t why_len)
{
	if (why && why_len)
		why[0] = 0;
	char none[1];
	if (!why || !why_len) {
		why = none;
		why_len = sizeof none;
	}
	if (len < 4 || data[0] != 0xff || data[1] != 0xd8) {
		snprintf(why, why_len, "not a JPEG (no SOI marker)");
		return LC_EDATA;
	}
	/* Drivers pad bytesused with zeros; a frame cut short (USB packet loss)
	 * has no EOI, and libjpeg would fill the missing rows with grey and only
	 * warn. */
	size_t end = len;
	while (end > 4 && data[end - 1] == 0)
		end--;
	if (data[end - 2] != 0xff || data[end - 1] != 0xd9) {
		snprintf(why, why_len, "truncated JPEG (no EOI marker)");
		return LC_EDATA;
	}
	return lc_image_decode_jpeg_grey_into(data, end, out, stride, width, height, why, why_len);
}

int lc_v4l2_jpeg_encode(const uint8_t *img, size_t stride, int width, int height, int quality, uint8_t **out,
			size_t *len)
{
	*out = NULL;
	*len = 0;
	lc_image view;
	if (lc_image_wrap(&view, (void *)img, width, height, stride, 8, 0, NULL) < 0)
		return LC_EINTERNAL;
	int rc = lc_image_encode_jpeg(&view, quality, out, len, NULL);
	return rc == LC_ENOMEM ? LC_ENOMEM : rc < 0 ? LC_EINTERNAL : 0;
}
