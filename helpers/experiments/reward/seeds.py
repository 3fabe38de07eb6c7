"""The reward warm start across reward generators and their GAN training seeds (notebooks 02, 04, 08).

Notebook 02 saves a generator per variant and GAN seed, listed with their sha256 in a manifest; notebook 04
runs its protocol once per generator (:func:`effect_for`) on the same maps. Effects (prior - scratch) per
generator and seed (:func:`effect_table`) and pooled per variant over seeds x maps (:func:`pooled_effects`),
as records of :mod:`helpers.comparison`.
"""

import numpy as np
import pandas as pd
from scipy import stats as sps

from helpers import comparison as cmp, stats
from helpers.artifacts import ArtifactError, digest, load_csv, producer_hint, save_csv
from helpers.experiments.reward.goals import generator_sampler
from helpers.experiments.reward.protocol import run_experiment, runs_frame
from helpers.experiments.reward.tables import METRICS, finite_means
from helpers.learners.qlearning import QSettings
from helpers.paths import relative, repo_path
from helpers.seeds import stream

MANIFEST = "models/reward_generators.csv"
GENERATOR_DIR = "models/reward_generators"
MANIFEST_COLUMNS = ("variant", "gan_seed", "path", "sha256")


def generator_file(variant, gan_seed):
    """Where, inside a data folder, notebook 02 saves the generator of one variant and GAN seed."""
    return f"{GENERATOR_DIR}/{variant}_seed{int(gan_seed)}.keras"


def write_manifest(data_dir, saved):
    """Write (and return) the manifest of ``saved``, {(variant, gan seed): path in ``data_dir``}, with sha256s."""
    rows = [
        {"variant": v, "gan_seed": int(k), "path": p, "sha256": digest(f"{data_dir}/{p}")}
        for (v, k), p in saved.items()
    ]
    manifest = pd.DataFrame(rows, columns=MANIFEST_COLUMNS)
    save_csv(f"{data_dir}/{MANIFEST}", manifest)
    return manifest


def read_manifest(data_dir):
    """The manifest in ``data_dir``, each generator checked to exist with its sha256 (else an ArtifactError)."""
    path = f"{data_dir}/{MANIFEST}"
    manifest = load_csv(path)
    missing = [c for c in MANIFEST_COLUMNS if c not in manifest]
    if missing:
        raise ArtifactError(f"artifact {relative(repo_path(path))} lacks columns {missing}: {producer_hint(path)}")
    for row in manifest.itertuples():
        file = repo_path(f"{data_dir}/{row.path}")
        if not file.exists():
            raise ArtifactError(f"missing artifact {relative(file)} (listed in {MANIFEST}): {producer_hint(path)}")
        if digest(file) != row.sha256:
            raise ArtifactError(
                f"artifact {relative(file)} is not the one {MANIFEST} lists (sha256 differs): {producer_hint(path)}"
            )
    return manifest


def train_seed_generators(settings, data, gan_seeds, data_dir, trained=None, n_samples=1000, progress=None):
    """(per-seed metrics of ``n_samples`` samples drawn with seed ``gan seed + 1``, manifest): train every
    setting at every GAN seed on the scaled rewards ``data`` (unless in ``trained``, {(setting name, seed):
    generator}), save each generator (:func:`generator_file`) and list them in the manifest."""
    from helpers.experiments.gan_eval import reward_summary
    from helpers.generators.gans import fit_gan, sample_rewards, save_generator

    trained = dict(trained or {})
    rows, saved = [], {}
    for s in settings:
        for k in gan_seeds:
            generator = trained.get((s.name, k))
            if generator is None:
                generator = fit_gan("reward", s, data, k, progress=progress)[0].generator
            path = generator_file(s.name, k)
            save_generator(generator, f"{data_dir}/{path}")
            saved[(s.name, k)] = path
            metrics = reward_summary(sample_rewards(generator, n_samples, seed=stream(k, "GAN samples")))
            rows.append({"variant": s.name, "gan_seed": int(k), **metrics.to_dict()})
    return pd.DataFrame(rows), write_manifest(data_dir, saved)


def generator_label(data_dir, manifest, path="models/reward_generator.keras"):
    """The name of the generator at ``path`` in ``data_dir``: 'variant, GAN seed k' of the manifest
    entry with the same sha256 (the same bytes), else the path itself."""
    same = manifest[manifest["sha256"] == digest(f"{data_dir}/{path}")]
    if len(same):
        return f"`{same.iloc[0]['variant']}`, GAN seed {int(same.iloc[0]['gan_seed'])} (`{path}`)"
    return f"`{path}`"


def effect_for(
    generator_path, experiment_seed, n_repeats, settings=QSettings(), avoid_seeds=(), n_holes=7, progress=None
):
    """Notebook 04's per-repeat table (``runs_frame``) with the generator saved at ``generator_path``, at one
    experiment seed, with its path and prior - scratch ``d_won_fraction``, ``d_interactions_per_win``."""
    sampler = generator_sampler(generator_path)
    exp = run_experiment(
        sampler,
        n_repeats=n_repeats,
        seed=experiment_seed,
        settings=settings,
        n_holes=n_holes,
        avoid_seeds=avoid_seeds,
        progress=progress,
    )
    runs = runs_frame(exp)
    runs.insert(0, "generator", relative(repo_path(generator_path)))
    for metric in ("won_fraction", "interactions_per_win"):
        runs[f"d_{metric}"] = stats.differences(runs[f"{metric}_prior"], runs[f"{metric}_scratch"])
    return runs


def effect_records(runs, family, n_boot=9999, seed=0, **keys):
    """The prior - scratch records of one generator at one experiment seed (``runs``: one row per repeat, i.e.
    map): the won fraction (mean difference, sign-flip over maps, in ``family``; ``arm higher``: the maps where
    the prior's is higher) and interactions per win (median difference, interval only: a cost can be inf)."""
    x, y = runs["won_fraction_prior"], runs["won_fraction_scratch"]
    won = cmp.paired(
        x,
        y,
        outcome=METRICS["won_fraction"],
        arm="prior",
        baseline="scratch",
        family=family,
        n_boot=n_boot,
        seed=seed,
        **keys,
    )
    cost = cmp.paired(
        runs["interactions_per_win_prior"],
        runs["interactions_per_win_scratch"],
        family="",
        outcome=METRICS["interactions_per_win"],
        arm="prior",
        baseline="scratch",
        statistic=np.median,
        test="none",
        n_boot=n_boot,
        seed=seed,
        **keys,
    )
    return [{**won, "arm higher": int((x > y).sum())}, {**cost, "arm higher": np.nan}]


def effect_table(runs, keys=("variant", "gan_seed"), family="prior - scratch per generator", n_boot=9999, seed=0):
    """:func:`effect_records` per group of ``keys`` (by default generator variant and GAN seed), Holm over
    the won-fraction rows of every group (``family``)."""
    rows = [
        r
        for k, g in runs.groupby(list(keys), sort=False)
        for r in effect_records(g, family, n_boot, seed, **dict(zip(keys, k)))
    ]
    return cmp.holm(finite_means(pd.DataFrame(rows)[[*keys, *cmp.RECORD, "arm higher"]]))


def seed_map_grid(runs, column):
    """(n seeds, n maps) array of ``column`` for one generator variant, rows in seed order (a ValueError
    unless every seed played the same maps)."""
    grid = runs.pivot(index="gan_seed", columns="map_seed", values=column)
    if grid.isna().any().any():
        raise ValueError(f"the seeds did not all play the same maps: pool {column} only over a crossed grid")
    return grid.to_numpy(float)


def two_way_bootstrap(grid, statistic=np.mean, n_boot=9999, level=0.95, seed=0):
    """Estimate(statistic over the grid, low, high): percentile interval from resampling the rows (seeds)
    and the columns (maps) of ``grid`` independently (the pigeonhole bootstrap of a crossed design)."""
    grid = np.asarray(grid, dtype=float)

    def over_grid(rows, cols, axis=-1):
        picked = grid[rows[..., :, None], cols[..., None, :]]  # (..., n rows, n cols)
        return statistic(picked.reshape(*picked.shape[:-2], -1), axis=-1)

    point = float(statistic(grid.reshape(-1)))
    with np.errstate(invalid="ignore"):
        res = sps.bootstrap(
            (np.arange(grid.shape[0]), np.arange(grid.shape[1])),
            over_grid,
            paired=False,
            vectorized=True,
            n_resamples=n_boot,
            confidence_level=level,
            method="percentile",
            rng=np.random.default_rng(seed),
        )
    return stats.Estimate(point, float(res.confidence_interval.low), float(res.confidence_interval.high))


def pooled_effects(runs, n_boot=9999, seed=0):
    """Per generator variant, pooled over every GAN seed and map: prior - scratch records with the interval of
    :func:`two_way_bootstrap` and no test, of the won fraction (mean; with the spread and range of the per-seed
    effects) and of interactions per win (median)."""
    rows = []
    for variant, part in runs.groupby("variant", sort=False):
        per_seed = seed_map_grid(part, "d_won_fraction").mean(axis=1)
        spread = {
            "seed effects: sd": per_seed.std(ddof=1) if len(per_seed) > 1 else np.nan,
            "seed effects: min": per_seed.min(),
            "seed effects: max": per_seed.max(),
        }
        for metric, statistic in (("won_fraction", np.mean), ("interactions_per_win", np.median)):
            grid = seed_map_grid(part, f"d_{metric}")
            x, y = (part[f"{metric}_{arm}"].to_numpy(float) for arm in ("prior", "scratch"))
            rows.append(
                {
                    "variant": variant,
                    **dict.fromkeys(cmp.RECORD, np.nan),
                    "family": "",
                    "endpoint": "secondary",
                    "outcome": METRICS[metric],
                    "arm": "prior",
                    "baseline": "scratch",
                    "maps": grid.shape[1],
                    "runs per map": 1,
                    "arm mean": np.mean(x),
                    "baseline mean": np.mean(y),
                    **two_way_bootstrap(grid, statistic, n_boot, seed=seed)._asdict(),
                    "test": cmp.TESTS["none"][1],
                    "GAN seeds": grid.shape[0],
                    **(spread if metric == "won_fraction" else {}),
                }
            )
    return cmp.holm(finite_means(pd.DataFrame(rows)))


def effects_frame(effects, pooled):
    """The per-seed and pooled effects in one table (``level`` says which), as saved by notebook 04."""
    frame = pd.concat(
        [effects.assign(level="GAN seed"), pooled.assign(level="pooled", gan_seed="all")], ignore_index=True
    )
    return frame[["variant", "gan_seed", "level", *[c for c in frame if c not in ("variant", "gan_seed", "level")]]]
