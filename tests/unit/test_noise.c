/* test_noise.c - the Noise XX/KK implementation against the published
 * cacophony test vectors (every message byte, the handshake hash), and its
 * refusals: tampered, truncated, oversized and out-of-turn messages, a wrong
 * prologue or static key, low-order keys, nonce exhaustion; rekey against
 * OpenSSL's ChaCha20-Poly1305 as an independent implementation. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <errno.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include <cjson/cJSON.h>
#include <openssl/evp.h>

#include "common/noise.h"

#define VECTORS_REL "data/noise/cacophony-vectors.json"

static size_t unhex(const char *s, uint8_t *out, size_t cap)
{
	size_t n = strlen(s) / 2;

	assert_true(strlen(s) % 2 == 0 && n <= cap);
	for (size_t i = 0; i < n; i++) {
		unsigned v;

		assert_int_equal(sscanf(s + 2 * i, "%2x", &v), 1);
		out[i] = (uint8_t)v;
	}
	return n;
}

static const char *jstr(const cJSON *o, const char *key)
{
	const cJSON *v = cJSON_GetObjectItemCaseSensitive(o, key);

	return cJSON_IsString(v) ? v->valuestring : NULL;
}

static cJSON *load_vectors(char *path, size_t pathcap)
{
	const char *shared = getenv("SHARED_DIR") ? getenv("SHARED_DIR") : "../shared";
	FILE *f;
	char *buf;
	long len;
	cJSON *root;

	snprintf(path, pathcap, "%s/%s", shared, VECTORS_REL);
	f = fopen(path, "rb");
	if (!f)
		return NULL;
	fseek(f, 0, SEEK_END);
	len = ftell(f);
	rewind(f);
	buf = malloc((size_t)len + 1);
	assert_non_null(buf);
	assert_int_equal(fread(buf, 1, (size_t)len, f), (size_t)len);
	buf[len] = 0;
	fclose(f);
	root = cJSON_Parse(buf);
	free(buf);
	assert_non_null(root);
	return root;
}

/* Runs one vector with our implementation on both sides; returns the number
 * of message bytes compared. */
static size_t run_vector(const cJSON *v, enum noise_pattern pat)
{
	uint8_t prologue[256], key[NOISE_KEY_LEN], rs[NOISE_KEY_LEN], h[NOISE_HASH_LEN];
	uint8_t want[NOISE_MAX_MSG], got[NOISE_MAX_MSG], pl[NOISE_MAX_MSG], pay[NOISE_MAX_MSG];
	struct noise_keypair is, rsk;
	struct noise_handshake *side[2];
	struct noise_cipher send[2], recv[2];
	const cJSON *msgs = cJSON_GetObjectItemCaseSensitive(v, "messages"), *m;
	size_t plen, wlen, glen, n, bytes = 0;
	int i = 0, split = 0;

	unhex(jstr(v, "init_static"), key, sizeof(key));
	assert_int_equal(noise_keypair_from_private(&is, key), 0);
	unhex(jstr(v, "resp_static"), key, sizeof(key));
	assert_int_equal(noise_keypair_from_private(&rsk, key), 0);
	plen = unhex(jstr(v, "init_prologue"), prologue, sizeof(prologue));
	if (pat == NOISE_KK) {
		/* the vector's remote statics are the peers' public keys */
		unhex(jstr(v, "init_remote_static"), rs, sizeof(rs));
		assert_memory_equal(rs, rsk.pub, NOISE_KEY_LEN);
		unhex(jstr(v, "resp_remote_static"), rs, sizeof(rs));
		assert_memory_equal(rs, is.pub, NOISE_KEY_LEN);
	}
	side[0] = noise_handshake_new(pat, NOISE_INITIATOR, prologue, plen, &is,
				      pat == NOISE_KK ? rsk.pub : NULL);
	plen = unhex(jstr(v, "resp_prologue"), prologue, sizeof(prologue));
	side[1] = noise_handshake_new(pat, NOISE_RESPONDER, prologue, plen, &rsk,
				      pat == NOISE_KK ? is.pub : NULL);
	assert_non_null(side[0]);
	assert_non_null(side[1]);
	unhex(jstr(v, "init_ephemeral"), key, sizeof(key));
	assert_int_equal(noise_handshake_fix_ephemeral(side[0], key), 0);
	unhex(jstr(v, "resp_ephemeral"), key, sizeof(key));
	assert_int_equal(noise_handshake_fix_ephemeral(side[1], key), 0);

	cJSON_ArrayForEach(m, msgs) {
		int w = i % 2, r = 1 - w;	/* the initiator sends the even messages */

		plen = unhex(jstr(m, "payload"), pl, sizeof(pl));
		wlen = unhex(jstr(m, "ciphertext"), want, sizeof(want));
		if (!split) {
			assert_int_equal(noise_handshake_next(side[w]), NOISE_WRITE);
			assert_int_equal(noise_handshake_next(side[r]), NOISE_READ);
			assert_int_equal(noise_handshake_write(side[w], pl, plen, got, sizeof(got), &glen), 0);
			assert_int_equal(glen, wlen);
			assert_memory_equal(got, want, wlen);
			assert_int_equal(noise_handshake_read(side[r], got, glen, pay, sizeof(pay), &n), 0);
			if (noise_handshake_next(side[0]) == NOISE_SPLIT) {
				uint8_t hr[NOISE_HASH_LEN];

				assert_int_equal(noise_handshake_next(side[1]), NOISE_SPLIT);
				unhex(jstr(v, "handshake_hash"), h, sizeof(h));
				assert_int_equal(noise_handshake_split(side[0], &send[0], &recv[0], hr), 0);
				assert_memory_equal(hr, h, NOISE_HASH_LEN);
				assert_int_equal(noise_handshake_split(side[1], &send[1], &recv[1], hr), 0);
				assert_memory_equal(hr, h, NOISE_HASH_LEN);
				assert_int_equal(noise_handshake_next(side[0]), NOISE_DONE);
				split = 1;
			}
		} else {
			assert_int_equal(noise_cipher_encrypt(&send[w], NULL, 0, pl, plen, got,
							      sizeof(got), &glen), 0);
			assert_int_equal(glen, wlen);
			assert_memory_equal(got, want, wlen);
			assert_int_equal(noise_cipher_decrypt(&recv[r], NULL, 0, got, glen, pay,
							      sizeof(pay), &n), 0);
		}
		assert_int_equal(n, plen);
		assert_memory_equal(pay, pl, plen);
		bytes += wlen;
		i++;
	}
	assert_true(split);
	/* XX: each side learnt the other's static key from the handshake */
	assert_int_equal(noise_handshake_remote_static(side[0], key), 0);
	assert_memory_equal(key, rsk.pub, NOISE_KEY_LEN);
	assert_int_equal(noise_handshake_remote_static(side[1], key), 0);
	assert_memory_equal(key, is.pub, NOISE_KEY_LEN);
	noise_handshake_free(side[0]);
	noise_handshake_free(side[1]);
	return bytes;
}

static void test_cacophony_vectors(void **state)
{
	char path[512];
	cJSON *root = load_vectors(path, sizeof(path)), *v;
	int count[2] = {0, 0};
	size_t bytes = 0;

	(void)state;
	if (!root) {
		printf("skip: the Noise test vectors %s are not present (SHARED_DIR)\n", path);
		skip();
		return;
	}
	cJSON_ArrayForEach(v, cJSON_GetObjectItemCaseSensitive(root, "vectors")) {
		const char *name = jstr(v, "protocol_name");

		/* psk vectors are for other patterns; none may slip in unnoticed */
		if (!name || cJSON_GetObjectItemCaseSensitive(v, "init_psks"))
			continue;
		for (int p = NOISE_XX; p <= NOISE_KK; p++)
			if (strcmp(name, noise_protocol_name(p)) == 0) {
				bytes += run_vector(v, p);
				count[p]++;
			}
	}
	cJSON_Delete(root);
	assert_true(count[NOISE_XX] >= 1);
	assert_true(count[NOISE_KK] >= 1);
	printf("checked: %d XX and %d KK vectors of %s: every handshake and transport "
	       "message byte-identical (%zu bytes), payloads decrypted on the other side, "
	       "the handshake hash on both sides, XX's learnt static keys\n",
	       count[NOISE_XX], count[NOISE_KK], path, bytes);
}

/* A pair of fresh handshakes with random keys. */
struct pair {
	struct noise_keypair is, rs;
	struct noise_handshake *i, *r;
};

static void pair_new(struct pair *p, enum noise_pattern pat, const char *pro_i, const char *pro_r)
{
	assert_int_equal(noise_keypair_generate(&p->is), 0);
	assert_int_equal(noise_keypair_generate(&p->rs), 0);
	p->i = noise_handshake_new(pat, NOISE_INITIATOR, (const uint8_t *)pro_i, strlen(pro_i),
				   &p->is, pat == NOISE_KK ? p->rs.pub : NULL);
	p->r = noise_handshake_new(pat, NOISE_RESPONDER, (const uint8_t *)pro_r, strlen(pro_r),
				   &p->rs, pat == NOISE_KK ? p->is.pub : NULL);
	assert_non_null(p->i);
	assert_non_null(p->r);
}

static void pair_free(struct pair *p)
{
	noise_handshake_free(p->i);
	noise_handshake_free(p->r);
}

/* Drives the handshake; flips bit `bit` of byte `at` of message `which`
 * (-1: none). Returns the index of the message whose read failed, or -1. */
static int drive(struct pair *p, int which, size_t at, int bit, size_t *msglen)
{
	uint8_t msg[NOISE_MAX_MSG], pay[NOISE_MAX_MSG];
	size_t len, n;
	int k = 0;

	while (noise_handshake_next(p->i) != NOISE_SPLIT) {
		struct noise_handshake *w = k % 2 ? p->r : p->i, *rd = k % 2 ? p->i : p->r;
		int rc = noise_handshake_write(w, (const uint8_t *)"hi", 2, msg, sizeof(msg), &len);

		if (rc)
			return k;	/* a write can fail too: DH with a bad key */
		if (msglen && k == which)
			*msglen = len;
		if (k == which)
			msg[at % len] ^= (uint8_t)(1u << bit);
		rc = noise_handshake_read(rd, msg, len, pay, sizeof(pay), &n);
		if (rc) {
			assert_int_equal(rc, -EBADMSG);
			assert_int_equal(noise_handshake_next(rd), NOISE_FAILED);
			assert_int_equal(noise_handshake_read(rd, msg, len, pay, sizeof(pay), &n),
					 -EPROTO);
			return k;
		}
		k++;
	}
	return -1;
}

static void test_tampering_is_detected(void **state)
{
	int cases = 0;

	(void)state;
	for (int pat = NOISE_XX; pat <= NOISE_KK; pat++) {
		struct pair p;
		size_t len[3] = {0, 0, 0};
		int nmsgs = pat == NOISE_XX ? 3 : 2;

		pair_new(&p, pat, "scanstation", "scanstation");
		assert_int_equal(drive(&p, 99, 0, 0, NULL), -1);	/* untouched: succeeds */
		pair_free(&p);
		for (int m = 0; m < nmsgs; m++) {
			pair_new(&p, pat, "scanstation", "scanstation");
			assert_int_equal(drive(&p, m, 0, 0, &len[m]), pat == NOISE_XX && m == 0 ? 1 : m);
			pair_free(&p);
			/* every byte of the message, one bit each */
			for (size_t at = 0; at < len[m]; at++) {
				int failed;

				pair_new(&p, pat, "scanstation", "scanstation");
				failed = drive(&p, m, at, (int)(at % 8), NULL);
				/* XX's first message is unauthenticated (e + plain payload):
				 * the tampering shows in the next one */
				if (pat == NOISE_XX && m == 0)
					assert_int_equal(failed, 1);
				else
					assert_int_equal(failed, m);
				pair_free(&p);
				cases++;
			}
		}
	}
	printf("checked: %d single-bit flips (every byte of every XX and KK handshake message) "
	       "each fail the handshake with EBADMSG at that message (XX message 1 for a flip in "
	       "the unauthenticated message 0), and the failed state refuses further use\n", cases);
}

static void test_wrong_prologue_or_key(void **state)
{
	struct pair p;
	struct noise_keypair mitm;
	uint8_t msg[NOISE_MAX_MSG], pay[64];
	size_t len, n;

	(void)state;
	pair_new(&p, NOISE_XX, "scanstation v1", "scanstation v2");
	assert_int_equal(drive(&p, -1, 0, 0, NULL), 1);
	pair_free(&p);
	pair_new(&p, NOISE_KK, "scanstation v1", "scanstation v2");
	assert_int_equal(drive(&p, -1, 0, 0, NULL), 0);
	pair_free(&p);
	/* KK: the responder expects another initiator (a man in the middle with
	 * its own static key) */
	pair_new(&p, NOISE_KK, "", "");
	assert_int_equal(noise_keypair_generate(&mitm), 0);
	noise_handshake_free(p.r);
	p.r = noise_handshake_new(NOISE_KK, NOISE_RESPONDER, NULL, 0, &p.rs, mitm.pub);
	assert_non_null(p.r);
	assert_int_equal(noise_handshake_write(p.i, NULL, 0, msg, sizeof(msg), &len), 0);
	assert_int_equal(noise_handshake_read(p.r, msg, len, pay, sizeof(pay), &n), -EBADMSG);
	pair_free(&p);
	printf("checked: a prologue mismatch fails XX at message 1 and KK at message 0; a KK "
	       "responder expecting another static key refuses message 0\n");
}

static void test_bad_lengths_and_turns(void **state)
{
	struct pair p;
	uint8_t msg[NOISE_MAX_MSG + 1], pay[NOISE_MAX_MSG];
	size_t len, n;

	(void)state;
	pair_new(&p, NOISE_KK, "", "");
	/* out of turn */
	assert_int_equal(noise_handshake_read(p.i, msg, 64, pay, sizeof(pay), &n), -EPROTO);
	assert_int_equal(noise_handshake_write(p.r, NULL, 0, msg, sizeof(msg), &len), -EPROTO);
	assert_int_equal(noise_handshake_split(p.i, NULL, NULL, NULL), -EPROTO);
	/* a payload too big for one message, and a buffer too small: no state change */
	assert_int_equal(noise_handshake_write(p.i, pay, NOISE_MAX_MSG - 47, msg, sizeof(msg), &len),
			 -EMSGSIZE);
	assert_int_equal(noise_handshake_write(p.i, pay, 10, msg, 32 + 10 + 16 - 1, &len),
			 -EMSGSIZE);
	assert_int_equal(noise_handshake_write(p.i, pay, 10, msg, sizeof(msg), &len), 0);
	assert_int_equal(len, 32 + 10 + 16);
	/* payload buffer too small: refused without killing the handshake */
	assert_int_equal(noise_handshake_read(p.r, msg, len, pay, 9, &n), -EMSGSIZE);
	assert_int_equal(noise_handshake_next(p.r), NOISE_READ);
	/* too long for Noise, then truncated below e + tag */
	assert_int_equal(noise_handshake_read(p.r, msg, NOISE_MAX_MSG + 1, pay, sizeof(pay), &n),
			 -EBADMSG);
	assert_int_equal(noise_handshake_read(p.r, msg, 47, pay, sizeof(pay), &n), -EBADMSG);
	assert_int_equal(noise_handshake_next(p.r), NOISE_FAILED);
	pair_free(&p);
	/* a low-order (all-zero) ephemeral key is refused at its DH */
	pair_new(&p, NOISE_KK, "", "");
	assert_int_equal(noise_handshake_write(p.i, NULL, 0, msg, sizeof(msg), &len), 0);
	memset(msg, 0, NOISE_KEY_LEN);
	assert_int_equal(noise_handshake_read(p.r, msg, len, pay, sizeof(pay), &n), -EBADMSG);
	pair_free(&p);
	/* bad arguments */
	assert_null(noise_handshake_new(NOISE_KK, NOISE_INITIATOR, NULL, 0, &p.is, NULL));
	assert_int_equal(errno, EINVAL);
	assert_null(noise_handshake_new(NOISE_XX, NOISE_INITIATOR, NULL, 0, &p.is, p.rs.pub));
	assert_null(noise_handshake_new(NOISE_XX, NOISE_INITIATOR, NULL, 3, &p.is, NULL));
	printf("checked: out-of-turn read/write/split -> EPROTO; oversized payload and small "
	       "buffers -> EMSGSIZE without a state change; over 65535 bytes, truncated and "
	       "low-order-key messages -> EBADMSG and a dead handshake; bad arguments -> EINVAL\n");
}

/* ChaCha20-Poly1305 (RFC 8439) by OpenSSL, for the rekey check. */
static void openssl_encrypt(const uint8_t k[32], uint64_t n, const uint8_t *in, int len,
			    uint8_t *out)
{
	EVP_CIPHER_CTX *c = EVP_CIPHER_CTX_new();
	uint8_t iv[12] = {0};
	int l;

	for (int i = 0; i < 8; i++)
		iv[4 + i] = (uint8_t)(n >> (8 * i));
	assert_int_equal(EVP_EncryptInit_ex(c, EVP_chacha20_poly1305(), NULL, k, iv), 1);
	assert_int_equal(EVP_EncryptUpdate(c, out, &l, in, len), 1);
	assert_int_equal(EVP_EncryptFinal_ex(c, out + l, &l), 1);
	assert_int_equal(EVP_CIPHER_CTX_ctrl(c, EVP_CTRL_AEAD_GET_TAG, 16, out + len), 1);
	EVP_CIPHER_CTX_free(c);
}

static void test_cipher_nonces_and_rekey(void **state)
{
	struct noise_cipher a, b, none = {{0}, 0, 0};
	uint8_t k[32], zeros[32] = {0}, ref[48], ct[64], pt[64];
	size_t n;

	(void)state;
	for (int i = 0; i < 32; i++)
		k[i] = (uint8_t)(i * 7 + 1);
	noise_cipher_init(&a, k);
	noise_cipher_init(&b, k);
	/* the explicit nonce matches OpenSSL's IETF nonce layout */
	assert_int_equal(noise_cipher_encrypt_at(&a, 0x0102030405060708ull, NULL, 0, zeros, 32, ct,
						 sizeof(ct), &n), 0);
	openssl_encrypt(k, 0x0102030405060708ull, zeros, 32, ref);
	assert_memory_equal(ct, ref, 48);
	assert_int_equal(noise_cipher_decrypt_at(&b, 0x0102030405060709ull, NULL, 0, ct, n, pt,
						 sizeof(pt), &n), -EBADMSG);
	assert_int_equal(noise_cipher_encrypt_at(&a, NOISE_NONCE_MAX, NULL, 0, zeros, 1, ct,
						 sizeof(ct), &n), -EOVERFLOW);
	a.n = NOISE_NONCE_MAX;
	assert_int_equal(noise_cipher_encrypt(&a, NULL, 0, zeros, 1, ct, sizeof(ct), &n), -EOVERFLOW);
	a.n = 0;
	/* rekey = first 32 bytes of ENCRYPT(k, 2^64-1, "", zeros) */
	openssl_encrypt(k, NOISE_NONCE_MAX, zeros, 32, ref);
	assert_int_equal(noise_cipher_rekey(&a), 0);
	assert_memory_equal(a.k, ref, 32);
	assert_int_equal(noise_cipher_encrypt(&a, NULL, 0, (const uint8_t *)"scan", 4, ct,
					      sizeof(ct), &n), 0);
	assert_int_equal(noise_cipher_decrypt(&b, NULL, 0, ct, n, pt, sizeof(pt), &n), -EBADMSG);
	assert_int_equal(noise_cipher_rekey(&b), 0);
	assert_int_equal(noise_cipher_decrypt(&b, NULL, 0, ct, 20, pt, sizeof(pt), &n), 0);
	assert_memory_equal(pt, "scan", 4);
	/* no key: the text passes unchanged; a short ciphertext is refused */
	assert_int_equal(noise_cipher_encrypt(&none, NULL, 0, (const uint8_t *)"ab", 2, ct,
					      sizeof(ct), &n), 0);
	assert_int_equal(n, 2);
	assert_int_equal(noise_cipher_decrypt(&b, NULL, 0, ct, 15, pt, sizeof(pt), &n), -EBADMSG);
	noise_cipher_wipe(&a);
	assert_memory_equal(a.k, zeros, 32);
	assert_int_equal(a.has_key, 0);
	printf("checked: explicit 64-bit nonce = OpenSSL ChaCha20-Poly1305 IETF; wrong nonce "
	       "-> EBADMSG; nonce 2^64-1 -> EOVERFLOW; rekey = OpenSSL's ENCRYPT(k, 2^64-1, "
	       "zeros) and both sides agree after it; wipe zeroes the key\n");
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_cacophony_vectors),
		cmocka_unit_test(test_tampering_is_detected),
		cmocka_unit_test(test_wrong_prologue_or_key),
		cmocka_unit_test(test_bad_lengths_and_turns),
		cmocka_unit_test(test_cipher_nonces_and_rekey),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
