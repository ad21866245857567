/* link_tx.c - the sending half of selective repeat: frame building, loss
 * detection from acks and probe echoes, piecewise resend, RTT, the frame
 * size estimator and the timers. */
#include <errno.h>
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>

#include "common/link_priv.h"
#include "common/log.h"
#include "common/version.h"

#define SYN_INTERVAL_US      250000
#define KEEPALIVE_US         500000
#define RTO_MIN_US           1000000	/* a last resort: probes find losses first */
#define RTO_MAX_US           2000000
#define RTO_INIT_US          1000000
#define PROBE_MIN_US         2000
#define PROBE_MAX_US         250000
/* Bytes queued for writing beyond which no new frame is built: enough to
 * keep the line busy in few writes (small frames on a lossy line), small
 * enough that acks and probes are not delayed long (repeats go first). */
#define OUT_HIGH(l)          (4 * (size_t)(l)->cur_payload + 16384)
/* A sent frame's buffer is kept for the slot's next frame up to this size. */
#define SLOT_KEEP_BYTES      8192

void link_rtt_sample(struct link *l, int64_t r)
{
	if (r < 0)
		r = 0;
	if (!l->have_rtt || r < l->low_rtt_us)
		l->low_rtt_us = r;
	else
		l->low_rtt_us += (r - l->low_rtt_us) / 64;
	if (!l->have_rtt) {
		l->srtt_us = r;
		l->rttvar_us = r / 2;
		l->have_rtt = true;
	} else {
		int64_t d = r > l->srtt_us ? r - l->srtt_us : l->srtt_us - r;
		l->rttvar_us = (3 * l->rttvar_us + d) / 4;
		l->srtt_us = (7 * l->srtt_us + r) / 8;
	}
}

static int64_t base_rto(const struct link *l)
{
	int64_t rto = l->have_rtt ? l->srtt_us + 4 * l->rttvar_us : RTO_INIT_US;

	if (rto < RTO_MIN_US)
		rto = RTO_MIN_US;
	if (rto > RTO_MAX_US)
		rto = RTO_MAX_US;
	return rto;
}

/* Frame size from the observed loss: with a per-byte loss probability q
 * the goodput n/(n+h) * (1-q)^(n+h) of payload n peaks near sqrt(h/q).
 * Outcomes are counted over 32 frames and then halved (forgetting); a
 * period without loss doubles the size. */
#define EST_PERIOD 32
/* What a frame costs beyond its payload, in bytes: its framing, and as much
 * again for handling it (a write, a read, an ack, a CRC pass). The optimum
 * is flat: sqrt(2) x sqrt(h/q) loses little of the line's goodput to errors
 * and cuts the frames to handle on a fast line. (With 4 x the framing, the
 * frames of a 1e-3 flip+drop+dup line settled near 170 bytes and cost 38 MB
 * on the wire per 16 MiB, against 32.5 MB at 110 bytes and less CPU.) */
#define FRAME_COST_BYTES (2.0 * (FRAME_OVERHEAD + MSG_HDR_BYTES))
static void estimate(struct link *l, size_t frame_bytes, bool lost)
{
	double q, n;
	uint32_t cap;

	if (lost) {
		l->est_loss_us = link_now_us();
		l->est_lost += 1;
		l->est_lost_bytes += (double)frame_bytes;
	} else {
		l->est_ok_bytes += (double)frame_bytes;
	}
	/* A period is 32 outcomes and at least one round trip: an ack can
	 * bring hundreds of arrivals at once (a hole filled, a block of news)
	 * and the losses among them come with the same ack, after them;
	 * ending (and halving) periods inside that burst would forget them. */
	if (++l->est_n < EST_PERIOD || (l->have_rtt && link_now_us() - l->est_period_us < l->srtt_us))
		return;
	l->est_period_us = link_now_us();
	cap = link_initial_payload(l, l->peer.max_payload);
	/* Doubling needs a line without loss for a while, not only a period:
	 * one ack can bring hundreds of arrivals at once (a hole filled, a
	 * block of news) and end several periods before the losses among
	 * them are counted. */
	if (l->est_lost < 0.5 && (!l->est_loss_us || link_now_us() - l->est_loss_us > 2 * l->srtt_us + 2000)) {
		n = 2.0 * l->cur_payload;
	} else if (l->est_lost < 0.5) {
		n = l->cur_payload;
	} else {
		q = l->est_lost / (l->est_ok_bytes + l->est_lost_bytes);
		n = sqrt(FRAME_COST_BYTES / q);
		/* growth by half at most per period under loss: one period's
		 * figures can be off (a burst of arrivals before its losses),
		 * and every frame cut larger than the size that follows is
		 * resent in pieces */
		if (n > 1.5 * l->cur_payload)
			n = 1.5 * l->cur_payload;
	}
	if (n > cap)
		n = cap;
	if (n < LINK_FLOOR_PAYLOAD)
		n = LINK_FLOOR_PAYLOAD;
	l->cur_payload = (uint32_t)n;
	/* a wide window opens once the frame size has followed the line for
	 * a few periods: thousands of frames cut too large for a bad line
	 * would all be lost and cost their bytes again as pieces */
	if (l->cwnd < l->window)
		l->cwnd = l->cwnd * 2 > l->window ? l->window : (uint16_t)(l->cwnd * 2);
	l->est_n = 0;
	l->est_ok_bytes /= 2;
	l->est_lost_bytes /= 2;
	l->est_lost /= 2;
}

/* Resends a frame larger than the current payload size as pieces, so that
 * a frame cut when the line was clean still gets through a noisy line: the
 * receiver collects the pieces across repeats. */
static int send_pieces(struct link *l, struct link_txslot *s)
{
	struct frame_hdr h;
	uint32_t unit = l->cur_payload < FRAME_PIECE_UNIT ? FRAME_PIECE_UNIT :
			l->cur_payload - l->cur_payload % FRAME_PIECE_UNIT;
	uint8_t *buf = malloc(unit + FRAME_PIECE_HDR + FRAME_OVERHEAD);
	const uint8_t *pl = s->frame + FRAME_HDR_BYTES;

	if (!buf || frame_parse_header(s->frame, &h) < 0) {
		free(buf);
		return -ENOMEM;
	}
	for (uint32_t off = 0; off < h.len; off += unit) {
		uint32_t n = h.len - off < unit ? h.len - off : unit;
		struct frame_hdr ph = h;
		long k;

		ph.flags |= FRAME_F_PIECE;
		ph.ack = link_cur_ack(l);
		ph.sack = link_cur_sack(l);
		ph.len = n + FRAME_PIECE_HDR;
		/* build payload in place after the header slot */
		uint8_t *q = buf + FRAME_HDR_BYTES;
		for (int i = 0; i < 4; i++) {
			q[i] = (uint8_t)(off >> (8 * i));
			q[4 + i] = (uint8_t)(h.len >> (8 * i));
		}
		memcpy(q + FRAME_PIECE_HDR, pl + off, n);
		k = frame_encode(&ph, q, buf, unit + FRAME_PIECE_HDR + FRAME_OVERHEAD);
		if (k < 0 || link_out_append_repeat(l, buf, (size_t)k) < 0) {
			free(buf);
			return -ENOMEM;
		}
		l->st.retrans_bytes += (uint64_t)k;
		l->st.piece_frames++;
	}
	free(buf);
	return 0;
}

/* Sends slot s again. lost: it is known lost (an outcome for the size
 * estimator); otherwise a spare copy while the window is stalled. */
static void resend(struct link *l, struct link_txslot *s, bool lost)
{
	if (lost)
		estimate(l, s->len, true);
	s->spared = !lost;
	if (s->len - FRAME_OVERHEAD > 2 * l->cur_payload && s->len - FRAME_OVERHEAD > FRAME_PIECE_UNIT) {
		if (send_pieces(l, s) < 0)
			return;
	} else {
		frame_refresh_ack(s->frame, link_cur_ack(l), link_cur_sack(l));
		if (link_out_append_repeat(l, s->frame, s->len) < 0)
			return;
		l->st.retrans_bytes += s->len;
	}
	l->ack_pending = false;
	s->tries++;
	s->stamp = ++l->tx_stamp;
	s->sent_us = link_now_us();
	if (lost)
		s->rto_us = s->rto_us * 2 > RTO_MAX_US ? RTO_MAX_US : s->rto_us * 2;
	l->st.retransmissions++;
}

static void retransmit(struct link *l, struct link_txslot *s, bool fast)
{
	resend(l, s, true);
	if (fast)
		l->st.fast_retransmissions++;
}

/* A window stalled on a lossy line: every frame sent is acked but a few
 * that were lost again and again, and the line idles while each repeat
 * waits a round trip (or a probe) to be known lost. Spare copies cut the
 * rounds: with a frame loss p, both copies fail with p^2. Only the oldest
 * frames still missing block the window: each of the first SPARE_FRAMES
 * gets one spare copy per loss-driven repeat, the first SPARE_DOUBLE two
 * (all three lost: p^3). Called from 3/4 full on, so that the oldest are
 * usually through before the window stops. */
#define SPARE_FRAMES 32
#define SPARE_DOUBLE 4
static void send_spares(struct link *l)
{
	int64_t now = link_now_us(), gap = l->have_rtt ? l->srtt_us / 2 : 1000;
	uint16_t inflight = (uint16_t)(l->tx_next - l->tx_base);

	if (l->est_lost < 0.5 || l->cur_payload > SLOT_KEEP_BYTES)
		return;		/* no loss seen lately, or frames too big to copy freely */
	for (uint16_t i = 0, n = 0; i < inflight && n < SPARE_FRAMES && link_out_pending(l) < OUT_HIGH(l); i++) {
		struct link_txslot *s = LINK_TX(l, l->tx_base + i);
		if (!s->used || s->sacked)
			continue;
		n++;
		if (!s->spared && now - s->sent_us >= gap && s->len - FRAME_OVERHEAD <= l->cur_payload) {
			/* the very oldest block the most: two spares */
			for (int c = 0; c < (n <= SPARE_DOUBLE ? 2 : 1); c++) {
				resend(l, s, false);
				l->st.spare_copies++;
			}
		}
	}
}


/* newest: a stamp known to have arrived (a probe's), or 0. */
void link_on_ack(struct link *l, uint16_t ack, const uint8_t *bits, unsigned lo, unsigned hi,
		 uint64_t newest, bool held)
{
	uint16_t inflight = (uint16_t)(l->tx_next - l->tx_base);
	uint16_t d = (uint16_t)(ack - l->tx_base);
	int64_t now = link_now_us();

	if (d > inflight)
		return;		/* acknowledges nothing we sent: stale */
	for (uint16_t i = 0; i < d; i++) {
		struct link_txslot *s = LINK_TX(l, l->tx_base + i);
		if (!s->used)
			continue;
		/* An ack is news about a frame only if no sack told of it
		 * before: a frame held behind a hole would inflate the RTT. */
		if (s->tries == 1 && !s->sacked) {
			link_rtt_sample(l, now - s->sent_us);
			estimate(l, s->len, false);
		}
		if (s->first_stamp > newest)
			newest = s->first_stamp;
		s->used = false;
		l->tx_bytes -= s->len - FRAME_OVERHEAD;
		if (s->cap > SLOT_KEEP_BYTES) {	/* big frames: do not keep a window of them */
			free(s->frame);
			s->frame = NULL;
			s->cap = 0;
		}
	}
	l->tx_base = ack;
	if (d)
		pthread_cond_broadcast(&l->cv);
	inflight = (uint16_t)(l->tx_next - l->tx_base);
	if (held && inflight) {	/* the receiver has it but its queue is full */
		struct link_txslot *s = LINK_TX(l, l->tx_base);
		if (s->used) {
			if (!s->sacked && s->tries == 1)
				estimate(l, s->len, false);
			s->sacked = true;
			if (s->first_stamp > newest)
				newest = s->first_stamp;
		}
	}
	for (unsigned i = lo; i < hi && i + 1u < inflight; i++) {
		uint16_t off = (uint16_t)(1 + i);
		struct link_txslot *s;
		if (!(bits[i / 8] & (1u << (i % 8))) || off >= inflight)
			continue;
		s = LINK_TX(l, l->tx_base + off);
		if (s->used) {
			/* first news of an arrival: an outcome for the size
			 * estimator now, not in the burst when the gap fills */
			if (!s->sacked && s->tries == 1) {
				link_rtt_sample(l, now - s->sent_us);
				estimate(l, s->len, false);
			}
			s->sacked = true;
			if (s->first_stamp > newest)
				newest = s->first_stamp;
		}
	}
	/* The stream keeps order: a frame sent before one that arrived is lost.
	 * Only frames this ack covers (seq ack, and the bits [lo, hi)) are
	 * known not to have arrived; what arrived may be known from earlier
	 * acks (they were sent before this one). */
	if (newest < l->newest_arrived)
		newest = l->newest_arrived;
	l->newest_arrived = newest;
	for (uint16_t i = 0; i < inflight && link_out_pending(l) < 2 * OUT_HIGH(l); i++) {
		struct link_txslot *s;
		if (i && i < lo + 1)
			i = (uint16_t)(lo + 1);
		if (i > hi || i >= inflight)
			break;
		s = LINK_TX(l, l->tx_base + i);
		if (s->used && !s->sacked && s->stamp < newest)
			retransmit(l, s, true);
	}
}

void link_fill_window(struct link *l)
{
	while (l->txq_head && (uint16_t)(l->tx_next - l->tx_base) < l->cwnd &&
	       l->tx_bytes < LINK_WINDOW_BYTES && link_out_pending(l) < OUT_HIGH(l)) {
		struct link_txmsg *m = l->txq_head;
		struct link_txslot *s = LINK_TX(l, l->tx_next);
		size_t left = m->len - m->off;
		uint32_t n = left < l->cur_payload ? (uint32_t)left : l->cur_payload;
		struct frame_hdr h = {
			.type = FRAME_DATA, .flags = n < left ? FRAME_F_MORE : 0,
			.session = (uint16_t)l->session, .seq = l->tx_next,
			.ack = link_cur_ack(l), .sack = link_cur_sack(l), .len = n,
		};
		long k;

		if (s->cap < n + FRAME_OVERHEAD) {
			uint8_t *q = realloc(s->frame, n + FRAME_OVERHEAD);
			if (!q)
				return;
			s->frame = q;
			s->cap = n + FRAME_OVERHEAD;
		}
		k = frame_encode(&h, m->buf + m->off, s->frame, s->cap);
		if (k < 0 || link_out_append(l, s->frame, (size_t)k) < 0)
			return;
		l->ack_pending = false;
		s->len = (size_t)k;
		s->used = true;
		s->sacked = false;
		s->spared = false;
		s->tries = 1;
		s->stamp = s->first_stamp = ++l->tx_stamp;
		s->sent_us = link_now_us();
		s->rto_us = base_rto(l);
		l->tx_next++;
		l->tx_bytes += n;
		l->st.payload_sent += n;
		m->off += n;
		if (m->off == m->len) {
			l->txq_head = m->next;
			if (!l->txq_head)
				l->txq_tail = NULL;
			l->txq_bytes -= m->len;
			free(m->buf);
			free(m);
			pthread_cond_broadcast(&l->cv);
		}
	}
	/* how long messages wait for room in the window (a stalled window) */
	{
		bool full = l->txq_head && ((uint16_t)(l->tx_next - l->tx_base) >= l->cwnd ||
					    l->tx_bytes >= LINK_WINDOW_BYTES);
		/* the oldest missing frames get spares before the window stalls */
		bool filling = l->txq_head && ((uint16_t)(l->tx_next - l->tx_base) >= l->cwnd / 4 * 3 ||
					       l->tx_bytes >= LINK_WINDOW_BYTES / 4 * 3);
		int64_t now;

		l->win_filling = filling;
		if (filling)
			send_spares(l);
		now = full || l->win_full_since ? link_now_us() : 0;
		if (full && !l->win_full_since)
			l->win_full_since = now;
		else if (!full && l->win_full_since) {
			l->st.window_full_us += (uint64_t)(now - l->win_full_since);
			l->win_full_since = 0;
		}
	}
}

void link_send_probe(struct link *l)
{
	l->probe_seq++;
	l->probe_stamp[l->probe_seq % 16] = ++l->tx_stamp;
	l->probe_sent_us = l->probe_time[l->probe_seq % 16] = link_now_us();
	l->probe_out = true;
	l->st.probes++;
	link_send_ack(l, FRAME_F_ACKREQ, l->probe_seq, 1);
}

/* Every 2 x RTT + 1 ms (2..250 ms) for the tail of a burst. A stalled
 * window sends nothing new that could reveal a lost repeat: from 3/4 full
 * on, a probe follows every 1.5 x the line's unqueued RTT (>= 0.5 ms;
 * repeats go out ahead of any queue). */
#define PROBE_STALL_MIN_US 500
#define SLOT_SCAN_US       500
static int64_t probe_interval(const struct link *l)
{
	int64_t p = l->have_rtt ? 2 * l->srtt_us + 1000 : RTO_INIT_US / 4;

	if (l->win_filling && l->have_rtt) {
		p = l->low_rtt_us + l->low_rtt_us / 2;
		return p < PROBE_STALL_MIN_US ? PROBE_STALL_MIN_US : p > PROBE_MAX_US ? PROBE_MAX_US : p;
	}
	return p < PROBE_MIN_US ? PROBE_MIN_US : p > PROBE_MAX_US ? PROBE_MAX_US : p;
}

/* Runs timers; returns the time (us) until the next one is due. */
int64_t link_run_timers(struct link *l)
{
	int64_t now = link_now_us(), next = 1000000;

	if (l->state == LINK_CONNECTING && l->cfg.role == LINK_ROLE_HOST) {
		if (!l->session) {
			l->session = link_new_session_id();
			link_reset_window(l);
		}
		if (now - l->last_syn_us >= SYN_INTERVAL_US) {
			link_send_hello(l, FRAME_SYN);
			l->last_syn_us = now;
		}
		next = l->last_syn_us + SYN_INTERVAL_US - now;
	}
	if (l->state != LINK_UP)
		return next < 0 ? 0 : next;
	if (now - l->last_rx_us >= (int64_t)l->cfg.dead_ms * 1000) {
		char why[128] = "no answer from the peer";
		if (l->line_rate > 0)
			snprintf(why, sizeof(why), "no answer from the peer (the line measured %.2g byte "
				 "errors per byte)", l->line_rate);
		link_session_lost(l, l->cfg.role == LINK_ROLE_HOST && l->t->reopen, why);
		return 0;
	}
	if (l->cfg.role == LINK_ROLE_HOST) {
		if (now - l->last_rx_us >= KEEPALIVE_US && now - l->last_keepalive_us >= KEEPALIVE_US) {
			link_send_probe(l);
			l->last_keepalive_us = now;
		}
		int64_t k = (l->last_rx_us > l->last_keepalive_us ? l->last_rx_us : l->last_keepalive_us) +
			    KEEPALIVE_US - now;
		if (k < next)
			next = k;
	}
	{
		int64_t d = l->last_rx_us + (int64_t)l->cfg.dead_ms * 1000 - now;
		if (d < next)
			next = d;
	}
	/* The window's timers are scanned at most every SLOT_SCAN_US (a wide
	 * window has thousands of frames out, and the I/O thread comes here
	 * after every batch). */
	if (l->tx_next != l->tx_base && now < l->slot_scan_us) {
		if (l->slot_scan_us - now < next)
			next = l->slot_scan_us - now;
		return next < 0 ? 0 : next;
	}
	int64_t before = next;
	next = SLOT_SCAN_US;
	/* Tail loss: frames out and nothing newer to reveal a loss -> probe. */
	if (l->tx_next != l->tx_base) {
		int64_t pi = probe_interval(l);
		int64_t oldest = INT64_MAX;
		for (uint16_t i = 0; i < (uint16_t)(l->tx_next - l->tx_base); i++) {
			struct link_txslot *s = LINK_TX(l, l->tx_base + i);
			if (s->used && !s->sacked && s->sent_us < oldest)
				oldest = s->sent_us;
		}
		if (oldest != INT64_MAX) {
			int64_t due = (oldest > l->probe_sent_us ? oldest : l->probe_sent_us) + pi;
			if (due <= now) {
				link_send_probe(l);
				due = now + pi;
			}
			if (due - now < next)
				next = due - now;
		}
	}
	for (uint16_t i = 0; i < (uint16_t)(l->tx_next - l->tx_base); i++) {
		struct link_txslot *s = LINK_TX(l, l->tx_base + i);
		int64_t due;
		if (!s->used || s->sacked)
			continue;
		due = s->sent_us + s->rto_us;
		if (due <= now) {
			if (link_out_pending(l) >= 4 * OUT_HIGH(l))
				break;
			retransmit(l, s, false);
			due = s->sent_us + s->rto_us;
		}
		if (due - now < next)
			next = due - now;
	}
	l->slot_scan_us = now + (next < 0 ? 0 : next);
	if (before < next)
		next = before;
	return next < 0 ? 0 : next;
}
