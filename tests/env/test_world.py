import numpy as np
import pytest

from helpers.env.frozenlake import MAX_EPISODE_STEPS, N_STATES
from helpers.env.rewards import N_FEATURES
from helpers.env.world import DEFAULT, World


def test_default_world_is_the_dissertations():
    assert (DEFAULT.size, DEFAULT.holes, DEFAULT.n_states, DEFAULT.n_features) == (8, 7, N_STATES, N_FEATURES)
    assert DEFAULT.cap(MAX_EPISODE_STEPS) == MAX_EPISODE_STEPS and DEFAULT.cap(40) == 40


def test_caps_scale_with_the_number_of_states():
    world = World(16, 28)
    assert (world.n_states, world.n_features) == (256, 516)
    assert world.cap(100) == 400 and world.cap(40) == 160 and World(3, 0).cap(40) == 6  # 40 * 9 / 64 rounded up


def test_parse_reads_a_parameters_cell_name():
    assert World.parse("16x16/51") == World(16, 51) and World.parse("8x8/7") == DEFAULT


@pytest.mark.parametrize(
    "text, words",
    [("16x8/3", "not square"), ("16/3", "SIDExSIDE/HOLES"), ("8x8/60", "do not fit"), ("1x1/0", "at least 2")],
)
def test_bad_worlds_are_refused_in_one_line(text, words):
    with pytest.raises(ValueError, match=words) as err:
        World.parse(text)
    assert "\n" not in str(err.value)


BIG = World(16, 28)  # notebook 10's larger world


def test_maps_of_a_larger_world_have_its_side_and_holes():
    from helpers.env.maps import generate_map, has_path, target_maps

    maps, edges, _ = target_maps(12, seed=3, n_holes=BIG.holes, size=BIG.size)
    maps = np.concatenate([maps, [generate_map(e, 5, BIG.holes, BIG.size) for e in ("top", "left")]])
    assert maps.shape == (14, 16, 16) and BIG.holds(maps) and not DEFAULT.holds(maps)
    assert all((m == "H").sum() == 28 and (m == "S").sum() == 1 and (m == "G").sum() == 1 and has_path(m) for m in maps)


def test_tables_of_a_larger_world_step_its_grid():
    from helpers.env.frozenlake import DOWN, RIGHT, tables_from_maps
    from helpers.env.maps import place

    desc = place([(0, 1)], (0, 0), (15, 15), size=16)
    tables = tables_from_maps(np.stack([desc, desc]))
    assert tables.next_state.shape == (2, 256, 4) and tables.terminal.shape == (2, 256)
    assert tables.next_state[0, 0, DOWN] == 16 and tables.next_state[0, 15, RIGHT] == 15  # a wall stops the move
    assert tables.terminal[0, 1] and tables.goal[0, 255] and tables.reward[0, 254, RIGHT] == 1.0


def test_reward_vectors_of_a_larger_world_fit_its_transitions():
    from helpers.env.frozenlake import tables_from_maps
    from helpers.env.maps import generate_map
    from helpers.env.rewards import arrival_reward, fit_task_rewards, goal_state, predict, reward_table

    maps = np.stack([generate_map("bottom", 9, BIG.holes, BIG.size)])
    tables = tables_from_maps(maps)
    visited = np.ones((1, BIG.n_states, 4), bool)
    w = fit_task_rewards(visited, tables.next_state, tables.reward)
    assert w.shape == (1, BIG.n_features)
    assert np.allclose(reward_table(w, tables.next_state), tables.reward, atol=1e-6)
    s = np.arange(BIG.n_states)
    assert np.allclose(predict(w[0], s, 0, tables.next_state[0, s, 0]), tables.reward[0, s, 0], atol=1e-6)
    assert arrival_reward(w).shape == (1, 16, 16) and goal_state(w)[0] == np.flatnonzero(maps[0] == "G")[0]


def test_a_vin_crosses_a_larger_map_in_as_many_more_steps_as_its_side():
    assert DEFAULT.span(20) == 20 and BIG.span(20) == 40 and BIG.span(10) == 20 and World(12, 0).span(10) == 15
