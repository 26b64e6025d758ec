/* Robot link benchmark: round-trip latency per protocol v1 command and the
 * link overhead per calibration pose (MOVL, WAIT, POSE, DOUT on, DOUT off)
 * against build/staubli-emu, over loopback TCP and over a pty through
 * libserialport. The pty part needs the LD_PRELOAD shim of
 * tests/shim/pty_shim.c: the benchmark builds it (cc) into
 * $BUILD/bench/pty_shim.so if needed and re-runs itself under it.
 * Environment: BUILD (default build), LC_BENCH_N (round trips per command). */
#include "lasercal/link.h"
#include "lasercal/log.h"

#include <errno.h>
#include <math.h>
#include <signal.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

extern char **environ;

static double now_s(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (double)ts.tv_sec + ts.tv_nsec * 1e-9;
}

static int cmp_d(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;
	return x < y ? -1 : x > y;
}

static void report(const char *tr, const char *what, double *us, int n)
{
	double sum = 0;
	for (int i = 0; i < n; i++)
		sum += us[i];
	qsort(us, (size_t)n, sizeof us[0], cmp_d);
	printf("%-6s %-34s %9.1f %9.1f %9.1f %9.1f\n", tr, what, us[n / 2], us[(int)(n * 0.99)],
	       sum / n, us[n - 1]);
}

/* Start the emulator; its first stdout line says where it listens. */
static pid_t start_emu(const char *build, const char *mode, char *where, size_t size)
{
	char emu[512];
	snprintf(emu, sizeof emu, "%s/staubli-emu", build);
	int p[2];
	if (pipe(p) < 0)
		return -1;
	posix_spawn_file_actions_t fa;
	posix_spawn_file_actions_init(&fa);
	posix_spawn_file_actions_adddup2(&fa, p[1], 1);
	posix_spawn_file_actions_addclose(&fa, p[0]);
	char *argv_tcp[] = { emu, "--tcp", "127.0.0.1:0", "--settle", "0", "--log", "/dev/null", NULL };
	char *argv_pty[] = { emu, "--pty", "--settle", "0", "--log", "/dev/null", NULL };
	/* the emulator must not inherit the shim */
	char *env[] = { NULL };
	pid_t pid;
	int rc = posix_spawn(&pid, emu, &fa, NULL, strcmp(mode, "tcp") ? argv_pty : argv_tcp, env);
	posix_spawn_file_actions_destroy(&fa);
	close(p[1]);
	if (rc) {
		fprintf(stderr, "bench_link: cannot start %s: %s\n", emu, strerror(rc));
		close(p[0]);
		return -1;
	}
	FILE *f = fdopen(p[0], "r");
	char line[512] = "";
	if (!f || !fgets(line, sizeof line, f)) {
		fprintf(stderr, "bench_link: %s printed nothing\n", emu);
		kill(pid, SIGTERM);
		return -1;
	}
	fclose(f);
	line[strcspn(line, "\n")] = 0;
	snprintf(where, size, "%s", strchr(line, ' ') ? strchr(line, ' ') + 1 : line);
	return pid;
}

static int bench(const char *build, const char *mode, int n)
{
	char where[200];
	pid_t pid = start_emu(build, mode, where, sizeof where);
	if (pid < 0)
		return -1;
	lc_link_config cfg;
	lc_link_config_default(&cfg);
	if (!strcmp(mode, "tcp")) {
		char *colon = strrchr(where, ':');
		*colon = 0;
		snprintf(cfg.transport.host, sizeof cfg.transport.host, "%s", where);
		cfg.transport.port = atoi(colon + 1);
	} else {
		cfg.transport.kind = LC_TRANSPORT_SERIAL;
		snprintf(cfg.transport.device, sizeof cfg.transport.device, "%s", where);
	}
	lc_link *l;
	lc_diag d = { { 0 } };
	int rc = lc_link_open(&cfg, &l, &d);
	if (rc < 0) {
		fprintf(stderr, "bench_link: %s: %s\n", mode, d.msg);
		kill(pid, SIGTERM);
		waitpid(pid, NULL, 0);
		return rc;
	}
	double *us = calloc((size_t)n, sizeof *us);
	static const char *const cmds[] = { "HELO 1", "STAT", "POSE", "JNTS", "DOUT 0 1", "WAIT 1",
					    "STOP", NULL };
	lc_link_reply r;
	double wait_median_us = 0;
	for (int c = 0; cmds[c]; c++) {
		for (int i = 0; i < n && rc >= 0; i++) {
			double t = now_s();
			rc = lc_link_request(l, cmds[c], 1, 0, &r, &d);
			us[i] = (now_s() - t) * 1e6;
		}
		char what[64];
		snprintf(what, sizeof what, "%s%s", cmds[c], !strcmp(cmds[c], "WAIT 1") ? " (settled)" : "");
		if (rc >= 0)
			report(mode, what, us, n);
		if (!strcmp(cmds[c], "WAIT 1"))
			wait_median_us = us[n / 2];
	}
	/* MOVL to where the arm is (the emulator's home), then STOP so the queue never fills */
	const char *movl = "MOVL 400.000 0.000 400.000 180.0000 0.0000 0.0000 250.000";
	for (int i = 0; i < n && rc >= 0; i++) {
		double t = now_s();
		rc = lc_link_request(l, movl, 0, 0, &r, &d);
		us[i] = (now_s() - t) * 1e6;
		if (rc >= 0)
			rc = lc_link_request(l, "STOP", 0, 0, &r, &d);
	}
	if (rc >= 0)
		report(mode, "MOVL", us, n);
	/* one pose of a calibration run: MOVL, WAIT, POSE, DOUT 1, DOUT 0. Its link
	 * overhead is the four plain round trips timed inside the cycle plus
	 * the median WAIT round trip on a settled arm (the WAIT of the cycle
	 * also holds the motion, which the emulator reports in whole ms only). */
	double wait_settled = wait_median_us;
	int poses = n / 10 > 50 ? n / 10 : 50;
	double *ov = calloc((size_t)poses, sizeof *ov);
	for (int i = 0; i < poses && rc >= 0; i++) {
		char mv[128];
		snprintf(mv, sizeof mv, "MOVL %.3f 0.000 400.000 180.0000 0.0000 0.0000 250.000",
			 400.0 + (i % 2) * 0.01);
		double t = now_s(), t1, t2;
		if ((rc = lc_link_request(l, mv, 0, 0, &r, &d)) < 0)
			break;
		t1 = now_s();
		if ((rc = lc_link_request(l, "WAIT 5.000", 5, 0, &r, &d)) < 0)
			break;
		t2 = now_s();
		if ((rc = lc_link_request(l, "POSE", 0, 0, &r, &d)) < 0 ||
		    (rc = lc_link_request(l, "DOUT 0 1", 0, 0, &r, &d)) < 0 ||
		    (rc = lc_link_request(l, "DOUT 0 0", 0, 0, &r, &d)) < 0)
			break;
		double end = now_s();
		us[i] = (end - t) * 1e6;
		ov[i] = ((t1 - t) + (end - t2)) * 1e6 + wait_settled;
	}
	if (rc >= 0) {
		report(mode, "pose cycle (5 requests + 10 ms move)", us, poses);
		report(mode, "pose cycle link overhead", ov, poses);
	} else {
		fprintf(stderr, "bench_link: %s: %s\n", mode, d.msg);
	}
	const lc_link_stats *s = lc_link_get_stats(l);
	printf("%-6s %lu requests, %lu retries, %lu bytes out, %lu bytes in\n", mode, s->requests,
	       s->retries, s->bytes_out, s->bytes_in);
	free(ov);
	free(us);
	lc_link_close(l);
	kill(pid, SIGTERM);
	waitpid(pid, NULL, 0);
	return rc < 0 ? rc : 0;
}

int main(int argc, char **argv)
{
	const char *build = getenv("BUILD") && *getenv("BUILD") ? getenv("BUILD") : "build";
	const char *ns = getenv("LC_BENCH_N");
	int n = ns && atoi(ns) > 10 ? atoi(ns) : 2000;
	lc_log_level = LC_LOG_WARN;
	signal(SIGPIPE, SIG_IGN);
	int pty_pass = argc > 1 && !strcmp(argv[1], "--pty-pass");
	if (!pty_pass) {
		printf("bench_link: protocol v1 round trips against staubli-emu, %d per command (LC_BENCH_N)\n", n);
		printf("%-6s %-34s %9s %9s %9s %9s\n", "link", "request", "median_us", "p99_us", "mean_us",
		       "max_us");
		fflush(stdout);
		if (bench(build, "tcp", n) < 0)
			return 1;
		/* the pty needs the shim preloaded: run ourselves again under it */
		char shim[300], cmd[1200];
		snprintf(shim, sizeof shim, "%s/bench/pty_shim.so", build);
		snprintf(cmd, sizeof cmd,
			 "[ -e '%s' ] && [ ! tests/shim/pty_shim.c -nt '%s' ] || "
			 "cc -shared -fPIC -O2 -o '%s' tests/shim/pty_shim.c -ldl",
			 shim, shim, shim);
		if (system(cmd) != 0) {
			printf("pty    skipped: cannot build the LD_PRELOAD shim (%s)\n", cmd);
			return 0;
		}
		setenv("LD_PRELOAD", shim, 1);
		fflush(stdout);
		execl("/proc/self/exe", argv[0], "--pty-pass", (char *)NULL);
		printf("pty    skipped: re-exec failed: %s\n", strerror(errno));
		return 0;
	}
	unsetenv("LD_PRELOAD");
	return bench(build, "pty", n) < 0 ? 1 : 0;
}
