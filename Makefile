# Two commands: `make demo` runs the main job, `make test` runs the whole suite.
# Each makes its own virtual environment (.venv) from python3 on a fresh machine, installed from the
# lock (requirements/lock.txt: every package, exact versions and their hashes; plain pip, no uv).
# `make upgrade` relocks to the newest releases (uv) and runs the suite on them; `make test-oldest`
# runs it on the lowest versions pyproject.toml allows (requirements/oldest.txt). docs/dependencies.md.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
LOCK := requirements/lock.txt
OLDEST := requirements/oldest.txt
OLDEST_VENV := .venv-oldest
UV_VERSION := 0.13.15
UV := .uv/bin/uv
# uv pip compile: everything (all extras and what builds the project) for the tested Python
COMPILE = $(UV) pip compile pyproject.toml requirements/build.in --all-extras --generate-hashes \
	--universal --python-version 3.11 --quiet

.PHONY: demo test lint browser upgrade test-oldest mutants

# A venv holds exactly one lock: made anew (--clear) when the lock or pyproject.toml changes; the
# project itself is installed editable without build isolation, so its build backend is the lock's.
define install
	@$(PYTHON) -c 'import sys; v = sys.version_info[:2]; sys.exit(0 if v == (3, 11) else \
	  f"make: $(PYTHON) is Python {v[0]}.{v[1]}; the lock is made for Python 3.11 (README: Dependencies)")'
	$(PYTHON) -m venv --clear $(1)
	$(1)/bin/python -m pip install --quiet --require-hashes --no-deps --only-binary :all: -r $(2)
	$(1)/bin/python -m pip install --quiet --no-deps --no-build-isolation --no-index -e .
	$(1)/bin/python -m pip check
	touch $(1)/bin/.installed
endef

$(BIN)/.installed: pyproject.toml $(LOCK)
	$(call install,$(VENV),$(LOCK))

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

$(UV):
	$(PYTHON) -m venv .uv
	.uv/bin/python -m pip install --quiet uv==$(UV_VERSION)

# Both locks anew from pyproject.toml's ranges (the newest releases; the lowest each range allows),
# then the whole suite on each: `git diff requirements/` is what changed, one commit to review.
upgrade: $(UV)
	$(COMPILE) --upgrade -o $(LOCK)
	$(COMPILE) --upgrade --resolution lowest-direct -o $(OLDEST)
	$(MAKE) test
	$(MAKE) test-oldest

# The oldest supported set: the suite's tests (pytest; ruff and mypy lint with the lock's versions
# only, as a formatter's style and a type checker's findings change from release to release).
$(OLDEST_VENV)/bin/.installed: pyproject.toml $(OLDEST)
	$(call install,$(OLDEST_VENV),$(OLDEST))

test-oldest: $(OLDEST_VENV)/bin/.installed browser
	$(OLDEST_VENV)/bin/pytest -q

# Mutation testing of the pure modules (docs/tools/mutants.md): not part of `make test`. One module
# at a time, niced, each stopped (SIGINT: mutmut keeps what it judged) after MUTANTS_MINUTES, its
# score printed at once (a later run re-judges a module whose code or tests changed).
MUTANT_MODULES ?= lejon_bus.kinematics lejon_bus.odometry lejon_bus.figures lejon_bus.ranges \
	lejon_bus.navigation services.steerer.core services.steerer.engine services.steerer.controllers.drift \
	services.steerer.controllers.lejon services.steerer.actuation services.drive_model.core \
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
