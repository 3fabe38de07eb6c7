"""The reward warm start across reward generators and their GAN training seeds (notebooks 02, 04, 08).

Notebook 02 saves a generator per variant and GAN seed and lists them in a manifest with their sha256;
notebook 04 runs its protocol once per listed generator at one experiment seed (:func:`effect_for`), so
every generator meets the same target maps. Effects are prior - scratch per repeat (one target map):
per generator and seed with intervals over the maps (:func:`effect_table`), and pooled per variant with
the crossed seeds x maps bootstrap (:func:`pooled_effects`, :func:`two_way_bootstrap`).
"""
import numpy as np
import pandas as pd
from scipy import stats as sps

from helpers import stats
from helpers.artifacts import ArtifactError, digest, load_csv, producer_hint, save_csv
from helpers.paths import relative, repo_path
from helpers.learners.qlearning import QSettings
from helpers.experiments.reward.goals import generator_sampler
from helpers.experiments.reward.protocol import run_experiment, runs_frame

MANIFEST = "models/reward_generators.csv"
GENERATOR_DIR = "models/reward_generators"
MANIFEST_COLUMNS = ("variant", "gan_seed", "path", "sha256")


# ----------------------------------------------------------------------------- the generators (notebook 02)

def generator_file(variant, gan_seed):
    """Where, inside a data folder, notebook 02 saves the generator of one variant and GAN seed."""
    return f"{GENERATOR_DIR}/{variant}_seed{int(gan_seed)}.keras"


def write_manifest(data_dir, saved):
    """Write the manifest of the generators in ``saved`` ({(variant, gan seed): path inside
    ``data_dir``}), each with the sha256 of its file; returns the manifest as a DataFrame."""
    rows = [{"variant": v, "gan_seed": int(k), "path": p, "sha256": digest(f"{data_dir}/{p}")}
            for (v, k), p in saved.items()]
    manifest = pd.DataFrame(rows, columns=MANIFEST_COLUMNS)
    save_csv(f"{data_dir}/{MANIFEST}", manifest)
    return manifest


def read_manifest(data_dir):
    """The manifest in ``data_dir``, each generator checked to exist with the recorded sha256
    (a one-line ArtifactError naming notebook 02 otherwise)."""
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
            raise ArtifactError(f"artifact {relative(file)} is not the one {MANIFEST} lists (sha256 differs): "
                                f"{producer_hint(path)}")
    return manifest


# ----------------------------------------------------------------------------- one unit of work (notebook 04)

def effect_for(generator_path, experiment_seed, n_repeats, settings=QSettings(), avoid_seeds=(), n_holes=7,
               progress=None):
    """Notebook 04's protocol with the reward generator saved at ``generator_path``, at one experiment
    seed: the per-repeat table (:func:`helpers.experiments.reward.protocol.runs_frame`) with the generator's
    path and the prior - scratch differences ``d_won_fraction``, ``d_interactions_per_win`` (inf - inf is 0)."""
    sampler = generator_sampler(generator_path)
    exp = run_experiment(sampler, n_repeats=n_repeats, seed=experiment_seed, settings=settings,
                         n_holes=n_holes, avoid_seeds=avoid_seeds, progress=progress)
    runs = runs_frame(exp)
    runs.insert(0, "generator", relative(repo_path(generator_path)))
    for metric in ("won_fraction", "interactions_per_win"):
        runs[f"d_{metric}"] = stats.differences(runs[f"{metric}_prior"], runs[f"{metric}_scratch"])
    return runs


# ----------------------------------------------------------------------------- per generator and seed

def effect_row(runs, n_boot=9999, seed=0):
    """The prior - scratch effect of one generator at one experiment seed (one row of runs per repeat)."""
    won = stats.paired_difference(runs["won_fraction_prior"], runs["won_fraction_scratch"], np.mean, n_boot,
                                  seed=seed)
    test = stats.sign_flip_test(runs["won_fraction_prior"], runs["won_fraction_scratch"], seed=seed)
    d_cost = stats.differences(runs["interactions_per_win_prior"], runs["interactions_per_win_scratch"])
    cost = stats.bootstrap(d_cost, np.median, n_boot=n_boot, seed=seed)
    return {"repeats": len(runs), "won fraction, scratch": runs["won_fraction_scratch"].mean(),
            "won fraction, prior": runs["won_fraction_prior"].mean(),
            "prior better": int((runs["won_fraction_prior"] > runs["won_fraction_scratch"]).sum()),
            "won fraction difference": won.estimate, "CI low": won.low, "CI high": won.high,
            "sign-flip p": test.pvalue,
            "interactions per win, median difference": cost.estimate,
            "interactions CI low": cost.low, "interactions CI high": cost.high}


def effect_table(runs, keys=("variant", "gan_seed"), n_boot=9999, seed=0):
    """One :func:`effect_row` per group of ``keys`` (by default generator variant and GAN seed),
    with the Holm-adjusted sign-flip p over the family of every row of the table."""
    rows = [{**dict(zip(keys, k if isinstance(k, tuple) else (k,))), **effect_row(g, n_boot, seed)}
            for k, g in runs.groupby(list(keys), sort=False)]
    table = pd.DataFrame(rows)
    names = [" / ".join(str(r[k]) for k in keys) for _, r in table.iterrows()]
    table["Holm p"] = stats.adjust(dict(zip(names, table["sign-flip p"])), names).to_numpy()
    return table


# ----------------------------------------------------------------------------- pooled over seeds

def seed_map_grid(runs, column, seed_key="gan_seed", map_key="map_seed"):
    """(n seeds, n maps) array of ``column`` for one generator variant, rows in seed order; every
    seed must have played the same maps (a ValueError otherwise)."""
    grid = runs.pivot(index=seed_key, columns=map_key, values=column)
    if grid.isna().any().any():
        raise ValueError(f"the seeds did not all play the same maps: pool {column} only over a crossed grid")
    return grid.to_numpy(float)


def two_way_bootstrap(grid, statistic=np.mean, n_boot=9999, level=0.95, seed=0):
    """Estimate(statistic over the grid, low, high): percentile interval from resampling the rows
    (seeds) and the columns (maps) of ``grid`` independently, with replacement (the pigeonhole
    bootstrap of a crossed two-factor design; :func:`scipy.stats.bootstrap`, two samples)."""
    grid = np.asarray(grid, dtype=float)

    def over_grid(rows, cols, axis=-1):
        picked = grid[rows[..., :, None], cols[..., None, :]]  # (..., n rows, n cols)
        return statistic(picked.reshape(*picked.shape[:-2], -1), axis=-1)

    point = float(statistic(grid.reshape(-1)))
    with np.errstate(invalid="ignore"):
        res = sps.bootstrap((np.arange(grid.shape[0]), np.arange(grid.shape[1])), over_grid, paired=False,
                            vectorized=True, n_resamples=n_boot, confidence_level=level, method="percentile",
                            rng=np.random.default_rng(seed))
    return stats.Estimate(point, float(res.confidence_interval.low), float(res.confidence_interval.high))


def pooled_effects(runs, n_boot=9999, seed=0):
    """Per generator variant: the won-fraction difference (prior - scratch) averaged over every
    GAN seed and map, with its two-way (seeds x maps) bootstrap interval, the per-seed effects'
    mean, spread and range, and the median interactions-per-win difference over the grid."""
    rows = []
    for variant, part in runs.groupby("variant", sort=False):
        won = seed_map_grid(part, "d_won_fraction")
        per_seed = won.mean(axis=1)
        est = two_way_bootstrap(won, np.mean, n_boot, seed=seed)
        cost = two_way_bootstrap(seed_map_grid(part, "d_interactions_per_win"), np.median, n_boot, seed=seed)
        rows.append({"variant": variant, "GAN seeds": won.shape[0], "maps": won.shape[1],
                     "won fraction difference": est.estimate, "CI low": est.low, "CI high": est.high,
                     "seed effects: sd": per_seed.std(ddof=1) if len(per_seed) > 1 else np.nan,
                     "seed effects: min": per_seed.min(), "seed effects: max": per_seed.max(),
                     "interactions per win, median difference": cost.estimate,
                     "interactions CI low": cost.low, "interactions CI high": cost.high})
    return pd.DataFrame(rows)


def effects_frame(effects, pooled):
    """The per-seed and pooled effects in one table (``level`` says which), as saved by notebook 04."""
    return pd.concat([effects.assign(level="GAN seed"), pooled.assign(level="pooled", gan_seed="all")],
                     ignore_index=True)


# ----------------------------------------------------------------------------- training them (notebook 02)

def train_seed_generators(settings, data, gan_seeds, data_dir, trained=None, n_samples=1000, progress=None):
    """Train every setting in ``settings`` at every seed of ``gan_seeds`` on the scaled rewards
    ``data``, save each generator (:func:`generator_file`) and list them in the manifest.

    ``trained`` ({(setting name, seed): generator}) holds runs already made, which are saved as they
    are instead of being trained again. Returns (per-seed metrics of ``n_samples`` samples drawn
    with seed ``gan seed + 1``, manifest)."""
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
            metrics = reward_summary(sample_rewards(generator, n_samples, seed=k + 1))
            rows.append({"variant": s.name, "gan_seed": int(k), **metrics.to_dict()})
    return pd.DataFrame(rows), write_manifest(data_dir, saved)


def generator_label(data_dir, manifest, path="models/reward_generator.keras"):
    """The name of the generator at ``path`` in ``data_dir``: 'variant, GAN seed k' of the manifest
    entry with the same sha256 (the same bytes), else the path itself."""
    same = manifest[manifest["sha256"] == digest(f"{data_dir}/{path}")]
    if len(same):
        return f"`{same.iloc[0]['variant']}`, GAN seed {int(same.iloc[0]['gan_seed'])} (`{path}`)"
    return f"`{path}`"
