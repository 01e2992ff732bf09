# cuco-bench: `make help` lists the targets.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

SCALE   ?= small
SEEDS   ?= 3
JOBS    ?= 2
RESULTS ?= results
METHODS := cuco,cuco-ncu,ga,cppn_neat,bo
TASKS   := walker,pusher,jumper,up_stepper,platform_jumper,thrower,climber,lifter

.PHONY: help install test test-fast bench table1 ablations curves publish gallery clean
ABLATION_METHODS := cuco,cuco-ncu,cuco-nat,cuco-nim,cuco-nid,cuco-nic,cuco-nidc,cuco-cppn
ABLATION_TASKS   := walker,pusher

help:  ## list the targets
	@grep -E '^[a-zA-Z0-9_-]+:.*## ' $(MAKEFILE_LIST) | awk 'BEGIN{FS=":.*## "}{printf "  make %-10s %s\n", $$1, $$2}'

$(STAMP): pyproject.toml
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	# the CPU build of torch that lies on this disk, before anything can pull a CUDA build
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e '.[dev,ray]'
	touch $(STAMP)

install: $(STAMP)  ## create .venv (if missing) and install the project into it

test: install  ## run the test suite (sets everything up on a fresh clone)
	$(PY) -m pytest -q

test-fast: install  ## the tests without the slow marker
	$(PY) -m pytest -q -m "not slow"

bench: install  ## print the benchmarks (JSON lines)
	$(VENV)/bin/cuco-bench bench sim --json
	$(VENV)/bin/cuco-bench bench ppo --json
	$(VENV)/bin/cuco-bench bench cuco --json

table1: install  ## run the missing Table 1 jobs (SCALE=small by default, or smoke|medium|paper; SEEDS=3 JOBS=2), then write the table
	-$(VENV)/bin/cuco-bench run --algo $(METHODS) --task $(TASKS) --seeds 0-$$(($(SEEDS)-1)) \
		--scale $(SCALE) --jobs $(JOBS) --resume --results $(RESULTS)
	$(PY) -m reports.table1 --scale $(SCALE) --results $(RESULTS) $(TABLE1_FLAGS)

ablations: install  ## run the missing CuCo-variant jobs of the ablation figures (SCALE, SEEDS, JOBS), then draw them
	-$(VENV)/bin/cuco-bench run --algo $(ABLATION_METHODS) --task $(ABLATION_TASKS) --seeds 0-$$(($(SEEDS)-1)) \
		--scale $(SCALE) --jobs $(JOBS) --resume --results $(RESULTS)
	$(PY) -m reports.ablations --scale $(SCALE) --results $(RESULTS)

curves: install  ## learning curves, ablation figures, morphology gallery, IQM aggregate and CuCo stage times at SCALE
	$(PY) -m reports.curves --scale $(SCALE) --results $(RESULTS)
	$(PY) -m reports.ablations --scale $(SCALE) --results $(RESULTS)
	$(PY) -m reports.gallery --scale $(SCALE) --results $(RESULTS)
	$(PY) -m reports.aggregate --scale $(SCALE) --results $(RESULTS)
	$(PY) -m reports.stage_times --scale $(SCALE) --results $(RESULTS)

publish: curves  ## write Table 1 and every figure of SCALE from the runs, and copy the runs' summaries next to them
	$(PY) -m reports.table1 --scale $(SCALE) --results $(RESULTS)
	$(PY) -m reports.export --scale $(SCALE) --results $(RESULTS)

gallery: install  ## each method's best body per task at SCALE, with its score
	$(PY) -m reports.gallery --scale $(SCALE) --results $(RESULTS)

clean:  ## remove caches (keeps .venv)
	find . -name __pycache__ -prune -exec rm -rf {} +
	find . -name '*.nbi' -delete -o -name '*.nbc' -delete
