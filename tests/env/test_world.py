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
