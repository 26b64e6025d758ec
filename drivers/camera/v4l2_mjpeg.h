/* Motion-JPEG / JPEG frames of the v4l2 camera driver, through libjpeg
 * (v4l2_mjpeg.c, src/image/jpeg.c). */
#ifndef LASERCAL_V4L2_MJPEG_H
#define LASERCAL_V4L2_MJPEG_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Decode the len bytes of one JPEG frame to 8-bit grey into out (width x
 * height samples, stride bytes per row). 0, or LC_EDATA with the reason in
 * why (no SOI marker, truncated: no EOI marker before the trailing zero
 * padding, undecodable, decoded to another size than width x height).
 * Corruption inside the entropy-coded data that libjpeg only warns about
 * decodes to a damaged image, as webcams' MJPEG often needs. */
int lc_v4l2_mjpeg_decode(const uint8_t *data, size_t len, uint8_t *out, size_t stride, int width,
			 int height, char *why, size_t why_len);

/* Encode an 8-bit grey image (stride bytes per row) as a baseline JPEG of
 * the given quality (1..100): for the unit tests and the capture bench.
 * *out is malloc'ed. 0, LC_ENOMEM, or LC_EINTERNAL if libjpeg fails. */
int lc_v4l2_jpeg_encode(const uint8_t *img, size_t stride, int width, int height, int quality,
			uint8_t **out, size_t *len);

#ifdef __cplusplus
}
#endif
#endif
