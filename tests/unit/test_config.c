/* test_config.c - station.conf loading: defaults, the example file, and
 * every bad-input path naming file, line and problem; key get/set; live
 * and at-restart keys. */
#include <errno.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#include "tests/support/tmpfile.h"

#include "firmware/config.h"

static char tmp_path[64];

static const char *write_conf(const char *text)
{
	const char *p = tmpfile_write(tmp_path, sizeof(tmp_path), "test_config", text);

	assert_non_null(p);
	return p;
}

static void test_example_file_loads_with_defaults(void **state)
{
	struct station_config a, b;
	struct errbuf eb = { { 0 } };

	(void)state;
	config_defaults(&a);
	config_defaults(&b);
	assert_int_equal(config_load("board/station.conf.example", &b, &eb), 0);
	/* The example shows every default: loading it changes nothing. */
	assert_memory_equal(&a, &b, sizeof(a));
	assert_int_equal(b.motor.microsteps, 16);
	assert_string_equal(b.camera.pixel_format, "RGB3");
	assert_false(b.safety.allow_remote_start);
	printf("checked: station.conf.example loads and equals the built-in defaults "
	       "(%.0f steps/rev)\n", config_steps_per_rev(&b));
}

struct bad_case {
	const char *text;
	int line;
	const char *problem;
};

static void test_bad_inputs_name_file_line_problem(void **state)
{
	static const struct bad_case cases[] = {
		{ "[motor]\nmicrosteps = 16\nwobble = 3\n", 3, "unknown key 'wobble' in [motor]" },
		{ "; c\n[weather]\nrain = yes\n", 3, "unknown section [weather]" },
		{ "[motor]\nmicrosteps = 1000\n", 2, "motor.microsteps: 1000 is out of range [1, 256]" },
		{ "[motor]\nmicrosteps = 12\n", 2, "motor.microsteps: 12 is not a power of two" },
		{ "[motor]\nmax_speed_dps = fast\n", 2, "motor.max_speed_dps: 'fast' is not a number" },
		{ "[motor]\nfull_steps_per_rev = 200x\n", 2, "'200x' is not an integer" },
		{ "[camera]\npixel_format = MJPG\n", 2, "'MJPG' is not one of RGB3, YUYV" },
		{ "[camera]\nwidth = 100\nslit_x = 99\n", 3, "camera.slit_x: columns 99..100 lie outside" },
		{ "[safety]\nallow_remote_start = perhaps\n", 2, "is not yes or no" },
		{ "[motor]\nmicrosteps = 8\nmicrosteps = 4\n", 3, "given twice (first on line 2)" },
		{ "[motor]\nthis line has no equals sign\n", 2, "syntax error" },
		{ "[motor]\nhome_speed_dps = 50\n", 2, "home_speed_dps: 50 exceeds max_speed_dps 30" },
		{ "[scan]\ndefault_range_deg = 270\n", 2, "neither 180 nor 360" },
		{ "[motor]\nmax_speed_dps = 720\nmicrosteps = 256\ngear_ratio = 10\n", 2,
		  "above the limit" },
	};
	(void)state;
	for (size_t i = 0; i < sizeof(cases) / sizeof(cases[0]); i++) {
		struct station_config cfg, before;
		struct errbuf eb = { { 0 } };
		char want[128];
		const char *p = write_conf(cases[i].text);
		int rc;

		config_defaults(&cfg);
		before = cfg;
		rc = config_load(p, &cfg, &eb);
		snprintf(want, sizeof(want), "%s:%d: ", p, cases[i].line);
		printf("case %zu: %s\n", i, eb.msg);
		assert_int_equal(rc, -EINVAL);
		assert_true(strncmp(eb.msg, want, strlen(want)) == 0);
		assert_non_null(strstr(eb.msg, cases[i].problem));
		assert_memory_equal(&cfg, &before, sizeof(cfg));	/* untouched */
		unlink(p);
	}
	printf("checked: %zu bad files each fail with -EINVAL, 'FILE:LINE: problem', config "
	       "unchanged\n", sizeof(cases) / sizeof(cases[0]));
}

static void test_missing_file(void **state)
{
	struct station_config cfg;
	struct errbuf eb = { { 0 } };

	(void)state;
	config_defaults(&cfg);
	assert_int_equal(config_load("/nonexistent/station.conf", &cfg, &eb), -ENOENT);
	assert_non_null(strstr(eb.msg, "/nonexistent/station.conf: cannot open"));
	printf("checked: missing file -> -ENOENT, \"%s\"\n", eb.msg);
}

static void test_long_line_is_an_error(void **state)
{
	char text[600];
	struct station_config cfg;
	struct errbuf eb = { { 0 } };
	const char *p;

	(void)state;
	snprintf(text, sizeof(text), "[board]\nid = %0500d\n", 7);
	p = write_conf(text);
	config_defaults(&cfg);
	assert_int_equal(config_load(p, &cfg, &eb), -EINVAL);
	printf("%s\n", eb.msg);
	assert_non_null(strstr(eb.msg, ":2: line too long"));
	printf("checked: 505-character line -> \"%s\"\n", eb.msg);
	unlink(p);
}

static void test_get_set_dump(void **state)
{
	struct station_config cfg;
	struct errbuf eb = { { 0 } };
	char buf[4096];
	int n;

	(void)state;
	config_defaults(&cfg);
	assert_int_equal(config_set(&cfg, "motor.max_speed_dps", "45", &eb), 0);
	assert_int_equal(config_get(&cfg, "motor.max_speed_dps", buf, sizeof(buf)), 0);
	assert_string_equal(buf, "45");
	assert_int_equal(config_set(&cfg, "motor.max_speed_dps", "9000", &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "out of range"));
	assert_int_equal(config_set(&cfg, "motor.home_speed_dps", "60", &eb), -EINVAL);
	assert_true(cfg.motor.home_speed_dps == 10.0);	/* rejected: unchanged */
	assert_int_equal(config_set(&cfg, "nope.key", "1", &eb), -ENOENT);
	assert_int_equal(config_get(&cfg, "nope", buf, sizeof(buf)), -ENOENT);
	n = config_dump(&cfg, buf, sizeof(buf));
	assert_true(n > 0);
	assert_non_null(strstr(buf, "motor.max_speed_dps=45\n"));
	assert_non_null(strstr(buf, "safety.allow_remote_start=no\n"));
	assert_int_equal(config_dump(&cfg, buf, 10), -ENOSPC);
	printf("checked: set/get round trip, out-of-range and cross-key sets refused, "
	       "dump %d bytes\n", n);
}

static void test_save_key_keeps_the_rest(void **state)
{
	static const char text[] =
		"; station config\n[motor]\n; speed limit\nmax_speed_dps = 30\n"
		"accel_dps2 = 60 \n\n[camera]\nwidth = 640\n";
	struct station_config cfg;
	struct errbuf eb = { { 0 } };
	char buf[512];
	const char *p = write_conf(text);
	FILE *f;
	size_t n;

	(void)state;
	assert_int_equal(config_save_key(p, "motor.max_speed_dps", "45", &eb), 0);
	assert_int_equal(config_save_key(p, "motor.home_speed_dps", "20", &eb), 0);
	assert_int_equal(config_save_key(p, "safety.allow_remote_start", "yes", &eb), 0);
	assert_int_equal(config_save_key(p, "board.id", "a\nb", &eb), -EINVAL);
	assert_int_equal(config_save_key(p, "board.id", "x ; y", &eb), -EINVAL);
	f = fopen(p, "r");
	n = fread(buf, 1, sizeof(buf) - 1, f);
	fclose(f);
	buf[n] = 0;
	printf("%s", buf);
	assert_non_null(strstr(buf, "; station config\n[motor]\n; speed limit\n"
			       "max_speed_dps = 45\naccel_dps2 = 60 \nhome_speed_dps = 20\n"));
	assert_non_null(strstr(buf, "[camera]\nwidth = 640\n"));
	assert_non_null(strstr(buf, "[safety]\nallow_remote_start = yes\n"));
	config_defaults(&cfg);
	assert_int_equal(config_load(p, &cfg, &eb), 0);
	assert_true(cfg.motor.max_speed_dps == 45 && cfg.motor.home_speed_dps == 20);
	assert_true(cfg.safety.allow_remote_start);
	assert_int_equal(config_save_key("/nonexistent/x.conf", "motor.microsteps", "4", &eb),
			 -ENOENT);
	printf("checked: replaced a key in place, added one to its section and one in a new "
	       "section, comments kept, file reloads; newline and ';' values refused\n");
	unlink(p);
}

/* The host may not set the keys that govern safety or name a device or
 * path; every other key goes through as config_set. */
static void test_remote_set_refuses_station_only_keys(void **state)
{
	static const char *const only[] = { "board.pinmap", "camera.device", "storage.dir",
					    "link.device", "safety.allow_remote_start",
					    "safety.confirm_timeout_s", "motor.max_speed_dps",
					    "motor.accel_dps2", "motor.home_speed_dps",
					    "motor.stall_tolerance_deg" };
	static const char *const value[] = { "/etc/passwd", "/dev/null", "/etc", "/dev/null",
					     "yes", "3600", "720", "10000", "720", "45" };
	struct station_config cfg, before;
	struct errbuf eb = { { 0 } };
	char list[512];
	int n;

	(void)state;
	config_defaults(&cfg);
	before = cfg;
	for (size_t i = 0; i < sizeof(only) / sizeof(only[0]); i++) {
		assert_true(config_station_only(only[i]));
		eb.msg[0] = 0;
		assert_int_equal(config_set_remote(&cfg, only[i], value[i], &eb), -EACCES);
		assert_non_null(strstr(eb.msg, only[i]));
		assert_non_null(strstr(eb.msg, "station-only"));
		assert_memory_equal(&cfg, &before, sizeof(cfg));
	}
	printf("refused: %s\n", eb.msg);
	/* the station's own start-up overrides (--link, --storage) still work */
	assert_int_equal(config_set(&cfg, "storage.dir", "/srv/scans", &eb), 0);
	assert_false(config_station_only("motor.home_offset_deg"));
	assert_false(config_station_only("no.such"));
	assert_int_equal(config_set_remote(&cfg, "no.such", "1", &eb), -ENOENT);
	assert_int_equal(config_set_remote(&cfg, "motor.home_offset_deg", "-3.5", &eb), 0);
	assert_true(cfg.motor.home_offset_deg == -3.5);
	assert_int_equal(config_set_remote(&cfg, "motor.max_speed_dps", "9000", &eb), -EACCES);
	assert_int_equal(config_set_remote(&cfg, "motor.home_offset_deg", "400", &eb), -EINVAL);
	n = config_station_only_list(list, sizeof(list));
	assert_int_equal(n, (int)strlen(list));
	assert_string_equal(list, "board.pinmap motor.max_speed_dps motor.accel_dps2 "
			    "motor.home_speed_dps motor.stall_tolerance_deg camera.device storage.dir "
			    "link.device safety.allow_remote_start safety.confirm_timeout_s");
	assert_int_equal(config_station_only_list(list, 10), -ENOSPC);
	printf("checked: 10 station-only keys refused from the host (-EACCES, message names "
	       "the key, config unchanged), config_set still takes them; "
	       "motor.home_offset_deg -3.5 accepted; list '%s'\n", "board.pinmap ... "
	       "safety.confirm_timeout_s");
}

static void test_live_and_restart_keys(void **state)
{
	struct station_config run, next, view;
	struct errbuf eb = { "" };
	char buf[4096], v[64];
	int n;

	(void)state;
	config_defaults(&run);
	next = run;
	/* A live key and an at-restart key changed in the configured copy
	 * only, another live key in the running one only. */
	assert_int_equal(config_set(&next, "camera.exposure_us", "777", &eb), 0);
	assert_int_equal(config_set(&next, "camera.buffers", "8", &eb), 0);
	assert_int_equal(config_set(&run, "scan.columns_per_rev", "512", &eb), 0);
	config_view(&view, &run, &next);
	config_get(&view, "camera.buffers", v, sizeof(v));
	assert_string_equal(v, "8");		/* configured: applies at restart */
	config_get(&view, "camera.exposure_us", v, sizeof(v));
	assert_string_equal(v, "2000");		/* live: the running value */
	config_get(&view, "scan.columns_per_rev", v, sizeof(v));
	assert_string_equal(v, "512");
	assert_true(config_live("camera.exposure_us"));
	assert_true(config_live("log.level"));
	assert_false(config_live("camera.width"));
	assert_false(config_live("safety.allow_remote_start"));	/* station-only */
	assert_false(config_live("no.such_key"));
	n = config_restart_dump(&run, buf, sizeof(buf));
	assert_true(n > 0);
	assert_non_null(strstr(buf, "camera.buffers=4\n"));	/* running value */
	assert_null(strstr(buf, "camera.exposure_us="));
	assert_null(strstr(buf, "safety."));
	assert_null(strstr(buf, "log.level="));
	int lines = 0;
	for (const char *p = buf; (p = strchr(p, '\n')); p++)
		lines++;
	assert_int_equal(config_restart_dump(&run, buf, 16), -ENOSPC);
	printf("checked: config_view shows live keys running (exposure 2000, columns 512) and "
	       "at-restart keys configured (buffers 8); config_live true for exposure/log.level, "
	       "false for camera.width, station-only and unknown keys; the restart list has %d "
	       "keys with running values (buffers=4), no live or station-only key; -ENOSPC when "
	       "short\n", lines);
	assert_int_equal(lines, 13);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_example_file_loads_with_defaults),
		cmocka_unit_test(test_bad_inputs_name_file_line_problem),
		cmocka_unit_test(test_missing_file),
		cmocka_unit_test(test_long_line_is_an_error),
		cmocka_unit_test(test_get_set_dump),
		cmocka_unit_test(test_save_key_keeps_the_rest),
		cmocka_unit_test(test_remote_set_refuses_station_only_keys),
		cmocka_unit_test(test_live_and_restart_keys),
	};
	return cmocka_run_group_tests_name("config", tests, NULL, NULL);
}
