"""Import TensorFlow and Keras quietly and deterministically.

TensorFlow prints oneDNN and CPU-feature lines on stderr at import time; inside a
notebook they become stderr outputs that break nbval. Both variables must be set
before the first import, so every helper that needs TensorFlow imports it from here.

TensorFlow runs each op on one thread (``TF_NUM_THREADS``, default 1): the dissertation's
models are small (batches of 30), so splitting an op across threads costs more than it
gives. Measured on the 2-core machine (policy GAN, 300 iterations, same losses): 16 ms per
iteration on one thread against 22-24 ms with TensorFlow's default thread pools.
"""

import os

os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
os.environ.setdefault("TF_ENABLE_ONEDNN_OPTS", "0")
os.environ.setdefault("KERAS_BACKEND", "tensorflow")

import keras  # noqa: E402
import tensorflow as tf  # noqa: E402

tf.get_logger().setLevel("ERROR")
_THREADS = int(os.environ.get("TF_NUM_THREADS", "1"))
tf.config.threading.set_intra_op_parallelism_threads(_THREADS)
tf.config.threading.set_inter_op_parallelism_threads(_THREADS)


def seed_everything(seed):
    """Seed Python, numpy, TensorFlow and Keras, and ask TensorFlow for deterministic ops."""
    keras.utils.set_random_seed(int(seed))
    tf.config.experimental.enable_op_determinism()


__all__ = ["keras", "tf", "seed_everything"]
