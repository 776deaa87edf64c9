# cross.mk: the library for 64-bit ARM onboard computers (issue 11; docs/onboard.md). Included by the
# top-level Makefile after c_runtime/build.mk, whose rules it re-runs with another toolchain and
# build directory (no copy of them here).
#
#   make cross ARCH=aarch64   the cross toolchain and qemu-user (Debian packages), the arm64 sysroot
#                             (build/aarch64/sysroot, downloaded once, c_runtime/cross/aarch64_sysroot.sh),
#                             then build/aarch64/lib/libquadnmpc.{a,so}, build/aarch64/include/,
#                             build/aarch64/lib/pkgconfig/{quadnmpc,ipopt}.pc, the firmware example
#                             and the C tests, from the committed generated/
#   make test-aarch64         the C tests and the example's closed loops under qemu-aarch64, compared
#                             with the native ones (tests/test_aarch64.py); not part of `make test`

ARCH ?=
QN_X          := build/aarch64
QN_X_TRIPLE   := aarch64-linux-gnu
QN_X_SYSROOT  := $(abspath $(QN_X))/sysroot
QN_X_MA       := $(QN_X_SYSROOT)/usr/lib/$(QN_X_TRIPLE)
QN_X_PKG_CONFIG := env PKG_CONFIG_LIBDIR=$(abspath $(QN_X))/lib/pkgconfig PKG_CONFIG_PATH= pkg-config
# Ipopt lives in the sysroot's /usr/lib (Debian's is not multiarch); what it needs in turn is found
# through -rpath-link, as the target's loader will find it.
# (QN_OBJCOPY, QN_READELF: binutils of the target, for build.mk's rule that post-processes objects)
QN_X_VARS := QN_BUILD=$(QN_X) QN_CC=$(QN_X_TRIPLE)-gcc QN_CXX=$(QN_X_TRIPLE)-g++ QN_AR=$(QN_X_TRIPLE)-ar \
             QN_OBJCOPY=$(QN_X_TRIPLE)-objcopy QN_READELF=$(QN_X_TRIPLE)-readelf \
             QN_PKG_CONFIG='$(QN_X_PKG_CONFIG)' QN_SUITESPARSE_INCLUDE=$(QN_X_SYSROOT)/usr/include/suitesparse \
             QN_DEP_LDFLAGS='-L$(QN_X_MA) -Wl,-rpath-link,$(QN_X_MA):$(QN_X_SYSROOT)/usr/lib:$(QN_X_SYSROOT)/lib/$(QN_X_TRIPLE)'
QN_X_DEBS := gcc-$(QN_X_TRIPLE) g++-$(QN_X_TRIPLE) qemu-user

.PHONY: cross cross-toolchain test-aarch64

cross-toolchain:
	@[ "$(ARCH)" = aarch64 ] || { echo "make cross: ARCH=aarch64 is the one supported target (got '$(ARCH)')" >&2; exit 2; }
	@$(MAKE) --no-print-directory deps DEB_PACKAGES="$(QN_X_DEBS)" DEB_STAMP=$(QN_X)/.deb-packages
	@$(MAKE) --no-print-directory $(QN_X)/lib/pkgconfig/ipopt.pc

$(QN_X_SYSROOT)/.complete: c_runtime/cross/aarch64_sysroot.sh
	bash $< $(QN_X)

# The sysroot's ipopt.pc with its prefix and -L paths moved into the sysroot.
$(QN_X)/lib/pkgconfig/ipopt.pc: $(QN_X_SYSROOT)/.complete
	@mkdir -p $(@D)
	sed -e 's|^prefix=/usr|prefix=$(QN_X_SYSROOT)/usr|' -e 's|-L/|-L$(QN_X_SYSROOT)/|g' \
	  $(QN_X_SYSROOT)/usr/lib/pkgconfig/ipopt.pc > $@

cross: cross-toolchain
	$(MAKE) --no-print-directory qn-lib $(QN_X)/bin/firmware_point_stabilisation $(QN_X)/bin/qn_hil_node \
	  $(QN_CTESTS:$(QN_BUILD)/%=$(QN_X)/%) $(QN_X_VARS)

# The C tests and the example run under `env QEMU_LD_PREFIX=<sysroot> qemu-aarch64` (the sysroot
# script links its blas/ and lapack/ alternatives into the multiarch dir, so no LD_LIBRARY_PATH).
test-aarch64: ARCH := aarch64
test-aarch64: cross $(VENV_STAMP)
	QN_AARCH64_REQUIRED=1 $(PY) -m pytest -q tests/test_aarch64.py
