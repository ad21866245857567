/* pairing.h - the pairing exchange of issue 11 as a transport-free state
 * machine: the station opens a window on a long press of the scan button,
 * one host runs Noise XX through it, the host user compares the station's
 * fingerprint with its label, the operator presses the button once, the
 * station puts the host's key on its allow-list and tells the host, which
 * pins the station's key. A second host during the window aborts it. Time is
 * passed in (monotonic ns), so tests need no clock.
 *
 * Messages: XX message 0 (host), 1 (station), 2 (host), then one encrypted
 * transport record from the station: "paired" (the host may pin) or, on
 * abort or timeout, nothing: the host times out. Not wired into the link. */
#ifndef COMMON_PAIRING_H
#define COMMON_PAIRING_H

#include <stddef.h>
#include <stdint.h>

#include "common/keylist.h"
#include "common/noise.h"

#define PAIR_WINDOW_NS     (60LL * 1000000000)	/* the window, from the long press */
#define PAIR_PROLOGUE      "scanstation pairing v1"
#define PAIR_DONE_TEXT     "paired"

enum pair_state {
	PAIR_CLOSED,	/* no window */
	PAIR_OPEN,	/* window open, no host yet */
	PAIR_HANDSHAKE,	/* a host sent XX message 0 */
	PAIR_CONFIRM,	/* handshake done: waiting for the operator's press */
	PAIR_PAIRED,	/* confirmed: the host is on the allow-list */
	PAIR_ABORTED,	/* a second host, a bad message or a full allow-list */
	PAIR_TIMEOUT,	/* the window ended first */
};

struct pair_station {
	enum pair_state state;
	int64_t deadline;
	uint32_t peer;			/* the host in the window (transport's id) */
	const struct noise_keypair *s;	/* the station's key (not owned) */
	struct keylist *allow;		/* the allow-list (not owned; saved by the caller) */
	struct noise_handshake *hs;
	struct noise_cipher tx, rx;
	uint8_t host_key[NOISE_KEY_LEN];
	char reason[160];		/* why it ended, for the log and the LEDs */
};

void pair_station_init(struct pair_station *ps, const struct noise_keypair *s,
		       struct keylist *allow);
/* Opens (or reopens) the window until now + PAIR_WINDOW_NS; the firmware is
 * to call it on a press of the scan button held >= 3 s (not wired yet). */
void pair_station_open(struct pair_station *ps, int64_t now);
/* A message from host `peer`. Returns 1 with a reply in out, 0 no reply,
 * -EACCES no window open, -EBUSY another host (the window is aborted),
 * -EBADMSG a bad handshake message (aborted). */
int pair_station_input(struct pair_station *ps, uint32_t peer, const uint8_t *in, size_t len,
		       int64_t now, uint8_t *out, size_t cap, size_t *outlen);
/* The operator's single press. In PAIR_CONFIRM: adds the host key under
 * `name` to the allow-list and returns 1 with the "paired" record for the
 * host in out; otherwise 0 (the press means something else). -ENOSPC if the
 * allow-list is full (aborted). */
int pair_station_button(struct pair_station *ps, const char *name, int64_t now, uint8_t *out,
			size_t cap, size_t *outlen);
/* Ends an expired window (PAIR_TIMEOUT). */
void pair_station_tick(struct pair_station *ps, int64_t now);
void pair_station_free(struct pair_station *ps);

struct pair_host {
	struct noise_handshake *hs;
	struct noise_cipher tx, rx;
	uint8_t station_key[NOISE_KEY_LEN];
	int have_station_key, done;
};

/* Starts: XX message 0 into out. 0 or -errno. */
int pair_host_start(struct pair_host *ph, const struct noise_keypair *s, uint8_t *out,
		    size_t cap, size_t *outlen);
/* The station's message 1: learns and returns its key in ph->station_key
 * and writes message 2 into out. The caller shows the fingerprint. */
int pair_host_input(struct pair_host *ph, const uint8_t *in, size_t len, uint8_t *out,
		    size_t cap, size_t *outlen);
/* The station's final record: 0 if it says "paired" (pin station_key now),
 * -EBADMSG otherwise. */
int pair_host_result(struct pair_host *ph, const uint8_t *in, size_t len);
void pair_host_free(struct pair_host *ph);

/* The host-side pin rule: 0 if `key` may be pinned as `name` (new, or the
 * same key as pinned), -EKEYREJECTED if `name` is pinned to another key. */
int pair_host_check_pin(const struct keylist *pins, const char *name,
			const uint8_t key[NOISE_KEY_LEN]);

#endif
