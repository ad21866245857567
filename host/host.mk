# host/host.mk - the host fitting core (libhost) and the scanfit CLI.
#
# WITH_DLIB=auto|0|1 chooses the landmark backend: host/landmarks_dlib.cpp
# (dlib's face detector + 68-point shape predictor) or host/landmarks_none.c
# (reports that automatic landmarks are not built in). auto uses dlib when
# pkg-config finds dlib-1; 1 insists on it.
#
# The CLI is host/scanfit.c plus its command files host/cli_*.c; they are
# linked into the program directly (not through libhost) so that every
# command file registers its commands without scanfit.c naming them.

WITH_DLIB ?= auto
HAVE_DLIB := $(shell $(PKG_CONFIG) --exists dlib-1 && echo 1 || echo 0)
ifeq ($(WITH_DLIB),auto)
USE_DLIB := $(HAVE_DLIB)
else
USE_DLIB := $(WITH_DLIB)
endif
ifeq ($(USE_DLIB)$(HAVE_DLIB),10)
$(error WITH_DLIB=1 but pkg-config does not find dlib-1 (apt-get install libdlib-dev))
endif

HOST_PKGS := assimp egl glesv2 libusb-1.0 sqlite3 libpq
HOST_CLI_SRCS := host/scanfit.c $(wildcard host/cli_*.c)
HOST_SRCS := $(filter-out $(HOST_CLI_SRCS),$(wildcard host/*.c host/*.cpp))
ifeq ($(USE_DLIB),1)
HOST_PKGS += dlib-1
HOST_SRCS := $(filter-out host/landmarks_none.c,$(HOST_SRCS))
else
HOST_SRCS := $(filter-out host/landmarks_dlib.cpp,$(HOST_SRCS))
endif
CPPFLAGS  += $(call pkg_cflags,$(HOST_PKGS))
HOST_LIBS := $(call pkg_libs,$(HOST_PKGS)) -lstdc++
LIBHOST   := $(BUILDDIR)/libhost.a

$(LIBHOST): $(call obj,$(HOST_SRCS))
	$(Q)rm -f $@ && ar rcs $@ $^

$(BUILDDIR)/scanfit: $(call obj,$(HOST_CLI_SRCS)) $(LIBHOST) $(LIBCOMMON) $(OIIO_OBJ)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) -o $@ $(link_inputs) $(HOST_LIBS) $(OIIO_LIBS) $(COMMON_LIBS) $(LDLIBS)

PROGRAMS += $(BUILDDIR)/scanfit
