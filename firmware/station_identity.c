/* station_identity.c - the station's static X25519 key beside its scans,
 * and its allow-list of paired host users beside that. */
#include "firmware/station_identity.h"

#include <errno.h>
#include <stdio.h>

#include "common/link_trust.h"

int station_identity_load(const struct station_config *cfg, struct noise_keypair *kp,
			  char fpr[IDENTITY_FPR_LEN], int *created, struct errbuf *eb)
{
	char dir[CONFIG_PATH_MAX + sizeof(IDENTITY_STATION_DIR) + 1];
	int rc;

	if ((rc = config_check_path(cfg, "storage.dir", eb)) < 0)
		return rc;
	if (snprintf(dir, sizeof(dir), "%s/%s", cfg->storage.dir, IDENTITY_STATION_DIR) >=
	    (int)sizeof(dir))
		return errbuf_set(eb, -ENAMETOOLONG, "%s: path too long", cfg->storage.dir);
	rc = identity_load_or_create(dir, IDENTITY_STATION_KEY, kp, created, eb);
	if (rc == 0)
		identity_fingerprint(kp->pub, fpr);
	return rc;
}

int station_allowlist_load(const struct station_config *cfg, struct keylist *kl, char *path,
			   size_t len, struct errbuf *eb)
{
	char p[CONFIG_PATH_MAX + sizeof(IDENTITY_STATION_DIR) + sizeof(LINK_TRUST_ALLOW_FILE) + 2];
	int rc;

	if ((rc = config_check_path(cfg, "storage.dir", eb)) < 0)
		return rc;
	if (snprintf(p, sizeof(p), "%s/%s/%s", cfg->storage.dir, IDENTITY_STATION_DIR,
		     LINK_TRUST_ALLOW_FILE) >= (int)sizeof(p))
		return errbuf_set(eb, -ENAMETOOLONG, "%s: path too long", cfg->storage.dir);
	if (path)
		snprintf(path, len, "%s", p);
	return keylist_load(p, kl, eb);
}
