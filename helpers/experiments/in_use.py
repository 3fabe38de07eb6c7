"""Notebook 07's arms and map-level statistics: the trained policy generators put to use on the
A2C protocol's target maps (search in the latent space, warm starts, the discriminator regulariser).

Conventions, stated once:

* **Maps** are the A2C protocol's target maps (:func:`helpers.env.maps.target_maps`, the same seed
  as notebook 05). A map is the independent unit: searches (optimiser seeds) and runs on a map share it.
* **Outcome**: episodes to the first solving policy, censored at the cap (the search budget, or
  the A2C protocol's ``n_episodes``). Every censored run sits at the same cap, so the
  Kaplan-Meier restricted mean (:func:`helpers.stats.restricted_mean`) equals the mean of the
  censored episodes, and a map's restricted mean is the mean over its runs.
* **Map-level tests** (:func:`compare`): per-map restricted means, paired across arms; sign-flip
  permutation test of the mean difference, a map-bootstrap interval of the ratio of restricted
  means, and the log-rank test over runs stratified by map. :func:`holm` corrects over the rows
  of a table (the notebook names each family).
"""
import numpy as np
import pandas as pd

from helpers import stats
from helpers.artifacts import require
from helpers.env.frozenlake import N_STATES
from helpers.paths import repo_path

# the cgan, cvae and supervised files are notebook 06's choice, read from models/conditional/in_use_<size>.csv
# (helpers.experiments.conditional.protocol.in_use_keys: the best trunk of each family on 06's validation maps,
# and the same-build baseline of the chosen cVAE as the supervised net)
MODEL_FILES = {"gan": ("models/policy_generator.keras", "notebooks/03_policy_gan.ipynb"),
               "cgan": ("models/conditional/{cgan}_{size}.keras", "notebooks/06_conditional_generators.ipynb"),
               "cvae": ("models/conditional/{cvae}_{size}.keras", "notebooks/06_conditional_generators.ipynb"),
               "supervised": ("models/conditional/{supervised}_{size}.keras",
                              "notebooks/06_conditional_generators.ipynb")}
IN_USE_FILE = "models/conditional/in_use_{size}.csv"
DISCRIMINATOR_FILES = {"unconditional D": ("models/policy_discriminator.keras", "notebooks/03_policy_gan.ipynb"),
                       "conditional D": ("models/conditional/cgan_det_{size}_discriminator.keras",
                                         "notebooks/06_conditional_generators.ipynb")}
GENERATORS = ("gan", "cgan", "cvae")
SPACE_LABELS = {"gan": "unconditional GAN z (notebook 03)", "cgan": "conditional GAN z (notebook 06)",
                "cvae": "conditional VAE z (notebook 06)", "raw": "raw policy (64 x 4 logits)"}
WARM_LABELS = {"standard": "A2C (standard)", "cgan": "WS from the conditional GAN", "cvae": "WS from the conditional VAE",
               "latent": "WS from latent search (cVAE z), search charged", "supervised": "WS from the supervised net",
               "nearest": "WS from the nearest training task", "real": "WS from a real policy of the goal edge",
               "random": "WS from a random policy"}
GENERATOR_ARMS = ("cgan", "cvae", "latent")
WRONG_MAP = "wrong-map D"   # the control: the conditional D given another target map's planes (donor_maps)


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
            raise FileNotFoundError(f"missing artifact {path}: it is made by {producer} (run it with data_dir = {input_dir!r})")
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
def summary(runs, cap, n_boot, seed, group="method"):
    """Per value of ``group``: runs, maps, solved rate and restricted mean episodes (map-bootstrap
    95% intervals), median episodes. ``runs`` has columns map, episodes, solved."""
    rows = {}
    for name, g in runs.groupby(group, sort=False):
        rate = stats.bootstrap(g.solved.to_numpy(float), np.mean, clusters=g["map"].to_numpy(), n_boot=n_boot, seed=seed)
        rmst = stats.restricted_mean(g.episodes, g.solved, cap)
        rm = stats.bootstrap(g.episodes.to_numpy(float), np.mean, clusters=g["map"].to_numpy(), n_boot=n_boot, seed=seed)
        rows[name] = {"runs": len(g), "maps": g["map"].nunique(), "solved rate": rate.estimate,
                      "solved 95% CI": f"{rate.low:.2f}-{rate.high:.2f}", "restricted mean episodes": rmst,
                      "restricted mean 95% CI": f"{rm.low:.0f}-{rm.high:.0f}", "median episodes": g.episodes.median()}
    return pd.DataFrame(rows).T


def ratio_of_means(slow, fast, n_boot, seed):
    """Estimate of mean(slow) / mean(fast) over maps (paired per-map values), with a map-bootstrap
    interval: :func:`helpers.stats.bootstrap` resamples maps with both their values."""
    slow, fast = np.asarray(slow, float), np.asarray(fast, float)
    values = np.column_stack([slow, fast]).reshape(-1)           # per map: (slow, fast)
    clusters = np.repeat(np.arange(len(slow)), 2)

    def ratio(x, axis=-1):
        return np.mean(x[..., 0::2], axis=axis) / np.mean(x[..., 1::2], axis=axis)

    return stats.bootstrap(values, ratio, clusters=clusters, n_boot=n_boot, seed=seed)


def compare(runs, a, b, n_boot, seed, label="method"):
    """One row (a dict): ``a`` against ``b`` (values of ``runs[label]``) on the maps both ran."""
    per_map = runs.pivot_table(index="map", columns=label, values="episodes", aggfunc="mean")[[a, b]].dropna()
    diff = stats.paired_difference(per_map[a], per_map[b], n_boot=n_boot, seed=seed)
    ratio = ratio_of_means(per_map[b], per_map[a], n_boot, seed)
    pair = runs[runs[label].isin([a, b]) & runs["map"].isin(per_map.index)]
    lr = stats.stratified_logrank(pair.episodes, pair.solved, pair[label] == a, pair["map"])
    return {"comparison": f"{a} vs {b}", "a": a, "b": b, "maps": len(per_map),
            "restricted mean a": per_map[a].mean(), "restricted mean b": per_map[b].mean(),
            "b / a": ratio.estimate, "b / a low": ratio.low, "b / a high": ratio.high,
            "mean difference a - b": diff.estimate, "difference low": diff.low, "difference high": diff.high,
            "maps a faster": float((per_map[a] < per_map[b]).mean()), "maps b faster": float((per_map[a] > per_map[b]).mean()),
            "sign-flip p": stats.sign_flip_test(per_map[a], per_map[b], seed=seed).pvalue,
            "log-rank z (stratified by map)": lr.statistic, "log-rank p": lr.pvalue}


def holm(table):
    """``table`` (one row per test, unique index) with Holm-adjusted columns of its sign-flip and
    log-rank p values, over exactly its rows: the table is the family."""
    table = table.copy()
    for col in ("sign-flip p", "log-rank p"):
        table[f"{col} (Holm)"] = stats.adjust(table[col].to_dict(), list(table.index)).to_numpy()
    return table


def comparisons(runs, pairs, n_boot, seed, label="method"):
    """:func:`compare` for each (a, b) of ``pairs`` (values of ``runs[label]``), one row each indexed
    by its comparison, Holm-adjusted (:func:`holm`) over exactly these pairs: ``pairs`` is the family."""
    return holm(pd.DataFrame([compare(runs, a, b, n_boot, seed, label) for a, b in pairs]).set_index("comparison"))


def warm_tests(outcome, arms, against, n_boot, seed):
    """One Holm family: every arm of ``arms`` but ``against`` compared with ``against``
    (:func:`compare` on column ``arm``) under every setting of ``outcome`` ({setting: runs with the
    charged outcome, :func:`as_outcome`}); rows named "setting: a vs against", with a column ``setting``."""
    rows = [{**compare(runs, arm, against, n_boot, seed, label="arm"), "setting": s}
            for s, runs in outcome.items() for arm in arms if arm != against]
    return holm(pd.DataFrame(rows).set_axis([f"{r['setting']}: {r['comparison']}" for r in rows]))


def solved_difference(runs, a, b, n_boot, seed, label="arm"):
    """Per-map solved rates of ``a`` and ``b`` (values of ``runs[label]``, paired on the maps both
    ran): their means and the mean difference a - b with its map-bootstrap interval."""
    per_map = runs.assign(solved=runs.solved.astype(float)).pivot_table(
        index="map", columns=label, values="solved", aggfunc="mean")[[a, b]].dropna()
    d = stats.paired_difference(per_map[a], per_map[b], n_boot=n_boot, seed=seed)
    return {"solved rate a": per_map[a].mean(), "solved rate b": per_map[b].mean(),
            "solved difference a - b": d.estimate, "solved difference low": d.low, "solved difference high": d.high}


def _regularised_row(a_runs, b_runs, name, n_boot, seed):
    pair = pd.concat([a_runs.assign(arm="a"), b_runs.assign(arm="b")])
    return {**compare(pair, "a", "b", n_boot, seed, label="arm"), **solved_difference(pair, "a", "b", n_boot, seed),
            "comparison": name}


def regulariser_tests(evaluation, standard, n_boot, seed):
    """One Holm family: each (setting, discriminator) of ``evaluation`` (its runs at the chosen
    lambda) against the ``standard`` runs of the same setting, on the maps both ran; rows named
    "setting: discriminator (lambda L) vs standard", a = regularised, b = standard (with the
    per-map solved-rate difference, :func:`solved_difference`)."""
    rows = [_regularised_row(g, standard[standard.setting == s], f"{s}: {d} (lambda {g['lambda'].iloc[0]:g}) vs standard",
                             n_boot, seed)
            for (s, d), g in evaluation.groupby(["setting", "discriminator"], sort=False)]
    return holm(pd.DataFrame(rows).set_index("comparison"))


def map_information_tests(evaluation, n_boot, seed, own="conditional D", other=None):
    """One Holm family: under each setting, the conditional D given the run's own map (``own``)
    against the same D given another map's planes (``other``, default :data:`WRONG_MAP`), same
    lambda, maps and run seeds; rows named "setting: own vs other", a = own, b = other."""
    other = other or WRONG_MAP
    rows = []
    for s, g in evaluation.groupby("setting", sort=False):
        a, b = g[g.discriminator == own], g[g.discriminator == other]
        if len(a) and len(b):
            rows.append(_regularised_row(a, b, f"{s}: {own} vs {other}", n_boot, seed))
    if not rows:
        raise ValueError(f"no setting has runs of both {own!r} and {other!r}: run the wrong-map control beside the conditional D")
    return holm(pd.DataFrame(rows).set_index("comparison"))


def survival(runs, cap, label="method"):
    """Fraction of runs solved after each episode 1..cap, one column per ``label`` value."""
    grid = np.arange(1, cap + 1)
    return pd.DataFrame({name: [(g.solved & (g.episodes <= e)).mean() for e in grid]
                         for name, g in runs.groupby(label, sort=False)}, index=pd.Index(grid, name="episode"))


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
        "standard": None,
        "cgan": C.sample_policies(models["cgan"], tasks, runs_per_arm, seed + 1).astype(np.int64),
        "cvae": C.sample_policies(models["cvae"], tasks, runs_per_arm, seed + 2).astype(np.int64),
        "supervised": one(C.sample_policies(models["supervised"], tasks, 1, seed + 3)),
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
    return (res.best_policy.reshape(shape + (N_STATES,)), res.table.episodes.to_numpy().reshape(shape),
            res.table.solved.to_numpy().reshape(shape))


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
    """Issue 12's four goals for each generator arm, computed from the warm-start runs and the two
    test tables (``met`` only when a goal holds under every setting of ``settings_names``)."""
    rows = []
    for arm in GENERATOR_ARMS:
        rate = {s: runs[(runs.setting == s) & (runs.arm == arm)].solved_total.mean() for s in settings_names}
        std = {s: vs_standard.loc[f"{s}: {arm} vs standard"] for s in settings_names}
        sup = {s: vs_supervised.loc[f"{s}: {arm} vs supervised"] for s in settings_names}
        label = WARM_LABELS[arm]
        rows.append(dict(arm=label, goal=f"solved within the cap >= {solve_goal:.0%} of runs, every setting",
                         measured="; ".join(f"{s} {rate[s]:.1%}" for s in settings_names),
                         met=all(rate[s] >= solve_goal for s in settings_names)))
        rows.append(dict(arm=label, goal=f"restricted mean <= 1/{speed_goal:g} of standard A2C's, every setting",
                         measured="; ".join(f"{s} {1 / std[s]['b / a']:.2f} of standard" for s in settings_names),
                         met=all(std[s]["b / a"] >= speed_goal for s in settings_names)))
        rows.append(dict(arm=label, goal=f"Holm map-level p < {p_goal:g} against standard, every setting",
                         measured="; ".join(f"{s} p = {std[s]['sign-flip p (Holm)']:.2g}" for s in settings_names),
                         met=all(std[s]["sign-flip p (Holm)"] < p_goal and std[s]["b / a"] > 1 for s in settings_names)))
        rows.append(dict(arm=label, goal=f"beats the supervised warm start (lower restricted mean, Holm p < {beat_p:g}), every setting",
                         measured="; ".join(f"{s} {sup[s]['restricted mean a']:.0f} vs {sup[s]['restricted mean b']:.0f}, "
                                            f"p = {sup[s]['sign-flip p (Holm)']:.2g}" for s in settings_names),
                         met=all(sup[s]["b / a"] > 1 and sup[s]["sign-flip p (Holm)"] < beat_p for s in settings_names)))
    return pd.DataFrame(rows)


def uptake(runs, warm_start):
    """The mechanism of a warm start, per setting and arm, over the runs whose warm policy alone
    solves the map: how many the learner solves within the warm-start episodes and within the cap,
    how many end with one action everywhere, how many diverge."""
    sub = runs[runs.warm_policy_solves]
    return sub.groupby(["setting", "arm"], sort=False).agg(
        runs=("solved", "size"), solved_during_warm_start=("episodes", lambda e: float(np.mean(
            (e <= warm_start) & sub.loc[e.index, "solved"]))), solved_within_cap=("solved", "mean"),
        one_action_everywhere=("distinct_actions", lambda d: float((d == 1).mean())),
        diverged=("diverged", "mean"))


# ----------------------------------------------------------------------------- the regulariser
def regulariser_ready(input_dir, size):
    """(ready, reasons): whether the learner has the regulariser hook and both discriminators are saved."""
    from helpers.learners.a2c.train import A2CSettings

    reasons = []
    if "disc_lambda" not in A2CSettings.__dataclass_fields__:
        reasons.append("helpers/learners/a2c/train.py has no discriminator regulariser (A2CSettings.disc_lambda)")
    for name, (path, producer) in DISCRIMINATOR_FILES.items():
        if not repo_path(f"{input_dir}/{path.format(size=size)}").exists():
            reasons.append(f"{name} is not saved: {producer} must save it as {path.format(size=size)}")
    return not reasons, reasons


def donor_maps(maps):
    """The wrong-map control's rule: target map i's discriminator is given the task planes of map
    (i + 1) mod n (a fixed derangement, no map keeps its own); a one-line error when there are fewer
    than 2 maps or a map is identical to its donor (the control would see its own map)."""
    maps = np.asarray(maps)
    if len(maps) < 2:
        raise ValueError(f"the wrong-map control needs at least 2 target maps, got {len(maps)}: raise n_maps")
    donors = (np.arange(len(maps)) + 1) % len(maps)
    same = np.flatnonzero((maps.reshape(len(maps), -1) == maps[donors].reshape(len(maps), -1)).all(axis=1))
    if len(same):
        raise ValueError(f"target maps {same.tolist()} are identical to their donor map (i + 1) mod n: "
                         f"the wrong-map control would see its own map; change seed or n_maps")
    return donors


def discriminator_inputs(unconditional, conditional, maps, donors=None):
    """{name: learner inputs}: the unconditional D, the conditional D given each of ``maps``, and with
    ``donors`` (:func:`donor_maps`) the wrong-map control (:data:`WRONG_MAP`): the same conditional D,
    map i's learner given the planes of map ``donors[i]``."""
    from helpers.experiments.conditional.data import task_planes
    from helpers.learners.a2c.regulariser import learner_inputs

    tasks = task_planes(maps)
    out = {"unconditional D": learner_inputs(unconditional), "conditional D": learner_inputs(conditional, tasks)}
    if donors is not None:
        out[WRONG_MAP] = learner_inputs(conditional, tasks[np.asarray(donors)])
    return out


def load_discriminators(input_dir, size, maps, donors=None):
    """:func:`discriminator_inputs` of both saved discriminators (a missing file: an error naming its notebook)."""
    from helpers.generators.gans import load_generator

    files = {k: f"{input_dir}/{p.format(size=size)}" for k, (p, _) in DISCRIMINATOR_FILES.items()}
    return discriminator_inputs(load_generator(require(files["unconditional D"])),
                                load_generator(require(files["conditional D"])), maps, donors)


def regularised_runs(maps, seeds, settings, discriminator, lam, setting_name, disc_name, workers=1):
    """Standard A2C (no warm start) with the regulariser -``lam`` log D(pi) of ``discriminator``
    (learner inputs), on every map with the run seeds ``seeds`` (n_maps, runs); one row per run."""
    from dataclasses import replace

    from helpers.env.frozenlake import tables_from_maps
    from helpers.learners.a2c.train import train_a2c

    n_maps, reps = seeds.shape
    map_idx, rep_idx = np.repeat(np.arange(n_maps), reps), np.tile(np.arange(reps), n_maps)
    w, sizes, biases = discriminator
    res = train_a2c(tables_from_maps(maps[map_idx]), seeds[map_idx, rep_idx], replace(settings, disc_lambda=float(lam)),
                    discriminator=(w, sizes, biases[map_idx] if len(biases) == n_maps else biases), workers=workers)
    return pd.DataFrame({"setting": setting_name, "discriminator": disc_name, "lambda": lam, "map": map_idx,
                         "rep": rep_idx, "episodes": res.episodes, "solved": res.solved, "diverged": res.diverged})


def chosen_lambdas(sweep, cap, n_boot, seed):
    """(chosen, table, per_map): per (setting, discriminator), the lambda with the lowest restricted
    mean on the sweep maps (ties to the smaller lambda); the sweep's table per (setting,
    discriminator, lambda) with map-bootstrap 95% intervals of the solved rate and the restricted
    mean; and its per-map table (runs, solved rate, restricted mean of each map)."""
    keys = ["setting", "discriminator", "lambda"]
    per_map = sweep.groupby(keys + ["map"]).agg(runs=("solved", "size"), **{
        "solved rate": ("solved", "mean"), "restricted mean episodes": ("episodes", "mean")}).reset_index()
    rows = {}
    for key, g in sweep.groupby(keys):
        clusters = g["map"].to_numpy()
        rate = stats.bootstrap(g.solved.to_numpy(float), np.mean, clusters=clusters, n_boot=n_boot, seed=seed)
        rm = stats.bootstrap(g.episodes.to_numpy(float), np.mean, clusters=clusters, n_boot=n_boot, seed=seed)
        rows[key] = {"runs": len(g), "maps": g["map"].nunique(), "solved rate": g.solved.mean(),
                     "solved low": rate.low, "solved high": rate.high,
                     "restricted mean episodes": stats.restricted_mean(g.episodes, g.solved, cap),
                     "restricted mean low": rm.low, "restricted mean high": rm.high}
    table = pd.DataFrame(rows).T.rename_axis(keys).astype(float)
    best = table.reset_index().sort_values(["restricted mean episodes", "lambda"]).groupby(
        ["setting", "discriminator"]).first()["lambda"]
    return best, table, per_map
