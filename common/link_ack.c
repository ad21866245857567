/* link_ack.c - encoder and decoder of the wide window's compact ACK
 * blocks (PROTOCOL.md section 2, "Wide window"). */
#include <errno.h>
#include <string.h>

#include "common/link_ack.h"

static int bit(const uint8_t *b, unsigned i)
{
	return b[i / 8] >> (i % 8) & 1;
}

static void set_bit(uint8_t *b, unsigned i, int v)
{
	if (v)
		b[i / 8] |= (uint8_t)(1u << (i % 8));
	else
		b[i / 8] &= (uint8_t)~(1u << (i % 8));
}

/* Clears bits [lo, hi): the ends bit by bit, the bytes between at once. */
static void clear_bits(uint8_t *b, unsigned lo, unsigned hi)
{
	while (lo < hi && lo % 8)
		set_bit(b, lo++, 0);
	while (hi > lo && hi % 8)
		set_bit(b, --hi, 0);
	if (hi > lo)
		memset(b + lo / 8, 0, (hi - lo) / 8);
}

static unsigned leb_len(unsigned v)
{
	return v < 0x80 ? 1 : v < 0x4000 ? 2 : 3;
}

static void put16(uint8_t *p, unsigned v)
{
	p[0] = (uint8_t)v;
	p[1] = (uint8_t)(v >> 8);
}

size_t link_ack_encode(const uint8_t *bits, unsigned base, unsigned span, uint8_t *out, size_t cap)
{
	unsigned top = 0, split = 0, best, holes = 0, cost = 0, prev = 0, nholes = 0;
	size_t n = LINK_ACK_HDR_BYTES;

	/* the bitmap's trailing zeros are left out; a block reaching the
	 * window's end is mostly zeros: skip them a byte at a time */
	for (top = span; top > 0; top--) {
		unsigned j = base + top - 1;
		if (j % 8 == 7 && top >= 8 && !bits[j / 8]) {
			top -= 7;
			continue;
		}
		if (bit(bits, j))
			break;
	}
	/* cost(s) = hole list of [0, s) + bitmap of [s, top) */
	best = (top + 7) / 8;
	for (unsigned s = 1; s <= top; s++) {
		unsigned i = s - 1;
		if (!bit(bits, base + i)) {
			cost += leb_len(holes ? i - prev - 1 : i);
			holes++;
			prev = i;
		}
		if (cost + (top - s + 7) / 8 < best) {
			best = cost + (top - s + 7) / 8;
			split = s;
		}
	}
	if (cap < LINK_ACK_HDR_BYTES + best)
		return 0;
	for (unsigned i = 0; i < split; i++) {
		unsigned v;
		if (bit(bits, base + i))
			continue;
		v = nholes ? i - prev - 1 : i;
		prev = i;
		nholes++;
		do {
			out[n++] = (uint8_t)((v & 0x7F) | (v >= 0x80 ? 0x80 : 0));
			v >>= 7;
		} while (v);
	}
	for (unsigned i = split; i < top; i += 8) {
		uint8_t b = 0;
		for (unsigned k = 0; k < 8 && i + k < top; k++)
			b |= (uint8_t)(bit(bits, base + i + k) << k);
		out[n++] = b;
	}
	put16(out, base);
	put16(out + 2, span);
	put16(out + 4, split);
	put16(out + 6, nholes);
	return n;
}

int link_ack_decode(const uint8_t *p, size_t n, uint8_t *bits, unsigned nbits, unsigned *lo, unsigned *hi)
{
	unsigned base, span, split, nholes, pos = 0;
	size_t off = LINK_ACK_HDR_BYTES, holes_end;

	if (n < LINK_ACK_HDR_BYTES)
		return -EBADMSG;
	base = p[0] | (unsigned)p[1] << 8;
	span = p[2] | (unsigned)p[3] << 8;
	split = p[4] | (unsigned)p[5] << 8;
	nholes = p[6] | (unsigned)p[7] << 8;
	if (!span || base > nbits || span > nbits - base || split > span || nholes > split)
		return -EBADMSG;
	/* check first: the hole list (increasing, inside [0, split)) and the
	 * bitmap (no bit at or past span) */
	for (unsigned h = 0; h < nholes; h++) {
		unsigned v = 0, shift = 0;
		for (;;) {
			if (off >= n || shift > 14)
				return -EBADMSG;
			v |= (unsigned)(p[off] & 0x7F) << shift;
			shift += 7;
			if (!(p[off++] & 0x80))
				break;
		}
		pos = h ? pos + 1 + v : v;
		if (pos >= split)
			return -EBADMSG;
	}
	holes_end = off;
	if ((n - off) * 8 > span - split + 7)
		return -EBADMSG;
	for (size_t k = off; k < n; k++)
		for (unsigned b = 0; b < 8; b++)
			if ((p[k] >> b & 1) && split + (k - off) * 8 + b >= span)
				return -EBADMSG;
	/* [0, split) arrived but the listed holes; then the bitmap; zeros */
	clear_bits(bits, base, base + span);
	off = LINK_ACK_HDR_BYTES;
	for (unsigned h = 0, at = 0; h <= nholes; h++) {
		unsigned v = 0, shift = 0, end;
		if (h < nholes) {
			do {
				v |= (unsigned)(p[off] & 0x7F) << shift;
				shift += 7;
			} while (p[off++] & 0x80);
			end = h ? at + 1 + v : v;
		} else {
			end = split;
		}
		for (unsigned i = h ? at + 1 : 0; i < end; i++)
			set_bit(bits, base + i, 1);
		at = end;
	}
	for (size_t k = holes_end; k < n; k++)
		for (unsigned b = 0; b < 8; b++)
			if (p[k] >> b & 1)
				set_bit(bits, base + split + (unsigned)(k - holes_end) * 8 + b, 1);
	*lo = base;
	*hi = base + span;
	return 0;
}
