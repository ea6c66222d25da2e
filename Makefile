# Two commands on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint bench docs clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

# Re-install only when the project metadata changes (editable install: code edits need no reinstall).
$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install -q -e ".[dev,ros]"
	touch $(STAMP)

demo: $(STAMP)
	MUJOCO_GL=egl $(BIN)/taskctl demo --out out/demo

test: $(STAMP)
	MUJOCO_GL=egl $(BIN)/python -m pytest -n 2 --dist loadgroup -q

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

bench: $(STAMP)
	$(BIN)/taskctl bench tick
	$(BIN)/taskctl bench track --jobs 2 --out out/bench

$(VENV)/.docs-installed: pyproject.toml | $(BIN)/python
	$(BIN)/pip install -q -e ".[docs]"
	touch $@

# The API reference from the docstrings (mkdocs + mkdocstrings) into site/.
docs: $(VENV)/.docs-installed
	PYTHONPATH=. $(BIN)/mkdocs build --site-dir site

clean:
	rm -rf $(VENV) out site
