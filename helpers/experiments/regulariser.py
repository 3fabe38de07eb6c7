"""Notebook 07's discriminator regulariser: A2C with the penalty -lambda log D(pi) of a trained
discriminator (:mod:`helpers.learners.a2c.regulariser`), the unconditional D of notebook 03 or the
conditional D of notebook 06, and the wrong-map control (the conditional D given another target map's
planes, :func:`donor_maps`). It holds the readiness check, the discriminators as learner inputs, the
regularised runs and the choice of lambda on the sweep maps; their map-level tests are
:func:`helpers.experiments.in_use.regulariser_tests` and :func:`~helpers.experiments.in_use.map_information_tests`."""

import numpy as np
import pandas as pd

from helpers import stats
from helpers.artifacts import require
from helpers.experiments.in_use import WRONG_MAP
from helpers.paths import repo_path

DISCRIMINATOR_FILES = {
    "unconditional D": ("models/policy_discriminator.keras", "notebooks/03_policy_gan.ipynb"),
    "conditional D": (
        "models/conditional/cgan_det_{size}_discriminator.keras",
        "notebooks/06_conditional_generators.ipynb",
    ),
}


def regulariser_ready(input_dir, size):
    """(ready, reasons): whether the learner has the regulariser hook and both discriminators are saved."""
    from helpers.learners.a2c.train import A2CSettings

    reasons = []
    if "disc_lambda" not in A2CSettings.__dataclass_fields__:
        reasons.append("helpers/learners/a2c/train.py has no discriminator regulariser (A2CSettings.disc_lambda)")
    for name, (path, producer) in DISCRIMINATOR_FILES.items():
        if not repo_path(f"{input_dir}/{path.format(size=size)}").exists():
            reasons.append(f"{name} is not saved: {producer} must save it as {path.format(size=size)}")
    return not reasons, reasons


def donor_maps(maps):
    """The wrong-map control's rule: target map i's discriminator is given the task planes of map
    (i + 1) mod n (a fixed derangement, no map keeps its own); a one-line error when there are fewer
    than 2 maps or a map is identical to its donor (the control would see its own map)."""
    maps = np.asarray(maps)
    if len(maps) < 2:
        raise ValueError(f"the wrong-map control needs at least 2 target maps, got {len(maps)}: raise n_maps")
    donors = (np.arange(len(maps)) + 1) % len(maps)
    same = np.flatnonzero((maps.reshape(len(maps), -1) == maps[donors].reshape(len(maps), -1)).all(axis=1))
    if len(same):
        raise ValueError(
            f"target maps {same.tolist()} are identical to their donor map (i + 1) mod n: "
            f"the wrong-map control would see its own map; change seed or n_maps"
        )
    return donors


def discriminator_inputs(unconditional, conditional, maps, donors=None):
    """{name: learner inputs}: the unconditional D, the conditional D given each of ``maps``, and with
    ``donors`` (:func:`donor_maps`) the wrong-map control (:data:`WRONG_MAP`): the same conditional D,
    map i's learner given the planes of map ``donors[i]``."""
    from helpers.experiments.conditional.data import task_planes
    from helpers.learners.a2c.regulariser import learner_inputs

    tasks = task_planes(maps)
    out = {"unconditional D": learner_inputs(unconditional), "conditional D": learner_inputs(conditional, tasks)}
    if donors is not None:
        out[WRONG_MAP] = learner_inputs(conditional, tasks[np.asarray(donors)])
    return out


def load_discriminators(input_dir, size, maps, donors=None):
    """:func:`discriminator_inputs` of both saved discriminators (a missing file: an error naming its notebook)."""
    from helpers.generators.gans import load_generator

    files = {k: f"{input_dir}/{p.format(size=size)}" for k, (p, _) in DISCRIMINATOR_FILES.items()}
    return discriminator_inputs(
        load_generator(require(files["unconditional D"])), load_generator(require(files["conditional D"])), maps, donors
    )


def regularised_runs(maps, seeds, settings, discriminator, lam, setting_name, disc_name, workers=1):
    """Standard A2C (no warm start) with the regulariser -``lam`` log D(pi) of ``discriminator``
    (learner inputs), on every map with the run seeds ``seeds`` (n_maps, runs); one row per run."""
    from dataclasses import replace

    from helpers.env.frozenlake import tables_from_maps
    from helpers.learners.a2c.train import train_a2c

    n_maps, reps = seeds.shape
    map_idx, rep_idx = np.repeat(np.arange(n_maps), reps), np.tile(np.arange(reps), n_maps)
    w, sizes, biases = discriminator
    res = train_a2c(
        tables_from_maps(maps[map_idx]),
        seeds[map_idx, rep_idx],
        replace(settings, disc_lambda=float(lam)),
        discriminator=(w, sizes, biases[map_idx] if len(biases) == n_maps else biases),
        workers=workers,
    )
    return pd.DataFrame(
        {
            "setting": setting_name,
            "discriminator": disc_name,
            "lambda": lam,
            "map": map_idx,
            "rep": rep_idx,
            "episodes": res.episodes,
            "solved": res.solved,
            "diverged": res.diverged,
        }
    )


def chosen_lambdas(sweep, cap, n_boot, seed):
    """(chosen, table, per_map): per (setting, discriminator), the lambda with the lowest restricted
    mean on the sweep maps (ties to the smaller lambda); the sweep's table per (setting,
    discriminator, lambda) with map-bootstrap 95% intervals of the solved rate and the restricted
    mean; and its per-map table (runs, solved rate, restricted mean of each map)."""
    keys = ["setting", "discriminator", "lambda"]
    per_map = (
        sweep.groupby(keys + ["map"])
        .agg(
            runs=("solved", "size"),
            **{"solved rate": ("solved", "mean"), "restricted mean episodes": ("episodes", "mean")},
        )
        .reset_index()
    )
    rows = {}
    for key, g in sweep.groupby(keys):
        clusters = g["map"].to_numpy()
        rate = stats.bootstrap(g.solved.to_numpy(float), np.mean, clusters=clusters, n_boot=n_boot, seed=seed)
        rm = stats.bootstrap(g.episodes.to_numpy(float), np.mean, clusters=clusters, n_boot=n_boot, seed=seed)
        rows[key] = {
            "runs": len(g),
            "maps": g["map"].nunique(),
            "solved rate": g.solved.mean(),
            "solved low": rate.low,
            "solved high": rate.high,
            "restricted mean episodes": stats.restricted_mean(g.episodes, g.solved, cap),
            "restricted mean low": rm.low,
            "restricted mean high": rm.high,
        }
    table = pd.DataFrame(rows).T.rename_axis(keys).astype(float)
    best = (
        table.reset_index()
        .sort_values(["restricted mean episodes", "lambda"])
        .groupby(["setting", "discriminator"])
        .first()["lambda"]
    )
    return best, table, per_map
