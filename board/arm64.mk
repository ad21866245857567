# board/arm64.mk - cross-building for the station's arm64 CPU (make ARCH=arm64):
# Debian's gcc-aarch64-linux-gnu against multiarch :arm64 development
# packages, into $(BUILDDIR) = build/arm64. Only the station side is built
# (scanstationd, its unit tests and the emulator-free integration tests);
# tests/arm64.mk picks the tests and runs them under qemu-aarch64.
#
# scanfit is not cross-built: on Debian bookworm libopenimageio-dev:arm64
# and libpq-dev:arm64 are not co-installable with their amd64 packages
# (apt would remove the amd64 ones).

# Packages make deps installs for it (after dpkg --add-architecture arm64);
# a set chosen so that apt removes nothing that is installed.
DEPS_DEB_ARM64 := gcc-aarch64-linux-gnu g++-aarch64-linux-gnu qemu-user libc6:arm64 \
	libgpiod-dev:arm64 libinih-dev:arm64 libsystemd-dev:arm64 libzstd-dev:arm64 \
	libssl-dev:arm64 libcjson-dev:arm64 zlib1g-dev:arm64 libseccomp-dev:arm64 \
	libcmocka-dev:arm64 libsodium-dev:arm64

ifeq ($(ARCH),arm64)
CROSS_COMPILE ?= aarch64-linux-gnu-
CC         := $(CROSS_COMPILE)gcc
CXX        := $(CROSS_COMPILE)g++
# (override: dpkg-buildpackage -aarm64 passes PKG_CONFIG=aarch64-linux-gnu-pkg-config,
# a wrapper that pkgconf:arm64 would bring, which is not installed)
override PKG_CONFIG := PKG_CONFIG_LIBDIR=/usr/lib/aarch64-linux-gnu/pkgconfig:/usr/share/pkgconfig pkg-config
BUILDDIR   ?= build/arm64
# How the tests run the arm64 programs: user-mode qemu on the multiarch
# libc6:arm64 (/lib/ld-linux-aarch64.so.1), which the :arm64 libraries were
# built against. Not -L /usr/aarch64-linux-gnu: its dynamic loader would load
# the multiarch libc.so.6 (found through /etc/ld.so.cache) of another build,
# and then a program hangs in its first pthread_create.
TEST_RUNNER := qemu-aarch64 -L /
TEST_LABEL  := arm64-qemu
else ifneq ($(ARCH),)
$(error ARCH=$(ARCH): only ARCH=arm64 (cross) or no ARCH (this machine) is known)
endif

# ARCH=arm64 SYSROOT=DIR: the host side (scanfit, scanfit-gtk) too, compiled
# and linked against the arm64 packages unpacked in DIR instead of installed
# ones (board/sysroot-arm64.sh; make sysroot-arm64 makes SYSROOT_ARM64).
SYSROOT_ARM64 ?= $(abspath build/sysroot-arm64)
SYSROOT_ARM64_PKGS := $(addsuffix :arm64,libc6-dev libstdc++-12-dev \
	libassimp-dev libegl-dev libgles-dev libusb-1.0-0-dev libsqlite3-dev libpq-dev \
	libsuitesparse-dev libdlib-dev libblas-dev liblapack-dev libopencv-dnn-dev \
	libopenimageio-dev libseccomp-dev libzstd-dev libssl-dev libcjson-dev libsodium-dev \
	zlib1g-dev libgtk-4-dev libepoxy-dev)
ifeq ($(ARCH),arm64)
ifneq ($(SYSROOT),)
override SYSROOT := $(abspath $(SYSROOT))
# (override: dh_auto_build passes CC and CXX without the sysroot)
override CC  := $(CROSS_COMPILE)gcc --sysroot=$(SYSROOT)
override CXX := $(CROSS_COMPILE)g++ --sysroot=$(SYSROOT)
override PKG_CONFIG := PKG_CONFIG_SYSROOT_DIR=$(SYSROOT) \
	PKG_CONFIG_LIBDIR=$(SYSROOT)/usr/lib/aarch64-linux-gnu/pkgconfig:$(SYSROOT)/usr/share/pkgconfig pkg-config
# the libraries' own dependencies, found in the sysroot at link time
LDFLAGS    += -Wl,-rpath-link,$(SYSROOT)/usr/lib/aarch64-linux-gnu:$(SYSROOT)/lib/aarch64-linux-gnu
TEST_RUNNER := qemu-aarch64 -L $(SYSROOT)
endif
# the build-time generators are arm64 programs too
GEN_RUNNER := $(TEST_RUNNER)
# Debian's aarch64 GCC 12.2 stops with an internal compiler error in the loop
# vectorizer (vect_transform_reduction) on this file at -O2
$(BUILDDIR)/obj/host/landmarks/landmarks_mediapipe.o: EXTRA_CFLAGS += -fno-tree-loop-vectorize
endif

.PHONY: sysroot-arm64 scanfit-arm64
## sysroot-arm64: fetch and unpack the arm64 packages scanfit links into build/sysroot-arm64 (idempotent)
sysroot-arm64:
	board/sysroot-arm64.sh $(SYSROOT_ARM64) $(SYSROOT_ARM64_PKGS)

## scanfit-arm64: cross-build scanfit and scanfit-gtk for arm64 against that sysroot into build/arm64-host/
scanfit-arm64: sysroot-arm64
	$(MAKE) --no-print-directory ARCH=arm64 SYSROOT=$(SYSROOT_ARM64) BUILDDIR=build/arm64-host \
		build/arm64-host/scanfit build/arm64-host/scanfit-gtk
