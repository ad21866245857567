# host/gui/gui.mk - scanfit-gtk, the GTK4 fitting application (host/gui/).
#
# It links libhost like the CLI; the renderer (host/render/render.c) is built
# a second time with -DRENDER_USE_EPOXY so that it runs in GtkGLArea's
# context through libepoxy (libhost's own copy calls libGLESv2 for EGL).

# Debian packages of the GUI and of its tests in a real X window (make deps)
DEPS_DEB += libgtk-4-dev xvfb xauth xdotool imagemagick desktop-file-utils appstream

# the application id: names the .desktop, metainfo and icon files too
GUI_ID   := org.example.ScanFit
GUI_PKGS := gtk4 epoxy
GUI_SRCS := $(wildcard host/gui/*.c)
GUI_RENDER_O := $(OBJDIR)/host/gui/render_epoxy.o
GUI_LIBS := $(call pkg_libs,$(GUI_PKGS))

$(call obj,$(GUI_SRCS)): EXTRA_CFLAGS += $(call pkg_cflags,$(GUI_PKGS)) -DGUI_APP_ID='"$(GUI_ID)"'
# a changed id rebuilds the file that uses it
$(OBJDIR)/host/gui/gui_app.o: host/gui/gui.mk

$(GUI_RENDER_O): host/render/render.c
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  CC      $< (epoxy)")
	$(Q)$(CC) $(CPPFLAGS) $(CFLAGS) -DRENDER_USE_EPOXY $(call pkg_cflags,epoxy) -c -o $@ $<

$(BUILDDIR)/scanfit-gtk: $(call obj,$(GUI_SRCS)) $(GUI_RENDER_O) $(LIBHOST) $(LIBCOMMON) $(OIIO_OBJ)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) -o $@ $(link_inputs) $(GUI_LIBS) $(HOST_LIBS) $(OIIO_LIBS) $(COMMON_LIBS) $(LDLIBS)

PROGRAMS += $(BUILDDIR)/scanfit-gtk

# Installation of the host user's programs (PREFIX, DESTDIR, UDEVRULESDIR:
# board/install.mk, which also installs the station's files), with the udev
# rule that lets users open the station and, when `make deps` fetched it,
# the face landmark model.
GUI_DATA := host/gui/data

.PHONY: install
## install: install scanfit, scanfit-gtk, their man pages, its .desktop file, AppStream metainfo, icon and landmark model under $(DESTDIR)$(PREFIX), the udev rule in $(UDEVRULESDIR)
install: $(BUILDDIR)/scanfit $(BUILDDIR)/scanfit-gtk
	install -d $(DESTDIR)$(PREFIX)/bin $(DESTDIR)$(PREFIX)/share/applications \
		$(DESTDIR)$(PREFIX)/share/metainfo $(DESTDIR)$(PREFIX)/share/icons/hicolor/scalable/apps \
		$(DESTDIR)$(PREFIX)/share/man/man1
	install -m 755 $(BUILDDIR)/scanfit $(BUILDDIR)/scanfit-gtk $(DESTDIR)$(PREFIX)/bin/
	install -m 644 doc/man/scanfit.1 doc/man/scanfit-gtk.1 $(DESTDIR)$(PREFIX)/share/man/man1/
	install -m 644 $(GUI_DATA)/$(GUI_ID).desktop $(DESTDIR)$(PREFIX)/share/applications/
	install -m 644 $(GUI_DATA)/$(GUI_ID).metainfo.xml $(DESTDIR)$(PREFIX)/share/metainfo/
	install -m 644 $(GUI_DATA)/$(GUI_ID).svg $(DESTDIR)$(PREFIX)/share/icons/hicolor/scalable/apps/
	install -d $(DESTDIR)$(UDEVRULESDIR)
	install -m 644 board/udev/70-scanstation.rules $(DESTDIR)$(UDEVRULESDIR)/
	if [ -f $(MP_ONNX) ]; then install -d $(DESTDIR)$(PREFIX)/share/scanfit/models && \
		install -m 644 $(MP_ONNX) $(MODELDIR)/NOTICE $(MODELDIR)/LICENSE.Apache-2.0 \
			$(DESTDIR)$(PREFIX)/share/scanfit/models/; fi
