/* capture_v4l2.c - the camera seam over the V4L2 uAPI (MMAP streaming). */
#include "firmware/capture.h"

#include <errno.h>
#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <time.h>
#include <unistd.h>

#define CAPTURE_MAX_BUFFERS 32

struct capture_buf {
	void *start;
	size_t length;
};

struct capture {
	int fd;
	struct capture_params p;
	char device[256];
	struct capture_info info;
	struct capture_buf buf[CAPTURE_MAX_BUFFERS];
	uint32_t nbuf;
	int streaming;
	uint8_t *slit;		/* rows x slit_width x 3 */
	int have_seq;
	uint32_t last_seq;
	uint64_t frames, dropped;
};

static int xioctl(int fd, unsigned long req, void *arg)
{
	int rc;

	do
		rc = ioctl(fd, req, arg);
	while (rc < 0 && errno == EINTR);
	return rc;
}

static int64_t capture_now(void)
{
	struct timespec ts;

	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

uint32_t capture_fourcc_parse(const char *text)
{
	if (strcmp(text, "RGB3") == 0)
		return V4L2_PIX_FMT_RGB24;
	if (strcmp(text, "YUYV") == 0)
		return V4L2_PIX_FMT_YUYV;
	return 0;
}

static void fourcc_text(uint32_t f, char out[5])
{
	for (int i = 0; i < 4; i++) {
		char ch = (char)((f >> (8 * i)) & 0xff);

		out[i] = ch >= 32 && ch < 127 ? ch : '?';
	}
	out[4] = 0;
}

/* Offered formats as "RGB3 YUYV ..." for error messages. */
static void capture_list_formats(int fd, char *buf, size_t len)
{
	struct v4l2_fmtdesc d;

	buf[0] = 0;
	for (unsigned i = 0; i < 32; i++) {
		char f[5];

		memset(&d, 0, sizeof(d));
		d.index = i;
		d.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
		if (xioctl(fd, VIDIOC_ENUM_FMT, &d) < 0)
			break;
		fourcc_text(d.pixelformat, f);
		snprintf(buf + strlen(buf), len - strlen(buf), "%s%s", i ? " " : "", f);
	}
	if (!buf[0])
		snprintf(buf, len, "none listed");
}

static int capture_set_exposure(struct capture *c, struct errbuf *eb)
{
	struct v4l2_queryctrl q = { .id = V4L2_CID_EXPOSURE_ABSOLUTE };
	struct v4l2_control ctl;
	long v;

	if (!c->p.exposure_us || xioctl(c->fd, VIDIOC_QUERYCTRL, &q) < 0 ||
	    (q.flags & V4L2_CTRL_FLAG_DISABLED)) {
		c->info.exposure_set = 0;
		return 0;
	}
	/* Manual exposure first, where there is an auto mode. */
	ctl.id = V4L2_CID_EXPOSURE_AUTO;
	ctl.value = V4L2_EXPOSURE_MANUAL;
	xioctl(c->fd, VIDIOC_S_CTRL, &ctl);
	v = (c->p.exposure_us + 50) / 100;	/* the control counts 100 us */
	if (v < q.minimum)
		v = q.minimum;
	if (v > q.maximum)
		v = q.maximum;
	ctl.id = V4L2_CID_EXPOSURE_ABSOLUTE;
	ctl.value = (int)v;
	if (xioctl(c->fd, VIDIOC_S_CTRL, &ctl) < 0)
		return errbuf_set(eb, -errno, "%s: cannot set exposure to %u us: %s", c->device,
				  c->p.exposure_us, strerror(errno));
	c->info.exposure_set = 1;
	c->info.exposure_us = (uint32_t)v * 100;
	return 0;
}

static int capture_setup(struct capture *c, struct errbuf *eb)
{
	struct v4l2_capability cap;
	struct v4l2_format fmt;
	struct v4l2_requestbuffers req;
	char want[5], got[5], offered[128];
	uint32_t caps;

	memset(&cap, 0, sizeof(cap));
	if (xioctl(c->fd, VIDIOC_QUERYCAP, &cap) < 0)
		return errbuf_set(eb, errno == ENOTTY ? -ENODEV : -errno,
				  "%s: not a V4L2 device (VIDIOC_QUERYCAP: %s)", c->device,
				  strerror(errno));
	snprintf(c->info.driver, sizeof(c->info.driver), "%s", (const char *)cap.driver);
	snprintf(c->info.card, sizeof(c->info.card), "%s", (const char *)cap.card);
	caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
	if (!(caps & V4L2_CAP_VIDEO_CAPTURE))
		return errbuf_set(eb, -ENODEV, "%s (%s): not a video capture device", c->device,
				  c->info.card);
	if (!(caps & V4L2_CAP_STREAMING))
		return errbuf_set(eb, -ENODEV, "%s (%s): does not support streaming I/O",
				  c->device, c->info.card);

	memset(&fmt, 0, sizeof(fmt));
	fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
	fmt.fmt.pix.width = c->p.width;
	fmt.fmt.pix.height = c->p.height;
	fmt.fmt.pix.pixelformat = c->p.fourcc;
	fmt.fmt.pix.field = V4L2_FIELD_NONE;
	fourcc_text(c->p.fourcc, want);
	if (xioctl(c->fd, VIDIOC_S_FMT, &fmt) < 0)
		return errbuf_set(eb, -errno, "%s: format %s %ux%u refused: %s", c->device, want,
				  c->p.width, c->p.height, strerror(errno));
	fourcc_text(fmt.fmt.pix.pixelformat, got);
	if (fmt.fmt.pix.pixelformat != c->p.fourcc) {
		capture_list_formats(c->fd, offered, sizeof(offered));
		return errbuf_set(eb, -EINVAL, "%s: format %s not supported (driver chose %s; "
				  "offered: %s)", c->device, want, got, offered);
	}
	if (c->p.slit_x + c->p.slit_width > fmt.fmt.pix.width)
		return errbuf_set(eb, -EINVAL, "%s: slit columns %u..%u outside the negotiated "
				  "width %u", c->device, c->p.slit_x,
				  c->p.slit_x + c->p.slit_width - 1, fmt.fmt.pix.width);
	c->info.fourcc = fmt.fmt.pix.pixelformat;
	c->info.width = fmt.fmt.pix.width;
	c->info.height = fmt.fmt.pix.height;
	c->info.bytesperline = fmt.fmt.pix.bytesperline;
	if (!c->info.bytesperline)
		c->info.bytesperline = c->info.width * (c->p.fourcc == V4L2_PIX_FMT_YUYV ? 2 : 3);
	if (c->info.bytesperline < c->info.width * (c->p.fourcc == V4L2_PIX_FMT_YUYV ? 2u : 3u))
		return errbuf_set(eb, -EINVAL, "%s: driver reports %u bytes per line for %u pixels",
				  c->device, c->info.bytesperline, c->info.width);

	if (capture_set_exposure(c, eb) < 0)
		return -EIO;

	memset(&req, 0, sizeof(req));
	req.count = c->p.buffers;
	req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
	req.memory = V4L2_MEMORY_MMAP;
	if (xioctl(c->fd, VIDIOC_REQBUFS, &req) < 0)
		return errbuf_set(eb, -errno, "%s: cannot allocate %u MMAP buffers: %s", c->device,
				  c->p.buffers, strerror(errno));
	if (req.count < 4 || req.count > CAPTURE_MAX_BUFFERS)
		return errbuf_set(eb, -ENOMEM, "%s: driver gave %u buffers (need 4..%d)", c->device,
				  req.count, CAPTURE_MAX_BUFFERS);
	for (uint32_t i = 0; i < req.count; i++) {
		struct v4l2_buffer b;

		memset(&b, 0, sizeof(b));
		b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
		b.memory = V4L2_MEMORY_MMAP;
		b.index = i;
		if (xioctl(c->fd, VIDIOC_QUERYBUF, &b) < 0)
			return errbuf_set(eb, -errno, "%s: VIDIOC_QUERYBUF %u: %s", c->device, i,
					  strerror(errno));
		if (b.length < c->info.bytesperline * c->info.height)
			return errbuf_set(eb, -EINVAL, "%s: buffer %u holds %u bytes, a frame needs %u",
					  c->device, i, b.length,
					  c->info.bytesperline * c->info.height);
		c->buf[i].start = mmap(NULL, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, c->fd,
				       b.m.offset);
		if (c->buf[i].start == MAP_FAILED) {
			c->buf[i].start = NULL;
			return errbuf_set(eb, -errno, "%s: mmap of buffer %u: %s", c->device, i,
					  strerror(errno));
		}
		c->buf[i].length = b.length;
		c->nbuf = i + 1;
	}
	c->info.buffers = c->nbuf;
	c->slit = malloc((size_t)c->info.height * c->p.slit_width * 3);
	if (!c->slit)
		return errbuf_set(eb, -ENOMEM, "%s: out of memory for the slit", c->device);
	return 0;
}

struct capture *capture_open(const struct capture_params *p, struct errbuf *eb)
{
	struct capture *c;
	int rc;

	if (!p->device || !p->width || !p->height || !p->slit_width ||
	    (p->fourcc != V4L2_PIX_FMT_RGB24 && p->fourcc != V4L2_PIX_FMT_YUYV)) {
		errbuf_set(eb, -EINVAL, "capture: bad parameters");
		errno = EINVAL;
		return NULL;
	}
	c = calloc(1, sizeof(*c));
	if (!c) {
		errno = ENOMEM;
		return NULL;
	}
	c->p = *p;
	if (c->p.buffers < 4)
		c->p.buffers = 4;
	if (c->p.buffers > CAPTURE_MAX_BUFFERS)
		c->p.buffers = CAPTURE_MAX_BUFFERS;
	snprintf(c->device, sizeof(c->device), "%s", p->device);
	c->p.device = c->device;
	c->fd = open(p->device, O_RDWR | O_NONBLOCK | O_CLOEXEC);
	if (c->fd < 0) {
		rc = -errno;
		errbuf_set(eb, rc, "%s: cannot open: %s", p->device, strerror(errno));
		free(c);
		errno = -rc;
		return NULL;
	}
	rc = capture_setup(c, eb);
	if (rc < 0) {
		capture_close(c);
		errno = -rc;
		return NULL;
	}
	return c;
}

void capture_close(struct capture *c)
{
	if (!c)
		return;
	if (c->streaming)
		capture_stop(c);
	for (uint32_t i = 0; i < c->nbuf; i++)
		if (c->buf[i].start)
			munmap(c->buf[i].start, c->buf[i].length);
	if (c->nbuf) {
		struct v4l2_requestbuffers req = { .count = 0,
			.type = V4L2_BUF_TYPE_VIDEO_CAPTURE, .memory = V4L2_MEMORY_MMAP };

		xioctl(c->fd, VIDIOC_REQBUFS, &req);
	}
	close(c->fd);
	free(c->slit);
	free(c);
}

int capture_set_exposure_us(struct capture *c, uint32_t exposure_us, struct errbuf *eb)
{
	uint32_t was = c->p.exposure_us;
	int rc;

	c->p.exposure_us = exposure_us;
	rc = capture_set_exposure(c, eb);
	if (rc < 0)
		c->p.exposure_us = was;
	return rc;
}

void capture_get_info(const struct capture *c, struct capture_info *info)
{
	*info = c->info;
}

static int capture_gone(int err)
{
	return err == ENODEV || err == EIO || err == ENXIO || err == EBADF;
}

int capture_start(struct capture *c, struct errbuf *eb)
{
	enum v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;

	for (uint32_t i = 0; i < c->nbuf; i++) {
		struct v4l2_buffer b;

		memset(&b, 0, sizeof(b));
		b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
		b.memory = V4L2_MEMORY_MMAP;
		b.index = i;
		if (xioctl(c->fd, VIDIOC_QBUF, &b) < 0)
			return errbuf_set(eb, capture_gone(errno) ? -ENODEV : -errno,
					  "%s: VIDIOC_QBUF %u: %s", c->device, i, strerror(errno));
	}
	if (xioctl(c->fd, VIDIOC_STREAMON, &type) < 0)
		return errbuf_set(eb, capture_gone(errno) ? -ENODEV : -errno,
				  "%s: VIDIOC_STREAMON: %s", c->device, strerror(errno));
	c->streaming = 1;
	c->have_seq = 0;
	c->frames = c->dropped = 0;
	return 0;
}

int capture_stop(struct capture *c)
{
	enum v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
	int rc = 0;

	if (!c->streaming)
		return 0;
	if (xioctl(c->fd, VIDIOC_STREAMOFF, &type) < 0)
		rc = capture_gone(errno) ? -ENODEV : -errno;
	c->streaming = 0;
	return rc;
}

/* Copies (RGB24) or converts (YUYV, BT.601 limited range) the slit. */
static void capture_extract(struct capture *c, const uint8_t *frame)
{
	uint32_t w = c->p.slit_width, x0 = c->p.slit_x;
	uint8_t *out = c->slit;

	for (uint32_t r = 0; r < c->info.height; r++) {
		const uint8_t *row = frame + (size_t)r * c->info.bytesperline;

		if (c->info.fourcc == V4L2_PIX_FMT_RGB24) {
			memcpy(out, row + (size_t)x0 * 3, (size_t)w * 3);
			out += (size_t)w * 3;
			continue;
		}
		for (uint32_t x = x0; x < x0 + w; x++) {
			const uint8_t *pair = row + (size_t)(x & ~1u) * 2;
			int y = (x & 1) ? pair[2] : pair[0];
			int u = pair[1] - 128, v = pair[3] - 128;
			int cc = 298 * (y - 16);
			int rr = (cc + 409 * v + 128) >> 8;
			int gg = (cc - 100 * u - 208 * v + 128) >> 8;
			int bb = (cc + 516 * u + 128) >> 8;

			*out++ = (uint8_t)(rr < 0 ? 0 : rr > 255 ? 255 : rr);
			*out++ = (uint8_t)(gg < 0 ? 0 : gg > 255 ? 255 : gg);
			*out++ = (uint8_t)(bb < 0 ? 0 : bb > 255 ? 255 : bb);
		}
	}
}

int capture_read(struct capture *c, struct capture_slit *out, int timeout_ms)
{
	struct pollfd pfd = { .fd = c->fd, .events = POLLIN };
	struct v4l2_buffer b;
	int64_t now, ts, half_exp;
	int rc;

	half_exp = (int64_t)(c->info.exposure_set ? c->info.exposure_us : c->p.exposure_us) * 500;
	if (!c->streaming)
		return -EINVAL;
	rc = poll(&pfd, 1, timeout_ms);
	if (rc < 0)
		return errno == EINTR ? -EAGAIN : -errno;
	if (pfd.revents & (POLLERR | POLLHUP | POLLNVAL)) {
		/* Some drivers say POLLERR before the first QBUF; a gone
		 * device also fails the dequeue below, which decides. */
	}
	memset(&b, 0, sizeof(b));
	b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
	b.memory = V4L2_MEMORY_MMAP;
	if (xioctl(c->fd, VIDIOC_DQBUF, &b) < 0) {
		if (errno == EAGAIN) {
			if (rc > 0 && timeout_ms > 0)
				usleep(1000);	/* POLLIN with nothing ready: do not spin */
			return -EAGAIN;
		}
		return capture_gone(errno) ? -ENODEV : -errno;
	}
	now = capture_now();
	if (b.index >= c->nbuf)
		return -EIO;
	ts = (int64_t)b.timestamp.tv_sec * 1000000000 + (int64_t)b.timestamp.tv_usec * 1000;
	c->info.ts_monotonic = (b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) ==
			       V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
	/* A stamp that is not monotonic, or not plausible (zero, in the
	 * future, more than a second old), is replaced by the dequeue time. */
	if (!c->info.ts_monotonic || ts <= 0 || ts > now || now - ts > 1000000000) {
		ts = now - half_exp;	/* dequeued just after the exposure ended */
	} else if ((b.flags & V4L2_BUF_FLAG_TSTAMP_SRC_MASK) == V4L2_BUF_FLAG_TSTAMP_SRC_SOE) {
		ts += half_exp;		/* stamped at the start of exposure */
	} else {
		ts -= half_exp;		/* stamped at the end of the frame */
	}
	out->dropped = 0;
	if (c->have_seq && b.sequence > c->last_seq + 1)
		out->dropped = b.sequence - c->last_seq - 1;
	c->dropped += out->dropped;
	c->last_seq = b.sequence;
	c->have_seq = 1;
	c->frames++;
	if (b.bytesused && b.bytesused < c->info.bytesperline * c->info.height) {
		/* A short frame is dropped, not read past its end. */
		xioctl(c->fd, VIDIOC_QBUF, &b);
		c->dropped++;
		return -EAGAIN;
	}
	capture_extract(c, c->buf[b.index].start);
	if (xioctl(c->fd, VIDIOC_QBUF, &b) < 0 && capture_gone(errno))
		return -ENODEV;
	out->pixels = c->slit;
	out->stride = (size_t)c->p.slit_width * 3;
	out->rows = c->info.height;
	out->width = c->p.slit_width;
	out->t_ns = ts;
	out->sequence = b.sequence;
	return 0;
}

void capture_counts(const struct capture *c, uint64_t *frames, uint64_t *dropped)
{
	*frames = c->frames;
	*dropped = c->dropped;
}
