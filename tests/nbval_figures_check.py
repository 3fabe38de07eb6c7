"""After `make quick-pipeline`: every figure of the committed nbval references is present in the
freshly executed quick-profile notebooks (nbval's comparison leaves images out).

Run by `make nbval` beside tests/nbval_compare.py, whose ``--executed-notebooks`` names the executed
notebooks' folder; not part of the unit tests.
"""

from pathlib import Path

import nbformat
import pytest

from helpers.run.stages import NOTEBOOKS
from tests.nbval_cpu import reference_dir

REFERENCE = reference_dir()  # this machine's kind of CPU's references
IMAGE_TYPES = ("image/png", "image/svg+xml", "image/jpeg")


def figures(nb):
    """(cell source, number of image outputs) of every code cell."""
    return [
        (c.source, sum(1 for o in c.get("outputs", []) for k in o.get("data", {}) if k in IMAGE_TYPES))
        for c in nb.cells
        if c.cell_type == "code"
    ]


@pytest.mark.parametrize("notebook", list(NOTEBOOKS))
def test_every_reference_figure_is_drawn(notebook, request):
    executed = Path(request.config.getoption("executed_notebooks"), notebook)
    assert executed.exists(), f"{executed} is missing: run `make quick-pipeline` first"
    ref = figures(nbformat.read(str(REFERENCE / notebook), as_version=4))
    new = figures(nbformat.read(str(executed), as_version=4))
    assert [s for s, _ in ref] == [s for s, _ in new], (
        f"{notebook}: the reference's cells differ from the notebook's; refresh it with `make refresh-references`"
    )
    missing = [(i, want, got) for i, ((_, want), (_, got)) in enumerate(zip(ref, new)) if got < want]
    assert not missing, f"{notebook}: code cells (index, figures expected, drawn) lack figures: {missing}"
    assert sum(n for _, n in new) > 0
