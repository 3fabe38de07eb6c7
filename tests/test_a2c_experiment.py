"""Protocol bookkeeping of the A2C warm-start experiment: inputs, runs table, settings checks."""
import numpy as np
import pandas as pd

from helpers.experiments.a2c import analysis as an
from helpers.experiments.a2c import protocol as ax
from helpers.learners.a2c.nets import DIAGNOSTICS
from helpers.learners.a2c.train import A2CSettings, train_a2c
from helpers.artifacts import load_csv, save_csv
from helpers.env.frozenlake import tables_from_maps
from helpers.env.maps import EDGES, generate_map, target_maps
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
    tables = an.setting_tables(load_csv(tmp_path / "a2c_runs.csv"), n_boot=20)
    assert tables["4.3"].loc["count", "this repository"] == 2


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
        np.testing.assert_array_equal(result.policy, policies[4 * k:4 * (k + 1)])
    pd.testing.assert_frame_equal(pd.concat(frames, ignore_index=True), runs)


def test_settings_check_rows_come_from_one_run_per_hole_free_map():
    tables = tables_from_maps(ax.check_maps(3, 0))
    np.testing.assert_array_equal(tables.terminal, tables.goal)  # the only terminal state of each map is its goal
    assert (tables.goal.sum(axis=1) == 1).all()
    named = ax.named_settings(["dissertation", "plain_sgd_sampled"], n_episodes=3)
    check = pd.concat([ax.check_runs(train_a2c(tables, ax.run_seeds(3, 1, 0)[:, 0], s), name, "choice")
                       for name, s in named.items()])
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
    edges, seeds = rng.choice(EDGES, size=20), rng.integers(2 ** 32, size=20)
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

    assert set(params._A2C) <= {f.name for f in fields(A2CSettings)}  # a rule, never a second declaration of a value
