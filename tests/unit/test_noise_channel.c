/* test_noise_channel.c - encrypted records after a real KK handshake: the
 * wire format decrypted by OpenSSL (independent ChaCha20-Poly1305), every
 * flipped byte of record or associated data refused without moving the
 * window, replays, reordering within and beyond the window, a forged huge
 * nonce, injected and short records, nonce exhaustion, rekey. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <errno.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include <openssl/evp.h>

#include "common/noise_channel.h"

struct ends {
	struct noise_channel a, b;	/* a: initiator (host), b: responder */
};

static void ends_open(struct ends *e)
{
	struct noise_keypair is, rs;
	struct noise_handshake *i, *r;
	struct noise_cipher t1, r1, t2, r2;
	uint8_t msg[256], pay[64];
	size_t len, n;

	assert_int_equal(noise_keypair_generate(&is), 0);
	assert_int_equal(noise_keypair_generate(&rs), 0);
	i = noise_handshake_new(NOISE_KK, NOISE_INITIATOR, NULL, 0, &is, rs.pub);
	r = noise_handshake_new(NOISE_KK, NOISE_RESPONDER, NULL, 0, &rs, is.pub);
	assert_non_null(i);
	assert_non_null(r);
	assert_int_equal(noise_handshake_write(i, NULL, 0, msg, sizeof(msg), &len), 0);
	assert_int_equal(noise_handshake_read(r, msg, len, pay, sizeof(pay), &n), 0);
	assert_int_equal(noise_handshake_write(r, NULL, 0, msg, sizeof(msg), &len), 0);
	assert_int_equal(noise_handshake_read(i, msg, len, pay, sizeof(pay), &n), 0);
	assert_int_equal(noise_handshake_split(i, &t1, &r1, NULL), 0);
	assert_int_equal(noise_handshake_split(r, &t2, &r2, NULL), 0);
	noise_channel_init(&e->a, &t1, &r1);
	noise_channel_init(&e->b, &t2, &r2);
	noise_handshake_free(i);
	noise_handshake_free(r);
}

static const uint8_t AD[] = { 0xA5, 0x5C, 0x01, 0x42 };	/* a frame header */

static size_t seal(struct noise_channel *c, const char *text, uint8_t *out)
{
	size_t n;

	assert_int_equal(noise_channel_seal(c, AD, sizeof(AD), (const uint8_t *)text, strlen(text),
					    out, 512, &n), 0);
	assert_int_equal(n, strlen(text) + NOISE_CHANNEL_OVERHEAD);
	return n;
}

static int open_rec(struct noise_channel *c, const uint8_t *rec, size_t n, char *text)
{
	uint8_t out[512];
	size_t m;
	int rc = noise_channel_open(c, AD, sizeof(AD), rec, n, out, sizeof(out), &m);

	if (rc == 0 && text) {
		memcpy(text, out, m);
		text[m] = 0;
	}
	return rc;
}

static void test_wire_format_by_openssl(void **state)
{
	struct ends e;
	uint8_t rec[3][512], iv[12] = {0}, pt[512];
	size_t n[3];
	EVP_CIPHER_CTX *c;
	int l, l2;

	(void)state;
	ends_open(&e);
	n[0] = seal(&e.a, "first", rec[0]);
	n[1] = seal(&e.a, "second", rec[1]);
	n[2] = seal(&e.a, "third record", rec[2]);
	for (int k = 0; k < 3; k++) {
		/* nonce k little-endian, then the AEAD under (k, the frame header) */
		for (int i = 0; i < 8; i++)
			assert_int_equal(rec[k][i], i == 0 ? k : 0);
		memcpy(iv + 4, rec[k], 8);
		c = EVP_CIPHER_CTX_new();
		assert_int_equal(EVP_DecryptInit_ex(c, EVP_chacha20_poly1305(), NULL, e.b.rx.k, iv), 1);
		assert_int_equal(EVP_DecryptUpdate(c, NULL, &l, AD, sizeof(AD)), 1);
		assert_int_equal(EVP_DecryptUpdate(c, pt, &l, rec[k] + 8, (int)n[k] - 24), 1);
		assert_int_equal(EVP_CIPHER_CTX_ctrl(c, EVP_CTRL_AEAD_SET_TAG, 16,
						     rec[k] + n[k] - 16), 1);
		assert_int_equal(EVP_DecryptFinal_ex(c, pt + l, &l2), 1);
		EVP_CIPHER_CTX_free(c);
		assert_int_equal(l + l2, (int)n[k] - 24);
		assert_memory_equal(pt, k == 0 ? "first" : k == 1 ? "second" : "third record",
				    (size_t)(l + l2));
	}
	noise_channel_wipe(&e.a);
	noise_channel_wipe(&e.b);
	printf("checked: records are nonce (u64 LE: 0, 1, 2) + ChaCha20-Poly1305 under the split "
	       "key with the frame header as AD, as OpenSSL decrypts them\n");
}

static void test_tampering_and_injection(void **state)
{
	struct ends e;
	uint8_t rec[512], bad[512], ad2[sizeof(AD)];
	char text[512];
	size_t n, m;
	int flips = 0;

	(void)state;
	ends_open(&e);
	n = seal(&e.a, "status please", rec);
	for (size_t at = 0; at < n; at++)
		for (int bit = 0; bit < 8; bit += 3) {
			memcpy(bad, rec, n);
			bad[at] ^= (uint8_t)(1u << bit);
			assert_int_equal(open_rec(&e.b, bad, n, NULL), -EBADMSG);
			flips++;
		}
	memcpy(ad2, AD, sizeof(AD));
	ad2[3] ^= 1;	/* another session's header */
	assert_int_equal(noise_channel_open(&e.b, ad2, sizeof(ad2), rec, n, (uint8_t *)text,
					    sizeof(text), &m), -EBADMSG);
	assert_int_equal(open_rec(&e.b, rec, n - 1, NULL), -EBADMSG);	/* cut */
	assert_int_equal(open_rec(&e.b, rec, 23, NULL), -EBADMSG);	/* shorter than a record */
	/* a record of the other direction is not valid this way */
	assert_int_equal(open_rec(&e.a, rec, n, NULL), -EBADMSG);
	/* forged: a huge nonce with a random tag must not move the window */
	memset(bad, 0x77, 40);
	bad[7] = 0x7F;
	assert_int_equal(open_rec(&e.b, bad, 40, NULL), -EBADMSG);
	memset(bad, 0xFF, 8);	/* the reserved nonce */
	assert_int_equal(open_rec(&e.b, bad, 40, NULL), -EBADMSG);
	/* after all that the genuine record still opens, once */
	assert_int_equal(open_rec(&e.b, rec, n, text), 0);
	assert_string_equal(text, "status please");
	assert_int_equal(open_rec(&e.b, rec, n, NULL), -EALREADY);
	noise_channel_wipe(&e.a);
	noise_channel_wipe(&e.b);
	printf("checked: %d bit flips over nonce, ciphertext and tag, a changed header, a cut "
	       "record, a 23-byte one, the wrong direction, a forged nonce 2^63-ish and the "
	       "reserved 2^64-1: all EBADMSG, and the genuine record then opens once (replay: "
	       "EALREADY)\n", flips);
}

static void test_window(void **state)
{
	enum { N = 200 };
	static uint8_t rec[N][64];
	static size_t n[N];
	struct ends e;
	char text[64], want[16];
	int order[N], accepted = 0;

	(void)state;
	ends_open(&e);
	for (int i = 0; i < N; i++) {
		snprintf(want, sizeof(want), "r%d", i);
		n[i] = seal(&e.a, want, rec[i]);
	}
	/* deliver 0..99 reordered within blocks of 32 (inside the window) */
	for (int i = 0; i < 100; i++)
		order[i] = i;
	srand(11);
	for (int b = 0; b < 100; b += 32)
		for (int i = b + (b + 32 > 100 ? 100 - b : 32) - 1; i > b; i--) {
			int j = b + rand() % (i - b + 1), t = order[i];

			order[i] = order[j];
			order[j] = t;
		}
	for (int i = 0; i < 100; i++) {
		assert_int_equal(open_rec(&e.b, rec[order[i]], n[order[i]], text), 0);
		snprintf(want, sizeof(want), "r%d", order[i]);
		assert_string_equal(text, want);
		accepted++;
	}
	for (int i = 36; i < 100; i++)	/* every replay inside the window */
		assert_int_equal(open_rec(&e.b, rec[i], n[i], NULL), -EALREADY);
	for (int i = 0; i < 36; i++)	/* and behind it (top 99, window 64) */
		assert_int_equal(open_rec(&e.b, rec[i], n[i], NULL), -ESTALE);
	/* a jump ahead: 199 arrives, then 150 (in the window) and 120 (beyond it) */
	assert_int_equal(open_rec(&e.b, rec[199], n[199], NULL), 0);
	assert_int_equal(open_rec(&e.b, rec[150], n[150], NULL), 0);
	assert_int_equal(open_rec(&e.b, rec[136], n[136], NULL), 0);	/* 199 - 63 */
	assert_int_equal(open_rec(&e.b, rec[135], n[135], NULL), -ESTALE);	/* 199 - 64 */
	assert_int_equal(open_rec(&e.b, rec[120], n[120], NULL), -ESTALE);
	assert_int_equal(open_rec(&e.b, rec[150], n[150], NULL), -EALREADY);
	noise_channel_wipe(&e.a);
	noise_channel_wipe(&e.b);
	printf("checked: %d records reordered within blocks of 32 all accepted once; replays "
	       "EALREADY; older than %d behind the newest ESTALE (136 accepted, 135 refused "
	       "after 199)\n", accepted, NOISE_CHANNEL_WINDOW);
}

static void test_exhaustion_and_rekey(void **state)
{
	struct ends e;
	uint8_t rec[512];
	char text[512];
	size_t n;

	(void)state;
	ends_open(&e);
	n = seal(&e.b, "before rekey", rec);
	assert_int_equal(open_rec(&e.a, rec, n, text), 0);
	assert_int_equal(noise_channel_rekey(&e.a), 0);
	n = seal(&e.b, "old key", rec);
	assert_int_equal(open_rec(&e.a, rec, n, NULL), -EBADMSG);	/* b has not rekeyed */
	assert_int_equal(noise_channel_rekey(&e.b), 0);
	n = seal(&e.b, "after rekey", rec);
	assert_int_equal(open_rec(&e.a, rec, n, text), 0);
	assert_string_equal(text, "after rekey");
	n = seal(&e.a, "and back", rec);
	assert_int_equal(open_rec(&e.b, rec, n, text), 0);
	assert_string_equal(text, "and back");
	e.a.tx_next = NOISE_NONCE_MAX - 1;
	n = seal(&e.a, "last", rec);
	assert_int_equal(open_rec(&e.b, rec, n, text), 0);
	assert_int_equal(noise_channel_seal(&e.a, NULL, 0, rec, 1, rec, sizeof(rec), &n),
			 -EOVERFLOW);
	assert_int_equal(noise_channel_seal(&e.a, NULL, 0, rec, 100, rec, 100 + 23, &n), -EOVERFLOW);
	noise_channel_wipe(&e.a);
	assert_int_equal(noise_channel_seal(&e.a, NULL, 0, rec, 1, rec, sizeof(rec), &n), -EPROTO);
	noise_channel_wipe(&e.b);
	printf("checked: rekey of both directions (a record under the old key refused, then both "
	       "ways work); the last nonce 2^64-2 is used, then EOVERFLOW; a wiped channel EPROTO\n");
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_wire_format_by_openssl),
		cmocka_unit_test(test_tampering_and_injection),
		cmocka_unit_test(test_window),
		cmocka_unit_test(test_exhaustion_and_rekey),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
