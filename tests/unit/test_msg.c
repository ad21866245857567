/* test_msg.c - the message codec expanded from the table: every message
 * round-trips, every truncation and bound is refused with a named field,
 * names, error codes, dispatch, the table hash and PROTOCOL.md agree. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "common/link.h"
#include "common/link_ack.h"
#include "common/msg.h"

static char strbuf[16][70000];	/* one per field: no message has more */

/* Deterministic field values; strings at their maximum length. */
#define FILL_U8(p, max, k)   (*(p) = (uint8_t)(k * 3 + 1))
#define FILL_U16(p, max, k)  (*(p) = (uint16_t)(k * 771 + 2))
#define FILL_U32(p, max, k)  (*(p) = (uint32_t)(k * 16777619u + 3))
#define FILL_U64(p, max, k)  (*(p) = (uint64_t)k * 0x9E3779B97F4A7C15ull + 4)
#define FILL_I32(p, max, k)  (*(p) = -(int32_t)(k * 1000 + 5))
#define FILL_I64(p, max, k)  (*(p) = -(int64_t)k * 1000000007ll - 6)
static void fill_str(const char **p, size_t max, int k)
{
	char *s = strbuf[k % 16];
	size_t n = max < 1000 ? max : 1000;

	for (size_t i = 0; i < n; i++)
		s[i] = (char)('a' + (i + (size_t)k) % 26);
	s[n] = 0;
	*p = s;
}

static void fill_blob(struct msg_blob *p, int k)
{
	uint8_t *b = (uint8_t *)strbuf[k % 16];

	for (int i = 0; i < 300; i++)
		b[i] = (uint8_t)(i ^ k);
	p->data = b;
	p->len = 300;
}
#define FILL_STR(p, max, k)  fill_str(p, max, k)
#define FILL_BLOB(p, max, k) fill_blob(p, k)

#define EQ_U8(a, b)   assert_int_equal(a, b)
#define EQ_U16(a, b)  assert_int_equal(a, b)
#define EQ_U32(a, b)  assert_int_equal(a, b)
#define EQ_U64(a, b)  assert_true((a) == (b))
#define EQ_I32(a, b)  assert_int_equal(a, b)
#define EQ_I64(a, b)  assert_true((a) == (b))
#define EQ_STR(a, b)  assert_string_equal(a, b)
#define EQ_BLOB(a, b) do { assert_int_equal((a).len, (b).len); assert_memory_equal((a).data, (b).data, (a).len); } while (0)

static void fill(struct msg *m)
{
	int k = 0;
	switch (m->type) {
#define FF(kind, field, max) FILL_##kind(&b->field, max, k); k++;
#define X(code, NAME, name, cls) case MSG_##NAME: { struct msg_##name *b = &m->u.name; (void)b; MSGF_##name(FF) break; }
	MSG_TABLE(X)
#undef X
#undef FF
	default: break;
	}
}

static void compare(const struct msg *a, const struct msg *b)
{
	assert_int_equal(a->type, b->type);
	assert_int_equal(a->req_id, b->req_id);
	switch (a->type) {
#define CF(kind, field, max) EQ_##kind(x->field, y->field);
#define X(code, NAME, name, cls) case MSG_##NAME: { const struct msg_##name *x = &a->u.name, *y = &b->u.name; \
	(void)x; (void)y; MSGF_##name(CF) break; }
	MSG_TABLE(X)
#undef X
#undef CF
	default: break;
	}
}

static const enum msg_type all_types[] = {
#define X(code, NAME, name, cls) MSG_##NAME,
	MSG_TABLE(X)
#undef X
};
#define NTYPES (sizeof(all_types) / sizeof(all_types[0]))

static void test_roundtrip_and_truncation(void **state)
{
	size_t truncations = 0;

	(void)state;
	for (size_t t = 0; t < NTYPES; t++) {
		struct msg m = { .type = all_types[t], .req_id = 1000 + (uint32_t)t }, d;
		struct errbuf eb = { { 0 } };
		uint8_t *buf;
		long n;

		fill(&m);
		n = msg_encode_alloc(&m, &buf, &eb);
		assert_true(n >= MSG_HDR_BYTES);
		assert_int_equal(msg_encoded_size(&m, NULL), n);
		assert_int_equal(msg_decode(buf, (size_t)n, &d, &eb), 0);
		compare(&m, &d);
		for (long cut = 0; cut < n; cut++) {
			struct errbuf e2 = { { 0 } };
			assert_int_equal(msg_decode(buf, (size_t)cut, &d, &e2), -EBADMSG);
			assert_true(e2.msg[0] != 0);
			truncations++;
		}
		/* a trailing byte is refused too */
		buf = realloc(buf, (size_t)n + 1);
		buf[n] = 0;
		assert_int_equal(msg_decode(buf, (size_t)n + 1, &d, &eb), -EBADMSG);
		assert_non_null(strstr(eb.msg, "trailing"));
		free(buf);
	}
	printf("checked: %zu message types round-trip field by field; %zu truncations and %zu trailing bytes refused\n",
	       NTYPES, truncations, NTYPES);
}

static void test_bounds(void **state)
{
	struct errbuf eb = { { 0 } };
	struct msg m = MSG_INIT(SCAN_META), d;
	char longid[100];
	uint8_t buf[256];

	(void)state;
	memset(longid, 'x', sizeof(longid) - 1);
	longid[sizeof(longid) - 1] = 0;
	m.u.scan_meta.scan_id = longid;
	assert_int_equal(msg_encoded_size(&m, &eb), -E2BIG);
	assert_non_null(strstr(eb.msg, "SCAN_META.scan_id"));
	printf("checked: encoder: \"%s\"\n", eb.msg);

	/* hand-made wire forms */
	const uint8_t unknown[] = { 0x7E, 1, 0, 0, 0 };
	assert_int_equal(msg_decode(unknown, sizeof(unknown), &d, &eb), -ENOMSG);
	assert_int_equal(d.type, 0x7E);
	assert_int_equal(d.req_id, 1);
	printf("checked: unknown type: \"%s\"\n", eb.msg);
	const uint8_t shorthdr[] = { MSG_OK, 1, 0 };
	assert_int_equal(msg_decode(shorthdr, sizeof(shorthdr), &d, &eb), -EBADMSG);
	const uint8_t nonul[] = { MSG_SCAN_META, 2, 0, 0, 0, 3, 0, 0, 0, 'a', 'b', 'c' };
	assert_int_equal(msg_decode(nonul, sizeof(nonul), &d, &eb), -EBADMSG);
	assert_non_null(strstr(eb.msg, "scan_id"));
	printf("checked: string without NUL: \"%s\"\n", eb.msg);
	const uint8_t inner[] = { MSG_SCAN_META, 2, 0, 0, 0, 3, 0, 0, 0, 'a', 0, 0 };
	assert_int_equal(msg_decode(inner, sizeof(inner), &d, &eb), -EBADMSG);
	const uint8_t zero[] = { MSG_SCAN_META, 2, 0, 0, 0, 0, 0, 0, 0 };
	assert_int_equal(msg_decode(zero, sizeof(zero), &d, &eb), -EBADMSG);
	const uint8_t huge[] = { MSG_SCAN_META, 2, 0, 0, 0, 0xFF, 0xFF, 0xFF, 0xFF, 'a', 0 };
	assert_int_equal(msg_decode(huge, sizeof(huge), &d, &eb), -EBADMSG);
	printf("checked: 4 GiB string length: \"%s\"\n", eb.msg);
	/* a blob length beyond its bound (PING pad max 65536) */
	memset(buf, 0, sizeof(buf));
	buf[0] = MSG_PING;
	buf[13] = 0x01; buf[14] = 0x00; buf[15] = 0x01;	/* 65537 */
	assert_int_equal(msg_decode(buf, 17, &d, &eb), -EBADMSG);
	assert_non_null(strstr(eb.msg, "PING.pad"));
	printf("checked: blob beyond bound: \"%s\"\n", eb.msg);
	/* an empty string and NULL both encode as "" */
	m.u.scan_meta.scan_id = NULL;
	long n = msg_encode(&m, buf, sizeof(buf), &eb);
	assert_true(n > 0);
	assert_int_equal(msg_decode(buf, (size_t)n, &d, &eb), 0);
	assert_string_equal(d.u.scan_meta.scan_id, "");
	assert_int_equal(msg_encode(&m, buf, 6, &eb), -ENOSPC);
}

static int calls;
static int on_scan_start(void *ctx, const struct msg *m, const struct msg_scan_start *b)
{
	(void)m;
	calls++;
	return b->range_deg == 360 && ctx == &calls ? 7 : -1;
}

static void test_names_errors_dispatch(void **state)
{
	struct msg_handlers h = { .scan_start = on_scan_start };
	struct msg m = MSG_INIT(SCAN_START);

	(void)state;
	assert_string_equal(msg_type_name(MSG_SCAN_DATA), "SCAN_DATA");
	assert_null(msg_type_name(0x7E));
	assert_int_equal(msg_type_class(MSG_SCAN_READ), MSG_CLASS_REQ);
	assert_int_equal(msg_type_class(MSG_EV_FAULT), MSG_CLASS_EVT);
	assert_int_equal(msg_type_class(MSG_HELLO), MSG_CLASS_CTL);
	assert_int_equal(msg_type_class(0x7E), -1);
	for (unsigned c = 1; c <= MSG_ERR_TOO_LARGE; c++) {
		assert_int_equal(msg_err_from_errno(msg_err_to_errno(c)), c);
		assert_string_not_equal(msg_err_name(c), "UNKNOWN");
	}
	assert_string_equal(msg_err_name(999), "UNKNOWN");
	assert_int_equal(msg_err_from_errno(-EXDEV), MSG_ERR_INTERNAL);
	m.u.scan_start.range_deg = 360;
	assert_int_equal(msg_dispatch(&h, &calls, &m), 7);
	assert_int_equal(calls, 1);
	m.type = MSG_HOME;
	assert_int_equal(msg_dispatch(&h, &calls, &m), -ENOSYS);
	{
		char d[200];
		m.type = MSG_SCAN_START;
		assert_int_equal(msg_describe(&m, d, sizeof(d)), 0);
		assert_non_null(strstr(d, "range_deg=360"));
		printf("checked: describe: %s\n", d);
	}
}

static void test_table_hash_and_document(void **state)
{
	uint64_t h = msg_table_hash();
	FILE *f = fopen("common/PROTOCOL.md", "r");
	char line[1024];
	size_t rows = 0;

	(void)state;
	assert_true(h != 0);
	assert_true(h == msg_table_hash());
	assert_non_null(strstr(msg_table_text(), "0x3A SCAN_DATA REP U64 offset 0"));
	printf("checked: table hash %016llx over %zu bytes of table text\n", (unsigned long long)h,
	       strlen(msg_table_text()));
	if (!f)	/* the tree's own file: missing is a failure, not a skip */
		fail_msg("cannot open common/PROTOCOL.md (run from the top of the tree)");
	while (fgets(line, sizeof(line), f)) {
		unsigned code;
		char name[64], cls[8];
		if (sscanf(line, "| 0x%x | %63s | %7s |", &code, name, cls) != 3)
			continue;
		assert_non_null(msg_type_name((enum msg_type)code));
		assert_string_equal(msg_type_name((enum msg_type)code), name);
		assert_string_equal(msg_class_name(msg_type_class((enum msg_type)code)), cls);
		rows++;
	}
	fclose(f);
	assert_int_equal(rows, NTYPES);
	printf("checked: PROTOCOL.md lists the same %zu messages, codes and classes as the table\n", rows);
}

/* A scan id one character over the limit (SCANMETA_ID_MAX - 1 = 47) is
 * refused by the encoder and by the decoder of every message that carries
 * one, never cut. The decoder's input is built by hand: a 47-character id
 * encoded, then its length field and text made one longer. */
static void test_scan_id_over_limit(void **state)
{
	static const enum msg_type types[] = { MSG_SCAN_META, MSG_SCAN_DELETE, MSG_SCAN_READ };
	char id47[48], id48[49];
	uint8_t buf[256], bad[257];
	struct errbuf eb = { "" };
	struct msg m, d;

	(void)state;
	memset(id47, 'x', 47);
	id47[47] = 0;
	memset(id48, 'y', 48);
	id48[48] = 0;
	for (size_t t = 0; t < sizeof(types) / sizeof(types[0]); t++) {
		const char **field;
		long n;

		memset(&m, 0, sizeof(m));
		m.type = types[t];
		m.req_id = 7;
		field = types[t] == MSG_SCAN_META ? &m.u.scan_meta.scan_id :
			types[t] == MSG_SCAN_DELETE ? &m.u.scan_delete.scan_id :
			&m.u.scan_read.scan_id;
		*field = id48;
		assert_int_equal(msg_encode(&m, buf, sizeof(buf), &eb), -E2BIG);
		assert_non_null(strstr(eb.msg, "48 characters, at most 47"));
		*field = id47;
		n = msg_encode(&m, buf, sizeof(buf), &eb);
		assert_true(n > 0);
		assert_int_equal(msg_decode(buf, (size_t)n, &d, &eb), 0);
		/* header: type u8, req_id u32, then the id: length u32 (with NUL) */
		assert_int_equal(buf[5], 48);
		memcpy(bad, buf, 9);
		bad[5] = 49;
		memcpy(bad + 9, id48, 48);
		memcpy(bad + 9 + 48, buf + 9 + 47, (size_t)n - 9 - 47);
		assert_int_equal(msg_decode(bad, (size_t)n + 1, &d, &eb), -EBADMSG);
		assert_non_null(strstr(eb.msg, "scan_id"));
		printf("checked: %s: 47-char id round trip; 48 refused by encoder and decoder: %s\n",
		       msg_type_name(types[t]), eb.msg);
	}
}

/* Golden bytes: written by hand from PROTOCOL.md's tables (little-endian
 * integers, str = u32 length including the NUL, then the bytes), not by
 * this codec; encoding must give exactly them, decoding them the fields. */
static void hexbytes(const char *hex, uint8_t *out, size_t *n)
{
	*n = 0;
	for (; hex[0] && hex[1]; hex += 2) {
		unsigned v;
		assert_int_equal(sscanf(hex, "%2x", &v), 1);
		out[(*n)++] = (uint8_t)v;
	}
}

static void golden(const struct msg *m, const char *hex, const char *what)
{
	uint8_t want[256], got[256];
	size_t n;
	long len;
	struct msg d;

	hexbytes(hex, want, &n);
	len = msg_encode(m, got, sizeof(got), NULL);
	printf("checked: %s encodes to the %zu bytes PROTOCOL.md gives (%ld)\n", what, n, len);
	assert_int_equal(len, (long)n);
	assert_memory_equal(got, want, n);
	assert_int_equal(msg_decode(want, n, &d, NULL), 0);
	assert_int_equal(d.type, m->type);
	assert_int_equal(d.req_id, m->req_id);
}

static void test_golden_bytes(void **state)
{
	struct msg r = MSG_INIT(SCAN_READ), e = MSG_INIT(ERROR), s = MSG_INIT(STATUS), d;
	uint8_t buf[256];
	size_t n;

	(void)state;
	/* 0x39, req 7, str "20261222-0001" (14 with NUL), file u8, offset u64,
	 * length u32, accept u8 */
	r.req_id = 7;
	r.u.scan_read.scan_id = "20261222-0001";
	r.u.scan_read.file = MSG_FILE_TEXTURE;
	r.u.scan_read.offset = 0x0102030405060708ull;
	r.u.scan_read.length = 4096;
	r.u.scan_read.accept = MSG_ACCEPT_ZSTD;
	golden(&r, "39" "07000000" "0e000000" "32303236313232322d3030303100" "00"
		   "0807060504030201" "00100000" "01", "SCAN_READ");
	hexbytes("39" "07000000" "0e000000" "32303236313232322d3030303100" "00"
		 "0807060504030201" "00100000" "01", buf, &n);
	assert_int_equal(msg_decode(buf, n, &d, NULL), 0);
	assert_string_equal(d.u.scan_read.scan_id, "20261222-0001");
	assert_true(d.u.scan_read.offset == 0x0102030405060708ull);
	assert_int_equal(d.u.scan_read.length, 4096);
	assert_int_equal(d.u.scan_read.accept, 1);
	/* 0x02, req 9, code u16 4 (NOT_FOUND), str "no such scan" */
	e.req_id = 9;
	e.u.error.code = MSG_ERR_NOT_FOUND;
	e.u.error.text = "no such scan";
	golden(&e, "02" "09000000" "0400" "0d000000" "6e6f2073756368207363616e00", "ERROR");
	/* 0x13, req 3: state 3, "READY", homed 1, flags 5, fault 0, "", angle
	 * -12345 mdeg (i32), progress 250 (u16), confirm 0, scan_id "" */
	s.req_id = 3;
	s.u.status.state = MSG_STATE_READY;
	s.u.status.state_name = "READY";
	s.u.status.homed = 1;
	s.u.status.flags = 5;
	s.u.status.fault_text = "";
	s.u.status.angle_mdeg = -12345;
	s.u.status.progress_permille = 250;
	s.u.status.scan_id = "";
	golden(&s, "13" "03000000" "03" "06000000" "524541445900" "01" "05000000" "0000"
		   "01000000" "00" "c7cfffff" "fa00" "00" "01000000" "00", "STATUS");
	hexbytes("13" "03000000" "03" "06000000" "524541445900" "01" "05000000" "0000"
		 "01000000" "00" "c7cfffff" "fa00" "00" "01000000" "00", buf, &n);
	assert_int_equal(msg_decode(buf, n, &d, NULL), 0);
	assert_int_equal(d.u.status.angle_mdeg, -12345);
	assert_string_equal(d.u.status.state_name, "READY");
	/* the same bytes with the string's NUL missing are refused */
	buf[15] = 'X';
	assert_int_not_equal(msg_decode(buf, n, &d, NULL), 0);
	printf("checked: decoded fields of the golden SCAN_READ and STATUS; a string "
	       "without its NUL refused\n");
}

/* The wide window's ACK blocks (PROTOCOL.md section 2, "Wide window"):
 * golden bytes written by hand from the table there. */
static void ack_golden(const unsigned *arrived, size_t na, unsigned base, unsigned span, const char *hex,
		       const char *what)
{
	uint8_t bits[LINK_WINDOW_WIDE / 8] = { 0 }, back[LINK_WINDOW_WIDE / 8], want[64], got[1100];
	size_t n, len;
	unsigned lo = 0, hi = 0;

	for (size_t i = 0; i < na; i++)
		bits[arrived[i] / 8] |= (uint8_t)(1u << (arrived[i] % 8));
	hexbytes(hex, want, &n);
	len = link_ack_encode(bits, base, span, got, sizeof(got));
	printf("checked: ACK block %s encodes to the %zu bytes PROTOCOL.md gives (%zu)\n", what, n, len);
	assert_int_equal(len, n);
	assert_memory_equal(got, want, n);
	memset(back, 0xEE, sizeof(back));
	assert_int_equal(link_ack_decode(want, n, back, LINK_WINDOW_WIDE - 1, &lo, &hi), 0);
	assert_int_equal(lo, base);
	assert_int_equal(hi, base + span);
	for (unsigned i = base; i < base + span; i++)
		assert_int_equal(back[i / 8] >> (i % 8) & 1, bits[i / 8] >> (i % 8) & 1);
}

static void test_ack_golden_bytes(void **state)
{
	static const unsigned a1[] = { 0, 1, 2, 4, 5, 6, 8, 9, 12, 13 };
	unsigned a2[99], a3[297], n2 = 0, n3 = 0, lo, hi;
	uint8_t buf[64], bits[LINK_WINDOW_WIDE / 8];
	size_t n;

	(void)state;
	for (unsigned i = 0; i < 100; i++)
		if (i != 40)
			a2[n2++] = i;
	for (unsigned i = 0; i < 300; i++)
		if (i != 5 && i != 6 && i != 200)
			a3[n3++] = i;
	/* dense: the bitmap is shortest (split 0, no holes), trailing zeros left out */
	ack_golden(a1, 10, 0, 8191, "0000" "ff1f" "0000" "0000" "77" "33", "dense (bitmap)");
	/* sparse: one hole listed, no bitmap */
	ack_golden(a2, n2, 0, 512, "0000" "0002" "6400" "0100" "28", "sparse (hole list)");
	/* hole distances minus 1 as LEB128: 5, 6 -> 0, 200 -> 193 = c1 01 */
	ack_golden(a3, n3, 0, 512, "0000" "0002" "2c01" "0300" "05" "00" "c101", "LEB128 hole distances");
	/* an empty window: nothing after the ack arrived */
	ack_golden(NULL, 0, 0, 8191, "0000" "ff1f" "0000" "0000", "empty");
	/* refused: short, a block past the window, holes out of order or past
	 * split, a bitmap bit past the block, a hole list cut short */
	static const char *bad[] = {
		"0000ff1f0000",			/* 6 bytes */
		"0000" "0020" "0000" "0000",	/* span 8192 > 8191 */
		"0000" "0000" "0000" "0000",	/* span 0 */
		"0000" "0002" "6400" "0100" "64",	/* hole 100 not below split 100 */
		"0000" "0002" "6400" "0200",	/* 2 holes, none given */
		"0000" "0200" "0000" "0000" "04",	/* bit 2 of a 2-frame block */
		"0000" "0002" "6400" "0100" "80",	/* LEB128 cut short */
	};
	for (size_t k = 0; k < sizeof(bad) / sizeof(bad[0]); k++) {
		hexbytes(bad[k], buf, &n);
		memset(bits, 0x5A, sizeof(bits));
		assert_int_equal(link_ack_decode(buf, n, bits, LINK_WINDOW_WIDE - 1, &lo, &hi), -EBADMSG);
		assert_int_equal(bits[0], 0x5A);	/* nothing changed */
	}
	printf("checked: %zu malformed ACK blocks refused, the bitmap untouched\n", sizeof(bad) / sizeof(bad[0]));
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_roundtrip_and_truncation),
		cmocka_unit_test(test_bounds),
		cmocka_unit_test(test_names_errors_dispatch),
		cmocka_unit_test(test_table_hash_and_document),
		cmocka_unit_test(test_scan_id_over_limit),
		cmocka_unit_test(test_golden_bytes),
		cmocka_unit_test(test_ack_golden_bytes),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
