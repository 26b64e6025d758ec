/* lasercald --verify [-c FILE] [--result FILE] [--dataset ROOT]: a short check
 * of a stored calibration on the configured cell. Exit 0 pass, 1 drift
 * flagged (or aborted), 2 usage or configuration, 3 robot or camera link,
 * 4 data (no readable calibration, dataset). */
#include <getopt.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lasercal/cli.h"
#include "lasercal/config.h"
#include "lasercal/log.h"
#include "lasercal/stop.h"
#include "lasercal/verify.h"

/* SIGINT/SIGTERM: the run's stop watcher stops the robot at once. */
static lc_stop stop_request;

static void on_signal(int sig)
{
	(void)sig;
	lc_stop_request(&stop_request);
}

/* One line per pose done (ctx: the count logged so far). */
static void verify_progress(void *ctx, const lc_run_progress *p)
{
	size_t *logged = ctx;
	if (!strcmp(p->phase, "moving") && p->pose > *logged) {
		*logged = p->pose;
		LC_LOG(LC_LOG_INFO, "verify: pose %zu of %zu done", p->pose, p->poses);
	}
}

int lc_cmd_verify(int argc, char **argv)
{
	static const struct option longopts[] = {
		{ "config", required_argument, NULL, 'c' },
		{ "result", required_argument, NULL, 'r' },
		{ "dataset", required_argument, NULL, 'd' },
		{ "help", no_argument, NULL, 'h' },
		{ NULL, 0, NULL, 0 },
	};
	const char *cfg_path = NULL, *result = NULL, *root = NULL;
	int c;
	optind = 1;
	while ((c = getopt_long(argc, argv, "c:r:d:h", longopts, NULL)) != -1) {
		switch (c) {
		case 'c': cfg_path = optarg; break;
		case 'r': result = optarg; break;
		case 'd': root = optarg; break;
		case 'h':
			puts("usage: lasercald --verify [-c FILE] [--result FILE] [--dataset ROOT]\n"
			     "  a few poses of the plan, the stripes compared with the calibration (default: the\n"
			     "  config's output.result); exit 0 pass, 1 drift flagged, 2 usage, 3 link, 4 data");
			return LC_EXIT_OK;
		default: return LC_EXIT_USAGE;
		}
	}
	if (optind != argc) {
		fprintf(stderr, "lasercald --verify: unexpected argument '%s'\n", argv[optind]);
		return LC_EXIT_USAGE;
	}
	lc_config cfg;
	lc_diag diag = { "" };
	if (lc_config_load_default(cfg_path, &cfg, &diag) < 0) {
		LC_LOG(LC_LOG_ERR, "%s", diag.msg);
		return LC_EXIT_USAGE;
	}
	if (!strcmp(cfg.path, LC_CONFIG_BUILTIN_NAME))
		printf("lasercald: using the built-in simulated cell (no -c FILE and no %s)\n", LC_CONFIG_DEFAULT_PATH);
	else
		printf("lasercald: using configuration %s\n", cfg.path);
	fflush(stdout);

	if (lc_stop_init(&stop_request, &diag) < 0) {
		LC_LOG(LC_LOG_ERR, "verify: %s", diag.msg);
		lc_config_free(&cfg);
		return LC_EXIT_FAILED;
	}
	struct sigaction sa = { .sa_handler = on_signal };
	sigemptyset(&sa.sa_mask);
	sigaction(SIGINT, &sa, NULL);
	sigaction(SIGTERM, &sa, NULL);
	size_t logged = 0;
	lc_run_hooks hooks = { .ctx = &logged, .progress = verify_progress, .stop = &stop_request };
	lc_verify_outcome *out = calloc(1, sizeof *out);
	if (!out) {
		lc_config_free(&cfg);
		return LC_EXIT_FAILED;
	}
	int rc = lc_verify_run(&cfg, result, root, &hooks, out, &diag);
	int code;
	if (rc == 0) {
		lc_verify_print(stdout, out);
		if (out->report_path[0])
			printf("written to %s\n", out->report_path);
		code = out->drift ? LC_EXIT_FAILED : LC_EXIT_OK;
	} else {
		LC_LOG(LC_LOG_ERR, "verify: %s", diag.msg);
		if (out->run.dataset_dir[0])
			LC_LOG(LC_LOG_ERR, "the poses recorded so far are kept in %s", out->run.dataset_dir);
		code = lc_exit_code(rc);
	}
	free(out);
	lc_config_free(&cfg);
	return code;
}
