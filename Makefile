# Every target creates .venv from scratch if it is missing and installs the project into it.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT ?= recordings

.PHONY: setup run test test-all test-slow wheel-check bench screenshot browser lint format clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	$(BIN)/python -m twin.engine.warm  # numba's kernels compiled once (~30 s), not in the first run
	touch $(STAMP)

setup: $(STAMP)

# The main job. Its directories are the Makefile's own (--force: an earlier run's files are
# replaced whole); exit 3 (a requirement of the scenario failed: a finding, reported with the
# run) does not fail the job, any other failure does.
run: $(STAMP)  ## the main job: the paper's scenario in the twin with both controllers (creep-robust also on a printer's sensors; and analytic), in $(OUT)/
	$(BIN)/twin run paper --plant mujoco --out $(OUT)/paper --force --figures all --junit $(OUT)/paper/junit.xml || [ $$? -eq 3 ]
	$(BIN)/twin run paper-creep-robust --plant mujoco --out $(OUT)/paper-creep-robust --force --figures all --junit $(OUT)/paper-creep-robust/junit.xml || [ $$? -eq 3 ]
	$(BIN)/twin run paper-sensed --plant mujoco --out $(OUT)/paper-sensed --force --figures all --junit $(OUT)/paper-sensed/junit.xml || [ $$? -eq 3 ]
	$(BIN)/twin run paper --plant analytic --out $(OUT)/paper-analytic --force --figures all --junit $(OUT)/paper-analytic/junit.xml || [ $$? -eq 3 ]

test: $(STAMP)  ## the default suite (fast; what CI runs): one worker per core, a test file per worker
	MPLBACKEND=Agg $(BIN)/python -m pytest -m "not slow" -q -n auto --dist loadfile

test-all: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python -m pytest -q

test-slow: $(STAMP)  ## only the tests marked slow (CI runs them after `make test`)
	MPLBACKEND=Agg $(BIN)/python -m pytest -m slow -q

wheel-check: $(STAMP)  ## the wheel, installed in a fresh venv outside the checkout, runs the twin
	rm -rf build dist
	$(BIN)/python -m pip wheel --no-deps --quiet -w dist .
	set -e; where=$$(mktemp -d); \
	$(PYTHON) -m venv $$where/venv; \
	$$where/venv/bin/python -m pip install --quiet dist/nipstwin-*.whl; \
	cd $$where && $$where/venv/bin/python -c "import twin.core.model_files as m, sys; \
	  sys.exit(0 if 'site-packages' in str(m.MODELS_DIR) else f'MJCF read from {m.MODELS_DIR}')"; \
	$$where/venv/bin/twin run paper --plant mujoco --out $$where/out --quiet || [ $$? -eq 3 ]; \
	test -s $$where/out/summary.json && test -s $$where/out/paper.mcap; \
	rm -rf $$where

browser:  ## Debian's headless Chromium, which the web viewer's test drives (apt-get: as root)
	command -v chromium >/dev/null || { apt-get update -qq && apt-get install -y -qq chromium; }

bench: $(STAMP)  ## every benchmark; what each prints is written into docs/benchmarks.md
	MPLBACKEND=Agg $(BIN)/python -m bench

screenshot: run browser  ## docs/rerun_layout.png: the paper run in Rerun's web viewer, in headless Chromium
	$(BIN)/python -m twin.outputs.screenshot $(OUT)/paper/paper.mcap docs/rerun_layout.png

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

format: $(STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) build dist *.egg-info .pytest_cache .mypy_cache .ruff_cache
