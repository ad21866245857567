/* fuzz_noise_handshake.c - libFuzzer target for the Noise handshake message
 * parser (noise_handshake_read): a deterministic XX or KK handshake between
 * two of our own sides in which one message is replaced by the input. The
 * parser must never crash nor give more payload than it got; it accepts or
 * refuses with EBADMSG, and a refused handshake stays dead; a handshake
 * that accepts every message ends with the same hash on both sides.
 *
 * Input: byte 0 selects the pattern (bit 0) and the message replaced (bits
 * 1-2, modulo the pattern's count); the rest is the message. */
#include <errno.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "common/noise.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void fixed_key(uint8_t k[NOISE_KEY_LEN], uint8_t seed)
{
	for (int i = 0; i < NOISE_KEY_LEN; i++)
		k[i] = (uint8_t)(seed + 37 * i);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	static uint8_t msg[NOISE_MAX_MSG], pay[NOISE_MAX_MSG];
	struct noise_keypair is, rs;
	struct noise_handshake *side[2];
	uint8_t k[NOISE_KEY_LEN];
	enum noise_pattern pat;
	int nmsgs, which, m = 0;
	size_t len, n;

	if (size < 1)
		return 0;
	pat = data[0] & 1 ? NOISE_KK : NOISE_XX;
	nmsgs = pat == NOISE_XX ? 3 : 2;
	which = (data[0] >> 1 & 3) % nmsgs;
	fixed_key(k, 1);
	noise_keypair_from_private(&is, k);
	fixed_key(k, 2);
	noise_keypair_from_private(&rs, k);
	side[0] = noise_handshake_new(pat, NOISE_INITIATOR, (const uint8_t *)"fuzz", 4, &is,
				      pat == NOISE_KK ? rs.pub : NULL);
	side[1] = noise_handshake_new(pat, NOISE_RESPONDER, (const uint8_t *)"fuzz", 4, &rs,
				      pat == NOISE_KK ? is.pub : NULL);
	if (!side[0] || !side[1])
		abort();
	fixed_key(k, 3);
	noise_handshake_fix_ephemeral(side[0], k);
	fixed_key(k, 4);
	noise_handshake_fix_ephemeral(side[1], k);
	for (m = 0; m < nmsgs; m++) {
		struct noise_handshake *w = side[m % 2], *r = side[1 - m % 2];
		const uint8_t *in = msg;
		int rc = noise_handshake_write(w, (const uint8_t *)"payload", 7, msg, sizeof(msg), &len);

		/* only a key accepted from the input (XX message 0's e) can fail a write */
		if (rc == -EBADMSG && m > which)
			break;
		if (rc)
			__builtin_trap();
		if (m == which) {
			in = data + 1;
			len = size - 1;
		}
		rc = noise_handshake_read(r, in, len, pay, sizeof(pay), &n);
		if (rc == -EBADMSG) {
			if (noise_handshake_next(r) != NOISE_FAILED && len <= NOISE_MAX_MSG)
				__builtin_trap();
			if (noise_handshake_read(r, in, len, pay, sizeof(pay), &n) != -EPROTO &&
			    len <= NOISE_MAX_MSG)
				__builtin_trap();
			break;
		}
		if (rc != 0 || n > len)
			__builtin_trap();
	}
	if (m == nmsgs) {
		struct noise_cipher a, b;
		uint8_t h0[NOISE_HASH_LEN], h1[NOISE_HASH_LEN];

		/* every message was accepted: both sides must hold the same h */
		if (noise_handshake_split(side[0], &a, &b, h0) || noise_handshake_split(side[1], &b, &a, h1) ||
		    memcmp(h0, h1, sizeof(h0)))
			__builtin_trap();
	}
	noise_handshake_free(side[0]);
	noise_handshake_free(side[1]);
	return 0;
}
