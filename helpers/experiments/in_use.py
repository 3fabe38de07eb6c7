"""Notebook 07's arms and map-level statistics: the trained policy generators put to use on the
A2C protocol's target maps (search in the latent space, warm starts, the tests of the discriminator
regulariser; its runs are :mod:`helpers.experiments.regulariser`'s).

Conventions, stated once:

* **Maps** are the A2C protocol's target maps (:func:`helpers.env.maps.target_maps`, the same seed
  as notebook 05). A map is the independent unit: searches (optimiser seeds) and runs on a map share it.
* **Outcome**: episodes to the first solving policy, censored at the cap (the search budget, or
  the A2C protocol's ``n_episodes``). An A2C run is solved at the first episode whose greedy walk
  reaches G, and stops there. Every censored run sits at the same cap, so the Kaplan-Meier
  restricted mean (:func:`helpers.stats.restricted_mean`) equals the mean of the censored
  episodes, and a map's restricted mean is the mean over its runs.
* **Comparisons** are records of :mod:`helpers.comparison` (:func:`records`): per pair of arms, the
  map-level test of the per-map restricted means (sign-flip over maps), the log-rank test over runs
  stratified by map, and interval-only descriptions (the ratio of restricted means, the shares of
  maps each arm is faster on, the solved-rate difference). Holm corrects within each named family.
"""

import numpy as np
import pandas as pd

from helpers import comparison as cmp, stats
from helpers.artifacts import require
from helpers.env.frozenlake import N_STATES
from helpers.paths import repo_path
from helpers.seeds import stream

# the cgan, cvae and supervised files are notebook 06's choice, read from models/conditional/in_use_<size>.csv
# (helpers.experiments.conditional.protocol.in_use_keys: the best trunk of each family on 06's validation maps,
# and the same-build baseline of the chosen cVAE as the supervised net)
MODEL_FILES = {
    "gan": ("models/policy_generator.keras", "notebooks/03_policy_gan.ipynb"),
    "cgan": ("models/conditional/{cgan}_{size}.keras", "notebooks/06_conditional_generators.ipynb"),
    "cvae": ("models/conditional/{cvae}_{size}.keras", "notebooks/06_conditional_generators.ipynb"),
    "supervised": ("models/conditional/{supervised}_{size}.keras", "notebooks/06_conditional_generators.ipynb"),
}
IN_USE_FILE = "models/conditional/in_use_{size}.csv"
GENERATORS = ("gan", "cgan", "cvae")
SPACE_LABELS = {
    "gan": "unconditional GAN z (notebook 03)",
    "cgan": "conditional GAN z (notebook 06)",
    "cvae": "conditional VAE z (notebook 06)",
    "raw": "raw policy (64 x 4 logits)",
}
STANDARD = "standard"  # the arm without a warm start (and without the regulariser)
WARM_LABELS = {
    STANDARD: "A2C (standard)",
    "cgan": "WS from the conditional GAN",
    "cvae": "WS from the conditional VAE",
    "latent": "WS from latent search (cVAE z), search charged",
    "supervised": "WS from the supervised net",
    "nearest": "WS from the nearest training task",
    "real": "WS from a real policy of the goal edge",
    "random": "WS from a random policy",
}
GENERATOR_ARMS = ("cgan", "cvae", "latent")
WRONG_MAP = "wrong-map D"  # the control: the conditional D given another target map's planes
# (helpers.experiments.regulariser.donor_maps)


def method_name(optimiser, space):
    return f"{optimiser} / {space}"


def load_models(input_dir, size):
    """{name: Keras model} of the three generators and the supervised net (``size``: notebook 06's
    training size); a missing file is an error naming the notebook that makes it."""
    from helpers.generators.gans import load_generator

    keys = in_use_keys(input_dir, size)
    out = {}
    for name, (file, producer) in MODEL_FILES.items():
        path = f"{input_dir}/{file.format(size=size, **keys)}"
        if not repo_path(path).exists():
            raise FileNotFoundError(
                f"missing artifact {path}: it is made by {producer} (run it with data_dir = {input_dir!r})"
            )
        out[name] = load_generator(require(path))
    return out


def in_use_keys(input_dir, size):
    """{role: model key} of notebook 06's in_use_<size>.csv under ``input_dir`` (cgan, cvae, supervised)."""
    from helpers.artifacts import load_csv

    table = load_csv(f"{input_dir}/{IN_USE_FILE.format(size=size)}")
    return dict(zip(table["role"], table["model"]))


def search_spaces(models, maps):
    """{space: search space}: the three generators' z (given the maps' task planes) and the raw policy logits."""
    from helpers.experiments.conditional.data import task_planes
    from helpers.learners.latent_search import GeneratorSpace, RawSpace

    tasks = task_planes(maps)
    return {**{g: GeneratorSpace(models[g], tasks) for g in GENERATORS}, "raw": RawSpace()}


# ----------------------------------------------------------------------------- map-level statistics
RESTRICTED_MEAN, SOLVED = "restricted mean episodes", "solved rate"  # the per-map outcomes (per_map)
HAZARD = "solving hazard"  # the log-rank record's outcome: its z > 0 when the arm solves sooner
RATIO = "restricted mean ratio, baseline / arm"
FEWER = "share of maps with fewer episodes"  # arm mean: the arm's share of the maps, baseline mean: the baseline's
INTERVAL = cmp.TESTS["none"][1]
DETECTED = ("higher", "lower")  # the verdicts of a test that detects a difference
TABLES = {  # the saved tables 07_tables.md shows, primary first -> (title, the outcomes shown of a table of records)
    "regulariser_confirmation": (
        "Primary: the regulariser's confirmation on fresh maps, against standard A2C",
        (RESTRICTED_MEAN, SOLVED, RATIO, HAZARD),
    ),
    "regulariser_tests": (
        "The regulariser on the target maps (lambda chosen on disjoint maps), against standard A2C",
        (RESTRICTED_MEAN, SOLVED, RATIO),
    ),
    "regulariser_map_tests": (
        "Map information: the conditional D given its own map, against given another map's planes",
        (RESTRICTED_MEAN, SOLVED),
    ),
    "regulariser_sweep": ("The lambda sweep on the choice maps (map-bootstrap 95% intervals)", ()),
    "search_summary": (
        "Search for a solving policy (episodes to the first solving policy, censored at the budget)",
        (),
    ),
    "search_comparisons": ("Search comparisons", (RESTRICTED_MEAN, RATIO)),
    "warm_summary": ("Warm starts in the A2C protocol (search episodes charged)", ()),
    "warm_tests": ("Warm-start tests, against standard A2C and against the supervised warm start", (RESTRICTED_MEAN,)),
    "goals": ("The declared goals of the generator warm starts", ()),
}
RECORD_TABLES = [name for name, (_, shown) in TABLES.items() if shown]


def summary(runs, cap, n_boot, seed, group="method"):
    """Per value of ``group``: runs, maps, solved rate and restricted mean episodes (map-bootstrap
    95% intervals), median episodes. ``runs`` has columns map, episodes, solved."""
    rows = {}
    for name, g in runs.groupby(group, sort=False):
        rate = stats.bootstrap(
            g.solved.to_numpy(float), np.mean, clusters=g["map"].to_numpy(), n_boot=n_boot, seed=seed
        )
        rmst = stats.restricted_mean(g.episodes, g.solved, cap)
        rm = stats.bootstrap(
            g.episodes.to_numpy(float), np.mean, clusters=g["map"].to_numpy(), n_boot=n_boot, seed=seed
        )
        rows[name] = {
            "runs": len(g),
            "maps": g["map"].nunique(),
            "solved rate": rate.estimate,
            "solved 95% CI": f"{rate.low:.2f}-{rate.high:.2f}",
            "restricted mean episodes": rmst,
            "restricted mean 95% CI": f"{rm.low:.0f}-{rm.high:.0f}",
            "median episodes": g.episodes.median(),
        }
    return pd.DataFrame(rows).T


def per_map(runs, by="arm"):
    """One row per (map, value of ``by``) of ``runs`` (columns map, episodes, solved): its runs, its
    restricted mean episodes (the mean of its runs' censored episodes) and its solved rate."""
    return (
        runs.groupby(["map", by], sort=False)
        .agg(runs=("episodes", "size"), **{RESTRICTED_MEAN: ("episodes", "mean"), SOLVED: ("solved", "mean")})
        .reset_index()
    )


def ratio_of_means(slow, fast, n_boot, seed):
    """Estimate of mean(slow) / mean(fast) over maps (paired per-map values), with a map-bootstrap
    interval: :func:`helpers.stats.bootstrap` resamples maps with both their values."""
    slow, fast = np.asarray(slow, float), np.asarray(fast, float)
    values = np.column_stack([slow, fast]).reshape(-1)  # per map: (slow, fast)
    clusters = np.repeat(np.arange(len(slow)), 2)

    def ratio(x, axis=-1):
        return np.mean(x[..., 0::2], axis=axis) / np.mean(x[..., 1::2], axis=axis)

    return stats.bootstrap(values, ratio, clusters=clusters, n_boot=n_boot, seed=seed)


def records(runs, arm, baseline, *, family, endpoint, n_boot, seed, by="arm", solved=False, **keys):
    """The records (:data:`helpers.comparison.RECORD`, ``keys`` first) of ``arm`` against ``baseline``
    (values of ``runs[by]``) on the maps both ran: the mean per-map difference of restricted means with
    the sign-flip test over maps (``family``, ``endpoint``); the log-rank test over runs stratified by map
    (family "<family> (log-rank)", estimate its z); described, not tested: the ratio of restricted means
    baseline / arm (the bootstrap keeps each map's pair), the shares of maps where each needs fewer
    episodes (estimate: the arm's minus the baseline's), with ``solved`` the per-map solved-rate
    difference. Beside a primary test, the others are secondary."""
    per = per_map(runs, by)
    options = dict(by=by, n_boot=n_boot, seed=seed, **keys)
    test = cmp.compare(per, arm, baseline, RESTRICTED_MEAN, family=family, endpoint=endpoint, **options)
    side = "secondary" if endpoint == "primary" else endpoint
    wide = per.pivot(index="map", columns=by, values=RESTRICTED_MEAN)[[arm, baseline]].dropna()
    pair = runs[runs[by].isin([arm, baseline]) & runs["map"].isin(wide.index)]
    lr = stats.stratified_logrank(pair.episodes, pair.solved, pair[by] == arm, pair["map"])
    ratio = ratio_of_means(wide[baseline], wide[arm], n_boot, seed)
    d = wide[arm] - wide[baseline]
    fewer = float((d < 0).mean()), float((d > 0).mean())

    def described(outcome, estimate, low=np.nan, high=np.nan, **fields):
        return {
            **test,
            "family": "",
            "endpoint": side,
            "outcome": outcome,
            "estimate": estimate,
            "low": low,
            "high": high,
            "test": INTERVAL,
            "p": np.nan,
            "p floor": np.nan,
            **fields,
        }

    out = [
        test,
        described(HAZARD, lr.statistic, family=f"{family} (log-rank)", test=cmp.LOGRANK, p=lr.pvalue),
        described(RATIO, *ratio),
        described(FEWER, fewer[0] - fewer[1], **{"arm mean": fewer[0], "baseline mean": fewer[1]}),
    ]
    if solved:
        out.append(cmp.compare(per, arm, baseline, SOLVED, family="", endpoint=side, test="none", **options))
    return out


def judged(recs):
    """Records as one table, Holm-adjusted within each family, with every record's verdict."""
    return cmp.holm(cmp.table(recs))


def record(table, outcome, **keys):
    """The one record of ``table`` of ``outcome`` with these values of its columns (arm, setting, ...)."""
    rows = table[(table.outcome == outcome) & np.logical_and.reduce([table[k] == v for k, v in keys.items()])]
    if len(rows) != 1:
        raise KeyError(f"{len(rows)} records of {outcome!r} with {keys}: the table holds one per test")
    return rows.iloc[0]


def rows(table, outcome, among=None):
    """The records of ``table`` of ``outcome`` (with a verdict ``among`` these, if given), in its order."""
    keep = (table.outcome == outcome) & (table.verdict.isin(among) if among is not None else True)
    return [r for _, r in table[keep].iterrows()]


def tables_markdown(saved):
    """(title, markdown table) of each table of :data:`TABLES` that exists (``saved(name)``: its path), in
    that order: records as ``markdown.record_markdown`` (of the outcomes named there), the others as saved."""
    from helpers.artifacts import load_csv
    from helpers.markdown import frame_markdown, record_markdown

    frames = {name: load_csv(saved(name)) for name in TABLES if saved(name).exists()}
    return [
        (
            TABLES[name][0],
            record_markdown(f, TABLES[name][1])
            if TABLES[name][1]
            else frame_markdown(f.set_index(f.columns[0]), ".4g"),
        )
        for name, f in frames.items()
    ]


def comparisons(runs, pairs, n_boot, seed, label="method", family="search", endpoint="secondary"):
    """:func:`records` of each (a, b) of ``pairs`` (values of ``runs[label]``), Holm within ``family``:
    ``pairs`` is the family."""
    return judged(
        [
            r
            for a, b in pairs
            for r in records(runs, a, b, family=family, endpoint=endpoint, n_boot=n_boot, seed=seed, by=label)
        ]
    )


def warm_tests(outcome, arms, against, n_boot, seed, endpoint="secondary"):
    """One Holm family, "warm starts against <against>": every arm of ``arms`` but ``against`` against it
    (:func:`records` on column ``arm``) under every setting of ``outcome`` ({setting: runs with the charged
    outcome, :func:`as_outcome`}); the column ``setting`` first."""
    return judged(
        [
            r
            for s, runs in outcome.items()
            for arm in arms
            if arm != against
            for r in records(
                runs,
                arm,
                against,
                family=f"warm starts against {against}",
                endpoint=endpoint,
                n_boot=n_boot,
                seed=seed,
                setting=s,
            )
        ]
    )


def regulariser_tests(
    evaluation, standard, n_boot, seed, family="regulariser", endpoint="exploratory", baseline=STANDARD
):
    """One Holm family: each (setting, discriminator) of ``evaluation`` (its runs at the chosen lambda)
    against the ``standard`` runs of the same setting (arm ``baseline``), on the maps both ran, with the
    per-map solved-rate difference (:func:`records`); the columns setting and lambda first."""
    return judged(
        [
            r
            for (s, d), g in evaluation.groupby(["setting", "discriminator"], sort=False)
            for r in records(
                pd.concat([g.assign(arm=d), standard[standard.setting == s].assign(arm=baseline)]),
                d,
                baseline,
                family=family,
                endpoint=endpoint,
                n_boot=n_boot,
                seed=seed,
                solved=True,
                setting=s,
                **{"lambda": g["lambda"].iloc[0]},
            )
        ]
    )


def map_information_tests(evaluation, n_boot, seed, own="conditional D", other=WRONG_MAP, endpoint="exploratory"):
    """One Holm family, "map information": under each setting, the conditional D given the run's own map
    (``own``) against the same D given another map's planes (``other``), same lambda, maps and run seeds,
    with the per-map solved-rate difference (:func:`records`); the column setting first."""
    recs = [
        r
        for s, g in evaluation.groupby("setting", sort=False)
        if {own, other} <= set(g.discriminator)
        for r in records(
            g.assign(arm=g.discriminator),
            own,
            other,
            family="map information",
            endpoint=endpoint,
            n_boot=n_boot,
            seed=seed,
            solved=True,
            setting=s,
        )
    ]
    if not recs:
        raise ValueError(
            f"no setting has runs of both {own!r} and {other!r}: run the wrong-map control beside the conditional D"
        )
    return judged(recs)


# ----------------------------------------------------------------------------- warm starts
def warm_policies(models, maps, goal_edges, train, reference, runs_per_arm, seed):
    """{arm: (n_maps, runs, 64) warm-start policies or None} for every arm but ``latent``.

    cgan, cvae: one sample (its own z, argmax head) per run; supervised and nearest: the same
    deterministic policy for every run of a map (the supervised net's argmax; the optimal policy of
    the nearest training task of notebook 06's set ``train``); real: a Q-learning policy of
    ``reference`` (tasks.npz) with the map's goal edge; random: uniform actions.
    """
    from helpers.experiments.a2c import protocol as ax
    from helpers.experiments.conditional.data import task_planes
    from helpers.experiments.conditional.metrics import nearest_neighbour_policies
    from helpers.generators import conditional as C

    tasks, n = task_planes(maps), len(maps)
    one = lambda p: np.repeat(np.asarray(p, np.int64)[:, :1], runs_per_arm, axis=1)  # noqa: E731
    return {
        STANDARD: None,
        "cgan": C.sample_policies(models["cgan"], tasks, runs_per_arm, stream(seed, "cGAN warm policies")).astype(
            np.int64
        ),
        "cvae": C.sample_policies(models["cvae"], tasks, runs_per_arm, stream(seed, "cVAE warm policies")).astype(
            np.int64
        ),
        "supervised": one(C.sample_policies(models["supervised"], tasks, 1, stream(seed, "supervised warm policy"))),
        "nearest": one(nearest_neighbour_policies(maps, train["maps"], train["policy"], 1)),
        "real": ax.real_policies(goal_edges, reference["policy"], reference["goal_edge"], runs_per_arm, seed),
        "random": ax.random_policies(n, runs_per_arm, seed),
    }


def latent_warm_policies(space, tables, runs_per_arm, settings):
    """(policies (n_maps, runs, 64), search episodes (n_maps, runs), search solved): CMA-ES in
    ``space`` with a small budget, optimiser seed = run index; the best policy found warm-starts run j."""
    from helpers.learners.latent_search import cma_search

    res = cma_search(space, tables, np.arange(tables.n_tasks), np.arange(runs_per_arm), settings)
    shape = (tables.n_tasks, runs_per_arm)
    return (
        res.best_policy.reshape(shape + (N_STATES,)),
        res.table.episodes.to_numpy().reshape(shape),
        res.table.solved.to_numpy().reshape(shape),
    )


def charge(frame, search_episodes, search_solved, arm, n_episodes):
    """Add the columns ``charged`` (search episodes charged to the run), ``episodes_total``
    (censored at ``n_episodes``), ``solved_total`` and ``search_solved`` to a protocol frame."""
    frame = frame.copy()
    frame["charged"] = 0
    frame["search_solved"] = False
    rows = frame.arm == arm
    frame.loc[rows, "charged"] = search_episodes[frame.loc[rows, "map"], frame.loc[rows, "rep"]]
    frame.loc[rows, "search_solved"] = search_solved[frame.loc[rows, "map"], frame.loc[rows, "rep"]]
    total = frame.episodes + frame.charged
    frame["solved_total"] = frame.solved & (total <= n_episodes)
    frame["episodes_total"] = np.where(frame.solved_total, total, n_episodes)
    return frame


def as_outcome(runs):
    """The warm-start runs with the charged outcome as ``episodes`` / ``solved`` (for the shared statistics)."""
    return runs.assign(episodes=runs.episodes_total, solved=runs.solved_total)


def goal_table(runs, vs_standard, vs_supervised, settings_names, solve_goal, speed_goal, p_goal, beat_p=0.05):
    """The four declared goals of each generator arm, from the warm-start runs and the two test tables
    (:func:`warm_tests`), each judged under every setting of ``settings_names`` (:func:`helpers.comparison.in_every`)."""
    out = []
    for arm in GENERATOR_ARMS:
        rate = {s: runs[(runs.setting == s) & (runs.arm == arm)].solved_total.mean() for s in settings_names}
        std = {s: record(vs_standard, RESTRICTED_MEAN, setting=s, arm=arm) for s in settings_names}
        sup = {s: record(vs_supervised, RESTRICTED_MEAN, setting=s, arm=arm) for s in settings_names}
        fold = {s: record(vs_standard, RATIO, setting=s, arm=arm).estimate for s in settings_names}
        beat = {s: record(vs_supervised, RATIO, setting=s, arm=arm).estimate for s in settings_names}
        label = WARM_LABELS[arm]
        out.append(
            dict(
                arm=label,
                goal=f"solved within the cap >= {solve_goal:.0%} of runs, every setting",
                measured="; ".join(f"{s} {rate[s]:.1%}" for s in settings_names),
                verdict=cmp.in_every(cmp.met(rate[s] >= solve_goal) for s in settings_names),
            )
        )
        out.append(
            dict(
                arm=label,
                goal=f"restricted mean <= 1/{speed_goal:g} of standard A2C's, every setting",
                measured="; ".join(f"{s} {1 / fold[s]:.2f} of standard" for s in settings_names),
                verdict=cmp.in_every(cmp.met(fold[s] >= speed_goal) for s in settings_names),
            )
        )
        out.append(
            dict(
                arm=label,
                goal=f"Holm map-level p < {p_goal:g} against standard, every setting",
                measured="; ".join(f"{s} p = {std[s]['Holm p']:.2g}" for s in settings_names),
                verdict=cmp.in_every(cmp.met(std[s]["Holm p"] < p_goal and fold[s] > 1) for s in settings_names),
            )
        )
        out.append(
            dict(
                arm=label,
                goal=f"beats the supervised warm start (lower restricted mean, Holm p < {beat_p:g}), every setting",
                measured="; ".join(
                    f"{s} {sup[s]['arm mean']:.0f} vs {sup[s]['baseline mean']:.0f}, p = {sup[s]['Holm p']:.2g}"
                    for s in settings_names
                ),
                verdict=cmp.in_every(cmp.met(beat[s] > 1 and sup[s]["Holm p"] < beat_p) for s in settings_names),
            )
        )
    return pd.DataFrame(out)


def uptake(runs, warm_start, by=("setting", "arm")):
    """The mechanism of a warm start, per value of ``by``, over the runs whose warm policy alone
    solves the map: how many the learner solves within the warm-start episodes and within the cap,
    how many end with one action everywhere, how many diverge."""
    sub = runs[runs.warm_policy_solves]
    return sub.groupby(list(by), sort=False).agg(
        runs=("solved", "size"),
        solved_during_warm_start=("episodes", lambda e: float(np.mean((e <= warm_start) & sub.loc[e.index, "solved"]))),
        solved_within_cap=("solved", "mean"),
        one_action_everywhere=("distinct_actions", lambda d: float((d == 1).mean())),
        diverged=("diverged", "mean"),
    )
