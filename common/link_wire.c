/* link_wire.c - the link's output side of the wire: the write buffer, the
 * ack/sack it puts in every frame, control frames. */
#include <errno.h>
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "common/link_priv.h"
#include "common/log.h"
#include "common/version.h"

int link_out_append(struct link *l, const uint8_t *p, size_t n)
{
	if (l->out_off && l->out_off == l->out_len)
		l->out_off = l->out_len = 0;
	if (l->out_cap - l->out_len < n) {
		size_t cap = l->out_cap ? l->out_cap : 4 * FRAME_MAX_BYTES;
		uint8_t *q;

		if (l->out_off) {	/* reclaim the written head first */
			memmove(l->out, l->out + l->out_off, l->out_len - l->out_off);
			l->out_len -= l->out_off;
			l->out_off = 0;
		}
		while (cap - l->out_len < n)
			cap *= 2;
		if (cap != l->out_cap) {
			q = realloc(l->out, cap);
			if (!q)
				return -ENOMEM;
			l->out = q;
			l->out_cap = cap;
		}
	}
	memcpy(l->out + l->out_len, p, n);
	l->out_len += n;
	l->st.frames_sent++;
	return 0;
}

size_t link_out_pending(const struct link *l)
{
	return l->out_len - l->out_off;
}

uint16_t link_cur_ack(const struct link *l)
{
	return l->rx_next;
}

uint32_t link_cur_sack(const struct link *l)
{
	uint32_t s = 0;

	for (unsigned i = 0; i < 32 && i + 1 < LINK_WINDOW; i++) {
		uint16_t seq = (uint16_t)(l->rx_next + 1 + i);
		if (l->rx[seq % LINK_WINDOW].used)
			s |= 1u << i;
	}
	return s;
}

/* The whole receive window as a bitmap: bit i <-> seq ack + 1 + i. */
static void full_sack(const struct link *l, uint8_t out[LINK_SACK_BYTES])
{
	memset(out, 0, LINK_SACK_BYTES);
	for (unsigned i = 0; i + 1 < LINK_WINDOW; i++)
		if (l->rx[(uint16_t)(l->rx_next + 1 + i) % LINK_WINDOW].used)
			out[i / 8] |= (uint8_t)(1u << (i % 8));
}

void link_send_ack(struct link *l, uint8_t flags, uint16_t seq)
{
	uint8_t bm[LINK_SACK_BYTES];
	size_t n = LINK_SACK_BYTES;

	full_sack(l, bm);
	while (n > 4 && !bm[n - 1])
		n--;		/* trailing zeros are implied: short acks survive a bad line */
	if (l->rx[l->rx_next % LINK_WINDOW].used)
		flags |= FRAME_F_HELD;	/* seq `ack` is here, waiting for queue room */
	link_send_ctl_seq(l, FRAME_ACK, flags, seq, bm, n);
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
