"""A first measured look at the warm-start channels of issue 21 (not the protocol of notebook 09).

    PYTHONPATH=$PWD .venv/bin/python benchmarks/warm_start_channels.py [--maps 20] [--reps 5] [--out runs.csv]

The first ``--maps`` of notebook 05's 100 target maps (seed 2018), reps 0..``--reps``-1 of its run
seeds, the ``dissertation`` setting (1000 episodes). Warm policies: notebook 05's samples of the
committed unconditional policy GAN (data/models/policy_generator.keras), one per run, and the
oracle (a BFS-optimal policy of the map, ties broken at random, the same for every run of a map).
Channels (untuned weights, stated here): standard A2C; the discriminator prior of notebook 07
(unconditional D, lambda 0.01, no warm behaviour; "discriminator prior"); and per source: behaviour (warm_start 200),
behaviour with off-policy correction (V-trace, rho_bar = c_bar = 1), initialisation (distillation,
300 steps at rate 0.3, then standard A2C), prior (beta 1 constant, no warm behaviour) and prior
decaying (beta 1 falling to 0 over 200 episodes, no warm behaviour), the prior's gradient over the
64 states recomputed at every update (prior_every=1: an update then costs about 10x a plain one;
reusing it for 10 updates at beta 1 kills the actor's first layer, see the report of issue 21).
``--only`` runs the named channels alone (the references are "standard" and "discriminator prior").
Every episode is counted; distillation costs no episode, its updates and seconds are printed. Prints
one row per channel.
"""

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from helpers.artifacts import load_npz  # noqa: E402
from helpers.env.frozenlake import N_STATES, tables_from_maps  # noqa: E402
from helpers.env.maps import target_maps  # noqa: E402
from helpers.env.policies import reaches_goal  # noqa: E402
from helpers.experiments.a2c import protocol as ax  # noqa: E402
from helpers.experiments.conditional.data import optimal_policies  # noqa: E402
from helpers.generators.gans import load_generator  # noqa: E402
from helpers.learners.a2c.regulariser import learner_inputs  # noqa: E402
from helpers.learners.a2c.train import train_a2c  # noqa: E402
from helpers.markdown import frame_markdown  # noqa: E402
from helpers.paths import repo_path  # noqa: E402

SEED, N_MAPS_05, REPS_05 = 2018, 100, 10  # notebook 05's parameters
CHANNELS = {  # name: (changes to the dissertation setting, uses the warm policy)
    "behaviour": (dict(), True),
    "behaviour + V-trace": (dict(offpolicy=True), True),
    "initialisation": (dict(warm_start=0, distil_steps=300, distil_lr=0.3), True),
    "prior beta 1": (dict(warm_start=0, prior_beta=1.0), True),
    "prior beta 1 -> 0 over 200": (dict(warm_start=0, prior_beta=1.0, prior_episodes=200), True),
}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--maps", type=int, default=20)
    parser.add_argument("--reps", type=int, default=5)
    parser.add_argument("--out", default=None, help="optional CSV of every run")
    parser.add_argument("--only", nargs="+", default=None, help="channel names to run (default: all)")
    parser.add_argument("--sources", nargs="+", default=["gan", "oracle"], choices=["gan", "oracle"])
    args = parser.parse_args()
    if not (1 <= args.maps <= N_MAPS_05 and 1 <= args.reps <= REPS_05):
        sys.exit(f"--maps must be 1..{N_MAPS_05} and --reps 1..{REPS_05} (notebook 05's maps and run seeds)")
    data = repo_path("data")
    tasks = load_npz(data / "tasks.npz", keys=("maps", "goal_edge", "seed", "policy"))
    maps = target_maps(N_MAPS_05, SEED, avoid_seeds=tasks["seed"])[0][: args.maps]
    seeds = ax.run_seeds(N_MAPS_05, REPS_05, SEED)[: args.maps, : args.reps].ravel()
    sources = {
        "gan": ax.gan_policies(load_generator(data / "models" / "policy_generator.keras"), N_MAPS_05, REPS_05, SEED)[
            : args.maps, : args.reps
        ].reshape(-1, N_STATES),
        "oracle": np.repeat(optimal_policies(maps, SEED).astype(np.int64), args.reps, axis=0),
    }
    tables = tables_from_maps(np.repeat(maps, args.reps, axis=0))
    disc = learner_inputs(load_generator(data / "models" / "policy_discriminator.keras"))
    base = ax.SETTINGS["dissertation"]
    arms = [
        ("standard", "-", base, None, None),
        ("discriminator prior", "-", replace(base, warm_start=0, disc_lambda=0.01), None, disc),
    ]
    arms += [
        (name, source, replace(base, **changes), sources[source], None)
        for source in args.sources
        for name, (changes, _) in CHANNELS.items()
    ]
    known = {a[0] for a in arms}
    if args.only and not set(args.only) <= known:
        sys.exit(f"--only: unknown channels {sorted(set(args.only) - known)}; the channels are {sorted(known)}")
    arms = [a for a in arms if args.only is None or a[0] in args.only]
    rows, runs, t_all = [], [], time.perf_counter()
    for name, source, settings, warm, d in arms:
        t0 = time.perf_counter()
        res = train_a2c(tables, seeds, settings, warm, discriminator=d)
        seconds = time.perf_counter() - t0
        warm_solves = (
            reaches_goal(warm, tables, settings.max_eval_steps) if warm is not None else np.zeros(len(seeds), bool)
        )
        runs.append(
            pd.DataFrame(
                {
                    "channel": name,
                    "source": source,
                    "run": np.arange(len(seeds)),
                    "solved": res.solved,
                    "diverged": res.diverged,
                    "episodes": res.episodes,
                    "warm_solves": warm_solves,
                }
            )
        )
        row = {
            "channel": name,
            "source": source,
            "runs": len(seeds),
            "solved": res.solved.mean(),
            "diverged": res.diverged.mean(),
            "median episodes": float(np.median(res.episodes)),
            "solved where warm solves": res.solved[warm_solves].mean() if warm_solves.any() else np.nan,
            "warm alone solves": warm_solves.mean() if warm is not None else np.nan,
            "seconds": seconds,
        }
        if settings.distil_steps > 0:
            row.update(
                {
                    "distil updates per run": settings.distil_steps,
                    "distil fit": np.nanmean(res.distil_fit),
                    "distil min fit": np.nanmin(res.distil_fit),
                    "distil seconds": res.distil_seconds.sum(),
                }
            )
        rows.append(row)
        print(pd.DataFrame([row]).to_string(index=False, header=len(rows) == 1, float_format="%.4g"), flush=True)
    table = pd.DataFrame(rows)
    print(f"\n{len(arms)} channels x {len(seeds)} runs in {time.perf_counter() - t_all:.0f} s\n")
    print(frame_markdown(table, floatfmt=".4g"))
    if args.out:
        pd.concat(runs, ignore_index=True).to_csv(args.out, index=False)


if __name__ == "__main__":
    main()
