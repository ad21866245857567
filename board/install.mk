# board/install.mk - installation: `make install-station` puts the station's
# files where the daemon, its units and its configuration name them;
# `make install` (host/gui/gui.mk) puts the host user's programs under
# $(PREFIX). debian/rules builds both packages with these two targets.
#
# The station's paths are fixed, not under $(PREFIX): the units run
# /usr/sbin/scanstationd and /usr/lib/scanstation/scanstation-gadget.sh, and
# the daemon's defaults name /etc/scanstation/station.conf and
# /usr/share/scanstation/boards/ (firmware/config.c).

PREFIX  ?= /usr/local
DESTDIR ?=
# systemd units and udev rules of a package go to /lib (Debian bookworm);
# a hand installation uses the administrator's directories.
UNITDIR ?= /etc/systemd/system
UDEVRULESDIR ?= /etc/udev/rules.d

.PHONY: install-station
## install-station: install scanstationd and its man page, pin maps, station.conf (if absent), units, gadget script, system user, GPIO udev rule under $(DESTDIR)
install-station: $(BUILDDIR)/scanstationd
	install -d $(DESTDIR)/usr/sbin $(DESTDIR)/usr/share/scanstation/boards \
		$(DESTDIR)/usr/lib/scanstation $(DESTDIR)/etc/scanstation $(DESTDIR)$(UNITDIR) \
		$(DESTDIR)/usr/lib/sysusers.d $(DESTDIR)/usr/lib/tmpfiles.d $(DESTDIR)$(UDEVRULESDIR) \
		$(DESTDIR)/usr/share/man/man8
	install -m 755 $(BUILDDIR)/scanstationd $(DESTDIR)/usr/sbin/
	install -m 644 doc/man/scanstationd.8 $(DESTDIR)/usr/share/man/man8/
	install -m 644 board/boards/*.conf $(DESTDIR)/usr/share/scanstation/boards/
	install -m 755 board/gadget/scanstation-gadget.sh $(DESTDIR)/usr/lib/scanstation/
	install -m 644 board/systemd/*.service $(DESTDIR)$(UNITDIR)/
	install -m 644 board/sysusers/scanstation.conf $(DESTDIR)/usr/lib/sysusers.d/
	install -m 644 board/tmpfiles/scanstation.conf $(DESTDIR)/usr/lib/tmpfiles.d/
	install -m 644 board/udev/60-scanstation-gpio.rules $(DESTDIR)$(UDEVRULESDIR)/
	[ -e $(DESTDIR)/etc/scanstation/station.conf ] || \
		install -m 644 board/station.conf.example $(DESTDIR)/etc/scanstation/station.conf
