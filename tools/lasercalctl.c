/* lasercalctl: talk to a running `lasercald -n` over its control socket.
 *
 *   lasercalctl [--socket PATH] [--json] [--timeout S] status|calibrate|abort|continue|verify|result
 *   lasercalctl [--socket PATH] --raw      stdin to the socket as is, replies to stdout
 *
 * One command, one reply line ("OK {json}" or "ER reason"; protocol in
 * doc/service.md). Readable output by default, the reply's JSON with --json.
 * Exit: 0 ok, 1 the service refused or the command failed, 2 usage, 3 the
 * service cannot be reached (or hung up / timed out before replying, or
 * turned the connection away: "ER too many clients", printed). */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

#include "lasercal/service.h"

enum { EXIT_OK = 0, EXIT_CMD = 1, EXIT_USAGE = 2, EXIT_UNREACHABLE = 3 };

static const char usage[] =
	"usage: lasercalctl [--socket PATH] [--json] [--timeout S] COMMAND\n"
	"       lasercalctl [--socket PATH] --raw      (protocol lines from stdin, replies to stdout)\n"
	"commands:\n"
	"  status     state of the service and progress of a run\n"
	"  calibrate  start a calibration run\n"
	"  abort      stop the run (robot stopped, laser off, dataset kept); waits until it has stopped\n"
	"  continue   the working plane is in place after a plane-change pause\n"
	"  verify     check the current calibration\n"
	"  result     the current calibration\n"
	"socket default " LC_SERVICE_SOCKET_DEFAULT "\n";

static double now_s(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + ts.tv_nsec * 1e-9;
}

/* {"error":"WHY"} on stdout, so that a --json caller always gets an object. */
static void json_error(const char *why)
{
	printf("{\"error\":\"");
	for (const char *p = why; *p; p++)
		if ((unsigned char)*p < 0x20)
			printf("\\u%04x", (unsigned char)*p);
		else
			printf(*p == '"' || *p == '\\' ? "\\%c" : "%c", *p);
	printf("\"}\n");
	fflush(stdout);
}

/* -1 with why filled in (also printed on stderr) when the service is unreachable. */
static int connect_to(const char *path, char *why, size_t wlen)
{
	struct sockaddr_un a = { .sun_family = AF_UNIX };
	if (strlen(path) >= sizeof a.sun_path) {
		snprintf(why, wlen, "%s: socket path too long", path);
		fprintf(stderr, "lasercalctl: %s\n", why);
		return -1;
	}
	memcpy(a.sun_path, path, strlen(path) + 1);
	int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
	if (fd < 0 || connect(fd, (struct sockaddr *)&a, sizeof a) < 0) {
		snprintf(why, wlen, "cannot reach the service at %s: %s", path, strerror(errno));
		fprintf(stderr, "lasercalctl: %s\n", why);
		if (fd >= 0)
			close(fd);
		return -1;
	}
	return fd;
}

static int send_all(int fd, const char *p, size_t n)
{
	while (n) {
		ssize_t k = send(fd, p, n, MSG_NOSIGNAL);
		if (k < 0) {
			if (errno == EINTR)
				continue;
			return -1;
		}
		p += k;
		n -= (size_t)k;
	}
	return 0;
}

/* One reply line into buf (without '\n'); -1 on a timeout, -2 when the
 * service closed the connection (or it failed) first. */
static int read_line(int fd, char *buf, size_t len, double timeout_s)
{
	size_t n = 0;
	double end = now_s() + timeout_s;
	for (;;) {
		double left = end - now_s();
		if (left <= 0)
			return -1;
		struct pollfd p = { .fd = fd, .events = POLLIN };
		int r = poll(&p, 1, (int)(left * 1000) + 1);
		if (r < 0 && errno == EINTR)
			continue;
		if (r < 0)
			return -2;
		if (r == 0)
			return -1;
		char c;
		ssize_t k = recv(fd, &c, 1, 0);
		if (k < 0 && errno == EINTR)
			continue;
		if (k <= 0)
			return -2;
		if (c == '\n') {
			buf[n] = 0;
			return 0;
		}
		if (n + 1 < len)
			buf[n++] = c;
	}
}

/* ---- just enough JSON to read the service's replies ---- */
static const char *skip_ws(const char *p)
{
	while (*p == ' ' || *p == '\t' || *p == '\n' || *p == '\r')
		p++;
	return p;
}

/* The end of the value starting at p (NULL if malformed). */
static const char *skip_value(const char *p)
{
	p = skip_ws(p);
	if (*p == '"') {
		for (p++; *p && *p != '"'; p++)
			if (*p == '\\' && p[1])
				p++;
		return *p ? p + 1 : NULL;
	}
	if (*p == '{' || *p == '[') {
		char close = *p == '{' ? '}' : ']';
		p = skip_ws(p + 1);
		if (*p == close)
			return p + 1;
		for (;;) {
			if (close == '}') {
				if (!(p = skip_value(p)))
					return NULL;
				p = skip_ws(p);
				if (*p++ != ':')
					return NULL;
			}
			if (!(p = skip_value(p)))
				return NULL;
			p = skip_ws(p);
			if (*p == close)
				return p + 1;
			if (*p++ != ',')
				return NULL;
		}
	}
	const char *s = p;
	while (*p && !strchr(",}] \t\r\n", *p))
		p++;
	return p > s ? p : NULL;
}

/* The raw text of obj's member `key` into out ("" when absent). */
static void jget(const char *obj, const char *key, char *out, size_t len)
{
	out[0] = 0;
	const char *p = skip_ws(obj);
	if (*p++ != '{')
		return;
	size_t kl = strlen(key);
	for (;;) {
		p = skip_ws(p);
		if (*p != '"')
			return;
		const char *k = p + 1, *ke = skip_value(p);
		if (!ke)
			return;
		p = skip_ws(ke);
		if (*p++ != ':')
			return;
		p = skip_ws(p);
		const char *ve = skip_value(p);
		if (!ve)
			return;
		if ((size_t)(ke - 1 - k) == kl && !strncmp(k, key, kl)) {
			size_t n = (size_t)(ve - p) < len ? (size_t)(ve - p) : len - 1;
			memcpy(out, p, n);
			out[n] = 0;
			return;
		}
		p = skip_ws(ve);
		if (*p++ != ',')
			return;
	}
}

/* A string member, unquoted (escapes other than \" \\ kept as they are). */
static void jstr(const char *obj, const char *key, char *out, size_t len)
{
	char raw[2048];
	jget(obj, key, raw, sizeof raw);
	out[0] = 0;
	if (raw[0] != '"')
		return;
	size_t n = 0;
	for (const char *p = raw + 1; *p && *p != '"' && n + 1 < len; p++) {
		if (*p == '\\' && (p[1] == '"' || p[1] == '\\'))
			p++;
		out[n++] = *p;
	}
	out[n] = 0;
}

static double jnum(const char *obj, const char *key)
{
	char raw[64];
	jget(obj, key, raw, sizeof raw);
	char *end;
	double v = strtod(raw, &end);
	return end != raw ? v : NAN;
}

/* ---- readable output ---- */
/* A verify reply or status' last_verify: the verdict and the figures. */
static void print_verify(const char *label, const char *j)
{
	char outcome[32], verdict[600], ds[1200], res[1200];
	jstr(j, "outcome", outcome, sizeof outcome);
	jstr(j, "verdict", verdict, sizeof verdict);
	jstr(j, "dataset", ds, sizeof ds);
	jstr(j, "result", res, sizeof res);
	/* the verdict usually starts with the outcome word: not twice */
	size_t ol = strlen(outcome);
	if (ol && !strncmp(verdict, outcome, ol) && (verdict[ol] == ':' || verdict[ol] == ' ' || !verdict[ol]))
		printf("%s%s\n", label, verdict);
	else
		printf("%s%s (%s)\n", label, outcome, verdict);
	if (isfinite(jnum(j, "rms_px")))
		printf("  residuals of %.0f stripe centres (%.0f of %.0f poses): RMS %.3f px, max %.3f px; "
		       "in the plane RMS %.3f mm, max %.3f mm\n", jnum(j, "points"), jnum(j, "recorded"),
		       jnum(j, "poses"), jnum(j, "rms_px"), jnum(j, "max_px"), jnum(j, "rms_mm"), jnum(j, "max_mm"));
	printf("  limits: %.3f px, %.3f mm (0: off); calibration %s\n", jnum(j, "drift_px"), jnum(j, "drift_mm"),
	       res[0] ? res : "?");
	if (ds[0])
		printf("  dataset: %s\n", ds);
}

static void print_status(const char *j)
{
	char state[32], phase[32], last[1200], run[4096];
	jstr(j, "state", state, sizeof state);
	jstr(j, "phase", phase, sizeof phase);
	int show_phase = phase[0] && strcmp(phase, state);  /* "paused (paused)" said once */
	printf("state: %s%s%s%s\n", state, show_phase ? " (" : "", show_phase ? phase : "", show_phase ? ")" : "");
	double pose = jnum(j, "pose"), poses = jnum(j, "poses");
	if (isfinite(pose) && isfinite(poses)) {
		/* planes counted from 1 as on lasercald's own screen (JSON: the dataset's index) */
		double plane = jnum(j, "plane"), planes = jnum(j, "planes");
		printf("progress: pose %.0f of %.0f", pose, poses);
		if (isfinite(plane) && plane >= 0)
			printf(", plane %.0f of %.0f", plane + 1, planes);
		printf(", elapsed %.1f s", jnum(j, "elapsed_s"));
		double eta = jnum(j, "eta_s");
		if (isfinite(eta))
			printf(", ETA %.1f s", eta);
		printf("\n");
	}
	if (!strcmp(state, "paused"))
		printf("waiting: put the working plane in pose %.0f of %.0f, then 'lasercalctl continue' (or 'abort')\n",
		       jnum(j, "paused_plane") + 1, jnum(j, "planes"));
	jstr(j, "last_result", last, sizeof last);
	printf("current result: %s\n", last[0] ? last : "none");
	jget(j, "last_run", run, sizeof run);
	if (run[0] == '{') {
		char outcome[32], msg[600], ds[1200];
		jstr(run, "outcome", outcome, sizeof outcome);
		jstr(run, "message", msg, sizeof msg);
		jstr(run, "dataset", ds, sizeof ds);
		printf("last run: %s (%s), %.0f samples", outcome, msg, jnum(run, "samples"));
		double rms = jnum(run, "rms_px");
		if (isfinite(rms))
			printf(", rms %.3f px", rms);
		printf("\n");
		if (ds[0])
			printf("last dataset: %s\n", ds);
	}
	jget(j, "last_verify", run, sizeof run);
	if (run[0] == '{') {
		char when[40];
		jstr(run, "time", when, sizeof when);
		printf("last verify (%s): ", when);
		print_verify("", run);
	}
}

static void print_vec(const char *label, const char *obj, const char *key)
{
	char raw[256];
	jget(obj, key, raw, sizeof raw);
	printf("%s%s\n", label, raw[0] ? raw : "?");
}

static void print_result(const char *j)
{
	char path[1200], written[40], cam[2048], cib[1024], las[512], planes[4096];
	jstr(j, "path", path, sizeof path);
	jstr(j, "written", written, sizeof written);
	char conv[16];
	jget(j, "converged", conv, sizeof conv);
	printf("result: %s (written %s)\n", path, written[0] ? written : "?");
	printf("fit: %s, rms %.3f px, %.0f samples, %.0f points\n", !strcmp(conv, "true") ? "converged" : "NOT converged",
	       jnum(j, "rms_px"), jnum(j, "samples"), jnum(j, "points"));
	jget(j, "camera", cam, sizeof cam);
	printf("camera: fu %.2f fv %.2f u0 %.2f v0 %.2f skew %.5f k1 %.5f k2 %.5f p1 %.6f p2 %.6f\n", jnum(cam, "fu"),
	       jnum(cam, "fv"), jnum(cam, "u0"), jnum(cam, "v0"), jnum(cam, "skew"), jnum(cam, "k1"), jnum(cam, "k2"),
	       jnum(cam, "p1"), jnum(cam, "p2"));
	jget(j, "camera_in_base", cib, sizeof cib);
	print_vec("camera in base: t (mm) ", cib, "t");
	print_vec("camera in base: zyx (deg) ", cib, "zyx_deg");
	jget(j, "laser_in_hand", las, sizeof las);
	print_vec("laser in hand: a (mm) ", las, "a");
	jget(j, "working_planes", planes, sizeof planes);
	printf("working planes: %s\n", planes);
}

static void print_ok(const char *cmd, const char *j)
{
	char buf[1200];
	if (!strcmp(cmd, "status")) {
		print_status(j);
	} else if (!strcmp(cmd, "calibrate")) {
		jstr(j, "result", buf, sizeof buf);
		printf("calibration started; the result will be %s ('lasercalctl status' for progress)\n", buf);
	} else if (!strcmp(cmd, "abort")) {
		char outcome[32];
		jstr(j, "outcome", outcome, sizeof outcome);
		jstr(j, "dataset", buf, sizeof buf);
		printf("run %s; %.0f samples, dataset kept in %s\n", outcome, jnum(j, "samples"), buf[0] ? buf : "(none)");
	} else if (!strcmp(cmd, "continue")) {
		printf("continuing with the working plane in pose %.0f\n", jnum(j, "plane") + 1);
	} else if (!strcmp(cmd, "result")) {
		print_result(j);
	} else if (!strcmp(cmd, "verify")) {
		print_verify("verify: ", j);
	} else {
		printf("%s\n", j);
	}
}

/* --raw: a debugging aid; also how the tests send malformed input. */
static int raw_mode(int fd, double timeout_s)
{
	char buf[4096];
	ssize_t n;
	while ((n = read(0, buf, sizeof buf)) > 0)
		if (send_all(fd, buf, (size_t)n) < 0)
			break;
	shutdown(fd, SHUT_WR);
	double end = now_s() + timeout_s;
	for (;;) {
		double left = end - now_s();
		struct pollfd p = { .fd = fd, .events = POLLIN };
		if (left <= 0 || poll(&p, 1, (int)(left * 1000) + 1) <= 0)
			return EXIT_UNREACHABLE;
		n = recv(fd, buf, sizeof buf, 0);
		if (n == 0)
			return EXIT_OK;
		if (n < 0)
			return errno == EINTR ? 0 : EXIT_UNREACHABLE;
		fwrite(buf, 1, (size_t)n, stdout);
		fflush(stdout);
	}
}

int main(int argc, char **argv)
{
	static const struct option longopts[] = {
		{ "socket", required_argument, NULL, 's' },
		{ "json", no_argument, NULL, 'j' },
		{ "timeout", required_argument, NULL, 't' },
		{ "raw", no_argument, NULL, 'r' },
		{ "help", no_argument, NULL, 'h' },
		{ NULL, 0, NULL, 0 },
	};
	const char *sock = LC_SERVICE_SOCKET_DEFAULT;
	int json = 0, raw = 0, c;
	double timeout_s = -1;
	while ((c = getopt_long(argc, argv, "s:jt:rh", longopts, NULL)) != -1) {
		switch (c) {
		case 's': sock = optarg; break;
		case 'j': json = 1; break;
		case 'r': raw = 1; break;
		case 't': {
			char *end;
			timeout_s = strtod(optarg, &end);
			if (*end || !(timeout_s > 0)) {
				fprintf(stderr, "lasercalctl: --timeout '%s': want seconds > 0\n", optarg);
				return EXIT_USAGE;
			}
			break;
		}
		case 'h': fputs(usage, stdout); return EXIT_OK;
		default: fputs(usage, stderr); return EXIT_USAGE;
		}
	}
	static const char *const commands[] = { "status", "calibrate", "abort", "continue", "verify", "result", NULL };
	const char *cmd = NULL;
	if (raw) {
		if (optind != argc) {
			fputs(usage, stderr);
			return EXIT_USAGE;
		}
	} else {
		if (optind + 1 != argc) {
			fputs(usage, stderr);
			return EXIT_USAGE;
		}
		for (int i = 0; commands[i]; i++)
			if (!strcmp(argv[optind], commands[i]))
				cmd = commands[i];
		if (!cmd) {
			fprintf(stderr, "lasercalctl: unknown command '%s'\n%s", argv[optind], usage);
			return EXIT_USAGE;
		}
	}
	/* abort is answered once the run has stopped: the robot may be mid-move. */
	if (timeout_s < 0)
		timeout_s = cmd && !strcmp(cmd, "abort") ? 120 : cmd && !strcmp(cmd, "verify") ? 900 : 10;
	char why_down[1200];
	int fd = connect_to(sock, why_down, sizeof why_down);
	if (fd < 0) {
		if (json)
			json_error(why_down);
		return EXIT_UNREACHABLE;
	}
	if (raw) {
		int rc = raw_mode(fd, timeout_s);
		close(fd);
		return rc;
	}
	char line[64];
	snprintf(line, sizeof line, "%s\n", cmd);
	static char reply[1 << 16];
	/* A failed send is read on: a service that turned the connection away
	 * has said why before it closed. */
	int sent = send_all(fd, line, strlen(line));
	int got = read_line(fd, reply, sizeof reply, sent < 0 ? 1 : timeout_s);
	close(fd);
	if (got < 0) {
		if (got == -1 && sent == 0)
			snprintf(why_down, sizeof why_down, "%s: no reply from the service at %s within %g s", cmd, sock,
				 timeout_s);
		else
			snprintf(why_down, sizeof why_down,
				 "%s: the service at %s closed the connection without a reply", cmd, sock);
		fprintf(stderr, "lasercalctl: %s\n", why_down);
		if (json)
			json_error(why_down);
		return EXIT_UNREACHABLE;
	}
	/* Refusals of the connection, not of the command: it never ran. */
	if (!strcmp(reply, "ER too many clients") || !strncmp(reply, "ER closed:", 10) ||
	    !strncmp(reply, "ER idle timeout", 15)) {
		snprintf(why_down, sizeof why_down, "%s: the service at %s turned the connection away: %.200s", cmd,
			 sock, reply + 3);
		fprintf(stderr, "lasercalctl: %s\n", why_down);
		if (json)
			json_error(why_down);
		return EXIT_UNREACHABLE;
	}
	if (!strncmp(reply, "OK ", 3)) {
		if (json)
			printf("%s\n", reply + 3);
		else
			print_ok(cmd, reply + 3);
		/* a verify that flagged drift answers OK, but the check failed */
		char outcome[16];
		jstr(reply + 3, "outcome", outcome, sizeof outcome);
		return !strcmp(cmd, "verify") && strcmp(outcome, "pass") ? EXIT_CMD : EXIT_OK;
	}
	const char *why = !strncmp(reply, "ER ", 3) ? reply + 3 : reply;
	if (json)
		json_error(why);
	fprintf(stderr, "lasercalctl: %s: %s\n", cmd, why);
	return EXIT_CMD;
}
