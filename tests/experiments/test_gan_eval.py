"""The GAN evaluation metrics on hand-made policies and rewards with known answers."""

import numpy as np
import pandas as pd
import pytest

from helpers.env.frozenlake import DOWN, LEFT, RIGHT, UP
from helpers.env.maps import EDGES, generate_map, place
from helpers.experiments import gan_eval as gm

GOAL_BLOCK = 68  # start of the s' block in a 132-vector


def constant(action):
    return np.full(64, action)


def down_with_trap(cols):
    """All Down, except that row 4 goes Up in ``cols``: those columns bounce between rows 3 and 4."""
    p = constant(DOWN)
    for c in cols:
        p[4 * 8 + c] = UP
    return p


def reward_with(arrival):
    w = np.zeros(132)
    for state, value in arrival.items():
        w[GOAL_BLOCK + state] = value
    return w


# ----------------------------------------------------------------------------- policies


@pytest.mark.parametrize("action, edge", [(LEFT, "left"), (DOWN, "bottom"), (RIGHT, "right"), (UP, "top")])
def test_constant_policy_reaches_only_its_edge(action, edge):
    validity = gm.route_validity([constant(action)])[0]
    expected = np.array([1.0 if e == edge else 0.0 for e in EDGES])
    np.testing.assert_array_equal(validity, expected)
    assert gm.policy_direction([validity])[0] == edge


def test_trap_halves_validity_and_a_full_trap_has_no_direction():
    v = gm.route_validity([down_with_trap(range(4)), down_with_trap(range(8))])
    assert v[0, EDGES.index("bottom")] == 0.5
    np.testing.assert_array_equal(v[1], np.zeros(4))
    assert list(gm.policy_direction(v)) == ["bottom", gm.NO_DIRECTION]


def test_route_step_limit():
    # from row 0 all-Down needs exactly 7 moves to enter row 7
    assert gm.route_validity([constant(DOWN)], n_steps=6)[0, EDGES.index("bottom")] == 0
    assert gm.route_validity([constant(DOWN)], n_steps=7)[0, EDGES.index("bottom")] == 1


def test_direction_ties_go_to_the_first_edge():
    assert gm.policy_direction([[0.5, 0.5, 0.0, 0.0]])[0] == "top"


def test_direction_shares_and_coverage_gap():
    shares = gm.direction_shares(["top", "bottom", "left", "right"] * 2)
    assert shares["none"] == 0 and all(shares[e] == 0.25 for e in EDGES)
    assert gm.coverage_gap(shares) == 0
    assert gm.coverage_gap(gm.direction_shares(["top"] * 5)) == pytest.approx(0.75)
    assert gm.coverage_gap(gm.direction_shares(["none"] * 3)) == pytest.approx(1.0)


def test_solve_matrix_holes_goal_and_time_limit():
    clear = place([(4, 4)], (0, 3), (7, 3))
    blocked = place([(4, 3)], (0, 3), (7, 3))
    solved = gm.solve_matrix([constant(DOWN), constant(LEFT)], [clear, blocked])
    np.testing.assert_array_equal(solved, [[True, False], [False, False]])
    assert not gm.solve_matrix([constant(DOWN)], [clear], max_steps=6)[0, 0]
    assert gm.solve_matrix([constant(DOWN)], [clear], max_steps=7)[0, 0]


def test_held_out_solve_rate_uses_the_sample_direction():
    maps = {
        "bottom": np.stack([place([], (0, c), (7, c)) for c in range(2)] + [place([(3, 0)], (0, 0), (7, 0))]),
        "top": np.stack([place([], (7, 1), (0, 1))]),
    }
    rate = gm.held_out_solve_rate([constant(DOWN), constant(DOWN), constant(UP)], ["bottom", "none", "top"], maps)
    np.testing.assert_allclose(rate, [2 / 3, 0.0, 1.0])


def test_held_out_maps_skip_training_maps():
    train = np.stack([generate_map(e, 10**6 + j * 10**5) for j, e in enumerate(EDGES)])
    held = gm.held_out_maps(3, exclude_maps=train)
    for maps in held.values():
        assert maps.shape == (3, 8, 8)
        assert not any((m == t).all() for m in maps for t in train)
        assert all((m == "G").sum() == 1 for m in maps)


def test_novelty_counts_only_non_terminal_states_of_the_training_map():
    desc = place([(2, 2), (5, 5)], (0, 3), (7, 3))  # 64 - 2 holes - 1 goal = 61
    train = constant(DOWN)
    sample = train.copy()
    sample[[2 * 8 + 2, 7 * 8 + 3]] = LEFT  # a hole and the goal: not counted
    assert gm.novelty([sample], [train], [desc])[0] == 0
    sample[[0, 1, 9]] = LEFT
    assert gm.novelty([sample], [train], [desc])[0] == pytest.approx(3 / 61)
    # nearest of two training policies
    far = constant(UP)
    assert gm.novelty([sample], [far, train], [desc, desc])[0] == pytest.approx(3 / 61)


def test_mean_pairwise_distance_known_and_brute_force():
    assert gm.mean_pairwise_distance([constant(0), constant(0), constant(1)]) == pytest.approx(2 / 3)
    p = np.random.default_rng(0).integers(0, 4, (15, 64))
    brute = np.mean([(p[i] != p[j]).mean() for i in range(15) for j in range(i + 1, 15)])
    assert gm.mean_pairwise_distance(p) == pytest.approx(brute)


def test_baselines_draw_from_the_training_values():
    data = np.array([[0, 1, 2], [3, 1, 2], [0, 1, 3]])
    rows = gm.resample_rows(data, 50, seed=0)
    assert all(any((r == d).all() for d in data) for r in rows)
    cols = gm.independent_columns(data, 4000, seed=0)
    assert set(cols[:, 0]) == {0, 3} and set(cols[:, 1]) == {1}
    assert cols[:, 0].tolist().count(3) / 4000 == pytest.approx(1 / 3, abs=0.03)
    np.testing.assert_array_equal(gm.independent_columns(data, 9, seed=5), gm.independent_columns(data, 9, seed=5))


def test_policy_summary_of_constant_policies():
    maps = {e: np.stack([generate_map(e, 7)]) for e in EDGES}
    train = np.stack([constant(DOWN), constant(UP)])
    train_maps = np.stack([generate_map("bottom", 1), generate_map("top", 1)])
    s = gm.policy_summary(np.stack([constant(DOWN)] * 3 + [constant(LEFT)]), train, train_maps, maps)
    assert s["share bottom"] == 0.75 and s["share left"] == 0.25 and s["share none"] == 0
    assert s["route validity (own direction)"] == 1 and s["fully valid routes"] == 1
    assert s["exact copies"] == 0.75
    assert s["diversity"] == pytest.approx(0.5)


# ----------------------------------------------------------------------------- rewards


def test_reward_scores_single_multi_flat():
    single = reward_with({3: 1.0})  # top edge
    double = reward_with({3: 0.9, 60: 0.8})  # two peaks >= 0.5
    flat = np.concatenate([np.zeros(68), np.full(64, 0.3)])
    interior = reward_with({27: 0.7})
    s = gm.reward_scores(np.stack([single, double, flat, interior]))
    assert s["peaks"].tolist() == [1, 2, 0, 1]
    assert s["goal"].tolist()[:2] == [3, 3] and s["goal"][3] == 27
    assert s["goal_on_edge"].tolist() == [True, True, True, False]  # flat: argmax is state 0
    np.testing.assert_allclose(s["sharpness"], [1.0, 0.9 - 0.8 / 63, 0.0, 0.7])
    np.testing.assert_allclose(s["margin"], [1.0, 0.1, 0.0, 0.7])


def test_goal_edge_shares_split_corners():
    shares = gm.goal_edge_shares([0, 3, 27, 63])  # corner TL, top, interior, corner BR
    assert shares["top"] == pytest.approx(1.5 / 4)
    assert shares["left"] == pytest.approx(0.5 / 4)
    assert shares["bottom"] == pytest.approx(0.5 / 4) and shares["right"] == pytest.approx(0.5 / 4)
    assert shares["interior"] == pytest.approx(1 / 4)
    assert shares.sum() == pytest.approx(1)


def test_reward_summary_rates():
    w = np.stack(
        [reward_with({3: 1.0}), reward_with({59: 1.0}), reward_with({24: 1.0}), reward_with({31: 1.0, 30: 0.6})]
    )
    s = gm.reward_summary(w)
    assert s["single-goal rate"] == 0.75 and s["multi-peak rate"] == 0.25
    assert s["goal-on-edge rate"] == 1.0
    assert s["coverage gap (TV to 1/4 each)"] == 0
    assert s["distinct goals"] == 4


# ----------------------------------------------------------------------------- verdicts


def test_verdict_words_against_each_baseline_are_computed_from_the_numbers():
    row = pd.Series({"GAN": 0.5, "resample": 0.9, "independent": 0.1, "training data": 0.6})
    words = lambda better: [gm.against(row, better, "GAN", b) for b in gm.BASELINES]  # noqa: E731
    assert words("higher") == ["worse", "better"] and words("lower") == ["better", "worse"]
    assert words("closer") == ["better", "better"]  # |0.5 - 0.6| is the smallest distance
    assert [gm.against(row.replace(0.9, 0.62), "closer", "GAN", b) for b in gm.BASELINES] == ["worse", "better"]
    assert words(None) == ["", ""] and gm.against(row.replace(0.5, np.nan), "higher", "GAN", "resample") == ""
    tie = pd.Series({"GAN": 1.0, "resample": 1.0 + 1e-13, "independent": 1.0, "training data": 1.0})
    assert [gm.against(tie, "higher", "GAN", b) for b in gm.BASELINES] == ["tie", "tie"]
    table = gm.comparison_table(
        {
            "GAN": {"m": 1.0, "n": 0.2},
            "resample": {"m": 0.0, "n": 0.1},
            "independent": {"m": 0.5, "n": 0.3},
            "training data": {"m": 0.0, "n": 0.0},
        },
        {"m": "higher", "n": "lower"},
    )
    assert table.loc["m", ["better when", "GAN vs resample", "GAN vs independent"]].tolist() == [
        "higher",
        "better",
        "better",
    ]
    assert table.loc["n", ["GAN vs resample", "GAN vs independent"]].tolist() == ["worse", "better"]
    assert gm.comparison_table(table[["GAN", "resample", "independent", "training data"]], {"m": "higher"}).equals(
        gm.comparison_table(table[["GAN", "resample", "independent", "training data"]].to_dict(), {"m": "higher"})
    )


def test_route_paths_keep_only_routes_that_arrive():
    paths = gm.route_paths(down_with_trap(range(4)), "bottom")
    assert len(paths) == 4
    assert all(p[0] // 8 == 0 and p[-1] // 8 == 7 and len(p) == 8 for p in paths)
    assert {p[0] % 8 for p in paths} == {4, 5, 6, 7}


def test_example_pickers():
    w = np.stack(
        [
            reward_with({27: 1.0}),
            reward_with({3: 1.0}),
            reward_with({3: 0.9, 60: 0.8}),
            reward_with({59: 1.0}),
            np.zeros(132),
        ]
    )
    picks = gm.reward_examples(w)
    assert [i for i, _ in picks] == [1, 3, 2, 4]  # top, bottom, then several peaks, no peak
    assert "top" in picks[0][1] and "several" in picks[2][1] and "no clear" in picks[3][1]
    pol = np.stack([down_with_trap(range(8)), constant(UP), constant(DOWN), constant(UP)])
    assert [i for i, _ in gm.policy_examples(pol)] == [1, 2]


def test_seed_comparison_is_welch_and_the_exact_permutation_test_and_collapse_needs_both_signs():
    x, y = [0.1, 0.2, 0.15, 0.12, 0.18], [0.3, 0.35, 0.25, 0.4, 0.28]
    r = gm.seed_comparison(x, y)
    assert r["estimate"] == pytest.approx(-0.166) and r["p"] == pytest.approx(2 / 252)  # the 2 most extreme of C(10,5)
    assert r["low"] < -0.166 < r["high"] < 0 and r["verdict"] == "lower"
    same = gm.seed_comparison(x, x[::-1])
    assert same["estimate"] == pytest.approx(0, abs=1e-12) and same["p"] > 0.9 and same["verdict"] == "undetected"
    assert gm.collapsed(10, 28, (1.0, 0.95)) and not gm.collapsed(14, 28, (1.0, 1.0))
    assert not gm.collapsed(10, 28, (1.0, 0.9))
