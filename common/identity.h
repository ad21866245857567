/* identity.h - the static X25519 key pair of a station or of a host user,
 * kept in a private file (mode 0600, created atomically and fsync'ed), and
 * its fingerprint for people to compare: the first 80 bits of SHA-256 of the
 * public key in RFC 4648 base32, four groups of four ("K3QF-7ZTM-...").
 *
 * The file is text:
 *     # scanstation identity: X25519 private key (secret; mode 0600)
 *     x25519-private <64 hex digits>
 * Station: <storage.dir>/identity/station.key (beside calibration/).
 * Host user: $XDG_CONFIG_HOME/scanfit/identity.key (else ~/.config/scanfit). */
#ifndef COMMON_IDENTITY_H
#define COMMON_IDENTITY_H

#include <stddef.h>
#include <stdint.h>

#include "common/errbuf.h"
#include "common/noise.h"

#define IDENTITY_FPR_LEN     20	/* 16 base32 digits, 3 dashes, NUL */
#define IDENTITY_STATION_DIR "identity"
#define IDENTITY_STATION_KEY "station.key"
#define IDENTITY_HOST_KEY    "identity.key"

/* Loads the key file `dir/name`, creating dir (mode 0700, and its missing
 * parents) and the file with a fresh key when there is none. Two processes
 * racing both end with the same key (the file is linked into place, never
 * overwritten). *created (may be NULL) is set to 1 when this call made it.
 * A file that is not a regular file owned by us, readable or writable by
 * group or others, or not exactly the format above is refused (-EPERM,
 * -EINVAL...) with "PATH: problem" in eb, never replaced. */
int identity_load_or_create(const char *dir, const char *name, struct noise_keypair *kp,
			    int *created, struct errbuf *eb);
/* Loads an existing key file with the same checks; -ENOENT if absent. */
int identity_load(const char *path, struct noise_keypair *kp, struct errbuf *eb);

/* The fingerprint of a public key, "XXXX-XXXX-XXXX-XXXX". */
void identity_fingerprint(const uint8_t pub[NOISE_KEY_LEN], char out[IDENTITY_FPR_LEN]);

/* Test seam: the call that links a finished key file into place (link(2));
 * a test sets it to fail as on a file system without hard links. */
extern int (*identity_link)(const char *from, const char *to);

/* The host user's scanfit configuration directory: $XDG_CONFIG_HOME/scanfit
 * if that is an absolute path (the XDG rule), else $HOME/.config/scanfit.
 * 0, or -ENOENT when neither variable is usable, -ENAMETOOLONG. */
int identity_host_dir(char *buf, size_t len);

#endif
