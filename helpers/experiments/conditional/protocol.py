"""The protocol of notebook 06, as a few calls: training sets, evaluation maps, models,
samples from every source, the metrics table, the data curve and the goals."""
import time

import numpy as np
import pandas as pd

from helpers.generators import conditional as C
from helpers.experiments.conditional import data as cd
from helpers.experiments.conditional import metrics as cm

GENERATOR_FAMILIES = ("cgan_det", "cgan_stoch", "cvae", "vae")
LABELS = {
    "cgan_det": "cGAN", "cgan_stoch": "cGAN (trained through samples)", "cvae": "cVAE", "vae": "VAE (unconditional)",
    "supervised": "supervised",
}


def training_sets(sizes, collect_seed, data_dir, q_episodes=2000, reuse_dir=None):
    """{n: training set} collected with seed collect_seed + n, or loaded if ``data_dir`` (or, read-only,
    ``reuse_dir``) holds ``models/conditional_data/tasks_<n>.npz`` made with the same settings."""
    name = "models/conditional_data/tasks_{}.npz"
    return {n: cd.collected_set(n, collect_seed + n, path=f"{data_dir}/{name.format(n)}", q_episodes=q_episodes,
                                reuse=None if reuse_dir is None else f"{reuse_dir}/{name.format(n)}")
            for n in sizes}


def evaluation_maps(n_heldout, n_validation, exclude, seed_base):
    """(held-out maps, edges), (validation maps, edges): disjoint, and unlike any map in ``exclude``."""
    held = cd.fresh_maps(n_heldout // 4, exclude, seed_base)
    val = cd.fresh_maps(n_validation // 4, np.concatenate([exclude, held[0]]), seed_base + 500_000)
    return held, val


def model_settings(common, per_kind):
    """{family: CondSettings}: ``common`` fields for all, ``per_kind[family]`` on top."""
    kinds = {"cgan_det": ("cgan", "deterministic"), "cgan_stoch": ("cgan", "stochastic"),
             "cvae": ("cvae", "deterministic"), "vae": ("vae", "deterministic"),
             "supervised": ("supervised", "stochastic")}
    return {f: C.CondSettings(name=f, kind=k, head=h, **{**common, **per_kind.get(f, {})})
            for f, (k, h) in kinds.items()}


def train(settings, data, seed, progress=None):
    """Fit one model on one training set (optimal policies as targets)."""
    return C.fit(settings, cd.task_planes(data["maps"]), cd.one_hot(data["policy"]),
                 cd.decision_states(data["maps"]), seed, progress)


def save_models(fitted, data_dir):
    """Save every fitted model as ``models/conditional/<family>_<n>.keras`` under ``data_dir``, and each
    cGAN's discriminator beside it as ``<family>_<n>_discriminator.keras`` (notebook 07 regularises an
    actor with it). Returns {(family, n): the generator's path}."""
    paths = {}
    for (family, n), f in fitted.items():
        paths[(family, n)] = C.save_model(f.generator, f"{data_dir}/models/conditional/{family}_{n}.keras")
        if f.discriminator is not None:
            C.save_model(f.discriminator, f"{data_dir}/models/conditional/{family}_{n}_discriminator.keras")
    return paths


def heads_of(family):
    """The heads a family is judged with: a VAE and the supervised net give both from one model."""
    return {"cgan_det": ("deterministic",), "cgan_stoch": ("stochastic",)}.get(family, C.HEADS)


def source_name(family, head):
    if family == "supervised":
        return "supervised (argmax)" if head == "deterministic" else "supervised (sampled softmax)"
    return f"{LABELS[family]}, {head} head"


def model_samples(fitted, family, maps, k, seed):
    """{source name: (m, k, 64) samples} of one fitted model, one entry per head."""
    tasks = cd.task_planes(maps)
    return {source_name(family, h): C.sample_policies(fitted.generator, tasks, k, seed, head=h) for h in heads_of(family)}


def baseline_samples(maps, edges, data, k, seed):
    """{source: samples} of the non-generative baselines built on one training set."""
    return {
        "nearest neighbour": cm.nearest_neighbour_policies(maps, data["maps"], data["policy"], k),
        "real policy, same goal edge": cm.same_edge_policies(edges, data["goal_edge"], data["policy"], k, seed),
    }


def score(samples, maps, edges, train_policies, n_boot, seed, **labels):
    """Bootstrap summary rows of several sources (nearest neighbour counted as ranked)."""
    rows = []
    for name, pols in samples.items():
        frame = cm.per_map(pols, maps, edges, train_policies, ranked=name == "nearest neighbour")
        rows.append(cm.summary_row(frame, n_boot, seed, source=name, **labels))
    return rows


def validation_choice(fitted, maps, k, seed):
    """The family whose best head has the highest solve-alone rate on the validation maps,
    and that rate per source."""
    rates = {}
    for family, f in fitted.items():
        for name, pols in model_samples(f, family, maps, k, seed).items():
            rates[(family, name)] = cm.solve_alone(pols, maps).mean()
    best = max(rates, key=rates.get)[0]
    return best, pd.Series({name: r for (_, name), r in rates.items()}, name="validation solve alone")


def data_curve(table, sources, metrics=("solve alone", "any of k", "distinct solving routes")):
    """Long table of ``metrics`` against training-set size for ``sources``."""
    part = table[table["source"].isin(sources) & table["train tasks"].notna()]
    rows = []
    for _, r in part.iterrows():
        for m in metrics:
            rows.append({"source": r["source"], "train tasks": int(r["train tasks"]), "metric": m,
                         "mean": r[m], "low": r[f"{m} low"], "high": r[f"{m} high"]})
    return pd.DataFrame(rows)


def display_table(table, metrics=cm.METRICS):
    """The metrics table as 'mean [low, high]' strings, one row per source and size."""
    out = table[["source", "train tasks"]].copy()
    out["train tasks"] = out["train tasks"].map(lambda n: "-" if pd.isna(n) else str(int(n)))
    for m in metrics:
        out[m] = [f"{a:.3f} [{lo:.3f}, {hi:.3f}]" if pd.notna(a) else "-"
                  for a, lo, hi in zip(table[m], table[f"{m} low"], table[f"{m} high"])]
    return out.set_index(["source", "train tasks"])


class Timer:
    """Wall-clock seconds per named stage."""

    def __init__(self):
        self.seconds = {}

    def __call__(self, name):
        timer = self

        class Stage:
            def __enter__(self):
                self.start = time.perf_counter()

            def __exit__(self, *exc):
                timer.seconds[name] = timer.seconds.get(name, 0.0) + time.perf_counter() - self.start

        return Stage()

    def table(self):
        return pd.Series(self.seconds, name="seconds").round(1)


def value(table, source, metric, n=None):
    """(mean, low, high) of one metric of one source (at training size ``n``, if given)."""
    rows = table[(table["source"] == source) & ((table["train tasks"] == n) if n is not None else True)]
    if rows.empty:
        return None
    r = rows.iloc[0]
    return r[metric], r[f"{metric} low"], r[f"{metric} high"]


def fmt(v, pct=True):
    if v is None:
        return "n/a"
    return f"{v[0]:.1%} [{v[1]:.1%}, {v[2]:.1%}]" if pct else f"{v[0]:.2f} [{v[1]:.2f}, {v[2]:.2f}]"


def findings(table, goals, best, largest):
    """Plain sentences built from the metrics and goals tables."""
    at = table[table["train tasks"] == largest]
    gens = [s for s in at["source"] if any(s.startswith(LABELS[f] + ",") for f in GENERATOR_FAMILIES)]
    top = at[at["source"].isin(gens)].sort_values("solve alone", ascending=False)["source"].iloc[0]
    lines = [f"With {largest} training tasks the best generator on held-out maps is {top}: single samples solve "
             f"{fmt(value(table, top, 'solve alone', largest))}, against {fmt(value(table, 'supervised (argmax)', 'solve alone', largest))} "
             f"for the supervised network, {fmt(value(table, 'nearest neighbour', 'solve alone', largest))} for the nearest neighbour, "
             f"{fmt(value(table, 'real policy, same goal edge', 'solve alone', largest))} for a real policy of the same goal edge and "
             f"{fmt(value(table, 'unconditional GAN (notebook 03)', 'solve alone'))} for notebook 03's unconditional GAN."]
    lines.append(f"At least one of its 10 samples solves {fmt(value(table, top, 'any of k', largest))} of the maps "
                 f"(supervised softmax sampled 10 times: {fmt(value(table, 'supervised (sampled softmax)', 'any of k', largest))}); "
                 f"its samples follow {fmt(value(table, top, 'distinct solving routes', largest), pct=False)} distinct solving routes "
                 f"per map (the supervised argmax at most 1, the oracle "
                 f"{fmt(value(table, 'oracle (optimal on the held-out map)', 'distinct solving routes'), pct=False)}).")
    for g in gens:
        lines.append(f"  {g}: solve alone {fmt(value(table, g, 'solve alone', largest))}, any of 10 "
                     f"{fmt(value(table, g, 'any of k', largest))}, safe states {fmt(value(table, g, 'safe states', largest))}, "
                     f"diversity {fmt(value(table, g, 'diversity', largest), pct=False)}, novelty {fmt(value(table, g, 'novelty', largest), pct=False)}.")
    curve = [s for s in table["source"].unique() if s.startswith(LABELS[best] + ",")]
    for s in curve + ["supervised (argmax)"]:
        pts = table[table["source"] == s].sort_values("train tasks")
        lines.append(f"Data curve, {s}: solve alone " + ", ".join(
            f"{r['solve alone']:.1%} with {int(r['train tasks'])}" for _, r in pts.iterrows()) + " tasks.")
    for n in sorted(table["train tasks"].dropna().unique()):
        part = table[(table["train tasks"] == n) & table["source"].isin(gens + curve)]
        if part.empty:
            continue
        g = part.loc[part["solve alone"].idxmax()]
        sup = value(table, "supervised (argmax)", "solve alone", n)
        overlap = g["solve alone low"] <= sup[2] and sup[1] <= g["solve alone high"]
        lines.append(f"With {int(n)} tasks, {g['source']} against the supervised argmax: {g['solve alone']:.1%} vs "
                     f"{sup[0]:.1%}; the 95% intervals {'overlap' if overlap else 'do not overlap'}.")
    met = goals[goals["met"]]["goal"].tolist()
    missed = goals[~goals["met"]]["goal"].tolist()
    lines.append(f"Goals met: {'; '.join(met) if met else 'none'}. Not met: {'; '.join(missed) if missed else 'none'}.")
    return lines


def goals_sentence(goals):
    """The README's finding on notebook 06: which of the issue's goals (06_conditional_goals.csv)
    were met and which were not, each with its source and measured value against its target."""
    rows = goals[["goal", "source", "measured", "target", "met"]].itertuples(index=False)
    described = [(f"{g} ({s}: {m:.3f} against {t:.3f})", ok) for g, s, m, t, ok in rows]
    met = [text for text, ok in described if ok]
    missed = [text for text, ok in described if not ok]
    return f"met: {'; '.join(met) or 'none'}. Not met: {'; '.join(missed) or 'none'}."


def results_markdown(results_dir, n_heldout, k_samples):
    """The README results section of notebook 06, rendered from its saved tables (``n_heldout`` and
    ``k_samples``: the notebook's parameters of the run that made them)."""
    from helpers.artifacts import load_csv

    table = load_csv(f"{results_dir}/06_conditional_metrics.csv")
    goals = load_csv(f"{results_dir}/06_conditional_goals.csv")
    shown = display_table(table, ("solve alone", "any of k", "safe states", "diversity", "distinct solving routes"))
    lines = [f"### Notebook 06: task-conditioned policy generators on {n_heldout} held-out maps",
             "", f"Mean [95% bootstrap interval over maps]; {k_samples} samples per map; solve = reach G from S "
             f"within {cm.MAX_STEPS} steps. Per-source tables: `results/06_conditional_*.csv`; the models, the "
             "choice of the best family and the figures: `results/06_conditional_generators.ipynb`.", "",
             "| source | train tasks | " + " | ".join(shown.columns) + " |",
             "|---|---|" + "---|" * len(shown.columns)]
    for (source, n), row in shown.iterrows():
        lines.append(f"| {source} | {n} | " + " | ".join(row) + " |")
    lines += ["", "| goal (issue 11) | target | measured | source | met |", "|---|---|---|---|---|"]
    for _, g in goals.iterrows():
        lines.append(f"| {g['goal']} | {g['target']:.3f} | {g['measured']:.3f} | {g['source']} | "
                     f"{'yes' if g['met'] else '**no**'} |")
    return "\n".join(lines)
