/* The lasercald subcommands; each returns a process exit code (lc_exit). */
#ifndef LASERCAL_CLI_H
#define LASERCAL_CLI_H

#include <stdio.h>

#include "lasercal/solver.h"

#ifdef __cplusplus
extern "C" {
#endif

struct lc_stripe_result;

/* argv[0] is the subcommand's own name ("--solve"), the rest its arguments. */
int lc_cmd_solve(int argc, char **argv);   /* src/cli/solve.c */
int lc_cmd_detect(int argc, char **argv);  /* src/cli/detect.c */
int lc_cmd_check_config(int argc, char **argv); /* src/cli/check_config.c */
int lc_cmd_calibrate(int argc, char **argv); /* src/cli/calibrate.c */
int lc_cmd_plan(int argc, char **argv);      /* src/cli/calibrate.c */
int lc_cmd_verify(int argc, char **argv);    /* src/cli/verify.c: --verify [-c FILE] [--result FILE] */
int lc_cmd_service(int argc, char **argv);   /* src/cli/service.c: -n [-c FILE] [--socket PATH] [--state-dir DIR] */
int lc_cmd_capture(int argc, char **argv);   /* src/cli/capture.c: --capture [-c FILE] [-o IMAGE] [--detect] */

/* The stripe centres as --detect prints them ('#' header lines, then
 * "u v width strength" per centre); src/cli/detect.c. */
void lc_cli_print_stripes(FILE *out, const struct lc_stripe_result *res);

/* The result summary with the true values and errors, then the RMS and
 * largest positioning error per plane against truth (src/cli/truth.c). */
void lc_cli_print_against_truth(FILE *f, const lc_solution *sol, const lc_cell *truth);

#ifdef __cplusplus
}
#endif
#endif
