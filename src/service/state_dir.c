/* The service's state directory: lock (flock: one instance), datasets/<UTC
 * time>/ (every run's dataset), results/<UTC time>.yaml (+ report files),
 * results/current.yaml (a symlink to the latest converged result). */
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <string.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include "lasercal/fs.h"
#include "lasercal/log.h"
#include "service/service_internal.h"

/* results/<UTC time>.yaml, unused so far (several runs in one second). */
int svc_pick_result_path(svc *s)
{
	char stamp[32];
	lc_utc_stamp(stamp, sizeof stamp);
	for (int k = 0; k < 100; k++) {
		if (k == 0)
			snprintf(s->run_result, sizeof s->run_result, "%s/%s.yaml", s->results_dir, stamp);
		else
			snprintf(s->run_result, sizeof s->run_result, "%s/%s-%d.yaml", s->results_dir, stamp, k);
		if (access(s->run_result, F_OK) < 0 && errno == ENOENT)
			return 0;
	}
	return -1;
}

/* One instance per state dir: flock, released by the kernel when we die. */
int svc_take_lock(svc *s)
{
	char path[1024];
	snprintf(path, sizeof path, "%s/lock", s->state_dir);
	s->lock_fd = open(path, O_RDWR | O_CREAT | O_CLOEXEC, 0644);
	if (s->lock_fd < 0) {
		LC_LOG(LC_LOG_ERR, "%s: %s", path, strerror(errno));
		return LC_EIO;
	}
	if (flock(s->lock_fd, LOCK_EX | LOCK_NB) < 0) {
		char pid[32] = "";
		ssize_t n = pread(s->lock_fd, pid, sizeof pid - 1, 0);
		pid[n > 0 ? n : 0] = 0;
		pid[strcspn(pid, "\n")] = 0;
		LC_LOG(LC_LOG_ERR, "another lasercald%s%s%s is already running on %s (lock %s held); refusing to start",
		       pid[0] ? " (pid " : "", pid, pid[0] ? ")" : "", s->state_dir, path);
		return LC_EINVAL;
	}
	char pid[32];
	int n = snprintf(pid, sizeof pid, "%ld\n", (long)getpid());
	if (ftruncate(s->lock_fd, 0) < 0 || pwrite(s->lock_fd, pid, (size_t)n, 0) != n)
		LC_LOG(LC_LOG_WARN, "%s: cannot write the pid: %s", path, strerror(errno));
	return 0;
}

int svc_setup_state_dir(svc *s)
{
	snprintf(s->datasets_dir, sizeof s->datasets_dir, "%s/datasets", s->state_dir);
	snprintf(s->results_dir, sizeof s->results_dir, "%s/results", s->state_dir);
	const char *dirs[] = { s->state_dir, s->datasets_dir, s->results_dir };
	for (int i = 0; i < 3; i++) {
		lc_diag why = { "" };
		int rc = lc_mkdir_p(dirs[i], 0750, &why);
		if (rc < 0) {
			LC_LOG(LC_LOG_ERR, "state directory %s: %s", dirs[i], why.msg);
			return rc;
		}
	}
	/* The current result survives restarts through the symlink. */
	char link[1100], target[512];
	snprintf(link, sizeof link, "%s/current.yaml", s->results_dir);
	ssize_t n = readlink(link, target, sizeof target - 1);
	if (n > 0) {
		target[n] = 0;
		if (target[0] == '/')
			snprintf(s->last_result, sizeof s->last_result, "%s", target);
		else
			snprintf(s->last_result, sizeof s->last_result, "%.580s/%.500s", s->results_dir, target);
		if (access(s->last_result, R_OK) < 0) {
			LC_LOG(LC_LOG_WARN, "%s points to %s, which cannot be read", link, s->last_result);
			s->last_result[0] = 0;
		}
	}
	return 0;
}

/* results/current.yaml -> <name>.yaml, replaced atomically. */
void svc_set_current(svc *s, const char *result)
{
	const char *base = strrchr(result, '/');
	base = base ? base + 1 : result;
	char link[1100], tmp[1100];
	snprintf(link, sizeof link, "%s/current.yaml", s->results_dir);
	snprintf(tmp, sizeof tmp, "%s/.current.yaml.tmp", s->results_dir);
	unlink(tmp);
	if (symlink(base, tmp) < 0 || rename(tmp, link) < 0) {
		LC_LOG(LC_LOG_ERR, "%s: cannot point it to %s: %s", link, base, strerror(errno));
		unlink(tmp);
	}
	snprintf(s->last_result, sizeof s->last_result, "%s", result);
}
