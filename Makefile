# The README's two commands: `make reproduce` (whole pipeline, paper scale) and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
QUICK  := build/quick

.PHONY: venv reproduce test unit-tests quick-pipeline nbval benchmarks clean-quick

$(STAMP): requirements.txt pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -r requirements.txt
	$(BIN)/python -m pip install --no-deps --no-build-isolation -e .
	touch $(STAMP)

venv: $(STAMP)

# every notebook at the dissertation's scale; executed copies in results/, artifacts in data/
reproduce: venv
	$(BIN)/python -m helpers.pipeline --profile paper

# unit tests, then the quick profile through papermill, then nbval over its executed notebooks
test: unit-tests quick-pipeline nbval

unit-tests: venv
	$(BIN)/python -m pytest tests

quick-pipeline: venv clean-quick
	$(BIN)/python -m helpers.pipeline --profile quick

nbval: venv
	$(BIN)/python -m pytest --nbval --nbval-current-env -p no:cacheprovider $(QUICK)/notebooks

benchmarks: venv
	$(BIN)/python benchmarks/collection.py
	$(BIN)/python benchmarks/reward_experiment.py
	$(BIN)/python benchmarks/a2c.py

clean-quick:
	rm -rf $(QUICK)
