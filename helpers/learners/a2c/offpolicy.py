"""The off-policy correction channel (V-trace) of the compiled A2C learner: the transitions acted in the
warm start are corrected for having been chosen by the warm policy, not by the actor.

Every stored transition t carries mu_t, the probability with which the learner really chose a_t
(during the warm start the eps-greedy mix over the warm policy: mu = eps/4 + (1 - eps)[a = warm(s)],
:func:`behaviour_probability`), or 0 for a transition taken on-policy (after the warm start), and
whether its episode went on in the next slot (no terminal, no truncation: ``link``). With
ratio_t = pi(a_t|s_t) / mu_t, rho_t = min(rho_bar, ratio_t), c_t = min(c_bar, ratio_t) and
delta_t = r_t + gamma V(s'_t)(1 - terminated_t) - V(s_t), the V-trace target (Espeholt et al. 2018,
eq. 1, lambda = 1) along the replay memory's stored trajectory is

    v_t = V(s_t) + rho_t delta_t + gamma c_t (v_(t+1) - V(s_(t+1)))

where the second term is kept only while t + 1 continues t's episode, is also off-policy, and was
stored (the newest transition has v = V + rho delta). The critic fits v_t (mean squared error); the
actor's loss is -mean rho_t (r_t + gamma v_(t+1) (1 - terminated_t) - V(s_t)) log pi(a_t|s_t), with
v_(t+1) replaced by V(s'_t) where the chain stops. On-policy transitions keep the 1-step TD target
and advantage of plain A2C (rho = c = 1, no chain).

The channel (registered in :mod:`helpers.learners.a2c.channels`): :func:`settings_record` (None when
off), :func:`start` (one run's state), :func:`store` (after a step is stored) and :func:`gradient`
(in place of the A2C gradient).
"""

from collections import namedtuple

import numpy as np

from helpers.jit import njit
from helpers.learners.a2c.nets import (
    A,
    Hyper,
    Workspace,
    actor_forward,
    backward_by_state,
    blocks,
    critic_forward,
    softmax,
)

VTrace = namedtuple("VTrace", "rho_bar c_bar")
VTrace.__doc__ = "The channel's settings: the truncations of rho and c, in the weights' dtype."
VTraceState = namedtuple("VTraceState", "rho_bar c_bar mu link v_s target adv rho")
VTraceState.__doc__ = """One run's state: the truncations; per replay slot the behaviour probability mu (0: on-policy)
and whether the step's episode went on in the next slot (link); and the last update's V(s), V-trace
target, corrected advantage and rho per slot."""


def settings_record(settings, dtype: str) -> VTrace | None:
    """The channel's settings of :class:`helpers.learners.a2c.channels.ChannelSettings` ``settings``, or None when
    ``offpolicy`` is off."""
    return VTrace(*np.array([settings.rho_bar, settings.c_bar], dtype)) if settings.offpolicy else None


@njit(cache=True)
def start(cfg: VTrace | None, buffer_size: int) -> VTraceState | None:
    """One run's state (None when the channel is off)."""
    if cfg is None:
        return None
    return VTraceState(
        cfg.rho_bar,
        cfg.c_bar,
        np.zeros(buffer_size),
        np.zeros(buffer_size, np.bool_),
        np.empty(buffer_size),
        np.empty(buffer_size),
        np.empty(buffer_size),
        np.empty(buffer_size),
    )


@njit(cache=True)
def behaviour_probability(a: int, warm_action: int, eps: float) -> float:
    """mu(a|s) of a step whose non-random share follows ``warm_action``: eps/4 + (1 - eps)[a = warm].

    Args:
        a: the action taken.
        warm_action: the warm policy's action at the step's state.
        eps: the step's exploration rate.

    Returns:
        The probability mu(a|s).
    """
    return eps / A + ((1.0 - eps) if a == warm_action else 0.0)


@njit(cache=True)
def store(vt: VTraceState | None, slot: int, a: int, warm_action: int, eps: float, goes_on: bool) -> None:
    """After the step in ``slot`` is stored: its mu (0 for an on-policy step, ``warm_action`` < 0) and
    whether its episode goes on (``goes_on``: no terminal and not the last allowed step)."""
    if vt is not None:
        vt.mu[slot] = behaviour_probability(a, warm_action, eps) if warm_action >= 0 else 0.0
        vt.link[slot] = goes_on


@njit(cache=True)
def gradient(vt, p, memory, newest, batch, hp, g, work) -> bool:
    """g <- :func:`vtrace_gradient` on the replay ``memory`` and True; False (g untouched) when the channel is off."""
    if vt is None:
        return False
    vtrace_gradient(p, memory.s, memory.a, memory.r, memory.s2, memory.cont, newest, batch, hp, vt, g, work)
    return True


@njit(cache=True)
def vtrace_targets(
    p: np.ndarray,
    s: np.ndarray,
    a: np.ndarray,
    r: np.ndarray,
    s2: np.ndarray,
    cont: np.ndarray,
    newest: int,
    hp: Hyper,
    vt: VTraceState,
    work: Workspace,
) -> None:
    """vt's v_s, target, adv, rho <- (V(s_t), v_t, corrected advantage, rho_t) of every stored
    transition (module docstring), from vt's mu and link; ``newest``: the slot of the last stored step.

    Args:
        p: the learner's flat weights.
        s, a, r, s2, cont: the replay memory's transitions (s, a, r, s', 1 - terminated), per slot.
        newest: the slot of the last stored step.
        hp: the kernels' float constants (gamma and tiny are read).
        vt: the channel's state, its last four arrays filled in place.
        work: the update's scratch arrays (:func:`helpers.learners.a2c.nets.workspace`).
    """
    w = blocks(p)
    pi, h1, h2, logits, hc = work.pi, work.h1, work.h2, work.logits, work.hc
    link, mu, v_s, target, adv, rho_t = vt.link, vt.mu, vt.v_s, vt.target, vt.adv, vt.rho
    n = len(s)
    carry, later_off_policy = 0.0, False  # v_(t+1) - V(s_(t+1)) of the step after t
    for k in range(n):
        t = (newest - k) % n
        vs, vs2 = np.float64(critic_forward(w, s[t], hc)), np.float64(critic_forward(w, s2[t], hc))
        v_s[t] = vs
        delta = r[t] + hp.gamma * vs2 * cont[t] - vs
        if mu[t] > 0:
            actor_forward(w, s[t], h1, h2, logits)
            softmax(logits, pi, hp.tiny)
            ratio = pi[a[t]] / mu[t]
            rho, c = min(vt.rho_bar, ratio), min(vt.c_bar, ratio)
            chained = k > 0 and link[t] and later_off_policy
            if chained:
                target[t] = vs + rho * delta + hp.gamma * c * carry
                adv[t] = rho * (r[t] + hp.gamma * (vs2 + carry) * cont[t] - vs)
            else:
                target[t] = vs + rho * delta
                adv[t] = rho * delta
            rho_t[t] = rho
            carry, later_off_policy = target[t] - vs, True
        else:
            target[t], adv[t], rho_t[t] = vs + delta, delta, 1.0
            carry, later_off_policy = 0.0, False


@njit(cache=True)
def vtrace_gradient(
    p: np.ndarray,
    s: np.ndarray,
    a: np.ndarray,
    r: np.ndarray,
    s2: np.ndarray,
    cont: np.ndarray,
    newest: int,
    batch: np.ndarray,
    hp: Hyper,
    vt: VTraceState,
    g: np.ndarray,
    work: Workspace,
) -> None:
    """g <- gradient of the corrected critic's and actor's loss (module docstring) on the
    transitions ``batch``; the same per-state bookkeeping as nets.a2c_gradient.

    Args:
        p, s, a, r, s2, cont, newest, hp, vt, work: as for :func:`vtrace_targets`.
        batch: the replayed slots.
        g: the gradient, overwritten.
    """
    index, states, value, sum_dv, sum_adv = work.index, work.states, work.value, work.sum_dv, work.sum_adv
    entry_state, entry_adv = work.entry_state, work.entry_adv
    vtrace_targets(p, s, a, r, s2, cont, newest, hp, vt, work)
    v_s, target, adv = vt.v_s, vt.target, vt.adv
    g[:] = 0.0
    n_distinct = 0
    for i in range(len(batch)):
        b = batch[i]
        d = index[s[b]]
        if d < 0:
            d, n_distinct = n_distinct, n_distinct + 1
            index[s[b]], states[d] = d, s[b]
            value[d] = v_s[b]
            sum_dv[d] = 0.0
            sum_adv[d] = 0.0
        error = v_s[b] - target[b]
        sum_dv[d] += (error + error) / hp.n_batch
        sum_adv[d, a[b]] += adv[b] / hp.n_batch
        entry_state[i], entry_adv[i] = d, adv[b]
    backward_by_state(p, n_distinct, hp, g, work)
