# smcgen front door.  Every target bootstraps its own virtual environment (.venv/).
#   make generate N=2     emit generated/n2/ (the paper case; N = 1 ... 30)
#   make test             run the whole test suite (make test-fast: without the slow, cross and fuzz tests)
#   make bench            derivation and generated-code benchmarks
#   make simulate | paper | compare | sampled | montecarlo     closed loop and reports (README)
#   make size | stack-record | qemu | target-report | fuzz     Cortex-M4F size and stack, QEMU run, fuzzing
#   make misra                                                 MISRA C:2012 (cppcheck addon), docs/misra.md
SHELL  := /bin/bash
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
# .installed-stamp: smcgen and its runtime dependencies; .test-stamp: + the test extra (make test)
STAMP  := $(VENV)/.installed-stamp
TEST_STAMP := $(VENV)/.test-stamp
ROBOT  ?=
SPECIALIZE ?=
# n of the wrappers that take a robot file (generate, simulate, size, fuzz): N= when given, else
# the robot file's (SPECIALIZE= or ROBOT=; these targets then re-run make with N= the file's n),
# else 2.  Outputs are named by the n actually used.
ROBOT_FILE := $(or $(SPECIALIZE),$(ROBOT))
N_FROM_ROBOT := $(if $(filter undefined,$(origin N)),$(ROBOT_FILE))
N      ?= 2

LAW    ?=
LAWS   ?=
# NO_FOLD=1: keep every chain term (gx, lcy, offset, sense, ...) a runtime input (--no-fold)
NO_FOLD ?=
# PROTECTIONS=tau_max: compile in only these protections (--protections; default all); e.g.
# make size PROTECTIONS=tau_max for the features of the hand-written step it is compared with
PROTECTIONS ?=
OUT    ?= generated
# the options of `smcgen generate` that make generate and make size share
GEN_OPTS = $(if $(ROBOT),--robot '$(ROBOT)') $(if $(LAW),--law '$(LAW)') $(if $(LAWS),--laws '$(LAWS)') \
           $(if $(SPECIALIZE),--specialize '$(SPECIALIZE)') $(if $(NO_FOLD),--no-fold) \
           $(if $(PROTECTIONS),--protections '$(PROTECTIONS)')

.PHONY: help venv generate simulate paper compare sampled montecarlo test bench bench-cluster size clean

help:
	@sed -n '2,7p' Makefile

# uv installs the same packages as pip, five to ten times faster (it downloads in parallel); where
# uv has no wheel for the platform, pip does the work.  $(call install,SPEC): SPEC into the venv
install = $(BIN)/uv pip install -q --python $(BIN)/python -e '$(1)' || $(BIN)/python -m pip install -q -e '$(1)'

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	@$(BIN)/python -m pip install -q --only-binary=:all: uv || echo "make: no uv wheel here, installing with pip"
	$(call install,.)
	@touch $@

$(TEST_STAMP): $(STAMP)
	$(call install,.[test])
	@touch $@

venv: $(STAMP)

ifneq ($(N_FROM_ROBOT),)
generate simulate size fuzz: $(STAMP)
	n=$$($(BIN)/smcgen links '$(N_FROM_ROBOT)') && $(MAKE) --no-print-directory $@ N="$$n"
else
generate: $(STAMP)
	$(BIN)/smcgen generate --n '$(N)' $(GEN_OPTS) --out '$(OUT)'

# .text/.data/.bss of the float library cross-compiled for a Cortex-M4F: the objects, and two
# minimal firmwares linked with --gc-sections (setup + step; + sim_step), for N when given (or
# taken from ROBOT=), else for each n of SIZE_N (default 2 6 12), then one summary line per n,
# beside it the hand-written hand_setup + hand_step (tools/cortexm/c/hand_ctrl.c) linked the same way.
# Without LAWS, LAW, ROBOT or SPECIALIZE, one law and one reading are compiled in (--laws dsmc
# --readings lyapunov: what a controller firmware needs).  Generates into build/size/gen/
# (never touching generated/) with the same ROBOT, LAW, LAWS, SPECIALIZE as make generate.
SIZE_N ?= $(if $(filter command line environment,$(origin N)),$(N),2 6 12)
SIZE_OPTS = $(if $(LAWS)$(LAW)$(ROBOT)$(SPECIALIZE),,--laws dsmc --readings lyapunov)
size: $(STAMP)
	$(foreach n,$(SIZE_N),$(BIN)/smcgen generate --n '$(n)' $(GEN_OPTS) $(SIZE_OPTS) --out build/size/gen && \
	  $(BIN)/python tools/cortexm/size.py --gen build/size/gen/n$(n) --n '$(n)' --out build/size/n$(n) && ) true
	$(BIN)/python tools/cortexm/size.py --summary $(foreach n,$(SIZE_N),build/size/n$(n)/size.json)

# the worst-case stack of generated/nN's API on the Cortex-M4F, recorded for exactly its C in
# derive/codegen/stack_record.json, then generated/nN regenerated so that its README prints it
# (tests/test_stack.py recomputes it and compares)
.PHONY: stack-record
stack-record: $(STAMP)
	$(BIN)/python tools/cortexm/size.py --gen generated/n$(N) --n '$(N)' --out build/stack/n$(N) --record
	$(BIN)/smcgen generate --n '$(N)' --out generated

# the paper case (or N links) in closed loop with the compiled C library -> build/
simulate: $(STAMP)
	$(BIN)/smcgen simulate --engine c $(if $(LAW),--law '$(LAW)') $(if $(ROBOT),--robot '$(ROBOT)' --n '$(N)',$(if $(filter-out 2,$(N)),--n '$(N)',--robot robots/paper_2link.toml)) --out build/simulate_n$(N).csv
endif

# the paper's case study report -> reports/paper_case/ (W=w1,w2 adds a user-given W; ENCODER=1 the
# encoder-only section on MuJoCo)
paper: $(STAMP)
	$(BIN)/smcgen paper $(if $(W),--W '$(W)') $(if $(ENCODER),--encoder) --out reports/paper_case

# the controller family side by side -> reports/compare/
compare: $(STAMP)
	$(BIN)/smcgen compare --out reports/compare

# the sampled controller (ZOH, noisy sensors, filtered acceleration) -> reports/sampled/
sampled: $(STAMP)
	$(BIN)/smcgen sampled --out reports/sampled

# robustness study (compiled C): make montecarlo RUNS=1000 SEED=0 [ROBOT=design.toml]
# [SCHEDULER=tcp://host:8786: on a Dask cluster, docs/distributed.md]
RUNS ?= 1000
SEED ?= 0
montecarlo: $(STAMP)
	$(BIN)/smcgen montecarlo $(if $(ROBOT),--robot '$(ROBOT)') --runs '$(RUNS)' --seed '$(SEED)' \
		$(if $(SCHEDULER),--scheduler '$(SCHEDULER)') --out reports/montecarlo

# the suite on TEST_WORKERS processes: the tests of a file that share a module fixture on one of them (it is
# built once), every other test wherever a worker is free; make test TEST_WORKERS=1 runs it in this process.
# The 30 slowest test phases are listed at the end: the CI budget (20 min, aim 12) is watched there.
TEST_WORKERS ?= 2
# Python may cache bytecode during the tests (an environment with PYTHONDONTWRITEBYTECODE set would make
# every `python -m derive.cli` the tests start compile the package again, and each worker rewrite the test
# modules' asserts anew); __pycache__/ is ignored by git and by the wheel
PYTEST = env -u PYTHONDONTWRITEBYTECODE $(BIN)/python -m pytest
test: lint
	$(PYTEST) --durations=30 $(if $(filter-out 1,$(TEST_WORKERS)),-n '$(TEST_WORKERS)' --dist loadgroup)

# ruff's lint and format checks (pyproject.toml [tool.ruff]) and mypy's type check of derive/
# (pyproject.toml [tool.mypy]: strict on derive/model and derive/codegen); make test runs it first
lint: $(TEST_STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

# the edit loop: the suite without the tests marked slow, cross or fuzz (pyproject.toml's markers)
test-fast: $(TEST_STAMP)
	$(PYTEST) -m 'not slow and not cross and not fuzz' $(if $(filter-out 1,$(TEST_WORKERS)),-n '$(TEST_WORKERS)' --dist loadgroup)

bench: $(TEST_STAMP)
	$(BIN)/python benchmarks/bench_derive.py
	$(BIN)/python benchmarks/bench_c.py
	$(BIN)/python benchmarks/bench_growth.py
	$(BIN)/python benchmarks/bench_mujoco.py
	$(BIN)/python benchmarks/bench_estimator.py
	$(BIN)/python benchmarks/bench_friction.py --json build/bench/friction.json

# the Monte Carlo study on a Dask cluster vs local processes [SCHEDULER=tcp://host:8786]
bench-cluster: $(TEST_STAMP)
	$(BIN)/python benchmarks/bench_cluster.py $(if $(SCHEDULER),--scheduler '$(SCHEDULER)')

clean:
	rm -rf build reports .pytest_cache

# Cortex-M4F under QEMU (tools/cortexm/: its C in c/): the paper case in float on the emulated target
#   make qemu N=2        build into build/qemu/nN/, run under qemu-system-arm and on the host (float),
#                        compare (bound and its reasoning: tools/cortexm/fwtools.py); exit 1 on mismatch
#   make target-report   .text/.data/.bss, stack, instructions per call for n = $(REPORT_N) -> build/qemu/report.json,
#                        and smcN_step's instructions beside the hand-written step's (tools/cortexm/c/hand_ctrl.c)
QEMU_GEN  := build/qemu/gen
QEMU_DEPS := $(wildcard derive/*.py derive/*/*.py templates/*.j2 runtime_c/smc_runtime.c runtime_c/smc_runtime.h robots/*.toml)
REPORT_N  ?= 2 6

.PHONY: qemu target-report

$(QEMU_GEN)/n%.stamp: $(STAMP) $(QEMU_DEPS)
	$(BIN)/smcgen generate --n '$*' --out $(QEMU_GEN)
	@touch $@

qemu: $(QEMU_GEN)/n$(N).stamp
	$(BIN)/python tools/cortexm/compare.py --n '$(N)' --gen $(QEMU_GEN)/n$(N) --out build/qemu/n$(N)

target-report: $(foreach n,$(REPORT_N),$(QEMU_GEN)/n$(n).stamp)
	$(BIN)/python tools/cortexm/report.py --gen-root $(QEMU_GEN) --n $(REPORT_N) --out build/qemu

# libFuzzer + ASan + UBSan on the C API of a fresh generation (tools/fuzz/c/fuzz_smc.c, clang)
#   make fuzz N=2 SECONDS=60 [FUZZ_PRECISION=float]   build into build/fuzz/nN/ and fuzz for SECONDS;
#   the corpus (build/fuzz/nN/corpus-*) starts from a copy of tools/fuzz/corpus and keeps what
#   the fuzzer adds; exit status non-zero on any finding (crash-*/leak-*/timeout-* in build/fuzz/nN/)
SECONDS        ?= 60
FUZZ_CC        ?= clang
FUZZ_PRECISION ?= double
FUZZ_GEN       := build/fuzz/gen
FUZZ_FLAGS     := -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all -std=c99 \
                  $(if $(filter float,$(FUZZ_PRECISION)),-DSMC_REAL_FLOAT)
FUZZ_EXE        = build/fuzz/n$(N)/fuzz_smc$(N)_$(FUZZ_PRECISION)

.PHONY: fuzz

ifeq ($(N_FROM_ROBOT),)
fuzz: $(STAMP)
	@case '$(FUZZ_PRECISION)' in double|float) ;; *) echo "make fuzz: FUZZ_PRECISION must be double or float" >&2; exit 2;; esac
	$(BIN)/smcgen generate --n '$(N)' $(if $(ROBOT),--robot '$(ROBOT)') --out $(FUZZ_GEN)
	@mkdir -p build/fuzz/n$(N)/corpus-$(FUZZ_PRECISION)
	$(FUZZ_CC) $(FUZZ_FLAGS) -DSMC_N='$(N)' -I$(FUZZ_GEN)/n$(N) -Iruntime_c tools/fuzz/c/fuzz_smc.c \
	  $(FUZZ_GEN)/n$(N)/smc$(N).c $(FUZZ_GEN)/n$(N)/smc$(N)_kernels.c $(FUZZ_GEN)/n$(N)/smc_runtime.c -lm -o $(FUZZ_EXE)
	cp -n tools/fuzz/corpus/* build/fuzz/n$(N)/corpus-$(FUZZ_PRECISION)/
	cd build/fuzz/n$(N) && ./fuzz_smc$(N)_$(FUZZ_PRECISION) -max_total_time='$(SECONDS)' -timeout=10 \
	  -print_final_stats=1 -artifact_prefix=./ corpus-$(FUZZ_PRECISION)
endif

# MISRA C:2012 with cppcheck's MISRA addon and cppcheck's warning/style/portability checks on
# fresh generations (MISRA_N, float and double, every law) against tools/misra/deviations.toml
# (justified) and tools/misra/known.toml (to be fixed); exit 1 on anything else (docs/misra.md)
MISRA_N ?= 2 6
.PHONY: misra
misra: $(STAMP)
	$(BIN)/python tools/misra/check.py --n $(MISRA_N) --json build/misra/report.json
