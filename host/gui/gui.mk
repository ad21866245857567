# host/gui/gui.mk - scanfit-gtk, the GTK4 fitting application (host/gui/).
#
# It links libhost like the CLI; the renderer (host/render/render.c) is built
# a second time with -DRENDER_USE_EPOXY so that it runs in GtkGLArea's
# context through libepoxy (libhost's own copy calls libGLESv2 for EGL).

GUI_PKGS := gtk4 epoxy
GUI_SRCS := $(wildcard host/gui/*.c)
GUI_RENDER_O := $(OBJDIR)/host/gui/render_epoxy.o
GUI_LIBS := $(call pkg_libs,$(GUI_PKGS))

$(call obj,$(GUI_SRCS)): EXTRA_CFLAGS += $(call pkg_cflags,$(GUI_PKGS))

$(GUI_RENDER_O): host/render/render.c
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  CC      $< (epoxy)")
	$(Q)$(CC) $(CPPFLAGS) $(CFLAGS) -DRENDER_USE_EPOXY $(call pkg_cflags,epoxy) -c -o $@ $<

$(BUILDDIR)/scanfit-gtk: $(call obj,$(GUI_SRCS)) $(GUI_RENDER_O) $(LIBHOST) $(LIBCOMMON) $(OIIO_OBJ)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) -o $@ $(link_inputs) $(GUI_LIBS) $(HOST_LIBS) $(OIIO_LIBS) $(COMMON_LIBS) $(LDLIBS)

PROGRAMS += $(BUILDDIR)/scanfit-gtk
