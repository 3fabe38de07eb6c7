"""Task-conditioned policy generators (notebook 06): a conditional GAN, a conditional
VAE, an unconditional VAE and supervised map -> policy networks, in Keras 3. A supervised net is
either the 2 x 1024 ReLU MLP (``arch="relu_mlp"``) or a generator's own networks without z
(the same-build baseline: ``build_policy_net(s, latent=False)``, or, for a learned-prior cVAE,
:func:`build_prior_supervised`). The policy net's trunk is the dissertation's MLP or a convolutional
one (:mod:`helpers.generators.trunks`).

Shared conventions:

* inputs: a latent ``z`` (``latent_dim``) and, for conditional models, the task as the
  192 hole/S/G planes of :func:`helpers.experiments.conditional.data.task_planes`;
* the policy network ends in Dense(256) -> Reshape(64, 4) -> Softmax: per state, the
  probabilities of the four actions. A **deterministic** head adds the dissertation's
  straight-through one-hot (:func:`helpers.generators.gans.straight_through_one_hot`); a
  **stochastic** head keeps the softmax, and a sampled policy draws each state's action
  from it (:func:`sample_policies`);
* the losses that compare with a training policy (VAE reconstruction, supervised
  cross-entropy, the cGAN's reconstruction term) count only decision states (neither
  hole nor G), where the action matters;
* every training step is one compiled ``tf.function`` (no frozen-discriminator
  pattern); minibatches are drawn with replacement from a seeded numpy generator.
"""
import time
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd

from helpers.env.frozenlake import N_ACTIONS, N_STATES
from helpers.generators.gans import straight_through_one_hot
from helpers.generators.losses import bce_logits, gumbel_one_hot, masked_cross_entropy
from helpers.generators.trunks import ARCHS, conv_policy
from helpers.seeds import stream
from helpers.tf_setup import keras, seed_everything, tf

N_TASK = 3 * N_STATES
HEADS = ("deterministic", "stochastic")
PRIORS = ("standard", "learned")


@dataclass(frozen=True)
class CondSettings:
    """Hyper-parameters of one model (see the notebook's parameters cell)."""

    name: str = "cgan"
    kind: str = "cgan"            # "cgan", "cvae", "vae" (unconditional) or "supervised" (no z, no adversary)
    arch: str = "mlp"             # policy net trunk: "mlp" (the dissertation's), "relu_mlp" (supervised only:
                                  # 2 x 1024 ReLU), "fcn" or "vin" (helpers.generators.trunks)
    head: str = "deterministic"   # GAN only: which head the generator trains through
    latent_dim: int = 16
    trunk: tuple = (256, 512, 1024)
    leak: float = 0.2
    bn_momentum: float = 0.8
    dropout_rate: float = 0.2
    disc_units: tuple = (512, 256)
    learning_rate: float = 2e-4
    beta_1: float = 0.5
    batch_size: int = 256
    iterations: int = 2000
    recon_weight: float = 1.0     # cGAN: weight of the masked cross-entropy to the real policy (Isola et al.)
    mismatch_weight: float = 0.5  # cGAN: D also learns (real policy, wrong map) = fake (Reed et al.)
    gumbel_tau: float = 0.5       # cGAN, stochastic head: temperature of the straight-through Gumbel draw
    kl_weight: float = 1.0        # VAE: weight of KL(q(z|x) || prior)
    prior: str = "standard"       # cVAE: "standard" N(0, I), or "learned" p(z | task) (Sohn et al. 2015); a
                                  # supervised net with "learned": the prior's trunk on the task feeds z
    conv_channels: int = 64       # fcn: channels per layer; vin: channels of the feature layer
    conv_layers: int = 8          # fcn: 3x3 layers (receptive field 2 * layers + 1 cells)
    vin_k: int = 20               # vin: value-iteration steps
    vin_q: int = 8                # vin: Q channels

    def __post_init__(self):
        if self.arch not in ARCHS:
            raise ValueError(f"unknown arch {self.arch!r}: use one of {ARCHS}")
        if self.arch == "relu_mlp" and self.kind != "supervised":
            raise ValueError(f"arch 'relu_mlp' is the supervised network's; {self.kind} uses 'mlp', 'fcn' or 'vin'")
        if self.prior not in PRIORS or (self.prior == "learned" and self.kind not in ("cvae", "supervised")):
            raise ValueError(f"prior {self.prior!r} with kind {self.kind!r}: use one of {PRIORS}; 'learned' is a cVAE's"
                             " (or its same-build supervised net's)")

    @property
    def conditional(self):
        return self.kind != "vae"


def settings_table(*settings):
    """Settings side by side, one column per model."""
    return pd.DataFrame({s.name: {k: str(v) for k, v in asdict(s).items()} for s in settings}).drop(index="name")


# ----------------------------------------------------------------------------- networks

def trunk_block(x, units, s, k, prefix):
    """Dense(units) -> LeakyReLU -> BatchNorm -> Dropout (the dissertation's generator block)."""
    x = dense_lrelu(x, units, s, k, prefix)
    x = keras.layers.BatchNormalization(momentum=s.bn_momentum, name=f"{prefix}bn{k}")(x)
    return keras.layers.Dropout(s.dropout_rate, name=f"{prefix}dropout{k}")(x)


def task_input(s):
    """[the task's Keras input] for a conditional model, [] for an unconditional one."""
    return [keras.Input((N_TASK,), name="task")] if s.conditional else []


def policy_and_task(s):
    """The inputs [one-hot policy (64, 4)[, task]] of a discriminator or encoder, and both joined flat."""
    policy = keras.Input((N_STATES, N_ACTIONS), name="policy")
    inputs = [policy] + task_input(s)
    return inputs, join([keras.layers.Flatten(name="flatten")(policy)] + inputs[1:], "policy_task")


def dense_lrelu(x, units, s, k, prefix):
    """Dense(units) -> LeakyReLU, the layers named ``{prefix}fc{k}`` and ``{prefix}lrelu{k}``."""
    x = keras.layers.Dense(units, name=f"{prefix}fc{k}")(x)
    return keras.layers.LeakyReLU(negative_slope=s.leak, name=f"{prefix}lrelu{k}")(x)


def single(inputs):
    """A model's inputs as Keras wants them: the tensor itself when there is only one."""
    return inputs[0] if len(inputs) == 1 else inputs


def join(inputs, name):
    """One tensor of ``inputs``: itself if alone, else their Concatenate layer named ``name``."""
    return inputs[0] if len(inputs) == 1 else keras.layers.Concatenate(name=name)(inputs)


def policy_output(x, name="action_probs"):
    """Dense(256) logits -> (64, 4) -> softmax over actions."""
    x = keras.layers.Dense(N_STATES * N_ACTIONS, name="logits")(x)
    x = keras.layers.Reshape((N_STATES, N_ACTIONS), name="reshape")(x)
    return keras.layers.Softmax(axis=-1, name=name)(x)


def build_policy_net(s, latent=True):
    """(z[, task]) -> action probabilities (batch, 64, 4): the generator / decoder, on the trunk
    ``s.arch``; ``latent=False``: the same net without z (the same-build supervised baseline)."""
    z = [keras.Input((s.latent_dim,), name="z")] if latent else []
    inputs = z + task_input(s)
    if s.arch != "mlp":
        out = conv_policy(s, z[0] if z else None, inputs[-1] if s.conditional else None)
        return keras.Model(single(inputs), out, name=f"{s.name}_policy_net")
    x = join(inputs, "z_task")
    for k, units in enumerate(s.trunk, start=1):
        x = trunk_block(x, units, s, k, "g_")
    return keras.Model(single(inputs), policy_output(x), name=f"{s.name}_policy_net")


def with_head(net, head):
    """The saved generator: the net's probabilities (stochastic) or their one-hot argmax."""
    if head not in HEADS:
        raise ValueError(f"unknown head {head!r}: use one of {HEADS}")
    if head == "stochastic":
        return net
    return keras.Model(single(net.inputs), straight_through_one_hot(net.output), name=f"{net.name}_onehot")


def build_discriminator(s):
    """(one-hot policy (64, 4)[, task]) -> logit of 'real (and matching the task)'."""
    inputs, x = policy_and_task(s)
    for k, units in enumerate(s.disc_units, start=1):
        x = dense_lrelu(x, units, s, k, "d_")
    return keras.Model(single(inputs), keras.layers.Dense(1, name="logit")(x), name=f"{s.name}_discriminator")


def build_encoder(s):
    """(one-hot policy[, task]) -> (mean, log-variance) of q(z | policy, task)."""
    inputs, x = policy_and_task(s)
    for k, units in enumerate(reversed(s.trunk), start=1):
        x = dense_lrelu(x, units, s, k, "e_")
    mean = keras.layers.Dense(s.latent_dim, name="z_mean")(x)
    log_var = keras.layers.Dense(s.latent_dim, name="z_log_var")(x)
    return keras.Model(single(inputs), [mean, log_var], name=f"{s.name}_encoder")


def prior_trunk(task, s):
    """The learned prior's layers on the task: the encoder's, FC(units) -> LeakyReLU over the reversed trunk."""
    x = task
    for k, units in enumerate(reversed(s.trunk), start=1):
        x = dense_lrelu(x, units, s, k, "p_")
    return x


def build_prior(s):
    """task -> (mean, log-variance) of the learned conditional prior p(z | task) of a cVAE (Sohn et al.
    2015): the encoder's layers on the task alone."""
    task = keras.Input((N_TASK,), name="task")
    x = prior_trunk(task, s)
    mean = keras.layers.Dense(s.latent_dim, name="prior_mean")(x)
    log_var = keras.layers.Dense(s.latent_dim, name="prior_log_var")(x)
    return keras.Model(task, [mean, log_var], name=f"{s.name}_prior")


def with_prior(decoder, prior):
    """The sampler of a cVAE with a learned prior: (noise, task) -> decoder(mean + sd * noise, task), the
    mean and sd those of p(z | task), so that sampling feeds N(0, I) noise as for every other generator."""
    noise = keras.Input((prior.outputs[0].shape[-1],), name="z")
    task = keras.Input((N_TASK,), name="task")
    mean, log_var = prior(task)
    z = keras.layers.Add(name="z_from_prior")([mean, keras.layers.Multiply(name="z_scaled")(
        [keras.ops.exp(0.5 * log_var), noise])])
    probs = keras.layers.Identity(name="action_probs")(decoder([z, task]))   # every generator names its softmax so
    return keras.Model([noise, task], probs, name=f"{decoder.name}_sampler")   # (helpers.learners.latent_search)


def build_prior_supervised(s):
    """task -> action probabilities: a learned-prior cVAE's policy net whose z is the prior's mean on the task
    (:func:`prior_trunk` and its mean layer), trained as one net on cross-entropy: the generator's networks on
    the task with nothing sampled and no encoder (its same-build baseline; the log-variance layer, which only
    scales the noise, is left out)."""
    task = keras.Input((N_TASK,), name="task")
    mean = keras.layers.Dense(s.latent_dim, name="prior_mean")(prior_trunk(task, s))
    return keras.Model(task, build_policy_net(s)([mean, task]), name=f"{s.name}_net")


def build_supervised(s, hidden=(1024, 1024)):
    """task -> action probabilities: two ReLU hidden layers, no latent, no adversary."""
    task = keras.Input((N_TASK,), name="task")
    x = task
    for k, units in enumerate(hidden, start=1):
        x = keras.layers.Dense(units, activation="relu", name=f"fc{k}")(x)
    return keras.Model(task, policy_output(x), name=f"{s.name}_net")


# ----------------------------------------------------------------------------- train steps

def adam(s):
    return keras.optimizers.Adam(s.learning_rate, beta_1=s.beta_1)


def gan_step(s, g, d):
    """Compiled cGAN iteration: one D update (real, fake, and real-with-wrong-map), one G update
    (non-saturating loss plus ``recon_weight`` x masked cross-entropy to the real policy)."""
    g_opt, d_opt = adam(s), adam(s)
    g_opt.build(g.trainable_variables)
    d_opt.build(d.trainable_variables)

    def fake(z, task, gumbel):
        probs = g([z, task], training=True)
        out = straight_through_one_hot(probs) if s.head == "deterministic" else gumbel_one_hot(probs, gumbel, s.gumbel_tau)
        return probs, out

    @tf.function(autograph=False)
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

    @tf.function(autograph=False)
    def step(task, real, mask, eps):
        cond = [task] if s.conditional else []
        with tf.GradientTape() as tape:
            mean, log_var = enc(([real] + cond) if cond else real, training=True)
            z = mean + tf.exp(0.5 * log_var) * eps
            probs = dec(([z] + cond) if cond else z, training=True)
            rec = masked_cross_entropy(real, probs, mask)
            if prior is None:
                kl = tf.reduce_mean(0.5 * tf.reduce_sum(tf.exp(log_var) + mean ** 2 - 1.0 - log_var, axis=1))
            else:   # KL between two diagonal Gaussians, q against p(z | task)
                p_mean, p_log_var = prior(task, training=True)
                kl = tf.reduce_mean(0.5 * tf.reduce_sum(
                    p_log_var - log_var + (tf.exp(log_var) + (mean - p_mean) ** 2) / tf.exp(p_log_var) - 1.0, axis=1))
            loss = rec + s.kl_weight * kl / N_STATES  # both per decision state
        opt.apply_gradients(zip(tape.gradient(loss, variables), variables))
        return tf.stack([loss, rec, kl])

    return step, ("loss", "recon_ce", "kl")


def supervised_step(s, net):
    """Compiled supervised iteration: masked cross-entropy, one Adam update."""
    opt = adam(s)
    opt.build(net.trainable_variables)

    @tf.function(autograph=False)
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


def build(s, seed):
    """The seeded networks of ``s`` and its compiled step: (networks, step, history columns). Keras's
    name counters restart first, so the names of unnamed ops (a VIN's channel max) and with them the saved
    archive depend only on ``s``, not on the models the process built before."""
    keras.backend.clear_session(free_memory=False)
    seed_everything(seed)
    if s.kind == "cgan":
        nets = (build_policy_net(s), build_discriminator(s))
        return nets, *gan_step(s, *nets)
    if s.kind in ("cvae", "vae"):
        nets = (build_encoder(s), build_policy_net(s)) + ((build_prior(s),) if s.prior == "learned" else ())
        return nets, *vae_step(s, *nets)
    if s.kind == "supervised":
        nets = (build_supervised(s) if s.arch == "relu_mlp" else build_prior_supervised(s) if s.prior == "learned"
                else build_policy_net(s, latent=False),)
        return nets, *supervised_step(s, *nets)
    raise ValueError(f"unknown model kind {s.kind!r}")


def step_inputs(s, rng, tasks, targets, masks):
    """One minibatch's arguments for the step of ``s.kind``."""
    idx = rng.integers(0, len(tasks), s.batch_size)
    batch = (tasks[idx], targets[idx], masks[idx])
    shape = (s.batch_size, s.latent_dim)
    if s.kind == "cgan":
        gumbel = rng.gumbel(size=(2, s.batch_size, N_STATES, N_ACTIONS)).astype(np.float32)
        return batch + (rng.standard_normal(shape, dtype=np.float32), rng.standard_normal(shape, dtype=np.float32), gumbel)
    if s.kind in ("cvae", "vae"):
        return batch + (rng.standard_normal(shape, dtype=np.float32),)
    return batch


def fit(s, tasks, targets, masks, seed, progress=None):
    """Train a model of ``s`` on tasks (n, 192), one-hot targets (n, 64, 4), masks (n, 64).

    Returns a :class:`Fitted` whose generator is the policy net: a cGAN's with the head it
    trained through, a VAE decoder (behind its learned prior, :func:`with_prior`, if it has one) and
    the supervised net with their softmax (the head is chosen when sampling: argmax or a draw).
    """
    nets, step, columns = build(s, seed)
    rng = np.random.default_rng(stream(seed, "conditional minibatches"))
    tasks, targets, masks = (np.asarray(a, dtype=np.float32) for a in (tasks, targets, masks))
    rows = np.zeros((s.iterations, len(columns)))
    start = time.perf_counter()
    steps = range(s.iterations) if progress is None else progress(range(s.iterations), desc=s.name)
    for k in steps:
        rows[k] = step(*step_inputs(s, rng, tasks, targets, masks)).numpy()
    seconds = time.perf_counter() - start
    history = pd.DataFrame(rows, columns=columns)
    history.insert(0, "iteration", np.arange(1, s.iterations + 1))
    net = nets[0] if s.kind in ("cgan", "supervised") else nets[1] if s.prior == "standard" else with_prior(*nets[1:])
    head = s.head if s.kind == "cgan" else "stochastic"   # a VAE's and the supervised net's heads act at sampling
    return Fitted(with_head(net, head), s, history, seconds, nets[1] if s.kind == "cgan" else None)


# ----------------------------------------------------------------------------- sampling

def model_outputs(model, tasks, z, chunk=4096):
    """Batched inference-mode outputs (n, 64, 4) for tasks (n, 192) (ignored if the model
    has no task input) and latents z (n, latent) (ignored if it has no z input)."""
    names = [t.name.split(":")[0] for t in model.inputs]
    feeds = {"z": z, "task": tasks}
    out = []
    n = len(tasks) if tasks is not None else len(z)
    for i in range(0, n, chunk):
        args = [np.asarray(feeds[k][i:i + chunk], dtype=np.float32) for k in names]
        out.append(model(args if len(args) > 1 else args[0], training=False).numpy())
    return np.concatenate(out)


def draw_actions(probs, rng):
    """(..., 4) probabilities -> (...) int: one action per row by inverse-CDF sampling."""
    cdf = np.cumsum(probs, axis=-1)
    u = rng.random(probs.shape[:-1] + (1,)) * cdf[..., -1:]
    return np.minimum((u >= cdf).sum(axis=-1), N_ACTIONS - 1)


def sample_policies(model, tasks, n_per_task, seed, head="deterministic", latent_dim=None, noise_scale=1.0):
    """(n_tasks, n_per_task, 64) int8 sampled policies: one latent per sample; the
    deterministic head takes each state's argmax, the stochastic head draws each state's
    action from the softmax once (a deterministic policy drawn from the stochastic one).
    ``noise_scale=0`` feeds z = 0, the prior's mean (of N(0, I), or of p(z | task) behind :func:`with_prior`),
    with the same draws of the stochastic head."""
    rng = np.random.default_rng(seed)
    tasks = np.repeat(np.asarray(tasks, dtype=np.float32), n_per_task, axis=0)
    latent_dim = latent_dim or dict((t.name.split(":")[0], t.shape[-1]) for t in model.inputs).get("z", 1)
    z = noise_scale * rng.standard_normal((len(tasks), latent_dim), dtype=np.float32)
    probs = model_outputs(model, tasks, z)
    actions = probs.argmax(axis=-1) if head == "deterministic" else draw_actions(probs, rng)
    return actions.reshape(-1, n_per_task, N_STATES).astype(np.int8)
