"""Tabular Q-learning (section 3.3.1), batched over tasks, and a per-task reference.

Both learners follow the same recipe, written once in the docstring of
:func:`q_learning`, and consume the same random draws, so that fed identical
draws they produce identical Q tables (``tests/test_qlearning.py``).
"""
from dataclasses import dataclass

import numpy as np

from helpers.envs import MAX_EPISODE_STEPS, N_ACTIONS

N_DRAWS = 2 + N_ACTIONS  # per step: explore coin, random action, one tie-break key per action


@dataclass
class QSettings:
    n_episodes: int = 2000
    alpha: float = 0.81
    gamma: float = 0.96
    max_steps: int = MAX_EPISODE_STEPS
    eps_start: float = 0.9

    def epsilon(self, episode):
        """ε for 0-based ``episode``: ε_start − episode / n_episodes, floored at 0."""
        return np.maximum(self.eps_start - episode / self.n_episodes, 0.0)


@dataclass
class QResult:
    q: np.ndarray        # (N, S, A) final Q tables
    won: np.ndarray      # (N, n_episodes) bool, episode ended in a goal state
    steps: np.ndarray    # (N, n_episodes) int, env steps of each episode
    visited: np.ndarray  # (N, S, A) bool, (s, a) pairs taken at least once


def choose_action(q, u, eps):
    """ε-greedy, action axis first: q (A, ...) Q values, u (N_DRAWS, ...) uniforms.

    Explore if u0 < ε and take action floor(A·u1); otherwise take argmax Q with ties
    broken uniformly at random by the keys u2..u5 (the tied action with the largest key).
    """
    random_action = (u[1] * N_ACTIONS).astype(np.int64)  # u < 1, so at most A - 1
    keys = np.where(q == q.max(axis=0), u[2:], -1.0)
    return np.where(u[0] < eps, random_action, argmax4(keys))


def argmax4(x):
    """argmax over axis 0 of a (4, n) array by pairwise comparisons (~2x numpy's argmax here)."""
    left = (x[1] > x[0]).astype(np.int64)
    right = 2 + (x[3] > x[2])
    return np.where(np.maximum(x[2], x[3]) > np.maximum(x[0], x[1]), right, left)


def greedy_policy(q, rng):
    """Greedy actions (..., S) of Q tables (..., S, A), ties broken uniformly at random."""
    q = np.asarray(q)
    keys = rng.random(q.shape)
    is_best = q == q.max(axis=-1, keepdims=True)
    return np.argmax(np.where(is_best, keys, -1.0), axis=-1)


def q_learning(tables, settings=QSettings(), rng=None, q_init=None, draw=None, progress=None):
    """Q-learning on every task of ``tables`` at once.

    Each task runs its own sequence of ``n_episodes`` episodes from its start state;
    an episode ends on entering a terminal state or after ``max_steps`` steps. Each step:
    a = ε-greedy(Q[s]) (see :func:`choose_action`), s', r = dynamics(s, a),
    Q[s, a] += α (r + γ · max Q[s'] · [s' not terminal] − Q[s, a]).
    ε decreases by 1/n_episodes after each episode. Tasks step in lock-step, one
    draw column per task per step, so task i's k-th step uses column i of the k-th draw.

    rng: numpy Generator (default: seed 0); draw: optional callable returning the
    (N_DRAWS, N) uniforms of the next step, replacing ``rng.random``;
    q_init: optional (N, S, A) prior Q (copied); progress: optional tqdm-like bar,
    updated with episodes finished.
    """
    n = tables.n_tasks
    if draw is None:
        rng = np.random.default_rng(0) if rng is None else rng
        draw = lambda: rng.random((N_DRAWS, n))  # noqa: E731
    n_states = tables.next_state.shape[1]
    q = np.zeros((n, n_states, N_ACTIONS)) if q_init is None else np.array(q_init, dtype=np.float64)
    if q.shape != (n, n_states, N_ACTIONS):
        raise ValueError(f"q_init has shape {q.shape}, expected {(n, n_states, N_ACTIONS)}")
    n_eps = settings.n_episodes
    won = np.zeros(n * n_eps, dtype=bool)
    steps = np.zeros(n * n_eps, dtype=np.int32)
    visited = np.zeros(n * n_states * N_ACTIONS, dtype=bool)
    # Q action-first, q_cols[a, task * S + s] = Q[task, s, a]: gathers of (A, n) columns stay
    # contiguous, which makes the per-step max and argmax several times faster.
    q_cols = np.ascontiguousarray(q.reshape(-1, N_ACTIONS).T)
    q_cols_flat, n_rows = q_cols.reshape(-1), n * n_states
    next_flat, reward_flat = tables.next_state.reshape(-1), tables.reward.reshape(-1)
    discount = np.where(tables.terminal, 0.0, settings.gamma).reshape(-1)  # γ, or 0 into a terminal state
    terminal_flat, goal_flat = tables.terminal.reshape(-1), tables.goal.reshape(-1)
    # per running task: its id, row offset, state, episode, step within the episode, ε
    task = np.arange(n)
    base = task * n_states
    s = tables.start.copy()
    episode = np.zeros(n, dtype=np.int64)
    t = np.zeros(n, dtype=np.int64)
    eps = settings.epsilon(episode)
    while len(task):
        u = draw()
        u = u if len(task) == n else u.take(task, axis=1)
        row = base + s
        a = choose_action(q_cols.take(row, axis=1), u, eps)
        sa = row * N_ACTIONS + a
        s2 = next_flat[sa]
        row2 = base + s2
        target = reward_flat[sa] + discount[row2] * q_cols.take(row2, axis=1).max(axis=0)
        q_index = a * n_rows + row
        q_cols_flat[q_index] += settings.alpha * (target - q_cols_flat[q_index])
        visited[sa] = True
        t += 1
        ended = terminal_flat[row2] | (t >= settings.max_steps)
        s = s2
        if ended.any():
            fin = task[ended] * n_eps + episode[ended]
            won[fin] = goal_flat[row2[ended]]
            steps[fin] = t[ended]
            s[ended], t[ended] = tables.start[task[ended]], 0
            episode[ended] += 1
            eps[ended] = settings.epsilon(episode[ended])
            if progress is not None:
                progress.update(int(ended.sum()))
            keep = episode < n_eps
            if not keep.all():
                task, base, s, episode, t, eps = (x[keep] for x in (task, base, s, episode, t, eps))
    q = q_cols.T.reshape(n, n_states, N_ACTIONS).copy()
    return QResult(q, won.reshape(n, n_eps), steps.reshape(n, n_eps), visited.reshape(q.shape))


def q_learning_reference(env, settings=QSettings(), draw=None, q_init=None, reward=None):
    """Plain Q-learning of one task on a gymnasium env (with its TimeLimit).

    draw: callable returning the next N_DRAWS uniforms; reward: optional (S, A)
    table replacing the env's reward. Returns (Q, won, steps) like :func:`q_learning`.
    """
    n_states, n_actions = env.observation_space.n, env.action_space.n
    q = np.zeros((n_states, n_actions)) if q_init is None else np.array(q_init, dtype=np.float64)
    won, steps = [], []
    for episode in range(settings.n_episodes):
        s, _ = env.reset()
        eps = settings.epsilon(episode)
        for t in range(1, settings.max_steps + 1):
            a = int(choose_action(q[s], draw(), eps))
            s2, r, terminated, truncated, _ = env.step(a)
            if reward is not None:
                r = reward[s, a]
            target = r + (0.0 if terminated else settings.gamma * q[s2].max())
            q[s, a] += settings.alpha * (target - q[s, a])
            s = s2
            if terminated or truncated:
                break
        won.append(bool(terminated and env.unwrapped.desc.ravel()[s] == b"G"))
        steps.append(t)
    return q, np.array(won), np.array(steps)
