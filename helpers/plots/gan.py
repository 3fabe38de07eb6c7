"""Figures of notebooks 02 and 03: GAN training histories, sampled rewards and policies."""

import matplotlib.pyplot as plt
import numpy as np

from helpers.plots.core import draw_policy, draw_values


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
    ax_acc.set(
        xlabel="iteration",
        ylabel="accuracy",
        ylim=(-0.02, 1.02),
        title=f"discriminator accuracy (running mean of {window})",
    )
    ax_acc.legend()
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def draw_reward_samples(rewards, titles, ncols=4, annot=False):
    """Arrival-reward heatmaps (the s' block as an 8x8 map) of reward vectors, one panel each."""
    from helpers.env.rewards import arrival_reward

    nrows = int(np.ceil(len(rewards) / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.6 * ncols, 3.1 * nrows), squeeze=False)
    for ax, w, title in zip(axes.flat, rewards, titles):
        draw_values(ax, arrival_reward(w), title=title, annot=annot, vmin=0, vmax=1)
    for ax in axes.flat[len(rewards) :]:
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
    for ax in axes.flat[len(policies) :]:
        ax.axis("off")
    fig.tight_layout()
    return fig
