/* progress.c - drawing of the terminal progress bar. */
#include "host/cli/progress.h"

#include <stdio.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

double progress_now(void)
{
	struct timespec ts;

	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + ts.tv_nsec * 1e-9;
}

void progress_start(struct progress *p, const char *label, uint64_t total, int force)
{
	memset(p, 0, sizeof(*p));
	snprintf(p->label, sizeof(p->label), "%s", label);
	p->enabled = force > 0 || (force == 0 && isatty(STDERR_FILENO));
	p->start_s = progress_now();
	p->last_draw_s = -1;
	p->total = total;
	p->width = 30;
}

static void format_eta(double s, char *buf, size_t n)
{
	if (s < 0 || s > 359999)
		snprintf(buf, n, "--:--");
	else if (s >= 3600)
		snprintf(buf, n, "%d:%02d:%02d", (int)s / 3600, (int)s / 60 % 60, (int)s % 60);
	else
		snprintf(buf, n, "%02d:%02d", (int)s / 60, (int)s % 60);
}

void progress_update(struct progress *p, uint64_t done, double rate_bps, bool unit_bytes)
{
	double now = progress_now(), elapsed = now - p->start_s, frac;
	char bar[64], eta[16];
	int fill;

	if (!p->enabled)
		return;
	if (p->last_draw_s >= 0 && now - p->last_draw_s < 0.1 && done != p->total)
		return;
	p->last_draw_s = now;
	if (rate_bps <= 0)
		rate_bps = elapsed > 0 ? done / elapsed : 0;
	frac = p->total ? (double)done / p->total : 0;
	if (frac > 1)
		frac = 1;
	fill = (int)(frac * p->width + 0.5);
	for (int i = 0; i < p->width; i++)
		bar[i] = i < fill ? '#' : '.';
	bar[p->width] = '\0';
	format_eta(rate_bps > 0 && p->total ? (p->total - done) / rate_bps : -1, eta, sizeof(eta));
	if (unit_bytes)
		fprintf(stderr, "\r%-10s [%s] %5.1f%% %8.1f/%.1f MB %6.1f MB/s ETA %s ",
			p->label, bar, frac * 100, done / 1e6, p->total / 1e6, rate_bps / 1e6, eta);
	else
		fprintf(stderr, "\r%-10s [%s] %5.1f%% %llu/%llu ETA %s ", p->label, bar,
			frac * 100, (unsigned long long)done, (unsigned long long)p->total, eta);
	fflush(stderr);
}

void progress_finish(struct progress *p)
{
	if (p->enabled && p->last_draw_s >= 0)
		fputc('\n', stderr);
	p->last_draw_s = -1;
}
