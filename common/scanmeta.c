/* scanmeta.c - scan metadata <-> JSON (cJSON), with every field validated
 * by one table so that parsing, serialising and checking agree. */
#include "common/scanmeta.h"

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

#include "common/image.h"

enum sm_type {
	SM_INT,		/* int */
	SM_U32,
	SM_I64,
	SM_U64,		/* up to 2^53: exact in a JSON number */
	SM_DBL,
	SM_STR,		/* printable ASCII, may be empty */
	SM_NAME,	/* non-empty [A-Za-z0-9_-] plus '.' (not leading) */
	SM_FOURCC,	/* 1..4 of [A-Z0-9 ] */
	SM_SHA,		/* 64 lowercase hex digits */
};

struct sm_field {
	const char *group;	/* NULL: top level; else "camera" / "motor" */
	const char *key;
	enum sm_type type;
	size_t off;
	size_t size;		/* buffer size of strings */
	double min, max;	/* inclusive range of numbers */
};

#define F(g, k, t, member, lo, hi) \
	{ g, k, t, offsetof(struct scan_meta, member), \
	  sizeof(((struct scan_meta *)0)->member), lo, hi }
#define SM_U32_MAX 4294967295.0
#define SM_U53_MAX 9007199254740992.0

static const struct sm_field sm_fields[] = {
	F(NULL, "format", SM_INT, format, SCANMETA_FORMAT, SCANMETA_FORMAT),
	F(NULL, "id", SM_NAME, id, 0, 0),
	F(NULL, "time_unix", SM_I64, time_unix, 0, 8589934592.0),
	F(NULL, "start_deg", SM_DBL, start_deg, -360, 360),
	F(NULL, "range_deg", SM_DBL, range_deg, 1e-6, 360),
	F(NULL, "columns", SM_U32, columns, 1, IMAGE_MAX_DIM),
	F(NULL, "rows", SM_U32, rows, 1, IMAGE_MAX_DIM),
	F(NULL, "columns_per_rev", SM_U32, columns_per_rev, 1, 1 << 24),
	F(NULL, "deg_per_column", SM_DBL, deg_per_column, 1e-6, 360),
	F(NULL, "row0_height_mm", SM_DBL, row0_height_mm, -1e5, 1e5),
	F(NULL, "mm_per_row", SM_DBL, mm_per_row, 1e-6, 1e4),
	F("camera", "device", SM_STR, camera.device, 0, 0),
	F("camera", "pixel_format", SM_FOURCC, camera.pixel_format, 0, 0),
	F("camera", "frame_width", SM_U32, camera.frame_width, 1, IMAGE_MAX_DIM),
	F("camera", "frame_height", SM_U32, camera.frame_height, 1, IMAGE_MAX_DIM),
	F("camera", "slit_x", SM_U32, camera.slit_x, 0, IMAGE_MAX_DIM - 1),
	F("camera", "slit_width", SM_U32, camera.slit_width, 1, IMAGE_MAX_DIM),
	F("camera", "exposure_us", SM_DBL, camera.exposure_us, 0, 1e7),
	F("camera", "focal_mm", SM_DBL, camera.focal_mm, 1e-3, 1e4),
	F("camera", "pixel_pitch_um", SM_DBL, camera.pixel_pitch_um, 1e-3, 1e3),
	F("camera", "height_mm", SM_DBL, camera.height_mm, -1e5, 1e5),
	F("camera", "radius_mm", SM_DBL, camera.radius_mm, 1e-3, 1e5),
	F("motor", "steps_per_rev", SM_U32, motor.steps_per_rev, 1, 1e9),
	F("motor", "home_offset_deg", SM_DBL, motor.home_offset_deg, -360, 360),
	F("motor", "max_speed_dps", SM_DBL, motor.max_speed_dps, 1e-6, 1e5),
	F("motor", "accel_dps2", SM_DBL, motor.accel_dps2, 1e-6, 1e7),
	F(NULL, "frames_captured", SM_U32, frames_captured, 0, SM_U32_MAX),
	F(NULL, "frames_dropped", SM_U32, frames_dropped, 0, SM_U32_MAX),
	F(NULL, "calibration_version", SM_U32, calibration_version, 0, SM_U32_MAX),
	F(NULL, "firmware_version", SM_STR, firmware_version, 0, 0),
	F(NULL, "board_id", SM_STR, board_id, 0, 0),
	F(NULL, "texture_file", SM_NAME, texture_file, 0, 0),
	F(NULL, "texture_bytes", SM_U64, texture_bytes, 0, SM_U53_MAX),
	F(NULL, "texture_sha256", SM_SHA, texture_sha256, 0, 0),
};
#define SM_NFIELDS (sizeof(sm_fields) / sizeof(sm_fields[0]))

/* "camera.focal_mm" or "id" into buf. */
static const char *sm_name(const struct sm_field *f, char *buf, size_t len)
{
	if (f->group)
		snprintf(buf, len, "%s.%s", f->group, f->key);
	else
		snprintf(buf, len, "%s", f->key);
	return buf;
}

static int sm_check_string(const struct sm_field *f, const char *s, struct errbuf *eb)
{
	char nm[40];
	size_t n = strlen(s);

	sm_name(f, nm, sizeof(nm));
	if (n >= f->size)
		return errbuf_set(eb, -EINVAL, "%s: string of %zu characters is too long (at most %zu)",
				  nm, n, f->size - 1);
	switch (f->type) {
	case SM_STR:
		for (size_t i = 0; i < n; i++)
			if ((unsigned char)s[i] < 0x20 || (unsigned char)s[i] > 0x7e)
				return errbuf_set(eb, -EINVAL, "%s: character %zu is not printable ASCII",
						  nm, i);
		return 0;
	case SM_NAME:
		if (n == 0)
			return errbuf_set(eb, -EINVAL, "%s: empty", nm);
		if (s[0] == '.')
			return errbuf_set(eb, -EINVAL, "%s: \"%s\" starts with '.'", nm, s);
		for (size_t i = 0; i < n; i++) {
			char c = s[i];

			if (!((c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') ||
			      c == '-' || c == '_' || (c == '.' && f->off != offsetof(struct scan_meta, id))))
				return errbuf_set(eb, -EINVAL, "%s: character %zu ('%c') not allowed "
						  "(only letters, digits, '-', '_'%s)", nm, i,
						  c >= 0x20 && c < 0x7f ? c : '?',
						  f->off == offsetof(struct scan_meta, id) ? "" : ", '.'");
		}
		return 0;
	case SM_FOURCC:
		if (n == 0 || n > 4)
			return errbuf_set(eb, -EINVAL, "%s: \"%s\" is not a fourcc (1..4 characters)", nm, s);
		for (size_t i = 0; i < n; i++)
			if (!((s[i] >= 'A' && s[i] <= 'Z') || (s[i] >= '0' && s[i] <= '9') || s[i] == ' '))
				return errbuf_set(eb, -EINVAL, "%s: \"%s\" is not a fourcc (A-Z, 0-9)", nm, s);
		return 0;
	case SM_SHA:
		if (n != 64)
			return errbuf_set(eb, -EINVAL, "%s: %zu characters, not 64 hex digits", nm, n);
		for (size_t i = 0; i < n; i++)
			if (!((s[i] >= '0' && s[i] <= '9') || (s[i] >= 'a' && s[i] <= 'f')))
				return errbuf_set(eb, -EINVAL, "%s: character %zu is not a lowercase hex digit",
						  nm, i);
		return 0;
	default:
		return 0;
	}
}

static int sm_check_number(const struct sm_field *f, double v, struct errbuf *eb)
{
	char nm[40];

	sm_name(f, nm, sizeof(nm));
	if (!isfinite(v))
		return errbuf_set(eb, -EINVAL, "%s: not a finite number", nm);
	if (f->type != SM_DBL && v != floor(v))
		return errbuf_set(eb, -EINVAL, "%s: %.17g is not an integer", nm, v);
	if (v < f->min || v > f->max)
		return errbuf_set(eb, -EINVAL, "%s: %.17g is out of range (%.17g..%.17g)",
				  nm, v, f->min, f->max);
	return 0;
}

static double sm_get_number(const struct sm_field *f, const struct scan_meta *m)
{
	const char *p = (const char *)m + f->off;

	switch (f->type) {
	case SM_INT: return *(const int *)p;
	case SM_U32: return *(const uint32_t *)p;
	case SM_I64: return (double)*(const int64_t *)p;
	case SM_U64: return (double)*(const uint64_t *)p;
	case SM_DBL: return *(const double *)p;
	default: return 0;
	}
}

/* Stores v (already checked to be in range and integral) into the field. */
static void sm_set_number(const struct sm_field *f, struct scan_meta *m, double v)
{
	char *p = (char *)m + f->off;

	switch (f->type) {
	case SM_INT: *(int *)p = (int)v; break;
	case SM_U32: *(uint32_t *)p = (uint32_t)v; break;
	case SM_I64: *(int64_t *)p = (int64_t)v; break;
	case SM_U64: *(uint64_t *)p = (uint64_t)v; break;
	case SM_DBL: *(double *)p = v == 0 ? 0.0 : v; break;	/* -0 prints as 0 */
	default: break;
	}
}

static int sm_is_string(enum sm_type t)
{
	return t == SM_STR || t == SM_NAME || t == SM_FOURCC || t == SM_SHA;
}

/* The rules between fields. */
static int sm_check_relations(const struct scan_meta *m, struct errbuf *eb)
{
	double tol;

	if (m->wb_gains[0] != 0 || m->wb_gains[1] != 0 || m->wb_gains[2] != 0)
		for (int i = 0; i < 3; i++)
			if (!(m->wb_gains[i] > 0 && m->wb_gains[i] <= 16))
				return errbuf_set(eb, -EINVAL, "calibration.wb_gains: %.17g is out of "
						  "range (0..16], or all 0 for none", m->wb_gains[i]);
	if (m->flat_field != 0 && m->flat_field != 1)
		return errbuf_set(eb, -EINVAL, "calibration.flat_field: not 0 or 1");
	if ((uint64_t)m->columns * m->rows > IMAGE_MAX_PIXELS)
		return errbuf_set(eb, -EINVAL, "columns: %u x rows %u exceed %llu pixels",
				  m->columns, m->rows, (unsigned long long)IMAGE_MAX_PIXELS);
	tol = 1e-6 * m->range_deg;
	if (fabs(m->columns * m->deg_per_column - m->range_deg) > tol)
		return errbuf_set(eb, -EINVAL, "deg_per_column: %u columns x %.17g deg = %.17g, "
				  "not range_deg %.17g", m->columns, m->deg_per_column,
				  m->columns * m->deg_per_column, m->range_deg);
	if (fabs(m->columns_per_rev * m->deg_per_column - 360.0) > 360e-6)
		return errbuf_set(eb, -EINVAL, "columns_per_rev: %u x deg_per_column %.17g is not 360",
				  m->columns_per_rev, m->deg_per_column);
	if ((uint64_t)m->camera.slit_x + m->camera.slit_width > m->camera.frame_width)
		return errbuf_set(eb, -EINVAL, "camera.slit_width: slit_x %u + slit_width %u exceed "
				  "frame_width %u", m->camera.slit_x, m->camera.slit_width,
				  m->camera.frame_width);
	return 0;
}

int scanmeta_validate(const struct scan_meta *m, struct errbuf *eb)
{
	for (size_t i = 0; i < SM_NFIELDS; i++) {
		const struct sm_field *f = &sm_fields[i];
		int rc;

		if (sm_is_string(f->type)) {
			const char *s = (const char *)m + f->off;

			if (!memchr(s, '\0', f->size)) {
				char nm[40];

				return errbuf_set(eb, -EINVAL, "%s: not NUL-terminated",
						  sm_name(f, nm, sizeof(nm)));
			}
			rc = sm_check_string(f, s, eb);
		} else {
			rc = sm_check_number(f, sm_get_number(f, m), eb);
		}
		if (rc)
			return rc;
	}
	return sm_check_relations(m, eb);
}

int scanmeta_to_json(const struct scan_meta *m, char **out)
{
	cJSON *root = cJSON_CreateObject(), *cam = cJSON_CreateObject(), *mot = cJSON_CreateObject();
	char when[32] = "";
	struct tm tm;
	time_t t = (time_t)m->time_unix;

	*out = NULL;
	if (!root || !cam || !mot)
		goto err;
	if (gmtime_r(&t, &tm))
		strftime(when, sizeof(when), "%Y-%m-%dT%H:%M:%SZ", &tm);
	for (size_t i = 0; i < SM_NFIELDS; i++) {
		const struct sm_field *f = &sm_fields[i];
		cJSON *obj = !f->group ? root : f->group[0] == 'c' ? cam : mot;
		const char *s = (const char *)m + f->off;
		cJSON *item;

		if (sm_is_string(f->type))
			item = cJSON_AddStringToObject(obj, f->key,
						       memchr(s, '\0', f->size) ? s : "");
		else
			item = cJSON_AddNumberToObject(obj, f->key, sm_get_number(f, m));
		if (!item)
			goto err;
		/* The derived, human-readable fields follow their sources. */
		if (f->off == offsetof(struct scan_meta, time_unix) &&
		    !cJSON_AddStringToObject(root, "time", when))
			goto err;
	}
	if (!cJSON_AddItemToObject(root, "camera", cam))
		goto err;
	cam = NULL;
	if (!cJSON_AddItemToObject(root, "motor", mot))
		goto err;
	mot = NULL;
	if (m->wb_gains[0] > 0 || m->flat_field) {
		cJSON *cal = cJSON_AddObjectToObject(root, "calibration");
		cJSON *g = cal ? cJSON_AddArrayToObject(cal, "wb_gains") : NULL;

		for (int i = 0; g && i < 3; i++)
			cJSON_AddItemToArray(g, cJSON_CreateNumber(m->wb_gains[i]));
		if (!g || !cJSON_AddBoolToObject(cal, "flat_field", m->flat_field != 0))
			goto err;
	}
	*out = cJSON_Print(root);
	cJSON_Delete(root);
	return *out ? 0 : -ENOMEM;
err:
	cJSON_Delete(root);
	cJSON_Delete(cam);
	cJSON_Delete(mot);
	return -ENOMEM;
}

/* The member `key` of obj, -EINVAL if absent or present twice. */
static int sm_member(const cJSON *obj, const char *key, const char *what, cJSON **item,
		     struct errbuf *eb)
{
	int n = 0;

	*item = NULL;
	for (cJSON *c = obj->child; c; c = c->next)
		if (c->string && strcmp(c->string, key) == 0) {
			if (!*item)
				*item = c;
			n++;
		}
	if (n == 0)
		return errbuf_set(eb, -EINVAL, "missing field %s", what);
	if (n > 1)
		return errbuf_set(eb, -EINVAL, "%s: duplicate field", what);
	return 0;
}

/* Line and column (1-based) of position p in s. */
static void sm_position(const char *s, const char *p, int *line, int *col)
{
	*line = 1;
	*col = 1;
	for (; s < p; s++) {
		if (*s == '\n') {
			(*line)++;
			*col = 1;
		} else {
			(*col)++;
		}
	}
}

int scanmeta_from_json(const char *json, size_t len, struct scan_meta *m, struct errbuf *eb)
{
	const char *end = NULL;
	cJSON *root, *cam, *mot;
	int rc;

	memset(m, 0, sizeof(*m));
	if (!json)
		return errbuf_set(eb, -EINVAL, "no JSON text");
	if (len > SCANMETA_JSON_MAX)
		return errbuf_set(eb, -EFBIG, "JSON of %zu bytes is larger than %d", len,
				  SCANMETA_JSON_MAX);
	if (memchr(json, '\0', len))
		return errbuf_set(eb, -EINVAL, "JSON text contains a NUL byte at offset %zu",
				  (size_t)((const char *)memchr(json, '\0', len) - json));
	root = cJSON_ParseWithLengthOpts(json, len, &end, 0);
	if (!root) {
		int line, col;
		const char *at = end && end >= json && end <= json + len ? end : json;

		sm_position(json, at, &line, &col);
		return errbuf_set(eb, -EINVAL, "JSON syntax error at line %d, column %d", line, col);
	}
	for (const char *p = end; p && p < json + len; p++)
		if (!(*p == ' ' || *p == '\t' || *p == '\n' || *p == '\r')) {
			int line, col;

			sm_position(json, p, &line, &col);
			rc = errbuf_set(eb, -EINVAL, "trailing text after the JSON object at line %d, "
					"column %d", line, col);
			goto out;
		}
	if (!cJSON_IsObject(root)) {
		rc = errbuf_set(eb, -EINVAL, "the metadata is not a JSON object");
		goto out;
	}
	if ((rc = sm_member(root, "camera", "camera", &cam, eb)) ||
	    (rc = sm_member(root, "motor", "motor", &mot, eb)))
		goto out;
	if (!cJSON_IsObject(cam) || !cJSON_IsObject(mot)) {
		rc = errbuf_set(eb, -EINVAL, "%s: not an object", cJSON_IsObject(cam) ? "motor" : "camera");
		goto out;
	}
	for (size_t i = 0; i < SM_NFIELDS; i++) {
		const struct sm_field *f = &sm_fields[i];
		cJSON *obj = !f->group ? root : f->group[0] == 'c' ? cam : mot;
		cJSON *item;
		char nm[40];

		sm_name(f, nm, sizeof(nm));
		if ((rc = sm_member(obj, f->key, nm, &item, eb)))
			goto out;
		if (sm_is_string(f->type)) {
			if (!cJSON_IsString(item) || !item->valuestring) {
				rc = errbuf_set(eb, -EINVAL, "%s: not a string", nm);
				goto out;
			}
			if ((rc = sm_check_string(f, item->valuestring, eb)))
				goto out;
			memcpy((char *)m + f->off, item->valuestring, strlen(item->valuestring) + 1);
		} else {
			if (!cJSON_IsNumber(item)) {
				rc = errbuf_set(eb, -EINVAL, "%s: not a number", nm);
				goto out;
			}
			if ((rc = sm_check_number(f, item->valuedouble, eb)))
				goto out;
			sm_set_number(f, m, item->valuedouble);
		}
	}
	{
		cJSON *t = cJSON_GetObjectItemCaseSensitive(root, "time");

		if (t && (!cJSON_IsString(t) || strlen(t->valuestring) >= 32)) {
			rc = errbuf_set(eb, -EINVAL, "time: not a date string of under 32 characters");
			goto out;
		}
	}
	{
		cJSON *cal = cJSON_GetObjectItemCaseSensitive(root, "calibration"), *g, *ff;

		if (cal) {
			g = cJSON_GetObjectItemCaseSensitive(cal, "wb_gains");
			ff = cJSON_GetObjectItemCaseSensitive(cal, "flat_field");
			if (!cJSON_IsObject(cal) || !cJSON_IsArray(g) || cJSON_GetArraySize(g) != 3 ||
			    !cJSON_IsBool(ff)) {
				rc = errbuf_set(eb, -EINVAL, "calibration: expected {\"wb_gains\": "
						"[r, g, b], \"flat_field\": true|false}");
				goto out;
			}
			for (int i = 0; i < 3; i++) {
				cJSON *v = cJSON_GetArrayItem(g, i);

				if (!cJSON_IsNumber(v)) {
					rc = errbuf_set(eb, -EINVAL, "calibration.wb_gains: not a number");
					goto out;
				}
				m->wb_gains[i] = v->valuedouble;
			}
			m->flat_field = cJSON_IsTrue(ff);
		}
	}
	rc = sm_check_relations(m, eb);
out:
	cJSON_Delete(root);
	if (rc)
		memset(m, 0, sizeof(*m));
	return rc;
}

int scanmeta_load(const char *path, struct scan_meta *m, struct errbuf *eb)
{
	struct errbuf inner = { "" };
	struct stat sb;
	char *buf;
	ssize_t got;
	int fd, rc;

	memset(m, 0, sizeof(*m));
	fd = open(path, O_RDONLY | O_CLOEXEC);
	if (fd < 0)
		return errbuf_set(eb, -errno, "%s: %s", path, strerror(errno));
	if (fstat(fd, &sb) != 0 || !S_ISREG(sb.st_mode)) {
		close(fd);
		return errbuf_set(eb, -EINVAL, "%s: not a regular file", path);
	}
	if (sb.st_size > SCANMETA_JSON_MAX) {
		close(fd);
		return errbuf_set(eb, -EFBIG, "%s: %lld bytes, larger than %d", path,
				  (long long)sb.st_size, SCANMETA_JSON_MAX);
	}
	buf = malloc((size_t)sb.st_size + 1);
	if (!buf) {
		close(fd);
		return errbuf_set(eb, -ENOMEM, "%s: out of memory", path);
	}
	got = read(fd, buf, (size_t)sb.st_size + 1);
	rc = got < 0 ? -errno : 0;
	close(fd);
	if (rc) {
		free(buf);
		return errbuf_set(eb, rc, "%s: %s", path, strerror(-rc));
	}
	if (got > sb.st_size) {
		free(buf);
		return errbuf_set(eb, -EFBIG, "%s: grew while being read", path);
	}
	rc = scanmeta_from_json(buf, (size_t)got, m, &inner);
	free(buf);
	if (rc)
		return errbuf_set(eb, rc, "%s: %s", path, inner.msg);
	return 0;
}

double scanmeta_column_deg(const struct scan_meta *m, double c)
{
	return m->start_deg + (c + 0.5) * m->deg_per_column;
}

double scanmeta_row_mm(const struct scan_meta *m, double r)
{
	return m->row0_height_mm - (r + 0.5) * m->mm_per_row;
}

int scanmeta_check_id(const char *id, struct errbuf *eb)
{
	size_t n = id ? strlen(id) : 0;

	if (n == 0)
		return errbuf_set(eb, -EINVAL, "scan id is empty");
	if (n >= SCANMETA_ID_MAX)
		return errbuf_set(eb, -EINVAL, "scan id \"%.20s...\" has %zu characters, at most %d",
				  id, n, SCANMETA_ID_MAX - 1);
	for (size_t i = 0; i < n; i++) {
		char c = id[i];

		if (!((c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') ||
		      c == '-' || c == '_'))
			return errbuf_set(eb, -EINVAL, "scan id \"%s\": character %zu ('%c') not "
					  "allowed (only A-Z a-z 0-9 - _)", id, i + 1,
					  c >= 0x20 && c < 0x7f ? c : '?');
	}
	return 0;
}
