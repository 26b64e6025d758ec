/* The service's state directory: lock (flock: one instance), datasets/<UTC
 * time>/ (every run's dataset), results/<UTC time>.yaml (+ report files),
 * results/current.yaml (a symlink to the latest converged result) and
 * current.yaml.prev (the one before), results/<stem>.dataset (a symlink to
 * the dataset a result was solved from). */
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <string.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include "lasercal/fs.h"
#include "lasercal/infile.h"
#include "lasercal/log.h"
#include "lasercal/yaml_util.h"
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

/* Anyone who can write to the state directory can replace the results the
 * cell is run with: say so, with the way out. */
static void warn_if_writable_by_others(const char *dir)
{
	struct stat st;
	if (stat(dir, &st) < 0 || !(st.st_mode & (S_IWGRP | S_IWOTH)))
		return;
	LC_LOG(LC_LOG_WARN, "state directory %s is mode %04o: writable by %s, who can replace its results and "
	       "datasets; fix: chmod go-w %s (0750 is the default)", dir, (unsigned)(st.st_mode & 07777),
	       st.st_mode & S_IWOTH ? "every user" : "its group", dir);
}

int svc_setup_state_dir(svc *s)
{
	snprintf(s->datasets_dir, sizeof s->datasets_dir, "%s/datasets", s->state_dir);
	snprintf(s->results_dir, sizeof s->results_dir, "%s/results", s->state_dir);
	snprintf(s->verify_dir, sizeof s->verify_dir, "%s/verify", s->state_dir);
	const char *dirs[] = { s->state_dir, s->datasets_dir, s->results_dir };
	for (int i = 0; i < 3; i++) {
		lc_diag why = { "" };
		int rc = lc_mkdir_p(dirs[i], 0750, &why);
		if (rc < 0) {
			LC_LOG(LC_LOG_ERR, "state directory %s: %s", dirs[i], why.msg);
			return rc;
		}
		warn_if_writable_by_others(dirs[i]);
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
		lc_diag bad = { "" };
		if (svc_check_result_file(s->last_result, &bad) < 0) {
			LC_LOG(LC_LOG_WARN, "%s: %s; no current result", link, bad.msg);
			s->last_result[0] = 0;
		}
	}
	return 0;
}

int svc_check_result_file(const char *path, lc_diag *diag)
{
	int fd;
	size_t size;
	int rc = lc_infile_open(path, lc_yaml_limits_result.what, lc_yaml_limits_result.max_bytes, &fd, &size, diag);
	if (rc == 0)
		close(fd);
	return rc;
}

/* results/NAME -> TARGET, replaced atomically. */
static int replace_link(svc *s, const char *name, const char *target)
{
	char link[1100], tmp[1100];
	snprintf(link, sizeof link, "%s/%s", s->results_dir, name);
	snprintf(tmp, sizeof tmp, "%s/.%s.tmp", s->results_dir, name);
	unlink(tmp);
	if (symlink(target, tmp) < 0 || rename(tmp, link) < 0) {
		LC_LOG(LC_LOG_ERR, "%s: cannot point it to %s: %s", link, target, strerror(errno));
		unlink(tmp);
		return -1;
	}
	return 0;
}

/* results/current.yaml -> <name>.yaml, and current.yaml.prev -> the one it
 * replaces (kept, with its dataset, by the retention policy). */
void svc_set_current(svc *s, const char *result)
{
	const char *base = strrchr(result, '/');
	base = base ? base + 1 : result;
	char link[1100], old[512];
	snprintf(link, sizeof link, "%s/current.yaml", s->results_dir);
	ssize_t n = readlink(link, old, sizeof old - 1);
	if (n > 0) {
		old[n] = 0;
		if (strcmp(old, base))
			replace_link(s, "current.yaml.prev", old);
	}
	replace_link(s, "current.yaml", base);
	snprintf(s->last_result, sizeof s->last_result, "%s", result);
}

/* results/<stem>.dataset -> ../datasets/<name>: which run a result came from. */
void svc_link_dataset(svc *s, const char *result, const char *dataset_dir)
{
	const char *base = strrchr(result, '/'), *ds = strrchr(dataset_dir, '/');
	base = base ? base + 1 : result;
	ds = ds ? ds + 1 : dataset_dir;
	size_t stem = strlen(base) > 5 && !strcmp(base + strlen(base) - 5, ".yaml") ? strlen(base) - 5 : strlen(base);
	char name[600], target[600];
	snprintf(name, sizeof name, "%.*s.dataset", (int)stem, base);
	snprintf(target, sizeof target, "../datasets/%s", ds);
	replace_link(s, name, target);
}
