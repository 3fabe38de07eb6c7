"""The discriminator regulariser of the actor (notebook 07): R(theta) = -lambda * log D(pi_theta),
with pi_theta the actor's softmax policy table (64 x 4) and D a trained policy discriminator,
written as compiled (numba) forward and backward passes over D's exported weights, so that its
gradient can be added to the actor's gradient inside the compiled A2C learner.

A discriminator here is what notebooks 03 and 06 train: an MLP over the flattened (64, 4) policy
(and, for the conditional one, the 192 task planes after it), Dense layers with LeakyReLU(leak)
between them and one output unit; D = sigmoid(output) (notebook 03's last layer applies the
sigmoid itself, notebook 06's returns the logit), so log D = log sigmoid(logit) in both cases.

Export (:func:`export_discriminator`): the Dense kernels and biases flattened in layer order
(kernel (in, out) row-major, then bias), the layer widths ``sizes`` = [256 (+192), h1, ..., 1],
and the first layer's bias with the task's contribution folded in (``first_bias``; the task is
fixed during a run, so only the policy part of the input is live).

The recipe of :func:`regulariser_gradient`, at the actor weights p:

1. pi[s] = softmax(actor logits at s) for the 64 states (the actor's forward of helpers.learners.a2c.nets);
2. logit = D's forward at x = pi flattened; value = -lambda * log sigmoid(logit);
3. d value / d logit = -lambda * (1 - sigmoid(logit)); back through D to d value / d x;
4. through each state's softmax: d / d logits[s, a] = pi[s, a] * (g[s, a] - sum_b pi[s, b] g[s, b]);
5. through the actor at each state (helpers.learners.a2c.nets.actor_backward) into the flat gradient.

The channel (registered in :mod:`helpers.learners.a2c.channels`): :func:`settings_record` (None when
off), :func:`start` (one run's state) and :func:`after_gradient`, which adds R's gradient to the
actor's, recomputed every ``disc_every`` updates (reused in between: one D pass costs about 100 updates).
"""

from collections import namedtuple

import numpy as np

from helpers.env.frozenlake import N_ACTIONS, N_STATES
from helpers.jit import njit
from helpers.learners.a2c.nets import H1, H2, actor_backward, actor_forward, blocks, softmax

N_POLICY = N_STATES * N_ACTIONS
DISC_LEAK = 0.2  # LeakyReLU slope of both discriminators (notebooks 03 and 06)
Discriminator = namedtuple("Discriminator", "lam every w sizes biases")
Discriminator.__doc__ = """The channel's settings: lambda (in the weights' dtype), the updates between two evaluations
of R's gradient, and D's export for the runs: weights, sizes and one first-layer bias row per run."""
DiscriminatorState = namedtuple("DiscriminatorState", "lam every w sizes bias g n_updates")
DiscriminatorState.__doc__ = """One run's state: lambda, disc_every, D's export with the run's bias row, R's gradient and
(a one-element array) the updates so far."""


def settings_record(settings, dtype: str, discriminator: tuple, n_states: int) -> Discriminator | None:
    """The channel's settings (:class:`helpers.learners.a2c.channels.ChannelSettings` ``settings``: disc_lambda and
    disc_every) with D's export ``discriminator`` (weights, sizes, biases (n, width)), or None when
    ``disc_lambda`` is 0; a ValueError for tasks of ``n_states`` other than the 8x8 world's (D reads 64 x 4)."""
    if settings.disc_lambda == 0:
        return None
    if n_states != N_STATES:
        raise ValueError(f"the discriminator regulariser is only for the 8x8 world ({N_STATES} states), not {n_states}")
    return Discriminator(np.array(settings.disc_lambda, dtype)[()], settings.disc_every, *discriminator)


@njit(cache=True)
def start(cfg: Discriminator | None, i: int, p: np.ndarray) -> DiscriminatorState | None:
    """Run ``i``'s state (None when the channel is off)."""
    if cfg is None:
        return None
    return DiscriminatorState(
        cfg.lam, cfg.every, cfg.w, cfg.sizes, cfg.biases[i], np.zeros_like(p), np.zeros(1, np.int64)
    )


@njit(cache=True)
def after_gradient(st: DiscriminatorState | None, p: np.ndarray, g: np.ndarray) -> None:
    """g += R's gradient at the weights of the last update with a multiple of ``every`` updates before it."""
    if st is not None:
        if st.n_updates[0] % st.every == 0:
            regulariser_gradient(p, st.w, st.sizes, st.bias, DISC_LEAK, st.lam, st.g)
        st.n_updates[0] += 1
        g += st.g


def export_discriminator(model, task: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(weights (flat float64), sizes (int64), first_bias (float64)) of a Keras policy discriminator:
    notebook 03's (policy -> p_real) or notebook 06's conditional one (policy, task -> logit), with
    ``task`` (192,) folded into the first layer's bias.

    Args:
        model: the Keras discriminator.
        task: the target map's task planes (192 values), for a conditional discriminator.

    Returns:
        The flat weights, the layer widths and the first layer's bias (the task folded in).

    Raises:
        ValueError: a conditional discriminator without ``task``.
    """
    dense = [layer for layer in model.layers if type(layer).__name__ == "Dense"]
    kernels = [np.asarray(d.get_weights()[0], np.float64) for d in dense]
    biases = [np.asarray(d.get_weights()[1], np.float64) for d in dense]
    first = kernels[0]
    if first.shape[0] != N_POLICY:
        if task is None:
            raise ValueError(
                f"the discriminator's first layer takes {first.shape[0]} inputs: pass the target map's "
                f"task planes ({first.shape[0] - N_POLICY} values) as task=..."
            )
        task = np.asarray(task, np.float64).reshape(-1)
        biases[0] = biases[0] + task @ first[N_POLICY:]
        kernels[0] = first[:N_POLICY]
    sizes = np.array([N_POLICY] + [k.shape[1] for k in kernels], np.int64)
    flat = np.concatenate([np.concatenate([k.reshape(-1), b]) for k, b in zip(kernels, biases)])
    return flat, sizes, biases[0].copy()


@njit(cache=True)
def _layer_offsets(sizes):
    """Offsets of each layer's kernel in the flat weights (its bias follows the kernel)."""
    out = np.zeros(len(sizes) - 1, np.int64)
    o = 0
    for k in range(len(sizes) - 1):
        out[k] = o
        o += sizes[k] * sizes[k + 1] + sizes[k + 1]
    return out


@njit(cache=True)
def d_logit_and_input_gradient(
    w: np.ndarray, sizes: np.ndarray, first_bias: np.ndarray, x: np.ndarray, leak: float, grad_x: np.ndarray
) -> float:
    """D's output logit at the input x (flattened policy), and grad_x <- d logit / d x.

    ``first_bias`` replaces the first layer's own bias (the task folded in).

    Args:
        w, sizes, first_bias: D's export (:func:`export_discriminator`).
        x: the flattened policy (256,).
        leak: the LeakyReLU slope.
        grad_x: d logit / d x, overwritten.

    Returns:
        D's output logit.
    """
    n_layers = len(sizes) - 1
    offsets = _layer_offsets(sizes)
    width = 0
    for k in range(len(sizes)):
        width = max(width, sizes[k])
    pre = np.zeros((n_layers, width))  # pre-activations of every layer
    act = np.zeros((n_layers + 1, width))  # activations; act[0] = x
    for i in range(sizes[0]):
        act[0, i] = x[i]
    for k in range(n_layers):
        o, n_in, n_out = offsets[k], sizes[k], sizes[k + 1]
        for j in range(n_out):
            pre[k, j] = first_bias[j] if k == 0 else w[o + n_in * n_out + j]
        for i in range(n_in):
            a = act[k, i]
            if a != 0.0:
                for j in range(n_out):
                    pre[k, j] += a * w[o + i * n_out + j]
        for j in range(n_out):
            z = pre[k, j]
            act[k + 1, j] = z if (z > 0 or k == n_layers - 1) else leak * z
    logit = pre[n_layers - 1, 0]
    back = np.zeros(width)  # d logit / d (pre-activation of layer k)
    back[0] = 1.0
    for k in range(n_layers - 1, -1, -1):
        o, n_in, n_out = offsets[k], sizes[k], sizes[k + 1]
        below = np.zeros(width)
        for i in range(n_in):
            total = 0.0
            for j in range(n_out):
                total += w[o + i * n_out + j] * back[j]
            below[i] = total
        if k > 0:
            for i in range(n_in):  # through the LeakyReLU after layer k - 1
                if not pre[k - 1, i] > 0:
                    below[i] *= leak
        back = below
    for i in range(sizes[0]):
        grad_x[i] = back[i]
    return logit


@njit(cache=True)
def log_sigmoid(z: float) -> float:
    """log(1 / (1 + exp(-z))), stable for large |z|.

    Args:
        z: a logit.

    Returns:
        log sigmoid(z).
    """
    return -np.log1p(np.exp(-z)) if z >= 0 else z - np.log1p(np.exp(z))


@njit(cache=True)
def regulariser_gradient(
    p: np.ndarray, w: np.ndarray, sizes: np.ndarray, first_bias: np.ndarray, leak: float, lam: float, g: np.ndarray
) -> float:
    """g <- d R / d p for R = -lam * log D(pi_p) (only the actor's entries are non-zero); returns R.

    Args:
        p: the learner's flat weights.
        w, sizes, first_bias, leak: as for :func:`d_logit_and_input_gradient`.
        lam: the regulariser's weight lambda.
        g: the gradient, overwritten.

    Returns:
        The regulariser's value R.
    """
    actor, dg = blocks(p), blocks(g)  # the actor's blocks (w: D's weights)
    dt = p.dtype
    h1s, h2s = np.empty((N_STATES, H1), dt), np.empty((N_STATES, H2), dt)
    logits, pi = np.empty(N_ACTIONS, dt), np.empty(N_ACTIONS, dt)
    x = np.empty(N_POLICY)
    for s in range(N_STATES):
        actor_forward(actor, s, h1s[s], h2s[s], logits)
        softmax(logits, pi, 0.0)
        for a in range(N_ACTIONS):
            x[s * N_ACTIONS + a] = pi[a]
    grad_x = np.empty(N_POLICY)
    logit = d_logit_and_input_gradient(w, sizes, first_bias, x, leak, grad_x)
    value = -lam * log_sigmoid(logit)
    d_logit = -lam * (1.0 - 1.0 / (1.0 + np.exp(-logit)))  # d value / d logit
    g[:] = 0.0
    grad_logits, back = np.empty(N_ACTIONS, dt), np.empty(H1, dt)
    for s in range(N_STATES):
        inner = 0.0
        for a in range(N_ACTIONS):
            inner += x[s * N_ACTIONS + a] * grad_x[s * N_ACTIONS + a]
        for a in range(N_ACTIONS):
            grad_logits[a] = d_logit * x[s * N_ACTIONS + a] * (grad_x[s * N_ACTIONS + a] - inner)
        actor_backward(actor, s, grad_logits, h1s[s], h2s[s], back, dg)
    return value


def conditional_first_biases(model, tasks: np.ndarray) -> np.ndarray:
    """(n, width) first-layer biases of a conditional discriminator with each task (n, 192) folded in
    (what :func:`export_discriminator` computes for one task), for one learner per map.

    Args:
        model: the Keras conditional discriminator.
        tasks: the maps' task planes (n, 192).

    Returns:
        The biases (n, width).
    """
    dense = [layer for layer in model.layers if type(layer).__name__ == "Dense"]
    kernel, bias = (np.asarray(w, np.float64) for w in dense[0].get_weights())
    return bias + np.asarray(tasks, np.float64) @ kernel[N_POLICY:]


def learner_inputs(model, tasks: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(weights, sizes, first-layer biases (n, width)) for the learner's ``discriminator`` argument:
    one bias row per task for a conditional discriminator, one row for an unconditional one.

    Args:
        model: the Keras discriminator.
        tasks: the maps' task planes (n, 192) for a conditional one, else None.

    Returns:
        The flat weights, the layer widths and the biases (n, width), or (1, width) without tasks.
    """
    conditional = tasks is not None
    w, sizes, bias = export_discriminator(model, np.asarray(tasks)[0] if conditional else None)
    return w, sizes, conditional_first_biases(model, tasks) if conditional else bias[None]
