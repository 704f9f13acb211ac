# blurlib: `make figures` and `make test` are the two commands a user needs; both create
# the environment first if it is missing or out of date.  `make help` lists every target.

# Python 3.11, 3.12 and 3.13 are supported. The default (the first of python3.11, python3.12,
# python3.13, python3 that runs and is one of them) lives in .venv; `PYTHON=python3.12 make test`
# builds and uses its own .venv-3.12 beside it, so two versions never share (or rebuild) one
# environment (PYTHON given on the command line or in the environment always selects .venv-X.Y).
SUPPORTED := python3.11 python3.12 python3.13 python3
ifndef PYTHON
PYTHON := $(firstword $(foreach p,$(SUPPORTED),$(shell $(p) -c 'import sys; sys.exit(not (3, 11) <= sys.version_info[:2] <= (3, 13))' >/dev/null 2>&1 && echo $(p))))
endif
PYVER  := $(shell $(PYTHON) -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null)
VENV   := $(if $(filter file,$(origin PYTHON)),.venv,$(if $(filter environment command,$(origin PYTHON)),.venv-$(PYVER),.venv))
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
# the estimator's compiled kernels, cached by numba beside their source per Python version
# (re-made when the source changes); the stamp is the environment's own
WARM   := $(VENV)/.kernels-warm
DATA_STAMP := data/synthetic/.complete
NOTEBOOKS := $(sort $(wildcard notebooks/[0-9][0-9]_*.ipynb))
EXECUTED  := $(patsubst notebooks/%.ipynb,build/notebooks/%.ipynb,$(NOTEBOOKS))
export MPLBACKEND := Agg

.DEFAULT_GOAL := help
.PHONY: help env data data-real figures check-figures test test-fast lab bench clean

help:  ## list the targets
	@grep -E '^[a-zA-Z_-]+:.*## ' $(MAKEFILE_LIST) | \
	  awk 'BEGIN {FS = ":.*## "}; {printf "  make %-10s %s\n", $$1, $$2}'

env: $(STAMP) $(WARM)  ## create .venv from environment.txt, register the python3 kernel, compile the kernels

$(STAMP): environment.txt pyproject.toml
	@test -n "$(PYVER)" || { echo "error: no Python found (PYTHON='$(PYTHON)'; set PYTHON=python3.11, 3.12 or 3.13)"; exit 1; }
	@case "$(PYVER)" in 3.11|3.12|3.13) ;; *) echo "error: $(PYTHON) is Python $(PYVER); blurlib supports 3.11, 3.12 and 3.13 (set PYTHON=...)"; exit 1;; esac
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r environment.txt
	$(BIN)/python -m pip install --quiet --no-deps -e .
	$(BIN)/python -m ipykernel install --sys-prefix --name python3 --display-name "Python 3 (blurlib)"
	@touch $@

# numba compiles the fast path once (about 30 s) and caches it: no test or notebook compiles
$(WARM): $(STAMP) blurlib/estimate/_kernels.py
	$(BIN)/python -m blurlib dev warm
	@touch $@

data: $(DATA_STAMP)  ## render the synthetic approach sequences (4 lenses x 2 tests) into data/synthetic/

$(DATA_STAMP): $(STAMP) $(WARM) $(wildcard blurlib/_*.py blurlib/io/*.py blurlib/simulate/*.py) $(shell find blurlib/estimate -name "*.py") $(wildcard blurlib/estimate/tables/*.npz) blurlib/analysis/experiment.py blurlib/analysis/report.py blurlib/io/atomic.py
	$(BIN)/python -m blurlib dev make-data --out data/synthetic
	@touch $@

data-real:  ## fetch the real fpd-xp005 frames into data/fpd-xp005 (needs internet and git)
	bash scripts/fetch_fpd_xp005.sh data/fpd-xp005

build/notebooks/%.ipynb: notebooks/%.ipynb $(DATA_STAMP) $(shell find blurlib -name "*.py")
	@mkdir -p build/notebooks figures
	$(BIN)/papermill -k python3 --cwd notebooks --log-output $< $@ > $@.log 2>&1 || { tail -40 $@.log; exit 1; }
	@echo "  ran $<"

figures: $(STAMP) $(WARM) $(DATA_STAMP) $(EXECUTED)  ## regenerate data and every figure (figures/*.png + .csv, summary.csv, the approach GIF)
	$(BIN)/python -m blurlib dev summary --figures figures
	$(BIN)/python -m blurlib dev animate --data data/synthetic --out figures/approach_8mm.gif
	@echo "figures written to figures/"

check-figures: figures  ## regenerate every figure, then check figures/ against the last commit (README, "Reproducible")
	$(BIN)/python scripts/check_figures.py

# the tests run in parallel, one process per core (pytest-xdist; TEST_JOBS=1 runs them in this
# process); loadgroup keeps the notebooks that share one measured table in one process
# (tests/conftest.py)
TEST_JOBS ?= auto
PYTEST_PARALLEL = $(if $(filter 0 1,$(TEST_JOBS)),-p no:xdist,-n $(TEST_JOBS) --dist loadgroup)

test: $(STAMP) $(WARM)  ## run the test suite (unit, property, notebook execution)
	$(BIN)/python -m pytest -q $(PYTEST_PARALLEL)

test-fast: $(STAMP) $(WARM)  ## the tests a developer reruns while working (not the slow ones: notebooks, make data, Dask, table rebuilds)
	$(BIN)/python -m pytest -q $(PYTEST_PARALLEL) -m "not slow"

lab: $(STAMP) $(WARM)  ## open JupyterLab on the repository
	env -u MPLBACKEND $(BIN)/jupyter lab --notebook-dir=.  # inline figures: not the headless Agg

bench: $(STAMP) $(WARM)  ## time the blur estimator against its own re-blur convolutions
	$(BIN)/python benchmarks/bench_blur.py

clean:  ## remove executed notebooks and generated data (keeps .venv and committed figures)
	rm -rf build data/synthetic .pytest_cache
