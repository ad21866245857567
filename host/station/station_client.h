/* station_client.h - how the host reaches a station: picks the transport
 * (a serial port, USB by VID:PID, or the only station found), opens the link
 * and completes the handshake. Everything after that is link_call() on the
 * returned link (common/link.h).
 */
#ifndef HOST_STATION_CLIENT_H
#define HOST_STATION_CLIENT_H

#include <stdbool.h>
#include <stdint.h>

#include "common/errbuf.h"
#include "common/link.h"
#include "common/link_trust.h"
#include "common/scanmeta.h"

#define STATION_DEFAULT_BAUD   921600
#define STATION_PORT_ENV       "SCANFIT_PORT"	/* default --port */

struct station_addr {
	const char *port;	/* serial device path, or NULL */
	bool usb;		/* --usb given */
	uint16_t vid, pid;	/* 0: the station's own ids (common/version.h) */
	uint32_t baud;		/* 0: STATION_DEFAULT_BAUD */
};

/* Parses "VID:PID" (hex, e.g. "1209:5c4e") into vid/pid; -EINVAL if malformed. */
int station_parse_usb_ids(const char *s, uint16_t *vid, uint16_t *pid);

/* Opens the link to the station named by a: the port, USB, or (neither)
 * $SCANFIT_PORT or the only station on USB. Waits up to timeout_ms for the
 * handshake. Returns the link (close with link_close) or NULL with errno:
 * ENOENT nothing found, ENOTUNIQ several stations (eb lists them), EPROTO
 * incompatible station, ETIMEDOUT no answer; eb says which and why. */
/* The host user's trust for cfg (identity and pinned stations, common/
 * link_trust.h): sessions with a pinned station are encrypted. A key that
 * cannot be loaded is said on stderr once and the link runs without (the
 * station then answers "not paired"). Wipe tr after link_open. */
void station_link_trust(struct link_config *cfg, struct link_trust *tr);
struct link *station_open(const struct station_addr *a, int timeout_ms, struct errbuf *eb);

/* The connected peer in words: "scanstation 0.1.0 (emulator)". Thread-local
 * static storage, valid until the next call in the same thread. */
const char *station_describe(struct link *l);

/* Name of a STATUS / EV_STATE state code ("ready", "scanning"...), or
 * "state N" for codes this host does not know. */
const char *station_state_name(unsigned state, char *buf, int len);

/* The newest stored scan's id into id (checked by scanmeta_check_id):
 * -ENOENT if the station has none, -EPROTO if its id is malformed or too
 * long (refused, not cut), or the call's error. Shared by the CLI and the
 * GUI's station worker. */
int station_latest_scan(struct link *l, char id[SCANMETA_ID_MAX], struct errbuf *eb);

#endif
