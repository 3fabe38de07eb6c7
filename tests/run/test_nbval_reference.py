"""The committed nbval references (tests/nbval_reference/, executed quick-profile notebooks):
up to date with the notebooks, complete, portable, and able to catch a changed result."""

import json
import os
import shutil
import subprocess
import sys

import nbformat
import pytest

from helpers.paths import ROOT
from helpers.run import execute, pipeline, stages

REFERENCE = ROOT / "tests" / "nbval_reference"
SANITIZE = ROOT / "tests" / "nbval_sanitize.cfg"
NOTEBOOKS = list(stages.NOTEBOOKS)
# the kernel as `make nbval` starts it: tests/conftest.py's Agg backend would hide every figure
KERNEL_ENV = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}


def reference(notebook):
    return nbformat.read(str(REFERENCE / notebook), as_version=4)


def own_cells(nb):
    return [(c.cell_type, c.source) for c in nb.cells if "injected-parameters" not in c.metadata.get("tags", [])]


def injected(nb):
    cells = [c for c in nb.cells if "injected-parameters" in c.metadata.get("tags", [])]
    assert len(cells) == 1
    return cells[0]


def test_there_is_one_reference_per_stage():
    assert sorted(p.name for p in REFERENCE.glob("*.ipynb")) == sorted(NOTEBOOKS)


@pytest.mark.parametrize("notebook", NOTEBOOKS)
def test_reference_matches_the_notebook_and_the_quick_profile(notebook):
    nb = reference(notebook)
    current = nbformat.read(str(ROOT / "notebooks" / notebook), as_version=4)
    assert own_cells(nb) == own_cells(current), (
        f"tests/nbval_reference/{notebook} is stale: run `make refresh-references`, review and commit"
    )
    assert nb.metadata["papermill"]["parameters"] == pipeline.parameters(notebook, "quick")


@pytest.mark.parametrize("notebook", NOTEBOOKS)
def test_reference_is_complete_portable_and_has_figures(notebook):
    nb = reference(notebook)
    assert execute.unfinished_cells(nb) == [], "every cell of a reference ran"
    text = json.dumps(nb)
    for machine_path in (str(ROOT), "/tmp/", "/home/", "PosixPath('/"):  # the last: a printed absolute path anywhere
        assert machine_path not in text, f"{notebook} carries the machine path {machine_path}"
    assert not [o for c in nb.cells for o in c.get("outputs", []) if o.get("name") == "stderr"]
    assert any("image/png" in o.get("data", {}) for c in nb.cells for o in c.get("outputs", []))


def nbval(path):
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "--nbval",
            "--nbval-current-env",
            "-p",
            "no:cacheprovider",
            "--nbval-sanitize-with",
            str(SANITIZE),
            "-q",
            str(path),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        env=KERNEL_ENV,
    )


@pytest.mark.slow  # nbval in a subprocess
def test_a_changed_seed_fails_the_regression_check(tmp_path):
    # `make nbval` is the positive control: the unchanged references pass it
    notebook = "01_data_collection.ipynb"
    copy = tmp_path / notebook
    shutil.copy(REFERENCE / notebook, copy)
    nb = nbformat.read(str(copy), as_version=4)
    injected(nb).source += f'\ndata_dir = "{tmp_path}/data"\nseed = 2019'  # write nothing into the repository
    nbformat.write(nb, str(copy))
    changed = nbval(copy)
    assert changed.returncode != 0, "a different seed must change the compared outputs"
    assert "Cell outputs differ" in changed.stdout, changed.stdout[-3000:]
    assert "caused an exception" not in changed.stdout, "the cells ran; only their outputs differ"
    assert (tmp_path / "data" / "tasks.npz").exists()
