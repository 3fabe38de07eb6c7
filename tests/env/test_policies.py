"""Following policies (helpers/env/policies.py) on hand-made grids with known answers."""

import numpy as np
import pytest

from helpers.env.frozenlake import DOWN, LEFT, UP, open_grid_next_state, tables_from_maps
from helpers.env.maps import edge_states, place
from helpers.env.policies import reaches, reaches_goal, solves, walk

GRID = open_grid_next_state()


def bottom_edge():
    stop = np.zeros(64, dtype=bool)
    stop[edge_states("bottom")] = True
    return stop


def test_walk_stops_at_a_terminal_state_and_at_a_revisit():
    down = np.full(64, DOWN)
    assert walk(down, 3, GRID, bottom_edge(), 64).tolist() == [3 + 8 * k for k in range(8)]
    bounce = down.copy()
    bounce[4 * 8 + 3] = UP  # row 3 <-> row 4 in column 3
    assert walk(bounce, 3, GRID, bottom_edge(), 64).tolist() == [3, 11, 19, 27, 35, 27]


def test_reaches_counts_moves_and_each_start():
    down = np.full(64, DOWN)
    starts = np.array([[0, 3, 7]])
    assert reaches([down], starts, GRID, bottom_edge(), max_steps=6).tolist() == [[False, False, False]]
    assert reaches([down], starts, GRID, bottom_edge(), max_steps=7).tolist() == [[True, True, True]]
    trap = down.copy()
    trap[4 * 8 + 3] = UP
    assert reaches([down, trap], np.array([[3, 4], [3, 4]]), GRID, bottom_edge()).tolist() == [
        [True, True],
        [False, True],
    ]


def test_reaches_a_start_in_stop_only_by_coming_back():
    left = np.full(64, LEFT)
    stop = np.zeros(64, dtype=bool)
    stop[[56, 57]] = True
    # from 56 (bottom-left corner) Left bumps the wall and stays: it re-enters 56; from 58 it enters 57
    assert reaches([left], np.array([[56, 58, 3]]), GRID, stop).tolist() == [[True, True, False]]
    with pytest.raises(ValueError, match="max_steps"):
        reaches([left], np.array([[0]]), GRID, stop, max_steps=0)


def test_solves_is_every_policy_on_every_task_and_agrees_with_reaches_goal():
    clear = place([(4, 4)], (0, 3), (7, 3))
    blocked = place([(4, 3)], (0, 3), (7, 3))
    beside = place([(4, 3)], (0, 2), (7, 2))
    tables = tables_from_maps([clear, blocked, beside])
    down, left = np.full(64, DOWN), np.full(64, LEFT)
    got = solves([down, left], tables)
    np.testing.assert_array_equal(got, [[True, False, True], [False, False, False]])
    assert not solves([down], tables, max_steps=6)[0, 0]
    pairs = np.array([down, left, down])
    np.testing.assert_array_equal(reaches_goal(pairs, tables), got[[0, 1, 0], [0, 1, 2]])


def test_reaches_goal_only_for_the_goal_not_for_a_hole_a_loop_or_the_step_limit():
    # S in the top-left corner, G in the bottom-left, a hole right below S's right neighbour
    grid = np.full((8, 8), "F")
    grid[0, 0], grid[7, 0], grid[1, 1] = "S", "G", "H"
    tables = tables_from_maps(np.stack([grid] * 4))
    down = np.full(64, DOWN)
    into_hole = down.copy()
    into_hole[0] = 2  # RIGHT from S, then DOWN into the hole at (1, 1)
    loop = down.copy()
    loop[8] = UP  # (0, 0) <-> (1, 0) forever
    got = reaches_goal([down, into_hole, loop, down], tables, max_steps=64)
    assert got.tolist() == [True, False, False, True]
    assert reaches_goal([down], tables_from_maps(grid[None]), max_steps=6).tolist() == [False]  # 7 moves needed
    assert reaches_goal([down], tables_from_maps(grid[None]), max_steps=7).tolist() == [True]
    # the walk that ends in the hole really ends there (a hole is terminal, just not the goal)
    assert walk(into_hole, 0, tables.next_state[1], tables.terminal[1], 64).tolist() == [0, 1, 9]
