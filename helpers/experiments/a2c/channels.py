"""Notebook 09: the warm-start channels of issue 21 on notebook 05's protocol.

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
* **Tests** (:func:`channel_tests`): per setting, every channel x source against standard A2C over
  maps (paired per-map difference, map-bootstrap CI, sign-flip test), with a ``family`` column
  (primary / secondary / none) and Holm within each family (``analysis.with_holm``).
* **Uptake** (:func:`uptake_curves`, :func:`kept`): the recorded KL(pi_warm || pi_theta) over
  episodes, and the share of runs whose warm policy solves alone that the learner solves.
"""
import numpy as np
import pandas as pd

from helpers import stats
from helpers.experiments.a2c import analysis as an

SOURCES = ("cvae", "cgan", "supervised", "nearest", "real", "gan", "random", "oracle")
CHANNELS = ("behaviour", "behaviour_vtrace", "initialisation", "prior", "prior_decay", "prior_resample")
RESAMPLED_SOURCES = ("cvae", "cgan")   # the sources with a latent to draw again (prior_resample)
REFERENCES = ("standard", "discriminator prior")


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
    out = {k: v for k, v in warm_policies(models, maps, goal_edges, train, reference, runs_per_arm, seed).items()
           if v is not None}
    out["gan"] = ax.gan_policies(generator, len(maps), runs_per_arm, seed)
    out["oracle"] = np.repeat(optimal_policies(maps, [seed, 11]).astype(np.int64)[:, None], runs_per_arm, axis=1)
    return {s: np.asarray(out[s], np.int64) for s in sources}


def channel_changes(channel, weights):
    """The changes of ``channel`` to a named A2C setting; ``weights``: rho_bar, c_bar, distil_steps,
    distil_lr, beta (prior), decay_beta and decay_episodes (prior_decay), resample_beta and patience
    (prior_resample), prior_every."""
    w = weights
    return {"behaviour": dict(),
            "behaviour_vtrace": dict(offpolicy=True, rho_bar=w["rho_bar"], c_bar=w["c_bar"]),
            "initialisation": dict(warm_start=0, distil_steps=w["distil_steps"], distil_lr=w["distil_lr"]),
            "prior": dict(warm_start=0, prior_beta=w["beta"], prior_every=w["prior_every"]),
            "prior_decay": dict(warm_start=0, prior_beta=w["decay_beta"], prior_episodes=w["decay_episodes"],
                                prior_every=w["prior_every"]),
            "prior_resample": dict(warm_start=0, prior_beta=w["resample_beta"], resample_patience=w["patience"],
                                   prior_every=w["prior_every"])}[channel]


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
    rows += [("prior_decay", b, e, 0.0, 0, dict(warm_start=0, prior_beta=b, prior_episodes=e))
             for e in decay_episodes for b in betas]
    rows += [("discriminator prior", 0.0, 0, lam, 0, dict(warm_start=0, disc_lambda=lam)) for lam in lambdas]
    return pd.DataFrame(rows, columns=["channel", "beta", "decay_episodes", "lambda", "patience", "changes"])


def resample_grid(beta, patiences):
    """The prior_resample rows of the sweep, at the plain prior's chosen ``beta`` (so that resampling and the
    plain prior differ only after a move): one row per patience, the columns of :func:`sweep_grid`."""
    rows = [("prior_resample", beta, 0, 0.0, k, dict(warm_start=0, prior_beta=beta, resample_patience=k))
            for k in patiences]
    return pd.DataFrame(rows, columns=["channel", "beta", "decay_episodes", "lambda", "patience", "changes"])


def chosen_weights(sweep, cap):
    """(chosen, table): per (setting, channel) of the sweep runs (columns setting, channel, beta,
    decay_episodes, lambda, patience, episodes, solved), the weights with the lowest restricted mean
    episodes-to-solve (ties to the smaller weight: lambda, then beta, then decay_episodes, then patience)."""
    keys = ["setting", "channel", "beta", "decay_episodes", "lambda", "patience"]
    table = sweep.groupby(keys, sort=False).apply(
        lambda g: pd.Series({"runs": len(g), "maps": g["map"].nunique(), "solved rate": g.solved.mean(),
                             "diverged": g.diverged.mean(),
                             "restricted mean episodes": stats.restricted_mean(g.episodes, g.solved, cap)}),
        include_groups=False).reset_index()
    order = table.sort_values(["restricted mean episodes", "lambda", "beta", "decay_episodes", "patience"], kind="stable")
    chosen = order.groupby(["setting", "channel"], sort=False).first().reset_index()
    table["chosen"] = table.set_index(keys).index.isin(chosen.set_index(keys).index)
    return chosen, table


def channel_tests(runs, cap, outcomes, primary, n_boot, seed):
    """Per setting, every arm with a source (column ``source`` not "-") and the references against
    standard A2C: for each outcome key of ``outcomes`` (analysis.OUTCOMES), the mean over maps of the
    paired per-map difference (arm minus standard) on the maps both ran, its map-bootstrap 95% CI and a
    sign-flip test over maps. ``primary``: set of (setting, arm, outcome key) in the primary family (a
    declared endpoint stays there whatever its data); the other tests are secondary, or in none when every
    per-map difference is zero; Holm within each family (analysis.with_holm)."""
    rows = []
    for setting, sub in runs.groupby("setting", sort=False):
        per = an.map_outcomes(sub, cap)
        against = per[per.arm == an.AGAINST].set_index("map")
        for arm in [a for a in sub.arm.unique() if a != an.AGAINST]:
            mine = per[per.arm == arm].set_index("map")
            maps = mine.index.intersection(against.index)
            a0 = sub[sub.arm == arm].iloc[0]
            for key in outcomes:
                a, b = mine.loc[maps, key], against.loc[maps, key]
                est = stats.paired_difference(a, b, n_boot=n_boot, seed=seed)
                family = ("primary" if (setting, arm, key) in primary else
                          "none" if (a.to_numpy() == b.to_numpy()).all() else "secondary")
                rows.append({"setting": setting, "arm": arm, "channel": a0.channel, "source": a0.source,
                             "outcome": an.OUTCOMES[key], "family": family, "maps": len(maps),
                             "runs per map": int(sub[sub.arm == arm].groupby("map").size().min()),
                             "arm mean": a.mean(), "standard mean": b.mean(), "difference": est.estimate,
                             "95% CI low": est.low, "95% CI high": est.high,
                             "p": stats.sign_flip_test(a, b, seed=seed).pvalue})
    table = pd.DataFrame(rows)
    table.index = [f"{r.setting}: {r.arm} vs {an.AGAINST}, {r.outcome}" for r in table.itertuples()]
    return an.with_holm(table)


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
        frames.append(pd.DataFrame({"setting": setting, "channel": first.channel, "source": first.source, "arm": arm,
                                    "episode": episodes, "mean KL": np.nanmean(vals, axis=0),
                                    "median KL": np.nanmedian(vals, axis=0),
                                    "running": (runs.stopped_at.to_numpy()[idx][:, None] > episodes).mean(axis=0)}))
    return pd.concat(frames, ignore_index=True)


def kept(runs):
    """Per setting and arm, over the runs whose warm policy solves the map alone: how many there are,
    the share the learner solves within the cap (its greedy policy solves when the run stops), the
    share that diverged, and the median over those runs of the KL toward the warm policy when the run
    stopped (column ``kl_end``: the uptake of every run, however early it stops)."""
    sub = runs[runs.warm_policy_solves.astype(bool) & runs.source.ne("-")]
    return sub.groupby(["setting", "channel", "source", "arm"], sort=False).agg(
        runs=("solved", "size"), learner_solves=("solved", "mean"), diverged=("diverged", "mean"),
        median_kl_at_stop=("kl_end", "median")).reset_index()


def solves_alone(policies, maps, max_steps):
    """(n_maps, reps) bool: warm policy (i, j), followed from S on map i, enters G within ``max_steps`` moves."""
    from helpers.env.frozenlake import tables_from_maps
    from helpers.env.policies import reaches_goal

    n, reps, _ = policies.shape
    return reaches_goal(policies.reshape(n * reps, -1), tables_from_maps(np.repeat(maps, reps, axis=0)),
                        max_steps).reshape(n, reps)


def generation_tests(runs, maps, a, b, outcomes, cap, n_boot, seed):
    """Per setting, arm ``a`` against arm ``b`` on those of the maps ``maps`` (e.g. where the supervised argmax
    policy fails) that both arms ran, with the runs both arms ran (the reps they share): the paired per-map
    difference (a minus b) of each outcome key, its map-bootstrap 95% CI, a sign-flip test over maps; Holm
    over exactly these rows
    (no row for a setting with fewer than two such maps)."""
    rows = []
    for setting, sub in runs[runs["map"].isin(maps) & runs.arm.isin([a, b])].groupby("setting", sort=False):
        reps = sub.groupby("arm").rep.max().min()
        per = an.map_outcomes(sub[sub.rep <= reps], cap)
        x, y = per[per.arm == a].set_index("map"), per[per.arm == b].set_index("map")
        both = x.index.intersection(y.index)   # the maps both arms ran
        x, y = x.loc[both], y.loc[both]
        if len(x) < 2:   # no interval, no test on fewer than two maps
            continue
        for key in outcomes:
            est = stats.paired_difference(x[key], y[key], n_boot=n_boot, seed=seed)
            same = bool((x[key].to_numpy() == y[key].to_numpy()).all())
            rows.append({"setting": setting, "a": a, "b": b, "outcome": an.OUTCOMES[key], "maps": len(x),
                         "runs per map": int(reps) + 1, "a mean": x[key].mean(), "b mean": y[key].mean(),
                         "difference": est.estimate, "95% CI low": est.low, "95% CI high": est.high,
                         "p": 1.0 if same else stats.sign_flip_test(x[key], y[key], seed=seed).pvalue})
    table = pd.DataFrame(rows, columns=["setting", "a", "b", "outcome", "maps", "runs per map", "a mean", "b mean",
                                        "difference", "95% CI low", "95% CI high", "p"])
    table.index = [f"{r.setting}: {a} vs {b}, {r.outcome}" for r in table.itertuples()]
    table["Holm p"] = stats.adjust(table["p"].to_dict(), family=list(table.index)) if len(table) else []
    return table


def tests_on_map_sets(runs, map_sets, a, b, outcomes, cap, n_boot, seed):
    """:func:`generation_tests` of arm ``a`` against arm ``b`` on each named set of maps (``map_sets``:
    {label: map indices}), as one table (column ``maps of``: the label), Holm over all its rows."""
    parts = [generation_tests(runs, maps, a, b, outcomes, cap, n_boot, seed).assign(**{"maps of": label})
             for label, maps in map_sets.items()]
    table = pd.concat(parts)
    table.index = [f"{i} ({label})" for i, label in zip(table.index, table["maps of"])]
    table["Holm p"] = stats.adjust(table["p"].to_dict(), family=list(table.index)) if len(table) else []
    return table
