"""The warm-start sources that notebook 10 trains in each world, saved for notebook 11.

Per world, under ``<data_dir>/models/harder/<side>x<side>_<holes>/``:

* ``generator.keras``: the best generator source's model (chosen on the world's validation maps);
* ``supervised.keras`` and ``supervised_second_seed.keras``: its same-build baseline, at the first
  seed and at the second;
* ``sources.csv``: each role's model key and the head its policies are read through;
* ``maps.npz``: the world's training, validation and held-out maps with their goal edges, so that
  notebook 11 can draw maps disjoint by content from every map these models were trained or chosen on.
"""

from pathlib import Path

import numpy as np
import pandas as pd

from helpers.artifacts import load_csv, load_npz, require, save_csv, save_npz
from helpers.paths import repo_path

ROLES = {  # role: its file
    "generator": "generator.keras",
    "supervised": "supervised.keras",
    "supervised, second seed": "supervised_second_seed.keras",
}
MAP_SETS = ("train", "validation", "held-out")


def folder(data_dir, world_name: str) -> Path:
    """The folder of one world's sources ("16x16/28" -> models/harder/16x16_28)."""
    return Path(data_dir) / "models" / "harder" / world_name.replace("/", "_")


def save(data_dir, world_name: str, fitted: dict, keys: dict, heads: dict, sets: dict) -> Path:
    """Write one world's sources: ``fitted`` {role: Fitted of helpers.experiments.conditional.protocol},
    ``keys`` and ``heads`` {role: model key / head}, ``sets`` {map set: (maps, goal edges)}."""
    from helpers.experiments.conditional.protocol import write_model

    out = folder(data_dir, world_name)
    for role, name in ROLES.items():
        write_model(fitted[role], "generator", out / name)
    save_csv(
        out / "sources.csv",
        pd.DataFrame({"role": list(ROLES), "model": [keys[r] for r in ROLES], "head": [heads[r] for r in ROLES]}),
    )
    arrays = {}
    for name in MAP_SETS:
        maps, edges = sets[name]
        arrays[f"{name} maps"], arrays[f"{name} edges"] = np.asarray(maps, "<U1"), np.asarray(edges, "<U6")
    save_npz(out / "maps.npz", **arrays)
    return out


def keep_only(data_dir, world_names) -> None:
    """Delete the folders of worlds other than ``world_names`` under ``models/harder/``: sources an earlier
    run wrote for another roster of worlds must not sit beside this run's as if it had made them."""
    import shutil

    keep = {folder(data_dir, name).name for name in world_names}
    root = repo_path(Path(data_dir) / "models" / "harder")
    for old in root.glob("*") if root.exists() else ():
        if old.is_dir() and old.name not in keep:
            shutil.rmtree(old)


def load(input_dir, world_name: str):
    """One world's sources: ({role: Keras model}, {role: head}, {map set: (maps, goal edges)})."""
    from helpers.generators.gans import load_generator

    where = folder(input_dir, world_name)
    table = load_csv(require(where / "sources.csv")).set_index("role")
    missing = [r for r in ROLES if r not in table.index]
    if missing:
        raise ValueError(f"{where / 'sources.csv'} lacks the roles {missing}: rerun notebook 10")
    models = {role: load_generator(require(where / name)) for role, name in ROLES.items()}
    arrays = load_npz(where / "maps.npz", keys=[f"{s} {k}" for s in MAP_SETS for k in ("maps", "edges")])
    sets = {s: (arrays[f"{s} maps"], arrays[f"{s} edges"]) for s in MAP_SETS}
    return models, table["head"].to_dict(), sets
