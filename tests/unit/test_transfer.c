/* test_transfer.c - chunked download over a socketpair: raw and zstd,
 * SHA-256 verification, cancel and resume from the sidecar, hash mismatch,
 * unknown scan, the chunk server's bounds; over a paced pty relay, a slow
 * line where one 1 MiB chunk takes longer than the stall timeout, and the
 * metadata request asked again across a dead line. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <errno.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>
#include <cmocka.h>

#include "common/transfer.h"
#include "tests/support/pty_relay.h"

struct fx {
	char dir[64], src[128], dst[128];
	struct link *host, *station;
	struct tstation ts;
};

static int fx_setup(void **state)
{
	struct fx *f = calloc(1, sizeof(*f));
	int sv[2];
	struct errbuf eb = { { 0 } };
	struct link_config h = LINK_CONFIG_INIT(LINK_ROLE_HOST), s = LINK_CONFIG_INIT(LINK_ROLE_STATION);

	snprintf(f->dir, sizeof(f->dir), "/tmp/test_transfer_XXXXXX");
	if (!mkdtemp(f->dir))
		return -1;
	snprintf(f->src, sizeof(f->src), "%s/scan.ppm", f->dir);
	snprintf(f->dst, sizeof(f->dst), "%s/got.ppm", f->dir);
	if (tfile_make(f->src, 6 * 1024 * 1024 + 12345, 7, true) < 0)
		return -1;
	h.caps = s.caps = LINK_CAP_ZSTD;
	if (socketpair(AF_UNIX, SOCK_STREAM, 0, sv) < 0)
		return -1;
	f->station = link_open(transport_fd_new(sv[0], sv[0], "station"), &s, &eb);
	f->host = link_open(transport_fd_new(sv[1], sv[1], "host"), &h, &eb);
	if (!f->station || !f->host || tstation_start(&f->ts, f->station, "scan-1", f->src) < 0)
		return -1;
	if (link_wait_connected(f->host, 5000, &eb) < 0)
		return -1;
	*state = f;
	return 0;
}

static int fx_teardown(void **state)
{
	struct fx *f = *state;
	char cmd[128];

	tstation_stop(&f->ts);
	link_close(f->host);
	link_close(f->station);
	snprintf(cmd, sizeof(cmd), "rm -rf %s", f->dir);
	if (system(cmd) != 0)
		return -1;
	free(f);
	return 0;
}

static int cmp_files(const char *a, const char *b)
{
	uint8_t da[SHA256_BYTES], db[SHA256_BYTES];

	if (sha256_file(a, UINT64_MAX, da) < 0 || sha256_file(b, UINT64_MAX, db) < 0)
		return -1;
	return memcmp(da, db, SHA256_BYTES) ? 1 : 0;
}

static void test_download_raw_and_zstd(void **state)
{
	struct fx *f = *state;
	struct transfer_opts o = TRANSFER_OPTS_INIT;
	struct transfer_result r;
	struct errbuf eb = { { 0 } };

	for (int z = 0; z < 2; z++) {
		o.compress = z;
		o.chunk = z ? 1 << 20 : 300000;	/* odd size: last chunk is short */
		assert_int_equal(transfer_download(f->host, "scan-1", f->dst, &o, &r, &eb), 0);
		assert_int_equal(cmp_files(f->src, f->dst), 0);
		assert_string_equal(r.sha256, f->ts.sha);
		assert_true(r.bytes == f->ts.size);
		if (z)
			assert_true(r.wire_data_bytes < r.bytes);
		else
			assert_true(r.wire_data_bytes == r.bytes);
		printf("checked: %s download of %llu bytes in %u requests, %llu data bytes on the wire, sha %.16s...\n",
		       z ? "zstd" : "raw", (unsigned long long)r.bytes, r.requests,
		       (unsigned long long)r.wire_data_bytes, r.sha256);
		unlink(f->dst);
	}
}

static int cancel_at_half(const struct transfer_progress *p, void *ctx)
{
	(void)ctx;
	return p->done >= p->total / 2 ? 1 : 0;
}

static void test_cancel_and_resume(void **state)
{
	struct fx *f = *state;
	struct transfer_opts o = TRANSFER_OPTS_INIT;
	struct transfer_result r;
	struct errbuf eb = { { 0 } };
	char part[200], side[200];
	struct stat st;

	snprintf(part, sizeof(part), "%s.part", f->dst);
	snprintf(side, sizeof(side), "%s.part.json", f->dst);
	o.chunk = 256 * 1024;
	o.progress = cancel_at_half;
	assert_int_equal(transfer_download(f->host, "scan-1", f->dst, &o, &r, &eb), -ECANCELED);
	printf("checked: cancelled: \"%s\"\n", eb.msg);
	assert_int_equal(stat(part, &st), 0);
	assert_int_equal(stat(side, &st), 0);
	assert_int_not_equal(access(f->dst, F_OK), 0);
	o.progress = NULL;
	assert_int_equal(transfer_download(f->host, "scan-1", f->dst, &o, &r, &eb), 0);
	assert_true(r.resumed_from >= f->ts.size / 2 - o.chunk);
	assert_true(r.resumed_from < f->ts.size);
	assert_int_equal(cmp_files(f->src, f->dst), 0);
	assert_int_not_equal(access(part, F_OK), 0);
	assert_int_not_equal(access(side, F_OK), 0);
	printf("checked: resumed from %llu of %llu, file identical, .part and sidecar removed\n",
	       (unsigned long long)r.resumed_from, (unsigned long long)f->ts.size);

	/* Nothing is left to resume after a completed download: a fresh start. */
	assert_int_equal(transfer_download(f->host, "scan-1", f->dst, &o, &r, &eb), 0);
	assert_true(r.resumed_from == 0);
	unlink(f->dst);
}

static void test_hash_mismatch_and_errors(void **state)
{
	struct fx *f = *state;
	struct transfer_opts o = TRANSFER_OPTS_INIT;
	struct errbuf eb = { { 0 } };
	char keep[SHA256_HEX], part[200];

	snprintf(part, sizeof(part), "%s.part", f->dst);
	memcpy(keep, f->ts.sha, sizeof(keep));
	f->ts.sha[0] = f->ts.sha[0] == '0' ? '1' : '0';
	assert_int_equal(transfer_download(f->host, "scan-1", f->dst, &o, NULL, &eb), -EBADMSG);
	assert_non_null(strstr(eb.msg, "SHA-256"));
	assert_int_not_equal(access(f->dst, F_OK), 0);
	assert_int_not_equal(access(part, F_OK), 0);
	printf("checked: mismatch refused: \"%s\"\n", eb.msg);
	memcpy(f->ts.sha, keep, sizeof(keep));

	assert_int_equal(transfer_download(f->host, "nope", f->dst, &o, NULL, &eb), -ENOENT);
	assert_non_null(strstr(eb.msg, "NOT_FOUND"));
	printf("checked: unknown scan: \"%s\"\n", eb.msg);

	/* The chunk server: oversize read, read past the end. */
	struct msg rd = MSG_INIT(SCAN_READ), *rep;
	rd.u.scan_read.scan_id = "scan-1";
	rd.u.scan_read.length = MSG_READ_MAX + 1;
	assert_int_equal(link_call(f->host, &rd, MSG_SCAN_DATA, NULL, 5000, &eb), -EFBIG);
	printf("checked: oversize read: \"%s\"\n", eb.msg);
	rd.u.scan_read.length = 100;
	rd.u.scan_read.offset = f->ts.size - 10;
	assert_int_equal(link_call(f->host, &rd, MSG_SCAN_DATA, &rep, 5000, &eb), 0);
	assert_int_equal(rep->u.scan_data.length, 10);
	assert_true(rep->u.scan_data.total == f->ts.size);
	msg_free(rep);
	rd.u.scan_read.offset = f->ts.size + 10;
	assert_int_equal(link_call(f->host, &rd, MSG_SCAN_DATA, &rep, 5000, &eb), 0);
	assert_int_equal(rep->u.scan_data.length, 0);
	msg_free(rep);
	printf("checked: short read at the end (10 bytes) and empty read past it\n");
}

struct slow_watch {
	double max_chunk_s;	/* largest chunk / measured line rate */
	double max_stalled_s;
	uint32_t max_chunk;
};

static int slow_progress(const struct transfer_progress *p, void *ctx)
{
	struct slow_watch *w = ctx;

	if (p->line_rate_bps > 0 && p->chunk / p->line_rate_bps > w->max_chunk_s)
		w->max_chunk_s = p->chunk / p->line_rate_bps;
	if (p->stalled_s > w->max_stalled_s)
		w->max_stalled_s = p->stalled_s;
	if (p->chunk > w->max_chunk)
		w->max_chunk = p->chunk;
	return 0;
}

/* 100 kB/s each way: a 1 MiB chunk needs 10 s, the stall timeout is 3 s.
 * With a fixed per-reply timeout nothing would ever be stored; the
 * download must finish without a single retry, in chunks of <= 2 s. */
static void test_slow_line(void **state)
{
	struct relay_opts ro = { .rate_bps = 100000 };
	struct link_config h = LINK_CONFIG_INIT(LINK_ROLE_HOST), s = LINK_CONFIG_INIT(LINK_ROLE_STATION);
	struct transfer_opts o = TRANSFER_OPTS_INIT;
	struct transfer_result r;
	struct errbuf eb = { { 0 } };
	struct slow_watch w = { 0 };
	char dir[64] = "/tmp/test_transfer_slow_XXXXXX", src[128], dst[128], cmd[128];
	struct tstation ts;
	struct relay *rel;
	struct link *hl, *sl;

	(void)state;
	assert_non_null(mkdtemp(dir));
	snprintf(src, sizeof(src), "%s/scan.ppm", dir);
	snprintf(dst, sizeof(dst), "%s/got.ppm", dir);
	assert_int_equal(tfile_make(src, 400000, 9, false), 0);
	rel = relay_new(dir, &ro, &eb);
	assert_non_null(rel);
	sl = link_open(transport_tty_open(relay_path(rel, 0), 1000000, &eb), &s, &eb);
	hl = link_open(transport_tty_open(relay_path(rel, 1), 1000000, &eb), &h, &eb);
	assert_non_null(sl);
	assert_non_null(hl);
	assert_int_equal(tstation_start(&ts, sl, "scan-1", src), 0);
	assert_int_equal(link_wait_connected(hl, 10000, &eb), 0);
	o.compress = false;
	o.chunk = 1 << 20;
	o.stall_timeout_ms = 3000;
	o.progress = slow_progress;
	o.ctx = &w;
	if (transfer_download(hl, "scan-1", dst, &o, &r, &eb) < 0)
		fail_msg("slow download failed: %s", eb.msg);
	assert_string_equal(r.sha256, ts.sha);
	assert_int_equal(r.reconnects, 0);
	assert_true(w.max_chunk_s > 0 && w.max_chunk_s <= 2.0);
	assert_true(w.max_chunk < 1u << 20);
	assert_true(w.max_stalled_s < 3.0);
	printf("checked: 400000 bytes at 100 kB/s in %.1f s, 0 retries, %u requests, largest chunk %u bytes "
	       "(%.2f s of the line), longest wait for a byte %.2f s (stall timeout 3 s)\n", r.seconds,
	       r.requests, w.max_chunk, w.max_chunk_s, w.max_stalled_s);
	tstation_stop(&ts);
	link_close(hl);
	link_close(sl);
	relay_free(rel);
	snprintf(cmd, sizeof(cmd), "rm -rf %s", dir);
	assert_int_equal(system(cmd), 0);
}

struct unpause {
	struct relay *rel;
	int after_ms;
};

static void *unpause_later(void *arg)
{
	struct unpause *u = arg;

	usleep((useconds_t)u->after_ms * 1000);
	relay_set_paused(u->rel, false);
	return NULL;
}

/* The line goes dead just before SCAN_META and stays dead past the
 * session's 1 s dead time: transfer_call waits for the new session and
 * asks again instead of failing (the first request of a download). */
static void test_meta_across_cut(void **state)
{
	struct relay_opts ro = { 0 };
	struct link_config h = LINK_CONFIG_INIT(LINK_ROLE_HOST), s = LINK_CONFIG_INIT(LINK_ROLE_STATION);
	struct transfer_opts o = TRANSFER_OPTS_INIT;
	struct msg req = MSG_INIT(SCAN_META), *rep = NULL;
	struct errbuf eb = { { 0 } };
	char dir[64] = "/tmp/test_transfer_cut_XXXXXX", src[128], cmd[128];
	struct unpause u;
	struct tstation ts;
	struct relay *rel;
	struct link *hl, *sl;
	uint64_t sessions;
	pthread_t thr;

	(void)state;
	assert_non_null(mkdtemp(dir));
	snprintf(src, sizeof(src), "%s/scan.ppm", dir);
	assert_int_equal(tfile_make(src, 100000, 3, false), 0);
	rel = relay_new(dir, &ro, &eb);
	assert_non_null(rel);
	h.dead_ms = s.dead_ms = 1000;
	sl = link_open(transport_tty_open(relay_path(rel, 0), 3000000, &eb), &s, &eb);
	hl = link_open(transport_tty_open(relay_path(rel, 1), 3000000, &eb), &h, &eb);
	assert_non_null(sl);
	assert_non_null(hl);
	assert_int_equal(tstation_start(&ts, sl, "scan-1", src), 0);
	assert_int_equal(link_wait_connected(hl, 10000, &eb), 0);
	sessions = link_session_count(hl);
	relay_set_paused(rel, true);
	u = (struct unpause){ .rel = rel, .after_ms = 2500 };
	assert_int_equal(pthread_create(&thr, NULL, unpause_later, &u), 0);
	o.stall_timeout_ms = 1000;
	req.u.scan_meta.scan_id = "scan-1";
	if (transfer_call(hl, &req, MSG_SCAN_META_REPLY, &rep, &o, &eb) < 0)
		fail_msg("SCAN_META across the cut failed: %s", eb.msg);
	pthread_join(thr, NULL);
	assert_true(rep->u.scan_meta_reply.texture_bytes == 100000);
	assert_string_equal(rep->u.scan_meta_reply.texture_sha256, ts.sha);
	assert_true(link_session_count(hl) > sessions);
	printf("checked: SCAN_META asked across a 2.5 s dead line: answered after %llu new session(s), "
	       "%llu bytes, sha %.16s...\n", (unsigned long long)(link_session_count(hl) - sessions),
	       (unsigned long long)rep->u.scan_meta_reply.texture_bytes, rep->u.scan_meta_reply.texture_sha256);
	msg_free(rep);
	tstation_stop(&ts);
	link_close(hl);
	link_close(sl);
	relay_free(rel);
	snprintf(cmd, sizeof(cmd), "rm -rf %s", dir);
	assert_int_equal(system(cmd), 0);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test_setup_teardown(test_download_raw_and_zstd, fx_setup, fx_teardown),
		cmocka_unit_test_setup_teardown(test_cancel_and_resume, fx_setup, fx_teardown),
		cmocka_unit_test_setup_teardown(test_hash_mismatch_and_errors, fx_setup, fx_teardown),
		cmocka_unit_test(test_slow_line),
		cmocka_unit_test(test_meta_across_cut),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
