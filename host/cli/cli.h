/* cli.h - the scanfit command table, exit codes and helpers shared by the host/cli/cli_*.c command files.
 *
 * A command file declares its commands with CLI_COMMAND(); they register
 * themselves before main() (the cli_*.c objects are linked into scanfit
 * directly, see host/host.mk), so adding a command never touches
 * scanfit.c. Handlers get argv with argv[0] = the command name, parse their
 * own options with getopt_long, and return one of the CLI_EXIT_* codes.
 * Errors go to stderr as "scanfit CMD: problem"; results to stdout.
 */
#ifndef HOST_CLI_H
#define HOST_CLI_H

#include <stdio.h>

/* Exit codes (documented in scanfit --help; the same for every command;
 * 4 and 5 are the station commands' of host/cli/cli_device.h). */
#define CLI_EXIT_OK          0	/* success */
#define CLI_EXIT_FAIL        1	/* failure not covered below */
#define CLI_EXIT_USAGE       2	/* bad command line */
#define CLI_EXIT_INPUT       3	/* input file missing, unreadable or invalid */
/*                           4	   no station found / link failed (CLI_EXIT_NO_STATION) */
/*                           5	   the station refused (CLI_EXIT_REFUSED) */
#define CLI_EXIT_UNAVAILABLE 6	/* feature not in this build or its data missing (dlib, EGL) */
#define CLI_EXIT_FIT         7	/* cannot fit: too few / degenerate correspondences, no face */
#define CLI_EXIT_OUTPUT      8	/* cannot write an output file */

struct cli_command {
	const char *name;		/* "fit" */
	int (*run)(int argc, char **argv);
	const char *summary;		/* one line for the command list */
	const char *usage;		/* synopsis + options, printed by CMD --help */
	int order;			/* position in the list (lower first) */
};

/* Adds a command to the table (called by CLI_COMMAND before main). */
void cli_register(const struct cli_command *c);
/* The registered commands, sorted by order then name; *n receives the count. */
const struct cli_command *const *cli_commands(unsigned *n);
const struct cli_command *cli_find(const char *name);

#define CLI_COMMAND(id, ...)							\
	static const struct cli_command cli_cmd_##id = { __VA_ARGS__ };		\
	__attribute__((constructor)) static void cli_register_##id(void)	\
	{									\
		cli_register(&cli_cmd_##id);					\
	}

/* The program name used in messages ("scanfit"). */
#define CLI_PROG "scanfit"

/* "scanfit CMD: message\n" on stderr; returns code. */
int cli_error(const char *cmd, int code, const char *fmt, ...)
	__attribute__((format(printf, 3, 4)));
/* Prints the command's usage to f (stdout for --help, stderr on errors). */
void cli_usage(const struct cli_command *c, FILE *f);
/* The usage error: message, a pointer to --help, CLI_EXIT_USAGE. */
int cli_usage_error(const char *cmd, const char *fmt, ...)
	__attribute__((format(printf, 2, 3)));
/* Exit code for a negative errno from loading an input file. */
int cli_exit_for_input(int rc);

/* Verbosity set by the global options (-v / -q): 0 quiet, 1 normal, 2 verbose. */
extern int cli_verbosity;

#endif
