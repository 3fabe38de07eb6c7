"""Notebook 07's figures: survival curves per method, a found policy on its map, and the path of a
CMA-ES search in z projected to 2-D."""
import matplotlib.pyplot as plt
import numpy as np

from helpers.env.frozenlake import tables_from_maps
from helpers.plots.core import draw_policy, draw_survival
from helpers.env.policies import follow


def survival_panels(curves, titles, labels=None, vline=None, width=6.5):
    """One survival panel per DataFrame of ``curves`` (episode x method: fraction solved)."""
    fig, axes = plt.subplots(1, len(curves), figsize=(width * len(curves), 4.4), squeeze=False)
    for a, curve, title in zip(axes[0], curves, titles):
        draw_survival(a, curve, labels, title=title)
        if vline is not None:
            a.axvline(vline, color="grey", lw=0.8, ls="--")
    fig.tight_layout()
    return fig


def draw_found_policy(ax, desc, policy, title=None, max_steps=40):
    """The policy a search found, as arrows on its map, with its route from S."""
    tables = tables_from_maps(np.asarray(desc)[None])
    path = follow(policy, tables.start[0], tables.next_state[0], tables.terminal[0], max_steps)
    return draw_policy(ax, policy, desc=desc, path=path, title=title)


def projection(points):
    """(mean, two leading principal directions) of ``points`` (n, d), by SVD."""
    points = np.asarray(points, float)
    centre = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centre, full_matrices=False)
    return centre, vt[:2]


def draw_search_path(ax, means, found=None, prior=None, title=None):
    """CMA-ES's mean after each generation (and the solving z, if any) projected on the two leading
    principal directions of the path; ``prior``: optional (n, d) draws of z shown as a grey cloud."""
    path = np.vstack([np.zeros(np.shape(means)[1])] + list(means) + ([found] if found is not None else []))
    centre, axes2 = projection(path if len(path) > 2 else np.vstack([path, path + 1e-9]))
    xy = (path - centre) @ axes2.T
    if prior is not None:
        cloud = (np.asarray(prior) - centre) @ axes2.T
        ax.scatter(cloud[:, 0], cloud[:, 1], s=4, color="lightgrey", label="prior draws N(0, I)")
    ax.plot(xy[:, 0], xy[:, 1], "-o", ms=3, color="tab:blue", label="CMA-ES mean per generation")
    ax.scatter(*xy[0], s=60, marker="s", color="black", label="start (z = 0)", zorder=3)
    if found is not None:
        ax.scatter(*xy[-1], s=90, marker="*", color="crimson", label="solving z", zorder=3)
    ax.set_xlabel("principal direction 1 of the path")
    ax.set_ylabel("principal direction 2")
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title)
    return ax
