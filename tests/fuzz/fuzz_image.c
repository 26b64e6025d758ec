/* libFuzzer target: the image readers (src/image/: PGM P5 and PPM P6 8/16
 * bit, grey and RGB PNG, JPEG, chosen by the magic bytes) from memory; every
 * sample of every channel within maxval. */
#include "fuzz.h"

#include "lasercal/image.h"

static int fuzz_image(const uint8_t *data, size_t size, lc_diag *diag)
{
	lc_image img;
	int rc = lc_image_read_mem(data, size, "fuzz.img", &img, diag);
	if (rc < 0)
		return rc;
	FUZZ_ASSERT(img.width > 0 && img.height > 0 && img.width <= LC_IMAGE_MAX_SIDE &&
		    img.height <= LC_IMAGE_MAX_SIDE);
	FUZZ_ASSERT((long)img.width * img.height <= LC_IMAGE_MAX_PIXELS);
	FUZZ_ASSERT((img.bits == 8 && img.maxval <= 255) || (img.bits == 16 && img.maxval <= 65535));
	int ch = lc_image_nchannels(&img);
	FUZZ_ASSERT(ch == 1 || ch == 3);
	FUZZ_ASSERT(img.maxval >= 1 && img.stride >= (size_t)img.width * ch && img.data);
	for (int y = 0; y < img.height; y++)
		for (int x = 0; x < img.width; x++)
			for (int c = 0; c < ch; c++)
				FUZZ_ASSERT(lc_image_sample(&img, x, y, c) <= img.maxval);
	lc_image_free(&img);
	return 0;
}
FUZZ_TARGET(image, LC_EDATA)
