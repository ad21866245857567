# board/board.mk - the station emulator scanstation-emu (board/emu/) and the
# LD_PRELOAD shim it gives the daemon it runs (board/emu/shim/).
# The emulator links the host core for mesh loading and the generic head
# generator (its virtual subject); it is a development tool, not firmware.

EMU_PKGS := umockdev-1.0 inih
EMU_SRCS := $(filter-out board/emu/main.c,$(wildcard board/emu/*.c))
EMU_CFLAGS := $(call pkg_cflags,$(EMU_PKGS))
EMU_LIBS := $(call pkg_libs,$(EMU_PKGS))
# The default subject is the host's generated head once that generator exists.
ifneq ($(wildcard host/head/headgen.c),)
EMU_CFLAGS += -DEMU_HAVE_HEADGEN
endif
LIBEMU   := $(BUILDDIR)/libemu.a
EMU_SHIM := $(BUILDDIR)/libemu-shim.so

$(call obj,$(EMU_SRCS) board/emu/main.c): EXTRA_CFLAGS += $(EMU_CFLAGS)

$(LIBEMU): $(call obj,$(EMU_SRCS))
	$(Q)rm -f $@ && ar rcs $@ $^

# (host.mk is included after this file: name libhost.a directly)
$(BUILDDIR)/scanstation-emu: $(call obj,board/emu/main.c) $(LIBEMU) $(BUILDDIR)/libhost.a $(LIBCOMMON) $(OIIO_OBJ) | $(EMU_SHIM)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) -o $@ $(link_inputs) $(EMU_LIBS) $(HOST_LIBS) $(OIIO_LIBS) $(COMMON_LIBS) $(LDLIBS)

# The shim is preloaded into the program under test (possibly ASan-built):
# it is built without sanitizers so that it needs no sanitizer runtime.
$(EMU_SHIM): board/emu/shim/emu_shim.c board/emu/shim/emu_shim_proto.h
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  CCLD    $@")
	$(Q)$(CC) -I. -D_GNU_SOURCE -std=gnu11 -O2 -g $(WARN) -fPIC -shared -o $@ $< -ldl -lpthread

PROGRAMS += $(BUILDDIR)/scanstation-emu $(EMU_SHIM)
