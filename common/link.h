/* link.h - a reliable, message-oriented session over any transport: the
 * handshake, acknowledgement and selective retransmission of frames,
 * reassembly of messages, request/reply matching, events, reconnects
 * (PROTOCOL.md section 2).
 *
 * Each link runs one I/O thread that owns the transport. Every function
 * below is thread-safe and may be called from any thread except from inside
 * the I/O thread (there are no callbacks into user code).
 *
 * USAGE (host side; error handling shortened):
 *
 *	struct errbuf eb = {0};
 *	struct transport *t = transport_tty_open("/dev/ttyACM0", 115200, &eb);
 *	struct link_config cfg = LINK_CONFIG_INIT(LINK_ROLE_HOST);
 *	cfg.caps = LINK_CAP_ZSTD;
 *	struct link_trust tr;                             // issue 11: our key + pins
 *	if (link_trust_load_host(&tr, NULL, 0, &eb) == 0) // (common/link_trust.h)
 *		cfg.trust = &tr;                          // paired: KK, encrypted
 *	struct link *l = link_open(t, &cfg, &eb);         // owns t from here; copies tr
 *	if (link_wait_connected(l, 5000, &eb) < 0)        // handshake
 *		fprintf(stderr, "%s\n", eb.msg);           // e.g. incompatible peer
 *
 *	struct msg req = MSG_INIT(STATUS_GET), *rep;      // request + reply
 *	if (link_call(l, &req, MSG_STATUS, &rep, 2000, &eb) == 0) {
 *		printf("state %s\n", rep->u.status.state_name);
 *		msg_free(rep);
 *	}
 *
 *	struct msg *ev;                                   // events
 *	while (link_recv(l, &ev, 100) == 0) {
 *		if (ev->type == MSG_EV_PROGRESS)
 *			printf("%u/%u\n", ev->u.ev_progress.done, ev->u.ev_progress.total);
 *		msg_free(ev);
 *	}
 *
 *	struct transfer_opts o = TRANSFER_OPTS_INIT;      // download (transfer.h)
 *	o.progress = my_bar; o.ctx = &bar;
 *	transfer_download(l, "20261214T044012Z-0001", "scan.ppm", &o, NULL, &eb);
 *	link_close(l);                                    // closes t too
 *
 * Station side: link_open(t, &LINK_CONFIG_INIT(LINK_ROLE_STATION) + ids),
 * then loop on link_recv (or poll link_event_fd); answer each request with
 * link_send(reply with req_id = request's), link_reply_ok or
 * link_reply_error; SCAN_READ with transfer_serve_read (transfer.h); send
 * events with link_send (req_id 0). While no host is connected link_send
 * returns -ENOTCONN and the event is dropped.
 */
#ifndef COMMON_LINK_H
#define COMMON_LINK_H

#include <stdbool.h>
#include <stdint.h>

#include "common/errbuf.h"
#include "common/msg.h"
#include "common/transport.h"

/* Outstanding DATA frames: enough small frames to fill a fast line when
 * byte loss keeps frames small; LINK_WINDOW_BYTES bounds the payload bytes
 * they hold (sender in flight, receiver held out of order). LINK_WINDOW is
 * the window of a session with a peer that does not offer LINK_CAP_WIDE
 * (protocol 1.2 and before); with one that does, the window is
 * LINK_WINDOW_WIDE frames and pure ACKs use the compact format
 * (common/link_ack.h). */
#define LINK_WINDOW          1024
#define LINK_WINDOW_WIDE     8192
#define LINK_WINDOW_BYTES    (8u * 1024 * 1024)
#define LINK_MIN_PAYLOAD     256	/* smallest max_payload a peer may set */
/* Adaptive frame size floor: on a line losing ~3e-3 of its bytes a 64-byte
 * frame arrives intact 77 % of the time, a 256-byte one 43 %. */
#define LINK_FLOOR_PAYLOAD   64
#define LINK_CAP_ZSTD        (1u << 0)
/* The link's own cap (HELLO caps bit 1): offered by every link of protocol
 * 1.3, never by the application; not part of link_caps() / peer.caps. */
#define LINK_CAP_WIDE        (1u << 1)
#define LINK_CAPS_LINK       LINK_CAP_WIDE

enum link_role { LINK_ROLE_HOST = 0, LINK_ROLE_STATION = 1 };

enum link_state {
	LINK_DOWN = 0,		/* no transport / reopening */
	LINK_CONNECTING,	/* transport open, handshake running */
	LINK_UP,		/* session established */
	LINK_REFUSED,		/* incompatible peer (host: final) */
	LINK_CLOSED,
};

struct link_config {
	enum link_role role;		/* HOST initiates sessions */
	const char *firmware;		/* HELLO firmware (default FIRMWARE_VERSION or HOST_VERSION) */
	const char *board_id;		/* HELLO board_id (default "") */
	const uint8_t *static_key;	/* HELLO static_key: our 32-byte X25519 public
					 * key (common/identity.h), NULL for none */
	uint32_t caps;			/* LINK_CAP_* offered */
	/* Our key and the peers we trust (common/link_trust.h; copied): every
	 * session with a listed peer is Noise KK encrypted, other peers are
	 * unpaired. NULL: a plaintext link (static_key as given). */
	const struct link_trust *trust;
	uint32_t max_payload;		/* 0: FRAME_MAX_PAYLOAD */
	int dead_ms;			/* silence that ends a session; 0: 3000 */
	int reopen_max_ms;		/* back-off ceiling for reopen; 0: 1000 */
	/* Test knobs (0 = protocol values): override the advertised major
	 * version / table hash to provoke a refusal. */
	uint16_t test_proto_major;
	uint64_t test_table_hash;
	bool test_narrow_window;	/* behave as a 1.2 peer: no LINK_CAP_WIDE */
};
#define LINK_CONFIG_INIT(r) ((struct link_config){ .role = (r) })

struct link_stats {
	uint64_t frames_sent, frames_received;
	uint64_t bytes_sent, bytes_received;		/* on the wire */
	uint64_t writes;		/* transport writes that moved bytes */
	uint64_t payload_sent, payload_received;	/* DATA payload, first copies */
	uint64_t bad_crc;		/* header or payload CRC failed */
	uint64_t bad_header, oversize, resyncs, garbage_bytes;
	uint64_t retransmissions;	/* DATA frames sent again (all causes) */
	uint64_t fast_retransmissions;	/* of which triggered by sack */
	uint64_t retrans_bytes;		/* their bytes on the wire (pieces included) */
	uint64_t piece_frames;		/* PIECE frames sent (repeats of frames cut larger) */
	uint64_t probes;		/* tail-loss probes sent (ACKREQ) */
	uint64_t window_full_us;	/* time messages waited for a full send window */
	uint64_t spare_copies;		/* of the retransmissions: sent into a stalled window */
	uint64_t stalled_frames;	/* partial frames given up: no bytes came */
	uint64_t duplicates_dropped;
	uint64_t out_of_window;
	uint64_t stale_session;
	uint64_t msgs_sent, msgs_received;
	uint64_t bad_msgs;		/* reassembled but undecodable / too big */
	uint64_t late_replies;		/* reply to no waiting request */
	uint64_t rx_overflow;		/* frames held back: receive queue full */
	uint64_t sessions;		/* sessions established */
	uint64_t disconnects;		/* sessions lost */
	uint64_t reopens;		/* transport reopened */
	/* Byte errors (flipped, lost or extra bytes) per byte received, as the
	 * frames that failed their checks show them; 0 on a clean line. */
	double line_error_rate;
	uint64_t acks_sent;		/* pure ACK frames (echoes included) */
	uint64_t ack_payload_bytes;	/* their payload bytes (the bitmaps) */
	uint64_t acks_received;		/* pure ACK frames that arrived intact */
	uint64_t bad_acks;		/* compact ACK payloads that did not decode */
	uint32_t window;		/* negotiated window (frames), 0 before a session */
	uint32_t cur_payload;		/* current adaptive DATA payload */
	uint32_t srtt_us;
};

/* What the peer said in its HELLO, and what was negotiated. */
struct link_peer {
	uint16_t proto_major, proto_minor;
	uint64_t table_hash;
	uint8_t role;
	uint32_t caps;			/* negotiated: ours AND theirs */
	uint32_t max_payload;		/* negotiated */
	uint32_t window;		/* negotiated: LINK_WINDOW or LINK_WINDOW_WIDE */
	uint32_t session;
	char product[32], firmware[64], board_id[64];
	bool has_static_key;		/* the peer's HELLO named its static key: */
	uint8_t static_key[32];		/* unauthenticated until a Noise handshake */
	bool paired;			/* the session ran Noise KK with that key: its
					 * messages are encrypted and authenticated */
};

struct link;
struct link_trust;
struct keylist;

/* Starts a link on t (ownership of t passes to the link, also on failure).
 * Returns NULL + errno. Does not wait for the handshake. */
struct link *link_open(struct transport *t, const struct link_config *cfg, struct errbuf *eb);
/* Stops the I/O thread, fails waiting calls with -ESHUTDOWN, closes the
 * transport, frees everything. NULL accepted. */
void link_close(struct link *l);

/* Waits until a session is up. Returns 0, -ETIMEDOUT, -EPROTO (refused as
 * incompatible: eb has the text, e.g. "incompatible peer: ..."),
 * -ESHUTDOWN. */
int link_wait_connected(struct link *l, int timeout_ms, struct errbuf *eb);
enum link_state link_get_state(struct link *l);
/* Copies the peer's HELLO of the current/last session; -ENOTCONN if none. */
int link_get_peer(struct link *l, struct link_peer *peer);
/* Negotiated caps of the current session (0 if none). */
uint32_t link_caps(struct link *l);
/* Counter of sessions established so far (changes on reconnect). */
uint64_t link_session_count(struct link *l);
void link_get_stats(struct link *l, struct link_stats *st);
/* Describes the last refusal / disconnect cause ("" if none). */
void link_last_error(struct link *l, struct errbuf *eb);

/* Queues m (encoded and copied at once; m stays the caller's). Blocks while
 * more than LINK_TXQ_MAX bytes are queued. Returns 0, -ENOTCONN (no
 * session), -ECONNRESET (session lost while waiting), -E2BIG/-EINVAL (bad
 * message, eb says why), -ESHUTDOWN. */
int link_send(struct link *l, const struct msg *m, struct errbuf *eb);
/* Queues an already encoded message (msg_encode form), taking ownership of
 * buf (freed on every outcome). For servers that read bulk data straight
 * into the encoded buffer. Returns as link_send. */
int link_send_encoded(struct link *l, uint8_t *buf, size_t len);
/* Sends a request with a fresh non-zero req_id (written to *req_id) and
 * registers it for link_wait_reply. m->req_id is ignored. */
int link_request(struct link *l, const struct msg *m, uint32_t *req_id, struct errbuf *eb);
/* Waits for the reply to req_id (*reply: heap msg, free with msg_free; may
 * be an ERROR or OK message). Returns 0, -ETIMEDOUT (the request is then
 * forgotten; a late reply is counted and dropped), -ECONNRESET (session lost
 * before the reply), -ENOENT (unknown req_id), -ESHUTDOWN. */
int link_wait_reply(struct link *l, uint32_t req_id, struct msg **reply, int timeout_ms);
/* As link_wait_reply, but on -ETIMEDOUT the request stays pending: call it
 * again (e.g. after showing events) or link_forget it. */
int link_poll_reply(struct link *l, uint32_t req_id, struct msg **reply, int timeout_ms);
/* Drops interest in req_id (its reply will be counted as late). */
void link_forget(struct link *l, uint32_t req_id);
/* Request + wait. The reply must be of type `expect` (or OK when expect is
 * MSG_OK). An ERROR reply returns msg_err_to_errno(code) with eb set to
 * "<peer firmware>: <CODE>: <text>"; any other type returns -EPROTO.
 * *reply may be NULL when the body is not needed. */
int link_call(struct link *l, const struct msg *req, enum msg_type expect,
	      struct msg **reply, int timeout_ms, struct errbuf *eb);

/* Next incoming request or event (not replies: those go to their waiter),
 * in arrival order. Returns 0 with *m (free with msg_free), -ETIMEDOUT,
 * -ESHUTDOWN. Queued messages survive a reconnect. */
int link_recv(struct link *l, struct msg **m, int timeout_ms);
/* An eventfd-like descriptor readable while link_recv has a message (the
 * link owns it; do not read or close it). */
int link_event_fd(struct link *l);

int link_reply_ok(struct link *l, uint32_t req_id);
int link_reply_error(struct link *l, uint32_t req_id, enum msg_err code, const char *fmt, ...)
	__attribute__((format(printf, 4, 5)));

/* Replaces the trusted peers of a link opened with a trust (a station that
 * paired a host: its next sessions know it); 0 or -EINVAL. */
int link_set_trusted(struct link *l, const struct keylist *peers);

/* Bound on queued outgoing bytes before link_send blocks. */
#define LINK_TXQ_MAX   (16u * 1024 * 1024)
/* Bound on queued incoming requests/events (messages). */
#define LINK_RXQ_MAX   1024

#endif
