"""Time the reward warm-start experiment at the paper profile, controls included.

    .venv/bin/python benchmarks/reward_experiment.py [--data-dir data]

Uses the parameters of notebook 04's paper profile (helpers/run/pipeline.py), the training maps'
seeds in ``data_dir/tasks.npz`` and the trained reward generator in ``data_dir``: one run of the
protocol with ``models/reward_generator.keras`` (what notebook 04's tables take), its paired
tests, and one unit of the across-generator view (:func:`helpers.experiments.reward.seeds.effect_for`), which
notebook 04 repeats once per generator in notebook 02's manifest. Target: at most 60 s for the
first on the 2-core machine; the figures vary with load.
"""

import argparse
import time

from helpers.artifacts import load_npz
from helpers.experiments.reward import protocol as rx, seeds as rs, tables as rt
from helpers.experiments.reward.goals import GENERATOR_PATH, gan_sampler
from helpers.learners.qlearning import QSettings
from helpers.run.pipeline import resolved_parameters

TARGET_SECONDS = 60.0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data-dir", default="data")
    args = parser.parse_args(argv)
    params = resolved_parameters("04_reward_warm_start.ipynb", "paper")  # the notebook's own values
    settings = QSettings(
        n_episodes=params["n_episodes"],
        alpha=params["alpha"],
        gamma=params["gamma"],
        max_steps=params["max_steps"],
        eps_start=params["eps_start"],
    )
    avoid = load_npz(f"{args.data_dir}/tasks.npz", keys=["seed"])["seed"]

    start = time.perf_counter()
    sampler = gan_sampler(args.data_dir)
    loaded = time.perf_counter()
    exp = rx.run_experiment(
        sampler, n_repeats=params["n_repeats"], seed=params["seed"], settings=settings, avoid_seeds=avoid
    )
    ran = time.perf_counter()
    runs = rx.runs_frame(exp)
    rt.comparisons(runs, seed=params["seed"], n_boot=params["n_boot"])
    done = time.perf_counter()
    rs.effect_for(f"{args.data_dir}/{GENERATOR_PATH}", params["seed"], params["n_repeats"], settings, avoid)
    unit = time.perf_counter() - done

    steps = sum(int(exp.steps[a].sum()) for a in rx.ARMS)
    print(f"sampler: reward GAN from {args.data_dir} (loaded in {loaded - start:.1f} s)")
    print(
        f"{params['n_repeats']} repeats x {len(rx.ARMS)} runs x {settings.n_episodes} episodes "
        f"= {steps:,} environment steps"
    )
    print(f"protocol + Q-learning: {ran - loaded:.1f} s; metrics + paired tests: {done - ran:.1f} s")
    total = done - loaded
    print(
        f"total (without loading the generator): {total:.1f} s; target <= {TARGET_SECONDS:.0f} s: "
        f"{'met' if total <= TARGET_SECONDS else 'MISSED'}"
    )
    print(
        f"one unit of the across-generator view (effect_for: load, protocol, per-repeat table): {unit:.1f} s, "
        f"{unit / total:.2f} x the run above"
    )


if __name__ == "__main__":
    main()
