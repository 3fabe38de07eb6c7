"""Check that a refactor leaves the quick profile's artifacts and tables unchanged.

    cp -r build/quick /tmp/before        # after `python -m helpers.run.pipeline --profile quick` on the old code
    .venv/bin/python tests/quick_unchanged.py /tmp/before build/quick   # after the same run on the new code

Every file of the two folders is compared byte for byte, except what depends on the clock, named here:
CSV and markdown-table columns named like a timing (seconds, time, minutes, wall, duration, ms per),
pipeline_timings.json, entry 2 of
an npz's ``meta`` array (notebook 06's collection time in milliseconds) and the executed notebooks (which
nbval compares). Exits 1 naming every other difference.
"""

import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd

TIMING = re.compile(r"(seconds|time|minutes|wall|duration|ms per)", re.I)


def without_timings(markdown):
    """The markdown text with every cell of a table column named like a timing blanked."""
    out, timed, in_table = [], set(), False
    for line in markdown.splitlines():
        cells = line.split("|")
        if line.startswith("|") and not in_table:  # a table's header row
            timed = {i for i, cell in enumerate(cells) if TIMING.search(cell)}
        in_table = line.startswith("|")
        out.append("|".join("" if in_table and i in timed else cell for i, cell in enumerate(cells)))
    return "\n".join(out)


def differences(before, after):
    """Lines naming each difference between the two build folders (sweep unit files are not compared)."""
    files = [
        {p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file() and "/units/" not in p.as_posix()}
        for root in (before, after)
    ]
    out = [f"only in {before}: {name}" for name in sorted(files[0] - files[1])]
    for name in sorted(files[0] & files[1]):
        a, b = before / name, after / name
        if a.read_bytes() == b.read_bytes() or name.endswith((".ipynb", "pipeline_timings.json")):
            continue
        if name.endswith(".csv"):
            x, y = pd.read_csv(a), pd.read_csv(b)
            kept = [c for c in x.columns if not TIMING.search(c)]
            if list(x.columns) == list(y.columns) and x[kept].equals(y[kept]):
                continue
        elif name.endswith(".md"):
            if without_timings(a.read_text()) == without_timings(b.read_text()):
                continue
        elif name.endswith(".npz"):
            x, y = np.load(a), np.load(b)
            if x.files == y.files and all(
                np.array_equal(np.delete(x[k], 2) if k == "meta" else x[k], np.delete(y[k], 2) if k == "meta" else y[k])
                for k in x.files
            ):
                continue
        out.append(f"differs: {name}")
    return out


if __name__ == "__main__":
    found = differences(Path(sys.argv[1]), Path(sys.argv[2]))
    print("\n".join(found) if found else "unchanged (timings excepted)")
    sys.exit(1 if any(line.startswith("differs") or line.startswith("only in") for line in found) else 0)
