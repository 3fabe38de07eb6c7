"""Counts for what the dissertation judged by eye (section 4.1.1): generated policies and rewards
against two baselines without adversarial training, on any number of samples.

Policies ((n, 64) integer actions): **route validity** to edge e, the share of the 8 cells of the
opposite edge from which the policy, followed on the open grid (walls stop moves), enters e within
64 steps; **direction**, the edge of highest validity ("none" if none is reached; ties to the first
of ``EDGES``), and its shares; **solve rate** on held-out maps of the sample's direction (S to G within
the 100-step limit, no hole); **novelty**, the Hamming distance to the nearest training policy over
that map's non-terminal states; **diversity**, the mean pairwise Hamming distance.

Rewards ((n, 132), read through the s' block, the arrival map): **peaks**, cells >= 0.5 (half-way
between the data's background 0 and goal 1; **single-goal rate**: exactly one); **goal**, the argmax
(**goal-on-edge rate**: a border cell; shares per edge, a corner counting half to each); **sharpness**,
the peak minus the mean of the other 63 cells; **margin**, the peak minus the runner-up.

Baselines: ``resample_rows`` (training rows) and ``independent_columns`` (each column drawn from its
training values: for policies, each state's action from its training frequencies). A GAN is judged
against each baseline on each metric by a word computed from the numbers (:func:`comparison_table`).
"""

import numpy as np
import pandas as pd

from helpers.comparison import verdict
from helpers.env.frozenlake import MAX_EPISODE_STEPS, open_grid_next_state, tables_from_maps
from helpers.env.maps import EDGES, OPPOSITE, SIZE, edge_states, generate_map, non_terminal
from helpers.env.policies import follow, reaches, solves
from helpers.env.rewards import arrival_reward

ROUTE_STEPS = SIZE * SIZE  # 64
PEAK_LEVEL = 0.5
NO_DIRECTION = "none"
DIRECTIONS = EDGES + (NO_DIRECTION,)


# ----------------------------------------------------------------------------- baselines


def resample_rows(data, n, seed):
    """n rows drawn with replacement from ``data`` (the resampling baseline)."""
    data = np.asarray(data)
    return data[np.random.default_rng(seed).integers(0, len(data), n)]


def independent_columns(data, n, seed):
    """n rows whose every column is drawn independently from that column's training values.

    For integer policies this samples each state's action from the training set's
    per-state action frequencies; for reward vectors, each coefficient from its marginal.
    """
    data = np.asarray(data)
    rows = np.random.default_rng(seed).integers(0, len(data), (n, data.shape[1]))
    return np.take_along_axis(data, rows, axis=0)


# ----------------------------------------------------------------------------- policies


def edge_mask(edge, size=SIZE):
    """(size*size,) bool: the states of ``edge``."""
    mask = np.zeros(size * size, dtype=bool)
    mask[edge_states(edge, size)] = True
    return mask


def route_validity(policies, n_steps=ROUTE_STEPS):
    """(n, 4) share of start-edge cells whose route reaches each goal edge (columns: EDGES)."""
    policies = np.asarray(policies)
    grid = open_grid_next_state()
    out = np.zeros((len(policies), len(EDGES)))
    for j, goal_edge in enumerate(EDGES):
        starts = np.broadcast_to(edge_states(OPPOSITE[goal_edge]), (len(policies), SIZE))
        out[:, j] = reaches(policies, starts, grid, edge_mask(goal_edge), max_steps=n_steps).mean(axis=1)
    return out


def route_paths(policy, goal_edge, n_steps=ROUTE_STEPS):
    """The routes (lists of states) from the start-edge cells that reach ``goal_edge``
    on the open grid, for drawing; routes that loop or run out of steps are left out."""
    grid, stop = open_grid_next_state(), edge_mask(goal_edge)
    paths = [follow(policy, s, grid, stop, max_steps=n_steps) for s in edge_states(OPPOSITE[goal_edge])]
    return [p for p in paths if stop[p[-1]]]


def policy_direction(validity):
    """Each sample's direction from its (n, 4) route validity: the best goal edge, or "none"."""
    validity = np.asarray(validity)
    best = np.array(EDGES)[validity.argmax(axis=1)]
    return np.where(validity.max(axis=1) > 0, best, NO_DIRECTION)


def direction_shares(directions, labels=DIRECTIONS):
    """Share of samples per direction label, as a Series over ``labels``."""
    directions = np.asarray(directions)
    return pd.Series({d: float(np.mean(directions == d)) for d in labels})


def coverage_gap(shares, missing=NO_DIRECTION):
    """Total-variation distance between the shares of the four edges and a uniform quarter each
    (the share labelled ``missing``, e.g. samples with no direction, counts as missing mass):
    0 is perfect coverage, 1 the worst."""
    shares = pd.Series(shares)
    return 0.5 * (sum(abs(shares.get(e, 0.0) - 0.25) for e in EDGES) + shares.get(missing, 0.0))


def solve_matrix(policies, maps, max_steps=MAX_EPISODE_STEPS):
    """(n, m) bool: policy i, followed from S on map j, enters G within ``max_steps``
    moves without entering a hole (:func:`helpers.env.policies.solves`)."""
    return solves(policies, tables_from_maps(maps), max_steps)


def held_out_maps(n_per_edge, exclude_maps, seed_base=10**6):
    """{edge: (n_per_edge, 8, 8) maps} made with ``generate_map`` from seeds ``seed_base + k``,
    skipping any map identical to one in ``exclude_maps`` (the training maps)."""
    seen = {m.tobytes() for m in np.asarray(exclude_maps, dtype="<U1")}
    out = {}
    for j, edge in enumerate(EDGES):
        maps, k = [], 0
        while len(maps) < n_per_edge:
            m = generate_map(edge, seed_base + j * 10**5 + k)
            k += 1
            if m.tobytes() not in seen:
                maps.append(m)
        out[edge] = np.stack(maps)
    return out


def held_out_solve_rate(policies, directions, maps_by_edge):
    """(n,) share of the held-out maps of each sample's direction that the policy solves
    (0 for samples with no direction)."""
    policies = np.asarray(policies)
    rate = np.zeros(len(policies))
    for edge, maps in maps_by_edge.items():
        idx = np.flatnonzero(np.asarray(directions) == edge)
        if len(idx):
            rate[idx] = solve_matrix(policies[idx], maps).mean(axis=1)
    return rate


def novelty(policies, train_policies, train_maps, chunk=100):
    """(n,) distance to the nearest training policy: the smallest share of a training map's
    non-terminal states on which the sample's action differs from that map's policy."""
    policies, train = np.asarray(policies), np.asarray(train_policies)
    mask = non_terminal(train_maps)
    counts = mask.sum(axis=1)
    out = np.empty(len(policies))
    for i in range(0, len(policies), chunk):
        differ = (policies[i : i + chunk, None, :] != train[None]) & mask[None]
        out[i : i + chunk] = (differ.sum(axis=2) / counts).min(axis=1)
    return out


def mean_pairwise_distance(policies, n_actions=4):
    """Mean Hamming distance (share of states) over all pairs of distinct samples.

    Exact and O(n * S): per state, the agreeing pairs are sum_a c_a (c_a - 1) / 2.
    """
    policies = np.asarray(policies)
    n = len(policies)
    if n < 2:
        return float("nan")
    counts = np.stack([(policies == a).sum(axis=0) for a in range(n_actions)])  # (A, S)
    pairs = n * (n - 1) / 2
    agree = (counts * (counts - 1) / 2).sum(axis=0)
    return float(((pairs - agree) / pairs).mean())


def policy_scores(policies, train_policies, train_maps, maps_by_edge):
    """Per-sample table: route validity per edge, direction, validity of that direction,
    held-out solve rate and novelty."""
    validity = route_validity(policies)
    directions = policy_direction(validity)
    frame = pd.DataFrame(validity, columns=[f"validity_{e}" for e in EDGES])
    frame["direction"] = directions
    frame["validity"] = validity.max(axis=1)
    frame["solve_rate"] = held_out_solve_rate(policies, directions, maps_by_edge)
    frame["novelty"] = novelty(policies, train_policies, train_maps)
    return frame


def policy_summary(policies, train_policies, train_maps, maps_by_edge):
    """The policy metrics of one set of samples, as a Series (see the module docstring)."""
    scores = policy_scores(policies, train_policies, train_maps, maps_by_edge)
    shares = direction_shares(scores["direction"])
    out = {f"share {d}": shares[d] for d in DIRECTIONS}
    out["coverage gap (TV to 1/4 each)"] = coverage_gap(shares)
    for e in EDGES:
        out[f"route validity {e}"] = scores.loc[scores["direction"] == e, "validity"].mean()
    out["route validity (own direction)"] = scores["validity"].mean()
    out["fully valid routes"] = float((scores["validity"] == 1).mean())
    out["held-out solve rate"] = scores["solve_rate"].mean()
    out["novelty (mean)"] = scores["novelty"].mean()
    out["exact copies"] = float((scores["novelty"] == 0).mean())
    out["diversity"] = mean_pairwise_distance(policies)
    return pd.Series(out)


# ----------------------------------------------------------------------------- rewards


def edge_masks(size=SIZE):
    """(4, size*size) bool: :func:`edge_mask` of each edge, in the order of EDGES."""
    return np.stack([edge_mask(e, size) for e in EDGES])


def goal_edge_shares(goals, size=SIZE):
    """Share of goal states per edge (corners count half to each of their edges) and interior."""
    on_edge = edge_masks(size)[:, np.asarray(goals, dtype=np.int64)]  # (4, n)
    n_edges = on_edge.sum(axis=0)
    weights = dict(zip(EDGES, (on_edge / np.maximum(n_edges, 1)).sum(axis=1)))
    weights["interior"] = float((n_edges == 0).sum())
    return pd.Series(weights) / max(len(on_edge[0]), 1)


def reward_scores(rewards):
    """Per-sample table of the arrival map: number of peaks, goal state, on edge, sharpness, margin."""
    arrival = arrival_reward(rewards).reshape(len(rewards), -1)
    ordered = np.sort(arrival, axis=1)
    peak = ordered[:, -1]
    goals = arrival.argmax(axis=1)
    on_border = edge_masks().any(axis=0)
    return pd.DataFrame(
        {
            "peaks": (arrival >= PEAK_LEVEL).sum(axis=1),
            "goal": goals,
            "goal_on_edge": on_border[goals],
            "peak": peak,
            "sharpness": peak - (arrival.sum(axis=1) - peak) / (arrival.shape[1] - 1),
            "margin": peak - ordered[:, -2],
        }
    )


def reward_summary(rewards):
    """The reward metrics of one set of samples, as a Series (see the module docstring)."""
    scores = reward_scores(rewards)
    shares = goal_edge_shares(scores["goal"])
    out = {
        "single-goal rate": float((scores["peaks"] == 1).mean()),
        "no-peak rate": float((scores["peaks"] == 0).mean()),
        "multi-peak rate": float((scores["peaks"] >= 2).mean()),
        "goal-on-edge rate": float(scores["goal_on_edge"].mean()),
    }
    out.update({f"share {k}": v for k, v in shares.items()})
    out["coverage gap (TV to 1/4 each)"] = coverage_gap(shares, missing="interior")
    out["sharpness (mean)"] = scores["sharpness"].mean()
    out["margin (mean)"] = scores["margin"].mean()
    out["distinct goals"] = float(scores["goal"].nunique())
    return pd.Series(out)


def reward_examples(rewards, n_bad=2):
    """(index, title) of example samples: one single-goal sample per goal edge (good, like
    figures 4.1-4.4), then samples with several peaks or no peak (bad, like 4.5-4.8)."""
    scores = reward_scores(rewards)
    picks = []
    for e in EDGES:
        good = scores.index[(scores["peaks"] == 1) & scores["goal"].isin(edge_states(e))]
        picks += [(int(i), f"good #{i}: goal on the {e} edge") for i in good[:1]]
    for label, bad in (("several peaks", scores["peaks"] >= 2), ("no clear peak", scores["peaks"] == 0)):
        picks += [(int(i), f"bad #{i}: {label}") for i in scores.index[bad][:n_bad]]
    return picks


def policy_examples(policies):
    """(index, title) of the first sample of each direction."""
    directions = policy_direction(route_validity(policies))
    picks = []
    for e in EDGES:
        picks += [(int(i), f"#{i}: towards {e}") for i in np.flatnonzero(directions == e)[:1]]
    return picks


# ----------------------------------------------------------------------------- comparison

BASELINES = ("resample", "independent")
REFERENCE = "training data"
WORDS = ("better", "worse", "tie")  # a GAN against one baseline on one metric, given which way is better


def against(row, better, gan, baseline, reference=REFERENCE):
    """The word of ``gan`` against ``baseline`` on one metric row: "better", "worse" or "tie" (within 1e-12), given
    ``better``: "higher", "lower", "closer" (to the ``reference`` column); "" without a direction or a GAN value."""
    if not better or pd.isna(row[gan]):
        return ""
    score = {
        k: -abs(row[k] - row[reference]) if better == "closer" else (1.0 if better == "higher" else -1.0) * row[k]
        for k in (gan, baseline)
    }
    lead = score[gan] - score[baseline]
    return WORDS[0] if lead > 1e-12 else WORDS[1] if lead < -1e-12 else WORDS[2]


def comparison_table(summaries, better, gans=("GAN",), baselines=BASELINES):
    """Metrics (rows) by source (columns) of ``summaries`` ({source: Series of metrics}, or that table itself, with
    the baselines and "training data"), then the direction of each metric ("better when", from ``better``:
    {metric: "higher" | "lower" | "closer" | None}) and one column of :func:`against` words per GAN of ``gans``
    and baseline ("GAN vs resample"), computed from the numbers."""
    table = pd.DataFrame(summaries)
    out = table.assign(**{"better when": [better.get(m) or "" for m in table.index]})
    for gan in gans:
        for b in baselines:
            out[f"{gan} vs {b}"] = [against(table.loc[m], better.get(m), gan, b) for m in table.index]
    return out


def seed_comparison(x, y):
    """Mean of ``x`` minus mean of ``y``, two independent sets of training runs (one value per GAN seed):
    {x runs, y runs, x mean, y mean, estimate, low, high (Welch's 95% interval), p (exact permutation test over
    every split of the seeds), verdict (:func:`helpers.comparison.verdict` of them)}."""
    from scipy import stats as sst

    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    perm = sst.permutation_test(
        (x, y),
        lambda a, b, axis=-1: a.mean(axis=axis) - b.mean(axis=axis),
        permutation_type="independent",
        n_resamples=np.inf,
    )
    ci = sst.ttest_ind(x, y, equal_var=False).confidence_interval()
    return {
        "x runs": len(x),
        "y runs": len(y),
        "x mean": x.mean(),
        "y mean": y.mean(),
        "estimate": float(perm.statistic),
        "low": float(ci.low),
        "high": float(ci.high),
        "p": float(perm.pvalue),
        "verdict": verdict(ci.low, ci.high, perm.pvalue),
    }


COLLAPSE_GOALS, COLLAPSE_ACCURACY = 0.5, 0.9


def collapsed(distinct_goals, training_goals, accuracy):
    """Mode collapse: fewer than COLLAPSE_GOALS of the training data's distinct goal cells while the
    discriminator is right on more than COLLAPSE_ACCURACY of both real and fake rows (``accuracy``: the two)."""
    return bool(distinct_goals < COLLAPSE_GOALS * training_goals and min(accuracy) > COLLAPSE_ACCURACY)


POLICY_BETTER = {
    **{f"route validity {e}": "higher" for e in EDGES},
    "share none": "lower",
    "coverage gap (TV to 1/4 each)": "lower",
    "route validity (own direction)": "higher",
    "fully valid routes": "higher",
    "held-out solve rate": "higher",
    "exact copies": "lower",
    "diversity": "closer",
}

REWARD_BETTER = {
    "single-goal rate": "higher",
    "no-peak rate": "lower",
    "multi-peak rate": "lower",
    "goal-on-edge rate": "higher",
    "share interior": "lower",
    "coverage gap (TV to 1/4 each)": "lower",
    "sharpness (mean)": "closer",
    "margin (mean)": "closer",
}
