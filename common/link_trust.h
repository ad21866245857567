/* link_trust.h - whom a link trusts (issue 11): our static X25519 key pair
 * and the peers' static public keys (station: the allow-list of paired host
 * users; host: the pinned station keys). A link opened with a trust
 * (link_config.trust) runs Noise KK right after SYN/SYNACK with a peer whose
 * HELLO key is on the list and then carries every message as a
 * noise_channel record (PROTOCOL.md section 7); with a peer that is not on
 * it, the station answers every request with LINK_NOT_PAIRED_TEXT and sends
 * nothing else. A link without a trust is the plaintext link of old (the
 * link's own unit tests and benches). */
#ifndef COMMON_LINK_TRUST_H
#define COMMON_LINK_TRUST_H

#include <stddef.h>

#include "common/errbuf.h"
#include "common/keylist.h"
#include "common/noise.h"

/* Station: <storage.dir>/identity/<this> beside station.key. */
#define LINK_TRUST_ALLOW_FILE "allowed_hosts"
/* Host user: $XDG_CONFIG_HOME/scanfit/<this> beside identity.key. */
#define LINK_TRUST_PIN_FILE   "stations"
/* Bound into every session's KK handshake (and its session id after it). */
#define LINK_KK_PROLOGUE      "scanstation session v1"
/* The one answer an unpaired host gets to every request (ERROR DENIED). */
#define LINK_NOT_PAIRED_TEXT \
	"not paired: press and hold the scan button at the station, then run scanfit pair"

/* NOISE message kinds (msg_table.h NOISE.kind). */
enum link_noise_kind {
	LINK_NOISE_KK = 1,		/* KK message 0 (host) or 1 (station) */
	LINK_NOISE_KK_UNKNOWN = 2,	/* station: your key is not on my allow-list */
	LINK_NOISE_XX = 3,		/* pairing: XX messages and the result record */
};

struct link_trust {
	struct noise_keypair self;
	struct keylist peers;
};

/* The host user's trust: the key pair $XDG_CONFIG_HOME/scanfit/identity.key
 * (made on first use) and the pins in .../stations (none if absent).
 * pin_path (may be NULL) gets the pin file's path. 0 or -errno + eb. */
int link_trust_load_host(struct link_trust *tr, char *pin_path, size_t len, struct errbuf *eb);
void link_trust_wipe(struct link_trust *tr);

#endif
