# The README's two commands: `make reproduce` (whole pipeline, paper scale) and `make test`.
PYTHON    ?= python3
VENV      := .venv
BIN       := $(VENV)/bin
STAMP     := $(VENV)/.installed
QUICK     := build/quick
# the nbval references of this machine's kind of CPU, and where refreshing writes them (tests/nbval_cpu.py)
REFERENCE  = $(shell $(BIN)/python -m tests.nbval_cpu)
OWN_REFERENCE = $(shell $(BIN)/python -m tests.nbval_cpu --own)
LINTED    := helpers tests benchmarks

.PHONY: venv reproduce test check format unit-tests notebook-tests quick-pipeline nbval refresh-references benchmarks \
        clean-quick

$(STAMP): requirements.txt pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -r requirements.txt
	$(BIN)/python -m pip install --no-deps --no-build-isolation -e .
	touch $(STAMP)

# the pinned packages, and the project's Jupyter kernel (gan-rl-venv, running this venv's Python),
# so that `.venv/bin/jupyter lab` lists it right away
venv: $(STAMP)
	@$(BIN)/python -m helpers.run.pipeline --register-kernel

# every notebook at the dissertation's scale (executed copies in results/, artifacts in data/),
# then the README's findings and results sections assembled from the files the notebooks wrote
reproduce: venv
	$(BIN)/python -m helpers.run.pipeline --profile paper --resume
	$(BIN)/python -m helpers.run.readme

# unit tests, and beside them (a second job: the machine has 2 cores) the quick profile through
# papermill followed by nbval's comparison of its executed notebooks with the committed references
test: venv
	$(MAKE) -j2 --output-sync=line unit-tests notebook-tests

# the fast tier, under a minute: lint, the layers contract, and the tests not marked slow
check: $(STAMP)
	$(BIN)/ruff check $(LINTED)
	$(BIN)/ruff format --check $(LINTED)
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -m "not slow" -q tests

# ruff's formatter, then its fixable lint (imports sorted...); review the diff before committing
format: $(STAMP)
	$(BIN)/ruff format $(LINTED)
	$(BIN)/ruff check --fix $(LINTED)

# the targets below need only the installed venv, not `venv`'s kernel registration (for JupyterLab: the pipeline
# and the tests register the kernel they run, helpers.run.execute.ensure_kernel); `make test` registers it once
notebook-tests: $(STAMP)
	$(MAKE) quick-pipeline
	$(MAKE) nbval

# every test, slow ones included (tests/leaves/test_import_layers.py runs lint-imports)
unit-tests: $(STAMP)
	$(BIN)/ruff check $(LINTED)
	$(BIN)/ruff format --check $(LINTED)
	$(BIN)/python -m pytest tests --durations=15

# the quick profile (build/quick/)
quick-pipeline: $(STAMP) clean-quick
	$(BIN)/python -m helpers.run.pipeline --profile quick

# after quick-pipeline, one execution checked twice: every output of the committed quick-profile references
# against the notebooks the quick profile executed, cell by cell, by nbval's own comparison and sanitizers
# (tests/nbval_compare.py: nothing is executed again), and every reference figure drawn again
nbval: $(STAMP)
	$(BIN)/python -m pytest -q -p no:cacheprovider -p tests.nbval_compare --nbval-sanitize-with tests/nbval_sanitize.cfg \
	    tests/nbval_figures_check.py $(REFERENCE)

# on purpose only: replace this CPU kind's nbval references with a fresh quick-profile run (review the diff,
# commit it).
# STAGE=05 reruns only that stage and the stages that read what it writes (helpers.artifacts.INPUTS), on
# the quick outputs already in build/quick/ (refused if an earlier stage's outputs there are not those of its
# current notebook: rerun from that stage), and replaces only their references.
refresh-references: venv
ifdef STAGE
	test -d $(OWN_REFERENCE) || { echo "$(OWN_REFERENCE) does not exist yet: refresh every stage (no STAGE)"; exit 1; }
	stages="$$($(BIN)/python -m helpers.run.pipeline --from $(STAGE) --names)" && \
	$(BIN)/python -m helpers.run.pipeline --profile quick --only $$stages && \
	for nb in $$stages; do cp $(QUICK)/notebooks/$$nb $(OWN_REFERENCE)/$$nb && echo "refreshed $(OWN_REFERENCE)/$$nb"; done
else
	rm -rf $(QUICK)
	$(BIN)/python -m helpers.run.pipeline --profile quick
	mkdir -p $(OWN_REFERENCE)
	rm -f $(OWN_REFERENCE)/*.ipynb
	cp $(QUICK)/notebooks/*.ipynb $(OWN_REFERENCE)/
endif
	@echo "review the references with git diff, then commit them"

benchmarks: venv
	$(BIN)/python benchmarks/collection.py
	$(BIN)/python benchmarks/reward_experiment.py
	$(BIN)/python benchmarks/a2c.py
	$(BIN)/python benchmarks/sweeps.py
	$(BIN)/python benchmarks/latent_search.py
	$(BIN)/python benchmarks/prior.py

clean-quick:
	rm -rf $(QUICK)
