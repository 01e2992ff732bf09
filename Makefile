# cuco-bench: `make help` lists the targets.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

SCALE   ?= small
# NSEEDS: how many seeds each run list has, counted from 0 (NSEEDS=3: seeds 0, 1, 2; unlike cuco-bench
# run --seeds 3, which is seed 3 alone); SEED_LIST: the seeds themselves, as --seeds takes them
# (SEED_LIST=3: seed 3 only; 0-6; 0,2,5)
ifeq ($(origin SEEDS),command line)
$(error SEEDS=$(SEEDS) is not a setting: give NSEEDS=N, a number of seeds counted from 0, or SEED_LIST=3, 0-6 or 0,2,5, the seeds as --seeds takes them)
endif
NSEEDS  ?= 3
ifeq ($(shell echo '$(NSEEDS)' | grep -Ex '[1-9][0-9]*'),)
$(error NSEEDS=$(NSEEDS) is a number of seeds, counted from 0: NSEEDS=3 runs seeds 0-2; to pick seeds as --seeds does, give SEED_LIST=3 or SEED_LIST=0-6)
endif
SEED_LIST ?= 0-$(shell echo $$(($(NSEEDS)-1)))
JOBS    ?= 2
# pytest workers for make test (pytest-xdist): auto = one per core
TEST_WORKERS ?= auto
RESULTS ?= results
# where the reports go: beside the results by default; make publish writes the committed published/<scale>/
OUT     ?= $(RESULTS)/out/$(SCALE)
METHODS := cuco,cuco-ncu,ga,cppn_neat,bo
# which variant the runs and reports are: empty (or official) = the plain names, the official code's
# behaviour; VARIANT=corrected runs cuco+corrected, ga+corrected, ... and reports those runs
VARIANT ?=
VARIANT_FLAG = $(if $(VARIANT),--variant $(VARIANT))
comma := ,
# a comma-separated list of algorithms as VARIANT's names: cuco,ga -> cuco+corrected,ga+corrected
with_variant = $(if $(filter-out official,$(VARIANT)),$(subst $(comma),+$(VARIANT)$(comma),$(1))+$(VARIANT),$(1))
PAPER_TASKS := walker,pusher,jumper,up_stepper,platform_jumper,thrower,climber,lifter
TASKS   := $(PAPER_TASKS)
# TASKS=evogym (all 32 of EvoGym's tasks) or TASKS=paper: a suite ('cuco-bench tasks'); else a comma list
TASK_ARG     = $(if $(filter evogym paper,$(TASKS)),suite:$(TASKS),$(TASKS))
TABLE1_TASKS = $(if $(filter-out $(PAPER_TASKS) paper,$(TASKS)),--tasks $(TASK_ARG))

.PHONY: help install test test-fast test-under-load test-portable check-campaign lint bench table1 ablations curves publish gallery before-after clean campaign campaign-small campaign-status campaign-pause campaign-continue campaign-stop campaign-report publish-table
ABLATION_METHODS := cuco,cuco-ncu,cuco-nat,cuco-nim,cuco-nid,cuco-nic,cuco-nidc,cuco-cppn
ABLATION_TASKS   := walker,pusher
# the paper-scale runs committed under campaign/ and resumed session after session, in the
# order of the queue file campaign/queue (cuco-bench queue; README, "Results at paper")
CAMPAIGN        := campaign
CAMPAIGN_QUEUE  := $(CAMPAIGN)/queue

help:  ## list the targets
	@grep -E '^[a-zA-Z0-9_-]+:.*## ' $(MAKEFILE_LIST) | awk 'BEGIN{FS=":.*## "}{printf "  make %-17s %s\n", $$1, $$2}'

$(STAMP): pyproject.toml
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	# the CPU build of torch that lies on this disk, before anything can pull a CUDA build
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e '.[dev,ray]'
	touch $(STAMP)

install: $(STAMP)  ## create .venv (if missing) and install the project into it

# the checks of the committed campaign's data (tests/campaign) run apart, in make check-campaign
NOT_CAMPAIGN := --ignore=tests/campaign

test: install  ## run the test suite (sets everything up on a fresh clone), one worker per core (TEST_WORKERS)
	$(PY) -m pytest -q -n $(TEST_WORKERS) $(NOT_CAMPAIGN)

test-fast: install  ## the tests without the slow marker
	$(PY) -m pytest -q -n $(TEST_WORKERS) $(NOT_CAMPAIGN) -m "not slow"

# make test-under-load's two busy processes: bench load's competitor, a CPU-bound loop that also ends
# when the shell that started it does (a make killed with SIGKILL leaves none behind)
BUSY := $(PY) -c 'import sys; from cuco_bench.bench import COMPETITOR; exec(COMPETITOR)'
test-under-load: install  ## the slow tests and those that wait on other processes or threads (the concurrency marker), beside two busy processes
	@$(BUSY) $$$$ & a=$$!; $(BUSY) $$$$ & b=$$!; \
	trap 'kill $$a $$b 2>/dev/null' EXIT; trap 'exit 130' INT TERM; \
	echo "two busy processes beside the tests: pids $$a $$b"; \
	$(PY) -m pytest -q -n $(TEST_WORKERS) $(NOT_CAMPAIGN) -m "slow or concurrency"

check-campaign: install  ## check the committed campaign (campaign/): its queue parses, its runs resume and hold what the reports read
	$(PY) -m pytest -q -n $(TEST_WORKERS) tests/campaign

# the instruction sets test-portable forces: torch's plainest kernels, numba's generic x86-64 target and
# the oldest x86-64 kernels of MKL (torch's BLAS) and OpenBLAS (numpy's), so that results round as on another CPU
PORTABLE_ENV := ATEN_CPU_CAPABILITY=default MKL_ENABLE_INSTRUCTIONS=SSE4_2 NUMBA_CPU_NAME=generic OPENBLAS_CORETYPE=Prescott
test-portable: install  ## the learning tests under other kernels than this CPU's (PORTABLE_ENV): each verdict must not hang on one CPU's rounding
	$(PORTABLE_ENV) $(PY) -m pytest -q -n $(TEST_WORKERS) $(NOT_CAMPAIGN) -m learning

lint: install  ## ruff's lint and format check (the rules: pyproject.toml's [tool.ruff])
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

bench: install  ## print the benchmarks (JSON lines)
	$(VENV)/bin/cuco-bench bench sim --json
	$(VENV)/bin/cuco-bench bench ppo --json
	$(VENV)/bin/cuco-bench bench cuco --json
	$(VENV)/bin/cuco-bench bench load --json

table1: install  ## run the missing Table 1 jobs (SCALE=small by default, or smoke|medium|paper; NSEEDS=3: seeds 0-2, or SEED_LIST=0,2,5; JOBS=2; VARIANT=corrected: the +corrected runs; TASKS=evogym: EvoGym's 32 tasks), then write the table to OUT (default RESULTS/out/SCALE)
	-$(VENV)/bin/cuco-bench run --algo $(call with_variant,$(METHODS)) --task $(TASK_ARG) --seeds $(SEED_LIST) \
		--scale $(SCALE) --jobs $(JOBS) --resume --results $(RESULTS)
	$(PY) -m cuco_bench.reports.table1 --scale $(SCALE) --results $(RESULTS) --out $(OUT) $(VARIANT_FLAG) $(TABLE1_TASKS) $(TABLE1_FLAGS)

ablations: install  ## run the missing CuCo-variant jobs of the ablation figures (SCALE, NSEEDS or SEED_LIST, JOBS, VARIANT), then draw them
	-$(VENV)/bin/cuco-bench run --algo $(call with_variant,$(ABLATION_METHODS)) --task $(ABLATION_TASKS) --seeds $(SEED_LIST) \
		--scale $(SCALE) --jobs $(JOBS) --resume --results $(RESULTS)
	$(PY) -m cuco_bench.reports.ablations --scale $(SCALE) --results $(RESULTS) --out $(OUT) $(VARIANT_FLAG)

curves: install  ## learning curves, ablation figures, morphology gallery, IQM aggregate and CuCo stage times at SCALE (of VARIANT's runs)
	$(PY) -m cuco_bench.reports.curves --scale $(SCALE) --results $(RESULTS) --out $(OUT) $(VARIANT_FLAG)
	$(PY) -m cuco_bench.reports.ablations --scale $(SCALE) --results $(RESULTS) --out $(OUT) $(VARIANT_FLAG)
	$(PY) -m cuco_bench.reports.gallery --scale $(SCALE) --results $(RESULTS) --out $(OUT) $(VARIANT_FLAG)
	$(PY) -m cuco_bench.reports.aggregate --scale $(SCALE) --results $(RESULTS) --out $(OUT) $(VARIANT_FLAG)
	$(PY) -m cuco_bench.reports.stage_times --scale $(SCALE) --results $(RESULTS) --out $(OUT) $(VARIANT_FLAG)

publish: install  ## write Table 1 and every figure of SCALE (of VARIANT's runs) into the committed published/SCALE/, and copy the runs' summaries next to them
	$(MAKE) --no-print-directory curves OUT=published/$(SCALE)
	$(MAKE) --no-print-directory publish-table OUT=published/$(SCALE)

publish-table: install
	$(PY) -m cuco_bench.reports.table1 --scale $(SCALE) --results $(RESULTS) --out $(OUT) $(VARIANT_FLAG)
	$(PY) -m cuco_bench.reports.export --scale $(SCALE) --results $(RESULTS) --out $(OUT)/runs $(VARIANT_FLAG)

gallery: install  ## each method's best body per task at SCALE (of VARIANT's runs), with its score
	$(PY) -m cuco_bench.reports.gallery --scale $(SCALE) --results $(RESULTS) --out $(OUT) $(VARIANT_FLAG)

before-after: install  ## issue 26's changed methods (BO, CuCo-NCU, CuCo-NAT) at SCALE: their corrected-v0 runs beside the corrected reruns, with the change, to OUT/before_after.md
	$(PY) -m cuco_bench.reports.before_after --scale $(SCALE) --results $(RESULTS) --out $(OUT)

clean:  ## remove caches (keeps .venv)
	find . -name __pycache__ -prune -exec rm -rf {} +
	find . -name '*.nbi' -delete -o -name '*.nbc' -delete

# One background start for the campaign's two targets: $(BG) names the pid file, log and output
# ($(CAMPAIGN)/$(BG).pid, .log, .out), $(BG_CMD) is the shell command it runs (each run logs to $(BG_LOG)).
# setsid gives it its own scheduling autogroup, and the kernel shares the CPU fairly between autogroups
# whatever their processes' nice values: without the autogroup's nice 19 the campaign took as much CPU
# as a foreground job; with it, it takes only the cores nothing else wants. The background shell sets
# it on its own autogroup (/proc/self/autogroup, after setsid): set from outside through the pid, it
# raced setsid and reniced the caller's autogroup instead (the developer's shell ran at autogroup nice
# 19 beside a campaign at 0, until 2026-12-18).
BG_LOG = $(CAMPAIGN)/$(BG).log
BG_RUN = --results $(CAMPAIGN) --resume --jobs 2 --workers 1 --no-progress --log $(BG_LOG)
define background
	@if [ -f $(CAMPAIGN)/$(BG).pid ] && kill -0 $$(cat $(CAMPAIGN)/$(BG).pid) 2>/dev/null; then \
		echo "$(BG) is already running (pid $$(cat $(CAMPAIGN)/$(BG).pid))"; \
	else \
		mkdir -p $(CAMPAIGN); \
		OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 NUMBA_NUM_THREADS=1 setsid nohup nice -n 19 \
			sh -c 'echo 19 > /proc/self/autogroup 2>/dev/null; $(BG_CMD)' \
			>> $(CAMPAIGN)/$(BG).out 2>&1 & echo $$! > $(CAMPAIGN)/$(BG).pid; \
		echo "$(BG) started (pid $$(cat $(CAMPAIGN)/$(BG).pid)); progress: tail -f $(BG_LOG)"; \
		echo "pause: make campaign-pause; continue: make campaign-continue; stop: make campaign-stop"; \
	fi
endef

# exec: the pid file names the scheduler itself; its runs are its children, in its process group
campaign: BG := campaign
campaign: BG_CMD = exec $(VENV)/bin/cuco-bench queue run $(CAMPAIGN_QUEUE) --slots 2 --log $(BG_LOG)
campaign: install  ## work through the campaign's queue (campaign/queue) in the background: nice 19, two runs at a time of one thread each; a line per step in campaign/campaign.log; commits nothing
	$(background)

campaign-small: BG := small
campaign-small: BG_CMD = $(VENV)/bin/cuco-bench run --algo $(METHODS) --task $(TASK_ARG) --seeds $(SEED_LIST) \
	--scale small $(BG_RUN); $(VENV)/bin/cuco-bench run --algo $(ABLATION_METHODS) --task $(ABLATION_TASKS) \
	--seeds $(SEED_LIST) --scale small $(BG_RUN)
campaign-small: install  ## resume the small-scale Table 1 runs, then the ablation variants', under campaign/small/ in the background as make campaign does (a line per step in campaign/small.log)
	$(background)

campaign-report: install  ## published/paper/: the campaign's curves beside the official runs, the Pusher row of Table 1 per (method, variant, seed; unfinished runs marked), the departure study (every variant, or VARIANT's)
	$(PY) -m cuco_bench.reports.campaign --results $(CAMPAIGN) $(VARIANT_FLAG)

campaign-status:  ## the campaign's queue: each entry's state and progress, and the core-hours left
	@$(VENV)/bin/cuco-bench queue status $(CAMPAIGN_QUEUE)

campaign-pause:  ## pause every campaign process and its workers (kill -STOP to each process group), e.g. around a benchmark
	@for f in $(CAMPAIGN)/*.pid; do [ -f $$f ] && env kill -s STOP -- -$$(cat $$f) 2>/dev/null && echo "paused $$f"; done; true

campaign-continue:  ## continue a paused campaign (kill -CONT)
	@for f in $(CAMPAIGN)/*.pid; do [ -f $$f ] && env kill -s CONT -- -$$(cat $$f) 2>/dev/null && echo "continued $$f"; done; true

campaign-stop:  ## stop the campaign: SIGTERM, on which each run saves a checkpoint of what it has done since its last one; make campaign resumes from there
	@for f in $(CAMPAIGN)/*.pid; do [ -f $$f ] && env kill -s CONT -- -$$(cat $$f) 2>/dev/null; \
		[ -f $$f ] && env kill -s TERM -- -$$(cat $$f) 2>/dev/null && echo "stopped $$f"; done; true
	@# wait (up to a minute) until every process of each group is gone: their checkpoints are written then
	@for f in $(CAMPAIGN)/*.pid; do [ -f $$f ] || continue; g=$$(cat $$f); \
		for i in $$(seq 60); do env kill -0 -- -$$g 2>/dev/null || break; sleep 1; done; \
		env kill -0 -- -$$g 2>/dev/null && echo "$$f: still running after a minute" || echo "$$f: exited"; done; true
