/* lasercald -n [-c FILE] [--socket PATH] [--state-dir DIR] [-v]: the service
 * (src/service/), in the foreground under systemd. */
#include <getopt.h>
#include <stdio.h>

#include "lasercal/cli.h"
#include "lasercal/common.h"
#include "lasercal/log.h"
#include "lasercal/service.h"

int lc_cmd_service(int argc, char **argv)
{
	static const struct option longopts[] = {
		{ "config", required_argument, NULL, 'c' },
		{ "socket", required_argument, NULL, 's' },
		{ "state-dir", required_argument, NULL, 'd' },
		{ "verbose", no_argument, NULL, 'v' },
		{ "help", no_argument, NULL, 'h' },
		{ NULL, 0, NULL, 0 },
	};
	lc_service_options opt = { 0 };
	int c;
	optind = 1;
	while ((c = getopt_long(argc, argv, "c:s:d:vh", longopts, NULL)) != -1) {
		switch (c) {
		case 'c': opt.config_path = optarg; break;
		case 's': opt.socket_path = optarg; break;
		case 'd': opt.state_dir = optarg; break;
		case 'v': lc_log_level = LC_LOG_DEBUG; break;
		case 'h':
			puts("usage: lasercald -n [-c FILE] [--socket PATH] [--state-dir DIR] [-v]\n"
			     "  runs in the foreground as a systemd service (Type=notify); control it with lasercalctl\n"
			     "  socket default " LC_SERVICE_SOCKET_DEFAULT ", state dir default " LC_SERVICE_STATE_DIR_DEFAULT);
			return LC_EXIT_OK;
		default: return LC_EXIT_USAGE;
		}
	}
	if (optind != argc) {
		fprintf(stderr, "lasercald -n: unexpected argument '%s'\n", argv[optind]);
		return LC_EXIT_USAGE;
	}
	return lc_service_run(&opt);
}
