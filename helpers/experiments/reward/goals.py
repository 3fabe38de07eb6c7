"""Goals and starts of the reward warm start: the reward generator's, a uniform edge control's, the user's.

A goal is usable on a hole map when it lies on an edge, is not a hole, and can be reached from a
non-hole cell of the opposite edge (of either, for a corner); the start is a uniformly random such cell.
"""

from dataclasses import dataclass, field

import numpy as np

from helpers.artifacts import require
from helpers.env.maps import EDGES, OPPOSITE, SIZE, edge_states, reachable
from helpers.env.rewards import N_FEATURES, goal_state

GENERATOR_PATH = "models/reward_generator.keras"


def edges_of(state, size=SIZE):
    """The edges (in EDGES order) a state lies on: none, one, or two for a corner."""
    r, c = divmod(int(state), size)
    on = {"top": r == 0, "bottom": r == size - 1, "left": c == 0, "right": c == size - 1}
    return tuple(e for e in EDGES if on[e])


def all_edge_states(size=SIZE):
    """The distinct states on any edge (28 on an 8x8 map)."""
    return np.unique(np.concatenate([edge_states(e, size) for e in EDGES]))


def place_start(holes, goal, goal_edges, rng, size=SIZE):
    """A random non-hole cell of the edges opposite ``goal_edges`` that reaches ``goal``, or None."""
    flat = np.asarray(holes).reshape(-1)
    if flat[goal]:
        return None
    cells = np.unique(np.concatenate([edge_states(OPPOSITE[e], size) for e in goal_edges]))
    cells = cells[reachable(holes, goal, size)[cells] & ~flat[cells] & (cells != goal)]
    return int(rng.choice(cells)) if len(cells) else None


@dataclass
class SampledGoals:
    """Goals accepted from the reward sampler, one per repeat, and what was rejected."""

    reward: np.ndarray  # (n, 132) the accepted reward vectors
    goal: np.ndarray  # (n,) their goal states (argmax of the s' block)
    start: np.ndarray  # (n,) start states on the opposite edge
    examined: np.ndarray  # (n,) candidates examined for each repeat (accepted one included)
    rejected: dict = field(default_factory=dict)  # reason -> count

    @property
    def acceptance_rate(self):
        """Accepted candidates / examined candidates."""
        return len(self.goal) / self.examined.sum()


def candidate_verdict(w, holes, rng):
    """(reason, goal, start) for one reward candidate on one hole map; reason None = accepted."""
    goal = int(goal_state(w))
    edges = edges_of(goal)
    if not edges:
        return "goal not on an edge", goal, None
    if np.asarray(holes).reshape(-1)[goal]:
        return "goal on a hole", goal, None
    start = place_start(holes, goal, edges, rng)
    return (None if start is not None else "goal unreachable from the opposite edge"), goal, start


def sample_goals(sampler, holes, seed, rng, pool_size=None, max_candidates=200_000):
    """:class:`SampledGoals`: reward candidates from ``sampler(n, seed) -> (n, 132)``, taken in order from
    large pools (one sampler call each); each repeat (row of ``holes``) gets the first one valid on its map."""
    n = len(holes)
    pool_size = pool_size or max(256, 16 * n)
    accepted, examined, rejected = [], np.zeros(n, dtype=np.int64), {}
    pool, used, calls = np.empty((0, N_FEATURES)), 0, 0
    for i in range(n):
        while True:
            if used == len(pool):
                if examined.sum() >= max_candidates:
                    raise RuntimeError(
                        f"no valid goal for repeat {i} after {examined.sum()} candidates: rejections {rejected}"
                    )
                pool, used = np.asarray(sampler(pool_size, seed + calls), dtype=np.float64), 0
                calls += 1
            w = pool[used]
            used += 1
            examined[i] += 1
            reason, goal, start = candidate_verdict(w, holes[i], rng)
            if reason is None:
                break
            rejected[reason] = rejected.get(reason, 0) + 1
        accepted.append((w, goal, start))
    rewards, goals, starts = zip(*accepted)
    return SampledGoals(np.stack(rewards), np.array(goals), np.array(starts), examined, rejected)


def uniform_edge_goals(holes, rng):
    """(goals, starts, redraws): per map a goal uniform over the edge cells (redrawn while invalid), its start."""
    cells = all_edge_states()
    goals, starts, redraws = [], [], 0
    for h in holes:
        while True:
            goal = int(rng.choice(cells))
            start = place_start(h, goal, edges_of(goal), rng)
            if start is not None:
                break
            redraws += 1
        goals.append(goal)
        starts.append(start)
    return np.array(goals), np.array(starts), redraws


def user_goals(holes, phase1_goals, rng):
    """(goals, starts, goal edges, redraws): per map the user's goal on a random cell of a random edge that
    does not hold the phase-1 goal, S on a valid cell of its opposite edge (both redrawn while invalid)."""
    goals, starts, edges, redraws = [], [], [], 0
    for h, g1 in zip(holes, phase1_goals):
        others = [e for e in EDGES if e not in edges_of(g1)]
        while True:
            edge = others[rng.integers(len(others))]
            goal = int(rng.choice(edge_states(edge)))
            start = place_start(h, goal, (edge,), rng)
            if start is not None:
                break
            redraws += 1
        goals.append(goal)
        starts.append(start)
        edges.append(edge)
    return np.array(goals), np.array(starts), np.array(edges), redraws


def generator_sampler(path):
    """``sampler(n, seed) -> (n, 132)`` of the reward generator at ``path`` (ArtifactError if missing)."""
    path = require(path)  # before importing TensorFlow
    from helpers.generators.gans import load_generator, sample_rewards

    generator = load_generator(path)
    return lambda n, seed: sample_rewards(generator, n, seed)


def gan_sampler(data_dir):
    """:func:`generator_sampler` of ``data_dir``/models/reward_generator.keras (notebook 04's main tables)."""
    return generator_sampler(f"{data_dir}/{GENERATOR_PATH}")
