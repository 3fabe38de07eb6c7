"""A stand-in for the reward generator, for the tests of the reward experiment (not the GAN)."""

import numpy as np

from helpers.env.frozenlake import N_STATES
from helpers.env.rewards import N_FEATURES, NEXT_BLOCK
from helpers.experiments.reward.goals import all_edge_states


def one_hot_sampler(n, seed, off_edge=0.3, noise=0.002):
    """``sampler(n, seed) -> (n, 132)`` like a reward generator's: s'-block one-hot vectors at
    random cells, a share ``off_edge`` of them in the interior, plus small Gaussian noise."""
    rng = np.random.default_rng(seed)
    edge, interior = all_edge_states(), np.setdiff1d(np.arange(N_STATES), all_edge_states())
    cells = np.where(rng.random(n) < off_edge, rng.choice(interior, n), rng.choice(edge, n))
    w = rng.normal(0, noise, (n, N_FEATURES))
    w[np.arange(n), NEXT_BLOCK.start + cells] = 1.0
    return w
