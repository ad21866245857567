/* progress.h - a one-line progress bar on a terminal (rate and ETA), silent
 * when stderr is not a TTY; used by the CLI's long operations. */
#ifndef HOST_PROGRESS_H
#define HOST_PROGRESS_H

#include <stdbool.h>
#include <stdint.h>

struct progress {
	char label[32];
	bool enabled;		/* stderr is a terminal (or forced) */
	double start_s;
	double last_draw_s;
	uint64_t total;
	int width;		/* bar cells */
};

/* Starts a bar; enabled when stderr is a TTY, unless force is 1 (always) or
 * -1 (never). total may be 0 when unknown and be set later. */
void progress_start(struct progress *p, const char *label, uint64_t total, int force);
/* Redraws at most 10 times a second (always when done == total). rate_bps
 * <= 0: computed from elapsed time. unit_bytes: show MB and MB/s, else counts. */
void progress_update(struct progress *p, uint64_t done, double rate_bps, bool unit_bytes);
/* Ends the line (newline) if anything was drawn. */
void progress_finish(struct progress *p);
/* Monotonic seconds, for callers timing themselves. */
double progress_now(void);

#endif
