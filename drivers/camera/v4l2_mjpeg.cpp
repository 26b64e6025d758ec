// Motion-JPEG / JPEG frames of the v4l2 camera driver (see v4l2_mjpeg.h).
#include "v4l2_mjpeg.h"

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "lasercal/common.h"

namespace {

int fail(char *why, size_t n, const char *fmt, int a = 0, int b = 0, int c = 0, int d = 0)
{
	if (why && n)
		std::snprintf(why, n, fmt, a, b, c, d);
	return LC_EDATA;
}

} // namespace

extern "C" int lc_v4l2_mjpeg_decode(const uint8_t *data, size_t len, uint8_t *out, size_t stride,
				    int width, int height, char *why, size_t why_len)
{
	if (why && why_len)
		why[0] = 0;
	if (len < 4 || data[0] != 0xff || data[1] != 0xd8)
		return fail(why, why_len, "not a JPEG (no SOI marker)");
	// Drivers pad bytesused with zeros; a frame cut short (USB packet loss)
	// has no EOI, and libjpeg would fill the missing rows with grey and only
	// warn.
	size_t end = len;
	while (end > 4 && data[end - 1] == 0)
		end--;
	if (data[end - 2] != 0xff || data[end - 1] != 0xd9)
		return fail(why, why_len, "truncated JPEG (no EOI marker)");
	try {
		// Not decoded in place (imdecode's dst form): when no decoder takes the
		// bytes it returns dst untouched, which is indistinguishable from a
		// frame; the copy costs a few percent of the decoding.
		const cv::Mat buf(1, (int)end, CV_8UC1, const_cast<uint8_t *>(data));
		cv::Mat got = cv::imdecode(buf, cv::IMREAD_GRAYSCALE | cv::IMREAD_IGNORE_ORIENTATION);
		if (got.empty())
			return fail(why, why_len, "undecodable JPEG");
		if (got.cols != width || got.rows != height || got.type() != CV_8UC1)
			return fail(why, why_len, "the JPEG is %dx%d, the negotiated size %dx%d", got.cols, got.rows,
				    width, height);
		got.copyTo(cv::Mat(height, width, CV_8UC1, out, stride));
		return 0;
	} catch (const std::exception &e) {
		if (why && why_len)
			std::snprintf(why, why_len, "undecodable JPEG (%s)", e.what());
		return LC_EDATA;
	} catch (...) {
		return fail(why, why_len, "undecodable JPEG");
	}
}

extern "C" int lc_v4l2_jpeg_encode(const uint8_t *img, size_t stride, int width, int height, int quality,
				   uint8_t **out, size_t *len)
{
	*out = nullptr;
	*len = 0;
	try {
		const cv::Mat m(height, width, CV_8UC1, const_cast<uint8_t *>(img), stride);
		std::vector<uchar> bytes;
		if (!cv::imencode(".jpg", m, bytes, { cv::IMWRITE_JPEG_QUALITY, quality }))
			return LC_EINTERNAL;
		*out = static_cast<uint8_t *>(std::malloc(bytes.size()));
		if (!*out)
			return LC_ENOMEM;
		std::memcpy(*out, bytes.data(), bytes.size());
		*len = bytes.size();
		return 0;
	} catch (...) {
		return LC_EINTERNAL;
	}
}
