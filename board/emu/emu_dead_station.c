/* emu_dead_station.c - what the emulated station's line says after its
 * daemon died: a stand-in on the daemon's end of the link that reports
 * "station daemon stopped: ..." (STATUS in fault, an EV_FAULT to each new
 * session, every other request refused with that text) for a while, so that
 * a host following a scan learns why the station went silent. */
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "board/emu/emu_dead_station.h"
#include "common/link.h"
#include "common/transport.h"

static double mono_s(void)
{
	struct timespec ts;

	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (double)ts.tv_sec + ts.tv_nsec / 1e9;
}

static void answer(struct link *l, const struct msg *m, const char *why)
{
	struct msg r;

	if (m->type == MSG_STATUS_GET) {
		r = (struct msg)MSG_INIT(STATUS);
		r.req_id = m->req_id;
		r.u.status.state = MSG_STATE_FAULT;
		r.u.status.state_name = "fault";
		r.u.status.fault = 1;
		r.u.status.fault_text = why;
		r.u.status.scan_id = "";
		link_send(l, &r, NULL);
	} else if (m->type == MSG_PING) {
		r = (struct msg)MSG_INIT(PONG);
		r.req_id = m->req_id;
		r.u.pong.nonce = m->u.ping.nonce;
		link_send(l, &r, NULL);
	} else if (m->req_id) {
		link_reply_error(l, m->req_id, MSG_ERR_FAULT, "%s", why);
	}
}

int emu_dead_station_serve(const char *tty, uint32_t baud, const char *why, double seconds,
			   volatile sig_atomic_t *stop, struct errbuf *eb)
{
	struct link_config cfg = LINK_CONFIG_INIT(LINK_ROLE_STATION);
	struct transport *t = transport_tty_open(tty, baud, eb);
	double end = mono_s() + seconds;
	uint64_t told = 0;
	struct link *l;

	if (!t)
		return -errno;
	cfg.board_id = "emu-station";
	l = link_open(t, &cfg, eb);
	if (!l)
		return -errno;
	while (!*stop && mono_s() < end) {
		struct msg *m;
		uint64_t sess = link_session_count(l);

		if (sess != told && link_get_state(l) == LINK_UP) {
			struct msg ev = MSG_INIT(EV_FAULT);

			ev.u.ev_fault.fault = 1;
			ev.u.ev_fault.latched = 0;	/* no reset helps: the daemon must be started again */
			ev.u.ev_fault.text = why;
			if (link_send(l, &ev, NULL) == 0)
				told = sess;
		}
		if (link_recv(l, &m, 100) == 0) {
			answer(l, m, why);
			msg_free(m);
		}
	}
	link_close(l);
	return 0;
}
