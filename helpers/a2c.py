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

How :func:`train_a2c` is fast: all runs step in lock-step with their weights stacked on a
leading learner axis (numpy), finished runs are dropped from the batch, and the runs can be
dealt to worker processes. The inputs are one-hot, so a batch of 30 transitions usually
holds only a few distinct states (about 3 on average, often 1: an agent pushing into a wall);
both networks run once per distinct state and the per-sample gradient terms are summed per
state, which is the same gradient at a fraction of the cost.
"""
import multiprocessing
from concurrent.futures import ProcessPoolExecutor, wait
from dataclasses import dataclass, field, fields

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
# Weights are stacked on a leading learner axis in Keras layout (kernels (L, in, out));
# activations are batch-major, (L, B, units).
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
    """Fresh actor and critic weights for one learner per seed (zero biases)."""
    per_run = []
    for seed in seeds:
        rng = np.random.default_rng([int(seed), 1])
        per_run.append({**_init_layers(rng, ACTOR_SIZES, ACTOR_KEYS, dtype),
                        **_init_layers(rng, CRITIC_SIZES, CRITIC_KEYS, dtype)})
    return {k: np.stack([w[k] for w in per_run]) for k in ACTOR_KEYS + CRITIC_KEYS}


def take(nets, idx, keys=None):
    """The learners ``idx`` of a batched weight (or momentum) dict (only ``keys``, if given)."""
    return {k: nets[k][idx] for k in (nets if keys is None else keys)}


def _rows(w, states):
    """Rows ``states`` (L, B) of per-learner matrices w (L, S, H): (L, B, H). A one-hot
    input times a kernel is the kernel's row."""
    n, n_states = w.shape[:2]
    return w.reshape(n * n_states, -1)[np.arange(n)[:, None] * n_states + states]


def _scatter_rows(cols, n_distinct, grads, n_states=N_STATES):
    """(L, S, H) zeros with ``grads`` (L, W, H) in the rows ``cols`` (L, W) (see
    :func:`distinct_states`; the padding columns past ``n_distinct`` are left out)."""
    n, width, h = grads.shape
    padding = np.arange(width) >= n_distinct[:, None]
    target = np.where(padding, n_states + np.arange(width), cols)  # distinct rows, so assignment is exact
    out = np.zeros((n, n_states + width, h), grads.dtype)
    out[np.arange(n)[:, None], target] = grads
    return out[:, :n_states]


def _col_sum(x):
    """Sum over the batch axis 1 (a copy-free pick when it has one entry)."""
    return x[:, 0] if x.shape[1] == 1 else x.sum(axis=1)


def _sum_outer(x, y):
    """sum_b x[:, b, :, None] * y[:, b, None, :] for x (L, B, I), y (L, B, J): (L, I, J)."""
    if x.shape[1] == 1:  # numpy's matmul is slow for an inner size of 1
        return x[:, 0, :, None] * y[:, 0, None, :]
    return x.transpose(0, 2, 1) @ y


def actor_forward(nets, states):
    """Logits (L, B, A) at ``states`` (L, B) and the activations the backward pass needs."""
    z1 = _rows(nets["w1"], states) + nets["b1"][:, None, :]
    h1 = np.maximum(z1, 0)
    h2 = h1 @ nets["w2"]
    h2 += nets["b2"][:, None, :]
    np.maximum(h2, 0, out=h2)
    logits = h2 @ nets["w3"] + nets["b3"][:, None, :]
    return logits, (z1, h1, h2)


def actor_backward(nets, cache, grad_logits, cols, n_distinct):
    """Gradients of the actor's weights from d loss / d logits (L, W, A) at the distinct
    states ``cols`` (L, W)."""
    z1, h1, h2 = cache
    grad_h2 = grad_logits @ nets["w3"].transpose(0, 2, 1)        # (L, W, 128)
    grad_h2 *= h2 > 0                                            # ReLU': 0 where z <= 0, as in TF
    grad_h1 = (grad_h2 @ nets["w2"].transpose(0, 2, 1)) * (z1 > 0)
    return {"w3": _sum_outer(h2, grad_logits), "b3": _col_sum(grad_logits),
            "w2": _sum_outer(h1, grad_h2), "b2": _col_sum(grad_h2),
            "w1": _scatter_rows(cols, n_distinct, grad_h1), "b1": _col_sum(grad_h1)}


def critic_forward(nets, states):
    """V (L, B) at ``states`` (L, B) and the activations the backward pass needs."""
    z1 = _rows(nets["v1"], states) + nets["c1"][:, None, :]
    h1 = np.maximum(z1, 0)
    return (h1 @ nets["v2"])[:, :, 0] + nets["c2"], (z1, h1)


def critic_backward(nets, cache, grad_values, cols, n_distinct):
    """Gradients of the critic's weights from d loss / d V (L, W) at the distinct states ``cols``."""
    z1, h1 = cache
    grad_z1 = grad_values[:, :, None] * nets["v2"][:, None, :, 0] * (z1 > 0)
    return {"v1": _scatter_rows(cols, n_distinct, grad_z1), "c1": _col_sum(grad_z1),
            "v2": _sum_outer(h1, grad_values[:, :, None]), "c2": _col_sum(grad_values)[:, None]}


def log_softmax(logits, axis):
    """Numerically stable log pi."""
    shifted = logits - logits.max(axis=axis, keepdims=True)
    return shifted - np.log(np.exp(shifted).sum(axis=axis, keepdims=True))


def _per_col_sum(where, values, n_cols):
    """(L, n_cols): sum of ``values`` (L, B) over the batch entries in each column ``where`` (L, B)."""
    n = len(where)
    flat = (np.arange(n)[:, None] * n_cols + where).ravel()
    sums = np.bincount(flat, weights=values.ravel(), minlength=n * n_cols)
    return sums.reshape(n, n_cols).astype(values.dtype)


def distinct_states(states, width=None):
    """Each learner's distinct batch states and where each batch entry sits among them.

    Returns (cols (L, width), where (L, B), n_distinct (L,)) with
    states[l, b] == cols[l, where[l, b]]; columns past a learner's ``n_distinct`` repeat its
    first state. ``width`` (default: the largest count) must be at least every count.
    """
    n = len(states)
    ordered = np.sort(states, axis=1)
    new = np.ones(ordered.shape, bool)
    new[:, 1:] = ordered[:, 1:] != ordered[:, :-1]
    col = np.cumsum(new, axis=1) - 1
    n_distinct = col[:, -1] + 1
    width = int(n_distinct.max()) if width is None else width
    rows = np.arange(n)[:, None]
    cols = np.repeat(ordered[:, :1], width, axis=1)
    cols[rows, col] = ordered
    lookup = np.empty((n, N_STATES), np.int64)
    lookup[rows, ordered] = col
    return cols, lookup[rows, states], n_distinct


def a2c_gradients(nets, batch, gamma, width=None):
    """Gradients of the critic's MSE and the actor's policy-gradient loss on a batch.

    batch: dict of (L, B) arrays s, a, r, s2, done. Both networks run once per distinct
    state of a learner's batch (``width``: see :func:`distinct_states`) and the per-sample
    terms are summed per state, which is the same gradient as the per-sample sum.
    """
    s, a, r, s2, done = (batch[k] for k in ("s", "a", "r", "s2", "done"))
    n, n_batch = s.shape
    cols, where, n_distinct = distinct_states(s, width)
    rows = np.arange(n)[:, None]
    values, critic_cache = critic_forward(nets, cols)
    v = values[rows, where]
    target = r + gamma * critic_forward(nets, s2)[0] * (1.0 - done)
    advantage = target - v
    grad_values = _per_col_sum(where, 2.0 * (v - target) / n_batch, cols.shape[1])
    grads = critic_backward(nets, critic_cache, grad_values, cols, n_distinct)
    logits, actor_cache = actor_forward(nets, cols)
    # d(-mean_b A_b log pi(a_b|s_b)) / d logits(s) = -(sum_{b at s} A_b onehot(a_b) - pi(s) sum_{b at s} A_b) / B
    weighted = _per_col_sum(where * N_ACTIONS + a, advantage / n_batch, cols.shape[1] * N_ACTIONS)
    weighted = weighted.reshape(n, -1, N_ACTIONS)
    grad_logits = np.exp(log_softmax(logits, axis=2)) * weighted.sum(axis=2, keepdims=True) - weighted
    grads.update(actor_backward(nets, actor_cache, grad_logits, cols, n_distinct))
    return grads


def sgd_step(nets, velocity, grads, lr, momentum, nesterov=True):
    """In place: Keras's SGD with (Nesterov) momentum on every weight
    (m <- mu m - lr g; w <- w + mu m - lr g). Overwrites ``grads`` with lr * g."""
    for k, g in grads.items():
        g *= lr
        if momentum == 0:
            nets[k] -= g
            continue
        m = velocity[k]
        m *= momentum
        m -= g
        if nesterov:
            nets[k] -= g
            nets[k] += np.multiply(m, momentum, out=g)
        else:
            nets[k] += m


def count_distinct(states):
    """(L,) number of distinct states in each learner's batch (L, B)."""
    ordered = np.sort(states, axis=1)
    return 1 + (ordered[:, 1:] != ordered[:, :-1]).sum(axis=1)


def a2c_update(nets, velocity, batch, settings, chunk=512):
    """In place: one A2C update of every learner on its batch.

    Learners are grouped by the width their actor pass needs (the count of distinct states
    in their batch, rounded up to 1, 2, 4, 8, 16 or the batch size), so a learner's
    arithmetic depends only on its own batch; groups go in chunks of at most ``chunk``.
    """
    n_batch = batch["s"].shape[1]
    widths = [w for w in (1, 2, 4, 8, 16) if w < n_batch] + [n_batch]
    group = np.searchsorted(widths, count_distinct(batch["s"]))
    grads = {k: np.empty_like(v) for k, v in nets.items()}
    for g, width in enumerate(widths):
        members = np.nonzero(group == g)[0]
        for i in range(0, len(members), chunk):
            idx = members[i:i + chunk]
            sub_grads = a2c_gradients(take(nets, idx), take(batch, idx), settings.gamma, width)
            for k, v in sub_grads.items():
                grads[k][idx] = v
    sgd_step(nets, velocity, grads, settings.lr, settings.momentum, settings.nesterov)


def greedy_policies(nets):
    """(L, 64) argmax actions of every learner's actor over all states."""
    n = len(nets["w1"])
    logits, _ = actor_forward(nets, np.broadcast_to(np.arange(N_STATES), (n, N_STATES)))
    return logits.argmax(axis=2)


def state_values(nets):
    """(L, 64) critic values of every state."""
    return critic_forward(nets, np.broadcast_to(np.arange(N_STATES), (len(nets["v1"]), N_STATES)))[0]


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
              compact_every=0.02, workers=1):
    """Train one A2C learner per row of ``tables`` (task i with run seed ``seeds[i]``), all at once.

    warm_policies: optional (N, 64) int actions followed during warm start; rows of -1 (or
    None for all) mean a standard run. progress: optional tqdm-like bar, updated with
    finished runs. Finished runs are recorded at once and dropped from the batch whenever
    they make up ``compact_every`` of it. ``workers``: processes to deal the runs to, round
    robin; a run's arithmetic does not depend on the other runs in its batch, so the result
    is the same for any number of workers.
    """
    n, seeds = tables.n_tasks, np.asarray(seeds)
    if len(seeds) != n:
        raise ValueError(f"{len(seeds)} seeds for {n} tasks")
    warm = (np.full((n, N_STATES), -1, dtype=np.int64) if warm_policies is None
            else np.asarray(warm_policies, np.int64))
    if warm.shape != (n, N_STATES):
        raise ValueError(f"warm_policies has shape {warm.shape}, expected ({n}, {N_STATES})")
    if workers <= 1 or n < 2:
        return _train_quietly(tables, seeds, settings, warm, progress, compact_every)
    parts = [np.arange(n)[i::workers] for i in range(workers)]
    context = multiprocessing.get_context("spawn")  # no fork of a process that may hold TensorFlow's threads
    finished = context.Value("l", 0)
    with ProcessPoolExecutor(workers, mp_context=context, initializer=_share_counter,
                             initargs=(finished,)) as pool:
        jobs = [pool.submit(_train_quietly, tables.subset(p), seeds[p], settings, warm[p], _SharedCount(),
                            compact_every) for p in parts]
        shown, running = 0, True
        while running:
            running = bool(wait(jobs, timeout=1.0)[1])
            now = finished.value  # read once: the workers keep adding to it
            if progress is not None and now > shown:
                progress.update(now - shown)
            shown = now
        results = [job.result() for job in jobs]
    return A2CResult(**{f.name: _deal_back([getattr(r, f.name) for r in results], parts, n)
                        for f in fields(A2CResult)})


def _deal_back(pieces, parts, n):
    """The per-run arrays of the workers, back in the order of the runs."""
    out = np.empty((n,) + pieces[0].shape[1:], pieces[0].dtype)
    for piece, idx in zip(pieces, parts):
        out[idx] = piece
    return out


_FINISHED = None


def _share_counter(counter):
    """Worker initialiser: the shared count of finished runs."""
    global _FINISHED
    _FINISHED = counter


class _SharedCount:
    """A progress bar stand-in that adds finished runs to the count shared with the parent."""

    def update(self, k):
        with _FINISHED.get_lock():
            _FINISHED.value += k


def _train_quietly(tables, seeds, settings, warm, progress, compact_every):
    # overflowing weights are detected after every episode and reported (``diverged``), so
    # numpy's overflow warnings would only repeat that on stderr
    with np.errstate(over="ignore", invalid="ignore"):
        return _train_a2c(tables, seeds, settings, warm, progress, compact_every)


def _train_a2c(tables, seeds, settings, warm, progress, compact_every):
    """The loop of :func:`train_a2c`."""
    n, dt = tables.n_tasks, np.dtype(settings.dtype)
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
        warm_action = np.where(episode < settings.warm_start, warm[run, state], -1)
        action = choose_actions(logits[:, 0, :], u, eps, warm_action, settings.greedy)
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
            a2c_update(nets, velocity, batch, settings)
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
                stopped = take(sub, stop)
                result.values[g] = state_values(stopped)
                result.dead_states[g] = dead_states(stopped)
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
