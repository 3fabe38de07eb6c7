"""nbval's output comparison, without a second execution: every code cell of a committed reference
(this machine's kind of CPU's set, tests/nbval_cpu.py) against the same cell of the notebook the quick pipeline executed
(build/quick/notebooks/). nbval's own code collects the cells (its NBVAL_* comments and tags), sanitizes
(--nbval-sanitize-with), compares and reports a difference; only where the new outputs come from differs:
the pipeline's executed notebook instead of a kernel nbval starts. A failure names the cell
(``tests/nbval_reference/05_a2c_warm_start.ipynb::Cell 12``).

A pytest plugin, run by the Makefile (`make nbval`) after `make quick-pipeline`::

    python -m pytest -p tests.nbval_compare --nbval-sanitize-with tests/nbval_sanitize.cfg tests/nbval_reference

(``--executed-notebooks DIR``: the executed notebooks are in DIR instead of build/quick/notebooks/).
"""

from pathlib import Path

import nbformat
import pytest
from nbval.plugin import IPyNbCell, IPyNbFile, coalesce_streams

from helpers.paths import PROFILE_DIRS, repo_path

EXECUTED = repo_path(PROFILE_DIRS["quick"]["notebook_dir"])


def pytest_addoption(parser):
    parser.addoption("--executed-notebooks", default=str(EXECUTED), help="the folder of the executed notebooks")


def pytest_collect_file(file_path, parent):
    if file_path.suffix == ".ipynb" and not (parent.config.option.nbval or parent.config.option.nbval_lax):
        return ReferenceFile.from_parent(parent, path=file_path)


class ReferenceFile(IPyNbFile):
    """A reference notebook; its executed twin is the notebook of the same name in ``--executed-notebooks``."""

    def collect(self):
        """nbval's items (one per code cell, with its options), each re-made as a :class:`ReferenceCell`."""
        for item in super().collect():
            yield ReferenceCell.from_parent(
                self, name=item.name, cell_num=item.cell_num, cell=item.cell, options=item.options
            )

    def setup(self):
        """nbval's sanitizers, and the executed notebook's code cells (no kernel)."""
        self.setup_sanitize_files()
        executed = Path(self.config.getoption("executed_notebooks"), self.path.name)
        if not executed.exists():
            raise FileNotFoundError(f"{executed} is missing: run `make quick-pipeline` first")
        self.executed = [c for c in nbformat.read(str(executed), as_version=4).cells if c.cell_type == "code"]

    def teardown(self):
        pass


class ReferenceCell(IPyNbCell):
    def runtest(self):
        """nbval's checks of one cell (IPyNbCell.runtest after its kernel has answered), on the outputs the
        pipeline's execution stored."""
        if self.options["skip"]:
            pytest.skip()
        executed = self.parent.executed
        if self.cell_num >= len(executed) or executed[self.cell_num].source != self.cell.source:
            self.raise_cell_error(
                "the executed notebook's cell is not the reference's: refresh the references with "
                "`make refresh-references`"
            )
        outs = coalesce_streams(executed[self.cell_num].outputs)  # as nbval coalesces what its kernel sent
        unrun = self.cell.execution_count is None
        if unrun and self.cell.outputs:
            self.raise_cell_error("Unrun reference cell has outputs")
        if self.options["check"] and not unrun and not self.compare_outputs(outs, coalesce_streams(self.cell.outputs)):
            self.raise_cell_error("Cell outputs differ", "\n".join(self.comparison_traceback))
