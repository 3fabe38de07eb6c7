"""Protocol bookkeeping of the A2C warm-start experiment: inputs, runs table, settings checks."""

import numpy as np
import pandas as pd

from helpers.artifacts import load_csv, save_csv
from helpers.env.frozenlake import tables_from_maps
from helpers.env.maps import EDGES, generate_map, target_maps
from helpers.experiments.a2c import analysis as an, protocol as ax
from helpers.learners.a2c.nets import DIAGNOSTICS
from helpers.learners.a2c.train import A2CSettings, train_a2c
from helpers.run import params


def test_target_maps_are_seeded_and_avoid_given_seeds():
    maps, edges, seeds = target_maps(6, 3)
    maps2, edges2, seeds2 = target_maps(6, 3, avoid_seeds=seeds[:2])
    assert (seeds2[:2] != seeds[:2]).all() and not set(seeds2) & set(seeds[:2])
    again = target_maps(6, 3)
    assert (again[0] == maps).all() and (again[1] == edges).all()
    for desc, edge in zip(maps, edges):
        g = np.argwhere(desc == "G")[0]
        assert {"top": g[0] == 0, "bottom": g[0] == 7, "left": g[1] == 0, "right": g[1] == 7}[edge]


def test_protocol_rows_match_direct_runs_and_share_seeds_across_arms(tmp_path):
    maps, edges, map_seeds = target_maps(2, 0)
    seeds = ax.run_seeds(2, 2, 0)
    settings = A2CSettings(n_episodes=4, warm_start=2)
    warm = {"standard": None, "random": ax.random_policies(2, 2, 0)}
    runs, policies = ax.run_protocol(maps, edges, map_seeds, warm, seeds, settings)
    assert len(runs) == 8 and runs.groupby("arm").size().to_dict() == {"random": 4, "standard": 4}
    assert (runs[runs.arm == "standard"].run_seed.to_numpy() == runs[runs.arm == "random"].run_seed.to_numpy()).all()
    direct = train_a2c(tables_from_maps(maps[[1]]), [seeds[1, 1]], settings)
    row = runs[(runs.arm == "standard") & (runs["map"] == 1) & (runs.rep == 1)].iloc[0]
    assert (row.episodes, row.env_steps) == (direct.episodes[0], direct.env_steps[0])
    # the diagnostics columns are the kernel's sums divided by their counts
    sums = dict(zip(DIAGNOSTICS, direct.diagnostics[0]))
    assert row.actor_grad_norm == sums["actor_grad"] / sums["n_updates"] and np.isnan(row.push_warm)
    assert sums["n_updates"] > 0 and sums["n_warm"] == 0
    warm_row = runs[(runs.arm == "random") & (runs["map"] == 1) & (runs.rep == 1)].iloc[0]
    assert warm_row.push_warm > 0 and np.isnan(warm_row.push_actor)  # the actor never acts during warm start
    runs["arm"] = runs.arm.replace({"random": "gan"})
    save_csv(tmp_path / "a2c_runs.csv", runs)
    assert an.table_4_3(load_csv(tmp_path / "a2c_runs.csv")).loc["count", "this repository"] == 2


def test_notebook_loop_over_arms_gives_the_rows_of_run_protocol():
    maps, edges, map_seeds = target_maps(2, 1)
    seeds, settings = ax.run_seeds(2, 2, 1), A2CSettings(n_episodes=4, warm_start=2)
    warm = {"random": ax.random_policies(2, 2, 1), "standard": None}
    runs, policies = ax.run_protocol(maps, edges, map_seeds, warm, seeds, settings, "s")
    tables = tables_from_maps(maps.repeat(2, axis=0))
    frames = []
    for k, (arm, policy) in enumerate(warm.items()):
        result = train_a2c(tables, seeds.ravel(), settings, None if policy is None else policy.reshape(-1, 64))
        frames.append(ax.arm_runs(result, tables, policy, seeds, edges, map_seeds, "s", arm, settings.max_eval_steps))
        np.testing.assert_array_equal(result.policy, policies[4 * k : 4 * (k + 1)])
    pd.testing.assert_frame_equal(pd.concat(frames, ignore_index=True), runs)


def test_settings_check_rows_come_from_one_run_per_hole_free_map():
    tables = tables_from_maps(ax.check_maps(3, 0))
    np.testing.assert_array_equal(tables.terminal, tables.goal)  # the only terminal state of each map is its goal
    assert (tables.goal.sum(axis=1) == 1).all()
    named = ax.named_settings(["dissertation", "plain_sgd_sampled"], n_episodes=3)
    check = pd.concat(
        [ax.check_runs(train_a2c(tables, ax.run_seeds(3, 1, 0)[:, 0], s), name, "choice") for name, s in named.items()]
    )
    assert check.groupby("setting").size().to_dict() == {"dissertation": 3, "plain_sgd_sampled": 3}
    assert (check.episodes <= 3).all() and (check.maps == "choice").all() and list(check["map"]) == [0, 1, 2] * 2


def test_held_out_check_maps_are_hole_free_fresh_and_avoid_what_they_are_told():
    choice = ax.check_maps(20, 4)
    again = ax.check_maps(20, 4)
    assert (choice == again).all() and not (choice == "H").any()
    protocol = target_maps(5, 4)[0]
    held = ax.check_maps(60, 4, "held-out", avoid=np.concatenate([choice, protocol]))
    assert not (held == "H").any() and len(held) == 60
    assert ax.shared_maps(held, choice) == 0 and ax.shared_maps(held, protocol) == 0
    assert ax.shared_maps(ax.check_maps(60, 4, "held-out"), choice) > 0  # without avoid, some repeat (256 exist)
    assert ax.shared_maps(choice[:3], choice) == 3


def test_choice_maps_are_the_maps_of_the_original_check():
    # the settings were chosen on these maps: the same draws as before the held-out check existed
    rng = np.random.default_rng([2018, 9])
    edges, seeds = rng.choice(EDGES, size=20), rng.integers(2**32, size=20)
    original = np.stack([generate_map(e, int(s), n_holes=0) for e, s in zip(edges, seeds)])
    np.testing.assert_array_equal(ax.check_maps(20, 2018), original)


def test_new_named_settings_change_only_what_they_name():
    base = ax.SETTINGS["dissertation"]
    assert ax.SETTINGS["dissertation_float64"] == A2CSettings(dtype="float64")
    assert ax.SETTINGS["dissertation_clipped"].clip_norm > 0 and base.clip_norm == 0
    assert ax.SETTINGS["dissertation_clipped"] == A2CSettings(clip_norm=ax.SETTINGS["dissertation_clipped"].clip_norm)


def test_the_named_settings_table_is_the_one_list_of_names():
    names = [name for name, _, _ in ax.NAMED_SETTINGS]
    assert list(ax.SETTINGS) == names == list(ax.settings_table().index)
    assert ax.settings_table().loc["plain_sgd_sampled", "changes"] == "momentum=0.0, greedy='sample'"
    assert ax.settings_table().loc["dissertation", "changes"] == "none"
    rule = params.RULES["05_a2c_warm_start.ipynb"]["settings_names"]
    assert rule.ok(names) and not rule.ok(["not_a_setting"])


def test_the_a2c_parameter_rules_are_rules_of_settings_fields():
    from dataclasses import fields

    assert set(params.A2C) <= {f.name for f in fields(A2CSettings)}  # a rule, never a second declaration of a value


# ----------------------------------------------------------------------------- control a: a real policy of the map edge
def hand_made_training_set(per_edge=6, seed=0):
    """Distinct random training policies, ``per_edge`` of each goal edge, shuffled so that the edges
    interleave; and {policy bytes: its edge}, to read a drawn policy's edge back without the code under test."""
    rng = np.random.default_rng(seed)
    edges = np.array([e for e in EDGES for _ in range(per_edge)])
    policies = rng.integers(4, size=(len(edges), 64))
    order = rng.permutation(len(edges))
    policies, edges = policies[order], edges[order]
    edge_of = {p.tobytes(): e for p, e in zip(policies, edges)}
    assert len(edge_of) == len(edges)  # the policies are distinct
    return policies, edges, edge_of


def test_every_real_control_policy_has_its_maps_goal_edge_and_the_draw_is_seeded():
    policies, edges, edge_of = hand_made_training_set(per_edge=6)
    goal_edges = np.array(["left", "top", "right", "bottom", "bottom", "left", "top", "right"])
    drawn = ax.real_policies(goal_edges, policies, edges, 4, seed=3)
    assert drawn.shape == (8, 4, 64)
    for m, edge in enumerate(goal_edges):
        assert [edge_of[p.tobytes()] for p in drawn[m]] == [edge] * 4, f"map {m} ({edge})"
        assert len({p.tobytes() for p in drawn[m]}) == 4  # distinct policies within a map
    # all the pool: every training policy of the map's edge, each once
    whole = ax.real_policies(EDGES, policies, edges, 6, seed=3)
    for m, edge in enumerate(EDGES):
        assert {p.tobytes() for p in whole[m]} == {p.tobytes() for p, e in zip(policies, edges) if e == edge}
    # seeded: the same seed draws the same policies, another seed others
    np.testing.assert_array_equal(ax.real_policies(goal_edges, policies, edges, 4, seed=3), drawn)
    assert not np.array_equal(ax.real_policies(goal_edges, policies, edges, 4, seed=4), drawn)


# ----------------------------------------------------------------------------- a diverged run is not solved
def test_the_runs_table_shows_a_diverged_run_unsolved_and_censored_at_the_cap():
    # a huge learning rate makes the weights overflow within a few episodes (tests/learners/test_a2c_kernel.py)
    maps = np.stack([generate_map("bottom", s, n_holes=0) for s in range(4)])
    settings = A2CSettings(n_episodes=50, lr=1e6)
    seeds, tables = np.arange(4).reshape(4, 1), tables_from_maps(maps)
    result = train_a2c(tables, seeds.ravel(), settings)
    runs = ax.arm_runs(result, tables, None, seeds, ["bottom"] * 4, range(4), "s", "standard", settings.max_eval_steps)
    gone = runs[runs.diverged]
    assert len(gone) > 0 and (gone.stopped_at < 50).all()  # they did stop early, by diverging
    assert not gone.solved.any() and (gone.episodes == 50).all()
    check = ax.check_runs(result, "s", "choice")  # the settings check's rows, from the same result
    assert (check.diverged == runs.diverged).all() and not check.solved[check.diverged].any()
    assert (check.episodes[check.diverged] == 50).all()
    # the analysis then counts them as unsolved: never in the survival curve, restricted mean at the cap
    solved = an.incidence(runs, 50).set_index("episode").solved
    assert solved[50] == runs.solved.mean() == (runs.solved & ~runs.diverged).mean()
    per = an.map_outcomes(runs, cap=50).set_index("map")
    assert (per.loc[gone["map"], "solved"] == 0).all() and (per.loc[gone["map"], "rmst"] == 50).all()


def test_a_diverged_run_whose_broken_greedy_walk_reaches_g_is_unsolved_in_the_runs_table():
    # the learner-level case of tests/learners/test_a2c_kernel.py, carried through protocol.arm_runs
    from diverged_run import nan_weight_run

    tables, settings, _, result = nan_weight_run(30)
    row = ax.arm_runs(
        result, tables, None, np.array([[0]]), ["top"], [0], "s", "standard", settings.max_eval_steps
    ).iloc[0]
    assert row.diverged and not row.solved
    assert row.episodes == 30 and row.stopped_at == 1
