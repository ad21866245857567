/* link_ack.h - the compact ACK payload of the wide window (PROTOCOL.md
 * section 2, "Wide window"): a pure ACK covers one block of the receive
 * window, [base, base + span) after the cumulative ack, as a list of the
 * frames still missing in the block's first part and a bitmap of the
 * rest. The receiver sends the window as a few short blocks rather than
 * one long ack: each survives a bad line on its own, and the loss of one
 * costs only the news in it. Pure functions. */
#ifndef COMMON_LINK_ACK_H
#define COMMON_LINK_ACK_H

#include <stddef.h>
#include <stdint.h>

/* Fixed part: u16 base, u16 span, u16 split, u16 nholes. */
#define LINK_ACK_HDR_BYTES 8
/* Frames per block but the last (which reaches the window's end): its
 * bitmap is at most 64 bytes, so a block arrives as often as a small
 * frame does. */
#define LINK_ACK_BLOCK 512

/* Encodes block [base, base + span) of the receive bitmap bits (bit i of
 * byte i/8: DATA seq ack + 1 + i arrived) into out[cap], splitting it
 * where the fewest bytes result. Returns the payload length
 * (>= LINK_ACK_HDR_BYTES), or 0 when cap is too small
 * (LINK_ACK_HDR_BYTES + (span + 7) / 8 is always enough). */
size_t link_ack_encode(const uint8_t *bits, unsigned base, unsigned span, uint8_t *out, size_t cap);
/* Decodes a payload into bits (a bitmap of nbits): sets *lo, *hi to the
 * block it covers and every bit in [lo, hi) to what the block says (bits
 * outside are untouched). Returns 0, or -EBADMSG for a payload that is
 * malformed or reaches beyond nbits (nothing then changed). */
int link_ack_decode(const uint8_t *p, size_t n, uint8_t *bits, unsigned nbits, unsigned *lo, unsigned *hi);

#endif
