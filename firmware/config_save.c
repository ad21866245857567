/* config_save.c - writes one changed key back into station.conf, keeping
 * every other line (comments included), atomically (common/atomic_file:
 * temporary file in the same directory, fsync, rename, fsync of the
 * directory). */
#include "firmware/config.h"

#include "common/atomic_file.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define CONFIG_FILE_MAX (1 << 20)

static int config_read_all(const char *path, char **out, size_t *len, struct errbuf *eb)
{
	FILE *f = fopen(path, "re");
	char *buf;
	size_t n;

	if (!f)
		return errbuf_set(eb, -errno, "%s: cannot open: %s", path, strerror(errno));
	buf = malloc(CONFIG_FILE_MAX + 1);
	if (!buf) {
		fclose(f);
		return errbuf_set(eb, -ENOMEM, "%s: out of memory", path);
	}
	n = fread(buf, 1, CONFIG_FILE_MAX + 1, f);
	fclose(f);
	if (n > CONFIG_FILE_MAX) {
		free(buf);
		return errbuf_set(eb, -EFBIG, "%s: larger than %d bytes", path, CONFIG_FILE_MAX);
	}
	buf[n] = 0;
	*out = buf;
	*len = n;
	return 0;
}

/* Is line (up to its end) "[section]" (returns 1 and copies the name) ? */
static int config_line_section(const char *l, const char *end, char *name, size_t cap)
{
	const char *close;

	while (l < end && (*l == ' ' || *l == '\t'))
		l++;
	if (l >= end || *l != '[')
		return 0;
	close = memchr(l, ']', (size_t)(end - l));
	if (!close || (size_t)(close - l - 1) >= cap)
		return 0;
	memcpy(name, l + 1, (size_t)(close - l - 1));
	name[close - l - 1] = 0;
	return 1;
}

/* Does line set key name ("name =" or "name:")? */
static int config_line_key(const char *l, const char *end, const char *name)
{
	size_t n = strlen(name);

	while (l < end && (*l == ' ' || *l == '\t'))
		l++;
	if ((size_t)(end - l) < n || strncmp(l, name, n) != 0)
		return 0;
	l += n;
	while (l < end && (*l == ' ' || *l == '\t'))
		l++;
	return l < end && (*l == '=' || *l == ':');
}

/* Replaces path with a + b + c (common/atomic_file), keeping its mode. */
static int config_write_atomic(const char *path, const char *a, size_t alen, const char *b,
			       size_t blen, const char *c, size_t clen, struct errbuf *eb)
{
	struct atomic_file *af = atomic_file_begin(path, 0600);
	struct stat sb;
	int rc = 0;

	if (!af)
		return errbuf_set(eb, -errno, "%s: cannot create a temporary file: %s", path,
				  strerror(errno));
	if (stat(path, &sb) == 0 && fchmod(atomic_file_fd(af), sb.st_mode & 07777) < 0)
		rc = -errno;
	if (!rc)
		rc = atomic_file_write(af, a, alen);
	if (!rc)
		rc = atomic_file_write(af, b, blen);
	if (!rc)
		rc = atomic_file_write(af, c, clen);
	if (rc)
		atomic_file_abort(af);
	else
		rc = atomic_file_commit(af);
	if (rc)
		return errbuf_set(eb, rc, "%s: cannot write: %s", path, strerror(-rc));
	return 0;
}

int config_save_key(const char *path, const char *key, const char *value, struct errbuf *eb)
{
	char section[32], name[64], line[CONFIG_PATH_MAX + 80];
	const char *dot = strchr(key, '.');
	char *text = NULL;
	size_t len = 0, insert_at = (size_t)-1, replace_end = 0;
	int in_section = 0, found = 0, rc;

	if (!dot || (size_t)(dot - key) >= sizeof(section) || strlen(dot + 1) >= sizeof(name))
		return errbuf_set(eb, -EINVAL, "'%s' is not section.key", key);
	memcpy(section, key, (size_t)(dot - key));
	section[dot - key] = 0;
	snprintf(name, sizeof(name), "%s", dot + 1);
	for (const char *v = value; *v; v++)
		if ((unsigned char)*v < 0x20 || *v == ';' || *v == '#')
			return errbuf_set(eb, -EINVAL, "%s: value has a control character, "
					  "';' or '#'", key);
	rc = config_read_all(path, &text, &len, eb);
	if (rc < 0)
		return rc;
	for (size_t pos = 0; pos < len;) {
		char *nl = memchr(text + pos, '\n', len - pos);
		size_t end = nl ? (size_t)(nl - text) : len, next = nl ? end + 1 : len;
		char sec[32];

		if (config_line_section(text + pos, text + end, sec, sizeof(sec))) {
			in_section = strcmp(sec, section) == 0;
			if (in_section)
				insert_at = next;
		} else if (in_section && config_line_key(text + pos, text + end, name)) {
			insert_at = pos;
			replace_end = next;
			found = 1;
			break;
		} else if (in_section && end > pos && text[pos] != ';' && text[pos] != '#') {
			insert_at = next;	/* after the section's last key */
		}
		pos = next;
	}
	if (insert_at == (size_t)-1) {
		/* No such section: append it. */
		snprintf(line, sizeof(line), "%s[%s]\n%s = %s\n",
			 len && text[len - 1] != '\n' ? "\n\n" : "\n", section, name, value);
		rc = config_write_atomic(path, text, len, line, strlen(line), "", 0, eb);
	} else {
		size_t tail = found ? replace_end : insert_at;

		snprintf(line, sizeof(line), "%s%s = %s\n",
			 !found && insert_at > 0 && text[insert_at - 1] != '\n' ? "\n" : "",
			 name, value);
		rc = config_write_atomic(path, text, insert_at, line, strlen(line), text + tail,
					 len - tail, eb);
	}
	free(text);
	return rc;
}
