"""What the ``*_unchanged.py`` refactoring checks share: a new table compared with an old one, column by column."""

import io

import pandas as pd


def first_difference(old, new):
    """The first column of ``old`` (a table read back from CSV) that ``new`` lacks or changes, after
    ``new`` makes the same round trip through CSV; None when every old column is equal (new columns allowed)."""
    new = pd.read_csv(io.StringIO(new.to_csv(index=False)))
    return next((c for c in old.columns if c not in new or not old[c].equals(new[c])), None), new
