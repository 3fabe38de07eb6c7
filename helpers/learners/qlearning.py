"""Tabular Q-learning (section 3.3.1), compiled and run over many tasks at once.

The recipe, for every task, episode after episode from its start state (an episode ends on
entering a terminal state or after ``max_steps`` steps):

    a  = ε-greedy(Q[s])                       (see :func:`choose_action`)
    s', r = dynamics(s, a)
    Q[s, a] += α (r + γ · max Q[s'] · [s' not terminal] − Q[s, a])

ε falls by 1/n_episodes after each episode. Tasks advance in lock-step, one column of draws
per task per step: task i's k-th step uses column i of the k-th (N_DRAWS, N) draw, so the
results do not depend on which other tasks share the batch. The kernel consumes the draws in
chunks of steps. The per-task gymnasium learner it is tested against, draw for draw, lives in
``tests/qlearning_reference.py``.
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from helpers.env.frozenlake import MAX_EPISODE_STEPS, N_ACTIONS, TaskTables
from helpers.jit import njit

N_DRAWS = 2 + N_ACTIONS  # per step: explore coin, random action, one tie-break key per action


@dataclass(frozen=True)
class QSettings:
    """The dissertation's Q-learning settings (section 3.3.1)."""

    n_episodes: int = 2000
    """episodes per task"""
    alpha: float = 0.81
    """learning rate"""
    gamma: float = 0.96
    """discount factor"""
    max_steps: int = MAX_EPISODE_STEPS
    """steps of an episode before it is truncated"""
    eps_start: float = 0.9
    """exploration rate of episode 0; it falls by 1 / n_episodes per episode, floored at 0"""

    def __post_init__(self):
        for name in ("n_episodes", "max_steps"):
            if getattr(self, name) < 1:
                raise ValueError(f"QSettings.{name} must be at least 1, not {getattr(self, name)!r}")
        if not 0 < self.alpha <= 1 or not 0 <= self.gamma <= 1:
            raise ValueError(
                f"QSettings needs 0 < alpha <= 1 and 0 <= gamma <= 1, not alpha={self.alpha!r}, gamma={self.gamma!r}"
            )

    def epsilon(self, episode: int | np.ndarray) -> np.ndarray:
        """ε for 0-based ``episode``: ε_start − episode / n_episodes, floored at 0.

        Args:
            episode: 0-based episode index (or an array of them).

        Returns:
            ε of each episode, as a numpy value.
        """
        return np.maximum(self.eps_start - episode / self.n_episodes, 0.0)


@dataclass
class QResult:
    q: np.ndarray  # (N, S, A) final Q tables
    won: np.ndarray  # (N, n_episodes) bool, episode ended in a goal state
    steps: np.ndarray  # (N, n_episodes) int, env steps of each episode
    visited: np.ndarray  # (N, S, A) bool, (s, a) pairs taken at least once


@njit(cache=True)
def choose_action(q: np.ndarray, s: int, u: np.ndarray, eps: float) -> int:
    """ε-greedy on the Q table ``q`` (S, A) at state s, with the step's uniforms ``u`` (N_DRAWS,).

    Explore if u0 < ε and take action floor(A·u1); otherwise take argmax Q[s] with ties
    broken uniformly at random by the keys u2..u5 (the tied action with the largest key,
    the first of equal keys).

    Args:
        q: one task's Q table (S, A).
        s: the current state.
        u: the step's uniforms (N_DRAWS,).
        eps: the exploration rate ε.

    Returns:
        The action.
    """
    if u[0] < eps:
        return int(u[1] * N_ACTIONS)  # u < 1, so at most A - 1
    best = q[s, 0]
    for a in range(1, N_ACTIONS):
        best = max(best, q[s, a])
    action, key = 0, -1.0
    for a in range(N_ACTIONS):
        if q[s, a] == best and u[2 + a] > key:
            action, key = a, u[2 + a]
    return action


def greedy_policy(q: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Greedy actions (..., S) of Q tables (..., S, A), ties broken uniformly at random.

    Args:
        q: Q tables (..., S, A).
        rng: draws the tie-break keys.

    Returns:
        The int actions (..., S).
    """
    q = np.asarray(q)
    keys = rng.random(q.shape)
    is_best = q == q.max(axis=-1, keepdims=True)
    return np.argmax(np.where(is_best, keys, -1.0), axis=-1)


@njit(cache=True)
def q_learning_steps(
    q: np.ndarray,
    u: np.ndarray,
    state: np.ndarray,
    episode: np.ndarray,
    t: np.ndarray,
    won: np.ndarray,
    steps: np.ndarray,
    visited: np.ndarray,
    next_state: np.ndarray,
    reward: np.ndarray,
    terminal: np.ndarray,
    goal: np.ndarray,
    start: np.ndarray,
    alpha: float,
    gamma: float,
    eps_start: float,
    n_episodes: int,
    max_steps: int,
) -> int:
    """Advance every unfinished task i by the lock-steps of the draws ``u`` (K, N_DRAWS, N).

    In place: Q tables q (N, S, A), the tasks' state, episode and step counters, and the
    records won, steps (N, n_episodes) and visited (N, S, A). Returns the episodes finished.

    Args:
        q: Q tables (N, S, A), updated in place.
        u: the uniforms of K lock-steps (K, N_DRAWS, N).
        state, episode, t: per task (N,), its state, 0-based episode and step within the episode (in place).
        won, steps: per task and episode (N, n_episodes): entered a goal state; env steps (in place).
        visited: (N, S, A), set where (s, a) was taken (in place).
        next_state, reward, terminal, goal, start: the tasks' dynamics, as in
            :class:`helpers.env.frozenlake.TaskTables`.
        alpha, gamma, eps_start, n_episodes, max_steps: as in :class:`QSettings`.

    Returns:
        The number of episodes finished by these steps.
    """
    finished = 0
    for i in range(len(state)):
        qi, s, ep, ti = q[i], state[i], episode[i], t[i]
        eps = max(eps_start - ep / n_episodes, 0.0)
        for k in range(u.shape[0]):
            if ep >= n_episodes:
                break
            a = choose_action(qi, s, u[k, :, i], eps)
            s2 = next_state[i, s, a]
            best_next = qi[s2, 0]
            for b in range(1, N_ACTIONS):
                best_next = max(best_next, qi[s2, b])
            discount = 0.0 if terminal[i, s2] else gamma
            qi[s, a] += alpha * ((reward[i, s, a] + discount * best_next) - qi[s, a])
            visited[i, s, a] = True
            ti += 1
            s = s2
            if terminal[i, s2] or ti >= max_steps:
                won[i, ep], steps[i, ep] = goal[i, s2], ti
                s, ti = start[i], 0
                ep += 1
                finished += 1
                eps = max(eps_start - ep / n_episodes, 0.0)
        state[i], episode[i], t[i] = s, ep, ti
    return finished


def q_learning(
    tables: TaskTables,
    settings: QSettings = QSettings(),
    rng: np.random.Generator | None = None,
    q_init: np.ndarray | None = None,
    draw: Callable[[], np.ndarray] | None = None,
    progress=None,
    chunk: int = 16,
) -> QResult:
    """Q-learning on every task of ``tables`` at once (see the module docstring).

    rng: numpy Generator (default: seed 0), drawn as ``rng.random((N_DRAWS, N))`` per
    lock-step (in chunks of ``chunk`` steps, the same numbers; small chunks stay in cache); draw: optional callable
    returning the (N_DRAWS, N) uniforms of the next step, replacing ``rng``;
    q_init: optional (N, S, A) prior Q (copied); progress: optional tqdm-like bar,
    updated with episodes finished.

    Args:
        tables: the N tasks' dynamics.
        settings: the learner's settings.
        rng: the draws' generator (default: seed 0).
        q_init: the prior Q tables (N, S, A), or None for zeros.
        draw: returns the next step's (N_DRAWS, N) uniforms, in place of ``rng``.
        progress: a tqdm-like bar (``update(n)``), or None.
        chunk: lock-steps drawn at once.

    Returns:
        The final Q tables and the per-episode records of every task.

    Raises:
        ValueError: ``q_init`` of another shape than (N, S, A).
    """
    n = tables.n_tasks
    n_states = tables.next_state.shape[1]
    q = np.zeros((n, n_states, N_ACTIONS)) if q_init is None else np.array(q_init, dtype=np.float64)
    if q.shape != (n, n_states, N_ACTIONS):
        raise ValueError(f"q_init has shape {q.shape}, expected {(n, n_states, N_ACTIONS)}")
    if draw is None:
        rng = np.random.default_rng(0) if rng is None else rng
        next_draws = lambda: rng.random((chunk, N_DRAWS, n))  # noqa: E731
    else:
        next_draws = lambda: np.stack([draw() for _ in range(chunk)])  # noqa: E731
    won = np.zeros((n, settings.n_episodes), dtype=bool)
    steps = np.zeros((n, settings.n_episodes), dtype=np.int32)
    visited = np.zeros(q.shape, dtype=bool)
    state, episode, t = tables.start.copy(), np.zeros(n, np.int64), np.zeros(n, np.int64)
    while episode.min() < settings.n_episodes:
        done = q_learning_steps(
            q,
            next_draws(),
            state,
            episode,
            t,
            won,
            steps,
            visited,
            tables.next_state,
            tables.reward,
            tables.terminal,
            tables.goal,
            tables.start,
            settings.alpha,
            settings.gamma,
            settings.eps_start,
            settings.n_episodes,
            settings.max_steps,
        )
        if progress is not None and done:
            progress.update(done)
    return QResult(q, won, steps, visited)
