/* emu_relay.h - the daemon's serial link as two pty pairs with a relay
 * between their masters: the daemon opens one slave, the host the other;
 * the relay can corrupt bytes (a noisy cable), pace them to a baud rate and
 * cut the line for a while. */
#ifndef BOARD_EMU_EMU_RELAY_H
#define BOARD_EMU_EMU_RELAY_H

#include <stdbool.h>
#include <stdint.h>

#include "common/errbuf.h"

struct emu_relay;

/* Opens both pairs (raw mode) and starts the relay thread. corrupt_rate:
 * probability per byte of one flipped bit (0 = clean), seed for it.
 * NULL + errno. */
struct emu_relay *emu_relay_new(double corrupt_rate, uint32_t seed, struct errbuf *eb);
void emu_relay_free(struct emu_relay *r);
/* Slave paths (owned by the relay). */
const char *emu_relay_daemon_path(const struct emu_relay *r);
const char *emu_relay_host_path(const struct emu_relay *r);
/* Bytes relayed each way and bytes corrupted. */
void emu_relay_counts(struct emu_relay *r, uint64_t *to_host, uint64_t *to_daemon,
		      uint64_t *corrupted);

/* Paces each direction to bytes_per_s (a serial line's baud / 10; 0: as
 * fast as the ptys go). */
void emu_relay_set_line_rate(struct emu_relay *r, double bytes_per_s);
/* A dead line for `seconds` from now: bytes both ways are lost, no hangup. */
void emu_relay_cut(struct emu_relay *r, double seconds);
/* True if the host's end sent a byte within the last `seconds`. */
bool emu_relay_host_active(struct emu_relay *r, double seconds);
/* Bytes lost to cuts so far. */
uint64_t emu_relay_lost(struct emu_relay *r);

#endif
