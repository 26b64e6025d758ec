/* Driver registry: the config's driver name -> its const ops table. Adding a
 * driver = one file under drivers/ and one line here (and in the names below).
 * (Under drivers/registry/: the Makefile builds drivers/DIR/FILE.c only.) */
#include "lasercal/driver.h"

#include <string.h>

#include "lasercal/link.h"

extern const lc_camera_ops lc_camera_sim_ops;
extern const lc_camera_ops lc_camera_files_ops;
extern const lc_camera_ops lc_camera_v4l2_ops;
extern const lc_robot_ops lc_robot_sim_ops;

static const lc_camera_ops *const camera_drivers[] = {
	&lc_camera_sim_ops,
	&lc_camera_files_ops,
	&lc_camera_v4l2_ops,
	NULL,
};

static const lc_robot_ops *const robot_drivers[] = {
	&lc_robot_sim_ops,
	&lc_robot_staubli,
	NULL,
};

const lc_camera_ops *lc_camera_driver(const char *name)
{
	for (size_t i = 0; name && camera_drivers[i]; i++)
		if (!strcmp(camera_drivers[i]->name, name))
			return camera_drivers[i];
	return NULL;
}

const lc_robot_ops *lc_robot_driver(const char *name)
{
	for (size_t i = 0; name && robot_drivers[i]; i++)
		if (!strcmp(robot_drivers[i]->name, name))
			return robot_drivers[i];
	return NULL;
}

int lc_driver_error(int rc)
{
	switch (rc) {
	case 0:
	case LC_EINVAL:
	case LC_ETIMEOUT:
	case LC_ENOMEM:
	case LC_EABORTED:
		return rc;
	default:
		return rc < 0 ? LC_ELINK : rc;
	}
}

/* Fixed lists: the names are known at compile time, no buffer to manage. */
const char *lc_camera_driver_names(void)
{
	return "sim, files, v4l2";
}

const char *lc_robot_driver_names(void)
{
	return "sim, staubli";
}
