"""Advantage actor-critic (section 3.5.2): one learner's whole run as one compiled loop.

One learner = one actor and one critic on one task, with the dissertation's networks on
one-hot states:

    actor : s (S one-hot) -> FC(4) ReLU -> FC(128) ReLU -> FC(4) linear = logits of pi(.|s)
    critic: s (S one-hot) -> FC(4) ReLU -> FC(1) linear                = V(s)

S is the number of states of the world the tasks live in (64 in the dissertation's 8x8 world), read
from the task tables' shapes; the flat weights' layout follows it (:func:`helpers.learners.a2c.nets.layout`).

The recipe of a run (:func:`helpers.learners.a2c.kernel.train_run`, plain loops compiled with numba):

* Behaviour, each step in state s, with u = the step's uniforms (see :func:`uniforms`):
  with probability eps a uniformly random action; otherwise, during the first
  ``warm_start`` episodes of a warm-started run, the warm-start policy's action at s;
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
  The warm-start channels (helpers.learners.a2c.channels; ChannelSettings, all off by default) enter
  at marked points of the loop: ``offpolicy`` replaces y and A of the transitions acted in the warm
  start by V-trace targets and rho-weighted advantages (helpers.learners.a2c.offpolicy);
  ``disc_lambda`` > 0 adds the discriminator regulariser -lambda log D(pi) to the actor's loss, its
  gradient recomputed every disc_every updates (helpers.learners.a2c.regulariser); ``prior_beta`` > 0
  adds beta * mean_s KL(pi_warm || pi), and ``resample_patience`` > 0, with a pool of warm policies
  per run, moves the warm policy to the pool's next one when that many episodes bring the greedy walk
  no closer to G (helpers.learners.a2c.prior); ``kl_every`` > 0 records that KL (helpers.learners.a2c.uptake);
  ``distil_steps`` > 0 fits the actor to the warm policy before episode 1.
  Each network takes one SGD step with Nesterov momentum (Keras's rule:
  m <- mu m - lr g;  w <- w + mu m - lr g), after its gradient g is scaled down to L2 norm
  ``clip_norm`` when longer (only if ``clip_norm`` > 0; the dissertation has no clipping).
* Episodes end on entering H or G, or after ``max_train_steps`` steps (a truncation,
  which is bootstrapped like any other non-terminal step; V-trace's chain stops there).
* After every episode the actor's greedy (argmax) policy is rolled out from S; the run is
  solved when it enters G within ``max_eval_steps`` moves. Episodes-to-solve is the number
  of episodes done at that moment (1-based); the run stops there. A run whose weights stop
  being finite stops too (``diverged``). A run not solved is censored at ``n_episodes``.
* Diagnostics (they change nothing): during the first ``warm_start`` episodes (in every run,
  warm-started or not) the kernel sums, by where each replayed action came from (random,
  warm-start policy, actor), the size of its advantage-weighted push on the actor, and the
  norm of the actor's gradient per update (see DIAGNOSTICS).

Why it is fast. The inputs are one-hot, so a batch of 30 transitions holds few distinct
states (about 3 on average, often 1: an agent pushing into a wall); each network runs once
per distinct state and the per-sample gradient terms are summed per state, which is the same
gradient. Values that decay geometrically (the momentum of a weight without gradient, the
critic's output bias fitting V = 0 at states whose ReLU units are all off) would sit in the
subnormal range for good, where x86 arithmetic is 10-100x slower (2x over a whole run here);
the kernel sets such weights, velocities and action probabilities to zero, explicitly, below a
threshold (``flush_subnormals``, see FLUSH_MARGIN). :func:`train_a2c` deals the runs, in chunks, to
Dask workers (:mod:`helpers.parallel`); a run depends only on its own seed, so results do not depend
on the chunking or on the number of workers. The per-step Keras learner the kernel is tested against lives in
``tests/a2c_reference.py``.

Modules: this one holds the settings (:class:`LearnerSettings`, the A2C's, and :class:`A2CSettings`,
which adds the channels' :class:`helpers.learners.a2c.channels.ChannelSettings`), the weights'
initialisation and layout conversions, and :func:`train_a2c`; the compiled loop is in
:mod:`helpers.learners.a2c.kernel`, the A2C update written out in numpy in
:mod:`helpers.learners.a2c.numpy_update`.
"""

import math
import time
from collections.abc import Iterable
from contextlib import closing
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike

from helpers.env.frozenlake import TaskTables
from helpers.env.world import DEFAULT, World
from helpers.learners.a2c import channels
from helpers.learners.a2c.channels import ChannelSettings
from helpers.learners.a2c.kernel import Plan, Task, train_runs
from helpers.learners.a2c.nets import A, FLUSH_MARGIN, Hyper, layout, learner_keys, n_states_of, shapes
from helpers.learners.a2c.prior import distil
from helpers.seeds import stream


@dataclass(frozen=True)
class LearnerSettings:
    """The dissertation's A2C settings (section 4.2.3); the recipe is in the module docstring.

    The step caps ``max_train_steps`` and ``max_eval_steps`` are declared for the 8x8 world. A run
    on tasks of another world (:class:`helpers.env.world.World`, side isqrt(S) of the task tables'
    S states: :func:`world_of`) uses them scaled by its number of states, World.cap (rounded up:
    16x16 gives 400 and 160), so that an episode or a walk may visit the same share of the map's
    cells; in the 8x8 world the caps are the fields' values. :meth:`plan` and :meth:`eval_steps`
    apply the scaling; the fields never change.
    """

    n_episodes: int = 1000
    """episodes per run at most; an unsolved run is censored here"""
    warm_start: int = 200
    """episodes during which a warm-start policy acts on the non-random share of steps"""
    gamma: float = 0.975
    """discount factor"""
    lr: float = 0.1
    """SGD learning rate of both networks"""
    momentum: float = 0.9
    """SGD momentum of both networks (0: plain SGD)"""
    nesterov: bool = True
    """Nesterov momentum, Keras's rule (False: classical momentum)"""
    buffer_size: int = 40
    """replay memory: the last transitions kept, across episodes"""
    batch_size: int = 30
    """transitions per update, drawn without replacement from the replay memory"""
    eps_start: float = 0.5
    """exploration rate of episode 0; it falls by 1 / n_episodes per episode, floored at 0"""
    max_train_steps: int = 100
    """steps of a training episode before it is truncated, in the 8x8 world (elsewhere scaled: see above)"""
    max_eval_steps: int = 40
    """moves of the greedy rollout that tests for a solve after every episode, in the 8x8 world
    (elsewhere scaled: see above)"""
    greedy: str = "argmax"
    """the actor's action on the non-random share: "argmax" of the logits or "sample" from pi"""
    dtype: str = "float32"
    """floating-point type of the weights and of the arithmetic: "float32" or "float64\""""
    flush_subnormals: bool = True
    """set weights, velocities and action probabilities below 2**FLUSH_MARGIN times the smallest
    normal number to zero, so that no value lingers in the slow subnormal range (module docstring)"""
    clip_norm: float = 0.0
    """largest L2 norm of each network's gradient in an update: a longer gradient is scaled down
    to it before the SGD step (0: no clipping)"""

    def __post_init__(self):
        name = type(self).__name__
        for key in ("n_episodes", "buffer_size", "batch_size", "max_train_steps", "max_eval_steps"):
            if getattr(self, key) < 1:
                raise ValueError(f"{name}.{key} must be at least 1, not {getattr(self, key)!r}")
        if self.warm_start < 0:
            raise ValueError(f"{name}.warm_start must be 0 or more, not {self.warm_start!r}")
        if self.batch_size > self.buffer_size:
            raise ValueError(
                f"{name}.batch_size ({self.batch_size}) cannot exceed buffer_size "
                f"({self.buffer_size}): the batch is drawn without replacement"
            )
        if self.greedy not in ("argmax", "sample"):
            raise ValueError(f"{name}.greedy must be 'argmax' or 'sample', not {self.greedy!r}")
        if not self.clip_norm >= 0:
            raise ValueError(f"{name}.clip_norm must be 0 (no clipping) or positive, not {self.clip_norm!r}")
        if self.dtype not in ("float32", "float64"):
            raise ValueError(f"{name}.dtype must be 'float32' or 'float64', not {self.dtype!r}")

    @property
    def n_draws(self) -> int:
        """Uniforms per learner per step: explore coin, random action, policy draw, replay keys."""
        return 3 + self.buffer_size

    def epsilon(self, episode: int | np.ndarray) -> np.ndarray:
        """eps of the 0-based ``episode`` (or array of them): eps_start - episode / n_episodes, floored at 0."""
        return np.maximum(self.eps_start - np.asarray(episode) / self.n_episodes, 0.0)

    def hyper(self) -> Hyper:
        """The A2C's float constants for the kernels, each a scalar of the weights' dtype."""
        tiny = np.finfo(self.dtype).tiny * 2.0**FLUSH_MARGIN if self.flush_subnormals else 0.0
        return Hyper(*np.array([self.gamma, self.lr, self.momentum, self.batch_size, tiny, self.clip_norm], self.dtype))

    def eval_steps(self, world: World = DEFAULT) -> int:
        """Moves of the greedy solve check in ``world``: max_eval_steps scaled by World.cap."""
        return world.cap(self.max_eval_steps)

    def plan(self, world: World = DEFAULT) -> Plan:
        """The run's counts and switches for the kernels, the step caps scaled to ``world``."""
        return Plan(
            self.n_episodes,
            self.warm_start,
            float(self.eps_start),
            self.buffer_size,
            self.batch_size,
            world.cap(self.max_train_steps),
            self.eval_steps(world),
            self.greedy == "sample",
            self.nesterov,
        )


@dataclass(frozen=True)
class A2CSettings(ChannelSettings, LearnerSettings):
    """A learner's settings in one record: the A2C's (:class:`LearnerSettings`, section 4.2.3), then
    the warm-start channels' (:class:`helpers.learners.a2c.channels.ChannelSettings`, all off by
    default), so that a caller sets either by name, e.g. ``replace(settings, prior_beta=0.3)``."""

    def __post_init__(self):
        LearnerSettings.__post_init__(self)
        ChannelSettings.__post_init__(self)
        if self.offpolicy and self.warm_start == 0:
            raise ValueError("A2CSettings.offpolicy corrects the warm-start episodes: it needs warm_start > 0")


# ----------------------------------------------------------------------------- weights
def lecun_uniform(rng: np.random.Generator, fan_in: int, shape: tuple[int, ...]) -> np.ndarray:
    """Keras's LeCun-uniform draw: U(-sqrt(3 / fan_in), sqrt(3 / fan_in))."""
    limit = np.sqrt(3.0 / fan_in)
    return rng.uniform(-limit, limit, size=shape)


def init_nets(seeds: Iterable[int], dtype: str = "float32", n_states: int = DEFAULT.n_states) -> dict[str, np.ndarray]:
    """Fresh weights, one learner per seed: a dict of (L, ...) arrays in Keras layout
    (kernels (in, out)), LeCun-uniform kernels and zero biases.

    Args:
        seeds: the L runs' seeds.
        dtype: "float32" or "float64".
        n_states: the world's number of states (the networks' input width).

    Returns:
        The weights by name (:func:`helpers.learners.a2c.nets.shapes`' keys), each (L, ...).
    """
    per_run = []
    for seed in seeds:
        rng = np.random.default_rng(stream(int(seed), "A2C initial weights"))
        per_run.append(
            {
                k: (lecun_uniform(rng, shape[0], shape) if len(shape) == 2 else np.zeros(shape)).astype(dtype)
                for k, shape in shapes(n_states).items()
            }
        )
    return {k: np.stack([w[k] for w in per_run]) for k in shapes(n_states)}


def pack(nets: dict[str, np.ndarray]) -> np.ndarray:
    """(L, n_params) flat weight vectors of a dict of (L, ...) weights (:func:`helpers.learners.a2c.nets.layout`).

    Args:
        nets: the weights by name, as :func:`init_nets` returns them.

    Returns:
        The flat vectors (L, n_params).
    """
    return np.concatenate([nets[k].reshape(len(nets[k]), -1) for k in shapes(nets["w1"].shape[1])], axis=1)


def unpack(flat: np.ndarray) -> dict[str, np.ndarray]:
    """The dict of (L, ...) weights of (L, n_params) flat vectors (their length fixes the world's states).

    Args:
        flat: flat vectors (L, n_params), or one (n_params,).

    Returns:
        The weights by name, each (L, ...).
    """
    flat = np.atleast_2d(flat)
    n_states = n_states_of(flat.shape[1])
    at = layout(n_states)._asdict()
    return {k: flat[:, at[k] : at[k] + math.prod(s)].reshape((len(flat),) + s) for k, s in shapes(n_states).items()}


def world_of(tables: TaskTables) -> World:
    """The world of task tables whose next_state is (N, S, 4): side isqrt(S), the first task's holes
    (the learner reads only its number of states, for the step caps)."""
    shape = tables.next_state.shape
    size = math.isqrt(shape[1]) if len(shape) == 3 else 0
    if len(shape) != 3 or shape[2] != A or size * size != shape[1]:
        raise ValueError(f"task tables' next_state has shape {shape}: expected (N, S, {A}) with S = side * side")
    return World(size, int((tables.terminal[:1] & ~tables.goal[:1]).sum()))


# ----------------------------------------------------------------------------- runs
@dataclass
class A2CResult:
    """Per run: episodes to solve (censored at n_episodes, also for runs that diverged), the
    episode after which it stopped (solved, diverged or cap), whether it solved, env steps taken,
    training episodes that entered G, whether its weights stopped being finite, and when it
    stopped: states whose actor has no live first-layer unit, its actor's greedy policy and its
    critic's values; ``diagnostics`` (runs, len(DIAGNOSTICS)): the sums recorded during the
    warm-start episodes (see DIAGNOSTICS). With ``distil_steps`` > 0, per run: the distillation's
    fit (share of the states where the actor's argmax is the warm policy's action; NaN for a run
    without warm policy) and its compute time in seconds (each run took ``distil_steps`` updates).
    ``kl`` (runs, records): with ``kl_every`` > 0, mean_s KL(pi_warm || pi_theta) before episodes
    0, kl_every, 2 kl_every, ... (NaN once the run has stopped). ``kl_end``: that KL when the run stopped,
    toward the warm policy then in use (NaN without one); ``moves``: how often the run's warm policy moved
    to the next of its pool (``resample_patience``)."""

    episodes: np.ndarray
    stopped_at: np.ndarray
    solved: np.ndarray
    env_steps: np.ndarray
    wins: np.ndarray
    diverged: np.ndarray
    dead_states: np.ndarray
    policy: np.ndarray = field(repr=False)
    values: np.ndarray = field(repr=False)
    diagnostics: np.ndarray = field(repr=False)
    distil_fit: np.ndarray = field(default=None, repr=False)
    distil_seconds: np.ndarray = field(default=None, repr=False)
    kl: np.ndarray = field(default=None, repr=False)
    moves: np.ndarray = field(default=None, repr=False)
    kl_end: np.ndarray = field(default=None, repr=False)


def collect_results(outputs: list, settings: A2CSettings) -> A2CResult:
    """One A2CResult from the outputs of :func:`train_runs` on consecutive chunks of runs, in order."""
    (
        stopped_at,
        solved,
        diverged,
        env_steps,
        wins,
        dead,
        policy,
        values,
        diagnostics,
        kl,
        moves,
        kl_end,
        fit,
        seconds,
    ) = (np.concatenate(x) for x in zip(*outputs))
    # a diverged run never solves: it is censored at the cap like any other unsolved run
    episodes = np.where(solved, stopped_at, settings.n_episodes)
    return A2CResult(
        episodes,
        stopped_at,
        solved,
        env_steps,
        wins,
        diverged,
        dead,
        policy,
        values,
        diagnostics,
        fit,
        seconds,
        kl,
        moves,
        kl_end,
    )


def _distil(params, warm, settings):
    """(fit, seconds) per run after distilling each run's (first) warm policy into its actor (in place)."""
    fit, seconds = np.full(len(params), np.nan), np.zeros(len(params))
    for i in range(len(params) if settings.distil_steps > 0 else 0):
        if warm[i, 0, 0] >= 0:
            t0 = time.perf_counter()
            fit[i] = distil(params[i], warm[i, 0], settings.distil_steps, settings.distil_lr)
            seconds[i] = time.perf_counter() - t0
    return fit, seconds


def _train_chunk(job):
    """One unit of work: the runs of one chunk (arrays only, so that it pickles cheaply); ``warm`` is
    (runs, k, S), each run's pool of warm policies."""
    tables, params, keys, warm, settings, discriminator = job
    world, expected = world_of(tables), layout(tables.next_state.shape[1]).n_params
    if params.shape[1:] != (expected,) or warm.shape[2:] != (world.n_states,):
        raise ValueError(
            f"weights {params.shape} and warm policies {warm.shape} do not fit tasks of {world.n_states} states: "
            f"expected (runs, {expected}) and (runs, k, {world.n_states})"
        )
    cfg = channels.records(settings, warm, discriminator)
    task = Task(tables.next_state, tables.reward.astype(settings.dtype), tables.terminal, tables.goal, tables.start)
    with np.errstate(over="ignore", invalid="ignore"):
        distilled = _distil(params, warm, settings)
        outcomes = train_runs(
            params, task, keys, np.ascontiguousarray(warm[:, 0]), settings.hyper(), settings.plan(world), cfg
        )
    kl = np.full((len(params), 0), np.nan) if cfg.uptake is None else cfg.uptake.kl
    return outcomes[:9] + (kl,) + outcomes[9:] + distilled


def _chunk_outcomes(jobs, workers, client):
    """(chunk index, outcomes) as the chunks finish: here, one after another, when there is no
    ``client`` and one worker (or one chunk); else as units on Dask workers (helpers.parallel)."""
    if client is None and (workers <= 1 or len(jobs) < 2):
        for i, job in enumerate(jobs):
            yield i, _train_chunk(job)
        return
    from helpers.parallel import map_units

    tables, params, keys, warm, settings, (disc_w, disc_sizes, disc_bias) = jobs[0]
    _train_chunk(
        (
            tables.subset([0]),
            params[:1].copy(),
            keys[:1],
            warm[:1],
            replace(settings, n_episodes=1),
            (disc_w, disc_sizes, disc_bias[:1]),
        )
    )
    # ^ compiles the kernels (or loads them from the cache) once, here, before local workers need them
    yield from map_units(_train_chunk, jobs, client, n_workers=workers, name="a2c-chunk")


def _discriminator_inputs(discriminator, settings, n):
    """(weights, sizes, biases (n, width)) for the kernels; empty arrays without a discriminator."""
    if discriminator is None:
        if settings.disc_lambda > 0:
            raise ValueError("A2CSettings.disc_lambda > 0 needs train_a2c(..., discriminator=(weights, sizes, biases))")
        return np.zeros(0), np.zeros(1, np.int64), np.zeros((n, 0))
    w, sizes, bias = discriminator
    bias = np.asarray(bias, np.float64)
    return (
        np.asarray(w, np.float64),
        np.asarray(sizes, np.int64),
        np.broadcast_to(np.atleast_2d(bias), (n, bias.shape[-1])),
    )


def train_a2c(
    tables: TaskTables,
    seeds: ArrayLike,
    settings: A2CSettings = A2CSettings(),
    warm_policies: ArrayLike | None = None,
    progress=None,
    workers: int = 1,
    chunk_size: int = 16,
    client=None,
    discriminator: tuple | None = None,
) -> A2CResult:
    """Train one A2C learner per row of ``tables`` (task i with run seed ``seeds[i]``).

    warm_policies: optional (N, S) int actions followed during warm start (and the target of the
    other channels), S the tables' states; rows of -1 (or None for all) mean a standard run. (N, k, S): a pool of k
    warm policies per run, the first used first, the others reached by ``resample_patience``.
    progress: optional tqdm-like bar, advanced by
    ``n_episodes`` for each finished run (the episodes it played and those it skipped by
    stopping early), so its total is N * n_episodes. The runs go in chunks of ``chunk_size``,
    each chunk one unit of :func:`helpers.parallel.map_units`: on ``client`` (a Dask Client, e.g.
    from :func:`helpers.parallel.connect`) if given, else on this process's local cluster of
    ``workers`` processes (:func:`helpers.parallel.shared_client`: started on first use, reused by
    later calls; ``workers=1``: in this process, no cluster). A run depends only on its own seed,
    so the results are the same for any ``workers``, ``client`` or ``chunk_size``. Pending chunks
    are cancelled when the call ends, also when it is interrupted.
    discriminator: for ``settings.disc_lambda`` > 0, (weights, sizes, first-layer biases (N, width)
    or (width,)) of :func:`helpers.learners.a2c.regulariser.learner_inputs` (one bias row per run: its
    task folded in).

    Args:
        tables: the N tasks' dynamics.
        seeds: the N runs' seeds.
        settings: the learner's settings.
        warm_policies, progress, workers, chunk_size, client, discriminator: as described above.

    Returns:
        The outcomes of every run, in the order of ``tables``.
    """
    n, seeds, n_states = tables.n_tasks, np.asarray(seeds), world_of(tables).n_states
    if len(seeds) != n:
        raise ValueError(f"{len(seeds)} seeds for {n} tasks")
    warm = (
        np.full((n, 1, n_states), -1, dtype=np.int64) if warm_policies is None else np.asarray(warm_policies, np.int64)
    )
    if warm.ndim not in (2, 3) or warm.shape[0] != n or warm.shape[-1] != n_states:
        raise ValueError(f"warm_policies has shape {warm.shape}, expected ({n}, {n_states}) or ({n}, k, {n_states})")
    if warm.ndim == 2:
        warm = warm[:, None, :]
    warm = np.ascontiguousarray(warm)
    params, keys = pack(init_nets(seeds, settings.dtype, n_states)), learner_keys(seeds)
    disc_w, disc_sizes, disc_bias = _discriminator_inputs(discriminator, settings, n)
    chunks = [np.arange(i, min(i + chunk_size, n)) for i in range(0, n, chunk_size)]
    jobs = [
        (tables.subset(c), params[c], keys[c], warm[c], settings, (disc_w, disc_sizes, disc_bias[c])) for c in chunks
    ]
    out = [None] * len(chunks)
    with closing(_chunk_outcomes(jobs, workers, client)) as outcomes:
        for i, res in outcomes:
            out[i] = res
            if progress is not None:
                progress.update(len(chunks[i]) * settings.n_episodes)
    return collect_results(out, settings)
