"""One A2C learner's networks as flat weights, for the compiled kernel (numba).

The flat layout of one learner's weights (actor S->4->128->4, critic S->4->1 for a world of S
states: :func:`layout`, which every kernel reads from the weights' length), the counter-based random
stream, the forward and backward passes of both networks, the action choice, the A2C gradient over
a replayed batch and the SGD step. The loop that uses them is
:mod:`helpers.learners.a2c.kernel`; settings and the batched entry point are in
:mod:`helpers.learners.a2c.train`. Kernels get their float constants as a :class:`Hyper` record of
scalars in the weights' dtype, so that float32 arithmetic stays float32.
"""

from collections import namedtuple
from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike

from helpers.env.frozenlake import N_ACTIONS
from helpers.jit import njit

H1, H2, HC = 4, 128, 4  # actor hidden sizes, critic hidden size
A = N_ACTIONS
ACTOR_KEYS = ("w1", "b1", "w2", "b2", "w3", "b3")
CRITIC_KEYS = ("v1", "c1", "v2", "c2")
Layout = namedtuple("Layout", "n_states " + " ".join(ACTOR_KEYS + CRITIC_KEYS) + " n_params")
Layout.__doc__ = """Where each weight starts in one learner's flat vector for a world of ``n_states`` states
(:func:`layout`), and the vector's length."""
# Weights per state (the first layer of both networks: one kernel row per one-hot state) and the rest.
PER_STATE, FIXED = H1 + HC, H1 + H1 * H2 + H2 + H2 * A + A + HC + HC + 1
# blocks() and the small passes that take its blocks are inlined into their callers: a call would pass
# each of the ten blocks as an array of its own, reference-counted on the way in and out.
inlined = njit(cache=True, inline="always")


def shapes(n_states: int) -> dict[str, tuple[int, ...]]:
    """The weights' shapes by name, in the flat vector's order (kernels (in, out))."""
    return {
        "w1": (n_states, H1),
        "b1": (H1,),
        "w2": (H1, H2),
        "b2": (H2,),
        "w3": (H2, A),
        "b3": (A,),
        "v1": (n_states, HC),
        "c1": (HC,),
        "v2": (HC, 1),
        "c2": (1,),
    }


@njit(cache=True)
def layout(n_states: int) -> Layout:
    """One learner's weights as one flat vector: the actor's kernels (in, out) row-major and biases,
    then the critic's, in the order of :func:`shapes`."""
    w1 = 0
    b1 = w1 + n_states * H1
    w2 = b1 + H1
    b2 = w2 + H1 * H2
    w3 = b2 + H2
    b3 = w3 + H2 * A
    v1 = b3 + A
    c1 = v1 + n_states * HC
    v2 = c1 + HC
    c2 = v2 + HC
    return Layout(n_states, w1, b1, w2, b2, w3, b3, v1, c1, v2, c2, c2 + 1)


@njit(cache=True)
def layout_of(p: np.ndarray) -> Layout:
    """The :class:`Layout` of the flat weights (or gradient) ``p``: its length fixes the number of states."""
    return layout((len(p) - FIXED) // PER_STATE)


Blocks = namedtuple("Blocks", ACTOR_KEYS + CRITIC_KEYS)
Blocks.__doc__ = """Flat weights (or a gradient) cut into its ten blocks, each a view (:func:`blocks`)."""


@inlined
def blocks(p: np.ndarray) -> Blocks:
    """The blocks of the flat weights (or gradient) ``p``, as views: the kernels index a block from
    0 (an index numba knows to be non-negative, so its loops vectorise as with constant offsets)."""
    o = layout_of(p)
    return Blocks(
        p[o.w1 : o.b1],
        p[o.b1 : o.w2],
        p[o.w2 : o.b2],
        p[o.b2 : o.w3],
        p[o.w3 : o.b3],
        p[o.b3 : o.v1],
        p[o.v1 : o.c1],
        p[o.c1 : o.v2],
        p[o.v2 : o.c2],
        p[o.c2 : o.n_params],
    )


def n_states_of(n_params: int) -> int:
    """The number of states of flat weights of length ``n_params``, or a ValueError if no world has it."""
    n_states = (n_params - FIXED) // PER_STATE
    if n_states < 1 or layout(n_states).n_params != n_params:
        raise ValueError(
            f"flat weights of length {n_params} fit no world: a learner has {PER_STATE} per state and {FIXED} more"
        )
    return n_states


Hyper = namedtuple("Hyper", "gamma lr momentum n_batch tiny clip")
Hyper.__doc__ = """The A2C's float constants, each a scalar of the weights' dtype (so that float32 arithmetic
stays float32): discount, learning rate, momentum, batch size (the mean's divisor), the flush
threshold (see FLUSH_MARGIN; 0 for none) and the gradient-norm clip (0 for none); built by
:meth:`helpers.learners.a2c.train.A2CSettings.hyper`."""
# Weights, velocities and action probabilities below the smallest normal number times 2**26
# (float32: about 8e-31) are set to zero: the values derived from them in an update (errors,
# gradients, steps) are about 1e-8 of them at the least, so none of those falls into the
# subnormal range either.
FLUSH_MARGIN = 26
# Per-run diagnostics, summed over the updates of the first ``warm_start`` episodes (the same
# episodes in a standard run): the pushes of the replayed entries on the actor by the source of
# their action (see record_pushes), their numbers, the L2 norm of the actor's gradient (before any
# clipping) and the number of updates.
SOURCES = ("random", "warm", "actor")
DIAGNOSTICS = ("push_random", "push_warm", "push_actor", "n_random", "n_warm", "n_actor", "actor_grad", "n_updates")
PUSH, COUNT, ACTOR_GRAD, N_UPDATES = 0, 3, 6, 7


# ----------------------------------------------------------------------------- randomness
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S11, _S27, _S30, _S31 = np.uint64(11), np.uint64(27), np.uint64(30), np.uint64(31)


@njit(cache=True)
def _splitmix(z):
    """SplitMix64's output function (wrapping uint64 arithmetic)."""
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@njit(cache=True)
def uniform(key: np.uint64, counter: np.uint64, n: int, j: int) -> float:
    """Draw ``j`` (0-based) of the ``n`` uniforms in [0, 1) of step ``counter`` of stream ``key``.

    Counter-based, so a run's draws depend only on its own seed and step count, never on
    which other runs share a process or a chunk.
    """
    z = key + counter * np.uint64(n) * _GOLDEN + np.uint64(j + 1) * _GOLDEN
    return np.float64(_splitmix(_splitmix(z)) >> _S11) * 2.0**-53


def learner_keys(seeds: Iterable[int]) -> np.ndarray:
    """One 64-bit stream key per run seed.

    Args:
        seeds: the runs' seeds.

    Returns:
        The uint64 keys, one per seed.
    """
    return np.array([np.random.SeedSequence(int(s)).generate_state(1, np.uint64)[0] for s in seeds], dtype=np.uint64)


def uniforms(keys: ArrayLike, counters: ArrayLike, n: int) -> np.ndarray:
    """(L, n) uniforms of step ``counters`` (L,) of the streams ``keys`` (L,) (see :func:`uniform`).

    Args:
        keys: L stream keys.
        counters: the step of each stream.
        n: uniforms per step.

    Returns:
        The uniforms (L, n).
    """
    return _uniforms(np.asarray(keys, np.uint64), np.asarray(counters, np.uint64), n)


@njit(cache=True)
def _uniforms(keys, counters, n):
    out = np.empty((len(keys), n))
    for i in range(len(keys)):
        for j in range(n):
            out[i, j] = uniform(keys[i], counters[i], n, j)
    return out


# ----------------------------------------------------------------------------- the kernels
@njit(cache=True)
def _keep_if(x, on):
    """x * on as numpy computes it: x where on, else 0 (and NaN stays NaN)."""
    return x if on else x - x


@inlined
def actor_hidden(w: Blocks, s: int, h1: np.ndarray, h2: np.ndarray) -> None:
    """h1, h2 <- the actor's hidden activations at the one-hot state s (``w``: the weights' :func:`blocks`)."""
    for k in range(H1):
        h1[k] = np.maximum(w.w1[s * H1 + k] + w.b1[k], 0.0)  # a one-hot input picks a kernel row
    h2[:] = 0.0
    for k in range(H1):
        for j in range(H2):
            h2[j] += h1[k] * w.w2[k * H2 + j]
    for j in range(H2):
        h2[j] = np.maximum(h2[j] + w.b2[j], 0.0)


@inlined
def actor_forward(w: Blocks, s: int, h1: np.ndarray, h2: np.ndarray, logits: np.ndarray) -> None:
    """Logits of pi(.|s) at the one-hot state s (``w``: the weights' blocks); h1, h2 keep the hidden activations."""
    actor_hidden(w, s, h1, h2)
    logits[:] = 0.0
    for j in range(H2):
        for a in range(A):
            logits[a] += h2[j] * w.w3[j * A + a]
    for a in range(A):
        logits[a] += w.b3[a]


@inlined
def actor_logits_pair(w: Blocks, h2: np.ndarray, h2_other: np.ndarray, logits: np.ndarray, other: np.ndarray) -> None:
    """logits, other <- the actor's output layer at two states from their activations h2, h2_other:
    :func:`actor_forward`'s sums over the hidden units, in its order (the same values), with the
    two states' eight sums interleaved in registers (H1 = A = 4), so that each addition waits less
    for the one before it."""
    a0 = a1 = a2 = a3 = b0 = b1 = b2 = b3 = w.w3.dtype.type(0)
    for j in range(H2):
        i, x, y, w3 = j * A, h2[j], h2_other[j], w.w3
        a0, a1, a2, a3 = a0 + x * w3[i], a1 + x * w3[i + 1], a2 + x * w3[i + 2], a3 + x * w3[i + 3]
        b0, b1, b2, b3 = b0 + y * w3[i], b1 + y * w3[i + 1], b2 + y * w3[i + 2], b3 + y * w3[i + 3]
    logits[0], logits[1], logits[2], logits[3] = a0 + w.b3[0], a1 + w.b3[1], a2 + w.b3[2], a3 + w.b3[3]
    other[0], other[1], other[2], other[3] = b0 + w.b3[0], b1 + w.b3[1], b2 + w.b3[2], b3 + w.b3[3]


@inlined
def critic_forward(w: Blocks, s: int, h: np.ndarray) -> float:
    """V(s) at the one-hot state s (``w``: the weights' blocks); h keeps the hidden activations."""
    for k in range(HC):
        h[k] = np.maximum(w.v1[s * HC + k] + w.c1[k], 0.0)
    v = h[0] * w.v2[0]
    for k in range(1, HC):
        v += h[k] * w.v2[k]
    return v + w.c2[0]


@njit(cache=True)
def argmax(x: np.ndarray) -> int:
    """Index of the largest entry, ties to the lowest, the first NaN if any (numpy's rule)."""
    best = 0
    for i in range(1, len(x)):
        if x[i] > x[best] or (x[i] != x[i] and x[best] == x[best]):
            best = i
    return best


@njit(cache=True)
def softmax(logits: np.ndarray, out: np.ndarray, tiny: float) -> None:
    """pi = exp(logits - logsumexp(logits)) in the dtype of ``out``; probabilities below ``tiny``
    (the smallest normal number, or 0 for none) are set to zero."""
    top = logits[0]
    for a in range(1, A):
        top = np.maximum(top, logits[a])
    total = np.exp(logits[0] - top)
    for a in range(1, A):
        total += np.exp(logits[a] - top)
    log_total = np.log(total)
    for a in range(A):
        out[a] = np.exp((logits[a] - top) - log_total)
        if out[a] < tiny:
            out[a] = 0.0


@njit(cache=True)
def sample_action(logits: np.ndarray, u: float, draw: np.ndarray) -> int:
    """A draw from pi(.|s) by inversion of the uniform ``u``, pi in float64 (``draw``: (2, A) float64
    scratch, the logits and pi)."""
    draw[0] = logits
    pi = draw[1]
    softmax(draw[0], pi, 0.0)
    action, cumulative = 0, 0.0
    for a in range(A):
        cumulative += pi[a]
        if cumulative <= u:
            action += 1
    return min(action, A - 1)


@njit(cache=True)
def choose_action(
    p: np.ndarray,
    s: int,
    u0: float,
    u1: float,
    u2: float,
    eps: float,
    warm_action: int,
    sample: bool,
    h1: np.ndarray,
    h2: np.ndarray,
    logits: np.ndarray,
    draw: np.ndarray,
) -> tuple[int, int]:
    """(action, its source): ε-greedy over the actor, or over the warm-start policy where
    ``warm_action`` >= 0; the source is 0 for a random action, 1 for the warm-start policy's,
    2 for the actor's (see SOURCES).

    Args:
        p: the learner's flat weights.
        s: the state.
        u0, u1, u2: the step's uniforms: explore coin, random action, policy draw.
        eps: the exploration rate.
        warm_action: the warm-start policy's action at s, or -1 to follow the actor.
        sample: draw the actor's action from pi (True) or take its argmax.
        h1, h2, logits: scratch for :func:`actor_forward`.
        draw: scratch for :func:`sample_action`.

    Returns:
        The action and its source.
    """
    if u0 < eps:
        return min(int(u1 * A), A - 1), 0
    if warm_action >= 0:
        return warm_action, 1
    actor_forward(blocks(p), s, h1, h2, logits)
    return (sample_action(logits, u2, draw) if sample else argmax(logits)), 2


Workspace = namedtuple(
    "Workspace",
    "index states value sum_dv sum_adv dv adv pi grad_logits h1 h2 logits back hc entry_state entry_adv entry_pi "
    "state_h1 state_h2 state_logits",
)
Workspace.__doc__ = """Scratch arrays of a learner's updates (:func:`workspace`): state -> its position among the
batch's distinct states (-1: none), the distinct states, V, the sums of d critic loss / d V and of
the advantages / n by action, their casts, pi, d loss / d logits, one state's activations and
logits, d loss / d h1, the critic's activations; per batch entry its distinct state's position and
its advantage, per distinct state pi(.|s) (for :func:`record_pushes`); per distinct state the
actor's activations and logits."""


@njit(cache=True)
def workspace(p: np.ndarray, batch_size: int) -> Workspace:
    """The :class:`Workspace` of a learner's updates, made once per run (see :func:`a2c_gradient`)."""
    dt = p.dtype
    return Workspace(
        np.full(layout_of(p).n_states, -1),
        np.empty(batch_size, np.int64),
        np.empty(batch_size, dt),
        np.zeros(batch_size),
        np.zeros((batch_size, A)),
        np.empty(batch_size, dt),
        np.empty(A, dt),
        np.empty(A, dt),
        np.empty(A, dt),
        np.empty(H1, dt),
        np.empty(H2, dt),
        np.empty(A, dt),
        np.empty(H1, dt),
        np.empty(HC, dt),
        np.empty(batch_size, np.int64),
        np.empty(batch_size),
        np.empty((batch_size, A)),
        np.empty((batch_size, H1), dt),
        np.empty((batch_size, H2), dt),
        np.empty((batch_size, A), dt),
    )


@njit(cache=True)
def a2c_gradient(
    p: np.ndarray,
    s: np.ndarray,
    a: np.ndarray,
    r: np.ndarray,
    s2: np.ndarray,
    cont: np.ndarray,
    batch: np.ndarray,
    hp: Hyper,
    g: np.ndarray,
    work: Workspace,
) -> None:
    """g <- gradient of the critic's and the actor's loss on the transitions ``batch`` (indices)
    of (s, a, r, s', 1 - terminated).

    Per-sample terms are summed per distinct state (in float64, then cast), and each network
    runs its backward pass once per distinct state. ``work``: see :func:`workspace`.

    Args:
        p: the learner's flat weights.
        s, a, r, s2, cont: the replay memory's transitions, per slot.
        batch: the replayed slots.
        hp: the kernels' float constants (:class:`Hyper`; gamma, n_batch and tiny are read).
        g: the gradient, overwritten.
        work: :func:`workspace`'s scratch arrays.
    """
    w = blocks(p)
    index, states, value, sum_dv, sum_adv, hc = work.index, work.states, work.value, work.sum_dv, work.sum_adv, work.hc
    entry_state, entry_adv = work.entry_state, work.entry_adv
    g[:] = 0.0
    n_distinct = 0  # index: state -> its position among the batch's distinct states
    for i in range(len(batch)):
        b = batch[i]
        d = index[s[b]]
        if d < 0:
            d, n_distinct = n_distinct, n_distinct + 1
            index[s[b]], states[d] = d, s[b]
            value[d] = critic_forward(w, s[b], hc)  # V at each distinct state
            sum_dv[d] = 0.0
            sum_adv[d] = 0.0
        target = r[b] + hp.gamma * critic_forward(w, s2[b], hc) * cont[b]
        error = value[d] - target
        sum_dv[d] += (error + error) / hp.n_batch  # d critic loss / d V
        sum_adv[d, a[b]] += (target - value[d]) / hp.n_batch  # A_b / n by state and action
        entry_state[i], entry_adv[i] = d, target - value[d]
    backward_by_state(p, n_distinct, hp, g, work)


@njit(cache=True)
def backward_by_state(p: np.ndarray, n_distinct: int, hp: Hyper, g: np.ndarray, work: Workspace) -> None:
    """g += both networks' gradients from the per-state sums that the batch loop of
    :func:`a2c_gradient` (or of helpers.learners.a2c.offpolicy.vtrace_gradient) left in ``work``:
    d critic loss / d V and the advantages / n by action, at each of the ``n_distinct`` states."""
    w, dg = blocks(p), blocks(g)
    states, dv, adv, pi, grad_logits, hc = work.states, work.dv, work.adv, work.pi, work.grad_logits, work.hc
    h1s, h2s, logits = work.state_h1, work.state_h2, work.state_logits
    dv[:n_distinct] = work.sum_dv[:n_distinct]
    for d in range(n_distinct):
        work.index[states[d]] = -1
        critic_forward(w, states[d], hc)
        critic_backward(w, states[d], dv[d], hc, dg)
        actor_hidden(w, states[d], h1s[d], h2s[d])
    for d in range(0, n_distinct, 2):  # the actor's logits, two states at a time (the last one twice)
        other = min(d + 1, n_distinct - 1)
        actor_logits_pair(w, h2s[d], h2s[other], logits[d], logits[other])
    for d in range(n_distinct):
        # actor: d(-sum_b A_b log pi(a_b|s) / n) / d logits = pi * sum_a adv[a] - adv
        softmax(logits[d], pi, hp.tiny)
        work.entry_pi[d] = pi
        adv[:] = work.sum_adv[d]
        total = adv[0]
        for k in range(1, A):
            total += adv[k]
        for k in range(A):
            grad_logits[k] = pi[k] * total - adv[k]
        actor_backward(w, states[d], grad_logits, h1s[d], h2s[d], work.back, dg)


@njit(cache=True)
def record_pushes(
    a: np.ndarray, source: np.ndarray, batch: np.ndarray, work: Workspace, diagnostics: np.ndarray
) -> None:
    """diagnostics += the size of each batch entry's push on the actor, by where its action came
    from (source 0: random, 1: warm-start policy, 2: the actor): |A_b| * ||pi(.|s_b) - e_(a_b)||,
    the length of that entry's term of d actor loss / d logits (before the mean over the batch).
    Uses the advantages and probabilities that :func:`a2c_gradient` left in ``work``."""
    entry_state, entry_adv, entry_pi = work.entry_state, work.entry_adv, work.entry_pi
    for i in range(len(batch)):
        b = batch[i]
        pi = entry_pi[entry_state[i]]
        length = 0.0
        for k in range(A):
            e = pi[k] - (1.0 if k == a[b] else 0.0)
            length += e * e
        diagnostics[PUSH + source[b]] += abs(entry_adv[i]) * np.sqrt(length)
        diagnostics[COUNT + source[b]] += 1


@njit(cache=True)
def record_update(
    a: np.ndarray, source: np.ndarray, batch: np.ndarray, work: Workspace, g: np.ndarray, diagnostics: np.ndarray
) -> None:
    """diagnostics += one update's record (see DIAGNOSTICS): the pushes of its batch entries
    (:func:`record_pushes`), the L2 norm of the actor's gradient ``g`` and the update itself."""
    o = layout_of(g)
    record_pushes(a, source, batch, work, diagnostics)
    diagnostics[ACTOR_GRAD] += norm(g, 0, o.v1)
    diagnostics[N_UPDATES] += 1


@njit(cache=True)
def norm(g: np.ndarray, lo: int, hi: int) -> float:
    """L2 norm of g[lo:hi] (in float64)."""
    total = 0.0
    for i in range(lo, hi):
        if g[i] != 0:  # most of an update's gradient is zero, and a zero adds nothing (the sum is never -0)
            total += np.float64(g[i]) * np.float64(g[i])
    return np.sqrt(total)


@njit(cache=True)
def clip_gradient(g: np.ndarray, clip: float) -> None:
    """Scale the actor's gradient g[:v1] and the critic's g[v1:], each, down to L2 norm ``clip``
    when longer (gradient-norm clipping per network)."""
    o = layout_of(g)
    for lo, hi in ((0, o.v1), (o.v1, o.n_params)):
        length = norm(g, lo, hi)
        if length > clip:
            scale = clip / length
            for i in range(lo, hi):
                g[i] *= scale


@inlined
def critic_backward(w: Blocks, s: int, grad_v: float, h: np.ndarray, d: Blocks) -> None:
    """d += the critic's weight gradients at state s from d loss / d V (``w``, ``d``: the weights' and the
    gradient's blocks; ``h``: the critic's activations there)."""
    for k in range(HC):
        grad_z = _keep_if(grad_v * w.v2[k], h[k] > 0)  # back through FC(1) and the ReLU
        d.v1[s * HC + k] = grad_z  # the only batch entry of row s
        d.c1[k] += grad_z
        d.v2[k] += h[k] * grad_v
    d.c2[0] += grad_v


@njit(cache=True)
def actor_backward(
    w: Blocks, s: int, grad_logits: np.ndarray, h1: np.ndarray, h2: np.ndarray, back: np.ndarray, d: Blocks
) -> None:
    """d += the actor's weight gradients at state s from d loss / d logits (``w``, ``d``: the weights'
    and the gradient's blocks; ``h1``, ``h2``: the actor's activations there). One pass over the 128
    hidden units does both hidden layers; ``back`` accumulates d loss / d h1 on the way."""
    for a in range(A):
        d.b3[a] += grad_logits[a]
    ga0, ga1, ga2, ga3 = grad_logits[0], grad_logits[1], grad_logits[2], grad_logits[3]
    x0, x1, x2, x3 = h1[0], h1[1], h1[2], h1[3]
    back[:] = 0.0
    b0, b1, b2, b3 = back[0], back[1], back[2], back[3]  # d loss / d h1, summed in registers (H1 = 4)
    for j in range(H2):
        if not h2[j] > 0:  # ReLU' = 0: nothing flows through unit j (NaN-free weights assumed; a run
            continue  # whose weights are not finite is stopped at the end of the episode)
        i, h, w3, g3 = j * A, h2[j], w.w3, d.w3
        grad_h2 = ga0 * w3[i] + ga1 * w3[i + 1] + ga2 * w3[i + 2] + ga3 * w3[i + 3]
        g3[i], g3[i + 1], g3[i + 2], g3[i + 3] = (
            g3[i] + h * ga0,
            g3[i + 1] + h * ga1,
            g3[i + 2] + h * ga2,
            g3[i + 3] + h * ga3,
        )
        d.b2[j] += grad_h2
        b0, b1 = b0 + grad_h2 * w.w2[j], b1 + grad_h2 * w.w2[H2 + j]
        b2, b3 = b2 + grad_h2 * w.w2[2 * H2 + j], b3 + grad_h2 * w.w2[3 * H2 + j]
        d.w2[j] += x0 * grad_h2
        d.w2[H2 + j] += x1 * grad_h2
        d.w2[2 * H2 + j] += x2 * grad_h2
        d.w2[3 * H2 + j] += x3 * grad_h2
    back[0], back[1], back[2], back[3] = b0, b1, b2, b3
    for k in range(H1):
        grad_h1 = _keep_if(back[k], h1[k] > 0)
        d.w1[s * H1 + k] = grad_h1  # the only batch entry of row s
        d.b1[k] += grad_h1


@njit(cache=True)
def sgd_step(p: np.ndarray, m: np.ndarray, g: np.ndarray, hp: Hyper, nesterov: bool) -> None:
    """In place: SGD with (Nesterov) momentum, Keras's rule (m <- mu m - lr g; w <- w + mu m - lr g).

    Velocities and weights whose magnitude falls below hp.tiny (see FLUSH_MARGIN; 0 for none)
    are set to zero: values that decay geometrically (the momentum of a weight without
    gradient, the critic's output bias fitting V = 0) would otherwise linger in the subnormal
    range, where every operation on them is 10-100x slower.

    Args:
        p: the learner's flat weights, updated in place.
        m: their velocities, updated in place.
        g: the gradient.
        hp: the kernels' float constants (:class:`Hyper`; lr, momentum and tiny are read).
        nesterov: Nesterov momentum (True) or classical momentum.
    """
    lr, mu, tiny = hp.lr, hp.momentum, hp.tiny
    if mu == 0:
        for i in range(len(p)):
            w = p[i] - lr * g[i]
            p[i] = _keep_if(w, abs(w) >= tiny)
        return
    for i in range(len(p)):
        step = lr * g[i]
        v = mu * m[i] - step
        v = _keep_if(v, abs(v) >= tiny)
        m[i] = v
        w = (p[i] - step) + mu * v if nesterov else p[i] + v
        p[i] = _keep_if(w, abs(w) >= tiny)
