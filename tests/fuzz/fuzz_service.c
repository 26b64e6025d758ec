/* libFuzzer target: the control-socket command parser (src/service/protocol.c,
 * lc_service_parse_command). The input is cut into lines at '\n' the way the
 * service does (lines longer than LC_SERVICE_LINE_MAX are refused before
 * parsing and skipped here); each line is parsed on its own, by its length
 * (a NUL inside a line makes the whole line an ER). */
#include "fuzz.h"

#include "lasercal/service.h"

static int fuzz_service(const uint8_t *data, size_t size, lc_diag *diag)
{
	char line[LC_SERVICE_LINE_MAX + 1];
	size_t i = 0;
	int rc = 0;
	while (i < size) {
		const uint8_t *nl = memchr(data + i, '\n', size - i);
		size_t n = (nl ? (size_t)(nl - data) : size) - i;
		if (n <= LC_SERVICE_LINE_MAX) {
			memcpy(line, data + i, n);
			line[n] = 0;
			const char *cmd;
			char *arg;
			char why[96] = "";
			int r = lc_service_parse_command(line, n, &cmd, &arg, why, sizeof why);
			/* a line with a NUL anywhere is refused whole, never acted on */
			FUZZ_ASSERT(r < 0 || !memchr(data + i, 0, n));
			if (r == 1) {
				int k = 0;
				while (lc_service_commands[k] && lc_service_commands[k] != cmd)
					k++;
				FUZZ_ASSERT(lc_service_commands[k] != NULL);
				FUZZ_ASSERT(!arg || (arg > line && arg < line + n && *arg &&
						     !strpbrk(arg, " \t")));
			} else if (r == 0) {
				FUZZ_ASSERT(!cmd && strspn(line, " \t") == strlen(line));
			} else {
				FUZZ_ASSERT(r == LC_EDATA && why[0] && !cmd);
				snprintf(diag->msg, sizeof diag->msg, "ER %s", why);
				rc = r;
			}
		}
		i += n + 1;
	}
	return rc;
}
FUZZ_TARGET(service, LC_EDATA)
