"""What the reward warm start's numbers show, as markdown computed from its tables (notebook 04 and
the README), so that a rerun with other parameters cannot leave a stale sentence behind.

Every number below is read from the tables it is given; the words that carry a direction
("worse", "more", "cannot be told from zero") follow from the sign of an estimate and of its
interval's bounds.
"""
import numpy as np
import pandas as pd

from helpers.experiments.reward import tables as rt
from helpers.dissertation import TABLES_4_1_AND_4_2
from helpers.experiments.reward.protocol import ARM_LABELS

DISSERTATION_MEANS = {arm: TABLES_4_1_AND_4_2["won_fraction"][col][1] for arm, col in
                      (("scratch", "From scratch"), ("prior", "Prior Q"))}


def ci(low, high, fmt="+.3f"):
    """'95% CI a to b'."""
    return f"95% CI {low:{fmt}} to {high:{fmt}}"


def direction(low, high, below, above, neither):
    """``below`` when an interval lies below zero, ``above`` when above it, else ``neither``."""
    return below if high < 0 else above if low > 0 else neither


def comparison(comps, metric, arm, baseline="scratch"):
    """The row of :func:`helpers.experiments.reward.tables.comparisons` for one comparison."""
    hit = comps[(comps.metric == metric) & (comps.arm == arm) & (comps.baseline == baseline)]
    if len(hit) != 1:
        raise KeyError(f"no single comparison {metric}: {arm} - {baseline}")
    return hit.iloc[0]


def p_text(row):
    return f"Wilcoxon p = {row['p-value']:.2g}, Holm-adjusted {row['Holm p']:.2g}"


# ----------------------------------------------------------------------------- notebook 04, one generator

def headline(comps, generator):
    """The one-line verdict on the dissertation's claim, for the generator the tables use."""
    row = comparison(comps, "won_fraction", "prior")
    verdict = direction(row["mean CI low"], row["mean CI high"],
                        "the dissertation's claim does not reproduce: the GAN prior makes phase 2 *worse* "
                        "than learning from scratch",
                        "the GAN prior wins more phase-2 episodes than learning from scratch, as the dissertation claims",
                        "the GAN prior's effect on the won fraction cannot be told from zero")
    return f"**With the generator {generator}, {verdict}.**"


def table_sentences(runs, comps):
    """Tables 4.1 and 4.2 in words: means beside the dissertation's, paired differences, tests."""
    won = comparison(comps, "won_fraction", "prior")
    cost = comparison(comps, "interactions_per_win", "prior")
    med = {a: runs[f"interactions_per_win_{a}"].median() for a in ("scratch", "prior")}
    pooled = {a: rt.ratio_extras(runs, a)["pooled (all interactions / all wins)"] for a in ("scratch", "prior")}
    never = int((runs["wins_scratch"] == 0).sum())
    n = len(runs)
    lines = [
        f"- *Table 4.1.* Mean won fraction from scratch {runs['won_fraction_scratch'].mean():.3f} (dissertation "
        f"{DISSERTATION_MEANS['scratch']:.2f}), with the GAN prior {runs['won_fraction_prior'].mean():.3f} "
        f"(dissertation {DISSERTATION_MEANS['prior']:.2f}). The prior wins more episodes than scratch in "
        f"{won['arm better']} of {n} repeats; mean paired difference {won['mean difference']:+.3f} "
        f"({ci(won['mean CI low'], won['mean CI high'])}), {p_text(won)}.",
        f"- *Table 4.2.* Median interactions per win {med['scratch']:.1f} from scratch and {med['prior']:.1f} with "
        f"the GAN prior (pooled, all interactions / all wins: {pooled['scratch']:.1f} against {pooled['prior']:.1f}). "
        f"The prior needs fewer in {cost['arm better']} of {n} repeats; median paired difference "
        f"{cost['median difference']:+.1f} ({ci(cost['median CI low'], cost['median CI high'], '+.1f')}), {p_text(cost)}.",
    ]
    if never:
        lines.append(f"  {never} scratch run(s) never won in {int(runs['n_episodes'].iloc[0])} episodes, so that "
                     "column's mean, std and max are infinite; every repeat counts, none is dropped.")
    return lines


def phase1_sentences(runs):
    """Why: how phase 1 fares with the sampled reward, against the same goal with the true reward."""
    n = len(runs)
    return [
        f"- *Phase 1.* With its sampled reward the agent reaches the proposed goal in "
        f"{runs['won_fraction_phase1_gan'].mean():.1%} of episodes; {int((runs['wins_phase1_gan'] == 0).sum())} of "
        f"{n} runs never reach it and {int(runs['greedy_win_phase1_gan'].sum())} final greedy policies do. The same "
        f"goal with the true reward is reached in {runs['won_fraction_phase1_true'].mean():.1%} of episodes "
        f"({runs['greedy_win_phase1_true'].mean():.0%} of the greedy policies reach it). The samples' second-highest "
        f"arrival reward has a median of {runs['gan_runner_up_reward'].median():.2f}, against "
        f"{runs['gan_goal_reward'].median():.2f} at the goal; a non-terminal cell with positive arrival reward can be "
        "collected again and again, so it can be worth more than ending the episode at the goal. The value functions "
        "learned from the sampled and from the true reward correlate with a median of "
        f"{runs['value_corr_gan_vs_true'].median():.2f} over the non-terminal states.",
    ]


def control_sentences(runs, comps):
    """Controls a, b, c against scratch, and the GAN prior against the two clean priors."""
    parts = []
    for arm in ("edge_prior", "goal_prior", "oracle"):
        row = comparison(comps, "won_fraction", arm)
        parts.append(f"{ARM_LABELS[arm]} {row['mean difference']:+.3f} ({ci(row['mean CI low'], row['mean CI high'])})")
    against = []
    for base in ("edge_prior", "goal_prior"):
        row = comparison(comps, "won_fraction", "prior", base)
        against.append(f"{row['mean difference']:+.3f} against {ARM_LABELS[base].split(':')[0].lower()} "
                       f"({ci(row['mean CI low'], row['mean CI high'])}; {p_text(row)})")
    outcome = rt.outcome_table(runs)
    return [
        "- *Controls*, change in won fraction against scratch: " + "; ".join(parts) + ". The GAN prior differs by "
        + " and by ".join(against) + ".",
        f"- *First wins.* The prior trained on the user's own task (control b) first wins at a median episode of "
        f"{outcome.loc['median episode of first win', rt.label('oracle')]:.1f}, against "
        f"{outcome.loc['median episode of first win', rt.label('scratch')]:.1f} from scratch; its final greedy policies "
        f"reach G in {outcome.loc['final greedy policy reaches G', rt.label('oracle')]:.0%} of repeats, against "
        f"{outcome.loc['final greedy policy reaches G', rt.label('scratch')]:.0%}.",
    ]


def charged_sentences(runs):
    """The charged view: phase 1's interactions paid by the arms that use it."""
    arms = ("prior", "edge_prior", "goal_prior", "oracle")
    medians = ", ".join(f"{runs[f'charged_interactions_per_win_{a}'].median():.1f} ({ARM_LABELS[a]})" for a in arms)
    cheaper = [int((runs[f"charged_interactions_per_win_{a}"] < runs["interactions_per_win_scratch"]).sum())
               for a in arms]
    return [f"- *Charged view.* With phase 1's interactions charged, median interactions per win are {medians}, "
            f"against {runs['interactions_per_win_scratch'].median():.1f} from scratch; a warm start is cheaper in "
            f"{min(cheaper)} to {max(cheaper)} of {len(runs)} repeats."]


def sampling_sentences(runs, sampling):
    """The GAN's candidates (``sampling``: :func:`helpers.experiments.reward.protocol.sampling_report`) and the skip rule."""
    values = sampling["value"]
    rejected = "; ".join(f"{int(v)} {k[len('rejected: '):]}" for k, v in values.items() if k.startswith("rejected: "))
    kept = rt.author_skip_rule(runs)
    kept_runs = runs[kept]
    skip = (f"Among them the mean won fraction is {kept_runs['won_fraction_scratch'].mean():.3f} from scratch and "
            f"{kept_runs['won_fraction_prior'].mean():.3f} with the prior." if kept.any() else "")
    return [
        f"- *Sampling.* {int(values['candidates examined'])} candidates examined, {int(values['accepted'])} accepted "
        f"({values['acceptance rate']:.1%}); rejected: {rejected or 'none'}.",
        f"- *The author's skip rule* keeps {int(kept.sum())} of {len(runs)} repeats. {skip}".rstrip(),
    ]


# ----------------------------------------------------------------------------- across generators and seeds

def effects_sentences(effects, pooled):
    """Per generator variant: the pooled prior - scratch effect and how the GAN seeds spread."""
    lines = []
    for _, p in pooled.iterrows():
        seeds = effects[effects["variant"] == p["variant"]]
        below, above = int((seeds["CI high"] < 0).sum()), int((seeds["CI low"] > 0).sum())
        word = direction(p["CI low"], p["CI high"], "lower than from scratch", "higher than from scratch",
                         "not distinguishable from scratch")
        lines.append(
            f"- *Generator `{p['variant']}`*, {int(p['GAN seeds'])} GAN training seeds on the same {int(p['maps'])} "
            f"maps: won fraction with the prior {word}, pooled difference {p['won fraction difference']:+.3f} "
            f"({ci(p['CI low'], p['CI high'])}, seeds and maps resampled); per-seed effects from "
            f"{p['seed effects: min']:+.3f} to {p['seed effects: max']:+.3f}; the interval of {below} seed(s) lies "
            f"below zero, of {above} above it. Median interactions-per-win difference "
            f"{p['interactions per win, median difference']:+.1f} "
            f"({ci(p['interactions CI low'], p['interactions CI high'], '+.1f')}).")
    return lines


def findings_markdown(runs, comps, sampling, effects, pooled, generator):
    """Notebook 04's closing statement: the main tables' generator (``generator``, its name), then
    the effect across generators and seeds."""
    parts = [headline(comps, generator), "",
             *table_sentences(runs, comps), *phase1_sentences(runs), *control_sentences(runs, comps),
             *charged_sentences(runs), *sampling_sentences(runs, sampling), "",
             "**Across reward generators and GAN training seeds** (prior minus scratch, won fraction):", "",
             *effects_sentences(effects, pooled)]
    return "\n".join(parts)


# ----------------------------------------------------------------------------- README

def effects_markdown_table(effects):
    """The per-seed and pooled effect rows as a compact markdown table."""
    rows = ["| generator | GAN seed | repeats (seeds x maps) | prior - scratch, won fraction | 95% CI | Holm p | "
            "interactions per win, median difference | 95% CI |", "|---|---|---|---|---|---|---|---|"]
    for _, r in effects.iterrows():
        holm = "" if pd.isna(r.get("Holm p", np.nan)) else f"{r['Holm p']:.2g}"
        count = (f"{int(r['repeats'])}" if not pd.isna(r.get("repeats", np.nan))
                 else f"{int(r['GAN seeds'])} x {int(r['maps'])}")
        rows.append(f"| `{r['variant']}` | {r['gan_seed']} | {count} | {r['won fraction difference']:+.3f} | "
                    f"{r['CI low']:+.3f} to {r['CI high']:+.3f} | {holm} | "
                    f"{r['interactions per win, median difference']:+.1f} | "
                    f"{r['interactions CI low']:+.1f} to {r['interactions CI high']:+.1f} |")
    return "\n".join(rows)


def readme_section(results_dir):
    """The README's reward results (a list of markdown blocks, like ``helpers.run.readme.reward_section``):
    tables 4.1 and 4.2 of the main generator, named, then the effect per generator and GAN seed,
    pooled per generator, and the sentences they support; read from ``results_dir``."""
    from pathlib import Path

    from helpers.artifacts import load_csv
    from helpers.markdown import frame_markdown

    results_dir = Path(results_dir)
    runs = load_csv(results_dir / "reward_runs.csv")
    tables = rt.paper_tables(runs)
    generator = runs["generator"].iloc[0] if "generator" in runs else "`models/reward_generator.keras`"
    effects = load_csv(results_dir / "04_reward_effects.csv")
    per_seed, pooled = effects[effects["level"] == "GAN seed"], effects[effects["level"] == "pooled"]
    return [
        f"### Table 4.1: share of won episodes in phase 2 (prior Q vs from scratch), generator {generator}",
        frame_markdown(tables["4.1"]),
        f"### Table 4.2: environment interactions per won episode in phase 2, generator {generator}",
        frame_markdown(tables["4.2"]),
        "### The reward warm start across reward generators and GAN training seeds",
        "Prior minus scratch, per generator variant and GAN training seed, on the same target maps (one run per "
        "arm and map; intervals are percentile bootstraps over the maps; Holm over every (variant, seed) row); "
        "the pooled rows average over seeds and maps, with an interval that resamples both (see "
        "`helpers/experiments/reward/seeds.py`).",
        effects_markdown_table(pd.concat([per_seed, pooled])),
        "\n".join(effects_sentences(per_seed, pooled)),
        "Per-repeat results: `results/reward_runs.csv` (main generator) and `results/reward_seed_runs.csv` (every "
        "generator and seed); paired tests, bootstrap intervals, the view that charges phase 1 to the prior and the "
        "control arms: `results/04_reward_warm_start.ipynb`.",
    ]


def effects_frame(effects, pooled):
    """The per-seed and pooled effects in one table (``level`` says which), as saved by notebook 04."""
    return pd.concat([effects.assign(level="GAN seed"), pooled.assign(level="pooled", gan_seed="all")],
                     ignore_index=True)
