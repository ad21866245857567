/* scan_seal.c - scan files sealed to the paired hosts' keys (scan_seal.h). */
#include "common/scan_seal.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <sodium.h>

#define SS           crypto_secretstream_xchacha20poly1305
#define SEALED_KEY   (crypto_secretstream_xchacha20poly1305_KEYBYTES + crypto_box_SEALBYTES)
#define RECIP_BYTES  (NOISE_KEY_LEN + SEALED_KEY)
#define PREFIX_BYTES (8 + 2)
#define CT_MAX       (SCAN_SEAL_CHUNK + crypto_secretstream_xchacha20poly1305_ABYTES)

/* read(2) until len bytes or end of file; the count, or -errno. */
static ssize_t read_full(int fd, uint8_t *buf, size_t len)
{
	size_t got = 0;

	while (got < len) {
		ssize_t k = read(fd, buf + got, len - got);

		if (k < 0 && errno == EINTR)
			continue;
		if (k < 0)
			return -errno;
		if (k == 0)
			break;
		got += (size_t)k;
	}
	return (ssize_t)got;
}

static int write_full(int fd, const uint8_t *buf, size_t len)
{
	while (len) {
		ssize_t k = write(fd, buf, len);

		if (k < 0 && errno == EINTR)
			continue;
		if (k <= 0)
			return k < 0 ? -errno : -EIO;
		buf += k;
		len -= (size_t)k;
	}
	return 0;
}

int scan_seal_fd(int in_fd, int out_fd, const uint8_t (*recipients)[NOISE_KEY_LEN], size_t n,
		 struct errbuf *eb)
{
	uint8_t key[crypto_secretstream_xchacha20poly1305_KEYBYTES];
	uint8_t ssh[crypto_secretstream_xchacha20poly1305_HEADERBYTES];
	uint8_t *head, *pt = NULL, *ct = NULL, *next = NULL;
	size_t hlen = PREFIX_BYTES + n * RECIP_BYTES;
	crypto_secretstream_xchacha20poly1305_state st;
	ssize_t len, nlen;
	int rc = 0, first = 1;

	if (n == 0 || n > SCAN_SEAL_MAX_RECIPIENTS)
		return errbuf_set(eb, -EINVAL, "a sealed scan needs 1 to %d paired hosts, not %zu",
				  SCAN_SEAL_MAX_RECIPIENTS, n);
	if (noise_init())
		return errbuf_set(eb, -EIO, "libsodium did not initialise");
	head = malloc(hlen);
	pt = malloc(SCAN_SEAL_CHUNK);
	next = malloc(SCAN_SEAL_CHUNK);
	ct = malloc(4 + CT_MAX);
	if (!head || !pt || !ct || !next) {
		rc = errbuf_set(eb, -ENOMEM, "out of memory");
		goto out;
	}
	crypto_secretstream_xchacha20poly1305_keygen(key);
	memcpy(head, SCAN_SEAL_MAGIC, 8);
	head[8] = SCAN_SEAL_VERSION;
	head[9] = (uint8_t)n;
	for (size_t i = 0; i < n; i++) {
		uint8_t *r = head + PREFIX_BYTES + i * RECIP_BYTES;

		memcpy(r, recipients[i], NOISE_KEY_LEN);
		if (crypto_box_seal(r + NOISE_KEY_LEN, key, sizeof(key), recipients[i]) != 0) {
			rc = errbuf_set(eb, -EINVAL, "paired host key %zu is not a usable X25519 key", i);
			goto out;
		}
	}
	crypto_secretstream_xchacha20poly1305_init_push(&st, ssh, key);
	if ((rc = write_full(out_fd, head, hlen)) < 0 || (rc = write_full(out_fd, ssh, sizeof(ssh))) < 0) {
		errbuf_set(eb, rc, "writing the sealed scan: %s", strerror(-rc));
		goto out;
	}
	/* read one chunk ahead so the last one can carry TAG_FINAL */
	len = read_full(in_fd, pt, SCAN_SEAL_CHUNK);
	while (len >= 0) {
		unsigned long long clen;
		uint8_t tag;

		nlen = len == SCAN_SEAL_CHUNK ? read_full(in_fd, next, SCAN_SEAL_CHUNK) : 0;
		if (nlen < 0) {
			len = nlen;
			break;
		}
		tag = nlen == 0 ? crypto_secretstream_xchacha20poly1305_TAG_FINAL : 0;
		crypto_secretstream_xchacha20poly1305_push(&st, ct + 4, &clen, pt, (unsigned long long)len,
							   first ? head : NULL, first ? hlen : 0, tag);
		first = 0;
		for (int i = 0; i < 4; i++)
			ct[i] = (uint8_t)(clen >> (8 * i));
		if ((rc = write_full(out_fd, ct, 4 + (size_t)clen)) < 0) {
			errbuf_set(eb, rc, "writing the sealed scan: %s", strerror(-rc));
			goto out;
		}
		if (tag)
			break;
		memcpy(pt, next, (size_t)nlen);
		len = nlen;
	}
	if (len < 0)
		rc = errbuf_set(eb, (int)len, "reading the scan: %s", strerror((int)-len));
out:
	sodium_memzero(key, sizeof(key));
	sodium_memzero(&st, sizeof(st));
	if (pt)
		sodium_memzero(pt, SCAN_SEAL_CHUNK);
	if (next)
		sodium_memzero(next, SCAN_SEAL_CHUNK);
	free(head);
	free(pt);
	free(next);
	free(ct);
	return rc;
}

int scan_unseal_fd(int in_fd, int out_fd, const struct noise_keypair *kp, struct errbuf *eb)
{
	uint8_t key[crypto_secretstream_xchacha20poly1305_KEYBYTES];
	uint8_t ssh[crypto_secretstream_xchacha20poly1305_HEADERBYTES];
	uint8_t prefix[PREFIX_BYTES], *head = NULL, *ct = NULL, *pt = NULL;
	crypto_secretstream_xchacha20poly1305_state st;
	size_t n, hlen;
	int rc = 0, found = 0, first = 1, final = 0;

	if (noise_init())
		return errbuf_set(eb, -EIO, "libsodium did not initialise");
	if (read_full(in_fd, prefix, sizeof(prefix)) != (ssize_t)sizeof(prefix) ||
	    memcmp(prefix, SCAN_SEAL_MAGIC, 8) != 0)
		return errbuf_set(eb, -EPROTO, "not a sealed scan (no " SCAN_SEAL_MAGIC " header)");
	if (prefix[8] != SCAN_SEAL_VERSION)
		return errbuf_set(eb, -EPROTO, "sealed scan version %u; this build reads %d",
				  prefix[8], SCAN_SEAL_VERSION);
	n = prefix[9];
	if (n == 0 || n > SCAN_SEAL_MAX_RECIPIENTS)
		return errbuf_set(eb, -EBADMSG, "sealed scan names %zu hosts", n);
	hlen = PREFIX_BYTES + n * RECIP_BYTES;
	head = malloc(hlen);
	ct = malloc(CT_MAX);
	pt = malloc(SCAN_SEAL_CHUNK);
	if (!head || !ct || !pt) {
		rc = errbuf_set(eb, -ENOMEM, "out of memory");
		goto out;
	}
	memcpy(head, prefix, sizeof(prefix));
	if (read_full(in_fd, head + PREFIX_BYTES, hlen - PREFIX_BYTES) != (ssize_t)(hlen - PREFIX_BYTES) ||
	    read_full(in_fd, ssh, sizeof(ssh)) != (ssize_t)sizeof(ssh)) {
		rc = errbuf_set(eb, -EBADMSG, "sealed scan truncated in its header");
		goto out;
	}
	for (size_t i = 0; i < n && !found; i++) {
		const uint8_t *r = head + PREFIX_BYTES + i * RECIP_BYTES;

		if (noise_key_equal(r, kp->pub) &&
		    crypto_box_seal_open(key, r + NOISE_KEY_LEN, SEALED_KEY, kp->pub, kp->priv) == 0)
			found = 1;
	}
	if (!found) {
		rc = errbuf_set(eb, -ENOKEY, "this scan is not sealed to this host's key (pair the "
				"host before the scan is taken)");
		goto out;
	}
	if (crypto_secretstream_xchacha20poly1305_init_pull(&st, ssh, key) != 0) {
		rc = errbuf_set(eb, -EBADMSG, "sealed scan: bad stream header");
		goto out;
	}
	while (!final) {
		uint8_t lb[4];
		unsigned long long mlen;
		uint8_t tag;
		ssize_t k = read_full(in_fd, lb, 4);
		uint32_t clen;

		if (k != 4) {
			rc = errbuf_set(eb, k < 0 ? (int)k : -EBADMSG, "sealed scan truncated: no final "
					"chunk");
			goto out;
		}
		clen = (uint32_t)lb[0] | (uint32_t)lb[1] << 8 | (uint32_t)lb[2] << 16 | (uint32_t)lb[3] << 24;
		if (clen < crypto_secretstream_xchacha20poly1305_ABYTES || clen > CT_MAX ||
		    read_full(in_fd, ct, clen) != (ssize_t)clen) {
			rc = errbuf_set(eb, -EBADMSG, "sealed scan damaged or truncated (chunk of %u bytes)",
					clen);
			goto out;
		}
		if (crypto_secretstream_xchacha20poly1305_pull(&st, pt, &mlen, &tag, ct, clen,
							       first ? head : NULL, first ? hlen : 0) != 0) {
			rc = errbuf_set(eb, -EBADMSG, "sealed scan damaged, reordered or forged");
			goto out;
		}
		first = 0;
		final = tag == crypto_secretstream_xchacha20poly1305_TAG_FINAL;
		if ((rc = write_full(out_fd, pt, (size_t)mlen)) < 0) {
			errbuf_set(eb, rc, "writing the scan: %s", strerror(-rc));
			goto out;
		}
	}
	{
		uint8_t extra;

		if (read_full(in_fd, &extra, 1) != 0)
			rc = errbuf_set(eb, -EBADMSG, "sealed scan: bytes after the final chunk");
	}
out:
	sodium_memzero(key, sizeof(key));
	sodium_memzero(&st, sizeof(st));
	if (pt)
		sodium_memzero(pt, SCAN_SEAL_CHUNK);
	free(head);
	free(ct);
	free(pt);
	return rc;
}
