"""Analysis of the A2C warm-start runs (notebook 05): the dissertation's tables 4.3 and 4.4,
and map-level inference of every warm-start arm against standard A2C.

A map is the independent unit: the runs on one map share it, and (common random numbers)
rep j of every arm shares its seed. So every comparison here is made over maps: one number
per map and arm, the paired per-map difference (arm minus standard), a map-bootstrap interval
of its mean and a sign-flip test over maps (:mod:`helpers.stats`); episodes-to-solve is compared
by a log-rank test stratified by map. Unsolved runs, diverged ones included, are censored at
the episode cap for episodes-to-solve; solving and diverging are also competing outcomes of a run
(:func:`incidence`). The primary endpoints are declared before the run (the notebook's
``primary_settings``): per such setting and warm-start arm, the paired per-map solved-rate
difference. Holm's correction runs over them; every other test is secondary, with Holm's correction
over the secondary family, and a test whose per-map differences are all zero is no test at all.
"""
import numpy as np
import pandas as pd
from scipy.stats import mannwhitneyu

from helpers import dissertation, stats
from helpers.experiments.a2c.protocol import ARM_LABELS, ARMS

AGAINST = "standard"
# the per-map outcomes compared between arms: column of map_outcomes -> what it is
OUTCOMES = {
    "solved": "solved rate",
    "rmst": "restricted mean episodes-to-solve",
    "diverged": "divergence rate",
}
PRIMARY_OUTCOME = "solved"   # the outcome of the primary endpoints (per primary setting and warm-start arm)
ENDS = ("solved", "diverged")  # how a run can end before the cap: the competing risks of incidence()
SURVIVAL = "episodes-to-solve (survival)"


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
    return pd.DataFrame({"this repository": _describe(paper_fraction_faster(runs)),
                         "dissertation (not measured)": dissertation.TABLE_4_3})


def table_4_4(runs):
    """Table 4.4 beside the dissertation's printed (not measured) numbers."""
    pair = paper_best_vs_baseline(runs)
    ours = pd.DataFrame({c: _describe(pair[c]) for c in pair})
    return pd.concat({"this repository": ours, "dissertation (not measured)": dissertation.TABLE_4_4}, axis=1)


# ----------------------------------------------------------------------------- per arm
def survival(runs, n_episodes):
    """Fraction of runs solved after each episode 1..n_episodes, one column per arm."""
    grid = np.arange(1, n_episodes + 1)
    return pd.DataFrame({arm: [(g.solved & (g.episodes <= e)).mean() for e in grid]
                         for arm, g in runs.groupby("arm", sort=False)}, index=pd.Index(grid, name="episode"))


def bootstrap_ci(runs, column, statistic, n_boot, seed, level=0.95):
    """Percentile CI of ``statistic`` (e.g. np.mean) of ``runs[column]``, resampling whole maps
    (runs on a map are not independent): :func:`helpers.stats.bootstrap` in cluster mode."""
    est = stats.bootstrap(runs[column].to_numpy(dtype=float), statistic, clusters=runs["map"].to_numpy(),
                          n_boot=n_boot, level=level, seed=seed)
    return est.low, est.high


def arm_summary(runs, n_boot=1000, seed=0):
    """Per arm over all runs: solved rate and median episodes-to-solve with map-bootstrap 95% CIs
    (censored runs count as the cap, so a median at the cap means 'not solved'), and the divergence
    rate with its map-bootstrap CI."""
    rows = {}
    for arm, g in runs.groupby("arm", sort=False):
        rate_ci = bootstrap_ci(g, "solved", np.mean, n_boot, seed)
        med_ci = bootstrap_ci(g, "episodes", np.median, n_boot, seed)
        div_ci = bootstrap_ci(g, "diverged", np.mean, n_boot, seed)
        rows[ARM_LABELS.get(arm, arm)] = {
            "runs": len(g), "solved rate": g.solved.mean(), "solved 95% CI": f"{rate_ci[0]:.2f}-{rate_ci[1]:.2f}",
            "median episodes": g.episodes.median(), "median 95% CI": f"{med_ci[0]:.0f}-{med_ci[1]:.0f}",
            "diverged": g.diverged.mean(), "diverged 95% CI": f"{div_ci[0]:.2f}-{div_ci[1]:.2f}",
            "warm policy alone solves": g.warm_policy_solves.mean(),
        }
    return pd.DataFrame(rows).T


def per_map(runs, how, values="episodes"):
    """(maps x arms) table of ``values`` aggregated per map by ``how`` ("median", "min", "mean")."""
    return runs.pivot_table(index="map", columns="arm", values=values, aggfunc=how)


# ----------------------------------------------------------------------------- map-level inference
def map_outcomes(runs, cap):
    """One row per (map, arm) with the outcomes of OUTCOMES: solved rate; restricted mean
    episodes-to-solve (area under the Kaplan-Meier curve up to ``cap``, unsolved runs censored
    there); divergence rate."""
    rows = []
    for (m, arm), g in runs.groupby(["map", "arm"], sort=True):
        rows.append({"map": m, "arm": arm, "solved": g.solved.mean(),
                     "rmst": stats.restricted_mean(g.episodes, g.solved, cap), "diverged": g.diverged.mean()})
    return pd.DataFrame(rows)


def incidence(runs, cap):
    """Solving and diverging as competing risks: one row per (setting, arm, episode 1..cap) with the
    cumulative incidence of each of ENDS (:func:`helpers.stats.cumulative_incidence`): the share of
    the arm's runs that had solved, or diverged, by that episode. A diverged run ends at its
    ``stopped_at`` episode; a run that reaches the cap unsolved is censored there, so nothing is
    censored before the cap and these are exact shares (not conditional on not diverging)."""
    frames, grid = [], np.arange(1, cap + 1)
    for (setting, arm), g in runs.groupby(["setting", "arm"], sort=False):
        cause = np.where(g.solved, "solved", np.where(g.diverged, "diverged", None))
        time = np.where(g.diverged & ~g.solved, g.stopped_at, g.episodes)
        curve = stats.cumulative_incidence(time, cause, ENDS, grid)
        frames.append(curve.rename_axis("episode").reset_index().assign(setting=setting, arm=arm))
    return pd.concat(frames, ignore_index=True)[["setting", "arm", "episode", *ENDS]]


def comparisons(runs, cap=None, n_boot=2000, seed=0, primary_settings=()):
    """Every warm-start arm against standard, one row per test: for each outcome of OUTCOMES
    the mean over maps of the paired per-map difference (arm minus standard) with its
    map-bootstrap 95% CI and a sign-flip test over maps (maps where the outcome is undefined
    for either arm are left out, see ``maps``); and a log-rank test of episodes-to-solve
    stratified by map (``difference``: its z, > 0 when the arm solves sooner). ``runs`` may
    hold several settings (column ``setting``); each is compared within itself. ``cap``: the
    episode cap (default: the largest episodes-to-solve, which is the cap whenever a run was
    censored, and gives the same restricted means when none was). Column ``family``: "primary"
    for the solved rate in a setting of ``primary_settings``, "none" for a test without evidence
    (every per-map difference zero, or a log-rank test without a solve), else "secondary"."""
    rows = []
    for setting, sub in runs.groupby("setting", sort=False):
        per = map_outcomes(sub, sub.episodes.max() if cap is None else cap)
        for arm in warm_arms(sub):
            x, y = per[per.arm == arm].set_index("map"), per[per.arm == AGAINST].set_index("map")
            for outcome, label in OUTCOMES.items():
                both = x[outcome].notna() & y[outcome].notna()
                a, b = x.loc[both, outcome], y.loc[both, outcome]
                est = stats.paired_difference(a, b, n_boot=n_boot, seed=seed)
                family = ("none" if (a.to_numpy() == b.to_numpy()).all() else
                          "primary" if setting in primary_settings and outcome == PRIMARY_OUTCOME else "secondary")
                rows.append({"setting": setting, "arm": arm, "outcome": label, "family": family, "maps": int(both.sum()),
                             "arm mean": a.mean(), "standard mean": b.mean(), "difference": est.estimate,
                             "95% CI low": est.low, "95% CI high": est.high, "test": "sign-flip over maps",
                             "p": stats.sign_flip_test(a, b, seed=seed).pvalue})
            pair = sub[sub.arm.isin([arm, AGAINST])]
            z = stats.stratified_logrank(pair.episodes, pair.solved, pair.arm == arm, pair["map"])
            rows.append({"setting": setting, "arm": arm, "outcome": SURVIVAL, "maps": pair["map"].nunique(),
                         "family": "secondary" if pair.solved.any() else "none",
                         "arm mean": np.nan, "standard mean": np.nan, "difference": z.statistic,
                         "95% CI low": np.nan, "95% CI high": np.nan, "test": "log-rank stratified by map (z)",
                         "p": z.pvalue})
    table = pd.DataFrame(rows)
    table.index = [test_name(r) for _, r in table.iterrows()]
    return table


def test_name(row):
    """The name of one test of :func:`comparisons` in the Holm family."""
    return f"{row['setting']}: {row['arm']} vs {AGAINST}, {row['outcome']}"


def with_holm(table):
    """``table`` (from :func:`comparisons`) with a column of Holm-adjusted p within each family
    (primary; secondary); NaN for the tests of family "none"."""
    out = table.copy()
    out["Holm p"] = np.nan
    for family in ("primary", "secondary"):
        names = list(out.index[out.family == family])
        if names:
            out.loc[names, "Holm p"] = stats.adjust(out["p"].to_dict(), family=names).to_numpy()
    return out


# ----------------------------------------------------------------------------- why warm starts diverge
def push_table(runs):
    """Per setting and arm, over the first ``warm_start`` episodes (see helpers.learners.a2c.train.DIAGNOSTICS):
    the median over runs of the mean advantage-weighted push on the actor of one replayed
    entry, by where its action came from (NaN where an arm has no such actions), the median
    actor gradient norm per update, its mean over the runs where it is finite, and the divergence rate."""
    cols = {"push_random": "random action", "push_warm": "warm-start action", "push_actor": "actor's action",
            "actor_grad_norm": "actor gradient norm"}
    groups = runs.groupby(["setting", "arm"], sort=False)
    table = groups[list(cols)].median().rename(columns=cols)
    finite = runs.assign(actor_grad_norm=runs.actor_grad_norm.where(np.isfinite(runs.actor_grad_norm)))
    table["mean actor gradient norm"] = finite.groupby(["setting", "arm"], sort=False).actor_grad_norm.mean()
    table["diverged"] = groups.diverged.mean()
    return table


def push_ratio(runs, arm="gan"):
    """Map-level ratio of the actor's gradient norm during the warm-start episodes, ``arm``
    against standard: exp of the mean over maps of the paired difference of per-map mean log
    norms, with its map-bootstrap CI (Estimate). Runs whose norm is not finite are left out."""
    sub = runs[np.isfinite(runs.actor_grad_norm) & (runs.actor_grad_norm > 0)]
    logs = per_map(sub.assign(log_norm=np.log(sub.actor_grad_norm)), "mean", "log_norm")
    both = logs[arm].notna() & logs[AGAINST].notna()
    est = stats.paired_difference(logs.loc[both, arm], logs.loc[both, AGAINST], n_boot=2000)
    return stats.Estimate(*np.exp(est))


def dispersion_ratio(runs):
    """How much more per-map solved rates vary than if every run were independent: the variance
    over maps of the per-map solved rate divided by the binomial variance p(1 - p) / k of a
    rate over k independent runs, averaged over the arms (1: no map effect)."""
    ratios = []
    for _, g in runs.groupby("arm"):
        rate = g.groupby("map").solved.mean()
        p, k = g.solved.mean(), g.groupby("map").size().mean()
        if 0 < p < 1:
            ratios.append(rate.var(ddof=1) / (p * (1 - p) / k))
    return float(np.mean(ratios)) if ratios else np.nan


def run_level_p(runs, arm, against=AGAINST):
    """The old run-level Mann-Whitney p of episodes-to-solve (every run taken as independent),
    kept only to say what it overstated (notebook 05's findings)."""
    return float(mannwhitneyu(runs[runs.arm == arm].episodes, runs[runs.arm == against].episodes).pvalue)


def example_run(runs):
    """(map, rep) for the figures: the gan run that beat standard rep 0 by the most episodes
    (the dissertation's figures show such a case), else map 0, rep 0."""
    base = runs[(runs.arm == AGAINST) & (runs.rep == 0)].set_index("map").episodes
    gan = runs[runs.arm == "gan"].copy()
    gan["gain"] = base.loc[gan["map"]].to_numpy() - gan.episodes.to_numpy()
    best = gan.sort_values(["gain", "map", "rep"], ascending=[False, True, True]).iloc[0]
    return (int(best["map"]), int(best["rep"])) if best.gain > 0 else (0, 0)


def setting_tables(runs, n_boot=1000, seed=0):
    """The tables of one setting's runs: {"4.3", "4.4", "arms"}."""
    return {"4.3": table_4_3(runs), "4.4": table_4_4(runs), "arms": arm_summary(runs, n_boot, seed)}
