/* test_config_paths.c - config_check_path: the device and path values of
 * station.conf against this machine's filesystem (exists, right kind, not
 * a system directory), each refusal naming the key, the path and why. */
#include <errno.h>
#include <pty.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <cmocka.h>

#include "firmware/config.h"

static char dir[64];

static int setup(void **state)
{
	char p[128];
	FILE *f;

	(void)state;
	snprintf(dir, sizeof(dir), "/tmp/test_config_paths.XXXXXX");
	if (!mkdtemp(dir))
		return -1;
	snprintf(p, sizeof(p), "%s/file", dir);
	f = fopen(p, "w");
	if (!f)
		return -1;
	fputs("[board]\n", f);
	fclose(f);
	snprintf(p, sizeof(p), "%s/sub", dir);
	return mkdir(p, 0700);
}

static int teardown(void **state)
{
	char p[128];

	(void)state;
	snprintf(p, sizeof(p), "%s/file", dir);
	unlink(p);
	snprintf(p, sizeof(p), "%s/sub", dir);
	rmdir(p);
	rmdir(dir);
	return 0;
}

/* Sets key to value (config_set, the station's own path) and checks it:
 * want 0, or the negative errno with msg naming the key and `words`. */
static void expect(const char *key, const char *value, int want, const char *words)
{
	struct station_config cfg;
	struct errbuf eb = { { 0 } };
	int rc;

	config_defaults(&cfg);
	assert_int_equal(config_set(&cfg, key, value, &eb), 0);
	rc = config_check_path(&cfg, key, &eb);
	printf("  %s = %s: %d %s\n", key, value, rc, rc ? eb.msg : "(ok)");
	assert_int_equal(rc, want);
	if (want) {
		assert_non_null(strstr(eb.msg, key));
		assert_non_null(strstr(eb.msg, words));
	}
}

static void test_storage_dir(void **state)
{
	char p[160];

	(void)state;
	expect("storage.dir", "/etc", -EPERM, "the system directory /etc");
	expect("storage.dir", "/", -EPERM, "the system directory /");
	expect("storage.dir", "/usr/lib", -EPERM, "inside the system directory /usr");
	expect("storage.dir", "/usr/lib/newdir", -EPERM, "inside the system directory /usr");
	expect("storage.dir", "/etc/../var", -EPERM, "the system directory /var");
	expect("storage.dir", "/tmp", -EPERM, "the system directory /tmp");
	expect("storage.dir", "relative/dir", -EINVAL, "not an absolute path");
	expect("storage.dir", "/nonexistent-x/a/b", -ENOENT, "nor its parent");
	snprintf(p, sizeof(p), "%s/file", dir);
	expect("storage.dir", p, -ENOTDIR, "not a directory");
	snprintf(p, sizeof(p), "%s/sub", dir);
	expect("storage.dir", p, 0, "");
	snprintf(p, sizeof(p), "%s/new", dir);	/* the store creates it */
	expect("storage.dir", p, 0, "");
	snprintf(p, sizeof(p), "%s/sub/", dir);
	expect("storage.dir", p, 0, "");
	printf("checked: system directories (exact, inside, through '..') refused, "
	       "relative, missing parent and non-directory refused; own and new dirs ok\n");
}

static void test_devices(void **state)
{
	char p[160], pts[64];
	int mfd, sfd;

	(void)state;
	expect("link.device", "/dev/null", -ENODEV, "memory device");
	expect("link.device", "/dev/zero", -ENODEV, "memory device");
	expect("link.device", "/dev/no-such-tty", -ENOENT, "cannot open");
	snprintf(p, sizeof(p), "%s/file", dir);
	expect("link.device", p, -ENODEV, "not a character device");
	assert_int_equal(openpty(&mfd, &sfd, pts, NULL, NULL), 0);
	expect("link.device", pts, 0, "");
	close(mfd);
	close(sfd);
	snprintf(p, sizeof(p), "ffs:%s", dir);
	expect("link.device", p, 0, "");
	snprintf(p, sizeof(p), "ffs:%s/file", dir);
	expect("link.device", p, -ENOTDIR, "FunctionFS");
	expect("camera.device", "/dev/null", -ENODEV, "not a V4L2 video device");
	snprintf(p, sizeof(p), "%s/file", dir);
	expect("camera.device", p, -ENODEV, "not a character device");
	expect("camera.device", "/dev/video-none", -ENOENT, "cannot open");
	expect("board.pinmap", "/etc", -EISDIR, "not a regular file");
	expect("board.pinmap", "/dev/null", -EINVAL, "not a regular file");
	expect("board.pinmap", "/nonexistent.conf", -ENOENT, "cannot open");
	snprintf(p, sizeof(p), "%s/file", dir);
	expect("board.pinmap", p, 0, "");
	expect("motor.microsteps", "4", 0, "");
	printf("checked: link (pty ok; /dev/null, /dev/zero, a file, missing refused; ffs: "
	       "needs a directory), camera (needs major 81), pin map (regular file)\n");
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_storage_dir),
		cmocka_unit_test(test_devices),
	};
	return cmocka_run_group_tests_name("config_paths", tests, setup, teardown);
}
