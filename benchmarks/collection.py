"""Benchmark: compiled data collection against the per-task gymnasium reference loop.

    .venv/bin/python benchmarks/collection.py [--tasks-per-edge 200] [--reference-tasks 8]

Prints, from one process: the wall time of the full collection (Q-learning of every
candidate task, greedy policies, reward regression; the compiled kernels loaded or compiled
beforehand), the env-steps/s of the compiled learner, those of the plain per-task loop over
the gymnasium environment (tests/qlearning_reference.py) on ``--reference-tasks`` seeded
maps, and the ratio. Targets (issues 2 and 13): the 800-task collection in at most 10 s,
and at least 100x the reference throughput.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from helpers.env.frozenlake import make, tables_from_maps  # noqa: E402
from helpers.env.maps import EDGES  # noqa: E402
from helpers.experiments.collection import collect, make_maps, task_seeds  # noqa: E402
from helpers.learners.qlearning import N_DRAWS, QSettings, q_learning  # noqa: E402
from qlearning_reference import q_learning_reference  # noqa: E402


def reference_throughput(maps, settings, seed=0):
    """Env-steps/s of plain per-task Q-learning over the gymnasium environment."""
    rng = np.random.default_rng(seed)
    steps, start = 0, time.perf_counter()
    for desc in maps:
        _, _, ep_steps = q_learning_reference(make(desc=desc), settings, draw=lambda: rng.random(N_DRAWS))
        steps += int(ep_steps.sum())
    return steps / (time.perf_counter() - start), steps


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks-per-edge", type=int, default=200)
    parser.add_argument("--reference-tasks", type=int, default=8)
    parser.add_argument("--seed", type=int, default=2018)
    args = parser.parse_args()
    settings = QSettings()

    collect(1, args.seed, settings)  # compile (or load) the kernels outside the timing
    start = time.perf_counter()
    data = collect(args.tasks_per_edge, args.seed, settings)
    full_time = time.perf_counter() - start
    n_candidates = len(data["candidate_solved"])
    full_rate = data["candidate_steps"].sum() / full_time  # Q-learning steps over the whole collection time

    # a few seeded maps (the collection's first seeds, goal edges cycling through EDGES, so not
    # the collection's own first maps), for both learners: compiled throughput on them, and the reference loop
    maps = make_maps(np.resize(np.array(EDGES), args.reference_tasks), task_seeds(args.seed, args.reference_tasks))
    start = time.perf_counter()
    res = q_learning(tables_from_maps(maps), settings, rng=np.random.default_rng(0))
    small_rate = res.steps.sum() / (time.perf_counter() - start)
    ref_rate, ref_steps = reference_throughput(maps, settings)

    print(
        f"full collection: {4 * args.tasks_per_edge} tasks kept of {n_candidates} candidates, "
        f"{full_time:.1f} s wall (target <= 10 s for 800 tasks)"
    )
    print(
        f"compiled collection, {n_candidates} tasks: {full_rate:,.0f} env-steps/s "
        f"({data['candidate_steps'].sum():,} steps, regression and policies included)"
    )
    print(f"compiled Q-learning, {args.reference_tasks} tasks: {small_rate:,.0f} env-steps/s")
    print(
        f"reference loop (gymnasium, per task), same {args.reference_tasks} tasks: {ref_rate:,.0f} env-steps/s "
        f"({ref_steps:,} steps)"
    )
    print(
        f"ratio compiled({n_candidates}) / reference: {full_rate / ref_rate:,.1f}x (target >= 100x); "
        f"compiled({args.reference_tasks}) / reference: {small_rate / ref_rate:,.1f}x"
    )


if __name__ == "__main__":
    main()
