/* lasercald: command-line entry point; dispatches to the subcommands. */
#include <stdio.h>
#include <string.h>

#include "lasercal/cli.h"
#include "lasercal/common.h"

static const char usage[] =
	"usage: lasercald --calibrate [-c FILE] [-o RESULT]   run one calibration on the configured cell\n"
	"       lasercald --solve DIR [-o RESULT]             solve from a recorded dataset directory\n"
	"       lasercald --detect IMAGE                      print the stripe centres found in one image\n"
	"       lasercald --plan [-c FILE] [--optimise]       print the motion plan and its predicted\n"
	"                                                     uncertainty; move nothing\n"
	"       lasercald --verify [-c FILE] [--result FILE]  check a calibration on the cell (exit 1: drift)\n"
	"       lasercald [-n] [-c FILE]                      run as a service\n"
	"       lasercald --check-config [-c FILE] | --version | --help\n"
	"more options:  --calibrate --resume [DIR] [--dataset ROOT]   finish an interrupted run\n"
	"               --solve ... [--redetect] [--paper-start] [--hand-sigma MM,DEG] [--pixel-sigma PX]\n"
	"               [--robust]                    (--hand-sigma 0,0: the paper's estimator)\n"
	"               --detect IMAGE [--background IMAGE] [--laser-color red|green|blue|white]\n"
	"               [--predict U1,V1,U2,V2[,HW] | --predict FILE [--band HW]] [--roi X,Y,W,H]\n"
	"               -n ... [--socket PATH] [--state-dir DIR]; see lasercald(8), lasercald.yaml(5)\n";

struct command {
	const char *name;
	int (*run)(int argc, char **argv);
};

static const struct command commands[] = {
	{ "--solve", lc_cmd_solve },
	{ "--detect", lc_cmd_detect },
	{ "--check-config", lc_cmd_check_config },
	{ "--calibrate", lc_cmd_calibrate },
	{ "--plan", lc_cmd_plan },
	{ "--verify", lc_cmd_verify },
	{ "-n", lc_cmd_service },
	{ NULL, NULL },
};

int main(int argc, char **argv)
{
	if (argc < 2) {
		fputs(usage, stderr);
		return LC_EXIT_USAGE;
	}
	if (!strcmp(argv[1], "--help") || !strcmp(argv[1], "-h")) {
		fputs(usage, stdout);
		return LC_EXIT_OK;
	}
	if (!strcmp(argv[1], "--version")) {
		printf("lasercald %s\n", LC_VERSION);
		return LC_EXIT_OK;
	}
	for (const struct command *c = commands; c->name; c++)
		if (!strcmp(argv[1], c->name))
			return c->run(argc - 1, argv + 1);
	fprintf(stderr, "lasercald: unknown command '%s'\n%s", argv[1], usage);
	return LC_EXIT_USAGE;
}
