/* emu_pairing.h - a test bed's pairing, provisioned before the station
 * starts: the state `scanfit pair` over the button window leaves behind,
 * written directly so that tests of everything else run encrypted without
 * pressing buttons (scanstation-emu --pair-host, tests/support/emu_station.sh). */
#ifndef BOARD_EMU_EMU_PAIRING_H
#define BOARD_EMU_EMU_PAIRING_H

#include "common/errbuf.h"

/* The station's key in store/identity/station.key and the host user's in
 * xdg/scanfit/identity.key (each made if absent, as their programs would);
 * the host's key on the station's allow-list (store/identity/allowed_hosts,
 * as "test-host": an earlier run's test host on the same store gives way)
 * and the station's key pinned in xdg/scanfit/stations under board_id (or
 * board_id#<8 hex digits of the key> when board_id is pinned to another
 * station of the same test). 0 or -errno + eb. */
int emu_pair_provision(const char *store, const char *xdg, const char *board_id,
		       struct errbuf *eb);

#endif
