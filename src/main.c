/* lasercald: command-line entry point; finds the command word and
 * dispatches to the subcommand (src/cli/, src/service/). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lasercal/cli.h"
#include "lasercal/common.h"
#include "lasercal/config.h"
#include "lasercal/memory.h"

static const char usage[] =
	"usage: lasercald COMMAND [OPTION...]   (options before or after the command word)\n"
	"  --calibrate [-c FILE] [-o RESULT] [--dataset ROOT] [--no-report] [-q] [--resume [DIR]]\n"
	"                  run one calibration on the configured cell; --resume: finish the\n"
	"                  interrupted run recorded in DIR (default: the newest under ROOT)\n"
	"  --plan [-c FILE] [--optimise]\n"
	"                  print the motion plan and its predicted uncertainty; move nothing\n"
	"  --verify [-c FILE] [--result FILE] [--dataset ROOT]\n"
	"                  check a calibration on the cell (exit 1: drift)\n"
	"  --solve DIR [-o RESULT] [--redetect] [--paper-start] [--no-report] [--threads N]\n"
	"              [--hand-sigma MM,DEG] [--pixel-sigma PX] [--robust] [--keep-all]\n"
	"              [--camera-model paper|opencv] [--truth FILE] [-q] [-v]\n"
	"                  solve from a recorded dataset directory (--hand-sigma 0,0: the\n"
	"                  paper's estimator; --camera-model opencv: exact OpenCV/ROS files;\n"
	"                  --truth: errors against a synthetic truth.yaml)\n"
	"  --detect IMAGE [--background IMAGE] [--laser-color red|green|blue|white]\n"
	"               [--saturation DN] [--predict U1,V1,U2,V2[,HW] | --predict FILE\n"
	"               [--band HW]] [--roi X,Y,W,H] [--spot]\n"
	"                  print the stripe centres found in one image ('# ambiguous: ...' when\n"
	"                  another candidate has comparable evidence); --spot: the laser spot\n"
	"                  of a point laser, one line u v width strength\n"
	"  --capture [-c FILE] [-o IMAGE] [--detect]\n"
	"                  one frame through the configured camera, written as PNG, with its\n"
	"                  size, format and timing; --detect: also its stripe centres\n"
	"  --check-config [-c FILE]\n"
	"                  check the configuration, the drivers' options, the plan and its\n"
	"                  safety envelope; open nothing, move nothing\n"
	"  -n [-c FILE] [--socket PATH] [--state-dir DIR] [-v]\n"
	"                  run as a service, controlled by lasercalctl(1)\n"
	"  --version | --help\n"
	"without -c: " LC_CONFIG_DEFAULT_PATH " if it exists, else the built-in simulated cell;\n"
	"COMMAND --help says more; see lasercald(8), lasercald.yaml(5)\n";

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
	{ "--capture", lc_cmd_capture },
	{ "-n", lc_cmd_service },
	{ NULL, NULL },
};

/* Options that take the next argument as their value (every command's), so
 * that a value is never taken for the command word. */
static const char *const value_options[] = { "-c", "--config", "-o", "--output", "-d", "--dataset",
					     "-r", "--result", "-s", "--socket", "--state-dir", "-j",
					     "--threads", "--hand-sigma", "--pixel-sigma", "-b",
					     "--background", "--saturation", "--laser-color", "--predict",
					     "--band", "--roi", NULL };

static int takes_value(const char *arg)
{
	for (const char *const *v = value_options; *v; v++)
		if (!strcmp(arg, *v))
			return 1;
	return 0;
}

static const struct command *command_of(const char *arg)
{
	for (const struct command *c = commands; c->name; c++)
		if (!strcmp(arg, c->name))
			return c;
	return NULL;
}

/* The command word may stand anywhere among the options, as getopt users
 * expect ("lasercald -c FILE --plan"): it is moved to the front and the
 * other arguments follow in their order. */
int main(int argc, char **argv)
{
	lc_memory_policy();
	int at = 0, help = 0, version = 0;
	for (int i = 1; i < argc; i++) {
		if (!strcmp(argv[i], "--"))
			break;
		if (takes_value(argv[i])) {
			i++;
			continue;
		}
		if (command_of(argv[i])) {
			/* --capture's --detect flag is also a command word: with
			 * --capture it is the flag */
			if (at && !strcmp(argv[at], "--capture") && !strcmp(argv[i], "--detect"))
				continue;
			if (at && !strcmp(argv[at], "--detect") && !strcmp(argv[i], "--capture")) {
				at = i;
				continue;
			}
			if (at) {
				fprintf(stderr, "lasercald: two commands given, '%s' and '%s': give one\n%s",
					argv[at], argv[i], usage);
				return LC_EXIT_USAGE;
			}
			at = i;
		} else if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
			help = 1;
		} else if (!strcmp(argv[i], "--version")) {
			version = 1;
		}
	}
	if (at) {
		char **args = malloc((size_t)argc * sizeof *args);
		if (!args) {
			fputs("lasercald: out of memory\n", stderr);
			return LC_EXIT_FAILED;
		}
		int n = 0;
		args[n++] = argv[at];
		for (int i = 1; i < argc; i++)
			if (i != at)
				args[n++] = argv[i];
		int rc = command_of(argv[at])->run(n, args);
		free(args);
		return rc;
	}
	if (help) {
		fputs(usage, stdout);
		return LC_EXIT_OK;
	}
	if (version) {
		printf("lasercald %s\n", LC_VERSION);
		return LC_EXIT_OK;
	}
	if (argc < 2)
		fputs(usage, stderr);
	else
		fprintf(stderr, "lasercald: no command in '%s%s': give one of --calibrate, --solve DIR, "
			"--detect IMAGE, --plan, --verify, --capture, --check-config, -n (service)\n%s",
			argv[1], argc > 2 ? " ..." : "", usage);
	return LC_EXIT_USAGE;
}
