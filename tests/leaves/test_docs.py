"""History lives in docs/decisions.md: code, notebooks and tests name no issue by its number, and the
decisions file is a list of dated entries, oldest first, that every pointer to it finds."""

import datetime
import json
import re

from helpers.paths import ROOT

DECISIONS = ROOT / "docs" / "decisions.md"
ISSUE = re.compile(r"\bissues? #?\d", re.IGNORECASE)  # "issue" or "issues", then a number
HEADING = re.compile(r"^## (\d{4}-\d{2}-\d{2}) · \S", re.MULTILINE)
POINTER = re.compile(r"docs/decisions\.md, (\d{4}-\d{2}-\d{2})")


def searched_files():
    for pattern in (
        "helpers/**/*.py",
        "notebooks/*.ipynb",
        "tests/**/*.py",
        "tests/**/*.ipynb",
        "tests/**/*.cfg",
        "tests/**/*.md",
    ):
        yield from sorted(ROOT.glob(pattern))


def cell_text(cell):
    """A notebook cell's source and the text of its outputs."""
    outputs = json.dumps(cell.get("outputs", []), ensure_ascii=False)
    return "".join(cell["source"]) + "\n" + outputs.replace("\\n", "\n")


def texts(path):
    """(where, text) of each part of ``path`` that is searched: a notebook's cells one by one, any other
    file whole."""
    if path.suffix != ".ipynb":
        yield str(path.relative_to(ROOT)), path.read_text()
        return
    for i, cell in enumerate(json.loads(path.read_text())["cells"]):
        yield f"{path.relative_to(ROOT)} cell {i}", cell_text(cell)


def references(text):
    return [line.strip()[:120] for line in text.splitlines() if ISSUE.search(line)]


def test_no_issue_number_in_code_notebooks_or_tests():
    found = [
        f"{where}: {line}" for path in searched_files() for where, text in texts(path) for line in references(text)
    ]
    assert not found, "say what an issue number means, or point to its dated entry in docs/decisions.md:\n" + "\n".join(
        found
    )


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
    pointers = {
        (where, date) for path in searched_files() for where, text in texts(path) for date in POINTER.findall(text)
    }
    assert pointers, "no code, notebook or test points to docs/decisions.md"
    missing = sorted(f"{where}: {date}" for where, date in pointers if date not in dates)
    assert not missing, "these point to a date with no entry in docs/decisions.md:\n" + "\n".join(missing)
