/* Service mode (lasercald -n) and its control socket; shared with lasercalctl.
 * The socket protocol is described at the top of src/service.c. */
#ifndef LASERCAL_SERVICE_H
#define LASERCAL_SERVICE_H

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

#ifdef __cplusplus
}
#endif
#endif
