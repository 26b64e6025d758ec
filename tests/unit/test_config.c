/* Configuration: every validation error is LC_EINVAL naming FILE:LINE and the
 * key (table of mutations of one good config, the expected line marked "#<");
 * the built-in cell and config/lasercald.yaml load; the paper-sim plan fits in
 * the built-in safety envelope; --check-config exit codes. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "lasercal/config.h"
#include "lasercal/driver.h"
#include "lasercal/synth.h"
#include "test_util.h"

#define GOOD                                          \
	"lasercal_config: 1\n"                        \
	"cell:\n"                                     \
	"  camera:\n"                                 \
	"    image_size: [640, 480]\n"                \
	"    fu: 1000.0\n"                            \
	"    fv: 1000.0\n"                            \
	"    u0: 320.0\n"                             \
	"    v0: 240.0\n"                             \
	"    zyx_deg: [-90.0, -10.0, -170.0]\n"       \
	"    t: [510.0, 151.0, 430.0]\n"              \
	"  laser_in_hand:\n"                          \
	"    a: [8.73, 17.48, 43.65]\n"               \
	"  working_planes:\n"                         \
	"    - a: [48.68, 31.47, -153.81]\n"          \
	"    - a: [152.41, 138.34, -163.92]\n"        \
	"  plane_change: operator\n"                  \
	"camera:\n"                                   \
	"  driver: sim\n"                             \
	"  options:\n"                                \
	"    cell: paper-sim\n"                       \
	"    noise: 1.0\n"                            \
	"robot:\n"                                    \
	"  driver: sim\n"                             \
	"  options:\n"                                \
	"    hand_noise_mm: 0.02\n"                   \
	"plan:\n"                                     \
	"  groups: 3\n"                               \
	"  directions: 3\n"                           \
	"  steps: 3\n"                                \
	"  step_mm: auto\n"                           \
	"  speed_mm_s: 100\n"                         \
	"safety:\n"                                   \
	"  box:\n"                                    \
	"    min: [200, -300, 80]\n"                  \
	"    max: [850, 450, 700]\n"                  \
	"  reach:\n"                                  \
	"    centre: [0, 0, 375]\n"                   \
	"    radius_mm: 920\n"                        \
	"  max_speed_mm_s: 250\n"                     \
	"output:\n"                                   \
	"  dataset_dir: ds\n"                         \
	"  result: r.yaml\n"

#define NAME "test.yaml"

/* Replace the first occurrence of find (must exist) by repl. */
static char *replace(const char *text, const char *find, const char *repl)
{
	const char *at = strstr(text, find);
	if (!at) {
		print_error("test bug: '%s' not in the config\n", find ? find : "(null)");
		fail();
	}
	size_t a = (size_t)(at - text), f = strlen(find), r = strlen(repl), t = strlen(text);
	char *out = malloc(t - f + r + 1);
	assert_non_null(out);
	memcpy(out, text, a);
	memcpy(out + a, repl, r);
	memcpy(out + a + r, at + f, t - a - f + 1);
	return out;
}

typedef struct bad_case {
	const char *desc;
	const char *find1, *repl1; /* find1 NULL: the whole text is repl1 */
	const char *find2, *repl2; /* optional second edit */
	const char *want[3];       /* substrings of the message */
	int stage;                 /* 0: lc_config_load fails; 1: it loads, lc_config_check_drivers fails */
} bad_case;

static const bad_case bad_cases[] = {
	/* ---- top level ---- */
	{ "unknown key at top level", "output:", "bogus: 1 #<\noutput:", 0, 0, { "unknown key 'bogus'", "known here" }, 0 },
	{ "duplicate top-level key", "output:", "robot: {driver: sim} #<\noutput:", 0, 0, { "duplicate key 'robot'" }, 0 },
	{ "version 2", "lasercal_config: 1", "lasercal_config: 2 #<", 0, 0, { "key 'lasercal_config'", "version 2" }, 0 },
	{ "version is a string", "lasercal_config: 1", "lasercal_config: \"1\" #<", 0, 0, { "key 'lasercal_config'", "expected an integer" }, 0 },
	{ "version missing", "lasercal_config: 1\ncell:", "cell: #<", 0, 0, { "missing key 'lasercal_config'" }, 0 },
	{ "top level is a list", NULL, "- 1 #<\n- 2\n", 0, 0, { "expected a mapping" }, 0 },
	{ "not YAML", "cell:\n  camera:", "cell:\n  camera: [\n", 0, 0, { "not valid YAML" }, 0 },
	{ "cell missing", "cell:\n  camera:\n", "cellx: #<\n  camera:\n", 0, 0, { "unknown key 'cellx'" }, 0 },
	{ "camera section missing", "camera:\n  driver: sim\n  options:\n    cell: paper-sim\n    noise: 1.0\n", "",
	  "lasercal_config: 1", "lasercal_config: 1 #<", { "missing key 'camera'" }, 0 },
	{ "safety section missing", "safety:\n  box:\n    min: [200, -300, 80]\n    max: [850, 450, 700]\n  reach:\n    centre: [0, 0, 375]\n    radius_mm: 920\n  max_speed_mm_s: 250\n", "",
	  "lasercal_config: 1", "lasercal_config: 1 #<", { "missing key 'safety'" }, 0 },
	/* ---- cell ---- */
	{ "unknown key in cell", "  plane_change: operator", "  plane_change: operator\n  bogus: 1 #<", 0, 0, { "unknown key 'cell.bogus'" }, 0 },
	{ "cell is a number", "cell:\n  camera:\n    image_size: [640, 480]\n    fu: 1000.0\n    fv: 1000.0\n    u0: 320.0\n    v0: 240.0\n    zyx_deg: [-90.0, -10.0, -170.0]\n    t: [510.0, 151.0, 430.0]\n  laser_in_hand:\n    a: [8.73, 17.48, 43.65]\n  working_planes:\n    - a: [48.68, 31.47, -153.81]\n    - a: [152.41, 138.34, -163.92]\n  plane_change: operator\n",
	  "cell: 5 #<\n", 0, 0, { "key 'cell'", "expected a mapping" }, 0 },
	{ "unknown key in cell.camera", "    fu: 1000.0", "    fx: 1000.0 #<", 0, 0, { "unknown key 'cell.camera.fx'", "fu, fv" }, 0 },
	{ "fu missing", "    fu: 1000.0\n", "", "    image_size: [640, 480]", "    image_size: [640, 480] #<", { "missing key 'cell.camera.fu'" }, 0 },
	{ "fu is a string", "    fu: 1000.0", "    fu: \"1000\" #<", 0, 0, { "key 'cell.camera.fu'", "expected a number" }, 0 },
	{ "fu negative", "    fu: 1000.0", "    fu: -5 #<", 0, 0, { "key 'cell.camera.fu'", "out of range" }, 0 },
	{ "fu NaN", "    fu: 1000.0", "    fu: .nan #<", 0, 0, { "key 'cell.camera.fu'", "NaN/inf" }, 0 },
	{ "fu not a number", "    fu: 1000.0", "    fu: 10x0 #<", 0, 0, { "key 'cell.camera.fu'", "expected a number", "10x0" }, 0 },
	{ "fv a list", "    fv: 1000.0", "    fv: [1000] #<", 0, 0, { "key 'cell.camera.fv'", "expected a number" }, 0 },
	{ "image_size 3 numbers", "    image_size: [640, 480]", "    image_size: [640, 480, 3] #<", 0, 0, { "key 'cell.camera.image_size'", "[width, height]" }, 0 },
	{ "image_size float", "    image_size: [640, 480]", "    image_size: [640.5, 480] #<", 0, 0, { "key 'cell.camera.image_size'[0]", "expected an integer" }, 0 },
	{ "image_size zero", "    image_size: [640, 480]", "    image_size: [640, 0] #<", 0, 0, { "key 'cell.camera.image_size'[1]", "out of range" }, 0 },
	{ "u0 outside the image", "    u0: 320.0", "    u0: 900 #<", 0, 0, { "key 'cell.camera.u0'", "outside the image" }, 0 },
	{ "skew out of range", "    v0: 240.0", "    v0: 240.0\n    skew: 3 #<", 0, 0, { "key 'cell.camera.skew'", "out of range [-1, 1]" }, 0 },
	{ "distortion folds the image", "    v0: 240.0", "    v0: 240.0\n    k1: -40", "    image_size: [640, 480]", "    image_size: [640, 480] #<",
	  { "key 'cell.camera'", "not invertible" }, 0 },
	{ "zyx_deg 2 numbers", "    zyx_deg: [-90.0, -10.0, -170.0]", "    zyx_deg: [-90.0, -10.0] #<", 0, 0, { "key 'cell.camera.zyx_deg'", "3 numbers, got 2" }, 0 },
	{ "t has a string", "    t: [510.0, 151.0, 430.0]", "    t: [510.0, x, 430.0] #<", 0, 0, { "key 'cell.camera.t'[1]", "expected a number" }, 0 },
	{ "t missing", "    t: [510.0, 151.0, 430.0]\n", "", "    image_size: [640, 480]", "    image_size: [640, 480] #<", { "missing key 'cell.camera.t'" }, 0 },
	{ "camera is a list", "  camera:\n    image_size: [640, 480]\n    fu: 1000.0\n    fv: 1000.0\n    u0: 320.0\n    v0: 240.0\n    zyx_deg: [-90.0, -10.0, -170.0]\n    t: [510.0, 151.0, 430.0]\n",
	  "  camera: [1] #<\n", 0, 0, { "key 'cell.camera'", "expected a mapping" }, 0 },
	{ "unknown key in laser_in_hand", "    a: [8.73, 17.48, 43.65]", "    a: [8.73, 17.48, 43.65]\n    b: 1 #<", 0, 0, { "unknown key 'cell.laser_in_hand.b'" }, 0 },
	{ "laser a zero", "    a: [8.73, 17.48, 43.65]", "    a: [0, 0, 0] #<", 0, 0, { "key 'cell.laser_in_hand.a'", "zero" }, 0 },
	{ "laser_in_hand missing", "  laser_in_hand:\n    a: [8.73, 17.48, 43.65]\n", "", "  camera:\n", "  camera: #<\n", { "missing key 'cell.laser_in_hand'" }, 0 },
	{ "no working planes", "  working_planes:\n    - a: [48.68, 31.47, -153.81]\n    - a: [152.41, 138.34, -163.92]\n", "  working_planes: [] #<\n", 0, 0,
	  { "key 'cell.working_planes'", "0 planes, must be 1..16" }, 0 },
	{ "unknown key in a working plane", "    - a: [152.41, 138.34, -163.92]", "    - a: [152.41, 138.34, -163.92]\n      n: 1 #<", 0, 0, { "unknown key 'cell.working_planes[1].n'" }, 0 },
	{ "working plane not a mapping", "    - a: [152.41, 138.34, -163.92]", "    - 7 #<", 0, 0, { "key 'cell.working_planes[1]'", "expected a mapping" }, 0 },
	{ "working plane a has 4 numbers", "    - a: [152.41, 138.34, -163.92]", "    - a: [152.41, 138.34, -163.92, 1] #<", 0, 0, { "key 'cell.working_planes[1].a'", "3 numbers, got 4" }, 0 },
	{ "plane_change unknown", "  plane_change: operator", "  plane_change: sometimes #<", 0, 0, { "key 'cell.plane_change'", "operator or stations" }, 0 },
	/* ---- camera / robot sections ---- */
	{ "unknown key in camera", "camera:\n  driver: sim", "camera:\n  drver: sim #<", 0, 0, { "unknown key 'camera.drver'", "driver, options" }, 0 },
	{ "unknown key in robot", "robot:\n  driver: sim", "robot:\n  driver: sim\n  drivr: x #<", 0, 0, { "unknown key 'robot.drivr'", "driver, options" }, 0 },
	{ "robot driver missing", "robot:\n  driver: sim\n  options:", "robot:\n  options: #<", 0, 0, { "missing key 'robot.driver'" }, 0 },
	{ "output is a list", "output:\n  dataset_dir: ds\n  result: r.yaml\n", "output: [ds] #<\n", 0, 0, { "key 'output'", "expected a mapping" }, 0 },
	{ "camera driver missing", "camera:\n  driver: sim\n  options:\n    cell", "camera:\n  options: #<\n    cell", 0, 0, { "missing key 'camera.driver'" }, 0 },
	{ "bad driver name", "camera:\n  driver: sim", "camera:\n  driver: Sim Cam #<", 0, 0, { "key 'camera.driver'", "not a driver name" }, 0 },
	{ "driver name is a list", "camera:\n  driver: sim", "camera:\n  driver: [sim] #<", 0, 0, { "key 'camera.driver'", "expected a string" }, 0 },
	{ "camera options not a mapping", "  options:\n    cell: paper-sim\n    noise: 1.0\n", "  options: 5 #<\n", 0, 0, { "key 'camera.options'", "expected a mapping" }, 0 },
	{ "robot section is a string", "robot:\n  driver: sim\n  options:\n    hand_noise_mm: 0.02\n", "robot: sim #<\n", 0, 0, { "key 'robot'", "expected a mapping" }, 0 },
	{ "camera driver not compiled in", "camera:\n  driver: sim", "camera:\n  driver: gige #<", 0, 0, { "key 'camera.driver'", "driver 'gige' is not compiled in", "sim, files, v4l2" }, 1 },
	{ "robot driver not compiled in", "robot:\n  driver: sim", "robot:\n  driver: fanuc #<", 0, 0, { "key 'robot.driver'", "driver 'fanuc' is not compiled in", "sim" }, 1 },
	{ "unknown key in camera.options", "    noise: 1.0", "    noise: 1.0\n    nosie: 2 #<", 0, 0, { "unknown key 'camera.options.nosie'", "exposure" }, 1 },
	{ "camera.options.noise negative", "    noise: 1.0", "    noise: -1 #<", 0, 0, { "key 'camera.options.noise'", "out of range" }, 1 },
	{ "camera.options unknown cell", "    cell: paper-sim", "    cell: paper-xyz #<", 0, 0, { "key 'camera.options.cell'", "unknown cell 'paper-xyz'", "paper-sim" }, 1 },
	{ "camera.options bits 12", "    noise: 1.0", "    noise: 1.0\n    bits: 12 #<", 0, 0, { "key 'camera.options.bits'", "8 or 16" }, 1 },
	{ "camera.options truth override unknown key", "    noise: 1.0", "    noise: 1.0\n    camera:\n      k3: 0.1 #<", 0, 0, { "unknown key 'camera.options.camera.k3'" }, 1 },
	{ "camera.options truth override bad k1", "    noise: 1.0", "    noise: 1.0\n    camera:\n      k1: abc #<", 0, 0, { "key 'camera.options.camera.k1'", "expected a number" }, 1 },
	{ "camera.options seed negative", "    noise: 1.0", "    noise: 1.0\n    seed: -1 #<", 0, 0, { "key 'camera.options.seed'", "0..2^64-1" }, 1 },
	{ "unknown key in robot.options", "    hand_noise_mm: 0.02", "    hand_noise_mm: 0.02\n    speed: 3 #<", 0, 0, { "unknown key 'robot.options.speed'", "motion_time" }, 1 },
	{ "robot hand noise not a number", "    hand_noise_mm: 0.02", "    hand_noise_mm: abc #<", 0, 0, { "key 'robot.options.hand_noise_mm'", "expected a number" }, 1 },
	{ "robot motion_time 2", "    hand_noise_mm: 0.02", "    hand_noise_mm: 0.02\n    motion_time: 2 #<", 0, 0, { "key 'robot.options.motion_time'", "true, false, 0 or 1" }, 1 },
	{ "robot settle_s negative", "    hand_noise_mm: 0.02", "    hand_noise_mm: 0.02\n    settle_s: -1 #<", 0, 0, { "key 'robot.options.settle_s'", "out of range" }, 1 },
	/* ---- plan ---- */
	{ "unknown key in plan", "  steps: 3", "  steps: 3\n  stepz: 3 #<", 0, 0, { "unknown key 'plan.stepz'", "groups" }, 0 },
	{ "groups 0", "  groups: 3", "  groups: 0 #<", 0, 0, { "key 'plan.groups'", "out of range [1, 64]" }, 0 },
	{ "directions 4", "  directions: 3", "  directions: 4 #<", 0, 0, { "key 'plan.directions'", "out of range [1, 3]" }, 0 },
	{ "steps 5000", "  steps: 3", "  steps: 5000 #<", 0, 0, { "key 'plan.steps'", "out of range [1, 1000]" }, 0 },
	{ "steps a float", "  steps: 3", "  steps: 2.5 #<", 0, 0, { "key 'plan.steps'", "expected an integer" }, 0 },
	{ "step_mm negative", "  step_mm: auto", "  step_mm: -5 #<", 0, 0, { "key 'plan.step_mm'", "must be > 0 or auto" }, 0 },
	{ "step_mm a word", "  step_mm: auto", "  step_mm: automatic #<", 0, 0, { "key 'plan.step_mm'", "expected a number" }, 0 },
	{ "speed negative", "  speed_mm_s: 100", "  speed_mm_s: -100 #<", 0, 0, { "key 'plan.speed_mm_s'", "must be > 0" }, 0 },
	{ "speed zero", "  speed_mm_s: 100", "  speed_mm_s: 0 #<", 0, 0, { "key 'plan.speed_mm_s'", "must be > 0" }, 0 },
	{ "speed over the safety limit", "  speed_mm_s: 100", "  speed_mm_s: 300 #<", 0, 0, { "key 'plan.speed_mm_s'", "exceeds safety.max_speed_mm_s" }, 0 },
	{ "settle timeout zero", "  speed_mm_s: 100", "  speed_mm_s: 100\n  settle_timeout_s: 0 #<", 0, 0, { "key 'plan.settle_timeout_s'", "must be > 0" }, 0 },
	{ "laser_off_frame maybe", "  speed_mm_s: 100", "  speed_mm_s: 100\n  laser_off_frame: maybe #<", 0, 0, { "key 'plan.laser_off_frame'", "true, false" }, 0 },
	{ "capture_retries negative", "  speed_mm_s: 100", "  speed_mm_s: 100\n  capture_retries: -1 #<", 0, 0, { "key 'plan.capture_retries'", "out of range [0, 100]" }, 0 },
	{ "plan not a mapping", "plan:\n  groups: 3\n  directions: 3\n  steps: 3\n  step_mm: auto\n  speed_mm_s: 100\n", "plan: 3 #<\n", 0, 0, { "key 'plan'", "expected a mapping" }, 0 },
	/* ---- safety ---- */
	{ "unknown key in safety", "  max_speed_mm_s: 250", "  max_speed_mm_s: 250\n  max_speed: 250 #<", 0, 0, { "unknown key 'safety.max_speed'" }, 0 },
	{ "box min > max", "    min: [200, -300, 80]", "    min: [900, -300, 80] #<", 0, 0, { "key 'safety.box'", "min[0] = 900 is not below max[0] = 850" }, 0 },
	{ "box min = max", "    min: [200, -300, 80]", "    min: [200, -300, 700] #<", 0, 0, { "key 'safety.box'", "min[2] = 700 is not below max[2] = 700" }, 0 },
	{ "box max missing", "    max: [850, 450, 700]\n", "", "    min: [200, -300, 80]", "    min: [200, -300, 80] #<", { "missing key 'safety.box.max'" }, 0 },
	{ "unknown key in box", "    max: [850, 450, 700]", "    max: [850, 450, 700]\n    mid: [1, 2, 3] #<", 0, 0, { "unknown key 'safety.box.mid'" }, 0 },
	{ "box max NaN", "    max: [850, 450, 700]", "    max: [850, .nan, 700] #<", 0, 0, { "key 'safety.box.max'[1]", "NaN/inf" }, 0 },
	{ "reach radius negative", "    radius_mm: 920", "    radius_mm: -920 #<", 0, 0, { "key 'safety.reach.radius_mm'", "must be > 0" }, 0 },
	{ "reach centre 2 numbers", "    centre: [0, 0, 375]", "    centre: [0, 375] #<", 0, 0, { "key 'safety.reach.centre'", "3 numbers, got 2" }, 0 },
	{ "unknown key in reach", "    radius_mm: 920", "    radius_mm: 920\n    radius: 1 #<", 0, 0, { "unknown key 'safety.reach.radius'" }, 0 },
	{ "reach missing", "  reach:\n    centre: [0, 0, 375]\n    radius_mm: 920\n", "", "  box:\n", "  box: #<\n", { "missing key 'safety.reach'" }, 0 },
	{ "max speed negative", "  max_speed_mm_s: 250", "  max_speed_mm_s: -1 #<", 0, 0, { "key 'safety.max_speed_mm_s'", "must be > 0" }, 0 },
	/* ---- output ---- */
	{ "unknown key in output", "  result: r.yaml", "  result: r.yaml\n  log: x #<", 0, 0, { "unknown key 'output.log'", "dataset_dir, result" }, 0 },
	{ "dataset_dir a list", "  dataset_dir: ds", "  dataset_dir: [a] #<", 0, 0, { "key 'output.dataset_dir'", "expected a string" }, 0 },
	{ "result empty", "  result: r.yaml", "  result: \"\" #<", 0, 0, { "key 'output.result'", "empty string" }, 0 },
	/* ---- verify ---- */
	{ "verify a list", "output:", "verify: [6] #<\noutput:", 0, 0, { "key 'verify'", "expected a mapping" }, 0 },
	{ "verify poses 0", "output:", "verify: {poses: 0} #<\noutput:", 0, 0, { "key 'verify.poses'" }, 0 },
	{ "verify plane beyond the cell's", "output:", "verify: {plane: 2} #<\noutput:", 0, 0, { "key 'verify.plane'" }, 0 },
	{ "verify drift_px negative", "output:", "verify: {drift_px: -1} #<\noutput:", 0, 0, { "key 'verify.drift_px'" }, 0 },
	{ "verify drift_mm a string", "output:", "verify: {drift_mm: big} #<\noutput:", 0, 0, { "key 'verify.drift_mm'" }, 0 },
	{ "unknown key in verify", "output:", "verify: {poses: 3, tolerance: 1} #<\noutput:", 0, 0, { "unknown key 'verify.tolerance'" }, 0 },
	/* ---- service ---- */
	{ "service a list", "output:", "service: [10] #<\noutput:", 0, 0, { "key 'service'", "expected a mapping" }, 0 },
	{ "service idle timeout 0", "output:", "service: {idle_timeout_s: 0} #<\noutput:", 0, 0, { "key 'service.idle_timeout_s'" }, 0 },
	{ "service keep_runs negative", "output:", "service: {keep_runs: -1} #<\noutput:", 0, 0, { "key 'service.keep_runs'" }, 0 },
	{ "service keep_mb a string", "output:", "service: {keep_mb: lots} #<\noutput:", 0, 0, { "key 'service.keep_mb'" }, 0 },
	{ "unknown key in service", "output:", "service: {keep_runs: 3, keep_days: 7} #<\noutput:", 0, 0, { "unknown key 'service.keep_days'" }, 0 },
};

static void test_bad_cases(void **state)
{
	(void)state;
	int failures = 0;
	for (size_t i = 0; i < sizeof bad_cases / sizeof bad_cases[0]; i++) {
		const bad_case *c = &bad_cases[i];
		char *text = c->find1 ? replace(GOOD, c->find1, c->repl1) : strdup(c->repl1);
		if (c->find2) {
			char *t2 = replace(text, c->find2, c->repl2);
			free(text);
			text = t2;
		}
		lc_config cfg;
		lc_diag diag = { { 0 } };
		int rc = lc_config_load_buffer(NAME, text, strlen(text), &cfg, &diag);
		if (c->stage == 1) {
			if (rc != 0) {
				print_error("FAIL %s: load failed at stage 0: %s\n", c->desc, diag.msg);
				failures++;
				free(text);
				continue;
			}
			rc = lc_config_check_drivers(&cfg, NULL, &diag);
			lc_config_free(&cfg);
		}
		int ok = rc == LC_EINVAL;
		int line = marker_line(text);
		char where[64];
		snprintf(where, sizeof where, NAME ":%d:", line);
		if (line && strncmp(diag.msg, where, strlen(where)) != 0)
			ok = 0;
		for (int k = 0; k < 3 && c->want[k]; k++)
			if (!strstr(diag.msg, c->want[k]))
				ok = 0;
		if (!ok) {
			print_error("FAIL %s: rc %d, message \"%s\" (want %s ...%s%s)\n", c->desc, rc,
				    diag.msg, line ? where : "(no line)", c->want[0], c->want[1] ? ", ..." : "");
			failures++;
		}
		if (rc == 0 && c->stage == 0)
			lc_config_free(&cfg);
		free(text);
	}
	assert_int_equal(failures, 0);
}

static void test_good_and_defaults(void **state)
{
	(void)state;
	lc_config cfg;
	lc_diag diag = { { 0 } };
	assert_int_equal(lc_config_load_buffer(NAME, GOOD, strlen(GOOD), &cfg, &diag), 0);
	assert_string_equal(cfg.path, NAME);
	assert_int_equal(cfg.nominal.camera.width, 640);
	assert_int_equal(cfg.nominal.n_planes, 2);
	assert_true(fabs(cfg.nominal.plane_a[1][2] - -163.92) < 1e-12);
	assert_int_equal(cfg.plane_change, LC_PLANE_CHANGE_OPERATOR);
	assert_string_equal(cfg.camera.name, "sim");
	assert_non_null(cfg.camera.options);
	assert_string_equal(cfg.robot.name, "sim");
	assert_int_equal(cfg.plan.groups, 3);
	assert_true(cfg.plan.step_mm == 0); /* auto */
	assert_true(cfg.plan.speed_mm_s == 100);
	assert_true(cfg.safety.reach_mm == 920);
	assert_string_equal(cfg.dataset_dir, "ds");
	assert_string_equal(cfg.result_path, "r.yaml");
	assert_int_equal(lc_config_check_drivers(&cfg, NULL, &diag), 0);
	double zyx[3];
	lc_rot_to_zyx_deg(cfg.nominal.camera_in_base.R, zyx);
	assert_true(fabs(zyx[0] + 90) < 1e-9 && fabs(zyx[1] + 10) < 1e-9 && fabs(zyx[2] + 170) < 1e-9);
	lc_config_free(&cfg);

	/* without plan, output, options: defaults */
	char *t = replace(GOOD, "plan:\n  groups: 3\n  directions: 3\n  steps: 3\n  step_mm: auto\n  speed_mm_s: 100\n", "");
	char *t2 = replace(t, "output:\n  dataset_dir: ds\n  result: r.yaml\n", "");
	char *t3 = replace(t2, "  options:\n    hand_noise_mm: 0.02\n", "");
	char *t4 = replace(t3, "  max_speed_mm_s: 250", "  max_speed_mm_s: 30");
	assert_int_equal(lc_config_load_buffer(NAME, t4, strlen(t4), &cfg, &diag), 0);
	assert_int_equal(cfg.plan.groups, 3);
	assert_int_equal(cfg.plan.directions, 3);
	assert_int_equal(cfg.plan.steps, 3);
	assert_true(cfg.plan.speed_mm_s == 30); /* min(50, max_speed) */
	assert_true(cfg.plan.settle_timeout_s == 10);
	assert_int_equal(cfg.plan.laser_off_frame, 1);
	assert_int_equal(cfg.plan.capture_retries, 2);
	assert_null(cfg.robot.options);
	assert_string_equal(cfg.dataset_dir, "lasercal-dataset");
	assert_string_equal(cfg.result_path, "lasercal-result.yaml");
	assert_int_equal(cfg.verify.poses, 6);
	assert_int_equal(cfg.verify.plane, -1);
	assert_true(cfg.verify.drift_px == 1.0 && cfg.verify.drift_mm == 0.5);
	assert_true(cfg.service.idle_timeout_s == 60 && cfg.service.keep_runs == 10 && cfg.service.keep_mb == 0);
	assert_int_equal(lc_config_check_drivers(&cfg, NULL, &diag), 0);
	lc_config_free(&cfg);
	free(t);
	free(t2);
	free(t3);
	free(t4);

	/* a verify section */
	t = replace(GOOD, "output:", "verify:\n  poses: 3\n  plane: 1\n  drift_px: 0.4\n  drift_mm: 0\noutput:");
	assert_int_equal(lc_config_load_buffer(NAME, t, strlen(t), &cfg, &diag), 0);
	assert_int_equal(cfg.verify.poses, 3);
	assert_int_equal(cfg.verify.plane, 1);
	assert_true(cfg.verify.drift_px == 0.4 && cfg.verify.drift_mm == 0);
	lc_config_free(&cfg);
	free(t);

	/* a service section */
	t = replace(GOOD, "output:", "service:\n  idle_timeout_s: 5\n  keep_runs: 0\n  keep_mb: 2500\noutput:");
	assert_int_equal(lc_config_load_buffer(NAME, t, strlen(t), &cfg, &diag), 0);
	assert_true(cfg.service.idle_timeout_s == 5 && cfg.service.keep_runs == 0 && cfg.service.keep_mb == 2500);
	lc_config_free(&cfg);
	free(t);
}

static const char *srcdir(void)
{
	const char *s = getenv("LASERCAL_SRCDIR");
	return s && *s ? s : ".";
}

static char *slurp(const char *rel)
{
	char path[1024];
	snprintf(path, sizeof path, "%s/%s", srcdir(), rel);
	FILE *f = fopen(path, "rb");
	if (!f)
		return NULL;
	fseek(f, 0, SEEK_END);
	long n = ftell(f);
	fseek(f, 0, SEEK_SET);
	char *b = malloc((size_t)n + 1);
	assert_non_null(b);
	assert_int_equal(fread(b, 1, (size_t)n, f), (size_t)n);
	b[n] = 0;
	fclose(f);
	return b;
}

static void test_builtin(void **state)
{
	(void)state;
	lc_config cfg;
	lc_diag diag = { { 0 } };
	assert_int_equal(lc_config_load_builtin(&cfg, &diag), 0);
	assert_string_equal(cfg.path, LC_CONFIG_BUILTIN_NAME);
	assert_int_equal(cfg.nominal.n_planes, 3);
	assert_int_equal(cfg.plane_change, LC_PLANE_CHANGE_STATIONS);
	assert_string_equal(cfg.camera.name, "sim");
	assert_string_equal(cfg.robot.name, "sim");
	assert_int_equal(cfg.plan.groups * cfg.plan.directions * cfg.plan.steps, 27);
	int unchecked = -1;
	assert_int_equal(lc_config_check_drivers(&cfg, &unchecked, &diag), 0);
	assert_int_equal(unchecked, 0);

	/* the nominal cell is off from the truth by an integrator's rough numbers */
	lc_cell truth;
	assert_int_equal(lc_synth_cell("paper-sim", &truth), 0);
	double zn[3], zt[3], dt = 0;
	lc_rot_to_zyx_deg(cfg.nominal.camera_in_base.R, zn);
	lc_rot_to_zyx_deg(truth.camera_in_base.R, zt);
	for (int i = 0; i < 3; i++) {
		assert_true(fabs(zn[i] - zt[i]) <= 2.0);
		dt += pow(cfg.nominal.camera_in_base.t[i] - truth.camera_in_base.t[i], 2);
	}
	assert_true(sqrt(dt) <= 20.0 && sqrt(dt) > 1.0);
	for (int p = 0; p < 3; p++) {
		double d = 0;
		for (int i = 0; i < 3; i++)
			d += pow(cfg.nominal.plane_a[p][i] - truth.plane_a[p][i], 2);
		assert_true(sqrt(d) <= 10.0 && sqrt(d) > 0.5);
	}

	/* the compiled-in text is config/sim.yaml */
	char *file = slurp("config/sim.yaml");
	if (file) {
		assert_string_equal(file, lc_config_builtin_yaml);
		free(file);
	} else {
		print_message("config/sim.yaml not found from %s: set LASERCAL_SRCDIR\n", srcdir());
	}

	/* without -c and without /etc/lasercal/lasercald.yaml: the built-in cell */
	lc_config def;
	assert_int_equal(lc_config_load_default(NULL, &def, &diag), 0);
	if (access(LC_CONFIG_DEFAULT_PATH, F_OK) != 0)
		assert_string_equal(def.path, LC_CONFIG_BUILTIN_NAME);
	lc_config_free(&def);
	lc_config_free(&cfg);
}

static int inside(const lc_safety_config *s, const double t[3])
{
	double r = 0;
	for (int i = 0; i < 3; i++) {
		if (t[i] < s->box_min[i] || t[i] > s->box_max[i])
			return 0;
		r += pow(t[i] - s->reach_centre[i], 2);
	}
	return sqrt(r) <= s->reach_mm;
}

/* The run loop refuses plans that leave the envelope: the paper's plan of the
 * simulated cell (true and nominal geometry, default and longer steps) must
 * fit, with room to spare. */
static void test_builtin_envelope(void **state)
{
	(void)state;
	lc_config cfg;
	lc_diag diag = { { 0 } };
	assert_int_equal(lc_config_load_builtin(&cfg, &diag), 0);
	lc_driver_env env;
	lc_config_driver_env(&cfg, &cfg.camera, &env);
	env.hub = lc_driver_hub_new();
	void *cam;
	const lc_camera_ops *ops = lc_camera_driver("sim");
	assert_non_null(ops);
	assert_int_equal(ops->open(&env, &cam, &diag), 0);
	const lc_cell *ref = lc_driver_hub_reference(env.hub); /* the sim camera's true cell */
	assert_non_null(ref);
	lc_cell truth = *ref;
	assert_true(truth.camera.k1 == -0.15 && truth.camera.k2 == 0.05);
	ops->close(cam);
	lc_driver_hub_free(env.hub);

	const lc_cell *cells[2] = { &truth, &cfg.nominal };
	double steps[2] = { 20, 25 };
	/* a smaller envelope (box shrunk by 25 mm, reach by 40 mm) must still hold them */
	lc_safety_config shrunk = cfg.safety;
	for (int i = 0; i < 3; i++) {
		shrunk.box_min[i] += 25;
		shrunk.box_max[i] -= 25;
	}
	shrunk.reach_mm -= 40;
	for (int c = 0; c < 2; c++)
		for (int s = 0; s < 2; s++) {
			lc_plan_shape o;
			lc_plan_shape_of_config(&cfg, steps[s], &o);
			lc_plan plan = { 0 };
			int rc = lc_plan_design(cells[c], &o, &plan, &diag);
			if (rc)
				print_error("%s cell, step %g: %s\n", c ? "nominal" : "true", steps[s], diag.msg);
			assert_int_equal(rc, 0);
			assert_int_equal(plan.n, 90);
			const lc_sample *smp = plan.poses;
			for (size_t i = 0; i < plan.n; i++) {
				if (!inside(&shrunk, smp[i].hand.t))
					print_error("%s cell, step %g: pose %zu at [%.0f %.0f %.0f] outside\n",
						    c ? "nominal" : "true", steps[s], i, smp[i].hand.t[0],
						    smp[i].hand.t[1], smp[i].hand.t[2]);
				assert_true(inside(&shrunk, smp[i].hand.t));
			}
			lc_plan_free(&plan);
		}
	lc_config_free(&cfg);
}

static void test_example_real_cell(void **state)
{
	(void)state;
	char path[1024];
	snprintf(path, sizeof path, "%s/config/lasercald.yaml", srcdir());
	char *text = slurp("config/lasercald.yaml");
	if (!text)
		skip();
	lc_config cfg;
	lc_diag diag = { { 0 } };
	int rc = lc_config_load(path, &cfg, &diag);
	if (rc)
		print_error("%s\n", diag.msg);
	assert_int_equal(rc, 0);
	assert_string_equal(cfg.camera.name, "v4l2");
	assert_string_equal(cfg.robot.name, "staubli");
	assert_int_equal(cfg.plane_change, LC_PLANE_CHANGE_OPERATOR);
	assert_int_equal(cfg.nominal.camera.width, 1280);
	/* both drivers accept their options (nothing is opened) */
	int unchecked0 = -1;
	rc = lc_config_check_drivers(&cfg, &unchecked0, &diag);
	if (rc)
		print_error("%s\n", diag.msg);
	assert_int_equal(rc, 0);
	assert_int_equal(unchecked0 & 1, 0); /* the v4l2 camera checked its options */
	lc_config_free(&cfg);

	/* the same file with a sim camera: the Staubli options pass */
	char *sim = replace(text, "driver: v4l2", "driver: sim");
	const char *o0 = strstr(sim, "  options:\n    device:");
	const char *o1 = strstr(sim, "\nrobot:");
	assert_true(o0 && o1 && o0 < o1);
	memmove((char *)o0, o1 + 1, strlen(o1 + 1) + 1);
	rc = lc_config_load_buffer("lasercald-sim.yaml", sim, strlen(sim), &cfg, &diag);
	assert_int_equal(rc, 0);
	int unchecked = 0;
	rc = lc_config_check_drivers(&cfg, &unchecked, &diag);
	if (rc)
		print_error("%s\n", diag.msg);
	assert_int_equal(rc, 0);
	lc_config_free(&cfg);
	free(sim);
	free(text);
}

/* config/sim-point.yaml: the point laser's ray parsed (direction unit, the
 * point moved to the ray's foot), the sim camera's true cell a point laser
 * too, and the plan designed from the nominal ray with every spot in view. */
static void test_point_cell(void **state)
{
	(void)state;
	char path[1024];
	snprintf(path, sizeof path, "%s/config/sim-point.yaml", srcdir());
	lc_config cfg;
	lc_diag diag = { { 0 } };
	int rc = lc_config_load(path, &cfg, &diag);
	if (rc)
		print_error("%s\n", diag.msg);
	assert_int_equal(rc, 0);
	assert_int_equal(cfg.nominal.laser, LC_LASER_POINT);
	const double *p = cfg.nominal.laser_point, *d = cfg.nominal.laser_dir;
	assert_true(fabs(lc_vec3_norm(d) - 1) < 1e-12);
	assert_true(fabs(lc_vec3_dot(p, d)) < 1e-9);                 /* the foot */
	double raw[3] = { 0.97, 0.0, -0.22 }, k = lc_vec3_norm(raw); /* the file's direction */
	for (int i = 0; i < 3; i++)
		assert_true(fabs(d[i] - raw[i] / k) < 1e-12);
	int unchecked = 0;
	rc = lc_config_check_drivers(&cfg, &unchecked, &diag);
	if (rc)
		print_error("%s\n", diag.msg);
	assert_int_equal(rc, 0);

	lc_driver_env env;
	lc_config_driver_env(&cfg, &cfg.camera, &env);
	env.hub = lc_driver_hub_new();
	void *cam;
	const lc_camera_ops *ops = lc_camera_driver("sim");
	assert_int_equal(ops->open(&env, &cam, &diag), 0);
	assert_int_equal(lc_driver_hub_reference(env.hub)->laser, LC_LASER_POINT);
	ops->close(cam);
	lc_driver_hub_free(env.hub);

	lc_plan plan = { 0 };
	rc = lc_plan_build_default(&cfg, &plan, &diag);
	if (rc)
		print_error("%s\n", diag.msg);
	assert_int_equal(rc, 0);
	assert_int_equal(plan.n, 90);
	for (size_t i = 0; i < plan.n; i++) {
		double uv[2];
		const lc_sample *x = &plan.poses[i];
		assert_int_equal(lc_spot_image_point(&cfg.nominal, x->plane, x->hand.R, x->hand.t, 0, uv), 0);
	}
	lc_plan_free(&plan);
	lc_config_free(&cfg);
}

static void test_file_errors_and_cli(void **state)
{
	(void)state;
	lc_config cfg;
	lc_diag diag = { { 0 } };
	assert_int_equal(lc_config_load("/nonexistent/lasercald.yaml", &cfg, &diag), LC_EINVAL);
	assert_non_null(strstr(diag.msg, "/nonexistent/lasercald.yaml"));

	char path[] = "/tmp/lasercal-test-config-XXXXXX";
	int fd = mkstemp(path);
	assert_true(fd >= 0);
	FILE *f = fdopen(fd, "w");
	fputs(GOOD, f);
	fclose(f);
	assert_int_equal(lc_config_load(path, &cfg, &diag), 0);
	assert_string_equal(cfg.path, path);
	lc_config_free(&cfg);

	char *argv_ok[] = { "--check-config", "-c", path, NULL };
	assert_int_equal(lc_cmd_check_config(3, argv_ok), 0);

	char *bad = replace(GOOD, "  groups: 3", "  groups: 0");
	f = fopen(path, "w");
	fputs(bad, f);
	fclose(f);
	free(bad);
	assert_int_equal(lc_cmd_check_config(3, argv_ok), 2);
	char *argv_usage[] = { "--check-config", "-x", NULL };
	assert_int_equal(lc_cmd_check_config(2, argv_usage), 2);
	char *argv_missing[] = { "--check-config", "-c", "/nonexistent/x.yaml", NULL };
	assert_int_equal(lc_cmd_check_config(3, argv_missing), 2);
	unlink(path);
}

/* The names printed in messages are the registry's. */
static void test_registry(void **state)
{
	(void)state;
	const char *lists[2] = { lc_camera_driver_names(), lc_robot_driver_names() };
	for (int w = 0; w < 2; w++) {
		char buf[256];
		snprintf(buf, sizeof buf, "%s", lists[w]);
		for (char *tok = strtok(buf, ", "); tok; tok = strtok(NULL, ", ")) {
			if (w == 0) {
				assert_non_null(lc_camera_driver(tok));
				assert_string_equal(lc_camera_driver(tok)->name, tok);
			} else {
				assert_non_null(lc_robot_driver(tok));
				assert_string_equal(lc_robot_driver(tok)->name, tok);
			}
		}
	}
	assert_non_null(lc_camera_driver("v4l2"));
	assert_null(lc_camera_driver(NULL));
	assert_null(lc_robot_driver("nope"));
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_bad_cases),
		cmocka_unit_test(test_good_and_defaults),
		cmocka_unit_test(test_builtin),
		cmocka_unit_test(test_builtin_envelope),
		cmocka_unit_test(test_example_real_cell),
		cmocka_unit_test(test_point_cell),
		cmocka_unit_test(test_file_errors_and_cli),
		cmocka_unit_test(test_registry),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
