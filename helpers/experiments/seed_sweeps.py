"""Notebook 08: the two warm-start experiments as sweep units over seeds, and their map-level views.

Two sweeps (:func:`helpers.run.sweeps.run_sweep`), one unit per grid point:

* **reward** (:func:`reward_unit`): notebook 04's protocol (:func:`helpers.experiments.reward.seeds.effect_for`)
  with one reward generator of notebook 02 (variant x GAN training seed) at one experiment seed;
  one row per repeat, i.e. per target map. The effect is prior - scratch in won fraction.
* **a2c** (:func:`a2c_unit`): notebook 05's protocol (four arms) under one named setting at one
  protocol seed; one row per run (whether and when it solved or diverged), which :func:`a2c_per_map`
  turns into one row per map and arm (runs, solved rate, mean episodes, diverged runs) and
  :func:`helpers.experiments.a2c.analysis.incidence` into the cumulative incidence of solving and
  diverging by episode.

A map is the independent unit (runs on one map share it), so every interval resamples maps; pooled
over seeds, the reward effect uses the crossed GAN-seeds x maps bootstrap of
:func:`helpers.experiments.reward.seeds.pooled_effects` (every GAN seed plays the same maps), the A2C
difference the maps of all protocol seeds (each draws its own). Each comparison is one record of
:mod:`helpers.comparison`, Holm within each family.
"""

import warnings
from contextlib import contextmanager

import numpy as np
import pandas as pd
from scipy.stats import DegenerateDataWarning

from helpers import comparison as cmp, stats

REWARD_COLUMNS = (
    "repeat",
    "map_seed",
    "won_fraction_scratch",
    "won_fraction_prior",
    "d_won_fraction",
    "interactions_per_win_scratch",
    "interactions_per_win_prior",
    "d_interactions_per_win",
)
REWARD_KEYS = ("variant", "gan_seed", "experiment_seed")
A2C_RUN_COLUMNS = ("map", "map_seed", "arm", "rep", "solved", "episodes", "diverged", "stopped_at", "env_steps")


# ----------------------------------------------------------------------------- the units (run on workers)


def reward_unit(variant, gan_seed, experiment_seed, input_dir, n_repeats, settings, avoid_seeds=()):
    """Notebook 04's protocol with notebook 02's generator of ``variant`` trained at ``gan_seed``, at
    ``experiment_seed``: one row per repeat (map), with the prior - scratch differences."""
    from helpers.experiments.reward.seeds import effect_for, generator_file

    runs = effect_for(
        f"{input_dir}/{generator_file(variant, gan_seed)}", experiment_seed, n_repeats, settings, avoid_seeds
    )
    return runs[list(REWARD_COLUMNS)]


def protocol_inputs(tasks, generator, n_maps, runs_per_arm, seed):
    """Notebook 05's inputs at protocol seed ``seed``: (maps, goal edges, map seeds, run seeds,
    {arm: warm-start policies}) for the arms gan, standard, real and random."""
    from helpers.env.maps import target_maps
    from helpers.experiments.a2c import protocol as ax

    maps, goal_edges, map_seeds = target_maps(n_maps, seed, avoid_seeds=tasks["seed"])
    warm = {
        "gan": ax.gan_policies(generator, n_maps, runs_per_arm, seed),
        "standard": None,
        "real": ax.real_policies(goal_edges, tasks["policy"], tasks["goal_edge"], runs_per_arm, seed),
        "random": ax.random_policies(n_maps, runs_per_arm, seed),
    }
    return maps, goal_edges, map_seeds, ax.run_seeds(n_maps, runs_per_arm, seed), warm


def a2c_unit(setting, seed, input_dir, n_maps, runs_per_arm, base):
    """Notebook 05's protocol under the named ``setting`` (built on the A2CSettings fields ``base``)
    at protocol seed ``seed``: one row per run (map, arm, rep) with the columns of A2C_RUN_COLUMNS
    (``stopped_at``: the episode a diverged run stopped at)."""
    from helpers.artifacts import load_npz, require
    from helpers.experiments.a2c import protocol as ax
    from helpers.generators.gans import load_generator

    tasks = load_npz(f"{input_dir}/tasks.npz", keys=("seed", "policy", "goal_edge"))
    generator = load_generator(require(f"{input_dir}/models/policy_generator.keras"))
    maps, goal_edges, map_seeds, seeds, warm = protocol_inputs(tasks, generator, n_maps, runs_per_arm, seed)
    runs, _ = ax.run_protocol(
        maps, goal_edges, map_seeds, warm, seeds, ax.named_settings([setting], **base)[setting], setting
    )
    return runs[list(A2C_RUN_COLUMNS)]


def a2c_per_map(runs):
    """The A2C sweep's runs (one row per unit and run: setting, seed and A2C_RUN_COLUMNS) as one row
    per setting, protocol seed, map and arm, in the order they come: runs, solved rate, mean
    episodes, diverged runs and environment steps."""
    keys = ["setting", "seed", "map", "map_seed", "arm"]
    return (
        runs.groupby(keys, sort=False)
        .agg(
            runs=("solved", "size"),
            solved=("solved", "mean"),
            episodes=("episodes", "mean"),
            diverged=("diverged", "sum"),
            env_steps=("env_steps", "sum"),
        )
        .reset_index()
    )


# ----------------------------------------------------------------------------- reward sweep: views


@contextmanager
def _degenerate_ok():
    """Silence scipy's warning for a bootstrap sample without spread (every map the same
    difference, common in small runs): its zero-width interval is the right answer. A decorator."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DegenerateDataWarning)
        yield


@_degenerate_ok()
def reward_effects(table, n_boot=9999, seed=0):
    """Per unit (variant, GAN seed, experiment seed): the prior - scratch records of
    :func:`helpers.experiments.reward.seeds.effect_table`, Holm over every unit's won-fraction row."""
    from helpers.experiments.reward.seeds import effect_table

    return effect_table(table, keys=REWARD_KEYS, family="prior - scratch per unit", n_boot=n_boot, seed=seed)


@_degenerate_ok()
def reward_pooled(table, n_boot=9999, seed=0):
    """Per variant, pooled over GAN seeds and the maps of each experiment seed alone and of all
    of them (``experiment_seed`` "all"): :func:`helpers.experiments.reward.seeds.pooled_effects`."""
    from helpers.experiments.reward.seeds import pooled_effects

    out = pd.concat(
        [
            pooled_effects(part, n_boot, seed).assign(experiment_seed=k)
            for k, part in [*table.groupby("experiment_seed", sort=True), ("all", table)]
        ],
        ignore_index=True,
    )
    return out[["variant", "experiment_seed"] + [c for c in out.columns if c not in ("variant", "experiment_seed")]]


# ----------------------------------------------------------------------------- A2C sweep: views


def per_map(table, arm):
    """Per (setting, seed, map): ``arm``'s solved rate, as a Series."""
    part = table[table.arm == arm]
    return part.set_index(["setting", "seed", "map"])["solved"]


@_degenerate_ok()
def a2c_rates(table, n_boot=9999, seed=0):
    """Per setting, protocol seed and arm: solved rate with a bootstrap interval over maps."""
    rows = []
    for (setting, k, arm), part in table.groupby(["setting", "seed", "arm"], sort=False):
        est = stats.bootstrap(part["solved"], np.mean, n_boot=n_boot, seed=seed)
        rows.append(
            {
                "setting": setting,
                "seed": k,
                "arm": arm,
                "maps": len(part),
                "runs": int(part["runs"].sum()),
                "solved rate": est.estimate,
                "low": est.low,
                "high": est.high,
                "diverged runs": int(part["diverged"].sum()),
            }
        )
    return pd.DataFrame(rows)


@_degenerate_ok()
def a2c_effects(table, against="standard", n_boot=9999, seed=0):
    """Each warm-start arm against ``against`` in solved rate, per map: one record per setting, protocol seed
    and arm (family "per protocol seed"), then per setting and arm over the maps of every seed (``seed`` "all",
    family "pooled over seeds"), Holm within each; with how many maps favour each side."""
    base, rows = per_map(table, against), []
    arms = [a for a in table.arm.unique() if a != against]
    for family, pooled in (("per protocol seed", False), ("pooled over seeds", True)):
        for setting in table.setting.unique():
            part = table[table.setting == setting]
            for k in ["all"] if pooled else sorted(part.seed.unique()):
                for arm in arms:
                    x, y = per_map(table, arm).loc[setting], base.loc[setting]
                    x, y = (x, y) if pooled else (x.loc[k], y.loc[k])
                    d, sub = stats.differences(x, y), part if pooled else part[part.seed == k]
                    runs = int(sub[sub.arm.isin([arm, against])].runs.min())
                    rows.append(
                        {
                            "setting": setting,
                            "seed": k,
                            **cmp.paired(
                                x,
                                y,
                                outcome="solved rate",
                                arm=arm,
                                baseline=against,
                                family=family,
                                n_boot=n_boot,
                                seed=seed,
                                runs_per_map=runs,
                            ),
                            "arm higher": int((d > 0).sum()),
                            "baseline higher": int((d < 0).sum()),
                        }
                    )
    return cmp.holm(pd.DataFrame(rows))


# ----------------------------------------------------------------------------- summaries over seeds


def reward_across_seeds(effects, pooled, outcome="won fraction"):
    """``pooled``'s rows of ``outcome`` (:func:`reward_pooled`; per variant and experiment seed, and "all"),
    sorted by variant, with how many units' own records of it (``effects``, :func:`reward_effects`) of that
    variant and experiment seed there are (``units``) and how many of their intervals lie below or above 0."""
    rows = []
    for _, r in pooled[pooled.outcome == outcome].sort_values("variant", kind="stable").iterrows():
        units = effects[(effects.variant == r["variant"]) & (effects.outcome == outcome)]
        if r["experiment_seed"] != "all":
            units = units[units.experiment_seed.astype(str) == str(r["experiment_seed"])]
        rows.append(
            {
                **r.to_dict(),
                "units": len(units),
                "unit CI below 0": int((units["high"] < 0).sum()),
                "unit CI above 0": int((units["low"] > 0).sum()),
            }
        )
    return pd.DataFrame(rows)


def a2c_across_seeds(effects):
    """Per setting and warm-start arm, the record of ``effects`` (:func:`a2c_effects`) pooled over every
    protocol seed with, over the seeds: how many (``seeds``), how many per-seed differences lie below 0,
    and the per-seed verdicts (Holm within the per-seed family) that are "lower" and "higher"."""
    pooled = effects.seed.astype(str) == "all"
    rows = []
    for _, r in effects[pooled].iterrows():
        seeds = effects[~pooled & (effects.setting == r["setting"]) & (effects.arm == r["arm"])]
        rows.append(
            {
                **r.drop("seed").to_dict(),
                "seeds": len(seeds),
                "seeds below 0": int((seeds.estimate < 0).sum()),
                **{f"seeds {word}": int((seeds.verdict == word).sum()) for word in ("lower", "higher")},
            }
        )
    return pd.DataFrame(rows)
