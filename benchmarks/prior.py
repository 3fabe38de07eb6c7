"""Cost per env step of the KL prior over all states against the batch prior, beside standard A2C.

    .venv/bin/python benchmarks/prior.py [--runs 8] [--episodes 60] [--worlds 8x8/7 16x16/51]

Workload per world: ``--runs`` seeded maps (goal on the bottom edge), one run each, the dissertation's
settings for ``--episodes`` episodes, in one process. Warm policies are uniformly random (they fail, so
every run plays all its episodes and the prior acts at every update). Arms: standard A2C (the
reference); the prior beta * mean over all S states of KL(pi_warm || pi) (notebook 09's,
prior_states="all", its gradient every update); the same KL over the update's batch states
(prior_states="batch", notebook 11's). Both priors at beta 1, no warm behaviour. Prints CPU
microseconds per env step and the ratio of each prior against standard A2C, measured in this process
after a first call that compiles (or loads) the kernels.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from helpers.env.frozenlake import tables_from_maps  # noqa: E402
from helpers.env.maps import generate_map  # noqa: E402
from helpers.env.world import World  # noqa: E402
from helpers.learners.a2c.train import A2CSettings, train_a2c  # noqa: E402

ARMS = {
    "standard": {},
    "prior, all states": dict(warm_start=0, prior_beta=1.0),
    "prior, batch states": dict(warm_start=0, prior_beta=1.0, prior_states="batch"),
}


def per_step(world, runs, episodes):
    """{arm: CPU microseconds per env step} on ``runs`` maps of ``world``."""
    tables = tables_from_maps(np.stack([generate_map("bottom", s, world.holes, world.size) for s in range(runs)]))
    warm = np.random.default_rng(0).integers(0, 4, (runs, world.n_states))
    out = {}
    for arm, changes in ARMS.items():
        settings = A2CSettings(n_episodes=episodes, **changes)
        policies = None if arm == "standard" else warm
        train_a2c(tables, list(range(runs)), settings, policies)  # compile or load the kernels
        start = time.process_time()
        result = train_a2c(tables, list(range(runs)), settings, policies)
        out[arm] = 1e6 * (time.process_time() - start) / result.env_steps.sum()
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=8)
    parser.add_argument("--episodes", type=int, default=60)
    parser.add_argument("--worlds", nargs="+", default=["8x8/7", "16x16/51"])
    args = parser.parse_args(argv)
    for name in args.worlds:
        cost = per_step(World.parse(name), args.runs, args.episodes)
        base = cost["standard"]
        print(
            f"{name}: " + "; ".join(f"{arm} {us:.1f} us/step ({us / base:.1f}x standard)" for arm, us in cost.items())
        )


if __name__ == "__main__":
    main()
