# Hooks run from the project's venv (`make venv`; the tools are pinned in requirements.txt), so none
# needs the network: `.venv/bin/pre-commit install` once, then they run on every commit;
# `.venv/bin/pre-commit run --all-files` runs them on the whole tree.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format
        entry: .venv/bin/ruff format --force-exclude
        language: system
        types: [python]
      - id: codespell
        name: codespell
        entry: .venv/bin/codespell  # reads [tool.codespell] in pyproject.toml
        language: system
        types: [text]
        # the executed notebooks' base64 figures read as misspellings
        exclude: ^(results/.*\.ipynb|tests/nbval_reference/.*|data/.*)$
      - id: nbstripout
        name: nbstripout (notebooks/ are committed without outputs)
        entry: .venv/bin/nbstripout --keep-id
        language: system
        types: [jupyter]
        # only notebooks/: tests/nbval_reference/ (the nbval references) and results/ (the executed
        # copies) keep their outputs on purpose
        files: ^notebooks/
