"""Data for the task-conditioned policy generators (notebook 06).

* a task is its map, seen as three planes of one binary input per state: holes, S and G
  (:func:`task_planes`, 192 float32 values on the 8x8 map);
* the training policies are shortest-path optimal policies computed on each map by
  breadth-first value iteration (:func:`optimal_policies`), ties among equally short
  actions broken at random, so one map has several optimal policies and a generator
  has a real distribution to learn;
* training sets of any size come from :func:`helpers.experiments.collection.collect` with their own
  seed (its maps and Q-learning policies are kept beside the optimal ones);
* held-out maps are made by :func:`helpers.env.maps.generate_map` from a separate seed
  range and exclude every training map.

Maps of any size work: the functions of a map stack read its side from the stack's shape; those that
make maps (:func:`collected_set`, :func:`fresh_maps`) take the :class:`~helpers.env.world.World`
(default: the dissertation's 8x8 with 7 holes).
"""

import time

import numpy as np

from helpers.artifacts import load_npz, save_npz
from helpers.env.frozenlake import MAX_EPISODE_STEPS, N_ACTIONS, tables_from_maps
from helpers.env.maps import EDGES, generate_map
from helpers.env.world import DEFAULT
from helpers.experiments.collection import collect
from helpers.learners.qlearning import QSettings
from helpers.paths import repo_path
from helpers.seeds import stream

PLANES = ("H", "S", "G")
UNREACHABLE = 10**6  # distance of states from which G cannot be reached


def task_planes(maps):
    """(n, size, size) maps -> (n, 3 * size * size) float32: the hole, S and G planes, flattened in that order."""
    flat = np.asarray(maps).reshape(len(maps), -1)
    return np.concatenate([(flat == c) for c in PLANES], axis=1).astype(np.float32)


def goal_distances(maps):
    """(n, S) int: fewest moves from each state to G (0 at G, UNREACHABLE at holes and
    at states cut off from G), by value iteration on the deterministic dynamics."""
    tables = tables_from_maps(maps)
    n, n_states = tables.terminal.shape
    holes = tables.terminal & ~tables.goal
    dist = np.where(tables.goal, 0, UNREACHABLE)
    rows = np.arange(n)[:, None, None]
    for _ in range(n_states):
        via = dist[rows, tables.next_state].min(axis=2) + 1
        new = np.where(tables.terminal, dist, np.minimum(via, UNREACHABLE))
        new[holes] = UNREACHABLE
        if np.array_equal(new, dist):
            break
        dist = new
    return dist


def optimal_action_mask(maps):
    """(n, S, 4) bool: the actions that lead one step closer to G. Where no action does
    (holes, G, states cut off from G) the actions that do not enter a hole are allowed,
    or all four if every action enters a hole."""
    tables = tables_from_maps(maps)
    dist = goal_distances(maps)
    rows = np.arange(len(dist))[:, None, None]
    after = dist[rows, tables.next_state]
    best = (after == dist[:, :, None] - 1) & (dist[:, :, None] < UNREACHABLE)
    holes = tables.terminal & ~tables.goal
    safe = ~holes[rows, tables.next_state]
    fallback = np.where(safe.any(axis=2, keepdims=True), safe, True)
    return np.where(best.any(axis=2, keepdims=True), best, fallback)


TIE_BREAKS = ("random", "first")


def optimal_policies(maps, seed, n_per_map=1, tie_break="random"):
    """(n, S) (or (n, n_per_map, S)) int8 shortest-path policies, each state's action drawn
    uniformly at random among its optimal ones (:func:`optimal_action_mask`); ``tie_break="first"``:
    always the optimal action of lowest index (one fixed rule, the same on every map)."""
    if tie_break not in TIE_BREAKS:
        raise ValueError(f"unknown tie_break {tie_break!r}: use one of {TIE_BREAKS}")
    mask = optimal_action_mask(maps)
    if tie_break == "first":
        first = mask.argmax(axis=-1).astype(np.int8)
        return first if n_per_map == 1 else np.repeat(first[:, None], n_per_map, axis=1)
    if n_per_map > 1:
        mask = np.broadcast_to(mask[:, None], (len(mask), n_per_map, *mask.shape[1:]))
    keys = np.where(mask, np.random.default_rng(seed).random(mask.shape), -1.0)
    return keys.argmax(axis=-1).astype(np.int8)


def collected_set(n_tasks, seed, path=None, q_episodes=2000, reuse=None, world=DEFAULT):
    """A training set of ``n_tasks`` tasks (a quarter per goal edge) of ``world`` from
    :func:`helpers.experiments.collection.collect` with ``seed`` (Q-learning for ``q_episodes``
    episodes; 2000 is notebook 01's setting; episodes capped at ``world.cap(MAX_EPISODE_STEPS)``),
    plus its optimal policies.

    With ``path``, a file made earlier with the same size, seed, episodes and world is loaded instead of
    collecting again, and a new collection is saved there; ``reuse`` is a second, read-only place
    to look (e.g. the committed ``data/`` when a hand run writes to ``build/interactive/``). Returns
    a dict: maps, goal_edge, seed, q_policy (collect's greedy Q-learning policy), policy (optimal),
    collect_seconds, loaded.
    """
    if n_tasks % len(EDGES):
        raise ValueError(f"n_tasks={n_tasks} must be a multiple of {len(EDGES)} (one quarter per goal edge)")
    for candidate in (path, reuse):
        if candidate is not None and repo_path(candidate).exists():
            d = load_npz(candidate, keys=("maps", "goal_edge", "seed", "q_policy", "policy", "meta"))
            if tuple(d["meta"][[0, 1, 3]]) == (n_tasks, seed, q_episodes) and world.holds(d["maps"]):
                return {**d, "collect_seconds": float(d["meta"][2]) / 1000, "loaded": True}
    start = time.perf_counter()
    settings = QSettings(n_episodes=q_episodes, max_steps=world.cap(MAX_EPISODE_STEPS))
    raw = collect(tasks_per_edge=n_tasks // len(EDGES), seed=seed, settings=settings, world=world)
    seconds = time.perf_counter() - start
    out = dict(
        maps=raw["maps"],
        goal_edge=raw["goal_edge"],
        seed=raw["seed"],
        q_policy=raw["policy"].astype(np.int8),
        policy=optimal_policies(raw["maps"], seed=stream(seed, "optimal-policy tie-breaks")),
        meta=np.array([n_tasks, seed, int(seconds * 1000), q_episodes], dtype=np.int64),
    )
    if path is not None:
        save_npz(path, **out)
    return {**out, "collect_seconds": seconds, "loaded": False}


def fresh_maps(n_per_edge, exclude_maps, seed_base, world=DEFAULT):
    """(4 * n_per_edge, size, size) maps of ``world`` and their goal edges, from ``generate_map`` with seeds
    ``seed_base + j * 10**6 + k`` for edge j, skipping maps in ``exclude_maps`` and repeats."""
    seen = {m.tobytes() for m in np.asarray(exclude_maps, dtype="<U1")}
    maps, edges = [], []
    for j, edge in enumerate(EDGES):
        k, got = 0, 0
        while got < n_per_edge:
            m = generate_map(edge, seed_base + j * 10**6 + k, world.holes, world.size)
            k += 1
            if m.tobytes() not in seen:
                seen.add(m.tobytes())
                maps.append(m)
                edges.append(edge)
                got += 1
    return np.stack(maps), np.array(edges)


def overlap(maps, *others):
    """How many of ``maps`` (n, size, size) also occur in any of the map arrays ``others`` (counted by
    content, independently of how the maps were drawn)."""
    seen = {m.tobytes() for o in others for m in np.asarray(o, dtype="<U1")}
    return int(sum(m.tobytes() in seen for m in np.asarray(maps, dtype="<U1")))


def one_hot(policies):
    """Integer policies (..., S) -> one-hot float32 (..., S, 4)."""
    return np.eye(N_ACTIONS, dtype=np.float32)[np.asarray(policies, dtype=np.int64)]


def decision_states(maps):
    """(n, S) float32: 1 on the states whose action matters (neither hole nor G)."""
    flat = np.asarray(maps).reshape(len(maps), -1)
    return (~np.isin(flat, ["H", "G"])).astype(np.float32)
