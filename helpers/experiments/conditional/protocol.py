"""The reusable steps of notebook 06's protocol: the settings, training, saving and sampling of each
generator family, the registry of baselines (:data:`BASELINES`), one source's scored row, the comparison
families (:data:`FAMILIES`, records of :mod:`helpers.comparison`) and the generation goal, the data curve
and the display of the metrics table. The notebook holds the loops over them.

The generators (TensorFlow) are imported by the functions that build, train, save or sample them, so
that the comparisons, goals and tables load without TensorFlow (the fast tests of ``make check``)."""

import tempfile
import time
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Callable, NamedTuple

import pandas as pd

from helpers import comparison as cmp
from helpers.artifacts import load_csv
from helpers.experiments.conditional import data as cd, metrics as cm
from helpers.markdown import claim, frame_markdown, record_table
from helpers.paths import repo_path

GENERATOR_FAMILIES = ("cgan_det", "cgan_stoch", "cvae", "cvae_prior", "vae")
CONDITIONAL = ("cgan_det", "cgan_stoch", "cvae", "cvae_prior")
# the same-build supervised baseline of each conditional family: its networks on the task with the latent and
# the adversary (or the encoder) removed, trained on cross-entropy only with the same optimiser and budget; a
# learned prior's trunk is part of them (it feeds z to the policy net: C.build_prior_supervised)
SAME_BUILD = {
    "cgan_det": "same_build_cgan",
    "cgan_stoch": "same_build_cgan",
    "cvae": "same_build_cvae",
    "cvae_prior": "same_build_cvae_prior",
}
SUPERVISED = ("supervised", *dict.fromkeys(SAME_BUILD.values()))
MEAN_Z = ("cvae_prior",)  # families also scored with z at the prior's mean (nothing sampled; no training)
LABELS = {
    "cgan_det": "cGAN",
    "cgan_stoch": "cGAN (trained through samples)",
    "cvae": "cVAE",
    "cvae_prior": "cVAE, learned prior",
    "vae": "VAE (unconditional)",
    "supervised": "supervised 2x1024 ReLU MLP",
    "same_build_cgan": "supervised, cGAN build",
    "same_build_cvae": "supervised, cVAE build",
    "same_build_cvae_prior": "supervised, cVAE build with the prior's trunk",
}
TRUNKS = {"mlp": "", "fcn": " [FCN]", "vin": " [VIN]"}


def model_key(family, arch="mlp"):
    """A model's name in the tables and its file name stem: the family, with ``_<arch>`` for a conv trunk."""
    return family if arch == "mlp" else f"{family}_{arch}"


def split_key(key):
    """(family, arch) of a :func:`model_key`."""
    family, _, arch = key.rpartition("_")
    return (family, arch) if arch in ("fcn", "vin") else (key, "mlp")


def baseline_of(key):
    """The same-build baseline's key of a conditional generator's key (None for any other model)."""
    family, arch = split_key(key)
    return model_key(SAME_BUILD[family], arch) if family in SAME_BUILD else None


def model_settings(common, per_kind, trunks=None, conv_families=None):
    """{model key: CondSettings}: ``common`` fields for all, ``per_kind[family]`` on top (``cvae_prior`` is the
    cVAE's settings with the learned prior, so it shares the cVAE's budget and baseline); each same-build
    baseline is its generator's settings with kind "supervised"; ``trunks`` {arch: fields}: the families
    ``conv_families[arch]`` (default: every conditional family) and their baselines again on that conv
    trunk, with those fields on top."""
    from helpers.generators import conditional as C

    kinds = {
        "cgan_det": ("cgan", "deterministic"),
        "cgan_stoch": ("cgan", "stochastic"),
        "cvae": ("cvae", "deterministic"),
        "vae": ("vae", "deterministic"),
    }
    out = {
        f: C.CondSettings(name=f, kind=k, head=h, **{**common, **per_kind.get(f, {})}) for f, (k, h) in kinds.items()
    }
    out["cvae_prior"] = replace(
        out["cvae"], name="cvae_prior", prior="learned"
    )  # p(z | task), else the cVAE's settings
    out["supervised"] = C.CondSettings(
        name="supervised",
        kind="supervised",
        head="stochastic",
        arch="relu_mlp",
        **{**common, **per_kind.get("supervised", {})},
    )
    for arch, fields in {"mlp": {}, **(trunks or {})}.items():
        for family in CONDITIONAL if arch == "mlp" else (conv_families or {}).get(arch, CONDITIONAL):
            key, base = model_key(family, arch), baseline_of(model_key(family, arch))
            out[key] = replace(out[family], name=key, arch=arch, **fields)
            if base not in out:
                out[base] = replace(out[key], name=base, kind="supervised", head="stochastic")
    return out


def with_passes(settings, n_tasks, passes):
    """``settings`` with at least ``passes`` passes over ``n_tasks`` training tasks: its iterations, or
    ceil(passes * n_tasks / batch_size) where that is more (the data curve: a fixed number of iterations
    gives a larger training set fewer passes over it)."""
    return replace(settings, iterations=max(settings.iterations, -(-passes * n_tasks // settings.batch_size)))


def targets_of(data, tie_break):
    """The training targets of a collected set: its stored shortest-path policies with random tie-breaks,
    or the ones of one fixed rule (the lowest-index optimal action)."""
    return data["policy"] if tie_break == "random" else cd.optimal_policies(data["maps"], 0, tie_break=tie_break)


def train(settings, data, seed, progress=None, tie_break="random"):
    """Fit one model on one training set (shortest-path policies with ``tie_break`` as targets)."""
    from helpers.generators import conditional_training as CT

    return CT.fit(
        settings,
        cd.task_planes(data["maps"]),
        cd.one_hot(targets_of(data, tie_break)),
        cd.decision_states(data["maps"]),
        seed,
        progress,
    )


def train_many(jobs, seed, workers=1, progress=None):
    """{name: Fitted} for ``jobs`` {name: (settings, training set, tie_break)}, each as :func:`train`.

    ``workers`` > 1 trains that many models at once, each job in the main thread of its own spawned process
    (a model travels back as its reproducible .keras archive). A model's weights depend only on its
    settings, data and seed, not on what else its process trained, so the models are the same bit for bit
    whatever ``workers`` is (tests/generators/test_conditional_generators.py); only the progress bars need ``workers`` = 1.
    Not Dask: Keras draws the seeds of its initialisers from Python's global ``random``, which a Dask
    worker's event-loop thread also draws from while the task thread builds the model, so a Dask worker
    gives weights that vary from run to run (measured: 3 different initial weights in 4 runs).
    The jobs go to the workers most iterations first (longest first: the last job to start is a short
    one, so no worker idles long at the end); the result keeps the order of ``jobs``. The worker processes
    are kept for the next call (:func:`_pool`), so each imports TensorFlow once per notebook, not once per call."""
    if workers <= 1:
        return {name: train(s, data, seed, progress, rule) for name, (s, data, rule) in jobs.items()}
    from helpers.generators import conditional_training as CT

    names = sorted(jobs, key=lambda name: -jobs[name][0].iterations)  # stable: ties in the order of jobs
    units = [(jobs[name][0], jobs[name][1], seed, jobs[name][2]) for name in names]
    results = dict(zip(names, _pool(workers).map(_train_unit, units)))
    return {
        name: CT.Fitted(
            _from_archive(archives["generator"]),
            jobs[name][0],
            history,
            seconds,
            _from_archive(archives["discriminator"]) if "discriminator" in archives else None,
            archives,
        )
        for name, (archives, history, seconds) in ((name, results[name]) for name in jobs)
    }


_POOLS = {}  # workers -> the spawned pool of train_many, kept for the life of the process


def _pool(workers):
    """The spawned process pool of ``workers`` processes, made at its first use and reused after (a worker's
    models do not depend on what it trained before: :func:`train_many`); it ends with the process."""
    if workers not in _POOLS:
        import atexit
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        _POOLS[workers] = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
        atexit.register(_POOLS[workers].shutdown)  # ended before the interpreter tears its modules down
    return _POOLS[workers]


def _train_unit(unit):
    """One job of :func:`train_many` in a worker: ({"generator": archive[, "discriminator": archive]},
    history, seconds)."""
    settings, data, seed, rule = unit
    f = train(settings, data, seed, None, rule)
    archives = {"generator": _archive(f.generator)}
    if f.discriminator is not None:
        archives["discriminator"] = _archive(f.discriminator)
    return archives, f.history, f.seconds


def _archive(model):
    """The bytes of ``model`` saved as a reproducible .keras archive."""
    from helpers.generators.gans import save_generator

    with tempfile.TemporaryDirectory() as folder:
        return Path(save_generator(model, Path(folder) / "model.keras")).read_bytes()


def _from_archive(blob):
    """The model whose .keras archive is ``blob``."""
    from helpers.generators.gans import load_generator

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "model.keras"
        path.write_bytes(blob)
        return load_generator(path)


def save_models(fitted, data_dir):
    """Save every fitted model as ``models/conditional/<key>_<n>.keras`` under ``data_dir``, and each
    cGAN's discriminator beside it as ``<key>_<n>_discriminator.keras`` (notebook 07 regularises an
    actor with it), then delete every other ``.keras`` file of that folder: a model an earlier run
    trained (another data curve, another roster) must not sit beside this run's as if it were one of
    them. Returns {(key, n): the generator's path}."""
    paths, written = {}, set()
    for (key, n), f in fitted.items():
        stem = f"{data_dir}/models/conditional/{key}_{n}"
        paths[(key, n)] = write_model(f, "generator", f"{stem}.keras")
        written.add(Path(paths[(key, n)]).name)
        if f.discriminator is not None:
            written.add(Path(write_model(f, "discriminator", f"{stem}_discriminator.keras")).name)
    for old in repo_path(Path(data_dir, "models", "conditional")).glob("*.keras"):
        if old.name not in written:
            old.unlink()
    return paths


def write_model(fitted, which, path):
    """Save ``fitted``'s generator or discriminator at ``path``: the archive made where it was trained,
    if it came from another process (:func:`train_many`), else the model itself."""
    if fitted.archives is None:
        from helpers.generators.gans import save_generator

        return save_generator(getattr(fitted, which), path)
    from helpers.artifacts import atomic_path

    with atomic_path(path) as tmp:
        Path(tmp).write_bytes(fitted.archives[which])
    return path


IN_USE_ROLES = {
    "cvae": ("cvae", "cvae_prior"),
    "cgan": ("cgan_det",),
}  # notebooks 07 and 09's generators: their families here


def in_use_keys(labels):
    """{role: model key} of the models notebooks 07 and 09 use: for each role of :data:`IN_USE_ROLES`,
    the trunk of its families whose deterministic (argmax) head solves the most validation maps alone
    (rows of ``labels`` with the targets the model was trained on; ties to the first row), and as
    "supervised" the same-build baseline of the chosen cVAE."""
    rows = labels[labels["trained on"] & labels["source"].str.endswith("deterministic head")]
    keys = {}
    for role, families in IN_USE_ROLES.items():
        part = rows[[split_key(m)[0] in families for m in rows["model"]]]
        keys[role] = part.loc[part["validation solve alone"].idxmax(), "model"]
    keys["supervised"] = baseline_of(keys["cvae"])
    return keys


def save_in_use(keys, size, data_dir):
    """Write ``models/conditional/in_use_<size>.csv`` (columns role, model) under ``data_dir``: the
    {role: model key} of :func:`in_use_keys`, read by helpers.experiments.in_use.load_models."""
    from helpers.artifacts import save_csv

    return save_csv(
        f"{data_dir}/models/conditional/in_use_{size}.csv",
        pd.DataFrame({"role": list(keys), "model": list(keys.values())}),
    )


def heads_of(key):
    """The heads a model is judged with: a VAE and a supervised net give both from one model."""
    from helpers.generators import conditional as C

    return {"cgan_det": ("deterministic",), "cgan_stoch": ("stochastic",)}.get(split_key(key)[0], C.HEADS)


def source_name(key, head, mean_z=False):
    """The metrics table's name of a model's samples through one head ("cVAE [VIN], deterministic head"), or
    with z at the prior's mean (``mean_z``)."""
    family, arch = split_key(key)
    label = LABELS[family] + TRUNKS[arch]
    if family in SUPERVISED:
        return f"{label} ({'argmax' if head == 'deterministic' else 'sampled softmax'})"
    return f"{label}, {head} head" + (", z at the prior's mean" if mean_z else "")


def model_samples(fitted, key, maps, k, seed, mean_z=False):
    """{source name: (m, k, S) samples} of one fitted model, one entry per head; ``mean_z``: also each head
    with z at the prior's mean, for the families of :data:`MEAN_Z`."""
    from helpers.generators import conditional as C

    tasks = cd.task_planes(maps)
    zs = (False, True) if mean_z and split_key(key)[0] in MEAN_Z else (False,)
    heads = tuple(heads_of(key))
    out = {}
    for m in zs:
        by_head = C.sample_policies(fitted.generator, tasks, k, seed, head=heads, noise_scale=float(not m))
        out.update({source_name(key, h, m): by_head[h] for h in heads})
    return out


FAMILIES = {  # notebook 06's comparison families and the endpoint each was declared as
    "same-build, solve alone": "primary",
    "what generation adds": "secondary",
    "against the 2x1024 ReLU MLP, solve alone": "secondary",
    "confirmation maps, solve alone": "primary",
    "what sampling z costs, solve alone": "exploratory",  # added after the outside check of the learned prior
}
BY_DESIGN = (
    "against the 2x1024 ReLU MLP, solve alone",
    "what sampling z costs, solve alone",
)  # another build, as declared
GOAL_MARGIN = 0.01  # the generation goal: a generator beats its same-build baseline by one point of solve alone


def same_build_pairs(keys):
    """[(arm model, arm source, baseline model, baseline source)]: each head of each conditional generator of
    ``keys`` against the same head of its same-build baseline."""
    return [
        (k, source_name(k, h), baseline_of(k), source_name(baseline_of(k), h))
        for k in keys
        if baseline_of(k)
        for h in heads_of(k)
    ]


def sampling_pairs(keys):
    """[(model, source, model, source with z at the prior's mean)] of each head of the :data:`MEAN_Z` models."""
    return [
        (k, source_name(k, h), k, source_name(k, h, mean_z=True))
        for k in keys
        if split_key(k)[0] in MEAN_Z
        for h in heads_of(k)
    ]


def compare_pairs(per_map, pairs, size, outcome, family, map_set="held-out", **options):
    """The records (:func:`helpers.comparison.paired`, endpoint from :data:`FAMILIES`) of ``pairs`` (as
    :func:`same_build_pairs`) on ``outcome`` of the per-map tables ``per_map[(source, size)]``; ``options``:
    n_boot, seed, n_resamples, runs_per_map."""
    return [
        cmp.paired(
            per_map[(a, size)][outcome],
            per_map[(b, size)][outcome],
            outcome=outcome,
            arm=a,
            baseline=b,
            family=family,
            endpoint=FAMILIES[family],
            **options,
            **{"train tasks": size, "map set": map_set, "arm model": am, "baseline model": bm},
        )
        for am, a, bm, b in pairs
    ]


def same_build(rows):
    """Per comparison row: whether its baseline model is its arm model's same-build baseline (:func:`baseline_of`)."""
    return pd.Series(
        [baseline_of(a) == b for a, b in zip(rows["arm model"], rows["baseline model"])], index=rows.index, dtype=bool
    )


def generation_verdict(row, margin=GOAL_MARGIN, alpha=cmp.ALPHA):
    """The generation goal on one row of the primary family, as declared: "met" when the generator is higher than its
    same-build baseline (interval above 0, Holm p < ``alpha``) by at least ``margin``, else "not met"; "not judged"
    when its baseline is not the generator's same build."""
    if baseline_of(row["arm model"]) != row["baseline model"]:
        return "not judged"
    higher = cmp.verdict(row["low"], row["high"], row["Holm p"], alpha) == "higher"
    return "met" if higher and row["estimate"] >= margin else "not met"


def generation_goal(rows, margin=GOAL_MARGIN, alpha=cmp.ALPHA):
    """The generation goal over the rows of the primary family: ("met" if a row is (:func:`generation_verdict`),
    else "not met"; the row it is decided on: the met row, else the judged row, of the largest estimate)."""
    words = pd.Series(
        [generation_verdict(r, margin, alpha) for _, r in rows.iterrows()], index=rows.index, dtype=object
    )
    met = rows[words == "met"]
    return ("met" if len(met) else "not met"), (met if len(met) else rows[words != "not judged"]).sort_values(
        "estimate"
    ).iloc[-1]


class Baseline(NamedTuple):
    """A non-generative source built on one training set: ``policies(maps, goal_edges, train, k, seed)``
    gives (m, k, S) policies for the held-out maps from ``train`` (a dict of ``data.collected_set``);
    ``ranked``: they come nearest first and only the first counts toward *solve alone* (the baseline
    it stands for uses one policy), else every sample does."""

    policies: Callable
    ranked: bool


BASELINES = {  # name: how its policies are made, how they are scored (a new baseline is one entry)
    "nearest neighbour": Baseline(
        lambda maps, edges, train, k, seed: cm.nearest_neighbour_policies(maps, train["maps"], train["policy"], k),
        ranked=True,
    ),
    "real policy, same goal edge": Baseline(
        lambda maps, edges, train, k, seed: cm.same_edge_policies(edges, train["goal_edge"], train["policy"], k, seed),
        ranked=False,
    ),
}


def score(policies, maps, edges, train_policies, n_boot, seed, ranked=False, max_steps=cm.MAX_STEPS, **labels):
    """One bootstrap summary row (labels, then every metric's mean / low / high) of one source's
    (m, k, S) ``policies`` on the held-out maps, a solve within ``max_steps`` moves."""
    frame = cm.per_map(policies, maps, edges, train_policies, ranked=ranked, max_steps=max_steps)
    return cm.summary_row(frame, n_boot, seed, **labels)


def data_curve(table, sources, metrics=("solve alone", "any of k", "distinct solving routes")):
    """Long table (source, train tasks, metric, mean, low, high) of ``metrics`` against training-set size,
    the sources in the order given."""
    part = table[table["source"].isin(sources) & table["train tasks"].notna()]
    part = part.assign(order=part["source"].map({s: i for i, s in enumerate(sources)})).sort_values(
        ["order", "train tasks"], kind="stable"
    )
    return pd.DataFrame(
        [
            {
                "source": r["source"],
                "train tasks": int(r["train tasks"]),
                "metric": m,
                "mean": r[m],
                "low": r[f"{m} low"],
                "high": r[f"{m} high"],
            }
            for _, r in part.iterrows()
            for m in metrics
        ]
    )


TABLES = ("metrics", "goals", "comparisons", "data_curve", "failures", "confirmation", "overlap", "labels", "sizing")


def saved_tables(results_dir):
    """{name: the table 06_conditional_<name>.csv of ``results_dir``} over :data:`TABLES`, the comparisons with
    "same build": whether the row's baseline is its arm's same build (True for the :data:`BY_DESIGN` families)."""
    t = {name: load_csv(f"{results_dir}/06_conditional_{name}.csv") for name in TABLES}
    t["comparisons"]["same build"] = same_build(t["comparisons"]) | t["comparisons"]["family"].isin(BY_DESIGN)
    return t


def says(rows):
    """The sentences (:func:`helpers.markdown.claim`) of comparison rows of :func:`saved_tables`: shares in points,
    routes in routes; a row whose baseline is not the generator's same build is marked withdrawn."""

    def units(r):
        if r["outcome"] == "distinct solving routes":
            return dict(digits=".2f", unit=" routes")
        return dict(scale=100, digits=".1f", unit=" points")

    return " ".join(
        claim(r, **units(r))
        + (
            ""
            if r["same build"]
            else " Its baseline is not of the same build: withdrawn until the same-build control runs."
        )
        for _, r in rows.iterrows()
    )


def withdrawn(comp, family):
    """The sentence on the comparison rows whose baseline lacks part of the generator's networks (none: no
    sentence): how many, which same-build controls this run's tables lack, and the largest such row of ``family``."""
    odd = comp[~comp["same build"]]
    if not len(odd):
        return []
    absent = {baseline_of(m) for m in odd["arm model"]} - set(comp["baseline model"])
    missing = {LABELS[split_key(m)[0]] for m in absent}
    lacking = (
        f" ({', '.join(sorted(missing))}, on each trunk; with the arms of z at the prior's mean, not in this run's "
    )
    return [
        f"{len(odd)} rows compare a generator with a baseline that lacks part of its networks, not its same build: their "
        "claims about generation are withdrawn until the same-build control runs"
        + (lacking + "tables: not yet run at this scale)" if missing else "")
        + ". The largest in solve alone: "
        + says(odd[odd["family"] == family].nlargest(1, "estimate"))
    ]


def how_failures_end(failures, sources, train_tasks, map_sets):
    """One clause per map set: how the failing samples of each source end (hole, loop, out of steps) at
    ``train_tasks`` training tasks, as shares of its failing samples (rows of the ``failures`` table)."""
    rows = {(r["source"], r["train tasks"], r["map set"]): r for r in failures.to_dict("records")}

    def shares(source, map_set):
        f = rows.get((source, train_tasks, map_set))
        if f is None:
            return f"{source} not in this run's tables"
        return (
            f"{source} "
            + ", ".join(f"{f[f'share {o}']:.0%} {o}" for o in cm.OUTCOMES[1:])
            + f" of {f['failing samples']}"
        )

    return "; ".join(f"on the {m} maps, " + ", ".join(shares(s, m) for s in sources) for m in map_sets)


def findings_tables(t, max_steps=cm.MAX_STEPS):
    """The (title, markdown) tables of notebook 06's findings from :func:`saved_tables` (a solve within
    ``max_steps`` moves)."""
    curve, n = t["data_curve"], int(t["overlap"].set_index("maps").loc["held-out", "n"])
    curve = curve.assign(
        value=[f"{a:.3f} [{lo:.3f}, {hi:.3f}]" for a, lo, hi in zip(curve["mean"], curve["low"], curve["high"])]
    )
    shown = display_table(
        t["metrics"], ("solve alone", "any of k", "safe states", "diversity", "distinct solving routes")
    )
    shown.insert(0, "targets", t["metrics"]["targets"].to_numpy())
    return [
        (
            f"Metrics per source on {n} held-out maps: mean [95% bootstrap interval over maps], solve = reach G from S within "
            f"{max_steps} steps",
            frame_markdown(shown.reset_index().set_index("source")),
        ),
        (
            "Paired per-map differences, arm - baseline (shares, or routes), Holm within each family",
            record_table(
                t["comparisons"],
                ["arm", "baseline", "family", "outcome", "train tasks", "map set", "same build"],
                digits=".3f",
            ),
        ),
        ("The goals", frame_markdown(t["goals"].set_index("goal"), floatfmt=".4f")),
        (
            "The confirmation maps: mean [95% bootstrap interval over maps]",
            frame_markdown(
                display_table(t["confirmation"], ("solve alone", "any of k", "distinct solving routes"))
                .reset_index()
                .set_index("source")
            ),
        ),
        (
            "How failing samples end (shares of the failing samples)",
            frame_markdown(t["failures"].set_index("source"), floatfmt=".3f"),
        ),
        (
            "Tie-break rule of the training targets: validation solve alone",
            frame_markdown(t["labels"].set_index("source"), floatfmt=".3f"),
        ),
        (
            "Conv trunk sizes: validation solve alone of the cVAE-build supervised net",
            frame_markdown(t["sizing"].drop(columns="ms per iteration").set_index("trunk"), floatfmt=".3f"),
        ),
        (
            "Data curve: mean [95% interval] against training tasks",
            frame_markdown(
                curve.assign(row=curve["source"] + ": " + curve["metric"])
                .pivot_table(index="row", columns="train tasks", values="value", aggfunc="first", sort=False)
                .rename_axis(None)
            ),
        ),
    ]


def display_table(table, metrics=cm.METRICS):
    """The metrics table as 'mean [low, high]' strings, one row per source and size."""
    out = table[["source", "train tasks"]].copy()
    out["train tasks"] = out["train tasks"].map(lambda n: "-" if pd.isna(n) else str(int(n)))
    for m in metrics:
        out[m] = [
            f"{a:.3f} [{lo:.3f}, {hi:.3f}]" if pd.notna(a) else "-"
            for a, lo, hi in zip(table[m], table[f"{m} low"], table[f"{m} high"])
        ]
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
