/* test_frame.c - frame encoding and the resynchronising decoder: round
 * trips, byte-by-byte feeding, garbage, bad CRCs, truncation, oversize and
 * bad headers, each counted and skipped. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <zlib.h>
#include <cmocka.h>

#include "common/frame.h"

static long mk(uint8_t *buf, size_t cap, uint16_t seq, uint32_t len, uint8_t fill)
{
	uint8_t *pl = malloc(len + 1);
	struct frame_hdr h = { .type = FRAME_DATA, .flags = FRAME_F_MORE, .session = 0xBEEF,
			       .seq = seq, .ack = 7, .sack = 0x80000001u, .len = len };
	long n;

	memset(pl, fill, len);
	n = frame_encode(&h, pl, buf, cap);
	free(pl);
	return n;
}

/* Feeds everything, returns the number of good frames and checks seqs. */
static int drain(struct frame_decoder *d, const uint8_t *p, size_t n, uint16_t *seqs, int max)
{
	int got = 0;
	struct frame_hdr h;
	const uint8_t *pl;

	while (n) {
		size_t k = frame_decoder_feed(d, p, n);
		p += k;
		n -= k;
		while (frame_decoder_next(d, &h, &pl) == 1) {
			if (got < max)
				seqs[got] = h.seq;
			got++;
		}
	}
	return got;
}

static void test_roundtrip(void **state)
{
	static uint8_t buf[FRAME_MAX_BYTES];
	struct frame_decoder *d = frame_decoder_new();
	uint32_t lens[] = { 0, 1, 255, 256, 4096, FRAME_MAX_PAYLOAD };

	(void)state;
	for (size_t i = 0; i < sizeof(lens) / sizeof(lens[0]); i++) {
		long n = mk(buf, sizeof(buf), (uint16_t)i, lens[i], (uint8_t)(0xA5 + i));
		struct frame_hdr h;
		const uint8_t *pl;
		assert_int_equal(n, lens[i] + FRAME_OVERHEAD);
		/* byte by byte: nothing until the last byte */
		for (long j = 0; j < n - 1; j++) {
			assert_int_equal(frame_decoder_feed(d, buf + j, 1), 1);
			assert_int_equal(frame_decoder_next(d, &h, &pl), 0);
		}
		assert_int_equal(frame_decoder_feed(d, buf + n - 1, 1), 1);
		assert_int_equal(frame_decoder_next(d, &h, &pl), 1);
		assert_int_equal(h.type, FRAME_DATA);
		assert_int_equal(h.flags, FRAME_F_MORE);
		assert_int_equal(h.session, 0xBEEF);
		assert_int_equal(h.seq, i);
		assert_int_equal(h.ack, 7);
		assert_int_equal(h.sack, 0x80000001u);
		assert_int_equal(h.len, lens[i]);
		for (uint32_t k = 0; k < lens[i]; k++)
			assert_int_equal(pl[k], (uint8_t)(0xA5 + i));
	}
	assert_int_equal(frame_decoder_stats(d)->frames, 6);
	assert_int_equal(frame_decoder_stats(d)->resyncs, 0);
	printf("checked: 6 frames of 0..65536 bytes fed byte by byte, fields and payload equal\n");
	frame_decoder_free(d);
}

static void test_encode_errors(void **state)
{
	uint8_t buf[64];
	struct frame_hdr h = { .type = FRAME_ACK };

	(void)state;
	assert_int_equal(frame_encode(&h, NULL, buf, FRAME_OVERHEAD - 1), -ENOSPC);
	h.type = 9;
	assert_int_equal(frame_encode(&h, NULL, buf, sizeof(buf)), -EINVAL);
	h.type = FRAME_DATA;
	h.flags = 0x80;
	assert_int_equal(frame_encode(&h, NULL, buf, sizeof(buf)), -EINVAL);
	h.flags = 0;
	h.len = FRAME_MAX_PAYLOAD + 1;
	assert_int_equal(frame_encode(&h, buf, buf, sizeof(buf)), -EINVAL);
	printf("checked: encoder refuses small buffer, bad type, bad flags, oversize\n");
}

static void test_garbage_and_corruption(void **state)
{
	static uint8_t stream[8 * 5000], buf[5000];
	struct frame_decoder *d = frame_decoder_new();
	const struct frame_stats *st = frame_decoder_stats(d);
	uint16_t seqs[16];
	size_t n = 0;
	long k;
	int got;

	(void)state;
	/* garbage, including false sync bytes */
	const uint8_t junk[] = { 0x00, 0xA5, 0x11, 0xA5, 0x5C, 0x12, 0xA5 };
	memcpy(stream + n, junk, sizeof(junk));
	n += sizeof(junk);
	k = mk(stream + n, sizeof(stream) - n, 1, 1000, 1);	/* good */
	n += (size_t)k;
	k = mk(stream + n, sizeof(stream) - n, 2, 1000, 2);	/* payload bit flip */
	stream[n + FRAME_HDR_BYTES + 500] ^= 0x10;
	n += (size_t)k;
	k = mk(stream + n, sizeof(stream) - n, 3, 1000, 3);	/* header bit flip */
	stream[n + 7] ^= 0x01;
	n += (size_t)k;
	k = mk(stream + n, sizeof(stream) - n, 4, 1000, 4);	/* truncated: lost 300 bytes */
	memmove(stream + n + 400, stream + n + 700, (size_t)k - 700);
	n += (size_t)k - 300;
	k = mk(stream + n, sizeof(stream) - n, 5, 1000, 5);	/* good */
	n += (size_t)k;
	k = mk(buf, sizeof(buf), 6, 100, 6);			/* oversize length, hcrc fixed */
	buf[14] = 0x01; buf[15] = 0x00; buf[16] = 0x02; buf[17] = 0x00;	/* 0x20001 */
	{
		uint16_t hc = (uint16_t)(crc32(0, buf, 18) & 0xFFFF);
		buf[18] = (uint8_t)hc;
		buf[19] = (uint8_t)(hc >> 8);
	}
	memcpy(stream + n, buf, (size_t)k);
	n += (size_t)k;
	k = mk(buf, sizeof(buf), 7, 10, 7);			/* bad version, hcrc fixed */
	buf[2] = (uint8_t)(2 << 4 | FRAME_DATA);
	{
		uint16_t hc = (uint16_t)(crc32(0, buf, 18) & 0xFFFF);
		buf[18] = (uint8_t)hc;
		buf[19] = (uint8_t)(hc >> 8);
	}
	memcpy(stream + n, buf, (size_t)k);
	n += (size_t)k;
	k = mk(stream + n, sizeof(stream) - n, 8, 1000, 8);	/* good */
	n += (size_t)k;

	got = drain(d, stream, n, seqs, 16);
	printf("checked: good frames %d (seqs %u %u %u), bad hcrc %llu, bad pcrc %llu, oversize %llu, "
	       "bad header %llu, resyncs %llu, garbage %llu bytes\n", got, seqs[0], seqs[1], seqs[2],
	       (unsigned long long)st->bad_hcrc, (unsigned long long)st->bad_pcrc,
	       (unsigned long long)st->oversize, (unsigned long long)st->bad_header,
	       (unsigned long long)st->resyncs, (unsigned long long)st->garbage_bytes);
	assert_int_equal(got, 3);
	assert_int_equal(seqs[0], 1);
	assert_int_equal(seqs[1], 5);
	assert_int_equal(seqs[2], 8);
	assert_true(st->bad_hcrc >= 1);
	assert_true(st->bad_pcrc >= 2);	/* the flipped one and the truncated one */
	assert_int_equal(st->oversize, 1);
	assert_int_equal(st->bad_header, 1);
	assert_int_equal(st->resyncs, 3);	/* runs: junk, frames 2-4, frames 6-7 */
	frame_decoder_free(d);
}

/* Every damaged frame is counted once, also when damaged frames follow
 * each other (one run of garbage) or a frame loses its sync byte. */
static void test_damaged_count(void **state)
{
	enum { N = 100, LEN = 256 };
	static uint8_t stream[N * (LEN + FRAME_OVERHEAD) + 64];
	struct frame_decoder *d = frame_decoder_new();
	const struct frame_stats *st = frame_decoder_stats(d);
	uint16_t seqs[N];
	size_t n = 0;
	int got;

	(void)state;
	for (int i = 0; i < N; i++) {
		uint8_t f[LEN + FRAME_OVERHEAD];
		long k = mk(f, sizeof(f), (uint16_t)i, LEN, 0x33);
		size_t at = FRAME_HDR_BYTES + 100;

		if (i == 10 || i == 50 || i == 51) {		/* a byte lost */
			memcpy(stream + n, f, at);
			memcpy(stream + n + at, f + at + 1, (size_t)k - at - 1);
			n += (size_t)k - 1;
			continue;
		}
		memcpy(stream + n, f, (size_t)k);
		if (i == 20) {					/* a byte twice */
			memmove(stream + n + at + 1, stream + n + at, (size_t)k - at);
			n++;
		}
		if (i == 30)
			stream[n + at] ^= 0x04;			/* a payload bit */
		if (i == 40)
			stream[n] ^= 0x01;			/* the sync byte */
		if (i == 60)
			stream[n + 9] ^= 0x80;			/* a header bit */
		n += (size_t)k;
	}
	got = drain(d, stream, n, seqs, N);
	printf("checked: %d of %d frames good, %llu damaged (7 made: 3 lost bytes, one of them in "
	       "the frame after another, 1 extra byte, 1 payload flip, 1 sync flip, 1 header flip), "
	       "%llu resyncs\n", got, N, (unsigned long long)st->damaged, (unsigned long long)st->resyncs);
	assert_int_equal(got, N - 7);
	assert_int_equal(st->damaged, 7);
	assert_int_equal(st->resyncs, 6);	/* frames 50 and 51 make one run */
	frame_decoder_free(d);
}

static void test_bounded_on_noise(void **state)
{
	struct frame_decoder *d = frame_decoder_new();
	uint8_t *noise = malloc(1 << 20);
	uint32_t x = 12345;
	uint16_t seqs[1];
	int got;

	(void)state;
	for (size_t i = 0; i < (1 << 20); i++) {
		x = x * 1103515245u + 12345u;
		noise[i] = (uint8_t)(x >> 16);
		if (i % 97 == 0)
			noise[i] = 0xA5, noise[++i < (1 << 20) ? i : i - 1] = 0x5C;
	}
	got = drain(d, noise, 1 << 20, seqs, 1);
	assert_int_equal(got, 0);
	printf("checked: 1 MiB of noise with sync pairs every 97 bytes: 0 frames, %llu garbage bytes, %llu bad hcrc\n",
	       (unsigned long long)frame_decoder_stats(d)->garbage_bytes,
	       (unsigned long long)frame_decoder_stats(d)->bad_hcrc);
	assert_true(frame_decoder_stats(d)->bad_hcrc > 5000);
	/* after noise a good frame still decodes */
	{
		uint8_t buf[200];
		long k = mk(buf, sizeof(buf), 42, 100, 9);
		uint8_t pre[FRAME_MAX_BYTES];
		memset(pre, 0x00, sizeof(pre));
		drain(d, pre, sizeof(pre), seqs, 1);
		assert_int_equal(drain(d, buf, (size_t)k, seqs, 1), 1);
		assert_int_equal(seqs[0], 42);
	}
	frame_decoder_reset(d);
	frame_decoder_free(d);
	free(noise);
}

static void test_stalled_partial_frame(void **state)
{
	static uint8_t big[FRAME_MAX_BYTES], small[200];
	struct frame_decoder *d = frame_decoder_new();
	struct frame_hdr h;
	const uint8_t *pl;
	long kb = mk(big, sizeof(big), 1, 60000, 1), ks = mk(small, sizeof(small), 2, 50, 2);

	(void)state;
	assert_true(kb > 0 && ks > 0);
	frame_decoder_feed(d, big, 1000);	/* the line died 1000 bytes into a frame */
	frame_decoder_feed(d, small, (size_t)ks);	/* a new frame after reconnect */
	assert_int_equal(frame_decoder_next(d, &h, &pl), 0);	/* swallowed as payload */
	assert_int_equal(frame_decoder_pending(d), 1000 + (size_t)ks);
	frame_decoder_skip(d);
	assert_int_equal(frame_decoder_next(d, &h, &pl), 1);
	assert_int_equal(h.seq, 2);
	printf("checked: a frame cut at 1000 of %ld bytes hid the next one until skipped; then seq %u decoded\n",
	       kb, h.seq);
	frame_decoder_free(d);
}

/* Golden bytes written by hand from PROTOCOL.md section 1 (little-endian;
 * hcrc = crc32 of bytes 0..17 & 0xFFFF, pcrc = crc32 of the payload, both
 * computed with Python's zlib.crc32), not by this encoder. */
static void test_golden_bytes(void **state)
{
	static const uint8_t data[] = {
		0xa5, 0x5c, 0x11, 0x02, 0x34, 0x12, 0x05, 0x00, 0x03, 0x00, 0x01, 0x00,
		0x00, 0x80, 0x05, 0x00, 0x00, 0x00, 0x4e, 0x2e, 'h', 'e', 'l', 'l', 'o',
		0x86, 0xa6, 0x10, 0x36,
	};
	static const uint8_t ack[] = {
		0xa5, 0x5c, 0x12, 0x00, 0x34, 0x12, 0x00, 0x00, 0x06, 0x00, 0x00, 0x00,
		0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x47, 0xd7, 0x00, 0x00, 0x00, 0x00,
	};
	struct frame_hdr h = { .type = FRAME_DATA, .flags = FRAME_F_ACKREQ, .session = 0x1234,
			       .seq = 5, .ack = 3, .sack = 0x80000001u, .len = 5 };
	struct frame_hdr a = { .type = FRAME_ACK, .session = 0x1234, .ack = 6 }, got;
	struct frame_decoder *d = frame_decoder_new();
	const uint8_t *payload;
	uint8_t out[64];

	(void)state;
	assert_int_equal(frame_encode(&h, "hello", out, sizeof(out)), (long)sizeof(data));
	assert_memory_equal(out, data, sizeof(data));
	assert_int_equal(frame_encode(&a, NULL, out, sizeof(out)), (long)sizeof(ack));
	assert_memory_equal(out, ack, sizeof(ack));
	printf("checked: a DATA frame (ACKREQ, session 0x1234, seq 5, ack 3, sack 0x80000001, "
	       "\"hello\") and an empty ACK encode to PROTOCOL.md's bytes (%zu, %zu)\n",
	       sizeof(data), sizeof(ack));
	assert_non_null(d);
	assert_int_equal(frame_decoder_feed(d, data, sizeof(data)), sizeof(data));
	assert_int_equal(frame_decoder_next(d, &got, &payload), 1);
	assert_int_equal(got.type, FRAME_DATA);
	assert_int_equal(got.flags, FRAME_F_ACKREQ);
	assert_int_equal(got.session, 0x1234);
	assert_int_equal(got.seq, 5);
	assert_int_equal(got.ack, 3);
	assert_true(got.sack == 0x80000001u);
	assert_int_equal(got.len, 5);
	assert_memory_equal(payload, "hello", 5);
	printf("checked: the golden DATA frame decodes to its fields\n");
	frame_decoder_free(d);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_roundtrip),
		cmocka_unit_test(test_encode_errors),
		cmocka_unit_test(test_garbage_and_corruption),
		cmocka_unit_test(test_damaged_count),
		cmocka_unit_test(test_bounded_on_noise),
		cmocka_unit_test(test_stalled_partial_frame),
		cmocka_unit_test(test_golden_bytes),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
