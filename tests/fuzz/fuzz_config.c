/* libFuzzer target: the daemon configuration (src/formats/config.c) from a buffer,
 * then the drivers' own option checks (what --check-config does). */
#include "fuzz.h"

#include <math.h>

#include "lasercal/config.h"

static int fuzz_config(const uint8_t *data, size_t size, lc_diag *diag)
{
	lc_config cfg;
	int rc = lc_config_load_buffer("fuzz.yaml", (const char *)data, size, &cfg, diag);
	if (rc < 0)
		return rc;
	FUZZ_ASSERT(cfg.camera.name[0] && cfg.robot.name[0]);
	FUZZ_ASSERT(cfg.plan.groups > 0 && cfg.plan.directions > 0 && cfg.plan.steps > 0);
	FUZZ_ASSERT(isfinite(cfg.plan.speed_mm_s) && cfg.plan.speed_mm_s > 0);
	FUZZ_ASSERT(isfinite(cfg.safety.reach_mm));
	FUZZ_ASSERT(memchr(cfg.dataset_dir, 0, sizeof cfg.dataset_dir) &&
		    memchr(cfg.result_path, 0, sizeof cfg.result_path));
	int unchecked;
	rc = lc_config_check_drivers(&cfg, &unchecked, diag);
	lc_config_free(&cfg);
	return rc;
}
FUZZ_TARGET(config, LC_EINVAL)
