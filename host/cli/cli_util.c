/* cli_util.c - the scanfit command registry and the message helpers every command uses. */
#include <errno.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>

#include "host/cli/cli.h"

#define CLI_MAX_COMMANDS 64

static const struct cli_command *cli_table[CLI_MAX_COMMANDS];
static unsigned cli_count;
static int cli_sorted;
int cli_verbosity = 1;

void cli_register(const struct cli_command *c)
{
	if (cli_count < CLI_MAX_COMMANDS)
		cli_table[cli_count++] = c;
	cli_sorted = 0;
}

static int cli_cmp(const void *a, const void *b)
{
	const struct cli_command *x = *(const struct cli_command *const *)a;
	const struct cli_command *y = *(const struct cli_command *const *)b;

	if (x->order != y->order)
		return x->order < y->order ? -1 : 1;
	return strcmp(x->name, y->name);
}

const struct cli_command *const *cli_commands(unsigned *n)
{
	if (!cli_sorted) {
		qsort(cli_table, cli_count, sizeof(cli_table[0]), cli_cmp);
		cli_sorted = 1;
	}
	*n = cli_count;
	return cli_table;
}

const struct cli_command *cli_find(const char *name)
{
	for (unsigned i = 0; i < cli_count; i++)
		if (!strcmp(cli_table[i]->name, name))
			return cli_table[i];
	return NULL;
}

int cli_error(const char *cmd, int code, const char *fmt, ...)
{
	va_list ap;

	fprintf(stderr, "%s%s%s: ", CLI_PROG, cmd ? " " : "", cmd ? cmd : "");
	va_start(ap, fmt);
	vfprintf(stderr, fmt, ap);
	va_end(ap);
	fputc('\n', stderr);
	return code;
}

void cli_usage(const struct cli_command *c, FILE *f)
{
	fprintf(f, "%s %s - %s\n\n%s", CLI_PROG, c->name, c->summary, c->usage);
}

int cli_usage_error(const char *cmd, const char *fmt, ...)
{
	va_list ap;

	fprintf(stderr, "%s %s: ", CLI_PROG, cmd);
	va_start(ap, fmt);
	vfprintf(stderr, fmt, ap);
	va_end(ap);
	fprintf(stderr, "\nTry '%s %s --help'.\n", CLI_PROG, cmd);
	return CLI_EXIT_USAGE;
}

int cli_exit_for_input(int rc)
{
	return rc == -ENOMEM ? CLI_EXIT_FAIL : CLI_EXIT_INPUT;
}
