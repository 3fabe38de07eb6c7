"""Tests of the reward warm-start protocol (helpers/experiments/reward/protocol.py)."""

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps
from statsmodels.stats.multitest import multipletests

from helpers.artifacts import ArtifactError, load_csv
from helpers.comparison import RECORD
from helpers.env.frozenlake import TaskTables, tables_from_maps
from helpers.env.maps import OPPOSITE, edge_states, has_path, target_maps
from helpers.env.rewards import N_FEATURES, NEXT_BLOCK, reward_table
from helpers.experiments.reward import goals as rg, protocol as rx, tables as rt
from helpers.learners.qlearning import QSettings, q_learning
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
    got = rg.sample_goals(
        lambda n, seed: one_hot_at([0] * (n - 1) + [7]), holes, seed=0, rng=np.random.default_rng(0), pool_size=3
    )
    assert list(got.goal) == [7] and got.rejected == {"goal unreachable from the opposite edge": 2}


def test_user_goal_is_on_another_edge_with_a_valid_start(experiment):
    for g1, g2, s2, edge, m in zip(
        experiment.sampled.goal,
        experiment.user_goal,
        experiment.user_start,
        experiment.user_edge,
        experiment.maps["prior"],
    ):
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


def task_on(holes, goal, start):
    """Tables of the maps ``holes`` (n, 8, 8) with G at ``goal`` and S at ``start`` (true reward), built here."""
    flat = np.where(np.asarray(holes).reshape(len(goal), -1) == "H", "H", "F")
    flat[np.arange(len(goal)), goal] = "G"
    flat[np.arange(len(goal)), start] = "S"
    return tables_from_maps(flat.reshape(-1, 8, 8))


def replay_in_every_slot(task, q_start, rng, settings, slots=4):
    """Q-learning of ``task`` (n tasks) from ``q_start`` (n, S, A) in each of ``slots`` blocks of one batch,
    so that block j gets the draws of the j-th arm of a batch of ``slots`` arms: a list of (q, won, steps)."""
    batch = TaskTables(
        *(np.concatenate([getattr(task, k)] * slots) for k in ("next_state", "reward", "terminal", "goal", "start"))
    )
    result = q_learning(batch, settings, rng=rng, q_init=np.concatenate([q_start] * slots))
    return list(zip(*(np.split(np.asarray(x), slots) for x in (result.q, result.won, result.steps))))


def test_prior_arm_learns_the_user_task_from_the_q_learned_on_the_sampled_reward(experiment, runs):
    # the protocol (section 3.5.1): "prior" is Q-learned on the user's task starting from the final Q of a
    # phase-1 run on the GAN's sampled reward (its goal, its start), which itself started from zeros. Both
    # runs are recomputed here from the experiment's maps, goals and sampled rewards and its two random
    # streams; a batch's task i uses column i of each draw whatever the other tasks are, so the runs are
    # repeated in every slot of a four-arm batch and one slot must reproduce the arm draw for draw.
    exp, n = experiment, len(experiment.holes)
    rngs = rx.seeds_for(exp.seed)
    gan_task = task_on(exp.holes, exp.sampled.goal, exp.sampled.start)
    gan_task = gan_task.with_reward(reward_table(exp.sampled.reward, gan_task.next_state))
    zeros = np.zeros_like(exp.q["prior"])
    phase1 = [q for q, _, _ in replay_in_every_slot(gan_task, zeros, rngs["batch1"], exp.settings)]
    assert any(np.array_equal(q, exp.q["phase1_gan"]) for q in phase1)  # the phase-1 run, recomputed
    user_task = task_on(exp.holes, exp.user_goal, exp.user_start)
    np.testing.assert_array_equal(exp.tables["prior"].reward, user_task.reward)  # phase 2: the true reward

    def reproduces_prior(q_start):
        return [
            np.array_equal(q, exp.q["prior"])
            and np.array_equal(w, exp.won["prior"])
            and np.array_equal(s, exp.steps["prior"])
            for q, w, s in replay_in_every_slot(user_task, q_start, rx.seeds_for(exp.seed)["batch2"], exp.settings)
        ]

    from_gan_q = [reproduces_prior(q) for q in phase1]
    assert any(any(hits) for hits in from_gan_q), "no phase-2 run from the sampled-reward phase-1 Q is the prior arm"
    # and no other start does: zeros, scratch's or the true-reward phase-1 run's final Q
    for other in (zeros, exp.q["scratch"], exp.q["phase1_true"], exp.q["phase1_edge"]):
        assert not any(reproduces_prior(other)), "the prior arm is reproduced from another start"
    # the charged cost of the prior adds the GAN-reward phase-1 run's interactions
    total = runs["interactions_prior"] + runs["interactions_phase1_gan"]
    expected = np.where(runs["wins_prior"] > 0, total / runs["wins_prior"].clip(lower=1), np.inf)
    np.testing.assert_allclose(runs["charged_interactions_per_win_prior"], expected)
    assert n == 12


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
    np.testing.assert_allclose(
        t1[("this repository", "Prior Q")].to_numpy(), rt.describe(runs["won_fraction_prior"]).to_numpy()
    )
    assert t2[("this repository", "From scratch")]["runs without a win"] == (runs["wins_scratch"] == 0).sum()


def test_comparisons_cover_every_arm(runs):
    comps = rt.comparisons(runs, n_boot=200)
    assert set(comps["arm"]) == {rt.label(a) for a in rx.PHASE2_ARMS} and list(comps.columns) == RECORD
    assert (comps["maps"] == len(runs)).all()
    assert comps["Holm p"].between(comps["p"], 1).all()
    assert comps.groupby("endpoint").size().to_dict() == {"primary": 2, "secondary": 14}


def hand_made_runs(n=25, seed=3):
    """A runs table of the user-task arms with known, different shifts from scratch (p-values spread out)."""
    rng = np.random.default_rng(seed)
    won = {"scratch": rng.uniform(0.2, 0.6, n)}
    cost = {"scratch": rng.uniform(20, 60, n)}
    for arm, shift in (("prior", 0.08), ("edge_prior", 0.02), ("goal_prior", 0.05), ("oracle", 0.15)):
        won[arm] = won["scratch"] + shift + rng.normal(0, 0.1, n)
        cost[arm] = cost["scratch"] - 100 * shift + rng.normal(0, 10, n)
    frame = {f"won_fraction_{a}": v for a, v in won.items()} | {f"interactions_per_win_{a}": v for a, v in cost.items()}
    frame |= {f"charged_interactions_per_win_{a}": cost[a] + rng.uniform(0, 15, n) for a in won if a != "scratch"}
    return pd.DataFrame(frame)


def test_comparisons_are_holm_adjusted_over_the_stated_family_of_sixteen():
    # the stated family (notebook 04): each of the four prior arms against scratch on won fraction,
    # interactions per win and charged interactions per win (against scratch's own interactions per
    # win), and the GAN prior against controls a (edge_prior) and c (goal_prior) on the first two
    family = {
        (m, a, "scratch")
        for a in ("prior", "edge_prior", "goal_prior", "oracle")
        for m in ("won_fraction", "interactions_per_win", "charged_interactions_per_win")
    }
    family |= {(m, "prior", b) for b in ("edge_prior", "goal_prior") for m in ("won_fraction", "interactions_per_win")}
    runs = hand_made_runs()
    comps = rt.comparisons(runs, n_boot=99)
    keys = {(rt.METRICS[m], rt.label(a), rt.label(b)): (m, a, b) for m, a, b in family}
    rows = [keys[r] for r in zip(comps["outcome"], comps["arm"], comps["baseline"])]
    assert len(rows) == 16 and set(rows) == family
    raw = [sps.wilcoxon(runs[f"{m}_{a}"] - runs[f"{m.replace('charged_', '')}_{b}"]).pvalue for m, a, b in rows]
    np.testing.assert_allclose(comps["p"], raw, rtol=1e-12)
    holm = multipletests(raw, method="holm")[1]
    np.testing.assert_allclose(comps["Holm p"], holm, rtol=1e-12)
    # the hand-made case is one where the correction matters: the smallest p is multiplied by 16
    assert comps["Holm p"].min() == pytest.approx(min(1.0, 16 * min(raw)))
    assert (comps["Holm p"] > comps["p"] * 1.5).sum() >= 8 and (comps["Holm p"] < 1).sum() >= 4


def test_comparisons_on_a_known_paired_shift_mean_for_the_won_fraction_median_for_a_cost():
    base = np.linspace(0.3, 0.7, 20)
    cost = np.linspace(20, 40, 20)
    shift = np.r_[np.full(15, 0.1), np.full(5, 0.2)]  # mean 0.125, median 0.1
    runs = pd.DataFrame(
        {
            "won_fraction_scratch": base,
            "won_fraction_prior": base + shift,
            "interactions_per_win_scratch": cost,
            "interactions_per_win_prior": np.r_[cost[:-1] + 5, np.inf],
        }
    )
    family = [("won_fraction", "prior", "scratch"), ("interactions_per_win", "prior", "scratch")]
    won, per_win = (r for _, r in rt.comparisons(runs, n_boot=500, family=family).iterrows())
    assert won.estimate == pytest.approx(0.125) and 0.1 <= won.low < won.high <= 0.2
    assert won["arm mean"] == pytest.approx(0.625) and won.p < 1e-4 and won.verdict == "higher"
    # one prior run never won: its cost is infinite, the median difference still +5, the means left empty
    assert per_win.estimate == 5.0 and np.isnan(per_win["arm mean"]) and per_win["baseline mean"] == pytest.approx(30)
    assert per_win.verdict == "higher" and rt.claimed(per_win) == "lower" and rt.claimed(won) == "higher"
    assert rt.claimed({"outcome": "won fraction", "arm": rt.label("oracle"), "baseline": rt.label("scratch")}) is None


def test_printed_sets_the_dissertations_numbers_beside_these(runs):
    printed = rt.printed(rt.paper_tables(runs))
    assert printed.loc["4.1"].tolist()[:3] == ["mean", 0.54, 0.51] and printed.loc["4.2"].tolist()[:3] == [
        "50th percentile",
        32.67,
        33.66,
    ]
    assert printed.loc["4.1", "this repository, prior"] == pytest.approx(runs["won_fraction_prior"].mean())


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
