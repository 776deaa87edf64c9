# c_runtime/build.mk: the C library, its example, C tests, the cffi extension and the benchmark.
# Included by the top-level Makefile. Building the library needs cc, make and Ipopt only (no Python);
# `codegen` and the cffi extension need the venv.
#
#   make codegen   configs/*.toml -> generated/ (CasADi functions + problem descriptors)
#   make build     build/lib/libquadnmpc.{a,so}, build/include/, build/lib/pkgconfig/quadnmpc.pc,
#                  build/bin/firmware_point_stabilisation, build/bin/qn_hil_node (the controller
#                  process of `quadnmpc hil`), and pybind/_ffi*.so when .venv exists. A config
#                  newer than the generated code is regenerated first (quadnmpc codegen --config).
#   make build GENERATED=DIR QN_BUILD=BDIR   the same from a folder of `quadnmpc codegen --out DIR`
#                  (your own airframe, out of the tree) into BDIR (the cffi extension in BDIR/python:
#                  QUADNMPC_BUILD=BDIR makes run, hil and campaign fly it); make install takes both too
#   make ctest     the C tests (build/bin/test_*), including a pkg-config link of a small program
#   make pybind    the cffi extension only
#   make bench     per-step solve times: the C library with each KKT solver, the casadi backend, and
#                  acados SQP and SQP-RTI where ../shared/acados_bench/ built it
#   make bench-horizon  time per step against N = 10, 20, 40, 80 (C alone, every KKT solver)
#   make bench-cold     Ipopt iterations of cold solves over 1024 states of the flight envelope

QN_CC        ?= cc
QN_OBJCOPY   ?= objcopy
QN_READELF   ?= readelf
QN_PYTHON    ?= .venv/bin/python
QN_BUILD     ?= build
QN_OBJ       := $(QN_BUILD)/obj
QN_SONAME    := libquadnmpc.so.0
# The one version: QN_VERSION in the public header (make, setup.py and the CMake package read it).
QN_SOVERSION := $(firstword $(shell sed -n 's/^\#define QN_VERSION "\(.*\)"/\1/p' c_runtime/include/*.h))
# A cross build (cross.mk) passes its own toolchain, pkg-config, SuiteSparse headers and link flags.
QN_AR        ?= ar
QN_PKG_CONFIG ?= pkg-config
QN_SUITESPARSE_INCLUDE ?= /usr/include/suitesparse
QN_DEP_LDFLAGS ?=
# The sanitizer builds (hardening.mk) re-run these rules into their own QN_BUILD with
# QN_SANITIZE='-fsanitize=... -O1 -g': it ends every compile line and every link line.
QN_SANITIZE  ?=
QN_IPOPT_CFLAGS := $(shell $(QN_PKG_CONFIG) --cflags ipopt 2>/dev/null)
QN_IPOPT_LIBS   := $(or $(shell $(QN_PKG_CONFIG) --libs ipopt 2>/dev/null),-lipopt -lm)
# The KKT solver (kkt_ldl.c) is SuiteSparse's LDL with AMD (Debian's libsuitesparse-dev).
# -isystem: Ipopt's C++ headers are not warnings-clean at -Wextra; ours must be.
QN_DEP_CFLAGS := $(patsubst -I%,-isystem %,$(QN_IPOPT_CFLAGS)) -isystem $(QN_SUITESPARSE_INCLUDE)
QN_LIBS       := $(QN_IPOPT_LIBS) $(QN_DEP_LDFLAGS) -lldl -lamd -lstdc++ -pthread $(QN_SANITIZE)
# -MMD -MP: every object depends on the headers it includes (build/obj/**/*.d)
QN_CFLAGS    := -std=c99 -O2 -fPIC -fvisibility=hidden -Wall -Wextra -Werror -MMD -MP $(QN_SANITIZE)
# The one C++ file (ipopt_app.cpp: Ipopt's C++ application API, behind C linkage).
QN_CXX       ?= c++
QN_CXXFLAGS  := -std=c++11 -O2 -fPIC -fvisibility=hidden -Wall -Wextra -Werror -MMD -MP $(QN_SANITIZE)
# CasADi's generated C leaves some parameters unused; everything else is warnings-clean.
QN_GEN_CFLAGS := -std=c99 -O2 -fPIC -fvisibility=hidden -Wall -Wextra -Wno-unused-parameter -Werror -MMD -MP \
                 $(QN_SANITIZE)

# ipopt_clock.cpp replaces Ipopt's getrusage clocks (docs/c_runtime.md, "Ipopt's clocks");
# QN_IPOPT_TIMING=1 leaves it out, for firmware that reads Ipopt's own timing statistics. The stamp
# relinks the library when the choice changes.
QN_IPOPT_TIMING ?=
QN_RUNTIME_SRC := $(filter-out $(if $(QN_IPOPT_TIMING),c_runtime/src/ipopt_clock.cpp),\
                    $(wildcard c_runtime/src/*.c) $(wildcard c_runtime/src/*.cpp))
QN_CLOCK_STAMP := $(QN_OBJ)/ipopt-timing-$(if $(QN_IPOPT_TIMING),ipopt,quadnmpc)
# The generated code the library is built from (quadnmpc codegen --out DIR), and the configs it
# was generated from (the manifest's config_path, relative to it): a newer config is regenerated.
GENERATED      ?= generated
QN_GEN         := $(patsubst %/,%,$(GENERATED))
QN_GEN_CONFIGS := $(addprefix $(QN_GEN)/,$(sort $(shell sed -n 's/^ *"config_path": "\(.*\)",\{0,1\}$$/\1/p' $(QN_GEN)/manifest.json 2>/dev/null)))
QN_GEN_SRC     := $(sort $(wildcard $(QN_GEN)/*.c))
QN_GEN_HDR     := $(sort $(wildcard $(QN_GEN)/qn_problem_*.h))
QN_RUNTIME_OBJ := $(patsubst c_runtime/src/%,$(QN_OBJ)/runtime/%.o,$(QN_RUNTIME_SRC))
QN_GEN_OBJ     := $(patsubst $(QN_GEN)/%.c,$(QN_OBJ)/generated/%.o,$(QN_GEN_SRC))
QN_OBJS        := $(QN_RUNTIME_OBJ) $(QN_GEN_OBJ)
QN_LIB_A       := $(QN_BUILD)/lib/libquadnmpc.a
QN_LIB_SO      := $(QN_BUILD)/lib/libquadnmpc.so
QN_PC          := $(QN_BUILD)/lib/pkgconfig/quadnmpc.pc
# The library's one relocatable object: only the public qn_* API and the qn_problem_<variant>
# descriptors stay global in it (the static library then exports what the shared one does).
QN_LIB_OBJ     := $(QN_OBJ)/libquadnmpc.o
QN_HEADERS     := $(QN_BUILD)/include/quadnmpc.h $(QN_BUILD)/include/quadnmpc_problem.h \
                  $(patsubst $(QN_GEN)/%,$(QN_BUILD)/include/%,$(QN_GEN_HDR))
QN_EXAMPLE     := $(QN_BUILD)/bin/firmware_point_stabilisation
QN_HIL_NODE    := $(QN_BUILD)/bin/qn_hil_node
QN_CTESTS      := $(QN_BUILD)/bin/test_runtime $(QN_BUILD)/bin/test_kkt_ldl $(QN_BUILD)/bin/test_firmware \
                  $(QN_BUILD)/bin/test_clock $(QN_BUILD)/bin/test_ipopt_options

.PHONY: codegen build qn-lib pybind ctest bench bench-s1 bench-horizon bench-cold

codegen: $(VENV_STAMP)
	$(QN_PYTHON) -m quadnmpc codegen

# A config edited since its code was generated: regenerate its variants (the others stay), then
# build in a sub-make, which sees the new files.
build: $(QN_GEN)/manifest.json
	@$(MAKE) --no-print-directory qn-build

$(QN_GEN)/manifest.json: $(QN_GEN_CONFIGS)
	@[ -x $(QN_PYTHON) ] || { echo "make build: $? changed since $(QN_GEN)/ was generated: run make setup (codegen needs the venv), then make build again" >&2; exit 2; }
	$(QN_PYTHON) -m quadnmpc codegen --out $(QN_GEN) $(addprefix --config ,$?) $(QN_CODEGEN_FLAGS)

.PHONY: qn-build
# the example flies the paper setting's variants: built where they are generated
qn-build: qn-lib $(if $(wildcard $(QN_GEN)/qn_problem_paper_*.h),$(QN_EXAMPLE)) $(QN_HIL_NODE)
	@echo "$(abspath $(QN_GEN))" > $(QN_BUILD)/generated-from
	@if [ -x $(QN_PYTHON) ]; then $(MAKE) --no-print-directory pybind; fi

qn-lib: $(QN_LIB_A) $(QN_LIB_SO) $(QN_HEADERS) $(QN_PC)

$(QN_OBJ)/runtime/%.c.o: c_runtime/src/%.c
	@mkdir -p $(@D)
	$(QN_CC) $(QN_CFLAGS) -Ic_runtime/include $(QN_DEP_CFLAGS) -c $< -o $@

$(QN_OBJ)/runtime/%.cpp.o: c_runtime/src/%.cpp
	@mkdir -p $(@D)
	$(QN_CXX) $(QN_CXXFLAGS) -Ic_runtime/include $(QN_DEP_CFLAGS) -c $< -o $@

$(QN_OBJ)/generated/%.o: $(QN_GEN)/%.c
	@mkdir -p $(@D)
	$(QN_CC) $(QN_GEN_CFLAGS) -Ic_runtime/include -I$(QN_GEN) -c $< -o $@

-include $(QN_OBJS:.o=.d)

# Link every object into one, then make local all but its default-visibility globals (hidden
# internals, CasADi's generated functions and the C++ templates' weak copies). The manifest: a
# variant removed from the generated folder leaves the library too.
$(QN_CLOCK_STAMP):
	@mkdir -p $(@D)
	rm -f $(QN_OBJ)/ipopt-timing-*
	touch $@

$(QN_LIB_OBJ): $(QN_OBJS) $(wildcard $(QN_GEN)/manifest.json) $(QN_CLOCK_STAMP)
	$(QN_CC) -r -nostdlib -o $@.all $(QN_OBJS)
	$(QN_READELF) -sW $@.all | awk '$$5 == "GLOBAL" && $$6 == "DEFAULT" && $$7 != "UND" {print $$8}' > $@.exports
	$(QN_OBJCOPY) --keep-global-symbols=$@.exports $@.all $@
	rm -f $@.all

$(QN_LIB_A): $(QN_LIB_OBJ)
	@mkdir -p $(@D)
	rm -f $@
	$(QN_AR) rcs $@ $^

$(QN_LIB_SO): $(QN_OBJS) $(wildcard $(QN_GEN)/manifest.json) $(QN_CLOCK_STAMP)
	@mkdir -p $(@D)
	$(QN_CC) -shared -Wl,-soname,$(QN_SONAME) -o $(@D)/libquadnmpc.so.$(QN_SOVERSION) $(QN_OBJS) $(QN_LIBS)
	ln -sf libquadnmpc.so.$(QN_SOVERSION) $(@D)/$(QN_SONAME)
	ln -sf $(QN_SONAME) $@

$(QN_BUILD)/include/%.h: c_runtime/include/%.h
	@mkdir -p $(@D)
	cp $< $@

$(QN_BUILD)/include/%.h: $(QN_GEN)/%.h
	@mkdir -p $(@D)
	cp $< $@

$(QN_PC): c_runtime/quadnmpc.pc.in
	@mkdir -p $(@D)
	sed -e 's|@VERSION@|$(QN_SOVERSION)|' -e 's|@PREFIX@|$(abspath $(QN_BUILD))|' $< > $@

# The example links the static library, as firmware would.
$(QN_EXAMPLE): c_runtime/examples/firmware_point_stabilisation.c $(QN_LIB_A) $(QN_HEADERS)
	@mkdir -p $(@D)
	$(QN_CC) -std=c99 -O2 -Wall -Wextra -Werror -I$(QN_BUILD)/include $< $(QN_LIB_A) $(QN_LIBS) -lm -o $@

# test_kkt_ldl.c drives the private MA27 adapters (kkt_ldl.h, kkt_block.h), local to the library:
# it links the adapters' objects themselves
QN_KKT_OBJ := $(QN_OBJ)/runtime/kkt_ldl.c.o $(QN_OBJ)/runtime/kkt_block.c.o $(QN_OBJ)/runtime/kkt_block_solve.c.o \
              $(QN_OBJ)/runtime/kkt_ordering.c.o $(QN_OBJ)/runtime/kkt_cache.c.o \
              $(QN_OBJ)/runtime/kkt_upper.c.o
$(QN_BUILD)/bin/test_kkt_ldl: c_runtime/tests/test_kkt_ldl.c $(QN_KKT_OBJ) $(QN_HEADERS)
	@mkdir -p $(@D)
	$(QN_CC) -std=c99 -O0 -g -Wall -Wextra -Werror -I$(QN_BUILD)/include -Ic_runtime/src $(QN_DEP_CFLAGS) $< $(QN_KKT_OBJ) $(QN_LIBS) -lm -o $@

# test_ipopt_options.cpp checks the kept options list (private to the library) against Ipopt's own
$(QN_BUILD)/bin/test_ipopt_options: c_runtime/tests/test_ipopt_options.cpp $(QN_OBJ)/runtime/ipopt_options.cpp.o
	@mkdir -p $(@D)
	$(QN_CXX) -std=c++11 -O0 -g -Wall -Wextra -Werror $(QN_SANITIZE) -Ic_runtime/src $(QN_DEP_CFLAGS) $< \
	  $(QN_OBJ)/runtime/ipopt_options.cpp.o $(QN_LIBS) -o $@

# The HIL controller node: the node and its wire, the static library and $(QN_LIBS) (a cross build
# reuses QN_HIL_NODE_SRC and QN_HIL_NODE_CFLAGS with its own QN_CC); it knows every generated variant.
QN_HIL_NODE_SRC    := c_runtime/examples/qn_hil_node.c c_runtime/examples/qn_hil_wire.c
QN_HIL_NODE_CFLAGS  = -std=c99 -O2 -Wall -Wextra -Werror \
  -DQN_HIL_VARIANTS='$(foreach h,$(QN_GEN_HDR),X($(patsubst $(QN_GEN)/qn_problem_%.h,%,$(h))))'

$(QN_HIL_NODE): $(QN_HIL_NODE_SRC) c_runtime/examples/qn_hil_protocol.h c_runtime/examples/qn_hil_wire.h                 $(QN_LIB_A) $(QN_HEADERS)
	@mkdir -p $(@D)
	$(QN_CC) $(QN_HIL_NODE_CFLAGS) -I$(QN_BUILD)/include $(QN_HIL_NODE_SRC) $(QN_LIB_A) $(QN_LIBS) -lm -o $@

# test_clock.c checks the clocks the library was built with
$(QN_BUILD)/bin/test_clock: QN_TEST_DEFS := $(if $(QN_IPOPT_TIMING),-DQN_IPOPT_TIMING)
$(QN_BUILD)/bin/test_%: c_runtime/tests/test_%.c $(QN_LIB_A) $(QN_HEADERS)
	@mkdir -p $(@D)
	$(QN_CC) -std=c99 -O0 -g -Wall -Wextra -Werror $(QN_TEST_DEFS) -I$(QN_BUILD)/include -Ic_runtime/src $< $(QN_LIB_A) $(QN_LIBS) -lm -o $@

ctest: qn-lib $(QN_CTESTS)
	@for t in $(QN_CTESTS); do echo "== $$t"; (cd $(QN_BUILD) && ../$$t) || exit 1; done
	sh c_runtime/tests/test_pkgconfig.sh $(QN_BUILD)

pybind: $(QN_LIB_SO) $(QN_HEADERS) pybind/build_ffi.py
	$(QN_PYTHON) pybind/build_ffi.py --build $(QN_BUILD) $(if $(filter build,$(QN_BUILD)),,--out $(QN_BUILD)/python)

$(QN_BUILD)/bin/bench_c: bench/bench_c.c $(QN_LIB_A) $(QN_HEADERS)
	@mkdir -p $(@D)
	$(QN_CC) -std=c99 -O2 -Wall -Wextra -Werror -I$(QN_BUILD)/include $< $(QN_LIB_A) $(QN_LIBS) -lm -o $@

bench: build $(QN_BUILD)/bin/bench_c
	$(QN_PYTHON) bench/bench_solve.py

bench-s1: build $(QN_BUILD)/bin/bench_c
	$(QN_PYTHON) bench/bench_s1.py --rounds $(or $(ROUNDS),5)

# make bench-horizon: bench_c over variants of other horizons, generated into $(QN_HB)/generated by
# bench_horizon.py, linked with the runtime's objects (the library and generated/ stay as they are).
QN_HB          := $(QN_BUILD)/bench-horizon
QN_HB_SRC      := $(sort $(wildcard $(QN_HB)/generated/*.c))
QN_HB_VARIANTS := $(patsubst $(QN_HB)/generated/qn_problem_%.c,%,$(filter $(QN_HB)/generated/qn_problem_%.c,$(QN_HB_SRC)))

$(QN_HB)/bench_c: bench/bench_c.c $(QN_RUNTIME_OBJ) $(QN_HB_SRC)
	$(QN_CC) $(QN_GEN_CFLAGS) -Ic_runtime/include -I$(QN_HB)/generated \
	  -DQN_BENCH_VARIANTS='$(foreach v,$(QN_HB_VARIANTS),X($(v)))' $< $(QN_HB_SRC) $(QN_RUNTIME_OBJ) $(QN_LIBS) -lm -o $@

bench-horizon: qn-lib
	$(QN_PYTHON) bench/bench_horizon.py $(QN_HB)

bench-cold: build
	$(QN_PYTHON) bench/bench_cold.py
