/* emu_dead_station.h - the emulator's stand-in on the link after the
 * station daemon died (see emu_dead_station.c). */
#ifndef BOARD_EMU_EMU_DEAD_STATION_H
#define BOARD_EMU_EMU_DEAD_STATION_H

#include <signal.h>
#include <stdint.h>

#include "common/errbuf.h"

/* How long the stand-in answers after the daemon's death. */
#define EMU_DEAD_STATION_S 15.0

/* Serves the daemon's end of the link (tty at baud) for `seconds` or until
 * *stop: a host gets "why" as the station's fault. 0 or -errno. */
int emu_dead_station_serve(const char *tty, uint32_t baud, const char *why, double seconds,
			   volatile sig_atomic_t *stop, struct errbuf *eb);

#endif
