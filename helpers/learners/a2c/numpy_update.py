"""One A2C update written out in numpy, the way the text gives it, beside the compiled kernel's own
update on the same inputs (for notebook 05 and the tests: the two agree to float rounding, since
the kernel sums per distinct state in another order).

Update, on a batch (s, a, r, s', done), with the critic as it is before the update:

    y = r + gamma V(s') (1 - done)      A = y - V(s)
    critic loss = mean (V(s) - y)^2     actor loss = -mean A log pi(a|s)     (y and A held fixed)

then each network takes one SGD step with (Nesterov) momentum, Keras's rule:
m <- mu m - lr g; w <- w + mu m - lr g (classical: w <- w + m). Weights are dicts of one learner's
arrays by name (SHAPES of :mod:`helpers.learners.a2c.nets`, kernels (in, out)). Neither update clips
the gradient (clip_norm) nor records diagnostics.
"""

import numpy as np

from helpers.env.world import DEFAULT
from helpers.learners.a2c.nets import a2c_gradient, sgd_step, workspace
from helpers.learners.a2c.train import pack, unpack


def example_batch(rng: np.random.Generator, size: int, n_states: int = 8) -> tuple:
    """A batch of ``size`` transitions (s, a, r, s', done) in the 8x8 world with some rewards and
    terminals, its states among the first ``n_states`` (so that states repeat, as in a replayed batch)."""
    return (
        rng.integers(0, n_states, size),
        rng.integers(0, 4, size),
        (rng.random(size) < 0.3).astype(float),
        rng.integers(0, DEFAULT.n_states, size),
        (rng.random(size) < 0.3).astype(float),
    )


def _relu(x):
    return np.maximum(x, 0)


def a2c_update(nets: dict, velocity: dict, batch: tuple, settings) -> tuple[dict, dict]:
    """(weights, velocities) after one A2C update of ``nets`` on ``batch`` (module docstring), in
    numpy, in the weights' dtype; ``settings``: an A2CSettings (gamma, lr, momentum, nesterov)."""
    w, dt = nets, nets["w1"].dtype
    s, a, r, s2, done = batch
    n = len(s)
    r, cont = np.asarray(r, dt), np.asarray(1 - np.asarray(done), dt)

    def critic(states):
        hidden = _relu(w["v1"][states] + w["c1"])
        return hidden, hidden @ w["v2"][:, 0] + w["c2"][0]

    hidden_c, v = critic(s)
    y = r + dt.type(settings.gamma) * critic(s2)[1] * cont
    advantage = y - v
    z1 = w["w1"][s] + w["b1"]
    z2 = _relu(z1) @ w["w2"] + w["b2"]
    logits = _relu(z2) @ w["w3"] + w["b3"]
    pi = np.exp(logits - logits.max(1, keepdims=True))
    pi /= pi.sum(1, keepdims=True)
    g = {k: np.zeros_like(x) for k, x in w.items()}
    d_v = 2 * (v - y) / dt.type(n)  # d critic loss / d V(s)
    g["c2"][0], g["v2"][:, 0] = d_v.sum(), hidden_c.T @ d_v
    d_z = d_v[:, None] * w["v2"][:, 0] * (hidden_c > 0)
    g["c1"] = d_z.sum(0)
    np.add.at(g["v1"], s, d_z)
    d_logits = (pi - np.eye(4, dtype=dt)[a]) * advantage[:, None] / dt.type(n)  # d actor loss / d logits
    g["w3"], g["b3"] = _relu(z2).T @ d_logits, d_logits.sum(0)
    d_z2 = d_logits @ w["w3"].T * (z2 > 0)
    g["w2"], g["b2"] = _relu(z1).T @ d_z2, d_z2.sum(0)
    d_z1 = d_z2 @ w["w2"].T * (z1 > 0)
    g["b1"] = d_z1.sum(0)
    np.add.at(g["w1"], s, d_z1)
    lr, mu = dt.type(settings.lr), dt.type(settings.momentum)
    new_v = {k: mu * velocity[k] - lr * g[k] for k in w}
    step = {k: mu * new_v[k] - lr * g[k] if settings.nesterov else new_v[k] for k in w}
    return {k: w[k] + step[k] for k in w}, new_v


def kernel_update(nets: dict, velocity: dict, batch: tuple, settings) -> tuple[dict, dict]:
    """(weights, velocities) after the compiled kernel's update (nets.a2c_gradient, then nets.sgd_step)
    of ``nets`` on ``batch`` (batch_size transitions); the arguments and results as for :func:`a2c_update`."""
    dt = np.dtype(settings.dtype)
    p, m = (pack({k: np.asarray(x, dt)[None] for k, x in d.items()})[0] for d in (nets, velocity))
    s, a, r, s2, done = batch
    g, hp = np.empty_like(p), settings.hyper()
    cont = np.asarray(1 - np.asarray(done), dt)
    a2c_gradient(p, s, a, np.asarray(r, dt), s2, cont, np.arange(len(s)), hp, g, workspace(p, len(s)))
    sgd_step(p, m, g, hp, settings.nesterov)
    return tuple({k: x[0] for k, x in unpack(flat).items()} for flat in (p, m))
