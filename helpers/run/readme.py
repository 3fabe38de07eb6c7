"""The README's front page and results section, assembled from the files the notebooks write.

    python -m helpers.run.readme                 # README.md from results/ (make reproduce runs it last)
    python -m helpers.run.readme --check         # exit 1 if README.md is not what results/ gives

Between ``<!-- front:start -->`` and ``<!-- front:end -->`` goes ``docs/front_page.md`` (the abstract and
the claims table) with every ``{{key}}`` replaced by a number of a results table (:func:`value`), so no
number on the front page is typed by hand. Between ``<!-- results:start -->`` and ``<!-- results:end -->``
goes, per stage, a link to its findings (``results/NN_findings.md``, written by the notebook's cell tagged
``findings``) and tables, whether the executed copy in ``results/`` ran the notebook's current code
(:func:`executed_copy`), and its wall time (``results/pipeline_timings.json``). It computes nothing else.
"""

import argparse
import json
import re
import sys
from pathlib import Path

from helpers.artifacts import atomic_path, load_csv
from helpers.comparison import bound
from helpers.markdown import findings_paths
from helpers.paths import ROOT, repo_path
from helpers.run.provenance import describe, same_code
from helpers.run.stages import NOTEBOOK_DIR, NOTEBOOKS, PipelineError, changed_code_cells

START, END = "<!-- results:start -->", "<!-- results:end -->"
FRONT_START, FRONT_END = "<!-- front:start -->", "<!-- front:end -->"
FRONT_PAGE = ROOT / "docs" / "front_page.md"
KEY = re.compile(r"\{\{(.+?)\}\}")


def _number(x, spec):
    """``x`` by a format spec; a spec ending in "pts" prints ``100 x`` by the rest of it (a share as points)."""
    return format(100 * x, spec[:-3]) if spec.endswith("pts") else format(x, spec)


def value(key, results_dir="results"):
    """The text of one front-page key ``table | column=value; ... | column | format``: the one row of
    ``results_dir/table.csv`` that the filters select, its ``column`` by ``format`` (a format spec, or one
    ending in "pts": a share as points). Column ``ci`` prints "estimate [low, high]", ``bound`` max(|low|, |high|); the key
    ``pipeline_timings | total`` the minutes of the last paper run."""
    parts = [p.strip() for p in key.replace("\\|", "|").split("|")]  # "\\|" inside a markdown table
    if parts[:2] == ["pipeline_timings", "total"]:
        content = json.loads((repo_path(results_dir) / "pipeline_timings.json").read_text())
        return f"{sum(content.get('seconds', content).values()) / 60:.0f}"
    if len(parts) != 4:
        raise PipelineError(f"front-page key {{{{{key}}}}} is not 'table | filters | column | format'")
    table, filters, column, spec = parts
    frame = load_csv(repo_path(results_dir) / f"{table}.csv")
    for condition in filter(None, (f.strip() for f in filters.split(";"))):
        name, _, wanted = (s.strip() for s in condition.partition("="))
        if name not in frame:
            raise PipelineError(f"front-page key {{{{{key}}}}}: {table}.csv has no column {name!r}")
        frame = frame[frame[name].astype(str) == wanted]
    if len(frame) != 1:
        raise PipelineError(
            f"front-page key {{{{{key}}}}} selects {len(frame)} rows of {table}.csv: it must select one"
        )
    row = frame.iloc[0]
    if column == "ci":
        return f"{_number(row['estimate'], spec)} [{_number(row['low'], spec)}, {_number(row['high'], spec)}]"
    if column == "bound":  # the largest difference the interval leaves possible
        return _number(bound(row), spec)
    if column not in row:
        raise PipelineError(f"front-page key {{{{{key}}}}}: {table}.csv has no column {column!r}")
    return _number(row[column], spec) if spec else str(row[column])


def front_markdown(results_dir="results", template=FRONT_PAGE):
    """The front page (``template``) with every key filled from ``results_dir``."""
    text = Path(template).read_text()
    return KEY.sub(lambda m: value(m.group(1), results_dir), text).strip()


def executed_copy(notebook, results_dir="results", notebook_dir=NOTEBOOK_DIR):
    """Whether ``results_dir/notebook`` (the executed copy) ran the code cells of ``notebook_dir/notebook``
    as they are now: "current", "not produced yet", or how many of the notebook's code cells it ran differently."""
    executed = repo_path(results_dir) / notebook
    if not executed.exists():
        return "not produced yet"
    differ, total = changed_code_cells(executed, repo_path(notebook_dir) / notebook)
    if not differ:
        return "current"
    return f"**from an earlier version of the notebook** ({differ} of its {total} code cells differ)"


def ran_at(notebook, results_dir="results"):
    """The provenance record of the executed copy ``results_dir/notebook`` ({} if none), from its metadata."""
    executed = repo_path(results_dir) / notebook
    return json.loads(executed.read_text())["metadata"].get("pipeline", {}) if executed.exists() else {}


def where_all_ran(records):
    """One phrase for where the records' runs ran: "all from the code of fd1eb16 on AMD EPYC, 2 cores" when
    they share one code (commits that differ only in the record count as one) and one machine."""
    if not any(r.get("commit") for r in records):
        return "whose executed copies record no commit"
    codes, machines = [], {(r.get("cpu"), r.get("cores")) for r in records}
    for sha in (r["commit"] for r in records if r.get("commit")):
        if not any(same_code(sha, known) for known in codes):
            codes.append(sha)
    if len(codes) == 1 and len(machines) == 1 and all(r.get("commit") and not r.get("uncommitted") for r in records):
        cpu, cores = machines.pop()
        return f"all from the code of {codes[0][:7]} on {cpu}, {cores} cores"
    versions = f"{len(codes)} version{'s' * (len(codes) != 1)} of the code"
    return f"from {versions} on {len(machines)} machine{'s' * (len(machines) != 1)}, some not committed or not recorded"


def results_markdown(results_dir="results"):
    """Per stage: links to its findings and tables, its wall time in the last paper run, the commit and CPU it
    ran at, and whether its executed copy is current."""
    results_dir = repo_path(results_dir)
    timings_file = results_dir / "pipeline_timings.json"
    content = json.loads(timings_file.read_text()) if timings_file.exists() else {}
    timings = content.get("seconds", content)
    rows, records = [], []
    for notebook in NOTEBOOKS:
        links = [
            f"[{p.name}]({results_dir.name}/{p.name})" if p.exists() else "not produced yet"
            for p in findings_paths(results_dir, notebook)
        ]
        time = f"{timings[notebook]:.0f} s" if notebook in timings else "not run"
        records.append(ran_at(notebook, results_dir))
        rows.append(
            f"| `{notebook}` | {links[0]} | {links[1]} | {time} | {describe(records[-1])} "
            f"| {executed_copy(notebook, results_dir)} |"
        )
    total = (
        f"{sum(timings.values()) / 60:.1f} min on a {content.get('cpu_count', '?')}-core machine" if timings else "none"
    )
    one = where_all_ran(records)
    return (
        "| notebook | findings | tables | last paper run | ran at | its executed copy in results/ |\n"
        "|---|---|---|---|---|---|\n"
        + "\n".join(rows)
        + f"\n\nThe last paper runs of all stages, {one}, add up to {total}. An executed copy from an earlier "
        "version of its notebook holds that run's tables; its findings are recomputed from them by the current "
        "findings cell (`tests/run/test_findings.py`)."
    )


def replace_between_markers(text, body, start=START, end=END):
    if start not in text or end not in text:
        raise PipelineError(f"the README has no {start} ... {end} markers to write between")
    head, rest = text.split(start, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{start}\n{body}\n{end}{tail}"


def assembled(text, results_dir="results", template=FRONT_PAGE):
    """``text`` (a README) with both sections rebuilt from ``results_dir``."""
    text = replace_between_markers(text, results_markdown(results_dir))
    return replace_between_markers(text, front_markdown(results_dir, template), FRONT_START, FRONT_END)


def write(readme="README.md", results_dir="results"):
    readme = repo_path(readme)
    new = assembled(readme.read_text(), results_dir)
    with atomic_path(readme) as tmp:
        tmp.write_text(new)
    return readme


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="python -m helpers.run.readme", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--readme", default="README.md")
    parser.add_argument("--results-dir", default="results")
    parser.add_argument("--check", action="store_true", help="only compare; exit 1 if the README is stale")
    args = parser.parse_args(argv)
    if args.check:
        readme = repo_path(args.readme)
        if readme.read_text() != assembled(readme.read_text(), args.results_dir):
            sys.exit(f"{args.readme} is not what {args.results_dir}/ gives: run python -m helpers.run.readme")
        return
    print(f"wrote {write(args.readme, args.results_dir)}")


if __name__ == "__main__":
    main()
