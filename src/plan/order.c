/* The order a run visits its poses in (lasercal/plan.h, issue 21). Settling
 * costs the same in any order, travel does not: the design order goes out
 * along each translation direction and comes back for the next one. Planes
 * stay in the design's order and whole (a plane change needs the operator);
 * within a plane the poses become the open path that nearest neighbour from
 * every start, then 2-opt, finds cheapest in lc_move_time_s. Every order is
 * as safe as the design's: each pose is checked, and box and reach sphere are
 * convex, so each straight move between two checked poses stays inside. */
#include <stdlib.h>
#include <string.h>

#include "lasercal/plan.h"

/* Planes with more poses keep the design order (the search is quadratic per
 * pass); nearest neighbour tries every start up to ORDER_ALL_STARTS poses. */
#define ORDER_MAX_POSES 2000
#define ORDER_ALL_STARTS 64
#define ORDER_MAX_PASSES 100

typedef struct {
	const lc_sample *p; /* the plane's poses, design order */
	const lc_motion_model *m;
} order_ctx;

static double cost(const order_ctx *c, size_t a, size_t b)
{
	return lc_move_time_s(&c->p[a].hand, &c->p[b].hand, c->m);
}

static double path_cost(const order_ctx *c, const size_t *ord, size_t n)
{
	double s = 0;
	for (size_t i = 1; i < n; i++)
		s += cost(c, ord[i - 1], ord[i]);
	return s;
}

static void nearest_neighbour(const order_ctx *c, size_t n, size_t start, size_t *ord, unsigned char *used)
{
	memset(used, 0, n);
	ord[0] = start;
	used[start] = 1;
	for (size_t k = 1; k < n; k++) {
		size_t best = n;
		double bc = 0;
		for (size_t j = 0; j < n; j++)
			if (!used[j]) {
				double cj = cost(c, ord[k - 1], j);
				if (best == n || cj < bc - 1e-12)
					best = j, bc = cj;
			}
		ord[k] = best;
		used[best] = 1;
	}
}

/* 2-opt on an open path: reverse ord[i..j] while that shortens it. */
static void two_opt(const order_ctx *c, size_t *ord, size_t n)
{
	for (int pass = 0, better = 1; better && pass < ORDER_MAX_PASSES; pass++) {
		better = 0;
		for (size_t i = 0; i + 1 < n; i++)
			for (size_t j = i + 1; j < n; j++) {
				double before = 0, after = 0;
				if (i > 0) {
					before += cost(c, ord[i - 1], ord[i]);
					after += cost(c, ord[i - 1], ord[j]);
				}
				if (j + 1 < n) {
					before += cost(c, ord[j], ord[j + 1]);
					after += cost(c, ord[i], ord[j + 1]);
				}
				if (after < before - 1e-9) {
					for (size_t a = i, b = j; a < b; a++, b--) {
						size_t t = ord[a];
						ord[a] = ord[b];
						ord[b] = t;
					}
					better = 1;
				}
			}
	}
}

/* The cheapest order found for the n poses p[0..n-1]: ord[k] = index of the
 * k-th pose to visit. */
static int order_plane(const lc_sample *p, size_t n, const lc_motion_model *m, size_t *ord)
{
	size_t *cand = malloc(n * sizeof *cand);
	unsigned char *used = malloc(n);
	if (!cand || !used) {
		free(cand);
		free(used);
		return LC_ENOMEM;
	}
	order_ctx c = { p, m };
	for (size_t i = 0; i < n; i++)
		ord[i] = i;
	double best = path_cost(&c, ord, n);
	size_t starts = n <= ORDER_ALL_STARTS ? n : 1;
	for (size_t s = 0; s < starts; s++) {
		nearest_neighbour(&c, n, s, cand, used);
		two_opt(&c, cand, n);
		double cc = path_cost(&c, cand, n);
		if (cc < best - 1e-9) {
			best = cc;
			memcpy(ord, cand, n * sizeof *ord);
		}
	}
	free(cand);
	free(used);
	return 0;
}

int lc_plan_order_travel(lc_plan *plan, const lc_motion_model *m, lc_diag *diag)
{
	if (plan->n < 3)
		return 0;
	if (!(m->speed_mm_s > 0) || !(m->angular_deg_s > 0))
		return lc_fail(diag, LC_EINVAL, "plan order: speed %g mm/s, angular speed %g deg/s: must be > 0",
			       m->speed_mm_s, m->angular_deg_s);
	lc_sample *out = malloc(plan->n * sizeof *out);
	size_t *ord = malloc(plan->n * sizeof *ord);
	unsigned char *taken = calloc(plan->n, 1);
	lc_sample *block = malloc(plan->n * sizeof *block);
	int rc = 0;
	if (!out || !ord || !taken || !block) {
		rc = lc_fail(diag, LC_ENOMEM, "plan order: out of memory for %zu poses", plan->n);
		goto done;
	}
	/* planes in the order they first appear, each plane's poses together */
	size_t w = 0;
	for (size_t i = 0; i < plan->n; i++) {
		if (taken[i])
			continue;
		size_t nb = 0;
		for (size_t j = i; j < plan->n; j++)
			if (!taken[j] && plan->poses[j].plane == plan->poses[i].plane) {
				block[nb++] = plan->poses[j];
				taken[j] = 1;
			}
		if (nb <= ORDER_MAX_POSES && nb >= 3) {
			if ((rc = order_plane(block, nb, m, ord)) != 0) {
				rc = lc_fail(diag, rc, "plan order: out of memory for %zu poses", nb);
				goto done;
			}
		} else {
			for (size_t k = 0; k < nb; k++)
				ord[k] = k;
		}
		for (size_t k = 0; k < nb; k++)
			out[w++] = block[ord[k]];
	}
	memcpy(plan->poses, out, plan->n * sizeof *out);
done:
	free(out);
	free(ord);
	free(taken);
	free(block);
	return rc;
}

static int design_cmp(const void *a, const void *b)
{
	const lc_sample *x = a, *y = b;
	int kx[4] = { x->plane, x->group, x->direction, x->step }, ky[4] = { y->plane, y->group, y->direction, y->step };
	for (int i = 0; i < 4; i++)
		if (kx[i] != ky[i])
			return kx[i] < ky[i] ? -1 : 1;
	return 0;
}

void lc_plan_order_design(lc_plan *plan)
{
	if (plan->n > 1)
		qsort(plan->poses, plan->n, sizeof *plan->poses, design_cmp);
}
