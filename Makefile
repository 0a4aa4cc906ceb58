# The README's two commands: `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
TSTAMP := $(VENV)/.installed-test
BSTAMP := $(VENV)/.installed-bench

.PHONY: demo test bench bench-quick clean

$(PY):
	./scripts/system-deps
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install --quiet -e '.[sim]'
	touch $@

$(TSTAMP): pyproject.toml | $(PY)
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@ $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/doanet demo

test: $(TSTAMP)
	$(VENV)/bin/ruff check doanet/*.py common services tests benchmarks
	$(VENV)/bin/mypy -p doanet
	$(VENV)/bin/pytest

$(BSTAMP): pyproject.toml | $(PY)
	$(PY) -m pip install --quiet -e '.[test,bench]'
	touch $@ $(TSTAMP) $(STAMP)

bench: $(BSTAMP)          # every benchmark at full size (hours); results in benchmarks/results/
	$(PY) -m benchmarks.run_all

bench-quick: $(BSTAMP)    # every benchmark at small size, saved results left as they were
	$(PY) -m benchmarks.run_all --quick

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache
