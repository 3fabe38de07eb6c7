"""Sweeps on Dask distributed: scaling from 1 to 2 workers, the A2C protocol unit's cost, Dask's overhead.

    .venv/bin/python benchmarks/sweeps.py [--input-dir data] [--seeds 4] [--maps 6] [--runs 5] [--episodes 1000]
                                          [--unit-maps 10] [--tasks 400]

1. **Scaling.** A fixed sweep: notebook 08's A2C unit (``helpers.experiments.seed_sweeps.a2c_unit``, all four
   arms) under the two named settings x ``--seeds`` protocol seeds, each unit ``--maps`` maps x 4 arms x
   ``--runs`` runs of at most ``--episodes`` episodes, run by ``helpers.run.sweeps.run_sweep`` on a fresh
   LocalCluster of 1 and then of 2 workers (one thread each). Every worker first imports TensorFlow and
   loads the kernels (not timed: a long sweep pays it once per worker). Printed: wall time of each,
   the ratio (1 worker / 2 workers), the sweep's CPU time (summed over the workers' processes) and
   whether the two tables are identical.
2. **Per-unit cost.** One reward unit at notebook 04's size (needs notebook 02's manifest in
   ``--input-dir``); one A2C unit of ``--unit-maps`` maps x 4 arms x 10 runs x 1000 episodes per setting,
   in this process, and the same scaled to the full protocol (100 maps): the cost of one unit of a
   sweep of the full protocol; and the size of a full unit's result.
3. **Overhead.** ``--tasks`` trivial units through ``helpers.parallel.map_units`` on a warm 2-worker
   cluster: wall time per task, against a plain function call in this process (the reference); and the
   time to start (and close) a 2-worker LocalCluster.
"""

import argparse
import json
import tempfile
import time

from helpers import parallel
from helpers.experiments import seed_sweeps as ss
from helpers.run import sweeps

SETTINGS = ("dissertation", "plain_sgd_sampled")


def trivial(x):
    return x


def warm_up(input_dir):
    """Imports and caches of one worker: TensorFlow, the policy generator, the compiled kernels."""
    ss.a2c_unit("dissertation", 0, input_dir, 1, 1, dict(n_episodes=1, warm_start=0))
    return True


def timed_sweep(n_workers, grid, fixed):
    """(wall s, CPU s over the workers, table) of the A2C sweep on a fresh cluster of ``n_workers``."""
    with parallel.connect(n_workers=n_workers, announce=False) as client, tempfile.TemporaryDirectory() as folder:
        client.run(warm_up, fixed["input_dir"])
        cpu_before = client.run(time.process_time)
        start = time.perf_counter()
        table = sweeps.run_sweep(ss.a2c_unit, grid, folder, client, fixed=fixed, progress=False)
        wall = time.perf_counter() - start
        cpu_after = client.run(time.process_time)
    sweeps.check_complete(table)
    return wall, sum(cpu_after[w] - cpu_before[w] for w in cpu_after), table


def scaling(args):
    grid = sweeps.grid(setting=list(SETTINGS), seed=list(range(1, args.seeds + 1)))
    fixed = dict(
        input_dir=args.input_dir,
        n_maps=args.maps,
        runs_per_arm=args.runs,
        base=dict(n_episodes=args.episodes, warm_start=min(200, args.episodes)),
    )
    (wall1, cpu1, t1), (wall2, cpu2, t2) = (timed_sweep(k, grid, fixed) for k in (1, 2))
    same = t1.drop(columns="seconds").equals(t2.drop(columns="seconds"))
    print(
        f"scaling, {len(grid)} A2C units ({args.maps} maps x 4 arms x {args.runs} runs, <= {args.episodes} episodes):"
    )
    print(f"  1 worker  {wall1:7.1f} s wall, {cpu1:7.1f} s CPU")
    print(
        f"  2 workers {wall2:7.1f} s wall, {cpu2:7.1f} s CPU   speed-up 1 -> 2 workers: {wall1 / wall2:.2f}x "
        f"(ideal 2.00x); tables identical: {same}"
    )


def reward_unit_cost(args):
    """One reward unit at notebook 04's size (100 repeats, 2000 episodes), after a warm-up unit."""
    from helpers.artifacts import load_npz
    from helpers.experiments.reward.seeds import read_manifest
    from helpers.learners.qlearning import QSettings

    manifest = read_manifest(args.input_dir)
    avoid = load_npz(f"{args.input_dir}/tasks.npz", keys=["seed"])["seed"]
    unit = dict(variant=manifest.variant[0], gan_seed=int(manifest.gan_seed[0]), experiment_seed=1)
    ss.reward_unit(**unit, input_dir=args.input_dir, n_repeats=2, settings=QSettings(n_episodes=10), avoid_seeds=avoid)
    start, cpu = time.perf_counter(), time.process_time()
    ss.reward_unit(**unit, input_dir=args.input_dir, n_repeats=100, settings=QSettings(), avoid_seeds=avoid)
    print(
        f"reward unit ({unit['variant']}, GAN seed {unit['gan_seed']}): 100 repeats x 8 runs x 2000 episodes in "
        f"{time.perf_counter() - start:.1f} s ({time.process_time() - cpu:.1f} s CPU)"
    )


def unit_cost(args):
    warm_up(args.input_dir)
    scale = 100 / args.unit_maps
    for setting in SETTINGS:
        start = time.perf_counter()
        cpu = time.process_time()
        rows = ss.a2c_unit(setting, 1, args.input_dir, args.unit_maps, 10, dict(n_episodes=1000, warm_start=200))
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
        size = len(json.dumps(rows.to_dict("records"))) * scale  # a full unit has 100 maps x 4 arms rows
        print(
            f"A2C unit, {setting}: {args.unit_maps} maps x 4 arms x 10 runs in {wall:.1f} s ({cpu:.1f} s CPU); "
            f"scaled to the full protocol (100 maps, 4000 runs): {wall * scale:.0f} s = {wall * scale / 60:.1f} min "
            f"per unit; its result about {size / 1e3:.0f} kB"
        )


def overhead(args):
    start = time.perf_counter()
    client = parallel.connect(n_workers=2, announce=False)
    started = time.perf_counter() - start
    try:
        list(parallel.map_units(trivial, range(20), client))  # warm the workers and the connection
        start = time.perf_counter()
        list(parallel.map_units(trivial, range(args.tasks), client))
        per_task = (time.perf_counter() - start) / args.tasks
    finally:
        start = time.perf_counter()
        client.close()
        closed = time.perf_counter() - start
    start = time.perf_counter()
    for i in range(args.tasks):
        trivial(i)
    local = (time.perf_counter() - start) / args.tasks
    print(
        f"Dask overhead: {per_task * 1e3:.2f} ms per task ({args.tasks} trivial tasks, 2 workers) against "
        f"{local * 1e6:.2f} us for a plain call here: {per_task / local:,.0f}x; a 2-worker LocalCluster starts in "
        f"{started:.1f} s and closes in {closed:.1f} s"
    )


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--input-dir", default="data", help="holds tasks.npz and models/policy_generator.keras")
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--maps", type=int, default=6)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--unit-maps", type=int, default=10)
    parser.add_argument("--tasks", type=int, default=400)
    args = parser.parse_args(argv)
    overhead(args)
    reward_unit_cost(args)
    unit_cost(args)
    scaling(args)


if __name__ == "__main__":
    main()
