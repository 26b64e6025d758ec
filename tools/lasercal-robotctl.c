/* lasercal-robotctl: open the `staubli` robot driver from a YAML options
 * file and run a sequence of commands, the way the run loop would; for the
 * end-to-end tests against staubli-emu and for a first check of a real cell.
 * On any failure (or SIGTERM) it stops the arm, switches the laser off and
 * exits with the contract's exit code; --record keeps the poses read so far. */
#include "lasercal/link.h"
#include "lasercal/log.h"

/* the driver itself, for raw mode's option parsing (its ops table is the
 * library's; only the statics are used from this copy) */
#define lc_robot_staubli lc_robot_staubli_robotctl_copy
#include "../drivers/robot/staubli.c"
#undef lc_robot_staubli

#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static volatile sig_atomic_t terminated;
static void on_term(int sig) { (void)sig; terminated = 1; }

static int parse6(const char *s, double v[6], double *speed)
{
	char *end;
	for (int i = 0; i < 6; i++) {
		v[i] = strtod(s, &end); /* accepts nan/inf on purpose: the driver must refuse them */
		if (end == s || (i < 5 && *end != ','))
			return -1;
		s = end + (i < 5);
	}
	if (*end == '@' && speed) {
		*speed = strtod(end + 1, &end);
	}
	return *end ? -1 : 0;
}

static void print_pose(FILE *f, const char *tag, const lc_rigid *T)
{
	double p[6];
	if (lc_staubli_from_rigid(T, p) < 0) {
		fprintf(f, "%s (not a rotation)\n", tag);
		return;
	}
	fprintf(f, "%s %.3f %.3f %.3f %.4f %.4f %.4f\n", tag, p[0], p[1], p[2], p[3], p[4], p[5]);
	fflush(f);
}

static double now_s(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (double)ts.tv_sec + ts.tv_nsec * 1e-9;
}

static void usage(void);

/* Raw protocol access for testing the other end: no HELO, no retries.
 * "send SEQ BODY" frames and sends; "bytes TEXT" sends TEXT with \r \n \xHH
 * escapes; "repeat N TEXT" sends TEXT N times; after each item every line that
 * arrives is printed as "< LINE": the first within "wait S" seconds (default
 * 0.3), more within 50 ms of the last. */
static int raw_session(lc_yaml_doc *doc, yaml_node_t *opts, int n, char **items)
{
	staubli s;
	lc_diag d = { { 0 } };
	memset(&s, 0, sizeof s);
	if (parse_options(doc, opts, &s, &d) < 0) {
		fprintf(stderr, "lasercal-robotctl: %s\n", d.msg);
		return LC_EXIT_USAGE;
	}
	const lc_transport_ops *t = lc_transport_for(&s.cfg.transport);
	void *tr;
	if (t->open(&s.cfg.transport, &tr, &d) < 0) {
		fprintf(stderr, "lasercal-robotctl: %s\n", d.msg);
		return LC_EXIT_HW;
	}
	double wait = 0.3;
	lc_link_rx rx;
	lc_link_rx_init(&rx);
	for (int k = 0; k < n; k++) {
		char out[1024];
		size_t len = 0;
		if (!strcmp(items[k], "wait") && k + 1 < n) {
			wait = strtod(items[++k], NULL);
			continue;
		} else if (!strcmp(items[k], "send") && k + 2 < n) {
			int f = lc_link_frame(out, atoi(items[k + 1]), items[k + 2]);
			if (f < 0) {
				fprintf(stderr, "lasercal-robotctl: cannot frame '%s'\n", items[k + 2]);
				return LC_EXIT_USAGE;
			}
			len = (size_t)f;
			k += 2;
		} else if ((!strcmp(items[k], "bytes") && k + 1 < n) ||
			   (!strcmp(items[k], "repeat") && k + 2 < n)) {
			int times = 1;
			if (items[k][0] == 'r')
				times = atoi(items[++k]);
			const char *src = items[++k];
			for (int r = 0; r < times; r++)
				for (const char *c = src; *c && len < sizeof out - 1; c++) {
					if (c[0] == '\\' && c[1] == 'r')
						out[len++] = '\r', c++;
					else if (c[0] == '\\' && c[1] == 'n')
						out[len++] = '\n', c++;
					else if (c[0] == '\\' && c[1] == 'x' && c[2] && c[3]) {
						char h[3] = { c[2], c[3], 0 };
						out[len++] = (char)strtol(h, NULL, 16);
						c += 3;
					} else
						out[len++] = *c;
				}
		} else {
			usage();
			return LC_EXIT_USAGE;
		}
		printf("> %.*s\n", (int)strcspn(out, "\r"), out);
		if (t->write(tr, out, len, 1000, &d) < 0) {
			fprintf(stderr, "lasercal-robotctl: %s\n", d.msg);
			return LC_EXIT_HW;
		}
		double end = now_s() + wait;
		char buf[256];
		int got;
		while (now_s() < end && (got = t->read(tr, buf, sizeof buf, (int)((end - now_s()) * 1000) + 1, &d)) != 0) {
			if (got == LC_ETIMEOUT)
				break;
			if (got < 0) {
				printf("< (closed)\n");
				break;
			}
			for (size_t off = 0; off < (size_t)got;) {
				int ev;
				off += lc_link_rx_feed(&rx, buf + off, (size_t)got - off, &ev);
				if (ev == LC_RX_LINE) {
					printf("< %s\n", rx.buf);
					/* a reply is here: only a short grace for more */
					end = fmin(end, now_s() + 0.05);
				}
			}
		}
		fflush(stdout);
	}
	t->close(tr);
	return 0;
}

static void usage(void)
{
	fputs("usage: lasercal-robotctl -c OPTIONS.yaml [-v] [--record FILE] CMD...\n"
	      "  OPTIONS.yaml: the staubli driver's options mapping, or a config with robot.options\n"
	      "  move X,Y,Z,RX,RY,RZ[@MM_S]   wait [SECS]   pose   laser on|off   stop   sleep SECS\n"
	      "  run N X,Y,Z,RX,RY,RZ DX,DY,DZ   N poses: move, wait, pose, laser on, laser off\n"
	      "  raw ITEM...   protocol access, no HELO: send SEQ BODY | bytes TEXT | repeat N TEXT | wait S\n"
	      "  --settle-timeout S   for wait and run (default 10)\n",
	      stderr);
}

int main(int argc, char **argv)
{
	const char *cfg = NULL, *record = NULL;
	double settle = 10;
	int i = 1;
	for (; i < argc && argv[i][0] == '-'; i++) {
		if (!strcmp(argv[i], "-c") && i + 1 < argc)
			cfg = argv[++i];
		else if (!strcmp(argv[i], "--record") && i + 1 < argc)
			record = argv[++i];
		else if (!strcmp(argv[i], "--settle-timeout") && i + 1 < argc)
			settle = strtod(argv[++i], NULL);
		else if (!strcmp(argv[i], "-v"))
			lc_log_level = LC_LOG_DEBUG;
		else {
			usage();
			return LC_EXIT_USAGE;
		}
	}
	if (!cfg) {
		usage();
		return LC_EXIT_USAGE;
	}
	lc_yaml_doc doc = { 0 };
	lc_diag diag = { { 0 } };
	if (lc_yaml_load_file(&doc, cfg, &diag) < 0) {
		fprintf(stderr, "lasercal-robotctl: %s\n", diag.msg);
		return LC_EXIT_USAGE;
	}
	yaml_node_t *root = lc_yaml_root(&doc), *robot = lc_yaml_map_get(&doc, root, "robot");
	lc_driver_env env = { .doc = &doc, .options = robot ? lc_yaml_map_get(&doc, robot, "options") : root,
			      .config_path = cfg };
	FILE *rec = record ? fopen(record, "w") : NULL;
	if (record && !rec) {
		perror(record);
		return LC_EXIT_USAGE;
	}
	struct sigaction sa = { .sa_handler = on_term };
	sigaction(SIGTERM, &sa, NULL);
	sigaction(SIGINT, &sa, NULL);

	if (i < argc && !strcmp(argv[i], "raw")) {
		int rc = raw_session(&doc, env.options, argc - i - 1, argv + i + 1);
		lc_yaml_doc_free(&doc);
		return rc;
	}
	const lc_robot_ops *ops = &lc_robot_staubli;
	void *st = NULL;
	int rc = ops->open(&env, &st, &diag);
	if (rc < 0) {
		fprintf(stderr, "lasercal-robotctl: %s\n", diag.msg);
		lc_yaml_doc_free(&doc);
		return lc_exit_code(rc);
	}
	double t0 = now_s();
	int poses = 0;
	for (; i < argc && rc >= 0 && !terminated; i++) {
		const char *c = argv[i], *a = i + 1 < argc ? argv[i + 1] : NULL;
		double p[6], speed = 100;
		lc_rigid T;
		if (!strcmp(c, "move") && a) {
			i++;
			if (parse6(a, p, &speed) < 0) {
				fprintf(stderr, "lasercal-robotctl: bad pose '%s'\n", a);
				rc = LC_EINVAL;
				break;
			}
			lc_staubli_to_rigid(p, &T);
			rc = ops->move(st, &T, speed, &diag);
			if (rc == 0)
				printf("moved\n");
		} else if (!strcmp(c, "wait")) {
			double s = settle;
			if (a && strtod(a, NULL) > 0)
				s = strtod(argv[++i], NULL);
			rc = ops->wait_settled(st, s, &diag);
			if (rc == 0)
				printf("settled\n");
		} else if (!strcmp(c, "pose")) {
			rc = ops->read_pose(st, &T, &diag);
			if (rc == 0)
				print_pose(stdout, "pose", &T);
		} else if (!strcmp(c, "laser") && a) {
			i++;
			rc = ops->laser(st, !strcmp(a, "on"), &diag);
			if (rc == 0)
				printf("laser %s\n", a);
		} else if (!strcmp(c, "stop")) {
			rc = ops->stop(st);
			printf("stop: %s\n", rc == 0 ? "ok" : lc_strerror(rc));
		} else if (!strcmp(c, "sleep") && a) {
			i++;
			double s = strtod(a, NULL);
			struct timespec ts = { (time_t)s, (long)((s - floor(s)) * 1e9) };
			nanosleep(&ts, NULL);
		} else if (!strcmp(c, "run") && i + 3 < argc) {
			int n = atoi(argv[i + 1]);
			double d[6] = { 0 };
			if (parse6(argv[i + 2], p, &speed) < 0 ||
			    sscanf(argv[i + 3], "%lf,%lf,%lf", &d[0], &d[1], &d[2]) != 3) {
				fprintf(stderr, "lasercal-robotctl: bad run arguments\n");
				rc = LC_EINVAL;
				break;
			}
			i += 3;
			for (int k = 0; k < n && rc >= 0 && !terminated; k++) {
				double q[6];
				for (int j = 0; j < 6; j++)
					q[j] = p[j] + (j < 3 ? k * d[j] : 0);
				lc_staubli_to_rigid(q, &T);
				if ((rc = ops->move(st, &T, speed, &diag)) < 0 ||
				    (rc = ops->wait_settled(st, settle, &diag)) < 0 ||
				    (rc = ops->read_pose(st, &T, &diag)) < 0 ||
				    (rc = ops->laser(st, 1, &diag)) < 0 || (rc = ops->laser(st, 0, &diag)) < 0)
					break;
				char tag[32];
				snprintf(tag, sizeof tag, "pose %d", k);
				print_pose(stdout, tag, &T);
				if (rec)
					print_pose(rec, tag, &T);
				poses++;
			}
			printf("run: %d poses\n", poses);
		} else {
			usage();
			rc = LC_EINVAL;
			break;
		}
		fflush(stdout);
	}
	int exit_code = LC_EXIT_OK;
	if (rc < 0 || terminated) {
		if (terminated)
			fprintf(stderr, "lasercal-robotctl: terminated\n");
		else
			fprintf(stderr, "lasercal-robotctl: %s: %s\n", lc_strerror(rc), diag.msg);
		int src = ops->stop(st);
		fprintf(stderr, "lasercal-robotctl: stop (STOP, laser off): %s\n",
			src == 0 ? "done" : "link unavailable");
		exit_code = terminated ? LC_EXIT_FAILED : lc_exit_code(rc);
	}
	fprintf(stderr, "lasercal-robotctl: %d poses in %.3f s\n", poses, now_s() - t0);
	if (rec)
		fclose(rec);
	ops->close(st);
	lc_yaml_doc_free(&doc);
	return exit_code;
}
