"""Reward functions as vectors of 2 * states + 4 features (132 on the 8x8 map): linear regression of r
on one-hot (s | a | s').

A reward vector w holds three blocks, w = [w_s (states) | w_a (4) | w_s' (states)], and
R(s, a, s') = w_s[s] + w_a[a] + w_s'[s']. Position k of the s block is state k on
every map, so the blocks line up across tasks.

Identifiability: the design is rank-deficient (each one-hot block sums to one in every
row, so a constant can move between blocks; states or actions never seen give empty
columns), so the exact least-squares fits form an affine family. We take the one that
minimises  LAMBDA² (‖w_s‖² + ‖w_a‖²) + ‖w_s'‖²: a unique choice, which puts reward on the
arrival cell wherever the data allow (FrozenLake pays for arriving in G) and leaves
never-seen columns at 0.

Host independence: LAPACK's least squares depends on the CPU (OpenBLAS picks its kernels at run time),
so the last bits of a fit do too: up to 1.1e-14 apart between OpenBLAS's Haswell and Sandybridge
kernels on the 800 tasks of data/tasks.npz. Every fit is therefore rounded to the 1e-9 grid
(``FIT_DECIMALS``), on which those bits vanish: the fitted values are a few rationals (29 distinct
ones on the 8x8 dataset), none of them nearer than 1.4e-11 to a rounding boundary.
"""

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import scipy.linalg
from threadpoolctl import threadpool_limits

from helpers.env.frozenlake import N_ACTIONS, N_STATES

LAMBDA = 1000.0  # weight of the s and a blocks in the norm that picks one fit
FIT_DECIMALS = 9  # a fitted reward vector is rounded to this many decimals (see above)


def n_features(n_states):
    """Length of a reward vector on maps of ``n_states`` states."""
    return 2 * n_states + N_ACTIONS


def blocks(n_states):
    """The slices (s, a, s') of a reward vector on maps of ``n_states`` states."""
    return slice(0, n_states), slice(n_states, n_states + N_ACTIONS), slice(n_states + N_ACTIONS, n_features(n_states))


def states_of(w):
    """The number of states of the maps a reward vector (..., features) is for."""
    return (np.shape(w)[-1] - N_ACTIONS) // 2


S_BLOCK, A_BLOCK, NEXT_BLOCK = blocks(N_STATES)  # on the 8x8 map
N_FEATURES = n_features(N_STATES)  # 132


def features(s, a, s2, n_states=N_STATES):
    """One-hot rows (n, 2 * n_states + 4) for transitions (s, a, s')."""
    s, a, s2 = (np.atleast_1d(x) for x in (s, a, s2))
    x = np.zeros((len(s), n_features(n_states)))
    rows = np.arange(len(s))
    x[rows, s] = 1.0
    x[rows, n_states + a] = 1.0
    x[rows, n_states + N_ACTIONS + s2] = 1.0
    return x


def observed_transitions(visited, next_state, reward):
    """The distinct (s, a, s', r) tuples of one deterministic task, from its visited (s, a) mask."""
    s, a = np.nonzero(visited)
    return s, a, next_state[s, a], reward[s, a]


def fit_reward(s, a, s2, r, n_states=N_STATES, decimals=FIT_DECIMALS):
    """The exact-as-possible least-squares reward vector (2 * n_states + 4,) of minimum weighted norm,
    rounded to ``decimals`` decimals (-0.0 made 0.0; None: LAPACK's own bits, which depend on the CPU)."""
    x = features(s, a, s2, n_states)
    weight = np.ones(n_features(n_states))
    s_block, a_block, _ = blocks(n_states)
    weight[s_block] = weight[a_block] = LAMBDA
    x, r = x / weight, np.asarray(r, dtype=np.float64)
    try:
        v, *_ = np.linalg.lstsq(x, r, rcond=None)  # SVD-based (gelsd), the fastest
    except np.linalg.LinAlgError:  # gelsd fails to converge on a few tasks: QR-based, also minimum-norm
        v, *_ = scipy.linalg.lstsq(x, r, lapack_driver="gelsy")
    v = v / weight
    return v if decimals is None else np.round(v, decimals) + 0.0


def fit_task_rewards(visited, next_state, reward, threads=2, decimals=FIT_DECIMALS):
    """Reward vectors (N, 2 * S + 4) of N tasks of S states, each fitted on its own observed tuples.

    The fits are small and independent: they run on ``threads`` threads (LAPACK releases the
    GIL), each with one BLAS thread, so the result is the same for any number of threads."""

    n_states = np.shape(next_state)[1]

    def fit(task):
        return fit_reward(*observed_transitions(*task), n_states, decimals)

    with threadpool_limits(limits=1, user_api="blas"), ThreadPoolExecutor(threads) as pool:
        return np.stack(list(pool.map(fit, zip(visited, next_state, reward))))


def predict(w, s, a, s2):
    """R(s, a, s') under reward vector ``w``."""
    return features(s, a, s2, states_of(w)) @ np.asarray(w)


def reward_table(w, next_state):
    """R(s, a) = R(s, a, next_state[s, a]) under the map's dynamics; batched over leading axes.

    w: (..., 2 * S + 4), next_state: (..., S, A) -> (..., S, A).
    """
    w = np.asarray(w, dtype=np.float64)
    s_block, a_block, next_block = blocks(states_of(w))
    ws, wa, wn = w[..., s_block], w[..., a_block], w[..., next_block]
    arrive = np.take_along_axis(wn[..., None, :], next_state.reshape(*next_state.shape[:-2], 1, -1), axis=-1)
    return ws[..., :, None] + wa[..., None, :] + arrive.reshape(next_state.shape)


def arrival_reward(w):
    """The s' block as a (..., size, size) map: the reward for arriving in each cell.

    Under the additive model, max over (a, s') of R(s, a, s') is the same for every s
    up to w_s[s] (the dissertation's heatmap); the arrival map is what varies.
    """
    w = np.asarray(w)
    size = math.isqrt(states_of(w))
    return w[..., blocks(size * size)[2]].reshape(*w.shape[:-1], size, size)


def goal_state(w):
    """The state with the largest arrival reward (the proposed goal)."""
    return np.asarray(w)[..., blocks(states_of(w))[2]].argmax(axis=-1)
