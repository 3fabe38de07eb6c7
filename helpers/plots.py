"""Figures: maps, value heatmaps and policy arrow grids (figures 3.2-3.4 style)."""
import matplotlib.pyplot as plt
import numpy as np
import seaborn as sns

from helpers.envs import ARROWS, MOVES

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

    ``path`` (or each of ``paths``) is a list of state ids, e.g. from helpers.policies.follow.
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


def draw_reward_samples(rewards, titles, ncols=4, annot=False):
    """Arrival-reward heatmaps (the s' block as an 8x8 map) of reward vectors, one panel each."""
    from helpers.rewards import arrival_reward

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
    from helpers.gan_metrics import NO_DIRECTION, policy_direction, route_paths, route_validity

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
    ``solved_by_episode`` (a DataFrame indexed by episode), e.g. helpers.a2c_experiment.survival."""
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
