/* The detector's distractor matrix at full size (tests/unit/detect_matrix.h):
 * every realistic scene in every input mode, LC_FRAMES frames per cell
 * (default 30) of LC_W x LC_H (default 640 x 480) pixels; the wrong-stripe
 * and miss rates per mode and the accuracy where found. LC_SEED replays;
 * LC_SIGMA=F widens every stripe F times (sigma 1.5-3 px by default; the
 * wide stripes of 1920x1080 cameras); LC_SCENE=NAME runs one scene. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "../../tests/unit/detect_matrix.h"

static long env_long(const char *name, long def)
{
	const char *v = getenv(name);
	return v && *v ? strtol(v, NULL, 0) : def;
}

int main(void)
{
	int frames = (int)env_long("LC_FRAMES", 30), W = (int)env_long("LC_W", 640), H = (int)env_long("LC_H", 480);
	uint64_t seed = (uint64_t)env_long("LC_SEED", 16);
	const char *only = getenv("LC_SCENE");
	dm_ctx c;
	if (dm_init(&c, W, H) < 0)
		return 1;
	const char *sg = getenv("LC_SIGMA");
	c.sigma_scale = sg && *sg ? strtod(sg, NULL) : 1;
	printf("bench_detect_matrix: %dx%d 8-bit, %d frames per cell (green and red lasers alternating), "
	       "stripe sigma %.1f-%.1f px, LC_SEED=%llu\n",
	       W, H, frames, 1.5 * c.sigma_scale, 3 * c.sigma_scale, (unsigned long long)seed);
	dm_print_header(stdout);
	dm_cell tot[DM_MODES], totd[DM_MODES];
	memset(tot, 0, sizeof tot);
	memset(totd, 0, sizeof totd);
	for (int k = 0; k < LC_SCENE_COUNT; k++) {
		if (only && *only && strcmp(only, lc_scene_name(k)))
			continue;
		for (int m = 0; m < DM_MODES; m++) {
			dm_cell cell = { 0 };
			for (int t = 0; t < frames; t++)
				if (dm_frame(&c, k, m, seed * 1000003 + (uint64_t)(k * 7919 + m * 104729 + t), t, &cell) < 0)
					return 1;
			dm_print_cell(stdout, k, m, &cell);
			dm_cell *T = k == LC_SCENE_CLEAN ? &tot[m] : &totd[m];
			T->frames += cell.frames;
			T->found += cell.found;
			T->wrong += cell.wrong;
			T->silent_wrong += cell.silent_wrong;
			T->miss += cell.miss;
			T->ambiguous += cell.ambiguous;
			T->sq += cell.sq;
			T->n += cell.n;
		}
	}
	printf("# totals over the distractor scenes (all but clean)\n");
	for (int m = 0; m < DM_MODES; m++)
		printf("  %-10s frames %5ld  wrong %5.1f %%  silent wrong %5.1f %%  miss %5.1f %%  ambiguous %5.1f %%  rms %.4f px\n",
		       dm_mode_names[m], totd[m].frames, 100.0 * totd[m].wrong / (totd[m].frames ? totd[m].frames : 1),
		       100.0 * totd[m].silent_wrong / (totd[m].frames ? totd[m].frames : 1),
		       100.0 * totd[m].miss / (totd[m].frames ? totd[m].frames : 1),
		       100.0 * totd[m].ambiguous / (totd[m].frames ? totd[m].frames : 1),
		       totd[m].n ? sqrt(totd[m].sq / (double)totd[m].n) : NAN);
	printf("# clean scenes: ambiguous in");
	for (int m = 0; m < DM_MODES; m++)
		printf(" %s %ld/%ld", dm_mode_names[m], tot[m].ambiguous, tot[m].frames);
	printf("\n");
	dm_free(&c);
	return 0;
}
