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

/* One row, 8-bit samples (the common case, vectorised: AVX2 where the CPU
 * has it, chosen at load time): o[x] = w . (p - q) + off, or flag where the
 * laser's channel (white: any channel) reaches sat. One function per colour
 * and with / without the laser-off row q. */
#define ROW8(NAME, BG, V, HIT)                                                                       \
	__attribute__((target_clones("avx2", "default"))) static void NAME(                             \
		const uint8_t *restrict p, const uint8_t *restrict q, uint16_t *restrict o, int W, int sat, \
		int off, int flag)                                                                    \
	{                                                                                             \
		for (int x = 0; x < W; x++) {                                                         \
			int r = p[3 * x], g = p[3 * x + 1], b = p[3 * x + 2];                         \
			int hit = HIT;                                                                \
			if (BG) {                                                                     \
				r -= q[3 * x];                                                        \
				g -= q[3 * x + 1];                                                    \
				b -= q[3 * x + 2];                                                    \
			}                                                                             \
			o[x] = (uint16_t)(hit ? flag : (V) + off);                                    \
		}                                                                                     \
	}
ROW8(row8_white, 0, r + g + b, (r >= sat) | (g >= sat) | (b >= sat))
ROW8(row8_red, 0, 2 * r - g - b, r >= sat)
ROW8(row8_green, 0, 2 * g - r - b, g >= sat)
ROW8(row8_blue, 0, 2 * b - r - g, b >= sat)
ROW8(row8_white_bg, 1, r + g + b, (r >= sat) | (g >= sat) | (b >= sat))
ROW8(row8_red_bg, 1, 2 * r - g - b, r >= sat)
ROW8(row8_green_bg, 1, 2 * g - r - b, g >= sat)
ROW8(row8_blue_bg, 1, 2 * b - r - g, b >= sat)

typedef void (*row8_fn)(const uint8_t *restrict, const uint8_t *restrict, uint16_t *restrict, int, int, int, int);
static const row8_fn rows8[2][4] = {
	{ row8_white, row8_red, row8_green, row8_blue },
	{ row8_white_bg, row8_red_bg, row8_green_bg, row8_blue_bg },
};

/* One row of 16-bit samples (scalar): as ROW8, then >> sh to fit 16 bits. */
static void row16(const uint16_t *p, const uint16_t *q, uint16_t *o, int W, int white, int lc, int sat, int off,
		  int sh, int flag)
{
	for (int x = 0; x < W; x++) {
		int c[3] = { p[3 * x], p[3 * x + 1], p[3 * x + 2] };
		int hit = white ? (c[0] >= sat) | (c[1] >= sat) | (c[2] >= sat) : c[lc] >= sat;
		if (q)
			for (int k = 0; k < 3; k++)
				c[k] -= q[3 * x + k];
		int v = white ? c[0] + c[1] + c[2] : 3 * c[lc] - (c[0] + c[1] + c[2]);
		o[x] = (uint16_t)(hit ? flag : (v + off) >> sh);
	}
}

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
	for (int y = 0; y < H; y++) {
		uint16_t *o = (uint16_t *)out->data + (size_t)y * out->stride;
		if (img->bits == 8) {
			const uint8_t *p = lc_image_row8(img, y), *q = bg ? lc_image_row8(bg, y) : p;
			rows8[bg != NULL][color](p, q, o, W, sat, off, flag);
		} else {
			row16(lc_image_row16(img, y), bg ? lc_image_row16(bg, y) : NULL, o, W, white, lc, sat, off, sh,
			      flag);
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
