/* Checks before the robot's first move (include/lasercal/preflight.h). */
#include "lasercal/preflight.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include "lasercal/fs.h"
#include "lasercal/infile.h"
#include "lasercal/resume.h"

/* dir is a directory this process can create a file in: a probe file is
 * created and removed (access(2) says yes to root on a read-only mount). */
static int probe_dir(const char *dir, const char *what, lc_diag *diag)
{
	struct stat st;
	if (stat(dir, &st) != 0)
		return lc_fail(diag, LC_EINVAL, "%s %s: %s", what, dir, strerror(errno));
	if (!S_ISDIR(st.st_mode))
		return lc_fail(diag, LC_EINVAL, "%s %s: not a directory", what, dir);
	char *probe = lc_path_join(dir, ".lasercal-preflight-XXXXXX");
	if (!probe)
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	int fd = mkstemp(probe);
	if (fd < 0) {
		int e = errno;
		free(probe);
		return lc_fail(diag, LC_EINVAL, "%s %s: cannot create files in it: %s", what, dir, strerror(e));
	}
	close(fd);
	unlink(probe);
	free(probe);
	return 0;
}

int lc_preflight_paths(const char *result_path, const char *result_what, const char *dataset_root,
		       const char *resume_dir, lc_diag *diag)
{
	lc_diag why = { "" };
	if (result_path && lc_outfile_check(result_path, result_what, &why) < 0)
		return lc_fail(diag, LC_EINVAL, "%s (checked before the robot moves; nothing has moved)", why.msg);
	if (resume_dir) {
		struct stat st;
		if (stat(resume_dir, &st) != 0 || !S_ISDIR(st.st_mode))
			return lc_fail(diag, LC_EINVAL, "--resume %s: %s; give the directory of the interrupted run "
				       "(lasercald --calibrate --resume DIR), or --resume alone for the newest one",
				       resume_dir, stat(resume_dir, &st) != 0 ? strerror(errno) : "not a directory");
		char *m = lc_path_join(resume_dir, LC_RUN_MANIFEST);
		if (!m)
			return lc_fail(diag, LC_ENOMEM, "out of memory");
		int have = stat(m, &st) == 0 && S_ISREG(st.st_mode);
		free(m);
		if (!have)
			return lc_fail(diag, LC_EINVAL, "--resume %s: no %s in it: not a run recorded by lasercald "
				       "--calibrate", resume_dir, LC_RUN_MANIFEST);
		int rc = lc_resume_kind_check(resume_dir, diag);
		return rc < 0 ? rc : probe_dir(resume_dir, "--resume", diag);
	}
	if (lc_mkdir_p(dataset_root, 0755, &why) < 0)
		return lc_fail(diag, LC_EINVAL, "dataset root %s: %s (set dataset_dir in the configuration or "
			       "--dataset ROOT)", dataset_root, why.msg);
	int rc = probe_dir(dataset_root, "dataset root", &why);
	if (rc < 0)
		return lc_fail(diag, rc, "%s (set dataset_dir in the configuration or --dataset ROOT)", why.msg);
	return 0;
}

uint64_t lc_preflight_run_bytes(size_t poses, int width, int height, int bits, int laser_off_frame)
{
	uint64_t px = (uint64_t)(width > 0 ? width : 0) * (uint64_t)(height > 0 ? height : 0);
	uint64_t frame = px * (bits > 8 ? 2 : 1) + 64;   /* + the PGM header */
	uint64_t points = (uint64_t)(width > height ? width : height);
	uint64_t sample = points * 2 * 14 + 512;         /* "- [u, v]" at %.6g, and the pose */
	return (uint64_t)poses * (frame * (laser_off_frame ? 2 : 1) + sample) + (1u << 20);
}

int lc_preflight_space(const char *dir, uint64_t need, size_t poses, lc_diag *diag)
{
	struct statvfs vfs;
	if (statvfs(dir, &vfs) != 0)
		return lc_fail(diag, LC_EIO, "%s: cannot tell the free space: %s", dir, strerror(errno));
	uint64_t avail = (uint64_t)vfs.f_bavail * (uint64_t)vfs.f_frsize;
	if (avail < need)
		return lc_fail(diag, LC_EIO, "%s: %.1f MiB free, but the run's %zu poses need about %.1f MiB for "
			       "their frames and samples (checked before the robot moves; nothing has moved): "
			       "free space there, or record elsewhere (dataset_dir in the configuration, "
			       "--dataset ROOT)", dir, avail / 1048576.0, poses, need / 1048576.0);
	return 0;
}
