# Two commands do everything: `make demo` and `make test` (each creates .venv when missing).
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo gridworld test test-fast bench lint docs clean

$(STAMP): pyproject.toml constraints.txt
	test -d $(VENV) || $(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -c constraints.txt -e ".[dev,minari,sweep,atari,maze,zoo,docs]"
	touch $(STAMP)

# the main job on its small embedded default: the embodiment swap's smoke config (table printed, plots written)
demo: $(STAMP)
	$(BIN)/sb3-icvf experiment run embodiment_swap --config embodiment_swap_smoke
	@echo "make demo: smoke sizes (a few hundred steps per arm), so these scores are noise, not results; the full runs' tables and plots are in docs/results/<name>/, e.g. docs/results/embodiment_swap_state/ (table.md, final_scores.png)"

gridworld: $(STAMP)
	$(BIN)/sb3-icvf experiment run gridworld --config gridworld --out results/gridworld

# every test (unit and integration), the 15 slowest named at the end
test: $(STAMP)
	$(BIN)/python -m pytest tests --durations=15

# the unit tests only (tests/unit/, mirroring the package): a couple of minutes
test-fast: $(STAMP)
	$(BIN)/python -m pytest tests/unit -m "not slow"

bench: $(STAMP)
	$(BIN)/python scripts/bench_pretrain.py --json results/bench_pretrain.json

lint: $(STAMP)
	$(BIN)/ruff check .

# the documentation (Sphinx + MyST), warnings as errors and every reference checked, into docs/_build/html;
# the pages under docs/experiments/ and docs/api/ come from docs/make_pages.py (a test checks they are current)
docs: $(STAMP)
	OMP_NUM_THREADS=1 $(BIN)/sphinx-build -W -n --keep-going -b html docs docs/_build/html

clean:
	rm -rf $(VENV) results
