"""Check that the tables reshaped after their runs (results/reshaped/NN.json) kept every number.

    .venv/bin/python tests/reshaped_unchanged.py [--base REV]

For each reshaped table it reads the version of ``REV`` (default: the commit before the first reshape,
875a12f) with git, applies the ledger's renames, and prints the rows before and after, the old columns
the new table lacks, and whether every finite number of the old table is still in the new one (as a
multiset: a number that stood twice must stand at least twice). Exit 1 if any number is lost.
"""

import argparse
import io
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from helpers.run.reshape import ledger  # noqa: E402


def numbers(frame):
    values = frame.select_dtypes("number").to_numpy(dtype=float).ravel()
    return Counter(values[np.isfinite(values)].tolist())


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--base", default="875a12f")
    args = parser.parse_args()
    lost_any = False
    for path, entry in sorted(ledger().items()):
        text = subprocess.run(
            ["git", "show", f"{args.base}:{path}"], cwd=ROOT, capture_output=True, text=True, check=True
        ).stdout
        old = pd.read_csv(io.StringIO(text)) if text.strip() else pd.DataFrame()
        new = pd.read_csv(ROOT / path) if (ROOT / path).stat().st_size else pd.DataFrame()
        renamed = old.rename(columns=entry["renamed"])
        gone = [c for c in renamed.columns if c not in new.columns]
        lost = numbers(renamed) - numbers(new)
        lost_any |= bool(lost)
        print(
            f"{path}: rows {len(old)} -> {len(new)}; renamed {len(entry['renamed'])} columns; "
            f"old columns not kept: {gone or 'none'}; numbers lost: {sum(lost.values())}"
        )
    sys.exit(1 if lost_any else 0)


if __name__ == "__main__":
    main()
