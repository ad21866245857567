/* cli_library.h - what the two files of "scanfit library" share
 * (host/cli/cli_library.c: options, dispatch, queries; host/cli/cli_library_files.c:
 * import, export, delete, verify, gc). */
#ifndef HOST_CLI_LIBRARY_H
#define HOST_CLI_LIBRARY_H

#include <stdint.h>

#include <cjson/cJSON.h>

#include "common/errbuf.h"
#include "host/library/library.h"

#define LIB_CMD "library"

struct lib_opts {
	const char *where, *store, *subject, *station, *fingerprint, *who, *out, *fields;
	int json;
	int64_t from, to, limit, scan, session, min_age;
	double max_rms;
};

/* The error message for a library call's rc: exit 3 for bad input, 1 else. */
int cli_library_fail(int rc, const struct errbuf *eb);
/* A scan as the JSON object list/search/show print (caller owns it). */
cJSON *cli_library_scan_json(const struct library_scan *s);
/* Prints j to stdout and frees it. */
void cli_library_print_json(cJSON *j);

/* The file-side subcommands; each returns the exit status. */
int cli_library_import(struct library *lib, const struct lib_opts *o, int n, char **files);
int cli_library_export(struct library *lib, const struct lib_opts *o);
int cli_library_delete(struct library *lib, const struct lib_opts *o);
int cli_library_verify(struct library *lib, const struct lib_opts *o);
int cli_library_gc(struct library *lib, const struct lib_opts *o);

#endif
