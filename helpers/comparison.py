"""One comparison record: arm against baseline over independent units (maps), as every table of
comparisons in ``results/`` holds it.

The data shape (rliable's lesson: one shape, one entry point, the statistic as an argument):

* **per-map outcomes**: one row per (map, arm), a column ``map``, a column ``arm`` and one column
  per outcome (solved share, restricted mean episodes, ...), optionally ``runs`` (the map's run count).
  Runs pair across arms through shared seeds, so the difference is taken per map;
* :func:`compare` turns two arms of it into one record (:data:`RECORD`): the statistic (the mean by
  default) of the per-map differences, its map-bootstrap interval and a paired test;
* :func:`holm` adjusts the p values within each named family and writes the verdict, a word computed
  from the interval and the Holm p (:func:`verdict`), never parsed from text.

A row may carry group columns before the record's (``setting``, ``source``, ...): they name the test
together with outcome, arm and baseline, and a family may hold each test once.
"""

import numpy as np
import pandas as pd

from helpers import stats

ALPHA = 0.05
ENDPOINTS = ("primary", "secondary", "exploratory")
# fmt: off
RECORD = ["family", "endpoint", "outcome", "arm", "baseline", "maps", "runs per map", "arm mean", "baseline mean",
          "estimate", "low", "high", "test", "p", "p floor", "Holm p", "verdict"]
# fmt: on
VERDICTS = ("higher", "lower", "identical", "undetected", "untested")
LOGRANK = "log-rank stratified by map (z)"  # a test whose record has no interval: its estimate is the z


def _sign_flip(d, n_resamples, seed):
    p = stats.sign_flip_test(d, n_resamples=n_resamples, seed=seed).pvalue
    return p, stats.sign_flip_floor(len(d), n_resamples)


TESTS = {  # name -> (test of the paired differences d: (p, the smallest p it can return)), and its label
    "sign-flip": (_sign_flip, "sign-flip over maps"),
    "wilcoxon": (lambda d, n_resamples, seed: (stats.wilcoxon(d).pvalue, np.nan), "Wilcoxon signed-rank"),
    "sign": (lambda d, n_resamples, seed: (stats.sign_test(d).pvalue, np.nan), "exact sign test"),
    # a difference described, not tested: the interval only (no p, so in no Holm family; verdict "untested")
    "none": (lambda d, n_resamples, seed: (np.nan, np.nan), "none (interval only)"),
}


def paired(
    x,
    y,
    *,
    outcome,
    arm,
    baseline,
    family,
    endpoint="secondary",
    statistic=np.mean,
    test="sign-flip",
    n_boot=9999,
    seed=0,
    n_resamples=99_999,
    runs_per_map=1,
    **keys,
):
    """The record of ``arm`` against ``baseline`` from their paired per-map values.

    Args:
        x, y: the outcome of arm and baseline per map (Series on the same map labels, or arrays in one order).
        outcome, arm, baseline: the names the record carries.
        family: the Holm family the test belongs to ("" for a test in none: no Holm p).
        endpoint: "primary", "secondary" or "exploratory", as declared before the run.
        statistic: reduces the per-map differences along an axis (``np.mean``, ``np.median``).
        test: a key of :data:`TESTS`.
        n_boot, seed, n_resamples: of the map bootstrap and of the test.
        runs_per_map: the fewest runs behind one map's value.
        keys: group columns (``setting="..."``), placed before the record's.

    Returns:
        dict: ``keys`` then the columns of :data:`RECORD` (Holm p and verdict empty until :func:`holm`).
    """
    if endpoint not in ENDPOINTS:
        raise ValueError(f"endpoint {endpoint!r} is not one of {list(ENDPOINTS)}: declare the endpoint's kind")
    if test not in TESTS:
        raise ValueError(f"test {test!r} is not one of {list(TESTS)}")
    d = stats.differences(x, y)
    if len(d) < 2:
        raise ValueError(f"{arm} against {baseline} ({outcome}) on {len(d)} map(s): a paired comparison needs two")
    est = stats.bootstrap(d, statistic, n_boot=n_boot, seed=seed)
    run_test, label = TESTS[test]
    p, floor = run_test(d, n_resamples, seed)
    return {
        **keys,
        "family": family,
        "endpoint": endpoint,
        "outcome": outcome,
        "arm": arm,
        "baseline": baseline,
        "maps": len(d),
        "runs per map": int(runs_per_map),
        "arm mean": float(np.mean(np.asarray(x, float))),
        "baseline mean": float(np.mean(np.asarray(y, float))),
        "estimate": est.estimate,
        "low": est.low,
        "high": est.high,
        "test": label,
        "p": p,
        "p floor": floor,
        "Holm p": np.nan,
        "verdict": "",
    }


def compare(per_map, arm, baseline, outcome, *, by="arm", **options):
    """:func:`paired` on two arms of a per-map table (columns ``map``, ``by`` and ``outcome``; ``runs``
    optional), on the maps where both arms have the outcome. ``options``: those of :func:`paired`."""
    wide = per_map.pivot(index="map", columns=by, values=outcome)
    missing = [a for a in (arm, baseline) if a not in wide.columns]
    if missing:
        raise KeyError(f"no per-map rows of {missing} in column {by!r}: it holds {sorted(wide.columns)}")
    both = wide[[arm, baseline]].dropna()
    if "runs" in per_map:
        runs = per_map[per_map[by].isin([arm, baseline]) & per_map["map"].isin(both.index)]["runs"]
        options.setdefault("runs_per_map", int(runs.min()))
    return paired(both[arm], both[baseline], outcome=outcome, arm=arm, baseline=baseline, **options)


def table(records):
    """Records (dicts of :func:`paired`, or frames of them) as one frame: group columns first, then RECORD."""
    frames = [r if isinstance(r, pd.DataFrame) else pd.DataFrame([r]) for r in records]
    frame = pd.concat(frames, ignore_index=True)
    return frame[[c for c in frame.columns if c not in RECORD] + RECORD]


def holm(frame, alpha=ALPHA):
    """``frame`` (from :func:`table`) with Holm's adjusted p within each value of its ``family`` column (rows
    of family "" stay unadjusted) and the verdict of every row (:func:`verdict` of its interval, or of its
    estimate where it has none, and :func:`decisive_p`); a family that holds one test twice is refused."""
    out = frame.copy()
    keys = [c for c in out.columns if c not in RECORD] + ["outcome", "arm", "baseline"]
    out["Holm p"] = np.nan
    for name, rows in out[out.family != ""].groupby("family", sort=False):
        twice = rows[rows.duplicated(keys, keep=False)]
        if len(twice):
            raise ValueError(
                f"family {name!r} holds the test {twice[keys].iloc[0].to_dict()} twice: "
                "give each test of a family its own group keys"
            )
        out.loc[rows.index, "Holm p"] = stats.adjust(dict(zip(rows.index, rows.p)), list(rows.index)).to_numpy()
    out["verdict"] = [verdict(*_interval(r), decisive_p(r), alpha) for _, r in out.iterrows()]
    return out


def decisive_p(row):
    """The p a verdict reads: the Holm p of a row in a family, else its own p."""
    return row["p"] if pd.isna(row["Holm p"]) else row["Holm p"]


def _interval(row):
    """(low, high) of a row; a record without an interval (a log-rank test's z) takes its direction from
    its estimate."""
    if pd.isna(row["low"]) and pd.isna(row["high"]):
        return row["estimate"], row["estimate"]
    return row["low"], row["high"]


def verdict(low, high, p, alpha=ALPHA, margin=0.0):
    """One word from an interval of a difference and its (Holm) p: "higher" when the interval lies above
    ``margin`` and p < alpha, "lower" when it lies below -margin and p < alpha, "identical" when the interval
    is the point 0 (every per-map difference zero), "untested" without a p, else "undetected"."""
    if pd.isna(p):
        return "untested"
    if low == high == 0:
        return "identical"
    if p < alpha and low > margin:
        return "higher"
    if p < alpha and high < -margin:
        return "lower"
    return "undetected"


def met(ok):
    """A goal's word: "met" or "not met"."""
    return "met" if ok else "not met"


def in_every(verdicts):
    """A goal over settings from its verdict in each: "met" when met in every one, "not met" when not met in
    some, else "undecided" (also with no setting)."""
    verdicts = list(verdicts)
    if verdicts and all(v == "met" for v in verdicts):
        return "met"
    return "not met" if "not met" in verdicts else "undecided"


def bound(row):
    """The largest difference the interval of ``row`` leaves possible: max(|low|, |high|)."""
    return max(abs(row["low"]), abs(row["high"]))


def level_verdict(low, high, target):
    """A level against a declared target: "met" when the interval lies at or above it, "not met" when it
    lies below, else "undecided" (the interval holds the target)."""
    return "met" if low >= target else "not met" if high < target else "undecided"
