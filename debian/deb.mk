# debian/deb.mk - `make deb`: the Debian packages scanstation and scanfit
# (amd64), `make deb-arm64`: both for arm64 (cross-built, board/arm64.mk:
# scanstation against the installed :arm64 packages, scanfit against the
# sysroot of `make sysroot-arm64`, since libopenimageio-dev:arm64 and
# libpq-dev:arm64 are not co-installable with the amd64 ones on bookworm);
# `make deb-arm64-station`: scanstation alone. Each builds a copy of
# the tree (tracked and untracked files, and models/ when make deps fetched
# it) in $(DEB_DIR)/src with a debian/changelog made from common/version.h,
# runs dpkg-buildpackage there and lintian on the result; the packages land
# in $(DEB_DIR)/.

# Debian packages of the package build and of tests/integration/system_files.sh
DEPS_DEB += debhelper lintian systemd udev
# the man pages' test (tests/integration/man_pages.sh): groff, man
DEPS_DEB += groff-base man-db

DEB_DIR  ?= $(BUILDDIR)/deb
DEB_JOBS ?= 2
DEB_MAINTAINER := $(shell sed -n 's/^Maintainer: //p' debian/control)
DEB_VERSION    := $(shell sed -n 's/^\#define FIRMWARE_VERSION *"\(.*\)"/\1/p' common/version.h)

.PHONY: deb deb-arm64 deb-arm64-station deb-src
## deb: build the scanstation and scanfit .deb packages (amd64) into $(DEB_DIR)/ and lintian them
deb: deb-src
	cd $(DEB_DIR)/src && DEB_BUILD_OPTIONS="nocheck parallel=$(DEB_JOBS)" \
		dpkg-buildpackage -b -uc -us
	lintian --fail-on error,warning $(DEB_DIR)/scanstation_$(DEB_VERSION)_amd64.changes

## deb-arm64: cross-build the scanstation and scanfit .debs for arm64 into $(DEB_DIR)/ and lintian them
# (-d: scanfit's build dependencies are in the sysroot, not installed;
# make deps checks the station's)
deb-arm64: deb-src sysroot-arm64
	cd $(DEB_DIR)/src && DEB_BUILD_OPTIONS="nocheck parallel=$(DEB_JOBS)" SCANSTATION_SYSROOT=$(SYSROOT_ARM64) \
		dpkg-buildpackage -b -uc -us -aarm64 -d -Pnocheck
	lintian --fail-on error,warning $(DEB_DIR)/scanstation_$(DEB_VERSION)_arm64.changes

## deb-arm64-station: cross-build only the scanstation .deb for arm64 (no sysroot needed)
deb-arm64-station: deb-src
	cd $(DEB_DIR)/src && DEB_BUILD_OPTIONS="nocheck parallel=$(DEB_JOBS)" \
		dpkg-buildpackage -b -uc -us -aarm64 -Ppkg.scanstation.stationonly,nocheck
	lintian --fail-on error,warning $(DEB_DIR)/scanstation_$(DEB_VERSION)_arm64.changes

deb-src:
	rm -rf $(DEB_DIR)/src && mkdir -p $(DEB_DIR)/src
	git ls-files -z --cached --others --exclude-standard | \
		tar --null -T - --ignore-failed-read -cf - | tar -xf - -C $(DEB_DIR)/src
	if [ -d models ]; then tar -cf - --exclude=.cache models | tar -xf - -C $(DEB_DIR)/src; fi
	{ echo "scanstation ($(DEB_VERSION)) unstable; urgency=medium"; echo; \
	  echo "  * Built from $$(git describe --always --dirty) by make deb."; echo; \
	  echo " -- $(DEB_MAINTAINER)  $$(date -R -d @$$(git log -1 --format=%ct))"; \
	} > $(DEB_DIR)/src/debian/changelog
