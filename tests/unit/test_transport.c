/* test_transport.c - the fd and tty transports: data both ways, timeouts,
 * hangup as -EPIPE, raw tty at standard and custom rates, reopen, errors. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <errno.h>
#include <fcntl.h>
#include <pty.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>
#include <cmocka.h>

#include "common/transport.h"

static double now_ms(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec * 1e3 + ts.tv_nsec / 1e6;
}

static void test_fd_stream(void **state)
{
	int sv[2];
	struct transport *a, *b;
	char buf[64];
	double t0, waited;

	(void)state;
	assert_int_equal(socketpair(AF_UNIX, SOCK_STREAM, 0, sv), 0);
	a = transport_fd_new(sv[0], sv[0], "a");
	b = transport_fd_new(sv[1], sv[1], "b");
	assert_non_null(a);
	assert_non_null(b);
	assert_string_equal(transport_name(a), "fd:a");
	assert_int_equal(a->fd(a), sv[0]);
	assert_int_equal(transport_write_all(a, "hello", 5, 1000), 0);
	assert_int_equal(b->read(b, buf, sizeof(buf), 1000), 5);
	assert_memory_equal(buf, "hello", 5);
	assert_int_equal(b->read(b, buf, sizeof(buf), 0), 0);
	t0 = now_ms();
	assert_int_equal(b->read(b, buf, sizeof(buf), 50), 0);
	waited = now_ms() - t0;
	assert_true(waited >= 45);
	printf("checked: fd data both ways, empty read waited %.0f ms for a 50 ms timeout\n", waited);
	transport_close(a);
	assert_int_equal(b->read(b, buf, sizeof(buf), 1000), -EPIPE);
	assert_int_equal(b->write(b, "x", 1, 100), -EPIPE);
	printf("checked: closed peer -> read and write -EPIPE (no SIGPIPE)\n");
	transport_close(b);
	transport_close(NULL);
}

static void test_tty(void **state)
{
	int m, s;
	char name[64], buf[64];
	struct errbuf eb = { { 0 } };
	struct transport *t;
	struct termios tio;
	uint32_t actual = 0;

	(void)state;
	assert_int_equal(openpty(&m, &s, name, NULL, NULL), 0);
	t = transport_tty_open(name, 115200, &eb);
	assert_non_null(t);
	assert_int_equal(tcgetattr(s, &tio), 0);
	assert_int_equal(cfgetospeed(&tio), B115200);
	assert_int_equal(tio.c_lflag & (ICANON | ECHO), 0);
	assert_int_equal(t->bytes_per_sec, 11520);
	/* raw: bytes that a cooked tty would eat pass unchanged */
	const char raw[] = { 0x03, 0x04, 0x11, 0x13, '\r', '\n', 0x7F, 0 };
	assert_int_equal(write(m, raw, sizeof(raw)), sizeof(raw));
	size_t got = 0;
	while (got < sizeof(raw)) {
		ssize_t k = t->read(t, buf + got, sizeof(buf) - got, 1000);
		assert_true(k > 0);
		got += (size_t)k;
	}
	assert_memory_equal(buf, raw, sizeof(raw));
	assert_int_equal(transport_write_all(t, "pong", 4, 1000), 0);
	assert_int_equal(read(m, buf, sizeof(buf)), 4);
	printf("checked: %s raw at 115200: control bytes pass both ways\n", transport_name(t));
	/* reopen the same path */
	assert_int_equal(t->reopen(t, &eb), 0);
	assert_int_equal(write(m, "again", 5), 5);
	assert_int_equal(t->read(t, buf, sizeof(buf), 1000), 5);
	/* the master goes away: the pty (its node) is gone, an unplug */
	close(m);
	assert_int_equal(t->read(t, buf, sizeof(buf), 1000), -ENODEV);
	assert_string_equal(transport_strerror(-ENODEV), "device gone (unplugged)");
	printf("checked: pty master closed -> read -ENODEV \"%s\"\n", transport_strerror(-ENODEV));
	transport_close(t);
	close(s);

	/* through a symlink (a udev name): the symlink now names another
	 * device (re-enumerated) -> gone */
	{
		char link_path[] = "/tmp/test_transport_XXXXXX", lnk[64];
		int m2, s2;

		assert_non_null(mkdtemp(link_path));
		snprintf(lnk, sizeof(lnk), "%s/tty", link_path);
		assert_int_equal(openpty(&m, &s, name, NULL, NULL), 0);
		assert_int_equal(symlink(name, lnk), 0);
		t = transport_tty_open(lnk, 115200, &eb);
		assert_non_null(t);
		assert_int_equal(openpty(&m2, &s2, name, NULL, NULL), 0);
		unlink(lnk);
		assert_int_equal(symlink(name, lnk), 0);	/* re-enumerated elsewhere */
		close(m);
		assert_int_equal(t->read(t, buf, sizeof(buf), 1000), -ENODEV);
		assert_int_equal(t->reopen(t, &eb), 0);	/* found again at the name */
		assert_int_equal(write(m2, "hi", 2), 2);
		assert_int_equal(t->read(t, buf, sizeof(buf), 1000), 2);
		printf("checked: symlink repointed + old pty closed -> -ENODEV, reopen reaches the new one\n");
		transport_close(t);
		close(s);
		close(m2);
		close(s2);
		unlink(lnk);
		rmdir(link_path);
	}

	/* a custom rate through TCSETS2/BOTHER */
	assert_int_equal(openpty(&m, &s, name, NULL, NULL), 0);
	t = transport_tty_open(name, 250000, &eb);
	assert_non_null(t);
	assert_int_equal(tty_baud_set_custom(s, 250000, &actual), 0);
	assert_int_equal(actual, 250000);
	printf("checked: custom rate 250000 set and read back as %u\n", actual);
	transport_close(t);
	close(m);
	close(s);
}

static void test_tty_errors(void **state)
{
	struct errbuf eb = { { 0 } };

	(void)state;
	assert_null(transport_tty_open("/nonexistent/ttyX", 115200, &eb));
	assert_int_equal(errno, ENOENT);
	assert_non_null(strstr(eb.msg, "/nonexistent/ttyX"));
	printf("checked: \"%s\"\n", eb.msg);
	assert_null(transport_tty_open("/dev/null", 115200, &eb));
	assert_int_equal(errno, ENOTTY);
	assert_non_null(strstr(eb.msg, "not a tty"));
	printf("checked: \"%s\"\n", eb.msg);
	{
		int m, s;
		char name[64];
		assert_int_equal(openpty(&m, &s, name, NULL, NULL), 0);
		assert_null(transport_tty_open(name, 0, &eb));
		assert_non_null(strstr(eb.msg, "baud"));
		printf("checked: \"%s\"\n", eb.msg);
		close(m);
		close(s);
	}
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_fd_stream),
		cmocka_unit_test(test_tty),
		cmocka_unit_test(test_tty_errors),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
