/* station_worker.c - the station jobs of scanfit-gtk (list, scan, download) in a worker thread that posts its events to the main loop. */
#include "host/gui/station_worker.h"

#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <glib.h>

#include "common/atomic_file.h"
#include "common/errbuf.h"
#include "common/link.h"
#include "common/msg.h"
#include "common/scanmeta.h"
#include "common/transfer.h"
#include "common/transport.h"
#include "host/station/station_client.h"
#include "host/station/usb_discover.h"
#include "host/station/usb_transport.h"

#define CONNECT_MS        5000
#define LIST_CONNECT_MS   3000
#define CALL_MS           10000
#define SCAN_TIMEOUT_S    900.0	/* as scanfit scan: a scan ends within this */
#define SCAN_LOST_S       20.0	/* ... and the station is not silent this long */
#define SCAN_POLL_S       2.0	/* ask the station's state this often while following */
#define PROGRESS_EVERY_S  0.05	/* at most this many progress events a second */

struct station_worker {
	station_event_fn fn;
	void *ctx;
	GThread *thread;
	struct station_job job;
	bool busy;		/* main loop only: set by start, cleared by DONE */
	gint cancel;		/* atomic */
	double last_progress;
};

struct delivery {
	struct station_worker *w;
	station_event_fn fn;
	void *ctx;
	struct station_event ev;
};

static gboolean deliver(gpointer data)
{
	struct delivery *d = data;

	if (d->ev.kind == STATION_EV_DONE)
		d->w->busy = false;
	d->fn(&d->ev, d->ctx);
	g_free(d);
	return G_SOURCE_REMOVE;
}

static void post(struct station_worker *w, const struct station_event *ev)
{
	struct delivery *d = g_new(struct delivery, 1);

	d->w = w;
	d->fn = w->fn;
	d->ctx = w->ctx;
	d->ev = *ev;
	g_idle_add(deliver, d);
}

static void post_text(struct station_worker *w, enum station_event_kind kind, const char *fmt, ...)
	__attribute__((format(printf, 3, 4)));
static void post_text(struct station_worker *w, enum station_event_kind kind, const char *fmt, ...)
{
	struct station_event ev = { .kind = kind };
	va_list ap;

	va_start(ap, fmt);
	vsnprintf(ev.text, sizeof(ev.text), fmt, ap);
	va_end(ap);
	post(w, &ev);
}

/* The job's last event: rc 0, -ECANCELED or the error, and what happened. */
static void post_done(struct station_worker *w, int rc, const char *fmt, ...)
	__attribute__((format(printf, 3, 4)));
static void post_done(struct station_worker *w, int rc, const char *fmt, ...)
{
	struct station_event ev = { .kind = STATION_EV_DONE, .rc = rc };
	va_list ap;

	va_start(ap, fmt);
	vsnprintf(ev.text, sizeof(ev.text), fmt, ap);
	va_end(ap);
	post(w, &ev);
}

static bool cancelled(struct station_worker *w)
{
	return g_atomic_int_get(&w->cancel) != 0;
}

static double now_s(void)
{
	return (double)g_get_monotonic_time() / 1e6;
}

/* Opens the link to one station and waits for its handshake. */
static struct link *open_where(const struct station_where *wh, int timeout_ms, struct errbuf *eb)
{
	struct link_config cfg = LINK_CONFIG_INIT(LINK_ROLE_HOST);
	struct link_trust tr;
	struct transport *t;
	struct link *l;

	if (wh->port[0]) {
		t = transport_tty_open(wh->port, STATION_DEFAULT_BAUD, eb);
	} else {
		struct usb_transport_opts uo = { .busnum = wh->busnum, .devnum = wh->devnum };

		t = usb_transport_open(&uo, eb);
	}
	if (!t)
		return NULL;
	cfg.caps = LINK_CAP_ZSTD;
	station_link_trust(&cfg, &tr);
	l = link_open(t, &cfg, eb);
	link_trust_wipe(&tr);
	if (!l)
		return NULL;
	if (link_wait_connected(l, timeout_ms, eb) < 0) {
		if (!eb->msg[0])
			errbuf_set(eb, -ETIMEDOUT, "no answer within %d ms", timeout_ms);
		link_close(l);
		return NULL;
	}
	return l;
}

/* ---- list ---------------------------------------------------------------- */

static void list_one(struct station_worker *w, const struct station_where *wh, const char *label)
{
	struct msg req = MSG_INIT(STATUS_GET), *st;
	struct station_event ev = { .kind = STATION_EV_FOUND, .where = *wh };
	struct errbuf eb = { "" };
	struct link_peer p;
	struct link *l;

	g_strlcpy(ev.name, label, sizeof(ev.name));
	l = open_where(wh, LIST_CONNECT_MS, &eb);
	if (!l) {
		snprintf(ev.text, sizeof(ev.text), "%s: no answer: %s", label, eb.msg);
		post(w, &ev);
		return;
	}
	link_get_peer(l, &p);
	if (link_call(l, &req, MSG_STATUS, &st, CALL_MS, &eb) == 0) {
		ev.found_ok = true;
		snprintf(ev.text, sizeof(ev.text), "%s: %s %s, board %s; %s%s%s; %s", label, p.product,
			 p.firmware, p.board_id, st->u.status.state_name,
			 st->u.status.homed ? ", homed" : ", not homed",
			 st->u.status.fault ? ", fault" : "",
			 st->u.status.flags & MSG_STATUS_NEEDS_CONFIRM ?
			 "a scan started here waits for the operator's button" :
			 "a scan started here starts at once");
		msg_free(st);
	} else {
		snprintf(ev.text, sizeof(ev.text), "%s: %s %s, board %s; state unknown: %s", label,
			 p.product, p.firmware, p.board_id, eb.msg);
	}
	link_close(l);
	post(w, &ev);
}

static int job_list(struct station_worker *w)
{
	struct usb_station_info *list = NULL;
	struct errbuf eb = { "" };
	size_t n = 0;
	int found = 0;

	if (usb_discover_list(0, 0, &list, &n, &eb) < 0)
		post_text(w, STATION_EV_STATUS, "USB: %s", eb.msg);
	for (size_t i = 0; i < n && !cancelled(w); i++) {
		struct station_where wh = { .busnum = list[i].busnum, .devnum = list[i].devnum };
		char label[128];

		snprintf(label, sizeof(label), "usb %03d:%03d %s", list[i].busnum, list[i].devnum,
			 list[i].serial);
		list_one(w, &wh, label);
		found++;
	}
	free(list);
	for (int i = 0; i < w->job.nports && !cancelled(w); i++) {
		struct station_where wh = { 0 };
		char label[STATION_WORKER_PATH_MAX + 16];

		snprintf(wh.port, sizeof(wh.port), "%s", w->job.ports[i]);
		snprintf(label, sizeof(label), "serial %s", w->job.ports[i]);
		list_one(w, &wh, label);
		found++;
	}
	if (cancelled(w))
		return -ECANCELED;
	return found;
}

/* ---- scan ---------------------------------------------------------------- */

struct follow {
	char prev_stored[48];	/* the last stored scan before this one */
	char scan_id[48];
	bool seen_active;
	int done;		/* 1 stored, -1 failed */
	char why[300];
};

static bool state_active(unsigned s)
{
	return s == MSG_STATE_WAIT_CONFIRM || s == MSG_STATE_SCANNING ||
	       s == MSG_STATE_STITCHING || s == MSG_STATE_SAVING;
}

/* One event from the station during a scan: shown, and its end noted. */
static void follow_event(struct station_worker *w, struct follow *f, const struct msg *ev)
{
	char nb[24];

	switch (ev->type) {
	case MSG_EV_PROGRESS: {
		struct station_event pe = { .kind = STATION_EV_PROGRESS,
					    .done = ev->u.ev_progress.done,
					    .total = ev->u.ev_progress.total };

		snprintf(pe.op, sizeof(pe.op), "%s", ev->u.ev_progress.op);
		if (now_s() - w->last_progress >= PROGRESS_EVERY_S || pe.done == pe.total) {
			w->last_progress = now_s();
			post(w, &pe);
		}
		break;
	}
	case MSG_EV_STATE:
		if (state_active(ev->u.ev_state.state))
			f->seen_active = true;
		post_text(w, STATION_EV_STATUS, "station: %s -> %s%s%s%s",
			  station_state_name(ev->u.ev_state.prev, nb, sizeof(nb)),
			  ev->u.ev_state.state_name, ev->u.ev_state.reason[0] ? " (" : "",
			  ev->u.ev_state.reason, ev->u.ev_state.reason[0] ? ")" : "");
		break;
	case MSG_EV_CONFIRM:
		if (ev->u.ev_confirm.confirm == MSG_CONFIRM_WAITING) {
			struct station_event we = { .kind = STATION_EV_WAITING,
						    .seconds = (int)(ev->u.ev_confirm.timeout_ms / 1000) };
			post(w, &we);
		} else if (ev->u.ev_confirm.confirm == MSG_CONFIRM_TIMEOUT ||
			   ev->u.ev_confirm.confirm == MSG_CONFIRM_DECLINED) {
			f->done = -1;
			snprintf(f->why, sizeof(f->why), "the station refused the remote scan: %s",
				 ev->u.ev_confirm.text[0] ? ev->u.ev_confirm.text :
				 "the operator did not press the scan button in time");
		} else if (ev->u.ev_confirm.text[0]) {
			post_text(w, STATION_EV_STATUS, "station: %s", ev->u.ev_confirm.text);
		}
		break;
	case MSG_EV_FAULT:
		f->done = -1;
		snprintf(f->why, sizeof(f->why), "station fault: %s", ev->u.ev_fault.text);
		break;
	case MSG_EV_SCAN_DONE:
		if (f->scan_id[0] && strcmp(ev->u.ev_scan_done.scan_id, f->scan_id) != 0)
			break;
		snprintf(f->scan_id, sizeof(f->scan_id), "%s", ev->u.ev_scan_done.scan_id);
		f->done = ev->u.ev_scan_done.ok ? 1 : -1;
		if (!ev->u.ev_scan_done.ok)
			snprintf(f->why, sizeof(f->why), "scan %s failed: %s", f->scan_id,
				 ev->u.ev_scan_done.text);
		break;
	default:
		break;
	}
}

/* The station's state, in case an event was lost: a new stored scan, an
 * end without one, or still running. */
static void follow_poll(struct link *l, struct follow *f)
{
	struct msg req = MSG_INIT(STATUS_GET), *st;
	struct errbuf eb = { "" };

	if (link_call(l, &req, MSG_STATUS, &st, CALL_MS, &eb) < 0)
		return;
	if (state_active(st->u.status.state)) {
		f->seen_active = true;
	} else if (st->u.status.state == MSG_STATE_FAULT || st->u.status.state == MSG_STATE_ESTOP) {
		f->done = -1;
		snprintf(f->why, sizeof(f->why), "station %s: %s", st->u.status.state_name,
			 st->u.status.fault_text);
	} else if (st->u.status.scan_id[0] && strcmp(st->u.status.scan_id, f->prev_stored) != 0) {
		f->done = 1;
		snprintf(f->scan_id, sizeof(f->scan_id), "%s", st->u.status.scan_id);
	} else if (f->seen_active && f->done == 0) {
		/* the end event (with its reason) may still be on its way */
		f->done = -2;
		snprintf(f->why, sizeof(f->why), "the scan ended without being stored (the station "
			 "is %s)", st->u.status.state_name);
	}
	msg_free(st);
}

static int job_download_on(struct station_worker *w, struct link *l, const char *id_in);

static int job_scan(struct station_worker *w)
{
	struct msg sreq = MSG_INIT(STATUS_GET), req = MSG_INIT(SCAN_START), *rep, *ev;
	struct follow f = { .done = 0 };
	struct errbuf eb = { "" };
	double deadline, next_poll, lost_since = 0, ended_at = 0;
	uint32_t id;
	struct link *l;
	int rc;

	l = open_where(&w->job.where, CONNECT_MS, &eb);
	if (!l) {
		post_done(w, -ENOTCONN, "cannot reach the station: %s", eb.msg);
		return -ENOTCONN;
	}
	rc = link_call(l, &sreq, MSG_STATUS, &rep, CALL_MS, &eb);
	if (rc < 0)
		goto fail;
	snprintf(f.prev_stored, sizeof(f.prev_stored), "%s", rep->u.status.scan_id);
	msg_free(rep);

	req.u.scan_start.range_deg = (uint16_t)(w->job.range_deg ? w->job.range_deg : 360);
	rc = link_request(l, &req, &id, &eb);
	if (rc < 0)
		goto fail;
	for (double until = now_s() + CALL_MS / 1000.0;;) {
		rc = link_poll_reply(l, id, &rep, 100);
		if (rc == 0)
			break;
		while (link_recv(l, &ev, 0) == 0) {
			follow_event(w, &f, ev);
			msg_free(ev);
		}
		if (rc != -ETIMEDOUT || now_s() > until) {
			link_forget(l, id);
			errbuf_set(&eb, rc, "no answer to the scan request: %s", strerror(-rc));
			goto fail;
		}
	}
	if (rep->type == MSG_ERROR) {
		rc = msg_err_to_errno(rep->u.error.code);
		errbuf_set(&eb, rc, "the station refused the scan: %s: %s",
			   msg_err_name(rep->u.error.code), rep->u.error.text);
		msg_free(rep);
		goto fail;
	}
	if (rep->type != MSG_SCAN_ACCEPTED) {
		rc = errbuf_set(&eb, -EPROTO, "unexpected reply %s to SCAN_START",
				msg_type_name(rep->type));
		msg_free(rep);
		goto fail;
	}
	snprintf(f.scan_id, sizeof(f.scan_id), "%s", rep->u.scan_accepted.scan_id);
	if (rep->u.scan_accepted.confirm) {
		struct station_event we = { .kind = STATION_EV_WAITING };
		post(w, &we);
	} else {
		post_text(w, STATION_EV_STATUS, "scan accepted; the arm moves");
	}
	msg_free(rep);

	deadline = now_s() + SCAN_TIMEOUT_S;
	next_poll = now_s() + SCAN_POLL_S;
	while (f.done <= 0 && !cancelled(w) && now_s() < deadline) {
		double t;

		if (f.done == -1)
			break;
		if (f.done == -2) {	/* give the reason a moment, then take the state's word */
			if (!ended_at)
				ended_at = now_s();
			else if (now_s() - ended_at > 1.5)
				break;
		}
		if (link_recv(l, &ev, 200) == 0) {
			follow_event(w, &f, ev);
			msg_free(ev);
			continue;
		}
		t = now_s();
		if (link_get_state(l) != LINK_UP) {
			if (!lost_since)
				lost_since = t;
			if (t - lost_since >= SCAN_LOST_S) {
				rc = errbuf_set(&eb, -ETIMEDOUT, "no answer from the station for %.0f s "
						"during the scan", SCAN_LOST_S);
				goto fail;
			}
			continue;
		}
		if (lost_since || t >= next_poll) {
			lost_since = 0;
			if (f.done == 0)
				follow_poll(l, &f);
			next_poll = now_s() + SCAN_POLL_S;
		}
	}
	if (cancelled(w)) {
		struct msg ab = MSG_INIT(SCAN_ABORT);

		link_call(l, &ab, MSG_OK, NULL, CALL_MS, &eb);
		link_close(l);
		post_done(w, -ECANCELED, "cancelled: the scan was aborted at the station");
		return -ECANCELED;
	}
	if (f.done < 0) {
		rc = errbuf_set(&eb, -ECONNREFUSED, "%s", f.why);
		goto fail;
	}
	if (f.done == 0) {
		rc = errbuf_set(&eb, -ETIMEDOUT, "the scan did not finish within %.0f s", SCAN_TIMEOUT_S);
		goto fail;
	}
	{
		struct station_event se = { .kind = STATION_EV_SCANNED };

		snprintf(se.scan_id, sizeof(se.scan_id), "%s", f.scan_id);
		post(w, &se);
	}
	rc = job_download_on(w, l, f.scan_id);
	link_close(l);
	return rc;
fail:
	link_close(l);
	post_done(w, rc < 0 ? rc : -EIO, "scan: %s", eb.msg);
	return rc;
}

/* ---- download ------------------------------------------------------------ */

static int download_progress(const struct transfer_progress *p, void *ctx)
{
	struct station_worker *w = ctx;

	if (now_s() - w->last_progress >= PROGRESS_EVERY_S || p->done == p->total) {
		struct station_event ev = { .kind = STATION_EV_PROGRESS, .done = p->done,
					    .total = p->total };

		snprintf(ev.op, sizeof(ev.op), "download");
		if (p->stalled_s >= 3.0)
			snprintf(ev.text, sizeof(ev.text), "no data from the station for %.0f s",
				 p->stalled_s);
		w->last_progress = now_s();
		post(w, &ev);
	}
	return cancelled(w);
}

/* The scan directory, made private (face scans are biometric data). */
static int make_scan_dir(const char *dir, struct errbuf *eb)
{
	struct stat st;

	if (g_mkdir_with_parents(dir, 0700) != 0)
		return errbuf_set(eb, -errno, "scan folder %s: %s", dir, strerror(errno));
	if (stat(dir, &st) != 0 || !S_ISDIR(st.st_mode))
		return errbuf_set(eb, -ENOTDIR, "scan folder %s is not a directory", dir);
	if (access(dir, W_OK | X_OK) != 0)
		return errbuf_set(eb, -errno, "scan folder %s: cannot write in it: %s", dir,
				  strerror(errno));
	return 0;
}

/* Downloads scan id_in ("" = newest) on an open link into the scan folder:
 * DIR/ID.ppm (verified by its SHA-256) and DIR/ID.json, the metadata written
 * only after the texture is whole. Posts DOWNLOADED then DONE. */
static int job_download_on(struct station_worker *w, struct link *l, const char *id_in)
{
	struct transfer_opts to = TRANSFER_OPTS_INIT;
	struct transfer_result res = { 0 };
	struct msg mreq = MSG_INIT(SCAN_META), *mrep = NULL;
	struct station_event ev = { .kind = STATION_EV_DOWNLOADED };
	struct errbuf eb = { "" };
	char id[48];
	int rc;

	snprintf(id, sizeof(id), "%s", id_in);
	if (!id[0] && (rc = station_latest_scan(l, id, &eb)) < 0)
		goto fail;
	if ((rc = scanmeta_check_id(id, &eb)) < 0)	/* it names our files */
		goto fail;
	if ((rc = make_scan_dir(w->job.scan_dir, &eb)) < 0)
		goto fail;
	snprintf(ev.path, sizeof(ev.path), "%s/%s.ppm", w->job.scan_dir, id);
	snprintf(ev.meta, sizeof(ev.meta), "%s/%s.json", w->job.scan_dir, id);
	snprintf(ev.scan_id, sizeof(ev.scan_id), "%s", id);
	mreq.u.scan_meta.scan_id = id;
	rc = transfer_call(l, &mreq, MSG_SCAN_META_REPLY, &mrep, &to, &eb);
	if (rc < 0)
		goto fail;
	post_text(w, STATION_EV_STATUS, "downloading %s (%.1f MB)", id,
		  mrep->u.scan_meta_reply.texture_bytes / 1e6);
	to.progress = download_progress;
	to.ctx = w;
	w->last_progress = 0;
	rc = transfer_download(l, id, ev.path, &to, &res, &eb);
	if (rc == -ECANCELED) {
		msg_free(mrep);
		post_done(w, rc, "download cancelled: %s is not written; the verified "
			  "part is kept in %s%s to resume", ev.path, ev.path, TRANSFER_PART_SUFFIX);
		return rc;
	}
	if (rc < 0)
		goto fail;
	rc = atomic_file_save(ev.meta, mrep->u.scan_meta_reply.json,
			      strlen(mrep->u.scan_meta_reply.json), 0600);
	if (rc < 0) {
		errbuf_set(&eb, rc, "%s: %s: %s (the verified texture is in %s)", ev.meta,
			   atomic_file_step(), strerror(-rc), ev.path);
		goto fail;
	}
	msg_free(mrep);
	chmod(ev.path, 0600);
	snprintf(ev.text, sizeof(ev.text), "downloaded %s: %.1f MB in %.1f s%s, SHA-256 verified",
		 id, res.bytes / 1e6, res.seconds, res.resumed_from ? " (resumed)" : "");
	post(w, &ev);
	post_done(w, 0, "%s", ev.text);
	return 0;
fail:
	msg_free(mrep);
	post_done(w, rc < 0 ? rc : -EIO, "download: %s", eb.msg[0] ? eb.msg : strerror(-rc));
	return rc;
}

static int job_download(struct station_worker *w)
{
	struct errbuf eb = { "" };
	struct link *l = open_where(&w->job.where, CONNECT_MS, &eb);
	int rc;

	if (!l) {
		post_done(w, -ENOTCONN, "cannot reach the station: %s", eb.msg);
		return -ENOTCONN;
	}
	rc = job_download_on(w, l, w->job.scan_id);
	link_close(l);
	return rc;
}

/* ---- the thread ------------------------------------------------------------ */

static gpointer worker_main(gpointer data)
{
	struct station_worker *w = data;
	int rc;

	switch (w->job.kind) {
	case STATION_JOB_LIST:
		rc = job_list(w);
		{
			struct station_event ev = { .kind = STATION_EV_DONE, .rc = rc < 0 ? rc : 0 };

			snprintf(ev.text, sizeof(ev.text), rc < 0 ? "cancelled" :
				 rc == 0 ? "no station on USB and no serial port named (--port PATH)" :
				 "%d station%s", rc, rc == 1 ? "" : "s");
			post(w, &ev);
		}
		break;
	case STATION_JOB_SCAN:
		job_scan(w);
		break;
	case STATION_JOB_DOWNLOAD:
		job_download(w);
		break;
	}
	return NULL;
}

struct station_worker *station_worker_new(station_event_fn fn, void *ctx)
{
	struct station_worker *w = g_try_new0(struct station_worker, 1);

	if (!w)
		return NULL;
	w->fn = fn;
	w->ctx = ctx;
	return w;
}

int station_worker_start(struct station_worker *w, const struct station_job *job)
{
	if (w->busy)
		return -EBUSY;
	if (w->thread) {	/* the last job posted its DONE: it is ending */
		g_thread_join(w->thread);
		w->thread = NULL;
	}
	w->job = *job;
	g_atomic_int_set(&w->cancel, 0);
	w->busy = true;
	w->thread = g_thread_try_new("station", worker_main, w, NULL);
	if (!w->thread) {
		w->busy = false;
		return -EAGAIN;
	}
	return 0;
}

void station_worker_cancel(struct station_worker *w)
{
	if (w)
		g_atomic_int_set(&w->cancel, 1);
}

bool station_worker_busy(const struct station_worker *w)
{
	return w && w->busy;
}

void station_worker_free(struct station_worker *w)
{
	if (!w)
		return;
	station_worker_cancel(w);
	if (w->thread)
		g_thread_join(w->thread);
	g_free(w);
}
