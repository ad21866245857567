/* cli_device.h - scanfit's station commands: devices, status, home, logs,
 * config, scans, scan, download, abort, reset, calibrate. */
#ifndef HOST_CLI_DEVICE_H
#define HOST_CLI_DEVICE_H

#include <stdbool.h>
#include <stdio.h>

/* Exit codes of the station commands beyond 0 ok, 1 failure, 2 usage. */
#define CLI_EXIT_NO_STATION  4	/* no station found / link failed */
#define CLI_EXIT_REFUSED     5	/* the station refused (fault, denied, busy) */

/* True if name is one of the station commands. */
bool cli_device_is_command(const char *name);
/* Runs one station command; argv[0] is its name. Returns the exit code. */
int cli_device_main(int argc, char **argv);
/* Writes the station commands' part of `scanfit --help`. */
void cli_device_usage(FILE *f);

#endif
