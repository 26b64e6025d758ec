# The Debian package (issue 18, part 2).
#
#   make deb        lasercal_<version>_<arch>.deb in $(DEB_DIR), built with
#                   dpkg-buildpackage -us -uc -b from a clean copy of the tree
#                   (the files git knows, uncommitted edits included; never the
#                   build trees), then checked with lintian: no error and no
#                   warning that debian/lasercal.lintian-overrides does not
#                   justify
#   make check-deb  make deb, then tests/deb/install.sh: the package installed
#                   into a scratch root (an overlay of this machine's own root
#                   in a private mount namespace), its files and maintainer
#                   scripts checked, the hardened unit started under a real
#                   systemd there, then removed and purged
#
# check-deb is in CHECK_TARGETS (make check, what CI runs).

DEPS_PKGS += debhelper dpkg-dev fakeroot lintian

DEB_VERSION := $(shell awk -F'[()]' 'NR == 1 { print $$2 }' debian/changelog)
DEB_ARCH    := $(shell dpkg --print-architecture 2>/dev/null)
DEB_DIR     ?= $(BUILD)/deb
DEB_FILE    := $(DEB_DIR)/lasercal_$(DEB_VERSION)_$(DEB_ARCH).deb
DEB_SRC     := $(DEB_DIR)/src/lasercal-$(DEB_VERSION)

.PHONY: deb check-deb
CHECK_TARGETS += check-deb

deb:
	@command -v dpkg-buildpackage >/dev/null && command -v lintian >/dev/null || \
	  { echo "make deb: dpkg-buildpackage or lintian missing (make deps)"; exit 1; }
	@start=$$(date +%s); rm -rf $(DEB_DIR) && mkdir -p $(DEB_SRC) && \
	if git rev-parse --is-inside-work-tree >/dev/null 2>&1; then \
	  git ls-files -z --cached --others --exclude-standard | \
	    tar --null --ignore-failed-read -T - -cf - 2>/dev/null | tar -xf - -C $(DEB_SRC); \
	else \
	  tar --exclude='./build*' --exclude=./.git -cf - . | tar -xf - -C $(DEB_SRC); \
	fi && \
	( cd $(DEB_SRC) && dpkg-buildpackage -us -uc -b -j2 ) >$(DEB_DIR)/build.log 2>&1 || \
	  { tail -n 40 $(DEB_DIR)/build.log; echo "make deb: dpkg-buildpackage failed (log $(DEB_DIR)/build.log)"; exit 1; }; \
	mv $(DEB_DIR)/src/*.deb $(DEB_DIR)/src/*.buildinfo $(DEB_DIR)/src/*.changes $(DEB_DIR)/; \
	echo "make deb: $(DEB_FILE) built in $$(( $$(date +%s) - start )) s"
	@lintian --fail-on error,warning --info $(DEB_DIR)/lasercal_$(DEB_VERSION)_$(DEB_ARCH).changes \
	  >$(DEB_DIR)/lintian.log 2>&1; rc=$$?; cat $(DEB_DIR)/lintian.log; \
	  if [ $$rc -ne 0 ]; then echo "make deb: lintian failed"; exit 1; fi; \
	  echo "make deb: lintian: $$(grep -c '^E:' $(DEB_DIR)/lintian.log) errors, $$(grep -c '^W:' $(DEB_DIR)/lintian.log) warnings"

check-deb: deb
	@DEB=$(DEB_FILE) BUILD=$(BUILD) bash tests/deb/install.sh
