/* pty_relay.h - link test fixtures: a fault-injecting relay between two pty
 * pairs (drop, flip, duplicate and delay bytes; cut the line and reconnect)
 * and a scripted station that answers requests on a link in a thread. */
#ifndef TESTS_SUPPORT_PTY_RELAY_H
#define TESTS_SUPPORT_PTY_RELAY_H

#include <pthread.h>
#include <stdbool.h>
#include <stdint.h>

#include "common/errbuf.h"
#include "common/link.h"
#include "common/sha256.h"

struct relay_opts {
	double corrupt_rate;	/* probability per byte of flipping one bit */
	double drop_rate;	/* probability per byte of losing it */
	double dup_rate;	/* probability per byte of sending it twice */
	double delay_rate;	/* probability per read chunk of a pause */
	int delay_us;		/* length of such a pause */
	double rate_bps;	/* > 0: each direction paced to this many bytes/s (a serial line) */
	uint64_t seed;
};

struct relay_stats {
	uint64_t bytes[2];	/* forwarded a->b, b->a */
	uint64_t corrupted, dropped, duplicated, delays, cuts;
};

struct relay;

/* Creates two pty pairs and symlinks dir/a.tty and dir/b.tty to their
 * slaves (raw mode); a thread per direction forwards between the masters
 * applying the faults. Returns NULL and eb on failure. */
struct relay *relay_new(const char *dir, const struct relay_opts *o, struct errbuf *eb);
const char *relay_path(struct relay *r, int side);	/* 0: a, 1: b */
/* Cuts the line: closes both pty pairs (the ends see a hangup), waits
 * down_ms, makes new pairs and repoints the symlinks. 0 or -errno. */
int relay_cut(struct relay *r, int down_ms);
void relay_set_opts(struct relay *r, const struct relay_opts *o);
/* Stops forwarding without closing anything (a dead line: no hangup);
 * bytes wait in the ptys and flow again when unpaused. */
void relay_set_paused(struct relay *r, bool paused);
void relay_get_stats(struct relay *r, struct relay_stats *st);
void relay_free(struct relay *r);

/* A station stand-in: answers PING, INFO_GET, STATUS_GET, SCAN_META,
 * SCAN_READ (from one file) on a link; other requests get UNSUPPORTED. */
struct tstation {
	struct link *l;
	pthread_t thr;
	volatile bool stop;
	const char *scan_id;
	const char *path;
	uint64_t size;
	char sha[SHA256_HEX];
	volatile unsigned requests;
};
/* Hashes the file and starts the thread. 0 or -errno. */
int tstation_start(struct tstation *s, struct link *l, const char *scan_id, const char *path);
void tstation_stop(struct tstation *s);

/* Writes n pseudo-random bytes (seeded; compressible like a texture when
 * smooth is true) to path. 0 or -errno. */
int tfile_make(const char *path, uint64_t n, uint32_t seed, bool smooth);

#endif
