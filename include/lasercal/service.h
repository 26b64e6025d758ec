/* Service mode (lasercald -n) and its control socket; shared with lasercalctl.
 * The socket protocol is described in doc/service.md; the parts in
 * src/service/service_internal.h. */
#ifndef LASERCAL_SERVICE_H
#define LASERCAL_SERVICE_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#define LC_SERVICE_SOCKET_DEFAULT "/run/lasercal/control"
#define LC_SERVICE_STATE_DIR_DEFAULT "/var/lib/lasercal"
#define LC_SERVICE_GROUP "lasercal"
/* Longest command line accepted, without its '\n'. */
#define LC_SERVICE_LINE_MAX 1024

typedef struct lc_service_options {
	const char *config_path; /* NULL: lc_config_load_default's choice */
	const char *socket_path; /* NULL: LC_SERVICE_SOCKET_DEFAULT */
	const char *state_dir;   /* NULL: LC_SERVICE_STATE_DIR_DEFAULT */
} lc_service_options;

/* Run the service until SIGTERM/SIGINT or a fatal start-up error; returns a
 * process exit code (0 after a clean stop, 2 for a configuration error or a
 * second instance, 1 for other start-up failures). */
int lc_service_run(const lc_service_options *opt);

/* The control-socket commands (NULL-terminated), and the parser of one
 * command line, free of the service's state (tests/fuzz/fuzz_service.c).
 * line is one line of len bytes without its '\n', with line[len] == 0; it is
 * modified in place (a trailing '\r' is dropped). Returns 1 with *cmd (an
 * entry of lc_service_commands) and *arg (the first word after it, or NULL),
 * 0 for a blank line, or LC_EDATA with the reason of the ER reply in err (a
 * NUL byte anywhere, control characters, not ASCII, unknown command). */
extern const char *const lc_service_commands[];
int lc_service_parse_command(char *line, size_t len, const char **cmd, char **arg, char *err, size_t errlen);

#ifdef __cplusplus
}
#endif
#endif
