# The service's extras for `make install` (issue 7), next to the Makefile's
# install rule: the lasercal user and group (sysusers.d), its state directory
# (tmpfiles.d), and the daily verify timer example (installed, not enabled).
# Under PREFIX/lib, i.e. /usr/lib/... for PREFIX=/usr; systemd also reads
# /usr/local/lib/{sysusers.d,tmpfiles.d,systemd/system}.
SYSUSERSDIR ?= $(PREFIX)/lib/sysusers.d
TMPFILESDIR ?= $(PREFIX)/lib/tmpfiles.d

.PHONY: install-service-extras
install: install-service-extras
install-service-extras:
	install -d $(DESTDIR)$(SYSUSERSDIR) $(DESTDIR)$(TMPFILESDIR) $(DESTDIR)$(UNITDIR)
	install -m 0644 config/lasercal.sysusers $(DESTDIR)$(SYSUSERSDIR)/lasercal.conf
	install -m 0644 config/lasercal.tmpfiles $(DESTDIR)$(TMPFILESDIR)/lasercal.conf
	sed -e 's#/usr/bin/lasercalctl#$(PREFIX)/bin/lasercalctl#' \
	  config/lasercald-verify.service >$(DESTDIR)$(UNITDIR)/lasercald-verify.service
	chmod 0644 $(DESTDIR)$(UNITDIR)/lasercald-verify.service
	install -m 0644 config/lasercald-verify.timer $(DESTDIR)$(UNITDIR)/lasercald-verify.timer
