"""Figures of notebook 05: competing risks by setting (and the README's copy), arm differences, an example map."""

import matplotlib.pyplot as plt
import numpy as np

from helpers.artifacts import atomic_path
from helpers.plots.core import draw_map, draw_policy

README_FIGURE = dict(figsize=(8, 4.5), dpi=110)  # the README's figures: at most 8 x 4.5 in, 110 dpi


def plot_cumulative_incidence(incidence, names, warm_start, labels=None, columns=None, figsize=None):
    """Competing risks, one panel per named setting (``columns`` a row; default: one row): per arm, the share of
    runs solved by each episode (solid: the survival curve of solving) and the share diverged (dashed), from
    helpers.experiments.a2c.analysis.incidence. An arm's two curves add up to the share of its runs that ended."""
    from matplotlib.lines import Line2D

    columns = columns or len(names)
    rows = -(-len(names) // columns)
    fig, axes = plt.subplots(
        rows, columns, figsize=figsize or (4.6 * columns, 4.0 * rows), squeeze=False, sharey=True, sharex=True
    )
    arms = list(dict.fromkeys(incidence.arm))
    for ax in axes.flat[len(names) :]:
        ax.set_visible(False)
    for ax, name in zip(axes.flat, names):
        sub = incidence[incidence.setting == name]
        for k, arm in enumerate(arms):
            g = sub[sub.arm == arm]
            ax.plot(g.episode, g.solved, color=f"C{k}")
            ax.plot(g.episode, g.diverged, color=f"C{k}", ls="--")
        ax.axvline(warm_start, color="grey", lw=0.8, ls=":")
        ax.set_title(f"setting: {name}", fontsize=9)
    axes.flat[0].set_ylim(0, 1.05 * incidence[incidence.setting.isin(names)][["solved", "diverged"]].to_numpy().max())
    for (i, j), ax in np.ndenumerate(axes):  # labels on the outer panels only
        ax.set(xlabel="episode" if i == rows - 1 else "", ylabel="share of all runs" if j == 0 else "")
    handles = [Line2D([], [], color=f"C{k}", label=(labels or {}).get(a, a)) for k, a in enumerate(arms)]
    handles += [
        Line2D([], [], color="black", label="solved"),
        Line2D([], [], color="black", ls="--", label="diverged"),
        Line2D([], [], color="grey", ls=":", label="end of warm start"),
    ]
    fig.legend(
        handles=handles,
        loc="lower center",
        ncol=-(-len(handles) // 2) if rows > 1 else len(handles),
        fontsize=7 if rows > 1 else 8,
        frameon=False,
    )
    fig.tight_layout(rect=(0, 0.1 if rows > 1 else 0.08, 1, 1))
    return fig


def write_incidence_figure(incidence, names, warm_start, path, labels=None):
    """The README's copy of :func:`plot_cumulative_incidence`: every setting of ``names`` in two columns,
    saved as PNG at ``path`` (rendered by Agg whatever the backend; README_FIGURE's size and dpi, no software
    stamp: the bytes depend on the data only) and closed, so a notebook does not show it; returns ``path``."""
    fig = plot_cumulative_incidence(
        incidence, names, warm_start, labels, columns=min(2, len(names)), figsize=README_FIGURE["figsize"]
    )
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=README_FIGURE["dpi"], metadata={"Software": None})
    plt.close(fig)
    return path


def plot_arm_differences(table, outcomes):
    """Forest plot of the map-level differences (arm minus standard) with their 95% intervals,
    one panel per outcome, one row per setting and warm-start arm (``table``: comparison records,
    helpers.comparison); filled markers where the verdict is "higher" or "lower"."""
    fig, axes = plt.subplots(
        1,
        len(outcomes),
        figsize=(4.6 * len(outcomes), 0.35 * table.setting.nunique() * table.arm.nunique() + 1.6),
        squeeze=False,
    )
    for ax, outcome in zip(axes[0], outcomes):
        rows = table[table.outcome == outcome].iloc[::-1]
        y = np.arange(len(rows))
        ax.errorbar(
            rows.estimate,
            y,
            xerr=[rows.estimate - rows.low, rows.high - rows.estimate],
            fmt="none",
            ecolor="grey",
            lw=1,
        )
        significant = rows.verdict.isin(["higher", "lower"]).to_numpy()
        ax.scatter(
            rows.estimate[significant], y[significant], color="crimson", zorder=3, label="higher or lower (Holm)"
        )
        ax.scatter(rows.estimate[~significant], y[~significant], facecolor="white", edgecolor="crimson", zorder=3)
        ax.axvline(0, color="black", lw=0.8)
        ax.set_yticks(y)
        ax.set_yticklabels([f"{s}: {a}" for s, a in zip(rows.setting, rows.arm)], fontsize=8)
        ax.set(title=outcome, xlabel="arm minus standard (mean over maps)")
    axes[0][0].legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    return fig


def plot_a2c_example(desc, goal_edge, sampled, reached, titles, max_steps=40, title=None):
    """Figures 4.25-4.28: a target map, a sampled warm-start policy, and the policies two runs
    reached (``reached``: two (64,) policies with ``titles``), each with its path from S."""
    from helpers.env.frozenlake import tables_from_maps
    from helpers.env.policies import follow

    tables = tables_from_maps(np.asarray(desc)[None])

    def path(p):
        return follow(p, tables.start[0], tables.next_state[0], tables.terminal[0], max_steps=max_steps)

    fig, axes = plt.subplots(1, 4, figsize=(17, 4.4))
    draw_map(axes[0], desc, title=f"Fig. 4.25: target map (goal {goal_edge})")
    draw_policy(axes[1], sampled, desc=desc, path=path(sampled), title="Fig. 4.26: sampled policy (GAN)")
    for ax, policy, fig_no, text in zip(axes[2:], reached, ("4.27", "4.28"), titles):
        draw_policy(ax, policy, desc=desc, path=path(policy), title=f"Fig. {fig_no}: {text}")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig
