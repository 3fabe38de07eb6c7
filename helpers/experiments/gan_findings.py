"""What the GANs' numbers show (notebooks 02 and 03), as markdown computed from their tables, so
that a rerun with another seed or size cannot leave a stale sentence behind."""
import pandas as pd

from helpers.experiments.gan_eval import REWARD_BETTER, beaten

TAIL = 500  # iterations over which the end of training is summarised


def listing(items):
    """'a', 'a and b', 'a, b and c' (or 'none')."""
    items = list(items)
    return "none" if not items else items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def verdict_groups(table, gan, better, baselines=("resample", "independent")):
    """{baseline: metrics on which ``gan`` beats it}, {baseline: metrics on which it loses}."""
    column = f"{gan} vs baselines"
    judged = [m for m in table.index if better.get(m)]
    wins = {b: [m for m in judged if b in beaten(table.loc[m, column])] for b in baselines}
    losses = {b: [m for m in judged if b in worse_than(table.loc[m, column])] for b in baselines}
    return wins, losses


def worse_than(verdict_text):
    """The baselines a verdict string (:func:`helpers.experiments.gan_eval.verdict`) says the GAN is worse than."""
    for part in verdict_text.split("; "):
        if part.startswith("worse than "):
            return set(part[len("worse than "):].split(" and "))
    return set()


def end_of_training(history, tail=TAIL):
    """Mean discriminator accuracy on real and on fake rows over the last ``tail`` iterations, per setting."""
    last = history[history["iteration"] > history["iteration"].max() - tail]
    key = "setting" if "setting" in history else None
    groups = last.groupby(key) if key else [("", last)]
    return pd.DataFrame({name: {"real": g["d_acc_real"].mean(), "fake": g["d_acc_fake"].mean()} for name, g in groups}).T


def more_or_fewer(a, b, more="more", fewer="fewer", same="as many"):
    return more if a > b else fewer if a < b else same


# ----------------------------------------------------------------------------- notebook 02

def reward_gan_markdown(table, seeds, history, working, dissertation="GAN (dissertation)", seed=None):
    """Notebook 02's closing statement from its comparison ``table`` (metrics x sources, with
    verdict columns), the per-seed table ``seeds`` (variant, gan_seed, metrics) and the training
    ``history`` of both settings; ``working`` is the instance-noise setting's name."""
    w = f"GAN ({working})"
    t = table
    acc = end_of_training(history)
    d_real, d_fake = acc.loc["dissertation", "real"], acc.loc["dissertation", "fake"]
    edge = {k: t.loc["goal-on-edge rate", k] for k in (w, dissertation, "independent")}
    single = {k: t.loc["single-goal rate", k] for k in (w, dissertation)}
    goals = {k: int(t.loc["distinct goals", k]) for k in (w, dissertation, "training data")}
    gap = {k: t.loc["coverage gap (TV to 1/4 each)", k] for k in (w, dissertation)}
    multi = {k: t.loc["multi-peak rate", k] for k in (w, dissertation)}
    at = f" (GAN seed {seed})" if seed is not None else ""
    lines = [
        f"**Plain statement**, computed from the tables above{at}.",
        "",
        f"- *Dissertation setting.* Over the last {TAIL} iterations the discriminator is right on "
        f"{d_real:.0%} of real and {d_fake:.0%} of fake rows; its samples use {goals[dissertation]} distinct goal "
        f"cells against the training data's {goals['training data']}"
        + (" (a mode collapse: the discriminator wins and the generator covers few goals)."
           if goals[dissertation] < goals["training data"] / 2 and min(d_real, d_fake) > 0.9 else "."),
        f"- *Where goals go.* The sampled argmax lies on the border in {edge[w]:.0%} ({working}) and "
        f"{edge[dissertation]:.0%} (dissertation) of samples, against {edge['independent']:.0%} for the "
        "independent baseline.",
    ]
    for gan, name in ((w, working), (dissertation, "dissertation")):
        wins, losses = verdict_groups(t, gan, REWARD_BETTER)
        lines.append(f"- *{name}* beats the independent baseline on {listing(wins['independent'])}; it is worse "
                     f"than it on {listing(losses['independent'])}, and worse than resampling the training set on "
                     f"{listing(losses['resample'])}.")
    lines.append(
        f"- *The trade-off of instance noise.* Its single-goal rate is {single[w]:.2f} against {single[dissertation]:.2f} "
        f"at the dissertation's setting ({more_or_fewer(single[w], single[dissertation], 'higher', 'lower', 'equal')}), "
        f"its multi-peak rate {multi[w]:.2f} against {multi[dissertation]:.2f}; it proposes "
        f"{more_or_fewer(goals[w], goals[dissertation])} distinct goal cells ({goals[w]} against {goals[dissertation]}), "
        f"with a coverage gap of {gap[w]:.2f} against {gap[dissertation]:.2f} "
        f"({more_or_fewer(gap[dissertation], gap[w], 'more even', 'less even', 'as even')} edge shares).")
    lines += ["", "*Across GAN training seeds* (mean, and range over the seeds):", "", seeds_markdown(seeds)]
    return "\n".join(lines)


SEED_METRICS = ("single-goal rate", "multi-peak rate", "distinct goals", "coverage gap (TV to 1/4 each)")


def seeds_summary(seeds, metrics=SEED_METRICS):
    """Per variant and metric: mean, min and max over the GAN seeds."""
    return seeds.groupby("variant", sort=False)[list(metrics)].agg(["mean", "min", "max"])


def _fmt(metric, what="range"):
    if metric == "distinct goals":  # a count: its mean over seeds can be fractional
        return ".1f" if what == "mean" else ".0f"
    return ".2f"


def seeds_markdown(seeds, metrics=SEED_METRICS):
    """One line per variant: each metric's mean and range over the seeds."""
    summary = seeds_summary(seeds, metrics)
    n = seeds.groupby("variant", sort=False)["gan_seed"].nunique()
    out = []
    for variant, row in summary.iterrows():
        parts = [f"{m} {row[(m, 'mean')]:{_fmt(m, 'mean')}} ({row[(m, 'min')]:{_fmt(m)}} to {row[(m, 'max')]:{_fmt(m)}})"
                 for m in metrics]
        out.append(f"- `{variant}`, {n[variant]} seed{'s' if n[variant] != 1 else ''}: " + "; ".join(parts) + ".")
    return "\n".join(out)


# ----------------------------------------------------------------------------- notebook 03

def policy_gan_markdown(table, through_training, better):
    """Notebook 03's closing statement from its comparison ``table`` and the metrics ``through_training``
    (one row per snapshot iteration)."""
    t, g = table, "GAN"
    wins, losses = verdict_groups(t, g, better)
    none = through_training["share none"]
    first, last = none.index[0], none.index[-1]
    monotone = bool((none.diff().dropna() <= 0).all())
    shares = [t.loc[f"share {e}", g] for e in ("top", "bottom", "left", "right")]
    lines = [
        "**Plain statement**, computed from the tables above.",
        "",
        f"- *Copies and diversity.* {t.loc['exact copies', g]:.0%} of the samples copy a training policy; the nearest "
        f"training policy differs on {t.loc['novelty (mean)', g]:.0%} of the states on average; the samples' mutual "
        f"diversity is {t.loc['diversity', g]:.3f} against the training set's {t.loc['diversity', 'training data']:.3f}.",
        f"- *Structure through training.* The share of samples that reach no edge goes from {none.loc[first]:.0%} at "
        f"iteration {first} to {none.loc[last]:.0%} at iteration {last}"
        + (", falling at every snapshot." if monotone else ", not monotonically.")
        + f" Among samples with a direction, the four edges take {min(shares):.0%} to {max(shares):.0%} of all samples.",
        f"- *Against the baselines.* The GAN beats sampling each state's action independently on "
        f"{listing(wins['independent'])}; it is worse than resampling the training set on "
        f"{listing(losses['resample'])}.",
        f"- *Held-out maps.* Solve rates are {t.loc['held-out solve rate', g]:.3f} (GAN), "
        f"{t.loc['held-out solve rate', 'training data']:.3f} (the training policies themselves) and "
        f"{t.loc['held-out solve rate', 'independent']:.4f} (independent): a policy learned on one map walks into the "
        "holes of another, so none of these is a replacement for solving the map.",
    ]
    return "\n".join(lines)


# ----------------------------------------------------------------------------- README

def trade_off_sentence(table, seeds, working="instance-noise", dissertation="dissertation"):
    """The instance-noise trade-off in one sentence, from notebook 02's comparison ``table`` (one
    GAN seed) and its per-seed table ``seeds`` (every GAN seed)."""
    w, d = f"GAN ({working})", f"GAN ({dissertation})"
    mean = seeds.groupby("variant")[list(SEED_METRICS)].mean()
    lo, hi = seeds.groupby("variant")["distinct goals"].min(), seeds.groupby("variant")["distinct goals"].max()
    n = seeds.groupby("variant")["gan_seed"].nunique()
    gap_word = more_or_fewer(mean.loc[dissertation, "coverage gap (TV to 1/4 each)"],
                             mean.loc[working, "coverage gap (TV to 1/4 each)"], "more even", "less even", "as even")
    single, goals = table.loc["single-goal rate"], table.loc["distinct goals"]
    verdict = "is a trade-off, not a fix:" if (single[w] > single[d]) != (goals[w] > goals[d]) else "compares as follows:"
    multi = more_or_fewer(mean.loc[working, "multi-peak rate"], mean.loc[dissertation, "multi-peak rate"])
    return (
        f"Instance noise (`{working}`) {verdict} its single-goal rate is "
        f"{more_or_fewer(table.loc['single-goal rate', w], table.loc['single-goal rate', d], 'higher', 'lower', 'equal')} "
        f"({table.loc['single-goal rate', w]:.2f} against {table.loc['single-goal rate', d]:.2f} at the dissertation's "
        f"setting in notebook 02's table; {mean.loc[working, 'single-goal rate']:.2f} against "
        f"{mean.loc[dissertation, 'single-goal rate']:.2f} averaged over {n[working]} GAN seeds), with {multi} samples of "
        f"several peaks ({mean.loc[working, 'multi-peak rate']:.2f} against {mean.loc[dissertation, 'multi-peak rate']:.2f} "
        f"over the seeds); it proposes {more_or_fewer(goals[w], goals[d])} distinct goal cells ({int(table.loc['distinct goals', w])} against "
        f"{int(table.loc['distinct goals', d])}; {lo[working]:.0f} to {hi[working]:.0f} against {lo[dissertation]:.0f} to "
        f"{hi[dissertation]:.0f} over the seeds) and, averaged over the seeds, {gap_word} edge shares (coverage gap "
        f"{mean.loc[working, 'coverage gap (TV to 1/4 each)']:.2f} against "
        f"{mean.loc[dissertation, 'coverage gap (TV to 1/4 each)']:.2f}; "
        f"{table.loc['coverage gap (TV to 1/4 each)', w]:.2f} against {table.loc['coverage gap (TV to 1/4 each)', d]:.2f} "
        "in the table).")


def readme_reward_gan_section(results_dir):
    """README blocks for the reward GAN: the per-seed metrics of both settings and the trade-off
    sentence, read from notebook 02's tables in ``results_dir``."""
    from pathlib import Path

    from helpers.artifacts import load_csv

    results_dir = Path(results_dir)
    table = load_csv(results_dir / "02_reward_gan_metrics.csv").set_index("metric")
    seeds = load_csv(results_dir / "02_reward_gan_seeds.csv")
    rows = ["| setting | GAN seed | " + " | ".join(SEED_METRICS) + " |", "|---|---|" + "---|" * len(SEED_METRICS)]
    for _, r in seeds.iterrows():
        rows.append(f"| `{r['variant']}` | {r['gan_seed']} | " + " | ".join(
            f"{r[m]:{_fmt(m)}}" for m in SEED_METRICS) + " |")
    return ["### The reward GAN at every training seed (notebook 02)", "\n".join(rows), trade_off_sentence(table, seeds)]
