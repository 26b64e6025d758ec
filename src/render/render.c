/* Laser stripe renderer with exact ground truth (see include/lasercal/render.h). */
#include "lasercal/render.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* ---------- random numbers ---------- */

void lc_render_rng_seed(lc_render_rng *r, uint64_t seed)
{
	r->s = seed ^ 0x9e3779b97f4a7c15ULL;
	r->has_spare = 0;
	r->spare = 0;
}

static uint64_t rng_next(lc_render_rng *r)
{
	uint64_t z = (r->s += 0x9e3779b97f4a7c15ULL);
	z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
	z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
	return z ^ (z >> 31);
}

double lc_render_rng_uniform(lc_render_rng *r)
{
	return (double)(rng_next(r) >> 11) * (1.0 / 9007199254740992.0);
}

double lc_render_rng_gauss(lc_render_rng *r)
{
	if (r->has_spare) {
		r->has_spare = 0;
		return r->spare;
	}
	double u1 = 1.0 - lc_render_rng_uniform(r); /* (0, 1] */
	double u2 = lc_render_rng_uniform(r);
	double m = sqrt(-2.0 * log(u1));
	r->spare = m * sin(2 * M_PI * u2);
	r->has_spare = 1;
	return m * cos(2 * M_PI * u2);
}

/* ---------- polylines ---------- */

void lc_polyline_free(lc_polyline *pl)
{
	free(pl->pts);
	memset(pl, 0, sizeof *pl);
}

int lc_polyline_push(lc_polyline *pl, double x, double y)
{
	if (pl->n == pl->cap) {
		size_t cap = pl->cap ? 2 * pl->cap : 64;
		double *p = realloc(pl->pts, cap * 2 * sizeof *p);
		if (!p)
			return LC_ENOMEM;
		pl->pts = p;
		pl->cap = cap;
	}
	pl->pts[2 * pl->n] = x;
	pl->pts[2 * pl->n + 1] = y;
	pl->n++;
	return 0;
}

/* Clip segment a-b to the box (Liang-Barsky); returns the clipped length. */
static double clip_len(double ax, double ay, double bx, double by, double x0, double y0, double x1,
		       double y1)
{
	double dx = bx - ax, dy = by - ay, t0 = 0, t1 = 1;
	double p[4] = { -dx, dx, -dy, dy }, q[4] = { ax - x0, x1 - ax, ay - y0, y1 - ay };
	for (int i = 0; i < 4; i++) {
		if (p[i] == 0) {
			if (q[i] < 0)
				return 0;
			continue;
		}
		double t = q[i] / p[i];
		if (p[i] < 0) {
			if (t > t1)
				return 0;
			if (t > t0)
				t0 = t;
		} else {
			if (t < t0)
				return 0;
			if (t < t1)
				t1 = t;
		}
	}
	return (t1 - t0) * hypot(dx, dy);
}

double lc_polyline_length_in(const lc_polyline *pl, double x0, double y0, double x1, double y1)
{
	double len = 0;
	for (size_t i = 0; i + 1 < pl->n; i++)
		len += clip_len(pl->pts[2 * i], pl->pts[2 * i + 1], pl->pts[2 * i + 2],
				pl->pts[2 * i + 3], x0, y0, x1, y1);
	return len;
}

double lc_polyline_distance(const lc_polyline *pl, double x, double y, double *signed_d)
{
	double best = DBL_MAX, sgn = 1;
	if (pl->n == 1) {
		best = hypot(x - pl->pts[0], y - pl->pts[1]);
	}
	for (size_t i = 0; i + 1 < pl->n; i++) {
		double ax = pl->pts[2 * i], ay = pl->pts[2 * i + 1];
		double dx = pl->pts[2 * i + 2] - ax, dy = pl->pts[2 * i + 3] - ay;
		double l2 = dx * dx + dy * dy;
		double t = l2 > 0 ? ((x - ax) * dx + (y - ay) * dy) / l2 : 0;
		t = t < 0 ? 0 : t > 1 ? 1 : t;
		double ex = x - (ax + t * dx), ey = y - (ay + t * dy);
		double d = hypot(ex, ey);
		if (d < best) {
			best = d;
			/* left of the direction in an x-right, y-down frame */
			sgn = (dx * ey - dy * ex) < 0 ? 1 : -1;
		}
	}
	if (signed_d)
		*signed_d = sgn * best;
	return best;
}

int lc_render_line(lc_polyline *pl, int width, int height, double cx, double cy, double angle_deg)
{
	double a = angle_deg * M_PI / 180, L = 2.0 * (width + height);
	pl->n = 0;
	LC_TRY(lc_polyline_push(pl, cx - L * cos(a), cy - L * sin(a)));
	LC_TRY(lc_polyline_push(pl, cx + L * cos(a), cy + L * sin(a)));
	return 0;
}

int lc_render_camera_line(lc_polyline *pl, const lc_camera *cam, const double p0[3],
			  const double dir[3], double step_px, double margin_px)
{
	pl->n = 0;
	if (!(p0[2] > 1e-9))
		return LC_EINVAL;
	if (step_px <= 0)
		step_px = 1;
	/* The image region in the undistorted normalised plane (bounding box of
	 * the undistorted image border, grown by the margin). */
	double xmin = DBL_MAX, xmax = -DBL_MAX, ymin = DBL_MAX, ymax = -DBL_MAX;
	double W = cam->width, H = cam->height, m = margin_px;
	for (int side = 0; side < 4; side++)
		for (int k = 0; k <= 64; k++) {
			double t = k / 64.0, u, v;
			switch (side) {
			case 0: u = -m + t * (W + 2 * m); v = -m; break;
			case 1: u = -m + t * (W + 2 * m); v = H + m; break;
			case 2: u = -m; v = -m + t * (H + 2 * m); break;
			default: u = W + m; v = -m + t * (H + 2 * m); break;
			}
			double xu[2];
			lc_camera_undistort(cam, u, v, xu);
			xmin = fmin(xmin, xu[0]);
			xmax = fmax(xmax, xu[0]);
			ymin = fmin(ymin, xu[1]);
			ymax = fmax(ymax, xu[1]);
		}
	double q0[2] = { p0[0] / p0[2], p0[1] / p0[2] };
	double h = 0.01 * sqrt(p0[0] * p0[0] + p0[1] * p0[1] + p0[2] * p0[2]);
	double dn = sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
	if (!(dn > 0))
		return LC_EINVAL;
	if (dir[2] < 0)
		h = fmin(h, 0.5 * p0[2] / (-dir[2] / dn));
	double p1[3];
	for (int i = 0; i < 3; i++)
		p1[i] = p0[i] + h * dir[i] / dn;
	double e[2] = { p1[0] / p1[2] - q0[0], p1[1] / p1[2] - q0[1] };
	double el = hypot(e[0], e[1]);
	if (!(el > 1e-15))
		return LC_EDEGENERATE; /* the line points at the camera */
	e[0] /= el;
	e[1] /= el;
	/* t range of q0 + t e inside the box */
	double t0 = -DBL_MAX, t1 = DBL_MAX;
	double lo[2] = { xmin, ymin }, hi[2] = { xmax, ymax };
	for (int i = 0; i < 2; i++) {
		if (fabs(e[i]) < 1e-15) {
			if (q0[i] < lo[i] || q0[i] > hi[i])
				return LC_EDEGENERATE;
			continue;
		}
		double a = (lo[i] - q0[i]) / e[i], b = (hi[i] - q0[i]) / e[i];
		if (a > b) {
			double tmp = a;
			a = b;
			b = tmp;
		}
		t0 = fmax(t0, a);
		t1 = fmin(t1, b);
	}
	if (!(t1 > t0))
		return LC_EDEGENERATE;
	double f = fmax(fabs(cam->fu), fabs(cam->fv));
	double dt = 0.5 * step_px / f;
	double lastu = 0, lastv = 0;
	for (double t = t0; t <= t1 + 0.5 * dt; t += dt) {
		double q[2] = { q0[0] + t * e[0], q0[1] + t * e[1] };
		/* the 3D point of the line seen at q: least squares in s */
		double a0 = p0[0] - q[0] * p0[2], a1 = p0[1] - q[1] * p0[2];
		double b0 = dir[0] - q[0] * dir[2], b1 = dir[1] - q[1] * dir[2];
		double bb = b0 * b0 + b1 * b1;
		double s = bb > 0 ? -(a0 * b0 + a1 * b1) / bb : 0;
		if (!(p0[2] + s * dir[2] > 1e-9))
			continue;
		double uv[2];
		if (lc_camera_distort(cam, q, uv) < 0)
			continue;
		if (uv[0] < -m || uv[0] > W + m || uv[1] < -m || uv[1] > H + m)
			continue;
		if (pl->n > 0 && hypot(uv[0] - lastu, uv[1] - lastv) < 0.9 * step_px && t + dt <= t1)
			continue;
		LC_TRY(lc_polyline_push(pl, uv[0], uv[1]));
		lastu = uv[0];
		lastv = uv[1];
	}
	return pl->n >= 2 ? 0 : LC_EDEGENERATE;
}

int lc_render_base_line(lc_polyline *pl, const lc_cell *cell, const double p0[3],
			const double dir[3], double step_px, double margin_px)
{
	const lc_rigid *T = &cell->camera_in_base;
	double d[3] = { p0[0] - T->t[0], p0[1] - T->t[1], p0[2] - T->t[2] }, pc[3], dc[3];
	lc_mat3_apply_t(T->R, d, pc);
	lc_mat3_apply_t(T->R, dir, dc);
	if (!(pc[2] > 1e-9)) {
		/* move p0 along the line to a point in front of the camera */
		if (fabs(dc[2]) < 1e-12)
			return LC_EDEGENERATE;
		double s = (1.0 - pc[2]) / dc[2];
		for (int i = 0; i < 3; i++)
			pc[i] += s * dc[i];
	}
	return lc_render_camera_line(pl, &cell->camera, pc, dc, step_px, margin_px);
}

/* ---------- canvas ---------- */

int lc_canvas_init(lc_canvas *cv, int width, int height, lc_diag *diag)
{
	memset(cv, 0, sizeof *cv);
	if (width <= 0 || height <= 0 || (long)width * height > LC_IMAGE_MAX_PIXELS)
		return lc_fail(diag, LC_EINVAL, "canvas size %dx%d", width, height);
	size_t n = (size_t)width * height;
	cv->bg = calloc(n, sizeof(float));
	cv->laser = calloc(n, sizeof(float));
	if (!cv->bg || !cv->laser) {
		lc_canvas_free(cv);
		return lc_fail(diag, LC_ENOMEM, "out of memory for a %dx%d canvas", width, height);
	}
	cv->width = width;
	cv->height = height;
	return 0;
}

void lc_canvas_free(lc_canvas *cv)
{
	free(cv->bg);
	free(cv->laser);
	memset(cv, 0, sizeof *cv);
}

void lc_canvas_clear(lc_canvas *cv)
{
	memset(cv->bg, 0, (size_t)cv->width * cv->height * sizeof(float));
	memset(cv->laser, 0, (size_t)cv->width * cv->height * sizeof(float));
}

void lc_canvas_background(lc_canvas *cv, double level, double gx, double gy)
{
	for (int y = 0; y < cv->height; y++)
		for (int x = 0; x < cv->width; x++)
			cv->bg[(size_t)y * cv->width + x] =
				(float)(level + gx * (x - 0.5 * cv->width) + gy * (y - 0.5 * cv->height));
}

void lc_canvas_stripe(lc_canvas *cv, const lc_polyline *pl, double sigma, double amplitude)
{
	int W = cv->width, H = cv->height;
	double R = 7.5 * sigma, R2 = R * R;
	double *d2 = malloc((size_t)W * H * sizeof *d2);
	if (!d2 || pl->n < 1) {
		free(d2);
		return;
	}
	for (size_t i = 0; i < (size_t)W * H; i++)
		d2[i] = DBL_MAX;
	size_t nseg = pl->n > 1 ? pl->n - 1 : 1;
	for (size_t s = 0; s < nseg; s++) {
		double ax = pl->pts[2 * s], ay = pl->pts[2 * s + 1];
		double bx = pl->n > 1 ? pl->pts[2 * s + 2] : ax, by = pl->n > 1 ? pl->pts[2 * s + 3] : ay;
		double dx = bx - ax, dy = by - ay, l2 = dx * dx + dy * dy;
		int x0 = (int)floor(fmax(fmin(ax, bx) - R, 0)), x1 = (int)ceil(fmin(fmax(ax, bx) + R, W - 1));
		int y0 = (int)floor(fmax(fmin(ay, by) - R, 0)), y1 = (int)ceil(fmin(fmax(ay, by) + R, H - 1));
		if (x0 > x1 || y0 > y1)
			continue;
		double L = sqrt(l2);
		double nx = L > 0 ? -dy / L : 0, ny = L > 0 ? dx / L : 0;
		for (int y = y0; y <= y1; y++) {
			/* for long segments restrict x to the band |n.(p-a)| <= R */
			int xa = x0, xb = x1;
			if (L > 0 && fabs(nx) > 1e-3) {
				double xc = ax - (ny * (y - ay)) / nx; /* where n.(p-a) = 0 */
				double hw = R / fabs(nx);
				xa = (int)fmax(x0, floor(xc - hw));
				xb = (int)fmin(x1, ceil(xc + hw));
			}
			for (int x = xa; x <= xb; x++) {
				double ex = x - ax, ey = y - ay;
				double t = l2 > 0 ? (ex * dx + ey * dy) / l2 : 0;
				t = t < 0 ? 0 : t > 1 ? 1 : t;
				double fx = ex - t * dx, fy = ey - t * dy;
				double dd = fx * fx + fy * fy;
				size_t k = (size_t)y * W + x;
				if (dd < R2 && dd < d2[k])
					d2[k] = dd;
			}
		}
	}
	double inv = -1.0 / (2 * sigma * sigma);
	for (size_t k = 0; k < (size_t)W * H; k++)
		if (d2[k] != DBL_MAX)
			cv->laser[k] += (float)(amplitude * exp(d2[k] * inv));
	free(d2);
}

void lc_canvas_blob(lc_canvas *cv, double bx, double by, double sigma, double amplitude)
{
	double R = 6 * sigma, inv = -1.0 / (2 * sigma * sigma);
	int x0 = (int)fmax(0, floor(bx - R)), x1 = (int)fmin(cv->width - 1, ceil(bx + R));
	int y0 = (int)fmax(0, floor(by - R)), y1 = (int)fmin(cv->height - 1, ceil(by + R));
	for (int y = y0; y <= y1; y++)
		for (int x = x0; x <= x1; x++) {
			double dx = x - bx, dy = y - by;
			cv->bg[(size_t)y * cv->width + x] += (float)(amplitude * exp((dx * dx + dy * dy) * inv));
		}
}

void lc_canvas_occlude(lc_canvas *cv, double x0, double y0, double x1, double y1, double level)
{
	for (int y = (int)fmax(0, ceil(y0)); y <= (int)fmin(cv->height - 1, floor(y1)); y++)
		for (int x = (int)fmax(0, ceil(x0)); x <= (int)fmin(cv->width - 1, floor(x1)); x++) {
			size_t k = (size_t)y * cv->width + x;
			cv->bg[k] = (float)level;
			cv->laser[k] = 0;
		}
}

void lc_canvas_edge(lc_canvas *cv, double cx, double cy, double angle_deg, double step, double blur)
{
	double a = angle_deg * M_PI / 180, nx = sin(a), ny = -cos(a); /* the left normal */
	double inv = blur > 0 ? 1 / (blur * M_SQRT2) : 0;
	for (int y = 0; y < cv->height; y++)
		for (int x = 0; x < cv->width; x++) {
			double d = (x - cx) * nx + (y - cy) * ny; /* > 0: left of the line */
			double f = blur > 0 ? 0.5 * (1 + erf(d * inv)) : d > 0 ? 1 : d == 0 ? 0.5 : 0;
			cv->bg[(size_t)y * cv->width + x] += (float)(step * f);
		}
}

void lc_canvas_surround(lc_canvas *cv, double x0, double y0, double x1, double y1, double gain)
{
	for (int y = 0; y < cv->height; y++)
		for (int x = 0; x < cv->width; x++) {
			if (x >= x0 && x <= x1 && y >= y0 && y <= y1)
				continue;
			size_t k = (size_t)y * cv->width + x;
			cv->bg[k] *= (float)gain;
			cv->laser[k] *= (float)gain;
		}
}

/* Separable Gaussian blur in place (replicated borders). */
static int blur_image(double *img, int W, int H, double sigma)
{
	int r = (int)ceil(4 * sigma);
	if (r < 1)
		return 0;
	double *k = malloc((size_t)(2 * r + 1) * sizeof *k);
	int n = W > H ? W : H;
	double *line = malloc((size_t)(n + 2 * r) * sizeof *line);
	if (!k || !line) {
		free(k);
		free(line);
		return LC_ENOMEM;
	}
	double sum = 0;
	for (int i = -r; i <= r; i++)
		sum += k[i + r] = exp(-0.5 * i * i / (sigma * sigma));
	for (int i = 0; i <= 2 * r; i++)
		k[i] /= sum;
	for (int pass = 0; pass < 2; pass++) {
		int len = pass == 0 ? W : H, count = pass == 0 ? H : W;
		size_t step = pass == 0 ? 1 : (size_t)W, lstride = pass == 0 ? (size_t)W : 1;
		for (int l = 0; l < count; l++) {
			double *p = img + l * lstride;
			for (int i = -r; i < len + r; i++) {
				int j = i < 0 ? 0 : i >= len ? len - 1 : i;
				line[i + r] = p[j * step];
			}
			for (int i = 0; i < len; i++) {
				double acc = 0;
				for (int j = 0; j <= 2 * r; j++)
					acc += k[j] * line[i + j];
				p[i * step] = acc;
			}
		}
	}
	free(k);
	free(line);
	return 0;
}

/* The channel responses of opt (all zero = grey). */
static void responses(const double in[3], double out[3])
{
	int any = in[0] != 0 || in[1] != 0 || in[2] != 0;
	for (int c = 0; c < 3; c++)
		out[c] = any ? in[c] : 1;
}

int lc_render_finish(const lc_canvas *cv, const lc_render_opts *opt, lc_image *out, lc_diag *diag)
{
	if (!out->data || out->width != cv->width || out->height != cv->height)
		return lc_fail(diag, LC_EINVAL, "render: output image %dx%d does not match canvas %dx%d",
			       out->width, out->height, cv->width, cv->height);
	int ch = lc_image_nchannels(out);
	if (ch == 3 && opt->bayer)
		return lc_fail(diag, LC_EINVAL, "render: a Bayer mosaic is a grey image");
	if (opt->bayer < 0 || opt->bayer > 4)
		return lc_fail(diag, LC_EINVAL, "render: Bayer pattern %d", opt->bayer - 1);
	int colour = ch == 3 || opt->bayer;
	double lr[3], ar[3];
	responses(opt->laser_rgb, lr);
	responses(opt->ambient_rgb, ar);
	int W = cv->width, H = cv->height;
	size_t n = (size_t)W * H;
	/* grey: one image, bg + laser; colour: the two layers kept apart */
	double *img = malloc(n * sizeof *img), *las = colour ? malloc(n * sizeof *las) : NULL;
	if (!img || (colour && !las)) {
		free(img);
		free(las);
		return lc_fail(diag, LC_ENOMEM, "render: out of memory");
	}
	lc_render_rng rng;
	lc_render_rng_seed(&rng, opt->seed);
	double sgn = opt->antithetic ? -1 : 1;
	double *field = NULL;
	int rc = 0;
	if (opt->speckle > 0 && opt->speckle_grain > 0) {
		/* correlated speckle: white noise blurred to the grain, unit variance */
		field = malloc(n * sizeof *field);
		if (!field) {
			rc = LC_ENOMEM;
			goto out;
		}
		for (size_t i = 0; i < n; i++)
			field[i] = lc_render_rng_gauss(&rng);
		if ((rc = blur_image(field, W, H, opt->speckle_grain)) < 0)
			goto out;
		double s2 = 0;
		for (size_t i = 0; i < n; i++)
			s2 += field[i] * field[i];
		double inv = s2 > 0 ? 1 / sqrt(s2 / n) : 0;
		for (size_t i = 0; i < n; i++)
			field[i] *= inv;
	}
	for (size_t i = 0; i < n; i++) {
		double l = cv->laser[i];
		if (opt->speckle > 0 && l != 0) {
			double g = field ? field[i] : lc_render_rng_gauss(&rng);
			double m = 1 + sgn * opt->speckle * g;
			l *= m > 0 ? m : 0;
		}
		if (colour) {
			img[i] = cv->bg[i];
			las[i] = l;
		} else {
			img[i] = cv->bg[i] + l;
		}
	}
	if (opt->blur > 0) {
		if ((rc = blur_image(img, W, H, opt->blur)) < 0 || (colour && (rc = blur_image(las, W, H, opt->blur)) < 0))
			goto out;
	}
	double sat = opt->saturation > 0 ? fmin(opt->saturation, out->maxval) : out->maxval;
	for (int y = 0; y < H; y++)
		for (int x = 0; x < W; x++) {
			size_t i = (size_t)y * W + x;
			for (int c = 0; c < ch; c++) {
				double v;
				if (!colour) {
					v = img[i];
				} else {
					int k = opt->bayer ? lc_bayer_colour((lc_bayer)(opt->bayer - 1), x, y) : c;
					v = ar[k] * img[i] + lr[k] * las[i];
				}
				if (opt->noise > 0)
					v += sgn * opt->noise * lc_render_rng_gauss(&rng);
				v = v < 0 ? 0 : v > sat ? sat : v;
				int q = (int)floor(v + 0.5);
				size_t o = (size_t)y * out->stride + (size_t)x * ch + c;
				if (out->bits == 8)
					((uint8_t *)out->data)[o] = (uint8_t)q;
				else
					((uint16_t *)out->data)[o] = (uint16_t)q;
			}
		}
out:
	free(field);
	free(img);
	free(las);
	return rc < 0 ? lc_fail(diag, rc, "render: out of memory") : 0;
}
