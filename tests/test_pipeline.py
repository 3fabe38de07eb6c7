import ast
import sys

import nbformat
import pandas as pd
import pytest
from jupyter_client.kernelspec import KernelSpecManager

from helpers import pipeline, report
from helpers.paths import ROOT


def parameter_names(notebook):
    nb = nbformat.read(str(ROOT / "notebooks" / notebook), as_version=4)
    cells = [c for c in nb.cells if "parameters" in c.metadata.get("tags", [])]
    assert len(cells) == 1, f"{notebook} needs exactly one cell tagged 'parameters'"
    assert nb.cells.index(cells[0]) == 0, f"{notebook}: the parameters cell comes first"
    tree = ast.parse(cells[0].source)
    return {t.id for node in tree.body if isinstance(node, ast.Assign) for t in node.targets}


@pytest.mark.parametrize("notebook", list(pipeline.NOTEBOOKS))
@pytest.mark.parametrize("profile", sorted(pipeline.PROFILE_DIRS))
def test_every_profile_parameter_exists_in_the_notebook(notebook, profile):
    # papermill only warns about unknown parameters; a typo would silently run the defaults
    missing = set(pipeline.parameters(notebook, profile)) - parameter_names(notebook)
    assert not missing, f"{notebook} has no parameters {missing}"


@pytest.mark.parametrize("notebook", list(pipeline.NOTEBOOKS))
def test_notebooks_have_kernel_metadata_and_no_stderr(notebook):
    nb = nbformat.read(str(ROOT / "notebooks" / notebook), as_version=4)
    assert nb.metadata["kernelspec"]["name"] == "python3"
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            assert out.get("name") != "stderr", f"{notebook} stores stderr output"


def test_quick_profile_never_writes_the_committed_artifacts():
    quick = pipeline.PROFILE_DIRS["quick"]
    for key in ("data_dir", "results_dir", "notebook_dir", "readme"):
        assert quick[key].startswith("build/")


def test_kernel_runs_this_interpreter():
    name = pipeline.ensure_kernel()
    spec = KernelSpecManager().get_kernel_spec(name)
    assert spec.argv[0] == sys.executable


def test_report_writes_between_markers_only():
    text = f"intro\n{report.START}\nold\n{report.END}\noutro\n"
    new = report.replace_between_markers(text, "new body")
    assert new == f"intro\n{report.START}\nnew body\n{report.END}\noutro\n"
    with pytest.raises(ValueError, match="markers"):
        report.replace_between_markers("no markers", "x")


def test_frame_markdown_flattens_two_level_columns():
    frame = pd.concat({"ours": pd.DataFrame({"a": [0.5]}), "theirs": pd.DataFrame({"a": [1.0]})}, axis=1)
    md = report.frame_markdown(frame)
    assert md.splitlines()[0] == "| | ours / a | theirs / a |"
    assert md.splitlines()[2] == "| 0 | 0.50 | 1.00 |"


def test_frame_markdown_prints_counts_as_integers():
    frame = pd.DataFrame({"a": [100.0, 0.25]}, index=["count", "mean"])
    assert report.frame_markdown(frame).splitlines()[2:] == ["| count | 100 |", "| mean | 0.25 |"]


def test_missing_results_are_reported_not_invented(tmp_path):
    text = report.results_markdown(tmp_path)
    assert "not produced yet" in text and "|" not in text.split("not produced yet")[0]
