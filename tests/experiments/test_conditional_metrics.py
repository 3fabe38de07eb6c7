"""Held-out metrics and data of notebook 06 on hand-made maps with known answers."""

import numpy as np
import pandas as pd
import pytest

from helpers.env.frozenlake import DOWN, LEFT, RIGHT
from helpers.env.maps import EDGES, OPPOSITE, edge_states, place, reachable
from helpers.experiments.conditional import data as cd, metrics as cm

N_DECISION = 64 - 7 - 1  # a map with 7 holes and one G


def column_map(hole_in_column=False):
    """S at (0, 3), G at (7, 3); 7 holes on the right, one of them in column 3 if asked."""
    holes = [(2, 6), (3, 6), (4, 6), (5, 6), (6, 6), (1, 6)]
    holes.append((4, 3) if hole_in_column else (0, 5))
    return place(holes, (0, 3), (7, 3))


def all_down():
    return np.full(64, DOWN, dtype=np.int8)


def test_straight_route_solves_within_its_length_only():
    maps = np.stack([column_map()])
    p = all_down()[None, None]
    assert cm.solve_alone(p, maps, max_steps=7)[0, 0]
    assert not cm.solve_alone(p, maps, max_steps=6)[0, 0]
    assert not cm.solve_alone(p, np.stack([column_map(hole_in_column=True)]))[0, 0]


def test_route_validity_counts_non_hole_start_cells():
    # only column 3 of the top row reaches G; (0, 5) is a hole, so 7 start cells are usable
    maps = np.stack([column_map()])
    assert cm.route_validity(all_down()[None, None], maps, ["bottom"])[0, 0] == pytest.approx(1 / 7)


def test_safe_states_counts_steps_into_holes():
    maps = np.stack([column_map(hole_in_column=True)])
    # (3, 3) steps down into the hole at (4, 3); (0, 6) steps down into (1, 6)
    assert cm.safe_states(all_down()[None, None], maps)[0, 0] == pytest.approx((N_DECISION - 2) / N_DECISION)


def test_diversity_and_novelty_count_decision_states():
    maps = np.stack([column_map()])
    a = all_down()
    b = a.copy()
    b[[8, 9, 6 * 8 + 6]] = LEFT  # two decision states and one hole (6, 6) changed
    pair = np.stack([a, b])[None]
    assert cm.diversity(pair, maps)[0] == pytest.approx(2 / N_DECISION)
    nov = cm.novelty(pair, maps, train_policies=np.stack([a, np.full(64, RIGHT)]))
    assert nov[0, 0] == 0.0 and nov[0, 1] == pytest.approx(2 / N_DECISION)


def test_distinct_routes_tell_routes_from_off_route_changes():
    maps = np.stack([column_map()])
    a = all_down()
    off_route = a.copy()
    off_route[0] = RIGHT  # (0, 0) is not on the route
    detour = a.copy()
    detour[8 * 2 + 3] = LEFT  # at (2, 3) step left, then down column 2 ...
    detour[8 * 7 + 2] = RIGHT  # ... and right into G at (7, 3)
    stuck = np.full(64, LEFT, dtype=np.int8)  # walks left to the wall and stays: a walk, but no solving route
    pols = np.stack([a, off_route, detour, stuck])[None]
    solved = cm.solve_alone(pols, maps)
    assert solved[0].tolist() == [True, True, True, False]
    assert cm.distinct_routes(pols, maps, solved)[0] == 2


def test_samples_are_scored_on_their_own_map():
    # rows of the (m * k) walk are map-major: sample j of map i is walked on map i, for every j
    maps = np.stack([column_map(), column_map(hole_in_column=True), column_map()])
    pols = np.broadcast_to(all_down(), (3, 2, 64))
    assert cm.solve_alone(pols, maps).tolist() == [[True, True], [False, False], [True, True]]
    assert cm.walk_outcomes(pols, maps).tolist() == [[0, 0], [1, 1], [0, 0]]


def test_per_map_ranked_source_uses_first_policy_only():
    maps = np.stack([column_map()])
    pols = np.stack([all_down(), np.full(64, LEFT, dtype=np.int8)])[None]
    assert cm.per_map(pols, maps, ["bottom"], ranked=True)["solve alone"][0] == 1.0
    row = cm.per_map(pols, maps, ["bottom"])
    assert row["solve alone"][0] == 0.5 and row["any of k"][0] == 1.0


def test_goal_distances_and_optimal_policies():
    maps = np.stack([column_map(hole_in_column=True)])
    dist = cd.goal_distances(maps)[0]
    assert dist[7 * 8 + 3] == 0 and dist[7 * 8 + 0] == 3 and dist[4 * 8 + 3] == cd.UNREACHABLE
    assert dist[0 * 8 + 3] == 9  # around the hole at (4, 3): 7 down + 2 sideways
    pols = cd.optimal_policies(maps, seed=0, n_per_map=20)
    assert cm.solve_alone(pols, maps, max_steps=9).all()
    assert not cm.solve_alone(pols, maps, max_steps=8).any()
    assert cm.safe_states(pols, maps).min() == 1.0
    assert len({p.tobytes() for p in pols[0]}) > 1  # ties broken at random


def test_task_planes_and_nearest_neighbour():
    a, b = column_map(), column_map(hole_in_column=True)
    planes = cd.task_planes(np.stack([a]))[0]
    assert planes.shape == (192,) and planes[:64].sum() == 7 and planes[64 + 3] == 1 and planes[128 + 59] == 1
    train = np.stack([b, a, b])
    assert cm.hamming_neighbours(np.stack([a]), train, 2).tolist() == [[1, 0]]


def test_bootstrap_interval_is_a_95_percent_one():
    # a 0/1 column with mean 0.5 over 400 maps: the 95% interval is about 0.5 +- 1.96 * 0.025
    frame = pd.DataFrame({"solve alone": np.tile([0.0, 1.0], 200)})
    got = cm.bootstrap(frame, n_boot=4000, seed=0).loc["solve alone"]
    assert got["mean"] == 0.5
    assert got["high"] - got["low"] == pytest.approx(2 * 1.96 * 0.025, abs=0.006)


def test_bootstrap_interval_of_constant_column_is_a_point():
    frame = pd.DataFrame({"x": np.ones(50), "y": np.arange(50.0)})
    stats = cm.bootstrap(frame, n_boot=200, seed=0)
    assert stats.loc["x"].tolist() == [1.0, 1.0, 1.0]
    assert stats.loc["y", "low"] < 24.5 < stats.loc["y", "high"]


def test_fresh_maps_exclude_training_maps_and_cover_edges():
    first, edges = cd.fresh_maps(3, exclude_maps=np.empty((0, 8, 8), dtype="<U1"), seed_base=5)
    again, _ = cd.fresh_maps(3, exclude_maps=first[:2], seed_base=5)
    assert sorted(set(edges)) == ["bottom", "left", "right", "top"]
    assert not {m.tobytes() for m in again} & {m.tobytes() for m in first[:2]}
    for m, e in zip(first, edges):
        assert np.argmax(m.reshape(-1) == "G") in edge_states(e)


def test_leave_one_out_neighbours_uses_other_maps_only():
    a, b = column_map(), column_map(hole_in_column=True)
    maps = np.stack([a, a, b])
    down, left = all_down(), np.full(64, LEFT, dtype=np.int8)
    # map 0: nearest other is map 1 (down: solves); map 1: map 0 (left: fails), then map 2
    # (down: solves a); map 2: map 0 (left) and map 1 (down, into b's hole) both fail
    near = cm.hamming_neighbours(maps, maps, 2, leave_one_out=True)
    solved = cm.solve_alone(np.stack([left, down, down])[near], maps)
    nearest, any_k = solved[:, 0].mean(), solved.any(axis=1).mean()
    assert nearest == pytest.approx(1 / 3) and any_k == pytest.approx(2 / 3)


def test_baselines_registry_says_how_each_is_scored():
    from helpers.experiments.conditional import protocol as cx

    a, b = column_map(), column_map(hole_in_column=True)
    train = {
        "maps": np.stack([b, a]),
        "policy": np.stack([np.full(64, LEFT, dtype=np.int8), all_down()]),
        "goal_edge": np.array(["bottom", "bottom"]),
    }
    held, edges = np.stack([a]), np.array(["bottom"])
    assert cx.BASELINES["nearest neighbour"].ranked and not cx.BASELINES["real policy, same goal edge"].ranked
    nearest = cx.BASELINES["nearest neighbour"].policies(held, edges, train, 2, 0)
    assert nearest.shape == (1, 2, 64) and (nearest[0, 0] == DOWN).all() and (nearest[0, 1] == LEFT).all()
    assert cx.BASELINES["real policy, same goal edge"].policies(held, edges, train, 3, 0).shape == (1, 3, 64)
    # ranked: only the nearest (solving) policy counts toward solve alone; unranked: both do
    assert cx.score(nearest, held, edges, train["policy"], 50, 0, ranked=True, source="x")["solve alone"] == 1.0
    assert cx.score(nearest, held, edges, train["policy"], 50, 0, source="x")["solve alone"] == 0.5


def snake():
    """A hole-free walk that visits the cells row by row (right on even rows, left on odd ones)."""
    from helpers.env.frozenlake import LEFT as L, RIGHT as R

    p = np.empty(64, dtype=np.int8)
    for r in range(8):
        for c in range(8):
            end = c == 7 if r % 2 == 0 else c == 0
            p[r * 8 + c] = DOWN if end else (R if r % 2 == 0 else L)
    return p


def test_walk_outcomes_tell_solves_holes_loops_and_running_out():
    from helpers.env.frozenlake import UP

    a, holed = column_map(), column_map(hole_in_column=True)
    open_map = place([], (0, 0), (7, 0))  # the snake reaches G only after 63 moves
    up = np.full(64, UP, dtype=np.int8)  # from the top row, up bumps the wall: a revisit
    bounce = all_down().copy()
    bounce[2 * 8 + 3] = 0  # LEFT at (2, 3), then RIGHT at (2, 2): a two-cell loop
    bounce[2 * 8 + 2] = RIGHT
    maps = np.stack([a, holed, a, a, open_map])
    policies = np.stack([all_down(), all_down(), up, bounce, snake()])[:, None]
    got = cm.walk_outcomes(policies, maps)[:, 0]
    assert [cm.OUTCOMES[i] for i in got] == ["solves", "hole", "loop", "loop", "out of steps"]
    assert cm.walk_outcomes(policies[4:], maps[4:], max_steps=63)[0, 0] == 0  # the snake solves given 63 moves
    assert np.array_equal(got == 0, cm.solve_alone(policies, maps)[:, 0])
    modes = cm.failure_modes(cm.walk_outcomes(policies, maps))
    assert modes == {"failing samples": 4, "share hole": 0.25, "share loop": 0.5, "share out of steps": 0.25}


def test_compare_pairs_give_one_record_per_pair_with_its_family_endpoint_and_keys():
    from helpers import comparison as cmp
    from helpers.experiments.conditional import protocol as cx

    rng = np.random.default_rng(0)
    base = (rng.random(400) < 0.8).astype(float)
    better = np.maximum(base, (rng.random(400) < 0.5))  # solves every map base solves, and more
    same = base.copy()
    same[:10] = 1 - same[:10]  # a few maps swapped either way
    per_map = {(s, 80): pd.DataFrame({"solve alone": v}) for s, v in (("a", better), ("b", base), ("c", same))}
    pairs = [("ka", "a", "kb", "b"), ("kc", "c", "kb", "b"), ("kb", "b", "ka", "a")]
    family = "same-build, solve alone"
    rows = cmp.holm(
        cmp.table(
            cx.compare_pairs(
                per_map, pairs, 80, "solve alone", family, n_boot=500, seed=0, n_resamples=999, runs_per_map=10
            )
        )
    )
    assert list(rows.columns[:4]) == ["train tasks", "map set", "arm model", "baseline model"]
    assert rows[["arm", "arm model", "baseline model", "train tasks", "map set"]].values.tolist() == [
        ["a", "ka", "kb", 80, "held-out"],
        ["c", "kc", "kb", 80, "held-out"],
        ["b", "kb", "ka", 80, "held-out"],
    ]
    assert (rows["endpoint"] == cx.FAMILIES[family]).all() and (rows["runs per map"] == 10).all()
    assert rows["verdict"].tolist() == ["higher", "undetected", "lower"]
    assert rows["estimate"].iloc[0] == pytest.approx((better - base).mean()) and (rows["Holm p"] > rows["p"]).any()
    five = {(s, 8): pd.DataFrame({"solve alone": v}) for s, v in (("a", np.ones(5)), ("b", np.zeros(5)))}
    (r,) = cx.compare_pairs(five, pairs[:1], 8, "solve alone", family, n_boot=200, seed=0, n_resamples=999)
    assert r["p"] == pytest.approx(2 / 32) and r["p floor"] == pytest.approx(2 / 32)  # 2^5 patterns, enumerated


def test_the_generation_goal_needs_one_point_an_interval_above_zero_and_a_same_build_baseline():
    from helpers.experiments.conditional import protocol as cx

    rows = pd.DataFrame(
        [  # a same-build row 0.5 points up, its interval above 0, and a not same-build row
            dict(
                arm="g",
                baseline="b",
                **{"arm model": "cvae", "baseline model": "same_build_cvae", "Holm p": 0.001},
                estimate=0.005,
                low=0.002,
                high=0.008,
            ),
            dict(
                arm="h",
                baseline="c",
                **{"arm model": "cvae_prior_vin", "baseline model": "same_build_cvae_vin", "Holm p": 0.028},
                estimate=0.034,
                low=0.0113,
                high=0.056,
            ),
        ]
    )
    assert cx.same_build(rows).tolist() == [True, False]
    assert [cx.generation_verdict(r) for _, r in rows.iterrows()] == ["not met", "not judged"]
    word, row = cx.generation_goal(rows)
    assert (word, row["arm"]) == ("not met", "g")  # the margin is one point: +0.5 points is not enough
    assert cx.generation_goal(rows, margin=0.001)[0] == "met"
    assert cx.generation_goal(rows.assign(estimate=[0.012, 0.034]))[0] == "met"
    assert cx.generation_goal(rows.assign(estimate=[0.012, 0.034], low=[-0.001, 0.0113]))[0] == "not met"  # 0 inside
    assert cx.generation_goal(rows.assign(estimate=[0.012, 0.034], **{"Holm p": [0.06, 0.028]}))[0] == "not met"


def test_the_data_curve_figure_is_a_small_png_with_the_same_bytes_each_time(tmp_path):
    from PIL import Image

    from helpers.plots.conditional import write_data_curve

    curve = pd.DataFrame(
        [
            {"source": s, "train tasks": n, "metric": m, "mean": v, "low": v - 0.05, "high": v + 0.02}
            for s, off in (("gen", 0.0), ("base", 0.1))
            for n, v in ((800, 0.8 - off), (3200, 0.9 - off))
            for m in ("solve alone", "any of k")
        ]
    )
    a, b = (write_data_curve(curve, tmp_path / f"{x}.png", goals={"solve alone": 0.995}) for x in "ab")
    assert a.read_bytes() == b.read_bytes() and a.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = Image.open(a).size
    assert width <= 8 * 110 and height <= 4.5 * 110


def test_overlap_counts_shared_maps_and_fixed_tie_break_is_one_policy():
    a, b = column_map(), column_map(hole_in_column=True)
    assert cd.overlap(np.stack([a, b]), np.stack([b]), np.stack([b, a])) == 2
    assert cd.overlap(np.stack([a]), np.stack([b])) == 0
    maps = np.stack([place([], (0, 0), (7, 7))])  # right and down are both optimal almost everywhere
    first = cd.optimal_policies(maps, 0, n_per_map=5, tie_break="first")
    drawn = cd.optimal_policies(maps, 0, n_per_map=5)
    assert (first == first[:, :1]).all() and not (drawn == drawn[:, :1]).all()
    assert cm.solve_alone(first, maps).all() and cm.solve_alone(drawn, maps).all()
    with pytest.raises(ValueError, match="tie_break"):
        cd.optimal_policies(maps, 0, tie_break="last")


def test_shortest_path_labels_solve_every_map_of_a_larger_world_within_its_cap():
    from helpers.env.world import World

    world = World(16, 28)
    maps, edges = cd.fresh_maps(10, np.empty((0, 16, 16), "<U1"), seed_base=11, world=world)
    assert maps.shape == (40, 16, 16) and world.holds(maps) and sorted(set(edges)) == sorted(EDGES)
    for tie_break in cd.TIE_BREAKS:
        oracle = cd.optimal_policies(maps, seed=0, n_per_map=2, tie_break=tie_break)
        assert oracle.shape == (40, 2, 256)
        assert cm.solve_alone(oracle, maps, max_steps=world.cap(cm.MAX_STEPS)).all()
        assert (cm.walk_outcomes(oracle, maps, max_steps=world.cap(cm.MAX_STEPS)) == 0).all()
    validity = cm.route_validity(oracle, maps, edges, max_steps=world.cap(cm.MAX_STEPS))
    for m, edge, v in zip(maps, edges, validity):  # the oracle reaches G from every start-edge cell connected to it
        flat, cells = m.reshape(-1), edge_states(OPPOSITE[edge], 16)
        linked = reachable(flat == "H", int(np.argmax(flat == "G")), 16)[cells[flat[cells] != "H"]]
        assert len(cells) == 16 and np.all(v == linked.mean())
