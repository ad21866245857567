/* emu_pairing.c - provisions a test bed's pairing (see emu_pairing.h). */
#include "board/emu/emu_pairing.h"

#include <errno.h>
#include <limits.h>
#include <stdbool.h>
#include <stdio.h>
#include <string.h>

#include "common/identity.h"
#include "common/keylist.h"
#include "common/link_trust.h"

/* replace: an entry of that name with another key gives way (the test
 * host user of an earlier run on the same store: the list stays bounded);
 * otherwise the new entry takes name#<key digits>. */
static int add_and_save(const char *path, const unsigned char *key, const char *name,
			bool replace, struct errbuf *eb)
{
	struct keylist kl;
	char alt[KEYLIST_NAME_MAX + 1];
	int rc, i;

	if ((rc = keylist_load(path, &kl, eb)) < 0)
		return rc;
	if (keylist_find_key(&kl, key) >= 0)
		return 0;
	i = keylist_find_name(&kl, name);
	if (i >= 0 && replace) {
		keylist_remove(&kl, i);
	} else if (i >= 0) {	/* another station of this test bed with the same board id */
		snprintf(alt, sizeof(alt), "%.50s#%02x%02x%02x%02x", name, key[0], key[1], key[2], key[3]);
		name = alt;
	}
	if ((rc = keylist_add(&kl, key, name)) < 0)
		return errbuf_set(eb, rc, "%s: cannot add %s: %s", path, name, strerror(-rc));
	return keylist_save(path, &kl, eb);
}

int emu_pair_provision(const char *store, const char *xdg, const char *board_id,
		       struct errbuf *eb)
{
	char sdir[PATH_MAX], hdir[PATH_MAX], path[PATH_MAX + 32];
	struct noise_keypair st, host;
	int rc;

	snprintf(sdir, sizeof(sdir), "%s/%s", store, IDENTITY_STATION_DIR);
	snprintf(hdir, sizeof(hdir), "%s/scanfit", xdg);
	if ((rc = identity_load_or_create(sdir, IDENTITY_STATION_KEY, &st, NULL, eb)) < 0)
		return rc;
	if ((rc = identity_load_or_create(hdir, IDENTITY_HOST_KEY, &host, NULL, eb)) < 0)
		goto out;
	snprintf(path, sizeof(path), "%s/%s", sdir, LINK_TRUST_ALLOW_FILE);
	if ((rc = add_and_save(path, host.pub, "test-host", true, eb)) < 0)
		goto out;
	snprintf(path, sizeof(path), "%s/%s", hdir, LINK_TRUST_PIN_FILE);
	rc = add_and_save(path, st.pub, board_id && *board_id ? board_id : "station", false, eb);
out:
	noise_keypair_wipe(&st);
	noise_keypair_wipe(&host);
	return rc;
}
