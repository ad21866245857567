/* frame.c - frame encoding and the resynchronising frame decoder. */
#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <zlib.h>

#include "common/frame.h"

#define DEC_CAP (2 * FRAME_MAX_BYTES)

struct frame_decoder {
	size_t start, end;		/* unparsed bytes are buf[start..end) */
	int in_garbage;			/* inside a counted run of garbage */
	struct frame_stats st;
	uint8_t buf[DEC_CAP];
};

static void put16(uint8_t *p, uint16_t v)
{
	p[0] = (uint8_t)v;
	p[1] = (uint8_t)(v >> 8);
}

static void put32(uint8_t *p, uint32_t v)
{
	for (int i = 0; i < 4; i++)
		p[i] = (uint8_t)(v >> (8 * i));
}

static uint16_t get16(const uint8_t *p)
{
	return (uint16_t)(p[0] | p[1] << 8);
}

static uint32_t get32(const uint8_t *p)
{
	return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static uint16_t hcrc(const uint8_t *p)
{
	return (uint16_t)(crc32(0, p, FRAME_HDR_BYTES - 2) & 0xFFFF);
}

static int type_ok(unsigned t)
{
	return t >= FRAME_DATA && t <= FRAME_REFUSE;
}

long frame_encode(const struct frame_hdr *h, const void *payload, uint8_t *out, size_t cap)
{
	size_t total = (size_t)h->len + FRAME_OVERHEAD;
	uint32_t pc;

	if (!type_ok(h->type) || (h->flags & ~FRAME_F_ALL) || h->len > FRAME_MAX_PAYLOAD ||
	    (h->len && !payload))
		return -EINVAL;
	if (cap < total)
		return -ENOSPC;
	out[0] = FRAME_SYNC0;
	out[1] = FRAME_SYNC1;
	out[2] = (uint8_t)(FRAME_VERSION << 4 | h->type);
	out[3] = h->flags;
	put16(out + 4, h->session);
	put16(out + 6, h->seq);
	put16(out + 8, h->ack);
	put32(out + 10, h->sack);
	put32(out + 14, h->len);
	put16(out + 18, hcrc(out));
	if (h->len)
		memcpy(out + FRAME_HDR_BYTES, payload, h->len);
	pc = (uint32_t)crc32(0, out + FRAME_HDR_BYTES, h->len);
	put32(out + FRAME_HDR_BYTES + h->len, pc);
	return (long)total;
}

void frame_refresh_ack(uint8_t *frame, uint16_t ack, uint32_t sack)
{
	put16(frame + 8, ack);
	put32(frame + 10, sack);
	put16(frame + 18, hcrc(frame));
}

int frame_parse_header(const uint8_t *p, struct frame_hdr *h)
{
	if (p[0] != FRAME_SYNC0 || p[1] != FRAME_SYNC1)
		return -EPROTO;
	if (get16(p + 18) != hcrc(p))
		return -EBADMSG;
	if (p[2] >> 4 != FRAME_VERSION || !type_ok(p[2] & 0xF) || (p[3] & ~FRAME_F_ALL))
		return -EPROTO;
	h->type = p[2] & 0xF;
	h->flags = p[3];
	h->session = get16(p + 4);
	h->seq = get16(p + 6);
	h->ack = get16(p + 8);
	h->sack = get32(p + 10);
	h->len = get32(p + 14);
	if (h->len > FRAME_MAX_PAYLOAD)
		return -EMSGSIZE;
	return 0;
}

struct frame_decoder *frame_decoder_new(void)
{
	struct frame_decoder *d = malloc(sizeof(*d));

	if (!d) {
		errno = ENOMEM;
		return NULL;
	}
	d->start = d->end = 0;
	d->in_garbage = 0;
	memset(&d->st, 0, sizeof(d->st));
	return d;
}

void frame_decoder_free(struct frame_decoder *d)
{
	free(d);
}

void frame_decoder_reset(struct frame_decoder *d)
{
	d->start = d->end = 0;
	d->in_garbage = 0;
}

static void compact(struct frame_decoder *d)
{
	if (d->start == 0)
		return;
	memmove(d->buf, d->buf + d->start, d->end - d->start);
	d->end -= d->start;
	d->start = 0;
}

uint8_t *frame_decoder_space(struct frame_decoder *d, size_t *room)
{
	/* Keep the buffer's tail large enough for a maximal read. */
	if (DEC_CAP - d->end < FRAME_MAX_BYTES)
		compact(d);
	*room = DEC_CAP - d->end;
	return d->buf + d->end;
}

void frame_decoder_commit(struct frame_decoder *d, size_t n)
{
	if (n > DEC_CAP - d->end)
		n = DEC_CAP - d->end;
	d->end += n;
}

size_t frame_decoder_feed(struct frame_decoder *d, const void *data, size_t n)
{
	size_t room;
	uint8_t *p = frame_decoder_space(d, &room);

	if (n > room)
		n = room;
	memcpy(p, data, n);
	d->end += n;
	return n;
}

/* Skips one byte as garbage (counting a run once) after a frame failed a
 * check: each failure is a damaged frame. */
static void skip_byte(struct frame_decoder *d)
{
	d->st.damaged++;
	if (!d->in_garbage) {
		d->st.resyncs++;
		d->in_garbage = 1;
	}
	d->st.garbage_bytes++;
	d->start++;
}

int frame_decoder_next(struct frame_decoder *d, struct frame_hdr *h, const uint8_t **payload)
{
	for (;;) {
		size_t avail = d->end - d->start;
		const uint8_t *p = d->buf + d->start;
		const uint8_t *s;
		int rc;

		if (avail < 2) {
			if (avail == 1 && p[0] != FRAME_SYNC0) {
				if (!d->in_garbage) {
					d->st.resyncs++;
					d->st.damaged++;
					d->in_garbage = 1;
				}
				d->st.garbage_bytes++;
				d->start++;
			}
			if (d->start == d->end)
				d->start = d->end = 0;
			return 0;
		}
		if (p[0] != FRAME_SYNC0 || p[1] != FRAME_SYNC1) {
			/* Jump to the next candidate sync byte. */
			s = memchr(p + 1, FRAME_SYNC0, avail - 1);
			size_t skip = s ? (size_t)(s - p) : avail;
			if (!d->in_garbage) {
				d->st.resyncs++;
				d->st.damaged++;	/* a frame whose sync was hit */
				d->in_garbage = 1;
			}
			d->st.garbage_bytes += skip;
			d->start += skip;
			continue;
		}
		if (avail < FRAME_HDR_BYTES)
			return 0;
		rc = frame_parse_header(p, h);
		if (rc < 0) {
			if (rc == -EBADMSG)
				d->st.bad_hcrc++;
			else if (rc == -EMSGSIZE)
				d->st.oversize++;
			else
				d->st.bad_header++;
			skip_byte(d);
			continue;
		}
		if (avail < (size_t)h->len + FRAME_OVERHEAD)
			return 0;
		if ((uint32_t)crc32(0, p + FRAME_HDR_BYTES, h->len) != get32(p + FRAME_HDR_BYTES + h->len)) {
			d->st.bad_pcrc++;
			skip_byte(d);
			continue;
		}
		*payload = p + FRAME_HDR_BYTES;
		d->start += (size_t)h->len + FRAME_OVERHEAD;
		d->in_garbage = 0;
		d->st.frames++;
		d->st.good_bytes += (size_t)h->len + FRAME_OVERHEAD;
		return 1;
	}
}

const struct frame_stats *frame_decoder_stats(const struct frame_decoder *d)
{
	return &d->st;
}

size_t frame_decoder_pending(const struct frame_decoder *d)
{
	return d->end - d->start;
}

size_t frame_decoder_awaited(const struct frame_decoder *d)
{
	struct frame_hdr h;

	if (d->end - d->start < FRAME_HDR_BYTES || frame_parse_header(d->buf + d->start, &h) < 0)
		return 0;
	return (size_t)h.len + FRAME_OVERHEAD;
}

void frame_decoder_skip(struct frame_decoder *d)
{
	if (d->start < d->end)
		skip_byte(d);
}
