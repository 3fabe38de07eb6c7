"""The reward warm start's protocol (sections 3.5.1 and 4.2.2; notebook 04 describes it), many repeats at once.

A repeat is one target map. Every arm runs in one of two batched Q-learning calls: ``PHASE1_ARMS`` from zero
Q tables, then ``PHASE2_ARMS`` from the final Q of ``PRIOR_OF[arm]``. A run with no win has infinite
interactions per win (no finite stand-in is invented).
"""

from dataclasses import dataclass

import numpy as np
import pandas as pd

from helpers.env.frozenlake import TaskTables, tables_with_goal
from helpers.env.maps import N_HOLES, hole_map, target_maps
from helpers.env.policies import reaches_goal
from helpers.env.rewards import NEXT_BLOCK, reward_table
from helpers.experiments.reward.goals import SampledGoals, sample_goals, uniform_edge_goals, user_goals
from helpers.learners.qlearning import QSettings, greedy_policy, q_learning

PHASE1_ARMS = ("phase1_gan", "phase1_true", "phase1_edge", "scratch")  # first batch: Q starts at zero
PHASE2_ARMS = ("prior", "edge_prior", "goal_prior", "oracle")  # second batch: Q of PRIOR_OF[arm]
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
SHORT_LABELS = {
    "scratch": "scratch",
    "prior": "prior Q (GAN)",
    "edge_prior": "a: edge goal",
    "goal_prior": "c: GAN goal",
    "oracle": "b: true reward",
}


@dataclass
class Experiment:
    """Everything one run of the protocol produced (kept in memory for the figures)."""

    settings: QSettings
    seed: int
    holes: np.ndarray  # (n, 8, 8) hole maps
    map_seeds: np.ndarray
    map_edges: np.ndarray
    sampled: SampledGoals
    maps: dict  # arm -> (n, 8, 8) maps with S and G
    tables: dict  # arm -> TaskTables
    q: dict  # arm -> (n, S, A) final Q
    won: dict  # arm -> (n, E) bool
    steps: dict  # arm -> (n, E) int
    visited: dict  # arm -> (n, S, A) bool, pairs the arm's own run took
    edge_goal: np.ndarray
    edge_start: np.ndarray
    user_goal: np.ndarray
    user_start: np.ndarray
    user_edge: np.ndarray
    redraws: dict  # "edge control" / "user goal" -> count


def seeds_for(seed):
    """{part: numpy Generator}: independent streams for each random part of the protocol."""
    names = ("gan", "placement", "batch1", "batch2", "greedy")
    return dict(zip(names, (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(len(names)))))


def run_batches(tables, settings, rngs, progress=None):
    """(q, won, steps, visited), dicts by arm, of Q-learning every arm on its ``tables[arm]``: PHASE1_ARMS
    in one batch, then PHASE2_ARMS from their priors' final Q in a second."""
    q, won, steps, visited = {}, {}, {}, {}
    for arms, rng, prior in ((PHASE1_ARMS, rngs["batch1"], False), (PHASE2_ARMS, rngs["batch2"], True)):
        q_init = np.concatenate([q[PRIOR_OF[a]] for a in arms]) if prior else None
        batch = TaskTables(
            *(
                np.concatenate([getattr(tables[a], k) for a in arms])
                for k in ("next_state", "reward", "terminal", "goal", "start")
            )
        )
        result = q_learning(batch, settings, rng=rng, q_init=q_init, progress=progress)
        parts = (np.split(np.asarray(x), len(arms)) for x in (result.q, result.won, result.steps, result.visited))
        for a, qa, wa, sa, va in zip(arms, *parts):
            q[a], won[a], steps[a], visited[a] = qa, wa, sa, va
    return q, won, steps, visited


def run_experiment(
    sampler, n_repeats=100, seed=0, settings=QSettings(), n_holes=N_HOLES, avoid_seeds=(), progress=None
):
    """The :class:`Experiment` of ``n_repeats`` seeded repeats; ``sampler(n, seed)`` gives (n, 132) reward
    vectors (a generator's or a stand-in); the maps are ``target_maps(n_repeats, seed, avoid_seeds)``."""
    rngs = seeds_for(seed)
    maps, map_edges, map_seeds = target_maps(n_repeats, seed, avoid_seeds=avoid_seeds, n_holes=n_holes)
    holes = np.stack([hole_map(m) for m in maps])
    is_hole = holes.reshape(n_repeats, -1) == "H"
    sampled = sample_goals(sampler, is_hole, int(rngs["gan"].integers(2**31)), rngs["placement"])
    edge_goal, edge_start, edge_redraws = uniform_edge_goals(is_hole, rngs["placement"])
    user_goal, user_start, user_edge, user_redraws = user_goals(is_hole, sampled.goal, rngs["placement"])
    # three tasks per repeat: the GAN's goal (its reward for phase1_gan, the true one for phase1_true),
    # the control's edge goal, and the user's goal shared by every arm that learns the user's task
    gan_goal, gan_maps = tables_with_goal(holes, sampled.goal, sampled.start)
    edge_task, edge_maps = tables_with_goal(holes, edge_goal, edge_start)
    user_task, user_maps = tables_with_goal(holes, user_goal, user_start)
    tables = {
        "phase1_gan": gan_goal.with_reward(reward_table(sampled.reward, gan_goal.next_state)),
        "phase1_true": gan_goal,
        "phase1_edge": edge_task,
        **dict.fromkeys(USER_TASK_ARMS, user_task),
    }
    maps = {
        "phase1_gan": gan_maps,
        "phase1_true": gan_maps,
        "phase1_edge": edge_maps,
        **dict.fromkeys(USER_TASK_ARMS, user_maps),
    }
    return Experiment(
        settings,
        seed,
        holes,
        map_seeds,
        map_edges,
        sampled,
        maps,
        tables,
        *run_batches(tables, settings, rngs, progress),  # q, won, steps, visited
        edge_goal,
        edge_start,
        user_goal,
        user_start,
        user_edge,
        {"edge control": edge_redraws, "user goal": user_redraws},
    )


def per_win(total, wins):
    """Cost per win: ``total`` / ``wins``, inf where there was no win."""
    return np.where(wins > 0, total / np.maximum(wins, 1), np.inf)


def run_metrics(won, steps):
    """{metric: (n,)} from episode logs won (n, E) bool and steps (n, E): wins, interactions, won_fraction,
    interactions_per_win and first_win (1-based; both inf with no win), early_wins (in the first quarter)."""
    won, steps = np.atleast_2d(won).astype(bool), np.atleast_2d(steps)
    wins, interactions = won.sum(axis=1), steps.sum(axis=1)
    first = np.where(won.any(axis=1), won.argmax(axis=1) + 1.0, np.inf)
    early = won[:, : max(1, won.shape[1] // 4)].sum(axis=1)
    return {
        "wins": wins,
        "interactions": interactions,
        "won_fraction": wins / won.shape[1],
        "interactions_per_win": per_win(interactions, wins),
        "first_win": first,
        "early_wins": early,
    }


def value_agreement(q_a, q_b, terminal):
    """(n,) Pearson correlation of V = max_a Q of two runs over each task's non-terminal states."""
    out = []
    for qa, qb, term in zip(q_a, q_b, terminal):
        va, vb = qa.max(axis=1)[~term], qb.max(axis=1)[~term]
        out.append(np.corrcoef(va, vb)[0, 1] if va.std() > 0 and vb.std() > 0 else np.nan)
    return np.array(out)


def runs_frame(exp):
    """The per-repeat table of an :class:`Experiment`: task layout, sampling, ``{metric}_{arm}`` of every arm,
    ``charged_interactions_per_win_{arm}`` = (phase-1 + phase-2 interactions) / phase-2 wins."""
    frame = pd.DataFrame(
        {
            "repeat": np.arange(len(exp.holes)),
            "seed": exp.seed,
            "map_seed": exp.map_seeds,
            "map_edge": exp.map_edges,
            "holes": [" ".join(str(int(s)) for s in np.flatnonzero(h.reshape(-1) == "H")) for h in exp.holes],
            "gan_goal": exp.sampled.goal,
            "gan_start": exp.sampled.start,
            "gan_candidates": exp.sampled.examined,
            "gan_goal_reward": exp.sampled.reward[:, NEXT_BLOCK].max(axis=1),
            "gan_runner_up_reward": np.sort(exp.sampled.reward[:, NEXT_BLOCK], axis=1)[:, -2],
            "edge_goal": exp.edge_goal,
            "edge_start": exp.edge_start,
            "user_goal": exp.user_goal,
            "user_start": exp.user_start,
            "user_edge": exp.user_edge,
            "n_episodes": exp.settings.n_episodes,
        }
    )
    greedy_rng = seeds_for(exp.seed)["greedy"]
    metrics = {}
    for arm in ARMS:
        m = run_metrics(exp.won[arm], exp.steps[arm])
        m["greedy_win"] = reaches_goal(
            greedy_policy(exp.q[arm], greedy_rng), exp.tables[arm], max_steps=exp.settings.max_steps
        )
        metrics[arm] = m
        for key, values in m.items():
            frame[f"{key}_{arm}"] = values
    for arm in PHASE2_ARMS:
        total = metrics[arm]["interactions"] + metrics[PRIOR_OF[arm]]["interactions"]
        frame[f"charged_interactions_per_win_{arm}"] = per_win(total, metrics[arm]["wins"])
    frame["value_corr_gan_vs_true"] = value_agreement(
        exp.q["phase1_gan"], exp.q["phase1_true"], exp.tables["phase1_gan"].terminal
    )
    return frame
