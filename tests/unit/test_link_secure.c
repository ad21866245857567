/* test_link_secure.c - the link's Noise layer (issue 11, common/link_secure.c)
 * between two links over socketpairs, through a frame-aware relay that can
 * alter, replay or inject DATA frames with valid CRCs (a man on the cable):
 * paired peers get an encrypted session that works as before; an unpaired
 * host gets "not paired" for every request and nothing else; a changed
 * station key and a station key claimed without its private half are
 * refused; a tampered, replayed or injected frame ends the session cleanly
 * (the host reconnects under fresh keys) and is never delivered. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <errno.h>
#include <poll.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>
#include <cmocka.h>

#include "common/frame.h"
#include "common/link.h"
#include "common/link_priv.h"
#include "common/link_trust.h"
#include "common/msg.h"
#include "tests/support/pty_relay.h"

enum tamper { T_NONE, T_FLIP, T_REPLAY, T_PLAIN };

/* A relay that decodes frames host->station and re-encodes them. */
struct mitm {
	int h, s;		/* relay's ends: host side, station side */
	pthread_t thr;
	volatile int stop;
	volatile enum tamper mode;	/* applied once to the first DATA frame with a
					 * whole message after `skip` of them */
	volatile int skip;
	volatile int done;	/* the tamper happened */
	uint8_t plain[64];	/* T_PLAIN: an encoded plaintext message */
	size_t plain_len;
	uint64_t data_seen;
	uint8_t needle[8];	/* bytes to look for in the DATA payloads host->station */
	volatile int needle_seen;
};

static void put_frame(int fd, const struct frame_hdr *h, const uint8_t *p)
{
	uint8_t *out = malloc(h->len + FRAME_OVERHEAD);
	long n = frame_encode(h, p, out, h->len + FRAME_OVERHEAD);
	size_t off = 0;

	while (n > 0 && off < (size_t)n) {
		ssize_t k = write(fd, out + off, (size_t)n - off);
		if (k <= 0)
			break;
		off += (size_t)k;
	}
	free(out);
}

static void host_to_station(struct mitm *m, const struct frame_hdr *h, const uint8_t *p)
{
	if (h->type == FRAME_DATA)
		for (uint32_t i = 0; i + sizeof(m->needle) <= h->len; i++)
			if (!memcmp(p + i, m->needle, sizeof(m->needle)))
				m->needle_seen = 1;
	if (h->type != FRAME_DATA || h->len == 0 || (h->flags & (FRAME_F_MORE | FRAME_F_PIECE)) ||
	    m->mode == T_NONE || m->done) {
		if (h->type == FRAME_DATA)
			m->data_seen++;
		put_frame(m->s, h, p);
		return;
	}
	if (m->skip > 0) {
		m->skip--;
		m->data_seen++;
		put_frame(m->s, h, p);
		return;
	}
	uint8_t *q = malloc(h->len);
	struct frame_hdr h2 = *h;

	memcpy(q, p, h->len);
	switch (m->mode) {
	case T_FLIP:	/* one bit of the ciphertext, CRCs made valid again */
		q[h->len - 20] ^= 0x04;
		put_frame(m->s, h, q);
		break;
	case T_REPLAY:	/* the genuine frame, then the same record again as the next seq */
		put_frame(m->s, h, p);
		h2.seq = (uint16_t)(h->seq + 1);
		put_frame(m->s, &h2, p);
		break;
	case T_PLAIN:	/* a plaintext request in place of the genuine one */
		h2.len = (uint32_t)m->plain_len;
		put_frame(m->s, &h2, m->plain);
		break;
	default:
		break;
	}
	free(q);
	m->done = 1;
}

static void *mitm_main(void *arg)
{
	struct mitm *m = arg;
	struct frame_decoder *d = frame_decoder_new();
	uint8_t buf[65536];

	while (!m->stop) {
		struct pollfd pf[2] = { { .fd = m->h, .events = POLLIN }, { .fd = m->s, .events = POLLIN } };
		if (poll(pf, 2, 50) <= 0)
			continue;
		if (pf[1].revents & POLLIN) {	/* station -> host: as is */
			ssize_t k = read(m->s, buf, sizeof(buf));
			if (k > 0 && write(m->h, buf, (size_t)k) != k)
				break;
		}
		if (pf[0].revents & POLLIN) {
			ssize_t k = read(m->h, buf, sizeof(buf));
			struct frame_hdr h;
			const uint8_t *p;

			if (k <= 0)
				break;
			frame_decoder_feed(d, buf, (size_t)k);
			while (frame_decoder_next(d, &h, &p) == 1)
				host_to_station(m, &h, p);
		}
	}
	frame_decoder_free(d);
	return NULL;
}

struct bed {
	struct link *host, *station;
	struct tstation ts;
	struct mitm m;
	struct link_trust ht, st;	/* host: pins; station: allow-list */
	char dir[64], file[96];
};

static void keys(struct bed *b)
{
	memset(&b->ht, 0, sizeof(b->ht));
	memset(&b->st, 0, sizeof(b->st));
	assert_int_equal(noise_keypair_generate(&b->ht.self), 0);
	assert_int_equal(noise_keypair_generate(&b->st.self), 0);
	assert_int_equal(keylist_add(&b->ht.peers, b->st.self.pub, "emu-7"), 0);
	assert_int_equal(keylist_add(&b->st.peers, b->ht.self.pub, "alice@clinic"), 0);
}

/* Opens station and host links through the relay; hc/sc NULL: no trust. */
static void bed_open_tamper(struct bed *b, const struct link_trust *hc, const struct link_trust *sc,
			    const uint8_t *station_claims, enum tamper mode, const uint8_t *plain,
			    size_t plain_len)
{
	int a[2], c[2];
	struct errbuf eb = { { 0 } };
	struct link_config h = LINK_CONFIG_INIT(LINK_ROLE_HOST), s = LINK_CONFIG_INIT(LINK_ROLE_STATION);

	h.trust = hc;
	s.trust = sc;
	s.board_id = "emu-7";
	s.static_key = station_claims;
	h.dead_ms = s.dead_ms = 1500;
	assert_int_equal(socketpair(AF_UNIX, SOCK_STREAM, 0, a), 0);
	assert_int_equal(socketpair(AF_UNIX, SOCK_STREAM, 0, c), 0);
	memset(&b->m, 0, sizeof(b->m));
	b->m.h = a[1];
	b->m.s = c[1];
	b->m.mode = mode;
	b->m.skip = 1;		/* the first DATA message is KK message 0 */
	if (plain_len)
		memcpy(b->m.plain, plain, plain_len);
	b->m.plain_len = plain_len;
	assert_int_equal(pthread_create(&b->m.thr, NULL, mitm_main, &b->m), 0);
	b->station = link_open(transport_fd_new(c[0], c[0], "station"), &s, &eb);
	b->host = link_open(transport_fd_new(a[0], a[0], "host"), &h, &eb);
	assert_non_null(b->station);
	assert_non_null(b->host);
	snprintf(b->dir, sizeof(b->dir), "/tmp/tls-XXXXXX");
	assert_non_null(mkdtemp(b->dir));
	snprintf(b->file, sizeof(b->file), "%s/scan.ppm", b->dir);
	assert_int_equal(tfile_make(b->file, 4096, 7, false), 0);
	assert_int_equal(tstation_start(&b->ts, b->station, "S1", b->file), 0);
}

static void bed_open(struct bed *b, const struct link_trust *hc, const struct link_trust *sc,
		     const uint8_t *station_claims)
{
	bed_open_tamper(b, hc, sc, station_claims, T_NONE, NULL, 0);
}

static void bed_close(struct bed *b)
{
	tstation_stop(&b->ts);
	link_close(b->host);
	link_close(b->station);
	b->m.stop = 1;
	pthread_join(b->m.thr, NULL);
	close(b->m.h);
	close(b->m.s);
	unlink(b->file);
	rmdir(b->dir);
}

/* The test station counts a request after answering it: wait up to 1 s
 * for the count to reach `want` (it never exceeds what was delivered). */
static unsigned requests_seen(struct tstation *ts, unsigned want)
{
	for (int i = 0; i < 100 && ts->requests < want; i++)
		usleep(10000);
	return ts->requests;
}

static int ping(struct link *l, uint64_t nonce, struct errbuf *eb)
{
	struct msg req = MSG_INIT(PING), *rep = NULL;
	int rc;

	req.u.ping.nonce = nonce;
	rc = link_call(l, &req, MSG_PONG, &rep, 3000, eb);
	if (rc == 0) {
		rc = rep->u.pong.nonce == nonce ? 0 : -EBADMSG;
		msg_free(rep);
	}
	return rc;
}

static void test_paired_session_is_encrypted(void **state)
{
	struct bed b;
	struct errbuf eb = { { 0 } };
	struct link_peer hp, sp;
	struct link_stats st;

	(void)state;
	keys(&b);
	for (int pass = 0; pass < 2; pass++) {
		/* pass 0 (control): plaintext links, the nonce is seen on the wire */
		static const uint8_t le[8] = { 0x88, 0x77, 0x66, 0x55, 0x44, 0x33, 0x22, 0x11 };

		bed_open(&b, pass ? &b.ht : NULL, pass ? &b.st : NULL, NULL);
		memcpy(b.m.needle, le, sizeof(le));
		assert_int_equal(link_wait_connected(b.host, 5000, &eb), 0);
		assert_int_equal(ping(b.host, 0x1122334455667788ull, &eb), 0);
		assert_int_equal(b.m.needle_seen, !pass);
		if (!pass)
			bed_close(&b);
	}
	printf("the PING's nonce crosses the relay in the clear on a plaintext link, not on the "
	       "paired one\n");
	{	/* rekey per download: SCAN_META and its reply rekey their direction */
		uint8_t h_tx[32], h_rx[32], s_tx[32], s_rx[32];
		struct msg req = MSG_INIT(SCAN_META), *rep = NULL;

		pthread_mutex_lock(&b.host->mu);
		memcpy(h_tx, b.host->ch.tx.k, 32);
		memcpy(h_rx, b.host->ch.rx.k, 32);
		pthread_mutex_unlock(&b.host->mu);
		pthread_mutex_lock(&b.station->mu);
		memcpy(s_tx, b.station->ch.tx.k, 32);
		memcpy(s_rx, b.station->ch.rx.k, 32);
		pthread_mutex_unlock(&b.station->mu);
		assert_memory_equal(h_tx, s_rx, 32);
		req.u.scan_meta.scan_id = "S1";
		assert_int_equal(link_call(b.host, &req, MSG_SCAN_META_REPLY, &rep, 3000, &eb), 0);
		msg_free(rep);
		assert_int_equal(ping(b.host, 7, &eb), 0);	/* the new keys agree */
		pthread_mutex_lock(&b.host->mu);
		pthread_mutex_lock(&b.station->mu);
		assert_memory_not_equal(h_tx, b.host->ch.tx.k, 32);
		assert_memory_not_equal(h_rx, b.host->ch.rx.k, 32);
		assert_memory_not_equal(s_tx, b.station->ch.tx.k, 32);
		assert_memory_equal(b.host->ch.tx.k, b.station->ch.rx.k, 32);
		assert_memory_equal(b.station->ch.tx.k, b.host->ch.rx.k, 32);
		pthread_mutex_unlock(&b.station->mu);
		pthread_mutex_unlock(&b.host->mu);
		printf("rekey per download: after SCAN_META both directions' keys changed, both ends "
		       "agree, and the next call works\n");
	}
	assert_int_equal(link_get_peer(b.host, &hp), 0);
	assert_int_equal(link_get_peer(b.station, &sp), 0);
	assert_true(hp.paired);
	assert_true(sp.paired);
	link_get_stats(b.host, &st);
	assert_int_equal(st.sessions, 1);
	printf("paired: KK session, PING answered, both peers report paired\n");
	bed_close(&b);
}

static void test_unpaired_host_refused_everything(void **state)
{
	static const enum msg_type reqs[] = { MSG_PING, MSG_INFO_GET, MSG_STATUS_GET, MSG_HOME,
		MSG_SCAN_START, MSG_SCAN_ABORT, MSG_SCAN_LIST, MSG_SCAN_META, MSG_SCAN_DELETE,
		MSG_SCAN_READ, MSG_CALIB_STEP, MSG_CONFIG_GET, MSG_CONFIG_SET, MSG_FAULT_RESET };
	struct bed b;
	struct link_trust stranger;
	struct errbuf eb = { { 0 } };
	struct msg ev = MSG_INIT(EV_LOG);

	(void)state;
	keys(&b);
	memset(&stranger, 0, sizeof(stranger));
	assert_int_equal(noise_keypair_generate(&stranger.self), 0);
	for (int pass = 0; pass < 2; pass++) {
		/* pass 0: a host with its own key the station does not list;
		 * pass 1: a host without any key (an old scanfit) */
		bed_open(&b, pass == 0 ? &stranger : NULL, &b.st, NULL);
		assert_int_equal(link_wait_connected(b.host, 5000, &eb), 0);
		for (size_t i = 0; i < sizeof(reqs) / sizeof(reqs[0]); i++) {
			struct msg req, *rep = NULL;
			int rc;

			memset(&req, 0, sizeof(req));
			req.type = reqs[i];
			rc = link_call(b.host, &req, MSG_OK, &rep, 3000, &eb);
			assert_int_equal(rc, msg_err_to_errno(MSG_ERR_DENIED));
			assert_non_null(strstr(eb.msg, LINK_NOT_PAIRED_TEXT));
		}
		/* the station application saw none of them, and cannot talk */
		assert_int_equal(b.ts.requests, 0);
		ev.u.ev_log.text = "a log line that must not leave";
		assert_int_equal(link_send(b.station, &ev, NULL), -ENOTCONN);
		printf("unpaired (%s): %zu request types all answered \"%s\"; station app saw 0, "
		       "its events are not sent\n", pass ? "no key" : "unknown key",
		       sizeof(reqs) / sizeof(reqs[0]), LINK_NOT_PAIRED_TEXT);
		bed_close(&b);
	}
}

static void test_changed_station_key_refused(void **state)
{
	struct bed b;
	struct link_trust impostor;
	struct errbuf eb = { { 0 } };

	(void)state;
	keys(&b);
	/* a man in the middle with its own key, same board id as the pinned station */
	memset(&impostor, 0, sizeof(impostor));
	assert_int_equal(noise_keypair_generate(&impostor.self), 0);
	impostor.peers = b.st.peers;
	bed_open(&b, &b.ht, &impostor, NULL);
	assert_int_equal(link_wait_connected(b.host, 5000, &eb), -EPROTO);
	assert_non_null(strstr(eb.msg, "not the one pinned"));
	assert_int_equal(b.ts.requests, 0);
	printf("changed key: refused with \"%.60s...\"\n", eb.msg);
	bed_close(&b);
}

static void test_claimed_key_without_private_half(void **state)
{
	struct bed b;
	struct link_trust impostor;
	struct errbuf eb = { { 0 } };
	struct link_stats st;

	(void)state;
	keys(&b);
	memset(&impostor, 0, sizeof(impostor));
	assert_int_equal(noise_keypair_generate(&impostor.self), 0);
	impostor.peers = b.st.peers;
	/* names the genuine station's public key in HELLO, holds another private key */
	bed_open(&b, &b.ht, &impostor, b.st.self.pub);
	assert_int_equal(link_wait_connected(b.host, 2500, &eb), -ETIMEDOUT);
	link_get_stats(b.station, &st);
	assert_true(st.disconnects >= 1);	/* KK message 0 did not authenticate */
	assert_int_equal(b.ts.requests, 0);
	printf("claimed key: no session in 2.5 s, the impostor ended %llu KK attempts\n",
	       (unsigned long long)st.disconnects);
	bed_close(&b);
}

static void test_station_does_not_know_host(void **state)
{
	struct bed b;
	struct link_trust forgetful;
	struct errbuf eb = { { 0 } };

	(void)state;
	keys(&b);
	forgetful = b.st;
	memset(&forgetful.peers, 0, sizeof(forgetful.peers));	/* pairings cleared */
	bed_open(&b, &b.ht, &forgetful, NULL);
	assert_int_equal(link_wait_connected(b.host, 5000, &eb), -EPROTO);
	assert_non_null(strstr(eb.msg, "does not know this host's key"));
	printf("cleared station: host refused with \"%.70s...\"\n", eb.msg);
	bed_close(&b);
}

/* One tampering of the first request's frame: the session ends, nothing
 * reaches the station application, the host reconnects and the next call
 * works under new keys. */
static void tamper_case(enum tamper mode, const char *what)
{
	struct bed b;
	struct errbuf eb = { { 0 } };
	struct link_stats hs, ss;
	int rc;

	uint8_t plain[64];
	long n = 0;

	keys(&b);
	if (mode == T_PLAIN) {
		struct msg req = MSG_INIT(SCAN_DELETE);

		req.req_id = 77;
		req.u.scan_delete.scan_id = "S1";
		n = msg_encode(&req, plain, sizeof(plain), NULL);
		assert_true(n > 0);
	}
	bed_open_tamper(&b, &b.ht, &b.st, NULL, mode, plain, (size_t)n);
	assert_int_equal(link_wait_connected(b.host, 5000, &eb), 0);
	rc = ping(b.host, 42, &eb);
	assert_true(rc == -ECONNRESET || rc == -ETIMEDOUT);
	assert_true(b.m.done);
	/* a replay follows the genuine record, which was delivered once;
	 * nothing of the tampered frames is */
	unsigned genuine = mode == T_REPLAY ? 1 : 0;
	assert_int_equal(requests_seen(&b.ts, genuine + 1), genuine);
	assert_int_equal(link_wait_connected(b.host, 8000, &eb), 0);
	assert_int_equal(ping(b.host, 43, &eb), 0);
	assert_int_equal(requests_seen(&b.ts, genuine + 2), genuine + 1);
	link_get_stats(b.host, &hs);
	link_get_stats(b.station, &ss);
	assert_true(hs.sessions >= 2);
	assert_true(ss.disconnects >= 1);
	printf("%s: first call failed (%d), station app got %u of it (the genuine record), "
	       "reconnect (%llu sessions) and the next call works\n", what, rc, genuine,
	       (unsigned long long)hs.sessions);
	bed_close(&b);
}

static void test_flipped_frame(void **state)
{
	(void)state;
	tamper_case(T_FLIP, "flipped ciphertext bit (CRCs fixed)");
}

static void test_replayed_frame(void **state)
{
	(void)state;
	tamper_case(T_REPLAY, "replayed record under the next seq");
}

static void test_injected_plaintext(void **state)
{
	(void)state;
	tamper_case(T_PLAIN, "plaintext SCAN_DELETE in place of the request");
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_paired_session_is_encrypted),
		cmocka_unit_test(test_unpaired_host_refused_everything),
		cmocka_unit_test(test_changed_station_key_refused),
		cmocka_unit_test(test_claimed_key_without_private_half),
		cmocka_unit_test(test_station_does_not_know_host),
		cmocka_unit_test(test_flipped_frame),
		cmocka_unit_test(test_replayed_frame),
		cmocka_unit_test(test_injected_plaintext),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
