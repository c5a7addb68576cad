# graspcycle: `make up` sets everything up and starts the stack; `make test` sets everything up and runs the tests.
PYTHON ?= python3.11
VENV ?= .venv
PY := $(VENV)/bin/python
export MUJOCO_GL ?= egl

.PHONY: install up test bench clean

$(VENV)/.installed: pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "graspcycle needs Python 3.11 ($(PYTHON) not found; set PYTHON=...)"; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[dev]"
	@touch $@

install: $(VENV)/.installed

up: install
	$(VENV)/bin/graspcycle up

test: install
	$(PY) -m pytest

bench: install
	@for name in $$($(VENV)/bin/graspcycle bench list); do $(VENV)/bin/graspcycle bench $$name || exit 1; done

clean:
	rm -rf $(VENV) data .pytest_cache
