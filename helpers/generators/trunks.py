"""Convolutional trunks of notebook 06's policy nets: the map as a size x size image with three planes
(holes, S, G), the policy as a size x size x 4 field of action logits. Every layer is a convolution
with "same" padding, so one trunk builds at any map size (``size``, 8 by default); what the size
changes is how far a cell sees: ``conv_layers`` 3x3 layers see 2 * layers + 1 cells, and ``vin_k``
value-iteration steps carry value ``vin_k`` cells, so a larger map needs more of them (notebook 06
scales its VIN candidates' K with the side, :meth:`helpers.env.world.World.span`).

* :func:`fully_convolutional`: ``conv_layers`` x [Conv2D(``conv_channels``, 3x3) -> LeakyReLU ->
  BatchNorm], then a 1x1 convolution to the four action logits of every cell;
* :func:`value_iteration`: a VIN module (Tamar et al. 2016): a 3x3 feature layer, a learned reward
  map (1x1 conv), ``vin_k`` steps of [3x3 conv of (reward, value) to ``vin_q`` Q channels, value =
  channel-wise max] with one shared kernel, and a per-cell 1x1 readout of (Q, features).

A latent z is broadcast to every cell as extra input planes. Only built-in Keras layers and
``keras.ops`` are used, so saved models load with plain Keras.
"""

from helpers.env.frozenlake import N_ACTIONS
from helpers.env.maps import SIZE
from helpers.tf_setup import keras

ARCHS = ("mlp", "relu_mlp", "fcn", "vin")
CONV_ARCHS = ("fcn", "vin")


def image_inputs(z, task, latent_dim, size=SIZE):
    """(size, size, 3[+latent]) image of the task planes (flat, H then S then G, row-major) with z
    broadcast to every cell; either may be None."""
    parts = []
    if task is not None:
        planes = keras.layers.Reshape((3, size, size), name="planes")(task)
        parts.append(keras.layers.Permute((2, 3, 1), name="image")(planes))
    if z is not None:
        tiled = keras.layers.RepeatVector(size * size, name="z_tiled")(z)
        parts.append(keras.layers.Reshape((size, size, latent_dim), name="z_planes")(tiled))
    return parts[0] if len(parts) == 1 else keras.layers.Concatenate(name="image_z")(parts)


def field_output(logits, name="action_probs"):
    """(size, size, 4) logits -> (S, 4) per-state softmax (row-major cells, as the task planes)."""
    x = keras.layers.Reshape((logits.shape[1] * logits.shape[2], N_ACTIONS), name="reshape")(logits)
    return keras.layers.Softmax(axis=-1, name=name)(x)


def fully_convolutional(x, s):
    """The FCN trunk on an image ``x``; returns the (size, size, 4) logits."""
    for k in range(1, s.conv_layers + 1):
        x = keras.layers.Conv2D(s.conv_channels, 3, padding="same", name=f"conv{k}")(x)
        x = keras.layers.LeakyReLU(negative_slope=s.leak, name=f"conv_lrelu{k}")(x)
        x = keras.layers.BatchNormalization(momentum=s.bn_momentum, name=f"conv_bn{k}")(x)
    return keras.layers.Conv2D(N_ACTIONS, 1, name="logits")(x)


def channel_max(q):
    """(size, size, n) -> (size, size, 1): the maximum over channels (value = max over Q); a Keras op in the
    functional graph (saved and reloaded by plain Keras; 3x faster on CPU than a MaxPooling2D)."""
    return keras.ops.max(q, axis=-1, keepdims=True)


def value_iteration(x, s):
    """The VIN trunk on an image ``x``; returns the (size, size, 4) logits."""
    h = keras.layers.Conv2D(s.conv_channels, 3, padding="same", activation="relu", name="features")(x)
    reward = keras.layers.Conv2D(1, 1, name="reward_map")(h)
    q = keras.layers.Conv2D(s.vin_q, 3, padding="same", use_bias=False, name="vi_q0")(reward)
    step = keras.layers.Conv2D(s.vin_q, 3, padding="same", use_bias=False, name="vi_step")
    for k in range(1, s.vin_k + 1):
        v = channel_max(q)
        q = step(keras.layers.Concatenate(name=f"vi{k}_rv")([reward, v]))
    readout = keras.layers.Concatenate(name="readout_in")([q, h])
    return keras.layers.Conv2D(N_ACTIONS, 1, name="logits")(readout)


def conv_policy(s, z, task, size=SIZE):
    """Action probabilities (batch, S, 4) of the conv trunk ``s.arch`` on z and/or the task of a map of side ``size``."""
    if s.arch not in CONV_ARCHS:
        raise ValueError(f"arch {s.arch!r} is not convolutional: use one of {CONV_ARCHS}")
    x = image_inputs(z, task, s.latent_dim, size)
    return field_output(fully_convolutional(x, s) if s.arch == "fcn" else value_iteration(x, s))
