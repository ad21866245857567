/* capture.h - the camera seam over V4L2: capability check, format
 * negotiation (RGB24, YUYV), MMAP streaming, CLOCK_MONOTONIC frame times,
 * sequence numbers, exposure, and the slit (the frame columns used).
 *
 * The slit is handed out as RGB24 whatever the device's format (YUYV is
 * converted for the slit columns only). A device that disappears (ENODEV,
 * EIO on dequeue) is reported as -ENODEV: a camera fault, never a crash.
 * POLLIN with nothing to dequeue (EAGAIN) is tolerated: some devices (and
 * emulations) signal readiness early.
 *
 * Thread context: one capture object is used by one thread at a time
 * (opened by the main thread, read by the capture thread during a scan).
 */
#ifndef FIRMWARE_CAPTURE_H
#define FIRMWARE_CAPTURE_H

#include <stddef.h>
#include <stdint.h>

#include "common/errbuf.h"

struct capture_params {
	const char *device;
	uint32_t fourcc;	/* V4L2_PIX_FMT_RGB24 or V4L2_PIX_FMT_YUYV */
	uint32_t width, height;
	uint32_t slit_x, slit_width;
	uint32_t exposure_us;	/* 0: leave the device's exposure alone */
	uint32_t buffers;	/* MMAP buffers (>= 4) */
};

/* One captured slit: rows x slit_width RGB24, row r at pixels + r * stride.
 * Valid until the next capture_read / capture_stop. */
struct capture_slit {
	const uint8_t *pixels;
	size_t stride;
	uint32_t rows, width;
	int64_t t_ns;		/* CLOCK_MONOTONIC mid-exposure time of the frame */
	uint32_t sequence;	/* V4L2 sequence number */
	uint32_t dropped;	/* frames missing before this one (sequence gap) */
};

struct capture_info {
	char driver[32], card[64];
	uint32_t fourcc, width, height, bytesperline;
	uint32_t buffers;
	int exposure_set;	/* 1: exposure applied, 0: no such control */
	uint32_t exposure_us;	/* as applied (the device rounds) */
	int ts_monotonic;	/* 1: the driver stamps with CLOCK_MONOTONIC */
};

struct capture;

/* Opens and configures the device. Errors name the device and the problem
 * (not a capture device, no streaming, format refused: which was offered,
 * slit outside the negotiated frame...). NULL + errno (ENODEV when absent). */
struct capture *capture_open(const struct capture_params *p, struct errbuf *eb);
void capture_close(struct capture *c);	/* stops streaming; NULL accepted */
void capture_get_info(const struct capture *c, struct capture_info *info);
/* Sets the exposure (us; the device rounds, see capture_info) on the open
 * device, streaming or not; 0 with exposure_set 0 if it has no such
 * control; -errno + eb if the device refuses. */
int capture_set_exposure_us(struct capture *c, uint32_t exposure_us, struct errbuf *eb);

/* Queues every buffer and starts streaming. */
int capture_start(struct capture *c, struct errbuf *eb);
/* Stops streaming and returns every buffer to the driver's queue. */
int capture_stop(struct capture *c);

/* Waits up to timeout_ms for a frame, extracts the slit and re-queues the
 * buffer. Returns 0, -EAGAIN (nothing yet), -ENODEV (device gone), or
 * another negative errno. */
int capture_read(struct capture *c, struct capture_slit *out, int timeout_ms);

/* Frames seen and dropped since capture_start. */
void capture_counts(const struct capture *c, uint64_t *frames, uint64_t *dropped);

/* "RGB3"/"YUYV" -> V4L2 fourcc; 0 if unknown. */
uint32_t capture_fourcc_parse(const char *text);

#endif
