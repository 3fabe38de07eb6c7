"""Notebook 07's protocol: the trained policy generators put to use on the A2C protocol's
held-out target maps (search in the latent space, warm starts), with map-level statistics.

Conventions, stated once:

* **Maps** are the A2C protocol's target maps (:func:`helpers.experiments.a2c.protocol.target_maps`, the
  same seed as notebook 05), so every number here sits beside notebook 05's on the same maps.
  A map is the independent unit: searches (optimiser seeds) and runs on a map share it.
* **Outcome**: episodes to the first solving policy, censored at the cap (the search budget, or
  the A2C protocol's ``n_episodes``). Every censored run sits at the same cap, so the
  Kaplan-Meier restricted mean (:func:`helpers.stats.restricted_mean`) equals the mean of the
  censored episodes, and a map's restricted mean is the mean over its runs.
* **Map-level tests**: per-map restricted means, paired across methods; sign-flip permutation
  test of the mean difference (:func:`helpers.stats.sign_flip_test`), a map-bootstrap interval of
  the ratio of restricted means, and the log-rank test over runs stratified by map
  (:func:`helpers.stats.stratified_logrank`). Holm's correction over the family named in each table.
"""
import numpy as np
import pandas as pd

from helpers import stats
from helpers.artifacts import require
from helpers.env.frozenlake import N_STATES

GENERATOR_FILES = {"gan": "models/policy_generator.keras",
                   "cgan": "models/conditional/cgan_det_{size}.keras",
                   "cvae": "models/conditional/cvae_{size}.keras"}
SUPERVISED_FILE = "models/conditional/supervised_{size}.keras"
PRODUCED_BY = {"gan": "notebooks/03_policy_gan.ipynb", "cgan": "notebooks/06_conditional_generators.ipynb",
               "cvae": "notebooks/06_conditional_generators.ipynb",
               "supervised": "notebooks/06_conditional_generators.ipynb"}
SPACE_LABELS = {"gan": "unconditional GAN z (notebook 03)", "cgan": "conditional GAN z (notebook 06)",
                "cvae": "conditional VAE z (notebook 06)", "raw": "raw policy (64 x 4 logits)"}
GENERATORS = ("gan", "cgan", "cvae")


def method_name(optimiser, space):
    return f"{optimiser} / {space}"


def model_paths(input_dir, size):
    """{name: path} of the three generators and the supervised net (``size``: notebook 06's training size)."""
    files = {**GENERATOR_FILES, "supervised": SUPERVISED_FILE}
    return {k: f"{input_dir}/{v.format(size=size)}" for k, v in files.items()}


def load_models(input_dir, size):
    """{name: Keras model}; a missing file is an error naming the notebook that makes it."""
    from helpers.generators.gans import load_generator
    from helpers.paths import repo_path

    out = {}
    for name, path in model_paths(input_dir, size).items():
        if not repo_path(path).exists():
            raise FileNotFoundError(f"missing artifact {path}: it is made by {PRODUCED_BY[name]} "
                                    f"(run it with data_dir = {input_dir!r})")
        out[name] = load_generator(require(path))
    return out


# ----------------------------------------------------------------------------- part 1: search
def search_spaces(models, maps):
    """{space: search space}: the three generators' z and the raw policy logits."""
    from helpers.experiments.conditional.data import task_planes
    from helpers.learners.latent_search import GeneratorSpace, RawSpace

    tasks = task_planes(maps)
    spaces = {g: GeneratorSpace(models[g], tasks) for g in GENERATORS}
    spaces["raw"] = RawSpace()
    return spaces


def run_searches(spaces, tables, seeds, settings, progress=None, timer=None):
    """CMA-ES and random search in every space, on every map of ``tables`` with every optimiser
    seed. Returns (per-search DataFrame, {method: SearchResult})."""
    from helpers.learners.latent_search import cma_search, random_search

    frames, results = [], {}
    map_ids = np.arange(tables.n_tasks)
    for space_name, space in spaces.items():
        for optimiser, search in (("CMA-ES", cma_search), ("random", random_search)):
            name = method_name(optimiser, space_name)
            if progress is not None:
                progress.set_description(name)
            if timer is not None:
                with timer(f"search: {name}"):
                    res = search(space, tables, map_ids, seeds, settings, progress=progress)
            else:
                res = search(space, tables, map_ids, seeds, settings, progress=progress)
            results[name] = res
            frames.append(res.table.assign(method=name, optimiser=optimiser, space=space_name))
    runs = pd.concat(frames, ignore_index=True)
    return runs[["method", "optimiser", "space"] + [c for c in runs.columns if c not in ("method", "optimiser", "space")]], results


def per_map_mean(runs, column="episodes"):
    """(maps x method) mean of ``column`` over each map's runs."""
    return runs.pivot_table(index="map", columns="method", values=column, aggfunc="mean")


def summary(runs, cap, n_boot, seed, group="method"):
    """Per method: runs, solved rate and restricted mean episodes (map-bootstrap 95% intervals), median."""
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
    """One row: ``a`` against ``b`` (values of ``runs[label]``) on the maps both ran."""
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


def comparison_table(runs, pairs, n_boot, seed, label="method"):
    """:func:`compare` for each (a, b) of ``pairs``, Holm-adjusted over exactly these pairs
    (separately for the sign-flip and the log-rank p values)."""
    table = pd.DataFrame([compare(runs, a, b, n_boot, seed, label) for a, b in pairs]).set_index("comparison")
    for col in ("sign-flip p", "log-rank p"):
        table[f"{col} (Holm)"] = stats.adjust(table[col].to_dict(), list(table.index)).to_numpy()
    return table


def search_pairs():
    """The family of search comparisons: each generator's CMA-ES against raw CMA-ES (the
    dissertation's hypothesis) and against random search in its own z; random search in z against
    random raw policies; raw CMA-ES against raw random search."""
    cma, rnd = (lambda s: method_name("CMA-ES", s)), (lambda s: method_name("random", s))
    pairs = [(cma(g), cma("raw")) for g in GENERATORS]
    pairs += [(cma(g), rnd(g)) for g in GENERATORS]
    pairs += [(rnd(g), rnd("raw")) for g in GENERATORS]
    return pairs + [(cma("raw"), rnd("raw"))]


def hypothesis_sentences(table, several, alpha=0.05):
    """For each generator, whether CMA-ES in its z solves maps ``several`` times faster than CMA-ES
    over raw policies: the ratio of restricted means and its interval, and the Holm p."""
    lines = []
    for g in GENERATORS:
        row = table.loc[f"{method_name('CMA-ES', g)} vs {method_name('CMA-ES', 'raw')}"]
        holds = row["b / a low"] >= several and row["sign-flip p (Holm)"] < alpha
        faster = row["b / a"] > 1 and row["sign-flip p (Holm)"] < alpha
        verdict = ("holds" if holds else
                   f"does not hold: it is faster, but not {several:g} times by the interval's lower end" if faster else
                   "does not hold: no significant speed-up")
        lines.append(f"{SPACE_LABELS[g]}: raw CMA-ES needs {row['b / a']:.1f} [{row['b / a low']:.1f}, "
                     f"{row['b / a high']:.1f}] times the restricted mean episodes of latent CMA-ES "
                     f"({row['restricted mean b']:.0f} against {row['restricted mean a']:.0f}; Holm p = "
                     f"{row['sign-flip p (Holm)']:.2g}): the hypothesis ({several:g} times fewer episodes) {verdict}.")
        own = table.loc[f"{method_name('CMA-ES', g)} vs {method_name('random', g)}"]
        helps = own["b / a"] > 1 and own["sign-flip p (Holm)"] < alpha
        lines.append(f"  In the same z, random search needs {own['b / a']:.2f} [{own['b / a low']:.2f}, {own['b / a high']:.2f}] "
                     f"times CMA-ES's restricted mean (Holm p = {own['sign-flip p (Holm)']:.2g}): "
                     + ("CMA-ES's search adds to the generator." if helps else
                        "CMA-ES adds nothing over drawing z from the prior; the speed-up is the generator's."))
    return lines


def survival(runs, cap, label="method"):
    """Fraction of runs solved after each episode 1..cap, one column per ``label`` value."""
    grid = np.arange(1, cap + 1)
    return pd.DataFrame({name: [(g.solved & (g.episodes <= e)).mean() for e in grid]
                         for name, g in runs.groupby(label, sort=False)}, index=pd.Index(grid, name="episode"))


# ----------------------------------------------------------------------------- part 3: warm starts
WARM_LABELS = {"standard": "A2C (standard)", "cgan": "WS from the conditional GAN", "cvae": "WS from the conditional VAE",
               "latent": "WS from latent search (cVAE z), search charged", "supervised": "WS from the supervised net",
               "nearest": "WS from the nearest training task", "real": "WS from a real policy of the goal edge",
               "random": "WS from a random policy"}
GENERATOR_ARMS = ("cgan", "cvae", "latent")


def warm_policies(models, maps, goal_edges, train, reference, runs_per_arm, seed):
    """{arm: (n_maps, runs, 64) warm-start policies or None} for every arm but ``latent``.

    cgan, cvae: one sample (its own z, argmax head) per run; supervised and nearest: the same
    deterministic policy for every run of a map (the supervised net's argmax; the optimal policy of
    the nearest training task of notebook 06's set ``train``); real: a Q-learning policy of
    ``reference`` (tasks.npz) with the map's goal edge; random: uniform actions.
    """
    from helpers.experiments.a2c import protocol as ax
    from helpers.generators import conditional as C
    from helpers.experiments.conditional.data import task_planes
    from helpers.experiments.conditional.metrics import nearest_neighbour_policies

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


def warm_pairs(arms, against):
    return [(a, against) for a in arms if a != against]


def warm_tests(runs, settings_names, arms, against, n_boot, seed):
    """Each arm against ``against`` under every setting, Holm over all of them (one family)."""
    frames = []
    for name in settings_names:
        sub = as_outcome(runs[runs.setting == name])
        t = pd.DataFrame([compare(sub, a, b, n_boot, seed, label="arm") for a, b in warm_pairs(arms, against)])
        frames.append(t.assign(setting=name))
    table = pd.concat(frames, ignore_index=True)
    table.index = table.setting + ": " + table.comparison
    for col in ("sign-flip p", "log-rank p"):
        table[f"{col} (Holm)"] = stats.adjust(table[col].to_dict(), list(table.index)).to_numpy()
    return table


def goal_table(runs, vs_standard, vs_supervised, settings_names, solve_goal=0.9, speed_goal=5.0, p_goal=0.01):
    """The issue's four goals for each generator arm, computed (``met`` only when it holds under
    every setting of ``settings_names``: the issue's two)."""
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
        rows.append(dict(arm=label, goal="beats the supervised warm start (lower restricted mean, Holm p < 0.05), every setting",
                         measured="; ".join(f"{s} {sup[s]['restricted mean a']:.0f} vs {sup[s]['restricted mean b']:.0f}, "
                                            f"p = {sup[s]['sign-flip p (Holm)']:.2g}" for s in settings_names),
                         met=all(sup[s]["b / a"] > 1 and sup[s]["sign-flip p (Holm)"] < 0.05 for s in settings_names)))
    return pd.DataFrame(rows)


def uptake(runs, warm_start):
    """The mechanism of a warm start, per setting and arm, over the runs whose warm policy alone
    solves the map: how many the learner solves within the warm-start episodes, and within the cap."""
    sub = runs[runs.warm_policy_solves]
    return sub.groupby(["setting", "arm"], sort=False).agg(
        runs=("solved", "size"), solved_during_warm_start=("episodes", lambda e: float(np.mean(
            (e <= warm_start) & sub.loc[e.index, "solved"]))), solved_within_cap=("solved", "mean"),
        one_action_everywhere=("distinct_actions", lambda d: float((d == 1).mean())),
        diverged=("diverged", "mean"))


def warm_findings(runs, goals, vs_standard, vs_supervised, settings_names, warm_start):
    """Sentences computed from the warm-start runs and tests."""
    lines = []
    for s in settings_names:
        sub = runs[runs.setting == s]
        rate = sub.groupby("arm", sort=False).solved_total.mean()
        alone = sub.groupby("arm", sort=False).warm_policy_solves.mean()
        lines.append(f"{s}: solved within the cap: " + ", ".join(f"{a} {rate[a]:.0%}" for a in rate.index) + ".")
        lines.append(f"{s}: the warm policy alone solves the map in " + ", ".join(
            f"{a} {alone[a]:.0%}" for a in alone.index if a != "standard") + " of runs.")
    met = goals[goals.met]
    lines.append("Goals met: " + ("; ".join(f"{r.arm}: {r.goal}" for r in met.itertuples()) if len(met) else "none") + ".")
    for s in settings_names:
        for arm in GENERATOR_ARMS:
            r = vs_supervised.loc[f"{s}: {arm} vs supervised"]
            better = r["b / a"] > 1 and r["sign-flip p (Holm)"] < 0.05
            lines.append(f"{s}: {arm} against the supervised warm start: restricted mean {r['restricted mean a']:.0f} "
                         f"vs {r['restricted mean b']:.0f} episodes (Holm p = {r['sign-flip p (Holm)']:.2g}): "
                         + ("the generator beats it." if better else "the generator adds nothing beyond it."))
    up = uptake(runs, warm_start)
    standard = runs[runs.arm == "standard"].groupby("setting").diverged.mean()
    for (s, arm), r in up.iterrows():
        if arm in GENERATOR_ARMS + ("supervised",):
            lines.append(f"{s}, {arm}: of the {int(r.runs)} runs whose warm policy alone solves the map, the learner "
                         f"solves {r.solved_during_warm_start:.0%} during the {warm_start} warm-start episodes and "
                         f"{r.solved_within_cap:.0%} within the cap; {r.diverged:.0%} of them diverge (weights no "
                         f"longer finite), against {standard[s]:.0%} of the standard runs.")
    return lines


# ----------------------------------------------------------------------------- README
def comparison_rows(table, ratio_format):
    """Markdown rows of a comparison table (07_search_comparisons / 07_regulariser_tests)."""
    return [f"| {r['comparison']} | {r['restricted mean a']:.0f} | {r['restricted mean b']:.0f} | "
            f"{r['b / a']:{ratio_format}} [{r['b / a low']:{ratio_format}}, {r['b / a high']:{ratio_format}}] | "
            f"{r['sign-flip p (Holm)']:.2g} |" for _, r in table.iterrows()]


def results_markdown(results_dir="results"):
    """The README results section of notebook 07, from its saved tables."""
    from helpers.artifacts import load_csv

    lines = ["### Notebook 07: the generators in use (latent search, warm starts)", ""]
    search = load_csv(f"{results_dir}/07_search_summary.csv")
    lines += ["Search for a solving policy on the A2C protocol's target maps (episodes to the first solving "
              "policy, censored at the budget; 95% map-bootstrap intervals):", "",
              "| method | runs | solved rate | solved 95% CI | restricted mean episodes | 95% CI |",
              "|---|---|---|---|---|---|"]
    for _, r in search.iterrows():
        lines.append(f"| {r['method']} | {r['runs']} | {r['solved rate']:.2f} | {r['solved 95% CI']} | "
                     f"{r['restricted mean episodes']:.0f} | {r['restricted mean 95% CI']} |")
    comp = load_csv(f"{results_dir}/07_search_comparisons.csv")
    lines += ["", "| comparison (a vs b) | restricted mean a | b | b / a [95% CI] | Holm p (sign-flip over maps) |",
              "|---|---|---|---|---|"]
    lines += comparison_rows(comp, ".1f")
    warm = load_csv(f"{results_dir}/07_warm_summary.csv")
    lines += ["", "Warm starts in the A2C protocol (search episodes charged to the latent-search arm):", "",
              "| setting | arm | runs | solved rate | solved 95% CI | restricted mean episodes | 95% CI |",
              "|---|---|---|---|---|---|---|"]
    for _, r in warm.iterrows():
        lines.append(f"| {r['setting']} | {r['arm']} | {r['runs']} | {r['solved rate']:.2f} | {r['solved 95% CI']} | "
                     f"{r['restricted mean episodes']:.0f} | {r['restricted mean 95% CI']} |")
    goals = load_csv(f"{results_dir}/07_goals.csv")
    lines += ["", "| arm | goal (issue 12) | measured | met |", "|---|---|---|---|"]
    for _, g in goals.iterrows():
        lines.append(f"| {g['arm']} | {g['goal']} | {g['measured']} | {'yes' if g['met'] else '**no**'} |")
    from helpers.paths import repo_path

    if repo_path(f"{results_dir}/07_regulariser_tests.csv").exists():
        reg = load_csv(f"{results_dir}/07_regulariser_tests.csv")
        lines += ["", "Discriminator-regularised A2C (lambda chosen on disjoint maps) against standard A2C:", "",
                  "| comparison | restricted mean regularised | standard | standard / regularised [95% CI] | Holm p |",
                  "|---|---|---|---|---|"]
        lines += comparison_rows(reg, ".2f")
    else:
        lines += ["", "Discriminator-regularised A2C: not run (the trained discriminators are not saved; see notebook 07)."]
    return "\n".join(lines)


# ----------------------------------------------------------------------------- part 2: regulariser
DISCRIMINATOR_FILES = {"unconditional D": ("models/policy_discriminator.keras", "notebooks/03_policy_gan.ipynb"),
                       "conditional D": ("models/conditional/cgan_det_{size}_discriminator.keras",
                                         "notebooks/06_conditional_generators.ipynb")}


def regulariser_ready(input_dir, size):
    """(ready, reasons): whether the learner has the regulariser hook and both discriminators are saved."""
    from helpers.learners.a2c.train import A2CSettings
    from helpers.paths import repo_path

    reasons = []
    if "disc_lambda" not in A2CSettings.__dataclass_fields__:
        reasons.append("helpers/learners/a2c/train.py has no discriminator regulariser (A2CSettings.disc_lambda)")
    for name, (path, producer) in DISCRIMINATOR_FILES.items():
        if not repo_path(f"{input_dir}/{path.format(size=size)}").exists():
            reasons.append(f"{name} is not saved: {producer} must save it as {path.format(size=size)}")
    return not reasons, reasons


def load_discriminators(input_dir, size, maps):
    """{name: learner inputs} of both discriminators (the conditional one given each target map)."""
    from helpers.experiments.conditional.data import task_planes
    from helpers.generators.gans import load_generator
    from helpers.learners.a2c.regulariser import learner_inputs

    files = {k: f"{input_dir}/{p.format(size=size)}" for k, (p, _) in DISCRIMINATOR_FILES.items()}
    return {"unconditional D": learner_inputs(load_generator(require(files["unconditional D"]))),
            "conditional D": learner_inputs(load_generator(require(files["conditional D"])), task_planes(maps))}


def regularised_runs(maps, seeds, settings, discriminators, lambdas, setting_name, workers=1, progress=None):
    """Standard A2C (no warm start) with the regulariser of each discriminator at each lambda, on every
    map with the run seeds ``seeds`` (n_maps, runs); one row per run."""
    from dataclasses import replace

    from helpers.learners.a2c.train import train_a2c
    from helpers.env.frozenlake import tables_from_maps

    n_maps, reps = seeds.shape
    map_idx, rep_idx = np.repeat(np.arange(n_maps), reps), np.tile(np.arange(reps), n_maps)
    tables = tables_from_maps(maps[map_idx])
    frames = []
    for d_name, (w, sizes, biases) in discriminators.items():
        rows = biases[map_idx] if len(biases) == n_maps else biases
        for lam in lambdas:
            res = train_a2c(tables, seeds[map_idx, rep_idx], replace(settings, disc_lambda=float(lam)),
                            discriminator=(w, sizes, rows), workers=workers, progress=progress)
            frames.append(pd.DataFrame({"setting": setting_name, "discriminator": d_name, "lambda": lam, "map": map_idx,
                                        "rep": rep_idx, "episodes": res.episodes, "solved": res.solved,
                                        "diverged": res.diverged}))
    return pd.concat(frames, ignore_index=True)


def chosen_lambdas(sweep, cap):
    """Per (setting, discriminator): the lambda with the lowest restricted mean on the sweep maps
    (ties to the smaller lambda), and the sweep table."""
    table = sweep.groupby(["setting", "discriminator", "lambda"]).apply(
        lambda g: pd.Series({"runs": len(g), "solved rate": g.solved.mean(),
                             "restricted mean episodes": stats.restricted_mean(g.episodes, g.solved, cap)}),
        include_groups=False)
    best = table.reset_index().sort_values(["restricted mean episodes", "lambda"]).groupby(
        ["setting", "discriminator"]).first()["lambda"]
    return best, table


def regulariser_tests(evaluation, standard, n_boot, seed):
    """Each (setting, discriminator) at its chosen lambda against standard A2C on the same maps and run
    seeds; Holm over all of them."""
    rows = []
    for (s, d), g in evaluation.groupby(["setting", "discriminator"], sort=False):
        both = pd.concat([g.assign(arm="regularised"), standard[standard.setting == s].assign(arm="standard")])
        row = compare(both, "regularised", "standard", n_boot, seed, label="arm")
        rows.append({**row, "comparison": f"{s}: {d} (lambda {g['lambda'].iloc[0]:g}) vs standard"})
    table = pd.DataFrame(rows).set_index("comparison")
    for col in ("sign-flip p", "log-rank p"):
        table[f"{col} (Holm)"] = stats.adjust(table[col].to_dict(), list(table.index)).to_numpy()
    return table
