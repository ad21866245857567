/* usb_transport.c - the host's USB bulk transport to a station over libusb's asynchronous API. */
#include "host/station/usb_transport.h"

#include <errno.h>
#include <libusb.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "common/log.h"
#include "common/usb_iface.h"
#include "common/version.h"

#define USBT_XFER_BYTES   65536
#define USBT_IN_FLIGHT    4
#define USBT_MAX_FLIGHT   16
#define USBT_CLOSE_MS     1000
/* Every USB speed's bulk max packet size (64/512/1024) is a multiple of
 * this: a transfer whose length is not a multiple of it always ends with a
 * short packet, so the receiver's read completes without a zero-length one. */
#define USBT_PKT_QUANTUM  64

enum { XF_IDLE = 0, XF_BUSY, XF_FILLED };

struct usbt;

struct usbt_xfer {
	struct libusb_transfer *x;
	struct usbt *u;
	int state;
	int off;		/* IN: bytes already handed to read() */
};

struct usbt {
	struct transport tp;
	struct usb_transport_opts o;
	char serial[128];
	libusb_context *ctx;
	libusb_device_handle *h;
	int iface, bus, addr;
	uint8_t ep_in, ep_out;
	int n;
	struct usbt_xfer in[USBT_MAX_FLIGHT], out[USBT_MAX_FLIGHT];
	int fill_q[USBT_MAX_FLIGHT];	/* indexes of FILLED IN transfers, completion order */
	int fill_head, fill_count;
	int gone;		/* station unplugged */
	int failed;		/* other fatal transfer error */
};

static long long now_ms(void)
{
	struct timespec ts;

	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (long long)ts.tv_sec * 1000 + ts.tv_nsec / 1000000;
}

static void usbt_mark_gone(struct usbt *u)
{
	if (!u->gone)
		log_warn("usb: station unplugged (bus %d address %d, serial %s)",
			 u->bus, u->addr, u->serial[0] ? u->serial : "?");
	u->gone = 1;
}

static void usbt_status(struct usbt *u, enum libusb_transfer_status st)
{
	if (st == LIBUSB_TRANSFER_NO_DEVICE) {
		usbt_mark_gone(u);
	} else if (st != LIBUSB_TRANSFER_COMPLETED && st != LIBUSB_TRANSFER_CANCELLED) {
		if (!u->failed)
			log_warn("usb: bulk transfer failed on bus %d address %d: %s",
				 u->bus, u->addr, libusb_error_name((int)st));
		u->failed = 1;
	}
}

static int usbt_submit(struct usbt_xfer *xf)
{
	int r = libusb_submit_transfer(xf->x);

	if (r == 0) {
		xf->state = XF_BUSY;
		return 0;
	}
	xf->state = XF_IDLE;
	if (r == LIBUSB_ERROR_NO_DEVICE) {
		usbt_mark_gone(xf->u);
		return -ENODEV;
	}
	xf->u->failed = 1;
	return -EPIPE;
}

static void LIBUSB_CALL usbt_in_cb(struct libusb_transfer *x)
{
	struct usbt_xfer *xf = x->user_data;
	struct usbt *u = xf->u;

	xf->state = XF_IDLE;
	if (x->status == LIBUSB_TRANSFER_COMPLETED && x->actual_length > 0) {
		xf->state = XF_FILLED;
		xf->off = 0;
		u->fill_q[(u->fill_head + u->fill_count) % USBT_MAX_FLIGHT] = (int)(xf - u->in);
		u->fill_count++;
		return;
	}
	if (x->status == LIBUSB_TRANSFER_COMPLETED && !u->gone && !u->failed) {
		usbt_submit(xf);	/* zero-length packet: wait again */
		return;
	}
	usbt_status(u, x->status);
}

static void LIBUSB_CALL usbt_out_cb(struct libusb_transfer *x)
{
	struct usbt_xfer *xf = x->user_data;

	xf->state = XF_IDLE;
	usbt_status(xf->u, x->status);
}

/* Handles libusb events for at most ms milliseconds (0: only what is ready). */
static void usbt_events(struct usbt *u, int ms)
{
	struct timeval tv = { .tv_sec = ms / 1000, .tv_usec = (ms % 1000) * 1000 };

	libusb_handle_events_timeout_completed(u->ctx, &tv, NULL);
}

static int usbt_remaining(long long deadline, int timeout_ms)
{
	long long left;

	if (timeout_ms < 0)
		return 100;
	left = deadline - now_ms();
	if (left <= 0)
		return -1;
	return left > 100 ? 100 : (int)left;
}

static ssize_t usbt_read(struct transport *t, void *buf, size_t cap, int timeout_ms)
{
	struct usbt *u = t->priv;
	long long deadline = now_ms() + (timeout_ms > 0 ? timeout_ms : 0);
	int polled = 0;

	if (!cap)
		return 0;
	for (;;) {
		if (!u->h)
			return -EPIPE;
		if (u->fill_count) {	/* what arrived before an unplug is still delivered */
			struct usbt_xfer *xf = &u->in[u->fill_q[u->fill_head]];
			size_t n = (size_t)(xf->x->actual_length - xf->off);

			if (n > cap)
				n = cap;
			memcpy(buf, xf->x->buffer + xf->off, n);
			xf->off += (int)n;
			if (xf->off == xf->x->actual_length) {
				u->fill_head = (u->fill_head + 1) % USBT_MAX_FLIGHT;
				u->fill_count--;
				if (!u->gone && !u->failed)
					usbt_submit(xf);
			}
			return (ssize_t)n;
		}
		if (u->gone)
			return -ENODEV;
		if (u->failed)
			return -EPIPE;
		if (timeout_ms == 0) {
			if (polled)
				return 0;
			usbt_events(u, 0);
			polled = 1;
			continue;
		}
		int ms = usbt_remaining(deadline, timeout_ms);

		if (ms < 0)
			return 0;
		usbt_events(u, ms);
	}
}

static struct usbt_xfer *usbt_free_out(struct usbt *u)
{
	for (int i = 0; i < u->n; i++)
		if (u->out[i].state == XF_IDLE)
			return &u->out[i];
	return NULL;
}

static ssize_t usbt_write(struct transport *t, const void *buf, size_t n, int timeout_ms)
{
	struct usbt *u = t->priv;
	long long deadline = now_ms() + (timeout_ms > 0 ? timeout_ms : 0);
	struct usbt_xfer *xf;
	int polled = 0, rc;

	if (!n)
		return 0;
	for (;;) {
		if (u->gone)
			return -ENODEV;
		if (u->failed || !u->h)
			return -EPIPE;
		xf = usbt_free_out(u);
		if (xf)
			break;
		if (timeout_ms == 0) {
			if (polled)
				return 0;
			usbt_events(u, 0);
			polled = 1;
			continue;
		}
		int ms = usbt_remaining(deadline, timeout_ms);

		if (ms < 0)
			return 0;
		usbt_events(u, ms);
	}
	if (n > (size_t)u->o.xfer_bytes)
		n = (size_t)u->o.xfer_bytes;
	if (n > 1 && n % USBT_PKT_QUANTUM == 0)
		n--;	/* end on a short packet (see USBT_PKT_QUANTUM) */
	memcpy(xf->x->buffer, buf, n);
	xf->x->length = (int)n;
	rc = usbt_submit(xf);
	if (rc < 0)
		return rc;
	return (ssize_t)n;
}

static int usbt_fd(struct transport *t)
{
	(void)t;
	return -1;	/* usbfs readiness is not a plain POLLIN: the link polls read */
}

/* Cancels everything in flight, waits for the callbacks, releases the device. */
static void usbt_disconnect(struct usbt *u)
{
	long long deadline = now_ms() + USBT_CLOSE_MS;

	if (u->h) {
		for (int i = 0; i < u->n; i++) {
			if (u->in[i].state == XF_BUSY)
				libusb_cancel_transfer(u->in[i].x);
			if (u->out[i].state == XF_BUSY)
				libusb_cancel_transfer(u->out[i].x);
		}
		for (;;) {
			int busy = 0;

			for (int i = 0; i < u->n; i++)
				busy += (u->in[i].state == XF_BUSY) + (u->out[i].state == XF_BUSY);
			if (!busy)
				break;
			if (now_ms() > deadline) {
				log_warn("usb: %d transfers did not finish cancelling", busy);
				break;
			}
			usbt_events(u, 10);
		}
		libusb_release_interface(u->h, u->iface);
		libusb_close(u->h);
		u->h = NULL;
	}
	for (int i = 0; i < u->n; i++) {
		libusb_free_transfer(u->in[i].x);
		libusb_free_transfer(u->out[i].x);
		u->in[i].x = u->out[i].x = NULL;
		u->in[i].state = u->out[i].state = XF_IDLE;
	}
	u->fill_head = u->fill_count = 0;
	if (u->ctx) {
		libusb_exit(u->ctx);
		u->ctx = NULL;
	}
}

/* Finds the vendor interface and its bulk endpoints in the active config. */
static int usbt_find_iface(struct usbt *u, libusb_device *dev, struct errbuf *eb)
{
	struct libusb_config_descriptor *cfg;
	int r = libusb_get_active_config_descriptor(dev, &cfg);

	if (r < 0)
		return errbuf_set(eb, -EIO, "usb: bus %d address %d: no configuration descriptor (%s)",
				  u->bus, u->addr, libusb_error_name(r));
	for (int i = 0; i < cfg->bNumInterfaces; i++) {
		const struct libusb_interface *itf = &cfg->interface[i];

		if (itf->num_altsetting < 1)
			continue;
		const struct libusb_interface_descriptor *alt = &itf->altsetting[0];
		uint8_t in = 0, out = 0;

		if (alt->bInterfaceClass != STATION_USB_IFACE_CLASS ||
		    alt->bInterfaceSubClass != STATION_USB_IFACE_SUBCLASS ||
		    alt->bInterfaceProtocol != STATION_USB_IFACE_PROTOCOL)
			continue;
		for (int e = 0; e < alt->bNumEndpoints; e++) {
			const struct libusb_endpoint_descriptor *ep = &alt->endpoint[e];

			if ((ep->bmAttributes & 3) != LIBUSB_TRANSFER_TYPE_BULK)
				continue;
			if ((ep->bEndpointAddress & LIBUSB_ENDPOINT_IN) && !in)
				in = ep->bEndpointAddress;
			else if (!(ep->bEndpointAddress & LIBUSB_ENDPOINT_IN) && !out)
				out = ep->bEndpointAddress;
		}
		if (in && out) {
			u->iface = alt->bInterfaceNumber;
			u->ep_in = in;
			u->ep_out = out;
			libusb_free_config_descriptor(cfg);
			return 0;
		}
	}
	libusb_free_config_descriptor(cfg);
	return errbuf_set(eb, -ENOENT,
			  "usb: bus %d address %d has VID:PID %04x:%04x but no station interface "
			  "(class %02x/%02x/%02x with bulk IN and OUT)", u->bus, u->addr,
			  u->o.vid, u->o.pid, STATION_USB_IFACE_CLASS, STATION_USB_IFACE_SUBCLASS,
			  STATION_USB_IFACE_PROTOCOL);
}

static int usbt_errno(int r)
{
	switch (r) {
	case LIBUSB_ERROR_ACCESS: return -EACCES;
	case LIBUSB_ERROR_NO_DEVICE:
	case LIBUSB_ERROR_NOT_FOUND: return -ENOENT;
	case LIBUSB_ERROR_BUSY: return -EBUSY;
	case LIBUSB_ERROR_NO_MEM: return -ENOMEM;
	default: return -EIO;
	}
}

/* Opens dev if it is the station we want; 0, -ENOENT (not it) or an error. */
static int usbt_try(struct usbt *u, libusb_device *dev, int first, struct errbuf *eb)
{
	struct libusb_device_descriptor dd;
	char serial[128] = "";
	int r;

	if (libusb_get_device_descriptor(dev, &dd) < 0 || dd.idVendor != u->o.vid || dd.idProduct != u->o.pid)
		return -ENOENT;
	u->bus = libusb_get_bus_number(dev);
	u->addr = libusb_get_device_address(dev);
	if (first && u->o.busnum && (u->o.busnum != u->bus || u->o.devnum != u->addr))
		return -ENOENT;
	r = libusb_open(dev, &u->h);
	if (r < 0)
		return errbuf_set(eb, usbt_errno(r), "usb: cannot open station at bus %d address %d: %s%s",
				  u->bus, u->addr, libusb_error_name(r),
				  r == LIBUSB_ERROR_ACCESS ? " (install the udev rule from board/ or run as root)" : "");
	if (dd.iSerialNumber &&
	    libusb_get_string_descriptor_ascii(u->h, dd.iSerialNumber, (unsigned char *)serial, sizeof(serial)) < 0)
		serial[0] = 0;
	if (u->serial[0] && strcmp(serial, u->serial) != 0) {
		libusb_close(u->h);
		u->h = NULL;
		return -ENOENT;
	}
	r = usbt_find_iface(u, dev, eb);
	if (r == 0) {
		int c = libusb_claim_interface(u->h, u->iface);

		if (c < 0) {
			r = errbuf_set(eb, usbt_errno(c), "usb: cannot claim interface %d of bus %d address %d: %s",
				       u->iface, u->bus, u->addr, libusb_error_name(c));
		} else {
			/* a previous session may have left an endpoint halted */
			libusb_clear_halt(u->h, u->ep_in);
			libusb_clear_halt(u->h, u->ep_out);
		}
	}
	if (r < 0) {
		libusb_close(u->h);
		u->h = NULL;
		return r;
	}
	snprintf(u->serial, sizeof(u->serial), "%s", serial);
	return 0;
}

static int usbt_connect(struct usbt *u, int first, struct errbuf *eb)
{
	libusb_device **list = NULL;
	ssize_t cnt;
	int r = -ENOENT;

	u->gone = u->failed = 0;
	r = libusb_init(&u->ctx);
	if (r < 0) {
		u->ctx = NULL;
		return errbuf_set(eb, -EIO, "usb: libusb_init: %s", libusb_error_name(r));
	}
	cnt = libusb_get_device_list(u->ctx, &list);
	if (cnt < 0) {
		r = errbuf_set(eb, -EIO, "usb: cannot list devices: %s", libusb_error_name((int)cnt));
		goto fail;
	}
	r = -ENOENT;
	if (eb)
		eb->msg[0] = 0;
	for (ssize_t i = 0; i < cnt && r == -ENOENT; i++)
		r = usbt_try(u, list[i], first, eb);
	libusb_free_device_list(list, 1);
	if (r == -ENOENT && (!eb || !eb->msg[0])) {
		if (u->serial[0])
			errbuf_set(eb, -ENOENT, "usb: no station %04x:%04x with serial %s connected",
				   u->o.vid, u->o.pid, u->serial);
		else
			errbuf_set(eb, -ENOENT, "usb: no station %04x:%04x connected", u->o.vid, u->o.pid);
	}
	if (r < 0)
		goto fail;
	for (int i = 0; i < u->n; i++) {
		u->in[i].x = libusb_alloc_transfer(0);
		u->out[i].x = libusb_alloc_transfer(0);
		if (!u->in[i].x || !u->out[i].x) {
			r = errbuf_set(eb, -ENOMEM, "usb: out of memory for transfers");
			goto fail;
		}
		u->in[i].u = u->out[i].u = u;
		u->in[i].x->flags = u->out[i].x->flags = LIBUSB_TRANSFER_FREE_BUFFER;
		u->in[i].x->buffer = malloc((size_t)u->o.xfer_bytes);
		u->out[i].x->buffer = malloc((size_t)u->o.xfer_bytes);
		if (!u->in[i].x->buffer || !u->out[i].x->buffer) {
			r = errbuf_set(eb, -ENOMEM, "usb: out of memory for transfer buffers");
			goto fail;
		}
		libusb_fill_bulk_transfer(u->in[i].x, u->h, u->ep_in, u->in[i].x->buffer, u->o.xfer_bytes,
					  usbt_in_cb, &u->in[i], 0);
		libusb_fill_bulk_transfer(u->out[i].x, u->h, u->ep_out, u->out[i].x->buffer, 0,
					  usbt_out_cb, &u->out[i], 0);
	}
	for (int i = 0; i < u->n; i++) {
		if (usbt_submit(&u->in[i]) < 0) {
			r = errbuf_set(eb, u->gone ? -ENOENT : -EIO,
				       "usb: station at bus %d address %d %s while starting transfers",
				       u->bus, u->addr, u->gone ? "went away" : "failed");
			goto fail;
		}
	}
	snprintf(u->tp.name, sizeof(u->tp.name), "usb:%03d-%03d%s%.60s", u->bus, u->addr,
		 u->serial[0] ? " serial " : "", u->serial);
	log_info("usb: opened %s (interface %d, IN 0x%02x, OUT 0x%02x)", u->tp.name, u->iface, u->ep_in, u->ep_out);
	return 0;
fail:
	usbt_disconnect(u);
	return r;
}

static int usbt_reopen(struct transport *t, struct errbuf *eb)
{
	struct usbt *u = t->priv;

	usbt_disconnect(u);
	return usbt_connect(u, 0, eb);
}

static void usbt_close(struct transport *t)
{
	struct usbt *u = t->priv;

	usbt_disconnect(u);
	free(u);
}

struct transport *usb_transport_open(const struct usb_transport_opts *opts, struct errbuf *eb)
{
	struct usbt *u = calloc(1, sizeof(*u));
	int r;

	if (!u)
		return NULL;
	if (opts)
		u->o = *opts;
	if (!u->o.vid)
		u->o.vid = STATION_USB_VID;
	if (!u->o.pid)
		u->o.pid = STATION_USB_PID;
	if (u->o.xfer_bytes <= 0)
		u->o.xfer_bytes = USBT_XFER_BYTES;
	u->o.xfer_bytes = (u->o.xfer_bytes + 511) / 512 * 512;	/* IN buffers: whole packets */
	u->n = u->o.in_flight > 0 ? u->o.in_flight : USBT_IN_FLIGHT;
	if (u->n > USBT_MAX_FLIGHT)
		u->n = USBT_MAX_FLIGHT;
	if (u->o.serial)
		snprintf(u->serial, sizeof(u->serial), "%s", u->o.serial);
	u->o.serial = NULL;	/* kept in u->serial */
	u->tp.read = usbt_read;
	u->tp.write = usbt_write;
	u->tp.fd = usbt_fd;
	u->tp.reopen = usbt_reopen;
	u->tp.close = usbt_close;
	u->tp.priv = u;
	snprintf(u->tp.name, sizeof(u->tp.name), "usb:%04x:%04x", u->o.vid, u->o.pid);
	r = usbt_connect(u, 1, eb);
	if (r < 0) {
		free(u);
		errno = -r;
		return NULL;
	}
	return &u->tp;
}

int usb_transport_unplugged(struct transport *t)
{
	if (!t || t->close != usbt_close)
		return 0;
	return ((struct usbt *)t->priv)->gone;
}
