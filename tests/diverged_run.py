"""A learner that has diverged before its first episode, for the tests of the divergence guard.

Its weights are NaN, so the greedy argmax picks action 0 (LEFT) everywhere; with G just left of S
that broken walk "reaches the goal", which is exactly the case the guard must still call diverged."""

import numpy as np

from helpers.env.frozenlake import N_STATES, tables_from_maps
from helpers.learners.a2c import nets as layout
from helpers.learners.a2c.nets import learner_keys
from helpers.learners.a2c.train import A2CSettings, _train_chunk, collect_results


def nan_weight_run(n_episodes=30):
    """(tables, settings, weights, A2CResult) of one run from NaN weights on a map with G left of S."""
    desc = np.full((8, 8), "F")
    desc[0, 1], desc[0, 0] = "S", "G"
    tables = tables_from_maps(desc[None])
    settings = A2CSettings(n_episodes=n_episodes)
    params = np.full((1, layout.layout(N_STATES).n_params), np.nan, np.float32)
    disc = (np.zeros(0), np.zeros(1, np.int64), np.zeros((1, 0)))
    out = _train_chunk((tables, params, learner_keys([0]), np.full((1, 1, 64), -1), settings, disc))  # (runs, pool, 64)
    return tables, settings, params, collect_results([out], settings)
