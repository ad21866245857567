/* noise.h - the Noise protocol framework (revision 34) for the two patterns
 * the link needs, Noise_XX_25519_ChaChaPoly_SHA256 (pairing) and
 * Noise_KK_25519_ChaChaPoly_SHA256 (every session between paired peers):
 * CipherState, SymmetricState (HMAC-SHA256 HKDF) and a HandshakeState driven
 * by the pattern's tokens. The primitives are libsodium's (X25519,
 * ChaCha20-Poly1305 IETF, SHA-256, HMAC-SHA256); nothing here is home-made
 * beyond the state machine of the specification.
 *
 * Errors are negative errno codes: -EINVAL bad argument, -EPROTO a call out
 * of turn (writing when the pattern says read, using a failed handshake),
 * -EMSGSIZE a message over NOISE_MAX_MSG or a buffer too small, -EBADMSG a
 * message that is malformed or does not authenticate (the handshake is then
 * dead: every later call returns -EPROTO), -EOVERFLOW nonce exhausted.
 * Secrets live in the structures and are wiped by the _free/_wipe calls.
 * Not thread-safe: one state per thread. */
#ifndef COMMON_NOISE_H
#define COMMON_NOISE_H

#include <stddef.h>
#include <stdint.h>

#define NOISE_KEY_LEN     32	/* X25519 keys and cipher keys */
#define NOISE_HASH_LEN    32	/* SHA-256 */
#define NOISE_TAG_LEN     16	/* Poly1305 */
#define NOISE_MAX_MSG     65535	/* the specification's message limit */
#define NOISE_NONCE_MAX   UINT64_MAX	/* reserved by the specification: never used */

enum noise_pattern { NOISE_XX, NOISE_KK };
enum noise_role { NOISE_INITIATOR, NOISE_RESPONDER };
/* What the handshake expects next. */
enum noise_action { NOISE_WRITE, NOISE_READ, NOISE_SPLIT, NOISE_DONE, NOISE_FAILED };

/* A static or ephemeral X25519 key pair. */
struct noise_keypair {
	uint8_t priv[NOISE_KEY_LEN];
	uint8_t pub[NOISE_KEY_LEN];
};

/* CipherState: a key and the implicit nonce counter n. */
struct noise_cipher {
	uint8_t k[NOISE_KEY_LEN];
	uint64_t n;
	int has_key;
};

/* Initialises libsodium (idempotent, thread-safe); 0 or -EIO. Every other
 * call does it too; call it first in a program that forks. */
int noise_init(void);

/* A fresh random key pair (0 or -EIO), or the pair of a given private key. */
int noise_keypair_generate(struct noise_keypair *kp);
int noise_keypair_from_private(struct noise_keypair *kp, const uint8_t priv[NOISE_KEY_LEN]);
void noise_keypair_wipe(struct noise_keypair *kp);
/* Constant-time equality of two public keys (1 equal, 0 not). */
int noise_key_equal(const uint8_t a[NOISE_KEY_LEN], const uint8_t b[NOISE_KEY_LEN]);

/* The protocol name of a pattern ("Noise_XX_25519_ChaChaPoly_SHA256"). */
const char *noise_protocol_name(enum noise_pattern p);

/* CipherState operations, as in the specification. With no key, encrypt and
 * decrypt copy the text (out may equal in). out needs len + NOISE_TAG_LEN
 * bytes (encrypt) or len - NOISE_TAG_LEN (decrypt); *outlen gets the size.
 * The _at variants take the nonce explicitly and leave n alone (the link
 * sends it in each frame); the plain ones use n and advance it. */
void noise_cipher_init(struct noise_cipher *cs, const uint8_t k[NOISE_KEY_LEN]);
int noise_cipher_encrypt(struct noise_cipher *cs, const uint8_t *ad, size_t adlen,
			 const uint8_t *in, size_t len, uint8_t *out, size_t outcap, size_t *outlen);
int noise_cipher_decrypt(struct noise_cipher *cs, const uint8_t *ad, size_t adlen,
			 const uint8_t *in, size_t len, uint8_t *out, size_t outcap, size_t *outlen);
int noise_cipher_encrypt_at(const struct noise_cipher *cs, uint64_t nonce, const uint8_t *ad,
			    size_t adlen, const uint8_t *in, size_t len, uint8_t *out,
			    size_t outcap, size_t *outlen);
int noise_cipher_decrypt_at(const struct noise_cipher *cs, uint64_t nonce, const uint8_t *ad,
			    size_t adlen, const uint8_t *in, size_t len, uint8_t *out,
			    size_t outcap, size_t *outlen);
/* Rekey(): k = first 32 bytes of ENCRYPT(k, 2^64-1, "", 32 zero bytes). */
int noise_cipher_rekey(struct noise_cipher *cs);
void noise_cipher_wipe(struct noise_cipher *cs);

struct noise_handshake;

/* A handshake of pattern p in role r. `s` is our static key pair (copied;
 * required by both patterns). `rs` is the peer's static public key: required
 * for KK, must be NULL for XX (it is learnt from the handshake). The prologue
 * (may be NULL if plen is 0) is bound into the handshake hash: both sides
 * must give the same bytes. Returns NULL with errno EINVAL or ENOMEM. Free
 * with noise_handshake_free. */
struct noise_handshake *noise_handshake_new(enum noise_pattern p, enum noise_role r,
					    const uint8_t *prologue, size_t plen,
					    const struct noise_keypair *s,
					    const uint8_t rs[NOISE_KEY_LEN]);
/* Test seam: use this ephemeral private key instead of a random one (the
 * published vectors fix it). Before the first message only; 0 or -EPROTO. */
int noise_handshake_fix_ephemeral(struct noise_handshake *hs, const uint8_t priv[NOISE_KEY_LEN]);
enum noise_action noise_handshake_next(const struct noise_handshake *hs);

/* WriteMessage: the next handshake message with `payload` into out (outcap
 * bytes; NOISE_MAX_MSG always suffices). */
int noise_handshake_write(struct noise_handshake *hs, const uint8_t *payload, size_t plen,
			  uint8_t *out, size_t outcap, size_t *outlen);
/* ReadMessage: parses and authenticates a peer's message (untrusted bytes of
 * any length) and gives its payload (pcap bytes; NOISE_MAX_MSG suffices).
 * A wrong length, a low-order public key or a failed tag is -EBADMSG and
 * kills the handshake. */
int noise_handshake_read(struct noise_handshake *hs, const uint8_t *msg, size_t mlen,
			 uint8_t *payload, size_t pcap, size_t *plen);
/* Split(): once next() says NOISE_SPLIT, the two transport ciphers (ours to
 * send with, ours to receive with) and the handshake hash h (channel binding).
 * The handshake's own secrets are wiped; only _remote_static and _free
 * remain usable. */
int noise_handshake_split(struct noise_handshake *hs, struct noise_cipher *send,
			  struct noise_cipher *recv, uint8_t h[NOISE_HASH_LEN]);
/* The peer's static public key once known (XX: after its `s` token; KK: from
 * the start); 0 or -ENODATA. */
int noise_handshake_remote_static(const struct noise_handshake *hs, uint8_t rs[NOISE_KEY_LEN]);
/* The current handshake hash h (the final one after the last message). */
void noise_handshake_hash(const struct noise_handshake *hs, uint8_t h[NOISE_HASH_LEN]);
/* Wipes every secret and frees; accepts NULL. */
void noise_handshake_free(struct noise_handshake *hs);

#endif
