# Two commands: `make demo` runs the main job, `make test` runs the whole suite.
# Each makes its own virtual environment (.venv) from python3 on a fresh machine.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: demo test lint browser mutants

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

# Mutation testing of the pure modules (docs/tools/mutants.md): not part of `make test`. One module
# at a time, niced, each stopped (SIGINT: mutmut keeps what it judged) after MUTANTS_MINUTES, its
# score printed at once (a later run re-judges a module whose code or tests changed).
MUTANT_MODULES ?= lejon_bus.kinematics lejon_bus.odometry lejon_bus.figures lejon_bus.ranges \
	lejon_bus.navigation services.steerer.core services.steerer.engine services.steerer.controllers \
	services.steerer.lejon services.steerer.actuation services.drive_model.core \
	services.drive_model.state_machine
MUTANTS_MINUTES ?= 15
MUTANTS_CHILDREN ?= 1

# The first run makes every mutant and runs the tests once to learn which test calls what; it is
# not bounded (stopped halfway, it leaves empty copies of the modules behind) and judges no mutant
# (its name matches none, so mutmut stops there with an error, the stats kept).
mutants: $(BIN)/.installed
	@nice -n 19 $(BIN)/mutmut run "none.matches" --max-children $(MUTANTS_CHILDREN) >/dev/null 2>&1; \
	  test -s mutants/mutmut-stats.json || { echo "make: mutants: no stats (mutmut run shows why)"; exit 1; }
	@for m in $(MUTANT_MODULES); do \
	  timeout -s INT $$(( $(MUTANTS_MINUTES) * 60 )) nice -n 19 $(BIN)/mutmut run "$$m.*" \
	    --max-children $(MUTANTS_CHILDREN) >/dev/null 2>&1 || echo "make: mutants: $$m stopped at its time bound"; \
	  $(BIN)/python benchmarks/mutation_scores.py $$m | tail -n 1; \
	done
