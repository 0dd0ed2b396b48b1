# Two entry points for a fresh machine with Python 3.11 and pip:
#   make demo   set everything up, then run the quick start (prints the output folder)
#   make test   set everything up, then run the test suite
# Override TORCH to pick another build, e.g. make TORCH="torch==2.13.0 --index-url https://download.pytorch.org/whl/cu126" demo

PYTHON ?= python3
VENV   ?= .venv
TORCH  ?= torch==2.13.0
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.motioncraft-installed
DEMO_OUT ?= outputs/quickstart

.PHONY: setup demo contact-sheet test test-e2e test-all lint clean

setup: $(STAMP)

# torch goes first so that no other package pulls a multi-GB CUDA build by resolving an unpinned torch
$(STAMP): pyproject.toml plugins/motioncraft-speech/pyproject.toml plugins/motioncraft-music/pyproject.toml \
		plugins/motioncraft-trajectory/pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet $(TORCH)
	$(BIN)/python -m pip install --quiet -e '.[render,export,app,dev]' -e plugins/motioncraft-speech -e plugins/motioncraft-music \
		-e plugins/motioncraft-trajectory
	touch $(STAMP)

demo: setup
	$(BIN)/motioncraft quickstart --out $(DEMO_OUT)

# the README's picture of the demo's results (docs/quickstart-contact-sheet.png)
contact-sheet: setup
	$(BIN)/python scripts/contact_sheet.py $(DEMO_OUT)/results

test: setup
	$(BIN)/python -m pytest -q

# the slow end-to-end runs CI adds to `make test`: every paper-scale recipe for two steps (and under DDP), the
# browser test's audio upload and bad upload, and a scaffolded plugin installed, trained, generated with and scored
test-e2e: setup
	$(BIN)/python -m pytest -q -m slow tests/training/test_paper_recipes.py tests/app/test_browser.py tests/plugins/test_scaffold.py

test-all: setup
	$(BIN)/python -m pytest -q -m ''

# ruff check; import-linter: the layer contract of ARCHITECTURE.md (pyproject.toml's [tool.importlinter]); mypy on
# src/ and the three plugins ([tool.mypy]); deptry: every third-party import declared in the pyproject of the package
# that imports it; last, the format check (ruff format, [tool.ruff.format])
lint: setup
	$(BIN)/python -m ruff check src tests plugins benchmarks scripts
	$(BIN)/lint-imports --no-cache --no-logo pyproject.toml
	$(BIN)/python -m mypy
	$(BIN)/deptry src
	$(BIN)/deptry --config plugins/motioncraft-speech/pyproject.toml plugins/motioncraft-speech/src
	$(BIN)/deptry --config plugins/motioncraft-music/pyproject.toml plugins/motioncraft-music/src
	$(BIN)/deptry --config plugins/motioncraft-trajectory/pyproject.toml plugins/motioncraft-trajectory/src
	$(BIN)/python -m ruff format --check src tests plugins benchmarks scripts

clean:
	rm -rf $(VENV) .pytest_cache
