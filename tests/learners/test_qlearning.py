import numpy as np
import pytest

from helpers.env.frozenlake import make, tables_from_maps
from helpers.env.maps import EDGES, generate_map
from helpers.learners.qlearning import QSettings, choose_action, greedy_policy, q_learning
from qlearning_reference import q_learning_reference

SETTINGS = QSettings(n_episodes=300)


class RecordedDraws:
    """Serves fresh uniforms to the batched learner and keeps them for the reference."""

    def __init__(self, n, seed):
        self.rng, self.n, self.log = np.random.default_rng(seed), n, []

    def __call__(self):
        self.log.append(self.rng.random((6, self.n)))
        return self.log[-1]

    def column(self, i):
        it = iter(self.log)
        return lambda: next(it)[:, i]


def tasks(n=6, first_seed=40):
    maps = np.stack([generate_map(EDGES[i % 4], first_seed + i) for i in range(n)])
    return maps, tables_from_maps(maps)


def run_both(maps, tables, q_init=None, reward=None, seed=0):
    draws = RecordedDraws(len(maps), seed)
    batched_tables = tables if reward is None else tables.with_reward(reward)
    res = q_learning(batched_tables, SETTINGS, q_init=q_init, draw=draws)
    refs = [
        q_learning_reference(
            make(desc=m),
            SETTINGS,
            draw=draws.column(i),
            q_init=None if q_init is None else q_init[i],
            reward=None if reward is None else reward[i],
        )
        for i, m in enumerate(maps)
    ]
    return res, refs


def test_batched_equals_reference_given_the_same_draws():
    maps, tables = tasks()
    res, refs = run_both(maps, tables)
    for i, (q, won, steps) in enumerate(refs):
        np.testing.assert_array_equal(res.q[i], q)
        np.testing.assert_array_equal(res.won[i], won)
        np.testing.assert_array_equal(res.steps[i], steps)
    assert res.won.any(), "the check is vacuous if no task ever wins"


def test_batched_equals_reference_with_prior_q_and_reward_tables():
    maps, tables = tasks(4, first_seed=90)
    rng = np.random.default_rng(1)
    q_init = rng.random((4, 64, 4))
    reward = rng.normal(size=(4, 64, 4))
    res, refs = run_both(maps, tables, q_init=q_init, reward=reward, seed=3)
    for i, (q, won, steps) in enumerate(refs):
        np.testing.assert_array_equal(res.q[i], q)
        np.testing.assert_array_equal(res.won[i], won)
        np.testing.assert_array_equal(res.steps[i], steps)


def test_epsilon_schedule():
    s = QSettings(n_episodes=2000, eps_start=0.9)
    assert s.epsilon(0) == 0.9
    assert s.epsilon(1) == pytest.approx(0.9 - 1 / 2000)
    assert s.epsilon(1800) == pytest.approx(0.0) and s.epsilon(1999) == 0.0


def test_choose_action_explores_and_breaks_ties_at_random():
    q = np.array([[1.0, 0.0, 1.0, 0.5], [0.0, 2.0, 0.0, 2.0]])  # (S=2, A=4)
    u = np.array([0.95, 0.0, 0.1, 0.0, 0.3, 0.2])
    # state 0: actions 0 and 2 tie at 1.0 and the larger key (0.3) belongs to action 2
    assert choose_action(q, 0, u, 0.5) == 2
    # state 1: actions 1 and 3 tie with equal keys: the first; the largest key (0.9) is on action 0, not a best one
    assert choose_action(q, 1, np.array([0.95, 0.0, 0.9, 0.0, 0.0, 0.0]), 0.5) == 1
    assert choose_action(q, 0, u, 1.0) == 0  # explore: floor(4 * 0.0)
    assert choose_action(q, 0, np.array([0.2, 0.99, 0, 0, 0, 0]), 0.5) == 3
    counts = np.bincount([greedy_policy(np.zeros((1, 4)), np.random.default_rng(i))[0] for i in range(400)])
    assert counts.min() > 60, "ties in the greedy policy must not all go to Left"


def test_learns_to_reach_the_goal_and_reports_statistics():
    maps, tables = tasks(8, first_seed=7)
    res = q_learning(tables, QSettings(), rng=np.random.default_rng(0))
    assert res.won.shape == res.steps.shape == (8, 2000)
    assert res.steps.min() >= 1 and res.steps.max() <= 100
    # late episodes are greedy: most tasks win nearly all of them
    assert np.median(res.won[:, -100:].mean(axis=1)) > 0.9


def test_rejects_a_badly_shaped_prior():
    _, tables = tasks(2)
    with pytest.raises(ValueError, match="q_init has shape"):
        q_learning(tables, SETTINGS, q_init=np.zeros((3, 64, 4)))
