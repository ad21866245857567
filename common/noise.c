/* noise.c - Noise_XX / Noise_KK _25519_ChaChaPoly_SHA256 on libsodium,
 * following the Noise specification revision 34, sections 5 (processing
 * rules) and 7 (patterns); see noise.h for the contract. */
#include "common/noise.h"

#include <errno.h>
#include <string.h>

#include <sodium.h>

/* The pattern tokens of section 7. */
enum tok { T_END, T_E, T_S, T_EE, T_ES, T_SE, T_SS };

#define MAX_MSGS   3
#define MAX_TOKENS 5

struct pattern {
	const char *name;
	int pre_init_s, pre_resp_s;	/* pre-message "s" on each side */
	int nmsgs;
	enum tok msgs[MAX_MSGS][MAX_TOKENS];
};

static const struct pattern patterns[] = {
	[NOISE_XX] = { "Noise_XX_25519_ChaChaPoly_SHA256", 0, 0, 3,
		       { { T_E }, { T_E, T_EE, T_S, T_ES }, { T_S, T_SE } } },
	[NOISE_KK] = { "Noise_KK_25519_ChaChaPoly_SHA256", 1, 1, 2,
		       { { T_E, T_ES, T_SS }, { T_E, T_EE, T_SE } } },
};

struct noise_handshake {
	const struct pattern *pat;
	enum noise_role role;
	struct noise_cipher cs;		/* SymmetricState: cs, ck, h */
	uint8_t ck[NOISE_HASH_LEN];
	uint8_t h[NOISE_HASH_LEN];
	struct noise_keypair s, e;
	uint8_t rs[NOISE_KEY_LEN], re[NOISE_KEY_LEN];
	int has_e, e_fixed, has_rs, has_re;
	int msg;			/* index of the next message */
	int failed, split;
};

int noise_init(void)
{
	return sodium_init() < 0 ? -EIO : 0;
}

int noise_keypair_from_private(struct noise_keypair *kp, const uint8_t priv[NOISE_KEY_LEN])
{
	if (noise_init())
		return -EIO;
	memmove(kp->priv, priv, NOISE_KEY_LEN);
	return crypto_scalarmult_base(kp->pub, kp->priv) ? -EINVAL : 0;
}

int noise_keypair_generate(struct noise_keypair *kp)
{
	uint8_t priv[NOISE_KEY_LEN];
	int rc;

	if (noise_init())
		return -EIO;
	randombytes_buf(priv, sizeof(priv));
	rc = noise_keypair_from_private(kp, priv);
	sodium_memzero(priv, sizeof(priv));
	return rc;
}

void noise_keypair_wipe(struct noise_keypair *kp)
{
	sodium_memzero(kp, sizeof(*kp));
}

int noise_key_equal(const uint8_t a[NOISE_KEY_LEN], const uint8_t b[NOISE_KEY_LEN])
{
	return sodium_memcmp(a, b, NOISE_KEY_LEN) == 0;
}

const char *noise_protocol_name(enum noise_pattern p)
{
	return (unsigned)p <= NOISE_KK ? patterns[p].name : NULL;
}

/* ---- CipherState (section 5.1) ---- */

void noise_cipher_init(struct noise_cipher *cs, const uint8_t k[NOISE_KEY_LEN])
{
	memmove(cs->k, k, NOISE_KEY_LEN);
	cs->n = 0;
	cs->has_key = 1;
}

void noise_cipher_wipe(struct noise_cipher *cs)
{
	sodium_memzero(cs, sizeof(*cs));
}

/* ChaChaPoly's nonce: 32 zero bits, then n little-endian (section 12.3). */
static void nonce_bytes(uint64_t n, uint8_t out[crypto_aead_chacha20poly1305_IETF_NPUBBYTES])
{
	memset(out, 0, 4);
	for (int i = 0; i < 8; i++)
		out[4 + i] = (uint8_t)(n >> (8 * i));
}

int noise_cipher_encrypt_at(const struct noise_cipher *cs, uint64_t nonce, const uint8_t *ad,
			    size_t adlen, const uint8_t *in, size_t len, uint8_t *out,
			    size_t outcap, size_t *outlen)
{
	uint8_t nb[crypto_aead_chacha20poly1305_IETF_NPUBBYTES];
	unsigned long long clen;

	if (!cs->has_key) {
		if (outcap < len)
			return -EMSGSIZE;
		if (len)
			memmove(out, in, len);
		*outlen = len;
		return 0;
	}
	if (nonce == NOISE_NONCE_MAX)
		return -EOVERFLOW;
	if (len > SIZE_MAX - NOISE_TAG_LEN || outcap < len + NOISE_TAG_LEN)
		return -EMSGSIZE;
	nonce_bytes(nonce, nb);
	crypto_aead_chacha20poly1305_ietf_encrypt(out, &clen, in, len, ad, adlen, NULL, nb, cs->k);
	*outlen = (size_t)clen;
	return 0;
}

int noise_cipher_decrypt_at(const struct noise_cipher *cs, uint64_t nonce, const uint8_t *ad,
			    size_t adlen, const uint8_t *in, size_t len, uint8_t *out,
			    size_t outcap, size_t *outlen)
{
	uint8_t nb[crypto_aead_chacha20poly1305_IETF_NPUBBYTES];
	unsigned long long mlen;

	if (!cs->has_key) {
		if (outcap < len)
			return -EMSGSIZE;
		if (len)
			memmove(out, in, len);
		*outlen = len;
		return 0;
	}
	if (nonce == NOISE_NONCE_MAX)
		return -EOVERFLOW;
	if (len < NOISE_TAG_LEN)
		return -EBADMSG;
	if (outcap < len - NOISE_TAG_LEN)
		return -EMSGSIZE;
	nonce_bytes(nonce, nb);
	if (crypto_aead_chacha20poly1305_ietf_decrypt(out, &mlen, NULL, in, len, ad, adlen, nb,
						      cs->k))
		return -EBADMSG;
	*outlen = (size_t)mlen;
	return 0;
}

int noise_cipher_encrypt(struct noise_cipher *cs, const uint8_t *ad, size_t adlen,
			 const uint8_t *in, size_t len, uint8_t *out, size_t outcap, size_t *outlen)
{
	int rc = noise_cipher_encrypt_at(cs, cs->n, ad, adlen, in, len, out, outcap, outlen);

	if (rc == 0 && cs->has_key)
		cs->n++;
	return rc;
}

int noise_cipher_decrypt(struct noise_cipher *cs, const uint8_t *ad, size_t adlen,
			 const uint8_t *in, size_t len, uint8_t *out, size_t outcap, size_t *outlen)
{
	int rc = noise_cipher_decrypt_at(cs, cs->n, ad, adlen, in, len, out, outcap, outlen);

	if (rc == 0 && cs->has_key)
		cs->n++;
	return rc;
}

int noise_cipher_rekey(struct noise_cipher *cs)
{
	uint8_t zeros[NOISE_KEY_LEN] = {0}, out[NOISE_KEY_LEN + NOISE_TAG_LEN];
	uint8_t nb[crypto_aead_chacha20poly1305_IETF_NPUBBYTES];
	unsigned long long clen;

	if (!cs->has_key)
		return -EPROTO;
	/* REKEY(k) = ENCRYPT(k, maxnonce, zerolen, zeros), first 32 bytes */
	nonce_bytes(NOISE_NONCE_MAX, nb);
	crypto_aead_chacha20poly1305_ietf_encrypt(out, &clen, zeros, sizeof(zeros), NULL, 0, NULL,
						  nb, cs->k);
	memcpy(cs->k, out, NOISE_KEY_LEN);
	sodium_memzero(out, sizeof(out));
	return 0;
}

/* ---- SymmetricState (section 5.2) ---- */

static void hmac(const uint8_t *key, size_t klen, const uint8_t *a, size_t alen,
		 const uint8_t *b, size_t blen, uint8_t out[NOISE_HASH_LEN])
{
	crypto_auth_hmacsha256_state st;

	crypto_auth_hmacsha256_init(&st, key, klen);
	crypto_auth_hmacsha256_update(&st, a, alen);
	if (blen)
		crypto_auth_hmacsha256_update(&st, b, blen);
	crypto_auth_hmacsha256_final(&st, out);
	sodium_memzero(&st, sizeof(st));
}

/* HKDF(chaining_key, input_key_material, 2) of section 4.3. */
static void hkdf2(const uint8_t ck[NOISE_HASH_LEN], const uint8_t *ikm, size_t ikmlen,
		  uint8_t o1[NOISE_HASH_LEN], uint8_t o2[NOISE_HASH_LEN])
{
	uint8_t tk[NOISE_HASH_LEN], one = 1, two = 2;

	hmac(ck, NOISE_HASH_LEN, ikm, ikmlen, NULL, 0, tk);
	hmac(tk, sizeof(tk), &one, 1, NULL, 0, o1);
	hmac(tk, sizeof(tk), o1, NOISE_HASH_LEN, &two, 1, o2);
	sodium_memzero(tk, sizeof(tk));
}

static void mix_hash(struct noise_handshake *hs, const uint8_t *data, size_t len)
{
	crypto_hash_sha256_state st;

	crypto_hash_sha256_init(&st);
	crypto_hash_sha256_update(&st, hs->h, NOISE_HASH_LEN);
	crypto_hash_sha256_update(&st, data, len);
	crypto_hash_sha256_final(&st, hs->h);
}

static void mix_key(struct noise_handshake *hs, const uint8_t *ikm, size_t len)
{
	uint8_t ck[NOISE_HASH_LEN], k[NOISE_HASH_LEN];

	hkdf2(hs->ck, ikm, len, ck, k);
	memcpy(hs->ck, ck, sizeof(ck));
	noise_cipher_init(&hs->cs, k);	/* HASHLEN 32: no truncation */
	sodium_memzero(ck, sizeof(ck));
	sodium_memzero(k, sizeof(k));
}

static int encrypt_and_hash(struct noise_handshake *hs, const uint8_t *in, size_t len,
			    uint8_t *out, size_t outcap, size_t *outlen)
{
	int rc = noise_cipher_encrypt(&hs->cs, hs->h, NOISE_HASH_LEN, in, len, out, outcap, outlen);

	if (rc == 0)
		mix_hash(hs, out, *outlen);
	return rc;
}

static int decrypt_and_hash(struct noise_handshake *hs, const uint8_t *in, size_t len,
			    uint8_t *out, size_t outcap, size_t *outlen)
{
	int rc = noise_cipher_decrypt(&hs->cs, hs->h, NOISE_HASH_LEN, in, len, out, outcap, outlen);

	if (rc == 0)
		mix_hash(hs, in, len);
	return rc;
}

/* ---- HandshakeState (section 5.3) ---- */

struct noise_handshake *noise_handshake_new(enum noise_pattern p, enum noise_role r,
					    const uint8_t *prologue, size_t plen,
					    const struct noise_keypair *s,
					    const uint8_t rs[NOISE_KEY_LEN])
{
	struct noise_handshake *hs;
	const struct pattern *pat;
	size_t nlen;

	if ((unsigned)p > NOISE_KK || (r != NOISE_INITIATOR && r != NOISE_RESPONDER) || !s ||
	    (plen && !prologue) || (p == NOISE_KK) != (rs != NULL)) {
		errno = EINVAL;
		return NULL;
	}
	if (noise_init()) {
		errno = EIO;
		return NULL;
	}
	hs = sodium_malloc(sizeof(*hs));
	if (!hs) {
		errno = ENOMEM;
		return NULL;
	}
	memset(hs, 0, sizeof(*hs));
	pat = hs->pat = &patterns[p];
	hs->role = r;
	hs->s = *s;
	if (rs) {
		memcpy(hs->rs, rs, NOISE_KEY_LEN);
		hs->has_rs = 1;
	}
	/* InitializeSymmetric(protocol_name) */
	nlen = strlen(pat->name);
	if (nlen <= NOISE_HASH_LEN)
		memcpy(hs->h, pat->name, nlen);	/* zero-padded by the memset */
	else
		crypto_hash_sha256(hs->h, (const uint8_t *)pat->name, nlen);
	memcpy(hs->ck, hs->h, NOISE_HASH_LEN);
	mix_hash(hs, prologue ? prologue : (const uint8_t *)"", plen);
	/* pre-messages: the initiator's first, then the responder's */
	if (pat->pre_init_s)
		mix_hash(hs, r == NOISE_INITIATOR ? hs->s.pub : hs->rs, NOISE_KEY_LEN);
	if (pat->pre_resp_s)
		mix_hash(hs, r == NOISE_RESPONDER ? hs->s.pub : hs->rs, NOISE_KEY_LEN);
	return hs;
}

int noise_handshake_fix_ephemeral(struct noise_handshake *hs, const uint8_t priv[NOISE_KEY_LEN])
{
	if (hs->msg != 0 || hs->failed)
		return -EPROTO;
	hs->e_fixed = 1;
	return noise_keypair_from_private(&hs->e, priv);
}

enum noise_action noise_handshake_next(const struct noise_handshake *hs)
{
	int ours;

	if (hs->failed)
		return NOISE_FAILED;
	if (hs->split)
		return NOISE_DONE;
	if (hs->msg == hs->pat->nmsgs)
		return NOISE_SPLIT;
	/* initiator writes the even messages */
	ours = (hs->msg % 2 == 0) == (hs->role == NOISE_INITIATOR);
	return ours ? NOISE_WRITE : NOISE_READ;
}

/* The DH of a token, from our side: ee, es, se, ss. */
static int token_dh(struct noise_handshake *hs, enum tok t)
{
	uint8_t out[NOISE_KEY_LEN];
	const uint8_t *priv, *pub;
	int init = hs->role == NOISE_INITIATOR, rc;

	switch (t) {
	case T_EE: priv = hs->e.priv; pub = hs->re; break;
	case T_ES: priv = init ? hs->e.priv : hs->s.priv; pub = init ? hs->rs : hs->re; break;
	case T_SE: priv = init ? hs->s.priv : hs->e.priv; pub = init ? hs->re : hs->rs; break;
	case T_SS: priv = hs->s.priv; pub = hs->rs; break;
	default: return -EINVAL;
	}
	/* libsodium refuses an all-zero result (a low-order peer key) */
	rc = crypto_scalarmult(out, priv, pub) ? -EBADMSG : 0;
	if (rc == 0)
		mix_key(hs, out, sizeof(out));
	sodium_memzero(out, sizeof(out));
	return rc;
}

/* The exact size of the next message carrying plen payload bytes. */
static size_t message_size(const struct noise_handshake *hs, size_t plen)
{
	const enum tok *t = hs->pat->msgs[hs->msg];
	int hk = hs->cs.has_key;
	size_t n = 0;

	for (int i = 0; i < MAX_TOKENS && t[i] != T_END; i++) {
		if (t[i] == T_E)
			n += NOISE_KEY_LEN;
		else if (t[i] == T_S)
			n += NOISE_KEY_LEN + (hk ? NOISE_TAG_LEN : 0);
		else
			hk = 1;
	}
	return n + plen + (hk ? NOISE_TAG_LEN : 0);
}

int noise_handshake_write(struct noise_handshake *hs, const uint8_t *payload, size_t plen,
			  uint8_t *out, size_t outcap, size_t *outlen)
{
	const enum tok *t;
	size_t off = 0, n, need;
	int rc = 0;

	if (noise_handshake_next(hs) != NOISE_WRITE)
		return -EPROTO;
	if (plen > NOISE_MAX_MSG)
		return -EMSGSIZE;
	if (plen && !payload)
		return -EINVAL;
	need = message_size(hs, plen);
	if (need > NOISE_MAX_MSG || need > outcap)
		return -EMSGSIZE;
	t = hs->pat->msgs[hs->msg];
	for (int i = 0; i < MAX_TOKENS && t[i] != T_END && rc == 0; i++) {
		switch (t[i]) {
		case T_E:
			if (!hs->e_fixed && (rc = noise_keypair_generate(&hs->e)))
				break;
			hs->has_e = 1;
			memcpy(out + off, hs->e.pub, NOISE_KEY_LEN);
			mix_hash(hs, hs->e.pub, NOISE_KEY_LEN);
			off += NOISE_KEY_LEN;
			break;
		case T_S:
			rc = encrypt_and_hash(hs, hs->s.pub, NOISE_KEY_LEN, out + off, outcap - off, &n);
			off += n;
			break;
		default:
			rc = token_dh(hs, t[i]);
			break;
		}
	}
	if (rc == 0)
		rc = encrypt_and_hash(hs, payload, plen, out + off, outcap - off, &n);
	if (rc) {
		hs->failed = 1;
		return rc;
	}
	*outlen = off + n;
	hs->msg++;
	return 0;
}

int noise_handshake_read(struct noise_handshake *hs, const uint8_t *msg, size_t mlen,
			 uint8_t *payload, size_t pcap, size_t *plen)
{
	const enum tok *t;
	size_t off = 0, n, min;
	uint8_t rs[NOISE_KEY_LEN];
	int rc = 0;

	if (noise_handshake_next(hs) != NOISE_READ)
		return -EPROTO;
	if (mlen > NOISE_MAX_MSG || (mlen && !msg))
		return -EBADMSG;	/* checked before any state changes */
	min = message_size(hs, 0);
	if (mlen < min) {
		hs->failed = 1;
		return -EBADMSG;
	}
	if (mlen - min > pcap)
		return -EMSGSIZE;
	t = hs->pat->msgs[hs->msg];
	for (int i = 0; i < MAX_TOKENS && t[i] != T_END && rc == 0; i++) {
		switch (t[i]) {
		case T_E:
			memcpy(hs->re, msg + off, NOISE_KEY_LEN);
			hs->has_re = 1;
			mix_hash(hs, hs->re, NOISE_KEY_LEN);
			off += NOISE_KEY_LEN;
			break;
		case T_S: {
			size_t len = NOISE_KEY_LEN + (hs->cs.has_key ? NOISE_TAG_LEN : 0);

			rc = decrypt_and_hash(hs, msg + off, len, rs, sizeof(rs), &n);
			if (rc == 0) {
				memcpy(hs->rs, rs, NOISE_KEY_LEN);
				hs->has_rs = 1;
			}
			off += len;
			break;
		}
		default:
			rc = token_dh(hs, t[i]);
			break;
		}
	}
	if (rc == 0)
		rc = decrypt_and_hash(hs, msg + off, mlen - off, payload, pcap, plen);
	if (rc) {
		hs->failed = 1;
		return rc == -EMSGSIZE ? -EBADMSG : rc;
	}
	hs->msg++;
	return 0;
}

int noise_handshake_split(struct noise_handshake *hs, struct noise_cipher *send,
			  struct noise_cipher *recv, uint8_t h[NOISE_HASH_LEN])
{
	uint8_t k1[NOISE_HASH_LEN], k2[NOISE_HASH_LEN];

	if (noise_handshake_next(hs) != NOISE_SPLIT)
		return -EPROTO;
	hkdf2(hs->ck, NULL, 0, k1, k2);
	/* c1 carries initiator -> responder, c2 the other way */
	noise_cipher_init(hs->role == NOISE_INITIATOR ? send : recv, k1);
	noise_cipher_init(hs->role == NOISE_INITIATOR ? recv : send, k2);
	if (h)
		memcpy(h, hs->h, NOISE_HASH_LEN);
	sodium_memzero(k1, sizeof(k1));
	sodium_memzero(k2, sizeof(k2));
	noise_cipher_wipe(&hs->cs);
	sodium_memzero(hs->ck, sizeof(hs->ck));
	noise_keypair_wipe(&hs->s);
	noise_keypair_wipe(&hs->e);
	hs->split = 1;
	return 0;
}

int noise_handshake_remote_static(const struct noise_handshake *hs, uint8_t rs[NOISE_KEY_LEN])
{
	if (!hs->has_rs)
		return -ENODATA;
	memcpy(rs, hs->rs, NOISE_KEY_LEN);
	return 0;
}

void noise_handshake_hash(const struct noise_handshake *hs, uint8_t h[NOISE_HASH_LEN])
{
	memcpy(h, hs->h, NOISE_HASH_LEN);
}

void noise_handshake_free(struct noise_handshake *hs)
{
	if (hs)
		sodium_free(hs);	/* zeroes the pages before unmapping */
}
