/* noise_channel.h - the encrypted records of a session after its Noise
 * handshake: each record is an explicit 64-bit counter nonce (little-endian)
 * followed by the ChaCha20-Poly1305 ciphertext of the payload under that
 * nonce, with caller-given associated data (the frame header, so that it
 * cannot be changed either). Receiving keeps a sliding window of the last
 * NOISE_CHANNEL_WINDOW nonces: a record is accepted once, within the window
 * in any order; a replay or a record older than the window is refused, and
 * the window only moves for records that authenticate (so injected garbage
 * with a huge nonce cannot push genuine records out).
 *
 * The link's sessions between paired peers carry every message as one
 * record (common/link_secure.c, PROTOCOL.md section 7). Not thread-safe:
 * one channel per link thread. */
#ifndef COMMON_NOISE_CHANNEL_H
#define COMMON_NOISE_CHANNEL_H

#include <stddef.h>
#include <stdint.h>

#include "common/noise.h"

#define NOISE_CHANNEL_NONCE_LEN 8
#define NOISE_CHANNEL_OVERHEAD  (NOISE_CHANNEL_NONCE_LEN + NOISE_TAG_LEN)
#define NOISE_CHANNEL_WINDOW    64	/* nonces tracked behind the newest */

struct noise_channel {
	struct noise_cipher tx, rx;	/* from noise_handshake_split */
	uint64_t tx_next;		/* nonce of the next record sent */
	uint64_t rx_top;		/* newest nonce accepted (valid if rx_any) */
	uint64_t rx_seen;		/* bit i: rx_top - i accepted */
	int rx_any;
};

/* Takes the two ciphers of a split handshake (copied; wipe the originals). */
void noise_channel_init(struct noise_channel *ch, const struct noise_cipher *tx,
			const struct noise_cipher *rx);
/* Seals len bytes into out (len + NOISE_CHANNEL_OVERHEAD bytes, outcap):
 * 0, -EMSGSIZE, or -EOVERFLOW when the nonces are used up (never reuses). */
int noise_channel_seal(struct noise_channel *ch, const uint8_t *ad, size_t adlen,
		       const uint8_t *in, size_t len, uint8_t *out, size_t outcap, size_t *outlen);
/* Opens a record (untrusted bytes): 0 with the payload in out; -EBADMSG
 * short or not authentic; -EALREADY a replay; -ESTALE older than the
 * window; -EMSGSIZE out too small. Only 0 changes the channel. */
int noise_channel_open(struct noise_channel *ch, const uint8_t *ad, size_t adlen,
		       const uint8_t *in, size_t len, uint8_t *out, size_t outcap, size_t *outlen);
/* Both directions' Rekey() (Noise section 11.3); both sides must call it at
 * the same point of the conversation. Nonces and the window carry on. */
int noise_channel_rekey(struct noise_channel *ch);
void noise_channel_wipe(struct noise_channel *ch);

#endif
