"""Check that a refactor of the reward experiment and of the GAN metrics leaves their tables unchanged.

    .venv/bin/python tests/reward_runs_unchanged.py --write /tmp/before    # on the old code
    .venv/bin/python tests/reward_runs_unchanged.py --compare /tmp/before  # on the new code

Three small tables, through the public functions only:

* ``reward_runs.csv``: the per-repeat table of notebook 04's protocol, 10 repeats of 60 episodes,
  once with the one-hot stand-in sampler and once with the committed reward generator;
* ``reward_tables.csv``: tables 4.1 and 4.2 (the describe() rows) of those runs;
* ``gan_metrics.csv``: notebook 03's policy metrics (route validity, direction, held-out solve
  rate, novelty ...) and notebook 02's reward metrics on fixed samples.

--compare fails, naming the first differing column, unless every column of each old table is
equal in the new one (new columns are allowed). It checked the split of helpers/experiments/reward/protocol.py
(commit "Reward experiment split by concern"): written before, compared equal after, with the old
seeded map draw still in place. The switch to helpers.env.maps.target_maps in the same commit then
changes the maps, as intended, so tables written before that commit no longer compare equal.
"""

import argparse
import sys
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from helpers.artifacts import load_npz  # noqa: E402
from helpers.experiments import gan_eval as gm  # noqa: E402
from helpers.experiments.reward import protocol as rx  # noqa: E402
from helpers.learners.qlearning import QSettings  # noqa: E402
from helpers.paths import repo_path  # noqa: E402
from unchanged import first_difference  # noqa: E402

SEED, N_REPEATS, SETTINGS = 5, 10, QSettings(n_episodes=60)


def stand_in():
    try:
        from reward_stand_in import one_hot_sampler
    except ImportError:
        one_hot_sampler = rx.one_hot_sampler
    return one_hot_sampler


def gan_sampler(data_dir):
    try:
        from helpers.experiments.reward.goals import gan_sampler as sampler
    except ImportError:
        sampler = rx.gan_sampler
    return sampler(data_dir)


def paper_tables(runs):
    try:
        from helpers.experiments.reward.tables import paper_tables as tables
    except ImportError:
        tables = rx.paper_tables
    return tables(runs)


def reward_runs():
    frames = []
    for name, sampler in (("stand-in", stand_in()), ("gan", gan_sampler(repo_path("data")))):
        runs = rx.runs_frame(rx.run_experiment(sampler, n_repeats=N_REPEATS, seed=SEED, settings=SETTINGS))
        frames.append(runs.drop(columns=[c for c in ("generator",) if c in runs]).assign(sampler=name))
    return pd.concat(frames, ignore_index=True)


def reward_tables(runs):
    rows = []
    for name, part in runs.groupby("sampler"):
        for key, table in paper_tables(part).items():
            flat = table.copy()
            flat.columns = [" / ".join(c) for c in flat.columns]
            rows.append(flat.assign(sampler=name, table=key).reset_index(names="row"))
    return pd.concat(rows, ignore_index=True)


def gan_metrics():
    from helpers.generators.gans import load_generator, sample_policies, sample_rewards

    tasks = load_npz(repo_path("data") / "tasks.npz", keys=("policy", "maps", "reward"))
    heldout = gm.held_out_maps(10, exclude_maps=tasks["maps"])
    policies = {
        "training": tasks["policy"][:200],
        "independent": gm.independent_columns(tasks["policy"], 200, seed=1),
        "gan": sample_policies(load_generator(repo_path("data/models/policy_generator.keras")), 200, seed=3),
    }
    table = {k: gm.policy_summary(p, tasks["policy"], tasks["maps"], heldout) for k, p in policies.items()}
    rewards = sample_rewards(load_generator(repo_path("data/models/reward_generator.keras")), 300, seed=4)
    table["reward gan"] = gm.reward_summary(rewards)
    validity = gm.route_validity(policies["gan"])
    table["gan validity"] = pd.Series(validity.reshape(-1)[:200]).rename(lambda i: f"validity {i}")
    return pd.DataFrame(table).reset_index(names="metric")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--write")
    group.add_argument("--compare")
    args = parser.parse_args()
    runs = reward_runs()
    tables = {"reward_runs.csv": runs, "reward_tables.csv": reward_tables(runs), "gan_metrics.csv": gan_metrics()}
    if args.write:
        Path(args.write).mkdir(parents=True, exist_ok=True)
        for name, frame in tables.items():
            frame.to_csv(Path(args.write) / name, index=False)
        print(f"wrote {', '.join(tables)} to {args.write}")
        return
    for name, frame in tables.items():
        old = pd.read_csv(Path(args.compare) / name)
        column, new = first_difference(old, frame)
        if column is not None:
            sys.exit(f"{name}: tables differ in column {column!r}")
        print(
            f"{name}: equal, {len(old)} rows, all {len(old.columns)} columns of the old table "
            f"(new columns: {[c for c in new.columns if c not in old.columns]})"
        )


if __name__ == "__main__":
    main()
