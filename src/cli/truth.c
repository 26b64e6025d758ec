/* The summary of a solution against the true cell: --calibrate on the
 * simulated cell (the driver knows the truth) and --solve --truth FILE (a
 * synthetic dataset's truth.yaml) print the same. */
#include <stdio.h>

#include "lasercal/calibrate.h"
#include "lasercal/cli.h"
#include "lasercal/result.h"

void lc_cli_print_against_truth(FILE *f, const lc_solution *sol, const lc_cell *truth)
{
	lc_result_print_summary(f, sol, truth);
	fprintf(f, "positioning error of back-projected points (estimated vs true cell):\n");
	for (int p = 0; p < truth->n_planes; p++) {
		double mean = 0, max = 0;
		if (p < sol->refined.n_planes)
			lc_positioning_error(&sol->refined, truth, p, &mean, &max);
		fprintf(f, "  plane %d: mean %.4f mm, max %.4f mm\n", p, mean, max);
	}
}
