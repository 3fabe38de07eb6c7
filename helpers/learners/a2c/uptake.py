"""The uptake channel of the compiled A2C learner: it records mean_s KL(pi_warm || pi_theta)
(:func:`helpers.learners.a2c.prior.warm_kl`, toward the warm policy in use) before every
``kl_every``-th episode of a warm-started run. It reads the weights only: recording changes nothing
else in the run.

The channel (registered in :mod:`helpers.learners.a2c.channels`): :func:`settings_record` (None when
off), :func:`start` (one run's state) and :func:`before_episode` (the record).
"""

from collections import namedtuple

import numpy as np

from helpers.jit import njit
from helpers.learners.a2c.prior import warm_kl

Uptake = namedtuple("Uptake", "every kl")
Uptake.__doc__ = """The channel's settings: episodes between two records, and the runs' records (n, records),
NaN until written (entries after a run stops are left)."""
UptakeState = namedtuple("UptakeState", "every kl has_warm")
UptakeState.__doc__ = "One run's state: kl_every, its row of the records, whether it has a warm policy."


def settings_record(settings, n_runs: int) -> Uptake | None:
    """The channel's settings for ``n_runs`` runs (:class:`helpers.learners.a2c.channels.ChannelSettings`
    ``settings``: kl_every and n_episodes), or None when ``kl_every`` is 0."""
    if settings.kl_every == 0:
        return None
    records = (settings.n_episodes + settings.kl_every - 1) // settings.kl_every
    return Uptake(settings.kl_every, np.full((n_runs, records), np.nan))


@njit(cache=True)
def start(cfg: Uptake | None, i: int, warm: np.ndarray) -> UptakeState | None:
    """Run ``i``'s state (None when the channel is off)."""
    if cfg is None:
        return None
    return UptakeState(cfg.every, cfg.kl[i], warm[0] >= 0)


@njit(cache=True)
def before_episode(st: UptakeState | None, p: np.ndarray, warm: np.ndarray, episode: int) -> None:
    """kl[episode // every] <- the KL toward ``warm`` when ``episode`` is a multiple of ``every``."""
    if st is not None and st.has_warm and episode % st.every == 0:
        st.kl[episode // st.every] = warm_kl(p, warm)
