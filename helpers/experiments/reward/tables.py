"""Tables and paired comparisons of the reward warm start (notebook 04), from its per-repeat table.

Each repeat is one target map with one run per arm, so a repeat is the independent unit and arms
are compared pairwise over repeats (``helpers.stats``: differences with inf - inf a tie, bootstrap
intervals, Wilcoxon signed-rank tests, Holm correction over the stated family).
"""
import numpy as np
import pandas as pd
from scipy import stats as sps

from helpers import stats
from helpers.dissertation import TABLES_4_1_AND_4_2
from helpers.experiments.reward.protocol import ARM_LABELS, PHASE2_ARMS, PRIOR_OF, TABLE_LABELS, USER_TASK_ARMS

# the dissertation's row labels for helpers.stats.describe's rows
DESCRIBE_LABELS = {"count": "observations", "mean": "mean", "std": "std", "min": "min", "25%": "25th percentile",
                   "50%": "50th percentile", "75%": "75th percentile", "max": "max"}
DESCRIBE_ROWS = list(DESCRIBE_LABELS.values())
AUTHOR_CHECKED_ARMS = ("phase1_gan", "phase1_true", "prior", "scratch")  # the four runs of the author's script
AUTHOR_MIN_WINS = 5
METRIC_NAMES = {"won_fraction": "won fraction", "interactions_per_win": "interactions per win",
                "charged_interactions_per_win": "interactions per win, phase 1 charged"}


def label(arm):
    """An arm's column label (the dissertation's names for scratch and the prior)."""
    return TABLE_LABELS.get(arm, ARM_LABELS[arm])


# ----------------------------------------------------------------------------- tables

def describe(values):
    """:func:`helpers.stats.describe` with the dissertation's row labels (count, mean, std and
    the order statistics; a mean over values that include inf is inf)."""
    return stats.describe(values)[list(DESCRIBE_LABELS)].rename(DESCRIBE_LABELS)


def ratio_extras(runs, arm, prefix="interactions_per_win"):
    """Finite summaries of a cost-per-win column: runs with no win, pooled ratio (all
    interactions / all wins) and the mean over the runs that won at least once."""
    per_win = runs[f"{prefix}_{arm}"].to_numpy(float)
    total = runs[f"interactions_{arm}"].to_numpy(float)
    if prefix.startswith("charged"):
        total = total + runs[f"interactions_{PRIOR_OF[arm]}"].to_numpy(float)
    wins = runs[f"wins_{arm}"].to_numpy(float)
    return pd.Series({"runs without a win": float((wins == 0).sum()),
                      "pooled (all interactions / all wins)": stats.pooled_ratio(total, wins),
                      "mean over runs with a win": per_win[wins > 0].mean() if (wins > 0).any() else np.nan})


def arm_table(runs, metric, arms=("scratch", "prior")):
    """describe() of ``metric`` for each arm (columns labelled as in the dissertation)."""
    cols = {label(a): describe(runs[f"{metric}_{a}"]) for a in arms}
    table = pd.DataFrame(cols)
    if "interactions_per_win" in metric:
        extras = pd.DataFrame({c: ratio_extras(runs, a, metric) for c, a in zip(cols, arms)})
        table = pd.concat([table, extras])
    return table


def side_by_side(runs, metric):
    """This repository's table beside the dissertation's (two-level columns)."""
    ours = arm_table(runs, metric)
    theirs = pd.DataFrame(TABLES_4_1_AND_4_2[metric], index=DESCRIBE_ROWS).reindex(ours.index)
    return pd.concat({"this repository": ours, "dissertation": theirs}, axis=1)


def paper_tables(runs):
    """Tables 4.1 (won fraction) and 4.2 (interactions per win), this repository's numbers
    beside the dissertation's: {"4.1": df, "4.2": df}."""
    return {"4.1": side_by_side(runs, "won_fraction"), "4.2": side_by_side(runs, "interactions_per_win")}


def author_skip_rule(runs):
    """(n,) bool: the repeats the author's script would have kept, i.e. those in which each
    of its four runs won at least 5 episodes within the first 500 (our ``early_wins``)."""
    return np.logical_and.reduce([runs[f"early_wins_{a}"] >= AUTHOR_MIN_WINS for a in AUTHOR_CHECKED_ARMS])


def skip_rule_tables(runs):
    """Tables 4.1 and 4.2 over only the repeats the author's skip rule keeps (to see how
    much of the dissertation's picture that filter can explain)."""
    return paper_tables(runs[author_skip_rule(runs)])


def dissertation_tables(path="results/reward_runs.csv"):
    """:func:`paper_tables` from a saved per-repeat CSV."""
    from helpers.artifacts import load_csv

    return paper_tables(load_csv(path))


def charged_table(runs):
    """Interactions per win with phase 1's interactions charged to the arms that use it,
    beside scratch's own (scratch has no phase 1)."""
    table = arm_table(runs, "charged_interactions_per_win", PHASE2_ARMS)
    scratch = arm_table(runs, "interactions_per_win", ("scratch",))
    return pd.concat([scratch, table], axis=1)


def outcome_table(runs, arms=USER_TASK_ARMS):
    """Per arm: share of repeats whose final greedy policy reaches G, runs without a win,
    and the median episode of the first win."""
    return pd.DataFrame({
        label(a): {
            "final greedy policy reaches G": runs[f"greedy_win_{a}"].mean(),
            "runs without a win": int((runs[f"wins_{a}"] == 0).sum()),
            "median episode of first win": stats.quantile(runs[f"first_win_{a}"], 0.5),
        } for a in arms})


# ----------------------------------------------------------------------------- paired comparisons

def compare(runs, metric, arm, baseline="scratch", seed=0, n_boot=9999, higher_is_better=True,
            baseline_metric=None):
    """One paired comparison over repeats of column ``{metric}_{arm}`` against
    ``{baseline_metric or metric}_{baseline}``: differences are arm - baseline, with bootstrap
    intervals of their mean (NaN when a difference is infinite) and median, and a Wilcoxon test."""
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


def comparison_name(row):
    """A comparison's name in the Holm family, e.g. 'won_fraction: prior - scratch'."""
    return f"{row['metric']}: {row['arm']} - {row['baseline']}"


def comparisons(runs, seed=0, n_boot=9999):
    """Every prior arm against scratch on won fraction, interactions per win and the charged
    view (phase 1's interactions added to the arm), and the GAN prior against controls a and c.
    The family for the Holm correction ("Holm p") is every row of this table (16 tests)."""
    rows = []
    for arm in PHASE2_ARMS:
        rows.append(compare(runs, "won_fraction", arm, seed=seed, n_boot=n_boot))
        rows.append(compare(runs, "interactions_per_win", arm, seed=seed, n_boot=n_boot, higher_is_better=False))
        rows.append(compare(runs, "charged_interactions_per_win", arm, seed=seed, n_boot=n_boot,
                            higher_is_better=False, baseline_metric="interactions_per_win"))
    for baseline in ("edge_prior", "goal_prior"):
        for metric, higher in (("won_fraction", True), ("interactions_per_win", False)):
            rows.append(compare(runs, metric, "prior", baseline=baseline, seed=seed, n_boot=n_boot,
                                higher_is_better=higher))
    table = pd.DataFrame(rows)
    names = [comparison_name(r) for _, r in table.iterrows()]
    table["Holm p"] = stats.adjust(dict(zip(names, table["p-value"])), names).to_numpy()
    return table


def pooled_ratio_difference(runs, arm, baseline="scratch", charged=False, n_boot=9999, seed=0, level=0.95):
    """Estimate of pooled(arm) - pooled(baseline), pooled = all interactions / all wins (phase 1's
    interactions added to the arm's when ``charged``), with a percentile bootstrap interval over
    repeats resampled in pairs (:func:`scipy.stats.bootstrap`, ``paired=True``)."""
    def parts(a, charge):
        total = runs[f"interactions_{a}"].to_numpy(float)
        if charge:
            total = total + runs[f"interactions_{PRIOR_OF[a]}"].to_numpy(float)
        return total, runs[f"wins_{a}"].to_numpy(float)

    (ta, wa), (tb, wb) = parts(arm, charged), parts(baseline, False)

    def difference(ta, wa, tb, wb, axis=-1):
        with np.errstate(divide="ignore", invalid="ignore"):
            return ta.sum(axis) / wa.sum(axis) - tb.sum(axis) / wb.sum(axis)

    point = stats.pooled_ratio(ta, wa) - stats.pooled_ratio(tb, wb)
    with np.errstate(invalid="ignore"):
        res = sps.bootstrap((ta, wa, tb, wb), difference, paired=True, vectorized=True, n_resamples=n_boot,
                            confidence_level=level, method="percentile", rng=np.random.default_rng(seed))
    return stats.Estimate(float(point), float(res.confidence_interval.low), float(res.confidence_interval.high))


def pooled_comparisons(runs, seed=0, n_boot=9999):
    """Pooled interactions per win of each prior arm minus scratch's, uncharged and charged with
    phase 1, with paired bootstrap intervals."""
    rows = []
    for charged in (False, True):
        for arm in PHASE2_ARMS:
            est = pooled_ratio_difference(runs, arm, charged=charged, n_boot=n_boot, seed=seed)
            rows.append({"arm": arm, "phase 1 charged": charged, "pooled difference": est.estimate,
                         "CI low": est.low, "CI high": est.high})
    return pd.DataFrame(rows)


TYPICAL_COLUMNS = ("won_fraction_phase1_true", "won_fraction_scratch", "won_fraction_prior")


def typical_repeat(runs, columns=TYPICAL_COLUMNS):
    """The repeat closest to the median in all ``columns`` at once: the smallest sum of
    |percentile rank - 0.5| (the one the figures show)."""
    distance = sum((runs[c].rank(pct=True) - 0.5).abs() for c in columns)
    return int(runs["repeat"].iloc[int(np.argmin(distance.to_numpy()))])
