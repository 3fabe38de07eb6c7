"""A2C warm start from sampled policies (sections 3.5.2 and 4.2.3): protocol, arms, tables.

Protocol, per setting of :class:`helpers.a2c.A2CSettings`:

* ``n_maps`` target maps made as in data collection (:func:`helpers.maps.generate_map`),
  each with a random goal edge and a seed that no training map uses;
* on every map, ``runs_per_arm`` runs of each arm:

  ==========  ===========================================================================
  arm         warm-start policy followed (on the non-random share) for the first episodes
  ==========  ===========================================================================
  gan         a policy sampled from the policy generator (the dissertation's method)
  standard    none: plain A2C (the dissertation's baseline; its rep 0 is "the" baseline)
  real        a real training policy of the map's goal edge, from data/tasks.npz (control a)
  random      a uniformly random policy (control b)
  ==========  ===========================================================================

* run seeds depend on (map, rep) only, so rep j of every arm on a map starts from the same
  actor and critic weights and consumes the same random stream (common random numbers):
  arms differ only in the policy followed during warm start.

Every run stops when solved, when its weights stop being finite, or after ``n_episodes``
episodes; unsolved runs (diverged ones included) are kept, censored at ``n_episodes``
(``solved`` False; ``stopped_at`` says when a diverged run stopped).
"""
from dataclasses import replace

import numpy as np
import pandas as pd
from scipy import stats

from helpers import dissertation, stats as stats_
from helpers.a2c import A2CSettings, N_STATES, train_a2c
from helpers.envs import N_ACTIONS, tables_from_maps
from helpers.maps import EDGES, generate_map, target_maps  # noqa: F401  (target_maps: used by notebook 05)
from helpers.policies import reaches_goal

ARMS = ("gan", "standard", "real", "random")
ARM_LABELS = {"gan": "A2C with WS (GAN policy)", "standard": "A2C (standard)",
              "real": "Control a: WS from a real training policy",
              "random": "Control b: WS from a random policy"}

# Named settings. "dissertation" is section 4.2.3 as written; the other is a stated change.
# Each named setting is what it changes from a base: the dissertation's values, or the ones
# notebook 05 takes as parameters (see named_settings).
DEPARTURES = {
    "dissertation": {},
    # momentum 0.9 makes the effective step lr / (1 - 0.9) = 1.0, and the greedy share takes
    # the argmax; without momentum and sampling from pi the actor explores by its own policy
    "plain_sgd_sampled": dict(momentum=0.0, greedy="sample"),
    # the two changes one at a time, for the ablation on hole-free maps
    "plain_sgd": dict(momentum=0.0),
    "sampled": dict(greedy="sample"),
}
SETTINGS = {name: replace(A2CSettings(), **changes) for name, changes in DEPARTURES.items()}


def named_settings(names, **base):
    """{name: setting} for the named settings built on ``A2CSettings(**base)`` (notebook 05's
    parameters): the base values with each setting's departures applied. With the
    dissertation's values as base, each equals ``SETTINGS[name]``."""
    unknown = [n for n in names if n not in DEPARTURES]
    if unknown:
        raise ValueError(f"unknown A2C settings {unknown}; the named settings are {list(DEPARTURES)}")
    return {name: replace(A2CSettings(**base), **DEPARTURES[name]) for name in names}
ABLATION = ("dissertation", "plain_sgd", "sampled", "plain_sgd_sampled")



# ----------------------------------------------------------------------------- inputs
def run_seeds(n_maps, runs_per_arm, seed):
    """(n_maps, runs_per_arm) distinct run seeds, shared by all arms (common random numbers)."""
    state = np.random.SeedSequence([seed, 6]).generate_state(n_maps * runs_per_arm, np.uint32)
    return state.reshape(n_maps, runs_per_arm).astype(np.int64) * 1000 + np.arange(runs_per_arm)


def real_policies(goal_edges, train_policy, train_edge, runs_per_arm, seed):
    """(n_maps, runs_per_arm, 64): distinct training policies of each map's goal edge."""
    rng = np.random.default_rng([seed, 7])
    out = []
    for edge in goal_edges:
        pool = np.nonzero(np.asarray(train_edge) == edge)[0]
        out.append(train_policy[rng.choice(pool, size=runs_per_arm, replace=False)])
    return np.stack(out)


def random_policies(n_maps, runs_per_arm, seed):
    """(n_maps, runs_per_arm, 64) uniformly random actions."""
    return np.random.default_rng([seed, 8]).integers(N_ACTIONS, size=(n_maps, runs_per_arm, N_STATES))


def gan_policies(generator, n_maps, runs_per_arm, seed):
    """(n_maps, runs_per_arm, 64) policies sampled from the policy generator on seeded z."""
    from helpers.gans import sample_policies

    return sample_policies(generator, n_maps * runs_per_arm, seed).reshape(n_maps, runs_per_arm, N_STATES)


def settings_check(names, n_maps, n_episodes, seed, progress=None, workers=1, base=None):
    """Standard A2C under each named setting on ``n_maps`` seeded maps *without holes* (random
    goal edges): the easiest version of the task, to see whether a setting learns at all.
    ``base``: optional A2CSettings fields the named settings are built on (:func:`named_settings`).
    Returns one row per run: setting, map, episodes, solved, diverged."""
    rng = np.random.default_rng([seed, 9])
    edges, map_seeds = rng.choice(EDGES, size=n_maps), rng.integers(2 ** 32, size=n_maps)
    tables = tables_from_maps(np.stack([generate_map(e, int(s), n_holes=0) for e, s in zip(edges, map_seeds)]))
    seeds = run_seeds(n_maps, 1, seed)[:, 0]
    frames = []
    for name in names:
        named = SETTINGS[name] if base is None else named_settings([name], **base)[name]
        settings = replace(named, n_episodes=n_episodes)
        res = train_a2c(tables, seeds, settings, progress=progress, workers=workers)
        frames.append(pd.DataFrame({"setting": name, "map": np.arange(n_maps), "episodes": res.episodes,
                                    "solved": res.solved, "diverged": res.diverged}))
    return pd.concat(frames, ignore_index=True)


# ----------------------------------------------------------------------------- protocol
def run_protocol(maps, goal_edges, map_seeds, warm, seeds, settings, setting_name="dissertation",
                 progress=None, workers=1):
    """Run every arm on every map at once; returns (per-run DataFrame, greedy policies (runs, 64)).

    warm: {arm: (n_maps, runs_per_arm, 64) int or None}; seeds: (n_maps, runs_per_arm);
    workers: processes for :func:`helpers.a2c.train_a2c` (the results do not depend on it).
    """
    n_maps, reps = seeds.shape
    arm_names = list(warm)
    map_idx = np.tile(np.repeat(np.arange(n_maps), reps), len(arm_names))
    rep_idx = np.tile(np.arange(reps), n_maps * len(arm_names))
    arm_idx = np.repeat(np.arange(len(arm_names)), n_maps * reps)
    warm_all = np.full((len(map_idx), N_STATES), -1, dtype=np.int64)
    for k, arm in enumerate(arm_names):
        if warm[arm] is not None:
            warm_all[arm_idx == k] = np.asarray(warm[arm]).reshape(-1, N_STATES)
    tables = tables_from_maps(maps[map_idx])
    result = train_a2c(tables, seeds[map_idx, rep_idx], settings, warm_all, progress=progress, workers=workers)
    warm_solves = reaches_goal(np.maximum(warm_all, 0), tables, settings.max_eval_steps) & (warm_all[:, 0] >= 0)
    frame = pd.DataFrame({
        "setting": setting_name, "map": map_idx, "goal_edge": np.asarray(goal_edges)[map_idx],
        "map_seed": np.asarray(map_seeds)[map_idx], "arm": np.asarray(arm_names)[arm_idx], "rep": rep_idx,
        "run_seed": seeds[map_idx, rep_idx], "episodes": result.episodes, "stopped_at": result.stopped_at, "solved": result.solved,
        "env_steps": result.env_steps, "train_wins": result.wins, "diverged": result.diverged,
        "dead_states": result.dead_states, "distinct_actions": distinct_actions(result.policy, tables.terminal),
        "warm_policy_solves": warm_solves,
    })
    return frame, result.policy


def distinct_actions(policies, terminal):
    """(N,) number of different actions a greedy policy takes over the non-terminal states
    (1 means the actor ignores the state)."""
    return np.array([len(np.unique(p[~t])) for p, t in zip(policies, terminal)])


def example_run(runs):
    """(map, rep) for the figures: the gan run that beat standard rep 0 by the most episodes
    (the dissertation's figures show such a case), else map 0, rep 0."""
    base = runs[(runs.arm == "standard") & (runs.rep == 0)].set_index("map").episodes
    gan = runs[runs.arm == "gan"].copy()
    gan["gain"] = base.loc[gan["map"]].to_numpy() - gan.episodes.to_numpy()
    best = gan.sort_values(["gain", "map", "rep"], ascending=[False, True, True]).iloc[0]
    return (int(best["map"]), int(best["rep"])) if best.gain > 0 else (0, 0)


# ----------------------------------------------------------------------------- paper's view
def describe(values):
    """pandas describe() of a series (count, mean, std, min, quartiles, max)."""
    return pd.Series(values, dtype=float).describe()


def paper_fraction_faster(runs):
    """Per map: fraction of the gan runs that solve in fewer episodes than standard rep 0
    (the dissertation's table 4.3 variable)."""
    base = runs[(runs.arm == "standard") & (runs.rep == 0)].set_index("map").episodes
    gan = runs[runs.arm == "gan"]
    faster = gan.episodes.to_numpy() < base.loc[gan["map"]].to_numpy()
    return pd.Series(faster, index=gan["map"].to_numpy()).groupby(level=0).mean()


def paper_best_vs_baseline(runs):
    """On maps where some gan run beat standard rep 0: (best gan episodes, standard rep 0) per map
    (the dissertation's table 4.4 variables)."""
    base = runs[(runs.arm == "standard") & (runs.rep == 0)].set_index("map").episodes
    best = runs[runs.arm == "gan"].groupby("map").episodes.min()
    won = best < base.loc[best.index]
    return pd.DataFrame({"A2C with WS": best[won], "A2C": base.loc[best.index][won]})


def table_4_3(runs):
    """Table 4.3 beside the dissertation's printed (not measured) numbers."""
    return pd.DataFrame({"this repository": describe(paper_fraction_faster(runs)),
                         "dissertation (not measured)": dissertation.TABLE_4_3})


def table_4_4(runs):
    """Table 4.4 beside the dissertation's printed (not measured) numbers."""
    pair = paper_best_vs_baseline(runs)
    ours = pd.DataFrame({c: describe(pair[c]) for c in pair})
    return pd.concat({"this repository": ours, "dissertation (not measured)": dissertation.TABLE_4_4}, axis=1)


# ----------------------------------------------------------------------------- fair view
def survival(runs, n_episodes):
    """Fraction of runs solved after each episode 1..n_episodes, one column per arm."""
    grid = np.arange(1, n_episodes + 1)
    return pd.DataFrame({arm: [(g.solved & (g.episodes <= e)).mean() for e in grid]
                         for arm, g in runs.groupby("arm", sort=False)}, index=pd.Index(grid, name="episode"))


def bootstrap_ci(runs, column, statistic, n_boot, seed, level=0.95):
    """Percentile CI of ``statistic`` (e.g. np.mean) of ``runs[column]``, resampling whole maps
    (runs on a map are not independent): :func:`helpers.stats.bootstrap` in cluster mode."""
    est = stats_.bootstrap(runs[column].to_numpy(dtype=float), statistic, clusters=runs["map"].to_numpy(),
                           n_boot=n_boot, level=level, seed=seed)
    return est.low, est.high


def arm_summary(runs, n_boot=1000, seed=0):
    """Per arm over all runs: runs, solved rate and median episodes-to-solve with map-bootstrap
    95% CIs (censored runs count as n_episodes, so a median at the cap means 'not solved')."""
    rows = {}
    for arm, g in runs.groupby("arm", sort=False):
        rate_ci = bootstrap_ci(g, "solved", np.mean, n_boot, seed)
        med_ci = bootstrap_ci(g, "episodes", np.median, n_boot, seed)
        rows[ARM_LABELS.get(arm, arm)] = {
            "runs": len(g), "solved rate": g.solved.mean(), "solved 95% CI": f"{rate_ci[0]:.2f}-{rate_ci[1]:.2f}",
            "median episodes": g.episodes.median(), "median 95% CI": f"{med_ci[0]:.0f}-{med_ci[1]:.0f}",
            "diverged": int(g.diverged.sum()), "warm policy alone solves": g.warm_policy_solves.mean(),
        }
    return pd.DataFrame(rows).T


def per_map(runs, how):
    """(maps x arms) table of episodes aggregated per map by ``how`` ("median" or "min")."""
    return runs.pivot_table(index="map", columns="arm", values="episodes", aggfunc=how)


def rank_tests(runs, against="standard"):
    """Each warm-start arm against ``against``: Mann-Whitney U over all runs, and Wilcoxon
    signed-rank over maps on per-map medians and on best-of-N (ranks cope with the common
    censoring point; ties at the cap are ties)."""
    rows = {}
    med, best = per_map(runs, "median"), per_map(runs, "min")
    for arm in [a for a in runs.arm.unique() if a != against]:
        a, b = runs[runs.arm == arm].episodes, runs[runs.arm == against].episodes
        rows[f"{arm} vs {against}"] = {
            "median of all runs": f"{a.median():.0f} vs {b.median():.0f}",
            "Mann-Whitney p (all runs)": stats.mannwhitneyu(a, b).pvalue,
            "maps where per-map median is lower": float((med[arm] < med[against]).mean()),
            "Wilcoxon p (per-map medians)": _wilcoxon(med[arm], med[against]),
            "maps where best-of-N is lower": float((best[arm] < best[against]).mean()),
            "Wilcoxon p (best-of-N)": _wilcoxon(best[arm], best[against]),
        }
    return pd.DataFrame(rows).T


def _wilcoxon(x, y):
    """Two-sided Wilcoxon signed-rank p value, 1.0 when every pair is tied."""
    d = np.asarray(x, float) - np.asarray(y, float)
    return 1.0 if not np.any(d) else float(stats.wilcoxon(x, y).pvalue)


def plain_statement(runs):
    """A few sentences, computed from ``runs``, on what the numbers show."""
    n_ep = int(runs.episodes.max())
    rate = runs.groupby("arm").solved.mean()
    med = runs.groupby("arm").episodes.median()
    frac = paper_fraction_faster(runs)
    pair = paper_best_vs_baseline(runs)
    best = per_map(runs, "min")
    lines = [
        f"Solved within {n_ep} episodes: " + ", ".join(f"{a} {rate[a]:.0%}" for a in ARMS if a in rate) + ".",
        "Median episodes-to-solve (censored runs count as the cap): "
        + ", ".join(f"{a} {med[a]:.0f}" for a in ARMS if a in med) + ".",
        f"Paper's view: on average {frac.mean():.0%} of the GAN warm starts on a map beat the single standard run; "
        f"on the {len(pair)} of {len(frac)} maps where one did, the best of {runs.rep.nunique()} needed a median of "
        f"{pair['A2C with WS'].median():.0f} episodes against {pair['A2C'].median():.0f} for that one standard run."
        if len(pair) else f"Paper's view: no GAN warm start beat the single standard run on any of {len(frac)} maps.",
        f"Fair view, best of {runs.rep.nunique()} against best of {runs.rep.nunique()}: the GAN arm is lower on "
        f"{(best['gan'] < best['standard']).mean():.0%} of maps, higher on {(best['gan'] > best['standard']).mean():.0%}, "
        f"tied on {(best['gan'] == best['standard']).mean():.0%}.",
        f"Runs whose weights stopped being finite: {int(runs.diverged.sum())} of {len(runs)}.",
    ]
    return "\n".join(lines)


def setting_tables(runs, n_boot=1000, seed=0):
    """The README's tables from one setting's runs: {"4.3": ..., "4.4": ..., "arms": ..., "tests": ...}."""
    return {"4.3": table_4_3(runs), "4.4": table_4_4(runs), "arms": arm_summary(runs, n_boot, seed), "tests": rank_tests(runs)}


def summary_tables(path="results/a2c_runs.csv", setting="dissertation", n_boot=1000, seed=0):
    """:func:`setting_tables` of one setting's runs in the saved per-run CSV."""
    from helpers.artifacts import load_csv

    runs = load_csv(path)
    runs = runs[runs.setting == setting]
    if runs.empty:
        raise KeyError(f"{path} has no runs of the setting {setting!r}")
    return setting_tables(runs, n_boot, seed)
