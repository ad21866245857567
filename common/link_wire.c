/* link_wire.c - the link's output side of the wire: the write buffer, the
 * ack/sack it puts in every frame, control frames. */
#include <errno.h>
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "common/link_ack.h"
#include "common/link_priv.h"
#include "common/log.h"
#include "common/version.h"

static size_t frame_len_at(const uint8_t *p)
{
	return FRAME_OVERHEAD + ((size_t)p[14] | (size_t)p[15] << 8 | (size_t)p[16] << 16 | (size_t)p[17] << 24);
}

static int outq_append(struct link_outq *q, const uint8_t *p, size_t n)
{
	if (q->off && q->off == q->len)
		q->off = q->len = q->fstart = 0;
	if (q->cap - q->len < n) {
		size_t cap = q->cap ? q->cap : 4 * FRAME_MAX_BYTES;
		uint8_t *b;

		if (q->fstart) {	/* reclaim the written head first (whole frames) */
			memmove(q->buf, q->buf + q->fstart, q->len - q->fstart);
			q->len -= q->fstart;
			q->off -= q->fstart;
			q->fstart = 0;
		}
		while (cap - q->len < n)
			cap *= 2;
		if (cap != q->cap) {
			b = realloc(q->buf, cap);
			if (!b)
				return -ENOMEM;
			q->buf = b;
			q->cap = cap;
		}
	}
	memcpy(q->buf + q->len, p, n);
	q->len += n;
	return 0;
}

/* k more bytes were written: moves fstart over the frames done. */
static void outq_advance(struct link_outq *q, size_t k)
{
	q->off += k;
	while (q->fstart < q->off && q->fstart + frame_len_at(q->buf + q->fstart) <= q->off)
		q->fstart += frame_len_at(q->buf + q->fstart);
	if (q->off == q->len)
		q->off = q->len = q->fstart = 0;
}

static void outq_drop(struct link_outq *q)
{
	if (q->off > q->fstart)	/* mid-frame: finish it */
		q->len = q->fstart + frame_len_at(q->buf + q->fstart);
	else
		q->len = q->off;
	if (q->off == q->len)
		q->off = q->len = q->fstart = 0;
}

int link_out_append(struct link *l, const uint8_t *p, size_t n)
{
	if (outq_append(&l->out, p, n) < 0)
		return -ENOMEM;
	l->st.frames_sent++;
	return 0;
}

int link_out_append_repeat(struct link *l, const uint8_t *p, size_t n)
{
	if (outq_append(&l->rep, p, n) < 0)
		return -ENOMEM;
	l->st.frames_sent++;
	return 0;
}

size_t link_out_pending(const struct link *l)
{
	return l->out.len - l->out.off + l->rep.len - l->rep.off;
}

int link_out_write(struct link *l)
{
	for (;;) {
		struct link_outq *q;
		size_t n;
		ssize_t k;

		/* repeats first, but never inside a new frame half written */
		if (l->rep.off < l->rep.len && (l->out.off == l->out.fstart || l->rep.off > l->rep.fstart)) {
			q = &l->rep;
			n = q->len - q->off;
		} else if (l->out.off < l->out.len) {
			q = &l->out;
			n = q->len - q->off;
			if (l->rep.off < l->rep.len)	/* up to the end of this frame */
				n = q->fstart + frame_len_at(q->buf + q->fstart) - q->off;
		} else {
			return 0;
		}
		k = l->t->write(l->t, q->buf + q->off, n, 0);
		if (k < 0)
			return (int)k;
		if (k == 0)
			return 0;
		outq_advance(q, (size_t)k);
		l->st.bytes_sent += (uint64_t)k;
		l->st.writes++;
	}
}

void link_out_drop(struct link *l)
{
	/* a queue starts only at a frame boundary of the other: at most one
	 * of the two is in the middle of a frame */
	outq_drop(&l->rep);
	outq_drop(&l->out);
}

void link_out_free(struct link *l)
{
	free(l->out.buf);
	free(l->rep.buf);
	memset(&l->out, 0, sizeof(l->out));
	memset(&l->rep, 0, sizeof(l->rep));
}

uint16_t link_cur_ack(const struct link *l)
{
	return l->rx_next;
}

uint32_t link_cur_sack(const struct link *l)
{
	uint32_t s = 0;

	for (unsigned i = 0; i < 32 && i + 1 < l->window; i++) {
		uint16_t seq = (uint16_t)(l->rx_next + 1 + i);
		if (LINK_RX(l, seq)->used)
			s |= 1u << i;
	}
	return s;
}

/* The receive window as a bitmap: bit i <-> seq ack + 1 + i, up to the
 * newest frame held (the rest is zero). */
static void full_sack(const struct link *l, uint8_t *out, size_t bytes)
{
	unsigned top = (uint16_t)(l->rx_top - l->rx_next);

	memset(out, 0, bytes);
	if (top > l->window)
		top = 0;	/* rx_top fell behind: nothing held after rx_next */
	for (unsigned i = 0; i + 1 < top; i++)
		if (LINK_RX(l, l->rx_next + 1 + i)->used)
			out[i / 8] |= (uint8_t)(1u << (i % 8));
}

/* The wide window's ack: blocks aligned on LINK_ACK_BLOCK seqs (so that
 * news can be tracked per block), clipped to [ack + 1, window end); the
 * block holding the newest frame reaches the window's end. */
static void send_wide_ack(struct link *l, uint8_t flags, uint16_t seq, int copies)
{
	uint8_t bm[LINK_WIDE_SACK_BYTES], out[LINK_ACK_HDR_BYTES + LINK_WIDE_SACK_BYTES];
	unsigned nbits = LINK_WINDOW_WIDE - 1, top = (uint16_t)(l->rx_top - l->rx_next);
	unsigned base[LINK_WINDOW_WIDE / LINK_ACK_BLOCK + 2], span[LINK_WINDOW_WIDE / LINK_ACK_BLOCK + 2];
	unsigned nb = 0, b = 0;
	bool all = flags & (FRAME_F_ECHO | FRAME_F_ACKREQ);

	if (top > l->window)
		top = 0;
	full_sack(l, bm, LINK_WIDE_SACK_BYTES);
	for (unsigned at = 0; at < nbits; b++) {
		uint16_t s0 = (uint16_t)(l->rx_next + 1 + at);
		unsigned n = LINK_ACK_BLOCK - s0 % LINK_ACK_BLOCK;
		uint8_t *dirty = &l->rx_dirty[s0 / LINK_ACK_BLOCK];
		bool last = at + n >= top;

		if (last)
			n = nbits - at;
		if (all || b < 2 || last || *dirty) {
			base[nb] = at;
			span[nb++] = n;
		}
		*dirty = 0;
		at += n;
	}
	for (int c = 0; c < copies; c++)
		for (unsigned k = 0; k < nb; k++) {
			size_t n = link_ack_encode(bm, base[k], span[k], out, sizeof(out));
			l->st.acks_sent++;
			l->st.ack_payload_bytes += n;
			link_send_ctl_seq(l, FRAME_ACK, flags, seq, out, n);
		}
}

void link_send_ack(struct link *l, uint8_t flags, uint16_t seq, int copies)
{
	uint8_t bm[LINK_SACK_BYTES];
	size_t n = LINK_SACK_BYTES;

	if (LINK_RX(l, l->rx_next)->used)
		flags |= FRAME_F_HELD;	/* seq `ack` is here, waiting for queue room */
	if (l->window == LINK_WINDOW_WIDE) {
		send_wide_ack(l, flags, seq, copies);
		return;
	}
	full_sack(l, bm, LINK_SACK_BYTES);
	while (n > 4 && !bm[n - 1])
		n--;		/* trailing zeros are implied: short acks survive a bad line */
	for (int c = 0; c < copies; c++) {
		l->st.acks_sent++;
		l->st.ack_payload_bytes += n;
		link_send_ctl_seq(l, FRAME_ACK, flags, seq, bm, n);
	}
}

void link_send_ctl(struct link *l, uint8_t type, uint8_t flags, const uint8_t *payload, size_t len)
{
	link_send_ctl_seq(l, type, flags, 0, payload, len);
}

void link_send_ctl_seq(struct link *l, uint8_t type, uint8_t flags, uint16_t seq,
			 const uint8_t *payload, size_t len)
{
	uint8_t stackbuf[FRAME_OVERHEAD];
	uint8_t *buf = len ? malloc(len + FRAME_OVERHEAD) : stackbuf;
	struct frame_hdr h = {
		.type = type, .flags = flags, .session = (uint16_t)l->session, .seq = seq,
		.ack = link_cur_ack(l), .sack = link_cur_sack(l), .len = (uint32_t)len,
	};
	long n;

	if (!buf)
		return;
	n = frame_encode(&h, payload, buf, len + FRAME_OVERHEAD);
	if (n > 0)
		link_out_append(l, buf, (size_t)n);
	if (buf != stackbuf)
		free(buf);
	if (type == FRAME_ACK)
		l->ack_pending = false;
}
