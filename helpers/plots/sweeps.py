"""Notebook 08: figures of an effect across seeds (one marker per unit, its interval over maps, and
the pooled effect with its interval), against zero."""

import matplotlib.pyplot as plt
import numpy as np

COLOURS = plt.rcParams["axes.prop_cycle"].by_key()["color"]


def _errorbar(ax, x, est, low, high, **style):
    est, low, high = (np.asarray(v, dtype=float) for v in (est, low, high))
    ax.errorbar(x, est, yerr=[est - low, high - est], capsize=3, linestyle="none", **style)


def plot_reward_sweep(effects, pooled, outcome="won fraction"):
    """One panel per generator variant: x = GAN seed, one colour per experiment seed (its
    interval over that seed's maps); the grey band and line are the effect pooled over all
    GAN seeds and maps (comparison records of ``outcome``)."""
    effects, pooled = (t[t.outcome == outcome] for t in (effects, pooled))
    variants = list(dict.fromkeys(effects["variant"]))
    exp_seeds = sorted(effects["experiment_seed"].unique())
    fig, axes = plt.subplots(1, len(variants), figsize=(6 * len(variants), 3.8), squeeze=False, sharey=True)
    for ax, variant in zip(axes[0], variants):
        part = effects[effects["variant"] == variant]
        gan_seeds = sorted(part["gan_seed"].unique())
        every = pooled[(pooled["variant"] == variant) & (pooled["experiment_seed"] == "all")].iloc[0]
        ax.axhspan(every.low, every.high, color="grey", alpha=0.2, lw=0)
        ax.axhline(every.estimate, color="grey", lw=1.5, label="pooled (95% CI)")
        for j, k in enumerate(exp_seeds):
            rows = part[part["experiment_seed"] == k]
            x = np.searchsorted(gan_seeds, rows["gan_seed"]) + (j - (len(exp_seeds) - 1) / 2) * 0.15
            _errorbar(
                ax,
                x,
                rows.estimate,
                rows.low,
                rows.high,
                marker="o",
                color=COLOURS[j % 10],
                label=f"experiment seed {k}",
            )
        ax.axhline(0, color="black", lw=0.8)
        ax.set_xticks(range(len(gan_seeds)), [str(k) for k in gan_seeds])
        ax.set(title=f"reward generator {variant}", xlabel="GAN training seed", ylabel=f"prior - scratch, {outcome}")
    axes[0, -1].legend(fontsize=8, loc="best")
    fig.tight_layout()
    return fig


def plot_a2c_sweep(effects):
    """One panel per named setting: x = protocol seed (and "all", pooled over every seed's maps),
    one colour per warm-start arm minus standard A2C, with its interval over maps (comparison records)."""
    settings = list(dict.fromkeys(effects["setting"]))
    arms = list(dict.fromkeys(effects["arm"]))
    fig, axes = plt.subplots(1, len(settings), figsize=(6 * len(settings), 3.8), squeeze=False, sharey=True)
    for ax, setting in zip(axes[0], settings):
        part = effects[effects["setting"] == setting]
        seeds = list(dict.fromkeys(part["seed"]))  # protocol seeds, then "all"
        for j, arm in enumerate(arms):
            rows = part[part["arm"] == arm].set_index("seed").loc[seeds]
            x = np.arange(len(seeds)) + (j - (len(arms) - 1) / 2) * 0.15
            _errorbar(
                ax,
                x,
                rows.estimate,
                rows.low,
                rows.high,
                marker="o",
                color=COLOURS[j % 10],
                label=f"{arm} - {rows.baseline.iloc[0]}",
            )
        ax.axhline(0, color="black", lw=0.8)
        ax.axvline(len(seeds) - 1.5, color="grey", lw=0.8, ls="--")
        ax.set_xticks(range(len(seeds)), [f"seed {k}" if k != "all" else "pooled" for k in seeds])
        ax.set(title=f"setting {setting}", xlabel="protocol seed", ylabel="solved-rate difference")
    axes[0, -1].legend(fontsize=8, loc="best")
    fig.tight_layout()
    return fig
