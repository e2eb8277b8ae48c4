# igx_lite: `make test` runs every test; `make reproduce` runs the main job.
# Both create the virtual environment .venv from environment.txt first.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# Smoke mode: notebooks read IGX_SMOKE and run tiny budgets under test.
NBVAL := --nbval-lax --nbval-current-env

.PHONY: venv test test-fast lab reproduce bench clean

venv: $(STAMP)

$(STAMP): environment.txt pyproject.toml
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -r environment.txt
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e .
	touch $(STAMP)

test: $(STAMP)
	IGX_SMOKE=1 MPLBACKEND=Agg $(BIN)/python -m pytest tests notebooks $(NBVAL)

test-fast: $(STAMP)
	$(BIN)/python -m pytest tests -q

lab: $(STAMP)
	$(BIN)/jupyter lab notebooks/

reproduce: $(STAMP)
	$(BIN)/python -m igx_lite reproduce
	$(BIN)/python -m igx_lite reproduce exp1 --preset live

bench: $(STAMP)
	$(BIN)/python -m igx_lite bench env

clean:
	rm -rf $(VENV) .pytest_cache
