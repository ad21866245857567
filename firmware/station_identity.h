/* station_identity.h - the station's static key: loaded at start, or made on
 * the first, under <storage.dir>/identity/ (see common/identity.h). */
#ifndef FIRMWARE_STATION_IDENTITY_H
#define FIRMWARE_STATION_IDENTITY_H

#include "common/errbuf.h"
#include "common/identity.h"
#include "common/keylist.h"
#include "firmware/config.h"

/* Checks storage.dir like every other use of it (never a system directory),
 * then loads or creates the key. fpr gets its fingerprint, *created (may be
 * NULL) 1 if this call made the key. 0 or -errno with the reason in eb. */
int station_identity_load(const struct station_config *cfg, struct noise_keypair *kp,
			  char fpr[IDENTITY_FPR_LEN], int *created, struct errbuf *eb);

/* The allow-list of paired host users, <storage.dir>/identity/allowed_hosts
 * (common/keylist.h; none yet is an empty list). path (may be NULL) gets
 * its path. 0 or -errno with the reason in eb. */
int station_allowlist_load(const struct station_config *cfg, struct keylist *kl, char *path,
			   size_t len, struct errbuf *eb);

#endif
