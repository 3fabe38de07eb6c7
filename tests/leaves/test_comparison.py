"""The one comparison record: known answers for the difference, its test, Holm and the verdict."""

import numpy as np
import pandas as pd
import pytest

from helpers import comparison as cmp
from helpers.markdown import claim, interval_claim, record_markdown, subject


def per_map(values):
    """A per-map table from {arm: per-map values}."""
    return pd.DataFrame([{"map": m, "arm": arm, "solved": v} for arm, vs in values.items() for m, v in enumerate(vs)])


def test_difference_test_and_floor_are_the_hand_computed_ones():
    r = cmp.compare(per_map({"a": [1, 2, 3, 4], "b": [0, 0, 0, 0]}), "a", "b", "solved", family="f", n_boot=999)
    assert (r["estimate"], r["arm mean"], r["baseline mean"], r["maps"]) == (2.5, 2.5, 0.0, 4)
    # 16 sign patterns, only all-plus and all-minus reach |mean| 2.5: exact p 2/16, the floor for 4 maps
    assert r["p"] == pytest.approx(0.125) and r["p floor"] == 0.125
    assert list(r) == cmp.RECORD


def test_the_interval_of_a_paired_record_recovers_a_known_shift():
    rng = np.random.default_rng(4)
    y = rng.normal(size=80)
    x = y + 0.3 + rng.normal(0, 0.5, size=80)
    r = cmp.paired(x, y, outcome="o", arm="a", baseline="b", family="", n_boot=3000, test="none")
    assert r["estimate"] == pytest.approx((x - y).mean())
    assert 0 < r["low"] < 0.3 < r["high"]
    same = cmp.paired(y + 2.0, y, outcome="o", arm="a", baseline="b", family="", n_boot=200, test="none")
    assert same["estimate"] == same["low"] == same["high"] == pytest.approx(2.0)


def test_swapping_arm_and_baseline_flips_the_sign_and_the_interval():
    maps = per_map({"a": [0.1, 0.5, 0.9, 0.4, 0.7], "b": [0.0, 0.6, 0.2, 0.1, 0.3]})
    ab, ba = (cmp.compare(maps, x, y, "solved", family="f", n_boot=999) for x, y in (("a", "b"), ("b", "a")))
    assert ab["estimate"] == pytest.approx(0.28) and ba["estimate"] == pytest.approx(-0.28)
    assert ab["low"] == pytest.approx(-ba["high"]) and ab["high"] == pytest.approx(-ba["low"]) and ab["p"] == ba["p"]


def test_maps_missing_the_outcome_in_either_arm_are_left_out():
    r = cmp.compare(
        per_map({"a": [1.0, np.nan, 3.0, 0.0], "b": [0.0, 1.0, np.nan, 1.0]}), "a", "b", "solved", family="f", n_boot=99
    )
    assert r["maps"] == 2 and r["estimate"] == 0.0


def test_holm_adjusts_within_each_family_over_all_its_rows():
    rows = [dict(r, p=p) for r, p in zip([{"setting": s, **base} for s in "xyz" for base in [{}]], (0.01, 0.04, 0.03))]
    frame = cmp.table([{**r, **{k: v for k, v in template.items() if k not in r}} for r in rows])
    out = cmp.holm(frame)
    assert out["Holm p"].tolist() == pytest.approx([0.03, 0.06, 0.06])
    # a family split in two (Holm per row group, not over the whole family) gives other numbers
    split = cmp.holm(frame.assign(family=["f", "f", "g"]))
    assert split["Holm p"].tolist() == pytest.approx([0.02, 0.04, 0.03])


template = {
    "family": "f",
    "endpoint": "primary",
    "outcome": "solved",
    "arm": "a",
    "baseline": "b",
    "maps": 10,
    "runs per map": 1,
    "arm mean": 0.5,
    "baseline mean": 0.4,
    "estimate": 0.1,
    "low": 0.05,
    "high": 0.15,
    "test": "sign-flip over maps",
    "p": 0.01,
    "p floor": 2e-5,
    "Holm p": np.nan,
    "verdict": "",
}


def test_a_family_that_holds_one_test_twice_is_refused_and_rows_outside_families_keep_their_p():
    with pytest.raises(ValueError, match="twice"):
        cmp.holm(cmp.table([template, template]))
    out = cmp.holm(cmp.table([{**template, "family": ""}, {**template, "arm": "c"}]))
    assert np.isnan(out["Holm p"].iloc[0]) and out["Holm p"].iloc[1] == 0.01
    assert out.verdict.tolist() == ["higher", "higher"]  # the unadjusted p decides outside a family


@pytest.mark.parametrize(
    "low, high, p, margin, word",
    [
        (0.1, 0.3, 0.01, 0.0, "higher"),
        (-0.3, -0.1, 0.01, 0.0, "lower"),
        (0.1, 0.3, 0.06, 0.0, "undetected"),
        (-0.1, 0.3, 0.01, 0.0, "undetected"),
        (0.0, 0.0, 1.0, 0.0, "identical"),
        (0.1, 0.3, np.nan, 0.0, "untested"),
        (0.005, 0.03, 0.001, 0.01, "undetected"),
        (0.011, 0.03, 0.001, 0.01, "higher"),
        (0.1, 0.3, 0.05, 0.0, "undetected"),
    ],
)
def test_verdict_known_answers(low, high, p, margin, word):
    assert cmp.verdict(low, high, p, margin=margin) == word


def test_level_verdict_known_answers():
    assert [cmp.level_verdict(lo, hi, 0.999) for lo, hi in ((0.9991, 0.9998), (0.9984, 0.9998), (0.9, 0.998))] == [
        "met",
        "undecided",
        "not met",
    ]
    assert cmp.level_verdict(0.999, 0.9998, 0.999) == "met"


def test_bad_endpoint_and_test_are_one_line_errors():
    maps = per_map({"a": [1, 2], "b": [0, 0]})
    with pytest.raises(ValueError, match="endpoint 'main'"):
        cmp.compare(maps, "a", "b", "solved", family="f", endpoint="main")
    with pytest.raises(ValueError, match="test 't'"):
        cmp.compare(maps, "a", "b", "solved", family="f", test="t")
    with pytest.raises(KeyError, match="no per-map rows of \\['c'\\]"):
        cmp.compare(maps, "c", "b", "solved", family="f")


def test_claim_renders_every_field_in_order():
    row = cmp.holm(cmp.table([{**template, "p": 2e-5, "estimate": 0.034, "low": 0.011, "high": 0.056}])).iloc[0]
    assert claim(row, scale=100, unit=" points") == (
        "solved, a against b (50% against 40%): +3.4 points [+1.1, +5.6] on 10 maps (primary, sign-flip over "
        "maps, Holm p ≤ 2e-05): a higher."
    )
    wide = cmp.holm(cmp.table([{**template, "p": 0.4, "estimate": -0.004, "low": -0.012, "high": 0.004}])).iloc[0]
    assert claim(wide, what="FCN", scale=100, unit=" points").endswith(
        "-0.4 points [-1.2, +0.4] on 10 maps (primary, sign-flip over maps, Holm p = 0.4): "
        "no difference beyond ±1.2 points detectable on 10 maps."
    )


def test_an_interval_only_record_has_no_p_is_untested_and_is_refused_in_a_family():
    r = cmp.compare(
        per_map({"a": [1, 2, 3, 4], "b": [0, 0, 0, 0]}), "a", "b", "solved", family="", test="none", n_boot=999
    )
    assert r["estimate"] == 2.5 and 1 <= r["low"] < 2.5 < r["high"] and np.isnan(r["p"]) and np.isnan(r["p floor"])
    out = cmp.holm(cmp.table([r]))
    assert np.isnan(out["Holm p"].iloc[0]) and out.verdict.iloc[0] == "untested"
    with pytest.raises(ValueError, match="NaN"):
        cmp.holm(cmp.table([{**r, "family": "f"}]))


def test_interval_claim_renders_the_level_against_a_target():
    ratio = {
        **template,
        "endpoint": "secondary",
        "estimate": 2.08,
        "low": 1.85,
        "high": 2.4,
        "arm mean": 413.0,
        "baseline mean": 861.0,
        "p": np.nan,
    }
    assert interval_claim(ratio, sign=False, target=3) == (
        "solved, a against b (413 against 861): 2.08 [1.85, 2.4] on 10 maps (secondary, no test): "
        "target 3 or more: not met."
    )
    assert interval_claim({**ratio, "low": 3.0}, sign=False, target=3).endswith("target 3 or more: met.")
    assert interval_claim({**ratio, "low": 2.5, "high": 3.5}, sign=False, target=3).endswith(
        "target 3 or more: undecided."
    )
    rate = {**template, "estimate": 0.31, "low": 0.25, "high": 0.37, "arm mean": 0.398, "baseline mean": 0.088}
    assert interval_claim(rate, what="solved", scale=100, unit=" points") == (
        "solved (39.8% against 8.8%): +31 points [+25, +37] on 10 maps (primary, no test): a higher (interval only)."
    )


def test_subject_names_the_group_keys_and_record_markdown_leaves_what_a_record_has_not_empty():
    rows = cmp.table(
        [
            {**template, "setting": "s", "lambda": 0.001},
            {**template, "setting": "s", "lambda": 0.001, "outcome": "hazard", "low": np.nan, "high": np.nan},
        ]
    )
    assert subject(rows.iloc[0]) == "Solved (setting s, lambda 0.001), a against b"
    assert subject(pd.Series(template)) == "Solved, a against b"
    table = record_markdown(rows, ["hazard"]).splitlines()
    assert (
        table[0]
        == (
            "| | setting | lambda | arm | baseline | arm mean | baseline mean | estimate | low | high | p | Holm p "
            "| verdict |"
        )
        and len(table) == 3
    )
    assert table[2] == "| hazard | s | 0.001 | a | b | 0.5 | 0.4 | 0.1 |  |  | 0.01 |  |  |"


def test_a_reshaped_table_keeps_its_numbers_and_its_chain_back_to_the_run(tmp_path):
    import nbformat
    from nbformat.v4 import new_notebook

    from helpers.artifacts import digest
    from helpers.run import reshape as rs

    results = tmp_path / "results"
    results.mkdir()
    csv = results / "05_tests.csv"
    pd.DataFrame({"difference": [0.1, -0.2], "95% CI low": [0.05, -0.3], "x": ["a", "b"]}).to_csv(csv, index=False)
    ran = digest(csv)
    nb = new_notebook(metadata={"pipeline": {"outputs": {str(csv): ran}}})
    nbformat.write(nb, str(results / "05_a2c_warm_start.ipynb"))
    out = rs.reshape("05_a2c_warm_start.ipynb", csv, {"difference": "estimate"}, "one schema", results=results)
    rs.reshape(
        "05_a2c_warm_start.ipynb",
        csv,
        {"95% CI low": "low"},
        "one schema",
        results=results,
        transform=lambda f: f.assign(verdict=["higher", "lower"]),
    )
    entry = rs.ledger(results)[str(csv)]
    assert entry["recorded"] == ran and entry["renamed"] == {"difference": "estimate", "95% CI low": "low"}
    assert list(pd.read_csv(csv).columns) == ["estimate", "low", "x", "verdict"] and out.estimate.tolist() == [
        0.1,
        -0.2,
    ]
    assert rs.followed(ran, str(csv), rs.ledger(results)) and not rs.followed("0" * 64, str(csv), rs.ledger(results))
    csv.write_text(csv.read_text().replace("0.1", "0.2"))  # changed after the reshape: the chain is broken
    assert not rs.followed(ran, str(csv), rs.ledger(results))
    with pytest.raises(ValueError, match="restore it from git"):
        rs.reshape("05_a2c_warm_start.ipynb", csv, {}, "again", results=results)


def test_tally_counts_verdicts_and_record_table_shows_each_row_with_its_interval_and_p():
    from helpers.markdown import record_table, tally

    rows = cmp.holm(
        cmp.table(
            [
                {**template, "arm": a, "p": p, "low": lo, "high": hi}
                for a, p, lo, hi in (("x", 1e-5, 0.05, 0.15), ("y", 0.5, -0.1, 0.2), ("z", 0.01, -0.3, -0.1))
            ]
        )
    )
    assert tally(rows) == "1 higher, 1 undetected, 1 lower" and tally(rows.iloc[:0]) == "no comparison"
    lines = record_table(rows, ["arm", "baseline"], scale=100).splitlines()
    assert lines[0] == "| | baseline | difference [95% interval] | maps | (Holm) p | verdict |"
    assert lines[2] == "| x | b | +10 [+5, +15] | 10 | ≤ 3e-05 | higher |"  # Holm's 3 x 1e-5, at the floor 2e-5
    assert lines[3] == "| y | b | +10 [-10, +20] | 10 | 0.5 | undetected |"


def test_an_interval_without_a_test_is_in_no_family_untested_and_says_where_its_interval_lies():
    from helpers.markdown import interval_claim

    maps = per_map({"a": [1.0, 2.0, 3.0, 5.0], "b": [0.0, 0.0, 0.0, 0.0]})
    r = cmp.compare(maps, "a", "b", "solved", family="", test="none", statistic=np.median, n_boot=999)
    assert r["estimate"] == 2.5 and np.isnan(r["p"]) and np.isnan(r["p floor"]) and r["test"] == "none (interval only)"
    row = cmp.holm(cmp.table([r])).iloc[0]
    assert row.verdict == "untested" and np.isnan(row["Holm p"])
    assert interval_claim(row, digits=".2g") == (
        f"solved, a against b (2.8 against 0): +2.5 [{row.low:+.2g}, {row.high:+.2g}] on 4 maps (secondary, no test): "
        "a higher (interval only)."
    )
    wide = {**template, "estimate": -0.004, "low": -0.012, "high": 0.004, "arm mean": np.nan}
    assert interval_claim(wide, scale=100, digits=".2g", unit=" points").endswith(
        "-0.4 points [-1.2, +0.4] on 10 maps (primary, no test): no difference beyond ±1.2 points detectable on 10 maps."
    )
    assert interval_claim({**wide, "low": -0.02, "high": -0.01}).endswith(": a lower (interval only).")
    with pytest.raises(ValueError, match="NaN"):  # a test without a p cannot be in a Holm family
        cmp.holm(cmp.table([{**r, "family": "f"}, {**r, "family": "f", "arm": "c"}]))


@pytest.mark.parametrize(
    "z, p, word", [(3.0, 0.001, "higher"), (-3.0, 0.001, "lower"), (3.0, 0.2, "undetected"), (0.0, 1.0, "identical")]
)
def test_a_record_without_an_interval_takes_its_direction_from_its_estimate(z, p, word):
    row = {**template, "test": cmp.LOGRANK, "estimate": z, "low": np.nan, "high": np.nan, "p": p, "p floor": np.nan}
    assert cmp.holm(cmp.table([row])).verdict.iloc[0] == word
