"""The compiled A2C learner in a world other than the dissertation's 8x8 one: 16x16 maps (256 states)."""

import numpy as np
import pytest

from helpers.env.frozenlake import tables_from_maps
from helpers.env.maps import generate_map, place
from helpers.env.policies import reaches_goal
from helpers.env.world import World
from helpers.learners import latent_search
from helpers.learners.a2c import nets, prior
from helpers.learners.a2c.train import A2CSettings, init_nets, pack, train_a2c, unpack, world_of

SIZE = 16
SEEDS = [1, 2, 3, 4]


def easy_tables():
    """Four copies of a hole-free 16x16 map with G three cells right of S."""
    return tables_from_maps(np.stack([place([], (0, 0), (0, 3), size=SIZE)] * len(SEEDS)))


def hard_tables():
    """Four seeded 16x16 maps with 28 holes, S on the top edge and G on the bottom one."""
    return tables_from_maps(np.stack([generate_map("bottom", s, n_holes=28, size=SIZE) for s in range(len(SEEDS))]))


def shortest_path_policies(tables):
    """(N, S) per task, at each state the lowest action toward a state nearest G (prior.goal_distances)."""
    return np.stack(
        [
            np.argmin(prior.goal_distances(t, terminal, goal)[t], axis=1)
            for t, terminal, goal in zip(tables.next_state, tables.terminal, tables.goal)
        ]
    )


def test_weights_have_the_16x16_layout():
    flat = pack(init_nets(SEEDS, n_states=SIZE * SIZE))
    assert flat.shape == (len(SEEDS), 8 * 256 + 1169) == (len(SEEDS), nets.layout(256).n_params)
    assert unpack(flat)["w1"].shape == (len(SEEDS), 256, nets.H1) and unpack(flat)["v1"].shape == (len(SEEDS), 256, 4)
    result = train_a2c(easy_tables(), SEEDS, A2CSettings(n_episodes=2))
    assert result.policy.shape == result.values.shape == (len(SEEDS), 256)


def test_step_caps_scale_with_the_world():
    settings, world = A2CSettings(), world_of(hard_tables())
    assert world == World(SIZE, 28)
    assert (settings.plan(world).max_train_steps, settings.eval_steps(world)) == (400, 160)
    assert (settings.plan().max_train_steps, settings.eval_steps()) == (100, 40)  # the 8x8 world's


def test_plain_a2c_solves_an_easy_16x16_map():
    result = train_a2c(easy_tables(), SEEDS, A2CSettings(n_episodes=100))
    assert result.solved.sum() >= 3 and not result.diverged.any()


def test_a_shortest_path_warm_start_with_the_kl_prior_solves_16x16_maps():
    tables = hard_tables()
    warm = shortest_path_policies(tables)
    assert reaches_goal(warm, tables, A2CSettings().eval_steps(world_of(tables))).all()
    result = train_a2c(tables, SEEDS, A2CSettings(n_episodes=100, warm_start=20, prior_beta=0.3), warm)
    assert result.solved.all() and (result.episodes <= 20).all()
    assert np.isfinite(result.kl_end).all()


def test_a_warm_policy_of_another_world_is_refused_in_one_line():
    with pytest.raises(ValueError, match=r"warm_policies has shape \(4, 64\), expected \(4, 256\)") as err:
        train_a2c(hard_tables(), SEEDS, A2CSettings(n_episodes=2), np.zeros((len(SEEDS), 64), np.int64))
    assert "\n" not in str(err.value)


def test_the_8x8_only_channels_refuse_another_world():
    disc = (np.zeros(257), np.array([256, 1]), np.zeros(1))
    with pytest.raises(ValueError, match="only for the 8x8 world"):
        train_a2c(easy_tables(), SEEDS, A2CSettings(n_episodes=2, disc_lambda=0.1), discriminator=disc)
    with pytest.raises(ValueError, match="only for the 8x8 world"):
        latent_search.Maps(easy_tables())


def test_the_kl_prior_covers_every_state_of_the_world():
    """prior_gradient's value is beta * mean over all 256 states of -log pi(warm(s)|s), from a numpy forward pass."""
    w = {k: v[0].astype(np.float64) for k, v in init_nets([5], "float64", SIZE * SIZE).items()}
    w["b1"][:] = 0.3  # live first-layer units at every state
    p, warm = pack({k: v[None] for k, v in w.items()})[0], shortest_path_policies(hard_tables())[0]
    logits = np.maximum(np.maximum(w["w1"] + w["b1"], 0) @ w["w2"] + w["b2"], 0) @ w["w3"] + w["b3"]
    log_pi = logits - np.log(np.exp(logits).sum(1, keepdims=True))
    g = np.zeros_like(p)
    assert prior.prior_gradient(p, warm, 0.5, g) == pytest.approx(-0.5 * log_pi[np.arange(256), warm].mean())
    assert unpack(g)["w1"][0, 255].any()  # the last state's row has a gradient


def test_the_batch_prior_is_the_kl_at_the_batch_states_each_as_often_as_the_batch_holds_it():
    w = {k: v[0].astype(np.float64) for k, v in init_nets([6], "float64", SIZE * SIZE).items()}
    w["b1"][:] = 0.3
    p, warm = pack({k: v[None] for k, v in w.items()})[0], shortest_path_policies(hard_tables())[0]
    logits = np.maximum(np.maximum(w["w1"] + w["b1"], 0) @ w["w2"] + w["b2"], 0) @ w["w3"] + w["b3"]
    log_pi = logits - np.log(np.exp(logits).sum(1, keepdims=True))
    states = np.array([7, 200, 7, 31, 7, 200], np.int64)  # the memory's states, per slot
    batch = np.array([0, 1, 2, 3, 4], np.int64)  # state 7 three times, 200 and 31 once
    g, count = np.zeros_like(p), np.zeros(256, np.int64)
    value = prior.batch_prior_gradient(p, warm, 0.5, states, batch, g, count)
    assert value == pytest.approx(-0.5 * log_pi[states[batch], warm[states[batch]]].mean(), rel=1e-12)
    assert not count.any()
    rows = np.flatnonzero(np.abs(unpack(g)["w1"][0]).sum(axis=1))
    assert rows.tolist() == [7, 31, 200]  # only the batch's states move
    # a batch holding every state once is the prior over all states
    every = np.random.default_rng(0).permutation(256)
    g_all = np.zeros_like(p)
    all_value = prior.prior_gradient(p, warm, 0.5, g_all)
    assert prior.batch_prior_gradient(p, warm, 0.5, every, np.arange(256), g, count) == pytest.approx(all_value)
    np.testing.assert_allclose(g, g_all, rtol=0, atol=1e-15)


def test_a_shortest_path_warm_start_with_the_batch_prior_solves_16x16_maps():
    tables = hard_tables()
    warm = shortest_path_policies(tables)
    settings = A2CSettings(n_episodes=100, warm_start=20, prior_beta=1.0, prior_states="batch")
    result = train_a2c(tables, SEEDS, settings, warm)
    assert result.solved.sum() >= 3 and (result.episodes[result.solved] <= 20).all()


def test_bad_prior_states_are_refused_in_one_line():
    with pytest.raises(ValueError, match='prior_states must be "all" or "batch"'):
        A2CSettings(prior_states="visited")
    with pytest.raises(ValueError, match="prior_every must be 1 with prior_states"):
        A2CSettings(prior_states="batch", prior_every=4)
