# The README's two commands: `make demo` and `make test`. Each sets itself up.
PYTHON ?= $(shell command -v python3.11 2>/dev/null || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
ARGS ?=

.PHONY: demo test test-fast lint fmt bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip >/dev/null 2>&1 || true

# setuptools says "Editable installation. ... Please be careful with folders in your working
# directory ..." in a block of stars on every editable install (pip >= 25 shows it): it is
# information only, so it is silenced by its text; real warnings still show.
QUIET_EDITABLE := PYTHONWARNINGS="ignore:Editable installation"

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(QUIET_EDITABLE) $(BIN)/pip install -q -e . 2>&1 | grep -v "is ignored: it is neither" || true
	$(BIN)/python -c "import common, adapters, agents, zenoh, cv2, mcap, foxglove"
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(QUIET_EDITABLE) $(BIN)/pip install -q -e '.[test]' 2>&1 | grep -v "is ignored: it is neither" || true
	$(BIN)/python -c "import common, adapters, agents, zenoh, cv2, mcap, foxglove, pytest, hypothesis, xdist"
	touch $(VENV)/.installed $@

demo: $(VENV)/.installed
	$(BIN)/terresoro demo $(ARGS)

lint: $(VENV)/.installed-test
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# The unit tests (in-process) on both cores, then the system tests (processes, routers,
# network hosts, each with its own ports and namespaces) one at a time: they time real
# links and agents, which a second test on the same 2 cores would disturb.
test: lint
	$(BIN)/pytest -n 2 -m "not system" tests/unit
	$(BIN)/pytest -m system

# Unit tests only (no processes, routers, network hosts or long runs), on both cores:
# under a minute.
test-fast: $(VENV)/.installed-test
	$(BIN)/pytest -q -n 2 -m "not system and not slow" tests/unit

fmt: $(VENV)/.installed-test
	$(BIN)/ruff check --fix .
	$(BIN)/ruff format .

bench: $(VENV)/.installed
	@for f in benchmarks/*.py; do echo "== $$f"; $(BIN)/python $$f || exit 1; done

clean:
	rm -rf $(VENV) .pytest_cache build *.egg-info
