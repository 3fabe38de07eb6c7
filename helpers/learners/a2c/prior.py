"""The KL prior channel of the compiled A2C learner (with its decay and the resampling of the warm
policy), and the KL toward the warm policy that the uptake channel records and distillation minimises.

The warm policy here is a deterministic table warm (S,) of actions (S: the world's states), so its distribution
pi_warm(.|s) is one-hot and KL(pi_warm || pi_theta)(s) = -log pi_theta(warm(s)|s): the prior and
the distillation are cross-entropies toward the warm policy's actions.

* **Prior** (:func:`prior_gradient`): beta * mean over the S states of KL(pi_warm || pi_theta),
  added to the actor's loss; its gradient in the logits is beta / S * (pi_theta - onehot(warm)).
  beta falls linearly to 0 over ``prior_episodes`` episodes (0: constant), and the gradient is
  recomputed every ``prior_every`` updates (reused in between).
  With ``prior_states = "batch"`` (:func:`batch_prior_gradient`) the mean runs instead over the
  states of the update's batch (the states the learner visits, each as often as the batch holds
  it), recomputed at every update: one pass per distinct batch state instead of S.
* **Resampling** (``resample_patience`` > 0, with a pool of k warm policies per run, pool[0] the
  warm policy): after every episode the greedy walk's progress is the smallest goal distance it
  reaches (:func:`greedy_closest`); when ``patience`` episodes in a row bring no walk closer to G
  than the best since the warm policy last moved, the warm policy moves to the pool's next row
  (cyclically): behaviour, prior and KL record follow it, the prior's gradient is recomputed at
  the next update and its decay starts again from that episode. Every episode counts.
* **Initialisation** (:func:`distil`): that loss with beta = 1, minimised by ``steps`` full-batch
  gradient-descent steps of rate ``lr`` on the actor's weights, before episode 1.
* **Uptake** (:func:`warm_kl`): mean_s KL(pi_warm || pi_theta), the prior's loss at beta = 1 (the
  channel that records it is :mod:`helpers.learners.a2c.uptake`).

The channel (registered in :mod:`helpers.learners.a2c.channels`): :func:`settings_record` (None when
off), :func:`start` (one run's state), :func:`before_episode` (the episode's beta),
:func:`after_gradient` (adds the prior's gradient) and :func:`after_episode` (resampling).
"""

from collections import namedtuple

import numpy as np

from helpers.jit import njit
from helpers.learners.a2c.nets import A, H1, H2, actor_backward, actor_forward, argmax, blocks, layout_of, softmax

Prior = namedtuple("Prior", "beta episodes every on_batch patience pools")
Prior.__doc__ = """The channel's settings: beta (in the weights' dtype), its decay length in episodes (0: none),
the updates between two evaluations of its gradient, whether its mean runs over the batch's states
(else over all S), the resampling patience (0: never move) and the runs' pools of warm policies (n, k, S)."""
PriorState = namedtuple(
    "PriorState", "beta episodes every on_batch patience pool dist g count beta_now n_prior moved_at best stale moves"
)
PriorState.__doc__ = """One run's state: beta (0 without a warm policy), the decay, gradient, batch and patience settings
(patience 0 without a warm policy), its pool (k, S) and goal distances (S,; empty when it does
not resample), the prior's gradient, a count per state (scratch of the batch prior); one-element
arrays: the episode's beta, the updates since
the gradient was last computed from the warm policy in use, the episode it moved at, the walk's
best distance since, the episodes without progress and the moves."""


def settings_record(settings, dtype: str, pools: np.ndarray) -> Prior | None:
    """The channel's settings of :class:`helpers.learners.a2c.channels.ChannelSettings` ``settings`` for the
    runs whose pools of warm policies are ``pools`` (n, k, S), or None when there is neither a prior
    (prior_beta 0) nor resampling."""
    if settings.prior_beta == 0 and settings.resample_patience == 0:
        return None
    beta = np.array(settings.prior_beta, dtype)[()]
    on_batch = settings.prior_states == "batch"
    return Prior(beta, settings.prior_episodes, settings.prior_every, on_batch, settings.resample_patience, pools)


@njit(cache=True)
def start(cfg: Prior | None, i: int, p: np.ndarray, task, warm: np.ndarray) -> PriorState | None:
    """Run ``i``'s state, from its weights ``p``, task and warm policy (None when the channel is off)."""
    if cfg is None:
        return None
    has_warm = warm[0] >= 0
    patience = cfg.patience if has_warm else 0
    dist = goal_distances(task.next_state, task.terminal, task.goal) if patience > 0 else np.zeros(0, np.int64)
    return PriorState(
        np.float64(cfg.beta) if has_warm else 0.0,
        cfg.episodes,
        cfg.every,
        cfg.on_batch,
        patience,
        cfg.pools[i],
        dist,
        np.zeros_like(p),
        np.zeros(len(warm), np.int64),
        np.zeros(1),
        np.zeros(1, np.int64),
        np.zeros(1, np.int64),
        np.full(1, len(warm) + 1),  # farther than any goal distance
        np.zeros(1, np.int64),
        np.zeros(1, np.int64),
    )


@njit(cache=True)
def before_episode(st: PriorState | None, episode: int) -> None:
    """The episode's beta: beta, or beta decaying to 0 over ``episodes`` from the last move."""
    if st is not None:
        beta = st.beta
        if st.episodes > 0:
            beta *= max(1.0 - (episode - st.moved_at[0]) / st.episodes, 0.0)
        st.beta_now[0] = beta


@njit(cache=True)
def after_gradient(
    st: PriorState | None, p: np.ndarray, warm: np.ndarray, g: np.ndarray, states: np.ndarray, batch: np.ndarray
) -> None:
    """g += the prior's gradient toward ``warm`` at the episode's beta: over all states (recomputed
    every ``every`` updates) or over the states ``states[batch]`` of the update's batch."""
    if st is not None and st.beta_now[0] > 0:
        if st.on_batch:
            batch_prior_gradient(p, warm, st.beta_now[0], states, batch, st.g, st.count)
        elif st.n_prior[0] % st.every == 0:
            prior_gradient(p, warm, st.beta_now[0], st.g)
        st.n_prior[0] += 1
        g += st.g


@njit(cache=True)
def after_episode(st: PriorState | None, p: np.ndarray, task, max_eval_steps: int, episode: int, warm: np.ndarray):
    """The warm policy for the next episode: the pool's next row after ``patience`` episodes without
    progress of the greedy walk (module docstring), else ``warm``."""
    if st is None or st.patience == 0:
        return warm
    closest = greedy_closest(p, task.start, task.next_state, task.terminal, st.dist, max_eval_steps)
    if closest < st.best[0]:
        st.best[0], st.stale[0] = closest, 0
    else:
        st.stale[0] += 1
    if st.stale[0] < st.patience:
        return warm
    st.moves[0] += 1
    st.moved_at[0], st.best[0], st.stale[0], st.n_prior[0] = episode + 1, len(warm) + 1, 0, 0
    return st.pool[st.moves[0] % len(st.pool)]


@njit(cache=True)
def moves(st: PriorState | None) -> int:
    """How often the run's warm policy moved to the next of its pool."""
    return 0 if st is None else st.moves[0]


@njit(cache=True)
def goal_distances(next_state: np.ndarray, terminal: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """(S,) fewest moves from each state to G (0 at G; S at holes and at states cut off from G).

    Args:
        next_state, terminal, goal: the task's dynamics.

    Returns:
        The int64 distances (S,).
    """
    n_states = len(terminal)
    dist = np.full(n_states, n_states, np.int64)
    for s in range(n_states):
        if goal[s]:
            dist[s] = 0
    for _ in range(n_states):
        changed = False
        for s in range(n_states):
            if not terminal[s]:
                for a in range(A):
                    d = dist[next_state[s, a]] + 1
                    if d < dist[s]:
                        dist[s], changed = d, True
        if not changed:
            break
    return dist


@njit(cache=True)
def greedy_closest(
    p: np.ndarray, start: int, next_state: np.ndarray, terminal: np.ndarray, dist: np.ndarray, max_steps: int
) -> int:
    """The smallest goal distance ``dist`` of the states that the greedy walk of
    :func:`greedy_reaches_goal` visits (0: it reaches G).

    Args:
        p, start, next_state, terminal, max_steps: as for :func:`greedy_reaches_goal`.
        dist: :func:`goal_distances` of the task.

    Returns:
        The smallest distance on the walk.
    """
    w = blocks(p)
    dt = p.dtype
    h1, h2, logits = np.empty(H1, dt), np.empty(H2, dt), np.empty(A, dt)
    seen = np.zeros(len(terminal), np.bool_)
    s, closest = start, dist[start]
    for _ in range(max_steps):
        seen[s] = True
        actor_forward(w, s, h1, h2, logits)
        s = next_state[s, argmax(logits)]
        closest = min(closest, dist[s])
        if terminal[s] or seen[s]:
            break
    return closest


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
        warm: the warm policy's action at each state (S,).
        beta: the prior's weight.
        g: the gradient, overwritten.

    Returns:
        The prior's value beta * mean_s KL.
    """
    w, dg = blocks(p), blocks(g)
    dt = p.dtype
    h1, h2, logits, pi = np.empty(H1, dt), np.empty(H2, dt), np.empty(A, dt), np.empty(A, dt)
    grad_logits, back = np.empty(A, dt), np.empty(H1, dt)
    g[:] = 0.0
    value, scale = 0.0, beta / len(warm)
    for s in range(len(warm)):
        value += kl_term(w, dg, s, warm[s], scale, h1, h2, logits, pi, grad_logits, back)
    return value


@njit(cache=True, inline="always")
def kl_term(w, dg, s: int, action: int, scale: float, h1, h2, logits, pi, grad_logits, back) -> float:
    """dg += the gradient of scale * KL(onehot(action) || pi(.|s)) at state ``s``; returns that term's value.
    ``w``, ``dg``: blocks of the weights and of the gradient; the rest: the actor's scratch arrays."""
    actor_forward(w, s, h1, h2, logits)
    softmax(logits, pi, 0.0)
    value = scale * neg_log_pi(logits, action)
    for k in range(A):
        grad_logits[k] = scale * (pi[k] - (1.0 if k == action else 0.0))
    actor_backward(w, s, grad_logits, h1, h2, back, dg)
    return value


@njit(cache=True)
def batch_prior_gradient(
    p: np.ndarray,
    warm: np.ndarray,
    beta: float,
    states: np.ndarray,
    batch: np.ndarray,
    g: np.ndarray,
    count: np.ndarray,
) -> float:
    """g <- d/dp of beta * mean over the batch of KL(onehot(warm[s_b]) || pi_p(.|s_b)), s_b = states[b]
    for b in ``batch`` (actor entries only), with one pass per distinct state; returns the value.

    Args:
        p: the learner's flat weights.
        warm: the warm policy's action at each state (S,).
        beta: the prior's weight.
        states: the replay memory's states, per slot.
        batch: the replayed slots.
        g: the gradient, overwritten.
        count: (S,) zeros, left zeros (scratch: how often the batch holds each state).

    Returns:
        The prior's value beta * mean over the batch of KL.
    """
    w, dg = blocks(p), blocks(g)
    dt = p.dtype
    h1, h2, logits, pi = np.empty(H1, dt), np.empty(H2, dt), np.empty(A, dt), np.empty(A, dt)
    grad_logits, back = np.empty(A, dt), np.empty(H1, dt)
    g[:] = 0.0
    for b in batch:
        count[states[b]] += 1
    value = 0.0
    for b in batch:  # each distinct state once, in the order of its first slot in the batch
        s = states[b]
        if count[s] > 0:
            value += kl_term(w, dg, s, warm[s], beta * count[s] / len(batch), h1, h2, logits, pi, grad_logits, back)
            count[s] = 0
    return value


@njit(cache=True)
def warm_kl(p: np.ndarray, warm: np.ndarray) -> float:
    """mean over the S states of KL(onehot(warm[s]) || pi_p(.|s)) = -log pi_p(warm(s)|s) (log-sum-exp).

    Args:
        p: the learner's flat weights.
        warm: the warm policy's action at each state (S,).

    Returns:
        The mean KL.
    """
    w = blocks(p)
    dt = p.dtype
    h1, h2, logits = np.empty(H1, dt), np.empty(H2, dt), np.empty(A, dt)
    value = 0.0
    for s in range(len(warm)):
        actor_forward(w, s, h1, h2, logits)
        value += neg_log_pi(logits, warm[s])
    return value / len(warm)


@njit(cache=True)
def distil(p: np.ndarray, warm: np.ndarray, steps: int, lr: float) -> float:
    """``steps`` full-batch gradient-descent steps of rate ``lr`` on the actor's weights (in place)
    on mean_s -log pi(warm(s)|s); returns the share of the S states where the actor's argmax is warm(s).

    Args:
        p: the learner's flat weights, updated in place.
        warm: the warm policy's action at each state (S,).
        steps: gradient-descent steps.
        lr: their rate.

    Returns:
        :func:`fit` after the steps.
    """
    g = np.zeros_like(p)
    actor = layout_of(p).v1  # the actor's weights come first
    for _ in range(steps):
        prior_gradient(p, warm, 1.0, g)
        for i in range(actor):
            p[i] -= lr * g[i]
    return fit(p, warm)


@njit(cache=True)
def fit(p: np.ndarray, warm: np.ndarray) -> float:
    """Share of the S states at which the actor's argmax action is warm[s].

    Args:
        p: the learner's flat weights.
        warm: the warm policy's action at each state (S,).

    Returns:
        The share, in [0, 1].
    """
    w = blocks(p)
    dt = p.dtype
    h1, h2, logits = np.empty(H1, dt), np.empty(H2, dt), np.empty(A, dt)
    same = 0
    for s in range(len(warm)):
        actor_forward(w, s, h1, h2, logits)
        same += argmax(logits) == warm[s]
    return same / len(warm)
