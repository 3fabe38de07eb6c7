"""Figures of notebook 06: sampled policies on held-out maps, and metrics against data size."""

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from helpers.artifacts import atomic_path
from helpers.env.frozenlake import tables_from_maps
from helpers.env.policies import follow
from helpers.paths import repo_path
from helpers.plots.core import draw_policy


def draw_samples_on_maps(maps, samples, solved, map_ids, n_samples=2, max_steps=40):
    """One row per source, ``n_samples`` panels per map in ``map_ids``: arrows of the sampled
    policy on the map and its route from S (red if it solves, grey if it does not)."""
    tables = tables_from_maps(maps)
    names = list(samples)
    ncols = len(map_ids) * n_samples
    fig, axes = plt.subplots(len(names), ncols, figsize=(2.6 * ncols, 2.8 * len(names)), squeeze=False)
    for r, name in enumerate(names):
        for c in range(ncols):
            i, j = map_ids[c // n_samples], c % n_samples
            policy = samples[name][i, j]
            path = follow(policy, tables.start[i], tables.next_state[i], tables.terminal[i], max_steps)
            ok = bool(solved[name][i, j])
            draw_policy(
                axes[r, c],
                policy,
                desc=maps[i],
                path=path,
                colour="crimson" if ok else "grey",
                title=f"{name}\nmap {i}, sample {j}: {'solves' if ok else 'fails'}",
            )
            axes[r, c].title.set_fontsize(7)
            axes[r, c].tick_params(labelsize=5)
    fig.tight_layout()
    return fig


def plot_data_curve(curve, goals=None, fig=None):
    """One panel per metric: mean and bootstrap interval against training tasks, one line per source.
    ``goals``: optional {metric: level} drawn as dashed lines; ``fig``: draw on it (default: a new pyplot figure)."""
    metrics = list(dict.fromkeys(curve["metric"]))
    fig = fig or plt.figure(figsize=(4.6 * len(metrics), 3.6))
    axes = fig.subplots(1, len(metrics), squeeze=False)
    for ax, metric in zip(axes[0], metrics):
        part = curve[curve["metric"] == metric]
        for source, rows in part.groupby("source", sort=False):
            rows = rows.sort_values("train tasks")
            err = np.vstack([rows["mean"] - rows["low"], rows["high"] - rows["mean"]])
            ax.errorbar(rows["train tasks"], rows["mean"], yerr=err, marker="o", capsize=3, label=source)
        if goals and metric in goals:
            ax.axhline(goals[metric], ls="--", color="black", lw=1, label=f"goal {goals[metric]}")
        ax.set_xscale("log", base=2)
        sizes = sorted(part["train tasks"].unique())
        ax.set_xticks(sizes, [str(int(n)) for n in sizes])
        ax.minorticks_off()
        ax.set(xlabel="training tasks", ylabel=metric, title=metric)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    return fig


def write_data_curve(curve, path, metric="solve alone", goals=None):
    """``metric`` of the data curve (:func:`plot_data_curve`'s panel) as a PNG at ``path`` (repository-relative or
    absolute), drawn by Agg off pyplot at 110 dpi with no software stamp, so the same table gives the same bytes."""
    fig = plot_data_curve(curve[curve["metric"] == metric], goals, Figure(figsize=(7, 4.2)))
    fig.axes[0].set_title(f"{metric} on the held-out maps, mean and 95% map-bootstrap interval")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110, metadata={"Software": None})
    return repo_path(path)
