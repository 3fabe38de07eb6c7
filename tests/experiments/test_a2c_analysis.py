"""The A2C analysis: the paper's tables, and map-level inference on runs with known answers."""

import itertools

import numpy as np
import pandas as pd
import pytest
from statsmodels.stats.multitest import multipletests

from helpers import comparison as cmp
from helpers.comparison import RECORD
from helpers.experiments.a2c import analysis as an
from helpers.experiments.a2c.protocol import warm_start_diagnostics


def toy_runs():
    """Two maps, 3 reps; standard rep 0 needs 100 on map 0 and is censored (1000) on map 1."""
    rows = []
    episodes = {
        ("standard", 0): [100, 1000],
        ("standard", 1): [50, 1000],
        ("standard", 2): [70, 1000],
        ("gan", 0): [90, 1000],
        ("gan", 1): [100, 400],
        ("gan", 2): [300, 1000],
    }
    for (arm, rep), per_map in episodes.items():
        for m, e in enumerate(per_map):
            rows.append(
                dict(
                    setting="dissertation",
                    map=m,
                    arm=arm,
                    rep=rep,
                    episodes=e,
                    solved=e < 1000,
                    diverged=False,
                    warm_policy_solves=False,
                )
            )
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
                rows.append(
                    dict(
                        setting=setting,
                        map=m,
                        arm=arm,
                        rep=rep,
                        solved=solved,
                        episodes=100 if solved else 1000,
                        diverged=False,
                        warm_policy_solves=False,
                    )
                )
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


def test_the_solved_curve_of_incidence_counts_only_solved_runs():
    runs = toy_runs().assign(stopped_at=lambda r: r.episodes)
    solved = an.incidence(runs, 1000).pivot(index="episode", columns="arm", values="solved")
    assert solved.loc[1000, "standard"] == 0.5 and solved.loc[99, "gan"] == 1 / 6
    assert solved.loc[100, "gan"] == pytest.approx(2 / 6)
    assert (np.diff(solved.to_numpy(), axis=0) >= 0).all()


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
    runs = pd.DataFrame(
        dict(
            setting="s",
            arm="gan",
            map=0,
            rep=range(4),
            solved=[True, False, False, False],
            diverged=[False, True, True, False],
            episodes=[30, 1000, 1000, 1000],
            stopped_at=[30, 10, 50, 1000],
        )
    )
    inc = an.incidence(runs, cap=60).set_index("episode")
    assert inc.loc[9, "diverged"] == 0 and inc.loc[10, "diverged"] == 0.25 and inc.loc[50, "diverged"] == 0.5
    assert inc.loc[29, "solved"] == 0 and inc.loc[30, "solved"] == 0.25 and inc.loc[60, "solved"] == 0.25
    # not conditional on surviving the other cause: solved by the cap is 1 of 4 runs, not 1 of the 2 undiverged
    assert inc.loc[60, ["solved", "diverged"]].sum() == 0.75
    assert list(inc.columns[:2]) == ["setting", "arm"] and len(inc) == 60


def test_cumulative_incidence_leaves_censored_runs_out_of_the_risk_set():
    from helpers.stats import cumulative_incidence

    # 4 runs: one censored at 2, then one solves at 3 among the 3 still at risk, one diverges at 4
    inc = cumulative_incidence(
        [1, 2, 3, 4], ["solved", None, "solved", "diverged"], ("solved", "diverged"), [1, 2, 3, 4]
    )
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


def record(table, outcome, setting="s", arm="gan"):
    """The comparison record of ``arm`` against standard on ``outcome`` (a label of OUTCOMES, or SURVIVAL)."""
    return table.set_index(["setting", "arm", "outcome"]).loc[(setting, arm, an.OUTCOMES.get(outcome, outcome))]


def test_comparisons_are_over_maps_with_an_exact_sign_flip_p():
    table = an.comparisons(paired_runs(n_maps=6, reps=4, gain=0.5), n_boot=200)
    assert list(table.columns) == ["setting", *RECORD]
    rate = record(table, "solved")
    assert rate.maps == 6 and rate.estimate == pytest.approx(0.25)  # +0.5 on the 3 even maps, 0 on the odd
    assert rate.low <= 0.25 <= rate.high and rate["runs per map"] == 4 and rate.baseline == an.AGAINST
    # three maps differ, all the same way: of the 2^3 sign patterns only 2 are as extreme
    assert rate.p == pytest.approx(2 / 8) and rate["p floor"] == 2 / 2**6
    surv = record(table, an.SURVIVAL)
    assert surv.estimate > 0 and surv.test == cmp.LOGRANK and np.isnan(surv.low)  # gan solves sooner
    rmst = record(table, "rmst")
    assert rmst.estimate == pytest.approx(-0.5 * 900 / 2)


def test_a_log_rank_verdict_follows_the_sign_of_z():
    # gan solves every run of every map at episode 100, standard none: gan sooner, z > 0, "higher"
    table = an.comparisons(
        all_or_nothing_runs(n_maps=8, reps=10).assign(
            solved=lambda r: r.arm == "gan", episodes=lambda r: np.where(r.arm == "gan", 100, 1000)
        ),
        n_boot=100,
    )
    fast = record(table, an.SURVIVAL)
    assert fast.estimate > 0 and fast["Holm p"] < 0.05 and fast.verdict == "higher"
    swapped = an.comparisons(
        all_or_nothing_runs(n_maps=8, reps=10).assign(
            solved=lambda r: r.arm == "standard", episodes=lambda r: np.where(r.arm == "standard", 100, 1000)
        ),
        n_boot=100,
    )
    assert record(swapped, an.SURVIVAL).verdict == "lower" and record(swapped, "solved").verdict == "lower"


def test_the_map_level_test_is_a_sign_flip_of_the_mean_difference():
    # per-map differences -3/4 and five times +1/4: the mean is positive, but the one large negative
    # difference weighs as its size (a rank test would weigh it as its rank: p = 0.53, not 0.84)
    rows = []
    for m, (gan, std) in enumerate([(0, 3)] + [(1, 0)] * 5):
        for rep in range(4):
            for arm, k in (("gan", gan), ("standard", std)):
                rows.append(
                    dict(
                        setting="s",
                        map=m,
                        arm=arm,
                        rep=rep,
                        solved=rep < k,
                        episodes=100 if rep < k else 1000,
                        diverged=False,
                        warm_policy_solves=False,
                    )
                )
    d = np.array([-0.75] + [0.25] * 5)
    signs = np.array(list(itertools.product([1, -1], repeat=6)))
    expected = np.mean(np.abs((signs * d).mean(axis=1)) >= abs(d.mean()) - 1e-12)  # all 64 sign patterns
    row = record(an.comparisons(pd.DataFrame(rows), n_boot=100), "solved")
    assert row.estimate == pytest.approx(d.mean()) and row.p == pytest.approx(expected)


def test_more_runs_on_the_same_maps_add_no_map_level_evidence():
    # copies of the runs on a map are not new evidence: the map-level p stays where it was,
    # while a run-level test (every run independent) grows more confident with every copy
    from scipy.stats import mannwhitneyu

    few, many = paired_runs(n_maps=8, reps=4), paired_runs(n_maps=8, reps=40)
    p_few, p_many = (record(an.comparisons(r, n_boot=100), "solved").p for r in (few, many))
    assert p_few == p_many == pytest.approx(2 / 16)
    run_level = [mannwhitneyu(*(r[r.arm == a].episodes for a in ("gan", "standard"))).pvalue for r in (many, few)]
    assert run_level[0] < run_level[1] < p_few


def test_holm_runs_over_the_declared_primary_endpoints_and_separately_over_the_secondary_tests():
    runs = pd.concat([paired_runs(setting="a"), paired_runs(gain=0.25, setting="b")])
    held = an.comparisons(runs, n_boot=100, primary_settings=["a"]).set_index(["setting", "outcome"])
    family = held.family.to_dict()
    assert family == {
        **{name: "secondary" for name in held.index},
        ("a", "solved rate"): "primary",
        ("a", "divergence rate"): "",  # no run diverged in either arm: no test, in no family
        ("b", "divergence rate"): "",
    }, family
    assert held.endpoint.to_dict() == {
        name: "primary" if name == ("a", "solved rate") else "secondary" for name in held.index
    }
    for kind in ("primary", "secondary"):
        part = held[held.family == kind]
        np.testing.assert_allclose(part["Holm p"], multipletests(part.p, method="holm")[1])
    none = held[held.family == ""]
    assert none["Holm p"].isna().all() and (none.verdict == "identical").all()
    # one primary test: Holm leaves it as it is; over every row it would be multiplied
    primary = held.loc[("a", "solved rate")]
    assert (
        primary["Holm p"] == primary.p < multipletests(held.p, method="holm")[1][list(held.index).index(primary.name)]
    )


def test_incidence_at_the_end_of_the_warm_start_and_the_share_diverged_early():
    runs = pd.DataFrame(
        dict(
            setting="s",
            arm=["gan"] * 4 + ["standard"] * 4,
            map=0,
            rep=list(range(4)) * 2,
            solved=False,
            diverged=[True, True, True, False] + [False] * 4,
            episodes=1000,
            stopped_at=[10, 20, 50, 1000] + [1000] * 4,
        )
    )
    inc = an.incidence(runs, cap=60)
    assert an.warm_end(inc, 30) == 30 and an.warm_end(inc, 200) == 60
    table = an.incidence_at(inc, 30)
    assert list(table.columns) == [f"{end} by episode {e}" for end in an.ENDS for e in (30, 60)]  # half the cap: 30 too
    assert (
        table.loc[("s", "gan"), "diverged by episode 30"] == 0.5
        and table.loc[("s", "gan"), "diverged by episode 60"] == 0.75
    )
    early = an.diverged_early(inc, 30)
    assert early["s", "gan"] == pytest.approx(2 / 3) and np.isnan(early["s", "standard"])  # none diverged: no share


def test_warm_start_diagnostics_are_means_per_entry_and_per_update():
    sums = np.array([[3.0, 0.0, 2.0, 3, 0, 4, 10.0, 5], [0.0, 1.0, 0.0, 0, 2, 0, 0.0, 0]])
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
                rows.append(
                    dict(
                        setting=setting,
                        map=m,
                        arm=arm,
                        rep=rep,
                        solved=solved,
                        episodes=100 if solved else 1000,
                        diverged=False,
                        warm_policy_solves=False,
                    )
                )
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
    row = record(an.comparisons(runs, n_boot=4000), "solved")
    assert row.maps == n_maps and row.estimate == pytest.approx(0.5)
    per_map = np.array([1.0 if m % 2 == 0 else 0.0 for m in range(n_maps)])  # gan - standard on each map
    per_run = np.repeat(per_map, reps)  # what pairing rep j of gan with rep j of standard gives
    ci = [row.low, row.high]
    np.testing.assert_allclose(ci, binomial_mean_quantiles(n_maps), atol=1e-9)
    np.testing.assert_allclose(ci, own_bootstrap_ci(per_map), atol=1 / n_maps)
    run_ci = own_bootstrap_ci(per_run)
    assert ci[1] - ci[0] > 2.5 * (run_ci[1] - run_ci[0])


def test_the_readme_incidence_figure_is_a_small_png_whose_bytes_depend_on_the_data_only(tmp_path):
    from PIL import Image

    from helpers.plots.a2c import README_FIGURE, write_incidence_figure

    runs = pd.concat([paired_runs(setting=s).assign(stopped_at=lambda r: r.episodes) for s in ("a", "b", "c")])
    inc = an.incidence(runs, 1000)
    first, again = (write_incidence_figure(inc, ["a", "b", "c"], 200, tmp_path / name) for name in ("1.png", "2.png"))
    data = first.read_bytes()
    assert data == again.read_bytes() and b"Software" not in data  # no version stamp
    width, height = README_FIGURE["figsize"]
    assert (
        width <= 8
        and height <= 4.5
        and Image.open(first).size == (width * README_FIGURE["dpi"], height * README_FIGURE["dpi"])
    )
    other = write_incidence_figure(inc.assign(solved=inc.solved / 2), ["a", "b", "c"], 200, tmp_path / "3.png")
    assert other.read_bytes() != data


def test_survival_is_the_share_of_runs_solved_by_each_episode_per_arm():
    runs = pd.DataFrame({"arm": ["a", "a", "a", "b"], "solved": [True, True, False, True], "episodes": [1, 3, 3, 2]})
    curves = an.survival(runs, 3)
    assert list(curves.columns) == ["a", "b"] and list(curves.index) == [1, 2, 3]
    assert curves["a"].tolist() == pytest.approx([1 / 3, 1 / 3, 2 / 3]) and curves["b"].tolist() == [0.0, 1.0, 1.0]
