/* test_scan_seal.c - scans sealed at rest: no plaintext run in the sealed
 * file, every paired host decrypts to the same SHA-256 (across chunk
 * boundaries and for an empty file), another host is refused, and
 * truncation, a dropped or swapped chunk, any flipped byte, trailing bytes,
 * a foreign file and an unknown version are refused. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <errno.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <unistd.h>
#include <cmocka.h>

#include "common/scan_seal.h"
#include "common/sha256.h"

static int memfd_with(const uint8_t *b, size_t n)
{
	int fd = memfd_create("t", MFD_CLOEXEC);

	assert_true(fd >= 0);
	assert_int_equal(write(fd, b, n), (ssize_t)n);
	assert_int_equal(lseek(fd, 0, SEEK_SET), 0);
	return fd;
}

static uint8_t *slurp(int fd, size_t *n)
{
	off_t end = lseek(fd, 0, SEEK_END);
	uint8_t *b = malloc((size_t)end + 1);

	assert_non_null(b);
	assert_int_equal(pread(fd, b, (size_t)end, 0), end);
	*n = (size_t)end;
	return b;
}

static uint8_t *seal(const uint8_t *pt, size_t n, const uint8_t (*r)[32], size_t nr, size_t *out)
{
	int in = memfd_with(pt, n), o = memfd_create("s", MFD_CLOEXEC);
	struct errbuf eb = {""};
	uint8_t *b;

	assert_int_equal(scan_seal_fd(in, o, r, nr, &eb), 0);
	b = slurp(o, out);
	close(in);
	close(o);
	return b;
}

/* Unseals b; on success the plaintext's SHA-256 in d. */
static int unseal(const uint8_t *b, size_t n, const struct noise_keypair *kp,
		  uint8_t d[SHA256_BYTES], char *why)
{
	int in = memfd_with(b, n), o = memfd_create("u", MFD_CLOEXEC);
	struct errbuf eb = {""};
	int rc = scan_unseal_fd(in, o, kp, &eb);
	size_t m;

	if (rc == 0) {
		uint8_t *p = slurp(o, &m);

		sha256_buffer(p, m, d);
		free(p);
	}
	if (why)
		snprintf(why, 256, "%s", eb.msg);
	close(in);
	close(o);
	return rc;
}

static void test_seal_and_unseal(void **state)
{
	static const size_t sizes[] = {0, 1, 65535, 65536, 65537, 3 * 65536 + 100};
	struct noise_keypair a, b, c;
	uint8_t r[2][32], want[SHA256_BYTES], got[SHA256_BYTES];
	char why[256];
	size_t runs = 0;

	(void)state;
	assert_int_equal(noise_keypair_generate(&a), 0);
	assert_int_equal(noise_keypair_generate(&b), 0);
	assert_int_equal(noise_keypair_generate(&c), 0);
	memcpy(r[0], a.pub, 32);
	memcpy(r[1], b.pub, 32);
	for (size_t s = 0; s < sizeof(sizes) / sizeof(sizes[0]); s++) {
		size_t n = sizes[s], sn;
		uint8_t *pt = malloc(n + 1), *sealed;

		/* a PPM-like image: a header, then runs of skin-coloured pixels */
		for (size_t i = 0; i < n; i++)
			pt[i] = (uint8_t)(i % 3 == 0 ? 0xE0 : i % 3 == 1 ? 0xAC : 0x69) + (uint8_t)(i / 4096);
		sealed = seal(pt, n, r, 2, &sn);
		/* no 32-byte run of the plaintext appears in the sealed file */
		for (size_t i = 0; i + 32 <= n; i += 31) {
			assert_null(memmem(sealed, sn, pt + i, 32));
			runs++;
		}
		sha256_buffer(pt, n, want);
		assert_int_equal(unseal(sealed, sn, &a, got, NULL), 0);
		assert_memory_equal(got, want, SHA256_BYTES);
		assert_int_equal(unseal(sealed, sn, &b, got, NULL), 0);
		assert_memory_equal(got, want, SHA256_BYTES);
		assert_int_equal(unseal(sealed, sn, &c, got, why), -ENOKEY);
		assert_non_null(strstr(why, "not sealed to this host"));
		free(pt);
		free(sealed);
	}
	printf("checked: %zu files from 0 to 196708 bytes sealed to 2 hosts: no 32-byte "
	       "plaintext run of %zu tried appears in them; both hosts decrypt to the plaintext's "
	       "SHA-256; a third host -> ENOKEY\n", sizeof(sizes) / sizeof(sizes[0]), runs);
}

static void test_damage_refused(void **state)
{
	struct noise_keypair a;
	uint8_t r[1][32], d[SHA256_BYTES], *pt, *sealed, *bad;
	size_t n = 2 * 65536 + 1000, sn, hdr = 10 + 32 + 80 + 24, c1 = 4 + 65536 + 17;
	char why[256];
	int flips = 0;

	(void)state;
	assert_int_equal(noise_keypair_generate(&a), 0);
	memcpy(r[0], a.pub, 32);
	pt = malloc(n);
	for (size_t i = 0; i < n; i++)
		pt[i] = (uint8_t)(i * 13);
	sealed = seal(pt, n, r, 1, &sn);
	assert_int_equal(sn, hdr + 2 * c1 + 4 + 1000 + 17);
	bad = malloc(sn + 1);
	/* one flipped bit at a spread of offsets over header, keys, every chunk */
	for (size_t at = 0; at < sn; at += at < 200 ? 1 : 4099) {
		memcpy(bad, sealed, sn);
		bad[at] ^= 0x10;
		assert_int_not_equal(unseal(bad, sn, &a, d, NULL), 0);
		flips++;
	}
	/* truncated: at the chunk boundaries (no final chunk) and inside */
	assert_int_equal(unseal(sealed, hdr + c1, &a, d, why), -EBADMSG);
	assert_non_null(strstr(why, "no final chunk"));
	assert_int_equal(unseal(sealed, hdr + 2 * c1, &a, d, NULL), -EBADMSG);
	assert_int_equal(unseal(sealed, sn - 1, &a, d, NULL), -EBADMSG);
	assert_int_equal(unseal(sealed, 50, &a, d, NULL), -EBADMSG);
	/* chunk 2 dropped; chunks 1 and 2 swapped */
	memcpy(bad, sealed, hdr + c1);
	memcpy(bad + hdr + c1, sealed + hdr + 2 * c1, sn - hdr - 2 * c1);
	assert_int_equal(unseal(bad, sn - c1, &a, d, NULL), -EBADMSG);
	memcpy(bad, sealed, hdr);
	memcpy(bad + hdr, sealed + hdr + c1, c1);
	memcpy(bad + hdr + c1, sealed + hdr, c1);
	memcpy(bad + hdr + 2 * c1, sealed + hdr + 2 * c1, sn - hdr - 2 * c1);
	assert_int_equal(unseal(bad, sn, &a, d, NULL), -EBADMSG);
	/* trailing bytes, a foreign file, a newer version */
	memcpy(bad, sealed, sn);
	bad[sn] = 0;
	assert_int_equal(unseal(bad, sn + 1, &a, d, why), -EBADMSG);
	assert_non_null(strstr(why, "after the final chunk"));
	assert_int_equal(unseal((const uint8_t *)"P6\n640 480\n255\n", 15, &a, d, why), -EPROTO);
	assert_non_null(strstr(why, "not a sealed scan"));
	memcpy(bad, sealed, sn);
	bad[8] = 2;
	assert_int_equal(unseal(bad, sn, &a, d, why), -EPROTO);
	assert_non_null(strstr(why, "version 2"));
	/* and the intact file still opens */
	assert_int_equal(unseal(sealed, sn, &a, d, NULL), 0);
	free(pt);
	free(sealed);
	free(bad);
	printf("checked: %d single-bit flips over header, sealed key and chunks, truncation at "
	       "and between chunk boundaries, a dropped and a swapped chunk, trailing bytes: all "
	       "refused; a PPM -> 'not a sealed scan', version 2 -> EPROTO; the intact file opens\n",
	       flips);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_seal_and_unseal),
		cmocka_unit_test(test_damage_refused),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
