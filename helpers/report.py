"""The README's results section, written from the saved result tables (never typed by hand).

    python -m helpers.report --results-dir results --readme README.md

Tables 4.1-4.4 are rebuilt from ``results/reward_runs.csv`` and ``results/a2c_runs.csv``
by the experiment modules' own table functions, notebook 06's tables from
``results/06_conditional_*.csv``, and placed between the README's
``<!-- results:start -->`` and ``<!-- results:end -->`` markers, together with the time
each notebook of the paper profile took (``results/pipeline_timings.json``).
"""
import argparse
import json
import os
from functools import partial

from helpers.artifacts import ArtifactError, atomic_path, load_csv
from helpers.paths import relative, repo_path

START, END = "<!-- results:start -->", "<!-- results:end -->"


COUNT_ROWS = ("count", "observations", "runs without a win")  # rows of counts, printed as integers


def frame_markdown(frame, floatfmt=".2f"):
    """A DataFrame as a GitHub markdown table (flattening two-level columns)."""
    frame = frame.copy()
    if frame.columns.nlevels > 1:
        frame.columns = [" / ".join(str(c) for c in col) for col in frame.columns]
    header = "| | " + " | ".join(str(c) for c in frame.columns) + " |"
    rule = "|---" * (len(frame.columns) + 1) + "|"

    def cell(v, count):
        if isinstance(v, float) and count and v.is_integer():
            return str(int(v))
        return format(v, floatfmt) if isinstance(v, float) else str(v)

    rows = ["| " + str(idx) + " | " + " | ".join(cell(v, idx in COUNT_ROWS) for v in row) + " |"
            for idx, row in frame.iterrows()]
    return "\n".join([header, rule, *rows])


def reward_section(results_dir):
    from helpers.reward_tables import dissertation_tables

    tables = dissertation_tables(results_dir / "reward_runs.csv")
    return [
        "### Table 4.1: share of won episodes in phase 2 (prior Q vs from scratch)",
        frame_markdown(tables["4.1"]),
        "### Table 4.2: environment interactions per won episode in phase 2",
        frame_markdown(tables["4.2"]),
        "Per-repeat results: `results/reward_runs.csv`; paired tests, bootstrap intervals, the view "
        "that charges phase 1 to the prior and the control arms: `results/04_reward_warm_start.ipynb`.",
    ]


def own_parameters(notebook):
    """The values of ``notebook``'s parameters cell (those of its paper-scale run)."""
    from helpers.pipeline import NOTEBOOK_DIR, parameters_cell

    return parameters_cell(NOTEBOOK_DIR / notebook)


def a2c_section(results_dir, n_boot=None, seed=None):
    """Tables 4.3, 4.4 and the fair view; ``n_boot``/``seed`` default to notebook 05's own
    parameters, so the confidence intervals agree with the notebook's."""
    if n_boot is None or seed is None:
        own = own_parameters("05_a2c_warm_start.ipynb")
        n_boot = own["n_boot"] if n_boot is None else n_boot
        seed = own["seed"] if seed is None else seed
    from helpers.a2c_analysis import results_markdown

    return results_markdown(results_dir, n_boot, seed)


def conditional_section(results_dir):
    from helpers.conditional_experiment import results_markdown

    own = own_parameters("06_conditional_generators.ipynb")
    return [results_markdown(results_dir, own["n_heldout"], own["k_samples"])]


def timing_section(results_dir):
    path = results_dir / "pipeline_timings.json"
    if not path.exists():
        return []
    content = json.loads(path.read_text())
    timings = content.get("seconds", content)  # older files held only {notebook: seconds}
    cores = content.get("cpu_count") or os.cpu_count()
    rows = "\n".join(f"| {nb} | {sec:.0f} s |" for nb, sec in timings.items())
    total = sum(timings.values())
    return [f"### Wall time of each notebook (last run of this profile, {cores}-core machine)",
            "| notebook | wall time |\n|---|---|\n" + rows + f"\n| **total** | **{total / 60:.1f} min** |"]


def results_markdown(results_dir="results", n_boot=None, seed=None):
    results_dir = repo_path(results_dir)
    parts = ["_Written by `python -m helpers.report` from the tables in `" + str(results_dir.name) + "/`._"]
    for section in (reward_section, partial(a2c_section, n_boot=n_boot, seed=seed), conditional_section):
        name = getattr(section, "func", section).__name__
        try:
            parts += section(results_dir)
        except ArtifactError as err:
            parts.append(f"_{name.replace('_section', '')} results not produced yet: {err}_")
    parts += timing_section(results_dir)
    return "\n\n".join(parts)


def replace_between_markers(text, body):
    if START not in text or END not in text:
        raise ValueError(f"the README has no {START} ... {END} markers to write results between")
    head, rest = text.split(START, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{START}\n{body}\n{END}{tail}"


def write(readme="README.md", results_dir="results", n_boot=None, seed=None):
    readme = repo_path(readme)
    new = replace_between_markers(readme.read_text() if readme.exists() else f"{START}\n{END}\n",
                                  results_markdown(results_dir, n_boot, seed))
    with atomic_path(readme) as tmp:
        tmp.write_text(new)
    return readme


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results-dir", default="results")
    parser.add_argument("--readme", default="README.md")
    args = parser.parse_args(argv)
    print(f"report: rebuilding the results section of {args.readme} from {args.results_dir}/ "
          "(tables 4.1-4.4 from reward_runs.csv and a2c_runs.csv, wall times from pipeline_timings.json)", flush=True)
    print("report: wrote", relative(write(args.readme, args.results_dir)))


if __name__ == "__main__":
    main()
