/* pty_relay.c - link test fixtures: the fault-injecting pty relay, a
 * scripted station and test data files (see pty_relay.h). */
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <poll.h>
#include <pty.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "common/transfer.h"
#include "tests/support/pty_relay.h"

#define RELAY_CHUNK 65536

struct relay_pair {
	int master, slave;	/* the relay keeps the slave open (raw) */
	char name[64];
};

struct relay;
struct dir_arg {
	struct relay *r;
	int dir;
};

struct relay {
	struct dir_arg args[2];
	char path[2][512];
	struct relay_pair pair[2];
	pthread_t thr[2];
	bool running;
	volatile bool stop;
	volatile bool paused;
	pthread_mutex_t mu;
	struct relay_opts o;
	struct relay_stats st;
	uint64_t rng[2];
};

static uint64_t rnd(uint64_t *s)
{
	*s ^= *s << 13;
	*s ^= *s >> 7;
	*s ^= *s << 17;
	return *s;
}

static double rnd01(uint64_t *s)
{
	return (double)(rnd(s) >> 11) / 9007199254740992.0;
}

/* Bytes until the next event of probability p per byte. */
static uint64_t gap(uint64_t *s, double p)
{
	if (p <= 0)
		return UINT64_MAX;
	return (uint64_t)(log(1.0 - rnd01(s)) / log(1.0 - p));
}

static int pair_open(struct relay_pair *p, const char *link_path)
{
	struct termios tio;
	char tmp[600];

	if (openpty(&p->master, &p->slave, p->name, NULL, NULL) < 0)
		return -errno;
	tcgetattr(p->slave, &tio);
	cfmakeraw(&tio);
	tcsetattr(p->slave, TCSANOW, &tio);
	fcntl(p->master, F_SETFL, fcntl(p->master, F_GETFL) | O_NONBLOCK);
	fcntl(p->master, F_SETFD, FD_CLOEXEC);
	fcntl(p->slave, F_SETFD, FD_CLOEXEC);
	snprintf(tmp, sizeof(tmp), "%s.tmp", link_path);
	unlink(tmp);
	if (symlink(p->name, tmp) < 0 || rename(tmp, link_path) < 0)
		return -errno;
	return 0;
}

static void pair_close(struct relay_pair *p)
{
	if (p->master >= 0)
		close(p->master);
	if (p->slave >= 0)
		close(p->slave);
	p->master = p->slave = -1;
}


static int wait_fd(int fd, short ev, struct relay *r)
{
	struct pollfd p = { .fd = fd, .events = ev };
	while (!r->stop) {
		int rc = poll(&p, 1, 20);
		if (rc > 0)
			return (p.revents & (POLLHUP | POLLERR | POLLNVAL)) && !(p.revents & ev) ? -1 : 0;
		if (rc < 0 && errno != EINTR)
			return -1;
	}
	return -1;
}

static double mono_s(void)
{
	struct timespec ts;

	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (double)ts.tv_sec + ts.tv_nsec / 1e9;
}

/* A paced line: waits until n more bytes would have left at rate bytes/s. */
static void pace(double *free_at, size_t n, double rate)
{
	double now = mono_s();

	if (*free_at < now)
		*free_at = now;
	*free_at += n / rate;
	if (*free_at - now > 0.0005)
		usleep((useconds_t)((*free_at - now) * 1e6));
}

static void *relay_dir(void *arg)
{
	struct dir_arg *a = arg;
	struct relay *r = a->r;
	int src = r->pair[a->dir].master, dst = r->pair[!a->dir].master;
	uint8_t *in = malloc(RELAY_CHUNK), *out = malloc(2 * RELAY_CHUNK);
	uint64_t *rng = &r->rng[a->dir];
	uint64_t to_corrupt, to_drop, to_dup;
	struct relay_opts o;
	double free_at = 0;
	size_t cap = RELAY_CHUNK;

	pthread_mutex_lock(&r->mu);
	o = r->o;
	pthread_mutex_unlock(&r->mu);
	to_corrupt = gap(rng, o.corrupt_rate);
	to_drop = gap(rng, o.drop_rate);
	to_dup = gap(rng, o.dup_rate);
	if (o.rate_bps > 0 && o.rate_bps * 0.005 < cap)	/* <= 5 ms of line per read */
		cap = o.rate_bps * 0.005 < 16 ? 16 : (size_t)(o.rate_bps * 0.005);
	while (!r->stop && in && out) {
		ssize_t n;

		if (r->paused) {
			usleep(1000);
			continue;
		}
		n = read(src, in, cap);
		size_t m = 0, w = 0;
		uint64_t nc = 0, nd = 0, nu = 0;

		if (n <= 0) {
			if (n < 0 && errno != EAGAIN && errno != EINTR && errno != EIO)
				break;
			if (wait_fd(src, POLLIN, r) < 0)
				usleep(1000);
			continue;
		}
		for (ssize_t i = 0; i < n; i++) {
			uint8_t b = in[i];
			if (to_drop-- == 0) {
				to_drop = gap(rng, o.drop_rate);
				nd++;
				continue;
			}
			if (to_corrupt-- == 0) {
				to_corrupt = gap(rng, o.corrupt_rate);
				b ^= (uint8_t)(1u << (rnd(rng) & 7));
				nc++;
			}
			out[m++] = b;
			if (to_dup-- == 0) {
				to_dup = gap(rng, o.dup_rate);
				out[m++] = b;
				nu++;
			}
		}
		if (o.rate_bps > 0)
			pace(&free_at, (size_t)n, o.rate_bps);
		if (o.delay_rate > 0 && rnd01(rng) < o.delay_rate) {
			usleep((useconds_t)o.delay_us);
			pthread_mutex_lock(&r->mu);
			r->st.delays++;
			pthread_mutex_unlock(&r->mu);
		}
		while (w < m && !r->stop) {
			ssize_t k = write(dst, out + w, m - w);
			if (k > 0) {
				w += (size_t)k;
				continue;
			}
			if (k < 0 && errno != EAGAIN && errno != EINTR)
				break;
			wait_fd(dst, POLLOUT, r);
		}
		pthread_mutex_lock(&r->mu);
		r->st.bytes[a->dir] += (uint64_t)n;
		r->st.corrupted += nc;
		r->st.dropped += nd;
		r->st.duplicated += nu;
		pthread_mutex_unlock(&r->mu);
	}
	free(in);
	free(out);
	return NULL;
}

static int relay_start(struct relay *r)
{
	int rc;

	for (int i = 0; i < 2; i++)
		if ((rc = pair_open(&r->pair[i], r->path[i])) < 0)
			return rc;
	r->stop = false;
	for (int i = 0; i < 2; i++) {
		r->args[i].r = r;
		r->args[i].dir = i;
		if (pthread_create(&r->thr[i], NULL, relay_dir, &r->args[i]))
			return -EAGAIN;
	}
	r->running = true;
	return 0;
}

static void relay_stop(struct relay *r)
{
	if (r->running) {
		r->stop = true;
		pthread_join(r->thr[0], NULL);
		pthread_join(r->thr[1], NULL);
		r->running = false;
	}
	pair_close(&r->pair[0]);
	pair_close(&r->pair[1]);
}

struct relay *relay_new(const char *dir, const struct relay_opts *o, struct errbuf *eb)
{
	struct relay *r = calloc(1, sizeof(*r));
	int rc;

	if (!r) {
		errbuf_set(eb, -ENOMEM, "out of memory");
		return NULL;
	}
	pthread_mutex_init(&r->mu, NULL);
	r->o = *o;
	r->rng[0] = o->seed ? o->seed : 0x9E3779B97F4A7C15ull;
	r->rng[1] = r->rng[0] * 0xBF58476D1CE4E5B9ull + 1;
	for (int i = 0; i < 2; i++) {
		r->pair[i].master = r->pair[i].slave = -1;
		snprintf(r->path[i], sizeof(r->path[i]), "%s/%c.tty", dir, 'a' + i);
	}
	rc = relay_start(r);
	if (rc < 0) {
		errbuf_set(eb, rc, "relay: cannot create ptys in %s: %s", dir, strerror(-rc));
		relay_free(r);
		return NULL;
	}
	return r;
}

const char *relay_path(struct relay *r, int side)
{
	return r->path[side ? 1 : 0];
}

int relay_cut(struct relay *r, int down_ms)
{
	relay_stop(r);
	pthread_mutex_lock(&r->mu);
	r->st.cuts++;
	pthread_mutex_unlock(&r->mu);
	usleep((useconds_t)down_ms * 1000);
	return relay_start(r);
}

void relay_set_opts(struct relay *r, const struct relay_opts *o)
{
	/* Takes effect for the directions' next start (cut) or now via restart. */
	pthread_mutex_lock(&r->mu);
	r->o = *o;
	pthread_mutex_unlock(&r->mu);
}

void relay_set_paused(struct relay *r, bool paused)
{
	r->paused = paused;
}

void relay_get_stats(struct relay *r, struct relay_stats *st)
{
	pthread_mutex_lock(&r->mu);
	*st = r->st;
	pthread_mutex_unlock(&r->mu);
}

void relay_free(struct relay *r)
{
	if (!r)
		return;
	relay_stop(r);
	unlink(r->path[0]);
	unlink(r->path[1]);
	pthread_mutex_destroy(&r->mu);
	free(r);
}

/* ---- scripted station ---- */

static void tstation_handle(struct tstation *s, struct msg *m)
{
	struct msg rep = { .req_id = m->req_id };

	switch (m->type) {
	case MSG_PING:
		rep.type = MSG_PONG;
		rep.u.pong.nonce = m->u.ping.nonce;
		rep.u.pong.pad = m->u.ping.pad;
		link_send(s->l, &rep, NULL);
		break;
	case MSG_INFO_GET:
		rep.type = MSG_INFO;
		rep.u.info.product = "scanstation";
		rep.u.info.firmware = "test";
		rep.u.info.board_id = "test-board";
		rep.u.info.serial = "0001";
		rep.u.info.scan_count = 1;
		rep.u.info.caps = link_caps(s->l);
		link_send(s->l, &rep, NULL);
		break;
	case MSG_STATUS_GET:
		rep.type = MSG_STATUS;
		rep.u.status.state = MSG_STATE_READY;
		rep.u.status.state_name = "ready";
		rep.u.status.homed = 1;
		link_send(s->l, &rep, NULL);
		break;
	case MSG_SCAN_META:
		if (strcmp(m->u.scan_meta.scan_id, s->scan_id)) {
			link_reply_error(s->l, m->req_id, MSG_ERR_NOT_FOUND, "no scan \"%s\"", m->u.scan_meta.scan_id);
			break;
		}
		rep.type = MSG_SCAN_META_REPLY;
		rep.u.scan_meta_reply.scan_id = s->scan_id;
		rep.u.scan_meta_reply.texture_bytes = s->size;
		rep.u.scan_meta_reply.texture_sha256 = s->sha;
		rep.u.scan_meta_reply.json = "{}";
		link_send(s->l, &rep, NULL);
		break;
	case MSG_SCAN_READ:
		if (strcmp(m->u.scan_read.scan_id, s->scan_id))
			link_reply_error(s->l, m->req_id, MSG_ERR_NOT_FOUND, "no scan \"%s\"", m->u.scan_read.scan_id);
		else
			transfer_serve_read(s->l, m, s->path);
		break;
	default:
		if (msg_type_class(m->type) == MSG_CLASS_REQ)
			link_reply_error(s->l, m->req_id, MSG_ERR_UNSUPPORTED, "%s not served by the test station",
					 msg_type_name(m->type));
	}
	s->requests++;
}

static void *tstation_main(void *arg)
{
	struct tstation *s = arg;

	while (!s->stop) {
		struct msg *m;
		if (link_recv(s->l, &m, 50) < 0)
			continue;
		tstation_handle(s, m);
		msg_free(m);
	}
	return NULL;
}

int tstation_start(struct tstation *s, struct link *l, const char *scan_id, const char *path)
{
	uint8_t d[SHA256_BYTES];
	int rc;

	s->l = l;
	s->scan_id = scan_id;
	s->path = path;
	s->stop = false;
	s->requests = 0;
	s->size = 0;
	s->sha[0] = 0;
	if (path) {
		int fd = open(path, O_RDONLY);
		off_t end;
		if (fd < 0)
			return -errno;
		end = lseek(fd, 0, SEEK_END);
		close(fd);
		s->size = (uint64_t)end;
		if ((rc = sha256_file(path, UINT64_MAX, d)) < 0)
			return rc;
		sha256_to_hex(d, s->sha);
	}
	if (pthread_create(&s->thr, NULL, tstation_main, s))
		return -EAGAIN;
	return 0;
}

void tstation_stop(struct tstation *s)
{
	s->stop = true;
	pthread_join(s->thr, NULL);
}

int tfile_make(const char *path, uint64_t n, uint32_t seed, bool smooth)
{
	int fd = open(path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
	uint8_t *buf = malloc(1 << 20);
	uint64_t s = seed * 0x9E3779B97F4A7C15ull + 1, done = 0;
	int v = 128;

	if (fd < 0 || !buf) {
		free(buf);
		if (fd >= 0)
			close(fd);
		return -EIO;
	}
	while (done < n) {
		size_t k = n - done < (1 << 20) ? (size_t)(n - done) : (1 << 20);
		for (size_t i = 0; i < k; i++) {
			uint64_t x = rnd(&s);
			if (smooth) {	/* a random walk: texture-like, compresses ~2x */
				v += (int)(x & 7) - 3;
				v = v < 0 ? 0 : v > 255 ? 255 : v;
				buf[i] = (uint8_t)v;
			} else {
				buf[i] = (uint8_t)(x >> 24);
			}
		}
		if (write(fd, buf, k) != (ssize_t)k) {
			free(buf);
			close(fd);
			return -EIO;
		}
		done += k;
	}
	free(buf);
	close(fd);
	return 0;
}
