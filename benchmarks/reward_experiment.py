"""Time the reward warm-start experiment at the paper profile, controls included.

    .venv/bin/python benchmarks/reward_experiment.py [--data-dir data] [--stand-in]

Uses the parameters of notebook 04's paper profile (helpers/pipeline.py) and the trained
reward generator in ``data_dir``; ``--stand-in`` swaps in the one-hot stand-in sampler
(for timing before the generator exists). Target: at most 60 s on the 2-core machine.
"""
import argparse
import time

from helpers.pipeline import resolved_parameters
from helpers.qlearning import QSettings
from helpers import reward_experiment as rx

TARGET_SECONDS = 60.0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data-dir", default="data")
    parser.add_argument("--stand-in", action="store_true", help="use the one-hot stand-in sampler, not the GAN")
    args = parser.parse_args(argv)
    params = resolved_parameters("04_reward_warm_start.ipynb", "paper")  # the notebook's own values
    settings = QSettings(n_episodes=params["n_episodes"])

    start = time.perf_counter()
    sampler = rx.one_hot_sampler if args.stand_in else rx.gan_sampler(args.data_dir)
    loaded = time.perf_counter()
    exp = rx.run_experiment(sampler, n_repeats=params["n_repeats"], seed=params["seed"], settings=settings)
    ran = time.perf_counter()
    runs = rx.runs_frame(exp)
    rx.comparisons(runs, seed=params["seed"], n_boot=params["n_boot"])
    done = time.perf_counter()

    steps = sum(int(exp.steps[a].sum()) for a in rx.ARMS)
    print(f"sampler: {'one-hot stand-in' if args.stand_in else 'reward GAN from ' + args.data_dir} "
          f"(loaded in {loaded - start:.1f} s)")
    print(f"{params['n_repeats']} repeats x {len(rx.ARMS)} runs x {settings.n_episodes} episodes "
          f"= {steps:,} environment steps")
    print(f"protocol + Q-learning: {ran - loaded:.1f} s; metrics + paired tests: {done - ran:.1f} s")
    total = done - loaded
    print(f"total (without loading the generator): {total:.1f} s; target <= {TARGET_SECONDS:.0f} s: "
          f"{'met' if total <= TARGET_SECONDS else 'MISSED'}")


if __name__ == "__main__":
    main()
