"""Search for a solving policy on a target map: CMA-ES or random search, over the latent z of a
policy generator or over raw policies (notebook 07, the dissertation's "search in the latent space").

A *search space* turns a candidate vector x into per-state action probabilities (64, 4):

* a **generator space**: x = z, probabilities = the generator's softmax (its ``action_probs``
  layer, before any one-hot head), given the target map's task planes if it is conditional;
* the **raw space**: x = 64 x 4 action logits, probabilities = their softmax per state.

A candidate's **policy** is the argmax of its probabilities (ties to the lowest action, as the
generators' one-hot heads). Evaluating a candidate on its map costs episodes, all counted:

1. the **solve check**: its policy, followed from S for at most ``max_eval_steps`` moves
   (:func:`helpers.env.policies.walk`: it stops at H, G or a revisited state); the candidate
   *solves* the map when this walk enters G (the A2C protocol's "solved" test). 1 episode;
2. if it does not solve, ``n_sampled`` episodes of the **stochastic** policy (each step's action
   drawn from the probabilities), at most ``max_steps`` steps each, ending at H or G.

**The objective J** (CMA-ES minimises 1 - J) is the mean over those 1 + n_sampled episodes of
the episode's *shaped* outcome: 1 if it entered G, else (1 - d / 14) / 2, with d the Manhattan
distance from where it ended to G (14 is the largest on 8 x 8). Why: FrozenLake's return is 0 or
1, so the greedy return of almost every early candidate is 0 and gives CMA-ES no ranking; the
sampled episodes average over the policy's neighbourhood, and the distance term ranks failures
by how close they got. The same J is used in every space; it uses only the episodes already
charged. Random search needs no J: each candidate costs only its solve check (1 episode).

A search stops at its first solving candidate (episodes to solve = episodes used up to and
including that check) or when the next check would exceed ``budget`` (censored at ``budget``).
Every search of a method runs in lock-step with the others: each generation asks every active
search for its candidates, computes all of their probabilities in one batched generator call and
all of their episodes in one compiled call. CMA-ES is the ``cma`` package's (ask/tell), one
instance per search, each with its own seeded normal draws; a stopped instance (e.g. flat
fitness) restarts from its initial mean and step size with the next seed.
"""

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from helpers.env.frozenlake import N_ACTIONS, N_STATES, TaskTables
from helpers.env.policies import walk
from helpers.jit import njit
from helpers.seeds import stream

MAX_DISTANCE = 14  # largest Manhattan distance on an 8 x 8 grid


@dataclass(frozen=True)
class SearchSettings:
    """How candidates are scored and what a search may spend (see the module docstring)."""

    budget: int = 1000
    """episodes a search may use; an unsolved search is censored here"""
    n_sampled: int = 3
    """episodes of the stochastic policy per candidate that does not solve (CMA-ES only)"""
    max_steps: int = 100
    """steps of a sampled episode (the environment's time limit)"""
    max_eval_steps: int = 40
    """moves of the solve check (the A2C protocol's max_steps)"""
    sigma0: float = 1.0
    """CMA-ES initial step size (z ~ N(0, I), so 1 spans the prior; raw logits start at 0)"""
    random_batch: int = 25
    """random search: candidates drawn per search per lock-step round"""

    def __post_init__(self):
        for name in ("budget", "max_steps", "max_eval_steps", "random_batch"):
            if getattr(self, name) < 1:
                raise ValueError(f"SearchSettings.{name} must be at least 1, not {getattr(self, name)!r}")
        if self.n_sampled < 0:
            raise ValueError(f"SearchSettings.n_sampled must be 0 or more, not {self.n_sampled!r}")
        if not self.sigma0 > 0:
            raise ValueError(f"SearchSettings.sigma0 must be > 0, not {self.sigma0!r}")


# ----------------------------------------------------------------------------- search spaces
class GeneratorSpace:
    """Candidates are latent vectors z of a policy generator (conditional or not)."""

    def __init__(self, generator, tasks=None, chunk=8192):
        from helpers.tf_setup import keras

        self.net = keras.Model(generator.inputs, generator.get_layer("action_probs").output)
        names = [t.name.split(":")[0] for t in generator.inputs]
        self.conditional = "task" in names
        self.order = names
        self.dim = int(dict(zip(names, (t.shape[-1] for t in generator.inputs)))["z"])
        self.tasks = None if tasks is None else np.asarray(tasks, np.float32)
        if self.conditional and self.tasks is None:
            raise ValueError("a conditional generator needs the target maps' task planes (tasks=...)")
        self.chunk = chunk

    def probs(self, x: np.ndarray, map_index: np.ndarray) -> np.ndarray:
        """(n, 64, 4) float64 action probabilities of candidates x (n, dim) on maps ``map_index`` (n,):
        one batched inference-mode call (in chunks of ``chunk`` rows).

        Args:
            x: the candidates' latent vectors (n, dim).
            map_index: each candidate's row of ``tasks`` (used by a conditional generator).

        Returns:
            The action probabilities (n, 64, 4).
        """
        x = np.asarray(x, np.float32)
        out = []
        for i in range(0, len(x), self.chunk):
            feeds = {"z": x[i : i + self.chunk]}
            if self.conditional:
                feeds["task"] = self.tasks[np.asarray(map_index[i : i + self.chunk])]
            args = [feeds[k] for k in self.order]
            out.append(self.net(args, training=False).numpy())
        return np.concatenate(out).astype(np.float64) if out else np.zeros((0, N_STATES, N_ACTIONS))


class RawSpace:
    """Candidates are the 64 x 4 action logits themselves (the policy's own parameters)."""

    dim = N_STATES * N_ACTIONS

    def probs(self, x: np.ndarray, map_index: np.ndarray | None = None) -> np.ndarray:
        """(n, 64, 4) softmax per state of the candidates' logits x (n, 256); ``map_index`` is unused."""
        logits = np.asarray(x, np.float64).reshape(-1, N_STATES, N_ACTIONS)
        logits = logits - logits.max(axis=-1, keepdims=True)
        e = np.exp(logits)
        return e / e.sum(axis=-1, keepdims=True)


# ----------------------------------------------------------------------------- episodes
@njit(cache=True)
def _argmax(x):
    best = 0
    for i in range(1, len(x)):
        if x[i] > x[best]:
            best = i
    return best


@njit(cache=True)
def _draw(p, u):
    """An action drawn from probabilities ``p`` by inversion of the uniform ``u``."""
    total = 0.0
    for a in range(len(p)):
        total += p[a]
    cumulative = 0.0
    for a in range(len(p) - 1):
        cumulative += p[a]
        if u * total < cumulative:
            return a
    return len(p) - 1


@njit(cache=True)
def shaped(state: int, goal_state: int, at_goal: bool) -> float:
    """1 on entering G, else (1 - Manhattan distance to G / 14) / 2.

    Args:
        state: where the episode ended.
        goal_state: the map's G.
        at_goal: whether the episode entered G.

    Returns:
        The shaped outcome, in [0, 1].
    """
    if at_goal:
        return 1.0
    d = abs(state // 8 - goal_state // 8) + abs(state % 8 - goal_state % 8)
    return 0.5 * (1.0 - d / MAX_DISTANCE)


@njit(cache=True)
def evaluate(
    probs: np.ndarray,
    task: np.ndarray,
    next_state: np.ndarray,
    terminal: np.ndarray,
    goal: np.ndarray,
    start: np.ndarray,
    goal_state: np.ndarray,
    u: np.ndarray,
    n_sampled: int,
    max_steps: int,
    max_eval_steps: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Score candidates: for candidate i on map ``task[i]``, (solves, J, policy).

    probs (n, 64, 4); next_state/terminal/goal/start/goal_state: the maps' dynamics (as
    :class:`helpers.env.frozenlake.TaskTables`, plus each map's G state); u (n, n_sampled, max_steps)
    uniforms for the sampled episodes. A candidate that solves gets J = 1 and no sampled episode.

    Args:
        probs: the candidates' action probabilities (n, 64, 4).
        task: each candidate's map (n,).
        next_state, terminal, goal, start, goal_state: the maps' dynamics and G states.
        u: uniforms of the sampled episodes (n, n_sampled, max_steps).
        n_sampled, max_steps, max_eval_steps: as in :class:`SearchSettings`.

    Returns:
        Per candidate: whether it solves (n,), its J (n,) and its policy (n, 64).
    """
    n = len(probs)
    solves = np.zeros(n, np.bool_)
    score = np.zeros(n)
    policies = np.zeros((n, N_STATES), np.int64)
    for i in range(n):
        t = task[i]
        for s in range(N_STATES):
            policies[i, s] = _argmax(probs[i, s])
        path = walk(policies[i], start[t], next_state[t], terminal[t], max_eval_steps)
        end = path[len(path) - 1]
        if goal[t, end]:
            solves[i] = True
            score[i] = 1.0
            continue
        total = shaped(end, goal_state[t], False)
        for e in range(n_sampled):
            s = start[t]
            for k in range(max_steps):
                s = next_state[t, s, _draw(probs[i, s], u[i, e, k])]
                if terminal[t, s]:
                    break
            total += shaped(s, goal_state[t], goal[t, s])
        score[i] = total / (1 + n_sampled)
    return solves, score, policies


class Maps:
    """The target maps' dynamics in the arrays the compiled evaluation takes."""

    def __init__(self, tables):
        if tables.next_state.shape[1] != N_STATES:
            raise ValueError(
                f"the latent search is only for the 8x8 world ({N_STATES} states), not {tables.next_state.shape[1]}"
            )
        self.next_state, self.terminal, self.goal, self.start = (
            tables.next_state,
            tables.terminal,
            tables.goal,
            tables.start,
        )
        self.goal_state = np.argmax(tables.goal, axis=1)
        self.n = len(tables.start)

    def evaluate(self, probs, task, u, settings, n_sampled):
        return evaluate(
            np.ascontiguousarray(probs),
            np.asarray(task, np.int64),
            self.next_state,
            self.terminal,
            self.goal,
            self.start,
            self.goal_state,
            u,
            n_sampled,
            settings.max_steps,
            settings.max_eval_steps,
        )


@dataclass
class SearchResult:
    """Per search (map, optimiser seed): episodes to the first solving candidate (``budget`` if
    none), whether it solved, candidates evaluated, the best policy found (the solving one, or the
    one with the highest J), its J and its candidate vector ``best_x``; ``means``: CMA-ES's mean
    after each generation (lists of arrays; empty for random search)."""

    table: pd.DataFrame
    best_policy: np.ndarray
    means: list
    best_x: np.ndarray


def _cost(solves, n_sampled):
    """Episodes each candidate of a generation costs, in order (1 if it solves, else 1 + n_sampled)."""
    return np.where(solves, 1, 1 + n_sampled)


def _charge(used, solves, cost, budget):
    """Walk one search's candidates in order: (episodes used after them, index of the first that
    solves within the budget or -1, number evaluated)."""
    for j in range(len(solves)):
        if used + 1 > budget:  # not even its solve check fits
            return used, -1, j
        if solves[j]:
            return used + 1, j, j + 1
        used = min(used + cost[j], budget)
    return used, -1, len(solves)


def cma_search(
    space: GeneratorSpace | RawSpace,
    tables: TaskTables,
    map_ids: Iterable[int],
    seeds: Iterable[int],
    settings: SearchSettings = SearchSettings(),
    progress=None,
) -> SearchResult:
    """CMA-ES on every (map, seed) pair in lock-step; returns a :class:`SearchResult`.

    map_ids: rows of ``tables`` searched (each once per seed); seeds: optimiser seeds.

    Args:
        space: turns candidates into action probabilities.
        tables: the target maps' dynamics.
        map_ids: the rows of ``tables`` searched.
        seeds: the optimiser seeds, one search per map and seed.
        settings: scoring and budget.
        progress: a tqdm-like bar advanced by the episodes used, or None.

    Returns:
        One row per (map, seed) search, with its best policy and CMA-ES's means.
    """
    import cma
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):  # CMA-ES's 256 x 256 eigendecompositions: 4x faster on one BLAS thread here
        return _cma_search(cma, space, Maps(tables), map_ids, seeds, settings, progress)


def _cma_search(cma, space, maps, map_ids, seeds, settings, progress):
    pairs = [(int(m), int(s)) for m in map_ids for s in seeds]
    n = len(pairs)
    rngs = [np.random.default_rng(stream((s, m), "CMA-ES draws")) for m, s in pairs]
    episode_rngs = [np.random.default_rng(stream((s, m), "sampled episodes")) for m, s in pairs]
    restarts = np.zeros(n, np.int64)

    def new_es(i):
        rng = rngs[i]
        opts = {"seed": np.nan, "verbose": -9, "randn": lambda lam, dim: rng.standard_normal((lam, dim))}
        return cma.CMAEvolutionStrategy(np.zeros(space.dim), settings.sigma0, opts)

    es = [new_es(i) for i in range(n)]
    used, solved, done = np.zeros(n, np.int64), np.zeros(n, bool), np.zeros(n, bool)
    candidates, best_score = np.zeros(n, np.int64), np.full(n, -np.inf)
    best_policy, best_x = np.zeros((n, N_STATES), np.int64), np.zeros((n, space.dim))
    means = [[] for _ in range(n)]
    while not done.all():
        active = np.flatnonzero(~done)
        asked = [np.asarray(es[i].ask()) for i in active]
        x = np.concatenate(asked)
        owner = np.repeat(np.arange(len(active)), [len(a) for a in asked])
        task = np.array([pairs[active[k]][0] for k in owner])
        probs = space.probs(x, task)
        u = np.concatenate(
            [episode_rngs[i].random((len(a), settings.n_sampled, settings.max_steps)) for i, a in zip(active, asked)]
        )
        solves, score, policies = maps.evaluate(probs, task, u, settings, settings.n_sampled)
        cost = _cost(solves, settings.n_sampled)
        before = used[active].copy()
        for k, i in enumerate(active):
            rows = np.flatnonzero(owner == k)
            used[i], first, evaluated = _charge(used[i], solves[rows], cost[rows], settings.budget)
            candidates[i] += evaluated
            top = rows[first] if first >= 0 else rows[np.argmax(score[rows])]
            if first >= 0 or score[top] > best_score[i]:
                best_score[i], best_policy[i], best_x[i] = score[top], policies[top], x[top]
            if first >= 0:
                solved[i] = done[i] = True
            elif used[i] + 1 > settings.budget or evaluated < len(rows):
                done[i] = True
            else:
                es[i].tell(list(asked[k]), list(1.0 - score[rows]))
                means[i].append(np.array(es[i].mean))
                if es[i].stop():
                    restarts[i] += 1
                    rngs[i] = np.random.default_rng([*stream(pairs[i][::-1], "CMA-ES draws"), int(restarts[i])])
                    es[i] = new_es(i)
        if progress is not None:
            progress.update(int((used[active] - before).sum()))
    table = _table(pairs, used, solved, candidates, best_score, settings.budget)
    table["restarts"] = restarts
    return SearchResult(table, best_policy, means, best_x)


def random_search(
    space: GeneratorSpace | RawSpace,
    tables: TaskTables,
    map_ids: Iterable[int],
    seeds: Iterable[int],
    settings: SearchSettings = SearchSettings(),
    scale: float = 1.0,
    progress=None,
) -> SearchResult:
    """Random search on every (map, seed) pair in lock-step: candidates x ~ N(0, scale^2 I) (the
    generators' prior; for raw logits every argmax policy is then equally likely), 1 episode each.

    Args:
        space, tables, map_ids, seeds, settings, progress: as for :func:`cma_search`.
        scale: the candidates' standard deviation.

    Returns:
        One row per (map, seed) search, with its best policy (``means`` empty).
    """
    maps = Maps(tables)
    pairs = [(int(m), int(s)) for m in map_ids for s in seeds]
    n = len(pairs)
    rngs = [np.random.default_rng(stream((s, m), "random search")) for m, s in pairs]
    used, solved, done = np.zeros(n, np.int64), np.zeros(n, bool), np.zeros(n, bool)
    best_policy, best_x = np.zeros((n, N_STATES), np.int64), np.zeros((n, space.dim))
    while not done.all():
        active = np.flatnonzero(~done)
        b = settings.random_batch
        x = np.concatenate([scale * rngs[i].standard_normal((b, space.dim)) for i in active])
        owner = np.repeat(np.arange(len(active)), b)
        task = np.array([pairs[active[k]][0] for k in owner])
        solves, _, policies = maps.evaluate(space.probs(x, task), task, np.zeros((len(x), 0, 1)), settings, 0)
        before = used[active].copy()
        for k, i in enumerate(active):
            rows = np.arange(k * b, (k + 1) * b)
            used[i], first, _ = _charge(used[i], solves[rows], np.ones(b, np.int64), settings.budget)
            if first >= 0:
                solved[i] = done[i] = True
                best_policy[i], best_x[i] = policies[rows[first]], x[rows[first]]
            elif used[i] >= settings.budget:
                done[i] = True
                best_policy[i], best_x[i] = policies[rows[-1]], x[rows[-1]]
        if progress is not None:
            progress.update(int((used[active] - before).sum()))
    table = _table(pairs, used, solved, used, np.where(solved, 1.0, np.nan), settings.budget)
    return SearchResult(table, best_policy, [[] for _ in range(n)], best_x)


def _table(pairs, used, solved, candidates, best_score, budget):
    return pd.DataFrame(
        {
            "map": [m for m, _ in pairs],
            "seed": [s for _, s in pairs],
            "episodes": np.where(solved, used, budget),
            "solved": solved,
            "candidates": candidates,
            "best_J": best_score,
        }
    )
