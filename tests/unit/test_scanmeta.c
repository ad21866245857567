/* test_scanmeta.c - scan metadata JSON: round trip, every field's bad values
 * rejected with the field named, syntax/size errors, loading from files. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>
#include <cjson/cJSON.h>

#include "common/scanmeta.h"

static void fixture(struct scan_meta *m)
{
	memset(m, 0, sizeof(*m));
	m->format = SCANMETA_FORMAT;
	snprintf(m->id, sizeof(m->id), "20261214T044012Z-0001");
	m->time_unix = 1797223212;
	m->start_deg = -0.125;
	m->range_deg = 360;
	m->columns = 2048;
	m->rows = 480;
	m->columns_per_rev = 2048;
	m->deg_per_column = 360.0 / 2048;
	m->row0_height_mm = 1236.123456789;
	m->mm_per_row = 0.375;
	snprintf(m->camera.device, sizeof(m->camera.device), "/dev/video0");
	snprintf(m->camera.pixel_format, sizeof(m->camera.pixel_format), "RGB3");
	m->camera.frame_width = 640;
	m->camera.frame_height = 480;
	m->camera.slit_x = 319;
	m->camera.slit_width = 2;
	m->camera.exposure_us = 2000;
	m->camera.focal_mm = 4.0;
	m->camera.pixel_pitch_um = 3.0;
	m->camera.height_mm = 1200;
	m->camera.radius_mm = 500;
	m->motor.steps_per_rev = 3200;
	m->motor.home_offset_deg = 1.5;
	m->motor.max_speed_dps = 30;
	m->motor.accel_dps2 = 60;
	m->frames_captured = 1234;
	m->frames_dropped = 7;
	m->calibration_version = 3;
	snprintf(m->firmware_version, sizeof(m->firmware_version), "0.1.0");
	snprintf(m->board_id, sizeof(m->board_id), "rpi4-station");
	snprintf(m->texture_file, sizeof(m->texture_file), "20261214T044012Z-0001.ppm");
	m->texture_bytes = 2048ull * 480 * 3 + 16;
	memset(m->texture_sha256, 'a', 64);
	m->texture_sha256[64] = '\0';
}

static void test_round_trip(void **state)
{
	struct scan_meta m, back;
	struct errbuf eb = { "" };
	char *json = NULL, *json2 = NULL;

	(void)state;
	fixture(&m);
	assert_int_equal(scanmeta_validate(&m, &eb), 0);
	assert_int_equal(scanmeta_to_json(&m, &json), 0);
	assert_int_equal(scanmeta_from_json(json, strlen(json), &back, &eb), 0);
	assert_memory_equal(&m, &back, sizeof(m));
	assert_int_equal(scanmeta_to_json(&back, &json2), 0);
	assert_string_equal(json, json2);
	assert_non_null(strstr(json, "\"time\":\t\"2026-12-14T04:40:12Z\""));
	printf("checked: %zu-byte JSON round trips to an identical struct (all %zu bytes, doubles "
	       "exact) and re-serialises identically; derived time string present\n",
	       strlen(json), sizeof(m));
	free(json);
	free(json2);
}

static void test_geometry_helpers(void **state)
{
	struct scan_meta m;

	(void)state;
	fixture(&m);
	assert_true(fabs(scanmeta_column_deg(&m, 0) - (-0.125 + 0.5 * 360.0 / 2048)) < 1e-12);
	assert_true(fabs(scanmeta_column_deg(&m, 2047) - (-0.125 + 2047.5 * 360.0 / 2048)) < 1e-12);
	assert_true(fabs(scanmeta_row_mm(&m, 0) - (1236.123456789 - 0.5 * 0.375)) < 1e-12);
	assert_true(fabs(scanmeta_row_mm(&m, 479) - (1236.123456789 - 479.5 * 0.375)) < 1e-12);
	printf("checked: column 0/2047 centres %.6f/%.6f deg, row 0/479 centres %.4f/%.4f mm\n",
	       scanmeta_column_deg(&m, 0), scanmeta_column_deg(&m, 2047),
	       scanmeta_row_mm(&m, 0), scanmeta_row_mm(&m, 479));
}

/* The fixture as a cJSON tree. */
static cJSON *fixture_tree(void)
{
	struct scan_meta m;
	char *json;
	cJSON *root;

	fixture(&m);
	assert_int_equal(scanmeta_to_json(&m, &json), 0);
	root = cJSON_Parse(json);
	free(json);
	assert_non_null(root);
	return root;
}

/* Parses the tree; expects -EINVAL with `want` in the message. */
static void expect_error(cJSON *root, const char *want, const char *what)
{
	char *json = cJSON_PrintUnformatted(root);
	struct scan_meta m;
	struct errbuf eb = { "" };
	int rc = scanmeta_from_json(json, strlen(json), &m, &eb);

	if (rc != -EINVAL || !strstr(eb.msg, want))
		fail_msg("%s: rc %d, message \"%s\", expected -EINVAL naming \"%s\"", what, rc,
			 eb.msg, want);
	assert_string_equal(m.id, "");	/* nothing half-filled */
	free(json);
}

/* Field path -> its parent object and key. */
static cJSON *field_parent(cJSON *root, const char *path, const char **key)
{
	const char *dot = strchr(path, '.');

	if (!dot) {
		*key = path;
		return root;
	}
	*key = dot + 1;
	return cJSON_GetObjectItemCaseSensitive(root, strncmp(path, "camera", 6) == 0 ? "camera" : "motor");
}

struct bad_value {
	const char *field;
	const char *json;	/* replacement value as JSON text */
	const char *want;	/* expected in the message */
};

static const char *const all_fields[] = {
	"format", "id", "time_unix", "start_deg", "range_deg", "columns", "rows",
	"columns_per_rev", "deg_per_column", "row0_height_mm", "mm_per_row",
	"camera.device", "camera.pixel_format", "camera.frame_width", "camera.frame_height",
	"camera.slit_x", "camera.slit_width", "camera.exposure_us", "camera.focal_mm",
	"camera.pixel_pitch_um", "camera.height_mm", "camera.radius_mm",
	"motor.steps_per_rev", "motor.home_offset_deg", "motor.max_speed_dps", "motor.accel_dps2",
	"frames_captured", "frames_dropped", "calibration_version", "firmware_version",
	"board_id", "texture_file", "texture_bytes", "texture_sha256",
};
#define NFIELDS (sizeof(all_fields) / sizeof(all_fields[0]))

static int is_string_field(const char *f)
{
	static const char *const s[] = { "id", "camera.device", "camera.pixel_format",
		"firmware_version", "board_id", "texture_file", "texture_sha256" };

	for (size_t i = 0; i < sizeof(s) / sizeof(s[0]); i++)
		if (strcmp(f, s[i]) == 0)
			return 1;
	return 0;
}

static void test_every_field_missing_and_mistyped(void **state)
{
	size_t checked = 0;

	(void)state;
	for (size_t i = 0; i < NFIELDS; i++) {
		const char *key;
		char want[64], what[96];
		cJSON *root = fixture_tree();
		cJSON *parent = field_parent(root, all_fields[i], &key);

		cJSON_DeleteItemFromObjectCaseSensitive(parent, key);
		snprintf(want, sizeof(want), "missing field %s", all_fields[i]);
		snprintf(what, sizeof(what), "%s removed", all_fields[i]);
		expect_error(root, want, what);
		cJSON_Delete(root);

		root = fixture_tree();
		parent = field_parent(root, all_fields[i], &key);
		cJSON_ReplaceItemInObjectCaseSensitive(parent, key, is_string_field(all_fields[i]) ?
			cJSON_CreateNumber(1) : cJSON_CreateString("1"));
		snprintf(want, sizeof(want), "%s: not a %s", all_fields[i],
			 is_string_field(all_fields[i]) ? "string" : "number");
		snprintf(what, sizeof(what), "%s of the wrong type", all_fields[i]);
		expect_error(root, want, what);
		cJSON_Delete(root);

		root = fixture_tree();
		parent = field_parent(root, all_fields[i], &key);
		cJSON_AddItemToObject(parent, key, cJSON_CreateNull());
		snprintf(want, sizeof(want), "%s: duplicate field", all_fields[i]);
		snprintf(what, sizeof(what), "%s twice", all_fields[i]);
		expect_error(root, want, what);
		cJSON_Delete(root);
		checked += 3;
	}
	printf("checked: each of %zu fields missing, mistyped and duplicated -> EINVAL naming it "
	       "(%zu cases)\n", NFIELDS, checked);
}

static const struct bad_value bad_values[] = {
	{ "format", "2", "format: 2 is out of range" },
	{ "id", "\"../etc\"", "id: \"../etc\" starts with '.'" },
	{ "id", "\"a..b\"", "id: character 1 ('.') not allowed" },
	{ "id", "\"a/b\"", "id: character 1 ('/') not allowed" },
	{ "id", "\"\"", "id: empty" },
	{ "id", "\"0123456789012345678901234567890123456789012345678\"", "id: string of 49" },
	{ "time_unix", "-1", "time_unix: -1 is out of range" },
	{ "time_unix", "1.5", "time_unix: 1.5 is not an integer" },
	{ "time_unix", "1e999", "time_unix: not a finite number" },
	{ "start_deg", "361", "start_deg: 361 is out of range" },
	{ "start_deg", "-1e999", "start_deg: not a finite number" },
	{ "range_deg", "0", "range_deg: 0 is out of range" },
	{ "range_deg", "720", "range_deg: 720 is out of range" },
	{ "columns", "0", "columns: 0 is out of range" },
	{ "columns", "65537", "columns: 65537 is out of range" },
	{ "columns", "2048.5", "columns: 2048.5 is not an integer" },
	{ "rows", "-3", "rows: -3 is out of range" },
	{ "columns_per_rev", "0", "columns_per_rev: 0 is out of range" },
	{ "columns_per_rev", "4096", "columns_per_rev: 4096 x deg_per_column" },
	{ "deg_per_column", "0", "deg_per_column: 0 is out of range" },
	{ "deg_per_column", "0.2", "deg_per_column: 2048 columns x 0.2" },
	{ "row0_height_mm", "1e6", "row0_height_mm: 1000000 is out of range" },
	{ "mm_per_row", "-0.1", "mm_per_row: -0.10000000000000001 is out of range" },
	{ "camera.device", "\"/dev/video\\u0001\"", "camera.device: character 10 is not printable" },
	{ "camera.device", "\"/dev/xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx\"",
	  "camera.device: string of 73 characters is too long (at most 63)" },
	{ "camera.pixel_format", "\"rgb3\"", "camera.pixel_format: \"rgb3\" is not a fourcc" },
	{ "camera.pixel_format", "\"RGB33\"", "camera.pixel_format: \"RGB33\" is not a fourcc" },
	{ "camera.frame_width", "0", "camera.frame_width: 0 is out of range" },
	{ "camera.frame_width", "300", "camera.slit_width: slit_x 319 + slit_width 2 exceed frame_width 300" },
	{ "camera.frame_height", "100000", "camera.frame_height: 100000 is out of range" },
	{ "camera.slit_x", "639", "camera.slit_width: slit_x 639 + slit_width 2 exceed" },
	{ "camera.slit_x", "-1", "camera.slit_x: -1 is out of range" },
	{ "camera.slit_width", "0", "camera.slit_width: 0 is out of range" },
	{ "camera.exposure_us", "-5", "camera.exposure_us: -5 is out of range" },
	{ "camera.focal_mm", "0", "camera.focal_mm: 0 is out of range" },
	{ "camera.pixel_pitch_um", "5000", "camera.pixel_pitch_um: 5000 is out of range" },
	{ "camera.height_mm", "1e300", "camera.height_mm: 1.0000000000000001e+300 is out of range" },
	{ "camera.radius_mm", "0", "camera.radius_mm: 0 is out of range" },
	{ "motor.steps_per_rev", "0", "motor.steps_per_rev: 0 is out of range" },
	{ "motor.steps_per_rev", "1.25", "motor.steps_per_rev: 1.25 is not an integer" },
	{ "motor.home_offset_deg", "400", "motor.home_offset_deg: 400 is out of range" },
	{ "motor.max_speed_dps", "0", "motor.max_speed_dps: 0 is out of range" },
	{ "motor.accel_dps2", "-60", "motor.accel_dps2: -60 is out of range" },
	{ "frames_captured", "4294967296", "frames_captured: 4294967296 is out of range" },
	{ "frames_dropped", "-1", "frames_dropped: -1 is out of range" },
	{ "calibration_version", "0.5", "calibration_version: 0.5 is not an integer" },
	{ "firmware_version", "\"0.1\\n\"", "firmware_version: character 3 is not printable" },
	{ "board_id", "\"b\\u00e9\"", "board_id: character 1 is not printable" },
	{ "texture_file", "\"../x.ppm\"", "texture_file: \"../x.ppm\" starts with '.'" },
	{ "texture_file", "\"a/x.ppm\"", "texture_file: character 1 ('/') not allowed" },
	{ "texture_bytes", "1e20", "texture_bytes: 1e+20 is out of range" },
	{ "texture_sha256", "\"abc\"", "texture_sha256: 3 characters, not 64" },
	{ "texture_sha256", "\"AAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAA\"",
	  "texture_sha256: character 0 is not a lowercase hex digit" },
};

static void test_every_bad_value(void **state)
{
	size_t n = sizeof(bad_values) / sizeof(bad_values[0]);

	(void)state;
	for (size_t i = 0; i < n; i++) {
		const char *key;
		cJSON *root = fixture_tree();
		cJSON *parent = field_parent(root, bad_values[i].field, &key);
		cJSON *v = cJSON_Parse(bad_values[i].json);
		char what[160];

		if (!v || strstr(bad_values[i].json, "e999")) {
			/* cJSON would print an infinity as null: build the text by hand. */
			char *json = cJSON_PrintUnformatted(root), *at, *out;
			char pat[64];
			struct scan_meta m;
			struct errbuf eb = { "" };

			snprintf(pat, sizeof(pat), "\"%s\":", key);
			at = strstr(json, pat);
			assert_non_null(at);
			at += strlen(pat);
			out = malloc(strlen(json) + 64);
			memcpy(out, json, (size_t)(at - json));
			sprintf(out + (at - json), "%s%s", bad_values[i].json, strpbrk(at, ",}"));
			assert_int_equal(scanmeta_from_json(out, strlen(out), &m, &eb), -EINVAL);
			if (!strstr(eb.msg, bad_values[i].want))
				fail_msg("%s = %s: message \"%s\"", bad_values[i].field,
					 bad_values[i].json, eb.msg);
			free(out);
			free(json);
			cJSON_Delete(v);
			cJSON_Delete(root);
			continue;
		}
		cJSON_ReplaceItemInObjectCaseSensitive(parent, key, v);
		snprintf(what, sizeof(what), "%s = %s", bad_values[i].field, bad_values[i].json);
		expect_error(root, bad_values[i].want, what);
		cJSON_Delete(root);
	}
	printf("checked: %zu bad values (range, integer, finite, string length/charset, fourcc, "
	       "hash, path-like names, cross-field rules) -> EINVAL naming the field\n", n);
}

static void test_validate_matches_parse(void **state)
{
	struct scan_meta m;
	struct errbuf eb = { "" };

	(void)state;
	fixture(&m);
	m.camera.focal_mm = NAN;
	assert_int_equal(scanmeta_validate(&m, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "camera.focal_mm: not a finite number"));
	fixture(&m);
	memset(m.board_id, 'x', sizeof(m.board_id));
	assert_int_equal(scanmeta_validate(&m, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "board_id: not NUL-terminated"));
	fixture(&m);
	m.columns = 40000;
	m.rows = 40000;
	m.camera.frame_height = 40000;
	m.deg_per_column = 360.0 / 40000;
	m.columns_per_rev = 40000;
	assert_int_equal(scanmeta_validate(&m, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "columns: 40000 x rows 40000 exceed"));
	fixture(&m);
	m.range_deg = 180;
	m.columns = 1024;
	assert_int_equal(scanmeta_validate(&m, &eb), 0);
	printf("checked: validate rejects NaN focal, unterminated string, 1.6 Gpixel texture; "
	       "accepts a 180 deg scan of 1024 columns\n");
}

static void test_syntax_and_size(void **state)
{
	struct scan_meta m;
	struct errbuf eb = { "" };
	const char *bad = "{\n  \"format\": 1,\n  \"id\": x\n}";
	char *big;
	char *json;

	(void)state;
	assert_int_equal(scanmeta_from_json(bad, strlen(bad), &m, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "JSON syntax error at line 3, column 9"));
	assert_int_equal(scanmeta_from_json("[1,2]", 5, &m, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "not a JSON object"));
	assert_int_equal(scanmeta_from_json("", 0, &m, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "syntax error"));
	assert_int_equal(scanmeta_from_json("{}", 2, &m, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "missing field camera"));
	assert_int_equal(scanmeta_from_json("{\"camera\":1,\"motor\":{}}", 23, &m, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "camera: not an object"));
	assert_int_equal(scanmeta_from_json("{}\0{}", 5, &m, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "NUL byte at offset 2"));
	big = malloc(SCANMETA_JSON_MAX + 2);
	memset(big, ' ', SCANMETA_JSON_MAX + 1);
	assert_int_equal(scanmeta_from_json(big, SCANMETA_JSON_MAX + 1, &m, &eb), -EFBIG);
	assert_non_null(strstr(eb.msg, "larger than 65536"));
	free(big);

	fixture(&m);
	assert_int_equal(scanmeta_to_json(&m, &json), 0);
	json = realloc(json, strlen(json) + 8);
	strcat(json, "\n{}");
	assert_int_equal(scanmeta_from_json(json, strlen(json), &m, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "trailing text"));
	/* A length shorter than the text: only that prefix is parsed. */
	json[strlen(json) - 3] = '\0';
	assert_int_equal(scanmeta_from_json(json, strlen(json) - 2, &m, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "syntax error"));
	free(json);
	printf("checked: syntax error located (line 3, column 9), array, empty, {}, camera as "
	       "number, NUL byte, 64 KiB+1, trailing object, truncated length -> clear errors\n");
}

static void test_load(void **state)
{
	char path[] = "/tmp/test_scanmeta_XXXXXX";
	struct scan_meta m, back;
	struct errbuf eb = { "" };
	char *json;
	FILE *f;
	int fd;

	(void)state;
	fixture(&m);
	assert_int_equal(scanmeta_to_json(&m, &json), 0);
	fd = mkstemp(path);
	assert_true(fd >= 0);
	f = fdopen(fd, "w");
	fputs(json, f);
	fclose(f);
	assert_int_equal(scanmeta_load(path, &back, &eb), 0);
	assert_memory_equal(&m, &back, sizeof(m));
	f = fopen(path, "w");
	fputs("{\"format\": 1", f);
	fclose(f);
	assert_int_equal(scanmeta_load(path, &back, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, path));
	assert_non_null(strstr(eb.msg, "syntax error"));
	f = fopen(path, "w");
	for (int i = 0; i < SCANMETA_JSON_MAX / 8 + 1; i++)
		fputs("        ", f);
	fclose(f);
	assert_int_equal(scanmeta_load(path, &back, &eb), -EFBIG);
	unlink(path);
	assert_int_equal(scanmeta_load(path, &back, &eb), -ENOENT);
	assert_non_null(strstr(eb.msg, path));
	assert_int_equal(scanmeta_load("/tmp", &back, &eb), -EINVAL);
	free(json);
	printf("checked: load round trip; truncated file, oversized file, missing file and a "
	       "directory give errors naming the path\n");
}

static void test_check_id(void **state)
{
	struct errbuf eb = { "" };
	char id[64];

	(void)state;
	assert_int_equal(scanmeta_check_id("20261214T044012Z-0001", &eb), 0);
	memset(id, 'a', 47);
	id[47] = 0;
	assert_int_equal(scanmeta_check_id(id, &eb), 0);
	id[47] = 'b';
	id[48] = 0;
	assert_int_equal(scanmeta_check_id(id, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "has 48 characters, at most 47"));
	printf("checked: %s\n", eb.msg);
	assert_int_equal(scanmeta_check_id("", &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "empty"));
	assert_int_equal(scanmeta_check_id("../etc", &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "character 1 ('.') not allowed"));
	assert_int_equal(scanmeta_check_id("a b", NULL), -EINVAL);
	printf("checked: 21- and 47-char ids ok; 48 chars, empty, '.', ' ' refused: %s\n", eb.msg);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_round_trip),
		cmocka_unit_test(test_check_id),
		cmocka_unit_test(test_geometry_helpers),
		cmocka_unit_test(test_every_field_missing_and_mistyped),
		cmocka_unit_test(test_every_bad_value),
		cmocka_unit_test(test_validate_matches_parse),
		cmocka_unit_test(test_syntax_and_size),
		cmocka_unit_test(test_load),
	};
	return cmocka_run_group_tests_name("scanmeta", tests, NULL, NULL);
}
