"""The reward GAN and the policy GAN of sections 3.4.1 and 3.4.2, in Keras 3.

Both GANs share one generator trunk, FC(256) -> FC(512) -> FC(1024), each followed by
LeakyReLU(0.2), BatchNormalization(momentum 0.8) and Dropout, and one training
recipe (binary cross-entropy, Adam(1e-4, 0.5, 0.999) for both networks, batch 30,
Glorot-uniform initialisation, which is Keras' default for Dense layers).

Conventions, stated once:

* **Dropout.** The dissertation's "p = 0.8" is the probability of *keeping* a unit
  (section 2.2.2.3 follows Srivastava et al.), so the Keras dropout *rate* is 0.2.
* **Epoch = iteration.** As in the author's code, one "epoch" is one minibatch
  iteration: 30 real rows drawn with replacement, one discriminator update on those
  (label 1) and on 30 fakes (label 0), then one generator update on 30 fresh latent
  vectors. The 5000 / 10000 "epochs" of the dissertation are 5000 / 10000 iterations.
  There is no early stopping: it cannot apply to such a loop (the author's code has
  none either).
* **Non-saturating generator loss**: the generator minimises BCE(1, D(G(z))), i.e.
  maximises log D(G(z)), not -log(1 - D(G(z))).
* **BatchNorm mode.** The generator runs in training mode in both updates (the
  author's code made the discriminator's fakes in inference mode); samples drawn
  after training use inference mode (moving statistics, no dropout).
* **Reward scaling.** Reward vectors lie in about [0, 1] (about 1 at the goal's entry
  of the s' block, about 0 elsewhere), which a sigmoid can only approach with infinite
  logits. They are mapped affinely to [0.05, 0.95] (``scale_rewards``) before training;
  ``sample_rewards`` maps generator outputs back to reward units.
* **Policies** are one-hot (64, 4) arrays. The policy generator ends in a
  straight-through one-hot: the forward value is the exact one-hot of the softmax's
  argmax, the gradient is that of the softmax. The discriminator therefore sees exact
  one-hot policies from both sides. It is built from Keras ops only, so the saved
  model loads with plain ``keras.saving.load_model``.
* **Departures** from the dissertation are fields of :class:`GANSettings` that are off by
  default; a named setting switches them on (``REWARD_WORKING``, used by notebook 02
  because the dissertation's setting mode-collapses there).
"""

from dataclasses import asdict, dataclass, replace

import numpy as np
import pandas as pd

from helpers.artifacts import atomic_path, require
from helpers.env.frozenlake import N_ACTIONS, N_STATES
from helpers.env.rewards import N_FEATURES
from helpers.generators.keras_io import deterministic_keras_archive
from helpers.tf_setup import keras, seed_everything, tf

REWARD_LOW, REWARD_HIGH = 0.05, 0.95  # sigmoid range that reward units [0, 1] map to
TRUNK_UNITS = (256, 512, 1024)


@dataclass(frozen=True)
class GANSettings:
    """Hyper-parameters of one GAN; the defaults are those of section 3.4.1.

    Each field's docstring is its one-line description (CleanRL's ``Args`` style);
    :func:`field_descriptions` reads them, :func:`settings_table` shows them.
    """

    name: str = "dissertation"
    """label of the setting in tables and file columns"""
    latent_dim: int = 16
    """length of the generator's input z ~ N(0, I): |S| / 4 = 16"""
    dropout_rate: float = 0.2
    """Keras dropout rate of the generator trunk: 1 - the dissertation's keep probability p = 0.8"""
    bn_momentum: float = 0.8
    """momentum of the generator's BatchNormalization layers"""
    leak: float = 0.2
    """negative slope a of every LeakyReLU"""
    learning_rate: float = 1e-4
    """Adam learning rate of both networks (generator and discriminator)"""
    beta_1: float = 0.5
    """Adam beta_1 of both networks"""
    beta_2: float = 0.999
    """Adam beta_2 of both networks"""
    batch_size: int = 30
    """real rows per iteration (with replacement), and as many fakes"""
    iterations: int = 5000
    """training iterations (the dissertation's "epochs": one minibatch each)"""
    # departures from the dissertation, all off by default (named settings switch them on)
    instance_noise: float = 0.0
    """std of Gaussian noise added to every input D sees (0: none, the dissertation)"""
    final_noise: float | None = None
    """std the instance noise decays to, linearly, by the last iteration (None: constant)"""
    minibatch_std: bool = False
    """D also sees the batch's mean per-feature std (Karras et al. 2018)"""


def field_descriptions(cls=None):
    """{field: one-line description} of a settings dataclass, read from the docstring under each field."""
    import ast
    import inspect
    import textwrap

    cls = GANSettings if cls is None else cls
    body = ast.parse(textwrap.dedent(inspect.getsource(cls))).body[0].body
    out = {}
    for node, after in zip(body, body[1:]):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(after, ast.Expr)
            and isinstance(after.value, ast.Constant)
            and isinstance(after.value.value, str)
        ):
            out[node.target.id] = after.value.value.strip()
    return out


REWARD_SETTINGS = GANSettings(iterations=5000)  # section 3.4.1
POLICY_SETTINGS = GANSettings(iterations=10000)  # section 3.4.2: "as 3.4.1, except 10000 epochs"

# At the dissertation's settings the reward GAN mode-collapses on its near one-hot data (notebook 02);
# instance noise (Sonderby et al. 2016) makes real and fake overlap, and is the only change.
REWARD_WORKING = GANSettings(name="instance-noise", iterations=5000, instance_noise=0.05)


@dataclass
class GAN:
    """A generator, its discriminator and their two optimisers."""

    generator: keras.Model
    discriminator: keras.Model
    g_optimizer: keras.optimizers.Optimizer
    d_optimizer: keras.optimizers.Optimizer
    settings: GANSettings


# ----------------------------------------------------------------------------- data units


def scale_rewards(w):
    """Reward vectors in [0, 1] -> float32 in [REWARD_LOW, REWARD_HIGH], reachable by a sigmoid.

    Values slightly outside [0, 1] are fine as long as they stay inside the sigmoid's
    open range (0, 1) after scaling; anything further out is refused.
    """
    y = REWARD_LOW + (REWARD_HIGH - REWARD_LOW) * np.asarray(w, dtype=np.float64)
    if y.min() <= 0.0 or y.max() >= 1.0:
        raise ValueError(
            f"reward values {np.min(w):.3g}..{np.max(w):.3g} fall outside what the "
            "sigmoid can reach after scaling; rescale the data first"
        )
    return y.astype(np.float32)


def unscale_rewards(y):
    """Inverse of :func:`scale_rewards`: generator outputs -> reward units (float64)."""
    return (np.asarray(y, dtype=np.float64) - REWARD_LOW) / (REWARD_HIGH - REWARD_LOW)


def policies_one_hot(policy):
    """Integer policies (n, 64) -> one-hot float32 (n, 64, 4)."""
    return np.eye(N_ACTIONS, dtype=np.float32)[np.asarray(policy)]


# ----------------------------------------------------------------------------- models


def dense_block(x, units, settings, k):
    """FC(units), LeakyReLU, BatchNorm, Dropout: block ``k`` of the generator trunk."""
    x = keras.layers.Dense(units, kernel_initializer="glorot_uniform", name=f"fc{k}")(x)
    x = keras.layers.LeakyReLU(negative_slope=settings.leak, name=f"lrelu{k}")(x)
    x = keras.layers.BatchNormalization(momentum=settings.bn_momentum, name=f"bn{k}")(x)
    return keras.layers.Dropout(settings.dropout_rate, name=f"dropout{k}")(x)


def generator_trunk(z, settings):
    """The FC(256), FC(512), FC(1024) trunk shared by both generators."""
    x = z
    for k, units in enumerate(TRUNK_UNITS, start=1):
        x = dense_block(x, units, settings, k)
    return x


def discriminator_block(x, units, settings, k):
    """FC(units), LeakyReLU: block ``k`` of a discriminator."""
    x = keras.layers.Dense(units, name=f"fc{k}")(x)
    return keras.layers.LeakyReLU(negative_slope=settings.leak, name=f"lrelu{k}")(x)


def build_reward_generator(settings=REWARD_SETTINGS, n_features=N_FEATURES):
    """z (batch, latent) -> scaled reward vectors (batch, 132) in (0, 1)."""
    z = keras.Input((settings.latent_dim,), name="z")
    out = keras.layers.Dense(n_features, activation="sigmoid", name="reward")(generator_trunk(z, settings))
    return keras.Model(z, out, name="reward_generator")


def minibatch_std(x):
    """``x`` (batch, k) with one more column: the mean over features of the std over the batch.

    A discriminator that sees it can tell a batch of near-identical fakes (mode
    collapse) from a varied batch of real rows, which a per-row discriminator cannot.
    """
    spread = keras.ops.mean(keras.ops.std(x, axis=0))
    return keras.ops.concatenate([x, keras.ops.zeros_like(x[:, :1]) + spread], axis=-1)


def build_reward_discriminator(settings=REWARD_SETTINGS, n_features=N_FEATURES):
    """Reward vector (batch, 132) -> probability that it is real: FC(512), FC(256), FC(1)."""
    w = keras.Input((n_features,), name="reward")
    x = minibatch_std(w) if settings.minibatch_std else w
    for k, units in enumerate((512, 256), start=1):
        x = discriminator_block(x, units, settings, k)
    out = keras.layers.Dense(1, activation="sigmoid", name="p_real")(x)
    return keras.Model(w, out, name="reward_discriminator")


def straight_through_one_hot(probs):
    """Exact one-hot of argmax(probs) in the forward pass, gradient of ``probs`` backwards.

    ``hard + probs - stop_gradient(probs)`` adds an exact zero to ``hard``, so the
    forward value is exactly one-hot; ties go to the lowest action index.
    """
    hard = keras.ops.one_hot(keras.ops.argmax(probs, axis=-1), probs.shape[-1])
    return hard + (probs - keras.ops.stop_gradient(probs))


def build_policy_generator(settings=POLICY_SETTINGS, n_states=N_STATES, n_actions=N_ACTIONS):
    """z (batch, latent) -> one-hot policies (batch, 64, 4): trunk, FC(256) ReLU, softmax, one-hot."""
    z = keras.Input((settings.latent_dim,), name="z")
    x = keras.layers.Dense(n_states * n_actions, activation="relu", name="fc_out")(generator_trunk(z, settings))
    x = keras.layers.Reshape((n_states, n_actions), name="reshape")(x)
    probs = keras.layers.Softmax(axis=-1, name="action_probs")(x)
    return keras.Model(z, straight_through_one_hot(probs), name="policy_generator")


def build_policy_discriminator(settings=POLICY_SETTINGS, n_states=N_STATES, n_actions=N_ACTIONS):
    """One-hot policy (batch, 64, 4) -> probability that it is real: flatten, FC(256), FC(1)."""
    p = keras.Input((n_states, n_actions), name="policy")
    x = keras.layers.Flatten(name="flatten")(p)
    if settings.minibatch_std:
        x = minibatch_std(x)
    out = keras.layers.Dense(1, activation="sigmoid", name="p_real")(discriminator_block(x, 256, settings, 1))
    return keras.Model(p, out, name="policy_discriminator")


def adam(settings):
    return keras.optimizers.Adam(settings.learning_rate, beta_1=settings.beta_1, beta_2=settings.beta_2)


def assemble(generator, discriminator, settings):
    """A GAN with fresh Adam optimisers, built on the networks' variables."""
    gan = GAN(generator, discriminator, adam(settings), adam(settings), settings)
    gan.g_optimizer.build(generator.trainable_variables)
    gan.d_optimizer.build(discriminator.trainable_variables)
    return gan


def build_reward_gan(settings=REWARD_SETTINGS, seed=0):
    """The seeded reward GAN of section 3.4.1."""
    seed_everything(seed)
    return assemble(build_reward_generator(settings), build_reward_discriminator(settings), settings)


def build_policy_gan(settings=POLICY_SETTINGS, seed=0):
    """The seeded policy GAN of section 3.4.2."""
    seed_everything(seed)
    return assemble(build_policy_generator(settings), build_policy_discriminator(settings), settings)


def layer_table(model):
    """The model's layers as a table: name, type, output shape, parameter count."""
    rows = [
        (layer.name, type(layer).__name__, str(tuple(layer.output.shape)), layer.count_params())
        for layer in model.layers
    ]
    return pd.DataFrame(rows, columns=["layer", "type", "output shape", "parameters"])


def settings_table(*settings):
    """Named settings side by side (one column each, then each field's description), to show what differs."""
    table = pd.DataFrame({s.name: {k: str(v) for k, v in asdict(s).items()} for s in settings}).drop(index="name")
    return table.assign(description=pd.Series(field_descriptions(GANSettings)))


# ----------------------------------------------------------------------------- training


def make_train_step(gan):
    """A compiled (tf.function) iteration: one discriminator update, then one generator update.

    ``noise`` holds three arrays shaped like D's input (real half, fake half, generator
    step), scaled by ``settings.instance_noise`` (all zeros in the dissertation setting).
    """
    g, d = gan.generator, gan.discriminator
    bce = keras.losses.BinaryCrossentropy()

    @tf.function
    def train_step(real, z_d, z_g, noise):
        with tf.GradientTape() as tape:
            p_real = d(real + noise[0], training=True)
            p_fake = d(g(z_d, training=True) + noise[1], training=True)
            d_loss = 0.5 * (bce(tf.ones_like(p_real), p_real) + bce(tf.zeros_like(p_fake), p_fake))
        grads = tape.gradient(d_loss, d.trainable_variables)
        gan.d_optimizer.apply_gradients(zip(grads, d.trainable_variables))
        with tf.GradientTape() as tape:
            p_gen = d(g(z_g, training=True) + noise[2], training=True)
            g_loss = bce(tf.ones_like(p_gen), p_gen)  # non-saturating
        grads = tape.gradient(g_loss, g.trainable_variables)
        gan.g_optimizer.apply_gradients(zip(grads, g.trainable_variables))
        acc_real = tf.reduce_mean(tf.cast(p_real > 0.5, tf.float32))
        acc_fake = tf.reduce_mean(tf.cast(p_fake < 0.5, tf.float32))
        return tf.stack([d_loss, g_loss, acc_real, acc_fake])

    return train_step


HISTORY_COLUMNS = ("d_loss", "g_loss", "d_acc_real", "d_acc_fake")


def latent_noise(n, seed, latent_dim):
    """n latent vectors z ~ N(0, I), float32, from their own seeded generator."""
    return np.random.default_rng(seed).standard_normal((n, latent_dim), dtype=np.float32)


def generate(generator, z, chunk=1000):
    """Generator outputs for latent vectors ``z``, in inference mode, as a numpy array."""
    return np.concatenate([generator(z[i : i + chunk], training=False).numpy() for i in range(0, len(z), chunk)])


def noise_std(settings, k, iterations):
    """Instance-noise std at iteration ``k`` (0-based): constant, or decaying linearly
    from ``instance_noise`` to ``final_noise`` over the run."""
    if settings.final_noise is None:
        return settings.instance_noise
    frac = k / max(iterations - 1, 1)
    return settings.instance_noise + frac * (settings.final_noise - settings.instance_noise)


def train_gan(gan, data, iterations, seed, snapshot_at=(), snapshot_z=None, progress=None):
    """Train ``gan`` on ``data`` (rows in the generator's output units) for ``iterations``.

    Batches (drawn with replacement) and latent vectors come from a numpy generator
    seeded with ``seed``. Returns (history, snapshots): a DataFrame with one row per
    iteration (losses and discriminator accuracy on the real and on the fake half) and
    a dict {k: generator outputs on ``snapshot_z`` after k iterations} for k in
    ``snapshot_at``. ``progress`` is an optional tqdm-like factory, e.g.
    ``functools.partial(tqdm, file=sys.stdout)``.
    """
    s = gan.settings
    data = np.asarray(data, dtype=np.float32)
    rng = np.random.default_rng(seed)
    step = make_train_step(gan)
    snapshots, rows = {}, np.zeros((iterations, len(HISTORY_COLUMNS)), dtype=np.float64)
    steps = range(iterations) if progress is None else progress(range(iterations))
    for k in steps:
        if k in snapshot_at:
            snapshots[k] = generate(gan.generator, snapshot_z)
        real = data[rng.integers(0, len(data), s.batch_size)]
        z_d = rng.standard_normal((s.batch_size, s.latent_dim), dtype=np.float32)
        z_g = rng.standard_normal((s.batch_size, s.latent_dim), dtype=np.float32)
        noise = (
            noise_std(s, k, iterations) * rng.standard_normal((3, *real.shape), dtype=np.float32)
            if s.instance_noise
            else np.zeros((3, *real.shape), dtype=np.float32)
        )
        rows[k] = step(real, z_d, z_g, noise).numpy()
    if iterations in snapshot_at:
        snapshots[iterations] = generate(gan.generator, snapshot_z)
    history = pd.DataFrame(rows, columns=HISTORY_COLUMNS)
    history.insert(0, "iteration", np.arange(1, iterations + 1))
    return history, snapshots


def fit_gan(kind, settings, data, seed, **train_kwargs):
    """Build the seeded ``kind`` ("reward" or "policy") GAN and train it for
    ``settings.iterations``; returns (gan, history with a "setting" column, snapshots)."""
    gan = {"reward": build_reward_gan, "policy": build_policy_gan}[kind](settings, seed)
    history, snapshots = train_gan(gan, data, settings.iterations, seed, **train_kwargs)
    history.insert(0, "setting", settings.name)
    return gan, history, snapshots


# ----------------------------------------------------------------------------- sampling


def sample_rewards(generator, n, seed):
    """n reward vectors (n, 132) in reward units (scaling undone), from z seeded by ``seed``."""
    return unscale_rewards(generate(generator, latent_noise(n, seed, generator.input_shape[-1])))


def sample_policies(generator, n, seed):
    """n policies (n, 64) as integer actions, from z seeded by ``seed``."""
    return policies_from_outputs(generate(generator, latent_noise(n, seed, generator.input_shape[-1])))


def policies_from_outputs(outputs):
    """Raw policy-generator outputs (..., 64, 4) (e.g. snapshots) -> integer actions."""
    return np.asarray(outputs).argmax(axis=-1)


# ----------------------------------------------------------------------------- save / load


def save_generator(generator, path):
    """Write a generator (any Keras model) to ``path`` atomically, as a reproducible archive: the same
    weights give the same bytes (:func:`helpers.generators.keras_io.deterministic_keras_archive`), so
    downstream stages' recorded input fingerprints change only when the weights do. Returns ``path``."""
    with atomic_path(path) as tmp:
        generator.save(tmp)
        deterministic_keras_archive(tmp)
    return path


def load_generator(path):
    """Load a saved generator with plain ``keras.saving.load_model`` (no custom objects)."""
    return keras.saving.load_model(require(path), compile=False)


def with_settings(settings, **changes):
    """A named copy of ``settings`` with some fields changed (for alternative settings)."""
    return replace(settings, **changes)
