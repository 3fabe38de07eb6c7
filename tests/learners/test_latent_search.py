"""Latent and raw policy search (helpers/learners/latent_search.py) on maps with known answers."""

import numpy as np
import pandas as pd
import pytest

from helpers.env.frozenlake import DOWN, LEFT, RIGHT, tables_from_maps
from helpers.learners import latent_search as ls


def desc(rows):
    return np.array([list(r) for r in rows])


# S top-left, G bottom-left; column 0 is free, so "Down everywhere" solves in 7 moves
OPEN = desc(["SFFFFFFF"] + ["FFFFFFFF"] * 6 + ["GFFFFFFF"])
# G walled in by holes: nothing can solve
WALLED = desc(["SFFFFFFF"] + ["FFFFFFFF"] * 5 + ["HFFFFFFF", "GHFFFFFF"])


def one_hot_probs(actions):
    p = np.zeros((len(actions), 64, 4))
    for i, a in enumerate(actions):
        p[i, :, a] = 1.0
    return p


def test_evaluate_solve_check_and_shaped_score():
    maps = ls.Maps(tables_from_maps(np.stack([OPEN])))
    probs = one_hot_probs([DOWN, LEFT, RIGHT])
    solves, score, policies = maps.evaluate(probs, [0, 0, 0], np.zeros((3, 0, 1)), ls.SearchSettings(), 0)
    assert solves.tolist() == [True, False, False]
    assert (policies[0] == DOWN).all() and (policies[2] == RIGHT).all()
    # Left at S bumps the wall: the walk ends at S, 7 rows from G -> (1 - 7/14) / 2
    # Right walks to the top-right corner (0, 7): 7 + 7 = 14 from G -> 0
    assert score.tolist() == [1.0, 0.25, 0.0]


def test_sampled_episodes_enter_the_score():
    maps = ls.Maps(tables_from_maps(np.stack([OPEN])))
    # probabilities: Left 0.5, Down 0.5 everywhere; argmax (ties low) is Left, which fails
    probs = np.zeros((1, 64, 4))
    probs[0, :, LEFT] = probs[0, :, DOWN] = 0.5
    down = np.full((1, 2, 100), 0.75)  # u = 0.75 draws Down every step: the episode enters G
    left = np.full((1, 2, 100), 0.25)  # u = 0.25 draws Left: stays at S for 100 steps
    assert maps.evaluate(probs, [0], down, ls.SearchSettings(), 2)[1][0] == pytest.approx((0.25 + 2) / 3)
    assert maps.evaluate(probs, [0], left, ls.SearchSettings(), 2)[1][0] == pytest.approx(0.25)


def test_charge_counts_every_episode_and_stops_at_budget():
    solves = np.array([False, False, True])
    assert ls._charge(0, solves, ls._cost(solves, 3), 100) == (9, 2, 3)  # 4 + 4 + 1
    assert ls._charge(0, solves, ls._cost(solves, 3), 8) == (8, -1, 2)  # the third check does not fit
    assert ls._charge(0, solves, ls._cost(solves, 3), 9) == (9, 2, 3)


def test_unsolvable_map_is_censored_at_the_budget():
    tables = tables_from_maps(np.stack([WALLED]))
    settings = ls.SearchSettings(budget=10, n_sampled=3)
    res = ls.cma_search(ls.RawSpace(), tables, [0], [1], settings)
    row = res.table.iloc[0]
    assert (row.episodes, bool(row.solved), row.candidates) == (10, False, 3)  # 4 + 4 + 2 (check, 1 episode)
    rnd = ls.random_search(ls.RawSpace(), tables, [0], [1], settings).table.iloc[0]
    assert (rnd.episodes, bool(rnd.solved)) == (10, False)


def test_searches_in_lock_step_do_not_depend_on_each_other():
    tables = tables_from_maps(np.stack([OPEN, WALLED, OPEN]))
    settings = ls.SearchSettings(budget=250)  # three generations of 20 candidates x 4 episodes on WALLED
    together = ls.cma_search(ls.RawSpace(), tables, [0, 1, 2], [5, 6], settings)
    alone = ls.cma_search(ls.RawSpace(), tables, [1], [6], settings)
    pd.testing.assert_frame_equal(together.table.iloc[[3]].reset_index(drop=True), alone.table)
    assert len(alone.means[0]) == 3
    np.testing.assert_array_equal(together.means[3][-1], alone.means[0][-1])
    rnd_together = ls.random_search(ls.RawSpace(), tables, [0, 2], [5], settings).table
    rnd_alone = ls.random_search(ls.RawSpace(), tables, [2], [5], settings).table
    pd.testing.assert_frame_equal(rnd_together.iloc[[-1]].reset_index(drop=True), rnd_alone)


def test_random_raw_search_needs_one_over_p_episodes():
    # S at (0, 0), G just below it: a uniformly random policy solves with some probability p
    # (measured on 20000 independent random policies); one episode per candidate, so the
    # episodes to the first solve are geometric with mean 1 / p
    from helpers.env.policies import reaches_goal

    small = desc(["SFFFFFFF", "GFFFFFFF"] + ["FFFFFFFF"] * 6)
    tables = tables_from_maps(np.stack([small]))
    many = tables_from_maps(np.repeat(small[None], 20000, axis=0))
    p = reaches_goal(np.random.default_rng(1).integers(4, size=(20000, 64)), many, 40).mean()
    res = ls.random_search(ls.RawSpace(), tables, [0], range(400), ls.SearchSettings(budget=1000)).table
    assert res.solved.all()
    assert res.episodes.mean() == pytest.approx(1 / p, abs=0.5)


@pytest.mark.slow  # builds a Keras generator
def test_generator_space_returns_the_generators_softmax():
    from helpers.generators import gans

    settings = gans.with_settings(gans.POLICY_SETTINGS, latent_dim=4)
    gen = gans.build_policy_generator(settings)
    space = ls.GeneratorSpace(gen)
    z = np.random.default_rng(0).standard_normal((5, 4)).astype(np.float32)
    probs = space.probs(z, np.zeros(5, int))
    assert space.dim == 4 and probs.shape == (5, 64, 4)
    np.testing.assert_allclose(probs.sum(axis=-1), 1.0, rtol=1e-5)
    assert np.array_equal(probs.argmax(axis=-1), gans.generate(gen, z).argmax(axis=-1))


def test_ratio_of_restricted_means_resamples_maps_with_both_values():
    from helpers.experiments.in_use import ratio_of_means

    est = ratio_of_means([2.0, 4.0, 6.0], [1.0, 2.0, 3.0], n_boot=200, seed=0)
    assert (est.estimate, est.low, est.high) == (2.0, 2.0, 2.0)  # every resample keeps the pairs: exactly 2
    est = ratio_of_means([10.0, 1.0], [1.0, 1.0], n_boot=500, seed=0)
    assert est.estimate == 5.5 and est.low == 1.0 and est.high == 10.0


def test_search_episodes_are_charged_to_the_latent_arm_and_censored_at_the_cap():
    from helpers.experiments.in_use import charge

    frame = pd.DataFrame(
        {
            "arm": ["latent", "latent", "cvae"],
            "map": [0, 1, 0],
            "rep": [0, 0, 0],
            "episodes": [30, 995, 30],
            "solved": [True, True, True],
        }
    )
    search = np.array([[4], [10]])
    out = charge(frame, search, np.array([[True], [False]]), "latent", 1000)
    assert out.charged.tolist() == [4, 10, 0]
    assert out.episodes_total.tolist() == [34, 1000, 30]  # 995 + 10 passes the cap: censored
    assert out.solved_total.tolist() == [True, False, True]
