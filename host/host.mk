# host/host.mk - the host fitting core (libhost) and the scanfit CLI.
#
# WITH_DLIB=auto|0|1 chooses the landmark backend: host/landmarks/landmarks_dlib.cpp
# (dlib's face detector + 68-point shape predictor) or host/landmarks/landmarks_none.c
# (reports that automatic landmarks are not built in). auto uses dlib when
# pkg-config finds dlib-1; 1 insists on it.
#
# The CLI is host/cli/ (scanfit.c, its command files cli_*.c and the
# terminal progress bar); they are linked into the program directly (not
# through libhost) so that every command file registers its commands
# without scanfit.c naming them. libhost is every other host/*/ directory.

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
HOST_CLI_SRCS := $(wildcard host/cli/*.c)
HOST_SRCS := $(filter-out $(HOST_CLI_SRCS) host/gui/%,$(wildcard host/*/*.c host/*/*.cpp))
ifeq ($(USE_DLIB),1)
HOST_PKGS += dlib-1
HOST_SRCS := $(filter-out host/landmarks/landmarks_none.c,$(HOST_SRCS))
else
HOST_SRCS := $(filter-out host/landmarks/landmarks_dlib.cpp,$(HOST_SRCS))
endif
CPPFLAGS  += $(call pkg_cflags,$(HOST_PKGS))
HOST_LIBS := $(call pkg_libs,$(HOST_PKGS)) -lcholmod -lstdc++
LIBHOST   := $(BUILDDIR)/libhost.a

# The landmark basis of the built-in head's proportions is generated at
# build time by a tool made of the head generator's own objects
# (host/head/gen/headgen_basis_gen.c), so it always follows host/head/headgen*.c.
HEADGEN_BASIS_GEN := $(BUILDDIR)/gen/headgen_basis_gen
HEADGEN_BASIS_C   := $(BUILDDIR)/gen/headgen_basis.c
HEADGEN_BASIS_O   := $(OBJDIR)/gen/headgen_basis.o
HEADGEN_GEN_OBJS  := $(call obj,host/head/gen/headgen_basis_gen.c host/head/headgen.c host/head/headgen_shape.c \
	host/head/headgen_annot.c host/mesh/mesh_weld.c host/mesh/mesh.c host/head/annot.c)

$(HEADGEN_BASIS_GEN): $(HEADGEN_GEN_OBJS) $(LIBCOMMON)
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) -o $@ $(link_inputs) $(LDLIBS)

$(HEADGEN_BASIS_C): $(HEADGEN_BASIS_GEN)
	$(if $(Q),@echo "  GEN     $@")
	$(Q)$(HEADGEN_BASIS_GEN) $@.tmp && mv $@.tmp $@

$(HEADGEN_BASIS_O): $(HEADGEN_BASIS_C)
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  CC      $<")
	$(Q)$(CC) $(CPPFLAGS) $(CFLAGS) -c -o $@ $<

$(LIBHOST): $(call obj,$(HOST_SRCS)) $(HEADGEN_BASIS_O)
	$(Q)rm -f $@ && ar rcs $@ $^

$(BUILDDIR)/scanfit: $(call obj,$(HOST_CLI_SRCS)) $(LIBHOST) $(LIBCOMMON) $(OIIO_OBJ)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) -o $@ $(link_inputs) $(HOST_LIBS) $(OIIO_LIBS) $(COMMON_LIBS) $(LDLIBS)

PROGRAMS += $(BUILDDIR)/scanfit

include host/gui/gui.mk
