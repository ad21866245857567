/* scan_seal.h - a scan file encrypted at rest (issue 11, step 4): the bytes
 * are a libsodium crypto_secretstream_xchacha20poly1305 stream under a
 * random key made for this file, and that key is sealed (crypto_box_seal)
 * to each paired host's X25519 public key, so only those hosts can read it.
 * Not used by the store yet.
 *
 * Format (integers little-endian):
 *   "SCANSEAL" | version u8 (1) | recipients u8 (1..SCAN_SEAL_MAX_RECIPIENTS)
 *   per recipient: public key (32) | sealed file key (32 + crypto_box_SEALBYTES)
 *   secretstream header (24)
 *   chunks: length u32 of the ciphertext that follows | ciphertext of at most
 *   SCAN_SEAL_CHUNK plaintext bytes; the first chunk's associated data is
 *   everything before the stream header, the last chunk carries TAG_FINAL.
 * Truncation, reordering, a changed byte anywhere, or a missing final chunk
 * is refused (-EBADMSG) by scan_unseal_fd. */
#ifndef COMMON_SCAN_SEAL_H
#define COMMON_SCAN_SEAL_H

#include <stddef.h>
#include <stdint.h>

#include "common/errbuf.h"
#include "common/noise.h"

#define SCAN_SEAL_MAGIC          "SCANSEAL"
#define SCAN_SEAL_VERSION        1
#define SCAN_SEAL_MAX_RECIPIENTS 32
#define SCAN_SEAL_CHUNK          65536

/* Reads in_fd to its end and writes the sealed file to out_fd for the n
 * recipients' public keys. 0 or -errno (eb says which side failed). The
 * file key is wiped before returning. */
int scan_seal_fd(int in_fd, int out_fd, const uint8_t (*recipients)[NOISE_KEY_LEN], size_t n,
		 struct errbuf *eb);
/* Decrypts a sealed file from in_fd with our key pair into out_fd. -ENOKEY
 * if it is not sealed to us, -EBADMSG if damaged, truncated or forged,
 * -EPROTO not a sealed scan / unknown version. out_fd may have received
 * part of the plaintext on failure: write to a temporary and rename only
 * on success. */
int scan_unseal_fd(int in_fd, int out_fd, const struct noise_keypair *kp, struct errbuf *eb);

#endif
