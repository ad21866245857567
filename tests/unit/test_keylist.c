/* test_keylist.c - trusted-key lists: add/rename/remove rules and bounds,
 * save + load round trip (mode 0600, no temporary left), every malformed or
 * unsafe file refused naming file and line. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <errno.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <cmocka.h>

#include "common/keylist.h"

static void key_of(uint8_t k[32], int seed)
{
	for (int i = 0; i < 32; i++)
		k[i] = (uint8_t)(seed * 13 + i);
}

static void test_rules_and_bounds(void **state)
{
	struct keylist kl;
	uint8_t k[32], k2[32];
	char name[80];

	(void)state;
	memset(&kl, 0, sizeof(kl));
	key_of(k, 1);
	key_of(k2, 2);
	assert_int_equal(keylist_add(&kl, k, "station-a"), 0);
	assert_int_equal(keylist_find_key(&kl, k), 0);
	assert_int_equal(keylist_find_key(&kl, k2), -1);
	assert_int_equal(keylist_add(&kl, k2, "station-a"), -EEXIST);	/* name taken */
	assert_int_equal(keylist_add(&kl, k, "station-b"), 0);		/* rename */
	assert_int_equal(kl.n, 1);
	assert_int_equal(keylist_find_name(&kl, "station-b"), 0);
	assert_int_equal(keylist_add(&kl, k2, "has space"), -EINVAL);
	assert_int_equal(keylist_add(&kl, k2, ""), -EINVAL);
	memset(name, 'x', 64);
	name[64] = 0;
	assert_int_equal(keylist_add(&kl, k2, name), -EINVAL);
	name[63] = 0;
	assert_int_equal(keylist_add(&kl, k2, name), 0);
	for (int i = 3; kl.n < KEYLIST_MAX; i++) {
		snprintf(name, sizeof(name), "h%d", i);
		key_of(k2, i);
		assert_int_equal(keylist_add(&kl, k2, name), 0);
	}
	key_of(k2, 999);
	assert_int_equal(keylist_add(&kl, k2, "one-too-many"), -ENOSPC);
	assert_int_equal(keylist_remove(&kl, 0), 0);
	assert_int_equal(keylist_find_key(&kl, k), -1);
	assert_int_equal(keylist_remove(&kl, KEYLIST_MAX), -ENOENT);
	assert_int_equal(keylist_add(&kl, k2, "one-too-many"), 0);
	printf("checked: add, rename, name clash EEXIST, bad names EINVAL, %d entries then "
	       "ENOSPC, remove frees a place\n", KEYLIST_MAX);
}

static void test_save_load_and_refusals(void **state)
{
	char dir[] = "/tmp/test_keylist.XXXXXX", path[128], cmd[256];
	struct keylist kl, back;
	struct errbuf eb = {""};
	uint8_t k[32];
	struct stat sb;
	FILE *f;
	static const struct { const char *text; const char *words; } bad[] = {
		{ "0011 name\n", ":1: expected" },
		{ "# ok\n000102030405060708090a0b0c0d0e0f101112131415161718191a1b1c1d1e1g name\n", ":2: expected" },
		{ "000102030405060708090a0b0c0d0e0f101112131415161718191a1b1c1d1e1f\n", ":1: expected" },
		{ "000102030405060708090a0b0c0d0e0f101112131415161718191a1b1c1d1e1f two words\n", ":1: expected" },
		{ "000102030405060708090a0b0c0d0e0f101112131415161718191a1b1c1d1e1f a\n"
		  "000102030405060708090a0b0c0d0e0f101112131415161718191a1b1c1d1e1f b\n", ":2: key or name" },
	};

	(void)state;
	assert_non_null(mkdtemp(dir));
	snprintf(path, sizeof(path), "%s/hosts", dir);
	assert_int_equal(keylist_load(path, &kl, &eb), 0);	/* none yet: empty */
	assert_int_equal(kl.n, 0);
	for (int i = 0; i < 5; i++) {
		char name[16];

		snprintf(name, sizeof(name), "user%d@host", i);
		key_of(k, i);
		assert_int_equal(keylist_add(&kl, k, name), 0);
	}
	assert_int_equal(keylist_save(path, &kl, &eb), 0);
	assert_int_equal(stat(path, &sb), 0);
	assert_int_equal(sb.st_mode & 0777, 0600);
	assert_int_equal(keylist_load(path, &back, &eb), 0);
	assert_int_equal(back.n, 5);
	assert_memory_equal(&back, &kl, sizeof(kl));
	snprintf(cmd, sizeof(cmd), "ls -A %s | grep -qv '^hosts$'", dir);
	assert_int_not_equal(system(cmd), 0);
	chmod(path, 0620);
	assert_int_equal(keylist_load(path, &back, &eb), -EPERM);
	assert_non_null(strstr(eb.msg, "others could change"));
	assert_int_equal(back.n, 0);
	for (size_t i = 0; i < sizeof(bad) / sizeof(bad[0]); i++) {
		f = fopen(path, "w");
		fputs(bad[i].text, f);
		fclose(f);
		chmod(path, 0600);
		assert_int_equal(keylist_load(path, &back, &eb), -EINVAL);
		if (!strstr(eb.msg, bad[i].words) || !strstr(eb.msg, path))
			fail_msg("'%s' should say '%s'", eb.msg, bad[i].words);
		assert_int_equal(back.n, 0);
		printf("  refused: %s\n", eb.msg);
	}
	snprintf(cmd, sizeof(cmd), "rm -rf %s", dir);
	assert_int_equal(system(cmd), 0);
	printf("checked: 5 keys saved (0600, no temporary left) and loaded back identical; a "
	       "group-writable file EPERM; short key, bad digit, no name, two words, a duplicate "
	       "refused naming file:line, leaving an empty list\n");
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_rules_and_bounds),
		cmocka_unit_test(test_save_load_and_refusals),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
