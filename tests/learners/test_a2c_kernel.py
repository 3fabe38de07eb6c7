"""The compiled A2C learner against the straightforward Keras one, against the numpy learner it
replaced, and its bookkeeping."""

import subprocess
import sys
from dataclasses import fields, replace

import numpy as np
import pytest

from a2c_reference import KerasA2C, train_a2c_reference
from helpers.env.frozenlake import N_STATES, make, tables_from_maps
from helpers.env.maps import generate_map
from helpers.learners.a2c import kernel, nets as layout
from helpers.learners.a2c.nets import learner_keys, uniforms
from helpers.learners.a2c.train import A2CSettings, init_nets, pack, train_a2c, unpack
from helpers.paths import ROOT

LAYOUT = layout.layout(N_STATES)  # the 8x8 world's flat weights

# The dissertation's settings in float64, without flushing. Keras keeps the learning rate and
# the momentum as float32 (0.1 -> 0.10000000149, 0.9 -> 0.89999998), so the compiled learner is
# given those same values when the two are compared to ~1e-12.
F64 = A2CSettings(dtype="float64", flush_subnormals=False)
F64_AS_KERAS = replace(F64, lr=float(np.float32(0.1)), momentum=float(np.float32(0.9)))
FIXTURE = ROOT / "tests" / "fixtures" / "a2c_numpy_outcomes.npz"
OUTCOMES = ("episodes", "stopped_at", "solved", "diverged", "env_steps", "wins", "dead_states")
FIXTURE_SETTINGS = {
    "dissertation": A2CSettings(n_episodes=150, warm_start=30),
    "plain_sgd_sampled": A2CSettings(n_episodes=150, warm_start=30, momentum=0.0, greedy="sample"),
}


def random_batch(rng, size=30, n_states=64):
    """Transitions with some rewards and terminals, so that every weight gets a gradient
    (states among the first ``n_states``, so that a batch can repeat a few states)."""
    return (
        rng.integers(0, n_states, size),
        rng.integers(0, 4, size),
        (rng.random(size) < 0.3).astype(float),
        rng.integers(0, 64, size),
        (rng.random(size) < 0.3).astype(float),
    )


@pytest.mark.slow  # trains the Keras reference learner
@pytest.mark.parametrize("n_states", [64, 3])
def test_compiled_and_keras_learners_make_the_same_updates(n_states):
    rng, hp = np.random.default_rng(0), F64_AS_KERAS.hyper()
    for seed in (3, 4):
        p = pack(init_nets([seed], "float64"))[0]
        start, m, g = p.copy(), np.zeros_like(p), np.empty_like(p)
        work, keras_learner = layout.workspace(p, 30), KerasA2C(seed, F64)
        for _ in range(6):
            s, act, r, s2, done = random_batch(rng, n_states=n_states)
            layout.a2c_gradient(p, s, act, r, s2, 1.0 - done, np.arange(30), hp, g, work)
            layout.sgd_step(p, m, g, hp, True)
            keras_learner.update(s, act, r, s2, done)
        ours, theirs = unpack(p), keras_learner.nets()
        for k in ours:
            assert not np.allclose(ours[k], unpack(start)[k]) or k in ("b1", "c1"), f"{k} never moved"
            np.testing.assert_allclose(ours[k], theirs[k], rtol=1e-9, atol=1e-12, err_msg=k)


@pytest.mark.slow  # trains the Keras reference learner
@pytest.mark.parametrize("warm, greedy", [(False, "argmax"), (True, "argmax"), (False, "sample")])
def test_compiled_trainer_follows_the_reference_episode_by_episode(warm, greedy):
    settings = replace(F64, n_episodes=12, warm_start=6, greedy=greedy)
    as_keras = replace(F64_AS_KERAS, n_episodes=12, warm_start=6, greedy=greedy)
    desc = generate_map("bottom", 11)
    policy = np.random.default_rng(1).integers(0, 4, 64) if warm else None
    ref_episodes, ref_solved, ref_steps, learner = train_a2c_reference(
        make(desc=desc), make(desc=desc), 21, settings, policy
    )
    res = train_a2c(tables_from_maps(desc[None]), [21], as_keras, None if policy is None else policy[None])
    assert (res.episodes[0], res.solved[0], res.env_steps[0]) == (ref_episodes, ref_solved, ref_steps)
    assert ref_steps > settings.buffer_size  # updates happened
    np.testing.assert_array_equal(res.policy[0], learner.greedy_policy())


@pytest.fixture(scope="module", autouse=True)
def shared_workers():
    """The Dask workers that ``train_a2c(workers=k)`` starts are shared by this module's calls;
    they are closed at its end (not at exit, after pytest has closed the streams Dask logs to)."""
    from helpers import parallel

    yield
    parallel.close_shared()


@pytest.fixture(scope="module")
def numpy_outcomes():
    return dict(np.load(FIXTURE))


_RUNS = {}


def fixture_run(fx, name, n_runs=96, **change):
    """The fixture workload (its first ``n_runs`` runs) under a named setting, run once per module."""
    key = (name, n_runs, tuple(sorted(change.items())))
    if key not in _RUNS:
        _RUNS[key] = train_a2c(
            tables_from_maps(fx["maps"][:n_runs]),
            fx["seeds"][:n_runs],
            replace(FIXTURE_SETTINGS[name], **change),
            fx["warm"][:n_runs],
            workers=2,
        )
    return _RUNS[key]


@pytest.mark.slow  # the fixture workload on a Dask cluster
@pytest.mark.parametrize("name", list(FIXTURE_SETTINGS))
def test_float64_runs_equal_the_numpy_learner_it_replaced(numpy_outcomes, name):
    res = fixture_run(numpy_outcomes, name, dtype="float64", flush_subnormals=False)
    for f in OUTCOMES + ("policy",):
        np.testing.assert_array_equal(getattr(res, f), numpy_outcomes[f"{name}/float64/{f}"], err_msg=f)
    ok = ~res.diverged
    np.testing.assert_allclose(res.values[ok], numpy_outcomes[f"{name}/float64/values"][ok], rtol=0, atol=1e-12)
    assert res.solved.sum() >= 5 and res.diverged.sum() >= (5 if name == "dissertation" else 0)


def differing_runs(res, fx, name, fields):
    return {
        f: np.nonzero((getattr(res, f) != fx[f"{name}/{f}"]).reshape(len(res.episodes), -1).any(axis=1))[0]
        for f in fields
    }


@pytest.mark.slow  # the fixture workload on a Dask cluster
def test_float32_runs_equal_the_numpy_learner_at_the_dissertation_settings(numpy_outcomes):
    # In float32 the two learners round differently (OpenBLAS's fused multiply-adds and summation
    # order against plain loops), and a run amplifies a rounding difference. At the dissertation's
    # argmax settings every trajectory still matches (episodes, steps, wins, solves, divergence);
    # one final greedy policy of the 96 differs, at a near-tie between two logits.
    res = fixture_run(numpy_outcomes, "dissertation")
    differ = differing_runs(res, numpy_outcomes, "dissertation", OUTCOMES + ("policy",))
    assert all(len(v) == 0 for f, v in differ.items() if f != "policy"), differ
    assert len(differ["policy"]) <= 1, differ


@pytest.mark.slow  # the fixture workload on a Dask cluster
def test_float32_runs_under_sampling_match_the_numpy_learner_on_almost_every_run(numpy_outcomes):
    # Sampling from pi turns a rounding difference of a probability into another action whenever
    # the uniform falls between the two values; measured: 3 of the 96 trajectories differ.
    res = fixture_run(numpy_outcomes, "plain_sgd_sampled")
    differ = differing_runs(res, numpy_outcomes, "plain_sgd_sampled", OUTCOMES + ("policy",))
    assert len(set(np.concatenate(list(differ.values())))) <= 4, differ
    assert abs(int(res.solved.sum()) - int(numpy_outcomes["plain_sgd_sampled/solved"].sum())) <= 1


@pytest.mark.slow  # the fixture workload on a Dask cluster
def test_flushing_tiny_values_changes_no_outcome_on_the_fixture_workload(numpy_outcomes):
    # on half of the workload here (all 96 runs and both settings were compared once: the same)
    flushed = fixture_run(numpy_outcomes, "dissertation")
    exact = fixture_run(numpy_outcomes, "dissertation", n_runs=48, flush_subnormals=False)
    for f in OUTCOMES + ("policy",):
        np.testing.assert_array_equal(getattr(flushed, f)[:48], getattr(exact, f), err_msg=f)
    assert 0 < np.abs(flushed.values[:48] - exact.values)[~exact.diverged].max() < 1e-5  # values do differ, a little


def test_sgd_step_flushes_tiny_velocities_and_weights_only():
    settings = A2CSettings()
    hp, tiny = settings.hyper(), settings.hyper().tiny
    assert np.float32(1e-31) < tiny < np.float32(1e-29)
    p = np.array([1.0, tiny / 2, 0.5, 3 * tiny], np.float32)
    m = np.array([tiny / 3, 0.0, 1e-20, 0.0], np.float32)
    layout.sgd_step(p, m, np.zeros(4, np.float32), hp, True)
    np.testing.assert_array_equal(m, np.array([0.0, 0.0, np.float32(0.9) * np.float32(1e-20), 0.0], np.float32))
    assert p[1] == 0 and p[3] == np.float32(3 * tiny) and p[0] == 1.0
    exact = replace(settings, flush_subnormals=False).hyper()
    m2 = np.array([tiny / 3], np.float32)
    layout.sgd_step(np.ones(1, np.float32), m2, np.zeros(1, np.float32), exact, True)
    assert m2[0] > 0


def test_sampled_actions_follow_pi():
    logits = np.array([0.0, 1.0, -1.0, 0.5])
    pi = np.exp(logits) / np.exp(logits).sum()
    u = (np.arange(20000) + 0.5) / 20000
    draw = np.empty((2, 4))
    counts = np.bincount([layout.sample_action(logits, x, draw) for x in u], minlength=4) / len(u)
    np.testing.assert_allclose(counts, pi, atol=1e-3)


def test_exploration_follows_the_epsilon_schedule():
    s = A2CSettings(n_episodes=10, eps_start=0.5)
    np.testing.assert_allclose(s.epsilon([0, 2, 5, 9]), [0.5, 0.3, 0.0, 0.0])
    # with a warm policy that never moves (pushes into the top wall) and eps = 1 then falling
    # by 1/n per episode, the share of random actions in episode e is about 1 - e/n
    desc = np.full((8, 8), "F")
    desc[0, 0], desc[7, 7] = "S", "G"
    up = np.full((1, 64), 3)
    n = 40
    res = train_a2c(tables_from_maps(desc[None]), [5], A2CSettings(n_episodes=n, warm_start=n, eps_start=1.0), up)
    # a random walk of 100 steps from (0,0) rarely reaches G, so the run plays its 40 episodes
    assert res.stopped_at[0] == n
    frozen = train_a2c(tables_from_maps(desc[None]), [5], A2CSettings(n_episodes=n, warm_start=n, eps_start=0.0), up)
    assert frozen.wins[0] == 0 and frozen.env_steps[0] == n * 100  # never explores: up forever, truncated


def test_draws_depend_only_on_a_run_own_seed_and_step():
    keys = learner_keys([1, 2, 3])
    u = uniforms(keys, np.array([0, 5, 9], np.uint64), 43)
    assert u.shape == (3, 43) and (u >= 0).all() and (u < 1).all()
    np.testing.assert_array_equal(uniforms(keys[1:2], np.array([5], np.uint64), 43), u[1:2])
    assert not np.allclose(uniforms(keys[1:2], np.array([6], np.uint64), 43), u[1:2])
    assert abs(uniforms(keys[:1], np.arange(2000, dtype=np.uint64) * 0, 1).std()) < 1e-12  # same step, same draw
    big = uniforms(learner_keys(range(200)), np.zeros(200, np.uint64), 43)
    assert abs(big.mean() - 0.5) < 0.01 and abs(big.var() - 1 / 12) < 0.005


def test_replay_batch_takes_the_slots_with_the_smallest_keys():
    keys = np.random.default_rng(3).random(40)
    out = np.empty(30, np.int64)
    kernel.replay_batch(keys, np.empty(40, np.int64), out)
    np.testing.assert_array_equal(out, np.sort(np.argsort(keys)[:30]))


def test_a_run_does_not_depend_on_the_other_runs_in_its_chunk():
    settings = A2CSettings(n_episodes=8)
    maps = np.stack([generate_map("top", 1), generate_map("left", 2), generate_map("right", 3)])
    together = train_a2c(tables_from_maps(maps), [7, 8, 9], settings, chunk_size=3)
    alone = train_a2c(tables_from_maps(maps[1:2]), [8], settings)
    assert (together.episodes[1], together.env_steps[1]) == (alone.episodes[0], alone.env_steps[0])
    np.testing.assert_array_equal(together.policy[1], alone.policy[0])


def test_lecun_uniform_limits_and_zero_biases():
    nets = init_nets(range(50), "float64")
    for k, fan_in in (("w1", 64), ("w2", 4), ("w3", 128), ("v1", 64), ("v2", 4)):
        limit = np.sqrt(3 / fan_in)
        assert np.abs(nets[k]).max() <= limit and np.abs(nets[k]).max() > 0.9 * limit
    assert all(not nets[k].any() for k in ("b1", "b2", "b3", "c1", "c2"))
    flat = pack(nets)
    assert flat.shape == (50, LAYOUT.n_params)
    for k, v in unpack(flat).items():
        np.testing.assert_array_equal(v, nets[k])


def test_unsolved_runs_are_censored_not_dropped():
    maps = np.stack([generate_map("bottom", s) for s in range(6)])
    res = train_a2c(tables_from_maps(maps), range(6), A2CSettings(n_episodes=2))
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


@pytest.mark.slow  # a Dask cluster
def test_runs_are_the_same_for_any_workers_client_and_chunking_and_report_episodes():
    from helpers.parallel import shared_client

    maps = np.stack([generate_map(e, s) for s, e in enumerate(["top", "left", "right", "bottom", "top"])])
    settings = A2CSettings(n_episodes=6)
    warm = np.where(np.arange(5)[:, None] % 2 == 0, np.random.default_rng(2).integers(0, 4, (5, 64)), -1)
    one = train_a2c(tables_from_maps(maps), range(10, 15), settings, warm)  # in this process
    bar = Counter()
    others = {
        "2 workers, chunks of 2": train_a2c(
            tables_from_maps(maps), range(10, 15), settings, warm, progress=bar, workers=2, chunk_size=2
        ),
        "a client, chunks of 1": train_a2c(
            tables_from_maps(maps), range(10, 15), settings, warm, chunk_size=1, client=shared_client(n_workers=2)
        ),
        "a client, one chunk": train_a2c(
            tables_from_maps(maps), range(10, 15), settings, warm, chunk_size=5, client=shared_client(n_workers=2)
        ),
    }
    for how, res in others.items():
        for f in fields(one):
            np.testing.assert_array_equal(getattr(one, f.name), getattr(res, f.name), err_msg=f"{f.name}, {how}")
    assert one.episodes.min() < one.episodes.max() or one.env_steps.min() < one.env_steps.max()  # runs differ
    assert bar.n == 5 * settings.n_episodes  # every run's episodes reached the parent's progress bar


@pytest.mark.parametrize(
    "change, words",
    [
        (dict(greedy="softmax"), "greedy"),
        (dict(batch_size=50), "batch_size"),
        (dict(n_episodes=0), "n_episodes"),
        (dict(dtype="float16"), "dtype"),
        (dict(clip_norm=-1.0), "clip_norm"),
    ],
)
def test_bad_settings_are_refused_by_name(change, words):
    with pytest.raises(ValueError, match=words):
        A2CSettings(**change)


@pytest.mark.slow  # a subprocess
def test_a_missing_numba_is_an_error_that_says_so():
    code = "import sys; sys.modules['numba'] = None; import helpers.learners.a2c.train"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode != 0 and "need numba" in out.stderr


class Counter:
    """A progress bar stand-in."""

    n = 0

    def update(self, k):
        self.n += k


def test_clipping_scales_each_network_gradient_to_the_norm_on_its_own():
    g = np.zeros(LAYOUT.n_params)
    g[LAYOUT.w1], g[LAYOUT.b3] = 3.0, 4.0  # actor: norm 5
    g[LAYOUT.v1], g[LAYOUT.c2] = 0.3, 0.4  # critic: norm 0.5, below the clip
    layout.clip_gradient(g, 1.0)
    assert (g[LAYOUT.w1], g[LAYOUT.b3]) == pytest.approx((0.6, 0.8))
    assert (g[LAYOUT.v1], g[LAYOUT.c2]) == (0.3, 0.4)
    assert layout.norm(g, 0, LAYOUT.v1) == pytest.approx(1.0)


def test_recorded_pushes_are_the_advantage_weighted_logit_gradients_of_each_entry():
    rng, hp = np.random.default_rng(5), F64.hyper()
    p = pack(init_nets([9], "float64"))[0]
    s, act, r, s2, done = random_batch(rng, n_states=5)
    source = rng.integers(0, 3, 30)
    g, work, diag = np.empty_like(p), layout.workspace(p, 30), np.zeros(len(layout.DIAGNOSTICS))
    layout.a2c_gradient(p, s, act, r, s2, 1.0 - done, np.arange(30), hp, g, work)
    layout.record_pushes(act, source, np.arange(30), work, diag)
    nets = unpack(p)
    relu = lambda x: np.maximum(x, 0)  # noqa: E731
    value = lambda x: (relu(nets["v1"][0][x] + nets["c1"][0]) @ nets["v2"][0] + nets["c2"][0])[:, 0]  # noqa: E731
    logits = relu(nets["w1"][0][s] + nets["b1"][0]) @ nets["w2"][0] + nets["b2"][0]
    logits = relu(logits) @ nets["w3"][0] + nets["b3"][0]
    pi = np.exp(logits - logits.max(1, keepdims=True))
    pi /= pi.sum(1, keepdims=True)
    advantage = r + F64.gamma * value(s2) * (1 - done) - value(s)
    push = np.abs(advantage) * np.linalg.norm(pi - np.eye(4)[act], axis=1)
    for k in range(3):
        assert diag[layout.COUNT + k] == (source == k).sum()
        assert diag[layout.PUSH + k] == pytest.approx(push[source == k].sum(), rel=1e-12)


def test_a_clip_longer_than_any_gradient_changes_nothing_and_a_short_one_does():
    maps = np.stack([generate_map("left", s) for s in range(3)])
    settings = A2CSettings(n_episodes=20, warm_start=5)
    plain = train_a2c(tables_from_maps(maps), range(3), settings)
    loose = train_a2c(tables_from_maps(maps), range(3), replace(settings, clip_norm=1e12))
    tight = train_a2c(tables_from_maps(maps), range(3), replace(settings, clip_norm=1e-4))
    np.testing.assert_array_equal(plain.values, loose.values)
    np.testing.assert_array_equal(plain.diagnostics, loose.diagnostics)  # recorded before any clipping
    assert not np.allclose(plain.values, tight.values)
    # the recorded norms are those before clipping: far longer than the clip
    assert (tight.diagnostics[:, layout.ACTOR_GRAD] / tight.diagnostics[:, layout.N_UPDATES] > 10 * 1e-4).all()


def test_a_diverged_learner_whose_broken_greedy_walk_reaches_g_is_not_solved():
    # the guard must report a divergence, never a solve, and censor the run at the cap like any unsolved run
    from diverged_run import nan_weight_run

    tables, settings, params, res = nan_weight_run(30)
    assert kernel.greedy_reaches_goal(params[0], 1, tables.next_state[0], tables.terminal[0], tables.goal[0], 40)
    assert res.diverged[0] and not res.solved[0]
    assert res.episodes[0] == 30 and res.stopped_at[0] == 1


@pytest.mark.parametrize("dtype, atol", [("float64", 1e-14), ("float32", 1e-6)])
def test_the_numpy_update_of_the_text_is_the_kernels_update(dtype, atol):
    # five updates with momentum carried over, each on a batch whose states repeat; the two sum in
    # different orders, so they agree to rounding, and a planted error (e.g. no advantage) would not
    from helpers.learners.a2c.numpy_update import a2c_update, example_batch, kernel_update

    settings, rng = A2CSettings(dtype=dtype), np.random.default_rng(0)
    start = {k: v[0] for k, v in init_nets([3], dtype).items()}
    ours, theirs = start, start
    v_ours = v_theirs = {k: np.zeros_like(v) for k, v in start.items()}
    for _ in range(5):
        batch = example_batch(rng, settings.batch_size)
        ours, v_ours = a2c_update(ours, v_ours, batch, settings)
        theirs, v_theirs = kernel_update(theirs, v_theirs, batch, settings)
    for k in start:
        assert ours[k].dtype == theirs[k].dtype == np.dtype(dtype)
        assert np.abs(ours[k] - start[k]).max() > 100 * atol, f"{k} never moved"
        np.testing.assert_allclose(ours[k], theirs[k], rtol=0, atol=atol, err_msg=k)
        np.testing.assert_allclose(v_ours[k], v_theirs[k], rtol=0, atol=atol, err_msg=k)
