"""A2C warm start from sampled policies (sections 3.5.2 and 4.2.3): protocol, arms, tables.

Protocol, per setting of :class:`helpers.learners.a2c.train.A2CSettings`:

* ``n_maps`` target maps made as in data collection (:func:`helpers.env.maps.generate_map`),
  each with a random goal edge and a seed that no training map uses;
* on every map, ``runs_per_arm`` runs of each arm:

  ==========  ===========================================================================
  arm         warm-start policy followed (on the non-random share) for the first episodes
  ==========  ===========================================================================
  gan         a policy sampled from the policy generator (the dissertation's method)
  standard    none: plain A2C (the dissertation's baseline; its rep 0 is "the" baseline)
  real        a real training policy of the map's goal edge, from data/tasks.npz (control a)
  random      a uniformly random policy (control b)
  ==========  ===========================================================================

* run seeds depend on (map, rep) only, so rep j of every arm on a map starts from the same
  actor and critic weights and consumes the same random stream (common random numbers):
  arms differ only in the policy followed during warm start.

Every run stops when solved, when its weights stop being finite, or after ``n_episodes``
episodes; unsolved runs (diverged ones included) are kept, censored at ``n_episodes``
(``solved`` False; ``stopped_at`` says when a diverged run stopped).

This module holds the protocol and its runs table only; the tables and the inference are in
:mod:`helpers.experiments.a2c.analysis`, the figures in :mod:`helpers.plots.core`.
"""
from dataclasses import replace

import numpy as np
import pandas as pd

from helpers.learners.a2c.nets import DIAGNOSTICS, SOURCES
from helpers.learners.a2c.train import A2CSettings, train_a2c
from helpers.env.frozenlake import N_ACTIONS, N_STATES, tables_from_maps
from helpers.env.maps import EDGES, generate_map, target_maps  # noqa: F401  (target_maps: used by notebook 05)
from helpers.env.policies import reaches_goal

ARMS = ("gan", "standard", "real", "random")
ARM_LABELS = {"gan": "A2C with WS (GAN policy)", "standard": "A2C (standard)",
              "real": "Control a: WS from a real training policy",
              "random": "Control b: WS from a random policy"}

# Named settings. "dissertation" is section 4.2.3 as written; the other is a stated change.
# Each named setting is what it changes from a base: the dissertation's values, or the ones
# notebook 05 takes as parameters (see named_settings).
DEPARTURES = {
    "dissertation": {},
    # momentum 0.9 makes the effective step lr / (1 - 0.9) = 1.0, and the greedy share takes
    # the argmax; without momentum and sampling from pi the actor explores by its own policy
    "plain_sgd_sampled": dict(momentum=0.0, greedy="sample"),
    # the two changes one at a time, for the ablation on hole-free maps
    "plain_sgd": dict(momentum=0.0),
    "sampled": dict(greedy="sample"),
    # the dissertation's settings in double precision: does divergence depend on the precision?
    "dissertation_float64": dict(dtype="float64"),
    # the dissertation's settings with each network's gradient clipped to L2 norm 1 before the
    # momentum step (the usual guard of A2C implementations): a warm-start action the actor
    # would not take gets a push of up to |A| * sqrt(2) on the logits, and momentum 0.9 adds ten
    # such pushes up; clipping bounds every step, warm-started or not
    "dissertation_clipped": dict(clip_norm=1.0),
}
SETTINGS = {name: replace(A2CSettings(), **changes) for name, changes in DEPARTURES.items()}


def named_settings(names, **base):
    """{name: setting} for the named settings built on ``A2CSettings(**base)`` (notebook 05's
    parameters): the base values with each setting's departures applied. With the
    dissertation's values as base, each equals ``SETTINGS[name]``."""
    unknown = [n for n in names if n not in DEPARTURES]
    if unknown:
        raise ValueError(f"unknown A2C settings {unknown}; the named settings are {list(DEPARTURES)}")
    return {name: replace(A2CSettings(**base), **DEPARTURES[name]) for name in names}
ABLATION = ("dissertation", "plain_sgd", "sampled", "plain_sgd_sampled")



# ----------------------------------------------------------------------------- inputs
def run_seeds(n_maps, runs_per_arm, seed):
    """(n_maps, runs_per_arm) distinct run seeds, shared by all arms (common random numbers)."""
    state = np.random.SeedSequence([seed, 6]).generate_state(n_maps * runs_per_arm, np.uint32)
    return state.reshape(n_maps, runs_per_arm).astype(np.int64) * 1000 + np.arange(runs_per_arm)


def real_policies(goal_edges, train_policy, train_edge, runs_per_arm, seed):
    """(n_maps, runs_per_arm, 64): distinct training policies of each map's goal edge."""
    rng = np.random.default_rng([seed, 7])
    out = []
    for edge in goal_edges:
        pool = np.nonzero(np.asarray(train_edge) == edge)[0]
        out.append(train_policy[rng.choice(pool, size=runs_per_arm, replace=False)])
    return np.stack(out)


def random_policies(n_maps, runs_per_arm, seed):
    """(n_maps, runs_per_arm, 64) uniformly random actions."""
    return np.random.default_rng([seed, 8]).integers(N_ACTIONS, size=(n_maps, runs_per_arm, N_STATES))


def gan_policies(generator, n_maps, runs_per_arm, seed):
    """(n_maps, runs_per_arm, 64) policies sampled from the policy generator on seeded z."""
    from helpers.generators.gans import sample_policies

    return sample_policies(generator, n_maps * runs_per_arm, seed).reshape(n_maps, runs_per_arm, N_STATES)


CHECK_STREAMS = {"choice": 9, "held-out": 10}  # seed streams of the settings check's two map sets


def check_maps(n_maps, seed, which="choice", avoid=()):
    """(n_maps, 8, 8) seeded hole-free maps (random goal edges) for the settings check.

    ``which="choice"``: the maps the working setting was chosen on (notebook 05's first check).
    ``which="held-out"``: fresh maps from another seed stream; a draw equal to any map of
    ``avoid`` (e.g. the choice maps and the protocol's maps) is redrawn, so the set is disjoint
    from them (there are only 256 distinct hole-free maps, so ``avoid`` must leave some)."""
    rng = np.random.default_rng([seed, CHECK_STREAMS[which]])
    avoid = {np.asarray(m).tobytes() for m in avoid}
    maps = []
    while len(maps) < n_maps:  # batches of n_maps candidates: without avoid, the first batch
        edges, map_seeds = rng.choice(EDGES, size=n_maps), rng.integers(2 ** 32, size=n_maps)
        batch = [generate_map(e, int(s), n_holes=0) for e, s in zip(edges, map_seeds)]
        maps += [m for m in batch if m.tobytes() not in avoid]
    return np.stack(maps[:n_maps])


def shared_maps(maps, others):
    """Number of ``maps`` equal to some map of ``others``."""
    others = {np.asarray(m).tobytes() for m in others}
    return sum(np.asarray(m).tobytes() in others for m in maps)


def settings_check(names, n_maps, n_episodes, seed, progress=None, workers=1, base=None, maps=None):
    """Standard A2C under each named setting on hole-free maps (one run per map): the easiest
    version of the task, to see whether a setting learns at all. ``maps``: the maps to use
    (default: ``check_maps(n_maps, seed)``, the choice maps). ``base``: optional A2CSettings
    fields the named settings are built on (:func:`named_settings`).
    Returns one row per run: setting, map, episodes, solved, diverged."""
    maps = check_maps(n_maps, seed) if maps is None else np.asarray(maps)
    tables, n_maps = tables_from_maps(maps), len(maps)
    seeds = run_seeds(n_maps, 1, seed)[:, 0]
    frames = []
    for name in names:
        named = SETTINGS[name] if base is None else named_settings([name], **base)[name]
        settings = replace(named, n_episodes=n_episodes)
        res = train_a2c(tables, seeds, settings, progress=progress, workers=workers)
        frames.append(pd.DataFrame({"setting": name, "map": np.arange(n_maps), "episodes": res.episodes,
                                    "solved": res.solved, "diverged": res.diverged}))
    return pd.concat(frames, ignore_index=True)


# ----------------------------------------------------------------------------- protocol
def run_protocol(maps, goal_edges, map_seeds, warm, seeds, settings, setting_name="dissertation",
                 progress=None, workers=1):
    """Run every arm on every map at once; returns (per-run DataFrame, greedy policies (runs, 64)).

    warm: {arm: (n_maps, runs_per_arm, 64) int or None}; seeds: (n_maps, runs_per_arm);
    workers: processes for :func:`helpers.learners.a2c.train.train_a2c` (the results do not depend on it).
    """
    n_maps, reps = seeds.shape
    arm_names = list(warm)
    map_idx = np.tile(np.repeat(np.arange(n_maps), reps), len(arm_names))
    rep_idx = np.tile(np.arange(reps), n_maps * len(arm_names))
    arm_idx = np.repeat(np.arange(len(arm_names)), n_maps * reps)
    warm_all = np.full((len(map_idx), N_STATES), -1, dtype=np.int64)
    for k, arm in enumerate(arm_names):
        if warm[arm] is not None:
            warm_all[arm_idx == k] = np.asarray(warm[arm]).reshape(-1, N_STATES)
    tables = tables_from_maps(maps[map_idx])
    result = train_a2c(tables, seeds[map_idx, rep_idx], settings, warm_all, progress=progress, workers=workers)
    warm_solves = reaches_goal(np.maximum(warm_all, 0), tables, settings.max_eval_steps) & (warm_all[:, 0] >= 0)
    frame = pd.DataFrame({
        "setting": setting_name, "map": map_idx, "goal_edge": np.asarray(goal_edges)[map_idx],
        "map_seed": np.asarray(map_seeds)[map_idx], "arm": np.asarray(arm_names)[arm_idx], "rep": rep_idx,
        "run_seed": seeds[map_idx, rep_idx], "episodes": result.episodes, "stopped_at": result.stopped_at, "solved": result.solved,
        "env_steps": result.env_steps, "train_wins": result.wins, "diverged": result.diverged,
        "dead_states": result.dead_states, "distinct_actions": distinct_actions(result.policy, tables.terminal),
        "warm_policy_solves": warm_solves, **warm_start_diagnostics(result.diagnostics),
    })
    return frame, result.policy


def warm_start_diagnostics(diagnostics):
    """Runs-table columns from the kernel's sums over the warm-start episodes (helpers.learners.a2c.train.DIAGNOSTICS):
    ``push_<source>``, the mean advantage-weighted push on the actor of one replayed entry whose
    action came from that source (NaN without such entries), and ``actor_grad_norm``, the mean
    L2 norm of the actor's gradient per update (NaN without updates)."""
    d = dict(zip(DIAGNOSTICS, np.asarray(diagnostics, float).T))
    with np.errstate(invalid="ignore", divide="ignore"):
        out = {f"push_{src}": np.where(d[f"n_{src}"] > 0, d[f"push_{src}"] / d[f"n_{src}"], np.nan)
               for src in SOURCES}
        out["actor_grad_norm"] = np.where(d["n_updates"] > 0, d["actor_grad"] / d["n_updates"], np.nan)
    return out


def distinct_actions(policies, terminal):
    """(N,) number of different actions a greedy policy takes over the non-terminal states
    (1 means the actor ignores the state)."""
    return np.array([len(np.unique(p[~t])) for p, t in zip(policies, terminal)])
