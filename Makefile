# quadnmpc: `make demo` and `make test` set everything up on a fresh Debian 12 machine.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
VENV_STAMP := $(VENV)/.installed
# Debian's Ipopt (3.11.9, MUMPS), SuiteSparse (LDL, AMD: the KKT solver) and what Ipopt's pkg-config names.
DEB_PACKAGES := coinor-libipopt-dev libsuitesparse-dev liblapack-dev libblas-dev pkg-config gcc g++ make cmake
DEB_STAMP := build/.deb-packages

.PHONY: setup deps test demo clean wheel
.DEFAULT_GOAL := demo

setup: $(DEB_STAMP) $(VENV_STAMP)
deps: $(DEB_STAMP)

$(DEB_STAMP):
	@missing=$$(for p in $(DEB_PACKAGES); do dpkg-query -W -f='$${Status}\n' $$p 2>/dev/null | grep -q "ok installed" || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "installing Debian packages: $$missing"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null; \
	  else \
	    echo "missing Debian packages: $$missing (run: sudo apt-get install $$missing)" >&2; exit 1; \
	  fi; \
	fi
	@mkdir -p $(@D) && touch $@

$(VENV_STAMP): pyproject.toml constraints.txt
	@[ -x $(PY) ] || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -c constraints.txt -e '.[test]'
	@touch $@

# `make test`, after the build: the sanitizer builds (ASan + UBSan, TSan: a compile, so they cannot
# rot; hardening.mk) and one closed loop of the firmware example under ASan + UBSan + LSan. Then the
# aarch64 cross build: as root the cross toolchain and qemu-user are installed like the other Debian
# packages (cross.mk QN_X_DEBS) and the arm64 sysroot is downloaded once; tests/test_aarch64.py then
# runs the C tests and the example under qemu. Where that set-up fails (not root and not installed,
# no mirror) the cross build is skipped with a line and the aarch64 tests skip; a build failure fails.
# build runs as a sub-make: the Ipopt flags come from pkg-config, which set-up may have just installed.
test: setup
	@$(MAKE) --no-print-directory build
	@$(MAKE) --no-print-directory -j2 sanitize-build tsan-build > build/sanitizers.log 2>&1 \
	  || { tail -20 build/sanitizers.log; echo "make test: the sanitizer builds failed (build/sanitizers.log)" >&2; exit 1; }
	@$(MAKE) --no-print-directory sanitize-smoke
	@if $(MAKE) --no-print-directory cross-toolchain ARCH=aarch64 > build/cross-toolchain.log 2>&1; then \
	  $(MAKE) --no-print-directory -j2 cross ARCH=aarch64 > build/cross.log 2>&1 \
	    || { tail -20 build/cross.log; echo "make test: the aarch64 cross build failed (build/cross.log)" >&2; exit 1; }; \
	  echo "make test: aarch64 cross build in build/aarch64 (tests/test_aarch64.py runs it under qemu)"; \
	else echo "make test: no aarch64 cross toolchain, qemu or arm64 sysroot ($$(tail -1 build/cross-toolchain.log)); the aarch64 tests skip"; fi
	$(PY) -m pytest -q --durations=25

# The main job: generate and build the C controller, print the certificate, then fly both
# controllers with the C library from the config's first start, each logged to MCAP, and read the
# logs back.
demo: setup
	$(MAKE) --no-print-directory codegen
	$(MAKE) --no-print-directory build
	$(PY) -m quadnmpc certificate
	@for c in proposed terminal; do \
	  echo; echo "== $$c controller, C backend =="; \
	  $(PY) -m quadnmpc run --controller $$c --backend c --log logs/demo-$$c.mcap || exit $$?; \
	  echo "-- read back from logs/demo-$$c.mcap:"; \
	  $(PY) -m quadnmpc log summary logs/demo-$$c.mcap || exit $$?; \
	done

clean:
	rm -rf build pybind/_ffi*.so pybind/_ffi.c pybind/_ffi.o

# build/wheel/quadnmpc-<version>-<python>-<platform>.whl: the package with the C library, its headers,
# the cffi extension, qn_hil_node, the shipped configs and the C runtime's sources (quadnmpc build) inside
# (setup.py); `pip install` it anywhere that has the Debian packages (Ipopt, SuiteSparse).
wheel: setup
	@$(MAKE) --no-print-directory qn-lib $(QN_HIL_NODE)
	$(PY) -m pip wheel -q --no-deps -w build/wheel .

# The C side: codegen, the library, the firmware example, the cffi bindings, benchmarks.
include c_runtime/build.mk
include paper.mk
include hardening.mk
include cross.mk
include install.mk
