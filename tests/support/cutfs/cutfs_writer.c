/* cutfs_writer.c - the station's saves, run back to back for the power-cut
 * test (itest_cutfs) on the cut file system: scans through the scan store
 * (firmware/store.c), calibrations (calib_save), configuration changes
 * (config_save_key). After each save that returned success it prints what
 * the station would report ("stored ID", "calib VERSION", "config VALUE")
 * and flushes, so the test knows what must survive a cut. It stops at the
 * first failure (after a cut every operation fails).
 *
 * usage: cutfs_writer store DIR N SEED     N scans into the store in DIR
 *        cutfs_writer delete DIR            every scan of the store in DIR
 *                                           deleted ("deleting ID" before,
 *                                           "deleted ID" after)
 *        cutfs_writer calib DIR N           N calibrations under DIR
 *        cutfs_writer config FILE N FIRST   N values FIRST, FIRST+1, ... of
 *                                           motor.max_speed_dps into FILE
 * Exit: 0 all saved, 1 a save failed (its message on stderr), 2 usage.
 */
#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "common/errbuf.h"
#include "common/image.h"
#include "common/log.h"
#include "common/scanmeta.h"
#include "firmware/calib.h"
#include "firmware/config.h"
#include "firmware/station_priv.h"
#include "firmware/store.h"
#include "tests/support/cutfs_scan.h"

static int run_store(const char *dir, int n, uint32_t seed)
{
	struct errbuf eb = { "" };
	struct store *s = store_open(dir, 1ull << 30, &eb);

	if (!s) {
		fprintf(stderr, "cutfs_writer: %s\n", eb.msg);
		return 1;
	}
	for (int i = 0; i < n; i++) {
		struct scan_meta m;
		struct image img;
		char id[SCANMETA_ID_MAX];

		if (cutfs_scan_make(seed + (uint32_t)i, &m, &img) != 0) {
			fprintf(stderr, "cutfs_writer: out of memory\n");
			store_close(s);
			return 1;
		}
		int rc = store_save(s, &m, &img, id, &eb);

		free(img.pixels);
		if (rc) {
			fprintf(stderr, "cutfs_writer: %s\n", eb.msg);
			store_close(s);
			return 1;
		}
		printf("stored %s\n", id);
		fflush(stdout);
	}
	store_close(s);
	return 0;
}

static int run_delete(const char *dir)
{
	struct errbuf eb = { "" };
	struct store *s = store_open(dir, 1ull << 30, &eb);
	struct store_entry *e = NULL;
	size_t n = 0;
	int rc = 0;

	if (!s || store_list(s, &e, &n, &eb) != 0) {
		fprintf(stderr, "cutfs_writer: %s\n", eb.msg);
		store_close(s);
		return 1;
	}
	for (size_t i = 0; i < n && rc == 0; i++) {
		printf("deleting %s\n", e[i].id);	/* it may or may not be gone after a cut */
		fflush(stdout);
		rc = store_delete(s, e[i].id, &eb);
		if (rc)
			fprintf(stderr, "cutfs_writer: %s\n", eb.msg);
		else
			printf("deleted %s\n", e[i].id);
		fflush(stdout);
	}
	free(e);
	store_close(s);
	return rc ? 1 : 0;
}

static int run_calib(const char *dir, int n)
{
	struct station *st = calloc(1, sizeof(*st));
	struct errbuf eb = { "" };

	if (!st)
		return 1;
	config_defaults(&st->cfg);
	snprintf(st->cfg.storage.dir, sizeof(st->cfg.storage.dir), "%s", dir);
	if (calib_load(st, &eb) != 0) {
		fprintf(stderr, "cutfs_writer: %s\n", eb.msg);
		free(st);
		return 1;
	}
	for (int i = 0; i < n; i++) {
		st->calib.has_home = true;
		st->calib.home_offset_deg = (double)(st->calib.version + 1) / 1000.0;
		if (calib_save(st, &eb) != 0) {
			fprintf(stderr, "cutfs_writer: %s\n", eb.msg);
			free(st);
			return 1;
		}
		printf("calib %u\n", st->calib.version);
		fflush(stdout);
	}
	free(st);
	return 0;
}

static int run_config(const char *path, int n, int first)
{
	struct errbuf eb = { "" };

	for (int i = 0; i < n; i++) {
		char v[32];

		snprintf(v, sizeof(v), "%d", first + i);
		if (config_save_key(path, "motor.max_speed_dps", v, &eb) != 0) {
			fprintf(stderr, "cutfs_writer: %s\n", eb.msg);
			return 1;
		}
		printf("config %s\n", v);
		fflush(stdout);
	}
	return 0;
}

int main(int argc, char **argv)
{
	if (argc == 3 && !strcmp(argv[1], "delete"))
		return run_delete(argv[2]);
	if (argc < 4) {
		fprintf(stderr, "usage: cutfs_writer store DIR N SEED | delete DIR | calib DIR N | "
			"config FILE N FIRST\n");
		return 2;
	}
	log_set_level(LOG_LVL_WARN);
	if (!strcmp(argv[1], "store") && argc == 5)
		return run_store(argv[2], atoi(argv[3]), (uint32_t)strtoul(argv[4], NULL, 10));
	if (!strcmp(argv[1], "calib") && argc == 4)
		return run_calib(argv[2], atoi(argv[3]));
	if (!strcmp(argv[1], "config") && argc == 5)
		return run_config(argv[2], atoi(argv[3]), atoi(argv[4]));
	fprintf(stderr, "cutfs_writer: unknown mode or arguments\n");
	return 2;
}
