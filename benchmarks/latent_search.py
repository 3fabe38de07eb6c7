"""Searches per second of notebook 07's lock-step latent search against one search at a time with
one generator call per candidate.

    .venv/bin/python benchmarks/latent_search.py [--maps 20] [--seeds 2] [--budget 200] [--reference-maps 4]

Workload: CMA-ES in the z of notebook 03's policy generator (data/models/policy_generator.keras) on
``--maps`` target maps of the A2C protocol x ``--seeds`` optimiser seeds, ``--budget`` episodes each
(helpers.learners.latent_search.cma_search, default J). The lock-step run searches every (map, seed) pair at
once (one batched generator call and one compiled evaluation per generation). The reference runs the
pairs of the first ``--reference-maps`` maps one after another, calling the generator once per
candidate. A search depends only on its own seeds, so both give the same per-search table (checked).
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from helpers.artifacts import load_npz  # noqa: E402
from helpers.env.frozenlake import tables_from_maps  # noqa: E402
from helpers.env.maps import target_maps  # noqa: E402
from helpers.generators.gans import load_generator  # noqa: E402
from helpers.learners import latent_search as ls  # noqa: E402


class PerCandidate:
    """A search space that calls the generator once per candidate (what lock-step avoids)."""

    def __init__(self, space):
        self.space, self.dim = space, space.dim

    def probs(self, x, map_index):
        return np.concatenate([self.space.probs(x[i : i + 1], map_index[i : i + 1]) for i in range(len(x))])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", type=int, default=20)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--budget", type=int, default=200)
    ap.add_argument("--reference-maps", type=int, default=4)
    args = ap.parse_args()
    reference = load_npz("data/tasks.npz", keys=("seed",))
    maps, _, _ = target_maps(args.maps, 2018, avoid_seeds=reference["seed"])
    tables = tables_from_maps(maps)
    space = ls.GeneratorSpace(load_generator("data/models/policy_generator.keras"))
    settings, seeds = ls.SearchSettings(budget=args.budget), np.arange(1, args.seeds + 1)
    ls.cma_search(space, tables, [0], [1], ls.SearchSettings(budget=8))  # compile / load the kernels
    start = time.perf_counter()
    batched = ls.cma_search(space, tables, np.arange(args.maps), seeds, settings).table
    t_batched = time.perf_counter() - start
    start = time.perf_counter()
    rows = [
        ls.cma_search(PerCandidate(space), tables, [m], [s], settings).table
        for m in range(args.reference_maps)
        for s in seeds
    ]
    t_ref = time.perf_counter() - start
    one = pd.concat(rows, ignore_index=True)
    same = one.equals(batched.iloc[: len(one)].reset_index(drop=True))
    rate, ref_rate = len(batched) / t_batched, len(one) / t_ref
    print(
        f"lock-step: {len(batched)} searches in {t_batched:.1f} s ({rate:.1f} searches/s, "
        f"{batched.episodes.sum() / t_batched:,.0f} episodes/s)"
    )
    print(
        f"reference (one search at a time, one generator call per candidate): {len(one)} searches in {t_ref:.1f} s "
        f"({ref_rate:.2f} searches/s)"
    )
    print(f"speed-up: {rate / ref_rate:.0f}x; same per-search results: {same}")
    if not same:
        sys.exit(1)


if __name__ == "__main__":
    main()
