"""Figures of notebook 04: one repeat of the reward warm start, learning curves, distributions, effects."""

import matplotlib.pyplot as plt
import numpy as np

from helpers.env.rewards import arrival_reward
from helpers.experiments.reward.protocol import ARM_LABELS, PHASE2_ARMS, PRIOR_OF, SHORT_LABELS, USER_TASK_ARMS
from helpers.plots.core import draw_map, draw_values, mean_band, smooth


def plot_example(exp, i=0):
    """Figures 4.19 to 4.24 for repeat ``i``, with the sampled reward and control a."""
    p1, p2 = exp.maps["phase1_gan"][i], exp.maps["prior"][i]
    fig, axes = plt.subplots(2, 4, figsize=(22, 10))
    draw_values(
        axes[0, 0],
        arrival_reward(exp.sampled.reward[i]),
        desc=p1,
        fmt=".1f",
        title="sampled reward: arrival reward R(., ., s')",
    )
    draw_map(axes[0, 1], p1, title="4.19: target map, G from the sampled reward")
    for ax, arm, desc, title in (
        (axes[0, 2], "phase1_true", p1, "4.21: V, true reward"),
        (axes[0, 3], "phase1_gan", p1, "4.22: V, sampled reward"),
        (axes[1, 0], None, p2, "4.20: same holes, the user's S and G"),
        (axes[1, 1], "prior", p2, "4.23: V after phase 2, prior Q"),
        (axes[1, 2], "scratch", p2, "4.24: V after phase 2, from scratch"),
        (axes[1, 3], "edge_prior", p2, "control a: V after phase 2, uniform-edge prior"),
    ):
        if arm is None:
            draw_map(ax, desc, title=title)
        else:  # V(s) = max_a Q(s, a)
            draw_values(ax, exp.q[arm][i].max(axis=-1), desc=desc, title=title)
    fig.suptitle(f"repeat {i}")
    fig.tight_layout()
    return fig


def plot_learning_curves(exp, window=50):
    """Won fraction against episode (smoothed, mean over repeats) in phase 1 and phase 2, and user-task
    wins against all interactions spent (phase 1 charged)."""
    episodes = np.arange(1, exp.settings.n_episodes + 1)
    fig, axes = plt.subplots(1, 3, figsize=(19, 5))
    for arm in ("phase1_gan", "phase1_true", "phase1_edge"):
        mean_band(axes[0], episodes, smooth(exp.won[arm], window), ARM_LABELS[arm])
    for arm in USER_TASK_ARMS:
        mean_band(axes[1], episodes, smooth(exp.won[arm], window), ARM_LABELS[arm])
        spent = np.cumsum(exp.steps[arm], axis=1).mean(axis=0)
        if arm in PRIOR_OF:
            spent = spent + exp.steps[PRIOR_OF[arm]].sum(axis=1).mean()
        axes[2].plot(spent, np.cumsum(exp.won[arm], axis=1).mean(axis=0), label=ARM_LABELS[arm])
    for ax, title in zip(axes, ("phase 1: won fraction (own goal)", "phase 2: won fraction (user's goal)")):
        ax.set(title=title, xlabel="episode", ylabel=f"won fraction ({window}-episode mean)")
    axes[2].set(
        title="user-task wins against all interactions (phase 1 charged)",
        xlabel="environment interactions (mean over repeats)",
        ylabel="user-task wins (mean)",
    )
    for ax in axes:
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_distributions(runs):
    """Per-repeat won fraction and interactions per win of the phase-2 arms (runs without a
    win drawn at the top edge), and the paired won-fraction differences against scratch."""
    fig, axes = plt.subplots(1, 3, figsize=(19, 5))
    labels = [SHORT_LABELS[a] for a in USER_TASK_ARMS]
    axes[0].boxplot([runs[f"won_fraction_{a}"] for a in USER_TASK_ARMS], tick_labels=labels)
    axes[0].set(title="won fraction per repeat", ylabel="won fraction")
    per_win = [runs[f"interactions_per_win_{a}"].to_numpy(float) for a in USER_TASK_ARMS]
    top = max(np.nanmax(np.where(np.isfinite(x), x, np.nan)) for x in per_win) * 1.5
    axes[1].boxplot([np.where(np.isfinite(x), x, top) for x in per_win], tick_labels=labels)
    axes[1].set(yscale="log", title=f"interactions per win (no win drawn at {top:.3g})", ylabel="interactions / wins")
    for a in PHASE2_ARMS:
        d = runs[f"won_fraction_{a}"] - runs["won_fraction_scratch"]
        axes[2].hist(d, bins=30, alpha=0.5, label=ARM_LABELS[a])
    axes[2].axvline(0, color="black", lw=1)
    axes[2].set(title="paired won-fraction difference, arm - scratch", xlabel="difference", ylabel="repeats")
    axes[2].legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_effects(effects, pooled, outcome="won fraction"):
    """Per generator variant (one panel each): the ``outcome`` effect (comparison records) at every GAN seed
    and the pooled effect (a diamond), with their intervals, against zero."""
    effects, pooled = (t[t.outcome == outcome] for t in (effects, pooled))
    variants = list(pooled["variant"])
    fig, axes = plt.subplots(1, len(variants), figsize=(6 * len(variants), 3.6), squeeze=False, sharex=True)
    for ax, variant in zip(axes[0], variants):
        rows = effects[effects["variant"] == variant].reset_index(drop=True)
        y = np.arange(len(rows))[::-1] + 1
        ax.errorbar(
            rows.estimate,
            y,
            xerr=[rows.estimate - rows.low, rows.high - rows.estimate],
            fmt="o",
            color="tab:blue",
            capsize=3,
        )
        p = pooled[pooled["variant"] == variant].iloc[0]
        ax.errorbar(
            [p.estimate], [0], xerr=[[p.estimate - p.low], [p.high - p.estimate]], fmt="D", color="black", capsize=4
        )
        ax.axvline(0, color="grey", lw=1)
        ax.set_yticks([0, *y], ["pooled", *[f"seed {k}" for k in rows["gan_seed"]]])
        ax.set(title=f"generator {variant}", xlabel=f"prior - scratch, {outcome}")
    fig.tight_layout()
    return fig
