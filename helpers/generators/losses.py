"""The losses of notebook 06's conditional generators (their train steps:
helpers.generators.conditional_training): the masked cross-entropy over decision states, the
straight-through Gumbel draw and the binary cross-entropy of a discriminator's logits."""

from helpers.env.frozenlake import N_ACTIONS
from helpers.tf_setup import tf


def masked_cross_entropy(target, probs, mask):
    """Mean over the batch of the mean over decision states of -log p(target action)."""
    ll = tf.reduce_sum(target * tf.math.log(probs + 1e-7), axis=-1)
    return -tf.reduce_mean(tf.reduce_sum(ll * mask, axis=1) / tf.maximum(tf.reduce_sum(mask, axis=1), 1.0))


def gumbel_one_hot(probs, gumbel, tau):
    """A straight-through draw from ``probs``: exact one-hot of argmax(log p + g) forwards,
    the gradient of softmax((log p + g) / tau) backwards."""
    scores = tf.math.log(probs + 1e-7) + gumbel
    soft = tf.nn.softmax(scores / tau, axis=-1)
    hard = tf.one_hot(tf.argmax(scores, axis=-1), N_ACTIONS)
    return hard + soft - tf.stop_gradient(soft)


def bce_logits(label, logits):
    return tf.reduce_mean(tf.nn.sigmoid_cross_entropy_with_logits(tf.fill(tf.shape(logits), label), logits))
