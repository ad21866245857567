/* test_noise_interop.c - our Noise XX and KK against an independent
 * implementation (python3-dissononce, tests/support/noise_peer.py) over a
 * socketpair, in both roles: handshake payloads, the handshake hash, the
 * static keys each side learns, and transport messages up to the 65535-byte
 * limit in both directions; and a peer that expects another key refuses us. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <errno.h>
#include <signal.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>
#include <cmocka.h>

#include "common/noise.h"

#define PY   "/usr/bin/python3"
#define PEER "tests/support/noise_peer.py"

static int have_peer(void **state)
{
	(void)state;
	signal(SIGPIPE, SIG_IGN);
	if (access(PY, X_OK) || access(PEER, R_OK) ||
	    system(PY " -c 'import dissononce' 2>/dev/null") != 0) {
		printf("skip: the independent Noise peer needs " PY " with python3-dissononce "
		       "(make deps) and " PEER " (run from the repository root)\n");
		return 0;
	}
	return 1;
}

static void hex(const uint8_t *b, size_t n, char *out)
{
	for (size_t i = 0; i < n; i++)
		sprintf(out + 2 * i, "%02x", b[i]);
}

static int write_all(int fd, const uint8_t *b, size_t n)
{
	while (n) {
		ssize_t k = write(fd, b, n);

		if (k <= 0)
			return -1;
		b += k;
		n -= (size_t)k;
	}
	return 0;
}

static int read_all(int fd, uint8_t *b, size_t n)
{
	while (n) {
		ssize_t k = read(fd, b, n);

		if (k <= 0)
			return -1;
		b += k;
		n -= (size_t)k;
	}
	return 0;
}

static int send_msg(int fd, const uint8_t *b, size_t n)
{
	uint8_t hdr[2] = {(uint8_t)(n >> 8), (uint8_t)n};

	return write_all(fd, hdr, 2) || write_all(fd, b, n) ? -1 : 0;
}

static ssize_t recv_msg(int fd, uint8_t *b)
{
	uint8_t hdr[2];
	size_t n;

	if (read_all(fd, hdr, 2))
		return -1;
	n = (size_t)hdr[0] << 8 | hdr[1];
	return read_all(fd, b, n) ? -1 : (ssize_t)n;
}

/* Starts the peer on one end of a socketpair; returns our end. */
static int start_peer(pid_t *pid, enum noise_pattern pat, int peer_initiates,
		      const struct noise_keypair *peer_s, const uint8_t *peer_rs,
		      const char *prologue_hex, int quiet)
{
	char priv[65], rs[65];
	int sv[2];

	assert_int_equal(socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv), 0);
	hex(peer_s->priv, 32, priv);
	if (peer_rs)
		hex(peer_rs, 32, rs);
	*pid = fork();
	assert_true(*pid >= 0);
	if (*pid == 0) {
		dup2(sv[1], 0);
		dup2(sv[1], 1);
		if (quiet)	/* its expected traceback would only confuse the log */
			freopen("/dev/null", "w", stderr);
		execl(PY, PY, PEER, pat == NOISE_XX ? "XX" : "KK",
		      peer_initiates ? "initiator" : "responder", priv, prologue_hex,
		      peer_rs ? rs : (char *)NULL, (char *)NULL);
		_exit(127);
	}
	close(sv[1]);
	return sv[0];
}

static int peer_status(pid_t pid)
{
	int st;

	assert_int_equal(waitpid(pid, &st, 0), pid);
	return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}

/* One full session with us as `role`; returns transport bytes echoed. */
static size_t session(enum noise_pattern pat, enum noise_role role)
{
	static uint8_t msg[NOISE_MAX_MSG], pay[NOISE_MAX_MSG], big[NOISE_MAX_MSG];
	static const size_t sizes[] = {1, 1000, NOISE_MAX_MSG - NOISE_TAG_LEN};
	const char *prologue = "scanstation link v1";
	char prohex[64];
	struct noise_keypair ours, theirs;
	struct noise_handshake *hs;
	struct noise_cipher tx, rx;
	uint8_t h[NOISE_HASH_LEN], rs[NOISE_KEY_LEN];
	size_t len, n, echoed = 0;
	ssize_t got;
	pid_t pid;
	int fd, k = 0;

	hex((const uint8_t *)prologue, strlen(prologue), prohex);
	assert_int_equal(noise_keypair_generate(&ours), 0);
	assert_int_equal(noise_keypair_generate(&theirs), 0);
	fd = start_peer(&pid, pat, role == NOISE_RESPONDER, &theirs,
			pat == NOISE_KK ? ours.pub : NULL, prohex, 0);
	hs = noise_handshake_new(pat, role, (const uint8_t *)prologue, strlen(prologue), &ours,
				 pat == NOISE_KK ? theirs.pub : NULL);
	assert_non_null(hs);
	while (noise_handshake_next(hs) != NOISE_SPLIT) {
		char want[24];

		if (noise_handshake_next(hs) == NOISE_WRITE) {
			snprintf(want, sizeof(want), "c-hs-%d", k);
			assert_int_equal(noise_handshake_write(hs, (const uint8_t *)want, strlen(want),
							       msg, sizeof(msg), &len), 0);
			assert_int_equal(send_msg(fd, msg, len), 0);
		} else {
			got = recv_msg(fd, msg);
			assert_true(got >= 0);
			assert_int_equal(noise_handshake_read(hs, msg, (size_t)got, pay, sizeof(pay),
							      &n), 0);
			snprintf(want, sizeof(want), "py-hs-%d", k);
			assert_int_equal(n, strlen(want));
			assert_memory_equal(pay, want, n);
		}
		k++;
	}
	assert_int_equal(noise_handshake_remote_static(hs, rs), 0);
	assert_memory_equal(rs, theirs.pub, NOISE_KEY_LEN);
	assert_int_equal(noise_handshake_split(hs, &tx, &rx, h), 0);
	noise_handshake_free(hs);
	/* the peer's h and the static key it holds for us */
	got = recv_msg(fd, msg);
	assert_int_equal(got, 64 + NOISE_TAG_LEN);
	assert_int_equal(noise_cipher_decrypt(&rx, NULL, 0, msg, (size_t)got, pay, sizeof(pay), &n), 0);
	assert_memory_equal(pay, h, NOISE_HASH_LEN);
	assert_memory_equal(pay + 32, ours.pub, NOISE_KEY_LEN);
	for (size_t i = 0; i < sizeof(sizes) / sizeof(sizes[0]); i++) {
		for (size_t j = 0; j < sizes[i]; j++)
			big[j] = (uint8_t)(j * 31 + i);
		assert_int_equal(noise_cipher_encrypt(&tx, NULL, 0, big, sizes[i], msg, sizeof(msg),
						      &len), 0);
		assert_int_equal(send_msg(fd, msg, len), 0);
		got = recv_msg(fd, msg);
		assert_int_equal(got, (ssize_t)len);
		assert_int_equal(noise_cipher_decrypt(&rx, NULL, 0, msg, (size_t)got, pay,
						      sizeof(pay), &n), 0);
		assert_int_equal(n, sizes[i]);
		for (size_t j = 0; j < n; j++)
			assert_int_equal(pay[j], big[n - 1 - j]);
		echoed += n;
	}
	assert_int_equal(noise_cipher_encrypt(&tx, NULL, 0, NULL, 0, msg, sizeof(msg), &len), 0);
	assert_int_equal(send_msg(fd, msg, len), 0);
	close(fd);
	assert_int_equal(peer_status(pid), 0);
	noise_cipher_wipe(&tx);
	noise_cipher_wipe(&rx);
	return echoed;
}

static void test_interop_both_directions(void **state)
{
	size_t bytes = 0;

	if (!have_peer(state)) {
		skip();
		return;
	}
	for (int pat = NOISE_XX; pat <= NOISE_KK; pat++)
		for (int role = NOISE_INITIATOR; role <= NOISE_RESPONDER; role++)
			bytes += session(pat, role);
	printf("checked: XX and KK with dissononce, ours initiator and ours responder: "
	       "handshake payloads both ways, equal handshake hashes, each side holds the "
	       "other's static key, %zu transport bytes echoed (up to 65519-byte messages) "
	       "and the peer exits 0\n", bytes);
}

static void test_interop_peer_refuses_wrong_key(void **state)
{
	uint8_t msg[NOISE_MAX_MSG], pay[256];
	struct noise_keypair ours, theirs, other;
	struct noise_handshake *hs;
	size_t len, n;
	ssize_t got;
	pid_t pid;
	int fd, st;

	if (!have_peer(state)) {
		skip();
		return;
	}
	assert_int_equal(noise_keypair_generate(&ours), 0);
	assert_int_equal(noise_keypair_generate(&theirs), 0);
	assert_int_equal(noise_keypair_generate(&other), 0);
	/* the peer (KK responder) expects `other` as initiator, we are `ours` */
	fd = start_peer(&pid, NOISE_KK, 0, &theirs, other.pub, "", 1);
	hs = noise_handshake_new(NOISE_KK, NOISE_INITIATOR, NULL, 0, &ours, theirs.pub);
	assert_non_null(hs);
	assert_int_equal(noise_handshake_write(hs, (const uint8_t *)"c-hs-0", 6, msg, sizeof(msg),
					       &len), 0);
	assert_int_equal(send_msg(fd, msg, len), 0);
	got = recv_msg(fd, msg);
	assert_int_equal(got, -1);	/* no answer: the peer gave up */
	close(fd);
	st = peer_status(pid);
	assert_int_equal(st, 1);	/* a dissononce decryption error, not a usage error */
	noise_handshake_free(hs);
	/* and the reverse: we expect `other`, the peer initiates as `theirs` */
	fd = start_peer(&pid, NOISE_KK, 1, &theirs, ours.pub, "", 1);
	hs = noise_handshake_new(NOISE_KK, NOISE_RESPONDER, NULL, 0, &ours, other.pub);
	assert_non_null(hs);
	got = recv_msg(fd, msg);
	assert_true(got > 0);
	assert_int_equal(noise_handshake_read(hs, msg, (size_t)got, pay, sizeof(pay), &n), -EBADMSG);
	close(fd);
	peer_status(pid);
	noise_handshake_free(hs);
	printf("checked: a dissononce KK responder expecting another initiator key fails on our "
	       "message 0 (exit 1, no reply); we refuse a dissononce initiator whose key is not "
	       "the expected one (EBADMSG)\n");
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_interop_both_directions),
		cmocka_unit_test(test_interop_peer_refuses_wrong_key),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
