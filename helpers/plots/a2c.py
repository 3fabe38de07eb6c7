"""Figures of notebook 05: survival and competing risks by setting, arm differences, an example map."""
import matplotlib.pyplot as plt
import numpy as np

from helpers.plots.core import draw_map, draw_policy, draw_survival


def plot_survival_by_setting(runs, names, n_episodes, warm_start, labels=None):
    """One survival panel per named setting (helpers.experiments.a2c.analysis.survival), with the end of
    the warm start marked."""
    from helpers.experiments.a2c.analysis import survival

    fig, axes = plt.subplots(1, len(names), figsize=(5.2 * len(names), 4.0), squeeze=False)
    for ax, name in zip(axes[0], names):
        draw_survival(ax, survival(runs[runs.setting == name], n_episodes), labels, title=f"setting: {name}")
        ax.axvline(warm_start, color="grey", lw=0.8, ls="--")
    fig.tight_layout()
    return fig


def plot_cumulative_incidence(incidence, names, warm_start, labels=None):
    """Competing risks, one panel per named setting: per arm (one colour each), the share of runs solved
    by each episode (solid) and the share diverged (dashed); ``incidence`` from
    helpers.experiments.a2c.analysis.incidence. An arm's two curves add up to the share of its runs that
    have ended; the rest are still running."""
    from matplotlib.lines import Line2D

    fig, axes = plt.subplots(1, len(names), figsize=(4.6 * len(names), 4.0), squeeze=False, sharey=True)
    arms = list(dict.fromkeys(incidence.arm))
    for ax, name in zip(axes[0], names):
        sub = incidence[incidence.setting == name]
        for k, arm in enumerate(arms):
            g = sub[sub.arm == arm]
            ax.plot(g.episode, g.solved, color=f"C{k}")
            ax.plot(g.episode, g.diverged, color=f"C{k}", ls="--")
        ax.axvline(warm_start, color="grey", lw=0.8, ls=":")
        ax.set(title=f"setting: {name}", xlabel="episode", ylim=(0, None))
    axes[0][0].set_ylabel("cumulative incidence (share of all runs)")
    handles = [Line2D([], [], color=f"C{k}", label=(labels or {}).get(a, a)) for k, a in enumerate(arms)]
    handles += [Line2D([], [], color="black", label="solved"), Line2D([], [], color="black", ls="--", label="diverged"),
                Line2D([], [], color="grey", ls=":", label="end of warm start")]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return fig


def plot_arm_differences(table, outcomes):
    """Forest plot of the map-level differences (arm minus standard) with their 95% intervals,
    one panel per outcome, one row per setting and warm-start arm (``table``: the comparisons of
    helpers.experiments.a2c.analysis); filled markers where the Holm-adjusted p is below 0.05."""
    fig, axes = plt.subplots(1, len(outcomes), figsize=(4.6 * len(outcomes), 0.35 * table.setting.nunique()
                                                         * table.arm.nunique() + 1.6), squeeze=False)
    for ax, outcome in zip(axes[0], outcomes):
        rows = table[table.outcome == outcome].iloc[::-1]
        y = np.arange(len(rows))
        ax.errorbar(rows.difference, y, xerr=[rows.difference - rows["95% CI low"], rows["95% CI high"] - rows.difference],
                    fmt="none", ecolor="grey", lw=1)
        significant = rows["Holm p"] < 0.05
        ax.scatter(rows.difference[significant], y[significant], color="crimson", zorder=3, label="Holm p < 0.05")
        ax.scatter(rows.difference[~significant], y[~significant], facecolor="white", edgecolor="crimson", zorder=3)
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
