/* test_identity.c - static key files: created once with mode 0600 in a 0700
 * directory and loaded again unchanged, the public key as OpenSSL derives
 * it, concurrent first starts agreeing on one key, every unsafe or malformed
 * file refused with its name and never replaced; the fingerprint against
 * Python's hashlib + base64; the host directory by the XDG rule. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <errno.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>
#include <cmocka.h>

#include <openssl/evp.h>

#include "common/identity.h"

static char *tmpdir(void)
{
	char t[] = "/tmp/test_identity.XXXXXX";

	assert_non_null(mkdtemp(t));
	return strdup(t);
}

static void rmtree(const char *d)
{
	char cmd[600];

	snprintf(cmd, sizeof(cmd), "rm -rf '%s'", d);
	assert_int_equal(system(cmd), 0);
}

static void write_file(const char *path, const char *text, mode_t mode)
{
	FILE *f = fopen(path, "w");

	assert_non_null(f);
	fputs(text, f);
	fclose(f);
	assert_int_equal(chmod(path, mode), 0);
}

static void test_create_then_load(void **state)
{
	char *t = tmpdir(), dir[512], path[600], text[256], hex[65];
	struct noise_keypair a, b;
	struct errbuf eb = {""};
	struct stat sb;
	uint8_t pub[32];
	size_t publen = sizeof(pub);
	EVP_PKEY *pk;
	FILE *f;
	int created = -1;

	(void)state;
	snprintf(dir, sizeof(dir), "%s/deep/er/identity", t);
	assert_int_equal(identity_load_or_create(dir, IDENTITY_STATION_KEY, &a, &created, &eb), 0);
	assert_int_equal(created, 1);
	snprintf(path, sizeof(path), "%s/%s", dir, IDENTITY_STATION_KEY);
	assert_int_equal(stat(path, &sb), 0);
	assert_int_equal(sb.st_mode & 07777, 0600);
	assert_int_equal(stat(dir, &sb), 0);
	assert_int_equal(sb.st_mode & 07777, 0700);
	/* the file holds the private key; OpenSSL derives the same public key */
	f = fopen(path, "r");
	assert_non_null(f);
	text[fread(text, 1, sizeof(text) - 1, f)] = 0;
	fclose(f);
	for (int i = 0; i < 32; i++)
		sprintf(hex + 2 * i, "%02x", a.priv[i]);
	assert_non_null(strstr(text, hex));
	pk = EVP_PKEY_new_raw_private_key(EVP_PKEY_X25519, NULL, a.priv, 32);
	assert_non_null(pk);
	assert_int_equal(EVP_PKEY_get_raw_public_key(pk, pub, &publen), 1);
	EVP_PKEY_free(pk);
	assert_memory_equal(pub, a.pub, 32);
	/* a second start loads it unchanged */
	assert_int_equal(identity_load_or_create(dir, IDENTITY_STATION_KEY, &b, &created, &eb), 0);
	assert_int_equal(created, 0);
	assert_memory_equal(a.priv, b.priv, 32);
	assert_memory_equal(a.pub, b.pub, 32);
	/* no temporary file left behind */
	snprintf(path, sizeof(path), "ls -A '%s' | grep -v '^%s$' | grep -q .", dir,
		 IDENTITY_STATION_KEY);
	assert_int_not_equal(system(path), 0);
	rmtree(t);
	free(t);
	printf("checked: created with mode 0600 in a new 0700 directory (parents made), the "
	       "file's private key gives OpenSSL's public key, reloaded unchanged, no "
	       "temporary file left\n");
}

static int calls_to_link;

/* As on FAT or a FUSE file system without link(). */
static int no_hard_links(const char *from, const char *to)
{
	(void)from;
	(void)to;
	calls_to_link++;
	errno = EPERM;
	return -1;
}

/* N processes make the key at once; returns how many said they made it. */
static int race(const char *t, uint8_t pub[32]);

static void test_concurrent_first_start(void **state)
{
	char *t = tmpdir();
	uint8_t pub[32];
	int made;

	(void)state;
	made = race(t, pub);
	assert_int_equal(made, 1);
	rmtree(t);
	free(t);
	printf("checked: 6 processes starting at once all load one key, and exactly one says "
	       "it created it\n");
}

static void test_no_hard_links(void **state)
{
	char *t = tmpdir(), path[600];
	struct noise_keypair kp;
	uint8_t pub[32];
	struct stat sb;
	int made, created = 0;

	(void)state;
	identity_link = no_hard_links;
	calls_to_link = 0;
	assert_int_equal(identity_load_or_create(t, IDENTITY_STATION_KEY, &kp, &created, NULL), 0);
	assert_int_equal(created, 1);
	assert_int_equal(calls_to_link, 1);
	snprintf(path, sizeof(path), "%s/%s", t, IDENTITY_STATION_KEY);
	assert_int_equal(stat(path, &sb), 0);
	assert_int_equal(sb.st_mode & 07777, 0600);
	rmtree(t);
	free(t);
	t = tmpdir();
	made = race(t, pub);
	identity_link = link;
	assert_int_equal(made, 1);
	rmtree(t);
	free(t);
	printf("checked: with link() failing EPERM (no hard links) the key is still made, 0600, "
	       "by a no-replace rename, and 6 racing first starts still agree on one key\n");
}

static int race(const char *t, uint8_t pub[32])
{
	enum { N = 6 };
	int fds[N][2];
	pid_t pids[N];
	uint8_t pubs[N][32];
	int made = 0;

	for (int i = 0; i < N; i++) {
		assert_int_equal(pipe(fds[i]), 0);
		pids[i] = fork();
		assert_true(pids[i] >= 0);
		if (pids[i] == 0) {
			struct noise_keypair kp;
			int c = 0;
			uint8_t out[33];

			if (identity_load_or_create(t, IDENTITY_HOST_KEY, &kp, &c, NULL) < 0)
				_exit(1);
			memcpy(out, kp.pub, 32);
			out[32] = (uint8_t)c;
			_exit(write(fds[i][1], out, 33) == 33 ? 0 : 1);
		}
		close(fds[i][1]);
	}
	for (int i = 0; i < N; i++) {
		uint8_t out[33];
		int st;

		assert_int_equal(read(fds[i][0], out, 33), 33);
		close(fds[i][0]);
		assert_int_equal(waitpid(pids[i], &st, 0), pids[i]);
		assert_true(WIFEXITED(st) && WEXITSTATUS(st) == 0);
		memcpy(pubs[i], out, 32);
		made += out[32];
	}
	for (int i = 1; i < N; i++)
		assert_memory_equal(pubs[i], pubs[0], 32);
	memcpy(pub, pubs[0], 32);
	/* no temporary left behind by the losers */
	{
		char cmd[600];

		snprintf(cmd, sizeof(cmd), "ls -A '%s' | grep -q '^\\.tmp'", t);
		assert_int_not_equal(system(cmd), 0);
	}
	return made;
}

static void expect_refused(const char *dir, const char *path, const char *text, mode_t mode,
			   int code, const char *words)
{
	struct noise_keypair kp;
	struct errbuf eb = {""};
	char before[512] = "", after[512] = "";
	FILE *f;

	if (text)
		write_file(path, text, mode);
	f = fopen(path, "r");
	if (f) {
		before[fread(before, 1, sizeof(before) - 1, f)] = 0;
		fclose(f);
	}
	assert_int_equal(identity_load_or_create(dir, IDENTITY_HOST_KEY, &kp, NULL, &eb), code);
	if (!strstr(eb.msg, words) || !strstr(eb.msg, path))
		fail_msg("error '%s' should name %s and say '%s'", eb.msg, path, words);
	f = fopen(path, "r");
	if (f) {
		after[fread(after, 1, sizeof(after) - 1, f)] = 0;
		fclose(f);
	}
	assert_string_equal(before, after);	/* never replaced */
	printf("  refused: %s\n", eb.msg);
}

static void test_unsafe_and_malformed_files_refused(void **state)
{
	char *t = tmpdir(), path[600], other[600];
	const char *good = "x25519-private 0001020304050607080910111213141516171819202122232425262728293031\n";

	(void)state;
	snprintf(path, sizeof(path), "%s/%s", t, IDENTITY_HOST_KEY);
	expect_refused(t, path, good, 0644, -EPERM, "mode 0644");
	expect_refused(t, path, good, 0620, -EPERM, "mode 0620");
	expect_refused(t, path, "", 0600, -EINVAL, "empty or truncated");
	expect_refused(t, path, "# only a comment\n", 0600, -EINVAL, "empty or truncated");
	expect_refused(t, path, "x25519-private 00010203\n", 0600, -EINVAL, ":1: expected");
	expect_refused(t, path, "# c\nx25519-private 0001020304050607080910111213141516171819202122232425262728293g31\n",
		       0600, -EINVAL, ":2: expected");
	expect_refused(t, path, "x25519-private 0001020304050607080910111213141516171819202122232425262728293031\n"
		       "x25519-private 0001020304050607080910111213141516171819202122232425262728293031\n",
		       0600, -EINVAL, ":2: expected");
	expect_refused(t, path, "ssh-ed25519 AAAA\n", 0600, -EINVAL, ":1: expected");
	unlink(path);
	snprintf(other, sizeof(other), "%s/elsewhere", t);
	write_file(other, good, 0600);
	assert_int_equal(symlink(other, path), 0);
	expect_refused(t, path, NULL, 0, -ELOOP, "symbolic link");
	unlink(path);
	assert_int_equal(mkdir(path, 0700), 0);
	expect_refused(t, path, NULL, 0, -EINVAL, "not a regular file");
	rmdir(path);
	/* the good text itself loads (so the refusals above are about the defect) */
	{
		struct noise_keypair kp;

		write_file(path, good, 0600);
		assert_int_equal(identity_load(path, &kp, NULL), 0);
		assert_int_equal(kp.priv[31], 0x31);
	}
	rmtree(t);
	free(t);
	printf("checked: group/other mode bits, empty, comment-only, short, bad digit, two keys, "
	       "foreign format, symlink and directory each refused naming the file (and line), "
	       "the file left as it was; the same text with mode 0600 loads\n");
}

static void test_fingerprint(void **state)
{
	uint8_t pub[32];
	char fpr[IDENTITY_FPR_LEN];

	(void)state;
	/* expected values from Python: base64.b32encode(hashlib.sha256(pub).digest()[:10]) */
	for (int i = 0; i < 32; i++)
		pub[i] = (uint8_t)i;
	identity_fingerprint(pub, fpr);
	assert_string_equal(fpr, "MMG4-2KLG-YQZW-NEIS");
	memset(pub, 0, sizeof(pub));
	pub[0] = 9;	/* the X25519 base point */
	identity_fingerprint(pub, fpr);
	assert_string_equal(fpr, "GTWI-DW62-7EKI-KZ64");
	printf("checked: fingerprints of two keys equal Python's base32 of SHA-256's first 80 "
	       "bits, in groups of four\n");
}

static void test_host_dir(void **state)
{
	char buf[256];

	(void)state;
	setenv("XDG_CONFIG_HOME", "/srv/cfg", 1);
	setenv("HOME", "/home/u", 1);
	assert_int_equal(identity_host_dir(buf, sizeof(buf)), 0);
	assert_string_equal(buf, "/srv/cfg/scanfit");
	setenv("XDG_CONFIG_HOME", "relative/cfg", 1);	/* the XDG spec: ignore it */
	assert_int_equal(identity_host_dir(buf, sizeof(buf)), 0);
	assert_string_equal(buf, "/home/u/.config/scanfit");
	unsetenv("XDG_CONFIG_HOME");
	assert_int_equal(identity_host_dir(buf, sizeof(buf)), 0);
	assert_string_equal(buf, "/home/u/.config/scanfit");
	unsetenv("HOME");
	assert_int_equal(identity_host_dir(buf, sizeof(buf)), -ENOENT);
	setenv("HOME", "/h", 1);
	assert_int_equal(identity_host_dir(buf, 8), -ENAMETOOLONG);
	printf("checked: $XDG_CONFIG_HOME/scanfit when absolute, else ~/.config/scanfit; "
	       "ENOENT without HOME; ENAMETOOLONG\n");
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_create_then_load),
		cmocka_unit_test(test_concurrent_first_start),
		cmocka_unit_test(test_no_hard_links),
		cmocka_unit_test(test_unsafe_and_malformed_files_refused),
		cmocka_unit_test(test_fingerprint),
		cmocka_unit_test(test_host_dir),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
