"""Notebook 07's figures: survival curves per method, a found policy on its map, and the path of a
CMA-ES search in z projected to 2-D."""

import matplotlib.pyplot as plt
import numpy as np

from helpers.env.frozenlake import tables_from_maps
from helpers.env.policies import follow
from helpers.plots.core import draw_policy, draw_survival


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


def lambda_sweep_panels(table, chosen, labels=None):
    """The regulariser's lambda sweep on the choice maps: solved rate (top) and restricted mean
    episodes (bottom) against lambda on a log axis, one column per setting and one line per
    discriminator, with the table's map-bootstrap intervals as error bars; lambda = 0 (standard
    A2C, off the log axis) is drawn apart as a grey line with its interval as a band, and each
    discriminator's chosen lambda (``chosen``: {(setting, discriminator): lambda}) as a star.
    ``table``: one row per (setting, discriminator, lambda) with columns solved rate / low / high
    and restricted mean episodes / low / high."""
    table = table.reset_index()
    settings = list(dict.fromkeys(table.setting))
    fig, axes = plt.subplots(2, len(settings), figsize=(6.2 * len(settings), 7.2), squeeze=False, sharex=True)
    rows = (
        ("solved rate", "solved low", "solved high", "runs solved (fraction)"),
        ("restricted mean episodes", "restricted mean low", "restricted mean high", "restricted mean episodes"),
    )
    for col, s in enumerate(settings):
        sub = table[table.setting == s]
        zero = sub[sub["lambda"] == 0].iloc[0]
        for row, (y, lo, hi, name) in enumerate(rows):
            ax = axes[row, col]
            ax.axhspan(zero[lo], zero[hi], color="lightgrey", alpha=0.5)
            ax.axhline(zero[y], color="grey", ls="--", lw=1, label="lambda = 0 (standard A2C), 95% CI band")
            for k, (d, g) in enumerate(sub[sub["lambda"] > 0].groupby("discriminator", sort=False)):
                g = g.sort_values("lambda")
                colour = f"C{k}"
                ax.errorbar(
                    g["lambda"],
                    g[y],
                    yerr=[g[y] - g[lo], g[hi] - g[y]],
                    fmt="-o",
                    ms=4,
                    capsize=3,
                    color=colour,
                    label=(labels or {}).get(d, d),
                )
                lam = chosen.get((s, d))
                if lam is not None and lam > 0:
                    pick = g[g["lambda"] == lam].iloc[0]
                    ax.scatter(
                        [lam],
                        [pick[y]],
                        marker="*",
                        s=220,
                        color=colour,
                        edgecolor="black",
                        zorder=4,
                        label=f"chosen for {(labels or {}).get(d, d)}: lambda {lam:g}",
                    )
                elif lam == 0:
                    ax.annotate(
                        f"{(labels or {}).get(d, d)}: chosen lambda 0",
                        xy=(0.02, 0.92 - 0.07 * k),
                        xycoords="axes fraction",
                        fontsize=8,
                        color=colour,
                    )
            ax.set_xscale("log")
            ax.set_ylabel(name)
            if row == 0:
                ax.set_title(f"setting: {s} (choice maps)")
            else:
                ax.set_xlabel("lambda (log axis; lambda = 0 drawn as the grey line)")
            if row == 0:
                ax.legend(fontsize=7)
    fig.tight_layout()
    return fig
