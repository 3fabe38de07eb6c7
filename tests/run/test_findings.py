"""Nothing stale that looks fresh: each committed results/NN_findings.md and NN_tables.md is exactly what
its notebook's findings cell computes now from the committed tables."""

import shutil

import pytest

from helpers.markdown import claims_path, findings_paths
from helpers.paths import ROOT
from helpers.run import findings
from helpers.run.stages import NOTEBOOK_DIR, NOTEBOOKS, tagged_source


@pytest.mark.slow  # recomputes every notebook's findings
@pytest.mark.parametrize("notebook", NOTEBOOKS)
def test_committed_findings_are_what_the_notebook_computes_from_the_committed_tables(notebook, tmp_path):
    committed = findings_paths(ROOT / "results", notebook)
    if not all(p.exists() for p in committed):
        pytest.skip(f"results/ holds no findings of {notebook} yet (make reproduce writes them)")
    results = tmp_path / "results"
    shutil.copytree(
        ROOT / "results",
        results,
        ignore=shutil.ignore_patterns("*.ipynb", "*_findings.md", "*_tables.md", "*_claims.csv", "figures"),
    )
    findings.recompute(notebook, "paper", results_dir=str(results))
    made = [*findings_paths(results, notebook), claims_path(results, notebook)]
    for new in [p for p in made if p.exists()]:
        old = ROOT / "results" / new.name
        assert old.exists(), f"results/{old.name} is missing: the findings cell writes it (helpers.run.findings)"
        assert new.read_text() == old.read_text(), (
            f"results/{old.name} is stale: rerun .venv/bin/python -m helpers.run.findings --only {notebook[:2]}, "
            f"then .venv/bin/python -m helpers.run.readme, and commit both"
        )
    for figure in sorted((results / "figures").glob("*.png")):  # bytes may differ across machines: only their presence
        assert (ROOT / "results" / "figures" / figure.name).exists(), f"results/figures/{figure.name} is missing"


DISSERTATION_AND_BEYOND = [nb for nb in NOTEBOOKS if nb < "10"]  # the nine notebooks the 300-line budget was set on


def test_findings_cells_are_short():
    """A findings cell selects rows and renders them (helpers.markdown): at most 40 lines each, 300 in all of
    notebooks 01-09 (a later notebook brings at most its own 40)."""
    lines = {nb: len(tagged_source(NOTEBOOK_DIR / nb, "findings").splitlines()) for nb in NOTEBOOKS}
    first_nine = sum(lines[nb] for nb in DISSERTATION_AND_BEYOND)
    assert max(lines.values()) <= 40 and first_nine <= 300, f"findings cells' lines: {lines}"
