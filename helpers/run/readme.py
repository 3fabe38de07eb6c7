"""The README's findings and results sections, assembled from the files the notebooks write.

    python -m helpers.run.readme                 # README.md from results/ (make reproduce runs it last)
    python -m helpers.run.readme --check         # exit 1 if README.md is not what results/ gives

Each notebook's cell tagged ``findings`` writes ``results/NN_findings.md`` (its closing statement)
and ``results/NN_tables.md`` (its tables); this module only copies the statements between the
README's ``<!-- findings:start -->`` / ``<!-- findings:end -->`` markers, and puts a link to each
tables file and the wall time of each stage (``results/pipeline_timings.json``) between
``<!-- results:start -->`` / ``<!-- results:end -->``, with, per stage, whether the executed copy in
``results/`` ran the notebook's current code (:func:`executed_copy`): a copy made from an earlier
version of the notebook says so there, instead of looking fresh. It computes nothing of its own.
"""
import argparse
import ast
import json
import sys
from pathlib import Path

from helpers.artifacts import atomic_path
from helpers.markdown import findings_paths
from helpers.paths import repo_path
from helpers.run.stages import NOTEBOOK_DIR, NOTEBOOKS, PipelineError

START, END = "<!-- results:start -->", "<!-- results:end -->"
FINDINGS_START, FINDINGS_END = "<!-- findings:start -->", "<!-- findings:end -->"


def _title(notebook):
    number, name = Path(notebook).stem.split("_", 1)
    return f"Notebook {number} ({name.replace('_', ' ')})"


def _body(path):
    """A findings or tables file without its provenance comment."""
    return "\n".join(line for line in path.read_text().splitlines() if not line.startswith("<!--")).strip()


def findings_markdown(results_dir="results"):
    """Each stage's statement under its title, or a line saying it has not been produced."""
    results_dir, parts = repo_path(results_dir), []
    for notebook in NOTEBOOKS:
        statement, tables = findings_paths(results_dir, notebook)
        link = f" ([tables]({results_dir.name}/{tables.name}))" if tables.exists() else ""
        text = _body(statement) if statement.exists() else (
            f"- not produced yet: run `make reproduce` (or `python -m helpers.run.findings --only {notebook[:2]}` "
            f"on its saved tables)")
        parts.append(f"**{_title(notebook)}**{link}\n\n{text}")
    return "\n\n".join(parts)


def _code_cells(path):
    """The code of each code cell of ``path`` but papermill's injected one, as its syntax tree: a comment or a
    line break does not change what a cell runs (a cell that is not plain Python is compared as text)."""
    cells = json.loads(Path(path).read_text())["cells"]
    return [_code("".join(c["source"])) for c in cells
            if c["cell_type"] == "code" and "injected-parameters" not in c.get("metadata", {}).get("tags", [])]


def _code(source):
    try:
        return ast.dump(ast.parse(source))
    except SyntaxError:
        return source


def executed_copy(notebook, results_dir="results", notebook_dir=NOTEBOOK_DIR):
    """Whether ``results_dir/notebook`` (the executed copy) ran the code cells of ``notebook_dir/notebook``
    as they are now: "current", "not produced yet", or how many of the notebook's code cells it ran differently."""
    executed = repo_path(results_dir) / notebook
    if not executed.exists():
        return "not produced yet"
    now, then = _code_cells(repo_path(notebook_dir) / notebook), _code_cells(executed)
    if now == then:
        return "current"
    differ = sum(a != b for a, b in zip(now, then)) + abs(len(now) - len(then))
    return (f"**from an earlier version of the notebook** ({differ} of its {len(now)} code cells differ); its tables are "
            "that run's, its statement is recomputed from them by the current findings cell")


def results_markdown(results_dir="results"):
    """Links to each stage's tables, whether its executed copy is current, and the wall time of each stage
    of the last paper run."""
    results_dir = repo_path(results_dir)
    rows = []
    for notebook in NOTEBOOKS:
        tables = findings_paths(results_dir, notebook)[1]
        shown = f"[{results_dir.name}/{tables.name}]({results_dir.name}/{tables.name})" if tables.exists() \
            else "not produced yet"
        rows.append(f"| `{notebook}` | {shown} | {executed_copy(notebook, results_dir)} |")
    parts = ["| notebook | its tables | its executed copy in results/ |\n|---|---|---|\n" + "\n".join(rows)]
    timings_file = results_dir / "pipeline_timings.json"
    if timings_file.exists():
        content = json.loads(timings_file.read_text())
        timings = content.get("seconds", content)
        lines = "\n".join(f"| `{nb}` | {sec:.0f} s |" for nb, sec in timings.items())
        total = sum(timings.values()) / 60
        parts.append(f"Wall time of each notebook in its last paper-profile run ({content.get('cpu_count', '?')}-core "
                     f"machine):\n\n| notebook | wall time |\n|---|---|\n{lines}\n| **total** | **{total:.1f} min** |")
    return "\n\n".join(parts)


def replace_between_markers(text, body, start=START, end=END):
    if start not in text or end not in text:
        raise PipelineError(f"the README has no {start} ... {end} markers to write between")
    head, rest = text.split(start, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{start}\n{body}\n{end}{tail}"


def assembled(text, results_dir="results"):
    """``text`` (a README) with both sections rebuilt from ``results_dir``."""
    text = replace_between_markers(text, results_markdown(results_dir))
    return replace_between_markers(text, findings_markdown(results_dir), FINDINGS_START, FINDINGS_END)


def write(readme="README.md", results_dir="results"):
    readme = repo_path(readme)
    new = assembled(readme.read_text(), results_dir)
    with atomic_path(readme) as tmp:
        tmp.write_text(new)
    return readme


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m helpers.run.readme", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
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
