# Fresh-machine entry points: `make demo` and `make test` create .venv themselves.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: demo test fuzz bench lint docs figures clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# Reinstall when pyproject.toml changes (the stamp is older than it).
$(VENV)/.stamp-run: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[plot]"
	touch $@

$(VENV)/.stamp-dev: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $@ $(VENV)/.stamp-run

demo: $(VENV)/.stamp-run
	$(BIN)/zonoreach demo --out demo.png

lint: $(VENV)/.stamp-dev
	$(BIN)/ruff check src tests benchmarks docs/scripts
	$(BIN)/ruff format --check src tests benchmarks docs/scripts
	$(BIN)/mypy
	$(BIN)/lint-imports --no-cache

test: lint
	$(BIN)/python -m pytest --doctest-modules --doctest-glob=README.md --nbmake \
		tests src/zonoreach README.md docs/notebooks

# Property tests with 1000 fresh random examples each (CI runs a fixed set of 60).
fuzz: $(VENV)/.stamp-dev
	HYPOTHESIS_PROFILE=fuzz $(BIN)/python -m pytest tests -k "not notebook" -p no:cacheprovider

bench: $(VENV)/.stamp-dev
	$(BIN)/python -m pytest benchmarks --benchmark-only --benchmark-columns=min,median,max,rounds

# The site (into site/): maths rendered to MathML, the notebook executed, no network.
docs: $(VENV)/.stamp-dev
	$(BIN)/mkdocs build --strict

# Redraw docs/figures/*.png from the library (commit them); about a minute.
figures: $(VENV)/.stamp-dev
	MPLBACKEND=Agg $(BIN)/python docs/scripts/make_figures.py

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache .benchmarks demo.png
