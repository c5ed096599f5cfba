# Two commands: `make demo` runs the main job, `make test` runs the whole suite.
# Each makes its own virtual environment (.venv) from python3 on a fresh machine.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: demo test lint browser

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $@

demo: $(BIN)/.installed
	$(BIN)/lejon demo

lint: $(BIN)/.installed
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

# The browser tests (tests/web) need Chromium and its driver: installed from Debian's packages when
# missing, as root where apt-get exists; anywhere else those tests skip.
browser:
	@if ! command -v chromium >/dev/null || ! command -v chromedriver >/dev/null; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver \
	      >/dev/null) || echo "make: chromium could not be installed: the browser tests skip"; \
	  else echo "make: no chromium (apt-get install chromium chromium-driver): the browser tests skip"; fi; \
	fi

test: lint browser
	$(BIN)/pytest -q
