"""Tables and paired comparisons of the reward warm start (notebook 04), from its per-repeat table.

A repeat (one target map, one run per arm) is the independent unit, so arms are compared pairwise
over repeats (``helpers.stats``: inf - inf is a tie, bootstrap intervals, Wilcoxon, Holm).
"""
import numpy as np
import pandas as pd
from scipy import stats as sps

from helpers import stats
from helpers.dissertation import TABLES_4_1_AND_4_2
from helpers.experiments.reward.protocol import ARM_LABELS, PHASE2_ARMS, PRIOR_OF, TABLE_LABELS, USER_TASK_ARMS

DESCRIBE_LABELS = {"count": "observations", "mean": "mean", "std": "std", "min": "min", "25%": "25th percentile",
                   "50%": "50th percentile", "75%": "75th percentile", "max": "max"}
# the Holm family of comparisons(), (metric, arm, baseline): every prior arm against scratch on three
# metrics (the charged one against scratch's own interactions per win), the GAN prior against controls a, c
FAMILY = ([(metric, arm, "scratch") for arm in PHASE2_ARMS
           for metric in ("won_fraction", "interactions_per_win", "charged_interactions_per_win")]
          + [(metric, "prior", base) for base in ("edge_prior", "goal_prior")
             for metric in ("won_fraction", "interactions_per_win")])


def label(arm):
    """An arm's column label (the dissertation's names for scratch and the prior)."""
    return TABLE_LABELS.get(arm, ARM_LABELS[arm])


def describe(values):
    """:func:`helpers.stats.describe` with the dissertation's row labels (a mean over an inf is inf)."""
    return stats.describe(values)[list(DESCRIBE_LABELS)].rename(DESCRIBE_LABELS)


def ratio_extras(runs, arm, prefix="interactions_per_win"):
    """Finite summaries of a cost per win: runs with no win, all interactions / all wins, mean over runs that won."""
    per_win = runs[f"{prefix}_{arm}"].to_numpy(float)
    total = runs[f"interactions_{arm}"].to_numpy(float)
    if prefix.startswith("charged"):
        total = total + runs[f"interactions_{PRIOR_OF[arm]}"].to_numpy(float)
    wins = runs[f"wins_{arm}"].to_numpy(float)
    return pd.Series({"runs without a win": float((wins == 0).sum()),
                      "pooled (all interactions / all wins)": stats.pooled_ratio(total, wins),
                      "mean over runs with a win": per_win[wins > 0].mean() if (wins > 0).any() else np.nan})


def arm_table(runs, metric, arms=("scratch", "prior")):
    """describe() of ``metric`` for each arm (columns labelled as in the dissertation), plus
    :func:`ratio_extras` for a cost per win."""
    cols = {label(a): describe(runs[f"{metric}_{a}"]) for a in arms}
    table = pd.DataFrame(cols)
    if "interactions_per_win" in metric:
        extras = pd.DataFrame({c: ratio_extras(runs, a, metric) for c, a in zip(cols, arms)})
        table = pd.concat([table, extras])
    return table


def side_by_side(runs, metric):
    """This repository's table beside the dissertation's (two-level columns)."""
    ours = arm_table(runs, metric)
    theirs = pd.DataFrame(TABLES_4_1_AND_4_2[metric], index=list(DESCRIBE_LABELS.values())).reindex(ours.index)
    return pd.concat({"this repository": ours, "dissertation": theirs}, axis=1)


def paper_tables(runs):
    """{"4.1": won fraction, "4.2": interactions per win}: this repository's numbers beside the dissertation's."""
    return {"4.1": side_by_side(runs, "won_fraction"), "4.2": side_by_side(runs, "interactions_per_win")}


def author_skip_rule(runs):
    """(n,) bool: the repeats the author's script kept, those in which each of its four runs won at least 5
    episodes within the first 500 (our ``early_wins``)."""
    checked = ("phase1_gan", "phase1_true", "prior", "scratch")  # the four runs of the author's script
    return np.logical_and.reduce([runs[f"early_wins_{a}"] >= 5 for a in checked])


def outcome_table(runs, arms=USER_TASK_ARMS):
    """Per arm: share of repeats whose final greedy policy reaches G, runs without a win,
    and the median episode of the first win."""
    return pd.DataFrame({
        label(a): {
            "final greedy policy reaches G": runs[f"greedy_win_{a}"].mean(),
            "runs without a win": int((runs[f"wins_{a}"] == 0).sum()),
            "median episode of first win": stats.quantile(runs[f"first_win_{a}"], 0.5),
        } for a in arms})


def typical_repeat(runs, columns=("won_fraction_phase1_true", "won_fraction_scratch", "won_fraction_prior")):
    """The repeat nearest the median in all ``columns`` at once (smallest sum of |percentile rank - 0.5|)."""
    distance = sum((runs[c].rank(pct=True) - 0.5).abs() for c in columns)
    return int(runs["repeat"].iloc[int(np.argmin(distance.to_numpy()))])


def compare(runs, metric, arm, baseline="scratch", seed=0, n_boot=9999, higher_is_better=True,
            baseline_metric=None):
    """One paired comparison (a dict) of ``{metric}_{arm}`` - ``{baseline_metric or metric}_{baseline}`` over
    repeats: bootstrap intervals of the mean (NaN if a difference is infinite) and median, Wilcoxon test."""
    x = runs[f"{metric}_{arm}"].to_numpy(float)
    y = runs[f"{baseline_metric or metric}_{baseline}"].to_numpy(float)
    d = stats.differences(x, y)
    finite = bool(np.isfinite(d).all())
    mean = stats.bootstrap(d, np.mean, n_boot=n_boot, seed=seed) if finite else stats.Estimate(np.nan, np.nan, np.nan)
    median = stats.bootstrap(d, np.median, n_boot=n_boot, seed=seed)
    test = stats.wilcoxon(d)
    better = (d > 0) if higher_is_better else (d < 0)
    return {"metric": metric, "arm": arm, "baseline": baseline, "repeats": len(d),
            "arm better": int(better.sum()), "ties": int((d == 0).sum()),
            "mean difference": mean.estimate, "mean CI low": mean.low, "mean CI high": mean.high,
            "median difference": median.estimate, "median CI low": median.low, "median CI high": median.high,
            "Wilcoxon W": test.statistic, "p-value": test.pvalue}


def comparisons(runs, seed=0, n_boot=9999, family=FAMILY):
    """One :func:`compare` row per (metric, arm, baseline) of ``family`` (higher is better for the won
    fraction only), with "Holm p" adjusted over every row of the table."""
    table = pd.DataFrame([compare(runs, metric, arm, base, seed, n_boot, higher_is_better=metric == "won_fraction",
                                  baseline_metric=metric.replace("charged_", "")) for metric, arm, base in family])
    names = [f"{r.metric}: {r.arm} - {r.baseline}" for r in table.itertuples()]
    table["Holm p"] = stats.adjust(dict(zip(names, table["p-value"])), names).to_numpy()
    return table


def pooled_ratio_difference(runs, arm, baseline="scratch", charged=False, n_boot=9999, seed=0, level=0.95):
    """Estimate of pooled(arm) - pooled(baseline), pooled = all interactions (phase 1's added to the arm's when
    ``charged``) / all wins, with a percentile bootstrap interval over repeats resampled in pairs."""
    ta, wa, tb, wb = (runs[f"{k}_{a}"].to_numpy(float) for a in (arm, baseline) for k in ("interactions", "wins"))
    if charged:
        ta = ta + runs[f"interactions_{PRIOR_OF[arm]}"].to_numpy(float)

    def difference(ta, wa, tb, wb, axis=-1):
        with np.errstate(divide="ignore", invalid="ignore"):
            return ta.sum(axis) / wa.sum(axis) - tb.sum(axis) / wb.sum(axis)

    point = stats.pooled_ratio(ta, wa) - stats.pooled_ratio(tb, wb)
    with np.errstate(invalid="ignore"):
        res = sps.bootstrap((ta, wa, tb, wb), difference, paired=True, vectorized=True, n_resamples=n_boot,
                            confidence_level=level, method="percentile", rng=np.random.default_rng(seed))
    return stats.Estimate(float(point), float(res.confidence_interval.low), float(res.confidence_interval.high))
