"""Following deterministic policies on a task's dynamics."""
import numpy as np


def follow(policy, start, next_state, terminal, max_steps=64):
    """States visited by a deterministic ``policy`` (S,) from ``start`` until a terminal
    state, a revisit (a loop never ends) or ``max_steps`` moves. Returns the list of states."""
    path, seen = [int(start)], {int(start)}
    for _ in range(max_steps):
        s = int(next_state[path[-1], policy[path[-1]]])
        path.append(s)
        if terminal[s] or s in seen:
            break
        seen.add(s)
    return path


def reaches_goal(policies, tables, max_steps=64):
    """(N,) bool: policy i, followed greedily from task i's start, enters task i's goal
    within ``max_steps`` moves without entering another terminal state. Batched over tasks."""
    policies = np.asarray(policies)
    rows = np.arange(tables.n_tasks)
    s = tables.start.copy()
    alive = np.ones(tables.n_tasks, dtype=bool)
    reached = np.zeros(tables.n_tasks, dtype=bool)
    for _ in range(max_steps):
        s = np.where(alive, tables.next_state[rows, s, policies[rows, s]], s)
        reached |= alive & tables.goal[rows, s]
        alive &= ~tables.terminal[rows, s]
    return reached
