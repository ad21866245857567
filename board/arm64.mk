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
DEPS_DEB_ARM64 := gcc-aarch64-linux-gnu qemu-user libc6:arm64 \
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
