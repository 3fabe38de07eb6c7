"""The README says, per stage, whether the executed copy in results/ ran the notebook's current code."""

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

from helpers.run.readme import executed_copy

NB = "05_a2c_warm_start.ipynb"


def write(folder, cells):
    folder.mkdir(parents=True, exist_ok=True)
    nbformat.write(new_notebook(cells=cells), str(folder / NB))


def test_a_copy_that_ran_the_current_cells_is_current_and_any_changed_cell_is_counted(tmp_path):
    params = new_code_cell("seed = 1", metadata={"tags": ["parameters"]})
    code = [params, new_code_cell("x = 1"), new_code_cell("y = 2")]
    write(tmp_path / "notebooks", [new_markdown_cell("# 05"), *code])
    injected = new_code_cell("seed = 2", metadata={"tags": ["injected-parameters"]})  # papermill's, not the notebook's
    write(tmp_path / "results", [new_markdown_cell("# 05, another text"), params, injected, *code[1:]])
    assert executed_copy(NB, tmp_path / "results", tmp_path / "notebooks") == "current"  # markdown does not count
    write(tmp_path / "results", [params, injected, new_code_cell("x = 10"), code[2]])
    assert executed_copy(NB, tmp_path / "results", tmp_path / "notebooks").startswith(
        "**from an earlier version of the notebook** (1 of its 3 code cells differ)"
    )
    write(tmp_path / "results", [params, injected, code[1]])  # a cell fewer
    assert "(1 of its 3 code cells differ)" in executed_copy(NB, tmp_path / "results", tmp_path / "notebooks")
    write(tmp_path / "results", [params, injected, code[2]])  # the first cell after the parameters missing
    assert "(1 of its 3 code cells differ)" in executed_copy(NB, tmp_path / "results", tmp_path / "notebooks")
    write(tmp_path / "results", [params, injected, code[1], new_code_cell("z = 3"), code[2]])  # a cell more
    assert "(1 of its 3 code cells differ)" in executed_copy(NB, tmp_path / "results", tmp_path / "notebooks")
    assert (
        executed_copy("06_conditional_generators.ipynb", tmp_path / "results", tmp_path / "notebooks")
        == "not produced yet"
    )


def test_a_changed_comment_or_line_break_leaves_the_copy_current(tmp_path):
    params = new_code_cell("seed = 1  # the seed", metadata={"tags": ["parameters"]})
    write(tmp_path / "notebooks", [params, new_code_cell("x = max(1,\n        2)")])
    write(
        tmp_path / "results",
        [
            new_code_cell("seed = 1  # another word for it", metadata={"tags": ["parameters"]}),
            new_code_cell("# a comment the run did not have\nx = max(1, 2)"),
        ],
    )
    assert executed_copy(NB, tmp_path / "results", tmp_path / "notebooks") == "current"
    write(tmp_path / "results", [params, new_code_cell("x = max(1, 3)")])
    assert "(1 of its 2 code cells differ)" in executed_copy(NB, tmp_path / "results", tmp_path / "notebooks")
    write(tmp_path / "notebooks", [params, new_code_cell("%time x = 1")])  # not plain Python: compared as text
    write(tmp_path / "results", [params, new_code_cell("%time  x = 1")])
    assert "(1 of its 2 code cells differ)" in executed_copy(NB, tmp_path / "results", tmp_path / "notebooks")
