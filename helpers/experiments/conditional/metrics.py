"""Held-out evaluation of task-conditioned policy generators and their baselines (notebook 06).

Every source gives ``k`` policies per held-out map, an (m, k, S) integer array (S states; the maps' side
is read from their shape). Per map:

* **solve alone**: share of the k policies that, followed from S on the map, enter G
  within ``max_steps`` (:data:`MAX_STEPS`, 40 on the 8x8 map; another world passes
  ``world.cap(MAX_STEPS)``) moves without entering a hole (``policies.reaches_goal``);
  for a *ranked* source (nearest neighbour: sample j is the (j+1)-th nearest task) only
  the first policy counts, as the baseline it stands for uses one policy;
* **any of k**: whether at least one of the k policies does;
* **route validity**: share of the non-hole cells of S's edge from which the policy
  reaches G within ``max_steps`` (S itself is one of them);
* **safe states**: share of the decision states (neither hole nor G) whose action does
  not step into a hole;
* **diversity**: mean pairwise Hamming distance among the k policies, as a share of
  the decision states;
* **novelty**: distance from each policy to the nearest training policy, counted on
  the held-out map's decision states (0 = a copy of some training policy there);
* **distinct solving routes**: how many different S -> G state sequences the solving
  policies among the k follow (0 if none solves).

Intervals are percentile bootstraps over maps; two sources on the same maps are compared by
:mod:`helpers.comparison` on these per-map values (``protocol.compare_pairs``). How a walk from S ends
(:func:`walk_outcomes`): it solves, enters a hole, loops (comes back to a state it visited, a wall bump
included) or runs out of steps.
"""

import numpy as np
import pandas as pd

from helpers.env.frozenlake import TaskTables, tables_from_maps
from helpers.env.maps import EDGES, OPPOSITE, edge_states
from helpers.env.policies import follow, reaches_goal, walk
from helpers.env.world import World
from helpers.experiments.conditional.data import decision_states, one_hot, task_planes
from helpers.jit import njit

MAX_STEPS = 40  # the solve check's cap, declared for the 8x8 map
METRICS = (
    "solve alone",
    "any of k",
    "route validity",
    "safe states",
    "diversity",
    "novelty",
    "distinct solving routes",
)


def solve_cap(world):
    """The solve check's cap in ``world`` (a :class:`~helpers.env.world.World` or its name, "16x16/28"):
    :data:`MAX_STEPS` scaled by its number of states."""
    return (world if isinstance(world, World) else World.parse(world)).cap(MAX_STEPS)


def repeated_tables(maps, k):
    """Dynamics of every (map, sample) pair, map-major: row i * k + j is map i."""
    return tables_from_maps(np.repeat(np.asarray(maps), k, axis=0))


def solve_alone(policies, maps, max_steps=MAX_STEPS):
    """(m, k) bool: policy j for map i reaches G from S within ``max_steps``."""
    m, k, _ = policies.shape
    return reaches_goal(policies.reshape(m * k, -1), repeated_tables(maps, k), max_steps).reshape(m, k)


def route_validity(policies, maps, goal_edges, max_steps=MAX_STEPS):
    """(m, k) share of the non-hole cells of the edge opposite each map's goal edge from
    which each policy reaches G."""
    m, k, _ = policies.shape
    tables, flat = repeated_tables(maps, k), np.repeat(np.asarray(maps).reshape(m, -1), k, axis=0)
    size = np.shape(maps)[1]
    starts = np.stack([edge_states(OPPOSITE[e], size) for e in np.repeat(np.asarray(goal_edges), k)])  # (m*k, size)
    hits, counts = np.zeros(m * k), np.zeros(m * k)
    for pos in range(starts.shape[1]):
        cells = starts[:, pos]
        usable = flat[np.arange(m * k), cells] != "H"
        moved = TaskTables(tables.next_state, tables.reward, tables.terminal, tables.goal, cells)
        hits += usable & reaches_goal(policies.reshape(m * k, -1), moved, max_steps)
        counts += usable
    return (hits / counts).reshape(m, k)


def safe_states(policies, maps):
    """(m, k) share of decision states whose action does not enter a hole."""
    m, k, _ = policies.shape
    tables = tables_from_maps(maps)
    holes = tables.terminal & ~tables.goal
    nxt = np.take_along_axis(tables.next_state[:, None], policies[..., None].astype(np.int64), axis=3)[..., 0]
    into_hole = np.take_along_axis(np.broadcast_to(holes[:, None], (m, k, holes.shape[1])), nxt, axis=2)
    mask = decision_states(maps)[:, None, :]
    return ((~into_hole) * mask).sum(axis=2) / mask.sum(axis=2)


def diversity(policies, maps):
    """(m,) mean pairwise Hamming distance among each map's k policies (share of decision states)."""
    m, k, _ = policies.shape
    if k < 2:
        return np.full(m, np.nan)
    mask = decision_states(maps).astype(bool)
    counts = np.stack([(policies == a).sum(axis=1) for a in range(4)])  # (4, m, S)
    pairs = k * (k - 1) / 2
    differ = (pairs - (counts * (counts - 1) / 2).sum(axis=0)) / pairs  # (m, S)
    return (differ * mask).sum(axis=1) / mask.sum(axis=1)


def novelty(policies, maps, train_policies, chunk=512):
    """(m, k) distance to the nearest training policy on the held-out map's decision states."""
    m, k, n_states = policies.shape
    mask = decision_states(maps)
    train = one_hot(train_policies).reshape(len(train_policies), -1).T  # (4 * S, T)
    out = np.empty((m, k))
    for i in range(0, m, chunk):
        sl = slice(i, i + chunk)
        sample = one_hot(policies[sl]) * mask[sl, None, :, None]  # (c, k, S, 4)
        agree = sample.reshape(-1, n_states * 4) @ train  # (c*k, T)
        out[sl] = 1.0 - agree.max(axis=1).reshape(-1, k) / mask[sl].sum(axis=1, keepdims=True)
    return out


def distinct_routes(policies, maps, solved, max_steps=MAX_STEPS):
    """(m,) number of distinct S -> G state sequences among each map's solving policies."""
    tables = tables_from_maps(maps)
    out = np.zeros(len(maps))
    for i in range(len(maps)):
        routes = {
            tuple(follow(p, tables.start[i], tables.next_state[i], tables.terminal[i], max_steps))
            for p in policies[i][solved[i]]
        }
        out[i] = len(routes)
    return out


def per_map(policies, maps, goal_edges, train_policies=None, ranked=False, max_steps=MAX_STEPS):
    """One row per held-out map with every metric of the module docstring; ``ranked``: only each
    map's first policy counts toward *solve alone*."""
    solved = solve_alone(policies, maps, max_steps)
    return pd.DataFrame(
        {
            "solve alone": (solved[:, :1] if ranked else solved).mean(axis=1),
            "any of k": solved.any(axis=1).astype(float),
            "route validity": route_validity(policies, maps, goal_edges, max_steps).mean(axis=1),
            "safe states": safe_states(policies, maps).mean(axis=1),
            "diversity": diversity(policies, maps),
            "novelty": np.nan if train_policies is None else novelty(policies, maps, train_policies).mean(axis=1),
            "distinct solving routes": distinct_routes(policies, maps, solved, max_steps),
        }
    )


def bootstrap(frame, n_boot, seed, level=0.95):
    """Mean of each column and its percentile interval over ``n_boot`` resamples of the rows."""
    values = frame.to_numpy(dtype=float)
    idx = np.random.default_rng(seed).integers(0, len(values), (n_boot, len(values)))
    means = np.nanmean(values[idx], axis=1) if np.isnan(values).any() else values[idx].mean(axis=1)
    lo, hi = np.nanpercentile(means, [50 * (1 - level), 50 * (1 + level)], axis=0)
    return pd.DataFrame({"mean": np.nanmean(values, axis=0), "low": lo, "high": hi}, index=frame.columns)


def summary_row(frame, n_boot, seed, **labels):
    """One flat row: labels, then mean / low / high of every metric."""
    stats = bootstrap(frame, n_boot, seed)
    row = dict(labels)
    for metric in frame.columns:
        row.update(
            {
                metric: stats.loc[metric, "mean"],
                f"{metric} low": stats.loc[metric, "low"],
                f"{metric} high": stats.loc[metric, "high"],
            }
        )
    return row


def hamming_neighbours(maps, train_maps, k, leave_one_out=False):
    """(m, k) indices of the k training maps closest to each map by Hamming distance over
    the hole, S and G planes (ties to the lower index); ``leave_one_out``: never the map itself."""
    a, b = task_planes(maps), task_planes(train_maps)
    dist = a.sum(axis=1, keepdims=True) + b.sum(axis=1)[None] - 2 * (a @ b.T)
    if leave_one_out:
        np.fill_diagonal(dist, np.inf)
    return np.argsort(dist, axis=1, kind="stable")[:, :k]


def nearest_neighbour_policies(maps, train_maps, train_policies, k):
    """(m, k, S) the policies of each map's k nearest training tasks, nearest first."""
    return np.asarray(train_policies)[hamming_neighbours(maps, train_maps, k)]


def same_edge_policies(goal_edges, train_edges, train_policies, k, seed):
    """(m, k, S) training policies drawn at random among the tasks with the same goal edge."""
    rng = np.random.default_rng(seed)
    out = np.empty((len(goal_edges), k, np.asarray(train_policies).shape[1]), dtype=np.int8)
    for edge in EDGES:
        rows, pool = np.flatnonzero(goal_edges == edge), np.flatnonzero(train_edges == edge)
        out[rows] = np.asarray(train_policies)[pool[rng.integers(0, len(pool), (len(rows), k))]]
    return out


OUTCOMES = ("solves", "hole", "loop", "out of steps")


def walk_outcomes(policies, maps, max_steps=MAX_STEPS):
    """(m, k) int: how the walk of policy j from S on map i ends, an index into :data:`OUTCOMES`."""
    m, k, _ = policies.shape
    t = repeated_tables(maps, k)
    out = _outcomes(
        np.asarray(policies, np.int64).reshape(m * k, -1), t.start, t.next_state, t.terminal, t.goal, max_steps
    )
    return out.reshape(m, k)


@njit(cache=True)
def _outcomes(policies, start, next_state, terminal, goal, max_steps):
    out = np.zeros(len(policies), np.int64)
    for i in range(len(policies)):
        path = walk(policies[i], start[i], next_state[i], terminal[i], max_steps)
        last = path[-1]
        if goal[i, last]:
            out[i] = 0
        elif terminal[i, last]:
            out[i] = 1
        else:
            out[i] = 3
            for s in path[:-1]:
                if s == last:
                    out[i] = 2
    return out


def failure_modes(outcomes):
    """{failing samples, and the share of them per failure outcome} of (m, k) :func:`walk_outcomes`."""
    failing = outcomes[outcomes > 0]
    n = max(len(failing), 1)
    return {
        "failing samples": int(len(failing)),
        **{f"share {o}": float((failing == i).sum() / n) for i, o in enumerate(OUTCOMES) if i},
    }
