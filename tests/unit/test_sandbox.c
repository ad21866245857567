/* test_sandbox.c - the decoder sandbox: each way a child can end becomes its outcome, fds are closed, calls outside the allow-list are stopped. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/syscall.h>
#include <unistd.h>
#include <cmocka.h>

#include "common/sandbox.h"

static int fn_hello(void *arg, int in_fd, int out_fd)
{
	char buf[64];
	ssize_t n = read(in_fd, buf, sizeof(buf));

	(void)arg;
	return n > 0 ? sandbox_write_all(out_fd, buf, (size_t)n) : 1;
}

static int fn_segv(void *arg, int in_fd, int out_fd)
{
	(void)in_fd;
	(void)out_fd;
	return *(volatile int *)arg;	/* arg is NULL */
}

static int fn_abort(void *arg, int in_fd, int out_fd)
{
	(void)arg, (void)in_fd, (void)out_fd;
	abort();
}

static int fn_spin(void *arg, int in_fd, int out_fd)
{
	(void)arg, (void)in_fd, (void)out_fd;
	for (volatile unsigned long i = 0;; i++)
		;
	return 0;
}

static int fn_socket(void *arg, int in_fd, int out_fd)
{
	(void)arg, (void)in_fd, (void)out_fd;
	return socket(AF_INET, SOCK_STREAM, 0) >= 0 ? 0 : 2;
}

static int fn_open_write(void *arg, int in_fd, int out_fd)
{
	(void)in_fd, (void)out_fd;
	return open((const char *)arg, O_WRONLY | O_CREAT, 0600) >= 0 ? 0 : 2;
}

/* Writes one byte per fd 0..63 that is open. */
static int fn_list_fds(void *arg, int in_fd, int out_fd)
{
	uint8_t open_fds[64];
	size_t n = 0;

	(void)arg, (void)in_fd;
	for (int fd = 0; fd < 64; fd++)
		if (fcntl(fd, F_GETFD) != -1)
			open_fds[n++] = (uint8_t)fd;
	return sandbox_write_all(out_fd, open_fds, n);
}

static int fn_flood(void *arg, int in_fd, int out_fd)
{
	static uint8_t block[65536];

	(void)arg, (void)in_fd;
	for (;;)
		if (sandbox_write_all(out_fd, block, sizeof(block)))
			return 1;
}

static enum sandbox_outcome run(sandbox_fn fn, void *arg, int in_fd, size_t max, uint8_t **out,
				size_t *len, int *status)
{
	return sandbox_run(fn, arg, in_fd, NULL, max, out, len, status);
}

static void test_ok_and_fds(void **state)
{
	char path[] = "/tmp/test_sandbox.XXXXXX";
	int fd = mkstemp(path), extra = open("/dev/null", O_RDONLY), status;
	uint8_t *out;
	size_t len;

	(void)state;
	assert_true(fd >= 0 && extra >= 0);
	assert_int_equal(write(fd, "hello", 5), 5);
	lseek(fd, 0, SEEK_SET);
	assert_int_equal(run(fn_hello, NULL, fd, 100, &out, &len, &status), SANDBOX_OK);
	assert_int_equal(len, 5);
	assert_memory_equal(out, "hello", 5);
	free(out);
	printf("checked: the child reads its input fd and its 5 bytes come back\n");

	assert_int_equal(run(fn_list_fds, NULL, fd, 100, &out, &len, &status), SANDBOX_OK);
	assert_int_equal(len, 2);	/* the input and the pipe, nothing else (not 0-2, not extra) */
	assert_true(out[0] == fd || out[1] == fd);
	assert_true(out[0] != extra && out[1] != extra);
	printf("checked: open in the child: fds %d and %d only (input %d; parent also had 0-2 and %d)\n",
	       out[0], out[1], fd, extra);
	free(out);
	close(extra);
	close(fd);
	unlink(path);
}

static void test_crash_abort_syscall(void **state)
{
	uint8_t *out;
	size_t len;
	int status;
	enum sandbox_outcome o;

	(void)state;
	o = run(fn_segv, NULL, -1, 100, &out, &len, &status);
	assert_int_equal(o, SANDBOX_CRASHED);
	assert_null(out);
	printf("checked: NULL dereference in the child -> \"%s\" (status %d), caller alive\n",
	       sandbox_outcome_str(o), status);
	o = run(fn_abort, NULL, -1, 100, &out, &len, &status);
	assert_int_equal(o, SANDBOX_ABORTED);
	printf("checked: abort() -> \"%s\"\n", sandbox_outcome_str(o));
	o = run(fn_socket, NULL, -1, 100, &out, &len, &status);
	assert_int_equal(o, SANDBOX_SYSCALL);
	assert_int_equal(status, SYS_socket);
	printf("checked: socket() -> \"%s\", call number %d = SYS_socket\n", sandbox_outcome_str(o),
	       status);
	o = run(fn_open_write, "/tmp/test_sandbox_must_not_exist", -1, 100, &out, &len, &status);
	assert_int_equal(o, SANDBOX_SYSCALL);
	assert_int_equal(access("/tmp/test_sandbox_must_not_exist", F_OK), -1);
	printf("checked: open(O_WRONLY|O_CREAT) -> \"%s\" (number %d), no file created\n",
	       sandbox_outcome_str(o), status);
}

static void test_timeout_and_size(void **state)
{
	uint8_t *out;
	size_t len;
	int status;
	enum sandbox_outcome o;

	(void)state;
	setenv(SANDBOX_TIMEOUT_ENV, "0.5", 1);
	o = run(fn_spin, NULL, -1, 100, &out, &len, &status);
	unsetenv(SANDBOX_TIMEOUT_ENV);
	assert_int_equal(o, SANDBOX_TIMEOUT);
	printf("checked: an endless loop with %s=0.5 -> \"%s\"\n", SANDBOX_TIMEOUT_ENV,
	       sandbox_outcome_str(o));
	o = run(fn_flood, NULL, -1, 1 << 20, &out, &len, &status);
	assert_int_equal(o, SANDBOX_TOO_BIG);
	assert_null(out);
	printf("checked: a child writing without end past a 1 MiB bound -> \"%s\"\n",
	       sandbox_outcome_str(o));
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_ok_and_fds),
		cmocka_unit_test(test_crash_abort_syscall),
		cmocka_unit_test(test_timeout_and_size),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
