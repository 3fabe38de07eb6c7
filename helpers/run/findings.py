"""Recompute notebooks' closing statements from their saved tables, without rerunning them.

    python -m helpers.run.findings                       # every stage, paper profile (results/)
    python -m helpers.run.findings --profile quick --only 05

A notebook's last cell, tagged ``findings``, reads only what the notebook saved and writes
``NN_findings.md`` and ``NN_tables.md`` (:func:`helpers.markdown.write_findings`). Here it runs in
this process after the notebook's parameters cell and the profile's locations, exactly as the
pipeline would run it, so a changed statement needs no rerun of the experiment.
"""

import argparse

from helpers.run.pipeline import parameters, select
from helpers.run.stages import NOTEBOOK_DIR, NOTEBOOKS, PipelineError, tagged_source


def recompute(notebook, profile="paper", **folders):
    """Run ``notebook``'s parameters cell, the profile's injected values (and ``folders``, e.g.
    ``results_dir=...``, to write elsewhere), then its findings cell."""
    namespace = {}
    exec(compile(tagged_source(NOTEBOOK_DIR / notebook, "parameters"), f"{notebook}:parameters", "exec"), namespace)
    namespace.update(parameters(notebook, profile))
    namespace.update(folders)
    exec(compile(tagged_source(NOTEBOOK_DIR / notebook, "findings"), f"{notebook}:findings", "exec"), namespace)


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="python -m helpers.run.findings", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--profile", default="paper", choices=("paper", "quick", "scratch"))
    parser.add_argument("--only", nargs="+", help="stages by number or name (default: all)")
    args = parser.parse_args(argv)
    try:
        stages = select(args.only) if args.only else list(NOTEBOOKS)
        for notebook in stages:
            print(f"[{args.profile}] {notebook}: findings", flush=True)
            recompute(notebook, args.profile)
    except PipelineError as err:
        raise SystemExit(f"error: {err}") from err


if __name__ == "__main__":
    main()
