/* Pixel formats of the aravis camera driver (GenICam PFNC names and codes)
 * and their conversion to an lc_image: Mono8 as is; Mono10/12/16 to 16-bit
 * images whose largest value is 1023/4095/65535; Bayer mosaics (8, 10, 12,
 * 16 bits) and RGB8/BGR8 to their luma (Rec. 601 weights) of the same depth,
 * the Bayer mosaic demosaiced bilinearly first so that the luma keeps the
 * full resolution (a stripe centre must not move by the colour pattern). */
#ifndef LASERCAL_ARAVIS_PIXELS_H
#define LASERCAL_ARAVIS_PIXELS_H

#include <stddef.h>
#include <stdint.h>

#include "lasercal/image.h"

#ifdef __cplusplus
extern "C" {
#endif

enum lc_arv_pixel_kind { LC_ARV_MONO, LC_ARV_BAYER, LC_ARV_RGB, LC_ARV_BGR };

typedef struct lc_arv_format {
	const char *name;   /* the PixelFormat entry as SFNC names it */
	const char *alias;  /* an older name some cameras use, or NULL */
	uint32_t code;      /* PFNC */
	int kind;           /* lc_arv_pixel_kind */
	int bytes_per_pixel;
	int bits, maxval;   /* of the lc_image delivered */
	int bayer;          /* LC_ARV_BAYER: top-left 2x2 cell, "RGGB" = 0 .. (aravis_pixels.c) */
} lc_arv_format;

/* NULL when the driver does not handle the format (packed 10/12-bit, YUV, ...). */
const lc_arv_format *lc_arv_format_by_name(const char *name);
const lc_arv_format *lc_arv_format_by_code(uint32_t code);
/* For messages: "Mono8, Mono10, ...". */
const char *lc_arv_format_names(void);

/* One frame of format f (rows of row_bytes, w >= 2, h >= 2 for Bayer) into
 * dst, already allocated as w x h with f->bits and f->maxval. */
void lc_arv_convert(const lc_arv_format *f, const uint8_t *src, size_t row_bytes, lc_image *dst);

#ifdef __cplusplus
}
#endif
#endif
