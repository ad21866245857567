/* emu_station_conf.c - writes scanstationd's configuration for the
 * emulated station. */
#include <errno.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "board/emu/emu_station_conf.h"
#include "common/atomic_file.h"

#define CONF_MAX 64

struct conf_kv {
	char section[32], key[48], value[256];
};

struct conf {
	struct conf_kv kv[CONF_MAX];
	unsigned n;
};

static int conf_put(struct conf *cf, const char *section, const char *key, const char *fmt, ...)
	__attribute__((format(printf, 4, 5)));

static int conf_put(struct conf *cf, const char *section, const char *key, const char *fmt, ...)
{
	struct conf_kv *kv = NULL;
	va_list ap;

	for (unsigned i = 0; i < cf->n; i++)
		if (!strcmp(cf->kv[i].section, section) && !strcmp(cf->kv[i].key, key))
			kv = &cf->kv[i];
	if (!kv) {
		if (cf->n >= CONF_MAX)
			return -ENOSPC;
		kv = &cf->kv[cf->n++];
		snprintf(kv->section, sizeof(kv->section), "%s", section);
		snprintf(kv->key, sizeof(kv->key), "%s", key);
	}
	va_start(ap, fmt);
	vsnprintf(kv->value, sizeof(kv->value), fmt, ap);
	va_end(ap);
	return 0;
}

int emu_station_conf_write(const struct emu_station_config *c, const char *path,
			   const char *link_device, const char *storage, struct errbuf *eb)
{
	struct conf cf = { .n = 0 };
	char *text = NULL;
	size_t len = 0;
	FILE *f;
	int rc;

	conf_put(&cf, "board", "pinmap", "%s", c->pinmap);
	conf_put(&cf, "board", "id", EMU_BOARD_ID);
	conf_put(&cf, "motor", "full_steps_per_rev", "%d", c->full_steps);
	conf_put(&cf, "motor", "microsteps", "%d", c->microsteps);
	conf_put(&cf, "motor", "gear_ratio", "%g", c->gear_ratio);
	conf_put(&cf, "motor", "max_speed_dps", "%g", c->max_speed_dps);
	conf_put(&cf, "motor", "accel_dps2", "%g", c->accel_dps2);
	conf_put(&cf, "motor", "home_speed_dps", "%g", c->home_speed_dps);
	conf_put(&cf, "motor", "home_offset_deg", "%g", c->home_deg);
	conf_put(&cf, "motor", "stall_tolerance_deg", "2.0");
	conf_put(&cf, "motor", "debounce_ms", "1");
	conf_put(&cf, "camera", "device", "/dev/video0");
	conf_put(&cf, "camera", "pixel_format", "%s", c->yuyv ? "YUYV" : "RGB3");
	conf_put(&cf, "camera", "width", "%u", c->width);
	conf_put(&cf, "camera", "height", "%u", c->height);
	conf_put(&cf, "camera", "slit_x", "%u", c->slit_x);
	conf_put(&cf, "camera", "slit_width", "%u", c->slit_width);
	conf_put(&cf, "camera", "exposure_us", "%u", c->exposure_us);
	conf_put(&cf, "camera", "focal_mm", "%g", c->focal_mm);
	conf_put(&cf, "camera", "pixel_pitch_um", "%g", c->pitch_um);
	conf_put(&cf, "camera", "height_mm", "%g", c->cam_height_mm);
	conf_put(&cf, "camera", "radius_mm", "%g", c->radius_mm);
	conf_put(&cf, "scan", "columns_per_rev", "%d", c->columns_per_rev);
	conf_put(&cf, "scan", "default_range_deg", "360");
	conf_put(&cf, "storage", "dir", "%s", storage);
	conf_put(&cf, "storage", "limit_mb", "1024");
	conf_put(&cf, "link", "device", "%s", link_device);
	conf_put(&cf, "link", "baud", "921600");
	conf_put(&cf, "safety", "allow_remote_start", "%s", c->allow_remote ? "yes" : "no");
	conf_put(&cf, "safety", "confirm_timeout_s", "30");
	conf_put(&cf, "log", "level", "%s", c->log_level ? c->log_level : "info");
	for (unsigned i = 0; i < c->nsets; i++) {
		const char *s = c->sets[i], *dot = strchr(s, '.'), *eq = strchr(s, '=');
		char sec[32], key[48];

		if (!dot || !eq || dot > eq || dot == s || eq == dot + 1 ||
		    (size_t)(dot - s) >= sizeof(sec) || (size_t)(eq - dot - 1) >= sizeof(key))
			return errbuf_set(eb, -EINVAL, "--set %s: expected SECTION.KEY=VALUE", s);
		snprintf(sec, sizeof(sec), "%.*s", (int)(dot - s), s);
		snprintf(key, sizeof(key), "%.*s", (int)(eq - dot - 1), dot + 1);
		if (conf_put(&cf, sec, key, "%s", eq + 1) < 0)
			return errbuf_set(eb, -ENOSPC, "--set %s: too many keys", s);
	}
	f = open_memstream(&text, &len);
	if (!f)
		return errbuf_set(eb, -errno, "%s: %s", path, strerror(errno));
	fprintf(f, "; written by scanstation-emu\n");
	for (unsigned i = 0; i < cf.n; i++) {
		bool first = true;

		for (unsigned j = 0; j < i; j++)
			first &= strcmp(cf.kv[j].section, cf.kv[i].section) != 0;
		if (!first)
			continue;
		fprintf(f, "\n[%s]\n", cf.kv[i].section);
		for (unsigned j = i; j < cf.n; j++)
			if (!strcmp(cf.kv[j].section, cf.kv[i].section))
				fprintf(f, "%s = %s\n", cf.kv[j].key, cf.kv[j].value);
	}
	if (fclose(f) != 0) {
		free(text);
		return errbuf_set(eb, -ENOMEM, "%s: out of memory", path);
	}
	rc = atomic_file_save(path, text, len, 0644);
	free(text);
	if (rc)
		return errbuf_set(eb, rc, "%s: %s: %s", path, atomic_file_step(), strerror(-rc));
	return 0;
}
