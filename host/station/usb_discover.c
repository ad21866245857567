/* usb_discover.c - enumerates stations on USB with libusb (VID/PID, interface check, serial and product strings). */
#include "host/station/usb_discover.h"

#include <errno.h>
#include <libusb.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "common/usb_iface.h"
#include "common/version.h"

static int discover_has_iface(libusb_device *dev)
{
	struct libusb_config_descriptor *cfg;
	int found = 0;

	if (libusb_get_active_config_descriptor(dev, &cfg) < 0)
		return 0;
	for (int i = 0; i < cfg->bNumInterfaces && !found; i++) {
		const struct libusb_interface *itf = &cfg->interface[i];

		for (int a = 0; a < itf->num_altsetting; a++) {
			const struct libusb_interface_descriptor *d = &itf->altsetting[a];

			if (d->bInterfaceClass == STATION_USB_IFACE_CLASS &&
			    d->bInterfaceSubClass == STATION_USB_IFACE_SUBCLASS &&
			    d->bInterfaceProtocol == STATION_USB_IFACE_PROTOCOL)
				found = 1;
		}
	}
	libusb_free_config_descriptor(cfg);
	return found;
}

static void discover_strings(libusb_device *dev, const struct libusb_device_descriptor *dd,
			     struct usb_station_info *s)
{
	libusb_device_handle *h;

	if (libusb_open(dev, &h) < 0)
		return;
	s->opened = 1;
	if (dd->iSerialNumber &&
	    libusb_get_string_descriptor_ascii(h, dd->iSerialNumber, (unsigned char *)s->serial, sizeof(s->serial)) < 0)
		s->serial[0] = 0;
	if (dd->iProduct &&
	    libusb_get_string_descriptor_ascii(h, dd->iProduct, (unsigned char *)s->product, sizeof(s->product)) < 0)
		s->product[0] = 0;
	libusb_close(h);
}

int usb_discover_list(uint16_t vid, uint16_t pid, struct usb_station_info **out, size_t *n, struct errbuf *eb)
{
	libusb_context *ctx;
	libusb_device **list;
	struct usb_station_info *arr = NULL;
	size_t cnt = 0;
	ssize_t nd;
	int r;

	*out = NULL;
	*n = 0;
	if (!vid && !pid) {
		vid = STATION_USB_VID;
		pid = STATION_USB_PID;
	}
	r = libusb_init(&ctx);
	if (r < 0)
		return errbuf_set(eb, -EIO, "usb: libusb_init: %s", libusb_error_name(r));
	nd = libusb_get_device_list(ctx, &list);
	if (nd < 0) {
		libusb_exit(ctx);
		return errbuf_set(eb, -EIO, "usb: cannot list devices: %s", libusb_error_name((int)nd));
	}
	for (ssize_t i = 0; i < nd; i++) {
		struct libusb_device_descriptor dd;
		struct usb_station_info *s, *tmp;

		if (libusb_get_device_descriptor(list[i], &dd) < 0 || dd.idVendor != vid || dd.idProduct != pid)
			continue;
		tmp = realloc(arr, (cnt + 1) * sizeof(*arr));
		if (!tmp) {
			free(arr);
			libusb_free_device_list(list, 1);
			libusb_exit(ctx);
			return errbuf_set(eb, -ENOMEM, "usb: out of memory listing stations");
		}
		arr = tmp;
		s = &arr[cnt++];
		memset(s, 0, sizeof(*s));
		s->busnum = libusb_get_bus_number(list[i]);
		s->devnum = libusb_get_device_address(list[i]);
		s->vid = dd.idVendor;
		s->pid = dd.idProduct;
		s->has_iface = discover_has_iface(list[i]);
		discover_strings(list[i], &dd, s);
	}
	libusb_free_device_list(list, 1);
	libusb_exit(ctx);
	*out = arr;
	*n = cnt;
	return 0;
}

const char *usb_discover_format(const struct usb_station_info *s, char *buf, size_t len)
{
	snprintf(buf, len, "bus %03d address %03d  %04x:%04x  serial %s  %s%s", s->busnum, s->devnum,
		 s->vid, s->pid, s->serial[0] ? s->serial : "?", s->product[0] ? s->product : "?",
		 s->has_iface ? "" : "  (no station interface)");
	return buf;
}
