/* link_priv.h - the state shared by link.c (public API, queues) and
 * link_io.c (I/O thread: sessions, frames, acknowledgement). Internal. */
#ifndef COMMON_LINK_PRIV_H
#define COMMON_LINK_PRIV_H

#include <pthread.h>
#include <stdbool.h>
#include <stdint.h>

#include "common/frame.h"
#include "common/link.h"
#include "common/log.h"
#include "common/link_trust.h"
#include "common/noise_channel.h"

struct link_txslot {
	uint8_t *frame;		/* encoded frame, `cap` bytes allocated */
	size_t len, cap;
	bool used, sacked;
	bool spared;		/* a spare copy went out since the last loss-driven send */
	unsigned tries;		/* transmissions so far */
	uint64_t stamp;		/* order of the last transmission in the stream */
	uint64_t first_stamp;	/* of the first: an ack proves only that much */
	int64_t sent_us;	/* time of the last transmission */
	int64_t rto_us;		/* timeout for the next repeat */
};

struct link_rxslot {
	uint8_t *data;
	uint32_t len;
	uint8_t flags;
	bool used;		/* complete: waits for delivery in order */
	bool partial;		/* pieces arriving; data has `len` bytes */
	uint32_t have[FRAME_MAX_PAYLOAD / FRAME_PIECE_UNIT / 32];
};

/* A write queue of encoded frames: bytes [off, len) wait; the frame that
 * contains byte off starts at fstart (<= off), so a queue can be cut at a
 * frame boundary and another queue can go first without splitting a frame. */
struct link_outq {
	uint8_t *buf;
	size_t len, off, fstart, cap;
};

struct link_txmsg {
	struct link_txmsg *next;
	uint8_t *buf;
	size_t len, off;	/* bytes framed so far */
};

struct link_pending {
	struct link_pending *next;
	uint32_t req_id;
	uint64_t gen;		/* session generation it was sent in */
	bool done;
	int err;
	struct msg *reply;
};

struct link {
	pthread_t thr;
	bool thr_started;
	pthread_mutex_t mu;
	pthread_cond_t cv;		/* any state change: waiters re-check */
	int wake_fd;			/* eventfd: wakes the I/O thread */
	int ev_fd;			/* eventfd (semaphore): rx queue length */
	bool stop;

	struct transport *t;
	struct link_config cfg;
	char static_key_hex[65];	/* HELLO static_key ("" for none) */
	enum link_state state;
	bool transport_ok;		/* t is open and usable */

	uint32_t session;		/* current or proposed session id */
	uint64_t gen;			/* sessions established (generation) */
	struct link_peer peer;
	bool have_peer;
	struct errbuf lasterr;

	/* transmit */
	struct link_txmsg *txq_head, *txq_tail;
	size_t txq_bytes;
	struct link_txslot tx[LINK_WINDOW_WIDE];	/* by seq % LINK_WINDOW_WIDE */
	uint16_t window;		/* negotiated window in frames */
	uint16_t cwnd;			/* frames that may be out now: from LINK_WINDOW up to
					 * window, doubled per frame size period */
	uint16_t tx_base, tx_next;	/* oldest unacked, next to assign */
	size_t tx_bytes;		/* payload bytes of the unacked frames */
	uint64_t tx_stamp;
	int64_t slot_scan_us;		/* next scan of the window's timers */
	uint64_t newest_arrived;	/* latest stamp known to have arrived (this session) */
	int64_t win_full_since;		/* a message waits for window room since, or 0 */
	bool win_filling;		/* messages wait and the window is 3/4 full */
	uint32_t cur_payload, max_payload;
	int64_t srtt_us, rttvar_us;
	int64_t low_rtt_us;		/* the line's RTT without queueing: low samples, slow to rise */
	bool have_rtt;
	/* frame size estimator: outcomes of recent frames (decayed) */
	double est_ok_bytes, est_lost_bytes, est_lost;
	unsigned est_n;
	int64_t est_loss_us;		/* time of the latest loss outcome */
	int64_t est_period_us;		/* start of the current period */
	/* probes: an ACKREQ whose echo proves what was sent before it arrived or was lost */
	uint16_t probe_seq;		/* of the latest probe */
	uint64_t probe_stamp[16];	/* by seq % 16, for echoes of recent probes */
	int64_t probe_time[16];
	int64_t probe_sent_us;
	bool probe_out;
	bool echo_pending;		/* peer asked: answer with FRAME_F_ECHO */
	uint16_t echo_seq;

	/* receive */
	struct link_rxslot rx[LINK_WINDOW_WIDE];	/* by seq % LINK_WINDOW_WIDE */
	uint16_t rx_next;
	uint16_t rx_top;		/* newest held seq + 1 (when after rx_next) */
	/* ack blocks (of LINK_ACK_BLOCK seqs, by seq / LINK_ACK_BLOCK) in
	 * which frames arrived since the last ack */
	uint8_t rx_dirty[65536 / 512];
	size_t rx_held_bytes;		/* payload bytes held in rx slots */
	uint8_t *asm_buf;
	size_t asm_len, asm_cap, asm_hint;
	bool asm_discard;
	bool ack_pending;

	/* wire: two queues of whole frames; repeats (resent DATA) go out
	 * before the new frames queued ahead of them, at a frame boundary */
	struct frame_decoder *dec;
	struct link_outq out, rep;

	int64_t last_rx_us, last_syn_us, last_keepalive_us, reopen_at_us;
	int64_t last_frame_us;		/* last good frame or decoder progress */
	/* line watch: the byte error rate measured over recent periods */
	int64_t watch_us, unusable_said_us;
	uint64_t watch_frames, watch_good_bytes, watch_damaged, watch_bytes;
	double line_rate;		/* latest period's byte error rate */
	int reopen_backoff_ms;

	uint32_t next_req_id;
	struct link_pending *pend;
	struct msg *rxq[LINK_RXQ_MAX];
	unsigned rxq_head, rxq_n;
	size_t rxq_bytes;		/* encoded bytes of the queued messages */

	struct link_stats st;

	/* issue 11 (link_secure.c): the session's Noise state */
	struct link_trust *trust;	/* NULL: plaintext link */
	int sec;			/* enum link_sec */
	struct noise_handshake *hs;
	struct noise_channel ch;
	char sec_fail[160];		/* a record failed: end the session (deferred) */
};

/* Where a session of a link with a trust stands. */
enum link_sec {
	LINK_SEC_NONE = 0,	/* no session (or no trust) */
	LINK_SEC_KK,		/* Noise KK running: nothing else goes either way */
	LINK_SEC_READY,		/* every message is a noise_channel record */
	LINK_SEC_UNPAIRED,	/* peer not trusted: station refuses everything */
};

/* Bound on the bytes of queued incoming requests/events: beyond it frames
 * wait in the window (the peer is slowed down, nothing is lost). */
#define LINK_RXQ_BYTES_MAX (16u * 1024 * 1024)
#define LINK_RXQ_FULL(l) ((l)->rxq_n >= LINK_RXQ_MAX || (l)->rxq_bytes >= LINK_RXQ_BYTES_MAX)

int64_t link_now_us(void);
/* Byte error rate from the bytes of frames that passed (good_bytes) and the
 * number of damaged frames (bad) among `bytes` received; 0 when nothing
 * failed. */
double link_error_rate(uint64_t good_bytes, uint64_t bad, uint64_t bytes);
void *link_io_main(void *arg);
void link_wake(struct link *l);
/* Queues an encoded message (takes buf). Lock held; never blocks. */
void link_txq_push_locked(struct link *l, uint8_t *buf, size_t len);
/* Fails every pending request with err. Lock held. */
void link_fail_pending_locked(struct link *l, int err);

/* Internal functions shared by link_*.c (lock held unless noted). */
/* The narrow window's pure ACK bitmap (at most); the wide one's buffer. */
#define LINK_SACK_BYTES (LINK_WINDOW / 8)
#define LINK_WIDE_SACK_BYTES (LINK_WINDOW_WIDE / 8)
#define LINK_TX(l, seq) (&(l)->tx[(uint16_t)(seq) % LINK_WINDOW_WIDE])
#define LINK_RX(l, seq) (&(l)->rx[(uint16_t)(seq) % LINK_WINDOW_WIDE])
/* link_wire.c */
/* Queues a frame for writing (new frames, acks, control). */
int link_out_append(struct link *l, const uint8_t *p, size_t n);
/* Queues a resent DATA frame: written before the new frames queued so far
 * (the stamps of loss detection stay true: a repeat's arrival is never used
 * as news about frames queued before it). */
int link_out_append_repeat(struct link *l, const uint8_t *p, size_t n);
size_t link_out_pending(const struct link *l);
/* Writes what the transport takes now; 0 or a transport error. */
int link_out_write(struct link *l);
/* Drops the queued bytes but the rest of a frame partly written, so the
 * peer's decoder is not left waiting in the middle of one (it would take
 * the next handshake for that frame's payload). Also across a reopen: the
 * line may be the same (a serial port), and on a new one the rest is
 * garbage before the first sync, skipped. */
void link_out_drop(struct link *l);
void link_out_free(struct link *l);
uint16_t link_cur_ack(const struct link *l);
uint32_t link_cur_sack(const struct link *l);
/* Sends the pure ACK (copies times: twice on a lossy line). In the wide
 * window: the blocks with news since the last one, the first two and the
 * one with the newest frame; an echo or probe sends every block. */
void link_send_ack(struct link *l, uint8_t flags, uint16_t seq, int copies);
void link_send_ctl(struct link *l, uint8_t type, uint8_t flags, const uint8_t *payload, size_t len);
void link_send_ctl_seq(struct link *l, uint8_t type, uint8_t flags, uint16_t seq, const uint8_t *payload, size_t len);
/* link_session.c */
void link_send_hello(struct link *l, uint8_t type);
void link_reset_window(struct link *l);
uint32_t link_initial_payload(const struct link *l, uint32_t max);
void link_session_lost(struct link *l, bool to_down, const char *why);
/* The same with the log line at `level` (LOG_LVL_INFO for a normal reconnect). */
void link_session_end(struct link *l, bool to_down, const char *why, enum log_level level);
uint32_t link_new_session_id(void);
void link_on_handshake(struct link *l, const struct frame_hdr *h, const uint8_t *p);
const char *link_role_name(unsigned role);
void link_send_refuse(struct link *l, const char *text);
/* link_secure.c (lock held) */
void link_secure_reset(struct link *l);
/* After session_up: decides paired / unpaired / refused, starts KK. */
void link_secure_start(struct link *l);
/* The session is usable by the application (KK done, or no KK to run). */
bool link_secure_settled(const struct link *l);
/* May the application send this encoded message now? 0, -ENOTCONN, -E2BIG. */
int link_secure_may_send(const struct link *l, const uint8_t *buf, size_t len);
/* Seals an outgoing message when the session is encrypted (replaces *buf). */
int link_secure_seal(struct link *l, uint8_t **buf, size_t *len);
/* An incoming message: 1 route it (*buf may be replaced by the opened
 * record), 0 consumed (handshake, refusal, failure; buf freed). */
int link_secure_input(struct link *l, uint8_t **buf, size_t *len);
/* Ends a session whose record failed (outside the delivery loop). */
void link_secure_check(struct link *l);
/* link_tx.c */
void link_rtt_sample(struct link *l, int64_t r);
/* An ack: cumulative `ack`, and bits[i] (seq ack + 1 + i arrived) for i in
 * [lo, hi), the part of the window this ack describes. */
void link_on_ack(struct link *l, uint16_t ack, const uint8_t *bits, unsigned lo, unsigned hi,
		 uint64_t newest, bool held);
void link_fill_window(struct link *l);
int64_t link_run_timers(struct link *l);
void link_send_probe(struct link *l);
/* link_rx.c */
void link_parse_frames(struct link *l);
/* Measures the line's byte error rate every few seconds; logs it (info) and
 * says once per period when the line is unusable (warn). */
void link_watch_line(struct link *l);
/* Frames arrive damaged on this line (now or in the last period): pure
 * ACKs then go twice (they are few and small, and a lost ack or echo
 * costs the peer a round of its loss recovery). */
bool link_line_lossy(const struct link *l);
void link_advance(struct link *l);

#endif
