"""Map generation for the dynamic FrozenLake: the dissertation's 8x8 with 7 holes by default
(:data:`SIZE`, :data:`N_HOLES`), any side and hole count on request.

A map is an (size, size) array of one-character strings: S (start), F (frozen),
H (hole) and G (goal). The goal lies on ``goal_edge``, the start on the opposite
edge, holes anywhere else; maps without an S->G path are rejected and redrawn.
"""

from collections import deque

import numpy as np

from helpers.seeds import stream

EDGES = ("top", "bottom", "left", "right")
OPPOSITE = {"top": "bottom", "bottom": "top", "left": "right", "right": "left"}
SIZE = 8
N_HOLES = 7


def check_edge(edge):
    if edge not in EDGES:
        raise ValueError(f"unknown edge {edge!r}: use one of {', '.join(EDGES)}")


def edge_cells(edge, size=SIZE):
    """The (row, col) cells of one edge, in order along the edge."""
    check_edge(edge)
    line = range(size)
    return {
        "top": [(0, c) for c in line],
        "bottom": [(size - 1, c) for c in line],
        "left": [(r, 0) for r in line],
        "right": [(r, size - 1) for r in line],
    }[edge]


def edge_states(edge, size=SIZE):
    """The state ids (row * size + col) of one edge."""
    return np.array([r * size + c for r, c in edge_cells(edge, size)])


def max_holes(size=SIZE):
    """Most holes that still leave room for S, G and a shortest S->G path."""
    return size * size - size


def reachable(holes, state, size=SIZE):
    """(size*size,) bool: the states reachable from ``state`` through non-hole cells
    (4-neighbourhood; moves are symmetric, so this is also what can reach ``state``)."""
    holes = np.asarray(holes, dtype=bool).reshape(-1)
    seen = np.zeros(size * size, dtype=bool)
    seen[state] = True
    todo = deque([int(state)])
    while todo:
        r, c = divmod(todo.popleft(), size)
        for rr, cc in ((r, c - 1), (r + 1, c), (r, c + 1), (r - 1, c)):
            nxt = rr * size + cc
            if 0 <= rr < size and 0 <= cc < size and not seen[nxt] and not holes[nxt]:
                seen[nxt] = True
                todo.append(nxt)
    return seen


def hole_map(desc):
    """The map with S and G turned into frozen cells: only frozen cells and holes remain."""
    desc = np.array(desc, copy=True)
    desc[np.isin(desc, ["S", "G"])] = "F"
    return desc


def non_terminal(maps):
    """(n, size*size) bool: the states of each map that are neither a hole nor the goal."""
    flat = np.asarray(maps).reshape(len(maps), -1)
    return ~np.isin(flat, ["H", "G"])


def has_path(desc):
    """True when G can be reached from S through S/F/G cells (4-neighbourhood)."""
    flat = np.asarray(desc).reshape(-1)
    size = np.asarray(desc).shape[0]
    return bool(reachable(flat == "H", int(np.argmax(flat == "S")), size)[np.argmax(flat == "G")])


def place(holes, start, goal, size=SIZE):
    """Build a map from hole cells and the S and G cells."""
    desc = np.full((size, size), "F", dtype="<U1")
    for r, c in holes:
        desc[r, c] = "H"
    desc[start] = "S"
    desc[goal] = "G"
    return desc


def random_holes(rng, n_holes, forbidden, size=SIZE):
    """``n_holes`` distinct cells drawn uniformly from those not in ``forbidden``."""
    free = [(r, c) for r in range(size) for c in range(size) if (r, c) not in forbidden]
    picks = rng.choice(len(free), size=n_holes, replace=False)
    return [free[i] for i in picks]


def generate_map(goal_edge, seed, n_holes=N_HOLES, size=SIZE, max_tries=10_000):
    """A seeded random map: G on ``goal_edge``, S on the opposite edge, ``n_holes`` holes.

    Start and goal cells are uniform along their edges; holes are uniform over the
    remaining cells. Draws without an S->G path are rejected, so a path is guaranteed.
    The same (goal_edge, seed, n_holes, size) always gives the same map.
    """
    check_edge(goal_edge)
    if not 0 <= n_holes <= max_holes(size):
        raise ValueError(
            f"n_holes={n_holes} cannot fit on a {size}x{size} map: use 0..{max_holes(size)} "
            "so that S, G and a path between them remain"
        )
    rng = np.random.default_rng(seed)
    goals, starts = edge_cells(goal_edge, size), edge_cells(OPPOSITE[goal_edge], size)
    for _ in range(max_tries):
        goal = goals[rng.integers(size)]
        start = starts[rng.integers(size)]
        desc = place(random_holes(rng, n_holes, {start, goal}, size), start, goal, size)
        if has_path(desc):
            return desc
    raise RuntimeError(f"no map with a path after {max_tries} draws (n_holes={n_holes})")


def to_rows(desc):
    """The map as a list of row strings, the form gymnasium's FrozenLake takes."""
    return ["".join(row) for row in np.asarray(desc)]


def target_maps(n_maps, seed, avoid_seeds=(), n_holes=N_HOLES, size=SIZE):
    """Fresh evaluation maps made as in data collection, for the warm-start experiments.

    Returns (maps (n, size, size), goal_edges (n,), map_seeds (n,)): each map has a random goal edge
    and a distinct :func:`generate_map` seed that is not one of ``avoid_seeds`` (e.g. the
    training maps' seeds). Everything follows from ``seed``.
    """
    rng = np.random.default_rng(stream(seed, "target maps"))
    edges = rng.choice(EDGES, size=n_maps)
    avoid, seeds = set(int(s) for s in avoid_seeds), []
    while len(seeds) < n_maps:
        s = int(rng.integers(2**32))
        if s not in avoid and s not in seeds:
            seeds.append(s)
    maps = np.stack([generate_map(e, s, n_holes, size) for e, s in zip(edges, seeds)])
    return maps, edges, np.array(seeds)
