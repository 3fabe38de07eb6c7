"""Notebook 08's map-level views (helpers/experiments/seed_sweeps.py), checked against independent computations."""

import numpy as np
import pandas as pd
import pytest
from statsmodels.stats.multitest import multipletests

from helpers.comparison import RECORD
from helpers.experiments import seed_sweeps as ss

SETTINGS, SEEDS, N_MAPS = ("dissertation", "plain_sgd_sampled"), (1, 2), 8
SHIFT = {"gan": -0.12, "random": 0.03}  # mean solved-rate difference from standard; each map adds its own noise


def a2c_table(seed=0):
    """A hand-made A2C sweep table: two settings x two protocol seeds x eight maps x three arms, per-map
    differences from standard that differ from map to map (so the sign-flip p-values spread out)."""
    rng = np.random.default_rng(seed)
    rows = []
    for setting in SETTINGS:
        for k in SEEDS:
            for m in range(N_MAPS):
                base = rng.uniform(0.3, 0.7)
                solved = {"standard": base, **{a: base + s + rng.normal(0, 0.1) for a, s in SHIFT.items()}}
                for arm, rate in solved.items():
                    rows.append(
                        dict(
                            setting=setting,
                            seed=k,
                            map=m,
                            map_seed=100 * k + m,
                            arm=arm,
                            runs=10,
                            solved=rate,
                            episodes=500.0,
                            diverged=0,
                            env_steps=1,
                        )
                    )
    return pd.DataFrame(rows)


def exact_sign_flip_p(d):
    """Two-sided p of the exact sign-flip test of mean(d) = 0: the share of the 2^n sign patterns whose mean
    is at least as far from 0 as the observed one."""
    d = np.asarray(d, dtype=float)
    signs = 1.0 - 2.0 * ((np.arange(2 ** len(d))[:, None] >> np.arange(len(d))) & 1)  # row j: the bits of j
    means = np.abs(signs @ d) / len(d)
    return float(np.mean(means >= abs(d.mean()) * (1 - 1e-12)))


def test_a2c_effects_are_holm_adjusted_within_the_per_seed_rows_and_within_the_pooled_rows():
    table = a2c_table()
    effects = ss.a2c_effects(table, n_boot=99)
    wide = table.pivot_table(index=["setting", "seed", "map"], columns="arm", values="solved")
    per_seed = effects[effects.seed.astype(str) != "all"]
    pooled = effects[effects.seed.astype(str) == "all"]
    assert len(per_seed) == len(SETTINGS) * len(SEEDS) * len(SHIFT) and len(pooled) == len(SETTINGS) * len(SHIFT)
    for rows, family_size in ((per_seed, 8), (pooled, 4)):
        raw = []
        for _, r in rows.iterrows():
            part = wide.loc[r["setting"]] if r["seed"] == "all" else wide.loc[(r["setting"], r["seed"])]
            d = (part[r["arm"]] - part["standard"]).to_numpy()
            assert r.estimate == pytest.approx(d.mean())  # arm - standard, per map
            assert r["arm mean"] == pytest.approx(part[r["arm"]].mean()) and r["baseline mean"] == pytest.approx(
                part.standard.mean()
            )
            assert (r["arm higher"], r["baseline higher"]) == ((d > 0).sum(), (d < 0).sum())
            raw.append(exact_sign_flip_p(d))
        np.testing.assert_allclose(rows.p, raw, rtol=1e-9)
        np.testing.assert_allclose(rows["Holm p"], multipletests(raw, method="holm")[1], rtol=1e-9)
        assert rows["Holm p"].min() == pytest.approx(min(1.0, family_size * min(raw))) and rows.family.nunique() == 1
    # the hand-made case is one where the correction matters
    assert (effects["Holm p"] > 1.5 * effects.p).sum() >= 4 and (effects["Holm p"] < 0.05).any()
    assert list(effects.columns) == ["setting", "seed", *RECORD, "arm higher", "baseline higher"]
    assert (effects["runs per map"] == 10).all() and set(effects.family) == {"per protocol seed", "pooled over seeds"}


def test_the_per_map_table_counts_each_units_runs_per_map_and_arm_in_the_order_they_came():
    rng = np.random.default_rng(3)
    rows = [
        dict(
            setting=s,
            seed=k,
            map=m,
            map_seed=10 * k + m,
            arm=arm,
            rep=r,
            solved=bool(rng.random() < 0.4),
            episodes=int(rng.integers(1, 50)),
            diverged=bool(rng.random() < 0.3),
            stopped_at=int(rng.integers(1, 50)),
            env_steps=int(rng.integers(10, 99)),
        )
        for s in SETTINGS
        for k in SEEDS
        for arm in ("gan", "standard")
        for m in range(3)
        for r in range(4)
    ]
    runs = pd.DataFrame(rows)
    table = ss.a2c_per_map(runs)
    assert len(table) == len(SETTINGS) * len(SEEDS) * 3 * 2 and (table["runs"] == 4).all()
    assert list(table[["setting", "seed", "arm", "map"]].itertuples(index=False, name=None)) == list(
        dict.fromkeys(zip(runs["setting"], runs["seed"], runs["arm"], runs["map"]))
    )  # arm-major within a unit, as run
    for r in table.sample(6, random_state=0).itertuples():
        mine = [x for x in rows if (x["setting"], x["seed"], x["map"], x["arm"]) == (r.setting, r.seed, r.map, r.arm)]
        assert r.solved == pytest.approx(np.mean([x["solved"] for x in mine]))
        assert r.episodes == pytest.approx(np.mean([x["episodes"] for x in mine]))
        assert r.diverged == sum(x["diverged"] for x in mine) and r.env_steps == sum(x["env_steps"] for x in mine)
        assert r.map_seed == mine[0]["map_seed"]
