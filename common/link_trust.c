/* link_trust.c - loading the host user's trust (identity and pins). */
#include "common/link_trust.h"

#include <errno.h>
#include <limits.h>
#include <stdio.h>
#include <string.h>

#include "common/identity.h"

int link_trust_load_host(struct link_trust *tr, char *pin_path, size_t len, struct errbuf *eb)
{
	char dir[PATH_MAX], path[PATH_MAX + 16];
	int rc;

	memset(tr, 0, sizeof(*tr));
	if ((rc = identity_host_dir(dir, sizeof(dir))) < 0)
		return errbuf_set(eb, rc, "no key for this host user: neither XDG_CONFIG_HOME nor HOME "
				  "is usable");
	if ((rc = identity_load_or_create(dir, IDENTITY_HOST_KEY, &tr->self, NULL, eb)) < 0)
		return rc;
	snprintf(path, sizeof(path), "%s/%s", dir, LINK_TRUST_PIN_FILE);
	if ((rc = keylist_load(path, &tr->peers, eb)) < 0) {
		link_trust_wipe(tr);
		return rc;
	}
	if (pin_path)
		snprintf(pin_path, len, "%s", path);
	return 0;
}

void link_trust_wipe(struct link_trust *tr)
{
	noise_keypair_wipe(&tr->self);
	memset(&tr->peers, 0, sizeof(tr->peers));
}
