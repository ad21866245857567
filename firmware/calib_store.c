/* calib_store.c - the stored calibration: versioned JSON files written
 * atomically, applied to the configuration and to every later scan. */
#include "firmware/calib.h"
#include "firmware/station_priv.h"

#include <cjson/cJSON.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "common/atomic_file.h"
#include "common/log.h"

#define CALIB_FILE_MAX (1 << 20)	/* longest calibration file accepted */

static void calib_keep_cfg(struct station *st)
{
	struct calib_data *c = &st->calib;

	c->cfg_spr = config_steps_per_rev(&st->cfg);
	c->cfg_home_offset_deg = st->cfg.motor.home_offset_deg;
	c->cfg_height_mm = st->cfg.camera.height_mm;
	c->cfg_exposure_us = st->cfg.camera.exposure_us;
}

static void calib_to_cfg(struct station *st)
{
	struct calib_data *c = &st->calib;
	struct station_config *cfg = &st->cfg;

	if (c->has_spr)
		cfg->motor.gear_ratio = c->steps_per_rev /
			((double)cfg->motor.full_steps_per_rev * cfg->motor.microsteps);
	if (c->has_home)
		cfg->motor.home_offset_deg = c->home_offset_deg;
	if (c->has_scale)
		cfg->camera.height_mm = c->camera_height_mm;
	if (c->has_exposure)
		cfg->camera.exposure_us = c->exposure_us;
}

static int calib_dir(const struct station *st, char *buf, size_t len)
{
	int n = snprintf(buf, len, "%s/%s", st->cfg.storage.dir, CALIB_DIR);

	return n < 0 || (size_t)n >= len ? -ENAMETOOLONG : 0;
}

static double jnum(const cJSON *o, const char *key, bool *has, bool *bad)
{
	const cJSON *v = cJSON_GetObjectItemCaseSensitive(o, key);

	if (!v)
		return 0;
	if (!cJSON_IsNumber(v) || !isfinite(v->valuedouble)) {
		*bad = true;
		return 0;
	}
	*has = true;
	return v->valuedouble;
}

static int calib_parse(struct calib_data *c, const char *text, const char *path,
		       struct errbuf *eb)
{
	cJSON *o = cJSON_Parse(text), *a;
	bool bad = false, has = false, dummy = false;
	double v;
	int rc = 0;

	if (!cJSON_IsObject(o)) {
		cJSON_Delete(o);
		return errbuf_set(eb, -EINVAL, "%s: not a JSON object", path);
	}
	v = jnum(o, "format", &has, &bad);
	if (!has || v != CALIB_FORMAT) {
		rc = errbuf_set(eb, -EINVAL, "%s: \"format\" must be %d", path, CALIB_FORMAT);
		goto out;
	}
	has = false;
	v = jnum(o, "version", &has, &bad);
	if (!has || v < 1 || v > 4e9 || v != floor(v)) {
		rc = errbuf_set(eb, -EINVAL, "%s: \"version\" must be an integer >= 1", path);
		goto out;
	}
	c->version = (uint32_t)v;
	c->time_unix = (int64_t)jnum(o, "time_unix", &dummy, &bad);
	v = jnum(o, "steps_per_rev", &c->has_spr, &bad);
	if (c->has_spr && (v < 16 || v > 1e8 || v != floor(v)))
		bad = true;
	c->steps_per_rev = (uint32_t)v;
	c->home_offset_deg = jnum(o, "home_offset_deg", &c->has_home, &bad);
	if (fabs(c->home_offset_deg) > 360)
		bad = true;
	c->mm_per_row = jnum(o, "mm_per_row", &c->has_scale, &bad);
	c->camera_height_mm = jnum(o, "camera_height_mm", &dummy, &bad);
	if (c->has_scale && !(c->mm_per_row > 0 && c->mm_per_row < 1000))
		bad = true;
	v = jnum(o, "exposure_us", &c->has_exposure, &bad);
	if (c->has_exposure && (v < 1 || v > 1e7))
		bad = true;
	c->exposure_us = (int)v;
	a = cJSON_GetObjectItemCaseSensitive(o, "wb_gains");
	if (a) {
		if (!cJSON_IsArray(a) || cJSON_GetArraySize(a) != 3)
			bad = true;
		for (int i = 0; i < 3 && !bad; i++) {
			cJSON *g = cJSON_GetArrayItem(a, i);

			if (!cJSON_IsNumber(g) || !(g->valuedouble > 0 && g->valuedouble < 16))
				bad = true;
			else
				c->wb[i] = g->valuedouble;
		}
		c->has_wb = !bad;
	}
	a = cJSON_GetObjectItemCaseSensitive(o, "flat_field");
	if (a) {
		int n = cJSON_IsArray(a) ? cJSON_GetArraySize(a) : -1;

		if (n < 1 || n > CALIB_FLAT_MAX)
			bad = true;
		for (int i = 0; i < n && !bad; i++) {
			cJSON *g = cJSON_GetArrayItem(a, i);

			if (!cJSON_IsNumber(g) || !(g->valuedouble > 0 && g->valuedouble < 16))
				bad = true;
			else
				c->flat[i] = (float)g->valuedouble;
		}
		c->flat_rows = bad ? 0 : (uint32_t)n;
	}
	if (bad)
		rc = errbuf_set(eb, -EINVAL, "%s: a value is missing its bounds or is not a number "
				"(steps_per_rev integer >= 16, |home_offset_deg| <= 360, mm_per_row > 0, "
				"exposure_us 1..1e7, gains 0..16, flat_field <= %d rows)",
				path, CALIB_FLAT_MAX);
out:
	cJSON_Delete(o);
	return rc;
}

int calib_load(struct station *st, struct errbuf *eb)
{
	struct calib_data *c = &st->calib;
	char dir[CONFIG_PATH_MAX + 32], path[CONFIG_PATH_MAX + 64];
	char *text = NULL;
	FILE *f;
	long n;
	int rc;

	memset(c, 0, sizeof(*c));
	c->loaded = true;
	calib_keep_cfg(st);
	if (calib_dir(st, dir, sizeof(dir)) < 0)
		return errbuf_set(eb, -ENAMETOOLONG, "calibration: storage path too long");
	snprintf(path, sizeof(path), "%s/%s", dir, CALIB_FILE);
	f = fopen(path, "r");
	if (!f) {
		if (errno == ENOENT) {
			log_info("calibration: none stored (%s): configured values", path);
			return 0;
		}
		return errbuf_set(eb, -errno, "%s: %s", path, strerror(errno));
	}
	if (fseek(f, 0, SEEK_END) != 0 || (n = ftell(f)) < 0 || n > CALIB_FILE_MAX ||
	    fseek(f, 0, SEEK_SET) != 0) {
		fclose(f);
		return errbuf_set(eb, -EINVAL, "%s: unreadable or larger than %d bytes", path,
				  CALIB_FILE_MAX);
	}
	text = malloc((size_t)n + 1);
	if (!text) {
		fclose(f);
		return errbuf_set(eb, -ENOMEM, "%s: out of memory", path);
	}
	if (fread(text, 1, (size_t)n, f) != (size_t)n) {
		free(text);
		fclose(f);
		return errbuf_set(eb, -EIO, "%s: short read", path);
	}
	fclose(f);
	text[n] = 0;
	rc = calib_parse(c, text, path, eb);
	free(text);
	if (rc < 0) {
		memset(c, 0, sizeof(*c));
		c->loaded = true;
		calib_keep_cfg(st);
		return rc;
	}
	calib_to_cfg(st);
	log_info("calibration: version %u loaded from %s", c->version, path);
	return 0;
}

static char *calib_json(const struct calib_data *c)
{
	cJSON *o = cJSON_CreateObject(), *a;
	char *s;

	if (!o)
		return NULL;
	cJSON_AddNumberToObject(o, "format", CALIB_FORMAT);
	cJSON_AddNumberToObject(o, "version", c->version);
	cJSON_AddNumberToObject(o, "time_unix", (double)c->time_unix);
	if (c->has_spr)
		cJSON_AddNumberToObject(o, "steps_per_rev", c->steps_per_rev);
	if (c->has_home)
		cJSON_AddNumberToObject(o, "home_offset_deg", c->home_offset_deg);
	if (c->has_scale) {
		cJSON_AddNumberToObject(o, "mm_per_row", c->mm_per_row);
		cJSON_AddNumberToObject(o, "camera_height_mm", c->camera_height_mm);
	}
	if (c->has_exposure)
		cJSON_AddNumberToObject(o, "exposure_us", c->exposure_us);
	if (c->has_wb) {
		a = cJSON_AddArrayToObject(o, "wb_gains");
		for (int i = 0; a && i < 3; i++)
			cJSON_AddItemToArray(a, cJSON_CreateNumber(c->wb[i]));
	}
	if (c->flat_rows) {
		a = cJSON_AddArrayToObject(o, "flat_field");
		for (uint32_t i = 0; a && i < c->flat_rows; i++)
			cJSON_AddItemToArray(a, cJSON_CreateNumber(round(c->flat[i] * 1e5) / 1e5));
	}
	s = cJSON_Print(o);
	cJSON_Delete(o);
	return s;
}

/* Replaces dir/name with text (common/atomic_file). */
static int calib_write_atomic(const char *dir, const char *name, const char *text,
			      struct errbuf *eb)
{
	char path[CONFIG_PATH_MAX + 96];
	int rc;

	snprintf(path, sizeof(path), "%s/%s", dir, name);
	rc = atomic_file_save(path, text, strlen(text), 0640);
	if (rc)
		return errbuf_set(eb, rc, "%s: %s: %s", path, atomic_file_step(), strerror(-rc));
	return 0;
}

int calib_save(struct station *st, struct errbuf *eb)
{
	struct calib_data *c = &st->calib;
	char dir[CONFIG_PATH_MAX + 32], name[64];
	char *text;
	int rc;

	if (calib_dir(st, dir, sizeof(dir)) < 0)
		return errbuf_set(eb, -ENAMETOOLONG, "calibration: storage path too long");
	if (mkdir(dir, 0750) == 0) {
		/* the new directory's own entry must survive a power cut too */
		rc = atomic_file_sync_dir_of(dir);
		if (rc)
			return errbuf_set(eb, rc, "%s: fsync of its parent: %s", dir, strerror(-rc));
	} else if (errno != EEXIST) {
		return errbuf_set(eb, -errno, "%s: %s", dir, strerror(errno));
	}
	c->version++;
	c->time_unix = time(NULL);
	text = calib_json(c);
	if (!text) {
		c->version--;
		return errbuf_set(eb, -ENOMEM, "calibration: out of memory");
	}
	snprintf(name, sizeof(name), "calibration-v%06u.json", c->version);
	rc = calib_write_atomic(dir, name, text, eb);
	if (rc == 0)
		rc = calib_write_atomic(dir, CALIB_FILE, text, eb);
	free(text);
	if (rc < 0) {
		c->version--;
		return rc;
	}
	calib_to_cfg(st);
	log_info("calibration: version %u stored in %s/%s", c->version, dir, CALIB_FILE);
	return 0;
}

void calib_apply_scan(const struct station *st, struct image *img, struct scan_meta *m)
{
	const struct calib_data *c = &st->calib;
	bool flat = c->flat_rows && img->height > 0 && (uint32_t)img->height == c->flat_rows;

	if (!c->version)
		return;
	m->calibration_version = c->version;
	if (c->has_scale) {
		m->mm_per_row = c->mm_per_row;
		m->camera.height_mm = c->camera_height_mm;
		m->row0_height_mm = c->camera_height_mm + m->rows / 2.0 * c->mm_per_row;
	}
	if ((!c->has_wb && !flat) || img->channels != 3)
		return;
	if (c->has_wb)
		memcpy(m->wb_gains, c->wb, sizeof(m->wb_gains));
	m->flat_field = flat;
	for (int y = 0; y < img->height; y++) {
		uint8_t *p = img->pixels + (size_t)y * img->width * 3;
		float g[3];

		for (int q = 0; q < 3; q++)
			g[q] = (float)(c->has_wb ? c->wb[q] : 1.0) * (flat ? c->flat[y] : 1.0f);
		for (int x = 0; x < img->width * 3; x++) {
			float v = p[x] * g[x % 3] + 0.5f;

			p[x] = v >= 255 ? 255 : (uint8_t)v;
		}
	}
}
