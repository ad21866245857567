/* transport.c - helpers common to every transport. */
#include <errno.h>
#include <string.h>
#include <time.h>

#include "common/transport.h"

void transport_close(struct transport *t)
{
	if (t && t->close)
		t->close(t);
}

const char *transport_strerror(int err)
{
	if (err == -EPIPE)
		return "the line was closed or hung up (end of stream)";
	if (err == -ENODEV)
		return "device gone (unplugged)";
	return strerror(err < 0 ? -err : err);
}

static long long now_ms(void)
{
	struct timespec ts;

	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (long long)ts.tv_sec * 1000 + ts.tv_nsec / 1000000;
}

int transport_write_all(struct transport *t, const void *buf, size_t n, int timeout_ms)
{
	const char *p = buf;
	long long deadline = now_ms() + timeout_ms;

	while (n) {
		int left = timeout_ms < 0 ? -1 : (int)(deadline - now_ms());
		ssize_t k;

		if (timeout_ms >= 0 && left <= 0)
			return -ETIMEDOUT;
		k = t->write(t, p, n, left);
		if (k < 0)
			return (int)k;
		p += k;
		n -= (size_t)k;
	}
	return 0;
}
