# graspcycle: `make demo` sets everything up and runs the whole cycle; `make up` starts the stack; `make test` runs the tests.
PYTHON ?= python3.11
VENV ?= .venv
PY := $(VENV)/bin/python
export MUJOCO_GL ?= egl

.PHONY: install demo up test bench compose-env clean

$(VENV)/.installed: pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "graspcycle needs Python 3.11 ($(PYTHON) not found; set PYTHON=...)"; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[dev]"
	@touch $@

install: $(VENV)/.installed

demo: install
	$(VENV)/bin/graspcycle demo

up: install
	$(VENV)/bin/graspcycle up

test: install
	$(PY) -m pytest

bench: install
	@for name in $$($(VENV)/bin/graspcycle bench list); do $(VENV)/bin/graspcycle bench $$name || exit 1; done

# docker compose reads GC_LIBRARY_TOKEN from .env: write a random one once.
compose-env:
	@test -f .env || echo "GC_LIBRARY_TOKEN=gc_$$(openssl rand -hex 6)_$$(openssl rand -hex 24)" > .env
	@echo "library token in .env"

clean:
	rm -rf $(VENV) data .pytest_cache
