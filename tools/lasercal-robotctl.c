/* lasercal-robotctl: open a robot driver (through the registry: `staubli`
 * unless the options file names another) from a YAML options file and run a
 * sequence of commands, the way the run loop would; for the end-to-end tests
 * against staubli-emu and for a first check of a real cell. The options and
 * every command are checked before anything connects. On any failure (or
 * SIGTERM) it stops the arm, switches the laser off and exits with the
 * contract's exit code; --record keeps the poses read so far. */
#include "lasercal/driver.h"
#include "lasercal/link.h"
#include "lasercal/log.h"
#include "lasercal/transport.h"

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

/* Raw protocol access for testing the other end: no HELO, no retries.
 * "send SEQ BODY" frames and sends; "bytes TEXT" sends TEXT with \r \n \xHH
 * escapes; "repeat N TEXT" sends TEXT N times; after each item every line that
 * arrives is printed as "< LINE": the first within "wait S" seconds (default
 * 0.3), more within 50 ms of the last. The items were checked (check_raw). */
static int raw_session(const lc_transport_config *cfg, int n, char **items)
{
	lc_diag d = { { 0 } };
	const lc_transport_ops *t = lc_transport_for(cfg);
	void *tr;
	if (t->open(cfg, &tr, &d) < 0) {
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
			len = (size_t)lc_link_frame(out, atoi(items[k + 1]), items[k + 2]);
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

static const char usage_text[] =
	"usage: lasercal-robotctl -c OPTIONS.yaml [--driver NAME] [-v] [--record FILE]\n"
	"                         [--settle-timeout S] CMD...\n"
	"  OPTIONS.yaml: the driver's options mapping, or a config with robot.driver and\n"
	"                robot.options; --driver NAME: a driver compiled in (%s;\n"
	"                default: the config's robot.driver, else staubli)\n"
	"  CMD: move X,Y,Z,RX,RY,RZ[@MM_S]   wait [SECS]   pose   laser on|off   stop   sleep SECS\n"
	"       run N X,Y,Z,RX,RY,RZ[@MM_S] DX,DY,DZ   N poses: move, wait, pose, laser on, laser off\n"
	"       raw ITEM...   protocol access, no HELO: send SEQ BODY | bytes TEXT | repeat N TEXT | wait S\n"
	"  --settle-timeout S   for wait and run (default 10)\n"
	"  the options and every command are checked before anything connects (usage errors: exit 2)\n";

static void usage(FILE *f)
{
	fprintf(f, usage_text, lc_robot_driver_names());
}

/* One command of the sequence, checked before the driver opens. */
enum cmd_kind { C_MOVE, C_WAIT, C_POSE, C_LASER, C_STOP, C_SLEEP, C_RUN };
typedef struct cmd {
	enum cmd_kind kind;
	double p[6], speed, secs, d[3];
	int n, on;
} cmd;

/* A positive finite number, the whole string. */
static int parse_secs(const char *s, double *out)
{
	char *end;
	double v = strtod(s, &end);
	if (end == s || *end || !isfinite(v) || v <= 0 || v > 3600)
		return -1;
	*out = v;
	return 0;
}

/* Parse argv[*i] (and its arguments) into c; -1 with why filled in. */
static int parse_cmd(int argc, char **argv, int *i, double settle, cmd *c, char *why, size_t wlen)
{
	const char *w = argv[*i], *a = *i + 1 < argc ? argv[*i + 1] : NULL;
	memset(c, 0, sizeof *c);
	c->speed = 100;
	c->secs = settle;
	if (!strcmp(w, "move")) {
		c->kind = C_MOVE;
		if (!a || parse6(a, c->p, &c->speed) < 0)
			return snprintf(why, wlen, "move needs X,Y,Z,RX,RY,RZ[@MM_S] (mm, deg), got '%s'",
					a ? a : "nothing"), -1;
		(*i)++;
	} else if (!strcmp(w, "wait")) {
		c->kind = C_WAIT;
		if (a && parse_secs(a, &c->secs) == 0)
			(*i)++;
	} else if (!strcmp(w, "pose")) {
		c->kind = C_POSE;
	} else if (!strcmp(w, "laser")) {
		c->kind = C_LASER;
		if (!a || (strcmp(a, "on") && strcmp(a, "off")))
			return snprintf(why, wlen, "laser needs on or off, got '%s'", a ? a : "nothing"), -1;
		c->on = !strcmp(a, "on");
		(*i)++;
	} else if (!strcmp(w, "stop")) {
		c->kind = C_STOP;
	} else if (!strcmp(w, "sleep")) {
		c->kind = C_SLEEP;
		if (!a || parse_secs(a, &c->secs) < 0)
			return snprintf(why, wlen, "sleep needs seconds (0 < S <= 3600), got '%s'",
					a ? a : "nothing"), -1;
		(*i)++;
	} else if (!strcmp(w, "run")) {
		c->kind = C_RUN;
		char *end = NULL;
		long n = *i + 3 < argc ? strtol(argv[*i + 1], &end, 10) : 0;
		if (*i + 3 >= argc || !end || *end || n < 1 || n > 100000 ||
		    parse6(argv[*i + 2], c->p, &c->speed) < 0 ||
		    sscanf(argv[*i + 3], "%lf,%lf,%lf", &c->d[0], &c->d[1], &c->d[2]) != 3)
			return snprintf(why, wlen, "run needs N X,Y,Z,RX,RY,RZ[@MM_S] DX,DY,DZ "
					"(1 <= N <= 100000)"), -1;
		c->n = (int)n;
		*i += 3;
	} else {
		return snprintf(why, wlen, "unknown command '%s' (move, wait, pose, laser, stop, sleep, run, raw)",
				w), -1;
	}
	return 0;
}

/* Raw items, checked before anything is sent. */
static int check_raw(int n, char **items, char *why, size_t wlen)
{
	for (int k = 0; k < n; k++) {
		const char *w = items[k];
		int need = !strcmp(w, "send") || !strcmp(w, "repeat") ? 2 :
			   !strcmp(w, "bytes") || !strcmp(w, "wait") ? 1 : -1;
		if (need < 0)
			return snprintf(why, wlen, "raw: unknown item '%s' (send SEQ BODY, bytes TEXT, "
					"repeat N TEXT, wait S)", w), -1;
		if (k + need >= n)
			return snprintf(why, wlen, "raw: %s needs %d argument%s", w, need, need > 1 ? "s" : ""), -1;
		char framed[LC_LINK_LINE_MAX + 1];
		if (!strcmp(w, "send") && lc_link_frame(framed, atoi(items[k + 1]), items[k + 2]) < 0)
			return snprintf(why, wlen, "raw: cannot frame '%s' as seq %s (printable ASCII without "
					"'$' '*', seq 0..9999, at most %d bytes framed)", items[k + 2],
					items[k + 1], LC_LINK_LINE_MAX), -1;
		k += need;
	}
	return 0;
}

typedef struct counts {
	int moves, poses;
} counts;

static int run_cmd(const lc_robot_ops *ops, void *st, const cmd *c, double settle, FILE *rec,
		   counts *k, lc_diag *diag)
{
	lc_rigid T;
	int rc = 0;
	switch (c->kind) {
	case C_MOVE:
		lc_staubli_to_rigid(c->p, &T);
		if ((rc = ops->move(st, &T, c->speed, diag)) == 0) {
			k->moves++;
			printf("moved\n");
		}
		break;
	case C_WAIT:
		if ((rc = ops->wait_settled(st, c->secs, diag)) == 0)
			printf("settled\n");
		break;
	case C_POSE:
		if ((rc = ops->read_pose(st, &T, diag)) == 0) {
			k->poses++;
			print_pose(stdout, "pose", &T);
		}
		break;
	case C_LASER:
		if ((rc = ops->laser(st, c->on, diag)) == 0)
			printf("laser %s\n", c->on ? "on" : "off");
		break;
	case C_STOP:
		rc = ops->stop(st);
		printf("stop: %s\n", rc == 0 ? "ok" : lc_strerror(rc));
		if (rc < 0)
			lc_fail(diag, rc, "stop failed");
		break;
	case C_SLEEP: {
		struct timespec ts = { (time_t)c->secs, (long)((c->secs - floor(c->secs)) * 1e9) };
		nanosleep(&ts, NULL);
		break;
	}
	case C_RUN: {
		int done = 0;
		for (int n = 0; n < c->n && rc >= 0 && !terminated; n++) {
			double q[6];
			for (int j = 0; j < 6; j++)
				q[j] = c->p[j] + (j < 3 ? n * c->d[j] : 0);
			lc_staubli_to_rigid(q, &T);
			if ((rc = ops->move(st, &T, c->speed, diag)) < 0)
				break;
			k->moves++;
			if ((rc = ops->wait_settled(st, settle, diag)) < 0 ||
			    (rc = ops->read_pose(st, &T, diag)) < 0)
				break;
			k->poses++;
			if ((rc = ops->laser(st, 1, diag)) < 0 || (rc = ops->laser(st, 0, diag)) < 0)
				break;
			char tag[32];
			snprintf(tag, sizeof tag, "pose %d", n);
			print_pose(stdout, tag, &T);
			if (rec)
				print_pose(rec, tag, &T);
			done++;
		}
		printf("run: %d poses\n", done);
		break;
	}
	}
	fflush(stdout);
	return rc;
}

int main(int argc, char **argv)
{
	const char *cfg = NULL, *record = NULL, *driver = NULL;
	double settle = 10;
	lc_log_ident = "lasercal-robotctl";
	int i = 1;
	for (; i < argc && argv[i][0] == '-'; i++) {
		if (!strcmp(argv[i], "-h") || !strcmp(argv[i], "--help")) {
			usage(stdout);
			return LC_EXIT_OK;
		} else if (!strcmp(argv[i], "-c") && i + 1 < argc) {
			cfg = argv[++i];
		} else if (!strcmp(argv[i], "--driver") && i + 1 < argc) {
			driver = argv[++i];
		} else if (!strcmp(argv[i], "--record") && i + 1 < argc) {
			record = argv[++i];
		} else if (!strcmp(argv[i], "--settle-timeout") && i + 1 < argc) {
			if (parse_secs(argv[++i], &settle) < 0) {
				fprintf(stderr, "lasercal-robotctl: --settle-timeout needs seconds (0 < S <= 3600), "
					"got '%s'\n", argv[i]);
				return LC_EXIT_USAGE;
			}
		} else if (!strcmp(argv[i], "-v")) {
			lc_log_level = LC_LOG_DEBUG;
		} else {
			fprintf(stderr, "lasercal-robotctl: unknown option '%s' or missing value\n", argv[i]);
			usage(stderr);
			return LC_EXIT_USAGE;
		}
	}
	if (!cfg) {
		fprintf(stderr, "lasercal-robotctl: -c OPTIONS.yaml is required\n");
		usage(stderr);
		return LC_EXIT_USAGE;
	}
	if (i == argc) {
		fprintf(stderr, "lasercal-robotctl: no command given\n");
		usage(stderr);
		return LC_EXIT_USAGE;
	}
	int raw = !strcmp(argv[i], "raw");
	/* every command checked before anything connects */
	int ncmds = 0;
	cmd *cmds = raw ? NULL : calloc((size_t)(argc - i), sizeof *cmds);
	char why[256] = "";
	if (raw ? check_raw(argc - i - 1, argv + i + 1, why, sizeof why) < 0 : !cmds) {
		fprintf(stderr, "lasercal-robotctl: %s; nothing was sent\n", why[0] ? why : "out of memory");
		return raw ? LC_EXIT_USAGE : LC_EXIT_FAILED;
	}
	for (int j = i; !raw && j < argc; j++, ncmds++)
		if (parse_cmd(argc, argv, &j, settle, &cmds[ncmds], why, sizeof why) < 0) {
			fprintf(stderr, "lasercal-robotctl: %s; nothing was sent\n", why);
			usage(stderr);
			free(cmds);
			return LC_EXIT_USAGE;
		}

	lc_yaml_doc doc = { 0 };
	lc_diag diag = { { 0 } };
	if (lc_yaml_load_file(&doc, cfg, &diag) < 0) {
		fprintf(stderr, "lasercal-robotctl: %s\n", diag.msg);
		free(cmds);
		return LC_EXIT_USAGE;
	}
	yaml_node_t *root = lc_yaml_root(&doc), *robot = lc_yaml_map_get(&doc, root, "robot");
	lc_driver_env env = { .doc = &doc, .options = robot ? lc_yaml_map_get(&doc, robot, "options") : root,
			      .config_path = cfg };
	const char *from_cfg = NULL;
	if (!driver && robot && lc_yaml_get_string(&doc, lc_yaml_map_get(&doc, robot, "driver"), NULL,
						    &from_cfg, &diag) == 0)
		driver = from_cfg;
	if (!driver)
		driver = "staubli";
	const lc_robot_ops *ops = lc_robot_driver(driver);
	int rc = 0;
	if (!ops) {
		fprintf(stderr, "lasercal-robotctl: no robot driver '%s' (compiled in: %s)\n", driver,
			lc_robot_driver_names());
		rc = LC_EINVAL;
	} else if (ops->check_options && (rc = ops->check_options(&env, &diag)) < 0) {
		fprintf(stderr, "lasercal-robotctl: %s\n", diag.msg);
	}
	lc_transport_config tcfg;
	lc_transport_config_default(&tcfg);
	if (rc == 0 && raw && (rc = lc_transport_options_parse(&doc, env.options, driver, &tcfg, &diag)) < 0)
		fprintf(stderr, "lasercal-robotctl: %s\n", diag.msg);
	FILE *rec = NULL;
	if (rc == 0 && record && !(rec = fopen(record, "w"))) {
		perror(record);
		rc = LC_EINVAL;
	}
	if (rc < 0) {
		lc_yaml_doc_free(&doc);
		free(cmds);
		return LC_EXIT_USAGE;
	}
	struct sigaction sa = { .sa_handler = on_term };
	sigaction(SIGTERM, &sa, NULL);
	sigaction(SIGINT, &sa, NULL);

	if (raw) {
		rc = raw_session(&tcfg, argc - i - 1, argv + i + 1);
		if (rec)
			fclose(rec);
		lc_yaml_doc_free(&doc);
		return rc;
	}
	void *st = NULL;
	rc = ops->open(&env, &st, &diag);
	if (rc < 0) {
		fprintf(stderr, "lasercal-robotctl: %s\n", diag.msg);
		if (rec)
			fclose(rec);
		lc_yaml_doc_free(&doc);
		free(cmds);
		return lc_exit_code(rc);
	}
	double t0 = now_s();
	counts k = { 0, 0 };
	for (int c = 0; c < ncmds && rc >= 0 && !terminated; c++)
		rc = run_cmd(ops, st, &cmds[c], settle, rec, &k, &diag);
	int exit_code = LC_EXIT_OK;
	if (rc < 0 || terminated) {
		if (terminated)
			fprintf(stderr, "lasercal-robotctl: terminated\n");
		else
			fprintf(stderr, "lasercal-robotctl: %s: %s\n", lc_strerror(rc),
				diag.msg[0] ? diag.msg : "(no reason given by the driver)");
		int src = ops->stop(st);
		fprintf(stderr, "lasercal-robotctl: stop (STOP, laser off): %s\n",
			src == 0 ? "done" : "link unavailable");
		exit_code = terminated ? LC_EXIT_FAILED : lc_exit_code(rc);
	}
	fprintf(stderr, "lasercal-robotctl: %d move%s, %d pose%s read in %.3f s\n", k.moves,
		k.moves == 1 ? "" : "s", k.poses, k.poses == 1 ? "" : "s", now_s() - t0);
	if (rec)
		fclose(rec);
	ops->close(st);
	lc_yaml_doc_free(&doc);
	free(cmds);
	return exit_code;
}
