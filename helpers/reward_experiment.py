"""Reward warm start (sections 3.5.1 and 4.2.2), with the original protocol's biases removed.

One repeat of the experiment:

* a target map (frozen cells and holes) drawn as in data collection;
* phase 1 (unrewarded): a reward vector from the reward generator proposes a goal (its
  arrival-reward argmax). Candidates whose goal is not on an edge, lies on a hole or
  cannot be reached from the opposite edge are rejected and the next one is tried; the
  acceptance rate is reported. S goes to a random reachable cell of the opposite edge,
  and Q-learning runs with the sampled reward, episodes ending at holes and at that goal;
* phase 2 (rewarded, same holes): the user's goal goes to a random cell of a random
  *other* edge, S to a reachable cell of its opposite edge, and Q-learning with the true
  reward (1 on entering G) starts from several Q tables.

Runs ("arms") per repeat, all batched through :func:`helpers.qlearning.q_learning`:

==============  =====  ==========================================================
arm             phase  what it is
==============  =====  ==========================================================
phase1_gan      1      GAN reward, GAN goal (gives the prior Q)
phase1_true     1      true reward at the GAN's goal (figure 4.21, value agreement)
phase1_edge     1      true reward at a goal drawn uniformly from the edge cells
scratch         2      zero Q (the dissertation's baseline)
prior           2      Q of ``phase1_gan`` (the dissertation's method)
edge_prior      2      Q of ``phase1_edge`` (control a: does the GAN matter?)
goal_prior      2      Q of ``phase1_true`` (control c: the GAN's goal without the
                       rest of its reward: does the reward's shape matter?)
oracle          2      Q of ``scratch``, i.e. pre-trained on the user's own task
                       with the true reward (control b: an upper bound)
==============  =====  ==========================================================

Metrics per run: won fraction (wins / episodes) and interactions per win (environment
steps / wins). A run with no win has **infinite** interactions per win: it spent its whole
budget without one success, and any finite stand-in would invent a number. Order
statistics and rank tests stay meaningful; a mean over runs that include such a run is
infinite, which the tables show together with the count of such runs and two finite
summaries (the pooled ratio and the mean over runs with a win).
"""
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy import stats

from helpers.dissertation import TABLES_4_1_AND_4_2
from helpers.envs import TaskTables, tables_with_goal
from helpers.maps import EDGES, OPPOSITE, SIZE, edge_states, generate_map, hole_map, reachable
from helpers.policies import reaches_goal
from helpers.qlearning import QSettings, greedy_policy, q_learning
from helpers.rewards import N_FEATURES, NEXT_BLOCK, goal_state, reward_table

N_STATES = SIZE * SIZE
PHASE1_ARMS = ("phase1_gan", "phase1_true", "phase1_edge", "scratch")
PHASE2_ARMS = ("prior", "edge_prior", "goal_prior", "oracle")
PRIOR_OF = {"prior": "phase1_gan", "edge_prior": "phase1_edge", "goal_prior": "phase1_true", "oracle": "scratch"}
ARMS = PHASE1_ARMS + PHASE2_ARMS
USER_TASK_ARMS = ("scratch",) + PHASE2_ARMS
ARM_LABELS = {
    "scratch": "From scratch",
    "prior": "Prior Q (GAN)",
    "edge_prior": "Control a: edge-goal prior",
    "goal_prior": "Control c: GAN-goal prior",
    "oracle": "Control b: true-reward prior",
    "phase1_gan": "Phase 1, GAN reward",
    "phase1_true": "Phase 1, true reward at the GAN goal",
    "phase1_edge": "Phase 1, uniform edge goal",
}
TABLE_LABELS = {"scratch": "From scratch", "prior": "Prior Q"}  # the dissertation's column names
SHORT_LABELS = {"scratch": "scratch", "prior": "prior Q (GAN)", "edge_prior": "a: edge goal",
                "goal_prior": "c: GAN goal", "oracle": "b: true reward"}
GENERATOR_PATH = "models/reward_generator.keras"

DESCRIBE_ROWS = ["observations", "mean", "std", "min", "25th percentile", "50th percentile",
                 "75th percentile", "max"]


# ----------------------------------------------------------------------------- cells and edges

def edges_of(state, size=SIZE):
    """The edges (in EDGES order) a state lies on: none, one, or two for a corner."""
    r, c = divmod(int(state), size)
    on = {"top": r == 0, "bottom": r == size - 1, "left": c == 0, "right": c == size - 1}
    return tuple(e for e in EDGES if on[e])


def all_edge_states(size=SIZE):
    """The distinct states on any edge (28 on an 8x8 map)."""
    return np.unique(np.concatenate([edge_states(e, size) for e in EDGES]))


def start_candidates(holes, goal, goal_edges, size=SIZE):
    """Non-hole cells on the edges opposite ``goal_edges`` from which ``goal`` can be reached."""
    cells = np.unique(np.concatenate([edge_states(OPPOSITE[e], size) for e in goal_edges]))
    ok = reachable(holes, goal, size)[cells] & ~np.asarray(holes).reshape(-1)[cells] & (cells != goal)
    return cells[ok]


def place_start(holes, goal, goal_edges, rng, size=SIZE):
    """A uniformly random valid start for ``goal`` (see :func:`start_candidates`), or None."""
    if np.asarray(holes).reshape(-1)[goal]:
        return None
    cells = start_candidates(holes, goal, goal_edges, size)
    return int(rng.choice(cells)) if len(cells) else None


# ----------------------------------------------------------------------------- goals

def target_maps(n, rng, n_holes=7):
    """``n`` target hole maps made as in data collection (random goal edge, seeded map).

    Returns (hole maps (n, 8, 8), map seeds (n,), the edges used to draw them (n,)).
    """
    seeds = rng.integers(2**32, size=n, dtype=np.int64)
    map_edges = np.array(EDGES)[rng.integers(len(EDGES), size=n)]
    maps = np.stack([hole_map(generate_map(e, int(s), n_holes)) for e, s in zip(map_edges, seeds)])
    return maps, seeds, map_edges


@dataclass
class SampledGoals:
    """Goals accepted from the reward sampler, one per repeat, and what was rejected."""

    reward: np.ndarray       # (n, 132) the accepted reward vectors
    goal: np.ndarray         # (n,) their goal states (argmax of the s' block)
    start: np.ndarray        # (n,) start states on the opposite edge
    examined: np.ndarray     # (n,) candidates examined for each repeat (accepted one included)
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
    if start is None:
        return "goal unreachable from the opposite edge", goal, None
    return None, goal, start


def sample_goals(sampler, holes, seed, rng, pool_size=None, max_candidates=200_000):
    """Take reward candidates from ``sampler(n, seed) -> (n, 132)`` in order, in large
    pools (one sampler call each), and give each repeat the first one valid on its map."""
    n = len(holes)
    pool_size = pool_size or max(256, 16 * n)
    rewards, goals, starts = [], [], []
    examined = np.zeros(n, dtype=np.int64)
    rejected = {}
    pool, used, calls = np.empty((0, N_FEATURES)), 0, 0
    for i in range(n):
        while True:
            if used == len(pool):
                if examined.sum() >= max_candidates:
                    raise RuntimeError(f"no valid goal for repeat {i} after {examined.sum()} candidates: "
                                       f"rejections {rejected}")
                pool, used = np.asarray(sampler(pool_size, seed + calls), dtype=np.float64), 0
                calls += 1
            w = pool[used]
            used += 1
            examined[i] += 1
            reason, goal, start = candidate_verdict(w, holes[i], rng)
            if reason is None:
                break
            rejected[reason] = rejected.get(reason, 0) + 1
        rewards.append(w)
        goals.append(goal)
        starts.append(start)
    return SampledGoals(np.stack(rewards), np.array(goals), np.array(starts), examined, rejected)


def uniform_edge_goals(holes, rng):
    """Per map: a goal uniform over the edge cells (redrawn while invalid) and its start.

    Returns (goals, starts, redraws)."""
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
    """Per map: the user's goal on a random cell of a random edge that does not hold the
    phase-1 goal, S on a valid cell of its opposite edge (both redrawn while invalid).

    Returns (goals, starts, goal edges, redraws)."""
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


# ----------------------------------------------------------------------------- tasks and runs

def stack_tables(tables):
    """One TaskTables holding the tasks of several, in order."""
    return TaskTables(*(np.concatenate([getattr(t, k) for t in tables])
                        for k in ("next_state", "reward", "terminal", "goal", "start")))


def split(array, n_arms):
    """Split a batched (n_arms * n, ...) array into a list of n_arms (n, ...) arrays."""
    return np.split(np.asarray(array), n_arms)


@dataclass
class Experiment:
    """Everything one run of the protocol produced (kept in memory for the figures)."""

    settings: QSettings
    seed: int
    holes: np.ndarray         # (n, 8, 8) hole maps
    map_seeds: np.ndarray
    map_edges: np.ndarray
    sampled: SampledGoals
    maps: dict                # arm -> (n, 8, 8) maps with S and G
    tables: dict              # arm -> TaskTables
    q: dict                   # arm -> (n, S, A) final Q
    won: dict                 # arm -> (n, E) bool
    steps: dict               # arm -> (n, E) int
    visited: dict             # arm -> (n, S, A) bool, pairs the arm's own run took
    edge_goal: np.ndarray
    edge_start: np.ndarray
    user_goal: np.ndarray
    user_start: np.ndarray
    user_edge: np.ndarray
    redraws: dict             # "edge control" / "user goal" -> count

    @property
    def n_repeats(self):
        return len(self.holes)


def episode_count(n_repeats, settings):
    """Episodes the whole experiment runs (for a progress bar's total)."""
    return len(ARMS) * n_repeats * settings.n_episodes


def seeds_for(seed):
    """Independent generators for each random part of the protocol."""
    names = ("maps", "gan", "placement", "batch1", "batch2", "greedy")
    return dict(zip(names, (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(len(names)))))


def run_batches(tables, settings, rngs, progress=None):
    """Q-learning of every arm: phase-1 arms and scratch in one batch, then the arms
    that start from a prior Q in a second. Returns (q, won, steps, visited) dicts by arm."""
    q, won, steps, visited = {}, {}, {}, {}
    for arms, rng, prior in ((PHASE1_ARMS, rngs["batch1"], False), (PHASE2_ARMS, rngs["batch2"], True)):
        q_init = np.concatenate([q[PRIOR_OF[a]] for a in arms]) if prior else None
        result = q_learning(stack_tables([tables[a] for a in arms]), settings, rng=rng,
                            q_init=q_init, progress=progress)
        parts = (split(x, len(arms)) for x in (result.q, result.won, result.steps, result.visited))
        for a, qa, wa, sa, va in zip(arms, *parts):
            q[a], won[a], steps[a], visited[a] = qa, wa, sa, va
    return q, won, steps, visited


def run_experiment(sampler, n_repeats=100, seed=0, settings=QSettings(), n_holes=7, progress=None):
    """The whole protocol for ``n_repeats`` seeded repeats; ``sampler(n, seed)`` gives
    (n, 132) reward vectors (the GAN's :func:`helpers.gans.sample_rewards`, or a stand-in)."""
    rngs = seeds_for(seed)
    holes, map_seeds, map_edges = target_maps(n_repeats, rngs["maps"], n_holes)
    is_hole = holes.reshape(n_repeats, -1) == "H"
    sampled = sample_goals(sampler, is_hole, int(rngs["gan"].integers(2**31)), rngs["placement"])
    edge_goal, edge_start, edge_redraws = uniform_edge_goals(is_hole, rngs["placement"])
    user_goal, user_start, user_edge, user_redraws = user_goals(is_hole, sampled.goal, rngs["placement"])
    # three distinct tasks per repeat: the GAN's goal (under the GAN's reward for phase1_gan,
    # the true reward for phase1_true; episodes end at the holes and at G either way), the
    # control's edge goal, and the user's goal shared by every arm that learns the user's task
    gan_goal, gan_maps = tables_with_goal(holes, sampled.goal, sampled.start)
    edge_task, edge_maps = tables_with_goal(holes, edge_goal, edge_start)
    user_task, user_maps = tables_with_goal(holes, user_goal, user_start)
    tables = {"phase1_gan": gan_goal.with_reward(reward_table(sampled.reward, gan_goal.next_state)),
              "phase1_true": gan_goal, "phase1_edge": edge_task, **dict.fromkeys(USER_TASK_ARMS, user_task)}
    maps = {"phase1_gan": gan_maps, "phase1_true": gan_maps, "phase1_edge": edge_maps,
            **dict.fromkeys(USER_TASK_ARMS, user_maps)}
    q, won, steps, visited = run_batches(tables, settings, rngs, progress)
    return Experiment(settings, seed, holes, map_seeds, map_edges, sampled,
                      maps, tables, q, won, steps, visited,
                      edge_goal, edge_start, user_goal, user_start, user_edge,
                      {"edge control": edge_redraws, "user goal": user_redraws})


# ----------------------------------------------------------------------------- metrics

def per_win(total, wins):
    """Cost per win: ``total`` / ``wins``, inf where there was no win."""
    return np.where(wins > 0, total / np.maximum(wins, 1), np.inf)


def run_metrics(won, steps):
    """Per-run metrics from episode logs won (n, E) bool and steps (n, E) int.

    won_fraction = wins / episodes; interactions = all env steps; interactions_per_win =
    interactions / wins (inf with no win); first_win = 1-based episode of the first win
    (inf with no win); early_wins = wins in the first quarter of the episodes (the first
    500 of 2000, the window of the author's skip rule)."""
    won, steps = np.atleast_2d(won).astype(bool), np.atleast_2d(steps)
    wins = won.sum(axis=1)
    interactions = steps.sum(axis=1)
    first = np.where(won.any(axis=1), won.argmax(axis=1) + 1.0, np.inf)
    early = won[:, :max(1, won.shape[1] // 4)].sum(axis=1)
    return {"wins": wins, "interactions": interactions, "won_fraction": wins / won.shape[1],
            "interactions_per_win": per_win(interactions, wins), "first_win": first, "early_wins": early}


def value_agreement(q_a, q_b, terminal):
    """(n,) Pearson correlation of V = max_a Q of two runs over each task's non-terminal states."""
    out = []
    for qa, qb, term in zip(q_a, q_b, terminal):
        va, vb = qa.max(axis=1)[~term], qb.max(axis=1)[~term]
        ok = va.std() > 0 and vb.std() > 0
        out.append(np.corrcoef(va, vb)[0, 1] if ok else np.nan)
    return np.array(out)


def states_text(states):
    """State ids as one space-separated string (for a CSV cell)."""
    return " ".join(str(int(s)) for s in states)


def runs_frame(exp):
    """The per-repeat table: task layout, sampling, and every arm's metrics.

    Columns ``{metric}_{arm}`` for each arm, plus ``charged_interactions_per_win_{arm}``
    for the arms with a prior: (phase-1 + phase-2 interactions) / phase-2 wins."""
    n = exp.n_repeats
    frame = pd.DataFrame({
        "repeat": np.arange(n), "seed": exp.seed, "map_seed": exp.map_seeds, "map_edge": exp.map_edges,
        "holes": [states_text(np.flatnonzero(h.reshape(-1) == "H")) for h in exp.holes],
        "gan_goal": exp.sampled.goal, "gan_start": exp.sampled.start,
        "gan_candidates": exp.sampled.examined,
        "gan_goal_reward": exp.sampled.reward[:, NEXT_BLOCK].max(axis=1),
        "gan_runner_up_reward": np.sort(exp.sampled.reward[:, NEXT_BLOCK], axis=1)[:, -2],
        "edge_goal": exp.edge_goal, "edge_start": exp.edge_start,
        "user_goal": exp.user_goal, "user_start": exp.user_start, "user_edge": exp.user_edge,
        "n_episodes": exp.settings.n_episodes,
    })
    greedy_rng = seeds_for(exp.seed)["greedy"]
    metrics = {}
    for arm in ARMS:
        m = run_metrics(exp.won[arm], exp.steps[arm])
        policy = greedy_policy(exp.q[arm], greedy_rng)
        m["greedy_win"] = reaches_goal(policy, exp.tables[arm], max_steps=exp.settings.max_steps)
        metrics[arm] = m
        for key, values in m.items():
            frame[f"{key}_{arm}"] = values
    for arm in PHASE2_ARMS:
        total = metrics[arm]["interactions"] + metrics[PRIOR_OF[arm]]["interactions"]
        frame[f"charged_interactions_per_win_{arm}"] = per_win(total, metrics[arm]["wins"])
    frame["value_corr_gan_vs_true"] = value_agreement(exp.q["phase1_gan"], exp.q["phase1_true"],
                                                      exp.tables["phase1_gan"].terminal)
    return frame


def sampling_report(exp):
    """How the GAN's candidates fared: examined, accepted, acceptance rate, rejections by
    reason, and the redraws needed to place the control and user goals."""
    s = exp.sampled
    rows = {"candidates examined": int(s.examined.sum()), "accepted": len(s.goal),
            "acceptance rate": round(float(s.acceptance_rate), 4)}
    rows.update({f"rejected: {k}": v for k, v in sorted(s.rejected.items())})
    rows.update({f"redraws: {k}": v for k, v in exp.redraws.items()})
    return pd.Series(rows, name="value").to_frame()


# ----------------------------------------------------------------------------- tables

def quantile(values, q):
    """Linear-interpolation quantile (pandas' default) that keeps +inf values meaningful."""
    x = np.sort(np.asarray(values, dtype=float))
    pos = (len(x) - 1) * q
    lo, hi = int(np.floor(pos)), int(np.ceil(pos))
    if lo == hi or x[lo] == x[hi]:
        return x[lo]
    with np.errstate(invalid="ignore"):  # -inf next to +inf: undefined
        return x[lo] + (x[hi] - x[lo]) * (pos - lo)


def describe(values):
    """pandas-``describe()`` rows with the dissertation's labels; infinite values give an
    infinite mean and std (their spread is unbounded), while the order statistics stay exact."""
    x = np.asarray(values, dtype=float)
    if len(x) == 0:
        return pd.Series([0] + [np.nan] * (len(DESCRIBE_ROWS) - 1), index=DESCRIBE_ROWS)
    finite = np.isfinite(x).all()
    stats_ = [len(x), x.mean() if finite else np.inf, x.std(ddof=1) if finite and len(x) > 1 else
              (np.inf if not finite else np.nan), x.min()]
    stats_ += [quantile(x, q) for q in (0.25, 0.5, 0.75)] + [x.max()]
    return pd.Series(stats_, index=DESCRIBE_ROWS)


def ratio_extras(runs, arm, prefix="interactions_per_win"):
    """Finite summaries of a cost-per-win column: runs with no win, pooled ratio (all
    interactions / all wins) and the mean over the runs that won at least once."""
    per_win = runs[f"{prefix}_{arm}"].to_numpy(float)
    total = runs[f"interactions_{arm}"].to_numpy(float)
    if prefix.startswith("charged"):
        total = total + runs[f"interactions_{PRIOR_OF[arm]}"].to_numpy(float)
    wins = runs[f"wins_{arm}"].to_numpy(float)
    return pd.Series({"runs without a win": float((wins == 0).sum()),
                      "pooled (all interactions / all wins)": total.sum() / wins.sum() if wins.sum() else np.inf,
                      "mean over runs with a win": per_win[wins > 0].mean() if (wins > 0).any() else np.nan})


def arm_table(runs, metric, arms=("scratch", "prior")):
    """describe() of ``metric`` for each arm (columns labelled as in the dissertation)."""
    cols = {TABLE_LABELS.get(a, ARM_LABELS[a]): describe(runs[f"{metric}_{a}"]) for a in arms}
    table = pd.DataFrame(cols)
    if "interactions_per_win" in metric:
        extras = pd.DataFrame({c: ratio_extras(runs, a, metric) for c, a in zip(cols, arms)})
        table = pd.concat([table, extras])
    return table


def side_by_side(runs, metric):
    """This repository's table beside the dissertation's (two-level columns)."""
    ours = arm_table(runs, metric)
    theirs = pd.DataFrame(TABLES_4_1_AND_4_2[metric], index=DESCRIBE_ROWS).reindex(ours.index)
    return pd.concat({"this repository": ours, "dissertation": theirs}, axis=1)


AUTHOR_CHECKED_ARMS = ("phase1_gan", "phase1_true", "prior", "scratch")  # the four runs of the author's script
AUTHOR_MIN_WINS = 5


def author_skip_rule(runs):
    """(n,) bool: the repeats the author's script would have kept, i.e. those in which each
    of its four runs won at least 5 episodes within the first 500 (our ``early_wins``)."""
    return np.logical_and.reduce([runs[f"early_wins_{a}"] >= AUTHOR_MIN_WINS for a in AUTHOR_CHECKED_ARMS])


def paper_tables(runs):
    """Tables 4.1 (won fraction) and 4.2 (interactions per win), this repository's numbers
    beside the dissertation's: {"4.1": df, "4.2": df}."""
    return {"4.1": side_by_side(runs, "won_fraction"), "4.2": side_by_side(runs, "interactions_per_win")}


def skip_rule_tables(runs):
    """Tables 4.1 and 4.2 over only the repeats the author's skip rule keeps (to see how
    much of the dissertation's picture that filter can explain)."""
    return paper_tables(runs[author_skip_rule(runs)])


def dissertation_tables(path="results/reward_runs.csv"):
    """:func:`paper_tables` from a saved per-repeat CSV."""
    from helpers.artifacts import load_csv

    return paper_tables(load_csv(path))


# ----------------------------------------------------------------------------- paired statistics

def paired_differences(x, y):
    """x - y per repeat, with inf - inf (both never won) counted as a tie (0)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    with np.errstate(invalid="ignore"):
        d = x - y
    return np.where(np.isinf(x) & np.isinf(y) & (x == y), 0.0, d)


def bootstrap_ci(d, statistic, rng, n_boot=10_000, level=0.95):
    """Percentile bootstrap CI of ``statistic(sample, axis=1)`` over resampled repeats."""
    d = np.asarray(d, float)
    idx = rng.integers(len(d), size=(n_boot, len(d)))
    with np.errstate(invalid="ignore"):
        boot = statistic(d[idx], axis=1)
    return percentile_interval(boot, level)


def percentile_interval(boot, level=0.95):
    """(low, high) percentiles of bootstrap replicates, taken as order statistics (no
    interpolation), so that infinite replicates give infinite, not undefined, bounds."""
    tail = (1 - level) / 2
    return np.quantile(boot, tail, method="lower"), np.quantile(boot, 1 - tail, method="higher")


def pooled_ratio_ci(runs, arm, baseline, rng, n_boot=10_000, level=0.95, charged=False):
    """Paired bootstrap CI of pooled(arm) - pooled(baseline), pooled = sum interactions / sum wins."""
    def parts(a, charge):
        total = runs[f"interactions_{a}"].to_numpy(float)
        if charge:
            total = total + runs[f"interactions_{PRIOR_OF[a]}"].to_numpy(float)
        return total, runs[f"wins_{a}"].to_numpy(float)

    (ta, wa), (tb, wb) = parts(arm, charged), parts(baseline, False)
    idx = rng.integers(len(runs), size=(n_boot, len(runs)))
    with np.errstate(divide="ignore", invalid="ignore"):
        point = ta.sum() / wa.sum() - tb.sum() / wb.sum()
        boot = ta[idx].sum(1) / wa[idx].sum(1) - tb[idx].sum(1) / wb[idx].sum(1)
    return (point, *percentile_interval(boot, level))


def wilcoxon_test(d):
    """Two-sided Wilcoxon signed-rank test on paired differences (zeros dropped).
    Returns (statistic, p-value), NaN when every difference is zero."""
    d = np.asarray(d, float)
    if not np.any(d != 0):
        return np.nan, np.nan
    res = stats.wilcoxon(d[d != 0])
    return float(res.statistic), float(res.pvalue)


def compare(runs, metric, arm, baseline="scratch", seed=0, n_boot=10_000, higher_is_better=True,
            baseline_metric=None):
    """One paired comparison over repeats of column ``{metric}_{arm}`` against
    ``{baseline_metric or metric}_{baseline}``: differences are arm - baseline."""
    x = runs[f"{metric}_{arm}"]
    y = runs[f"{baseline_metric or metric}_{baseline}"]
    d = paired_differences(x, y)
    rng = np.random.default_rng(seed)
    finite = np.isfinite(d).all()
    mean_lo, mean_hi = bootstrap_ci(d, np.mean, rng, n_boot) if finite else (np.nan, np.nan)
    med_lo, med_hi = bootstrap_ci(d, np.median, rng, n_boot)
    stat, p = wilcoxon_test(d)
    better = (d > 0) if higher_is_better else (d < 0)
    return {"metric": metric, "arm": arm, "baseline": baseline, "repeats": len(d),
            "arm better": int(better.sum()), "ties": int((d == 0).sum()),
            "mean difference": d.mean() if finite else np.nan, "mean CI low": mean_lo, "mean CI high": mean_hi,
            "median difference": quantile(d, 0.5), "median CI low": med_lo, "median CI high": med_hi,
            "Wilcoxon W": stat, "p-value": p}


def comparisons(runs, seed=0, n_boot=10_000):
    """Every prior arm against scratch on won fraction, interactions per win and the
    charged view (phase 1's interactions added to the arm), and the GAN prior against
    controls a and c. Differences are arm - baseline; a NaN mean means some run never won."""
    rows = []
    for arm in PHASE2_ARMS:
        rows.append(compare(runs, "won_fraction", arm, seed=seed, n_boot=n_boot))
        rows.append(compare(runs, "interactions_per_win", arm, seed=seed, n_boot=n_boot, higher_is_better=False))
        rows.append(compare(runs, "charged_interactions_per_win", arm, seed=seed, n_boot=n_boot,
                            higher_is_better=False, baseline_metric="interactions_per_win"))
    for baseline in ("edge_prior", "goal_prior"):
        for metric, higher in (("won_fraction", True), ("interactions_per_win", False)):
            rows.append(compare(runs, metric, "prior", baseline=baseline, seed=seed, n_boot=n_boot,
                                higher_is_better=higher))
    return pd.DataFrame(rows)


def pooled_comparisons(runs, seed=0, n_boot=10_000):
    """Pooled interactions per win (sum of interactions / sum of wins) of each prior arm
    minus scratch's, uncharged and charged with phase 1, with paired bootstrap CIs."""
    rows = []
    for charged in (False, True):
        for arm in PHASE2_ARMS:
            point, lo, hi = pooled_ratio_ci(runs, arm, "scratch", np.random.default_rng(seed), n_boot,
                                            charged=charged)
            rows.append({"arm": arm, "phase 1 charged": charged, "pooled difference": point,
                         "CI low": lo, "CI high": hi})
    return pd.DataFrame(rows)


# ----------------------------------------------------------------------------- stand-in sampler

def one_hot_sampler(n, seed, off_edge=0.3, noise=0.002):
    """A stand-in for the reward generator (tests and benchmarks only, not the GAN):
    s'-block one-hot vectors at random cells, a share ``off_edge`` of them in the interior."""
    rng = np.random.default_rng(seed)
    edge, interior = all_edge_states(), np.setdiff1d(np.arange(N_STATES), all_edge_states())
    cells = np.where(rng.random(n) < off_edge, rng.choice(interior, n), rng.choice(edge, n))
    w = rng.normal(0, noise, (n, N_FEATURES))
    w[np.arange(n), NEXT_BLOCK.start + cells] = 1.0
    return w


def gan_sampler(data_dir):
    """``sampler(n, seed)`` drawing from the trained reward generator in ``data_dir``
    (an ArtifactError naming notebooks/02_reward_gan.ipynb if it is missing)."""
    from helpers.artifacts import require

    path = require(f"{data_dir}/{GENERATOR_PATH}")  # before importing TensorFlow
    from helpers.gans import load_generator, sample_rewards

    generator = load_generator(path)
    return lambda n, seed: sample_rewards(generator, n, seed)


# ----------------------------------------------------------------------------- plain-language summary

def summary_lines(runs, comps):
    """One sentence per comparison of the prior arms with scratch (and of the GAN prior
    with control a), with the numbers they rest on."""
    lines = []
    for _, row in comps.iterrows():
        better = "more" if row["metric"] == "won_fraction" else "fewer"
        what = {"won_fraction": "won fraction", "interactions_per_win": "interactions per win",
                "charged_interactions_per_win": "interactions per win, phase 1 charged"}[row["metric"]]
        mean = ("mean difference undefined (a run never won)" if np.isnan(row["mean difference"]) else
                f"mean difference {row['mean difference']:+.4g} "
                f"[95% CI {row['mean CI low']:+.4g}, {row['mean CI high']:+.4g}]")
        lines.append(
            f"{what}: {ARM_LABELS[row['arm']]} vs {ARM_LABELS[row['baseline']]}: {better} in "
            f"{row['arm better']}/{row['repeats']} repeats ({row['ties']} ties); {mean}; median difference "
            f"{row['median difference']:+.4g} [95% CI {row['median CI low']:+.4g}, {row['median CI high']:+.4g}]; "
            f"Wilcoxon p = {row['p-value']:.2g}")
    return lines


# ----------------------------------------------------------------------------- figures

def values_of(q):
    """V(s) = max_a Q(s, a) as an 8x8 grid."""
    return np.asarray(q).max(axis=-1).reshape(SIZE, SIZE)


TYPICAL_COLUMNS = ("won_fraction_phase1_true", "won_fraction_scratch", "won_fraction_prior")


def typical_repeat(runs, columns=TYPICAL_COLUMNS):
    """The repeat closest to the median in all ``columns`` at once: the smallest sum of
    |percentile rank - 0.5| (for the figures)."""
    distance = sum((runs[c].rank(pct=True) - 0.5).abs() for c in columns)
    return int(runs["repeat"].iloc[int(np.argmin(distance.to_numpy()))])


def plot_example(exp, i=0):
    """Figures 4.19 to 4.24 for repeat ``i``, with the sampled reward and control a."""
    import matplotlib.pyplot as plt

    from helpers.plots import draw_map, draw_values
    from helpers.rewards import arrival_reward

    p1, p2 = exp.maps["phase1_gan"][i], exp.maps["prior"][i]
    fig, axes = plt.subplots(2, 4, figsize=(22, 10))
    draw_values(axes[0, 0], arrival_reward(exp.sampled.reward[i]), desc=p1, fmt=".1f",
                title="sampled reward: arrival reward R(., ., s')")
    draw_map(axes[0, 1], p1, title="4.19: target map, G from the sampled reward")
    draw_values(axes[0, 2], values_of(exp.q["phase1_true"][i]), desc=p1, title="4.21: V, true reward")
    draw_values(axes[0, 3], values_of(exp.q["phase1_gan"][i]), desc=p1, title="4.22: V, sampled reward")
    draw_map(axes[1, 0], p2, title="4.20: same holes, the user's S and G")
    draw_values(axes[1, 1], values_of(exp.q["prior"][i]), desc=p2, title="4.23: V after phase 2, prior Q")
    draw_values(axes[1, 2], values_of(exp.q["scratch"][i]), desc=p2, title="4.24: V after phase 2, from scratch")
    draw_values(axes[1, 3], values_of(exp.q["edge_prior"][i]), desc=p2,
                title="control a: V after phase 2, uniform-edge prior")
    fig.suptitle(f"repeat {i}")
    fig.tight_layout()
    return fig


def smooth(x, window):
    """Trailing moving average along the last axis (the first window-1 points average fewer)."""
    x = np.asarray(x, dtype=float)
    c = np.cumsum(x, axis=-1)
    c[..., window:] = c[..., window:] - c[..., :-window]
    return c / np.minimum(np.arange(1, x.shape[-1] + 1), window)


def mean_band(ax, x, curves, label, **style):
    """Mean over repeats with a ±1.96 standard-error band."""
    m = curves.mean(axis=0)
    se = curves.std(axis=0, ddof=1) / np.sqrt(len(curves)) if len(curves) > 1 else np.zeros_like(m)
    ax.plot(x, m, label=label, **style)
    ax.fill_between(x, m - 1.96 * se, m + 1.96 * se, alpha=0.2, **style)


def plot_learning_curves(exp, window=50):
    """Won fraction against episode (smoothed, mean over repeats) for the phase-1 and the
    phase-2 arms, and user-task wins against all interactions spent (phase 1 charged)."""
    import matplotlib.pyplot as plt

    episodes = np.arange(1, exp.settings.n_episodes + 1)
    fig, axes = plt.subplots(1, 3, figsize=(19, 5))
    for arm in ("phase1_gan", "phase1_true", "phase1_edge"):
        mean_band(axes[0], episodes, smooth(exp.won[arm], window), ARM_LABELS[arm])
    for arm in USER_TASK_ARMS:
        mean_band(axes[1], episodes, smooth(exp.won[arm], window), ARM_LABELS[arm])
    for arm in USER_TASK_ARMS:
        spent = np.cumsum(exp.steps[arm], axis=1).mean(axis=0)
        if arm in PRIOR_OF:
            spent = spent + exp.steps[PRIOR_OF[arm]].sum(axis=1).mean()
        axes[2].plot(spent, np.cumsum(exp.won[arm], axis=1).mean(axis=0), label=ARM_LABELS[arm])
    axes[0].set(title="phase 1: won fraction (own goal)", xlabel="episode", ylabel=f"won fraction ({window}-episode mean)")
    axes[1].set(title="phase 2: won fraction (user's goal)", xlabel="episode", ylabel=f"won fraction ({window}-episode mean)")
    axes[2].set(title="user-task wins against all interactions (phase 1 charged)",
                xlabel="environment interactions (mean over repeats)", ylabel="user-task wins (mean)")
    for ax in axes:
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_distributions(runs):
    """Per-repeat won fraction and interactions per win of the phase-2 arms (runs without a
    win drawn at the top edge), and the paired won-fraction differences against scratch."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(19, 5))
    labels = [SHORT_LABELS[a] for a in USER_TASK_ARMS]
    axes[0].boxplot([runs[f"won_fraction_{a}"] for a in USER_TASK_ARMS], tick_labels=labels)
    axes[0].set(title="won fraction per repeat", ylabel="won fraction")
    per_win = [runs[f"interactions_per_win_{a}"].to_numpy(float) for a in USER_TASK_ARMS]
    top = max(np.nanmax(np.where(np.isfinite(x), x, np.nan)) for x in per_win) * 1.5
    axes[1].boxplot([np.where(np.isfinite(x), x, top) for x in per_win], tick_labels=labels)
    axes[1].set(yscale="log", title=f"interactions per win (no win drawn at {top:.3g})",
                ylabel="interactions / wins")
    for a in PHASE2_ARMS:
        d = runs[f"won_fraction_{a}"] - runs["won_fraction_scratch"]
        axes[2].hist(d, bins=30, alpha=0.5, label=ARM_LABELS[a])
    axes[2].axvline(0, color="black", lw=1)
    axes[2].set(title="paired won-fraction difference, arm - scratch", xlabel="difference", ylabel="repeats")
    axes[2].legend(fontsize=8)
    fig.tight_layout()
    return fig


# ----------------------------------------------------------------------------- more tables

def charged_table(runs):
    """Interactions per win with phase 1's interactions charged to the arms that use it,
    beside scratch's own (scratch has no phase 1)."""
    table = arm_table(runs, "charged_interactions_per_win", PHASE2_ARMS)
    scratch = arm_table(runs, "interactions_per_win", ("scratch",))
    return pd.concat([scratch, table], axis=1)


def outcome_table(runs, arms=USER_TASK_ARMS):
    """Per arm: share of repeats whose final greedy policy reaches G, runs without a win,
    and the median episode of the first win."""
    return pd.DataFrame({
        TABLE_LABELS.get(a, ARM_LABELS[a]): {
            "final greedy policy reaches G": runs[f"greedy_win_{a}"].mean(),
            "runs without a win": int((runs[f"wins_{a}"] == 0).sum()),
            "median episode of first win": quantile(runs[f"first_win_{a}"], 0.5),
        } for a in arms})
