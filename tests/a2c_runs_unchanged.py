"""Check that a refactor of the A2C code leaves the per-run table unchanged.

    .venv/bin/python tests/a2c_runs_unchanged.py --write /tmp/before.csv    # on the old code
    .venv/bin/python tests/a2c_runs_unchanged.py --compare /tmp/before.csv  # on the new code

A small protocol (6 maps, 2 runs per arm, all four arms, 150 episodes, warm start 40) under the
settings `dissertation` and `plain_sgd_sampled`, through the public protocol functions of
helpers.experiments.a2c.protocol. --compare fails, naming the first differing column, unless every
column of the old table is equal in the new one (new columns are allowed).
"""
import argparse
import sys
from dataclasses import replace
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from helpers.experiments.a2c import protocol as ax  # noqa: E402
from helpers.artifacts import load_npz  # noqa: E402
from helpers.generators.gans import load_generator  # noqa: E402
from helpers.paths import repo_path  # noqa: E402

SEED, N_MAPS, REPS = 5, 6, 2


def small_runs():
    tasks = load_npz(repo_path("data") / "tasks.npz", keys=("maps", "goal_edge", "seed", "policy"))
    generator = load_generator(repo_path("data") / "models" / "policy_generator.keras")
    maps, edges, map_seeds = ax.target_maps(N_MAPS, SEED, avoid_seeds=tasks["seed"])
    seeds = ax.run_seeds(N_MAPS, REPS, SEED)
    warm = {"gan": ax.gan_policies(generator, N_MAPS, REPS, SEED), "standard": None,
            "real": ax.real_policies(edges, tasks["policy"], tasks["goal_edge"], REPS, SEED),
            "random": ax.random_policies(N_MAPS, REPS, SEED)}
    frames = []
    for name in ("dissertation", "plain_sgd_sampled"):
        settings = replace(ax.SETTINGS[name], n_episodes=150, warm_start=40)
        frames.append(ax.run_protocol(maps, edges, map_seeds, warm, seeds, settings, name)[0])
    return pd.concat(frames, ignore_index=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--write")
    group.add_argument("--compare")
    args = parser.parse_args()
    runs = small_runs()
    if args.write:
        runs.to_csv(args.write, index=False)
        print(f"wrote {len(runs)} runs to {args.write}")
        return
    old, new = pd.read_csv(args.compare), pd.read_csv(pd.io.common.StringIO(runs.to_csv(index=False)))
    for column in old.columns:
        if column not in new or not old[column].equals(new[column]):
            sys.exit(f"runs differ in column {column!r}")
    print(f"equal: {len(old)} runs, all {len(old.columns)} columns of the old table "
          f"(new columns: {[c for c in new.columns if c not in old.columns]})")


if __name__ == "__main__":
    main()
