"""Reward warm start (sections 3.5.1 and 4.2.2), with the original protocol's biases removed.

One repeat of the experiment:

* a target map (frozen cells and holes) from :func:`helpers.env.maps.target_maps`, the maps of the
  A2C experiment in the same order;
* phase 1 (unrewarded): a reward vector from the reward generator proposes a goal (its
  arrival-reward argmax). Candidates whose goal is not on an edge, lies on a hole or
  cannot be reached from the opposite edge are rejected and the next one is tried; the
  acceptance rate is reported. S goes to a random reachable cell of the opposite edge,
  and Q-learning runs with the sampled reward, episodes ending at holes and at that goal;
* phase 2 (rewarded, same holes): the user's goal goes to a random cell of a random
  *other* edge, S to a reachable cell of its opposite edge, and Q-learning with the true
  reward (1 on entering G) starts from several Q tables.

Runs ("arms") per repeat, all batched through :func:`helpers.learners.qlearning.q_learning`:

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

Goals and starts come from :mod:`helpers.experiments.reward.goals`, tables and paired tests of the per-repeat
table from :mod:`helpers.experiments.reward.tables`, the across-generator view from :mod:`helpers.experiments.reward.seeds`.

Metrics per run: won fraction (wins / episodes) and interactions per win (environment
steps / wins). A run with no win has **infinite** interactions per win: it spent its whole
budget without one success, and any finite stand-in would invent a number. Order
statistics and rank tests stay meaningful; a mean over runs that include such a run is
infinite, which the tables show together with the count of such runs and two finite
summaries (the pooled ratio and the mean over runs with a win).
"""
from dataclasses import dataclass

import numpy as np
import pandas as pd

from helpers.env.frozenlake import TaskTables, tables_with_goal
from helpers.env.maps import N_HOLES, hole_map, target_maps
from helpers.env.policies import reaches_goal
from helpers.learners.qlearning import QSettings, greedy_policy, q_learning
from helpers.experiments.reward.goals import SampledGoals, sample_goals, uniform_edge_goals, user_goals
from helpers.env.rewards import NEXT_BLOCK, reward_table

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
    names = ("gan", "placement", "batch1", "batch2", "greedy")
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


def run_experiment(sampler, n_repeats=100, seed=0, settings=QSettings(), n_holes=N_HOLES, avoid_seeds=(),
                   progress=None):
    """The whole protocol for ``n_repeats`` seeded repeats; ``sampler(n, seed)`` gives (n, 132)
    reward vectors (the GAN's :func:`helpers.generators.gans.sample_rewards`, or a stand-in). The target
    maps are :func:`helpers.env.maps.target_maps` ``(n_repeats, seed, avoid_seeds)`` with their S and G
    removed: the A2C experiment's maps, in the same order, for the same seed and avoided seeds."""
    rngs = seeds_for(seed)
    maps, map_edges, map_seeds = target_maps(n_repeats, seed, avoid_seeds=avoid_seeds, n_holes=n_holes)
    holes = np.stack([hole_map(m) for m in maps])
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
