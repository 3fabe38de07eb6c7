"""Check that a refactor of the A2C code leaves the per-run table unchanged.

    .venv/bin/python tests/a2c_runs_unchanged.py --write /tmp/before.csv    # on the old code
    .venv/bin/python tests/a2c_runs_unchanged.py --compare /tmp/before.csv  # on the new code

A small protocol (6 maps, 2 runs per arm, all four arms, 150 episodes, warm start 40) under the
settings `dissertation` and `plain_sgd_sampled`, built twice: as notebook 05 builds it (its loop
over settings and arms, train_a2c per arm, protocol.arm_runs) and through protocol.run_protocol
(notebooks 07 and 08). --compare fails, naming the first differing column, unless every column of
the old table is equal in both new ones (new columns are allowed); --write writes the first.
"""

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from helpers.artifacts import load_npz  # noqa: E402
from helpers.env.frozenlake import N_STATES, tables_from_maps  # noqa: E402
from helpers.env.maps import target_maps  # noqa: E402
from helpers.experiments.a2c import protocol as ax  # noqa: E402
from helpers.generators.gans import load_generator  # noqa: E402
from helpers.learners.a2c.train import train_a2c  # noqa: E402
from helpers.paths import repo_path  # noqa: E402
from unchanged import first_difference  # noqa: E402  (tests/, the script's own folder)

SEED, N_MAPS, REPS = 5, 6, 2


def small_runs(through_protocol=False):
    tasks = load_npz(repo_path("data") / "tasks.npz", keys=("maps", "goal_edge", "seed", "policy"))
    generator = load_generator(repo_path("data") / "models" / "policy_generator.keras")
    maps, edges, map_seeds = target_maps(N_MAPS, SEED, avoid_seeds=tasks["seed"])
    seeds = ax.run_seeds(N_MAPS, REPS, SEED)
    warm = {
        "gan": ax.gan_policies(generator, N_MAPS, REPS, SEED),
        "standard": None,
        "real": ax.real_policies(edges, tasks["policy"], tasks["goal_edge"], REPS, SEED),
        "random": ax.random_policies(N_MAPS, REPS, SEED),
    }
    tables, frames = tables_from_maps(maps.repeat(REPS, axis=0)), []
    for name in ("dissertation", "plain_sgd_sampled"):
        settings = replace(ax.SETTINGS[name], n_episodes=150, warm_start=40)
        if through_protocol:
            frames.append(ax.run_protocol(maps, edges, map_seeds, warm, seeds, settings, name)[0])
            continue
        for arm, policy in warm.items():
            result = train_a2c(
                tables, seeds.ravel(), settings, None if policy is None else policy.reshape(-1, N_STATES)
            )
            frames.append(
                ax.arm_runs(result, tables, policy, seeds, edges, map_seeds, name, arm, settings.max_eval_steps)
            )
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
    old = pd.read_csv(args.compare)
    for how, table in (("notebook 05's loop", runs), ("run_protocol", small_runs(through_protocol=True))):
        column, new = first_difference(old, table)
        if column is not None:
            sys.exit(f"runs differ in column {column!r} ({how})")
        print(
            f"equal ({how}): {len(old)} runs, all {len(old.columns)} columns of the old table "
            f"(new columns: {[c for c in new.columns if c not in old.columns]})"
        )


if __name__ == "__main__":
    main()
