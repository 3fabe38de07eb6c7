"""Figures: maps, value heatmaps and policy arrow grids (figures 3.2-3.4 style)."""
import matplotlib.pyplot as plt
import numpy as np
import seaborn as sns

from helpers.env.frozenlake import ARROWS, MOVES

CELL_COLOURS = {"S": "#7fc97f", "F": "#deebf7", "H": "#3b3b3b", "G": "#fdc086"}
ARROW_VECTORS = {a: (dc, dr) for a, (dr, dc) in MOVES.items()}  # (dx, dy) in image coordinates (y down)


def _grid(ax, size):
    ax.set_xlim(-0.5, size - 0.5)
    ax.set_ylim(size - 0.5, -0.5)
    ax.set_xticks(range(size))
    ax.set_yticks(range(size))
    ax.set_aspect("equal")


def draw_map(ax, desc, title=None, letters=True):
    """The map as coloured cells: S green, F ice, H dark, G orange."""
    desc = np.asarray(desc)
    size = desc.shape[0]
    colours = np.array([[plt.matplotlib.colors.to_rgb(CELL_COLOURS[c]) for c in row] for row in desc])
    ax.imshow(colours, extent=(-0.5, size - 0.5, size - 0.5, -0.5))
    if letters:
        for (r, c), ch in np.ndenumerate(desc):
            ax.text(c, r, ch, ha="center", va="center", color="white" if ch == "H" else "black", fontsize=10)
    _grid(ax, size)
    if title:
        ax.set_title(title)
    return ax


def draw_values(ax, values, desc=None, title=None, cmap="viridis", annot=True, fmt=".2f", cbar=True, **kwargs):
    """A heatmap of 64 (or 8x8) values; holes and goal of ``desc`` are labelled."""
    values = np.asarray(values, dtype=float)
    size = int(round(np.sqrt(values.size)))
    values = values.reshape(size, size)
    sns.heatmap(values, ax=ax, cmap=cmap, annot=annot, fmt=fmt, square=True, cbar=cbar,
                annot_kws={"fontsize": 7}, **kwargs)
    if desc is not None:
        for (r, c), ch in np.ndenumerate(np.asarray(desc)):
            if ch in "SHG":
                ax.text(c + 0.85, r + 0.2, ch, ha="center", va="center", color="red", fontsize=8, weight="bold")
    if title:
        ax.set_title(title)
    return ax


def draw_policy(ax, policy, desc=None, path=None, paths=(), title=None, colour="crimson"):
    """Arrows for a deterministic policy (64,) over the map (if given) and S->G path(s) as lines.

    ``path`` (or each of ``paths``) is a list of state ids, e.g. from helpers.env.policies.follow.
    """
    policy = np.asarray(policy).reshape(-1)
    size = int(round(np.sqrt(policy.size)))
    if desc is not None:
        draw_map(ax, desc, letters=False)
    else:
        ax.imshow(np.ones((size, size, 3)), extent=(-0.5, size - 0.5, size - 0.5, -0.5))
        _grid(ax, size)
    cells = np.asarray(desc) if desc is not None else np.full((size, size), "F")
    for s, a in enumerate(policy):
        r, c = divmod(s, size)
        if cells[r, c] in "HG":
            ax.text(c, r, cells[r, c], ha="center", va="center", color="white" if cells[r, c] == "H" else "black")
            continue
        dx, dy = ARROW_VECTORS[int(a)]
        ax.annotate("", xy=(c + 0.3 * dx, r + 0.3 * dy), xytext=(c - 0.3 * dx, r - 0.3 * dy),
                    arrowprops=dict(arrowstyle="->", lw=1.2, color="black"))
    for p in ([path] if path is not None else []) + list(paths):
        rows, cols = np.divmod(np.asarray(p), size)
        ax.plot(cols, rows, color=colour, lw=2.5, alpha=0.8)
    if title:
        ax.set_title(title)
    return ax


def policy_text(policy, size=8):
    """The policy as rows of arrow characters (as printed in the dissertation)."""
    arrows = np.vectorize(ARROWS.get)(np.asarray(policy).reshape(size, size))
    return "\n".join(" ".join(row) for row in arrows)


# ----------------------------------------------------------------------------- GAN figures (notebooks 02, 03)

def plot_gan_history(history, window=100, title=None):
    """Training curves of a GAN: losses (left) and discriminator accuracy (right), per
    iteration (faint) and as a running mean over ``window`` iterations."""
    fig, (ax_loss, ax_acc) = plt.subplots(1, 2, figsize=(12, 3.8))
    curves = ["d_loss", "g_loss", "d_acc_real", "d_acc_fake"]
    smooth = history.set_index("iteration")[curves].rolling(window, min_periods=1).mean()
    for col, label, colour in (("d_loss", "discriminator", "tab:blue"), ("g_loss", "generator", "tab:orange")):
        ax_loss.plot(history["iteration"], history[col], color=colour, alpha=0.15, lw=0.5)
        ax_loss.plot(smooth.index, smooth[col], color=colour, label=label)
    ax_loss.set(xlabel="iteration", ylabel="binary cross-entropy", title="losses")
    ax_loss.legend()
    for col, label, colour in (("d_acc_real", "on real", "tab:green"), ("d_acc_fake", "on fake", "tab:red")):
        ax_acc.plot(smooth.index, smooth[col], color=colour, label=label)
    ax_acc.set(xlabel="iteration", ylabel="accuracy", ylim=(-0.02, 1.02),
               title=f"discriminator accuracy (running mean of {window})")
    ax_acc.legend()
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


# ----------------------------------------------------------------------------- reward warm-start figures (notebook 04)

def values_of(q):
    """V(s) = max_a Q(s, a) as a square grid."""
    v = np.asarray(q).max(axis=-1)
    size = int(round(np.sqrt(v.size)))
    return v.reshape(size, size)


def plot_example(exp, i=0):
    """Figures 4.19 to 4.24 for repeat ``i``, with the sampled reward and control a."""
    from helpers.env.rewards import arrival_reward

    p1, p2 = exp.maps["phase1_gan"][i], exp.maps["prior"][i]
    fig, axes = plt.subplots(2, 4, figsize=(22, 10))
    draw_values(axes[0, 0], arrival_reward(exp.sampled.reward[i]), desc=p1, fmt=".1f",
                title="sampled reward: arrival reward R(., ., s')")
    draw_map(axes[0, 1], p1, title="4.19: target map, G from the sampled reward")
    draw_values(axes[0, 2], values_of(exp.q["phase1_true"][i]), desc=p1, title="4.21: V, true reward")
    draw_values(axes[0, 3], values_of(exp.q["phase1_gan"][i]), desc=p1, title="4.22: V, sampled reward")
    draw_map(axes[1, 0], p2, title="4.20: same holes, the user's S and G")
    draw_values(axes[1, 1], values_of(exp.q["prior"][i]), desc=p2, title="4.23: V after phase 2, prior Q")
    draw_values(axes[1, 2], values_of(exp.q["scratch"][i]), desc=p2, title="4.24: V after phase 2, from scratch")
    draw_values(axes[1, 3], values_of(exp.q["edge_prior"][i]), desc=p2,
                title="control a: V after phase 2, uniform-edge prior")
    fig.suptitle(f"repeat {i}")
    fig.tight_layout()
    return fig


def smooth(x, window):
    """Trailing moving average along the last axis (the first window-1 points average fewer)."""
    x = np.asarray(x, dtype=float)
    c = np.cumsum(x, axis=-1)
    c[..., window:] = c[..., window:] - c[..., :-window]
    return c / np.minimum(np.arange(1, x.shape[-1] + 1), window)


def mean_band(ax, x, curves, label, **style):
    """Mean over repeats with a ±1.96 standard-error band."""
    m = curves.mean(axis=0)
    se = curves.std(axis=0, ddof=1) / np.sqrt(len(curves)) if len(curves) > 1 else np.zeros_like(m)
    ax.plot(x, m, label=label, **style)
    ax.fill_between(x, m - 1.96 * se, m + 1.96 * se, alpha=0.2, **style)


def plot_learning_curves(exp, window=50):
    """Won fraction against episode (smoothed, mean over repeats) for the phase-1 and the
    phase-2 arms, and user-task wins against all interactions spent (phase 1 charged)."""
    from helpers.experiments.reward.protocol import ARM_LABELS, PRIOR_OF, USER_TASK_ARMS

    episodes = np.arange(1, exp.settings.n_episodes + 1)
    fig, axes = plt.subplots(1, 3, figsize=(19, 5))
    for arm in ("phase1_gan", "phase1_true", "phase1_edge"):
        mean_band(axes[0], episodes, smooth(exp.won[arm], window), ARM_LABELS[arm])
    for arm in USER_TASK_ARMS:
        mean_band(axes[1], episodes, smooth(exp.won[arm], window), ARM_LABELS[arm])
    for arm in USER_TASK_ARMS:
        spent = np.cumsum(exp.steps[arm], axis=1).mean(axis=0)
        if arm in PRIOR_OF:
            spent = spent + exp.steps[PRIOR_OF[arm]].sum(axis=1).mean()
        axes[2].plot(spent, np.cumsum(exp.won[arm], axis=1).mean(axis=0), label=ARM_LABELS[arm])
    axes[0].set(title="phase 1: won fraction (own goal)", xlabel="episode", ylabel=f"won fraction ({window}-episode mean)")
    axes[1].set(title="phase 2: won fraction (user's goal)", xlabel="episode", ylabel=f"won fraction ({window}-episode mean)")
    axes[2].set(title="user-task wins against all interactions (phase 1 charged)",
                xlabel="environment interactions (mean over repeats)", ylabel="user-task wins (mean)")
    for ax in axes:
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_distributions(runs):
    """Per-repeat won fraction and interactions per win of the phase-2 arms (runs without a
    win drawn at the top edge), and the paired won-fraction differences against scratch."""
    from helpers.experiments.reward.protocol import ARM_LABELS, PHASE2_ARMS, SHORT_LABELS, USER_TASK_ARMS

    fig, axes = plt.subplots(1, 3, figsize=(19, 5))
    labels = [SHORT_LABELS[a] for a in USER_TASK_ARMS]
    axes[0].boxplot([runs[f"won_fraction_{a}"] for a in USER_TASK_ARMS], tick_labels=labels)
    axes[0].set(title="won fraction per repeat", ylabel="won fraction")
    per_win = [runs[f"interactions_per_win_{a}"].to_numpy(float) for a in USER_TASK_ARMS]
    top = max(np.nanmax(np.where(np.isfinite(x), x, np.nan)) for x in per_win) * 1.5
    axes[1].boxplot([np.where(np.isfinite(x), x, top) for x in per_win], tick_labels=labels)
    axes[1].set(yscale="log", title=f"interactions per win (no win drawn at {top:.3g})",
                ylabel="interactions / wins")
    for a in PHASE2_ARMS:
        d = runs[f"won_fraction_{a}"] - runs["won_fraction_scratch"]
        axes[2].hist(d, bins=30, alpha=0.5, label=ARM_LABELS[a])
    axes[2].axvline(0, color="black", lw=1)
    axes[2].set(title="paired won-fraction difference, arm - scratch", xlabel="difference", ylabel="repeats")
    axes[2].legend(fontsize=8)
    fig.tight_layout()
    return fig



def plot_effects(effects, pooled, column="won fraction difference", low="CI low", high="CI high",
                 xlabel="prior - scratch, won fraction"):
    """Per generator variant (one panel each), the effect at every GAN seed with its interval and
    the pooled effect (a diamond) with its interval, against zero."""
    variants = list(pooled["variant"])
    fig, axes = plt.subplots(1, len(variants), figsize=(6 * len(variants), 3.6), squeeze=False, sharex=True)
    for ax, variant in zip(axes[0], variants):
        rows = effects[effects["variant"] == variant].reset_index(drop=True)
        y = np.arange(len(rows))[::-1] + 1
        ax.errorbar(rows[column], y, xerr=[rows[column] - rows[low], rows[high] - rows[column]], fmt="o",
                    color="tab:blue", capsize=3)
        p = pooled[pooled["variant"] == variant].iloc[0]
        ax.errorbar([p[column]], [0], xerr=[[p[column] - p[low]], [p[high] - p[column]]], fmt="D",
                    color="black", capsize=4)
        ax.axvline(0, color="grey", lw=1)
        ax.set_yticks([0, *y], ["pooled", *[f"seed {k}" for k in rows["gan_seed"]]])
        ax.set(title=f"generator {variant}", xlabel=xlabel)
    fig.tight_layout()
    return fig

def draw_reward_samples(rewards, titles, ncols=4, annot=False):
    """Arrival-reward heatmaps (the s' block as an 8x8 map) of reward vectors, one panel each."""
    from helpers.env.rewards import arrival_reward

    nrows = int(np.ceil(len(rewards) / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.6 * ncols, 3.1 * nrows), squeeze=False)
    for ax, w, title in zip(axes.flat, rewards, titles):
        draw_values(ax, arrival_reward(w), title=title, annot=annot, vmin=0, vmax=1)
    for ax in axes.flat[len(rewards):]:
        ax.axis("off")
    fig.tight_layout()
    return fig


def draw_generated_policies(policies, titles, ncols=4):
    """Arrow grids of generated policies on the open grid, each with its edge-to-edge routes
    (towards the edge the policy reaches from most starts) drawn as lines."""
    from helpers.experiments.gan_eval import NO_DIRECTION, policy_direction, route_paths, route_validity

    directions = policy_direction(route_validity(policies))
    nrows = int(np.ceil(len(policies) / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.4 * ncols, 3.6 * nrows), squeeze=False)
    for ax, policy, direction, title in zip(axes.flat, policies, directions, titles):
        paths = route_paths(policy, direction) if direction != NO_DIRECTION else []
        draw_policy(ax, policy, paths=paths, title=f"{title}\nroutes to {direction}: {len(paths)}/8")
    for ax in axes.flat[len(policies):]:
        ax.axis("off")
    fig.tight_layout()
    return fig


def draw_survival(ax, solved_by_episode, labels=None, title=None):
    """Fraction of runs solved against episodes, one step curve per column of
    ``solved_by_episode`` (a DataFrame indexed by episode), e.g. helpers.experiments.a2c.protocol.survival."""
    labels = labels or {}
    for column in solved_by_episode:
        ax.step(solved_by_episode.index, solved_by_episode[column], where="post", label=labels.get(column, column))
    ax.set_xlabel("episodes")
    ax.set_ylabel("fraction of runs solved")
    ax.set_ylim(0, 1)
    ax.legend(loc="upper left", fontsize=8)
    if title:
        ax.set_title(title)
    return ax


# --- A2C (notebook 05)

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
