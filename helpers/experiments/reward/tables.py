"""Tables and paired comparisons of the reward warm start (notebook 04), from its per-repeat table.

A repeat (one target map, one run per arm) is the independent unit, so arms are compared pairwise
over repeats as records of ``helpers.comparison`` (inf - inf is a tie, bootstrap intervals, Wilcoxon, Holm).
"""

import numpy as np
import pandas as pd
from scipy import stats as sps

from helpers import comparison as cmp, stats
from helpers.dissertation import TABLES_4_1_AND_4_2
from helpers.experiments.reward.protocol import ARM_LABELS, PHASE2_ARMS, PRIOR_OF, TABLE_LABELS, USER_TASK_ARMS

DESCRIBE_LABELS = {
    "count": "observations",
    "mean": "mean",
    "std": "std",
    "min": "min",
    "25%": "25th percentile",
    "50%": "50th percentile",
    "75%": "75th percentile",
    "max": "max",
}
# the Holm family of comparisons(), (metric, arm, baseline): every prior arm against scratch on three
# metrics (the charged one against scratch's own interactions per win), the GAN prior against controls a, c
FAMILY = [
    (metric, arm, "scratch")
    for arm in PHASE2_ARMS
    for metric in ("won_fraction", "interactions_per_win", "charged_interactions_per_win")
] + [
    (metric, "prior", base)
    for base in ("edge_prior", "goal_prior")
    for metric in ("won_fraction", "interactions_per_win")
]
# the primary endpoints, the dissertation's claims (tables 4.1 and 4.2), with the verdict each claims: the prior
# wins more episodes and needs fewer interactions per win than scratch; the other rows of FAMILY are secondary
PRIMARY = {("won_fraction", "prior", "scratch"): "higher", ("interactions_per_win", "prior", "scratch"): "lower"}
PRINTED = {"4.1": "mean", "4.2": "50th percentile"}  # the row of each paper table the dissertation's claim rests on
METRICS = {
    "won_fraction": "won fraction",
    "interactions_per_win": "interactions per win",
    "charged_interactions_per_win": "interactions per win, phase 1 charged",
}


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
    return pd.Series(
        {
            "runs without a win": float((wins == 0).sum()),
            "pooled (all interactions / all wins)": stats.pooled_ratio(total, wins),
            "mean over runs with a win": per_win[wins > 0].mean() if (wins > 0).any() else np.nan,
        }
    )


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


def printed(paper):
    """Per table of :func:`paper_tables` ("4.1", "4.2"), the statistic its claim rests on (PRINTED) and, in this
    order, the dissertation's printed value for the prior and for scratch, then this repository's."""
    return pd.DataFrame(
        [
            {
                "table": t,
                "statistic": stat,
                **{
                    f"{who}, {arm}": paper[t].loc[stat, (who, label(arm))]
                    for who in ("dissertation", "this repository")
                    for arm in ("prior", "scratch")
                },
            }
            for t, stat in PRINTED.items()
        ]
    ).set_index("table")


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
    return pd.DataFrame(
        {
            label(a): {
                "final greedy policy reaches G": runs[f"greedy_win_{a}"].mean(),
                "runs without a win": int((runs[f"wins_{a}"] == 0).sum()),
                "median episode of first win": stats.quantile(runs[f"first_win_{a}"], 0.5),
            }
            for a in arms
        }
    )


def typical_repeat(runs, columns=("won_fraction_phase1_true", "won_fraction_scratch", "won_fraction_prior")):
    """The repeat nearest the median in all ``columns`` at once (smallest sum of |percentile rank - 0.5|)."""
    distance = sum((runs[c].rank(pct=True) - 0.5).abs() for c in columns)
    return int(runs["repeat"].iloc[int(np.argmin(distance.to_numpy()))])


def comparisons(runs, seed=0, n_boot=9999, family=FAMILY):
    """One comparison record per (metric, arm, baseline) of ``family`` over repeats (maps), Holm over every row:
    ``{metric}_{arm}`` - ``{metric}_{baseline}`` (the charged metric against the baseline's interactions per win),
    :func:`statistic` of the differences, Wilcoxon signed-rank test; endpoint "primary" for :data:`PRIMARY`."""
    records = [
        cmp.paired(
            runs[f"{metric}_{arm}"],
            runs[f"{metric.replace('charged_', '')}_{base}"],
            outcome=METRICS[metric],
            arm=label(arm),
            baseline=label(base),
            family="reward warm start",
            endpoint="primary" if (metric, arm, base) in PRIMARY else "secondary",
            statistic=statistic(METRICS[metric]),
            test="wilcoxon",
            n_boot=n_boot,
            seed=seed,
        )
        for metric, arm, base in family
    ]
    return cmp.holm(finite_means(cmp.table(records)))


def statistic(outcome):
    """The statistic of the paired differences of ``outcome`` (a label of METRICS): the mean for the won
    fraction, the median for a cost per win (infinite for a run that never won)."""
    return np.mean if outcome == METRICS["won_fraction"] else np.median


def claimed(row):
    """The verdict the dissertation claims for a row of :func:`comparisons` (None outside :data:`PRIMARY`)."""
    return next(
        (
            word
            for (m, a, b), word in PRIMARY.items()
            if (METRICS[m], label(a), label(b)) == (row["outcome"], row["arm"], row["baseline"])
        ),
        None,
    )


def finite_means(table):
    """``table`` with the arm and baseline means that are not finite (of a cost per win) left empty (NaN)."""
    return table.assign(
        **{c: table[c].where(np.isfinite(table[c].astype(float))) for c in ("arm mean", "baseline mean")}
    )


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
        res = sps.bootstrap(
            (ta, wa, tb, wb),
            difference,
            paired=True,
            vectorized=True,
            n_resamples=n_boot,
            confidence_level=level,
            method="percentile",
            rng=np.random.default_rng(seed),
        )
    return stats.Estimate(float(point), float(res.confidence_interval.low), float(res.confidence_interval.high))
