/* frame.h - delimiting and integrity of link frames on a byte stream
 * (PROTOCOL.md section 1): sync bytes, header with its own CRC, payload CRC,
 * and a decoder that resynchronises after garbage with bounded memory.
 *
 * Thread context: pure computation; a decoder belongs to one thread.
 */
#ifndef COMMON_FRAME_H
#define COMMON_FRAME_H

#include <stddef.h>
#include <stdint.h>

#define FRAME_SYNC0        0xA5
#define FRAME_SYNC1        0x5C
#define FRAME_VERSION      1
#define FRAME_HDR_BYTES    20
#define FRAME_CRC_BYTES    4
#define FRAME_OVERHEAD     (FRAME_HDR_BYTES + FRAME_CRC_BYTES)
#define FRAME_MAX_PAYLOAD  65536u
#define FRAME_MAX_BYTES    (FRAME_MAX_PAYLOAD + FRAME_OVERHEAD)

enum frame_type {
	FRAME_DATA = 1,
	FRAME_ACK = 2,
	FRAME_SYN = 3,
	FRAME_SYNACK = 4,
	FRAME_REFUSE = 5,
};

#define FRAME_F_MORE    (1u << 0)
#define FRAME_F_ACKREQ  (1u << 1)
#define FRAME_F_PIECE   (1u << 2)	/* payload is a piece of a DATA frame */
#define FRAME_F_ECHO    (1u << 3)	/* ACK answering the ACKREQ with this seq */
#define FRAME_F_HELD    (1u << 4)	/* ACK: seq `ack` arrived but waits for queue room */
#define FRAME_F_ALL     (FRAME_F_MORE | FRAME_F_ACKREQ | FRAME_F_PIECE | FRAME_F_ECHO | FRAME_F_HELD)
/* A piece payload: u32 offset, u32 total length of the frame's payload,
 * then the bytes; offsets are multiples of FRAME_PIECE_UNIT, lengths too
 * except for the last piece. */
#define FRAME_PIECE_HDR   8
#define FRAME_PIECE_UNIT  256

struct frame_hdr {
	uint8_t type;		/* enum frame_type */
	uint8_t flags;		/* FRAME_F_* */
	uint16_t session;
	uint16_t seq;
	uint16_t ack;
	uint32_t sack;
	uint32_t len;		/* payload bytes */
};

/* Encodes header + payload + CRC into out[cap]. Returns the frame size
 * (len + FRAME_OVERHEAD), -EINVAL (bad type/flags, len > FRAME_MAX_PAYLOAD)
 * or -ENOSPC. */
long frame_encode(const struct frame_hdr *h, const void *payload, uint8_t *out, size_t cap);
/* Rewrites ack, sack and the header CRC of an encoded frame in place. */
void frame_refresh_ack(uint8_t *frame, uint16_t ack, uint32_t sack);
/* Parses and checks a 20-byte header (sync, version, type, flags, length,
 * hcrc). Returns 0 or -EBADMSG (bad hcrc), -EPROTO (bad version/type/flags),
 * -EMSGSIZE (len > FRAME_MAX_PAYLOAD). */
int frame_parse_header(const uint8_t *p, struct frame_hdr *h);

struct frame_stats {
	uint64_t frames;	/* good frames returned */
	uint64_t good_bytes;	/* their bytes, framing included */
	uint64_t bad_hcrc;
	uint64_t bad_pcrc;
	uint64_t bad_header;	/* version/type/flags */
	uint64_t oversize;	/* len > FRAME_MAX_PAYLOAD */
	uint64_t resyncs;	/* runs of garbage skipped */
	uint64_t damaged;	/* frames that failed a check or lost their start */
	uint64_t garbage_bytes;
};

struct frame_decoder;

/* Constructor: NULL + errno ENOMEM. The decoder holds at most
 * 2 * FRAME_MAX_BYTES. frame_decoder_free accepts NULL. */
struct frame_decoder *frame_decoder_new(void);
void frame_decoder_free(struct frame_decoder *d);
/* Drops buffered bytes (after a reconnect). Stats are kept. */
void frame_decoder_reset(struct frame_decoder *d);
/* Where to put incoming bytes: returns a pointer and *room (> 0). After
 * writing n <= room bytes there, call frame_decoder_commit(d, n). */
uint8_t *frame_decoder_space(struct frame_decoder *d, size_t *room);
void frame_decoder_commit(struct frame_decoder *d, size_t n);
/* Copies up to n bytes in; returns how many were taken (may be < n when
 * the buffer is full: take frames out with frame_decoder_next first). */
size_t frame_decoder_feed(struct frame_decoder *d, const void *data, size_t n);
/* Returns 1 and the next good frame (*payload valid until the next call on
 * d), or 0 if more bytes are needed. Bad frames are counted and skipped. */
int frame_decoder_next(struct frame_decoder *d, struct frame_hdr *h, const uint8_t **payload);
const struct frame_stats *frame_decoder_stats(const struct frame_decoder *d);
/* Bytes buffered that are not yet a complete frame. */
size_t frame_decoder_pending(const struct frame_decoder *d);
/* The whole size (framing included) of the frame being assembled when its
 * header has arrived and passed its checks, else 0. */
size_t frame_decoder_awaited(const struct frame_decoder *d);
/* Gives up on the frame being assembled (its sender went silent mid-frame,
 * e.g. the line was cut): skips its first byte as garbage so the bytes after
 * it are scanned again. Call when pending bytes made no progress for long. */
void frame_decoder_skip(struct frame_decoder *d);

#endif
