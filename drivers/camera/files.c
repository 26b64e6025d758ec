/* Camera "files": replays recorded frames (binary PGM/PPM, PNG, 8/16-bit grey
 * or RGB; JPEG) from a directory in name order, one per capture: a camera for
 * recorded runs and for tests of everything above the camera. All frames must
 * have the size, depth and channels of the first. Options: dir (required), loop (start again after the
 * last frame; otherwise the capture after it fails). */
#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <time.h>

#include "lasercal/clock.h"
#include "lasercal/config.h"
#include "lasercal/driver.h"
#include "lasercal/fs.h"
#include "lasercal/image.h"

#define OPT_PATH "camera.options"

typedef struct files_camera {
	char *dir;
	char **names;
	size_t n, next;
	int loop;
	lc_image img;   /* the frame last delivered */
	int width, height, bits, channels;
	uint64_t frames;
} files_camera;

static const char *const files_keys[] = { "dir", "loop", NULL };

static int parse_opts(const lc_driver_env *env, const char **dir, int *loop, lc_diag *diag)
{
	lc_yaml_doc *d = env->doc;
	yaml_node_t *m = env->options;
	*dir = NULL;
	*loop = 0;
	LC_TRY(lc_config_check_keys(d, m, OPT_PATH, files_keys, diag));
	int rc = lc_config_opt_string(d, m, OPT_PATH, "dir", dir, diag);
	LC_TRY(rc);
	if (rc == 0) {
		if (m)
			return lc_fail(diag, LC_EINVAL, "%s:%d: missing key '" OPT_PATH ".dir'", d->file,
				       lc_yaml_line(m));
		return lc_fail(diag, LC_EINVAL, "%s: camera driver files needs key '" OPT_PATH ".dir'",
			       env->config_path ? env->config_path : "(config)");
	}
	LC_TRY(lc_config_opt_bool(d, m, OPT_PATH, "loop", loop, diag));
	return 0;
}

static int files_check_options(const lc_driver_env *env, lc_diag *diag)
{
	const char *dir;
	int loop;
	return parse_opts(env, &dir, &loop, diag);
}

static int has_image_suffix(const char *name)
{
	static const char *const sfx[] = { ".pgm", ".ppm", ".png", ".jpg", ".jpeg" };
	size_t l = strlen(name);
	for (size_t i = 0; i < sizeof sfx / sizeof sfx[0]; i++) {
		size_t n = strlen(sfx[i]);
		if (l > n && !strcasecmp(name + l - n, sfx[i]))
			return 1;
	}
	return 0;
}

static int cmp_names(const void *a, const void *b)
{
	return strcmp(*(char *const *)a, *(char *const *)b);
}

static void files_close(void *state)
{
	files_camera *c = state;
	if (!c)
		return;
	for (size_t i = 0; i < c->n; i++)
		free(c->names[i]);
	free(c->names);
	free(c->dir);
	lc_image_free(&c->img);
	free(c);
}

static int read_frame(files_camera *c, size_t i, lc_image *img, lc_diag *diag)
{
	char *path = lc_path_join(c->dir, c->names[i]);
	if (!path)
		return lc_fail(diag, LC_ENOMEM, "files camera: out of memory");
	int rc = lc_image_read(path, img, diag);
	if (rc == 0 && c->width &&
	    (img->width != c->width || img->height != c->height || img->bits != c->bits ||
	     lc_image_nchannels(img) != c->channels)) {
		rc = lc_fail(diag, LC_EDATA, "%s: %dx%d %d-bit %s, the first frame is %dx%d %d-bit %s", path,
			     img->width, img->height, img->bits, lc_image_nchannels(img) == 3 ? "RGB" : "grey",
			     c->width, c->height, c->bits, c->channels == 3 ? "RGB" : "grey");
		lc_image_free(img);
	}
	free(path);
	return rc;
}

static int files_open(const lc_driver_env *env, void **state, lc_diag *diag)
{
	*state = NULL;
	const char *dir;
	int loop;
	LC_TRY(parse_opts(env, &dir, &loop, diag));
	files_camera *c = calloc(1, sizeof *c);
	if (!c || !(c->dir = strdup(dir))) {
		free(c);
		return lc_fail(diag, LC_ENOMEM, "files camera: out of memory");
	}
	c->loop = loop;
	int rc = 0;
	DIR *dh = opendir(dir);
	if (!dh) {
		rc = lc_fail(diag, LC_EIO, "%s: cannot open the frame directory: %s", dir, strerror(errno));
		goto fail;
	}
	size_t cap = 0;
	for (struct dirent *e; (e = readdir(dh));) {
		if (e->d_name[0] == '.' || !has_image_suffix(e->d_name))
			continue;
		if (c->n == cap) {
			size_t ncap = cap ? 2 * cap : 64;
			char **nn = realloc(c->names, ncap * sizeof *nn);
			if (!nn) {
				rc = lc_fail(diag, LC_ENOMEM, "files camera: out of memory");
				break;
			}
			c->names = nn;
			cap = ncap;
		}
		if (!(c->names[c->n] = strdup(e->d_name))) {
			rc = lc_fail(diag, LC_ENOMEM, "files camera: out of memory");
			break;
		}
		c->n++;
	}
	closedir(dh);
	if (rc < 0)
		goto fail;
	if (c->n == 0) {
		rc = lc_fail(diag, LC_EDATA, "%s: no .pgm, .ppm, .png or .jpg frames", dir);
		goto fail;
	}
	qsort(c->names, c->n, sizeof *c->names, cmp_names);
	/* the first frame fixes the size the camera reports */
	rc = read_frame(c, 0, &c->img, diag);
	if (rc < 0)
		goto fail;
	c->width = c->img.width;
	c->height = c->img.height;
	c->bits = c->img.bits;
	c->channels = lc_image_nchannels(&c->img);
	lc_image_free(&c->img);
	*state = c;
	return 0;
fail:
	files_close(c);
	return rc;
}

static void files_frame_size(void *state, int *width, int *height)
{
	const files_camera *c = state;
	*width = c->width;
	*height = c->height;
}

static int files_capture(void *state, double not_before, lc_frame *frame, lc_diag *diag)
{
	files_camera *c = state;
	lc_sleep_until(not_before);
	if (c->next >= c->n) {
		if (!c->loop)
			return lc_fail(diag, LC_ELINK, "%s: all %zu recorded frames replayed", c->dir, c->n);
		c->next = 0;
	}
	lc_image img;
	LC_TRY(read_frame(c, c->next, &img, diag));
	lc_image_free(&c->img);
	c->img = img;
	c->next++;
	frame->image = c->img;
	frame->image.owned = 0;
	frame->timestamp = lc_monotonic_s();
	frame->sequence = c->frames++;
	return 0;
}

const lc_camera_ops lc_camera_files_ops = {
	.name = "files",
	.open = files_open,
	.frame_size = files_frame_size,
	.capture = files_capture,
	.close = files_close,
	.check_options = files_check_options,
	.replays_recording = 1,
};
