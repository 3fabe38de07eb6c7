"""The warm-start channels of the compiled A2C learner: the ways a warm-start policy (or a trained
discriminator) enters the dissertation's A2C besides acting in the warm start, all off by default.

Each channel is a module with its settings record, its per-run state and its hooks:

* off-policy correction, V-trace (:mod:`helpers.learners.a2c.offpolicy`): after a step is stored,
  and the gradient in place of the A2C's;
* discriminator prior, -lambda log D(pi) (:mod:`helpers.learners.a2c.regulariser`): after the gradient;
* KL prior, with its decay and the resampling of the warm policy (:mod:`helpers.learners.a2c.prior`):
  before the episode, after the gradient, after the episode;
* uptake, the recorded KL toward the warm policy (:mod:`helpers.learners.a2c.uptake`): before the episode.

(Initialisation, the distillation of the warm policy into the actor, runs before the kernel:
:func:`helpers.learners.a2c.prior.distil`.) This module registers them: the settings
(:class:`ChannelSettings`), the :data:`Channels` record (one field per channel: its settings
record from :func:`records`, then its state for one run from :func:`start`; None for a channel
that is off) and one function per hook point of :func:`helpers.learners.a2c.kernel.train_run`,
which calls the hook of each channel there. numba compiles each hook once per type of its
channel's state: for a channel that is off (None) the hook compiles to nothing, so a run pays
only for the channels it uses. Adding a channel: its module, a field of Channels, its lines below.
"""

from collections import namedtuple
from dataclasses import dataclass

import numpy as np

from helpers.jit import njit
from helpers.learners.a2c import offpolicy, prior, regulariser, uptake

Channels = namedtuple("Channels", "offpolicy discriminator prior uptake")
Channels.__doc__ = """One field per channel: its settings record (:func:`records`) or its state for one run
(:func:`start`); None where the channel is off."""


@dataclass(frozen=True)
class ChannelSettings:
    """The warm-start channels' settings, all off by default. The behaviour channel is
    ``A2CSettings.warm_start`` (the dissertation's; warm_start=0 turns it off). Every channel uses
    train_a2c's warm_policies; a run without one (a row of -1) is standard."""

    disc_lambda: float = 0.0
    """weight lambda of the discriminator regulariser -lambda log D(pi) added to the actor's loss
    (helpers.learners.a2c.regulariser; 0: none, the dissertation); needs train_a2c(..., discriminator=...)"""
    disc_every: int = 100
    """updates between two evaluations of the regulariser's gradient (reused in between: one D
    pass costs about 100 updates)"""
    offpolicy: bool = False
    """behaviour with off-policy correction: transitions acted in the warm start carry mu(a|s) =
    eps/4 + (1 - eps)[a = warm(s)] (the eps-greedy mix the learner really acts with); the actor's
    loss weighs them by rho = min(rho_bar, pi/mu), the critic fits V-trace targets (needs warm_start > 0)"""
    rho_bar: float = 1.0
    """truncation of the importance weight rho in the actor's loss and V-trace's first term"""
    c_bar: float = 1.0
    """truncation of V-trace's trace coefficients c (how far a correction reaches back)"""
    distil_steps: int = 0
    """initialisation: full-batch gradient-descent steps of the actor on the cross-entropy toward
    the warm policy over all states, before episode 1 (0: none); costs no environment episode"""
    distil_lr: float = 0.3
    """learning rate of those steps"""
    prior_beta: float = 0.0
    """weight beta of the prior beta * mean_s KL(pi_warm || pi_theta) added to the actor's loss (0: none)"""
    prior_episodes: int = 0
    """beta falls linearly to 0 over this many episodes, beta * max(1 - episode / prior_episodes, 0)
    for the 0-based episode (0: constant beta)"""
    prior_every: int = 1
    """updates between two evaluations of the prior's gradient (reused in between; a reused gradient
    at beta 1 with momentum 0.9 drove the actor's first-layer units dead: docs/decisions.md, 2026-12-17)"""
    prior_states: str = "all"
    """the states the prior's mean runs over: "all" (the S states of the map, the prior's gradient
    costs S actor passes) or "batch" (the states of the update's batch, as often as it holds each:
    the KL where the learner goes, one pass per distinct batch state, recomputed every update)"""
    resample_patience: int = 0
    """resampling: with a pool of k warm policies per run (train_a2c's warm_policies of shape
    (N, k, S), e.g. k generator samples, one z each), when this many episodes in a row bring the greedy
    walk no closer to G than its best since the warm policy last moved, the warm policy (behaviour,
    prior, KL record) moves to the pool's next one and the prior's decay restarts (0: never move)"""
    kl_every: int = 0
    """uptake: record mean_s KL(pi_warm || pi_theta) before every kl_every-th episode (0: never;
    A2CResult.kl, NaN after a run stops or without a warm policy; recording changes nothing else)"""

    def __post_init__(self):
        name = type(self).__name__
        for field in ("disc_every", "prior_every"):
            if getattr(self, field) < 1:
                raise ValueError(f"{name}.{field} must be at least 1, not {getattr(self, field)!r}")
        for field in ("disc_lambda", "distil_steps", "prior_episodes", "prior_beta", "kl_every", "resample_patience"):
            if not getattr(self, field) >= 0:
                raise ValueError(f"{name}.{field} must be 0 (off) or positive, not {getattr(self, field)!r}")
        if self.prior_states not in ("all", "batch"):
            raise ValueError(f'{name}.prior_states must be "all" or "batch", not {self.prior_states!r}')
        if self.prior_states == "batch" and self.prior_every != 1:
            raise ValueError(f'{name}.prior_every must be 1 with prior_states="batch": every update has its own batch')
        for field in ("rho_bar", "c_bar", "distil_lr"):
            if not getattr(self, field) > 0:
                raise ValueError(f"{name}.{field} must be positive, not {getattr(self, field)!r}")


def records(settings, pools: np.ndarray, discriminator: tuple) -> Channels:
    """The channels' settings records for a chunk of runs (None for a channel that is off).

    Args:
        settings: the runs' :class:`helpers.learners.a2c.train.A2CSettings` (its ChannelSettings fields,
            dtype and n_episodes are read).
        pools: the runs' pools of warm policies (n, k, S), S the tasks' number of states.
        discriminator: D's export for the runs (weights, sizes, biases (n, width)).
    """
    return Channels(
        offpolicy.settings_record(settings, settings.dtype),
        regulariser.settings_record(settings, settings.dtype, discriminator, pools.shape[2]),
        prior.settings_record(settings, settings.dtype, pools),
        uptake.settings_record(settings, len(pools)),
    )


@njit(cache=True)
def start(cfg: Channels, i: int, p: np.ndarray, task, warm: np.ndarray, buffer_size: int) -> Channels:
    """Run ``i``'s channel states, from its weights ``p``, task and warm policy."""
    return Channels(
        offpolicy.start(cfg.offpolicy, buffer_size),
        regulariser.start(cfg.discriminator, i, p),
        prior.start(cfg.prior, i, p, task, warm),
        uptake.start(cfg.uptake, i, warm),
    )


@njit(cache=True)
def before_episode(ch: Channels, p: np.ndarray, warm: np.ndarray, episode: int) -> None:
    """Before episode ``episode``: the prior's beta, the uptake's record."""
    prior.before_episode(ch.prior, episode)
    uptake.before_episode(ch.uptake, p, warm, episode)


@njit(cache=True)
def after_store(ch: Channels, slot: int, a: int, warm_action: int, eps: float, goes_on: bool) -> None:
    """After the step in ``slot`` is stored (``goes_on``: its episode goes on in the next step)."""
    offpolicy.store(ch.offpolicy, slot, a, warm_action, eps, goes_on)


@njit(cache=True)
def gradient(ch: Channels, p, memory, newest, batch, hp, g, work) -> bool:
    """The gradient, by a channel that replaces the A2C's (V-trace): True if one did."""
    return offpolicy.gradient(ch.offpolicy, p, memory, newest, batch, hp, g, work)


@njit(cache=True)
def after_gradient(ch: Channels, p: np.ndarray, warm: np.ndarray, g: np.ndarray, memory, batch: np.ndarray) -> None:
    """g += the priors' gradients: the discriminator's, then the KL prior's (on the replayed slots ``batch``)."""
    regulariser.after_gradient(ch.discriminator, p, g)
    prior.after_gradient(ch.prior, p, warm, g, memory.s, batch)


@njit(cache=True)
def after_episode(ch: Channels, p: np.ndarray, task, max_eval_steps: int, episode: int, warm: np.ndarray):
    """After an episode that did not end the run: the warm policy for the next one (resampling)."""
    return prior.after_episode(ch.prior, p, task, max_eval_steps, episode, warm)


@njit(cache=True)
def moves(ch: Channels) -> int:
    """How often the run's warm policy moved to the next of its pool."""
    return prior.moves(ch.prior)
