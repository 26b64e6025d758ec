/* lasercal-aravisfeed serve: the simulated cell as a GigE Vision camera.
 * An ArvGvFakeCamera (Aravis's GigE Vision device model: GVCP on UDP 3956,
 * GVSP to the address the client sets) on --interface, with serial --serial
 * (so arv-tool-0.8 lists "Aravis-Fake-SERIAL"), whose frames come from the
 * test world (lasercal/world_feed.h): its fill callback copies the current
 * render of the cell at the emulated arm's pose into each frame, in the
 * pixel format the client chose. Its GenICam description is Aravis's own
 * with Mono10 and Mono12 added to PixelFormat (unpacked, little-endian, as
 * the driver reads them). A frame counts as shown when published: the fake
 * camera takes the current frame when it is triggered (software trigger) or
 * at its next frame time (free running), never an older one. --loss drops
 * that many GVSP packets per thousand (Aravis's gvsp-lost-ratio). */
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include <arv.h>

#include "feed.h"
#include "lasercal/common.h"
#include "lasercal/world_feed.h"

typedef struct server {
	lc_world_feed *world;
	int w, h;           /* the world's frame */
	uint8_t *grey;      /* scratch: the current frame */
	uint64_t frames;
} server;

static volatile sig_atomic_t quit;
static void on_signal(int sig) { (void)sig; quit = 1; }

/* PFNC codes this camera offers beyond Aravis's fake (Mono8, Mono16, RGB8, Bayer*8). */
#define PF_MONO10 0x01100003u
#define PF_MONO12 0x01100005u

static void put16(uint8_t *p, unsigned v)
{
	p[0] = (uint8_t)(v & 0xff);
	p[1] = (uint8_t)(v >> 8);
}

/* The fake camera's thread, once per frame: payload bytes of the buffer's
 * format (the fake camera checked that they fit). */
static void fill(ArvBuffer *buffer, void *data, guint32 exposure_us, guint32 gain, ArvPixelFormat pf)
{
	(void)exposure_us;
	(void)gain;
	server *s = data;
	uint8_t *dst = (uint8_t *)arv_buffer_get_data(buffer, NULL);
	int w = arv_buffer_get_image_width(buffer), h = arv_buffer_get_image_height(buffer);
	if (!dst || w <= 0 || h <= 0)
		return;
	if (!lc_world_feed_copy(s->world, s->grey, (size_t)s->w, 1))
		memset(s->grey, 12, (size_t)s->w * (size_t)s->h); /* before the first render: the background */
	size_t bpp = ARV_PIXEL_FORMAT_BIT_PER_PIXEL(pf) / 8;
	for (int y = 0; y < h; y++) {
		uint8_t *d = dst + (size_t)y * (size_t)w * bpp;
		for (int x = 0; x < w; x++) {
			unsigned g = x < s->w && y < s->h ? s->grey[(size_t)y * (size_t)s->w + (size_t)x] : 12;
			switch (pf) {
			case ARV_PIXEL_FORMAT_MONO_16: put16(d + 2 * x, g * 257); break;
			case PF_MONO12: put16(d + 2 * x, (g * 4095 + 127) / 255); break;
			case PF_MONO10: put16(d + 2 * x, (g * 1023 + 127) / 255); break;
			case ARV_PIXEL_FORMAT_RGB_8_PACKED: d[3 * x] = d[3 * x + 1] = d[3 * x + 2] = (uint8_t)g; break;
			default: /* Mono8 and the Bayer mosaics of a grey scene */
				if (bpp == 1)
					d[x] = (uint8_t)g;
				break;
			}
		}
	}
	s->frames++;
}

/* Aravis's fake camera description with Mono10 and Mono12 added, in a file
 * for arv_gv_fake_camera_new_full; the path in `path`. */
static int write_genicam(char *path, size_t len)
{
	ArvFakeCamera *fc = arv_fake_camera_new("XML");
	size_t size = 0;
	const char *xml = arv_fake_camera_get_genicam_xml(fc, &size);
	const char *en = xml ? strstr(xml, "<Enumeration Name=\"PixelFormat\"") : NULL;
	const char *pv = en ? strstr(en, "<pValue>") : NULL;
	if (!pv) {
		fprintf(stderr, "lasercal-aravisfeed: Aravis's fake camera description has no PixelFormat enumeration\n");
		g_object_unref(fc);
		return -1;
	}
	snprintf(path, len, "%s/lasercal-aravisfeed-%d.xml", getenv("TMPDIR") ? getenv("TMPDIR") : "/tmp",
		 (int)getpid());
	FILE *f = fopen(path, "w");
	if (!f) {
		fprintf(stderr, "lasercal-aravisfeed: %s: %s\n", path, strerror(errno));
		g_object_unref(fc);
		return -1;
	}
	fwrite(xml, 1, (size_t)(pv - xml), f);
	fprintf(f, "<EnumEntry Name=\"Mono10\" NameSpace=\"Standard\"><Value>%u</Value></EnumEntry>\n"
		   "\t\t<EnumEntry Name=\"Mono12\" NameSpace=\"Standard\"><Value>%u</Value></EnumEntry>\n\t\t",
		PF_MONO10, PF_MONO12);
	fwrite(pv, 1, size - (size_t)(pv - xml), f);
	int bad = fclose(f) != 0;
	g_object_unref(fc);
	if (bad)
		fprintf(stderr, "lasercal-aravisfeed: %s: cannot write\n", path);
	return bad ? -1 : 0;
}

int serve_main(int argc, char **argv)
{
	const char *world = NULL, *mon = NULL, *serial = "LC01", *iface = "127.0.0.1", *ready = NULL;
	double loss = 0, trigger_hz = 500;
	for (int i = 1; i < argc; i++) {
		const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
		if (!v)
			goto usage;
		if (!strcmp(a, "--world")) world = v;
		else if (!strcmp(a, "--monitor")) mon = v;
		else if (!strcmp(a, "--serial")) serial = v;
		else if (!strcmp(a, "--interface")) iface = v;
		else if (!strcmp(a, "--loss")) loss = atof(v);
		else if (!strcmp(a, "--trigger-rate")) trigger_hz = atof(v);
		else if (!strcmp(a, "--ready")) ready = v;
		else goto usage;
		i++;
	}
	if (!world || !mon || loss < 0 || loss > 1000 || !(trigger_hz > 0))
		goto usage;
	signal(SIGPIPE, SIG_IGN);
	struct sigaction sa = { .sa_handler = on_signal };
	sigaction(SIGTERM, &sa, NULL);
	sigaction(SIGINT, &sa, NULL);

	server s = { 0 };
	lc_diag diag = { "" };
	if (lc_world_feed_open(world, mon, 1, &s.world, &diag) < 0) {
		fprintf(stderr, "lasercal-aravisfeed: %s\n", diag.msg);
		return 1;
	}
	lc_world_feed_size(s.world, &s.w, &s.h);
	if (!(s.grey = malloc((size_t)s.w * (size_t)s.h)) || lc_world_feed_start(s.world, &diag) < 0) {
		fprintf(stderr, "lasercal-aravisfeed: %s\n", diag.msg[0] ? diag.msg : "out of memory");
		return 1;
	}
	char xml[512];
	if (write_genicam(xml, sizeof xml) < 0)
		return 1;
	ArvGvFakeCamera *gv = arv_gv_fake_camera_new_full(iface, serial, xml);
	unlink(xml); /* read at creation */
	if (!gv || !arv_gv_fake_camera_is_running(gv)) {
		fprintf(stderr, "lasercal-aravisfeed: cannot serve a GigE Vision camera on %s (UDP port 3956 taken by another camera?)\n",
			iface);
		return 1;
	}
	ArvFakeCamera *fc = arv_gv_fake_camera_get_fake_camera(gv);
	arv_fake_camera_write_register(fc, ARV_FAKE_CAMERA_REGISTER_WIDTH, (guint32)s.w);
	arv_fake_camera_write_register(fc, ARV_FAKE_CAMERA_REGISTER_HEIGHT, (guint32)s.h);
	/* how often it looks for a software trigger: the trigger's latency */
	arv_fake_camera_set_trigger_frequency(fc, trigger_hz);
	arv_fake_camera_set_fill_pattern(fc, fill, &s);
	if (loss > 0)
		g_object_set(gv, "gvsp-lost-ratio", loss / 1000.0, NULL);
	fprintf(stderr, "lasercal-aravisfeed: serving Aravis-Fake-%s on %s: %dx%d, the cell at the arm's pose%s\n",
		serial, iface, s.w, s.h, loss > 0 ? ", losing packets" : "");
	if (ready) {
		FILE *f = fopen(ready, "w");
		if (f)
			fclose(f);
	}
	while (!quit && !lc_world_feed_failed(s.world) && arv_gv_fake_camera_is_running(gv)) {
		struct timespec ts = { 0, 50 * 1000 * 1000 };
		nanosleep(&ts, NULL);
	}
	arv_fake_camera_set_fill_pattern(fc, NULL, NULL);
	g_object_unref(gv);
	fprintf(stderr, "lasercal-aravisfeed: %llu frames served, ", (unsigned long long)s.frames);
	lc_world_feed_close(s.world, stderr);
	fputc('\n', stderr);
	free(s.grey);
	return 0;
usage:
	fputs("usage: lasercal-aravisfeed serve --world CONFIG --monitor TTY [--serial S] [--interface ADDR]\n"
	      "         [--loss PER_MILLE] [--trigger-rate HZ] [--ready FILE]\n",
	      stderr);
	return LC_EXIT_USAGE;
}
