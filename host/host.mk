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

# WITH_MEDIAPIPE=auto|0|1: the licence-clean face landmark network through
# OpenCV 4.6 dnn (host/landmarks/landmarks_mp_opencv.cpp), or none
# (landmarks_mp_none.c). Debian's OpenCV ships no pkg-config file, hence
# the header test. Its model lives in MODELDIR (git-ignored): `make deps`
# extracts face_landmark.tflite there (host/landmarks/model/fetch_model.sh)
# and the build converts it to ONNX.
WITH_MEDIAPIPE ?= auto
MODELDIR ?= $(abspath models)
OPENCV_INC := $(SYSROOT)/usr/include/opencv4
HAVE_OPENCV_DNN := $(if $(wildcard $(OPENCV_INC)/opencv2/dnn.hpp),1,0)
USE_MEDIAPIPE := $(if $(filter auto,$(WITH_MEDIAPIPE)),$(HAVE_OPENCV_DNN),$(WITH_MEDIAPIPE))
ifeq ($(USE_MEDIAPIPE)$(HAVE_OPENCV_DNN),10)
$(error WITH_MEDIAPIPE=1 but $(OPENCV_INC)/opencv2/dnn.hpp is missing (apt-get install libopencv-dnn-dev))
endif
MP_ONNX := $(MODELDIR)/face_landmark.onnx
# where scanfit looks first for it (a package: its installed directory)
MP_TREE_DIR ?= $(MODELDIR)

HOST_PKGS := assimp egl glesv2 libusb-1.0 sqlite3 libpq
HOST_CLI_SRCS := $(wildcard host/cli/*.c)
HOST_SRCS := $(filter-out $(HOST_CLI_SRCS) host/gui/%,$(wildcard host/*/*.c host/*/*.cpp))
ifeq ($(USE_DLIB),1)
HOST_PKGS += dlib-1
HOST_SRCS := $(filter-out host/landmarks/landmarks_none.c,$(HOST_SRCS))
else
HOST_SRCS := $(filter-out host/landmarks/landmarks_dlib.cpp,$(HOST_SRCS))
endif
ifeq ($(USE_MEDIAPIPE),1)
HOST_SRCS := $(filter-out host/landmarks/landmarks_mp_none.c,$(HOST_SRCS))
$(OBJDIR)/host/landmarks/landmarks_mp_opencv.o: EXTRA_CXXFLAGS += -isystem $(OPENCV_INC) \
	-DLANDMARKS_MP_TREE_DIR='"$(MP_TREE_DIR)"'
MP_LIBS := -lopencv_dnn -lopencv_core
else
HOST_SRCS := $(filter-out host/landmarks/landmarks_mp_opencv.cpp,$(HOST_SRCS))
endif
CPPFLAGS  += $(call pkg_cflags,$(HOST_PKGS))
HOST_LIBS := $(call pkg_libs,$(HOST_PKGS)) $(MP_LIBS) -lcholmod -lstdc++

# The network's build-time conversion (only once make deps has fetched it).
$(MP_ONNX): $(MODELDIR)/face_landmark.tflite host/landmarks/model/tflite2onnx.py
	$(if $(Q),@echo "  ONNX    $@")
	$(Q)/usr/bin/python3 host/landmarks/model/tflite2onnx.py $< $@.tmp && mv $@.tmp $@
ifeq ($(USE_MEDIAPIPE),1)
ifneq ($(wildcard $(MODELDIR)/face_landmark.tflite),)
all: $(MP_ONNX)
$(BUILDDIR)/scanfit: | $(MP_ONNX)
endif
endif
LIBHOST   := $(BUILDDIR)/libhost.a

# The landmark basis of the built-in head's proportions is generated at
# build time by a tool made of the head generator's own objects
# (host/head/gen/headgen_basis_gen.c), so it always follows host/head/headgen*.c.
# (GEN_RUNNER: how a cross build runs it, board/arm64.mk)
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
	$(Q)$(GEN_RUNNER) $(HEADGEN_BASIS_GEN) $@.tmp && mv $@.tmp $@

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
