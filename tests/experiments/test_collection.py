import numpy as np
import pytest

from helpers.artifacts import load_npz
from helpers.env.frozenlake import tables_from_maps
from helpers.env.maps import EDGES
from helpers.env.policies import reaches_goal
from helpers.env.rewards import FIT_DECIMALS
from helpers.experiments.collection import TASK_KEYS, collect, first_solved, task_seeds
from helpers.learners.qlearning import QSettings
from helpers.paths import repo_path


@pytest.fixture(scope="module")
def small():
    return collect(tasks_per_edge=3, seed=11, settings=QSettings(n_episodes=600))


def check_dataset(d, per_edge):
    n = 4 * per_edge
    assert d["maps"].shape == (n, 8, 8) and d["maps"].dtype.kind == "U"
    assert d["q"].shape == (n, 64, 4) and d["q"].dtype == np.float32
    assert d["policy"].shape == (n, 64) and d["policy"].dtype.kind == "i"
    assert d["reward"].shape == (n, 132) and d["reward"].dtype == np.float32
    assert d["wins"].shape == d["seed"].shape == d["goal_edge"].shape == (n,)
    assert [(d["goal_edge"] == e).sum() for e in EDGES] == [per_edge] * 4
    assert (d["maps"] == "H").sum(axis=(1, 2)).tolist() == [7] * n
    # every stored policy, followed greedily from S, reaches G
    assert reaches_goal(d["policy"], tables_from_maps(d["maps"])).all()
    assert d["solved"].all()


def test_small_collection_is_complete_and_solved(small):
    check_dataset(small, 3)
    assert set(TASK_KEYS) <= set(small)


def test_collection_is_seeded(small):
    again = collect(tasks_per_edge=3, seed=11, settings=QSettings(n_episodes=600))
    for key in TASK_KEYS:
        np.testing.assert_array_equal(small[key], again[key])


def test_committed_paper_dataset():
    d = load_npz(repo_path("data/tasks.npz"), keys=TASK_KEYS)
    check_dataset(d, 200)
    assert len(np.unique(d["seed"])) == 800


def test_first_solved_keeps_seed_order_per_edge():
    edge = np.array(["top", "top", "top", "bottom", "bottom", "left", "left", "right"])
    solved = np.array([False, True, True, True, False, True, True, True])
    assert first_solved(edge, solved, 1).tolist() == [1, 3, 5, 7]
    assert first_solved(edge, solved, 2) is None


def test_task_seeds_are_distinct_and_stable():
    s = task_seeds(5, 1000)
    assert len(np.unique(s)) == 1000 and np.array_equal(s[:10], task_seeds(5, 10))


@pytest.mark.slow  # Q-learning on every committed task
def test_the_compiled_collection_rebuilds_the_committed_tasks_bit_for_bit():
    # the compiled Q-learner consumes the same draws as the numpy learner that made data/tasks.npz
    # (notebook 01 at its paper parameters: 200 tasks per edge, seed 2018), bit for bit. The regressed
    # rewards are stored on fit_reward's 1e-9 grid, where OpenBLAS's CPU-dependent last bits vanish; a
    # data/tasks.npz written before that grid (raw least-squares solutions, within 3e-14 of any rebuild,
    # 1.4e-11 from the nearest rounding boundary) is put on the grid first, as notebook 01 now stores it.
    committed = load_npz(repo_path("data") / "tasks.npz", keys=TASK_KEYS)
    rebuilt = collect(tasks_per_edge=200, seed=2018)
    stored = committed["reward"]
    on_grid = (np.round(stored.astype(np.float64), FIT_DECIMALS) + 0.0).astype(stored.dtype)
    for k in TASK_KEYS:
        np.testing.assert_array_equal(rebuilt[k], on_grid if k == "reward" else committed[k], err_msg=k)


def test_too_few_solved_candidates_is_a_clear_error():
    with pytest.raises(RuntimeError, match="solved too few"):
        collect(tasks_per_edge=1, seed=3, settings=QSettings(n_episodes=1))
