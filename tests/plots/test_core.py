"""The shared figures: a policy's arrows say what the policy does."""

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import LineCollection

from helpers.env.frozenlake import MOVES
from helpers.env.maps import target_maps
from helpers.plots.core import ARROW_HEADS, draw_policy


def test_each_arrow_points_the_action_of_its_state_and_holes_and_the_goal_have_none():
    desc = target_maps(1, 3)[0][0]
    policy = np.random.default_rng(0).integers(0, 4, desc.size)
    fig, ax = plt.subplots()
    draw_policy(ax, policy, desc=desc)
    fig.canvas.draw()
    (shafts,) = [c for c in ax.collections if isinstance(c, LineCollection)]
    free = [s for s in range(desc.size) if desc.flat[s] not in "HG"]
    assert len(shafts.get_segments()) == len(free)
    for s, (tail, tip) in zip(free, shafts.get_segments()):
        r, c = divmod(s, desc.shape[1])
        dr, dc = MOVES[int(policy[s])]
        np.testing.assert_allclose((tail + tip) / 2, (c, r), atol=1e-12)  # centred on its cell
        assert np.sign(tip - tail).tolist() == [dc, dr]  # along the action, image coordinates (y down)
    heads = {a: line for a in ARROW_HEADS for line in ax.lines if line.get_marker() is ARROW_HEADS[a]}
    for a, line in heads.items():
        at = {(round(x, 6), round(y, 6)) for x, y in zip(*line.get_data())}
        assert at == {
            (round(tip[0], 6), round(tip[1], 6)) for s, (_, tip) in zip(free, shafts.get_segments()) if policy[s] == a
        }
    assert sorted(t.get_text() for t in ax.texts) == sorted(ch for ch in desc.flat if ch in "HG")
    plt.close(fig)


def test_an_arrow_head_opens_backwards_from_its_tip():
    for a, (dr, dc) in MOVES.items():
        back, tip, other = ARROW_HEADS[a].vertices
        np.testing.assert_array_equal(tip, (0, 0))
        direction = np.array([dc, -dr])  # display coordinates: y up
        assert (back @ direction) < 0 and (other @ direction) < 0  # both arms behind the tip
        assert np.isclose(back @ direction, other @ direction)  # symmetric about the shaft
