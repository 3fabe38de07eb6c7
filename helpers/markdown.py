"""Tables as GitHub markdown, and a notebook's closing statement written beside its tables.

A leaf: it knows no experiment. :func:`claim` renders one sentence from one comparison record
(``helpers.comparison``), so a findings cell selects rows and writes no number by hand.
Each notebook's last cell (tagged ``findings``) computes its
statement from its own saved tables and calls :func:`write_findings`; the README only
assembles those files (``helpers.run.readme``).
"""

from pathlib import Path

import pandas as pd

from helpers.artifacts import atomic_path
from helpers.comparison import RECORD, bound, decisive_p, level_verdict
from helpers.stats import p_text

COUNT_ROWS = ("count", "observations", "runs without a win")  # rows of counts, printed as integers


def frame_markdown(frame, floatfmt=".2f"):
    """A DataFrame as a GitHub markdown table (flattening two-level columns)."""
    frame = frame.copy()
    if frame.columns.nlevels > 1:
        frame.columns = [" / ".join(str(c) for c in col) for col in frame.columns]
    header = "| | " + " | ".join(str(c) for c in frame.columns) + " |"
    rule = "|---" * (len(frame.columns) + 1) + "|"

    def cell(v, count):
        if isinstance(v, float) and count and v.is_integer():
            return str(int(v))
        return format(v, floatfmt) if isinstance(v, float) else str(v)

    rows = [
        "| " + str(idx) + " | " + " | ".join(cell(v, idx in COUNT_ROWS) for v in row) + " |"
        for idx, row in frame.iterrows()
    ]
    return "\n".join([header, rule, *rows])


def findings_paths(results_dir, notebook):
    """(statement, tables) files of ``notebook`` ("05_a2c_warm_start.ipynb") in ``results_dir``."""
    stem = Path(notebook).stem.split("_")[0]
    return Path(results_dir) / f"{stem}_findings.md", Path(results_dir) / f"{stem}_tables.md"


def claims_path(results_dir, notebook):
    """The comparison records a findings cell computed from the saved tables (``NN_claims.csv``)."""
    return Path(results_dir) / f"{Path(notebook).stem.split('_')[0]}_claims.csv"


def write_findings(results_dir, notebook, statement, tables=(), claims=None):
    """Write ``notebook``'s closing statement (a list of markdown bullets, each a computed sentence)
    to ``results_dir/NN_findings.md`` and its ``tables`` ((title, markdown table) pairs) to
    ``results_dir/NN_tables.md``, atomically; print the statement and return the two paths.
    ``claims``: the comparison records the cell computed itself (not read from a saved table), written to
    ``NN_claims.csv`` so that the README's front page can name them by key."""
    if not statement or not all(isinstance(s, str) and s.strip() for s in statement):
        raise ValueError(f"{notebook}: the statement must be a non-empty list of non-empty sentences")
    findings, table_file = findings_paths(results_dir, notebook)
    source = f"<!-- written by notebooks/{notebook} (its cell tagged findings), from its saved tables -->\n"
    body = "\n".join(f"- {s.strip()}" for s in statement) + "\n"
    with atomic_path(findings) as tmp:
        tmp.write_text(source + body)
    parts = [source.rstrip(), f"# Tables of notebooks/{notebook}"]
    parts += [f"## {title}\n\n{table}" for title, table in tables]
    with atomic_path(table_file) as tmp:
        tmp.write_text("\n\n".join(parts) + "\n")
    if claims is not None:
        with atomic_path(claims_path(results_dir, notebook)) as tmp:
            claims.to_csv(tmp, index=False)
    print(body, end="")
    return findings, table_file


PHRASES = {
    "higher": "{arm} higher",
    "lower": "{arm} lower",
    "identical": "identical on every map",
    "untested": "not tested",
}


def number(value, scale=1.0, digits=".3g", sign=False):
    """``value * scale`` printed with ``digits`` (a format spec), "+" first when ``sign``."""
    return format(value * scale, ("+" if sign else "") + digits)


def claim(row, what=None, scale=1.0, digits=".3g", unit=""):
    """One sentence from one comparison record (a row of ``helpers.comparison.holm``), in a fixed order:
    what is compared, the two means, the difference with its interval, the maps, the test's (Holm) p, the
    verdict. ``scale`` and ``unit`` print rates as points (``scale=100, unit=" points"``, means in %)."""
    diff = lambda v: number(v, scale, digits, sign=True)  # noqa: E731
    interval = "" if pd.isna(row["low"]) else f" [{diff(row['low'])}, {diff(row['high'])}]"
    which = "p" if pd.isna(row["Holm p"]) else "Holm p"
    phrase = (
        _ruled_out(row, scale, digits, unit)
        if row["verdict"] == "undetected"
        else PHRASES[row["verdict"]].format(arm=row["arm"])
    )
    return (
        f"{_head(row, what, scale, digits, unit)}: {diff(row['estimate'])}{unit}{interval} on {row['maps']} maps "
        f"({row['endpoint']}, {row['test']}, {which} {shown_p(row, relation=True)}): {phrase}."
    )


def _head(row, what, scale, digits, unit):
    """A claim's head: what is compared (default: outcome, arm against baseline), then the two means."""
    mean = lambda v: number(v, scale, digits) + ("%" if unit == " points" else "")  # noqa: E731
    head = what or f"{row['outcome']}, {row['arm']} against {row['baseline']}"
    return head + (
        "" if pd.isna(row["arm mean"]) else f" ({mean(row['arm mean'])} against {mean(row['baseline mean'])})"
    )


def _ruled_out(row, scale, digits, unit):
    return f"no difference beyond ±{number(bound(row), scale, digits)}{unit} detectable on {row['maps']} maps"


def shown_p(row, relation=False):
    """The p a verdict reads (:func:`helpers.comparison.decisive_p`) as a sentence prints it, "≤" at its floor."""
    floor = None if pd.isna(row["p floor"]) else row["p floor"]
    return p_text(decisive_p(row), raw=row["p"], floor=floor, relation=relation)


def subject(row):
    """What a record compares, as the head of a sentence: its outcome, its group keys (the columns before
    the record's, e.g. setting) and its arm against its baseline."""
    keys = ", ".join(
        f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}" for k, v in row.items() if k not in RECORD and pd.notna(v)
    )
    head = f"{row['outcome']}{f' ({keys})' if keys else ''}, {row['arm']} against {row['baseline']}"
    return head[:1].upper() + head[1:]


RECORD_SHOWN = ["arm", "baseline", "arm mean", "baseline mean", "estimate", "low", "high", "p", "Holm p", "verdict"]


def record_markdown(table, outcomes=None, digits=".4g"):
    """Comparison records as a markdown table, one row per record of ``outcomes`` (default: every one):
    its outcome, group keys, arm and baseline, the means, the estimate with its interval, p, Holm p and
    verdict; a field the record has not (a log-rank test's interval, an interval's p) is left empty."""
    rows = table if outcomes is None else table[table.outcome.isin(outcomes)]
    shown = rows.set_index("outcome")[[c for c in rows.columns if c not in RECORD] + RECORD_SHOWN]
    return frame_markdown(shown.astype(object).where(shown.notna(), ""), digits)


def tally(rows):
    """The verdict words of comparison rows counted, most frequent first: "15 lower, 6 undetected, 1 higher"."""
    return ", ".join(f"{n} {word}" for word, n in rows["verdict"].value_counts().items()) or "no comparison"


def record_table(rows, keys, scale=1.0, digits=".3g"):
    """Comparison records (rows of ``helpers.comparison.holm``) as a markdown table: the columns ``keys``, then the
    difference with its interval, the maps, the test's (Holm) p and the verdict."""
    signed = lambda v: number(v, scale, digits, sign=True)  # noqa: E731
    p = [shown_p(r) for _, r in rows.iterrows()]
    shown = rows[list(keys)].assign(
        **{
            "difference [95% interval]": [
                f"{signed(r['estimate'])} [{signed(r['low'])}, {signed(r['high'])}]" for _, r in rows.iterrows()
            ],
            "maps": rows["maps"],
            "(Holm) p": p,
            "verdict": rows["verdict"],
        }
    )
    return frame_markdown(shown.set_index(keys[0]))


def interval_claim(row, what=None, scale=1.0, digits=".3g", unit="", sign=True, target=None):
    """One sentence from a record with an interval and no test (test "none": a median cost, a ratio), in
    :func:`claim`'s order: where the interval lies ("{arm} higher/lower (interval only)") or, when it holds 0,
    what it rules out; with ``target``, the level verdict instead (:func:`helpers.comparison.level_verdict`:
    the interval at or above ``target`` is "met"). ``sign``: print the estimate with its sign (not for a ratio)."""
    diff = lambda v: number(v, scale, digits, sign=sign)  # noqa: E731
    side = "higher" if row["low"] > 0 else "lower" if row["high"] < 0 else None
    phrase = (
        f"target {number(target, scale, digits)}{unit} or more: {level_verdict(row['low'], row['high'], target)}"
        if target is not None
        else f"{row['arm']} {side} (interval only)"
        if side
        else _ruled_out(row, scale, digits, unit)
    )
    return (
        f"{_head(row, what, scale, digits, unit)}: {diff(row['estimate'])}{unit} [{diff(row['low'])}, "
        f"{diff(row['high'])}] on {row['maps']} maps ({row['endpoint']}, no test): {phrase}."
    )
