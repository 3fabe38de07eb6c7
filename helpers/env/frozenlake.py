"""The dynamic FrozenLake as a gymnasium environment, and its batched numpy twin.

``DynamicFrozenLakeEnv`` is gymnasium's own FrozenLake (deterministic moves, reward 1
on entering G, episodes end at H and G) on a map from :func:`helpers.env.maps.generate_map`.
``TaskTables`` holds the same dynamics for N maps as arrays, so that many tasks can
be stepped at once with numpy.
"""

from dataclasses import dataclass

import gymnasium
import numpy as np
from gymnasium.envs.toy_text.frozen_lake import FrozenLakeEnv

from helpers.env.maps import SIZE, generate_map, hole_map, to_rows

ENV_ID = "DynamicFrozenLake-v0"
MAX_EPISODE_STEPS = 100
N_ACTIONS = 4
N_STATES = SIZE * SIZE  # the one declaration of both: every module imports them from here
LEFT, DOWN, RIGHT, UP = range(N_ACTIONS)
MOVES = {LEFT: (0, -1), DOWN: (1, 0), RIGHT: (0, 1), UP: (-1, 0)}
ARROWS = {LEFT: "<", DOWN: "v", RIGHT: ">", UP: "^"}


class DynamicFrozenLakeEnv(FrozenLakeEnv):
    """FrozenLake on a generated map (``goal_edge`` + ``map_seed``) or on a given ``desc``."""

    def __init__(self, render_mode=None, goal_edge="bottom", map_seed=0, desc=None):
        if desc is None:
            desc = generate_map(goal_edge, map_seed)
        super().__init__(render_mode=render_mode, desc=to_rows(desc), is_slippery=False)


def register():
    """Register ``DynamicFrozenLake-v0`` (100-step time limit) once per process."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(
            ENV_ID,
            entry_point="helpers.env.frozenlake:DynamicFrozenLakeEnv",
            max_episode_steps=MAX_EPISODE_STEPS,
        )


def make(desc=None, goal_edge="bottom", map_seed=0, render_mode=None):
    register()
    return gymnasium.make(ENV_ID, desc=desc, goal_edge=goal_edge, map_seed=map_seed, render_mode=render_mode)


def move(state, action, size=SIZE):
    """Deterministic move on the open grid; walls stop moves."""
    r, c = divmod(state, size)
    dr, dc = MOVES[action]
    return min(max(r + dr, 0), size - 1) * size + min(max(c + dc, 0), size - 1)


def open_grid_next_state(size=SIZE):
    """(size*size, 4) next state of every (s, a) on a grid without holes."""
    return np.array([[move(s, a, size) for a in range(N_ACTIONS)] for s in range(size * size)])


@dataclass
class TaskTables:
    """Dynamics of N deterministic tasks; episodes end on entering a ``terminal`` state."""

    next_state: np.ndarray  # (N, S, A) int64
    reward: np.ndarray  # (N, S, A) float64, reward for taking a in s
    terminal: np.ndarray  # (N, S) bool: holes and goal
    goal: np.ndarray  # (N, S) bool: entering one of these counts as a win
    start: np.ndarray  # (N,) int64

    @property
    def n_tasks(self):
        return len(self.start)

    def subset(self, idx):
        return TaskTables(self.next_state[idx], self.reward[idx], self.terminal[idx], self.goal[idx], self.start[idx])

    def with_reward(self, reward):
        """The same dynamics with another (N, S, A) reward table."""
        return TaskTables(self.next_state, np.asarray(reward, dtype=np.float64), self.terminal, self.goal, self.start)

    def step(self, state, action):
        """Step every task at once: returns (next_state, reward, terminated)."""
        rows = np.arange(len(state))
        nxt = self.next_state[rows, state, action]
        return nxt, self.reward[rows, state, action], self.terminal[rows, nxt]


def tables_from_maps(maps):
    """Dynamics for a stack of maps (N, size, size), any size: reward 1 on entering G, H and G terminal."""
    maps = np.asarray(maps)
    n, size = len(maps), maps.shape[1]
    flat = maps.reshape(n, size * size)
    next_state = np.broadcast_to(open_grid_next_state(size), (n, size * size, N_ACTIONS)).copy()
    terminal = np.isin(flat, ["H", "G"])
    # terminal states are absorbing, as in gymnasium's FrozenLake
    next_state[terminal] = np.arange(size * size)[np.nonzero(terminal)[1], None]
    is_goal = flat == "G"
    reward = np.take_along_axis(is_goal, next_state.reshape(n, -1), axis=1).reshape(next_state.shape)
    reward = reward & ~terminal[:, :, None]
    start = np.argmax(flat == "S", axis=1)
    return TaskTables(next_state, reward.astype(np.float64), terminal, is_goal, start)


def tables_with_goal(maps, goal_states, start_states):
    """Dynamics of the maps' holes with G moved to ``goal_states`` and S to ``start_states``."""
    maps = hole_map(maps)
    flat = maps.reshape(len(maps), -1)
    rows = np.arange(len(maps))
    if np.any(flat[rows, goal_states] == "H") or np.any(flat[rows, start_states] == "H"):
        raise ValueError("goal and start cells must not be holes")
    flat[rows, goal_states] = "G"
    flat[rows, start_states] = "S"
    return tables_from_maps(maps), maps
