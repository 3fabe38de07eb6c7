"""The reward warm start across generators and seeds (helpers/experiments/reward/seeds.py) and its pooled ratios."""

import itertools

import numpy as np
import pandas as pd
import pytest
from statsmodels.stats.multitest import multipletests

from helpers import stats
from helpers.artifacts import ArtifactError
from helpers.comparison import RECORD
from helpers.experiments.reward import seeds as rs, tables as rt


def grid_runs(effects, n_maps=10, scratch=0.5):
    """Runs of one variant: GAN seed k has prior - scratch = effects[k] on every map."""
    rows = []
    for k, e in enumerate(effects):
        for m in range(n_maps):
            rows.append(
                {
                    "variant": "v",
                    "gan_seed": k,
                    "map_seed": 100 + m,
                    "repeat": m,
                    "won_fraction_scratch": scratch,
                    "won_fraction_prior": scratch + e,
                    "interactions_per_win_scratch": 30.0,
                    "interactions_per_win_prior": 30.0 + 100 * e,
                }
            )
    runs = pd.DataFrame(rows)
    runs["d_won_fraction"] = runs.won_fraction_prior - runs.won_fraction_scratch
    runs["d_interactions_per_win"] = runs.interactions_per_win_prior - runs.interactions_per_win_scratch
    return runs


def test_effect_for_takes_prior_minus_scratch_per_repeat(monkeypatch):
    # effect_for on a hand-made per-repeat table (the protocol's run replaced): the prior wins more often on
    # maps 0 and 3, as often on map 1, less often on map 2; its cost per win is lower on map 0, higher on map 2
    inf = np.inf
    hand_made = pd.DataFrame(
        {
            "repeat": [0, 1, 2, 3],
            "map_seed": [100, 101, 102, 103],
            "won_fraction_prior": [0.8, 0.6, 0.5, 0.9],
            "won_fraction_scratch": [0.5, 0.6, 0.7, 0.3],
            "interactions_per_win_prior": [20.0, inf, 40.0, 25.0],
            "interactions_per_win_scratch": [30.0, inf, 35.0, 45.0],
        }
    )
    monkeypatch.setattr(rs, "generator_sampler", lambda path: None)
    monkeypatch.setattr(rs, "run_experiment", lambda *args, **kwargs: None)
    monkeypatch.setattr(rs, "runs_frame", lambda exp: hand_made.copy())
    runs = rs.effect_for("models/reward_generators/v_seed0.keras", 0, 4)
    np.testing.assert_allclose(runs["d_won_fraction"], [0.3, 0.0, -0.2, 0.6])
    np.testing.assert_allclose(runs["d_interactions_per_win"], [-10.0, 0.0, 5.0, -20.0])  # inf - inf: a tie
    assert runs["generator"].eq("models/reward_generators/v_seed0.keras").all()
    # pooled over two GAN seeds that played these maps (as notebook 04 stacks them): the prior is ahead
    seeds = pd.concat([runs.assign(variant="v", gan_seed=k) for k in (0, 1)], ignore_index=True)
    won, cost = (r for _, r in rs.pooled_effects(seeds, n_boot=199).iterrows())
    assert won.estimate == pytest.approx(0.7 / 4) and won.outcome == "won fraction"
    assert cost.estimate == pytest.approx(-5.0) and cost.outcome == "interactions per win"
    row = rs.effect_records(runs, "f", n_boot=199)[0]
    assert row["estimate"] == pytest.approx(0.175) and row["arm higher"] == 2


def test_effect_for_differences_are_those_of_the_episode_logs(monkeypatch):
    # a real protocol run (stand-in sampler): d_won_fraction is the prior arm's share of won episodes minus
    # scratch's, recomputed from the experiment's own episode logs
    from helpers.experiments.reward import protocol as rx
    from helpers.learners.qlearning import QSettings
    from reward_stand_in import one_hot_sampler

    kept = []
    monkeypatch.setattr(rs, "generator_sampler", lambda path: one_hot_sampler)
    monkeypatch.setattr(rs, "run_experiment", lambda *a, **k: kept.append(rx.run_experiment(*a, **k)) or kept[-1])
    runs = rs.effect_for("unused.keras", 5, 8, QSettings(n_episodes=60))
    exp = kept[0]
    d = exp.won["prior"].mean(axis=1) - exp.won["scratch"].mean(axis=1)
    assert d.any()  # the arms differ on some map
    np.testing.assert_allclose(runs["d_won_fraction"], d)


def test_two_way_bootstrap_resamples_seeds_and_maps():
    seeds_only = np.repeat([[-0.2], [0.0], [0.1], [0.3]], 12, axis=1)  # rows differ, maps do not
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
    assert list(table.columns) == ["variant", "gan_seed", *RECORD, "arm higher"]
    won, cost = table[table.outcome == "won fraction"], table[table.outcome == "interactions per win"]
    np.testing.assert_allclose(won.estimate, [0.1, -0.05, 0.0])
    np.testing.assert_allclose(won.low, [0.1, -0.05, 0.0])
    assert won["arm higher"].tolist() == [10, 0, 0] and won.verdict.tolist() == ["higher", "lower", "identical"]
    assert won.p.iloc[0] == pytest.approx(2 / 2**10)  # exact: all ten differences positive
    assert won.p.iloc[2] == 1.0  # all ties: no evidence
    np.testing.assert_allclose(cost.estimate, [10.0, -5.0, 0.0])
    assert (won["Holm p"] >= won.p).all() and cost.p.isna().all() and (cost.family == "").all()
    assert (cost.verdict == "untested").all()  # an interval without a test
    pooled = rs.pooled_effects(runs, n_boot=499).iloc[0]
    assert pooled.estimate == pytest.approx(0.05 / 3) and pooled["GAN seeds"] == 3 and pooled.maps == 10
    assert pooled["seed effects: min"] == pytest.approx(-0.05) and pooled["seed effects: max"] == pytest.approx(0.1)
    assert pooled.low < 0 < pooled.high and pooled.verdict == "untested"  # three seeds disagree in sign


def test_effect_table_is_holm_adjusted_over_every_generator_and_seed():
    # five (variant, GAN seed) rows, ten maps each, prior - scratch differences that vary by map; the raw p is
    # the exact sign-flip test (all 2^10 sign patterns), Holm's correction runs over the five rows
    rng = np.random.default_rng(4)
    runs = pd.concat(
        [
            grid_runs([shift]).assign(variant=v, gan_seed=k)
            for v, k, shift in (("a", 0, 0.1), ("a", 1, 0.05), ("a", 2, 0.0), ("b", 0, 0.08), ("b", 1, -0.06))
        ],
        ignore_index=True,
    )
    runs["won_fraction_prior"] += rng.normal(0, 0.05, len(runs))
    table = rs.effect_table(runs, n_boot=99)
    table = table[table.outcome == "won fraction"]
    assert len(table) == 5
    signs = np.array(list(itertools.product((1.0, -1.0), repeat=10)))
    raw = []
    for _, part in runs.groupby(["variant", "gan_seed"], sort=False):
        d = (part["won_fraction_prior"] - part["won_fraction_scratch"]).to_numpy()
        raw.append(float(np.mean(np.abs(signs @ d) >= abs(d.sum()) * (1 - 1e-12))))
    np.testing.assert_allclose(table.p, raw, rtol=1e-9)
    np.testing.assert_allclose(table["Holm p"], multipletests(raw, method="holm")[1], rtol=1e-9)
    assert table["Holm p"].min() == pytest.approx(5 * min(raw)) and (table["Holm p"] > 1.5 * table.p).any()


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
    runs = pd.DataFrame(
        {
            "interactions_scratch": 10 * wins,
            "wins_scratch": wins,
            "interactions_prior": 20 * wins,
            "wins_prior": wins,
            "interactions_phase1_gan": 5 * wins,
        }
    )
    assert rt.pooled_ratio_difference(runs, "prior", n_boot=199) == (10.0, 10.0, 10.0)
    assert rt.pooled_ratio_difference(runs, "prior", charged=True, n_boot=199) == (15.0, 15.0, 15.0)


def test_effects_frame_keeps_both_levels():
    runs = grid_runs([0.1, 0.2], n_maps=4)
    frame = rs.effects_frame(rs.effect_table(runs, n_boot=99), rs.pooled_effects(runs, n_boot=99))
    assert frame["level"].tolist() == ["GAN seed"] * 4 + ["pooled"] * 2 and list(frame.columns[:3]) == [
        "variant",
        "gan_seed",
        "level",
    ]
    won = frame[frame.outcome == "won fraction"]
    assert stats.quantile(won.estimate, 0.5) == pytest.approx(0.15) and won.gan_seed.tolist()[-1] == "all"
