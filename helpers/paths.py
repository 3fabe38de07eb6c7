"""Paths relative to the repository root, and where each way of running a notebook reads and writes.

Three ways of running a notebook, three sets of locations (all repository-relative):

* **interactive** (JupyterLab, the defaults of every notebook's parameters cell): read the
  committed inputs in ``data/``, write to ``build/interactive/``; nothing committed changes;
* **paper** (``make reproduce``): read and write ``data/``, executed notebooks and tables in
  ``results/``;
* **quick** (``make test``) and **scratch** (papermill reruns with changed parameters): read and
  write their own folder under ``build/``.
"""

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# where a notebook run by hand reads its upstream artifacts and writes its own outputs
INTERACTIVE = dict(input_dir="data", data_dir="build/interactive/data", results_dir="build/interactive/results")

# profile -> locations. input_dir: upstream artifacts read; data_dir: artifacts written;
# results_dir: result tables; notebook_dir: executed notebooks; readme: where the report goes
PROFILE_DIRS = {
    "paper": dict(input_dir="data", data_dir="data", results_dir="results", notebook_dir="results", readme="README.md"),
    "quick": dict(
        input_dir="build/quick/data",
        data_dir="build/quick/data",
        results_dir="build/quick/results",
        notebook_dir="build/quick/notebooks",
        readme="build/quick/README_results.md",
    ),
    "scratch": dict(
        input_dir="build/scratch/data",
        data_dir="build/scratch/data",
        results_dir="build/scratch/results",
        notebook_dir="build/scratch/notebooks",
        readme="build/scratch/README_results.md",
    ),
}
FAILED_DIR = "build/failed"  # <profile>/<notebook>.FAILED.ipynb: partial notebooks of failed stages
RUNNING_DIR = "build/running"  # <profile>/<notebook>: executed notebooks while they run


def repo_path(path):
    """``path`` if absolute, else the same path under the repository root."""
    path = Path(path)
    return path if path.is_absolute() else ROOT / path


def relative(path):
    """``path`` relative to the repository root when it lies inside it (for messages and
    executed notebooks, which must not carry machine paths), else unchanged."""
    path = repo_path(path)
    try:
        return path.resolve().relative_to(ROOT).as_posix()
    except ValueError:
        return str(path)


def profile_of(path):
    """The profile whose folders hold ``path`` ("interactive" for build/interactive, None if none)."""
    rel = relative(path)
    for name, dirs in sorted(PROFILE_DIRS.items(), key=lambda kv: -len(kv[1]["data_dir"])):
        for key in ("data_dir", "results_dir"):
            if rel == dirs[key] or rel.startswith(dirs[key] + "/"):
                return name
    if rel.startswith("build/interactive/"):
        return "interactive"
    return None
