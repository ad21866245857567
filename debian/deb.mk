# debian/deb.mk - `make deb`: the Debian packages scanstation and scanfit
# (amd64), `make deb-arm64`: scanstation for the station's arm64 CPU
# (cross-built, board/arm64.mk; scanfit is not: libopenimageio-dev:arm64 is
# not co-installable with the amd64 one on bookworm). Each builds a copy of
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

.PHONY: deb deb-arm64 deb-src
## deb: build the scanstation and scanfit .deb packages (amd64) into $(DEB_DIR)/ and lintian them
deb: deb-src
	cd $(DEB_DIR)/src && DEB_BUILD_OPTIONS="nocheck parallel=$(DEB_JOBS)" \
		dpkg-buildpackage -b -uc -us
	lintian --fail-on error,warning $(DEB_DIR)/scanstation_$(DEB_VERSION)_amd64.changes

## deb-arm64: cross-build the scanstation .deb for arm64 into $(DEB_DIR)/ and lintian it
deb-arm64: deb-src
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
