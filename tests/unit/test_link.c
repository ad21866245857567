/* test_link.c - the link over a socketpair: handshake, requests and
 * replies, events, refusal of incompatible peers, unknown/malformed
 * messages, wrong sequence numbers, counters. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <errno.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>
#include <cmocka.h>

#include "common/frame.h"
#include "common/link.h"
#include "common/link_priv.h"
#include "common/version.h"
#include "tests/support/pty_relay.h"

struct pair {
	struct link *host, *station;
	struct tstation ts;
};

static void pair_open(struct pair *p, const struct link_config *hc, const struct link_config *sc)
{
	int sv[2];
	struct errbuf eb = { { 0 } };
	struct link_config h = LINK_CONFIG_INIT(LINK_ROLE_HOST), s = LINK_CONFIG_INIT(LINK_ROLE_STATION);

	if (hc)
		h = *hc;
	if (sc)
		s = *sc;
	assert_int_equal(socketpair(AF_UNIX, SOCK_STREAM, 0, sv), 0);
	p->station = link_open(transport_fd_new(sv[0], sv[0], "station"), &s, &eb);
	p->host = link_open(transport_fd_new(sv[1], sv[1], "host"), &h, &eb);
	assert_non_null(p->station);
	assert_non_null(p->host);
}

static void pair_close(struct pair *p)
{
	link_close(p->host);
	link_close(p->station);
}

static void test_handshake_and_calls(void **state)
{
	struct pair p;
	struct link_config hc = LINK_CONFIG_INIT(LINK_ROLE_HOST), sc = LINK_CONFIG_INIT(LINK_ROLE_STATION);
	struct errbuf eb = { { 0 } };
	struct link_peer peer;
	struct msg req = MSG_INIT(INFO_GET), *rep;
	struct link_stats st;
	uint8_t skey[32];

	(void)state;
	hc.caps = LINK_CAP_ZSTD;
	sc.caps = LINK_CAP_ZSTD;
	sc.board_id = "rpi4-test";
	sc.firmware = "9.9.9";
	for (int i = 0; i < 32; i++)
		skey[i] = (uint8_t)(0xA0 + i);
	sc.static_key = skey;
	pair_open(&p, &hc, &sc);
	memset(skey, 0, sizeof(skey));	/* the link keeps its own copy */
	assert_int_equal(tstation_start(&p.ts, p.station, "s1", NULL), 0);
	assert_int_equal(link_wait_connected(p.host, 5000, &eb), 0);
	assert_int_equal(link_get_peer(p.host, &peer), 0);
	assert_string_equal(peer.firmware, "9.9.9");
	assert_string_equal(peer.board_id, "rpi4-test");
	assert_string_equal(peer.product, PRODUCT_NAME);
	assert_int_equal(peer.role, MSG_ROLE_STATION);
	assert_int_equal(peer.caps, LINK_CAP_ZSTD);
	assert_true(peer.table_hash == msg_table_hash());
	assert_true(peer.has_static_key);
	for (int i = 0; i < 32; i++)
		assert_int_equal(peer.static_key[i], 0xA0 + i);
	assert_int_equal(link_get_peer(p.station, &peer), 0);
	assert_false(peer.has_static_key);	/* the host named none */
	assert_int_equal(link_call(p.host, &req, MSG_INFO, &rep, 5000, &eb), 0);
	assert_string_equal(rep->u.info.board_id, "test-board");
	assert_int_equal(rep->u.info.caps, LINK_CAP_ZSTD);
	msg_free(rep);

	/* PING with payloads across frame sizes; the echo must match. */
	for (uint32_t n = 0; n <= 65536; n = n ? n * 4 : 1) {
		uint8_t *pad = malloc(n + 1);
		struct msg ping = MSG_INIT(PING);
		for (uint32_t i = 0; i < n; i++)
			pad[i] = (uint8_t)(i * 7 + n);
		ping.u.ping.nonce = 0x1234567890ull + n;
		ping.u.ping.pad.data = pad;
		ping.u.ping.pad.len = n;
		assert_int_equal(link_call(p.host, &ping, MSG_PONG, &rep, 5000, &eb), 0);
		assert_true(rep->u.pong.nonce == ping.u.ping.nonce);
		assert_int_equal(rep->u.pong.pad.len, n);
		if (n)
			assert_memory_equal(rep->u.pong.pad.data, pad, n);
		msg_free(rep);
		free(pad);
	}

	/* A request the station does not serve: ERROR -> errno + text. */
	req.type = MSG_HOME;
	assert_int_equal(link_call(p.host, &req, MSG_OK, NULL, 5000, &eb), -ENOSYS);
	assert_non_null(strstr(eb.msg, "UNSUPPORTED"));
	assert_non_null(strstr(eb.msg, "HOME"));
	printf("checked: error reply text \"%s\"\n", eb.msg);

	/* Not a request. */
	req.type = MSG_OK;
	assert_int_equal(link_request(p.host, &req, NULL, &eb), -EINVAL);

	tstation_stop(&p.ts);
	link_get_stats(p.host, &st);
	printf("checked: handshake, INFO, 10 PINGs; host sent %llu frames, received %llu, retransmissions %llu\n",
	       (unsigned long long)st.frames_sent, (unsigned long long)st.frames_received,
	       (unsigned long long)st.retransmissions);
	assert_int_equal(st.bad_crc, 0);
	assert_int_equal(st.sessions, 1);
	assert_true(st.msgs_received >= 12);
	pair_close(&p);
}

static void test_events(void **state)
{
	struct pair p;
	struct errbuf eb = { { 0 } };
	struct msg ev = MSG_INIT(EV_PROGRESS), *m;
	struct pollfd pf;

	(void)state;
	pair_open(&p, NULL, NULL);
	assert_int_equal(link_wait_connected(p.host, 5000, &eb), 0);
	/* the station side is up once the host is */
	for (int i = 0; i < 100 && link_get_state(p.station) != LINK_UP; i++)
		usleep(10000);
	for (uint32_t i = 0; i < 50; i++) {
		ev.u.ev_progress.op = "scan";
		ev.u.ev_progress.scan_id = "abc";
		ev.u.ev_progress.done = i;
		ev.u.ev_progress.total = 50;
		assert_int_equal(link_send(p.station, &ev, &eb), 0);
	}
	pf.fd = link_event_fd(p.host);
	pf.events = POLLIN;
	assert_int_equal(poll(&pf, 1, 5000), 1);
	for (uint32_t i = 0; i < 50; i++) {
		assert_int_equal(link_recv(p.host, &m, 5000), 0);
		assert_int_equal(m->type, MSG_EV_PROGRESS);
		assert_int_equal(m->u.ev_progress.done, i);
		assert_string_equal(m->u.ev_progress.op, "scan");
		msg_free(m);
	}
	assert_int_equal(link_recv(p.host, &m, 0), -ETIMEDOUT);
	assert_int_equal(poll(&pf, 1, 0), 0);
	printf("checked: 50 events in order, event fd readable then idle\n");

	/* Backpressure: more events than the receive queue holds while the
	 * host does not read; none is lost once it does. */
	for (uint32_t i = 0; i < 3000; i++) {
		ev.u.ev_progress.done = i;
		assert_int_equal(link_send(p.station, &ev, &eb), 0);
	}
	usleep(300000);
	for (uint32_t i = 0; i < 3000; i++) {
		assert_int_equal(link_recv(p.host, &m, 5000), 0);
		assert_int_equal(m->u.ev_progress.done, i);
		msg_free(m);
	}
	{
		struct link_stats hs, ss;
		link_get_stats(p.host, &hs);
		link_get_stats(p.station, &ss);
		printf("checked: 3000 events past a %u-message queue arrive in order; frames held back %llu, "
		       "station retransmissions %llu in 300 ms of stall\n", LINK_RXQ_MAX,
		       (unsigned long long)hs.rx_overflow, (unsigned long long)ss.retransmissions);
		assert_true(hs.rx_overflow > 0);
		assert_true(ss.retransmissions <= 8);	/* timer-paced, not per probe */
	}
	pair_close(&p);
}

static void refuse_case(const struct link_config *hc, const struct link_config *sc, const char *what)
{
	struct pair p;
	struct errbuf eb = { { 0 } }, seb = { { 0 } };

	pair_open(&p, hc, sc);
	assert_int_equal(link_wait_connected(p.host, 5000, &eb), -EPROTO);
	assert_int_equal(link_get_state(p.host), LINK_REFUSED);
	assert_non_null(strstr(eb.msg, "incompatible peer"));
	for (int i = 0; i < 100; i++) {
		link_last_error(p.station, &seb);
		if (seb.msg[0])
			break;
		usleep(10000);
	}
	assert_non_null(strstr(seb.msg, "incompatible"));
	assert_true(link_get_state(p.station) != LINK_UP);
	printf("checked: %s refused; host: \"%s\"; station: \"%s\"\n", what, eb.msg, seb.msg);
	pair_close(&p);
}

static void test_refuse_incompatible(void **state)
{
	struct link_config hc = LINK_CONFIG_INIT(LINK_ROLE_HOST), sc = LINK_CONFIG_INIT(LINK_ROLE_STATION);

	(void)state;
	hc.test_table_hash = 0x1122334455667788ull;
	refuse_case(&hc, &sc, "table hash mismatch");
	hc.test_table_hash = 0;
	sc.test_proto_major = PROTO_MAJOR + 1;
	refuse_case(&hc, &sc, "protocol version mismatch");
	/* Two hosts: nobody answers a SYN, the handshake times out. */
	{
		struct pair p;
		struct errbuf eb = { { 0 } };
		struct link_config h2 = LINK_CONFIG_INIT(LINK_ROLE_HOST);
		pair_open(&p, &h2, &h2);
		assert_int_equal(link_wait_connected(p.host, 600, &eb), -ETIMEDOUT);
		printf("checked: host<->host times out: \"%s\"\n", eb.msg);
		pair_close(&p);
	}
}

/* A raw peer built from frames: drives the station link byte by byte. */
struct raw {
	int fd;
	struct frame_decoder *dec;
	uint16_t session;
};

static void raw_send(struct raw *r, uint8_t type, uint16_t seq, uint8_t flags, const void *pl, size_t n)
{
	uint8_t buf[FRAME_MAX_BYTES];
	struct frame_hdr h = { .type = type, .flags = flags, .session = r->session, .seq = seq,
			       .ack = 0, .len = (uint32_t)n };
	long k = frame_encode(&h, pl, buf, sizeof(buf));
	assert_true(k > 0);
	assert_int_equal(write(r->fd, buf, (size_t)k), k);
}

/* Waits for a frame of the given type; returns its payload copy length. */
static int raw_expect(struct raw *r, uint8_t type, uint8_t *out, size_t cap)
{
	for (int i = 0; i < 500; i++) {
		struct frame_hdr h;
		const uint8_t *pl;
		uint8_t buf[4096];
		struct pollfd pf = { .fd = r->fd, .events = POLLIN };
		while (frame_decoder_next(r->dec, &h, &pl) == 1)
			if (h.type == type) {
				size_t n = h.len < cap ? h.len : cap;
				memcpy(out, pl, n);
				return (int)n;
			}
		if (poll(&pf, 1, 10) == 1) {
			ssize_t k = read(r->fd, buf, sizeof(buf));
			if (k > 0)
				frame_decoder_feed(r->dec, buf, (size_t)k);
		}
	}
	return -1;
}

/* A HELLO whose static_key is neither "" nor 64 hex digits is refused. */
static void test_refuse_malformed_static_key(void **state)
{
	static const char *bad[] = {
		"abcd",
		"zz00000000000000000000000000000000000000000000000000000000000000",
		"00000000000000000000000000000000000000000000000000000000000000 0",
	};
	struct link_config sc = LINK_CONFIG_INIT(LINK_ROLE_STATION);
	struct errbuf eb = { { 0 } };

	(void)state;
	for (size_t k = 0; k < sizeof(bad) / sizeof(bad[0]); k++) {
		struct msg hello = MSG_INIT(HELLO), m;
		uint8_t buf[4096];
		struct raw r;
		struct link *st;
		int sv[2];
		long n;

		assert_int_equal(socketpair(AF_UNIX, SOCK_STREAM, 0, sv), 0);
		st = link_open(transport_fd_new(sv[0], sv[0], "station"), &sc, &eb);
		assert_non_null(st);
		r.fd = sv[1];
		r.dec = frame_decoder_new();
		r.session = 0x4242;
		hello.u.hello.proto_major = PROTO_MAJOR;
		hello.u.hello.proto_minor = PROTO_MINOR;
		hello.u.hello.table_hash = msg_table_hash();
		hello.u.hello.role = MSG_ROLE_HOST;
		hello.u.hello.max_payload = 4096;
		hello.u.hello.session = 0x10004242;
		hello.u.hello.firmware = "raw";
		hello.u.hello.static_key = bad[k];
		n = msg_encode(&hello, buf, sizeof(buf), &eb);
		assert_true(n > 0);
		raw_send(&r, FRAME_SYN, 0, 0, buf, (size_t)n);
		n = raw_expect(&r, FRAME_REFUSE, buf, sizeof(buf));
		assert_true(n > 0);
		assert_int_equal(msg_decode(buf, (size_t)n, &m, &eb), 0);
		assert_int_equal(m.u.error.code, MSG_ERR_INCOMPATIBLE);
		assert_non_null(strstr(m.u.error.text, "malformed static key"));
		if (k == 0)
			printf("checked: refusal text \"%s\"\n", m.u.error.text);
		link_close(st);
		frame_decoder_free(r.dec);
		close(sv[1]);
	}
	printf("checked: HELLO static_key of 4 digits, a non-hex digit, a space: REFUSE "
	       "INCOMPATIBLE 'malformed static key'; a station's key reaches the host's peer "
	       "info byte for byte (test_handshake_and_calls)\n");
}

static void test_bad_messages_and_sequence(void **state)
{
	int sv[2];
	struct errbuf eb = { { 0 } };
	struct link_config sc = LINK_CONFIG_INIT(LINK_ROLE_STATION);
	struct link *st;
	struct raw r;
	struct msg hello = MSG_INIT(HELLO), m;
	uint8_t buf[4096];
	long n;
	struct link_stats s;
	struct msg *got;

	(void)state;
	assert_int_equal(socketpair(AF_UNIX, SOCK_STREAM, 0, sv), 0);
	st = link_open(transport_fd_new(sv[0], sv[0], "station"), &sc, &eb);
	assert_non_null(st);
	r.fd = sv[1];
	r.dec = frame_decoder_new();
	r.session = 0x4242;
	hello.u.hello.proto_major = PROTO_MAJOR;
	hello.u.hello.proto_minor = PROTO_MINOR;
	hello.u.hello.table_hash = msg_table_hash();
	hello.u.hello.role = MSG_ROLE_HOST;
	hello.u.hello.max_payload = 4096;
	hello.u.hello.session = 0x10004242;
	hello.u.hello.firmware = "raw";
	n = msg_encode(&hello, buf, sizeof(buf), &eb);
	assert_true(n > 0);
	raw_send(&r, FRAME_SYN, 0, 0, buf, (size_t)n);
	n = raw_expect(&r, FRAME_SYNACK, buf, sizeof(buf));
	assert_true(n > 0);
	assert_int_equal(msg_decode(buf, (size_t)n, &m, &eb), 0);
	assert_int_equal(m.u.hello.session, 0x10004242);
	assert_int_equal(m.u.hello.max_payload, FRAME_MAX_PAYLOAD);
	/* the station offers the wide window; this peer (caps 0, as a 1.2 one)
	 * does not, so the session keeps 1024 frames */
	assert_true(m.u.hello.caps & LINK_CAP_WIDE);
	link_get_stats(st, &s);
	assert_int_equal(s.window, LINK_WINDOW);
	printf("checked: a peer without LINK_CAP_WIDE gets the %u-frame window\n", s.window);

	/* seq 0: an unknown message type as a request -> ERROR UNSUPPORTED */
	uint8_t unk[] = { 0x7F, 5, 0, 0, 0, 1, 2, 3 };
	raw_send(&r, FRAME_DATA, 0, 0, unk, sizeof(unk));
	/* seq 1: a malformed SCAN_META (string length beyond the payload) */
	uint8_t bad[] = { MSG_SCAN_META, 6, 0, 0, 0, 0xFF, 0, 0, 0, 'x' };
	raw_send(&r, FRAME_DATA, 1, 0, bad, sizeof(bad));
	for (int want = 0; want < 2; want++) {
		for (;;) {
			n = raw_expect(&r, FRAME_DATA, buf, sizeof(buf));
			assert_true(n > 0);
			assert_int_equal(msg_decode(buf, (size_t)n, &m, &eb), 0);
			if (m.type == MSG_ERROR)
				break;
		}
		assert_int_equal(m.req_id, want ? 6 : 5);
		assert_int_equal(m.u.error.code, want ? MSG_ERR_BAD_REQUEST : MSG_ERR_UNSUPPORTED);
		printf("checked: reply to %s: %s \"%s\"\n", want ? "malformed SCAN_META" : "type 0x7F",
		       msg_err_name(m.u.error.code), m.u.error.text);
	}
	/* a duplicate of seq 1, a frame far out of the window, a stale session */
	raw_send(&r, FRAME_DATA, 1, 0, bad, sizeof(bad));
	raw_send(&r, FRAME_DATA, (uint16_t)(LINK_WINDOW + 100), 0, bad, sizeof(bad));
	r.session = 0x9999;
	raw_send(&r, FRAME_DATA, 2, 0, bad, sizeof(bad));
	r.session = 0x4242;
	/* a valid STATUS_GET at seq 2 still arrives after all that */
	uint8_t sg[] = { MSG_STATUS_GET, 9, 0, 0, 0 };
	uint8_t garbage[] = { 0xA5, 0x5C, 0x11, 0x00, 0xA5, 1, 2, 3 };
	assert_int_equal(write(r.fd, garbage, sizeof(garbage)), sizeof(garbage));
	raw_send(&r, FRAME_DATA, 2, 0, sg, sizeof(sg));
	assert_int_equal(link_recv(st, &got, 5000), 0);
	assert_int_equal(got->type, MSG_STATUS_GET);
	assert_int_equal(got->req_id, 9);
	msg_free(got);
	/* seq 3..67: a message of 65 x 64 KiB > MSG_MAX_BYTES is dropped whole,
	 * seq 68: the next message arrives */
	{
		uint8_t *big = calloc(1, FRAME_MAX_PAYLOAD);
		big[0] = MSG_PING;
		for (uint16_t q = 3; q < 68; q++)
			raw_send(&r, FRAME_DATA, q, FRAME_F_MORE, big, FRAME_MAX_PAYLOAD);
		raw_send(&r, FRAME_DATA, 68, 0, big, 10);
		sg[1] = 10;
		raw_send(&r, FRAME_DATA, 69, 0, sg, sizeof(sg));
		free(big);
		assert_int_equal(link_recv(st, &got, 5000), 0);
		assert_int_equal(got->type, MSG_STATUS_GET);
		assert_int_equal(got->req_id, 10);
		msg_free(got);
		printf("checked: a %u-byte message was dropped whole, the next one arrived\n", 65 * FRAME_MAX_PAYLOAD + 10);
	}
	link_get_stats(st, &s);
	printf("checked: bad_msgs %llu duplicates %llu out_of_window %llu stale_session %llu resyncs %llu\n",
	       (unsigned long long)s.bad_msgs, (unsigned long long)s.duplicates_dropped,
	       (unsigned long long)s.out_of_window, (unsigned long long)s.stale_session,
	       (unsigned long long)s.resyncs);
	assert_int_equal(s.bad_msgs, 3);
	assert_int_equal(s.duplicates_dropped, 1);
	assert_int_equal(s.out_of_window, 1);
	assert_int_equal(s.stale_session, 1);
	assert_true(s.resyncs >= 1);
	frame_decoder_free(r.dec);
	link_close(st);
	close(sv[1]);
}

/* The measured byte error rate against errors injected at a known rate
 * (flips, losses, extra bytes) into a stream of frames of mixed sizes:
 * within 25 % up to 3e-3; at 3e-2 (most frames damaged, several errors in
 * one, neighbours merged) it reads low but keeps the order of magnitude. */
/* A peer that offers LINK_CAP_WIDE: frames up to 8191 ahead are held,
 * the pure ACKs are compact blocks (PROTOCOL.md "Wide window"), and a
 * message whose frames came in any order is delivered whole. */
static void test_wide_window(void **state)
{
	int sv[2];
	struct errbuf eb = { { 0 } };
	struct link_config sc = LINK_CONFIG_INIT(LINK_ROLE_STATION);
	struct link *st;
	struct raw r;
	struct msg hello = MSG_INIT(HELLO), m, ping = MSG_INIT(PING), *got;
	uint8_t buf[4096], want[8 + 59] = { 0xff, 0x05, 0x00, 0x1a }, pad[1984], *enc;
	struct link_stats s;
	long n;
	bool seen = false;

	(void)state;
	assert_int_equal(socketpair(AF_UNIX, SOCK_STREAM, 0, sv), 0);
	st = link_open(transport_fd_new(sv[0], sv[0], "station"), &sc, &eb);
	assert_non_null(st);
	r.fd = sv[1];
	r.dec = frame_decoder_new();
	r.session = 0x4343;
	hello.u.hello.proto_major = PROTO_MAJOR;
	hello.u.hello.proto_minor = PROTO_MINOR;
	hello.u.hello.table_hash = msg_table_hash();
	hello.u.hello.role = MSG_ROLE_HOST;
	hello.u.hello.caps = LINK_CAP_WIDE;
	hello.u.hello.max_payload = 4096;
	hello.u.hello.session = 0x20004343;
	hello.u.hello.firmware = "raw";
	n = msg_encode(&hello, buf, sizeof(buf), &eb);
	assert_true(n > 0);
	raw_send(&r, FRAME_SYN, 0, 0, buf, (size_t)n);
	n = raw_expect(&r, FRAME_SYNACK, buf, sizeof(buf));
	assert_true(n > 0);
	assert_int_equal(msg_decode(buf, (size_t)n, &m, &eb), 0);
	assert_true(m.u.hello.caps & LINK_CAP_WIDE);
	link_get_stats(st, &s);
	assert_int_equal(s.window, LINK_WINDOW_WIDE);

	/* a 2001-byte PING, one byte per frame; the last one (seq 2000, past
	 * a 1024-frame window) first */
	for (unsigned i = 0; i < sizeof(pad); i++)
		pad[i] = (uint8_t)(i * 13);
	ping.req_id = 77;
	ping.u.ping.nonce = 0xfeedull;
	ping.u.ping.pad.data = pad;
	ping.u.ping.pad.len = sizeof(pad);
	n = msg_encode_alloc(&ping, &enc, &eb);
	assert_int_equal(n, 2001);
	raw_send(&r, FRAME_DATA, 2000, 0, enc + 2000, 1);
	/* its ack block: seqs 1536.. (offset 1535) to the window's end
	 * (span 6656), a 59-byte bitmap whose only bit is offset 464 */
	want[8 + 58] = 0x01;
	for (int i = 0; i < 8 && !seen; i++) {
		n = raw_expect(&r, FRAME_ACK, buf, sizeof(buf));
		assert_true(n > 0);
		if (n >= 2 && buf[0] == 0xff && buf[1] == 0x05) {
			assert_int_equal(n, sizeof(want));
			assert_memory_equal(buf, want, sizeof(want));
			seen = true;
		}
	}
	assert_true(seen);
	printf("checked: seq 2000 held and acked in the block the protocol gives (%zu bytes)\n", sizeof(want));
	for (uint16_t q = 0; q < 2000; q++)
		raw_send(&r, FRAME_DATA, q, FRAME_F_MORE, enc + q, 1);
	assert_int_equal(link_recv(st, &got, 5000), 0);
	assert_int_equal(got->type, MSG_PING);
	assert_int_equal(got->req_id, 77);
	assert_true(got->u.ping.nonce == 0xfeedull);
	assert_int_equal(got->u.ping.pad.len, sizeof(pad));
	assert_memory_equal(got->u.ping.pad.data, pad, sizeof(pad));
	msg_free(got);
	/* 2001 + 8192 is past the wide window too */
	raw_send(&r, FRAME_DATA, 2001 + LINK_WINDOW_WIDE, 0, enc, 1);
	raw_send(&r, FRAME_DATA, 2001, 0, (const uint8_t[]){ MSG_STATUS_GET, 9, 0, 0, 0 }, 5);
	assert_int_equal(link_recv(st, &got, 5000), 0);
	assert_int_equal(got->type, MSG_STATUS_GET);
	msg_free(got);
	link_get_stats(st, &s);
	assert_int_equal(s.out_of_window, 1);
	printf("checked: a 2001-frame message delivered whole after its last frame came first; "
	       "seq 2001 + %u out of the window\n", LINK_WINDOW_WIDE);
	free(enc);
	frame_decoder_free(r.dec);
	link_close(st);
	close(sv[1]);
}

static void test_error_rate_estimate(void **state)
{
	static const double rates[] = { 3e-4, 3e-3, 3e-2 };
	enum { FRAMES = 6000 };
	uint8_t *f = malloc(2000 + FRAME_OVERHEAD), *w = malloc(2 * (2000 + FRAME_OVERHEAD));
	uint64_t rng = 0x1234567;

	(void)state;
	assert_true(link_error_rate(28000, 0, 28000) == 0);
	for (unsigned r = 0; r < sizeof(rates) / sizeof(rates[0]); r++) {
		struct frame_decoder *d = frame_decoder_new();
		const struct frame_stats *st = frame_decoder_stats(d);
		uint64_t bytes = 0, errors = 0, sent = 0;
		struct frame_hdr h;
		const uint8_t *pl;
		double q;

		for (int i = 0; i < FRAMES; i++) {
			uint32_t len = i % 8 == 7 ? 16 : 64 + (uint32_t)(i * 37 % 700);
			struct frame_hdr fh = { .type = FRAME_DATA, .session = 1, .seq = (uint16_t)i, .len = len };
			long k;
			size_t m = 0;

			memset(f + FRAME_HDR_BYTES, (uint8_t)(i * 7 + 1) == 0xA5 ? 1 : (uint8_t)(i * 7 + 1), len);
			k = frame_encode(&fh, f + FRAME_HDR_BYTES, f, 2000 + FRAME_OVERHEAD);
			assert_true(k > 0);
			for (long j = 0; j < k; j++) {
				rng ^= rng << 13; rng ^= rng >> 7; rng ^= rng << 17;
				double u = (double)(rng >> 11) / 9007199254740992.0;
				sent++;
				if (u < rates[r] / 3) {			/* lost */
					errors++;
					continue;
				}
				w[m++] = f[j];
				if (u < 2 * rates[r] / 3) {		/* flipped */
					w[m - 1] ^= 0x10;
					errors++;
				} else if (u < rates[r]) {		/* twice */
					w[m++] = f[j];
					errors++;
				}
			}
			bytes += m;
			assert_int_equal(frame_decoder_feed(d, w, m), m);
			while (frame_decoder_next(d, &h, &pl) == 1)
				;
		}
		q = link_error_rate(st->good_bytes, st->damaged, bytes);
		printf("checked: %g byte errors per byte injected (%llu in %llu bytes), measured %.3g from "
		       "%llu good and %llu damaged frames\n", rates[r], (unsigned long long)errors,
		       (unsigned long long)sent, q, (unsigned long long)st->frames,
		       (unsigned long long)st->damaged);
		if (rates[r] < 1e-2) {
			assert_true(q > 0.75 * (double)errors / (double)sent);
			assert_true(q < 1.33 * (double)errors / (double)sent);
		} else {
			assert_true(q > 0.3 * (double)errors / (double)sent);
			assert_true(q < 1.33 * (double)errors / (double)sent);
		}
		frame_decoder_free(d);
	}
	free(f);
	free(w);
}

static void test_send_without_session(void **state)
{
	int sv[2];
	struct errbuf eb = { { 0 } };
	struct link_config sc = LINK_CONFIG_INIT(LINK_ROLE_STATION);
	struct link *st;
	struct msg ev = MSG_INIT(EV_LOG);

	(void)state;
	assert_int_equal(socketpair(AF_UNIX, SOCK_STREAM, 0, sv), 0);
	st = link_open(transport_fd_new(sv[0], sv[0], "station"), &sc, &eb);
	ev.u.ev_log.text = "hello";
	assert_int_equal(link_send(st, &ev, &eb), -ENOTCONN);
	printf("checked: event without a host -> -ENOTCONN (\"%s\")\n", eb.msg);
	/* peer hangs up: the link goes down (fd transports cannot reopen) */
	close(sv[1]);
	for (int i = 0; i < 200 && link_get_state(st) != LINK_DOWN; i++)
		usleep(5000);
	assert_int_equal(link_get_state(st), LINK_DOWN);
	link_close(st);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_handshake_and_calls),
		cmocka_unit_test(test_events),
		cmocka_unit_test(test_refuse_incompatible),
		cmocka_unit_test(test_refuse_malformed_static_key),
		cmocka_unit_test(test_bad_messages_and_sequence),
		cmocka_unit_test(test_wide_window),
		cmocka_unit_test(test_error_rate_estimate),
		cmocka_unit_test(test_send_without_session),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
