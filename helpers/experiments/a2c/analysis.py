"""Analysis of the A2C warm-start runs (notebook 05): the dissertation's tables 4.3 and 4.4,
and map-level inference of every warm-start arm against standard A2C.

A map is the independent unit: the runs on one map share it, and (common random numbers) rep j of
every arm shares its seed. So every comparison is over maps, one record of :mod:`helpers.comparison`
each: the paired per-map difference (arm minus standard), its map-bootstrap interval and a sign-flip
test; episodes-to-solve also by a log-rank test stratified by map. A run is solved at the first
episode whose greedy walk reaches G, and stops there; unsolved runs, diverged ones included, are
censored at the cap; solving and diverging are competing outcomes of a run (:func:`incidence`). The
primary endpoints (the notebook's ``primary_settings``): per such setting and warm-start arm, the
solved-rate difference, Holm over them; every other test is secondary, Holm over that family.
"""

import numpy as np
import pandas as pd

from helpers import comparison as cmp, dissertation, stats
from helpers.experiments.a2c.protocol import ARM_LABELS, ARMS

AGAINST = "standard"
# the per-map outcomes compared between arms: column of map_outcomes -> what it is
OUTCOMES = {
    "solved": "solved rate",
    "rmst": "restricted mean episodes-to-solve",
    "diverged": "divergence rate",
}
PRIMARY_OUTCOME = "solved"  # the outcome of the primary endpoints (per primary setting and warm-start arm)
ENDS = ("solved", "diverged")  # how a run can end before the cap: the competing risks of incidence()
SURVIVAL = "speed of solving (log-rank z)"  # z > 0: the arm solves sooner


def warm_arms(runs):
    """The arms of ``runs`` other than standard, in protocol order."""
    present = set(runs.arm)
    return [a for a in ARMS if a in present and a != AGAINST]


# ----------------------------------------------------------------------------- paper's view
def paper_fraction_faster(runs):
    """Per map: fraction of the gan runs that solve in fewer episodes than standard rep 0
    (the dissertation's table 4.3 variable)."""
    base = runs[(runs.arm == AGAINST) & (runs.rep == 0)].set_index("map").episodes
    gan = runs[runs.arm == "gan"]
    faster = gan.episodes.to_numpy() < base.loc[gan["map"]].to_numpy()
    return pd.Series(faster, index=gan["map"].to_numpy()).groupby(level=0).mean()


def paper_best_vs_baseline(runs):
    """On maps where some gan run beat standard rep 0: (best gan episodes, standard rep 0) per map
    (the dissertation's table 4.4 variables)."""
    base = runs[(runs.arm == AGAINST) & (runs.rep == 0)].set_index("map").episodes
    best = runs[runs.arm == "gan"].groupby("map").episodes.min()
    won = best < base.loc[best.index]
    return pd.DataFrame({"A2C with WS": best[won], "A2C": base.loc[best.index][won]})


def _describe(values):
    return pd.Series(values, dtype=float).describe()


def table_4_3(runs):
    """Table 4.3 beside the dissertation's printed (not measured) numbers."""
    return pd.DataFrame(
        {
            "this repository": _describe(paper_fraction_faster(runs)),
            "dissertation (not measured)": dissertation.TABLE_4_3,
        }
    )


def table_4_4(runs):
    """Table 4.4 beside the dissertation's printed (not measured) numbers."""
    pair = paper_best_vs_baseline(runs)
    ours = pd.DataFrame({c: _describe(pair[c]) for c in pair})
    return pd.concat({"this repository": ours, "dissertation (not measured)": dissertation.TABLE_4_4}, axis=1)


# ----------------------------------------------------------------------------- per arm
def arm_summary(runs, n_boot=1000, seed=0):
    """Per arm over all runs: solved rate and median episodes-to-solve with 95% CIs from a bootstrap of
    whole maps (censored runs count as the cap, so a median at the cap means 'not solved'), and the
    divergence rate with its CI."""
    rows = {}

    def ci(g, column, statistic):
        values = g[column].to_numpy(dtype=float)
        return stats.bootstrap(values, statistic, clusters=g["map"].to_numpy(), n_boot=n_boot, seed=seed)[1:]

    for arm, g in runs.groupby("arm", sort=False):
        rate_ci, med_ci, div_ci = ci(g, "solved", np.mean), ci(g, "episodes", np.median), ci(g, "diverged", np.mean)
        rows[ARM_LABELS.get(arm, arm)] = {
            "runs": len(g),
            "solved rate": g.solved.mean(),
            "solved 95% CI": f"{rate_ci[0]:.2f}-{rate_ci[1]:.2f}",
            "median episodes": g.episodes.median(),
            "median 95% CI": f"{med_ci[0]:.0f}-{med_ci[1]:.0f}",
            "diverged": g.diverged.mean(),
            "diverged 95% CI": f"{div_ci[0]:.2f}-{div_ci[1]:.2f}",
            "warm policy alone solves": g.warm_policy_solves.mean(),
        }
    return pd.DataFrame(rows).T


# ----------------------------------------------------------------------------- map-level inference
def map_outcomes(runs, cap):
    """One row per (map, arm) with the outcomes of OUTCOMES: solved rate; restricted mean
    episodes-to-solve (area under the Kaplan-Meier curve up to ``cap``, unsolved runs censored
    there); divergence rate."""
    return pd.DataFrame(
        [
            {
                "map": m,
                "arm": arm,
                "solved": g.solved.mean(),
                "diverged": g.diverged.mean(),
                "rmst": stats.restricted_mean(g.episodes, g.solved, cap),
            }
            for (m, arm), g in runs.groupby(["map", "arm"], sort=True)
        ]
    )[["map", "arm", *OUTCOMES]]


def per_map(runs, cap):
    """The per-map table of helpers.comparison: :func:`map_outcomes` under the labels of OUTCOMES, with each
    (map, arm)'s number of runs."""
    counts = runs.groupby(["map", "arm"], sort=True).size().to_numpy()
    return map_outcomes(runs, cap).rename(columns=OUTCOMES).assign(runs=counts)


def survival(runs, n_episodes):
    """Share of runs solved by each episode 1..n_episodes, one column per arm (notebook 07's search curves)."""
    grid = np.arange(1, n_episodes + 1)
    return pd.DataFrame(
        {arm: [(g.solved & (g.episodes <= e)).mean() for e in grid] for arm, g in runs.groupby("arm", sort=False)},
        index=pd.Index(grid, name="episode"),
    )


def incidence(runs, cap):
    """Solving and diverging as competing risks: per (setting, arm, episode 1..cap), the cumulative incidence
    of each of ENDS (:func:`helpers.stats.cumulative_incidence`), the share of the arm's runs that had solved,
    or diverged (at ``stopped_at``), by then. Nothing is censored before the cap: these are exact shares."""
    frames, grid = [], np.arange(1, cap + 1)
    for (setting, arm), g in runs.groupby(["setting", "arm"], sort=False):
        cause = np.where(g.solved, "solved", np.where(g.diverged, "diverged", None))
        time = np.where(g.diverged & ~g.solved, g.stopped_at, g.episodes)
        curve = stats.cumulative_incidence(time, cause, ENDS, grid)
        frames.append(curve.rename_axis("episode").reset_index().assign(setting=setting, arm=arm))
    return pd.concat(frames, ignore_index=True)[["setting", "arm", "episode", *ENDS]]


def comparisons(runs, cap=None, n_boot=2000, seed=0, primary_settings=()):
    """Every warm-start arm against standard within each setting of ``runs``, one comparison record per
    test, Holm within each family: per outcome of OUTCOMES, the mean per-map difference (on the maps
    where both arms have it), its map-bootstrap 95% CI and a sign-flip test; and :func:`logrank_record`.
    ``cap``: the episode cap (default: the largest episodes-to-solve, the cap whenever a run was
    censored). Family and endpoint "primary" for the solved rate in a setting of ``primary_settings``;
    family "" (no test) where every per-map difference is zero; else "secondary"."""
    records = []
    for setting, sub in runs.groupby("setting", sort=False):
        per = per_map(sub, sub.episodes.max() if cap is None else cap)
        reps = int(per.runs.min())
        for arm in warm_arms(sub):
            for key, outcome in OUTCOMES.items():
                primary = setting in primary_settings and key == PRIMARY_OUTCOME
                both = per.pivot(index="map", columns="arm", values=outcome)[[arm, AGAINST]].dropna()
                family = "" if (both[arm] == both[AGAINST]).all() else "primary" if primary else "secondary"
                records.append(
                    cmp.compare(
                        per,
                        arm,
                        AGAINST,
                        outcome,
                        family=family,
                        n_boot=n_boot,
                        seed=seed,
                        endpoint="primary" if primary else "secondary",
                        runs_per_map=reps,
                        setting=setting,
                    )
                )
            records.append(logrank_record(sub[sub.arm.isin([arm, AGAINST])], arm, reps, setting=setting))
    return cmp.holm(cmp.table(records))


def logrank_record(pair, arm, runs_per_map, **keys):
    """The comparison record of a log-rank test of episodes-to-solve of ``arm`` against standard,
    stratified by map (``pair``: the runs of both): estimate = z (> 0 when the arm solves sooner), no
    interval; family "secondary", or "" when no run solved."""
    z = stats.stratified_logrank(pair.episodes, pair.solved, pair.arm == arm, pair["map"])
    return {
        **keys,
        **dict.fromkeys(cmp.RECORD, np.nan),
        "family": "secondary" if pair.solved.any() else "",
        "endpoint": "secondary",
        "outcome": SURVIVAL,
        "arm": arm,
        "baseline": AGAINST,
        "maps": pair["map"].nunique(),
        "runs per map": runs_per_map,
        "estimate": z.statistic,
        "test": cmp.LOGRANK,
        "p": z.pvalue,
        "verdict": "",
    }


# ----------------------------------------------------------------------------- why warm starts diverge
def push_table(runs):
    """Per setting and arm, over the warm-start episodes (helpers.learners.a2c.train.DIAGNOSTICS): the median over
    runs of the mean advantage-weighted push on the actor of one replayed entry, by where its action came from
    (NaN without such actions), the median and mean (finite runs) actor gradient norm, the divergence rate."""
    cols = {
        "push_random": "random action",
        "push_warm": "warm-start action",
        "push_actor": "actor's action",
        "actor_grad_norm": "actor gradient norm",
    }
    groups = runs.groupby(["setting", "arm"], sort=False)
    table = groups[list(cols)].median().rename(columns=cols)
    finite = runs.assign(actor_grad_norm=runs.actor_grad_norm.where(np.isfinite(runs.actor_grad_norm)))
    table["mean actor gradient norm"] = finite.groupby(["setting", "arm"], sort=False).actor_grad_norm.mean()
    table["diverged"] = groups.diverged.mean()
    return table


def example_run(runs):
    """(map, rep) for the figures: the gan run that beat standard rep 0 by the most episodes
    (the dissertation's figures show such a case), else map 0, rep 0."""
    base = runs[(runs.arm == AGAINST) & (runs.rep == 0)].set_index("map").episodes
    gan = runs[runs.arm == "gan"].copy()
    gan["gain"] = base.loc[gan["map"]].to_numpy() - gan.episodes.to_numpy()
    best = gan.sort_values(["gain", "map", "rep"], ascending=[False, True, True]).iloc[0]
    return (int(best["map"]), int(best["rep"])) if best.gain > 0 else (0, 0)


def warm_end(incidence, warm_start):
    """The last episode of the warm start within the cap of ``incidence`` (:func:`incidence`)."""
    return min(warm_start, incidence.episode.max())


def incidence_at(incidence, warm_start):
    """The cumulative incidence (:func:`incidence`) of each end, one row per (setting, arm), one column per end
    and episode: the end of the warm start (:func:`warm_end`), half the cap and the cap."""
    cap = incidence.episode.max()
    at = incidence[incidence.episode.isin({warm_end(incidence, warm_start), cap // 2, cap})]
    shares = at.pivot_table(index=["setting", "arm"], columns="episode", values=list(ENDS), sort=False)
    shares.columns = [f"{end} by episode {e}" for end, e in shares.columns]
    return shares


def diverged_early(incidence, warm_start):
    """Per (setting, arm): of the runs that diverged by the cap, the share that had diverged by the end of the
    warm start (:func:`warm_end`); NaN where none diverged."""
    curve = incidence.set_index(["setting", "arm", "episode"])["diverged"].unstack("episode")
    by_cap = curve[incidence.episode.max()]
    return (curve[warm_end(incidence, warm_start)] / by_cap).where(by_cap > 0)


def findings_tables(runs, table, incidence, warm_start, n_boot=1000, seed=0):
    """Notebook 05's NN_tables.md, (title, markdown) pairs: the named settings; per setting, tables 4.3, 4.4 and
    every arm's summary; ``table`` (:func:`comparisons`) whole; the cumulative incidence (:func:`incidence_at`)."""
    from helpers.experiments.a2c.protocol import settings_table
    from helpers.markdown import frame_markdown

    out = [
        (
            "Named A2C settings: what each changes from notebook 05's parameters, and why",
            frame_markdown(settings_table()),
        )
    ]
    for s, sub in runs.groupby("setting", sort=False):
        out += [
            (
                f"Table 4.3, setting `{s}`: per map, share of the warm-start runs that solve faster than the standard "
                "run",
                frame_markdown(table_4_3(sub)),
            ),
            (
                f"Table 4.4, setting `{s}`: best warm start against the standard run, on maps where one beat it",
                frame_markdown(table_4_4(sub)),
            ),
            (f"All runs, every arm, setting `{s}`", frame_markdown(arm_summary(sub, n_boot, seed))),
        ]
    return out + [
        (
            "Every warm-start arm against standard A2C, over maps (comparison records; log-rank rows: z, no interval)",
            frame_markdown(table.astype(object).where(table.notna(), "").set_index("setting"), floatfmt=".3g"),
        ),
        (
            "Solving and diverging as competing risks: cumulative incidence, share of all runs of the arm",
            frame_markdown(incidence_at(incidence, warm_start).reset_index(), floatfmt=".3f"),
        ),
    ]
