/* link.c - the link's public API: open/close, sending, request/reply
 * matching, the receive queue and statistics. The wire work is in link_io.c. */
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/eventfd.h>
#include <time.h>
#include <unistd.h>

#include "common/link_priv.h"
#include "common/log.h"

void link_wake(struct link *l)
{
	uint64_t one = 1;
	if (write(l->wake_fd, &one, sizeof(one)) < 0)
		log_debug("link: wake write failed");
}

static void deadline_after(struct timespec *ts, int timeout_ms)
{
	clock_gettime(CLOCK_MONOTONIC, ts);
	ts->tv_sec += timeout_ms / 1000;
	ts->tv_nsec += (long)(timeout_ms % 1000) * 1000000;
	if (ts->tv_nsec >= 1000000000) {
		ts->tv_sec++;
		ts->tv_nsec -= 1000000000;
	}
}

/* Waits on the link's condition; returns -ETIMEDOUT when the deadline passed. */
static int cv_wait(struct link *l, const struct timespec *dl, int timeout_ms)
{
	if (timeout_ms < 0) {
		pthread_cond_wait(&l->cv, &l->mu);
		return 0;
	}
	return pthread_cond_timedwait(&l->cv, &l->mu, dl) == ETIMEDOUT ? -ETIMEDOUT : 0;
}

struct link *link_open(struct transport *t, const struct link_config *cfg, struct errbuf *eb)
{
	struct link *l = calloc(1, sizeof(*l));
	pthread_condattr_t ca;
	int rc;

	if (!l) {
		transport_close(t);
		errbuf_set(eb, -ENOMEM, "out of memory");
		errno = ENOMEM;
		return NULL;
	}
	l->t = t;
	l->wake_fd = l->ev_fd = -1;
	l->cfg = *cfg;
	l->cfg.static_key = NULL;	/* the caller's buffer: copied as hex below */
	l->cfg.trust = NULL;		/* copied below */
	if (cfg->trust && !(l->trust = malloc(sizeof(*l->trust)))) {
		transport_close(t);
		free(l);
		errbuf_set(eb, -ENOMEM, "out of memory");
		errno = ENOMEM;
		return NULL;
	}
	if (cfg->trust)
		*l->trust = *cfg->trust;
	if (cfg->static_key || cfg->trust) {
		/* static_key wins: a test's man in the middle names a key it lacks */
		const uint8_t *k = cfg->static_key ? cfg->static_key : cfg->trust->self.pub;
		for (int i = 0; i < 32; i++)
			sprintf(l->static_key_hex + 2 * i, "%02x", k[i]);
	}
	if (!l->cfg.dead_ms)
		l->cfg.dead_ms = 3000;
	if (!l->cfg.reopen_max_ms)
		l->cfg.reopen_max_ms = 1000;
	l->window = LINK_WINDOW;	/* until a peer offers the wide one */
	l->max_payload = cfg->max_payload && cfg->max_payload <= FRAME_MAX_PAYLOAD ?
		cfg->max_payload : FRAME_MAX_PAYLOAD;
	if (l->max_payload < LINK_MIN_PAYLOAD)
		l->max_payload = LINK_MIN_PAYLOAD;
	l->cur_payload = l->max_payload;
	l->state = LINK_CONNECTING;
	l->transport_ok = true;
	l->next_req_id = 1;
	pthread_mutex_init(&l->mu, NULL);
	pthread_condattr_init(&ca);
	pthread_condattr_setclock(&ca, CLOCK_MONOTONIC);
	pthread_cond_init(&l->cv, &ca);
	pthread_condattr_destroy(&ca);
	l->dec = frame_decoder_new();
	l->wake_fd = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
	l->ev_fd = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC | EFD_SEMAPHORE);
	if (!t || !l->dec || l->wake_fd < 0 || l->ev_fd < 0) {
		rc = t ? -ENOMEM : -EINVAL;
		errbuf_set(eb, rc, "link: cannot set up (%s)", t ? "out of memory or fds" : "no transport");
		goto err;
	}
	rc = pthread_create(&l->thr, NULL, link_io_main, l);
	if (rc) {
		errbuf_set(eb, -rc, "link: cannot start its thread: %s", strerror(rc));
		rc = -rc;
		goto err;
	}
	l->thr_started = true;
	return l;
err:
	link_close(l);
	errno = -rc;
	return NULL;
}

void link_close(struct link *l)
{
	if (!l)
		return;
	pthread_mutex_lock(&l->mu);
	l->stop = true;
	l->state = LINK_CLOSED;
	link_fail_pending_locked(l, -ESHUTDOWN);
	pthread_cond_broadcast(&l->cv);
	pthread_mutex_unlock(&l->mu);
	if (l->wake_fd >= 0)
		link_wake(l);
	if (l->thr_started)
		pthread_join(l->thr, NULL);
	transport_close(l->t);
	while (l->pend) {
		struct link_pending *p = l->pend;
		l->pend = p->next;
		msg_free(p->reply);
		free(p);
	}
	while (l->txq_head) {
		struct link_txmsg *m = l->txq_head;
		l->txq_head = m->next;
		free(m->buf);
		free(m);
	}
	for (unsigned i = 0; i < LINK_WINDOW_WIDE; i++) {
		free(l->tx[i].frame);
		free(l->rx[i].data);
	}
	for (unsigned i = 0; i < l->rxq_n; i++)
		msg_free(l->rxq[(l->rxq_head + i) % LINK_RXQ_MAX]);
	free(l->asm_buf);
	link_secure_reset(l);
	if (l->trust) {
		link_trust_wipe(l->trust);
		free(l->trust);
	}
	link_out_free(l);
	frame_decoder_free(l->dec);
	if (l->wake_fd >= 0)
		close(l->wake_fd);
	if (l->ev_fd >= 0)
		close(l->ev_fd);
	pthread_cond_destroy(&l->cv);
	pthread_mutex_destroy(&l->mu);
	free(l);
}

int link_wait_connected(struct link *l, int timeout_ms, struct errbuf *eb)
{
	struct timespec dl;
	int rc = 0;

	deadline_after(&dl, timeout_ms);
	pthread_mutex_lock(&l->mu);
	while ((l->state != LINK_UP || !link_secure_settled(l)) && l->state != LINK_REFUSED &&
	       !l->stop && rc == 0)
		rc = cv_wait(l, &dl, timeout_ms);
	if (l->state == LINK_UP && link_secure_settled(l))
		rc = 0;
	else if (l->state == LINK_REFUSED)
		rc = errbuf_set(eb, -EPROTO, "%s", l->lasterr.msg);
	else if (l->stop)
		rc = errbuf_set(eb, -ESHUTDOWN, "link closed");
	else
		rc = errbuf_set(eb, -ETIMEDOUT, "%s: no session within %d ms%s%s",
				transport_name(l->t), timeout_ms, l->lasterr.msg[0] ? ": " : "",
				l->lasterr.msg);
	pthread_mutex_unlock(&l->mu);
	return rc;
}

enum link_state link_get_state(struct link *l)
{
	enum link_state s;

	pthread_mutex_lock(&l->mu);
	s = l->state;
	if (s == LINK_UP && !link_secure_settled(l))
		s = LINK_CONNECTING;	/* its Noise KK is running: not usable yet */
	pthread_mutex_unlock(&l->mu);
	return s;
}

int link_get_peer(struct link *l, struct link_peer *peer)
{
	int rc = -ENOTCONN;

	pthread_mutex_lock(&l->mu);
	if (l->have_peer) {
		*peer = l->peer;
		rc = 0;
	}
	pthread_mutex_unlock(&l->mu);
	return rc;
}

uint32_t link_caps(struct link *l)
{
	uint32_t c;

	pthread_mutex_lock(&l->mu);
	c = l->state == LINK_UP ? l->peer.caps : 0;
	pthread_mutex_unlock(&l->mu);
	return c;
}

uint64_t link_session_count(struct link *l)
{
	uint64_t g;

	pthread_mutex_lock(&l->mu);
	g = l->gen;
	pthread_mutex_unlock(&l->mu);
	return g;
}

double link_error_rate(uint64_t good_bytes, uint64_t bad, uint64_t bytes)
{
	double g = good_bytes ? (double)good_bytes : 1.0, d;

	if (!bad || bytes <= good_bytes)
		return 0;
	/* Errors are rare events per byte (rate q): a frame of L bytes survives
	 * with e^(-qL). With G bytes in good frames and D = bytes - G in the
	 * `bad` damaged ones (taken as of equal length D / bad), the likelihood
	 * -qG + bad ln(1 - e^(-qD/bad)) peaks at q = bad / D * ln(1 + D / G). */
	d = (double)(bytes - good_bytes);
	return (double)bad / d * log(1.0 + d / g);
}

void link_get_stats(struct link *l, struct link_stats *st)
{
	const struct frame_stats *fs;

	pthread_mutex_lock(&l->mu);
	*st = l->st;
	fs = frame_decoder_stats(l->dec);
	st->bad_crc = fs->bad_hcrc + fs->bad_pcrc;
	st->bad_header = fs->bad_header;
	st->oversize = fs->oversize;
	st->resyncs = fs->resyncs;
	st->garbage_bytes = fs->garbage_bytes;
	st->line_error_rate = link_error_rate(fs->good_bytes, fs->damaged, st->bytes_received);
	st->cur_payload = l->cur_payload;
	st->window = l->state == LINK_UP ? l->window : 0;
	st->srtt_us = (uint32_t)l->srtt_us;
	pthread_mutex_unlock(&l->mu);
}

void link_last_error(struct link *l, struct errbuf *eb)
{
	if (!eb)
		return;
	pthread_mutex_lock(&l->mu);
	memcpy(eb->msg, l->lasterr.msg, sizeof(eb->msg));
	pthread_mutex_unlock(&l->mu);
}

void link_txq_push_locked(struct link *l, uint8_t *buf, size_t len)
{
	struct link_txmsg *m = malloc(sizeof(*m));

	if (!m || link_secure_seal(l, &buf, &len) < 0) {
		free(m);
		free(buf);
		return;
	}
	m->next = NULL;
	m->buf = buf;
	m->len = len;
	m->off = 0;
	if (l->txq_tail)
		l->txq_tail->next = m;
	else
		l->txq_head = m;
	l->txq_tail = m;
	l->txq_bytes += len;
	l->st.msgs_sent++;
	link_wake(l);
}

void link_fail_pending_locked(struct link *l, int err)
{
	for (struct link_pending *p = l->pend; p; p = p->next)
		if (!p->done) {
			p->done = true;
			p->err = err;
		}
	pthread_cond_broadcast(&l->cv);
}

/* Queues an encoded message; lock held. gen: 0 = current session. */
static int send_locked(struct link *l, uint8_t *buf, size_t len, uint64_t gen)
{
	if (l->stop) {
		free(buf);
		return -ESHUTDOWN;
	}
	if (l->state != LINK_UP || (gen && gen != l->gen)) {
		free(buf);
		return gen && gen != l->gen ? -ECONNRESET : -ENOTCONN;
	}
	{
		int rc = link_secure_may_send(l, buf, len);
		if (rc < 0) {
			free(buf);
			return rc;
		}
	}
	gen = l->gen;
	while (l->txq_bytes > LINK_TXQ_MAX && !l->stop && l->state == LINK_UP && l->gen == gen)
		pthread_cond_wait(&l->cv, &l->mu);
	if (l->stop || l->state != LINK_UP || l->gen != gen) {
		free(buf);
		return l->stop ? -ESHUTDOWN : -ECONNRESET;
	}
	link_txq_push_locked(l, buf, len);
	return 0;
}

int link_send(struct link *l, const struct msg *m, struct errbuf *eb)
{
	uint8_t *buf;
	long n = msg_encode_alloc(m, &buf, eb);
	int rc;

	if (n < 0)
		return (int)n;
	if ((size_t)n > MSG_MAX_BYTES) {
		free(buf);
		return errbuf_set(eb, -E2BIG, "%s: %ld bytes, at most %u", msg_type_name(m->type), n,
				  MSG_MAX_BYTES);
	}
	pthread_mutex_lock(&l->mu);
	rc = send_locked(l, buf, (size_t)n, 0);
	pthread_mutex_unlock(&l->mu);
	if (rc < 0 && eb && rc != -E2BIG)
		errbuf_set(eb, rc, "%s: cannot send %s: %s", transport_name(l->t),
			   msg_type_name(m->type), strerror(-rc));
	return rc;
}

int link_send_encoded(struct link *l, uint8_t *buf, size_t len)
{
	int rc;

	if (len < MSG_HDR_BYTES || len > MSG_MAX_BYTES) {
		free(buf);
		return -E2BIG;
	}
	pthread_mutex_lock(&l->mu);
	rc = send_locked(l, buf, len, 0);
	pthread_mutex_unlock(&l->mu);
	return rc;
}

int link_request(struct link *l, const struct msg *m, uint32_t *req_id, struct errbuf *eb)
{
	struct msg copy = *m;
	struct link_pending *p = calloc(1, sizeof(*p));
	uint8_t *buf;
	long n;
	int rc;

	if (!p)
		return errbuf_set(eb, -ENOMEM, "out of memory");
	if (msg_type_class(m->type) != MSG_CLASS_REQ) {
		free(p);
		return errbuf_set(eb, -EINVAL, "%s is not a request", msg_type_name(m->type) ? msg_type_name(m->type) : "?");
	}
	pthread_mutex_lock(&l->mu);
	copy.req_id = l->next_req_id++;
	if (!l->next_req_id)
		l->next_req_id = 1;
	pthread_mutex_unlock(&l->mu);
	n = msg_encode_alloc(&copy, &buf, eb);
	if (n < 0) {
		free(p);
		return (int)n;
	}
	p->req_id = copy.req_id;
	pthread_mutex_lock(&l->mu);
	p->gen = l->gen;
	p->next = l->pend;
	l->pend = p;
	rc = send_locked(l, buf, (size_t)n, 0);
	if (rc < 0) {
		for (struct link_pending **pp = &l->pend; *pp; pp = &(*pp)->next)
			if (*pp == p) {
				*pp = p->next;
				break;
			}
		free(p);
	}
	pthread_mutex_unlock(&l->mu);
	if (rc < 0)
		return errbuf_set(eb, rc, "%s: cannot send %s: %s", transport_name(l->t),
				  msg_type_name(m->type), strerror(-rc));
	if (req_id)
		*req_id = copy.req_id;
	return 0;
}

static struct link_pending *unlink_pending(struct link *l, uint32_t req_id)
{
	for (struct link_pending **pp = &l->pend; *pp; pp = &(*pp)->next)
		if ((*pp)->req_id == req_id) {
			struct link_pending *p = *pp;
			*pp = p->next;
			return p;
		}
	return NULL;
}

static int link_wait_common(struct link *l, uint32_t req_id, struct msg **reply, int timeout_ms,
			    bool keep)
{
	struct timespec dl;
	struct link_pending *p = NULL;
	int rc = 0;

	*reply = NULL;
	deadline_after(&dl, timeout_ms);
	pthread_mutex_lock(&l->mu);
	for (p = l->pend; p && p->req_id != req_id; p = p->next)
		;
	if (!p) {
		pthread_mutex_unlock(&l->mu);
		return -ENOENT;
	}
	while (!p->done && !l->stop && rc == 0)
		rc = cv_wait(l, &dl, timeout_ms);
	if (p->done && p->reply) {
		*reply = p->reply;
		p->reply = NULL;
		rc = 0;
	} else if (p->done) {
		rc = p->err ? p->err : -ECONNRESET;
	} else if (l->stop) {
		rc = -ESHUTDOWN;
	} else if (keep && rc == -ETIMEDOUT) {
		pthread_mutex_unlock(&l->mu);
		return rc;	/* still pending */
	}
	unlink_pending(l, req_id);
	pthread_mutex_unlock(&l->mu);
	free(p);
	return rc;
}

int link_wait_reply(struct link *l, uint32_t req_id, struct msg **reply, int timeout_ms)
{
	return link_wait_common(l, req_id, reply, timeout_ms, false);
}

int link_poll_reply(struct link *l, uint32_t req_id, struct msg **reply, int timeout_ms)
{
	return link_wait_common(l, req_id, reply, timeout_ms, true);
}

void link_forget(struct link *l, uint32_t req_id)
{
	struct link_pending *p;

	pthread_mutex_lock(&l->mu);
	p = unlink_pending(l, req_id);
	pthread_mutex_unlock(&l->mu);
	if (p)
		msg_free(p->reply);
	free(p);
}

int link_call(struct link *l, const struct msg *req, enum msg_type expect,
	      struct msg **reply, int timeout_ms, struct errbuf *eb)
{
	struct msg *r = NULL;
	uint32_t id;
	int rc;

	if (reply)
		*reply = NULL;
	rc = link_request(l, req, &id, eb);
	if (rc < 0)
		return rc;
	rc = link_wait_reply(l, id, &r, timeout_ms);
	if (rc < 0)
		return errbuf_set(eb, rc, "%s: no reply to %s: %s", transport_name(l->t),
				  msg_type_name(req->type), strerror(-rc));
	if (r->type == MSG_ERROR) {
		struct link_peer peer = { .firmware = "peer" };
		link_get_peer(l, &peer);
		rc = errbuf_set(eb, msg_err_to_errno(r->u.error.code), "%s %s: %s: %s",
				peer.role == MSG_ROLE_STATION ? "station" : "host", peer.firmware,
				msg_err_name(r->u.error.code), r->u.error.text);
		msg_free(r);
		return rc;
	}
	if (r->type != expect) {
		rc = errbuf_set(eb, -EPROTO, "%s answered %s with %s, expected %s", transport_name(l->t),
				msg_type_name(req->type), msg_type_name(r->type), msg_type_name(expect));
		msg_free(r);
		return rc;
	}
	if (reply)
		*reply = r;
	else
		msg_free(r);
	return 0;
}

int link_recv(struct link *l, struct msg **m, int timeout_ms)
{
	struct timespec dl;
	int rc = 0;

	*m = NULL;
	deadline_after(&dl, timeout_ms);
	pthread_mutex_lock(&l->mu);
	while (!l->rxq_n && !l->stop && rc == 0) {
		if (timeout_ms == 0) {
			rc = -ETIMEDOUT;
			break;
		}
		rc = cv_wait(l, &dl, timeout_ms);
	}
	if (l->rxq_n) {
		uint64_t v;
		*m = l->rxq[l->rxq_head];
		l->rxq_head = (l->rxq_head + 1) % LINK_RXQ_MAX;
		l->rxq_n--;
		{
			long n = msg_encoded_size(*m, NULL);	/* canonical: the size it came in */
			l->rxq_bytes -= n > 0 && (size_t)n <= l->rxq_bytes ? (size_t)n : l->rxq_bytes;
		}
		if (!l->rxq_n)
			l->rxq_bytes = 0;
		if (read(l->ev_fd, &v, sizeof(v)) < 0)
			log_debug("link: event fd read failed");
		rc = 0;
		link_wake(l);	/* a refused frame may now be accepted */
	} else if (l->stop) {
		rc = -ESHUTDOWN;
	}
	pthread_mutex_unlock(&l->mu);
	return rc;
}

int link_event_fd(struct link *l)
{
	return l->ev_fd;
}

int link_reply_ok(struct link *l, uint32_t req_id)
{
	struct msg m = MSG_INIT(OK);

	m.req_id = req_id;
	return link_send(l, &m, NULL);
}

int link_reply_error(struct link *l, uint32_t req_id, enum msg_err code, const char *fmt, ...)
{
	struct msg m = MSG_INIT(ERROR);
	char text[256];
	va_list ap;

	va_start(ap, fmt);
	vsnprintf(text, sizeof(text), fmt, ap);
	va_end(ap);
	m.req_id = req_id;
	m.u.error.code = (uint16_t)code;
	m.u.error.text = text;
	return link_send(l, &m, NULL);
}
