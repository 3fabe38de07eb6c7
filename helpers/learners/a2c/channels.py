"""The ways a warm-start policy enters the compiled A2C learner besides acting (the warm-start channels), as
plain compiled loops. Settings and the recipe are in :mod:`helpers.learners.a2c.train`; the loop
that calls these is :func:`helpers.learners.a2c.kernel.train_run`.

The warm policy here is a deterministic table warm (64,) of actions, so its distribution
pi_warm(.|s) is one-hot and KL(pi_warm || pi_theta)(s) = -log pi_theta(warm(s)|s): the prior and
the distillation are cross-entropies toward the warm policy's actions.

* **Off-policy correction** (:func:`vtrace_gradient`): every stored transition t carries mu_t,
  the probability with which the learner really chose a_t (during the warm start the eps-greedy
  mix over the warm policy: mu = eps/4 + (1 - eps)[a = warm(s)], :func:`behaviour_probability`),
  or 0 for a transition taken on-policy (after the warm start). With ratio_t = pi(a_t|s_t) / mu_t,
  rho_t = min(rho_bar, ratio_t), c_t = min(c_bar, ratio_t) and
  delta_t = r_t + gamma V(s'_t)(1 - terminated_t) - V(s_t), the V-trace target (Espeholt et al. 2018,
  eq. 1, lambda = 1) along the replay memory's stored trajectory is

      v_t = V(s_t) + rho_t delta_t + gamma c_t (v_(t+1) - V(s_(t+1)))

  where the second term is kept only while t + 1 continues t's episode (no terminal, no
  truncation), is also off-policy, and was stored (the newest transition has v = V + rho delta).
  The critic fits v_t (mean squared error); the actor's loss is
  -mean rho_t (r_t + gamma v_(t+1) (1 - terminated_t) - V(s_t)) log pi(a_t|s_t), with v_(t+1)
  replaced by V(s'_t) where the chain stops. On-policy transitions keep the 1-step TD target and
  advantage of plain A2C (rho = c = 1, no chain).
* **Prior** (:func:`prior_gradient`): beta * mean over the 64 states of KL(pi_warm || pi_theta),
  added to the actor's loss; its gradient in the logits is beta / 64 * (pi_theta - onehot(warm)).
* **Initialisation** (:func:`distil`): that loss with beta = 1, minimised by ``steps`` full-batch
  gradient-descent steps of rate ``lr`` on the actor's weights, before episode 1.
* **Uptake** (:func:`warm_kl`): mean_s KL(pi_warm || pi_theta), the prior's loss at beta = 1, recorded
  by the kernel every ``kl_every`` episodes when asked (it changes nothing in the run).
"""

import numpy as np

from helpers.jit import njit
from helpers.learners.a2c.nets import (
    A,
    C_BAR,
    GAMMA,
    H1,
    H2,
    N_BATCH,
    N_STATES,
    RHO_BAR,
    TINY,
    V1,
    actor_backward,
    actor_forward,
    argmax,
    backward_by_state,
    critic_forward,
    softmax,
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
def vtrace_workspace(buffer_size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per stored transition: V(s), the V-trace target, the actor's corrected advantage, rho.

    Args:
        buffer_size: slots of the replay memory.

    Returns:
        Four uninitialised float64 arrays (buffer_size,), in that order.
    """
    return np.empty(buffer_size), np.empty(buffer_size), np.empty(buffer_size), np.empty(buffer_size)


@njit(cache=True)
def vtrace_targets(
    p: np.ndarray,
    s: np.ndarray,
    a: np.ndarray,
    r: np.ndarray,
    s2: np.ndarray,
    cont: np.ndarray,
    link: np.ndarray,
    mu: np.ndarray,
    newest: int,
    hp: np.ndarray,
    work: tuple,
    vwork: tuple,
) -> None:
    """vwork <- (V(s_t), v_t, corrected advantage, rho_t) of every stored transition (module
    docstring); ``newest``: the slot of the last stored step; link[t]: step t's episode went on.

    Args:
        p: the learner's flat weights.
        s, a, r, s2, cont: the replay memory's transitions (s, a, r, s', 1 - terminated), per slot.
        link: per slot, whether the step's episode went on in the next slot.
        mu: per slot, the behaviour probability of its action, or 0 for an on-policy step.
        newest: the slot of the last stored step.
        hp: the kernels' float constants (:meth:`helpers.learners.a2c.train.A2CSettings.hyper`).
        work: the update's scratch arrays (:func:`helpers.learners.a2c.nets.workspace`).
        vwork: :func:`vtrace_workspace`'s arrays, filled in place.
    """
    pi, h1, h2, logits, hc = work[7], work[9], work[10], work[11], work[13]
    v_s, target, adv, rho_t = vwork
    n = len(s)
    carry, later_off_policy = 0.0, False  # v_(t+1) - V(s_(t+1)) of the step after t
    for k in range(n):
        t = (newest - k) % n
        vs, vs2 = np.float64(critic_forward(p, s[t], hc)), np.float64(critic_forward(p, s2[t], hc))
        v_s[t] = vs
        delta = r[t] + hp[GAMMA] * vs2 * cont[t] - vs
        if mu[t] > 0:
            actor_forward(p, s[t], h1, h2, logits)
            softmax(logits, pi, hp[TINY])
            ratio = pi[a[t]] / mu[t]
            rho, c = min(hp[RHO_BAR], ratio), min(hp[C_BAR], ratio)
            chained = k > 0 and link[t] and later_off_policy
            if chained:
                target[t] = vs + rho * delta + hp[GAMMA] * c * carry
                adv[t] = rho * (r[t] + hp[GAMMA] * (vs2 + carry) * cont[t] - vs)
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
    link: np.ndarray,
    mu: np.ndarray,
    newest: int,
    batch: np.ndarray,
    hp: np.ndarray,
    g: np.ndarray,
    work: tuple,
    vwork: tuple,
) -> None:
    """g <- gradient of the corrected critic's and actor's loss (module docstring) on the
    transitions ``batch``; the same per-state bookkeeping as nets.a2c_gradient.

    Args:
        p, s, a, r, s2, cont, link, mu, newest, hp, work, vwork: as for :func:`vtrace_targets`.
        batch: the replayed slots.
        g: the gradient, overwritten.
    """
    index, states, value, sum_dv, sum_adv, entry_state, entry_adv = (
        work[0],
        work[1],
        work[2],
        work[3],
        work[4],
        work[14],
        work[15],
    )
    vtrace_targets(p, s, a, r, s2, cont, link, mu, newest, hp, work, vwork)
    v_s, target, adv = vwork[0], vwork[1], vwork[2]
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
        sum_dv[d] += (error + error) / hp[N_BATCH]
        sum_adv[d, a[b]] += adv[b] / hp[N_BATCH]
        entry_state[i], entry_adv[i] = d, adv[b]
    backward_by_state(p, n_distinct, hp, g, work)


@njit(cache=True)
def neg_log_pi(logits: np.ndarray, k: int) -> float:
    """-log softmax(logits)[k], by log-sum-exp in float64.

    Args:
        logits: the actor's logits at one state (4,).
        k: the action.

    Returns:
        -log pi(k).
    """
    top = logits[0]
    for j in range(1, A):
        top = max(top, logits[j])
    total = 0.0
    for j in range(A):
        total += np.exp(np.float64(logits[j] - top))
    return np.log(total) - (logits[k] - top)


@njit(cache=True)
def prior_gradient(p: np.ndarray, warm: np.ndarray, beta: float, g: np.ndarray) -> float:
    """g <- d/dp of beta * mean_s KL(onehot(warm[s]) || pi_p(.|s)) (actor entries only); returns it.

    Args:
        p: the learner's flat weights.
        warm: the warm policy's action at each state (64,).
        beta: the prior's weight.
        g: the gradient, overwritten.

    Returns:
        The prior's value beta * mean_s KL.
    """
    dt = p.dtype
    h1, h2, logits, pi = np.empty(H1, dt), np.empty(H2, dt), np.empty(A, dt), np.empty(A, dt)
    grad_logits, back = np.empty(A, dt), np.empty(H1, dt)
    g[:] = 0.0
    value, scale = 0.0, beta / N_STATES
    for s in range(N_STATES):
        actor_forward(p, s, h1, h2, logits)
        softmax(logits, pi, 0.0)
        value += scale * neg_log_pi(logits, warm[s])
        for k in range(A):
            grad_logits[k] = scale * (pi[k] - (1.0 if k == warm[s] else 0.0))
        actor_backward(p, s, grad_logits, h1, h2, back, g)
    return value


@njit(cache=True)
def warm_kl(p: np.ndarray, warm: np.ndarray) -> float:
    """mean over the 64 states of KL(onehot(warm[s]) || pi_p(.|s)) = -log pi_p(warm(s)|s) (log-sum-exp).

    Args:
        p: the learner's flat weights.
        warm: the warm policy's action at each state (64,).

    Returns:
        The mean KL.
    """
    dt = p.dtype
    h1, h2, logits = np.empty(H1, dt), np.empty(H2, dt), np.empty(A, dt)
    value = 0.0
    for s in range(N_STATES):
        actor_forward(p, s, h1, h2, logits)
        value += neg_log_pi(logits, warm[s])
    return value / N_STATES


@njit(cache=True)
def distil(p: np.ndarray, warm: np.ndarray, steps: int, lr: float) -> float:
    """``steps`` full-batch gradient-descent steps of rate ``lr`` on the actor's weights (in place)
    on mean_s -log pi(warm(s)|s); returns the share of the 64 states where the actor's argmax is warm(s).

    Args:
        p: the learner's flat weights, updated in place.
        warm: the warm policy's action at each state (64,).
        steps: gradient-descent steps.
        lr: their rate.

    Returns:
        :func:`fit` after the steps.
    """
    g = np.zeros_like(p)
    for _ in range(steps):
        prior_gradient(p, warm, 1.0, g)
        for i in range(V1):
            p[i] -= lr * g[i]
    return fit(p, warm)


@njit(cache=True)
def fit(p: np.ndarray, warm: np.ndarray) -> float:
    """Share of the 64 states at which the actor's argmax action is warm[s].

    Args:
        p: the learner's flat weights.
        warm: the warm policy's action at each state (64,).

    Returns:
        The share, in [0, 1].
    """
    dt = p.dtype
    h1, h2, logits = np.empty(H1, dt), np.empty(H2, dt), np.empty(A, dt)
    same = 0
    for s in range(N_STATES):
        actor_forward(p, s, h1, h2, logits)
        same += argmax(logits) == warm[s]
    return same / N_STATES
