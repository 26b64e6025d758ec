/* The run manifest and the checks of lasercald --calibrate --resume. */
#include "lasercal/resume.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "lasercal/dataset.h"
#include "lasercal/fs.h"
#include "lasercal/yaml_util.h"

static uint64_t fnv(uint64_t h, const void *p, size_t n)
{
	const unsigned char *b = p;
	for (size_t i = 0; i < n; i++) {
		h ^= b[i];
		h *= 0x100000001b3ULL;
	}
	return h;
}

uint64_t lc_plan_fingerprint(const lc_plan *plan)
{
	uint64_t h = 0xcbf29ce484222325ULL;
	uint64_t n = plan->n;
	h = fnv(h, &n, sizeof n);
	h = fnv(h, &plan->speed_mm_s, sizeof plan->speed_mm_s);
	for (size_t i = 0; i < plan->n; i++) {
		const lc_sample *p = &plan->poses[i];
		int idx[4] = { p->plane, p->group, p->direction, p->step };
		h = fnv(h, idx, sizeof idx);
		h = fnv(h, p->hand.R, sizeof p->hand.R);
		h = fnv(h, p->hand.t, sizeof p->hand.t);
	}
	return h;
}

int lc_run_manifest_write(const char *dir, const lc_config *cfg, const lc_plan *plan, lc_diag *diag)
{
	return lc_run_manifest_write_kind(dir, cfg, plan, LC_RUN_KIND_CALIBRATE, diag);
}

int lc_run_manifest_write_kind(const char *dir, const lc_config *cfg, const lc_plan *plan, const char *kind,
			       lc_diag *diag)
{
	char *path = lc_path_join(dir, LC_RUN_MANIFEST), *tmp = lc_path_join(dir, LC_RUN_MANIFEST ".tmp");
	int rc = 0;
	if (!path || !tmp) {
		rc = lc_fail(diag, LC_ENOMEM, "out of memory");
		goto out;
	}
	FILE *f = fopen(tmp, "we");
	if (!f) {
		rc = lc_fail(diag, LC_EIO, "%s: cannot create: %s", tmp, strerror(errno));
		goto out;
	}
	fputs("lasercal_run: 1\nconfig: ", f);
	lc_yaml_put_string(f, cfg->path);
	fprintf(f, "\nkind: %s\nplan_poses: %zu\nplan_fingerprint: \"%016" PRIx64 "\"\n", kind, plan->n,
		lc_plan_fingerprint(plan));
	int bad = ferror(f) || fflush(f) != 0 || fsync(fileno(f)) != 0;
	int e = errno;
	if (fclose(f) != 0 && !bad) {
		bad = 1;
		e = errno;
	}
	if (bad || rename(tmp, path) != 0) {
		rc = lc_fail(diag, LC_EIO, "%s: cannot write: %s", path, strerror(bad ? (e ? e : EIO) : errno));
		unlink(tmp);
	}
out:
	free(path);
	free(tmp);
	return rc;
}

int lc_resume_check(const char *dir, const lc_plan *plan, const lc_dataset *ds, unsigned char *done,
		    size_t *n_done, lc_diag *diag)
{
	*n_done = 0;
	memset(done, 0, plan->n);
	char *path = lc_path_join(dir, LC_RUN_MANIFEST);
	if (!path)
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	lc_yaml_doc d = { 0 };
	lc_diag why = { "" };
	int rc = lc_yaml_load_file_limited(&d, path, &lc_yaml_limits_manifest, &why);
	if (rc < 0) {
		rc = lc_fail(diag, LC_EINVAL, "%s: cannot resume: no readable run manifest (%s)", dir, why.msg);
		goto out;
	}
	yaml_node_t *root = lc_yaml_root(&d), *n;
	const char *fp = NULL, *cfg_path = "?";
	int version = 0, poses = -1;
	if (!root || root->type != YAML_MAPPING_NODE || !(n = lc_yaml_map_get(&d, root, "lasercal_run")) ||
	    lc_yaml_get_int(&d, n, "key 'lasercal_run'", &version, &why) < 0 || version != 1 ||
	    !(n = lc_yaml_map_get(&d, root, "plan_poses")) ||
	    lc_yaml_get_int(&d, n, "key 'plan_poses'", &poses, &why) < 0 ||
	    !(n = lc_yaml_map_get(&d, root, "plan_fingerprint")) ||
	    lc_yaml_get_string(&d, n, "key 'plan_fingerprint'", &fp, &why) < 0) {
		rc = lc_fail(diag, LC_EINVAL, "%s: not a lasercal run manifest (version 1)%s%s", path,
			     why.msg[0] ? ": " : "", why.msg);
		goto out;
	}
	if ((n = lc_yaml_map_get(&d, root, "config")))
		lc_yaml_get_string(&d, n, "key 'config'", &cfg_path, &why);
	if ((rc = lc_resume_kind_check(dir, diag)) < 0)
		goto out;
	char mine[24];
	snprintf(mine, sizeof mine, "%016" PRIx64, lc_plan_fingerprint(plan));
	if ((size_t)poses != plan->n || strcmp(fp, mine) != 0) {
		rc = lc_fail(diag, LC_EINVAL,
			     "%s: cannot resume: the dataset was recorded for another plan (%d poses, fingerprint %s, "
			     "config %s); this configuration plans %zu poses, fingerprint %s. Resume with the "
			     "configuration of the interrupted run, or start a new run",
			     dir, poses, fp, cfg_path, plan->n, mine);
		goto out;
	}
	for (size_t s = 0; s < ds->n_samples; s++) {
		const lc_sample *x = &ds->samples[s];
		size_t i;
		for (i = 0; i < plan->n; i++) {
			const lc_sample *p = &plan->poses[i];
			if (p->plane == x->plane && p->group == x->group && p->direction == x->direction &&
			    p->step == x->step)
				break;
		}
		if (i == plan->n) {
			rc = lc_fail(diag, LC_EDATA,
				     "%s: sample %zu (plane %d, group %d, direction %d, step %d) is no pose of the plan",
				     dir, s, x->plane, x->group, x->direction, x->step);
			goto out;
		}
		if (done[i]) {
			rc = lc_fail(diag, LC_EDATA, "%s: sample %zu: pose %zu of the plan is recorded twice", dir, s, i);
			goto out;
		}
		done[i] = 1;
		++*n_done;
	}
out:
	lc_yaml_doc_free(&d);
	free(path);
	return rc;
}

/* The manifest's kind; a manifest without the key (older) is a calibration's.
 * 0 when unreadable (lc_resume_check says why). */
static int manifest_kind(const char *path, char *kind, size_t len)
{
	lc_yaml_doc d = { 0 };
	lc_diag why = { "" };
	snprintf(kind, len, "%s", LC_RUN_KIND_CALIBRATE);
	if (lc_yaml_load_file_limited(&d, path, &lc_yaml_limits_manifest, &why) < 0)
		return 0;
	yaml_node_t *root = lc_yaml_root(&d), *n;
	const char *k = NULL;
	if (root && root->type == YAML_MAPPING_NODE && (n = lc_yaml_map_get(&d, root, "kind")) &&
	    lc_yaml_get_string(&d, n, "key 'kind'", &k, &why) == 0 && k)
		snprintf(kind, len, "%s", k);
	lc_yaml_doc_free(&d);
	return 1;
}

int lc_resume_kind_check(const char *dir, lc_diag *diag)
{
	char *path = lc_path_join(dir, LC_RUN_MANIFEST), kind[64];
	if (!path)
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	manifest_kind(path, kind, sizeof kind);
	free(path);
	if (strcmp(kind, LC_RUN_KIND_CALIBRATE) != 0)
		return lc_fail(diag, LC_EINVAL,
			       "%s: cannot resume: this is the dataset of a %s run (kind: %s in %s), not of a "
			       "calibration; give the directory of the interrupted calibration run "
			       "(lasercald --calibrate --resume DIR)",
			       dir, !strcmp(kind, LC_RUN_KIND_VERIFY) ? "--verify" : "non-calibration", kind,
			       LC_RUN_MANIFEST);
	return 0;
}

int lc_resume_latest(const char *root, char *dir, size_t len, lc_diag *diag)
{
	DIR *d = opendir(root);
	if (!d)
		return lc_fail(diag, LC_EINVAL, "%s: no dataset directory to resume: %s", root, strerror(errno));
	char best[256] = "";
	struct dirent *e;
	while ((e = readdir(d))) {
		if (e->d_name[0] == '.' || strlen(e->d_name) >= sizeof best || strcmp(e->d_name, best) <= 0)
			continue;
		char *m = lc_path_join(root, e->d_name), *mf = m ? lc_path_join(m, LC_RUN_MANIFEST) : NULL;
		struct stat st;
		if (mf && stat(mf, &st) == 0 && S_ISREG(st.st_mode) && lc_resume_kind_check(m, NULL) == 0)
			snprintf(best, sizeof best, "%s", e->d_name);
		free(mf);
		free(m);
	}
	closedir(d);
	if (!best[0])
		return lc_fail(diag, LC_EINVAL, "%s: no calibration run to resume (no DIR/%s of a calibration under it; "
			       "--verify runs are not resumed)", root, LC_RUN_MANIFEST);
	if ((size_t)snprintf(dir, len, "%s/%s", root, best) >= len)
		return lc_fail(diag, LC_EINVAL, "%s/%s: path too long", root, best);
	return 0;
}
