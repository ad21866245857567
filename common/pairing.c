/* pairing.c - the pairing window and its Noise XX exchange (pairing.h). */
#include "common/pairing.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>

static void end(struct pair_station *ps, enum pair_state st, const char *why)
{
	ps->state = st;
	snprintf(ps->reason, sizeof(ps->reason), "%s", why);
	noise_handshake_free(ps->hs);
	ps->hs = NULL;
	if (st != PAIR_PAIRED) {
		noise_cipher_wipe(&ps->tx);
		noise_cipher_wipe(&ps->rx);
	}
}

void pair_station_init(struct pair_station *ps, const struct noise_keypair *s,
		       struct keylist *allow)
{
	memset(ps, 0, sizeof(*ps));
	ps->s = s;
	ps->allow = allow;
}

void pair_station_open(struct pair_station *ps, int64_t now)
{
	end(ps, PAIR_OPEN, "window open");
	ps->deadline = now + PAIR_WINDOW_NS;
	ps->peer = 0;
}

void pair_station_tick(struct pair_station *ps, int64_t now)
{
	if ((ps->state == PAIR_OPEN || ps->state == PAIR_HANDSHAKE || ps->state == PAIR_CONFIRM) &&
	    now >= ps->deadline)
		end(ps, PAIR_TIMEOUT, ps->state == PAIR_CONFIRM ?
		    "pairing window ended: the operator did not press the button" :
		    "pairing window ended without a host");
}

int pair_station_input(struct pair_station *ps, uint32_t peer, const uint8_t *in, size_t len,
		       int64_t now, uint8_t *out, size_t cap, size_t *outlen)
{
	uint8_t pay[64];
	size_t n;
	int rc;

	pair_station_tick(ps, now);
	if (ps->state != PAIR_OPEN && ps->state != PAIR_HANDSHAKE && ps->state != PAIR_CONFIRM)
		return -EACCES;
	if (ps->state != PAIR_OPEN && peer != ps->peer) {
		end(ps, PAIR_ABORTED, "pairing aborted: a second host asked during the window");
		return -EBUSY;
	}
	if (ps->state == PAIR_OPEN) {
		ps->hs = noise_handshake_new(NOISE_XX, NOISE_RESPONDER, (const uint8_t *)PAIR_PROLOGUE,
					     strlen(PAIR_PROLOGUE), ps->s, NULL);
		if (!ps->hs)
			return -errno;
		ps->peer = peer;
		ps->state = PAIR_HANDSHAKE;
	}
	if (ps->state == PAIR_CONFIRM || noise_handshake_next(ps->hs) != NOISE_READ) {
		end(ps, PAIR_ABORTED, "pairing aborted: the host sent a message out of turn");
		return -EBADMSG;
	}
	rc = noise_handshake_read(ps->hs, in, len, pay, sizeof(pay), &n);
	if (rc < 0) {
		end(ps, PAIR_ABORTED, "pairing aborted: a malformed or forged handshake message");
		return -EBADMSG;
	}
	if (noise_handshake_next(ps->hs) == NOISE_WRITE) {	/* after message 0 */
		rc = noise_handshake_write(ps->hs, NULL, 0, out, cap, outlen);
		if (rc < 0) {
			end(ps, PAIR_ABORTED, "pairing aborted: handshake failed");
			return rc;
		}
		return 1;
	}
	/* after message 2: the host's key is known and proven */
	if (noise_handshake_remote_static(ps->hs, ps->host_key) < 0 ||
	    noise_handshake_split(ps->hs, &ps->tx, &ps->rx, NULL) < 0) {
		end(ps, PAIR_ABORTED, "pairing aborted: handshake failed");
		return -EBADMSG;
	}
	noise_handshake_free(ps->hs);
	ps->hs = NULL;
	ps->state = PAIR_CONFIRM;
	snprintf(ps->reason, sizeof(ps->reason), "waiting for the operator's press");
	return 0;
}

int pair_station_button(struct pair_station *ps, const char *name, int64_t now, uint8_t *out,
			size_t cap, size_t *outlen)
{
	int rc;

	pair_station_tick(ps, now);
	if (ps->state != PAIR_CONFIRM)
		return 0;
	rc = keylist_add(ps->allow, ps->host_key, name);
	if (rc < 0) {
		end(ps, PAIR_ABORTED, rc == -ENOSPC ? "pairing refused: the allow-list is full; "
		    "clear pairings at the station" : "pairing refused: bad host name");
		return rc;
	}
	rc = noise_cipher_encrypt(&ps->tx, NULL, 0, (const uint8_t *)PAIR_DONE_TEXT,
				  strlen(PAIR_DONE_TEXT), out, cap, outlen);
	end(ps, PAIR_PAIRED, "paired");
	noise_cipher_wipe(&ps->tx);
	noise_cipher_wipe(&ps->rx);
	return rc < 0 ? rc : 1;
}

void pair_station_free(struct pair_station *ps)
{
	end(ps, PAIR_CLOSED, "");
}

int pair_host_start(struct pair_host *ph, const struct noise_keypair *s, uint8_t *out,
		    size_t cap, size_t *outlen)
{
	memset(ph, 0, sizeof(*ph));
	ph->hs = noise_handshake_new(NOISE_XX, NOISE_INITIATOR, (const uint8_t *)PAIR_PROLOGUE,
				     strlen(PAIR_PROLOGUE), s, NULL);
	if (!ph->hs)
		return -errno;
	return noise_handshake_write(ph->hs, NULL, 0, out, cap, outlen);
}

int pair_host_input(struct pair_host *ph, const uint8_t *in, size_t len, uint8_t *out,
		    size_t cap, size_t *outlen)
{
	uint8_t pay[64];
	size_t n;
	int rc;

	if (!ph->hs)
		return -EPROTO;
	rc = noise_handshake_read(ph->hs, in, len, pay, sizeof(pay), &n);
	if (rc < 0)
		return rc;
	if ((rc = noise_handshake_remote_static(ph->hs, ph->station_key)) < 0)
		return rc;
	ph->have_station_key = 1;
	rc = noise_handshake_write(ph->hs, NULL, 0, out, cap, outlen);
	if (rc == 0)
		rc = noise_handshake_split(ph->hs, &ph->tx, &ph->rx, NULL);
	return rc;
}

int pair_host_result(struct pair_host *ph, const uint8_t *in, size_t len)
{
	uint8_t pt[64];
	size_t n;

	if (!ph->rx.has_key)
		return -EPROTO;
	if (noise_cipher_decrypt(&ph->rx, NULL, 0, in, len, pt, sizeof(pt), &n) < 0 ||
	    n != strlen(PAIR_DONE_TEXT) || memcmp(pt, PAIR_DONE_TEXT, n) != 0)
		return -EBADMSG;
	ph->done = 1;
	return 0;
}

void pair_host_free(struct pair_host *ph)
{
	noise_handshake_free(ph->hs);
	noise_cipher_wipe(&ph->tx);
	noise_cipher_wipe(&ph->rx);
	memset(ph, 0, sizeof(*ph));
}

int pair_host_check_pin(const struct keylist *pins, const char *name,
			const uint8_t key[NOISE_KEY_LEN])
{
	int i = keylist_find_name(pins, name);

	if (i < 0 || noise_key_equal(pins->e[i].key, key))
		return 0;
	return -EKEYREJECTED;
}
