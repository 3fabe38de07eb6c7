"""Task-conditioned policy generators (notebook 06): the settings, networks and sampling of a conditional
GAN, a conditional VAE, an unconditional VAE and supervised map -> policy networks, in Keras 3 (their
training: :mod:`helpers.generators.conditional_training`). A supervised net is either the 2 x 1024 ReLU
MLP (``arch="relu_mlp"``) or a generator's own networks without z (the same-build baseline:
``build_policy_net(s, latent=False)``, or, for a learned-prior cVAE, :func:`build_prior_supervised`). The
policy net's trunk is the dissertation's MLP or a convolutional one (:mod:`helpers.generators.trunks`).

Shared conventions:

* a model is built for maps of side ``size`` (default 8: :data:`helpers.env.maps.SIZE`), S = size * size
  states; every builder takes it, and the trained model's shapes carry it;
* inputs: a latent ``z`` (``latent_dim``) and, for conditional models, the task as the
  3 * S hole/S/G planes of :func:`helpers.experiments.conditional.data.task_planes` (192 on 8x8);
* the policy network ends in Dense(4 * S) -> Reshape(S, 4) -> Softmax: per state, the
  probabilities of the four actions. A **deterministic** head adds the dissertation's
  straight-through one-hot (:func:`helpers.generators.gans.straight_through_one_hot`); a
  **stochastic** head keeps the softmax, and a sampled policy draws each state's action
  from it (:func:`sample_policies`).
"""

from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd

from helpers.env.frozenlake import N_ACTIONS
from helpers.env.maps import SIZE
from helpers.generators.gans import straight_through_one_hot
from helpers.generators.trunks import ARCHS, conv_policy
from helpers.tf_setup import keras

HEADS = ("deterministic", "stochastic")
PRIORS = ("standard", "learned")


@dataclass(frozen=True)
class CondSettings:
    """Hyper-parameters of one model (see the notebook's parameters cell)."""

    name: str = "cgan"
    kind: str = "cgan"  # "cgan", "cvae", "vae" (unconditional) or "supervised" (no z, no adversary)
    arch: str = "mlp"  # policy net trunk: "mlp" (the dissertation's), "relu_mlp" (supervised only:
    # 2 x 1024 ReLU), "fcn" or "vin" (helpers.generators.trunks)
    head: str = "deterministic"  # GAN only: which head the generator trains through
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
    recon_weight: float = 1.0  # cGAN: weight of the masked cross-entropy to the real policy (Isola et al.)
    mismatch_weight: float = 0.5  # cGAN: D also learns (real policy, wrong map) = fake (Reed et al.)
    gumbel_tau: float = 0.5  # cGAN, stochastic head: temperature of the straight-through Gumbel draw
    kl_weight: float = 1.0  # VAE: weight of KL(q(z|x) || prior)
    prior: str = "standard"  # cVAE: "standard" N(0, I), or "learned" p(z | task) (Sohn et al. 2015); a
    # supervised net with "learned": the prior's trunk on the task feeds z
    conv_channels: int = 64  # fcn: channels per layer; vin: channels of the feature layer
    conv_layers: int = 8  # fcn: 3x3 layers (receptive field 2 * layers + 1 cells)
    vin_k: int = 20  # vin: value-iteration steps
    vin_q: int = 8  # vin: Q channels
    xla: bool = False  # compile the training step with XLA (tf.function(jit_compile=True)): on 16x16 maps the
    # default graph gives a cVAE whose weights depend on what its process ran before, XLA the same bits every time

    def __post_init__(self):
        if self.arch not in ARCHS:
            raise ValueError(f"unknown arch {self.arch!r}: use one of {ARCHS}")
        if self.arch == "relu_mlp" and self.kind != "supervised":
            raise ValueError(f"arch 'relu_mlp' is the supervised network's; {self.kind} uses 'mlp', 'fcn' or 'vin'")
        if self.prior not in PRIORS or (self.prior == "learned" and self.kind not in ("cvae", "supervised")):
            raise ValueError(
                f"prior {self.prior!r} with kind {self.kind!r}: use one of {PRIORS}; 'learned' is a cVAE's"
                " (or its same-build supervised net's)"
            )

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


def task_width(size):
    """Length of a task's planes on a ``size`` x ``size`` map: holes, S and G, one value per state."""
    return 3 * size * size


N_TASK = task_width(SIZE)  # 192 on the 8x8 map


def task_input(s, size=SIZE):
    """[the task's Keras input] for a conditional model, [] for an unconditional one."""
    return [keras.Input((task_width(size),), name="task")] if s.conditional else []


def policy_and_task(s, size=SIZE):
    """The inputs [one-hot policy (S, 4)[, task]] of a discriminator or encoder, and both joined flat."""
    policy = keras.Input((size * size, N_ACTIONS), name="policy")
    inputs = [policy] + task_input(s, size)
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


def policy_output(x, size=SIZE, name="action_probs"):
    """Dense(4 * S) logits -> (S, 4) -> softmax over actions."""
    x = keras.layers.Dense(size * size * N_ACTIONS, name="logits")(x)
    x = keras.layers.Reshape((size * size, N_ACTIONS), name="reshape")(x)
    return keras.layers.Softmax(axis=-1, name=name)(x)


def build_policy_net(s, latent=True, size=SIZE):
    """(z[, task]) -> action probabilities (batch, S, 4): the generator / decoder, on the trunk
    ``s.arch``; ``latent=False``: the same net without z (the same-build supervised baseline)."""
    z = [keras.Input((s.latent_dim,), name="z")] if latent else []
    inputs = z + task_input(s, size)
    if s.arch != "mlp":
        out = conv_policy(s, z[0] if z else None, inputs[-1] if s.conditional else None, size)
        return keras.Model(single(inputs), out, name=f"{s.name}_policy_net")
    x = join(inputs, "z_task")
    for k, units in enumerate(s.trunk, start=1):
        x = trunk_block(x, units, s, k, "g_")
    return keras.Model(single(inputs), policy_output(x, size), name=f"{s.name}_policy_net")


def with_head(net, head):
    """The saved generator: the net's probabilities (stochastic) or their one-hot argmax."""
    if head not in HEADS:
        raise ValueError(f"unknown head {head!r}: use one of {HEADS}")
    if head == "stochastic":
        return net
    return keras.Model(single(net.inputs), straight_through_one_hot(net.output), name=f"{net.name}_onehot")


def build_discriminator(s, size=SIZE):
    """(one-hot policy (S, 4)[, task]) -> logit of 'real (and matching the task)'."""
    inputs, x = policy_and_task(s, size)
    for k, units in enumerate(s.disc_units, start=1):
        x = dense_lrelu(x, units, s, k, "d_")
    return keras.Model(single(inputs), keras.layers.Dense(1, name="logit")(x), name=f"{s.name}_discriminator")


def build_encoder(s, size=SIZE):
    """(one-hot policy[, task]) -> (mean, log-variance) of q(z | policy, task)."""
    inputs, x = policy_and_task(s, size)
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


def build_prior(s, size=SIZE):
    """task -> (mean, log-variance) of the learned conditional prior p(z | task) of a cVAE (Sohn et al.
    2015): the encoder's layers on the task alone."""
    task = keras.Input((task_width(size),), name="task")
    x = prior_trunk(task, s)
    mean = keras.layers.Dense(s.latent_dim, name="prior_mean")(x)
    log_var = keras.layers.Dense(s.latent_dim, name="prior_log_var")(x)
    return keras.Model(task, [mean, log_var], name=f"{s.name}_prior")


def with_prior(decoder, prior):
    """The sampler of a cVAE with a learned prior: (noise, task) -> decoder(mean + sd * noise, task), the
    mean and sd those of p(z | task), so that sampling feeds N(0, I) noise as for every other generator."""
    noise = keras.Input((prior.outputs[0].shape[-1],), name="z")
    task = keras.Input((prior.inputs[0].shape[-1],), name="task")
    mean, log_var = prior(task)
    z = keras.layers.Add(name="z_from_prior")(
        [mean, keras.layers.Multiply(name="z_scaled")([keras.ops.exp(0.5 * log_var), noise])]
    )
    probs = keras.layers.Identity(name="action_probs")(decoder([z, task]))  # every generator names its softmax so
    return keras.Model([noise, task], probs, name=f"{decoder.name}_sampler")  # (helpers.learners.latent_search)


def build_prior_supervised(s, size=SIZE):
    """task -> action probabilities: a learned-prior cVAE's policy net whose z is the prior's mean on the task
    (:func:`prior_trunk` and its mean layer), trained as one net on cross-entropy: the generator's networks on
    the task with nothing sampled and no encoder (its same-build baseline; the log-variance layer, which only
    scales the noise, is left out)."""
    task = keras.Input((task_width(size),), name="task")
    mean = keras.layers.Dense(s.latent_dim, name="prior_mean")(prior_trunk(task, s))
    return keras.Model(task, build_policy_net(s, size=size)([mean, task]), name=f"{s.name}_net")


def build_supervised(s, hidden=(1024, 1024), size=SIZE):
    """task -> action probabilities: two ReLU hidden layers, no latent, no adversary."""
    task = keras.Input((task_width(size),), name="task")
    x = task
    for k, units in enumerate(hidden, start=1):
        x = keras.layers.Dense(units, activation="relu", name=f"fc{k}")(x)
    return keras.Model(task, policy_output(x, size), name=f"{s.name}_net")


# ----------------------------------------------------------------------------- sampling


def model_outputs(model, tasks, z, chunk=4096):
    """Batched inference-mode outputs (n, S, 4) for tasks (n, 3 * S) (ignored if the model
    has no task input) and latents z (n, latent) (ignored if it has no z input)."""
    names = [t.name.split(":")[0] for t in model.inputs]
    feeds = {"z": z, "task": tasks}
    out = []
    n = len(tasks) if tasks is not None else len(z)
    for i in range(0, n, chunk):
        args = [np.asarray(feeds[k][i : i + chunk], dtype=np.float32) for k in names]
        out.append(model(args if len(args) > 1 else args[0], training=False).numpy())
    return np.concatenate(out)


def draw_actions(probs, rng):
    """(..., 4) probabilities -> (...) int: one action per row by inverse-CDF sampling."""
    cdf = np.cumsum(probs, axis=-1)
    u = rng.random(probs.shape[:-1] + (1,)) * cdf[..., -1:]
    return np.minimum((u >= cdf).sum(axis=-1), N_ACTIONS - 1)


def sample_policies(model, tasks, n_per_task, seed, head="deterministic", latent_dim=None, noise_scale=1.0):
    """(n_tasks, n_per_task, S) int8 sampled policies: one latent per sample; the
    deterministic head takes each state's argmax, the stochastic head draws each state's
    action from the softmax once (a deterministic policy drawn from the stochastic one).
    ``noise_scale=0`` feeds z = 0, the prior's mean (of N(0, I), or of p(z | task) behind :func:`with_prior`),
    with the same draws of the stochastic head. ``head`` a tuple of heads: {head: policies}, each the
    policies of its own call, from one pass of the model (the heads share the latents and the softmax)."""
    heads = (head,) if isinstance(head, str) else tuple(head)
    rng = np.random.default_rng(seed)
    tasks = np.repeat(np.asarray(tasks, dtype=np.float32), n_per_task, axis=0)
    latent_dim = latent_dim or dict((t.name.split(":")[0], t.shape[-1]) for t in model.inputs).get("z", 1)
    z = noise_scale * rng.standard_normal((len(tasks), latent_dim), dtype=np.float32)
    probs = model_outputs(model, tasks, z)
    after_z = rng.bit_generator.state  # each stochastic head draws from here, as its own call would
    out = {}
    for h in heads:
        rng.bit_generator.state = after_z
        actions = probs.argmax(axis=-1) if h == "deterministic" else draw_actions(probs, rng)
        out[h] = actions.reshape(-1, n_per_task, probs.shape[1]).astype(np.int8)
    return out[head] if isinstance(head, str) else out
