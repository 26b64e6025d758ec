/* The laser signal plane of a colour frame (see include/lasercal/stripe.h):
 * what the stripe detector sees instead of the colour frame.
 *
 * A coloured laser: S = 2 L - O1 - O2 (L the laser's channel, O the other
 * two), the frame's component along the laser's colour orthogonal to the
 * grey axis: white light of any level has none, so bright white surfaces,
 * lamps and edges between grey surfaces vanish, while the laser keeps
 * 2 (1 - crosstalk) of its amplitude. A white laser: S = R + G + B. With a
 * laser-off frame the difference is taken channel by channel first.
 * Samples where the laser's channel clips (any channel for white) are set
 * to the plane's maxval, which the detector treats as saturated: a white
 * core (the laser's channel clipped, the others rising through crosstalk)
 * would otherwise dip the profile in its middle. */
#pragma GCC optimize("O3")

#include <string.h>

#include "detect/detect_internal.h"

/* One row: o[x] = ((w . (I - B)) + off) >> sh, or flag where the laser's
 * channel (WHITE: any) reaches sat. T the sample type; BG 0/1. */
#define SIGNAL_ROW(T, BG)                                                                          \
	do {                                                                                       \
		const T *p = (const T *)src + (size_t)y * img->stride;                             \
		const T *q = BG ? (const T *)bsrc + (size_t)y * bg->stride : p;                    \
		for (int x = 0; x < W; x++) {                                                      \
			int r = p[3 * x], g = p[3 * x + 1], b = p[3 * x + 2];                      \
			int sat_hit = white ? (r >= sat) | (g >= sat) | (b >= sat)                 \
					    : p[3 * x + lc] >= sat;                               \
			int v;                                                                     \
			if (BG) {                                                                  \
				r -= q[3 * x];                                                     \
				g -= q[3 * x + 1];                                                 \
				b -= q[3 * x + 2];                                                 \
			}                                                                          \
			v = white ? r + g + b : 3 * (lc == 0 ? r : lc == 1 ? g : b) - (r + g + b); \
			int u = (v + off) >> sh;                                                  \
			o[x] = (uint16_t)(sat_hit ? flag : u);                                     \
		}                                                                                  \
	} while (0)

int lc_detect_signal_plane(const lc_image *img, const lc_image *bg, int color, double saturation,
			   lc_image *out, double *flag_out, lc_diag *diag)
{
	if (lc_image_nchannels(img) != 3)
		return lc_fail(diag, LC_EINVAL, "detect: the laser signal needs an RGB frame");
	if (color < LC_LASER_WHITE || color > LC_LASER_BLUE)
		return lc_fail(diag, LC_EINVAL, "detect: laser colour %d (white, red, green or blue)", color);
	int W = img->width, H = img->height, M = img->maxval;
	int white = color == LC_LASER_WHITE, lc = white ? 0 : color - 1;
	/* the range of w . (I - B): white w = (1, 1, 1), a colour (2, -1, -1) in
	 * its order (3 L - (R + G + B)) */
	int lo = white ? 0 : -2 * M, hi = white ? 3 * M : 2 * M;
	if (bg) {
		lo -= white ? 3 * M : 2 * M;
		hi += white ? 0 : 2 * M;
	}
	int off = -lo, sh = 0;
	while (((hi - lo) >> sh) > 65534)
		sh++;
	int flag = ((hi - lo) >> sh) + 1;
	if (!(out->owned && out->data && out->width == W && out->height == H && out->bits == 16 &&
	      lc_image_nchannels(out) == 1 && out->stride == (size_t)W)) {
		lc_image_free(out);
		LC_TRY(lc_image_alloc(out, W, H, 16, 0, diag));
	}
	out->maxval = flag;
	int sat = saturation > 0 ? (saturation > M ? M + 1 : (int)(saturation + 0.999999)) : M;
	const void *src = img->data, *bsrc = bg ? bg->data : NULL;
	for (int y = 0; y < H; y++) {
		uint16_t *o = (uint16_t *)out->data + (size_t)y * out->stride;
		if (img->bits == 8) {
			if (bg)
				SIGNAL_ROW(uint8_t, 1);
			else
				SIGNAL_ROW(uint8_t, 0);
		} else {
			if (bg)
				SIGNAL_ROW(uint16_t, 1);
			else
				SIGNAL_ROW(uint16_t, 0);
		}
	}
	*flag_out = flag;
	return 0;
}

int lc_laser_color_from_name(const char *name)
{
	static const char *const names[4] = { "white", "red", "green", "blue" };
	for (int i = 0; i < 4; i++)
		if (!strcmp(name, names[i]))
			return i;
	return -1;
}

const char *lc_laser_color_name(int color)
{
	static const char *const names[4] = { "white", "red", "green", "blue" };
	return color >= 0 && color < 4 ? names[color] : "?";
}
