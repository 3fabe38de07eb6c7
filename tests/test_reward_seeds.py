"""The reward warm start across generators and seeds (helpers/experiments/reward/seeds.py) and its pooled ratios."""
import numpy as np
import pandas as pd
import pytest

from helpers.experiments.reward import seeds as rs
from helpers.experiments.reward import tables as rt
from helpers import stats
from helpers.artifacts import ArtifactError


def grid_runs(effects, n_maps=10, scratch=0.5):
    """Runs of one variant: GAN seed k has prior - scratch = effects[k] on every map."""
    rows = []
    for k, e in enumerate(effects):
        for m in range(n_maps):
            rows.append({"variant": "v", "gan_seed": k, "map_seed": 100 + m, "repeat": m,
                         "won_fraction_scratch": scratch, "won_fraction_prior": scratch + e,
                         "interactions_per_win_scratch": 30.0, "interactions_per_win_prior": 30.0 + 100 * e})
    runs = pd.DataFrame(rows)
    runs["d_won_fraction"] = runs.won_fraction_prior - runs.won_fraction_scratch
    runs["d_interactions_per_win"] = runs.interactions_per_win_prior - runs.interactions_per_win_scratch
    return runs


def test_two_way_bootstrap_resamples_seeds_and_maps():
    seeds_only = np.repeat([[-0.2], [0.0], [0.1], [0.3]], 12, axis=1)   # rows differ, maps do not
    maps_only = np.repeat(np.linspace(-0.2, 0.2, 12)[None], 4, axis=0)  # maps differ, seeds do not
    for grid in (seeds_only, maps_only):
        est = rs.two_way_bootstrap(grid, n_boot=999)
        assert est.estimate == pytest.approx(grid.mean())
        assert est.low < est.estimate - 0.02 and est.high > est.estimate + 0.02
    flat = rs.two_way_bootstrap(np.full((3, 5), 0.25), n_boot=999)
    assert flat == (0.25, 0.25, 0.25)


def test_grid_must_be_crossed():
    runs = grid_runs([0.1, 0.2], n_maps=3)
    runs.loc[0, "map_seed"] = 999
    with pytest.raises(ValueError, match="same maps"):
        rs.seed_map_grid(runs, "d_won_fraction")


def test_effect_table_and_pooling_on_known_shifts():
    runs = grid_runs([0.1, -0.05, 0.0])
    table = rs.effect_table(runs, n_boot=499)
    np.testing.assert_allclose(table["won fraction difference"], [0.1, -0.05, 0.0])
    np.testing.assert_allclose(table["CI low"], [0.1, -0.05, 0.0])
    assert table["prior better"].tolist() == [10, 0, 0]
    assert table["sign-flip p"].iloc[0] == pytest.approx(2 / 2 ** 10)   # exact: all ten differences positive
    assert table["sign-flip p"].iloc[2] == 1.0                          # all ties: no evidence
    np.testing.assert_allclose(table["interactions per win, median difference"], [10.0, -5.0, 0.0])
    assert (table["Holm p"] >= table["sign-flip p"]).all()
    pooled = rs.pooled_effects(runs, n_boot=499).iloc[0]
    assert pooled["won fraction difference"] == pytest.approx(0.05 / 3)
    assert pooled["seed effects: min"] == pytest.approx(-0.05) and pooled["seed effects: max"] == pytest.approx(0.1)
    assert pooled["CI low"] < 0 < pooled["CI high"]  # three seeds disagree in sign: the interval says so


def test_manifest_checks_every_generator(tmp_path):
    folder = tmp_path / "data"
    for name in ("a_seed1.keras", "b_seed1.keras"):
        (folder / rs.GENERATOR_DIR).mkdir(parents=True, exist_ok=True)
        (folder / rs.GENERATOR_DIR / name).write_bytes(name.encode())
    rs.write_manifest(folder, {("a", 1): rs.generator_file("a", 1), ("b", 1): rs.generator_file("b", 1)})
    manifest = rs.read_manifest(folder)
    assert manifest[["variant", "gan_seed"]].values.tolist() == [["a", 1], ["b", 1]]
    (folder / "models" / "reward_generator.keras").write_bytes(b"b_seed1.keras")
    assert rs.generator_label(folder, manifest).startswith("`b`, GAN seed 1")
    (folder / rs.generator_file("b", 1)).write_bytes(b"changed")
    with pytest.raises(ArtifactError, match="02_reward_gan.ipynb"):
        rs.read_manifest(folder)
    (folder / rs.generator_file("a", 1)).unlink()
    with pytest.raises(ArtifactError, match="missing artifact"):
        rs.read_manifest(folder)


def test_pooled_ratio_difference_and_its_charged_view():
    wins = np.array([3.0, 5.0, 8.0, 2.0])
    runs = pd.DataFrame({"interactions_scratch": 10 * wins, "wins_scratch": wins,
                         "interactions_prior": 20 * wins, "wins_prior": wins, "interactions_phase1_gan": 5 * wins})
    assert rt.pooled_ratio_difference(runs, "prior", n_boot=199) == (10.0, 10.0, 10.0)
    assert rt.pooled_ratio_difference(runs, "prior", charged=True, n_boot=199) == (15.0, 15.0, 15.0)


def test_effects_frame_keeps_both_levels():
    runs = grid_runs([0.1, 0.2], n_maps=4)
    frame = rs.effects_frame(rs.effect_table(runs, n_boot=99), rs.pooled_effects(runs, n_boot=99))
    assert frame["level"].tolist() == ["GAN seed", "GAN seed", "pooled"]
    assert stats.quantile(frame["won fraction difference"], 0.5) == pytest.approx(0.15)
