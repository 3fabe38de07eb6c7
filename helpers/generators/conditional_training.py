"""The training of notebook 06's task-conditioned models (:mod:`helpers.generators.conditional`: their
settings and networks): each kind's compiled train step, and :func:`fit`, which builds a model's seeded
networks and runs its steps.

Conventions:

* the losses that compare with a training policy (VAE reconstruction, supervised
  cross-entropy, the cGAN's reconstruction term) count only decision states (neither
  hole nor G), where the action matters;
* every training step is one compiled ``tf.function`` (no frozen-discriminator
  pattern); minibatches are drawn with replacement from a seeded numpy generator.
"""

import math
import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from helpers.env.frozenlake import N_ACTIONS
from helpers.env.maps import SIZE
from helpers.generators.conditional import (
    CondSettings,
    build_discriminator,
    build_encoder,
    build_policy_net,
    build_prior,
    build_prior_supervised,
    build_supervised,
    with_head,
    with_prior,
)
from helpers.generators.gans import straight_through_one_hot
from helpers.generators.losses import bce_logits, gumbel_one_hot, masked_cross_entropy
from helpers.seeds import stream
from helpers.tf_setup import keras, seed_everything, tf

# ----------------------------------------------------------------------------- train steps


def adam(s):
    return keras.optimizers.Adam(s.learning_rate, beta_1=s.beta_1)


def compiled(s):
    """The decorator of a training step of ``s``: a graph function, compiled by XLA if ``s.xla``."""
    return tf.function(autograph=False, **({"jit_compile": True} if s.xla else {}))


def gan_step(s, g, d):
    """Compiled cGAN iteration: one D update (real, fake, and real-with-wrong-map), one G update
    (non-saturating loss plus ``recon_weight`` x masked cross-entropy to the real policy)."""
    g_opt, d_opt = adam(s), adam(s)
    g_opt.build(g.trainable_variables)
    d_opt.build(d.trainable_variables)

    def fake(z, task, gumbel):
        probs = g([z, task], training=True)
        out = (
            straight_through_one_hot(probs)
            if s.head == "deterministic"
            else gumbel_one_hot(probs, gumbel, s.gumbel_tau)
        )
        return probs, out

    @compiled(s)
    def step(task, real, mask, z_d, z_g, gumbel):
        wrong = tf.roll(task, shift=1, axis=0)
        with tf.GradientTape() as tape:
            _, fake_d = fake(z_d, task, gumbel[0])
            loss_real = bce_logits(1.0, d([real, task], training=True))
            loss_fake = bce_logits(0.0, d([fake_d, task], training=True))
            loss_wrong = bce_logits(0.0, d([real, wrong], training=True))
            d_loss = loss_real + (1 - s.mismatch_weight) * loss_fake + s.mismatch_weight * loss_wrong
        d_opt.apply_gradients(zip(tape.gradient(d_loss, d.trainable_variables), d.trainable_variables))
        with tf.GradientTape() as tape:
            probs, fake_g = fake(z_g, task, gumbel[1])
            adv = bce_logits(1.0, d([fake_g, task], training=True))
            rec = masked_cross_entropy(real, probs, mask)
            g_loss = adv + s.recon_weight * rec
        g_opt.apply_gradients(zip(tape.gradient(g_loss, g.trainable_variables), g.trainable_variables))
        return tf.stack([d_loss, adv, rec])

    return step, ("d_loss", "g_adv_loss", "recon_ce")


def vae_step(s, enc, dec, prior=None):
    """Compiled VAE iteration: masked cross-entropy reconstruction + kl_weight x KL(q(z | policy[, task]) ||
    the prior), one Adam update; the prior is N(0, I), or ``prior`` (p(z | task), trained with the rest)."""
    variables = enc.trainable_variables + dec.trainable_variables + ([] if prior is None else prior.trainable_variables)
    opt = adam(s)
    opt.build(variables)

    @compiled(s)
    def step(task, real, mask, eps):
        cond = [task] if s.conditional else []
        with tf.GradientTape() as tape:
            mean, log_var = enc(([real] + cond) if cond else real, training=True)
            z = mean + tf.exp(0.5 * log_var) * eps
            probs = dec(([z] + cond) if cond else z, training=True)
            rec = masked_cross_entropy(real, probs, mask)
            if prior is None:
                kl = tf.reduce_mean(0.5 * tf.reduce_sum(tf.exp(log_var) + mean**2 - 1.0 - log_var, axis=1))
            else:  # KL between two diagonal Gaussians, q against p(z | task)
                p_mean, p_log_var = prior(task, training=True)
                kl = tf.reduce_mean(
                    0.5
                    * tf.reduce_sum(
                        p_log_var - log_var + (tf.exp(log_var) + (mean - p_mean) ** 2) / tf.exp(p_log_var) - 1.0, axis=1
                    )
                )
            loss = rec + s.kl_weight * kl / dec.output.shape[1]  # both per state (S of the decoder's (S, 4))
        opt.apply_gradients(zip(tape.gradient(loss, variables), variables))
        return tf.stack([loss, rec, kl])

    return step, ("loss", "recon_ce", "kl")


def supervised_step(s, net):
    """Compiled supervised iteration: masked cross-entropy, one Adam update."""
    opt = adam(s)
    opt.build(net.trainable_variables)

    @compiled(s)
    def step(task, real, mask):
        with tf.GradientTape() as tape:
            loss = masked_cross_entropy(real, net(task, training=True), mask)
        opt.apply_gradients(zip(tape.gradient(loss, net.trainable_variables), net.trainable_variables))
        return tf.stack([loss])

    return step, ("recon_ce",)


# ----------------------------------------------------------------------------- fitting


@dataclass
class Fitted:
    """A trained model: the generator to sample from (head applied), its settings, its curves,
    (a cGAN only) the discriminator it trained against, D(policy, task), and, for a model trained in
    another process, the .keras archives it was saved to there ({"generator": bytes[, "discriminator": bytes]}:
    the bytes to write, since a reloaded model's config numbers its shared objects differently)."""

    generator: keras.Model
    settings: CondSettings
    history: pd.DataFrame
    seconds: float
    discriminator: keras.Model = None
    archives: dict = None


def build(s, seed, size=SIZE):
    """The seeded networks of ``s`` for maps of side ``size`` and its compiled step: (networks, step, history
    columns). Keras's name counters restart first, so the names of unnamed ops (a VIN's channel max) and with
    them the saved archive depend only on ``s`` and ``size``, not on the models the process built before."""
    keras.backend.clear_session(free_memory=False)
    seed_everything(seed)
    if s.kind == "cgan":
        nets = (build_policy_net(s, size=size), build_discriminator(s, size))
        return nets, *gan_step(s, *nets)
    if s.kind in ("cvae", "vae"):
        nets = (build_encoder(s, size), build_policy_net(s, size=size)) + (
            (build_prior(s, size),) if s.prior == "learned" else ()
        )
        return nets, *vae_step(s, *nets)
    if s.kind == "supervised":
        nets = (
            build_supervised(s, size=size)
            if s.arch == "relu_mlp"
            else build_prior_supervised(s, size)
            if s.prior == "learned"
            else build_policy_net(s, latent=False, size=size),
        )
        return nets, *supervised_step(s, *nets)
    raise ValueError(f"unknown model kind {s.kind!r}")


def step_inputs(s, rng, tasks, targets, masks):
    """One minibatch's arguments for the step of ``s.kind``."""
    idx = rng.integers(0, len(tasks), s.batch_size)
    batch = (tasks[idx], targets[idx], masks[idx])
    shape = (s.batch_size, s.latent_dim)
    if s.kind == "cgan":
        gumbel = rng.gumbel(size=(2, s.batch_size, targets.shape[1], N_ACTIONS)).astype(np.float32)
        return batch + (
            rng.standard_normal(shape, dtype=np.float32),
            rng.standard_normal(shape, dtype=np.float32),
            gumbel,
        )
    if s.kind in ("cvae", "vae"):
        return batch + (rng.standard_normal(shape, dtype=np.float32),)
    return batch


def fit(s, tasks, targets, masks, seed, progress=None):
    """Train a model of ``s`` on tasks (n, 3 * S), one-hot targets (n, S, 4), masks (n, S) of maps of S states
    (the networks are built for the maps' side, the square root of S).

    Returns a :class:`Fitted` whose generator is the policy net: a cGAN's with the head it
    trained through, a VAE decoder (behind its learned prior,
    :func:`~helpers.generators.conditional.with_prior`, if it has one) and
    the supervised net with their softmax (the head is chosen when sampling: argmax or a draw).
    """
    tasks, targets, masks = (np.asarray(a, dtype=np.float32) for a in (tasks, targets, masks))
    nets, step, columns = build(s, seed, math.isqrt(targets.shape[1]))
    rng = np.random.default_rng(stream(seed, "conditional minibatches"))
    rows = np.zeros((s.iterations, len(columns)))
    start = time.perf_counter()
    steps = range(s.iterations) if progress is None else progress(range(s.iterations), desc=s.name)
    for k in steps:
        rows[k] = step(*step_inputs(s, rng, tasks, targets, masks)).numpy()
    seconds = time.perf_counter() - start
    history = pd.DataFrame(rows, columns=columns)
    history.insert(0, "iteration", np.arange(1, s.iterations + 1))
    net = nets[0] if s.kind in ("cgan", "supervised") else nets[1] if s.prior == "standard" else with_prior(*nets[1:])
    head = s.head if s.kind == "cgan" else "stochastic"  # a VAE's and the supervised net's heads act at sampling
    return Fitted(with_head(net, head), s, history, seconds, nets[1] if s.kind == "cgan" else None)
