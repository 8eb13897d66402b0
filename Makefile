# The README's commands. `make pipeline` installs and runs the main job; `make test` runs the tests.
VENV ?= .venv
PY := $(VENV)/bin/python
# Every recipe runs with the environment activated: dvc.yaml's commands run `python` from PATH, and
# `dvc queue start` spawns its workers as `dvc` from PATH.
export PATH := $(abspath $(VENV))/bin:$(PATH)

.PHONY: install pipeline test lint params deps

$(VENV)/bin/python:
	python3 -m venv $(VENV)

install: $(VENV)/bin/python
	$(PY) -m pip install --upgrade pip
	$(PY) -m pip install -e '.[dev]'

pipeline: install
	$(PY) -m walkvae.config --check || $(PY) -m walkvae.config
	dvc repro

test: install
	$(PY) -m pytest

lint:
	$(VENV)/bin/ruff check src tests pipelines bench

params:
	$(PY) -m walkvae.config

# dvc.yaml's code deps from each stage script's imports (walkvae.dvcgraph)
deps:
	$(PY) -m walkvae.dvcgraph --write
