"""Protocol bookkeeping and the tables of the A2C warm-start experiment."""
import numpy as np
import pandas as pd

from helpers import a2c_experiment as ax
from helpers.a2c import A2CSettings, train_a2c
from helpers.artifacts import save_csv
from helpers.envs import tables_from_maps


def toy_runs():
    """Two maps, 3 reps; standard rep 0 needs 100 on map 0 and is censored (1000) on map 1."""
    rows = []
    episodes = {("standard", 0): [100, 1000], ("standard", 1): [50, 1000], ("standard", 2): [70, 1000],
                ("gan", 0): [90, 1000], ("gan", 1): [100, 400], ("gan", 2): [300, 1000]}
    for (arm, rep), per_map in episodes.items():
        for m, e in enumerate(per_map):
            rows.append(dict(setting="dissertation", map=m, arm=arm, rep=rep, episodes=e, solved=e < 1000,
                             diverged=False, warm_policy_solves=False))
    return pd.DataFrame(rows)


def test_table_4_3_counts_strictly_faster_runs_and_ties_at_the_cap_are_not_faster():
    frac = ax.paper_fraction_faster(toy_runs())
    np.testing.assert_allclose(frac.to_numpy(), [1 / 3, 1 / 3])


def test_table_4_4_takes_the_best_warm_start_on_maps_where_one_won():
    pair = ax.paper_best_vs_baseline(toy_runs())
    assert pair.to_dict("list") == {"A2C with WS": [90, 400], "A2C": [100, 1000]}
    table = ax.table_4_4(toy_runs())
    assert table.loc["count", ("this repository", "A2C")] == 2
    assert table.loc["mean", ("dissertation (not measured)", "A2C")] == 385.04


def test_survival_counts_only_solved_runs():
    surv = ax.survival(toy_runs(), 1000)
    assert surv.loc[1000, "standard"] == 0.5 and surv.loc[99, "gan"] == 1 / 6
    assert (np.diff(surv.to_numpy(), axis=0) >= 0).all()


def test_fair_view_runs_on_toy_data():
    tests = ax.rank_tests(toy_runs())
    assert tests.loc["gan vs standard", "maps where best-of-N is lower"] == 0.5
    summary = ax.arm_summary(toy_runs(), n_boot=50)
    assert summary.loc[ax.ARM_LABELS["standard"], "solved rate"] == 0.5


def test_target_maps_are_seeded_and_avoid_given_seeds():
    maps, edges, seeds = ax.target_maps(6, 3)
    maps2, edges2, seeds2 = ax.target_maps(6, 3, avoid_seeds=seeds[:2])
    assert (seeds2[:2] != seeds[:2]).all() and not set(seeds2) & set(seeds[:2])
    again = ax.target_maps(6, 3)
    assert (again[0] == maps).all() and (again[1] == edges).all()
    for desc, edge in zip(maps, edges):
        g = np.argwhere(desc == "G")[0]
        assert {"top": g[0] == 0, "bottom": g[0] == 7, "left": g[1] == 0, "right": g[1] == 7}[edge]


def test_protocol_rows_match_direct_runs_and_share_seeds_across_arms(tmp_path):
    maps, edges, map_seeds = ax.target_maps(2, 0)
    seeds = ax.run_seeds(2, 2, 0)
    settings = A2CSettings(n_episodes=4, warm_start=2)
    warm = {"standard": None, "random": ax.random_policies(2, 2, 0)}
    runs, policies = ax.run_protocol(maps, edges, map_seeds, warm, seeds, settings)
    assert len(runs) == 8 and runs.groupby("arm").size().to_dict() == {"random": 4, "standard": 4}
    assert (runs[runs.arm == "standard"].run_seed.to_numpy() == runs[runs.arm == "random"].run_seed.to_numpy()).all()
    direct = train_a2c(tables_from_maps(maps[[1]]), [seeds[1, 1]], settings)
    row = runs[(runs.arm == "standard") & (runs["map"] == 1) & (runs.rep == 1)].iloc[0]
    assert (row.episodes, row.env_steps) == (direct.episodes[0], direct.env_steps[0])
    runs["arm"] = runs.arm.replace({"random": "gan"})
    save_csv(tmp_path / "a2c_runs.csv", runs)
    tables = ax.summary_tables(tmp_path / "a2c_runs.csv")
    assert set(tables) == {"4.3", "4.4", "arms", "tests"}
    assert tables["4.3"].loc["count", "this repository"] == 2


def test_settings_check_runs_every_named_setting_on_hole_free_maps(monkeypatch):
    seen = []

    def spy(tables, *args, **kwargs):
        seen.append(tables)
        return train_a2c(tables, *args, **kwargs)

    monkeypatch.setattr(ax, "train_a2c", spy)
    check = ax.settings_check(["dissertation", "plain_sgd_sampled"], 3, 3, 0)
    assert check.groupby("setting").size().to_dict() == {"dissertation": 3, "plain_sgd_sampled": 3}
    assert (check.episodes <= 3).all()
    assert len(seen) == 2
    for tables in seen:  # the only terminal state of each map is its goal: no holes
        np.testing.assert_array_equal(tables.terminal, tables.goal)
        assert (tables.goal.sum(axis=1) == 1).all()
