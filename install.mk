# install.mk: an install that build systems consume (issue 11; docs/onboard.md). Included by the
# top-level Makefile after c_runtime/build.mk and cross.mk.
#
#   make install [PREFIX=/usr/local] [DESTDIR=...] [ARCH=aarch64]
#     $(PREFIX)/lib/libquadnmpc.{a,so*}, $(PREFIX)/include/ (the public headers),
#     $(PREFIX)/lib/pkgconfig/quadnmpc.pc (relocatable: its prefix is ${pcfiledir}/../..; no rpath),
#     $(PREFIX)/lib/cmake/quadnmpc/quadnmpcConfig{,Version}.cmake (quadnmpc::quadnmpc, the shared
#     library, and quadnmpc::quadnmpc_static; Ipopt through pkg-config)
#   With ARCH=aarch64 the same files come from the cross build (build/aarch64).

PREFIX  ?= /usr/local
DESTDIR ?=
QN_INSTALL_DIR := $(DESTDIR)$(PREFIX)
# the generated install files, next to the build they describe
QN_INSTALL_GEN := $(QN_BUILD)/install
QN_VERSION_MAJOR := $(word 1,$(subst ., ,$(QN_SOVERSION)))
QN_INSTALL_SED := sed -e 's|@VERSION@|$(QN_SOVERSION)|g' -e 's|@VERSION_MAJOR@|$(QN_VERSION_MAJOR)|g' \
                      -e 's|@SONAME@|$(QN_SONAME)|g'

.PHONY: install qn-install

ifeq ($(ARCH),aarch64)
install:
	$(MAKE) --no-print-directory cross ARCH=aarch64
	$(MAKE) --no-print-directory qn-install $(QN_X_VARS)
else ifeq ($(ARCH),)
# `make build install`: after build's sub-make, which makes the same library (never both at once)
install: $(if $(filter build,$(MAKECMDGOALS)),build,qn-lib)
	$(MAKE) --no-print-directory qn-install
else
install:
	@echo "make install: ARCH is empty (this machine) or aarch64 (got '$(ARCH)')" >&2; exit 2
endif

$(QN_INSTALL_GEN)/%: c_runtime/install/%.in $(wildcard c_runtime/include/*.h)
	@mkdir -p $(@D)
	$(QN_INSTALL_SED) $< > $@

qn-install: $(QN_LIB_A) $(QN_LIB_SO) $(QN_HEADERS) \
            $(addprefix $(QN_INSTALL_GEN)/,quadnmpc.pc quadnmpcConfig.cmake quadnmpcConfigVersion.cmake)
	install -d $(QN_INSTALL_DIR)/lib/pkgconfig $(QN_INSTALL_DIR)/lib/cmake/quadnmpc $(QN_INSTALL_DIR)/include
	install -m 644 $(QN_LIB_A) $(QN_INSTALL_DIR)/lib/
	install -m 755 $(QN_BUILD)/lib/libquadnmpc.so.$(QN_SOVERSION) $(QN_INSTALL_DIR)/lib/
	ln -sfn libquadnmpc.so.$(QN_SOVERSION) $(QN_INSTALL_DIR)/lib/$(QN_SONAME)
	ln -sfn $(QN_SONAME) $(QN_INSTALL_DIR)/lib/libquadnmpc.so
	install -m 644 $(QN_HEADERS) $(QN_INSTALL_DIR)/include/
	install -m 644 $(QN_INSTALL_GEN)/quadnmpc.pc $(QN_INSTALL_DIR)/lib/pkgconfig/
	install -m 644 $(QN_INSTALL_GEN)/quadnmpcConfig.cmake $(QN_INSTALL_GEN)/quadnmpcConfigVersion.cmake \
	  $(QN_INSTALL_DIR)/lib/cmake/quadnmpc/

# The venv's package metadata carries the version (setup.py reads the header): reinstall when it changes.
QN_VERSION_STAMP := build/.version-$(QN_SOVERSION)
$(VENV_STAMP): $(QN_VERSION_STAMP) setup.py
$(QN_VERSION_STAMP):
	@mkdir -p $(@D) && rm -f build/.version-* && touch $@
