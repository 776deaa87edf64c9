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
#   make bench-deadline a 2 ms deadline beside three busy threads, SCHED_OTHER and chrt -f 50
#   make fuzz           10^6 mixed calls of the whole API natively, 50,000 under ASan + UBSan (fuzz.c)
# `make test` runs sanitize-build and tsan-build (the compile) and sanitize-smoke (one closed loop of
# the example under ASan + UBSan + LSan); the rest is not part of it.

QN_SAN          := $(QN_BUILD)/sanitize
QN_SAN_FLAGS    := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g -O1
QN_TSAN         := $(QN_BUILD)/tsan
QN_TSAN_FLAGS   := -fsanitize=thread -g -O1
# The sanitizer builds are c_runtime/build.mk's own rules, re-run into another build directory with
# QN_SANITIZE on every compile and link line (as cross.mk re-runs them with another toolchain): the
# library (all of the runtime and every generated variant), the firmware example, the C tests, the soak.
QN_SAN_TARGETS  := lib/libquadnmpc.a bin/test_runtime bin/test_kkt_ldl bin/test_firmware bin/test_threads bin/test_clock \
                   bin/test_ipopt_options \
                   bin/firmware_point_stabilisation bin/soak bin/fuzz
QN_SAN_BINS     := $(addprefix $(QN_SAN)/,$(QN_SAN_TARGETS))
QN_TSAN_BINS    := $(QN_TSAN)/bin/test_threads
# a short soak with a budget out of reach: >= 500 solved closed-loop steps under the sanitizers
QN_SAN_SOAK     := 600 10
# exitcode=23 tells a sanitizer report (errors and leaks) from the example's "not converged" (1)
QN_SAN_ENV      := ASAN_OPTIONS=detect_leaks=1:exitcode=23:abort_on_error=0:detect_stack_use_after_return=1:strict_string_checks=1:check_initialization_order=1 \
                   LSAN_OPTIONS=suppressions=$(abspath c_runtime/tests/lsan.supp):print_suppressions=1 \
                   UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1:exitcode=23
# closed loops of the example (S1 with each variant, and a far start): >= 500 steps in total
QN_SAN_FLIGHTS  := "proposed 2 1 2" "terminal 2 1 2" "proposed 8 0 1"
SOAK_SOLVES     ?= 100000
# --fair-sched=yes: valgrind runs one thread at a time, and its default hand-over lets a thread that
# just ran run again, so test_firmware's lock holder could wait behind 1,000 solves of the other
# thread (its lock-wait test failed 3 of 6 runs without, 0 of 4 with: the holder ran after 1 solve)
QN_VALGRIND     := valgrind --tool=memcheck --fair-sched=yes --error-exitcode=99 --leak-check=full \
                   --show-leak-kinds=definite --errors-for-leak-kinds=definite --track-origins=yes \
                   --suppressions=$(abspath c_runtime/tests/valgrind.supp)

.PHONY: sanitize sanitize-build sanitize-smoke tsan tsan-build valgrind ctest-threads soak bench-bounded bench-deadline fuzz

# (the sub-make's QN_BUILD is the sanitizer's directory: its targets are build.mk's, relative to it)
sanitize-build:
	@$(MAKE) --no-print-directory $(QN_SAN_BINS) QN_BUILD=$(QN_SAN) QN_SANITIZE='$(QN_SAN_FLAGS)'

tsan-build:
	@$(MAKE) --no-print-directory $(QN_TSAN_BINS) QN_BUILD=$(QN_TSAN) QN_SANITIZE='$(QN_TSAN_FLAGS)'

$(QN_BUILD)/bin/soak $(QN_BUILD)/bin/fuzz: $(QN_BUILD)/bin/%: c_runtime/tests/%.c $(QN_LIB_A) $(QN_HEADERS)
	@mkdir -p $(@D)
	$(QN_CC) -std=c99 -O2 -Wall -Wextra -Werror -I$(QN_BUILD)/include $< $(QN_LIB_A) $(QN_LIBS) -lm -o $@

# One sanitizer run in every `make test` (after sanitize-build and tsan-build, a compile that keeps
# both from rotting): the example's closed loop from S1 under ASan + UBSan + LSan.
sanitize-smoke: sanitize-build
	@set -e; cd $(QN_SAN); rc=0; env $(QN_SAN_ENV) ./bin/firmware_point_stabilisation proposed 2 1 2 > smoke.csv || rc=$$?; \
	[ $$rc -le 1 ] || { echo "exit code $$rc: sanitizer report above" >&2; exit 1; }; \
	echo "sanitize-smoke: $$(($$(wc -l < smoke.csv) - 1)) closed-loop steps under ASan + UBSan + LSan, no report (exit $$rc)"

# The example runs with its default options (50 ms CPU budget per solve). ASan makes a solve ~4-5x
# slower (a few ms with LDL: every step solved on the 2-core VM), but a slower or busier machine can
# miss the budget on the first, cold solve and then never get a plan (exit 1; docs/reliability.md,
# "the miss before the first plan"): only exit code 23 (a sanitizer report) fails the flight.
# First, a deliberate leak proves LeakSanitizer is live.
sanitize: sanitize-build
	@set -e; cd $(QN_SAN); \
	printf '#include <stdlib.h>\nvoid *volatile p;\nint main(void) { p = malloc(64); p = 0; return 0; }\n' > leak.c; \
	$(QN_CC) $(QN_SAN_FLAGS) leak.c -o leak; rc=0; env $(QN_SAN_ENV) ./leak 2> leak.log || rc=$$?; \
	[ $$rc -eq 23 ] && grep -q "detected memory leaks" leak.log || { echo "LeakSanitizer is not live" >&2; exit 1; }; \
	echo "== sanitize: LeakSanitizer catches a deliberate 64-byte leak (exit 23)"; \
	for t in test_runtime test_kkt_ldl test_firmware test_threads test_clock test_ipopt_options; do echo "== sanitize: $$t"; env $(QN_SAN_ENV) ./bin/$$t; done; \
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

# Ipopt, MUMPS and BLAS are not instrumented: TSan sees quadnmpc's own memory (solver blocks, the
# generated functions' work vectors, qn_eval_dynamics outside the lock) and the lock's order.
# First, a deliberate race proves TSan is live.
tsan: tsan-build
	@set -e; cd $(QN_TSAN); \
	printf '#include <pthread.h>\nint n;\nstatic void *f(void *a) { (void)a; ++n; return 0; }\nint main(void) { pthread_t t; pthread_create(&t, 0, f, 0); ++n; pthread_join(t, 0); return 0; }\n' > race.c; \
	$(QN_CC) -g -fsanitize=thread race.c -o race -lpthread; rc=0; TSAN_OPTIONS=exitcode=66 ./race 2> race.log || rc=$$?; \
	[ $$rc -eq 66 ] && grep -q "data race" race.log || { echo "ThreadSanitizer is not live" >&2; exit 1; }; \
	echo "== tsan: ThreadSanitizer catches a deliberate race (exit 66)"
	TSAN_OPTIONS=halt_on_error=1:exitcode=66 $(QN_TSAN)/bin/test_threads
	@echo "tsan: no data race reported"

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

# A 2 ms deadline beside three busy threads, the control thread at SCHED_OTHER and at SCHED_FIFO 50
# (chrt; root or CAP_SYS_NICE for the second run). docs/c_runtime.md, "Deadlines".
$(QN_BUILD)/bin/deadline_sched: bench/deadline_sched.c $(QN_LIB_A) $(QN_HEADERS)
	@mkdir -p $(@D)
	$(QN_CC) -std=c99 -O2 -Wall -Wextra -Werror -I$(QN_BUILD)/include $< $(QN_LIB_A) $(QN_LIBS) -lm -o $@

bench-deadline: $(QN_BUILD)/bin/deadline_sched
	$(QN_BUILD)/bin/deadline_sched
	chrt -f 50 $(QN_BUILD)/bin/deadline_sched

# The mixed-API fuzz (c_runtime/tests/fuzz.c; docs/reliability.md): FUZZ_CALLS natively, then a
# slice of FUZZ_SAN_CALLS under ASan + UBSan + LSan, both from FUZZ_SEED (Ipopt's output, print
# levels > 0, to /dev/null; the reports to build/fuzz*.txt). make test runs a short one.
FUZZ_CALLS     ?= 1000000
FUZZ_SAN_CALLS ?= 50000
FUZZ_SEED      ?= 1
fuzz: $(QN_BUILD)/bin/fuzz sanitize-build
	$(QN_BUILD)/bin/fuzz $(FUZZ_CALLS) $(FUZZ_SEED) > /dev/null 2> $(QN_BUILD)/fuzz.txt || { cat $(QN_BUILD)/fuzz.txt; exit 1; }
	@cat $(QN_BUILD)/fuzz.txt
	env $(QN_SAN_ENV) $(QN_SAN)/bin/fuzz $(FUZZ_SAN_CALLS) $(FUZZ_SEED) > /dev/null 2> $(QN_BUILD)/fuzz-sanitize.txt \
	  || { cat $(QN_BUILD)/fuzz-sanitize.txt; exit 1; }
	@cat $(QN_BUILD)/fuzz-sanitize.txt
