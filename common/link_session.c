/* link_session.c - sessions: HELLO exchange, compatibility check and
 * refusal, session start and loss (PROTOCOL.md section 2). */
#include <ctype.h>
#include <errno.h>
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/random.h>

#include "common/link_priv.h"
#include "common/log.h"
#include "common/version.h"

#define SLOW_START_PAYLOAD   1024
#define FRAME_TIME_US        50000

static void make_hello(const struct link *l, struct msg *m)
{
	memset(m, 0, sizeof(*m));
	m->type = MSG_HELLO;
	m->u.hello.proto_major = l->cfg.test_proto_major ? l->cfg.test_proto_major : PROTO_MAJOR;
	m->u.hello.proto_minor = PROTO_MINOR;
	m->u.hello.table_hash = l->cfg.test_table_hash ? l->cfg.test_table_hash : msg_table_hash();
	m->u.hello.role = (uint8_t)l->cfg.role;
	m->u.hello.caps = (l->cfg.caps & ~LINK_CAPS_LINK) | (l->cfg.test_narrow_window ? 0 : LINK_CAP_WIDE);
	m->u.hello.max_payload = l->max_payload;
	m->u.hello.session = l->session;
	m->u.hello.product = PRODUCT_NAME;
	m->u.hello.firmware = l->cfg.firmware ? l->cfg.firmware :
		(l->cfg.role == LINK_ROLE_STATION ? FIRMWARE_VERSION : HOST_VERSION);
	m->u.hello.board_id = l->cfg.board_id ? l->cfg.board_id : "";
	m->u.hello.static_key = l->static_key_hex;
}

/* HELLO static_key: "" or 64 hex digits; 1 a key, 0 none, -1 malformed. */
static int parse_static_key(const char *hex, uint8_t key[32])
{
	if (!hex || !hex[0])
		return 0;
	if (strlen(hex) != 64)
		return -1;
	for (int i = 0; i < 32; i++) {
		unsigned v;

		if (!isxdigit((unsigned char)hex[2 * i]) || !isxdigit((unsigned char)hex[2 * i + 1]) ||
		    sscanf(hex + 2 * i, "%2x", &v) != 1)
			return -1;
		key[i] = (uint8_t)v;
	}
	return 1;
}

void link_send_hello(struct link *l, uint8_t type)
{
	struct msg m;
	uint8_t buf[512];
	long n;

	make_hello(l, &m);
	n = msg_encode(&m, buf, sizeof(buf), NULL);
	if (n > 0)
		link_send_ctl(l, type, 0, buf, (size_t)n);
}

void link_send_refuse(struct link *l, const char *text)
{
	struct msg m = MSG_INIT(ERROR);
	uint8_t buf[512];
	long n;

	m.u.error.code = MSG_ERR_INCOMPATIBLE;
	m.u.error.text = text;
	n = msg_encode(&m, buf, sizeof(buf), NULL);
	if (n > 0)
		link_send_ctl(l, FRAME_REFUSE, 0, buf, (size_t)n);
}

const char *link_role_name(unsigned role)
{
	return role == LINK_ROLE_STATION ? "station" : role == LINK_ROLE_HOST ? "host" : "peer";
}

/* Checks a peer's HELLO; 0 or -EPROTO with a sentence in l->lasterr. */
static int check_hello(struct link *l, const struct msg_hello *h)
{
	struct msg mine;
	uint8_t key[32];

	make_hello(l, &mine);
	if (h->proto_major != mine.u.hello.proto_major || h->table_hash != mine.u.hello.table_hash)
		return errbuf_set(&l->lasterr, -EPROTO,
				  "incompatible peer: %s %s speaks protocol %u.%u table %016" PRIx64
				  ", %s %s speaks %u.%u table %016" PRIx64,
				  link_role_name(h->role), h->firmware, h->proto_major, h->proto_minor, h->table_hash,
				  link_role_name(l->cfg.role), mine.u.hello.firmware, mine.u.hello.proto_major,
				  mine.u.hello.proto_minor, mine.u.hello.table_hash);
	if (h->role == l->cfg.role)
		return errbuf_set(&l->lasterr, -EPROTO, "incompatible peer: both ends are %s",
				  link_role_name(h->role));
	if (parse_static_key(h->static_key, key) < 0)
		return errbuf_set(&l->lasterr, -EPROTO, "incompatible peer: %s %s sent a malformed "
				  "static key (not 64 hex digits)", link_role_name(h->role), h->firmware);
	return 0;
}

static void set_peer(struct link *l, const struct msg_hello *h)
{
	struct link_peer *p = &l->peer;

	memset(p, 0, sizeof(*p));
	p->proto_major = h->proto_major;
	p->proto_minor = h->proto_minor;
	p->table_hash = h->table_hash;
	p->role = h->role;
	p->caps = h->caps & l->cfg.caps & ~LINK_CAPS_LINK;
	/* the wide window when both offer it; a 1.2 peer keeps 1024 frames */
	p->window = (h->caps & LINK_CAP_WIDE) && !l->cfg.test_narrow_window ? LINK_WINDOW_WIDE : LINK_WINDOW;
	l->window = (uint16_t)p->window;
	p->max_payload = h->max_payload < l->max_payload ? h->max_payload : l->max_payload;
	if (p->max_payload < LINK_MIN_PAYLOAD)
		p->max_payload = LINK_MIN_PAYLOAD;
	p->session = l->session;
	snprintf(p->product, sizeof(p->product), "%s", h->product);
	snprintf(p->firmware, sizeof(p->firmware), "%s", h->firmware);
	snprintf(p->board_id, sizeof(p->board_id), "%s", h->board_id);
	p->has_static_key = parse_static_key(h->static_key, p->static_key) == 1;
	l->have_peer = true;
}

void link_reset_window(struct link *l)
{
	for (unsigned i = 0; i < LINK_WINDOW_WIDE; i++) {
		l->tx[i].used = false;
		free(l->rx[i].data);
		l->rx[i].data = NULL;
		l->rx[i].used = false;
		l->rx[i].partial = false;
	}
	l->tx_base = l->tx_next = 0;
	l->tx_bytes = 0;
	l->newest_arrived = 0;
	l->cwnd = LINK_WINDOW;
	l->slot_scan_us = 0;
	memset(l->rx_dirty, 0, sizeof(l->rx_dirty));
	l->win_full_since = 0;
	l->win_filling = false;
	l->rx_next = l->rx_top = 0;
	l->rx_held_bytes = 0;
	l->asm_len = 0;
	l->asm_discard = false;
	l->ack_pending = false;
	l->echo_pending = false;
	l->probe_out = false;
	while (l->txq_head) {
		struct link_txmsg *m = l->txq_head;
		l->txq_head = m->next;
		free(m->buf);
		free(m);
	}
	l->txq_tail = NULL;
	l->txq_bytes = 0;
	link_secure_reset(l);
}

uint32_t link_initial_payload(const struct link *l, uint32_t max)
{
	uint32_t p = max;

	if (l->t && l->t->bytes_per_sec) {
		uint64_t cap = (uint64_t)l->t->bytes_per_sec * FRAME_TIME_US / 1000000;
		if (cap < p)
			p = (uint32_t)cap;
	}
	return p < LINK_MIN_PAYLOAD ? LINK_MIN_PAYLOAD : p;
}

static void session_up(struct link *l)
{
	l->state = LINK_UP;
	l->gen++;
	l->st.sessions++;
	/* Slow start on the first session; the line's quality outlives a
	 * session, so later ones keep the size reached. */
	if (l->gen == 1)
		l->cur_payload = SLOW_START_PAYLOAD;
	if (l->cur_payload > link_initial_payload(l, l->peer.max_payload))
		l->cur_payload = link_initial_payload(l, l->peer.max_payload);
	l->last_rx_us = link_now_us();
	l->lasterr.msg[0] = 0;
	log_info("link %s: session %08" PRIx32 " up with %s %s (%s), caps 0x%x, payload %u, window %u",
		 transport_name(l->t), l->session, link_role_name(l->peer.role), l->peer.firmware,
		 l->peer.board_id, l->peer.caps, l->peer.max_payload, l->peer.window);
	pthread_cond_broadcast(&l->cv);
}

/* Ends the current session. to_down: the transport needs reopening. level:
 * how loud the log line is (a peer that reconnects is normal: info). */
void link_session_end(struct link *l, bool to_down, const char *why, enum log_level level)
{
	if (l->state == LINK_UP) {
		l->st.disconnects++;
		log_msg(level, "link %s: session %08" PRIx32 " ended: %s", transport_name(l->t),
			l->session, why);
		errbuf_set(&l->lasterr, -ECONNRESET, "session lost: %s", why);
	}
	link_reset_window(l);
	link_fail_pending_locked(l, -ECONNRESET);
	link_out_drop(l);	/* but the rest of a frame half written */
	if (to_down) {
		l->transport_ok = false;
		l->state = LINK_DOWN;
		l->reopen_at_us = link_now_us();
	} else if (l->state != LINK_REFUSED) {
		l->state = LINK_CONNECTING;
	}
	l->last_syn_us = 0;
	if (l->cfg.role == LINK_ROLE_HOST)
		l->session = 0;
	pthread_cond_broadcast(&l->cv);
}

void link_session_lost(struct link *l, bool to_down, const char *why)
{
	link_session_end(l, to_down, why, LOG_LVL_WARN);
}

uint32_t link_new_session_id(void)
{
	uint32_t s = 0;

	while ((s & 0xFFFF) == 0)
		if (getrandom(&s, sizeof(s), 0) != sizeof(s))
			s = (uint32_t)link_now_us() * 2654435761u;
	return s;
}

void link_on_handshake(struct link *l, const struct frame_hdr *h, const uint8_t *p)
{
	struct msg m;
	struct errbuf eb = { { 0 } };

	if (msg_decode(p, h->len, &m, &eb) < 0 ||
	    m.type != (h->type == FRAME_REFUSE ? MSG_ERROR : MSG_HELLO)) {
		l->st.bad_msgs++;
		return;
	}
	if (h->type == FRAME_REFUSE) {
		if (l->cfg.role == LINK_ROLE_HOST && l->state != LINK_CONNECTING)
			return;
		errbuf_set(&l->lasterr, -EPROTO, "%s refused the connection: %s",
			   link_role_name(!l->cfg.role), m.u.error.text);
		log_error("link %s: %s", transport_name(l->t), l->lasterr.msg);
		if (l->cfg.role == LINK_ROLE_HOST) {
			l->state = LINK_REFUSED;
		} else {
			link_reset_window(l);
			l->state = LINK_CONNECTING;
		}
		pthread_cond_broadcast(&l->cv);
		return;
	}
	if (h->type == FRAME_SYN && l->cfg.role == LINK_ROLE_STATION) {
		uint32_t sid = m.u.hello.session;

		if (l->state == LINK_UP && sid == l->session) {
			link_send_hello(l, FRAME_SYNACK);	/* our SYNACK was lost */
			return;
		}
		if (l->state == LINK_UP)
			link_session_end(l, false, "peer opened a new session", LOG_LVL_INFO);
		l->session = sid;
		if (check_hello(l, &m.u.hello) < 0) {
			log_error("link %s: %s", transport_name(l->t), l->lasterr.msg);
			link_send_refuse(l, l->lasterr.msg);
			l->state = LINK_CONNECTING;
			pthread_cond_broadcast(&l->cv);
			return;
		}
		link_reset_window(l);
		set_peer(l, &m.u.hello);
		link_send_hello(l, FRAME_SYNACK);
		session_up(l);
		link_secure_start(l);
		return;
	}
	if (h->type == FRAME_SYNACK && l->cfg.role == LINK_ROLE_HOST) {
		if (l->state != LINK_CONNECTING || m.u.hello.session != l->session)
			return;
		if (check_hello(l, &m.u.hello) < 0) {
			log_error("link %s: %s", transport_name(l->t), l->lasterr.msg);
			link_send_refuse(l, l->lasterr.msg);
			l->state = LINK_REFUSED;
			pthread_cond_broadcast(&l->cv);
			return;
		}
		link_reset_window(l);
		set_peer(l, &m.u.hello);
		session_up(l);
		link_secure_start(l);
	}
}
