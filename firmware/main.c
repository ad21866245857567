/* main.c - scanstationd, the scanner station daemon: command line, then
 * stationd_open / stationd_run / stationd_close. */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "common/log.h"
#include "common/version.h"
#include "firmware/config.h"
#include "firmware/logsink.h"
#include "firmware/station_identity.h"
#include "firmware/stationd.h"

#define MAIN_RT_PRIORITY 50

static void usage(FILE *f)
{
	fprintf(f,
"Usage: scanstationd [OPTION]...\n"
"Drive the scanner station: arm motor, camera, scan store and host link.\n"
"\n"
"scanstationd homes the camera arm, waits for the operator's scan button (or\n"
"a host request confirmed by that button), turns the arm once around the\n"
"seated subject while capturing a slit of every camera frame, stitches the\n"
"slits into one 360-degree texture, stores it, and serves scans to the host\n"
"over its link. Any e-stop, stall, camera or storage fault disables the motor\n"
"driver and latches until a deliberate reset.\n"
"\n"
"Options:\n"
"  -c, --config FILE     read the configuration from FILE\n"
"                        (default " CONFIG_DEFAULT_PATH ")\n"
"  -l, --link DEVICE     host link device (a tty), overriding [link] device\n"
"  -s, --storage DIR     scan store directory, overriding [storage] dir\n"
"  -L, --log-level LEVEL error, warn, info or debug, overriding [log] level\n"
"  -f, --foreground      stay in the foreground (the daemon never forks;\n"
"                        accepted for init scripts and noted in the log)\n"
"      --no-realtime     do not ask for SCHED_FIFO and locked memory\n"
"      --fingerprint     print the station key's fingerprint (for its label)\n"
"                        and exit; makes the key if the station has none yet\n"
"  -h, --help            show this help and exit\n"
"  -V, --version         show the firmware version and exit\n"
"\n"
"Configuration: an INI file (see station.conf.example) naming the board's\n"
"pin map (board/boards/*.conf), motor, camera, scan, storage, link, safety\n"
"and log settings. Unknown keys, bad values and duplicate pins are errors\n"
"naming the file and line. Devices and paths are checked before use: the pin\n"
"map a regular file, the camera a V4L2 device, the link a character device\n"
"other than /dev/null and its kin (or ffs:DIR, DIR a directory), the store\n"
"a directory of its own (never /, /etc, /usr, ... nor inside them).\n"
"The host may read every key but not set the station-only ones (safety.*,\n"
"board.pinmap, camera.device, storage.dir, link.device): edit this file.\n"
"\n"
"Logging goes to stderr, or to the journal when started by systemd. Every\n"
"state change is logged at info level as 'state: OLD -> NEW (reason)'.\n"
"The daemon tells systemd READY=1 once its devices are open and sends\n"
"WATCHDOG=1 when WatchdogSec is set. SIGTERM or SIGINT stops it cleanly with\n"
"the driver disabled.\n"
"\n"
"Files:\n"
"  " CONFIG_DEFAULT_PATH "   the configuration\n"
"  /usr/share/scanstation/boards/*.conf   pin maps (rpi4, rpi5, bbb, emu)\n"
"  /var/lib/scanstation/scans/            the scan store (texture .ppm + .json)\n"
"  /var/lib/scanstation/scans/identity/station.key   the station's secret\n"
"                        X25519 key (mode 0600; made on the first start)\n"
"\n"
"Examples:\n"
"  scanstationd --config /etc/scanstation/station.conf\n"
"  scanstationd -c station.conf --link /dev/pts/3 --storage /tmp/scans -L debug\n"
"\n"
"Exit status: 0 after a clean stop, 1 if the configuration, pin map or a\n"
"device could not be used (the message says which and why), 2 for a bad\n"
"command line.\n");
}

/* --fingerprint: the configuration and --storage say where the key is. */
static int print_fingerprint(const struct stationd_opts *o)
{
	const char *path = o->config_path ? o->config_path : CONFIG_DEFAULT_PATH;
	struct station_config cfg;
	struct noise_keypair kp;
	char fpr[IDENTITY_FPR_LEN];
	struct errbuf eb = { { 0 } };
	int rc;

	config_defaults(&cfg);
	rc = config_load(path, &cfg, &eb);
	if (rc == 0 && o->storage_dir)
		rc = config_set(&cfg, "storage.dir", o->storage_dir, &eb);
	if (rc == 0)
		rc = station_identity_load(&cfg, &kp, fpr, NULL, &eb);
	noise_keypair_wipe(&kp);
	if (rc < 0) {
		fprintf(stderr, "scanstationd: %s\n", eb.msg);
		return 1;
	}
	printf("%s\n", fpr);
	return 0;
}

int main(int argc, char **argv)
{
	enum { OPT_NO_RT = 256, OPT_FINGERPRINT };
	static const struct option opts[] = {
		{ "config", required_argument, NULL, 'c' },
		{ "link", required_argument, NULL, 'l' },
		{ "storage", required_argument, NULL, 's' },
		{ "log-level", required_argument, NULL, 'L' },
		{ "foreground", no_argument, NULL, 'f' },
		{ "no-realtime", no_argument, NULL, OPT_NO_RT },
		{ "fingerprint", no_argument, NULL, OPT_FINGERPRINT },
		{ "help", no_argument, NULL, 'h' },
		{ "version", no_argument, NULL, 'V' },
		{ 0 }
	};
	struct stationd_opts o = { .rt_priority = MAIN_RT_PRIORITY };
	struct errbuf eb = { { 0 } };
	struct station *st;
	int c, rc;
	bool fingerprint = false;

	while ((c = getopt_long(argc, argv, "c:l:s:L:fhV", opts, NULL)) != -1) {
		switch (c) {
		case 'c': o.config_path = optarg; break;
		case 'l': o.link_device = optarg; break;
		case 's': o.storage_dir = optarg; break;
		case 'L':
			if (log_level_parse(optarg) < 0) {
				fprintf(stderr, "scanstationd: --log-level '%s': use error, warn, "
					"info or debug\n", optarg);
				return 2;
			}
			o.log_level = optarg;
			break;
		case 'f': o.foreground = true; break;
		case OPT_NO_RT: o.rt_priority = 0; break;
		case OPT_FINGERPRINT: fingerprint = true; break;
		case 'h': usage(stdout); return 0;
		case 'V': printf("scanstationd %s\n", FIRMWARE_VERSION); return 0;
		default:
			fprintf(stderr, "Try 'scanstationd --help' for more information.\n");
			return 2;
		}
	}
	if (optind < argc) {
		fprintf(stderr, "scanstationd: unexpected argument '%s'\n", argv[optind]);
		return 2;
	}
	if (fingerprint)
		return print_fingerprint(&o);
	logsink_install();
	st = stationd_open(&o, &eb);
	if (!st) {
		log_error("%s", eb.msg[0] ? eb.msg : "cannot start");
		return 1;
	}
	rc = stationd_run(st, &eb);
	stationd_close(st);
	if (rc < 0) {
		log_error("%s", eb.msg);
		return 1;
	}
	return 0;
}
