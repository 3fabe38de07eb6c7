"""Following deterministic policies on a task's dynamics: one compiled walk, used everywhere."""
import numpy as np

from helpers.jit import njit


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


def follow(policy, start, next_state, terminal, max_steps=64):
    """:func:`walk` as a list of states (for plots and tables)."""
    return [int(s) for s in walk(np.asarray(policy, np.int64), int(start), next_state, terminal, max_steps)]


def reaches_goal(policies, tables, max_steps=64):
    """(N,) bool: policy i, followed from task i's start, enters task i's goal within
    ``max_steps`` moves (a walk ends at the first terminal state it enters)."""
    return _reaches_goal(np.asarray(policies, np.int64), tables.start, tables.next_state, tables.terminal,
                         tables.goal, max_steps)


@njit(cache=True)
def _reaches_goal(policies, start, next_state, terminal, goal, max_steps):
    out = np.zeros(len(policies), np.bool_)
    for i in range(len(policies)):
        out[i] = goal[i, walk(policies[i], start[i], next_state[i], terminal[i], max_steps)[-1]]
    return out
