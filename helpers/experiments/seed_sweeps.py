"""Notebook 08: the two warm-start experiments as sweep units over seeds, and their map-level views.

Two sweeps (:func:`helpers.run.sweeps.run_sweep`), one unit per grid point:

* **reward** (:func:`reward_unit`): notebook 04's protocol (:func:`helpers.experiments.reward.seeds.effect_for`)
  with one reward generator of notebook 02 (variant x GAN training seed) at one experiment seed;
  one row per repeat, i.e. per target map. The effect is prior - scratch in won fraction.
* **a2c** (:func:`a2c_unit`): notebook 05's protocol (four arms) under one named setting at one
  protocol seed; one row per map and arm (runs, solved rate, mean episodes, diverged runs).

A map is the independent unit (runs on one map share it), so every interval resamples maps:
per unit, a bootstrap over its maps (:mod:`helpers.stats`); pooled over seeds, the reward effect
uses the crossed GAN-seeds x maps bootstrap of :func:`helpers.experiments.reward.seeds.pooled_effects` (every
GAN seed plays the same maps), and the A2C difference resamples the maps of all protocol seeds
(each seed draws its own maps, runs and policies). Holm's correction runs over each table's rows.
"""
import warnings
from contextlib import contextmanager

import numpy as np
import pandas as pd
from scipy.stats import DegenerateDataWarning

from helpers import stats

REWARD_COLUMNS = ("repeat", "map_seed", "won_fraction_scratch", "won_fraction_prior", "d_won_fraction",
                  "interactions_per_win_scratch", "interactions_per_win_prior", "d_interactions_per_win")
REWARD_KEYS = ("variant", "gan_seed", "experiment_seed")


# ----------------------------------------------------------------------------- the grids

def reward_grid(manifest, experiment_seeds):
    """The reward sweep's units: every generator of notebook 02's manifest (variant, GAN seed) at
    every experiment seed."""
    return [dict(variant=g.variant, gan_seed=int(g.gan_seed), experiment_seed=int(k))
            for g in manifest.itertuples() for k in experiment_seeds]


# ----------------------------------------------------------------------------- the units (run on workers)

def reward_unit(variant, gan_seed, experiment_seed, input_dir, n_repeats, settings, avoid_seeds=()):
    """Notebook 04's protocol with notebook 02's generator of ``variant`` trained at ``gan_seed``, at
    ``experiment_seed``: one row per repeat (map), with the prior - scratch differences."""
    from helpers.experiments.reward.seeds import effect_for, generator_file

    runs = effect_for(f"{input_dir}/{generator_file(variant, gan_seed)}", experiment_seed, n_repeats, settings,
                      avoid_seeds)
    return runs[list(REWARD_COLUMNS)]


def protocol_inputs(tasks, generator, n_maps, runs_per_arm, seed):
    """Notebook 05's inputs at protocol seed ``seed``: (maps, goal edges, map seeds, run seeds,
    {arm: warm-start policies}) for the arms gan, standard, real and random."""
    from helpers.experiments.a2c import protocol as ax
    from helpers.env.maps import target_maps

    maps, goal_edges, map_seeds = target_maps(n_maps, seed, avoid_seeds=tasks["seed"])
    warm = {"gan": ax.gan_policies(generator, n_maps, runs_per_arm, seed), "standard": None,
            "real": ax.real_policies(goal_edges, tasks["policy"], tasks["goal_edge"], runs_per_arm, seed),
            "random": ax.random_policies(n_maps, runs_per_arm, seed)}
    return maps, goal_edges, map_seeds, ax.run_seeds(n_maps, runs_per_arm, seed), warm


def a2c_unit(setting, seed, input_dir, n_maps, runs_per_arm, base):
    """Notebook 05's protocol under the named ``setting`` (built on the A2CSettings fields ``base``)
    at protocol seed ``seed``: one row per map and arm."""
    from helpers.experiments.a2c import protocol as ax
    from helpers.artifacts import load_npz, require
    from helpers.generators.gans import load_generator

    tasks = load_npz(f"{input_dir}/tasks.npz", keys=("seed", "policy", "goal_edge"))
    generator = load_generator(require(f"{input_dir}/models/policy_generator.keras"))
    maps, goal_edges, map_seeds, seeds, warm = protocol_inputs(tasks, generator, n_maps, runs_per_arm, seed)
    runs, _ = ax.run_protocol(maps, goal_edges, map_seeds, warm, seeds, ax.named_settings([setting], **base)[setting],
                              setting)
    return runs.groupby(["map", "map_seed", "arm"], sort=False).agg(
        runs=("solved", "size"), solved=("solved", "mean"), episodes=("episodes", "mean"),
        diverged=("diverged", "sum"), env_steps=("env_steps", "sum")).reset_index()


# ----------------------------------------------------------------------------- reward sweep: views

@contextmanager
def _degenerate_ok():
    """Silence scipy's warning for a bootstrap sample without spread (every map the same
    difference, common in small runs): its zero-width interval is the right answer."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DegenerateDataWarning)
        yield


def reward_effects(table, n_boot=9999, seed=0):
    """One row per unit (variant, GAN seed, experiment seed): the prior - scratch won-fraction
    difference with its bootstrap interval over maps and sign-flip p, Holm over every row."""
    from helpers.experiments.reward.seeds import effect_table

    with _degenerate_ok():
        return effect_table(table, keys=REWARD_KEYS, n_boot=n_boot, seed=seed)


def reward_pooled(table, n_boot=9999, seed=0):
    """Per variant, pooled over GAN seeds and the maps of each experiment seed alone and of all
    of them (``experiment_seed`` "all"): :func:`helpers.experiments.reward.seeds.pooled_effects`."""
    from helpers.experiments.reward.seeds import pooled_effects

    with _degenerate_ok():
        frames = [pooled_effects(part, n_boot, seed).assign(experiment_seed=k)
                  for k, part in table.groupby("experiment_seed", sort=True)]
        frames.append(pooled_effects(table, n_boot, seed).assign(experiment_seed="all"))
    out = pd.concat(frames, ignore_index=True)
    return out[["variant", "experiment_seed"] + [c for c in out.columns if c not in ("variant", "experiment_seed")]]


# ----------------------------------------------------------------------------- A2C sweep: views

def per_map(table, arm):
    """Per (setting, seed, map): ``arm``'s solved rate, as a Series."""
    part = table[table.arm == arm]
    return part.set_index(["setting", "seed", "map"])["solved"]


def a2c_rates(table, n_boot=9999, seed=0):
    """Per setting, protocol seed and arm: solved rate with a bootstrap interval over maps."""
    rows = []
    for (setting, k, arm), part in table.groupby(["setting", "seed", "arm"], sort=False):
        with _degenerate_ok():
            est = stats.bootstrap(part["solved"], np.mean, n_boot=n_boot, seed=seed)
        rows.append({"setting": setting, "seed": k, "arm": arm, "maps": len(part), "runs": int(part["runs"].sum()),
                     "solved rate": est.estimate, "CI low": est.low, "CI high": est.high,
                     "diverged runs": int(part["diverged"].sum())})
    return pd.DataFrame(rows)


def difference_row(x, y, n_boot, seed):
    """Mean of the per-map differences x - y (Series on the same index) with its interval over
    maps, the sign-flip p and how many maps favour each side."""
    est = stats.paired_difference(x, y, np.mean, n_boot, seed=seed)
    d = stats.differences(x, y)
    return {"maps": len(d), "arm higher": int((d > 0).sum()), "standard higher": int((d < 0).sum()),
            "solved-rate difference": est.estimate, "CI low": est.low, "CI high": est.high,
            "sign-flip p": stats.sign_flip_test(x, y, seed=seed).pvalue}


def a2c_effects(table, against="standard", n_boot=9999, seed=0):
    """Each warm-start arm minus ``against`` in solved rate, per map: one row per setting,
    protocol seed and arm (interval over that seed's maps), then per setting and arm pooled over
    the maps of every seed (``seed`` "all"). Holm over the rows of each kind."""
    with _degenerate_ok():
        return _a2c_effects(table, against, n_boot, seed)


def _a2c_effects(table, against, n_boot, seed):
    base = per_map(table, against)
    rows = []
    arms = [a for a in table.arm.unique() if a != against]
    for pooled in (False, True):
        part_rows = []
        for setting in table.setting.unique():
            for k in (["all"] if pooled else sorted(table[table.setting == setting].seed.unique())):
                for arm in arms:
                    x = per_map(table, arm).loc[setting]
                    y = base.loc[setting]
                    if not pooled:
                        x, y = x.loc[k], y.loc[k]
                    part_rows.append({"setting": setting, "seed": k, "arm": arm, **difference_row(x, y, n_boot, seed)})
        frame = pd.DataFrame(part_rows)
        names = [f"{r.setting} / {r.seed} / {r.arm}" for r in frame.itertuples()]
        frame["Holm p"] = stats.adjust(dict(zip(names, frame["sign-flip p"])), names).to_numpy()
        rows.append(frame)
    return pd.concat(rows, ignore_index=True)


# ----------------------------------------------------------------------------- what the numbers show

def _interval(est, low, high):
    return f"{est:+.3f} [95% CI {low:+.3f}, {high:+.3f}]"


def reward_findings(effects, pooled):
    """Sentences, computed from the tables, on the reward warm start across generators and seeds."""
    lines = []
    for variant, part in effects.groupby("variant", sort=False):
        every = pooled[(pooled.variant == variant) & (pooled.experiment_seed == "all")].iloc[0]
        below, above = int((part["CI high"] < 0).sum()), int((part["CI low"] > 0).sum())
        lines.append(
            f"Reward generator `{variant}`: prior - scratch won fraction over {len(part)} units "
            f"({part.gan_seed.nunique()} GAN seeds x {part.experiment_seed.nunique()} experiment seeds) ranges from "
            f"{part['won fraction difference'].min():+.3f} to {part['won fraction difference'].max():+.3f}; "
            f"its interval lies below 0 in {below} of them and above 0 in {above}; pooled over "
            f"{int(every['GAN seeds'])} GAN seeds x {int(every['maps'])} maps: "
            f"{_interval(every['won fraction difference'], every['CI low'], every['CI high'])}.")
    return lines


def a2c_findings(effects, rates):
    """Sentences, computed from the tables, on the A2C warm starts across protocol seeds."""
    lines = []
    for setting in effects.setting.unique():
        std = rates[(rates.setting == setting) & (rates.arm == "standard")]["solved rate"]
        lines.append(f"Setting `{setting}`: standard A2C solves {std.min():.0%} to {std.max():.0%} of its runs "
                     f"across {len(std)} protocol seeds.")
        for arm, part in effects[effects.setting == setting].groupby("arm", sort=False):
            seeds, every = part[part.seed != "all"], part[part.seed == "all"].iloc[0]
            lines.append(
                f"  {arm} - standard: {int((seeds['solved-rate difference'] < 0).sum())} of {len(seeds)} seeds "
                f"below 0; pooled over {int(every['maps'])} maps: "
                f"{_interval(every['solved-rate difference'], every['CI low'], every['CI high'])}, "
                f"Holm p = {every['Holm p']:.2g}.")
    return lines


def cost_line(table, wall_seconds, what):
    """One line on a sweep just run (:func:`helpers.run.sweeps.run_sweep`'s table): its units, how many
    were resumed, its wall time and the unit time of the units run now (the sum of their run
    times, i.e. their CPU time with one thread per worker)."""
    n, resumed, busy = table.attrs["units"], table.attrs["resumed"], table.attrs["run_seconds"]
    line = f"{what}: {n} units ({resumed} resumed from the sweep folder), {wall_seconds:.0f} s wall"
    if n > resumed:
        line += (f"; the {n - resumed} units run now took {busy:.0f} s of unit time, "
                 f"{busy / max(wall_seconds, 1e-9):.2f} workers busy on average")
    return line


# ----------------------------------------------------------------------------- the README

def _signed(v):
    return f"{v:+.3f}"


def _to(low, high):
    """An interval as a table cell: 'low to high'."""
    return f"{_signed(low)} to {_signed(high)}"


def reward_readme_table(effects, pooled):
    """Per variant and experiment seed (and ``all``): the pooled prior - scratch difference with its
    seeds x maps interval, and how many units' own intervals (``effects``) lie below or above 0."""
    rows = []
    for _, r in pooled.sort_values("variant", kind="stable").iterrows():
        units = effects[effects.variant == r["variant"]]
        if r["experiment_seed"] != "all":
            units = units[units.experiment_seed.astype(str) == str(r["experiment_seed"])]
        rows.append({"generator": f"`{r['variant']}`", "experiment seed": r["experiment_seed"],
                     "GAN seeds x maps": f"{r['GAN seeds']} x {r['maps']}",
                     "prior - scratch, won fraction": _signed(r["won fraction difference"]),
                     "95% CI": _to(r["CI low"], r["CI high"]),
                     "units": len(units), "unit CI below 0": int((units["CI high"] < 0).sum()),
                     "unit CI above 0": int((units["CI low"] > 0).sum())})
    return pd.DataFrame(rows)


def a2c_readme_table(table, effects, alpha=0.05):
    """Per setting and warm-start arm, pooled over every protocol seed's maps: both solved rates,
    the difference with its interval over maps and Holm p (the pooled family), and over the seeds
    how many differences are below 0 and how many per-seed rows are Holm-significant."""
    rows = []
    pooled = effects.seed.astype(str) == "all"
    for _, r in effects[pooled].iterrows():
        seeds = effects[~pooled & (effects.setting == r["setting"]) & (effects.arm == r["arm"])]
        rows.append({"setting": f"`{r['setting']}`", "arm": r["arm"],
                     "standard solved": f"{per_map(table, 'standard').loc[r['setting']].mean():.3f}",
                     "arm solved": f"{per_map(table, r['arm']).loc[r['setting']].mean():.3f}",
                     "maps": r["maps"], "arm - standard": _signed(r["solved-rate difference"]),
                     "95% CI": _to(r["CI low"], r["CI high"]),
                     "Holm p": f"{r['Holm p']:.2g}",
                     "seeds below 0": f"{int((seeds['solved-rate difference'] < 0).sum())} of {len(seeds)}",
                     f"seeds Holm p < {alpha}": int((seeds["Holm p"] < alpha).sum())})
    return pd.DataFrame(rows)


def readme_tables(results_dir, n_boot, seed):
    """Notebook 08's saved tables in ``results_dir`` and the views the README needs that the notebook
    does not save (the pooled reward effects, the A2C solved rates), with notebook 08's ``n_boot``
    and ``seed``: a dict of DataFrames."""
    from pathlib import Path

    from helpers.artifacts import load_csv

    results_dir = Path(results_dir)
    out = {name: load_csv(results_dir / f"08_{name}.csv")
           for name in ("reward_sweep", "reward_effects", "a2c_sweep", "a2c_effects")}
    out["reward_pooled"] = reward_pooled(out["reward_sweep"], n_boot, seed)
    out["a2c_rates"] = a2c_rates(out["a2c_sweep"], n_boot, seed)
    return out


def readme_section(results_dir, n_boot, seed):
    """The README's sweep results (markdown blocks, like ``helpers.run.readme.reward_section``) from
    :func:`readme_tables`."""
    from helpers.markdown import frame_markdown

    t = readme_tables(results_dir, n_boot, seed)
    r_effects, a2c = t["reward_effects"], t["a2c_sweep"]
    maps_per_unit = a2c.groupby(["setting", "seed"]).map.nunique().iloc[0]

    def table(frame):
        return frame_markdown(frame.set_index(frame.columns[0]).rename_axis(None))

    return [
        "### Across seeds (notebook 08)",
        f"The reward warm start with every generator of notebook 02 ({r_effects.variant.nunique()} variants x "
        f"{r_effects.gan_seed.nunique()} GAN seeds) at {r_effects.experiment_seed.nunique()} new experiment seeds, "
        f"{int(r_effects.repeats.iloc[0])} maps each; prior minus scratch in won fraction. A unit is one generator "
        "at one experiment seed; the pooled interval resamples GAN seeds and maps.",
        table(reward_readme_table(r_effects, t["reward_pooled"])),
        f"The A2C protocol of notebook 05 (4 arms x {int(a2c.runs.iloc[0])} runs on each of {maps_per_unit} maps) "
        f"under {a2c.setting.nunique()} named settings at {a2c.seed.nunique()} new protocol seeds; each warm-start "
        "arm minus standard A2C in solved rate, paired by map, pooled over the maps of every seed (Holm over the "
        "pooled rows; the per-seed rows are their own family).",
        table(a2c_readme_table(a2c, t["a2c_effects"])),
        "Per unit and map: `results/08_reward_sweep.csv`, `results/08_a2c_sweep.csv`; per unit and seed with "
        "intervals and Holm p: `results/08_reward_effects.csv`, `results/08_a2c_effects.csv`; figures of the "
        "effect across seeds: `results/08_sweeps.ipynb`.",
    ]


def readme_findings(results_dir, n_boot, seed):
    """The README's findings on notebook 08 (markdown bullet lines): :func:`reward_findings` and
    :func:`a2c_findings` on :func:`readme_tables`."""
    t = readme_tables(results_dir, n_boot, seed)
    lines = (reward_findings(t["reward_effects"], t["reward_pooled"])
             + a2c_findings(t["a2c_effects"], t["a2c_rates"]))
    return [("    - " if line.startswith("  ") else "  - ") + line.strip() for line in lines]
