"""Figures every notebook shares: maps, value heatmaps, policy arrow grids (figures 3.2-3.4 style), smoothed
curves, survival curves."""

import matplotlib.pyplot as plt
import numpy as np
import seaborn as sns
from matplotlib.collections import LineCollection
from matplotlib.lines import Line2D
from matplotlib.path import Path

from helpers.env.frozenlake import ARROWS, MOVES

CELL_COLOURS = {"S": "#7fc97f", "F": "#deebf7", "H": "#3b3b3b", "G": "#fdc086"}
ARROW_VECTORS = {a: (dc, dr) for a, (dr, dc) in MOVES.items()}  # (dx, dy) in image coordinates (y down)
ARROW_HALF = 0.2  # a policy arrow runs from 0.2 cells behind its cell's centre to 0.2 cells ahead of it
ARROW_HEAD = 7  # its open head ("->"), as a marker of this many points


def _arrow_head(dx, dy, spread=0.6):
    """The open head of an arrow along (dx, dy) in image coordinates, as a marker path whose tip is the origin
    (a marker is drawn in display coordinates, y up); ``spread``: half the head's width over its length."""
    ux, uy = dx, -dy
    return Path(
        [(-ux - spread * uy, -uy + spread * ux), (0, 0), (-ux + spread * uy, -uy - spread * ux)],
        [Path.MOVETO, Path.LINETO, Path.LINETO],
    )


ARROW_HEADS = {a: _arrow_head(*v) for a, v in ARROW_VECTORS.items()}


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
    sns.heatmap(
        values, ax=ax, cmap=cmap, annot=annot, fmt=fmt, square=True, cbar=cbar, annot_kws={"fontsize": 7}, **kwargs
    )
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
    shafts, tips = [], {a: [] for a in ARROW_HEADS}
    for s, a in enumerate(policy):
        r, c = divmod(s, size)
        if cells[r, c] in "HG":
            ax.text(c, r, cells[r, c], ha="center", va="center", color="white" if cells[r, c] == "H" else "black")
            continue
        dx, dy = ARROW_VECTORS[int(a)]
        tip = (c + ARROW_HALF * dx, r + ARROW_HALF * dy)
        shafts.append([(c - ARROW_HALF * dx, r - ARROW_HALF * dy), tip])
        tips[int(a)].append(tip)
    # the shafts as one collection and the heads as one marker line per direction: a figure of many policies
    # renders in a fraction of the time of one annotation per arrow (notebook 06's samples figure: 10 s less)
    ax.add_collection(LineCollection(shafts, colors="black", linewidths=1.2, zorder=3))
    for a, points in tips.items():
        if points:
            x, y = zip(*points)
            head = dict(marker=ARROW_HEADS[a], markersize=ARROW_HEAD, markerfacecolor="none", markeredgewidth=1.2)
            ax.add_line(Line2D(x, y, linestyle="none", markeredgecolor="black", zorder=3, **head))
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


# ----------------------------------------------------------------------------- reward warm-start figures (notebook 04)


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


def draw_survival(ax, solved_by_episode, labels=None, title=None):
    """Fraction of runs solved against episodes, one step curve per column of
    ``solved_by_episode`` (a DataFrame indexed by episode), e.g. helpers.experiments.a2c.analysis.survival."""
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
