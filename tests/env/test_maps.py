import numpy as np
import pytest

from helpers.env.maps import EDGES, OPPOSITE, edge_cells, generate_map, has_path, max_holes

SEEDS = range(60)


@pytest.mark.parametrize("edge", EDGES)
def test_generated_maps_satisfy_every_constraint(edge):
    for seed in SEEDS:
        desc = generate_map(edge, seed)
        assert desc.shape == (8, 8)
        assert set(np.unique(desc)) <= {"S", "F", "H", "G"}
        assert (desc == "S").sum() == 1 and (desc == "G").sum() == 1
        assert (desc == "H").sum() == 7
        goal = tuple(np.argwhere(desc == "G")[0])
        start = tuple(np.argwhere(desc == "S")[0])
        assert goal in edge_cells(edge)
        assert start in edge_cells(OPPOSITE[edge])
        assert has_path(desc)


def test_same_seed_same_map_and_seeds_differ():
    assert np.array_equal(generate_map("left", 7), generate_map("left", 7))
    maps = {generate_map("left", s).tobytes() for s in range(30)}
    assert len(maps) == 30


def test_start_and_goal_cover_their_edges():
    goals = {tuple(np.argwhere(generate_map("top", s) == "G")[0]) for s in range(300)}
    assert goals == set(edge_cells("top"))


def test_hole_count_is_a_parameter():
    assert (generate_map("right", 3, n_holes=20) == "H").sum() == 20
    assert (generate_map("right", 3, n_holes=0) == "H").sum() == 0


def test_has_path_detects_a_wall():
    desc = np.full((8, 8), "F")
    desc[7, 0], desc[0, 0] = "S", "G"
    assert has_path(desc)
    desc[4, :] = "H"
    assert not has_path(desc)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(goal_edge="north", seed=0), "unknown edge 'north'"),
        (dict(goal_edge="top", seed=0, n_holes=max_holes() + 1), "cannot fit"),
        (dict(goal_edge="top", seed=0, n_holes=-1), "cannot fit"),
    ],
)
def test_bad_arguments_raise_clear_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        generate_map(**kwargs)
