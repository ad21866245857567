/* link_io.c - the link's I/O thread: poll, read, write, timers, transport
 * reopen with back-off. */
#include <errno.h>
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <poll.h>
#include <time.h>
#include <unistd.h>

#include "common/link_priv.h"
#include "common/log.h"
#include "common/version.h"

#define READ_BUDGET          (1u << 20)

int64_t link_now_us(void)
{
	struct timespec ts;

	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (int64_t)ts.tv_sec * 1000000 + ts.tv_nsec / 1000;
}

static void try_reopen(struct link *l)
{
	struct errbuf eb = { { 0 } };
	int rc;

	if (!l->t->reopen) {
		/* Nothing to reopen: stay down until closed. */
		l->reopen_at_us = link_now_us() + 1000000;
		return;
	}
	pthread_mutex_unlock(&l->mu);
	rc = l->t->reopen(l->t, &eb);
	pthread_mutex_lock(&l->mu);
	if (rc < 0) {
		if (l->reopen_backoff_ms < l->cfg.reopen_max_ms)
			l->reopen_backoff_ms = l->reopen_backoff_ms ? l->reopen_backoff_ms * 2 : 10;
		if (l->reopen_backoff_ms > l->cfg.reopen_max_ms)
			l->reopen_backoff_ms = l->cfg.reopen_max_ms;
		l->reopen_at_us = link_now_us() + (int64_t)l->reopen_backoff_ms * 1000;
		log_debug("link %s: reopen failed: %s", transport_name(l->t), eb.msg);
		return;
	}
	l->st.reopens++;
	l->reopen_backoff_ms = 0;
	l->transport_ok = true;
	frame_decoder_reset(l->dec);
	link_out_drop(l);
	if (l->state != LINK_REFUSED)
		l->state = LINK_CONNECTING;
	l->last_syn_us = 0;
	log_info("link %s: transport reopened", transport_name(l->t));
	pthread_cond_broadcast(&l->cv);
}

static void drain_wake(struct link *l)
{
	uint64_t v;
	if (read(l->wake_fd, &v, sizeof(v)) < 0)
		return;
}

/* Reads what is available into the decoder; returns 0 or a transport error. */
static int do_read(struct link *l, int timeout_ms)
{
	size_t total = 0;

	for (;;) {
		size_t room;
		uint8_t *p = frame_decoder_space(l->dec, &room);
		ssize_t k;

		if (room < 4096 && total)
			return 0;	/* the decoder is full: parse first */
		k = l->t->read(l->t, p, room, timeout_ms);
		if (k < 0)
			return total ? 0 : (int)k;	/* report the error next round */
		if (k == 0)
			return 0;
		frame_decoder_commit(l->dec, (size_t)k);
		l->st.bytes_received += (uint64_t)k;
		total += (size_t)k;
		timeout_ms = 0;
		if (total >= READ_BUDGET)
			return 0;
	}
}

void *link_io_main(void *arg)
{
	struct link *l = arg;

	pthread_mutex_lock(&l->mu);
	while (!l->stop) {
		int64_t wait_us;
		int fd, rc, timeout_ms;
		struct pollfd pf[2];
		int nf = 0;

		if (!l->transport_ok) {
			if (link_now_us() >= l->reopen_at_us)
				try_reopen(l);
			if (!l->transport_ok) {
				int64_t w = l->reopen_at_us - link_now_us();
				struct timespec ts;
				clock_gettime(CLOCK_MONOTONIC, &ts);
				if (w < 1000)
					w = 1000;
				ts.tv_sec += w / 1000000;
				ts.tv_nsec += (w % 1000000) * 1000;
				if (ts.tv_nsec >= 1000000000) {
					ts.tv_sec++;
					ts.tv_nsec -= 1000000000;
				}
				pthread_cond_timedwait(&l->cv, &l->mu, &ts);
				continue;
			}
		}
		wait_us = link_run_timers(l);
		if (l->state == LINK_UP)
			link_fill_window(l);
		if (l->echo_pending && l->state == LINK_UP) {
			link_send_ack(l, FRAME_F_ECHO, l->echo_seq, link_line_lossy(l) ? 2 : 1);
			l->echo_pending = false;
		} else if (l->ack_pending && l->state == LINK_UP) {
			link_send_ack(l, 0, 0, link_line_lossy(l) ? 2 : 1);
		}
		fd = l->t->fd(l->t);
		pthread_mutex_unlock(&l->mu);

		rc = link_out_write(l);
		timeout_ms = (int)((wait_us + 999) / 1000);
		if (fd >= 0) {
			pf[nf++] = (struct pollfd){ .fd = fd, .events = POLLIN | (link_out_pending(l) ? POLLOUT : 0) };
			pf[nf++] = (struct pollfd){ .fd = l->wake_fd, .events = POLLIN };
			if (rc == 0 && poll(pf, (nfds_t)nf, timeout_ms) > 0) {
				if (pf[1].revents & POLLIN)
					drain_wake(l);
				if (pf[0].revents & (POLLIN | POLLHUP | POLLERR))
					rc = do_read(l, 0);
				if (rc == 0 && (pf[0].revents & POLLOUT))
					rc = link_out_write(l);
			}
		} else if (rc == 0) {
			pf[0] = (struct pollfd){ .fd = l->wake_fd, .events = POLLIN };
			if (poll(pf, 1, 0) > 0)
				drain_wake(l);
			rc = do_read(l, timeout_ms < 5 ? timeout_ms : 5);
		}

		pthread_mutex_lock(&l->mu);
		link_parse_frames(l);
		link_watch_line(l);
		if (l->state == LINK_UP)
			link_advance(l);
		link_secure_check(l);
		if (rc < 0 && !l->stop) {
			char why[96];
			snprintf(why, sizeof(why), "transport: %s", transport_strerror(rc));
			link_session_lost(l, true, why);
			log_info("link %s: transport error (%s)%s", transport_name(l->t), transport_strerror(rc),
				 l->t->reopen ? ", reopening" : ", cannot reopen");
		}
	}
	pthread_mutex_unlock(&l->mu);
	return NULL;
}

