# GeoNav stack — every target creates and fills .venv itself when needed.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
GEONAV := $(VENV)/bin/geonav
STAMP := $(VENV)/.installed
export HF_HUB_OFFLINE := 1
export TRANSFORMERS_OFFLINE := 1
export PYTHONDONTWRITEBYTECODE := 1


.PHONY: help install browser postgres run test test-fast lint up down status e2e bench bench-quick gpu-bench clean

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | sed -E 's/:.*## /\t/' | column -t -s $$'\t'

install: $(STAMP)  ## create .venv: torch==2.13.0 (CPU wheel) first, then the project with dev extras

# Re-runs only when pyproject.toml changes. torch goes first: a bare `torch` requirement
# resolved by pip alone would pull a multi-GB CUDA build.
$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@echo "install: torch==2.13.0 (CPU), then geonav[dev] into $(VENV)"
	@$(PY) -m pip install --quiet --disable-pip-version-check torch==2.13.0 2>&1 | grep -v 'is ignored' || true
	@$(PY) -m pip install --quiet --disable-pip-version-check -e '.[dev]' 2>&1 | grep -v 'is ignored' || true
	@$(PY) -c "import torch, zenoh, fastapi, cv2, shapely, networkx, transformers" || { echo "install: import check failed"; exit 1; }
	@touch $(STAMP)

# Debian's chromium for the viewer tests (never a browser download). Needs root (CI is root); without
# it the browser tests skip with that reason.
browser:
	@command -v chromium >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "install: Debian chromium for the browser tests"; \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) \
	      || echo "install: chromium could not be installed; the browser tests will skip"; \
	  else echo "install: not root, chromium not installed; the browser tests will skip"; fi; }

# Debian's PostgreSQL server for the shared-database tests (a throwaway cluster per test module, never
# a system service). Needs root like the browser; without it those tests skip with that reason.
postgres:
	@ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "install: Debian postgresql for the shared-database tests"; \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql >/dev/null) \
	      || echo "install: postgresql could not be installed; the PostgreSQL tests will skip"; \
	  else echo "install: not root, postgresql not installed; the PostgreSQL tests will skip"; fi; }

run: install  ## the demo: stack up on embedded defaults, episodes through the REST API, metrics, stack down
	$(GEONAV) run

test: install browser postgres  ## the whole test suite (unit, contract, integration, e2e incl. the 12-episode e2e and the viewer)
	$(PY) -m pytest -q -p no:cacheprovider

test-fast: install  ## unit + contract tests only
	$(PY) -m pytest -q -p no:cacheprovider tests/unit tests/contract

lint: install  ## ruff (lint + format check) and mypy --strict
	$(VENV)/bin/ruff check shared services tests deploy
	$(VENV)/bin/ruff format --check shared services tests deploy
	$(VENV)/bin/mypy shared services deploy

up: install  ## start router, five services and perception workers as processes (.geonav/run/)
	$(GEONAV) up --perception-workers $${WORKERS:-1}

down: install  ## stop everything `make up` started
	$(GEONAV) down

status: install  ## health of each service and the workers seen through liveliness
	$(GEONAV) status

e2e: install  ## full stack, a fixed set of >= 12 episodes through the REST API, non-zero exit on any failure
	$(GEONAV) e2e

bench: install  ## docs/benchmarks.md (tables, matrix on fresh seeds, pages), README's headline, then the load test (<= 60 min on 2 cores)
	$(GEONAV) bench all --budget-s 3600
	$(GEONAV) bench load --json .geonav/bench/load.json

bench-quick: install  ## the same machinery on the required sections of a tiny world, into .geonav/bench/quick/
	$(GEONAV) bench all --quick

gpu-bench: install  ## real-size Grounding DINO + SAM on CUDA (exits 0 with a note on a machine without CUDA)
	$(PY) -m services.perception.tools.gpu_bench

clean:  ## remove run state (not .venv)
	rm -rf .geonav runs .pytest_cache
