# gg_taichi -- every target bootstraps .venv when missing.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
CLI    := $(PY) -m gg_taichi.cli
STAMP  := $(VENV)/.installed-stamp
SPECS  := $(wildcard experiments/*.yaml)
NAMES  := $(basename $(notdir $(SPECS)))
DEFAULT_EXPERIMENT := fig2-constant-eps

.PHONY: install bytecode test test-fast bench bench-gpu experiment experiments report sbm-speed-error hard-cases clean $(NAMES)

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[test]"
	@touch $(STAMP)

install: $(STAMP)  ## the package and its dependencies, editable, in .venv

# The package's bytecode, compiled ahead: where PYTHONDONTWRITEBYTECODE is set (these machines) Python
# otherwise compiles every module from source in every process (~0.15 s of each report's start, and of each
# CLI subprocess of the tests); ~0.1 s when up to date. Every target below that runs the package depends on it.
bytecode: $(STAMP)
	@$(PY) -m compileall -q gg_taichi

test: bytecode  ## the whole test suite (pytest exit 5, no tests, fails too); the 25 slowest tests listed
	$(PY) -m pytest -q --durations=25 tests

test-fast: bytecode  ## the tests not marked slow: unit and known-answer tests, no long engine runs
	$(PY) -m pytest -q -m "not slow" tests

bench: bytecode  ## engine speed: medians of 5 runs, JSON in bench-results/
	$(PY) -m gg_taichi.bench.cpu --out bench-results/bench.json

bench-gpu: bytecode  ## issue 8's GPU check: 4096 replicas, f64 and f32, against one CPU thread (auto arch; a dry run on lavapipe)
	$(PY) -m gg_taichi.bench.gpu --out bench-results/gpu.json

experiment: $(DEFAULT_EXPERIMENT)  ## the paper's Fig. 2 scene: data/ dataset and reports/ HTML

experiments: bytecode  ## every spec in experiments/, in one process (kernels compiled once per scene), a report each
	$(CLI) run $(SPECS)
	@for n in $(NAMES); do $(CLI) report $$(ls data/$$n.nc data/$$n--*.nc 2>/dev/null | head -1) \
	  -o reports/$$n.html --json reports/$$n.json || exit $$?; done

$(NAMES): %: bytecode  ## one target per spec: dataset(s) in data/, report in reports/
	$(CLI) run experiments/$@.yaml
	$(CLI) report $$(ls data/$@.nc data/$@--*.nc 2>/dev/null | head -1) -o reports/$@.html --json reports/$@.json

sbm-speed-error: bytecode  ## SBM integrators: wall time against error over step sizes
	$(CLI) study experiments/studies/sbm-speed-error.yaml -o data/sbm-speed-error.nc

STUDY_NAMES := edmd-ensemble-error edmd-precision tamsd-grid
.PHONY: studies $(STUDY_NAMES)

studies: sbm-speed-error $(STUDY_NAMES)  ## every speed-against-error study (experiments/studies/), datasets in data/

$(STUDY_NAMES): %: bytecode  ## one study: experiments/studies/<name>.yaml -> data/<name>.nc
	$(CLI) study experiments/studies/$@.yaml -o data/$@.nc

hard-cases: bytecode  ## every spec in experiments/hard-cases/ (exit 3, a detected collapse, is an outcome), one report
	@mkdir -p data/hard-cases
	@$(CLI) run experiments/hard-cases/*.yaml --out-dir data/hard-cases --no-progress; rc=$$?; \
	  echo "hard cases: exit $$rc (3: a case stopped, as collapse cases should)"; [ $$rc -eq 0 ] || [ $$rc -eq 3 ] || exit $$rc
	$(CLI) report data/hard-cases/*.nc -o reports/hard-cases.html --json reports/hard-cases.json

report: bytecode  ## a report for every dataset in data/, and the performance page from make bench
	@for f in data/*.nc; do n=$$(basename $$f .nc); \
	  $(CLI) report $$f -o reports/$$n.html --json reports/$$n.json || exit 1; done
	@if test -f bench-results/bench.json; then $(CLI) report bench-results/bench.json \
	  -o reports/performance.html --json reports/performance.json; fi

clean:
	rm -rf build *.egg-info bench-results .pytest_cache .hypothesis
	find . -name __pycache__ -prune -exec rm -rf {} +
