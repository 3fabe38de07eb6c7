"""Following deterministic policies on a task's dynamics: one compiled walk, used everywhere."""

import numpy as np

from helpers.jit import njit

WALK_STEPS = 64  # the default cap of a walk, declared for the 8x8 map (another world: World.cap(WALK_STEPS))


@njit(cache=True)
def walk(policy, start, next_state, terminal, max_steps):
    """States visited by the deterministic ``policy`` (S,) from ``start``: until a terminal
    state, a revisit (then it loops forever) or ``max_steps`` moves. Returns an int array."""
    path = np.empty(max_steps + 1, np.int64)
    seen = np.zeros(len(policy), np.bool_)
    path[0], seen[start] = start, True
    n = 1
    for _ in range(max_steps):
        s = next_state[path[n - 1], policy[path[n - 1]]]
        path[n] = s
        n += 1
        if terminal[s] or seen[s]:
            break
        seen[s] = True
    return path[:n]


def follow(policy, start, next_state, terminal, max_steps=WALK_STEPS):
    """:func:`walk` as a list of states (for plots and tables)."""
    return [int(s) for s in walk(np.asarray(policy, np.int64), int(start), next_state, terminal, max_steps)]


def reaches_goal(policies, tables, max_steps=WALK_STEPS):
    """(N,) bool: policy i, followed from task i's start, enters task i's goal within
    ``max_steps`` moves (a walk ends at the first terminal state it enters)."""
    return _reaches_goal(
        np.asarray(policies, np.int64), tables.start, tables.next_state, tables.terminal, tables.goal, max_steps
    )


@njit(cache=True)
def _reaches_goal(policies, start, next_state, terminal, goal, max_steps):
    out = np.zeros(len(policies), np.bool_)
    for i in range(len(policies)):
        out[i] = goal[i, walk(policies[i], start[i], next_state[i], terminal[i], max_steps)[-1]]
    return out


def reaches(policies, starts, next_state, stop, max_steps=WALK_STEPS):
    """(n, k) bool: policy i, followed under the dynamics ``next_state`` (S, A) from each of its
    starts ``starts[i]`` (n, k), enters a state of ``stop`` (S,) bool within ``max_steps`` >= 1
    moves (:func:`walk` with ``stop`` as the terminal states; the start itself does not count
    unless the walk comes back to it)."""
    policies, starts = np.asarray(policies, np.int64), np.asarray(starts, np.int64)
    if max_steps < 1:
        raise ValueError(f"max_steps = {max_steps}: a walk needs at least one move")
    return _reaches(policies, starts, np.asarray(next_state, np.int64), np.asarray(stop, np.bool_), max_steps)


@njit(cache=True)
def _reaches(policies, starts, next_state, stop, max_steps):
    out = np.zeros(starts.shape, np.bool_)
    for i in range(starts.shape[0]):
        for j in range(starts.shape[1]):
            out[i, j] = stop[walk(policies[i], starts[i, j], next_state, stop, max_steps)[-1]]
    return out


def solves(policies, tables, max_steps=WALK_STEPS):
    """(n, m) bool: policy i, followed from task j's start, enters task j's goal within
    ``max_steps`` moves (every policy on every task; :func:`reaches_goal` pairs them one to one)."""
    return _solves(
        np.asarray(policies, np.int64), tables.start, tables.next_state, tables.terminal, tables.goal, max_steps
    )


@njit(cache=True)
def _solves(policies, start, next_state, terminal, goal, max_steps):
    out = np.zeros((len(policies), len(start)), np.bool_)
    for i in range(len(policies)):
        for j in range(len(start)):
            out[i, j] = goal[j, walk(policies[i], start[j], next_state[j], terminal[j], max_steps)[-1]]
    return out
