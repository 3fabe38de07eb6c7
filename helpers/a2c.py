"""Advantage actor-critic (section 3.5.2), batched over many independent learners.

One learner = one actor and one critic on one task, with the dissertation's networks on
one-hot states:

    actor : s (64 one-hot) -> FC(4) ReLU -> FC(128) ReLU -> FC(4) linear = logits of pi(.|s)
    critic: s (64 one-hot) -> FC(4) ReLU -> FC(1) linear                = V(s)

Recipe of every learner (written once here; :func:`train_a2c` runs thousands of them in
lock-step with one set of weights per learner, :func:`train_a2c_reference` runs one of
them as plain per-step Keras code):

* Behaviour, each step in state s, with u = the step's uniforms (see :func:`uniforms`):
  with probability eps a uniformly random action; otherwise, during the first
  ``warm_start`` episodes of a warm-started run, the sampled policy's action at s;
  otherwise the actor's action (``greedy="argmax"``: argmax of the logits, ties to the
  lowest index; ``greedy="sample"``: a draw from pi(.|s)).
  eps = max(eps_start - episode / n_episodes, 0) for the 0-based episode index.
* Replay: the last ``buffer_size`` transitions (s, a, r, s', terminated), across episode
  boundaries. Once it is full, every env step makes one update on a batch of
  ``batch_size`` distinct transitions drawn uniformly from it.
* Update, on the batch, with the critic as it is before the update:
  y = r + gamma * V(s') * (1 - terminated)     (TD target; no bootstrap past H or G)
  A = y - V(s)                                 (advantage)
  critic loss = mean (V(s) - y)^2              (mean squared error, y held fixed)
  actor loss  = -mean A * log pi(a | s)        (policy gradient, A held fixed)
  Each network takes one SGD step with Nesterov momentum (Keras's rule:
  m <- mu m - lr g;  w <- w + mu m - lr g).
* Episodes end on entering H or G, or after ``max_train_steps`` steps (a truncation,
  which is bootstrapped like any other non-terminal step).
* After every episode the actor's greedy (argmax) policy is rolled out from S; the run is
  solved when it enters G within ``max_eval_steps`` moves. Episodes-to-solve is the number
  of episodes done at that moment (1-based); the run stops there. A run not solved after
  ``n_episodes`` episodes is censored at ``n_episodes``.
"""
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from helpers.envs import N_ACTIONS
from helpers.policies import reaches_goal

N_STATES = 64
ACTOR_SIZES = (N_STATES, 4, 128, N_ACTIONS)
CRITIC_SIZES = (N_STATES, 4, 1)
ACTOR_KEYS = ("w1", "b1", "w2", "b2", "w3", "b3")
CRITIC_KEYS = ("v1", "c1", "v2", "c2")


@dataclass
class A2CSettings:
    """The dissertation's A2C settings (section 4.2.3); see the module docstring."""

    n_episodes: int = 1000
    warm_start: int = 200
    gamma: float = 0.975
    lr: float = 0.1
    momentum: float = 0.9
    nesterov: bool = True
    buffer_size: int = 40
    batch_size: int = 30
    eps_start: float = 0.5
    max_train_steps: int = 100
    max_eval_steps: int = 40
    greedy: str = "argmax"
    dtype: str = "float32"

    @property
    def n_draws(self):
        """Uniforms per learner per step: explore coin, random action, policy draw, replay keys."""
        return 3 + self.buffer_size

    def epsilon(self, episode):
        return np.maximum(self.eps_start - np.asarray(episode) / self.n_episodes, 0.0)


# ----------------------------------------------------------------------------- randomness
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)


def _splitmix(z):
    """SplitMix64's output function on uint64 arrays (wrapping arithmetic)."""
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


def learner_keys(seeds):
    """One 64-bit stream key per run seed."""
    return np.array([np.random.SeedSequence(int(s)).generate_state(1, np.uint64)[0] for s in seeds],
                    dtype=np.uint64)


def uniforms(keys, counters, n):
    """(L, n) uniforms in [0, 1) for step ``counters`` (L,) of the streams ``keys`` (L,).

    Counter-based, so a run's draws depend only on its own seed and step count, never on
    which other runs share the batch.
    """
    with np.errstate(over="ignore"):
        base = np.asarray(keys, np.uint64) + np.asarray(counters, np.uint64) * np.uint64(n) * _GOLDEN
        z = base[:, None] + np.arange(1, n + 1, dtype=np.uint64)[None, :] * _GOLDEN
        z = _splitmix(_splitmix(z))
    return (z >> np.uint64(11)).astype(np.float64) * 2.0 ** -53


# ----------------------------------------------------------------------------- networks
def lecun_uniform(rng, fan_in, shape):
    """Keras's LeCun-uniform draw: U(-sqrt(3 / fan_in), sqrt(3 / fan_in))."""
    limit = np.sqrt(3.0 / fan_in)
    return rng.uniform(-limit, limit, size=shape)


def _init_layers(rng, sizes, names, dtype):
    """LeCun-uniform kernels (in, out) and zero biases of a stack of dense layers."""
    out = {}
    for layer, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        out[names[2 * layer]] = lecun_uniform(rng, n_in, (n_in, n_out)).astype(dtype)
        out[names[2 * layer + 1]] = np.zeros(n_out, dtype)
    return out


def init_nets(seeds, dtype="float32"):
    """Fresh actor and critic weights for one learner per seed, in Keras layout
    (kernels (L, in, out), zero biases), stacked on a leading learner axis."""
    per_run = []
    for seed in seeds:
        rng = np.random.default_rng([int(seed), 1])
        per_run.append({**_init_layers(rng, ACTOR_SIZES, ACTOR_KEYS, dtype),
                        **_init_layers(rng, CRITIC_SIZES, CRITIC_KEYS, dtype)})
    return {k: np.stack([w[k] for w in per_run]) for k in ACTOR_KEYS + CRITIC_KEYS}


def take(nets, idx):
    """The learners ``idx`` of a batched weight (or momentum) dict."""
    return {k: v[idx] for k, v in nets.items()}


def _gather_first_layer(w, b, states):
    """Pre-activations (L, H, B) of a first layer on one-hot ``states`` (L, B): rows of w."""
    rows = np.take_along_axis(w, states[:, :, None], axis=1)  # (L, B, H)
    return np.ascontiguousarray(rows.transpose(0, 2, 1)) + b[:, :, None]


def actor_forward(nets, states):
    """Logits (L, A, B) at ``states`` (L, B) and the activations the backward pass needs."""
    z1 = _gather_first_layer(nets["w1"], nets["b1"], states)
    h1 = np.maximum(z1, 0)
    h2 = nets["w2"].transpose(0, 2, 1) @ h1  # (L, 128, B); numpy's fast path wants these layouts
    h2 += nets["b2"][:, :, None]
    np.maximum(h2, 0, out=h2)
    logits = nets["w3"].transpose(0, 2, 1) @ h2 + nets["b3"][:, :, None]
    return logits, (states, z1, h1, h2)


def critic_forward(nets, states):
    """Values (L, B) at ``states`` (L, B) and the activations the backward pass needs."""
    z1 = _gather_first_layer(nets["v1"], nets["c1"], states)
    h1 = np.maximum(z1, 0)
    values = np.einsum("lhb,lh->lb", h1, nets["v2"][:, :, 0]) + nets["c2"]
    return values, (states, z1, h1)


def _scatter_rows(states, grad_z1, n_states=N_STATES):
    """Gradient (L, S, H) of a one-hot first-layer kernel from pre-activation grads (L, H, B)."""
    n, h, b = grad_z1.shape
    flat = (np.arange(n)[:, None, None] * n_states + states[:, None, :]) * h + np.arange(h)[None, :, None]
    out = np.bincount(flat.ravel(), weights=grad_z1.ravel(), minlength=n * n_states * h)
    return out.reshape(n, n_states, h).astype(grad_z1.dtype)


def actor_backward(nets, cache, grad_logits):
    """Gradients of the actor weights from d loss / d logits (L, A, B)."""
    states, z1, h1, h2 = cache
    g3 = np.ascontiguousarray(grad_logits)
    grad_h2 = nets["w3"] @ g3                                    # (L, 128, B)
    grad_h2 *= h2 > 0                                            # ReLU': 0 where z <= 0, as in TF
    grad_h1 = (nets["w2"] @ grad_h2) * (z1 > 0)                  # (L, 4, B)
    return {
        "w3": h2 @ g3.transpose(0, 2, 1), "b3": g3.sum(axis=2),
        "w2": h1 @ grad_h2.transpose(0, 2, 1), "b2": grad_h2.sum(axis=2),
        "w1": _scatter_rows(states, grad_h1), "b1": grad_h1.sum(axis=2),
    }


def critic_backward(nets, cache, grad_values):
    """Gradients of the critic weights from d loss / d V (L, B)."""
    states, z1, h1 = cache
    grad_h1 = nets["v2"][:, :, 0][:, :, None] * grad_values[:, None, :] * (z1 > 0)
    return {
        "v2": np.einsum("lhb,lb->lh", h1, grad_values)[:, :, None], "c2": grad_values.sum(axis=1)[:, None],
        "v1": _scatter_rows(states, grad_h1), "c1": grad_h1.sum(axis=2),
    }


def log_softmax(logits, axis):
    """Numerically stable log pi."""
    shifted = logits - logits.max(axis=axis, keepdims=True)
    return shifted - np.log(np.exp(shifted).sum(axis=axis, keepdims=True))


def a2c_gradients(nets, batch, gamma):
    """Gradients of the critic's MSE and the actor's policy-gradient loss on a batch.

    batch: dict of (L, B) arrays s, a, r, s2, done. Returns (grads, advantage, losses).
    """
    s, a, r, s2, done = (batch[k] for k in ("s", "a", "r", "s2", "done"))
    n_batch = s.shape[1]
    values, critic_cache = critic_forward(nets, np.concatenate([s, s2], axis=1))
    v, v2 = values[:, :n_batch], values[:, n_batch:]
    target = r + gamma * v2 * (1.0 - done)
    advantage = target - v
    # the forward pass above saw s and s2; only the s half carries the critic's loss
    grad_values = np.concatenate([2.0 * (v - target) / n_batch, np.zeros_like(v2)], axis=1)
    grads = critic_backward(nets, critic_cache, grad_values)
    logits, actor_cache = actor_forward(nets, s)
    logp = log_softmax(logits, axis=1)
    onehot = np.arange(N_ACTIONS)[None, :, None] == a[:, None, :]
    grad_logits = -(advantage / n_batch)[:, None, :] * (onehot - np.exp(logp))
    grads.update(actor_backward(nets, actor_cache, grad_logits.astype(logits.dtype)))
    losses = {"critic": np.mean((v - target) ** 2, axis=1),
              "actor": -np.mean(advantage * np.take_along_axis(logp, a[:, None, :], 1)[:, 0], axis=1)}
    return grads, advantage, losses


def sgd_step(nets, velocity, grads, lr, momentum, nesterov=True):
    """In place: Keras's SGD with (Nesterov) momentum on every weight."""
    for k, g in grads.items():
        m = velocity[k]
        m *= momentum
        m -= lr * g
        nets[k] += (momentum * m - lr * g) if nesterov else m


def a2c_update(nets, velocity, batch, settings, chunk=128, pool=None):
    """In place: one A2C update of every learner on its batch, in chunks of ``chunk`` learners
    (small enough for the activations to stay in cache), optionally spread over a thread pool."""
    def update(sl):
        # np.errstate is per thread: worker threads need their own (see train_a2c)
        with np.errstate(over="ignore", invalid="ignore"):
            sub, subv = {k: v[sl] for k, v in nets.items()}, {k: v[sl] for k, v in velocity.items()}
            grads, _, _ = a2c_gradients(sub, {k: v[sl] for k, v in batch.items()}, settings.gamma)
            sgd_step(sub, subv, grads, settings.lr, settings.momentum, settings.nesterov)

    slices = [slice(i, i + chunk) for i in range(0, len(nets["w1"]), chunk)]
    if pool is None:
        for sl in slices:
            update(sl)
    else:
        list(pool.map(update, slices))


def greedy_policies(nets):
    """(L, 64) argmax actions of every learner's actor over all states."""
    n = len(nets["w1"])
    states = np.broadcast_to(np.arange(N_STATES), (n, N_STATES))
    logits, _ = actor_forward(nets, states)
    return logits.argmax(axis=1)


def state_values(nets):
    """(L, 64) critic values of every state."""
    n = len(nets["v1"])
    values, _ = critic_forward(nets, np.broadcast_to(np.arange(N_STATES), (n, N_STATES)))
    return values


def choose_actions(logits, u, eps, warm_actions, greedy="argmax"):
    """ε-greedy over the actor (or over a warm-start policy where ``warm_actions`` >= 0).

    logits (L, A); u (L, >=3) uniforms; eps (L,); warm_actions (L,) int, -1 = no warm start.
    """
    random_action = np.minimum((u[:, 1] * N_ACTIONS).astype(np.int64), N_ACTIONS - 1)
    if greedy == "argmax":
        actor_action = logits.argmax(axis=1)
    elif greedy == "sample":
        p = np.exp(log_softmax(logits.astype(np.float64), axis=1))
        actor_action = np.minimum((np.cumsum(p, axis=1) <= u[:, 2:3]).sum(axis=1), N_ACTIONS - 1)
    else:
        raise ValueError(f"greedy must be 'argmax' or 'sample', not {greedy!r}")
    exploit = np.where(warm_actions >= 0, warm_actions, actor_action)
    return np.where(u[:, 0] < eps, random_action, exploit)


def replay_slots(keys, batch_size):
    """(L, batch_size) buffer slots: those with the smallest keys (a uniform draw without replacement)."""
    return np.argpartition(keys, batch_size - 1, axis=1)[:, :batch_size]


def dead_states(nets):
    """(L,) number of states at which every first-layer ReLU unit of the actor is off
    (the actor's output there no longer depends on the state, and no gradient reaches its row)."""
    z1 = nets["w1"] + nets["b1"][:, None, :]
    return (z1 <= 0).all(axis=2).sum(axis=1)


def is_finite(nets):
    """(L,) bool: every weight of the learner is finite."""
    ok = np.ones(len(nets["w1"]), dtype=bool)
    for v in nets.values():
        ok &= np.isfinite(v.reshape(len(v), -1)).all(axis=1)
    return ok


# ----------------------------------------------------------------------------- batched trainer
@dataclass
class A2CResult:
    """Per run: episodes to solve (censored at n_episodes, also for runs that diverged), the
    episode after which it stopped (solved, diverged or cap), whether it solved, env steps taken,
    training episodes that entered G, whether its weights stopped being finite, and when it
    stopped: states whose actor has no live first-layer unit, its actor's greedy policy and its
    critic's values."""

    episodes: np.ndarray
    stopped_at: np.ndarray
    solved: np.ndarray
    env_steps: np.ndarray
    wins: np.ndarray
    diverged: np.ndarray
    dead_states: np.ndarray
    policy: np.ndarray = field(repr=False)
    values: np.ndarray = field(repr=False)


def train_a2c(tables, seeds, settings=A2CSettings(), warm_policies=None, progress=None,
              compact_every=0.02, threads=2):
    """Train one A2C learner per row of ``tables`` (task i with run seed ``seeds[i]``), all at once.

    warm_policies: optional (N, 64) int actions followed during warm start; rows of -1 (or
    None for all) mean a standard run. progress: optional tqdm-like bar, updated with
    finished runs. Finished runs are recorded at once and dropped from the batch whenever
    they make up ``compact_every`` of it. ``threads``: worker threads for the updates (numpy
    releases the GIL; every learner's arithmetic is the same whatever the number of threads).
    """
    # overflowing weights are detected after every episode and reported (``diverged``), so
    # numpy's overflow warnings would only repeat that on stderr
    with np.errstate(over="ignore", invalid="ignore"), ThreadPoolExecutor(max(threads, 1)) as pool:
        return _train_a2c(tables, seeds, settings, warm_policies, progress, compact_every,
                          pool if threads > 1 else None)


def _train_a2c(tables, seeds, settings, warm_policies, progress, compact_every, pool):
    """The loop of :func:`train_a2c`."""
    n, dt = tables.n_tasks, np.dtype(settings.dtype)
    seeds = np.asarray(seeds)
    if len(seeds) != n:
        raise ValueError(f"{len(seeds)} seeds for {n} tasks")
    warm = np.full((n, N_STATES), -1, dtype=np.int64) if warm_policies is None else np.asarray(warm_policies, np.int64)
    nets = init_nets(seeds, dt)
    velocity = {k: np.zeros_like(v) for k, v in nets.items()}
    result = A2CResult(np.full(n, settings.n_episodes), np.full(n, settings.n_episodes), np.zeros(n, bool),
                       np.zeros(n, np.int64),
                       np.zeros(n, np.int64), np.zeros(n, bool), np.zeros(n, np.int64),
                       np.zeros((n, N_STATES), np.int64), np.zeros((n, N_STATES)))
    nb, size = settings.batch_size, settings.buffer_size
    # per active run: global id, stream key, step counter, state, step in episode, episode
    run = np.arange(n)
    keys, counter = learner_keys(seeds), np.zeros(n, np.uint64)
    state, t, episode = tables.start.copy(), np.zeros(n, np.int64), np.zeros(n, np.int64)
    done_flag = np.zeros(n, bool)
    buf = {"s": np.zeros((n, size), np.int64), "a": np.zeros((n, size), np.int64),
           "r": np.zeros((n, size), dt), "s2": np.zeros((n, size), np.int64), "done": np.zeros((n, size), dt)}
    n_stored = 0
    next_flat, reward_flat = tables.next_state.reshape(-1), tables.reward.reshape(-1)
    terminal = tables.terminal
    while len(run):
        u = uniforms(keys, counter, settings.n_draws)
        counter += np.uint64(1)
        logits, _ = actor_forward(nets, state[:, None])
        eps = settings.epsilon(episode)
        warm_now = np.where((episode < settings.warm_start)[:, None], warm[run], -1)
        warm_action = warm_now[np.arange(len(run)), state]
        action = choose_actions(logits[:, :, 0], u, eps, warm_action, settings.greedy)
        sa = (run * N_STATES + state) * N_ACTIONS + action
        nxt, rew = next_flat[sa], reward_flat[sa]
        term = terminal[run, nxt]
        slot = n_stored % size
        rows = np.arange(len(run))
        for k, v in (("s", state), ("a", action), ("r", rew), ("s2", nxt), ("done", term)):
            buf[k][rows, slot] = v
        n_stored += 1  # every run steps every step, so all buffers fill together
        if n_stored >= size:
            pick = replay_slots(u[:, 3:3 + size], nb)
            batch = {k: np.take_along_axis(v, pick, axis=1) for k, v in buf.items()}
            a2c_update(nets, velocity, batch, settings, pool=pool)
        result.env_steps[run] += ~done_flag
        t += 1
        state = nxt
        ended = (term | (t >= settings.max_train_steps)) & ~done_flag
        if ended.any():
            e = np.nonzero(ended)[0]
            episode[e] += 1
            result.wins[run[e]] += tables.goal[run[e], nxt[e]]
            sub = take(nets, e)
            policy = greedy_policies(sub)
            solved = reaches_goal(policy, tables.subset(run[e]), settings.max_eval_steps)
            bad = ~is_finite(sub)
            stop = solved | bad | (episode[e] >= settings.n_episodes)
            if stop.any():
                fin, g = e[stop], run[e[stop]]
                result.stopped_at[g] = episode[fin]
                # a diverged run never solves: it is censored at the cap like any other unsolved run
                result.episodes[g] = np.where(solved[stop] & ~bad[stop], episode[fin], settings.n_episodes)
                result.solved[g] = solved[stop] & ~bad[stop]
                result.diverged[g] = bad[stop]
                result.policy[g] = policy[stop]
                result.values[g] = state_values(take(nets, fin))
                result.dead_states[g] = dead_states(take(nets, fin))
                done_flag[fin] = True
                if progress is not None:
                    progress.update(int(stop.sum()))
            state[e], t[e] = tables.start[run[e]], 0
        if done_flag.sum() >= max(1, compact_every * len(run)):
            keep = ~done_flag
            run, keys, counter, state, t, episode, done_flag = (
                x[keep] for x in (run, keys, counter, state, t, episode, done_flag))
            nets, velocity = take(nets, keep), take(velocity, keep)
            buf = {k: v[keep] for k, v in buf.items()}
    return result


# ----------------------------------------------------------------------------- Keras reference
def build_keras_nets(dtype="float32"):
    """The dissertation's actor and critic as plain Keras models on one-hot states."""
    from helpers.tf_setup import keras

    def dense_stack(sizes, name):
        layers = [keras.Input((sizes[0],), dtype=dtype)]
        for i, n_out in enumerate(sizes[1:]):
            last = i == len(sizes) - 2
            layers.append(keras.layers.Dense(n_out, activation=None if last else "relu",
                                             kernel_initializer="lecun_uniform", dtype=dtype))
        return keras.Sequential(layers, name=name)

    return dense_stack(ACTOR_SIZES, "actor"), dense_stack(CRITIC_SIZES, "critic")


class KerasA2C:
    """One A2C learner written the straightforward way: Keras models, one call per env step."""

    def __init__(self, seed, settings=A2CSettings()):
        from helpers.tf_setup import keras, tf

        self.tf, self.settings = tf, settings
        self.actor, self.critic = build_keras_nets(settings.dtype)
        self.set_nets(init_nets([seed], settings.dtype))
        make_opt = lambda: keras.optimizers.SGD(learning_rate=settings.lr, momentum=settings.momentum,  # noqa: E731
                                                nesterov=settings.nesterov)
        self.actor_opt, self.critic_opt = make_opt(), make_opt()
        self.eye = np.eye(N_STATES, dtype=settings.dtype)
        rows = lambda dtype, shape=(None,): tf.TensorSpec(shape, dtype)  # noqa: E731
        self._update = tf.function(self._update_step, input_signature=[
            rows(settings.dtype, (None, N_STATES)), rows(tf.int64), rows(settings.dtype),
            rows(settings.dtype, (None, N_STATES)), rows(settings.dtype)])
        self._update.get_concrete_function()  # trace now, so that timing a run excludes tracing

    def set_nets(self, nets, i=0):
        """Load learner ``i`` of a batched weight dict."""
        self.actor.set_weights([nets[k][i] for k in ACTOR_KEYS])
        self.critic.set_weights([nets[k][i] for k in CRITIC_KEYS])

    def nets(self):
        """The weights as a batched dict with one learner."""
        weights = self.actor.get_weights() + self.critic.get_weights()
        return {k: np.asarray(w)[None] for k, w in zip(ACTOR_KEYS + CRITIC_KEYS, weights)}

    def logits(self, states):
        return self.actor(self.eye[np.atleast_1d(states)], training=False).numpy()

    def _update_step(self, s, a, r, s2, done):
        tf, gamma = self.tf, self.settings.gamma
        with tf.GradientTape(persistent=True) as tape:
            v = self.critic(s, training=True)[:, 0]
            target = tf.stop_gradient(r + gamma * self.critic(s2, training=True)[:, 0] * (1.0 - done))
            critic_loss = tf.reduce_mean(tf.square(v - target))
            advantage = tf.stop_gradient(target - v)
            neg_logp = tf.nn.sparse_softmax_cross_entropy_with_logits(labels=a, logits=self.actor(s, training=True))
            actor_loss = tf.reduce_mean(advantage * neg_logp)
        self.critic_opt.apply_gradients(zip(tape.gradient(critic_loss, self.critic.trainable_variables),
                                            self.critic.trainable_variables))
        self.actor_opt.apply_gradients(zip(tape.gradient(actor_loss, self.actor.trainable_variables),
                                           self.actor.trainable_variables))
        return critic_loss, actor_loss

    def update(self, s, a, r, s2, done):
        """One A2C update on a batch of transitions (1-d arrays)."""
        dt = self.settings.dtype
        return self._update(self.eye[s], np.asarray(a, np.int64), np.asarray(r, dt),
                            self.eye[s2], np.asarray(done, dt))

    def greedy_policy(self):
        return self.logits(np.arange(N_STATES)).argmax(axis=1)


def greedy_rollout_reaches_goal(env, policy, max_steps):
    """Follow ``policy`` on a fresh episode of ``env``; True if it enters G within ``max_steps``."""
    s, _ = env.reset()
    for _ in range(max_steps):
        s, r, terminated, truncated, _ = env.step(int(policy[s]))
        if terminated or truncated:
            return bool(terminated and r > 0)
    return False


def train_a2c_reference(env, eval_env, seed, settings=A2CSettings(), warm_policy=None, learner=None):
    """One learner of :func:`train_a2c`, per step with Keras and a gymnasium env.

    Uses the same draws (:func:`uniforms`) and initial weights, so it should make the same
    moves. ``learner``: an already built ``KerasA2C(seed, settings)`` (optional).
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
            u = uniforms(key, np.array([counter], np.uint64), settings.n_draws)
            counter += 1
            warm_action = np.array([warm_policy[s] if use_warm else -1])
            a = int(choose_actions(learner.logits(s), u, np.array([eps]), warm_action, settings.greedy)[0])
            s2, r, terminated, truncated, _ = env.step(a)
            buffer[n_stored % size] = (s, a, r, s2, float(terminated))
            n_stored += 1
            env_steps += 1
            if n_stored >= size:
                pick = np.argsort(u[0, 3:3 + size])[:settings.batch_size]
                learner.update(*(np.array(col) for col in zip(*(buffer[i] for i in pick))))
            s = s2
            if terminated or truncated:
                break
        if greedy_rollout_reaches_goal(eval_env, learner.greedy_policy(), settings.max_eval_steps):
            return episode + 1, True, env_steps, learner
    return settings.n_episodes, False, env_steps, learner
