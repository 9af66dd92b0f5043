# TS Studio: the README's commands. Every target creates .venv on first use.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
TSTAMP  := $(VENV)/.installed-test

.PHONY: run test bench lint clean chromium screenshot

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e .
	touch $@

$(TSTAMP): $(STAMP)
	$(BIN)/pip install -q -e '.[test]'
	touch $@

# Debian's Chromium for the end-to-end tests (Playwright drives it; no browser download)
chromium:
	@command -v chromium >/dev/null 2>&1 || { \
	  echo "installing Debian's chromium for the browser tests"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; }

run: $(STAMP)
	$(BIN)/tsstudio serve --port 8080 --project pendulum/exp-1

test: $(TSTAMP) chromium
	$(BIN)/ruff check .
	$(BIN)/python -m pytest

# the benches import tests/ helpers (browser, random systems): the repo root on the path
bench: $(TSTAMP) chromium
	PYTHONPATH=. $(BIN)/python bench/bench_lmi.py
	PYTHONPATH=. $(BIN)/python bench/bench_mc.py
	PYTHONPATH=. $(BIN)/python bench/bench_gina.py
	PYTHONPATH=. $(BIN)/python bench/bench_studio.py
	PYTHONPATH=. $(BIN)/python bench/bench_load.py
	PYTHONPATH=. $(BIN)/python bench/bench_nested.py
	PYTHONPATH=. $(BIN)/python bench/bench_switching.py
	PYTHONPATH=. $(BIN)/python bench/bench_acc.py
	PYTHONPATH=. $(BIN)/python bench/bench_ballbot.py
	PYTHONPATH=. $(BIN)/python bench/bench_symmetry.py --quick
	PYTHONPATH=. $(BIN)/python bench/bench_error.py
	PYTHONPATH=. $(BIN)/python bench/bench_lisa_gina.py
	PYTHONPATH=. $(BIN)/python bench/bench_trajectory.py

screenshot: $(TSTAMP) chromium
	$(BIN)/python docs/screenshot.py docs/studio.png

lint: $(TSTAMP)
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) .pytest_cache
