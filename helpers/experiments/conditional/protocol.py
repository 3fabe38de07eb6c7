"""The reusable steps of notebook 06's protocol: the settings, training, saving and sampling of each
generator family, the registry of baselines (:data:`BASELINES`), one source's scored row, the data
curve and the display of the metrics table. The notebook holds the loops over them."""
import time
from contextlib import contextmanager
from typing import Callable, NamedTuple

import pandas as pd

from helpers.generators import conditional as C
from helpers.generators.gans import save_generator
from helpers.experiments.conditional import data as cd
from helpers.experiments.conditional import metrics as cm

GENERATOR_FAMILIES = ("cgan_det", "cgan_stoch", "cvae", "vae")
LABELS = {
    "cgan_det": "cGAN", "cgan_stoch": "cGAN (trained through samples)", "cvae": "cVAE", "vae": "VAE (unconditional)",
    "supervised": "supervised",
}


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
        paths[(family, n)] = save_generator(f.generator, f"{data_dir}/models/conditional/{family}_{n}.keras")
        if f.discriminator is not None:
            save_generator(f.discriminator, f"{data_dir}/models/conditional/{family}_{n}_discriminator.keras")
    return paths


def heads_of(family):
    """The heads a family is judged with: a VAE and the supervised net give both from one model."""
    return {"cgan_det": ("deterministic",), "cgan_stoch": ("stochastic",)}.get(family, C.HEADS)


def source_name(family, head):
    """The metrics table's name of a family's samples through one head ("cVAE, deterministic head")."""
    if family == "supervised":
        return "supervised (argmax)" if head == "deterministic" else "supervised (sampled softmax)"
    return f"{LABELS[family]}, {head} head"


def model_samples(fitted, family, maps, k, seed):
    """{source name: (m, k, 64) samples} of one fitted model, one entry per head."""
    tasks = cd.task_planes(maps)
    return {source_name(family, h): C.sample_policies(fitted.generator, tasks, k, seed, head=h) for h in heads_of(family)}


class Baseline(NamedTuple):
    """A non-generative source built on one training set: ``policies(maps, goal_edges, train, k, seed)``
    gives (m, k, 64) policies for the held-out maps from ``train`` (a dict of ``data.collected_set``);
    ``ranked``: they come nearest first and only the first counts toward *solve alone* (the baseline
    it stands for uses one policy), else every sample does."""

    policies: Callable
    ranked: bool


BASELINES = {  # name: how its policies are made, how they are scored (a new baseline is one entry)
    "nearest neighbour": Baseline(lambda maps, edges, train, k, seed: cm.nearest_neighbour_policies(
        maps, train["maps"], train["policy"], k), ranked=True),
    "real policy, same goal edge": Baseline(lambda maps, edges, train, k, seed: cm.same_edge_policies(
        edges, train["goal_edge"], train["policy"], k, seed), ranked=False),
}


def score(policies, maps, edges, train_policies, n_boot, seed, ranked=False, **labels):
    """One bootstrap summary row (labels, then every metric's mean / low / high) of one source's
    (m, k, 64) ``policies`` on the held-out maps."""
    return cm.summary_row(cm.per_map(policies, maps, edges, train_policies, ranked=ranked), n_boot, seed, **labels)


def data_curve(table, sources, metrics=("solve alone", "any of k", "distinct solving routes")):
    """Long table (source, train tasks, metric, mean, low, high) of ``metrics`` against training-set size."""
    part = table[table["source"].isin(sources) & table["train tasks"].notna()]
    return pd.DataFrame([{"source": r["source"], "train tasks": int(r["train tasks"]), "metric": m, "mean": r[m],
                          "low": r[f"{m} low"], "high": r[f"{m} high"]} for _, r in part.iterrows() for m in metrics])


def display_table(table, metrics=cm.METRICS):
    """The metrics table as 'mean [low, high]' strings, one row per source and size."""
    out = table[["source", "train tasks"]].copy()
    out["train tasks"] = out["train tasks"].map(lambda n: "-" if pd.isna(n) else str(int(n)))
    for m in metrics:
        out[m] = [f"{a:.3f} [{lo:.3f}, {hi:.3f}]" if pd.notna(a) else "-"
                  for a, lo, hi in zip(table[m], table[f"{m} low"], table[f"{m} high"])]
    return out.set_index(["source", "train tasks"])


class Timer:
    """Wall-clock seconds per named stage: ``with timer("train"): ...`` adds to ``timer.seconds["train"]``."""

    def __init__(self):
        self.seconds = {}

    @contextmanager
    def __call__(self, name):
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - start

    def table(self):
        return pd.Series(self.seconds, name="seconds").round(1)
