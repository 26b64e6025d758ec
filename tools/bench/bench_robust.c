/* The solve a real cell needs (issue 15), measured over many synthetic
 * datasets with the default options (lc_solver_options_default, what
 * lasercald --solve uses):
 *  1. spoilt datasets: wrong stripes at 2 / 5 / 10 % (lines and curves
 *     elsewhere, reflections, stripes of other poses, in turn), 10 % of the
 *     poses missing (start poses among them), both, and a hopeless 40 %:
 *     converged trials, positioning error against the same dataset unspoilt,
 *     wrong samples found, good samples lost;
 *  2. honest sigmas: RMS of error / sigma per parameter group over datasets
 *     at noise levels the solver is not told;
 *  3. solve time with all of it against the plain solve of the same clean
 *     data (no tests, no noise estimate: the solve before issue 15).
 * Environment: LC_SEED, LC_TRIALS (spoilt datasets per scenario, default
 * 20), LC_SIGMA_TRIALS (datasets per noise level, default 48), LC_CELL
 * (paper-sim); LC_LEVEL=ab (one noise level), LC_TRUE_NOISE (the EIV told the
 * truth), LC_NOISE=px,mm,deg (one level of your own), LC_LASER_DIAG=1 (the laser plane's errors against its sigmas), =2
 * (also along its principal error directions). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "lasercal/calibrate.h"
#include "lasercal/fisher.h"
#include "lasercal/log.h"
#include "lasercal/solver.h"
#include "lasercal/spoil.h"
#include "lasercal/synth.h"

static uint64_t env_u64(const char *name, uint64_t def)
{
	const char *v = getenv(name);
	return v && *v ? strtoull(v, NULL, 0) : def;
}

/* CPU time of this process: on a shared machine the wall clock measures the
 * other builds too; the solve runs on one thread. */
static double cpu_s(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
	return ts.tv_sec + ts.tv_nsec * 1e-9;
}

typedef struct data {
	lc_synth_set set;
	int *kind;
} data;

static int make(const lc_cell *truth, int groups, int points, const lc_synth_noise *noise, const lc_spoil_options *sp,
		uint64_t seed, data *d)
{
	lc_plan_shape po;
	lc_plan_shape_default(&po);
	po.groups = groups;
	lc_diag diag = { "" };
	memset(d, 0, sizeof *d);
	if (lc_synth_plan(truth, &po, &d->set, &diag) < 0 ||
	    lc_synth_observe(truth, &d->set, points, noise, seed, &diag) < 0) {
		fprintf(stderr, "bench_robust: %s\n", diag.msg);
		return -1;
	}
	d->kind = calloc(d->set.n, sizeof *d->kind);
	if (sp && lc_spoil_samples(truth, &d->set, sp, seed, d->kind, NULL, &diag) < 0) {
		fprintf(stderr, "bench_robust: %s\n", diag.msg);
		return -1;
	}
	return 0;
}

static void release(data *d)
{
	lc_synth_free(&d->set);
	free(d->kind);
}

static lc_solution *solve(const lc_cell *truth, const data *d, const lc_solver_options *o_in, int *rc)
{
	lc_solver_options o;
	if (o_in)
		o = *o_in;
	else
		lc_solver_options_default(&o);
	o.image_width = truth->camera.width;
	o.image_height = truth->camera.height;
	lc_solver *s = lc_solver_create(&o);
	lc_solution *sol = calloc(1, sizeof *sol);
	for (size_t i = 0; i < d->set.n; i++) {
		lc_solver_add_sample(s, &d->set.samples[i]);
	}
	*rc = lc_solver_solve(s, sol);
	lc_solver_free(s);
	return sol;
}

/* Mean over the planes of the mean positioning error, mm. */
static double pos_error(const lc_cell *est, const lc_cell *truth)
{
	double sum = 0;
	for (int p = 0; p < truth->n_planes; p++) {
		double m = NAN;
		if (lc_positioning_error(est, truth, p, &m, NULL) < 0)
			return NAN;
		sum += m / truth->n_planes;
	}
	return sum;
}

/* ------------------------------------------------------------ spoilt --- */

typedef struct scenario {
	const char *name;
	double wrong, missing;
	int missing_starts;
	int hopeless;
} scenario;

static void spoilt_study(const lc_cell *truth, const lc_synth_noise *noise, int trials, uint64_t seed0)
{
	static const scenario sc[] = {
		{ "clean", 0, 0, 0, 0 },
		{ "wrong 2 %", 0.02, 0, 0, 0 },
		{ "wrong 5 %", 0.05, 0, 0, 0 },
		{ "wrong 10 %", 0.10, 0, 0, 0 },
		{ "missing 10 % (3 starts)", 0, 0.10, 3, 0 },
		{ "wrong 10 % + missing 10 %", 0.10, 0.10, 3, 0 },
		{ "hopeless: wrong 40 %", 0.40, 0, 0, 1 },
	};
	printf("\nSpoilt datasets: %d trials per row, noise %g px, %g mm, %g deg (not told), 3 planes x 3 x (1 + 3 x 3)"
	       " poses, 60 points; default options.\n",
	       trials, noise->image_px, noise->hand_mm, noise->hand_deg);
	printf("pos ratio = mean positioning error / that of the same dataset unspoilt (target <= 1.25, or within 0.01 mm)\n");
	printf("%-27s %9s %9s %9s %8s %9s %12s %12s %8s\n", "scenario", "converged", "pos [mm]", "ratio", "ratio sd",
	       "ratio worst", "wrong found", "good lost", "missed");
	const char *only = getenv("LC_SCENARIO");  /* e.g. "5": that row alone */
	for (size_t k = 0; k < sizeof sc / sizeof sc[0]; k++) {
		if (only && *only && (size_t)atoi(only) != k)
			continue;
		int conv = 0, targets_met = 0;
		double rsum = 0, rsum2 = 0, rworst = 0, psum = 0;
		size_t wrong = 0, found = 0, good = 0, lost = 0, missed_trials = 0;
		for (int t = 0; t < trials; t++) {
			const uint64_t seed = seed0 + 7919 * (uint64_t)t;
			lc_spoil_options sp = { sc[k].wrong, 0, sc[k].missing, sc[k].missing_starts, noise->image_px };
			data clean, bad;
			if (make(truth, 3, 60, noise, NULL, seed, &clean) < 0 || make(truth, 3, 60, noise, &sp, seed, &bad) < 0)
				return;
			int rc0, rc;
			lc_solution *s0 = solve(truth, &clean, NULL, &rc0), *s = solve(truth, &bad, NULL, &rc);
			const double e0 = pos_error(&s0->refined, truth);
			const int ok = rc == 0 && s->converged;
			conv += ok;
			char *rej = calloc(bad.set.n, 1);
			for (size_t i = 0; i < s->n_rejected && i < LC_MAX_REJECTED; i++)
				rej[s->rejected[i].sample] = 1;
			size_t w = 0, f = 0, g = 0, l = 0;
			for (size_t i = 0; i < bad.set.n; i++) {
				if (bad.kind[i]) {
					w++;
					f += rej[i];
				} else {
					g++;
					l += rej[i];
				}
			}
			wrong += w, found += f, good += g, lost += l;
			if (ok) {
				const double e = pos_error(&s->refined, truth), r = e / e0;
				psum += e;
				rsum += r;
				rsum2 += r * r;
				if (r > rworst)
					rworst = r;
				if ((e <= 1.25 * e0 || e <= e0 + 0.01) && f == w && (double)l <= 0.02 * (double)g)
					targets_met++;
			}
			if (f < w)
				missed_trials++;
			if (getenv("LC_VERBOSE"))
				printf("    seed %llu: rc %d %s, pos %.4f vs %.4f, wrong %zu/%zu, good lost %zu, hand est %.3g mm %.3g deg%s%s\n",
				       (unsigned long long)seed, rc, ok ? "converged" : "NOT converged",
				       ok ? pos_error(&s->refined, truth) : NAN, e0, f, w, l, s->hand_sigma_est_mm,
				       s->hand_sigma_est_deg, s->failure[0] ? ": " : "", s->failure);
			free(rej);
			free(s0);
			free(s);
			release(&clean);
			release(&bad);
		}
		const double rmean = conv ? rsum / conv : NAN,
			     rsd = conv > 1 ? sqrt(fmax(0, (rsum2 - conv * rmean * rmean) / (conv - 1))) : NAN;
		printf("%-27s %6d/%-2d %9.4f %9.3f %8.3f %9.3f %7zu/%-4zu %7zu/%-4zu %8zu", sc[k].name, conv, trials,
		       conv ? psum / conv : NAN, rmean, rsd, rworst, found, wrong, lost, good, missed_trials);
		if (sc[k].hopeless)
			printf("  (must not converge: %s)", conv == 0 ? "none did" : "FAILED");
		else
			printf("  targets met in %d/%d", targets_met, trials);
		printf("\n");
		fflush(stdout);
	}
}

/* ----------------------------------------------------- sigma honesty --- */

enum { G_INTR, G_ROT, G_T, G_LASER, G_PLANES, G_POS, N_G };
static const char *const g_names[N_G] = { "intrinsics", "camera zyx", "camera t", "laser a", "planes a", "positioning" };

/* Per parameter group: sum of (error / sigma)^2 and the count. */
static void add_z(const lc_solution *s, const lc_cell *tr, double z2[N_G], int cnt[N_G])
{
	const lc_camera *a = &s->refined.camera, *b = &tr->camera;
	const lc_cell_sigma *g = &s->sigma;
	const double ei[9] = { a->fu - b->fu, a->fv - b->fv, a->skew - b->skew, a->u0 - b->u0, a->v0 - b->v0,
			       a->k1 - b->k1, a->k2 - b->k2, a->p1 - b->p1, a->p2 - b->p2 };
	const double si[9] = { g->fu, g->fv, g->skew, g->u0, g->v0, g->k1, g->k2, g->p1, g->p2 };
	for (int i = 0; i < 9; i++)
		if (si[i] > 0)
			z2[G_INTR] += pow(ei[i] / si[i], 2), cnt[G_INTR]++;
	double za[3], zb[3];
	lc_rot_to_zyx_deg(s->refined.camera_in_base.R, za);
	lc_rot_to_zyx_deg(tr->camera_in_base.R, zb);
	for (int i = 0; i < 3; i++) {
		z2[G_ROT] += pow(remainder(za[i] - zb[i], 360) / g->camera_zyx_deg[i], 2), cnt[G_ROT]++;
		z2[G_T] += pow((s->refined.camera_in_base.t[i] - tr->camera_in_base.t[i]) / g->camera_t[i], 2), cnt[G_T]++;
		z2[G_LASER] += pow((s->refined.laser_a[i] - tr->laser_a[i]) / g->laser_a[i], 2), cnt[G_LASER]++;
		for (int p = 0; p < tr->n_planes; p++)
			z2[G_PLANES] += pow((s->refined.plane_a[p][i] - tr->plane_a[p][i]) / g->plane_a[p][i], 2),
				cnt[G_PLANES]++;
	}
	for (int p = 0; p < tr->n_planes; p++) {
		/* the RMS over the grid of the error against its predicted RMS */
		const double ms = lc_positioning_ms(&s->refined, tr, p);
		z2[G_POS] += ms / (g->positioning_mm[p] * g->positioning_mm[p]), cnt[G_POS]++;
	}
}

/* Eigenvectors of a symmetric 3 x 3 matrix (cyclic Jacobi), as the rows of
 * V, largest eigenvalue first, det V = +1. */
static void sym3_eigenvectors(const double M_in[9], double V[9], double ev[3])
{
	double A[9], U[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };
	memcpy(A, M_in, sizeof A);
	for (int sweep = 0; sweep < 50; sweep++) {
		const double off = A[1] * A[1] + A[2] * A[2] + A[5] * A[5];
		if (off < 1e-30 * (A[0] * A[0] + A[4] * A[4] + A[8] * A[8]) + 1e-300)
			break;
		static const int pq[3][2] = { { 0, 1 }, { 0, 2 }, { 1, 2 } };
		for (int k = 0; k < 3; k++) {
			const int p = pq[k][0], q = pq[k][1];
			if (A[3 * p + q] == 0)
				continue;
			const double th = 0.5 * atan2(2 * A[3 * p + q], A[3 * q + q] - A[3 * p + p]);
			const double c = cos(th), sn = sin(th);
			/* A := J^T A J, U := U J with J the rotation in the (p, q) plane */
			for (int i = 0; i < 3; i++) {
				const double aip = A[3 * i + p], aiq = A[3 * i + q];
				A[3 * i + p] = c * aip - sn * aiq, A[3 * i + q] = sn * aip + c * aiq;
			}
			for (int j = 0; j < 3; j++) {
				const double apj = A[3 * p + j], aqj = A[3 * q + j];
				A[3 * p + j] = c * apj - sn * aqj, A[3 * q + j] = sn * apj + c * aqj;
			}
			for (int i = 0; i < 3; i++) {
				const double uip = U[3 * i + p], uiq = U[3 * i + q];
				U[3 * i + p] = c * uip - sn * uiq, U[3 * i + q] = sn * uip + c * uiq;
			}
		}
	}
	int ord[3] = { 0, 1, 2 };
	for (int i = 0; i < 3; i++)
		for (int j = i + 1; j < 3; j++)
			if (A[4 * ord[j]] > A[4 * ord[i]]) {
				const int tmp = ord[i];
				ord[i] = ord[j], ord[j] = tmp;
			}
	for (int r = 0; r < 3; r++) {
		ev[r] = A[4 * ord[r]];
		for (int i = 0; i < 3; i++)
			V[3 * r + i] = U[3 * i + ord[r]];
	}
	const double det = V[0] * (V[4] * V[8] - V[5] * V[7]) - V[1] * (V[3] * V[8] - V[5] * V[6]) +
			   V[2] * (V[3] * V[7] - V[4] * V[6]);
	if (det < 0)
		for (int i = 0; i < 3; i++)
			V[6 + i] = -V[6 + i];
}

/* The laser plane's sigma along each principal direction of its error (the
 * rows of Q, from the Monte-Carlo second moments M of the cell's datasets):
 * the same datasets with the flange frame turned by Q (hand R -> R Q^T, so
 * the reported a is Q a; the hand noise, isotropic per axis, keeps its
 * distribution), RMS of error / sigma per component. Per-component sigmas in
 * the dataset's own frame test the dominant direction only: the errors there
 * correlate 0.8-0.99. */
static void laser_principal_check(const lc_cell *truth, const lc_synth_noise *nz, int trials, uint64_t seed,
				  const double M[9])
{
	double Q[9], ev[3];
	sym3_eigenvectors(M, Q, ev);
	lc_cell tq = *truth;
	lc_mat3_apply(Q, truth->laser_a, tq.laser_a);
	double z2[3] = { 0 }, e2[3] = { 0 }, s2[3] = { 0 };
	int ok = 0;
	for (int t = 0; t < trials; t++) {
		data d;
		if (make(truth, 3, 60, nz, NULL, seed + 104729 * (uint64_t)t, &d) < 0)
			return;
		for (size_t i = 0; i < d.set.n; i++) {
			const double Qt[9] = { Q[0], Q[3], Q[6], Q[1], Q[4], Q[7], Q[2], Q[5], Q[8] };
			double R[9];
			lc_mat3_mul(d.set.samples[i].hand.R, Qt, R);
			memcpy(d.set.samples[i].hand.R, R, sizeof R);
		}
		lc_solver_options o;
		lc_solver_options_default(&o);
		if (getenv("LC_TRUE_NOISE"))
			o.hand_sigma_mm = nz->hand_mm, o.hand_sigma_deg = nz->hand_deg;
		int rc;
		lc_solution *s = solve(&tq, &d, &o, &rc);
		if (rc == 0 && s->converged) {
			for (int k = 0; k < 3; k++) {
				const double e = s->refined.laser_a[k] - tq.laser_a[k];
				z2[k] += pow(e / s->sigma.laser_a[k], 2), e2[k] += e * e, s2[k] += pow(s->sigma.laser_a[k], 2);
			}
			ok++;
		}
		free(s);
		release(&d);
	}
	for (int k = 0; k < 3; k++)
		printf("    laser a along its principal error direction %d (%.3f %.3f %.3f; MC sd %.3g): RMS error %.3g, "
		       "RMS sigma %.3g, RMS error/sigma %.3f over %d\n",
		       k + 1, Q[3 * k], Q[3 * k + 1], Q[3 * k + 2], sqrt(fmax(0, ev[k])), ok ? sqrt(e2[k] / ok) : NAN,
		       ok ? sqrt(s2[k] / ok) : NAN, ok ? sqrt(z2[k] / ok) : NAN, ok);
}

static void sigma_study(const lc_cell *truth, int trials, uint64_t seed0)
{
	static const double img[] = { 0.05, 0.3, 1.0 };
	static const double hand[][2] = { { 0.005, 0.001 }, { 0.1, 0.01 }, { 1.0, 0.05 } };
	printf("\nSigma honesty: RMS of error / sigma per parameter group (target 0.7 .. 1.4), %d datasets per noise level,\n"
	       "default options (the noise is not told; hand noise estimated from the data); 90 samples x 60 points\n",
	       trials);
	printf("%6s %7s %7s |", "px", "mm", "deg");
	for (int g = 0; g < N_G; g++)
		printf(" %11s", g_names[g]);
	printf(" | %8s %8s %s %s\n", "est mm", "est deg", "failed", "good rejected");
	double worst_lo = INFINITY, worst_hi = 0;
	const char *lv = getenv("LC_LEVEL");  /* "ab": that noise level alone */
	for (size_t a = 0; a < sizeof img / sizeof img[0]; a++)
		for (size_t b = 0; b < sizeof hand / sizeof hand[0]; b++) {
			if (lv && strlen(lv) == 2 && ((size_t)(lv[0] - '0') != a || (size_t)(lv[1] - '0') != b))
				continue;
			lc_synth_noise nz = { img[a], hand[b][0], hand[b][1] };
			const char *nv = getenv("LC_NOISE");  /* "px,mm,deg": that level instead of the grid */
			if (nv && *nv) {
				if (a || b)
					continue;
				if (sscanf(nv, "%lf,%lf,%lf", &nz.image_px, &nz.hand_mm, &nz.hand_deg) != 3) {
					fprintf(stderr, "bench_robust: LC_NOISE '%s': want px,mm,deg\n", nv);
					return;
				}
			}
			double z2[N_G] = { 0 }, emm = 0, edeg = 0;
			int cnt[N_G] = { 0 }, fails = 0, ok = 0;
			size_t lost = 0, samples = 0;  /* clean data: every rejection is a good sample lost */
			/* the laser plane's errors against its sigmas, per component
			 * (LC_LASER_DIAG): the mean error, the RMS error, the RMS sigma */
			double le[3] = { 0 }, le2[3] = { 0 }, ls2[3] = { 0 }, lc[3] = { 0 }, px = 0;
			/* per group the mean over datasets of each dataset's mean z^2, and
			 * of its square: the statistic's standard error from its own
			 * spread (a group whose components are strongly correlated, like
			 * laser a, gives nearly one number per dataset, not three) */
			double m1[N_G] = { 0 }, m2[N_G] = { 0 };
			for (int t = 0; t < trials; t++) {
				data d;
				if (make(truth, 3, 60, &nz, NULL, seed0 + 104729 * (uint64_t)t + 31 * a + b, &d) < 0)
					return;
				int rc;
				lc_solver_options o;
				lc_solver_options_default(&o);
				if (getenv("LC_TRUE_NOISE"))  /* the EIV told the truth, for comparison */
					o.hand_sigma_mm = nz.hand_mm, o.hand_sigma_deg = nz.hand_deg;
				lc_solution *s = solve(truth, &d, &o, &rc);
				lost += s->n_rejected, samples += d.set.n;
				if (getenv("LC_VERBOSE")) {
					double zz[N_G] = { 0 };
					int cc[N_G] = { 0 };
					add_z(s, truth, zz, cc);
					printf("    trial %d: rc %d, %zu rejected, hand est %.3g mm %.3g deg, rms z:", t, rc, s->n_rejected,
					       s->hand_sigma_est_mm, s->hand_sigma_est_deg);
					for (int g = 0; g < N_G; g++)
						printf(" %.2f", sqrt(zz[g] / cc[g]));
					printf("\n");
				}
				if (rc == 0 && s->converged) {
					double zz[N_G] = { 0 };
					int cc[N_G] = { 0 };
					add_z(s, truth, zz, cc);
					for (int g = 0; g < N_G; g++) {
						z2[g] += zz[g], cnt[g] += cc[g];
						if (cc[g])
							m1[g] += zz[g] / cc[g], m2[g] += pow(zz[g] / cc[g], 2);
					}
					double e[3];
					for (int i = 0; i < 3; i++) {
						e[i] = s->refined.laser_a[i] - truth->laser_a[i];
						le[i] += e[i], le2[i] += e[i] * e[i], ls2[i] += s->sigma.laser_a[i] * s->sigma.laser_a[i];
					}
					lc[0] += e[0] * e[1], lc[1] += e[0] * e[2], lc[2] += e[1] * e[2];
					px += s->pixel_sigma;
					emm += s->hand_sigma_est_mm, edeg += s->hand_sigma_est_deg;
					ok++;
				} else {
					fails++;
				}
				free(s);
				release(&d);
			}
			printf("%6.2f %7.3f %7.3f |", nz.image_px, nz.hand_mm, nz.hand_deg);
			for (int g = 0; g < N_G; g++) {
				const double r = cnt[g] ? sqrt(z2[g] / cnt[g]) : NAN;
				/* delta method: se(sqrt(m)) = se(m) / (2 sqrt(m)) */
				const double m = ok ? m1[g] / ok : NAN,
					     se = ok > 1 ? sqrt(fmax(0, (m2[g] / ok - m * m) / (ok - 1))) / (2 * sqrt(m)) : NAN;
				printf(" %5.2f(%4.2f)", r, se);
				if (r < worst_lo)
					worst_lo = r;
				if (r > worst_hi)
					worst_hi = r;
			}
			printf(" | %8.3g %8.3g %d %zu/%zu\n", ok ? emm / ok : NAN, ok ? edeg / ok : NAN, fails, lost, samples);
			if (getenv("LC_LASER_DIAG") && ok) {
				for (int i = 0; i < 3; i++)
					printf("    laser a[%d] = %.5g: mean error %.3g, RMS error %.3g, RMS sigma %.3g\n", i,
					       truth->laser_a[i], le[i] / ok, sqrt(le2[i] / ok), sqrt(ls2[i] / ok));
				printf("    point noise estimated %.4g px (mean; true %.4g)\n", px / ok, nz.image_px);
				printf("    laser a error correlation (uncentred): 01 %.3f, 02 %.3f, 12 %.3f\n",
				       lc[0] / sqrt(le2[0] * le2[1]), lc[1] / sqrt(le2[0] * le2[2]), lc[2] / sqrt(le2[1] * le2[2]));
				if (atoi(getenv("LC_LASER_DIAG")) >= 2) {
					const double M[9] = { le2[0] / ok, lc[0] / ok, lc[1] / ok, lc[0] / ok, le2[1] / ok,
							      lc[2] / ok, lc[1] / ok, lc[2] / ok, le2[2] / ok };
					laser_principal_check(truth, &nz, trials, seed0 + 31 * a + b, M);
				}
			}
			fflush(stdout);
		}
	printf("range over all levels and groups: %.3f .. %.3f\n", worst_lo, worst_hi);
}

/* ------------------------------------------------------------- time --- */

static void timing(const lc_cell *truth, uint64_t seed)
{
	static const struct { int groups, points; } cases[] = { { 3, 60 }, { 7, 600 } };
	lc_synth_noise nz = { 0.2, 0.02, 0.005 };
	printf("\nSolve time, clean data (0.2 px, 0.02 mm, 0.005 deg), one thread, CPU time, best of 3, covariance on;\n"
	       "plain = reject_outliers 0, estimate_hand_sigma 0 (the solve before issue 15), default = all of it (target <= 1.5):\n");
	printf("%8s %8s %12s %12s %8s\n", "samples", "pts/smp", "plain [s]", "default [s]", "ratio");
	for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
		data d;
		if (make(truth, cases[k].groups, cases[k].points, &nz, NULL, seed, &d) < 0)
			return;
		double best[2] = { INFINITY, INFINITY };
		for (int rep = 0; rep < 3; rep++)
			for (int v = 0; v < 2; v++) {
				lc_solver_options o;
				lc_solver_options_default(&o);
				if (v == 0)
					o.reject_outliers = 0, o.estimate_hand_sigma = 0;
				int rc;
				const double t0 = cpu_s();
				lc_solution *s = solve(truth, &d, &o, &rc);
				const double dt = cpu_s() - t0;
				free(s);
				if (dt < best[v])
					best[v] = dt;
			}
		printf("%8zu %8d %12.3f %12.3f %8.2f\n", d.set.n, cases[k].points, best[0], best[1], best[1] / best[0]);
		fflush(stdout);
		release(&d);
	}
}

int main(void)
{
	lc_log_level = getenv("LC_DEBUG") ? LC_LOG_DEBUG : LC_LOG_ERR;
	const uint64_t seed = env_u64("LC_SEED", 20261213);
	const int trials = (int)env_u64("LC_TRIALS", 20), strials = (int)env_u64("LC_SIGMA_TRIALS", 48);
	const char *cell = getenv("LC_CELL") && *getenv("LC_CELL") ? getenv("LC_CELL") : "paper-sim";
	lc_cell truth;
	if (lc_synth_cell(cell, &truth) < 0) {
		fprintf(stderr, "bench_robust: LC_CELL '%s': unknown\n", cell);
		return 2;
	}
	printf("bench_robust: cell %s, seed %llu (LC_SEED), %d spoilt trials (LC_TRIALS), %d per noise level "
	       "(LC_SIGMA_TRIALS)\n",
	       cell, (unsigned long long)seed, trials, strials);
	const char *only = getenv("LC_ONLY");
	if (!only || strchr(only, 't'))
		timing(&truth, seed);
	lc_synth_noise real = { 0.3, 0.02, 0.005 };
	if (!only || strchr(only, 's'))
		spoilt_study(&truth, &real, trials, seed);
	if (!only || strchr(only, 'h'))
		sigma_study(&truth, strials, seed);
	return 0;
}
