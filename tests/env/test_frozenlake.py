import gymnasium
import numpy as np
from gymnasium.utils.env_checker import check_env

from helpers.env.frozenlake import DOWN, ENV_ID, LEFT, RIGHT, UP, make, tables_from_maps
from helpers.env.maps import EDGES, generate_map


def test_registered_env_passes_check_env():
    env = make(goal_edge="left", map_seed=3)
    assert env.spec.id == ENV_ID and env.spec.max_episode_steps == 100
    check_env(env.unwrapped)


def test_make_by_id_uses_the_generated_map():
    env = gymnasium.make(ENV_ID, goal_edge="top", map_seed=5)
    assert np.array_equal(env.unwrapped.desc.astype(str), generate_map("top", 5))


def test_renders_like_frozenlake():
    env = make(goal_edge="bottom", map_seed=1, render_mode="ansi")
    env.reset(seed=0)
    text = env.render()
    assert "S" in text and "G" in text
    env = make(goal_edge="bottom", map_seed=1, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (512, 512, 3) and frame.dtype == np.uint8


def test_moves_rewards_and_termination():
    desc = np.full((8, 8), "F")
    desc[0, 0], desc[0, 2], desc[1, 0] = "S", "G", "H"
    env = make(desc=desc)
    s, _ = env.reset(seed=0)
    assert s == 0
    assert env.step(UP)[:3] == (0, 0, False)  # wall: stays put
    assert env.step(LEFT)[:3] == (0, 0, False)
    assert env.step(RIGHT)[:3] == (1, 0, False)
    assert env.step(RIGHT)[:3] == (2, 1.0, True)  # entering G
    env.reset(seed=0)
    assert env.step(DOWN)[:3] == (8, 0, True)  # entering H


def test_time_limit_truncates_at_100_steps():
    env = make(goal_edge="bottom", map_seed=0)
    env.reset(seed=0)
    assert env.unwrapped.s // 8 == 0  # the start is on the top edge: keep bumping into it
    for t in range(1, 101):  # noqa: B007 - read after the loop
        _, _, terminated, truncated, _ = env.step(UP)
        assert not terminated
    assert truncated and t == 100


def test_batched_tables_agree_with_gymnasium_on_random_rollouts():
    rng = np.random.default_rng(0)
    maps = np.stack([generate_map(EDGES[i % 4], 100 + i) for i in range(40)])
    tables = tables_from_maps(maps)
    envs = [make(desc=m).unwrapped for m in maps]
    state = np.array([env.reset(seed=i)[0] for i, env in enumerate(envs)])
    assert np.array_equal(state, tables.start)
    for _ in range(400):
        action = rng.integers(4, size=len(envs))
        nxt, rew, term = tables.step(state, action)
        for i, env in enumerate(envs):
            s2, r, t, _, _ = env.step(int(action[i]))
            assert (s2, r, t) == (nxt[i], rew[i], term[i])
            if t:
                s2, _ = env.reset()
                nxt[i] = s2
        state = nxt


def test_tables_terminal_and_goal_masks():
    maps = np.stack([generate_map("right", 2)])
    tables = tables_from_maps(maps)
    flat = maps[0].ravel()
    assert np.array_equal(tables.terminal[0], np.isin(flat, ["H", "G"]))
    assert np.array_equal(tables.goal[0], flat == "G")
    # reward 1 exactly for the moves that enter G from a non-terminal state, 0 for all others
    enters_goal = (tables.next_state[0] == np.argmax(flat == "G")) & ~tables.terminal[0][:, None]
    assert enters_goal.any()
    np.testing.assert_array_equal(tables.reward[0], enters_goal.astype(float))


def test_reward_table_on_a_hand_built_map():
    desc = np.full((8, 8), "F")
    desc[0, 0], desc[0, 2], desc[1, 2] = "S", "G", "H"
    reward = tables_from_maps(desc[None]).reward[0]
    # G at state 2 is entered from 1 (RIGHT) and 3 (LEFT); from below is the hole (terminal)
    expected = np.zeros((64, 4))
    expected[1, RIGHT] = expected[3, LEFT] = 1.0
    np.testing.assert_array_equal(reward, expected)
