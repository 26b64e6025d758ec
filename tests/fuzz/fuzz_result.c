/* libFuzzer target: the result-file reader (src/formats/result.c). Accepted files are
 * written back with lc_result_write and must read back to the same values. */
#include "fuzz.h"

#include "lasercal/result.h"

static int fuzz_result(const uint8_t *data, size_t size, lc_diag *diag)
{
	const char *path = fuzz_write_file("result.yaml", data, size);
	lc_solution sol;
	memset(&sol, 0, sizeof sol);
	int rc = lc_result_read(path, &sol, diag);
	if (rc < 0)
		return rc;
	char back[600];
	snprintf(back, sizeof back, "%s/back.yaml", fuzz_dir());
	lc_diag d2 = { { 0 } };
	lc_solution again;
	memset(&again, 0, sizeof again);
	FUZZ_ASSERT(lc_result_write(back, &sol, 0, &d2) == 0);
	FUZZ_ASSERT(lc_result_read(back, &again, &d2) == 0);
	FUZZ_ASSERT(!memcmp(&again.refined, &sol.refined, sizeof sol.refined));
	return rc;
}
FUZZ_TARGET(result, LC_EDATA)
