# hardening.mk: memory safety, soak, bounded time and threads (issue 6; docs/reliability.md).
# Included at the end of the top-level Makefile (after c_runtime/build.mk, whose variables it uses).
#
#   make sanitize       the library, the firmware example, the C tests and the soak built with
#                       -fsanitize=address,undefined into build/sanitize/; runs the C tests, the
#                       two-thread test, a 600-solve soak (solved closed loops, both variants,
#                       create/free, bad input) and >= 500 closed-loop steps of the example, leak checks on
#                       (c_runtime/tests/lsan.supp lists the leaks that are not ours)
#   make tsan           test_threads.c under ThreadSanitizer (build/tsan/): no data race in quadnmpc
#                       under the documented discipline (Ipopt calls serialized)
#   make valgrind       the firmware example and the C tests under valgrind memcheck
#                       (c_runtime/tests/valgrind.supp)
#   make ctest-threads  c_runtime/tests/test_threads.c: two variants in two pthreads, bit-identical
#   make soak           100,000 solves from C (SOAK_SOLVES=...), RSS and heap at start/warm-up/end,
#                       solve-time distribution; fails when memory grows (c_runtime/tests/soak.c)
#   make bench-bounded  solve wall time against max_cpu_time and deadline_s budgets (bench/bounded_time.py)
# None of these is part of `make test`.

QN_SAN          := $(QN_BUILD)/sanitize
QN_SAN_FLAGS    := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g
# The runtime and every variant (two generated function sets, one per controller at N = 20).
QN_SAN_GEN_SRC  := $(QN_GEN_SRC)
# runtime objects keep their source's suffix (solver.c.o, ipopt_app.cpp.o), as in c_runtime/build.mk
QN_SAN_OBJS     := $(patsubst c_runtime/src/%,$(QN_SAN)/obj/runtime/%.o,$(QN_RUNTIME_SRC)) \
                   $(patsubst $(QN_GEN)/%.c,$(QN_SAN)/obj/generated/%.o,$(QN_SAN_GEN_SRC))
QN_SAN_LIB      := $(QN_SAN)/lib/libquadnmpc.a
QN_SAN_BINS     := $(QN_SAN)/bin/test_runtime $(QN_SAN)/bin/test_kkt_ldl $(QN_SAN)/bin/test_threads \
                   $(QN_SAN)/bin/firmware_point_stabilisation \
                   $(QN_SAN)/bin/soak
# a short soak with a budget out of reach: >= 500 solved closed-loop steps under the sanitizers
QN_SAN_SOAK     := 600 10
# exitcode=23 tells a sanitizer report (errors and leaks) from the example's "not converged" (1)
QN_SAN_ENV      := ASAN_OPTIONS=detect_leaks=1:exitcode=23:abort_on_error=0:detect_stack_use_after_return=1:strict_string_checks=1:check_initialization_order=1 \
                   LSAN_OPTIONS=suppressions=$(abspath c_runtime/tests/lsan.supp):print_suppressions=1 \
                   UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1:exitcode=23
# closed loops of the example (S1 with each variant, and a far start): >= 500 steps in total
QN_SAN_FLIGHTS  := "proposed 2 1 2" "terminal 2 1 2" "proposed 8 0 1"
SOAK_SOLVES     ?= 100000
QN_VALGRIND     := valgrind --tool=memcheck --error-exitcode=99 --leak-check=full --show-leak-kinds=definite \
                   --errors-for-leak-kinds=definite --track-origins=yes \
                   --suppressions=$(abspath c_runtime/tests/valgrind.supp)

QN_TSAN         := $(QN_BUILD)/tsan
QN_TSAN_OBJS    := $(patsubst $(QN_SAN)/%,$(QN_TSAN)/%,$(QN_SAN_OBJS))

.PHONY: sanitize tsan valgrind ctest-threads soak bench-bounded

-include $(QN_SAN_OBJS:.o=.d) $(QN_TSAN_OBJS:.o=.d)

$(QN_SAN)/obj/runtime/%.c.o: c_runtime/src/%.c
	@mkdir -p $(@D)
	$(QN_CC) $(QN_CFLAGS) -O1 $(QN_SAN_FLAGS) -Ic_runtime/include $(QN_DEP_CFLAGS) -c $< -o $@

# ipopt_app.cpp: the same sanitizers on the C++ side (UBSan adds its vptr check there)
$(QN_SAN)/obj/runtime/%.cpp.o: c_runtime/src/%.cpp
	@mkdir -p $(@D)
	$(QN_CXX) $(QN_CXXFLAGS) -O1 $(QN_SAN_FLAGS) -Ic_runtime/include $(QN_DEP_CFLAGS) -c $< -o $@

$(QN_SAN)/obj/generated/%.o: $(QN_GEN)/%.c
	@mkdir -p $(@D)
	$(QN_CC) $(QN_GEN_CFLAGS) -O1 $(QN_SAN_FLAGS) -Ic_runtime/include -I$(QN_GEN) -c $< -o $@

$(QN_SAN_LIB): $(QN_SAN_OBJS)
	@mkdir -p $(@D)
	rm -f $@
	ar rcs $@ $^

$(QN_SAN)/bin/firmware_point_stabilisation: c_runtime/examples/firmware_point_stabilisation.c $(QN_SAN_LIB) $(QN_HEADERS)
	@mkdir -p $(@D)
	$(QN_CC) -std=c99 -O1 $(QN_SAN_FLAGS) -Wall -Wextra -Werror -I$(QN_BUILD)/include $< $(QN_SAN_LIB) $(QN_LIBS) -lm -o $@

$(QN_SAN)/bin/soak: c_runtime/tests/soak.c $(QN_SAN_LIB) $(QN_HEADERS)
	@mkdir -p $(@D)
	$(QN_CC) -std=c99 -O1 $(QN_SAN_FLAGS) -Wall -Wextra -Werror -I$(QN_BUILD)/include $< $(QN_SAN_LIB) $(QN_LIBS) -lm -o $@

# -Ic_runtime/src: test_kkt_ldl.c drives the private MA27 adapter (kkt_ldl.h) directly
$(QN_SAN)/bin/test_%: c_runtime/tests/test_%.c $(QN_SAN_LIB) $(QN_HEADERS)
	@mkdir -p $(@D)
	$(QN_CC) -std=c99 -O1 $(QN_SAN_FLAGS) -Wall -Wextra -Werror -I$(QN_BUILD)/include -Ic_runtime/src $< $(QN_SAN_LIB) $(QN_LIBS) -lm -lpthread -o $@

# The example runs with its default options (50 ms CPU budget per solve). ASan makes a solve ~4-5x
# slower (a few ms with LDL: every step solved on the 2-core VM), but a slower or busier machine can
# miss the budget on the first, cold solve and then never get a plan (exit 1; docs/reliability.md,
# "the miss before the first plan"): only exit code 23 (a sanitizer report) fails the flight.
# First, a deliberate leak proves LeakSanitizer is live.
sanitize: $(QN_SAN_BINS)
	@set -e; cd $(QN_SAN); \
	printf '#include <stdlib.h>\nvoid *p;\nint main(void) { p = malloc(64); p = 0; return 0; }\n' > leak.c; \
	$(QN_CC) $(QN_SAN_FLAGS) leak.c -o leak; rc=0; env $(QN_SAN_ENV) ./leak 2> leak.log || rc=$$?; \
	[ $$rc -eq 23 ] && grep -q "detected memory leaks" leak.log || { echo "LeakSanitizer is not live" >&2; exit 1; }; \
	echo "== sanitize: LeakSanitizer catches a deliberate 64-byte leak (exit 23)"; \
	for t in test_runtime test_kkt_ldl test_threads; do echo "== sanitize: $$t"; env $(QN_SAN_ENV) ./bin/$$t; done; \
	echo "== sanitize: soak $(QN_SAN_SOAK) (solves, budget s)"; rc=0; \
	env $(QN_SAN_ENV) ./bin/soak $(QN_SAN_SOAK) > soak.txt || rc=$$?; \
	[ $$rc -le 1 ] || { cat soak.txt; echo "exit code $$rc: sanitizer report above" >&2; exit 1; }; \
	grep -E "^(statuses|solve_time_ms):" soak.txt; \
	grep -q "^undocumented statuses: 0$$" soak.txt && grep -q "^inputs outside the bounds: 0$$" soak.txt \
	  || { cat soak.txt; echo "soak: undocumented status or input out of bounds" >&2; exit 1; }; \
	echo "(soak's memory verdict does not apply under ASan: its allocator quarantines freed memory; LSan checks leaks)"; \
	steps=0; for f in $(QN_SAN_FLIGHTS); do \
	  echo "== sanitize: firmware_point_stabilisation $$f"; rc=0; \
	  env $(QN_SAN_ENV) ./bin/firmware_point_stabilisation $$f > flight.csv || rc=$$?; \
	  [ $$rc -le 1 ] || { echo "exit code $$rc: sanitizer report above" >&2; exit 1; }; \
	  n=$$(($$(wc -l < flight.csv) - 1)); steps=$$((steps + n)); \
	  echo "$$n steps, exit $$rc ($$([ $$rc -eq 0 ] && echo converged || echo 'not converged')); statuses:" \
	       "$$(tail -n +2 flight.csv | cut -d, -f16 | sort | uniq -c | tr -s ' \n' ' ')"; \
	done; \
	[ $$steps -ge 500 ] || { echo "only $$steps closed-loop steps" >&2; exit 1; }; \
	echo "sanitize: clean (ASan + UBSan + LSan): C tests, two threads, a $(word 1,$(QN_SAN_SOAK))-solve soak, $$steps example steps"

$(QN_TSAN)/obj/runtime/%.c.o: c_runtime/src/%.c
	@mkdir -p $(@D)
	$(QN_CC) $(QN_CFLAGS) -O1 -g -fsanitize=thread -Ic_runtime/include $(QN_DEP_CFLAGS) -c $< -o $@

$(QN_TSAN)/obj/runtime/%.cpp.o: c_runtime/src/%.cpp
	@mkdir -p $(@D)
	$(QN_CXX) $(QN_CXXFLAGS) -O1 -g -fsanitize=thread -Ic_runtime/include $(QN_DEP_CFLAGS) -c $< -o $@

$(QN_TSAN)/obj/generated/%.o: $(QN_GEN)/%.c
	@mkdir -p $(@D)
	$(QN_CC) $(QN_GEN_CFLAGS) -O1 -g -fsanitize=thread -Ic_runtime/include -I$(QN_GEN) -c $< -o $@

$(QN_TSAN)/bin/test_threads: c_runtime/tests/test_threads.c $(QN_TSAN_OBJS) $(QN_HEADERS)
	@mkdir -p $(@D)
	$(QN_CC) -std=c99 -O1 -g -fsanitize=thread -Wall -Wextra -Werror -I$(QN_BUILD)/include $< $(QN_TSAN_OBJS) $(QN_LIBS) -lm -lpthread -o $@

# Ipopt, MUMPS and BLAS are not instrumented: TSan sees quadnmpc's own memory (solver blocks, the
# generated functions' work vectors, qn_eval_dynamics outside the lock) and the lock's order.
# First, a deliberate race proves TSan is live.
tsan: $(QN_TSAN)/bin/test_threads
	@set -e; cd $(QN_TSAN); \
	printf '#include <pthread.h>\nint n;\nstatic void *f(void *a) { (void)a; ++n; return 0; }\nint main(void) { pthread_t t; pthread_create(&t, 0, f, 0); ++n; pthread_join(t, 0); return 0; }\n' > race.c; \
	$(QN_CC) -g -fsanitize=thread race.c -o race -lpthread; rc=0; TSAN_OPTIONS=exitcode=66 ./race 2> race.log || rc=$$?; \
	[ $$rc -eq 66 ] && grep -q "data race" race.log || { echo "ThreadSanitizer is not live" >&2; exit 1; }; \
	echo "== tsan: ThreadSanitizer catches a deliberate race (exit 66)"
	TSAN_OPTIONS=halt_on_error=1:exitcode=66 $(QN_TSAN)/bin/test_threads
	@echo "tsan: no data race reported"

$(QN_BUILD)/bin/soak: c_runtime/tests/soak.c $(QN_LIB_A) $(QN_HEADERS)
	@mkdir -p $(@D)
	$(QN_CC) -std=c99 -O2 -Wall -Wextra -Werror -I$(QN_BUILD)/include $< $(QN_LIB_A) $(QN_LIBS) -lm -o $@

# The example from start S1 (246 steps natively); under valgrind ~4 Ipopt iterations fit the 50 ms
# CPU budget and the first, cold solve needs 18, so no plan is ever made and every step falls back:
# the run does not converge (exit 1), which is fine here: only valgrind's own exit code (99: an
# invalid access or a definite leak) fails the target.
# The C tests run too: their 10 s budgets keep the solved path (accept, warm start) under memcheck.
# valgrind is not in DEB_PACKAGES (`make test` does not need it): installed here when root.
valgrind: $(QN_EXAMPLE) $(QN_CTESTS)
	@command -v valgrind > /dev/null || { if [ "$$(id -u)" = 0 ]; then apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq valgrind > /dev/null; \
	  else echo "valgrind is missing (run: sudo apt-get install valgrind)" >&2; exit 1; fi; }
	@set -e; rc=0; $(QN_VALGRIND) --log-file=$(QN_BUILD)/valgrind.log $(QN_EXAMPLE) proposed 2 1 2 > $(QN_BUILD)/valgrind-flight.csv || rc=$$?; \
	echo "== valgrind: firmware_point_stabilisation proposed 2 1 2"; \
	grep -E "ERROR SUMMARY|in use at exit|total heap usage|definitely lost|All heap blocks" $(QN_BUILD)/valgrind.log; \
	echo "$$(($$(wc -l < $(QN_BUILD)/valgrind-flight.csv) - 1)) steps; statuses: $$(cut -d, -f16 $(QN_BUILD)/valgrind-flight.csv | tail -n +2 | sort | uniq -c | tr -s ' \n' ' ')"; \
	if [ $$rc -eq 99 ]; then echo "valgrind: errors, see $(QN_BUILD)/valgrind.log" >&2; exit 1; fi; \
	erc=$$rc; for t in $(QN_CTESTS); do \
	  echo "== valgrind: $$t"; rc=0; \
	  (cd $(QN_BUILD) && $(QN_VALGRIND) --log-file=valgrind-$$(basename $$t).log ../$$t > /dev/null) || rc=$$?; \
	  grep -E "ERROR SUMMARY|in use at exit|total heap usage|definitely lost|All heap blocks" $(QN_BUILD)/valgrind-$$(basename $$t).log; \
	  if [ $$rc -ne 0 ]; then echo "valgrind: $$t failed (exit $$rc), see $(QN_BUILD)/valgrind-$$(basename $$t).log" >&2; exit 1; fi; \
	done; \
	echo "valgrind: clean (no invalid access, no definite leak; example exit code $$erc)"

ctest-threads: $(QN_BUILD)/bin/test_threads
	$(QN_BUILD)/bin/test_threads

soak: $(QN_BUILD)/bin/soak
	$(QN_BUILD)/bin/soak $(SOAK_SOLVES) | tee $(QN_BUILD)/soak.txt; exit $${PIPESTATUS[0]}

bench-bounded: build
	$(QN_PYTHON) bench/bounded_time.py --json $(QN_BUILD)/bounded_time.json
