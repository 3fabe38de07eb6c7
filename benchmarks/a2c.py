"""Env-steps per second of the compiled A2C learner and of the straightforward Keras one.

    .venv/bin/python benchmarks/a2c.py [--runs 400] [--episodes 5] [--keras-runs 4] [--workers 1 2]

Workload: ``--runs`` A2C runs (the dissertation's settings) on as many seeded target maps,
each for ``--episodes`` episodes. The compiled learner (helpers.learners.a2c.train.train_a2c) runs all of
them, once for each ``--workers`` count (processes the runs are dealt to). The per-step Keras
learner (tests/a2c_reference.py: Keras models, one call per env step, a gymnasium env) runs
the first ``--keras-runs`` of the same runs one after another (0: none); it handles one run at a time,
so its steps/s does not depend on how many runs it is given. Building the Keras models (and
tracing their update) and compiling the kernels are not timed; ``--compile`` also reports
the kernels' compile time (first and cached) in fresh processes.
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from a2c_reference import KerasA2C, train_a2c_reference  # noqa: E402
from helpers.env.frozenlake import make, tables_from_maps  # noqa: E402
from helpers.env.maps import EDGES, generate_map  # noqa: E402
from helpers.learners.a2c.train import A2CSettings, train_a2c  # noqa: E402

FIRST_CALL = (
    "import time; t = time.perf_counter(); import numpy as np; "
    "from helpers.learners.a2c.train import A2CSettings, train_a2c; "
    "from helpers.env.frozenlake import tables_from_maps; from helpers.env.maps import generate_map; "
    "train_a2c(tables_from_maps(generate_map('top', 1)[None]), [1], A2CSettings(n_episodes=2)); "
    "print(time.perf_counter() - t)"
)


def workload(n_runs, seed):
    """Seeded maps (n, 8, 8) with random goal edges, and run seeds."""
    rng = np.random.default_rng(seed)
    maps = np.stack(
        [generate_map(e, int(s)) for e, s in zip(rng.choice(EDGES, n_runs), rng.integers(2**31, size=n_runs))]
    )
    return maps, rng.integers(2**31, size=n_runs)


def time_compiled(maps, seeds, settings, workers):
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


def compile_times():
    """Seconds to import and run a first tiny training in a fresh process: with an empty kernel
    cache (compiling), then with the cache it left (loading)."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        return [
            float(
                subprocess.run(
                    [sys.executable, "-c", FIRST_CALL], capture_output=True, text=True, check=True, env=env
                ).stdout
            )
            for _ in range(2)
        ]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=400)
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--keras-runs", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--compile", action="store_true", help="also time the kernels' compilation")
    args = parser.parse_args(argv)
    if args.compile:
        first, cached = compile_times()
        print(
            f"first training call in a fresh process: {first:.1f} s with an empty kernel cache, "
            f"{cached:.1f} s with the cache"
        )
    settings = A2CSettings(n_episodes=args.episodes)
    maps, seeds = workload(args.runs, args.seed)
    time_compiled(maps[:2], seeds[:2], settings, 1)  # compile (or load) the kernels outside the timing
    compiled = {w: time_compiled(maps, seeds, settings, w) for w in args.workers}
    print(f"workload: {args.runs} runs x {args.episodes} episodes, dissertation settings")
    k_rate = None
    if args.keras_runs > 0:
        k_steps, k_time = time_keras(maps[: args.keras_runs], seeds[: args.keras_runs], settings)
        k_rate = k_steps / k_time
        print(
            f"per-step Keras learner           : {k_steps:8d} env steps in {k_time:7.2f} s = {k_rate:10.0f} steps/s "
            f"(first {args.keras_runs} runs)"
        )
    for w, (c_steps, c_time) in compiled.items():
        c_rate = c_steps / c_time
        ratio = "" if k_rate is None else f", ratio {c_rate / k_rate:.0f}x"
        print(
            f"compiled learner, {w} worker{'s' if w > 1 else ' '}      : {c_steps:8d} env steps in {c_time:7.2f} s = "
            f"{c_rate:10.0f} steps/s, {1e6 * c_time / c_steps:.2f} us/step{ratio}"
        )


if __name__ == "__main__":
    main()
