"""Tests of the reward warm-start protocol (helpers/experiments/reward/protocol.py)."""
import numpy as np
import pandas as pd
import pytest

from helpers.experiments.reward import protocol as rx
from helpers.experiments.reward import goals as rg
from helpers.experiments.reward import tables as rt
from helpers.artifacts import ArtifactError, load_csv
from helpers.env.maps import OPPOSITE, edge_states, has_path, target_maps
from helpers.learners.qlearning import QSettings
from helpers.env.rewards import NEXT_BLOCK, N_FEATURES, reward_table
from reward_stand_in import one_hot_sampler

SMALL = QSettings(n_episodes=40)


@pytest.fixture(scope="module")
def experiment():
    return rx.run_experiment(one_hot_sampler, n_repeats=12, seed=5, settings=SMALL)


@pytest.fixture(scope="module")
def runs(experiment):
    return rx.runs_frame(experiment)


def one_hot_at(cells):
    """Reward vectors whose s' block is one-hot at ``cells``."""
    w = np.zeros((len(cells), N_FEATURES))
    w[np.arange(len(cells)), NEXT_BLOCK.start + np.asarray(cells)] = 1.0
    return w


# ----------------------------------------------------------------------------- edges and goals

def test_edges_of_corners_sides_and_interior():
    assert rg.edges_of(0) == ("top", "left")
    assert rg.edges_of(63) == ("bottom", "right")
    assert rg.edges_of(3) == ("top",)
    assert rg.edges_of(8 * 4 + 7) == ("right",)
    assert rg.edges_of(8 * 3 + 3) == ()
    assert len(rg.all_edge_states()) == 28


def test_place_start_respects_holes_and_reachability():
    holes = np.zeros(64, dtype=bool)
    holes[[48, 57]] = True  # walls off the bottom-left corner cell 56
    rng = np.random.default_rng(0)
    starts = {rg.place_start(holes, 0, ("top",), rng) for _ in range(300)}
    assert starts == set(edge_states("bottom")) - {56, 57}
    assert rg.place_start(holes, 48, ("left",), rng) is None  # goal on a hole


def test_sampled_goals_are_on_an_edge_and_rejections_are_counted(experiment):
    s = experiment.sampled
    assert all(rg.edges_of(g) for g in s.goal)
    assert s.examined.sum() == len(s.goal) + sum(s.rejected.values())
    assert s.acceptance_rate == pytest.approx(len(s.goal) / s.examined.sum())
    holes = experiment.holes.reshape(len(s.goal), -1) == "H"
    for h, g, st in zip(holes, s.goal, s.start):
        assert not h[g] and not h[st]
        assert st in np.concatenate([edge_states(OPPOSITE[e]) for e in rg.edges_of(g)])
    assert all(has_path(m) for m in experiment.maps["phase1_gan"])


def test_sample_goals_rejects_interior_goals_in_order():
    # candidates: interior 27, interior 36, edge 5, then edge 60 for the second map
    calls = []

    def sampler(n, seed):
        calls.append((n, seed))
        return one_hot_at([27, 36, 5, 60] + [1] * (n - 4))

    holes = np.zeros((2, 64), dtype=bool)
    got = rg.sample_goals(sampler, holes, seed=7, rng=np.random.default_rng(0), pool_size=8)
    assert list(got.goal) == [5, 60]
    assert list(got.examined) == [3, 1]
    assert got.rejected == {"goal not on an edge": 2}
    assert got.acceptance_rate == pytest.approx(0.5)
    assert calls == [(8, 7)]  # one sampler call for all candidates


def test_sample_goals_rejects_goals_on_holes_and_asks_for_more():
    holes = np.zeros((1, 64), dtype=bool)
    holes[0, 5] = True
    pools = iter([one_hot_at([5, 5]), one_hot_at([6, 6])])
    got = rg.sample_goals(lambda n, seed: next(pools), holes, seed=0, rng=np.random.default_rng(0), pool_size=2)
    assert list(got.goal) == [6] and got.rejected == {"goal on a hole": 2}


def test_sample_goals_rejects_goals_walled_off_from_the_opposite_edge():
    holes = np.zeros((1, 64), dtype=bool)
    holes[0, [1, 8]] = True  # the corner cell 0 is boxed in
    got = rg.sample_goals(lambda n, seed: one_hot_at([0] * (n - 1) + [7]), holes, seed=0,
                          rng=np.random.default_rng(0), pool_size=3)
    assert list(got.goal) == [7] and got.rejected == {"goal unreachable from the opposite edge": 2}


def test_user_goal_is_on_another_edge_with_a_valid_start(experiment):
    for g1, g2, s2, edge, m in zip(experiment.sampled.goal, experiment.user_goal, experiment.user_start,
                                   experiment.user_edge, experiment.maps["prior"]):
        assert g2 in edge_states(edge) and edge not in rg.edges_of(g1)
        assert s2 in edge_states(OPPOSITE[edge])
        flat = m.reshape(-1)
        assert flat[g2] == "G" and flat[s2] == "S" and has_path(m)


def test_user_goal_edges_are_random_not_a_transpose():
    holes = np.zeros((400, 64), dtype=bool)
    goals = np.full(400, 3)  # top edge, never a corner
    _, _, edges, _ = rg.user_goals(holes, goals, np.random.default_rng(1))
    counts = pd.Series(edges).value_counts()
    assert set(counts.index) == {"bottom", "left", "right"}
    assert counts.min() > 100


def test_uniform_edge_goals_cover_the_edge_cells():
    holes = np.zeros((600, 64), dtype=bool)
    goals, starts, redraws = rg.uniform_edge_goals(holes, np.random.default_rng(2))
    assert set(goals) == set(rg.all_edge_states()) and redraws == 0


# ----------------------------------------------------------------------------- tasks and runs

def test_phase1_tasks_use_the_sampled_reward_and_end_at_its_goal(experiment):
    t, s = experiment.tables["phase1_gan"], experiment.sampled
    np.testing.assert_allclose(t.reward, reward_table(s.reward, t.next_state))
    holes = experiment.holes.reshape(len(s.goal), -1) == "H"
    expected = holes.copy()
    expected[np.arange(len(s.goal)), s.goal] = True
    np.testing.assert_array_equal(t.terminal, expected)
    assert t.goal.sum(axis=1).tolist() == [1] * len(s.goal)


def test_prior_arms_start_from_their_phase1_q(experiment):
    for arm, prior in rx.PRIOR_OF.items():
        untouched = ~experiment.visited[arm]
        np.testing.assert_array_equal(experiment.q[arm][untouched], experiment.q[prior][untouched])
    assert not np.array_equal(experiment.q["prior"], experiment.q["edge_prior"])


def test_every_repeat_is_kept_and_seeded(experiment, runs):
    assert len(runs) == 12 and list(runs["repeat"]) == list(range(12))
    for arm in rx.ARMS:
        assert experiment.won[arm].shape == (12, SMALL.n_episodes)
    again = rx.runs_frame(rx.run_experiment(one_hot_sampler, n_repeats=12, seed=5, settings=SMALL))
    pd.testing.assert_frame_equal(runs, again)
    other = rx.runs_frame(rx.run_experiment(one_hot_sampler, n_repeats=12, seed=6, settings=SMALL))
    assert not runs["holes"].equals(other["holes"])


def test_charged_view_adds_phase1_interactions(runs):
    for arm, prior in rx.PRIOR_OF.items():
        wins = runs[f"wins_{arm}"]
        total = runs[f"interactions_{arm}"] + runs[f"interactions_{prior}"]
        expected = np.where(wins > 0, total / wins.clip(lower=1), np.inf)
        np.testing.assert_allclose(runs[f"charged_interactions_per_win_{arm}"], expected)


# ----------------------------------------------------------------------------- metrics and tables

def test_run_metrics_on_hand_made_logs():
    won = np.array([[1, 0, 1, 0], [0, 0, 0, 0], [0, 0, 0, 1]], dtype=bool)
    steps = np.array([[3, 100, 5, 2], [10, 10, 10, 10], [4, 4, 4, 8]])
    m = rx.run_metrics(won, steps)
    assert m["wins"].tolist() == [2, 0, 1]
    assert m["interactions"].tolist() == [110, 40, 20]
    assert m["won_fraction"].tolist() == [0.5, 0.0, 0.25]
    assert m["interactions_per_win"].tolist() == [55.0, np.inf, 20.0]
    assert m["first_win"].tolist() == [1.0, np.inf, 4.0]


def test_author_skip_rule_needs_five_early_wins_in_each_checked_run():
    early = {"phase1_gan": [5, 4, 9], "phase1_true": [5, 9, 9], "prior": [6, 9, 9], "scratch": [5, 9, 4]}
    runs = pd.DataFrame({f"early_wins_{a}": v for a, v in early.items()}).assign(early_wins_oracle=[0, 0, 0])
    assert rt.author_skip_rule(runs).tolist() == [True, False, False]


def test_early_wins_count_the_first_quarter():
    won = np.zeros((1, 8), dtype=bool)
    won[0, [0, 1, 2, 5]] = True
    assert rx.run_metrics(won, np.ones((1, 8)))["early_wins"].tolist() == [2]


def test_describe_matches_pandas_on_finite_values():
    x = np.random.default_rng(0).gamma(2.0, 10.0, size=37)
    ours = rt.describe(x)
    theirs = pd.Series(x).describe()
    np.testing.assert_allclose(ours.to_numpy(), theirs[["count", "mean", "std", "min", "25%", "50%", "75%", "max"]])


def test_describe_keeps_order_statistics_with_runs_without_a_win():
    d = rt.describe([10.0, 20.0, 30.0, np.inf])
    assert d["mean"] == np.inf and d["max"] == np.inf
    assert d["min"] == 10.0 and d["50th percentile"] == 25.0 and d["75th percentile"] == np.inf


def test_tables_of_no_repeats_are_empty_not_an_error(runs):
    table = rt.side_by_side(runs.iloc[:0], "interactions_per_win")
    assert table[("this repository", "Prior Q")]["observations"] == 0
    assert np.isnan(table[("this repository", "Prior Q")]["mean"])


def test_typical_repeat_is_the_one_nearest_the_median():
    runs = pd.DataFrame({"repeat": [0, 1, 2, 3, 4], "a": [0.0, 0.9, 0.52, 0.5, 0.1], "b": [5, 4, 3, 1, 2]})
    assert rt.typical_repeat(runs, ["a"]) == 3
    assert rt.typical_repeat(runs, ["a", "b"]) == 4  # rank distances 0.8, 0.8, 0.4, 0.4, 0.2


def test_tables_from_saved_csv_sit_beside_the_dissertation(runs, tmp_path):
    path = tmp_path / "reward_runs.csv"
    runs.to_csv(path, index=False)
    tables = rt.paper_tables(load_csv(path))
    t1, t2 = tables["4.1"], tables["4.2"]
    assert t1[("dissertation", "Prior Q")]["mean"] == 0.54
    assert t2[("dissertation", "From scratch")]["max"] == 76.31
    np.testing.assert_allclose(t1[("this repository", "Prior Q")].to_numpy(),
                               rt.describe(runs["won_fraction_prior"]).to_numpy())
    assert t2[("this repository", "From scratch")]["runs without a win"] == (runs["wins_scratch"] == 0).sum()


def test_comparisons_cover_every_arm(runs):
    comps = rt.comparisons(runs, n_boot=200)
    assert set(comps["arm"]) == set(rx.PHASE2_ARMS)
    assert (comps["repeats"] == len(runs)).all()
    assert comps["Holm p"].between(comps["p-value"], 1).all()


def test_compare_on_a_known_paired_shift():
    base = np.linspace(0.3, 0.7, 20)
    runs = pd.DataFrame({"won_fraction_scratch": base, "won_fraction_prior": base + 0.1})
    row = rt.compare(runs, "won_fraction", "prior", n_boot=500)
    assert row["arm better"] == 20 and row["ties"] == 0
    assert row["mean difference"] == pytest.approx(0.1)
    assert row["mean CI low"] == pytest.approx(0.1) and row["mean CI high"] == pytest.approx(0.1)
    assert row["p-value"] < 1e-4


def test_stand_in_sampler_puts_some_goals_off_edge():
    w = one_hot_sampler(2000, seed=0, off_edge=0.3)
    on_edge = np.isin(w[:, NEXT_BLOCK].argmax(axis=1), rg.all_edge_states())
    assert 0.65 < on_edge.mean() < 0.75


def test_missing_generator_names_its_notebook(tmp_path):
    with pytest.raises(ArtifactError, match="02_reward_gan.ipynb"):
        rg.gan_sampler(tmp_path)


def test_target_maps_are_those_of_helpers_maps_in_the_same_order():
    avoid = [123, 456]
    exp = rx.run_experiment(one_hot_sampler, n_repeats=5, seed=11, settings=QSettings(n_episodes=5), avoid_seeds=avoid)
    maps, edges, seeds = target_maps(5, 11, avoid_seeds=avoid)
    np.testing.assert_array_equal(exp.map_seeds, seeds)
    np.testing.assert_array_equal(exp.map_edges, edges)
    np.testing.assert_array_equal(exp.holes == "H", maps == "H")
