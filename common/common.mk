# common/common.mk - the library both sides share: protocol, link, transfer,
# scan metadata, images, logging.

COMMON_PKGS := libzstd libcrypto libcjson zlib libsodium
COMMON_SRCS := $(wildcard common/*.c)
CPPFLAGS    += $(call pkg_cflags,$(COMMON_PKGS))
COMMON_LIBS := $(call pkg_libs,$(COMMON_PKGS))
LIBCOMMON   := $(BUILDDIR)/libcommon.a

$(LIBCOMMON): $(call obj,$(COMMON_SRCS))
	$(Q)rm -f $@ && ar rcs $@ $^

# OpenImageIO shim: linked by the host and the emulator, not the station.
OIIO_OBJ      := $(call obj,common/image_oiio.cpp)
OIIO_CXXFLAGS := $(call pkg_cflags,OpenImageIO)
# Decoder sandbox (common/sandbox.c) goes with it: only the host and the emulator use it.
OIIO_LIBS     := $(call pkg_libs,OpenImageIO) $(call pkg_libs,libseccomp) -lstdc++
$(OIIO_OBJ): EXTRA_CXXFLAGS += $(OIIO_CXXFLAGS) -Wno-error=deprecated-declarations
