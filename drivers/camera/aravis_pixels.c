/* Pixel formats of the aravis camera driver and their conversion (see
 * aravis_pixels.h). */
#include "aravis_pixels.h"

#include <string.h>

/* Colour (0 R, 1 G, 2 B) of pixel (x, y) of each 2x2 cell, read row by row. */
enum { RGGB, GRBG, GBRG, BGGR };
static const uint8_t cell[4][4] = {
	[RGGB] = { 0, 1, 1, 2 },
	[GRBG] = { 1, 0, 2, 1 },
	[GBRG] = { 1, 2, 0, 1 },
	[BGGR] = { 2, 1, 1, 0 },
};

#define MONO(n, c, b, m) { n, NULL, c, LC_ARV_MONO, (b) > 8 ? 2 : 1, (b) > 8 ? 16 : 8, m, 0 }
#define BAYER(n, c, b, m, p) { n, NULL, c, LC_ARV_BAYER, (b) > 8 ? 2 : 1, (b) > 8 ? 16 : 8, m, p }
static const lc_arv_format formats[] = {
	MONO("Mono8", 0x01080001u, 8, 255),
	MONO("Mono10", 0x01100003u, 10, 1023),
	MONO("Mono12", 0x01100005u, 12, 4095),
	MONO("Mono16", 0x01100007u, 16, 65535),
	BAYER("BayerRG8", 0x01080009u, 8, 255, RGGB),
	BAYER("BayerGR8", 0x01080008u, 8, 255, GRBG),
	BAYER("BayerGB8", 0x0108000au, 8, 255, GBRG),
	BAYER("BayerBG8", 0x0108000bu, 8, 255, BGGR),
	BAYER("BayerRG10", 0x0110000du, 10, 1023, RGGB),
	BAYER("BayerGR10", 0x0110000cu, 10, 1023, GRBG),
	BAYER("BayerGB10", 0x0110000eu, 10, 1023, GBRG),
	BAYER("BayerBG10", 0x0110000fu, 10, 1023, BGGR),
	BAYER("BayerRG12", 0x01100011u, 12, 4095, RGGB),
	BAYER("BayerGR12", 0x01100010u, 12, 4095, GRBG),
	BAYER("BayerGB12", 0x01100012u, 12, 4095, GBRG),
	BAYER("BayerBG12", 0x01100013u, 12, 4095, BGGR),
	BAYER("BayerRG16", 0x0110002fu, 16, 65535, RGGB),
	BAYER("BayerGR16", 0x0110002eu, 16, 65535, GRBG),
	BAYER("BayerGB16", 0x01100030u, 16, 65535, GBRG),
	BAYER("BayerBG16", 0x01100031u, 16, 65535, BGGR),
	{ "RGB8", "RGB8Packed", 0x02180014u, LC_ARV_RGB, 3, 8, 255, 0 },
	{ "BGR8", "BGR8Packed", 0x02180015u, LC_ARV_BGR, 3, 8, 255, 0 },
};
#define N_FORMATS (sizeof formats / sizeof formats[0])

const lc_arv_format *lc_arv_format_by_name(const char *name)
{
	for (size_t i = 0; name && i < N_FORMATS; i++)
		if (!strcmp(formats[i].name, name) || (formats[i].alias && !strcmp(formats[i].alias, name)))
			return &formats[i];
	return NULL;
}

const lc_arv_format *lc_arv_format_by_code(uint32_t code)
{
	for (size_t i = 0; i < N_FORMATS; i++)
		if (formats[i].code == code)
			return &formats[i];
	return NULL;
}

const char *lc_arv_format_names(void)
{
	return "Mono8, Mono10, Mono12, Mono16, Bayer{RG,GR,GB,BG}{8,10,12,16}, RGB8, BGR8";
}

/* Sample of row r at x (8 or 16 bits little-endian, clamped to maxval). */
static inline unsigned sample(const uint8_t *r, int x, int two, unsigned maxval)
{
	if (!two)
		return r[x];
	unsigned v = (unsigned)r[2 * x] | (unsigned)r[2 * x + 1] << 8;
	return v > maxval ? maxval : v;
}

static inline void put(lc_image *dst, int x, int y, unsigned v)
{
	if (dst->bits == 8)
		((uint8_t *)dst->data)[(size_t)y * dst->stride + (size_t)x] = (uint8_t)v;
	else
		((uint16_t *)dst->data)[(size_t)y * dst->stride + (size_t)x] = (uint16_t)v;
}

/* Rec. 601 luma of quarter-unit colour sums, rounded. */
static inline unsigned luma4(unsigned long r4, unsigned long g4, unsigned long b4)
{
	return (unsigned)((299 * r4 + 587 * g4 + 114 * b4 + 2000) / 4000);
}

/* Bilinear demosaic, then luma: at a red or blue site the green is the mean
 * of the four edge neighbours and the other colour of the four diagonal
 * ones; at a green site each of the others is the mean of its two
 * neighbours (along the row or the column). Borders mirrored (index -1 is
 * index 1: the same colour). */
static void bayer_luma(const lc_arv_format *f, const uint8_t *src, size_t row_bytes, lc_image *dst)
{
	int w = dst->width, h = dst->height, two = f->bytes_per_pixel == 2;
	unsigned mx = (unsigned)f->maxval;
	const uint8_t *pat = cell[f->bayer & 3];
	for (int y = 0; y < h; y++) {
		const uint8_t *up = src + (size_t)(y > 0 ? y - 1 : 1) * row_bytes;
		const uint8_t *row = src + (size_t)y * row_bytes;
		const uint8_t *dn = src + (size_t)(y + 1 < h ? y + 1 : h - 2) * row_bytes;
		for (int x = 0; x < w; x++) {
			int xl = x > 0 ? x - 1 : 1, xr = x + 1 < w ? x + 1 : w - 2;
			unsigned c = pat[((y & 1) << 1) | (x & 1)];
			unsigned long own = 4ul * sample(row, x, two, mx);
			unsigned long horiz = 2ul * (sample(row, xl, two, mx) + sample(row, xr, two, mx));
			unsigned long vert = 2ul * (sample(up, x, two, mx) + sample(dn, x, two, mx));
			unsigned long rgb[3];
			if (c == 1) {
				unsigned hc = pat[((y & 1) << 1) | ((x + 1) & 1)]; /* the row's other colour */
				rgb[1] = own;
				rgb[hc] = horiz;
				rgb[2 - hc] = vert;
			} else {
				unsigned long diag = (unsigned long)sample(up, xl, two, mx) + sample(up, xr, two, mx) +
						     sample(dn, xl, two, mx) + sample(dn, xr, two, mx);
				rgb[c] = own;
				rgb[1] = (horiz + vert) / 2;
				rgb[2 - c] = diag;
			}
			put(dst, x, y, luma4(rgb[0], rgb[1], rgb[2]));
		}
	}
}

void lc_arv_convert(const lc_arv_format *f, const uint8_t *src, size_t row_bytes, lc_image *dst)
{
	int w = dst->width, h = dst->height;
	if (f->kind == LC_ARV_BAYER) {
		bayer_luma(f, src, row_bytes, dst);
		return;
	}
	for (int y = 0; y < h; y++) {
		const uint8_t *s = src + (size_t)y * row_bytes;
		if (f->kind == LC_ARV_RGB || f->kind == LC_ARV_BGR) {
			int r = f->kind == LC_ARV_RGB ? 0 : 2;
			for (int x = 0; x < w; x++)
				put(dst, x, y, luma4(4ul * s[3 * x + r], 4ul * s[3 * x + 1], 4ul * s[3 * x + 2 - r]));
		} else if (f->bytes_per_pixel == 1) {
			memcpy((uint8_t *)dst->data + (size_t)y * dst->stride, s, (size_t)w);
		} else {
			for (int x = 0; x < w; x++)
				put(dst, x, y, sample(s, x, 1, (unsigned)f->maxval));
		}
	}
}
