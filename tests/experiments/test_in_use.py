"""Notebook 07's map-level statistics (helpers/experiments/in_use.py) on hand-made tables with known
answers: the records of one comparison (per-map restricted means, the ratio keeping each map's pair, the
sign-flip and stratified log-rank tests, checked against an exact enumeration and statsmodels), the Holm
families of the search comparisons, the warm-start tests and the regulariser tests (checked against
statsmodels' multipletests over the stated family), the charged latent arm and the goal thresholds; and
the regulariser's donor maps and choice of lambda (helpers/experiments/regulariser.py)."""

import itertools

import numpy as np
import pandas as pd
import pytest
from statsmodels.duration.survfunc import survdiff
from statsmodels.stats.multitest import multipletests

from helpers import comparison as cmp
from helpers.comparison import RECORD
from helpers.experiments import in_use as gu, regulariser as dr

CAP = 1000
RM = gu.RESTRICTED_MEAN


def runs_table(episodes, label="arm", **columns):
    """{name: (n_maps, runs) episodes} -> one row per run (map, rep, episodes, solved); an episode
    count at or past CAP is a censored run (episodes CAP, unsolved); NaN: the map was not run."""
    rows = []
    for name, table in episodes.items():
        for m, reps in enumerate(np.atleast_2d(table)):
            for r, e in enumerate(reps):
                if not np.isnan(e):
                    rows.append(
                        {label: name, "map": m, "rep": r, "episodes": int(min(e, CAP)), "solved": bool(e < CAP)}
                    )
    return pd.DataFrame(rows).assign(**columns)


def exact_sign_flip_p(d):
    """Two-sided p of the paired sign-flip test of mean(d) = 0, by enumerating every sign vector."""
    d = np.asarray(d, float)
    flips = np.array(list(itertools.product([1, -1], repeat=len(d))))
    means = np.abs((flips * d).mean(axis=1))
    return float(np.mean(means >= abs(d.mean()) * (1 - 1e-12)))


def holm_of(column):
    return multipletests(np.asarray(column, float), method="holm")[1]


def of(table, outcome):
    return table[table.outcome == outcome]


# ----------------------------------------------------------------------------- the records of one comparison
def test_records_keep_each_maps_pair_and_drop_maps_one_arm_did_not_run():
    # arm b needs exactly 3 times arm a's restricted mean on every map (map 3: one of b's runs censored at the
    # cap); map 4 only arm a ran: it must be dropped
    a = [[10, 20], [20, 40], [30, 30], [100, 300], [5, 5]]
    b = [[45, 45], [90, 90], [60, 120], [200, CAP], [np.nan, np.nan]]
    runs = runs_table({"a": a, "b": b})
    test, lr, ratio, fewer = gu.records(runs, "a", "b", family="f", endpoint="secondary", n_boot=500, seed=0)
    per_a, per_b = np.array([15, 30, 30, 200]), np.array([45, 90, 90, 600])
    assert all(list(r) == RECORD for r in (test, lr, ratio, fewer))
    assert (test["arm"], test["baseline"], test["maps"], test["runs per map"]) == ("a", "b", 4, 2)
    assert (test["arm mean"], test["baseline mean"]) == pytest.approx((per_a.mean(), per_b.mean()))
    assert test["estimate"] == pytest.approx((per_a - per_b).mean())
    assert test["p"] == pytest.approx(exact_sign_flip_p(per_a - per_b)) == 2 / 16
    # every resample that keeps each map's pair has ratio 3; one that broke the pairs would spread
    assert ratio["outcome"] == gu.RATIO and (ratio["estimate"], ratio["low"], ratio["high"]) == pytest.approx(
        (3.0, 3.0, 3.0)
    )
    assert (fewer["arm mean"], fewer["baseline mean"], fewer["estimate"]) == (1.0, 0.0, 1.0)
    assert all(np.isnan(r["p"]) and r["family"] == "" for r in (ratio, fewer))  # described, not tested
    pair = runs[runs["map"] < 4]
    chisq, p = survdiff(
        pair.episodes.to_numpy(float),
        pair.solved.to_numpy(int),
        (pair.arm == "a").to_numpy(int),
        strata=pair["map"].to_numpy(),
    )
    assert (lr["test"], lr["family"]) == (cmp.LOGRANK, "f (log-rank)")
    assert lr["p"] == pytest.approx(p) and lr["estimate"] ** 2 == pytest.approx(chisq)
    assert lr["estimate"] > 0  # arm a solves first: more events than expected


def test_the_ratio_is_the_ratio_of_restricted_means_not_the_mean_of_ratios():
    runs = runs_table({"a": [[10, 10], [100, 100]], "b": [[100, 100], [100, 100]]})
    ratio = gu.records(runs, "a", "b", family="f", endpoint="secondary", n_boot=2000, seed=0)[2]
    assert ratio["estimate"] == pytest.approx(200 / 110)  # the mean of the per-map ratios would be 5.5
    assert (ratio["low"], ratio["high"]) == pytest.approx((1.0, 10.0))  # resamples: both maps 1, both 0: 10


def test_beside_a_primary_test_the_other_records_are_secondary():
    runs = runs_table({"a": [[10, 20], [20, 40], [30, 30]], "b": [[45, 45], [90, 90], [60, 120]]})
    recs = gu.records(runs, "a", "b", family="f", endpoint="primary", n_boot=100, seed=0, solved=True)
    assert [r["endpoint"] for r in recs] == ["primary"] + ["secondary"] * 4
    assert [r["outcome"] for r in recs] == [RM, gu.HAZARD, gu.RATIO, gu.FEWER, gu.SOLVED]


@pytest.mark.parametrize(
    "z, p, word", [(3.0, 0.001, "higher"), (-3.0, 0.001, "lower"), (3.0, 0.2, "undetected"), (0.0, 1.0, "identical")]
)
def test_a_log_rank_record_takes_its_direction_from_its_z(z, p, word):
    runs = runs_table({"a": [[10, 20], [20, 40], [30, 30]], "b": [[45, 45], [90, 90], [60, 120]]})
    table = gu.judged(gu.records(runs, "a", "b", family="f", endpoint="secondary", n_boot=100, seed=0))
    table.loc[table.test == cmp.LOGRANK, ["estimate", "p"]] = z, p  # alone in its family: its Holm p is p
    assert cmp.holm(table).set_index("outcome").verdict[gu.HAZARD] == word


def test_record_finds_the_one_record_of_an_outcome_and_refuses_none_or_two():
    runs = runs_table({"a": [[10, 20], [20, 40]], "b": [[45, 45], [90, 90]]})
    table = gu.judged(gu.records(runs, "a", "b", family="f", endpoint="secondary", n_boot=100, seed=0, setting="s"))
    assert gu.record(table, gu.RATIO, setting="s", arm="a").outcome == gu.RATIO
    with pytest.raises(KeyError, match="0 records of 'solving hazard'"):
        gu.record(table, gu.HAZARD, setting="t")
    with pytest.raises(KeyError, match="2 records"):
        gu.record(pd.concat([table, table]), RM, arm="a")


# ----------------------------------------------------------------------------- the search comparisons
SEARCH_METHODS = [f"{o} / {s}" for o in ("CMA-ES", "random") for s in ("gan", "cgan", "cvae", "raw")]
# the notebook's stated family: each generator's CMA-ES against raw CMA-ES and against random search in its own z;
# random search in each z against random raw policies; raw CMA-ES against raw random search (ten comparisons)
SEARCH_FAMILY = (
    [(f"CMA-ES / {g}", "CMA-ES / raw") for g in ("gan", "cgan", "cvae")]
    + [(f"CMA-ES / {g}", f"random / {g}") for g in ("gan", "cgan", "cvae")]
    + [(f"random / {g}", "random / raw") for g in ("gan", "cgan", "cvae")]
    + [("CMA-ES / raw", "random / raw")]
)


def search_runs():
    rng = np.random.default_rng(7)
    scale = dict(zip(SEARCH_METHODS, [20, 40, 60, 500, 25, 45, 60, 700]))
    noise = rng.uniform(0.5, 1.5, (len(SEARCH_METHODS), 8, 2))
    return runs_table({m: scale[m] * noise[i] for i, m in enumerate(SEARCH_METHODS)}, label="method")


def test_search_comparisons_are_holm_adjusted_over_the_ten_comparisons_of_the_family():
    runs = search_runs()
    table = gu.comparisons(runs, SEARCH_FAMILY, n_boot=200, seed=0)
    tests = of(table, RM)
    assert list(zip(tests.arm, tests.baseline)) == SEARCH_FAMILY and set(tests.family) == {"search"}
    per_map = runs.groupby(["map", "method"]).episodes.mean().unstack()
    for (a, b), (_, row) in zip(SEARCH_FAMILY, tests.iterrows()):  # the unadjusted p: each pair's own test
        assert row["p"] == pytest.approx(exact_sign_flip_p(per_map[a] - per_map[b]))
    for rows in (tests, of(table, gu.HAZARD)):  # two families of ten: the map-level tests, the log-rank tests
        np.testing.assert_allclose(rows["Holm p"], holm_of(rows["p"]), rtol=1e-12)
        assert (rows["Holm p"] > rows["p"] + 1e-9).any()  # the test can see a missing correction
    assert table[table.family.eq("")].verdict.eq("untested").all() and len(table) == 4 * len(SEARCH_FAMILY)


# ----------------------------------------------------------------------------- the warm-start tests
ARMS = ["standard", "cgan", "latent", "supervised"]


def warm_outcome():
    """Two settings whose arms differ (a test that mixed the settings would get other restricted means)."""
    rng = np.random.default_rng(3)
    out = {}
    for s, scale in (
        ("s1", dict(standard=900, cgan=100, latent=300, supervised=200)),
        ("s2", dict(standard=400, cgan=350, latent=80, supervised=60)),
    ):
        out[s] = runs_table({arm: scale[arm] * rng.uniform(0.6, 1.4, (6, 2)) for arm in ARMS}, setting=s)
    return out


@pytest.mark.parametrize("against", ["standard", "supervised"])
def test_warm_tests_are_one_holm_family_over_every_arm_and_setting(against):
    outcome = warm_outcome()
    table = gu.warm_tests(outcome, ARMS, against, n_boot=200, seed=0)
    others = [a for a in ARMS if a != against]
    tests = of(table, RM)
    assert list(zip(tests.setting, tests.arm)) == [(s, a) for s in ("s1", "s2") for a in others]
    assert set(tests.baseline) == {against} and set(tests.family) == {f"warm starts against {against}"}
    assert table.columns[0] == "setting"
    for _, row in tests.iterrows():  # each row compares the two arms within its own setting only
        runs = outcome[row.setting]
        assert row["arm mean"] == pytest.approx(runs[runs.arm == row.arm].groupby("map").episodes.mean().mean())
        assert row["baseline mean"] == pytest.approx(runs[runs.arm == against].groupby("map").episodes.mean().mean())
    for rows in (tests, of(table, gu.HAZARD)):  # Holm over all six rows, not per setting
        np.testing.assert_allclose(rows["Holm p"], holm_of(rows["p"]), rtol=1e-12)
    assert (tests["Holm p"] > tests["p"] + 1e-9).any()


# ----------------------------------------------------------------------------- the regulariser tests
def test_regulariser_tests_compare_each_setting_and_discriminator_with_standard_of_its_own_setting():
    rng = np.random.default_rng(5)
    standard = pd.concat(
        [
            runs_table({"standard": base * rng.uniform(0.8, 1.2, (6, 2))}, setting=s)
            for s, base in (("s1", 900), ("s2", 300))
        ]
    )
    evaluation = pd.concat(
        [
            runs_table({"x": base * rng.uniform(0.8, 1.2, (6, 2))}, setting=s, discriminator=d)
            .drop(columns="arm")
            .assign(**{"lambda": lam})
            for s, d, lam, base in (
                ("s1", "unconditional D", 0.1, 400),
                ("s1", "conditional D", 0.0, 880),
                ("s2", "unconditional D", 1.0, 310),
                ("s2", "conditional D", 0.01, 100),
            )
        ]
    )
    table = gu.regulariser_tests(evaluation, standard, n_boot=200, seed=0)
    tests = of(table, RM)
    assert list(table.columns[:2]) == ["setting", "lambda"]
    assert list(zip(tests.setting, tests.arm, tests["lambda"])) == [
        ("s1", "unconditional D", 0.1),
        ("s1", "conditional D", 0.0),
        ("s2", "unconditional D", 1.0),
        ("s2", "conditional D", 0.01),
    ]
    assert set(tests.baseline) == {"standard"} and set(tests.endpoint) == {"exploratory"}
    for (s, d), g in evaluation.groupby(["setting", "discriminator"], sort=False):
        row = gu.record(table, RM, setting=s, arm=d)
        own = standard[standard.setting == s]
        assert row["arm mean"] == pytest.approx(g.groupby("map").episodes.mean().mean())
        assert row["baseline mean"] == pytest.approx(own.groupby("map").episodes.mean().mean())
        assert row["p"] == pytest.approx(
            exact_sign_flip_p(g.groupby("map").episodes.mean() - own.groupby("map").episodes.mean())
        )
    for rows in (tests, of(table, gu.HAZARD)):
        np.testing.assert_allclose(rows["Holm p"], holm_of(rows["p"]), rtol=1e-12)
    assert (tests["Holm p"] > tests["p"] + 1e-9).any()
    confirmation = gu.regulariser_tests(
        evaluation, standard, n_boot=200, seed=0, family="confirmation", endpoint="primary"
    )
    assert set(of(confirmation, RM).endpoint) == {"primary"} and set(of(confirmation, gu.HAZARD).endpoint) == {
        "secondary"
    }


def test_regulariser_tests_give_the_per_map_paired_solved_rate_difference():
    # 3 maps x 2 runs: the regularised arm solves (1, 1), (1, 0), (0, 0); standard (0, 0) everywhere but map 2 (1, 1)
    reg = (
        runs_table({"x": [[10, 20], [30, CAP], [CAP, CAP]]}, setting="s")
        .drop(columns="arm")
        .assign(discriminator="conditional D", **{"lambda": 0.01})
    )
    standard = runs_table({"standard": [[CAP, CAP], [CAP, CAP], [5, 5]]}, setting="s")
    row = gu.record(gu.regulariser_tests(reg, standard, n_boot=500, seed=0), gu.SOLVED)
    assert (row["arm mean"], row["baseline mean"]) == pytest.approx((0.5, 1 / 3))
    assert row["estimate"] == pytest.approx(np.mean([1.0, 0.5, -1.0]))
    assert row["low"] < row["estimate"] < row["high"] and np.isnan(row["p"]) and row["verdict"] == "untested"


def test_map_information_tests_pair_the_own_map_d_with_the_wrong_map_d_per_setting_as_one_holm_family():
    rng = np.random.default_rng(8)
    evaluation = pd.concat(
        [
            runs_table({d: base * rng.uniform(0.8, 1.2, (6, 2))}, setting=s)
            .drop(columns="arm")
            .assign(discriminator=d, **{"lambda": 0.01})
            for s, d, base in (
                ("s1", "conditional D", 300),
                ("s1", gu.WRONG_MAP, 900),
                ("s1", "unconditional D", 100),
                ("s2", "conditional D", 800),
                ("s2", gu.WRONG_MAP, 820),
            )
        ]
    )
    table = gu.map_information_tests(evaluation, n_boot=200, seed=0)
    tests = of(table, RM)
    assert list(zip(tests.setting, tests.arm, tests.baseline)) == [
        (s, "conditional D", gu.WRONG_MAP) for s in ("s1", "s2")
    ]
    for s in ("s1", "s2"):
        per = {
            d: evaluation[(evaluation.setting == s) & (evaluation.discriminator == d)].groupby("map").episodes.mean()
            for d in ("conditional D", gu.WRONG_MAP)
        }
        row = gu.record(table, RM, setting=s)
        assert row["estimate"] == pytest.approx((per["conditional D"] - per[gu.WRONG_MAP]).mean())
        assert row["p"] == pytest.approx(exact_sign_flip_p(per["conditional D"] - per[gu.WRONG_MAP]))
    for rows in (tests, of(table, gu.HAZARD)):
        np.testing.assert_allclose(rows["Holm p"], holm_of(rows["p"]), rtol=1e-12)
    with pytest.raises(ValueError, match="wrong-map control"):
        gu.map_information_tests(evaluation[evaluation.discriminator != gu.WRONG_MAP], n_boot=200, seed=0)


def test_donor_maps_is_a_derangement_to_the_next_map_and_refuses_a_map_equal_to_its_donor():
    from helpers.env.maps import generate_map

    maps = np.stack([generate_map("bottom", k) for k in range(5)])
    donors = dr.donor_maps(maps)
    assert donors.tolist() == [1, 2, 3, 4, 0] and not (donors == np.arange(5)).any()
    with pytest.raises(ValueError, match=r"target maps \[1\] are identical to their donor"):
        dr.donor_maps(np.stack([maps[0], maps[1], maps[1]]))  # map 1's donor is map 2, the same map
    with pytest.raises(ValueError, match="at least 2 target maps"):
        dr.donor_maps(maps[:1])


def test_chosen_lambdas_takes_the_lowest_restricted_mean_ties_to_the_smaller_lambda_with_map_intervals():
    # one setting, two discriminators, 3 maps x 2 runs per lambda; for "u" lambdas 0.01 and 0.1 tie
    base = {("c", 0.0): 900, ("c", 0.003): 400, ("c", 0.01): 500, ("u", 0.0): 900, ("u", 0.01): 600, ("u", 0.1): 600}
    sweep = pd.concat(
        [
            runs_table({"x": np.full((3, 2), e) + [[0, 10], [20, 30], [40, 50]]})
            .drop(columns="arm")
            .assign(setting="s", discriminator=d, **{"lambda": lam})
            for (d, lam), e in base.items()
        ]
    )
    chosen, table, per_map = dr.chosen_lambdas(sweep, CAP, n_boot=300, seed=0)
    assert chosen.to_dict() == {("s", "c"): 0.003, ("s", "u"): 0.01}
    row = table.loc[("s", "c", 0.003)]
    assert (row["runs"], row["maps"], row["solved rate"]) == (6, 3, 1.0)
    assert row["restricted mean episodes"] == pytest.approx(425)
    assert row["restricted mean low"] < 425 < row["restricted mean high"] and row["restricted mean high"] <= 445
    assert per_map[(per_map.discriminator == "c") & (per_map["lambda"] == 0.003)][
        "restricted mean episodes"
    ].tolist() == [405, 425, 445]


# ----------------------------------------------------------------------------- the goals
def test_goal_table_charges_the_latent_search_episodes_censored_at_the_cap():
    # 4 maps x 2 runs. A2C alone: the latent arm solves every run (rep 0 after 50 episodes, rep 1 after 990);
    # its search took 20 episodes on every run, so rep 1 passes the cap (1010): censored at 1000, unsolved
    n_maps, reps = 4, 2
    a2c = {
        "standard": np.full((n_maps, reps), CAP),
        "cgan": np.full((n_maps, reps), 100.0),
        "cvae": np.full((n_maps, reps), 150.0),
        "supervised": np.full((n_maps, reps), 120.0),
        "latent": np.tile([50.0, 990.0], (n_maps, 1)),
    }
    frame = runs_table(a2c, setting="s1")
    search_episodes, search_solved = np.full((n_maps, reps), 20), np.zeros((n_maps, reps), bool)
    runs = gu.charge(frame, search_episodes, search_solved, "latent", CAP)
    outcome = {"s1": gu.as_outcome(runs)}
    arms = list(a2c)
    vs_standard = gu.warm_tests(outcome, arms, "standard", n_boot=100, seed=0)
    vs_supervised = gu.warm_tests(outcome, arms, "supervised", n_boot=100, seed=0)
    latent = gu.record(vs_standard, RM, setting="s1", arm="latent")
    assert latent["arm mean"] == pytest.approx((50 + 20 + CAP) / 2)  # 535, not (50 + 990) / 2
    assert latent["baseline mean"] == CAP
    goals = gu.goal_table(runs, vs_standard, vs_supervised, ["s1"], solve_goal=0.5, speed_goal=1.5, p_goal=0.01)
    rows = goals[goals.arm == goals.arm.iloc[8]]  # the latent arm's four goals (cgan, cvae, latent)
    assert rows.measured.iloc[0] == "s1 50.0%"  # charged: half its runs pass the cap (uncharged: 100.0%)
    assert rows.measured.iloc[1] == "s1 0.54 of standard"  # 535 / 1000 (uncharged: 0.52)
    assert rows.verdict.iloc[0] == "met"  # 50% >= 50%
    assert rows.measured.iloc[3].startswith("s1 535 vs 120")
    assert goals.measured.iloc[0] == "s1 100.0%"  # cgan: nothing charged


def goal_inputs():
    """Runs (solved_total per setting and arm) and test tables (a map-level test and a ratio record per
    setting and arm) with values at and beside each threshold: solve >= 0.9, ratio baseline / arm >= 5,
    Holm p < 0.01 with a ratio > 1, beats supervised: a ratio > 1 and Holm p < 0.05."""
    runs = []
    for arm, rates in (("cgan", (0.9, 0.9)), ("cvae", (0.9, 0.8)), ("latent", (1.0, 1.0))):
        for s, rate in zip(("s1", "s2"), rates):
            solved = np.arange(10) < round(rate * 10)
            runs.append(pd.DataFrame({"setting": s, "arm": arm, "solved_total": solved}))
    runs = pd.concat(runs, ignore_index=True)
    std = {
        "cgan": [(5.0, 0.009), (5.0, 0.009)],
        "cvae": [(5.0, 0.01), (4.99, 0.001)],
        "latent": [(0.5, 0.001), (0.5, 0.001)],
    }
    sup = {
        "cgan": [(1.2, 0.049), (1.01, 0.04)],
        "cvae": [(0.9, 0.001), (0.9, 0.001)],
        "latent": [(2.0, 0.05), (2.0, 0.01)],
    }

    def table(values, against):
        return pd.DataFrame(
            [
                {
                    "setting": s,
                    "arm": arm,
                    "baseline": against,
                    "outcome": outcome,
                    "estimate": e,
                    "Holm p": p,
                    "arm mean": 100.0,
                    "baseline mean": 100.0 * r,
                }
                for arm, v in values.items()
                for s, (r, p) in zip(("s1", "s2"), v)
                for outcome, e in ((RM, 100.0 - 100.0 * r), (gu.RATIO, r))
            ]
        )

    return runs, table(std, "standard"), table(sup, "supervised")


def test_goal_table_thresholds():
    runs, vs_standard, vs_supervised = goal_inputs()
    goals = gu.goal_table(runs, vs_standard, vs_supervised, ["s1", "s2"], solve_goal=0.9, speed_goal=5.0, p_goal=0.01)
    assert len(goals) == 12 and goals.arm.nunique() == 3
    met = goals.verdict.eq("met").to_numpy().reshape(3, 4)  # rows: cgan, cvae, latent; columns: the four goals
    assert met[0].tolist() == [True, True, True, True]  # exactly at 90% and 5 x; p 0.009 < 0.01; 0.049 < 0.05
    assert met[1].tolist() == [False, False, False, False]  # 80% in s2; 4.99 x in s2; p = 0.01 is not < 0.01; slower
    assert met[2].tolist() == [True, False, False, False]  # slower than standard (p small, b / a < 1); p = 0.05
    assert goals.measured.iloc[0] == "s1 90.0%; s2 90.0%"
    assert goals.measured.iloc[1] == "s1 0.20 of standard; s2 0.20 of standard"
    # the goals hold only under every setting: the same tables judged on s1 alone
    s1 = gu.goal_table(runs, vs_standard, vs_supervised, ["s1"], solve_goal=0.9, speed_goal=5.0, p_goal=0.01)
    assert s1.verdict.eq("met").to_numpy().reshape(3, 4)[1].tolist() == [True, True, False, False]
