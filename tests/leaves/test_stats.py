"""helpers.stats on data with known answers."""

import itertools

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from helpers import stats


def clustered(n_clusters, size, icc, rng):
    """Unit-variance values whose intra-cluster correlation is ``icc``, and their cluster labels."""
    labels = np.repeat(np.arange(n_clusters), size)
    values = np.sqrt(icc) * rng.standard_normal(n_clusters)[labels] + np.sqrt(1 - icc) * rng.standard_normal(
        len(labels)
    )
    return values, labels


def width(est):
    return est.high - est.low


# ----------------------------------------------------------------------------- summaries


def test_describe_matches_pandas_on_finite_values():
    x = np.random.default_rng(0).normal(size=37)
    ours, theirs = stats.describe(x), pd.Series(x).describe()
    for row in ["count", "mean", "std", "min", "25%", "50%", "75%", "max"]:
        assert ours[row] == pytest.approx(theirs[row])
    assert ours["infinite"] == 0 and ours["finite mean"] == pytest.approx(x.mean())


def test_describe_counts_runs_without_a_win():
    cost = [10.0, 20.0, 30.0, np.inf, np.inf]
    d = stats.describe(cost)
    assert d["count"] == 5 and d["infinite"] == 2
    assert d["mean"] == np.inf and d["std"] == np.inf  # unbounded spread
    assert d["finite mean"] == 20.0
    assert (d["min"], d["25%"], d["50%"]) == (10.0, 20.0, 30.0)
    assert d["75%"] == np.inf and d["max"] == np.inf  # inf next to inf: inf, not NaN
    assert stats.quantile([1.0, np.inf], 0.5) == np.inf
    assert stats.describe([])["count"] == 0


def test_pooled_ratio():
    assert stats.pooled_ratio([100, 50, 30], [2, 1, 0]) == 60.0
    assert stats.pooled_ratio([100, 50], [0, 0]) == np.inf


def test_per_cluster_groups_by_label_in_sorted_order():
    out = stats.per_cluster(np.mean, [3, 1, 3, 1, 2], [1.0, 10.0, 3.0, 20.0, 5.0])
    assert list(out.index) == [1, 2, 3] and list(out) == [15.0, 5.0, 2.0]
    both = stats.per_cluster(lambda a, b: a.sum() - b.sum(), ["x", "y", "x"], [1, 2, 3], [1, 1, 1])
    assert both.to_dict() == {"x": 2.0, "y": 1.0}


def test_cluster_table_pads_unequal_clusters():
    table = stats.cluster_table([1.0, 2.0, 3.0], ["b", "a", "b"])
    np.testing.assert_array_equal(table, [[2.0, np.nan], [1.0, 3.0]])


# ----------------------------------------------------------------------------- bootstrap


def test_iid_bootstrap_has_the_textbook_width():
    x = np.random.default_rng(1).normal(3.0, 2.0, size=400)
    est = stats.bootstrap(x, n_boot=4000, seed=0)
    assert est.estimate == pytest.approx(x.mean())
    assert est.low < 3.0 < est.high
    assert width(est) == pytest.approx(2 * 1.96 * x.std() / np.sqrt(len(x)), rel=0.1)
    assert stats.bootstrap(x, n_boot=500, seed=5) == stats.bootstrap(x, n_boot=500, seed=5)


def test_cluster_bootstrap_is_wider_than_iid_when_clusters_are_correlated():
    rng = np.random.default_rng(2)
    x, c = clustered(60, 10, icc=0.5, rng=rng)
    iid, clu = stats.bootstrap(x, n_boot=2000), stats.bootstrap(x, clusters=c, n_boot=2000)
    assert clu.estimate == iid.estimate == pytest.approx(x.mean())
    # design effect 1 + (10 - 1) * 0.5 = 5.5: the interval is about sqrt(5.5) = 2.3 times wider
    assert width(clu) / width(iid) > 1.8
    means = x.reshape(60, 10).mean(axis=1)
    assert width(clu) == pytest.approx(2 * 1.96 * means.std() / np.sqrt(60), rel=0.15)
    x0, c0 = clustered(60, 10, icc=0.0, rng=rng)
    ratio = width(stats.bootstrap(x0, clusters=c0, n_boot=2000)) / width(stats.bootstrap(x0, n_boot=2000))
    assert 0.75 < ratio < 1.3


def test_cluster_bootstrap_covers_and_iid_undercovers_under_correlation():
    rng = np.random.default_rng(3)
    cover = {"iid": 0, "cluster": 0}
    for k in range(150):
        x, c = clustered(30, 8, icc=0.4, rng=rng)  # the true mean is 0
        cover["iid"] += stats.bootstrap(x, n_boot=400, seed=k).low < 0 < stats.bootstrap(x, n_boot=400, seed=k).high
        est = stats.bootstrap(x, clusters=c, n_boot=400, seed=k)
        cover["cluster"] += est.low < 0 < est.high
    assert cover["cluster"] / 150 > 0.87
    assert cover["iid"] / 150 < 0.75


def test_unequal_clusters_need_a_nan_aware_statistic():
    x, c = np.array([1.0, 2.0, 3.0, 4.0, 5.0]), np.array([0, 0, 0, 1, 2])
    with pytest.raises(ValueError, match="NaN-aware"):
        stats.bootstrap(x, clusters=c, n_boot=100)
    est = stats.bootstrap(x, np.nanmean, clusters=c, n_boot=100)
    assert est.estimate == 3.0 and est.low <= 3.0 <= est.high


# ----------------------------------------------------------------------------- paired data


def test_differences_treat_inf_minus_inf_as_a_tie_and_align_series():
    np.testing.assert_array_equal(stats.differences([np.inf, np.inf, 3.0], [np.inf, 1.0, 1.0]), [0.0, np.inf, 2.0])
    a, b = pd.Series([1.0, 5.0], index=["m1", "m2"]), pd.Series([4.0, 1.0], index=["m2", "m1"])
    np.testing.assert_array_equal(stats.differences(a, b), [0.0, 1.0])
    with pytest.raises(ValueError):
        stats.differences(a, pd.Series([1.0, 2.0], index=["m1", "m3"]))


def exact_sign_flip_p(d):
    """Two-sided p by enumerating all 2^n sign patterns."""
    flips = np.array(list(itertools.product([1, -1], repeat=len(d))))
    null = (flips * d).mean(axis=1)
    return np.mean(np.abs(null) >= abs(d.mean()) - 1e-12)


def test_sign_flip_test_is_exact_on_small_samples():
    assert stats.sign_flip_test(np.arange(1.0, 6.0)).pvalue == pytest.approx(2 / 32)
    d = np.array([0.4, -0.1, 0.9, 0.3, -0.6, 1.2, 0.8, 0.05])
    res = stats.sign_flip_test(d)
    assert res.statistic == pytest.approx(d.mean())
    assert res.pvalue == pytest.approx(exact_sign_flip_p(d))


def test_sign_flip_test_detects_a_shift_and_is_calibrated_without_one():
    rng = np.random.default_rng(5)
    shifted = rng.normal(0.5, 1.0, size=60)
    p = stats.sign_flip_test(shifted, n_resamples=99_999).pvalue
    assert p < 0.05 and p == pytest.approx(sps.ttest_1samp(shifted, 0).pvalue, rel=0.15)  # large n: t-test
    assert stats.sign_flip_test(rng.normal(1.0, 1.0, size=60)).pvalue < 1e-3
    null = np.array([stats.sign_flip_test(rng.normal(size=40), n_resamples=999, seed=k).pvalue for k in range(200)])
    assert 0.01 <= (null < 0.05).mean() <= 0.10
    assert 0.42 < null.mean() < 0.58
    with pytest.raises(ValueError):
        stats.sign_flip_test([1.0, np.inf])


def test_sign_flip_test_in_batches_draws_the_patterns_of_one_batch():
    d = np.random.default_rng(3).normal(0.1, 1.0, size=100)  # 99,999 patterns: five batches
    whole = sps.permutation_test(
        (d,), np.mean, permutation_type="samples", vectorized=True, n_resamples=99_999, rng=np.random.default_rng(4)
    )
    assert stats.sign_flip_test(d, seed=4) == (whole.statistic, whole.pvalue)


def test_all_ties_give_statistic_zero_and_p_one_in_every_paired_test():
    x = [3.0, np.inf, 1000.0, 7.0]
    for test in (stats.sign_flip_test, stats.wilcoxon, stats.sign_test):
        assert test(x, x) == (0.0, 1.0)
    assert stats.logrank([5.0, 5.0], [False, False], [True, False]) == (0.0, 1.0)
    assert stats.stratified_logrank([5.0, 5.0], [False, False], [True, False], [0, 0]) == (0.0, 1.0)


def test_wilcoxon_drops_zeros():
    d = np.array([0.0, 0.0, 1.5, -0.5, 2.0, 3.0, 4.5, 6.0])
    res, ref = stats.wilcoxon(d), sps.wilcoxon(d[d != 0])
    assert res == (pytest.approx(ref.statistic), pytest.approx(ref.pvalue))
    assert stats.wilcoxon(np.arange(1.0, 21.0)).pvalue < 1e-4


def test_sign_test_hand_computed():
    res = stats.sign_test([1.0, 2.0, 0.5, 3.0, 1.0, -1.0, 0.0, 0.0])
    assert res.statistic == 5 and res.pvalue == pytest.approx(2 * (1 + 6) / 64)  # 5 of 6 positive


# ----------------------------------------------------------------------------- survival


def test_restricted_mean_without_early_censoring_is_the_mean_capped_time():
    t = np.array([3.0, 40.0, 40.0, 250.0, 1000.0, 1000.0])
    solved = np.array([True, True, True, True, False, True])
    assert stats.restricted_mean(t, solved, 1000) == pytest.approx(t.mean())
    assert stats.restricted_mean(t, solved, 100) == pytest.approx(np.minimum(t, 100).mean())
    assert stats.restricted_mean([1200.0], [True], 1000) == 1000.0  # after the cap: censored there
    assert stats.restricted_mean([1000.0, 1000.0], [False, False], 1000) == 1000.0


def test_restricted_mean_with_early_censoring_follows_kaplan_meier():
    # S = 1 on [0, 2), 3/4 on [2, 4) (the run censored at 3 leaves), 3/8 on [4, 6), 0 after 6
    t, e = [2.0, 3.0, 4.0, 6.0], [True, False, True, True]
    assert stats.restricted_mean(t, e, 10) == pytest.approx(2 + 2 * 0.75 + 2 * 0.375)
    assert stats.restricted_mean(t, e, 5) == pytest.approx(2 + 2 * 0.75 + 1 * 0.375)


def survival_data(n, rate, rng, cap=30.0):
    """Discrete (tied) event times, censored at ``cap`` and some censored early."""
    t = np.ceil(rng.exponential(1 / rate, size=n))
    event = (t < cap) & (rng.random(n) > 0.15)
    return np.minimum(t, cap), event


def test_stratified_logrank_with_one_stratum_is_scipys_logrank():
    rng = np.random.default_rng(6)
    tx, ex = survival_data(40, 0.15, rng)
    ty, ey = survival_data(50, 0.08, rng)
    t, e, g = np.r_[tx, ty], np.r_[ex, ey], np.r_[np.ones(40, bool), np.zeros(50, bool)]
    ref = sps.logrank(
        sps.CensoredData(uncensored=tx[ex], right=tx[~ex]), sps.CensoredData(uncensored=ty[ey], right=ty[~ey])
    )
    ours = stats.stratified_logrank(t, e, g, np.zeros(90))
    assert ours.statistic == pytest.approx(ref.statistic) and ours.pvalue == pytest.approx(ref.pvalue)
    assert stats.logrank(t, e, g) == (pytest.approx(ref.statistic), pytest.approx(ref.pvalue))
    assert ours.statistic > 0  # x has the higher rate: more events than expected


def test_stratified_logrank_hand_computed():
    # Two strata, each: x solves at 1, y at 2. Per stratum O - E = 1 - 1/2, V = 1/4.
    t, e = [1.0, 2.0, 1.0, 2.0], [True] * 4
    g, s = [True, False, True, False], [0, 0, 1, 1]
    res = stats.stratified_logrank(t, e, g, s)
    assert res.statistic == pytest.approx(1 / np.sqrt(0.5))
    assert res.pvalue == pytest.approx(2 * sps.norm.sf(1 / np.sqrt(0.5)))
    # pooled, one stratum: at time 1, 4 at risk (2 x), 2 events: E = 1, V = 1/3; z = sqrt(3)
    assert stats.stratified_logrank(t, e, g, [0] * 4).statistic == pytest.approx(np.sqrt(3))
    relabelled = stats.stratified_logrank(t, e, g, ["b", "b", "a", "a"])
    assert relabelled == res


def test_stratification_removes_a_confounded_difference():
    # strata differ in speed and arm x sits mostly in the fast one; within a stratum no effect
    rng = np.random.default_rng(7)
    t, e, g, s = [], [], [], []
    for stratum, rate, share_x in [(0, 0.3, 0.8), (1, 0.03, 0.2)]:
        ts, es = survival_data(300, rate, rng, cap=60.0)
        t.append(ts), e.append(es), g.append(rng.random(300) < share_x), s.append(np.full(300, stratum))
    t, e, g, s = map(np.concatenate, (t, e, g, s))
    assert stats.logrank(t, e, g).pvalue < 1e-6
    assert stats.stratified_logrank(t, e, g, s).pvalue > 0.01


def test_stratified_logrank_detects_an_effect_present_in_every_stratum():
    rng = np.random.default_rng(8)
    t, e, g, s = [], [], [], []
    for stratum in range(20):
        base = rng.uniform(0.02, 0.2)
        for is_x, rate in ((True, 2 * base), (False, base)):
            ts, es = survival_data(10, rate, rng)
            t.append(ts), e.append(es), g.append(np.full(10, is_x)), s.append(np.full(10, stratum))
    res = stats.stratified_logrank(*map(np.concatenate, (t, e, g, s)))
    assert res.statistic > 0 and res.pvalue < 1e-3


# ----------------------------------------------------------------------------- multiplicity


def test_holm_hand_computed():
    p = {"a": 0.01, "b": 0.04, "c": 0.03, "d": 0.005, "not in family": 0.9}
    adj = stats.adjust(p, ["a", "b", "c", "d"])
    # sorted d, a, c, b: 4 * .005, 3 * .01, 2 * .03, max(1 * .04, .06)
    assert adj.to_dict() == pytest.approx({"a": 0.03, "b": 0.06, "c": 0.06, "d": 0.02})
    assert stats.adjust(p, ["a", "b"]).to_dict() == pytest.approx({"a": 0.02, "b": 0.04})
    with pytest.raises(KeyError):
        stats.adjust(p, ["a", "e"])
    with pytest.raises(ValueError):
        stats.adjust(p, ["a", "a"])


def test_a_p_value_at_the_resampling_floor_prints_as_a_bound():
    from helpers.stats import p_text, sign_flip_floor

    assert sign_flip_floor(10) == 2 / 1024  # every sign pattern enumerated
    assert sign_flip_floor(100) == 2 / 100_000  # Monte Carlo with 99,999 resamples
    assert sign_flip_floor(np.int64(100)) == 2 / 100_000  # a count read from a table (2 ** 100 overflows int64)
    d = np.full(100, 0.5)  # every difference of one sign: p at the floor
    p = stats.sign_flip_test(d).pvalue
    assert p == pytest.approx(sign_flip_floor(100))
    assert p_text(9 * p, raw=p, floor=sign_flip_floor(100)) == "≤ 0.00018"  # Holm's 9 x floor: a bound
    assert p_text(0.0123, raw=0.004, floor=sign_flip_floor(100)) == "0.012"
    assert p_text(0.5) == "0.5"
    assert p_text(0.5, relation=True) == "= 0.5"  # "Holm p = 0.5" ...
    assert p_text(9 * p, raw=p, floor=sign_flip_floor(100), relation=True) == "≤ 0.00018"  # ... "Holm p ≤ 0.00018"
