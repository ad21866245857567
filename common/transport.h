/* transport.h - the byte-stream seam below the link: one small struct of
 * callbacks, implemented by a raw tty (transport_tty.c), a plain fd pair
 * (transport_fd.c, for tests: socketpair/pipe/pty master), and later a libusb
 * host transport and a FunctionFS station transport.
 *
 * CONTRACT for implementers (the link relies on exactly this):
 * - read(t, buf, cap, timeout_ms): waits at most timeout_ms (0: do not wait,
 *   -1: forever) for at least one byte; returns the number of bytes read
 *   (1..cap), 0 if the time ran out, -EPIPE if the stream ended (EOF,
 *   hangup, the peer closed it: reopen may help), -ENODEV if the device
 *   itself is gone (unplugged: the USB device left, the tty node vanished or
 *   now names another device; reopen may find it again), another negative
 *   errno on error. Must not return -EINTR or -EAGAIN (retry or report 0).
 * - write(t, buf, n, timeout_ms): writes 1..n bytes, waiting at most
 *   timeout_ms for room; returns the count, 0 if no room in time, -EPIPE if
 *   the stream ended, -ENODEV if the device is gone, another negative errno. Short writes are normal; the
 *   link never assumes a write is atomic or message-aligned.
 * - fd(t): a file descriptor that poll() reports POLLIN when read would not
 *   block and POLLOUT when write would not block, or -1 if there is none
 *   (the link then calls read with short timeouts). Valid until the next
 *   reopen/close.
 * - reopen(t, eb): optional (NULL if impossible). Closes the current
 *   connection and opens it again (same device path, new pty, USB device
 *   re-enumerated); returns 0 or a negative errno (-ENOENT while the device
 *   is absent: the link retries with back-off). Discards buffered bytes.
 * - close(t): releases everything, including t itself. NULL t is accepted
 *   by transport_close().
 * - name: for logs, e.g. "tty:/dev/ttyACM0@115200", "fd:socketpair".
 * - bytes_per_sec: the line's rate if known (tty: baud/10), 0 if fast or
 *   unknown; the link caps frame sizes so one frame takes <= 50 ms.
 * Thread context: all callbacks of one transport are called from one thread
 * (the link's I/O thread), never concurrently. Framing, integrity and
 * retransmission are the link's job: a transport just moves bytes and may
 * lose, corrupt or duplicate them.
 */
#ifndef COMMON_TRANSPORT_H
#define COMMON_TRANSPORT_H

#include <stddef.h>
#include <stdint.h>
#include <sys/types.h>

#include "common/errbuf.h"

#define TRANSPORT_NAME_MAX 96

struct transport {
	ssize_t (*read)(struct transport *t, void *buf, size_t cap, int timeout_ms);
	ssize_t (*write)(struct transport *t, const void *buf, size_t n, int timeout_ms);
	int (*fd)(struct transport *t);
	int (*reopen)(struct transport *t, struct errbuf *eb);	/* optional */
	void (*close)(struct transport *t);
	char name[TRANSPORT_NAME_MAX];
	uint32_t bytes_per_sec;
	void *priv;				/* the implementation's state */
};

static inline const char *transport_name(const struct transport *t)
{
	return t ? t->name : "(none)";
}
void transport_close(struct transport *t);
/* What a transport error means, for logs and messages: -EPIPE "the line
 * was closed or hung up (end of stream)", -ENODEV "device gone
 * (unplugged)", otherwise strerror. */
const char *transport_strerror(int err);
/* Writes all n bytes, waiting at most timeout_ms in total; returns 0,
 * -ETIMEDOUT or the transport's error. */
int transport_write_all(struct transport *t, const void *buf, size_t n, int timeout_ms);

/* A plain descriptor stream (socketpair, pipe pair, pty master). Takes
 * ownership of rfd and wfd (which may be equal) and sets them O_NONBLOCK.
 * No reopen. Sockets are written with MSG_NOSIGNAL; with a pipe the
 * application must ignore SIGPIPE. Returns NULL and errno on failure (the
 * fds are then closed). */
struct transport *transport_fd_new(int rfd, int wfd, const char *name);

/* A raw tty (termios raw mode, 8N1, no flow control, CLOCAL|CREAD) at
 * `baud` bits per second: standard rates through cfsetspeed, others through
 * TCSETS2/BOTHER (tty_baud.c). reopen opens the same path again (it may be
 * a symlink that now points to another device). The line is held
 * exclusively: a POSIX write lock on the tty for as long as it is open
 * (errno EBUSY, eb "PATH: port in use by PID N" for a second opener) and
 * TIOCEXCL (cleared again on close). Returns NULL + errno, eb says what
 * failed (path, rate, in use). */
struct transport *transport_tty_open(const char *path, uint32_t baud, struct errbuf *eb);

/* Sets a raw termios on fd at baud (used by transport_tty_open; exposed for
 * tests). Returns 0 or a negative errno; eb names the problem. */
int transport_tty_configure(int fd, uint32_t baud, struct errbuf *eb);

/* tty_baud.c: sets any rate with TCSETS2/BOTHER (kept in its own file
 * because <asm/termbits.h> conflicts with <termios.h>); reads the actual
 * rate back into *actual if not NULL. Returns 0 or a negative errno. */
int tty_baud_set_custom(int fd, uint32_t baud, uint32_t *actual);

#endif
