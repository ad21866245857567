/* noise_channel.c - explicit-nonce encrypted records with a replay window
 * (see noise_channel.h). */
#include "common/noise_channel.h"

#include <errno.h>
#include <string.h>

void noise_channel_init(struct noise_channel *ch, const struct noise_cipher *tx,
			const struct noise_cipher *rx)
{
	memset(ch, 0, sizeof(*ch));
	ch->tx = *tx;
	ch->rx = *rx;
}

int noise_channel_seal(struct noise_channel *ch, const uint8_t *ad, size_t adlen,
		       const uint8_t *in, size_t len, uint8_t *out, size_t outcap, size_t *outlen)
{
	size_t n;
	int rc;

	if (!ch->tx.has_key)
		return -EPROTO;
	if (ch->tx_next == NOISE_NONCE_MAX)
		return -EOVERFLOW;
	if (outcap < NOISE_CHANNEL_NONCE_LEN)
		return -EMSGSIZE;
	rc = noise_cipher_encrypt_at(&ch->tx, ch->tx_next, ad, adlen, in, len,
				     out + NOISE_CHANNEL_NONCE_LEN, outcap - NOISE_CHANNEL_NONCE_LEN, &n);
	if (rc)
		return rc;
	for (int i = 0; i < NOISE_CHANNEL_NONCE_LEN; i++)
		out[i] = (uint8_t)(ch->tx_next >> (8 * i));
	ch->tx_next++;
	*outlen = n + NOISE_CHANNEL_NONCE_LEN;
	return 0;
}

/* Where nonce n falls: 1 new (ahead of the window top), 0 inside the window
 * and unseen, -EALREADY seen, -ESTALE behind the window. */
static int window_check(const struct noise_channel *ch, uint64_t n)
{
	uint64_t back;

	if (!ch->rx_any || n > ch->rx_top)
		return 1;
	back = ch->rx_top - n;
	if (back >= NOISE_CHANNEL_WINDOW)
		return -ESTALE;
	return ch->rx_seen >> back & 1 ? -EALREADY : 0;
}

static void window_mark(struct noise_channel *ch, uint64_t n)
{
	if (!ch->rx_any) {
		ch->rx_any = 1;
		ch->rx_top = n;
		ch->rx_seen = 1;
	} else if (n > ch->rx_top) {
		uint64_t shift = n - ch->rx_top;

		ch->rx_seen = shift >= NOISE_CHANNEL_WINDOW ? 1 : ch->rx_seen << shift | 1;
		ch->rx_top = n;
	} else {
		ch->rx_seen |= 1ull << (ch->rx_top - n);
	}
}

int noise_channel_open(struct noise_channel *ch, const uint8_t *ad, size_t adlen,
		       const uint8_t *in, size_t len, uint8_t *out, size_t outcap, size_t *outlen)
{
	uint64_t n = 0;
	int rc;

	if (!ch->rx.has_key)
		return -EPROTO;
	if (len < NOISE_CHANNEL_OVERHEAD)
		return -EBADMSG;
	for (int i = 0; i < NOISE_CHANNEL_NONCE_LEN; i++)
		n |= (uint64_t)in[i] << (8 * i);
	if (n == NOISE_NONCE_MAX)
		return -EBADMSG;	/* never sent: reserved by Noise */
	rc = window_check(ch, n);
	if (rc < 0)
		return rc;
	if (outcap < len - NOISE_CHANNEL_OVERHEAD)
		return -EMSGSIZE;
	rc = noise_cipher_decrypt_at(&ch->rx, n, ad, adlen, in + NOISE_CHANNEL_NONCE_LEN,
				     len - NOISE_CHANNEL_NONCE_LEN, out, outcap, outlen);
	if (rc)
		return rc;
	window_mark(ch, n);
	return 0;
}

int noise_channel_rekey(struct noise_channel *ch)
{
	int rc = noise_cipher_rekey(&ch->tx);

	return rc ? rc : noise_cipher_rekey(&ch->rx);
}

void noise_channel_wipe(struct noise_channel *ch)
{
	noise_cipher_wipe(&ch->tx);
	noise_cipher_wipe(&ch->rx);
	memset(ch, 0, sizeof(*ch));
}
