/* lasercal-aravisfeed: the command line (subcommands in feed.h). */
#include <stdio.h>
#include <string.h>

#include "feed.h"
#include "lasercal/common.h"
#include "lasercal/world_feed.h"

int main(int argc, char **argv)
{
	if (argc >= 2 && !strcmp(argv[1], "serve"))
		return serve_main(argc - 1, argv + 1);
	if (argc >= 2 && !strcmp(argv[1], "check"))
		return check_main(argc - 1, argv + 1);
	if (argc == 4 && !strcmp(argv[1], "score"))
		return lc_world_feed_score(argv[2], argv[3], stdout, "lasercal-aravisfeed");
	fputs("usage: lasercal-aravisfeed serve --world CONFIG --monitor TTY [--serial S] [--interface ADDR]\n"
	      "                           [--loss PER_MILLE] [--trigger-rate HZ] [--ready FILE]\n"
	      "       lasercal-aravisfeed check -c CONFIG [--frames N] [--ramp] [--idle S] [--show FEATURE]...\n"
	      "       lasercal-aravisfeed check --try CONFIG...\n"
	      "       lasercal-aravisfeed score RESULT WORLD_CONFIG\n",
	      stderr);
	return LC_EXIT_USAGE;
}
