"""The A2C analysis: the paper's tables, and map-level inference on runs with known answers."""
import itertools

import numpy as np
import pandas as pd
import pytest
from statsmodels.stats.multitest import multipletests

from helpers.experiments.a2c import analysis as an
from helpers.experiments.a2c.protocol import warm_start_diagnostics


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


def paired_runs(n_maps=6, reps=4, gain=0.5, setting="s"):
    """On every map the gan arm solves ``gain`` more of its runs than standard (standard solves
    none of map m's runs when m is even, all when odd, then gan copies it and adds the gain on
    even maps); identical outcomes within each (map, arm) except for that."""
    rows = []
    for m in range(n_maps):
        for rep in range(reps):
            std = m % 2 == 1
            gan = std or rep < gain * reps
            for arm, solved in (("standard", std), ("gan", gan)):
                rows.append(dict(setting=setting, map=m, arm=arm, rep=rep, solved=solved,
                                 episodes=100 if solved else 1000, diverged=False, warm_policy_solves=False))
    return pd.DataFrame(rows)


# ----------------------------------------------------------------------------- paper's view (moved here)
def test_table_4_3_counts_strictly_faster_runs_and_ties_at_the_cap_are_not_faster():
    frac = an.paper_fraction_faster(toy_runs())
    np.testing.assert_allclose(frac.to_numpy(), [1 / 3, 1 / 3])


def test_table_4_4_takes_the_best_warm_start_on_maps_where_one_won():
    pair = an.paper_best_vs_baseline(toy_runs())
    assert pair.to_dict("list") == {"A2C with WS": [90, 400], "A2C": [100, 1000]}
    table = an.table_4_4(toy_runs())
    assert table.loc["count", ("this repository", "A2C")] == 2
    assert table.loc["mean", ("dissertation (not measured)", "A2C")] == 385.04


def test_survival_counts_only_solved_runs():
    surv = an.survival(toy_runs(), 1000)
    assert surv.loc[1000, "standard"] == 0.5 and surv.loc[99, "gan"] == 1 / 6
    assert (np.diff(surv.to_numpy(), axis=0) >= 0).all()


def test_arm_summary_rates_count_every_run():
    runs = toy_runs()
    runs.loc[(runs.arm == "gan") & (runs["map"] == 1), "diverged"] = True  # gan's 1 solve on map 1 is lost
    runs.loc[(runs.arm == "gan") & (runs["map"] == 1), "solved"] = False
    summary = an.arm_summary(runs, n_boot=50)
    gan = summary.loc[an.ARM_LABELS["gan"]]
    assert gan["solved rate"] == 0.5 and gan["diverged"] == 0.5
    assert parse_ci(gan["diverged 95% CI"]) == (0.0, 1.0)  # two maps: all of map 1's runs diverged, none of map 0's
    assert "solved, not diverged" not in summary.columns  # it conditioned on an outcome of the arm


# ----------------------------------------------------------------------------- competing risks
def test_incidence_is_the_share_of_all_runs_ended_by_each_cause():
    runs = pd.DataFrame(dict(setting="s", arm="gan", map=0, rep=range(4),
                             solved=[True, False, False, False], diverged=[False, True, True, False],
                             episodes=[30, 1000, 1000, 1000], stopped_at=[30, 10, 50, 1000]))
    inc = an.incidence(runs, cap=60).set_index("episode")
    assert inc.loc[9, "diverged"] == 0 and inc.loc[10, "diverged"] == 0.25 and inc.loc[50, "diverged"] == 0.5
    assert inc.loc[29, "solved"] == 0 and inc.loc[30, "solved"] == 0.25 and inc.loc[60, "solved"] == 0.25
    # not conditional on surviving the other cause: solved by the cap is 1 of 4 runs, not 1 of the 2 undiverged
    assert inc.loc[60, ["solved", "diverged"]].sum() == 0.75
    assert list(inc.columns[:2]) == ["setting", "arm"] and len(inc) == 60


def test_cumulative_incidence_leaves_censored_runs_out_of_the_risk_set():
    from helpers.stats import cumulative_incidence

    # 4 runs: one censored at 2, then one solves at 3 among the 3 still at risk, one diverges at 4
    inc = cumulative_incidence([1, 2, 3, 4], ["solved", None, "solved", "diverged"], ("solved", "diverged"), [1, 2, 3, 4])
    np.testing.assert_allclose(inc["solved"], [0.25, 0.25, 0.25 + 0.75 / 2, 0.625])
    np.testing.assert_allclose(inc["diverged"], [0, 0, 0, 0.375])
    with pytest.raises(ValueError, match="cause"):
        cumulative_incidence([1], ["won"], ("solved", "diverged"), [1])


# ----------------------------------------------------------------------------- map-level inference
def test_map_outcomes_known_values():
    runs = toy_runs()
    runs.loc[(runs.arm == "standard") & (runs["map"] == 1), "diverged"] = True
    per = an.map_outcomes(runs, cap=1000).set_index(["map", "arm"])
    assert per.loc[(1, "gan"), "solved"] == pytest.approx(1 / 3)
    # no censoring before the cap: the restricted mean is the plain mean of the episodes
    assert per.loc[(0, "gan"), "rmst"] == pytest.approx((90 + 100 + 300) / 3)
    assert per.loc[(1, "gan"), "rmst"] == pytest.approx((1000 + 400 + 1000) / 3)
    assert per.loc[(1, "standard"), "diverged"] == 1.0 and per.loc[(0, "standard"), "diverged"] == 0.0
    assert set(per.columns) == set(an.OUTCOMES)


def test_comparisons_are_over_maps_with_an_exact_sign_flip_p():
    table = an.comparisons(paired_runs(n_maps=6, reps=4, gain=0.5), n_boot=200)
    rate = table.loc["s: gan vs standard, solved rate"]
    assert rate.maps == 6 and rate.difference == pytest.approx(0.25)  # +0.5 on the 3 even maps, 0 on the odd
    assert rate["95% CI low"] <= 0.25 <= rate["95% CI high"]
    # three maps differ, all the same way: of the 2^3 sign patterns only 2 are as extreme
    assert rate.p == pytest.approx(2 / 8)
    surv = table.loc["s: gan vs standard, " + an.SURVIVAL]
    assert surv.difference > 0  # gan solves sooner
    rmst = table.loc["s: gan vs standard, restricted mean episodes-to-solve"]
    assert rmst.difference == pytest.approx(-0.5 * 900 / 2)


def test_the_map_level_test_is_a_sign_flip_of_the_mean_difference():
    # per-map differences -3/4 and five times +1/4: the mean is positive, but the one large negative
    # difference weighs as its size (a rank test would weigh it as its rank: p = 0.53, not 0.84)
    rows = []
    for m, (gan, std) in enumerate([(0, 3)] + [(1, 0)] * 5):
        for rep in range(4):
            for arm, k in (("gan", gan), ("standard", std)):
                rows.append(dict(setting="s", map=m, arm=arm, rep=rep, solved=rep < k, episodes=100 if rep < k else 1000,
                                 diverged=False, warm_policy_solves=False))
    d = np.array([-0.75] + [0.25] * 5)
    signs = np.array(list(itertools.product([1, -1], repeat=6)))
    expected = np.mean(np.abs((signs * d).mean(axis=1)) >= abs(d.mean()) - 1e-12)  # all 64 sign patterns
    row = an.comparisons(pd.DataFrame(rows), n_boot=100).loc["s: gan vs standard, solved rate"]
    assert row.difference == pytest.approx(d.mean()) and row.p == pytest.approx(expected)


def test_more_runs_on_the_same_maps_add_no_map_level_evidence():
    # copies of the runs on a map are not new evidence: the map-level p stays where it was,
    # while the old run-level test grows more confident with every copy
    few, many = paired_runs(n_maps=8, reps=4), paired_runs(n_maps=8, reps=40)
    p_few = an.comparisons(few, n_boot=100).loc["s: gan vs standard, solved rate", "p"]
    p_many = an.comparisons(many, n_boot=100).loc["s: gan vs standard, solved rate", "p"]
    assert p_few == p_many == pytest.approx(2 / 16)
    assert an.run_level_p(many, "gan") < an.run_level_p(few, "gan") < p_few


def test_holm_runs_over_the_declared_primary_endpoints_and_separately_over_the_secondary_tests():
    runs = pd.concat([paired_runs(setting="a"), paired_runs(gain=0.25, setting="b")])
    held = an.with_holm(an.comparisons(runs, n_boot=100, primary_settings=["a"]))
    family = held.family.to_dict()
    assert family == {**{name: "secondary" for name in held.index},
                      "a: gan vs standard, solved rate": "primary",
                      "a: gan vs standard, divergence rate": "none",   # no run diverged in either arm
                      "b: gan vs standard, divergence rate": "none"}, family
    for kind in ("primary", "secondary"):
        part = held[held.family == kind]
        np.testing.assert_allclose(part["Holm p"], multipletests(part.p, method="holm")[1])
    assert held.loc[held.family == "none", "Holm p"].isna().all()
    # one primary test: Holm leaves it as it is; over every row it would be multiplied
    primary = held.loc["a: gan vs standard, solved rate"]
    assert primary["Holm p"] == primary.p < multipletests(held.p, method="holm")[1][list(held.index).index(primary.name)]


def test_dispersion_ratio_of_all_or_nothing_maps():
    # maps solve all or none of their k runs, half each: var over maps is 0.25 n/(n-1), binomial 0.25/k
    runs = paired_runs(n_maps=6, reps=4, gain=0.0)
    assert an.dispersion_ratio(runs[runs.arm == "standard"]) == pytest.approx(4 * 6 / 5)


def test_warm_start_diagnostics_are_means_per_entry_and_per_update():
    sums = np.array([[3.0, 0.0, 2.0, 3, 0, 4, 10.0, 5],
                     [0.0, 1.0, 0.0, 0, 2, 0, 0.0, 0]])
    cols = warm_start_diagnostics(sums)
    np.testing.assert_allclose(cols["push_random"], [1.0, np.nan])
    np.testing.assert_allclose(cols["push_warm"], [np.nan, 0.5])
    np.testing.assert_allclose(cols["push_actor"], [0.5, np.nan])
    np.testing.assert_allclose(cols["actor_grad_norm"], [2.0, np.nan])


# ----------------------------------------------------------------------------- the unit of resampling is the map
def all_or_nothing_runs(n_maps=8, reps=10, setting="s"):
    """Standard solves every run of the odd maps and none of the even ones; gan solves every run
    of every map. Runs within a (map, arm) are identical, so resampling maps and resampling runs
    give very different intervals: the gan - standard per-map difference is 1 on the even maps
    and 0 on the odd ones, and standard's per-map solved rate is 0 or 1, half each."""
    rows = []
    for m in range(n_maps):
        for rep in range(reps):
            for arm, solved in (("standard", m % 2 == 1), ("gan", True)):
                rows.append(dict(setting=setting, map=m, arm=arm, rep=rep, solved=solved,
                                 episodes=100 if solved else 1000, diverged=False, warm_policy_solves=False))
    return pd.DataFrame(rows)


def own_bootstrap_ci(per_unit, n_boot=20000, seed=1):
    """Percentile 95% CI of the mean of ``per_unit`` (equal-sized units), resampling units: numpy only."""
    per_unit = np.asarray(per_unit, float)
    idx = np.random.default_rng(seed).integers(len(per_unit), size=(n_boot, len(per_unit)))
    return np.percentile(per_unit[idx].mean(axis=1), [2.5, 97.5])


def binomial_mean_quantiles(n, level=0.95):
    """The 2.5% and 97.5% quantiles of Binomial(n, 1/2) / n: the map-bootstrap distribution of the mean
    of n per-map values, half 0 and half 1."""
    from scipy.stats import binom

    return binom.ppf([(1 - level) / 2, (1 + level) / 2], n, 0.5) / n


def parse_ci(text):
    low, high = text.split("-")
    return float(low), float(high)


def test_the_per_arm_solved_interval_resamples_maps_not_runs():
    n_maps, reps = 8, 10
    runs = all_or_nothing_runs(n_maps, reps)
    std = runs[runs.arm == "standard"]
    summary = an.arm_summary(runs, n_boot=4000, seed=0)
    low, high = parse_ci(summary.loc[an.ARM_LABELS["standard"], "solved 95% CI"])
    # resampling 8 maps, half solved: the resampled rate is Binomial(8, 1/2) / 8, whose 2.5% and
    # 97.5% quantiles are 1/8 and 7/8; resampling the 80 runs as if independent would give about 0.39-0.61
    exact = binomial_mean_quantiles(n_maps)
    mine = own_bootstrap_ci(std.groupby("map").solved.mean())
    per_run = own_bootstrap_ci(std.solved)
    np.testing.assert_allclose([low, high], exact, atol=0.006)  # the table prints 2 decimals
    np.testing.assert_allclose([low, high], mine, atol=1 / n_maps)
    assert high - low > 2.5 * (per_run[1] - per_run[0])
    assert parse_ci(summary.loc[an.ARM_LABELS["standard"], "diverged 95% CI"]) == (0.0, 0.0)  # none diverged


def test_the_paired_difference_interval_resamples_maps_not_runs():
    n_maps, reps = 8, 10
    runs = all_or_nothing_runs(n_maps, reps)
    row = an.comparisons(runs, n_boot=4000).loc["s: gan vs standard, solved rate"]
    assert row.maps == n_maps and row.difference == pytest.approx(0.5)
    per_map = np.array([1.0 if m % 2 == 0 else 0.0 for m in range(n_maps)])  # gan - standard on each map
    per_run = np.repeat(per_map, reps)  # what pairing rep j of gan with rep j of standard gives
    ci = [row["95% CI low"], row["95% CI high"]]
    np.testing.assert_allclose(ci, binomial_mean_quantiles(n_maps), atol=1e-9)
    np.testing.assert_allclose(ci, own_bootstrap_ci(per_map), atol=1 / n_maps)
    run_ci = own_bootstrap_ci(per_run)
    assert ci[1] - ci[0] > 2.5 * (run_ci[1] - run_ci[0])
