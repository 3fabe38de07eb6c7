"""Notebook 09: the warm-start channels on notebook 05's protocol.

* **Sources** (:func:`warm_sources`): per target map and run, a warm policy (64 actions) from the
  cVAE and the cGAN of notebook 06 (one sample per run), the supervised network (its argmax) and
  the nearest training task of notebook 06 (the optimal policy of the training map closest by
  Hamming distance over the hole, S and G planes; the same for every run of a map), a real policy
  of the same goal edge and notebook 03's unconditional GAN (both as notebook 05 draws them), a
  random policy, and the oracle (a BFS-optimal policy of the target map: the ceiling).
* **Channels** (:data:`CHANNELS`, :func:`channel_changes`): each channel's changes to a named
  A2C setting, given its weights. ``prior_resample`` is the prior toward a pool of generator
  samples (:func:`sample_pools`, one z each), moving to the next sample when the learner's greedy
  walk stops coming closer to G (``A2CSettings.resample_patience``).
* **Weights chosen blind to the target maps** (:func:`chosen_weights`): on maps disjoint from the
  target maps, the weight with the lowest restricted mean episodes-to-solve (ties to the smaller
  weight), per setting and channel; prior_resample keeps the plain prior's chosen beta and only its
  patience is swept (:func:`resample_grid`).
* **Tests** (:func:`channel_tests`, :func:`tests_on_map_sets`): records of ``helpers.comparison`` (paired
  per-map difference, map-bootstrap CI, sign-flip test over maps), Holm within each named family.
* **Endpoint**: a run is solved at the first episode after which the learner's greedy walk from S reaches G
  within ``max_eval_steps`` moves, and the run stops there.
* **Learning** (:func:`learning_tests`): each arm against its warm policy followed alone (no learning), and
  on the runs whose warm policy fails alone, the share the learner rescues against a baseline's same runs.
* **Uptake** (:func:`uptake_curves`, :func:`kept`): the recorded KL(pi_warm || pi_theta) over
  episodes, and the share of runs whose warm policy solves alone that the learner solves.
* **Goals** (:data:`GOALS`, :func:`helpers.comparison.in_every`, :func:`speed_goal`, :func:`generation_goal`): the declared
  thresholds and the rule that a goal is met only when it is met in every setting.
"""

import numpy as np
import pandas as pd

from helpers import comparison as cmp, stats
from helpers.experiments.a2c import analysis as an
from helpers.seeds import stream

SOURCES = ("cvae", "cgan", "supervised", "nearest", "real", "gan", "random", "oracle")
CHANNELS = ("behaviour", "behaviour_vtrace", "initialisation", "prior", "prior_decay", "prior_resample")
RESAMPLED_SOURCES = ("cvae", "cgan")  # the sources with a latent to draw again (prior_resample)
SIBLING = "sibling"  # the source: another supervised net of notebook 06 than the one in use (sibling_supervised)
WARM_ALONE = "its warm policy alone"  # the arm of no learning: the run's warm policy followed from S (0 episodes)
RESCUED = "solved rate where the warm policy fails alone"  # the outcome of learning_tests that measures learning
KEPT_ALONE = "solved rate where the warm policy solves alone"
DECIDING = "second confirmation"  # the confirmation that decides the goal of generation against the supervised net
MIRRORED = "mirrored selection"  # its control: fresh maps where the cVAE's first sample fails alone
CONFIRMATION, CONTROLS, TARGET = "confirmation", "selection controls", "target maps"  # families; the target maps' label
TITLES = {
    "learning": "What the learner adds to its warm policy (learning_table, from the runs tables)",
    "decay": "The decayed prior: runs that play past its decay length (decay_reached, from the runs table)",
}


def nearest_distances(maps, train_maps):
    """(n_maps,) Hamming distance over the hole, S and G planes (3 x 64 cells) from each map to its
    nearest training map (the distance behind metrics.nearest_neighbour_policies)."""
    from helpers.experiments.conditional.data import task_planes

    a, b = task_planes(maps).astype(np.int64), task_planes(train_maps).astype(np.int64)
    return (a.sum(axis=1, keepdims=True) + b.sum(axis=1)[None] - 2 * (a @ b.T)).min(axis=1)


def warm_sources(models, generator, maps, goal_edges, train, reference, runs_per_arm, seed, sources=SOURCES):
    """{source: (n_maps, runs_per_arm, 64) int64 warm policies} for each of ``sources``.

    models: notebook 07's :func:`helpers.experiments.in_use.load_models` (cgan, cvae, supervised);
    generator: notebook 03's unconditional GAN; train: notebook 06's training set (maps, policy);
    reference: tasks.npz (policy, goal_edge) of notebook 01. cVAE, cGAN, supervised, nearest, real
    and random are drawn as notebook 07 draws them, gan as notebook 05, oracle as optimal_policies."""
    from helpers.experiments.a2c import protocol as ax
    from helpers.experiments.conditional.data import optimal_policies
    from helpers.experiments.in_use import warm_policies

    unknown = sorted(set(sources) - set(SOURCES))
    if unknown:
        raise ValueError(f"unknown warm-policy sources {unknown}: choose among {list(SOURCES)}")
    out = {
        k: v
        for k, v in warm_policies(models, maps, goal_edges, train, reference, runs_per_arm, seed).items()
        if v is not None
    }
    out["gan"] = ax.gan_policies(generator, len(maps), runs_per_arm, seed)
    out["oracle"] = np.repeat(
        optimal_policies(maps, stream(seed, "oracle policies")).astype(np.int64)[:, None], runs_per_arm, axis=1
    )
    return {s: np.asarray(out[s], np.int64) for s in sources}


def channel_changes(channel, weights):
    """The changes of ``channel`` to a named A2C setting; ``weights``: rho_bar, c_bar, distil_steps,
    distil_lr, beta (prior), decay_beta and decay_episodes (prior_decay), resample_beta and patience
    (prior_resample), prior_every."""
    w = weights
    return {
        "behaviour": dict(),
        "behaviour_vtrace": dict(offpolicy=True, rho_bar=w["rho_bar"], c_bar=w["c_bar"]),
        "initialisation": dict(warm_start=0, distil_steps=w["distil_steps"], distil_lr=w["distil_lr"]),
        "prior": dict(warm_start=0, prior_beta=w["beta"], prior_every=w["prior_every"]),
        "prior_decay": dict(
            warm_start=0, prior_beta=w["decay_beta"], prior_episodes=w["decay_episodes"], prior_every=w["prior_every"]
        ),
        "prior_resample": dict(
            warm_start=0, prior_beta=w["resample_beta"], resample_patience=w["patience"], prior_every=w["prior_every"]
        ),
    }[channel]


def sample_pools(model, maps, first, pool_size, seed):
    """(n_maps, runs, pool_size, 64) int64: per run, its warm policy ``first`` (n_maps, runs, 64) and
    pool_size - 1 further samples of the conditional generator ``model`` on the run's map (own z each,
    argmax head), the pool that prior_resample moves through."""
    from helpers.experiments.conditional.data import task_planes
    from helpers.generators import conditional as C

    n, runs, _ = first.shape
    more = C.sample_policies(model, task_planes(maps), runs * (pool_size - 1), seed).astype(np.int64)
    return np.concatenate([first[:, :, None], more.reshape(n, runs, pool_size - 1, -1)], axis=2)


def sweep_grid(betas, decay_episodes, lambdas):
    """The weights tried on the sweep maps: rows (channel, beta, decay_episodes, lambda, patience, changes)."""
    rows = [("prior", b, 0, 0.0, 0, dict(warm_start=0, prior_beta=b)) for b in betas]
    rows += [
        ("prior_decay", b, e, 0.0, 0, dict(warm_start=0, prior_beta=b, prior_episodes=e))
        for e in decay_episodes
        for b in betas
    ]
    rows += [("discriminator prior", 0.0, 0, lam, 0, dict(warm_start=0, disc_lambda=lam)) for lam in lambdas]
    return pd.DataFrame(rows, columns=["channel", "beta", "decay_episodes", "lambda", "patience", "changes"])


def resample_grid(beta, patiences):
    """The prior_resample rows of the sweep, at the plain prior's chosen ``beta`` (so that resampling and the
    plain prior differ only after a move): one row per patience, the columns of :func:`sweep_grid`."""
    rows = [
        ("prior_resample", beta, 0, 0.0, k, dict(warm_start=0, prior_beta=beta, resample_patience=k)) for k in patiences
    ]
    return pd.DataFrame(rows, columns=["channel", "beta", "decay_episodes", "lambda", "patience", "changes"])


def chosen_weights(sweep, cap):
    """(chosen, table): per (setting, channel) of the sweep runs (columns setting, channel, beta,
    decay_episodes, lambda, patience, episodes, solved), the weights with the lowest restricted mean
    episodes-to-solve (ties to the smaller weight: lambda, then beta, then decay_episodes, then patience)."""
    keys = ["setting", "channel", "beta", "decay_episodes", "lambda", "patience"]
    table = (
        sweep.groupby(keys, sort=False)
        .apply(
            lambda g: pd.Series(
                {
                    "runs": len(g),
                    "maps": g["map"].nunique(),
                    "solved rate": g.solved.mean(),
                    "diverged": g.diverged.mean(),
                    "restricted mean episodes": stats.restricted_mean(g.episodes, g.solved, cap),
                }
            ),
            include_groups=False,
        )
        .reset_index()
    )
    order = table.sort_values(
        ["restricted mean episodes", "lambda", "beta", "decay_episodes", "patience"], kind="stable"
    )
    chosen = order.groupby(["setting", "channel"], sort=False).first().reset_index()
    table["chosen"] = table.set_index(keys).index.isin(chosen.set_index(keys).index)
    return chosen, table


def saved_tables(results_dir):
    """{name: frame} of the tables notebook 09 saved (09_<name>.csv in ``results_dir``); a comparison table's family ""
    (in no family) as it was written, not the NaN a CSV reads back."""
    from helpers.artifacts import OUTPUTS, load_csv
    from helpers.paths import repo_path

    out = {}
    for _, name in OUTPUTS["09_warm_start_channels.ipynb"]:
        frame = load_csv(repo_path(results_dir) / name, allow_empty=True)
        out[name[3 : -len(".csv")]] = (
            frame.assign(family=frame.family.astype(object).fillna("")) if "family" in frame else frame
        )
    return out


def chosen_channel_weights(chosen, setting, **fixed):
    """The ``weights`` of :func:`channel_changes` in ``setting``: ``fixed`` (rho_bar, c_bar, distil_steps,
    distil_lr, prior_every) and, from ``chosen`` (:func:`chosen_weights`), each prior channel its own weights."""
    pick = chosen.set_index(["setting", "channel"]).loc[setting]
    return dict(
        fixed,
        beta=pick.loc["prior", "beta"],
        decay_beta=pick.loc["prior_decay", "beta"],
        decay_episodes=int(pick.loc["prior_decay", "decay_episodes"]),
        resample_beta=pick.loc["prior_resample", "beta"],
        patience=int(pick.loc["prior_resample", "patience"]),
    )


def _in_family(record, family):
    """``record`` in ``family``, or in none ("") when every per-map difference is zero: no test at all."""
    return {**record, "family": "" if record["low"] == record["high"] == 0 else family}


def channel_tests(runs, cap, outcomes, primary, n_boot, seed):
    """Per setting, every arm against standard A2C (analysis.AGAINST), for each outcome key of ``outcomes``: the
    record of helpers.comparison (the mean over the maps both ran of the per-map difference, arm minus standard,
    its map-bootstrap 95% interval, a sign-flip test over maps), keyed by setting, channel and source.
    ``primary``: the declared endpoints, a set of (setting, arm, outcome key), family "primary" whatever their
    data; every other test is secondary, or in no family when every per-map difference is zero; Holm within each."""
    records = []
    for setting, sub in runs.groupby("setting", sort=False):
        per = an.per_map(sub, cap)
        for arm in [a for a in sub.arm.unique() if a != an.AGAINST]:
            first = sub[sub.arm == arm].iloc[0]
            for key in outcomes:
                declared = (setting, arm, key) in primary
                family = "primary" if declared else "secondary"
                r = cmp.compare(
                    per,
                    arm,
                    an.AGAINST,
                    an.OUTCOMES[key],
                    family=family,
                    endpoint=family,
                    n_boot=n_boot,
                    seed=seed,
                    setting=setting,
                    channel=first.channel,
                    source=first.source,
                )
                records.append(r if declared else _in_family(r, family))
    return cmp.holm(cmp.table(records))


def uptake_curves(kl, runs, every):
    """Long table (setting, channel, source, arm, episode, mean KL, median KL, running): per arm, over
    its runs, the recorded KL(pi_warm || pi_theta) before episodes 0, every, 2 every, ... (``kl``: (runs,
    records) in the row order of ``runs``); a run that has stopped keeps its last recorded value (what
    it ended with), ``running`` is the share of runs not yet stopped."""
    kl = pd.DataFrame(kl).ffill(axis=1).to_numpy()
    episodes = np.arange(kl.shape[1]) * every
    frames = []
    for (setting, arm), idx in runs.groupby(["setting", "arm"], sort=False).indices.items():
        vals, first = kl[idx], runs.iloc[idx[0]]
        if np.isnan(vals).all():
            continue
        frames.append(
            pd.DataFrame(
                {
                    "setting": setting,
                    "channel": first.channel,
                    "source": first.source,
                    "arm": arm,
                    "episode": episodes,
                    "mean KL": np.nanmean(vals, axis=0),
                    "median KL": np.nanmedian(vals, axis=0),
                    "running": (runs.stopped_at.to_numpy()[idx][:, None] > episodes).mean(axis=0),
                }
            )
        )
    return pd.concat(frames, ignore_index=True)


def kept(runs):
    """Per setting and arm, over the runs whose warm policy solves the map alone: how many there are,
    the share the learner solves within the cap (its greedy policy solves when the run stops), the
    share that diverged, and the median over those runs of the KL toward the warm policy when the run
    stopped (column ``kl_end``: the uptake of every run, however early it stops)."""
    sub = runs[runs.warm_policy_solves.astype(bool) & runs.source.ne("-")]
    return (
        sub.groupby(["setting", "channel", "source", "arm"], sort=False)
        .agg(
            runs=("solved", "size"),
            learner_solves=("solved", "mean"),
            diverged=("diverged", "mean"),
            median_kl_at_stop=("kl_end", "median"),
        )
        .reset_index()
    )


def solves_alone(policies, maps, max_steps):
    """(n_maps, reps) bool: warm policy (i, j), followed from S on map i, enters G within ``max_steps`` moves."""
    from helpers.env.frozenlake import tables_from_maps
    from helpers.env.policies import reaches_goal

    n, reps, _ = policies.shape
    return reaches_goal(
        policies.reshape(n * reps, -1), tables_from_maps(np.repeat(maps, reps, axis=0)), max_steps
    ).reshape(n, reps)


def tests_on_map_sets(runs, sets, outcomes, cap, n_boot, seed, family, endpoint="secondary"):
    """Per (label, maps, a, b) of ``sets`` and setting, arm ``a`` against arm ``b`` on those of the maps ``maps`` that
    both ran, with the reps both ran: per outcome key, the record of the per-map difference (a minus b), its
    map-bootstrap 95% interval and a sign-flip test over maps (none on fewer than two maps), keyed by setting and
    ``maps of`` (the label); Holm over all the table's rows: one ``family``."""
    records = []
    for label, maps, a, b in sets:
        for setting, sub in runs[runs["map"].isin(maps) & runs.arm.isin([a, b])].groupby("setting", sort=False):
            per = an.per_map(sub[sub.rep <= sub.groupby("arm").rep.max().min()], cap)
            if (per.groupby("map").arm.nunique() == 2).sum() >= 2:
                records += [
                    _in_family(
                        cmp.compare(
                            per,
                            a,
                            b,
                            an.OUTCOMES[k],
                            family=family,
                            endpoint=endpoint,
                            n_boot=n_boot,
                            seed=seed,
                            setting=setting,
                            **{"maps of": label},
                        ),
                        family,
                    )
                    for k in outcomes
                ]
    return cmp.holm(cmp.table(records)) if records else pd.DataFrame(columns=["setting", "maps of", *cmp.RECORD])


def mean_of_shares(d, axis=-1):
    """The mean of per-map differences of shares (a statistic of helpers.comparison.paired), at 1e-12: shares equal on
    average give 0, not the 1e-16 their float differences sum to."""
    return np.round(np.mean(d, axis=axis), 12)


def learning_tests(runs, arms, baseline, n_boot, seed, by=("setting",), family="learning"):
    """What the learner adds to its warm policy (exploratory, one ``family``, Holm over all rows), per group
    ``by`` and arm of ``arms``: its solved rate against its warm policy followed alone (WARM_ALONE: no learning, no
    episode, solved iff the policy's walk from S reaches G), on every map it ran; and, among its runs whose warm
    policy fails (then solves) alone, its solved rate against the runs of ``baseline`` with the same seeds (map,
    rep), on the maps that hold such a run (none on fewer than two)."""
    records = []
    for group, sub in runs.groupby(list(by), sort=False):
        keys = dict(zip(by, group))
        other = sub[sub.arm == baseline][["map", "rep"]].assign(other=sub.solved[sub.arm == baseline].astype(float))
        for arm in [a for a in arms if (sub.arm == a).any()]:
            mine = sub[sub.arm == arm].merge(other, on=["map", "rep"], how="left")
            per = mine.groupby("map")[["solved", "warm_policy_solves"]].mean()
            common = dict(
                family=family, endpoint="exploratory", statistic=mean_of_shares, n_boot=n_boot, seed=seed, **keys
            )
            records.append(
                _in_family(
                    cmp.paired(
                        per.solved,
                        per.warm_policy_solves,
                        outcome="solved rate",
                        arm=arm,
                        baseline=WARM_ALONE,
                        runs_per_map=mine.groupby("map").size().min(),
                        **common,
                    ),
                    family,
                )
            )
            for solves, outcome in ((False, RESCUED), (True, KEPT_ALONE)):
                part = mine[(mine.warm_policy_solves == solves) & mine.other.notna()].groupby("map")
                if part.ngroups >= 2:
                    records.append(
                        _in_family(
                            cmp.paired(
                                part.solved.mean(),
                                part.other.mean(),
                                outcome=outcome,
                                arm=arm,
                                baseline=baseline,
                                runs_per_map=part.size().min(),
                                **common,
                            ),
                            family,
                        )
                    )
    return cmp.holm(cmp.table(records))


def units(outcome):
    """The options of helpers.markdown.claim for ``outcome``: a solved rate (or a share of it) in points, else as is."""
    return dict(scale=100, unit=" points") if outcome.startswith(an.OUTCOMES["solved"]) else {}


def decay_reached(runs, chosen):
    """Per setting and prior_decay arm of ``runs``: its runs, how many play past the decay length chosen for the
    setting (``chosen`` of :func:`chosen_weights`; the prior is off from there on), the median episode a run
    stopped, and the share of beta the prior still had there."""
    length = chosen[chosen.channel == "prior_decay"].set_index("setting").decay_episodes
    sub = runs[runs.channel == "prior_decay"]
    sub = sub.assign(decay_episodes=sub.setting.map(length).to_numpy())
    out = (
        sub.assign(reached=sub.stopped_at > sub.decay_episodes)
        .groupby(["setting", "arm"], sort=False)
        .agg(
            runs=("reached", "size"),
            reached=("reached", "sum"),
            decay_episodes=("decay_episodes", "first"),
            median_stop=("stopped_at", "median"),
        )
        .reset_index()
    )
    return out.assign(beta_left=np.maximum(1 - out.median_stop / out.decay_episodes, 0))


# ----------------------------------------------------------------------------- the goals, declared before the paper run
GOALS = {"solved": 0.95, "speedup": 10, "alpha": 0.01}  # solved share; restricted mean over standard's; its Holm p


def best_cells(tests):
    """{setting: (solved-rate row, restricted-mean row)} of :func:`channel_tests`: the primary cell with the highest
    solved rate, ties to the lower restricted mean."""
    out = {}
    for setting, sub in tests[tests.family == "primary"].groupby("setting", sort=False):
        solved, rmst = (sub[sub.outcome == an.OUTCOMES[k]].set_index("arm", drop=False) for k in ("solved", "rmst"))
        arm = (
            solved.assign(rmst=rmst["arm mean"])
            .sort_values(["arm mean", "rmst"], ascending=[False, True], kind="stable")
            .index[0]
        )
        out[setting] = solved.loc[arm], rmst.loc[arm]
    return out


def solved_goal(row, target=GOALS["solved"]):
    """ "met" when the solved-rate row of a cell has its arm solving at least ``target`` of its runs."""
    return cmp.met(row["arm mean"] >= target)


def speed_goal(row, speedup=GOALS["speedup"], alpha=GOALS["alpha"]):
    """ "met" when a cell's restricted-mean row is at most 1/``speedup`` of standard's, lower with Holm p < alpha."""
    ok = row["arm mean"] * speedup <= row["baseline mean"] and row["Holm p"] < alpha and row["high"] < 0
    return cmp.met(ok)


def generation_goal(confirmation, setting):
    """Generation beyond the supervised net in ``setting``, from the confirmation table: "met" when, on the maps of
    DECIDING (where the supervised net in use fails alone), the cVAE prior's solved rate is higher than that of the
    prior toward the supervised net (the declared test, family CONFIRMATION) and toward a sibling supervised net (the
    control for choosing the maps by the first net's failure, family CONTROLS); "not met" when either is not;
    "undecided" while the control has no row (not run)."""
    rows = confirmation[
        (confirmation.setting == setting)
        & (confirmation["maps of"] == DECIDING)
        & (confirmation.outcome == an.OUTCOMES["solved"])
        & (confirmation.arm == "prior: cvae")
    ]
    declared = rows[rows.family == CONFIRMATION].verdict.tolist()
    control = rows[(rows.family == CONTROLS) & (rows.baseline == f"prior: {SIBLING}")].verdict.tolist()
    if "higher" not in declared:
        return "not met"
    return "undecided" if not control else "met" if control == ["higher"] else "not met"


def goals(best, confirmation):
    """{goal: verdict over the settings (:func:`helpers.comparison.in_every`)} of the goals declared before the paper run, from
    :func:`best_cells` and the confirmation table; generation beyond the supervised net as declared, and restated
    with the control for the maps' selection (:func:`generation_goal`)."""
    declared = confirmation[
        (confirmation.family == CONFIRMATION)
        & (confirmation["maps of"] == DECIDING)
        & (confirmation.outcome == an.OUTCOMES["solved"])
    ]
    return {
        f"a primary cell solves at least {GOALS['solved']:.0%} of its runs": cmp.in_every(
            solved_goal(row) for row, _ in best.values()
        ),
        f"its restricted mean at most 1/{GOALS['speedup']} of standard's, Holm p < {GOALS['alpha']}": cmp.in_every(
            speed_goal(row) for _, row in best.values()
        ),
        f"generation beyond the supervised net as declared (on the maps of the {DECIDING})": cmp.in_every(
            cmp.met(v == "higher") for v in declared.verdict
        ),
        "the same with the control for choosing those maps by the net's failure (a sibling supervised net)": cmp.in_every(
            generation_goal(confirmation, s) for s in best
        ),
    }


def learning_table(runs, confirmation_runs, tests, confirmation, n_boot, seed):
    """:func:`learning_tests` of the primary cells on the target maps against standard A2C (``maps of`` TARGET), and of
    the declared confirmation's arm against its baseline on each confirmation's maps (their own family): one table."""
    declared = confirmation[confirmation.family == CONFIRMATION]
    return pd.concat(
        [
            learning_tests(runs, tests[tests.family == "primary"].arm.unique(), an.AGAINST, n_boot, seed).assign(
                **{"maps of": TARGET}
            ),
            learning_tests(
                confirmation_runs,
                declared.arm.unique(),
                declared.baseline.iloc[0],
                n_boot,
                seed,
                ("confirmation", "setting"),
                f"learning, {CONFIRMATION} maps",
            ).rename(columns={"confirmation": "maps of"}),
        ],
        ignore_index=True,
    )
