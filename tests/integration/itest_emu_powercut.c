/* itest_emu_powercut.c - the daemon killed during scan stores: the real
 * daemon on the emulated station stores small scans back to back while it
 * is killed with SIGKILL at random moments; after a restart every scan it
 * logged as stored must be listed and verify by its SHA-256, and nothing
 * listed may be torn. SIGKILL keeps the page cache, so this is a crash of
 * the daemon, not of the power: losing what was not fsynced is tested on
 * the cut file system (itest_cutfs). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <dirent.h>
#include <errno.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <cmocka.h>

#include "common/identity.h"
#include "common/sha256.h"
#include "tests/support/emu_run.h"

#define TARGET_STORES 50
#define MAX_CYCLES 120

static const char *const fast_args[] = {
	"--target", "checker", "--width", "64", "--height", "48", "--slit-x", "31",
	"--columns-per-rev", "64", "--microsteps", "2", "--max-speed", "720", "--accel", "6000",
	"--home-speed", "240", "--start-deg", "342.45",
	/* a press during a scan aborts it: press again only after the store */
	"--button-every", "0.75", NULL
};

static int count_in(const char *text, const char *needle)
{
	int n = 0;

	for (const char *p = text; p && (p = strstr(p, needle)); p += strlen(needle))
		n++;
	return n;
}

static pid_t daemon_pid(struct emu_run *r, double timeout_s)
{
	for (int i = 0; i < (int)(timeout_s * 100); i++) {
		char *rec = emu_read_text(r->record), *p = rec ? strstr(rec, "daemon started pid=") : NULL;
		pid_t pid = p ? (pid_t)atoi(p + strlen("daemon started pid=")) : 0;

		free(rec);
		if (pid > 0)
			return pid;
		usleep(10000);
	}
	return -1;
}

static void test_power_cuts(void **state)
{
	char prog[512], store[] = "/tmp/itest_emu_store_XXXXXX";
	uint32_t rng = 12345;
	int stores = 0, cycles = 0, kills_in_store = 0, nreported = 0;
	static char reported[MAX_CYCLES * 4][64];

	(void)state;
	if (!emu_run_program("scanstationd", prog, sizeof(prog)) ||
	    !emu_run_program("scanstation-emu", prog, sizeof(prog))) {
		/* programs of this tree: not built is a failure, not a skip */
		fail_msg("scanstationd or scanstation-emu not built in $BUILDDIR");
	}
	assert_non_null(mkdtemp(store));
	while (stores < TARGET_STORES && cycles < MAX_CYCLES) {
		struct emu_run r;

		assert_int_equal(emu_run_start(&r, store, fast_args), 0);
		pid_t pid = daemon_pid(&r, 5);
		assert_true(pid > 0);
		/* cut the power at a random moment of the 1st or 2nd store:
		 * 0..2.5 ms after the daemon logs that it begins stitching */
		rng = rng * 1103515245u + 12345u;
		int nth = 1 + (int)((rng >> 16) & 1);
		int delay_us = (int)((rng >> 4) % 2500);
		for (int i = 0; i < 12000; i++) {
			char *t = emu_read_text(r.log);
			int k = count_in(t, "-> stitching");
			free(t);
			if (k >= nth || !emu_run_alive(&r))
				break;
			usleep(500);
		}
		usleep((useconds_t)delay_us);
		kill(pid, SIGKILL);
		emu_run_wait_exit(&r, 10);
		emu_run_stop(&r);
		char *log = emu_read_text(r.log);
		int s = count_in(log, "state: stitching -> done");
		/* a kill after "-> stitching" without "-> done" hit a store */
		int begun = count_in(log, "-> stitching");
		kills_in_store += begun > s;
		stores += begun;
		/* what the daemon said it stored must survive */
		for (const char *p = log; p && (p = strstr(p, "scan: stored ")); p++)
			if (nreported < MAX_CYCLES * 4 &&
			    sscanf(p + strlen("scan: stored "), "%63[A-Za-z0-9_-]",
				   reported[nreported]) == 1)
				nreported++;
		free(log);
		emu_run_free(&r);
		cycles++;
		if (cycles >= 8 && stores == 0) {
			printf("no scan was stored in %d cycles: giving up\n", cycles);
			break;
		}
	}

	/* restart cleanly: the store opens (and repairs) itself, then stop */
	struct emu_run r;
	const char *args[] = { "--target", "checker", NULL };
	assert_int_equal(emu_run_start(&r, store, args), 0);
	bool up = emu_run_wait_log(&r, "state: homing -> idle", 20);
	emu_run_stop(&r);
	emu_run_free(&r);
	assert_true(up);

	static char names[512][64];
	int n = emu_list_scans(store, names, 512), ok = 0, torn = 0;
	for (int i = 0; i < n; i++) {
		struct scan_meta m;
		char p[600], hex[SHA256_HEX];
		uint8_t d[SHA256_BYTES];
		struct stat st;

		if (emu_load_scan(store, names[i], &m, NULL) != 0) {
			torn++;
			continue;
		}
		snprintf(p, sizeof(p), "%s/%s", store, m.texture_file);
		if (stat(p, &st) != 0 || (uint64_t)st.st_size != m.texture_bytes ||
		    sha256_file(p, UINT64_MAX, d) != 0) {
			torn++;
			continue;
		}
		sha256_to_hex(d, hex);
		if (strcmp(hex, m.texture_sha256) != 0)
			torn++;
		else
			ok++;
	}
	/* anything else in the store (temp files of cut stores) must be gone;
	 * the station's key directory (common/identity.h) belongs there */
	int strays = 0;
	DIR *dir = opendir(store);
	struct dirent *e;
	while (dir && (e = readdir(dir))) {
		char nm[300];
		bool known = !strcmp(e->d_name, ".") || !strcmp(e->d_name, "..") ||
			     !strcmp(e->d_name, IDENTITY_STATION_DIR);

		for (int i = 0; i < n && !known; i++) {
			snprintf(nm, sizeof(nm), "%.63s.json", names[i]);
			known = !strcmp(e->d_name, nm);
			snprintf(nm, sizeof(nm), "%.63s.ppm", names[i]);
			known |= !strcmp(e->d_name, nm);
		}
		if (!known) {
			strays++;
			printf("stray file after restart: %s\n", e->d_name);
		}
	}
	if (dir)
		closedir(dir);
	/* every scan the daemon logged as stored is listed and verifies */
	int lost = 0;
	for (int k = 0; k < nreported; k++) {
		bool found = false;

		for (int i = 0; i < n && !found; i++)
			found = !strcmp(names[i], reported[k]);
		if (!found) {
			lost++;
			printf("scan %s was logged as stored and is not listed\n", reported[k]);
		}
	}
	printf("checked: %d cycles with SIGKILL at random moments, %d scan stores begun, %d kills "
	       "between the start of stitching and the stored scan (>= %d, half the cycles); "
	       "%d scans logged as stored, after restart %d listed, %d of them lost (0), %d verify "
	       "by SHA-256, %d torn (0), %d stray files (0)\n", cycles, stores, kills_in_store,
	       cycles / 2, nreported, n, lost, ok, torn, strays);
	assert_true(stores >= TARGET_STORES);
	assert_true(kills_in_store >= cycles / 2);
	assert_true(nreported > 0);
	assert_int_equal(lost, 0);
	assert_true(n >= nreported);
	assert_int_equal(torn, 0);
	assert_int_equal(ok, n);
	assert_int_equal(strays, 0);
	char cmd[600];
	snprintf(cmd, sizeof(cmd), "rm -rf '%s'", store);
	if (system(cmd) != 0)
		printf("note: could not remove %s\n", store);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_power_cuts),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
