/* config.c - the table of station.conf keys, its loader and key access. */
#include "firmware/config.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>

#include "firmware/inifile.h"

enum config_type { CT_INT, CT_DBL, CT_STR, CT_BOOL };

struct config_key {
	const char *section;
	const char *name;
	enum config_type type;
	size_t off;
	size_t size;		/* CT_STR: buffer size */
	double min, max;	/* CT_INT, CT_DBL bounds (inclusive) */
	const char *defval;
	const char *const *choices;	/* CT_STR: allowed values, or NULL */
	const char *station_only;	/* why the host may not set it, or NULL */
	bool live;		/* the running station uses a new value at once */
};

#define OFF(field) offsetof(struct station_config, field)
#define SZ(field) sizeof(((struct station_config *)0)->field)
#define KINT(s, n, f, lo, hi, d) { s, n, CT_INT, OFF(f), 0, lo, hi, d, NULL, NULL, false }
#define KDBL(s, n, f, lo, hi, d) { s, n, CT_DBL, OFF(f), 0, lo, hi, d, NULL, NULL, false }
#define KSTR(s, n, f, d, ch) { s, n, CT_STR, OFF(f), SZ(f), 0, 0, d, ch, NULL, false }
#define KBOOL(s, n, f, d) { s, n, CT_BOOL, OFF(f), 0, 0, 1, d, NULL, NULL, false }
/* Station-only keys (PROTOCOL.md, CONFIG_SET): the host may read them but
 * only station.conf at the station sets them. why completes "it ...". */
#define KINT_SO(s, n, f, lo, hi, d, why) { s, n, CT_INT, OFF(f), 0, lo, hi, d, NULL, why, false }
#define KDBL_SO(s, n, f, lo, hi, d, why) { s, n, CT_DBL, OFF(f), 0, lo, hi, d, NULL, why, false }
#define KSTR_SO(s, n, f, d, why) { s, n, CT_STR, OFF(f), SZ(f), 0, 0, d, NULL, why, false }
#define KBOOL_SO(s, n, f, d, why) { s, n, CT_BOOL, OFF(f), 0, 0, 1, d, NULL, why, false }
/* Live keys: a value the host sets is in force at once (read where it is
 * used, or applied by the daemon: stationd's station_config_live); every
 * other key is read when the daemon starts and applies at its restart. */
#define KINT_L(s, n, f, lo, hi, d) { s, n, CT_INT, OFF(f), 0, lo, hi, d, NULL, NULL, true }
#define KDBL_L(s, n, f, lo, hi, d) { s, n, CT_DBL, OFF(f), 0, lo, hi, d, NULL, NULL, true }
#define KSTR_L(s, n, f, d, ch) { s, n, CT_STR, OFF(f), SZ(f), 0, 0, d, ch, NULL, true }

#define WHY_SAFETY "governs the arm's safety around the subject"
#define WHY_MOTION "bounds how fast the arm moves around the subject's head"
#define WHY_DEVICE "names a device or path: a wrong value leaves the station unreachable or broken"

static const char *const pixfmt_choices[] = { "RGB3", "YUYV", NULL };
static const char *const level_choices[] = { "error", "warn", "info", "debug", NULL };

static const struct config_key config_keys[] = {
	KSTR_SO("board", "pinmap", board.pinmap, "/usr/share/scanstation/boards/rpi4.conf", WHY_DEVICE),
	KSTR("board", "id", board.id, "rpi4-station", NULL),
	KINT("motor", "full_steps_per_rev", motor.full_steps_per_rev, 4, 100000, "200"),
	KINT("motor", "microsteps", motor.microsteps, 1, 256, "16"),
	KDBL("motor", "gear_ratio", motor.gear_ratio, 0.01, 1000, "1.0"),
	KDBL_SO("motor", "max_speed_dps", motor.max_speed_dps, 0.1, 720, "30.0", WHY_MOTION),
	KDBL_SO("motor", "accel_dps2", motor.accel_dps2, 0.1, 10000, "60.0", WHY_MOTION),
	KDBL_SO("motor", "home_speed_dps", motor.home_speed_dps, 0.1, 720, "10.0", WHY_MOTION),
	KDBL_L("motor", "home_offset_deg", motor.home_offset_deg, -360, 360, "0.0"),
	KDBL_SO("motor", "stall_tolerance_deg", motor.stall_tolerance_deg, 0.01, 45, "2.0",
		WHY_SAFETY),
	KINT_L("motor", "debounce_ms", motor.debounce_ms, 0, 100, "2"),
	KBOOL("motor", "home_on_boot", motor.home_on_boot, "yes"),
	KSTR_SO("camera", "device", camera.device, "/dev/video0", WHY_DEVICE),
	KSTR("camera", "pixel_format", camera.pixel_format, "RGB3", pixfmt_choices),
	KINT("camera", "width", camera.width, 1, 8192, "640"),
	KINT("camera", "height", camera.height, 1, 8192, "480"),
	KINT("camera", "slit_x", camera.slit_x, 0, 8191, "319"),
	KINT("camera", "slit_width", camera.slit_width, 1, 64, "2"),
	KINT_L("camera", "exposure_us", camera.exposure_us, 1, 10000000, "2000"),
	KINT("camera", "buffers", camera.buffers, 4, 32, "4"),
	KDBL_L("camera", "focal_mm", camera.focal_mm, 0.1, 1000, "4.0"),
	KDBL_L("camera", "pixel_pitch_um", camera.pixel_pitch_um, 0.1, 100, "3.0"),
	KDBL_L("camera", "height_mm", camera.height_mm, 0, 5000, "1200.0"),
	KDBL_L("camera", "radius_mm", camera.radius_mm, 1, 5000, "500.0"),
	KINT_L("scan", "columns_per_rev", scan.columns_per_rev, 16, 65536, "2048"),
	KINT_L("scan", "default_range_deg", scan.default_range_deg, 180, 360, "360"),
	KSTR_SO("storage", "dir", storage.dir, "/var/lib/scanstation/scans", WHY_DEVICE),
	KINT("storage", "limit_mb", storage.limit_mb, 1, 10000000, "4096"),
	KSTR_SO("link", "device", link.device, "/dev/ttyGS0", WHY_DEVICE),
	KINT("link", "baud", link.baud, 1200, 4000000, "921600"),
	KBOOL_SO("safety", "allow_remote_start", safety.allow_remote_start, "no", WHY_SAFETY),
	KINT_SO("safety", "confirm_timeout_s", safety.confirm_timeout_s, 1, 3600, "30", WHY_SAFETY),
	KSTR_L("log", "level", log.level, "info", level_choices),
};

#define NKEYS (sizeof(config_keys) / sizeof(config_keys[0]))

static const struct config_key *config_find(const char *section, const char *name)
{
	for (size_t i = 0; i < NKEYS; i++)
		if (strcmp(config_keys[i].section, section) == 0 &&
		    strcmp(config_keys[i].name, name) == 0)
			return &config_keys[i];
	return NULL;
}

static int config_section_known(const char *section)
{
	for (size_t i = 0; i < NKEYS; i++)
		if (strcmp(config_keys[i].section, section) == 0)
			return 1;
	return 0;
}

/* Parses text into the key's field; eb gets "section.key: problem". */
static int config_apply(struct station_config *cfg, const struct config_key *k,
			const char *text, struct errbuf *eb)
{
	char *field = (char *)cfg + k->off;
	long l;
	double d;
	int b;

	switch (k->type) {
	case CT_INT:
		if (inifile_long(text, &l) < 0)
			return errbuf_set(eb, -EINVAL, "%s.%s: '%s' is not an integer",
					  k->section, k->name, text);
		if (l < k->min || l > k->max)
			return errbuf_set(eb, -EINVAL, "%s.%s: %ld is out of range [%.0f, %.0f]",
					  k->section, k->name, l, k->min, k->max);
		*(int *)field = (int)l;
		return 0;
	case CT_DBL:
		if (inifile_double(text, &d) < 0)
			return errbuf_set(eb, -EINVAL, "%s.%s: '%s' is not a number",
					  k->section, k->name, text);
		if (d < k->min || d > k->max)
			return errbuf_set(eb, -EINVAL, "%s.%s: %g is out of range [%g, %g]",
					  k->section, k->name, d, k->min, k->max);
		*(double *)field = d;
		return 0;
	case CT_BOOL:
		if (inifile_bool(text, &b) < 0)
			return errbuf_set(eb, -EINVAL, "%s.%s: '%s' is not yes or no",
					  k->section, k->name, text);
		*(bool *)field = b;
		return 0;
	case CT_STR:
		if (k->choices) {
			const char *const *c;
			char list[128] = "";

			for (c = k->choices; *c; c++)
				if (strcmp(*c, text) == 0)
					break;
			if (!*c) {
				for (c = k->choices; *c; c++)
					snprintf(list + strlen(list), sizeof(list) - strlen(list),
						 "%s%s", c == k->choices ? "" : ", ", *c);
				return errbuf_set(eb, -EINVAL, "%s.%s: '%s' is not one of %s",
						  k->section, k->name, text, list);
			}
		}
		if (!text[0])
			return errbuf_set(eb, -EINVAL, "%s.%s: empty value", k->section, k->name);
		if (strlen(text) >= k->size)
			return errbuf_set(eb, -EINVAL, "%s.%s: value longer than %zu characters",
					  k->section, k->name, k->size - 1);
		memcpy(field, text, strlen(text) + 1);
		return 0;
	}
	return -EINVAL;
}

void config_defaults(struct station_config *cfg)
{
	memset(cfg, 0, sizeof(*cfg));
	for (size_t i = 0; i < NKEYS; i++)
		config_apply(cfg, &config_keys[i], config_keys[i].defval, NULL);
}

double config_steps_per_rev(const struct station_config *cfg)
{
	return (double)cfg->motor.full_steps_per_rev * cfg->motor.microsteps *
	       cfg->motor.gear_ratio;
}

double config_steps_per_deg(const struct station_config *cfg)
{
	return config_steps_per_rev(cfg) / 360.0;
}

int config_check(const struct station_config *cfg, struct errbuf *eb)
{
	int m = cfg->motor.microsteps;
	double rate = cfg->motor.max_speed_dps * config_steps_per_deg(cfg);

	if (m & (m - 1))
		return errbuf_set(eb, -EINVAL, "motor.microsteps: %d is not a power of two", m);
	if (config_steps_per_rev(cfg) < 16)
		return errbuf_set(eb, -EINVAL, "motor: %.1f steps per arm revolution is too few "
				  "(full_steps_per_rev x microsteps x gear_ratio >= 16)",
				  config_steps_per_rev(cfg));
	if (rate > CONFIG_MAX_STEP_RATE)
		return errbuf_set(eb, -EINVAL, "motor.max_speed_dps: %g deg/s is %.0f steps/s, "
				  "above the limit of %.0f", cfg->motor.max_speed_dps, rate,
				  CONFIG_MAX_STEP_RATE);
	if (cfg->motor.home_speed_dps > cfg->motor.max_speed_dps)
		return errbuf_set(eb, -EINVAL, "motor.home_speed_dps: %g exceeds max_speed_dps %g",
				  cfg->motor.home_speed_dps, cfg->motor.max_speed_dps);
	if (cfg->camera.slit_x + cfg->camera.slit_width > cfg->camera.width)
		return errbuf_set(eb, -EINVAL, "camera.slit_x: columns %d..%d lie outside the "
				  "frame width %d", cfg->camera.slit_x,
				  cfg->camera.slit_x + cfg->camera.slit_width - 1, cfg->camera.width);
	if (strcmp(cfg->camera.pixel_format, "YUYV") == 0 && cfg->camera.width % 2)
		return errbuf_set(eb, -EINVAL, "camera.width: YUYV needs an even width, not %d",
				  cfg->camera.width);
	if (cfg->scan.default_range_deg != 180 && cfg->scan.default_range_deg != 360)
		return errbuf_set(eb, -EINVAL, "scan.default_range_deg: %d is neither 180 nor 360",
				  cfg->scan.default_range_deg);
	return 0;
}

struct config_load_ctx {
	struct station_config *cfg;
	int seen[NKEYS];	/* line of each key's first occurrence */
};

static int config_key_cb(void *user, const char *section, const char *name,
			 const char *value, int line, struct errbuf *eb)
{
	struct config_load_ctx *c = user;
	const struct config_key *k;

	if (!config_section_known(section))
		return errbuf_set(eb, -EINVAL, "unknown section [%s]", section);
	k = config_find(section, name);
	if (!k)
		return errbuf_set(eb, -EINVAL, "unknown key '%s' in [%s]", name, section);
	if (c->seen[k - config_keys])
		return errbuf_set(eb, -EINVAL, "%s.%s given twice (first on line %d)",
				  section, name, c->seen[k - config_keys]);
	c->seen[k - config_keys] = line;
	return config_apply(c->cfg, k, value, eb);
}

int config_load(const char *path, struct station_config *cfg, struct errbuf *eb)
{
	struct config_load_ctx c = { .cfg = cfg };
	struct station_config tmp = *cfg;
	struct errbuf local;
	int rc;

	c.cfg = &tmp;
	rc = inifile_parse(path, config_key_cb, &c, eb);
	if (rc < 0)
		return rc;
	rc = config_check(&tmp, &local);
	if (rc < 0) {
		/* Name the line of the first key the message is about. */
		int line = 0;
		char sec[16], key[32];

		if (sscanf(local.msg, "%15[a-z].%31[a-z_]", sec, key) == 2) {
			const struct config_key *k = config_find(sec, key);

			if (k)
				line = c.seen[k - config_keys];
		}
		if (line)
			return errbuf_set(eb, rc, "%s:%d: %s", path, line, local.msg);
		return errbuf_set(eb, rc, "%s: %s", path, local.msg);
	}
	*cfg = tmp;
	return 0;
}

static const struct config_key *config_find_dotted(const char *key)
{
	char sec[32];
	const char *dot = strchr(key, '.');

	if (!dot || (size_t)(dot - key) >= sizeof(sec))
		return NULL;
	memcpy(sec, key, dot - key);
	sec[dot - key] = 0;
	return config_find(sec, dot + 1);
}

int config_set(struct station_config *cfg, const char *key, const char *value,
	       struct errbuf *eb)
{
	const struct config_key *k = config_find_dotted(key);
	struct station_config tmp = *cfg;
	int rc;

	if (!k)
		return errbuf_set(eb, -ENOENT, "unknown configuration key '%s'", key);
	rc = config_apply(&tmp, k, value, eb);
	if (rc < 0)
		return rc;
	rc = config_check(&tmp, eb);
	if (rc < 0)
		return rc;
	*cfg = tmp;
	return 0;
}

static void config_format(const struct station_config *cfg, const struct config_key *k,
			  char *buf, size_t len)
{
	const char *field = (const char *)cfg + k->off;

	switch (k->type) {
	case CT_INT: snprintf(buf, len, "%d", *(const int *)field); break;
	case CT_DBL: snprintf(buf, len, "%g", *(const double *)field); break;
	case CT_BOOL: snprintf(buf, len, "%s", *(const bool *)field ? "yes" : "no"); break;
	case CT_STR: snprintf(buf, len, "%s", field); break;
	}
}

int config_get(const struct station_config *cfg, const char *key, char *buf, size_t len)
{
	const struct config_key *k = config_find_dotted(key);

	if (!k)
		return -ENOENT;
	config_format(cfg, k, buf, len);
	return 0;
}

int config_dump(const struct station_config *cfg, char *buf, size_t len)
{
	size_t used = 0;
	char val[CONFIG_PATH_MAX];

	for (size_t i = 0; i < NKEYS; i++) {
		int n;

		config_format(cfg, &config_keys[i], val, sizeof(val));
		n = snprintf(buf + used, len - used, "%s.%s=%s\n", config_keys[i].section,
			     config_keys[i].name, val);
		if (n < 0 || (size_t)n >= len - used)
			return -ENOSPC;
		used += n;
	}
	return (int)used;
}

int config_set_remote(struct station_config *cfg, const char *key, const char *value,
		      struct errbuf *eb)
{
	const struct config_key *k = config_find_dotted(key);

	if (!k)
		return errbuf_set(eb, -ENOENT, "unknown configuration key '%s'", key);
	if (k->station_only)
		return errbuf_set(eb, -EACCES, "%s is station-only: it %s; the host cannot "
				  "change it", key, k->station_only);
	return config_set(cfg, key, value, eb);
}

bool config_station_only(const char *key)
{
	const struct config_key *k = config_find_dotted(key);

	return k && k->station_only;
}

int config_station_only_list(char *buf, size_t len)
{
	size_t used = 0;

	if (len)
		buf[0] = 0;
	for (size_t i = 0; i < NKEYS; i++) {
		int n;

		if (!config_keys[i].station_only)
			continue;
		n = snprintf(buf + used, len - used, "%s%s.%s", used ? " " : "",
			     config_keys[i].section, config_keys[i].name);
		if (n < 0 || (size_t)n >= len - used)
			return -ENOSPC;
		used += (size_t)n;
	}
	return (int)used;
}

bool config_live(const char *key)
{
	const struct config_key *k = config_find_dotted(key);

	return k && k->live;
}

static size_t config_field_size(const struct config_key *k)
{
	switch (k->type) {
	case CT_INT: return sizeof(int);
	case CT_DBL: return sizeof(double);
	case CT_BOOL: return sizeof(bool);
	case CT_STR: return k->size;
	}
	return 0;
}

void config_view(struct station_config *view, const struct station_config *running,
		 const struct station_config *next)
{
	*view = *running;
	for (size_t i = 0; i < NKEYS; i++)
		if (!config_keys[i].live)
			memcpy((char *)view + config_keys[i].off,
			       (const char *)next + config_keys[i].off,
			       config_field_size(&config_keys[i]));
}

int config_restart_dump(const struct station_config *running, char *buf, size_t len)
{
	size_t used = 0;
	char val[CONFIG_PATH_MAX];

	if (len)
		buf[0] = 0;
	for (size_t i = 0; i < NKEYS; i++) {
		int n;

		if (config_keys[i].live || config_keys[i].station_only)
			continue;
		config_format(running, &config_keys[i], val, sizeof(val));
		n = snprintf(buf + used, len - used, "%s.%s=%s\n", config_keys[i].section,
			     config_keys[i].name, val);
		if (n < 0 || (size_t)n >= len - used)
			return -ENOSPC;
		used += (size_t)n;
	}
	return (int)used;
}
