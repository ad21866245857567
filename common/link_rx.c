/* link_rx.c - the receiving half: window, duplicates, pieces, in-order
 * delivery, reassembly and routing of messages to waiters and the queue. */
#include <errno.h>
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "common/link_ack.h"
#include "common/link_priv.h"
#include "common/log.h"
#include "common/version.h"

static void route_msg(struct link *l, uint8_t *buf, size_t len)
{
	struct msg *m = malloc(sizeof(*m));
	struct errbuf eb = { { 0 } };
	int rc, cls;

	if (!m) {
		free(buf);
		return;
	}
	if (link_secure_input(l, &buf, &len) == 0) {	/* issue 11: link_secure.c */
		free(m);
		return;
	}
	rc = msg_decode(buf, len, m, &eb);
	if (rc < 0) {
		l->st.bad_msgs++;
		log_warn("link %s: dropped a message: %s", transport_name(l->t), eb.msg);
		if (m->req_id && msg_type_class(m->type) != MSG_CLASS_REP &&
		    msg_type_class(m->type) != MSG_CLASS_EVT) {
			struct msg e = MSG_INIT(ERROR);
			uint8_t *eb_buf;
			long n;
			e.req_id = m->req_id;
			e.u.error.code = rc == -ENOMSG ? MSG_ERR_UNSUPPORTED : MSG_ERR_BAD_REQUEST;
			e.u.error.text = eb.msg;
			n = msg_encode_alloc(&e, &eb_buf, NULL);
			if (n > 0)
				link_txq_push_locked(l, eb_buf, (size_t)n);
		}
		free(buf);
		free(m);
		return;
	}
	m->owned = buf;
	l->st.msgs_received++;
	cls = msg_type_class(m->type);
	if (cls == MSG_CLASS_REP) {
		for (struct link_pending *p = l->pend; p; p = p->next)
			if (p->req_id == m->req_id && !p->done) {
				p->reply = m;
				p->done = true;
				pthread_cond_broadcast(&l->cv);
				return;
			}
		l->st.late_replies++;
		msg_free(m);
		return;
	}
	if (cls == MSG_CLASS_CTL) {
		l->st.bad_msgs++;
		msg_free(m);
		return;
	}
	l->rxq[(l->rxq_head + l->rxq_n) % LINK_RXQ_MAX] = m;
	l->rxq_n++;
	l->rxq_bytes += len;
	{
		uint64_t one = 1;
		if (write(l->ev_fd, &one, sizeof(one)) < 0)
			log_debug("link: event fd write failed");
	}
	pthread_cond_broadcast(&l->cv);
}

static void deliver(struct link *l, const uint8_t *p, uint32_t len, uint8_t flags)
{
	if (!l->asm_discard) {
		if (l->asm_len + len > MSG_MAX_BYTES) {
			l->asm_discard = true;
			l->st.bad_msgs++;
			log_warn("link %s: message beyond %u bytes dropped", transport_name(l->t), MSG_MAX_BYTES);
		} else {
			if (l->asm_cap - l->asm_len < len) {
				size_t cap = l->asm_cap ? l->asm_cap : (l->asm_hint > 65536 ? l->asm_hint : 65536);
				uint8_t *q;
				while (cap - l->asm_len < len)
					cap *= 2;
				q = realloc(l->asm_buf, cap);
				if (!q) {
					l->asm_discard = true;
					l->st.bad_msgs++;
					goto out;
				}
				l->asm_buf = q;
				l->asm_cap = cap;
			}
			memcpy(l->asm_buf + l->asm_len, p, len);
			l->asm_len += len;
		}
	}
out:
	if (flags & FRAME_F_MORE)
		return;
	if (!l->asm_discard && l->asm_len) {
		uint8_t *buf = l->asm_buf;
		size_t n = l->asm_len;
		/* Hand the buffer over; the next message gets a fresh one. */
		if (n < l->asm_cap / 2 || n < 4096) {
			buf = malloc(n);
			if (buf)
				memcpy(buf, l->asm_buf, n);
		} else {
			l->asm_hint = l->asm_cap;	/* the next one is likely as big */
			l->asm_buf = NULL;
			l->asm_cap = 0;
		}
		if (buf)
			route_msg(l, buf, n);
	} else if (!l->asm_discard) {
		l->st.bad_msgs++;	/* an empty message */
	}
	l->asm_len = 0;
	l->asm_discard = false;
}

/* Delivers complete frames in order while the receive queue has room. */
void link_advance(struct link *l)
{
	for (;;) {
		struct link_rxslot *s = LINK_RX(l, l->rx_next);
		if (!s->used || LINK_RXQ_FULL(l))
			break;
		deliver(l, s->data, s->len, s->flags);
		l->rx_held_bytes -= s->len;
		free(s->data);
		s->data = NULL;
		s->used = false;
		l->rx_next++;
	}
}

/* A frame at window offset off is held: the acks' bitmaps reach it. */
static void note_held(struct link *l, uint16_t off)
{
	uint16_t top = (uint16_t)(l->rx_top - l->rx_next);

	l->rx_dirty[(uint16_t)(l->rx_next + off) / LINK_ACK_BLOCK] = 1;
	if (top > l->window || top <= off)
		l->rx_top = (uint16_t)(l->rx_next + off + 1);
}

static uint32_t rd32(const uint8_t *p)
{
	return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

/* Collects a piece; returns true when the frame is complete in the slot. */
static bool on_piece(struct link *l, struct link_rxslot *s, const struct frame_hdr *h, const uint8_t *p)
{
	uint32_t off, total, n, u0, u1, units;

	if (h->len <= FRAME_PIECE_HDR) {
		l->st.bad_msgs++;
		return false;
	}
	off = rd32(p);
	total = rd32(p + 4);
	n = h->len - FRAME_PIECE_HDR;
	if (!total || total > FRAME_MAX_PAYLOAD || off % FRAME_PIECE_UNIT || off >= total ||
	    n > total - off || (n % FRAME_PIECE_UNIT && off + n != total)) {
		l->st.bad_msgs++;
		return false;
	}
	if (!s->partial || s->len != total) {
		if (s->partial)
			l->rx_held_bytes -= s->len;
		s->partial = false;
		free(s->data);
		s->data = NULL;
		if (l->rx_held_bytes + total > LINK_WINDOW_BYTES + FRAME_MAX_PAYLOAD) {
			l->st.out_of_window++;	/* beyond what a sender may have in flight */
			return false;
		}
		s->data = malloc(total);
		if (!s->data)
			return false;
		l->rx_held_bytes += total;
		s->partial = true;
		s->len = total;
		memset(s->have, 0, sizeof(s->have));
	}
	memcpy(s->data + off, p + FRAME_PIECE_HDR, n);
	u0 = off / FRAME_PIECE_UNIT;
	u1 = (off + n + FRAME_PIECE_UNIT - 1) / FRAME_PIECE_UNIT;
	for (uint32_t u = u0; u < u1; u++)
		s->have[u / 32] |= 1u << (u % 32);
	units = (total + FRAME_PIECE_UNIT - 1) / FRAME_PIECE_UNIT;
	for (uint32_t u = 0; u < units; u++)
		if (!(s->have[u / 32] & (1u << (u % 32))))
			return false;
	s->partial = false;
	s->used = true;
	s->flags = h->flags & ~FRAME_F_PIECE;
	note_held(l, (uint16_t)(h->seq - l->rx_next));
	l->st.payload_received += total;
	return true;
}

static void on_data(struct link *l, const struct frame_hdr *h, const uint8_t *p)
{
	uint16_t off = (uint16_t)(h->seq - l->rx_next);
	struct link_rxslot *s = LINK_RX(l, h->seq);

	l->ack_pending = true;
	if (off >= 0x8000) {
		l->st.duplicates_dropped++;
		return;
	}
	if (off >= l->window) {
		l->st.out_of_window++;
		return;
	}
	if (s->used) {
		l->st.duplicates_dropped++;
		return;
	}
	if (h->flags & FRAME_F_PIECE) {
		if (on_piece(l, s, h, p))
			link_advance(l);
		return;
	}
	if (s->partial) {	/* a whole copy makes the pieces moot */
		l->rx_held_bytes -= s->len;
		free(s->data);
		s->data = NULL;
		s->partial = false;
	}
	l->st.payload_received += h->len;
	if (off == 0 && !LINK_RXQ_FULL(l)) {
		deliver(l, p, h->len, h->flags);
		l->rx_next++;
		link_advance(l);
		return;
	}
	if (l->rx_held_bytes + h->len > LINK_WINDOW_BYTES + FRAME_MAX_PAYLOAD) {
		l->st.out_of_window++;	/* beyond what a sender may have in flight */
		return;
	}
	if (LINK_RXQ_FULL(l))
		l->st.rx_overflow++;	/* held until the application reads */
	s->data = malloc(h->len ? h->len : 1);
	if (!s->data)
		return;
	l->rx_held_bytes += h->len;
	note_held(l, off);
	memcpy(s->data, p, h->len);
	s->len = h->len;
	s->flags = h->flags;
	s->used = true;
}

static void on_frame(struct link *l, const struct frame_hdr *h, const uint8_t *p)
{
	l->st.frames_received++;
	if (h->type == FRAME_SYN || h->type == FRAME_SYNACK || h->type == FRAME_REFUSE) {
		l->last_rx_us = link_now_us();
		link_on_handshake(l, h, p);
		return;
	}
	if (l->state != LINK_UP || h->session != (uint16_t)l->session) {
		l->st.stale_session++;
		return;
	}
	l->last_rx_us = link_now_us();
	{
		uint64_t known = 0;
		if (h->type == FRAME_ACK && (h->flags & FRAME_F_ECHO) && l->probe_out &&
		    (uint16_t)(l->probe_seq - h->seq) < 16) {
			known = l->probe_stamp[h->seq % 16];
			link_rtt_sample(l, link_now_us() - l->probe_time[h->seq % 16]);
			if (h->seq == l->probe_seq)
				l->probe_out = false;
		}
		if (h->type == FRAME_ACK)
			l->st.acks_received++;
		if (h->type == FRAME_ACK && h->len && l->window == LINK_WINDOW_WIDE) {
			/* the compact format: holes, then a bitmap (link_ack.h) */
			uint8_t bm[LINK_WIDE_SACK_BYTES] = { 0 };
			unsigned lo, hi;
			if (link_ack_decode(p, h->len, bm, LINK_WINDOW_WIDE - 1, &lo, &hi) == 0) {
				link_on_ack(l, h->ack, bm, lo, hi, known, h->flags & FRAME_F_HELD);
			} else {
				l->st.bad_acks++;
				link_on_ack(l, h->ack, bm, 0, 0, known, false);
			}
		} else if (h->type == FRAME_ACK && h->len >= 4 && h->len <= LINK_SACK_BYTES) {
			/* a pure ACK's bitmap covers the whole window: bytes beyond
			 * its length are zero (nothing later arrived) */
			uint8_t bm[LINK_SACK_BYTES] = { 0 };
			memcpy(bm, p, h->len);
			link_on_ack(l, h->ack, bm, 0, LINK_WINDOW - 1, known, h->flags & FRAME_F_HELD);
		} else {
			uint8_t b4[4] = { (uint8_t)h->sack, (uint8_t)(h->sack >> 8),
					  (uint8_t)(h->sack >> 16), (uint8_t)(h->sack >> 24) };
			link_on_ack(l, h->ack, b4, 0, 32, known, false);
		}
	}
	if (h->flags & FRAME_F_ACKREQ) {
		l->echo_pending = true;
		l->echo_seq = h->seq;
	}
	if (h->type == FRAME_DATA)
		on_data(l, h, p);
}

/* The line watch: a period ends after WATCH_US with at least WATCH_MIN
 * damaged frames (or after 4 x WATCH_US); the line is unusable when even a
 * minimum-size frame arrives intact less than UNUSABLE_INTACT of the time. */
#define WATCH_US          2000000
#define WATCH_MIN         16
#define UNUSABLE_INTACT   0.05
#define UNUSABLE_REPEAT_US 10000000

void link_watch_line(struct link *l)
{
	const struct frame_stats *fs = frame_decoder_stats(l->dec);
	int64_t now = link_now_us();
	uint64_t good, bad, bytes;
	double intact;

	if (!l->watch_us) {
		l->watch_us = now;
		return;
	}
	good = fs->frames - l->watch_frames;
	bad = fs->damaged - l->watch_damaged;
	bytes = l->st.bytes_received - l->watch_bytes;
	if (now - l->watch_us < WATCH_US || (bad < WATCH_MIN && now - l->watch_us < 4 * WATCH_US))
		return;
	l->line_rate = link_error_rate(fs->good_bytes - l->watch_good_bytes, bad, bytes);
	l->watch_us = now;
	l->watch_frames = fs->frames;
	l->watch_good_bytes = fs->good_bytes;
	l->watch_damaged = fs->damaged;
	l->watch_bytes = l->st.bytes_received;
	if (!bad)
		return;
	intact = exp(-l->line_rate * (LINK_MIN_PAYLOAD + FRAME_OVERHEAD));
	log_info("link %s: line errors: %.2g per byte measured (%llu of %llu frames damaged), "
		 "frames of %u bytes, %llu retransmissions", transport_name(l->t), l->line_rate,
		 (unsigned long long)bad, (unsigned long long)(good + bad), l->cur_payload,
		 (unsigned long long)l->st.retransmissions);
	if (intact < UNUSABLE_INTACT && bad >= WATCH_MIN &&
	    (!l->unusable_said_us || now - l->unusable_said_us >= UNUSABLE_REPEAT_US)) {
		l->unusable_said_us = now;
		log_warn("link %s: line unusable: %.2g byte errors per byte measured; even a %u-byte "
			 "frame arrives intact only %.2g %% of the time (check the cable)",
			 transport_name(l->t), l->line_rate, LINK_MIN_PAYLOAD + FRAME_OVERHEAD, 100 * intact);
	}
}

bool link_line_lossy(const struct link *l)
{
	return l->line_rate > 0 || frame_decoder_stats(l->dec)->damaged > l->watch_damaged;
}

/* A partial frame that makes no progress for this long is given up. */
#define STALL_US 500000
/* SYN, SYNACK and REFUSE carry one HELLO or ERROR message, encoded into
 * 512 bytes (link_session.c). */
#define HANDSHAKE_FRAME_MAX (512 + FRAME_OVERHEAD)

void link_parse_frames(struct link *l)
{
	struct frame_hdr h;
	const uint8_t *p;
	int64_t now = link_now_us();

	while (frame_decoder_next(l->dec, &h, &p) == 1) {
		l->last_frame_us = now;
		on_frame(l, &h, p);
	}
	/* While a session is being opened only handshake frames count, and
	 * they are small: a longer frame awaited is the head of one cut off
	 * when the line died or the peer dropped its session mid-write, and
	 * waiting for the rest would swallow the SYN or SYNACKs that follow
	 * (a reconnect that never comes up). Rescan after its first byte. */
	while (l->state != LINK_UP && frame_decoder_awaited(l->dec) > HANDSHAKE_FRAME_MAX) {
		frame_decoder_skip(l->dec);
		l->st.stalled_frames++;
		while (frame_decoder_next(l->dec, &h, &p) == 1)
			on_frame(l, &h, p);
	}
	if (!frame_decoder_pending(l->dec)) {
		l->last_frame_us = now;
	} else if (now - l->last_frame_us > STALL_US) {
		/* e.g. the head of a frame cut off when the line died, now
		 * swallowing the handshake: rescan what follows it */
		frame_decoder_skip(l->dec);
		l->st.stalled_frames++;
		l->last_frame_us = now;
		while (frame_decoder_next(l->dec, &h, &p) == 1)
			on_frame(l, &h, p);
	}
}
