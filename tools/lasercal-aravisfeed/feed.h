/* lasercal-aravisfeed: the aravis camera driver's test tool (tests/e2e/aravis_*.sh).
 *   serve --world CONFIG --monitor TTY: the simulated cell at the pose the
 *         emulated arm reports on its monitor port, served as a GigE Vision
 *         camera (an ArvGvFakeCamera on 127.0.0.1 filled with our frames), so
 *         that lasercald's aravis driver takes them over real GVCP/GVSP from
 *         another process;
 *   check -c CONFIG: capture through the aravis driver of CONFIG, check the
 *         frames (the fake camera's test pattern byte for byte, freshness),
 *         print the settings read back and the driver's counters;
 *   score RESULT WORLD: positioning error of a result against the true cell. */
#ifndef LASERCAL_ARAVISFEED_H
#define LASERCAL_ARAVISFEED_H

int serve_main(int argc, char **argv);
int check_main(int argc, char **argv);

#endif
