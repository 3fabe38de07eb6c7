"""The reference Q-learner: one task, per step on the gymnasium environment, written plainly.
``helpers.learners.qlearning.q_learning`` is tested against it draw for draw; ``benchmarks/collection.py``
times it."""

import numpy as np

from helpers.learners.qlearning import N_DRAWS, QSettings


def choose_action(q_row, u, eps):
    """ε-greedy: explore if u0 < ε (action floor(4·u1)), else the best action, ties to the
    largest key among u2..u5."""
    if u[0] < eps:
        return int(u[1] * len(q_row))
    keys = np.where(q_row == q_row.max(), u[2:N_DRAWS], -1.0)
    return int(np.argmax(keys))


def q_learning_reference(env, settings=QSettings(), draw=None, q_init=None, reward=None):
    """Plain Q-learning of one task on a gymnasium env (with its TimeLimit).

    draw: callable returning the next N_DRAWS uniforms; reward: optional (S, A)
    table replacing the env's reward. Returns (Q, won, steps) like ``q_learning``.
    """
    n_states, n_actions = env.observation_space.n, env.action_space.n
    q = np.zeros((n_states, n_actions)) if q_init is None else np.array(q_init, dtype=np.float64)
    won, steps = [], []
    for episode in range(settings.n_episodes):
        s, _ = env.reset()
        eps = settings.epsilon(episode)
        for t in range(1, settings.max_steps + 1):  # noqa: B007 - the episode's length, read after the loop
            a = choose_action(q[s], draw(), eps)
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
