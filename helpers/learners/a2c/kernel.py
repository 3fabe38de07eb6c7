"""The compiled A2C learner (numba): one learner's whole run on one task, as plain loops.

The recipe is in the docstring of :mod:`helpers.learners.a2c.train` (settings, weights and the
batched :func:`helpers.learners.a2c.train.train_a2c` live there); the networks' passes, the
gradient and the SGD step are in :mod:`helpers.learners.a2c.nets`, the warm-start channels and
their hooks in :mod:`helpers.learners.a2c.channels`. This module holds the greedy solve check, the
replay memory and its draw, and :func:`train_run` / :func:`train_runs`.
"""

from collections import namedtuple

import numpy as np

from helpers.jit import njit
from helpers.learners.a2c import channels
from helpers.learners.a2c.channels import Channels
from helpers.learners.a2c.nets import (
    A,
    DIAGNOSTICS,
    H1,
    H2,
    HC,
    Hyper,
    a2c_gradient,
    actor_forward,
    argmax,
    blocks,
    choose_action,
    clip_gradient,
    critic_forward,
    layout_of,
    record_update,
    sgd_step,
    uniform,
    workspace,
)
from helpers.learners.a2c.prior import warm_kl

Task = namedtuple("Task", "next_state reward terminal goal start")
Task.__doc__ = """A task's dynamics (a row of :class:`helpers.env.frozenlake.TaskTables`; for
:func:`train_runs`, one row per run): next state (S, 4), reward (S, 4) in the weights' dtype,
terminal (S,), goal (S,), start state; S, the world's number of states, is read from these shapes."""
Plan = namedtuple(
    "Plan", "n_episodes warm_start eps_start buffer_size batch_size max_train_steps max_eval_steps sample nesterov"
)
Plan.__doc__ = """A run's counts and switches: the :class:`helpers.learners.a2c.train.A2CSettings` fields of these
names (the step caps scaled to the tasks' world), sample = (greedy == "sample"); built by
:meth:`helpers.learners.a2c.train.A2CSettings.plan`."""
Memory = namedtuple("Memory", "s a r s2 cont source")
Memory.__doc__ = """The replay memory, per slot: state, action, reward (weights' dtype), next state,
1 - terminated (weights' dtype) and the action's source (see nets.SOURCES)."""


@njit(cache=True)
def greedy_reaches_goal(
    p: np.ndarray, start: int, next_state: np.ndarray, terminal: np.ndarray, goal: np.ndarray, max_steps: int
) -> bool:
    """Whether the actor's greedy policy, followed from ``start``, enters a goal state within
    ``max_steps`` moves: :func:`helpers.env.policies.walk`, with the actor's argmax computed only at
    the states the walk visits (a collapsed actor walks into a wall within a few moves).

    Args:
        p: the learner's flat weights.
        start, next_state, terminal, goal: the task's dynamics (a row of
            :class:`helpers.env.frozenlake.TaskTables`).
        max_steps: moves of the walk.

    Returns:
        Whether the walk enters G.
    """
    w = blocks(p)
    dt = p.dtype
    h1, h2, logits = np.empty(H1, dt), np.empty(H2, dt), np.empty(A, dt)
    seen = np.zeros(len(terminal), np.bool_)
    s = start
    for _ in range(max_steps):
        seen[s] = True
        actor_forward(w, s, h1, h2, logits)
        s = next_state[s, argmax(logits)]
        if terminal[s] or seen[s]:
            break
    return goal[s]


@njit(cache=True)
def greedy_policy(p: np.ndarray) -> np.ndarray:
    """(S,) argmax actions of the actor at every state.

    Args:
        p: the learner's flat weights.

    Returns:
        The int64 actions (S,).
    """
    w = blocks(p)
    dt, n_states = p.dtype, layout_of(p).n_states
    h1, h2, logits = np.empty(H1, dt), np.empty(H2, dt), np.empty(A, dt)
    policy = np.empty(n_states, np.int64)
    for s in range(n_states):
        actor_forward(w, s, h1, h2, logits)
        policy[s] = argmax(logits)
    return policy


@njit(cache=True)
def state_values(p: np.ndarray) -> np.ndarray:
    """(S,) critic values of every state.

    Args:
        p: the learner's flat weights.

    Returns:
        The float64 values (S,).
    """
    w = blocks(p)
    n_states = layout_of(p).n_states
    hc, values = np.empty(HC, p.dtype), np.empty(n_states)
    for s in range(n_states):
        values[s] = critic_forward(w, s, hc)
    return values


@njit(cache=True)
def dead_states(p: np.ndarray) -> int:
    """States at which every first-layer ReLU unit of the actor is off (the actor's output there
    no longer depends on the state, and no gradient reaches its row).

    Args:
        p: the learner's flat weights.

    Returns:
        The number of such states.
    """
    o, count = layout_of(p), 0
    for s in range(o.n_states):
        dead = True
        for k in range(H1):
            dead &= p[o.w1 + s * H1 + k] + p[o.b1 + k] <= 0
        count += dead
    return count


@njit(cache=True)
def _all_finite(p):
    for x in p:
        if not np.isfinite(x):
            return False
    return True


@njit(cache=True)
def replay_batch(keys: np.ndarray, ranks: np.ndarray, out: np.ndarray) -> None:
    """out <- the len(out) buffer slots with the smallest keys, in slot order: a uniform draw
    without replacement (a slot is drawn when fewer than len(out) keys are below its own).

    Args:
        keys: one uniform per buffer slot.
        ranks: scratch, one int64 per buffer slot: the number of keys below each slot's.
        out: the drawn slots, overwritten.
    """
    ranks[:] = 0
    for j in range(len(keys)):  # every slot's rank at once, one key at a time (vectorised over the slots)
        for i in range(len(keys)):
            ranks[i] += keys[j] < keys[i]
    n = 0
    for i in range(len(keys)):
        if n < len(out):
            out[n] = i
        n += ranks[i] < len(out)


@njit(cache=True)
def step_uniforms(key: np.uint64, counter: np.uint64, n_draws: int) -> tuple[float, float, float]:
    """The action's three uniforms of step ``counter`` (explore coin, random action, policy draw)."""
    return uniform(key, counter, n_draws, 0), uniform(key, counter, n_draws, 1), uniform(key, counter, n_draws, 2)


@njit(cache=True)
def draw_batch(
    key: np.uint64, counter: np.uint64, n_draws: int, keys: np.ndarray, ranks: np.ndarray, batch: np.ndarray
) -> None:
    """batch <- the replayed slots of step ``counter``: keys <- the step's draws 3, 4, ... (one per
    buffer slot), then :func:`replay_batch` (``ranks``: its scratch)."""
    for i in range(len(keys)):
        keys[i] = uniform(key, counter, n_draws, 3 + i)
    replay_batch(keys, ranks, batch)


@njit(cache=True)
def replay_memory(p: np.ndarray, buffer_size: int) -> Memory:
    """An empty replay memory of ``buffer_size`` slots (rewards in the weights' dtype)."""
    dt = p.dtype
    return Memory(
        np.zeros(buffer_size, np.int64),
        np.zeros(buffer_size, np.int64),
        np.zeros(buffer_size, dt),
        np.zeros(buffer_size, np.int64),
        np.zeros(buffer_size, dt),
        np.zeros(buffer_size, np.int64),
    )


@njit(cache=True)
def store(memory: Memory, slot: int, s: int, a: int, r: float, s2: int, terminal: bool, source: int) -> None:
    """memory[slot] <- the transition (s, a, r, s', 1 - terminated) and the action's source."""
    memory.s[slot], memory.a[slot], memory.r[slot], memory.s2[slot] = s, a, r, s2
    memory.source[slot] = source
    memory.cont[slot] = 0.0 if terminal else 1.0


@njit(cache=True)
def train_run(
    p: np.ndarray, task: Task, key: np.uint64, warm: np.ndarray, hp: Hyper, plan: Plan, ch: Channels
) -> tuple:
    """One learner's whole run on one task, from the weights ``p`` (updated in place): the A2C of
    the module docstring of :mod:`helpers.learners.a2c.train`, with the channels' hooks
    (:mod:`helpers.learners.a2c.channels`) called at the marked points.

    Args:
        p: the learner's flat weights, updated in place.
        task: the task's dynamics.
        key: the run's stream key (:func:`helpers.learners.a2c.nets.learner_keys`).
        warm: the warm policy's action at each state (S,); -1 at state 0 for a standard run.
        hp: the A2C's float constants (:meth:`helpers.learners.a2c.train.A2CSettings.hyper`).
        plan: the run's counts and switches.
        ch: the channels' states for this run (:func:`helpers.learners.a2c.channels.start`), updated in place.

    Returns:
        Episodes done, solved, diverged, env steps, training episodes that entered G, diagnostics
        (see DIAGNOSTICS), and the warm policy in use when the run stopped.
    """
    m, g = np.zeros_like(p), np.empty_like(p)
    memory, work = replay_memory(p, plan.buffer_size), workspace(p, plan.batch_size)
    h1, h2, logits, draw = np.empty(H1, p.dtype), np.empty(H2, p.dtype), np.empty(A, p.dtype), np.empty((2, A))
    keys, ranks, batch = (
        np.empty(plan.buffer_size),
        np.empty(plan.buffer_size, np.int64),
        np.empty(plan.batch_size, np.int64),
    )
    diagnostics, n_draws = np.zeros(len(DIAGNOSTICS)), 3 + plan.buffer_size
    counter, n_stored, env_steps, wins = np.uint64(0), 0, 0, 0
    for episode in range(plan.n_episodes):
        eps = max(plan.eps_start - episode / plan.n_episodes, 0.0)
        channels.before_episode(ch, p, warm, episode)  # channel: before the episode
        s = task.start
        for step in range(plan.max_train_steps):
            u0, u1, u2 = step_uniforms(key, counter, n_draws)  # act: eps-greedy over the warm policy or the actor
            warm_action = warm[s] if episode < plan.warm_start else -1
            a, source = choose_action(p, s, u0, u1, u2, eps, warm_action, plan.sample, h1, h2, logits, draw)
            s2, slot = task.next_state[s, a], n_stored % plan.buffer_size
            store(memory, slot, s, a, task.reward[s, a], s2, task.terminal[s2], source)  # store the transition
            goes_on = not task.terminal[s2] and step < plan.max_train_steps - 1  # (a truncation ends the episode too)
            channels.after_store(ch, slot, a, warm_action, eps, goes_on)  # channel: after the step is stored
            n_stored += 1
            if n_stored >= plan.buffer_size:
                draw_batch(key, counter, n_draws, keys, ranks, batch)  # sample the batch: distinct slots, uniformly
                if not channels.gradient(ch, p, memory, slot, batch, hp, g, work):  # channel: the gradient, else A2C's
                    a2c_gradient(p, memory.s, memory.a, memory.r, memory.s2, memory.cont, batch, hp, g, work)
                channels.after_gradient(ch, p, warm, g, memory, batch)  # channel: after the gradient
                if episode < plan.warm_start:
                    record_update(memory.a, memory.source, batch, work, g, diagnostics)
                if hp.clip > 0:
                    clip_gradient(g, hp.clip)
                sgd_step(p, m, g, hp, plan.nesterov)  # step: both networks
            counter, env_steps, s = counter + np.uint64(1), env_steps + 1, s2
            if task.terminal[s2]:
                wins += task.goal[s2]
                break
        solved = greedy_reaches_goal(p, task.start, task.next_state, task.terminal, task.goal, plan.max_eval_steps)
        diverged = not _all_finite(p)
        if solved or diverged:
            return episode + 1, solved and not diverged, diverged, env_steps, wins, diagnostics, warm
        warm = channels.after_episode(ch, p, task, plan.max_eval_steps, episode, warm)  # channel: after the episode
    return plan.n_episodes, False, False, env_steps, wins, diagnostics, warm


@njit(cache=True)
def train_runs(
    params: np.ndarray, tasks: Task, keys: np.ndarray, warm: np.ndarray, hp: Hyper, plan: Plan, cfg: Channels
) -> tuple:
    """:func:`train_run` for every row (run) of the inputs, each with its channels' states
    (:func:`helpers.learners.a2c.channels.start` of the channels' settings ``cfg``); returns the
    per-run outcomes, the moves of each run's warm policy, and the KL toward the warm policy in use
    when the run stopped (:func:`helpers.learners.a2c.prior.warm_kl`; NaN without a warm policy).

    Args:
        params: the runs' flat weights (n, layout(S).n_params), updated in place.
        tasks: the runs' tasks, one row per run.
        keys, warm: one row per run of :func:`train_run`'s arguments of these names.
        hp, plan: as for :func:`train_run`, shared by every run.
        cfg: the channels' settings records (:func:`helpers.learners.a2c.channels.records`).

    Returns:
        Per run: episodes done, solved, diverged, env steps, wins, dead states, greedy policy, state
        values, diagnostics, moves and final KL.
    """
    n = len(params)
    stopped_at, env_steps, wins, dead = (
        np.zeros(n, np.int64),
        np.zeros(n, np.int64),
        np.zeros(n, np.int64),
        np.zeros(n, np.int64),
    )
    solved, diverged = np.zeros(n, np.bool_), np.zeros(n, np.bool_)
    n_states = tasks.next_state.shape[1]
    policy, values = np.zeros((n, n_states), np.int64), np.zeros((n, n_states))
    diagnostics = np.zeros((n, len(DIAGNOSTICS)))
    moves, kl_end = np.zeros(n, np.int64), np.full(n, np.nan)
    for i in range(n):
        task = Task(tasks.next_state[i], tasks.reward[i], tasks.terminal[i], tasks.goal[i], tasks.start[i])
        ch = channels.start(cfg, i, params[i], task, warm[i], plan.buffer_size)
        stopped_at[i], solved[i], diverged[i], env_steps[i], wins[i], diagnostics[i], last_warm = train_run(
            params[i], task, keys[i], warm[i], hp, plan, ch
        )
        policy[i], values[i], dead[i] = greedy_policy(params[i]), state_values(params[i]), dead_states(params[i])
        moves[i] = channels.moves(ch)
        if warm[i, 0] >= 0:
            kl_end[i] = warm_kl(params[i], last_warm)
    return stopped_at, solved, diverged, env_steps, wins, dead, policy, values, diagnostics, moves, kl_end
