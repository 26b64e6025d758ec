/* The control socket's command words and the parser of one command line,
 * free of the service's state (tests/fuzz/fuzz_service.c calls it alone). */
#include <stdio.h>
#include <string.h>

#include "lasercal/common.h"
#include "lasercal/service.h"

const char *const lc_service_commands[] = { "status", "calibrate", "abort", "continue", "result",
					    "verify", "help", "quit", NULL };

int lc_service_parse_command(char *line, size_t n, const char **cmd, char **arg, char *err, size_t errlen)
{
	*cmd = *arg = NULL;
	if (n && line[n - 1] == '\r')
		line[--n] = 0;
	/* The length, not strlen: a NUL must not cut a line short and leave its
	 * head to be acted on (issue 14). */
	for (size_t i = 0; i < n; i++)
		if (!line[i])
			return snprintf(err, errlen, "malformed command (NUL byte)"), LC_EDATA;
		else if ((unsigned char)line[i] < 0x20 && line[i] != '\t')
			return snprintf(err, errlen, "malformed command (control characters)"), LC_EDATA;
		else if ((unsigned char)line[i] >= 0x7f)
			return snprintf(err, errlen, "malformed command (not ASCII)"), LC_EDATA;
	char *save = NULL, *word = strtok_r(line, " \t", &save);
	if (!word)
		return 0; /* blank line */
	int k = 0;
	while (lc_service_commands[k] && strcmp(lc_service_commands[k], word))
		k++;
	if (!lc_service_commands[k])
		return snprintf(err, errlen, "unknown command '%.40s' (try 'help')", word), LC_EDATA;
	*cmd = lc_service_commands[k];
	*arg = strtok_r(NULL, " \t", &save);
	return 1;
}
