/* emu_relay.c - pty relay between the daemon's and the host's serial ends. */
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <stdbool.h>
#include <pthread.h>
#include <pty.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "board/emu/emu_relay.h"

struct emu_relay {
	int dm, ds, hm, hs;		/* masters and (held) slaves */
	char dpath[64], hpath[64];
	int stop_pipe[2];
	pthread_t thread;
	bool thread_on;
	double rate;
	uint32_t rng;
	pthread_mutex_t lock;
	uint64_t to_host, to_daemon, corrupted, lost;
	double line_Bps;		/* > 0: pace each direction to this many bytes/s */
	double free_at[2];		/* per direction: when the line can take more */
	double down_until;		/* a dead line (bytes lost) until this time */
	double host_seen;		/* when the host's end last sent a byte */
};

static double mono_s(void)
{
	struct timespec ts;

	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (double)ts.tv_sec + ts.tv_nsec / 1e9;
}

static uint32_t xorshift(uint32_t *s)
{
	uint32_t x = *s;

	x ^= x << 13;
	x ^= x >> 17;
	x ^= x << 5;
	return *s = x;
}

static int pty_open(int *m, int *s, char *path, size_t len)
{
	struct termios t;
	char name[64];

	if (openpty(m, s, name, NULL, NULL) < 0)
		return -errno;
	snprintf(path, len, "%s", name);
	tcgetattr(*s, &t);
	cfmakeraw(&t);
	tcsetattr(*s, TCSANOW, &t);
	fcntl(*m, F_SETFL, O_NONBLOCK);
	fcntl(*m, F_SETFD, FD_CLOEXEC);
	fcntl(*s, F_SETFD, FD_CLOEXEC);
	return 0;
}

/* Copies what from can give to `to`; bytes the other side cannot take now
 * are dropped (a serial line does not wait either). */
static void pump(struct emu_relay *r, int dir, int from, int to, bool corrupt, uint64_t *count)
{
	uint8_t buf[4096];
	size_t cap = sizeof(buf);
	double now = mono_s();
	ssize_t n;

	pthread_mutex_lock(&r->lock);
	if (r->line_Bps > 0 && r->line_Bps * 0.005 < cap)	/* <= 5 ms of line per read */
		cap = r->line_Bps * 0.005 < 16 ? 16 : (size_t)(r->line_Bps * 0.005);
	pthread_mutex_unlock(&r->lock);
	n = read(from, buf, cap);
	if (n <= 0)
		return;
	pthread_mutex_lock(&r->lock);
	if (dir == 1)
		r->host_seen = now;
	if (r->line_Bps > 0)
		r->free_at[dir] = (r->free_at[dir] > now ? r->free_at[dir] : now) + n / r->line_Bps;
	if (now < r->down_until) {
		r->lost += (uint64_t)n;
		pthread_mutex_unlock(&r->lock);
		return;
	}
	if (corrupt && r->rate > 0)
		for (ssize_t i = 0; i < n; i++)
			if (xorshift(&r->rng) < r->rate * 4294967295.0) {
				buf[i] ^= (uint8_t)(1u << (xorshift(&r->rng) & 7));
				r->corrupted++;
			}
	*count += (uint64_t)n;
	pthread_mutex_unlock(&r->lock);
	for (ssize_t off = 0; off < n;) {
		ssize_t w = write(to, buf + off, (size_t)(n - off));
		if (w <= 0) {
			struct pollfd p = { .fd = to, .events = POLLOUT };
			if (poll(&p, 1, 20) <= 0)
				return;
			continue;
		}
		off += w;
	}
}

/* A pty's exclusive mode (TIOCEXCL) ends at the last close, which never
 * comes while the relay holds the slave: once nobody holds the end's lock
 * (its program died without TIOCNXCL), clear it as that close would. */
static void release_unlocked(int slave)
{
	struct flock q = { .l_type = F_WRLCK, .l_whence = SEEK_SET };
	int excl = 0;

	if (ioctl(slave, TIOCGEXCL, &excl) == 0 && excl && fcntl(slave, F_GETLK, &q) == 0 &&
	    q.l_type == F_UNLCK)
		ioctl(slave, TIOCNXCL);
}

static void *relay_thread(void *arg)
{
	struct emu_relay *r = arg;
	double next_excl = 0;

	for (;;) {
		struct pollfd p[3] = { { r->dm, POLLIN, 0 }, { r->hm, POLLIN, 0 },
				       { r->stop_pipe[0], POLLIN, 0 } };
		double now = mono_s(), wait = -1;

		if (now >= next_excl) {
			release_unlocked(r->ds);
			release_unlocked(r->hs);
			next_excl = now + 0.2;
		}
		wait = 0.2;

		/* A paced direction is not read while its line is busy. */
		pthread_mutex_lock(&r->lock);
		for (int d = 0; d < 2; d++)
			if (r->line_Bps > 0 && r->free_at[d] > now) {
				p[d].events = 0;
				if (r->free_at[d] - now < wait)
					wait = r->free_at[d] - now;
			}
		pthread_mutex_unlock(&r->lock);
		if (poll(p, 3, (int)(wait * 1000) + 1) < 0) {
			if (errno == EINTR)
				continue;
			return NULL;
		}
		if (p[2].revents)
			return NULL;
		if (p[0].revents & POLLIN)
			pump(r, 0, r->dm, r->hm, true, &r->to_host);
		if (p[1].revents & POLLIN)
			pump(r, 1, r->hm, r->dm, true, &r->to_daemon);
	}
}

struct emu_relay *emu_relay_new(double corrupt_rate, uint32_t seed, struct errbuf *eb)
{
	struct emu_relay *r = calloc(1, sizeof(*r));
	int rc;

	if (!r) {
		errno = ENOMEM;
		return NULL;
	}
	r->dm = r->ds = r->hm = r->hs = r->stop_pipe[0] = r->stop_pipe[1] = -1;
	r->rate = corrupt_rate;
	r->rng = seed ? seed : 0x9e3779b9u;
	pthread_mutex_init(&r->lock, NULL);
	if ((rc = pty_open(&r->dm, &r->ds, r->dpath, sizeof(r->dpath))) < 0 ||
	    (rc = pty_open(&r->hm, &r->hs, r->hpath, sizeof(r->hpath))) < 0 ||
	    (pipe2(r->stop_pipe, O_CLOEXEC) < 0 && (rc = -errno)) ||
	    (pthread_create(&r->thread, NULL, relay_thread, r) != 0 && (rc = -EAGAIN))) {
		errbuf_set(eb, rc, "emu link: cannot create the pty pairs: %s", strerror(-rc));
		emu_relay_free(r);
		errno = -rc;
		return NULL;
	}
	r->thread_on = true;
	return r;
}

void emu_relay_free(struct emu_relay *r)
{
	if (!r)
		return;
	if (r->thread_on) {
		if (write(r->stop_pipe[1], "x", 1) < 0)
			perror("emu link: stop");
		pthread_join(r->thread, NULL);
	}
	int fds[] = { r->dm, r->ds, r->hm, r->hs, r->stop_pipe[0], r->stop_pipe[1] };
	for (unsigned i = 0; i < sizeof(fds) / sizeof(fds[0]); i++)
		if (fds[i] >= 0)
			close(fds[i]);
	pthread_mutex_destroy(&r->lock);
	free(r);
}

const char *emu_relay_daemon_path(const struct emu_relay *r)
{
	return r->dpath;
}

const char *emu_relay_host_path(const struct emu_relay *r)
{
	return r->hpath;
}

void emu_relay_counts(struct emu_relay *r, uint64_t *to_host, uint64_t *to_daemon,
		      uint64_t *corrupted)
{
	pthread_mutex_lock(&r->lock);
	*to_host = r->to_host;
	*to_daemon = r->to_daemon;
	*corrupted = r->corrupted;
	pthread_mutex_unlock(&r->lock);
}

void emu_relay_set_line_rate(struct emu_relay *r, double bytes_per_s)
{
	pthread_mutex_lock(&r->lock);
	r->line_Bps = bytes_per_s;
	pthread_mutex_unlock(&r->lock);
}

void emu_relay_cut(struct emu_relay *r, double seconds)
{
	pthread_mutex_lock(&r->lock);
	r->down_until = mono_s() + seconds;
	pthread_mutex_unlock(&r->lock);
}

uint64_t emu_relay_lost(struct emu_relay *r)
{
	uint64_t n;

	pthread_mutex_lock(&r->lock);
	n = r->lost;
	pthread_mutex_unlock(&r->lock);
	return n;
}

bool emu_relay_host_active(struct emu_relay *r, double seconds)
{
	bool active;

	pthread_mutex_lock(&r->lock);
	active = r->host_seen > 0 && mono_s() - r->host_seen <= seconds;
	pthread_mutex_unlock(&r->lock);
	return active;
}
