"""A2C warm start from sampled policies (sections 3.5.2 and 4.2.3): named settings, arms, inputs
and the per-run table. Notebook 05 holds the protocol's loop; notebooks 07 and 08 run it through
:func:`run_protocol`.

* Target maps: made as in data collection (:func:`helpers.env.maps.target_maps`), each with a
  random goal edge and a seed that no training map uses.
* Arms, each ``runs_per_arm`` runs per map, differing only in the policy followed on the
  non-random share of the first ``warm_start`` episodes (:data:`ARM_LABELS`): gan (a policy of
  the policy generator), standard (none), real (a training policy of the map's goal edge),
  random (uniformly random actions).
* Run seeds depend on (map, rep) only (:func:`run_seeds`): rep j of every arm starts from the
  same weights and random stream (common random numbers).

Every run stops when solved, when its weights stop being finite, or after ``n_episodes``;
unsolved runs (diverged ones included) are kept, censored at ``n_episodes``.
"""

from dataclasses import replace

import numpy as np
import pandas as pd

from helpers.env.frozenlake import N_ACTIONS, tables_from_maps
from helpers.env.maps import EDGES, generate_map
from helpers.env.policies import reaches_goal
from helpers.env.world import DEFAULT
from helpers.learners.a2c.nets import DIAGNOSTICS, SOURCES
from helpers.learners.a2c.train import A2CSettings, train_a2c, world_of
from helpers.seeds import stream

ARMS = ("gan", "standard", "real", "random")
ARM_LABELS = {
    "gan": "A2C with WS (GAN policy)",
    "standard": "A2C (standard)",
    "real": "Control a: WS from a real training policy",
    "random": "Control b: WS from a random policy",
}

# The named A2C settings, one row each: (name, what it changes from the base, why). The base is
# the dissertation's values (A2CSettings()) or a notebook's parameters (named_settings). A row
# added here is a setting every notebook, parameter rule and table knows.
NAMED_SETTINGS = (
    ("dissertation", {}, "section 4.2.3 as written"),
    (
        "plain_sgd_sampled",
        dict(momentum=0.0, greedy="sample"),
        "the working setting: momentum 0.9 at lr 0.1 makes an effective step of lr / (1 - 0.9) = 1.0 and "
        "some runs' weights overflow; sampling the greedy share from pi lets the actor explore by its own policy",
    ),
    ("plain_sgd", dict(momentum=0.0), "the first change of plain_sgd_sampled alone (settings check)"),
    ("sampled", dict(greedy="sample"), "the second change of plain_sgd_sampled alone (settings check)"),
    ("dissertation_float64", dict(dtype="float64"), "does divergence depend on the precision?"),
    (
        "dissertation_clipped",
        dict(clip_norm=1.0),
        "each network's gradient clipped to L2 norm 1 before the momentum step (the usual guard of A2C "
        "implementations): a warm-start action the actor would not take pushes its logits by up to sqrt(2) abs(A) "
        "and momentum 0.9 adds ten such pushes up; clipping bounds every step",
    ),
)
SETTINGS = {name: replace(A2CSettings(), **changes) for name, changes, _ in NAMED_SETTINGS}


def settings_table():
    """The named settings as a DataFrame indexed by name: what each changes from the base, and why."""
    return pd.DataFrame(
        [
            {"setting": name, "changes": ", ".join(f"{k}={v!r}" for k, v in changes.items()) or "none", "why": why}
            for name, changes, why in NAMED_SETTINGS
        ]
    ).set_index("setting")


def named_settings(names, **base):
    """{name: setting} for the named settings built on ``A2CSettings(**base)`` (a notebook's
    parameters): the base values with each setting's changes applied. With the dissertation's
    values as base, each equals ``SETTINGS[name]``."""
    changes = {name: c for name, c, _ in NAMED_SETTINGS}
    unknown = [n for n in names if n not in changes]
    if unknown:
        raise ValueError(f"unknown A2C settings {unknown}; the named settings are {list(changes)}")
    return {name: replace(A2CSettings(**base), **changes[name]) for name in names}


# ----------------------------------------------------------------------------- inputs
def run_seeds(n_maps, runs_per_arm, seed):
    """(n_maps, runs_per_arm) distinct run seeds, shared by all arms (common random numbers)."""
    state = np.random.SeedSequence(stream(seed, "run seeds")).generate_state(n_maps * runs_per_arm, np.uint32)
    return state.reshape(n_maps, runs_per_arm).astype(np.int64) * 1000 + np.arange(runs_per_arm)


def real_policies(goal_edges, train_policy, train_edge, runs_per_arm, seed):
    """(n_maps, runs_per_arm, S): distinct training policies of each map's goal edge."""
    rng = np.random.default_rng(stream(seed, "real policies"))
    out = []
    for edge in goal_edges:
        pool = np.nonzero(np.asarray(train_edge) == edge)[0]
        out.append(train_policy[rng.choice(pool, size=runs_per_arm, replace=False)])
    return np.stack(out)


def random_policies(n_maps, runs_per_arm, seed, n_states=DEFAULT.n_states):
    """(n_maps, runs_per_arm, n_states) uniformly random actions."""
    return np.random.default_rng(stream(seed, "random policies")).integers(
        N_ACTIONS, size=(n_maps, runs_per_arm, n_states)
    )


def gan_policies(generator, n_maps, runs_per_arm, seed):
    """(n_maps, runs_per_arm, S) policies sampled from the policy generator on seeded z."""
    from helpers.generators.gans import sample_policies

    return sample_policies(generator, n_maps * runs_per_arm, seed).reshape(n_maps, runs_per_arm, -1)


def check_maps(n_maps, seed, which="choice", avoid=()):
    """(n_maps, 8, 8) seeded hole-free maps (random goal edges) for the settings check.

    ``which="choice"``: the maps the working setting was chosen on (notebook 05's first check).
    ``which="held-out"``: fresh maps from another seed stream; a draw equal to any map of
    ``avoid`` (e.g. the choice maps and the protocol's maps) is redrawn, so the set is disjoint
    from them (there are only 256 distinct hole-free maps, so ``avoid`` must leave some)."""
    rng = np.random.default_rng(stream(seed, f"{which} check maps"))
    avoid = {np.asarray(m).tobytes() for m in avoid}
    maps = []
    while len(maps) < n_maps:  # batches of n_maps candidates: without avoid, the first batch
        edges, map_seeds = rng.choice(EDGES, size=n_maps), rng.integers(2**32, size=n_maps)
        batch = [generate_map(e, int(s), n_holes=0) for e, s in zip(edges, map_seeds)]
        maps += [m for m in batch if m.tobytes() not in avoid]
    return np.stack(maps[:n_maps])


def shared_maps(maps, others):
    """Number of ``maps`` equal to some map of ``others``."""
    others = {np.asarray(m).tobytes() for m in others}
    return sum(np.asarray(m).tobytes() in others for m in maps)


# ----------------------------------------------------------------------------- runs table
def arm_runs(result, tables, warm, seeds, goal_edges, map_seeds, setting, arm, max_eval_steps):
    """The runs table of one arm from its :func:`train_a2c` ``result`` on ``tables`` (run i is map
    i // reps, rep i % reps, seed ``seeds.ravel()[i]``; ``seeds``: (n_maps, reps)); ``warm``: the
    arm's (n_maps, reps, S) warm-start policies (a run's row of -1: none) or None. One row per run."""
    n_maps, reps = seeds.shape
    map_idx, rep_idx = np.repeat(np.arange(n_maps), reps), np.tile(np.arange(reps), n_maps)
    n_states = tables.next_state.shape[1]
    flat = np.full((len(map_idx), n_states), -1) if warm is None else np.asarray(warm, np.int64).reshape(-1, n_states)
    solves = reaches_goal(np.maximum(flat, 0), tables, max_eval_steps) & (flat[:, 0] >= 0)  # rows of -1: no warm start
    return pd.DataFrame(
        {
            "setting": setting,
            "map": map_idx,
            "goal_edge": np.asarray(goal_edges)[map_idx],
            "map_seed": np.asarray(map_seeds)[map_idx],
            "arm": arm,
            "rep": rep_idx,
            "run_seed": seeds.ravel(),
            "episodes": result.episodes,
            "stopped_at": result.stopped_at,
            "solved": result.solved,
            "env_steps": result.env_steps,
            "train_wins": result.wins,
            "diverged": result.diverged,
            "dead_states": result.dead_states,
            "distinct_actions": distinct_actions(result.policy, tables.terminal),
            "warm_policy_solves": solves,
            **warm_start_diagnostics(result.diagnostics),
        }
    )


def run_protocol(
    maps, goal_edges, map_seeds, warm, seeds, settings, setting_name="dissertation", progress=None, workers=1
):
    """Every arm of ``warm`` on every map (notebook 05's loop over arms, for notebooks 07 and 08);
    returns (runs table, greedy policies (runs, S)) in arm, map, rep order.

    warm: {arm: (n_maps, runs_per_arm, S) int or None}; seeds: (n_maps, runs_per_arm);
    workers: processes for :func:`train_a2c` (the results do not depend on it). The warm policies'
    solve check walks as long as the learner's in the maps' world (A2CSettings.eval_steps)."""
    tables = tables_from_maps(np.repeat(maps, seeds.shape[1], axis=0))
    world = world_of(tables)
    frames, policies = [], []
    for arm, policy in warm.items():
        flat = None if policy is None else np.asarray(policy).reshape(-1, world.n_states)
        result = train_a2c(tables, seeds.ravel(), settings, flat, progress=progress, workers=workers)
        frames.append(
            arm_runs(
                result, tables, policy, seeds, goal_edges, map_seeds, setting_name, arm, settings.eval_steps(world)
            )
        )
        policies.append(result.policy)
    return pd.concat(frames, ignore_index=True), np.concatenate(policies)


def warm_start_diagnostics(diagnostics):
    """Runs-table columns from the kernel's sums over the warm-start episodes (DIAGNOSTICS of
    helpers.learners.a2c.nets): ``push_<source>``, the mean advantage-weighted push on the actor
    of one replayed entry whose action came from that source (NaN without such entries), and
    ``actor_grad_norm``, the mean L2 norm of the actor's gradient per update (NaN without updates)."""
    d = dict(zip(DIAGNOSTICS, np.asarray(diagnostics, float).T))
    with np.errstate(invalid="ignore", divide="ignore"):
        out = {f"push_{src}": np.where(d[f"n_{src}"] > 0, d[f"push_{src}"] / d[f"n_{src}"], np.nan) for src in SOURCES}
        out["actor_grad_norm"] = np.where(d["n_updates"] > 0, d["actor_grad"] / d["n_updates"], np.nan)
    return out


def distinct_actions(policies, terminal):
    """(N,) number of different actions a greedy policy takes over the non-terminal states
    (1 means the actor ignores the state)."""
    return np.array([len(np.unique(p[~t])) for p, t in zip(policies, terminal)])


def check_runs(result, setting, which):
    """The settings check's rows of one setting on one map set (``which``: "choice" or
    "held-out"), from its :func:`train_a2c` ``result`` (one run per map)."""
    return pd.DataFrame(
        {
            "setting": setting,
            "map": np.arange(len(result.episodes)),
            "episodes": result.episodes,
            "solved": result.solved,
            "diverged": result.diverged,
            "maps": which,
        }
    )
