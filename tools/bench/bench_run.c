/* Run-loop benchmark: the daemon's own overhead per pose (everything except
 * motion and exposure/rendering) and the peak memory of whole simulated runs
 * at 1280x1024, 60 and 210 poses (frames go to disk, so the peak should not
 * grow with the number of poses), and the running estimate's solves against
 * the time the run waited for them: all of it with instant moves, next to
 * nothing once the sim robot takes a move's time at 100 mm/s (the 60 poses
 * again with motion_time). Each run is a child process so that its peak RSS
 * is its own. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "lasercal/config.h"
#include "lasercal/log.h"
#include "lasercal/memory.h"
#include "lasercal/run.h"

/* The paper-real cell (Table I shaped, 1280x1024, strong distortion); the
 * nominal values are the truth rounded, the envelope generous. */
static const char config_fmt[] =
	"lasercal_config: 1\n"
	"cell:\n"
	"  camera: {image_size: [1280, 1024], fu: 1280, fv: 1280, u0: 548, v0: 470,\n"
	"           zyx_deg: [152.7, -21.4, -152.9], t: [842, 137, -9]}\n"
	"  laser_in_hand: {a: [-3.4, 13.9, 41.8]}\n"
	"  working_planes: [{a: [-0.6, -3.8, -182.4]}, {a: [10.5, -45.1, -232.0]}, {a: [46.8, 31.6, -325.0]}]\n"
	"  plane_change: stations\n"
	"camera: {driver: sim, options: {cell: paper-real, exposure: 180, stripe_sigma: 2.0, noise: 1.5, seed: 1}}\n"
	"robot: {driver: sim, options: {hand_noise_mm: 0.02, hand_noise_deg: 0.005, motion_time: %s}}\n"
	"plan: {groups: %d, directions: 3, steps: 3, step_mm: auto, speed_mm_s: 100, laser_off_frame: false}\n"
	"safety: {box: {min: [-3000, -3000, -3000], max: [3000, 3000, 3000]},\n"
	"         reach: {centre: [0, 0, 0], radius_mm: 5000}, max_speed_mm_s: 250}\n"
	"output: {dataset_dir: %s/ds, result: %s/result.yaml}\n";

/* VmHWM of this process, kB (0 when /proc is not there). */
static long peak_rss_kb(void)
{
	FILE *f = fopen("/proc/self/status", "r");
	char line[256];
	long kb = 0;
	if (!f)
		return 0;
	while (fgets(line, sizeof line, f))
		if (sscanf(line, "VmHWM: %ld", &kb) == 1)
			break;
	fclose(f);
	return kb;
}

/* The run's hook once recording has ended, before the solve. */
static void on_recorded(void *ctx, const lc_run_outcome *out)
{
	(void)out;
	*(long *)ctx = peak_rss_kb();
}

struct sample {
	int rc;
	size_t poses, recorded;
	double total, capture, motion, solve, report, rms, estimate, waited;
	long maxrss_kb, recording_kb;
};

static void child(int groups, int motion_time, const char *dir, int fd)
{
	lc_memory_policy(); /* as lasercald's main does */
	char text[4096];
	snprintf(text, sizeof text, config_fmt, motion_time ? "true" : "false", groups, dir, dir);
	lc_config cfg;
	lc_diag diag = { "" };
	struct sample s = { 0 };
	s.rc = lc_config_load_buffer("bench_run.yaml", text, strlen(text), &cfg, &diag);
	if (s.rc == 0) {
		lc_run_outcome *out = calloc(1, sizeof *out);
		lc_run_options opt;
		lc_run_options_default(&opt);
		lc_run_hooks hooks = { .ctx = &s.recording_kb, .recorded = on_recorded };
		s.rc = lc_run_calibration(&cfg, &opt, &hooks, out, &diag);
		s.poses = out->poses_planned;
		s.recorded = out->poses_recorded;
		s.total = out->seconds;
		s.capture = out->capture_s;
		s.motion = out->motion_s;
		s.solve = out->solve_s;
		s.report = out->report_s;
		s.rms = out->sol.rms_px;
		s.estimate = out->estimate_s;
		s.waited = out->estimate_wait_s;
		free(out);
		lc_config_free(&cfg);
	}
	if (s.rc != 0)
		fprintf(stderr, "bench_run: %s\n", diag.msg);
	struct rusage ru;
	getrusage(RUSAGE_SELF, &ru);
	s.maxrss_kb = ru.ru_maxrss;
	if (write(fd, &s, sizeof s) != (ssize_t)sizeof s)
		_exit(1);
	_exit(0);
}

int main(void)
{
	lc_log_level = LC_LOG_WARN;
	char tmpl[] = "/tmp/lasercal-bench-run-XXXXXX";
	const char *root = mkdtemp(tmpl);
	if (!root) {
		perror("mkdtemp");
		return 1;
	}
	printf("bench_run: simulated paper-real cell, 1280x1024 8-bit frames, rendered by the sim camera\n");
	printf("%6s %6s %8s %9s %8s %8s %9s %8s %14s %13s %10s %10s %8s\n", "poses", "moves", "total s",
	       "capture s", "motion s", "solve s", "report s", "rms px", "overhead/pose", "RSS rec. MB", "peak MB",
	       "estimate s", "waited s");
	const int groups[] = { 2, 7, 2 }, timed[] = { 0, 0, 1 };
	for (size_t i = 0; i < sizeof groups / sizeof groups[0]; i++) {
		char dir[512];
		snprintf(dir, sizeof dir, "%s/run%zu", root, i);
		if (mkdir(dir, 0755) != 0) { /* the result's directory must exist before anything moves */
			perror(dir);
			return 1;
		}
		int fds[2];
		if (pipe(fds) < 0)
			return 1;
		fflush(stdout);
		pid_t pid = fork();
		if (pid == 0) {
			close(fds[0]);
			child(groups[i], timed[i], dir, fds[1]);
		}
		close(fds[1]);
		struct sample s = { .rc = -1 };
		ssize_t got = read(fds[0], &s, sizeof s);
		close(fds[0]);
		waitpid(pid, NULL, 0);
		if (got != (ssize_t)sizeof s) {
			printf("run with %d groups failed\n", groups[i]);
			continue;
		}
		double overhead = (s.total - s.capture - s.motion - s.solve - s.report) / (s.poses ? s.poses : 1);
		printf("%6zu %6s %8.2f %9.2f %8.2f %8.2f %9.2f %8.4f %11.2f ms %13.1f %10.1f %10.2f %8.2f%s\n", s.poses,
		       timed[i] ? "timed" : "instant", s.total, s.capture, s.motion, s.solve, s.report, s.rms,
		       1e3 * overhead, s.recording_kb / 1024.0, s.maxrss_kb / 1024.0, s.estimate, s.waited,
		       s.rc ? "  (run failed)" : "");
		char cmd[600];
		snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
		if (system(cmd) != 0)
			fprintf(stderr, "bench_run: could not remove %s\n", dir);
	}
	printf("overhead/pose = (total - capture - motion - solve - report) / poses: detection, frame and dataset\n"
	       "writes (fsync), bookkeeping. 'RSS rec.' = peak resident memory when recording ended (frames go to\n"
	       "disk, so it should not grow with the poses); 'peak' includes the solve of all points. 'estimate' =\n"
	       "the running estimate's solves, in a thread while the arm moves; 'waited' = how long the run waited\n"
	       "for them (timed moves: the sim robot takes each move's time at the plan's speed).\n");
	rmdir(root);
	return 0;
}
