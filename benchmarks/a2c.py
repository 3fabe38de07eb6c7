"""Env-steps per second of the batched A2C learner and of the straightforward Keras one.

    .venv/bin/python benchmarks/a2c.py [--runs 400] [--episodes 5] [--keras-runs 4] [--workers 1 2]

Workload: ``--runs`` A2C runs (the dissertation's settings) on as many seeded target maps,
each for ``--episodes`` episodes. The batched learner (helpers.a2c.train_a2c) steps all of
them together, once for each ``--workers`` count (processes the runs are dealt to). The
per-step Keras learner (helpers.a2c.train_a2c_reference: Keras models, one call per env
step, a gymnasium env) runs the first ``--keras-runs`` of the same runs one after another;
it handles one run at a time, so its steps/s does not depend on how many runs it is given.
Building the Keras models (and tracing their update) is not timed.
"""
import argparse
import time

import numpy as np

from helpers.a2c import A2CSettings, KerasA2C, train_a2c, train_a2c_reference
from helpers.envs import make, tables_from_maps
from helpers.maps import EDGES, generate_map


def workload(n_runs, seed):
    """Seeded maps (n, 8, 8) with random goal edges, and run seeds."""
    rng = np.random.default_rng(seed)
    maps = np.stack([generate_map(e, int(s)) for e, s in zip(rng.choice(EDGES, n_runs), rng.integers(2**31, size=n_runs))])
    return maps, rng.integers(2**31, size=n_runs)


def time_batched(maps, seeds, settings, workers):
    start = time.perf_counter()
    result = train_a2c(tables_from_maps(maps), seeds, settings, workers=workers)
    return int(result.env_steps.sum()), time.perf_counter() - start


def time_keras(maps, seeds, settings):
    steps, elapsed = 0, 0.0
    for desc, seed in zip(maps, seeds):
        learner = KerasA2C(int(seed), settings)
        start = time.perf_counter()
        steps += train_a2c_reference(make(desc=desc), make(desc=desc), int(seed), settings, learner=learner)[2]
        elapsed += time.perf_counter() - start
    return steps, elapsed


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=400)
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--keras-runs", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args(argv)
    settings = A2CSettings(n_episodes=args.episodes)
    maps, seeds = workload(args.runs, args.seed)
    batched = {w: time_batched(maps, seeds, settings, w) for w in args.workers}
    k_steps, k_time = time_keras(maps[:args.keras_runs], seeds[:args.keras_runs], settings)
    k_rate = k_steps / k_time
    print(f"workload: {args.runs} runs x {args.episodes} episodes, dissertation settings")
    print(f"per-step Keras learner          : {k_steps:8d} env steps in {k_time:7.2f} s = {k_rate:10.0f} steps/s "
          f"(first {args.keras_runs} runs)")
    for w, (b_steps, b_time) in batched.items():
        b_rate = b_steps / b_time
        print(f"batched numpy learner, {w} worker{'s' if w > 1 else ' '}: {b_steps:8d} env steps in {b_time:7.2f} s = "
              f"{b_rate:10.0f} steps/s, ratio {b_rate / k_rate:.0f}x")


if __name__ == "__main__":
    main()
