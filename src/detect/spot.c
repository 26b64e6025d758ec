/* Laser spot detector: box-filter search, then an elliptical 2-D Gaussian
 * least-squares fit (see include/lasercal/spot.h). */
#include "lasercal/spot.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "detect/detect_internal.h"
#include "lasercal/stripe.h"

#define NSCALE 4
static const int scales[NSCALE] = { 1, 2, 4, 8 }; /* inner box half-sizes, px; the ring reaches 3r */
#define WINDOW_SIGMAS 3.5
#define WINDOW_MIN 3
#define WINDOW_MAX 80
#define MAX_AXIS_RATIO 4.0
#define NOISE_FLOOR 0.3 /* DN: about the quantisation noise of a noise-free frame */

/* The signal the detector sees: one float per pixel, clipped pixels marked. */
typedef struct plane {
	int W, H;
	float *s;
	unsigned char *clip;
	double *integ; /* (W + 1) x (H + 1) integral image of s */
	float *snr;    /* best box response over the scales, noise sigmas */
	unsigned char *scale; /* its scale index */
	double noise;
} plane;

static void plane_free(plane *pl)
{
	free(pl->s);
	free(pl->clip);
	free(pl->integ);
	free(pl->snr);
	free(pl->scale);
	memset(pl, 0, sizeof *pl);
}

void lc_spot_opts_default(lc_spot_opts *o)
{
	memset(o, 0, sizeof *o);
	o->laser_color = LC_LASER_WHITE;
	o->min_snr = 8;
	o->min_significance = 8;
	o->min_width = 0.5;
	o->max_width = 25;
	o->ambiguity = 0.5;
}

/* ---------- the model ---------- */

double lc_spot_model(const double par[LC_SPOT_NPARAM], double x, double y, double grad[LC_SPOT_NPARAM])
{
	double dx = x - par[LC_SPOT_U], dy = y - par[LC_SPOT_V];
	double p = par[LC_SPOT_P], q = par[LC_SPOT_Q], r = par[LC_SPOT_R], A = par[LC_SPOT_A];
	double E = exp(-0.5 * (p * dx * dx + 2 * r * dx * dy + q * dy * dy));
	if (grad) {
		double AE = A * E;
		grad[LC_SPOT_B] = 1;
		grad[LC_SPOT_A] = E;
		grad[LC_SPOT_U] = AE * (p * dx + r * dy);
		grad[LC_SPOT_V] = AE * (r * dx + q * dy);
		grad[LC_SPOT_P] = -0.5 * AE * dx * dx;
		grad[LC_SPOT_Q] = -0.5 * AE * dy * dy;
		grad[LC_SPOT_R] = -AE * dx * dy;
	}
	return par[LC_SPOT_B] + A * E;
}

void lc_spot_params(double u, double v, double sx, double sy, double angle_deg, double A, double b,
		    double par[LC_SPOT_NPARAM])
{
	double a = angle_deg * M_PI / 180, c = cos(a), s = sin(a);
	double ix = 1 / (sx * sx), iy = 1 / (sy * sy);
	par[LC_SPOT_B] = b;
	par[LC_SPOT_A] = A;
	par[LC_SPOT_U] = u;
	par[LC_SPOT_V] = v;
	par[LC_SPOT_P] = c * c * ix + s * s * iy;
	par[LC_SPOT_Q] = s * s * ix + c * c * iy;
	par[LC_SPOT_R] = c * s * (ix - iy);
}

/* The ellipse of inverse covariance [[p, r], [r, q]]: the axes' sigmas and the
 * major axis' direction (deg in (-90, 90]); 0 when not positive definite. */
static int ellipse(double p, double q, double r, double *smaj, double *smin, double *angle)
{
	if (!(p > 0 && q > 0 && p * q - r * r > 0))
		return 0;
	double m = 0.5 * (p + q), d = sqrt(0.25 * (p - q) * (p - q) + r * r);
	double lo = m - d, hi = m + d; /* lo: the major axis */
	if (!(lo > 0))
		return 0;
	*smaj = 1 / sqrt(lo);
	*smin = 1 / sqrt(hi);
	/* the eigenvector of hi is at 0.5 atan2(2r, p - q); the major axis is normal to it */
	double a = 0.5 * atan2(2 * r, p - q) * 180 / M_PI + 90;
	while (a > 90)
		a -= 180;
	while (a <= -90)
		a += 180;
	*angle = a;
	return 1;
}

/* ---------- the signal plane ---------- */

/* The pixel noise: the median absolute difference of horizontal neighbours
 * (both unclipped) / (0.6745 sqrt 2), on up to ~200000 pairs. */
static int estimate_noise(plane *pl)
{
	size_t n = (size_t)pl->W * pl->H, step = n / 200000 + 1, m = 0;
	float *d = malloc((n / step + 2) * sizeof *d);
	if (!d)
		return LC_ENOMEM;
	for (size_t k = 0; k + 1 < n; k += step) {
		if ((int)(k % (size_t)pl->W) == pl->W - 1 || pl->clip[k] || pl->clip[k + 1])
			continue;
		d[m++] = fabsf(pl->s[k + 1] - pl->s[k]);
	}
	double med = 0;
	if (m)
		med = lc_detect_select_k(d, (int)m, (int)(m / 2));
	free(d);
	pl->noise = fmax(med / (0.6745 * M_SQRT2), NOISE_FLOOR);
	return 0;
}

static int build_plane(const lc_image *img, const lc_spot_opts *o, plane *pl, lc_diag *diag)
{
	int W = img->width, H = img->height;
	size_t n = (size_t)W * H;
	pl->W = W;
	pl->H = H;
	pl->s = malloc(n * sizeof *pl->s);
	pl->clip = malloc(n);
	pl->integ = malloc((size_t)(W + 1) * (H + 1) * sizeof *pl->integ);
	pl->snr = malloc(n * sizeof *pl->snr);
	pl->scale = malloc(n);
	if (!pl->s || !pl->clip || !pl->integ || !pl->snr || !pl->scale)
		return lc_fail(diag, LC_ENOMEM, "spot: out of memory for a %dx%d frame", W, H);
	const lc_image *bg = o->background;
	if (lc_image_nchannels(img) == 1) {
		double sat = o->saturation > 0 ? o->saturation : img->maxval;
		for (int y = 0; y < H; y++)
			for (int x = 0; x < W; x++) {
				size_t k = (size_t)y * W + x;
				float v = (float)lc_image_sample(img, x, y, 0);
				pl->clip[k] = v >= sat;
				if (bg)
					v -= (float)lc_image_sample(bg, x, y, 0);
				pl->s[k] = v;
			}
	} else {
		/* the laser signal plane; its clipped samples (the flag) read as the
		 * largest unclipped one, so that they neither vanish from nor
		 * dominate the box search */
		lc_image sig = { 0 };
		double flag;
		LC_TRY(lc_detect_signal_plane(img, bg, o->laser_color, o->saturation, &sig, &flag, diag));
		float top = 0;
		for (int y = 0; y < H; y++) {
			const uint16_t *row = lc_image_row16(&sig, y);
			for (int x = 0; x < W; x++) {
				size_t k = (size_t)y * W + x;
				pl->clip[k] = row[x] >= flag;
				pl->s[k] = row[x];
				if (!pl->clip[k] && row[x] > top)
					top = row[x];
			}
		}
		lc_image_free(&sig);
		for (size_t k = 0; k < n; k++)
			if (pl->clip[k])
				pl->s[k] = top;
	}
	size_t W1 = (size_t)W + 1;
	memset(pl->integ, 0, W1 * sizeof *pl->integ);
	for (int y = 0; y < H; y++) {
		double row = 0, *I = pl->integ + (size_t)(y + 1) * W1;
		const double *up = I - W1;
		I[0] = 0;
		for (int x = 0; x < W; x++) {
			row += pl->s[(size_t)y * W + x];
			I[x + 1] = up[x + 1] + row;
		}
	}
	if (estimate_noise(pl) < 0)
		return lc_fail(diag, LC_ENOMEM, "spot: out of memory");
	return 0;
}

/* Sum and count of s over [x0, x1] x [y0, y1] clipped to the frame. */
static double box(const plane *pl, int x0, int y0, int x1, int y1, double *count)
{
	x0 = x0 < 0 ? 0 : x0;
	y0 = y0 < 0 ? 0 : y0;
	x1 = x1 > pl->W - 1 ? pl->W - 1 : x1;
	y1 = y1 > pl->H - 1 ? pl->H - 1 : y1;
	if (x0 > x1 || y0 > y1) {
		*count = 0;
		return 0;
	}
	size_t W1 = (size_t)pl->W + 1;
	const double *I = pl->integ;
	*count = (double)(x1 - x0 + 1) * (y1 - y0 + 1);
	return I[(size_t)(y1 + 1) * W1 + x1 + 1] - I[(size_t)y0 * W1 + x1 + 1] - I[(size_t)(y1 + 1) * W1 + x0] +
	       I[(size_t)y0 * W1 + x0];
}

/* The box response at (x, y), scale index si: inner mean minus ring mean, in
 * noise sigmas; *ring the ring's mean. */
static double response(const plane *pl, int x, int y, int si, double *ring)
{
	int r = scales[si], R = 3 * r;
	double ni, no;
	double si_ = box(pl, x - r, y - r, x + r, y + r, &ni);
	double so = box(pl, x - R, y - R, x + R, y + R, &no);
	double nr = no - ni;
	if (!(nr > 0) || !(ni > 0)) {
		*ring = 0;
		return 0;
	}
	*ring = (so - si_) / nr;
	double d = si_ / ni - *ring;
	return d / (pl->noise * sqrt(1 / ni + 1 / nr));
}

/* The response map (best scale per pixel) inside the search rectangle.
 * Where both boxes lie inside the frame their counts and the noise factor
 * are those of the scale: read the integral image directly (most pixels);
 * near the border through response(), which clips the boxes. */
static void respond(plane *pl, const int rect[4])
{
	const size_t W1 = (size_t)pl->W + 1;
	const double *I = pl->integ;
	double ini[NSCALE], inr[NSCALE], inorm[NSCALE];
	for (int si = 0; si < NSCALE; si++) {
		double r = scales[si], ni = (2 * r + 1) * (2 * r + 1), no = (6 * r + 1) * (6 * r + 1);
		ini[si] = 1 / ni;
		inr[si] = 1 / (no - ni);
		inorm[si] = 1 / (pl->noise * sqrt(1 / ni + 1 / (no - ni)));
	}
	for (int y = rect[1]; y <= rect[3]; y++)
		for (int x = rect[0]; x <= rect[2]; x++) {
			size_t k = (size_t)y * pl->W + x;
			float best = -INFINITY;
			int bs = 0;
			for (int si = 0; si < NSCALE; si++) {
				int r = scales[si], R = 3 * r;
				double z, ring;
				if (x - R >= 0 && y - R >= 0 && x + R < pl->W && y + R < pl->H) {
#define BOX(x0, y0, x1, y1) (I[(size_t)((y1) + 1) * W1 + (x1) + 1] - I[(size_t)(y0) * W1 + (x1) + 1] - \
			     I[(size_t)((y1) + 1) * W1 + (x0)] + I[(size_t)(y0) * W1 + (x0)])
					double si_ = BOX(x - r, y - r, x + r, y + r), so = BOX(x - R, y - R, x + R, y + R);
#undef BOX
					z = (si_ * ini[si] - (so - si_) * inr[si]) * inorm[si];
				} else {
					z = response(pl, x, y, si, &ring);
				}
				if (z > best) {
					best = (float)z;
					bs = si;
				}
			}
			pl->snr[k] = best;
			pl->scale[k] = (unsigned char)bs;
		}
}

/* ---------- the fit ---------- */

typedef struct fit {
	double par[LC_SPOT_NPARAM];
	double cov[LC_SPOT_NPARAM * LC_SPOT_NPARAM]; /* parameter covariance (residual variance scaled) */
	double rms;
	int n, nclip;
	int x0, y0, x1, y1; /* the last window */
	double smaj, smin, angle;
	int ok;
} fit;

/* Residual sum of squares of par over the window's pixels. */
static double cost_of(const double *par, const double *px, const double *py, const float *pv, int n)
{
	double c = 0;
	for (int i = 0; i < n; i++) {
		double e = pv[i] - lc_spot_model(par, px[i], py[i], NULL);
		c += e * e;
	}
	return c;
}

static int positive_definite(const double *par)
{
	double p = par[LC_SPOT_P], q = par[LC_SPOT_Q], r = par[LC_SPOT_R];
	return p > 0 && q > 0 && p * q - r * r > 1e-6 * p * q;
}

enum { NP = LC_SPOT_NPARAM };

/* Levenberg-Marquardt on the n pixels; par in/out. 0, or -1 when it cannot
 * start (singular from the start). JtJ receives the normal matrix at par. */
static int lm(double *par, const double *px, const double *py, const float *pv, int n, double *JtJ_out,
	      double *cost_out)
{
	double lambda = 1e-3, cost = cost_of(par, px, py, pv, n);
	double JtJ[NP * NP], Jte[NP], g[NP];
	int have = 0;
	for (int it = 0; it < 60; it++) { /* converges in ~7; a cap for frames that are no spot */
		if (!have) {
			memset(JtJ, 0, sizeof JtJ);
			memset(Jte, 0, sizeof Jte);
			for (int i = 0; i < n; i++) {
				double e = pv[i] - lc_spot_model(par, px[i], py[i], g);
				for (int a = 0; a < NP; a++) {
					Jte[a] += g[a] * e;
					for (int b = 0; b <= a; b++)
						JtJ[a * NP + b] += g[a] * g[b];
				}
			}
			for (int a = 0; a < NP; a++)
				for (int b = a + 1; b < NP; b++)
					JtJ[a * NP + b] = JtJ[b * NP + a];
			have = 1;
		}
		double M[NP * NP], d[NP];
		memcpy(M, JtJ, sizeof M);
		memcpy(d, Jte, sizeof d);
		for (int a = 0; a < NP; a++)
			M[a * NP + a] = M[a * NP + a] * (1 + lambda) + 1e-12;
		if (lc_detect_chol_solve(M, d, NP) < 0) {
			lambda *= 10;
			if (lambda > 1e12)
				break;
			continue;
		}
		double trial[NP];
		for (int a = 0; a < NP; a++)
			trial[a] = par[a] + d[a];
		double tc = positive_definite(trial) ? cost_of(trial, px, py, pv, n) : INFINITY;
		if (tc < cost) {
			double gain = cost - tc;
			memcpy(par, trial, sizeof trial);
			cost = tc;
			have = 0;
			lambda = fmax(lambda * 0.1, 1e-10);
			if (gain <= 1e-12 * cost || (fabs(d[LC_SPOT_U]) < 1e-7 && fabs(d[LC_SPOT_V]) < 1e-7 &&
						      fabs(d[LC_SPOT_A]) < 1e-9 * fabs(par[LC_SPOT_A]) + 1e-12))
				break;
		} else {
			lambda *= 10;
			if (lambda > 1e12)
				break;
		}
	}
	/* the normal matrix at the final parameters */
	memset(JtJ, 0, sizeof JtJ);
	for (int i = 0; i < n; i++) {
		lc_spot_model(par, px[i], py[i], g);
		for (int a = 0; a < NP; a++)
			for (int b = 0; b < NP; b++)
				JtJ[a * NP + b] += g[a] * g[b];
	}
	memcpy(JtJ_out, JtJ, sizeof JtJ);
	*cost_out = cost;
	return 0;
}

/* Fit the spot near (u0, v0): first guess sigma s0, background b0, amplitude
 * A0. The window (3.5 sigma of the major axis) follows the fit until it holds
 * still (at most 5 rounds). */
static int fit_spot(const plane *pl, double u0, double v0, double s0, double b0, double A0, fit *f)
{
	memset(f, 0, sizeof *f);
	lc_spot_params(u0, v0, s0, s0, 0, A0, b0, f->par);
	double *px = NULL, *py = NULL;
	float *pv = NULL;
	int cap = 0, rc = 0;
	double smaj = s0;
	for (int round = 0; round < 5; round++) {
		int h = (int)ceil(WINDOW_SIGMAS * smaj);
		h = h < WINDOW_MIN ? WINDOW_MIN : h > WINDOW_MAX ? WINDOW_MAX : h;
		int cu = (int)lround(f->par[LC_SPOT_U]), cv = (int)lround(f->par[LC_SPOT_V]);
		int x0 = cu - h, x1 = cu + h, y0 = cv - h, y1 = cv + h;
		x0 = x0 < 0 ? 0 : x0;
		y0 = y0 < 0 ? 0 : y0;
		x1 = x1 > pl->W - 1 ? pl->W - 1 : x1;
		y1 = y1 > pl->H - 1 ? pl->H - 1 : y1;
		if (round > 0 && x0 == f->x0 && x1 == f->x1 && y0 == f->y0 && y1 == f->y1)
			break; /* the window holds still: the last fit is on it */
		int need = (x1 - x0 + 1) * (y1 - y0 + 1);
		if (need > cap) {
			free(px);
			free(py);
			free(pv);
			cap = need;
			px = malloc((size_t)cap * sizeof *px);
			py = malloc((size_t)cap * sizeof *py);
			pv = malloc((size_t)cap * sizeof *pv);
			if (!px || !py || !pv) {
				rc = LC_ENOMEM;
				goto out;
			}
		}
		int n = 0, nclip = 0;
		for (int y = y0; y <= y1; y++)
			for (int x = x0; x <= x1; x++) {
				size_t k = (size_t)y * pl->W + x;
				if (pl->clip[k]) {
					nclip++;
					continue;
				}
				px[n] = x;
				py[n] = y;
				pv[n] = pl->s[k];
				n++;
			}
		f->x0 = x0;
		f->y0 = y0;
		f->x1 = x1;
		f->y1 = y1;
		f->n = n;
		f->nclip = nclip;
		f->ok = 0;
		if (n < 3 * NP)
			goto out;
		double JtJ[NP * NP], cost;
		lm(f->par, px, py, pv, n, JtJ, &cost);
		if (!positive_definite(f->par) || !isfinite(cost) || !ellipse(f->par[LC_SPOT_P], f->par[LC_SPOT_Q],
									     f->par[LC_SPOT_R], &f->smaj, &f->smin,
									     &f->angle))
			goto out;
		/* covariance = s^2 (J^T J)^-1, column by column */
		double s2 = cost / (n - NP);
		f->rms = sqrt(cost / n);
		int inv_ok = 1;
		for (int c = 0; c < NP && inv_ok; c++) {
			double M[NP * NP], e[NP] = { 0 };
			memcpy(M, JtJ, sizeof M);
			e[c] = 1;
			if (lc_detect_chol_solve(M, e, NP) < 0)
				inv_ok = 0;
			for (int a = 0; a < NP; a++)
				f->cov[a * NP + c] = s2 * e[a];
		}
		if (!inv_ok)
			goto out;
		f->ok = 1;
		smaj = fmin(f->smaj, WINDOW_MAX);
	}
out:
	free(px);
	free(py);
	free(pv);
	return rc;
}

/* Why the fit is not a spot ("" when it is one). */
static void judge(const fit *f, const plane *pl, const lc_spot_opts *o, char *why, size_t len)
{
	why[0] = 0;
	double A = f->par[LC_SPOT_A], u = f->par[LC_SPOT_U], v = f->par[LC_SPOT_V];
	double sdA = sqrt(fmax(f->cov[LC_SPOT_A * NP + LC_SPOT_A], 0));
	if (!f->ok)
		snprintf(why, len, "the fit did not converge (%d pixels)", f->n);
	else if (!(A > 0) || !(A >= o->min_significance * sdA))
		snprintf(why, len, "the amplitude %.1f DN is not significant (sd %.1f DN)", A, sdA);
	else if (f->smaj > MAX_AXIS_RATIO * f->smin)
		snprintf(why, len, "it is elongated (sigma %.4g x %.3g px): a stripe?", f->smaj, f->smin);
	else if (f->smin < o->min_width || f->smaj > o->max_width)
		snprintf(why, len, "its width %.2f x %.2f px is out of range (%.2f .. %.2f)", f->smaj, f->smin,
			 o->min_width, o->max_width);
	else if (u < f->x0 - 0.5 || u > f->x1 + 0.5 || v < f->y0 - 0.5 || v > f->y1 + 0.5 || u < -0.5 ||
		 v < -0.5 || u > pl->W - 0.5 || v > pl->H - 0.5)
		snprintf(why, len, "the fitted centre (%.1f, %.1f) left its window", u, v);
}

/* The fit at the response map's pixel k. */
static int fit_at(const plane *pl, size_t k, fit *f)
{
	int x = (int)(k % (size_t)pl->W), y = (int)(k / (size_t)pl->W), si = pl->scale[k];
	double ring;
	response(pl, x, y, si, &ring);
	float top = -INFINITY;
	for (int dy = -1; dy <= 1; dy++)
		for (int dx = -1; dx <= 1; dx++)
			if (x + dx >= 0 && x + dx < pl->W && y + dy >= 0 && y + dy < pl->H)
				top = fmaxf(top, pl->s[(size_t)(y + dy) * pl->W + x + dx]);
	double s0 = fmax(0.8, scales[si] / 1.2);
	return fit_spot(pl, x, y, s0, ring, fmax(top - ring, pl->noise), f);
}

static void fill_result(const fit *f, const plane *pl, lc_spot_result *res)
{
	res->found = 1;
	res->u = f->par[LC_SPOT_U];
	res->v = f->par[LC_SPOT_V];
	res->strength = f->par[LC_SPOT_A];
	res->background = f->par[LC_SPOT_B];
	res->sigma_major = f->smaj;
	res->sigma_minor = f->smin;
	res->angle_deg = f->angle;
	res->width = sqrt(f->smaj * f->smin);
	res->sigma_u = sqrt(fmax(f->cov[LC_SPOT_U * NP + LC_SPOT_U], 0));
	res->sigma_v = sqrt(fmax(f->cov[LC_SPOT_V * NP + LC_SPOT_V], 0));
	res->rms = f->rms;
	res->pixels = f->n;
	res->clipped = f->nclip;
	res->noise = pl->noise;
}

int lc_spot_detect(const lc_image *img, const lc_spot_opts *opts, lc_spot_result *res, lc_diag *diag)
{
	lc_spot_opts defo;
	if (!opts) {
		lc_spot_opts_default(&defo);
		opts = &defo;
	}
	memset(res, 0, sizeof *res);
	if (!img || !img->data || (img->bits != 8 && img->bits != 16) || img->width < 1 || img->height < 1 ||
	    (lc_image_nchannels(img) != 1 && lc_image_nchannels(img) != 3))
		return lc_fail(diag, LC_EINVAL, "spot: bad image");
	const lc_image *bg = opts->background;
	if (bg && (bg->width != img->width || bg->height != img->height || bg->bits != img->bits ||
		   lc_image_nchannels(bg) != lc_image_nchannels(img)))
		return lc_fail(diag, LC_EINVAL,
			       "spot: background %dx%d %d-bit %s does not match the image %dx%d %d-bit %s",
			       bg->width, bg->height, bg->bits, lc_image_nchannels(bg) == 3 ? "RGB" : "grey",
			       img->width, img->height, img->bits, lc_image_nchannels(img) == 3 ? "RGB" : "grey");
	if (opts->laser_color < LC_LASER_WHITE || opts->laser_color > LC_LASER_BLUE)
		return lc_fail(diag, LC_EINVAL, "spot: laser colour %d (white, red, green or blue)", opts->laser_color);
	if (!(opts->min_width > 0) || !(opts->max_width > opts->min_width) || !(opts->min_snr > 0) ||
	    !(opts->min_significance > 0) || !(opts->ambiguity > 0) || opts->saturation < 0)
		return lc_fail(diag, LC_EINVAL, "spot: bad options (widths, thresholds, ambiguity or saturation)");
	/* the search rectangle [x0, x1] x [y0, y1] */
	int rect[4] = { 0, 0, img->width - 1, img->height - 1 };
	if (opts->roi[2] > 0 && opts->roi[3] > 0) {
		rect[0] = (int)fmax(0, ceil(opts->roi[0]));
		rect[1] = (int)fmax(0, ceil(opts->roi[1]));
		rect[2] = (int)fmin(img->width - 1, floor(opts->roi[0] + opts->roi[2] - 1));
		rect[3] = (int)fmin(img->height - 1, floor(opts->roi[1] + opts->roi[3] - 1));
		if (rect[0] > rect[2] || rect[1] > rect[3])
			return lc_fail(diag, LC_EINVAL, "spot: the region of interest %g,%g,%g,%g misses the %dx%d image",
				       opts->roi[0], opts->roi[1], opts->roi[2], opts->roi[3], img->width, img->height);
	}
	plane pl = { 0 };
	int rc = build_plane(img, opts, &pl, diag);
	if (rc < 0)
		goto out;
	res->noise = pl.noise;
	respond(&pl, rect);
	/* the candidate: the strongest response */
	size_t best = (size_t)-1;
	float bz = -INFINITY;
	for (int y = rect[1]; y <= rect[3]; y++)
		for (int x = rect[0]; x <= rect[2]; x++) {
			size_t k = (size_t)y * pl.W + x;
			if (pl.snr[k] > bz) {
				bz = pl.snr[k];
				best = k;
			}
		}
	if (best == (size_t)-1 || !(bz >= opts->min_snr))
		goto out; /* nothing stands out */
	fit f;
	if ((rc = fit_at(&pl, best, &f)) < 0)
		goto nomem;
	judge(&f, &pl, opts, res->why, sizeof res->why);
	if (res->why[0])
		goto out;
	/* the rival: the strongest local maximum of the response beyond the spot */
	double reach = 4 * f.smaj + 3, cu = f.par[LC_SPOT_U], cv = f.par[LC_SPOT_V];
	size_t rk = (size_t)-1;
	float rz = -INFINITY;
	for (int y = rect[1]; y <= rect[3]; y++)
		for (int x = rect[0]; x <= rect[2]; x++) {
			size_t k = (size_t)y * pl.W + x;
			float z = pl.snr[k];
			if (!(z >= opts->min_snr) || z <= rz || hypot(x - cu, y - cv) <= reach)
				continue;
			int peak = 1;
			for (int dy = -1; dy <= 1 && peak; dy++)
				for (int dx = -1; dx <= 1; dx++) {
					int xx = x + dx, yy = y + dy;
					if ((dx || dy) && xx >= rect[0] && xx <= rect[2] && yy >= rect[1] && yy <= rect[3] &&
					    pl.snr[(size_t)yy * pl.W + xx] > z) {
						peak = 0;
						break;
					}
				}
			if (peak) {
				rz = z;
				rk = k;
			}
		}
	if (rk != (size_t)-1) {
		fit g;
		char gwhy[200];
		if ((rc = fit_at(&pl, rk, &g)) < 0)
			goto nomem;
		judge(&g, &pl, opts, gwhy, sizeof gwhy);
		if (!gwhy[0] && hypot(g.par[LC_SPOT_U] - cu, g.par[LC_SPOT_V] - cv) > reach) {
			double ratio = g.par[LC_SPOT_A] / f.par[LC_SPOT_A];
			if (ratio >= opts->ambiguity) {
				res->ambiguous = 1;
				if (ratio > 1) { /* report the brighter one */
					fit t = f;
					f = g;
					g = t;
					ratio = 1 / ratio;
				}
				snprintf(res->why, sizeof res->why,
					 "a second spot at (%.1f, %.1f) with %.0f %% of the amplitude of the one at (%.1f, %.1f)",
					 g.par[LC_SPOT_U], g.par[LC_SPOT_V], 100 * ratio, f.par[LC_SPOT_U], f.par[LC_SPOT_V]);
			}
			res->rival = ratio;
		}
	}
	fill_result(&f, &pl, res);
	goto out;
nomem:
	rc = lc_fail(diag, LC_ENOMEM, "spot: out of memory");
out:
	plane_free(&pl);
	return rc;
}
