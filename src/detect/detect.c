/* Laser stripe detector (see include/lasercal/stripe.h).
 *
 * Coordinates inside: a "scan" index i runs across the scan lines (image
 * columns when the stripe is closer to horizontal, rows otherwise) and a
 * "profile" index k along each scan line, so one code path serves both
 * orientations. Stage 1 works on 4x4 block sums D; stage 2 fits the full
 * resolution profile of every scan line in a band around the coarse curve. */
#pragma GCC optimize("O3")

#include "lasercal/stripe.h"

#include "detect/detect_internal.h"

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef __SSE2__
#include <emmintrin.h>
#endif

#define BLK 4          /* block size of the coarse image */
#define RSTEP 2        /* step of the coarse second difference, blocks */
#define KCAND 4        /* candidates kept per coarse scan line */
#define MAXGAP 40      /* largest gap bridged by the chain, blocks */
#define PROF_EXT 48    /* profile samples loaded beyond the search window */
#define SMAX 20.0      /* largest profile sigma along a scan line, px */
#define SYM 0.3f       /* a ridge falls off on both sides: the smaller fall >= SYM x the larger */
#define EXCL 3.0       /* candidates within this many blocks of a chain belong to it */
#define EDGE_STEP 0.5  /* flank levels differing by more than this x the amplitude: an edge */
#define BAND_ANGLE 15.0 /* deg: a chain crossing the predicted curve at more than this is not the stripe
                         * (a rough nominal cell was seen 10.5 deg off) */

typedef struct cand {
	float k;     /* subpixel position along the scan line, blocks */
	float score; /* ridge response / noise */
} cand;

typedef struct chain {
	int n;            /* nodes */
	int *i;           /* scan index (blocks) */
	float *k;         /* position (blocks) */
	float *w;         /* score */
	unsigned char *keep;
	double poly[4];   /* k(i) = sum poly[j] t^j, t = (i - c0) / c1 */
	double c0, c1;
	int deg;
	double score;     /* total score of kept nodes */
	double mean_slope;
	double resid;     /* RMS residual of kept nodes, blocks */
	int i0, i1;       /* extent of kept nodes */
	int nkept;
} chain;

typedef struct fitres {
	double b, A, mu, s, rms;
	int n, ok;
	double pred;   /* predicted position */
	double mu0, s0; /* initial centre and width (half-maximum crossings) */
	double gfl, gsxx; /* background slope on the flanks and its sum of squares */
	double g;      /* smoothed background slope used in the fit */
	int kpk, pre;  /* peak sample; 1 when the preparation succeeded */
	double hw;     /* half width at half maximum of the (smoothed) profile */
	double slope;  /* dk/di of the coarse curve */
	int lo, hi;    /* fit window */
	double step;   /* flank levels: right minus left, beyond what the flank slopes explain */
	double step_sd; /* its noise, per unit of pixel noise */
} fitres;

struct lc_stripe_detector {
	int32_t *D;
	size_t Dcap;
	float *R;
	size_t Rcap;
	uint16_t *acc;
	size_t acccap;
	cand *cands;
	size_t ccap;
	int *ncand;
	size_t ncap;
	float *S;
	size_t Scap;
	int *prev;
	size_t prevcap;
	chain ch[2];
	chain rv[2];           /* the best rival chain of each orientation */
	size_t chcap;
	unsigned char *mask;   /* coarse blocks where candidates may be (ROI, band) */
	size_t maskcap;
	float *saved;          /* candidate scores while a chain's are masked */
	size_t savedcap;
	lc_image sig;          /* the laser signal plane of a colour frame */
	const lc_image *rgb, *rgb_bg; /* the colour frame (and its laser-off frame) of sig, while detecting */
	int color;             /* its laser colour */
	fitres *fits;
	size_t fcap;
	float *prof;
	size_t pcap;
	unsigned char *psat;
	size_t psatcap;
	float *tmp;
	size_t tcap;
	unsigned char *scratch;
	size_t scap;
};

void lc_stripe_opts_default(lc_stripe_opts *o)
{
	memset(o, 0, sizeof *o);
	o->min_width = 0.6;
	o->max_width = 12;
	o->min_snr = 5;
	o->min_significance = 6;
	o->min_length = 40;
	o->ambiguity = 0;
}

lc_stripe_detector *lc_stripe_detector_create(void)
{
	return calloc(1, sizeof(lc_stripe_detector));
}

static void chain_free(chain *c)
{
	free(c->i);
	free(c->k);
	free(c->w);
	free(c->keep);
}

void lc_stripe_detector_free(lc_stripe_detector *d)
{
	if (!d)
		return;
	free(d->D);
	free(d->R);
	free(d->acc);
	free(d->cands);
	free(d->ncand);
	free(d->S);
	free(d->prev);
	chain_free(&d->ch[0]);
	chain_free(&d->ch[1]);
	chain_free(&d->rv[0]);
	chain_free(&d->rv[1]);
	free(d->mask);
	free(d->saved);
	lc_image_free(&d->sig);
	free(d->fits);
	free(d->prof);
	free(d->psat);
	free(d->tmp);
	free(d->scratch);
	free(d);
}

void lc_stripe_result_free(lc_stripe_result *res)
{
	free(res->pts);
	memset(res, 0, sizeof *res);
}

static int grow(void **p, size_t *cap, size_t need, size_t elem)
{
	if (need <= *cap)
		return 0;
	size_t n = need + need / 2 + 16;
	void *q = realloc(*p, n * elem);
	if (!q)
		return LC_ENOMEM;
	*p = q;
	*cap = n;
	return 0;
}

/* ---------- stage 1: block sums ---------- */

static void block_sums8(const lc_image *img, int sign, int32_t *D, int NX, int NY, uint16_t *acc)
{
	int w4 = NX * BLK;
	for (int Y = 0; Y < NY; Y++) {
		const uint8_t *r0 = lc_image_row8(img, BLK * Y), *r1 = lc_image_row8(img, BLK * Y + 1);
		const uint8_t *r2 = lc_image_row8(img, BLK * Y + 2), *r3 = lc_image_row8(img, BLK * Y + 3);
		int32_t *out = D + (size_t)Y * NX;
		int x = 0;
#ifdef __SSE2__
		const __m128i z = _mm_setzero_si128(), ones = _mm_set1_epi16(1);
		for (; x + 16 <= w4; x += 16) {
			__m128i a = _mm_loadu_si128((const __m128i *)(r0 + x));
			__m128i b = _mm_loadu_si128((const __m128i *)(r1 + x));
			__m128i c = _mm_loadu_si128((const __m128i *)(r2 + x));
			__m128i e = _mm_loadu_si128((const __m128i *)(r3 + x));
			__m128i lo = _mm_add_epi16(_mm_add_epi16(_mm_unpacklo_epi8(a, z), _mm_unpacklo_epi8(b, z)),
						   _mm_add_epi16(_mm_unpacklo_epi8(c, z), _mm_unpacklo_epi8(e, z)));
			__m128i hi = _mm_add_epi16(_mm_add_epi16(_mm_unpackhi_epi8(a, z), _mm_unpackhi_epi8(b, z)),
						   _mm_add_epi16(_mm_unpackhi_epi8(c, z), _mm_unpackhi_epi8(e, z)));
			__m128i plo = _mm_madd_epi16(lo, ones), phi = _mm_madd_epi16(hi, ones);
			__m128 s0 = _mm_shuffle_ps(_mm_castsi128_ps(plo), _mm_castsi128_ps(phi), _MM_SHUFFLE(2, 0, 2, 0));
			__m128 s1 = _mm_shuffle_ps(_mm_castsi128_ps(plo), _mm_castsi128_ps(phi), _MM_SHUFFLE(3, 1, 3, 1));
			__m128i sum = _mm_add_epi32(_mm_castps_si128(s0), _mm_castps_si128(s1));
			int32_t *o = out + x / BLK;
			if (sign > 0) {
				_mm_storeu_si128((__m128i *)o, sum);
			} else {
				__m128i old = _mm_loadu_si128((const __m128i *)o);
				_mm_storeu_si128((__m128i *)o, _mm_sub_epi32(old, sum));
			}
		}
#endif
		for (int xx = x; xx < w4; xx++)
			acc[xx] = (uint16_t)(r0[xx] + r1[xx] + r2[xx] + r3[xx]);
		for (int X = x / BLK; X < NX; X++) {
			int32_t s = acc[BLK * X] + acc[BLK * X + 1] + acc[BLK * X + 2] + acc[BLK * X + 3];
			out[X] = sign > 0 ? s : out[X] - s;
		}
	}
}

static void block_sums16(const lc_image *img, int sign, int32_t *D, int NX, int NY)
{
	for (int Y = 0; Y < NY; Y++) {
		int32_t *out = D + (size_t)Y * NX;
		for (int X = 0; X < NX; X++) {
			int32_t s = 0;
			for (int r = 0; r < BLK; r++) {
				const uint16_t *row = lc_image_row16(img, BLK * Y + r) + BLK * X;
				s += row[0] + row[1] + row[2] + row[3];
			}
			out[X] = sign > 0 ? s : out[X] - s;
		}
	}
}

float lc_detect_select_k(float *a, int n, int k)
{
	int lo = 0, hi = n - 1;
	while (lo < hi) {
		float piv = a[(lo + hi) / 2];
		int i = lo, j = hi;
		while (i <= j) {
			while (a[i] < piv)
				i++;
			while (a[j] > piv)
				j--;
			if (i <= j) {
				float t = a[i];
				a[i] = a[j];
				a[j] = t;
				i++;
				j--;
			}
		}
		if (k <= j)
			hi = j;
		else if (k >= i)
			lo = i;
		else
			return a[k];
	}
	return a[k];
}

/* Coarse geometry of one orientation. */
typedef struct coarse {
	const int32_t *D;
	int NI, NK;          /* scan lines, profile length (blocks) */
	ptrdiff_t di, dk;    /* D offsets per scan step and per profile step */
} coarse;

static inline float Dat(const coarse *c, int i, int k)
{
	return (float)c->D[i * c->di + k * c->dk];
}

/* D at fractional k (linear interpolation), clamped. */
static inline float Dfrac(const coarse *c, int i, float k)
{
	if (k < 0)
		k = 0;
	if (k > c->NK - 1)
		k = (float)(c->NK - 1);
	int k0 = (int)k;
	if (k0 >= c->NK - 1)
		return Dat(c, i, c->NK - 1);
	float f = k - k0;
	return (1 - f) * Dat(c, i, k0) + f * Dat(c, i, k0 + 1);
}

/* Keep the KCAND best candidates of scan line i. */
static void add_candidate(cand *cc, int *nc, float k, float sc)
{
	if (*nc < KCAND) {
		cc[*nc].k = k;
		cc[*nc].score = sc;
		(*nc)++;
		return;
	}
	int worst = 0;
	for (int j = 1; j < KCAND; j++)
		if (cc[j].score < cc[worst].score)
			worst = j;
	if (sc > cc[worst].score) {
		cc[worst].k = k;
		cc[worst].score = sc;
	}
}

/* Candidates (local maxima of the across response r = 2 D(k) - D(k - 2) -
 * D(k + 2) along each coarse scan line) of orientation `mode`; r is computed
 * row by row into R (NX * NY floats) so that the loops vectorise. */
/* A ridge, not a step: at some step s (1, RSTEP or 2 RSTEP blocks) D falls
 * off on both sides of k, the smaller fall at least SYM times the larger,
 * and the two falls make at least half the candidate's response rc (not
 * the noise on the flat top beside a step). */
static int two_sided(const coarse *c, int i, int k, float rc)
{
	static const int steps[3] = { 1, RSTEP, 2 * RSTEP };
	float Dc = Dat(c, i, k);
	for (int q = 0; q < 3; q++) {
		int st = steps[q];
		if (k - st < 0 || k + st > c->NK - 1)
			continue;
		float a = Dc - Dat(c, i, k - st), b = Dc - Dat(c, i, k + st);
		float lo = a < b ? a : b, hi = a < b ? b : a;
		if (lo > 0 && lo >= SYM * hi && a + b >= 0.5f * rc)
			return 1;
	}
	return 0;
}

static void find_candidates(const coarse *c, int mode, int NX, int NY, float *R, float thr,
			    float inv_noise, const unsigned char *mask, cand *cands, int *ncand)
{
	static const float tans[9] = { 0.f, 0.19891f, -0.19891f, 0.41421f, -0.41421f,
				       0.66818f, -0.66818f, 1.f, -1.f };
	const int32_t *D = c->D;
	for (int Y = 0; Y < NY; Y++) {
		float *r = R + (size_t)Y * NX;
		const int32_t *d0 = D + (size_t)Y * NX;
		if (mode == 0) {
			if (Y < RSTEP || Y >= NY - RSTEP) {
				for (int X = 0; X < NX; X++)
					r[X] = 0;
				continue;
			}
			const int32_t *dm = d0 - RSTEP * NX, *dp = d0 + RSTEP * NX;
			for (int X = 0; X < NX; X++)
				r[X] = (float)(2 * d0[X] - dm[X] - dp[X]);
			/* twice the step too (same noise): wide or clipped (flat-topped) stripes */
			if (Y >= 2 * RSTEP && Y < NY - 2 * RSTEP) {
				const int32_t *dm2 = d0 - 2 * RSTEP * NX, *dp2 = d0 + 2 * RSTEP * NX;
				for (int X = 0; X < NX; X++) {
					float r2 = (float)(2 * d0[X] - dm2[X] - dp2[X]);
					r[X] = r2 > r[X] ? r2 : r[X];
				}
			}
		} else {
			for (int X = 0; X < RSTEP; X++)
				r[X] = r[NX - 1 - X] = 0;
			for (int X = RSTEP; X < NX - RSTEP; X++)
				r[X] = (float)(2 * d0[X] - d0[X - RSTEP] - d0[X + RSTEP]);
			for (int X = 2 * RSTEP; X < NX - 2 * RSTEP; X++) {
				float r2 = (float)(2 * d0[X] - d0[X - 2 * RSTEP] - d0[X + 2 * RSTEP]);
				r[X] = r2 > r[X] ? r2 : r[X];
			}
		}
	}
	for (int i = 0; i < c->NI; i++)
		ncand[i] = 0;
	/* local maxima along k, found row by row */
	int Y0 = mode == 0 ? RSTEP + 1 : 0, Y1 = mode == 0 ? NY - RSTEP - 2 : NY - 1;
	for (int Y = Y0; Y <= Y1; Y++) {
		const float *r = R + (size_t)Y * NX;
		const float *rm = mode == 0 ? r - NX : r - 1, *rp = mode == 0 ? r + NX : r + 1;
		int X0 = mode == 0 ? 0 : RSTEP + 1, X1 = mode == 0 ? NX - 1 : NX - RSTEP - 2;
		for (int X = X0; X <= X1; X++) {
			float rc = r[X];
			if (!(rc > thr) || rc < rm[X] || rc <= rp[X])
				continue;
			if (mask && !mask[(size_t)Y * NX + X])
				continue;
			int i = mode == 0 ? X : Y, kk = mode == 0 ? Y : X;
			if (!two_sided(c, i, kk, rc))
				continue;
			float den = rm[X] - 2 * rc + rp[X];
			float off = den < 0 ? 0.5f * (rm[X] - rp[X]) / den : 0;
			/* blob test: a stripe has a direction with no curvature */
			if (i >= RSTEP && i < c->NI - RSTEP) {
				float Dc = Dat(c, i, kk), best = FLT_MAX;
				for (int t = 0; t < 9; t++) {
					float dkk = RSTEP * tans[t];
					float ra = 2 * Dc - Dfrac(c, i - RSTEP, kk - dkk) - Dfrac(c, i + RSTEP, kk + dkk);
					if (ra < best)
						best = ra;
				}
				if (best > 0.5f * rc)
					continue;
			}
			add_candidate(cands + (size_t)i * KCAND, &ncand[i], kk + off, rc * inv_noise);
		}
	}
}

int lc_detect_chol_solve(double *A, double *b, int n)
{
	for (int j = 0; j < n; j++) {
		double s = A[j * n + j];
		for (int p = 0; p < j; p++)
			s -= A[j * n + p] * A[j * n + p];
		if (!(s > 1e-300))
			return -1;
		double d = sqrt(s);
		A[j * n + j] = d;
		for (int i = j + 1; i < n; i++) {
			double t = A[i * n + j];
			for (int p = 0; p < j; p++)
				t -= A[i * n + p] * A[j * n + p];
			A[i * n + j] = t / d;
		}
	}
	for (int i = 0; i < n; i++) {
		double t = b[i];
		for (int p = 0; p < i; p++)
			t -= A[i * n + p] * b[p];
		b[i] = t / A[i * n + i];
	}
	for (int i = n - 1; i >= 0; i--) {
		double t = b[i];
		for (int p = i + 1; p < n; p++)
			t -= A[p * n + i] * b[p];
		b[i] = t / A[i * n + i];
	}
	return 0;
}

static double poly_eval(const chain *ch, double i)
{
	double t = (i - ch->c0) / ch->c1, v = 0;
	for (int j = ch->deg; j >= 0; j--)
		v = v * t + ch->poly[j];
	return v;
}

static double poly_slope(const chain *ch, double i)
{
	double t = (i - ch->c0) / ch->c1, v = 0;
	for (int j = ch->deg; j >= 1; j--)
		v = v * t + j * ch->poly[j];
	return v / ch->c1;
}

/* Robust polynomial through the kept chain nodes (iterative trimming). */
static int chain_fit(chain *ch)
{
	int imin = ch->i[0], imax = ch->i[0];
	for (int j = 0; j < ch->n; j++) {
		imin = ch->i[j] < imin ? ch->i[j] : imin;
		imax = ch->i[j] > imax ? ch->i[j] : imax;
	}
	ch->c0 = 0.5 * (imin + imax);
	ch->c1 = fmax(1.0, 0.5 * (imax - imin));
	for (int j = 0; j < ch->n; j++)
		ch->keep[j] = 1;
	for (int round = 0; round < 4; round++) {
		int nk = 0;
		for (int j = 0; j < ch->n; j++)
			nk += ch->keep[j];
		int deg = nk >= 24 ? 3 : nk >= 12 ? 2 : nk >= 4 ? 1 : 0;
		if (nk < 3)
			return -1;
		int m = deg + 1;
		double A[16] = { 0 }, b[4] = { 0 };
		for (int j = 0; j < ch->n; j++) {
			if (!ch->keep[j])
				continue;
			double t = (ch->i[j] - ch->c0) / ch->c1, pw[4] = { 1, t, t * t, t * t * t };
			for (int r = 0; r < m; r++) {
				b[r] += pw[r] * ch->k[j];
				for (int q = 0; q < m; q++)
					A[r * m + q] += pw[r] * pw[q];
			}
		}
		for (int r = 0; r < m; r++)
			A[r * m + r] += 1e-9;
		if (lc_detect_chol_solve(A, b, m) < 0)
			return -1;
		ch->deg = deg;
		for (int r = 0; r < 4; r++)
			ch->poly[r] = r < m ? b[r] : 0;
		/* trim */
		double ss = 0;
		int cnt = 0;
		for (int j = 0; j < ch->n; j++) {
			double e = ch->k[j] - poly_eval(ch, ch->i[j]);
			if (ch->keep[j]) {
				ss += e * e;
				cnt++;
			}
		}
		double rms = sqrt(ss / (cnt > 0 ? cnt : 1));
		double lim = fmax(1.0, 3 * rms);
		if (round == 3)
			break;
		for (int j = 0; j < ch->n; j++)
			ch->keep[j] = fabs(ch->k[j] - poly_eval(ch, ch->i[j])) <= lim;
	}
	ch->score = 0;
	ch->nkept = 0;
	ch->i0 = INT32_MAX;
	ch->i1 = -1;
	double ss = 0, sl = 0;
	for (int j = 0; j < ch->n; j++) {
		if (!ch->keep[j])
			continue;
		double e = ch->k[j] - poly_eval(ch, ch->i[j]);
		ss += e * e;
		ch->score += ch->w[j];
		ch->nkept++;
		ch->i0 = ch->i[j] < ch->i0 ? ch->i[j] : ch->i0;
		ch->i1 = ch->i[j] > ch->i1 ? ch->i[j] : ch->i1;
		sl += fabs(poly_slope(ch, ch->i[j]));
	}
	ch->resid = sqrt(ss / ch->nkept);
	ch->mean_slope = sl / ch->nkept;
	return 0;
}

/* Dynamic programming: the highest-scoring chain of candidates across scan lines. */
static int build_chain(lc_stripe_detector *d, const coarse *c, chain *ch)
{
	int NI = c->NI;
	float *S = d->S;
	int *prev = d->prev;
	float best = 0;
	int bestn = -1;
	for (int i = 0; i < NI; i++) {
		for (int j = 0; j < d->ncand[i]; j++) {
			const cand *cj = &d->cands[(size_t)i * KCAND + j];
			float bs = 0;
			int bp = -1;
			for (int g = 1; g <= MAXGAP + 1 && i - g >= 0; g++) {
				int ip = i - g;
				for (int q = 0; q < d->ncand[ip]; q++) {
					const cand *cq = &d->cands[(size_t)ip * KCAND + q];
					float dk = fabsf(cj->k - cq->k);
					if (dk > 1.5f + 1.2f * g)
						continue;
					float s = S[(size_t)ip * KCAND + q] - 1.0f * (g - 1) - 0.3f * dk;
					if (s > bs) {
						bs = s;
						bp = ip * KCAND + q;
					}
				}
			}
			size_t me = (size_t)i * KCAND + j;
			S[me] = cj->score + bs;
			prev[me] = bp;
			if (S[me] > best) {
				best = S[me];
				bestn = (int)me;
			}
		}
	}
	ch->n = 0;
	if (bestn < 0)
		return -1;
	for (int p = bestn; p >= 0; p = prev[p])
		ch->n++;
	int j = ch->n;
	for (int p = bestn; p >= 0; p = prev[p]) {
		j--;
		ch->i[j] = p / KCAND;
		ch->k[j] = d->cands[p].k;
		ch->w[j] = d->cands[p].score;
	}
	if (ch->n < 3)
		return -1;
	return chain_fit(ch);
}

/* ---------- stage 2: full-resolution profile fits ---------- */

typedef struct fine {
	const lc_image *img, *bg;
	int NI, NK;            /* full-res scan lines and profile length */
	ptrdiff_t istep, kstep;
	float sat;
	float *prof;           /* loaded profile, index k - base */
	unsigned char *psat;
	int base, L, H;        /* loaded range [L, H] */
	int cap;               /* size of prof and psat */
	float pnoise;          /* pixel noise sigma from the coarse stage's estimate */
	int sat_fill;          /* clipped samples hold a flag above the profile (a laser signal
				* plane): they read as the level of the profile where it clips */
	const lc_image *rgb, *rgb_bg; /* the colour frame of a coloured laser's signal plane (else NULL) */
	int lc, vertical;      /* the laser's channel; 1: scan lines are rows */
} fine;

/* Sum over the pixels at profile positions k0..k1 of scan line i of the
 * colour frame (minus its laser-off frame): the laser's channel *L and the
 * other two *O. */
static void colour_sums(const fine *f, int i, int k0, int k1, double *L, double *O)
{
	*L = *O = 0;
	for (int k = k0; k <= k1; k++) {
		int x = f->vertical ? k : i, y = f->vertical ? i : k;
		for (int c = 0; c < 3; c++) {
			int v = lc_image_sample(f->rgb, x, y, c) - (f->rgb_bg ? lc_image_sample(f->rgb_bg, x, y, c) : 0);
			if (c == f->lc)
				*L += v;
			else
				*O += v;
		}
	}
}

/* A clipped run [pl, pr] of a coloured laser's signal plane, in a window
 * [lo, hi]: is what rises towards it coloured like the laser? From the
 * window's ends to the unclipped flank beside the run (samples 2-4 out:
 * a JPEG's half-resolution chroma whitens the one next to the clip) the
 * laser's contrast 2 L - O1 - O2 rises; a laser lifts the other channels
 * only by crosstalk (green 0.25 + 0.35: the contrast rises 2.3 x as much as
 * O1 + O2, red 9 x; measured >= 1.2, in JPEG >= 0.37, 5th percentile 0.54),
 * white light lifts all three alike (the contrast rises by the room light's
 * tint only: 0.2-0.3 x as much as O1 + O2, measured <= 0.29). A saturated
 * white edge, bar or board margin clips the laser's channel too and, its
 * flag filled with the level at the clip, would look like a stripe's
 * clipped top. 1 when laser-coloured (or nothing to tell). */
static int clipped_run_is_laser(const fine *f, int i, int pl, int pr, int lo, int hi)
{
	if (!f->rgb)
		return 1;
	int n = 3;
	if (pl - n - 1 < lo || pr + n + 1 > hi || lo < 0 || hi > f->NK - 1)
		return 1;
	double Lf[2], Of[2], Lb[2], Ob[2];
	colour_sums(f, i, pl - n - 1, pl - 2, &Lf[0], &Of[0]);
	colour_sums(f, i, pr + 2, pr + n + 1, &Lf[1], &Of[1]);
	colour_sums(f, i, lo, lo + n - 1, &Lb[0], &Ob[0]);
	colour_sums(f, i, hi - n + 1, hi, &Lb[1], &Ob[1]);
	double dL = Lf[0] + Lf[1] - Lb[0] - Lb[1], dO = Of[0] + Of[1] - Ob[0] - Ob[1];
	double dS = 2 * dL - dO;
	return dS >= 0.45 * dO;
}

static void load_raw(fine *f, int i, int lo, int hi)
{
	if (lo < 0)
		lo = 0;
	if (hi > f->NK - 1)
		hi = f->NK - 1;
	if (lo < f->base)
		lo = f->base;
	if (hi > f->base + f->cap - 1)
		hi = f->base + f->cap - 1;
	if (f->L <= f->H && (lo > f->H + 1 || hi < f->L - 1))
		return; /* keep the loaded range contiguous */
	for (int k = lo; k <= hi; k++) {
		if (k >= f->L && k <= f->H)
			continue;
		ptrdiff_t off = (ptrdiff_t)i * f->istep + (ptrdiff_t)k * f->kstep;
		float v = f->img->bits == 8 ? ((const uint8_t *)f->img->data)[off]
					    : ((const uint16_t *)f->img->data)[off];
		f->psat[k - f->base] = v >= f->sat;
		if (f->bg)
			v -= f->bg->bits == 8 ? ((const uint8_t *)f->bg->data)[off]
					      : ((const uint16_t *)f->bg->data)[off];
		f->prof[k - f->base] = v;
	}
	if (lo < f->L)
		f->L = lo;
	if (hi > f->H)
		f->H = hi;
}

/* Load profile samples [lo, hi] of scan line i (clipped to the line and to
 * the buffer; the loaded range stays contiguous). In a laser signal plane a
 * clipped run reads as the larger of the unclipped samples beside it: the
 * profile's level where the laser's channel clips (the flag itself is far
 * above it, and would spoil the peak, the half-maximum crossings and the
 * plateau's amplitude estimate). */
static void load_range(fine *f, int i, int lo, int hi)
{
	load_raw(f, i, lo, hi);
	if (!f->sat_fill)
		return;
	float *p = f->prof - f->base;
	const unsigned char *sat = f->psat - f->base;
	for (int k = f->L; k <= f->H; k++) {
		if (!sat[k])
			continue;
		int e = k;
		while (e + 1 <= f->H && sat[e + 1])
			e++;
		float left = k > f->L ? p[k - 1] : -FLT_MAX, right = e < f->H ? p[e + 1] : -FLT_MAX;
		float lv = left > right ? left : right;
		if (lv == -FLT_MAX)
			lv = f->sat;
		for (int q = k; q <= e; q++)
			p[q] = lv;
		k = e;
	}
}

/* Gaussian least squares on prof[lo..hi] (LM). */
static void gauss_fit(const fine *f, int lo, int hi, double b, double A, double mu, double s,
		      fitres *r)
{
	const float *p = f->prof - f->base;
	const unsigned char *sat = f->psat - f->base;
	double lambda = 1e-3, cost = 0, JtJ[16] = { 0 }, Jte[4] = { 0 };
	int n = 0, have = 0;
	r->ok = 0;
	/* with a clipped top only the flanks are fitted: amplitude and width
	 * are nearly degenerate and converge slowly (the centre does not) */
	int nsat = 0;
	for (int k = lo; k <= hi; k++)
		nsat += sat[k];
	int iters = nsat ? 48 : 16;
	for (int it = 0; it < iters; it++) {
		/* evaluate at the trial parameters */
		double tb = b, tA = A, tmu = mu, ts = s;
		if (have) {
			double M[16], v[4];
			for (int q = 0; q < 16; q++)
				M[q] = JtJ[q];
			for (int q = 0; q < 4; q++) {
				M[q * 5] *= 1 + lambda;
				v[q] = Jte[q];
			}
			if (lc_detect_chol_solve(M, v, 4) < 0) {
				lambda *= 10;
				if (lambda > 1e8)
					break;
				continue;
			}
			tb += v[0];
			tA += v[1];
			tmu += v[2];
			ts += v[3];
			if (ts < 0.3)
				ts = 0.3;
			if (tmu < lo - 2 || tmu > hi + 2 || ts > 60)
				break;
		}
		double inv2 = 1.0 / (2 * ts * ts), is2 = 1.0 / (ts * ts);
		double d0 = lo - tmu;
		double g = exp(-d0 * d0 * inv2), rr = exp(-(2 * d0 + 1) * inv2), q = exp(-2 * inv2);
		double a00 = 0, a01 = 0, a02 = 0, a03 = 0, a11 = 0, a12 = 0, a13 = 0, a22 = 0, a23 = 0, a33 = 0;
		double e0 = 0, e1 = 0, e2 = 0, e3 = 0, c = 0;
		int cnt = 0;
		for (int k = lo; k <= hi; k++) {
			if (!sat[k]) {
				double dd = k - tmu;
				double e = p[k] - (tb + tA * g);
				double j2 = tA * g * dd * is2, j3 = j2 * dd / ts;
				a00 += 1;
				a01 += g;
				a02 += j2;
				a03 += j3;
				a11 += g * g;
				a12 += g * j2;
				a13 += g * j3;
				a22 += j2 * j2;
				a23 += j2 * j3;
				a33 += j3 * j3;
				e0 += e;
				e1 += e * g;
				e2 += e * j2;
				e3 += e * j3;
				c += e * e;
				cnt++;
			}
			g *= rr;
			rr *= q;
		}
		if (cnt < 6)
			break;
		if (!have || c < cost) {
			double step = have ? fabs(tmu - mu) : 1;
			double sstep = have ? fabs(ts - s) : 1;
			b = tb;
			A = tA;
			mu = tmu;
			s = ts;
			cost = c;
			n = cnt;
			double M[16] = { a00, a01, a02, a03, a01, a11, a12, a13,
					 a02, a12, a22, a23, a03, a13, a23, a33 };
			memcpy(JtJ, M, sizeof M);
			Jte[0] = e0;
			Jte[1] = e1;
			Jte[2] = e2;
			Jte[3] = e3;
			lambda = have ? fmax(lambda * 0.1, 1e-7) : lambda;
			if (have && step < 1e-4 && sstep < 1e-3 * s) {
				r->ok = 1;
				break;
			}
			have = 1;
		} else {
			lambda *= 10;
			if (lambda > 1e8) {
				r->ok = 1; /* cannot improve: at the minimum */
				break;
			}
		}
	}
	r->b = b;
	r->A = A;
	r->mu = mu;
	r->s = s;
	r->n = n;
	r->rms = n > 4 ? sqrt(cost / (n - 4)) : 0;
	r->lo = lo;
	r->hi = hi;
	if (!(isfinite(mu) && isfinite(s) && isfinite(A)))
		r->ok = 0;
}

/* Stage 2a of scan line i: find the peak near the predicted position,
 * initial centre and width from the half-maximum crossings, the fit window,
 * and the background slope on the flanks outside the window. */
static void fit_prepare(fine *f, int i, double pred, double radius, fitres *r)
{
	r->ok = 0;
	r->pre = 0;
	int c = (int)floor(pred + 0.5), R = (int)ceil(radius);
	f->base = c - R - PROF_EXT - 2;
	f->L = INT32_MAX;
	f->H = INT32_MIN;
	int slo = c - R, shi = c + R;
	load_range(f, i, slo - 1, shi + 1);
	const float *p = f->prof - f->base;
	if (f->H - f->L < 4)
		return;
	/* peak of the [1 2 1] smoothed profile; first within half the radius,
	 * which holds the stripe when the coarse curve is right: where a
	 * brighter ridge crosses the stripe and drifts away, its peak is the
	 * highest in the radius but not near the curve */
	int kpk = -1, ka = slo > f->L + 1 ? slo : f->L + 1, kb = shi < f->H - 1 ? shi : f->H - 1;
	float best = -FLT_MAX, lowest = FLT_MAX;
	int near = (int)ceil(0.5 * radius);
	for (int k = ka; k <= kb; k++) {
		float sm = p[k - 1] + 2 * p[k] + p[k + 1];
		lowest = sm < lowest ? sm : lowest;
		if (sm > best && abs(k - c) <= near) {
			best = sm;
			kpk = k;
		}
	}
	if (kpk < 0 || !(best - lowest > 4 * 6 * f->pnoise)) {
		/* nothing significant near the curve: the whole radius */
		best = -FLT_MAX;
		kpk = -1;
		for (int k = ka; k <= kb; k++) {
			float sm = p[k - 1] + 2 * p[k] + p[k + 1];
			if (sm > best) {
				best = sm;
				kpk = k;
			}
		}
	}
	if (kpk < 0)
		return;
	float peak = 0.25f * best;
	int E0 = 12;
	if (f->sat_fill && f->psat[kpk - f->base]) {
		/* the peak is in a clipped run of a laser signal plane: a wide
		 * stripe on a bright board clips over tens of px, more than the
		 * search window holds, and a run with no unclipped sample beside
		 * it still reads as the flag far above the profile. Load the whole
		 * run (up to PROF_EXT either side), start from its middle, and take
		 * the peak at the level where it clips. Off the grey path. */
		int a = kpk, b = kpk;
		for (int e = 12;; e += 12) {
			load_range(f, i, kpk - e, kpk + e);
			while (a - 1 >= f->L && f->psat[a - 1 - f->base])
				a--;
			while (b + 1 <= f->H && f->psat[b + 1 - f->base])
				b++;
			if ((a > f->L && b < f->H) || e >= PROF_EXT)
				break;
		}
		kpk = (a + b) / 2;
		if (kpk - 1 < f->L || kpk + 1 > f->H)
			return;
		peak = 0.25f * (p[kpk - 1] + 2 * p[kpk] + p[kpk + 1]);
		E0 = (b - a) / 2 + 12;
		E0 = E0 < PROF_EXT ? E0 : PROF_EXT;
	}
	/* baseline (minimum of the smoothed profile within +-E of the peak) and
	 * half-maximum crossings; E grows when the profile turns out wider */
	double yl = -1, yr = -1;
	int L = 0, H = 0;
	for (int E = E0, round = 0; round < 4; round++) {
		load_range(f, i, kpk - E, kpk + E);
		L = f->L > kpk - E ? f->L : kpk - E;
		H = f->H < kpk + E ? f->H : kpk + E;
		float bmin = FLT_MAX;
		for (int k = L + 1; k <= H - 1; k++) {
			float sm = 0.25f * (p[k - 1] + 2 * p[k] + p[k + 1]);
			if (sm < bmin)
				bmin = sm;
		}
		if (!(peak > bmin))
			return;
		float half = bmin + 0.5f * (peak - bmin);
		yl = yr = -1;
		float prevs = peak;
		for (int k = kpk - 1; k >= L + 1; k--) {
			float sm = 0.25f * (p[k - 1] + 2 * p[k] + p[k + 1]);
			if (sm < half) {
				yl = k + (half - sm) / (prevs - sm);
				break;
			}
			prevs = sm;
		}
		prevs = peak;
		for (int k = kpk + 1; k <= H - 1; k++) {
			float sm = 0.25f * (p[k - 1] + 2 * p[k] + p[k + 1]);
			if (sm < half) {
				yr = k - (half - sm) / (prevs - sm);
				break;
			}
			prevs = sm;
		}
		int need = yl < 0 || yr < 0 ? 2 * E : (int)ceil(3.5 * (yr - yl) / 2.3548 + 2);
		if (need <= E || E >= PROF_EXT)
			break;
		E = need < PROF_EXT ? need : PROF_EXT;
	}
	if (yl < 0 || yr < 0)
		return;
	/* flanks need loading too */
	{
		double sw = (yr - yl) / 2.3548;
		int reach = (int)ceil(4.5 * sw + 8);
		if (reach > PROF_EXT)
			reach = PROF_EXT;
		load_range(f, i, kpk - reach, kpk + reach);
		L = f->L;
		H = f->H;
	}
	double fw = (yr - yl) / 2.3548;
	r->s0 = sqrt(fmax(fw * fw - 0.5, 0.16));
	if (r->s0 > SMAX)
		return;
	r->mu0 = 0.5 * (yl + yr);
	r->hw = 0.5 * (yr - yl);
	r->kpk = kpk;
	/* background slope on the flanks [lo - F, lo) and (hi, hi + F] */
	int lo = (int)floor(r->mu0 - 3 * r->s0 - 1), hi = (int)ceil(r->mu0 + 3 * r->s0 + 1);
	int F = 6 + (int)(1.5 * r->s0);
	double n = 0, sk = 0, sp = 0, skk = 0, skp = 0;
	/* per side too: an edge has flat flanks at two levels, a ridge on a
	 * ramp has one line through both */
	double ns[2] = { 0, 0 }, ks[2] = { 0, 0 }, ps[2] = { 0, 0 };
	for (int k = lo - F; k <= hi + F; k++) {
		if (k >= lo && k <= hi) {
			k = hi;
			continue;
		}
		if (k < L || k > H || f->psat[k - f->base])
			continue;
		double dk = k - r->mu0;
		int side = k > hi;
		ns[side]++;
		ks[side] += dk;
		ps[side] += p[k];
		n++;
		sk += dk;
		sp += p[k];
		skk += dk * dk;
		skp += dk * p[k];
	}
	double sxx = skk - sk * sk / (n > 0 ? n : 1);
	if (n >= 6 && sxx > 0) {
		r->gfl = (skp - sk * sp / n) / sxx;
		r->gsxx = sxx;
	} else {
		r->gfl = NAN;
		r->gsxx = 0;
	}
	r->step = 0;
	r->step_sd = INFINITY;
	if (ns[0] >= 3 && ns[1] >= 3) {
		/* the within-side slopes: the joint line's residual means per side */
		double wl = 0, wr = 0, cl = ks[0] / ns[0], cr = ks[1] / ns[1];
		double sl = 0, sr = 0;
		for (int k = lo - F; k <= hi + F; k++) {
			if (k >= lo && k <= hi) {
				k = hi;
				continue;
			}
			if (k < L || k > H || f->psat[k - f->base])
				continue;
			double dk = k - r->mu0;
			if (k > hi) {
				wr += (dk - cr) * (dk - cr);
				sr += (dk - cr) * p[k];
			} else {
				wl += (dk - cl) * (dk - cl);
				sl += (dk - cl) * p[k];
			}
		}
		double gw = wl + wr > 0 ? (sl + sr) / (wl + wr) : 0; /* common within-side slope */
		r->step = (ps[1] / ns[1] - ps[0] / ns[0]) - gw * (cr - cl);
		r->step_sd = sqrt(1 / ns[0] + 1 / ns[1] + (wl + wr > 0 ? (cr - cl) * (cr - cl) / (wl + wr) : 0));
	}
	r->pre = 1;
}

/* Stage 2b: the Gaussian least-squares fit of the profile with the
 * (smoothed) background slope g removed. */
static void fit_solve(fine *f, int i, double g, fitres *r)
{
	r->ok = 0;
	double mu0 = r->mu0, s0 = r->s0;
	int lo0 = (int)floor(mu0 - 3 * s0 - 1), hi0 = (int)ceil(mu0 + 3 * s0 + 1);
	int extra = (int)(1.5 * s0) + 4; /* the clipped-top window below stays inside */
	f->base = lo0 - extra - 10;
	f->L = INT32_MAX;
	f->H = INT32_MIN;
	load_range(f, i, lo0 - extra, hi0 + extra);
	int L = f->L, H = f->H;
	float *p = f->prof - f->base;
	if (g != 0)
		for (int k = L; k <= H; k++)
			p[k] -= (float)(g * (k - mu0));
	/* a clipped top: width and amplitude from the plateau and the half-level
	 * crossings, window beyond the plateau */
	double A0sat = 0, half = 3 * s0;
	int kc0 = (int)floor(mu0 + 0.5);
	if (kc0 >= L && kc0 <= H && f->psat[kc0 - f->base]) {
		int pl = kc0, pr = kc0;
		while (pl - 1 >= L && f->psat[pl - 1 - f->base])
			pl--;
		while (pr + 1 <= H && f->psat[pr + 1 - f->base])
			pr++;
		double xs = 0.5 * (pr - pl + 1);
		if (!clipped_run_is_laser(f, i, pl, pr, L, H))
			return; /* white light over the clip, not the laser's clipped top */
		if (r->hw > xs) {
			s0 = sqrt(fmax((r->hw * r->hw - xs * xs) / (2 * M_LN2), 0.25));
			double bb = 0.5 * (p[L] + p[H]);
			double top = f->sat_fill ? p[kc0] : f->sat; /* the level where it clips */
			A0sat = (top - bb) * exp(fmin(xs * xs / (2 * s0 * s0), 20));
			half = fmax(3 * s0, xs + 2.5 * s0);
		}
	}
	for (int pass = 0; pass < 2; pass++) {
		int lo = (int)floor(mu0 - half - 1), hi = (int)ceil(mu0 + half + 1);
		if (hi - lo < 8) {
			lo = (int)floor(mu0) - 4;
			hi = lo + 9;
		}
		if (lo < L)
			lo = L;
		if (hi > H)
			hi = H;
		if (hi - lo < 6)
			return;
		double b0 = 0.5 * (p[lo] + p[hi]);
		int kc = (int)floor(mu0 + 0.5);
		if (kc < lo)
			kc = lo;
		if (kc > hi)
			kc = hi;
		double A0 = p[kc] - b0;
		if (f->psat[kc - f->base])
			A0 = A0sat > A0 ? A0sat - (b0 - 0.5 * (p[L] + p[H])) : 1.5 * A0;
		gauss_fit(f, lo, hi, b0, A0 > 1 ? A0 : 1, mu0, s0, r);
		if (!r->ok)
			return;
		if (fabs(r->s - s0) < 0.25 * s0 || pass == 1)
			break;
		mu0 = r->mu;
		s0 = r->s;
		half = fmax(half, 3 * s0);
	}
}

/* out[i] = median of the valid (non-NaN) val[j], |j - c| <= nb, for the
 * centre c of i's chunk of cs values, interpolated linearly between chunk
 * centres; NaN where a chunk has fewer than 4 valid values. out may be val. */
static void local_medians(const float *val, int n, int nb, int cs, float *cm, float *out)
{
	float buf[64];
	int nchunk = (n + cs - 1) / cs;
	for (int c = 0; c < nchunk; c++) {
		int ctr = c * cs + cs / 2, cnt = 0;
		for (int j = ctr - nb; j <= ctr + nb && cnt < 64; j++)
			if (j >= 0 && j < n && !isnan(val[j]))
				buf[cnt++] = val[j];
		cm[c] = cnt >= 4 ? lc_detect_select_k(buf, cnt, cnt / 2) : NAN;
	}
	for (int i = 0; i < n; i++) {
		double fc = (double)(i - cs / 2) / cs;
		int c0 = (int)floor(fc);
		double t = fc - c0;
		if (c0 < 0) {
			c0 = 0;
			t = 0;
		}
		if (c0 >= nchunk - 1) {
			c0 = nchunk - 1;
			t = 0;
		}
		float m0 = cm[c0], m1 = cm[c0 + 1 < nchunk ? c0 + 1 : c0];
		if (isnan(m1))
			m1 = m0;
		if (isnan(m0))
			m0 = m1;
		out[i] = (float)((1 - t) * m0 + t * m1);
	}
}

/* ---------- driver ---------- */

static int ensure_chain(chain *c, size_t n)
{
	void *a = realloc(c->i, n * sizeof *c->i), *b = NULL, *e = NULL, *g = NULL;
	if (a)
		c->i = a;
	b = realloc(c->k, n * sizeof *c->k);
	if (b)
		c->k = b;
	e = realloc(c->w, n * sizeof *c->w);
	if (e)
		c->w = e;
	g = realloc(c->keep, n);
	if (g)
		c->keep = g;
	return a && b && e && g ? 0 : LC_ENOMEM;
}

static int push_point(lc_stripe_result *res, double u, double v, double w, double s)
{
	if (res->n == res->cap) {
		size_t cap = res->cap ? 2 * res->cap : 256;
		lc_stripe_point *p = realloc(res->pts, cap * sizeof *p);
		if (!p)
			return LC_ENOMEM;
		res->pts = p;
		res->cap = cap;
	}
	res->pts[res->n++] = (lc_stripe_point){ u, v, w, s };
	return 0;
}


/* Chain helpers for the rival search. */
static int chain_accepted(const chain *ch, int min_blocks)
{
	return ch->n >= 3 && ch->nkept >= 3 && ch->i1 - ch->i0 + 1 >= min_blocks;
}

/* k of chain ch at coarse scan index i: its polynomial inside its extent, a
 * straight continuation of its ends outside. */
static double chain_k_at(const chain *ch, double i)
{
	if (i < ch->i0)
		return poly_eval(ch, ch->i0) + poly_slope(ch, ch->i0) * (i - ch->i0);
	if (i > ch->i1)
		return poly_eval(ch, ch->i1) + poly_slope(ch, ch->i1) * (i - ch->i1);
	return poly_eval(ch, i);
}

/* The best chain of orientation c that is not `own`: the candidates on own's
 * curve (or its straight continuation: the same stripe beyond a long gap)
 * are masked while the chain search runs again. 0, 1 when there is none,
 * LC_ENOMEM. */
/* Whether candidate (i, k) belongs to chain own: near its curve (or the
 * curve's straight continuation: the same stripe beyond a long gap), or
 * near the line through its nodes (where a bend left the curve). */
static int on_chain(const chain *own, int i, double k)
{
	double out = i < own->i0 ? own->i0 - i : i > own->i1 ? i - own->i1 : 0;
	if (fabs(k - chain_k_at(own, i)) <= EXCL + 0.05 * out)
		return 1;
	if (own->n < 2 || i < own->i[0] || i > own->i[own->n - 1])
		return 0;
	int j = 0;
	while (j + 1 < own->n && own->i[j + 1] < i)
		j++;
	if (j + 1 >= own->n)
		return fabs(k - own->k[j]) <= EXCL;
	double t = own->i[j + 1] > own->i[j] ? (double)(i - own->i[j]) / (own->i[j + 1] - own->i[j]) : 0;
	return fabs(k - (own->k[j] + t * (own->k[j + 1] - own->k[j]))) <= EXCL;
}

/* Drop the candidates on own's curve for good (a chain that is not the stripe). */
static void drop_chain(lc_stripe_detector *d, const coarse *c, const chain *own)
{
	for (int i = 0; i < c->NI; i++)
		for (int j = 0; j < d->ncand[i]; j++) {
			cand *cj = &d->cands[(size_t)i * KCAND + j];
			if (on_chain(own, i, cj->k))
				cj->score = -1e6f;
		}
}

static int build_rival(lc_stripe_detector *d, const coarse *c, const chain *own, chain *rv)
{
	size_t n = (size_t)c->NI * KCAND;
	if (grow((void **)&d->saved, &d->savedcap, n, sizeof *d->saved))
		return LC_ENOMEM;
	int masked = 0;
	for (int i = 0; i < c->NI; i++)
		for (int j = 0; j < d->ncand[i]; j++) {
			cand *cj = &d->cands[(size_t)i * KCAND + j];
			d->saved[(size_t)i * KCAND + j] = cj->score;
			if (on_chain(own, i, cj->k)) {
				cj->score = -1e6f; /* never part of a best chain */
				masked++;
			}
		}
	int rc = masked ? build_chain(d, c, rv) : -1;
	for (int i = 0; i < c->NI; i++)
		for (int j = 0; j < d->ncand[i]; j++)
			d->cands[(size_t)i * KCAND + j].score = d->saved[(size_t)i * KCAND + j];
	return rc == 0 ? 0 : 1; /* 1: no rival */
}

/* Pixel position of node j of chain ch of orientation m. */
static void chain_node_px(const chain *ch, int m, int j, double *u, double *v)
{
	double a = BLK * ch->i[j] + 1.5, b = BLK * ch->k[j] + 1.5;
	*u = m == 0 ? a : b;
	*v = m == 0 ? b : a;
}

/* Whether chain a (orientation ma) lies on chain b (orientation mb): most
 * of a's kept nodes within EXCL + 1 blocks of b's curve. */
static int same_stripe(const chain *a, int ma, const chain *b, int mb)
{
	int near = 0, cnt = 0;
	for (int j = 0; j < a->n; j++) {
		if (!a->keep[j])
			continue;
		double u, v;
		chain_node_px(a, ma, j, &u, &v);
		double i = ((mb == 0 ? u : v) - 1.5) / BLK, k = ((mb == 0 ? v : u) - 1.5) / BLK;
		cnt++;
		near += fabs(k - chain_k_at(b, i)) <= EXCL + 1;
	}
	return cnt > 0 && 2 * near >= cnt;
}

/* Whether chain ch (orientation m) runs along the predicted curve: its
 * direction (first to last kept node) within BAND_ANGLE of the direction of
 * the prediction's segment nearest its middle. Chains under 3 kept nodes
 * fit anything. */
static int chain_fits_band(const chain *ch, int m, const lc_stripe_opts *o)
{
	int j0 = -1, j1 = -1;
	for (int j = 0; j < ch->n; j++)
		if (ch->keep[j]) {
			j0 = j0 < 0 ? j : j0;
			j1 = j;
		}
	if (j0 < 0 || j1 - j0 < 2)
		return 1;
	double u0, v0, u1, v1;
	chain_node_px(ch, m, j0, &u0, &v0);
	chain_node_px(ch, m, j1, &u1, &v1);
	double um = 0.5 * (u0 + u1), vm = 0.5 * (v0 + v1), best = INFINITY, pdx = 1, pdy = 0;
	for (size_t i = 0; i + 1 < o->predict_n; i++) {
		const double *a = o->predict + 2 * i, *b = a + 2;
		double dx = b[0] - a[0], dy = b[1] - a[1], l2 = dx * dx + dy * dy;
		double t = l2 > 0 ? ((um - a[0]) * dx + (vm - a[1]) * dy) / l2 : 0;
		t = t < 0 ? 0 : t > 1 ? 1 : t;
		double dd = hypot(um - a[0] - t * dx, vm - a[1] - t * dy);
		if (dd < best && l2 > 0) {
			best = dd;
			pdx = dx;
			pdy = dy;
		}
	}
	double cx = u1 - u0, cy = v1 - v0;
	double cosang = fabs(cx * pdx + cy * pdy) / (hypot(cx, cy) * hypot(pdx, pdy));
	return cosang >= cos(BAND_ANGLE * M_PI / 180);
}

/* Validate the options of lc_stripe_detect. */
static int check_opts(const lc_image *img, const lc_stripe_opts *o, lc_diag *diag)
{
	if (o->laser_color < LC_LASER_WHITE || o->laser_color > LC_LASER_BLUE)
		return lc_fail(diag, LC_EINVAL, "detect: laser colour %d (white, red, green or blue)", o->laser_color);
	if (o->predict_n == 1 || (o->predict_n >= 2 && (!o->predict || !(o->predict_halfwidth > 0) ||
							 !isfinite(o->predict_halfwidth))))
		return lc_fail(diag, LC_EINVAL, "detect: a prediction needs 2 or more points and a half-width > 0");
	for (size_t j = 0; j < 2 * o->predict_n; j++)
		if (!isfinite(o->predict[j]) || fabs(o->predict[j]) > 1e7)
			return lc_fail(diag, LC_EINVAL, "detect: prediction point %zu is not a finite pixel position", j / 2);
	for (int j = 0; j < 4; j++)
		if (!isfinite(o->roi[j]))
			return lc_fail(diag, LC_EINVAL, "detect: the region of interest is not finite");
	if (o->roi[2] > 0 && o->roi[3] > 0 &&
	    (o->roi[0] >= img->width || o->roi[1] >= img->height || o->roi[0] + o->roi[2] <= 0 ||
	     o->roi[1] + o->roi[3] <= 0))
		return lc_fail(diag, LC_EINVAL, "detect: the region of interest %g,%g,%g,%g is outside the %dx%d image",
			       o->roi[0], o->roi[1], o->roi[2], o->roi[3], img->width, img->height);
	return 0;
}

static int in_roi(const lc_stripe_opts *o, double u, double v)
{
	return !(o->roi[2] > 0 && o->roi[3] > 0) ||
	       (u >= o->roi[0] - 0.5 && v >= o->roi[1] - 0.5 && u <= o->roi[0] + o->roi[2] - 0.5 &&
		v <= o->roi[1] + o->roi[3] - 0.5);
}

static int refine_chain(lc_stripe_detector *d, const lc_image *img, const lc_image *bg, double saturation,
			const lc_stripe_opts *opts, int m, const chain *ch, double pnoise, lc_stripe_result *res,
			lc_diag *diag);

/* The detector on a grey frame (or a laser signal plane): coarse chains,
 * rivals, then the fine stage of the chosen chain (of the rival if the
 * chosen one gives no stripe). */
static int detect_grey(lc_stripe_detector *d, const lc_image *img, const lc_image *bg, double saturation,
		       const lc_stripe_opts *opts, lc_stripe_result *res, lc_diag *diag)
{
	int W = img->width, H = img->height, NX = W / BLK, NY = H / BLK;
	if (NX < 2 * RSTEP + 3 || NY < 2 * RSTEP + 3)
		return 0; /* too small to hold a stripe */
	size_t nD = (size_t)NX * NY;
	if (grow((void **)&d->D, &d->Dcap, nD, sizeof *d->D) ||
	    grow((void **)&d->R, &d->Rcap, nD, sizeof *d->R) ||
	    grow((void **)&d->acc, &d->acccap, (size_t)W + 16, sizeof *d->acc))
		return lc_fail(diag, LC_ENOMEM, "detect: out of memory");
	if (img->bits == 8) {
		block_sums8(img, 1, d->D, NX, NY, d->acc);
		if (bg)
			block_sums8(bg, -1, d->D, NX, NY, d->acc);
	} else {
		block_sums16(img, 1, d->D, NX, NY);
		if (bg)
			block_sums16(bg, -1, d->D, NX, NY);
	}
	/* noise of the coarse response, from a subsample (median absolute value) */
	size_t nsamp = 0, maxs = 1536;
	if (grow((void **)&d->tmp, &d->tcap, maxs + 16, sizeof *d->tmp))
		return lc_fail(diag, LC_ENOMEM, "detect: out of memory");
	size_t stepS = nD / maxs + 1;
	for (size_t q = 0; q < nD && nsamp < maxs; q += stepS) {
		int X = (int)(q % NX), Y = (int)(q / NX);
		if (Y < RSTEP || Y >= NY - RSTEP)
			continue;
		const int32_t *Dp = d->D + (size_t)Y * NX + X;
		d->tmp[nsamp++] = fabsf((float)(2 * Dp[0] - Dp[-RSTEP * NX] - Dp[RSTEP * NX]));
	}
	float rnoise = nsamp ? 1.4826f * lc_detect_select_k(d->tmp, (int)nsamp, (int)nsamp / 2) : 0;
	float rfloor = 4 * 2.449f * 0.5f; /* 0.5 DN of pixel noise */
	if (rnoise < rfloor)
		rnoise = rfloor;
	float thr = (float)opts->min_snr * rnoise;

	/* both orientations: 0 = scan columns (stripe ~horizontal), 1 = scan rows */
	coarse co[2] = {
		{ d->D, NX, NY, 1, NX },
		{ d->D, NY, NX, NX, 1 },
	};
	int NImax = NX > NY ? NX : NY;
	if (grow((void **)&d->cands, &d->ccap, (size_t)NImax * KCAND, sizeof *d->cands))
		return lc_fail(diag, LC_ENOMEM, "detect: out of memory");
	if (grow((void **)&d->ncand, &d->ncap, (size_t)NImax, sizeof *d->ncand) ||
	    grow((void **)&d->S, &d->Scap, (size_t)NImax * KCAND, sizeof *d->S) ||
	    grow((void **)&d->prev, &d->prevcap, (size_t)NImax * KCAND, sizeof *d->prev))
		return lc_fail(diag, LC_ENOMEM, "detect: out of memory");
	if ((size_t)NImax + 1 > d->chcap) {
		if (ensure_chain(&d->ch[0], (size_t)NImax + 1) || ensure_chain(&d->ch[1], (size_t)NImax + 1) ||
		    ensure_chain(&d->rv[0], (size_t)NImax + 1) || ensure_chain(&d->rv[1], (size_t)NImax + 1))
			return lc_fail(diag, LC_ENOMEM, "detect: out of memory");
		d->chcap = (size_t)NImax + 1;
	}
	/* where candidates may be: the region of interest and the predicted band */
	const unsigned char *mask = NULL;
	int use_roi = opts->roi[2] > 0 && opts->roi[3] > 0, use_band = opts->predict_n >= 2;
	if (use_roi || use_band) {
		if (grow((void **)&d->mask, &d->maskcap, nD, 1))
			return lc_fail(diag, LC_ENOMEM, "detect: out of memory");
		memset(d->mask, use_band ? 0 : 1, nD);
		if (use_band)
			lc_detect_band_mask(opts->predict, opts->predict_n, opts->predict_halfwidth + 1.5 * BLK,
					    1.5 * BLK, BLK, NX, NY, d->mask);
		if (use_roi)
			for (int Y = 0; Y < NY; Y++)
				for (int X = 0; X < NX; X++)
					if (!in_roi(opts, BLK * X + 1.5, BLK * Y + 1.5))
						d->mask[(size_t)Y * NX + X] = 0;
		mask = d->mask;
	}
	int ok[2], rok[2] = { 0, 0 };
	int min_blocks = opts->min_length / BLK;
	for (int mm = 0; mm < 2; mm++) {
		find_candidates(&co[mm], mm, NX, NY, d->R, thr, 1.0f / rnoise, mask, d->cands, d->ncand);
		ok[mm] = build_chain(d, &co[mm], &d->ch[mm]) == 0 && chain_accepted(&d->ch[mm], min_blocks);
		/* a chain across the predicted band is not the stripe: the next one may be */
		for (int tries = 0; ok[mm] && use_band && !chain_fits_band(&d->ch[mm], mm, opts) && tries < 4; tries++) {
			drop_chain(d, &co[mm], &d->ch[mm]);
			ok[mm] = build_chain(d, &co[mm], &d->ch[mm]) == 0 && chain_accepted(&d->ch[mm], min_blocks);
		}
		if (ok[mm] && use_band && !chain_fits_band(&d->ch[mm], mm, opts))
			ok[mm] = 0;
		if (ok[mm] && opts->ambiguity <= 1) {
			int rc = build_rival(d, &co[mm], &d->ch[mm], &d->rv[mm]);
			if (rc == LC_ENOMEM)
				return lc_fail(diag, LC_ENOMEM, "detect: out of memory");
			rok[mm] = rc == 0 && chain_accepted(&d->rv[mm], min_blocks) &&
				  (!use_band || chain_fits_band(&d->rv[mm], mm, opts));
		}
	}
	if (!ok[0] && !ok[1])
		return 0;
	int m = ok[0] && (!ok[1] || d->ch[0].score >= d->ch[1].score) ? 0 : 1;
	int o = 1 - m;
	if (ok[o] && d->ch[m].mean_slope > 1.05 && d->ch[o].mean_slope <= 1.05 &&
	    d->ch[o].score >= 0.4 * d->ch[m].score)
		m = o;
	o = 1 - m;
	chain *ch = &d->ch[m];
	/* the strongest rival: the other chain of this orientation, the other
	 * orientation's chains unless they are this stripe seen across. A rival
	 * stripe seen in both orientations counts with its stronger view: a
	 * steep stripe scanned by columns is only a fragment (its rows give the
	 * whole), and the fragment's score alone hid a laser crossing a lamp line. */
	const chain *rival = NULL;
	int rival_m = m;
	if (rok[m])
		rival = &d->rv[m];
	const chain *oc[2] = { ok[o] ? &d->ch[o] : NULL, rok[o] ? &d->rv[o] : NULL };
	for (int q = 0; q < 2; q++)
		if (oc[q] && !same_stripe(oc[q], o, ch, m) && (!rival || oc[q]->score > rival->score)) {
			rival = oc[q];
			rival_m = o;
		}
	res->rival = rival ? rival->score / ch->score : 0;
	if (rival && res->rival >= opts->ambiguity) {
		res->ambiguous = 1;
		double u0, v0, u1, v1;
		int j0 = 0, j1 = rival->n - 1;
		chain_node_px(rival, rival_m, j0, &u0, &v0);
		chain_node_px(rival, rival_m, j1, &u1, &v1);
		snprintf(res->why, sizeof res->why,
			 "a second stripe candidate with %.0f%% of the evidence of the one chosen, from (%.0f, %.0f) to (%.0f, %.0f)",
			 100 * res->rival, u0, v0, u1, v1);
	}
	/* the pixel noise: rnoise is that of 2 D - D - D on 4x4 block sums, sqrt(6 x 16) pixel sigmas */
	double pnoise = rnoise / 9.8;
	int rc = refine_chain(d, img, bg, saturation, opts, m, ch, pnoise, res, diag);
	if (rc < 0 || res->n > 0 || !rival)
		return rc;
	/* nothing on the chosen chain (an edge, a speck): the rival, said so */
	size_t edges = res->edge_like;
	rc = refine_chain(d, img, bg, saturation, opts, rival_m, rival, pnoise, res, diag);
	res->edge_like += edges;
	if (rc == 0 && res->n > 0) {
		res->ambiguous = 1;
		snprintf(res->why, sizeof res->why,
			 "the strongest candidate gave no stripe (%zu edge-like profiles); the next one (%.0f%% of its evidence) did",
			 edges, 100 * res->rival);
	}
	return rc;
}

static int refine_chain(lc_stripe_detector *d, const lc_image *img, const lc_image *bg, double saturation,
			const lc_stripe_opts *opts, int m, const chain *ch, double pnoise, lc_stripe_result *res,
			lc_diag *diag)
{
	int W = img->width, H = img->height;
	int use_roi = opts->roi[2] > 0 && opts->roi[3] > 0, use_band = opts->predict_n >= 2;
	res->n = 0;
	res->vertical = m;
	res->edge_like = 0;
	res->off_band = 0;
	/* stage 2 */
	fine f = { .img = img, .bg = bg };
	f.NI = m == 0 ? W : H;
	f.NK = m == 0 ? H : W;
	f.istep = m == 0 ? 1 : (ptrdiff_t)img->stride;
	f.kstep = m == 0 ? (ptrdiff_t)img->stride : 1;
	if (bg && bg->stride != img->stride)
		return lc_fail(diag, LC_EINVAL, "detect: background stride differs from the image");
	f.sat = (float)(saturation > 0 ? saturation : img->maxval);
	f.sat_fill = img == &d->sig;
	if (f.sat_fill && d->color != LC_LASER_WHITE) {
		f.rgb = d->rgb;
		f.rgb_bg = d->rgb_bg;
		f.lc = d->color - 1;
	}
	f.vertical = m;
	f.pnoise = (float)pnoise;
	double radius = 6 + 2 * BLK * ch->resid;
	size_t plen = (size_t)fmax(2 * (radius + PROF_EXT) + 16, 20 * SMAX + 64);
	if (grow((void **)&d->prof, &d->pcap, plen, sizeof *d->prof))
		return lc_fail(diag, LC_ENOMEM, "detect: out of memory");
	if (grow((void **)&d->psat, &d->psatcap, d->pcap, 1))
		return lc_fail(diag, LC_ENOMEM, "detect: out of memory");
	f.prof = d->prof;
	f.psat = d->psat;
	f.cap = (int)d->pcap;
	int ia = BLK * ch->i0 - BLK, ib = BLK * ch->i1 + 2 * BLK - 1;
	if (ia < 0)
		ia = 0;
	if (ib > f.NI - 1)
		ib = f.NI - 1;
	int nf = ib - ia + 1;
	if (grow((void **)&d->fits, &d->fcap, (size_t)nf, sizeof *d->fits) ||
	    grow((void **)&d->tmp, &d->tcap, (size_t)nf + 16, sizeof *d->tmp))
		return lc_fail(diag, LC_ENOMEM, "detect: out of memory");
	/* scratch: 6 float arrays of nf values plus chunk medians */
	enum { NB = 16, CS = 16 };
	int nchunk = (nf + CS - 1) / CS;
	size_t need = (6 * (size_t)nf + (size_t)nchunk + 64) * sizeof(float) + (size_t)nf;
	if (grow((void **)&d->scratch, &d->scap, need, 1))
		return lc_fail(diag, LC_ENOMEM, "detect: out of memory");
	float *va = (float *)(void *)d->scratch, *vb = va + nf, *vc = vb + nf, *vd = vc + nf;
	float *ve = vd + nf, *vf = ve + nf, *cm = vf + nf;
	unsigned char *drop = (unsigned char *)(cm + nchunk + 16);

	/* stage 2a: peaks, initial estimates, flank slopes */
	for (int i = ia; i <= ib; i++) {
		fitres *r = &d->fits[i - ia];
		double ic = (i - 1.5) / BLK; /* coarse scan coordinate */
		r->pred = BLK * poly_eval(ch, ic) + 1.5;
		r->slope = poly_slope(ch, ic);
		r->ok = 0;
		r->pre = 0;
		if (r->pred < -radius || r->pred > f.NK - 1 + radius)
			continue;
		fit_prepare(&f, i, r->pred, radius, r);
		va[i - ia] = r->pre && isfinite(r->gfl) ? (float)r->gfl : NAN;
	}
	/* the background slope, smoothed along the stripe */
	local_medians(va, nf, NB, CS, cm, vb);
	/* stage 2b: the fits */
	int nrms = 0;
	for (int i = ia; i <= ib; i++) {
		fitres *r = &d->fits[i - ia];
		if (!r->pre)
			continue;
		r->g = isfinite(vb[i - ia]) ? vb[i - ia] : 0;
		fit_solve(&f, i, r->g, r);
		if (r->ok && r->A > 0)
			d->tmp[nrms++] = (float)r->rms;
	}
	if (nrms == 0)
		return 0;
	double noise = lc_detect_select_k(d->tmp, nrms, nrms / 2);
	if (noise < 0.3)
		noise = 0.3;
	res->noise = noise;

	/* validation, pass 1: each fit on its own (including a flank slope
	 * that disagrees with its neighbours: something else is next to the stripe) */
	for (int i = ia; i <= ib; i++) {
		fitres *r = &d->fits[i - ia];
		if (!r->ok)
			continue;
		double cs = 1 / sqrt(1 + r->slope * r->slope);
		double wperp = r->s * cs;
		double sig = r->A * sqrt(r->s * 1.7725) / noise;
		double gsig = r->gsxx > 0 ? noise / sqrt(r->gsxx) : INFINITY;
		int flank_bad = isfinite(r->gfl) && fabs(r->gfl - r->g) > 5 * gsig + 0.02 * r->A / r->s;
		/* a step between the flank levels: an edge (or a stripe on one) */
		int edge = fabs(r->step) > EDGE_STEP * r->A + 5 * noise * r->step_sd;
		int good = r->A > 0 && wperp >= opts->min_width && wperp <= opts->max_width &&
			   fabs(r->mu - r->pred) <= radius + 1 && sig >= opts->min_significance &&
			   r->mu - r->lo >= 1.5 * r->s && r->hi - r->mu >= 1.5 * r->s &&
			   r->mu >= 0 && r->mu <= f.NK - 1 && !flank_bad && !edge;
		if (good && (use_band || use_roi)) {
			double u = m == 0 ? i : r->mu, v = m == 0 ? r->mu : i;
			int beyond = 0, off = 0;
			if (use_band) {
				off = lc_stripe_band_distance(opts->predict, opts->predict_n, u, v, &beyond) >
				      opts->predict_halfwidth;
				res->off_band += off && !beyond;
			}
			good = in_roi(opts, u, v) && !off && !beyond;
		}
		if (!good) {
			r->ok = 0;
			res->rejected++;
			res->edge_like += edge;
		}
	}
	/* pass 2: consistency with the neighbours (position, width, amplitude, residual) */
	for (int i = ia; i <= ib; i++) {
		const fitres *q = &d->fits[i - ia];
		int okq = q->ok;
		va[i - ia] = okq ? (float)(q->mu - q->pred) : NAN;
		vc[i - ia] = okq ? (float)q->s : NAN;
		vd[i - ia] = okq ? (float)q->A : NAN;
		ve[i - ia] = okq ? (float)q->rms : NAN;
	}
	local_medians(va, nf, NB, CS, cm, vb);
	local_medians(vc, nf, NB, CS, cm, vc);
	local_medians(vd, nf, NB, CS, cm, vf);
	local_medians(ve, nf, NB, CS, cm, ve);
	for (int i = ia; i <= ib; i++) {
		fitres *r = &d->fits[i - ia];
		int j = i - ia;
		drop[j] = 0;
		if (!r->ok)
			continue;
		if (isnan(vb[j])) {
			drop[j] = 1; /* no neighbours */
			continue;
		}
		double sp = 1.1 * sqrt(r->s) * noise / r->A;
		double e = fabs((r->mu - r->pred) - vb[j]);
		if (e > fmax(1.0, 5 * sp) || r->s < 0.6 * vc[j] || r->s > 1.6 * vc[j] || r->A > 3 * vf[j] ||
		    (r->rms > 3 * ve[j] && r->rms > 2 * noise))
			drop[j] = 1;
	}
	for (int i = ia; i <= ib; i++) {
		fitres *r = &d->fits[i - ia];
		if (r->ok && drop[i - ia]) {
			r->ok = 0;
			res->rejected++;
		}
	}
	/* with a prediction: the centres must run along it (a brighter ridge
	 * crossing the band at an angle is followed for a stretch by the chain
	 * and the fits): the local direction of the accepted centres against
	 * the predicted curve's */
	if (use_band) {
		for (int i = ia; i <= ib; i++) {
			fitres *r = &d->fits[i - ia];
			drop[i - ia] = 0;
			if (!r->ok)
				continue;
			double sn = 0, si = 0, sk = 0, sii = 0, sik = 0;
			for (int j = i - 8; j <= i + 8; j++) {
				if (j < ia || j > ib || !d->fits[j - ia].ok)
					continue;
				double x = j - i, y = d->fits[j - ia].mu;
				sn++;
				si += x;
				sk += y;
				sii += x * x;
				sik += x * y;
			}
			double den = sn * sii - si * si;
			if (sn < 6 || !(den > 0))
				continue;
			double slope = (sn * sik - si * sk) / den; /* dk/di */
			double u = m == 0 ? i : r->mu, v = m == 0 ? r->mu : i;
			double tx, ty;
			lc_detect_band_tangent(opts->predict, opts->predict_n, u, v, &tx, &ty);
			double ci = m == 0 ? tx : ty, ck = m == 0 ? ty : tx; /* the tangent in (i, k) */
			double cosang = fabs(ci + slope * ck) / (hypot(ci, ck) * hypot(1, slope));
			if (cosang < cos(BAND_ANGLE * 1.5 * M_PI / 180))
				drop[i - ia] = 1;
		}
		for (int i = ia; i <= ib; i++)
			if (d->fits[i - ia].ok && drop[i - ia]) {
				d->fits[i - ia].ok = 0;
				res->rejected++;
			}
	}
	/* runs of accepted fits (gaps of up to 4 scan lines): trim faint ends
	 * (the cap of a stripe that ends), drop short runs and runs whose
	 * amplitude envelope is a bump (a blob seen as a short stripe) */
	int nacc = 0;
	for (int i = ia; i <= ib;) {
		if (!d->fits[i - ia].ok) {
			i++;
			continue;
		}
		int j0 = i, j1 = i, last = i;
		for (int j = i + 1; j <= ib && j - last <= 5; j++)
			if (d->fits[j - ia].ok)
				last = j1 = j;
		i = j1 + 1;
		int cnt = 0;
		for (int j = j0; j <= j1; j++)
			if (d->fits[j - ia].ok)
				va[cnt++] = (float)d->fits[j - ia].A;
		float medA = lc_detect_select_k(va, cnt, cnt / 2);
		float p90 = lc_detect_select_k(va, cnt, (int)(0.9 * (cnt - 1)));
		cnt = 0;
		for (int j = j0; j <= j1; j++)
			if (d->fits[j - ia].ok)
				vb[cnt++] = (float)d->fits[j - ia].s;
		double smed = lc_detect_select_k(vb, cnt, cnt / 2); /* profile sigma along the scan lines */
		/* a stripe that ends has a cap: a few faint fits (within ~2.5 sigma) */
		int maxtrim = (int)ceil(2.5 * smed);
		for (int end = 0; end < 2; end++)
			for (int k = 0; k < maxtrim && k < cnt / 3; k++) {
				int j = end == 0 ? j0 : j1;
				while (j >= j0 && j <= j1 && !d->fits[j - ia].ok)
					j += end == 0 ? 1 : -1;
				if (j < j0 || j > j1)
					break;
				fitres *r = &d->fits[j - ia];
				if (r->A >= 0.85 * medA)
					break;
				r->ok = 0;
				res->rejected++;
				if (end == 0)
					j0 = j + 1;
				else
					j1 = j - 1;
			}
		/* a stripe keeps its amplitude over a long stretch (it may change at
		 * an edge of the surface); a blob, even several in a row, is bright
		 * over a few sigma only */
		int nhigh = 0;
		cnt = 0;
		for (int j = j0; j <= j1; j++)
			if (d->fits[j - ia].ok) {
				cnt++;
				nhigh += d->fits[j - ia].A >= 0.5 * p90;
			}
		int keep = cnt >= 8 && nhigh >= 8 && nhigh >= 5 * smed;
		if (!keep) {
			for (int j = j0; j <= j1; j++)
				if (d->fits[j - ia].ok) {
					d->fits[j - ia].ok = 0;
					res->rejected++;
				}
		} else {
			nacc += cnt;
		}
	}
	if (nacc < opts->min_length / 3)
		return 0;
	for (int i = ia; i <= ib; i++) {
		fitres *r = &d->fits[i - ia];
		if (!r->ok)
			continue;
		double cs = 1 / sqrt(1 + r->slope * r->slope);
		double u = m == 0 ? i : r->mu, v = m == 0 ? r->mu : i;
		if (push_point(res, u, v, r->s * cs, r->A))
			return lc_fail(diag, LC_ENOMEM, "detect: out of memory");
	}
	return 0;
}

int lc_stripe_detect(lc_stripe_detector *d, const lc_image *img, const lc_stripe_opts *opts,
		     lc_stripe_result *res, lc_diag *diag)
{
	lc_stripe_opts defo;
	if (!opts) {
		lc_stripe_opts_default(&defo);
		opts = &defo;
	}
	res->n = 0;
	res->vertical = 0;
	res->noise = 0;
	res->rejected = 0;
	res->ambiguous = 0;
	res->why[0] = 0;
	res->rival = 0;
	res->edge_like = 0;
	res->off_band = 0;
	if (!img || !img->data || (img->bits != 8 && img->bits != 16) || img->width < 1 || img->height < 1 ||
	    (lc_image_nchannels(img) != 1 && lc_image_nchannels(img) != 3))
		return lc_fail(diag, LC_EINVAL, "detect: bad image");
	const lc_image *bg = opts->background;
	if (bg && (bg->width != img->width || bg->height != img->height || bg->bits != img->bits ||
		   lc_image_nchannels(bg) != lc_image_nchannels(img)))
		return lc_fail(diag, LC_EINVAL,
			       "detect: background %dx%d %d-bit %s does not match the image %dx%d %d-bit %s",
			       bg->width, bg->height, bg->bits, lc_image_nchannels(bg) == 3 ? "RGB" : "grey",
			       img->width, img->height, img->bits, lc_image_nchannels(img) == 3 ? "RGB" : "grey");
	LC_TRY(check_opts(img, opts, diag));
	lc_stripe_opts o = *opts;
	if (!(o.ambiguity > 0)) {
		int told = bg || o.predict_n >= 2 || (lc_image_nchannels(img) == 3 && o.laser_color != LC_LASER_WHITE);
		o.ambiguity = told ? 0.5 : 0.05;
	}
	if (lc_image_nchannels(img) == 1)
		return detect_grey(d, img, bg, o.saturation, &o, res, diag);
	double flag;
	LC_TRY(lc_detect_signal_plane(img, bg, o.laser_color, o.saturation, &d->sig, &flag, diag));
	d->rgb = img;
	d->rgb_bg = bg;
	d->color = o.laser_color;
	int rc = detect_grey(d, &d->sig, NULL, flag, &o, res, diag);
	d->rgb = d->rgb_bg = NULL;
	return rc;
}

int lc_stripe_detect_once(const lc_image *img, const lc_stripe_opts *opts, lc_stripe_result *res,
			  lc_diag *diag)
{
	lc_stripe_detector *d = lc_stripe_detector_create();
	if (!d)
		return lc_fail(diag, LC_ENOMEM, "detect: out of memory");
	int rc = lc_stripe_detect(d, img, opts, res, diag);
	lc_stripe_detector_free(d);
	return rc;
}
