"""The committed nbval references (executed quick-profile notebooks, one set per kind of CPU: tests/nbval_cpu.py):
every set up to date with the notebooks, complete and portable; this machine's set able to catch a changed result."""

import json
import re
import shutil
import subprocess
import sys

import nbformat
import papermill
import pytest

from helpers.paths import ROOT
from helpers.run import execute, pipeline, stages
from tests.nbval_cpu import all_dirs, reference_dir

REFERENCE = reference_dir()  # this machine's set
SETS = all_dirs()
SANITIZE = ROOT / "tests" / "nbval_sanitize.cfg"
NOTEBOOKS = list(stages.NOTEBOOKS)


def reference(notebook, folder=REFERENCE):
    return nbformat.read(str(folder / notebook), as_version=4)


def own_cells(nb):
    return [(c.cell_type, c.source) for c in nb.cells if "injected-parameters" not in c.metadata.get("tags", [])]


def code_cells(nb):
    return [c for c in nb.cells if c.cell_type == "code"]


def output_text(cell):
    return "".join(o.get("text", "") for o in cell.outputs)


def injected(nb):
    cells = [c for c in nb.cells if "injected-parameters" in c.metadata.get("tags", [])]
    assert len(cells) == 1
    return cells[0]


@pytest.mark.parametrize("folder", SETS, ids=lambda p: p.name)
def test_there_is_one_reference_per_stage_in_every_set(folder):
    assert sorted(p.name for p in folder.glob("*.ipynb")) == sorted(NOTEBOOKS)


@pytest.mark.parametrize("folder", SETS, ids=lambda p: p.name)
@pytest.mark.parametrize("notebook", NOTEBOOKS)
def test_reference_matches_the_notebook_and_the_quick_profile(notebook, folder):
    nb = reference(notebook, folder)
    current = nbformat.read(str(ROOT / "notebooks" / notebook), as_version=4)
    assert own_cells(nb) == own_cells(current), (
        f"{folder.relative_to(ROOT)}/{notebook} is stale: run `make refresh-references` on a machine of its CPU "
        "kind (tests/nbval_cpu.py), or delete that set if none is at hand; review and commit"
    )
    assert nb.metadata["papermill"]["parameters"] == pipeline.parameters(notebook, "quick")


@pytest.mark.parametrize("folder", SETS, ids=lambda p: p.name)
@pytest.mark.parametrize("notebook", NOTEBOOKS)
def test_reference_is_complete_portable_and_has_figures(notebook, folder):
    nb = reference(notebook, folder)
    assert execute.unfinished_cells(nb) == [], "every cell of a reference ran"
    text = json.dumps(nb)
    for machine_path in (str(ROOT), "/tmp/", "/home/", "PosixPath('/"):  # the last: a printed absolute path anywhere
        assert machine_path not in text, f"{notebook} carries the machine path {machine_path}"
    assert not [o for c in nb.cells for o in c.get("outputs", []) if o.get("name") == "stderr"]
    assert any("image/png" in o.get("data", {}) for c in nb.cells for o in c.get("outputs", []))


def compare(references, executed):
    """`make nbval`'s comparison (tests/nbval_compare.py) of the notebooks in ``references`` with those in
    ``executed``, in a subprocess."""
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-p",
            "tests.nbval_compare",
            "-p",
            "no:cacheprovider",
            "--nbval-sanitize-with",
            str(SANITIZE),
            "--executed-notebooks",
            str(executed),
            "-q",
            "-rf",
            str(references),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.mark.slow  # a subprocess
def test_the_comparison_passes_the_same_outputs_and_names_the_cell_of_a_changed_number_or_source(tmp_path):
    references, executed = tmp_path / "references", tmp_path / "executed"
    references.mkdir(), executed.mkdir()
    nb = reference("01_data_collection.ipynb")
    changed_number, changed_source = nbformat.from_dict(nb), nbformat.from_dict(nb)
    cell = next(i for i, c in enumerate(code_cells(nb)) if "candidate tasks solved by Q-learning" in output_text(c))
    (out,) = [o for o in code_cells(changed_number)[cell].outputs if "Q-learning:" in o.get("text", "")]
    out.text = re.sub(r"(?<=Q-learning: )\d+\.\d", lambda m: f"{float(m[0]) + 0.1:.1f}", out.text)
    code_cells(changed_source)[cell].source += "\n"
    for name, executed_nb in (("same", nb), ("number", changed_number), ("source", changed_source)):
        shutil.copy(REFERENCE / "01_data_collection.ipynb", references / f"{name}.ipynb")
        nbformat.write(executed_nb, str(executed / f"{name}.ipynb"))
    result = compare(references, executed)
    failed = re.findall(r"^FAILED (?:\S+/)?(\w+\.ipynb::Cell \d+) - ", result.stdout, re.M)
    assert failed == [f"number.ipynb::Cell {cell}", f"source.ipynb::Cell {cell}"], result.stdout[-3000:]
    assert "Cell outputs differ" in result.stdout and "is not the reference's" in result.stdout
    assert f"2 failed, {3 * len(code_cells(nb)) - 2} passed" in result.stdout


@pytest.mark.slow  # papermill, then a subprocess
def test_a_changed_seed_fails_the_regression_check(tmp_path, monkeypatch):
    # the quick pipeline's own run against the references (`make nbval`) is the positive control
    notebook = "01_data_collection.ipynb"
    executed = tmp_path / "executed"
    executed.mkdir()
    nb = reference(notebook)
    monkeypatch.delenv("MPLBACKEND", raising=False)  # as the pipeline's kernel draws figures
    papermill.execute_notebook(
        str(REFERENCE / notebook),
        str(executed / notebook),
        parameters={**nb.metadata["papermill"]["parameters"], "data_dir": f"{tmp_path}/data", "seed": 2019},
        kernel_name=execute.ensure_kernel(),
        cwd=str(tmp_path),
        progress_bar=False,
    )
    assert (tmp_path / "data" / "tasks.npz").exists()  # wrote nothing into the repository
    run = nbformat.read(str(executed / notebook), as_version=4)
    injected(run).source = injected(nb).source  # other parameters on purpose: compare the outputs that follow
    nbformat.write(run, str(executed / notebook))
    result = compare(REFERENCE / notebook, executed)
    assert result.returncode != 0, "a different seed must change the compared outputs"
    assert "Cell outputs differ" in result.stdout, result.stdout[-3000:]
    assert "is not the reference's" not in result.stdout


def test_a_machine_compares_with_its_own_cpu_kinds_set_else_with_the_default_one():
    from tests import nbval_cpu

    kinds = [p.name for p in SETS[1:]]
    assert all(nbval_cpu.reference_dir(kind) == nbval_cpu.OTHERS / kind for kind in kinds)
    assert nbval_cpu.reference_dir("GenuineIntel-6-999") == nbval_cpu.DEFAULT  # a kind with no set of its own
    assert nbval_cpu.own_dir("GenuineIntel-6-999") == nbval_cpu.OTHERS / "GenuineIntel-6-999"  # refreshing makes it
    assert nbval_cpu.own_dir(nbval_cpu.default_kind()) == nbval_cpu.DEFAULT
