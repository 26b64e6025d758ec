/* Robot-time benchmark (issue 21): the built-in cell (config/sim.yaml, 90
 * poses, 100 mm/s) calibrated by lasercald with the arm behind staubli-emu in
 * real time (a TX60-like 0.3 s settle). Runs: the poses in the design
 * order judged at each pose (the baseline, as before issue 21), in the order
 * of least travel judged at each pose, and in that order pipelined
 * (plan.pipeline: the next move starts once a pose's frames are taken). Per
 * run: the robot's time (moving and settling), the capture time, and the
 * time the arm waited for lasercald per pose (its critical path), from the
 * "robot:" line lasercald prints. Environment: BUILD (default build),
 * LC_BENCH_TIME_SCALE (the emulator's clock, default 1 = real time; CI-sized
 * runs use e.g. 20). A fourth run: the shortest optimised plan predicting the
 * default's positioning error (plan.optimise, plan.target_mm), pipelined.
 * Takes ~4.5 min in real time. */
#include <errno.h>
#include <signal.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

extern char **environ;

struct outcome {
	int ok;
	size_t poses;
	double run_s, motion_s, capture_s, idle_ms, idle_max_ms;
};

static char *read_file(const char *path)
{
	FILE *f = fopen(path, "r");
	if (!f)
		return NULL;
	static char buf[1 << 17];
	size_t n = fread(buf, 1, sizeof buf - 1, f);
	fclose(f);
	buf[n] = 0;
	return buf;
}

/* config/sim.yaml with its robot: section behind the emulator at port, and
 * the plan's order and pipeline set. */
static int write_config(const char *path, const char *sim, int port, const char *order, int pipeline,
			const char *extra)
{
	const char *robot = strstr(sim, "\nrobot:\n"), *plan = strstr(sim, "\nplan:\n");
	if (!robot || !plan || plan < robot)
		return -1;
	const char *robot_end = strstr(robot + 1, "\n\n");
	if (!robot_end || robot_end > plan)
		return -1;
	FILE *f = fopen(path, "w");
	if (!f)
		return -1;
	fprintf(f, "%.*s\nrobot:\n  driver: staubli\n  options:\n    transport: tcp\n    host: 127.0.0.1\n"
		   "    port: %d\n%.*s\nplan:\n  order: %s\n  pipeline: %s\n%s%s",
		(int)(robot - sim), sim, port, (int)(plan - robot_end), robot_end, order, pipeline ? "true" : "false",
		extra, plan + strlen("\nplan:\n"));
	return fclose(f);
}

/* The emulator in real time (scaled); its first line names the port. */
static pid_t start_emu(const char *build, const char *scale, const char *log, int *port)
{
	char emu[1100];
	snprintf(emu, sizeof emu, "%s/staubli-emu", build);
	int p[2];
	if (pipe(p) < 0)
		return -1;
	posix_spawn_file_actions_t fa;
	posix_spawn_file_actions_init(&fa);
	posix_spawn_file_actions_adddup2(&fa, p[1], 1);
	posix_spawn_file_actions_addclose(&fa, p[0]);
	char *argv[] = { emu, "--tcp", "127.0.0.1:0", "--settle", "0.3", "--time-scale", (char *)scale, "--log",
			 (char *)log, NULL };
	pid_t pid;
	int rc = posix_spawn(&pid, emu, &fa, NULL, argv, environ);
	posix_spawn_file_actions_destroy(&fa);
	close(p[1]);
	if (rc) {
		fprintf(stderr, "bench_pipeline: cannot start %s: %s\n", emu, strerror(rc));
		close(p[0]);
		return -1;
	}
	FILE *f = fdopen(p[0], "r");
	char line[512] = "";
	*port = 0;
	if (f && fgets(line, sizeof line, f)) {
		const char *c = strrchr(line, ':');
		*port = c ? atoi(c + 1) : 0;
	}
	if (f)
		fclose(f);
	if (*port <= 0) {
		fprintf(stderr, "bench_pipeline: %s did not say where it listens ('%s')\n", emu, line);
		kill(pid, SIGTERM);
		waitpid(pid, NULL, 0);
		return -1;
	}
	return pid;
}

static struct outcome run(const char *build, const char *dir, const char *sim, const char *scale, const char *order,
			  int pipeline, const char *extra)
{
	struct outcome o = { 0 };
	char cfg[600], log[600], emu_log[600], cmd[4000];
	snprintf(cfg, sizeof cfg, "%s/%s-%d-%d.yaml", dir, order, pipeline, *extra != 0);
	snprintf(log, sizeof log, "%s/%s-%d-%d.log", dir, order, pipeline, *extra != 0);
	snprintf(emu_log, sizeof emu_log, "%s/%s-%d-%d.emu.log", dir, order, pipeline, *extra != 0);
	int port;
	pid_t emu = start_emu(build, scale, emu_log, &port);
	if (emu < 0)
		return o;
	if (write_config(cfg, sim, port, order, pipeline, extra) == 0) {
		snprintf(cmd, sizeof cmd, "'%s/lasercald' --calibrate -c '%s' -o '%s.result.yaml' --dataset '%s/ds' >'%s' 2>&1 </dev/null",
			 build, cfg, cfg, dir, log);
		int rc = system(cmd);
		const char *text = read_file(log);
		const char *r = text ? strstr(text, "\nrun: ") : NULL, *ro = text ? strstr(text, "\nrobot: ") : NULL;
		size_t recorded = 0;
		o.ok = rc == 0 && r && ro && sscanf(r, "\nrun: %zu of %zu poses recorded, %*u skipped, %lf s", &recorded,
						    &o.poses, &o.run_s) == 3 &&
		       sscanf(ro, "\nrobot: %lf s moving and settling, %lf s capturing; it waited for lasercald %lf ms a "
				  "pose (the longest %lf ms)", &o.motion_s, &o.capture_s, &o.idle_ms, &o.idle_max_ms) == 4;
		if (!o.ok)
			fprintf(stderr, "bench_pipeline: the run (%s order, pipeline %d) failed; its log: %s\n", order,
				pipeline, log);
	}
	kill(emu, SIGTERM);
	waitpid(emu, NULL, 0);
	return o;
}

int main(void)
{
	const char *build = getenv("BUILD") ? getenv("BUILD") : "build";
	const char *scale = getenv("LC_BENCH_TIME_SCALE") ? getenv("LC_BENCH_TIME_SCALE") : "1";
	char abs_build[1024];
	if (!realpath(build, abs_build)) {
		fprintf(stderr, "bench_pipeline: %s: %s\n", build, strerror(errno));
		return 1;
	}
	const char *sim = read_file("config/sim.yaml");
	if (!sim) {
		fprintf(stderr, "bench_pipeline: config/sim.yaml: %s (run from the source tree)\n", strerror(errno));
		return 1;
	}
	char *sim_copy = strdup(sim);
	char tmpl[] = "/tmp/lasercal-bench-pipeline-XXXXXX";
	const char *dir = mkdtemp(tmpl);
	if (!dir || !sim_copy)
		return 1;
	/* the default plan's predicted positioning error (worst plane), for the
	 * shortest optimised plan predicting as well (plan.target_mm) */
	char cmd[1400];
	snprintf(cmd, sizeof cmd, "'%s/lasercald' --plan -c config/sim.yaml 2>&1", abs_build);
	FILE *pp = popen(cmd, "r");
	double worst = 0, mm;
	char line[4096];
	while (pp && fgets(line, sizeof line, pp)) {
		const char *at = strstr(line, "positioning error (RMS over the image) ");
		if (at && sscanf(at, "positioning error (RMS over the image) %lf mm", &mm) == 1 && mm > worst)
			worst = mm;
	}
	if (pp)
		pclose(pp);
	if (!(worst > 0)) {
		fprintf(stderr, "bench_pipeline: lasercald --plan -c config/sim.yaml predicted no positioning error\n");
		return 1;
	}
	char target[200];
	snprintf(target, sizeof target, "  optimise: true\n  target_mm: %.4f\n", worst);
	printf("bench_pipeline: config/sim.yaml (90 poses, 100 mm/s) against staubli-emu, time scale %s, settle 0.3 s;\n"
	       "the default plan predicts %.4f mm (worst plane), the last row's plan (optimise, target_mm) as well\n",
	       scale, worst);
	printf("%-15s %-9s %6s %8s %10s %10s %15s %12s %11s\n", "order", "judged", "poses", "run s", "robot s",
	       "capture s", "arm waited/pose", "longest", "robot ratio");
	static const struct {
		const char *order;
		int pipeline, target;
	} runs[] = { { "design", 0, 0 }, { "travel", 0, 0 }, { "travel", 1, 0 }, { "travel", 1, 1 } };
	double base = 0;
	int failed = 0;
	for (size_t k = 0; k < sizeof runs / sizeof runs[0]; k++) {
		fflush(stdout);
		struct outcome o = run(abs_build, dir, sim_copy, scale, runs[k].order, runs[k].pipeline,
				       runs[k].target ? target : "");
		if (!o.ok) {
			failed = 1;
			continue;
		}
		/* the robot's time: moving, settling and the daemon's critical path */
		double robot = o.motion_s + o.capture_s + o.idle_ms * 1e-3 * o.poses;
		if (k == 0)
			base = robot;
		printf("%-15s %-9s %6zu %8.1f %10.1f %10.2f %12.2f ms %9.2f ms %11.3f\n",
		       runs[k].target ? "travel, target" : runs[k].order,
		       runs[k].pipeline ? "pipelined" : "at pose", o.poses, o.run_s, robot, o.capture_s, o.idle_ms,
		       o.idle_max_ms, base > 0 ? robot / base : 0);
	}
	printf("robot s = moving and settling + capturing + the time the arm waited for lasercald (its critical path:\n"
	       "from settling to the next move's command, less the capture); ratio against the design order judged at\n"
	       "each pose, measured in this run. Target (issue 21): arm waited <= 2 ms a pose pipelined.\n");
	snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
	if (system(cmd) != 0)
		fprintf(stderr, "bench_pipeline: could not remove %s\n", dir);
	free(sim_copy);
	return failed;
}
