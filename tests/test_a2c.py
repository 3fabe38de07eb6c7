"""The batched A2C learner against the straightforward Keras one, and its bookkeeping."""
import numpy as np
import pytest

from helpers.a2c import (A2CSettings, KerasA2C, a2c_gradients, init_nets, learner_keys, sgd_step,
                         train_a2c, train_a2c_reference, uniforms)
from helpers.envs import make, tables_from_maps
from helpers.maps import generate_map

# The dissertation's settings in float64. Keras keeps the learning rate and the momentum as
# float32 (0.1 -> 0.10000000149, 0.9 -> 0.89999998), so the batched learner is given those
# same values when the two are compared to ~1e-12.
F64 = A2CSettings(dtype="float64")
F64_AS_KERAS = A2CSettings(dtype="float64", lr=float(np.float32(0.1)), momentum=float(np.float32(0.9)))


def random_batch(rng, n_learners, size=30, n_states=64):
    """Transitions with some rewards and terminals, so that every weight gets a gradient
    (states among the first ``n_states``, so that a batch can repeat a few states)."""
    return {"s": rng.integers(0, n_states, (n_learners, size)), "a": rng.integers(0, 4, (n_learners, size)),
            "r": (rng.random((n_learners, size)) < 0.3).astype(float), "s2": rng.integers(0, 64, (n_learners, size)),
            "done": (rng.random((n_learners, size)) < 0.3).astype(float)}


@pytest.mark.parametrize("n_states", [64, 3])
def test_batched_and_keras_learners_make_the_same_updates(n_states):
    seeds, rng = [3, 4, 5], np.random.default_rng(0)
    nets = init_nets(seeds, "float64")
    start = {k: v.copy() for k, v in nets.items()}
    velocity = {k: np.zeros_like(v) for k, v in nets.items()}
    keras_learners = [KerasA2C(s, F64) for s in seeds]
    for _ in range(6):
        batch = random_batch(rng, len(seeds), n_states=n_states)
        grads = a2c_gradients(nets, batch, F64.gamma)
        sgd_step(nets, velocity, grads, F64_AS_KERAS.lr, F64_AS_KERAS.momentum, F64.nesterov)
        for i, learner in enumerate(keras_learners):
            learner.update(*(batch[k][i] for k in ("s", "a", "r", "s2", "done")))
    for i, learner in enumerate(keras_learners):
        theirs = learner.nets()
        for k in nets:
            assert not np.allclose(nets[k][i], start[k][i]) or k in ("b1", "c1"), f"{k} never moved"
            np.testing.assert_allclose(nets[k][i], theirs[k][0], rtol=1e-9, atol=1e-12, err_msg=k)


def test_gradients_do_not_depend_on_the_padded_width():
    rng = np.random.default_rng(4)
    nets = init_nets([1, 2, 3, 4], "float64")
    batch = random_batch(rng, 4, n_states=3)
    batch["s"][0] = 7  # one learner with a single distinct state
    tight, padded = a2c_gradients(nets, batch, 0.975), a2c_gradients(nets, batch, 0.975, width=30)
    for k in tight:
        np.testing.assert_allclose(padded[k], tight[k], rtol=1e-12, atol=1e-15, err_msg=k)


@pytest.mark.parametrize("warm", [False, True])
def test_batched_trainer_follows_the_reference_episode_by_episode(warm):
    settings = A2CSettings(dtype="float64", n_episodes=12, warm_start=6)
    as_keras = A2CSettings(dtype="float64", n_episodes=12, warm_start=6, lr=F64_AS_KERAS.lr,
                           momentum=F64_AS_KERAS.momentum)
    desc = generate_map("bottom", 11)
    policy = np.random.default_rng(1).integers(0, 4, 64) if warm else None
    ref_episodes, ref_solved, ref_steps, learner = train_a2c_reference(make(desc=desc), make(desc=desc), 21,
                                                                       settings, policy)
    res = train_a2c(tables_from_maps(desc[None]), [21], as_keras, None if policy is None else policy[None])
    assert (res.episodes[0], res.solved[0], res.env_steps[0]) == (ref_episodes, ref_solved, ref_steps)
    assert ref_steps > settings.buffer_size  # updates happened
    np.testing.assert_array_equal(res.policy[0], learner.greedy_policy())


def test_draws_depend_only_on_a_run_own_seed_and_step():
    keys = learner_keys([1, 2, 3])
    u = uniforms(keys, np.array([0, 5, 9], np.uint64), 43)
    assert u.shape == (3, 43) and (u >= 0).all() and (u < 1).all()
    np.testing.assert_array_equal(uniforms(keys[1:2], np.array([5], np.uint64), 43), u[1:2])
    assert not np.allclose(uniforms(keys[1:2], np.array([6], np.uint64), 43), u[1:2])
    assert abs(uniforms(keys[:1], np.arange(2000, dtype=np.uint64) * 0, 1).std()) < 1e-12  # same step, same draw
    big = uniforms(learner_keys(range(200)), np.zeros(200, np.uint64), 43)
    assert abs(big.mean() - 0.5) < 0.01 and abs(big.var() - 1 / 12) < 0.005


def test_a_run_does_not_depend_on_the_other_runs_in_the_batch():
    settings = A2CSettings(n_episodes=8)
    maps = np.stack([generate_map("top", 1), generate_map("left", 2), generate_map("right", 3)])
    together = train_a2c(tables_from_maps(maps), [7, 8, 9], settings)
    alone = train_a2c(tables_from_maps(maps[1:2]), [8], settings)
    assert (together.episodes[1], together.env_steps[1]) == (alone.episodes[0], alone.env_steps[0])
    np.testing.assert_array_equal(together.policy[1], alone.policy[0])


def test_lecun_uniform_limits_and_zero_biases():
    nets = init_nets(range(50), "float64")
    for k, fan_in in (("w1", 64), ("w2", 4), ("w3", 128), ("v1", 64), ("v2", 4)):
        limit = np.sqrt(3 / fan_in)
        assert np.abs(nets[k]).max() <= limit and np.abs(nets[k]).max() > 0.9 * limit
    assert all(not nets[k].any() for k in ("b1", "b2", "b3", "c1", "c2"))


def test_unsolved_runs_are_censored_not_dropped():
    settings = A2CSettings(n_episodes=2)
    maps = np.stack([generate_map("bottom", s) for s in range(6)])
    res = train_a2c(tables_from_maps(maps), range(6), settings)
    assert len(res.episodes) == 6
    assert ((res.episodes == 2) | res.solved).all()
    assert (res.episodes[~res.solved] == 2).all()


def test_a_warm_start_with_the_right_policy_still_solves_only_through_the_actor():
    # S at (0,0), G at (1,0): one step Down. Following the warm policy wins every time,
    # and the run is only "solved" once the actor's own greedy rollout reaches G.
    desc = np.full((8, 8), "F")
    desc[0, 0], desc[1, 0] = "S", "G"
    res = train_a2c(tables_from_maps(desc[None]), [0], A2CSettings(n_episodes=300), np.ones((1, 64), int))
    assert res.solved[0] and res.policy[0, 0] == 1
    assert res.wins[0] >= 1


def test_diverged_runs_are_censored_at_the_cap():
    # a huge learning rate makes the weights overflow within a few episodes
    maps = np.stack([generate_map("bottom", s, n_holes=0) for s in range(4)])
    res = train_a2c(tables_from_maps(maps), range(4), A2CSettings(n_episodes=50, lr=1e6))
    assert res.diverged.any()
    assert (res.episodes[res.diverged] == 50).all() and (res.stopped_at[res.diverged] < 50).all()
    assert not res.solved[res.diverged].any()


def test_worker_processes_give_the_same_runs():
    maps = np.stack([generate_map(e, s) for s, e in enumerate(["top", "left", "right", "bottom", "top"])])
    settings = A2CSettings(n_episodes=6)
    warm = np.where(np.arange(5)[:, None] % 2 == 0, np.random.default_rng(2).integers(0, 4, (5, 64)), -1)
    one = train_a2c(tables_from_maps(maps), range(10, 15), settings, warm)
    bar = Counter()
    two = train_a2c(tables_from_maps(maps), range(10, 15), settings, warm, progress=bar, workers=2)
    for f in ("episodes", "env_steps", "wins", "policy", "values", "dead_states"):
        np.testing.assert_array_equal(getattr(one, f), getattr(two, f), err_msg=f)
    assert bar.n == 5  # every finished run reached the parent's progress bar


class Counter:
    """A progress bar stand-in."""

    n = 0

    def update(self, k):
        self.n += k
