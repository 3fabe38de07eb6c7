"""The reference A2C learner: one run, written the straightforward way (Keras models, one
call per env step, a gymnasium env). The compiled learner of ``helpers.learners.a2c.train`` is tested
against it; ``benchmarks/a2c.py`` times it. It follows the recipe in the docstring of
``helpers/learners/a2c/train.py`` and uses the same draws (``uniforms``) and initial weights (``init_nets``)."""

import numpy as np

from helpers.env.frozenlake import N_ACTIONS, N_STATES
from helpers.learners.a2c.nets import learner_keys, shapes, uniforms
from helpers.learners.a2c.train import A2CSettings, init_nets

ACTOR_SIZES = (N_STATES, 4, 128, N_ACTIONS)
CRITIC_SIZES = (N_STATES, 4, 1)
ACTOR_KEYS, CRITIC_KEYS = ("w1", "b1", "w2", "b2", "w3", "b3"), ("v1", "c1", "v2", "c2")


def build_keras_nets(dtype="float32"):
    """The dissertation's actor and critic as plain Keras models on one-hot states."""
    from helpers.tf_setup import keras

    def dense_stack(sizes, name):
        layers = [keras.Input((sizes[0],), dtype=dtype)]
        for i, n_out in enumerate(sizes[1:]):
            last = i == len(sizes) - 2
            layers.append(
                keras.layers.Dense(
                    n_out, activation=None if last else "relu", kernel_initializer="lecun_uniform", dtype=dtype
                )
            )
        return keras.Sequential(layers, name=name)

    return dense_stack(ACTOR_SIZES, "actor"), dense_stack(CRITIC_SIZES, "critic")


class KerasA2C:
    """One A2C learner: Keras models, Keras SGD, a compiled update step, one call per env step."""

    def __init__(self, seed, settings=A2CSettings()):
        from helpers.tf_setup import keras, tf

        self.tf, self.settings = tf, settings
        self.actor, self.critic = build_keras_nets(settings.dtype)
        self.set_nets(init_nets([seed], settings.dtype))

        def make_opt():
            return keras.optimizers.SGD(
                learning_rate=settings.lr, momentum=settings.momentum, nesterov=settings.nesterov
            )

        self.actor_opt, self.critic_opt = make_opt(), make_opt()
        self.eye = np.eye(N_STATES, dtype=settings.dtype)
        rows = lambda dtype, shape=(None,): tf.TensorSpec(shape, dtype)  # noqa: E731
        self._update = tf.function(
            self._update_step,
            input_signature=[
                rows(settings.dtype, (None, N_STATES)),
                rows(tf.int64),
                rows(settings.dtype),
                rows(settings.dtype, (None, N_STATES)),
                rows(settings.dtype),
            ],
        )
        self._update.get_concrete_function()  # trace now, so that timing a run excludes tracing

    def set_nets(self, nets, i=0):
        """Load learner ``i`` of a batched weight dict (see ``helpers.learners.a2c.train.init_nets``)."""
        self.actor.set_weights([nets[k][i] for k in ACTOR_KEYS])
        self.critic.set_weights([nets[k][i] for k in CRITIC_KEYS])

    def nets(self):
        """The weights as a batched dict with one learner."""
        weights = self.actor.get_weights() + self.critic.get_weights()
        return {k: np.asarray(w).reshape((1,) + shapes(N_STATES)[k]) for k, w in zip(ACTOR_KEYS + CRITIC_KEYS, weights)}

    def logits(self, state):
        return self.actor(self.eye[[state]], training=False).numpy()[0]

    def _update_step(self, s, a, r, s2, done):
        tf, gamma = self.tf, self.settings.gamma
        with tf.GradientTape(persistent=True) as tape:
            v = self.critic(s, training=True)[:, 0]
            target = tf.stop_gradient(r + gamma * self.critic(s2, training=True)[:, 0] * (1.0 - done))
            critic_loss = tf.reduce_mean(tf.square(v - target))
            advantage = tf.stop_gradient(target - v)
            neg_logp = tf.nn.sparse_softmax_cross_entropy_with_logits(labels=a, logits=self.actor(s, training=True))
            actor_loss = tf.reduce_mean(advantage * neg_logp)
        self.critic_opt.apply_gradients(
            zip(tape.gradient(critic_loss, self.critic.trainable_variables), self.critic.trainable_variables)
        )
        self.actor_opt.apply_gradients(
            zip(tape.gradient(actor_loss, self.actor.trainable_variables), self.actor.trainable_variables)
        )
        return critic_loss, actor_loss

    def update(self, s, a, r, s2, done):
        """One A2C update on a batch of transitions (1-d arrays)."""
        dt = self.settings.dtype
        return self._update(self.eye[s], np.asarray(a, np.int64), np.asarray(r, dt), self.eye[s2], np.asarray(done, dt))

    def greedy_policy(self):
        return self.actor(self.eye, training=False).numpy().argmax(axis=1)


def choose_action(logits, u, eps, warm_action, greedy):
    """ε-greedy over the actor (or over the warm-start action, if there is one)."""
    if u[0] < eps:
        return min(int(u[1] * N_ACTIONS), N_ACTIONS - 1)
    if warm_action is not None:
        return int(warm_action)
    if greedy == "argmax":
        return int(np.argmax(logits))
    p = np.exp(logits.astype(np.float64) - logits.max())
    return min(int((np.cumsum(p / p.sum()) <= u[2]).sum()), N_ACTIONS - 1)


def greedy_rollout_reaches_goal(env, policy, max_steps):
    """Follow ``policy`` on a fresh episode of ``env``; True if it enters G within ``max_steps``."""
    s, _ = env.reset()
    for _ in range(max_steps):
        s, r, terminated, truncated, _ = env.step(int(policy[s]))
        if terminated or truncated:
            return bool(terminated and r > 0)
    return False


def train_a2c_reference(env, eval_env, seed, settings=A2CSettings(), warm_policy=None, learner=None):
    """One run of ``helpers.learners.a2c.train.train_a2c``, per step with Keras and a gymnasium env.

    ``learner``: an already built ``KerasA2C(seed, settings)`` (optional).
    Returns (episodes, solved, env_steps, learner).
    """
    learner = KerasA2C(seed, settings) if learner is None else learner
    key, counter = learner_keys([seed]), 0
    size = settings.buffer_size
    buffer = [None] * size
    n_stored, env_steps = 0, 0
    for episode in range(settings.n_episodes):
        s, _ = env.reset()
        eps = settings.epsilon(episode)
        use_warm = warm_policy is not None and episode < settings.warm_start
        for _ in range(settings.max_train_steps):
            u = uniforms(key, np.array([counter], np.uint64), settings.n_draws)[0]
            counter += 1
            a = choose_action(learner.logits(s), u, eps, warm_policy[s] if use_warm else None, settings.greedy)
            s2, r, terminated, truncated, _ = env.step(a)
            buffer[n_stored % size] = (s, a, r, s2, float(terminated))
            n_stored += 1
            env_steps += 1
            if n_stored >= size:
                pick = np.argsort(u[3 : 3 + size])[: settings.batch_size]
                learner.update(*(np.array(col) for col in zip(*(buffer[i] for i in pick))))
            s = s2
            if terminated or truncated:
                break
        if greedy_rollout_reaches_goal(eval_env, learner.greedy_policy(), settings.max_eval_steps):
            return episode + 1, True, env_steps, learner
    return settings.n_episodes, False, env_steps, learner


def kernel_run(p, task, settings, warm, pool=None, discriminator=None, seed=1):
    """One run of the compiled kernel (helpers.learners.a2c.kernel.train_run) from the weights ``p``
    (updated in place) on ``task`` (a kernel.Task), for tests that follow a run by hand: the warm
    policy ``warm`` (64,), optionally its ``pool`` (k, 64) and D's export ``discriminator``
    (weights, sizes, first-layer bias). Returns (train_run's outcome, the channels' states after the run)."""
    from helpers.learners.a2c import channels, kernel
    from helpers.learners.a2c.train import _discriminator_inputs

    warm = np.asarray(warm, np.int64)
    pools = np.asarray(warm[None] if pool is None else pool, np.int64)[None]
    cfg = channels.records(settings, pools, _discriminator_inputs(discriminator, settings, 1))
    ch = channels.start(cfg, 0, p, task, warm, settings.buffer_size)
    return kernel.train_run(p, task, learner_keys([seed])[0], warm, settings.hyper(), settings.plan(), ch), ch
