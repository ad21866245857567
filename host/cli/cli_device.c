/* cli_device.c - scanfit's station commands: each opens the link through
 * station_client, makes its requests and shows events and progress. */
#include "host/cli/cli_device.h"
#include "host/cli/cli.h"

#include <ctype.h>
#include <errno.h>
#include <getopt.h>
#include <limits.h>
#include <stdarg.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <signal.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <time.h>
#include <unistd.h>

#include "common/atomic_file.h"
#include "common/identity.h"
#include "common/image.h"
#include "common/log.h"
#include "common/msg.h"
#include "common/scanmeta.h"
#include "common/transfer.h"
#include "host/library/library.h"
#include "host/cli/progress.h"
#include "host/station/station_client.h"
#include "host/station/usb_discover.h"
#include "host/station/usb_transport.h"

#define DEFAULT_CONNECT_MS  5000
#define DEFAULT_CALL_MS     10000
#define HOME_TIMEOUT_MS     180000
#define SCAN_TIMEOUT_MS     900000	/* a scan must end within this (documented in --help) */
#define SCAN_LOST_S         20		/* ... and the station must not be silent this long */
#define SCAN_POLL_S         2.0		/* ask the station's state this often while following */
#define SCAN_REASON_GRACE_S 1.5		/* wait this long for the reason of an end the state showed */
#define SCAN_POLL_CALL_MS   3000
#define DOWNLOAD_STALL_NOTE_S   3.0	/* say so after this long without data */
#define DOWNLOAD_SLOW_NOTE_S    3.0	/* judge the line's speed after this long */
#define DOWNLOAD_LOSSY_NOTE_FRAMES 20	/* say "lossy" after this many corrupt frames */
#define DOWNLOAD_SPACE_MARGIN   (1u << 20)

static volatile sig_atomic_t interrupted;

static void on_sigint(int sig)
{
	(void)sig;
	interrupted = 1;
}

/* Options every station command takes. */
struct dev_opts {
	struct station_addr addr;
	int connect_ms;
	bool timeout_given;	/* --timeout: also "no progress for this long" */
	int quiet;
	int progress;		/* 0 auto (TTY), 1 always, -1 never */
	const char *subject;	/* download: import into the scan library as this subject */
	const char *library;	/* ... this library (NULL: the default, host/library/library.h) */
};

enum { OPT_BAUD = 0x100, OPT_PROGRESS, OPT_NO_PROGRESS, OPT_RANGE, OPT_COLUMNS,
       OPT_META, OPT_NO_COMPRESS, OPT_SECONDS, OPT_KEEP_RAW, OPT_NO_WAIT, OPT_PARAMS, OPT_ATTACH,
       OPT_SUBJECT, OPT_LIBRARY };

#define COMMON_LONGOPTS \
	{ "port", required_argument, NULL, 'p' }, \
	{ "usb", optional_argument, NULL, 'u' }, \
	{ "baud", required_argument, NULL, OPT_BAUD }, \
	{ "timeout", required_argument, NULL, 't' }, \
	{ "quiet", no_argument, NULL, 'q' }, \
	{ "progress", no_argument, NULL, OPT_PROGRESS }, \
	{ "no-progress", no_argument, NULL, OPT_NO_PROGRESS }, \
	{ "help", no_argument, NULL, 'h' }

#define DEV_MAX_ARGS 32	/* words besides options and the command */

/* "-3.5", "-2", "-.5", "-1e3": a value, never an option (none is a digit). */
static bool looks_negative_number(const char *s)
{
	char *end;

	if (s[0] != '-' || !(isdigit((unsigned char)s[1]) ||
			     (s[1] == '.' && isdigit((unsigned char)s[2]))))
		return false;
	strtod(s, &end);
	return *end == 0;
}

static int usage_error(const char *cmd, const char *fmt, const char *arg)
{
	fprintf(stderr, "scanfit %s: ", cmd);
	fprintf(stderr, fmt, arg);
	fprintf(stderr, "\nTry 'scanfit --help' for the usage of '%s'.\n", cmd);
	return 2;
}

/* Handles one common option; returns 1 if c was one, 0 if not, -2 on a bad value. */
static int common_opt(const char *cmd, int c, struct dev_opts *o)
{
	char *end;
	long v;

	switch (c) {
	case 'p':
		o->addr.port = optarg;
		return 1;
	case 'u':
		o->addr.usb = true;
		if (optarg && station_parse_usb_ids(optarg, &o->addr.vid, &o->addr.pid) < 0)
			return usage_error(cmd, "--usb takes VID:PID in hex (e.g. 1209:5c4e), not '%s'",
					   optarg) ? -2 : -2;
		return 1;
	case OPT_BAUD:
		v = strtol(optarg, &end, 10);
		if (*end || v < 50 || v > 12000000)
			return usage_error(cmd, "--baud takes a rate from 50 to 12000000, not '%s'",
					   optarg) ? -2 : -2;
		o->addr.baud = (uint32_t)v;
		return 1;
	case 't':
		v = strtol(optarg, &end, 10);
		if (*end || v <= 0 || v > 3600)
			return usage_error(cmd, "--timeout takes seconds from 1 to 3600, not '%s'",
					   optarg) ? -2 : -2;
		o->connect_ms = (int)v * 1000;
		o->timeout_given = true;
		return 1;
	case 'q':
		o->quiet = 1;
		o->progress = -1;
		return 1;
	case OPT_PROGRESS:
		o->progress = 1;
		return 1;
	case OPT_NO_PROGRESS:
		o->progress = -1;
		return 1;
	}
	return 0;
}

static struct link *open_station(const char *cmd, const struct dev_opts *o, int *exit_code)
{
	struct errbuf eb = { "" };
	struct link *l = station_open(&o->addr, o->connect_ms, &eb);

	if (!l) {
		fprintf(stderr, "scanfit %s: %s\n", cmd, eb.msg[0] ? eb.msg : strerror(errno));
		*exit_code = CLI_EXIT_NO_STATION;
	}
	return l;
}

/* Exit code for a failed call: refused by the station, or link trouble. */
static int call_failed(const char *cmd, int rc, const struct errbuf *eb)
{
	fprintf(stderr, "scanfit %s: %s\n", cmd, eb->msg[0] ? eb->msg : strerror(-rc));
	if (rc == -ETIMEDOUT || rc == -ECONNRESET || rc == -ESHUTDOWN || rc == -ENOTCONN ||
	    rc == -EPIPE)
		return CLI_EXIT_NO_STATION;
	return CLI_EXIT_REFUSED;
}

static void print_event(const struct msg *ev, const struct dev_opts *o)
{
	char nb[24];

	if (o->quiet)
		return;
	switch (ev->type) {
	case MSG_EV_STATE:
		if (ev->u.ev_state.reason[0])
			fprintf(stderr, "station: %s -> %s (%s)\n",
				station_state_name(ev->u.ev_state.prev, nb, sizeof(nb)),
				ev->u.ev_state.state_name, ev->u.ev_state.reason);
		else
			fprintf(stderr, "station: %s -> %s\n",
				station_state_name(ev->u.ev_state.prev, nb, sizeof(nb)),
				ev->u.ev_state.state_name);
		break;
	case MSG_EV_FAULT:
		fprintf(stderr, "station fault: %s%s\n", ev->u.ev_fault.text,
			ev->u.ev_fault.latched ? " (latched: 'scanfit reset' after fixing the cause)" : "");
		break;
	case MSG_EV_LOG:
		/* state changes come as EV_STATE too: only warnings and errors,
		 * unless -v; 'scanfit logs' shows every line */
		if (ev->u.ev_log.level <= LOG_LVL_WARN || cli_verbosity > 1)
			fprintf(stderr, "station %s: %s\n", log_level_name(ev->u.ev_log.level),
				ev->u.ev_log.text);
		break;
	default:
		break;
	}
}

/* Request + wait for the reply while showing events. on_event may return
 * non-zero to stop waiting early (the request is then forgotten). */
typedef int (*event_fn)(const struct msg *ev, void *ctx);

static int call_watching(struct link *l, const struct msg *req, enum msg_type expect,
			 struct msg **reply, int timeout_ms, event_fn on_event, void *ctx,
			 struct errbuf *eb)
{
	double deadline = progress_now() + timeout_ms / 1000.0;
	struct msg *rep = NULL, *ev;
	uint32_t id;
	int rc;

	rc = link_request(l, req, &id, eb);
	if (rc < 0)
		return rc;
	for (;;) {
		rc = link_poll_reply(l, id, &rep, 100);	/* stays pending on timeout */
		if (rc == 0)
			break;
		if (rc != -ETIMEDOUT)
			return errbuf_set(eb, rc, "lost the station while waiting: %s", strerror(-rc));
		while (link_recv(l, &ev, 0) == 0) {
			int stop = on_event ? on_event(ev, ctx) : 0;

			msg_free(ev);
			if (stop) {
				link_forget(l, id);
				return stop;
			}
		}
		if (interrupted) {
			link_forget(l, id);
			return errbuf_set(eb, -EINTR, "interrupted");
		}
		if (progress_now() > deadline) {
			link_forget(l, id);
			return errbuf_set(eb, -ETIMEDOUT, "no reply within %d s", timeout_ms / 1000);
		}
	}
	if (rep->type == MSG_ERROR) {
		rc = msg_err_to_errno(rep->u.error.code);
		errbuf_set(eb, rc, "station refused: %s: %s", msg_err_name(rep->u.error.code),
			   rep->u.error.text);
		msg_free(rep);
		return rc;
	}
	if (rep->type != expect) {
		errbuf_set(eb, -EPROTO, "unexpected reply %s to %s", msg_type_name(rep->type),
			   msg_type_name(req->type));
		msg_free(rep);
		return -EPROTO;
	}
	if (reply)
		*reply = rep;
	else
		msg_free(rep);
	return 0;
}

/* ---- status / devices ------------------------------------------------- */

/* The fingerprint of the static key a peer's HELLO named, or "none". */
static const char *peer_fingerprint(const struct link_peer *p, char fpr[IDENTITY_FPR_LEN])
{
	if (!p->has_static_key)
		return "none";
	identity_fingerprint(p->static_key, fpr);
	return fpr;
}

static int print_station(struct link *l, const char *where, FILE *f)
{
	struct msg req_i = MSG_INIT(INFO_GET), req_s = MSG_INIT(STATUS_GET), *info, *st;
	struct errbuf eb = { "" };
	struct link_peer peer;
	char nb[24], fpr[IDENTITY_FPR_LEN];
	int rc;

	rc = link_call(l, &req_i, MSG_INFO, &info, DEFAULT_CALL_MS, &eb);
	if (rc < 0)
		return call_failed("status", rc, &eb);
	rc = link_call(l, &req_s, MSG_STATUS, &st, DEFAULT_CALL_MS, &eb);
	if (rc < 0) {
		msg_free(info);
		return call_failed("status", rc, &eb);
	}
	fprintf(f, "station:   %s %s, board %s, serial %s (%s)\n", info->u.info.product,
		info->u.info.firmware, info->u.info.board_id,
		info->u.info.serial[0] ? info->u.info.serial : "-", where);
	fprintf(f, "state:     %s%s\n", st->u.status.state_name[0] ? st->u.status.state_name :
		station_state_name(st->u.status.state, nb, sizeof(nb)),
		st->u.status.homed ? ", homed" : ", not homed");
	if (st->u.status.fault)
		fprintf(f, "fault:     %s\n", st->u.status.fault_text);
	fprintf(f, "arm:       %.2f deg, motor %s, e-stop chain %s\n",
		st->u.status.angle_mdeg / 1000.0,
		st->u.status.flags & MSG_STATUS_MOTOR_ENABLED ? "enabled" : "disabled",
		st->u.status.flags & MSG_STATUS_ESTOP_CLOSED ? "closed (ok)" : "OPEN");
	fprintf(f, "remote:    host-started scans %s\n",
		st->u.status.flags & MSG_STATUS_NEEDS_CONFIRM ?
		"wait for the operator's button" : "start at once");
	fprintf(f, "storage:   %u scans, %.1f of %.1f MB free\n", info->u.info.scan_count,
		info->u.info.storage_free / 1e6, info->u.info.storage_total / 1e6);
	link_get_peer(l, &peer);
	fprintf(f, "key:       %s (as the station names it; compare with its label)\n",
		peer_fingerprint(&peer, fpr));
	msg_free(info);
	msg_free(st);
	return 0;
}

static int cmd_status(int argc, char **argv, struct dev_opts *o)
{
	struct link *l;
	int ec = 0;

	if (optind != argc)
		return usage_error(argv[0], "unexpected argument '%s'", argv[optind]);
	l = open_station(argv[0], o, &ec);
	if (!l)
		return ec;
	ec = print_station(l, station_describe(l), stdout);
	link_close(l);
	return ec;
}

/* One line per station: where, board, firmware, state, key fingerprint. */
static void device_line(struct transport *t, const char *where)
{
	struct link_config cfg = LINK_CONFIG_INIT(LINK_ROLE_HOST);
	struct msg req = MSG_INIT(STATUS_GET), *st;
	struct errbuf eb = { "" };
	struct link_peer p;
	struct link_trust tr;
	struct link *l;
	char fpr[IDENTITY_FPR_LEN];

	station_link_trust(&cfg, &tr);
	l = link_open(t, &cfg, &eb);
	link_trust_wipe(&tr);
	if (!l || link_wait_connected(l, 3000, &eb) < 0) {
		printf("%-34s  no answer: %s\n", where, eb.msg);
		link_close(l);
		return;
	}
	link_get_peer(l, &p);
	if (link_call(l, &req, MSG_STATUS, &st, DEFAULT_CALL_MS, &eb) == 0) {
		printf("%-34s  board %-14s firmware %-8s state %-10s key %s\n", where, p.board_id,
		       p.firmware, st->u.status.state_name, peer_fingerprint(&p, fpr));
		msg_free(st);
	} else {
		printf("%-34s  board %-14s firmware %-8s state unknown (%s) key %s\n", where,
		       p.board_id, p.firmware, eb.msg, peer_fingerprint(&p, fpr));
	}
	link_close(l);
}

/* This host user's key (made on first use): a problem with it is said, but
 * listing stations does not depend on it. */
static void host_key_line(const char *cmd)
{
	char dir[PATH_MAX], fpr[IDENTITY_FPR_LEN];
	struct errbuf eb = { "" };
	struct noise_keypair kp;
	int rc = identity_host_dir(dir, sizeof(dir));

	if (rc < 0) {
		fprintf(stderr, "scanfit %s: no key for this host user: neither XDG_CONFIG_HOME nor "
			"HOME is an absolute path\n", cmd);
		return;
	}
	if (identity_load_or_create(dir, IDENTITY_HOST_KEY, &kp, NULL, &eb) < 0) {
		fprintf(stderr, "scanfit %s: this host user's key: %s\n", cmd, eb.msg);
		return;
	}
	identity_fingerprint(kp.pub, fpr);
	noise_keypair_wipe(&kp);
	printf("%-34s  key %s (%s/%s)\n", "this host user", fpr, dir, IDENTITY_HOST_KEY);
}

static int cmd_devices(int argc, char **argv, struct dev_opts *o, const char **ports, int nports)
{
	struct usb_station_info *list = NULL;
	struct errbuf eb = { "" };
	size_t n = 0;
	int found = 0;

	(void)argc;
	if (usb_discover_list(o->addr.vid, o->addr.pid, &list, &n, &eb) < 0)
		fprintf(stderr, "scanfit %s: USB: %s\n", argv[0], eb.msg);
	for (size_t i = 0; i < n; i++) {
		struct usb_transport_opts uo = { .vid = o->addr.vid, .pid = o->addr.pid,
						 .busnum = list[i].busnum, .devnum = list[i].devnum };
		char where[128];
		struct transport *t;

		snprintf(where, sizeof(where), "usb %03d:%03d %s", list[i].busnum, list[i].devnum,
			 list[i].serial);
		t = usb_transport_open(&uo, &eb);
		if (!t)
			printf("%-34s  cannot open: %s\n", where, eb.msg);
		else
			device_line(t, where);
		found++;
	}
	free(list);
	for (int i = 0; i < nports; i++) {
		struct transport *t = transport_tty_open(ports[i], o->addr.baud ? o->addr.baud :
							 STATION_DEFAULT_BAUD, &eb);
		char where[64];

		snprintf(where, sizeof(where), "serial %s", ports[i]);
		if (!t)
			printf("%-34s  cannot open: %s\n", where, eb.msg);
		else
			device_line(t, where);
		found++;
	}
	host_key_line(argv[0]);
	if (!found) {
		fprintf(stderr, "scanfit %s: no station on USB; name serial ports with --port PATH\n",
			argv[0]);
		return CLI_EXIT_NO_STATION;
	}
	return 0;
}

/* ---- home / reset / abort --------------------------------------------- */

struct watch {
	const struct dev_opts *o;
	char prev_stored[48];	/* the station's last stored scan before this one */
	bool seen_active;	/* the scan was seen running (event or state) */
	bool from_state;	/* the end was learnt from STATUS, not EV_SCAN_DONE */
	struct progress bar;
	const char *op;		/* EV_PROGRESS op shown on the bar */
	char scan_id[48];
	int done_ok;		/* EV_SCAN_DONE seen: 1 ok, -1 failed */
	char done_text[256];
	int fault;
	char fault_text[256];
};

/* A state in which a scan is under way (waiting for the button included). */
static bool scan_state_active(unsigned state)
{
	return state == MSG_STATE_WAIT_CONFIRM || state == MSG_STATE_SCANNING ||
	       state == MSG_STATE_STITCHING || state == MSG_STATE_SAVING;
}

static int watch_event(const struct msg *ev, void *ctx)
{
	struct watch *w = ctx;

	if (ev->type == MSG_EV_PROGRESS && w->op &&
	    (strcmp(ev->u.ev_progress.op, w->op) == 0 || strcmp(w->op, "*") == 0)) {
		if (w->bar.total != ev->u.ev_progress.total) {
			progress_finish(&w->bar);
			progress_start(&w->bar, ev->u.ev_progress.op, ev->u.ev_progress.total,
				       w->o->progress);
		}
		progress_update(&w->bar, ev->u.ev_progress.done, 0, false);
		return 0;
	}
	if (ev->type == MSG_EV_STATE && scan_state_active(ev->u.ev_state.state))
		w->seen_active = true;
	if (ev->type == MSG_EV_STATE || ev->type == MSG_EV_LOG)
		progress_finish(&w->bar);
	if (ev->type == MSG_EV_FAULT) {
		progress_finish(&w->bar);
		w->fault = ev->u.ev_fault.fault ? ev->u.ev_fault.fault : 1;
		snprintf(w->fault_text, sizeof(w->fault_text), "%s", ev->u.ev_fault.text);
	}
	if (ev->type == MSG_EV_CONFIRM) {
		progress_finish(&w->bar);
		if (!w->o->quiet && ev->u.ev_confirm.confirm == MSG_CONFIRM_WAITING)
			fprintf(stderr, "Waiting for the operator to press the scan button at the "
				"station (%u s left)...\n", ev->u.ev_confirm.timeout_ms / 1000);
		else if (!w->o->quiet && ev->u.ev_confirm.text[0])
			fprintf(stderr, "station: %s\n", ev->u.ev_confirm.text);
		return 0;
	}
	if (ev->type == MSG_EV_SCAN_DONE && (!w->scan_id[0] ||
					     strcmp(ev->u.ev_scan_done.scan_id, w->scan_id) == 0)) {
		progress_finish(&w->bar);
		w->done_ok = ev->u.ev_scan_done.ok ? 1 : -1;
		snprintf(w->done_text, sizeof(w->done_text), "%s", ev->u.ev_scan_done.text);
		snprintf(w->scan_id, sizeof(w->scan_id), "%s", ev->u.ev_scan_done.scan_id);
		return 1;
	}
	print_event(ev, w->o);
	return 0;
}

static int simple_call(int argc, char **argv, struct dev_opts *o, enum msg_type type,
		       int timeout_ms, const char *op, const char *done_text)
{
	struct msg req = { .type = type };
	struct errbuf eb = { "" };
	struct watch w = { .o = o, .op = op };
	struct link *l;
	int ec = 0, rc;

	if (optind != argc)
		return usage_error(argv[0], "unexpected argument '%s'", argv[optind]);
	l = open_station(argv[0], o, &ec);
	if (!l)
		return ec;
	progress_start(&w.bar, op ? op : "", 0, -1);
	rc = call_watching(l, &req, MSG_OK, NULL, timeout_ms, watch_event, &w, &eb);
	progress_finish(&w.bar);
	link_close(l);
	if (rc < 0)
		return call_failed(argv[0], rc, &eb);
	if (!o->quiet)
		printf("%s\n", done_text);
	return 0;
}

/* ---- logs --------------------------------------------------------------- */

static int cmd_logs(int argc, char **argv, struct dev_opts *o, int seconds)
{
	double end = seconds > 0 ? progress_now() + seconds : 0;
	struct link *l;
	struct msg *ev;
	int ec = 0;

	if (optind != argc)
		return usage_error(argv[0], "unexpected argument '%s'", argv[optind]);
	l = open_station(argv[0], o, &ec);
	if (!l)
		return ec;
	{	/* nothing is asked here: say why nothing will come */
		struct link_peer p;

		if (link_get_peer(l, &p) == 0 && !p.paired) {
			fprintf(stderr, "scanfit %s: %s: %s\n", argv[0], station_describe(l),
				LINK_NOT_PAIRED_TEXT);
			link_close(l);
			return CLI_EXIT_REFUSED;
		}
	}
	o->quiet = 0;
	while (!interrupted && (!end || progress_now() < end)) {
		if (link_recv(l, &ev, 200) == 0) {
			if (ev->type == MSG_EV_LOG)
				printf("%s: %s\n", log_level_name(ev->u.ev_log.level), ev->u.ev_log.text);
			else if (ev->type == MSG_EV_STATE)
				printf("state: %s (%s)\n", ev->u.ev_state.state_name, ev->u.ev_state.reason);
			else if (ev->type == MSG_EV_FAULT)
				printf("fault: %s\n", ev->u.ev_fault.text);
			fflush(stdout);
			msg_free(ev);
		}
		if (link_get_state(l) == LINK_REFUSED)
			break;
	}
	link_close(l);
	return 0;
}

/* ---- config ----------------------------------------------------------- */

#define CONFIG_STATION_ONLY_MARK "  # station-only"
#define CONFIG_RESTART_MARK "  # applies at restart"

/* Is the key of len characters in the space-separated list? */
static bool config_in_list(const char *key, size_t len, const char *list)
{
	for (const char *p = list; *p;) {
		size_t n = strcspn(p, " ");

		if (n == len && strncmp(p, key, len) == 0)
			return true;
		p += n;
		p += *p == ' ';
	}
	return false;
}

/* The running value of key in the station's "key=value\n" list of keys
 * that apply at restart (MSG_CONFIG_KEY_RESTART): its line's value and
 * length, or NULL if key applies at once (or the station does not say). */
static const char *config_restart_value(const char *key, size_t klen, const char *restart,
					size_t *vlen)
{
	for (const char *l = restart; l && *l;) {
		size_t n = strcspn(l, "\n");

		if (n > klen && l[klen] == '=' && strncmp(l, key, klen) == 0) {
			*vlen = n - klen - 1;
			return l + klen + 1;
		}
		l += n;
		l += *l == '\n';
	}
	return NULL;
}

/* "key=value", marked when only the station's own station.conf sets it,
 * or when the station applies the value at its restart (with the value in
 * force until then if it differs). */
static void config_print_line(const char *key, size_t klen, const char *value, size_t vlen,
			      const char *station_only, const char *restart)
{
	size_t rlen = 0;
	const char *run = config_restart_value(key, klen, restart, &rlen);

	printf("%.*s=%.*s", (int)klen, key, (int)vlen, value);
	if (config_in_list(key, klen, station_only))
		printf("%s", CONFIG_STATION_ONLY_MARK);
	else if (run && (rlen != vlen || strncmp(run, value, vlen) != 0))
		printf("%s (running: %.*s)", CONFIG_RESTART_MARK, (int)rlen, run);
	else if (run)
		printf("%s", CONFIG_RESTART_MARK);
	printf("\n");
}

/* The "key=value\n" lines of a whole dump, each marked as above. */
static void config_print_dump(const char *dump, const char *station_only, const char *restart)
{
	for (const char *l = dump; *l;) {
		size_t n = strcspn(l, "\n"), k = strcspn(l, "=");

		if (k < n)
			config_print_line(l, k, l + k + 1, n - k - 1, station_only, restart);
		l += n;
		l += *l == '\n';
	}
}

static int cmd_config(int argc, char **argv, struct dev_opts *o)
{
	struct msg req, *rep, *restart = NULL;
	struct errbuf eb = { "" };
	struct link *l;
	int ec = 0, rc;
	const char *sub = optind < argc ? argv[optind] : "";

	if (strcmp(sub, "get") == 0 && argc - optind <= 2) {
		req = (struct msg)MSG_INIT(CONFIG_GET);
		req.u.config_get.key = argc - optind == 2 ? argv[optind + 1] : "";
	} else if (strcmp(sub, "set") == 0 && argc - optind == 3) {
		req = (struct msg)MSG_INIT(CONFIG_SET);
		req.u.config_set.key = argv[optind + 1];
		req.u.config_set.value = argv[optind + 2];
	} else {
		return usage_error(argv[0], "%s", "usage: scanfit config get [SECTION.KEY] | "
				   "config set SECTION.KEY VALUE");
	}
	l = open_station(argv[0], o, &ec);
	if (!l)
		return ec;
	rc = link_call(l, &req, MSG_CONFIG_VALUE, &rep, DEFAULT_CALL_MS, &eb);
	if (rc == 0) {
		/* Which keys apply only at restart; a station from before this
		 * query answers NOT_FOUND and its values go unmarked. */
		struct msg q = MSG_INIT(CONFIG_GET);
		struct errbuf eb2 = { "" };

		q.u.config_get.key = MSG_CONFIG_KEY_RESTART;
		if (link_call(l, &q, MSG_CONFIG_VALUE, &restart, DEFAULT_CALL_MS, &eb2) < 0)
			restart = NULL;
	}
	link_close(l);
	if (rc < 0)
		return call_failed(argv[0], rc, &eb);
	const char *rl = restart ? restart->u.config_value.value : NULL;
	if (rep->u.config_value.key[0])
		config_print_line(rep->u.config_value.key, strlen(rep->u.config_value.key),
				  rep->u.config_value.value, strlen(rep->u.config_value.value),
				  rep->u.config_value.station_only, rl);
	else
		config_print_dump(rep->u.config_value.value, rep->u.config_value.station_only, rl);
	msg_free(rep);
	msg_free(restart);
	return 0;
}

/* ---- scans ------------------------------------------------------------ */

static int list_scans(struct link *l, const char *cmd)
{
	struct errbuf eb = { "" };
	uint32_t start = 0, total = 1;
	int rc;

	printf("%-24s %-20s %6s %11s %7s %s\n", "ID", "TIME (UTC)", "RANGE", "SIZE", "DROPPED",
	       "MB");
	while (start < total) {
		struct msg req = MSG_INIT(SCAN_LIST), *rep;
		char *ids, *save = NULL;

		req.u.scan_list.start = start;
		req.u.scan_list.max = MSG_LIST_MAX;
		rc = link_call(l, &req, MSG_SCAN_LIST_REPLY, &rep, DEFAULT_CALL_MS, &eb);
		if (rc < 0)
			return call_failed(cmd, rc, &eb);
		total = rep->u.scan_list_reply.total;
		if (rep->u.scan_list_reply.count == 0) {
			msg_free(rep);
			break;
		}
		start += rep->u.scan_list_reply.count;
		ids = strdup(rep->u.scan_list_reply.ids);
		msg_free(rep);
		for (char *id = strtok_r(ids, "\n", &save); id; id = strtok_r(NULL, "\n", &save)) {
			struct msg mreq = MSG_INIT(SCAN_META), *mrep;
			struct scan_meta m;
			char when[32] = "?";

			mreq.u.scan_meta.scan_id = id;
			if (link_call(l, &mreq, MSG_SCAN_META_REPLY, &mrep, DEFAULT_CALL_MS, &eb) < 0) {
				printf("%-24s (metadata unavailable: %s)\n", id, eb.msg);
				continue;
			}
			if (scanmeta_from_json(mrep->u.scan_meta_reply.json,
					       strlen(mrep->u.scan_meta_reply.json), &m, &eb) == 0) {
				time_t t = (time_t)m.time_unix;
				struct tm tm;

				strftime(when, sizeof(when), "%Y-%m-%d %H:%M:%S", gmtime_r(&t, &tm));
				printf("%-24s %-20s %5.0f\xc2\xb0 %5ux%-5u %7u %.1f\n", id, when,
				       m.range_deg, m.columns, m.rows, m.frames_dropped,
				       mrep->u.scan_meta_reply.texture_bytes / 1e6);
			} else {
				printf("%-24s (bad metadata: %s)\n", id, eb.msg);
			}
			msg_free(mrep);
		}
		free(ids);
	}
	return 0;
}

static int cmd_scans(int argc, char **argv, struct dev_opts *o)
{
	const char *sub = optind < argc ? argv[optind] : "list";
	struct errbuf eb = { "" };
	struct link *l;
	int ec = 0, rc;

	if (!(strcmp(sub, "list") == 0 && argc - optind <= 1) &&
	    !(strcmp(sub, "delete") == 0 && argc - optind == 2))
		return usage_error(argv[0], "%s", "usage: scanfit scans [list] | scans delete ID");
	if (strcmp(sub, "delete") == 0 && scanmeta_check_id(argv[optind + 1], &eb) < 0)
		return usage_error(argv[0], "%s", eb.msg);
	l = open_station(argv[0], o, &ec);
	if (!l)
		return ec;
	if (strcmp(sub, "list") == 0) {
		ec = list_scans(l, argv[0]);
	} else {
		struct msg req = MSG_INIT(SCAN_DELETE);

		req.u.scan_delete.scan_id = argv[optind + 1];
		rc = link_call(l, &req, MSG_OK, NULL, DEFAULT_CALL_MS, &eb);
		if (rc < 0)
			ec = call_failed(argv[0], rc, &eb);
		else if (!o->quiet)
			printf("deleted %s\n", argv[optind + 1]);
	}
	link_close(l);
	return ec;
}

/* ---- scan ------------------------------------------------------------- */

/* Follows a scan started at the station (by its button): the one running
 * now, else the next one. Notes the last stored scan (w->prev_stored) so
 * that a new one can be told from it. */
static int attach_scan(struct link *l, struct watch *w, struct errbuf *eb)
{
	struct msg req = MSG_INIT(STATUS_GET), *st;
	bool running;
	int rc;

	rc = link_call(l, &req, MSG_STATUS, &st, DEFAULT_CALL_MS, eb);
	if (rc < 0)
		return rc;
	running = scan_state_active(st->u.status.state);
	w->seen_active = running;
	snprintf(w->prev_stored, sizeof(w->prev_stored), "%s", st->u.status.scan_id);
	if (!w->o->quiet)
		fprintf(stderr, running ? "following the scan running at the station (%s)\n" :
			"waiting for a scan to be started at the station (its scan button)\n",
			st->u.status.state_name);
	msg_free(st);
	return 0;
}

/* Asks the station where the scan is (after a reconnect, and every
 * SCAN_POLL_S in case an event was lost): a new stored scan (confirmed by
 * SCAN_META of its id), a fault, or still running. */
static void scan_poll_state(struct link *l, struct watch *w)
{
	struct msg req = MSG_INIT(STATUS_GET), *st;
	struct errbuf eb = { "" };

	if (link_call(l, &req, MSG_STATUS, &st, SCAN_POLL_CALL_MS, &eb) < 0)
		return;	/* the loop notices a lost link */
	if (scan_state_active(st->u.status.state)) {
		w->seen_active = true;
	} else if (st->u.status.fault || st->u.status.state == MSG_STATE_FAULT ||
		   st->u.status.state == MSG_STATE_ESTOP) {
		if (w->seen_active || st->u.status.state == MSG_STATE_FAULT) {
			w->fault = st->u.status.fault ? st->u.status.fault : 1;
			snprintf(w->fault_text, sizeof(w->fault_text), "%s", st->u.status.fault_text[0] ?
				 st->u.status.fault_text : st->u.status.state_name);
		}
	} else if (st->u.status.scan_id[0] && strcmp(st->u.status.scan_id, w->prev_stored) != 0) {
		struct msg mreq = MSG_INIT(SCAN_META), *mrep;

		mreq.u.scan_meta.scan_id = st->u.status.scan_id;
		if (link_call(l, &mreq, MSG_SCAN_META_REPLY, &mrep, SCAN_POLL_CALL_MS, &eb) == 0) {
			w->done_ok = 1;
			w->from_state = true;
			snprintf(w->scan_id, sizeof(w->scan_id), "%s", st->u.status.scan_id);
			msg_free(mrep);
		} else if (w->seen_active) {
			w->done_ok = -1;
			snprintf(w->scan_id, sizeof(w->scan_id), "%s", st->u.status.scan_id);
			snprintf(w->done_text, sizeof(w->done_text), "the station ended it but does not "
				 "have it: %s", eb.msg);
		}
	} else if (w->seen_active) {
		w->done_ok = -1;
		snprintf(w->done_text, sizeof(w->done_text), "the scan ended without being stored "
			 "(the station is %s)", st->u.status.state_name);
	}
	msg_free(st);
}

/* An event saying the station refused the remote scan (the operator did not
 * confirm, or declined): says so and returns true. */
static bool scan_refused(const struct msg *ev, const char *cmd, struct watch *w)
{
	if (ev->type != MSG_EV_CONFIRM || (ev->u.ev_confirm.confirm != MSG_CONFIRM_TIMEOUT &&
					   ev->u.ev_confirm.confirm != MSG_CONFIRM_DECLINED))
		return false;
	progress_finish(&w->bar);
	fprintf(stderr, "scanfit %s: the station refused the remote scan: %s\n", cmd,
		ev->u.ev_confirm.text[0] ? ev->u.ev_confirm.text :
		"the operator did not press the scan button in time");
	return true;
}

static int cmd_scan(int argc, char **argv, struct dev_opts *o, int range, long columns,
		    bool no_wait, bool attach)
{
	struct msg req = MSG_INIT(SCAN_START), *rep, *ev;
	struct watch w = { .o = o, .op = "*" };
	struct errbuf eb = { "" };
	double deadline, next_poll, lost_since = 0;
	uint64_t sess;
	struct link *l;
	int ec = 0, rc;

	if (optind != argc)
		return usage_error(argv[0], "unexpected argument '%s'", argv[optind]);
	l = open_station(argv[0], o, &ec);
	if (!l)
		return ec;
	signal(SIGINT, on_sigint);
	req.u.scan_start.range_deg = (uint16_t)range;
	req.u.scan_start.columns_per_rev = (uint32_t)columns;
	progress_start(&w.bar, "scan", 0, -1);
	if (attach) {
		rc = attach_scan(l, &w, &eb);
		if (rc < 0) {
			link_close(l);
			return call_failed(argv[0], rc, &eb);
		}
		goto follow;
	}
	{
		struct msg sreq = MSG_INIT(STATUS_GET), *st;

		rc = link_call(l, &sreq, MSG_STATUS, &st, DEFAULT_CALL_MS, &eb);
		if (rc < 0) {
			link_close(l);
			return call_failed(argv[0], rc, &eb);
		}
		snprintf(w.prev_stored, sizeof(w.prev_stored), "%s", st->u.status.scan_id);
		msg_free(st);
	}
	rc = call_watching(l, &req, MSG_SCAN_ACCEPTED, &rep, DEFAULT_CALL_MS, watch_event, &w, &eb);
	if (rc < 0) {
		link_close(l);
		return call_failed(argv[0], rc, &eb);
	}
	snprintf(w.scan_id, sizeof(w.scan_id), "%s", rep->u.scan_accepted.scan_id);
	if (!o->quiet) {
		char cols[48] = "the station's columns per revolution";

		if (columns)
			snprintf(cols, sizeof(cols), "%ld columns per revolution", columns);
		/* the station names the scan when it stores it (EV_SCAN_DONE) */
		fprintf(stderr, "scan%s%s accepted (%d\xc2\xb0, %s)%s\n", w.scan_id[0] ? " " : "",
			w.scan_id, range, cols, rep->u.scan_accepted.confirm ?
			"; the station needs the operator's confirmation" : "");
	}
	if (rep->u.scan_accepted.confirm && !o->quiet)
		fprintf(stderr, "Waiting for the operator to press the scan button at the station...\n");
	msg_free(rep);
	if (no_wait) {
		printf("%s\n", w.scan_id);
		link_close(l);
		return 0;
	}
follow:
	deadline = progress_now() + SCAN_TIMEOUT_MS / 1000.0;
	next_poll = progress_now() + SCAN_POLL_S;
	sess = link_session_count(l);
	while (!w.done_ok && !w.fault && !interrupted && progress_now() < deadline) {
		double now;

		if (link_recv(l, &ev, 200) == 0) {
			if (scan_refused(ev, argv[0], &w)) {
				msg_free(ev);
				link_close(l);
				return CLI_EXIT_REFUSED;
			}
			watch_event(ev, &w);
			msg_free(ev);
			continue;
		}
		now = progress_now();
		if (link_get_state(l) != LINK_UP) {
			if (!lost_since) {
				lost_since = now;
				progress_finish(&w.bar);
				if (!o->quiet)
					fprintf(stderr, "scanfit %s: lost the station; waiting up to %d s for it "
						"to come back\n", argv[0], SCAN_LOST_S);
			}
			if (now - lost_since >= SCAN_LOST_S) {
				struct errbuf why = { "" };

				link_last_error(l, &why);
				progress_finish(&w.bar);
				fprintf(stderr, "scanfit %s: gave up: no answer from the station for %d s "
					"during the scan (%s; the station daemon stopped, the station is off or "
					"the line is cut); 'scanfit scans' shows whether it was stored\n",
					argv[0], SCAN_LOST_S, why.msg[0] ? why.msg : "no session");
				link_close(l);
				return CLI_EXIT_NO_STATION;
			}
			continue;
		}
		if (lost_since || link_session_count(l) != sess || now >= next_poll) {
			if (lost_since && !o->quiet)
				fprintf(stderr, "scanfit %s: the station is back; asking it where the scan "
					"is\n", argv[0]);
			lost_since = 0;
			sess = link_session_count(l);
			scan_poll_state(l, &w);
			next_poll = progress_now() + SCAN_POLL_S;
		}
	}
	/* the state can tell of the end before the event that says why (the
	 * operator did not confirm, say): give that event a moment */
	for (double until = progress_now() + SCAN_REASON_GRACE_S;
	     w.done_ok < 0 && !w.fault && progress_now() < until;) {
		if (link_recv(l, &ev, 100) != 0)
			continue;
		if (scan_refused(ev, argv[0], &w)) {
			msg_free(ev);
			link_close(l);
			return CLI_EXIT_REFUSED;
		}
		msg_free(ev);
	}
	progress_finish(&w.bar);
	if (interrupted) {
		struct msg ab = MSG_INIT(SCAN_ABORT);

		link_call(l, &ab, MSG_OK, NULL, DEFAULT_CALL_MS, &eb);
		fprintf(stderr, "scanfit %s: interrupted; scan aborted\n", argv[0]);
		link_close(l);
		return 1;
	}
	link_close(l);
	if (w.fault) {
		fprintf(stderr, "scanfit %s: scan failed: station fault: %s\n", argv[0], w.fault_text);
		return CLI_EXIT_REFUSED;
	}
	if (w.done_ok < 0) {
		fprintf(stderr, "scanfit %s: scan %s failed: %s\n", argv[0], w.scan_id, w.done_text);
		return CLI_EXIT_REFUSED;
	}
	if (!w.done_ok) {
		fprintf(stderr, "scanfit %s: gave up: the scan did not finish within %d s\n", argv[0],
			SCAN_TIMEOUT_MS / 1000);
		return 1;
	}
	if (!o->quiet)
		fprintf(stderr, "scan stored as %s%s\n", w.scan_id, w.from_state ?
			" (learnt from the station's state: its end event was missed)" : "");
	printf("%s\n", w.scan_id);
	return 0;
}

/* ---- download --------------------------------------------------------- */

/* What the download's progress callback shows: the bar, and a line when the
 * line is slow, stalled or lossy, with the reason. */
struct dl_ui {
	struct progress bar;
	const struct dev_opts *o;
	uint32_t line_bps;	/* the serial line's raw rate, 0 unknown (USB) */
	bool said_slow, in_stall;
	uint64_t said_bad;
};

static void dl_note(struct dl_ui *u, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void dl_note(struct dl_ui *u, const char *fmt, ...)
{
	va_list ap;

	if (u->o->quiet)
		return;
	progress_finish(&u->bar);
	fprintf(stderr, "download: ");
	va_start(ap, fmt);
	vfprintf(stderr, fmt, ap);
	va_end(ap);
	fputc('\n', stderr);
}

static int download_progress(const struct transfer_progress *p, void *ctx)
{
	struct dl_ui *u = ctx;
	double left = p->rate_bps > 0 ? (p->total - p->done) / p->rate_bps : -1;

	if (p->stalled_s >= DOWNLOAD_STALL_NOTE_S && !u->in_stall) {
		u->in_stall = true;
		dl_note(u, "no data from the station for %.0f s at %.1f of %.1f MB (line cut, unplugged or "
			"station busy); asking again after %.0f s without data (--timeout)", p->stalled_s,
			p->done / 1e6, p->total / 1e6, p->stall_timeout_s);
	} else if (p->stalled_s < 1.0 && u->in_stall) {
		u->in_stall = false;
		dl_note(u, "data flowing again (%s)", p->why ? p->why : "recovered");
	}
	if (!u->said_slow && p->elapsed_s >= DOWNLOAD_SLOW_NOTE_S && p->line_rate_bps > 0 && left > 1) {
		u->said_slow = true;
		if (u->line_bps && p->line_rate_bps < 2.0 * u->line_bps)
			dl_note(u, "slow line: %.1f kB/s on a %u baud serial line (%.1f kB/s raw, %.0f%%); "
				"%.0f kB chunks; about %.0f s left", p->line_rate_bps / 1e3, u->line_bps * 10,
				u->line_bps / 1e3, 100.0 * p->line_rate_bps / u->line_bps, p->chunk / 1e3, left);
		else if (p->line_rate_bps < 1e6)
			dl_note(u, "slow line: %.1f kB/s (%.0f kB chunks); about %.0f s left",
				p->line_rate_bps / 1e3, p->chunk / 1e3, left);
	}
	if (p->bad_crc >= u->said_bad + DOWNLOAD_LOSSY_NOTE_FRAMES) {
		dl_note(u, "lossy line: %llu corrupt frames received, %llu frames sent again; the link "
			"repairs them (slower, not wrong)", (unsigned long long)p->bad_crc,
			(unsigned long long)p->retransmissions);
		u->said_bad = p->bad_crc + 10 * DOWNLOAD_LOSSY_NOTE_FRAMES;
	}
	u->bar.total = p->total;
	progress_update(&u->bar, p->done, p->rate_bps, true);
	return interrupted;
}

static bool has_ext(const char *path, const char *ext)
{
	size_t n = strlen(path), e = strlen(ext);

	return n > e && strcasecmp(path + n - e, ext) == 0;
}

/* Writes text to path atomically (common/atomic_file). */
static int write_text_file(const char *path, const char *text, struct errbuf *eb)
{
	int rc = atomic_file_save(path, text, strlen(text), 0644);

	if (rc)
		return errbuf_set(eb, rc, "%s: %s: %s", path, atomic_file_step(), strerror(-rc));
	return 0;
}

/* The texture formats download writes, by --out's extension. */
static const char *const download_exts[] = { ".png", ".tif", ".tiff", ".exr", ".ppm", ".jpg", ".jpeg", NULL };

/* The directory part of path ("." if none) into dir. */
static void path_dir(const char *path, char *dir, size_t n)
{
	const char *slash = strrchr(path, '/');

	if (!slash)
		snprintf(dir, n, ".");
	else if (slash == path)
		snprintf(dir, n, "/");
	else
		snprintf(dir, n, "%.*s", (int)(slash - path), path);
}

/* path with its directory resolved (the file itself need not exist). */
static void path_canon(const char *path, char *out, size_t n)
{
	char dir[4096], real[PATH_MAX];
	const char *base = strrchr(path, '/');

	path_dir(path, dir, sizeof(dir));
	base = base ? base + 1 : path;
	if (realpath(dir, real))
		snprintf(out, n, "%s/%s", real, base);
	else
		snprintf(out, n, "%s", path);
}

/* An output file: a regular file (or none yet) in a writable directory. */
static int check_output_path(const char *what, const char *path, struct errbuf *eb)
{
	char dir[4096];
	struct stat st;

	if (!*path)
		return errbuf_set(eb, -EINVAL, "%s: empty file name", what);
	if (path[strlen(path) - 1] == '/')
		return errbuf_set(eb, -EISDIR, "%s %s: names a directory, not a file", what, path);
	if (stat(path, &st) == 0) {
		if (S_ISDIR(st.st_mode))
			return errbuf_set(eb, -EISDIR, "%s %s: is a directory, not a file", what, path);
		if (!S_ISREG(st.st_mode))
			return errbuf_set(eb, -EINVAL, "%s %s: is a device or special file, not a regular "
					  "file (downloads are written to files)", what, path);
	}
	path_dir(path, dir, sizeof(dir));
	if (stat(dir, &st) != 0)
		return errbuf_set(eb, -errno, "%s %s: directory %s: %s", what, path, dir, strerror(errno));
	if (!S_ISDIR(st.st_mode))
		return errbuf_set(eb, -ENOTDIR, "%s %s: %s is not a directory", what, path, dir);
	if (access(dir, W_OK | X_OK) != 0)
		return errbuf_set(eb, -errno, "%s %s: cannot write in %s: %s", what, path, dir, strerror(errno));
	return 0;
}

/* Checks download's outputs before any byte moves: texture extension, the
 * texture, raw and metadata files (kinds, directories), no two the same. */
static int check_download_outputs(const char *out, const char *raw, const char *meta, struct errbuf *eb)
{
	char a[PATH_MAX + 256], b[PATH_MAX + 256], c[PATH_MAX + 256];
	bool ext_ok = false;
	struct stat so, sm;
	int rc;

	if ((rc = check_output_path("--out", out, eb)) < 0)
		return rc;
	for (int i = 0; download_exts[i]; i++)
		ext_ok |= has_ext(out, download_exts[i]);
	if (!ext_ok)
		return errbuf_set(eb, -EINVAL, "--out %s: unknown texture format; the extension must be one "
				  "of .png .tif .tiff .exr .ppm .jpg .jpeg", out);
	if ((strcmp(raw, out) && (rc = check_output_path("raw file", raw, eb)) < 0) ||
	    (rc = check_output_path("--meta", meta, eb)) < 0)
		return rc;
	path_canon(out, a, sizeof(a));
	path_canon(meta, b, sizeof(b));
	path_canon(raw, c, sizeof(c));
	if (!strcmp(a, b) || !strcmp(c, b) ||
	    (stat(out, &so) == 0 && stat(meta, &sm) == 0 && so.st_dev == sm.st_dev && so.st_ino == sm.st_ino))
		return errbuf_set(eb, -EINVAL, "--out %s and --meta %s name the same file; give two "
				  "different files", out, meta);
	return 0;
}

/* Enough free space beside raw for the bytes still to come. */
static int check_free_space(const char *raw, uint64_t total, struct errbuf *eb)
{
	char dir[4096], part[4200];
	struct statvfs vfs;
	struct stat st;
	uint64_t have = 0, need, avail;

	snprintf(part, sizeof(part), "%s%s", raw, TRANSFER_PART_SUFFIX);
	if (stat(part, &st) == 0 && S_ISREG(st.st_mode))
		have = (uint64_t)st.st_size < total ? (uint64_t)st.st_size : total;
	need = total - have + DOWNLOAD_SPACE_MARGIN;
	path_dir(raw, dir, sizeof(dir));
	if (statvfs(dir, &vfs) != 0)
		return errbuf_set(eb, -errno, "%s: %s", dir, strerror(errno));
	avail = (uint64_t)vfs.f_bavail * vfs.f_frsize;
	if (avail < need)
		return errbuf_set(eb, -ENOSPC, "%s: %.1f MB free, the download needs %.1f MB", dir,
				  avail / 1e6, need / 1e6);
	return 0;
}

/* Exit code of a failed transfer_download. */
static int download_exit(int rc, const struct transfer_result *res)
{
	if (res->local_error)
		return CLI_EXIT_OUTPUT;
	if (rc == -EBADMSG || rc == -ECANCELED)
		return CLI_EXIT_FAIL;
	if (rc == -ETIMEDOUT || rc == -ECONNRESET || rc == -ESHUTDOWN || rc == -ENOTCONN || rc == -EPIPE)
		return CLI_EXIT_NO_STATION;
	return CLI_EXIT_REFUSED;
}

/* out / meta / raw names for scan id (out and meta may be NULL: defaults). */
static void download_names(const char *id, const char *out, const char *meta_out, char *outbuf,
			   char *metabuf, char *raw, size_t n, const char **outp, const char **metap)
{
	if (!out) {
		snprintf(outbuf, n, "%s.png", id);
		out = outbuf;
	}
	if (!meta_out) {
		size_t k = strlen(out);
		const char *dot = strrchr(out, '.');

		if (dot && !strchr(dot, '/'))
			k = (size_t)(dot - out);
		snprintf(metabuf, n, "%.*s.json", (int)k, out);
		meta_out = metabuf;
	}
	if (has_ext(out, ".ppm"))
		snprintf(raw, n, "%s", out);
	else
		snprintf(raw, n, "%s.download.ppm", out);
	*outp = out;
	*metap = meta_out;
}

static int cmd_download(int argc, char **argv, struct dev_opts *o, const char *out_opt,
			const char *meta_opt, bool compress, bool keep_raw)
{
	struct transfer_opts to = TRANSFER_OPTS_INIT;
	struct transfer_result res = { 0 };
	struct msg mreq = MSG_INIT(SCAN_META), *mrep;
	struct errbuf eb = { "" };
	char id[48], raw[4096], outbuf[4096], metabuf[4096];
	const char *out, *meta_out;
	struct dl_ui ui = { .o = o };
	struct image img;
	struct link *l;
	int ec = 0, rc;

	if (argc - optind > 1)
		return usage_error(argv[0], "unexpected argument '%s'", argv[optind + 1]);
	if (optind < argc && strcmp(argv[optind], "latest") != 0 &&
	    scanmeta_check_id(argv[optind], &eb) < 0)
		return usage_error(argv[0], "%s", eb.msg);
	if (out_opt || meta_opt) {
		/* named outputs are checked before the station is even asked */
		download_names("ID", out_opt, meta_opt, outbuf, metabuf, raw, sizeof(raw), &out, &meta_out);
		if (out_opt && check_download_outputs(out, raw, meta_out, &eb) < 0)
			return cli_error(argv[0], CLI_EXIT_OUTPUT, "%s", eb.msg);
		if (!out_opt && check_output_path("--meta", meta_out, &eb) < 0)
			return cli_error(argv[0], CLI_EXIT_OUTPUT, "%s", eb.msg);
	}
	l = open_station(argv[0], o, &ec);
	if (!l)
		return ec;
	signal(SIGINT, on_sigint);
	signal(SIGXFSZ, SIG_IGN);	/* a file size limit is a write error (EFBIG), not death */
	if (optind < argc && strcmp(argv[optind], "latest") != 0) {
		snprintf(id, sizeof(id), "%s", argv[optind]);
	} else if ((rc = station_latest_scan(l, id, &eb)) < 0) {
		link_close(l);
		return call_failed(argv[0], rc, &eb);
	}
	download_names(id, out_opt, meta_opt, outbuf, metabuf, raw, sizeof(raw), &out, &meta_out);
	if (check_download_outputs(out, raw, meta_out, &eb) < 0) {
		link_close(l);
		return cli_error(argv[0], CLI_EXIT_OUTPUT, "%s", eb.msg);
	}
	if (o->timeout_given)
		to.stall_timeout_ms = o->connect_ms;
	if (!o->addr.usb && (o->addr.port || getenv(STATION_PORT_ENV)))
		ui.line_bps = to.line_bps = (o->addr.baud ? o->addr.baud : STATION_DEFAULT_BAUD) / 10;
	mreq.u.scan_meta.scan_id = id;
	rc = transfer_call(l, &mreq, MSG_SCAN_META_REPLY, &mrep, &to, &eb);
	if (rc < 0) {
		link_close(l);
		return call_failed(argv[0], rc, &eb);
	}
	if (check_free_space(raw, mrep->u.scan_meta_reply.texture_bytes, &eb) < 0) {
		msg_free(mrep);
		link_close(l);
		return cli_error(argv[0], CLI_EXIT_OUTPUT, "%s", eb.msg);
	}
	to.compress = compress;
	to.progress = download_progress;
	to.ctx = &ui;
	progress_start(&ui.bar, "download", mrep->u.scan_meta_reply.texture_bytes, o->progress);
	rc = transfer_download(l, id, raw, &to, &res, &eb);
	progress_finish(&ui.bar);
	link_close(l);
	if (rc < 0) {
		msg_free(mrep);
		if (rc == -ECANCELED)
			fprintf(stderr, "scanfit %s: interrupted; run the same command again to resume\n",
				argv[0]);
		else
			fprintf(stderr, "scanfit %s: %s\n", argv[0], eb.msg);
		return download_exit(rc, &res);
	}
	rc = write_text_file(meta_out, mrep->u.scan_meta_reply.json, &eb);
	msg_free(mrep);
	if (rc < 0)
		return cli_error(argv[0], CLI_EXIT_OUTPUT, "%s (the verified texture is in %s)", eb.msg, raw);
	if (o->subject) {
		/* the verified raw scan with its metadata, before any conversion */
		struct library *lib = library_open(o->library, NULL, &eb);
		int64_t row = 0;

		rc = lib ? library_import_scan(lib, raw, meta_out, o->subject, NULL, &row, &eb) : -errno;
		library_close(lib);
		if (rc < 0 && rc != -EEXIST)
			return cli_error(argv[0], CLI_EXIT_OUTPUT, "scan library: %s (the verified "
					 "scan is in %s and %s)", eb.msg, raw, meta_out);
		if (!o->quiet)
			fprintf(stderr, "scan library: %s as scan %lld of subject %s\n",
				rc == -EEXIST ? "already there" : "imported", (long long)row, o->subject);
	}
	if (strcmp(raw, out) != 0) {
		rc = image_read_pnm(raw, &img, &eb);
		if (rc == 0) {
			rc = image_save(out, &img, &eb);
			image_free(&img);
		}
		if (rc < 0)
			return cli_error(argv[0], CLI_EXIT_OUTPUT, "converting to %s: %s (the verified raw scan "
					 "is kept in %s)", out, eb.msg, raw);
		if (!keep_raw)
			unlink(raw);
	}
	if (!o->quiet) {
		char resumed[48] = "";

		if (res.resumed_from)
			snprintf(resumed, sizeof(resumed), ", resumed at %llu bytes",
				 (unsigned long long)res.resumed_from);
		fprintf(stderr, "downloaded %s: %.1f MB in %.1f s (%.1f MB/s%s%s), SHA-256 %s verified "
			"on disk\n", id, res.bytes / 1e6, res.seconds, res.seconds > 0 ?
			(res.bytes - res.resumed_from) / 1e6 / res.seconds : 0.0, resumed,
			res.reconnects ? ", reconnected" : "", res.sha256);
	}
	printf("%s\n%s\n", out, meta_out);
	return 0;
}

/* ---- calibrate -------------------------------------------------------- */

static const char *const calib_motor_steps[] = { "steps_per_rev", "home_offset", NULL };
static const char *const calib_camera_steps[] = { "exposure", "white_balance", "flat_field",
						   "vertical_scale", NULL };

static int calib_run(struct link *l, const char *cmd, const char *kind, const char *params,
		     struct dev_opts *o, bool *first)
{
	struct msg req = MSG_INIT(CALIB_STEP), *rep;
	struct watch w = { .o = o, .op = "calib" };
	struct errbuf eb = { "" };
	int rc;

	req.u.calib_step.kind = kind;
	req.u.calib_step.params = params ? params : "{}";
	progress_start(&w.bar, kind, 0, -1);
	if (!o->quiet)
		fprintf(stderr, "calibrating %s...\n", kind);
	rc = call_watching(l, &req, MSG_CALIB_RESULT, &rep, HOME_TIMEOUT_MS, watch_event, &w, &eb);
	progress_finish(&w.bar);
	if (rc < 0)
		return call_failed(cmd, rc, &eb);
	printf("%s\n    \"%s\": %s", *first ? "{" : ",", kind, rep->u.calib_result.json);
	*first = false;
	msg_free(rep);
	return 0;
}

static int cmd_calibrate(int argc, char **argv, struct dev_opts *o, const char *params)
{
	const char *what = optind < argc ? argv[optind] : "all";
	const char *const *lists[2] = { NULL, NULL };
	const char *single[2] = { NULL, NULL };
	bool first = true;
	struct link *l;
	int ec = 0;

	if (argc - optind > 1)
		return usage_error(argv[0], "unexpected argument '%s'", argv[optind + 1]);
	if (strcmp(what, "all") == 0) {
		lists[0] = calib_motor_steps;
		lists[1] = calib_camera_steps;
	} else if (strcmp(what, "motor") == 0) {
		lists[0] = calib_motor_steps;
	} else if (strcmp(what, "camera") == 0) {
		lists[0] = calib_camera_steps;
	} else {
		single[0] = what;
		lists[0] = single;
	}
	l = open_station(argv[0], o, &ec);
	if (!l)
		return ec;
	for (int i = 0; i < 2 && lists[i] && !ec; i++)
		for (int j = 0; lists[i][j] && !ec; j++)
			ec = calib_run(l, argv[0], lists[i][j], params, o, &first);
	if (!first)
		printf("\n}\n");
	link_close(l);
	return ec;
}

/* ---- unpair ------------------------------------------------------------ */

/* Asks the station (over the paired, encrypted session) to forget this host
 * user, then forgets the station's key here. */
static int cmd_unpair(int argc, char **argv, struct dev_opts *o)
{
	struct link_trust tr;
	struct errbuf eb = { "" };
	struct msg req = MSG_INIT(UNPAIR);
	struct link_peer p;
	struct link *l;
	char pins[4096], fpr[IDENTITY_FPR_LEN], name[KEYLIST_NAME_MAX + 1];
	int ec = 0, rc, i;

	if (optind != argc)
		return usage_error(argv[0], "unexpected argument '%s'", argv[optind]);
	l = open_station(argv[0], o, &ec);
	if (!l)
		return ec;
	link_get_peer(l, &p);
	if (!p.paired) {
		fprintf(stderr, "scanfit %s: %s: this host user is not paired with it: nothing to "
			"unpair\n", argv[0], station_describe(l));
		link_close(l);
		return CLI_EXIT_REFUSED;
	}
	rc = link_call(l, &req, MSG_OK, NULL, DEFAULT_CALL_MS, &eb);
	link_close(l);
	if (rc < 0)
		return call_failed(argv[0], rc, &eb);
	if (link_trust_load_host(&tr, pins, sizeof(pins), &eb) < 0 ||
	    (i = keylist_find_key(&tr.peers, p.static_key)) < 0) {
		fprintf(stderr, "scanfit %s: the station forgot this host, but its pin is not in "
			"%s: %s\n", argv[0], pins, eb.msg[0] ? eb.msg : "no such pin");
		return CLI_EXIT_REFUSED;
	}
	snprintf(name, sizeof(name), "%s", tr.peers.e[i].name);
	keylist_remove(&tr.peers, i);
	rc = keylist_save(pins, &tr.peers, &eb);
	link_trust_wipe(&tr);
	if (rc < 0) {
		fprintf(stderr, "scanfit %s: the station forgot this host, but %s\n", argv[0], eb.msg);
		return CLI_EXIT_REFUSED;
	}
	identity_fingerprint(p.static_key, fpr);
	printf("unpaired: station %s (key %s) no longer knows this host user, and its key is no "
	       "longer pinned in %s\n", name, fpr, pins);
	return 0;
}

/* ---- dispatch --------------------------------------------------------- */

static const char *const device_commands[] = {
	"devices", "status", "home", "logs", "config", "scans", "scan", "download",
	"abort", "reset", "calibrate", "unpair", NULL
};

bool cli_device_is_command(const char *name)
{
	for (int i = 0; device_commands[i]; i++)
		if (strcmp(name, device_commands[i]) == 0)
			return true;
	return false;
}

void cli_device_usage(FILE *f)
{
	fprintf(f,
		"Station commands (each takes the station options below):\n"
		"  devices [--port PATH]...   list stations on USB and on the given serial ports\n"
		"                             with board id, firmware version, state and the\n"
		"                             fingerprint of the key the station names (compare\n"
		"                             it with its label); then this host user's key\n"
		"  status                     station, state, arm, e-stop chain, storage\n"
		"  home                       home the arm (waits until homed)\n"
		"  logs [--seconds N]         print the station's log lines and events as they\n"
		"                             come (until Ctrl-C, or for N seconds)\n"
		"  config get [SECTION.KEY]   show one or every configuration value; keys only\n"
		"                             the station's station.conf sets end in\n"
		"                             '  # station-only' (safety.*, devices, paths);\n"
		"                             those the station takes on only when it restarts\n"
		"                             end in '  # applies at restart'\n"
		"  config set SECTION.KEY VALUE   change a value (the station checks it; a\n"
		"                             negative VALUE is a value, e.g. -3.5); refused\n"
		"                             (exit 5) for a station-only key; a value the\n"
		"                             running station cannot take on (camera size,\n"
		"                             steps, link) is saved and marked '  # applies at\n"
		"                             restart (running: OLD)'; the others are in force\n"
		"                             at once\n"
		"  scans [list]               stored scans, newest first\n"
		"  scans delete ID            delete a stored scan\n"
		"  scan [--range 360|180] [--columns N] [--no-wait]\n"
		"                             start a scan and follow it with a progress bar;\n"
		"                             if the station requires it, waits for the\n"
		"                             operator's button press (says so); prints the id.\n"
		"                             Follows the station's state too: after a lost\n"
		"                             event or a reconnect it asks the station and says\n"
		"                             'scan stored as ID' or the fault; gives up after\n"
		"                             %d s without an answer, or %d s in all\n"
		"  scan --attach              follow the scan running at the station, or the\n"
		"                             next one its operator starts, to its end\n"
		"  download [ID|latest] [--out FILE] [--meta FILE] [--no-compress] [--keep-raw]\n"
		"           [--subject ID [--library WHERE]]\n"
		"                             download a scan (resumable: run it again after an\n"
		"                             interruption), verify its SHA-256, write the texture\n"
		"                             as PNG, TIFF, EXR, JPEG or PPM by FILE's extension\n"
		"                             (default ID.png) and the metadata JSON beside it.\n"
		"                             The SHA-256 is checked on the file on disk before\n"
		"                             it is renamed into place; FILE.part is locked, so a\n"
		"                             second download to FILE is refused (naming its\n"
		"                             PID); outputs are checked first (exit 8). Chunks\n"
		"                             follow the line's rate; says when it is slow.\n"
		"                             --subject ID imports the verified scan into the\n"
		"                             scan library (scanfit library --help) as that\n"
		"                             subject's; --library WHERE names the library\n"
		"  abort                      abort the running scan\n"
		"  unpair                     end this host user's pairing with the station: it\n"
		"                             forgets this host's key, and its key is no longer\n"
		"                             pinned here (the next session is 'not paired')\n"
		"  reset                      clear a latched fault (after fixing its cause)\n"
		"  calibrate [all|motor|camera|KIND] [--params JSON]\n"
		"                             technician: motor (steps per revolution, home\n"
		"                             offset), camera (exposure, white balance, flat\n"
		"                             field, vertical scale); prints a JSON report; the\n"
		"                             station stores results and copies them into scans\n"
		"\n"
		"Station options:\n"
		"  -p, --port PATH     serial line to the station (default $%s)\n"
		"  -u, --usb[=VID:PID] the station on USB (default %04x:%04x; with neither\n"
		"                      option: the only station found on USB)\n"
		"      --baud RATE     serial rate (default %d)\n"
		"  -t, --timeout S     seconds to wait for the station to answer (default %d);\n"
		"                      download: also how long without any data before the\n"
		"                      chunks are asked again (default %d)\n"

		"  -q, --quiet         no events or progress on stderr\n"
		"      --progress, --no-progress   force the progress bar on or off (default:\n"
		"                      shown when stderr is a terminal)\n"
		"  A serial port is used by one program at a time: another gets 'port in use\n"
		"  by PID N'.\n",
		SCAN_LOST_S, SCAN_TIMEOUT_MS / 1000, STATION_PORT_ENV, STATION_USB_VID, STATION_USB_PID,
		STATION_DEFAULT_BAUD, DEFAULT_CONNECT_MS / 1000, TRANSFER_STALL_MS / 1000);
}

int cli_device_main(int argc, char **argv)
{
	static const struct option opts[] = {
		COMMON_LONGOPTS,
		{ "range", required_argument, NULL, OPT_RANGE },
		{ "columns", required_argument, NULL, OPT_COLUMNS },
		{ "out", required_argument, NULL, 'o' },
		{ "meta", required_argument, NULL, OPT_META },
		{ "no-compress", no_argument, NULL, OPT_NO_COMPRESS },
		{ "keep-raw", no_argument, NULL, OPT_KEEP_RAW },
		{ "seconds", required_argument, NULL, OPT_SECONDS },
		{ "no-wait", no_argument, NULL, OPT_NO_WAIT },
		{ "attach", no_argument, NULL, OPT_ATTACH },
		{ "params", required_argument, NULL, OPT_PARAMS },
		{ "subject", required_argument, NULL, OPT_SUBJECT },
		{ "library", required_argument, NULL, OPT_LIBRARY },
		{ 0 }
	};
	struct dev_opts o = { .connect_ms = DEFAULT_CONNECT_MS };
	const char *cmd = argv[0], *out = NULL, *meta = NULL, *params = NULL;
	const char *ports[16];
	char *words[DEV_MAX_ARGS + 2], **pos = words + 1;
	int nports = 0, npos = 0, range = 360, seconds = 0, c, r;
	long columns = 0;
	bool compress = true, keep_raw = false, no_wait = false, attach = false;
	char *end;

	/* Options may come anywhere; the other words are collected in order
	 * into pos (then argv = cmd + pos), so that a negative number such as
	 * 'config set motor.home_offset_deg -3.5' is a value, not an option,
	 * and everything after "--" is taken as it is. */
	optind = 0;	/* 0: full re-initialisation of GNU getopt (ordering mode too) */
	for (;;) {
		if (optind > 0 && optind < argc && looks_negative_number(argv[optind])) {
			if (npos >= DEV_MAX_ARGS)
				return usage_error(cmd, "more than %s arguments", "32");
			pos[npos++] = argv[optind++];
			continue;
		}
		c = getopt_long(argc, argv, "+p:u::t:qho:", opts, NULL);
		if (c == -1) {
			bool rest = optind > 0 && optind <= argc && strcmp(argv[optind - 1], "--") == 0;

			if (optind >= argc)
				break;
			do {
				if (npos >= DEV_MAX_ARGS)
					return usage_error(cmd, "more than %s arguments", "32");
				pos[npos++] = argv[optind++];
			} while (rest && optind < argc);
			if (rest)
				break;
			continue;
		}
		r = common_opt(cmd, c, &o);
		if (r < 0)
			return 2;
		if (c == 'p' && nports < 16)
			ports[nports++] = optarg;
		if (r)
			continue;
		switch (c) {
		case 'h':
			cli_device_usage(stdout);
			return 0;
		case OPT_RANGE:
			range = (int)strtol(optarg, &end, 10);
			if (*end || (range != 360 && range != 180))
				return usage_error(cmd, "--range takes 360 or 180, not '%s'", optarg);
			break;
		case OPT_COLUMNS:
			columns = strtol(optarg, &end, 10);
			if (*end || columns < 16 || columns > 65536)
				return usage_error(cmd, "--columns takes 16 to 65536, not '%s'", optarg);
			break;
		case 'o': out = optarg; break;
		case OPT_META: meta = optarg; break;
		case OPT_NO_COMPRESS: compress = false; break;
		case OPT_KEEP_RAW: keep_raw = true; break;
		case OPT_NO_WAIT: no_wait = true; break;
		case OPT_ATTACH: attach = true; break;
		case OPT_PARAMS: params = optarg; break;
		case OPT_SUBJECT: o.subject = optarg; break;
		case OPT_LIBRARY: o.library = optarg; break;
		case OPT_SECONDS:
			seconds = (int)strtol(optarg, &end, 10);
			if (*end || seconds < 0)
				return usage_error(cmd, "--seconds takes a whole number, not '%s'", optarg);
			break;
		default:
			return usage_error(cmd, "%s", "bad option");
		}
	}
	pos[npos] = NULL;
	argc = npos + 1;
	argv = pos - 1;
	argv[0] = (char *)cmd;
	optind = 1;
	if (strcmp(cmd, "devices") == 0)
		return cmd_devices(argc, argv, &o, ports, nports);
	if (strcmp(cmd, "status") == 0)
		return cmd_status(argc, argv, &o);
	if (strcmp(cmd, "home") == 0)
		return simple_call(argc, argv, &o, MSG_HOME, HOME_TIMEOUT_MS, "home", "homed");
	if (strcmp(cmd, "abort") == 0)
		return simple_call(argc, argv, &o, MSG_SCAN_ABORT, DEFAULT_CALL_MS, NULL, "aborted");
	if (strcmp(cmd, "reset") == 0)
		return simple_call(argc, argv, &o, MSG_FAULT_RESET, DEFAULT_CALL_MS, NULL,
				   "fault cleared");
	if (strcmp(cmd, "logs") == 0)
		return cmd_logs(argc, argv, &o, seconds);
	if (strcmp(cmd, "config") == 0)
		return cmd_config(argc, argv, &o);
	if (strcmp(cmd, "scans") == 0)
		return cmd_scans(argc, argv, &o);
	if (strcmp(cmd, "scan") == 0)
		return cmd_scan(argc, argv, &o, range, columns, no_wait, attach);
	if (strcmp(cmd, "download") == 0)
		return cmd_download(argc, argv, &o, out, meta, compress, keep_raw);
	if (strcmp(cmd, "calibrate") == 0)
		return cmd_calibrate(argc, argv, &o, params);
	if (strcmp(cmd, "unpair") == 0)
		return cmd_unpair(argc, argv, &o);
	return usage_error(cmd, "%s", "unknown station command");
}
