"""Data collection (section 3.3): generate tasks, solve them with Q-learning, keep
Q*, the greedy policy and the regressed reward function of each."""

import numpy as np
import pandas as pd

from helpers.env.frozenlake import tables_from_maps
from helpers.env.maps import EDGES, generate_map, non_terminal
from helpers.env.policies import WALK_STEPS, reaches_goal
from helpers.env.rewards import fit_task_rewards, observed_transitions, predict
from helpers.env.world import DEFAULT
from helpers.learners.qlearning import QSettings, greedy_policy, q_learning
from helpers.seeds import stream

TASK_KEYS = (
    "maps",
    "goal_edge",
    "seed",
    "q",
    "policy",
    "reward",
    "wins",
    "steps",
    "episode_won",
    "solved",
    "visited",
    "candidate_goal_edge",
    "candidate_solved",
    "candidate_steps",
)


def task_seeds(seed, n):
    """``n`` distinct 32-bit map seeds derived from one experiment seed."""
    return np.array(
        [np.random.SeedSequence(seed, spawn_key=(i,)).generate_state(1)[0] for i in range(n)], dtype=np.int64
    )


def make_maps(goal_edges, seeds, world=DEFAULT):
    return np.stack([generate_map(edge, s, world.holes, world.size) for edge, s in zip(goal_edges, seeds)])


def learn(tables, settings, seed, progress=None, max_steps=WALK_STEPS):
    """Q-learning on every task, then its greedy policy and whether that policy reaches G within ``max_steps``."""
    result = q_learning(tables, settings, rng=np.random.default_rng(seed), progress=progress)
    policy = greedy_policy(result.q, np.random.default_rng(stream(seed, "greedy tie-breaks")))
    return result, policy, reaches_goal(policy, tables, max_steps)


def first_solved(goal_edge, solved, per_edge):
    """Indices of the first ``per_edge`` solved candidates of each edge (None if too few)."""
    picks = []
    for edge in EDGES:
        idx = np.nonzero((goal_edge == edge) & solved)[0][:per_edge]
        if len(idx) < per_edge:
            return None
        picks.append(idx)
    return np.concatenate(picks)


def collect(tasks_per_edge=200, seed=0, settings=QSettings(), spare=0.1, progress=None, world=DEFAULT):
    """Solve candidate tasks with batched Q-learning and return the arrays of ``data/tasks.npz``.

    The maps are of ``world`` (default: the dissertation's 8x8 with 7 holes); a task counts as solved when
    its greedy policy reaches G within ``world.cap(WALK_STEPS)`` moves (the episode cap is ``settings``').

    Under the dissertation's settings Q-learning does not solve every map (G found too rarely for
    its value to reach S), and the dataset keeps only solved tasks: each batch learns a ``spare`` share
    of extra candidates per edge, batches are drawn until every edge has ``tasks_per_edge`` solved
    candidates, and the first of each edge in seed order are kept. The candidates' goal edges and
    solved flags are returned too.
    """
    per_batch = tasks_per_edge + int(np.ceil(spare * tasks_per_edge)) + 1
    goal_edge = np.empty(0, dtype="<U6")
    seeds = np.empty(0, dtype=np.int64)
    maps = np.empty((0, world.size, world.size), dtype="<U1")
    parts = []
    for batch in range(100):
        new_edge = np.repeat(np.array(EDGES), per_batch)
        new_seeds = task_seeds(seed, len(seeds) + len(new_edge))[len(seeds) :]
        new_maps = make_maps(new_edge, new_seeds, world)
        parts.append(learn(tables_from_maps(new_maps), settings, seed + batch, progress, world.cap(WALK_STEPS)))
        goal_edge, seeds = np.concatenate([goal_edge, new_edge]), np.concatenate([seeds, new_seeds])
        maps = np.concatenate([maps, new_maps])
        solved = np.concatenate([p[2] for p in parts])
        keep = first_solved(goal_edge, solved, tasks_per_edge)
        if keep is not None:
            break
    else:
        raise RuntimeError(
            f"Q-learning with {settings} solved too few of {len(solved)} candidate tasks to keep "
            f"{tasks_per_edge} per goal edge; give it more episodes (n_episodes)"
        )
    result = {k: np.concatenate([getattr(p[0], k) for p in parts]) for k in ("q", "won", "steps", "visited")}
    candidate_steps = result["steps"].sum(axis=1)
    result = {k: v[keep] for k, v in result.items()}
    policy = np.concatenate([p[1] for p in parts])[keep]
    tables = tables_from_maps(maps[keep])
    reward = fit_task_rewards(result["visited"], tables.next_state, tables.reward)
    return dict(
        maps=maps[keep],
        goal_edge=goal_edge[keep],
        seed=seeds[keep],
        q=result["q"].astype(np.float32),
        policy=policy,
        reward=reward.astype(np.float32),
        wins=result["won"].sum(axis=1),
        steps=result["steps"].sum(axis=1),
        episode_won=result["won"],
        solved=solved[keep],
        visited=result["visited"],
        candidate_goal_edge=goal_edge,
        candidate_solved=solved,
        candidate_steps=candidate_steps,
    )


def regression_error(d):
    """Largest |fitted − observed| reward over every task's observed (s, a, s', r) tuples."""
    tables = tables_from_maps(d["maps"])
    worst = 0.0
    for w, v, nxt, rew in zip(d["reward"].astype(np.float64), d["visited"], tables.next_state, tables.reward):
        s, a, s2, r = observed_transitions(v, nxt, rew)
        worst = max(worst, float(np.abs(predict(w, s, a, s2) - r).max()))
    return worst


def valued_share(d):
    """Per task, the share of non-terminal states whose V* = max_a Q* is positive: states
    from which learning found a way to G. Elsewhere Q stays 0 and the greedy action is a tie."""
    states = non_terminal(d["maps"])
    return ((d["q"].max(axis=2) > 0) & states).sum(axis=1) / states.sum(axis=1)


def summary_by_edge(d):
    """Per goal edge: tasks, candidates tried and solved, wins and steps in training."""
    rows, valued = [], valued_share(d)
    for edge in EDGES:
        cand, mine = d["candidate_goal_edge"] == edge, d["goal_edge"] == edge
        rows.append(
            {
                "goal edge": edge,
                "tasks": int(mine.sum()),
                "candidates": int(cand.sum()),
                "candidates solved": d["candidate_solved"][cand].mean(),
                "stored policies reaching G": d["solved"][mine].mean(),
                "won episodes (mean)": d["wins"][mine].mean(),
                "won episodes (min)": int(d["wins"][mine].min()),
                "steps per episode (mean)": d["steps"][mine].mean() / d["episode_won"].shape[1],
                "non-terminal states valued (V*>0)": valued[mine].mean(),
            }
        )
    return pd.DataFrame(rows).set_index("goal edge")


def learning_curves(d, window=50):
    """Won fraction per episode, averaged over the tasks of each goal edge, smoothed."""
    kernel = np.ones(window) / window
    return pd.DataFrame(
        {
            edge: np.convolve(d["episode_won"][d["goal_edge"] == edge].mean(axis=0), kernel, mode="valid")
            for edge in EDGES
        }
    )
