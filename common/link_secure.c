/* link_secure.c - the session's Noise layer (issue 11, PROTOCOL.md section
 * 7): after SYN/SYNACK a host that has pinned the station's HELLO key runs
 * Noise KK with it inside the reliable message stream (NOISE messages);
 * from then on every message either way is one noise_channel record (an
 * explicit 64-bit nonce, the ciphertext, a tag) with the session id and the
 * sender's role as associated data. A station whose allow-list lacks the
 * host's key answers every request with ERROR DENIED "not paired..." and
 * sends nothing else. A record that does not open ends the session (the
 * host reconnects: a fresh KK, fresh keys); nothing of it is delivered. */
#include <errno.h>
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "common/identity.h"
#include "common/link_priv.h"
#include "common/log.h"

#define AD_LEN 5

void link_secure_reset(struct link *l)
{
	noise_handshake_free(l->hs);
	l->hs = NULL;
	noise_channel_wipe(&l->ch);
	l->sec = LINK_SEC_NONE;
	l->sec_fail[0] = 0;
	l->peer.paired = false;
}

static void make_ad(const struct link *l, unsigned sender_role, uint8_t ad[AD_LEN])
{
	ad[0] = (uint8_t)l->session;
	ad[1] = (uint8_t)(l->session >> 8);
	ad[2] = (uint8_t)(l->session >> 16);
	ad[3] = (uint8_t)(l->session >> 24);
	ad[4] = (uint8_t)sender_role;
}

/* Prologue: the protocol text and the session id, so that a handshake is
 * bound to its session. */
static size_t make_prologue(const struct link *l, uint8_t *p, size_t cap)
{
	size_t n = strlen(LINK_KK_PROLOGUE);

	if (cap < n + 4)
		return 0;
	memcpy(p, LINK_KK_PROLOGUE, n);
	make_ad(l, 0, p + n);
	return n + 4;
}

static void push_noise(struct link *l, uint8_t kind, const uint8_t *data, size_t len)
{
	struct msg m = MSG_INIT(NOISE);
	uint8_t *buf;
	long n;

	m.u.noise.kind = kind;
	m.u.noise.data.data = data;
	m.u.noise.data.len = (uint32_t)len;
	n = msg_encode_alloc(&m, &buf, NULL);
	if (n > 0)
		link_txq_push_locked(l, buf, (size_t)n);
}

static void push_denied(struct link *l, uint32_t req_id)
{
	struct msg e = MSG_INIT(ERROR);
	uint8_t *buf;
	long n;

	e.req_id = req_id;
	e.u.error.code = MSG_ERR_DENIED;
	e.u.error.text = LINK_NOT_PAIRED_TEXT;
	n = msg_encode_alloc(&e, &buf, NULL);
	if (n > 0)
		link_txq_push_locked(l, buf, (size_t)n);
}

static void refuse_host(struct link *l, const char *fmt, const char *a, const char *b)
{
	errbuf_set(&l->lasterr, -EPROTO, fmt, a, b);
	log_error("link %s: %s", transport_name(l->t), l->lasterr.msg);
	link_send_refuse(l, "the host refused the station's key");
	l->state = LINK_REFUSED;
	pthread_cond_broadcast(&l->cv);
}

static void fail(struct link *l, const char *why)
{
	if (!l->sec_fail[0])
		snprintf(l->sec_fail, sizeof(l->sec_fail), "%s", why);
}

void link_secure_start(struct link *l)
{
	uint8_t pro[64], msg0[NOISE_MAX_MSG > 256 ? 256 : NOISE_MAX_MSG];
	size_t plen, n;
	char fpr[IDENTITY_FPR_LEN];

	link_secure_reset(l);
	if (!l->trust)
		return;
	l->sec = LINK_SEC_UNPAIRED;
	if (!l->peer.has_static_key || keylist_find_key(&l->trust->peers, l->peer.static_key) < 0) {
		if (l->cfg.role == LINK_ROLE_HOST && l->peer.has_static_key &&
		    keylist_find_name(&l->trust->peers, l->peer.board_id[0] ? l->peer.board_id : "station") >= 0) {
			identity_fingerprint(l->peer.static_key, fpr);
			refuse_host(l, "station %s presented a key (fingerprint %s) that is not the one "
				    "pinned when it was paired: refused (a changed station key means a "
				    "re-installed station or someone in between; if it was re-keyed, "
				    "remove its line from $XDG_CONFIG_HOME/scanfit/" LINK_TRUST_PIN_FILE
				    " and pair it again)",
				    l->peer.board_id[0] ? l->peer.board_id : "station", fpr);
			return;
		}
		if (l->peer.has_static_key)
			identity_fingerprint(l->peer.static_key, fpr);
		log_info("link %s: %s %s (key %s) is not paired: %s", transport_name(l->t),
			 link_role_name(l->peer.role), l->peer.board_id,
			 l->peer.has_static_key ? fpr : "none",
			 l->cfg.role == LINK_ROLE_STATION ? "every request is refused" : "plaintext");
		pthread_cond_broadcast(&l->cv);
		return;
	}
	plen = make_prologue(l, pro, sizeof(pro));
	l->hs = noise_handshake_new(NOISE_KK, l->cfg.role == LINK_ROLE_HOST ? NOISE_INITIATOR :
				    NOISE_RESPONDER, pro, plen, &l->trust->self, l->peer.static_key);
	if (!l->hs) {
		fail(l, "cannot start the Noise KK handshake (out of memory)");
		return;
	}
	l->sec = LINK_SEC_KK;
	if (l->cfg.role == LINK_ROLE_HOST) {
		if (noise_handshake_write(l->hs, NULL, 0, msg0, sizeof(msg0), &n) < 0) {
			fail(l, "cannot write Noise KK message 0");
			return;
		}
		push_noise(l, LINK_NOISE_KK, msg0, n);
	}
}

bool link_secure_settled(const struct link *l)
{
	return !l->trust || l->sec == LINK_SEC_READY || l->sec == LINK_SEC_UNPAIRED;
}

int link_secure_may_send(const struct link *l, const uint8_t *buf, size_t len)
{
	if (!l->trust)
		return 0;
	if (l->sec == LINK_SEC_READY)
		return len + NOISE_CHANNEL_OVERHEAD > MSG_MAX_BYTES ? -E2BIG : 0;
	if (l->sec == LINK_SEC_UNPAIRED) {
		/* a host may ask (and is told "not paired"); a station says
		 * nothing to an unpaired host but pairing messages */
		if (l->cfg.role == LINK_ROLE_HOST || (len && buf[0] == MSG_NOISE))
			return 0;
	}
	return -ENOTCONN;
}

/* Rekey per download (Noise section 11.3): each direction's key is rekeyed
 * right after the record carrying a SCAN_META (host) or SCAN_META_REPLY
 * (station), the first message of every download and of its resumption, on
 * both ends of that direction: a key taken later does not open the records
 * of downloads before it. */
static bool rekey_after(uint8_t type)
{
	return type == MSG_SCAN_META || type == MSG_SCAN_META_REPLY;
}

int link_secure_seal(struct link *l, uint8_t **buf, size_t *len)
{
	uint8_t ad[AD_LEN], *out;
	size_t n;
	int rc;

	if (!l->trust || l->sec != LINK_SEC_READY)
		return 0;
	out = malloc(*len + NOISE_CHANNEL_OVERHEAD);
	if (!out)
		return -ENOMEM;
	make_ad(l, l->cfg.role, ad);
	rc = noise_channel_seal(&l->ch, ad, sizeof(ad), *buf, *len, out, *len + NOISE_CHANNEL_OVERHEAD, &n);
	if (rc < 0) {
		free(out);
		fail(l, "cannot seal a record (nonces used up)");
		return rc;
	}
	if (*len && rekey_after((*buf)[0]))
		noise_cipher_rekey(&l->ch.tx);
	free(*buf);
	*buf = out;
	*len = n;
	return 0;
}

/* The NOISE message in buf, or NULL (m is the caller's). */
static const struct msg_noise *as_noise(const uint8_t *buf, size_t len, struct msg *m)
{
	if (!len || buf[0] != MSG_NOISE || msg_decode(buf, len, m, NULL) < 0)
		return NULL;
	return &m->u.noise;
}

static void kk_done(struct link *l)
{
	struct noise_cipher tx, rx;
	uint8_t h[NOISE_HASH_LEN];

	if (noise_handshake_split(l->hs, &tx, &rx, h) < 0) {
		fail(l, "Noise KK split failed");
		return;
	}
	noise_channel_init(&l->ch, &tx, &rx);
	noise_cipher_wipe(&tx);
	noise_cipher_wipe(&rx);
	noise_handshake_free(l->hs);
	l->hs = NULL;
	int i = keylist_find_key(&l->trust->peers, l->peer.static_key);

	l->sec = LINK_SEC_READY;
	l->peer.paired = true;
	log_info("link %s: session %08" PRIx32 " encrypted (Noise KK with %s %s)", transport_name(l->t),
		 l->session, link_role_name(l->peer.role), i >= 0 ? l->trust->peers.e[i].name : "?");
	pthread_cond_broadcast(&l->cv);
}

static void kk_input(struct link *l, const uint8_t *buf, size_t len)
{
	struct msg m;
	const struct msg_noise *nm = as_noise(buf, len, &m);
	uint8_t out[256], pl[64];
	size_t n, pn;

	if (nm && nm->kind == LINK_NOISE_KK_UNKNOWN && l->cfg.role == LINK_ROLE_HOST) {
		refuse_host(l, "station %s%s does not know this host's key (never paired, unpaired, "
			    "or its pairings were cleared): press and hold the scan button at the "
			    "station, then run scanfit pair", l->peer.board_id, "");
		return;
	}
	if (!nm || nm->kind != LINK_NOISE_KK) {
		fail(l, "expected the Noise KK handshake, got another message");
		return;
	}
	if (noise_handshake_read(l->hs, nm->data.data, nm->data.len, pl, sizeof(pl), &pn) < 0) {
		fail(l, "the Noise KK handshake did not authenticate (the peer does not hold the "
		     "paired key)");
		return;
	}
	if (l->cfg.role == LINK_ROLE_STATION) {
		if (noise_handshake_write(l->hs, NULL, 0, out, sizeof(out), &n) < 0) {
			fail(l, "cannot write Noise KK message 1");
			return;
		}
		push_noise(l, LINK_NOISE_KK, out, n);	/* before READY: in the clear */
	}
	if (noise_handshake_next(l->hs) == NOISE_SPLIT)
		kk_done(l);
	else
		fail(l, "Noise KK handshake out of step");
}

/* A station's answer to a host it does not trust. */
static void unpaired_input(struct link *l, const uint8_t *buf, size_t len)
{
	struct msg m;
	const struct msg_noise *nm;
	uint32_t req_id;

	if (len < MSG_HDR_BYTES)
		return;
	if ((nm = as_noise(buf, len, &m))) {
		if (nm->kind == LINK_NOISE_KK)
			push_noise(l, LINK_NOISE_KK_UNKNOWN, NULL, 0);
		return;
	}
	req_id = (uint32_t)buf[1] | (uint32_t)buf[2] << 8 | (uint32_t)buf[3] << 16 | (uint32_t)buf[4] << 24;
	if (req_id && msg_type_class(buf[0]) == MSG_CLASS_REQ)
		push_denied(l, req_id);
}

int link_secure_input(struct link *l, uint8_t **bufp, size_t *lenp)
{
	uint8_t ad[AD_LEN], *out;
	size_t n;
	int rc;

	if (!l->trust)
		return 1;
	if (l->sec_fail[0]) {	/* the session is being ended: nothing more of it */
		free(*bufp);
		return 0;
	}
	switch (l->sec) {
	case LINK_SEC_READY:
		out = malloc(*lenp ? *lenp : 1);
		if (!out) {
			free(*bufp);
			fail(l, "out of memory opening a record");
			return 0;
		}
		make_ad(l, !l->cfg.role, ad);
		rc = noise_channel_open(&l->ch, ad, sizeof(ad), *bufp, *lenp, out, *lenp, &n);
		free(*bufp);
		if (rc < 0) {
			free(out);
			l->st.bad_msgs++;
			fail(l, rc == -EALREADY ? "a record was replayed" :
			     rc == -ESTALE ? "a record older than the replay window arrived" :
			     "a record did not authenticate (altered, injected or not encrypted)");
			return 0;
		}
		if (n && rekey_after(out[0]))
			noise_cipher_rekey(&l->ch.rx);
		*bufp = out;
		*lenp = n;
		return 1;
	case LINK_SEC_KK:
		kk_input(l, *bufp, *lenp);
		free(*bufp);
		return 0;
	case LINK_SEC_UNPAIRED:
		if (l->cfg.role == LINK_ROLE_HOST)
			return 1;
		unpaired_input(l, *bufp, *lenp);
		free(*bufp);
		return 0;
	default:
		free(*bufp);
		return 0;
	}
}

void link_secure_check(struct link *l)
{
	char why[sizeof(l->sec_fail)];

	if (!l->sec_fail[0])
		return;
	snprintf(why, sizeof(why), "%s", l->sec_fail);
	link_session_lost(l, false, why);	/* resets sec_fail too */
}

int link_set_trusted(struct link *l, const struct keylist *peers)
{
	if (!l->trust || !peers)
		return -EINVAL;
	pthread_mutex_lock(&l->mu);
	l->trust->peers = *peers;
	pthread_mutex_unlock(&l->mu);
	return 0;
}
