"""The compiled A2C learner (numba): one learner's whole run on one task, as plain loops.

The recipe is in the docstring of :mod:`helpers.learners.a2c.train` (settings, weights and the
batched :func:`helpers.learners.a2c.train.train_a2c` live there); the networks' passes, the
gradient and the SGD step are in :mod:`helpers.learners.a2c.nets`, the discriminator prior in
:mod:`helpers.learners.a2c.regulariser`, the other warm-start channels (off-policy correction,
KL prior, distillation) in :mod:`helpers.learners.a2c.channels`. This module holds the greedy solve check, the replay
draw and :func:`train_run` / :func:`train_runs`.
"""

import numpy as np

from helpers.jit import njit
from helpers.learners.a2c.channels import (
    behaviour_probability,
    prior_gradient,
    vtrace_gradient,
    vtrace_workspace,
    warm_kl,
)
from helpers.learners.a2c.nets import (
    A,
    ACTOR_GRAD,
    B1,
    BETA,
    CLIP,
    DIAGNOSTICS,
    DISC,
    H1,
    H2,
    HC,
    N_STATES,
    N_UPDATES,
    V1,
    W1,
    a2c_gradient,
    actor_forward,
    argmax,
    choose_action,
    clip_gradient,
    critic_forward,
    norm,
    record_pushes,
    sgd_step,
    uniform,
    workspace,
)
from helpers.learners.a2c.regulariser import DISC_LEAK, regulariser_gradient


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
    dt = p.dtype
    h1, h2, logits = np.empty(H1, dt), np.empty(H2, dt), np.empty(A, dt)
    seen = np.zeros(N_STATES, np.bool_)
    s = start
    for _ in range(max_steps):
        seen[s] = True
        actor_forward(p, s, h1, h2, logits)
        s = next_state[s, argmax(logits)]
        if terminal[s] or seen[s]:
            break
    return goal[s]


@njit(cache=True)
def goal_distances(next_state: np.ndarray, terminal: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """(64,) fewest moves from each state to G (0 at G; N_STATES at holes and at states cut off from G).

    Args:
        next_state, terminal, goal: the task's dynamics.

    Returns:
        The int64 distances (64,).
    """
    dist = np.full(N_STATES, N_STATES, np.int64)
    for s in range(N_STATES):
        if goal[s]:
            dist[s] = 0
    for _ in range(N_STATES):
        changed = False
        for s in range(N_STATES):
            if not terminal[s]:
                for a in range(A):
                    d = dist[next_state[s, a]] + 1
                    if d < dist[s]:
                        dist[s], changed = d, True
        if not changed:
            break
    return dist


@njit(cache=True)
def greedy_closest(
    p: np.ndarray, start: int, next_state: np.ndarray, terminal: np.ndarray, dist: np.ndarray, max_steps: int
) -> int:
    """The smallest goal distance ``dist`` of the states that the greedy walk of
    :func:`greedy_reaches_goal` visits (0: it reaches G).

    Args:
        p, start, next_state, terminal, max_steps: as for :func:`greedy_reaches_goal`.
        dist: :func:`goal_distances` of the task.

    Returns:
        The smallest distance on the walk.
    """
    dt = p.dtype
    h1, h2, logits = np.empty(H1, dt), np.empty(H2, dt), np.empty(A, dt)
    seen = np.zeros(N_STATES, np.bool_)
    s, closest = start, dist[start]
    for _ in range(max_steps):
        seen[s] = True
        actor_forward(p, s, h1, h2, logits)
        s = next_state[s, argmax(logits)]
        closest = min(closest, dist[s])
        if terminal[s] or seen[s]:
            break
    return closest


@njit(cache=True)
def greedy_policy(p: np.ndarray) -> np.ndarray:
    """(64,) argmax actions of the actor at every state.

    Args:
        p: the learner's flat weights.

    Returns:
        The int64 actions (64,).
    """
    dt = p.dtype
    h1, h2, logits = np.empty(H1, dt), np.empty(H2, dt), np.empty(A, dt)
    policy = np.empty(N_STATES, np.int64)
    for s in range(N_STATES):
        actor_forward(p, s, h1, h2, logits)
        policy[s] = argmax(logits)
    return policy


@njit(cache=True)
def state_values(p: np.ndarray) -> np.ndarray:
    """(64,) critic values of every state.

    Args:
        p: the learner's flat weights.

    Returns:
        The float64 values (64,).
    """
    hc, values = np.empty(HC, p.dtype), np.empty(N_STATES)
    for s in range(N_STATES):
        values[s] = critic_forward(p, s, hc)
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
    count = 0
    for s in range(N_STATES):
        dead = True
        for k in range(H1):
            dead &= p[W1 + s * H1 + k] + p[B1 + k] <= 0
        count += dead
    return count


@njit(cache=True)
def _all_finite(p):
    for x in p:
        if not np.isfinite(x):
            return False
    return True


@njit(cache=True)
def replay_batch(keys: np.ndarray, out: np.ndarray) -> None:
    """out <- the len(out) buffer slots with the smallest keys, in slot order: a uniform draw
    without replacement (a slot is drawn when fewer than len(out) keys are below its own).

    Args:
        keys: one uniform per buffer slot.
        out: the drawn slots, overwritten.
    """
    n = 0
    for i in range(len(keys)):
        rank = 0
        for j in range(len(keys)):
            rank += keys[j] < keys[i]
        if rank < len(out):
            out[n] = i
            n += 1


@njit(cache=True)
def train_run(
    p: np.ndarray,
    next_state: np.ndarray,
    reward: np.ndarray,
    terminal: np.ndarray,
    goal: np.ndarray,
    start: int,
    key: np.uint64,
    warm: np.ndarray,
    hp: np.ndarray,
    n_episodes: int,
    warm_start: int,
    eps_start: float,
    buffer_size: int,
    batch_size: int,
    max_train_steps: int,
    max_eval_steps: int,
    sample: bool,
    nesterov: bool,
    disc_w: np.ndarray,
    disc_sizes: np.ndarray,
    disc_bias: np.ndarray,
    disc_every: int,
    offpolicy: bool = False,
    prior_episodes: int = 0,
    prior_every: int = 1,
    kl_every: int = 0,
    kl: np.ndarray | None = None,
    pool: np.ndarray | None = None,
    patience: int = 0,
) -> tuple:
    """One learner's whole run on one task, from the weights ``p`` (updated in place).

    Returns (episodes done, solved, diverged, env steps, training episodes that entered G,
    diagnostics (see DIAGNOSTICS), moves of the warm policy); see the module docstring for the recipe.
    With ``kl`` (an array) and ``kl_every`` > 0 (and a warm policy), kl[e // kl_every] <- channels.warm_kl
    before every episode e with e % kl_every == 0 (it reads the weights only; entries after the run stops
    are left).

    Resampling (``pool``, (k, 64) warm policies with pool[0] = ``warm``, and ``patience`` > 0): after
    every episode the greedy walk's progress is the smallest goal distance it reaches
    (:func:`greedy_closest`); when ``patience`` episodes in a row bring no walk closer to G than the
    best since the warm policy last moved, the warm policy moves to the pool's next row (cyclically):
    behaviour, prior and KL record follow it, the prior's gradient is recomputed at the next update
    and its decay (``prior_episodes``) starts again from that episode. Every episode counts.

    Args:
        p: the learner's flat weights, updated in place.
        next_state, reward, terminal, goal, start: the task's dynamics.
        key: the run's stream key (:func:`helpers.learners.a2c.nets.learner_keys`).
        warm: the warm policy's action at each state (64,); -1 at state 0 for a standard run.
        hp: the kernels' float constants (:meth:`helpers.learners.a2c.train.A2CSettings.hyper`).
        n_episodes, warm_start, eps_start, buffer_size, batch_size, max_train_steps, max_eval_steps,
            disc_every, offpolicy, prior_episodes, prior_every, kl_every: the
            :class:`helpers.learners.a2c.train.A2CSettings` fields of these names.
        sample, nesterov, patience: A2CSettings' greedy == "sample", nesterov and resample_patience.
        disc_w, disc_sizes, disc_bias: the discriminator's export (this run's bias row; empty for none).
        kl: the KL record, written in place, or None.
        pool: the run's warm policies (k, 64), or None.

    Returns:
        The tuple listed above.
    """
    dt = p.dtype
    m, g = np.zeros_like(p), np.empty_like(p)
    h1, h2, logits = np.empty(H1, dt), np.empty(H2, dt), np.empty(A, dt)
    buf_s, buf_a, buf_s2 = (
        np.zeros(buffer_size, np.int64),
        np.zeros(buffer_size, np.int64),
        np.zeros(buffer_size, np.int64),
    )
    buf_source, diagnostics = np.zeros(buffer_size, np.int64), np.zeros(len(DIAGNOSTICS))
    buf_r, buf_cont = np.zeros(buffer_size, dt), np.zeros(buffer_size, dt)
    keys, batch, work = np.empty(buffer_size), np.empty(batch_size, np.int64), workspace(p, batch_size)
    n_draws = 3 + buffer_size
    counter, n_stored, env_steps, wins = np.uint64(0), 0, 0, 0
    g_disc, n_updates = np.zeros_like(p), 0  # the discriminator regulariser's gradient (hp[DISC] > 0)
    buf_mu, buf_link, vwork = np.zeros(buffer_size), np.zeros(buffer_size, np.bool_), vtrace_workspace(buffer_size)
    g_prior, n_prior, has_warm = np.zeros_like(p), 0, warm[0] >= 0  # the KL prior's gradient (hp[BETA] > 0)
    moves, moved_at, best, stale, closest = 0, 0, N_STATES + 1, 0, N_STATES  # resampling: pool row moves % k
    resample = pool is not None and patience > 0 and has_warm
    dist = goal_distances(next_state, terminal, goal) if resample else np.zeros(0, np.int64)
    for episode in range(n_episodes):
        eps = max(eps_start - episode / n_episodes, 0.0)
        beta = np.float64(hp[BETA]) if has_warm else 0.0  # beta, or beta decaying to 0 over prior_episodes
        if prior_episodes > 0:
            beta *= max(1.0 - (episode - moved_at) / prior_episodes, 0.0)
        if kl is not None:
            if kl_every > 0 and has_warm and episode % kl_every == 0:
                kl[episode // kl_every] = warm_kl(p, warm)
        s = start
        for step in range(max_train_steps):
            u0, u1, u2 = (
                uniform(key, counter, n_draws, 0),
                uniform(key, counter, n_draws, 1),
                uniform(key, counter, n_draws, 2),
            )
            warm_action = warm[s] if episode < warm_start else -1
            a, source = choose_action(p, s, u0, u1, u2, eps, warm_action, sample, h1, h2, logits)
            s2 = next_state[s, a]
            slot = n_stored % buffer_size
            buf_s[slot], buf_a[slot], buf_r[slot], buf_s2[slot] = s, a, reward[s, a], s2
            buf_source[slot] = source
            buf_cont[slot] = 0.0 if terminal[s2] else 1.0
            if offpolicy:  # mu of a warm-start step; 0: on-policy
                buf_mu[slot] = behaviour_probability(a, warm_action, eps) if warm_action >= 0 else 0.0
                buf_link[slot] = not terminal[s2] and step < max_train_steps - 1
            n_stored += 1
            if n_stored >= buffer_size:
                for i in range(buffer_size):
                    keys[i] = uniform(key, counter, n_draws, 3 + i)
                replay_batch(keys, batch)
                if offpolicy:
                    vtrace_gradient(
                        p, buf_s, buf_a, buf_r, buf_s2, buf_cont, buf_link, buf_mu, slot, batch, hp, g, work, vwork
                    )
                else:
                    a2c_gradient(p, buf_s, buf_a, buf_r, buf_s2, buf_cont, batch, hp, g, work)
                if hp[DISC] > 0:
                    if n_updates % disc_every == 0:
                        regulariser_gradient(p, disc_w, disc_sizes, disc_bias, DISC_LEAK, hp[DISC], g_disc)
                    g += g_disc
                if beta > 0:
                    if n_prior % prior_every == 0:
                        prior_gradient(p, warm, beta, g_prior)
                    n_prior += 1
                    g += g_prior
                n_updates += 1
                if episode < warm_start:
                    record_pushes(buf_a, buf_source, batch, work, diagnostics)
                    diagnostics[ACTOR_GRAD] += norm(g, 0, V1)
                    diagnostics[N_UPDATES] += 1
                if hp[CLIP] > 0:
                    clip_gradient(g, hp[CLIP])
                sgd_step(p, m, g, hp, nesterov)
            counter += np.uint64(1)
            env_steps += 1
            s = s2
            if terminal[s2]:
                wins += goal[s2]
                break
        if resample:  # one walk gives the solve check (distance 0: it entered G) and the progress
            closest = greedy_closest(p, start, next_state, terminal, dist, max_eval_steps)
            solved = closest == 0
        else:
            solved = greedy_reaches_goal(p, start, next_state, terminal, goal, max_eval_steps)
        diverged = not _all_finite(p)
        if solved or diverged:
            return episode + 1, solved and not diverged, diverged, env_steps, wins, diagnostics, moves
        if pool is not None:  # (pruned by numba when there is no pool)
            if resample:
                best, stale = (closest, 0) if closest < best else (best, stale + 1)
                if stale >= patience:  # no progress for `patience` episodes: the pool's next sample
                    moves += 1
                    warm = pool[moves % len(pool)]
                    moved_at, best, stale, n_prior = episode + 1, N_STATES + 1, 0, 0
    return n_episodes, False, False, env_steps, wins, diagnostics, moves


@njit(cache=True)
def train_runs(
    params: np.ndarray,
    next_state: np.ndarray,
    reward: np.ndarray,
    terminal: np.ndarray,
    goal: np.ndarray,
    start: np.ndarray,
    keys: np.ndarray,
    warm: np.ndarray,
    hp: np.ndarray,
    n_episodes: int,
    warm_start: int,
    eps_start: float,
    buffer_size: int,
    batch_size: int,
    max_train_steps: int,
    max_eval_steps: int,
    sample: bool,
    nesterov: bool,
    disc_w: np.ndarray,
    disc_sizes: np.ndarray,
    disc_bias: np.ndarray,
    disc_every: int,
    offpolicy: bool,
    prior_episodes: int,
    prior_every: int,
    kl_every: int,
    pools: np.ndarray,
    patience: int,
) -> tuple:
    """:func:`train_run` for every row (run) of the inputs (``pools``: (n, k, 64), run i's pool of warm
    policies, pools[i, 0] = warm[i]); returns the per-run outcomes, then (n, records) of
    :func:`train_run`'s ``kl`` (NaN where not recorded; 0 records when kl_every = 0), the moves of
    each run's warm policy, and channels.warm_kl toward the warm policy in use when the run stopped
    (NaN without a warm policy).

    Args:
        params: the runs' flat weights (n, N_PARAMS), updated in place.
        next_state, reward, terminal, goal, start, keys, warm, disc_bias: one row per run of
            :func:`train_run`'s arguments of these names.
        pools: each run's pool of warm policies (n, k, 64).
        hp, n_episodes, ..., patience: as for :func:`train_run`, shared by every run.

    Returns:
        Per run: episodes done, solved, diverged, env steps, wins, dead states, greedy policy, state
        values, diagnostics, KL record, moves and final KL.
    """
    n = len(params)
    stopped_at, env_steps, wins, dead = (
        np.zeros(n, np.int64),
        np.zeros(n, np.int64),
        np.zeros(n, np.int64),
        np.zeros(n, np.int64),
    )
    solved, diverged = np.zeros(n, np.bool_), np.zeros(n, np.bool_)
    policy, values = np.zeros((n, N_STATES), np.int64), np.zeros((n, N_STATES))
    diagnostics = np.zeros((n, len(DIAGNOSTICS)))
    kl = np.full((n, (n_episodes + kl_every - 1) // kl_every if kl_every > 0 else 0), np.nan)
    moves, kl_end = np.zeros(n, np.int64), np.full(n, np.nan)
    for i in range(n):
        stopped_at[i], solved[i], diverged[i], env_steps[i], wins[i], diagnostics[i], moves[i] = train_run(
            params[i],
            next_state[i],
            reward[i],
            terminal[i],
            goal[i],
            start[i],
            keys[i],
            warm[i],
            hp,
            n_episodes,
            warm_start,
            eps_start,
            buffer_size,
            batch_size,
            max_train_steps,
            max_eval_steps,
            sample,
            nesterov,
            disc_w,
            disc_sizes,
            disc_bias[i],
            disc_every,
            offpolicy,
            prior_episodes,
            prior_every,
            kl_every,
            kl[i],
            pools[i],
            patience,
        )
        policy[i], values[i], dead[i] = greedy_policy(params[i]), state_values(params[i]), dead_states(params[i])
        if warm[i, 0] >= 0:
            kl_end[i] = warm_kl(params[i], pools[i, moves[i] % pools.shape[1]])
    return stopped_at, solved, diverged, env_steps, wins, dead, policy, values, diagnostics, kl, moves, kl_end
