# The two commands of the README: `make demo` and `make test`.
# Each creates .venv when missing and installs the project into it first.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.sedift-installed

.PHONY: demo test test-slow lint install clean-venv bench

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	# torch is pinned here only: 2.13.0 is the CPU build on this machine's disk (a bare `torch` pulls CUDA).
	$(PY) -m pip install --quiet --disable-pip-version-check torch==2.13.0
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

# cli/ is installed under the import name sedift_cli, and mypy cannot see through the editable
# install's import hook: a link in the venv gives the folder that name for mypy.
MYPY_PATH := $(VENV)/mypy-path

# Lint and types, zero findings (config in pyproject.toml): ruff over everything, mypy over
# sedift_data, sedift_model and benchmarks, then over the CLI (its imports of the packages checked
# silently).
lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(PY) -m mypy
	mkdir -p $(MYPY_PATH) && ln -sfn $(abspath cli) $(MYPY_PATH)/sedift_cli
	MYPYPATH=$(MYPY_PATH) $(PY) -m mypy -p sedift_cli --follow-imports=silent

# pytest workers: the CPUs this process may use (affinity mask), at most 4; never the host's count.
TEST_WORKERS ?= $(shell $(PYTHON) -c 'import os; print(max(1, min(4, len(os.sched_getaffinity(0)))))')

# ruff and mypy first, then pytest (with the docstring examples: --doctest-modules), one test
# file per worker (--dist loadfile keeps a file's module-scoped fixtures in one process), the
# files in collection order (--no-loadscope-reorder): tests/conftest.py starts the costliest first.
test: lint
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder

# The long tests (full-width 480x640 forward pass, two-process DDP, the full detection of the
# real board sets against their records in tests/fixtures/board_detections/, ...), for a
# separate CI step.
test-slow: $(STAMP)
	$(PY) -m pytest -q -m slow

demo: $(STAMP)
	PATH="$(abspath $(VENV))/bin:$$PATH" bash scripts/demo.sh

bench: $(STAMP)
	for f in benchmarks/bench_*.py; do $(PY) $$f || exit 1; done

clean-venv:
	rm -rf $(VENV)
