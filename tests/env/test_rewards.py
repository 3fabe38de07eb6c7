import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from helpers.env.frozenlake import tables_from_maps
from helpers.env.maps import EDGES, generate_map
from helpers.env.rewards import (
    A_BLOCK,
    N_FEATURES,
    NEXT_BLOCK,
    S_BLOCK,
    arrival_reward,
    features,
    fit_reward,
    fit_task_rewards,
    goal_state,
    observed_transitions,
    predict,
    reward_table,
)
from helpers.learners.qlearning import QSettings, q_learning
from helpers.paths import ROOT


def learned_tasks(n=8):
    maps = np.stack([generate_map(EDGES[i % 4], 300 + i) for i in range(n)])
    tables = tables_from_maps(maps)
    return maps, tables, q_learning(tables, QSettings(n_episodes=400), rng=np.random.default_rng(0))


def test_features_are_aligned_one_hot_blocks():
    x = features([3, 10], [1, 2], [11, 9])
    assert x.shape == (2, N_FEATURES) == (2, 132)
    assert x[0, 3] == x[0, 64 + 1] == x[0, 68 + 11] == 1 and x[0].sum() == 3
    assert x[1, 10] == x[1, 64 + 2] == x[1, 68 + 9] == 1


def test_fit_reproduces_every_observed_reward_on_learned_tasks():
    maps, tables, res = learned_tasks()
    w = fit_task_rewards(res.visited, tables.next_state, tables.reward)
    assert w.shape == (8, 132)
    for i in range(len(maps)):
        s, a, s2, r = observed_transitions(res.visited[i], tables.next_state[i], tables.reward[i])
        assert len(r) > 50
        assert np.abs(predict(w[i], s, a, s2) - r).max() < 1e-6


def test_the_chosen_fit_puts_frozenlake_reward_on_arrival_in_g():
    maps, tables, res = learned_tasks(4)
    w = fit_task_rewards(res.visited, tables.next_state, tables.reward)
    assert res.won.any(axis=1).sum() >= 2
    for i in range(4):
        goal = np.argmax(maps[i].ravel() == "G")
        expected = np.zeros(132)
        if res.won[i].any():  # a task that never reached G saw only zero rewards: w = 0
            expected[NEXT_BLOCK.start + goal] = 1.0
            assert goal_state(w[i]) == goal
        np.testing.assert_allclose(w[i], expected, atol=1e-5)


def test_fit_recovers_a_known_additive_reward():
    rng = np.random.default_rng(0)
    s, a, s2 = rng.integers(0, 64, 3000), rng.integers(0, 4, 3000), rng.integers(0, 64, 3000)
    true = np.concatenate([rng.normal(size=64), rng.normal(size=4), rng.normal(size=64)])
    r = features(s, a, s2) @ true
    w = fit_reward(s, a, s2, r)
    np.testing.assert_allclose(features(s, a, s2) @ w, r, atol=1e-9)
    # the same function in another coding: blocks differ from `true` by constants only
    for block in (S_BLOCK, A_BLOCK, NEXT_BLOCK):
        assert np.ptp(w[block] - true[block]) < 1e-8


def test_the_chosen_fit_is_unique_among_exact_fits():
    s, a, s2 = [0, 1, 1], [0, 1, 2], [1, 2, 3]
    w = fit_reward(s, a, s2, [0.0, 1.0, 0.5])
    shifted = w.copy()
    shifted[S_BLOCK] += 0.1
    shifted[NEXT_BLOCK] -= 0.1  # an equally exact fit ...
    np.testing.assert_allclose(predict(shifted, s, a, s2), predict(w, s, a, s2))
    weight = np.where(np.arange(132) < 68, 1000.0, 1.0)
    assert np.sum((weight * w) ** 2) < np.sum((weight * shifted) ** 2)  # ... of larger weighted norm


def test_unseen_columns_are_zero():
    w = fit_reward([0, 1], [0, 0], [1, 2], [0.0, 1.0])
    used = features([0, 1], [0, 0], [1, 2]).any(axis=0)
    assert np.all(w[~used] == 0)


def test_reward_table_applies_the_map_dynamics():
    maps, tables, _ = learned_tasks(2)
    w = np.zeros((2, 132))
    w[:, NEXT_BLOCK.start + 5] = 1.0
    w[:, 2] = 0.25  # being in state 2
    w[:, A_BLOCK.start + 3] = -0.5  # action Up
    table = reward_table(w, tables.next_state)
    assert table.shape == (2, 64, 4)
    expected = (
        (tables.next_state == 5) * 1.0
        + (np.arange(64) == 2)[None, :, None] * 0.25
        + (np.arange(4) == 3)[None, None, :] * -0.5
    )
    np.testing.assert_allclose(table, expected)
    assert arrival_reward(w).shape == (2, 8, 8) and arrival_reward(w)[0, 0, 5] == 1.0


FIT_UNDER_CORETYPE = """
import hashlib
import numpy as np
from helpers.env.frozenlake import tables_from_maps
from helpers.env.maps import EDGES, generate_map
from helpers.env.rewards import fit_task_rewards
maps = np.stack([generate_map(EDGES[i % 4], 500 + i) for i in range(64)])
tables = tables_from_maps(maps)
visited = np.random.default_rng(0).random(tables.next_state.shape) < 0.6
for decimals in (None, 9):
    w = fit_task_rewards(visited, tables.next_state, tables.reward, decimals=decimals)
    print(hashlib.sha256(w.tobytes()).hexdigest())
"""


@pytest.mark.slow  # two subprocesses
@pytest.mark.skipif("avx2" not in Path("/proc/cpuinfo").read_text(), reason="OpenBLAS's Haswell kernels need AVX2")
def test_the_rounded_fits_are_the_same_bytes_under_two_openblas_kernels():
    # OpenBLAS chooses its kernels by CPU at run time; OPENBLAS_CORETYPE forces two CPUs' kernels on this one
    hashes = {}
    for core in ("Haswell", "Sandybridge"):
        env = {**os.environ, "OPENBLAS_CORETYPE": core}
        out = subprocess.run(
            [sys.executable, "-c", FIT_UNDER_CORETYPE], capture_output=True, text=True, cwd=ROOT, env=env
        )
        assert out.returncode == 0, out.stderr
        hashes[core] = out.stdout.split()
    raw, rounded = zip(*hashes.values())
    assert raw[0] != raw[1]  # LAPACK's own last bits differ between the two kernels...
    assert rounded[0] == rounded[1]  # ...and the 1e-9 grid removes them
