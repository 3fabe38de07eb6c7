"""History lives in docs/decisions.md: code, notebooks and tests name no issue by its number, and the
decisions file is a list of dated entries, oldest first, that every pointer to it finds."""
import datetime
import json
import re

from helpers.paths import ROOT

DECISIONS = ROOT / "docs" / "decisions.md"
ISSUE = re.compile(r"\bissues? #?\d", re.IGNORECASE)   # "issue" or "issues", then a number
HEADING = re.compile(r"^## (\d{4}-\d{2}-\d{2}) · \S", re.MULTILINE)
POINTER = re.compile(r"docs/decisions\.md, (\d{4}-\d{2}-\d{2})")
# notebooks whose findings cell (tagged "findings"; edited only with that cell's owner) still names an
# issue: each is allowed there, and only there, until its cell is rewritten, then it must leave this set
FINDINGS_PENDING = {"06_conditional_generators.ipynb"}


def searched_files():
    for pattern in ("helpers/**/*.py", "notebooks/*.ipynb", "tests/**/*.py", "tests/**/*.ipynb", "tests/**/*.cfg",
                    "tests/**/*.md"):
        yield from sorted(ROOT.glob(pattern))


def cell_text(cell):
    """A notebook cell's source and the text of its outputs."""
    outputs = json.dumps(cell.get("outputs", []), ensure_ascii=False)
    return "".join(cell["source"]) + "\n" + outputs.replace("\\n", "\n")


def texts(path):
    """(where, text) of each part of ``path`` that is searched: a notebook's cells one by one, with the
    findings cells of FINDINGS_PENDING apart (``where`` ends in "findings"), any other file whole."""
    if path.suffix != ".ipynb":
        yield str(path.relative_to(ROOT)), path.read_text()
        return
    for i, cell in enumerate(json.loads(path.read_text())["cells"]):
        pending = path.name in FINDINGS_PENDING and "findings" in cell.get("metadata", {}).get("tags", [])
        yield f"{path.relative_to(ROOT)} cell {i}{' findings' if pending else ''}", cell_text(cell)


def references(text):
    return [line.strip()[:120] for line in text.splitlines() if ISSUE.search(line)]


def test_no_issue_number_in_code_notebooks_or_tests():
    found = [f"{where}: {line}" for path in searched_files() for where, text in texts(path)
             if not where.endswith("findings") for line in references(text)]
    assert not found, ("say what an issue number means, or point to its dated entry in docs/decisions.md:\n"
                       + "\n".join(found))


def test_the_findings_cells_allowed_to_name_an_issue_still_do():
    cells = {where: text for path in searched_files() for where, text in texts(path) if where.endswith("findings")}
    for notebook in FINDINGS_PENDING:
        mine = [where for where in cells if notebook in where]
        assert mine, f"{notebook} has no findings cell"
        for where in mine:
            assert references(cells[where]), f"{where} names no issue any more: remove {notebook} from FINDINGS_PENDING"


def dated_headings():
    return HEADING.findall(DECISIONS.read_text())


def test_decisions_are_dated_entries_oldest_first():
    dates = dated_headings()
    assert len(dates) >= 10, "docs/decisions.md: entries start with '## YYYY-MM-DD · what was decided'"
    for date in dates:
        datetime.date.fromisoformat(date)
    assert dates == sorted(dates), "docs/decisions.md lists its entries oldest first"


def test_every_pointer_to_the_decisions_names_a_dated_entry():
    dates = set(dated_headings())
    pointers = {(where, date) for path in searched_files() for where, text in texts(path)
                for date in POINTER.findall(text)}
    assert pointers, "no code, notebook or test points to docs/decisions.md"
    missing = sorted(f"{where}: {date}" for where, date in pointers if date not in dates)
    assert not missing, "these point to a date with no entry in docs/decisions.md:\n" + "\n".join(missing)
