/* station_client.c - transport selection and handshake for the host side. */
#include "host/station/station_client.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "common/msg.h"
#include "common/scanmeta.h"
#include "common/transfer.h"
#include "common/transport.h"
#include "common/version.h"
#include "host/station/usb_discover.h"
#include "host/station/usb_transport.h"

int station_parse_usb_ids(const char *s, uint16_t *vid, uint16_t *pid)
{
	char *end;
	unsigned long v, p;

	v = strtoul(s, &end, 16);
	if (end == s || *end != ':' || v > 0xffff)
		return -EINVAL;
	s = end + 1;
	p = strtoul(s, &end, 16);
	if (end == s || *end != '\0' || p > 0xffff)
		return -EINVAL;
	*vid = (uint16_t)v;
	*pid = (uint16_t)p;
	return 0;
}

/* Picks the one USB station when neither --port nor --usb was given. */
static int find_only_usb(const struct station_addr *a, struct usb_transport_opts *o,
			 struct errbuf *eb)
{
	struct usb_station_info *list = NULL;
	size_t n = 0;
	char line[160], all[480] = "";
	int rc;

	rc = usb_discover_list(a->vid, a->pid, &list, &n, eb);
	if (rc < 0)
		return rc;
	if (n == 0) {
		free(list);
		return errbuf_set(eb, -ENOENT,
				  "no station found on USB (%04x:%04x); give --port PATH for a serial "
				  "line or --usb VID:PID", a->vid ? a->vid : STATION_USB_VID,
				  a->pid ? a->pid : STATION_USB_PID);
	}
	if (n > 1) {
		for (size_t i = 0; i < n; i++) {
			usb_discover_format(&list[i], line, sizeof(line));
			if (strlen(all) + strlen(line) + 4 < sizeof(all))
				strcat(strcat(all, "\n  "), line);
		}
		free(list);
		return errbuf_set(eb, -ENOTUNIQ, "%zu stations found; choose one with --usb or "
				  "--port:%s", n, all);
	}
	o->busnum = list[0].busnum;
	o->devnum = list[0].devnum;
	free(list);
	return 0;
}

void station_link_trust(struct link_config *cfg, struct link_trust *tr)
{
	static _Atomic int said;
	struct errbuf eb = { "" };

	cfg->trust = NULL;
	if (link_trust_load_host(tr, NULL, 0, &eb) == 0) {
		cfg->trust = tr;
		return;
	}
	if (!said++)
		fprintf(stderr, "scanfit: %s (continuing unpaired)\n", eb.msg);
}

struct link *station_open(const struct station_addr *a, int timeout_ms, struct errbuf *eb)
{
	struct link_trust tr;
	struct link_config cfg = LINK_CONFIG_INIT(LINK_ROLE_HOST);
	struct usb_transport_opts uo = { .vid = a->vid, .pid = a->pid };
	const char *port = a->port;
	struct transport *t;
	struct link *l;
	int rc;

	if (!port && !a->usb)
		port = getenv(STATION_PORT_ENV);
	if (port && *port) {
		t = transport_tty_open(port, a->baud ? a->baud : STATION_DEFAULT_BAUD, eb);
	} else {
		if (!a->usb) {
			rc = find_only_usb(a, &uo, eb);
			if (rc < 0) {
				errno = -rc;
				return NULL;
			}
		}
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
	rc = link_wait_connected(l, timeout_ms, eb);
	if (rc < 0) {
		struct errbuf why = { "" };

		if (rc == -ETIMEDOUT) {
			link_last_error(l, &why);
			errbuf_set(eb, rc, "no answer from a station on %s within %d ms%s%s",
				   station_describe(l), timeout_ms, why.msg[0] ? ": " : "", why.msg);
		}
		link_close(l);
		errno = -rc;
		return NULL;
	}
	return l;
}

const char *station_describe(struct link *l)
{
	static __thread char buf[200];
	struct link_peer p;

	if (link_get_peer(l, &p) == 0)
		snprintf(buf, sizeof(buf), "%s %s (%s)", p.product, p.firmware, p.board_id);
	else
		snprintf(buf, sizeof(buf), "the station");
	return buf;
}

const char *station_state_name(unsigned state, char *buf, int len)
{
	static const char *const names[] = {
		[MSG_STATE_BOOT] = "boot", [MSG_STATE_IDLE] = "idle",
		[MSG_STATE_HOMING] = "homing", [MSG_STATE_READY] = "ready",
		[MSG_STATE_WAIT_CONFIRM] = "waiting for operator",
		[MSG_STATE_SCANNING] = "scanning", [MSG_STATE_STITCHING] = "stitching",
		[MSG_STATE_SAVING] = "saving", [MSG_STATE_CALIBRATING] = "calibrating",
		[MSG_STATE_FAULT] = "fault", [MSG_STATE_ESTOP] = "e-stop",
	};

	if (state < sizeof(names) / sizeof(names[0]) && names[state])
		return names[state];
	snprintf(buf, len, "state %u", state);
	return buf;
}

int station_latest_scan(struct link *l, char id[SCANMETA_ID_MAX], struct errbuf *eb)
{
	struct msg req = MSG_INIT(SCAN_LIST), *rep;
	size_t n;
	int rc;

	req.u.scan_list.start = 0;
	req.u.scan_list.max = 1;
	rc = transfer_call(l, &req, MSG_SCAN_LIST_REPLY, &rep, NULL, eb);
	if (rc < 0)
		return rc;
	if (rep->u.scan_list_reply.count == 0) {
		msg_free(rep);
		return errbuf_set(eb, -ENOENT, "the station has no stored scan");
	}
	n = strcspn(rep->u.scan_list_reply.ids, "\n");
	if (n >= SCANMETA_ID_MAX) {	/* refused, not cut */
		msg_free(rep);
		return errbuf_set(eb, -EPROTO, "the station's newest scan id has %zu characters, "
				  "at most %d", n, SCANMETA_ID_MAX - 1);
	}
	snprintf(id, SCANMETA_ID_MAX, "%.*s", (int)n, rep->u.scan_list_reply.ids);
	msg_free(rep);
	return scanmeta_check_id(id, eb) < 0 ? -EPROTO : 0;
}
