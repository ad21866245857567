# Makefile - builds the scanner station firmware, its emulator, the host
# tools, tests, fuzzers and benchmarks. Plain GNU make with pkg-config.
#
# Each part has its own fragment (common/common.mk, firmware/firmware.mk,
# board/board.mk, host/host.mk, tests/tests.mk) that adds its objects,
# programs, tests, fuzzers and benchmarks to the lists below.

# `make` alone builds `all`: board/arm64.mk, included first, defines rules
.DEFAULT_GOAL := all

# ARCH=arm64: cross-build the station side into build/arm64 (board/arm64.mk)
include board/arm64.mk
BUILDDIR ?= build
CC       ?= cc
CXX      ?= c++
PKG_CONFIG ?= pkg-config
V        ?= 0
SAN      ?= 0          # 1: AddressSanitizer + UndefinedBehaviorSanitizer build
FUZZ     ?= 0          # 1: libFuzzer instrumentation (clang)
FUZZ_SECONDS ?= 10
# parallel compile jobs of test and demo
JOBS     ?= $(shell nproc 2>/dev/null || echo 2)
SHARED_DIR ?= $(abspath ../shared)

Q := $(if $(filter 1,$(V)),,@)

# Debian packages every build, test, benchmark and the demo need.
DEPS_DEB := build-essential pkg-config clang libclang-rt-14-dev \
	libgpiod-dev gpiod libusb-1.0-0-dev umockdev libumockdev-dev \
	libopenimageio-dev libassimp-dev libzstd-dev zstd libcjson-dev \
	libssl-dev libinih-dev zlib1g-dev libqhull-dev \
	libegl-dev libgles-dev libgl-dev libepoxy-dev libegl-mesa0 libgl1-mesa-dri libgbm-dev \
	libsystemd-dev libcmocka-dev python3 python3-scipy python3-numpy \
	python-matplotlib-data libdlib-dev libdlib-data libblas-dev liblapack-dev \
	libjpeg-dev libpng-dev jq libsuitesparse-dev libsqlite3-dev sqlite3 libpq-dev postgresql \
	postgresql-common libseccomp-dev libfuse3-dev fuse3 libsodium-dev python3-dissononce \
	python3-onnx libopencv-dnn-dev
# npm packages used by tests (installed under $(BUILDDIR)/npm).
DEPS_NPM := gltf-validator@2.0.0-dev.3.10

pkg_cflags = $(shell $(PKG_CONFIG) --cflags $(1) 2>/dev/null)
pkg_libs   = $(shell $(PKG_CONFIG) --libs $(1) 2>/dev/null)

WARN     := -Wall -Wextra -Werror
CPPFLAGS += -I. -D_GNU_SOURCE -MMD -MP
CFLAGS   ?= -O2 -g
CFLAGS   += -std=gnu11 $(WARN) -fPIC
CXXFLAGS ?= -O2 -g
CXXFLAGS += -std=gnu++17 $(WARN) -fPIC
LDFLAGS  +=
LDLIBS   += -lm -lpthread

ifeq ($(SAN),1)
SANFLAGS := -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined
CFLAGS   += $(SANFLAGS)
CXXFLAGS += $(SANFLAGS)
LDFLAGS  += $(SANFLAGS)
endif
ifeq ($(FUZZ),1)
CC  := clang
CXX := clang++
FUZZFLAGS := -fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
CFLAGS   += $(FUZZFLAGS)
CXXFLAGS += $(FUZZFLAGS)
LDFLAGS  += -fsanitize=address,undefined
endif

OBJDIR := $(BUILDDIR)/obj
# Link inputs of a rule: its objects, then its archives as one group.
link_inputs = $(filter %.o,$^) -Wl,--start-group $(filter %.a,$^) -Wl,--end-group

obj = $(patsubst %.c,$(OBJDIR)/%.o,$(patsubst %.cpp,$(OBJDIR)/%.o,$(1)))

# Lists the fragments extend.
PROGRAMS :=		# installed binaries in $(BUILDDIR)/
TEST_PROGS :=		# test executables; run by tests/run-tests.sh
BENCH_PROGS :=		# benchmark programs: built by make test so they cannot rot
TEST_SCRIPTS :=		# shell tests (print PASS:/FAIL: lines)
FUZZERS :=		# names; tests/fuzz/fuzz_NAME.c -> $(BUILDDIR)/fuzz/fuzz_NAME
BENCHES :=		# names; each fragment defines bench-NAME

.SECONDARY:
.DELETE_ON_ERROR:
.PHONY: all help deps test test-normal test-san test-fuzz check bench fuzz demo clean fuzzers

## all: build every program and test (default)
all:

include common/common.mk
include firmware/firmware.mk
include board/install.mk
ifeq ($(ARCH),arm64)
include tests/arm64.mk
ifneq ($(SYSROOT),)
include host/host.mk
endif
else
include board/board.mk
include host/host.mk
include tests/tests.mk
endif
include debian/deb.mk

all: $(PROGRAMS) $(TEST_PROGS)

$(OBJDIR)/%.o: %.c
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  CC      $<")
	$(Q)$(CC) $(CPPFLAGS) $(CFLAGS) $(EXTRA_CFLAGS) -c -o $@ $<

$(OBJDIR)/%.o: %.cpp
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  CXX     $<")
	$(Q)$(CXX) $(CPPFLAGS) $(CXXFLAGS) $(EXTRA_CXXFLAGS) -c -o $@ $<

## help: list the targets
help:
	@sed -n 's/^## //p' $(MAKEFILE_LIST)

## deps: install every Debian and npm package needed (root; idempotent)
deps:
	@missing=$$(for p in $(DEPS_DEB); do dpkg-query -W -f='$${Status}\n' $$p 2>/dev/null | grep -q 'ok installed' || echo $$p; done); \
	if [ -n "$$missing" ]; then \
		if [ "$$(id -u)" != 0 ]; then \
			echo "make deps: missing packages:$$missing"; \
			echo "make deps: run as root: apt-get update && apt-get install -y$$missing"; exit 1; \
		fi; \
		echo "make deps: installing$$missing"; \
		apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q $$missing || exit 1; \
	fi
	@missing=$$(for p in $(DEPS_DEB_ARM64); do dpkg-query -W -f='$${Status}\n' $$p 2>/dev/null | grep -q 'ok installed' || echo $$p; done); \
	if [ -n "$$missing" ]; then \
		if [ "$$(id -u)" != 0 ]; then \
			echo "make deps: missing arm64 cross packages:$$missing"; \
			echo "make deps: run as root: dpkg --add-architecture arm64 && apt-get update && apt-get install --no-install-recommends -y$$missing"; exit 1; \
		fi; \
		echo "make deps: installing (arm64 cross)" $$missing; \
		dpkg --print-foreign-architectures | grep -qx arm64 || dpkg --add-architecture arm64 || exit 1; \
		apt-get update -q || exit 1; \
		rm=$$(apt-get -s install --no-install-recommends $$missing | sed -n 's/^Remv \([^ ]*\).*/\1/p'); \
		if [ -n "$$rm" ]; then echo "make deps: installing" $$missing "would remove" $$rm "- not done"; exit 1; fi; \
		DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $$missing || exit 1; \
	fi
	@if [ ! -d $(BUILDDIR)/npm/node_modules/gltf-validator ]; then \
		if command -v npm >/dev/null; then \
			mkdir -p $(BUILDDIR)/npm && npm install --silent --no-audit --no-fund --prefix $(BUILDDIR)/npm $(DEPS_NPM) || exit 1; \
		else echo "make deps: npm not found (needed for the glTF validator test)"; exit 1; fi; \
	fi
	@host/landmarks/model/fetch_model.sh $(MODELDIR) $(MODELDIR)/.cache
	@echo "make deps: all dependencies present"

## test: build the packages, run every test normally, with ASan+UBSan and for arm64 (qemu), then the fuzzers briefly
test: deps
	@mkdir -p $(BUILDDIR)
	@rm -f $(BUILDDIR)/test-results.txt $(BUILDDIR)/test-results.txt.skips $(BUILDDIR)/test-results.txt.fails
	@echo "=== [packages] make deb deb-arm64-station (for tests/integration/system_files.sh; log in $(BUILDDIR)/deb.log)"
# (not deb-arm64: its sysroot and arm64 scanfit add about 10 min to a fresh clone's run)
	$(Q)if $(MAKE) --no-print-directory deb deb-arm64-station > $(BUILDDIR)/deb.log 2>&1; then \
		echo "PASS: the scanstation (amd64, arm64) and scanfit (amd64) packages built and are lintian clean"; \
		echo "packages 1 0 0" >> $(BUILDDIR)/test-results.txt; \
	else tail -30 $(BUILDDIR)/deb.log; \
		echo "FAIL: make deb deb-arm64-station failed (log: $(BUILDDIR)/deb.log)" | tee -a $(BUILDDIR)/test-results.txt.fails; \
		echo "packages 0 1 0" >> $(BUILDDIR)/test-results.txt; fi
	$(Q)$(MAKE) --no-print-directory -j$(JOBS) test-normal
	$(Q)$(MAKE) --no-print-directory -j$(JOBS) BUILDDIR=$(BUILDDIR)/san SAN=1 RESULTS=$(abspath $(BUILDDIR))/test-results.txt test-normal
	$(Q)$(MAKE) --no-print-directory -j$(JOBS) ARCH=arm64 BUILDDIR=$(BUILDDIR)/arm64 RESULTS=$(abspath $(BUILDDIR))/test-results.txt test-normal
	$(Q)$(MAKE) --no-print-directory -j$(JOBS) BUILDDIR=$(BUILDDIR)/fuzzbuild FUZZ=1 RESULTS=$(abspath $(BUILDDIR))/test-results.txt test-fuzz
	@tests/summary.sh $(BUILDDIR)/test-results.txt

RESULTS ?= $(abspath $(BUILDDIR))/test-results.txt
TEST_LABEL ?= $(if $(filter 1,$(SAN)),asan+ubsan,normal)
test-normal: $(PROGRAMS) $(TEST_PROGS) $(BENCH_PROGS)
	@mkdir -p $(BUILDDIR)
	@BUILDDIR=$(abspath $(BUILDDIR)) SHARED_DIR=$(SHARED_DIR) SAN=$(SAN) TEST_RUNNER="$(TEST_RUNNER)" \
		tests/run-tests.sh --label "$(TEST_LABEL)" --results $(RESULTS) \
		-- $(TEST_PROGS) $(TEST_SCRIPTS)

test-fuzz: fuzzers
	@BUILDDIR=$(abspath $(BUILDDIR)) tests/run-fuzz.sh --seconds $(FUZZ_SECONDS) --results $(RESULTS) -- $(FUZZERS)

fuzzers: $(addprefix $(BUILDDIR)/fuzz/fuzz_,$(FUZZERS))

## fuzz: run every fuzz target for FUZZ_SECONDS each (clang libFuzzer)
fuzz:
	$(Q)$(MAKE) --no-print-directory BUILDDIR=$(BUILDDIR)/fuzzbuild FUZZ=1 RESULTS=$(abspath $(BUILDDIR))/fuzz-results.txt test-fuzz

## bench: run every benchmark; bench-NAME runs one and writes $(BUILDDIR)/bench/NAME.json
bench: $(addprefix bench-,$(BENCHES))

## demo: the emulated station scans, the host downloads and fits; outputs in $(BUILDDIR)/demo/
demo: deps
	$(Q)$(MAKE) --no-print-directory -j$(JOBS) $(PROGRAMS)
	$(Q)BUILDDIR=$(abspath $(BUILDDIR)) SHARED_DIR=$(SHARED_DIR) board/emu/demo.sh

## clean: remove $(BUILDDIR)
clean:
	rm -rf $(BUILDDIR)

-include $(shell find $(BUILDDIR)/obj -name '*.d' 2>/dev/null)
