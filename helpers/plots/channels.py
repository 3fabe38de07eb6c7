"""Figures of notebook 09: the weights chosen on the sweep maps, the uptake of the warm policy, and every channel
x source against standard A2C (the README's figure)."""

import matplotlib.pyplot as plt
import numpy as np


def plot_weight_choice(table, cap):
    """One column per setting: the restricted mean episodes-to-solve on the sweep maps against beta (one
    line per prior schedule), against lambda (the discriminator prior) and against the patience (prior_resample,
    at the plain prior's chosen beta); the chosen weights circled. ``table`` from
    helpers.experiments.a2c.channels.chosen_weights."""
    names = list(dict.fromkeys(table.setting))
    fig, axes = plt.subplots(3, len(names), figsize=(4.8 * len(names), 9.6), squeeze=False)
    for col, name in enumerate(names):
        sub = table[table.setting == name]
        ax = axes[0][col]
        priors = sub[sub.channel.isin(["prior", "prior_decay"])]
        for (channel, decay), g in priors.groupby(["channel", "decay_episodes"], sort=False):
            label = "prior (constant beta)" if channel == "prior" else f"prior_decay over {decay:g} episodes"
            (line,) = ax.plot(g.beta, g["restricted mean episodes"], marker="o", label=label)
            pick = g[g.chosen]
            ax.scatter(pick.beta, pick["restricted mean episodes"], s=160, facecolor="none", edgecolor=line.get_color())
        ax.set(
            xscale="log",
            xlabel="beta",
            ylabel="restricted mean episodes (sweep maps)",
            title=f"setting: {name}",
            ylim=(0, cap * 1.05),
        )
        ax.legend(fontsize=7)
        ax = axes[1][col]
        g = sub[sub.channel == "discriminator prior"]
        ax.plot(g["lambda"], g["restricted mean episodes"], marker="o", color="C3", label="discriminator prior")
        pick = g[g.chosen]
        ax.scatter(pick["lambda"], pick["restricted mean episodes"], s=160, facecolor="none", edgecolor="C3")
        ax.set(xscale="log", xlabel="lambda", ylabel="restricted mean episodes (sweep maps)", ylim=(0, cap * 1.05))
        ax.legend(fontsize=7)
        ax = axes[2][col]
        g = sub[sub.channel == "prior_resample"]
        beta = ", ".join(f"{b:g}" for b in g.beta.unique())
        ax.plot(
            g.patience, g["restricted mean episodes"], marker="o", color="C4", label=f"prior_resample (beta {beta})"
        )
        pick = g[g.chosen]
        ax.scatter(pick.patience, pick["restricted mean episodes"], s=160, facecolor="none", edgecolor="C4")
        ax.set(
            xscale="log",
            xlabel="patience (episodes without progress)",
            ylabel="restricted mean episodes (sweep maps)",
            ylim=(0, cap * 1.05),
        )
        ax.legend(fontsize=7)
    fig.suptitle(
        "weights chosen on maps disjoint from the target maps (circled: lowest restricted mean, "
        "ties to the smaller weight)",
        fontsize=9,
    )
    fig.tight_layout()
    return fig


def plot_uptake(curves, source):
    """One panel per setting: for the arms of ``source``, the mean over runs of KL(pi_warm || pi_theta)
    before each recorded episode (a stopped run keeps the value it ended with; ``curves`` from
    helpers.experiments.a2c.channels.uptake_curves), one line per channel, log scale."""
    names = list(dict.fromkeys(curves.setting))
    fig, axes = plt.subplots(1, len(names), figsize=(4.8 * len(names), 3.8), squeeze=False, sharey=True)
    for ax, name in zip(axes[0], names):
        sub = curves[(curves.setting == name) & (curves.source == source)]
        for channel, g in sub.groupby("channel", sort=False):
            ax.plot(g.episode, g["mean KL"], label=channel)
        ax.set(yscale="log", xlabel="episode", title=f"setting: {name}, source: {source}")
    axes[0][0].set_ylabel("mean KL(warm || actor) over the 64 states")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    return fig


def plot_channel_effects(tests, outcome):
    """One panel per setting: per channel (a row) and warm-policy source (a marker colour), the difference of
    ``outcome`` from standard A2C (arm minus standard, mean over maps) with its 95% interval; filled where the
    verdict is a detected difference. ``tests``: records of helpers.experiments.a2c.channels.channel_tests."""
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    rows = tests[(tests.outcome == outcome) & (tests.source != "-")]
    names, channels, sources = (list(dict.fromkeys(rows[c])) for c in ("setting", "channel", "source"))
    fig = Figure(figsize=(8, 4.5))
    axes = fig.subplots(1, len(names), squeeze=False, sharey=True)[0]
    for ax, name in zip(axes, names):
        for k, source in enumerate(sources):
            g = rows[(rows.setting == name) & (rows.source == source)]
            y = np.array([channels.index(c) for c in g.channel]) + (k - (len(sources) - 1) / 2) * 0.8 / len(sources)
            ax.errorbar(
                g.estimate, y, xerr=[g.estimate - g.low, g.high - g.estimate], fmt="none", ecolor=f"C{k}", lw=0.8
            )
            shown = g.verdict.isin(["higher", "lower"]).to_numpy()
            ax.scatter(g.estimate, y, s=14, color=f"C{k}", facecolor=np.where(shown, f"C{k}", "white"), zorder=3)
        ax.axvline(0, color="black", lw=0.8)
        ax.set(title=f"setting: {name}", xlabel=f"{outcome}: arm minus standard A2C")
    axes[0].set_yticks(range(len(channels)), channels, fontsize=8)
    axes[0].invert_yaxis()
    marks = [Line2D([], [], marker="o", ls="none", color=f"C{k}", ms=4) for k in range(len(sources))]
    fig.legend(
        marks,
        sources,
        loc="lower center",
        ncol=len(sources),
        fontsize=7,
        frameon=False,
        title="source (filled: a difference detected after Holm; open: none detected)",
        title_fontsize=7,
    )
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    return fig


def save_figure(fig, path):
    """Write ``fig`` as a PNG at ``path`` (its folder made), 110 dpi, with no software stamp so the bytes repeat."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, metadata={"Software": None})
    return path
