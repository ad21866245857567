/* transport_tty.c - a transport over a raw tty (serial port, USB ACM, pty
 * slave): termios raw mode, standard or custom baud rates, reopen by path,
 * exclusive use (lock + TIOCEXCL: a second program gets "port in use by PID N"). */
#include <errno.h>
#include <stdbool.h>
#include <fcntl.h>
#include <sys/ioctl.h>
#include <sys/stat.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <unistd.h>

#include "common/transport.h"
#include "common/transport_fdio.h"

struct tty_priv {
	int fd;
	uint32_t baud;
	bool exclusive;		/* lock + TIOCEXCL (the host's end) */
	char path[256];
};

static const struct { uint32_t rate; speed_t code; } std_rates[] = {
	{ 1200, B1200 }, { 2400, B2400 }, { 4800, B4800 }, { 9600, B9600 },
	{ 19200, B19200 }, { 38400, B38400 }, { 57600, B57600 },
	{ 115200, B115200 }, { 230400, B230400 }, { 460800, B460800 },
	{ 500000, B500000 }, { 576000, B576000 }, { 921600, B921600 },
	{ 1000000, B1000000 }, { 1152000, B1152000 }, { 1500000, B1500000 },
	{ 2000000, B2000000 }, { 2500000, B2500000 }, { 3000000, B3000000 },
	{ 3500000, B3500000 }, { 4000000, B4000000 },
};

int transport_tty_configure(int fd, uint32_t baud, struct errbuf *eb)
{
	struct termios tio;
	speed_t code = 0;
	int rc;

	if (baud == 0)
		return errbuf_set(eb, -EINVAL, "baud rate 0");
	if (tcgetattr(fd, &tio) < 0)
		return errbuf_set(eb, -errno, "tcgetattr: %s", strerror(errno));
	cfmakeraw(&tio);
	tio.c_cflag |= CLOCAL | CREAD;
	tio.c_cflag &= ~(CSTOPB | CRTSCTS | PARENB);
	tio.c_iflag &= ~(IXON | IXOFF | IXANY);
	/* VMIN 1: an empty non-blocking read says EAGAIN, not 0 (EOF). */
	tio.c_cc[VMIN] = 1;
	tio.c_cc[VTIME] = 0;
	for (size_t i = 0; i < sizeof(std_rates) / sizeof(std_rates[0]); i++)
		if (std_rates[i].rate == baud)
			code = std_rates[i].code;
	if (code) {
		cfsetispeed(&tio, code);
		cfsetospeed(&tio, code);
	}
	if (tcsetattr(fd, TCSANOW, &tio) < 0)
		return errbuf_set(eb, -errno, "tcsetattr: %s", strerror(errno));
	if (!code) {
		uint32_t actual = 0;
		rc = tty_baud_set_custom(fd, baud, &actual);
		if (rc < 0)
			return errbuf_set(eb, rc, "custom baud rate %u: %s", baud, strerror(-rc));
	}
	tcflush(fd, TCIOFLUSH);
	return 0;
}

/* One program per line: a POSIX write lock on the tty (its holder's PID
 * is what a second client is told) and TIOCEXCL (other opens fail with
 * EBUSY, for programs that do not lock). */
static int tty_claim(int fd, const char *path, struct errbuf *eb)
{
	struct flock fl = { .l_type = F_WRLCK, .l_whence = SEEK_SET };

	if (fcntl(fd, F_SETLK, &fl) < 0) {
		int e = errno;
		struct flock q = { .l_type = F_WRLCK, .l_whence = SEEK_SET };

		if (e != EACCES && e != EAGAIN)
			return errbuf_set(eb, -e, "%s: cannot lock: %s", path, strerror(e));
		if (fcntl(fd, F_GETLK, &q) == 0 && q.l_type != F_UNLCK && q.l_pid > 0)
			return errbuf_set(eb, -EBUSY, "%s: port in use by PID %ld", path, (long)q.l_pid);
		return errbuf_set(eb, -EBUSY, "%s: port in use by another program", path);
	}
	/* best effort: some ttys (and wrappers such as umockdev's) refuse it;
	 * the lock still keeps well-behaved clients apart */
	(void)ioctl(fd, TIOCEXCL);
	return 0;
}

/* Gives the line back: exclusive mode off (it would outlive us on a pty
 * whose other end stays open), then close (drops the lock). */
static void tty_release(int fd)
{
	ioctl(fd, TIOCNXCL);
	close(fd);
}

static int tty_do_open(struct tty_priv *p, struct errbuf *eb)
{
	int fd = open(p->path, O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
	int rc;

	if (fd < 0 && errno == EBUSY)
		return errbuf_set(eb, -EBUSY, "%s: port in use by another program (opened exclusively)",
				  p->path);
	if (fd < 0)
		return errbuf_set(eb, -errno, "%s: %s", p->path, strerror(errno));
	if (!isatty(fd)) {
		close(fd);
		return errbuf_set(eb, -ENOTTY, "%s: not a tty", p->path);
	}
	if (p->exclusive && (rc = tty_claim(fd, p->path, eb)) < 0) {
		close(fd);
		return rc;
	}
	rc = transport_tty_configure(fd, p->baud, eb);
	if (rc < 0) {
		char why[sizeof(((struct errbuf *)0)->msg)];
		snprintf(why, sizeof(why), "%s", eb ? eb->msg : "");
		errbuf_set(eb, rc, "%s: %.400s", p->path, why);
		if (p->exclusive)
			tty_release(fd);
		else
			close(fd);
		return rc;
	}
	p->fd = fd;
	return 0;
}

/* An ended stream on a tty whose node is gone (or now names another
 * device: re-enumerated, a new pty behind the symlink) is an unplug. */
static ssize_t tty_why(const struct tty_priv *p, ssize_t rc)
{
	struct stat have, now;

	if (rc != -EPIPE || fstat(p->fd, &have) < 0)
		return rc;
	if (stat(p->path, &now) < 0)
		return errno == ENOENT || errno == ENODEV || errno == ENXIO ? -ENODEV : rc;
	return now.st_rdev != have.st_rdev ? -ENODEV : rc;
}

static ssize_t tty_read(struct transport *t, void *buf, size_t cap, int timeout_ms)
{
	struct tty_priv *p = t->priv;
	if (p->fd < 0)
		return -EPIPE;
	return tty_why(p, transport_fdio_read(p->fd, buf, cap, timeout_ms));
}

static ssize_t tty_write(struct transport *t, const void *buf, size_t n, int timeout_ms)
{
	struct tty_priv *p = t->priv;
	if (p->fd < 0)
		return -EPIPE;
	return tty_why(p, transport_fdio_write(p->fd, buf, n, timeout_ms, 0));
}

static int tty_fd(struct transport *t)
{
	struct tty_priv *p = t->priv;
	return p->fd;
}

static int tty_reopen(struct transport *t, struct errbuf *eb)
{
	struct tty_priv *p = t->priv;

	if (p->fd >= 0)
		p->exclusive ? tty_release(p->fd) : (void)close(p->fd);
	p->fd = -1;
	return tty_do_open(p, eb);
}

static void tty_close(struct transport *t)
{
	struct tty_priv *p = t->priv;

	if (p->fd >= 0)
		p->exclusive ? tty_release(p->fd) : (void)close(p->fd);
	free(p);
	free(t);
}

struct transport *transport_tty_open(const char *path, uint32_t baud, struct errbuf *eb)
{
	struct transport *t = calloc(1, sizeof(*t));
	struct tty_priv *p = calloc(1, sizeof(*p));
	int rc;

	if (!t || !p) {
		rc = errbuf_set(eb, -ENOMEM, "out of memory");
		goto err;
	}
	if (strlen(path) >= sizeof(p->path)) {
		rc = errbuf_set(eb, -ENAMETOOLONG, "%s: path too long", path);
		goto err;
	}
	snprintf(p->path, sizeof(p->path), "%s", path);
	p->baud = baud;
	p->exclusive = true;
	p->fd = -1;
	rc = tty_do_open(p, eb);
	if (rc < 0)
		goto err;
	t->priv = p;
	t->read = tty_read;
	t->write = tty_write;
	t->fd = tty_fd;
	t->reopen = tty_reopen;
	t->close = tty_close;
	t->bytes_per_sec = baud / 10;
	snprintf(t->name, sizeof(t->name), "tty:%.70s@%u", path, baud);
	return t;
err:
	free(p);
	free(t);
	errno = -rc;
	return NULL;
}
