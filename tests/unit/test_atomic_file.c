/* test_atomic_file.c - the shared atomic-file helper: content and mode of
 * the new file, the old file untouched on abort and on a failed rename, no
 * temporary file left behind, names relative to a directory fd. (What a
 * power cut leaves is tested on the cut file system: itest_cutfs_store.) */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <cmocka.h>

#include "common/atomic_file.h"

static char dir[64];

static int setup(void **state)
{
	(void)state;
	snprintf(dir, sizeof(dir), "/tmp/test_atomic_file_XXXXXX");
	return mkdtemp(dir) ? 0 : -1;
}

static int teardown(void **state)
{
	char cmd[128];

	(void)state;
	snprintf(cmd, sizeof(cmd), "rm -rf '%s'", dir);
	return system(cmd) == 0 ? 0 : -1;
}

/* Number of entries in d other than . and .. whose name starts with prefix. */
static int count_prefixed(const char *d, const char *prefix)
{
	DIR *dd = opendir(d);
	struct dirent *e;
	int n = 0;

	assert_non_null(dd);
	while ((e = readdir(dd)))
		n += strncmp(e->d_name, prefix, strlen(prefix)) == 0;
	closedir(dd);
	return n;
}

static void read_file(const char *path, char *buf, size_t cap)
{
	FILE *f = fopen(path, "r");
	size_t n;

	assert_non_null(f);
	n = fread(buf, 1, cap - 1, f);
	buf[n] = '\0';
	fclose(f);
}

static void test_save_and_replace(void **state)
{
	char path[128], got[64];
	struct stat sb;
	mode_t old = umask(0);

	(void)state;
	snprintf(path, sizeof(path), "%s/a.txt", dir);
	assert_int_equal(atomic_file_save(path, "first\n", 6, 0640), 0);
	read_file(path, got, sizeof(got));
	assert_string_equal(got, "first\n");
	assert_int_equal(stat(path, &sb), 0);
	assert_int_equal(sb.st_mode & 0777, 0640);
	assert_int_equal(atomic_file_save(path, "second", 6, 0600), 0);
	read_file(path, got, sizeof(got));
	assert_string_equal(got, "second");
	umask(old);
	assert_int_equal(count_prefixed(dir, ATOMIC_FILE_TMP_PREFIX), 0);
	printf("checked: a new file has its bytes and mode 0640, a replaced one the new bytes, "
	       "no %s* file left\n", ATOMIC_FILE_TMP_PREFIX);
}

static void test_abort_keeps_old(void **state)
{
	char path[128], got[64];
	struct atomic_file *af;

	(void)state;
	snprintf(path, sizeof(path), "%s/b.txt", dir);
	assert_int_equal(atomic_file_save(path, "old", 3, 0644), 0);
	af = atomic_file_begin(path, 0644);
	assert_non_null(af);
	assert_int_equal(atomic_file_write(af, "new bytes", 9), 0);
	assert_int_equal(count_prefixed(dir, ATOMIC_FILE_TMP_PREFIX "b.txt."), 1);
	read_file(path, got, sizeof(got));
	assert_string_equal(got, "old");	/* nothing visible before the commit */
	atomic_file_abort(af);
	atomic_file_abort(NULL);
	read_file(path, got, sizeof(got));
	assert_string_equal(got, "old");
	assert_int_equal(count_prefixed(dir, ATOMIC_FILE_TMP_PREFIX), 0);
	printf("checked: while writing, the target keeps its old bytes and the temporary file is "
	       "%sb.txt.*; after abort the old bytes, no temporary file\n", ATOMIC_FILE_TMP_PREFIX);
}

static void test_failed_rename(void **state)
{
	char path[128], inner[160];
	struct stat sb;
	int rc;

	(void)state;
	/* a non-empty directory cannot be replaced by a file */
	snprintf(path, sizeof(path), "%s/busy", dir);
	assert_int_equal(mkdir(path, 0755), 0);
	snprintf(inner, sizeof(inner), "%s/keep", path);
	assert_int_equal(atomic_file_save(inner, "k", 1, 0644), 0);
	rc = atomic_file_save(path, "x", 1, 0644);
	printf("checked: replacing a non-empty directory fails with %d (%s) at step \"%s\", the "
	       "directory and its file stay, no temporary file\n", rc, strerror(-rc),
	       atomic_file_step());
	assert_true(rc == -EISDIR || rc == -ENOTEMPTY || rc == -EEXIST);
	assert_string_equal(atomic_file_step(), "rename");
	assert_int_equal(stat(inner, &sb), 0);
	assert_int_equal(count_prefixed(dir, ATOMIC_FILE_TMP_PREFIX), 0);
}

static void test_relative_to_dirfd(void **state)
{
	char sub[128], got[64], path[160];
	int dfd;

	(void)state;
	snprintf(sub, sizeof(sub), "%s/sub", dir);
	assert_int_equal(mkdir(sub, 0755), 0);
	dfd = open(dir, O_RDONLY | O_DIRECTORY);
	assert_true(dfd >= 0);
	assert_int_equal(atomic_file_save_at(dfd, "sub/c.json", "{}", 2, 0644), 0);
	assert_int_equal(atomic_file_save_at(dfd, "d.json", "[]", 2, 0644), 0);
	snprintf(path, sizeof(path), "%s/c.json", sub);
	read_file(path, got, sizeof(got));
	assert_string_equal(got, "{}");
	snprintf(path, sizeof(path), "%s/d.json", dir);
	read_file(path, got, sizeof(got));
	assert_string_equal(got, "[]");
	assert_int_equal(count_prefixed(sub, ATOMIC_FILE_TMP_PREFIX), 0);
	/* a missing directory is an error, not a file somewhere else */
	assert_null(atomic_file_begin_at(dfd, "nodir/e.json", 0644));
	assert_int_equal(errno, ENOENT);
	assert_int_equal(atomic_file_sync_dir_of("/nonexistent-dir-of-test/x"), -ENOENT);
	assert_int_equal(atomic_file_sync_dir_of(path), 0);
	assert_null(atomic_file_begin("", 0644));
	assert_int_equal(errno, EINVAL);
	close(dfd);
	printf("checked: names relative to a directory fd (with and without a subdirectory) land "
	       "there; a missing directory gives ENOENT, an empty name EINVAL\n");
}

static void test_commit_named(void **state)
{
	char tmp[128], path[128], got[64];
	FILE *f;

	(void)state;
	/* a file some library wrote by name */
	snprintf(tmp, sizeof(tmp), "%s/.tmp-tex.png", dir);
	snprintf(path, sizeof(path), "%s/tex.png", dir);
	f = fopen(tmp, "w");
	assert_non_null(f);
	fputs("png", f);
	fclose(f);
	assert_int_equal(atomic_file_commit_named(tmp, path), 0);
	read_file(path, got, sizeof(got));
	assert_string_equal(got, "png");
	assert_int_equal(access(tmp, F_OK), -1);
	/* a missing temporary file: an error at "open", the target kept */
	assert_int_equal(atomic_file_commit_named(tmp, path), -ENOENT);
	assert_string_equal(atomic_file_step(), "open");
	read_file(path, got, sizeof(got));
	assert_string_equal(got, "png");
	printf("checked: a file written by name is renamed into place; a missing one gives ENOENT "
	       "at \"open\" and leaves the target as it was\n");
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_save_and_replace),
		cmocka_unit_test(test_abort_keeps_old),
		cmocka_unit_test(test_failed_rename),
		cmocka_unit_test(test_relative_to_dirfd),
		cmocka_unit_test(test_commit_named),
	};

	return cmocka_run_group_tests(tests, setup, teardown);
}
